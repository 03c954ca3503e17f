//! A mutation fuzzer over the scenes in scenes/: each case changes a few values of a scene's JSON
//! (extreme numbers, hostile strings and URIs, deleted or duplicated entries, extra children)
//! or cuts the file short, then loads it. Loading must end in a scene or an error that names the
//! file: a panic fails the test, and a hang never ends it.
//!
//! `VKMLT_FUZZ_CASES` sets the cases per scene (default 150; the closing note of the hostile
//! input issue ran 20000); `VKMLT_FUZZ_SEED` the first seed.

mod common;

use serde_json::{json, Value};
use std::path::Path;
use vkmlt::scene::{self, LoadOptions};

/// xorshift64*: a small deterministic generator, so a failing case can be replayed by seed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545F4914F6CDD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const NUMBERS: &[f64] = &[
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.5,
    3.0,
    4.0,
    7.0,
    255.0,
    65535.0,
    4294967295.0,
    4294967296.0,
    1e9,
    1e10,
    1e30,
    1e39,
    -1e39,
    1e-30,
    1e-45,
    std::f64::consts::PI,
    5120.0,
    5121.0,
    5122.0,
    5123.0,
    5125.0,
    5126.0,
];
const INTEGERS: &[u64] = &[18446744073709551600, 4611686018427387905, 9007199254740993, 2147483648];
const STRINGS: &[&str] = &[
    "",
    "%FF.bin",
    "../../../../etc/passwd",
    "/etc/passwd",
    "file:///etc/passwd",
    "/dev/zero",
    "data:;base64,@@@@",
    "data:application/octet-stream;base64,AAAA",
    "data:image/png;base64,iVBORw0KGgo=",
    "VEC2",
    "SCALAR",
    "MAT4",
    "image/webp",
    "perspective",
    "orthographic",
    "KHR_made_up",
    "spot",
];

/// Every path (keys and indices) of values in `v`.
fn paths(v: &Value, prefix: &mut Vec<Value>, out: &mut Vec<Vec<Value>>) {
    out.push(prefix.clone());
    match v {
        Value::Object(map) => {
            for (k, child) in map {
                prefix.push(json!(k));
                paths(child, prefix, out);
                prefix.pop();
            }
        }
        Value::Array(list) => {
            for (i, child) in list.iter().enumerate() {
                prefix.push(json!(i));
                paths(child, prefix, out);
                prefix.pop();
            }
        }
        _ => {}
    }
}

fn at<'a>(v: &'a mut Value, path: &[Value]) -> &'a mut Value {
    path.iter().fold(v, |v, key| match key {
        Value::String(k) => &mut v[k.as_str()],
        Value::Number(i) => &mut v[i.as_u64().unwrap() as usize],
        _ => unreachable!(),
    })
}

fn random_value(rng: &mut Rng) -> Value {
    match rng.below(8) {
        0..=2 => json!(NUMBERS[rng.below(NUMBERS.len())]),
        3 => json!(INTEGERS[rng.below(INTEGERS.len())]),
        4 | 5 => json!(STRINGS[rng.below(STRINGS.len())]),
        6 => json!([rng.below(8), rng.below(8)]),
        _ => [json!(null), json!({}), json!([]), json!(true)][rng.below(4)].clone(),
    }
}

/// Changes one place of the document.
fn mutate(doc: &mut Value, rng: &mut Rng) {
    let mut all = Vec::new();
    paths(doc, &mut Vec::new(), &mut all);
    let path = all[rng.below(all.len())].clone();
    match rng.below(10) {
        // Replace the value.
        0..=5 => *at(doc, &path) = random_value(rng),
        // Delete the key or element.
        6 if !path.is_empty() => {
            let (last, parent) = path.split_last().unwrap();
            match (at(doc, parent), last) {
                (Value::Object(map), Value::String(k)) => {
                    map.remove(k);
                }
                (Value::Array(list), Value::Number(i)) => {
                    list.remove(i.as_u64().unwrap() as usize);
                }
                _ => {}
            }
        }
        // Duplicate an array's element.
        7 => {
            if let Value::Array(list) = at(doc, &path) {
                if let Some(first) = list.first().cloned() {
                    list.push(first);
                }
            }
        }
        // Share nodes: give a random node random children.
        _ => {
            if let Some(nodes) = doc.get_mut("nodes").and_then(Value::as_array_mut) {
                let count = nodes.len();
                let children: Vec<usize> = (0..1 + rng.below(3)).map(|_| rng.below(count)).collect();
                if let Some(node) = nodes.get_mut(rng.below(count)).and_then(Value::as_object_mut) {
                    node.insert("children".into(), json!(children));
                }
            }
        }
    }
}

fn fuzz_scene(scene: &Path, cases: u64, seed: u64) -> (u64, u64) {
    let text = std::fs::read_to_string(scene).unwrap();
    let original: Value = serde_json::from_str(&text).unwrap();
    let dir = common::temp_dir("fuzz");
    let path = dir.join("scene.gltf");
    let (mut loaded, mut refused) = (0, 0);
    for case in 0..cases {
        let case_seed = seed.wrapping_add(case).wrapping_mul(0x9E3779B97F4A7C15) | 1;
        let mut rng = Rng(case_seed);
        let mut doc = original.clone();
        for _ in 0..1 + rng.below(3) {
            mutate(&mut doc, &mut rng);
        }
        let mut bytes = serde_json::to_vec(&doc).unwrap();
        if rng.below(20) == 0 {
            bytes.truncate(rng.below(bytes.len()));
        }
        std::fs::write(&path, &bytes).unwrap();
        let result = std::panic::catch_unwind(|| scene::load(&path, &LoadOptions::default()));
        match result {
            Ok(Ok(_)) => loaded += 1,
            Ok(Err(e)) => {
                let e = format!("{e:#}");
                assert!(e.contains(&path.display().to_string()), "case seed {case_seed}: error without the file: {e}");
                // The loader turns a panic of the gltf crate into an error; each is a check we lack.
                assert!(!e.contains("checks did not catch"), "{}: case seed {case_seed}: {e}", scene.display());
                refused += 1;
            }
            Err(_) => panic!("{}: case seed {case_seed} panicked (file kept at {})", scene.display(), path.display()),
        }
    }
    (loaded, refused)
}

#[test]
fn mutated_scenes_load_or_fail_with_a_named_error() {
    let cases = std::env::var("VKMLT_FUZZ_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(150);
    let seed = std::env::var("VKMLT_FUZZ_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
    let mut scenes: Vec<_> = std::fs::read_dir(common::repo_path("scenes"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "gltf"))
        .collect();
    scenes.sort();
    assert!(!scenes.is_empty());
    for scene in &scenes {
        let start = std::time::Instant::now();
        let (loaded, refused) = fuzz_scene(scene, cases, seed);
        eprintln!(
            "{}: {cases} cases, {loaded} loaded, {refused} refused with an error, {:.1} s",
            scene.display(),
            start.elapsed().as_secs_f64()
        );
    }
}
