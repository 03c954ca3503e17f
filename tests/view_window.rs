//! `vkmlt view` in a real window: under Xvfb, screenshots with ImageMagick's `import` until the
//! render shows in the image region, then a clean exit after `--frames`. Without a display the
//! viewer must fail with a clear message.
//!
//! Needs Xvfb and ImageMagick (installed by .ci/install-deps). Where they are missing the test
//! says so on stderr and passes, unless VKMLT_REQUIRE_XVFB=1 (as in .ci/run), where it fails.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use vkmlt::view::state::Zoom;

/// The viewer's window, in logical pixels (src/commands/view.rs), and the control panel's width.
const WINDOW: (f32, f32) = (1024.0, 720.0);
const PANEL: f32 = 251.0;
const IMAGE: u32 = 64;

fn on_path(program: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|paths| std::env::split_paths(&paths).any(|dir| dir.join(program).is_file()))
}

/// Whether the window tests can run here; if not, says why (or fails where they are required).
fn tools_present() -> bool {
    let missing: Vec<_> = ["Xvfb", "import"].into_iter().filter(|p| !on_path(p)).collect();
    if missing.is_empty() {
        return true;
    }
    let message = format!("window test SKIPPED: {} not installed (Debian: xvfb, imagemagick)", missing.join(" and "));
    assert!(std::env::var("VKMLT_REQUIRE_XVFB").map_or(true, |v| v != "1"), "{message}");
    eprintln!("{message}");
    false
}

/// An Xvfb server on a free display number, stopped on drop.
struct Xvfb {
    child: Child,
    display: String,
}

