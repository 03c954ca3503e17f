//! The `vkmlt` command line as a user runs it: outputs, summaries and clear errors.

mod common;

use common::vkmlt;
use std::path::Path;
use std::process::{Command, Output};

fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// The run failed with a message containing `expected`, and did not panic.
fn assert_fails_with(o: &Output, expected: &str) {
    common::assert_fails_with(o, &[expected]);
}

fn cornell() -> String {
    common::repo_path("scenes/cornell-box.gltf").display().to_string()
}

#[test]
fn render_writes_exr_with_metadata_and_png() {
    let dir = common::temp_dir("cli");
    let exr = dir.join("out.exr");
    let png = dir.join("out.png");
    let o = vkmlt(&[
        "render",
        &cornell(),
        "-o",
        exr.to_str().unwrap(),
        "--spp",
        "2",
        "--width",
        "40",
        "--height",
        "30",
        "--png",
        png.to_str().unwrap(),
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("validation error"), "{err}");
    assert!(out.contains("2 spp") && out.contains("samples/s") && out.contains("rays/s"), "summary line: {out}");
    let img = vkmlt::film::Image::read_exr(&exr).unwrap();
    assert_eq!((img.width, img.height), (40, 30));
    assert!(img.is_finite() && img.mean_luminance() > 0.0);
    let meta = vkmlt::film::Image::read_exr_metadata(&exr).unwrap();
    let get = |k: &str| {
        meta.iter().find(|(key, _)| key == k).map(|(_, v)| v.clone()).unwrap_or_else(|| panic!("no {k} in {meta:?}"))
    };
    assert_eq!(get("integrator"), "pt");
    assert_eq!(get("samples_per_pixel"), "2");
    assert_eq!(get("seed"), "0");
    assert!(get("scene").ends_with("cornell-box.gltf"));
    for k in ["seconds", "device", "version", "max_depth"] {
        assert!(!get(k).is_empty());
    }
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let info = decoder.read_info().unwrap();
    assert_eq!((info.info().width, info.info().height), (40, 30));
    // No temporary files are left beside the outputs.
    let names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 2, "{names:?}");
}

#[test]
fn default_size_follows_the_camera_with_512_on_the_long_side() {
    let dir = common::temp_dir("cli-size");
    let exr = dir.join("out.exr");
    let o = vkmlt(&["render", &cornell(), "-o", exr.to_str().unwrap(), "--spp", "1", "--height", "16", "--quiet"]);
    assert!(o.status.success(), "{}", text(&o).1);
    let img = vkmlt::film::Image::read_exr(&exr).unwrap();
    assert_eq!((img.width, img.height), (16, 16), "the Cornell camera is square");
    assert!(text(&o).0.is_empty(), "--quiet prints no summary");
}

#[test]
fn bad_sizes_fail_clearly_and_keep_the_old_output() {
    let dir = common::temp_dir("cli-bad");
    let exr = dir.join("out.exr");
    std::fs::write(&exr, b"earlier render").unwrap();
    let o = vkmlt(&["render", &cornell(), "-o", exr.to_str().unwrap(), "--width", "0", "--height", "8"]);
    assert_fails_with(&o, "at least 1 pixel");
    let o =
        vkmlt(&["render", &cornell(), "-o", exr.to_str().unwrap(), "--width", "100000", "--height", "8", "--spp", "1"]);
    assert_fails_with(&o, "image size 100000x8");
    let o = vkmlt(&[
        "render",
        &cornell(),
        "-o",
        exr.to_str().unwrap(),
        "--width",
        "16000",
        "--height",
        "16000",
        "--spp",
        "1",
    ]);
    assert_fails_with(&o, "more than one storage binding may hold");
    assert_eq!(std::fs::read(&exr).unwrap(), b"earlier render", "a failed render must not touch the output");
}

#[test]
fn bad_arguments_and_files_fail_clearly() {
    let dir = common::temp_dir("cli-args");
    let exr = dir.join("out.exr");
    let missing = dir.join("no-such-scene.gltf");
    let o = vkmlt(&["render", missing.to_str().unwrap(), "-o", exr.to_str().unwrap()]);
    assert_fails_with(&o, "no-such-scene.gltf");
    let o = vkmlt(&["render", &cornell(), "-o", exr.to_str().unwrap(), "--max-depth", "0"]);
    assert_fails_with(&o, "--max-depth");
    let o = vkmlt(&["render", &cornell(), "-o", "/nonexistent-dir/out.exr", "--spp", "1", "--width", "8"]);
    assert_fails_with(&o, "/nonexistent-dir");
    let o = vkmlt(&["render", &cornell(), "-o", exr.to_str().unwrap(), "--device", "no-such-gpu"]);
    assert_fails_with(&o, "no-such-gpu");
    assert!(!Path::new(&exr).exists());
}

