// The bidirectional path sampler (Veach 1997 ch. 10, as pbrt's BDPT): a camera subpath and a
// light subpath from primary samples (the streams of samples.wgsl), every connection strategy
// (s light vertices, t camera vertices) of every length up to frame.max_depth segments (but
// `light_tracing_left_out`), each weighted by the power heuristic over all strategies that can
// make its path, from forward and reverse densities (per unit area) stored per vertex.
//
// The kernel defines `primary_sample(dim)`, `record_strategy(s, t, film, value)`, which receives
// each weighted strategy's value and where it lands (the t = 1 strategy lands anywhere on the
// film, so only the kernel can put it there: it is not in the sample's own radiance), and
// `record_length(segments)`, called once a path length's strategies are all recorded (the
// Metropolis bootstrap's estimates of b per length and its chains' starts).

#import lights
#import camera
#import samples
#import media

const VERTEX_CAMERA: u32 = 0u;
const VERTEX_SURFACE: u32 = 1u;
// Light endpoints: VERTEX_LIGHT + LIGHT_AREA, LIGHT_POINT or LIGHT_DIRECTIONAL.
const VERTEX_LIGHT: u32 = 2u;

struct Vertex {
    position: vec3<f32>,
    kind: u32,
    wo: vec3<f32>,        // surfaces: unit direction toward the previous vertex of its subpath
    triangle: u32,        // surfaces and area lights: the triangle; punctual lights: the source
    beta: vec3<f32>,      // the subpath's throughput up to this vertex (its weight, f / pdf)
    b1: f32,              // barycentrics on the triangle
    ng: vec3<f32>,        // unit front-face normal (directional light: its direction)
    b2: f32,
    pdf_fwd: f32,         // per unit area, of this vertex from its own subpath (0: after a delta)
    pdf_rev: f32,         // per unit area, of this vertex from the other side of the path
    delta: u32,           // 1: the subpath scattered by a delta lobe here
    mis_tail: f32,        // MIS sum of this vertex and those before it (mis_tail_after), once the next scatters
    medium: u32,          // of the segment that reached it from its subpath (media.wgsl)
}

struct BdptSample {
    film: vec2<f32>,       // where the camera subpath starts, [0,1)^2
    radiance: vec3<f32>,   // the strategies with t >= 2, for that film position
    rays: u32,
    // false: the connections ended early. Where loops are bounded (lavapipe ends every loop of
    // an invocation after 65535 iterations in all) a sample of very long subpaths can be cut.
    complete: bool,
}

// Diagnostics: render one strategy alone (s or t >= 0), or without MIS weights (unweighted).
struct StrategyFilter {
    only_s: i32,
    only_t: i32,
    unweighted: bool,
}

// Both subpaths of each invocation, in a data image (src/pt.rs sizes it; scene.wgsl
// `data_texel`), five texels per vertex (kind and medium share a word: VERTEX_KIND_BITS): the
// camera's at vertex_base + i, the light's at vertex_base + light_base() + i. (Private arrays
// indexed at run time compile on lavapipe to code that grows with their length: minutes for
// 64-segment paths. A storage buffer was 10-30% slower: lavapipe loops over the lanes for each
// load from it.)
@group(0) @binding(17) var path_vertices: texture_storage_2d_array<rgba32uint, read_write>;

const VERTEX_TEXELS: u32 = 5u;
const VERTEX_KIND_BITS: u32 = 8u;
// The texel of vertex j holding pdf_fwd, pdf_rev, delta, mis_tail: what the MIS weights read.
const DENSITY_TEXEL: u32 = 4u;

fn vertex_texel(j: u32, texel: u32) -> vec4<u32> {
    let c = data_texel(VERTEX_TEXELS * j + texel);
    return textureLoad(path_vertices, c.xy, c.z);
}

fn set_vertex_texel(j: u32, texel: u32, value: vec4<u32>) {
    let c = data_texel(VERTEX_TEXELS * j + texel);
    textureStore(path_vertices, c.xy, c.z, value);
}

// The vertex kind in a record's word of kind and medium.
fn kind_in(word: u32) -> u32 {
    return word & ((1u << VERTEX_KIND_BITS) - 1u);
}

fn vertex_at(j: u32) -> Vertex {
    let a = vertex_texel(j, 0u);
    let b = vertex_texel(j, 1u);
    let c = vertex_texel(j, 2u);
    let d = vertex_texel(j, 3u);
    let e = vertex_texel(j, DENSITY_TEXEL);
    return Vertex(bitcast<vec3<f32>>(a.xyz), kind_in(a.w), bitcast<vec3<f32>>(b.xyz), b.w, bitcast<vec3<f32>>(c.xyz),
                  bitcast<f32>(c.w), bitcast<vec3<f32>>(d.xyz), bitcast<f32>(d.w), bitcast<f32>(e.x),
                  bitcast<f32>(e.y), e.z, bitcast<f32>(e.w), a.w >> VERTEX_KIND_BITS);
}

fn set_vertex(j: u32, v: Vertex) {
    set_vertex_texel(j, 0u, vec4<u32>(bitcast<vec3<u32>>(v.position), v.kind | (v.medium << VERTEX_KIND_BITS)));
    set_vertex_texel(j, 1u, vec4<u32>(bitcast<vec3<u32>>(v.wo), v.triangle));
    set_vertex_texel(j, 2u, vec4<u32>(bitcast<vec3<u32>>(v.beta), bitcast<u32>(v.b1)));
    set_vertex_texel(j, 3u, vec4<u32>(bitcast<vec3<u32>>(v.ng), bitcast<u32>(v.b2)));
    set_vertex_texel(j, DENSITY_TEXEL, vec4<u32>(bitcast<u32>(v.pdf_fwd), bitcast<u32>(v.pdf_rev), v.delta, bitcast<u32>(v.mis_tail)));
}

