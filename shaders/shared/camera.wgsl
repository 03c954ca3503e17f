// The camera: a pinhole at cam_position whose image is the rectangle forward +- right +- up
// (film position (0,0) at its top-left corner).

#import scene

fn camera_direction(film: vec2<f32>) -> vec3<f32> {
    let sx = 2.0 * film.x - 1.0;
    let sy = 1.0 - 2.0 * film.y;
    return normalize(frame.cam_forward.xyz + sx * frame.cam_right.xyz + sy * frame.cam_up.xyz);
}

fn camera_forward() -> vec3<f32> { return normalize(frame.cam_forward.xyz); }

// Solid-angle density of the camera ray in direction dir over the whole film (a uniform point
// on the image rectangle): |forward|^2 / (area cos^3). It is also the camera's importance per
// unit of film times cos (what a light vertex seen through the film splats, divided by d^2).
fn camera_pdf(dir: vec3<f32>) -> f32 {
    let c = dot(dir, camera_forward());
    if c <= 0.0 { return 0.0; }
    let f2 = dot(frame.cam_forward.xyz, frame.cam_forward.xyz);
    let area = 4.0 * length(frame.cam_right.xyz) * length(frame.cam_up.xyz) / f2;
    return 1.0 / (area * c * c * c);
}

// The film position in [0,1)^2 that sees point p; x < 0 when p is outside the image.
fn camera_film(p: vec3<f32>) -> vec2<f32> {
    let v = p - frame.cam_position.xyz;
    let fl = length(frame.cam_forward.xyz);
    let depth = dot(v, frame.cam_forward.xyz) / fl;
    if !(depth > 0.0) { return vec2<f32>(-1.0); }
    let q = v * (fl / depth) - frame.cam_forward.xyz;
    let r = frame.cam_right.xyz;
    let u = frame.cam_up.xyz;
    let film = vec2<f32>(0.5 * (dot(q, r) / dot(r, r) + 1.0), 0.5 * (1.0 - dot(q, u) / dot(u, u)));
    if any(film < vec2<f32>(0.0)) || any(film >= vec2<f32>(1.0)) { return vec2<f32>(-1.0); }
    return film;
}

