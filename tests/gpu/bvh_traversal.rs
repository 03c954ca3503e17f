//! The GPU BVH traversal agrees with brute force on the host, ray by ray, for closest-hit and
//! any-hit queries, with the scene in one page or in many.

use crate::common;
use bytemuck::{Pod, Zeroable};
use glam::Vec3;
use vkmlt::gpu::{Bindings, Buffer, BufferDesc, DataLayout};
use vkmlt::scene::features::Features;
use vkmlt::scene::instances::{Instance, Instancing, Mesh};
use vkmlt::scene::motion::{Motion, MotionKey};
use vkmlt::scene::{Scene, Triangle};
use vkmlt::scene_gpu::{self, FrameSettings, SceneBuffers, StorageLayout};
use vkmlt::two_level::DrawnTriangle;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Ray {
    origin: [f32; 4],
    dir: [f32; 4],
    /// x: the ray's time (moving scenes).
    time: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable, Debug)]
struct RayHit {
    t: f32,
    triangle: u32,
    b1: f32,
    b2: f32,
}

/// A small deterministic generator (SplitMix64), so failures reproduce.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    }
    fn in_box(&mut self, lo: Vec3, hi: Vec3) -> Vec3 {
        lo + (hi - lo) * Vec3::new(self.next(), self.next(), self.next())
    }
    fn direction(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(self.next(), self.next(), self.next()) * 2.0 - 1.0;
            if v.length_squared() > 1e-4 && v.length_squared() <= 1.0 {
                return v.normalize();
            }
        }
    }
}

fn tri(p: [Vec3; 3]) -> Triangle {
    let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize();
    Triangle { p, n: [n; 3], material: 0 }
}

fn random_soup(rng: &mut Rng, count: usize) -> Vec<Triangle> {
    (0..count)
        .map(|_| {
            let c = rng.in_box(Vec3::splat(-1.0), Vec3::splat(1.0));
            let s = 0.05 + 0.3 * rng.next();
            tri([c + rng.direction() * s, c + rng.direction() * s, c + rng.direction() * s])
        })
        .collect()
}

/// A closed UV sphere: every ray from inside must hit it.
fn sphere(rings: usize, segments: usize) -> Vec<Triangle> {
    let point = |i: usize, j: usize| {
        let theta = std::f32::consts::PI * i as f32 / rings as f32;
        let phi = 2.0 * std::f32::consts::PI * (j % segments) as f32 / segments as f32;
        Vec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin())
    };
    let mut out = Vec::new();
    for i in 0..rings {
        for j in 0..segments {
            let (a, b, c, d) = (point(i, j), point(i + 1, j), point(i + 1, j + 1), point(i, j + 1));
            if i > 0 {
                out.push(tri([a, c, d]));
            }
            if i + 1 < rings {
                out.push(tri([a, b, c]));
            }
        }
    }
    out
}

/// Rays from random points around `random_soup`'s triangles in random directions; every third
/// has a finite t_max, so clipping is tested too.
fn soup_rays(rng: &mut Rng, count: usize) -> Vec<(Vec3, Vec3, f32)> {
    (0..count)
        .map(|i| {
            let o = rng.in_box(Vec3::splat(-1.5), Vec3::splat(1.5));
            let t_max = if i % 3 == 0 { 0.2 + rng.next() } else { 3.0e38 };
            (o, rng.direction(), t_max)
        })
        .collect()
}

/// A finely tessellated plane (many shared edges) at y = 0.
fn grid(n: usize) -> Vec<Triangle> {
    let p = |i: usize, j: usize| Vec3::new(i as f32 / n as f32 * 2.0 - 1.0, 0.0, j as f32 / n as f32 * 2.0 - 1.0);
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            out.push(tri([p(i, j), p(i + 1, j), p(i + 1, j + 1)]));
            out.push(tri([p(i, j), p(i + 1, j + 1), p(i, j + 1)]));
        }
    }
    out
}

