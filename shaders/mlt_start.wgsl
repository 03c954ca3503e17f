// Starting Metropolis chains, in two passes of one kernel (one compile instead of two: the
// passes share the samplers, which are most of the code).
//
// Bootstrap (mode 0): independent paths of the chains' target; each keeps only its scalar
// contribution I = luminance(F). Its random stream is its index, so chains can replay it.
// On the bidirectional sampler a bootstrap path is a full bidirectional sample (every strategy
// of every length of one pair of subpaths): its I is the luminance of all its strategies, and
// it adds each length's luminance to that length's sums, which estimate b_k (src/mlt/lengths.rs).
//
// Chain starts (mode 1): chain c replays bootstrap path starts[c], chosen on the host with
// probability proportional to its I (systematic resampling, src/mlt/resample.rs), so no
// start-up bias remains. On the bidirectional sampler the chain takes one of the full sample's
// strategies (s, t) with probability proportional to that strategy's luminance (a weighted
// reservoir over them), so (length, strategy, path) is chosen in proportion to the multiplexed
// target I; its strategy number is set to a uniform point of the strategy's share of [0,1), and
// its F is n times the strategy's value (what sample_strategy gives for these numbers: its
// subpaths are the full sample's prefixes). The host then orders the chains by length.

#import mlt

struct Pass {
    first: u32,          // the dispatch runs bootstrap paths (mode 0) or chains (mode 1) [first, first + count)
    count: u32,
    mode: u32,           // MODE_BOOTSTRAP or MODE_CHAIN_STARTS
}

const MODE_BOOTSTRAP: u32 = 0u;

@group(0) @binding(8) var<storage, read_write> contributions: array<f32>;
@group(0) @binding(10) var<storage, read> starts: array<u32>;
@group(0) @binding(11) var<storage, read_write> chains: array<Chain>;
@group(0) @binding(12) var<storage, read_write> chain_u: array<f32>;
// counters (bootstrap): [0] rays traced, [1] paths dropped by the guard (NaN, infinite or
// negative radiance, or a full sample cut short); then per path length k, from 2 +
// TALLY_WORDS k: the full samples' sum of the length's luminance times tally_scale (64-bit,
// FILM_SCALE units) and of its square (SQUARE_SCALE units).
const TALLY_WORDS: u32 = 4u;
const SALT_TALLY: u32 = 0x7a11e5edu;
const SALT_RESERVOIR: u32 = 0x2e5e2f0au;
const SALT_STRATEGY: u32 = 0x57a7e6f1u;

// Per-dispatch parameters (see src/gpu/shader.rs DISPATCH_PARAMS_BINDING).
@group(0) @binding(31) var<storage, read> pass_info: Pass;

var<private> stream_key: u32;
// Bootstrap: the luminance of every strategy so far.
var<private> total: f32;
// Chain starts: the strategy number, once chosen (< 0: the bootstrap stream's own), and the
// reservoir.
var<private> strategy_value: f32;
var<private> reservoir_sum: f32;
var<private> reservoir_count: u32;
var<private> chosen_s: u32;
var<private> chosen_t: u32;
var<private> chosen_film: vec2<f32>;
var<private> chosen_value: vec3<f32>;

fn primary_sample(dim: u32) -> f32 {
    if dim == strategy_dim() && strategy_value >= 0.0 { return strategy_value; }
    return stream_value(stream_key, dim);
}

fn record_strategy(s: u32, t: u32, film_position: vec2<f32>, value: vec3<f32>) {
    let luminance = luminance(value);
    if pass_info.mode == MODE_BOOTSTRAP {
        total += luminance;
        return;
    }
    // A weighted reservoir of one: strategy j replaces the choice with probability l_j / sum so far.
    if !(luminance > 0.0 && luminance <= 3.0e38) { return; }
    reservoir_sum += luminance;
    reservoir_count++;
    let u = to_unit(pcg_hash(stream_key ^ pcg_hash(reservoir_count ^ SALT_RESERVOIR)));
    if u * reservoir_sum < luminance {
        chosen_s = s;
        chosen_t = t;
        chosen_film = film_position;
        chosen_value = value;
    }
}

