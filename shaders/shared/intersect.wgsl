// Ray queries against the BVH: a stack traversal with a watertight ray-triangle test
// (Woop, Benthin and Wald 2013).

#import motion

// Deeper than scene::bvh::MAX_DEPTH (a layout test checks). 32 entries, not 64: a smaller
// per-lane stack measured 13% more path-traced samples/s on the Cornell box and 2-5% on a 1M-
// triangle torus on lavapipe (alternating runs).
const BVH_STACK: u32 = 32u;
const NO_HIT: u32 = 0xffffffffu;

struct Hit {
    t: f32,           // along the ray direction as given (not normalized)
    triangle: u32,    // NO_HIT if nothing was hit
    b1: f32,          // barycentric weight of p1
    b2: f32,          // barycentric weight of p2
}

// The ray in the sheared space of the watertight test.
struct ShearedRay {
    origin: vec3<f32>,   // permuted like the vertices
    kz: u32,             // the dominant axis of the direction
    swap_xy: bool,       // x and y swapped to keep the winding when dir[kz] < 0
    shear: vec3<f32>,
}

// (v[kx], v[ky], v[kz]) with kx = (kz + 1) % 3, ky = (kx + 1) % 3, x and y swapped on request;
// by swizzles and selects, since dynamic vector indexing is slow on some drivers (lavapipe).
fn permute(v: vec3<f32>, kz: u32, swap_xy: bool) -> vec3<f32> {
    let p = select(select(v, v.zxy, kz == 1u), v.yzx, kz == 0u);
    return select(p, p.yxz, swap_xy);
}

fn shear_ray(origin: vec3<f32>, dir: vec3<f32>) -> ShearedRay {
    let a = abs(dir);
    var kz = 0u;
    if a.y > a.x && a.y >= a.z { kz = 1u; } else if a.z > a.x && a.z > a.y { kz = 2u; }
    let d = permute(dir, kz, false);
    let swap_xy = d.z < 0.0;
    let ds = select(d, d.yxz, swap_xy);
    let inv = 1.0 / ds.z;
    return ShearedRay(permute(origin, kz, swap_xy), kz, swap_xy, vec3<f32>(ds.x * inv, ds.y * inv, inv));
}

// Writes a closer hit into `best` if the ray meets triangle `index` before best.t.
fn hit_triangle(r: ShearedRay, index: u32, best: ptr<function, Hit>) {
    let tri = triangle_now(index);
    let a = permute(tri.p0.xyz, r.kz, r.swap_xy) - r.origin;
    let b = permute(tri.p1.xyz, r.kz, r.swap_xy) - r.origin;
    let c = permute(tri.p2.xyz, r.kz, r.swap_xy) - r.origin;
    let ax = a.x - r.shear.x * a.z;
    let ay = a.y - r.shear.y * a.z;
    let bx = b.x - r.shear.x * b.z;
    let by = b.y - r.shear.y * b.z;
    let cx = c.x - r.shear.x * c.z;
    let cy = c.y - r.shear.y * c.z;
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) { return; }
    let det = u + v + w;
    if det == 0.0 { return; }
    let az = r.shear.z * a.z;
    let bz = r.shear.z * b.z;
    let cz = r.shear.z * c.z;
    let t_scaled = u * az + v * bz + w * cz;
    // Compare t = t_scaled / det against (0, best.t) without dividing, sign-safely.
    let sign_det = select(1.0, -1.0, det < 0.0);
    let ts = t_scaled * sign_det;
    let dets = det * sign_det;
    if ts <= 0.0 || ts >= (*best).t * dets { return; }
    let inv_det = 1.0 / det;
    let t = t_scaled * inv_det;
    // Reject t within its own rounding error of 0 (pbrt-v4, Triangle::Intersect): a ray leaving a
    // surface must not find that surface again, whatever the scene's scale.
    let max_zt = max3f(abs(vec3<f32>(az, bz, cz)));
    let max_xt = max3f(abs(vec3<f32>(ax, bx, cx)));
    let max_yt = max3f(abs(vec3<f32>(ay, by, cy)));
    let delta_z = gamma(3.0) * max_zt;
    let delta_x = gamma(5.0) * (max_xt + max_zt);
    let delta_y = gamma(5.0) * (max_yt + max_zt);
    let delta_e = 2.0 * (gamma(2.0) * max_xt * max_yt + delta_y * max_xt + delta_x * max_yt);
    let max_e = max3f(abs(vec3<f32>(u, v, w)));
    let delta_t = 3.0 * (gamma(3.0) * max_e * max_zt + delta_e * max_zt + delta_z * max_e) * abs(inv_det);
    // Doubled: GPU compilers may fuse or reorder the operations this bound was derived for.
    if t <= 2.0 * delta_t { return; }
    *best = Hit(t, index, v * inv_det, w * inv_det);
}

