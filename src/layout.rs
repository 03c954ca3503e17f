//! Structs shared by Rust and WGSL. Each is `#[repr(C)]` from 4-byte scalars and 16-byte groups
//! with explicit padding; the test `layout_matches_wgsl` checks each against naga's layout of the
//! WGSL struct of the same name (shaders/shared/scene.wgsl and kernels).

use bytemuck::{Pod, Zeroable};

/// A BVH node as the kernels read it (64 bytes, four texels): an interior node of the binary
/// tree with both children's boxes, so that one fetch tests both (Aila and Laine 2009). A child
/// is another pair, `left` or `right` its index within the tree (its count field 0), or a leaf,
/// `left` or `right` its first triangle (its count field `PAIR_LEAF` | its triangles); sibling
/// leaves' triangles are contiguous.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct BvhPair {
    /// Lower corner of the left child's bounds, meters.
    pub left_min: [f32; 3],
    pub left: u32,
    pub left_max: [f32; 3],
    pub right: u32,
    pub right_min: [f32; 3],
    pub left_count: u32,
    pub right_max: [f32; 3],
    pub right_count: u32,
}

/// The flag of a leaf child's count in a `BvhPair`.
pub const PAIR_LEAF: u32 = 1 << 31;

/// Triangle positions for intersection (48 bytes), world space, meters; w unused.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuTriangle {
    pub p0: [f32; 4],
    pub p1: [f32; 4],
    pub p2: [f32; 4],
}

/// What shading needs of a triangle (32 bytes: two texels of its data image).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuShading {
    /// Unit shading normals at the vertices, world space, by `pack_normal`.
    pub n: [u32; 3],
    pub material: u32,
    /// Probability per unit area (1/m²) that light sampling picks a point on this triangle:
    /// (its share of the emitted power) / area. 0 for triangles that do not emit.
    pub light_area_pdf: f32,
    pub _pad: [u32; 3],
}

/// A unit vector in 32 bits: its octahedral projection (Meyer et al. 2010) as two 16-bit snorms,
/// x in the low half, as WGSL's `unpack2x16snorm` reads them (`unpack_normal` in
/// shaders/shared/scene.wgsl). The angular error stays below 1e-4 rad (6e-5 measured).
pub fn pack_normal(n: glam::Vec3) -> u32 {
    let n = n / (n.x.abs() + n.y.abs() + n.z.abs());
    let sign = |v: f32| if v >= 0.0 { 1.0 } else { -1.0 };
    let (x, y) = if n.z >= 0.0 { (n.x, n.y) } else { ((1.0 - n.y.abs()) * sign(n.x), (1.0 - n.x.abs()) * sign(n.y)) };
    let snorm = |v: f32| ((v.clamp(-1.0, 1.0) * 32767.0).round() as i16) as u16 as u32;
    snorm(x) | (snorm(y) << 16)
}

/// A material (112 bytes); see `scene::Material` for the meaning of each field.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuMaterial {
    /// Linear RGB; w unused.
    pub base_color: [f32; 4],
    /// F0 tint of the dielectric layer (linear RGB); w unused.
    pub specular_color: [f32; 4],
    /// Emitted radiance, W/(m² sr), linear RGB; w unused.
    pub emission: [f32; 4],
    pub metallic: f32,
    /// GGX alpha (perceptual roughness squared, clamped away from 0).
    pub alpha: f32,
    pub specular: f32,
    pub ior: f32,
    /// 1 if emission leaves both faces, 0 if only the front face.
    pub double_sided: u32,
    /// KHR_materials_transmission factor: the share of the dielectric base that is a smooth
    /// refracting interface instead of a Lambertian one.
    pub transmission: f32,
    /// Perceptual roughness (a metallic-roughness texture scales it before alpha is formed).
    pub roughness: f32,
    /// Index into the texture table, or NO_TEXTURE.
    pub base_color_texture: u32,
    /// KHR_materials_volume: absorption coefficient inside, 1/m per channel (Beer's law); w unused.
    pub absorption: [f32; 4],
    pub metallic_roughness_texture: u32,
    pub emissive_texture: u32,
    pub _pad: [u32; 2],
}

/// A material without this texture.
pub const NO_TEXTURE: u32 = u32::MAX;

/// A material's texture (48 bytes): the image's texels and how to read them.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuTextureRef {
    /// KHR_texture_transform rows: u' = row0 . (u, v, 1), v' = row1 . (u, v, 1); w unused.
    pub row0: [f32; 4],
    pub row1: [f32; 4],
    /// First texel in the texel buffer (one u32 of RGBA8 per texel, rows from the top).
    pub offset: u32,
    pub width: u32,
    pub height: u32,
    /// Bits 0-1 wrap S, 2-3 wrap T (0 repeat, 1 clamp, 2 mirror), 4 nearest, 5 TEXCOORD_1.
    pub flags: u32,
}

