//! glTF 2.0 loading: every node of the default scene, as world-space triangles or, for meshes
//! that repeat, as instances of meshes stored once (instances.rs).

use super::files::{read_regular, SceneFiles, UriData};
use super::instances::{Instance, Instancing};
use super::motion::Snapshot;
use super::textures::TextureLoader;
use super::validate;
use super::{Camera, Material, PunctualKind, PunctualLight, Scene, Triangle};
use anyhow::{bail, Context as _, Result};
use glam::{Mat3, Mat4, Vec3};
use gltf::mesh::Mode;
use std::collections::{HashMap, HashSet};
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
    /// Let buffer and image URIs name files outside the scene's directory (absolute paths,
    /// `file:` URIs, `..` past the directory); off, a scene reads only the files beside it.
    pub allow_outside_files: bool,
    /// The animation that poses the nodes, by name or index [default: the first, if any].
    pub animation: Option<String>,
    /// The time of the pose, seconds of the animation [default: 0].
    pub time: f32,
    /// Shutter open and close, seconds of the animation: the scene moves between them (motion
    /// blur). None: the instant `time`.
    pub shutter: Option<(f32, f32)>,
    /// How meshes that several nodes draw are stored (instances.rs).
    pub instancing: super::instances::Mode,
}

/// Largest scene file (.gltf or .glb), in bytes.
const MAX_SCENE_FILE_BYTES: u64 = 1 << 34;
/// Largest emitted radiance (W/(m² sr)) or punctual intensity (W/sr, W/m²) per channel: film
/// sums of f32 radiance stay finite for over 10^8 samples per pixel, with room for the
/// geometric factors of light sampling.
pub const MAX_EMISSION: f32 = 1e30;
/// Largest distance of any vertex, camera or light from the origin, in meters: squared
/// distances between points stay within f32 (the kernels compute them in f32).
pub const MAX_COORDINATE: f32 = 1e15;
/// Largest squared length of a triangle's unnormalized normal (twice its area, squared): its
/// dot product in f32 must stay finite, with a margin of 8 (edges up to about 2.5e9 m).
const MAX_TWICE_AREA_SQUARED: f64 = f32::MAX as f64 / 8.0;

pub fn load(path: &Path, options: &LoadOptions) -> Result<Scene> {
    let bytes = read_regular(path, MAX_SCENE_FILE_BYTES, "scene file")
        .with_context(|| format!("cannot read scene file {}", path.display()))?;
    catching_panics(|| load_bytes(path, &bytes, options))
        .with_context(|| format!("cannot load scene {}", path.display()))
}

/// Runs `f`, turning a panic inside it (the gltf crate asserts on input it did not validate)
/// into an error; the panic's message goes into the error instead of to stderr.
fn catching_panics<T>(f: impl FnOnce() -> Result<T>) -> Result<T> {
    use std::cell::Cell;
    thread_local!(static QUIET: Cell<bool> = const { Cell::new(false) });
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(Cell::get) {
                previous(info)
            }
        }));
    });
    QUIET.with(|q| q.set(true));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    QUIET.with(|q| q.set(false));
    result.unwrap_or_else(|payload| {
        let message = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_default();
        bail!("the glTF reader failed on malformed data that vkmlt's checks did not catch ({message})")
    })
}

/// The document, its binary chunk (GLB) and any warnings about the file's form.
fn parse(bytes: &[u8], warnings: &mut Vec<String>) -> Result<gltf::Gltf> {
    let bytes = match bytes.strip_prefix(b"\xEF\xBB\xBF") {
        Some(rest) => {
            warnings.push("the file starts with a UTF-8 byte order mark, which glTF forbids; ignored".into());
            rest
        }
        None => bytes,
    };
    let glb = bytes.starts_with(b"glTF");
    gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| {
        let json_like = bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{');
        match e {
            _ if glb => anyhow::anyhow!("not a valid GLB (binary glTF) file: {e}"),
            gltf::Error::Deserialize(e) if json_like => anyhow::anyhow!("not a valid glTF 2.0 file: its JSON is malformed ({e})"),
            _ if !json_like => anyhow::anyhow!(
                "not a glTF 2.0 file: it is neither GLB (which starts with the magic 'glTF') nor glTF JSON (which starts with '{{')"
            ),
            e => anyhow::anyhow!("not a valid glTF 2.0 file: {e}"),
        }
    })
}