/// The watertight test on the host: (t, barycentrics b0, b1, b2) of the ray's crossing of the
/// triangle's plane, with barycentrics outside [0,1] when the ray misses; None if parallel.
fn crossing(o: Vec3, d: Vec3, t: &Triangle) -> Option<(f32, [f32; 3])> {
    let a = d.abs();
    let kz = if a.y > a.x && a.y >= a.z {
        1
    } else if a.z > a.x && a.z > a.y {
        2
    } else {
        0
    };
    let mut kx = (kz + 1) % 3;
    let mut ky = (kx + 1) % 3;
    if d[kz] < 0.0 {
        std::mem::swap(&mut kx, &mut ky);
    }
    let (sx, sy, sz) = (d[kx] / d[kz], d[ky] / d[kz], 1.0 / d[kz]);
    let [pa, pb, pc] = t.p.map(|p| p - o);
    let (ax, ay) = (pa[kx] - sx * pa[kz], pa[ky] - sy * pa[kz]);
    let (bx, by) = (pb[kx] - sx * pb[kz], pb[ky] - sy * pb[kz]);
    let (cx, cy) = (pc[kx] - sx * pc[kz], pc[ky] - sy * pc[kz]);
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    let det = u + v + w;
    if det == 0.0 {
        return None;
    }
    let tt = (u * sz * pa[kz] + v * sz * pb[kz] + w * sz * pc[kz]) / det;
    Some((tt, [u / det, v / det, w / det]))
}

fn brute_force(o: Vec3, d: Vec3, t_max: f32, tris: &[Triangle]) -> Option<(f32, usize)> {
    let mut best: Option<(f32, usize)> = None;
    for (i, t) in tris.iter().enumerate() {
        if let Some((tt, b)) = crossing(o, d, t) {
            let inside = b.iter().all(|&x| x >= 0.0) || b.iter().all(|&x| x <= 0.0);
            if inside && tt > 0.0 && tt < best.map_or(t_max, |b| b.0) {
                best = Some((tt, i));
            }
        }
    }
    best
}

/// How close (in barycentric units) the ray passes to an edge of triangle `t`.
fn edge_distance(o: Vec3, d: Vec3, t: &Triangle) -> f32 {
    crossing(o, d, t).map_or(0.0, |(_, b)| b.iter().map(|x| x.abs()).fold(f32::INFINITY, f32::min))
}

/// How a test traces: the scene's storage layout (None: as the device allows) and the query.
#[derive(Clone, Copy, Default)]
struct Query {
    layout: Option<StorageLayout>,
    any_hit: bool,
}

/// Traces `rays` on the GPU; returns hits with triangle indices of the input order.
fn trace(tris: &[Triangle], rays: &[(Vec3, Vec3, f32)], query: Query) -> Vec<Option<(f32, usize)>> {
    trace_at(&common::scene_of(tris.to_vec()), rays, &vec![0.0; rays.len()], query)
}

/// As `trace`, in a scene that may move, each ray at its time (a fraction of the shutter).
fn trace_at(scene: &Scene, rays: &[(Vec3, Vec3, f32)], times: &[f32], query: Query) -> Vec<Option<(f32, usize)>> {
    let ctx = common::ctx();
    let layout = query.layout.unwrap_or_else(|| StorageLayout::for_device(&ctx));
    let buffers = SceneBuffers::upload_in(&ctx, scene, layout).unwrap();
    let features = Features::all_for(&buffers.features);
    let kernel = ctx.kernel("trace_rays", &buffers.constants(&features)).unwrap();
    let settings = FrameSettings { width: 1, height: 1, max_depth: 1, rr_depth: 0, seed: 0 };
    let frame = scene_gpu::gpu_frame(scene, &buffers, &settings);
    let frame_buf = buffers.frame_buffer(&ctx, &frame).unwrap();
    let flag = if query.any_hit { 1.0 } else { 0.0 };
    let gpu_rays: Vec<Ray> = rays
        .iter()
        .zip(times)
        .map(|((o, d, t), &time)| Ray {
            origin: [o.x, o.y, o.z, flag],
            dir: [d.x, d.y, d.z, *t],
            time: [time, 0.0, 0.0, 0.0],
        })
        .collect();
    let ray_buf = Buffer::with_data(&ctx, "rays", bytemuck::cast_slice(&gpu_rays)).unwrap();
    let hit_buf = Buffer::new(&ctx, BufferDesc::gpu_only("hits", (rays.len() * 16) as u64)).unwrap();
    let mut named = buffers.bindings();
    named.extend([("frame", &frame_buf), ("rays", &ray_buf), ("hits", &hit_buf)]);
    let bindings = Bindings::with_images(&ctx, &kernel, &named, &buffers.images()).unwrap();
    let groups = vkmlt::gpu::groups_for(rays.len() as u32, 64, ctx.info.max_workgroup_count[0]);
    ctx.run("trace test rays", |rec| rec.dispatch(&kernel, &bindings, &[], groups)).unwrap();
    common::assert_no_validation_errors();
    let bytes = hit_buf.download().unwrap();
    let hits: &[RayHit] = bytemuck::cast_slice(&bytes);
    hits[..rays.len()]
        .iter()
        .map(|h| (h.triangle != u32::MAX).then(|| (h.t, drawn_index(scene, buffers.triangle_of(scene, h.triangle)))))
        .collect()
}

