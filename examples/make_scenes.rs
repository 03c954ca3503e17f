//! Writes the scenes in scenes/ that are generated from published data.
//! Run: `cargo run --example make_scenes` (see scenes/README.md for provenance).

#[path = "../tests/common/gltf_writer.rs"]
mod gltf_writer;

use gltf_writer::{GltfWriter, MaterialDesc};
use std::path::Path;

/// Millimeters (the Cornell data) to meters (glTF).
fn mm(p: [f32; 3]) -> [f32; 3] {
    p.map(|c| c * 0.001)
}

fn quads(list: &[[[f32; 3]; 4]]) -> Vec<[[f32; 3]; 4]> {
    list.iter().map(|q| q.map(mm)).collect()
}

fn cornell_box(path: &Path) {
    let mut g = GltfWriter::default();
    let white = g.material(&MaterialDesc::diffuse("white", [0.725, 0.71, 0.68]));
    let red = g.material(&MaterialDesc::diffuse("red", [0.63, 0.065, 0.05]));
    let green = g.material(&MaterialDesc::diffuse("green", [0.14, 0.45, 0.091]));
    let light = g.material(&MaterialDesc::diffuse("light", [0.78, 0.78, 0.78]).emitting([17.0, 12.0, 4.0]));
    // Geometry from the Cornell Program of Computer Graphics' "Cornell Box Data", in mm.
    let white_quads = quads(&[
        // floor
        [[552.8, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 559.2], [549.6, 0.0, 559.2]],
        // ceiling
        [[556.0, 548.8, 0.0], [556.0, 548.8, 559.2], [0.0, 548.8, 559.2], [0.0, 548.8, 0.0]],
        // back wall
        [[549.6, 0.0, 559.2], [0.0, 0.0, 559.2], [0.0, 548.8, 559.2], [556.0, 548.8, 559.2]],
        // short block
        [[130.0, 165.0, 65.0], [82.0, 165.0, 225.0], [240.0, 165.0, 272.0], [290.0, 165.0, 114.0]],
        [[290.0, 0.0, 114.0], [290.0, 165.0, 114.0], [240.0, 165.0, 272.0], [240.0, 0.0, 272.0]],
        [[130.0, 0.0, 65.0], [130.0, 165.0, 65.0], [290.0, 165.0, 114.0], [290.0, 0.0, 114.0]],
        [[82.0, 0.0, 225.0], [82.0, 165.0, 225.0], [130.0, 165.0, 65.0], [130.0, 0.0, 65.0]],
        [[240.0, 0.0, 272.0], [240.0, 165.0, 272.0], [82.0, 165.0, 225.0], [82.0, 0.0, 225.0]],
        // tall block
        [[423.0, 330.0, 247.0], [265.0, 330.0, 296.0], [314.0, 330.0, 456.0], [472.0, 330.0, 406.0]],
        [[423.0, 0.0, 247.0], [423.0, 330.0, 247.0], [472.0, 330.0, 406.0], [472.0, 0.0, 406.0]],
        [[472.0, 0.0, 406.0], [472.0, 330.0, 406.0], [314.0, 330.0, 456.0], [314.0, 0.0, 456.0]],
        [[314.0, 0.0, 456.0], [314.0, 330.0, 456.0], [265.0, 330.0, 296.0], [265.0, 0.0, 296.0]],
        [[265.0, 0.0, 296.0], [265.0, 330.0, 296.0], [423.0, 330.0, 247.0], [423.0, 0.0, 247.0]],
    ]);
    let red_wall = quads(&[[[552.8, 0.0, 0.0], [549.6, 0.0, 559.2], [556.0, 548.8, 559.2], [556.0, 548.8, 0.0]]]);
    let green_wall = quads(&[[[0.0, 0.0, 559.2], [0.0, 0.0, 0.0], [0.0, 548.8, 0.0], [0.0, 548.8, 559.2]]]);
    // The light, 0.1 mm below the ceiling (the data puts both at 548.8) so the two never
    // coincide; wound to face down.
    let light_quad =
        quads(&[[[343.0, 548.7, 227.0], [343.0, 548.7, 332.0], [213.0, 548.7, 332.0], [213.0, 548.7, 227.0]]]);
    for (q, m) in [(&white_quads, white), (&red_wall, red), (&green_wall, green), (&light_quad, light)] {
        let mesh = g.quads(q, Some(m));
        g.mesh_node(mesh);
    }
    // Camera: at (278, 273, -800) mm looking along +z; 35 mm lens, 25 mm film: yfov = 2 atan(12.5/35).
    let yfov = 2.0 * (12.5f32 / 35.0).atan();
    g.camera("camera", mm([278.0, 273.0, -800.0]), mm([278.0, 273.0, 0.0]), [0.0, 1.0, 0.0], yfov, Some(1.0));
    g.write_gltf(path);
}

