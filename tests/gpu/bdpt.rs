//! The bidirectional sampler: against the path tracer (image mean and blocks of pixels), each
//! strategy alone, light tracing against closed forms, numerical stability.

use crate::common::gltf_writer::{uv_sphere, GltfWriter, MaterialDesc};
use crate::common::{self, PtRender};
use vkmlt::film::Image;
use vkmlt::pt::StrategyFilter;

/// Means over blocks of `side` x `side` pixels of a - b, each with its standard error (from the
/// per-pixel differences inside the block); the worst |mean| / error.
fn worst_block_deviation(a: &Image, b: &Image, side: u32) -> (f64, (u32, u32), f64, f64) {
    let mut worst = (0.0, (0, 0), 0.0, 0.0);
    for by in 0..a.height.div_ceil(side) {
        for bx in 0..a.width.div_ceil(side) {
            let mut diffs = Vec::new();
            for y in by * side..((by + 1) * side).min(a.height) {
                for x in bx * side..((bx + 1) * side).min(a.width) {
                    let i = (y * a.width + x) as usize;
                    diffs.push(vkmlt::film::luminance(a.pixels[i]) - vkmlt::film::luminance(b.pixels[i]));
                }
            }
            let (mean, err) = common::mean_and_error(diffs.into_iter());
            let z = if err > 0.0 {
                mean.abs() / err
            } else if mean == 0.0 {
                0.0
            } else {
                f64::INFINITY
            };
            if z > worst.0 {
                worst = (z, (bx, by), mean, err);
            }
        }
    }
    worst
}

fn scene(name: &str) -> vkmlt::scene::Scene {
    common::load(&common::repo_path(name))
}

/// bdpt against pt: the image means and every block of 8 x 8 pixels within 5 standard errors.
fn assert_agrees(s: &vkmlt::scene::Scene, what: &str, pt_spp: u32, bdpt_spp: u32) {
    let (pt, ps) = PtRender { width: 24, height: 24, spp: pt_spp, per_pass: 64, ..Default::default() }.run(s);
    let (bd, bs) = PtRender { width: 24, height: 24, spp: bdpt_spp, per_pass: 64, ..PtRender::bdpt() }.run(s);
    assert_eq!((ps.guarded, bs.guarded), (0, 0), "{what}: guarded samples");
    assert!(bd.is_finite(), "{what}");
    let whole = worst_block_deviation(&pt, &bd, 24);
    assert!(whole.0 < 5.0, "{what}: image means differ: {whole:?}");
    let block = worst_block_deviation(&pt, &bd, 8);
    assert!(block.0 < 5.0, "{what}: block (x, y) = {:?} differs by {} +- {}", block.1, block.2, block.3);
    assert!(pt.mean_luminance() > 0.0, "{what}: a lit image");
}

#[test]
fn bdpt_agrees_with_pt_on_every_scene() {
    for name in ["cornell-box", "caustic-sphere", "glass-light", "torus-glass-cube", "door-ajar"] {
        assert_agrees(&scene(&format!("scenes/{name}.gltf")), name, 512, 64);
    }
    // spot-caustic's caustic (a point light seen through smooth glass) is beyond the path
    // tracer: no BSDF sample hits a point light and no light sample passes smooth glass. With
    // its glass made opaque and rough (a near-mirror reflection of a point light is as rare for
    // pt) both must agree; the caustic is checked by light tracing's closed forms (analytic.rs)
    // and the furnaces.
    let opaque = common::edited_scene("scenes/spot-caustic.gltf", "opaque-spot", |json| {
        for m in json["materials"].as_array_mut().unwrap() {
            if let Some(ext) = m.get_mut("extensions").and_then(|e| e.as_object_mut()) {
                if ext.remove("KHR_materials_transmission").is_some() {
                    m["pbrMetallicRoughness"]["roughnessFactor"] = serde_json::json!(0.5);
                }
            }
        }
    });
    assert_agrees(&opaque, "spot-caustic with opaque glass", 512, 64);

    // An emitter that also refracts: caustic-sphere's glass sphere glows. The s = 0 strategy
    // ends on a vertex whose own subpath left it by a delta lobe, so its density is restated
    // per unit area for the weight (connect's pt_fwd). Without the restatement the weights of
    // such paths do not sum to one, but at this sample count the blocks do not show it (this
    // passed without it too): it checks that the path is finite and agrees.
    let glowing = common::edited_scene("scenes/caustic-sphere.gltf", "glowing-glass", |json| {
        let materials = json["materials"].as_array_mut().unwrap();
        let glass = materials.iter_mut().find(|m| m["name"] == "glass").unwrap();
        glass["emissiveFactor"] = serde_json::json!([1.0, 0.5, 0.2]);
        glass["extensions"]["KHR_materials_emissive_strength"] = serde_json::json!({ "emissiveStrength": 2.0 });
    });
    assert_agrees(&glowing, "caustic-sphere with a glowing glass sphere", 512, 64);
}

