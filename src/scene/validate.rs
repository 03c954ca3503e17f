//! What glTF 2.0 requires of a document that the gltf crate does not check, checked before any
//! of its data is read: the node hierarchy is a set of disjoint trees, buffer views and accessors
//! lie inside their buffers (in checked arithmetic: no offset or count can wrap a bound), each
//! mesh attribute has the types its semantic allows, images name their data and its format, and
//! cameras have a usable projection. The crate's readers panic or loop on what fails here.

use anyhow::{bail, Context as _, Result};
use gltf::accessor::{DataType, Dimensions};
use gltf::Semantic;

/// Narrowest vertical field of view, in radians: below it the per-pixel ray offsets of a
/// 4096-pixel image (tan(yfov/2) / 2048) fall under f32's relative precision around a unit
/// forward vector, and every pixel sees the same ray.
pub const MIN_YFOV: f32 = 1e-3;

/// Checks on the unvalidated JSON: the gltf crate's own validation follows these indices
/// without a bounds check (a POSITION accessor's min and max), and panics on a bad one.
pub fn before_crate_validation(root: &gltf::json::Root) -> Result<()> {
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            for (semantic, index) in &prim.attributes {
                if index.value() >= root.accessors.len() {
                    bail!(
                        "mesh {m} primitive {p}: attribute {semantic:?} names accessor {}, but the file has {} accessors",
                        index.value(),
                        root.accessors.len()
                    );
                }
            }
        }
    }
    Ok(())
}

pub fn document(doc: &gltf::Document) -> Result<()> {
    nodes_form_trees(doc)?;
    for view in doc.views() {
        let end = view.offset().checked_add(view.length());
        let buffer = view.buffer();
        if end.is_none_or(|end| end > buffer.length()) {
            bail!(
                "buffer view {} (bytes {} + {}) runs past the end of buffer {} ({} bytes)",
                view.index(),
                view.offset(),
                view.length(),
                buffer.index(),
                buffer.length()
            );
        }
    }
    for accessor in doc.accessors() {
        check_accessor(&accessor)?;
    }
    for mesh in doc.meshes() {
        for prim in mesh.primitives() {
            let what = format!("mesh {} ('{}') primitive {}", mesh.index(), mesh.name().unwrap_or(""), prim.index());
            check_primitive(&prim).with_context(|| what)?;
        }
    }
    for (index, image) in doc.as_json().images.iter().enumerate() {
        check_image(index, image)?;
    }
    for (index, camera) in doc.as_json().cameras.iter().enumerate() {
        check_camera(index, camera)?;
    }
    Ok(())
}

/// glTF 2.0 section 3.5.3: "the node hierarchy MUST be a set of disjoint strict trees", and a
/// scene lists root nodes only. A shared child makes traversal exponential; a cycle, endless.
fn nodes_form_trees(doc: &gltf::Document) -> Result<()> {
    let mut parent: Vec<Option<usize>> = vec![None; doc.nodes().len()];
    for node in doc.nodes() {
        for child in node.children() {
            if child.index() == node.index() {
                bail!("node {} lists itself as a child (the node hierarchy must be a tree)", node.index());
            }
            if let Some(first) = parent[child.index()].replace(node.index()) {
                bail!(
                    "node {} has two parents, nodes {first} and {} (the node hierarchy must be a set of disjoint trees)",
                    child.index(),
                    node.index()
                );
            }
        }
    }
    // With one parent each, a node that cannot reach a root by parents is on a cycle.
    for start in 0..parent.len() {
        let mut node = start;
        for _ in 0..parent.len() {
            match parent[node] {
                Some(p) => node = p,
                None => break,
            }
        }
        if parent[node].is_some() {
            bail!("node {start} is part of a cycle of nodes (the node hierarchy must be a tree)");
        }
    }
    for scene in doc.scenes() {
        let mut seen = std::collections::HashSet::new();
        for node in scene.nodes() {
            if let Some(p) = parent[node.index()] {
                bail!("scene {} lists node {} as a root, but node {p} is its parent", scene.index(), node.index());
            }
            if !seen.insert(node.index()) {
                bail!("scene {} lists node {} twice", scene.index(), node.index());
            }
        }
    }
    Ok(())
}

fn component_bytes(t: DataType) -> usize {
    match t {
        DataType::I8 | DataType::U8 => 1,
        DataType::I16 | DataType::U16 => 2,
        DataType::U32 | DataType::F32 => 4,
    }
}

/// An accessor's elements lie inside its buffer view (spec 3.6.2.4), the stride holds one element.
fn check_accessor(acc: &gltf::Accessor) -> Result<()> {
    let what = || format!("accessor {}", acc.index());
    if acc.sparse().is_some() {
        bail!("{}: sparse accessors are not supported", what());
    }
    let Some(view) = acc.view() else {
        // All zeros by the spec; no mesh data of ours can use it (checked with the primitive).
        return Ok(());
    };
    let element = acc.dimensions().multiplicity() * component_bytes(acc.data_type());
    let stride = view.stride().unwrap_or(element);
    if stride < element {
        bail!(
            "{}: buffer view {} has a byteStride of {stride} bytes, less than one element ({element} bytes: {:?} of {:?})",
            what(),
            view.index(),
            acc.dimensions(),
            acc.data_type()
        );
    }
    if acc.offset() % component_bytes(acc.data_type()) != 0 {
        bail!("{}: byteOffset {} is not a multiple of its component size", what(), acc.offset());
    }
    let need = match acc.count() {
        0 => Some(0),
        n => (n - 1).checked_mul(stride).and_then(|b| b.checked_add(element)).and_then(|b| b.checked_add(acc.offset())),
    };
    match need {
        Some(need) if need <= view.length() => Ok(()),
        Some(need) => bail!(
            "accessor {} needs {need} bytes but its buffer view {} holds {}",
            acc.index(),
            view.index(),
            view.length()
        ),
        None => bail!("{}: count {} with stride {stride} overflows any buffer", what(), acc.count()),
    }
}

