//! The one mapping from glTF's metallic-roughness inputs to the Phong terms of the lighting model.
//!
//! The lighting model stays `I = l·r_s·(n·h)^ns + l·r_d·(n·l) + l_a·r_a + k_e`; only its inputs vary
//! per texel. With `base` the base colour at the point (factor × texture × vertex colour), `m` the
//! metalness and `r` the perceptual roughness (both clamped to [0, 1]) and `F0_d` the dielectric
//! reflectance at normal incidence (0.04 by default):
//!
//! - `F0 = mix(F0_d, base, m)`: the specular colour, grey for dielectrics, the base colour for metals.
//! - `α = max(r², 10⁻³)`, `ns = clamp(2/α² − 2, 0, MAX_SHININESS)`: the Blinn-Phong exponent whose
//!   lobe has the width of a Beckmann lobe of roughness α (Walter et al., "Microfacet Models for
//!   Refraction through Rough Surfaces", EGSR 2007, §5.2: `ns = 2/α² − 2`).
//! - `w = 1 − exp(−ns / LOBE_KNEE)`: the share of `F0` kept in the specular lobe. The lecture's lobe
//!   has no `n·l` factor, so a wide lobe (small `ns`) stays bright up to the edge of the lit area and
//!   stops there in a hard step (roughness 1 used to give a constant 4 % that ended 30 sRGB codes
//!   high). A lobe that wide reflects like a diffuse surface, so the rest of `F0`, `(1 − w)·F0`, is
//!   reflected diffusely instead, where `n·l` takes it smoothly to zero. At roughness 1 (`ns = 0`)
//!   all of it is diffuse; below roughness 0.6 (`ns > 34`) more than 98 % stays specular.
//! - `r_d = (1 − m)·(1 − F0_d)·base + (1 − w)·F0`: the dielectric's body colour (what the coat does
//!   not reflect) plus the spread-out part of the specular.
//! - `r_s = w·F0·(ns + 8)/8`: the lobe carries the energy of `w·F0`. A Blinn-Phong lobe
//!   `(n·h)^ns` spreads its light over a solid angle that shrinks as `ns` grows, so its peak must grow
//!   to reflect the same energy: `(ns + 8)/8` is the peak of the energy-normalised Blinn-Phong lobe
//!   relative to a Lambertian one (Akenine-Möller, Haines, Hoffman, "Real-Time Rendering", 4th ed.,
//!   2018, eq. 9.50 and §9.8.1). A smooth metal's highlight is then as bright, relative to its
//!   diffuse neighbours, as a path tracer's.
//! - `r_a = (1 − m)·(1 − F0_d)·base + F0`: uniform ambient light is reflected by both lobes whole, so
//!   a metal under ambient light shows its colour instead of black.
//!
//! A white rough dielectric (base 1, m 0, r 1) gets `r_d = r_a = 1`, `r_s = 0`: exactly the
//! reflectance of a white Lambertian surface. docs/lighting.md shows the mapping over m and r.

use glam::Vec3;

/// Largest Phong exponent produced (a mirror-like roughness of 0 would otherwise give ~2·10⁶).
pub const MAX_SHININESS: f32 = 1e4;

/// `ns` at which the specular lobe keeps `1 − 1/e` of `F0` (see the module doc).
pub const LOBE_KNEE: f32 = 8.0;

/// The Phong terms of one texel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhongTerms {
    pub diffuse: Vec3,
    pub specular: Vec3,
    pub shininess: f32,
    pub ambient: Vec3,
}

/// The Phong exponent of perceptual roughness `r` (clamped to [0, 1]; non-finite reads as 1).
#[inline]
pub fn shininess(roughness: f32) -> f32 {
    let r = if roughness.is_finite() { roughness.clamp(0.0, 1.0) } else { 1.0 };
    let alpha = (r * r).max(1e-3);
    (2.0 / (alpha * alpha) - 2.0).clamp(0.0, MAX_SHININESS)
}

