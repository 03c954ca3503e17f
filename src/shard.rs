//! Renders split over devices and hosts (`vkmlt render --shard I/N`) and put back together
//! (`vkmlt merge`).
//!
//! What a shard renders:
//! - pt, bdpt: its contiguous share of the samples per pixel (sample indices key the random
//!   numbers, so the shards' samples are exactly the unsharded render's). The light-tracing
//!   splats are fixed point and add exactly; the float sums add up to rounding.
//! - mlt: its share of the chains and of the bootstrap, as an independent Metropolis render with
//!   its own seed (`Shard::seed`): chains start from, and restart from, their own shard's
//!   bootstrap. One render's chains all resample from one bootstrap and its per-length weights
//!   pool every chain's large steps, which no shard can know without the others, so the merge is
//!   the chain-weighted mean of the shards' images, each an unbiased estimate of the whole.
//!
//! A partial is an EXR whose RGB is the shard's own image (viewable) and whose extra channels
//! hold the raw sums the merge adds, with the settings every shard must share in its header.

use crate::film::{fixed_point_sum, fixed_point_words_sum, Image, FILM_SCALE, FILM_WORDS};
use crate::mlt::MltSettings;
use crate::output::write_atomically;
use anyhow::{bail, Context as _, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Shard `index` of `count` (0 <= index < count); `Shard::WHOLE` is an unsharded render.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
}

/// Most shards of one render (a merge opens every partial).
pub const MAX_SHARDS: u32 = 65536;

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// `I/N`, as `--shard` takes it.
    pub fn parse(s: &str) -> Result<Shard, String> {
        let (i, n) = s.split_once('/').ok_or_else(|| format!("expected I/N (e.g. 0/4), got '{s}'"))?;
        let parse = |x: &str| x.trim().parse::<u32>().map_err(|e| format!("'{x}': {e}"));
        let (index, count) = (parse(i)?, parse(n)?);
        if count == 0 || count > MAX_SHARDS || index >= count {
            return Err(format!("shard {index}/{count}: need 0 <= I < N <= {MAX_SHARDS}"));
        }
        Ok(Shard { index, count })
    }

    /// This shard's part [start, end) of `total` items: contiguous, in shard order, sizes that
    /// differ by at most one.
    pub fn range(&self, total: u64) -> (u64, u64) {
        let part = |i: u64| (total as u128 * i as u128 / self.count as u128) as u64;
        (part(self.index as u64), part(self.index as u64 + 1))
    }

    /// Every shard of a split of `total` items gets at least one: N <= total.
    pub fn check_split(&self, total: u64, what: &str) -> Result<(), String> {
        if self.count as u64 > total {
            return Err(format!("a render of {total} {what} splits into at most {total} shards, not {}", self.count));
        }
        Ok(())
    }

    pub fn share(&self, total: u64) -> u64 {
        let (start, end) = self.range(total);
        end - start
    }

    /// The seed of a Metropolis shard's own render: the render's seed for shard 0 (so that
    /// `0/1` is the unsharded render), a different one for each other index.
    pub fn seed(&self, seed: u32) -> u32 {
        seed ^ self.index.wrapping_mul(0x9e37_79b9)
    }

    pub fn label(&self) -> String {
        format!("{}/{}", self.index, self.count)
    }

    /// A Metropolis shard's settings: its share of the whole render's chains and bootstrap; the
    /// rest as the whole render's (the restart interval stays in iterations, so every shard's
    /// chains restart together and keep the whole render's mutations per bootstrap path).
    pub fn mlt_settings(&self, whole: &MltSettings) -> Result<MltSettings, String> {
        let share = |total: u32, what: &str| {
            self.check_split(total as u64, what)?;
            Ok::<u32, String>(self.share(total as u64) as u32)
        };
        Ok(MltSettings {
            chains: share(whole.chains, "chains")?,
            bootstrap: share(whole.bootstrap, "bootstrap paths")?,
            ..whole.clone()
        })
    }
}

/// bdpt's light-tracing splats: a fixed-point film and what decodes it.
#[derive(Clone, Debug, PartialEq)]
pub struct Splats {
    pub words: Vec<[u32; FILM_WORDS]>,
    /// Light subpaths traced (one per camera sample).
    pub light_paths: u64,
    /// Values were multiplied by this before the film's scale.
    pub value_scale: f32,
}

