//! `vkmlt info`: devices, and a scene's statistics, BVH build figures and features.

use anyhow::Result;
use clap::Args;
use std::mem::size_of;
use std::path::PathBuf;
use vkmlt::layout::{BvhPair, GpuInstance, GpuShading, GpuTriangle};
use vkmlt::scene::bvh_pairs::pair_count;
use vkmlt::scene::{self, bvh, features::Features, LoadOptions, Scene};

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// A glTF scene to describe.
    pub scene: Option<PathBuf>,
    /// Camera to describe, by name.
    #[arg(long)]
    pub camera: Option<String>,
    /// Let the scene read files outside its directory (see `render --help`).
    #[arg(long)]
    pub allow_outside_files: bool,
}

pub fn run(args: InfoArgs) -> Result<()> {
    match vkmlt::gpu::list_devices() {
        Ok(devices) if !devices.is_empty() => {
            println!("Vulkan devices:");
            for d in devices {
                println!(
                    "  {}: {} ({}, Vulkan {}.{}.{}, {}), storage binding {} MiB, scene data image {} MiB, device memory {} MiB",
                    d.index,
                    d.name,
                    d.kind_name(),
                    d.api_version.0,
                    d.api_version.1,
                    d.api_version.2,
                    d.driver,
                    d.max_storage_buffer_range >> 20,
                    (vkmlt::gpu::DataLayout::for_device(&d.data_image).capacity(&d.data_image) * 16) >> 20,
                    d.device_local_bytes >> 20
                );
            }
        }
        Ok(_) => println!("Vulkan devices: none with Vulkan 1.2 compute"),
        Err(e) => println!("Vulkan devices: none ({e})"),
    }
    let Some(path) = args.scene else {
        return Ok(());
    };
    // As `render` loads it by default: the first animation's default shutter at time 0.
    let shutter = Some((0.0, scene::motion::DEFAULT_SHUTTER_SECONDS));
    let options = LoadOptions {
        camera: args.camera,
        allow_outside_files: args.allow_outside_files,
        shutter,
        ..Default::default()
    };
    let scene = scene::load(&path, &options)?;
    let options = LoadOptions { instancing: scene::instances::Mode::Off, ..options };
    for w in &scene.warnings {
        eprintln!("warning: {}: {w}", path.display());
    }
    let (lo, hi) = scene.bounds();
    println!("scene {}:", path.display());
    println!("  triangles: {} ({} degenerate dropped)", scene.triangles.len(), scene.degenerate_triangles);
    let inst = &scene.instancing;
    if !inst.instances.is_empty() {
        println!(
            "  instancing: {} meshes stored once ({} triangles) drawn by {} instances ({} triangles)",
            inst.meshes.len(),
            inst.stored_triangles(),
            inst.instances.len(),
            inst.drawn_triangles()
        );
    }
    println!("  materials: {}", scene.materials.len() - 1);
    println!("  emissive triangles: {}", scene.emissive_triangle_count());
    println!("  punctual lights: {}", scene.lights.len());
    println!("  bounds: {:?} .. {:?} (meters)", lo.to_array(), hi.to_array());
    let c = &scene.camera;
    println!(
        "  camera '{}': position {:?}, forward {:?}, vertical fov {:.2} deg",
        c.name,
        c.position.to_array(),
        c.forward.to_array(),
        c.yfov.to_degrees()
    );
    println!("  features: {}", Features::detect(&scene).describe());
    for a in &scene.animations {
        let posing = if scene.posed_by.is_some_and(|(i, _)| i == a.index) { " (poses the scene at 0 s)" } else { "" };
        println!("  animation {}{posing}", a.describe());
    }
    if let Some(m) = &scene.motion {
        let moving = (0..scene.triangles.len()).filter(|&i| m.moves(i)).count();
        let instances = (0..scene.instancing.instances.len()).filter(|&j| m.instance_moves(j)).count();
        println!(
            "  motion over the default shutter {} s to {} s: {} keys, {moving} moving triangles, {instances} moving \
             instances, {} BVH time segments",
            m.shutter.0,
            m.shutter.1,
            m.keys.len(),
            m.bvh_time_segments()
        );
    }
    let b = bvh::build(&scene.triangles);
    let n = scene.triangles.len() as f64;
    println!(
        "  BVH: {} nodes, depth {}, built in {:.3} s ({:.0} ns/triangle), {:.1} MiB ({:.1} bytes/triangle)",
        b.nodes.len(),
        b.depth,
        b.build_seconds,
        b.build_seconds * 1e9 / n,
        b.bytes() as f64 / (1 << 20) as f64,
        b.bytes() as f64 / n
    );
    let bytes = gpu_bytes(&scene, &b);
    let drawn = (scene.triangles.len() + inst.drawn_triangles()) as f64;
    println!(
        "  GPU scene: {:.1} MiB ({:.1} bytes/drawn triangle: BVH nodes, positions, shading, instance records)",
        bytes as f64 / (1 << 20) as f64,
        bytes as f64 / drawn
    );
    if !inst.instances.is_empty() {
        let flattened = scene::load(&path, &options)?;
        let flat = gpu_bytes(&flattened, &bvh::build(&flattened.triangles));
        println!(
            "  GPU scene flattened (--instancing off): {:.1} MiB; instancing saves {:.1} MiB ({:.1}x less)",
            flat as f64 / (1 << 20) as f64,
            (flat as f64 - bytes as f64) / (1 << 20) as f64,
            flat as f64 / bytes as f64
        );
    }
    Ok(())
}

/// What the GPU holds of a scene's geometry, bytes: BVH nodes, triangles and their shading (a
/// moving scene has a tree per time segment and its flat triangles once per key), and the
/// instances' meshes, trees and records; `b` is the BVH of its flat triangles.
fn gpu_bytes(scene: &Scene, b: &bvh::Bvh) -> usize {
    let (trees, keys) = scene.motion.as_ref().map_or((1, 1), |m| (m.bvh_time_segments(), m.keys.len()));
    let per_triangle = size_of::<GpuTriangle>() + size_of::<GpuShading>();
    let mut bytes = trees * pair_count(&b.nodes) * size_of::<BvhPair>() + keys * scene.triangles.len() * per_triangle;
    if !scene.instancing.instances.is_empty() {
        let two = vkmlt::two_level::build(scene, scene.triangles.len() as u32);
        bytes += two.nodes.len() * size_of::<BvhPair>()
            + two.triangles.len() * per_triangle
            + two.records.len() * size_of::<GpuInstance>();
    }
    bytes
}