/// Every buffer's bytes: its data URI, its file beside the scene or the GLB's binary chunk, of
/// exactly the length it declares (a GLB chunk may carry up to 3 bytes of padding).
fn load_buffers(document: &gltf::Document, mut blob: Option<Vec<u8>>, files: &SceneFiles) -> Result<Vec<Vec<u8>>> {
    document
        .buffers()
        .map(|buffer| {
            let what = format!("buffer {}", buffer.index());
            let declared = buffer.length();
            let (data, padding) = match buffer.source() {
                gltf::buffer::Source::Bin => {
                    let data = blob.take().with_context(|| {
                        format!("{what} refers to the GLB binary chunk, which the file does not have")
                    })?;
                    (data, 3)
                }
                gltf::buffer::Source::Uri(uri) => match files.resolve(uri, &what)? {
                    UriData::Inline { bytes, .. } => (bytes, 0),
                    UriData::File(path) => (read_regular(&path, declared as u64, &what)?, 0),
                },
            };
            if data.len() < declared || data.len() > declared + padding {
                bail!("{what} holds {} bytes but declares a byteLength of {declared}", data.len());
            }
            Ok(data)
        })
        .collect()
}

fn load_bytes(path: &Path, bytes: &[u8], options: &LoadOptions) -> Result<Scene> {
    let mut warnings = Vec::new();
    let unvalidated = parse(bytes, &mut warnings)?;
    for ext in unvalidated.extensions_required() {
        if !SUPPORTED_EXTENSIONS.contains(&ext) {
            bail!("requires the glTF extension {ext}, which vkmlt does not support");
        }
    }
    for ext in unvalidated.extensions_used() {
        if !SUPPORTED_EXTENSIONS.contains(&ext) {
            warnings.push(format!("ignoring optional glTF extension {ext}"));
        }
    }
    let gltf::Gltf { document, blob } = unvalidated;
    validate::before_crate_validation(document.as_json())?;
    let document = gltf::Document::from_json(document.into_json()).context("the glTF document is not valid")?;
    validate::document(&document)?;
    let files = SceneFiles::new(path, options.allow_outside_files)?;
    let buffers = load_buffers(&document, blob, &files)?;

    let mut textures = TextureLoader::new(&files, &buffers);
    let materials = load_materials(&document, &mut textures, &mut warnings)?;
    let default_material = materials.len() as u32;
    warn_of_unrendered_geometry(&document, &mut warnings);

    let scene = document.default_scene().or_else(|| document.scenes().next()).context("the file has no scene")?;
    let textured: Vec<bool> = materials.iter().map(|m| m.textures().next().is_some()).collect();
    let animations = super::animation::load(&document, &buffers, &mut warnings)?;
    let chosen = super::animation::choose(&animations, options.animation.as_deref())?;
    if !options.time.is_finite() {
        bail!("--time-point must be a finite number of seconds, not {}", options.time);
    }
    let shutter = options.shutter.unwrap_or((options.time, options.time));
    let (open, close) = shutter;
    if !(open.is_finite() && close.is_finite() && close >= open) {
        bail!("--shutter OPEN,CLOSE needs finite seconds with CLOSE >= OPEN, not {open},{close}");
    }
    let mesh_slots = match options.instancing {
        super::instances::Mode::Off => HashMap::new(),
        _ => instanced_meshes(&document, &scene, &materials),
    };
    // The scene at one moment; with `keep_degenerate` every triangle, in one order at any time;
    // `decided`: the instance nodes of the first pose (None: this is the first).
    let collect = |t: f32, keep_degenerate: bool, decided: Option<&HashSet<usize>>, warnings: &mut Vec<String>| {
        let poses = chosen.map(|a| a.pose(t)).unwrap_or_default();
        let mut out = Collected {
            textured: textured.clone(),
            poses,
            keep_degenerate,
            mesh_slots: mesh_slots.clone(),
            instance_nodes: decided.cloned().unwrap_or_default(),
            decided: decided.is_some(),
            meshes: vec![None; if decided.is_some() { 0 } else { mesh_slots.len() }],
            ..Default::default()
        };
        for node in scene.nodes() {
            visit(&node, Mat4::IDENTITY, &buffers, default_material, &mut out, warnings, 0)?;
        }
        Result::<Collected>::Ok(out)
    };
    let may_move = chosen.is_some() && close > open;
    let mut out = collect(open, may_move, None, &mut warnings)?;
    let mut instancing = out.instancing();
    let mut materials = materials;
    materials.push(Material::gltf_default());
    if out.flat.triangles.is_empty() && instancing.instances.is_empty() {
        if out.flat.degenerate > 0 {
            let n = out.flat.degenerate;
            bail!("the scene has no triangles with an area: all {n} of its triangles are degenerate");
        }
        bail!("the scene has no triangles (meshes with triangle primitives in the default scene)");
    }
    let mut motion = None;
    if may_move {
        // A camera that frames the scene frames it as it is at shutter open, at every key.
        let framing = drawn_bounds(&out.flat.triangles, &instancing, &instancing.instances);
        let size = framing.0.distance(framing.1);
        let camera = choose_camera(&out.cameras, options, framing, &mut Vec::new())?;
        let at_open = Snapshot {
            triangles: out.flat.triangles.clone(),
            camera,
            lights: out.lights.clone(),
            instances: instancing.instances.clone(),
        };
        let decided = std::mem::take(&mut out.instance_nodes);
        let remap = out.mesh_remap();
        let pose = |t: f32| -> Result<Snapshot> {
            let c = collect(t, true, Some(&decided), &mut Vec::new())?;
            let camera = choose_camera(&c.cameras, options, framing, &mut Vec::new())?;
            let instances = c.instances.iter().map(|i| Instance { mesh: remap[i.mesh as usize], ..*i }).collect();
            Ok(Snapshot { triangles: c.flat.triangles, camera, lights: c.lights, instances })
        };
        let keys = super::motion::keys(chosen.unwrap(), shutter, size, &instancing, at_open, pose)?;
        // A triangle stays if it has an area at some key.
        let flat = &mut out.flat;
        let keep: Vec<bool> = match &keys {
            Some(keys) => {
                (0..flat.triangles.len()).map(|i| keys.iter().any(|(_, k)| has_area(&k.triangles[i]))).collect()
            }
            None => flat.triangles.iter().map(has_area).collect(),
        };
        flat.degenerate += keep.iter().filter(|&&k| !k).count();
        flat.triangles = kept(std::mem::take(&mut flat.triangles), &keep);
        if !flat.uvs.is_empty() {
            flat.uvs = kept(std::mem::take(&mut flat.uvs), &keep);
        }
        if flat.triangles.is_empty() && instancing.instances.is_empty() {
            let n = flat.degenerate;
            bail!("the scene has no triangles with an area: all {n} of its triangles are degenerate");
        }
        motion = keys.map(|keys| super::motion::Motion::new(shutter, keys, &keep));
    }
    if options.instancing == super::instances::Mode::Auto {
        super::instances::flatten_still(&mut instancing, &mut out.flat.triangles, &mut out.flat.uvs, motion.as_mut());
    }
    let bounds = drawn_bounds(&out.flat.triangles, &instancing, &instancing.instances);
    let mut camera = choose_camera(&out.cameras, options, bounds, &mut warnings)?;
    if let Some(m) = &motion {
        // The same camera, unless it frames the scene: then the keys' one (framed before the
        // degenerate triangles went).
        camera = m.keys[0].camera.clone();
    }
    let mut hash = super::ContentHash::default();
    hash.add(bytes);
    for b in &buffers {
        hash.add(b);
    }
    for image in &textures.images {
        hash.add(&image.rgba);
    }
    // Once each: a light or mesh that several nodes use warns once.
    let mut seen = HashSet::new();
    warnings.retain(|w| seen.insert(w.clone()));
    let mut scene = Scene {
        path: path.to_path_buf(),
        triangles: out.flat.triangles,
        instancing,
        materials,
        camera,
        lights: out.lights,
        images: textures.images,
        uvs: out.flat.uvs,
        warnings,
        degenerate_triangles: out.flat.degenerate,
        content_hash: hash.0,
        posed_by: chosen.map(|a| (a.index, open)),
        animations,
        motion,
    };
    if !scene.has_light() {
        scene.warnings.push(
            "the scene has no light (no emissive triangle, no punctual light of nonzero intensity): it renders black"
                .into(),
        );
    }
    Ok(scene)
}