#[test]
fn bdpt_images_do_not_depend_on_the_passes() {
    let s = scene("scenes/caustic-sphere.gltf");
    let r = PtRender { spp: 6, per_pass: 6, ..PtRender::bdpt() };
    let (a, _) = r.run(&s);
    let (b, _) = PtRender { per_pass: 4, ..r }.run(&s);
    assert!(a.pixels == b.pixels, "same seed, same samples: the light splats and sums must be identical");
    let (c, _) = PtRender { seed: 1, ..r }.run(&s);
    assert!(a.pixels != c.pixels);
}

/// The length-`k` part of pt's image: pt(k) - pt(k - 1) with one seed and no Russian roulette
/// (both use the same numbers for the first k - 1 segments, so they differ by exactly that part).
fn pt_length(s: &vkmlt::scene::Scene, r: PtRender, k: u32) -> Image {
    let (long, _) = PtRender { max_depth: k, rr_depth: 0, ..r }.run(s);
    let (short, _) = PtRender { max_depth: k - 1, rr_depth: 0, ..r }.run(s);
    let pixels = long.pixels.iter().zip(&short.pixels).map(|(a, b)| [0, 1, 2].map(|c| a[c] - b[c])).collect();
    Image { pixels, ..long }
}

/// The MIS-weighted strategies of length k, summed.
fn bdpt_weighted_length(s: &vkmlt::scene::Scene, r: PtRender, k: u32) -> Image {
    let parts: Vec<Image> = (0..=k).map(|st| bdpt_strategy(s, r, k, Some((st, k + 1 - st)), true)).collect();
    let mut sum = parts[0].clone();
    for p in &parts[1..] {
        for (a, b) in sum.pixels.iter_mut().zip(&p.pixels) {
            *a = [0, 1, 2].map(|c| a[c] + b[c]);
        }
    }
    sum
}

fn bdpt_strategy(s: &vkmlt::scene::Scene, r: PtRender, k: u32, strategy: Option<(u32, u32)>, weighted: bool) -> Image {
    let strategies =
        StrategyFilter { only_s: strategy.map(|st| st.0), only_t: strategy.map(|st| st.1), unweighted: !weighted };
    let sampler = vkmlt::pt::PixelSampler::Bidirectional;
    PtRender { max_depth: k, rr_depth: 0, strategies, sampler, ..r }.run(s).0
}

#[test]
fn each_strategy_alone_is_unbiased_and_the_weighted_ones_sum_to_the_length() {
    // Length 3 on the Cornell box: (s, t) = (0, 4), (1, 3), (2, 2), (3, 1), each alone without
    // weights, equals the path tracer's length-3 image (pbrt's "visualize strategies" check).
    let cornell = scene("scenes/cornell-box.gltf");
    let r = PtRender { width: 16, height: 16, spp: 256, per_pass: 64, ..Default::default() };
    let k = 3;
    let reference = pt_length(&cornell, PtRender { spp: 1024, ..r }, k);
    for s in 0..=k {
        let t = k + 1 - s;
        let img = bdpt_strategy(&cornell, PtRender { spp: 256, ..r }, k, Some((s, t)), false);
        let w = worst_block_deviation(&reference, &img, 8);
        assert!(w.0 < 5.0, "Cornell box, strategy ({s}, {t}) alone: {w:?}");
    }
    let weighted = bdpt_weighted_length(&cornell, PtRender { spp: 256, ..r }, k);
    let w = worst_block_deviation(&reference, &weighted, 8);
    assert!(w.0 < 5.0, "Cornell box, the weighted strategies of length {k}: {w:?}");

    // Length 4 on caustic-sphere, where the caustic (camera, floor, glass, glass, light) has
    // only the strategies s = 0 and t = 1: s = 0 alone makes every path; with weights, all
    // strategies of the length sum to the path tracer's.
    let sphere = scene("scenes/caustic-sphere.gltf");
    let k = 4;
    let reference = pt_length(&sphere, PtRender { spp: 1024, ..r }, k);
    let alone = bdpt_strategy(&sphere, PtRender { spp: 1024, ..r }, k, Some((0, k + 1)), false);
    let w = worst_block_deviation(&reference, &alone, 8);
    assert!(w.0 < 5.0, "caustic-sphere, s = 0 alone: {w:?}");
    let weighted = bdpt_weighted_length(&sphere, PtRender { spp: 256, ..r }, k);
    let w = worst_block_deviation(&reference, &weighted, 8);
    assert!(w.0 < 5.0, "caustic-sphere, the weighted strategies of length {k}: {w:?}");
    assert!(reference.mean_luminance() > 0.0 && weighted.mean_luminance() > 0.0);
}

