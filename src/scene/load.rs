//! glTF 2.0 loading: every node of the default scene, flattened to world-space triangles.

use super::textures::TextureLoader;
use super::{Camera, Material, PunctualKind, PunctualLight, Scene, Triangle};
use anyhow::{bail, Context as _, Result};
use glam::{Mat3, Mat4, Vec3};
use gltf::mesh::Mode;
use std::path::Path;

/// Extensions this loader understands; any other listed in `extensionsRequired` is an error.
const SUPPORTED_EXTENSIONS: &[&str] = &[
    "KHR_materials_specular",
    "KHR_materials_emissive_strength",
    "KHR_materials_transmission",
    "KHR_materials_ior",
    "KHR_lights_punctual",
    "KHR_materials_volume",
    "KHR_texture_transform",
];

#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// Use the camera with this name instead of the first one.
    pub camera: Option<String>,
}

pub fn load(path: &Path, options: &LoadOptions) -> Result<Scene> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read scene file {}", path.display()))?;
    load_bytes(path, &bytes, options).with_context(|| format!("cannot load scene {}", path.display()))
}

fn load_bytes(path: &Path, bytes: &[u8], options: &LoadOptions) -> Result<Scene> {
    let unvalidated = gltf::Gltf::from_slice_without_validation(bytes).context("not a valid glTF 2.0 file")?;
    for ext in unvalidated.extensions_required() {
        if !SUPPORTED_EXTENSIONS.contains(&ext) {
            bail!("requires the glTF extension {ext}, which vkmlt does not support");
        }
    }
    let mut warnings = Vec::new();
    for ext in unvalidated.extensions_used() {
        if !SUPPORTED_EXTENSIONS.contains(&ext) {
            warnings.push(format!("ignoring optional glTF extension {ext}"));
        }
    }
    let gltf::Gltf { document, blob } = unvalidated;
    let document = gltf::Document::from_json(document.into_json()).context("the glTF document is not valid")?;
    let base = path.parent().unwrap_or(Path::new("."));
    let buffers = gltf::import_buffers(&document, Some(base), blob).context("cannot load buffers")?;

    let mut textures = TextureLoader::new(base, &buffers);
    let materials = load_materials(&document, &mut textures, &mut warnings)?;
    let default_material = materials.len() as u32;

    let scene = document.default_scene().or_else(|| document.scenes().next()).context("the file has no scene")?;
    let textured: Vec<bool> = materials.iter().map(|m| m.textures().next().is_some()).collect();
    let mut out = Collected { textured, ..Default::default() };
    for node in scene.nodes() {
        visit(&node, Mat4::IDENTITY, &buffers, default_material, &mut out, &mut warnings, 0)?;
    }
    let mut materials = materials;
    materials.push(Material::gltf_default());
    if out.triangles.is_empty() {
        bail!("the scene has no triangles (meshes with triangle primitives in the default scene)");
    }
    let camera = choose_camera(&out.cameras, options, &out.triangles, &mut warnings)?;
    let punctual_lit = out.lights.iter().any(|l| l.intensity.max_element() > 0.0);
    if !punctual_lit && !out.triangles.iter().any(|t| materials[t.material as usize].is_emissive()) {
        warnings.push("the scene has no light (no emissive triangle): it renders black".into());
    }
    Ok(Scene {
        path: path.to_path_buf(),
        triangles: out.triangles,
        materials,
        camera,
        lights: out.lights,
        images: textures.images,
        uvs: out.uvs,
        warnings,
        degenerate_triangles: out.degenerate,
    })
}

fn finite_or(value: f32, fallback: f32) -> f32 {
    if value.is_finite() {
        value
    } else {
        fallback
    }
}

