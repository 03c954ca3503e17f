// Starting Metropolis chains, the short paths rendered apart and the bootstrap's film, in four
// passes of one kernel (one compile instead of several: the passes share the samplers, which are
// most of the code).
//
// Bootstrap (mode 0): independent paths of the chains' target; each keeps only its scalar
// contribution I = luminance(F). Its random stream is its index, so chains can replay it.
// On the bidirectional sampler a bootstrap path is a full bidirectional sample (every strategy
// of every length of one pair of subpaths): its I is the luminance of all its strategies, and
// it adds each length's luminance to that length's sums, which estimate b_k (src/mlt/lengths.rs).
//
// Chain starts (mode 1): chain c replays bootstrap path resampling[c], chosen on the host with
// probability proportional to its I (systematic resampling, src/mlt/resample.rs), so no
// start-up bias remains. On the bidirectional sampler each bootstrap path also picks one of its
// strategies (s, t) with probability proportional to that strategy's luminance (a weighted
// reservoir over them), so (length, strategy, path) is chosen in proportion to the multiplexed
// target I, and stores it; the chain replays that strategy alone (only the subpaths it needs,
// one connection: far cheaper than the full sample). Its strategy number is set to a
// uniform point of the strategy's share of [0,1), and its F is n times the strategy's value
// (what sample_strategy gives for these numbers: its subpaths are the full sample's prefixes).
// The host then orders the chains by length.
//
// Direct emission (mode 2, mlt.direct_emission, bidirectional sampler): paths of one segment
// (an emitter the camera sees) are a function of the film position alone, which samples
// stratified per pixel resolve quickly, while chains given them spend most of their mutations
// there (56% of the chains on the Cornell box, whose light holds half of b); paths of two
// segments (direct lighting) are nearly as easy for an independent sample and hold much of
// b. So no chain starts on the paths of at most mlt.direct_emission segments (the bootstrap
// leaves them out of I), and this mode renders them: sample pass_info.sample of each pixel in
// the dispatch, from a camera ray stratified in the pixel, added to the film's second part
// (pixels .. 2 pixels), which the host divides by the samples per pixel. Up to
// PATH_DIRECT_DEPTH segments a path-traced sample (light sampling and BSDF sampling under MIS)
// makes every such path a bidirectional one can: a light vertex seen by the camera (t = 1)
// ends a path of two segments only on a surface the light can be sampled from; it was 2.7x
// faster and less noisy per sample (Cornell box at depth 2, 128x128, 67 per pixel: relMSE
// 5.3e-4 at 485k samples/s against 7.2e-4 at 182k). Longer paths include caustics (light,
// specular, diffuse, camera), which only light tracing makes from a point light: those get a
// full bidirectional sample of their lengths (a light vertex seen by the camera splats where it
// projects). The path-traced sample does not count the camera's leading delta bounces
// (mlt.wgsl rendered_apart): a light seen through glass is, like one seen directly, a function
// of the film position (and the lobes picked), but chains given it spent most of their
// mutations on a few pixels, and b rested on the rare large steps that land there
// (glass-light, whose bulb is seen only through its glass: 64% of the chains on 3 segments, and
// b 4-9% low).

#import mlt

struct Pass {
    first: u32,          // the dispatch runs bootstrap paths (mode 0), chains (1) or pixels (2, 3) [first, first + count)
    count: u32,
    mode: u32,           // MODE_BOOTSTRAP, MODE_CHAIN_STARTS, MODE_DIRECT or MODE_FOLD (pixels)
    sample: u32,         // MODE_DIRECT: the sample number in every pixel
    strategies: u32,     // bidirectional sampler: where the bootstrap paths' strategies start in `resampling`
}

const MODE_BOOTSTRAP: u32 = 0u;
const MODE_CHAIN_STARTS: u32 = 1u;   // the mode none of the others is
const MODE_DIRECT: u32 = 2u;
const MODE_FOLD: u32 = 3u;

// The resampling's input and output in one buffer (a kernel may bind at most 32 storage
// buffers): the bootstrap writes path i's contribution I (f32 bits) at i, and on the
// bidirectional sampler its strategy (s | t << 16) at pass_info.strategies + i; the host reads
// the contributions, then writes the bootstrap path chain c starts from at c.
@group(0) @binding(8) var<storage, read_write> resampling: array<u32>;
@group(0) @binding(11) var<storage, read_write> chains: array<Chain>;
// counters (direct emission): [0] and [1] the rays traced, 64-bit; then tally 0 (as below) of
// the paths past its segments.
// counters (bootstrap): [0] rays traced, [1] paths dropped by the guard (NaN, infinite or
// negative radiance, or a full sample cut short); then per path length k, from 2 +
// TALLY_WORDS k: the full samples' sum of the length's luminance times tally_scale (64-bit,
// FILM_SCALE units) and of its square (SQUARE_SCALE units); at k = 0 (no path has 0 segments)
// those of the longer paths rendered apart (mlt.wgsl rendered_apart).
const TALLY_WORDS: u32 = 4u;
const SALT_TALLY: u32 = 0x7a11e5edu;
const SALT_RESERVOIR: u32 = 0x2e5e2f0au;
const SALT_STRATEGY: u32 = 0x57a7e6f1u;
const SALT_DIRECT: u32 = 0xd1ec7e3du;
const SALT_APART: u32 = 0xa9a27a11u;

