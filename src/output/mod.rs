//! Image output: linear film → PNG (sRGB-encoded 8-bit), EXR (linear f32) or Radiance HDR, chosen by
//! the file extension, always written atomically (a temporary file beside the target, then a rename),
//! so an interrupted run never leaves a truncated image.

use std::io::Write;
use std::path::{Path, PathBuf};

use raylit_systems::Film;

/// Why an image could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The extension names no format raylit writes.
    #[error("{path}: unsupported image format (use .png, .exr or .hdr)")]
    UnsupportedFormat { path: PathBuf },
    /// Encoding failed.
    #[error("{path}: could not encode image: {source}")]
    Encode { path: PathBuf, source: image::ImageError },
    /// Creating, writing or renaming the file failed.
    #[error("{path}: could not write: {source}")]
    Io { path: PathBuf, source: std::io::Error },
}

/// The formats raylit writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageFormat {
    Png,
    Exr,
    Hdr,
}

impl ImageFormat {
    pub fn from_path(path: &Path) -> Option<Self> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "png" => Some(ImageFormat::Png),
            "exr" => Some(ImageFormat::Exr),
            "hdr" => Some(ImageFormat::Hdr),
            _ => None,
        }
    }
}

/// The sRGB transfer function (IEC 61966-2-1) applied to a linear value in [0, 1].
#[inline]
pub fn linear_to_srgb(v: f32) -> f32 {
    let v = v.clamp(0.0, 1.0);
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// A linear value as an 8-bit sRGB code (clamped, rounded to nearest). NaN maps to 0.
#[inline]
pub fn srgb8(v: f32) -> u8 {
    if v.is_nan() {
        return 0;
    }
    (linear_to_srgb(v) * 255.0 + 0.5) as u8
}

/// The film as 8-bit sRGB RGB bytes, row by row.
pub fn film_to_srgb8(film: &Film) -> Vec<u8> {
    film.pixels.iter().flat_map(|p| [srgb8(p.x), srgb8(p.y), srgb8(p.z)]).collect()
}

/// Encodes `film` in the format `path`'s extension names, into memory.
pub fn encode_film(film: &Film, format: ImageFormat) -> Result<Vec<u8>, image::ImageError> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    match format {
        ImageFormat::Png => {
            let img = image::RgbImage::from_raw(film.width, film.height, film_to_srgb8(film)).expect("buffer size matches");
            img.write_to(&mut bytes, image::ImageFormat::Png)?;
        }
        ImageFormat::Exr | ImageFormat::Hdr => {
            let data: Vec<f32> = film.pixels.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
            let img = image::Rgb32FImage::from_raw(film.width, film.height, data).expect("buffer size matches");
            let f = if format == ImageFormat::Exr { image::ImageFormat::OpenExr } else { image::ImageFormat::Hdr };
            img.write_to(&mut bytes, f)?;
        }
    }
    Ok(bytes.into_inner())
}

/// Writes `film` to `path` (format from the extension), atomically.
pub fn write_film(film: &Film, path: &Path) -> Result<(), OutputError> {
    let format = ImageFormat::from_path(path).ok_or_else(|| OutputError::UnsupportedFormat { path: path.to_owned() })?;
    let bytes = encode_film(film, format).map_err(|source| OutputError::Encode { path: path.to_owned(), source })?;
    write_atomically(path, &bytes)
}

/// Writes `bytes` to a temporary file next to `path`, syncs it and renames it over `path`. On any
/// failure the temporary file is removed and `path` is left as it was.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let io = |source| OutputError::Io { path: path.to_owned(), source };
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().ok_or_else(|| io(std::io::Error::other("no file name")))?;
    let tmp = dir.join(format!(".{}.{}.tmp", name.to_string_lossy(), std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_encoding_matches_the_standard_at_known_points() {
        assert_eq!(srgb8(0.0), 0);
        assert_eq!(srgb8(1.0), 255);
        assert_eq!(srgb8(2.0), 255);
        // 0.5 linear is 0.7354 sRGB → code 188 (IEC 61966-2-1).
        assert_eq!(srgb8(0.5), 188);
        assert_eq!(srgb8(f32::NAN), 0);
    }

    #[test]
    fn a_failed_write_leaves_no_file_behind() {
        let dir = std::env::temp_dir().join(format!("raylit-out-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let target = dir.join("missing-subdir").join("x.png");
        assert!(write_atomically(&target, b"abc").is_err());
        assert!(!target.exists());
        let ok = dir.join("x.bin");
        write_atomically(&ok, b"abc").unwrap();
        assert_eq!(std::fs::read(&ok).unwrap(), b"abc");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "no temporary file left");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
