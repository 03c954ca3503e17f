//! glTF loading: what loads, and bad input that must give a clear error, never a panic.

mod common;

use common::gltf_writer::{one_triangle, GltfWriter, MaterialDesc};
use serde_json::{json, Value};
use std::path::PathBuf;
use vkmlt::scene::{self, LoadOptions};

fn write_json(json: &Value, tag: &str) -> PathBuf {
    let path = common::temp_dir(tag).join("scene.gltf");
    std::fs::write(&path, serde_json::to_string(json).unwrap()).unwrap();
    path
}

/// The error message (with its causes) of loading `path`; panics if it loads.
fn load_error(path: &std::path::Path) -> String {
    match scene::load(path, &LoadOptions::default()) {
        Ok(_) => panic!("{} loaded but should not", path.display()),
        Err(e) => format!("{e:#}"),
    }
}

fn assert_error(json: &Value, tag: &str, expected: &[&str]) {
    let path = write_json(json, tag);
    let e = load_error(&path);
    assert!(e.contains(&path.display().to_string()), "the error must name the file: {e}");
    for s in expected {
        assert!(e.contains(s), "expected '{s}' in: {e}");
    }
}

#[test]
fn a_valid_triangle_loads_with_a_framing_camera() {
    let path = write_json(&one_triangle().embedded_json(), "ok");
    let s = scene::load(&path, &LoadOptions::default()).unwrap();
    assert_eq!(s.triangles.len(), 1);
    assert!(s.warnings.iter().any(|w| w.contains("no perspective camera")), "{:?}", s.warnings);
    // The framing camera looks at the triangle.
    let center = (s.triangles[0].p[0] + s.triangles[0].p[1] + s.triangles[0].p[2]) / 3.0;
    assert!((center - s.camera.position).normalize().dot(s.camera.forward) > 0.9);
}

#[test]
fn node_transforms_compose_and_mirroring_keeps_the_front_face() {
    let mut g = one_triangle();
    // Parent scales x by -2 (a mirror), child translates by (0, 0, 3).
    g.nodes[0] = json!({"mesh": 0, "translation": [0.0, 0.0, 3.0]});
    g.nodes.push(json!({"children": [0], "scale": [-2.0, 1.0, 1.0]}));
    let mut j = g.embedded_json();
    j["scenes"][0]["nodes"] = json!([1]);
    let s = scene::load(&write_json(&j, "xform"), &LoadOptions::default()).unwrap();
    let t = &s.triangles[0];
    let xs: Vec<f32> = t.p.iter().map(|p| p.x).collect();
    assert!(xs.contains(&-2.0) && t.p.iter().all(|p| p.z == 3.0), "{:?}", t.p);
    // Unmirrored, the front face looks along +z; mirrored, glTF keeps it there by flipping winding.
    assert!(t.cross().z > 0.0, "front face must still look along +z: {:?}", t.cross());
}

#[test]
fn glb_files_load() {
    let path = common::temp_dir("glb").join("scene.glb");
    one_triangle().write_glb(&path);
    let s = scene::load(&path, &LoadOptions::default()).unwrap();
    assert_eq!(s.triangles.len(), 1);
}

#[test]
fn missing_file() {
    let path = common::temp_dir("missing").join("nothing.gltf");
    let e = load_error(&path);
    assert!(e.contains("nothing.gltf") && e.contains("cannot read"), "{e}");
}

#[test]
fn truncated_json() {
    let text = serde_json::to_string(&one_triangle().embedded_json()).unwrap();
    let path = common::temp_dir("truncated").join("scene.gltf");
    std::fs::write(&path, &text[..text.len() / 2]).unwrap();
    let e = load_error(&path);
    assert!(e.contains("not a valid glTF"), "{e}");
}

#[test]
fn buffer_shorter_than_its_accessors() {
    let mut j = one_triangle().embedded_json();
    // The POSITION accessor claims 100 vertices; its view holds 3.
    j["accessors"][0]["count"] = json!(100);
    assert_error(&j, "short", &["accessor 0 needs", "buffer view"]);
    // A buffer view that runs past its buffer.
    let mut j = one_triangle().embedded_json();
    j["bufferViews"][0]["byteLength"] = json!(4096);
    j["buffers"][0]["byteLength"] = json!(4096);
    assert_error(&j, "short-buffer", &["buffer"]);
}

