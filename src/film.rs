//! Images: linear RGB pixels, written as OpenEXR (float32, with render metadata) and PNG previews,
//! each whole or not at all (`output::write_atomically`).

use crate::output::write_atomically;
use anyhow::{Context as _, Result};
use std::path::Path;

/// Fixed-point films (shaders/shared/film.wgsl): units per unit of the splatted value.
pub const FILM_SCALE: f64 = 16777216.0;
/// Words per pixel of a fixed-point film: per channel a 64-bit sum, low word first.
pub const FILM_WORDS: usize = 6;

/// A channel's 64-bit sum of a fixed-point film, in film units, from its (low, high) words.
pub fn fixed_point_words_sum(low: u32, high: u32) -> u64 {
    (high as u64) << 32 | low as u64
}

/// `fixed_point_words_sum` as a float.
pub fn fixed_point_sum(low: u32, high: u32) -> f64 {
    fixed_point_words_sum(low, high) as f64
}

/// Linear RGB pixels, row-major from the top-left.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<[f32; 3]>,
}

impl Image {
    /// Mean over pixels of the Rec. 709 luminance.
    pub fn mean_luminance(&self) -> f64 {
        self.pixels.iter().map(|p| luminance(*p)).sum::<f64>() / self.pixels.len().max(1) as f64
    }

    pub fn is_finite(&self) -> bool {
        self.pixels.iter().all(|p| p.iter().all(|c| c.is_finite()))
    }

    pub fn write_exr(&self, path: &Path, metadata: &[(String, String)]) -> Result<()> {
        use exr::prelude::*;
        let (w, h) = (self.width as usize, self.height as usize);
        let channels = SpecificChannels::rgb(|pos: Vec2<usize>| {
            let p = self.pixels[pos.y() * w + pos.x()];
            (p[0], p[1], p[2])
        });
        let layer = Layer::new((w, h), LayerAttributes::named("rgb"), Encoding::SMALL_LOSSLESS, channels);
        let mut image = exr::image::Image::from_layer(layer);
        add_header(&mut image.attributes, metadata);
        write_atomically(path, |tmp| image.write().to_file(tmp).map_err(anyhow::Error::from))
    }

    /// Reads the RGB channels of the first layer of an OpenEXR file.
    pub fn read_exr(path: &Path) -> Result<Self> {
        use exr::prelude::*;
        let image = read_first_rgba_layer_from_file(
            path,
            |size, _| (size.width(), vec![[0f32; 3]; size.width() * size.height()]),
            |(w, px): &mut (usize, Vec<[f32; 3]>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                px[pos.y() * *w + pos.x()] = [r, g, b];
            },
        )
        .with_context(|| format!("cannot read OpenEXR image {}", path.display()))?;
        let size = image.layer_data.size;
        Ok(Self {
            width: size.width() as u32,
            height: size.height() as u32,
            pixels: image.layer_data.channel_data.pixels.1,
        })
    }

    /// The `vkmlt.*` text attributes of an OpenEXR file, without the prefix, sorted by key.
    pub fn read_exr_metadata(path: &Path) -> Result<Vec<(String, String)>> {
        use exr::meta::attribute::AttributeValue;
        let meta = exr::meta::MetaData::read_from_file(path, false)
            .with_context(|| format!("cannot read OpenEXR header of {}", path.display()))?;
        let mut out = Vec::new();
        for header in &meta.headers {
            // A single-layer file has one header: readers report its attributes as the layer's.
            for (key, value) in header.shared_attributes.other.iter().chain(&header.own_attributes.other) {
                if let (Some(k), AttributeValue::Text(t)) = (key.to_string().strip_prefix("vkmlt."), value) {
                    out.push((k.to_string(), t.to_string()));
                }
            }
        }
        out.sort();
        Ok(out)
    }

    /// An 8-bit sRGB preview: each channel times 2^exposure, through `curve`, clipped to [0,1].
    pub fn write_png(&self, path: &Path, exposure: f32, curve: ToneCurve) -> Result<()> {
        let scale = exposure.exp2();
        let mut bytes = Vec::with_capacity(self.pixels.len() * 3);
        for p in &self.pixels {
            for c in p {
                bytes.push((srgb_encode(curve.apply(c * scale)) * 255.0 + 0.5) as u8);
            }
        }
        crate::output::write_rgb8_png(path, self.width, self.height, &bytes)
    }
}

/// Adds `metadata` to an EXR header as `vkmlt.KEY` text attributes (non-ASCII as '?').
pub fn add_header(attributes: &mut exr::meta::header::ImageAttributes, metadata: &[(String, String)]) {
    use exr::meta::attribute::{AttributeValue, Text};
    for (key, value) in metadata {
        let text = |s: &str| {
            Text::new_or_none(s).unwrap_or_else(|| Text::new_or_panic(s.replace(|c: char| !c.is_ascii(), "?")))
        };
        attributes.other.insert(text(&format!("vkmlt.{key}")), AttributeValue::Text(text(value)));
    }
}

/// How linear values (after exposure) map to the display's [0,1].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum ToneCurve {
    /// The value itself, clipped at 1.
    #[default]
    Linear,
    /// Narkowicz's fit of the ACES filmic curve (2015): highlights roll off instead of clipping.
    Filmic,
}

impl ToneCurve {
    /// The curve's index in shaders/view_tonemap.wgsl.
    pub fn index(self) -> u32 {
        self as u32
    }

    pub fn apply(self, x: f32) -> f32 {
        match self {
            ToneCurve::Linear => x,
            ToneCurve::Filmic => {
                let x = x.max(0.0);
                (x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14)
            }
        }
    }
}

pub fn luminance(p: [f32; 3]) -> f64 {
    0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64
}

/// The sRGB transfer function of a linear value, clipped to [0,1] (NaN maps to 0).
pub fn srgb_encode(linear: f32) -> f32 {
    let v = if linear.is_nan() { 0.0 } else { linear.clamp(0.0, 1.0) };
    if v <= 0.0031308 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}