/// A triangle's index in the list of what the scene draws: its flat triangles, then each
/// instance's triangles in turn (as `drawn_at` lists them).
fn drawn_index(scene: &Scene, t: DrawnTriangle) -> usize {
    match t {
        DrawnTriangle::Flat(i) => i,
        DrawnTriangle::Instanced { instance, triangle } => {
            let inst = &scene.instancing;
            let before: usize =
                inst.instances[..instance].iter().map(|i| inst.meshes[i.mesh as usize].triangles.len()).sum();
            scene.triangles.len() + before + triangle
        }
    }
}

/// Every triangle the scene draws at time u, in world space: flat ones, then each instance's.
fn drawn_at(scene: &Scene, u: f32) -> Vec<Triangle> {
    let inst = &scene.instancing;
    let mut out: Vec<Triangle> = match &scene.motion {
        Some(m) => (0..scene.triangles.len()).map(|t| tri(m.vertices_at(t, u))).collect(),
        None => scene.triangles.clone(),
    };
    for j in 0..inst.instances.len() {
        let at = scene.motion.as_ref().map_or(inst.instances[j], |m| m.instance_at(j, u));
        out.extend(inst.world_triangles(&at));
    }
    out
}

/// Relative precision of t that two correct watertight implementations in f32 agree to: a few
/// ulps of rounding in the shear and edge functions (2^-24 each) with room for fused operations.
const T_TOLERANCE: f32 = 1e-4;
/// Where t is near 0, how far two implementations may differ, meters (T_TOLERANCE of it): a few
/// ulps of the coordinates (1e-7 m in these scenes of a few meters) over the cosine of incidence.
const FLAT_T_FLOOR: f32 = 1e-3;
/// The same for an instance's hit, which the GPU computes in its mesh's space with the ray
/// taken there: the map's rounding adds ulps of the mesh's coordinates times its scale.
const INSTANCE_T_FLOOR: f32 = 1e-2;
/// A ray within this barycentric distance of an edge may be classified either way by two
/// implementations whose rounding differs (fused multiply-add on the GPU).
const EDGE_TOLERANCE: f32 = 1e-5;

/// Compares GPU and brute force; returns the number of disagreements explained by a tie in t or a
/// ray grazing an edge, and panics on any other.
fn compare(name: &str, tris: &[Triangle], rays: &[(Vec3, Vec3, f32)]) -> usize {
    let gpu = trace(tris, rays, Query::default());
    check_any_hit(name, tris, rays, &gpu);
    agree(name, rays, &gpu, FLAT_T_FLOOR, |_| tris.to_vec())
}