/// Metropolis on the bidirectional sampler: direct emission (the short paths rendered apart from
/// the chains, a fixed-point film), and the scale to pixel values.
#[derive(Clone, Debug, PartialEq)]
pub struct DirectFilm {
    pub words: Vec<[u32; FILM_WORDS]>,
    pub scale: f64,
}

/// The raw sums behind an image, which shards of one render add.
#[derive(Clone, Debug, PartialEq)]
pub enum PartialFilm {
    /// pt, bdpt: per pixel the float sums of `samples` samples, and bdpt's splats.
    Samples { sums: Vec<[f32; 3]>, samples: u32, splats: Option<Splats> },
    /// mlt: the fixed-point splat film, its scale to pixel values, the mutations behind it, and
    /// direct emission where the chains leave the short paths to it.
    Chains { words: Vec<[u32; FILM_WORDS]>, scale: f64, mutations: u64, direct: Option<DirectFilm> },
}

/// A splat film's scale from film units to pixel values: each light subpath is an estimate of
/// the whole image, so pixels / light paths.
pub fn splat_scale(light_paths: u64, value_scale: f32, pixels: u64) -> f64 {
    let per_pixel = light_paths as f64 / pixels as f64;
    if light_paths > 0 {
        1.0 / (FILM_SCALE * value_scale as f64 * per_pixel)
    } else {
        0.0
    }
}

/// A pixel's mean from its float sum over `samples` samples.
pub fn sample_mean(sum: [f32; 3], samples: u32) -> [f32; 3] {
    let scale = 1.0 / samples.max(1) as f32;
    sum.map(|c| c * scale)
}

/// Adds a pixel's light-tracing splats (six film words) at `scale`.
pub fn add_splats(p: &mut [f32; 3], words: &[u32], scale: f64) {
    for (c, v) in p.iter_mut().enumerate() {
        *v += (fixed_point_sum(words[2 * c], words[2 * c + 1]) * scale) as f32;
    }
}

/// A Metropolis pixel from its six film words at `scale`.
pub fn chain_pixel(words: &[u32], scale: f64) -> [f32; 3] {
    [0, 1, 2].map(|c| (fixed_point_sum(words[2 * c], words[2 * c + 1]) * scale) as f32)
}

/// Channel c of a fixed-point pixel as its 64-bit sum.
fn channel_sum(w: &[u32; FILM_WORDS], c: usize) -> u64 {
    fixed_point_words_sum(w[2 * c], w[2 * c + 1])
}

fn set_channel_sum(w: &mut [u32; FILM_WORDS], c: usize, sum: u64) {
    w[2 * c] = sum as u32;
    w[2 * c + 1] = (sum >> 32) as u32;
}

/// Sums of fixed-point films, per word pair a 64-bit sum; an overflow is an error.
fn add_words(into: &mut [[u32; FILM_WORDS]], from: &[[u32; FILM_WORDS]]) -> Result<()> {
    for (a, b) in into.iter_mut().zip(from) {
        for c in 0..3 {
            let sum =
                channel_sum(a, c).checked_add(channel_sum(b, c)).context("a fixed-point film sum overflows 64 bits")?;
            set_channel_sum(a, c, sum);
        }
    }
    Ok(())
}

/// Adds `from` times `weight` (in [0, 1]) to `into`, per word pair a 64-bit sum rounded to the
/// nearest unit (Metropolis' bootstrap film of the epoch in progress, see src/mlt/lengths.rs).
pub fn add_scaled_words(into: &mut [[u32; FILM_WORDS]], from: &[[u32; FILM_WORDS]], weight: f64) {
    for (a, b) in into.iter_mut().zip(from) {
        for c in 0..3 {
            let sum = channel_sum(a, c).saturating_add((channel_sum(b, c) as f64 * weight).round() as u64);
            set_channel_sum(a, c, sum);
        }
    }
}

impl PartialFilm {
    /// The work behind the sums: samples per pixel, or mutations.
    pub fn work(&self) -> u64 {
        match self {
            PartialFilm::Samples { samples, .. } => *samples as u64,
            PartialFilm::Chains { mutations, .. } => *mutations,
        }
    }

