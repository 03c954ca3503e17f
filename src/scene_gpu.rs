//! A scene on the GPU: BVH, triangles, shading data, materials and the light table, in the
//! layouts of src/layout.rs, bound by the names of shaders/shared/scene.wgsl.

use crate::gpu::{Buffer, Context, DataImage, DataLayout, GpuError, GpuResult, ImageBinding, TEXEL_BYTES};
use crate::layout::{
    pack_normal, BvhPair, GpuCameraKey, GpuFrame, GpuInstance, GpuLight, GpuMaterial, GpuPunctual, GpuShading,
    GpuTextureRef, GpuTriangle, GpuTriangleUv, NO_TEXTURE, PUNCTUAL_BIT,
};
use crate::scene::bvh::{self, Bvh};
use crate::scene::bvh_pairs::{pair_count, pairs};
use crate::scene::media::{MediumFinder, NO_MEDIUM};
use crate::scene::motion::{Motion, MAX_MOTION_KEYS};
use crate::scene::{features::Features, PunctualKind, PunctualLight, Scene, Wrap};
use crate::two_level::{self, DrawnTriangle, TwoLevel};
use std::sync::Arc;

/// The smallest GGX alpha used: below it the distribution's peak overflows what f32 sampling
/// resolves (perfectly smooth surfaces are delta lobes, handled separately). Also MIN_ALPHA in
/// shaders/shared/textures.wgsl.
const MIN_ALPHA: f32 = 1e-3;

/// The paged arrays (shaders/shared/scene.wgsl): their page bindings by name, as the WGSL
/// declares them, and the override that holds their page size. Paged to lift the 128 MiB one
/// binding holds on lavapipe; only the texture coordinates are paged buffers now, the rest of
/// what is indexed by node or triangle are data images (gpu::DataImage).
struct PagedArray {
    names: &'static [&'static str],
    page_bits_override: &'static str,
}

/// Page size, as a power of two of elements, for elements of `size` bytes in pages of at most
/// `page_bytes`.
fn page_bits(size: usize, page_bytes: u64) -> u32 {
    (page_bytes / size as u64).max(1).ilog2().min(31)
}

const UVS: PagedArray = PagedArray {
    names: &["triangle_uvs", "triangle_uvs_1", "triangle_uvs_2", "triangle_uvs_3"],
    page_bits_override: "UV_PAGE_BITS",
};

/// An array indexed by triangle or node in pages of 2^page_bits elements, each its own binding.
pub struct Paged {
    pub pages: Vec<Buffer>,
    page_bits: u32,
    array: &'static PagedArray,
}

impl Paged {
    /// Uploads `data` in the largest pages of at most `page_bytes` bytes.
    fn upload<T: bytemuck::Pod>(
        ctx: &Arc<Context>,
        array: &'static PagedArray,
        data: &[T],
        page_bytes: u64,
    ) -> GpuResult<Self> {
        let page_bits = page_bits(std::mem::size_of::<T>(), page_bytes);
        let pages = data.len().div_ceil(1 << page_bits);
        if pages > array.names.len() {
            return Err(GpuError::Limit(format!(
                "the scene needs {pages} pages of {} {} ({} bytes each) on {}; at most {} are bound",
                1u64 << page_bits,
                array.names[0],
                std::mem::size_of::<T>(),
                ctx.info.name,
                array.names.len()
            )));
        }
        let pages = data
            .chunks(1 << page_bits)
            .zip(array.names)
            .map(|(chunk, name)| Buffer::with_data(ctx, name, bytemuck::cast_slice(chunk)))
            .collect::<GpuResult<_>>()?;
        Ok(Paged { pages, page_bits, array })
    }

    /// Every page binding; those past the last page are bound to page 0 (never read).
    fn bindings(&self) -> impl Iterator<Item = (&'static str, &Buffer)> {
        self.array.names.iter().enumerate().map(|(k, &name)| (name, self.pages.get(k).unwrap_or(&self.pages[0])))
    }
}

/// Where a scene's data go: pages of at most `page_bytes` for the paged buffers, and the data
/// images' layout. Tests choose small ones to read across pages and layers.
#[derive(Clone, Copy, Debug)]
pub struct StorageLayout {
    pub page_bytes: u64,
    pub data: DataLayout,
}