/// The mapping of the module doc.
#[inline]
pub fn phong_terms(base: Vec3, metallic: f32, roughness: f32, dielectric_f0: Vec3) -> PhongTerms {
    let m = if metallic.is_finite() { metallic.clamp(0.0, 1.0) } else { 1.0 };
    let ns = shininess(roughness);
    let f0 = dielectric_f0.lerp(base, m);
    let w = 1.0 - (-ns / LOBE_KNEE).exp();
    let body = (1.0 - m) * (Vec3::ONE - dielectric_f0) * base;
    PhongTerms { diffuse: body + (1.0 - w) * f0, specular: w * (ns + 8.0) / 8.0 * f0, shininess: ns, ambient: body + f0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    const F0: Vec3 = Vec3::splat(0.04);

    #[test]
    fn white_rough_dielectric_is_lambertian() {
        let t = phong_terms(Vec3::ONE, 0.0, 1.0, F0);
        assert_eq!(t.shininess, 0.0);
        assert_eq!(t.specular, Vec3::ZERO);
        assert!((t.diffuse - Vec3::ONE).abs().max_element() < 1e-6);
        assert!((t.ambient - Vec3::ONE).abs().max_element() < 1e-6);
    }

    #[test]
    fn smooth_metal_reflects_its_base_colour_specularly_and_under_ambient() {
        let base = Vec3::new(0.9, 0.6, 0.3);
        let t = phong_terms(base, 1.0, 0.2, F0);
        // α = 0.04: ns = 2/0.0016 − 2 = 1248, w = 1 − e^(−156) = 1, peak (1248 + 8)/8 = 157.
        assert!((t.shininess - 1248.0).abs() < 0.1);
        assert!((t.specular - base * (t.shininess + 8.0) / 8.0).abs().max_element() < 1e-4);
        assert_eq!(t.diffuse, Vec3::ZERO);
        assert_eq!(t.ambient, base);
    }

    #[test]
    fn rough_metal_is_a_tinted_diffuse_surface() {
        let base = Vec3::new(0.9, 0.6, 0.3);
        let t = phong_terms(base, 1.0, 1.0, F0);
        assert_eq!(t.specular, Vec3::ZERO);
        assert_eq!(t.diffuse, base);
    }

    #[test]
    fn specular_share_follows_the_knee() {
        // r = 0.5: α = 0.25, ns = 30, w = 1 − e^(−3.75).
        let t = phong_terms(Vec3::splat(0.5), 0.0, 0.5, F0);
        let w = 1.0 - (-30.0f32 / 8.0).exp();
        assert!((t.specular - w * F0 * 38.0 / 8.0).abs().max_element() < 1e-6);
        assert!((t.diffuse - (0.96 * 0.5 + (1.0 - w) * 0.04) * Vec3::ONE).abs().max_element() < 1e-6);
        // Energy: the diffuse share and the lobe's energy add up to the ambient albedo.
        assert!((t.diffuse + t.specular * 8.0 / 38.0 - t.ambient).abs().max_element() < 1e-6);
    }

    #[test]
    fn the_step_at_the_edge_of_the_lit_area_shrinks_to_nothing_at_roughness_one() {
        // The specular left at n·l = 0 for a viewer along the normal: r_s·(cos 45°)^ns.
        let edge = |r: f32| {
            let t = phong_terms(Vec3::ONE, 0.0, r, F0);
            t.specular.x * std::f32::consts::FRAC_1_SQRT_2.powf(t.shininess)
        };
        assert_eq!(edge(1.0), 0.0);
        let mut last = 0.0;
        for r in [0.95, 0.9, 0.8] {
            assert!(edge(r) > last, "roughness {r}");
            last = edge(r);
        }
        // Near roughness 1 the step is a few per cent of the constant 4 % it used to be.
        assert!(edge(0.95) < 0.05 * 0.04);
    }

    #[test]
    fn non_finite_inputs_stay_finite() {
        let t = phong_terms(Vec3::ONE, f32::NAN, f32::NAN, F0);
        assert!(t.diffuse.is_finite() && t.specular.is_finite() && t.shininess.is_finite());
        assert_eq!(shininess(0.0), MAX_SHININESS);
    }
}
