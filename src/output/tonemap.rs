//! Tone maps: linear scene-referred RGB (radiance after exposure, any non-negative value) to
//! display-referred linear RGB in [0, 1], which [`super::srgb`] then encodes for an 8-bit image.
//!
//! The three curves, all on linear Rec. 709 / sRGB primaries (the renderer's film):
//! - [`ToneMap::Clamp`]: each channel clamped to [0, 1]. What raylit has always written.
//! - [`ToneMap::KhrPbrNeutral`]: the Khronos PBR Neutral tone mapper, from its specification
//!   (KhronosGroup/ToneMapping, `PBR_Neutral/README.md`, "PBR Neutral Specification"). Below the
//!   highlight compression it subtracts a small offset only (0.04 for colours whose smallest channel
//!   is at least 0.08: a white-lit dielectric's Fresnel reflection), so base colours come out as
//!   authored; above it, highlights are compressed toward 1 and desaturated toward white, without a
//!   hue shift.
//! - [`ToneMap::Agx`]: Troy Sobotka's AgX (the view transform Blender 4.x uses by default), in the
//!   widely published minimal form of Benjamin Wrensch ("Minimal AgX Implementation", iolite engine
//!   blog, 2023): the AgX inset matrix, a log2 encoding from −12.47393 to +4.026069 stops (middle
//!   grey 0.18 − 10 and + 6.5 stops), Wrensch's 6th-order polynomial fit of AgX's default-contrast
//!   sigmoid (mean squared error 3.7e−6), the outset matrix, and the 2.2 power that makes the
//!   sigmoid's display-encoded output linear again. It is not Blender's exact curve (Blender applies
//!   its OpenColorIO configuration, with a lookup table and its own matrices); greys and soft colours
//!   agree closely, saturated highlights differ a little.
//!
//! Each map is evaluated in f64 and returned as f32. NaN channels become 0 in the two curves (and are
//! encoded as 0 after [`ToneMap::Clamp`]), negative channels count as 0, +∞ as the largest f32.
//!
//! ```
//! use raylit::glam::Vec3;
//! use raylit::output::tonemap::ToneMap;
//! assert_eq!(ToneMap::Clamp.apply(Vec3::new(2.0, 0.5, -1.0)), Vec3::new(1.0, 0.5, 0.0));
//! // PBR Neutral: a mid-range grey loses the 0.04 offset, nothing else.
//! assert!((ToneMap::KhrPbrNeutral.apply(Vec3::splat(0.5)) - Vec3::splat(0.46)).abs().max_element() < 1e-6);
//! // AgX: black stays black, and a very bright white is nearly 1.
//! assert_eq!(ToneMap::Agx.apply(Vec3::ZERO), Vec3::ZERO);
//! assert!(ToneMap::Agx.apply(Vec3::splat(1e4)).min_element() > 0.99);
//! ```

use glam::{DMat3, DVec3, Vec3};

/// How linear radiance becomes a display value before sRGB encoding.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ToneMap {
    /// Clamp each channel to [0, 1] (the 8-bit output raylit has always written).
    #[default]
    Clamp,
    /// Khronos PBR Neutral: base colours kept, highlights compressed and desaturated.
    KhrPbrNeutral,
    /// AgX (Sobotka), Wrensch's polynomial approximation: a filmic curve over 16.5 stops.
    Agx,
}

impl ToneMap {
    pub const ALL: [ToneMap; 3] = [ToneMap::Clamp, ToneMap::KhrPbrNeutral, ToneMap::Agx];

    /// The name the command line uses (`clamp`, `khr-pbr-neutral`, `agx`).
    pub fn name(self) -> &'static str {
        match self {
            ToneMap::Clamp => "clamp",
            ToneMap::KhrPbrNeutral => "khr-pbr-neutral",
            ToneMap::Agx => "agx",
        }
    }

    /// Linear scene-referred RGB → display-referred linear RGB in [0, 1] (NaN stays NaN for `Clamp`
    /// only; the sRGB encoder writes it as 0).
    pub fn apply(self, rgb: Vec3) -> Vec3 {
        match self {
            ToneMap::Clamp => Vec3::new(rgb.x.clamp(0.0, 1.0), rgb.y.clamp(0.0, 1.0), rgb.z.clamp(0.0, 1.0)),
            ToneMap::KhrPbrNeutral => pbr_neutral(sanitise(rgb)).as_vec3(),
            ToneMap::Agx => agx(sanitise(rgb)).as_vec3(),
        }
    }
}

