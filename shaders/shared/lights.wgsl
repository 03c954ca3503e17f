// Light sampling: emissive triangles picked in proportion to their emitted power.

#import surface

// Index into `lights` of the entry whose cdf interval holds u.
fn pick_light(u: f32) -> u32 {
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
}

// A point on an emissive triangle: one number picks the triangle, two place the point uniformly.
fn sample_light(u_pick: f32, u: vec2<f32>) -> LightSample {
    let index = lights[pick_light(u_pick)].triangle;
    let tri = triangles[index];
    let su = sqrt(u.x);
    // Uniform on the triangle (pbrt's square-root mapping): b0 = 1 - su, b1 = u.y su.
    let b1 = u.y * su;
    let b2 = max(0.0, su - b1);
    let pe = point_on_triangle(tri, b1, b2);
    let ng = normalize(cross(tri.p1.xyz - tri.p0.xyz, tri.p2.xyz - tri.p0.xyz));
    let sh = shading[index];
    return LightSample(pe[0], pe[1], ng, sh.material, sh.light_area_pdf);
}

// Power heuristic (beta = 2) weight of the strategy with density a against one with density b.
fn mis_weight(a: f32, b: f32) -> f32 {
    let a2 = a * a;
    let b2 = b * b;
    if a2 + b2 <= 0.0 { return 0.0; }
    return a2 / (a2 + b2);
}
