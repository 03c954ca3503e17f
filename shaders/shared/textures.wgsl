// Material textures (glTF base color, metallic-roughness, emissive): images as RGBA8 texels in
// one buffer, read with the sampler's wrap modes and nearest or bilinear filtering, through
// KHR_texture_transform. No mipmaps: a path samples the point it hit. `USE_TEXTURES` is false
// when no material has a texture: then materials are read as they are.

#import instances

// A scene feature (scene::features): no default, so a kernel compiled without its value is an
// error rather than one with every feature on.
override USE_TEXTURES: bool;

const NO_TEXTURE: u32 = 0xffffffffu;
// src/scene_gpu.rs MIN_ALPHA.
const MIN_ALPHA: f32 = 1.0e-3;

struct TriangleUv {
    uv0: vec4<f32>,            // corner 0: TEXCOORD_0 in xy, TEXCOORD_1 in zw
    uv1: vec4<f32>,
    uv2: vec4<f32>,
}

struct TextureRef {
    row0: vec4<f32>,           // u' = dot(row0.xyz, (u, v, 1)); w unused
    row1: vec4<f32>,           // v' = dot(row1.xyz, (u, v, 1))
    offset: u32,               // first texel in `texels`
    width: u32,
    height: u32,
    flags: u32,                // bits 0-1 wrap S, 2-3 wrap T (0 repeat, 1 clamp, 2 mirror), 4 nearest, 5 TEXCOORD_1
}

@group(0) @binding(13) var<storage, read> texture_refs: array<TextureRef>;
@group(0) @binding(14) var<storage, read> texels: array<u32>;

fn wrap_texel(i: i32, n: i32, mode: u32) -> i32 {
    if mode == 1u { return clamp(i, 0, n - 1); }
    if mode == 2u {
        let period = 2 * n;
        var k = i % period;
        if k < 0 { k += period; }
        return select(k, period - 1 - k, k >= n);
    }
    var k = i % n;
    if k < 0 { k += n; }
    return k;
}

fn srgb_to_linear(c: vec3<f32>) -> vec3<f32> {
    return select(pow((c + 0.055) / 1.055, vec3<f32>(2.4)), c / 12.92, c <= vec3<f32>(0.04045));
}

fn texel(t: TextureRef, x: i32, y: i32, srgb: bool) -> vec3<f32> {
    let xi = wrap_texel(x, i32(t.width), t.flags & 3u);
    let yi = wrap_texel(y, i32(t.height), (t.flags >> 2u) & 3u);
    let c = unpack4x8unorm(texels[t.offset + u32(yi) * t.width + u32(xi)]).xyz;
    return select(c, srgb_to_linear(c), srgb);
}

// The texture's RGB at the interpolated coordinates `uv` (both sets), linear.
fn sample_texture(index: u32, uv: vec4<f32>, srgb: bool) -> vec3<f32> {
    let t = texture_refs[index];
    let base = select(uv.xy, uv.zw, (t.flags & 32u) != 0u);
    let st = vec2<f32>(dot(t.row0.xyz, vec3<f32>(base, 1.0)), dot(t.row1.xyz, vec3<f32>(base, 1.0)));
    // Texel centres at half-integers; clamped so that the integer conversion stays defined.
    let p = clamp(st * vec2<f32>(f32(t.width), f32(t.height)) - 0.5, vec2<f32>(-1.0e7), vec2<f32>(1.0e7));
    if (t.flags & 16u) != 0u {
        return texel(t, i32(round(p.x)), i32(round(p.y)), srgb);
    }
    let f = floor(p);
    let w = p - f;
    let x = i32(f.x);
    let y = i32(f.y);
    let top = mix(texel(t, x, y, srgb), texel(t, x + 1, y, srgb), w.x);
    let bottom = mix(texel(t, x, y + 1, srgb), texel(t, x + 1, y + 1, srgb), w.x);
    return mix(top, bottom, w.y);
}

// Material `id` at barycentrics (b1, b2) of `triangle`, its textures applied.
fn material_at(id: u32, triangle: u32, b1: f32, b2: f32) -> Material {
    var m = material_record(id);
    if !USE_TEXTURES { return m; }
    let any = m.base_color_texture != NO_TEXTURE || m.metallic_roughness_texture != NO_TEXTURE
        || m.emissive_texture != NO_TEXTURE;
    if !any { return m; }
    let c = triangle_uv(uv_index(triangle));
    let uv = (1.0 - b1 - b2) * c.uv0 + b1 * c.uv1 + b2 * c.uv2;
    if m.base_color_texture != NO_TEXTURE {
        m.base_color = vec4<f32>(m.base_color.xyz * sample_texture(m.base_color_texture, uv, true), 0.0);
    }
    if m.metallic_roughness_texture != NO_TEXTURE {
        let mr = sample_texture(m.metallic_roughness_texture, uv, false);
        m.metallic *= mr.z;
        let roughness = m.roughness * mr.y;
        m.alpha = max(roughness * roughness, MIN_ALPHA);
    }
    if m.emissive_texture != NO_TEXTURE {
        m.emission = vec4<f32>(m.emission.xyz * sample_texture(m.emissive_texture, uv, true), 0.0);
    }
    return m;
}

// Texture coordinates per triangle corner, paged as scene.wgsl's arrays.
@group(0) @binding(15) var<storage, read> triangle_uvs: array<TriangleUv>;
@group(0) @binding(55) var<storage, read> triangle_uvs_1: array<TriangleUv>;
@group(0) @binding(56) var<storage, read> triangle_uvs_2: array<TriangleUv>;
@group(0) @binding(57) var<storage, read> triangle_uvs_3: array<TriangleUv>;

fn triangle_uv(i: u32) -> TriangleUv {
    if SCENE_PAGES == 1u { return triangle_uvs[i]; }
    let j = i & ((1u << UV_PAGE_BITS) - 1u);
    switch i >> UV_PAGE_BITS {
        case 0u: { return triangle_uvs[j]; }
        case 1u: { return triangle_uvs_1[j]; }
        case 2u: { return triangle_uvs_2[j]; }
        default: { return triangle_uvs_3[j]; }
    }
}
