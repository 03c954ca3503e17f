// Metropolis iterations for every chain at once: mutate, trace, accept, splat, in one kernel.
//
// A proposal is computed from the chain's stored samples on demand: dimension d of the proposal
// is a fresh uniform (large step) or Kelemen's small step of the stored value, with random
// numbers keyed by (chain, iteration, d). Dimensions past the stored ones are fresh for every
// proposal, which keeps the mutation symmetric. Only an accepted proposal is written back.

#import mlt

struct Pass {
    iterations: u32,     // iterations per chain in this dispatch
    first_chain: u32,    // the dispatch runs chains [first_chain, first_chain + chain_count)
    chain_count: u32,
}

// [0]: rays traced, [1]: proposals dropped by the guard, [2]: proposals accepted.
@group(0) @binding(9) var<storage, read_write> counters: array<atomic<u32>, 3>;
@group(0) @binding(11) var<storage, read_write> chains: array<Chain>;
@group(0) @binding(12) var<storage, read_write> chain_u: array<f32>;

// Per-dispatch parameters (see src/gpu/shader.rs DISPATCH_PARAMS_BINDING).
@group(0) @binding(31) var<storage, read> pass_info: Pass;

var<private> chain_index: u32;
var<private> proposal_key_value: u32;
var<private> large: bool;

fn proposal_sample(dim: u32) -> f32 {
    if large || dim >= mlt.state_dims { return stream_value(proposal_key_value, dim); }
    return small_step(chain_u[dim * mlt.chains + chain_index], dim, proposal_key_value);
}

fn primary_sample(dim: u32) -> f32 {
    return proposal_sample(dim);
}

// A splat's channel is at most 1 / 0.0722 (F/I of pure blue) times a weight in [0,1]: far
// inside the film's range. Rounded to nearest.
fn splat(pixel: u32, value: vec3<f32>) {
    film_splat(pixel, value, 0.5);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let slot = id.x + id.y * groups.x * 64u;
    if slot >= pass_info.chain_count { return; }
    let c = pass_info.first_chain + slot;
    if c >= mlt.chains { return; }
    chain_index = c;
    var chain = chains[c];
    var rays = 0u;
    var guarded = 0u;
    var accepted = 0u;
    for (var it = 0u; it < pass_info.iterations; it++) {
        proposal_key_value = proposal_key(c, chain.iteration);
        large = to_unit(pcg_hash(proposal_key_value ^ SALT_LARGE)) < mlt.large_step;
        let p = evaluate();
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
        // Expected values: both the current and the proposed path are recorded, weighted.
        if chain.lum > 0.0 && a < 1.0 {
            splat(film_pixel(vec2<f32>(chain.film_x, chain.film_y)), chain.f.xyz * ((1.0 - a) / chain.lum));
        }
        if lum > 0.0 && a > 0.0 {
            splat(film_pixel(p.film), f * (a / lum));
        }
        let lum_before = chain.lum;
        if to_unit(pcg_hash(proposal_key_value ^ SALT_ACCEPT)) < a {
            for (var d = 0u; d < mlt.state_dims; d++) {
                chain_u[d * mlt.chains + c] = proposal_sample(d);
            }
            chain.film_x = p.film.x;
            chain.film_y = p.film.y;
            chain.lum = lum;
            chain.f = vec4<f32>(f, 0.0);
            chain.accepted++;
            if large { chain.large_accepted++; }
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
}
