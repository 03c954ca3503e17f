// Light sampling: emissive triangles and punctual lights picked in proportion to their power.
// USE_PUNCTUAL is false when the scene has no punctual light: that code is compiled out.

#import surface

// A scene feature (scene::features): no default, so a kernel compiled without its value is an
// error rather than one with every feature on.
override USE_PUNCTUAL: bool;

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

// Radiance leaving an emissive surface toward `toward` (a unit direction away from it).
fn emitted(m: Material, ng: vec3<f32>, toward: vec3<f32>) -> vec3<f32> {
    if m.double_sided == 0u && dot(ng, toward) <= 0.0 { return vec3<f32>(0.0); }
    return m.emission.xyz;
}

struct LightSample {
    position: vec3<f32>,
    error: vec3<f32>,
    ng: vec3<f32>,         // unit geometric normal of the front face
    material: u32,
    area_pdf: f32,         // probability per m² of having produced this point
    b1: f32,               // barycentrics of the point (for the emissive texture)
    b2: f32,
}

// A point on emissive triangle `index`, placed uniformly by two numbers.
fn sample_triangle_light(index: u32, u: vec2<f32>) -> LightSample {
    let tri = triangles[index];
    let su = sqrt(u.x);
    // Uniform on the triangle (pbrt's square-root mapping): b0 = 1 - su, b1 = u.y su.
    let b1 = u.y * su;
    let b2 = max(0.0, su - b1);
    let pe = point_on_triangle(tri, b1, b2);
    let ng = normalize(cross(tri.p1.xyz - tri.p0.xyz, tri.p2.xyz - tri.p0.xyz));
    let sh = shading[index];
    return LightSample(pe[0], pe[1], ng, sh.material, sh.light_area_pdf, b1, b2);
}

// Probability that pick_light chose entry i.
fn pick_probability(i: u32) -> f32 {
    // Not select(): it would read lights[i - 1] for i = 0 as well.
    if i == 0u { return lights[0].cdf; }
    return lights[i].cdf - lights[i - 1u].cdf;
}

struct PunctualSample {
    target_point: vec3<f32>,   // where the shadow ray ends
    wi: vec3<f32>,             // unit direction toward the light
    radiance: vec3<f32>,       // incident irradiance-like term: I / d^2 (point, spot) or E
}

// The light punctual light `pl` sends to point p (a delta: no density, no MIS).
fn sample_punctual(pl: PunctualLight, p: vec3<f32>) -> PunctualSample {
    if pl.kind == 2u {
        let wi = -pl.direction.xyz;
        return PunctualSample(p + wi * (2.0 * frame.scene_extent), wi, pl.intensity.xyz);
    }
    let d = pl.position.xyz - p;
    let dist2 = max(dot(d, d), 1e-30);
    let wi = d * inverseSqrt(dist2);
    var falloff = 1.0;
    if pl.kind == 1u {
        // glTF's smooth spot edge: squared linear ramp in cos between outer and inner cone.
        let cd = dot(pl.direction.xyz, -wi);
        let ramp = clamp((cd - pl.cos_outer) / max(1e-3, pl.cos_inner - pl.cos_outer), 0.0, 1.0);
        falloff = ramp * ramp;
    }
    return PunctualSample(pl.position.xyz, wi, pl.intensity.xyz * (falloff / dist2));
}

// Power heuristic (beta = 2) weight of the strategy with density a against one with density b.
fn mis_weight(a: f32, b: f32) -> f32 {
    let a2 = a * a;
    let b2 = b * b;
    if a2 + b2 <= 0.0 { return 0.0; }
    return a2 / (a2 + b2);
}
