//! Which files a scene may make raylit read: its own folder, and folders the caller allows.
//!
//! A glTF names its buffers and images by URI. raylit reads a URI only if it is a `data:` URI, or,
//! after percent-decoding, a relative path that resolves (symbolic links followed) to a regular file
//! inside the scene's folder or inside a folder given in [`LoadOptions::allow_paths`]
//! (`--allow-path DIR`). Absolute paths and `file:` URIs are read only inside an allowed folder;
//! other schemes (`http:`, `https:`, …) never. Devices, FIFOs, sockets and folders are not read
//! whatever their path. A refusal names the scene file, the URI and the rule it breaks, never the
//! content or the size of the file it points at. The policy protects a renderer or a baker that
//! loads files it did not write (uploads to a farm, assets from artists) from reading, or hanging on,
//! files outside the asset.
//!
//! [`LoadOptions::allow_paths`]: super::LoadOptions::allow_paths

use std::path::{Component, Path, PathBuf};

use super::ImportError;

/// The folders a scene may read from (canonical paths).
#[derive(Debug, Default)]
pub(crate) struct FilePolicy {
    /// The scene's folder; `None` for a scene loaded from memory without one.
    root: Option<PathBuf>,
    allowed: Vec<PathBuf>,
    /// The files read so far (resolved), in the order first read.
    read: std::sync::Mutex<Vec<PathBuf>>,
}

impl FilePolicy {
    /// The policy of a scene in `base_dir` with the extra folders `allow` (folders that cannot be
    /// resolved are left out: nothing can be read from them anyway).
    pub(crate) fn new(base_dir: Option<&Path>, allow: &[PathBuf]) -> Self {
        Self {
            root: base_dir.and_then(|d| d.canonicalize().ok()),
            allowed: allow.iter().filter_map(|d| d.canonicalize().ok()).collect(),
            read: Default::default(),
        }
    }

    /// The files [`FilePolicy::read`] has read, each once, resolved (symbolic links followed).
    pub(crate) fn files_read(&self) -> Vec<PathBuf> {
        self.read.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    fn inside(&self, path: &Path, with_root: bool) -> bool {
        (with_root && self.root.as_ref().is_some_and(|r| path.starts_with(r))) || self.allowed.iter().any(|a| path.starts_with(a))
    }

    /// The bytes `uri` names, for `what` ("buffer 2", "image 0") of scene `file`, under the policy.
    /// The file's size is checked against `budget` before it is read (the caller charges what it keeps).
    pub(crate) fn read(&self, uri: &str, file: &str, what: &str, budget: &crate::budget::MemoryBudget) -> Result<Vec<u8>, ImportError> {
        let refuse = |reason: String| ImportError::UriRefused { file: file.to_string(), what: what.to_string(), uri: printable(uri), reason };
        if uri.starts_with("data:") {
            return gltf::buffer::Data::from_source(gltf::buffer::Source::Uri(uri), None)
                .map(|d| d.0)
                .map_err(|e| refuse(format!("the data URI does not decode ({e})")));
        }
        let (path, absolute) = match scheme(uri) {
            Some(s) if s.eq_ignore_ascii_case("file") => {
                let rest = &uri[5..];
                let rest = rest.strip_prefix("//localhost").or_else(|| rest.strip_prefix("//")).unwrap_or(rest);
                (percent_decode(rest).map_err(refuse)?, true)
            }
            Some(s) => return Err(refuse(format!("'{s}:' URIs are not read (only files inside the scene's folder, and data: URIs)"))),
            None => {
                let p = percent_decode(uri).map_err(refuse)?;
                let absolute = Path::new(&p).is_absolute() || Path::new(&p).components().any(|c| matches!(c, Component::Prefix(_)));
                (p, absolute)
            }
        };
        let joined = if absolute {
            PathBuf::from(&path)
        } else {
            let Some(root) = &self.root else {
                return Err(refuse("the scene was loaded without a folder to resolve relative URIs against".into()));
            };
            root.join(&path)
        };
        let resolved = match joined.canonicalize() {
            Ok(p) => p,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(ImportError::MissingFile { file: file.to_string(), what: what.to_string(), uri: printable(uri), path: printable(&joined.display().to_string()) });
            }
            Err(e) => return Err(refuse(format!("the path cannot be resolved ({})", e.kind()))),
        };
        if !self.inside(&resolved, !absolute) {
            return Err(refuse(if absolute {
                "absolute paths and file: URIs are read only inside a folder given with --allow-path".into()
            } else {
                "it resolves outside the scene's folder (a '..' or a symbolic link); --allow-path DIR allows another folder".into()
            }));
        }
        let meta = std::fs::metadata(&resolved).map_err(|e| refuse(format!("cannot be examined ({})", e.kind())))?;
        if !meta.is_file() {
            return Err(refuse("it is not a regular file (a folder, device, FIFO or socket)".into()));
        }
        budget
            .check(meta.len())
            .map_err(|detail| ImportError::OverBudget { file: file.to_string(), what: format!("{what} (URI '{}', {} bytes)", printable(uri), meta.len()), detail })?;
        let bytes = std::fs::read(&resolved).map_err(|e| refuse(format!("cannot be read ({})", e.kind())))?;
        let mut read = self.read.lock().unwrap_or_else(|e| e.into_inner());
        if !read.contains(&resolved) {
            read.push(resolved);
        }
        Ok(bytes)
    }
}

/// The URI's scheme (`http` of `http://…`), if it has one. A single letter before the colon is a
/// Windows drive, not a scheme.
fn scheme(uri: &str) -> Option<&str> {
    let colon = uri.find(':')?;
    let s = &uri[..colon];
    let valid = s.len() > 1
        && s.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && s.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '+' | '-' | '.'));
    valid.then_some(s)
}

/// `%XX` escapes decoded (RFC 3986 §2.1); the result must be UTF-8 without NUL.
fn percent_decode(s: &str) -> Result<String, String> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes.get(i + 1..i + 3).and_then(|h| std::str::from_utf8(h).ok()).and_then(|h| u8::from_str_radix(h, 16).ok());
            match hex {
                Some(b) => {
                    out.push(b);
                    i += 3;
                    continue;
                }
                None => return Err("a '%' is not followed by two hexadecimal digits".into()),
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    if out.contains(&0) {
        return Err("it decodes to a path containing NUL".into());
    }
    String::from_utf8(out).map_err(|_| "it does not decode to UTF-8".to_string())
}

/// `s` with control characters escaped, for messages printed to a terminal.
pub fn printable(s: &str) -> String {
    s.chars().flat_map(|c| if c.is_control() { c.escape_default().collect::<Vec<_>>() } else { vec![c] }).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemes_percent_escapes_and_control_characters() {
        assert_eq!(scheme("http://x/a.bin"), Some("http"));
        assert_eq!(scheme("C:/a.bin"), None, "a drive letter");
        assert_eq!(scheme("a.bin"), None);
        assert_eq!(scheme("dir/a:b.bin"), None, "a colon after a slash is part of a path");
        assert_eq!(percent_decode("%2e%2e%2fa.bin").unwrap(), "../a.bin");
        assert!(percent_decode("%ff%fe").is_err());
        assert!(percent_decode("%zz").is_err());
        assert!(percent_decode("a%00b").is_err());
        assert_eq!(printable("a\u{1b}[31mb\n"), "a\\u{1b}[31mb\\n");
    }
}
