// Primary-sample-space Metropolis (Kelemen et al. 2002): the chain state, the target and
// Kelemen's mutations. Binding 6; the chains splat into the fixed-point film of film.wgsl.
//
// The target is either the path sampler's path (path.wgsl; every chain samples all lengths) or,
// with BIDIRECTIONAL, multiplexed MLT over the bidirectional sampler (bdpt.wgsl
// `sample_strategy`): each chain keeps one path length, its `segments`, and a proposal's
// strategy comes from a primary sample.
//
// Three override constants exist for tests of the Metropolis machinery itself (they are compiled
// out of renders): TARGET_1D replaces the path sampler by the seed lecture's 1D function
// f(x) = (x - 0.5)^2 on the film's x axis; TARGET_TIME_1D by a narrow pulse in the path's time
// (`time_pulse`, with MOTION on), shown on the film's x axis; SMALL_STEP_UNIFORM replaces
// Kelemen's exponential small step by the lecture's uniform one, x + hi (xi - 0.5).

#import rng
#import path
#import bdpt
#import film

override TARGET_1D: bool = false;
override TARGET_TIME_1D: bool = false;
override SMALL_STEP_UNIFORM: bool = false;
override BIDIRECTIONAL: bool = false;

// Derived, not set by the host (a single constant, so that src/gpu/prune.rs removes the code
// of the sampler a kernel does not run): whether the chains run the bidirectional sampler's
// paths, and not the path sampler's or a 1D test target.
override BIDIRECTIONAL_PATHS: bool = BIDIRECTIONAL && !(TARGET_1D || TARGET_TIME_1D);

struct MltParams {
    chains: u32,
    state_dims: u32,          // dimensions stored per chain; later ones are drawn fresh per proposal
    large_step: f32,          // probability of a large step
    small_lo: f32,            // Kelemen's s1: smallest small-step size, in [0,1) units
    small_hi: f32,            // Kelemen's s2: largest
    small_log_ratio: f32,     // ln(s2 / s1)
    film_log_ratio_x: f32,    // ln(hi / lo) of the film's x steps
    film_log_ratio_y: f32,
    film_lo_x: f32,           // small-step sizes of the two film dimensions (pixel scale)
    film_hi_x: f32,
    film_lo_y: f32,
    film_hi_y: f32,
    lens_step: f32,           // probability that a small step moves the camera stream only (BIDIRECTIONAL)
    large_weighting: u32,     // 1: Kelemen's weighting of large steps (see LengthWeights)
    lum_scale: f32,           // I times this is near 1 (1 / the bootstrap's b): for the large-step sums
    tally_scale: f32,         // the bootstrap's per-length luminance sums are in units of this times FILM_SCALE
    epoch: u32,               // restarts so far: each has its own bootstrap and chain keys
    time_hi: f32,             // largest small step of the path's time (moving scenes); 0: kept
    time_log_ratio: f32,      // ln(time_hi / smallest time step)
    direct_emission: u32,     // paths of at most this many segments are rendered apart (mlt_start.wgsl MODE_DIRECT); 0: none
    bootstrap_scale: f32,     // > 0: this epoch's bootstrap joins the image (mlt_start.wgsl), its splats' factor
    bootstrap_first_pixel: u32, // where the bootstrap's part of the film starts
    // Per path length (index `segments`; 0 for the path sampler's chains, which have every
    // length), refreshed by the host as the render runs (src/mlt/mod.rs). In this buffer, not
    // a binding of its own: the start kernel binds as many storage buffers as lavapipe allows.
    lengths: array<LengthWeights>,
}

// What the splats of one path length are weighted by (MltParams::lengths).
struct LengthWeights {
    // A splat of F is F w splat_weight, w = (1 - a) / (I + large_density) for the current path
    // and (a + [large step]) / (I' + large_density) for the proposal (Kelemen et al. 2002, eq. 9
    // with the chains of a length as one sampler): splat_weight = b_k / (share_k b_0), with b_k
    // the length's pooled b, share_k the fraction of chains of that length, b_0 the bootstrap's b.
    splat_weight: f32,
    // p_large b_k with Kelemen's weighting (else 0), plus bootstrap_density.
    large_density: f32,
    small_scale: f32,         // factor on the small-step sizes of the path dimensions (adaptive size)
    // The epoch's bootstrap as a sampler of the image (src/mlt/lengths.rs): its paths per
    // mutation of the length's chains, times b_k; 0 where the bootstrap is not in the image.
    bootstrap_density: f32,
}

// One chain's current path (80 bytes). Its primary samples are in `chain_samples`.
struct Chain {
    film_x: f32,              // film position of the current path, [0,1)
    film_y: f32,
    lum: f32,                 // I = luminance(F) of the current path; 0: no contribution
    iteration: u32,           // iterations done
    f: vec4<f32>,             // F, linear RGB; w unused
    accepted: u32,            // proposals accepted
    rejected_run: u32,        // proposals rejected since the last acceptance
    longest_rejected_run: u32,
    large_accepted: u32,      // large-step proposals accepted
    lum_sum: f32,             // sum over iterations of the state's I after the iteration
    lum_sq_sum: f32,          // sum of I^2
    lum_lag_sum: f32,         // sum of I after times I before the iteration (lag-1 products)
    segments: u32,            // the chain's path length (BIDIRECTIONAL), else 0
    stored_dims: u32,         // dimensions held in chain_samples; later ones are fresh per proposal (mlt_step.wgsl)
}

