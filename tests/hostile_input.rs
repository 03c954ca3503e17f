//! Malformed and hostile glTF files: each must be a named error (never a panic, a hang or a read
//! outside the scene's directory), and degenerate cameras, scales and lights must be refused
//! instead of rendering a silently wrong image.

mod common;

use common::gltf_writer::{one_triangle, GltfWriter};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use vkmlt::scene::{self, LoadOptions};

fn write_json_in(dir: &Path, json: &Value) -> PathBuf {
    let path = dir.join("scene.gltf");
    std::fs::write(&path, serde_json::to_string(json).unwrap()).unwrap();
    path
}

fn write_json(json: &Value, tag: &str) -> PathBuf {
    write_json_in(&common::temp_dir(tag), json)
}

fn load_with(path: &Path, options: &LoadOptions) -> Result<vkmlt::scene::Scene, String> {
    // A panic escaping the loader fails the test with the panic's message.
    scene::load(path, options).map_err(|e| format!("{e:#}"))
}

/// The error of loading `json`; it must name the file and contain each of `expected`.
fn error_of(json: &Value, tag: &str, expected: &[&str]) -> String {
    let path = write_json(json, tag);
    let e = load_with(&path, &LoadOptions::default()).err().unwrap_or_else(|| panic!("{tag}: loaded but must not"));
    assert!(e.contains(&path.display().to_string()), "{tag}: the error must name the file: {e}");
    for s in expected {
        assert!(e.contains(s), "{tag}: expected '{s}' in: {e}");
    }
    e
}

/// The one-triangle scene with its buffer as a file beside it (the URI as given).
fn with_buffer_file(dir: &Path, file: &str, uri: &str) -> Value {
    let g = one_triangle();
    std::fs::write(dir.join(file), &g.buffer).unwrap();
    g.json(Some(uri.to_string()))
}

#[test]
fn strides_shorter_than_an_element_are_refused() {
    for stride in [4, 8] {
        let mut j = one_triangle().embedded_json();
        j["bufferViews"][0]["byteStride"] = json!(stride);
        error_of(&j, "stride", &["byteStride of", "less than one element (12 bytes"]);
    }
}

