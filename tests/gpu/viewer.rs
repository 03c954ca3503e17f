//! What the viewer runs, without a window: renders advanced in slices equal renders advanced in
//! whole steps, the display kernel writes what the CPU tone curve gives, one-pixel read-back
//! equals the image, a restart switches integrator and settings, and Metropolis without light
//! stops after its black step.

use crate::common;
use std::sync::Arc;
use vkmlt::film::{srgb_encode, Image, ToneCurve};
use vkmlt::integrator::Integrator;
use vkmlt::mlt::MltSettings;
use vkmlt::scene_gpu::{self, FrameSettings, SceneBuffers};
use vkmlt::view::display::Display;
use vkmlt::view::progressive::Progressive;
use vkmlt::view::state::{IntegratorKind, RenderSettings};

const W: u32 = 24;
const H: u32 = 20;

fn cornell() -> (Arc<SceneBuffers>, vkmlt::layout::GpuFrame) {
    let scene = common::load(&common::repo_path("scenes/cornell-box.gltf"));
    let buffers = SceneBuffers::upload(&common::ctx(), &scene).unwrap();
    let settings = FrameSettings { width: W, height: H, max_depth: 16, rr_depth: 5, seed: 3 };
    let frame = scene_gpu::gpu_frame(&scene, &buffers, &settings);
    (buffers, frame)
}

/// A restart after every iteration: an image inside a step counts the epoch's bootstrap film by
/// the fraction of the epoch done.
fn mlt_settings() -> MltSettings {
    MltSettings { chains: 300, bootstrap: 4096, restart_iterations: 1, ..Default::default() }
}

fn integrator(kind: IntegratorKind) -> Integrator {
    let ctx = common::ctx();
    let (buffers, frame) = cornell();
    match kind {
        IntegratorKind::Pt => Integrator::path_tracer(&ctx, &buffers, &frame, &buffers.features).unwrap(),
        IntegratorKind::Bdpt => Integrator::bidirectional(&ctx, &buffers, &frame, &buffers.features).unwrap(),
        IntegratorKind::Mlt => {
            Integrator::metropolis(&ctx, &buffers, &frame, &buffers.features, &mlt_settings()).unwrap()
        }
    }
}

#[test]
fn slices_render_the_same_image_as_whole_steps() {
    for kind in IntegratorKind::ALL {
        let mut whole = integrator(kind);
        whole.advance(3).unwrap();
        let paths = 3 * whole.paths_per_step((W * H) as u64);
        let mut sliced = integrator(kind);
        // Uneven slices, some inside a step and some across steps.
        let mut done = 0;
        for size in [1u64, 37, 200, 1000, 5, 77].iter().cycle() {
            let n = (*size).min(paths - done);
            sliced.advance_paths(n).unwrap();
            done += n;
            if done == paths {
                break;
            }
        }
        assert_eq!(sliced.steps(), 3, "{kind:?}");
        assert_eq!(sliced.image().unwrap(), whole.image().unwrap(), "{kind:?}: the split changed the image");
    }
    common::assert_no_validation_errors();
}

#[test]
fn an_image_inside_a_step_is_normalized_per_pixel() {
    // Path tracer: pixels of the sample in progress have one sample more than the others.
    let mut pt = integrator(IntegratorKind::Pt);
    pt.advance(2).unwrap();
    pt.advance_paths(100).unwrap();
    assert!((pt.progress() - (2.0 + 100.0 / (W * H) as f64)).abs() < 1e-9);
    let mut reference = integrator(IntegratorKind::Pt);
    reference.advance(3).unwrap();
    let (a, b) = (pt.image().unwrap(), reference.image().unwrap());
    // The first 100 pixels have samples 0..3 in both; the rest only 0..2, so they differ.
    assert_eq!(a.pixels[..100], b.pixels[..100]);
    assert_ne!(a.pixels[100..], b.pixels[100..]);
}

#[test]
fn one_pixel_read_back_equals_the_image() {
    for kind in IntegratorKind::ALL {
        let mut i = integrator(kind);
        i.advance(2).unwrap();
        i.advance_paths(50).unwrap();
        let image = i.image().unwrap();
        for p in [0, 51, W * H / 2 + 3, W * H - 1] {
            let got = i.pixel(p).unwrap();
            let want = image.pixels[p as usize];
            for c in 0..3 {
                assert!((got[c] - want[c]).abs() <= 1e-6 * want[c].abs(), "{kind:?} pixel {p}: {got:?} vs {want:?}");
            }
        }
    }
}

/// What the display kernel should store for `image` (RGBA8, sRGB-encoded, opaque).
fn expected_display(image: &Image, exposure: f32, curve: ToneCurve) -> Vec<u8> {
    let scale = exposure.exp2();
    image
        .pixels
        .iter()
        .flat_map(|p| {
            let byte = |v: f32| (srgb_encode(curve.apply(v * scale)) * 255.0).round() as u8;
            [byte(p[0]), byte(p[1]), byte(p[2]), 255]
        })
        .collect()
}

