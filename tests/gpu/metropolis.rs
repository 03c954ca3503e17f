//! The Metropolis machinery on the GPU: the seed lecture's 1D example, start-up bias, agreement
//! with the path tracer, determinism and bad settings. All through the render kernels; the 1D
//! tests swap the path sampler for f(x) = (x - 0.5)^2 with the TARGET_1D override.

use crate::common::{self, PtRender};
use glam::Vec3;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;
use vkmlt::film::Image;
use vkmlt::layout::GpuChain;
use vkmlt::mlt::{settings, Mlt, MltSampler, MltSettings, MltStart};
use vkmlt::scene::{Scene, Triangle};
use vkmlt::scene_gpu::{self, FrameSettings, SceneBuffers};

/// Histogram bins of the 1D tests (the film is BINS x 1 pixels).
const BINS: u32 = 16;

/// A one-triangle scene: the 1D kernels bind a scene they never trace.
pub fn dummy_scene() -> Scene {
    common::scene_of(vec![Triangle { p: [Vec3::ZERO, Vec3::X, Vec3::Y], n: [Vec3::Z; 3], material: 0 }])
}

struct OneD {
    large_step: f32,
    /// The lecture's mutation 2 (x + 0.1 (xi - 0.5)) as the small step, instead of Kelemen's.
    uniform_small: bool,
    chains: u32,
    bootstrap: u32,
}

impl OneD {
    fn start(&self, seed: u32) -> Mlt {
        let ctx = common::ctx();
        let scene = dummy_scene();
        let buffers = SceneBuffers::upload(&ctx, &scene).unwrap();
        let frame = scene_gpu::gpu_frame(
            &scene,
            &buffers,
            &FrameSettings { width: BINS, height: 1, max_depth: 1, rr_depth: 0, seed },
        );
        let width = 0.1 * BINS as f32; // the lecture's mutation 2 spans 0.1 of [0,1], in pixels
        let settings = MltSettings {
            chains: self.chains,
            bootstrap: self.bootstrap,
            large_step: self.large_step,
            film_step_pixels: if self.uniform_small {
                (width, width)
            } else {
                (BINS as f32 / 1024.0, BINS as f32 / 64.0)
            },
            kernel_constants: vec![
                ("TARGET_1D", 1.0),
                ("SMALL_STEP_UNIFORM", if self.uniform_small { 1.0 } else { 0.0 }),
            ],
            ..Default::default()
        };
        Mlt::new(&ctx, &buffers, &frame, &buffers.features, &settings).unwrap()
    }
}

/// Integral of (x - 0.5)^2 over [a, b].
fn integral(a: f64, b: f64) -> f64 {
    ((b - 0.5).powi(3) - (a - 0.5).powi(3)) / 3.0
}

/// Chi-square of the chains' current states against the density 12 (x - 0.5)^2 in BINS bins.
fn chi_square(records: &[GpuChain]) -> f64 {
    let mut counts = [0f64; BINS as usize];
    for r in records {
        counts[((r.film_x * BINS as f32) as usize).min(BINS as usize - 1)] += 1.0;
    }
    let n = records.len() as f64;
    (0..BINS as usize)
        .map(|i| {
            let expected = n * 12.0 * integral(i as f64 / BINS as f64, (i + 1) as f64 / BINS as f64);
            (counts[i] - expected).powi(2) / expected
        })
        .sum()
}

/// The chi-square quantile at significance 0.001 for BINS - 1 = 15 degrees of freedom: a correct
/// sampler exceeds it once in a thousand runs.
const CHI2_15_P001: f64 = 37.70;

fn check_1d(config: OneD, what: &str) {
    // The states: 16384 chains after 64 iterations, one state each (the smallest expected bin
    // count is 16384 * 12 * integral over [7/16, 1/2] = 16, enough for the chi-square test).
    let mut mlt = config.start(1);
    mlt.iterate(64).unwrap();
    let chi2 = chi_square(&mlt.chain_records().unwrap());
    assert!(chi2 < CHI2_15_P001, "{what}: chain states, chi-square {chi2:.1} >= {CHI2_15_P001}");
    common::assert_no_validation_errors();

    // The expected-value splats: each bin's image value estimates 16 x the integral of f over
    // the bin; 8 seeds give its mean and standard error.
    let seeds = 8;
    let images: Vec<Image> = (0..seeds)
        .map(|s| {
            let mut m = config.start(100 + s);
            m.iterate(32).unwrap();
            m.image().unwrap()
        })
        .collect();
    for i in 0..BINS as usize {
        let expected = BINS as f64 * integral(i as f64 / BINS as f64, (i + 1) as f64 / BINS as f64);
        let (mean, err) = common::mean_and_error(images.iter().map(|img| img.pixels[i][0] as f64));
        // 5 standard errors (16 bins: a correct sampler fails with probability ~1e-5), plus the
        // fixed-point film's rounding (2^-24 per splat, far below).
        assert!(
            (mean - expected).abs() <= 5.0 * err + 1e-6,
            "{what}: bin {i} splats {mean:.5} +- {err:.5}, expected {expected:.5}"
        );
    }
}

#[test]
fn lecture_1d_example_with_uniform_mutations_only() {
    check_1d(OneD { large_step: 1.0, uniform_small: true, chains: 16384, bootstrap: 1 << 16 }, "mutation 1 only");
}

#[test]
fn lecture_1d_example_with_the_10_90_mix() {
    check_1d(
        OneD { large_step: 0.1, uniform_small: true, chains: 16384, bootstrap: 1 << 16 },
        "10% mutation 1, 90% mutation 2",
    );
}

