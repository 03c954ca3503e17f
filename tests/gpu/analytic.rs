//! Scenes with radiance known in closed form.

use crate::common::{
    self,
    gltf_writer::{GltfWriter, MaterialDesc},
    PtRender,
};
use serde_json::json;

/// Number of standard errors a mean may lie from its expectation: a correct renderer fails one
/// such check with probability 6e-7 (normal tails), a biased one is caught once its bias exceeds
/// this many standard errors.
const SIGMAS: f64 = 5.0;

/// Each closed form is checked with the path tracer, with bdpt, and (where `light_tracing`: the
/// camera sees no emitter and no smooth surface, so every path has a light-tracing strategy)
/// with bdpt's light tracing alone (t = 1, without MIS weights).
pub fn samplers(r: PtRender, light_tracing: bool) -> Vec<(&'static str, PtRender)> {
    use vkmlt::pt::{PixelSampler, StrategyFilter};
    let bdpt = PtRender { sampler: PixelSampler::Bidirectional, ..r };
    let mut out = vec![("pt", r), ("bdpt", bdpt)];
    if light_tracing {
        let t1 = StrategyFilter { only_s: None, only_t: Some(1), unweighted: true };
        out.push(("light tracing", PtRender { strategies: t1, ..bdpt }));
    }
    out
}

/// A closed unit cube seen from its center, every face Lambertian with albedo `albedo` and
/// emitting radiance `emission` from its inner (front) face.
pub fn emitting_enclosure(albedo: f32, emission: f32) -> GltfWriter {
    let mut g = GltfWriter::default();
    let m = g.material(&MaterialDesc::diffuse("wall", [albedo; 3]).emitting([emission; 3]));
    let c = |x: f32, y: f32, z: f32| [x - 0.5, y - 0.5, z - 0.5];
    let faces = [
        [c(0., 0., 0.), c(1., 0., 0.), c(1., 0., 1.), c(0., 0., 1.)],
        [c(0., 1., 0.), c(1., 1., 0.), c(1., 1., 1.), c(0., 1., 1.)],
        [c(0., 0., 0.), c(0., 1., 0.), c(0., 1., 1.), c(0., 0., 1.)],
        [c(1., 0., 0.), c(1., 1., 0.), c(1., 1., 1.), c(1., 0., 1.)],
        [c(0., 0., 0.), c(1., 0., 0.), c(1., 1., 0.), c(0., 1., 0.)],
        [c(0., 0., 1.), c(1., 0., 1.), c(1., 1., 1.), c(0., 1., 1.)],
    ];
    let faces = faces.map(facing_center);
    let mesh = g.quads(&faces, Some(m));
    g.mesh_node(mesh);
    g.camera("inside", [0.0, 0.0, 0.0], [0.3, 0.1, -1.0], [0.0, 1.0, 0.0], 1.6, Some(1.0));
    g
}

/// The quad wound so that its front (counter-clockwise) face looks toward the origin.
fn facing_center(q: [[f32; 3]; 4]) -> [[f32; 3]; 4] {
    let e1 = [q[1][0] - q[0][0], q[1][1] - q[0][1], q[1][2] - q[0][2]];
    let e2 = [q[2][0] - q[0][0], q[2][1] - q[0][1], q[2][2] - q[0][2]];
    let n = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
    let outward = n[0] * q[0][0] + n[1] * q[0][1] + n[2] * q[0][2] > 0.0;
    if outward {
        [q[0], q[3], q[2], q[1]]
    } else {
        q
    }
}

/// Checks each channel's mean over pixels against `expected` within SIGMAS standard errors
/// (pixels are independent samples of the same expectation here).
pub(crate) fn assert_uniform_mean(img: &vkmlt::film::Image, expected: f64, what: &str) {
    for c in 0..3 {
        let (mean, err) = common::mean_and_error(common::channel(img, c));
        // f32 accumulation of a few samples adds ~1e-6 relative error; 1e-5 covers it.
        let tol = SIGMAS * err + 1e-5 * expected;
        assert!((mean - expected).abs() <= tol, "{what}: channel {c} mean {mean}, expected {expected} +- {tol}");
    }
}

