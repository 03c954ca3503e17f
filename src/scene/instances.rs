//! Instancing: a glTF mesh that several nodes draw is stored once, in its own space, and each
//! node that draws it is an instance with a transform. On the GPU each mesh has its own BVH and
//! a top-level BVH holds the instances (src/scene_gpu.rs, shaders/shared/instances.wgsl).
//!
//! Only meshes that repeat are instanced; a mesh drawn once is flattened into the scene's world-
//! space triangles, whose single BVH traces faster. Meshes that emit stay flat too, so that the
//! light table keeps one entry per emissive triangle in world space (pbrt-v4 refuses area lights
//! in instances for the same reason), and so do the instances of a mirroring or singular
//! transform, whose front faces the flattening fixes (load.rs).

use super::Triangle;
use glam::{Mat4, Vec3};

/// A mesh stored once: its triangles in its own space (the glTF mesh's), their texture
/// coordinates (as `Scene::uvs`; empty when no material uses a texture) and their bounds.
#[derive(Clone, Debug)]
pub struct Mesh {
    pub name: String,
    pub triangles: Vec<Triangle>,
    pub uvs: Vec<[[f32; 4]; 3]>,
    pub bounds: (Vec3, Vec3),
}

/// A node's use of a mesh: world from mesh space, an affine map with a positive determinant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Instance {
    pub mesh: u32,
    pub world_from_mesh: Mat4,
}

/// The meshes that repeat, and their instances at shutter open in the loader's node order (a
/// moving scene's keys hold them at each key, in the same order).
#[derive(Clone, Debug, Default)]
pub struct Instancing {
    pub meshes: Vec<Mesh>,
    pub instances: Vec<Instance>,
}

/// The eight corners of a box.
pub fn corners((lo, hi): (Vec3, Vec3)) -> [Vec3; 8] {
    std::array::from_fn(|i| Vec3::select(glam::BVec3::new(i & 1 != 0, i & 2 != 0, i & 4 != 0), hi, lo))
}

impl Instancing {
    /// The corners of instance `i`'s mesh bounds in world space: their hull holds every point of
    /// the instance, and a blend of two poses moves them as it moves the mesh's vertices.
    pub fn world_corners(&self, instance: &Instance) -> [Vec3; 8] {
        corners(self.meshes[instance.mesh as usize].bounds).map(|c| instance.world_from_mesh.transform_point3(c))
    }

    /// World-space bounds of `instances` (empty: +inf, -inf).
    pub fn bounds_of(&self, instances: &[Instance]) -> (Vec3, Vec3) {
        instances
            .iter()
            .flat_map(|i| self.world_corners(i))
            .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| (lo.min(p), hi.max(p)))
    }

    /// Triangles the instances draw, counting each instance's own.
    pub fn drawn_triangles(&self) -> usize {
        self.instances.iter().map(|i| self.meshes[i.mesh as usize].triangles.len()).sum()
    }

    /// Triangles stored: each mesh's once.
    pub fn stored_triangles(&self) -> usize {
        self.meshes.iter().map(|m| m.triangles.len()).sum()
    }

    /// Instance `i`'s triangles in world space, in its mesh's order (tests, and the host's view
    /// of the drawn scene).
    pub fn world_triangles(&self, instance: &Instance) -> Vec<Triangle> {
        let m = instance.world_from_mesh;
        let normal = glam::Mat3::from_mat4(m).inverse().transpose();
        self.meshes[instance.mesh as usize]
            .triangles
            .iter()
            .map(|t| Triangle {
                p: t.p.map(|p| m.transform_point3(p)),
                n: t.n.map(|n| (normal * n).normalize_or_zero()),
                material: t.material,
            })
            .collect()
    }
}