/// Checks GPU hits against brute force over `tris_of(i)`, the triangles ray i sees; returns the
/// number of disagreements explained by a tie in t or a ray grazing an edge. t agrees to
/// T_TOLERANCE of itself or of `t_floor` meters, whichever is more.
fn agree(
    name: &str,
    rays: &[(Vec3, Vec3, f32)],
    gpu: &[Option<(f32, usize)>],
    t_floor: f32,
    tris_of: impl Fn(usize) -> Vec<Triangle>,
) -> usize {
    let mut explained = 0;
    for (i, ((o, d, t_max), g)) in rays.iter().zip(gpu).enumerate() {
        let tris = tris_of(i);
        let tris = &tris[..];
        let c = brute_force(*o, *d, *t_max, tris);
        let close = |a: f32, b: f32| (a - b).abs() <= T_TOLERANCE * a.abs().max(b.abs()).max(t_floor);
        match (c, *g) {
            (None, None) => {}
            (Some((tc, ic)), Some((tg, ig))) if ic == ig => {
                assert!(close(tc, tg), "{name} ray {i}: same triangle {ic}, t {tc} (host) vs {tg} (GPU)");
            }
            (Some((tc, ic)), Some((tg, ig)))
                if close(tc, tg)
                    || edge_distance(*o, *d, &tris[ic]) < EDGE_TOLERANCE
                    || edge_distance(*o, *d, &tris[ig]) < EDGE_TOLERANCE =>
            {
                explained += 1;
            }
            (Some((_, ic)), None) if edge_distance(*o, *d, &tris[ic]) < EDGE_TOLERANCE => explained += 1,
            (None, Some((_, ig))) if edge_distance(*o, *d, &tris[ig]) < EDGE_TOLERANCE => explained += 1,
            (c, g) => panic!("{name} ray {i} from {o} along {d}: host {c:?}, GPU {g:?}"),
        }
    }
    // Edge-grazing rays are rare: at most 0.1% of the rays.
    assert!(explained * 1000 <= rays.len(), "{name}: {explained} of {} rays disagree at edges or ties", rays.len());
    explained
}

/// Any-hit queries find a hit exactly where closest-hit queries do (both run the same triangle
/// test over every node the ray reaches), and what they find is a crossing before t_max.
fn check_any_hit(name: &str, tris: &[Triangle], rays: &[(Vec3, Vec3, f32)], closest: &[Option<(f32, usize)>]) {
    let any = trace(tris, rays, Query { any_hit: true, ..Default::default() });
    for (i, ((o, d, t_max), (a, c))) in rays.iter().zip(any.iter().zip(closest)).enumerate() {
        assert_eq!(a.is_some(), c.is_some(), "{name} ray {i}: any-hit {a:?}, closest {c:?}");
        if let Some((t, k)) = *a {
            let (tt, _) = crossing(*o, *d, &tris[k]).expect("a hit triangle is not parallel to the ray");
            let close = (t - tt).abs() <= T_TOLERANCE * t.abs().max(1e-3);
            assert!(close && t > 0.0 && t < *t_max, "{name} ray {i}: any-hit t {t} on triangle {k} (host {tt})");
            assert!(c.unwrap().0 <= t, "{name} ray {i}: the closest hit is not closer than another hit");
        }
    }
}

#[test]
fn paged_scenes_trace_like_one_page() {
    // Data layers of one row (4096 texels): 2000 triangles (3 texels each) in 2 layers, their
    // nodes (about 3300, 2 each) in 2, their shading (2 each) in 1.
    let small = StorageLayout { page_bytes: 32 << 10, data: DataLayout { layer_row_bits: 0 } };
    let mut rng = Rng(4);
    let tris = random_soup(&mut rng, 2000);
    let rays = soup_rays(&mut rng, 3000);
    for any_hit in [false, true] {
        let one = trace(&tris, &rays, Query { layout: None, any_hit });
        let paged = trace(&tris, &rays, Query { layout: Some(small), any_hit });
        let bits = |h: &Option<(f32, usize)>| h.map(|(t, k)| (t.to_bits(), k));
        let differ = one.iter().zip(&paged).filter(|(a, b)| bits(a) != bits(b)).count();
        assert_eq!(differ, 0, "any_hit {any_hit}: {differ} of {} rays differ between one page and many", rays.len());
    }
    let mut scene = common::scene_of(tris);
    let buffers = SceneBuffers::upload_in(&common::ctx(), &scene, small).unwrap();
    let layers = [&buffers.nodes, &buffers.triangles, &buffers.shading].map(|i| i.layers());
    assert_eq!(layers, [2, 2, 1], "layers of nodes, triangles and shading");
    // Texture coordinates in pages of 4 KiB would need 32 pages of 64.
    scene.uvs = vec![Default::default(); scene.triangles.len()];
    let tiny = StorageLayout { page_bytes: 4 << 10, ..small };
    let err = SceneBuffers::upload_in(&common::ctx(), &scene, tiny).err().expect("too many pages are refused");
    assert!(err.to_string().contains(" pages of ") && err.to_string().contains("at most"), "{err}");
}