#[test]
fn lecture_1d_example_with_kelemen_small_steps() {
    check_1d(OneD { large_step: 0.3, uniform_small: false, chains: 16384, bootstrap: 1 << 16 }, "Kelemen mutations");
}

/// The chain lengths of the start-up bias test.
const BIAS_LENGTHS: [u32; 3] = [1, 2, 10];

/// The estimates of the integral of f over [0, 1/4] (the sum of the first BINS/4 bins over BINS)
/// after each of BIAS_LENGTHS iterations of one run: the image is the mean over the iterations
/// so far, so its value after n iterations is a run of length n's.
fn quarter_estimates(mlt: &mut Mlt) -> Vec<f64> {
    let mut done = 0;
    BIAS_LENGTHS
        .iter()
        .map(|&length| {
            mlt.iterate(length - done).unwrap();
            done = length;
            let img = mlt.image().unwrap();
            (0..BINS as usize / 4).map(|i| img.pixels[i][0] as f64).sum::<f64>() / BINS as f64
        })
        .collect()
}

#[test]
fn resampled_starts_remove_startup_bias_and_a_fixed_start_does_not() {
    let truth = integral(0.0, 0.25);
    let config = OneD { large_step: 0.1, uniform_small: true, chains: 512, bootstrap: 4096 };
    let seeds = 48;
    let resampled: Vec<Vec<f64>> = (0..seeds).map(|s| quarter_estimates(&mut config.start(s))).collect();
    // Every chain at x = 0.1 (inside the quarter), the same b: the splats stay near the start.
    let fixed: Vec<Vec<f64>> = (0..seeds)
        .map(|s| {
            let mut mlt = config.start(s);
            let x0 = 0.1f32;
            let f = (x0 - 0.5) * (x0 - 0.5);
            let n = config.chains as usize;
            // A chain of the one path length the 1D target's bootstrap has (max depth 1).
            let dims = mlt.state_dims as usize;
            let record = GpuChain {
                film_x: x0,
                film_y: 0.5,
                lum: f,
                f: [f, f, f, 0.0],
                segments: 1,
                stored_dims: dims as u32,
                ..Default::default()
            };
            let samples: Vec<f32> = [vec![x0; n], vec![0.5; n * (dims - 1)]].concat();
            mlt.set_chains(&vec![record; n], &samples).unwrap();
            quarter_estimates(&mut mlt)
        })
        .collect();
    // The lengths of one seed share its run, but each length's estimates are over independent
    // seeds, so each check below is as if its runs were separate.
    for (l, length) in BIAS_LENGTHS.iter().enumerate() {
        let (mean, err) = common::mean_and_error(resampled.iter().map(|e| e[l]));
        // Three lengths: 4 standard errors keeps a false failure below 2e-4.
        assert!(
            (mean - truth).abs() <= 4.0 * err,
            "length {length}, resampled starts: {mean:.5} +- {err:.5}, truth {truth:.5}"
        );
        let (fixed_mean, fixed_err) = common::mean_and_error(fixed.iter().map(|e| e[l]));
        assert!(
            (fixed_mean - truth).abs() > 10.0 * fixed_err.max(err),
            "length {length}: a fixed start should be visibly biased: {fixed_mean:.5} +- {fixed_err:.5}, truth {truth:.5}"
        );
        eprintln!("length {length}: resampled {mean:.5} +- {err:.5}, fixed start {fixed_mean:.5} +- {fixed_err:.5}, truth {truth:.5}");
    }
}

fn mlt_render(
    scene: &Scene,
    width: u32,
    height: u32,
    mutations_per_pixel: u32,
    seed: u32,
    settings: MltSettings,
) -> (Image, Mlt) {
    mlt_render_to_depth(scene, (width, height, scene_gpu::DEFAULT_MAX_DEPTH), mutations_per_pixel, seed, settings)
}

/// `mlt_render` of paths of at most `max_depth` segments.
fn mlt_render_to_depth(
    scene: &Scene,
    (width, height, max_depth): (u32, u32, u32),
    mutations_per_pixel: u32,
    seed: u32,
    settings: MltSettings,
) -> (Image, Mlt) {
    let ctx = common::ctx();
    let buffers = SceneBuffers::upload(&ctx, scene).unwrap();
    let fs = FrameSettings { width, height, max_depth, rr_depth: scene_gpu::DEFAULT_RR_DEPTH, seed };
    let frame = scene_gpu::gpu_frame(scene, &buffers, &fs);
    let mut mlt = Mlt::new(&ctx, &buffers, &frame, &buffers.features, &settings).unwrap();
    let iterations = (mutations_per_pixel as u64 * (width * height) as u64).div_ceil(settings.chains as u64) as u32;
    mlt.iterate(iterations).unwrap();
    let img = mlt.image().unwrap();
    common::assert_no_validation_errors();
    (img, mlt)
}

/// Luminance means of the image's blocks of `side` x `side` pixels.
fn block_means(img: &Image, side: u32) -> Vec<f64> {
    let (bw, bh) = (img.width / side, img.height / side);
    (0..bw * bh)
        .map(|b| {
            let (bx, by) = (b % bw * side, b / bw * side);
            let sum: f64 = (0..side * side)
                .map(|i| vkmlt::film::luminance(img.pixels[((by + i / side) * img.width + bx + i % side) as usize]))
                .sum();
            sum / (side * side) as f64
        })
        .collect()
}

