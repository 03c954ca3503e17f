// The fixed-point film: per pixel and channel a 64-bit sum as two u32 words (low, high), added
// to with integer atomics, so a film is the same whatever order its splats arrive in. Used by
// Metropolis (its whole film) and by bdpt (the light-tracing splats); the display kernel and
// src/film.rs (`fixed_point_sum`) decode it. Binding 16.

@group(0) @binding(16) var<storage, read_write> splat_film: array<atomic<u32>>;

// 2^24: film units per unit of the value given to `film_splat` times the caller's scale.
const FILM_SCALE: f32 = 16777216.0;
// Words per pixel: three channels of two words.
const FILM_WORDS: u32 = 6u;

// A value in units (finite, >= 0) as the two words (low, high) of a 64-bit integer: the
// fraction rounded up with probability `dither` in [0,1) (0.5 rounds to nearest; a uniform
// number makes the rounding unbiased). Past 2^52 units it is clipped there.
fn fixed_point_words(units: f32, dither: f32) -> vec2<u32> {
    let v = min(units, 4.5e15);
    if !(v > 0.0) { return vec2<u32>(0u); }
    let high = floor(v / 4294967296.0);
    let rest = v - high * 4294967296.0;
    let low = floor(rest + dither);
    if low >= 4294967296.0 { return vec2<u32>(0u, u32(high) + 1u); }
    return vec2<u32>(u32(low), u32(high));
}

// Adds `value` (finite, >= 0; in units of 1 / FILM_SCALE) to a pixel, rounded with `dither`
// (see fixed_point_words). A value past 2^52 units is clipped there, far beyond any sane splat.
fn film_splat(pixel: u32, value: vec3<f32>, dither: f32) {
    for (var c = 0u; c < 3u; c++) {
        let q = fixed_point_words(value[c] * FILM_SCALE, dither);
        let i = pixel * FILM_WORDS + c * 2u;
        var h = q.y;
        if q.x != 0u {
            let old = atomicAdd(&splat_film[i], q.x);
            if old > 0xffffffffu - q.x { h++; }
        }
        if h != 0u { atomicAdd(&splat_film[i + 1u], h); }
    }
}

// A channel's sum from its two words, in film units (to be multiplied by the film's scale).
fn fixed_point_value(low: u32, high: u32) -> f32 {
    return f32(high) * 4294967296.0 + f32(low);
}

// The pixel a film position in [0,1)^2 falls on, in an image of width x height pixels.
fn pixel_at(film: vec2<f32>, width: u32, height: u32) -> u32 {
    let x = min(u32(film.x * f32(width)), width - 1u);
    let y = min(u32(film.y * f32(height)), height - 1u);
    return y * width + x;
}
