//! glTF textures: images decoded to 8-bit RGBA (PNG and JPEG, as glTF 2.0 allows), samplers
//! (wrap modes, nearest or linear) and KHR_texture_transform. Only images a material's base
//! color, metallic-roughness or emissive texture uses are decoded.

use super::files::{read_regular, SceneFiles, UriData};
use super::{TextureImage, TextureRef, Wrap};
use anyhow::{bail, Context as _, Result};
use std::collections::HashMap;

/// Most texels of one image (a 16k x 16k texture); larger images are refused.
const MAX_TEXELS: u64 = 1 << 28;
/// Longest side of an image, in texels.
const MAX_SIDE: u32 = 1 << 16;
/// Largest encoded image file, in bytes.
const MAX_IMAGE_FILE_BYTES: u64 = 1 << 30;

pub struct TextureLoader<'a> {
    files: &'a SceneFiles,
    buffers: &'a [Vec<u8>],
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
    pub fn new(files: &'a SceneFiles, buffers: &'a [Vec<u8>]) -> Self {
        TextureLoader { files, buffers, images: Vec::new(), decoded: HashMap::new() }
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
        let (bytes, mime) = self.encoded(&image).with_context(context)?;
        let rgba = decode(&bytes, mime.as_deref()).with_context(context)?;
        let index = self.images.len() as u32;
        self.images.push(TextureImage { name, width: rgba.width(), height: rgba.height(), rgba: rgba.into_raw() });
        self.decoded.insert(image.index(), index);
        Ok(index)
    }

    /// The encoded bytes of an image (its source was checked by `validate`) and its MIME type
    /// where the file gives one.
    fn encoded(&self, image: &gltf::Image) -> Result<(Vec<u8>, Option<String>)> {
        let what = format!("image {}", image.index());
        match image.source() {
            gltf::image::Source::View { view, mime_type } => {
                let range = view.offset()..view.offset() + view.length();
                let bytes = self.buffers[view.buffer().index()]
                    .get(range)
                    .with_context(|| format!("its buffer view {} runs past the end of its buffer", view.index()))?;
                Ok((bytes.to_vec(), Some(mime_type.to_string())))
            }
            gltf::image::Source::Uri { uri, mime_type } => match self.files.resolve(uri, &what)? {
                UriData::Inline { media_type, bytes } => {
                    let mime = mime_type.map(str::to_string).or((!media_type.is_empty()).then_some(media_type));
                    Ok((bytes, mime))
                }
                UriData::File(path) => {
                    Ok((read_regular(&path, MAX_IMAGE_FILE_BYTES, &what)?, mime_type.map(str::to_string)))
                }
            },
        }
    }
}

/// Decodes PNG or JPEG (by MIME type, else by the data's signature) within the texel limit.
fn decode(bytes: &[u8], mime: Option<&str>) -> Result<image::RgbaImage> {
    let format = match mime {
        Some("image/png") => image::ImageFormat::Png,
        Some("image/jpeg") => image::ImageFormat::Jpeg,
        Some(other) if other != "application/octet-stream" => {
            bail!("its format {other} is not supported (vkmlt reads image/png and image/jpeg)")
        }
        _ => match image::guess_format(bytes) {
            Ok(f @ (image::ImageFormat::Png | image::ImageFormat::Jpeg)) => f,
            _ => bail!("its data is neither PNG nor JPEG (vkmlt reads image/png and image/jpeg)"),
        },
    };
    let mut reader = image::ImageReader::with_format(std::io::Cursor::new(bytes), format);
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_SIDE);
    limits.max_image_height = Some(MAX_SIDE);
    // The decoded image at 16 bits per channel and its RGBA8 copy.
    limits.max_alloc = Some(MAX_TEXELS * 12);
    reader.limits(limits);
    let decoded = reader.decode().map_err(|e| anyhow::anyhow!("{e} (vkmlt reads PNG and JPEG images)"))?;
    if decoded.width() as u64 * decoded.height() as u64 > MAX_TEXELS || decoded.width() == 0 || decoded.height() == 0 {
        bail!("{}x{} texels is outside 1..={MAX_TEXELS} texels", decoded.width(), decoded.height());
    }
    Ok(decoded.to_rgba8())
}
