//! Motion blur: a moving emitter seen directly averages its footprint over the shutter (LINEAR,
//! STEP, and a moving camera), so does a moving instance that hides one, a constant animation
//! changes no bit of a render, and chains over a pulse in time sample it (the seed lecture's 1D
//! view of time).

use crate::common::{
    self,
    gltf_writer::{GltfWriter, MaterialDesc},
    PtRender,
};
use serde_json::json;
use vkmlt::mlt::{Mlt, MltSettings};
use vkmlt::pt::PixelSampler;
use vkmlt::scene::features::Features;
use vkmlt::scene::{self, LoadOptions, Scene};
use vkmlt::scene_gpu::{self, FrameSettings, SceneBuffers};

/// The image: wide and short, so that every column sees the same moving strip.
const WIDTH: u32 = 32;
const HEIGHT: u32 = 4;
/// Vertical field of view of the camera, radians.
const YFOV: f32 = 0.5;
/// Half the width of the emitting strip, meters, at depth 1 in front of the camera.
const HALF_STRIP: f32 = 0.4;

/// How the strip moves over the shutter [0, 1] s.
#[derive(Clone, Copy, Debug)]
enum Move {
    /// Its center slides from x = -1 to x = 1 (LINEAR).
    Slide,
    /// Its center is at x = -1 until 0.25 s, then at x = 0.5 (STEP).
    Jump,
    /// The strip stays at x = 0 and the camera slides from x = 1 to x = -1: as Slide, seen
    /// from the camera.
    CameraSlide,
}

impl Move {
    /// The strip's center relative to the camera at time t (seconds, in [0, 1]).
    fn center(self, t: f64) -> f64 {
        match self {
            Move::Slide | Move::CameraSlide => -1.0 + 2.0 * t,
            Move::Jump if t < 0.25 => -1.0,
            Move::Jump => 0.5,
        }
    }
}

/// A strip of radiance 1, 2 m tall (beyond the view) at z = -1, and a camera at the origin
/// looking along -z, moved as `m` says.
fn strip_scene(m: Move) -> GltfWriter {
    strip_scene_of(m, false)
}

/// As `strip_scene`; with `occluder`, the strip is black in front of a wall of radiance 1 at
/// z = -2, and a second node far above the view draws its mesh too: an instanced mesh, moving.
fn strip_scene_of(m: Move, occluder: bool) -> GltfWriter {
    let mut g = GltfWriter::default();
    let lamp = g.material(&MaterialDesc::diffuse("strip", [0.0; 3]).emitting([1.0; 3]));
    let h = HALF_STRIP;
    let strip_material = if occluder { g.material(&MaterialDesc::diffuse("black", [0.0; 3])) } else { lamp };
    let mesh = g.quads(&[[[-h, -1.0, -1.0], [h, -1.0, -1.0], [h, 1.0, -1.0], [-h, 1.0, -1.0]]], Some(strip_material));
    let strip = g.node(json!({"mesh": mesh}));
    let camera = g.camera("cam", [0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0], YFOV, None);
    let rig = g.node(json!({"children": [camera]}));
    g.roots = Some(vec![strip, rig]);
    if occluder {
        let wall =
            g.quads(&[[[-20.0, -5.0, -2.0], [20.0, -5.0, -2.0], [20.0, 5.0, -2.0], [-20.0, 5.0, -2.0]]], Some(lamp));
        let wall = g.mesh_node(wall);
        let spare = g.node(json!({"mesh": mesh, "translation": [0.0, 10.0, 0.0]}));
        g.roots = Some(vec![strip, rig, wall, spare]);
    }
    match m {
        Move::Slide => {
            g.animation("move", &[(strip, "translation", "LINEAR", &[0.0, 1.0], &[-1.0, 0.0, 0.0, 1.0, 0.0, 0.0])])
        }
        Move::Jump => {
            g.animation("move", &[(strip, "translation", "STEP", &[0.0, 0.25], &[-1.0, 0.0, 0.0, 0.5, 0.0, 0.0])])
        }
        Move::CameraSlide => {
            g.animation("move", &[(rig, "translation", "LINEAR", &[0.0, 1.0], &[1.0, 0.0, 0.0, -1.0, 0.0, 0.0])])
        }
    };
    g
}

fn load(g: &GltfWriter, tag: &str, shutter: (f32, f32)) -> Scene {
    let path = common::temp_dir(tag).join("scene.gltf");
    g.write_gltf(&path);
    scene::load(&path, &LoadOptions { shutter: Some(shutter), ..Default::default() }).unwrap()
}

