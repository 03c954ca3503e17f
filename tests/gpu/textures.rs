//! Material textures against closed forms: an emissive texture seen directly (one segment: the
//! image is the texture, texel by texel) for each wrap mode, bilinear filtering,
//! KHR_texture_transform and TEXCOORD_1; a base color texture in the emitting enclosure; a
//! metallic-roughness texture against the same factors; bad textures as clear errors.

use crate::common::gltf_writer::{png_data_uri, GltfWriter, MaterialDesc};
use crate::common::{self, PtRender};
use serde_json::{json, Value};

/// Pixels per side of the direct-view renders; a quad fills the view exactly.
const SIDE: u32 = 8;

fn srgb_to_linear(c: u8) -> f64 {
    let c = c as f64 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The glTF wrap of texel index i into 0..n (spec 3.8.4: REPEAT, CLAMP_TO_EDGE, MIRRORED_REPEAT).
fn wrap(i: i64, n: i64, mode: u32) -> i64 {
    match mode {
        33071 => i.clamp(0, n - 1),
        33648 => {
            let m = i.rem_euclid(2 * n);
            if m >= n {
                2 * n - 1 - m
            } else {
                m
            }
        }
        _ => i.rem_euclid(n),
    }
}

struct Direct {
    /// Texels, RGBA8, `width` x `height`.
    texels: Vec<[u8; 4]>,
    width: u32,
    height: u32,
    sampler: Value,
    /// TEXCOORD_0 at the quad's corners: top-left, top-right, bottom-right, bottom-left.
    uv: [[f32; 2]; 4],
    uv1: Option<[[f32; 2]; 4]>,
    /// The emissiveTexture info (index filled in).
    info: Value,
}

impl Direct {
    fn new(texels: Vec<[u8; 4]>, width: u32, height: u32) -> Self {
        Direct {
            texels,
            width,
            height,
            sampler: json!({"magFilter": 9728, "minFilter": 9728}),
            uv: [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
            uv1: None,
            info: json!({}),
        }
    }

    /// The scene: an emissive quad at z = -1 filling a 90-degree view from the origin.
    fn write(&self, tag: &str) -> vkmlt::scene::Scene {
        let mut g = GltfWriter::default();
        let rgba: Vec<u8> = self.texels.iter().flatten().copied().collect();
        let texture = g.texture(json!({"uri": png_data_uri(self.width, self.height, &rgba)}), self.sampler.clone());
        let m = g.material(&MaterialDesc::diffuse("screen", [0.0; 3]).emitting([1.0; 3]));
        let mut info = self.info.clone();
        info["index"] = json!(texture);
        g.materials[m]["emissiveTexture"] = info;
        if self.info.get("extensions").is_some() {
            g.use_extension("KHR_texture_transform");
        }
        let corners = [[-1.0, 1.0, -1.0], [1.0, 1.0, -1.0], [1.0, -1.0, -1.0], [-1.0, -1.0, -1.0]];
        let uv1 = self.uv1.as_ref().map(|u| &u[..]);
        let mesh = g.mesh_uv(&corners, &[0, 2, 1, 0, 3, 2], &self.uv, uv1, Some(m));
        g.mesh_node(mesh);
        g.camera("front", [0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0], std::f32::consts::FRAC_PI_2, Some(1.0));
        common::write_and_load(&g, tag)
    }

    fn render(&self, tag: &str) -> vkmlt::film::Image {
        let scene = self.write(tag);
        assert!(vkmlt::scene::features::Features::detect(&scene).textures, "{tag}: textures not detected");
        let (img, stats) =
            PtRender { width: SIDE, height: SIDE, spp: 16, max_depth: 1, ..Default::default() }.run(&scene);
        assert_eq!(stats.guarded, 0);
        img
    }

    /// The expected image when each pixel lies inside one texel: the texel at the pixel
    /// centre's texture coordinate `st(x, y)` (x, y in [0,1] across the image), wrapped.
    fn expected(&self, wrap_s: u32, wrap_t: u32, st: impl Fn(f64, f64) -> (f64, f64)) -> Vec<[f64; 3]> {
        let mut out = Vec::new();
        for py in 0..SIDE {
            for px in 0..SIDE {
                let (s, t) = st((px as f64 + 0.5) / SIDE as f64, (py as f64 + 0.5) / SIDE as f64);
                let i = wrap((s * self.width as f64).floor() as i64, self.width as i64, wrap_s);
                let j = wrap((t * self.height as f64).floor() as i64, self.height as i64, wrap_t);
                let c = self.texels[(j * self.width as i64 + i) as usize];
                out.push([srgb_to_linear(c[0]), srgb_to_linear(c[1]), srgb_to_linear(c[2])]);
            }
        }
        out
    }
}

fn assert_image(img: &vkmlt::film::Image, expected: &[[f64; 3]], what: &str) {
    for (i, (got, want)) in img.pixels.iter().zip(expected).enumerate() {
        for c in 0..3 {
            // f32 sRGB decoding and 16-sample accumulation: a few 1e-7 of the value.
            assert!(
                (got[c] as f64 - want[c]).abs() <= 2e-5 * want[c].max(1e-3),
                "{what}: pixel ({}, {}) channel {c} is {}, expected {}",
                i as u32 % SIDE,
                i as u32 / SIDE,
                got[c],
                want[c]
            );
        }
    }
}

fn checker() -> Vec<[u8; 4]> {
    // Distinct, partly mid-range values so that sRGB decoding shows.
    vec![[255, 0, 0, 255], [0, 128, 0, 255], [64, 64, 255, 255], [200, 150, 30, 255]]
}

#[test]
fn an_emissive_texture_is_seen_texel_by_texel_in_every_wrap_mode() {
    let mut d = Direct::new(checker(), 2, 2);
    let img = d.render("tex-direct");
    assert_image(&img, &d.expected(10497, 10497, |x, y| (x, y)), "uv in [0,1]");
    // Coordinates up to 2: each wrap mode repeats differently.
    d.uv = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
    for (s, t) in [(10497u32, 10497u32), (33071, 33071), (33648, 33648), (33648, 10497)] {
        d.sampler = json!({"magFilter": 9728, "wrapS": s, "wrapT": t});
        let img = d.render("tex-wrap");
        assert_image(&img, &d.expected(s, t, |x, y| (2.0 * x, 2.0 * y)), &format!("wrap {s}/{t}"));
    }
    common::assert_no_validation_errors();
}

#[test]
fn texture_transform_and_the_second_texture_coordinate_apply() {
    let mut d = Direct::new(checker(), 2, 2);
    // KHR_texture_transform: u' = T R S u with offset (0.5, 0.25), rotation 90 degrees, scale (2, 1).
    d.info = json!({"extensions": {"KHR_texture_transform": {"offset": [0.5, 0.25], "rotation": std::f64::consts::FRAC_PI_2, "scale": [2.0, 1.0]}}});
    let img = d.render("tex-transform");
    // Rows of T R S for rotation r: [cos r sx, sin r sy, ox], [-sin r sx, cos r sy, oy].
    let expected = d.expected(10497, 10497, |u, v| (1.0 * v + 0.5, -2.0 * u + 0.25));
    assert_image(&img, &expected, "texture transform");
    // TEXCOORD_1, with the image flipped left-right.
    d.info = json!({"texCoord": 1});
    d.uv = [[0.0; 2]; 4];
    d.uv1 = Some([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0], [1.0, 1.0]]);
    let img = d.render("tex-coord1");
    assert_image(&img, &d.expected(10497, 10497, |x, y| (1.0 - x, y)), "TEXCOORD_1");
}

#[test]
fn bilinear_filtering_ramps_between_texel_centres() {
    // Black and white texels, clamped: linear from u = 0.25 (black) to 0.75 (white).
    let mut d = Direct::new(vec![[0, 0, 0, 255], [255, 255, 255, 255]], 2, 1);
    d.sampler = json!({"magFilter": 9729, "wrapS": 33071, "wrapT": 33071});
    let img = d.render("tex-bilinear");
    for px in 0..SIDE {
        // Pixels lie wholly on one linear piece, so their mean is the value at their centre;
        // the 16 jittered samples of each of 8 pixels in a column give a mean within
        // 5 SE = 5 * (0.25 / sqrt(12)) / sqrt(128) of it (a ramp pixel spans 0.25 in value).
        let u = (px as f64 + 0.5) / SIDE as f64;
        let want = ((u - 0.25) / 0.5).clamp(0.0, 1.0);
        let column: f64 =
            (0..SIDE).map(|py| img.pixels[(py * SIDE + px) as usize][1] as f64).sum::<f64>() / SIDE as f64;
        let tol = if want == 0.0 || want == 1.0 { 1e-6 } else { 5.0 * 0.25 / 12f64.sqrt() / 128f64.sqrt() };
        assert!((column - want).abs() <= tol, "column {px}: {column}, expected {want} +- {tol}");
    }
}

#[test]
fn a_base_color_texture_sets_the_albedo_after_srgb_decoding() {
    // The emitting enclosure (E = 1) with walls of albedo factor 1 times a uniform texel of 128:
    // at two segments the radiance is E (1 + a) everywhere, a = linear(128/255) = 0.2159.
    let mut g = crate::analytic::emitting_enclosure(1.0, 1.0);
    let texture = g.texture(json!({"uri": png_data_uri(1, 1, &[128, 128, 128, 255])}), json!({}));
    g.materials[0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": texture});
    g.set_uv(0, 0, &[[0.5, 0.5]; 24]);
    let scene = common::write_and_load(&g, "tex-albedo");
    let (img, stats) = PtRender { max_depth: 2, rr_depth: 0, spp: 16, ..Default::default() }.run(&scene);
    assert_eq!(stats.guarded, 0);
    let a = srgb_to_linear(128);
    crate::analytic::assert_uniform_mean(&img, 1.0 + a, "base color texture in the enclosure");
}

#[test]
fn a_metallic_roughness_texture_equals_its_factors() {
    // A metal sphere in the albedo-0 furnace: roughness 1 x texel G = 128, metallic 1 x texel
    // B = 255, against roughness 128/255 and metallic 1 as factors. Same numbers in the same
    // order on the GPU: the images agree to rounding.
    let render = |textured: bool| {
        let mut g = crate::analytic::emitting_enclosure(0.0, 1.0);
        let mut metal = MaterialDesc::diffuse("metal", [0.9, 0.6, 0.3]);
        metal.metallic = 1.0;
        metal.roughness = if textured { 1.0 } else { 128.0 / 255.0 };
        let m = g.material(&metal);
        if textured {
            let t = g.texture(json!({"uri": png_data_uri(1, 1, &[0, 128, 255, 255])}), json!({}));
            g.materials[m]["pbrMetallicRoughness"]["metallicRoughnessTexture"] = json!({"index": t});
        }
        let (positions, indices) = crate::common::gltf_writer::uv_sphere(12, 24, [0.0, 0.0, 0.0], 0.25);
        let uv = vec![[0.5f32, 0.5]; positions.len()];
        let mesh = g.mesh_uv(&positions, &indices, &uv, None, Some(m));
        g.mesh_node(mesh);
        let scene = common::write_and_load(&g, "tex-mr");
        assert_eq!(vkmlt::scene::features::Features::detect(&scene).textures, textured);
        PtRender { spp: 8, ..Default::default() }.run(&scene).0
    };
    let (a, b) = (render(true), render(false));
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        for c in 0..3 {
            assert!((p[c] - q[c]).abs() <= 1e-5 * q[c].abs().max(1e-3), "{p:?} vs {q:?}");
        }
    }
}

fn load_err(g: &GltfWriter, tag: &str) -> String {
    let path = common::temp_dir(tag).join("scene.gltf");
    g.write_gltf(&path);
    match vkmlt::scene::load(&path, &Default::default()) {
        Ok(_) => panic!("{tag}: loaded"),
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn missing_or_unreadable_textures_are_clear_errors() {
    let with_image = |image: Value| {
        let mut g = GltfWriter::default();
        let t = g.texture(image, json!({}));
        let m = g.material(&MaterialDesc::diffuse("painted", [1.0; 3]).emitting([1.0; 3]));
        g.materials[m]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": t});
        let mesh =
            g.mesh_uv(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], &[0, 1, 2], &[[0.0; 2]; 3], None, Some(m));
        g.mesh_node(mesh);
        g
    };
    let e = load_err(&with_image(json!({"uri": "no-such-image.png", "name": "wood"})), "tex-missing");
    assert!(e.contains("material 'painted' base color texture") && e.contains("wood"), "{e}");
    let e = load_err(&with_image(json!({"uri": "data:image/webp;base64,AAAA", "mimeType": "image/webp"})), "tex-webp");
    assert!(e.contains("image/webp") && e.contains("not supported"), "{e}");
    let e = load_err(&with_image(json!({"uri": "data:image/png;base64,AAAAAAAA"})), "tex-corrupt");
    assert!(e.contains("cannot load image 0"), "{e}");
}

#[test]
fn a_textured_scene_renders_the_same_with_the_all_features_kernel() {
    use vkmlt::scene::features::Features;
    use vkmlt::scene_gpu::{self, FrameSettings, SceneBuffers};
    let mut d = Direct::new(checker(), 2, 2);
    d.sampler = json!({"magFilter": 9729});
    let scene = d.write("tex-features");
    let ctx = common::ctx();
    let buffers = SceneBuffers::upload(&ctx, &scene).unwrap();
    assert!(buffers.features.textures && buffers.features != Features::all());
    let fs = FrameSettings { width: SIDE, height: SIDE, max_depth: 3, rr_depth: 0, seed: 1 };
    let frame = scene_gpu::gpu_frame(&scene, &buffers, &fs);
    let (own, _) = vkmlt::pt::render(&ctx, &buffers, &frame, &buffers.features, 4, 4).unwrap();
    let (all, _) = vkmlt::pt::render(&ctx, &buffers, &frame, &Features::all(), 4, 4).unwrap();
    // Same seed, same numbers; only the compiled-out code differs.
    for (a, b) in own.pixels.iter().zip(&all.pixels) {
        for c in 0..3 {
            assert!((a[c] - b[c]).abs() <= 1e-6 * b[c].abs().max(1e-3), "{a:?} vs {b:?}");
        }
    }
}

#[test]
fn texture_coordinates_in_pages_of_one_triangle_read_as_in_one_page() {
    use vkmlt::scene_gpu::{self, FrameSettings, SceneBuffers, StorageLayout};
    let scene = Direct::new(checker(), 2, 2).write("tex-pages");
    let ctx = common::ctx();
    let fs = FrameSettings { width: SIDE, height: SIDE, max_depth: 3, rr_depth: 0, seed: 1 };
    let render = |page_bytes: u64| {
        let layout = StorageLayout { page_bytes, ..StorageLayout::for_device(&ctx) };
        let buffers = SceneBuffers::upload_in(&ctx, &scene, layout).unwrap();
        let frame = scene_gpu::gpu_frame(&scene, &buffers, &fs);
        (vkmlt::pt::render(&ctx, &buffers, &frame, &buffers.features, 4, 4).unwrap().0, buffers.uvs.pages.len())
    };
    // 24 bytes: one triangle's texture coordinates (and one of everything else) per page.
    let ((one, _), (many, uv_pages)) = (render(scene_gpu::max_page_bytes(&ctx)), render(24));
    assert!(uv_pages > 1, "{uv_pages} pages of texture coordinates");
    assert!(one.pixels == many.pixels, "paged texture coordinates read another image");
}