fn load_materials(
    document: &gltf::Document,
    textures: &mut TextureLoader,
    warnings: &mut Vec<String>,
) -> Result<Vec<Material>> {
    document
        .materials()
        .map(|m| {
            let pbr = m.pbr_metallic_roughness();
            let name = m.name().map(str::to_string).unwrap_or_else(|| format!("material {}", m.index().unwrap_or(0)));
            if m.normal_texture().is_some() || m.occlusion_texture().is_some() {
                warnings.push(format!("material '{name}': normal and occlusion textures are not supported; ignored"));
            }
            let what = format!("material '{name}'");
            let mut texture = |info: Option<gltf::texture::Info>, slot: &str| -> Result<_> {
                info.map(|i| {
                    let what = format!("{what} {slot} texture");
                    textures.reference(i.texture(), i.tex_coord(), i.texture_transform(), &what, warnings)
                })
                .transpose()
            };
            let base_color_texture = texture(pbr.base_color_texture(), "base color")?;
            let metallic_roughness_texture = texture(pbr.metallic_roughness_texture(), "metallic-roughness")?;
            let emissive_texture = texture(m.emissive_texture(), "emissive")?;
            let (specular, specular_color) = m
                .specular()
                .map(|s| (s.specular_factor(), Vec3::from(s.specular_color_factor())))
                .unwrap_or((1.0, Vec3::ONE));
            let base = pbr.base_color_factor();
            let transmission =
                m.transmission().map(|t| finite_or(t.transmission_factor(), 0.0).clamp(0.0, 1.0)).unwrap_or(0.0);
            // Beer's law: attenuationColor is what remains after attenuationDistance meters.
            let absorption = m
                .volume()
                .map(|v| {
                    let distance = v.attenuation_distance();
                    let color = Vec3::from(v.attenuation_color()).clamp(Vec3::splat(1e-6), Vec3::ONE);
                    if distance.is_finite() && distance > 0.0 {
                        -color.map(f32::ln) / distance
                    } else {
                        Vec3::ZERO
                    }
                })
                .unwrap_or(Vec3::ZERO);
            let ior = match m.ior() {
                None => 1.5,
                Some(i) if i.is_finite() && i >= 1.0 => i,
                Some(i) => {
                    warnings.push(format!("material '{name}': IOR {i} is below 1 (or not a number); using 1.5"));
                    1.5
                }
            };
            let strength = m.emissive_strength().unwrap_or(1.0);
            Ok(Material {
                base_color: Vec3::new(base[0], base[1], base[2]).clamp(Vec3::ZERO, Vec3::ONE),
                metallic: finite_or(pbr.metallic_factor(), 1.0).clamp(0.0, 1.0),
                roughness: finite_or(pbr.roughness_factor(), 1.0).clamp(0.0, 1.0),
                specular: finite_or(specular, 1.0).clamp(0.0, 1.0),
                specular_color: specular_color.clamp(Vec3::ZERO, Vec3::splat(f32::MAX)),
                ior,
                transmission,
                absorption,
                emission: (Vec3::from(m.emissive_factor()) * finite_or(strength, 0.0).max(0.0)).max(Vec3::ZERO),
                double_sided: m.double_sided(),
                base_color_texture,
                metallic_roughness_texture,
                emissive_texture,
                name,
            })
        })
        .collect()
}

#[derive(Default)]
struct Collected {
    /// Per material (the default one last, never textured): whether it uses a texture.
    textured: Vec<bool>,
    triangles: Vec<Triangle>,
    /// Per triangle (see `Scene::uvs`), kept while any material is textured.
    uvs: Vec<[[f32; 4]; 3]>,
    cameras: Vec<Camera>,
    lights: Vec<PunctualLight>,
    degenerate: usize,
}

const MAX_NODE_DEPTH: usize = 256;

fn visit(
    node: &gltf::Node,
    parent: Mat4,
    buffers: &[gltf::buffer::Data],
    default_material: u32,
    out: &mut Collected,
    warnings: &mut Vec<String>,
    depth: usize,
) -> Result<()> {
    if depth > MAX_NODE_DEPTH {
        bail!("node hierarchy deeper than {MAX_NODE_DEPTH} (a cycle?) at node {}", node.index());
    }
    let local = Mat4::from_cols_array_2d(&node.transform().matrix());
    let world = parent * local;
    if !world.is_finite() {
        bail!("node {} has a non-finite transform", node.index());
    }
    if let Some(mesh) = node.mesh() {
        for prim in mesh.primitives() {
            let what = format!("mesh {} ('{}') primitive {}", mesh.index(), mesh.name().unwrap_or(""), prim.index());
            let material = prim.material().index().map(|i| i as u32).unwrap_or(default_material);
            add_primitive(&prim, &what, world, material, buffers, out, warnings)?;
        }
    }
    if let Some(cam) = node.camera() {
        match cam.projection() {
            gltf::camera::Projection::Perspective(p) => {
                let position = world.transform_point3(Vec3::ZERO);
                let forward = world.transform_vector3(Vec3::NEG_Z).normalize();
                let up0 = world.transform_vector3(Vec3::Y);
                let right = forward.cross(up0).normalize();
                let up = right.cross(forward);
                out.cameras.push(Camera {
                    name: cam.name().unwrap_or("").to_string(),
                    position,
                    forward,
                    up,
                    right,
                    yfov: p.yfov(),
                    aspect: p.aspect_ratio(),
                });
            }
            gltf::camera::Projection::Orthographic(_) => {
                warnings.push(format!("camera {} is orthographic, which is not supported; ignored", cam.index()))
            }
        }
    }
    if let Some(light) = node.light() {
        out.lights.push(punctual_light(&light, world, warnings));
    }
    for child in node.children() {
        visit(&child, world, buffers, default_material, out, warnings, depth + 1)?;
    }
    Ok(())
}