    /// The image these sums make (what the integrator that made them shows).
    pub fn image(&self, width: u32, height: u32) -> Image {
        let pixels = match self {
            PartialFilm::Samples { sums, samples, splats } => {
                let mut pixels: Vec<[f32; 3]> = sums.iter().map(|s| sample_mean(*s, *samples)).collect();
                if let Some(sp) = splats {
                    let scale = splat_scale(sp.light_paths, sp.value_scale, width as u64 * height as u64);
                    for (p, w) in pixels.iter_mut().zip(&sp.words) {
                        add_splats(p, w, scale);
                    }
                }
                pixels
            }
            PartialFilm::Chains { words, scale, direct, .. } => {
                let mut pixels: Vec<[f32; 3]> = words.iter().map(|w| chain_pixel(w, *scale)).collect();
                if let Some(d) = direct {
                    for (p, w) in pixels.iter_mut().zip(&d.words) {
                        add_splats(p, w, d.scale);
                    }
                }
                pixels
            }
        };
        Image { width, height, pixels }
    }
}

/// The merged image of shards' films, in shard order (the caller sorts them, so the order the
/// files were named in does not matter).
fn merge_films(films: &[&PartialFilm], width: u32, height: u32) -> Result<Image> {
    let pixels = width as usize * height as usize;
    match films[0] {
        PartialFilm::Samples { splats, .. } => {
            // Float sums in f64, rounded once: equal to the unsharded render's sequential f32
            // sums to within their own rounding (see tests/gpu/shard.rs for the bound).
            let mut sums = vec![[0f64; 3]; pixels];
            let mut samples = 0u32;
            let mut merged_splats = splats.as_ref().map(|sp| Splats {
                words: vec![[0; FILM_WORDS]; pixels],
                light_paths: 0,
                value_scale: sp.value_scale,
            });
            for film in films {
                let PartialFilm::Samples { sums: s, samples: n, splats } = film else {
                    bail!("shards of different integrators")
                };
                for (a, b) in sums.iter_mut().zip(s) {
                    for c in 0..3 {
                        a[c] += b[c] as f64;
                    }
                }
                samples = samples.checked_add(*n).context("more than 2^32 samples per pixel")?;
                match (&mut merged_splats, splats) {
                    (Some(m), Some(sp)) if sp.value_scale == m.value_scale => {
                        add_words(&mut m.words, &sp.words)?;
                        m.light_paths += sp.light_paths;
                    }
                    (None, None) => {}
                    _ => bail!("the shards' light-tracing films differ in kind or scale"),
                }
            }
            let sums = sums.iter().map(|s| s.map(|c| c as f32)).collect();
            Ok(PartialFilm::Samples { sums, samples, splats: merged_splats }.image(width, height))
        }
        PartialFilm::Chains { .. } => {
            let total: u64 = films.iter().map(|f| f.work()).sum();
            let mut out = vec![[0f64; 3]; pixels];
            for film in films {
                let PartialFilm::Chains { mutations, .. } = film else { bail!("shards of different integrators") };
                // Each shard's image is an estimate of the whole; weighted by its mutations.
                let weight = *mutations as f64 / total.max(1) as f64;
                for (p, q) in out.iter_mut().zip(film.image(width, height).pixels) {
                    for c in 0..3 {
                        p[c] += q[c] as f64 * weight;
                    }
                }
            }
            Ok(Image { width, height, pixels: out.iter().map(|p| p.map(|c| c as f32)).collect() })
        }
    }
}

/// A shard's output: its film, the settings every shard of the render shares (`settings`,
/// compared key by key), and what the EXR header records of the shard alone.
#[derive(Clone, Debug)]
pub struct Partial {
    pub shard: Shard,
    pub width: u32,
    pub height: u32,
    pub film: PartialFilm,
    /// Settings that must match across shards: scene hash, integrator, size, seed, counts...
    pub settings: Vec<(String, String)>,
    /// The rest of the header (seconds, device, b...), kept as it was.
    pub metadata: Vec<(String, String)>,
}

const SETTING: &str = "setting.";
const CHANNELS: [&str; 3] = ["R", "G", "B"];

fn word_channels(prefix: &str) -> Vec<String> {
    CHANNELS.iter().flat_map(|c| [format!("{prefix}.{c}.lo"), format!("{prefix}.{c}.hi")]).collect()
}