// Vertices the image holds. (Not from textureNumLayers: naga 31 writes it as
// OpImageQuerySizeLod, which SPIR-V allows on sampled images only.)
fn vertex_capacity() -> u32 { return frame.vertex_capacity; }

var<private> vertex_base: u32;   // set by the kernel: invocation * 2 (max_depth + 1)
var<private> bdpt_rays: u32;
// The camera subpath's vertices 1 .. camera_delta_run all scattered by a delta lobe.
var<private> camera_delta_run: u32;

// The vertices after the camera that scatter by a delta lobe, all of them in a row, in the path
// of a strategy with t camera vertices (those before its connection or emitter: at most t - 2).
// A path whose segments past them are few is one that the camera's rays and light sampling make
// (an emitter, or a surface lit directly, seen through smooth glass or reflected by it): every other
// strategy connects or splats at one of those delta vertices.
fn camera_delta_prefix(t: u32) -> u32 {
    if t < 2u { return 0u; }
    return min(camera_delta_run, t - 2u);
}

fn light_base() -> u32 { return frame.max_depth + 1u; }
fn camera_vertex(i: u32) -> Vertex { return vertex_at(vertex_base + i); }
fn light_vertex(i: u32) -> Vertex { return vertex_at(vertex_base + light_base() + i); }

fn is_surface(v: Vertex) -> bool {
    return v.kind == VERTEX_SURFACE || v.kind == VERTEX_LIGHT + LIGHT_AREA;
}

fn is_delta_light(v: Vertex) -> bool {
    return is_delta_light_kind(v.kind);
}

fn is_delta_light_kind(kind: u32) -> bool {
    return kind == VERTEX_LIGHT + LIGHT_POINT || kind == VERTEX_LIGHT + LIGHT_DIRECTIONAL;
}

// A solid-angle density at `source` toward `to`, per unit area at `to`; per projected solid
// angle at `source` where `to` scatters by a delta lobe.
//
// Why the exception: the MIS ratios treat a delta vertex's own density as 1 on both sides of a
// chain of delta vertices a, ..., b between non-delta vertices. The true densities of reaching
// b from a and a from b are p_a G_ab and p_b G_ab, with p per projected solid angle and G_ab
// the geometry term through the chain, so their ratio is p_b / p_a: G_ab cancels. Per unit area
// at the chain's first vertices (pbrt's convention) the ratio keeps two different geometry
// terms instead, G(a, a+1) and G(b-1, b). On caustic-sphere that made the path traced from a
// floor point beside the sphere (G to the sphere large) through the glass to the light look as
// likely as light tracing, so such paths kept MIS weights near 1 and splashed the shadow with
// fireflies (value 224 where the pixel is 0.017).
fn to_area_density(pdf: f32, source: Vertex, to: Vertex) -> f32 {
    if source.kind == VERTEX_LIGHT + LIGHT_DIRECTIONAL {
        // Already per unit area of the disk the rays start from: project it onto `to`.
        return select(pdf, pdf * abs(dot(to.ng, source.ng)), is_surface(to) && to.delta == 0u);
    }
    let d = to.position - source.position;
    let dist2 = dot(d, d);
    if !(dist2 > 0.0) { return 0.0; }
    if to.delta != 0u {
        // The camera and point lights: their own solid-angle density (a chain from them ends
        // at a strategy that cannot be made: the pinhole and the point are never hit).
        if !is_surface(source) { return pdf; }
        let c = abs(dot(source.ng, d)) * inverseSqrt(dist2);
        return select(0.0, pdf / c, c > 0.0);
    }
    var p = pdf / dist2;
    if is_surface(to) { p *= abs(dot(to.ng, d)) * inverseSqrt(dist2); }
    return p;
}

// The density per unit area at `to` of a delta vertex whose density to_area_density stated per
// projected solid angle at `source`.
fn delta_density_per_area(p: f32, source: Vertex, to: Vertex) -> f32 {
    var to_delta = to;
    to_delta.delta = 0u;
    var solid_angle = p;
    if is_surface(source) && source.kind != VERTEX_LIGHT + LIGHT_DIRECTIONAL {
        let d = normalize(to.position - source.position);
        solid_angle = p * abs(dot(source.ng, d));
    }
    return to_area_density(solid_angle, source, to_delta);
}

// medium_beside of vertex v, along dir from it (MEDIUM_OF_PATH where v is not a surface).
fn medium_leaving(v: Vertex, dir: vec3<f32>) -> u32 {
    if !is_surface(v) { return MEDIUM_OF_PATH; }
    return medium_beside_triangle(v.triangle, v.ng, dir);
}

// Beer's law along a connection from camera-side vertex a to light-side b (unit dir from a,
// dist long): where neither end decides, in the medium the camera subpath was in at a, the
// path tracer's.
fn connection_transmittance(a: Vertex, b: Vertex, dir: vec3<f32>, dist: f32) -> vec3<f32> {
    if !USE_TRANSMISSION { return vec3<f32>(1.0); }
    var end = MEDIUM_OF_PATH;
    if is_surface(b) { end = medium_beside_triangle(b.triangle, b.ng, -dir); }
    return medium_transmittance(segment_medium(medium_leaving(a, dir), end, a.medium), dist);
}