/// The share of pixel column i that the strip covers, averaged over the shutter: its footprint's
/// overlap with the column is piecewise linear in time, so a fine midpoint rule is exact to ~1e-8.
fn expected_column(m: Move, i: u32) -> f64 {
    let half_w = (0.5 * YFOV as f64).tan() * WIDTH as f64 / HEIGHT as f64;
    // World x at depth 1 to film x in [0, 1].
    let film = |x: f64| 0.5 * (x / half_w + 1.0);
    let (a, b) = (i as f64 / WIDTH as f64, (i + 1) as f64 / WIDTH as f64);
    let steps = 1 << 14;
    let covered: f64 = (0..steps)
        .map(|k| {
            let c = m.center((k as f64 + 0.5) / steps as f64);
            let (lo, hi) = (film(c - HALF_STRIP as f64), film(c + HALF_STRIP as f64));
            (hi.min(b) - lo.max(a)).max(0.0)
        })
        .sum();
    covered / steps as f64 / (b - a)
}

/// Renders `scene` with each per-pixel sampler at max depth 1 and checks every pixel column's
/// mean against `expected(i)`, the share of column i's samples that see radiance 1 (the others
/// see 0).
fn assert_columns(scene: &Scene, spp: u32, expected: impl Fn(u32) -> f64, what: &str) {
    for sampler in [PixelSampler::Path, PixelSampler::Bidirectional] {
        let r = PtRender { width: WIDTH, height: HEIGHT, spp, max_depth: 1, sampler, ..Default::default() };
        let (img, _) = r.run(scene);
        for i in 0..WIDTH {
            let p = expected(i);
            let column: f64 =
                (0..HEIGHT).map(|j| img.pixels[(j * WIDTH + i) as usize][0] as f64).sum::<f64>() / HEIGHT as f64;
            // Each sample sees radiance 1 or 0: the column's mean of n samples has standard
            // error sqrt(p (1 - p) / n); 5 of them, plus f32 sums' rounding.
            let n = (spp * HEIGHT) as f64;
            let tolerance = 5.0 * (p * (1.0 - p) / n).sqrt() + 1e-5;
            assert!(
                (column - p).abs() <= tolerance,
                "{what} {sampler:?}: column {i} reads {column:.4}, expected {p:.4} (+- {tolerance:.4})"
            );
        }
    }
}

#[test]
fn a_moving_strip_averages_its_footprint_over_the_shutter() {
    for m in [Move::Slide, Move::Jump, Move::CameraSlide] {
        let scene = load(&strip_scene(m), "strip", (0.0, 1.0));
        assert!(scene.motion.is_some(), "{m:?}: the scene moves");
        assert_columns(&scene, 256, |i| expected_column(m, i), &format!("{m:?}, the strip's time average"));
    }
}

#[test]
fn a_moving_instance_hides_its_footprint_over_the_shutter() {
    for m in [Move::Slide, Move::Jump] {
        let scene = load(&strip_scene_of(m, true), "occluder", (0.0, 1.0));
        let motion = scene.motion.as_ref().expect("the scene moves");
        assert_eq!(scene.instancing.instances.len(), 2, "{m:?}: the strip's mesh is instanced");
        assert!(motion.instance_moves(0) && !motion.instance_moves(1), "{m:?}: the first instance moves");
        let what = format!("{m:?}, the wall's unhidden share");
        assert_columns(&scene, 128, |i| 1.0 - expected_column(m, i), &what);
    }
}