/// A light standing on the floor: connections near the contact line have distances toward 0
/// (their geometry terms without bound), and no sample may turn into a NaN or an infinity.
#[test]
fn a_light_touching_a_surface_stays_finite() {
    let mut g = GltfWriter::default();
    let floor = g.material(&MaterialDesc::diffuse("floor", [0.7; 3]));
    let light = g.material(&MaterialDesc::diffuse("light", [0.5; 3]).emitting([5.0; 3]));
    let big = 5.0;
    let floor_mesh = g.quads(&[[[-big, 0.0, -big], [-big, 0.0, big], [big, 0.0, big], [big, 0.0, -big]]], Some(floor));
    // Standing on the floor along x, facing +z (toward the camera).
    let light_mesh = g.quads(&[[[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, 0.5, 0.0], [-0.5, 0.5, 0.0]]], Some(light));
    g.mesh_node(floor_mesh);
    g.mesh_node(light_mesh);
    g.camera("contact", [0.0, 0.4, 1.2], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.8, Some(1.0));
    let s = common::write_and_load(&g, "touching-light");
    assert_agrees(&s, "a light standing on the floor", 256, 32);
}

/// A coarse, smooth-shaded sphere of rough glass against a light behind it: at its rim the light
/// is often above a facet's plane but below the shading normal's hemisphere. Light sampling took
/// such a direction as a reflection and evaluated the BSDF's refraction there, times a negative
/// cosine: 9-10 in 65536 path-traced samples were negative and dropped (as 1 in 5 million
/// were on a finely tessellated sphere). BSDF sampling keeps a direction only where both normals
/// agree on its side, and light sampling now does the same.
#[test]
fn light_sampling_below_the_shading_normal_gives_no_negative_radiance() {
    let mut g = GltfWriter::default();
    let mut glass = MaterialDesc::diffuse("rough glass", [1.0; 3]);
    glass.specular = None;
    let m = g.material(&glass);
    g.materials[m]["extensions"] = serde_json::json!({
        "KHR_materials_transmission": {"transmissionFactor": 1.0},
        "KHR_materials_ior": {"ior": 1.5},
    });
    g.use_extension("KHR_materials_transmission");
    g.use_extension("KHR_materials_ior");
    // Four rings of six facets: shading normals up to about 30 degrees off the facets'.
    let (positions, indices) = uv_sphere(4, 6, [0.0; 3], 0.5);
    let normals: Vec<[f32; 3]> = positions.iter().map(|p| p.map(|c| c / 0.5)).collect();
    let sphere = g.mesh(&positions, &indices, Some(&normals), Some(m));
    let light = g.material(&MaterialDesc::diffuse("light", [0.0; 3]).emitting([5.0; 3]));
    let light_mesh =
        g.quads(&[[[-1.5, -1.5, -1.5], [1.5, -1.5, -1.5], [1.5, 1.5, -1.5], [-1.5, 1.5, -1.5]]], Some(light));
    g.mesh_node(sphere);
    g.mesh_node(light_mesh);
    g.camera("front", [0.0, 0.0, 2.0], [0.0; 3], [0.0, 1.0, 0.0], 0.6, Some(1.0));
    let s = common::write_and_load(&g, "rough-glass-rim");
    // No guarded sample in 295k path-traced ones (35 were before), and bdpt agrees.
    assert_agrees(&s, "rough glass rim against a light behind it", 512, 64);
}

