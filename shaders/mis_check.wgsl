// Test kernel (tests/gpu/bdpt.rs): the MIS weights of one path sum to 1 over the strategies that
// can make it. Each invocation traces a camera subpath and connects its vertex t - 1 to a light
// by next-event estimation (strategy s = 1); the path x_0 .. x_k (k = t) is then laid out as each
// other strategy (s', t') would have sampled it, with the densities of both directions at every
// vertex computed here afresh from the BSDFs and lights, and connect(s', t') gives each weight.
// Directional lights are not covered (their subpaths start on a disk, not at the path's vertex).

#import bdpt
#import rng

// Per invocation two vectors: (sum of the weights, strategies that can make the path but gave
// no weight, path length k (0: no path), strategies that cannot make it but gave a weight), and
// (camera vertices whose MIS tail from the walk differs from this kernel's, 0, 0, 0).
@group(0) @binding(8) var<storage, read_write> results: array<vec4<f32>>;

var<private> sample_key: u32;

fn primary_sample(dim: u32) -> f32 {
    return to_unit(pcg_hash(sample_key + pcg_hash(dim)));
}

fn record_strategy(s: u32, t: u32, film_position: vec2<f32>, value: vec3<f32>) {}
fn record_length(segments: u32) {}

fn set_camera_vertex(i: u32, v: Vertex) { set_vertex(vertex_base + i, v); }
fn set_light_vertex(i: u32, v: Vertex) { set_vertex(vertex_base + light_base() + i, v); }

