// The camera: a pinhole at its position whose image is the rectangle forward +- right +- up
// (film position (0,0) at its top-left corner), at the path's time (motion.wgsl).

#import motion

fn camera_position() -> vec3<f32> { return camera_now().position.xyz; }

fn camera_direction(film: vec2<f32>) -> vec3<f32> {
    let cam = camera_now();
    let sx = 2.0 * film.x - 1.0;
    let sy = 1.0 - 2.0 * film.y;
    return normalize(cam.forward.xyz + sx * cam.right.xyz + sy * cam.up.xyz);
}

fn camera_forward() -> vec3<f32> { return normalize(camera_now().forward.xyz); }

// Solid-angle density of the camera ray in direction dir over the whole film (a uniform point
// on the image rectangle): |forward|^2 / (area cos^3). It is also the camera's importance per
// unit of film times cos (what a light vertex seen through the film splats, divided by d^2).
fn camera_pdf(dir: vec3<f32>) -> f32 {
    let cam = camera_now();
    let c = dot(dir, normalize(cam.forward.xyz));
    if c <= 0.0 { return 0.0; }
    let f2 = dot(cam.forward.xyz, cam.forward.xyz);
    let area = 4.0 * length(cam.right.xyz) * length(cam.up.xyz) / f2;
    return 1.0 / (area * c * c * c);
}

// The film position in [0,1)^2 that sees point p; x < 0 when p is outside the image.
fn camera_film(p: vec3<f32>) -> vec2<f32> {
    let cam = camera_now();
    let v = p - cam.position.xyz;
    let fl = length(cam.forward.xyz);
    let depth = dot(v, cam.forward.xyz) / fl;
    if !(depth > 0.0) { return vec2<f32>(-1.0); }
    let q = v * (fl / depth) - cam.forward.xyz;
    let r = cam.right.xyz;
    let u = cam.up.xyz;
    let film = vec2<f32>(0.5 * (dot(q, r) / dot(r, r) + 1.0), 0.5 * (1.0 - dot(q, u) / dot(u, u)));
    if any(film < vec2<f32>(0.0)) || any(film >= vec2<f32>(1.0)) { return vec2<f32>(-1.0); }
    return film;
}