/// Per block of `side` x `side` pixels: the mean over `renders` (independent seeds) against
/// the mean of `references` (independent seeds), as z = (mean - reference) / sqrt(se^2 +
/// se_ref^2) with both standard errors from the seeds' spread. Returns the mean of z^2 over the
/// blocks (near 1, a little above for few seeds, where they agree) and the largest |z|.
fn block_agreement(renders: &[Image], references: &[Image], side: u32) -> (f64, f64) {
    let blocks: Vec<Vec<f64>> = renders.iter().map(|r| block_means(r, side)).collect();
    let reference_blocks: Vec<Vec<f64>> = references.iter().map(|r| block_means(r, side)).collect();
    let mut z2 = Vec::new();
    for i in 0..blocks[0].len() {
        let (mean, err) = common::mean_and_error(blocks.iter().map(|b| b[i]));
        let (reference, ref_err) = common::mean_and_error(reference_blocks.iter().map(|b| b[i]));
        let se2 = err * err + ref_err * ref_err;
        if se2 > 0.0 {
            z2.push((mean - reference).powi(2) / se2);
        }
    }
    let mean_z2 = z2.iter().sum::<f64>() / z2.len().max(1) as f64;
    (mean_z2, z2.iter().cloned().fold(0.0, f64::max).sqrt())
}

/// The bounds on `block_agreement`'s figures for 8 renders against 4 or 8 references: z is then
/// near Student's t with 7 to 14 degrees of freedom, E[z^2] 1.2 to 1.4 and the standard deviation
/// of the mean of 16 or more such z^2 at most 0.8, so 6 is 6 of them above; |t_7| > 8 has
/// probability 1e-4 per block. A bias of 2.5 standard errors per block (a wrong weight, a lost
/// strategy) lands above 6. The seeds are fixed: a render that passes keeps passing until the
/// code changes.
fn assert_blocks_agree(mean_z2: f64, max_z: f64, what: &str) {
    assert!(mean_z2 < 6.0 && max_z < 8.0, "{what}: per block mean z^2 {mean_z2:.2}, max |z| {max_z:.2}");
}

#[test]
fn metropolis_agrees_with_the_path_tracer_per_block_on_the_cornell_box() {
    let scene = common::load(&common::repo_path("scenes/cornell-box.gltf"));
    let (w, h) = (32, 32);
    let pt = |seed| PtRender { width: w, height: h, spp: 512, per_pass: 64, seed, ..Default::default() }.run(&scene).0;
    let references: Vec<Image> = (1..5).map(pt).collect();
    let (r, ref_err) = common::mean_and_error(references.iter().map(|i| i.mean_luminance()));
    for sampler in [MltSampler::Bdpt, MltSampler::Path] {
        // 32 bootstrap paths per pixel (see CHECK_BOOTSTRAP: enough on the Cornell box).
        let settings = || MltSettings { chains: 4096, bootstrap: 1 << 15, sampler, ..Default::default() };
        let renders: Vec<(Image, Mlt)> =
            (0..8).map(|seed| mlt_render(&scene, w, h, 64, 10 + seed, settings())).collect();
        let mlt = &renders[0].1;
        assert_eq!(mlt.stats.guarded + mlt.stats.bootstrap_guarded, 0);
        let images: Vec<Image> = renders.iter().map(|(i, _)| i.clone()).collect();
        let (mean_z2, max_z) = block_agreement(&images, &references, 8);
        let (m, e) = common::mean_and_error(images.iter().map(|i| i.mean_luminance()));
        eprintln!("{sampler:?}: mean {m:.5} +- {e:.5}, pt {r:.5}; blocks: mean z^2 {mean_z2:.2}, max |z| {max_z:.2}");
        assert_blocks_agree(mean_z2, max_z, &format!("cornell-box, {sampler:?} sampler"));
        // b, pooled, against the path tracer's mean: 5 standard errors.
        let tol = 5.0 * (mlt.b_error.powi(2) + ref_err.powi(2)).sqrt();
        assert!((mlt.b - r).abs() <= tol, "{sampler:?}: b {} vs path-traced mean {r} (tolerance {tol})", mlt.b);
        let acceptance = mlt.stats.acceptance();
        assert!(0.1 < acceptance && acceptance < 0.95, "{sampler:?}: acceptance {acceptance}");
    }
}

#[test]
fn metropolis_matches_the_analytic_enclosure() {
    // The emitting enclosure of albedo 1/2 and radiance 1: every path's expected luminance is 2.
    let scene = common::write_and_load(&crate::analytic::emitting_enclosure(0.5, 1.0), "mlt-enclosure");
    let (img, mlt) =
        mlt_render(&scene, 16, 16, 32, 1, MltSettings { chains: 2048, bootstrap: 1 << 16, ..Default::default() });
    assert!((mlt.b - 2.0).abs() <= 5.0 * mlt.b_error, "b {} +- {}", mlt.b, mlt.b_error);
    assert!(img.is_finite());
    // Every pixel sees the same radiance; chains spread over the whole film (no pixel empty).
    assert!(img.pixels.iter().all(|p| p[0] > 0.0));
}