impl Partial {
    /// Writes the partial EXR (whole or not at all): RGB the shard's image, then the raw sums.
    pub fn write(&self, path: &Path) -> Result<()> {
        use exr::prelude::{AnyChannel, AnyChannels, Encoding, FlatSamples, Layer, LayerAttributes, WritableImage};
        let image = self.film.image(self.width, self.height);
        let mut channels: Vec<AnyChannel<FlatSamples>> = Vec::new();
        let mut f32s = |name: &str, values: Vec<f32>| channels.push(AnyChannel::new(name, FlatSamples::F32(values)));
        for c in 0..3 {
            f32s(CHANNELS[c], image.pixels.iter().map(|p| p[c]).collect());
        }
        let words = |prefix: &str, w: &[[u32; FILM_WORDS]], channels: &mut Vec<AnyChannel<FlatSamples>>| {
            for (k, name) in word_channels(prefix).iter().enumerate() {
                channels.push(AnyChannel::new(name.as_str(), FlatSamples::U32(w.iter().map(|p| p[k]).collect())));
            }
        };
        let mut header = vec![("shard".to_string(), self.shard.label())];
        match &self.film {
            PartialFilm::Samples { sums, samples, splats } => {
                for c in 0..3 {
                    channels.push(AnyChannel::new(
                        format!("sum.{}", CHANNELS[c]).as_str(),
                        FlatSamples::F32(sums.iter().map(|p| p[c]).collect()),
                    ));
                }
                header.push(("partial.samples".into(), samples.to_string()));
                if let Some(sp) = splats {
                    words("splat", &sp.words, &mut channels);
                    header.push(("partial.light_paths".into(), sp.light_paths.to_string()));
                    header.push(("partial.splat_value_scale".into(), format!("{:08x}", sp.value_scale.to_bits())));
                }
            }
            PartialFilm::Chains { words: w, scale, mutations, direct } => {
                words("film", w, &mut channels);
                header.push(("partial.film_scale".into(), format!("{:016x}", scale.to_bits())));
                header.push(("partial.mutations".into(), mutations.to_string()));
                if let Some(d) = direct {
                    words("direct", &d.words, &mut channels);
                    header.push(("partial.direct_scale".into(), format!("{:016x}", d.scale.to_bits())));
                }
            }
        }
        header.extend(self.settings.iter().map(|(k, v)| (format!("{SETTING}{k}"), v.clone())));
        header.extend(self.metadata.iter().cloned());
        let size = (self.width as usize, self.height as usize);
        let layer = Layer::new(
            size,
            LayerAttributes::named("rgb"),
            Encoding::SMALL_LOSSLESS,
            AnyChannels::sort(channels.into()),
        );
        let mut exr_image = exr::image::Image::from_layer(layer);
        crate::film::add_header(&mut exr_image.attributes, &header);
        write_atomically(path, |tmp| exr_image.write().to_file(tmp).map_err(anyhow::Error::from))
    }

    /// Reads a partial EXR; an EXR that is not one (no `vkmlt.shard`) is an error naming it.
    pub fn read(path: &Path) -> Result<Partial> {
        Self::read_inner(path).with_context(|| format!("{} is not a readable vkmlt partial render", path.display()))
    }

