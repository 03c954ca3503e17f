//! The command line against mistyped and hostile options: outputs that are inputs, devices,
//! missing directories, stale temporaries, meaningless time budgets and unknown devices give a
//! clear error before any rendering, and never touch an existing file.

mod common;

use common::assert_fails_with;

use std::path::Path;
use std::process::{Command, Output};

fn vkmlt_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_vkmlt"));
    cmd.args(args).env_remove("VKMLT_DEVICE");
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().unwrap()
}

fn vkmlt(args: &[&str]) -> Output {
    vkmlt_env(args, &[])
}

/// A copy of the Cornell box in a fresh directory (tests here may try to overwrite it).
fn scene_copy(tag: &str) -> std::path::PathBuf {
    let dir = common::temp_dir(tag);
    let path = dir.join("cornell.gltf");
    std::fs::copy(common::repo_path("scenes/cornell-box.gltf"), &path).unwrap();
    path
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `vkmlt render SCENE EXTRA...` of one sample per pixel at 8x8.
fn render_8x8(scene: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["render", s(scene)];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--spp", "1", "--width", "8", "--height", "8"]);
    vkmlt(&args)
}

#[test]
fn outputs_that_are_inputs_or_each_other_are_refused() {
    let scene = scene_copy("out-is-in");
    let before = std::fs::read(&scene).unwrap();
    let run = |extra: &[&str]| render_8x8(&scene, extra);
    assert_fails_with(&run(&["-o", s(&scene)]), &["-o", "is the same file as the input"]);
    let exr = scene.with_file_name("x.exr");
    assert_fails_with(&run(&["-o", s(&exr), "--png", s(&scene)]), &["--png", "same file as the input"]);
    assert_fails_with(&run(&["-o", s(&exr), "--png", s(&exr)]), &["--png", "same file as -o"]);
    // The same file by another name.
    let dotted = scene.parent().unwrap().join(".").join("cornell.gltf");
    assert_fails_with(&run(&["-o", s(&dotted)]), &["same file as the input"]);
    assert_eq!(std::fs::read(&scene).unwrap(), before, "the scene must be untouched");
    assert!(!exr.exists());
}

#[test]
fn non_regular_outputs_and_missing_directories_are_refused_before_rendering() {
    let scene = scene_copy("out-special");
    let dir = scene.parent().unwrap();
    // A FIFO stands in for a device file (as root, -o /dev/null used to replace /dev/null).
    let fifo = dir.join("pipe.exr");
    if Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success()) {
        let o = vkmlt(&["render", s(&scene), "-o", s(&fifo), "--spp", "1", "--width", "8", "--height", "8"]);
        assert_fails_with(&o, &["pipe.exr", "not a regular file"]);
        use std::os::unix::fs::FileTypeExt;
        assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo(), "the FIFO must stay");
    }
    let a_dir = dir.join("a-directory.exr");
    std::fs::create_dir(&a_dir).unwrap();
    let o = vkmlt(&["render", s(&scene), "-o", s(&a_dir), "--spp", "1", "--width", "8", "--height", "8"]);
    assert_fails_with(&o, &["not a regular file"]);
    // A missing directory is found at once, not after the render (64 spp at 512x512 would take
    // a minute here; the check must come first).
    let start = std::time::Instant::now();
    let missing = dir.join("no-such-dir").join("x.exr");
    let o = vkmlt(&["render", s(&scene), "-o", s(&missing)]);
    assert_fails_with(&o, &["no-such-dir", "does not exist"]);
    let png = dir.join("no-such-dir").join("x.png");
    let o = vkmlt(&["render", s(&scene), "-o", s(&dir.join("ok.exr")), "--png", s(&png)]);
    assert_fails_with(&o, &["--png", "does not exist"]);
    assert!(start.elapsed().as_secs() < 20, "the output checks must come before the render");
}