/// The curves' domain: NaN and negative channels → 0, +∞ → f32::MAX, in f64.
fn sanitise(rgb: Vec3) -> DVec3 {
    let c = |v: f32| if v.is_nan() { 0.0 } else { f64::from(v.clamp(0.0, f32::MAX)) };
    DVec3::new(c(rgb.x), c(rgb.y), c(rgb.z))
}

/// Fresnel reflection at normal incidence of IoR 1.5 dielectrics (the spec's F90).
const PBR_F90: f64 = 0.04;
/// Where highlight compression starts (the spec's K_s = 0.8 − F90).
const PBR_START_COMPRESSION: f64 = 0.8 - PBR_F90;
/// How fast compressed highlights desaturate (the spec's K_d).
const PBR_DESATURATION: f64 = 0.15;

/// Khronos PBR Neutral, the specification's equations in order (non-negative input).
fn pbr_neutral(c: DVec3) -> DVec3 {
    let x = c.min_element();
    let f = if x <= 2.0 * PBR_F90 { x - x * x / (4.0 * PBR_F90) } else { PBR_F90 };
    let p = (c - f).max_element();
    if p <= PBR_START_COMPRESSION {
        return c - f;
    }
    let k = 1.0 - PBR_START_COMPRESSION;
    let p_n = 1.0 - k * k / (p + 1.0 - 2.0 * PBR_START_COMPRESSION);
    let g = 1.0 / (PBR_DESATURATION * (p - p_n) + 1.0);
    (c - f) * (p_n / p * g) + DVec3::splat(p_n * (1.0 - g))
}

/// AgX's log encoding: stops below and above which everything is black and white.
const AGX_MIN_EV: f64 = -12.47393;
const AGX_MAX_EV: f64 = 4.026069;

/// AgX's inset: primaries pulled toward white, so saturated colours desaturate as they brighten.
/// Columns as published (GLSL `mat3` order); row i gives output channel i.
const AGX_INSET: DMat3 = DMat3::from_cols_array(&[
    0.842479062253094, 0.0423282422610123, 0.0423756549057051,
    0.0784335999999992, 0.878468636469772, 0.0784336,
    0.0792237451477643, 0.0791661274605434, 0.879142973793104,
]);

/// The inset's inverse, applied after the curve.
const AGX_OUTSET: DMat3 = DMat3::from_cols_array(&[
    1.19687900512017, -0.0528968517574562, -0.0529716355144438,
    -0.0980208811401368, 1.15190312990417, -0.0980434501171241,
    -0.0990297440797205, -0.0989611768448433, 1.15107367264116,
]);

/// Wrensch's polynomial fit of AgX's default-contrast sigmoid, on the log-encoded value in [0, 1].
fn agx_contrast(x: f64) -> f64 {
    let x2 = x * x;
    let x4 = x2 * x2;
    15.5 * x4 * x2 - 40.14 * x4 * x + 31.96 * x4 - 6.868 * x2 * x + 0.4298 * x2 + 0.1191 * x - 0.00232
}

