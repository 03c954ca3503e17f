//! What a cold start pays per kernel for a scene: WGSL to SPIR-V (naga), the SPIR-V's size, the
//! pipeline's creation, then each integrator's set-up and first two steps at 8x8. Run with
//! Mesa's shader cache off:
//! `MESA_SHADER_CACHE_DISABLE=true cargo run --release --example kernel_costs -- SCENE`.
//! lavapipe translates to NIR when the pipeline is created but compiles with LLVM at the first
//! dispatch, on its queue's thread: the first step's time less the second's is that compile.

use std::time::Instant;
use vkmlt::gpu::{shader, Context, DeviceChoice};
use vkmlt::integrator::Integrator;
use vkmlt::mlt::MltSettings;
use vkmlt::scene::{self, LoadOptions};
use vkmlt::scene_gpu::{self, FrameSettings, SceneBuffers};

fn seconds<T>(f: impl FnOnce() -> anyhow::Result<T>) -> anyhow::Result<(T, f64)> {
    let start = Instant::now();
    let value = f()?;
    Ok((value, start.elapsed().as_secs_f64()))
}

fn main() -> anyhow::Result<()> {
    let path = std::env::args().nth(1).unwrap_or_else(|| "scenes/caustic-sphere.gltf".into());
    let scene = scene::load(path.as_ref(), &LoadOptions::default())?;
    let ctx = Context::new(&DeviceChoice::from_arg_or_env(None))?;
    let buffers = SceneBuffers::upload(&ctx, &scene)?;
    let mut constants = buffers.constants(&buffers.features);
    constants.extend(MltSettings::default().constants());
    println!("{path} on {}: kernel, naga s, SPIR-V KiB, pipeline s, bindings", ctx.info.name);
    for name in ["pt", "bdpt", "mlt_start", "mlt_step"] {
        let (compiled, naga) = seconds(|| Ok(shader::compile(name, &constants)?))?;
        // ctx.kernel runs naga again (it does not keep the SPIR-V): take that share out.
        let (_, with_naga) = seconds(|| Ok(ctx.kernel(name, &constants)?))?;
        let kib = compiled.spirv.len() as f64 * 4.0 / 1024.0;
        println!("{name:<14} {naga:>6.3} {kib:>8.1} {:>8.3} {:>4}", with_naga - naga, compiled.bindings.len());
    }
    // Each integrator from its start, at 8x8: set-up (its pipelines, those above only where its
    // constants are the same; Metropolis also runs its bootstrap, whose first dispatch compiles
    // mlt_start), then two steps (a sample per pixel, an iteration of every chain).
    let fs = FrameSettings {
        width: 8,
        height: 8,
        max_depth: scene_gpu::DEFAULT_MAX_DEPTH,
        rr_depth: scene_gpu::DEFAULT_RR_DEPTH,
        seed: 1,
    };
    let frame = scene_gpu::gpu_frame(&scene, &buffers, &fs);
    let features = &buffers.features;
    let mlt = MltSettings { chains: 64, bootstrap: 1 << 10, ..Default::default() };
    println!("integrator, set-up s, first step s, second step s");
    for name in ["pt", "bdpt", "mlt"] {
        let (mut integrator, setup) = seconds(|| {
            Ok(match name {
                "pt" => Integrator::path_tracer(&ctx, &buffers, &frame, features)?,
                "bdpt" => Integrator::bidirectional(&ctx, &buffers, &frame, features)?,
                _ => Integrator::metropolis(&ctx, &buffers, &frame, features, &mlt)?,
            })
        })?;
        let (_, first) = seconds(|| Ok(integrator.advance(1)?))?;
        let (_, second) = seconds(|| Ok(integrator.advance(1)?))?;
        println!("{name:<14} {setup:>6.3} {first:>8.3} {second:>8.3}");
    }
    Ok(())
}
