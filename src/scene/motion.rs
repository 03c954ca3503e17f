//! Motion blur: the scene posed at keys through the shutter interval, between which the kernels
//! blend vertices, normals, the camera and punctual lights linearly at each path's time
//! (shaders/shared/motion.wgsl).
//!
//! The keys are the shutter's open and close, every animation key inside it (twice where the
//! pose jumps there, as a STEP channel does: once just before, once at it), and midpoints where
//! a linear blend strays from the true pose (rotations, splines, scaled hierarchies) by more than
//! `TOLERANCE` of the scene's size, up to `MAX_MOTION_KEYS`. A blend of linear TRS channels
//! without rotation is exact between its keys.

use super::animation::Animation;
use super::instances::{Instance, Instancing};
use super::{Camera, PunctualLight, Triangle};
use anyhow::Result;
use glam::Vec3;

/// Most keys of a shutter interval: the size of the frame's key table (src/layout.rs
/// GpuFrame::motion, shaders/shared/scene.wgsl Frame).
pub const MAX_MOTION_KEYS: usize = 16;
/// How far a linear blend between keys may stray from the animation's pose, as a fraction of
/// the scene's bounding-box diagonal, before a key is added between them.
pub const TOLERANCE: f32 = 1e-4;
/// The shutter's default length, seconds: half a frame at 24 frames per second.
pub const DEFAULT_SHUTTER_SECONDS: f32 = 1.0 / 48.0;

/// Everything that moves, posed at one moment.
#[derive(Clone, Debug)]
pub struct Snapshot {
    /// Every triangle of the scene in the loader's order, degenerate ones included.
    pub triangles: Vec<Triangle>,
    pub camera: Camera,
    pub lights: Vec<PunctualLight>,
    /// Every instance, in the loader's order.
    pub instances: Vec<Instance>,
}

#[derive(Clone, Debug)]
pub struct MotionKey {
    /// Fraction of the shutter interval, in [0, 1]; non-decreasing over the keys (two equal
    /// times: the pose jumps there).
    pub time: f32,
    /// The scene's triangles at this key, in the order of `Scene::triangles`.
    pub triangles: Vec<Triangle>,
    pub camera: Camera,
    pub lights: Vec<PunctualLight>,
    /// The instances at this key, in the order of `Instancing::instances` (the kernels blend
    /// their transforms, which moves their meshes' vertices as a blend of the vertices would).
    pub instances: Vec<Instance>,
}

/// A scene that moves during the shutter: at least two keys, the first at 0 (the scene's own
/// triangles, camera and lights), the last at 1.
#[derive(Clone, Debug)]
pub struct Motion {
    /// Shutter open and close, seconds of the animation.
    pub shutter: (f32, f32),
    pub keys: Vec<MotionKey>,
}

/// The largest float below x.
fn just_before(x: f32) -> f32 {
    if x == 0.0 {
        -f32::from_bits(1)
    } else if x > 0.0 {
        f32::from_bits(x.to_bits() - 1)
    } else {
        f32::from_bits(x.to_bits() + 1)
    }
}

/// The points whose paths measure a pose: vertices, the camera (its position and a point one
/// scene size ahead of it), punctual lights (position and one scene size along their direction),
/// the corners of each instance's mesh bounds (a blend's error on the mesh is largest at one).
fn points<'a>(s: &'a Snapshot, size: f32, instancing: &'a Instancing) -> impl Iterator<Item = Vec3> + 'a {
    let camera =
        [s.camera.position, s.camera.position + size * s.camera.forward, s.camera.position + size * s.camera.up];
    let lights = s.lights.iter().flat_map(move |l| [l.position, l.position + size * l.direction]);
    let instances = s.instances.iter().flat_map(|i| instancing.world_corners(i));
    s.triangles.iter().flat_map(|t| t.p).chain(camera).chain(lights).chain(instances)
}

/// How far the pose `mid` lies from the blend halfway between `a` and `b`, meters.
fn blend_error(a: &Snapshot, b: &Snapshot, mid: &Snapshot, size: f32, instancing: &Instancing) -> f32 {
    points(a, size, instancing)
        .zip(points(b, size, instancing))
        .zip(points(mid, size, instancing))
        .map(|((p, q), m)| (0.5 * (p + q) - m).length())
        .fold(0.0, f32::max)
}

