// The scene as every kernel sees it: the structs of src/layout.rs and their bindings 0-7
// (textures.wgsl adds 13-15 and 55-57; mlt.wgsl has 6). Kernels add their own bindings 8-12.

struct Frame {
    camera: CameraKey,         // the camera of a static scene (at shutter open in a moving one)
    width: u32,                // pixels
    height: u32,               // pixels
    max_depth: u32,            // path segments, the camera segment included
    rr_depth: u32,             // Russian roulette from this many segments on; 0: off
    seed: u32,
    light_count: u32,
    motion_keys: u32,          // keys in `motion`; 0: a static scene
    triangle_count: u32,       // flat (not instanced) triangles per motion key
    scene_extent: f32,         // bounding-box diagonal, meters
    scene_center_x: f32,       // center of the bounding box, meters
    scene_center_y: f32,
    scene_center_z: f32,
    bvh_time_segments: u32,    // BVH trees, one per time segment of a moving scene (motion.wgsl)
    tree_nodes: u32,           // pair nodes per tree (BvhPair)
    instance_count: u32,       // instances of meshes stored once (instances.wgsl); 0: none
    tlas_root: u32,            // the first pair of the top-level BVH over the instances
    mesh_triangles: u32,       // where the instanced meshes' triangles start (and their shading)
    mesh_uvs: u32,             // where their texture coordinates start
    vertex_capacity: u32,      // bdpt's subpath vertices the path_vertices image holds (bdpt.wgsl)
    camera_medium: u32,        // the medium the camera is in (media.wgsl)
    motion: array<CameraKey, 16>,   // the camera at each motion key (src/scene/motion.rs
                                    // MAX_MOTION_KEYS); read by motion.wgsl
    instances: array<Instance>,     // instance_count per motion key, every key's in turn
}

// An instance of a mesh: its affine maps as rows (x' = dot(row.xyz, p) + row.w).
struct Instance {
    world_from_mesh: array<vec4<f32>, 3>,
    mesh_from_world: array<vec4<f32>, 3>,
    first_triangle: u32,       // the id of its first triangle (ids below triangle_count: flat)
    mesh_first: u32,           // its mesh's first triangle, from mesh_triangles (mesh_uvs) on
    mesh_root: u32,            // the root node of its mesh's BVH
    moves: u32,                // 1: its transform changes during the shutter
}

// A pinhole camera: its image is the rectangle forward +- right +- up.
struct CameraKey {
    position: vec4<f32>,       // meters; w: at a motion key, its time (a fraction of the shutter)
    right: vec4<f32>,          // scaled: the image's right edge is at forward + right
    up: vec4<f32>,             // scaled: the image's top edge is at forward + up
    forward: vec4<f32>,        // unit
}

// An interior BVH node with both children's boxes (src/layout.rs BvhPair): a child is a pair of
// its tree (count 0) or a leaf (count PAIR_LEAF | its triangles, from `left` or `right`).
struct BvhPair {
    left_min: vec3<f32>,
    left: u32,
    left_max: vec3<f32>,
    right: u32,
    right_min: vec3<f32>,
    left_count: u32,
    right_max: vec3<f32>,
    right_count: u32,
}

const PAIR_LEAF: u32 = 0x80000000u;

struct Triangle {
    p0: vec4<f32>,             // world space, meters; w unused
    p1: vec4<f32>,
    p2: vec4<f32>,
}

struct Shading {
    n0: u32,                   // unit shading normals at the vertices, octahedral (unpack_normal)
    n1: u32,
    n2: u32,
    material: u32,
    light_area_pdf: f32,       // light-sampling probability per m² on this triangle; 0: not a light
    _pad0: u32,                // to two texels of the shading image
    _pad1: u32,
    _pad2: u32,
}

// A unit vector from its octahedral encoding in two 16-bit snorms (src/layout.rs, pack_normal).
fn unpack_normal(packed: u32) -> vec3<f32> {
    let e = unpack2x16snorm(packed);
    var n = vec3<f32>(e, 1.0 - abs(e.x) - abs(e.y));
    if n.z < 0.0 {
        let sign_xy = select(vec2<f32>(-1.0), vec2<f32>(1.0), n.xy >= vec2<f32>(0.0));
        n = vec3<f32>((1.0 - abs(n.yx)) * sign_xy, n.z);
    }
    return normalize(n);
}

struct Material {
    base_color: vec4<f32>,     // linear RGB
    specular_color: vec4<f32>, // linear RGB
    emission: vec4<f32>,       // radiance, W/(m² sr), linear RGB
    metallic: f32,
    alpha: f32,                // GGX alpha
    specular: f32,
    ior: f32,
    double_sided: u32,         // 1: emits from both faces; 0: front face only
    transmission: f32,         // share of the base that refracts (dielectric interface)
    roughness: f32,            // perceptual; alpha = roughness^2 (a texture scales it first)
    base_color_texture: u32,   // index into texture_refs (textures.wgsl), NO_TEXTURE: none
    absorption: vec4<f32>,     // inside the volume, 1/m per channel (Beer's law); w unused
    metallic_roughness_texture: u32,
    emissive_texture: u32,
    _pad0: u32,
    _pad1: u32,
}

struct Light {
    source: u32,               // emissive triangle, or punctual light | PUNCTUAL_BIT
    cdf: f32,                  // cumulative pick probability up to and including this entry
    medium: u32,               // the medium it sits in (media.wgsl; src/scene/media.rs)
}

