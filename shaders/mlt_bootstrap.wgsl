// Metropolis bootstrap: independent paths of the chains' target; each keeps only its scalar
// contribution I = luminance(F). Its random stream is its index, so chains can replay it.
// On the bidirectional sampler a bootstrap path is a full bidirectional sample (every strategy
// of every length of one pair of subpaths): its I is the luminance of all its strategies, and
// it adds each length's luminance to that length's sums, which estimate b_k (src/mlt/lengths.rs).
// A chain started from it takes one of its strategies (mlt_init.wgsl).

#import mlt

struct Pass {
    first: u32,          // index of this dispatch's first path
    count: u32,          // paths in this dispatch
}

@group(0) @binding(8) var<storage, read_write> contributions: array<f32>;
// counters: [0] rays traced, [1] paths dropped by the guard (NaN, infinite or negative radiance,
// or a full sample cut short); then per path length k, from 2 + TALLY_WORDS k: the full
// samples' sum of the length's luminance times tally_scale (64-bit, FILM_SCALE units) and of
// its square (SQUARE_SCALE units).
const TALLY_WORDS: u32 = 4u;
const SALT_TALLY: u32 = 0x7a11e5edu;

// Per-dispatch parameters (see src/gpu/shader.rs DISPATCH_PARAMS_BINDING).
@group(0) @binding(31) var<storage, read> pass_info: Pass;
var<private> stream_key: u32;

fn primary_sample(dim: u32) -> f32 {
    return stream_value(stream_key, dim);
}

var<private> total: f32;

fn record_strategy(s: u32, t: u32, film_position: vec2<f32>, value: vec3<f32>) {
    total += luminance(value);
}

fn record_length(segments: u32, luminance: f32) {
    let v = luminance * mlt.tally_scale;
    if !(v > 0.0 && v < 3.0e38) { return; }
    let dither = to_unit(pcg_hash(stream_key ^ pcg_hash(segments ^ SALT_TALLY)));
    add_fixed(2u + TALLY_WORDS * segments, v * FILM_SCALE, dither);
    add_fixed(4u + TALLY_WORDS * segments, v * v * SQUARE_SCALE, dither);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let k = id.x + id.y * groups.x * 64u;
    if k >= pass_info.count { return; }
    let i = pass_info.first + k;
    stream_key = bootstrap_key(i);
    vertex_base = k * 2u * light_base();
    if !vertices_fit() { return; }
    var guarded = false;
    var lum: f32;
    if BIDIRECTIONAL && !TARGET_1D {
        total = 0.0;
        let full = sample_bdpt(StrategyFilter(-1, -1, false));
        atomicAdd(&counters[0], full.rays);
        lum = total;
        // A sample cut short (see BdptSample) has recorded part of its lengths.
        guarded = !full.complete || !(lum >= 0.0 && lum <= 3.0e38);
    } else {
        let p = evaluate(bootstrap_segments(i));
        atomicAdd(&counters[0], p.rays);
        lum = luminance(p.radiance);
        guarded = !(all(p.radiance >= vec3<f32>(0.0)) && all(p.radiance <= vec3<f32>(3.0e38)) && lum <= 3.0e38);
    }
    if guarded { lum = 0.0; }
    if guarded { atomicAdd(&counters[1], 1u); }
    contributions[i] = lum;
}