#[test]
fn enclosure_radiance_is_the_geometric_series() {
    let (albedo, emission) = (0.5f32, 1.0f32);
    let scene = common::write_and_load(&emitting_enclosure(albedo, emission), "enclosure");
    // max depth D counts segments: radiance E (1 + a + ... + a^(D-1)).
    for (name, r) in samplers(PtRender::default(), false) {
        for depth in [1u32, 2, 3, 5] {
            let expected = (0..depth).map(|k| (emission * albedo.powi(k as i32)) as f64).sum::<f64>();
            let (img, stats) = PtRender { max_depth: depth, rr_depth: 0, ..r }.run(&scene);
            assert_eq!(stats.guarded, 0);
            if depth == 1 {
                // Emission alone has no variance: every pixel is exactly E.
                assert!(
                    img.pixels.iter().all(|p| p.iter().all(|&v| (v - emission).abs() < 1e-6)),
                    "depth 1 must be exactly E"
                );
            }
            assert_uniform_mean(&img, expected, &format!("{name}, max depth {depth}"));
        }
        // Unbounded depth with Russian roulette: E / (1 - a).
        let (img, _) = PtRender { spp: 32, ..r }.run(&scene);
        assert_uniform_mean(
            &img,
            (emission / (1.0 - albedo)) as f64,
            &format!("{name}, default depth with Russian roulette"),
        );
    }
}

/// Irradiance at the origin (normal +y) from a square of side `side` centered at height h above
/// it, radiating `radiance` downward: Lambert's polygon formula
/// E = L/2 * sum_i angle(r_i, r_i+1) * n . normalize(r_i x r_i+1).
fn square_irradiance(x: f64, z: f64, side: f64, h: f64, radiance: f64) -> f64 {
    let s = side / 2.0;
    let corners = [[-s, h, -s], [s, h, -s], [s, h, s], [-s, h, s]].map(|c| {
        let v = [c[0] - x, c[1], c[2] - z];
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|a| a / l)
    });
    let mut sum = 0.0;
    for i in 0..4 {
        let (a, b) = (corners[i], corners[(i + 1) % 4]);
        let cross = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
        let len = (cross[0] * cross[0] + cross[1] * cross[1] + cross[2] * cross[2]).sqrt();
        let angle = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]).clamp(-1.0, 1.0).acos();
        sum += angle * cross[1] / len;
    }
    (radiance / 2.0 * sum).abs()
}

#[test]
fn floor_under_a_square_light_matches_lamberts_formula() {
    let (albedo, radiance, side, height) = (0.5f32, 10.0f32, 1.0f32, 1.0f32);
    let mut g = GltfWriter::default();
    let floor = g.material(&MaterialDesc::diffuse("floor", [albedo; 3]));
    let light = g.material(&MaterialDesc::diffuse("light", [0.0; 3]).emitting([radiance; 3]));
    let big = 50.0;
    let floor_mesh = g.quads(&[[[-big, 0.0, -big], [-big, 0.0, big], [big, 0.0, big], [big, 0.0, -big]]], Some(floor));
    let s = side / 2.0;
    // Wound to face down (-y): only its lower face emits.
    let light_mesh = g.quads(&[[[-s, height, -s], [s, height, -s], [s, height, s], [-s, height, s]]], Some(light));
    g.mesh_node(floor_mesh);
    g.mesh_node(light_mesh);
    let (cam_height, yfov) = (0.5f32, 0.2f32);
    g.camera("down", [0.0, cam_height, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], yfov, Some(1.0));
    let scene = common::write_and_load(&g, "square-light");
    for (name, r) in samplers(PtRender { spp: 16, ..Default::default() }, true) {
        let (img, stats) = r.run(&scene);
        assert_eq!(stats.guarded, 0);
        // Expected radiance at each pixel center: albedo / pi * E(x); pixel footprints are small
        // enough (irradiance varies < 1e-4 across one) that the center value is its mean.
        let half = (cam_height * (yfov / 2.0).tan()) as f64;
        let mut expected = Vec::new();
        for y in 0..r.height {
            for x in 0..r.width {
                let sx = ((x as f64 + 0.5) / r.width as f64 * 2.0 - 1.0) * half;
                let sy = (1.0 - (y as f64 + 0.5) / r.height as f64 * 2.0) * half;
                expected.push(
                    albedo as f64 / std::f64::consts::PI
                        * square_irradiance(sx, sy, side as f64, height as f64, radiance as f64),
                );
            }
        }
        // Pixel-wise residuals are independent with mean 0 if the renderer is right.
        let (mean, err) = common::mean_and_error(img.pixels.iter().zip(&expected).map(|(p, e)| p[1] as f64 - e));
        let level = expected.iter().sum::<f64>() / expected.len() as f64;
        assert!(
            mean.abs() <= SIGMAS * err + 1e-5 * level,
            "{name}: residual {mean} (+- {err}) against radiance {level}"
        );
        // And the level itself is what the formula says (guards against a test that fits anything).
        assert!((level - 1.5).abs() < 0.5, "analytic level {level}");
    }
}

