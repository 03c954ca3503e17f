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

/// A smooth glass material (transmission 1) of the given IOR.
fn glass(g: &mut GltfWriter, ior: f32) -> usize {
    let mut desc = MaterialDesc::diffuse("glass", [1.0; 3]);
    desc.roughness = 0.0;
    desc.specular = None;
    let m = g.material(&desc);
    g.materials[m]["extensions"] = serde_json::json!({"KHR_materials_transmission": {"transmissionFactor": 1.0}, "KHR_materials_ior": {"ior": ior}});
    g.use_extension("KHR_materials_transmission");
    g.use_extension("KHR_materials_ior");
    m
}

/// A sphere with smooth normals; `inward` winds it to face its center (an inner glass wall).
fn sphere(g: &mut GltfWriter, center: [f32; 3], radius: f32, material: usize, inward: bool) -> usize {
    let (positions, mut indices) = gltf_writer::uv_sphere(48, 96, center, radius);
    let sign = if inward { -1.0 } else { 1.0 };
    let normals: Vec<[f32; 3]> =
        positions.iter().map(|p| [0, 1, 2].map(|i| sign * (p[i] - center[i]) / radius)).collect();
    if inward {
        indices.chunks_exact_mut(3).for_each(|t| t.swap(1, 2));
    }
    g.mesh(&positions, &indices, Some(&normals), Some(material))
}

/// A square light of side `side` at height y centered at (x, z), facing down.
fn ceiling_light(x: f32, y: f32, z: f32, side: f32) -> [[f32; 3]; 4] {
    let h = side / 2.0;
    [[x - h, y, z - h], [x + h, y, z - h], [x + h, y, z + h], [x - h, y, z + h]]
}

/// A punctual light node at `eye` shining toward `target`.
fn light_node(g: &mut GltfWriter, light: usize, eye: [f32; 3], target: [f32; 3]) {
    let cam = g.camera("_aim", eye, target, [0.0, 1.0, 0.0], 1.0, None);
    let matrix = g.nodes[cam]["matrix"].clone();
    g.nodes.pop();
    g.cameras.pop();
    g.node(serde_json::json!({"matrix": matrix, "extensions": {"KHR_lights_punctual": {"light": light}}}));
}

/// A glass sphere (IOR 1.5) on a diffuse floor before a wall, lit by a small square light above
/// and behind it, so the caustic under the sphere is in view.
fn caustic_sphere(path: &Path) {
    let mut g = GltfWriter::default();
    let floor = g.material(&MaterialDesc::diffuse("floor", [0.6, 0.6, 0.6]));
    let wall = g.material(&MaterialDesc::diffuse("wall", [0.5, 0.45, 0.4]));
    let light = g.material(&MaterialDesc::diffuse("light", [0.0; 3]).emitting([400.0, 380.0, 340.0]));
    let glass = glass(&mut g, 1.5);
    let s = 2.0;
    let floor_mesh = g.quads(&[[[-s, 0.0, -s], [-s, 0.0, s], [s, 0.0, s], [s, 0.0, -s]]], Some(floor));
    let wall_mesh = g.quads(&[[[-s, 0.0, -1.0], [s, 0.0, -1.0], [s, 2.0, -1.0], [-s, 2.0, -1.0]]], Some(wall));
    let light_mesh = g.quads(&[ceiling_light(-0.3, 1.2, -0.3, 0.1)], Some(light));
    let sphere_mesh = sphere(&mut g, [0.0, 0.3, 0.0], 0.3, glass, false);
    for m in [floor_mesh, wall_mesh, light_mesh, sphere_mesh] {
        g.mesh_node(m);
    }
    g.camera("camera", [0.0, 0.9, 2.2], [0.0, 0.25, 0.0], [0.0, 1.0, 0.0], 0.6, Some(1.0));
    g.write_gltf(path);
}