#[test]
fn index_out_of_range() {
    let mut g = GltfWriter::default();
    let mesh = g.mesh(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], &[0, 1, 7], None, None);
    g.mesh_node(mesh);
    assert_error(&g.embedded_json(), "index", &["index 2 of its index list is out of range"]);
    // An index into the document itself (a node's mesh) that does not exist.
    let mut j = one_triangle().embedded_json();
    j["nodes"][0]["mesh"] = json!(5);
    assert_error(&j, "mesh-index", &["not valid", "nodes[0].mesh"]);
}

#[test]
fn non_finite_positions() {
    for (tag, value) in [("nan", f32::NAN), ("inf", f32::INFINITY)] {
        let mut g = GltfWriter::default();
        let mesh = g.mesh(&[[0.0, 0.0, 0.0], [value, 0.0, 0.0], [0.0, 1.0, 0.0]], &[0, 1, 2], None, None);
        g.mesh_node(mesh);
        // JSON cannot hold NaN: the required min/max get finite stand-ins.
        let mut j = g.embedded_json();
        j["accessors"][0]["min"] = json!([0.0, 0.0, 0.0]);
        j["accessors"][0]["max"] = json!([1.0, 1.0, 0.0]);
        assert_error(&j, tag, &["POSITION 1 is not finite"]);
    }
}

#[test]
fn no_triangles() {
    let mut j = one_triangle().embedded_json();
    j["meshes"][0]["primitives"][0]["mode"] = json!(0); // points
    assert_error(&j, "points", &["no triangles"]);
    let mut j = one_triangle().embedded_json();
    j["scenes"][0]["nodes"] = json!([]);
    assert_error(&j, "empty", &["no triangles"]);
}

#[test]
fn unsupported_extensions() {
    let mut j = one_triangle().embedded_json();
    j["extensionsUsed"] = json!(["EXT_made_up"]);
    j["extensionsRequired"] = json!(["EXT_made_up"]);
    assert_error(&j, "required", &["requires the glTF extension EXT_made_up"]);
    // Optional: loads, with a warning.
    let mut j = one_triangle().embedded_json();
    j["extensionsUsed"] = json!(["EXT_made_up"]);
    let s = scene::load(&write_json(&j, "optional"), &LoadOptions::default()).unwrap();
    assert!(s.warnings.iter().any(|w| w.contains("EXT_made_up")), "{:?}", s.warnings);
}

#[test]
fn a_camera_asked_for_by_name_must_exist() {
    let mut g = one_triangle();
    g.camera("front", [0.0, 0.0, 5.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.8, None);
    let path = write_json(&g.embedded_json(), "camera");
    let s = scene::load(&path, &LoadOptions { camera: Some("front".into()), ..Default::default() }).unwrap();
    assert_eq!(s.camera.name, "front");
    let e = format!(
        "{:#}",
        scene::load(&path, &LoadOptions { camera: Some("back".into()), ..Default::default() }).err().unwrap()
    );
    assert!(e.contains("no camera named 'back'") && e.contains("'front'"), "{e}");
}

#[test]
fn materials_follow_the_gltf_defaults_and_extensions() {
    let mut g = one_triangle();
    // A primitive without a material gets glTF's default: white, metallic 1, roughness 1.
    let mesh = g.mesh(&[[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0]], &[0, 1, 2], None, None);
    g.mesh_node(mesh);
    let s = scene::load(&write_json(&g.embedded_json(), "materials"), &LoadOptions::default()).unwrap();
    let lamp = &s.materials[s.triangles[0].material as usize];
    assert_eq!(lamp.specular, 0.0);
    assert_eq!(lamp.emission.to_array(), [1.0; 3]);
    let default = &s.materials[s.triangles[1].material as usize];
    assert_eq!((default.metallic, default.roughness, default.specular), (1.0, 1.0, 1.0));
    let strong = MaterialDesc::diffuse("strong", [0.5; 3]).emitting([20.0, 10.0, 5.0]);
    let mut g = GltfWriter::default();
    let m = g.material(&strong);
    let mesh = g.mesh(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], &[0, 1, 2], None, Some(m));
    g.mesh_node(mesh);
    let s = scene::load(&write_json(&g.embedded_json(), "strength"), &LoadOptions::default()).unwrap();
    assert_eq!(s.materials[0].emission.to_array(), [20.0, 10.0, 5.0], "KHR_materials_emissive_strength");
}

