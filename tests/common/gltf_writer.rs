//! A small glTF 2.0 writer for tests and scene generators: meshes, materials, nodes and
//! cameras in one buffer, written as .gltf (buffer as a data URI) or .glb.
#![allow(dead_code)]

use base64::Engine as _;
use serde_json::{json, Value};
use std::path::Path;

#[derive(Default)]
pub struct GltfWriter {
    pub buffer: Vec<u8>,
    pub buffer_views: Vec<Value>,
    pub accessors: Vec<Value>,
    pub materials: Vec<Value>,
    pub meshes: Vec<Value>,
    pub nodes: Vec<Value>,
    pub cameras: Vec<Value>,
    pub images: Vec<Value>,
    pub samplers: Vec<Value>,
    pub textures: Vec<Value>,
    pub animations: Vec<Value>,
    pub extensions_used: Vec<String>,
    /// The scene's root nodes [default: every node].
    pub roots: Option<Vec<usize>>,
}

/// An animation channel: (node, "translation" | "rotation" | "scale" | "weights", interpolation,
/// key times, flat values).
pub type ChannelDesc<'a> = (usize, &'a str, &'a str, &'a [f32], &'a [f32]);

/// One emitting triangle ("lamp", radiance 1) in the z = 0 plane, with no camera.
pub fn one_triangle() -> GltfWriter {
    let mut g = GltfWriter::default();
    let m = g.material(&MaterialDesc::diffuse("lamp", [0.5; 3]).emitting([1.0; 3]));
    let mesh = g.mesh(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], &[0, 1, 2], None, Some(m));
    g.mesh_node(mesh);
    g
}

/// Linear RGB factors of a metallic-roughness material.
#[derive(Clone, Debug)]
pub struct MaterialDesc {
    pub name: String,
    pub base_color: [f32; 3],
    pub metallic: f32,
    pub roughness: f32,
    /// KHR_materials_specular specularFactor; None leaves the extension out (glTF default 1).
    pub specular: Option<f32>,
    pub emission: [f32; 3],
    pub double_sided: bool,
}

impl MaterialDesc {
    /// A Lambertian surface (specularFactor 0).
    pub fn diffuse(name: &str, albedo: [f32; 3]) -> Self {
        MaterialDesc {
            name: name.into(),
            base_color: albedo,
            metallic: 0.0,
            roughness: 1.0,
            specular: Some(0.0),
            emission: [0.0; 3],
            double_sided: false,
        }
    }
    pub fn emitting(mut self, radiance: [f32; 3]) -> Self {
        self.emission = radiance;
        self
    }
}

