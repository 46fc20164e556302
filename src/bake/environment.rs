//! An equirectangular (latitude–longitude) environment map: what a bounce path that leaves the scene
//! sees, in place of the constant sky colour ([`super::BounceLight::sky`]).
//!
//! Layout: `width × height` linear RGB texels, rows top to bottom. Row 0 looks straight up (+Y, glTF's
//! up axis), the last row straight down; column `u` (0 to 1 across the image) looks toward azimuth
//! `φ = 2π·u − π` measured from −Z toward +X, so the image's centre looks along −Z (glTF's "forward"
//! for a camera), its quarter point toward −X and its three-quarter point toward +X:
//! `d = (sin θ sin φ, cos θ, −sin θ cos φ)` with `θ = π·v` the polar angle. This is the layout of the
//! common `.hdr` / `.exr` panoramas. Look-ups are bilinear between texel centres, wrapping around in
//! azimuth and clamped at the poles.
//!
//! Values are on the scale of the baked values, as the sky colour is: a plane open to a constant
//! environment of value `c` receives `c`.

use std::path::Path;

use glam::Vec3;

use super::BakeError;

/// Largest environment map accepted: 16384 × 8192 texels (2 GiB of f32 RGB).
pub const MAX_ENVIRONMENT_TEXELS: u64 = 16384 * 8192;

/// An equirectangular environment map (see the module doc).
#[derive(Clone, PartialEq)]
pub struct Environment {
    /// Where it came from, for reports and the bake manifest (the file name for [`Environment::load`]).
    pub name: String,
    pub width: u32,
    pub height: u32,
    pub texels: Vec<Vec3>,
}

impl std::fmt::Debug for Environment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Environment({:?}, {}×{})", self.name, self.width, self.height)
    }
}

impl Environment {
    /// A map of `width × height` texels (rows top to bottom). Errors if the sizes disagree, a size is
    /// zero or a value is negative or not finite.
    pub fn new(width: u32, height: u32, texels: Vec<Vec3>) -> Result<Self, String> {
        if width == 0 || height == 0 || width as u64 * height as u64 > MAX_ENVIRONMENT_TEXELS {
            return Err(format!("an environment map of {width}×{height} texels (1 to {MAX_ENVIRONMENT_TEXELS} texels accepted)"));
        }
        if texels.len() as u64 != width as u64 * height as u64 {
            return Err(format!("{} texels for a {width}×{height} environment map", texels.len()));
        }
        if let Some(i) = texels.iter().position(|t| !(t.is_finite() && t.min_element() >= 0.0)) {
            return Err(format!("texel ({}, {}) is {} (values must be finite and not negative)", i as u32 % width, i as u32 / width, texels[i]));
        }
        Ok(Self { name: String::new(), width, height, texels })
    }

    /// Reads an equirectangular map from an image file: Radiance `.hdr`, OpenEXR, or any format the
    /// renderer reads (8-bit formats are taken as sRGB-encoded and decoded to linear). Its declared
    /// size is checked against [`MAX_ENVIRONMENT_TEXELS`] before it is decoded.
    pub fn load(path: &Path) -> Result<Self, BakeError> {
        let fail = |message: String| BakeError::Environment { path: path.to_path_buf(), message };
        let reader = image::ImageReader::open(path).map_err(|source| BakeError::Io { path: path.to_path_buf(), source })?;
        let reader = reader.with_guessed_format().map_err(|source| BakeError::Io { path: path.to_path_buf(), source })?;
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(16384);
        limits.max_image_height = Some(16384);
        limits.max_alloc = Some(MAX_ENVIRONMENT_TEXELS * 16);
        let mut reader = reader;
        reader.limits(limits);
        let decoded = reader.decode().map_err(|e| fail(e.to_string()))?;
        let linear = matches!(decoded.color(), image::ColorType::Rgb32F | image::ColorType::Rgba32F);
        let rgb = decoded.into_rgb32f();
        let (width, height) = rgb.dimensions();
        let decode = |c: f32| if linear { c } else { crate::output::srgb::decode(c) };
        let texels = rgb.pixels().map(|p| Vec3::new(decode(p.0[0]), decode(p.0[1]), decode(p.0[2]))).collect();
        let mut env = Self::new(width, height, texels).map_err(fail)?;
        env.name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        Ok(env)
    }

    /// A map of one value everywhere.
    pub fn constant(c: Vec3) -> Self {
        Self { name: String::new(), width: 1, height: 1, texels: vec![c] }
    }