@group(0) @binding(6) var<storage, read> mlt: MltParams;
// Each chain's primary samples, four dimensions per texel (f32 bits): dimensions 4q .. 4q + 3 of
// chain c in texel q * mlt.chains + c of a data image (scene.wgsl `data_texel`). lavapipe loads
// and stores a texel as one gather or scatter where a storage buffer costs a loop over the lanes
// per word: with the samples in a buffer (one f32 per dimension), mutations ran 7-17% slower.
@group(0) @binding(12) var chain_samples: texture_storage_2d_array<rgba32uint, read_write>;
// The kernels' counters (each kernel says what its words hold).
@group(0) @binding(9) var<storage, read_write> counters: array<atomic<u32>>;

// Units of the 64-bit sums of squares in the counters (the sums themselves are in FILM_SCALE).
const SQUARE_SCALE: f32 = 256.0;

// Adds `units` (finite, >= 0) to the 64-bit counter at counters[i], counters[i + 1].
fn add_fixed(i: u32, units: f32, dither: f32) {
    let q = fixed_point_words(units, dither);
    var h = q.y;
    if q.x != 0u {
        let old = atomicAdd(&counters[i], q.x);
        if old > 0xffffffffu - q.x { h++; }
    }
    if h != 0u { atomicAdd(&counters[i + 1u], h); }
}

// Texels per chain's `dims` dimensions.
fn chain_texels(dims: u32) -> u32 {
    return (dims + 3u) / 4u;
}

// Dimensions 4q .. 4q + 3 of chain c.
fn chain_texel(c: u32, q: u32) -> vec4<f32> {
    let t = data_texel(q * mlt.chains + c);
    return bitcast<vec4<f32>>(textureLoad(chain_samples, t.xy, t.z));
}

fn set_chain_texel(c: u32, q: u32, u: vec4<f32>) {
    let t = data_texel(q * mlt.chains + c);
    textureStore(chain_samples, t.xy, t.z, bitcast<vec4<u32>>(u));
}

// Salts that separate the uses of one iteration's random numbers.
const SALT_LARGE: u32 = 0x1a2b3c4du;
const SALT_ACCEPT: u32 = 0x5e6f7081u;
const SALT_BOOTSTRAP: u32 = 0xb0075eedu;
const SALT_CHAIN: u32 = 0xc4a1c4a1u;
const SALT_EPOCH: u32 = 0xe90c4e90u;

// The random stream of bootstrap path i of this epoch: replayed exactly when a chain starts from it.
fn bootstrap_key(i: u32) -> u32 {
    return pcg_hash(frame.seed ^ pcg_hash(i ^ SALT_BOOTSTRAP) ^ pcg_hash(mlt.epoch ^ SALT_EPOCH));
}

fn stream_value(key: u32, dim: u32) -> f32 {
    return to_unit(pcg_hash(key + pcg_hash(dim)));
}

// The key of chain c's proposal at iteration n of this epoch.
fn proposal_key(c: u32, n: u32) -> u32 {
    return pcg_hash(pcg_hash(frame.seed ^ pcg_hash(c ^ SALT_CHAIN) ^ pcg_hash(mlt.epoch ^ SALT_EPOCH)) ^ pcg_hash(n));
}

// The film position's dimensions: the path sampler's first two, the camera stream's first two.
fn film_dim(axis: u32) -> u32 {
    if BIDIRECTIONAL { return stream_dim(STREAM_CAMERA, axis); }
    return axis;
}

// The path's time (moving scenes): the path sampler's dimension after the film, the camera
// stream's third.
fn path_time_dim() -> u32 {
    if BIDIRECTIONAL { return time_dim(); }
    return CAMERA_DIMS;
}

// Whether dimension `dim` is the path's time.
fn is_time_dim(dim: u32) -> bool {
    return time_dims() > 0u && dim == path_time_dim();
}

// Kelemen's small step of dimension `dim` from value u: a perturbation of size
// hi exp(-ln(hi/lo) xi) in [lo, hi] with a random sign, wrapped around [0,1). Symmetric. The
// path dimensions' sizes are scaled by `scale` (the adaptive size), the film's are in pixels.
fn small_step(u: f32, dim: u32, key: u32, scale: f32) -> f32 {
    let h = pcg_hash(key + pcg_hash(dim));
    var hi = mlt.small_hi * scale;
    var log_ratio = mlt.small_log_ratio;
    if dim == film_dim(0u) { hi = mlt.film_hi_x; log_ratio = mlt.film_log_ratio_x; }
    if dim == film_dim(1u) { hi = mlt.film_hi_y; log_ratio = mlt.film_log_ratio_y; }
    // The seed lecture's exponential mutation of time, with its own sizes.
    if is_time_dim(dim) { hi = mlt.time_hi; log_ratio = mlt.time_log_ratio; }
    var v: f32;
    if SMALL_STEP_UNIFORM {
        v = u + hi * (to_unit(h) - 0.5);
    } else {
        let size = hi * exp(-log_ratio * to_unit(h));
        v = u + select(size, -size, (h & 1u) == 1u);
    }
    v = v - floor(v);
    return select(v, 0.0, v >= 1.0);   // -tiny wraps to 1 - tiny, which may round to 1
}