/// Texture coordinates of a triangle's corners (48 bytes): (u, v) of TEXCOORD_0 in xy and of
/// TEXCOORD_1 in zw.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuTriangleUv {
    pub uv: [[f32; 4]; 3],
}

/// One entry of the light-sampling table (12 bytes): an emissive triangle, or a punctual light
/// (`source` with PUNCTUAL_BIT set), the cumulative probability up to and including it, and the
/// medium it sits in (`scene::media`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuLight {
    pub source: u32,
    pub cdf: f32,
    pub medium: u32,
}

/// Marks a light-table entry as an index into the punctual lights.
pub const PUNCTUAL_BIT: u32 = 0x8000_0000;

/// A punctual light (64 bytes); see `scene::PunctualLight`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuPunctual {
    /// Position, meters; w unused.
    pub position: [f32; 4],
    /// Unit direction it shines along; w unused.
    pub direction: [f32; 4],
    /// RGB intensity (W/sr) or, directional, irradiance (W/m²); w unused.
    pub intensity: [f32; 4],
    /// 0 point, 1 spot, 2 directional.
    pub kind: u32,
    pub cos_inner: f32,
    pub cos_outer: f32,
    pub _pad: u32,
}

/// A pinhole camera (shaders/shared/scene.wgsl CameraKey, 64 bytes): the frame's own, or the
/// camera at one motion key.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuCameraKey {
    /// Meters; w: at a motion key, its time (a fraction of the shutter interval).
    pub position: [f32; 4],
    /// Scaled so that the image's right edge is at forward + right.
    pub right: [f32; 4],
    /// Scaled so that the image's top edge is at forward + up.
    pub up: [f32; 4],
    /// Unit.
    pub forward: [f32; 4],
}

/// Camera and settings of a render (read-only storage, 1168 bytes, followed by the instances).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuFrame {
    /// The camera of a static scene (at shutter open in a moving one); position.w 0.
    pub camera: GpuCameraKey,
    /// Image size in pixels.
    pub width: u32,
    pub height: u32,
    /// Most path segments, the camera segment included (1: emitters seen directly).
    pub max_depth: u32,
    /// Russian roulette starts at paths of this many segments; 0 turns it off.
    pub rr_depth: u32,
    pub seed: u32,
    pub light_count: u32,
    /// Keys in `motion` (0 in a static scene).
    pub motion_keys: u32,
    /// Triangles per motion key.
    pub triangle_count: u32,
    /// Bounding-box diagonal of the scene, meters (scales ray epsilons).
    pub scene_extent: f32,
    /// Center of the scene's bounding box, meters (directional lights' subpaths start around it).
    pub scene_center: [f32; 3],
    /// BVH trees, one per time segment of a moving scene, each of `tree_nodes` nodes.
    pub bvh_time_segments: u32,
    /// Pair nodes (`BvhPair`) per tree.
    pub tree_nodes: u32,
    /// Instances (0: none), and where their records are: the frame buffer's tail holds
    /// `GpuInstance`s after this struct, every key's in turn in a moving scene.
    pub instance_count: u32,
    /// The pair where the top-level BVH over the instances starts.
    pub tlas_root: u32,
    /// Where the instanced meshes' triangles start in the triangle and shading arrays, and in
    /// the texture-coordinate array.
    pub mesh_triangles: u32,
    pub mesh_uvs: u32,
    /// bdpt's subpath vertices the `path_vertices` image holds (0 without one): the kernels'
    /// guard against a dispatch larger than its image.
    pub vertex_capacity: u32,
    /// The medium the camera is in (shaders/shared/media.wgsl).
    pub camera_medium: u32,
    /// The camera at each motion key (scene::motion), read by kernels of moving scenes only.
    pub motion: [GpuCameraKey; crate::scene::motion::MAX_MOTION_KEYS],
}

/// An instance of a mesh (shaders/shared/instances.wgsl Instance, 112 bytes), in the frame
/// buffer after `GpuFrame`; an affine map's rows: x' = dot(row.xyz, p) + row.w.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuInstance {
    pub world_from_mesh: [[f32; 4]; 3],
    pub mesh_from_world: [[f32; 4]; 3],
    /// The triangle id of its first triangle: ids below `GpuFrame::triangle_count` are the flat
    /// triangles', then each instance's follow in turn.
    pub first_triangle: u32,
    /// Its mesh's first triangle, from `GpuFrame::mesh_triangles` (and `mesh_uvs`) on.
    pub mesh_first: u32,
    /// The root node of its mesh's BVH.
    pub mesh_root: u32,
    /// 1 if its transform changes during the shutter.
    pub moves: u32,
}