// Per-dispatch parameters (see src/gpu/shader.rs DISPATCH_PARAMS_BINDING).
@group(0) @binding(31) var<storage, read> pass_info: Pass;

var<private> stream_key: u32;
// Direct emission: the pixel of the sample being run, and whether the path sampler runs it.
var<private> direct_pixel: u32;
var<private> direct_path: bool;
// Bootstrap: the luminance of every strategy the chains take so far, of the path length's
// strategies (the chains' and the short paths'), and of the strategies of longer paths rendered
// apart (mlt.wgsl rendered_apart).
var<private> total: f32;
var<private> length_luminance: f32;
var<private> apart_luminance: f32;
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
    let u = stream_value(stream_key, dim);
    // Direct emission: the film confined to the sample's pixel, as in the path tracer (the path
    // sampler's film dimensions are 0 and 1).
    if pass_info.mode == MODE_DIRECT {
        let film_x = select(film_dim(0u), 0u, direct_path);
        let film_y = select(film_dim(1u), 1u, direct_path);
        if dim == film_x { return (f32(direct_pixel % frame.width) + u) / f32(frame.width); }
        if dim == film_y { return (f32(direct_pixel / frame.width) + u) / f32(frame.height); }
    }
    return u;
}

fn record_strategy(s: u32, t: u32, film_position: vec2<f32>, value: vec3<f32>) {
    let luminance = luminance(value);
    // Direct emission renders the paths of at most mlt.direct_emission segments (here, where it
    // is a full bidirectional sample: the paths rendered apart are then those alone); a light
    // vertex seen by the camera (t = 1) lands where it projects. Their lengths' b_k sets how
    // many samples it takes.
    if s + t - 1u <= mlt.direct_emission {
        length_luminance += luminance;
        if pass_info.mode == MODE_DIRECT {
            direct_splat(select(direct_pixel, film_pixel(film_position), t == 1u), value);
        }
        return;
    }
    // Longer paths rendered apart join direct emission's share of b, not their length's.
    if rendered_apart(s, t) {
        apart_luminance += luminance;
        return;
    }
    length_luminance += luminance;
    if pass_info.mode == MODE_BOOTSTRAP {
        total += luminance;
        let segments = s + t - 1u;
        bootstrap_splat(film_position, value, f32(strategy_count(segments)) * luminance, segments);
    }
    // A weighted reservoir of one: strategy j replaces the choice with probability l_j / sum so
    // far (a chain's replay records its one strategy, which it then keeps).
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

fn record_length(segments: u32) {
    let luminance = length_luminance;
    length_luminance = 0.0;
    if pass_info.mode != MODE_BOOTSTRAP { return; }
    add_tally(segments, luminance, SALT_TALLY);
}

// Adds a full sample's luminance to tally k (the bootstrap's counters, see `counters` above).
fn add_tally(k: u32, luminance: f32, salt: u32) {
    let v = luminance * mlt.tally_scale;
    if !(v > 0.0 && v < 3.0e38) { return; }
    let dither = to_unit(pcg_hash(stream_key ^ pcg_hash(k ^ salt)));
    add_fixed(2u + TALLY_WORDS * k, v * FILM_SCALE, dither);
    add_fixed(4u + TALLY_WORDS * k, v * v * SQUARE_SCALE, dither);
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
    resampling[i] = bitcast<u32>(lum);
    if BIDIRECTIONAL_PATHS { resampling[pass_info.strategies + i] = chosen_s | (chosen_t << 16u); }
}

// Adds pixel i of the bootstrap film to the chains' film (64-bit sums) and clears it.
fn fold(i: u32) {
    for (var w = 0u; w < FILM_WORDS; w += 2u) {
        let sum = i * FILM_WORDS + w;
        let part = (mlt.bootstrap_first_pixel + i) * FILM_WORDS + w;
        let low = atomicLoad(&splat_film[part]);
        let high = atomicLoad(&splat_film[part + 1u]);
        let old = atomicLoad(&splat_film[sum]);
        let carry = select(0u, 1u, old > 0xffffffffu - low);
        atomicStore(&splat_film[sum], old + low);
        atomicStore(&splat_film[sum + 1u], atomicLoad(&splat_film[sum + 1u]) + high + carry);
        atomicStore(&splat_film[part], 0u);
        atomicStore(&splat_film[part + 1u], 0u);
    }
}

// Adds a direct emission sample's value to the film's second part (pixels .. 2 pixels), unless
// it is negative or not finite.
fn direct_splat(pixel: u32, value: vec3<f32>) {
    let v = value * mlt.tally_scale;
    if all(v >= vec3<f32>(0.0)) && all(v <= vec3<f32>(3.0e38)) {
        film_splat(frame.width * frame.height + pixel, v, 0.5);
    }
}

// Direct emission's rays as a 64-bit count (counters [0] and [1]): a run of direct samples is long.
fn add_direct_rays(rays: u32) {
    let old = atomicAdd(&counters[0], rays);
    if old > 0xffffffffu - rays { atomicAdd(&counters[1], 1u); }
}

// Chain c's start from the path p of `segments` segments its bootstrap path gave.
fn finish_chain(c: u32, p: PathSample, segments: u32) {
    var lum = luminance(p.radiance);
    var f = p.radiance;
    if !(all(f >= vec3<f32>(0.0)) && all(f <= vec3<f32>(3.0e38)) && lum <= 3.0e38) {
        lum = 0.0;
        f = vec3<f32>(0.0);
    }
    let dims = chain_dims(segments);
    chains[c] = Chain(p.film.x, p.film.y, lum, 0u, vec4<f32>(f, 0.0), 0u, 0u, 0u, 0u, 0.0, 0.0, 0.0, segments, dims);
    // One loop over the dimensions (see mlt_step.wgsl's write-back).
    var u = vec4<f32>(0.0);
    for (var d = 0u; d < dims; d++) {
        if d % 4u == 0u { u = vec4<f32>(0.0); }
        u[d % 4u] = primary_sample(d);
        if d % 4u == 3u || d + 1u == dims { set_chain_texel(c, d / 4u, u); }
    }
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let slot = id.x + id.y * groups.x * 64u;
    if slot >= pass_info.count { return; }
    let i = pass_info.first + slot;
    let bootstrap = pass_info.mode == MODE_BOOTSTRAP;
    let direct = pass_info.mode == MODE_DIRECT;
    if pass_info.mode == MODE_FOLD {
        if i < frame.width * frame.height { fold(i); }
        return;
    }
    vertex_base = slot * 2u * light_base();
    if !vertices_fit() { return; }
    var path = i;
    strategy_value = -1.0;
    if direct {
        // Sample pass_info.sample of pixel i.
        if !BIDIRECTIONAL_PATHS { return; }
        if i >= frame.width * frame.height { return; }
        direct_pixel = i;
        stream_key = pcg_hash(pcg_hash(frame.seed ^ pcg_hash(i ^ SALT_DIRECT)) ^ pcg_hash(pass_info.sample));
        direct_path = mlt.direct_emission <= PATH_DIRECT_DEPTH;
        if direct_path {
            let p = sample_path(mlt.direct_emission, true);
            direct_splat(i, p.radiance);
            // The paths past direct_emission's segments: samples of their share of b (lengths.rs).
            add_tally(0u, luminance(p.tail), SALT_APART);
            add_direct_rays(p.rays);
            return;
        }
    } else {
        if !bootstrap && i >= mlt.chains { return; }
        // The bootstrap path this invocation runs: its own, or the one its chain starts from.
        if !bootstrap { path = resampling[i]; }
        stream_key = bootstrap_key(path);
    }
    // One call of each sampler, whichever the pass: the kernel holds each once.
    if BIDIRECTIONAL_PATHS {
        total = 0.0;
        length_luminance = 0.0;
        apart_luminance = 0.0;
        reservoir_sum = 0.0;
        reservoir_count = 0u;
        chosen_s = 0u;
        chosen_t = 2u;
        chosen_value = vec3<f32>(0.0);
        // Direct emission: the same sampler, on the paths of one segment; a chain start: on its
        // bootstrap path's strategy alone.
        var strategies = StrategyFilter(-1, -1, false);
        var segments = select(frame.max_depth, mlt.direct_emission, direct);
        if !bootstrap && !direct {
            let chosen = resampling[pass_info.strategies + path];
            strategies = StrategyFilter(i32(chosen & 0xffffu), i32(chosen >> 16u), false);
            segments = max((chosen & 0xffffu) + (chosen >> 16u), 2u) - 1u;
        }
        let full = sample_bdpt(strategies, segments);
        if direct {
            add_direct_rays(full.rays);
            return;
        }
        if bootstrap {
            add_tally(0u, apart_luminance, SALT_APART);
            // A sample cut short (see BdptSample) has recorded part of its lengths.
            finish_bootstrap(i, full.complete, total, full.rays);
            return;
        }
        // The length the host ordered the chains by (src/mlt/mod.rs strategy_length); the
        // replay reproduces the stored strategy.
        let length = segments;
        let n = strategy_count(length);
        let v = min(to_unit(pcg_hash(stream_key ^ SALT_STRATEGY)), 0.999);
        strategy_value = (f32(select(0u, chosen_s, n > 1u)) + v) / f32(n);
        finish_chain(i, PathSample(chosen_film, chosen_value * f32(n), full.rays, vec3<f32>(0.0)), length);
    } else {
        let segments = bootstrap_segments(path);
        let p = evaluate(segments);
        if bootstrap {
            let ok = all(p.radiance >= vec3<f32>(0.0)) && all(p.radiance <= vec3<f32>(3.0e38));
            if ok { bootstrap_splat(p.film, p.radiance, luminance(p.radiance), segments); }
            finish_bootstrap(i, ok, luminance(p.radiance), p.rays);
            return;
        }
        finish_chain(i, p, segments);
    }
}