#[test]
fn the_pooled_b_covers_the_truth_and_narrows() {
    // The emitting enclosure (every path's expected luminance is 2; at max depth 8 the sum of
    // 1/2^k stops at 2 (1 - 2^-8)): 100 seeds of a small render, each b with its 95% interval.
    // (A full bidirectional sample of the enclosure connects every pair of its subpaths' vertices,
    // so its cost grows as the depth squared.)
    let scene = common::write_and_load(&crate::analytic::emitting_enclosure(0.5, 1.0), "mlt-b-coverage");
    let truth = 2.0 * (1.0 - 0.5f64.powi(8));
    let ctx = common::ctx();
    let buffers = SceneBuffers::upload(&ctx, &scene).unwrap();
    // 2048 paths per bootstrap: the enclosure's luminance is light-tailed, so b's interval from
    // a few thousand paths is near normal.
    let settings = MltSettings { chains: 256, bootstrap: 1 << 11, restart_iterations: 4, ..Default::default() };
    let mut covered = 0;
    let mut narrowing = Vec::new();
    for seed in 0..100 {
        let fs = FrameSettings { width: 8, height: 8, max_depth: 8, rr_depth: 5, seed };
        let frame = scene_gpu::gpu_frame(&scene, &buffers, &fs);
        let mut mlt = Mlt::new(&ctx, &buffers, &frame, &buffers.features, &settings).unwrap();
        let first_error = mlt.b_error;
        // Three restarts (after iterations 4, 8 and 12, the last made when iteration 13 starts):
        // four bootstraps and the large steps of 13 iterations.
        mlt.iterate(13).unwrap();
        assert_eq!(mlt.stats.restarts, 3);
        if (mlt.b - truth).abs() <= 1.96 * mlt.b_error {
            covered += 1;
        }
        narrowing.push(mlt.b_error / first_error);
    }
    // A 95% interval misses the truth in 5 of 100 seeds on average; 90 or fewer happens with
    // probability 0.03 for a correct one (binomial), far more often for a biased b or an
    // interval too narrow.
    assert!(covered > 90, "b's 95% interval covered the truth in {covered} of 100 seeds");
    // Four times the bootstrap (and some large steps) at least halve the standard error, up to
    // the noise of its estimate: the median ratio is at most 0.55.
    narrowing.sort_by(f64::total_cmp);
    let median = narrowing[50];
    assert!(median <= 0.55, "b's standard error after 3 restarts / at the start: median {median:.3}");
    eprintln!(
        "b covered the truth in {covered} of 100 seeds; standard error ratio after 3 restarts: median {median:.3}"
    );
}

#[test]
fn metropolis_renders_are_deterministic() {
    let scene = common::load(&common::repo_path("scenes/cornell-box.gltf"));
    let settings = || MltSettings { chains: 1024, bootstrap: 1 << 14, ..Default::default() };
    let (a, _) = mlt_render(&scene, 24, 24, 8, 5, settings());
    let (b, _) = mlt_render(&scene, 24, 24, 8, 5, settings());
    let (c, _) = mlt_render(&scene, 24, 24, 8, 6, settings());
    assert!(a.pixels == b.pixels, "the same seed must give the same image bit for bit");
    assert!(a.pixels != c.pixels, "another seed must give another image");
}

#[test]
fn bad_metropolis_settings_are_clear_errors() {
    let scene = common::load(&common::repo_path("scenes/cornell-box.gltf"));
    let ctx = common::ctx();
    let buffers = SceneBuffers::upload(&ctx, &scene).unwrap();
    let frame = scene_gpu::gpu_frame(
        &scene,
        &buffers,
        &FrameSettings { width: 8, height: 8, max_depth: 64, rr_depth: 5, seed: 0 },
    );
    let err = |s: MltSettings| {
        Mlt::new(&ctx, &buffers, &frame, &buffers.features, &s).err().map(|e| e.to_string()).unwrap_or_default()
    };
    assert!(err(MltSettings { chains: 0, ..Default::default() }).contains("--chains"));
    assert!(err(MltSettings { large_step: 1.5, ..Default::default() }).contains("--large-step"));
    assert!(err(MltSettings { large_step: -0.1, ..Default::default() }).contains("--large-step"));
    let e = err(MltSettings { chains: 4_000_000_000, ..Default::default() });
    assert!(e.contains("fits at most") && e.contains("chains"), "{e}");
}

/// The side of the images checked against bdpt, pixels.
const CHECK_SIDE: u32 = 16;

/// The bootstrap of the renders checked against bdpt at 16x16: 64 paths per pixel. A bootstrap
/// path costs about one bdpt sample, six mutations, so the bootstrap is most of a render's time.
/// The per-block variance of 8 seeds' mean (relative, mean over blocks) was the same with 128
/// paths per pixel within its own noise (Cornell box 1.17e-3 against 1.38e-3, caustic-sphere
/// 2.0e-3 / 1.5e-3, door-ajar 6.0e-4 / 7.7e-4, spot-caustic 1.9e-4 / 1.4e-4) at half the time;
/// with 32 it more than doubled on caustic-sphere (4.6e-3).
const CHECK_BOOTSTRAP: u32 = 1 << 14;

/// Multiplexed Metropolis against bdpt on `scene`, 16x16 pixels at 64 mutations per pixel, 8 seeds
/// of each: per block and in mean.
fn check_against_bdpt(name: &str, settings: impl Fn() -> MltSettings, what: &str) {
    check_against_bdpt_at(name, 64, settings, what)
}

/// `check_against_bdpt` at `mutations_per_pixel`.
fn check_against_bdpt_at(name: &str, mutations_per_pixel: u32, settings: impl Fn() -> MltSettings, what: &str) {
    check_renders_against_bdpt(
        name,
        |scene, seed| {
            let (img, mlt) = mlt_render(scene, CHECK_SIDE, CHECK_SIDE, mutations_per_pixel, seed, settings());
            assert_eq!(mlt.stats.guarded + mlt.stats.bootstrap_guarded, 0, "{name}: guarded Metropolis paths");
            img
        },
        what,
    )
}