#[test]
fn traversal_matches_brute_force_on_random_triangles() {
    let mut rng = Rng(1);
    let tris = random_soup(&mut rng, 2000);
    let rays = soup_rays(&mut rng, 6000);
    compare("soup", &tris, &rays);
}

#[test]
fn traversal_is_watertight_inside_a_closed_sphere() {
    let mut rng = Rng(2);
    let tris = sphere(24, 48);
    let rays: Vec<_> = (0..3000).map(|_| (rng.direction() * 0.9 * rng.next(), rng.direction(), 3.0e38)).collect();
    compare("sphere", &tris, &rays);
    let gpu = trace(&tris, &rays, Query::default());
    let misses = gpu.iter().filter(|h| h.is_none()).count();
    assert_eq!(misses, 0, "{misses} rays escaped a closed mesh");
}

#[test]
fn traversal_matches_brute_force_on_a_grid_and_the_cornell_box() {
    let mut rng = Rng(3);
    let tris = grid(40);
    // Rays toward the grid from above and below, many at grazing angles.
    let rays: Vec<_> = (0..2000)
        .map(|_| {
            let o = rng.in_box(Vec3::new(-1.2, -0.5, -1.2), Vec3::new(1.2, 0.5, 1.2));
            let target = rng.in_box(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 0.0, 1.0));
            (o, (target - o).normalize(), 3.0e38)
        })
        .collect();
    compare("grid", &tris, &rays);

    let cornell = common::load(&common::repo_path("scenes/cornell-box.gltf"));
    let (lo, hi) = cornell.bounds();
    let rays: Vec<_> = (0..2000).map(|_| (rng.in_box(lo, hi), rng.direction(), 3.0e38)).collect();
    compare("cornell", &cornell.triangles, &rays);
}

/// Where ray (o, d), in f64, crosses triangle `p`: (t, the smallest barycentric coordinate).
fn crossing_f64(o: Vec3, d: Vec3, p: [Vec3; 3]) -> (f64, f64) {
    let f = |v: Vec3| glam::DVec3::new(v.x as f64, v.y as f64, v.z as f64);
    let (o, d, [a, b, c]) = (f(o), f(d), p.map(f));
    let (e1, e2) = (b - a, c - a);
    let q = d.cross(e2);
    let det = e1.dot(q);
    let s = o - a;
    let (u, v) = (s.dot(q) / det, d.dot(s.cross(e1)) / det);
    (e2.dot(s.cross(e1)) / det, u.min(v).min(1.0 - u - v))
}

