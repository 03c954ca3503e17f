// Chain starts: chain c replays bootstrap path starts[c], chosen on the host with probability
// I_j / sum(I) (systematic resampling, src/mlt/resample.rs), so no start-up bias remains.

#import mlt

@group(0) @binding(10) var<storage, read> starts: array<u32>;
@group(0) @binding(11) var<storage, read_write> chains: array<Chain>;
@group(0) @binding(12) var<storage, read_write> chain_u: array<f32>;

var<private> stream_key: u32;

fn primary_sample(dim: u32) -> f32 {
    return stream_value(stream_key, dim);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let c = id.x + id.y * groups.x * 64u;
    if c >= mlt.chains { return; }
    stream_key = bootstrap_key(starts[c]);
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