/// AgX: inset, log2 encoding, sigmoid, outset, clamp, 2.2 power (non-negative input).
fn agx(c: DVec3) -> DVec3 {
    let encode = |v: f64| {
        let ev = v.max(1e-10).log2().clamp(AGX_MIN_EV, AGX_MAX_EV);
        agx_contrast((ev - AGX_MIN_EV) / (AGX_MAX_EV - AGX_MIN_EV))
    };
    let display = AGX_OUTSET * DVec3::from((AGX_INSET * c).to_array().map(encode));
    display.clamp(DVec3::ZERO, DVec3::ONE).powf(2.2)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Vec3, b: [f64; 3], tol: f64) -> bool {
        (0..3).all(|i| (f64::from(a[i]) - b[i]).abs() <= tol)
    }

    #[test]
    fn clamp_is_the_old_clamp_bit_for_bit() {
        for v in [0.0f32, -0.0, 0.5, 1.0, 1.5, -2.0, 1e-30, f32::INFINITY, f32::NEG_INFINITY, 0.999_999_9] {
            let out = ToneMap::Clamp.apply(Vec3::splat(v));
            assert_eq!(out.x.to_bits(), v.clamp(0.0, 1.0).to_bits(), "{v}");
        }
        assert!(ToneMap::Clamp.apply(Vec3::splat(f32::NAN)).x.is_nan());
    }

    /// The specification's equations written out per channel, for one colour.
    fn pbr_neutral_by_hand(r: f64, g: f64, b: f64) -> [f64; 3] {
        let x = r.min(g).min(b);
        let f = if x <= 0.08 { x - x * x / 0.16 } else { 0.04 };
        let p = (r - f).max(g - f).max(b - f);
        if p <= 0.76 {
            return [r - f, g - f, b - f];
        }
        let p_n = 1.0 - 0.24 * 0.24 / (p + 1.0 - 1.52);
        let gg = 1.0 / (0.15 * (p - p_n) + 1.0);
        [r, g, b].map(|c| (c - f) * p_n / p * gg + p_n * (1.0 - gg))
    }

    #[test]
    fn pbr_neutral_matches_its_specification() {
        let pbr = |r: f32, g: f32, b: f32| ToneMap::KhrPbrNeutral.apply(Vec3::new(r, g, b));
        // Greys from 0.08 to the compression start lose exactly F90 = 0.04.
        for v in [0.08f32, 0.1, 0.18, 0.5, 0.79] {
            assert!(close(pbr(v, v, v), [f64::from(v) - 0.04; 3], 1e-6), "{v}");
        }
        // Below 0.08 the offset is x − x²/0.16, so a grey v becomes v²/0.16: 0.04 → 0.01.
        assert!(close(pbr(0.04, 0.04, 0.04), [0.01; 3], 1e-7));
        assert_eq!(pbr(0.0, 0.0, 0.0), Vec3::ZERO);
        // White: peak 0.96 is compressed to 1 − 0.24²/0.44 and the desaturation mixes toward it.
        assert!(close(pbr(1.0, 1.0, 1.0), [1.0 - 0.0576 / 0.44; 3], 1e-6));
        // A bright orange: offset 0.04, peak 1.96 → new peak 1 − 0.0576/1.44 = 0.96, g = 1/1.15.
        let out = pbr(2.0, 0.5, 0.1);
        assert!((out.x - 0.96).abs() < 1e-6, "the peak channel lands on the new peak: {out}");
        let green = 0.46 * 0.96 / 1.96 / 1.15 + 0.96 * (1.0 - 1.0 / 1.15);
        assert!((f64::from(out.y) - green).abs() < 1e-6, "{out} vs {green}");
        for (r, g, b) in [(2.0, 0.5, 0.1), (0.9, 0.2, 0.05), (30.0, 30.0, 1.0), (0.07, 0.3, 0.6), (5.0, 0.0, 0.0)] {
            let out = pbr(r as f32, g as f32, b as f32);
            assert!(close(out, pbr_neutral_by_hand(r, g, b), 1e-6), "{r},{g},{b}: {out}");
        }
    }

    #[test]
    fn pbr_neutral_stays_in_range_and_rises_with_grey() {
        let mut last = -1.0f32;
        for i in 0..=4000 {
            let v = 1e-4f32 * 1.005f32.powi(i); // 1e-4 to about 4.8e4
            let out = ToneMap::KhrPbrNeutral.apply(Vec3::splat(v)).x;
            assert!((0.0..=1.0).contains(&out) && out >= last, "{v}: {out} after {last}");
            last = out;
        }
        assert!(ToneMap::KhrPbrNeutral.apply(Vec3::splat(f32::INFINITY)).min_element() > 0.99);
        assert_eq!(ToneMap::KhrPbrNeutral.apply(Vec3::splat(f32::NAN)), Vec3::ZERO);
    }

    /// AgX written out per channel: the matrices as rows, the polynomial term by term.
    fn agx_by_hand(r: f64, g: f64, b: f64) -> [f64; 3] {
        let inset = [
            0.842479062253094 * r + 0.0784335999999992 * g + 0.0792237451477643 * b,
            0.0423282422610123 * r + 0.878468636469772 * g + 0.0791661274605434 * b,
            0.0423756549057051 * r + 0.0784336 * g + 0.879142973793104 * b,
        ];
        let s = inset.map(|v| {
            let ev = v.max(1e-10).log2().clamp(-12.47393, 4.026069);
            let x = (ev + 12.47393) / (4.026069 + 12.47393);
            15.5 * x.powi(6) - 40.14 * x.powi(5) + 31.96 * x.powi(4) - 6.868 * x.powi(3) + 0.4298 * x.powi(2) + 0.1191 * x
                - 0.00232
        });
        let outset = [
            1.19687900512017 * s[0] - 0.0980208811401368 * s[1] - 0.0990297440797205 * s[2],
            -0.0528968517574562 * s[0] + 1.15190312990417 * s[1] - 0.0989611768448433 * s[2],
            -0.0529716355144438 * s[0] - 0.0980434501171241 * s[1] + 1.15107367264116 * s[2],
        ];
        outset.map(|v| v.clamp(0.0, 1.0).powf(2.2))
    }

    #[test]
    fn agx_matches_its_formula() {
        for (r, g, b) in [(0.18, 0.18, 0.18), (1.0, 0.5, 0.1), (10.0, 2.0, 0.3), (0.01, 0.02, 0.5), (0.0, 0.0, 1.0), (0.5, 0.0, 0.0)] {
            let out = ToneMap::Agx.apply(Vec3::new(r as f32, g as f32, b as f32));
            assert!(close(out, agx_by_hand(r, g, b), 1e-6), "{r},{g},{b}: {out} vs {:?}", agx_by_hand(r, g, b));
        }
    }

    #[test]
    fn agx_fixed_points() {
        let agx = |v: f32| ToneMap::Agx.apply(Vec3::splat(v));
        // Black: the log encoding's floor, where the polynomial is −0.00232, clamped to 0.
        assert_eq!(agx(0.0), Vec3::ZERO);
        // Middle grey 0.18 sits 10 of the 16.5 stops up (x ≈ 0.6061); the curve gives ≈ 0.4967 there,
        // display-encoded, so about 0.4967^2.2 ≈ 0.2145 linear: grey stays grey, about half-bright.
        let grey = agx(0.18);
        assert!((grey.x - grey.y).abs() < 1e-4 && (grey.y - grey.z).abs() < 1e-4, "{grey}");
        assert!((grey.x.powf(1.0 / 2.2) - 0.4967).abs() < 5e-4, "{grey}");
        // Beyond +4.03 stops over grey (about 2.94) everything is the curve's top, 0.99858 before the
        // outset: nearly white.
        assert!((agx(100.0).x - (0.99858f32 * 0.999_826).powf(2.2)).abs() < 1e-4);
    }

    #[test]
    fn agx_stays_in_range_and_rises_with_grey() {
        let mut last = -1.0f32;
        for i in 0..=4000 {
            let v = 1e-6f32 * 1.006f32.powi(i);
            let out = ToneMap::Agx.apply(Vec3::splat(v));
            assert!(out.min_element() >= 0.0 && out.max_element() <= 1.0, "{v}: {out}");
            assert!(out.x >= last, "{v}: {} after {last}", out.x);
            last = out.x;
        }
        assert!(ToneMap::Agx.apply(Vec3::new(f32::NAN, f32::INFINITY, -1.0)).is_finite());
    }
}
