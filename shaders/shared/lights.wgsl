// Lights: emissive triangles and punctual lights (point, spot, directional) in one table, picked
// in proportion to their power. `sample_light` picks a point on a light as seen from a point
// (next-event estimation); `sample_emission` starts a light subpath. USE_PUNCTUAL is false when
// the scene has no punctual light: that code is compiled out.

#import surface
#import bsdf
#import textures

// A scene feature (scene::features): no default, so a kernel compiled without its value is an
// error rather than one with every feature on.
override USE_PUNCTUAL: bool;

const LIGHT_AREA: u32 = 0u;
const LIGHT_POINT: u32 = 1u;        // point and spot lights: a delta in position
const LIGHT_DIRECTIONAL: u32 = 2u;  // a delta in direction, from beyond the scene

// Index into `lights` of the entry whose cdf interval holds u (0 when there is no light: the
// table then holds one unused entry).
fn pick_light(u: f32) -> u32 {
    if frame.light_count == 0u { return 0u; }
    var lo = 0u;
    var hi = frame.light_count - 1u;
    while lo < hi {
        let mid = (lo + hi) / 2u;
        if u < lights[mid].cdf { hi = mid; } else { lo = mid + 1u; }
    }
    return lo;
}

// Probability that pick_light chose entry i.
fn pick_probability(i: u32) -> f32 {
    // Not select(): it would read lights[i - 1] for i = 0 as well.
    if i == 0u { return lights[0].cdf; }
    return lights[i].cdf - lights[i - 1u].cdf;
}

// Radiance leaving an emissive surface toward `toward` (a unit direction away from it).
fn emitted(m: Material, ng: vec3<f32>, toward: vec3<f32>) -> vec3<f32> {
    if m.double_sided == 0u && dot(ng, toward) <= 0.0 { return vec3<f32>(0.0); }
    return m.emission.xyz;
}

// A point on emissive triangle `index`, placed uniformly by two numbers: (position, error),
// barycentrics (b1, b2) and the unit front normal.
struct TrianglePoint {
    position: vec3<f32>,
    error: vec3<f32>,
    ng: vec3<f32>,
    b1: f32,
    b2: f32,
}

fn point_on_light(index: u32, u: vec2<f32>) -> TrianglePoint {
    let tri = triangle_now(index);
    let su = sqrt(u.x);
    // Uniform on the triangle (pbrt's square-root mapping): b0 = 1 - su, b1 = u.y su.
    let b1 = u.y * su;
    let b2 = max(0.0, su - b1);
    let pe = point_on_triangle(tri, b1, b2);
    let ng = normalize(cross(tri.p1.xyz - tri.p0.xyz, tri.p2.xyz - tri.p0.xyz));
    return TrianglePoint(pe[0], pe[1], ng, b1, b2);
}

// Radius of the disk a directional light's subpaths start from (the scene's bounding sphere).
fn scene_radius() -> f32 {
    return 0.5 * frame.scene_extent;
}

// Spot lights' smooth edge (glTF): a squared linear ramp in cos between outer and inner cone.
fn spot_falloff(pl: PunctualLight, toward: vec3<f32>) -> f32 {
    if pl.kind != 1u { return 1.0; }
    let cd = dot(pl.direction.xyz, toward);
    let ramp = clamp((cd - pl.cos_outer) / max(1e-3, pl.cos_inner - pl.cos_outer), 0.0, 1.0);
    return ramp * ramp;
}

// A light as next-event estimation sees it from point p. The contribution of the sample to p is
// le * (cos_light / dist2) / pdf times p's BSDF and cosine, if nothing blocks `target_point`.
struct LightSample {
    kind: u32,
    source: u32,           // the light-table source: a triangle, or PUNCTUAL_BIT | punctual index
    position: vec3<f32>,   // the point on the light (directional: p itself)
    error: vec3<f32>,      // rounding bound of `position` (area lights)
    ng: vec3<f32>,         // area: unit front normal; else 0
    wi: vec3<f32>,         // unit direction from p toward the light
    dist2: f32,            // squared distance (directional: 1)
    cos_light: f32,        // |cos| at the light (delta lights: 1)
    le: vec3<f32>,         // area: radiance toward p; point: intensity (W/sr); directional: irradiance
    pdf: f32,              // area: density per m² (the pick included); delta lights: the pick
    b1: f32,               // area: barycentrics of the point
    b2: f32,
}

