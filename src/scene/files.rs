//! The files a glTF scene refers to (buffers and images by URI), read safely: a scene from
//! anywhere reads only regular files inside its own directory (after resolving `..` and symbolic
//! links), never more bytes than it declares, and no error repeats what a file holds.

use anyhow::{bail, Context as _, Result};
use base64::Engine as _;
use std::io::Read as _;
use std::path::{Path, PathBuf};

/// Where a scene may read its files from.
pub struct SceneFiles {
    /// The scene's directory, canonical.
    dir: PathBuf,
    /// `--allow-outside-files`: absolute paths, `file:` URIs and paths outside `dir` are read too.
    allow_outside: bool,
}

/// What a URI holds: inline bytes, or a file to read.
pub enum UriData {
    /// A `data:` URI, decoded, with its media type (may be empty).
    Inline {
        media_type: String,
        bytes: Vec<u8>,
    },
    File(PathBuf),
}

impl SceneFiles {
    pub fn new(scene: &Path, allow_outside: bool) -> Result<Self> {
        let parent = match scene.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let dir = parent.canonicalize().with_context(|| format!("cannot resolve directory {}", parent.display()))?;
        Ok(SceneFiles { dir, allow_outside })
    }

    /// Resolves `uri` (of `what`, e.g. "buffer 0") to its bytes or to a file this scene may read.
    pub fn resolve(&self, uri: &str, what: &str) -> Result<UriData> {
        if let Some(rest) = uri.strip_prefix("data:") {
            let (header, payload) =
                rest.split_once(',').with_context(|| format!("{what}: its data URI has no ',' before the data"))?;
            let Some(media_type) = header.strip_suffix(";base64") else {
                bail!("{what}: its data URI is not base64 (glTF data URIs are base64-encoded)");
            };
            let bytes = base64::engine::general_purpose::STANDARD
                .decode(payload.trim_end())
                .map_err(|e| anyhow::anyhow!("{what}: its data URI is not valid base64 ({e})"))?;
            return Ok(UriData::Inline { media_type: media_type.to_string(), bytes });
        }
        let relative = match scheme(uri) {
            Some("file") => {
                if !self.allow_outside {
                    bail!("{what}: the file: URI '{uri}' names a file by absolute path; vkmlt reads only files beside the scene unless --allow-outside-files is given");
                }
                let path = uri.trim_start_matches("file:");
                // file:///abs -> /abs; file:/abs -> /abs.
                let path = path.strip_prefix("//").unwrap_or(path);
                return Ok(UriData::File(PathBuf::from(percent_decode(path, what)?)));
            }
            Some(other) => bail!("{what}: URI scheme '{other}:' is not supported (only relative paths and data: URIs)"),
            None => percent_decode(uri, what)?,
        };
        let path = Path::new(&relative);
        if path.has_root() && !self.allow_outside {
            bail!("{what}: '{relative}' is an absolute path; vkmlt reads only files beside the scene unless --allow-outside-files is given");
        }
        let joined = self.dir.join(path);
        let resolved = joined
            .canonicalize()
            .with_context(|| format!("{what}: cannot open '{relative}' ({})", joined.display()))?;
        if !self.allow_outside && !resolved.starts_with(&self.dir) {
            bail!(
                "{what}: '{relative}' resolves to {}, outside the scene's directory {}; vkmlt reads only files beside the scene unless --allow-outside-files is given",
                resolved.display(),
                self.dir.display()
            );
        }
        Ok(UriData::File(resolved))
    }
}

/// A URI's scheme, if it has one (RFC 3986: letters, digits, '+', '-', '.', then ':').
fn scheme(uri: &str) -> Option<&str> {
    let (head, _) = uri.split_once(':')?;
    let mut chars = head.chars();
    let first = chars.next()?;
    (first.is_ascii_alphabetic() && chars.all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))).then_some(head)
}

/// Decodes %XX escapes; the result must be UTF-8.
fn percent_decode(s: &str, what: &str) -> Result<String> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes.get(i + 1..i + 3).and_then(|h| std::str::from_utf8(h).ok());
            let value = hex.and_then(|h| u8::from_str_radix(h, 16).ok());
            let Some(value) = value else { bail!("{what}: URI '{s}' has a '%' not followed by two hex digits") };
            out.push(value);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| anyhow::anyhow!("{what}: URI '{s}' does not decode to UTF-8 text"))
}

/// Reads a regular file, refusing one longer than `max_bytes` (devices, FIFOs and directories
/// are refused before anything is read: they may never end).
pub fn read_regular(path: &Path, max_bytes: u64, what: &str) -> Result<Vec<u8>> {
    let meta = std::fs::metadata(path).with_context(|| format!("{what}: cannot open {}", path.display()))?;
    if !meta.is_file() {
        bail!("{what}: {} is not a regular file", path.display());
    }
    if meta.len() > max_bytes {
        bail!("{what}: {} is {} bytes, more than the {max_bytes} it may hold", path.display(), meta.len());
    }
    let file = std::fs::File::open(path).with_context(|| format!("{what}: cannot open {}", path.display()))?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // The length can change between the check and the read: read one byte past the limit to see.
    file.take(max_bytes + 1)
        .read_to_end(&mut bytes)
        .with_context(|| format!("{what}: cannot read {}", path.display()))?;
    if bytes.len() as u64 > max_bytes {
        bail!("{what}: {} is longer than the {max_bytes} bytes it may hold", path.display());
    }
    Ok(bytes)
}
