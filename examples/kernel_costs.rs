//! What a cold start pays per kernel for a scene: WGSL to SPIR-V (naga), the SPIR-V's size, and
//! the pipeline's creation. Run with Mesa's shader cache off:
//! `MESA_SHADER_CACHE_DISABLE=true cargo run --release --example kernel_costs -- SCENE`.
//! lavapipe translates to NIR when the pipeline is created but compiles with LLVM at the first
//! dispatch, on its queue's thread: that larger share shows in `vkmlt render`'s "GPU time" line
//! (cold against warm), not here.

use std::time::Instant;
use vkmlt::gpu::{shader, Context, DeviceChoice};
use vkmlt::mlt::MltSettings;
use vkmlt::scene::{self, LoadOptions};
use vkmlt::scene_gpu::SceneBuffers;

fn main() -> anyhow::Result<()> {
    let path = std::env::args().nth(1).unwrap_or_else(|| "scenes/caustic-sphere.gltf".into());
    let scene = scene::load(path.as_ref(), &LoadOptions::default())?;
    let ctx = Context::new(&DeviceChoice::from_arg_or_env(None))?;
    let buffers = SceneBuffers::upload(&ctx, &scene)?;
    let mut constants = buffers.constants(&buffers.features);
    constants.extend(MltSettings::default().constants());
    println!("{path} on {}: kernel, naga s, SPIR-V KiB, pipeline s, bindings", ctx.info.name);
    for name in ["pt", "bdpt", "mlt_start", "mlt_step"] {
        let start = Instant::now();
        let compiled = shader::compile(name, &constants)?;
        let naga = start.elapsed().as_secs_f64();
        let start = Instant::now();
        ctx.kernel(name, &constants)?;
        // ctx.kernel runs naga again (it does not keep the SPIR-V): take that share out.
        let pipeline = start.elapsed().as_secs_f64() - naga;
        let kib = compiled.spirv.len() as f64 * 4.0 / 1024.0;
        println!("{name:<14} {naga:>6.3} {kib:>8.1} {pipeline:>8.3} {:>4}", compiled.bindings.len());
    }
    Ok(())
}