/// A spot light through a glass sphere onto a wall: a delta light whose light reaches the wall
/// around the sphere directly and through it as a caustic.
fn spot_caustic(path: &Path) {
    let mut g = GltfWriter::default();
    let floor = g.material(&MaterialDesc::diffuse("floor", [0.5; 3]));
    let wall = g.material(&MaterialDesc::diffuse("wall", [0.7, 0.7, 0.65]));
    let glass = glass(&mut g, 1.5);
    let s = 2.0;
    let floor_mesh = g.quads(&[[[-s, 0.0, -s], [-s, 0.0, s], [s, 0.0, s], [s, 0.0, -s]]], Some(floor));
    let wall_mesh = g.quads(&[[[-s, 0.0, -0.8], [s, 0.0, -0.8], [s, 2.0, -0.8], [-s, 2.0, -0.8]]], Some(wall));
    let sphere_mesh = sphere(&mut g, [0.0, 0.45, 0.0], 0.25, glass, false);
    for m in [floor_mesh, wall_mesh, sphere_mesh] {
        g.mesh_node(m);
    }
    g.use_extension("KHR_lights_punctual");
    light_node(&mut g, 0, [0.0, 0.6, 1.6], [0.0, 0.45, 0.0]);
    g.camera("camera", [1.3, 1.0, 1.8], [0.0, 0.5, -0.4], [0.0, 1.0, 0.0], 0.7, Some(1.0));
    let mut j = g.embedded_json();
    j["extensions"] = serde_json::json!({"KHR_lights_punctual": {"lights": [
        {"type": "spot", "color": [1.0, 0.95, 0.85], "intensity": 40.0, "spot": {"innerConeAngle": 0.12, "outerConeAngle": 0.2}}
    ]}});
    std::fs::write(path, serde_json::to_string_pretty(&j).unwrap()).unwrap();
}

/// A room lit only by a small light inside a glass shell: every light path passes through glass.
fn glass_light(path: &Path) {
    let mut g = GltfWriter::default();
    let walls = g.material(&MaterialDesc::diffuse("walls", [0.7, 0.68, 0.65]));
    let table = g.material(&MaterialDesc::diffuse("table", [0.45, 0.3, 0.2]));
    let light = g.material(&MaterialDesc::diffuse("light", [0.0; 3]).emitting([2000.0, 1900.0, 1700.0]));
    let glass = glass(&mut g, 1.5);
    let room = gltf_writer::box_quads([-2.0, 0.0, -2.0], [2.0, 2.6, 2.0]);
    let room_mesh = g.quads(&room, Some(walls));
    let table_mesh = g.quads(&gltf_writer::box_quads([-0.6, 0.0, -0.4], [0.6, 0.75, 0.4]), Some(table));
    let c = [0.0, 1.8, 0.0];
    let outer = sphere(&mut g, c, 0.2, glass, false);
    let inner = sphere(&mut g, c, 0.17, glass, true);
    // The emitter faces out (front faces outward), double-sidedness not needed.
    let bulb = sphere(&mut g, c, 0.04, light, false);
    for m in [room_mesh, table_mesh, outer, inner, bulb] {
        g.mesh_node(m);
    }
    g.camera("camera", [1.6, 1.4, 1.8], [0.0, 0.9, 0.0], [0.0, 1.0, 0.0], 1.0, Some(1.0));
    g.write_gltf(path);
}

/// A diffuse torus inside a glass cube on a floor, lit from outside by an area light.
fn torus_glass_cube(path: &Path) {
    let mut g = GltfWriter::default();
    let floor = g.material(&MaterialDesc::diffuse("floor", [0.55; 3]));
    let torus_m = g.material(&MaterialDesc::diffuse("torus", [0.8, 0.25, 0.2]));
    let light = g.material(&MaterialDesc::diffuse("light", [0.0; 3]).emitting([60.0, 58.0, 55.0]));
    let glass = glass(&mut g, 1.5);
    let s = 3.0;
    let floor_mesh = g.quads(&[[[-s, 0.0, -s], [-s, 0.0, s], [s, 0.0, s], [s, 0.0, -s]]], Some(floor));
    let cube = g.quads(&gltf_writer::box_quads([-0.35, 0.0005, -0.35], [0.35, 0.7005, 0.35]), Some(glass));
    let (positions, normals, indices) = gltf_writer::torus(96, 48, [0.0, 0.35, 0.0], 0.2, 0.07);
    let torus_mesh = g.mesh(&positions, &indices, Some(&normals), Some(torus_m));
    let light_mesh = g.quads(&[ceiling_light(0.8, 2.0, 0.4, 0.6)], Some(light));
    for m in [floor_mesh, cube, torus_mesh, light_mesh] {
        g.mesh_node(m);
    }
    g.camera("camera", [1.2, 1.1, 1.9], [0.0, 0.3, 0.0], [0.0, 1.0, 0.0], 0.7, Some(1.0));
    g.write_gltf(path);
}

