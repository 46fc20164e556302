//! Image output: linear film → PNG (sRGB-encoded 8-bit), EXR (linear f32) or Radiance HDR, chosen by
//! the file extension, always written atomically ([`atomic`]: a temporary file beside the target,
//! then a rename), so an interrupted run never leaves a truncated image. [`srgb`] holds the transfer
//! function every sRGB conversion in the crate uses.
//!
//! On its way to a file the film passes through [`ViewSettings`]: every format gets the exposure
//! ([`exposure`]: × 2^EV, 1 by default); only PNG gets the tone map ([`tonemap`]) before sRGB encoding.
//! EXR and HDR stay scene-referred: linear, never tone mapped, and unexposed unless an exposure is
//! asked for.

use std::path::{Path, PathBuf};

use raylit_systems::Film;

pub mod atomic;
pub mod exposure;
pub mod srgb;
pub mod tonemap;

use tonemap::ToneMap;

/// The file of `inputs` (resolved paths, as [`crate::import::ImportReport::files_read`] lists them)
/// that writing `target` would replace, if any. `target` need not exist: its folder is resolved
/// and its name compared, so `out/../tex.png` and a symbolic link to an input are caught.
pub fn overwrites_input<'a>(target: &Path, inputs: &'a [PathBuf]) -> Option<&'a Path> {
    if inputs.is_empty() {
        return None;
    }
    let resolved = target.canonicalize().ok().or_else(|| {
        let dir = target.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        Some(dir.canonicalize().ok()?.join(target.file_name()?))
    })?;
    inputs.iter().find(|i| **i == resolved).map(PathBuf::as_path)
}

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

/// How a film's linear radiance is turned into what a file holds (Blender calls the same settings
/// the "view"). The default (0 EV, [`ToneMap::Clamp`]) writes what raylit has always written.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ViewSettings {
    /// Exposure in stops: every format's linear values are multiplied by 2^`exposure_ev`.
    pub exposure_ev: f32,
    /// Applied after the exposure, for 8-bit (sRGB) formats only.
    pub tone_map: ToneMap,
}

/// The film as 8-bit sRGB RGB bytes, row by row.
pub fn film_to_srgb8(film: &Film) -> Vec<u8> {
    film.pixels.iter().flat_map(|p| [srgb::encode8(p.x), srgb::encode8(p.y), srgb::encode8(p.z)]).collect()
}

/// The film as 8-bit sRGB RGB bytes through `view`: exposure, tone map, sRGB encoding. With the
/// default view these are [`film_to_srgb8`]'s bytes.
pub fn film_to_display8(film: &Film, view: &ViewSettings) -> Vec<u8> {
    let scale = exposure::scale(view.exposure_ev);
    film.pixels
        .iter()
        .flat_map(|p| {
            let d = view.tone_map.apply(*p * scale);
            [srgb::encode8(d.x), srgb::encode8(d.y), srgb::encode8(d.z)]
        })
        .collect()
}

/// Encodes `film` in the format `path`'s extension names, into memory (the default view).
pub fn encode_film(film: &Film, format: ImageFormat) -> Result<Vec<u8>, image::ImageError> {
    encode_film_with(film, format, &ViewSettings::default())
}

/// Encodes `film` in `format` through `view`: PNG exposed, tone mapped and sRGB-encoded; EXR and HDR
/// exposed only (linear).
pub fn encode_film_with(film: &Film, format: ImageFormat, view: &ViewSettings) -> Result<Vec<u8>, image::ImageError> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    match format {
        ImageFormat::Png => {
            let img = image::RgbImage::from_raw(film.width, film.height, film_to_display8(film, view)).expect("buffer size matches");
            img.write_to(&mut bytes, image::ImageFormat::Png)?;
        }
        ImageFormat::Exr | ImageFormat::Hdr => {
            let scale = exposure::scale(view.exposure_ev);
            let data: Vec<f32> = film.pixels.iter().flat_map(|p| (*p * scale).to_array()).collect();
            let img = image::Rgb32FImage::from_raw(film.width, film.height, data).expect("buffer size matches");
            let f = if format == ImageFormat::Exr { image::ImageFormat::OpenExr } else { image::ImageFormat::Hdr };
            img.write_to(&mut bytes, f)?;
        }
    }
    Ok(bytes.into_inner())
}