// The reverse density: of sampling wo when arriving from wi (local directions; wi may be below).
fn reverse_pdf(m: Material, wo: vec3<f32>, wi: vec3<f32>, eta: f32) -> f32 {
    // From below, the same interface seen from the other side: mirrored, the relative index inverted.
    let above = wi.z > 0.0;
    let flip = select(vec3<f32>(1.0, 1.0, -1.0), vec3<f32>(1.0), above);
    return bsdf_pdf(m, wi * flip, wo * flip, select(1.0 / eta, eta, above));
}

// What scattering at surface vertex v gives for light between v.wo (toward the previous vertex
// of its subpath) and wi (world, unit).
struct Scatter {
    f_cos: vec3<f32>,   // f |cos| at wi, with the adjoint's shading-normal factor for importance
    pdf_fwd: f32,       // solid angle: of sampling wi, having arrived from wo
    pdf_rev: f32,       // solid angle: of sampling wo, having arrived from wi
}

fn scatter(v: Vertex, wi_world: vec3<f32>, importance: bool) -> Scatter {
    var out = Scatter(vec3<f32>(0.0), 0.0, 0.0);
    let wo_world = v.wo;
    let s = surface_at(Hit(0.0, v.triangle, v.b1, v.b2), -wo_world);
    let m = material_at(s.material, v.triangle, v.b1, v.b2);
    let f = frame_around(s.ns);
    let wo = to_local(f, wo_world);
    let wi = to_local(f, wi_world);
    // Reflections stay on the geometric side of wo, refractions cross it (as in sampling).
    if (dot(wi_world, s.ng_facing) > 0.0) != (wi.z > 0.0) || wi.z == 0.0 { return out; }
    let eta = select(1.0 / m.ior, m.ior, s.front);
    var f_cos = bsdf_eval(m, wo, wi, eta, importance) * abs(wi.z);
    if importance {
        // Veach's adjoint with shading normals: |wo.ns| |wi.ng| / (|wo.ng| |wi.ns|).
        let wo_ng = abs(dot(wo_world, s.ng));
        f_cos *= select(0.0, abs(wo.z) * abs(dot(wi_world, s.ng)) / (wo_ng * abs(wi.z)), wo_ng > 0.0);
    }
    out.f_cos = f_cos;
    out.pdf_fwd = bsdf_pdf(m, wo, wi, eta);
    out.pdf_rev = reverse_pdf(m, wo, wi, eta);
    return out;
}

// One subpath's walk in progress: its last vertex and the ray that leaves it.
struct Walk {
    prev: Vertex,           // the last vertex so far (its pdf_rev, written later, is not used here)
    origin: vec3<f32>,
    count: u32,             // vertices so far
    dir: vec3<f32>,
    max_vertices: u32,
    beta: vec3<f32>,        // throughput of the ray along dir
    pdf_fwd: f32,           // solid-angle density of that ray
    start_beta: f32,        // max3 of the first ray's throughput (Russian roulette's reference)
    base: u32,              // where the subpath's vertices start in path_vertices
    importance: bool,       // the light subpath (it carries importance's adjoint BSDFs)
    ended: bool,
    // The MIS tail and delta flag of the last vertex whose reverse density is known, the one
    // before the walk's last (see mis_tail_after). Before any: a tail of 0 and, as the flag of
    // the vertex before vertex 0, one that leaves vertex 0 out on the camera side (t = 0 cannot
    // hit a pinhole) and the light's delta-ness on the light side.
    tail: f32,
    delta_before: bool,
}

// Starts the camera subpath (side 0) or the light subpath (side 1) of at most `max_vertices`
// vertices (>= 1): writes its endpoint and returns the walk from it (0 vertices, ended, if no
// light was sampled).
fn start_walk(side: u32, film: vec2<f32>, max_vertices: u32) -> Walk {
    var w: Walk;
    var v: Vertex;
    w.beta = vec3<f32>(1.0);
    if side == 0u {
        v.position = camera_position();
        v.kind = VERTEX_CAMERA;
        v.medium = frame.camera_medium;
        v.beta = vec3<f32>(1.0);
        v.ng = camera_forward();
        v.pdf_fwd = 1.0;
        w.origin = v.position;
        w.dir = camera_direction(film);
        w.pdf_fwd = camera_pdf(w.dir);
    } else {
        let es = sample_emission(primary_sample(light_dim(0u, 0u)),
                                 vec2<f32>(primary_sample(light_dim(0u, 1u)), primary_sample(light_dim(0u, 2u))),
                                 vec2<f32>(primary_sample(light_dim(0u, 3u)), primary_sample(light_dim(0u, 4u))),
                                 primary_sample(light_dim(0u, 5u)));
        if !(es.pdf_origin > 0.0 && es.pdf_dir > 0.0 && max3(es.le) > 0.0) {
            w.count = 0u;
            w.ended = true;
            return w;
        }
        v.position = es.position;
        v.kind = VERTEX_LIGHT + es.kind;
        v.triangle = es.source;
        v.b1 = es.b1;
        v.b2 = es.b2;
        v.ng = select(es.ng, es.dir, es.kind == LIGHT_DIRECTIONAL);
        v.medium = es.medium;
        v.beta = es.le / es.pdf_origin;
        v.pdf_fwd = es.pdf_origin;
        w.origin = es.position;
        w.dir = es.dir;
        var cos0 = 1.0;
        if es.kind == LIGHT_AREA {
            cos0 = abs(dot(es.ng, es.dir));
            w.origin = offset_origin(es.position, es.error, es.ng, es.dir);
        }
        w.beta = es.le * (cos0 / (es.pdf_origin * es.pdf_dir));
        w.pdf_fwd = es.pdf_dir;
    }
    v.pdf_rev = 0.0;
    v.delta = 0u;
    v.mis_tail = 0.0;
    w.tail = 0.0;
    w.delta_before = side == 0u || is_delta_light(v);
    w.base = vertex_base + side * light_base();
    if side == 0u { camera_delta_run = 0u; }
    set_vertex(w.base, v);
    w.prev = v;
    w.count = 1u;
    w.max_vertices = max_vertices;
    w.start_beta = max3(w.beta);
    w.importance = side == 1u;
    w.ended = w.count >= max_vertices;
    return w;
}

