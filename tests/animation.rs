//! glTF animations posing a scene at one moment (`--animation`, `--time-point`, `--frame`):
//! through the node hierarchy, for cameras and meshes, bit-identical to the static scene where
//! the channels are constant, and clear errors for channels that are not valid.

mod common;

use common::gltf_writer::{GltfWriter, MaterialDesc};
use glam::Vec3;
use serde_json::json;
use std::path::PathBuf;
use vkmlt::scene::{self, LoadOptions, Scene};

/// A lamp triangle on a child node of an animated parent, and a camera.
fn rig() -> (GltfWriter, usize, usize) {
    let mut g = GltfWriter::default();
    let m = g.material(&MaterialDesc::diffuse("lamp", [0.5; 3]).emitting([1.0; 3]));
    let mesh = g.mesh(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], &[0, 1, 2], None, Some(m));
    let child = g.node(json!({"mesh": mesh, "translation": [0.0, 0.0, -1.0]}));
    let parent = g.node(json!({"children": [child], "translation": [0.0, 0.0, 0.0]}));
    let camera = g.camera("cam", [0.0, 0.0, 5.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.8, None);
    g.roots = Some(vec![parent, camera]);
    (g, parent, child)
}

fn write(g: &GltfWriter, tag: &str) -> PathBuf {
    let path = common::temp_dir(tag).join("scene.gltf");
    g.write_gltf(&path);
    path
}

fn load_at(g: &GltfWriter, tag: &str, animation: Option<&str>, time: f32) -> anyhow::Result<Scene> {
    let options = LoadOptions { animation: animation.map(str::to_string), time, ..Default::default() };
    scene::load(&write(g, tag), &options)
}

fn load_over(g: &GltfWriter, tag: &str, shutter: (f32, f32)) -> anyhow::Result<Scene> {
    scene::load(&write(g, tag), &LoadOptions { shutter: Some(shutter), ..Default::default() })
}

fn vertices(s: &Scene) -> Vec<[f32; 3]> {
    s.triangles[0].p.iter().map(|p| p.to_array()).collect()
}

#[test]
fn a_pose_moves_meshes_through_the_node_hierarchy() {
    let (mut g, parent, child) = rig();
    // The parent slides along x (LINEAR), the child turns 90 degrees about z at 1 s (STEP).
    g.animation("slide", &[(parent, "translation", "LINEAR", &[0.0, 2.0], &[0.0, 0.0, 0.0, 4.0, 0.0, 0.0])]);
    let (s, c) = (std::f32::consts::FRAC_1_SQRT_2, std::f32::consts::FRAC_1_SQRT_2);
    g.animation("turn", &[(child, "rotation", "STEP", &[0.0, 1.0], &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, s, c])]);
    let close = |a: &[[f32; 3]], b: &[[f32; 3]]| {
        a.iter().zip(b).all(|(p, q)| (Vec3::from(*p) - Vec3::from(*q)).length() < 1e-6)
    };
    // The first animation by default, at 0 s unless told.
    let at = |animation, time| vertices(&load_at(&g, "pose", animation, time).unwrap());
    assert!(close(&at(None, 0.0), &[[0.0, 0.0, -1.0], [1.0, 0.0, -1.0], [0.0, 1.0, -1.0]]));
    assert!(close(&at(None, 0.5), &[[1.0, 0.0, -1.0], [2.0, 0.0, -1.0], [1.0, 1.0, -1.0]]));
    // Held at the last key after it.
    assert!(close(&at(Some("slide"), 9.0), &[[4.0, 0.0, -1.0], [5.0, 0.0, -1.0], [4.0, 1.0, -1.0]]));
    // By index; STEP holds the first key until the second.
    assert!(close(&at(Some("1"), 0.999), &[[0.0, 0.0, -1.0], [1.0, 0.0, -1.0], [0.0, 1.0, -1.0]]));
    assert!(close(&at(Some("turn"), 1.0), &[[0.0, 0.0, -1.0], [0.0, 1.0, -1.0], [-1.0, 0.0, -1.0]]));
    let posed = load_at(&g, "pose", Some("turn"), 1.0).unwrap();
    assert_eq!(posed.posed_by, Some((1, 1.0)));
    assert_eq!(posed.animations.len(), 2);
}