    fn read_inner(path: &Path) -> Result<Partial> {
        use exr::prelude::{read_first_flat_layer_from_file, FlatSamples};
        let header: BTreeMap<String, String> = crate::film::Image::read_exr_metadata(path)?.into_iter().collect();
        let shard = header.get("shard").context("no vkmlt.shard attribute: not written by `vkmlt render --shard`")?;
        let shard = Shard::parse(shard).map_err(anyhow::Error::msg)?;
        let exr_image = read_first_flat_layer_from_file(path)?;
        let layer = &exr_image.layer_data;
        let (width, height) = (layer.size.width() as u32, layer.size.height() as u32);
        let channel = |name: &str| -> Result<&FlatSamples> {
            let c = layer.channel_data.list.iter().find(|c| c.name.to_string() == name);
            Ok(&c.with_context(|| format!("no channel {name}"))?.sample_data)
        };
        let floats = |prefix: &str| -> Result<Vec<[f32; 3]>> {
            let mut out = vec![[0f32; 3]; width as usize * height as usize];
            for (c, name) in CHANNELS.iter().enumerate() {
                let FlatSamples::F32(values) = channel(&format!("{prefix}.{name}"))? else {
                    bail!("channel {prefix}.{name} is not float32")
                };
                out.iter_mut().zip(values).for_each(|(p, v)| p[c] = *v);
            }
            Ok(out)
        };
        let words = |prefix: &str| -> Result<Vec<[u32; FILM_WORDS]>> {
            let mut out = vec![[0u32; FILM_WORDS]; width as usize * height as usize];
            for (k, name) in word_channels(prefix).iter().enumerate() {
                let FlatSamples::U32(values) = channel(name)? else { bail!("channel {name} is not uint32") };
                out.iter_mut().zip(values).for_each(|(p, v)| p[k] = *v);
            }
            Ok(out)
        };
        let field =
            |key: &str| -> Result<&String> { header.get(key).with_context(|| format!("no vkmlt.{key} attribute")) };
        let number = |key: &str| -> Result<u64> { field(key)?.parse::<u64>().with_context(|| format!("vkmlt.{key}")) };
        let bits = |key: &str| -> Result<u64> {
            u64::from_str_radix(field(key)?, 16).with_context(|| format!("vkmlt.{key} is not hexadecimal"))
        };
        let film = if header.contains_key("partial.mutations") {
            let direct = match header.contains_key("partial.direct_scale") {
                false => None,
                true => {
                    Some(DirectFilm { words: words("direct")?, scale: f64::from_bits(bits("partial.direct_scale")?) })
                }
            };
            PartialFilm::Chains {
                words: words("film")?,
                scale: f64::from_bits(bits("partial.film_scale")?),
                mutations: number("partial.mutations")?,
                direct,
            }
        } else {
            let splats = match header.contains_key("partial.light_paths") {
                false => None,
                true => Some(Splats {
                    words: words("splat")?,
                    light_paths: number("partial.light_paths")?,
                    value_scale: f32::from_bits(bits("partial.splat_value_scale")? as u32),
                }),
            };
            let samples = u32::try_from(number("partial.samples")?).context("vkmlt.partial.samples")?;
            PartialFilm::Samples { sums: floats("sum")?, samples, splats }
        };
        let settings =
            header.iter().filter_map(|(k, v)| Some((k.strip_prefix(SETTING)?.to_string(), v.clone()))).collect();
        let metadata = header
            .iter()
            .filter(|(k, _)| !k.starts_with(SETTING) && !k.starts_with("partial.") && *k != "shard")
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        Ok(Partial { shard, width, height, film, settings, metadata })
    }
}

/// What a merge made: the image, its header, and the shard indices that were missing.
pub struct Merged {
    pub image: Image,
    pub metadata: Vec<(String, String)>,
    pub missing: Vec<u32>,
}

/// Merges partials read from `paths` (any order). Refuses shards of different renders (naming
/// the files and the setting), duplicate indices and, unless `allow_partial`, missing ones.
pub fn merge(paths: &[PathBuf], allow_partial: bool) -> Result<Merged> {
    if paths.is_empty() {
        bail!("no partial renders to merge");
    }
    let mut parts: Vec<(PathBuf, Partial)> =
        paths.iter().map(|p| Ok((p.clone(), Partial::read(p)?))).collect::<Result<_>>()?;
    parts.sort_by_key(|(_, p)| p.shard.index);
    let (first_path, first) = &parts[0];
    let count = first.shard.count;
    for (path, p) in &parts[1..] {
        let names = format!("{} and {}", first_path.display(), path.display());
        if p.shard.count != count {
            bail!("{names} are shards of {} and of {} parts", count, p.shard.count);
        }
        if (p.width, p.height) != (first.width, first.height) {
            bail!("{names} have different sizes: {}x{} and {}x{}", first.width, first.height, p.width, p.height);
        }
        let a: BTreeMap<_, _> = first.settings.iter().cloned().collect();
        let b: BTreeMap<_, _> = p.settings.iter().cloned().collect();
        let hash = "scene_hash".to_string();
        if a.get(&hash) != b.get(&hash) {
            bail!("{names} render different scenes (their scene hashes differ)");
        }
        for key in a.keys().chain(b.keys()) {
            let (x, y) = (a.get(key), b.get(key));
            if x != y {
                let show = |v: Option<&String>| v.map_or("(none)".to_string(), |v| format!("'{v}'"));
                bail!("{names} are not shards of one render: {key} is {} and {}", show(x), show(y));
            }
        }
    }
    for pair in parts.windows(2) {
        if pair[0].1.shard.index == pair[1].1.shard.index {
            bail!("{} and {} are both shard {}", pair[0].0.display(), pair[1].0.display(), pair[0].1.shard.label());
        }
    }
    let present: Vec<u32> = parts.iter().map(|(_, p)| p.shard.index).collect();
    let missing: Vec<u32> = (0..count).filter(|i| !present.contains(i)).collect();
    if !missing.is_empty() && !allow_partial {
        let list: Vec<String> = missing.iter().map(|i| format!("{i}/{count}")).collect();
        bail!(
            "shards {} are missing ({} of {count} given); --allow-partial merges what is there",
            list.join(", "),
            parts.len()
        );
    }
    let films: Vec<&PartialFilm> = parts.iter().map(|(_, p)| &p.film).collect();
    let image = merge_films(&films, first.width, first.height)?;
    let mut metadata = first.settings.clone();
    metadata.push(("merged_shards".into(), format!("{} of {count}", parts.len())));
    if !missing.is_empty() {
        let list: Vec<String> = missing.iter().map(|i| i.to_string()).collect();
        metadata.push(("missing_shards".into(), list.join(",")));
    }
    metadata.extend(merged_counts(&parts));
    Ok(Merged { image, metadata, missing })
}