fn finite_or(value: f32, fallback: f32) -> f32 {
    if value.is_finite() {
        value
    } else {
        fallback
    }
}

/// What of the meshes is not rendered (materials say their own): meshes are drawn as stored.
fn warn_of_unrendered_geometry(document: &gltf::Document, warnings: &mut Vec<String>) {
    if document.nodes().any(|n| n.skin().is_some()) {
        warnings.push("skins are not supported; skinned meshes are drawn in their bind pose".into());
    }
    if document.meshes().any(|m| m.weights().is_some_and(|w| w.iter().any(|&x| x != 0.0))) {
        warnings.push("morph targets are not supported; meshes are drawn without them".into());
    }
    let colored = document.meshes().filter(|m| m.primitives().any(|p| p.get(&gltf::Semantic::Colors(0)).is_some()));
    if let Some(first) = colored.clone().next() {
        let name = first.name().map_or_else(|| format!("mesh {}", first.index()), |n| format!("mesh '{n}'"));
        warnings.push(format!(
            "vertex colors (COLOR_0) are not supported; ignored ({name} and {} more)",
            colored.count() - 1
        ));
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
            let transmission_texture = m.transmission().and_then(|t| t.transmission_texture()).is_some();
            let specular_textures =
                m.specular().is_some_and(|s| s.specular_texture().is_some() || s.specular_color_texture().is_some());
            if transmission_texture || specular_textures {
                warnings.push(format!(
                    "material '{name}': transmission and specular textures are not supported; their factors are used"
                ));
            }
            if m.alpha_mode() != gltf::material::AlphaMode::Opaque {
                warnings.push(format!(
                    "material '{name}': alphaMode {:?} is not supported; rendered opaque",
                    m.alpha_mode()
                ));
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
            // Beer's law: attenuationColor is what remains after attenuationDistance meters. A
            // thicknessFactor of 0 (the extension's default) makes the material thin-walled by
            // the spec: no volume, so nothing absorbs.
            let absorption = m
                .volume()
                .map(|v| {
                    let distance = v.attenuation_distance();
                    let color = Vec3::from(v.attenuation_color()).clamp(Vec3::splat(1e-6), Vec3::ONE);
                    let absorbs = distance.is_finite() && distance > 0.0 && color.min_element() < 1.0;
                    if absorbs && v.thickness_factor() <= 0.0 {
                        warnings.push(format!(
                            "material '{name}': KHR_materials_volume with thicknessFactor 0 is thin-walled, \
                             so its attenuation is ignored"
                        ));
                        return Vec3::ZERO;
                    }
                    if absorbs {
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
            let strength = m.emissive_strength().unwrap_or(1.0).max(0.0);
            let emission = (Vec3::from(m.emissive_factor()) * strength).max(Vec3::ZERO);
            check_emission(emission, || format!("material '{name}': emissive factor x strength"))?;
            Ok(Material {
                base_color: Vec3::new(base[0], base[1], base[2]).clamp(Vec3::ZERO, Vec3::ONE),
                metallic: finite_or(pbr.metallic_factor(), 1.0).clamp(0.0, 1.0),
                roughness: finite_or(pbr.roughness_factor(), 1.0).clamp(0.0, 1.0),
                specular: finite_or(specular, 1.0).clamp(0.0, 1.0),
                specular_color: specular_color.clamp(Vec3::ZERO, Vec3::splat(f32::MAX)),
                ior,
                transmission,
                absorption,
                emission,
                double_sided: m.double_sided(),
                base_color_texture,
                metallic_roughness_texture,
                emissive_texture,
                name,
            })
        })
        .collect()
}

/// Triangles with their texture coordinates.
#[derive(Default)]
struct Geometry {
    triangles: Vec<Triangle>,
    /// Per triangle (see `Scene::uvs`), kept while any material is textured.
    uvs: Vec<[[f32; 4]; 3]>,
    /// Triangles dropped for having no area.
    degenerate: usize,
}

#[derive(Default)]
struct Collected {
    /// Per material (the default one last, never textured): whether it uses a texture.
    textured: Vec<bool>,
    /// The world-space triangles of the nodes that are not instances.
    flat: Geometry,
    cameras: Vec<Camera>,
    lights: Vec<PunctualLight>,
    /// The chosen animation's pose of each animated node.
    poses: std::collections::HashMap<usize, super::animation::Pose>,
    /// Keep triangles without an area (and their texture coordinates), so that poses at other
    /// times have the same triangles in the same order.
    keep_degenerate: bool,
    /// glTF mesh index to its slot in `Instancing::meshes`, for the meshes that may be instanced
    /// (`instanced_meshes`).
    mesh_slots: HashMap<usize, u32>,
    /// The nodes drawn as instances. Decided at the first pose (shutter open) and kept at every
    /// other (`decided`), so that all poses have the same triangles and instances in one order.
    instance_nodes: HashSet<usize>,
    decided: bool,
    /// Filled at the first pose: the instanced meshes, in their own space, with the degenerate
    /// triangles each dropped.
    meshes: Vec<Option<(super::instances::Mesh, usize)>>,
    instances: Vec<super::instances::Instance>,
}

impl Collected {
    /// The meshes that have instances, and the instances (at the first pose).
    fn instancing(&mut self) -> Instancing {
        let remap = self.mesh_remap();
        let meshes: Vec<_> = std::mem::take(&mut self.meshes)
            .into_iter()
            .zip(&remap)
            .filter(|(_, &r)| r != u32::MAX)
            .flat_map(|(m, _)| m)
            .collect();
        self.flat.degenerate += meshes.iter().map(|(_, degenerate)| degenerate).sum::<usize>();
        Instancing {
            meshes: meshes.into_iter().map(|(m, _)| m).collect(),
            instances: self.instances.iter().map(|i| Instance { mesh: remap[i.mesh as usize], ..*i }).collect(),
        }
    }

    /// Slot to index among the meshes that have instances (u32::MAX: none has), at the first
    /// pose; later poses have the same instances.
    fn mesh_remap(&self) -> Vec<u32> {
        let mut used = vec![false; self.mesh_slots.len()];
        self.instances.iter().for_each(|i| used[i.mesh as usize] = true);
        super::instances::renumbered(&used)
    }
}

/// Bounds of what the scene draws: its flat triangles and `instances`.
fn drawn_bounds(flat: &[Triangle], instancing: &Instancing, instances: &[Instance]) -> (Vec3, Vec3) {
    let (a, b) = super::bounds_of(flat);
    let (c, d) = instancing.bounds_of(instances);
    (a.min(c), b.max(d))
}

/// The items `keep` marks.
pub(super) fn kept<T>(items: Vec<T>, keep: &[bool]) -> Vec<T> {
    items.into_iter().zip(keep).filter(|(_, &k)| k).map(|(x, _)| x).collect()
}

/// Whether a triangle has an area: the loader's test for degenerate triangles.
fn has_area(t: &Triangle) -> bool {
    t.cross() != Vec3::ZERO
}

const MAX_NODE_DEPTH: usize = 256;

/// A node's local transform, with the animated parts of its pose in place of its own (composed
/// as glTF composes TRS, so a pose equal to the node's own gives the same matrix).
fn local_transform(node: &gltf::Node, pose: Option<&super::animation::Pose>) -> gltf::scene::Transform {
    let Some(pose) = pose else { return node.transform() };
    let (t, r, s) = node.transform().decomposed();
    gltf::scene::Transform::Decomposed {
        translation: pose.translation.map_or(t, |v| v.to_array()),
        rotation: pose.rotation.map_or(r, |q| q.to_array()),
        scale: pose.scale.map_or(s, |v| v.to_array()),
    }
}

fn visit(
    node: &gltf::Node,
    parent: Mat4,
    buffers: &[Vec<u8>],
    default_material: u32,
    out: &mut Collected,
    warnings: &mut Vec<String>,
    depth: usize,
) -> Result<()> {
    if depth > MAX_NODE_DEPTH {
        bail!("node hierarchy deeper than {MAX_NODE_DEPTH} (a cycle?) at node {}", node.index());
    }
    let local = Mat4::from_cols_array_2d(&local_transform(node, out.poses.get(&node.index())).matrix());
    let world = parent * local;
    if !world.is_finite() {
        bail!("node {} has a non-finite transform", node.index());
    }
    if let Some(mesh) = node.mesh() {
        match instance_of(node, &mesh, world, buffers, default_material, out, warnings)? {
            Some(instance) => out.instances.push(instance),
            None => {
                let keep = out.keep_degenerate;
                add_mesh(&mesh, world, default_material, buffers, &out.textured, keep, &mut out.flat, warnings)?;
            }
        }
    }
    if let Some(cam) = node.camera() {
        match cam.projection() {
            gltf::camera::Projection::Perspective(p) => {
                let name = cam.name().unwrap_or("").to_string();
                let position = world.transform_point3(Vec3::ZERO);
                let (forward, up0) = (world.transform_vector3(Vec3::NEG_Z), world.transform_vector3(Vec3::Y));
                // Relative to the axes' lengths, so a uniformly scaled camera is fine.
                let sine = forward.cross(up0).length() / (forward.length() * up0.length());
                if !(sine.is_finite() && sine > 1e-4) {
                    bail!(
                        "camera {} ('{name}') on node {}: its transform has no view direction (a scale of 0, or its up axis along its view direction)",
                        cam.index(),
                        node.index()
                    );
                }
                check_position(position, || format!("camera {} ('{name}')", cam.index()))?;
                let forward = forward.normalize();
                let right = forward.cross(up0).normalize();
                let up = right.cross(forward);
                out.cameras.push(Camera {
                    name,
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
        out.lights.push(punctual_light(&light, world, warnings)?);
    }
    for child in node.children() {
        visit(&child, world, buffers, default_material, out, warnings, depth + 1)?;
    }
    Ok(())
}

fn punctual_light(
    light: &gltf::khr_lights_punctual::Light,
    world: Mat4,
    warnings: &mut Vec<String>,
) -> Result<PunctualLight> {
    use gltf::khr_lights_punctual::Kind;
    let name = light.name().map(str::to_string).unwrap_or_else(|| format!("light {}", light.index()));
    // A spot too narrow to light anything is left out (its intensity 0).
    let mut lights_nothing = false;
    let kind = match light.kind() {
        Kind::Point => PunctualKind::Point,
        Kind::Directional => PunctualKind::Directional,
        Kind::Spot { inner_cone_angle, outer_cone_angle } => {
            let given = finite_or(outer_cone_angle, std::f32::consts::FRAC_PI_4);
            let outer = given.clamp(0.0, std::f32::consts::FRAC_PI_2);
            if outer != given {
                warnings.push(format!("{name}: spot outer cone {given} rad is outside [0, pi/2]; using {outer}"));
            }
            lights_nothing = outer.cos() >= 1.0;
            if lights_nothing {
                warnings.push(format!("{name}: spot outer cone {outer} rad is too narrow to light anything; left out"));
            }
            let mut inner = finite_or(inner_cone_angle, 0.0).max(0.0);
            if inner > outer {
                warnings
                    .push(format!("{name}: spot inner cone {inner} > outer cone {outer}; using the outer for both"));
                inner = outer;
            }
            PunctualKind::Spot { cos_inner: inner.cos(), cos_outer: outer.cos() }
        }
    };
    let color = Vec3::from(light.color());
    if color.min_element() < 0.0 {
        warnings.push(format!("{name}: color {:?} has a negative channel; taken as 0", color.to_array()));
    }
    if light.intensity() < 0.0 {
        warnings.push(format!("{name}: intensity {} is negative; taken as 0", light.intensity()));
    }
    if let Some(range) = light.range() {
        warnings.push(format!(
            "{name}: range {range} is ignored; the light falls off as the inverse square of distance at every distance"
        ));
    }
    let intensity = match lights_nothing {
        true => Vec3::ZERO,
        false => color.max(Vec3::ZERO) * light.intensity().max(0.0),
    };
    check_emission(intensity, || format!("light {} ('{name}'): color x intensity", light.index()))?;
    let position = world.transform_point3(Vec3::ZERO);
    check_position(position, || format!("light {} ('{name}')", light.index()))?;
    Ok(PunctualLight {
        kind,
        position,
        direction: world.transform_vector3(Vec3::NEG_Z).normalize_or(Vec3::NEG_Z),
        intensity,
    })
}

/// Emission that the kernels can carry: finite and at most `MAX_EMISSION` per channel.
fn check_emission(value: Vec3, what: impl Fn() -> String) -> Result<()> {
    if !(value.is_finite() && value.max_element() <= MAX_EMISSION) {
        bail!("{} is {:?}, beyond the {MAX_EMISSION:e} per channel vkmlt can render", what(), value.to_array());
    }
    Ok(())
}

/// A point the kernels can compute distances to (see `MAX_COORDINATE`).
fn check_position(p: Vec3, what: impl Fn() -> String) -> Result<()> {
    if !(p.is_finite() && p.abs().max_element() <= MAX_COORDINATE) {
        bail!(
            "{} is at {:?}, farther than {MAX_COORDINATE:e} m from the origin, where squared distances overflow 32-bit floats; scale the scene down",
            what(),
            p.to_array()
        );
    }
    Ok(())
}

/// Adds every primitive of `mesh`, transformed by `world`, to `into` (as `add_primitive`).
#[allow(clippy::too_many_arguments)]
fn add_mesh(
    mesh: &gltf::Mesh,
    world: Mat4,
    default_material: u32,
    buffers: &[Vec<u8>],
    textured_materials: &[bool],
    keep_degenerate: bool,
    into: &mut Geometry,
    warnings: &mut Vec<String>,
) -> Result<()> {
    for prim in mesh.primitives() {
        let what = format!("mesh {} ('{}') primitive {}", mesh.index(), mesh.name().unwrap_or(""), prim.index());
        let material = prim.material().index().map(|i| i as u32).unwrap_or(default_material);
        add_primitive(&prim, &what, world, material, buffers, textured_materials, keep_degenerate, into, warnings)?;
    }
    Ok(())
}

/// The glTF meshes that may be instanced, each with its slot in `Instancing::meshes`: those
/// that nodes of `scene` draw more than once and that do not emit (instances.rs says why).
fn instanced_meshes(document: &gltf::Document, scene: &gltf::Scene, materials: &[Material]) -> HashMap<usize, u32> {
    fn count(node: &gltf::Node, uses: &mut [usize], depth: usize) {
        // Deeper hierarchies are an error of `visit`.
        if depth > MAX_NODE_DEPTH {
            return;
        }
        if let Some(mesh) = node.mesh() {
            uses[mesh.index()] += 1;
        }
        node.children().for_each(|c| count(&c, uses, depth + 1));
    }
    let mut uses = vec![0; document.meshes().len()];
    scene.nodes().for_each(|n| count(&n, &mut uses, 0));
    let emits =
        |mesh: &gltf::Mesh| mesh.primitives().any(|p| p.material().index().is_some_and(|i| materials[i].is_emissive()));
    document
        .meshes()
        .filter(|m| uses[m.index()] > 1 && !emits(m))
        .enumerate()
        .map(|(slot, m)| (m.index(), slot as u32))
        .collect()
}

/// Node `node`'s mesh as an instance, or None where it is flattened: the mesh does not repeat
/// or emits, or (decided at the first pose) the node's transform mirrors, is singular, or
/// places the mesh where the flattened triangles' limits would not hold.
fn instance_of(
    node: &gltf::Node,
    mesh: &gltf::Mesh,
    world: Mat4,
    buffers: &[Vec<u8>],
    default_material: u32,
    out: &mut Collected,
    warnings: &mut Vec<String>,
) -> Result<Option<super::instances::Instance>> {
    let Some(&slot) = out.mesh_slots.get(&mesh.index()) else { return Ok(None) };
    let instance = super::instances::Instance { mesh: slot, world_from_mesh: world };
    if out.decided {
        return Ok(out.instance_nodes.contains(&node.index()).then_some(instance));
    }
    if out.meshes[slot as usize].is_none() {
        let mut g = Geometry::default();
        add_mesh(mesh, Mat4::IDENTITY, default_material, buffers, &out.textured, false, &mut g, warnings)?;
        let bounds = super::bounds_of(&g.triangles);
        let name = mesh.name().unwrap_or("").to_string();
        let m = super::instances::Mesh { name, triangles: g.triangles, uvs: g.uvs, bounds };
        out.meshes[slot as usize] = Some((m, g.degenerate));
    }
    let (m, _) = out.meshes[slot as usize].as_ref().unwrap();
    let det = Mat3::from_mat4(world).determinant();
    let corners = super::instances::corners(m.bounds).map(|c| world.transform_point3(c));
    let (lo, hi) = corners.iter().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &p| (lo.min(p), hi.max(p)));
    let placed = corners.iter().all(|c| c.abs().max_element() <= MAX_COORDINATE)
        && (lo.distance(hi) as f64).powi(2) * 4.0 <= MAX_TWICE_AREA_SQUARED;
    let drawn = !m.triangles.is_empty() && det > 0.0 && Mat3::from_mat4(world).inverse().is_finite() && placed;
    if drawn {
        out.instance_nodes.insert(node.index());
    }
    Ok(drawn.then_some(instance))
}

/// Adds a primitive's triangles, transformed by `world`, to `into` (`textured`: per material,
/// whether it uses a texture; `keep_degenerate`: as `Collected`'s).
#[allow(clippy::too_many_arguments)]
fn add_primitive(
    prim: &gltf::Primitive,
    what: &str,
    world: Mat4,
    material: u32,
    buffers: &[Vec<u8>],
    textured_materials: &[bool],
    keep_degenerate: bool,
    into: &mut Geometry,
    warnings: &mut Vec<String>,
) -> Result<()> {
    let mode = prim.mode();
    if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
        warnings.push(format!("{what}: {mode:?} primitives are not triangles; skipped"));
        return Ok(());
    }
    if prim.get(&gltf::Semantic::Positions).is_none() {
        bail!("{what}: has no POSITION");
    }
    let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d[..]));
    let positions: Vec<Vec3> =
        reader.read_positions().with_context(|| format!("{what}: unreadable POSITION"))?.map(Vec3::from).collect();
    // Its index only: with --allow-outside-files a buffer may be any file, and errors never
    // repeat what a file holds.
    if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
        bail!("{what}: POSITION {i} is not finite");
    }
    let normals: Option<Vec<Vec3>> = reader.read_normals().map(|n| n.map(Vec3::from).collect());
    let textured = textured_materials.contains(&true);
    let mut uv_sets: [Option<Vec<[f32; 2]>>; 2] = [None, None];
    if textured {
        for (set, slot) in uv_sets.iter_mut().enumerate() {
            if prim.get(&gltf::Semantic::TexCoords(set as u32)).is_some() {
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
        if textured_materials.get(material as usize).copied().unwrap_or(false)
            && uv_sets[0].is_none()
            && uv_sets[1].is_none()
        {
            warnings
                .push(format!("{what}: its material has textures but it has no TEXCOORD_0; they read texel (0, 0)"));
        }
    }
    let indices: Vec<u32> = match reader.read_indices() {
        Some(i) => i.into_u32().collect(),
        None => (0..positions.len() as u32).collect(),
    };
    // Its position, not its value (see POSITION above).
    if let Some(k) = indices.iter().position(|&i| i as usize >= positions.len()) {
        bail!("{what}: index {k} of its index list is out of range (the primitive has {} vertices)", positions.len());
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
        for &q in &p {
            check_position(q, || format!("{what}: a vertex"))?;
        }
        let geometric = (p[1] - p[0]).cross(p[2] - p[0]);
        // In f64 (finite: the vertices are bounded): in f32 the squared length of a large
        // triangle's normal overflows to infinity.
        let twice_area_sq = geometric.as_dvec3().length_squared();
        if twice_area_sq > MAX_TWICE_AREA_SQUARED {
            let size = (p[1] - p[0]).length().max((p[2] - p[0]).length());
            bail!(
                "{what}: a triangle with edges of {size:.3e} m is too large: the kernels compute its normal in 32-bit floats, \
                 which hold triangles with edges up to about 2.5e9 m; scale the scene down"
            );
        }
        if twice_area_sq <= 0.0 && !keep_degenerate {
            into.degenerate += 1;
            continue;
        }
        let face = if twice_area_sq > 0.0 { geometric.normalize() } else { Vec3::Z };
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
        into.triangles.push(Triangle { p, n, material });
        if textured {
            let corner = |i: u32| {
                let get = |set: &Option<Vec<[f32; 2]>>| set.as_ref().map_or([0.0; 2], |uv| uv[i as usize]);
                let (a, b) = (get(&uv_sets[0]), get(&uv_sets[1]));
                // A non-finite coordinate reads texel (0, 0) rather than garbage.
                [a[0], a[1], b[0], b[1]].map(|v| if v.is_finite() { v } else { 0.0 })
            };
            into.uvs.push(c.map(corner));
        }
    }
    Ok(())
}

fn choose_camera(
    cameras: &[Camera],
    options: &LoadOptions,
    bounds: (Vec3, Vec3),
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
    Ok(framing_camera(bounds))
}

/// A camera on the +z side of the scene's bounding sphere (of bounds `lo`, `hi`), looking at
/// its center.
fn framing_camera((lo, hi): (Vec3, Vec3)) -> Camera {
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