/// Whether two poses place everything that moves at the same points.
fn same(a: &Snapshot, b: &Snapshot) -> bool {
    let (c, d) = (&a.camera, &b.camera);
    a.triangles.iter().zip(&b.triangles).all(|(s, t)| s.p == t.p && s.n == t.n)
        && (c.position, c.forward, c.up, c.right) == (d.position, d.forward, d.up, d.right)
        && a.lights.iter().zip(&b.lights).all(|(l, m)| (l.position, l.direction) == (m.position, m.direction))
        && a.instances == b.instances
}

/// The keys of `animation` over `shutter` (seconds, open <= close), from the scene as it is at
/// shutter open (`at_open`, already loaded) and posed at other times by `pose`; `size` is the
/// scene's bounding-box diagonal and `instancing` holds the meshes the instances draw. None when
/// nothing moves: the scene is static, as at open.
pub fn keys(
    animation: &Animation,
    shutter: (f32, f32),
    size: f32,
    instancing: &Instancing,
    at_open: Snapshot,
    mut pose: impl FnMut(f32) -> Result<Snapshot>,
) -> Result<Option<Vec<(f32, Snapshot)>>> {
    let (open, close) = shutter;
    if close <= open {
        return Ok(None);
    }
    let mut inside: Vec<f32> =
        animation.channels.iter().flat_map(|c| c.times.iter().copied()).filter(|&t| t > open && t < close).collect();
    inside.sort_by(f32::total_cmp);
    inside.dedup();
    let mut keys = vec![(open, at_open)];
    for t in inside {
        let before = pose(just_before(t))?;
        let at = pose(t)?;
        if !same(&before, &at) {
            keys.push((t, before));
        }
        keys.push((t, at));
    }
    keys.push((close, pose(close)?));
    // Midpoints where the blend strays, worst first, while keys remain.
    let tolerance = TOLERANCE * size;
    let mut checked: Vec<Option<(f32, Snapshot)>> = vec![None; keys.len() - 1];
    while keys.len() < MAX_MOTION_KEYS {
        for (i, slot) in checked.iter_mut().enumerate() {
            let ((ta, a), (tb, b)) = (&keys[i], &keys[i + 1]);
            if slot.is_none() && tb > ta {
                let mid = pose(0.5 * (ta + tb))?;
                *slot = Some((blend_error(a, b, &mid, size, instancing), mid));
            }
        }
        let worst = checked
            .iter()
            .enumerate()
            .filter_map(|(i, c)| c.as_ref().map(|(e, _)| (i, *e)))
            .max_by(|x, y| x.1.total_cmp(&y.1));
        let Some((i, error)) = worst else { break };
        if error <= tolerance {
            break;
        }
        let (_, mid) = checked[i].take().unwrap();
        let t = 0.5 * (keys[i].0 + keys[i + 1].0);
        keys.insert(i + 1, (t, mid));
        checked.insert(i + 1, None);
    }
    if keys.iter().all(|(_, k)| same(k, &keys[0].1)) {
        return Ok(None);
    }
    Ok(Some(keys))
}

/// Most time segments of a moving scene's BVH: each has its own node boxes, bounding the
/// triangles over its share of the shutter only, so that a fast object's boxes do not span its
/// whole path (as Embree's and Cycles' motion BVHs split time). On motion-blur.gltf, 8, 32 and
/// 64 segments gave 34k, 74-85k and 90-114k path-traced samples/s (one tree: 16k); each costs
/// the nodes once more (32 bytes per node).
pub const MAX_BVH_TIME_SEGMENTS: usize = 32;

impl Motion {
    /// The key interval holding time u (a fraction of the shutter) and how far into it u is,
    /// as shaders/shared/motion.wgsl `set_path_time` finds them.
    pub fn segment(&self, u: f32) -> (usize, f32) {
        let n = self.keys.len();
        let k = (1..n - 1).rev().find(|&i| self.keys[i].time <= u).unwrap_or(0);
        let span = self.keys[k + 1].time - self.keys[k].time;
        (k, if span > 0.0 { ((u - self.keys[k].time) / span).clamp(0.0, 1.0) } else { 0.0 })
    }

