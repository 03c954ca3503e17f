// Chain starts: chain c replays bootstrap path starts[c], chosen on the host with probability
// proportional to its I (systematic resampling, src/mlt/resample.rs), so no start-up bias
// remains. On the bidirectional sampler the bootstrap path was a full bidirectional sample: the
// chain takes one of its strategies (s, t) with probability proportional to that strategy's
// luminance (a weighted reservoir over them), so (length, strategy, path) is chosen in
// proportion to the multiplexed target I; its strategy number is set to a uniform point of the
// strategy's share of [0,1), and its F is n times the strategy's value (what sample_strategy
// gives for these numbers: its subpaths are the full sample's prefixes). The host then orders
// the chains by length.

#import mlt

struct Pass {
    first: u32,          // the dispatch starts chains [first, first + count)
    count: u32,
}

@group(0) @binding(10) var<storage, read> starts: array<u32>;
@group(0) @binding(11) var<storage, read_write> chains: array<Chain>;
@group(0) @binding(12) var<storage, read_write> chain_u: array<f32>;

// Per-dispatch parameters (see src/gpu/shader.rs DISPATCH_PARAMS_BINDING).
@group(0) @binding(31) var<storage, read> pass_info: Pass;

const SALT_RESERVOIR: u32 = 0x2e5e2f0au;
const SALT_STRATEGY: u32 = 0x57a7e6f1u;

var<private> stream_key: u32;
// The strategy number, once chosen (< 0: the bootstrap stream's own).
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

fn record_length(segments: u32, luminance: f32) {}

// A weighted reservoir of one: strategy j replaces the choice with probability l_j / sum so far.
fn record_strategy(s: u32, t: u32, film_position: vec2<f32>, value: vec3<f32>) {
    let luminance = luminance(value);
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

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let slot = id.x + id.y * groups.x * 64u;
    if slot >= pass_info.count { return; }
    let c = pass_info.first + slot;
    if c >= mlt.chains { return; }
    stream_key = bootstrap_key(starts[c]);
    vertex_base = slot * 2u * light_base();
    if !vertices_fit() { return; }
    strategy_value = -1.0;
    var segments = bootstrap_segments(starts[c]);
    var p: PathSample;
    if BIDIRECTIONAL && !TARGET_1D {
        reservoir_sum = 0.0;
        reservoir_count = 0u;
        chosen_s = 0u;
        chosen_t = 2u;
        chosen_value = vec3<f32>(0.0);
        let full = sample_bdpt(StrategyFilter(-1, -1, false));
        segments = chosen_s + chosen_t - 1u;
        let n = strategy_count(segments);
        let v = min(to_unit(pcg_hash(stream_key ^ SALT_STRATEGY)), 0.999);
        strategy_value = (f32(select(0u, chosen_s, n > 1u)) + v) / f32(n);
        p = PathSample(chosen_film, chosen_value * f32(n), full.rays);
    } else {
        p = evaluate(segments);
    }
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
