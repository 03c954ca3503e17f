// Metropolis bootstrap: independent paths with the path sampler; each keeps only its scalar
// contribution I = luminance(F). Its random stream is its index, so chains can replay it.

#import mlt

struct Pass {
    first: u32,          // index of this dispatch's first path
    count: u32,          // paths in this dispatch
}

@group(0) @binding(8) var<storage, read_write> contributions: array<f32>;
// [0]: rays traced, [1]: paths dropped by the guard (NaN, infinite or negative radiance).
@group(0) @binding(9) var<storage, read_write> counters: array<atomic<u32>, 2>;

// Per-dispatch parameters (see src/gpu/shader.rs DISPATCH_PARAMS_BINDING).
@group(0) @binding(31) var<storage, read> pass_info: Pass;
var<private> stream_key: u32;

fn primary_sample(dim: u32) -> f32 {
    return stream_value(stream_key, dim);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let k = id.x + id.y * groups.x * 64u;
    if k >= pass_info.count { return; }
    let i = pass_info.first + k;
    stream_key = bootstrap_key(i);
    let p = evaluate();
    atomicAdd(&counters[0], p.rays);
    var lum = luminance(p.radiance);
    if !(all(p.radiance >= vec3<f32>(0.0)) && all(p.radiance <= vec3<f32>(3.0e38)) && lum <= 3.0e38) {
        atomicAdd(&counters[1], 1u);
        lum = 0.0;
    }
    contributions[i] = lum;
}
