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
    let rings = 2 * segments;
    let (big, small) = (1.0f32, 0.3f32);
    let mut positions = Vec::with_capacity(rings * segments);
    let mut normals = Vec::with_capacity(rings * segments);
    for i in 0..rings {
        let u = i as f32 / rings as f32 * std::f32::consts::TAU;
        for j in 0..segments {
            let v = j as f32 / segments as f32 * std::f32::consts::TAU;
            let n = [u.cos() * v.cos(), v.sin(), u.sin() * v.cos()];
            positions.push([(big + small * v.cos()) * u.cos(), small * v.sin(), (big + small * v.cos()) * u.sin()]);
            normals.push(n);
        }
    }
    let mut indices = Vec::with_capacity(rings * segments * 6);
    let at = |i: usize, j: usize| ((i % rings) * segments + j % segments) as u32;
    for i in 0..rings {
        for j in 0..segments {
            indices.extend([at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i, j), at(i + 1, j + 1), at(i + 1, j)]);
        }
    }
    let mut g = GltfWriter::default();
    let m = g.material(&MaterialDesc::diffuse("torus", [0.7; 3]));
    let mesh = g.mesh(&positions, &indices, Some(&normals), Some(m));
    g.mesh_node(mesh);
    g.write_glb(std::path::Path::new(&path));
    println!("wrote {path}: {} triangles", indices.len() / 3);
}
