//! Scenes: what the renderer knows of a glTF file, in world space.

pub mod animation;
pub mod bvh;
pub mod bvh_pairs;
pub mod features;
mod files;
pub mod instances;
mod load;
pub mod media;
pub mod motion;
mod textures;
mod validate;

pub use load::{load, LoadOptions, MAX_COORDINATE, MAX_EMISSION};
pub use validate::MIN_YFOV;

use glam::Vec3;
use std::path::PathBuf;

/// A triangle in world space, with the front face given by its counter-clockwise winding.
#[derive(Clone, Copy, Debug)]
pub struct Triangle {
    /// Vertex positions, in meters (scene units).
    pub p: [Vec3; 3],
    /// Shading normals at the vertices, unit length (the geometric normal where the mesh has none).
    pub n: [Vec3; 3],
    pub material: u32,
}

impl Triangle {
    /// Unnormalized geometric normal: its length is twice the area, its side the front face.
    pub fn cross(&self) -> Vec3 {
        (self.p[1] - self.p[0]).cross(self.p[2] - self.p[0])
    }
    pub fn area(&self) -> f32 {
        0.5 * self.cross().length()
    }
}

/// glTF 2.0 metallic-roughness material (spec Appendix B) with KHR_materials_specular and
/// KHR_materials_emissive_strength.
#[derive(Clone, Debug)]
pub struct Material {
    pub name: String,
    /// Base color, linear RGB in [0,1]: the diffuse albedo of dielectrics, F0 of metals.
    pub base_color: Vec3,
    /// 0: dielectric, 1: metal; in between a linear blend.
    pub metallic: f32,
    /// Perceptual roughness in [0,1]; the GGX alpha is its square.
    pub roughness: f32,
    /// KHR_materials_specular specularFactor (0 makes the dielectric purely Lambertian).
    pub specular: f32,
    /// KHR_materials_specular specularColorFactor, linear RGB.
    pub specular_color: Vec3,
    /// Index of refraction of the dielectric layer (KHR_materials_ior, default 1.5).
    pub ior: f32,
    /// Emitted radiance, linear RGB in W/(m² sr) (emissiveFactor × emissive strength).
    pub emission: Vec3,
    /// Emits from both faces when true; from the front (counter-clockwise) face only otherwise.
    pub double_sided: bool,
    /// KHR_materials_transmission: the share of the dielectric base that refracts, as a smooth
    /// interface between air and the IOR (closed meshes act as solid glass).
    pub transmission: f32,
    /// KHR_materials_volume: absorption coefficient inside the mesh, 1/m per channel,
    /// -ln(attenuationColor) / attenuationDistance (0 without the extension).
    pub absorption: Vec3,
    /// Multiplies base_color (sRGB-encoded RGB).
    pub base_color_texture: Option<TextureRef>,
    /// Roughness times G, metallic times B (linear).
    pub metallic_roughness_texture: Option<TextureRef>,
    /// Multiplies emission (sRGB-encoded RGB).
    pub emissive_texture: Option<TextureRef>,
}

/// How a texture coordinate outside [0,1] maps back (glTF sampler wrapS/wrapT).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wrap {
    Repeat,
    Clamp,
    Mirror,
}

/// A material's use of an image: which image, how it is sampled, and where.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TextureRef {
    /// Index into `Scene::images`.
    pub image: u32,
    pub wrap: [Wrap; 2],
    /// Nearest texel (glTF magFilter NEAREST), else bilinear.
    pub nearest: bool,
    /// TEXCOORD_0 or TEXCOORD_1.
    pub texcoord: u32,
    /// KHR_texture_transform as a 2x3 affine map of (u, v, 1); identity without it.
    pub transform: [[f32; 3]; 2],
}

/// A decoded image: 8-bit RGBA rows from the top.
#[derive(Clone, Debug)]
pub struct TextureImage {
    pub name: String,
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

impl Material {
    /// The glTF default material (spec 3.9.6): white, fully metallic, fully rough.
    pub fn gltf_default() -> Self {
        Material {
            name: "(default)".into(),
            base_color: Vec3::ONE,
            metallic: 1.0,
            roughness: 1.0,
            specular: 1.0,
            specular_color: Vec3::ONE,
            ior: 1.5,
            emission: Vec3::ZERO,
            double_sided: false,
            transmission: 0.0,
            absorption: Vec3::ZERO,
            base_color_texture: None,
            metallic_roughness_texture: None,
            emissive_texture: None,
        }
    }