#[test]
fn an_animated_camera_moves_and_a_constant_animation_changes_nothing() {
    let (mut g, parent, _) = rig();
    let static_scene = load_at(&g, "static", None, 0.0).unwrap();
    // Constant channels equal to the nodes' own transforms: the loaded scene (what the GPU gets:
    // triangles, camera, lights) is the static one bit for bit, so its renders are too.
    g.animation("still", &[(parent, "translation", "LINEAR", &[0.0, 1.0, 3.0], &[0.0; 9])]);
    let still = load_at(&g, "still", None, 2.0).unwrap();
    assert!(load_over(&g, "still-shutter", (0.5, 2.5)).unwrap().motion.is_none(), "nothing moves");
    // Debug output tells -0 from 0: equal text is equal bits.
    assert_eq!(format!("{:?}", still.triangles), format!("{:?}", static_scene.triangles));
    assert_eq!(format!("{:?}", still.camera), format!("{:?}", static_scene.camera));
    // A camera on an animated (TRS) node follows it.
    let mut g = GltfWriter::default();
    let m = g.material(&MaterialDesc::diffuse("lamp", [0.5; 3]).emitting([1.0; 3]));
    g.quads(&[[[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]]], Some(m));
    g.mesh_node(0);
    g.cameras.push(json!({"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.01}}));
    let cam = g.node(json!({"camera": 0, "translation": [0.0, 0.0, 4.0]}));
    g.animation("dolly", &[(cam, "translation", "LINEAR", &[0.0, 1.0], &[0.0, 0.0, 4.0, 0.0, 0.0, 2.0])]);
    let s = load_at(&g, "dolly", None, 0.25).unwrap();
    assert!((s.camera.position - Vec3::new(0.0, 0.0, 3.5)).length() < 1e-6, "{:?}", s.camera.position);
}

#[test]
fn splines_and_weights_load_and_bad_channels_are_clear_errors() {
    let (g0, parent, child) = rig();
    let nan = f32::NAN;
    let cases = [
        (
            "decreasing",
            (parent, "translation", "LINEAR", vec![0.0, 2.0, 1.0], vec![0.0; 9]),
            "key times are not increasing (2 s then 1 s at key 2)",
        ),
        ("repeated", (parent, "translation", "STEP", vec![0.0, 0.0], vec![0.0; 6]), "key times are not increasing"),
        ("nan time", (parent, "translation", "LINEAR", vec![0.0, nan], vec![0.0; 6]), "key time 1 is NaN"),
        ("negative", (parent, "translation", "LINEAR", vec![-1.0, 1.0], vec![0.0; 6]), "key time 0 is -1"),
        (
            "nan value",
            (parent, "scale", "LINEAR", vec![0.0, 1.0], vec![1.0, 1.0, 1.0, 1.0, nan, 1.0]),
            "value 1 is not finite",
        ),
        (
            "cubic count",
            (parent, "translation", "CUBICSPLINE", vec![0.0, 1.0], vec![0.0; 6]),
            "2 keys need 6 Translation values (3 per key for CubicSpline), the sampler has 2",
        ),
        (
            "zero rotation",
            (child, "rotation", "LINEAR", vec![0.0, 1.0], vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]),
            "key 1's rotation [0.0, 0.0, 0.0, 0.0] has no length",
        ),
    ];
    for (what, (node, path, interpolation, times, values), expected) in cases {
        let mut g = rig().0;
        g.animation("bad", &[(node, path, interpolation, &times, &values)]);
        let e = format!("{:#}", load_at(&g, "bad", None, 0.0).err().unwrap_or_else(|| panic!("{what}: loaded")));
        assert!(e.contains("animation 0 ('bad') channel 0") && e.contains(expected), "{what}: {e}");
    }
    // A camera node with a matrix cannot be animated; an unknown animation names those there are.
    let mut g = GltfWriter::default();
    let m = g.material(&MaterialDesc::diffuse("lamp", [0.5; 3]).emitting([1.0; 3]));
    g.quads(&[[[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]]], Some(m));
    g.mesh_node(0);
    let cam = g.camera("cam", [0.0, 0.0, 5.0], [0.0; 3], [0.0, 1.0, 0.0], 0.8, None);
    g.animation("matrix", &[(cam, "translation", "LINEAR", &[0.0, 1.0], &[0.0; 6])]);
    let e = format!("{:#}", load_at(&g, "matrix", None, 0.0).err().unwrap());
    assert!(e.contains("which has a matrix (animated nodes must use TRS)"), "{e}");
    let e = format!("{:#}", load_at(&g0, "none", Some("walk"), 0.0).err().unwrap());
    assert!(e.contains("--animation walk: the scene has no animations"), "{e}");
    let mut g = rig().0;
    g.animation("slide", &[(parent, "translation", "LINEAR", &[0.0, 1.0], &[0.0; 6])]);
    let e = format!("{:#}", load_at(&g, "unknown", Some("walk"), 0.0).err().unwrap());
    assert!(e.contains("no such animation (the scene has 0 'slide')"), "{e}");
    // A cubic spline poses at its keys' values; morph-target weights are ignored with a warning.
    let mut g = rig().0;
    let spline = [9.0, 9.0, 9.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 9.0, 9.0, 9.0];
    g.animation("spline", &[(parent, "translation", "CUBICSPLINE", &[0.0, 1.0], &spline)]);
    let s = load_at(&g, "spline", None, 1.0).unwrap();
    assert_eq!(vertices(&s)[0], [2.0, 0.0, -1.0]);
    let mut g = rig().0;
    g.animation("weights", &[(child, "weights", "LINEAR", &[0.0, 1.0], &[0.0, 1.0])]);
    let s = load_at(&g, "weights", None, 0.5).unwrap();
    assert!(
        s.warnings.iter().any(|w| w.contains("morph-target weights are not supported; ignored")),
        "{:?}",
        s.warnings
    );
}

#[test]
fn a_shutter_keys_the_motion_inside_it() {
    let (mut g, parent, child) = rig();
    g.animation("slide", &[(parent, "translation", "LINEAR", &[0.0, 2.0], &[0.0, 0.0, 0.0, 4.0, 0.0, 0.0])]);
    // A linear slide: its two ends are exact keys, the scene's own triangles those at open.
    let s = load_over(&g, "slide", (0.5, 1.0)).unwrap();
    let m = s.motion.as_ref().expect("the slide moves");
    assert_eq!(m.keys.iter().map(|k| k.time).collect::<Vec<_>>(), [0.0, 1.0]);
    assert_eq!(vertices(&s)[0], [1.0, 0.0, -1.0]);
    assert_eq!(m.keys[1].triangles[0].p[0].to_array(), [2.0, 0.0, -1.0]);
    // A STEP turn at 1 s: keys just before and at the jump, at one time.
    let (mut g, _, _) = rig();
    let (s2, c2) = (std::f32::consts::FRAC_1_SQRT_2, std::f32::consts::FRAC_1_SQRT_2);
    g.animation("turn", &[(child, "rotation", "STEP", &[0.0, 1.0], &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, s2, c2])]);
    let s = load_over(&g, "step", (0.5, 1.5)).unwrap();
    let m = s.motion.as_ref().expect("the turn moves");
    assert_eq!(m.keys.iter().map(|k| k.time).collect::<Vec<_>>(), [0.0, 0.5, 0.5, 1.0]);
    assert_eq!(m.keys[1].triangles[0].p[1].to_array(), [1.0, 0.0, -1.0], "just before the jump");
    assert!((m.keys[2].triangles[0].p[1] - Vec3::new(0.0, 1.0, -1.0)).length() < 1e-6, "at the jump");
    // A smooth quarter turn: keys between the ends until a linear blend is within the tolerance
    // of the slerp (or the keys run out).
    let (mut g, _, _) = rig();
    g.animation("spin", &[(child, "rotation", "LINEAR", &[0.0, 1.0], &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, s2, c2])]);
    let s = load_over(&g, "spin", (0.0, 1.0)).unwrap();
    let m = s.motion.as_ref().expect("the spin moves");
    assert!(m.keys.len() > 2 && m.keys.len() <= scene::motion::MAX_MOTION_KEYS, "{} keys", m.keys.len());
    assert!(m.keys.windows(2).all(|w| w[0].time < w[1].time));
    // Bad shutters are clear errors.
    for bad in [(1.0, 0.5), (0.0, f32::NAN)] {
        let e = format!("{:#}", load_over(&g, "bad-shutter", bad).err().unwrap());
        assert!(e.contains("--shutter OPEN,CLOSE needs finite seconds with CLOSE >= OPEN"), "{e}");
    }
}