// Extends the walk by one vertex: traces its ray, stores the vertex it hits and samples the
// BSDF there for the next ray; ends the walk at a miss, at its vertex limit, at an absorbed or
// zero-weight sample, or by Russian roulette.
fn walk_step(w_in: Walk) -> Walk {
    var w = w_in;
    let hit = intersect(w.origin, w.dir, 3.0e38, false);
    bdpt_rays++;
    w.ended = true;
    if hit.triangle == NO_HIT { return w; }
    let prev = w.prev;
    let s = surface_at(hit, w.dir);
    var v: Vertex;
    if USE_TRANSMISSION {
        v.medium = segment_medium(medium_leaving(prev, w.dir), medium_beside(s.material, s.ng, -w.dir), prev.medium);
        w.beta *= medium_transmittance(v.medium, hit.t);
    }
    v.position = s.position;
    v.kind = VERTEX_SURFACE;
    v.wo = -w.dir;
    v.triangle = hit.triangle;
    v.beta = w.beta;
    v.b1 = hit.b1;
    v.b2 = hit.b2;
    v.ng = s.ng;
    v.pdf_fwd = to_area_density(w.pdf_fwd, prev, v);
    v.pdf_rev = 0.0;
    v.delta = 0u;
    v.mis_tail = 0.0;
    set_vertex(w.base + w.count, v);
    w.count++;
    if w.count >= w.max_vertices { return w; }

    // Scatter: the sample's numbers are those of this surface vertex (index count - 1).
    let index = w.count - 1u;
    var u: vec4<f32>;
    for (var j = 0u; j < 4u; j++) {
        u[j] = primary_sample(select(camera_dim(index, j), light_dim(index, j), w.importance));
    }
    let m = material_at(s.material, hit.triangle, hit.b1, hit.b2);
    let f = frame_around(s.ns);
    let wo = to_local(f, -w.dir);
    let eta = select(1.0 / m.ior, m.ior, s.front);
    let bs = bsdf_sample(m, wo, eta, u.x, u.yz, w.importance);
    if bs.pdf <= 0.0 { return w; }
    let wi_world = to_world(f, bs.wi);
    if (dot(wi_world, s.ng_facing) > 0.0) != (bs.wi.z > 0.0) { return w; }
    var weight = bs.weight;
    if w.importance {
        let wo_ng = abs(dot(w.dir, s.ng));
        weight *= select(0.0, wo.z * abs(dot(wi_world, s.ng)) / (wo_ng * abs(bs.wi.z)), wo_ng > 0.0);
    }
    w.beta *= weight;
    if !(max3(w.beta) > 0.0) { return w; }
    // Russian roulette on the segments to come, as the path tracer's, on the throughput of
    // the scattering so far: a light subpath's beta starts at Le cos / pdf, whose size
    // depends on the light's area and power (at a scene scale of 1e-3 it was about 1e-7 on
    // the Cornell box, so light subpaths ended at rr_depth with weights of 1e7).
    if frame.rr_depth > 0u && index >= frame.rr_depth {
        let q = min(max3(w.beta) / w.start_beta, 0.95);
        if u.w >= q { return w; }
        w.beta /= q;
    }
    var pdf_rev = 0.0;
    if bs.delta {
        v.delta = 1u;
        if !w.importance && index == camera_delta_run + 1u { camera_delta_run = index; }
        // pdf_fwd is still the density of the ray that found v: restated for a delta vertex.
        v.pdf_fwd = to_area_density(w.pdf_fwd, prev, v);
        let e = vertex_texel(w.base + index, DENSITY_TEXEL);
        set_vertex_texel(w.base + index, DENSITY_TEXEL, vec4<u32>(bitcast<u32>(v.pdf_fwd), e.y, 1u, e.w));
        w.pdf_fwd = 0.0;
    } else {
        w.pdf_fwd = bs.pdf;
        pdf_rev = reverse_pdf(m, wo, bs.wi, eta);
    }
    // The vertex before this one now has all its densities, and so its MIS tail.
    let before = vertex_texel(w.base + index - 1u, DENSITY_TEXEL);
    let before_rev = to_area_density(pdf_rev, v, prev);
    let before_delta = before.z != 0u;
    let tail = mis_tail_after(w.tail, bitcast<f32>(before.x), before_rev, !before_delta && !w.delta_before);
    set_vertex_texel(w.base + index - 1u, DENSITY_TEXEL,
                     vec4<u32>(before.x, bitcast<u32>(before_rev), before.z, bitcast<u32>(tail)));
    w.tail = tail;
    w.delta_before = before_delta;
    w.prev = v;
    w.origin = offset_origin(s.position, s.error, s.ng_facing, wi_world);
    w.dir = wi_world;
    w.ended = false;
    return w;
}