impl GltfWriter {
    fn push_view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while self.buffer.len() % 4 != 0 {
            self.buffer.push(0);
        }
        let mut view = json!({"buffer": 0, "byteOffset": self.buffer.len(), "byteLength": bytes.len()});
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        self.buffer.extend_from_slice(bytes);
        self.buffer_views.push(view);
        self.buffer_views.len() - 1
    }

    fn vec3_accessor(&mut self, data: &[[f32; 3]], with_bounds: bool) -> usize {
        let bytes: Vec<u8> = data.iter().flatten().flat_map(|f| f.to_le_bytes()).collect();
        let view = self.push_view(&bytes, Some(34962));
        let mut acc = json!({"bufferView": view, "componentType": 5126, "count": data.len(), "type": "VEC3"});
        if with_bounds && !data.is_empty() {
            let mut lo = [f32::INFINITY; 3];
            let mut hi = [f32::NEG_INFINITY; 3];
            for p in data {
                for i in 0..3 {
                    lo[i] = lo[i].min(p[i]);
                    hi[i] = hi[i].max(p[i]);
                }
            }
            acc["min"] = json!(lo);
            acc["max"] = json!(hi);
        }
        self.accessors.push(acc);
        self.accessors.len() - 1
    }

    pub fn material(&mut self, m: &MaterialDesc) -> usize {
        let mut v = json!({
            "name": m.name,
            "pbrMetallicRoughness": {
                "baseColorFactor": [m.base_color[0], m.base_color[1], m.base_color[2], 1.0],
                "metallicFactor": m.metallic,
                "roughnessFactor": m.roughness,
            },
            "doubleSided": m.double_sided,
        });
        let mut ext = serde_json::Map::new();
        if let Some(s) = m.specular {
            ext.insert("KHR_materials_specular".into(), json!({"specularFactor": s}));
            self.use_extension("KHR_materials_specular");
        }
        let peak = m.emission.iter().cloned().fold(0.0f32, f32::max);
        if peak > 0.0 {
            // emissiveFactor must lie in [0,1]: the rest goes into the strength.
            let strength = peak.max(1.0);
            v["emissiveFactor"] = json!(m.emission.map(|c| c / strength));
            if strength > 1.0 {
                ext.insert("KHR_materials_emissive_strength".into(), json!({"emissiveStrength": strength}));
                self.use_extension("KHR_materials_emissive_strength");
            }
        }
        if !ext.is_empty() {
            v["extensions"] = Value::Object(ext);
        }
        self.materials.push(v);
        self.materials.len() - 1
    }

    pub fn use_extension(&mut self, name: &str) {
        if !self.extensions_used.iter().any(|e| e == name) {
            self.extensions_used.push(name.into());
        }
    }

    /// A mesh of one indexed triangle primitive; returns the mesh index.
    pub fn mesh(
        &mut self,
        positions: &[[f32; 3]],
        indices: &[u32],
        normals: Option<&[[f32; 3]]>,
        material: Option<usize>,
    ) -> usize {
        let pos = self.vec3_accessor(positions, true);
        let mut attributes = json!({"POSITION": pos});
        if let Some(n) = normals {
            attributes["NORMAL"] = json!(self.vec3_accessor(n, false));
        }
        let bytes: Vec<u8> = indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        let view = self.push_view(&bytes, Some(34963));
        self.accessors
            .push(json!({"bufferView": view, "componentType": 5125, "count": indices.len(), "type": "SCALAR"}));
        let mut prim = json!({"attributes": attributes, "indices": self.accessors.len() - 1});
        if let Some(m) = material {
            prim["material"] = json!(m);
        }
        self.meshes.push(json!({"primitives": [prim]}));
        self.meshes.len() - 1
    }

    /// An image given as its glTF JSON (see `png_data_uri`) with a sampler; returns the texture.
    pub fn texture(&mut self, image: Value, sampler: Value) -> usize {
        self.images.push(image);
        self.samplers.push(sampler);
        self.textures.push(json!({"source": self.images.len() - 1, "sampler": self.samplers.len() - 1}));
        self.textures.len() - 1
    }

    /// A mesh with TEXCOORD_0 (and TEXCOORD_1 if given) per vertex.
    pub fn mesh_uv(
        &mut self,
        positions: &[[f32; 3]],
        indices: &[u32],
        uv0: &[[f32; 2]],
        uv1: Option<&[[f32; 2]]>,
        material: Option<usize>,
    ) -> usize {
        let mesh = self.mesh(positions, indices, None, material);
        self.set_uv(mesh, 0, uv0);
        if let Some(uv) = uv1 {
            self.set_uv(mesh, 1, uv);
        }
        mesh
    }

    /// Gives the first primitive of `mesh` TEXCOORD_`set`, one entry per vertex.
    pub fn set_uv(&mut self, mesh: usize, set: u32, uv: &[[f32; 2]]) {
        let bytes: Vec<u8> = uv.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.push_view(&bytes, Some(34962));
        self.accessors.push(json!({"bufferView": view, "componentType": 5126, "count": uv.len(), "type": "VEC2"}));
        let acc = self.accessors.len() - 1;
        self.meshes[mesh]["primitives"][0]["attributes"][format!("TEXCOORD_{set}")] = json!(acc);
    }

    /// Quads given by four corners each (wound as given), as one mesh.
    pub fn quads(&mut self, quads: &[[[f32; 3]; 4]], material: Option<usize>) -> usize {
        let positions: Vec<[f32; 3]> = quads.iter().flatten().copied().collect();
        let indices: Vec<u32> = (0..quads.len() as u32).flat_map(|q| [0, 1, 2, 0, 2, 3].map(|i| 4 * q + i)).collect();
        self.mesh(&positions, &indices, None, material)
    }

    /// Float data as an accessor of `kind` ("SCALAR", "VEC3", "VEC4"), no buffer-view target
    /// (animation data); returns the accessor.
    pub fn float_accessor(&mut self, data: &[f32], kind: &str) -> usize {
        let per = match kind {
            "SCALAR" => 1,
            "VEC3" => 3,
            _ => 4,
        };
        let bytes: Vec<u8> = data.iter().flat_map(|f| f.to_le_bytes()).collect();
        let view = self.push_view(&bytes, None);
        let mut acc = json!({"bufferView": view, "componentType": 5126, "count": data.len() / per, "type": kind});
        if kind == "SCALAR" && !data.is_empty() && data.iter().all(|x| x.is_finite()) {
            let (lo, hi) = data.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
            acc["min"] = json!([lo]);
            acc["max"] = json!([hi]);
        }
        self.accessors.push(acc);
        self.accessors.len() - 1
    }

    /// An animation of one channel per entry; returns the animation.
    pub fn animation(&mut self, name: &str, channels: &[ChannelDesc]) -> usize {
        let mut samplers = Vec::new();
        let mut list = Vec::new();
        for (i, (node, path, interpolation, times, values)) in channels.iter().enumerate() {
            let input = self.float_accessor(times, "SCALAR");
            let kind = if *path == "rotation" {
                "VEC4"
            } else if *path == "weights" {
                "SCALAR"
            } else {
                "VEC3"
            };
            let output = self.float_accessor(values, kind);
            samplers.push(json!({"input": input, "output": output, "interpolation": interpolation}));
            list.push(json!({"sampler": i, "target": {"node": node, "path": path}}));
        }
        self.animations.push(json!({"name": name, "samplers": samplers, "channels": list}));
        self.animations.len() - 1
    }

    pub fn node(&mut self, node: Value) -> usize {
        self.nodes.push(node);
        self.nodes.len() - 1
    }

    pub fn mesh_node(&mut self, mesh: usize) -> usize {
        self.node(json!({"mesh": mesh}))
    }

    /// A perspective camera at `eye` looking at `target`, as a node with a matrix.
    pub fn camera(
        &mut self,
        name: &str,
        eye: [f32; 3],
        target: [f32; 3],
        up: [f32; 3],
        yfov: f32,
        aspect: Option<f32>,
    ) -> usize {
        let sub = |a: [f32; 3], b: [f32; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let cross = |a: [f32; 3], b: [f32; 3]| {
            [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
        };
        let norm = |a: [f32; 3]| {
            let l = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            [a[0] / l, a[1] / l, a[2] / l]
        };
        let forward = norm(sub(target, eye));
        let right = norm(cross(forward, up));
        let true_up = cross(right, forward);
        let back = forward.map(|c| -c);
        let matrix = [
            right[0], right[1], right[2], 0.0, true_up[0], true_up[1], true_up[2], 0.0, back[0], back[1], back[2], 0.0,
            eye[0], eye[1], eye[2], 1.0,
        ];
        let mut persp = json!({"yfov": yfov, "znear": 0.001});
        if let Some(a) = aspect {
            persp["aspectRatio"] = json!(a);
        }
        self.cameras.push(json!({"name": name, "type": "perspective", "perspective": persp}));
        self.node(json!({"name": name, "camera": self.cameras.len() - 1, "matrix": matrix}))
    }

    /// The glTF JSON; `uri` is the buffer's URI (None for a .glb's binary chunk).
    pub fn json(&self, uri: Option<String>) -> Value {
        let mut buffer = json!({"byteLength": self.buffer.len()});
        if let Some(u) = uri {
            buffer["uri"] = json!(u);
        }
        let mut root = json!({
            "asset": {"version": "2.0", "generator": "vkmlt gltf_writer"},
            "scene": 0,
            "scenes": [{"nodes": self.roots.clone().unwrap_or_else(|| (0..self.nodes.len()).collect())}],
            "nodes": self.nodes,
            "meshes": self.meshes,
            "accessors": self.accessors,
            "bufferViews": self.buffer_views,
            "buffers": [buffer],
        });
        if !self.materials.is_empty() {
            root["materials"] = json!(self.materials);
        }
        if !self.cameras.is_empty() {
            root["cameras"] = json!(self.cameras);
        }
        let lists = [
            ("images", &self.images),
            ("samplers", &self.samplers),
            ("textures", &self.textures),
            ("animations", &self.animations),
        ];
        for (key, list) in lists {
            if !list.is_empty() {
                root[key] = json!(list);
            }
        }
        if !self.extensions_used.is_empty() {
            root["extensionsUsed"] = json!(self.extensions_used);
        }
        root
    }

    /// JSON with the buffer embedded as a base64 data URI.
    pub fn embedded_json(&self) -> Value {
        let data = base64::engine::general_purpose::STANDARD.encode(&self.buffer);
        self.json(Some(format!("data:application/octet-stream;base64,{data}")))
    }

    pub fn write_gltf(&self, path: &Path) {
        std::fs::write(path, serde_json::to_string_pretty(&self.embedded_json()).unwrap()).unwrap();
    }

    pub fn write_glb(&self, path: &Path) {
        let mut json = serde_json::to_vec(&self.json(None)).unwrap();
        while json.len() % 4 != 0 {
            json.push(b' ');
        }
        let mut bin = self.buffer.clone();
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        let total = 12 + 8 + json.len() + 8 + bin.len();
        let mut out = Vec::with_capacity(total);
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&(total as u32).to_le_bytes());
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&json);
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&bin);
        std::fs::write(path, out).unwrap();
    }
}