impl Xvfb {
    fn start() -> Xvfb {
        let n = (90..200)
            .find(|n| {
                !Path::new(&format!("/tmp/.X11-unix/X{n}")).exists() && !Path::new(&format!("/tmp/.X{n}-lock")).exists()
            })
            .expect("a free X display number");
        let display = format!(":{n}");
        let child = Command::new("Xvfb")
            .args([&display, "-screen", "0", "1280x800x24", "-nolisten", "tcp"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start Xvfb");
        let socket = PathBuf::from(format!("/tmp/.X11-unix/X{n}"));
        let start = Instant::now();
        while !socket.exists() {
            assert!(start.elapsed() < Duration::from_secs(20), "Xvfb did not start on {display}");
            std::thread::sleep(Duration::from_millis(50));
        }
        Xvfb { child, display }
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The screen's RGB pixels and width, or None while there is nothing to grab yet.
fn screenshot(display: &str, path: &Path) -> Option<(Vec<u8>, u32)> {
    let ok = Command::new("import")
        .args(["-display", display, "-window", "root", &format!("png24:{}", path.display())])
        .status()
        .ok()?
        .success();
    if !ok {
        return None;
    }
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).ok()?));
    let mut reader = decoder.read_info().ok()?;
    let mut buf = vec![0; reader.output_buffer_size()?];
    let info = reader.next_frame(&mut buf).ok()?;
    let channels = info.color_type.samples();
    if channels < 3 || info.bit_depth != png::BitDepth::Eight {
        return None;
    }
    let rgb = buf[..info.buffer_size()].chunks(channels).flat_map(|p| [p[0], p[1], p[2]]).collect();
    Some((rgb, info.width))
}

/// Distinct colours and the spread of grey levels inside `rect` (x0, y0, x1, y1).
fn variety(rgb: &[u8], width: u32, rect: (u32, u32, u32, u32)) -> (usize, f64) {
    let mut colours = std::collections::HashSet::new();
    let mut levels = Vec::new();
    for y in rect.1..rect.3 {
        for x in rect.0..rect.2 {
            let i = 3 * (y * width + x) as usize;
            colours.insert([rgb[i], rgb[i + 1], rgb[i + 2]]);
            levels.push((rgb[i] as f64 + rgb[i + 1] as f64 + rgb[i + 2] as f64) / 3.0);
        }
    }
    let (mean, _) = common::mean_and_error(levels.iter().copied());
    let var = levels.iter().map(|l| (l - mean) * (l - mean)).sum::<f64>() / levels.len() as f64;
    (colours.len(), var.sqrt())
}

/// The Cornell box's look: its left wall is red, its right wall green. The outer eighths of the
/// image also hold floor and ceiling: measured red/green 3.5 on the left, green/red 1.4 on the
/// right; 1.2 asks for the walls' colour without depending on the exact mix.
fn red_left_green_right(rgb: &[u8], width: u32, rect: (u32, u32, u32, u32)) -> bool {
    let mean = |x0: u32, x1: u32, c: usize| {
        let mut sum = 0.0;
        for y in rect.1..rect.3 {
            for x in x0..x1 {
                sum += rgb[3 * (y * width + x) as usize + c] as f64;
            }
        }
        sum / ((x1 - x0) * (rect.3 - rect.1)) as f64
    };
    let strip = (rect.2 - rect.0) / 8;
    let (left, right) = ((rect.0, rect.0 + strip), (rect.2 - strip, rect.2));
    mean(left.0, left.1, 0) > 1.2 * mean(left.0, left.1, 1)
        && mean(right.0, right.1, 1) > 1.2 * mean(right.0, right.1, 0)
}

fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn the_viewer_shows_the_render_in_a_window_and_exits_when_done() {
    if !tools_present() {
        return;
    }
    let x = Xvfb::start();
    let dir = common::temp_dir("view");
    let frames = 120;
    let scene = common::repo_path("scenes/cornell-box.gltf");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_vkmlt"));
    cmd.args(["view", &scene.display().to_string(), "--integrator", "pt"])
        .args(["--width", &IMAGE.to_string(), "--height", &IMAGE.to_string(), "--frames", &frames.to_string()])
        .env("DISPLAY", &x.display)
        .env_remove("WAYLAND_DISPLAY")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if vkmlt::gpu::validation_layer_available() {
        cmd.env("VKMLT_VALIDATE", "1");
    }
    let mut child = cmd.spawn().unwrap();

    // Where the image is: centred in what the control panel leaves, fitted (a square here).
    let panel = egui::Rect::from_min_max(egui::pos2(PANEL, 0.0), egui::pos2(WINDOW.0, WINDOW.1));
    let r = vkmlt::view::ui::image_rect(panel, [IMAGE, IMAGE], Zoom::Fit, [0.0, 0.0], 1.0).shrink(20.0);
    let rect = (r.min.x as u32, r.min.y as u32, r.max.x as u32, r.max.y as u32);
    let shot = dir.join("screen.png");
    let start = Instant::now();
    let mut seen = None;
    while child.try_wait().unwrap().is_none() && start.elapsed() < Duration::from_secs(240) {
        if let Some((rgb, width)) = screenshot(&x.display, &shot) {
            let (colours, spread) = variety(&rgb, width, rect);
            // A render of the Cornell box: many colours and a wide spread of levels; a blank or
            // cleared region has one colour.
            if colours > 50 && spread > 10.0 && red_left_green_right(&rgb, width, rect) {
                seen = Some((colours, spread));
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let output = child.wait_with_output().unwrap();
    let (out, err) = text(&output);
    let (colours, spread) = seen.unwrap_or_else(|| panic!("the image never showed in {rect:?}; stderr: {err}"));
    eprintln!("image region: {colours} colours, grey-level spread {spread:.1}");
    assert!(output.status.success(), "the viewer failed: {err}");
    assert!(!err.contains("panicked") && !err.contains("validation error"), "{err}");
    // It closed itself after the frames asked for, and said what it did.
    assert!(out.contains(&format!("view: {frames} frames in")), "summary missing: {out}");
    assert!(out.contains(", 0 guarded"), "{out}");
}

#[test]
fn without_a_display_the_viewer_says_so_and_suggests_render() {
    let scene = common::repo_path("scenes/cornell-box.gltf");
    let output = Command::new(env!("CARGO_BIN_EXE_vkmlt"))
        .args(["view", &scene.display().to_string(), "--frames", "1"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("WAYLAND_SOCKET")
        .output()
        .unwrap();
    let (_, err) = text(&output);
    assert!(!output.status.success(), "should fail without a display: {err}");
    // One clean sentence: no source path of winit's, no doubled period.
    assert_eq!(
        err.trim(),
        "error: cannot open a window: no display is set (DISPLAY or WAYLAND_DISPLAY); `vkmlt render` renders without one"
    );
    assert!(!err.contains("panicked"), "{err}");
}
