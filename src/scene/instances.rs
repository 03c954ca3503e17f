//! Instancing: a glTF mesh that several nodes draw is stored once, in its own space, and each
//! node that draws it is an instance with a transform. On the GPU each mesh has its own BVH and
//! a top-level BVH holds the instances (src/two_level.rs, shaders/shared/instances.wgsl).
//!
//! Only meshes that repeat are instanced; a mesh drawn once is flattened into the scene's world-
//! space triangles, whose single BVH traces faster. Meshes that emit stay flat too, so that the
//! light table keeps one entry per emissive triangle in world space (pbrt-v4 refuses area lights
//! in instances for the same reason), and so do the instances of a mirroring or singular
//! transform, whose front faces the flattening fixes (load.rs). By default (`Mode::Auto`) the
//! instances of meshes that do not move are flattened too while they draw few triangles in all
//! (`AUTO_FLATTEN_TRIANGLES`): memory is cheap there and one BVH is faster.

use super::motion::Motion;
use super::Triangle;
use glam::{Mat4, Vec3};

/// How the loader stores the meshes that several nodes draw (`--instancing`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// Once, as instances, unless they stand still and draw at most AUTO_FLATTEN_TRIANGLES
    /// triangles in all: then flat.
    #[default]
    Auto,
    /// Once, as instances, however few.
    On,
    /// Flat: every node's own world-space triangles under one BVH.
    Off,
}

/// Most triangles that `Mode::Auto` flattens, counting every instance's (about 100 MiB of GPU
/// memory flat). Two levels traced 0.68x the path-traced samples/s of one flat BVH on
/// scenes/sphere-field.gltf standing still (0.62x bdpt, 0.84x mlt), but 2.6x where its spheres
/// move, whose flat form needs its triangles once per motion key.
pub const AUTO_FLATTEN_TRIANGLES: usize = 1 << 20;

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

/// The index each kept item has among the kept ones (`keep`), u32::MAX for the others.
pub(super) fn renumbered(keep: &[bool]) -> Vec<u32> {
    let mut index = vec![u32::MAX; keep.len()];
    for (next, i) in (0..keep.len()).filter(|&i| keep[i]).enumerate() {
        index[i] = next as u32;
    }
    index
}

/// The eight corners of a box.
pub fn corners((lo, hi): (Vec3, Vec3)) -> [Vec3; 8] {
    std::array::from_fn(|i| Vec3::select(glam::BVec3::new(i & 1 != 0, i & 2 != 0, i & 4 != 0), hi, lo))
}

impl Instancing {
    /// The corners of `instance`'s mesh bounds in world space: their hull holds every point of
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

    /// `instance`'s triangles in world space, in its mesh's order (what `Mode::Auto` flattens,
    /// and the tests' view of the drawn scene).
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

/// For `Mode::Auto`: flattens the instances of meshes none of whose instances move, smallest
/// total first, while their triangles add up to at most AUTO_FLATTEN_TRIANGLES. Their world-space
/// triangles join `triangles` (and every motion key's, the same at each) with their texture
/// coordinates (`uvs`, when the scene has them).
pub fn flatten_still(
    instancing: &mut Instancing,
    triangles: &mut Vec<Triangle>,
    uvs: &mut Vec<[[f32; 4]; 3]>,
    motion: Option<&mut Motion>,
) {
    let meshes = instancing.meshes.len();
    let (mut still, mut drawn) = (vec![true; meshes], vec![0usize; meshes]);
    for (j, i) in instancing.instances.iter().enumerate() {
        still[i.mesh as usize] &= !motion.as_ref().is_some_and(|m| m.instance_moves(j));
        drawn[i.mesh as usize] += instancing.meshes[i.mesh as usize].triangles.len();
    }
    let mut order: Vec<usize> = (0..meshes).filter(|&m| still[m]).collect();
    order.sort_by_key(|&m| drawn[m]);
    let (mut total, mut flat) = (0, vec![false; meshes]);
    for m in order {
        if total + drawn[m] > AUTO_FLATTEN_TRIANGLES {
            break;
        }
        total += drawn[m];
        flat[m] = true;
    }
    if !flat.contains(&true) {
        return;
    }
    let textured = !uvs.is_empty() || instancing.meshes.iter().any(|m| !m.uvs.is_empty());
    let mut added = Vec::new();
    for i in instancing.instances.iter().filter(|i| flat[i.mesh as usize]) {
        added.extend(instancing.world_triangles(i));
        if textured {
            uvs.extend(&instancing.meshes[i.mesh as usize].uvs);
        }
    }
    triangles.extend(&added);
    // The meshes left, renumbered, and their instances.
    let index = renumbered(&flat.iter().map(|&f| !f).collect::<Vec<_>>());
    let keep = |instances: &mut Vec<Instance>| {
        instances.retain(|i| !flat[i.mesh as usize]);
        instances.iter_mut().for_each(|i| i.mesh = index[i.mesh as usize]);
    };
    keep(&mut instancing.instances);
    if let Some(m) = motion {
        for key in &mut m.keys {
            key.triangles.extend(&added);
            keep(&mut key.instances);
        }
    }
    let all = std::mem::take(&mut instancing.meshes);
    instancing.meshes = all.into_iter().zip(&flat).filter(|(_, &f)| !f).map(|(m, _)| m).collect();
}