impl StorageLayout {
    /// The largest pages and layers the device allows.
    pub fn for_device(ctx: &Context) -> Self {
        StorageLayout { page_bytes: max_page_bytes(ctx), data: DataLayout::for_device(&ctx.info.data_image) }
    }
}

/// Texels per BVH pair node (64 bytes).
const NODE_TEXELS: u64 = std::mem::size_of::<BvhPair>() as u64 / TEXEL_BYTES;

/// The scene's data images, by the names of shaders/shared/scene.wgsl.
const NODE_IMAGE: &str = "bvh_nodes";
const TRIANGLE_IMAGE: &str = "triangles";
const SHADING_IMAGE: &str = "shading";
const MATERIAL_IMAGE: &str = "materials";

pub struct SceneBuffers {
    /// BVH pair nodes (both children's boxes), four texels each.
    pub nodes: DataImage,
    /// Triangle positions, three texels each.
    pub triangles: DataImage,
    /// Triangles' normals, materials and light-sampling densities, two texels each.
    pub shading: DataImage,
    /// Seven texels each.
    pub materials: DataImage,
    data_layout: DataLayout,
    pub lights: Buffer,
    pub punctual: Buffer,
    /// Texture coordinates per triangle (a one-entry placeholder without textures).
    pub uvs: Paged,
    pub texture_refs: Buffer,
    pub texels: Buffer,
    pub light_count: u32,
    /// The medium the camera is in at shutter open (scene::media).
    pub camera_medium: u32,
    /// The BVH of the flat (not instanced) triangles.
    pub bvh: Bvh,
    /// The instances' meshes, BVHs and records; None without instances.
    pub two_level: Option<TwoLevel>,
    /// Trees of the BVH, one per time segment of a moving scene (scene::motion); 1 if static.
    pub bvh_time_segments: u32,
    /// Pair nodes per tree of `bvh` (bvh_pairs), as the node image holds them.
    pub tree_pairs: u32,
    pub features: Features,
    /// Bounding-box diagonal, meters.
    pub extent: f32,
    /// Bounding-box center, meters.
    pub center: [f32; 3],
    /// The radiance scale of bdpt's light-tracing splats (see `splat_radiance`).
    pub splat_radiance: f32,
}

/// The radiance scale of the light-tracing splats: the brightest emitter's luminance (area
/// lights' radiance; punctual lights' intensity as radiance at 1% of the scene's size). With
/// 2^24 film units per unit of it, a splat resolves 6e-8 of it (rounded without bias) and a
/// pixel holds 1e12 of it.
fn splat_radiance(scene: &Scene, extent: f32) -> f32 {
    let extent = extent.max(1e-30);
    let area = scene.materials.iter().map(|m| crate::film::luminance(m.emission.into())).fold(0.0, f64::max);
    let punctual = scene
        .lights
        .iter()
        .map(|l| crate::film::luminance(l.intensity.into()) / (0.01 * extent as f64).powi(2))
        .fold(0.0, f64::max);
    let scale = area.max(punctual);
    if scale.is_finite() && scale > 0.0 {
        scale as f32
    } else {
        1.0
    }
}

/// Emitted power (luminance, W) of a punctual light; a directional one is taken over the disk of
/// the scene's bounding sphere (radius `radius`), as pbrt does.
fn punctual_power(l: &PunctualLight, radius: f32) -> f64 {
    use std::f64::consts::PI;
    let i = crate::film::luminance(l.intensity.into());
    match l.kind {
        PunctualKind::Point => 4.0 * PI * i,
        // pbrt-v4's approximation of the cone's solid angle with a smooth edge.
        PunctualKind::Spot { cos_inner, cos_outer } => 2.0 * PI * (1.0 - 0.5 * (cos_inner + cos_outer) as f64) * i,
        PunctualKind::Directional => PI * (radius as f64).powi(2) * i,
    }
}