#[test]
fn out_of_range_ior_and_spot_cones_are_clamped_with_warnings() {
    for ior in [0.0, -2.0, 0.5] {
        let mut j = one_triangle().embedded_json();
        j["materials"][0]["extensions"]["KHR_materials_ior"] = json!({"ior": ior});
        j["materials"][0]["extensions"]["KHR_materials_transmission"] = json!({"transmissionFactor": 1.0});
        j["extensionsUsed"] = json!(["KHR_materials_ior", "KHR_materials_transmission", "KHR_materials_specular"]);
        let s = scene::load(&write_json(&j, "ior"), &LoadOptions::default()).unwrap();
        assert_eq!(s.materials[0].ior, 1.5, "IOR {ior} is replaced by 1.5");
        assert!(s.warnings.iter().any(|w| w.contains("IOR") && w.contains("below 1")), "{:?}", s.warnings);
        assert_eq!(s.materials[0].transmission, 1.0);
    }
    let mut j = one_triangle().embedded_json();
    j["extensionsUsed"] = json!(["KHR_lights_punctual"]);
    j["extensions"] = json!({"KHR_lights_punctual": {"lights": [
        {"type": "spot", "intensity": 5.0, "spot": {"innerConeAngle": 0.6, "outerConeAngle": 0.3}}
    ]}});
    j["nodes"].as_array_mut().unwrap().push(json!({"extensions": {"KHR_lights_punctual": {"light": 0}}}));
    j["scenes"][0]["nodes"] = json!([0, 1]);
    let s = scene::load(&write_json(&j, "spot"), &LoadOptions::default()).unwrap();
    assert!(s.warnings.iter().any(|w| w.contains("inner cone")), "{:?}", s.warnings);
    let vkmlt::scene::PunctualKind::Spot { cos_inner, cos_outer } = s.lights[0].kind else { panic!("a spot") };
    assert_eq!(cos_inner, cos_outer, "the outer cone is used for both");
}

#[test]
fn unrendered_vertex_colors_alpha_modes_textures_skins_and_morphs_load_with_warnings() {
    // None is rendered (COLOR_0 would multiply the base color, MASK and BLEND cut or blend by its
    // alpha, transmission and specular textures scale their factors, skins and morph targets
    // move the vertices): the scene loads as stored and says so,
    // rather than differ from other renderers in silence.
    let mut g = one_triangle();
    let colors = g.float_accessor(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], "VEC3");
    g.meshes[0]["primitives"][0]["attributes"]["COLOR_0"] = json!(colors);
    g.materials[0]["alphaMode"] = json!("MASK");
    let texture = g.texture(json!({"uri": common::gltf_writer::png_data_uri(1, 1, &[255; 4])}), json!({}));
    g.materials[0]["extensions"]["KHR_materials_transmission"] =
        json!({"transmissionFactor": 1.0, "transmissionTexture": {"index": texture}});
    g.use_extension("KHR_materials_transmission");
    let mut j = g.embedded_json();
    // A skin of one joint (the triangle's own node), and morph-target weights.
    j["skins"] = json!([{"joints": [0]}]);
    j["nodes"][0]["skin"] = json!(0);
    let target = j["meshes"][0]["primitives"][0]["attributes"]["POSITION"].clone();
    j["meshes"][0]["primitives"][0]["targets"] = json!([{"POSITION": target}]);
    j["meshes"][0]["weights"] = json!([0.5]);
    let s = scene::load(&write_json(&j, "colors"), &LoadOptions::default()).unwrap();
    assert_eq!(s.triangles.len(), 1);
    assert!(s.warnings.iter().any(|w| w.contains("COLOR_0") && w.contains("mesh 0 and 0 more")), "{:?}", s.warnings);
    assert!(s.warnings.iter().any(|w| w.contains("'lamp': alphaMode Mask")), "{:?}", s.warnings);
    assert!(s.warnings.iter().any(|w| w.contains("'lamp': transmission and specular textures")), "{:?}", s.warnings);
    assert!(s.warnings.iter().any(|w| w.contains("skins are not supported")), "{:?}", s.warnings);
    assert!(s.warnings.iter().any(|w| w.contains("morph targets are not supported")), "{:?}", s.warnings);
}