/// The merged render's totals, from the shards' headers.
fn merged_counts(parts: &[(PathBuf, Partial)]) -> Vec<(String, String)> {
    let get =
        |p: &Partial, key: &str| p.metadata.iter().find(|(k, _)| k == key).and_then(|(_, v)| v.parse::<f64>().ok());
    let sum = |key: &str| parts.iter().filter_map(|(_, p)| get(p, key)).sum::<f64>();
    let mut out = vec![("seconds_all_shards".into(), format!("{:.3}", sum("seconds")))];
    let total: u64 = parts.iter().map(|(_, p)| p.film.work()).sum();
    match &parts[0].1.film {
        PartialFilm::Samples { .. } => out.push(("samples_per_pixel".into(), total.to_string())),
        PartialFilm::Chains { .. } => {
            // b of the merge: the shards' b weighted as their images are; their errors are
            // independent.
            let (mut b, mut variance) = (0.0, 0.0);
            for (_, p) in parts {
                let w = p.film.work() as f64 / total.max(1) as f64;
                b += w * get(p, "b").unwrap_or(0.0);
                variance += (w * get(p, "b_standard_error").unwrap_or(0.0)).powi(2);
            }
            out.push(("mutations".into(), format!("{total}")));
            out.push(("chains".into(), format!("{}", sum("chains"))));
            out.push(("b".into(), format!("{b:.6e}")));
            out.push(("b_standard_error".into(), format!("{:.3e}", variance.sqrt())));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_refuse_what_is_not_one() {
        assert_eq!(Shard::parse("2/7"), Ok(Shard { index: 2, count: 7 }));
        assert_eq!(Shard::parse(" 0 / 1 "), Ok(Shard::WHOLE));
        for bad in ["7/7", "1/0", "3", "-1/2", "a/b", "0/70000"] {
            assert!(Shard::parse(bad).is_err(), "{bad} parsed");
        }
    }

    #[test]
    fn shard_ranges_cover_the_whole_once_and_differ_by_at_most_one() {
        for count in [1u32, 2, 3, 7, 64] {
            for total in [0u64, 1, 6, 7, 64, 1000, u32::MAX as u64] {
                let mut next = 0;
                for index in 0..count {
                    let (start, end) = Shard { index, count }.range(total);
                    assert_eq!(start, next, "{index}/{count} of {total}");
                    assert!(end - start == total / count as u64 || end - start == total / count as u64 + 1);
                    next = end;
                }
                assert_eq!(next, total);
            }
        }
    }

    #[test]
    fn shard_zero_keeps_the_seed_and_others_change_it() {
        assert_eq!(Shard::WHOLE.seed(12345), 12345);
        assert_eq!(Shard { index: 0, count: 5 }.seed(7), 7);
        let seeds: std::collections::BTreeSet<u32> = (0..64).map(|index| Shard { index, count: 64 }.seed(7)).collect();
        assert_eq!(seeds.len(), 64);
    }

    #[test]
    fn fixed_point_films_add_exactly_and_refuse_an_overflow() {
        let split = |v: u64| [v as u32, (v >> 32) as u32, 0, 0, 0, 0];
        let mut a = vec![split(u32::MAX as u64 + 5)];
        add_words(&mut a, &[split(u32::MAX as u64)]).unwrap();
        assert_eq!(a[0], split(2 * u32::MAX as u64 + 5));
        assert!(add_words(&mut a, &[split(u64::MAX)]).is_err());
    }
}
