//! Helpers shared by the integration tests: one Vulkan device per test binary, scene files
//! written from code, and small statistics.
#![allow(dead_code)]

pub mod gltf_writer;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, OnceLock};
use vkmlt::film::Image;
use vkmlt::gpu::{Context, DeviceChoice};
use vkmlt::pt::{PathTracer, PixelSampler, PtStats, StrategyFilter};
use vkmlt::scene::{self, LoadOptions, Scene};
use vkmlt::scene_gpu::{self, FrameSettings, SceneBuffers};

/// The device every test of this binary shares (lavapipe on CI), with the validation layer on
/// whenever it is installed.
pub fn ctx() -> Arc<Context> {
    static CTX: OnceLock<Arc<Context>> = OnceLock::new();
    CTX.get_or_init(|| {
        let validate = vkmlt::gpu::validation_layer_available();
        if !validate {
            eprintln!("note: the Vulkan validation layer is not installed; tests run without it");
        }
        Context::with_validation(&DeviceChoice::from_arg_or_env(None), validate)
            .expect("a Vulkan device (install mesa-vulkan-drivers)")
    })
    .clone()
}

/// Runs the `vkmlt` binary with `args`, with the validation layer where it is installed.
pub fn vkmlt(args: &[&str]) -> std::process::Output {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_vkmlt"));
    cmd.args(args);
    if vkmlt::gpu::validation_layer_available() {
        cmd.env("VKMLT_VALIDATE", "1");
    }
    cmd.output().unwrap()
}

/// The run failed with an error message containing each of `expected`, without a panic;
/// returns its stderr.
pub fn assert_fails_with(o: &std::process::Output, expected: &[&str]) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "should fail: {err}");
    assert!(!err.contains("panicked"), "must not panic: {err}");
    for e in expected {
        assert!(err.contains("error:") && err.contains(e), "expected '{e}' in: {err}");
    }
    err
}

/// Fails the test if the validation layer reported an error so far.
pub fn assert_no_validation_errors() {
    let n = vkmlt::gpu::VALIDATION_ERRORS.load(Ordering::Relaxed);
    assert_eq!(n, 0, "the Vulkan validation layer reported {n} errors (see stderr)");
}

/// A fresh directory under the system's temporary directory, vkmlt-test-PID-TAG-N. A test
/// binary's first call removes those of test processes that have ended, so that they do not pile
/// up (a failed test's files stay for inspection until the next test binary starts).
pub fn temp_dir(tag: &str) -> PathBuf {
    static N: AtomicU32 = AtomicU32::new(0);
    static SWEEP: std::sync::Once = std::sync::Once::new();
    SWEEP.call_once(remove_ended_runs_dirs);
    let dir = std::env::temp_dir().join(format!(
        "vkmlt-test-{}-{tag}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Removes the temporary directories of test processes that no longer run (Linux: no
/// /proc/PID; elsewhere nothing is removed, as a live process cannot be told apart).
fn remove_ended_runs_dirs() {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(std::env::temp_dir()) else { return };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(rest) = name.to_str().and_then(|n| n.strip_prefix("vkmlt-test-")) else { continue };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else { continue };
        if !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

pub fn repo_path(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// A scene of these triangles with default materials (as many as their indices need) and a
/// camera that no test looks through.
pub fn scene_of(triangles: Vec<vkmlt::scene::Triangle>) -> Scene {
    use glam::Vec3;
    let count = triangles.iter().map(|t| t.material).max().unwrap_or(0) + 1;
    Scene {
        path: "test".into(),
        triangles,
        instancing: Default::default(),
        materials: (0..count).map(|_| vkmlt::scene::Material::gltf_default()).collect(),
        camera: vkmlt::scene::Camera {
            name: String::new(),
            position: Vec3::Z,
            forward: Vec3::NEG_Z,
            up: Vec3::Y,
            right: Vec3::X,
            yfov: 1.0,
            aspect: None,
        },
        lights: vec![],
        images: vec![],
        uvs: vec![],
        warnings: vec![],
        degenerate_triangles: 0,
        content_hash: 0,
        animations: Vec::new(),
        posed_by: None,
        motion: None,
    }
}

pub fn load(path: &Path) -> Scene {
    scene::load(path, &LoadOptions::default()).unwrap()
}

/// The scene `rel` (a .gltf in the repository) with its JSON changed by `edit`, written to a
/// temporary directory tagged `tag` and loaded.
pub fn edited_scene(rel: &str, tag: &str, edit: impl FnOnce(&mut serde_json::Value)) -> Scene {
    let text = std::fs::read_to_string(repo_path(rel)).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
    edit(&mut json);
    let path = temp_dir(tag).join("scene.gltf");
    std::fs::write(&path, serde_json::to_string(&json).unwrap()).unwrap();
    load(&path)
}

pub fn write_and_load(w: &gltf_writer::GltfWriter, tag: &str) -> Scene {
    let path = temp_dir(tag).join("scene.gltf");
    w.write_gltf(&path);
    load(&path)
}

#[derive(Clone, Copy, Debug)]
pub struct PtRender {
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub max_depth: u32,
    pub rr_depth: u32,
    pub seed: u32,
    pub per_pass: u32,
    /// The path sampler, or bdpt's.
    pub sampler: PixelSampler,
    /// bdpt: the strategies rendered.
    pub strategies: StrategyFilter,
}

impl Default for PtRender {
    fn default() -> Self {
        PtRender {
            width: 32,
            height: 32,
            spp: 16,
            max_depth: scene_gpu::DEFAULT_MAX_DEPTH,
            rr_depth: scene_gpu::DEFAULT_RR_DEPTH,
            seed: 0,
            per_pass: 16,
            sampler: PixelSampler::Path,
            strategies: StrategyFilter::ALL,
        }
    }
}

impl PtRender {
    pub fn bdpt() -> Self {
        PtRender { sampler: PixelSampler::Bidirectional, ..Default::default() }
    }

    pub fn run(&self, scene: &Scene) -> (Image, PtStats) {
        let ctx = ctx();
        let buffers = SceneBuffers::upload(&ctx, scene).unwrap();
        let settings = FrameSettings {
            width: self.width,
            height: self.height,
            max_depth: self.max_depth,
            rr_depth: self.rr_depth,
            seed: self.seed,
        };
        let frame = scene_gpu::gpu_frame(scene, &buffers, &settings);
        let mut pt = PathTracer::with_sampler(&ctx, &buffers, &frame, &buffers.features, self.sampler).unwrap();
        pt.set_strategies(self.strategies);
        let out = pt.render_to(self.spp, self.per_pass).unwrap();
        assert_no_validation_errors();
        out
    }
}

/// Mean and standard error of the mean of independent values.
pub fn mean_and_error(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let v: Vec<f64> = values.collect();
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

pub fn channel(img: &Image, c: usize) -> impl Iterator<Item = f64> + '_ {
    img.pixels.iter().map(move |p| p[c] as f64)
}