/// A dark room lit only through a slightly open door from a bright room beside it.
fn door_ajar(path: &Path) {
    let mut g = GltfWriter::default();
    let walls = g.material(&MaterialDesc::diffuse("walls", [0.7, 0.7, 0.7]));
    let door = g.material(&MaterialDesc::diffuse("door", [0.5, 0.35, 0.25]));
    let light = g.material(&MaterialDesc::diffuse("light", [0.0; 3]).emitting([30.0, 29.0, 27.0]));
    let (h, d) = (2.5f32, 2.0f32);
    // Both rooms' outer shell: x in [-3, 3], y in [0, h], z in [-d, d].
    let shell = g.quads(&gltf_writer::box_quads([-3.0, 0.0, -d], [3.0, h, d]), Some(walls));
    // The wall between them at x = 0, with a doorway z in [-0.4, 0.4], y in [0, 2].
    let wall = |z0: f32, z1: f32, y0: f32, y1: f32| [[0.0, y0, z0], [0.0, y0, z1], [0.0, y1, z1], [0.0, y1, z0]];
    let between = g.quads(&[wall(-d, -0.4, 0.0, h), wall(0.4, d, 0.0, h), wall(-0.4, 0.4, 2.0, h)], Some(walls));
    // The door, hinged at z = -0.4 and opened 8 degrees into the dark room (x < 0).
    let a = 8f32.to_radians();
    let (dx, dz) = (-0.8 * a.sin(), 0.8 * a.cos());
    let panel =
        g.quads(&[[[0.0, 0.0, -0.4], [dx, 0.0, -0.4 + dz], [dx, 2.0, -0.4 + dz], [0.0, 2.0, -0.4]]], Some(door));
    // The bright room's ceiling light.
    let lamp = g.quads(&[ceiling_light(1.5, h - 0.01, 0.0, 1.0)], Some(light));
    for m in [shell, between, panel, lamp] {
        g.mesh_node(m);
    }
    g.camera("camera", [-2.7, 1.5, 1.7], [0.0, 1.0, -0.2], [0.0, 1.0, 0.0], 1.1, Some(1.0));
    g.write_gltf(path);
}

/// Motion blur: a small, bright emissive ball flies across a dark room in one shutter interval
/// (0 to 1/48 s, the default shutter at time 0), above a glossy floor; a small dim ceiling light
/// shows the room. Each pixel of the streak sees the ball for a short moment only, and the ball's
/// reflection and its light on the floor move with it.
fn motion_blur(path: &Path) {
    let mut g = GltfWriter::default();
    let walls = g.material(&MaterialDesc::diffuse("walls", [0.6, 0.6, 0.6]));
    let mut floor = MaterialDesc::diffuse("floor", [0.3, 0.3, 0.35]);
    floor.roughness = 0.2;
    floor.specular = Some(1.0);
    let floor = g.material(&floor);
    let lamp = g.material(&MaterialDesc::diffuse("lamp", [0.0; 3]).emitting([20.0, 19.0, 17.0]));
    let ball = g.material(&MaterialDesc::diffuse("ball", [0.0; 3]).emitting([800.0, 500.0, 250.0]));
    let (w, h, d) = (2.0f32, 2.0f32, 2.0f32);
    let mut shell = gltf_writer::box_quads([-w, 0.0, -d], [w, h, d]);
    shell.remove(2); // the floor is its own material
    let room = g.quads(&shell, Some(walls));
    let ground = g.quads(&[[[-w, 0.0, -d], [-w, 0.0, d], [w, 0.0, d], [w, 0.0, -d]]], Some(floor));
    let light = g.quads(&[ceiling_light(0.0, h - 0.01, -1.0, 0.15)], Some(lamp));
    for m in [room, ground, light] {
        g.mesh_node(m);
    }
    let (positions, indices) = gltf_writer::uv_sphere(16, 32, [0.0; 3], 0.05);
    let ball_mesh = g.mesh(&positions, &indices, None, Some(ball));
    let ball_node = g.node(serde_json::json!({"mesh": ball_mesh, "translation": [-1.2, 0.5, 0.0]}));
    let shutter = 1.0 / 48.0;
    g.animation("fly", &[(ball_node, "translation", "LINEAR", &[0.0, shutter], &[-1.2, 0.5, 0.0, 1.2, 0.7, 0.0])]);
    g.camera("camera", [0.0, 1.0, 1.9], [0.0, 0.6, 0.0], [0.0, 1.0, 0.0], 1.0, Some(1.0));
    g.write_gltf(path);
}