/// Writes `film` to `path` (format from the extension), atomically, with the default view.
pub fn write_film(film: &Film, path: &Path) -> Result<(), OutputError> {
    write_film_with(film, path, &ViewSettings::default())
}

/// Writes `film` to `path` (format from the extension) through `view`, atomically.
pub fn write_film_with(film: &Film, path: &Path, view: &ViewSettings) -> Result<(), OutputError> {
    let format = ImageFormat::from_path(path).ok_or_else(|| OutputError::UnsupportedFormat { path: path.to_owned() })?;
    let bytes = encode_film_with(film, format, view).map_err(|source| OutputError::Encode { path: path.to_owned(), source })?;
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

    /// Values around every code edge, past both ends, and the special floats.
    fn awkward_film() -> Film {
        let mut pixels: Vec<raylit_systems::glam::Vec3> = (0..=4096).map(|i| raylit_systems::glam::Vec3::splat(i as f32 / 2048.0 - 0.25)).collect();
        for code in 0..255u32 {
            let mid = srgb::decode((code as f32 + 0.5) / 255.0);
            for d in -8i32..=8 {
                pixels.push(raylit_systems::glam::Vec3::splat(f32::from_bits((mid.to_bits() as i32 + d) as u32)));
            }
        }
        for v in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -0.0, f32::MAX, f32::MIN_POSITIVE, 1.0 + f32::EPSILON] {
            pixels.push(raylit_systems::glam::Vec3::new(v, 0.5, 1.0 - v.min(1.0)));
        }
        Film { width: pixels.len() as u32, height: 1, pixels }
    }

    #[test]
    fn the_default_view_writes_the_old_bytes() {
        let film = awkward_film();
        let view = ViewSettings::default();
        assert_eq!(view, ViewSettings { exposure_ev: 0.0, tone_map: ToneMap::Clamp });
        assert_eq!(film_to_display8(&film, &view), film_to_srgb8(&film));
        // The old PNG path, written out: encode each channel of the film as it is.
        let old: Vec<u8> = film.pixels.iter().flat_map(|p| [srgb8(p.x), srgb8(p.y), srgb8(p.z)]).collect();
        assert_eq!(film_to_display8(&film, &view), old);
        // (The HDR encoder is not given infinities and NaNs.)
        let finite = Film { width: 2, height: 1, pixels: vec![raylit_systems::glam::Vec3::new(0.25, 3.0, 0.0); 2] };
        for (format, film) in [(ImageFormat::Png, &film), (ImageFormat::Exr, &film), (ImageFormat::Hdr, &finite)] {
            assert_eq!(encode_film_with(film, format, &view).unwrap(), encode_film(film, format).unwrap());
        }
    }

    #[test]
    fn exposure_scales_linear_output_and_the_tone_map_leaves_it_alone() {
        let pixels = vec![raylit_systems::glam::Vec3::new(0.1, 0.7, 3.0), raylit_systems::glam::Vec3::new(12.5, 0.0, 1e-3)];
        let film = Film { width: 2, height: 1, pixels };
        let decode = |bytes: Vec<u8>| {
            image::load_from_memory_with_format(&bytes, image::ImageFormat::OpenExr).unwrap().to_rgb32f().into_raw()
        };
        let base = decode(encode_film(&film, ImageFormat::Exr).unwrap());
        let view = ViewSettings { exposure_ev: 1.0, tone_map: ToneMap::Agx };
        let doubled = decode(encode_film_with(&film, ImageFormat::Exr, &view).unwrap());
        assert_eq!(doubled, base.iter().map(|v| 2.0 * v).collect::<Vec<f32>>(), "+1 EV doubles, no tone map on EXR");
        // On PNG the exposure comes before the tone map: +1 EV on the film is 2× film at 0 EV.
        let twice = Film { width: 2, height: 1, pixels: film.pixels.iter().map(|p| *p * 2.0).collect() };
        for tone_map in ToneMap::ALL {
            let up = film_to_display8(&film, &ViewSettings { exposure_ev: 1.0, tone_map });
            assert_eq!(up, film_to_display8(&twice, &ViewSettings { exposure_ev: 0.0, tone_map }), "{tone_map:?}");
        }
    }
}
