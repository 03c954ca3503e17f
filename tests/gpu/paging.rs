//! A scene split into many small pages renders bit for bit as in one page (the pages change
//! where data is read from, nothing else). pt and bdpt read the scene through every accessor
//! Metropolis uses (its chains run the same samplers), so Metropolis is not compiled paged here
//! (it would add its three kernels' cold compile to every test run).

use crate::common;
use vkmlt::film::Image;
use vkmlt::pt::{PathTracer, PixelSampler};
use vkmlt::scene::Scene;
use vkmlt::scene_gpu::{self, FrameSettings, SceneBuffers};

/// pt and bdpt images of `scene` uploaded in pages of at most `page_bytes`.
fn renders(scene: &Scene, page_bytes: u64) -> Vec<Image> {
    let ctx = common::ctx();
    let buffers = SceneBuffers::upload_paged(&ctx, scene, page_bytes).unwrap();
    let fs = FrameSettings { width: 16, height: 16, max_depth: 12, rr_depth: 5, seed: 5 };
    let frame = scene_gpu::gpu_frame(scene, &buffers, &fs);
    let mut images = Vec::new();
    for sampler in [PixelSampler::Path, PixelSampler::Bidirectional] {
        let mut pt = PathTracer::with_sampler(&ctx, &buffers, &frame, &buffers.features, sampler).unwrap();
        images.push(pt.render_to(4, 4).unwrap().0);
    }
    common::assert_no_validation_errors();
    images
}

#[test]
fn a_paged_scene_renders_bit_for_bit_like_one_page() {
    let scene = common::load(&common::repo_path("scenes/caustic-sphere.gltf"));
    let ctx = common::ctx();
    // Pages of 128 KiB: its 9030 triangles in 5 pages, their shading in 3, the nodes in 3.
    let page_bytes = 128 << 10;
    let paged = SceneBuffers::upload_paged(&ctx, &scene, page_bytes).unwrap();
    let pages = [&paged.nodes, &paged.triangles, &paged.shading].map(|p| p.pages.len());
    assert!(pages.iter().all(|&n| n >= 3), "pages per array: {pages:?}");
    let one = renders(&scene, scene_gpu::max_page_bytes(&ctx));
    let many = renders(&scene, page_bytes);
    for ((a, b), name) in one.iter().zip(&many).zip(["pt", "bdpt"]) {
        assert!(a.mean_luminance() > 0.0, "{name}: a black image tests nothing");
        assert!(a.pixels == b.pixels, "{name}: the paged scene renders another image");
    }
}