// The light picked by u_pick and, on an area light, the point placed by u; pdf 0: no sample.
fn sample_light(u_pick: f32, u: vec2<f32>, p: vec3<f32>) -> LightSample {
    var ls: LightSample;
    ls.pdf = 0.0;
    if frame.light_count == 0u { return ls; }
    let pick = pick_light(u_pick);
    ls.source = lights[pick].source;
    if USE_PUNCTUAL {
        if (ls.source & PUNCTUAL_BIT) != 0u {
            let pl = punctual_now(ls.source & ~PUNCTUAL_BIT);
            ls.pdf = pick_probability(pick);
            ls.cos_light = 1.0;
            if pl.kind == 2u {
                ls.kind = LIGHT_DIRECTIONAL;
                ls.wi = -pl.direction.xyz;
                ls.position = p + ls.wi * (2.0 * frame.scene_extent);
                ls.dist2 = 1.0;
                ls.le = pl.intensity.xyz;
                return ls;
            }
            ls.kind = LIGHT_POINT;
            ls.position = pl.position.xyz;
            let d = ls.position - p;
            ls.dist2 = max(dot(d, d), 1e-30);
            ls.wi = d * inverseSqrt(ls.dist2);
            ls.le = pl.intensity.xyz * spot_falloff(pl, -ls.wi);
            return ls;
        }
    }
    ls.kind = LIGHT_AREA;
    let tp = point_on_light(ls.source, u);
    ls.position = tp.position;
    ls.error = tp.error;
    ls.ng = tp.ng;
    ls.b1 = tp.b1;
    ls.b2 = tp.b2;
    let d = ls.position - p;
    ls.dist2 = dot(d, d);
    if !(ls.dist2 > 0.0) { return ls; }
    ls.wi = d * inverseSqrt(ls.dist2);
    ls.cos_light = abs(dot(ls.ng, ls.wi));
    ls.le = emitted(material_at(shading_of(ls.source).material, ls.source, ls.b1, ls.b2), ls.ng, -ls.wi);
    ls.pdf = light_area_pdf(ls.source);
    return ls;
}

// Where the shadow ray toward a light sample ends.
fn light_target(ls: LightSample) -> vec3<f32> {
    if ls.kind == LIGHT_AREA { return offset_origin(ls.position, ls.error, ls.ng, -ls.wi); }
    return ls.position;
}

// Solid-angle density with which an emitter sends its light subpath's first ray in direction
// `dir` (unit) from a point with front normal ng: cosine-weighted over the emitting side(s)
// (area), uniform over the sphere (point) or the outer cone (spot).
fn area_emission_pdf(double_sided: bool, ng: vec3<f32>, dir: vec3<f32>) -> f32 {
    let c = dot(ng, dir);
    if double_sided { return 0.5 * abs(c) * INV_PI; }
    return max(c, 0.0) * INV_PI;
}

fn punctual_emission_pdf(pl: PunctualLight, dir: vec3<f32>) -> f32 {
    if pl.kind == 1u {
        if dot(pl.direction.xyz, dir) < pl.cos_outer { return 0.0; }
        return 1.0 / (2.0 * PI * (1.0 - pl.cos_outer));
    }
    return 0.25 * INV_PI;
}