#[test]
fn the_display_kernel_tonemaps_like_the_png_writer() {
    let ctx = common::ctx();
    for kind in IntegratorKind::ALL {
        let mut i = integrator(kind);
        i.advance(2).unwrap();
        i.advance_paths(70).unwrap();
        let image = i.image().unwrap();
        let mut display = Display::new(&ctx, &i, W, H).unwrap();
        for (exposure, curve) in [(0.0, ToneCurve::Linear), (2.5, ToneCurve::Filmic), (-1.0, ToneCurve::Linear)] {
            ctx.run("display", |rec| display.record(rec, &i, exposure, curve)).unwrap();
            let got = display.image.download().unwrap();
            let want = expected_display(&image, exposure, curve);
            // One 8-bit step: the GPU's pow and the division by the sample count round differently.
            let worst = got.iter().zip(&want).map(|(a, b)| a.abs_diff(*b)).max().unwrap();
            assert!(worst <= 1, "{kind:?} {curve:?} exposure {exposure}: off by {worst}");
            // Not a blank image either.
            assert!(got.chunks(4).any(|p| p[0] > 10), "{kind:?}: the display is black");
        }
    }
    common::assert_no_validation_errors();
}

#[test]
fn a_restart_switches_integrator_and_settings() {
    let ctx = common::ctx();
    let (buffers, frame) = cornell();
    let start = RenderSettings { integrator: IntegratorKind::Pt, chains: 300, large_step: 0.3, max_depth: 16 };
    let mut p = Progressive::new(&ctx, &buffers, &frame, buffers.features, mlt_settings(), start).unwrap();
    p.slice(0.01).unwrap();
    p.slice(0.01).unwrap();
    assert!(p.paths_per_second > 0.0 && p.readouts().per_pixel > 0.0);
    assert!(p.readouts().acceptance.is_none());
    let next = RenderSettings { integrator: IntegratorKind::Mlt, chains: 256, large_step: 0.5, max_depth: 4 };
    p.restart(next).unwrap();
    // The bootstrap (4096 paths) runs in slices; the path tracer stays meanwhile.
    assert!(p.starting().is_some() && p.settings == start);
    let mut slices = 0;
    while p.starting().is_some() {
        p.slice(0.01).unwrap();
        slices += 1;
    }
    assert!(slices > 1, "the bootstrap ran in one slice");
    assert_eq!((p.generation, p.settings), (1, next));
    assert_eq!(p.readouts().per_pixel, 0.0);
    let m = p.integrator.as_metropolis().expect("Metropolis after the restart");
    assert_eq!(m.chain_count, 256);
    p.slice(0.01).unwrap();
    let r = p.readouts();
    assert!(r.per_pixel > 0.0 && r.acceptance.is_some() && r.b.is_some_and(|(b, _)| b > 0.0));
    // A restart that cannot be done keeps the render that runs.
    let bad = RenderSettings { large_step: 1.5, ..next };
    assert!(p.restart(bad).is_err());
    assert_eq!((p.generation, p.settings), (1, next));
    common::assert_no_validation_errors();
}

#[test]
fn a_metropolis_start_bootstraps_in_slices_behind_a_black_image() {
    let ctx = common::ctx();
    let (buffers, frame) = cornell();
    let want = RenderSettings { integrator: IntegratorKind::Mlt, chains: 300, large_step: 0.3, max_depth: 16 };
    let mut p = Progressive::new(&ctx, &buffers, &frame, buffers.features, mlt_settings(), want).unwrap();
    assert!(p.starting().is_some() && p.settings.integrator == IntegratorKind::Pt);
    assert!(p.integrator.image().unwrap().pixels.iter().all(|px| *px == [0.0; 3]));
    while p.starting().is_some() {
        p.slice(0.01).unwrap();
    }
    assert_eq!((p.generation, p.settings), (1, want));
    assert!(p.integrator.as_metropolis().is_some());
    common::assert_no_validation_errors();
}

#[test]
fn metropolis_without_light_stops_after_its_black_step() {
    // caustic-sphere's light is not seen from the camera, so paths of one segment carry nothing:
    // the bootstrap finds b = 0 and the chains have nothing to sample. The viewer shows the
    // black image without counting mutations that trace nothing.
    let ctx = common::ctx();
    let scene = common::load(&common::repo_path("scenes/caustic-sphere.gltf"));
    let buffers = SceneBuffers::upload(&ctx, &scene).unwrap();
    let settings = FrameSettings { width: W, height: H, max_depth: 1, rr_depth: 5, seed: 3 };
    let frame = scene_gpu::gpu_frame(&scene, &buffers, &settings);
    let want = RenderSettings { integrator: IntegratorKind::Mlt, chains: 300, large_step: 0.3, max_depth: 1 };
    let mut p = Progressive::new(&ctx, &buffers, &frame, buffers.features, mlt_settings(), want).unwrap();
    while p.starting().is_some() {
        p.slice(0.01).unwrap();
    }
    p.slice(0.01).unwrap();
    let first = p.readouts();
    assert!(first.b == Some((0.0, 0.0)) && first.per_pixel > 0.0, "b {:?}, {} per pixel", first.b, first.per_pixel);
    for _ in 0..5 {
        p.slice(0.01).unwrap();
    }
    let r = p.readouts();
    assert_eq!((r.per_pixel, r.rate), (first.per_pixel, 0.0), "slices went on counting mutations");
    assert!(p.integrator.image().unwrap().pixels.iter().all(|px| *px == [0.0; 3]));
    common::assert_no_validation_errors();
}
