//! The bidirectional sampler: against the path tracer (image mean and blocks of pixels), each
//! strategy alone, light tracing against closed forms, numerical stability.

use crate::common::{self, PtRender};
use vkmlt::film::Image;
use vkmlt::pt::StrategyFilter;

/// Means over blocks of `side` x `side` pixels of a - b, each with its standard error (from the
/// per-pixel differences inside the block); the worst |mean| / error.
fn worst_block_deviation(a: &Image, b: &Image, side: u32) -> (f64, (u32, u32), f64, f64) {
    let mut worst = (0.0, (0, 0), 0.0, 0.0);
    for by in 0..a.height.div_ceil(side) {
        for bx in 0..a.width.div_ceil(side) {
            let mut diffs = Vec::new();
            for y in by * side..((by + 1) * side).min(a.height) {
                for x in bx * side..((bx + 1) * side).min(a.width) {
                    let i = (y * a.width + x) as usize;
                    diffs.push(vkmlt::film::luminance(a.pixels[i]) - vkmlt::film::luminance(b.pixels[i]));
                }
            }
            let (mean, err) = common::mean_and_error(diffs.into_iter());
            let z = if err > 0.0 {
                mean.abs() / err
            } else if mean == 0.0 {
                0.0
            } else {
                f64::INFINITY
            };
            if z > worst.0 {
                worst = (z, (bx, by), mean, err);
            }
        }
    }
    worst
}

fn scene(name: &str) -> vkmlt::scene::Scene {
    common::load(&common::repo_path(name))
}

/// bdpt against pt: the image means and every block of 8 x 8 pixels within 5 standard errors.
fn assert_agrees(s: &vkmlt::scene::Scene, what: &str, pt_spp: u32, bdpt_spp: u32) {
    let (pt, ps) = PtRender { width: 24, height: 24, spp: pt_spp, per_pass: 64, ..Default::default() }.run(s);
    let (bd, bs) = PtRender { width: 24, height: 24, spp: bdpt_spp, per_pass: 64, ..PtRender::bdpt() }.run(s);
    assert_eq!((ps.guarded, bs.guarded), (0, 0), "{what}: guarded samples");
    assert!(bd.is_finite(), "{what}");
    let whole = worst_block_deviation(&pt, &bd, 24);
    assert!(whole.0 < 5.0, "{what}: image means differ: {whole:?}");
    let block = worst_block_deviation(&pt, &bd, 8);
    assert!(block.0 < 5.0, "{what}: block (x, y) = {:?} differs by {} +- {}", block.1, block.2, block.3);
    assert!(pt.mean_luminance() > 0.0, "{what}: a lit image");
}

#[test]
fn bdpt_agrees_with_pt_on_every_scene() {
    for name in ["cornell-box", "caustic-sphere", "glass-light", "torus-glass-cube", "door-ajar"] {
        assert_agrees(&scene(&format!("scenes/{name}.gltf")), name, 512, 64);
    }
    // spot-caustic's caustic (a point light seen through smooth glass) is beyond the path
    // tracer: no BSDF sample hits a point light and no light sample passes smooth glass. With
    // its glass made opaque and rough (a near-mirror reflection of a point light is as rare for
    // pt) both must agree; the caustic is checked by light tracing's closed forms (analytic.rs)
    // and the furnaces.
    let text = std::fs::read_to_string(common::repo_path("scenes/spot-caustic.gltf")).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
    for m in json["materials"].as_array_mut().unwrap() {
        if let Some(ext) = m.get_mut("extensions").and_then(|e| e.as_object_mut()) {
            if ext.remove("KHR_materials_transmission").is_some() {
                m["pbrMetallicRoughness"]["roughnessFactor"] = serde_json::json!(0.5);
            }
        }
    }
    let path = common::temp_dir("opaque-spot").join("scene.gltf");
    std::fs::write(&path, serde_json::to_string(&json).unwrap()).unwrap();
    assert_agrees(&common::load(&path), "spot-caustic with opaque glass", 512, 64);
}

#[test]
fn bdpt_images_do_not_depend_on_the_passes() {
    let s = scene("scenes/caustic-sphere.gltf");
    let r = PtRender { spp: 6, per_pass: 6, ..PtRender::bdpt() };
    let (a, _) = r.run(&s);
    let (b, _) = PtRender { per_pass: 4, ..r }.run(&s);
    assert!(a.pixels == b.pixels, "same seed, same samples: the light splats and sums must be identical");
    let (c, _) = PtRender { seed: 1, ..r }.run(&s);
    assert!(a.pixels != c.pixels);
}

/// The length-`k` part of pt's image: pt(k) - pt(k - 1) with one seed and no Russian roulette
/// (both use the same numbers for the first k - 1 segments, so they differ by exactly that part).
fn pt_length(s: &vkmlt::scene::Scene, r: PtRender, k: u32) -> Image {
    let (long, _) = PtRender { max_depth: k, rr_depth: 0, ..r }.run(s);
    let (short, _) = PtRender { max_depth: k - 1, rr_depth: 0, ..r }.run(s);
    let pixels = long.pixels.iter().zip(&short.pixels).map(|(a, b)| [0, 1, 2].map(|c| a[c] - b[c])).collect();
    Image { pixels, ..long }
}