// Higham's gamma(n) = n u / (1 - n u) for f32's unit roundoff u = 2^-24.
fn gamma(n: f32) -> f32 {
    let nu = n * 5.9604645e-8;
    return nu / (1.0 - nu);
}

fn max3f(v: vec3<f32>) -> f32 { return max(v.x, max(v.y, v.z)); }

fn inverse_direction(d: vec3<f32>) -> vec3<f32> {
    // A zero component becomes a huge finite value: slab tests then never compute 0 * inf.
    let tiny = 1e-30;
    let safe = select(d, select(vec3<f32>(tiny), vec3<f32>(-tiny), d < vec3<f32>(0.0)), abs(d) < vec3<f32>(tiny));
    return 1.0 / safe;
}

// Distance to the box along the ray, or a negative number when missed before t_max.
fn hit_box(n: BvhNode, origin: vec3<f32>, inv_dir: vec3<f32>, t_max: f32) -> f32 {
    let t0 = (vec3<f32>(n.min_x, n.min_y, n.min_z) - origin) * inv_dir;
    let t1 = (vec3<f32>(n.max_x, n.max_y, n.max_z) - origin) * inv_dir;
    let near = max(max(min(t0.x, t1.x), min(t0.y, t1.y)), max(min(t0.z, t1.z), 0.0));
    // Widened by 1 + 2 gamma(3) so rounding never culls a box the ray touches (pbrt-v4).
    let far = min(min(max(t0.x, t1.x), max(t0.y, t1.y)), min(max(t0.z, t1.z), t_max)) * 1.0000004;
    return select(-1.0, near, near <= far);
}

// Closest hit with 0 < t < t_max; with any_hit, the first hit found.
fn intersect(origin: vec3<f32>, dir: vec3<f32>, t_max: f32, any_hit: bool) -> Hit {
    var best = Hit(t_max, NO_HIT, 0.0, 0.0);
    let r = shear_ray(origin, dir);
    let inv_dir = inverse_direction(dir);
    let dir_negative = dir < vec3<f32>(0.0);
    var stack: array<u32, BVH_STACK>;
    var sp = 0u;
    var node = 0u;
    loop {
        let n = bvh_node(tree_base() + node);
        if hit_box(n, origin, inv_dir, best.t) >= 0.0 {
            let count = n.count_axis >> 2u;
            if count > 0u {
                for (var i = 0u; i < count; i++) {
                    hit_triangle(r, n.offset + i, &best);
                }
                if any_hit && best.triangle != NO_HIT { break; }
            } else {
                // Visit the child on the near side of the split first.
                let axis = n.count_axis & 3u;
                let negative = select(select(dir_negative.x, dir_negative.y, axis == 1u), dir_negative.z, axis == 2u);
                if negative {
                    stack[sp] = node + 1u;
                    node = n.offset;
                } else {
                    stack[sp] = n.offset;
                    node = node + 1u;
                }
                sp++;
                continue;
            }
        }
        if sp == 0u { break; }
        sp--;
        node = stack[sp];
    }
    return best;
}