// Traces the camera subpath to at most wanted.x vertices, then the light subpath to at most
// wanted.y (none for 0, or when the camera's came out shorter and `light_after_short` is
// false); returns their vertex counts. One loop walks both: an invocation whose camera subpath
// has ended extends its light subpath while others still extend their camera subpaths, so
// invocations that trace as many rays in all (the strategies of one path length, t - 1 camera
// and s - 1 light rays) trace them together instead of waiting for each other once per
// subpath (Metropolis iterations 8-9% faster on lavapipe). Both walks start before the loop,
// so that all invocations sample their emitters together.
fn trace_subpaths(film: vec2<f32>, wanted: vec2<u32>, light_after_short: bool) -> vec2<u32> {
    var counts = vec2<u32>(0u);
    var light: Walk;
    if wanted.y > 0u { light = start_walk(1u, film, wanted.y); }
    var camera_side = true;
    var w = start_walk(0u, film, wanted.x);
    loop {
        if w.ended {
            if !camera_side {
                counts.y = w.count;
                break;
            }
            counts.x = w.count;
            if wanted.y == 0u || (!light_after_short && w.count < wanted.x) { break; }
            camera_side = false;
            w = light;
            continue;
        }
        w = walk_step(w);
    }
    return counts;
}

// The camera and light vertices strategy (s, t) needs: t and s, but none of the light subpath
// for s = 1, which samples a light of its own.
fn strategy_subpaths(s: u32, t: u32) -> vec2<u32> {
    return vec2<u32>(t, select(0u, s, s >= 2u));
}

// Solid-angle density (per unit area for directional lights) with which light endpoint v
// emits toward `toward` (a unit direction).
fn emission_pdf(v: Vertex, toward: vec3<f32>) -> f32 {
    if v.kind == VERTEX_LIGHT + LIGHT_DIRECTIONAL { return 1.0 / (PI * scene_radius() * scene_radius()); }
    if v.kind == VERTEX_LIGHT + LIGHT_POINT {
        if !USE_PUNCTUAL { return 0.0; }
        return punctual_emission_pdf(punctual_now(v.triangle & ~PUNCTUAL_BIT), toward);
    }
    let double_sided = material_record(shading_of(v.triangle).material).double_sided != 0u;
    return area_emission_pdf(double_sided, v.ng, toward);
}

// An offset start for a ray from v toward `target_point` (exact for points that are not surfaces).
fn ray_start(v: Vertex, toward: vec3<f32>) -> vec3<f32> {
    if !is_surface(v) { return v.position; }
    let tri = triangle_now(v.triangle);
    let pe = point_on_triangle(tri, v.b1, v.b2);
    return offset_origin(pe[0], pe[1], v.ng, toward);
}

// Light tracing (t = 1) of the paths of two segments is left out of the weighted strategies:
// light sampling (s = 1) makes every such path it does (the light vertex is on a surface the
// light can be sampled from), without the noise of splats that land in random pixels. On the
// Cornell box (256x256, 30 s, depth 8) bdpt's relMSE went from 3.89e-3 (3.83e-3) to 3.22e-3
// (2.97e-3); leaving light tracing out wherever the path's vertex 2 is not a delta lobe was
// worse, 4.80e-3 (4.78e-3): at more segments it lights dark corners best.
fn light_tracing_left_out(s: u32, t: u32) -> bool {
    return s == 2u && t == 1u;
}

fn remap0(x: f32) -> f32 {
    return select(1.0, x, x > 0.0 && x < 3.0e38);
}

// The light side's end of a strategy with s >= 1: its forward density per unit area, and for
// s = 1 (a new light sample, not the stored subpath's) whether it is a delta light.
struct LightEnd {
    pdf_fwd: f32,
    delta: bool,
}

// The MIS sum of a subpath's vertices 0..m (the light's; the camera's from vertex 1), for the
// power heuristic: sum over i <= m of [strategy i can make the path] prod_{j = i..m} r_j^2,
// r_j = rev_j / fwd_j. Vertex i's term in a strategy's weight is its ratio product from the
// connection out to i, and the densities of the vertices m <= t - 3 (s - 3) do not depend on the
// connection (each is its own subpath's), so the walk keeps this sum per vertex as it goes,
// given the one before (`tail`), and a weight reads three vertices instead of looping over the
// path (Georgiev's recursive MIS in "Implementing Vertex Connection and Merging", 2012).
// `counted`: neither vertex m nor m - 1 scatters by a delta lobe.
fn mis_tail_after(tail: f32, fwd: f32, rev: f32, counted: bool) -> f32 {
    let r = remap0(rev) / remap0(fwd);
    return r * r * (select(0.0, 1.0, counted) + tail);
}