    /// The value seen along unit direction `d` (bilinear; see the module doc for the layout).
    pub fn look_up(&self, d: Vec3) -> Vec3 {
        let theta = d.y.clamp(-1.0, 1.0).acos();
        let phi = d.x.atan2(-d.z);
        let u = phi / std::f32::consts::TAU + 0.5;
        let v = theta / std::f32::consts::PI;
        // Texel centres sit at (i + ½) / size.
        let x = u * self.width as f32 - 0.5;
        let y = (v * self.height as f32 - 0.5).clamp(0.0, (self.height - 1) as f32);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let w = self.width as i64;
        let column = |i: i64| i.rem_euclid(w) as u32;
        let (c0, c1) = (column(x0 as i64), column(x0 as i64 + 1));
        let r0 = y0 as u32;
        let r1 = (r0 + 1).min(self.height - 1);
        let at = |c: u32, r: u32| self.texels[(r * self.width + c) as usize];
        let top = at(c0, r0) * (1.0 - fx) + at(c1, r0) * fx;
        let bottom = at(c0, r1) * (1.0 - fx) + at(c1, r1) * fx;
        top * (1.0 - fy) + bottom * fy
    }

    /// The unit direction the centre of texel `(x, y)` looks along (the inverse of the layout).
    pub fn direction(&self, x: u32, y: u32) -> Vec3 {
        let u = (x as f32 + 0.5) / self.width as f32;
        let v = (y as f32 + 0.5) / self.height as f32;
        let (theta, phi) = (std::f32::consts::PI * v, std::f32::consts::TAU * u - std::f32::consts::PI);
        Vec3::new(theta.sin() * phi.sin(), theta.cos(), -theta.sin() * phi.cos())
    }
}

/// What a path or probe ray that leaves the scene along `d` sees: `environment` if there is one,
/// else the constant `colour`.
pub(crate) fn sky_seen(environment: Option<&Environment>, colour: Vec3, d: Vec3) -> Vec3 {
    environment.map_or(colour, |e| e.look_up(d))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn texel_centres_look_up_their_own_value() {
        let (w, h) = (16, 8);
        let texels = (0..w * h).map(|i| Vec3::new(i as f32, (i * 7 % 5) as f32, 1.0)).collect();
        let env = Environment::new(w, h, texels).unwrap();
        for y in 0..h {
            for x in 0..w {
                let got = env.look_up(env.direction(x, y));
                let want = env.texels[(y * w + x) as usize];
                assert!((got - want).abs().max_element() < 1e-3 * want.max_element().max(1.0), "({x}, {y}): {got} against {want}");
            }
        }
    }

    #[test]
    fn the_layout_puts_up_forward_and_the_sides_where_the_doc_says() {
        let env = Environment::new(4, 2, (0..8).map(|i| Vec3::splat(i as f32)).collect()).unwrap();
        // Centre of the image: −Z, the horizon; quarter: −X; three quarters: +X.
        let at = |d: Vec3| {
            let th = d.y.clamp(-1.0, 1.0).acos() / std::f32::consts::PI;
            let u = d.x.atan2(-d.z) / std::f32::consts::TAU + 0.5;
            (u, th)
        };
        assert_eq!(at(Vec3::NEG_Z), (0.5, 0.5));
        assert_eq!(at(Vec3::NEG_X), (0.25, 0.5));
        assert_eq!(at(Vec3::X), (0.75, 0.5));
        assert_eq!(at(Vec3::Y).1, 0.0);
        // Straight up reads the top row, straight down the bottom one.
        assert!(env.look_up(Vec3::Y).max_element() < 4.0);
        assert!(env.look_up(Vec3::NEG_Y).min_element() >= 4.0);
        assert!((env.direction(1, 0) - Vec3::new(-0.5, std::f32::consts::FRAC_1_SQRT_2, -0.5)).length() < 1e-4, "{}", env.direction(1, 0));
    }

    #[test]
    fn bad_maps_are_refused() {
        assert!(Environment::new(0, 1, vec![]).is_err());
        assert!(Environment::new(2, 1, vec![Vec3::ONE]).is_err());
        assert!(Environment::new(1, 1, vec![Vec3::new(-1.0, 0.0, 0.0)]).is_err());
        assert!(Environment::new(1, 1, vec![Vec3::splat(f32::NAN)]).is_err());
    }
}