/// Metropolis settings on the GPU (read-only storage, 80 bytes); see `mlt::MltSettings`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuMltParams {
    pub chains: u32,
    /// Primary-sample dimensions stored per chain.
    pub state_dims: u32,
    /// Probability of a large step.
    pub large_step: f32,
    /// Kelemen's small-step sizes, in [0,1) units of a primary sample.
    pub small_lo: f32,
    pub small_hi: f32,
    /// ln(small_hi / small_lo), and the same for the film's x and y steps.
    pub small_log_ratio: f32,
    pub film_log_ratio_x: f32,
    pub film_log_ratio_y: f32,
    /// Small-step sizes of the film dimensions (a pixel scale, in [0,1) units of the film).
    pub film_lo_x: f32,
    pub film_hi_x: f32,
    pub film_lo_y: f32,
    pub film_hi_y: f32,
    /// Probability that a small step moves the camera stream only (bidirectional sampler).
    pub lens_step: f32,
    /// 1: Kelemen's weighting of large steps.
    pub large_weighting: u32,
    /// 1 / the bootstrap's b: scales I for the large-step sums.
    pub lum_scale: f32,
    /// Scales the bootstrap's per-length luminance sums (1 / the scene's splat radiance).
    pub tally_scale: f32,
    /// Restarts so far (each has its own bootstrap and chain keys).
    pub epoch: u32,
    /// Largest small step of a moving scene's time (a fraction of the shutter); 0: small steps
    /// keep the time.
    pub time_hi: f32,
    /// ln(time_hi / smallest time step).
    pub time_log_ratio: f32,
    /// 1: paths of one segment are rendered apart, into the film's second half, and no chain
    /// takes them (shaders/mlt_start.wgsl MODE_DIRECT).
    pub direct_emission: u32,
    /// Greater than 0: this epoch's bootstrap is a sampler of the image, and its splats carry
    /// this factor (src/mlt/lengths.rs `Lengths::begin_epoch`); 0: it only estimates b.
    pub bootstrap_scale: f32,
    /// Where the bootstrap's part of the film starts, pixels.
    pub bootstrap_first_pixel: u32,
}

/// Per path length, what the Metropolis splats are weighted by (shaders/shared/mlt.wgsl
/// `LengthWeights`); refreshed as the render runs.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuLengthWeights {
    /// b_k / (share_k b_0): the length's pooled b over its share of the chains, in units of the
    /// bootstrap's b.
    pub splat_weight: f32,
    /// p_large b_k with Kelemen's weighting (else 0), plus `bootstrap_density`.
    pub large_density: f32,
    /// Factor on the small-step sizes of the path dimensions (adaptive mutation size).
    pub small_scale: f32,
    /// The epoch's bootstrap paths per mutation of the length's chains, times b_k; 0 where the
    /// bootstrap is not in the image.
    pub bootstrap_density: f32,
}

/// One Metropolis chain's current path and counters (80 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuChain {
    /// Film position of the current path, [0,1)^2.
    pub film_x: f32,
    pub film_y: f32,
    /// Luminance of F (the scalar contribution I); 0 when the path carries nothing.
    pub lum: f32,
    pub iteration: u32,
    /// F, linear RGB; w unused.
    pub f: [f32; 4],
    pub accepted: u32,
    pub rejected_run: u32,
    pub longest_rejected_run: u32,
    pub large_accepted: u32,
    /// Sums over iterations of I after the iteration, of I^2, and of I after times I before.
    pub lum_sum: f32,
    pub lum_sq_sum: f32,
    pub lum_lag_sum: f32,
    /// The chain's path length (bidirectional sampler), else 0.
    pub segments: u32,
    /// Primary-sample dimensions the chain stores; later ones are fresh for every proposal.
    pub stored_dims: u32,
    pub _pad: [u32; 3],
}

/// The path tracer's per-dispatch parameters (shaders/pt.wgsl `Pass`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct PtPass {
    /// Index of the dispatch's first sample, per pixel.
    pub first_sample: u32,
    /// Samples per pixel in this dispatch.
    pub samples: u32,
    /// The dispatch covers pixels first_pixel .. first_pixel + pixel_count.
    pub first_pixel: u32,
    pub pixel_count: u32,
}

/// The bidirectional path tracer's per-dispatch parameters (shaders/bdpt.wgsl `Pass`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct BdptPass {
    /// As `PtPass`.
    pub first_sample: u32,
    pub samples: u32,
    pub first_pixel: u32,
    pub pixel_count: u32,
    /// Light-tracing splats are multiplied by this before the film's fixed-point scale.
    pub splat_scale: f32,
    /// Diagnostics: only strategies with this s (>= 0), this t (>= 0), without MIS weights (1).
    pub only_s: i32,
    pub only_t: i32,
    pub unweighted: u32,
}

