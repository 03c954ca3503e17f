//! `vkmlt render --shard I/N` and `vkmlt merge` as a user runs them: partial EXRs that view as
//! images, logs that name their shard, exact merges, and clear refusals that write nothing.

mod common;

use common::{assert_fails_with, vkmlt};

use std::path::{Path, PathBuf};
use std::process::Output;
use vkmlt::film::Image;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn assert_ok(o: &Output) -> String {
    let err = stderr(o);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("validation error"), "{err}");
    String::from_utf8_lossy(&o.stdout).into_owned() + &err
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn scene(name: &str) -> String {
    common::repo_path(&format!("scenes/{name}.gltf")).display().to_string()
}

/// `vkmlt render` of `scene_path` at 8x8 to `out`, with `extra` arguments.
fn render_scene(scene_path: &str, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["render", scene_path, "-o", s(out), "--width", "8", "--height", "8"];
    args.extend(extra);
    vkmlt(&args)
}

fn render(out: &Path, extra: &[&str]) -> Output {
    render_scene(&scene("cornell-box"), out, extra)
}

fn header(path: &Path, key: &str) -> String {
    let meta = Image::read_exr_metadata(path).unwrap();
    meta.into_iter().find(|(k, _)| k == key).map(|(_, v)| v).unwrap_or_else(|| panic!("no {key} in {}", path.display()))
}

#[test]
fn sharded_renders_merge_into_the_unsharded_image() {
    let dir = common::temp_dir("cli-shard");
    // pt in two shards of 4 samples per pixel each: the merge equals one render of 8 to the float
    // sums' rounding (8 samples: (2 * 8 + 2) 2^-24 relative, see tests/gpu/shard.rs).
    let whole = dir.join("whole.exr");
    assert_ok(&render(&whole, &["--spp", "8"]));
    let parts: Vec<PathBuf> = (0..2).map(|i| dir.join(format!("pt-{i}.exr"))).collect();
    for (i, part) in parts.iter().enumerate() {
        let log = assert_ok(&render(part, &["--spp", "8", "--shard", &format!("{i}/2")]));
        assert!(
            log.contains(&format!("shard {i}/2: rendering")) && log.contains(&format!("shard {i}/2: wrote")),
            "{log}"
        );
        assert!(log.contains("4 spp"), "a shard renders its share of the samples: {log}");
        // A partial is an image too.
        let img = Image::read_exr(part).unwrap();
        assert!(img.is_finite() && img.mean_luminance() > 0.0);
        assert_eq!(header(part, "shard"), format!("{i}/2"));
    }
    let merged = dir.join("merged.exr");
    let png = dir.join("merged.png");
    let out = assert_ok(&vkmlt(&["merge", s(&parts[1]), s(&parts[0]), "-o", s(&merged), "--png", s(&png)]));
    assert!(out.contains("merged 2 of 2 shards of a pt render"), "{out}");
    assert!(png.is_file());
    assert_eq!(header(&merged, "samples_per_pixel"), "8");
    let (m, w) = (Image::read_exr(&merged).unwrap(), Image::read_exr(&whole).unwrap());
    let bound = 18.0 * f32::EPSILON / 2.0;
    for (a, b) in m.pixels.iter().zip(&w.pixels) {
        for c in 0..3 {
            assert!((a[c] - b[c]).abs() <= bound * b[c], "merged {} vs unsharded {}", a[c], b[c]);
        }
    }

    // Metropolis as one shard is the unsharded render, bit for bit; as two, each shard runs the
    // whole render's iterations on half of its chains.
    let mlt = ["--integrator", "mlt", "--chains", "256", "--bootstrap", "4096", "--mutations-per-pixel", "16"];
    let whole = dir.join("mlt-whole.exr");
    assert_ok(&render(&whole, &mlt));
    let one = dir.join("mlt-0-of-1.exr");
    assert_ok(&render(&one, &[&mlt[..], &["--shard", "0/1"]].concat()));
    let merged = dir.join("mlt-merged.exr");
    assert_ok(&vkmlt(&["merge", s(&one), "-o", s(&merged)]));
    assert_eq!(Image::read_exr(&merged).unwrap(), Image::read_exr(&whole).unwrap());
    let half = dir.join("mlt-1-of-2.exr");
    let log = assert_ok(&render(&half, &[&mlt[..], &["--shard", "1/2"]].concat()));
    assert!(log.contains("(128 chains x 4)"), "{log}");
    assert_eq!(header(&half, "iterations_per_chain"), header(&whole, "iterations_per_chain"));
}