/// The types glTF 2.0 section 3.7.2.1 allows for the attributes vkmlt reads.
fn check_primitive(prim: &gltf::Primitive) -> Result<()> {
    let mut count = None;
    for (semantic, acc) in prim.attributes() {
        let (dims, types): (Dimensions, &[(DataType, bool)]) = match semantic {
            Semantic::Positions | Semantic::Normals => (Dimensions::Vec3, &[(DataType::F32, false)]),
            Semantic::TexCoords(_) => {
                (Dimensions::Vec2, &[(DataType::F32, false), (DataType::U8, true), (DataType::U16, true)])
            }
            _ => continue,
        };
        let actual = (acc.data_type(), acc.data_type() != DataType::F32 && acc.normalized());
        if acc.dimensions() != dims || !types.contains(&actual) {
            let allowed: Vec<String> = types
                .iter()
                .map(|(t, normalized)| format!("{t:?}{}", if *normalized { " normalized" } else { "" }))
                .collect();
            bail!(
                "attribute {semantic:?} (accessor {}) is {:?} of {:?}{}; glTF requires {dims:?} of {}",
                acc.index(),
                acc.dimensions(),
                acc.data_type(),
                if acc.normalized() { " normalized" } else { "" },
                allowed.join(" or ")
            );
        }
        if acc.view().is_none() {
            bail!("attribute {semantic:?} (accessor {}) has no buffer view", acc.index());
        }
        match count {
            None => count = Some(acc.count()),
            Some(n) if n != acc.count() => {
                bail!("attribute {semantic:?} has {} entries where the other attributes have {n}", acc.count())
            }
            Some(_) => {}
        }
    }
    if let Some(acc) = prim.indices() {
        let unsigned = matches!(acc.data_type(), DataType::U8 | DataType::U16 | DataType::U32);
        if acc.dimensions() != Dimensions::Scalar || !unsigned {
            bail!(
                "its indices (accessor {}) are {:?} of {:?}; glTF requires scalar unsigned integers (5121, 5123 or 5125)",
                acc.index(),
                acc.dimensions(),
                acc.data_type()
            );
        }
        if acc.view().is_none() {
            bail!("its indices (accessor {}) have no buffer view", acc.index());
        }
    }
    Ok(())
}

/// An image names its data, and data in a buffer view says its format (spec 3.8.4.2).
fn check_image(index: usize, image: &gltf::json::Image) -> Result<()> {
    match (&image.uri, &image.buffer_view, &image.mime_type) {
        (Some(_), Some(_), _) => bail!("image {index} has both a uri and a bufferView (glTF allows one)"),
        (None, None, _) => bail!("image {index} has neither a uri nor a bufferView"),
        (None, Some(_), None) => {
            bail!("image {index} is in a bufferView but has no mimeType (glTF requires one there)")
        }
        _ => Ok(()),
    }
}

/// A perspective camera with a field of view that renders (spec 3.10.3): yfov in (0, pi),
/// 0 < znear < zfar, a positive aspect ratio. The projection its type names must be there.
fn check_camera(index: usize, camera: &gltf::json::Camera) -> Result<()> {
    use gltf::json::camera::Type;
    use gltf::json::validation::Checked;
    let what = || format!("camera {index} ('{}')", camera.name.as_deref().unwrap_or(""));
    let p = match (&camera.type_, &camera.perspective, &camera.orthographic) {
        (Checked::Valid(Type::Perspective), Some(p), _) => p,
        (Checked::Valid(Type::Orthographic), _, Some(_)) => return Ok(()),
        _ => bail!("{}: its type and its projection do not match (or the type is unknown)", what()),
    };
    let yfov = p.yfov;
    if !(yfov.is_finite() && (MIN_YFOV..std::f32::consts::PI).contains(&yfov)) {
        bail!("{}: yfov {yfov} rad is outside [{MIN_YFOV}, pi) (a vertical field of view in radians)", what());
    }
    if !(p.znear.is_finite() && p.znear > 0.0) {
        bail!("{}: znear {} must be a positive number", what(), p.znear);
    }
    if let Some(zfar) = p.zfar {
        if zfar.is_nan() || zfar <= p.znear {
            bail!("{}: zfar {zfar} must be greater than znear {}", what(), p.znear);
        }
    }
    if let Some(aspect) = p.aspect_ratio {
        if !(aspect.is_finite() && aspect > 0.0) {
            bail!("{}: aspectRatio {aspect} must be a positive number", what());
        }
    }
    Ok(())
}