/// Renders of `scene` at 16x16 by `render` (scene, seed) against bdpt, 8 seeds of each: per block
/// and in mean.
pub(crate) fn check_renders_against_bdpt(name: &str, render: impl Fn(&Scene, u32) -> Image, what: &str) {
    let scene = common::load(&common::repo_path(&format!("scenes/{name}.gltf")));
    let references = bdpt_references(name, &scene);
    let images: Vec<Image> = (0..8).map(|seed| render(&scene, 20 + seed)).collect();
    for img in &images {
        assert!(img.is_finite(), "{name}: non-finite Metropolis pixels");
        assert_eq!((img.width, img.height), (CHECK_SIDE, CHECK_SIDE));
    }
    let (mean_z2, max_z) = block_agreement(&images, &references, 4);
    let (m, e) = common::mean_and_error(images.iter().map(|i| i.mean_luminance()));
    let (r, re) = common::mean_and_error(references.iter().map(|i| i.mean_luminance()));
    eprintln!("{name} ({what}): mean {m:.5} +- {e:.5}, bdpt {r:.5} +- {re:.5}; blocks: mean z^2 {mean_z2:.2}, max |z| {max_z:.2}");
    assert!(r > 0.0, "{name}: the view is lit");
    assert_blocks_agree(mean_z2, max_z, &format!("{name} ({what})"));
    // The image means: 5 combined standard errors.
    assert!((m - r).abs() <= 5.0 * (e * e + re * re).sqrt(), "{name} ({what}): mean {m} +- {e} vs bdpt {r} +- {re}");
}

/// The references of `check_renders_against_bdpt` for scene `name`: bdpt at 16x16, seeds 1 to 8.
/// Eight seeds of each side (not four of twice the work): block errors from the spread of four
/// seeds make z heavy-tailed enough that a render in agreement failed the bounds (mean z^2 6.65
/// for seeds 20-23 of spot-caustic's lens steps, 1.4 and 2.4 for seeds 40-43 and 60-63). Rendered
/// once per test run and shared by the tests that check against them.
fn bdpt_references(name: &str, scene: &Scene) -> Arc<Vec<Image>> {
    type Cache = Mutex<HashMap<String, Arc<OnceLock<Arc<Vec<Image>>>>>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let slot = CACHE.get_or_init(Default::default).lock().unwrap().entry(name.to_string()).or_default().clone();
    slot.get_or_init(|| {
        let render = |seed| {
            let (img, stats) =
                PtRender { width: CHECK_SIDE, height: CHECK_SIDE, spp: 128, per_pass: 64, seed, ..PtRender::bdpt() }
                    .run(scene);
            assert_eq!(stats.guarded, 0, "{name}: guarded bdpt samples");
            img
        };
        Arc::new((1..9).map(render).collect())
    })
    .clone()
}

#[test]
fn metropolis_agrees_with_bdpt_per_block_on_every_scene() {
    let settings = || MltSettings { chains: 1024, bootstrap: CHECK_BOOTSTRAP, ..Default::default() };
    for name in ["cornell-box", "caustic-sphere", "glass-light", "torus-glass-cube", "door-ajar", "spot-caustic"] {
        check_against_bdpt(name, settings, "defaults");
    }
}

#[test]
fn emitters_seen_directly_are_rendered_apart_from_the_chains() {
    let scene = common::load(&common::repo_path("scenes/cornell-box.gltf"));
    let settings = |direct_emission| MltSettings {
        chains: 1024,
        bootstrap: CHECK_BOOTSTRAP,
        direct_emission,
        ..Default::default()
    };
    // Paths of at most one, then two segments (the default direct depth): no chain starts, and
    // direct emission alone makes the image, per block as the path tracer's (8 seeds of each;
    // the light fills some of the 4x4 blocks; at two segments light vertices seen by the camera
    // land in other pixels).
    let (w, h) = (16, 16);
    for depth in 1..=settings::DEFAULT_DIRECT_DEPTH {
        let pt = |seed| PtRender { width: w, height: h, spp: 64, max_depth: depth, seed, ..Default::default() };
        let references: Vec<Image> = (1..9).map(|seed| pt(seed).run(&scene).0).collect();
        let renders: Vec<(Image, Mlt)> =
            (0..8).map(|seed| mlt_render_to_depth(&scene, (w, h, depth), 128, 30 + seed, settings(true))).collect();
        for (_, mlt) in &renders {
            assert!(mlt.lengths.lengths.iter().all(|l| l.chains == 0), "a chain started on a path of {depth} segments");
            assert_eq!(mlt.diagnostics().unwrap().missing_share, 0.0);
            // All of b is rendered apart: a direct sample per pixel for each mutation per pixel.
            let samples = mlt.direct_samples().unwrap();
            assert!((128..=129).contains(&samples), "{depth} segments: {samples} direct samples per pixel, not 128");
        }
        let images: Vec<Image> = renders.into_iter().map(|(i, _)| i).collect();
        let (mean_z2, max_z) = block_agreement(&images, &references, 4);
        assert_blocks_agree(mean_z2, max_z, &format!("cornell-box, {depth} segments, direct emission"));
    }
    // Every length: with direct emission no chain has one or two segments; without it, chains
    // take the light as any other length, and the image agrees with bdpt either way (the default
    // is checked on every scene above).
    let (_, direct) = mlt_render(&scene, w, h, 4, 1, settings(true));
    let (_, chains) = mlt_render(&scene, w, h, 4, 1, settings(false));
    assert_eq!((direct.lengths.lengths[1].chains, direct.lengths.lengths[2].chains), (0, 0));
    assert!(direct.lengths.lengths[3].chains > 0);
    assert!(chains.lengths.lengths[1].chains > 0, "the light is seen: some chains should have one segment");
    check_against_bdpt("cornell-box", || settings(false), "direct emission by chains");
    // Up to two segments the direct samples are path-traced; deeper ones are full bidirectional
    // samples (shaders/shared/mlt.wgsl PATH_DIRECT_DEPTH), since a path tracer misses caustics
    // from a point light: spot-caustic's (spot light, glass sphere, wall, camera: four segments).
    let deep = || MltSettings { direct_depth: 4, ..settings(true) };
    check_against_bdpt("spot-caustic", deep, "direct emission to four segments");
}

