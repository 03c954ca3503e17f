// Ray queries against the BVH (the flat triangles' tree, then the instances' two levels): stack
// traversals with a watertight ray-triangle test (Woop, Benthin and Wald 2013).

#import instances

// At most one pending pair per level above the leaves: scene::bvh::MAX_DEPTH entries suffice
// (a layout test checks). 32 entries, not 64: a smaller stack was 13% faster when it lived in
// the traversal function, where it was zeroed at every call (see flat_stack); at module scope
// 32 and 64 measure the same.
const BVH_STACK: u32 = 32u;
// The top level's depth and a mesh tree's, with the entries where one enters the other.
const INSTANCE_STACK: u32 = 64u;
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

// Writes a closer hit into `best` if the ray meets `tri`, triangle `index`, before best.t.
fn hit_triangle(r: ShearedRay, tri: Triangle, index: u32, best: ptr<function, Hit>) {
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
    let max_zt = max3f(abs(vec3<f32>(az, bz, cz)));
    // A triangle whose every vertex is in front of the origin by more than its rounding (gamma(3),
    // doubled as below) has every crossing at t > 0: t is a convex combination of az, bz, cz.
    // Only the others need pbrt's bound, which grows like distance^2 / size and would reject the
    // hits of tiny triangles far away.
    if min(az, min(bz, cz)) > 2.0 * gamma(3.0) * max_zt {
        *best = Hit(t, index, v * inv_det, w * inv_det);
        return;
    }
    // Reject t within its own rounding error of 0 (pbrt-v4, Triangle::Intersect): a ray leaving a
    // surface must not find that surface again, whatever the scene's scale.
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

// Distance to the box (lo, hi) along the ray, or a negative number when missed before t_max.
fn hit_box(lo: vec3<f32>, hi: vec3<f32>, origin: vec3<f32>, inv_dir: vec3<f32>, t_max: f32) -> f32 {
    let t0 = (lo - origin) * inv_dir;
    let t1 = (hi - origin) * inv_dir;
    let near = max(max(min(t0.x, t1.x), min(t0.y, t1.y)), max(min(t0.z, t1.z), 0.0));
    // Widened by 1 + 2 gamma(3) so rounding never culls a box the ray touches (pbrt-v4).
    let far = min(min(max(t0.x, t1.x), max(t0.y, t1.y)), min(max(t0.z, t1.z), t_max)) * 1.0000004;
    return select(-1.0, near, near <= far);
}

// A ray as the traversal uses it.
struct TreeRay {
    origin: vec3<f32>,
    sheared: ShearedRay,
    inv_dir: vec3<f32>,
}

fn tree_ray(origin: vec3<f32>, dir: vec3<f32>) -> TreeRay {
    return TreeRay(origin, shear_ray(origin, dir), inverse_direction(dir));
}

const NO_PAIR: u32 = 0xffffffffu;

// What a ray does at a pair: the leaf triangles to test (`count` 0: none; siblings' ranges are
// contiguous, so two leaves are one range), the pair to visit next and the one to push (NO_PAIR:
// none), the nearer of two first.
struct PairStep {
    first: u32,
    count: u32,
    next: u32,
    push: u32,
    left_nearer: bool,   // the left child's box is no farther than the right's
}

fn pair_step(p: BvhPair, ray: TreeRay, t_max: f32) -> PairStep {
    let t_left = hit_box(p.left_min, p.left_max, ray.origin, ray.inv_dir, t_max);
    let t_right = hit_box(p.right_min, p.right_max, ray.origin, ray.inv_dir, t_max);
    let leaf_left = t_left >= 0.0 && p.left_count != 0u;
    let leaf_right = t_right >= 0.0 && p.right_count != 0u;
    var step: PairStep;
    step.first = select(p.right, p.left, leaf_left);
    step.count = select(0u, p.left_count & ~PAIR_LEAF, leaf_left) + select(0u, p.right_count & ~PAIR_LEAF, leaf_right);
    let pair_left = t_left >= 0.0 && p.left_count == 0u;
    let pair_right = t_right >= 0.0 && p.right_count == 0u;
    step.left_nearer = t_left <= t_right;
    let left_first = !pair_right || (pair_left && step.left_nearer);
    step.next = select(select(NO_PAIR, p.right, pair_right), p.left, pair_left && left_first);
    step.push = select(NO_PAIR, select(p.left, p.right, left_first), pair_left && pair_right);
    return step;
}

// The traversal stacks live at module scope, not in the functions: WGSL zero-initializes a
// function's variables at every call (naga writes OpConstantNull): moving the arrays here gave
// 12-27% more path-traced samples/s on the Cornell box on lavapipe (alternating runs). Only
// entries below the stack pointer are read, and those were written by this call.
var<private> flat_stack: array<u32, BVH_STACK>;
var<private> instance_stack: array<u32, INSTANCE_STACK>;

// Traverses the flat triangles' tree of the path's time.
fn traverse_flat(ray: TreeRay, any_hit: bool, best: ptr<function, Hit>) {
    var sp = 0u;
    var node = 0u;
    var pop = false;   // whether the next pair comes from the stack
    loop {
        // Down to the next leaves the ray meets, before any lane tests triangles ("while-while",
        // Aila and Laine 2009): lanes at leaves wait for the others, then all test together.
        var first = 0u;
        var count = 0u;
        loop {
            if pop {
                if sp == 0u { return; }
                sp--;
                node = flat_stack[sp];
            }
            let step = pair_step(bvh_pair(tree_base() + node), ray, (*best).t);
            if step.push != NO_PAIR {
                flat_stack[sp] = step.push;
                sp++;
            }
            pop = step.next == NO_PAIR;
            node = step.next;
            if step.count > 0u {
                first = step.first;
                count = step.count;
                break;
            }
        }
        for (var i = 0u; i < count; i++) {
            hit_triangle(ray.sheared, flat_triangle_now(first + i), first + i, best);
        }
        if any_hit && (*best).triangle != NO_HIT { return; }
    }
}

// Instance stack entries besides pairs: the return from a mesh's tree to the top level, and an
// instance still to enter (ENTER_INSTANCE | its index).
const LEAVE_MESH: u32 = 0xffffffffu;
const ENTER_INSTANCE: u32 = 0x80000000u;

// Traverses the top-level BVH (one instance per leaf) and, in the same loop, the tree of each
// instance it reaches with the ray taken to its mesh's space (an affine map keeps t: the
// direction is not normalized). One loop, not a loop per level, so that lanes in different
// levels still step together.
fn traverse_instances(world: TreeRay, dir: vec3<f32>, any_hit: bool, best: ptr<function, Hit>) {
    var sp = 0u;
    var node = 0u;
    var pop = false;   // whether the next pair comes from the stack
    var root = frame.tlas_root;
    var ray = world;
    var in_mesh = false;
    var storage = 0u;
    var ids = 0u;
    loop {
        // Down to the next leaves of triangles the ray meets, as in traverse_flat.
        var first = 0u;
        var count = 0u;
        loop {
            var enter = NO_PAIR;   // an instance to enter
            if pop {
                loop {
                    if sp == 0u { return; }
                    sp--;
                    node = instance_stack[sp];
                    if node != LEAVE_MESH { break; }
                    in_mesh = false;
                    ray = world;
                    root = frame.tlas_root;
                }
                if node >= ENTER_INSTANCE { enter = node & ~ENTER_INSTANCE; }
            }
            if enter == NO_PAIR {
                let p = bvh_pair(root + node);
                let step = pair_step(p, ray, (*best).t);
                if step.push != NO_PAIR {
                    instance_stack[sp] = step.push;
                    sp++;
                }
                pop = step.next == NO_PAIR;
                node = step.next;
                if step.count > 0u && in_mesh {
                    first = step.first;
                    count = step.count;
                    break;
                }
                if step.count == 0u { continue; }
                // Leaves of the top level, one instance each: the pair to visit after them, and
                // of two, the farther one, wait on the stack.
                if !pop {
                    instance_stack[sp] = node;
                    sp++;
                    pop = true;
                }
                enter = step.first;
                if step.count == 2u {
                    enter = select(p.right, p.left, step.left_nearer);
                    instance_stack[sp] = ENTER_INSTANCE | select(p.left, p.right, step.left_nearer);
                    sp++;
                }
            }
            let inst = instance_now(enter);
            if has_inverse(inst) {
                let m = inst.mesh_from_world;
                ray = tree_ray(apply(m, world.origin), apply_linear(m, dir));
                root = inst.mesh_root;
                storage = frame.mesh_triangles + inst.mesh_first;
                ids = inst.first_triangle;
                in_mesh = true;
                instance_stack[sp] = LEAVE_MESH;
                sp++;
                node = 0u;
                pop = false;
            }
        }
        // The leaves' triangles, with the ray in its mesh's space (popping may leave the mesh).
        for (var i = 0u; i < count; i++) {
            hit_triangle(ray.sheared, triangle_at(storage + first + i), ids + first + i, best);
        }
        if any_hit && (*best).triangle != NO_HIT { return; }
    }
}

// Closest hit with 0 < t < t_max; with any_hit, the first hit found. The flat triangles' BVH
// first, then the instances'.
fn intersect(origin: vec3<f32>, dir: vec3<f32>, t_max: f32, any_hit: bool) -> Hit {
    var best = Hit(t_max, NO_HIT, 0.0, 0.0);
    let ray = tree_ray(origin, dir);
    if !instanced() || frame.triangle_count > 0u {
        traverse_flat(ray, any_hit, &best);
    }
    if INSTANCING {
        if instanced() && !(any_hit && best.triangle != NO_HIT) {
            traverse_instances(ray, dir, any_hit, &best);
        }
    }
    return best;
}