#[test]
fn tiny_triangles_far_from_the_ray_origin_are_hit() {
    // Triangles 2e-6 to 1e-4 m wide, seen from 1 and 10 m along an axis and obliquely. The
    // rounding bound of t (pbrt-v4's) grows like distance^2 / size, and rejected these hits once it
    // exceeded t; a triangle wholly in front of the origin needs no bound.
    let sizes = [2e-6, 5e-6, 2e-5, 1e-4];
    let distances = [1.0, 10.0];
    let directions = [Vec3::Z, Vec3::new(0.3, -0.5, 1.0).normalize(), Vec3::new(-1.0, 1.0, -1.0).normalize()];
    let mut tris = Vec::new();
    let mut rays = Vec::new();
    let mut expected = Vec::new();
    for (k, &size) in sizes.iter().enumerate() {
        // Tilted out of z = 0 so that no ray meets it edge on; 0.01 m apart.
        let c = Vec3::new(0.25 + 0.01 * k as f32, 0.3, 0.2);
        let p = [c, c + Vec3::new(size, 0.0, 0.3 * size), c + Vec3::new(0.2 * size, size, -0.2 * size)];
        tris.push(tri(p));
        let aim = (p[0] + p[1] + p[2]) / 3.0;
        for &distance in &distances {
            for &dir in &directions {
                for side in [1.0, -1.0] {
                    let d = dir * side;
                    let o = aim - d * distance;
                    let (t, inside) = crossing_f64(o, d, p);
                    // Only rays that, after rounding o and d to f32, still pass well inside.
                    if inside > 0.05 {
                        rays.push((o, d, 3.0e38));
                        expected.push((k, t));
                    }
                }
            }
        }
    }
    assert!(rays.len() * 4 >= sizes.len() * distances.len() * directions.len() * 2 * 3, "{} rays usable", rays.len());
    let gpu = trace(&tris, &rays, Query::default());
    let any = trace(&tris, &rays, Query { any_hit: true, ..Default::default() });
    for (i, ((&(k, t), g), a)) in expected.iter().zip(&gpu).zip(&any).enumerate() {
        let (o, d, _) = rays[i];
        let g = g.unwrap_or_else(|| panic!("ray {i} from {o} along {d} misses triangle {k} at t {t}"));
        assert_eq!(g.1, k, "ray {i} hits triangle {} instead of {k}", g.1);
        // t to T_TOLERANCE of itself: the triangle is wholly in front, t is a convex combination.
        assert!((g.0 as f64 - t).abs() <= T_TOLERANCE as f64 * t, "ray {i}: t {} (GPU) vs {t} (f64)", g.0);
        assert!(a.is_some(), "ray {i}: the any-hit query misses triangle {k}");
    }
}

#[test]
fn moving_triangles_trace_like_brute_force_at_random_times() {
    // 1500 triangles, two in three moved and turned at four keys, the middle two at one time
    // (the pose jumps there, as a STEP channel makes it), the others still (the BVH keeps them
    // apart); rays at random times.
    let mut rng = Rng(5);
    let rest = random_soup(&mut rng, 1500);
    let times = [0.0, 0.3, 0.3, 1.0];
    let keys: Vec<Vec<Triangle>> = (0..times.len())
        .map(|_| {
            rest.iter()
                .enumerate()
                .map(|(i, t)| {
                    if i % 3 == 0 {
                        return *t;
                    }
                    let turn = glam::Quat::from_axis_angle(rng.direction(), 0.5 * rng.next());
                    let shift = rng.in_box(Vec3::splat(-0.3), Vec3::splat(0.3));
                    tri(t.p.map(|p| turn * p + shift))
                })
                .collect()
        })
        .collect();
    let mut scene = common::scene_of(keys[0].clone());
    let camera = scene.camera.clone();
    scene.motion = Some(Motion {
        shutter: (0.0, 1.0),
        keys: keys
            .iter()
            .zip(times)
            .map(|(k, time)| MotionKey {
                time,
                triangles: k.clone(),
                camera: camera.clone(),
                lights: vec![],
                instances: vec![],
            })
            .collect(),
    });
    let rays = soup_rays(&mut rng, 3000);
    let ray_times: Vec<f32> = (0..rays.len()).map(|_| rng.next()).collect();
    // The host's blend (Motion::vertices_at), written as the kernel's.
    let motion = scene.motion.as_ref().unwrap();
    // Several time segments, each its own tree.
    assert!(motion.bvh_time_segments() > 4, "{} time segments", motion.bvh_time_segments());
    let at = |i: usize| (0..rest.len()).map(|t| tri(motion.vertices_at(t, ray_times[i]))).collect();
    let gpu = trace_at(&scene, &rays, &ray_times, Query::default());
    agree("moving soup", &rays, &gpu, FLAT_T_FLOOR, at);
    // Not vacuous: many rays meet the moving triangles.
    let hits = gpu.iter().filter(|h| h.is_some()).count();
    assert!(hits * 4 > rays.len(), "only {hits} of {} rays hit the moving soup", rays.len());
}

