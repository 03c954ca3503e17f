//! The GPU form of a scene's instances (scene::instances): one BVH per mesh over its triangles
//! in its own space, a top-level BVH over the instances, and the instance records kernels read
//! from the frame buffer's tail (shaders/shared/instances.wgsl).

use crate::layout::{pack_normal, BvhPair, GpuInstance, GpuShading, GpuTriangle, GpuTriangleUv};
use crate::scene::bvh;
use crate::scene::bvh_pairs::pairs;
use crate::scene::instances::Instance;
use crate::scene::Scene;
use glam::{Mat4, Vec3};

pub struct TwoLevel {
    /// The top-level BVH's nodes, then each mesh's BVH's (each tree numbers its own nodes).
    pub nodes: Vec<BvhPair>,
    /// Every mesh's triangles in turn, each mesh's in the order of its BVH's leaves.
    pub triangles: Vec<GpuTriangle>,
    pub shading: Vec<GpuShading>,
    /// Their texture coordinates (empty when the scene has none).
    pub uvs: Vec<GpuTriangleUv>,
    /// The instance records, ordered as the top-level BVH's leaves; in a moving scene every
    /// key's in turn.
    pub records: Vec<GpuInstance>,
    /// Scene instance of each record (of one key).
    pub instance_order: Vec<u32>,
    /// Per mesh: mesh triangle of each of its stored triangles.
    pub mesh_orders: Vec<Vec<u32>>,
}

/// Which triangle of the scene a triangle id names (`SceneBuffers::triangle_of`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DrawnTriangle {
    /// `Scene::triangles[i]`.
    Flat(usize),
    /// Triangle `triangle` of the mesh of `Instancing::instances[instance]`.
    Instanced { instance: usize, triangle: usize },
}

/// The inverse of an affine map, zero where it is singular (a key that scales a mesh to 0: the
/// kernels skip a zero inverse).
fn inverse_or_zero(m: Mat4) -> Mat4 {
    let inverse = m.inverse();
    if glam::Mat3::from_mat4(m).determinant() != 0.0 && inverse.is_finite() {
        inverse
    } else {
        Mat4::ZERO
    }
}

fn rows(m: Mat4) -> [[f32; 4]; 3] {
    [0, 1, 2].map(|r| m.row(r).to_array())
}

/// The instances' form on the GPU, their nodes numbered from 0 (`place_after` moves them) and
/// their triangle ids after `flat_triangles` ids.
pub fn build(scene: &Scene, flat_triangles: u32) -> TwoLevel {
    let inst = &scene.instancing;
    let keys: Vec<&[Instance]> = match &scene.motion {
        Some(m) => m.keys.iter().map(|k| &k.instances[..]).collect(),
        None => vec![&inst.instances[..]],
    };
    // The top level's boxes hold each instance over the whole shutter: between keys its
    // corners move linearly, so the corners at the keys bound it.
    let boxes: Vec<(Vec3, Vec3)> = (0..inst.instances.len())
        .map(|j| {
            keys.iter()
                .flat_map(|k| inst.world_corners(&k[j]))
                .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| (lo.min(p), hi.max(p)))
        })
        .collect();
    let top = bvh::build_boxes(&boxes);
    let mut nodes = pairs(&top.nodes);
    let (mut triangles, mut shading, mut uvs) = (Vec::new(), Vec::new(), Vec::new());
    let (mut mesh_roots, mut mesh_firsts, mut mesh_orders) = (Vec::new(), Vec::new(), Vec::new());
    let v4 = |v: Vec3| [v.x, v.y, v.z, 0.0];
    for mesh in &inst.meshes {
        let b = bvh::build(&mesh.triangles);
        mesh_roots.push(nodes.len() as u32);
        mesh_firsts.push(triangles.len() as u32);
        nodes.extend(pairs(&b.nodes));
        for &t in &b.order {
            let tri = &mesh.triangles[t as usize];
            triangles.push(GpuTriangle { p0: v4(tri.p[0]), p1: v4(tri.p[1]), p2: v4(tri.p[2]) });
            let face = tri.cross().normalize_or(Vec3::Z);
            shading.push(GpuShading {
                n: tri.n.map(|n| pack_normal(if n.length_squared() > 0.0 { n } else { face })),
                material: tri.material,
                light_area_pdf: 0.0,
                _pad: [0; 3],
            });
            if !mesh.uvs.is_empty() {
                uvs.push(GpuTriangleUv { uv: mesh.uvs[t as usize] });
            }
        }
        mesh_orders.push(b.order);
    }
    let moves: Vec<bool> =
        (0..inst.instances.len()).map(|j| scene.motion.as_ref().is_some_and(|m| m.instance_moves(j))).collect();
    let mut records = Vec::with_capacity(keys.len() * top.order.len());
    for key in &keys {
        let mut first = flat_triangles;
        for &j in &top.order {
            let i = key[j as usize];
            let mesh = i.mesh as usize;
            records.push(GpuInstance {
                world_from_mesh: rows(i.world_from_mesh),
                mesh_from_world: rows(inverse_or_zero(i.world_from_mesh)),
                first_triangle: first,
                mesh_first: mesh_firsts[mesh],
                mesh_root: mesh_roots[mesh],
                moves: moves[j as usize] as u32,
            });
            first += inst.meshes[mesh].triangles.len() as u32;
        }
    }
    TwoLevel { nodes, triangles, shading, uvs, records, instance_order: top.order, mesh_orders }
}

impl TwoLevel {
    /// Numbers the nodes as they are when `before` nodes precede them.
    pub fn place_after(&mut self, before: u32) {
        self.records.iter_mut().for_each(|r| r.mesh_root += before);
    }

    /// What triangle id `id` (at least the flat triangles' count) names.
    pub fn triangle_of(&self, scene: &Scene, id: u32) -> DrawnTriangle {
        let r = self.records[..self.instance_order.len()].partition_point(|r| r.first_triangle <= id) - 1;
        let record = &self.records[r];
        let instance = self.instance_order[r] as usize;
        let mesh = scene.instancing.instances[instance].mesh as usize;
        let k = (id - record.first_triangle) as usize;
        DrawnTriangle::Instanced { instance, triangle: self.mesh_orders[mesh][k] as usize }
    }
}