// The power-heuristic weight of strategy (s, t) for the path made of light vertices 0..s and
// camera vertices 0..t, where the connection vertices' reverse densities and the two that precede
// them are given, and both ends' forward densities (the subpaths are as sampled, with their MIS
// tails; for s = 1 `light_end` is the new light sample). A strategy (s + t - i, i) with i camera
// vertices can make the path where neither vertex i - 1 nor i (i light vertices: i nor i - 1)
// scatters by a delta lobe, the connection vertices counting as not delta.
fn mis_weight_bdpt(s: u32, t: u32, pt_fwd: f32, pt_rev: f32, pt_minus_rev: f32, qs_rev: f32, qs_minus_rev: f32,
                   light_end: LightEnd) -> f32 {
    if s + t == 2u { return 1.0; }
    if light_tracing_left_out(s, t) { return 0.0; }
    var sum = 0.0;
    // Camera side, the strategies with fewer camera vertices: t - 1 and t - 2 with the
    // connection's densities, then vertex t - 3's tail (t = 0 cannot hit a pinhole).
    if t >= 2u {
        let camera = vertex_base;
        let d2 = vertex_texel(camera + t - 2u, DENSITY_TEXEL);
        let delta2 = d2.z != 0u;
        let r1 = remap0(pt_rev) / remap0(pt_fwd);
        if !delta2 && !light_tracing_left_out(s + 1u, t - 1u) { sum += r1 * r1; }
        if t >= 3u {
            let d3 = vertex_texel(camera + t - 3u, DENSITY_TEXEL);
            let r2 = r1 * remap0(pt_minus_rev) / remap0(bitcast<f32>(d2.x));
            if !delta2 && d3.z == 0u && !light_tracing_left_out(s + 2u, t - 2u) { sum += r2 * r2; }
            sum += r2 * r2 * bitcast<f32>(d3.w);
        }
    }
    // Light side, the strategies with fewer light vertices: likewise s - 1, s - 2, the tail of
    // s - 3; before vertex 0 the light, whose delta-ness leaves s = 0 out.
    if s == 1u {
        let r = remap0(qs_rev) / remap0(light_end.pdf_fwd);
        if !light_end.delta { sum += r * r; }
    } else if s >= 2u {
        let light = vertex_base + light_base();
        let d2 = vertex_texel(light + s - 2u, DENSITY_TEXEL);
        let delta2 = d2.z != 0u;
        let r1 = remap0(qs_rev) / remap0(light_end.pdf_fwd);
        if !delta2 { sum += r1 * r1; }
        let r2 = r1 * remap0(qs_minus_rev) / remap0(bitcast<f32>(d2.x));
        var delta3: bool;
        var tail = 0.0;
        if s >= 3u {
            let d3 = vertex_texel(light + s - 3u, DENSITY_TEXEL);
            delta3 = d3.z != 0u;
            tail = bitcast<f32>(d3.w);
        } else {
            delta3 = is_delta_light_kind(kind_in(vertex_texel(light, 0u).w));
        }
        if !delta2 && !delta3 { sum += r2 * r2; }
        sum += r2 * r2 * tail;
    }
    let w = 1.0 / (1.0 + sum);
    return select(0.0, w, w == w);
}

// The unweighted contribution of strategy (s, t) and its MIS weight; for t = 1, `film` is where
// it lands.
struct Connection {
    value: vec3<f32>,
    weight: f32,
    film: vec2<f32>,
}

fn connect(s: u32, t: u32) -> Connection {
    return connect_as(s, t, min(s, CONNECT_VERTICES));
}

// The kinds of connection (see sample_bdpt): the camera subpath reached an emitter (s = 0), a
// new light sample (s = 1), two subpath vertices (s >= 2).
const CONNECT_EMITTER: u32 = 0u;
const CONNECT_LIGHT_SAMPLE: u32 = 1u;
const CONNECT_VERTICES: u32 = 2u;