/// An affine map with a positive determinant: turned, scaled unevenly, moved.
fn random_transform(rng: &mut Rng) -> glam::Mat4 {
    let turn = glam::Quat::from_axis_angle(rng.direction(), 3.0 * rng.next());
    let scale = rng.in_box(Vec3::splat(0.2), Vec3::splat(0.8));
    glam::Mat4::from_scale_rotation_translation(scale, turn, rng.in_box(Vec3::splat(-1.3), Vec3::splat(1.3)))
}

/// Two meshes (a soup and a closed sphere) drawn by 24 instances, beside 300 flat triangles;
/// with `times`, every instance but each third has its own transform at each key.
fn instanced_scene(rng: &mut Rng, times: &[f32]) -> Scene {
    let meshes: Vec<Mesh> = [random_soup(rng, 200), sphere(8, 16)]
        .into_iter()
        .map(|triangles| Mesh {
            name: String::new(),
            uvs: vec![],
            bounds: vkmlt::scene::bounds_of(&triangles),
            triangles,
        })
        .collect();
    let instances: Vec<Instance> =
        (0..24).map(|j| Instance { mesh: j % 2, world_from_mesh: random_transform(rng) }).collect();
    let mut scene = common::scene_of(random_soup(rng, 300));
    scene.instancing = Instancing { meshes, instances: instances.clone() };
    if !times.is_empty() {
        let camera = scene.camera.clone();
        let keys = times
            .iter()
            .enumerate()
            .map(|(k, &time)| MotionKey {
                time,
                triangles: scene.triangles.clone(),
                camera: camera.clone(),
                lights: vec![],
                instances: instances
                    .iter()
                    .enumerate()
                    .map(|(j, i)| {
                        if j % 3 == 0 || k == 0 {
                            *i
                        } else {
                            Instance { world_from_mesh: random_transform(rng), ..*i }
                        }
                    })
                    .collect(),
            })
            .collect();
        scene.motion = Some(Motion { shutter: (0.0, 1.0), keys });
    }
    scene
}

/// Closest-hit and any-hit queries through a top-level BVH over instances agree with brute force
/// over the drawn triangles at each ray's time, the instances still or moving (a blend of
/// their transforms at random times, the pose jumping at 0.3 as a STEP channel makes it).
#[test]
fn instances_trace_like_brute_force_still_and_moving_at_random_times() {
    let mut rng = Rng(6);
    for times in [&[][..], &[0.0, 0.3, 0.3, 1.0]] {
        let scene = instanced_scene(&mut rng, times);
        let name = if times.is_empty() { "still instances" } else { "moving instances" };
        let rays = soup_rays(&mut rng, 3000);
        let ray_times: Vec<f32> = (0..rays.len()).map(|_| if times.is_empty() { 0.0 } else { rng.next() }).collect();
        let gpu = trace_at(&scene, &rays, &ray_times, Query::default());
        agree(name, &rays, &gpu, INSTANCE_T_FLOOR, |i| drawn_at(&scene, ray_times[i]));
        let flat = scene.triangles.len();
        let on_instances = gpu.iter().flatten().filter(|(_, k)| *k >= flat).count();
        assert!(on_instances * 4 > rays.len(), "{name}: only {on_instances} of {} rays hit an instance", rays.len());
        // Any-hit queries find a hit where closest-hit ones do, and what they find is a crossing.
        let any = trace_at(&scene, &rays, &ray_times, Query { any_hit: true, ..Default::default() });
        for (i, (a, c)) in any.iter().zip(&gpu).enumerate() {
            assert_eq!(a.is_some(), c.is_some(), "{name} ray {i}: any-hit {a:?}, closest {c:?}");
            if let Some((t, k)) = *a {
                let (o, d, _) = rays[i];
                let (tt, _) = crossing(o, d, &drawn_at(&scene, ray_times[i])[k]).expect("not parallel");
                let close = (t - tt).abs() <= T_TOLERANCE * t.abs().max(INSTANCE_T_FLOOR);
                assert!(close, "{name} ray {i}: any-hit t {t}, host {tt}");
            }
        }
    }
}