/// A closed UV sphere as (positions, indices), wound with the front faces outward.
/// An RGBA8 PNG (rows from the top) as a data URI.
pub fn png_data_uri(width: u32, height: u32, rgba: &[u8]) -> String {
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, width, height);
    encoder.set_color(png::ColorType::Rgba);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.write_header().unwrap().write_image_data(rgba).unwrap();
    format!("data:image/png;base64,{}", base64::engine::general_purpose::STANDARD.encode(&bytes))
}

pub fn uv_sphere(rings: usize, segments: usize, center: [f32; 3], radius: f32) -> (Vec<[f32; 3]>, Vec<u32>) {
    let mut positions = Vec::new();
    for i in 0..=rings {
        let theta = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..segments {
            let phi = std::f32::consts::TAU * j as f32 / segments as f32;
            let d = [theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin()];
            positions.push([center[0] + radius * d[0], center[1] + radius * d[1], center[2] + radius * d[2]]);
        }
    }
    let at = |i: usize, j: usize| (i * segments + j % segments) as u32;
    let mut indices = Vec::new();
    for i in 0..rings {
        for j in 0..segments {
            // Counter-clockwise seen from outside: (i, j) -> (i, j+1) -> (i+1, j+1) runs that way.
            if i > 0 {
                indices.extend([at(i, j), at(i, j + 1), at(i + 1, j + 1)]);
            }
            if i + 1 < rings {
                indices.extend([at(i, j), at(i + 1, j + 1), at(i + 1, j)]);
            }
        }
    }
    (positions, indices)
}

