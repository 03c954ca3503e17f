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