#[test]
fn merge_refuses_what_is_not_one_render_and_writes_nothing() {
    let dir = common::temp_dir("cli-merge-refusals");
    let cornell = scene("cornell-box");
    let part = |name: &str, scene_path: &str, extra: &[&str]| {
        let path = dir.join(format!("{name}.exr"));
        assert_ok(&render_scene(scene_path, &path, &[&["--spp", "6"], extra].concat()));
        path
    };
    let a0 = part("a0", &cornell, &["--shard", "0/2"]);
    let a1 = part("a1", &cornell, &["--shard", "1/2"]);
    let seed1 = part("seed1", &cornell, &["--shard", "1/2", "--seed", "1"]);
    let other_scene = part("other-scene", &scene("caustic-sphere"), &["--shard", "1/2"]);
    let thirds = part("thirds", &cornell, &["--shard", "1/3"]);
    let plain = part("plain", &cornell, &[]);
    let copy = dir.join("a0-copy.exr");
    std::fs::copy(&a0, &copy).unwrap();
    let missing = dir.join("missing.exr");
    let out = dir.join("out.exr");
    let cases: Vec<(Vec<&Path>, Vec<&str>)> = vec![
        (vec![&a0, &seed1], vec!["a0.exr and", "seed1.exr are not shards of one render: seed is '0' and '1'"]),
        (vec![&a0, &other_scene], vec!["other-scene.exr render different scenes"]),
        (vec![&a0, &thirds], vec!["are shards of 2 and of 3 parts"]),
        (vec![&a0, &copy], vec!["are both shard 0/2"]),
        (vec![&a0], vec!["shards 1/2 are missing (1 of 2 given)", "--allow-partial"]),
        (vec![&a0, &plain], vec!["plain.exr is not a readable vkmlt partial render", "no vkmlt.shard"]),
        (vec![&a0, &missing], vec!["missing.exr"]),
    ];
    for (inputs, expected) in cases {
        let mut args = vec!["merge"];
        args.extend(inputs.iter().map(|p| s(p)));
        args.extend(["-o", s(&out)]);
        assert_fails_with(&vkmlt(&args), &expected);
        assert!(!out.exists(), "a refused merge wrote {}", out.display());
    }
    // What is there, merged when asked, with a warning and the gap in the header.
    let o = vkmlt(&["merge", s(&a1), "-o", s(&out), "--allow-partial"]);
    assert!(assert_ok(&o).contains("warning: shards 0 are missing"));
    assert_eq!(header(&out, "missing_shards"), "0");
    assert_eq!(header(&out, "samples_per_pixel"), "3");
}

#[test]
fn bad_shards_are_refused_before_rendering() {
    let dir = common::temp_dir("cli-shard-refusals");
    let out = dir.join("out.exr");
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (vec!["--shard", "2/2"], vec!["need 0 <= I < N"]),
        (vec!["--shard", "1"], vec!["expected I/N"]),
        (vec!["--shard", "0/2", "--time", "1"], vec!["--time"]),
        (
            vec!["--shard", "5/8", "--spp", "4"],
            vec!["a render of 4 samples per pixel splits into at most 4 shards, not 8"],
        ),
        (
            vec!["--shard", "2/3", "--integrator", "mlt", "--chains", "2"],
            vec!["a render of 2 chains splits into at most 2 shards, not 3"],
        ),
    ];
    for (args, expected) in cases {
        let o = render(&out, &args);
        let err = stderr(&o);
        assert!(
            !o.status.success() && expected.iter().all(|e| err.contains(e)),
            "{args:?}: expected {expected:?} in {err}"
        );
        assert!(!out.exists());
    }
}

#[test]
fn scale_tables_of_separate_runs_merge_into_one() {
    let dir = common::temp_dir("cli-scale-merge");
    let table = |chains: &str| {
        let csv = dir.join(format!("scale-{chains}.csv"));
        let args = ["scale", &scene("cornell-box"), "--width", "8", "--height", "8", "--bootstrap", "4096"];
        assert_ok(&vkmlt(&[&args[..], &["--mutations-per-pixel", "4", "--chains", chains, "--csv", s(&csv)]].concat()));
        csv
    };
    let (big, small) = (table("256"), table("64"));
    let (csv, png) = (dir.join("scale.csv"), dir.join("scale.png"));
    let out = assert_ok(&vkmlt(&["scale-merge", s(&big), s(&small), "--csv", s(&csv), "--plot", s(&png)]));
    assert!(out.contains("2 chain counts from 2 tables"), "{out}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let counts: Vec<&str> = text.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
    assert_eq!(counts, ["64", "256"], "rows in order of chain count: {text}");
    assert_eq!(text.lines().next(), std::fs::read_to_string(&big).unwrap().lines().next(), "one header, the same");
    assert!(png.is_file());
    // The same count twice, and a file that is not a table, are refused; nothing is written.
    let out2 = dir.join("again.csv");
    assert_fails_with(&vkmlt(&["scale-merge", s(&big), s(&big), "--csv", s(&out2)]), &["two rows of 256 chains"]);
    let not_table = dir.join("not-a-table.csv");
    std::fs::write(&not_table, "chains,mutations\n1,2\n").unwrap();
    assert_fails_with(
        &vkmlt(&["scale-merge", s(&not_table), "--csv", s(&out2)]),
        &["not-a-table.csv is not a `vkmlt scale --csv` table"],
    );
    assert!(!out2.exists());
}
