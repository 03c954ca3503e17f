// Path tracing: each invocation adds `pass_info.samples` independent samples to one pixel of the
// range [first_pixel, first_pixel + pixel_count) (a whole image, or a slice of it for the viewer).

#import path
#import rng

struct Pass {
    first_sample: u32,   // index of the first sample of this pass (per pixel)
    samples: u32,        // samples per pixel in this pass
    first_pixel: u32,
    pixel_count: u32,
}

// Sum of the samples' radiance, linear RGB; w unused.
@group(0) @binding(8) var<storage, read_write> film: array<vec4<f32>>;
// [0]: rays traced, [1]: samples dropped by the guard (NaN, infinite or negative radiance).
@group(0) @binding(9) var<storage, read_write> counters: array<atomic<u32>, 2>;

// Per-dispatch parameters (see src/gpu/shader.rs DISPATCH_PARAMS_BINDING).
@group(0) @binding(31) var<storage, read> pass_info: Pass;

var<private> sample_key: u32;
var<private> pixel_xy: vec2<f32>;

// The primary-sample stream of the path tracer: a hash of (seed, pixel, sample, dimension),
// with the film dimensions confined to this invocation's pixel.
fn primary_sample(dim: u32) -> f32 {
    let u = to_unit(pcg_hash(sample_key + pcg_hash(dim)));
    if dim == 0u { return (pixel_xy.x + u) / f32(frame.width); }
    if dim == 1u { return (pixel_xy.y + u) / f32(frame.height); }
    return u;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let slot = id.x + id.y * groups.x * 64u;
    if slot >= pass_info.pixel_count { return; }
    let pixel = pass_info.first_pixel + slot;
    if pixel >= frame.width * frame.height { return; }
    pixel_xy = vec2<f32>(f32(pixel % frame.width), f32(pixel / frame.width));
    var sum = film[pixel].xyz;
    var rays = 0u;
    var dropped = 0u;
    let pixel_key = pcg_hash(frame.seed ^ pcg_hash(pixel));
    for (var s = 0u; s < pass_info.samples; s++) {
        sample_key = pcg_hash(pixel_key ^ pcg_hash(pass_info.first_sample + s));
        let p = sample_path(frame.max_depth, false);
        rays += p.rays;
        let l = p.radiance;
        // A sample with a NaN, an infinity or a negative component never reaches the film.
        if all(l >= vec3<f32>(0.0)) && all(l <= vec3<f32>(3.0e38)) {
            sum += l;
        } else {
            dropped++;
        }
    }
    film[pixel] = vec4<f32>(sum, 0.0);
    atomicAdd(&counters[0], rays);
    if dropped > 0u { atomicAdd(&counters[1], dropped); }
}
