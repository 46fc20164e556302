//! Stress tests 3–5: the image must not depend on where the scene is, how big it is, or its handedness.
//! Each test moves the whole scene (camera and lights included) through the root entity's transform,
//! which `propagate_transforms` composes in f64.

use crate::common::*;
use raylit_systems::glam::Vec3;
use raylit_systems::*;

/// Stress test 3: every suite scene translated by T·(1, 0.5, −0.25), T = 1e3 … 1e6, against T = 0.
/// Camera-relative rendering subtracts the camera position in f64, so only f64 rounding of the
/// rebased positions (~1e-10 at 1e6) can move a pixel.
/// Pass: at most 0.1 % of pixels differ by ≥ 1 sRGB 8-bit code, and none by ≥ 8.
#[test]
fn translation_does_not_change_the_image() {
    println!("stress_invariance (3): pixels off by ≥1 / ≥8 codes (criterion: ≤ 0.1 % / 0)");
    let mut failures = Vec::new();
    for mut s in suite() {
        let base = s.render().film;
        let n = base.pixels.len();
        let mut line = format!("  {:<20}", s.name);
        for t in [1e3f32, 1e4, 1e5, 1e6] {
            s.set_root(Transform::from_translation(Vec3::new(1.0, 0.5, -0.25) * t));
            let moved = s.render().film;
            let d = code_differences(&base, &moved);
            let (off1, off8) = (d.iter().filter(|&&x| x >= 1).count(), d.iter().filter(|&&x| x >= 8).count());
            line += &format!("  {t:.0e}: {off1}/{off8}");
            if off1 * 1000 > n || off8 > 0 {
                failures.push(format!("{} at {t:e}: {off1} ≥1, {off8} ≥8", s.name));
            }
        }
        println!("{line}   (of {n})");
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// Stress test 4: scaled by 2^k, k ∈ {−8, −4, 4, 8}, with inverse-square falloff and every point and
/// spot intensity multiplied by 2^2k (and the camera's near plane by 2^k). Powers of two scale every
/// f32/f64 quantity exactly (positions, distances, t, error bounds, offsets, 1/d², intensities; no
/// value gets near the subnormal or overflow range), and the ray directions and barycentrics do not
/// change, so the film must be bit-identical. Pass: 0 pixels differ in any bit.
#[test]
fn power_of_two_scale_renders_bit_identically() {
    println!("stress_invariance (4): pixels not bit-identical (criterion: 0)");
    let mut total = 0;
    for mut s in suite() {
        s.settings.falloff = Falloff::InverseSquare;
        let base = s.render().film;
        let mut line = format!("  {:<20}", s.name);
        for k in [-8i32, -4, 4, 8] {
            let mut t = s.clone_scaled(2f32.powi(k));
            let f = t.render().film;
            let diff = base.pixels.iter().zip(&f.pixels).filter(|(a, b)| a != b).count();
            line += &format!("  2^{k}: {diff}");
            total += diff;
        }
        println!("{line}");
    }
    assert_eq!(total, 0);
}

/// Stress test 5: mirrored by the root scale (−1, 1, 1). Negation is exact, the image width is a
/// power of two (so pixel x and its mirror get exactly negated screen coordinates), and the camera
/// basis is rebuilt right-handed, so the film must be the exact left–right mirror image.
/// Pass: 0 pixels differ from the mirrored original in any bit.
#[test]
fn negative_scale_renders_the_exact_mirror_image() {
    println!("stress_invariance (5): pixels not bit-identical to the mirror image (criterion: 0)");
    let mut total = 0;
    for mut s in suite() {
        let base = s.render().film;
        s.set_root(Transform { scale: Vec3::new(-1.0, 1.0, 1.0), ..Transform::IDENTITY });
        let m = s.render().film;
        let (w, h) = (base.width, base.height);
        let mut diff = 0;
        for y in 0..h {
            for x in 0..w {
                diff += (base.get(x, y) != m.get(w - 1 - x, y)) as usize;
            }
        }
        println!("  {:<20} {diff}", s.name);
        total += diff;
    }
    assert_eq!(total, 0);
}
