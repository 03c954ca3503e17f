// Chain starts: chain c picks bootstrap path j with probability I_j / sum(I) (systematic
// resampling over the prefix sums) and replays it, so no start-up bias remains.

#import mlt

@group(0) @binding(10) var<storage, read> cdf: array<f32>;
@group(0) @binding(11) var<storage, read_write> chains: array<Chain>;
@group(0) @binding(12) var<storage, read_write> chain_u: array<f32>;

var<private> stream_key: u32;

fn primary_sample(dim: u32) -> f32 {
    return stream_value(stream_key, dim);
}

// The first index whose inclusive prefix sum exceeds x.
fn find(x: f32) -> u32 {
    var lo = 0u;
    var hi = mlt.bootstrap_count - 1u;
    while lo < hi {
        let mid = (lo + hi) / 2u;
        if x < cdf[mid] { hi = mid; } else { lo = mid + 1u; }
    }
    return lo;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let c = id.x + id.y * groups.x * 64u;
    if c >= mlt.chains { return; }
    let total = cdf[mlt.bootstrap_count - 1u];
    // One uniform offset shared by all chains, strata of width 1/chains: each chain's start is
    // still distributed in proportion to I.
    let offset = to_unit(pcg_hash(frame.seed ^ SALT_BOOTSTRAP));
    let j = find((f32(c) + offset) / f32(mlt.chains) * total);
    stream_key = bootstrap_key(j);
    let p = evaluate();
    var lum = luminance(p.radiance);
    var f = p.radiance;
    if !(all(f >= vec3<f32>(0.0)) && all(f <= vec3<f32>(3.0e38)) && lum <= 3.0e38) {
        lum = 0.0;
        f = vec3<f32>(0.0);
    }
    chains[c] = Chain(p.film.x, p.film.y, lum, 0u, vec4<f32>(f, 0.0), 0u, 0u, 0u, 0u, 0.0, 0.0, 0.0, 0u);
    for (var d = 0u; d < mlt.state_dims; d++) {
        chain_u[d * mlt.chains + c] = stream_value(stream_key, d);
    }
}