/// A glass sphere (IOR 1.5) on a diffuse floor before a wall, lit by a small square light above
/// and behind it, so the caustic under the sphere is in view.
fn caustic_sphere(path: &Path) {
    let mut g = GltfWriter::default();
    let floor = g.material(&MaterialDesc::diffuse("floor", [0.6, 0.6, 0.6]));
    let wall = g.material(&MaterialDesc::diffuse("wall", [0.5, 0.45, 0.4]));
    let light = g.material(&MaterialDesc::diffuse("light", [0.0; 3]).emitting([400.0, 380.0, 340.0]));
    let mut glass_desc = MaterialDesc::diffuse("glass", [1.0; 3]);
    glass_desc.roughness = 0.0;
    glass_desc.specular = None;
    let glass = g.material(&glass_desc);
    g.materials[glass]["extensions"] = serde_json::json!({"KHR_materials_transmission": {"transmissionFactor": 1.0}, "KHR_materials_ior": {"ior": 1.5}});
    g.use_extension("KHR_materials_transmission");
    g.use_extension("KHR_materials_ior");
    let s = 2.0;
    let floor_mesh = g.quads(&[[[-s, 0.0, -s], [-s, 0.0, s], [s, 0.0, s], [s, 0.0, -s]]], Some(floor));
    let wall_mesh = g.quads(&[[[-s, 0.0, -1.0], [s, 0.0, -1.0], [s, 2.0, -1.0], [-s, 2.0, -1.0]]], Some(wall));
    // 10 cm square light at 1.2 m, facing down.
    let (l, y) = (0.05, 1.2);
    let light_mesh = g.quads(
        &[[[-l - 0.3, y, -l - 0.3], [l - 0.3, y, -l - 0.3], [l - 0.3, y, l - 0.3], [-l - 0.3, y, l - 0.3]]],
        Some(light),
    );
    let (center, radius) = ([0.0, 0.3, 0.0], 0.3);
    let (positions, indices) = gltf_writer::uv_sphere(48, 96, center, radius);
    let normals: Vec<[f32; 3]> = positions
        .iter()
        .map(|p| [(p[0] - center[0]) / radius, (p[1] - center[1]) / radius, (p[2] - center[2]) / radius])
        .collect();
    let sphere = g.mesh(&positions, &indices, Some(&normals), Some(glass));
    for m in [floor_mesh, wall_mesh, light_mesh, sphere] {
        g.mesh_node(m);
    }
    g.camera("camera", [0.0, 0.9, 2.2], [0.0, 0.25, 0.0], [0.0, 1.0, 0.0], 0.6, Some(1.0));
    g.write_gltf(path);
}

fn main() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    for (name, make) in [("cornell-box.gltf", cornell_box as fn(&Path)), ("caustic-sphere.gltf", caustic_sphere)] {
        make(&dir.join(name));
        println!("wrote {}", dir.join(name).display());
    }
}