#[test]
fn a_scene_without_light_renders_black_and_says_so() {
    let mut g = emitting_enclosure(0.5, 0.0);
    g.materials[0]["emissiveFactor"] = json!([0.0, 0.0, 0.0]);
    let scene = common::write_and_load(&g, "dark");
    assert!(scene.warnings.iter().any(|w| w.contains("no light")), "{:?}", scene.warnings);
    let (img, stats) = PtRender { spp: 2, ..Default::default() }.run(&scene);
    assert!(img.pixels.iter().all(|p| *p == [0.0; 3]));
    assert_eq!(stats.guarded, 0);
}

/// The emitting enclosure with albedo 0 and a closed, flat-faceted glass sphere in view: a
/// lossless dielectric keeps a uniform radiance field uniform (radiance E everywhere).
fn glass_furnace(ior: f32, roughness: f32) -> vkmlt::scene::Scene {
    glass_furnace_seen_from(ior, roughness, [0.0, 0.0, 0.45])
}

fn glass_furnace_seen_from(ior: f32, roughness: f32, eye: [f32; 3]) -> vkmlt::scene::Scene {
    let mut g = emitting_enclosure(0.0, 1.0);
    let mut glass = MaterialDesc::diffuse("glass", [1.0; 3]);
    glass.roughness = roughness;
    glass.specular = None;
    let m = g.material(&glass);
    g.materials[m]["extensions"] = json!({
        "KHR_materials_transmission": {"transmissionFactor": 1.0},
        "KHR_materials_ior": {"ior": ior},
    });
    g.use_extension("KHR_materials_transmission");
    g.use_extension("KHR_materials_ior");
    let (positions, indices) = crate::common::gltf_writer::uv_sphere(24, 48, [0.0, 0.0, 0.0], 0.22);
    let mesh = g.mesh(&positions, &indices, None, Some(m));
    g.mesh_node(mesh);
    // Look at the sphere from inside the box, the sphere filling most of the view.
    g.nodes.retain(|n| n.get("camera").is_none());
    g.cameras.clear();
    g.camera("glass", eye, [0.0, 0.0, -1.0], [0.0, 1.0, 0.0], 0.9, Some(1.0));
    common::write_and_load(&g, "glass-furnace")
}

#[test]
fn white_furnace_with_a_glass_sphere() {
    for (name, r) in samplers(PtRender { spp: 16, ..Default::default() }, false) {
        for ior in [1.5f32, 1.0] {
            let scene = glass_furnace(ior, 0.0);
            assert!(vkmlt::scene::features::Features::detect(&scene).transmission);
            let (img, stats) = r.run(&scene);
            assert_eq!(stats.guarded, 0);
            assert!(img.is_finite());
            assert_uniform_mean(&img, 1.0, &format!("{name}: glass of IOR {ior} in a furnace"));
        }
    }
}

