// Bidirectional path tracing: each invocation adds `pass_info.samples` independent samples to
// one pixel of [first_pixel, first_pixel + pixel_count). The strategies with t >= 2 go to the
// pixel's float sums; the light-tracing strategy (t = 1) lands anywhere, so it is splatted into
// the fixed-point film, which makes the image the same however the samples are split.

#import bdpt
#import film
#import rng

struct Pass {
    first_sample: u32,   // index of the first sample of this pass (per pixel)
    samples: u32,        // samples per pixel in this pass
    first_pixel: u32,
    pixel_count: u32,
    splat_scale: f32,    // light-tracing splats are multiplied by this before the film's scale
    only_s: i32,         // diagnostics: >= 0 renders only strategies with this s
    only_t: i32,         // ... with this t
    unweighted: u32,     // 1: without MIS weights (with only_s and only_t: one strategy alone)
}

// Sum of the samples' t >= 2 radiance, linear RGB; w unused.
@group(0) @binding(8) var<storage, read_write> film: array<vec4<f32>>;
// [0]: rays traced, [1]: samples and splats dropped by the guard (NaN, infinite or negative
// values, or samples cut short).
@group(0) @binding(9) var<storage, read_write> counters: array<atomic<u32>, 2>;

// Per-dispatch parameters (see src/gpu/shader.rs DISPATCH_PARAMS_BINDING).
@group(0) @binding(31) var<storage, read> pass_info: Pass;

const SALT_DITHER: u32 = 0xd17e4a11u;

var<private> sample_key: u32;
var<private> pixel_xy: vec2<f32>;
var<private> guarded_splats: u32;

// As the path tracer's: a hash of (seed, pixel, sample, dimension), the film confined to the pixel.
fn primary_sample(dim: u32) -> f32 {
    let u = to_unit(pcg_hash(sample_key + pcg_hash(dim)));
    if dim == stream_dim(STREAM_CAMERA, 0u) { return (pixel_xy.x + u) / f32(frame.width); }
    if dim == stream_dim(STREAM_CAMERA, 1u) { return (pixel_xy.y + u) / f32(frame.height); }
    return u;
}

fn valid(l: vec3<f32>) -> bool {
    return all(l >= vec3<f32>(0.0)) && all(l <= vec3<f32>(3.0e38));
}

// The light-tracing strategy's splats; the others are in the sample's radiance.
fn record_strategy(s: u32, t: u32, film_position: vec2<f32>, value: vec3<f32>) {
    if t != 1u { return; }
    let v = value * pass_info.splat_scale;
    if !valid(v) {
        guarded_splats++;
        return;
    }
    let dither = to_unit(pcg_hash(sample_key ^ pcg_hash(s ^ SALT_DITHER)));
    film_splat(pixel_at(film_position, frame.width, frame.height), v, dither);
}

fn record_length(segments: u32) {}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let slot = id.x + id.y * groups.x * 64u;
    if slot >= pass_info.pixel_count { return; }
    let pixel = pass_info.first_pixel + slot;
    if pixel >= frame.width * frame.height { return; }
    pixel_xy = vec2<f32>(f32(pixel % frame.width), f32(pixel / frame.width));
    // This invocation's subpath vertices; the host sizes dispatches to the buffer.
    vertex_base = slot * 2u * light_base();
    if vertex_base + 2u * light_base() > vertex_capacity() { return; }
    var sum = film[pixel].xyz;
    var rays = 0u;
    var dropped = 0u;
    guarded_splats = 0u;
    let strategies = StrategyFilter(pass_info.only_s, pass_info.only_t, pass_info.unweighted != 0u);
    let pixel_key = pcg_hash(frame.seed ^ pcg_hash(pixel));
    for (var s = 0u; s < pass_info.samples; s++) {
        sample_key = pcg_hash(pixel_key ^ pcg_hash(pass_info.first_sample + s));
        let p = sample_bdpt(strategies, frame.max_depth);
        rays += p.rays;
        // A sample whose connections were cut short (see BdptSample) is counted as guarded:
        // its splats are in, its own radiance is not.
        if valid(p.radiance) && p.complete { sum += p.radiance; } else { dropped++; }
    }
    film[pixel] = vec4<f32>(sum, 0.0);
    atomicAdd(&counters[0], rays);
    dropped += guarded_splats;
    if dropped > 0u { atomicAdd(&counters[1], dropped); }
}