    pub fn textures(&self) -> impl Iterator<Item = &TextureRef> {
        [&self.base_color_texture, &self.metallic_roughness_texture, &self.emissive_texture].into_iter().flatten()
    }
    /// Emits anywhere (a texture can only scale the factor down, never light a black factor).
    pub fn is_emissive(&self) -> bool {
        self.emission.max_element() > 0.0
    }
}

/// A KHR_lights_punctual light: a delta light, sampled by light sampling only.
#[derive(Clone, Debug)]
pub struct PunctualLight {
    pub kind: PunctualKind,
    /// World position, meters (unused for directional lights).
    pub position: Vec3,
    /// Unit direction the light shines along (the node's -z).
    pub direction: Vec3,
    /// color x intensity, taken as radiometric: radiant intensity W/sr (point, spot) or
    /// irradiance W/m² (directional). glTF's candela and lux are used as these units directly.
    pub intensity: Vec3,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PunctualKind {
    Point,
    /// Cosines of the inner and outer cone angles (full intensity inside, none outside).
    Spot {
        cos_inner: f32,
        cos_outer: f32,
    },
    Directional,
}

/// A pinhole camera.
#[derive(Clone, Debug)]
pub struct Camera {
    pub name: String,
    pub position: Vec3,
    /// Unit vectors of the camera frame in world space (right-handed: forward = -z of the camera).
    pub forward: Vec3,
    pub up: Vec3,
    pub right: Vec3,
    /// Vertical field of view, in radians.
    pub yfov: f32,
    /// Width / height, when the file gives one.
    pub aspect: Option<f32>,
}

pub struct Scene {
    pub path: PathBuf,
    /// The world-space triangles of the nodes that are not instances.
    pub triangles: Vec<Triangle>,
    /// The meshes that repeat, stored once, and their instances.
    pub instancing: instances::Instancing,
    pub materials: Vec<Material>,
    pub camera: Camera,
    pub lights: Vec<PunctualLight>,
    pub images: Vec<TextureImage>,
    /// Per triangle, per corner: (u, v) of TEXCOORD_0 then of TEXCOORD_1 (zero where absent).
    /// Empty when no material uses a texture.
    pub uvs: Vec<[[f32; 4]; 3]>,
    /// Things that were ignored or guessed while loading, one line each.
    pub warnings: Vec<String>,
    /// Triangles dropped because they had no area.
    pub degenerate_triangles: usize,
    /// The file's animations, and the one that posed the scene with its time (seconds).
    pub animations: Vec<animation::Animation>,
    pub posed_by: Option<(usize, f32)>,
    /// A hash of what the scene was loaded from (the glTF, its buffers, its decoded images):
    /// shards of one render must agree on it (`shard.rs`).
    pub content_hash: u64,
    /// How the scene moves while the shutter is open; None for a static scene.
    pub motion: Option<motion::Motion>,
}

/// FNV-1a over 64-bit words (the tail zero-padded): a stable hash of a scene's bytes, the same
/// on every host and version; it tells scenes apart, it does not guard against tampering.
#[derive(Clone, Copy, Debug)]
pub struct ContentHash(pub u64);

impl Default for ContentHash {
    fn default() -> Self {
        ContentHash(0xcbf2_9ce4_8422_2325)
    }
}

impl ContentHash {
    pub fn add(&mut self, bytes: &[u8]) {
        let mut words = bytes.chunks_exact(8);
        for w in &mut words {
            self.word(u64::from_le_bytes(w.try_into().unwrap()));
        }
        let mut tail = [0u8; 8];
        tail[..words.remainder().len()].copy_from_slice(words.remainder());
        self.word(u64::from_le_bytes(tail));
        // The length, so that trailing zeros and the split into parts count.
        self.word(bytes.len() as u64);
    }

    fn word(&mut self, w: u64) {
        self.0 = (self.0 ^ w).wrapping_mul(0x0000_0100_0000_01b3);
    }
}

/// Axis-aligned bounds of triangles (empty: +inf, -inf).
pub fn bounds_of(triangles: &[Triangle]) -> (Vec3, Vec3) {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for p in triangles.iter().flat_map(|t| t.p) {
        lo = lo.min(p);
        hi = hi.max(p);
    }
    (lo, hi)
}

impl Scene {
    /// Axis-aligned bounds of all triangles and instances, at every motion key.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let (mut lo, mut hi) = bounds_of(&self.triangles);
        let (a, b) = self.instancing.bounds_of(&self.instancing.instances);
        (lo, hi) = (lo.min(a), hi.max(b));
        for key in self.motion.iter().flat_map(|m| &m.keys) {
            let (a, b) = bounds_of(&key.triangles);
            let (c, d) = self.instancing.bounds_of(&key.instances);
            (lo, hi) = (lo.min(a).min(c), hi.max(b).max(d));
        }
        (lo, hi)
    }

    /// Every material a triangle uses, flat or instanced.
    pub fn used_materials(&self) -> std::collections::HashSet<u32> {
        let meshes = self.instancing.meshes.iter().flat_map(|m| &m.triangles);
        self.triangles.iter().chain(meshes).map(|t| t.material).collect()
    }

    /// Whether anything emits: an emissive triangle or a punctual light with intensity.
    pub fn has_light(&self) -> bool {
        self.emissive_triangle_count() > 0 || self.lights.iter().any(|l| l.intensity.max_element() > 0.0)
    }

    pub fn emissive_triangle_count(&self) -> usize {
        self.triangles.iter().filter(|t| self.materials[t.material as usize].is_emissive()).count()
    }
}