// The function the chains sample: a light path of `segments` segments (BIDIRECTIONAL) or of any
// length from the primary samples, or the 1D test target.
fn evaluate(segments: u32) -> PathSample {
    if TARGET_1D {
        let x = primary_sample(0u);
        let f = (x - 0.5) * (x - 0.5);
        return PathSample(vec2<f32>(x, 0.5), vec3<f32>(f), 0u, vec3<f32>(0.0));
    }
    if TARGET_TIME_1D {
        let t = primary_sample(path_time_dim());
        return PathSample(vec2<f32>(t, 0.5), vec3<f32>(time_pulse(t)), 0u, vec3<f32>(0.0));
    }
    if BIDIRECTIONAL {
        let p = sample_strategy(segments);
        // The chains' target leaves out the paths rendered apart.
        let value = select(p.radiance, vec3<f32>(0.0), rendered_apart(p.s, segments + 1u - p.s));
        return PathSample(p.film, value, p.rays, vec3<f32>(0.0));
    }
    return sample_path(frame.max_depth, false);
}

// Direct emission of at most this many segments is path-traced (see mlt_start.wgsl).
const PATH_DIRECT_DEPTH: u32 = 2u;

// Whether direct emission (mlt_start.wgsl MODE_DIRECT) renders the paths of strategy (s, t)
// apart from the chains: those of at most mlt.direct_emission segments and, where it is
// path-traced, those of at most that many past the camera's delta prefix (camera_delta_prefix:
// an emitter, or with two segments a surface lit directly, seen through smooth glass or
// reflected by it). The camera's rays and light sampling make them, as easily as those seen
// directly: the chains spent most of their mutations there on a few pixels, and their b rested
// on the rare large steps that land on them. For s >= 2 the count past the prefix is at least s + 1,
// so only the path tracer's strategies (s = 0, 1) give such paths.
fn rendered_apart(s: u32, t: u32) -> bool {
    if mlt.direct_emission == 0u { return false; }
    let segments = s + t - 1u;
    if segments <= mlt.direct_emission { return true; }
    return mlt.direct_emission <= PATH_DIRECT_DEPTH && segments - camera_delta_prefix(t) <= mlt.direct_emission;
}

// TARGET_TIME_1D's function of time: a pulse 0.02 wide at 0.4 on a floor of 0.02, so half its
// integral lies in the pulse (tests/gpu/motion.rs has its twin).
fn time_pulse(t: f32) -> f32 {
    return select(0.02, 1.02, t >= 0.39 && t < 0.41);
}

// Whether this invocation's subpath vertices (vertex_base, set by the kernel) fit the buffer the
// host sized for its dispatches; the path sampler uses none.
fn vertices_fit() -> bool {
    return !BIDIRECTIONAL || vertex_base + 2u * light_base() <= vertex_capacity();
}

// The stored dimensions a chain of `segments` segments may read (BIDIRECTIONAL: its length's;
// the path sampler's chains have every length): what a chain start writes (at the Cornell box's
// max depth 8, 30 of the 90 stored for a chain of 3 segments). An accepted proposal then writes
// only those it read (mlt_step.wgsl).
fn chain_dims(segments: u32) -> u32 {
    if !BIDIRECTIONAL_PATHS { return mlt.state_dims; }
    return min(dims_for_length(segments), mlt.state_dims);
}

// The path length of bootstrap path i: every length in turn (multiplexed MLT), else 0.
fn bootstrap_segments(i: u32) -> u32 {
    return select(0u, i % frame.max_depth + 1u, BIDIRECTIONAL);
}

fn film_pixel(film: vec2<f32>) -> u32 {
    return pixel_at(film, frame.width, frame.height);
}

// A bootstrap path's splat into the epoch's bootstrap film: `value`, one strategy's contribution
// to a path of `segments` segments, whose target for the chains is `lum`, weighted by the
// balance heuristic between the bootstrap and the length's chains (see LengthWeights).
fn bootstrap_splat(film: vec2<f32>, value: vec3<f32>, lum: f32, segments: u32) {
    if mlt.bootstrap_scale <= 0.0 { return; }
    let l = mlt.lengths[segments];
    let w = l.bootstrap_density / (lum + l.large_density) * mlt.bootstrap_scale;
    let v = value * w;
    if !(w > 0.0 && all(v >= vec3<f32>(0.0)) && all(v <= vec3<f32>(3.0e38))) { return; }
    film_splat(mlt.bootstrap_first_pixel + film_pixel(film), v, 0.5);
}