const PUNCTUAL_BIT: u32 = 0x80000000u;

struct PunctualLight {
    position: vec4<f32>,       // meters; w unused
    direction: vec4<f32>,      // unit direction it shines along; w unused
    intensity: vec4<f32>,      // RGB W/sr (point, spot) or W/m^2 (directional); w unused
    kind: u32,                 // 0 point, 1 spot, 2 directional
    cos_inner: f32,            // spot: full intensity inside this cosine
    cos_outer: f32,            // spot: none outside this cosine
    _pad: u32,
}

@group(0) @binding(0) var<storage, read> frame: Frame;
@group(0) @binding(5) var<storage, read> lights: array<Light>;
@group(0) @binding(7) var<storage, read> punctual_lights: array<PunctualLight>;

// BVH nodes, triangles, their shading and the materials are images (src/gpu/data_image.rs):
// lavapipe gathers an image load across lanes where it loops over the lanes for a storage-buffer
// load.
// Texel k is in row k >> DATA_ROW_BITS, rows in layers of 2^DATA_LAYER_ROW_BITS.
const DATA_ROW_BITS: u32 = 12u;
override DATA_LAYER_ROW_BITS: u32;

@group(0) @binding(1) var bvh_nodes: texture_storage_2d_array<rgba32uint, read>;
@group(0) @binding(2) var triangles: texture_storage_2d_array<rgba32uint, read>;

// Where texel k is: column and row in xy, layer in z.
fn data_texel(k: u32) -> vec3<u32> {
    let row = k >> DATA_ROW_BITS;
    return vec3<u32>(k & ((1u << DATA_ROW_BITS) - 1u), row & ((1u << DATA_LAYER_ROW_BITS) - 1u),
                     row >> DATA_LAYER_ROW_BITS);
}

fn bvh_pair(i: u32) -> BvhPair {
    let a = data_texel(4u * i);
    let b = data_texel(4u * i + 1u);
    let c = data_texel(4u * i + 2u);
    let d = data_texel(4u * i + 3u);
    let t0 = textureLoad(bvh_nodes, a.xy, a.z);
    let t1 = textureLoad(bvh_nodes, b.xy, b.z);
    let t2 = textureLoad(bvh_nodes, c.xy, c.z);
    let t3 = textureLoad(bvh_nodes, d.xy, d.z);
    return BvhPair(bitcast<vec3<f32>>(t0.xyz), t0.w, bitcast<vec3<f32>>(t1.xyz), t1.w,
                   bitcast<vec3<f32>>(t2.xyz), t2.w, bitcast<vec3<f32>>(t3.xyz), t3.w);
}

fn triangle_at(i: u32) -> Triangle {
    let a = data_texel(3u * i);
    let b = data_texel(3u * i + 1u);
    let c = data_texel(3u * i + 2u);
    return Triangle(bitcast<vec4<f32>>(textureLoad(triangles, a.xy, a.z)),
                    bitcast<vec4<f32>>(textureLoad(triangles, b.xy, b.z)),
                    bitcast<vec4<f32>>(textureLoad(triangles, c.xy, c.z)));
}

// Texture coordinates (textures.wgsl) are a paged buffer: element i is element i mod 2^bits of
// page i >> bits, each page its own binding, so that a scene is not limited to what one storage
// binding holds (128 MiB on lavapipe). src/scene_gpu.rs chooses the page size and binds page 0 to
// the pages a scene does not use.
override UV_PAGE_BITS: u32;         // 2^bits elements per page
override SCENE_PAGES: u32;          // the most pages any paged array of this scene has

// What shading needs of each triangle, two texels each.
@group(0) @binding(3) var shading: texture_storage_2d_array<rgba32uint, read>;

fn shading_at(i: u32) -> Shading {
    let a = data_texel(2u * i);
    let b = data_texel(2u * i + 1u);
    let x = textureLoad(shading, a.xy, a.z);
    let y = textureLoad(shading, b.xy, b.z);
    return Shading(x.x, x.y, x.z, x.w, bitcast<f32>(y.x), y.y, y.z, y.w);
}

// The materials, seven texels each.
@group(0) @binding(4) var materials: texture_storage_2d_array<rgba32uint, read>;

const MATERIAL_TEXELS: u32 = 7u;

fn material_texel(id: u32, k: u32) -> vec4<u32> {
    let c = data_texel(MATERIAL_TEXELS * id + k);
    return textureLoad(materials, c.xy, c.z);
}

fn material_record(id: u32) -> Material {
    let t3 = material_texel(id, 3u);
    let t4 = material_texel(id, 4u);
    let t6 = material_texel(id, 6u);
    return Material(bitcast<vec4<f32>>(material_texel(id, 0u)), bitcast<vec4<f32>>(material_texel(id, 1u)),
        bitcast<vec4<f32>>(material_texel(id, 2u)), bitcast<f32>(t3.x), bitcast<f32>(t3.y), bitcast<f32>(t3.z),
        bitcast<f32>(t3.w), t4.x, bitcast<f32>(t4.y), bitcast<f32>(t4.z), t4.w,
        bitcast<vec4<f32>>(material_texel(id, 5u)), t6.x, t6.y, t6.z, t6.w);
}
