// Ray queries for a list of rays (tests compare them with brute force on the host).

#import intersect

struct Ray {
    origin: vec4<f32>,   // w: 1 for an any-hit (occlusion) query, 0 for the closest hit
    dir: vec4<f32>,      // not necessarily unit; w: t_max
    time: vec4<f32>,     // x: the ray's time in a moving scene (a fraction of the shutter)
}

struct RayHit {
    t: f32,
    triangle: u32,       // index into the BVH-ordered triangles; 0xffffffff: miss
    b1: f32,
    b2: f32,
}

@group(0) @binding(8) var<storage, read> rays: array<Ray>;
@group(0) @binding(9) var<storage, read_write> hits: array<RayHit>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = id.x + id.y * groups.x * 64u;
    if i >= arrayLength(&rays) { return; }
    let r = rays[i];
    set_path_time(r.time.x);
    let h = intersect(r.origin.xyz, r.dir.xyz, r.dir.w, r.origin.w > 0.0);
    hits[i] = RayHit(h.t, h.triangle, h.b1, h.b2);
}
