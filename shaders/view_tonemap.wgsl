// The viewer's display: the film so far, times 2^exposure, through a tone curve, sRGB-encoded
// into the image the UI samples. The film is read as raw words, in any integrator's format.

#import film

// true: the Metropolis film (fixed point, film.wgsl); false: per pixel vec4<f32> sums of
// `samples` samples (path tracer, bdpt).
override FIXED_POINT_FILM: bool = false;
// A fixed-point film at binding 2 is added: bdpt's light-tracing splats, or Metropolis' direct
// emission (the short paths rendered apart from the chains).
override LIGHT_SPLATS: bool = false;

struct Display {
    width: u32,
    height: u32,
    film_scale: f32,          // the Metropolis film: film units to pixel values
    splat_scale: f32,         // the added film (LIGHT_SPLATS): film units to pixel values
    splat_first_pixel: u32,   // where the added film's pixels start in its buffer
    part_scale: f32,          // the Metropolis film's second part (the epoch's bootstrap); 0: none
    part_first_pixel: u32,    // where that part's pixels start in the film
    exposure_scale: f32,   // 2^exposure
    curve: u32,            // 0: linear (clipped), 1: filmic (ACES fit)
    // Float films: pixels below sweep_pixels have samples + 1 samples, the others samples.
    samples: u32,
    sweep_pixels: u32,
}

@group(0) @binding(0) var<storage, read> film: array<u32>;
@group(0) @binding(1) var image: texture_storage_2d<rgba8unorm, write>;
@group(0) @binding(2) var<storage, read> splats: array<u32>;

// Per-dispatch parameters (see src/gpu/shader.rs DISPATCH_PARAMS_BINDING).
@group(0) @binding(31) var<storage, read> display: Display;

// Pixel `pixel` of a fixed-point buffer, `film` itself or the added one, at `scale`.
fn fixed_point_pixel(pixel: u32, own: bool, scale: f32) -> vec3<f32> {
    var v = vec3<f32>(0.0);
    for (var c = 0u; c < 3u; c++) {
        let i = pixel * FILM_WORDS + c * 2u;
        if own {
            v[c] = fixed_point_value(film[i], film[i + 1u]) * scale;
        } else {
            v[c] = fixed_point_value(splats[i], splats[i + 1u]) * scale;
        }
    }
    return v;
}

fn film_value(pixel: u32) -> vec3<f32> {
    if FIXED_POINT_FILM {
        var v = fixed_point_pixel(pixel, true, display.film_scale);
        if display.part_scale > 0.0 { v += fixed_point_pixel(display.part_first_pixel + pixel, true, display.part_scale); }
        if LIGHT_SPLATS { v += fixed_point_pixel(display.splat_first_pixel + pixel, false, display.splat_scale); }
        return v;
    }
    let n = display.samples + select(0u, 1u, pixel < display.sweep_pixels);
    let sum = vec3<f32>(bitcast<f32>(film[pixel * 4u]), bitcast<f32>(film[pixel * 4u + 1u]),
                        bitcast<f32>(film[pixel * 4u + 2u]));
    var v = sum / f32(max(n, 1u));
    if LIGHT_SPLATS { v += fixed_point_pixel(display.splat_first_pixel + pixel, false, display.splat_scale); }
    return v;
}

// Narkowicz's fit of the ACES filmic curve (2015), as in src/film.rs ToneCurve::Filmic.
fn filmic(x: vec3<f32>) -> vec3<f32> {
    return (x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14);
}

fn srgb_encode(linear: vec3<f32>) -> vec3<f32> {
    let v = clamp(linear, vec3<f32>(0.0), vec3<f32>(1.0));
    return select(1.055 * pow(v, vec3<f32>(1.0 / 2.4)) - 0.055, 12.92 * v, v <= vec3<f32>(0.0031308));
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let pixel = id.x + id.y * groups.x * 64u;
    if pixel >= display.width * display.height { return; }
    var v = max(film_value(pixel) * display.exposure_scale, vec3<f32>(0.0));
    if display.curve == 1u { v = filmic(v); }
    // A non-finite value (never expected: the film is guarded) shows as black, not as garbage.
    v = select(vec3<f32>(0.0), v, (v == v) & (v < vec3<f32>(3.0e38)));
    let xy = vec2<u32>(pixel % display.width, pixel / display.width);
    textureStore(image, xy, vec4<f32>(srgb_encode(v), 1.0));
}