/// The six faces of an axis-aligned box as quads wound with their front faces outward
/// (reverse each quad for a box seen from inside).
pub fn box_quads(lo: [f32; 3], hi: [f32; 3]) -> Vec<[[f32; 3]; 4]> {
    let p = |x: usize, y: usize, z: usize| [[lo[0], hi[0]][x], [lo[1], hi[1]][y], [lo[2], hi[2]][z]];
    vec![
        [p(0, 0, 0), p(0, 0, 1), p(0, 1, 1), p(0, 1, 0)], // -x
        [p(1, 0, 0), p(1, 1, 0), p(1, 1, 1), p(1, 0, 1)], // +x
        [p(0, 0, 0), p(1, 0, 0), p(1, 0, 1), p(0, 0, 1)], // -y
        [p(0, 1, 0), p(0, 1, 1), p(1, 1, 1), p(1, 1, 0)], // +y
        [p(0, 0, 0), p(0, 1, 0), p(1, 1, 0), p(1, 0, 0)], // -z
        [p(0, 0, 1), p(1, 0, 1), p(1, 1, 1), p(0, 1, 1)], // +z
    ]
}

/// A torus around the y axis as (positions, normals, indices), front faces outward.
pub fn torus(
    rings: usize,
    segments: usize,
    center: [f32; 3],
    big: f32,
    small: f32,
) -> (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<u32>) {
    let (mut positions, mut normals) = (Vec::new(), Vec::new());
    for i in 0..rings {
        let u = i as f32 / rings as f32 * std::f32::consts::TAU;
        for j in 0..segments {
            let v = j as f32 / segments as f32 * std::f32::consts::TAU;
            normals.push([u.cos() * v.cos(), v.sin(), u.sin() * v.cos()]);
            let r = big + small * v.cos();
            positions.push([center[0] + r * u.cos(), center[1] + small * v.sin(), center[2] + r * u.sin()]);
        }
    }
    let at = |i: usize, j: usize| ((i % rings) * segments + j % segments) as u32;
    let mut indices = Vec::new();
    for i in 0..rings {
        for j in 0..segments {
            indices.extend([at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i, j), at(i + 1, j + 1), at(i + 1, j)]);
        }
    }
    (positions, normals, indices)
}