// connect(s, t) of a `kind` (min(s, CONNECT_VERTICES)) that the caller may know: the compiler
// then leaves the other kinds' code out.
fn connect_as(s: u32, t: u32, kind: u32) -> Connection {
    var c = Connection(vec3<f32>(0.0), 0.0, vec2<f32>(-1.0));
    // The reverse densities of the connection's ends and of the vertices before them, as the
    // other side of the path would have made them (for the MIS weight).
    var pt_rev = 0.0;
    var pt_minus_rev = 0.0;
    var qs_rev = 0.0;
    var qs_minus_rev = 0.0;
    // The camera end's density per unit area: as stored, except that of an end the camera
    // subpath then left by a delta lobe, stored per projected solid angle (see to_area_density)
    // but here the end of the path. The light end's likewise.
    var pt_fwd = 0.0;
    var light_end = LightEnd(0.0, false);
    if kind == CONNECT_EMITTER {
        // The camera subpath reached an emitter.
        let pt = camera_vertex(t - 1u);
        if pt.kind != VERTEX_SURFACE || light_area_pdf(pt.triangle) <= 0.0 { return c; }
        let m = material_at(shading_of(pt.triangle).material, pt.triangle, pt.b1, pt.b2);
        let le = emitted(m, pt.ng, pt.wo);
        if max3(le) <= 0.0 { return c; }
        c.value = pt.beta * le;
        // As a light endpoint: its origin density, and its emission toward pt_minus.
        var emitter = pt;
        emitter.kind = VERTEX_LIGHT + LIGHT_AREA;
        pt_fwd = pt.pdf_fwd;
        if pt.delta != 0u { pt_fwd = delta_density_per_area(pt.pdf_fwd, camera_vertex(t - 2u), pt); }
        pt_rev = light_area_pdf(pt.triangle);
        pt_minus_rev = to_area_density(emission_pdf(emitter, pt.wo), emitter, camera_vertex(t - 2u));
    } else {
        // a: the camera side's end (the camera itself for t = 1); b: the light side's (a new
        // light sample for s = 1). `factor` holds what the ends that are not surfaces give.
        var a = camera_vertex(t - 1u);
        pt_fwd = a.pdf_fwd;
        // An end whose own subpath went on by a delta lobe is connected all the same: its
        // material may have other lobes (glass of transmission 0.3 over a diffuse base), and the
        // connection evaluates those. In this strategy's path it is no delta vertex. (Skipping
        // such ends lost light sampling there: bdpt read 7-9% dark on such a sphere.)
        if a.delta != 0u {
            pt_fwd = delta_density_per_area(a.pdf_fwd, camera_vertex(t - 2u), a);
            a.delta = 0u;
        }
        var b: Vertex;
        var factor: vec3<f32>;
        var dir: vec3<f32>;    // unit, from a toward b
        var dist2: f32;
        var dist: f32;
        var target_point: vec3<f32>;
        var ls: LightSample;
        if kind == CONNECT_LIGHT_SAMPLE {
            // Next-event estimation: a new light sample (the connection stream of vertex t - 1).
            if a.kind != VERTEX_SURFACE { return c; }
            ls = sample_light(primary_sample(connect_dim(t - 1u, 0u)),
                              vec2<f32>(primary_sample(connect_dim(t - 1u, 1u)), primary_sample(connect_dim(t - 1u, 2u))),
                              a.position);
            if !(ls.pdf > 0.0 && ls.cos_light > 0.0 && max3(ls.le) > 0.0) { return c; }
            b.position = ls.position;
            b.kind = VERTEX_LIGHT + ls.kind;
            b.triangle = ls.source;
            b.b1 = ls.b1;
            b.b2 = ls.b2;
            b.ng = select(ls.ng, -ls.wi, ls.kind == LIGHT_DIRECTIONAL);
            b.beta = vec3<f32>(1.0);
            b.pdf_fwd = ls.pdf;
            b.delta = 0u;
            dir = ls.wi;
            dist2 = ls.dist2;
            dist = select(sqrt(dist2), 2.0 * frame.scene_extent, ls.kind == LIGHT_DIRECTIONAL);
            factor = ls.le * (ls.cos_light / (ls.dist2 * ls.pdf));
            target_point = light_target(ls);
        } else {
            b = light_vertex(s - 1u);
            if b.kind != VERTEX_SURFACE { return c; }
            light_end.pdf_fwd = b.pdf_fwd;
            if b.delta != 0u {
                light_end.pdf_fwd = delta_density_per_area(b.pdf_fwd, light_vertex(s - 2u), b);
                b.delta = 0u;
            }
            if t == 1u {
                // A light vertex seen by the camera, splatted where it lands on the film.
                c.film = camera_film(b.position);
                if c.film.x < 0.0 { return c; }
            } else if a.kind != VERTEX_SURFACE {
                return c;
            }
            let d = b.position - a.position;
            dist2 = dot(d, d);
            if !(dist2 > 0.0) { return c; }
            dir = d * inverseSqrt(dist2);
            dist = sqrt(dist2);
            // The camera's importance through the film, or the surfaces' 1/d^2.
            factor = vec3<f32>(select(1.0, camera_pdf(dir), t == 1u) / dist2);
            target_point = ray_start(b, -dir);
        }
        // Scattering at the ends that are surfaces (one call site: see `vertices`).
        var sc_a = Scatter(vec3<f32>(1.0), 0.0, 0.0);
        var sc_b = Scatter(vec3<f32>(1.0), 0.0, 0.0);
        for (var k = 0u; k < 2u; k++) {
            var v = a;
            var toward = dir;
            if k == 1u {
                v = b;
                toward = -dir;
            }
            if v.kind != VERTEX_SURFACE { continue; }
            let sc = scatter(v, toward, k == 1u);
            if k == 0u { sc_a = sc; } else { sc_b = sc; }
        }
        let tr = connection_transmittance(a, b, dir, dist);
        let value = a.beta * sc_a.f_cos * sc_b.f_cos * b.beta * factor * tr;
        if max3(value) <= 0.0 { return c; }
        bdpt_rays++;
        if !unoccluded(ray_start(a, dir), target_point) { return c; }
        c.value = value;
        if t >= 2u {
            pt_minus_rev = to_area_density(sc_a.pdf_rev, a, camera_vertex(t - 2u));
            if kind == CONNECT_LIGHT_SAMPLE {
                pt_rev = to_area_density(emission_pdf(b, -dir), b, a);
            } else {
                pt_rev = to_area_density(sc_b.pdf_fwd, b, a);
            }
        }
        if t == 1u {
            qs_rev = camera_pdf(dir) * abs(dot(b.ng, dir)) / dist2;
        } else if !is_delta_light(b) {
            qs_rev = to_area_density(sc_a.pdf_fwd, a, b);
        }
        if kind == CONNECT_VERTICES {
            qs_minus_rev = to_area_density(sc_b.pdf_rev, b, light_vertex(s - 2u));
        } else {
            light_end = LightEnd(b.pdf_fwd, is_delta_light(b));
        }
    }
    c.weight = mis_weight_bdpt(s, t, pt_fwd, pt_rev, pt_minus_rev, qs_rev, qs_minus_rev, light_end);
    return c;
}

// The film position of a new path; sets the path's time in a moving scene.
fn start_path() -> vec2<f32> {
    if time_dims() > 0u { set_path_time(primary_sample(time_dim())); }
    return vec2<f32>(primary_sample(stream_dim(STREAM_CAMERA, 0u)), primary_sample(stream_dim(STREAM_CAMERA, 1u)));
}

// Whether sample_bdpt runs strategy (s, t), s >= 1, of those its filter leaves (filtered_range):
// s = t = 1 needs a pinhole to be hit, and light tracing may be left out.
fn strategy_wanted(s: u32, t: u32, strategies: StrategyFilter) -> bool {
    if s == 1u && t == 1u { return false; }
    return !light_tracing_left_out(s, t) || strategies.unweighted;
}

// The light vertex counts s in `range` (inclusive; empty where x > y) of length k's strategies
// that a filter naming s or t leaves, at most one (as bounds of the loop rather than a test in
// it: on lavapipe a skipped iteration of a loop costs as much as one that runs).
fn filtered_range(k: u32, range: vec2<u32>, strategies: StrategyFilter) -> vec2<u32> {
    var r = range;
    if strategies.only_s >= 0 { r = vec2<u32>(max(r.x, u32(strategies.only_s)), min(r.y, u32(strategies.only_s))); }
    if strategies.only_t >= 0 {
        let t = u32(strategies.only_t);
        if t > k + 1u { return vec2<u32>(1u, 0u); }
        r = vec2<u32>(max(r.x, k + 1u - t), min(r.y, k + 1u - t));
    }
    return r;
}

