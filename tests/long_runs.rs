//! A render must survive a night: resident memory stays flat over thousands of passes of both
//! integrators and of the viewer's slices and display frames. Its own test binary, so that no
//! other test allocates in this process while it measures.
//!
//! Before the fix (kernels read their parameters from push constants and a uniform buffer),
//! Mesa 22's lavapipe compiled and leaked a copy of the path-tracing kernel at every dispatch:
//! about 0.9 MB per pass, so 2000 passes grew by about 1.7 GB.

mod common;

use vkmlt::film::ToneCurve;
use vkmlt::integrator::Integrator;
use vkmlt::mlt::MltSettings;
use vkmlt::scene_gpu::{self, FrameSettings, SceneBuffers};
use vkmlt::view::display::Display;

/// Resident memory of this process, in kB (Linux).
fn resident_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    status.lines().find(|l| l.starts_with("VmRSS:"))?.split_whitespace().nth(1)?.parse().ok()
}

/// Growth allowed between the warm-up and the end of a run, in kB: 16 MB over 2000 passes is
/// 8 kB a pass, a hundred times below the leak it guards against, and above the allocator's
/// noise (the validation layer's object tracking included) measured here: under 1 MB.
const ALLOWED_GROWTH_KB: u64 = 16 << 10;
const WARM_UP: u32 = 200;
const PASSES: u32 = 2000;

/// Runs `step` WARM_UP times, then PASSES times, and checks the growth in between.
fn assert_flat(what: &str, mut step: impl FnMut()) {
    let Some(_) = resident_kb() else {
        eprintln!("note: no /proc/self/status here; {what}: memory not measured");
        return;
    };
    for _ in 0..WARM_UP {
        step();
    }
    let before = resident_kb().unwrap();
    for _ in 0..PASSES {
        step();
    }
    let after = resident_kb().unwrap();
    let growth = after.saturating_sub(before);
    eprintln!("{what}: {before} kB -> {after} kB over {PASSES} passes");
    assert!(growth <= ALLOWED_GROWTH_KB, "{what}: resident memory grew by {growth} kB over {PASSES} passes");
}

#[test]
fn memory_stays_flat_over_thousands_of_passes() {
    let ctx = common::ctx();
    let scene = common::load(&common::repo_path("scenes/cornell-box.gltf"));
    let buffers = SceneBuffers::upload(&ctx, &scene).unwrap();
    let settings = FrameSettings { width: 16, height: 16, max_depth: 8, rr_depth: 5, seed: 1 };
    let frame = scene_gpu::gpu_frame(&scene, &buffers, &settings);
    let features = buffers.features;

    let mut pt = Integrator::path_tracer(&ctx, &buffers, &frame, &features).unwrap();
    assert_flat("pt passes", || pt.advance(1).unwrap());
    // The viewer's slices: a part of a sample at a time, then the display kernel's frame.
    let mut display = Display::new(&ctx, &pt, 16, 16).unwrap();
    assert_flat("pt slices and display frames", || {
        pt.advance_paths(100).unwrap();
        ctx.run("display", |rec| display.record(rec, &pt, 0.0, ToneCurve::Linear)).unwrap();
    });

    let mlt_settings = MltSettings { chains: 256, bootstrap: 1 << 16, ..Default::default() };
    let mut mlt = Integrator::metropolis(&ctx, &buffers, &frame, &features, &mlt_settings).unwrap();
    assert_flat("mlt iterations", || mlt.advance(1).unwrap());
    assert_flat("mlt slices", || mlt.advance_paths(100).unwrap());
    assert!(pt.image().unwrap().is_finite() && mlt.image().unwrap().is_finite());
    common::assert_no_validation_errors();
}
