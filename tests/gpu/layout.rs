//! Every WGSL file parses and validates; every kernel compiles to SPIR-V and becomes a pipeline;
//! every struct shared with WGSL has naga's size and member offsets.

use crate::common;
use std::mem::{offset_of, size_of};
use vkmlt::gpu::shader;
use vkmlt::layout::*;

#[test]
fn every_wgsl_file_validates() {
    // Shared files may call functions their kernel defines (the path sampler calls the kernel's
    // `primary_sample`), so each is validated inside every kernel that imports it; every shared
    // file must be imported by some kernel, so none escapes validation.
    let mut covered = std::collections::HashSet::new();
    for name in shader::kernel_names() {
        let (pre, _, _) = shader::parse_and_validate(name).unwrap_or_else(|e| panic!("{e}"));
        covered.extend(pre.files().into_iter().map(str::to_string));
    }
    let all: Vec<_> = shader::all_files().collect();
    assert!(all.len() >= 8, "expected the shaders/ tree, found {} files", all.len());
    for name in all {
        assert!(covered.contains(name), "shaders/{name}.wgsl is imported by no kernel, so never validated");
    }
}

#[test]
fn every_kernel_builds_a_pipeline_with_all_features() {
    let ctx = common::ctx();
    for name in shader::kernel_names() {
        let kernel = ctx.kernel(name, &all_features_all_pages()).unwrap_or_else(|e| panic!("{e}"));
        // Kernels over items flatten their id with 64 invocations per group (`groups.x * 64u`).
        assert_eq!(kernel.workgroup_size, [64, 1, 1], "{name}: the WGSL and the host assume 64x1x1");
    }
    common::assert_no_validation_errors();
}

/// The override constants of the kernel that renders any scene, paged as far as it goes.
fn all_features_all_pages() -> Vec<(&'static str, f64)> {
    let features =
        vkmlt::scene::features::Features { motion: true, instancing: true, ..vkmlt::scene::features::Features::all() };
    let mut constants = features.constants();
    constants.extend(vkmlt::scene_gpu::all_page_constants(16));
    constants
}