/// The per-dispatch parameters of shaders/mlt_start.wgsl (`Pass`): bootstrap paths, chain
/// starts or direct emission.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct StartPass {
    /// Index of the dispatch's first bootstrap path (chain, pixel).
    pub first: u32,
    /// Paths (chains, pixels) in this dispatch.
    pub count: u32,
    /// `START_BOOTSTRAP`, `START_CHAINS`, `START_DIRECT` or `START_FOLD`.
    pub mode: u32,
    /// `START_DIRECT`: the sample number in every pixel.
    pub sample: u32,
    /// Bidirectional sampler: where the bootstrap paths' strategies start in the resampling
    /// buffer, words.
    pub strategies: u32,
}

/// `StartPass::mode`: bootstrap paths (mlt_start.wgsl MODE_BOOTSTRAP).
pub const START_BOOTSTRAP: u32 = 0;
/// `StartPass::mode`: chains replay their bootstrap paths.
pub const START_CHAINS: u32 = 1;
/// `StartPass::mode`: one sample of direct emission in every pixel (MODE_DIRECT).
pub const START_DIRECT: u32 = 2;
/// `StartPass::mode`: the bootstrap's film is added to the chains' and cleared, per pixel
/// (MODE_FOLD).
pub const START_FOLD: u32 = 3;

/// A Metropolis step's per-dispatch parameters (shaders/mlt_step.wgsl `Pass`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct StepPass {
    /// Iterations per chain in this dispatch.
    pub iterations: u32,
    /// The dispatch runs chains first_chain .. first_chain + chain_count.
    pub first_chain: u32,
    pub chain_count: u32,
}

/// The display kernel's parameters (shaders/view_tonemap.wgsl `Display`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct DisplayParams {
    /// Image size, pixels.
    pub width: u32,
    pub height: u32,
    /// Metropolis: film units to pixel values.
    pub film_scale: f32,
    /// The added fixed-point film (bdpt's splats, Metropolis' direct emission): film
    /// units to pixel values, and where its pixels start in its buffer.
    pub splat_scale: f32,
    pub splat_first_pixel: u32,
    /// The Metropolis film's second part (the epoch's bootstrap): film units to pixel values
    /// (0: none), and where its pixels start in the film.
    pub part_scale: f32,
    pub part_first_pixel: u32,
    /// 2^exposure.
    pub exposure_scale: f32,
    /// `ToneCurve::index`.
    pub curve: u32,
    /// Path tracer: samples of every pixel; pixels below `sweep_pixels` have one more.
    pub samples: u32,
    pub sweep_pixels: u32,
}

#[cfg(test)]
mod tests {
    use super::pack_normal;
    use glam::Vec3;

    /// The decoding of shaders/shared/scene.wgsl's `unpack_normal`, in f32 as there.
    fn unpack(p: u32) -> Vec3 {
        let snorm = |h: u32| ((h as u16 as i16) as f32 / 32767.0).max(-1.0);
        let (x, y) = (snorm(p & 0xffff), snorm(p >> 16));
        let mut n = Vec3::new(x, y, 1.0 - x.abs() - y.abs());
        if n.z < 0.0 {
            let sign = |v: f32| if v >= 0.0 { 1.0 } else { -1.0 };
            n = Vec3::new((1.0 - y.abs()) * sign(x), (1.0 - x.abs()) * sign(y), n.z);
        }
        n.normalize()
    }

    #[test]
    fn packed_normals_round_trip_within_their_quantization() {
        // Axes exactly; other directions within 1e-4 rad (16-bit steps of 3e-5 over the octahedron).
        for axis in [Vec3::X, Vec3::Y, Vec3::Z, -Vec3::X, -Vec3::Y, -Vec3::Z] {
            assert_eq!(unpack(pack_normal(axis)), axis);
        }
        let mut worst = 0.0f32;
        for i in 0..20000 {
            // A Fibonacci sphere: directions everywhere, both hemispheres and the seams.
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / 20000.0;
            let phi = i as f32 * 2.399_963;
            let r = (1.0 - z * z).sqrt();
            let n = Vec3::new(r * phi.cos(), r * phi.sin(), z);
            // The chord, not acos of the dot product, which f32 resolves only to 3e-4 rad.
            worst = worst.max((unpack(pack_normal(n)) - n).length());
        }
        assert!(worst < 1e-4, "worst angular error {worst} rad");
    }
}
