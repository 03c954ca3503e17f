//! Writes a torus of about N triangles as .glb, for BVH build figures of large meshes:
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
    g.write_glb(std::path::Path::new(&path));
    println!("wrote {path}: {} triangles", indices.len() / 3);
}