// The start of a light subpath.
struct EmissionSample {
    kind: u32,
    source: u32,
    medium: u32,           // the medium the light sits in (media.wgsl)
    position: vec3<f32>,   // directional: a point on the disk beyond the scene
    error: vec3<f32>,
    ng: vec3<f32>,         // area: unit front normal
    dir: vec3<f32>,        // unit direction of the first ray
    le: vec3<f32>,         // what leaves along dir: radiance (area), intensity (point), irradiance
    pdf_origin: f32,       // area: per m², the pick included; delta lights: the pick
    pdf_dir: f32,          // solid angle (area, point); directional: the disk's density per m²
    b1: f32,
    b2: f32,
}

// A light picked by power, a point on it (u_pos) and a direction (u_dir; u_side picks the face of
// a double-sided emitter). pdf_origin 0: no sample.
fn sample_emission(u_pick: f32, u_pos: vec2<f32>, u_dir: vec2<f32>, u_side: f32) -> EmissionSample {
    var es: EmissionSample;
    es.pdf_origin = 0.0;
    if frame.light_count == 0u { return es; }
    let pick = pick_light(u_pick);
    es.source = lights[pick].source;
    es.medium = lights[pick].medium;
    if USE_PUNCTUAL {
        if (es.source & PUNCTUAL_BIT) != 0u {
            let pl = punctual_now(es.source & ~PUNCTUAL_BIT);
            es.pdf_origin = pick_probability(pick);
            if pl.kind == 2u {
                // A ray from a disk perpendicular to the light, beyond the bounding sphere (pbrt).
                es.kind = LIGHT_DIRECTIONAL;
                es.dir = pl.direction.xyz;
                let f = frame_around(es.dir);
                let d = sample_concentric(u_pos) * scene_radius();
                let center = vec3<f32>(frame.scene_center_x, frame.scene_center_y, frame.scene_center_z);
                es.position = center + scene_radius() * -es.dir + d.x * f.t + d.y * f.b;
                es.le = pl.intensity.xyz;
                es.pdf_dir = 1.0 / (PI * scene_radius() * scene_radius());
                return es;
            }
            es.kind = LIGHT_POINT;
            es.position = pl.position.xyz;
            if pl.kind == 1u {
                let cos_t = 1.0 - u_dir.x * (1.0 - pl.cos_outer);
                let sin_t = sqrt(max(0.0, 1.0 - cos_t * cos_t));
                let phi = 2.0 * PI * u_dir.y;
                es.dir = to_world(frame_around(pl.direction.xyz), vec3<f32>(sin_t * cos(phi), sin_t * sin(phi), cos_t));
            } else {
                let z = 1.0 - 2.0 * u_dir.x;
                let r = sqrt(max(0.0, 1.0 - z * z));
                let phi = 2.0 * PI * u_dir.y;
                es.dir = vec3<f32>(r * cos(phi), r * sin(phi), z);
            }
            es.le = pl.intensity.xyz * spot_falloff(pl, es.dir);
            es.pdf_dir = punctual_emission_pdf(pl, es.dir);
            return es;
        }
    }
    es.kind = LIGHT_AREA;
    let tp = point_on_light(es.source, u_pos);
    es.position = tp.position;
    es.error = tp.error;
    es.ng = tp.ng;
    es.b1 = tp.b1;
    es.b2 = tp.b2;
    let m = material_at(shading_of(es.source).material, es.source, tp.b1, tp.b2);
    let local = sample_cosine(u_dir);
    let back = m.double_sided != 0u && u_side < 0.5;
    let n = select(tp.ng, -tp.ng, back);
    es.dir = normalize(to_world(frame_around(n), local));
    es.le = emitted(m, tp.ng, es.dir);
    es.pdf_dir = area_emission_pdf(m.double_sided != 0u, tp.ng, es.dir);
    es.pdf_origin = light_area_pdf(es.source);
    return es;
}

// Power heuristic (beta = 2) weight of the strategy with density a against one with density b.
fn mis_weight(a: f32, b: f32) -> f32 {
    let a2 = a * a;
    let b2 = b * b;
    if a2 + b2 <= 0.0 { return 0.0; }
    return a2 / (a2 + b2);
}