/// Power-proportional light table over emissive triangles (in BVH order) and punctual lights,
/// and each triangle's probability of being picked. A moving triangle's power is that of its
/// mean area over the motion keys.
fn light_table(scene: &Scene, order: &[u32], radius: f32, media: Option<&MediumFinder>) -> (Vec<GpuLight>, Vec<f64>) {
    let medium_of = |source: u32| {
        let Some(media) = media else { return NO_MEDIUM };
        if source & PUNCTUAL_BIT == 0 {
            let t = order[source as usize] as usize;
            let p = scene.triangles[t].p;
            return media.medium_at((p[0] + p[1] + p[2]) / 3.0, Some(t));
        }
        let light = &scene.lights[(source & !PUNCTUAL_BIT) as usize];
        if light.kind == PunctualKind::Directional {
            return NO_MEDIUM;
        }
        media.medium_at(light.position, None)
    };
    let mut power = Vec::new();
    for (k, &t) in order.iter().enumerate() {
        let tri = &scene.triangles[t as usize];
        let m = &scene.materials[tri.material as usize];
        if m.is_emissive() {
            let sides = if m.double_sided { 2.0 } else { 1.0 };
            let area = scene.motion.as_ref().map_or(tri.area(), |motion| motion.mean_area(t as usize));
            let p = crate::film::luminance(m.emission.into()) * area as f64 * std::f64::consts::PI * sides;
            if p > 0.0 {
                power.push((k as u32, p));
            }
        }
    }
    for (i, l) in scene.lights.iter().enumerate() {
        let p = punctual_power(l, radius);
        if p > 0.0 {
            power.push((PUNCTUAL_BIT | i as u32, p));
        }
    }
    let total: f64 = power.iter().map(|(_, p)| p).sum();
    let mut pick = vec![0f64; order.len()];
    let mut table = Vec::with_capacity(power.len());
    let mut acc = 0.0;
    for (i, &(k, p)) in power.iter().enumerate() {
        acc += p;
        let cdf = if i + 1 == power.len() { 1.0 } else { (acc / total) as f32 };
        table.push(GpuLight { source: k, cdf, medium: medium_of(k) });
        if k & PUNCTUAL_BIT == 0 {
            pick[k as usize] = p / total;
        }
    }
    (table, pick)
}

/// A moving scene's BVH: the topology of the scene at mid-shutter, with the triangles that move
/// (`moves`) apart from the others, and its nodes once per time segment, refitted to bound the
/// triangles over that segment; with the number of segments (`Motion::bvh_time_segments`, fewer
/// where `node_capacity` would not hold them beside `other_nodes`).
fn moving_bvh(
    scene: &Scene,
    motion: &Motion,
    moves: &[bool],
    node_capacity: u64,
    other_nodes: u64,
) -> (Bvh, Vec<BvhPair>, u32) {
    let middle: Vec<_> = scene
        .triangles
        .iter()
        .enumerate()
        .map(|(i, t)| crate::scene::Triangle { p: motion.vertices_at(i, 0.5), ..*t })
        .collect();
    let bvh = bvh::build_split(&middle, moves);
    let capacity = node_capacity.saturating_sub(other_nodes);
    let fit = capacity / pair_count(&bvh.nodes) as u64;
    let segments = (motion.bvh_time_segments() as u64).min(fit).max(1) as u32;
    let span = |s: u32| s as f32 / segments as f32;
    let nodes =
        (0..segments).flat_map(|s| pairs(&bvh::refit(&bvh, &motion.bounds_over(span(s), span(s + 1))))).collect();
    (bvh, nodes, segments)
}

impl SceneBuffers {
    /// Builds the BVH and uploads everything; shared, since every integrator bound to these
    /// buffers keeps them alive.
    pub fn upload(ctx: &Arc<Context>, scene: &Scene) -> GpuResult<Arc<Self>> {
        Self::upload_in(ctx, scene, StorageLayout::for_device(ctx))
    }

