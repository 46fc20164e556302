//! The sRGB transfer function (IEC 61966-2-1), in f32 (the renderer's films, texture decoding, bake
//! previews) and f64 (the reference renderer's films, FLIP), and its 8-bit quantisation.
//!
//! Both widths evaluate the same expressions on the same literal constants, written once below: the
//! f32 functions compute in f32 throughout and the f64 ones in f64, so neither rounds through the
//! other.
//!
//! ```
//! use raylit::output::srgb;
//! assert_eq!(srgb::encode8(0.5f32), 188); // 0.5 linear is 0.7354 encoded
//! assert_eq!(srgb::encode8(0.5f64), 188);
//! assert!((srgb::decode(0.5f32) - 0.214_041_14).abs() < 1e-6);
//! assert_eq!(srgb::decode8::<f64>(255), 1.0);
//! ```

/// A float width the transfer function is defined for: `f32` and `f64`.
pub trait Channel: Copy + sealed::Sealed {
    #[doc(hidden)]
    fn encode(self) -> Self;
    #[doc(hidden)]
    fn decode(self) -> Self;
    #[doc(hidden)]
    fn quantise(self) -> u8;
    #[doc(hidden)]
    fn from_code(code: u8) -> Self;
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// The curve, once, for each float type.
macro_rules! transfer {
    ($t:ty) => {
        impl Channel for $t {
            #[inline]
            fn encode(self) -> $t {
                let v = self.clamp(0.0, 1.0);
                if v <= 0.003_130_8 {
                    12.92 * v
                } else {
                    1.055 * v.powf(1.0 / 2.4) - 0.055
                }
            }
            #[inline]
            fn decode(self) -> $t {
                if self <= 0.04045 {
                    self / 12.92
                } else {
                    ((self + 0.055) / 1.055).powf(2.4)
                }
            }
            #[inline]
            fn quantise(self) -> u8 {
                if self.is_nan() {
                    return 0;
                }
                // In [0, 255.5]: truncation is rounding to nearest; `as` saturates at 255.
                (self.encode() * 255.0 + 0.5) as u8
            }
            #[inline]
            fn from_code(code: u8) -> $t {
                (<$t>::from(code) / 255.0).decode()
            }
        }
    };
}

transfer!(f32);
transfer!(f64);

/// Linear value → encoded value, clamped to [0, 1] first (NaN stays NaN).
#[inline]
pub fn encode<T: Channel>(linear: T) -> T {
    linear.encode()
}

/// Encoded value → linear, not clamped (float textures may hold values outside [0, 1]).
#[inline]
pub fn decode<T: Channel>(encoded: T) -> T {
    encoded.decode()
}

/// Linear value → 8-bit code: clamped to [0, 1], encoded, rounded to nearest. NaN gives 0.
#[inline]
pub fn encode8<T: Channel>(linear: T) -> u8 {
    linear.quantise()
}

/// 8-bit code → linear value.
#[inline]
pub fn decode8<T: Channel>(code: u8) -> T {
    T::from_code(code)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The f32 8-bit encoding the film, preview and test code each carried before this module.
    fn reference_f32(v: f32) -> u8 {
        if v.is_nan() {
            return 0;
        }
        let v = v.clamp(0.0, 1.0);
        let e = if v <= 0.003_130_8 { 12.92 * v } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
        (e * 255.0 + 0.5) as u8
    }

    /// The f64 one (FLIP, the accuracy report, the test suites).
    fn reference_f64(x: f64) -> u8 {
        let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
        let v = if x <= 0.003_130_8 { 12.92 * x } else { 1.055 * x.powf(1.0 / 2.4) - 0.055 };
        (v * 255.0 + 0.5).floor() as u8
    }

    /// Inputs: 2^16 spread over [0, 1], every f32 within 64 ulps of each code's midpoint, and edges.
    fn inputs() -> Vec<f32> {
        let mut v: Vec<f32> = (0..=1u32 << 16).map(|i| i as f32 / (1u32 << 16) as f32).collect();
        for code in 0..255u32 {
            // The linear value whose encoding is halfway between two codes.
            let mid = decode((code as f64 + 0.5) / 255.0) as f32;
            for d in -64i32..=64 {
                v.push(f32::from_bits((mid.to_bits() as i32 + d) as u32));
            }
        }
        v.extend([
            0.0, -0.0, 1.0, 0.003_130_8, 0.003_130_7, 0.003_130_9, -1.0, 2.0, 1e-30, f32::MIN_POSITIVE, f32::EPSILON,
            1.0 - f32::EPSILON, 1.0 + f32::EPSILON, f32::INFINITY, f32::NEG_INFINITY, f32::NAN, f32::MAX, f32::MIN,
        ]);
        v
    }

    #[test]
    fn f32_codes_are_those_of_the_previous_formula() {
        for x in inputs() {
            assert_eq!(encode8(x), reference_f32(x), "{x:e} ({:#x})", x.to_bits());
        }
    }

    #[test]
    fn f64_codes_are_those_of_the_previous_formula() {
        for x in inputs() {
            let x = x as f64;
            for y in [x, x + 1e-12, x - 1e-12] {
                assert_eq!(encode8(y), reference_f64(y), "{y:e}");
            }
        }
    }

    #[test]
    fn decoding_is_the_previous_formula_in_both_widths() {
        let f32_ref = |e: f32| if e <= 0.04045 { e / 12.92 } else { ((e + 0.055) / 1.055).powf(2.4) };
        let f64_ref = |c: u8| {
            let v = c as f64 / 255.0;
            if v <= 0.04045 { v / 12.92 } else { ((v + 0.055) / 1.055).powf(2.4) }
        };
        for code in 0..=255u8 {
            assert_eq!(decode8::<f64>(code).to_bits(), f64_ref(code).to_bits(), "{code}");
            let e = f32::from(code) / 255.0;
            assert_eq!(decode8::<f32>(code).to_bits(), f32_ref(e).to_bits(), "{code}");
        }
        for x in inputs().into_iter().filter(|x| x.is_finite()) {
            assert_eq!(decode(x).to_bits(), f32_ref(x).to_bits(), "{x:e}");
        }
    }

    #[test]
    fn encoding_matches_the_standard_at_known_points() {
        assert_eq!(encode8(0.0f32), 0);
        assert_eq!(encode8(1.0f32), 255);
        assert_eq!(encode8(2.0f32), 255);
        assert_eq!(encode8(-1.0f32), 0);
        // 0.5 linear is 0.7354 sRGB → code 188 (IEC 61966-2-1).
        assert_eq!(encode8(0.5f32), 188);
        assert_eq!(encode8(0.5f64), 188);
        assert_eq!(encode8(f32::NAN), 0);
        assert_eq!(encode8(f64::NAN), 0);
        assert!((encode(0.5f64) - 0.735_356_983).abs() < 1e-8);
        assert!(encode(f32::NAN).is_nan());
        // Each code decodes to a value that encodes back to it.
        for code in 0..=255u8 {
            assert_eq!(encode8(decode8::<f64>(code)), code);
            assert_eq!(encode8(decode8::<f32>(code)), code);
        }
    }

    #[test]
    fn decoding_matches_the_standard() {
        assert_eq!(decode(0.0f32), 0.0);
        assert!((decode(1.0f32) - 1.0).abs() < 1e-6);
        assert!((decode(0.04045f32) - 0.04045 / 12.92).abs() < 1e-7, "linear segment");
        assert!((decode(0.5f32) - 0.214_041_14).abs() < 1e-6, "mid grey");
        // Continuous at the knee.
        assert!((decode(0.040_451f32) - decode(0.040_449f32)).abs() < 1e-6);
    }
}
