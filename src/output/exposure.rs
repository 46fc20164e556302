//! Exposure: linear radiance scaled by 2^EV before the tone map ([`super::tonemap`]), and the rule
//! that picks EV automatically from what a frame shows.
//!
//! **The automatic rule** (the "key value" of Reinhard et al. 2002, "Photographic Tone Reproduction
//! for Digital Images", eq. 1): over the pixels whose first camera sample hit geometry (the
//! background does not count), take the log-average luminance
//! `L̄ = exp(mean(ln(δ + L)))`, with `L = 0.2126 R + 0.7152 G + 0.0722 B` (Rec. 709, linear film,
//! before any exposure) and `δ = 1e−4` so that black pixels do not send it to zero; then
//! `EV = log2(0.18 / L̄)`: the exposure that puts the frame's geometric-mean luminance at middle grey.
//! EV is rounded to the nearest 1/64 stop (so that rounding noise in the film cannot make two
//! machines disagree, short of a value on a rounding edge) and clamped to [−16, +16] stops. A frame
//! with no hit pixel (or only non-finite ones) gets EV 0.
//!
//! ```
//! use raylit::output::exposure;
//! assert_eq!(exposure::scale(1.0), 2.0);
//! assert_eq!(exposure::scale(-2.0), 0.25);
//! assert!((exposure::scale(0.5) - std::f32::consts::SQRT_2).abs() < 1e-6);
//! ```

use glam::Vec3;
use raylit_systems::accel::ray::Hit;
use raylit_systems::{Film, FrameOutput};

/// The luminance the automatic rule puts the frame's log-average at (middle grey, linear).
pub const AUTO_KEY: f64 = 0.18;
/// Added to each pixel's luminance before its logarithm (linear luminance).
pub const AUTO_DELTA: f64 = 1e-4;
/// The automatic EV is clamped to ±this many stops.
pub const AUTO_EV_LIMIT: f32 = 16.0;
/// The automatic EV is a whole number of these (stops).
pub const AUTO_EV_STEP: f32 = 1.0 / 64.0;

/// 2^`ev`: the factor exposure `ev` (stops) multiplies linear radiance by. Exact for whole EVs (a
/// power of two times 2^0 = 1), so +1 EV doubles every value exactly.
pub fn scale(ev: f32) -> f32 {
    let whole = ev.floor();
    let frac = f64::from(ev - whole);
    // powi of 2 is exact; exp2(0) is 1.
    (2f64.powi(whole as i32) * frac.exp2()) as f32
}

/// Rec. 709 relative luminance of a linear RGB value.
pub fn luminance(rgb: Vec3) -> f64 {
    0.2126 * f64::from(rgb.x) + 0.7152 * f64::from(rgb.y) + 0.0722 * f64::from(rgb.z)
}

/// The log-average luminance of the hit pixels of one or more frames, accumulated in pixel order
/// (deterministic: the same films give the same bits).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LogAverage {
    /// Σ ln(δ + L) over the pixels counted.
    sum_ln: f64,
    pixels: u64,
}

impl LogAverage {
    /// The log-average of one rendered frame.
    pub fn of(frame: &FrameOutput) -> Self {
        let mut avg = Self::default();
        avg.add(&frame.film, &frame.first_hits);
        avg
    }

    /// Adds `film`'s pixels whose first sample hit something (`first_hits`, row by row, one per
    /// pixel); pixels with a non-finite or negative luminance are left out.
    pub fn add(&mut self, film: &Film, first_hits: &[Hit]) {
        debug_assert_eq!(film.pixels.len(), first_hits.len());
        for (p, h) in film.pixels.iter().zip(first_hits) {
            let l = luminance(*p);
            if h.is_hit() && l.is_finite() && l >= 0.0 {
                self.sum_ln += (AUTO_DELTA + l).ln();
                self.pixels += 1;
            }
        }
    }

    /// Pixels counted.
    pub fn pixels(&self) -> u64 {
        self.pixels
    }

    /// `exp(mean(ln(δ + L)))`, or `None` when no pixel was counted.
    pub fn luminance(&self) -> Option<f64> {
        (self.pixels > 0).then(|| (self.sum_ln / self.pixels as f64).exp())
    }

