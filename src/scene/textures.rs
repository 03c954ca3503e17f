//! glTF textures: images decoded to 8-bit RGBA (PNG and JPEG, as glTF 2.0 allows), samplers
//! (wrap modes, nearest or linear) and KHR_texture_transform. Only images a material's base
//! color, metallic-roughness or emissive texture uses are decoded.

use super::{TextureImage, TextureRef, Wrap};
use anyhow::{bail, Context as _, Result};
use std::collections::HashMap;
use std::path::Path;

/// Most texels of one image (a 16k x 16k texture); larger images are refused.
const MAX_TEXELS: u64 = 1 << 28;

pub struct TextureLoader<'a> {
    base: &'a Path,
    buffers: &'a [gltf::buffer::Data],
    pub images: Vec<TextureImage>,
    /// glTF image index -> index into `images`.
    decoded: HashMap<usize, u32>,
}

fn wrap(mode: gltf::texture::WrappingMode) -> Wrap {
    match mode {
        gltf::texture::WrappingMode::ClampToEdge => Wrap::Clamp,
        gltf::texture::WrappingMode::MirroredRepeat => Wrap::Mirror,
        gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
    }
}

/// KHR_texture_transform's T * R * S as rows of a 2x3 map of (u, v, 1) (the extension's spec).
fn transform_rows(t: Option<gltf::texture::TextureTransform>) -> [[f32; 3]; 2] {
    let Some(t) = t else { return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] };
    let [ox, oy] = t.offset();
    let [sx, sy] = t.scale();
    let (sin, cos) = t.rotation().sin_cos();
    let rows = [[cos * sx, sin * sy, ox], [-sin * sx, cos * sy, oy]];
    if rows.iter().flatten().all(|v| v.is_finite()) {
        rows
    } else {
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    }
}

impl<'a> TextureLoader<'a> {
    pub fn new(base: &'a Path, buffers: &'a [gltf::buffer::Data]) -> Self {
        TextureLoader { base, buffers, images: Vec::new(), decoded: HashMap::new() }
    }

    /// The texture a material's texture info names, decoding its image on first use.
    pub fn reference(
        &mut self,
        texture: gltf::Texture,
        texcoord: u32,
        transform: Option<gltf::texture::TextureTransform>,
        what: &str,
        warnings: &mut Vec<String>,
    ) -> Result<TextureRef> {
        let texcoord = transform.as_ref().and_then(|t| t.tex_coord()).unwrap_or(texcoord);
        let texcoord = if texcoord > 1 {
            warnings.push(format!("{what}: TEXCOORD_{texcoord} is not supported; using TEXCOORD_0"));
            0
        } else {
            texcoord
        };
        let sampler = texture.sampler();
        let image = self.image(texture.source(), what)?;
        Ok(TextureRef {
            image,
            wrap: [wrap(sampler.wrap_s()), wrap(sampler.wrap_t())],
            nearest: sampler.mag_filter() == Some(gltf::texture::MagFilter::Nearest),
            texcoord,
            transform: transform_rows(transform),
        })
    }

    fn image(&mut self, image: gltf::Image, what: &str) -> Result<u32> {
        if let Some(&i) = self.decoded.get(&image.index()) {
            return Ok(i);
        }
        let name = image.name().map(str::to_string).unwrap_or_else(|| format!("image {}", image.index()));
        let context = || format!("{what}: cannot load {name}");
        let source = image.source();
        match &source {
            gltf::image::Source::View { view, mime_type } => {
                let buffer = &self.buffers[view.buffer().index()];
                if view.offset() + view.length() > buffer.len() {
                    bail!("{}: its buffer view {} runs past the end of its buffer", context(), view.index());
                }
                check_mime(mime_type).with_context(context)?;
            }
            gltf::image::Source::Uri { mime_type: Some(m), .. } => check_mime(m).with_context(context)?,
            gltf::image::Source::Uri { .. } => {}
        }
        let data = gltf::image::Data::from_source(source, Some(self.base), self.buffers)
            .map_err(|e| anyhow::anyhow!("{e} (vkmlt reads PNG and JPEG images)"))
            .with_context(context)?;
        if data.width as u64 * data.height as u64 > MAX_TEXELS || data.width == 0 || data.height == 0 {
            bail!("{}: {}x{} texels is outside 1..={MAX_TEXELS} texels", context(), data.width, data.height);
        }
        let rgba = to_rgba8(&data).with_context(context)?;
        let index = self.images.len() as u32;
        self.images.push(TextureImage { name, width: data.width, height: data.height, rgba });
        self.decoded.insert(image.index(), index);
        Ok(index)
    }
}

fn check_mime(mime: &str) -> Result<()> {
    match mime {
        "image/png" | "image/jpeg" => Ok(()),
        other => bail!("its format {other} is not supported (vkmlt reads image/png and image/jpeg)"),
    }
}

/// Any of the decoder's pixel formats as 8-bit RGBA (grey spread to RGB, opaque where no alpha).
fn to_rgba8(data: &gltf::image::Data) -> Result<Vec<u8>> {
    use gltf::image::Format;
    let p = &data.pixels;
    let from_u16 = |i: usize| (u16::from_le_bytes([p[2 * i], p[2 * i + 1]]) >> 8) as u8;
    let from_f32 = |i: usize| {
        let v = f32::from_le_bytes([p[4 * i], p[4 * i + 1], p[4 * i + 2], p[4 * i + 3]]);
        (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
    };
    let n = data.width as usize * data.height as usize;
    let (channels, read): (usize, &dyn Fn(usize) -> u8) = match data.format {
        Format::R8 => (1, &|i| p[i]),
        Format::R8G8 => (2, &|i| p[i]),
        Format::R8G8B8 => (3, &|i| p[i]),
        Format::R8G8B8A8 => (4, &|i| p[i]),
        Format::R16 => (1, &from_u16),
        Format::R16G16 => (2, &from_u16),
        Format::R16G16B16 => (3, &from_u16),
        Format::R16G16B16A16 => (4, &from_u16),
        Format::R32G32B32FLOAT => (3, &from_f32),
        Format::R32G32B32A32FLOAT => (4, &from_f32),
    };
    let bytes_per_channel = match data.format {
        Format::R16 | Format::R16G16 | Format::R16G16B16 | Format::R16G16B16A16 => 2,
        Format::R32G32B32FLOAT | Format::R32G32B32A32FLOAT => 4,
        _ => 1,
    };
    if p.len() < n * channels * bytes_per_channel {
        bail!("the decoded image is shorter than {}x{} texels", data.width, data.height);
    }
    let mut out = Vec::with_capacity(4 * n);
    for t in 0..n {
        let c = |k: usize| read(t * channels + k);
        out.extend_from_slice(&match channels {
            1 => [c(0), c(0), c(0), 255],
            2 => [c(0), c(0), c(0), c(1)],
            3 => [c(0), c(1), c(2), 255],
            _ => [c(0), c(1), c(2), c(3)],
        });
    }
    Ok(out)
}
