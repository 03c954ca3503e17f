//! Instancing: a mesh that several nodes draw is stored once, meshes that emit or nodes that
//! mirror are flattened, and an instanced scene renders as its flattened twin (`--instancing off`)
//! does, with its textures, shading normals and light paths.

use crate::common::{
    self,
    gltf_writer::{self, png_data_uri, GltfWriter, MaterialDesc},
    PtRender,
};
use serde_json::json;
use vkmlt::pt::PixelSampler;
use vkmlt::scene::instances::Mode;
use vkmlt::scene::{self, LoadOptions, Scene};
use vkmlt::scene_gpu::SceneBuffers;

/// A room lit by two copies of one emitting quad, with a glossy, textured sphere mesh drawn by
/// six nodes (turned, scaled unevenly) and by a seventh that mirrors it.
fn spheres() -> GltfWriter {
    let mut g = GltfWriter::default();
    let walls = g.material(&MaterialDesc::diffuse("walls", [0.6, 0.6, 0.6]));
    let lamp = g.material(&MaterialDesc::diffuse("lamp", [0.0; 3]).emitting([6.0, 6.0, 6.0]));
    let mut ball = MaterialDesc::diffuse("ball", [0.9, 0.5, 0.3]);
    ball.roughness = 0.3;
    ball.specular = Some(0.5);
    let ball = g.material(&ball);
    let checker = [[255, 255, 255, 255], [40, 40, 200, 255], [40, 40, 200, 255], [255, 255, 255, 255]];
    let rgba: Vec<u8> = checker.iter().flatten().copied().collect();
    let texture = g.texture(json!({"uri": png_data_uri(2, 2, &rgba)}), json!({"magFilter": 9728}));
    g.materials[ball]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": texture});
    let room = g.quads(&gltf_writer::box_quads([-1.0, 0.0, -1.0], [1.0, 2.0, 1.0]), Some(walls));
    g.mesh_node(room);
    let light = g.quads(&[[[-0.2, 1.99, -0.2], [0.2, 1.99, -0.2], [0.2, 1.99, 0.2], [-0.2, 1.99, 0.2]]], Some(lamp));
    for x in [-0.5, 0.5] {
        g.node(json!({"mesh": light, "translation": [x, 0.0, 0.0]}));
    }
    let (positions, indices) = gltf_writer::uv_sphere(8, 16, [0.0; 3], 1.0);
    let uv: Vec<[f32; 2]> = positions
        .iter()
        .map(|p| [0.5 + p[2].atan2(p[0]) / std::f32::consts::TAU, p[1].acos() / std::f32::consts::PI])
        .collect();
    let sphere = g.mesh(&positions, &indices, Some(&positions), Some(ball));
    g.set_uv(sphere, 0, &uv);
    for k in 0..6 {
        let a = k as f32;
        let angle = 0.7 * a;
        g.node(json!({
            "mesh": sphere,
            "translation": [-0.6 + 0.25 * a, 0.3 + 0.1 * a, -0.3 + 0.1 * (a % 3.0)],
            "rotation": [0.0, (0.5 * angle).sin(), (0.25 * angle).sin(), (0.5 * angle).cos()],
            "scale": [0.15, 0.2 + 0.02 * a, 0.25],
        }));
    }
    g.node(json!({"mesh": sphere, "translation": [0.4, 1.2, 0.3], "scale": [-0.2, 0.2, 0.2]}));
    g.camera("cam", [0.0, 1.0, 0.95], [0.0, 0.7, 0.0], [0.0, 1.0, 0.0], 1.2, Some(1.0));
    g
}

fn load_mode(g: &GltfWriter, tag: &str, instancing: Mode) -> Scene {
    let path = common::temp_dir(tag).join("scene.gltf");
    g.write_gltf(&path);
    scene::load(&path, &LoadOptions { instancing, ..Default::default() }).unwrap()
}

#[test]
fn a_repeated_mesh_is_stored_once_unless_it_emits_or_mirrors() {
    let g = spheres();
    let scene = load_mode(&g, "instanced", Mode::On);
    let flat = load_mode(&g, "flattened", Mode::Off);
    let inst = &scene.instancing;
    assert_eq!((inst.meshes.len(), inst.instances.len()), (1, 6), "one sphere mesh, six instances");
    let sphere = inst.meshes[0].triangles.len();
    // The room's 12 triangles, both lamps' 2 each, and the mirrored sphere stay flat.
    assert_eq!(scene.triangles.len(), 12 + 2 * 2 + sphere);
    assert!(flat.instancing.instances.is_empty());
    assert_eq!(flat.triangles.len(), scene.triangles.len() + 6 * sphere);
    // An instance is bounded by its mesh's box, turned: at least the flattened triangles' bounds.
    let ((lo, hi), (flo, fhi)) = (scene.bounds(), flat.bounds());
    assert!(lo.cmple(flo).all() && hi.cmpge(fhi).all(), "bounds {lo}..{hi}, flattened {flo}..{fhi}");
    let ctx = common::ctx();
    let (a, b) = (SceneBuffers::upload(&ctx, &scene).unwrap(), SceneBuffers::upload(&ctx, &flat).unwrap());
    assert!(a.bytes() < b.bytes(), "instanced {} bytes, flattened {}", a.bytes(), b.bytes());
}