#[test]
fn what_is_seen_through_glass_is_rendered_apart_from_the_chains() {
    // glass-light's bulb is seen only through its glass shell: at three segments (camera, glass,
    // glass, bulb) every path is one the camera's rays alone make, so direct emission renders
    // the image and no chain starts; per block as the path tracer's (8 seeds of each; the bulb
    // covers a few of the 4x4 blocks at 32x32).
    let scene = common::load(&common::repo_path("scenes/glass-light.gltf"));
    let (w, h, depth) = (32, 32, 3);
    let pt = |seed| PtRender { width: w, height: h, spp: 64, max_depth: depth, seed, ..Default::default() };
    let references: Vec<Image> = (1..9).map(|seed| pt(seed).run(&scene).0).collect();
    let settings = || MltSettings { chains: 1024, bootstrap: CHECK_BOOTSTRAP, ..Default::default() };
    let renders: Vec<(Image, Mlt)> =
        (0..8).map(|seed| mlt_render_to_depth(&scene, (w, h, depth), 64, 40 + seed, settings())).collect();
    for (_, mlt) in &renders {
        assert!(mlt.lengths.lengths.iter().all(|l| l.chains == 0), "a chain started on the bulb seen through glass");
        assert_eq!(mlt.diagnostics().unwrap().missing_share, 0.0);
        assert!(mlt.b > 0.0, "the bulb is in b");
        let samples = mlt.direct_samples().unwrap();
        assert!((64..=65).contains(&samples), "{samples} direct samples per pixel, not 64");
    }
    let images: Vec<Image> = renders.into_iter().map(|(i, _)| i).collect();
    assert!(references[0].mean_luminance() > 0.0, "the bulb is seen");
    let (mean_z2, max_z) = block_agreement(&images, &references, 4);
    assert_blocks_agree(mean_z2, max_z, "glass-light, 3 segments, direct emission");
    // caustic-sphere's floor seen through the glass sphere, lit directly (camera, glass, glass,
    // floor, light): past the delta bounces a path of two segments, rendered apart too (index 0
    // of the lengths holds their share of b). The images of every scene are checked against bdpt
    // per block above.
    let scene = common::load(&common::repo_path("scenes/caustic-sphere.gltf"));
    let (_, mlt) = mlt_render(&scene, 16, 16, 4, 1, settings());
    let apart = mlt.lengths.per_length_b()[0];
    assert!(apart > 0.0 && apart < mlt.b, "caustic-sphere: b apart {apart} of {}", mlt.b);
}

#[test]
fn lens_steps_and_adaptive_sizes_keep_the_stationary_distribution() {
    // The lens step alone (every small step one) and the adaptive size with a far target, each
    // against bdpt per block, on a scene with a caustic (light subpaths matter).
    let lens = || MltSettings { chains: 1024, bootstrap: CHECK_BOOTSTRAP, lens_step: 1.0, ..Default::default() };
    check_against_bdpt("spot-caustic", lens, "lens steps only");
    let adaptive = || MltSettings {
        chains: 1024,
        bootstrap: CHECK_BOOTSTRAP,
        adaptive_acceptance: Some(0.6),
        ..Default::default()
    };
    check_against_bdpt("spot-caustic", adaptive, "adaptive size, target 0.6");
}

#[test]
fn restarts_keep_the_image_unbiased_and_independent_of_the_split() {
    // Every 8 of the 16 iterations (two epochs), on the scene whose stuck chains they are for.
    let restarts =
        || MltSettings { chains: 1024, bootstrap: CHECK_BOOTSTRAP, restart_iterations: 8, ..Default::default() };
    check_against_bdpt("caustic-sphere", restarts, "restarts every 8 iterations");
    // Slices of uneven sizes across the restarts give the image of whole iterations.
    let scene = common::load(&common::repo_path("scenes/caustic-sphere.gltf"));
    let ctx = common::ctx();
    let buffers = SceneBuffers::upload(&ctx, &scene).unwrap();
    let fs = FrameSettings { width: 8, height: 8, max_depth: 6, rr_depth: 3, seed: 4 };
    let frame = scene_gpu::gpu_frame(&scene, &buffers, &fs);
    let settings = MltSettings { chains: 256, bootstrap: 1 << 12, restart_iterations: 3, ..Default::default() };
    let start = || Mlt::new(&ctx, &buffers, &frame, &buffers.features, &settings).unwrap();
    let mut whole = start();
    whole.iterate(7).unwrap();
    let mut sliced = start();
    let mut done = 0;
    for n in [100u32, 300, 600, 17, 256 * 3, 5].iter().cycle() {
        if done == 7 * 256 {
            break;
        }
        done += sliced.slice((*n).min(7 * 256 - done)).unwrap();
    }
    // Restarts are due after iterations 3 and 6 and made as iterations 4 and 7 start: two.
    assert_eq!(whole.stats.restarts, 2);
    assert_eq!(sliced.stats.restarts, 2);
    assert_eq!(whole.image().unwrap(), sliced.image().unwrap(), "the split changed the image");
    // The diagnostics count the chain runs of all three epochs, not only the last one's (of one
    // iteration: an effective sample size of one per chain).
    let d = whole.diagnostics().unwrap();
    assert_eq!(d.chain_runs, 3 * 256);
    assert!(d.ess >= d.chain_runs as f64 && d.ess <= d.mutations as f64, "ess {} of {} mutations", d.ess, d.mutations);
}