#[test]
fn attribute_and_index_types_must_be_what_the_spec_allows() {
    // Indices of float or signed types (the gltf crate's reader hits unreachable code).
    for component in [5126, 5120, 5122] {
        let mut j = one_triangle().embedded_json();
        j["accessors"][1]["componentType"] = json!(component);
        error_of(&j, "index-type", &["indices", "scalar unsigned integers"]);
    }
    // POSITION must be float VEC3.
    let mut j = one_triangle().embedded_json();
    j["accessors"][0]["type"] = json!("VEC2");
    j["accessors"][0]["min"] = json!([0.0, 0.0]);
    j["accessors"][0]["max"] = json!([1.0, 1.0]);
    error_of(&j, "pos-vec2", &["POSITION"]);
    let mut j = one_triangle().embedded_json();
    j["accessors"][0]["componentType"] = json!(5121);
    error_of(&j, "pos-u8", &["attribute Positions", "U8"]);
    // TEXCOORD_0 as UNSIGNED_INT.
    let mut j = one_triangle().embedded_json();
    j["accessors"]
        .as_array_mut()
        .unwrap()
        .push(json!({"bufferView": 0, "componentType": 5125, "count": 3, "type": "VEC2"}));
    j["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = json!(2);
    error_of(&j, "uv-u32", &["TexCoords(0)", "U32"]);
}

#[test]
fn offsets_and_counts_that_wrap_the_bounds_check_are_refused() {
    // An index accessor whose count times its stride overflows 64 bits (the mesh used to vanish).
    let mut j = one_triangle().embedded_json();
    j["accessors"][1]["count"] = json!(4611686018427387905u64);
    error_of(&j, "count", &["accessor 1", "overflows"]);
    // A buffer view whose offset wraps around.
    let mut j = one_triangle().embedded_json();
    j["bufferViews"][0]["byteOffset"] = json!(18446744073709551600u64);
    error_of(&j, "offset", &["buffer view 0", "runs past the end of buffer 0"]);
}

#[test]
fn images_must_name_their_data_and_its_format() {
    let mut j = one_triangle().embedded_json();
    j["images"] = json!([{}]);
    error_of(&j, "image-empty", &["image 0 has neither a uri nor a bufferView"]);
    let mut j = one_triangle().embedded_json();
    j["images"] = json!([{"bufferView": 0}]);
    error_of(&j, "image-mime", &["image 0", "no mimeType"]);
    let mut j = one_triangle().embedded_json();
    j["bufferViews"]
        .as_array_mut()
        .unwrap()
        .push(json!({"buffer": 0, "byteOffset": 18446744073709551600u64, "byteLength": 16}));
    j["images"] = json!([{"bufferView": 2, "mimeType": "image/png"}]);
    error_of(&j, "image-offset", &["buffer view 2", "runs past"]);
}

#[test]
fn shared_or_cyclic_nodes_are_refused_at_once() {
    // 40 levels of two nodes, each listing both nodes of the next level: 2^40 paths.
    let mut j = one_triangle().embedded_json();
    let mut nodes = vec![json!({"mesh": 0})];
    for level in 0..40 {
        let next: Vec<usize> = if level == 39 { vec![0] } else { vec![1 + 2 * (level + 1), 2 + 2 * (level + 1)] };
        nodes.push(json!({"children": next}));
        nodes.push(json!({"children": next}));
    }
    j["nodes"] = json!(nodes);
    j["scenes"][0]["nodes"] = json!([1, 2]);
    let start = std::time::Instant::now();
    error_of(&j, "dag", &["has two parents"]);
    assert!(start.elapsed().as_secs() < 10, "the check must not traverse the graph");
    let mut j = one_triangle().embedded_json();
    j["nodes"] = json!([{"mesh": 0, "children": [1]}, {"children": [0]}]);
    error_of(&j, "cycle", &["cycle"]);
    let mut j = one_triangle().embedded_json();
    j["nodes"] = json!([{"mesh": 0, "children": [0]}]);
    error_of(&j, "self", &["lists itself"]);
}

#[test]
fn buffers_read_only_regular_files_of_their_declared_length() {
    let dir = common::temp_dir("fifo");
    let fifo = dir.join("data.bin");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success());
    if made {
        let j = one_triangle().json(Some("data.bin".into()));
        let e = load_with(&write_json_in(&dir, &j), &LoadOptions::default()).err().expect("loaded but must not");
        assert!(e.contains("buffer 0") && e.contains("not a regular file"), "{e}");
    }
    // /dev/zero never ends; even where outside files are allowed it is refused before reading.
    let j = one_triangle().json(Some("/dev/zero".into()));
    let options = LoadOptions { allow_outside_files: true, ..Default::default() };
    let e = load_with(&write_json(&j, "zero"), &options).err().expect("loaded but must not");
    assert!(e.contains("not a regular file"), "{e}");
    // Longer and shorter than declared.
    let dir = common::temp_dir("length");
    let j = with_buffer_file(&dir, "data.bin", "data.bin");
    let real = std::fs::read(dir.join("data.bin")).unwrap();
    std::fs::write(dir.join("data.bin"), [&real[..], &[0u8; 8]].concat()).unwrap();
    let e = load_with(&write_json_in(&dir, &j), &LoadOptions::default()).err().expect("loaded but must not");
    assert!(e.contains("buffer 0") && e.contains("data.bin"), "{e}");
    std::fs::write(dir.join("data.bin"), &real[..real.len() - 4]).unwrap();
    let e = load_with(&write_json_in(&dir, &j), &LoadOptions::default()).err().expect("loaded but must not");
    assert!(e.contains("buffer 0") && e.contains("declares a byteLength"), "{e}");
    // The right length loads, and so does a percent-encoded name.
    let dir = common::temp_dir("percent");
    let j = with_buffer_file(&dir, "my data.bin", "my%20data.bin");
    load_with(&write_json_in(&dir, &j), &LoadOptions::default()).unwrap();
}

