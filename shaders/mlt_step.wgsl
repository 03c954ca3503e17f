// Metropolis iterations for every chain at once: mutate, trace, accept, splat, in one kernel.
//
// A proposal is computed from the chain's stored samples on demand: dimension d of the proposal
// is a fresh uniform (large step) or Kelemen's small step of the stored value, with random
// numbers keyed by (chain, iteration, d). Only an accepted proposal is written back, and only
// the dimensions it read (up to the last one): those past a chain's `stored_dims` are fresh for
// every proposal. That is exact: the path reads its dimensions in turn, so which it reads
// depends on the values read alone, and the target does not depend on the others; resampling
// those from the uniform distribution after every iteration is then a Gibbs step that keeps
// the target, and a small step of a uniform is a uniform. It also keeps a chain from
// remembering values of dimensions its path no longer uses.
// A lens step (BIDIRECTIONAL) is a small step of the camera stream alone: the light subpath and
// the strategy stay, as in Veach's lens and caustic perturbations.

#import mlt

struct Pass {
    iterations: u32,     // iterations per chain in this dispatch
    first_chain: u32,    // the dispatch runs chains [first_chain, first_chain + chain_count)
    chain_count: u32,
}

// counters: [0] rays traced, [1] proposals dropped by the guard, [2] proposals accepted; then
// per path length k (LengthWeights' index) LENGTH_WORDS words from 3 + LENGTH_WORDS k: small
// steps proposed, small steps accepted, large steps, and the large steps' sums of I lum_scale
// (64-bit fixed point, FILM_SCALE units) and of its square (SQUARE_SCALE units), for the pooled b.
@group(0) @binding(11) var<storage, read_write> chains: array<Chain>;

// Per-dispatch parameters (see src/gpu/shader.rs DISPATCH_PARAMS_BINDING).
@group(0) @binding(31) var<storage, read> pass_info: Pass;

const LENGTH_WORDS: u32 = 7u;
const SALT_LENS: u32 = 0x1e45c0deu;
const SALT_SUMS: u32 = 0x5c0fe11au;

var<private> chain_index: u32;
var<private> proposal_key_value: u32;
var<private> large: bool;
var<private> lens: bool;
var<private> step_scale: f32;
var<private> stored_dims: u32;   // the chain's
var<private> dims_read: u32;     // by the proposal: one past the last stored dimension it read

fn proposal_sample(dim: u32) -> f32 {
    if dim < mlt.state_dims { dims_read = max(dims_read, dim + 1u); }
    if large || dim >= stored_dims { return stream_value(proposal_key_value, dim); }
    return proposal_value(chain_texel(chain_index, dim / 4u)[dim % 4u], dim);
}

// The proposal's value of dimension `dim`, whose current value is u where the chain stores it.
fn proposal_value(u: f32, dim: u32) -> f32 {
    if large || dim >= stored_dims { return stream_value(proposal_key_value, dim); }
    if lens && dim % STREAMS != STREAM_CAMERA { return u; }
    if is_time_dim(dim) && mlt.time_hi <= 0.0 { return u; }
    return small_step(u, dim, proposal_key_value, step_scale);
}

fn primary_sample(dim: u32) -> f32 {
    return proposal_sample(dim);
}

// A splat's channel is at most 1 / 0.0722 (F/I of pure blue) times splat_weight (near 1, see
// LengthWeights): far inside the film's range. Rounded to nearest.
fn splat(pixel: u32, value: vec3<f32>) {
    film_splat(pixel, value, 0.5);
}

