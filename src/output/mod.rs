//! Image output: linear film → PNG (sRGB-encoded 8-bit), EXR (linear f32) or Radiance HDR, chosen by
//! the file extension, always written atomically ([`atomic`]: a temporary file beside the target,
//! then a rename), so an interrupted run never leaves a truncated image. [`srgb`] holds the transfer
//! function every sRGB conversion in the crate uses.

use std::path::{Path, PathBuf};

use raylit_systems::Film;

pub mod atomic;
pub mod srgb;

/// A linear value as an 8-bit sRGB code (shorthand for [`srgb::encode8`]).
pub use srgb::encode8 as srgb8;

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

/// The film as 8-bit sRGB RGB bytes, row by row.
pub fn film_to_srgb8(film: &Film) -> Vec<u8> {
    film.pixels.iter().flat_map(|p| [srgb::encode8(p.x), srgb::encode8(p.y), srgb::encode8(p.z)]).collect()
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
    atomic::write(path, &bytes).map_err(|source| OutputError::Io { path: path.to_owned(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_film_that_cannot_be_written_leaves_no_file_behind() {
        let dir = std::env::temp_dir().join(format!("raylit-out-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let film = Film { width: 2, height: 1, pixels: vec![raylit_systems::glam::Vec3::splat(0.5); 2] };
        let target = dir.join("missing-subdir").join("x.png");
        assert!(matches!(write_film(&film, &target), Err(OutputError::Io { .. })));
        assert!(!target.exists());
        assert!(matches!(write_film(&film, &dir.join("x.tga")), Err(OutputError::UnsupportedFormat { .. })));
        let ok = dir.join("x.png");
        write_film(&film, &ok).unwrap();
        assert_eq!(image::open(&ok).unwrap().to_rgb8().as_raw(), &vec![188; 6]);
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "no temporary file left");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
