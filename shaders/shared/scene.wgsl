// The scene as every kernel sees it: the structs of src/layout.rs and their bindings 0-7
// (textures.wgsl adds 13-15; mlt.wgsl has 6). Kernels add their own bindings 8-12.

struct Frame {
    cam_position: vec4<f32>,
    cam_right: vec4<f32>,      // scaled: the image's right edge is at forward + right
    cam_up: vec4<f32>,         // scaled: the image's top edge is at forward + up
    cam_forward: vec4<f32>,
    width: u32,                // pixels
    height: u32,               // pixels
    max_depth: u32,            // path segments, the camera segment included
    rr_depth: u32,             // Russian roulette from this many segments on; 0: off
    seed: u32,
    light_count: u32,
    _pad0: u32,
    _pad1: u32,
    scene_extent: f32,         // bounding-box diagonal, meters
    scene_center_x: f32,       // center of the bounding box, meters
    scene_center_y: f32,
    scene_center_z: f32,
}

struct BvhNode {
    min_x: f32,
    min_y: f32,
    min_z: f32,
    offset: u32,               // interior: right child; leaf: first triangle
    max_x: f32,
    max_y: f32,
    max_z: f32,
    count_axis: u32,           // bits 0-1: split axis; bits 2-31: triangle count (0: interior)
}

struct Triangle {
    p0: vec4<f32>,             // world space, meters; w unused
    p1: vec4<f32>,
    p2: vec4<f32>,
}

struct Shading {
    n0: vec4<f32>,             // unit shading normals at the vertices; w unused
    n1: vec4<f32>,
    n2: vec4<f32>,
    material: u32,
    light_area_pdf: f32,       // light-sampling probability per m² on this triangle; 0: not a light
    _pad0: u32,
    _pad1: u32,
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
@group(0) @binding(1) var<storage, read> bvh_nodes: array<BvhNode>;
@group(0) @binding(2) var<storage, read> triangles: array<Triangle>;
@group(0) @binding(3) var<storage, read> shading: array<Shading>;
@group(0) @binding(4) var<storage, read> materials: array<Material>;
@group(0) @binding(5) var<storage, read> lights: array<Light>;
@group(0) @binding(7) var<storage, read> punctual_lights: array<PunctualLight>;
