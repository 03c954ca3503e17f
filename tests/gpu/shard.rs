//! Sharded renders (src/shard.rs) against unsharded ones, for 1, 2, 3 and 7 shards: pt and bdpt
//! bit for bit in their fixed-point splats and to their own rounding in their float sums;
//! Metropolis bit for bit as one shard, and as 7 shards (independent renders of their share of
//! the chains: 146 or 147 of 1024, so the merge's weights differ) in agreement with bdpt per
//! block. Merges do not depend on the files' order.

use crate::common;
use crate::metropolis::check_renders_against_bdpt;
use std::path::PathBuf;
use std::sync::Arc;
use vkmlt::film::{Image, FILM_WORDS};
use vkmlt::layout::GpuFrame;
use vkmlt::mlt::{Mlt, MltSettings};
use vkmlt::pt::{PathTracer, PixelSampler};
use vkmlt::scene::Scene;
use vkmlt::scene_gpu::{self, FrameSettings, SceneBuffers};
use vkmlt::shard::{merge, Partial, PartialFilm, Shard};

const SHARD_COUNTS: [u32; 4] = [1, 2, 3, 7];
const SIDE: u32 = 16;

fn frame(scene: &Scene, buffers: &SceneBuffers, seed: u32) -> GpuFrame {
    let fs = FrameSettings {
        width: SIDE,
        height: SIDE,
        max_depth: scene_gpu::DEFAULT_MAX_DEPTH,
        rr_depth: scene_gpu::DEFAULT_RR_DEPTH,
        seed,
    };
    scene_gpu::gpu_frame(scene, buffers, &fs)
}

/// Writes `films` as the partial EXRs of shards 0..N in `dir`, as `vkmlt render --shard` does;
/// returns their paths, last shard first.
fn write_partials(dir: &std::path::Path, films: Vec<PartialFilm>) -> Vec<PathBuf> {
    let count = films.len() as u32;
    let settings = vec![("scene_hash".to_string(), "test".to_string())];
    let mut paths: Vec<PathBuf> = films
        .into_iter()
        .enumerate()
        .map(|(i, film)| {
            let path = dir.join(format!("part-{i}-of-{count}.exr"));
            let shard = Shard { index: i as u32, count };
            let partial =
                Partial { shard, width: SIDE, height: SIDE, film, settings: settings.clone(), metadata: vec![] };
            partial.write(&path).unwrap();
            path
        })
        .collect();
    paths.reverse();
    paths
}

/// The merge of `paths`, checked to be the same in the opposite order.
fn merged(paths: &[PathBuf]) -> Image {
    let image = merge(paths, false).unwrap().image;
    let reversed: Vec<PathBuf> = paths.iter().rev().cloned().collect();
    assert_eq!(merge(&reversed, false).unwrap().image, image, "the merge depends on the order of its files");
    image
}

/// Shard `shard`'s part of a render of `spp` samples per pixel.
fn pixel_shard(
    buffers: &Arc<SceneBuffers>,
    frame: &GpuFrame,
    sampler: PixelSampler,
    spp: u32,
    shard: Shard,
) -> PartialFilm {
    let ctx = common::ctx();
    let (first, end) = shard.range(spp as u64);
    let mut pt = PathTracer::with_sampler(&ctx, buffers, frame, &buffers.features, sampler).unwrap();
    pt.start_at_sample(first as u32);
    pt.render_to((end - first) as u32, 4).unwrap();
    assert_eq!(pt.stats.guarded, 0);
    pt.partial_film().unwrap()
}

