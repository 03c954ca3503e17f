//! Output files: checked before a command does any work (so a render never ends in an error
//! about its output), and written whole or not at all.
//!
//! A file is written to a temporary name beside its target and renamed onto it, so a reader
//! never sees half a file and an old file is replaced only by a whole new one. Temporaries are
//! named `.NAME.PID.tmp`; one left by a killed process is removed by the next write of NAME.

use anyhow::{bail, Context as _, Result};
use std::path::{Path, PathBuf};

/// What an output file holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Exr,
    Png,
    Csv,
}

impl Format {
    fn extension(self) -> &'static str {
        match self {
            Format::Exr => "exr",
            Format::Png => "png",
            Format::Csv => "csv",
        }
    }

    fn name(self) -> &'static str {
        match self {
            Format::Exr => "OpenEXR",
            Format::Png => "PNG",
            Format::Csv => "CSV",
        }
    }
}

/// Extensions of formats an output must not be named with unless it holds that format: viewers
/// open a file by its name's extension (an `-o out.jpg` held OpenEXR). Names with other or no
/// extensions are the user's to choose.
const KNOWN_EXTENSIONS: &[&str] =
    &["exr", "png", "jpg", "jpeg", "tif", "tiff", "hdr", "bmp", "gif", "webp", "ppm", "csv", "svg", "json", "txt"];

/// An output whose name's extension is that of another known format is an error.
fn check_extension(path: &Path, format: Format) -> Result<()> {
    let Some(ext) = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase) else {
        return Ok(());
    };
    if ext != format.extension() && KNOWN_EXTENSIONS.contains(&ext.as_str()) {
        let hint = if format == Format::Exr { "; --png adds a PNG preview" } else { "" };
        bail!("is named .{ext} but would hold {} (name it .{}{hint})", format.name(), format.extension());
    }
    Ok(())
}

/// Checks, before any work, that each of `outputs` can be written: its directory exists and is
/// writable, it is not an existing non-regular file (a device, a FIFO, a directory), its name's
/// extension is not another format's, and it is none of `inputs` and no other output. Each
/// output comes with the option that names it (e.g. "-o") and its format; outputs not asked
/// for are `None`.
pub fn check_outputs(inputs: &[&Path], outputs: &[(&str, Format, Option<&Path>)]) -> Result<()> {
    let mut seen: Vec<(PathBuf, String)> = Vec::new();
    for input in inputs {
        seen.push((identity(input)?, format!("the input {}", input.display())));
    }
    for (what, format, path) in outputs.iter().filter_map(|&(w, f, p)| Some((w, f, p?))) {
        let label = format!("{what} {}", path.display());
        let id = identity(path).with_context(|| label.clone())?;
        if let Some((_, other)) = seen.iter().find(|(p, _)| *p == id) {
            bail!("{label} is the same file as {other}: refusing to overwrite it");
        }
        check_extension(path, format).with_context(|| label.clone())?;
        check_target(path).with_context(|| label.clone())?;
        probe_directory(path).with_context(|| label.clone())?;
        seen.push((id, label));
    }
    Ok(())
}

/// A path's file, for comparing names: the canonical path where it exists, else its canonical
/// directory joined with its name.
fn identity(path: &Path) -> Result<PathBuf> {
    if let Ok(p) = path.canonicalize() {
        return Ok(p);
    }
    let name = path.file_name().with_context(|| format!("{} is not a file path", path.display()))?;
    let dir = directory_of(path);
    let dir = dir.canonicalize().with_context(|| format!("directory {} does not exist", dir.display()))?;
    Ok(dir.join(name))
}

fn directory_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// An existing target must be a regular file: renaming onto a device would replace the device.
fn check_target(path: &Path) -> Result<()> {
    match std::fs::metadata(path) {
        Ok(meta) if !meta.is_file() => bail!("exists and is not a regular file"),
        _ => Ok(()),
    }
}

/// The directory exists and a file can be created in it.
fn probe_directory(path: &Path) -> Result<()> {
    let dir = directory_of(path);
    if !dir.is_dir() {
        bail!("directory {} does not exist", dir.display());
    }
    let probe = dir.join(format!(".vkmlt-probe.{}.tmp", std::process::id()));
    std::fs::File::create(&probe).with_context(|| format!("cannot create files in directory {}", dir.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Runs `write` on a temporary path in the target's directory, then renames it onto `path`.
pub fn write_atomically(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let name = path.file_name().with_context(|| format!("{} is not a file path", path.display()))?;
    let name = name.to_string_lossy();
    let dir = directory_of(path);
    if !dir.is_dir() {
        bail!("cannot write {}: directory {} does not exist", path.display(), dir.display());
    }
    check_target(path).with_context(|| format!("cannot write {}", path.display()))?;
    remove_stale_temporaries(&dir, &name);
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = write(&tmp).and_then(|_| std::fs::rename(&tmp, path).map_err(anyhow::Error::from));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("cannot write {}", path.display()))
}

/// Writes 8-bit sRGB RGB pixels (`width` x `height`, rows top to bottom) as a PNG at `path`,
/// whole or not at all.
pub fn write_rgb8_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<()> {
    write_atomically(path, |tmp| {
        let file = std::fs::File::create(tmp)?;
        let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width, height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(rgb)?;
        writer.finish()?;
        Ok(())
    })
}

/// Removes `.NAME.PID.tmp` files in `dir` whose process no longer runs (Linux: no /proc/PID).
/// Where /proc is missing nothing is removed: a live writer's file must never go.
fn remove_stale_temporaries(dir: &Path, name: &str) {
    let proc = Path::new("/proc/self");
    if !proc.exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let prefix = format!(".{name}.");
    for entry in entries.flatten() {
        let file = entry.file_name();
        let Some(pid) = file.to_str().and_then(|f| f.strip_prefix(&prefix)).and_then(|r| r.strip_suffix(".tmp")) else {
            continue;
        };
        if pid.parse::<u32>().is_ok_and(|pid| !Path::new("/proc").join(pid.to_string()).exists()) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}