    /// The time segments a BVH over this motion wants (`MAX_BVH_TIME_SEGMENTS` at most): within
    /// a segment a moving triangle should travel about its own size, so as many as the distance
    /// its vertices travel over the shutter is times its size (the 90th percentile over the
    /// moving triangles).
    pub fn bvh_time_segments(&self) -> usize {
        let first = &self.keys[0].triangles;
        let mut ratios: Vec<f32> = (0..first.len())
            .filter(|&i| self.moves(i))
            .map(|i| {
                let travel = (0..3)
                    .map(|j| {
                        self.keys.windows(2).map(|w| w[0].triangles[i].p[j].distance(w[1].triangles[i].p[j])).sum()
                    })
                    .fold(0.0, f32::max);
                let (lo, hi) = super::bounds_of(&first[i..=i]);
                travel / lo.distance(hi)
            })
            .collect();
        if ratios.is_empty() {
            return 1;
        }
        ratios.sort_by(f32::total_cmp);
        let r = ratios[(ratios.len() - 1) * 9 / 10];
        // A point-sized triangle gives inf or NaN: as many as allowed.
        if r.is_finite() {
            (r.ceil() as usize).clamp(1, MAX_BVH_TIME_SEGMENTS)
        } else {
            MAX_BVH_TIME_SEGMENTS
        }
    }

    /// Whether triangle i moves: its vertices or normals differ between keys.
    pub fn moves(&self, i: usize) -> bool {
        let first = &self.keys[0].triangles[i];
        self.keys.iter().any(|k| k.triangles[i].p != first.p || k.triangles[i].n != first.n)
    }

    /// Whether instance j moves: its transform differs between keys.
    pub fn instance_moves(&self, j: usize) -> bool {
        self.keys.iter().any(|k| k.instances[j] != self.keys[0].instances[j])
    }

    /// Instance j's transform at time u, blended as the kernels blend it.
    pub fn instance_at(&self, j: usize, u: f32) -> Instance {
        let (k, f) = self.segment(u);
        let (a, b) = (&self.keys[k].instances[j], &self.keys[k + 1].instances[j]);
        Instance { world_from_mesh: a.world_from_mesh + f * (b.world_from_mesh - a.world_from_mesh), ..*a }
    }

    /// Triangle i's vertices at time u, blended as the kernels blend them.
    pub fn vertices_at(&self, i: usize, u: f32) -> [Vec3; 3] {
        let (k, f) = self.segment(u);
        let (a, b) = (&self.keys[k].triangles[i], &self.keys[k + 1].triangles[i]);
        [0, 1, 2].map(|j| a.p[j] + f * (b.p[j] - a.p[j]))
    }

    /// Each triangle's bounds over the times [a, b]: its vertices move linearly between keys, so
    /// their positions at a, at b and at the keys between bound them (keys at a or b too: where
    /// the pose jumps there, both sides count).
    pub fn bounds_over(&self, a: f32, b: f32) -> Vec<(Vec3, Vec3)> {
        let inside: Vec<&MotionKey> = self.keys.iter().filter(|k| k.time >= a && k.time <= b).collect();
        (0..self.keys[0].triangles.len())
            .map(|i| {
                let points = self.vertices_at(i, a).into_iter().chain(self.vertices_at(i, b));
                let points = points.chain(inside.iter().flat_map(|k| k.triangles[i].p));
                points.fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| (lo.min(p), hi.max(p)))
            })
            .collect()
    }

    /// Keys from `keys` (seconds), keeping the triangles `keep` marks.
    pub fn new(shutter: (f32, f32), keys: Vec<(f32, Snapshot)>, keep: &[bool]) -> Motion {
        let span = shutter.1 - shutter.0;
        let keys = keys
            .into_iter()
            .map(|(t, s)| MotionKey {
                time: ((t - shutter.0) / span).clamp(0.0, 1.0),
                triangles: super::load::kept(s.triangles, keep),
                camera: s.camera,
                lights: s.lights,
                instances: s.instances,
            })
            .collect();
        Motion { shutter, keys }
    }

    /// Mean area of triangle `i` over the keys, m² (what its light-pick probability is
    /// proportional to, with its emission).
    pub fn mean_area(&self, i: usize) -> f32 {
        self.keys.iter().map(|k| k.triangles[i].area()).sum::<f32>() / self.keys.len() as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn just_before_is_the_next_float_down() {
        assert!(just_before(1.0) < 1.0 && just_before(1.0) == 1.0 - f32::EPSILON / 2.0);
        assert!(just_before(0.0) < 0.0);
        assert!(just_before(-1.0) < -1.0);
    }
}