    /// As `upload`, in `layout` (tests use small pages and layers).
    pub fn upload_in(ctx: &Arc<Context>, scene: &Scene, layout: StorageLayout) -> GpuResult<Arc<Self>> {
        let page_bytes = layout.page_bytes;
        // Each motion key's triangles follow the first's: element k N + i is triangle i at key k.
        let keys: Vec<&[crate::scene::Triangle]> = match &scene.motion {
            Some(m) => m.keys.iter().map(|k| &k.triangles[..]).collect(),
            None => vec![&scene.triangles[..]],
        };
        let moves: Vec<bool> = match &scene.motion {
            Some(m) => (0..scene.triangles.len()).map(|t| m.moves(t)).collect(),
            None => Vec::new(),
        };
        // The instances' trees follow the flat ones; their size does not depend on where.
        let instanced = !scene.instancing.instances.is_empty();
        let flat_ids = scene.triangles.len() as u64;
        let drawn = flat_ids + scene.instancing.drawn_triangles() as u64;
        if drawn >= 1 << 31 {
            return Err(GpuError::Limit(format!(
                "{} draws {drawn} triangles through its instances; triangle ids hold 2^31",
                scene.path.display()
            )));
        }
        // bdpt's vertex records hold a medium (a material index + 1) in 24 bits (bdpt.wgsl).
        if scene.materials.len() as u64 >= (1 << 24) - 1 {
            return Err(GpuError::Limit(format!(
                "{} has {} materials; vkmlt holds fewer than 2^24 - 1",
                scene.path.display(),
                scene.materials.len()
            )));
        }
        let mut two_level = instanced.then(|| two_level::build(scene, flat_ids as u32));
        if let Some(two) = &two_level {
            // The frame buffer holds the records: one storage binding.
            let bytes = std::mem::size_of::<GpuFrame>() + std::mem::size_of_val(&two.records[..]);
            if bytes as u64 > ctx.info.max_storage_buffer_range {
                return Err(GpuError::Limit(format!(
                    "{} has {} instances, whose records take {bytes} bytes; one storage binding on {} holds {}",
                    scene.path.display(),
                    scene.instancing.instances.len(),
                    ctx.info.name,
                    ctx.info.max_storage_buffer_range
                )));
            }
        }
        let two_level_nodes = two_level.as_ref().map_or(0, |t| t.nodes.len() as u64);
        let (bvh, time_nodes, bvh_time_segments) = match &scene.motion {
            None => (bvh::build(&scene.triangles), None, 1),
            Some(m) => {
                let node_capacity = layout.data.capacity(&ctx.info.data_image) / NODE_TEXELS;
                let (bvh, nodes, segments) = moving_bvh(scene, m, &moves, node_capacity, two_level_nodes);
                (bvh, Some(nodes), segments)
            }
        };
        let mut nodes = time_nodes.unwrap_or_else(|| pairs(&bvh.nodes));
        let tree_pairs = nodes.len() as u32 / bvh_time_segments;
        if let Some(two) = &mut two_level {
            two.place_after(nodes.len() as u32);
        }
        let (lo, hi) = scene.bounds();
        let media = MediumFinder::new(scene);
        let (table, pick) = light_table(scene, &bvh.order, 0.5 * (hi - lo).length(), media.as_ref());
        let v4 = |v: glam::Vec3| [v.x, v.y, v.z, 0.0];
        let moving = scene.motion.is_some();
        let mut tris = Vec::with_capacity(keys.len() * bvh.order.len());
        let mut shading = Vec::with_capacity(keys.len() * bvh.order.len());
        for key in &keys {
            for (k, &t) in bvh.order.iter().enumerate() {
                let tri = &key[t as usize];
                let (mut p0, mut p1) = (v4(tri.p[0]), v4(tri.p[1]));
                // Moving scenes: the light-pick probability, divided by the area at the path's
                // time in the kernel, and whether the triangle moves (motion.wgsl).
                if moving {
                    p0[3] = pick[k] as f32;
                    p1[3] = if moves[t as usize] { 1.0 } else { 0.0 };
                }
                tris.push(GpuTriangle { p0, p1, p2: v4(tri.p[2]) });
                // A missing (zero) vertex normal shades with the face's.
                let face = || (tri.p[1] - tri.p[0]).cross(tri.p[2] - tri.p[0]).normalize_or(glam::Vec3::Z);
                let area = tri.area() as f64;
                shading.push(GpuShading {
                    n: tri.n.map(|n| pack_normal(if n.length_squared() > 0.0 { n } else { face() })),
                    material: tri.material,
                    light_area_pdf: if pick[k] > 0.0 && area > 0.0 { (pick[k] / area) as f32 } else { 0.0 },
                    _pad: [0; 3],
                });
            }
        }
        let (texture_refs, material_textures, texels) = texture_tables(scene);
        let mut uvs: Vec<GpuTriangleUv> = Vec::new();
        if !scene.uvs.is_empty() {
            uvs.extend(bvh.order.iter().map(|&t| GpuTriangleUv { uv: scene.uvs[t as usize] }));
        }
        if let Some(two) = &two_level {
            // The instanced meshes' triangles, shading and texture coordinates after the flat
            // ones (GpuFrame::mesh_triangles, mesh_uvs).
            nodes.extend(&two.nodes);
            tris.extend(&two.triangles);
            shading.extend(&two.shading);
            uvs.extend(&two.uvs);
        }
        if uvs.is_empty() {
            uvs.push(GpuTriangleUv::default());
        }
        let materials: Vec<GpuMaterial> = scene
            .materials
            .iter()
            .zip(&material_textures)
            .map(|(m, &[base_color_texture, metallic_roughness_texture, emissive_texture])| GpuMaterial {
                base_color: v4(m.base_color),
                specular_color: v4(m.specular_color),
                emission: v4(m.emission),
                metallic: m.metallic,
                alpha: (m.roughness * m.roughness).max(MIN_ALPHA),
                specular: m.specular,
                ior: m.ior,
                double_sided: m.double_sided as u32,
                transmission: m.transmission,
                roughness: m.roughness,
                base_color_texture,
                absorption: v4(m.absorption),
                metallic_roughness_texture,
                emissive_texture,
                _pad: [0; 2],
            })
            .collect();
        let light_count = table.len() as u32;
        // As the triangles: every key's lights in turn.
        let light_keys: Vec<&[PunctualLight]> = match &scene.motion {
            Some(m) => m.keys.iter().map(|k| &k.lights[..]).collect(),
            None => vec![&scene.lights[..]],
        };
        let mut punctual: Vec<GpuPunctual> = light_keys
            .iter()
            .flat_map(|lights| lights.iter())
            .map(|l| {
                let (kind, cos_inner, cos_outer) = match l.kind {
                    PunctualKind::Point => (0, 1.0, -1.0),
                    PunctualKind::Spot { cos_inner, cos_outer } => (1, cos_inner, cos_outer),
                    PunctualKind::Directional => (2, 1.0, -1.0),
                };
                GpuPunctual {
                    position: v4(l.position),
                    direction: v4(l.direction),
                    intensity: v4(l.intensity),
                    kind,
                    cos_inner,
                    cos_outer,
                    _pad: 0,
                }
            })
            .collect();
        if punctual.is_empty() {
            punctual.push(GpuPunctual::default());
        }
        let table = if table.is_empty() { vec![GpuLight::default()] } else { table };
        Ok(Arc::new(SceneBuffers {
            nodes: DataImage::upload(ctx, "BVH nodes", bytemuck::cast_slice(&nodes), layout.data)?,
            triangles: DataImage::upload(ctx, "triangles", bytemuck::cast_slice(&tris), layout.data)?,
            shading: DataImage::upload(ctx, "shading", bytemuck::cast_slice(&shading), layout.data)?,
            materials: DataImage::upload(ctx, "materials", bytemuck::cast_slice(&materials), layout.data)?,
            data_layout: layout.data,
            lights: Buffer::with_data(ctx, "lights", bytemuck::cast_slice(&table))?,
            punctual: Buffer::with_data(ctx, "punctual_lights", bytemuck::cast_slice(&punctual))?,
            uvs: Paged::upload(ctx, &UVS, &uvs, page_bytes)?,
            texture_refs: Buffer::with_data(ctx, "texture_refs", bytemuck::cast_slice(&texture_refs))?,
            texels: Buffer::with_data(ctx, "texels", bytemuck::cast_slice(&texels))?,
            light_count,
            camera_medium: media.map_or(NO_MEDIUM, |m| m.medium_at(scene.camera.position, None)),
            bvh,
            two_level,
            bvh_time_segments,
            tree_pairs,
            features: Features::detect(scene),
            extent: (hi - lo).length(),
            center: (0.5 * (hi + lo)).to_array(),
            splat_radiance: splat_radiance(scene, (hi - lo).length()),
        }))
    }