#[test]
fn renders_record_their_moment_and_refuse_bad_times() {
    let (mut g, parent, _) = rig();
    g.animation("slide", &[(parent, "translation", "LINEAR", &[0.0, 2.0], &[0.0, 0.0, 0.0, 4.0, 0.0, 0.0])]);
    let path = write(&g, "cli");
    let out = path.with_file_name("out.exr");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "render",
            path.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--width",
            "8",
            "--height",
            "8",
            "--spp",
            "1",
        ];
        args.extend(extra);
        common::vkmlt(&args)
    };
    let o = run(&["--frame", "3", "--fps", "24"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let meta = vkmlt::film::Image::read_exr_metadata(&out).unwrap();
    let get = |k: &str| meta.iter().find(|(key, _)| key == k).map(|(_, v)| v.clone());
    assert_eq!(get("animation").as_deref(), Some("0 'slide'"));
    assert_eq!(get("time_point").as_deref(), Some("0.125"));
    // Half a frame of shutter from --frame, as keys of the motion.
    assert_eq!(get("shutter").as_deref(), Some("0.125,0.14583333"));
    assert_eq!(get("motion_keys").as_deref(), Some("2"));
    // `info` shows the motion of the default shutter.
    let o = common::vkmlt(&["info", path.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains(
            "motion over the default shutter 0 s to 0.020833334 s: 2 keys, 1 moving triangles, 0 moving instances, 1 BVH time segments"
        ),
        "{text}"
    );
    let o = run(&["--shutter", "0.5,1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let meta = vkmlt::film::Image::read_exr_metadata(&out).unwrap();
    let get = |k: &str| meta.iter().find(|(key, _)| key == k).map(|(_, v)| v.clone());
    assert_eq!(get("shutter").as_deref(), Some("0.5,1"));
    for (extra, expected) in [
        (&["--frame", "3", "--fps", "0"][..], "--fps must be a positive number"),
        (&["--time-point", "inf"][..], "--time-point must be a finite number"),
        (&["--frame", "3"][..], "--fps"),
        (&["--animation", "run"][..], "no such animation (the scene has 0 'slide')"),
        (&["--shutter", "1,0.5"][..], "--shutter OPEN,CLOSE needs finite seconds with CLOSE >= OPEN, not 1,0.5"),
        (&["--shutter", "1"][..], "expected OPEN,CLOSE"),
        (&["--shutter", "0,1", "--time-point", "1"][..], "cannot be used with"),
    ] {
        let o = run(extra);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(expected) && !err.contains("panicked"), "{extra:?}: {err}");
    }
    let (p, o) = (path.to_str().unwrap(), out.to_str().unwrap());
    let mlt =
        ["render", p, "-o", o, "--integrator", "mlt", "--mutations-per-pixel", "1", "--time-mutation-size", "0.5,0.1"];
    common::assert_fails_with(
        &common::vkmlt(&mlt),
        &["--time-mutation-size LO,HI needs 0 < LO <= HI < 1, not 0.5,0.1"],
    );
}