/// A material of base color `base` and `roughness` without a specular layer, with the glTF
/// material `extensions` (transmission, IOR) it names.
fn glass_material(g: &mut GltfWriter, name: &str, base: f32, roughness: f32, extensions: serde_json::Value) -> usize {
    let mut desc = MaterialDesc::diffuse(name, [base; 3]);
    desc.roughness = roughness;
    desc.specular = None;
    let m = g.material(&desc);
    for ext in extensions.as_object().unwrap().keys() {
        g.use_extension(ext);
    }
    g.materials[m]["extensions"] = extensions;
    m
}

/// A finely tessellated, smooth-shaded sphere of material `m`.
fn smooth_sphere(g: &mut GltfWriter, center: [f32; 3], radius: f32, m: usize) -> usize {
    let (positions, indices) = uv_sphere(24, 48, center, radius);
    let normals: Vec<[f32; 3]> = positions.iter().map(|p| [0, 1, 2].map(|c| (p[c] - center[c]) / radius)).collect();
    g.mesh(&positions, &indices, Some(&normals), Some(m))
}

/// A sphere of material `m` (made in `g`) on a diffuse floor under a square light, seen from above.
fn sphere_on_a_lit_floor(mut g: GltfWriter, m: usize, tag: &str) -> vkmlt::scene::Scene {
    let sphere = smooth_sphere(&mut g, [0.0, 0.5, 0.0], 0.5, m);
    on_a_lit_floor(g, &[sphere], tag)
}

/// The meshes made in `g` on a diffuse floor under a square light, seen from above.
fn on_a_lit_floor(mut g: GltfWriter, meshes: &[usize], tag: &str) -> vkmlt::scene::Scene {
    let floor = g.material(&MaterialDesc::diffuse("floor", [0.7; 3]));
    let light = g.material(&MaterialDesc::diffuse("light", [0.0; 3]).emitting([4.0; 3]));
    let big = 3.0;
    let floor_mesh = g.quads(&[[[-big, 0.0, -big], [-big, 0.0, big], [big, 0.0, big], [big, 0.0, -big]]], Some(floor));
    let light_mesh = g.quads(&[[[-0.5, 2.0, -0.5], [0.5, 2.0, -0.5], [0.5, 2.0, 0.5], [-0.5, 2.0, 0.5]]], Some(light));
    g.mesh_node(floor_mesh);
    for &m in meshes {
        g.mesh_node(m);
    }
    g.mesh_node(light_mesh);
    g.camera("above", [0.0, 1.2, 2.0], [0.0, 0.4, 0.0], [0.0, 1.0, 0.0], 0.9, Some(1.0));
    common::write_and_load(&g, tag)
}

/// Rough glass of IOR 1 passes light straight on through every microfacet: one direction, of
/// infinite density in Walter's refraction (its Jacobian divides by zero). The path tracer and
/// bdpt's MIS weights read that density differently: bdpt's image of a floor under such a sphere
/// was 1% darker than pt's (here 7 standard errors of the image mean). That refraction is now a
/// delta lobe, as smooth glass's is.
#[test]
fn rough_glass_of_ior_1_refracts_as_a_delta_lobe_in_both_samplers() {
    let mut g = GltfWriter::default();
    let extensions = serde_json::json!({
        "KHR_materials_transmission": {"transmissionFactor": 1.0},
        "KHR_materials_ior": {"ior": 1.0},
    });
    let m = glass_material(&mut g, "rough glass of ior 1", 1.0, 0.5, extensions);
    let s = sphere_on_a_lit_floor(g, m, "rough-glass-ior-1");
    assert_agrees(&s, "rough glass of ior 1 on a floor", 1024, 128);
}

/// Glass of transmission 0.3 over a diffuse base: a vertex where the subpath went on through the
/// smooth glass lobe still has the diffuse lobe, which connections (light sampling among them)
/// evaluate. Connections skipped every vertex whose own subpath went on by a delta lobe, so bdpt
/// lost the light sampling of 30% of the sphere's vertices: 7-9% dark on it, 1.2% in the image.
#[test]
fn a_vertex_that_went_on_by_a_delta_lobe_is_still_connected_by_its_other_lobes() {
    let mut g = GltfWriter::default();
    let extensions = serde_json::json!({"KHR_materials_transmission": {"transmissionFactor": 0.3}});
    let m = glass_material(&mut g, "glass of transmission 0.3", 0.9, 0.0, extensions);
    let s = sphere_on_a_lit_floor(g, m, "partial-transmission");
    assert_agrees(&s, "glass of transmission 0.3 on a floor", 512, 64);
}