    /// The paged arrays.
    fn paged(&self) -> [&Paged; 1] {
        [&self.uvs]
    }

    /// GPU memory of the scene's buffers, bytes (the instance records, which each frame buffer
    /// holds, counted once).
    pub fn bytes(&self) -> u64 {
        let pages: u64 = self.paged().iter().flat_map(|p| &p.pages).map(Buffer::size).sum();
        let single = [&self.lights, &self.punctual, &self.texture_refs, &self.texels];
        let images: u64 =
            [&self.nodes, &self.triangles, &self.shading, &self.materials].iter().map(|i| i.bytes()).sum();
        pages
            + images
            + single.iter().map(|b| b.size()).sum::<u64>()
            + std::mem::size_of_val(self.instance_records()) as u64
    }

    /// The instance records the frame buffer's tail holds (one placeholder without instances:
    /// the WGSL array may not be empty).
    pub fn instance_records(&self) -> &[GpuInstance] {
        const NONE: &[GpuInstance] = &[GpuInstance {
            world_from_mesh: [[0.0; 4]; 3],
            mesh_from_world: [[0.0; 4]; 3],
            first_triangle: 0,
            mesh_first: 0,
            mesh_root: 0,
            moves: 0,
        }];
        self.two_level.as_ref().map_or(NONE, |t| &t.records[..])
    }