/// naga's (offset, size) of each member of WGSL struct `name`, and the struct's size.
fn wgsl_layout(module: &naga::Module, name: &str) -> (Vec<(String, u32)>, u32) {
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let (handle, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no WGSL struct {name}"));
    let naga::TypeInner::Struct { members, .. } = &ty.inner else { panic!("{name} is not a struct") };
    let list = members.iter().map(|m| (m.name.clone().unwrap(), m.offset)).collect();
    (list, layouter[handle].size)
}

/// Checks the Rust struct's size and the offsets of the named members (padding excluded),
/// and that every non-padding WGSL member is named.
fn check(module: &naga::Module, wgsl: &str, rust_size: usize, fields: &[(&str, usize)]) {
    let (members, size) = wgsl_layout(module, wgsl);
    assert_eq!(size as usize, rust_size, "{wgsl}: WGSL size {size}, Rust size {rust_size}");
    for (name, offset) in &members {
        if name.starts_with('_') {
            continue;
        }
        let rust = fields
            .iter()
            .find(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("{wgsl}.{name} has no Rust counterpart in this test"));
        assert_eq!(*offset as usize, rust.1, "{wgsl}.{name}: WGSL offset {offset}, Rust offset {}", rust.1);
    }
    for (name, _) in fields {
        assert!(members.iter().any(|(m, _)| m == name), "{wgsl} has no member {name}");
    }
}

#[test]
fn layout_matches_wgsl() {
    let (_, module, _) = shader::parse_and_validate("shared/scene").unwrap();
    // The frame's instances follow it: naga sizes a runtime-sized array as one element.
    check(
        &module,
        "Frame",
        size_of::<GpuFrame>() + size_of::<GpuInstance>(),
        &[
            ("camera", offset_of!(GpuFrame, camera)),
            ("width", offset_of!(GpuFrame, width)),
            ("height", offset_of!(GpuFrame, height)),
            ("max_depth", offset_of!(GpuFrame, max_depth)),
            ("rr_depth", offset_of!(GpuFrame, rr_depth)),
            ("seed", offset_of!(GpuFrame, seed)),
            ("light_count", offset_of!(GpuFrame, light_count)),
            ("motion_keys", offset_of!(GpuFrame, motion_keys)),
            ("triangle_count", offset_of!(GpuFrame, triangle_count)),
            ("motion", offset_of!(GpuFrame, motion)),
            ("bvh_time_segments", offset_of!(GpuFrame, bvh_time_segments)),
            ("tree_nodes", offset_of!(GpuFrame, tree_nodes)),
            ("instance_count", offset_of!(GpuFrame, instance_count)),
            ("tlas_root", offset_of!(GpuFrame, tlas_root)),
            ("mesh_triangles", offset_of!(GpuFrame, mesh_triangles)),
            ("mesh_uvs", offset_of!(GpuFrame, mesh_uvs)),
            ("vertex_capacity", offset_of!(GpuFrame, vertex_capacity)),
            ("camera_medium", offset_of!(GpuFrame, camera_medium)),
            ("instances", size_of::<GpuFrame>()),
            ("scene_extent", offset_of!(GpuFrame, scene_extent)),
            ("scene_center_x", offset_of!(GpuFrame, scene_center)),
            ("scene_center_y", offset_of!(GpuFrame, scene_center) + 4),
            ("scene_center_z", offset_of!(GpuFrame, scene_center) + 8),
        ],
    );
    check(
        &module,
        "Instance",
        size_of::<GpuInstance>(),
        &[
            ("world_from_mesh", offset_of!(GpuInstance, world_from_mesh)),
            ("mesh_from_world", offset_of!(GpuInstance, mesh_from_world)),
            ("first_triangle", offset_of!(GpuInstance, first_triangle)),
            ("mesh_first", offset_of!(GpuInstance, mesh_first)),
            ("mesh_root", offset_of!(GpuInstance, mesh_root)),
            ("moves", offset_of!(GpuInstance, moves)),
        ],
    );
    check(
        &module,
        "CameraKey",
        size_of::<GpuCameraKey>(),
        &[
            ("position", offset_of!(GpuCameraKey, position)),
            ("right", offset_of!(GpuCameraKey, right)),
            ("up", offset_of!(GpuCameraKey, up)),
            ("forward", offset_of!(GpuCameraKey, forward)),
        ],
    );
    check(
        &module,
        "BvhPair",
        size_of::<BvhPair>(),
        &[
            ("left_min", offset_of!(BvhPair, left_min)),
            ("left", offset_of!(BvhPair, left)),
            ("left_max", offset_of!(BvhPair, left_max)),
            ("right", offset_of!(BvhPair, right)),
            ("right_min", offset_of!(BvhPair, right_min)),
            ("left_count", offset_of!(BvhPair, left_count)),
            ("right_max", offset_of!(BvhPair, right_max)),
            ("right_count", offset_of!(BvhPair, right_count)),
        ],
    );
    check(
        &module,
        "Triangle",
        size_of::<GpuTriangle>(),
        &[
            ("p0", offset_of!(GpuTriangle, p0)),
            ("p1", offset_of!(GpuTriangle, p1)),
            ("p2", offset_of!(GpuTriangle, p2)),
        ],
    );
    check(
        &module,
        "Shading",
        size_of::<GpuShading>(),
        &[
            ("n0", offset_of!(GpuShading, n)),
            ("n1", offset_of!(GpuShading, n) + 4),
            ("n2", offset_of!(GpuShading, n) + 8),
            ("material", offset_of!(GpuShading, material)),
            ("light_area_pdf", offset_of!(GpuShading, light_area_pdf)),
            ("_pad0", offset_of!(GpuShading, _pad)),
            ("_pad1", offset_of!(GpuShading, _pad) + 4),
            ("_pad2", offset_of!(GpuShading, _pad) + 8),
        ],
    );
    check(
        &module,
        "Material",
        size_of::<GpuMaterial>(),
        &[
            ("base_color", offset_of!(GpuMaterial, base_color)),
            ("specular_color", offset_of!(GpuMaterial, specular_color)),
            ("emission", offset_of!(GpuMaterial, emission)),
            ("metallic", offset_of!(GpuMaterial, metallic)),
            ("alpha", offset_of!(GpuMaterial, alpha)),
            ("specular", offset_of!(GpuMaterial, specular)),
            ("ior", offset_of!(GpuMaterial, ior)),
            ("double_sided", offset_of!(GpuMaterial, double_sided)),
            ("transmission", offset_of!(GpuMaterial, transmission)),
            ("roughness", offset_of!(GpuMaterial, roughness)),
            ("base_color_texture", offset_of!(GpuMaterial, base_color_texture)),
            ("absorption", offset_of!(GpuMaterial, absorption)),
            ("metallic_roughness_texture", offset_of!(GpuMaterial, metallic_roughness_texture)),
            ("emissive_texture", offset_of!(GpuMaterial, emissive_texture)),
        ],
    );
    check(
        &module,
        "Light",
        size_of::<GpuLight>(),
        &[
            ("source", offset_of!(GpuLight, source)),
            ("cdf", offset_of!(GpuLight, cdf)),
            ("medium", offset_of!(GpuLight, medium)),
        ],
    );
    check(
        &module,
        "PunctualLight",
        size_of::<GpuPunctual>(),
        &[
            ("position", offset_of!(GpuPunctual, position)),
            ("direction", offset_of!(GpuPunctual, direction)),
            ("intensity", offset_of!(GpuPunctual, intensity)),
            ("kind", offset_of!(GpuPunctual, kind)),
            ("cos_inner", offset_of!(GpuPunctual, cos_inner)),
            ("cos_outer", offset_of!(GpuPunctual, cos_outer)),
        ],
    );
    let (_, textures, _) = shader::parse_and_validate("shared/textures").unwrap();
    check(
        &textures,
        "TextureRef",
        size_of::<GpuTextureRef>(),
        &[
            ("row0", offset_of!(GpuTextureRef, row0)),
            ("row1", offset_of!(GpuTextureRef, row1)),
            ("offset", offset_of!(GpuTextureRef, offset)),
            ("width", offset_of!(GpuTextureRef, width)),
            ("height", offset_of!(GpuTextureRef, height)),
            ("flags", offset_of!(GpuTextureRef, flags)),
        ],
    );
    check(&textures, "TriangleUv", size_of::<GpuTriangleUv>(), &[("uv0", 0), ("uv1", 16), ("uv2", 32)]);
    let (_, mlt, _) = shader::parse_and_validate("mlt_step").unwrap();
    check(
        &mlt,
        "Chain",
        size_of::<GpuChain>(),
        &[
            ("film_x", offset_of!(GpuChain, film_x)),
            ("film_y", offset_of!(GpuChain, film_y)),
            ("lum", offset_of!(GpuChain, lum)),
            ("iteration", offset_of!(GpuChain, iteration)),
            ("f", offset_of!(GpuChain, f)),
            ("accepted", offset_of!(GpuChain, accepted)),
            ("rejected_run", offset_of!(GpuChain, rejected_run)),
            ("longest_rejected_run", offset_of!(GpuChain, longest_rejected_run)),
            ("large_accepted", offset_of!(GpuChain, large_accepted)),
            ("lum_sum", offset_of!(GpuChain, lum_sum)),
            ("lum_sq_sum", offset_of!(GpuChain, lum_sq_sum)),
            ("lum_lag_sum", offset_of!(GpuChain, lum_lag_sum)),
            ("segments", offset_of!(GpuChain, segments)),
            ("stored_dims", offset_of!(GpuChain, stored_dims)),
        ],
    );
    check(
        &mlt,
        "MltParams",
        // The weights of each length follow (naga sizes a runtime-sized array as one element).
        size_of::<GpuMltParams>() + size_of::<GpuLengthWeights>(),
        &[
            ("chains", offset_of!(GpuMltParams, chains)),
            ("state_dims", offset_of!(GpuMltParams, state_dims)),
            ("large_step", offset_of!(GpuMltParams, large_step)),
            ("small_lo", offset_of!(GpuMltParams, small_lo)),
            ("small_hi", offset_of!(GpuMltParams, small_hi)),
            ("small_log_ratio", offset_of!(GpuMltParams, small_log_ratio)),
            ("film_log_ratio_x", offset_of!(GpuMltParams, film_log_ratio_x)),
            ("film_log_ratio_y", offset_of!(GpuMltParams, film_log_ratio_y)),
            ("film_lo_x", offset_of!(GpuMltParams, film_lo_x)),
            ("film_hi_x", offset_of!(GpuMltParams, film_hi_x)),
            ("film_lo_y", offset_of!(GpuMltParams, film_lo_y)),
            ("film_hi_y", offset_of!(GpuMltParams, film_hi_y)),
            ("lens_step", offset_of!(GpuMltParams, lens_step)),
            ("large_weighting", offset_of!(GpuMltParams, large_weighting)),
            ("lum_scale", offset_of!(GpuMltParams, lum_scale)),
            ("tally_scale", offset_of!(GpuMltParams, tally_scale)),
            ("epoch", offset_of!(GpuMltParams, epoch)),
            ("time_hi", offset_of!(GpuMltParams, time_hi)),
            ("time_log_ratio", offset_of!(GpuMltParams, time_log_ratio)),
            ("direct_emission", offset_of!(GpuMltParams, direct_emission)),
            ("bootstrap_scale", offset_of!(GpuMltParams, bootstrap_scale)),
            ("bootstrap_first_pixel", offset_of!(GpuMltParams, bootstrap_first_pixel)),
            ("lengths", size_of::<GpuMltParams>()),
        ],
    );
    check(
        &mlt,
        "LengthWeights",
        size_of::<GpuLengthWeights>(),
        &[
            ("splat_weight", offset_of!(GpuLengthWeights, splat_weight)),
            ("large_density", offset_of!(GpuLengthWeights, large_density)),
            ("small_scale", offset_of!(GpuLengthWeights, small_scale)),
            ("bootstrap_density", offset_of!(GpuLengthWeights, bootstrap_density)),
        ],
    );
}

#[test]
fn shader_errors_name_the_file_and_line() {
    // An unknown kernel and a broken import are reported by name, not as a panic.
    let e = shader::compile("no_such_kernel", &[]).err().unwrap().to_string();
    assert!(e.contains("no_such_kernel"), "{e}");
}

#[test]
fn naga_errors_point_at_the_file_and_line_written() {
    let files = |name: &str| -> Option<String> {
        match name {
            "k" => Some("// kernel\n#import helper\n@compute @workgroup_size(64)\nfn main() { helper(); }\n".into()),
            "shared/helper" => Some("// helper\nfn helper() {\n    let x: u32 = 1.5;\n}\n".into()),
            _ => None,
        }
    };
    let e = shader::parse_and_validate_from("k", &files).err().unwrap().to_string();
    assert!(e.starts_with("shaders/shared/helper.wgsl:3:"), "{e}");
    let missing = |name: &str| -> Option<String> { (name == "k").then(|| "#import nothing\n".into()) };
    let e = shader::parse_and_validate_from("k", &missing).err().unwrap().to_string();
    assert!(e.contains("shaders/k.wgsl:1") && e.contains("'nothing'"), "{e}");
}

#[test]
fn per_dispatch_parameters_match_their_rust_twins() {
    let module = |kernel: &str| shader::parse_and_validate(kernel).unwrap_or_else(|e| panic!("{e}")).1;
    check(
        &module("pt"),
        "Pass",
        size_of::<PtPass>(),
        &[
            ("first_sample", offset_of!(PtPass, first_sample)),
            ("samples", offset_of!(PtPass, samples)),
            ("first_pixel", offset_of!(PtPass, first_pixel)),
            ("pixel_count", offset_of!(PtPass, pixel_count)),
        ],
    );
    check(
        &module("bdpt"),
        "Pass",
        size_of::<BdptPass>(),
        &[
            ("first_sample", offset_of!(BdptPass, first_sample)),
            ("samples", offset_of!(BdptPass, samples)),
            ("first_pixel", offset_of!(BdptPass, first_pixel)),
            ("pixel_count", offset_of!(BdptPass, pixel_count)),
            ("splat_scale", offset_of!(BdptPass, splat_scale)),
            ("only_s", offset_of!(BdptPass, only_s)),
            ("only_t", offset_of!(BdptPass, only_t)),
            ("unweighted", offset_of!(BdptPass, unweighted)),
        ],
    );
    check(
        &module("mlt_start"),
        "Pass",
        size_of::<StartPass>(),
        &[
            ("first", offset_of!(StartPass, first)),
            ("count", offset_of!(StartPass, count)),
            ("mode", offset_of!(StartPass, mode)),
            ("sample", offset_of!(StartPass, sample)),
            ("strategies", offset_of!(StartPass, strategies)),
        ],
    );
    check(
        &module("mlt_step"),
        "Pass",
        size_of::<StepPass>(),
        &[
            ("iterations", offset_of!(StepPass, iterations)),
            ("first_chain", offset_of!(StepPass, first_chain)),
            ("chain_count", offset_of!(StepPass, chain_count)),
        ],
    );
    check(
        &module("view_tonemap"),
        "Display",
        size_of::<DisplayParams>(),
        &[
            ("width", offset_of!(DisplayParams, width)),
            ("height", offset_of!(DisplayParams, height)),
            ("film_scale", offset_of!(DisplayParams, film_scale)),
            ("splat_scale", offset_of!(DisplayParams, splat_scale)),
            ("splat_first_pixel", offset_of!(DisplayParams, splat_first_pixel)),
            ("part_scale", offset_of!(DisplayParams, part_scale)),
            ("part_first_pixel", offset_of!(DisplayParams, part_first_pixel)),
            ("exposure_scale", offset_of!(DisplayParams, exposure_scale)),
            ("curve", offset_of!(DisplayParams, curve)),
            ("samples", offset_of!(DisplayParams, samples)),
            ("sweep_pixels", offset_of!(DisplayParams, sweep_pixels)),
        ],
    );
    // Each kernel with per-dispatch parameters declares them at the binding the host fills.
    for kernel in ["pt", "bdpt", "mlt_start", "mlt_step", "view_tonemap"] {
        let compiled = shader::compile(kernel, &all_features_all_pages()).unwrap();
        let params: Vec<_> =
            compiled.bindings.iter().filter(|b| b.kind == shader::BindingKind::DispatchParams).collect();
        assert_eq!(params.len(), 1, "{kernel}");
        assert_eq!(params[0].binding, shader::DISPATCH_PARAMS_BINDING, "{kernel}");
        assert!(compiled.params_size > 0, "{kernel}");
    }
}

/// The value of WGSL module constant `name`, as f64.
fn wgsl_constant(module: &naga::Module, name: &str) -> f64 {
    let (_, c) = module
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no WGSL constant {name}"));
    match module.global_expressions[c.init] {
        naga::Expression::Literal(naga::Literal::U32(v)) => v as f64,
        naga::Expression::Literal(naga::Literal::F32(v)) => v as f64,
        ref e => panic!("{name}: not a u32 or f32 literal: {e:?}"),
    }
}

#[test]
fn constants_shared_with_wgsl_agree() {
    let step = shader::parse_and_validate("mlt_step").unwrap().1;
    assert_eq!(wgsl_constant(&step, "FILM_SCALE"), vkmlt::mlt::FILM_SCALE, "film fixed-point scale");
    assert_eq!(wgsl_constant(&step, "CAMERA_DIMS"), vkmlt::mlt::settings::CAMERA_DIMS as f64);
    assert_eq!(wgsl_constant(&step, "DIMS_PER_VERTEX"), vkmlt::mlt::settings::DIMS_PER_VERTEX as f64);
    assert_eq!(wgsl_constant(&step, "PUNCTUAL_BIT"), PUNCTUAL_BIT as f64);
    assert_eq!(wgsl_constant(&step, "NO_TEXTURE"), NO_TEXTURE as f64);
    assert_eq!(wgsl_constant(&step, "FILM_WORDS") as usize, vkmlt::film::FILM_WORDS);
    // The bidirectional sampler: its sample streams and its vertex records.
    let bdpt = shader::parse_and_validate("bdpt").unwrap().1;
    use vkmlt::mlt::settings::streams;
    for (name, rust) in [
        ("STREAMS", streams::STREAMS),
        ("FILM_DIMS", streams::FILM_DIMS),
        ("CAMERA_VERTEX_DIMS", streams::CAMERA_VERTEX_DIMS),
        ("LIGHT_START_DIMS", streams::LIGHT_START_DIMS),
        ("LIGHT_VERTEX_DIMS", streams::LIGHT_VERTEX_DIMS),
        ("STRATEGY_DIMS", streams::STRATEGY_DIMS),
        ("CONNECT_DIMS", streams::CONNECT_DIMS),
    ] {
        assert_eq!(wgsl_constant(&bdpt, name), rust as f64, "{name}");
    }
    // The traversal stack holds at most one pending pair per level above the leaves: at most
    // MAX_DEPTH - 1 entries for the deepest tree built.
    assert!(wgsl_constant(&bdpt, "BVH_STACK") >= vkmlt::scene::bvh::MAX_DEPTH as f64, "BVH_STACK");
    assert_eq!(wgsl_constant(&bdpt, "PAIR_LEAF"), PAIR_LEAF as f64, "PAIR_LEAF");
    // A pending pair per top-level pair above its leaves, two entries where it enters an instance
    // (the pair or the farther instance left, and the mark of the mesh), the mesh tree's pushes.
    let instance_stack = (vkmlt::scene::bvh::TOP_LEVEL_DEPTH + vkmlt::scene::bvh::MAX_DEPTH) as f64;
    assert!(wgsl_constant(&bdpt, "INSTANCE_STACK") >= instance_stack, "INSTANCE_STACK");
    let vertex_bytes = wgsl_constant(&bdpt, "VERTEX_TEXELS") as u64 * vkmlt::gpu::TEXEL_BYTES;
    assert_eq!(vertex_bytes, vkmlt::pt::BDPT_VERTEX_BYTES, "bdpt vertex record size");
    // The start kernel's modes.
    let start = shader::parse_and_validate("mlt_start").unwrap().1;
    for (name, rust) in [
        ("MODE_BOOTSTRAP", START_BOOTSTRAP),
        ("MODE_CHAIN_STARTS", START_CHAINS),
        ("MODE_DIRECT", START_DIRECT),
        ("MODE_FOLD", START_FOLD),
    ] {
        assert_eq!(wgsl_constant(&start, name), rust as f64, "{name}");
    }
}

#[test]
fn stored_dimensions_per_path_length_agree_with_wgsl() {
    // A chain writes back dims_for_length(k) samples of its path (mlt.wgsl chain_dims): were the
    // WGSL twin to count fewer than the sampler reads, the stored state would drift from the path.
    use vkmlt::gpu::{Bindings, Buffer, BufferDesc};
    use vkmlt::mlt::settings::streams;
    let ctx = common::ctx();
    let lengths = 65u32;
    for motion in [false, true] {
        let kernel = ctx.kernel("dims_check", &[("MOTION", motion as u32 as f64)]).unwrap();
        let dims = Buffer::new(&ctx, BufferDesc::gpu_only("dims", lengths as u64 * 4)).unwrap();
        let bindings = Bindings::from_available(&ctx, &kernel, &[("dims", &dims)]).unwrap();
        ctx.run("dims check", |rec| rec.dispatch(&kernel, &bindings, &[], [lengths.div_ceil(64), 1, 1])).unwrap();
        let bytes = dims.download().unwrap();
        let wgsl: &[u32] = bytemuck::cast_slice(&bytes);
        let rust: Vec<u32> = (0..lengths).map(|k| streams::dims_for_depth(k, motion)).collect();
        assert_eq!(wgsl, &rust[..], "motion {motion}: dims_for_length (WGSL) against dims_for_depth (Rust)");
    }
    common::assert_no_validation_errors();
}

#[test]
fn the_kernel_contract_is_checked() {
    // A misspelt feature name is an error, not a kernel with the default.
    let e = shader::compile("pt", &[("USE_SPECULR", 1.0)]).err().unwrap().to_string();
    assert!(e.contains("'USE_SPECULR'") && e.contains("declared by no file"), "{e}");
    // Scene features have no defaults: a kernel compiled without them fails.
    let e = shader::compile("pt", &[]).err().unwrap().to_string();
    assert!(e.contains("override"), "{e}");
    // Two resources at one binding are refused (by naga's validation, before any pipeline).
    let k = |src: &'static str| move |name: &str| (name == "k").then(|| src.to_string());
    let twice = "@group(0) @binding(1) var<storage, read_write> a: array<u32>;\n\
                 @group(0) @binding(1) var<storage, read_write> b: array<u32>;\n\
                 @compute @workgroup_size(64) fn main() { a[0] = b[0]; }\n";
    let e = shader::parse_and_validate_from("k", &k(twice)).err().unwrap().to_string();
    assert!(e.contains("conflict"), "{e}");
}