// Records strategy (s, t)'s weighted contribution c and adds it to `radiance` (the sample's
// strategies with t >= 2 so far).
fn take_strategy(s: u32, t: u32, c: Connection, film: vec2<f32>, strategies: StrategyFilter,
                 radiance: ptr<function, vec3<f32>>) {
    let w = select(c.weight, 1.0, strategies.unweighted);
    if w <= 0.0 || max3(c.value) <= 0.0 { return; }
    record_strategy(s, t, select(film, c.film, t == 1u), c.value * w);
    if t >= 2u { *radiance += c.value * w; }
}

// Every strategy of the paths of at most `max_segments` (<= frame.max_depth) segments.
fn sample_bdpt(strategies: StrategyFilter, max_segments: u32) -> BdptSample {
    bdpt_rays = 0u;
    let film = start_path();
    // A path has at most max_segments segments: the camera subpath max_segments + 1 vertices
    // (s = 0), the light subpath max_segments (t = 1). A filter that names both s and t (a
    // Metropolis chain start's replay, a diagnostic) needs only that strategy's subpaths, those
    // sample_strategy traces.
    let one = strategies.only_s >= 0 && strategies.only_t >= 0;
    var wanted = vec2<u32>(max_segments + 1u, max_segments);
    if one { wanted = strategy_subpaths(u32(strategies.only_s), u32(strategies.only_t)); }
    let counts = trace_subpaths(film, wanted, !one);
    var radiance = vec3<f32>(0.0);
    // Light vertices a strategy can use: next-event estimation (s = 1) samples a light of its
    // own, so it runs where the light subpath has no vertex (its emission sample carried
    // nothing, as from a black texel of an emissive texture).
    let light_count = max(counts[1], 1u);
    // By path length k (segments), so that each length can be recorded.
    let longest = min(max_segments, counts[0] + light_count - 1u);
    // A filter that names both s and t runs one length.
    var k = 1u;
    var k_end = longest;
    if one {
        k = max(u32(strategies.only_s + strategies.only_t), 2u) - 1u;
        k_end = min(k, longest);
    }
    for (; k <= k_end; k++) {
        // t = k + 1 - s camera vertices, at most counts[0].
        let first_s = select(0u, k + 1u - counts[0], k + 1u > counts[0]);
        let last_s = min(k, light_count);
        let s_range = filtered_range(k, vec2<u32>(first_s, last_s), strategies);
        // s = 0 (the camera subpath reached an emitter) in a block of its own, before the
        // others as before: lavapipe runs every branch of a loop's body, its lanes masked, so a
        // loop over all s paid for the emitter's code at every strategy (bdpt samples/s 15-25%
        // lower on lavapipe). The light sample's code stays in the loop: a third copy of the
        // connection's code was not clearly faster and cost another 0.6 s of cold start.
        if s_range.x == 0u {
            take_strategy(0u, k + 1u, connect_as(0u, k + 1u, CONNECT_EMITTER), film, strategies, &radiance);
        }
        for (var s = max(s_range.x, 1u); s <= s_range.y; s++) {
            let t = k + 1u - s;
            if !strategy_wanted(s, t, strategies) { continue; }
            // min(s, CONNECT_VERTICES), written so the compiler sees it is not CONNECT_EMITTER.
            let kind = select(CONNECT_VERTICES, CONNECT_LIGHT_SAMPLE, s == 1u);
            take_strategy(s, t, connect_as(s, t, kind), film, strategies, &radiance);
        }
        record_length(k);
    }
    return BdptSample(film, radiance, bdpt_rays, k > k_end);
}

// Multiplexed Metropolis (Hachisuka, Kaplanyan and Dachsbacher 2014, as pbrt's MLTIntegrator):
// one strategy of a path of `segments` segments, picked by the strategy dimension among the
// n = strategy_count(segments) weighted ones, s = 0 .. n - 1, only the subpaths it needs, its
// MIS-weighted contribution times n. The
// subpaths are prefixes of sample_bdpt's for the same primary samples (the same Russian
// roulette), so its value is n times that strategy's in sample_bdpt.
struct StrategySample {
    film: vec2<f32>,       // where it lands: the camera subpath's start, or for t = 1 the light vertex
    radiance: vec3<f32>,
    rays: u32,
    s: u32,                // the strategy's light vertices (t = segments + 1 - s)
}

// The strategy count of multiplexed paths of `segments` segments: s = 0 .. segments, less
// s = t = 1 (no pinhole is seen) and light tracing where it is left out (the last, s = segments).
fn strategy_count(segments: u32) -> u32 {
    if segments <= 1u { return 1u; }
    return segments + 1u - select(0u, 1u, light_tracing_left_out(segments, 1u));
}

fn sample_strategy(segments: u32) -> StrategySample {
    bdpt_rays = 0u;
    var out = StrategySample(start_path(), vec3<f32>(0.0), 0u, 0u);
    let n = strategy_count(segments);
    var s = 0u;
    if n > 1u { s = min(u32(primary_sample(strategy_dim()) * f32(n)), n - 1u); }
    out.s = s;
    let t = segments + 1u - s;
    let wanted = strategy_subpaths(s, t);
    if all(trace_subpaths(out.film, wanted, false) == wanted) {
        let c = connect(s, t);
        if c.weight > 0.0 {
            out.radiance = c.value * (c.weight * f32(n));
            if t == 1u { out.film = c.film; }
        }
    }
    out.rays = bdpt_rays;
    return out;
}