/// Rough glass of transmission 0.8 over a diffuse base: a reflected direction can come from the
/// rough glass's reflection or from the base's lobes. Sampling weighted it by the chosen lobe's own
/// value and density, unbiased alone, but the MIS weights read the density of all lobes: bdpt's
/// floor by the sphere came out 2% darker than pt's (here the image means were 6.6 standard
/// errors apart). Sampling now weights by the whole BSDF over the density of all its lobes.
#[test]
fn a_rough_glass_and_diffuse_mixture_samples_by_its_whole_density() {
    let mut g = GltfWriter::default();
    let walls = g.material(&MaterialDesc::diffuse("walls", [0.7; 3]));
    let extensions = serde_json::json!({
        "KHR_materials_transmission": {"transmissionFactor": 0.8},
        "KHR_materials_ior": {"ior": 1.33},
    });
    let m = glass_material(&mut g, "rough glass of transmission 0.8", 0.8, 0.6, extensions);
    let sphere = smooth_sphere(&mut g, [0.0, 0.35, 0.0], 0.35, m);
    let light = g.material(&MaterialDesc::diffuse("light", [0.0; 3]).emitting([8.0; 3]));
    // A closed room: the walls light the sphere from every side.
    let room = g.quads(&crate::common::gltf_writer::box_quads([-1.0, 0.0, -1.0], [1.0, 2.0, 1.0]), Some(walls));
    let light_mesh =
        g.quads(&[[[-0.3, 1.99, -0.3], [0.3, 1.99, -0.3], [0.3, 1.99, 0.3], [-0.3, 1.99, 0.3]]], Some(light));
    g.mesh_node(room);
    g.mesh_node(sphere);
    g.mesh_node(light_mesh);
    g.camera("floor", [0.0, 1.0, 0.95], [0.0, 0.2, 0.0], [0.0, 1.0, 0.0], 1.2, Some(1.0));
    let s = common::write_and_load(&g, "rough-partial-transmission");
    assert_agrees(&s, "rough glass of transmission 0.8 in a room", 2048, 256);
}

/// Glass with KHR_materials_volume around an emitter (rough glass, so light sampling reaches it
/// from inside) and around a diffuse sphere (smooth glass, lit from outside): every strategy
/// must attenuate a segment by the medium the path tracer tracks there (shaders/shared/media.wgsl).
/// bdpt attenuated only the segments that left a glass surface into its back (so neither the
/// emitter's light subpaths nor the segments inside the glass from the diffuse sphere), and the
/// path tracer's light sampling not at all: the image means differed by 7.5 standard errors.
#[test]
fn every_strategy_attenuates_a_segment_by_the_same_medium() {
    let mut g = GltfWriter::default();
    let volume = serde_json::json!({
        "KHR_materials_transmission": {"transmissionFactor": 1.0},
        "KHR_materials_ior": {"ior": 1.5},
        "KHR_materials_volume": {"thicknessFactor": 0.5, "attenuationDistance": 0.4, "attenuationColor": [0.9, 0.5, 0.2]},
    });
    let rough = glass_material(&mut g, "rough amber", 1.0, 0.4, volume.clone());
    let smooth = glass_material(&mut g, "smooth amber", 1.0, 0.0, volume);
    let inner = g.material(&MaterialDesc::diffuse("inside", [0.8; 3]));
    let glow = g.material(&MaterialDesc::diffuse("glow", [0.0; 3]).emitting([6.0; 3]));
    let meshes = [
        smooth_sphere(&mut g, [-0.5, 0.4, 0.0], 0.4, rough),
        smooth_sphere(&mut g, [-0.6, 0.45, 0.0], 0.08, glow),
        smooth_sphere(&mut g, [-0.35, 0.35, 0.05], 0.12, inner),
        smooth_sphere(&mut g, [0.5, 0.4, 0.0], 0.4, smooth),
        smooth_sphere(&mut g, [0.5, 0.4, 0.0], 0.2, inner),
    ];
    let s = on_a_lit_floor(g, &meshes, "volumes");
    assert_agrees(&s, "an emitter and a diffuse sphere inside absorbing glass", 1024, 128);
}