    /// The automatic exposure (stops): `log2(0.18 / L̄)`, rounded to 1/64 stop, clamped to ±16; 0
    /// when no pixel was counted.
    pub fn auto_ev(&self) -> f32 {
        let Some(l) = self.luminance() else { return 0.0 };
        let ev = (AUTO_KEY / l).log2() as f32;
        ((ev / AUTO_EV_STEP).round() * AUTO_EV_STEP).clamp(-AUTO_EV_LIMIT, AUTO_EV_LIMIT)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hit() -> Hit {
        Hit { t: 1.0, instance: 0, triangle: 0, u: 0.0, v: 0.0 }
    }

    #[test]
    fn whole_evs_are_exact_powers_of_two() {
        for ev in -40..=40 {
            assert_eq!(scale(ev as f32), 2f32.powi(ev), "{ev}");
        }
        assert_eq!(scale(0.0), 1.0);
        assert!((scale(-0.25) - 0.840_896_4).abs() < 1e-6);
        // +1 EV doubles every value exactly, and 0 EV leaves it alone.
        for v in [0.1f32, 0.3, 1.7, 1e-20, 123.456] {
            assert_eq!(v * scale(1.0), 2.0 * v);
            assert_eq!((v * scale(0.0)).to_bits(), v.to_bits());
        }
    }

    #[test]
    fn a_uniform_frame_is_exposed_to_middle_grey() {
        // Every hit pixel has luminance L: L̄ = L + δ exactly as far as the log goes.
        for l in [0.045f32, 0.18, 0.72, 2.88] {
            let film = Film { width: 2, height: 2, pixels: vec![Vec3::splat(l); 4] };
            let mut avg = LogAverage::default();
            avg.add(&film, &[hit(); 4]);
            let expected = (0.18 / (f64::from(l) + 1e-4)).log2();
            assert!((f64::from(avg.auto_ev()) - expected).abs() <= 1.0 / 128.0, "{l}: {}", avg.auto_ev());
        }
        // 0.045 is two stops under 0.18, 0.72 two over: ±2 EV, to the 1/64-stop grid.
        let ev = |l: f32| {
            let mut avg = LogAverage::default();
            avg.add(&Film { width: 1, height: 1, pixels: vec![Vec3::splat(l)] }, &[hit()]);
            avg.auto_ev()
        };
        assert_eq!(ev(0.045), 2.0);
        assert_eq!(ev(0.72), -2.0);
    }

    #[test]
    fn the_geometric_mean_is_taken_over_hit_pixels_only() {
        // Two hit pixels at 0.02 and 1.62 (geometric mean 0.18, with δ ≈ 0.18), a miss that would
        // drag it down and a NaN that would poison it.
        let film = Film {
            width: 4,
            height: 1,
            pixels: vec![Vec3::splat(0.02), Vec3::splat(1.62), Vec3::ZERO, Vec3::splat(f32::NAN)],
        };
        let hits = [hit(), hit(), Hit::MISS, hit()];
        let mut avg = LogAverage::default();
        avg.add(&film, &hits);
        assert_eq!(avg.pixels(), 2);
        let expected = ((f64::from(0.02f32) + 1e-4) * (f64::from(1.62f32) + 1e-4)).sqrt();
        assert!((avg.luminance().unwrap() - expected).abs() < 1e-9);
        assert_eq!(avg.auto_ev(), 0.0);
    }

    #[test]
    fn the_automatic_ev_is_clamped_and_defaults_to_zero() {
        assert_eq!(LogAverage::default().auto_ev(), 0.0, "nothing hit");
        let one = |l: f32| {
            let mut avg = LogAverage::default();
            avg.add(&Film { width: 1, height: 1, pixels: vec![Vec3::splat(l)] }, &[hit()]);
            avg.auto_ev()
        };
        // Black: L̄ = δ, log2(0.18 / 1e-4) ≈ 10.8 stops, inside the limit.
        assert!((one(0.0) - 10.8125).abs() < 1e-6, "{}", one(0.0));
        assert_eq!(one(1e12), -AUTO_EV_LIMIT);
        // Colour counts by its luminance: pure green at 0.18 / 0.7152 is middle grey.
        let mut avg = LogAverage::default();
        avg.add(&Film { width: 1, height: 1, pixels: vec![Vec3::new(0.0, 0.18 / 0.7152, 0.0)] }, &[hit()]);
        assert!(avg.auto_ev().abs() <= 1.0 / 64.0);
    }
}