/// A camera inside the glass sphere (0.05 m off its center: no ray meets the surface beyond
/// 13 degrees, far from total internal reflection) sees the field times ior^2, the radiance
/// inside a dielectric (Veach's generalized radiance theorem).
#[test]
fn a_camera_inside_glass_sees_the_field_times_ior_squared() {
    let scene = glass_furnace_seen_from(1.5, 0.0, [0.0, 0.0, 0.05]);
    for (name, r) in samplers(PtRender { spp: 16, ..Default::default() }, false) {
        let (img, stats) = r.run(&scene);
        assert_eq!(stats.guarded, 0);
        assert_uniform_mean(&img, 2.25, &format!("{name}: camera inside glass of IOR 1.5"));
    }
}

/// Rough glass (GGX dielectric) in the furnace. The microfacet model scatters once, so it loses
/// the energy of light that would scatter again between microfacets: negligible at roughness 0.1
/// (alpha 0.01: under 0.1% per interaction by a Monte Carlo integral of the same formulas), a few
/// percent at 0.3 and about a third at 0.6 for paths through the sphere, whose internal
/// reflections compound it (measured: 0.953 and 0.681 of the sphere's radiance). So roughness 0.1
/// must keep the field within noise, and no roughness may add energy. Max depth 1000: a faceted
/// smooth sphere traps some light by total internal reflection, and 64 segments cut off ~0.5%.
#[test]
fn white_furnace_with_a_rough_glass_sphere() {
    // bdpt also connects through the rough interfaces (transmission in bsdf_eval, both
    // directions of transport), which the path tracer never does.
    for (name, r) in samplers(PtRender { spp: 64, max_depth: 1000, ..Default::default() }, false) {
        for roughness in [0.1f32, 0.3, 0.6] {
            let scene = glass_furnace(1.5, roughness);
            let (img, stats) = r.run(&scene);
            assert_eq!(stats.guarded, 0);
            let what = format!("{name}: rough glass (roughness {roughness}) in a furnace");
            if roughness <= 0.1 {
                assert_uniform_mean(&img, 1.0, &what);
            }
            for c in 0..3 {
                let (mean, err) = common::mean_and_error(common::channel(&img, c));
                assert!(mean <= 1.0 + SIGMAS * err, "{what}: channel {c} mean {mean} +- {err} exceeds the field");
            }
        }
    }
}

#[test]
fn white_furnace_with_a_smooth_metal_sphere() {
    // Albedo-1 conductor (base color 1, roughness 0): GGX at the smallest alpha reflects all.
    let mut g = emitting_enclosure(0.0, 1.0);
    let mut metal = MaterialDesc::diffuse("metal", [1.0; 3]);
    (metal.metallic, metal.roughness, metal.specular) = (1.0, 0.0, None);
    let m = g.material(&metal);
    let (positions, indices) = crate::common::gltf_writer::uv_sphere(24, 48, [0.0, 0.0, 0.0], 0.22);
    let mesh = g.mesh(&positions, &indices, None, Some(m));
    g.mesh_node(mesh);
    g.nodes.retain(|n| n.get("camera").is_none());
    g.cameras.clear();
    g.camera("metal", [0.0, 0.0, 0.45], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.9, Some(1.0));
    let scene = common::write_and_load(&g, "metal-furnace");
    for (name, r) in samplers(PtRender { spp: 16, ..Default::default() }, false) {
        let (img, stats) = r.run(&scene);
        assert_eq!(stats.guarded, 0);
        assert_uniform_mean(&img, 1.0, &format!("{name}: smooth metal of albedo 1 in a furnace"));
    }
}