/// The MIS-weighted strategies of length k, summed.
fn bdpt_weighted_length(s: &vkmlt::scene::Scene, r: PtRender, k: u32) -> Image {
    let parts: Vec<Image> = (0..=k).map(|st| bdpt_strategy(s, r, k, Some((st, k + 1 - st)), true)).collect();
    let mut sum = parts[0].clone();
    for p in &parts[1..] {
        for (a, b) in sum.pixels.iter_mut().zip(&p.pixels) {
            *a = [0, 1, 2].map(|c| a[c] + b[c]);
        }
    }
    sum
}

fn bdpt_strategy(s: &vkmlt::scene::Scene, r: PtRender, k: u32, strategy: Option<(u32, u32)>, weighted: bool) -> Image {
    let strategies =
        StrategyFilter { only_s: strategy.map(|st| st.0), only_t: strategy.map(|st| st.1), unweighted: !weighted };
    let sampler = vkmlt::pt::PixelSampler::Bidirectional;
    PtRender { max_depth: k, rr_depth: 0, strategies, sampler, ..r }.run(s).0
}

#[test]
fn each_strategy_alone_is_unbiased_and_the_weighted_ones_sum_to_the_length() {
    // Length 3 on the Cornell box: (s, t) = (0, 4), (1, 3), (2, 2), (3, 1), each alone without
    // weights, equals the path tracer's length-3 image (pbrt's "visualize strategies" check).
    let cornell = scene("scenes/cornell-box.gltf");
    let r = PtRender { width: 16, height: 16, spp: 256, per_pass: 64, ..Default::default() };
    let k = 3;
    let reference = pt_length(&cornell, PtRender { spp: 1024, ..r }, k);
    for s in 0..=k {
        let t = k + 1 - s;
        let img = bdpt_strategy(&cornell, PtRender { spp: 256, ..r }, k, Some((s, t)), false);
        let w = worst_block_deviation(&reference, &img, 8);
        assert!(w.0 < 5.0, "Cornell box, strategy ({s}, {t}) alone: {w:?}");
    }
    let weighted = bdpt_weighted_length(&cornell, PtRender { spp: 256, ..r }, k);
    let w = worst_block_deviation(&reference, &weighted, 8);
    assert!(w.0 < 5.0, "Cornell box, the weighted strategies of length {k}: {w:?}");

    // Length 4 on caustic-sphere, where the caustic (camera, floor, glass, glass, light) has
    // only the strategies s = 0 and t = 1: s = 0 alone makes every path; with weights, all
    // strategies of the length sum to the path tracer's.
    let sphere = scene("scenes/caustic-sphere.gltf");
    let k = 4;
    let reference = pt_length(&sphere, PtRender { spp: 1024, ..r }, k);
    let alone = bdpt_strategy(&sphere, PtRender { spp: 1024, ..r }, k, Some((0, k + 1)), false);
    let w = worst_block_deviation(&reference, &alone, 8);
    assert!(w.0 < 5.0, "caustic-sphere, s = 0 alone: {w:?}");
    let weighted = bdpt_weighted_length(&sphere, PtRender { spp: 256, ..r }, k);
    let w = worst_block_deviation(&reference, &weighted, 8);
    assert!(w.0 < 5.0, "caustic-sphere, the weighted strategies of length {k}: {w:?}");
    assert!(reference.mean_luminance() > 0.0 && weighted.mean_luminance() > 0.0);
}

/// A light standing on the floor: connections near the contact line have distances toward 0
/// (their geometry terms without bound), and no sample may turn into a NaN or an infinity.
#[test]
fn a_light_touching_a_surface_stays_finite() {
    use crate::common::gltf_writer::{GltfWriter, MaterialDesc};
    let mut g = GltfWriter::default();
    let floor = g.material(&MaterialDesc::diffuse("floor", [0.7; 3]));
    let light = g.material(&MaterialDesc::diffuse("light", [0.5; 3]).emitting([5.0; 3]));
    let big = 5.0;
    let floor_mesh = g.quads(&[[[-big, 0.0, -big], [-big, 0.0, big], [big, 0.0, big], [big, 0.0, -big]]], Some(floor));
    // Standing on the floor along x, facing +z (toward the camera).
    let light_mesh = g.quads(&[[[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, 0.5, 0.0], [-0.5, 0.5, 0.0]]], Some(light));
    g.mesh_node(floor_mesh);
    g.mesh_node(light_mesh);
    g.camera("contact", [0.0, 0.4, 1.2], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.8, Some(1.0));
    let s = common::write_and_load(&g, "touching-light");
    assert_agrees(&s, "a light standing on the floor", 256, 32);
}