/// A clear-walled box (IOR 1, so the camera sees in) of an absorbing volume, holding diffuse
/// surfaces and a light: a double-sided area light seen from outside, or a point light seen
/// from inside.
fn lit_inside_a_volume(point_light_and_camera_inside: bool) -> vkmlt::scene::Scene {
    let mut g = GltfWriter::default();
    let extensions = serde_json::json!({
        "KHR_materials_transmission": {"transmissionFactor": 1.0},
        "KHR_materials_ior": {"ior": 1.0},
        "KHR_materials_volume": {"thicknessFactor": 1.0, "attenuationDistance": 0.7, "attenuationColor": [0.5, 0.5, 0.5]},
    });
    let volume = glass_material(&mut g, "clear-walled volume", 1.0, 0.0, extensions);
    let inside = g.material(&MaterialDesc::diffuse("inside", [0.8; 3]));
    let walls = g.quads(&crate::common::gltf_writer::box_quads([-0.8, 0.0, -0.8], [0.8, 1.2, 0.8]), Some(volume));
    let floor = [[-0.7, 0.05, -0.7], [-0.7, 0.05, 0.7], [0.7, 0.05, 0.7], [0.7, 0.05, -0.7]];
    let back = [[-0.7, 0.05, -0.7], [0.7, 0.05, -0.7], [0.7, 1.1, -0.7], [-0.7, 1.1, -0.7]];
    let surfaces = g.quads(&[floor, back], Some(inside));
    let sphere = smooth_sphere(&mut g, [0.2, 0.35, 0.1], 0.3, inside);
    for m in [walls, surfaces, sphere] {
        g.mesh_node(m);
    }
    let tag = if point_light_and_camera_inside { "point-light-in-a-volume" } else { "light-in-a-volume" };
    if !point_light_and_camera_inside {
        let mut glow = MaterialDesc::diffuse("glow", [0.0; 3]).emitting([20.0; 3]);
        glow.double_sided = true;
        let glow = g.material(&glow);
        let light =
            g.quads(&[[[-0.5, 0.9, -0.3], [-0.3, 0.9, -0.3], [-0.3, 0.9, -0.1], [-0.5, 0.9, -0.1]]], Some(glow));
        g.mesh_node(light);
        g.camera("box", [0.0, 1.6, 2.4], [0.0, 0.3, 0.0], [0.0, 1.0, 0.0], 0.8, Some(1.0));
        return common::write_and_load(&g, tag);
    }
    g.camera("inside", [0.0, 0.8, 0.7], [0.0, 0.3, -0.3], [0.0, 1.0, 0.0], 1.0, Some(1.0));
    g.node(serde_json::json!({"translation": [-0.4, 0.9, -0.2], "extensions": {"KHR_lights_punctual": {"light": 0}}}));
    g.use_extension("KHR_lights_punctual");
    let mut j = g.embedded_json();
    let point = serde_json::json!({"type": "point", "color": [1.0, 1.0, 1.0], "intensity": 3.0});
    j["extensions"] = serde_json::json!({"KHR_lights_punctual": {"lights": [point]}});
    let path = common::temp_dir(tag).join("scene.gltf");
    std::fs::write(&path, serde_json::to_string(&j).unwrap()).unwrap();
    common::load(&path)
}

/// Paths start in the medium their light or the camera is in (src/scene/media.rs). Light
/// subpaths started in none, so the segments from an area light inside a volume to the surfaces
/// inside went unattenuated (bdpt 2-4% too bright there; a block here by 6.2 standard errors);
/// a point light's vertex record, its kind sharing a word with its medium, read as no delta
/// light in the MIS weights (bdpt 0.4% dark; a block here by 5.9 standard errors).
#[test]
fn paths_start_in_the_medium_their_light_or_camera_is_in() {
    assert_agrees(&lit_inside_a_volume(false), "an area light and surfaces inside a volume", 4096, 512);
    assert_agrees(&lit_inside_a_volume(true), "a point light, surfaces and the camera inside a volume", 4096, 512);
}

