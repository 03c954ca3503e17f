// Motion blur (src/scene/motion.rs). In a moving scene the paged triangle and shading arrays and
// the punctual lights hold every motion key's elements in turn (element k N + i is element i at
// key k), the frame holds the camera at each key, and each path has one time: the kernels blend
// the two keys around it linearly. The BVH has one tree per time segment of the shutter (one
// topology, node boxes bounding the triangles over that segment only), and rays traverse the
// tree of their path's time. With MOTION off (static scenes) every function here reads the
// static scene as before and the time dimension does not exist.

#import scene

override MOTION: bool = false;

// Primary samples of the path's time: one in moving-scene kernels (after the film position).
fn time_dims() -> u32 { return select(0u, 1u, MOTION); }

var<private> motion_key: u32;     // the path's time lies between keys motion_key and motion_key + 1
var<private> motion_blend: f32;   // how far, in [0, 1]
var<private> motion_tree: u32;    // the first node of the BVH tree of the path's time segment

// Callers test MOTION on its own first (`if MOTION { if moving() { .. } }`), so that a static
// scene's kernels carry no code of motion (src/gpu/prune.rs).
fn moving() -> bool {
    return MOTION && frame.motion_keys >= 2u;
}

fn key_time(k: u32) -> f32 { return frame.motion[k].position.w; }

// Sets the path's time from its primary sample u in [0, 1), a fraction of the shutter interval.
fn set_path_time(u: f32) {
    if !MOTION { return; }
    if !moving() { return; }
    // The last key at or before u (keys of equal time: the pose jumps there, the later holds).
    var k = 0u;
    for (var i = 1u; i + 1u < frame.motion_keys; i++) {
        if key_time(i) <= u { k = i; }
    }
    let span = key_time(k + 1u) - key_time(k);
    let segment = min(u32(u * f32(frame.bvh_time_segments)), frame.bvh_time_segments - 1u);
    motion_tree = segment * frame.tree_nodes;
    motion_key = k;
    motion_blend = select(0.0, clamp((u - key_time(k)) / span, 0.0, 1.0), span > 0.0);
}

// Where the BVH tree of the path's time starts in the node array (0 in a static scene).
fn tree_base() -> u32 {
    if !MOTION { return 0u; }
    return select(0u, motion_tree, moving());
}

fn blend(a: vec3<f32>, b: vec3<f32>) -> vec3<f32> {
    return a + motion_blend * (b - a);
}

// Flat triangle i (a leaf index of the flat BVH) at the path's time. In moving scenes p0.w is its light-pick
// probability (0: not a light) and p1.w is 1 if it moves (0: the same at every key).
fn flat_triangle_now(i: u32) -> Triangle {
    if MOTION {
        if moving() {
            let a = triangle_at(i + motion_key * frame.triangle_count);
            if a.p1.w == 0.0 { return a; }
            let b = triangle_at(i + (motion_key + 1u) * frame.triangle_count);
            return Triangle(vec4<f32>(blend(a.p0.xyz, b.p0.xyz), a.p0.w), vec4<f32>(blend(a.p1.xyz, b.p1.xyz), a.p1.w),
                            vec4<f32>(blend(a.p2.xyz, b.p2.xyz), 0.0));
        }
    }
    return triangle_at(i);
}

// The shading normals of flat triangle i's vertices at the path's time (not unit while blended):
// `sh` is its shading record (shading_at(i), the same at every key for a triangle that does not
// move), `tri` the triangle at that time (flat_triangle_now).
fn flat_vertex_normals_now(i: u32, sh: Shading, tri: Triangle) -> array<vec3<f32>, 3> {
    if MOTION {
        if moving() && tri.p1.w != 0.0 {
            let a = shading_at(i + motion_key * frame.triangle_count);
            let b = shading_at(i + (motion_key + 1u) * frame.triangle_count);
            return array<vec3<f32>, 3>(blend(unpack_normal(a.n0), unpack_normal(b.n0)),
                                       blend(unpack_normal(a.n1), unpack_normal(b.n1)),
                                       blend(unpack_normal(a.n2), unpack_normal(b.n2)));
        }
    }
    return array<vec3<f32>, 3>(unpack_normal(sh.n0), unpack_normal(sh.n1), unpack_normal(sh.n2));
}

// Light-sampling density per m² on flat triangle i at the path's time; 0: not a light.
fn flat_light_area_pdf(i: u32) -> f32 {
    if MOTION {
        if moving() {
            return moving_light_area_pdf(flat_triangle_now(i));
        }
    }
    return shading_at(i).light_area_pdf;
}

// In a moving scene, the density per m² on `tri` (a triangle at the path's time, triangle_now):
// its pick probability over its area then.
fn moving_light_area_pdf(tri: Triangle) -> f32 {
    let area = 0.5 * length(cross(tri.p1.xyz - tri.p0.xyz, tri.p2.xyz - tri.p0.xyz));
    return select(0.0, tri.p0.w / area, tri.p0.w > 0.0 && area > 0.0);
}

// Punctual light i at the path's time.
fn punctual_now(i: u32) -> PunctualLight {
    if MOTION {
        if moving() {
            let n = arrayLength(&punctual_lights) / frame.motion_keys;
            var a = punctual_lights[i + motion_key * n];
            let b = punctual_lights[i + (motion_key + 1u) * n];
            a.position = vec4<f32>(blend(a.position.xyz, b.position.xyz), 0.0);
            a.direction = vec4<f32>(normalize(blend(a.direction.xyz, b.direction.xyz)), 0.0);
            return a;
        }
    }
    return punctual_lights[i];
}

// The camera at the path's time: position blended, its frame blended and made orthogonal again
// (forward, then right, then up = right x forward), with the image's size kept.
fn camera_now() -> CameraKey {
    if MOTION {
        if moving() {
            let a = frame.motion[motion_key];
            let b = frame.motion[motion_key + 1u];
            let f = normalize(blend(a.forward.xyz, b.forward.xyz));
            let r = blend(a.right.xyz, b.right.xyz);
            let right = normalize(r - dot(r, f) * f);
            let up = cross(right, f);
            return CameraKey(vec4<f32>(blend(a.position.xyz, b.position.xyz), 0.0), vec4<f32>(right * length(a.right.xyz), 0.0),
                             vec4<f32>(up * length(a.up.xyz), 0.0), vec4<f32>(f, 0.0));
        }
    }
    return frame.camera;
}