// Only the bootstrap records what the bidirectional sampler's full samples give.
fn record_strategy(s: u32, t: u32, film_position: vec2<f32>, value: vec3<f32>) {}
fn record_length(segments: u32) {}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let slot = id.x + id.y * groups.x * 64u;
    if slot >= pass_info.chain_count { return; }
    let c = pass_info.first_chain + slot;
    if c >= mlt.chains { return; }
    chain_index = c;
    vertex_base = slot * 2u * light_base();
    if !vertices_fit() { return; }
    var chain = chains[c];
    let weights = mlt.lengths[chain.segments];
    step_scale = weights.small_scale;
    var rays = 0u;
    var guarded = 0u;
    var accepted = 0u;
    var small_proposed = 0u;
    var small_accepted = 0u;
    var large_count = 0u;
    var large_sum = 0.0;
    var large_square_sum = 0.0;
    for (var it = 0u; it < pass_info.iterations; it++) {
        proposal_key_value = proposal_key(c, chain.iteration);
        large = to_unit(pcg_hash(proposal_key_value ^ SALT_LARGE)) < mlt.large_step;
        lens = BIDIRECTIONAL && !large && to_unit(pcg_hash(proposal_key_value ^ SALT_LENS)) < mlt.lens_step;
        stored_dims = chain.stored_dims;
        dims_read = 0u;
        let p = evaluate(chain.segments);
        rays += p.rays;
        var f = p.radiance;
        var lum = luminance(f);
        if !(all(f >= vec3<f32>(0.0)) && all(f <= vec3<f32>(3.0e38)) && lum <= 3.0e38) {
            guarded++;
            f = vec3<f32>(0.0);
            lum = 0.0;
        }
        // Acceptance; from a state without contribution every proposal is taken.
        var a = 1.0;
        if chain.lum > 0.0 { a = min(1.0, lum / chain.lum); }
        // Expected values: both the current and the proposed path are recorded, weighted (see
        // LengthWeights); with Kelemen's weighting a large step's proposal also counts as the
        // independent sample it is.
        let independent = select(0.0, 1.0, large && mlt.large_weighting != 0u);
        if chain.lum > 0.0 && a < 1.0 {
            let w = (1.0 - a) / (chain.lum + weights.large_density);
            splat(film_pixel(vec2<f32>(chain.film_x, chain.film_y)), chain.f.xyz * (w * weights.splat_weight));
        }
        if lum > 0.0 && a + independent > 0.0 {
            let w = (a + independent) / (lum + weights.large_density);
            splat(film_pixel(p.film), f * (w * weights.splat_weight));
        }
        if large {
            large_count++;
            large_sum += lum * mlt.lum_scale;
            large_square_sum += (lum * mlt.lum_scale) * (lum * mlt.lum_scale);
        } else {
            small_proposed++;
        }
        let lum_before = chain.lum;
        if to_unit(pcg_hash(proposal_key_value ^ SALT_ACCEPT)) < a {
            // One loop over the dimensions, not one over texels and another over their four
            // components: the compiler unrolls the inner loop, and four copies of the proposal's
            // code cost mlt_step's cold start 0.2-0.3 s on lavapipe.
            var u = vec4<f32>(0.0);
            for (var d = 0u; d < dims_read; d++) {
                let j = d % 4u;
                if j == 0u {
                    u = vec4<f32>(0.0);
                    if !large && d < stored_dims { u = chain_texel(c, d / 4u); }
                }
                u[j] = proposal_value(u[j], d);
                if j == 3u || d + 1u == dims_read { set_chain_texel(c, d / 4u, u); }
            }
            chain.stored_dims = dims_read;
            chain.film_x = p.film.x;
            chain.film_y = p.film.y;
            chain.lum = lum;
            chain.f = vec4<f32>(f, 0.0);
            chain.accepted++;
            if large { chain.large_accepted++; } else { small_accepted++; }
            chain.rejected_run = 0u;
            accepted++;
        } else {
            chain.rejected_run++;
            chain.longest_rejected_run = max(chain.longest_rejected_run, chain.rejected_run);
        }
        chain.iteration++;
        // For the effective-sample-size estimate of I along the chain.
        chain.lum_sum += chain.lum;
        chain.lum_sq_sum += chain.lum * chain.lum;
        chain.lum_lag_sum += chain.lum * lum_before;
    }
    chains[c] = chain;
    atomicAdd(&counters[0], rays);
    if guarded > 0u { atomicAdd(&counters[1], guarded); }
    atomicAdd(&counters[2], accepted);
    let base = 3u + LENGTH_WORDS * chain.segments;
    atomicAdd(&counters[base], small_proposed);
    if small_accepted > 0u { atomicAdd(&counters[base + 1u], small_accepted); }
    if large_count > 0u {
        atomicAdd(&counters[base + 2u], large_count);
        // Unbiased rounding of the sums: a uniform dither per chain and dispatch.
        let dither = to_unit(pcg_hash(proposal_key_value ^ SALT_SUMS));
        add_fixed(base + 3u, large_sum * FILM_SCALE, dither);
        add_fixed(base + 5u, large_square_sum * SQUARE_SCALE, dither);
    }
}
