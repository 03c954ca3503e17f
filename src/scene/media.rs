//! The medium each light and the camera sit in, where paths start (shaders/shared/media.wgsl):
//! a refracting surface bounds its material's volume, which lies behind its back face (volumes
//! do not nest), so a point is inside the volume whose refracting surface a ray from it meets
//! first, from behind.

use super::bvh::{self, Bvh};
use super::{Scene, Triangle};
use glam::Vec3;

/// No medium; otherwise a medium is its material's index + 1.
pub const NO_MEDIUM: u32 = 0;

/// A generic direction for the query rays: not along an axis or a diagonal, which the edges of
/// axis-aligned boxes lie in.
const QUERY_DIRECTION: Vec3 = Vec3::new(0.4546, 0.7764, 0.4366);

/// Most instanced triangles a MediumFinder copies into world space (about 150 MiB): beyond, the
/// instances are left out, and a light inside an instanced volume starts in none.
const MAX_INSTANCED_TRIANGLES: usize = 1 << 21;

/// The refracting surfaces of a scene (flat, and instances at shutter open), for medium queries.
pub struct MediumFinder {
    triangles: Vec<Triangle>,
    /// Each one's index in `Scene::triangles` (None for an instance's).
    flat_index: Vec<Option<usize>>,
    bvh: Bvh,
}

impl MediumFinder {
    /// None where no medium absorbs: then every light is in NO_MEDIUM as far as any path can tell.
    pub fn new(scene: &Scene) -> Option<MediumFinder> {
        let refracts = |material: u32| scene.materials[material as usize].transmission > 0.0;
        let absorbs = scene.materials.iter().any(|m| m.transmission > 0.0 && m.absorption.max_element() > 0.0);
        if !absorbs {
            return None;
        }
        let mut triangles = Vec::new();
        let mut flat_index = Vec::new();
        for (i, t) in scene.triangles.iter().enumerate().filter(|(_, t)| refracts(t.material)) {
            triangles.push(*t);
            flat_index.push(Some(i));
        }
        let refracting =
            |mesh: u32| scene.instancing.meshes[mesh as usize].triangles.iter().filter(|t| refracts(t.material));
        let per_mesh: Vec<usize> = (0..scene.instancing.meshes.len() as u32).map(|m| refracting(m).count()).collect();
        let instanced: usize = scene.instancing.instances.iter().map(|i| per_mesh[i.mesh as usize]).sum();
        if instanced <= MAX_INSTANCED_TRIANGLES {
            for inst in &scene.instancing.instances {
                for t in refracting(inst.mesh) {
                    triangles.push(Triangle { p: t.p.map(|p| inst.world_from_mesh.transform_point3(p)), ..*t });
                    flat_index.push(None);
                }
            }
        }
        if triangles.is_empty() {
            return None;
        }
        let bvh = bvh::build(&triangles);
        Some(MediumFinder { triangles, flat_index, bvh })
    }

    /// The medium at point p, leaving out flat triangle `own` (an emitter's own surface, whose
    /// sides the kernels tell apart themselves).
    pub fn medium_at(&self, p: Vec3, own: Option<usize>) -> u32 {
        let dir = QUERY_DIRECTION.normalize();
        let mut best: Option<(f32, usize)> = None;
        let mut stack = vec![0usize];
        while let Some(n) = stack.pop() {
            let node = &self.bvh.nodes[n];
            let t_max = best.map_or(f32::INFINITY, |b| b.0);
            if !hits_box(p, dir, Vec3::from(node.min), Vec3::from(node.max), t_max) {
                continue;
            }
            if node.count == 0 {
                stack.push(node.offset as usize);
                stack.push(n + 1);
                continue;
            }
            for k in node.offset..node.offset + node.count {
                let i = self.bvh.order[k as usize] as usize;
                if own.is_some() && self.flat_index[i] == own {
                    continue;
                }
                if let Some(t) = hit_triangle(p, dir, &self.triangles[i]) {
                    if best.is_none_or(|b| t < b.0) {
                        best = Some((t, i));
                    }
                }
            }
        }
        match best {
            Some((_, i)) if self.triangles[i].cross().dot(dir) > 0.0 => self.triangles[i].material + 1,
            _ => NO_MEDIUM,
        }
    }
}

