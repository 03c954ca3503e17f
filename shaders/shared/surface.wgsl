// What a path needs of the point it hit: position with its rounding-error bound, normals, material,
// and robust origins for rays leaving it (pbrt-v4's error-bounded offsets, which hold at any scale).

#import intersect

struct Surface {
    position: vec3<f32>,
    error: vec3<f32>,     // bound on the rounding error of each coordinate of `position`
    ng: vec3<f32>,        // unit geometric normal of the front (counter-clockwise) face
    ns: vec3<f32>,        // unit shading normal, on the side of ng_facing
    ng_facing: vec3<f32>, // ng flipped to the side the ray came from
    front: bool,          // the ray hit the front face
    material: u32,
    light_area_pdf: f32,
}

// gamma(n) = n u / (1 - n u), u = 2^-24 (Higham); scaled by 4 for GPU arithmetic that may fuse
// or reorder operations.
const POSITION_ERROR: f32 = 4.0 * 7.0 * 5.9604645e-8 / (1.0 - 7.0 * 5.9604645e-8);

// A point on a triangle from its barycentrics, with its error bound.
fn point_on_triangle(tri: Triangle, b1: f32, b2: f32) -> array<vec3<f32>, 2> {
    let b0 = 1.0 - b1 - b2;
    let p = b0 * tri.p0.xyz + b1 * tri.p1.xyz + b2 * tri.p2.xyz;
    let err = POSITION_ERROR * (abs(b0 * tri.p0.xyz) + abs(b1 * tri.p1.xyz) + abs(b2 * tri.p2.xyz));
    return array<vec3<f32>, 2>(p, err);
}

fn surface_at(hit: Hit, ray_dir: vec3<f32>) -> Surface {
    let tri = triangle_now(hit.triangle);
    let sh = shading_of(hit.triangle);
    let n = vertex_normals_now(hit.triangle, sh, tri);
    let pe = point_on_triangle(tri, hit.b1, hit.b2);
    let ng = normalize(cross(tri.p1.xyz - tri.p0.xyz, tri.p2.xyz - tri.p0.xyz));
    let front = dot(ng, ray_dir) < 0.0;
    let ng_facing = select(-ng, ng, front);
    let b0 = 1.0 - hit.b1 - hit.b2;
    var ns = b0 * n[0] + hit.b1 * n[1] + hit.b2 * n[2];
    let len = length(ns);
    ns = select(ng_facing, ns / len, len > 1e-8);
    // The shading normal goes to the side the ray came from; where it would put the viewer
    // below the shading hemisphere, the geometric normal is used instead.
    if dot(ns, ng_facing) < 0.0 { ns = -ns; }
    if dot(ns, -ray_dir) <= 0.0 { ns = ng_facing; }
    // The shading record and the triangle in hand, not fetched again.
    var light_pdf = sh.light_area_pdf;
    if MOTION {
        if moving() { light_pdf = moving_light_area_pdf(tri); }
    }
    return Surface(pe[0], pe[1], ng, ns, ng_facing, front, sh.material, light_pdf);
}

// The float next to x away from zero in the direction of `toward`'s sign.
fn next_float(x: f32, up: bool) -> f32 {
    if x == 0.0 { return select(-1.4e-45, 1.4e-45, up); }
    let bits = bitcast<u32>(x);
    let away = (x > 0.0) == up;
    return bitcast<f32>(select(bits - 1u, bits + 1u, away));
}

// An origin for a ray leaving point p (error bound err, unit normal n) in direction dir: moved
// along n past the error bound to dir's side, then rounded away (pbrt-v4 OffsetRayOrigin).
fn offset_origin(p: vec3<f32>, err: vec3<f32>, n: vec3<f32>, dir: vec3<f32>) -> vec3<f32> {
    let d = dot(abs(n), err);
    var offset = d * n;
    if dot(dir, n) < 0.0 { offset = -offset; }
    var o = p + offset;
    for (var i = 0u; i < 3u; i++) {
        if offset[i] > 0.0 { o[i] = next_float(o[i], true); } else if offset[i] < 0.0 { o[i] = next_float(o[i], false); }
    }
    return o;
}

// True if nothing blocks the segment between two offset points (t in (0, 1 - shadow epsilon)).
fn unoccluded(start: vec3<f32>, end: vec3<f32>) -> bool {
    return intersect(start, end - start, 1.0 - 1e-4, true).triangle == NO_HIT;
}