#[test]
fn files_outside_the_scene_directory_are_refused_and_never_echoed() {
    let outside = common::temp_dir("outside-target");
    let secret_text = "secret-line-1\nsecret-line-2\n".repeat(4);
    std::fs::write(outside.join("secret.bin"), &secret_text).unwrap();
    let secret = outside.join("secret.bin");
    let dir = common::temp_dir("outside");
    let relative = format!("../{}/secret.bin", outside.file_name().unwrap().to_string_lossy());
    std::os::unix::fs::symlink(&secret, dir.join("link.bin")).unwrap();
    let cases = [
        (relative.clone(), "outside the scene's directory"),
        (secret.display().to_string(), "absolute path"),
        (format!("file://{}", secret.display()), "file: URI"),
        ("link.bin".to_string(), "outside the scene's directory"),
        ("%FF.bin".to_string(), "does not decode to UTF-8"),
        ("http://example.com/x.bin".to_string(), "scheme 'http:'"),
    ];
    for (uri, expected) in &cases {
        let mut j = one_triangle().embedded_json();
        j["buffers"][0]["uri"] = json!(uri);
        let e = load_with(&write_json_in(&dir, &j), &LoadOptions::default()).err().expect("loaded but must not");
        assert!(e.contains("buffer 0") && e.contains(expected), "{uri}: expected '{expected}' in: {e}");
    }
    // Allowed, the outside file is read, and its bytes appear in no message.
    let mut j = one_triangle().embedded_json();
    j["buffers"][0]["uri"] = json!(relative);
    let options = LoadOptions { allow_outside_files: true, ..Default::default() };
    let e = load_with(&write_json_in(&dir, &j), &options).err().expect("loaded but must not");
    assert!(e.contains("buffer 0") && !e.contains("secret-line"), "{e}");
    j["buffers"][0]["byteLength"] = json!(secret_text.len());
    let e = load_with(&write_json_in(&dir, &j), &options).err().expect("loaded but must not");
    assert!(!e.contains("secret") && !e.contains("line-"), "the file's contents must not be echoed: {e}");
}