/// With the same seed the two forms of the scene trace the same paths but for rounding (an
/// instance's hit is found in its mesh's space): their images differ by far less than two seeds'
/// images do. 1% of that: a wrong transform, normal, shading record or texture coordinate for
/// the instances would differ by the shading of whole spheres.
#[test]
fn an_instanced_scene_renders_as_its_flattened_twin() {
    let g = spheres();
    let scene = load_mode(&g, "instanced-render", Mode::On);
    let flat = load_mode(&g, "flattened-render", Mode::Off);
    for sampler in [PixelSampler::Path, PixelSampler::Bidirectional] {
        let r = PtRender { width: 24, height: 24, spp: 16, max_depth: 6, sampler, ..Default::default() };
        let (a, sa) = r.run(&scene);
        let (b, _) = r.run(&flat);
        let (c, _) = PtRender { seed: r.seed + 1, ..r }.run(&flat);
        assert_eq!(sa.guarded, 0, "{sampler:?}: no sample was guarded against NaN or Inf");
        let twin = vkmlt::metrics::compare(&a, &b).unwrap().relmse;
        let seeds = vkmlt::metrics::compare(&c, &b).unwrap().relmse;
        assert!(
            seeds > 0.0 && twin <= 0.01 * seeds,
            "{sampler:?}: relMSE {twin:.3e} to the twin, {seeds:.3e} across seeds"
        );
    }
}

/// What is instanced is decided at shutter open and kept at every key: a node that mirrors at
/// open stays flat while its scale turns positive, and the instances keep their order.
#[test]
fn the_shutter_open_pose_decides_what_is_instanced() {
    let mut g = spheres();
    let mirrored = g.nodes.len() - 2;
    let flip = [-0.2, 0.2, 0.2, 0.2, 0.2, 0.2];
    g.animation("unmirror", &[(mirrored, "scale", "LINEAR", &[0.0, 1.0], &flip)]);
    let path = common::temp_dir("instancing-keys").join("scene.gltf");
    g.write_gltf(&path);
    let options = LoadOptions { shutter: Some((0.0, 1.0)), instancing: Mode::On, ..Default::default() };
    let scene = scene::load(&path, &options).unwrap();
    let motion = scene.motion.as_ref().expect("the mirrored node moves");
    assert_eq!(scene.instancing.instances.len(), 6);
    for key in &motion.keys {
        assert_eq!((key.instances.len(), key.triangles.len()), (6, scene.triangles.len()), "key at {}", key.time);
    }
    assert!((0..6).all(|j| !motion.instance_moves(j)), "only the flat, mirrored sphere moves");
}

/// `--instancing auto` flattens repeated meshes that stand still and draw few triangles, and
/// keeps as instances a mesh whose instances move.
#[test]
fn auto_instancing_flattens_small_still_meshes_and_keeps_moving_ones() {
    let path = common::repo_path("scenes/sphere-field.gltf");
    let load = |shutter: (f32, f32)| {
        scene::load(&path, &LoadOptions { shutter: Some(shutter), ..Default::default() }).unwrap()
    };
    let moving = load((0.0, 1.0 / 48.0));
    assert_eq!((moving.instancing.meshes.len(), moving.instancing.instances.len()), (1, 100));
    let still = load((0.0, 0.0));
    assert!(still.instancing.instances.is_empty() && still.instancing.meshes.is_empty());
    assert_eq!(still.triangles.len(), moving.triangles.len() + moving.instancing.drawn_triangles());
    // Small and still, but `on`: instances.
    let g = spheres();
    assert_eq!(load_mode(&g, "auto-small", Mode::Auto).instancing.instances.len(), 0);
    assert_eq!(load_mode(&g, "on-small", Mode::On).instancing.instances.len(), 6);
}

#[test]
fn more_drawn_triangles_than_ids_hold_is_a_clear_error() {
    use vkmlt::scene::instances::{Instance, Instancing, Mesh};
    // 2^16 triangles drawn by 2^15 instances: 2^31 triangle ids, one more than they hold.
    let t = vkmlt::scene::Triangle {
        p: [glam::Vec3::ZERO, glam::Vec3::X, glam::Vec3::Y],
        n: [glam::Vec3::Z; 3],
        material: 0,
    };
    let mut scene = common::scene_of(vec![t]);
    let triangles = vec![t; 1 << 16];
    let bounds = vkmlt::scene::bounds_of(&triangles);
    let world_from_mesh = glam::Mat4::IDENTITY;
    scene.instancing = Instancing {
        meshes: vec![Mesh { name: "big".into(), triangles, uvs: vec![], bounds }],
        instances: vec![Instance { mesh: 0, world_from_mesh }; 1 << 15],
    };
    let err = SceneBuffers::upload(&common::ctx(), &scene).err().expect("refused").to_string();
    assert!(err.contains("2147483649 triangles") && err.contains("triangle ids hold 2^31"), "{err}");
}