fn punctual_light(light: &gltf::khr_lights_punctual::Light, world: Mat4, warnings: &mut Vec<String>) -> PunctualLight {
    use gltf::khr_lights_punctual::Kind;
    let name = light.name().map(str::to_string).unwrap_or_else(|| format!("light {}", light.index()));
    let kind = match light.kind() {
        Kind::Point => PunctualKind::Point,
        Kind::Directional => PunctualKind::Directional,
        Kind::Spot { inner_cone_angle, outer_cone_angle } => {
            let outer =
                finite_or(outer_cone_angle, std::f32::consts::FRAC_PI_4).clamp(0.0, std::f32::consts::FRAC_PI_2);
            let mut inner = finite_or(inner_cone_angle, 0.0).max(0.0);
            if inner > outer {
                warnings
                    .push(format!("{name}: spot inner cone {inner} > outer cone {outer}; using the outer for both"));
                inner = outer;
            }
            PunctualKind::Spot { cos_inner: inner.cos(), cos_outer: outer.cos() }
        }
    };
    let intensity = Vec3::from(light.color()).max(Vec3::ZERO) * finite_or(light.intensity(), 0.0).max(0.0);
    PunctualLight {
        kind,
        position: world.transform_point3(Vec3::ZERO),
        direction: world.transform_vector3(Vec3::NEG_Z).normalize_or(Vec3::NEG_Z),
        intensity,
    }
}

/// Checks that an accessor lies inside its buffer view and that view inside its buffer, so that
/// reading it cannot run past the data.
fn check_accessor(acc: &gltf::Accessor, buffers: &[gltf::buffer::Data], what: &str) -> Result<()> {
    if acc.sparse().is_some() {
        bail!("{what}: accessor {} is sparse, which is not supported", acc.index());
    }
    let view = acc.view().with_context(|| format!("{what}: accessor {} has no buffer view", acc.index()))?;
    let elem = acc.size();
    let stride = view.stride().unwrap_or(elem);
    let need = match acc.count() {
        0 => 0,
        n => acc.offset() + stride * (n - 1) + elem,
    };
    if need > view.length() {
        bail!(
            "{what}: accessor {} needs {need} bytes but its buffer view {} holds {}",
            acc.index(),
            view.index(),
            view.length()
        );
    }
    let buffer = &buffers[view.buffer().index()];
    if view.offset() + view.length() > buffer.len() {
        bail!(
            "{what}: buffer view {} ends at byte {} but buffer {} holds {} bytes",
            view.index(),
            view.offset() + view.length(),
            view.buffer().index(),
            buffer.len()
        );
    }
    Ok(())
}