/// A diffuse floor (albedo 1/2) seen straight down from 0.5 m through a narrow camera, lit by
/// one KHR_lights_punctual light; returns the scene and each pixel center's floor point.
fn floor_with_punctual_light(
    light: serde_json::Value,
    node: serde_json::Value,
    yfov: f32,
) -> (vkmlt::scene::Scene, Vec<(f64, f64)>) {
    floor_with_moving_light(light, node, yfov, None)
}

/// As `floor_with_punctual_light`, the light's node sliding linearly from `slide`'s first
/// translation to its second over 0 to 1 s, rendered with that shutter (motion blur).
pub fn floor_with_moving_light(
    light: serde_json::Value,
    node: serde_json::Value,
    yfov: f32,
    slide: Option<[f32; 6]>,
) -> (vkmlt::scene::Scene, Vec<(f64, f64)>) {
    let mut g = GltfWriter::default();
    let floor = g.material(&MaterialDesc::diffuse("floor", [0.5; 3]));
    let big = 50.0;
    let mesh = g.quads(&[[[-big, 0.0, -big], [-big, 0.0, big], [big, 0.0, big], [big, 0.0, -big]]], Some(floor));
    g.mesh_node(mesh);
    let cam_height = 0.5f32;
    g.camera("down", [0.0, cam_height, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], yfov, Some(1.0));
    let mut node = node;
    node["extensions"] = json!({"KHR_lights_punctual": {"light": 0}});
    let light_node = g.node(node);
    if let Some(slide) = slide {
        g.animation("slide", &[(light_node, "translation", "LINEAR", &[0.0, 1.0], &slide)]);
    }
    g.use_extension("KHR_lights_punctual");
    let mut j = g.embedded_json();
    j["extensions"] = json!({"KHR_lights_punctual": {"lights": [light]}});
    let path = common::temp_dir("punctual").join("scene.gltf");
    std::fs::write(&path, serde_json::to_string(&j).unwrap()).unwrap();
    let shutter = slide.map(|_| (0.0, 1.0));
    let scene = vkmlt::scene::load(&path, &vkmlt::scene::LoadOptions { shutter, ..Default::default() }).unwrap();
    assert!(!scene.warnings.iter().any(|w| w.contains("no light")), "{:?}", scene.warnings);
    // Pixel centers on the floor: image x runs along world -x, image up along +z.
    let half = (cam_height * (yfov / 2.0).tan()) as f64;
    let n = PtRender::default().width;
    let mut points = Vec::new();
    for y in 0..n {
        for x in 0..n {
            let sx = ((x as f64 + 0.5) / n as f64 * 2.0 - 1.0) * half;
            let sy = (1.0 - (y as f64 + 0.5) / n as f64 * 2.0) * half;
            points.push((-sx, sy));
        }
    }
    (scene, points)
}

/// Pixel-wise residuals against `expected` (radiance per pixel) have mean 0 within 5 standard
/// errors; the pixel footprints are small enough that the value at the center is their mean to
/// better than 1e-4, which the relative slack covers.
pub fn assert_matches(img: &vkmlt::film::Image, expected: &[f64], what: &str) {
    let (mean, err) = common::mean_and_error(img.pixels.iter().zip(expected).map(|(p, e)| p[1] as f64 - e));
    let level = expected.iter().sum::<f64>() / expected.len() as f64;
    assert!(mean.abs() <= SIGMAS * err + 1e-4 * level, "{what}: residual {mean} (+- {err}) against radiance {level}");
    assert!(level > 0.01, "{what}: the expected image is lit ({level})");
}