    /// What triangle id `id` (a hit's, a light table entry's) names in the scene.
    pub fn triangle_of(&self, scene: &Scene, id: u32) -> DrawnTriangle {
        match &self.two_level {
            Some(two) if id as usize >= self.bvh.order.len() => two.triangle_of(scene, id),
            _ => DrawnTriangle::Flat(self.bvh.order[id as usize] as usize),
        }
    }

    /// The frame buffer of a render: `frame`, then the instance records.
    pub fn frame_buffer(&self, ctx: &Arc<Context>, frame: &GpuFrame) -> GpuResult<Buffer> {
        let mut bytes = bytemuck::bytes_of(frame).to_vec();
        bytes.extend_from_slice(bytemuck::cast_slice(self.instance_records()));
        let mut b = Buffer::new(ctx, crate::gpu::BufferDesc::constants("frame", bytes.len() as u64))?;
        b.write_mapped(&bytes)?;
        Ok(b)
    }

    /// The scene's bindings, by the names kernels give them.
    pub fn bindings(&self) -> Vec<(&'static str, &Buffer)> {
        let mut all = vec![
            ("lights", &self.lights),
            ("punctual_lights", &self.punctual),
            ("texture_refs", &self.texture_refs),
            ("texels", &self.texels),
        ];
        for paged in self.paged() {
            all.extend(paged.bindings());
        }
        all
    }

    /// The layout the kernels over this scene address data images in.
    pub fn data_layout(&self) -> DataLayout {
        self.data_layout
    }

    /// The scene's data images, by the names kernels give them.
    pub fn images(&self) -> Vec<(&'static str, ImageBinding<'_>)> {
        vec![
            (NODE_IMAGE, self.nodes.binding()),
            (TRIANGLE_IMAGE, self.triangles.binding()),
            (SHADING_IMAGE, self.shading.binding()),
            (MATERIAL_IMAGE, self.materials.binding()),
        ]
    }

    /// The override constants of kernels over this scene: `features` (usually the scene's own)
    /// and the storage layout.
    pub fn constants(&self, features: &Features) -> Vec<(&'static str, f64)> {
        let mut constants = features.constants();
        constants.extend(page_constants(self.paged().map(|p| (p.array, p.page_bits, p.pages.len()))));
        constants.push(("DATA_LAYER_ROW_BITS", self.data_layout.layer_row_bits as f64));
        constants
    }
}

/// The override constants of a page layout: each paged array with its page bits and page count.
fn page_constants(arrays: [(&PagedArray, u32, usize); 1]) -> Vec<(&'static str, f64)> {
    let mut constants: Vec<_> = arrays.iter().map(|(a, bits, _)| (a.page_bits_override, *bits as f64)).collect();
    constants.push(("SCENE_PAGES", arrays.iter().map(|(_, _, pages)| *pages).max().unwrap_or(1) as f64));
    constants
}

/// The storage constants of kernels compiled without a scene: every array in its most pages of
/// 2^page_bits elements, data layers of 2^page_bits rows (`vkmlt::gpu` tests build every kernel
/// with them).
pub fn all_page_constants(page_bits: u32) -> Vec<(&'static str, f64)> {
    let mut constants = page_constants([&UVS].map(|a| (a, page_bits, a.names.len())));
    constants.push(("DATA_LAYER_ROW_BITS", page_bits as f64));
    constants
}

/// The most bytes of one page: what one storage binding (and one allocation) holds.
pub fn max_page_bytes(ctx: &Context) -> u64 {
    ctx.info.max_storage_buffer_range.min(ctx.info.max_allocation_size)
}