fn add_primitive(
    prim: &gltf::Primitive,
    what: &str,
    world: Mat4,
    material: u32,
    buffers: &[gltf::buffer::Data],
    out: &mut Collected,
    warnings: &mut Vec<String>,
) -> Result<()> {
    let mode = prim.mode();
    if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
        warnings.push(format!("{what}: {mode:?} primitives are not triangles; skipped"));
        return Ok(());
    }
    let pos_acc = prim.get(&gltf::Semantic::Positions).with_context(|| format!("{what}: has no POSITION"))?;
    check_accessor(&pos_acc, buffers, what)?;
    let normal_acc = prim.get(&gltf::Semantic::Normals);
    if let Some(acc) = &normal_acc {
        check_accessor(acc, buffers, what)?;
    }
    if let Some(acc) = prim.indices() {
        check_accessor(&acc, buffers, what)?;
    }
    let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d[..]));
    let positions: Vec<Vec3> =
        reader.read_positions().with_context(|| format!("{what}: unreadable POSITION"))?.map(Vec3::from).collect();
    if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
        bail!("{what}: POSITION {i} is not finite ({:?})", positions[i]);
    }
    let normals: Option<Vec<Vec3>> = reader.read_normals().map(|n| n.map(Vec3::from).collect());
    let textured = out.textured.contains(&true);
    let mut uv_sets: [Option<Vec<[f32; 2]>>; 2] = [None, None];
    if textured {
        for (set, slot) in uv_sets.iter_mut().enumerate() {
            if let Some(acc) = prim.get(&gltf::Semantic::TexCoords(set as u32)) {
                check_accessor(&acc, buffers, what)?;
                let uv: Vec<[f32; 2]> = reader
                    .read_tex_coords(set as u32)
                    .with_context(|| format!("{what}: unreadable TEXCOORD_{set}"))?
                    .into_f32()
                    .collect();
                if uv.len() != positions.len() {
                    bail!("{what}: TEXCOORD_{set} has {} entries for {} vertices", uv.len(), positions.len());
                }
                *slot = Some(uv);
            }
        }
        if out.textured.get(material as usize).copied().unwrap_or(false) && uv_sets[0].is_none() && uv_sets[1].is_none()
        {
            warnings
                .push(format!("{what}: its material has textures but it has no TEXCOORD_0; they read texel (0, 0)"));
        }
    }
    let indices: Vec<u32> = match reader.read_indices() {
        Some(i) => i.into_u32().collect(),
        None => (0..positions.len() as u32).collect(),
    };
    if let Some(&bad) = indices.iter().find(|&&i| i as usize >= positions.len()) {
        bail!("{what}: index {bad} is out of range (the primitive has {} vertices)", positions.len());
    }
    let corners: Vec<[u32; 3]> = match mode {
        Mode::Triangles => indices.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        // Strips alternate winding so that every triangle keeps the strip's front face.
        Mode::TriangleStrip => (2..indices.len())
            .map(|i| {
                if i % 2 == 0 {
                    [indices[i - 2], indices[i - 1], indices[i]]
                } else {
                    [indices[i - 1], indices[i - 2], indices[i]]
                }
            })
            .collect(),
        _ => (2..indices.len()).map(|i| [indices[0], indices[i - 1], indices[i]]).collect(),
    };
    let normal_matrix = Mat3::from_mat4(world).inverse().transpose();
    // A mirroring transform turns counter-clockwise into clockwise: swap two corners to keep
    // the front face where glTF says it is (spec 3.7.4).
    let mirrored = Mat3::from_mat4(world).determinant() < 0.0;
    for c in corners {
        let c = if mirrored { [c[0], c[2], c[1]] } else { c };
        let p = c.map(|i| world.transform_point3(positions[i as usize]));
        let geometric = (p[1] - p[0]).cross(p[2] - p[0]);
        if !geometric.is_finite() || geometric.length_squared() <= 0.0 {
            out.degenerate += 1;
            continue;
        }
        let face = geometric.normalize();
        let n = match &normals {
            Some(ns) => c.map(|i| {
                let n = (normal_matrix * ns[i as usize]).normalize_or_zero();
                if n.is_finite() && n != Vec3::ZERO {
                    n
                } else {
                    face
                }
            }),
            None => [face; 3],
        };
        out.triangles.push(Triangle { p, n, material });
        if textured {
            let corner = |i: u32| {
                let get = |set: &Option<Vec<[f32; 2]>>| set.as_ref().map_or([0.0; 2], |uv| uv[i as usize]);
                let (a, b) = (get(&uv_sets[0]), get(&uv_sets[1]));
                // A non-finite coordinate reads texel (0, 0) rather than garbage.
                [a[0], a[1], b[0], b[1]].map(|v| if v.is_finite() { v } else { 0.0 })
            };
            out.uvs.push(c.map(corner));
        }
    }
    Ok(())
}

fn choose_camera(
    cameras: &[Camera],
    options: &LoadOptions,
    triangles: &[Triangle],
    warnings: &mut Vec<String>,
) -> Result<Camera> {
    if let Some(name) = &options.camera {
        return cameras.iter().find(|c| &c.name == name).cloned().with_context(|| {
            let names: Vec<_> = cameras.iter().map(|c| format!("'{}'", c.name)).collect();
            format!(
                "no camera named '{name}' (cameras: {})",
                if names.is_empty() { "none".into() } else { names.join(", ") }
            )
        });
    }
    if let Some(c) = cameras.first() {
        return Ok(c.clone());
    }
    warnings.push("the scene has no perspective camera: using one that frames the whole scene".into());
    Ok(framing_camera(triangles))
}

/// A camera on the +z side of the scene's bounding sphere, looking at its center.
fn framing_camera(triangles: &[Triangle]) -> Camera {
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for t in triangles {
        for p in t.p {
            lo = lo.min(p);
            hi = hi.max(p);
        }
    }
    let center = 0.5 * (lo + hi);
    let radius = (0.5 * (hi - lo).length()).max(f32::MIN_POSITIVE);
    let yfov = 40f32.to_radians();
    let distance = radius / (0.5 * yfov).sin();
    Camera {
        name: "(framing)".into(),
        position: center + Vec3::Z * distance,
        forward: Vec3::NEG_Z,
        up: Vec3::Y,
        right: Vec3::X,
        yfov,
        aspect: None,
    }
}