#[test]
fn a_constant_animation_renders_bit_identically_to_the_static_scene() {
    let mut g = strip_scene(Move::Slide);
    g.animations.clear();
    let still = load(&g, "static-strip", (0.0, 1.0));
    let strip = 0;
    g.animation("still", &[(strip, "translation", "LINEAR", &[0.0, 0.5, 1.0], &[0.0; 9])]);
    let constant = load(&g, "constant-strip", (0.0, 1.0));
    assert!(constant.motion.is_none(), "constant channels move nothing");
    let r = PtRender { width: WIDTH, height: HEIGHT, spp: 4, max_depth: 2, ..Default::default() };
    let (a, _) = r.run(&still);
    let (b, _) = r.run(&constant);
    let bits = |img: &vkmlt::film::Image| img.pixels.iter().flat_map(|p| p.map(f32::to_bits)).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn a_moving_point_light_lights_the_floor_with_its_time_average() {
    // A point light of 10 W/sr at 1 m above the floor slides from x = -0.3 to 0.3 m over the
    // shutter: L = a/pi I h / d^3 averaged over its positions (a 256-point midpoint rule of a
    // smooth integrand, exact to far below the noise).
    let slide = [-0.3, 1.0, 0.0, 0.3, 1.0, 0.0];
    let (scene, points) = crate::analytic::floor_with_moving_light(
        json!({"type": "point", "color": [1.0, 1.0, 1.0], "intensity": 10.0}),
        json!({"translation": [-0.3, 1.0, 0.0]}),
        0.2,
        Some(slide),
    );
    assert!(scene.motion.is_some());
    let albedo_over_pi = 0.5 / std::f64::consts::PI;
    let steps = 256;
    let expected: Vec<f64> = points
        .iter()
        .map(|(x, z)| {
            (0..steps)
                .map(|k| {
                    let lx = -0.3 + 0.6 * (k as f64 + 0.5) / steps as f64;
                    albedo_over_pi * 10.0 / ((x - lx).powi(2) + z * z + 1.0).powf(1.5)
                })
                .sum::<f64>()
                / steps as f64
        })
        .collect();
    for (name, r) in crate::analytic::samplers(PtRender::default(), true) {
        let (img, stats) = r.run(&scene);
        assert_eq!(stats.guarded, 0);
        crate::analytic::assert_matches(&img, &expected, &format!("{name}: a moving point light"));
    }
}

/// Bins of the time histogram (the film is TIME_BINS x 1 pixels; film x shows the time).
const TIME_BINS: u32 = 64;

/// Integral of the TARGET_TIME_1D pulse (shaders/shared/mlt.wgsl `time_pulse`: 0.02 everywhere,
/// 1.02 on [0.39, 0.41)) over [a, b].
fn pulse_integral(a: f64, b: f64) -> f64 {
    0.02 * (b - a) + (b.min(0.41) - a.max(0.39)).max(0.0)
}

/// The chi-square quantile at significance 0.001 for 63 degrees of freedom (Wilson-Hilferty,
/// within 0.1 of the exact value): a correct sampler exceeds it once in a thousand runs.
const CHI2_63_P001: f64 = 103.4;

fn time_chains(time_mutation_size: Option<(f32, f32)>, seed: u32) -> Mlt {
    let ctx = common::ctx();
    let scene = crate::metropolis::dummy_scene();
    let buffers = SceneBuffers::upload(&ctx, &scene).unwrap();
    let settings = FrameSettings { width: TIME_BINS, height: 1, max_depth: 1, rr_depth: 0, seed };
    let frame = scene_gpu::gpu_frame(&scene, &buffers, &settings);
    let settings = MltSettings {
        chains: 16384,
        bootstrap: 1 << 16,
        large_step: 0.1,
        time_mutation_size,
        kernel_constants: vec![("TARGET_TIME_1D", 1.0)],
        ..Default::default()
    };
    // A kernel with the time dimension (motion on); the target never traces the scene.
    let features = Features { motion: true, ..buffers.features };
    Mlt::new(&ctx, &buffers, &frame, &features, &settings).unwrap()
}

#[test]
fn chains_over_a_pulse_in_time_sample_it() {
    let total = pulse_integral(0.0, 1.0);
    let bin = |i: usize| pulse_integral(i as f64 / TIME_BINS as f64, (i + 1) as f64 / TIME_BINS as f64);
    // With the exponential time mutation, and with small steps that keep the time.
    for (what, size) in [("time mutation", Some((1.0 / 1024.0, 1.0 / 16.0))), ("time kept by small steps", None)] {
        // The chains' states after 64 iterations against the density f / total (the smallest
        // expected count, a floor bin, is 16384 x 0.02 / 64 / 0.04 = 128).
        let mut mlt = time_chains(size, 1);
        mlt.iterate(64).unwrap();
        let records = mlt.chain_records().unwrap();
        let mut counts = vec![0f64; TIME_BINS as usize];
        for r in &records {
            counts[((r.film_x * TIME_BINS as f32) as usize).min(TIME_BINS as usize - 1)] += 1.0;
        }
        let n = records.len() as f64;
        let chi2: f64 = (0..TIME_BINS as usize)
            .map(|i| {
                let expected = n * bin(i) / total;
                (counts[i] - expected).powi(2) / expected
            })
            .sum();
        assert!(chi2 < CHI2_63_P001, "{what}: chain states, chi-square {chi2:.1} >= {CHI2_63_P001}");

        // The splats: each bin's value estimates TIME_BINS x the integral of f over the bin;
        // 8 seeds give its mean and standard error; 5 of them (a correct sampler fails one of
        // the 64 bins with probability ~4e-5).
        let images: Vec<_> = (0..8)
            .map(|s| {
                let mut m = time_chains(size, 100 + s);
                m.iterate(32).unwrap();
                m.image().unwrap()
            })
            .collect();
        for i in 0..TIME_BINS as usize {
            let expected = TIME_BINS as f64 * bin(i);
            let (mean, err) = common::mean_and_error(images.iter().map(|img| img.pixels[i][0] as f64));
            assert!(
                (mean - expected).abs() <= 5.0 * err + 1e-6,
                "{what}: bin {i} splats {mean:.5} +- {err:.5}, expected {expected:.5}"
            );
        }
    }
    common::assert_no_validation_errors();
}