/// The texture table (one entry per material texture), each material's indices into it (base
/// color, metallic-roughness, emissive; NO_TEXTURE where it has none), and every image's texels,
/// packed RGBA8.
fn texture_tables(scene: &Scene) -> (Vec<GpuTextureRef>, Vec<[u32; 3]>, Vec<u32>) {
    let mut offsets = Vec::with_capacity(scene.images.len());
    let mut texels: Vec<u32> = Vec::new();
    for image in &scene.images {
        offsets.push(texels.len() as u32);
        texels.extend(image.rgba.chunks_exact(4).map(|t| u32::from_le_bytes([t[0], t[1], t[2], t[3]])));
    }
    let wrap = |w: Wrap| match w {
        Wrap::Repeat => 0u32,
        Wrap::Clamp => 1,
        Wrap::Mirror => 2,
    };
    let mut refs = Vec::new();
    let material_textures = scene
        .materials
        .iter()
        .map(|m| {
            [&m.base_color_texture, &m.metallic_roughness_texture, &m.emissive_texture].map(|t| {
                let Some(t) = t else { return NO_TEXTURE };
                let image = &scene.images[t.image as usize];
                let [r0, r1] = t.transform;
                refs.push(GpuTextureRef {
                    row0: [r0[0], r0[1], r0[2], 0.0],
                    row1: [r1[0], r1[1], r1[2], 0.0],
                    offset: offsets[t.image as usize],
                    width: image.width,
                    height: image.height,
                    flags: wrap(t.wrap[0]) | wrap(t.wrap[1]) << 2 | (t.nearest as u32) << 4 | t.texcoord.min(1) << 5,
                });
                refs.len() as u32 - 1
            })
        })
        .collect();
    let refs = if refs.is_empty() { vec![GpuTextureRef::default()] } else { refs };
    let texels = if texels.is_empty() { vec![0] } else { texels };
    (refs, material_textures, texels)
}

/// Settings shared by every integrator, with their defaults.
#[derive(Clone, Debug)]
pub struct FrameSettings {
    /// Image size, pixels.
    pub width: u32,
    pub height: u32,
    /// Most path segments, the camera segment included (Mitsuba's max_depth). Default 64.
    pub max_depth: u32,
    /// Russian roulette from paths of this many segments on; 0 turns it off. Default 5.
    pub rr_depth: u32,
    pub seed: u32,
}

pub const DEFAULT_MAX_DEPTH: u32 = 64;
pub const DEFAULT_RR_DEPTH: u32 = 5;

pub fn gpu_frame(scene: &Scene, buffers: &SceneBuffers, s: &FrameSettings) -> GpuFrame {
    let half_h = (0.5 * scene.camera.yfov).tan();
    let half_w = half_h * s.width as f32 / s.height as f32;
    let v4 = |v: glam::Vec3, w: f32| [v.x, v.y, v.z, w];
    // The camera's vectors, scaled to the image's edges; the position's w is `time`.
    let camera = |c: &crate::scene::Camera, time: f32| GpuCameraKey {
        position: v4(c.position, time),
        right: v4(c.right * half_w, 0.0),
        up: v4(c.up * half_h, 0.0),
        forward: v4(c.forward, 0.0),
    };
    let mut motion = [GpuCameraKey::default(); MAX_MOTION_KEYS];
    let keys = scene.motion.as_ref().map_or(&[][..], |m| &m.keys[..]);
    for (slot, key) in motion.iter_mut().zip(keys) {
        *slot = camera(&key.camera, key.time);
    }
    GpuFrame {
        camera: camera(&scene.camera, 0.0),
        width: s.width,
        height: s.height,
        max_depth: s.max_depth,
        rr_depth: s.rr_depth,
        seed: s.seed,
        light_count: buffers.light_count,
        motion_keys: keys.len() as u32,
        triangle_count: buffers.bvh.order.len() as u32,
        scene_extent: buffers.extent,
        scene_center: buffers.center,
        bvh_time_segments: buffers.bvh_time_segments,
        tree_nodes: buffers.tree_pairs,
        instance_count: buffers.two_level.as_ref().map_or(0, |t| t.instance_order.len() as u32),
        tlas_root: buffers.bvh_time_segments * buffers.tree_pairs,
        mesh_triangles: keys.len().max(1) as u32 * buffers.bvh.order.len() as u32,
        mesh_uvs: if scene.uvs.is_empty() { 0 } else { buffers.bvh.order.len() as u32 },
        vertex_capacity: 0,
        camera_medium: buffers.camera_medium,
        motion,
    }
}