#[test]
fn a_cut_bootstrap_sets_the_restarts_and_a_deadline_skips_those_that_cannot_finish() {
    // A time budget cuts the bootstrap once its first pieces have run (commands/common.rs
    // start_integrator); here the cuts are made by hand.
    let scene = common::load(&common::repo_path("scenes/caustic-sphere.gltf"));
    let ctx = common::ctx();
    let buffers = SceneBuffers::upload(&ctx, &scene).unwrap();
    let fs = FrameSettings { width: 8, height: 8, max_depth: 6, rr_depth: 3, seed: 4 };
    let frame = scene_gpu::gpu_frame(&scene, &buffers, &fs);
    let (chains, bootstrap) = (256, 1 << 12);
    let settings = MltSettings {
        chains,
        bootstrap,
        restart_iterations: settings::default_restart(bootstrap, chains),
        bootstrap_follows_time: true,
        restart_follows_bootstrap: true,
        ..Default::default()
    };
    // A bootstrap asked for is never cut.
    let asked = MltSettings { bootstrap_follows_time: false, ..settings.clone() };
    let mut kept = MltStart::new(&ctx, &buffers, &frame, &buffers.features, &asked).unwrap();
    kept.cut_bootstrap(2048);
    assert_eq!(kept.total(), bootstrap);
    let start = |deadline| {
        let mut start = MltStart::new(&ctx, &buffers, &frame, &buffers.features, &settings).unwrap();
        start.bootstrap(1024).unwrap();
        start.cut_bootstrap(1 << 20);
        assert_eq!(start.total(), bootstrap, "a cut never grows the bootstrap");
        start.cut_bootstrap(2048);
        assert_eq!(start.total(), 2048);
        start.cut_bootstrap(100);
        assert_eq!(start.total(), 1024, "a cut keeps the paths already run");
        let mut mlt = start.finish().unwrap();
        mlt.deadline = deadline;
        // 16 mutations per bootstrap path: 1024 paths for 256 chains make 64 iterations.
        assert_eq!((mlt.bootstrap_paths(), mlt.restart_iterations()), (1024, 64));
        mlt.iterate(65).unwrap();
        assert!(mlt.b > 0.0);
        mlt
    };
    assert_eq!(start(None).stats.restarts, 1);
    // A deadline already passed leaves no time for the restart's bootstrap: the chains go on.
    let late = start(Some(Instant::now()));
    assert_eq!((late.stats.restarts, late.stats.iterations), (0, 65));
}

#[test]
fn restarts_bootstraps_join_the_image_without_bias() {
    // Restarts every 4 of 18 iterations: four restarts, and the last epoch half done, so its
    // bootstrap film counts by half. 4096 bootstrap paths per 4096 mutations (1024 chains x 4):
    // the bootstrap and the chains weigh about alike on most paths, so a wrong scale of either
    // part moves the image.
    let settings = |bootstrap_in_image| MltSettings {
        chains: 1024,
        bootstrap: 4096,
        restart_iterations: 4,
        bootstrap_in_image,
        ..Default::default()
    };
    let render = |scene: &Scene, seed, in_image| {
        let (img, mlt) = mlt_render(scene, 16, 16, 72, seed, settings(in_image));
        assert_eq!(mlt.stats.restarts, 4);
        assert_eq!(mlt.bootstrap_film().map(|(_, weight)| weight), in_image.then_some(0.5));
        img
    };
    check_renders_against_bdpt(
        "cornell-box",
        |scene, seed| render(scene, seed, true),
        "restarts' bootstraps in the image",
    );
    // The bootstrap's part is there: the same seed renders differently without it.
    let scene = common::load(&common::repo_path("scenes/cornell-box.gltf"));
    assert_ne!(render(&scene, 1, true), render(&scene, 1, false));
}

