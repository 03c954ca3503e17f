//! Writes a torus of about N triangles on a floor under a square light, with a camera, as .glb,
//! for the figures of large meshes (BVH build, memory, samples/s):
//! `cargo run --release --example make_mesh -- 1000000 /tmp/torus.glb && vkmlt info /tmp/torus.glb`.

#[path = "../tests/common/gltf_writer.rs"]
mod gltf_writer;

use gltf_writer::{GltfWriter, MaterialDesc};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let triangles: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1_000_000);
    let path = args.get(2).cloned().unwrap_or_else(|| "torus.glb".into());
    // rings x segments quads, two triangles each, rings = 2 segments.
    let segments = ((triangles as f64 / 4.0).sqrt().ceil() as usize).max(3);
    let (positions, normals, indices) = gltf_writer::torus(2 * segments, segments, [0.0; 3], 1.0, 0.3);
    let mut g = GltfWriter::default();
    let m = g.material(&MaterialDesc::diffuse("torus", [0.7; 3]));
    let mesh = g.mesh(&positions, &indices, Some(&normals), Some(m));
    g.mesh_node(mesh);
    let floor = g.material(&MaterialDesc::diffuse("floor", [0.5; 3]));
    let light = g.material(&MaterialDesc::diffuse("light", [0.0; 3]).emitting([20.0; 3]));
    let (f, l, y) = (3.0, 0.4, 2.0);
    let floor_quad = [[-f, -0.3, -f], [-f, -0.3, f], [f, -0.3, f], [f, -0.3, -f]];
    let light_quad = [[-l, y, -l], [l, y, -l], [l, y, l], [-l, y, l]];
    for (q, m) in [(floor_quad, floor), (light_quad, light)] {
        let mesh = g.quads(&[q], Some(m));
        g.mesh_node(mesh);
    }
    g.camera("camera", [0.0, 1.5, 3.5], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.7, Some(1.0));
    g.write_glb(std::path::Path::new(&path));
    println!("wrote {path}: {} triangles", indices.len() / 3);
}