fn record_length(segments: u32, luminance: f32) {
    if pass_info.mode != MODE_BOOTSTRAP { return; }
    let v = luminance * mlt.tally_scale;
    if !(v > 0.0 && v < 3.0e38) { return; }
    let dither = to_unit(pcg_hash(stream_key ^ pcg_hash(segments ^ SALT_TALLY)));
    add_fixed(2u + TALLY_WORDS * segments, v * FILM_SCALE, dither);
    add_fixed(4u + TALLY_WORDS * segments, v * v * SQUARE_SCALE, dither);
}

// Bootstrap path i's contribution and its guard.
fn finish_bootstrap(i: u32, radiance_ok: bool, lum_in: f32, rays: u32) {
    atomicAdd(&counters[0], rays);
    var lum = lum_in;
    let guarded = !radiance_ok || !(lum >= 0.0 && lum <= 3.0e38);
    if guarded {
        lum = 0.0;
        atomicAdd(&counters[1], 1u);
    }
    contributions[i] = lum;
}

// Chain c's start from the path p of `segments` segments its bootstrap path gave.
fn finish_chain(c: u32, p: PathSample, segments: u32) {
    var lum = luminance(p.radiance);
    var f = p.radiance;
    if !(all(f >= vec3<f32>(0.0)) && all(f <= vec3<f32>(3.0e38)) && lum <= 3.0e38) {
        lum = 0.0;
        f = vec3<f32>(0.0);
    }
    chains[c] = Chain(p.film.x, p.film.y, lum, 0u, vec4<f32>(f, 0.0), 0u, 0u, 0u, 0u, 0.0, 0.0, 0.0, segments);
    for (var d = 0u; d < mlt.state_dims; d++) {
        chain_u[d * mlt.chains + c] = primary_sample(d);
    }
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let slot = id.x + id.y * groups.x * 64u;
    if slot >= pass_info.count { return; }
    let i = pass_info.first + slot;
    let bootstrap = pass_info.mode == MODE_BOOTSTRAP;
    if !bootstrap && i >= mlt.chains { return; }
    vertex_base = slot * 2u * light_base();
    if !vertices_fit() { return; }
    // The bootstrap path this invocation runs: its own, or the one its chain starts from.
    let path = select(starts[i], i, bootstrap);
    stream_key = bootstrap_key(path);
    strategy_value = -1.0;
    // One call of each sampler, whichever the pass: the kernel holds each once.
    if BIDIRECTIONAL && !test_target() {
        total = 0.0;
        reservoir_sum = 0.0;
        reservoir_count = 0u;
        chosen_s = 0u;
        chosen_t = 2u;
        chosen_value = vec3<f32>(0.0);
        let full = sample_bdpt(StrategyFilter(-1, -1, false));
        if bootstrap {
            // A sample cut short (see BdptSample) has recorded part of its lengths.
            finish_bootstrap(i, full.complete, total, full.rays);
            return;
        }
        let segments = chosen_s + chosen_t - 1u;
        let n = strategy_count(segments);
        let v = min(to_unit(pcg_hash(stream_key ^ SALT_STRATEGY)), 0.999);
        strategy_value = (f32(select(0u, chosen_s, n > 1u)) + v) / f32(n);
        finish_chain(i, PathSample(chosen_film, chosen_value * f32(n), full.rays), segments);
    } else {
        let segments = bootstrap_segments(path);
        let p = evaluate(segments);
        if bootstrap {
            let ok = all(p.radiance >= vec3<f32>(0.0)) && all(p.radiance <= vec3<f32>(3.0e38));
            finish_bootstrap(i, ok, luminance(p.radiance), p.rays);
            return;
        }
        finish_chain(i, p, segments);
    }
}
