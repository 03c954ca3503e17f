//! The Cornell box: seeds agree within noise, the same seed gives the same image bit for bit.

use crate::common::{self, PtRender};

fn cornell() -> vkmlt::scene::Scene {
    common::load(&common::repo_path("scenes/cornell-box.gltf"))
}

#[test]
fn same_seed_same_image_whatever_the_passes() {
    let scene = cornell();
    let (a, _) = PtRender { spp: 6, per_pass: 6, ..Default::default() }.run(&scene);
    let (b, _) = PtRender { spp: 6, per_pass: 4, ..Default::default() }.run(&scene);
    assert!(a.pixels == b.pixels, "same seed, same total samples: images must be identical");
    let (c, _) = PtRender { spp: 6, seed: 1, ..Default::default() }.run(&scene);
    assert!(a.pixels != c.pixels, "another seed must give another image");
}

#[test]
fn two_seeds_agree_within_noise() {
    let scene = cornell();
    let r = PtRender { width: 48, height: 48, spp: 16, ..Default::default() };
    let (a, sa) = r.run(&scene);
    let (b, sb) = PtRender { seed: 7, ..r }.run(&scene);
    assert_eq!(sa.guarded + sb.guarded, 0);
    assert!(a.is_finite() && b.is_finite());
    // Per-pixel differences of two independent renders have mean 0; 5 standard errors.
    for c in 0..3 {
        let (mean, err) = common::mean_and_error(a.pixels.iter().zip(&b.pixels).map(|(p, q)| (p[c] - q[c]) as f64));
        assert!(mean.abs() <= 5.0 * err, "channel {c}: mean difference {mean} +- {err}");
    }
    // The box is lit: a mean luminance of the expected order (about 0.1-0.3 with this light).
    let lum = a.mean_luminance();
    assert!(lum > 0.05 && lum < 1.0, "mean luminance {lum}");
}

/// Per-pixel differences of two renders have mean 0 within 5 standard errors.
fn assert_same_within_noise(a: &vkmlt::film::Image, b: &vkmlt::film::Image, what: &str) {
    for c in 0..3 {
        let (mean, err) = common::mean_and_error(a.pixels.iter().zip(&b.pixels).map(|(p, q)| (p[c] - q[c]) as f64));
        assert!(mean.abs() <= 5.0 * err + 1e-6, "{what}: channel {c} mean difference {mean} +- {err}");
    }
}

#[test]
fn specialized_kernels_render_like_the_all_features_kernel() {
    use vkmlt::scene::features::Features;
    use vkmlt::scene_gpu::{self, FrameSettings, SceneBuffers};
    for scene in ["scenes/cornell-box.gltf", "scenes/caustic-sphere.gltf"] {
        let scene = common::load(&common::repo_path(scene));
        let ctx = common::ctx();
        let buffers = SceneBuffers::upload(&ctx, &scene).unwrap();
        let fs = FrameSettings { width: 32, height: 32, max_depth: 64, rr_depth: 5, seed: 3 };
        let frame = scene_gpu::gpu_frame(&scene, &buffers, &fs);
        let (own, _) = vkmlt::pt::render(&ctx, &buffers, &frame, &buffers.features, 16, 16).unwrap();
        let (all, _) = vkmlt::pt::render(&ctx, &buffers, &frame, &Features::all(), 16, 16).unwrap();
        assert!(
            buffers.features != Features::all(),
            "{}: the test needs a scene that uses fewer features",
            scene.path.display()
        );
        // Same seed, same random numbers: only rounding can make paths differ.
        assert_same_within_noise(&own, &all, &format!("{}", scene.path.display()));
        common::assert_no_validation_errors();
    }
}

#[test]
fn scenes_scaled_by_1e_minus_3_and_1e4_render_the_same() {
    // With the same seed the scaled render follows the same paths up to rounding, for pt and
    // bdpt alike. (bdpt's light subpaths once took Russian roulette on their throughput
    // including Le cos / pdf, which scales with the light's area: at 1e-3 the same-seed means
    // differed by 0.8%, 13 of the pixel differences' standard errors.)
    let pt = PtRender { width: 24, height: 24, spp: 16, ..Default::default() };
    let bdpt = PtRender { spp: 64, sampler: vkmlt::pt::PixelSampler::Bidirectional, ..pt };
    for r in [pt, bdpt] {
        for name in ["scenes/cornell-box.gltf", "scenes/caustic-sphere.gltf"] {
            let base = common::load(&common::repo_path(name));
            let (original, _) = r.run(&base);
            for scale in [1e-3f32, 1e4] {
                // Every root node under one scaling node: geometry and camera alike.
                let scene = common::edited_scene(name, "scaled", |json| {
                    let roots = json["scenes"][0]["nodes"].clone();
                    let nodes = json["nodes"].as_array_mut().unwrap();
                    nodes.push(serde_json::json!({"children": roots, "scale": [scale, scale, scale]}));
                    let top = nodes.len() - 1;
                    json["scenes"][0]["nodes"] = serde_json::json!([top]);
                });
                let (scaled, stats) = r.run(&scene);
                assert_eq!(stats.guarded, 0);
                assert!(scaled.is_finite());
                assert_same_within_noise(&original, &scaled, &format!("{:?}: {name} scaled by {scale}", r.sampler));
            }
        }
    }
}