#[test]
fn punctual_lights_match_their_closed_forms() {
    for (name, r) in samplers(PtRender::default(), true) {
        let albedo_over_pi = 0.5 / std::f64::consts::PI;
        // Point light of intensity 10 W/sr at 1 m: L = a/pi I cos / d^2 = a/pi I / d^3.
        let (scene, points) = floor_with_punctual_light(
            json!({"type": "point", "color": [1.0, 1.0, 1.0], "intensity": 10.0}),
            json!({"translation": [0.0, 1.0, 0.0]}),
            0.2,
        );
        let expected: Vec<f64> =
            points.iter().map(|(x, z)| albedo_over_pi * 10.0 / (x * x + z * z + 1.0).powf(1.5)).collect();
        let (img, stats) = r.run(&scene);
        assert_eq!(stats.guarded, 0);
        assert_matches(&img, &expected, &format!("{name}: point light"));

        let down = [-std::f32::consts::FRAC_1_SQRT_2, 0.0, 0.0, std::f32::consts::FRAC_1_SQRT_2];
        // Directional light of 3 W/m^2 straight down (the node's -z turned to -y). Not by light
        // tracing: its subpaths start over the 100 m floor's bounding disk, of which the view is
        // 1e-6.
        if name != "light tracing" {
            let (scene, points) = floor_with_punctual_light(
                json!({"type": "directional", "color": [1.0, 1.0, 1.0], "intensity": 3.0}),
                json!({"rotation": down}),
                0.2,
            );
            let (img, _) = r.run(&scene);
            assert_matches(&img, &vec![albedo_over_pi * 3.0; points.len()], &format!("{name}: directional light"));
        }

        // Spot pointing down, cones 0.05 and 0.1 rad, seen over +-0.15 rad: inside, edge and outside.
        let (inner, outer) = (0.05f64, 0.1f64);
        let (scene, points) = floor_with_punctual_light(
            json!({"type": "spot", "color": [1.0, 1.0, 1.0], "intensity": 10.0, "spot": {"innerConeAngle": inner, "outerConeAngle": outer}}),
            json!({"translation": [0.0, 1.0, 0.0], "rotation": down}),
            2.0 * (0.075f32 / 0.5).atan() * 2.0,
        );
        let expected: Vec<f64> = points
            .iter()
            .map(|(x, z)| {
                let d2 = x * x + z * z + 1.0;
                let cos = 1.0 / d2.sqrt();
                let ramp = ((cos - outer.cos()) / (inner.cos() - outer.cos())).clamp(0.0, 1.0);
                albedo_over_pi * 10.0 * ramp * ramp * cos / d2
            })
            .collect();
        let (img, _) = r.run(&scene);
        assert_matches(&img, &expected, &format!("{name}: spot light"));
        assert!(img.pixels[0][1] == 0.0, "{name}: the image corner lies outside the spot's outer cone");
    }
}

/// The black enclosure emitting 1 (`emitting_enclosure`) and a box from `lo` to `hi` of clear
/// glass (IOR 1: no reflection, no bending) whose volume keeps half the light over
/// `half_distance` meters, seen by a camera at `eye` looking along -z.
fn enclosure_and_absorbing_box(
    lo: [f32; 3],
    hi: [f32; 3],
    half_distance: f32,
    eye: [f32; 3],
    yfov: f32,
) -> vkmlt::scene::Scene {
    let mut g = emitting_enclosure(0.0, 1.0);
    let mut clear = MaterialDesc::diffuse("absorbing glass", [1.0; 3]);
    (clear.roughness, clear.specular) = (0.0, None);
    let m = g.material(&clear);
    g.materials[m]["extensions"] = json!({
        "KHR_materials_transmission": {"transmissionFactor": 1.0},
        "KHR_materials_ior": {"ior": 1.0},
        "KHR_materials_volume": {"thicknessFactor": hi[2] - lo[2], "attenuationDistance": half_distance, "attenuationColor": [0.5, 0.5, 0.5]},
    });
    for ext in ["KHR_materials_transmission", "KHR_materials_ior", "KHR_materials_volume"] {
        g.use_extension(ext);
    }
    let volume = g.quads(&crate::common::gltf_writer::box_quads(lo, hi), Some(m));
    g.mesh_node(volume);
    g.nodes.retain(|n| n.get("camera").is_none());
    g.cameras.clear();
    let target = [eye[0], eye[1], eye[2] - 1.0];
    g.camera("along -z", eye, target, [0.0, 1.0, 0.0], yfov, Some(1.0));
    common::write_and_load(&g, "absorbing-box")
}