/// KHR_materials_volume's thicknessFactor defaults to 0, which the spec calls thin-walled: no
/// volume. Its attenuation was applied inside the mesh as for a thick one.
#[test]
fn a_volume_of_thickness_0_is_thin_walled_and_absorbs_nothing() {
    let g = one_triangle();
    let mut j = g.embedded_json();
    j["extensionsUsed"] = json!(["KHR_materials_transmission", "KHR_materials_volume"]);
    let volume = |thickness: Option<f32>| {
        let mut v = json!({"attenuationDistance": 0.5, "attenuationColor": [0.5, 0.5, 0.5]});
        if let Some(t) = thickness {
            v["thicknessFactor"] = json!(t);
        }
        json!({"KHR_materials_transmission": {"transmissionFactor": 1.0}, "KHR_materials_volume": v})
    };
    j["materials"] = json!([
        {"name": "thin", "extensions": volume(None)},
        {"name": "thick", "extensions": volume(Some(0.1))},
    ]);
    let s = scene::load(&write_json(&j, "thin-volume"), &LoadOptions::default()).unwrap();
    let absorption: Vec<f32> = s.materials[..2].iter().map(|m| m.absorption.x).collect();
    assert_eq!(absorption[0], 0.0);
    assert!((absorption[1] - 2.0f32.ln() / 0.5).abs() < 1e-5, "{absorption:?}");
    let thin = "material 'thin': KHR_materials_volume with thicknessFactor 0 is thin-walled";
    assert_eq!(s.warnings.iter().filter(|w| w.contains(thin)).count(), 1, "{:?}", s.warnings);
    assert!(!s.warnings.iter().any(|w| w.contains("'thick'")), "{:?}", s.warnings);
}

#[test]
fn punctual_lights_outside_the_spec_load_with_one_warning_each() {
    // A range (ignored: physically based falloff has none), an outer cone beyond pi/2 (clamped),
    // one of 0 (it lights nothing: its intensity is set to 0, as if left out), a negative
    // intensity (taken as 0). The first light is used by two nodes and still warns once.
    let g = one_triangle();
    let mut j = g.embedded_json();
    j["extensionsUsed"] = json!(["KHR_lights_punctual"]);
    j["extensions"] = json!({"KHR_lights_punctual": {"lights": [
        {"type": "point", "intensity": 5.0, "range": 0.5},
        {"type": "spot", "intensity": 5.0, "spot": {"outerConeAngle": 2.0}},
        {"type": "spot", "intensity": 5.0, "spot": {"innerConeAngle": 0.0, "outerConeAngle": 0.0}},
        {"type": "point", "intensity": -5.0},
    ]}});
    let nodes = j["nodes"].as_array_mut().unwrap();
    let first = nodes.len();
    for light in [0, 0, 1, 2, 3] {
        nodes.push(json!({"translation": [0.0, 1.0, 0.0], "extensions": {"KHR_lights_punctual": {"light": light}}}));
    }
    let roots = j["scenes"][0]["nodes"].as_array_mut().unwrap();
    roots.extend((first..first + 5).map(|i| json!(i)));
    let s = scene::load(&write_json(&j, "punctual-spec"), &LoadOptions::default()).unwrap();
    let count = |text: &str| s.warnings.iter().filter(|w| w.contains(text)).count();
    assert_eq!(count("light 0: range 0.5 is ignored"), 1, "{:?}", s.warnings);
    assert_eq!(count("light 1: spot outer cone 2 rad is outside [0, pi/2]"), 1, "{:?}", s.warnings);
    assert_eq!(count("light 2: spot outer cone 0 rad is too narrow to light anything"), 1, "{:?}", s.warnings);
    assert_eq!(count("light 3: intensity -5 is negative"), 1, "{:?}", s.warnings);
    let intensities: Vec<f32> = s.lights.iter().map(|l| l.intensity.max_element()).collect();
    assert_eq!(intensities, [5.0, 5.0, 5.0, 0.0, 0.0]);
}