#[test]
fn degenerate_cameras_are_refused() {
    let camera = |g: &mut GltfWriter| g.camera("c", [0.0, 0.0, 5.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.8, None);
    for yfov in [0.0, 1e-30, std::f64::consts::PI, 1e39, -0.5] {
        let mut g = one_triangle();
        camera(&mut g);
        let mut j = g.embedded_json();
        j["cameras"][0]["perspective"]["yfov"] = json!(yfov);
        error_of(&j, "yfov", &["camera 0", "yfov"]);
    }
    let mut g = one_triangle();
    camera(&mut g);
    let mut j = g.embedded_json();
    j["cameras"][0]["perspective"]["znear"] = json!(0.0);
    error_of(&j, "znear", &["znear"]);
    let mut j = g.embedded_json();
    j["cameras"][0]["perspective"]["zfar"] = json!(0.001);
    error_of(&j, "zfar", &["zfar"]);
    // A camera node scaled to 0, and one whose up axis lies along its view direction.
    let camera_node =
        |j: &Value| j["nodes"].as_array().unwrap().iter().position(|n| n.get("camera").is_some()).unwrap();
    let mut j = g.embedded_json();
    let k = camera_node(&j);
    j["nodes"][k] = json!({"camera": 0, "scale": [0.0, 0.0, 0.0]});
    error_of(&j, "scale0", &["camera 0", "no view direction"]);
    let mut j = g.embedded_json();
    // Columns: x, y = (0,0,1), z = (0,0,1), translation: -z (the view direction) parallel to y.
    j["nodes"][k] = json!({"camera": 0, "matrix": [1,0,0,0, 0,0,1,0, 0,0,1,0, 0,0,5,1]});
    error_of(&j, "up-parallel", &["camera 0", "no view direction"]);
}

#[test]
fn scenes_too_large_for_f32_are_refused_with_the_size() {
    let mut g = one_triangle();
    g.nodes[0] = json!({"mesh": 0, "scale": [1e10, 1e10, 1e10]});
    let e = error_of(&g.embedded_json(), "huge", &["too large", "scale the scene down"]);
    assert!(e.contains("1.000e10"), "the message names the size: {e}");
    // 1e9 is fine.
    let mut g = one_triangle();
    g.nodes[0] = json!({"mesh": 0, "scale": [1e9, 1e9, 1e9]});
    load_with(&write_json(&g.embedded_json(), "large"), &LoadOptions::default()).unwrap();
    // A point far from the origin.
    let mut g = one_triangle();
    g.nodes[0] = json!({"mesh": 0, "translation": [1e20, 0.0, 0.0]});
    error_of(&g.embedded_json(), "far", &["farther than"]);
}

#[test]
fn overflowing_light_power_is_an_error_that_names_the_light() {
    let mut j = one_triangle().embedded_json();
    j["materials"][0]["emissiveFactor"] = json!([1e39, 1.0, 1.0]);
    error_of(&j, "emissive", &["material 'lamp'", "emissive"]);
    let mut j = one_triangle().embedded_json();
    j["extensionsUsed"] = json!(["KHR_lights_punctual"]);
    j["extensions"] =
        json!({"KHR_lights_punctual": {"lights": [{"type": "point", "name": "bulb", "intensity": 1e39}]}});
    j["nodes"].as_array_mut().unwrap().push(json!({"extensions": {"KHR_lights_punctual": {"light": 0}}}));
    j["scenes"][0]["nodes"] = json!([0, 1]);
    error_of(&j, "point", &["light 0 ('bulb')"]);
}

#[test]
fn messages_name_what_is_wrong() {
    // A missing buffer file is named.
    let mut j = one_triangle().embedded_json();
    j["buffers"][0]["uri"] = json!("missing.bin");
    error_of(&j, "missing-buffer", &["buffer 0", "missing.bin"]);
    // Bad base64 says whose it is.
    let mut j = one_triangle().embedded_json();
    j["buffers"][0]["uri"] = json!("data:application/octet-stream;base64,@@@@");
    error_of(&j, "base64", &["buffer 0", "not valid base64"]);
    // A .glb with a bad magic, and text that is not glTF at all.
    let path = common::temp_dir("badmagic").join("scene.glb");
    std::fs::write(&path, b"gLTF\x02\0\0\0garbage").unwrap();
    let e = load_with(&path, &LoadOptions::default()).err().expect("loaded but must not");
    assert!(e.contains("neither GLB") && e.contains("nor glTF JSON"), "{e}");
    // A UTF-8 byte order mark is accepted, with a warning.
    let text = serde_json::to_string(&one_triangle().embedded_json()).unwrap();
    let path = common::temp_dir("bom").join("scene.gltf");
    std::fs::write(&path, [&b"\xEF\xBB\xBF"[..], text.as_bytes()].concat()).unwrap();
    let s = load_with(&path, &LoadOptions::default()).unwrap();
    assert!(s.warnings.iter().any(|w| w.contains("byte order mark")), "{:?}", s.warnings);
    // Triangles that are all degenerate are not "no triangles".
    let mut g = GltfWriter::default();
    let mesh = g.mesh(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]], &[0, 1, 2], None, None);
    g.mesh_node(mesh);
    error_of(&g.embedded_json(), "degenerate", &["all 1 of its triangles are degenerate"]);
    // A scene path that is a directory or a FIFO is refused before it is read.
    let dir = common::temp_dir("dir-scene");
    let e = load_with(&dir, &LoadOptions::default()).err().expect("loaded but must not");
    assert!(e.contains("not a regular file"), "{e}");
}