/// Per pixel, row by row, where its ray through the pixel's center meets the plane at distance 1
/// along the view direction (a camera looking along -z with up +y, of vertical field `yfov`).
fn pixel_ray_slopes(r: &PtRender, yfov: f32) -> Vec<(f64, f64)> {
    let t = (yfov as f64 / 2.0).tan();
    let (w, h) = (r.width, r.height);
    (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| {
            let sx = ((x as f64 + 0.5) / w as f64 * 2.0 - 1.0) * t;
            let sy = (1.0 - (y as f64 + 0.5) / h as f64 * 2.0) * t;
            (sx, sy)
        })
        .collect()
}

#[test]
fn beer_lambert_absorption_through_a_glass_slab() {
    // A 0.2 m slab that keeps half the light over 0.2 m: a ray at angle theta to the slab normal
    // keeps 0.5^(1/cos theta).
    let yfov = 0.3f32;
    let scene = enclosure_and_absorbing_box([-0.45, -0.45, -0.1], [0.45, 0.45, 0.1], 0.2, [0.0, 0.0, 0.4], yfov);
    let r = PtRender { spp: 4, ..Default::default() };
    let (img, stats) = r.run(&scene);
    assert_eq!(stats.guarded, 0);
    let expected: Vec<f64> = pixel_ray_slopes(&r, yfov)
        .into_iter()
        .map(|(sx, sy)| {
            let cos = 1.0 / (1.0 + sx * sx + sy * sy).sqrt();
            0.5f64.powf(1.0 / cos)
        })
        .collect();
    assert_matches(&img, &expected, "absorbing slab");
    let center = img.pixels[(r.height / 2 * r.width + r.width / 2) as usize][0];
    assert!((center - 0.5).abs() < 0.01, "the slab's center passes half the light: {center}");
}

/// The camera inside an absorbing volume (a clear-walled box, IOR 1) that also holds a black
/// enclosure emitting 1: a pixel reads exp(-sigma d), d the distance to the enclosure's wall
/// along its ray. The camera's first segment ends at a surface that does not refract, so only
/// the medium found for the camera at load (scene::media) can attenuate it: it read 1 before.
#[test]
fn a_camera_inside_an_absorbing_volume_sees_through_it() {
    let yfov = 1.2f32;
    let scene = enclosure_and_absorbing_box([-1.0; 3], [1.0; 3], 0.5, [0.0; 3], yfov);
    let sigma = 2.0f64.ln() / 0.5;
    for (name, r) in samplers(PtRender { spp: 4, ..Default::default() }, false) {
        let (img, stats) = r.run(&scene);
        assert_eq!(stats.guarded, 0, "{name}");
        let expected: Vec<f64> = pixel_ray_slopes(&r, yfov)
            .into_iter()
            .map(|(sx, sy)| {
                // The unit cube's wall at 0.5 along the ray's largest component.
                let d = 0.5 / sx.abs().max(sy.abs()).max(1.0) * (1.0 + sx * sx + sy * sy).sqrt();
                (-sigma * d).exp()
            })
            .collect();
        assert_matches(&img, &expected, &format!("{name}: the camera inside an absorbing volume"));
    }
}

/// Long paths (no Russian roulette, 64 segments, most inside glass) give the same image in one
/// pass of 16 samples as in 16 passes of one. Caught lavapipe ending every loop of an invocation
/// after 65535 iterations in all: whole passes per invocation lost most of their samples.
#[test]
fn long_paths_do_not_depend_on_the_pass_size() {
    let scene = glass_furnace(1.5, 0.0);
    let one = PtRender { spp: 16, per_pass: 1, rr_depth: 0, ..Default::default() }.run(&scene);
    let all = PtRender { spp: 16, per_pass: 16, rr_depth: 0, ..Default::default() }.run(&scene);
    assert!(one.1.rays >= 60 * 16 * 32 * 32, "paths were not long: {} rays", one.1.rays);
    assert_eq!(one.0, all.0);
}