// Writes the MIS tails (bdpt.wgsl mis_tail_after, which the walk keeps as it goes) of vertices
// 0 .. count - 1 of a subpath laid out here, at `base`; returns how many of the first `checked`
// held another value before.
fn set_mis_tails(base: u32, count: u32, camera: bool, checked: u32) -> f32 {
    var changed = 0.0;
    var tail = 0.0;
    var delta_before = camera || is_delta_light(vertex_at(base));
    for (var m = 0u; m < count; m++) {
        let d = vertex_texel(base + m, DENSITY_TEXEL);
        let delta = d.z != 0u;
        tail = mis_tail_after(tail, bitcast<f32>(d.x), bitcast<f32>(d.y), !delta && !delta_before);
        if m < checked && abs(bitcast<f32>(d.w) - tail) > 1e-6 * tail { changed += 1.0; }
        set_vertex_texel(base + m, DENSITY_TEXEL, vec4<u32>(d.xyz, bitcast<u32>(tail)));
        delta_before = delta;
    }
    return changed;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let slot = id.x + id.y * groups.x * 64u;
    if 2u * slot >= arrayLength(&results) { return; }
    vertex_base = slot * 2u * light_base();
    if vertex_base + 2u * light_base() > vertex_capacity() { return; }
    results[2u * slot] = vec4<f32>(0.0);
    results[2u * slot + 1u] = vec4<f32>(0.0);
    sample_key = pcg_hash(frame.seed ^ pcg_hash(slot));
    let nc = trace_subpaths(start_path(), vec2<u32>(frame.max_depth + 1u, 0u), false).x;
    let last = min(nc, frame.max_depth);
    if last < 2u { return; }
    let t = 2u + min(u32(to_unit(pcg_hash(sample_key ^ 0x5eedu)) * f32(last - 1u)), last - 2u);
    let k = t;
    let a = camera_vertex(t - 1u);
    if a.delta != 0u { return; }
    let original = connect(1u, t);
    if !(original.weight > 0.0) { return; }
    let ls = sample_light(primary_sample(connect_dim(t - 1u, 0u)),
                          vec2<f32>(primary_sample(connect_dim(t - 1u, 1u)), primary_sample(connect_dim(t - 1u, 2u))),
                          a.position);
    if ls.kind == LIGHT_DIRECTIONAL { return; }

    // The light endpoint x_k, and the path's vertices x_0 .. x_{k-1} (the camera's).
    var light: Vertex;
    light.position = ls.position;
    light.kind = VERTEX_LIGHT + ls.kind;
    light.triangle = ls.source;
    light.b1 = ls.b1;
    light.b2 = ls.b2;
    light.ng = ls.ng;
    light.beta = vec3<f32>(1.0);
    light.delta = 0u;
    // Densities per unit area of each vertex sampled from the light's side (the light subpath's
    // pdf_fwd) and from the camera's (its pdf_rev), computed afresh except the camera walk's own
    // forward densities. light_vertex(j) = x_{k-j}.
    let to_light = normalize(light.position - a.position);
    let fwd_light = to_area_density(scatter(a, to_light, false).pdf_fwd, a, light);
    var l0 = light;
    l0.pdf_fwd = ls.pdf;
    l0.pdf_rev = fwd_light;
    set_light_vertex(0u, l0);
    for (var j = 1u; j < k; j++) {
        var v = camera_vertex(k - j);
        let source = light_vertex(j - 1u);
        v.wo = normalize(source.position - v.position);
        v.beta = vec3<f32>(1.0);
        v.pdf_rev = v.pdf_fwd;
        if j == 1u {
            v.pdf_fwd = to_area_density(emission_pdf(source, -v.wo), source, v);
        } else if source.delta != 0u {
            v.pdf_fwd = 0.0;
        } else {
            v.pdf_fwd = to_area_density(scatter(source, -v.wo, true).pdf_fwd, source, v);
        }
        set_light_vertex(j, v);
    }
    // The camera subpath of s' = 0: x_k appended; x_{k-2}'s reverse density is this path's.
    if ls.kind == LIGHT_AREA {
        var end = light;
        end.kind = VERTEX_SURFACE;
        end.wo = -to_light;
        end.pdf_fwd = fwd_light;
        end.pdf_rev = 0.0;
        set_camera_vertex(t, end);
    }
    if t >= 3u {
        var before = camera_vertex(t - 2u);
        before.pdf_rev = light_vertex(2u).pdf_fwd;
        set_camera_vertex(t - 2u, before);
    }

    // The walk's tails of the camera vertices the layout left as they were (0 .. t - 3, whose
    // densities are their subpath's), then every tail of the path as laid out.
    let mismatched = set_mis_tails(vertex_base, t + 1u, true, t - 2u);
    _ = set_mis_tails(vertex_base + light_base(), k, false, 0u);

    var sum = 0.0;
    var missing = 0.0;
    var extra = 0.0;
    for (var s = 0u; s <= k; s++) {
        let tt = k + 1u - s;
        // Which strategies can make this path: a connection between two vertices that do not
        // scatter by a delta lobe; s = 0 only onto an area light; t = 1 through the pinhole, at
        // more than two segments (bdpt.wgsl light_tracing_left_out).
        var possible: bool;
        if s == 0u {
            possible = ls.kind == LIGHT_AREA;
        } else if s == 1u {
            possible = true;
        } else if light_tracing_left_out(s, tt) {
            possible = false;
        } else {
            possible = light_vertex(s - 1u).delta == 0u && (tt == 1u || camera_vertex(tt - 1u).delta == 0u);
        }
        // connect() takes its ends as the path's ends, not delta vertices whatever their own
        // subpaths did next; here a delta flag is this path's own bounce, which no connection makes.
        let delta_end = (s >= 2u && light_vertex(s - 1u).delta != 0u) || (s >= 1u && tt >= 2u && camera_vertex(tt - 1u).delta != 0u);
        let w = select(connect(s, tt).weight, 0.0, delta_end);
        if w > 0.0 {
            sum += w;
            if !possible { extra += 1.0; }
        } else if possible {
            missing += 1.0;
        }
    }
    results[2u * slot] = vec4<f32>(sum, missing, f32(k), extra);
    results[2u * slot + 1u] = vec4<f32>(mismatched, 0.0, 0.0, 0.0);
}