#[test]
fn pixel_integrator_shards_merge_to_the_unsharded_render() {
    let dir = common::temp_dir("shard-pixel");
    // 14 samples: 7 shards get 2 each, 3 shards 4, 5 and 5.
    let spp = 14;
    for (name, sampler) in [("cornell-box", PixelSampler::Path), ("caustic-sphere", PixelSampler::Bidirectional)] {
        let scene = common::load(&common::repo_path(&format!("scenes/{name}.gltf")));
        let buffers = SceneBuffers::upload(&common::ctx(), &scene).unwrap();
        let frame = frame(&scene, &buffers, 3);
        let whole = pixel_shard(&buffers, &frame, sampler, spp, Shard::WHOLE);
        let whole_image = whole.image(SIDE, SIDE);
        assert!(whole_image.mean_luminance() > 0.0);
        for count in SHARD_COUNTS {
            let films: Vec<PartialFilm> =
                (0..count).map(|index| pixel_shard(&buffers, &frame, sampler, spp, Shard { index, count })).collect();
            // bdpt's light-tracing splats: the shards' fixed-point sums add to the whole's exactly.
            if let PartialFilm::Samples { splats: Some(whole_splats), .. } = &whole {
                let mut sums = vec![[0u64; 3]; whole_splats.words.len()];
                let mut light_paths = 0;
                for film in &films {
                    let PartialFilm::Samples { splats: Some(sp), .. } = film else {
                        panic!("a bdpt shard without splats")
                    };
                    light_paths += sp.light_paths;
                    for (s, w) in sums.iter_mut().zip(&sp.words) {
                        for c in 0..3 {
                            s[c] += (w[2 * c + 1] as u64) << 32 | w[2 * c] as u64;
                        }
                    }
                }
                assert_eq!(light_paths, whole_splats.light_paths);
                let words: Vec<[u32; FILM_WORDS]> = sums
                    .iter()
                    .map(|s| [0, 1, 2].map(|c| [s[c] as u32, (s[c] >> 32) as u32]).concat().try_into().unwrap())
                    .collect();
                assert!(words == whole_splats.words, "{name}, {count} shards: the splat films differ");
            }
            let image = merged(&write_partials(&dir, films));
            if count == 1 {
                assert_eq!(image, whole_image, "{name}: one shard is not the unsharded render");
                continue;
            }
            // The float sums: the unsharded render adds its spp samples in sequence in f32,
            // each add off by at most half an ulp of the sum so far, so its sum is within
            // (spp - 1) 2^-24 of the exact one (the samples are non-negative); the shards' sums,
            // added in f64 and rounded once, within (max shard spp) 2^-24. Their difference is
            // within 2 spp 2^-24 relative, and two more for the division by spp and the splats' add.
            let bound = (2 * spp + 2) as f32 * f32::EPSILON / 2.0;
            for (p, (m, w)) in image.pixels.iter().zip(&whole_image.pixels).enumerate() {
                for c in 0..3 {
                    assert!(
                        (m[c] - w[c]).abs() <= bound * w[c],
                        "{name}, {count} shards, pixel {p}: merged {} vs unsharded {} (bound {bound} relative)",
                        m[c],
                        w[c]
                    );
                }
            }
        }
    }
    common::assert_no_validation_errors();
}

/// Shard `shard`'s part of a Metropolis render of `whole` with `mutations_per_pixel` (every
/// shard runs the iterations of the whole render's chains).
fn mlt_shard(scene: &Scene, seed: u32, whole: &MltSettings, mutations_per_pixel: u32, shard: Shard) -> PartialFilm {
    let ctx = common::ctx();
    let buffers = SceneBuffers::upload(&ctx, scene).unwrap();
    let frame = frame(scene, &buffers, shard.seed(seed));
    let settings = shard.mlt_settings(whole).unwrap();
    let mut mlt = Mlt::new(&ctx, &buffers, &frame, &buffers.features, &settings).unwrap();
    let iterations = (mutations_per_pixel as u64 * (SIDE * SIDE) as u64).div_ceil(whole.chains as u64) as u32;
    mlt.iterate(iterations).unwrap();
    assert_eq!(mlt.stats.guarded + mlt.stats.bootstrap_guarded, 0);
    assert_eq!(mlt.stats.mutations, iterations as u64 * settings.chains as u64);
    mlt.partial_film().unwrap()
}

fn mlt_whole() -> MltSettings {
    MltSettings { chains: 1024, bootstrap: 1 << 15, restart_iterations: 8, ..Default::default() }
}

#[test]
fn one_metropolis_shard_is_the_unsharded_render() {
    let scene = common::load(&common::repo_path("scenes/cornell-box.gltf"));
    let ctx = common::ctx();
    let buffers = SceneBuffers::upload(&ctx, &scene).unwrap();
    let whole = mlt_whole();
    let mut mlt = Mlt::new(&ctx, &buffers, &frame(&scene, &buffers, 5), &buffers.features, &whole).unwrap();
    mlt.iterate(16).unwrap();
    let unsharded = mlt.image().unwrap();
    let dir = common::temp_dir("shard-mlt-one");
    let film = mlt_shard(&scene, 5, &whole, 64, Shard::WHOLE);
    assert_eq!(merged(&write_partials(&dir, vec![film])), unsharded);
    // Shares of chains and bootstrap add up to the whole render's.
    for count in SHARD_COUNTS {
        let shares: Vec<MltSettings> =
            (0..count).map(|index| Shard { index, count }.mlt_settings(&whole).unwrap()).collect();
        assert_eq!(shares.iter().map(|s| s.chains).sum::<u32>(), whole.chains);
        assert_eq!(shares.iter().map(|s| s.bootstrap).sum::<u32>(), whole.bootstrap);
        assert!(shares.iter().all(|s| s.restart_iterations == whole.restart_iterations));
    }
    common::assert_no_validation_errors();
}

#[test]
fn metropolis_shards_merge_to_an_image_that_agrees_with_bdpt() {
    let dir = common::temp_dir("shard-mlt");
    let count = 7;
    check_renders_against_bdpt(
        "cornell-box",
        |scene, seed| {
            let films =
                (0..count).map(|index| mlt_shard(scene, seed, &mlt_whole(), 64, Shard { index, count })).collect();
            merged(&write_partials(&dir, films))
        },
        "7 Metropolis shards",
    );
    common::assert_no_validation_errors();
}