/// An emitter whose emissive texture is black in half of it: a light subpath that starts on a
/// black texel carries nothing, but next-event estimation (s = 1), which samples the light
/// anew, must still run for that sample (it was skipped, and the floor read 0.050 against 0.097).
#[test]
fn an_emitter_with_black_texels_lights_bdpt_as_it_lights_pt() {
    use crate::common::gltf_writer::png_data_uri;
    let mut g = GltfWriter::default();
    let floor = g.material(&MaterialDesc::diffuse("floor", [0.7; 3]));
    let light = g.material(&MaterialDesc::diffuse("light", [0.0; 3]).emitting([4.0; 3]));
    let white_black = g.texture(
        serde_json::json!({"uri": png_data_uri(2, 1, &[255, 255, 255, 255, 0, 0, 0, 255])}),
        serde_json::json!({"magFilter": 9728, "minFilter": 9728}),
    );
    g.materials[light]["emissiveTexture"] = serde_json::json!({"index": white_black});
    let big = 3.0;
    let floor_mesh = g.quads(&[[[-big, 0.0, -big], [-big, 0.0, big], [big, 0.0, big], [big, 0.0, -big]]], Some(floor));
    // A 1 x 1 quad at height 1 facing down; u runs along x, so its -x half is white.
    let corners = [[-0.5, 1.0, -0.5], [0.5, 1.0, -0.5], [0.5, 1.0, 0.5], [-0.5, 1.0, 0.5]];
    let uv = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    let light_mesh = g.mesh_uv(&corners, &[0, 1, 2, 0, 2, 3], &uv, None, Some(light));
    g.mesh_node(floor_mesh);
    g.mesh_node(light_mesh);
    // Looking down at the floor from below the light's height: the light is out of view.
    g.camera("floor", [0.0, 0.8, 2.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.9, Some(1.0));
    let s = common::write_and_load(&g, "half-black-light");
    assert_agrees(&s, "an emitter with black texels", 256, 32);
}

/// One path of shaders/mis_check.wgsl: its strategies' MIS weights summed, the strategies that
/// could make it but gave no weight and those that cannot but gave one, and its length.
struct MisPath {
    sum: f32,
    missing: f32,
    extra: f32,
    length: u32,
    /// Camera vertices whose MIS tail, as the walk kept it, differs from the kernel's recount.
    walk_tails_wrong: f32,
}

/// Runs shaders/mis_check.wgsl over `invocations`; returns the paths they made.
fn mis_paths(name: &str, invocations: u32, max_depth: u32) -> Vec<MisPath> {
    use vkmlt::gpu::{Bindings, Buffer, BufferDesc};
    use vkmlt::scene_gpu::{self, FrameSettings, SceneBuffers};
    let scene = scene(name);
    let ctx = common::ctx();
    let buffers = SceneBuffers::upload(&ctx, &scene).unwrap();
    let fs = FrameSettings { width: 64, height: 64, max_depth, rr_depth: 3, seed: 9 };
    let frame = scene_gpu::gpu_frame(&scene, &buffers, &fs);
    let kernel = ctx.kernel("mis_check", &buffers.constants(&buffers.features)).unwrap();
    // Vertex records of 80 bytes, 2 (max_depth + 1) per invocation (shaders/shared/bdpt.wgsl).
    let vertex_bytes = invocations as u64 * 2 * (max_depth as u64 + 1) * 80;
    let vertices =
        vkmlt::gpu::DataImage::scratch(&ctx, "path_vertices", vertex_bytes / 16, buffers.data_layout()).unwrap();
    let frame = vkmlt::layout::GpuFrame { vertex_capacity: (vertices.texels() / 5) as u32, ..frame };
    let frame_buf = buffers.frame_buffer(&ctx, &frame).unwrap();
    let results = Buffer::new(&ctx, BufferDesc::gpu_only("results", invocations as u64 * 32)).unwrap();
    let mut named = buffers.bindings();
    named.extend([("frame", &frame_buf), ("results", &results)]);
    let mut images = buffers.images();
    images.push(("path_vertices", vertices.binding()));
    let bindings = Bindings::with_images(&ctx, &kernel, &named, &images).unwrap();
    let groups = vkmlt::gpu::groups_for(invocations, 64, ctx.info.max_workgroup_count[0]);
    ctx.run("mis check", |rec| rec.dispatch(&kernel, &bindings, &[], groups)).unwrap();
    common::assert_no_validation_errors();
    let bytes = results.download().unwrap();
    let values: &[[f32; 8]] = bytemuck::cast_slice(&bytes);
    values[..invocations as usize]
        .iter()
        .filter(|r| r[2] > 0.0)
        .map(|r| MisPath { sum: r[0], missing: r[1], extra: r[3], length: r[2] as u32, walk_tails_wrong: r[4] })
        .collect()
}

#[test]
fn mis_weights_of_each_path_sum_to_one() {
    // Diffuse walls; smooth glass (delta lobes); a spot light (a delta in position) through glass.
    for name in ["scenes/cornell-box.gltf", "scenes/caustic-sphere.gltf", "scenes/spot-caustic.gltf"] {
        let paths = mis_paths(name, 16384, 8);
        let lengths: std::collections::BTreeSet<u32> = paths.iter().map(|p| p.length).collect();
        assert!(paths.len() >= 500 && lengths.len() >= 4, "{name}: {} paths of lengths {lengths:?}", paths.len());
        // A strategy that cannot make the path (a connection at a delta lobe) never weighs.
        assert!(paths.iter().all(|p| p.extra == 0.0), "{name}: an impossible strategy has a weight");
        // The walk keeps each vertex's MIS tail from the one before (mis_tail_after): a recount
        // from the stored densities gives the same, up to rounding (the bound is 1e-6 of it).
        let wrong_tails: f32 = paths.iter().map(|p| p.walk_tails_wrong).sum();
        assert!(wrong_tails == 0.0, "{name}: {wrong_tails} camera vertices hold a wrong MIS tail");
        // A possible strategy may lose its path to rounding (its shadow ray grazes a surface),
        // rarely (none lost on these seeds).
        let complete: Vec<&MisPath> = paths.iter().filter(|p| p.missing == 0.0).collect();
        let lost = paths.len() - complete.len();
        assert!(lost * 100 <= paths.len(), "{name}: {lost} of {} paths lost a strategy", paths.len());
        // Sums are 1 up to f32 rounding of densities multiplied along up to 8 vertices, which
        // grows at grazing angles and short segments: measured on these seeds, |sum - 1| has a
        // median of 1e-7 or less, a 99th percentile of 3.4e-5 at most and a largest value of
        // 1.8e-2 (one Cornell path of 9396). A wrong density or weight rule moves the sums of a
        // whole class of paths (a length, a strategy, every glass vertex) by 0.1 or more.
        let mut deviations: Vec<f32> = complete.iter().map(|p| (p.sum - 1.0).abs()).collect();
        deviations.sort_by(f32::total_cmp);
        let quantile = |q: f64| deviations[((deviations.len() - 1) as f64 * q) as usize];
        let (median, q99, largest) = (quantile(0.5), quantile(0.99), quantile(1.0));
        eprintln!("{name}: {} paths; |sum - 1| median {median:.1e}, 99% {q99:.1e}, largest {largest:.1e}", paths.len());
        assert!(
            median < 1e-5 && q99 < 2e-4 && largest < 5e-2,
            "{name}: |sum - 1| median {median}, 99% {q99}, largest {largest}"
        );
    }
}

/// A caustic seen directly (camera, floor, glass, glass, light) is light tracing's: its only
/// other strategy, s = 0, finds the light through the glass by chance. With pbrt's per-area
/// densities through the glass, s = 0 looked as likely as light tracing where the floor sees the
/// sphere at a large geometry term (beside its contact), and took 19% of the two strategies'
/// light at length 4 (measured, 256 spp); with densities per projected solid angle toward delta
/// vertices it takes 6e-6. The bound lies far from both.
#[test]
fn light_tracing_takes_the_caustic_seen_directly() {
    let sphere = scene("scenes/caustic-sphere.gltf");
    let r = PtRender { width: 32, height: 32, spp: 256, per_pass: 64, max_depth: 4, rr_depth: 0, ..PtRender::bdpt() };
    let only = |s: u32, t: u32| StrategyFilter { only_s: Some(s), only_t: Some(t), unweighted: false };
    let s0 = PtRender { strategies: only(0, 5), ..r }.run(&sphere).0.mean_luminance();
    let t1 = PtRender { strategies: only(4, 1), ..r }.run(&sphere).0.mean_luminance();
    assert!(t1 > 0.0, "light tracing renders the caustic");
    let share = s0 / (s0 + t1);
    assert!(share < 1e-3, "s = 0 takes {share} of the length-4 light of s = 0 and t = 1");
}