/// One sphere mesh drawn by 100 nodes, turned and scaled, on a glossy floor under a ceiling
/// light: the scene that instancing stores once (each sphere 4096 triangles). The front row
/// rolls toward the camera during the default shutter (1/48 s), so the scene measures instances
/// that move too (`--shutter 0,0` renders it still).
fn sphere_field(path: &Path) {
    let mut g = GltfWriter::default();
    let walls = g.material(&MaterialDesc::diffuse("walls", [0.7, 0.7, 0.7]));
    let mut floor = MaterialDesc::diffuse("floor", [0.25, 0.25, 0.3]);
    floor.roughness = 0.3;
    floor.specular = Some(1.0);
    let floor = g.material(&floor);
    let lamp = g.material(&MaterialDesc::diffuse("lamp", [0.0; 3]).emitting([12.0, 11.0, 10.0]));
    let mut ball = MaterialDesc::diffuse("ball", [0.8, 0.35, 0.2]);
    ball.roughness = 0.4;
    ball.specular = Some(0.5);
    let ball = g.material(&ball);
    let (w, h, d) = (2.0f32, 2.0f32, 2.0f32);
    let mut shell = gltf_writer::box_quads([-w, 0.0, -d], [w, h, d]);
    shell.remove(2);
    let room = g.quads(&shell, Some(walls));
    let ground = g.quads(&[[[-w, 0.0, -d], [-w, 0.0, d], [w, 0.0, d], [w, 0.0, -d]]], Some(floor));
    let light = g.quads(&[ceiling_light(0.0, h - 0.01, 0.0, 0.5)], Some(lamp));
    for m in [room, ground, light] {
        g.mesh_node(m);
    }
    let (positions, indices) = gltf_writer::uv_sphere(32, 64, [0.0; 3], 1.0);
    let sphere = g.mesh(&positions, &indices, Some(&positions), Some(ball));
    let mut rolling = Vec::new();
    for i in 0..10 {
        for j in 0..10 {
            let s = 0.08 + 0.04 * ((i * 7 + j * 3) % 5) as f32 / 4.0;
            let (x, z) = (-1.6 + 0.35 * i as f32, -1.6 + 0.35 * j as f32);
            let angle = 0.3 * (i + j) as f32;
            let rotation = [0.0, (0.5 * angle).sin(), 0.0, (0.5 * angle).cos()];
            let node = g.node(
                serde_json::json!({"mesh": sphere, "translation": [x, s, z], "rotation": rotation, "scale": [s, s, s]}),
            );
            if j == 9 {
                rolling.push((node, [x, s, z]));
            }
        }
    }
    let times = [0.0, 1.0 / 48.0];
    let keys: Vec<[f32; 6]> = rolling.iter().map(|&(_, [x, y, z])| [x, y, z, x, y, z + 0.25]).collect();
    let channels: Vec<_> =
        rolling.iter().zip(&keys).map(|(&(node, _), k)| (node, "translation", "LINEAR", &times[..], &k[..])).collect();
    g.animation("roll", &channels);
    g.camera("camera", [0.0, 1.5, 1.95], [0.0, 0.1, -0.3], [0.0, 1.0, 0.0], 1.1, Some(1.0));
    g.write_gltf(path);
}

fn main() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    type Make = fn(&Path);
    let scenes: [(&str, Make); 8] = [
        ("cornell-box.gltf", cornell_box),
        ("caustic-sphere.gltf", caustic_sphere),
        ("spot-caustic.gltf", spot_caustic),
        ("glass-light.gltf", glass_light),
        ("torus-glass-cube.gltf", torus_glass_cube),
        ("door-ajar.gltf", door_ajar),
        ("motion-blur.gltf", motion_blur),
        ("sphere-field.gltf", sphere_field),
    ];
    for (name, make) in scenes {
        make(&dir.join(name));
        println!("wrote {}", dir.join(name).display());
    }
}