#[test]
fn an_epoch_past_a_skipped_restart_weighs_its_bootstrap_by_the_mutations_it_ran() {
    // As above, restarts every 4 iterations; the one after iteration 4 runs, then a deadline
    // already passed skips the others, so the second epoch runs 14 iterations, 3.5 times its
    // plan, and its bootstrap film counts 3.5 times (counted once, caustic-sphere's image at
    // 256x256 and 30 s was 6.5% darker than its b). Then a restart by hand, and half an epoch.
    let settings = MltSettings { chains: 1024, bootstrap: 4096, restart_iterations: 4, ..Default::default() };
    let render = |scene: &Scene, seed| {
        let ctx = common::ctx();
        let buffers = SceneBuffers::upload(&ctx, scene).unwrap();
        let (max_depth, rr_depth) = (scene_gpu::DEFAULT_MAX_DEPTH, scene_gpu::DEFAULT_RR_DEPTH);
        let fs = FrameSettings { width: CHECK_SIDE, height: CHECK_SIDE, max_depth, rr_depth, seed };
        let frame = scene_gpu::gpu_frame(scene, &buffers, &fs);
        let mut mlt = Mlt::new(&ctx, &buffers, &frame, &buffers.features, &settings).unwrap();
        mlt.iterate(6).unwrap();
        mlt.deadline = Some(Instant::now());
        mlt.iterate(12).unwrap();
        assert_eq!(mlt.stats.restarts, 1);
        assert_eq!(mlt.bootstrap_film().map(|(_, weight)| weight), Some(3.5));
        // A restart now folds that film into the chains' with the same weight.
        mlt.restart_now().unwrap();
        mlt.iterate(2).unwrap();
        assert_eq!(mlt.bootstrap_film().map(|(_, weight)| weight), Some(0.5));
        mlt.image().unwrap()
    };
    check_renders_against_bdpt("cornell-box", render, "an epoch past a skipped restart");
}

#[test]
fn chains_of_one_iteration_agree_with_bdpt() {
    // A chain start replays its bootstrap path's strategy alone (mlt_start.wgsl): its F must be
    // that strategy's value in the full sample, or an image made mostly of starts is biased.
    // 1024 chains at 16x16 and 4 mutations per pixel: one iteration each.
    let settings = || MltSettings { chains: 1024, bootstrap: CHECK_BOOTSTRAP, ..Default::default() };
    for name in ["cornell-box", "spot-caustic"] {
        check_against_bdpt_at(name, 4, settings, "one iteration per chain");
    }
}

#[test]
fn the_largest_bootstrap_resamples_exactly() {
    // A 2^24-path bootstrap (the documented maximum) used to give a far worse image than 2^16:
    // its f32 prefix sum in one workgroup lost the running sum's low bits and hit lavapipe's
    // loop limiter. The scan is now on the host (src/mlt/resample.rs checks its shares at 2^24);
    // here the whole start at that size, its batched bootstrap dispatches, on the 1D target, whose
    // density is known: b must be its integral and the chains must start in proportion to f.
    let config = OneD { large_step: 0.1, uniform_small: true, chains: 16384, bootstrap: 1 << 24 };
    let mlt = config.start(3);
    let truth = integral(0.0, 1.0);
    assert!((mlt.b - truth).abs() <= 5.0 * mlt.b_error, "b {} +- {} against {truth}", mlt.b, mlt.b_error);
    let chi2 = chi_square(&mlt.chain_records().unwrap());
    assert!(chi2 < CHI2_15_P001, "chain starts from 2^24 paths: chi-square {chi2:.1} >= {CHI2_15_P001}");
    common::assert_no_validation_errors();
}

#[test]
fn accepted_proposals_store_the_dimensions_they_read_and_small_steps_stay_local() {
    // A chain stores the dimensions its last accepted proposal read (mlt_step.wgsl), never more
    // than its length's, and the rest are fresh for every proposal. Were the stored ones lost,
    // every small step would be an independent proposal, accepted as often as a large step.
    let scene = common::load(&common::repo_path("scenes/cornell-box.gltf"));
    for sampler in [MltSampler::Bdpt, MltSampler::Path] {
        let mlt_settings = MltSettings {
            chains: 1024,
            bootstrap: CHECK_BOOTSTRAP,
            restart_iterations: 0,
            sampler,
            ..Default::default()
        };
        let large_step = mlt_settings.large_step as f64;
        let (_, mlt) = mlt_render(&scene, 16, 16, 64, 3, mlt_settings);
        let records = mlt.chain_records().unwrap();
        let iterations = records[0].iteration as f64;
        let (mut stored, mut length_dims, mut small, mut large) = (0u64, 0u64, 0u64, 0u64);
        for r in records.iter().filter(|r| r.accepted > 0) {
            let most = match sampler {
                MltSampler::Bdpt => settings::streams::dims_for_depth(r.segments, false).min(mlt.state_dims),
                MltSampler::Path => mlt.state_dims,
            };
            assert!(r.stored_dims >= 1 && r.stored_dims <= most, "{sampler:?}: {} stored of {most}", r.stored_dims);
            stored += r.stored_dims as u64;
            length_dims += most as u64;
            small += (r.accepted - r.large_accepted) as u64;
            large += r.large_accepted as u64;
        }
        let proposals = iterations * records.len() as f64;
        let small_rate = small as f64 / (proposals * (1.0 - large_step));
        let large_rate = large as f64 / (proposals * large_step);
        let share = stored as f64 / length_dims as f64;
        eprintln!(
            "{sampler:?}: stored {share:.3} of the dimensions; acceptance small {small_rate:.3}, large {large_rate:.3}"
        );
        // Paths that end before their length's last dimension store less.
        assert!(share < 0.9, "{sampler:?}: chains store {share:.3} of their dimensions");
        // Seen on the bdpt sampler: 0.54 against 0.15 (the path sampler's chains, which hold every
        // length and accept a quarter of either kind here, do not tell the two apart).
        if sampler == MltSampler::Bdpt {
            assert!(small_rate > 2.0 * large_rate, "small steps accepted {small_rate:.3}, large {large_rate:.3}");
        }
    }
}