#[test]
fn info_describes_devices_and_the_scene() {
    let o = vkmlt(&["info", &cornell()]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains("Vulkan devices:") && out.contains("0: "), "{out}");
    assert!(out.contains("triangles: 32"), "{out}");
    assert!(out.contains("BVH:") && out.contains("bytes/triangle"), "{out}");
    assert!(out.contains("features: lambertian"), "{out}");
}

#[test]
fn info_reports_what_instancing_saves() {
    let o = vkmlt(&["info", &common::repo_path("scenes/sphere-field.gltf").display().to_string()]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let stored = "instancing: 1 meshes stored once (3968 triangles) drawn by 100 instances (396800 triangles)";
    assert!(out.contains(stored) && out.contains("instancing saves"), "{out}");
    assert!(out.contains("10 moving instances"), "{out}");
}

#[test]
fn metropolis_render_reports_and_records_its_statistics() {
    let dir = common::temp_dir("cli-mlt");
    let exr = dir.join("mlt.exr");
    let o = vkmlt(&[
        "render",
        &cornell(),
        "-o",
        exr.to_str().unwrap(),
        "--integrator",
        "mlt",
        "--mutations-per-pixel",
        "4",
        "--chains",
        "1024",
        "--bootstrap",
        "4096",
        "--width",
        "32",
        "--height",
        "32",
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    for s in ["mutations/s", "acceptance", "b ", "4.096k mutations (1024 chains x 4)"] {
        assert!(out.contains(s), "'{s}' in summary: {out}");
    }
    let meta = vkmlt::film::Image::read_exr_metadata(&exr).unwrap();
    let get =
        |k: &str| meta.iter().find(|(key, _)| key == k).map(|(_, v)| v.clone()).unwrap_or_else(|| panic!("no {k}"));
    assert_eq!(get("integrator"), "mlt");
    assert_eq!(get("chains"), "1024");
    assert_eq!(get("mutations"), "4096");
    assert_eq!(get("guarded_samples"), "0");
    assert!(get("b").parse::<f64>().unwrap() > 0.0);
}

#[test]
fn bad_metropolis_arguments_fail_clearly() {
    let dir = common::temp_dir("cli-mlt-bad");
    let exr = dir.join("out.exr");
    let base = ["render", &cornell(), "-o", exr.to_str().unwrap(), "--integrator", "mlt"];
    let with = |extra: &[&str]| vkmlt(&[&base[..], extra].concat());
    assert_fails_with(&with(&["--chains", "0"]), "--chains must be at least 1");
    assert_fails_with(&with(&["--large-step", "1.5"]), "--large-step must lie in [0, 1]");
    assert_fails_with(&with(&["--large-step", "-0.5"]), "--large-step must lie in [0, 1]");
    assert_fails_with(&with(&["--mutation-size", "0.1,0.01"]), "--mutation-size");
    assert_fails_with(&with(&["--chains", "4000000000", "--width", "8"]), "fits at most");
    assert_fails_with(&with(&["--spp", "4"]), "--mutations-per-pixel");
    assert!(!exr.exists());
}

#[test]
fn checkpoints_write_whole_images_during_the_render() {
    let dir = common::temp_dir("cli-checkpoint");
    let exr = dir.join("ckpt.exr");
    let mut child = Command::new(env!("CARGO_BIN_EXE_vkmlt"))
        .args([
            "render",
            &cornell(),
            "-o",
            exr.to_str().unwrap(),
            "--integrator",
            "mlt",
            "--chains",
            "1024",
            "--bootstrap",
            "4096",
        ])
        .args(["--width", "32", "--height", "32", "--time", "6", "--checkpoint", "0.5", "--quiet"])
        .spawn()
        .unwrap();
    // The checkpoint appears while the render still runs, and reads as a whole image.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    let mut seen_while_running = false;
    while std::time::Instant::now() < deadline {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if exr.exists() {
            let img = vkmlt::film::Image::read_exr(&exr).unwrap();
            assert_eq!((img.width, img.height), (32, 32));
            seen_while_running = true;
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let status = child.wait().unwrap();
    assert!(status.success());
    assert!(seen_while_running, "no checkpoint appeared during a 6 s render with --checkpoint 0.5");
}

/// A 16x16 path-traced reference of the Cornell box (256 spp).
fn small_reference(dir: &Path, spp: u32) -> std::path::PathBuf {
    let reference = dir.join("reference.exr");
    let spp = spp.to_string();
    let o = vkmlt(&[
        "render",
        &cornell(),
        "-o",
        reference.to_str().unwrap(),
        "--spp",
        &spp,
        "--width",
        "16",
        "--height",
        "16",
        // Not the renders' seed 0: a reference made of their own first samples would make their
        // error rise once they pass them.
        "--seed",
        "7",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o).1);
    reference
}

fn csv_rows(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(str::to_string).collect();
    (header, lines.map(|l| l.split(',').map(str::to_string).collect()).collect())
}

#[test]
fn bench_writes_its_table_csv_and_plot() {
    let dir = common::temp_dir("cli-bench");
    // pt reaches about 1500 samples per pixel a second at 16x16 on lavapipe: its rows (at 1/64,
    // 1/16, 1/4 and all of --time) reach about 70, 1000, 5000 and 22000. Against 256 samples the
    // later rows only measure the reference's own noise, and the error stopped falling; against
    // 16384 it fell from 8.0e-3 to 1.0e-3, 1.4e-4 and 1.1e-4.
    let reference = small_reference(&dir, 16384);
    let (csv, plot) = (dir.join("bench.csv"), dir.join("bench.png"));
    let o = vkmlt(&[
        "bench",
        &cornell(),
        "--reference",
        reference.to_str().unwrap(),
        // Long enough for the Metropolis kernels' cold compilation (about 10 s on lavapipe
        // with Mesa's shader cache empty) to leave moments to measure.
        "--time",
        "14",
        "--points",
        "4",
        "--csv",
        csv.to_str().unwrap(),
        "--plot",
        plot.to_str().unwrap(),
        "--chains",
        "256",
        "--bootstrap",
        "4096",
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains("relmse"), "table: {out}");
    let (header, rows) = csv_rows(&csv);
    assert_eq!(
        header.join(","),
        "integrator,point,seconds,per_pixel,per_pixel_unit,rmse,relmse,mrse,mean_luminance,luminance_difference,b,\
b_low,b_high"
    );
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for (integrator, unit) in [("pt", "samples"), ("mlt", "mutations")] {
        let mine: Vec<&Vec<String>> = rows.iter().filter(|r| r[0] == integrator).collect();
        // Moments inside the set-up (kernels, bootstrap) are left out: at most 4 rows, each new.
        assert!(!mine.is_empty() && mine.len() <= 4, "{integrator}: {} rows", mine.len());
        let seconds: Vec<f64> = mine.iter().map(|r| r[col("seconds")].parse().unwrap()).collect();
        assert!(seconds.windows(2).all(|w| w[1] >= w[0]), "{integrator}: time must not go back: {seconds:?}");
        let per_pixel: Vec<f64> = mine.iter().map(|r| r[col("per_pixel")].parse().unwrap()).collect();
        assert!(per_pixel[0] > 0.0 && per_pixel.windows(2).all(|w| w[1] > w[0]), "{integrator}: {per_pixel:?}");
        assert!(mine.iter().all(|r| r[col("per_pixel_unit")] == unit));
        let has_b = mine.iter().all(|r| !r[col("b")].is_empty() && !r[col("b_low")].is_empty());
        assert_eq!(has_b, integrator == "mlt", "b and its interval are Metropolis'");
        if integrator == "pt" {
            assert!(mine.len() >= 2, "pt starts within 0.75 s");
            let first: f64 = mine[0][col("relmse")].parse().unwrap();
            let last: f64 = mine[mine.len() - 1][col("relmse")].parse().unwrap();
            assert!(last < first, "pt error must fall from the first row ({first}) to the last ({last})");
        }
    }
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&plot).unwrap()));
    assert!(decoder.read_info().unwrap().info().width > 0);
}

#[test]
fn bench_throughput_writes_rates_per_integrator() {
    let dir = common::temp_dir("cli-throughput");
    let csv = dir.join("rates.csv");
    let args = ["bench", &cornell(), "--throughput", "--integrators", "pt,mlt", "--time", "1", "--width", "32"];
    let o = vkmlt(&[&args[..], &["--height", "32", "--chains", "256", "--csv", csv.to_str().unwrap()]].concat());
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains("rays/s"), "table: {out}");
    let (header, rows) = csv_rows(&csv);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    assert_eq!(rows.iter().map(|r| r[0].as_str()).collect::<Vec<_>>(), ["pt", "mlt"]);
    for (row, unit) in rows.iter().zip(["samples", "mutations"]) {
        assert_eq!(row[col("path_unit")], unit);
        let number = |name: &str| row[col(name)].parse::<f64>().unwrap();
        // Every path traces its camera ray at least: rates and rays per path are positive.
        assert!(number("paths") > 0.0 && number("paths_per_second") > 0.0, "{row:?}");
        assert!(number("rays_per_path") >= 1.0, "{row:?}");
        let rate = number("paths") / number("seconds");
        assert!((rate / number("paths_per_second") - 1.0).abs() < 1e-3, "{row:?}");
        // Without restarts a rate is at least the window's; with their share at most that.
        let (without, with) = (number("paths_per_second_without_restarts"), number("paths_per_second_with_restarts"));
        assert!(without >= number("paths_per_second") * (1.0 - 1e-3) && with > 0.0 && with <= without, "{row:?}");
    }
    // Metropolis prices its restarts (one timed after the window if it held none).
    assert!(out.contains("restarts: one per "), "table: {out}");
    // A reference and --throughput exclude each other; one of them is needed.
    let o = vkmlt(&["bench", &cornell(), "--throughput", "--reference", "x.exr"]);
    assert!(!o.status.success() && text(&o).1.contains("cannot be used with"), "{}", text(&o).1);
    let o = vkmlt(&["bench", &cornell()]);
    assert!(!o.status.success() && text(&o).1.contains("--reference"), "{}", text(&o).1);
}

#[test]
fn scale_reports_each_chain_count() {
    let dir = common::temp_dir("cli-scale");
    let reference = small_reference(&dir, 256);
    let csv = dir.join("scale.csv");
    let o = vkmlt(&[
        "scale",
        &cornell(),
        "--chains",
        "256,1k,4000M",
        "--mutations-per-pixel",
        "4",
        "--reference",
        reference.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
        "--bootstrap",
        "4096",
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains("does not fit"), "{out}");
    let (header, rows) = csv_rows(&csv);
    assert_eq!(rows.len(), 3);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    assert_eq!((rows[0][0].as_str(), rows[1][0].as_str()), ("256", "1024"));
    for r in &rows[..2] {
        assert_eq!(r[col("fits")], "true");
        assert_eq!(r[col("mutations")].parse::<u64>().unwrap(), 4 * 256, "4 mutations per pixel of 16x16");
        assert!(r[col("mutations_per_second")].parse::<f64>().unwrap() > 0.0);
        assert!(r[col("relmse_equal_mutations")].parse::<f64>().unwrap() > 0.0);
        assert!(r[col("relmse_equal_time")].parse::<f64>().unwrap() > 0.0);
    }
    assert_eq!(rows[2][col("fits")], "false");
}

#[test]
fn a_reference_of_another_size_is_a_clear_error() {
    let dir = common::temp_dir("cli-bench-size");
    let reference = small_reference(&dir, 256);
    let o = vkmlt(&[
        "bench",
        &cornell(),
        "--reference",
        reference.to_str().unwrap(),
        "--width",
        "20",
        "--height",
        "16",
        "--time",
        "1",
    ]);
    assert_fails_with(&o, "the reference is 16x16 but the render is 20x16");
    let o =
        vkmlt(&["scale", &cornell(), "--reference", reference.to_str().unwrap(), "--width", "8", "--chains", "256"]);
    assert_fails_with(&o, "the reference is 16x16");
}

#[test]
fn render_says_its_phases_and_the_files_it_wrote() {
    let dir = common::temp_dir("cli-phases");
    let run = |args: &[&str]| Command::new(env!("CARGO_BIN_EXE_vkmlt")).current_dir(&dir).args(args).output().unwrap();
    // No -o: SCENE_STEM.exr in the working directory; --png alone: beside it.
    let o = run(&["render", &cornell(), "--spp", "2", "--width", "8", "--height", "8", "--png"]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(dir.join("cornell-box.exr").is_file() && dir.join("cornell-box.png").is_file());
    assert!(out.contains("wrote cornell-box.exr, cornell-box.png"), "{out}");
    // Not a terminal: plain lines, one per phase and per tenth of the render, in its units.
    assert!(err.starts_with("loading the scene\ncompiling kernels\n"), "{err}");
    assert!(err.contains("rendering 100%: 2.0/2 samples per pixel"), "{err}");
    let o = run(&[
        "render",
        &cornell(),
        "-o",
        "m.exr",
        "--integrator",
        "mlt",
        "--mutations-per-pixel",
        "4",
        "--width",
        "8",
        "--height",
        "8",
        "--chains",
        "64",
        "--bootstrap",
        "65536",
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let phases = [
        "loading the scene",
        "compiling kernels",
        "bootstrap 0%",
        "bootstrap 50%",
        "bootstrap 100%",
        "starting chains",
        "rendering 100%",
    ];
    let mut at = 0;
    for p in phases {
        let found = err[at..].find(p).unwrap_or_else(|| panic!("'{p}' missing or out of order in: {err}"));
        at += found;
    }
    assert!(err.contains("mutations per pixel") && err.contains("mutations/s"), "{err}");
    assert!(out.contains("wrote m.exr"), "{out}");
    // --quiet: nothing on either stream.
    let o = run(&["render", &cornell(), "-o", "q.exr", "--spp", "1", "--width", "8", "--height", "8", "--quiet"]);
    assert!(o.status.success() && o.stdout.is_empty() && o.stderr.is_empty(), "{:?}", text(&o));
}

#[test]
fn metropolis_without_light_writes_its_black_image_after_one_step() {
    let dir = common::temp_dir("cli-dark");
    let mut g = common::gltf_writer::GltfWriter::default();
    let floor = g.material(&common::gltf_writer::MaterialDesc::diffuse("floor", [0.5; 3]));
    let mesh = g.quads(&[[[-1.0, 0.0, -1.0], [-1.0, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 0.0, -1.0]]], Some(floor));
    g.mesh_node(mesh);
    g.camera("above", [0.0, 2.0, 2.0], [0.0; 3], [0.0, 1.0, 0.0], 0.8, Some(1.0));
    let scene = dir.join("dark.gltf");
    g.write_gltf(&scene);
    let exr = dir.join("dark.exr");
    let args = ["--integrator", "mlt", "--time", "20", "--chains", "1024", "--bootstrap", "4096"];
    let size = ["--width", "16", "--height", "16"];
    let o = vkmlt(&[&["render", scene.to_str().unwrap(), "-o", exr.to_str().unwrap()][..], &args, &size].concat());
    let (out, err) = text(&o);
    assert!(o.status.success() && err.contains("b = 0"), "{err}");
    // No rate of mutations that traced nothing.
    assert!(out.contains("no path traced (b = 0)") && !out.contains("mutations/s"), "{out}");
    let meta = vkmlt::film::Image::read_exr_metadata(&exr).unwrap();
    let get = |k: &str| meta.iter().find(|(key, _)| key == k).map(|(_, v)| v.clone()).unwrap();
    // One iteration of the 1024 chains, not as many as fit in 20 s of tracing nothing.
    assert_eq!(get("mutations"), "1024");
    assert_eq!(get("b").parse::<f64>().unwrap(), 0.0);
    assert!(vkmlt::film::Image::read_exr(&exr).unwrap().pixels.iter().all(|p| *p == [0.0; 3]));
}

/// A point light inside a closed sphere of smooth glass: no path-traced sample reaches it (no
/// light sample passes the glass, no BSDF sample hits a point), so pt's image is black and the
/// command says why and what can render it (as Metropolis on the path sampler does, whose
/// bootstrap finds no light); bdpt renders the light through the glass.
#[test]
fn a_black_path_traced_image_of_a_lit_scene_names_the_integrators_that_reach_its_light() {
    use common::gltf_writer::{uv_sphere, GltfWriter, MaterialDesc};
    let dir = common::temp_dir("cli-unreached");
    let mut g = GltfWriter::default();
    let floor = g.material(&MaterialDesc::diffuse("floor", [0.5; 3]));
    let mesh = g.quads(&[[[-2.0, 0.0, -2.0], [-2.0, 0.0, 2.0], [2.0, 0.0, 2.0], [2.0, 0.0, -2.0]]], Some(floor));
    g.mesh_node(mesh);
    let mut glass = MaterialDesc::diffuse("glass", [1.0; 3]);
    (glass.roughness, glass.specular) = (0.0, None);
    let m = g.material(&glass);
    g.materials[m]["extensions"] = serde_json::json!({"KHR_materials_transmission": {"transmissionFactor": 1.0}});
    g.use_extension("KHR_materials_transmission");
    let (positions, indices) = uv_sphere(12, 24, [0.0, 0.5, 0.0], 0.3);
    let sphere = g.mesh(&positions, &indices, None, Some(m));
    g.mesh_node(sphere);
    g.node(serde_json::json!({"translation": [0.0, 0.5, 0.0], "extensions": {"KHR_lights_punctual": {"light": 0}}}));
    g.use_extension("KHR_lights_punctual");
    g.camera("above", [0.0, 2.0, 2.0], [0.0; 3], [0.0, 1.0, 0.0], 0.8, Some(1.0));
    let mut j = g.embedded_json();
    j["extensions"] = serde_json::json!({"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 5.0, "color": [1.0, 1.0, 1.0]}]}});
    let scene = dir.join("lamp-in-glass.gltf");
    std::fs::write(&scene, serde_json::to_string(&j).unwrap()).unwrap();
    let render = |integrator: &str, extra: &[&str]| {
        let exr = dir.join(format!("{integrator}.exr"));
        let args = ["render", scene.to_str().unwrap(), "-o", exr.to_str().unwrap(), "--integrator", integrator];
        let o = vkmlt(&[&args[..], extra, &["--width", "16", "--height", "16", "--quiet"]].concat());
        assert!(o.status.success(), "{:?}", text(&o));
        let black = vkmlt::film::Image::read_exr(&exr).unwrap().pixels.iter().all(|p| *p == [0.0; 3]);
        (black, text(&o).1)
    };
    let (black, err) = render("pt", &["--spp", "4"]);
    assert!(black && err.contains("no sample reached a light") && err.contains("bdpt and mlt can"), "{err}");
    let (black, err) = render("mlt", &["--sampler", "path", "--mutations-per-pixel", "1", "--chains", "1024"]);
    assert!(black && err.contains("b = 0") && err.contains("--sampler bdpt can"), "{err}");
    let (black, err) = render("bdpt", &["--spp", "4"]);
    assert!(!black && err.is_empty(), "bdpt lights the floor through the glass, silently: {err}");
}

#[test]
fn time_is_the_wall_time_of_the_whole_render() {
    let dir = common::temp_dir("cli-time");
    let exr = dir.join("t.exr");
    // Warm Mesa's shader cache first: a cold compile alone can take seconds on a busy machine.
    let warm =
        vkmlt(&["render", &cornell(), "-o", exr.to_str().unwrap(), "--spp", "1", "--width", "16", "--height", "16"]);
    assert!(warm.status.success(), "{:?}", text(&warm));
    let start = std::time::Instant::now();
    let o =
        vkmlt(&["render", &cornell(), "-o", exr.to_str().unwrap(), "--time", "2", "--width", "16", "--height", "16"]);
    let wall = start.elapsed().as_secs_f64();
    assert!(o.status.success(), "{:?}", text(&o));
    // Process start-up, device opening and the last pass may add a little; the budget is wall
    // time from the start of the render, set-up included, not 2 s of passes after it.
    assert!(wall < 2.0 + 1.5, "--time 2 took {wall:.2} s");
    let seconds: f64 = vkmlt::film::Image::read_exr_metadata(&exr)
        .unwrap()
        .iter()
        .find(|(k, _)| k == "seconds")
        .map(|(_, v)| v.parse().unwrap())
        .unwrap();
    assert!((1.5..2.6).contains(&seconds), "recorded {seconds} s for --time 2");
}

#[test]
fn completions_are_printed_for_each_shell() {
    for shell in ["bash", "zsh", "fish"] {
        let o = vkmlt(&["completions", shell]);
        let (out, err) = text(&o);
        assert!(o.status.success(), "{err}");
        assert!(out.contains("vkmlt") && out.contains("render") && out.contains("mutations-per-pixel"), "{shell}");
    }
    assert_fails_with(&vkmlt(&["completions", "tcsh"]), "invalid value 'tcsh'");
}