/// Whether the ray from o along d meets the box at some t in [0, t_max] (slabs).
fn hits_box(o: Vec3, d: Vec3, lo: Vec3, hi: Vec3, t_max: f32) -> bool {
    let inv = d.recip();
    let (a, b) = ((lo - o) * inv, (hi - o) * inv);
    let near = a.min(b).max_element().max(0.0);
    let far = a.max(b).min_element().min(t_max);
    near <= far
}

/// The distance t > 0 along unit d from o to triangle t, if the ray meets it (Moller-Trumbore).
fn hit_triangle(o: Vec3, d: Vec3, tri: &Triangle) -> Option<f32> {
    let (e1, e2) = (tri.p[1] - tri.p[0], tri.p[2] - tri.p[0]);
    let q = d.cross(e2);
    let det = e1.dot(q);
    if det == 0.0 {
        return None;
    }
    let s = (o - tri.p[0]) / det;
    let u = s.dot(q);
    let r = s.cross(e1);
    let v = d.dot(r);
    let t = e2.dot(r);
    (u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0).then_some(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri(p: [[f32; 3]; 3], material: u32) -> Triangle {
        Triangle { p: p.map(Vec3::from), n: [Vec3::Z; 3], material }
    }

    /// A closed box of `material` with outward faces, as 12 triangles.
    fn box_of(lo: Vec3, hi: Vec3, material: u32) -> Vec<Triangle> {
        let c = |x: usize, y: usize, z: usize| [[lo.x, hi.x][x], [lo.y, hi.y][y], [lo.z, hi.z][z]];
        // Each face's corners counter-clockwise seen from outside.
        let faces = [
            [c(0, 0, 0), c(0, 0, 1), c(0, 1, 1), c(0, 1, 0)],
            [c(1, 0, 0), c(1, 1, 0), c(1, 1, 1), c(1, 0, 1)],
            [c(0, 0, 0), c(1, 0, 0), c(1, 0, 1), c(0, 0, 1)],
            [c(0, 1, 0), c(0, 1, 1), c(1, 1, 1), c(1, 1, 0)],
            [c(0, 0, 0), c(0, 1, 0), c(1, 1, 0), c(1, 0, 0)],
            [c(0, 0, 1), c(1, 0, 1), c(1, 1, 1), c(0, 1, 1)],
        ];
        faces.iter().flat_map(|f| [tri([f[0], f[1], f[2]], material), tri([f[0], f[2], f[3]], material)]).collect()
    }

    #[test]
    fn a_point_is_in_the_volume_of_the_refracting_box_around_it_and_in_none_outside() {
        let glass = box_of(Vec3::splat(-1.0), Vec3::splat(1.0), 3);
        let outward = glass.iter().all(|t| t.cross().dot((t.p[0] + t.p[1] + t.p[2]) / 3.0) > 0.0);
        assert!(outward, "the test box faces outward");
        let finder = MediumFinder { flat_index: vec![None; glass.len()], bvh: bvh::build(&glass), triangles: glass };
        assert_eq!(finder.medium_at(Vec3::new(0.2, -0.3, 0.1), None), 4);
        assert_eq!(finder.medium_at(Vec3::new(3.0, 0.0, 0.0), None), NO_MEDIUM);
        // Beyond the box along the query direction: the ray meets nothing.
        assert_eq!(finder.medium_at(Vec3::splat(2.0), None), NO_MEDIUM);
        // Before it: the ray meets a front face first.
        assert_eq!(finder.medium_at(-3.0 * QUERY_DIRECTION.normalize(), None), NO_MEDIUM);
    }
}
