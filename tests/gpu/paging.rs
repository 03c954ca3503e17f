//! A scene split into many small pages and data layers renders bit for bit as in one page (they
//! change where data is read from, nothing else). pt and bdpt read the scene through every accessor
//! Metropolis uses (its chains run the same samplers), so Metropolis is not compiled paged here
//! (it would add its three kernels' cold compile to every test run).

use crate::common;
use vkmlt::film::Image;
use vkmlt::gpu::DataLayout;
use vkmlt::pt::{PathTracer, PixelSampler};
use vkmlt::scene::Scene;
use vkmlt::scene_gpu::{self, FrameSettings, SceneBuffers, StorageLayout};

/// pt and bdpt images of `scene` uploaded in `layout`.
fn renders(scene: &Scene, layout: StorageLayout) -> Vec<Image> {
    let ctx = common::ctx();
    let buffers = SceneBuffers::upload_in(&ctx, scene, layout).unwrap();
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
    // Data layers of one row (4096 texels): its 9030 triangles in 7 layers, their shading in 5,
    // the nodes in at least 2.
    let small = StorageLayout { page_bytes: 128 << 10, data: DataLayout { layer_row_bits: 0 } };
    let paged = SceneBuffers::upload_in(&ctx, &scene, small).unwrap();
    let layers = [&paged.nodes, &paged.triangles, &paged.shading].map(|i| i.layers());
    assert!(layers.iter().all(|&n| n >= 2), "layers of nodes, triangles and shading: {layers:?}");
    let one = renders(&scene, StorageLayout::for_device(&ctx));
    let many = renders(&scene, small);
    for ((a, b), name) in one.iter().zip(&many).zip(["pt", "bdpt"]) {
        assert!(a.mean_luminance() > 0.0, "{name}: a black image tests nothing");
        assert!(a.pixels == b.pixels, "{name}: the paged scene renders another image");
    }
}