/// An output named with another format's extension is refused before any work (`-o out.jpg`
/// wrote OpenEXR that image viewers then failed to open); other names are the user's choice.
#[test]
fn outputs_named_as_another_format_are_refused() {
    let scene = scene_copy("out-format");
    let dir = scene.parent().unwrap();
    let render = |extra: &[&str]| render_8x8(&scene, extra);
    for name in ["out.png", "out.JPG", "out.tiff"] {
        assert_fails_with(&render(&["-o", s(&dir.join(name))]), &["-o", name, "OpenEXR", "--png"]);
    }
    assert_fails_with(&render(&["-o", s(&dir.join("ok.exr")), "--png", s(&dir.join("p.exr"))]), &["--png", "PNG"]);
    let o = vkmlt(&["bench", s(&scene), "--throughput", "--csv", s(&dir.join("t.png")), "--time", "1"]);
    assert_fails_with(&o, &["--csv", "CSV"]);
    assert!(!dir.join("ok.exr").exists(), "nothing is written");
    // An extension of no known format (a frame number) and the EXR extension in capitals are kept.
    for name in ["frame.0001", "FRAME.EXR"] {
        let o = render(&["-o", s(&dir.join(name)), "--quiet"]);
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(dir.join(name).is_file());
    }
}

#[test]
fn stale_temporaries_of_a_killed_write_are_removed() {
    let dir = common::temp_dir("stale");
    let target = dir.join("out.png");
    // A pid far above any pid_max (4194304) runs no process; the live process's own is kept.
    let stale = dir.join(".out.png.999999999.tmp");
    let live = dir.join(format!(".out.png.{}.tmp", std::process::id()));
    let other = dir.join(".other.png.999999999.tmp");
    for p in [&stale, &live, &other] {
        std::fs::write(p, b"half a file").unwrap();
    }
    vkmlt::output::write_atomically(&target, |tmp| Ok(std::fs::write(tmp, b"whole")?)).unwrap();
    assert_eq!(std::fs::read(&target).unwrap(), b"whole");
    assert!(!stale.exists(), "a dead process's temporary of the same output is removed");
    assert!(other.exists(), "another output's temporary stays");
}

#[test]
fn time_budgets_and_devices_are_checked_with_clear_messages() {
    let scene = common::repo_path("scenes/cornell-box.gltf");
    let dir = common::temp_dir("time");
    let out = dir.join("x.exr");
    for value in ["1e300", "-1", "0", "inf", "nan"] {
        let o = vkmlt(&["render", s(&scene), "-o", s(&out), "--time", value]);
        assert_fails_with(&o, &["--time must be a number of seconds in (0, 2592000]"]);
    }
    let o = vkmlt(&["render", s(&scene), "-o", s(&out), "--checkpoint", "-5", "--spp", "1"]);
    assert_fails_with(&o, &["--checkpoint must be"]);
    // An unknown device lists the devices there are, and says where the choice came from.
    let small = ["--spp", "1", "--width", "8", "--height", "8"];
    let mut args = vec!["render", s(&scene), "-o", s(&out), "--device", "7"];
    args.extend_from_slice(&small);
    let err =
        assert_fails_with(&vkmlt(&args), &["no Vulkan device matches '7' (from --device)", "the devices are: 0: "]);
    assert!(!err.contains("install a Vulkan driver"), "{err}");
    let mut args = vec!["render", s(&scene), "-o", s(&out)];
    args.extend_from_slice(&small);
    assert_fails_with(&vkmlt_env(&args, &[("VKMLT_DEVICE", "no-such-gpu")]), &["(from VKMLT_DEVICE)"]);
    assert!(!out.exists());
}

#[test]
fn hostile_scenes_fail_cleanly_from_the_command_line() {
    let dir = common::temp_dir("cli-hostile-scene");
    let scene = dir.join("scene.gltf");
    std::fs::write(&scene, br#"{"asset": {"version": "2.0"}, "buffers": [{"byteLength": 4, "uri": "/etc/passwd"}]}"#)
        .unwrap();
    let out = dir.join("x.exr");
    let err =
        assert_fails_with(&vkmlt(&["render", s(&scene), "-o", s(&out)]), &["absolute path", "--allow-outside-files"]);
    assert!(!err.contains("root:"), "{err}");
    assert_fails_with(&vkmlt(&["info", s(&scene)]), &["absolute path"]);
    assert!(!out.exists());
}
