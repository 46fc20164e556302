//! The specular power `x^y` of the Phong term, `max(n·h, 0)^ns`, computed the same way one value at a
//! time ([`power`]) and eight at a time ([`PowerLanes`]: AVX2 where the CPU has it, the scalar
//! function per lane elsewhere), so that the packet and single-point shading paths give the same
//! bits, whatever the platform's `libm`.
//!
//! For `0 ≤ x ≤ 2` and `0 < y ≤ 65536` (every Phong base, and the shininess of every material but
//! an absurd one) the power is evaluated in f64 as `2^(y·log2 x)`:
//! - `log2 x`: `x = m·2^e` with `m` in `[√½, √2)`, and `ln m = 2·atanh(s)`, `s = (m − 1)/(m + 1)`,
//!   `|s| ≤ 0.1716`, summed to the `s^17` term (the first term left out is below `1e-16` of the sum;
//!   the series is the textbook one, e.g. Abramowitz & Stegun 4.1.27).
//! - `2^z`: `z = n + f` with `n` the nearest integer, `2^f = e^(f·ln 2)` by its Taylor series to
//!   degree 12 (`|f·ln 2| ≤ 0.347`; the first term left out is below `2e-16`), times `2^n` built in
//!   the exponent bits.
//!
//! The f64 value is within about `1e-14` (relative) of the exact power, so its one rounding to f32 is
//! the correctly rounded result except where the exact power lies within that distance of a
//! rounding boundary (`power_is_the_correctly_rounded_power` compares a million results with the f64
//! power rounded to f32; docs/accuracy.md has the figures). Outside that domain (a negative, NaN or
//! infinite argument, `y = 0`, `y > 65536`) [`power`] is `f32::powf`, in the lanes too.

/// `1/(2k + 1)`, `k = 0..=8`: the series of `atanh(s)/s` in `s²`.
const ATANH_SERIES: [f64; 9] = [1.0, 1.0 / 3.0, 1.0 / 5.0, 1.0 / 7.0, 1.0 / 9.0, 1.0 / 11.0, 1.0 / 13.0, 1.0 / 15.0, 1.0 / 17.0];

/// `1/k!`, `k = 0..=12`: the Taylor series of `e^t`.
const EXP_SERIES: [f64; 13] = [
    1.0,
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362880.0,
    1.0 / 3628800.0,
    1.0 / 39916800.0,
    1.0 / 479001600.0,
];

/// Largest exponent evaluated in f64; larger ones go to `f32::powf`.
const MAX_EXPONENT: f32 = 65536.0;

/// Below this `y·log2 x` the power rounds to 0 in f32 (it is under `2^-151`, less than half the
/// smallest subnormal); above [`OVERFLOW`] it is infinite.
const UNDERFLOW: f64 = -151.0;
const OVERFLOW: f64 = 128.0;

/// Whether `(x, y)` is in the domain evaluated in f64 (see the module doc).
#[inline(always)]
fn in_domain(x: f32, y: f32) -> bool {
    (0.0..=2.0).contains(&x) && y > 0.0 && y <= MAX_EXPONENT
}

/// `x^y` as the module doc describes: correctly rounded in all but rare cases on the domain, and
/// `f32::powf` outside it.
#[inline]
pub fn power(x: f32, y: f32) -> f32 {
    if !in_domain(x, y) {
        return x.powf(y);
    }
    if x == 0.0 {
        return 0.0;
    }
    let z = y as f64 * log2(x as f64);
    if z < UNDERFLOW {
        0.0
    } else if z > OVERFLOW {
        f32::INFINITY
    } else {
        exp2(z) as f32
    }
}

/// `log2 x` for a positive, finite, normal f64 `x` (every positive f32 is one).
#[inline(always)]
fn log2(x: f64) -> f64 {
    let bits = x.to_bits();
    let mut e = ((bits >> 52) as i64 - 1023) as f64;
    let mut m = f64::from_bits((bits & MANTISSA) | ONE);
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        e += 1.0;
    }
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let mut p = ATANH_SERIES[8];
    for c in ATANH_SERIES[..8].iter().rev() {
        p = p * s2 + c;
    }
    e + (2.0 * s) * p * std::f64::consts::LOG2_E
}

/// `2^z` for `z` in `[UNDERFLOW, OVERFLOW]`.
#[inline(always)]
fn exp2(z: f64) -> f64 {
    let n = z.round_ties_even();
    let t = (z - n) * std::f64::consts::LN_2;
    let mut p = EXP_SERIES[12];
    for c in EXP_SERIES[..12].iter().rev() {
        p = p * t + c;
    }
    p * f64::from_bits(((n as i64 + 1023) as u64) << 52)
}

const MANTISSA: u64 = (1 << 52) - 1;
const ONE: u64 = 0x3ff0_0000_0000_0000;

/// [`power`] for eight bases and exponents at once, lane by lane the same bits.
pub trait PowerLanes {
    /// `out[l] = power(x[l], y[l])` for the lanes of `mask`; the other lanes of `out` are 0.
    ///
    /// # Safety
    /// The CPU has the instruction set of the implementation.
    unsafe fn power8(x: &[f32; 8], y: &[f32; 8], mask: u32) -> [f32; 8];
}

/// [`power`] lane by lane.
pub struct ScalarPower;

impl PowerLanes for ScalarPower {
    #[inline(always)]
    unsafe fn power8(x: &[f32; 8], y: &[f32; 8], mask: u32) -> [f32; 8] {
        let mut out = [0.0; 8];
        for (l, o) in out.iter_mut().enumerate() {
            if mask >> l & 1 != 0 {
                *o = power(x[l], y[l]);
            }
        }
        out
    }
}

/// [`power`] four lanes of f64 at a time in AVX2 registers, each operation the scalar one.
#[cfg(target_arch = "x86_64")]
pub struct Avx2Power;

#[cfg(target_arch = "x86_64")]
impl PowerLanes for Avx2Power {
    #[inline(always)]
    unsafe fn power8(x: &[f32; 8], y: &[f32; 8], mask: u32) -> [f32; 8] {
        use std::arch::x86_64::*;
        let (xv, yv) = (_mm256_loadu_ps(x.as_ptr()), _mm256_loadu_ps(y.as_ptr()));
        // `in_domain`, lane by lane (a NaN fails every comparison, as there).
        let inside = _mm256_and_ps(
            _mm256_and_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(xv, _mm256_setzero_ps()), _mm256_cmp_ps::<_CMP_LE_OQ>(xv, _mm256_set1_ps(2.0))),
            _mm256_and_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(yv, _mm256_setzero_ps()), _mm256_cmp_ps::<_CMP_LE_OQ>(yv, _mm256_set1_ps(MAX_EXPONENT))),
        );
        let outside = mask & !(_mm256_movemask_ps(inside) as u32);
        let mut halves = [_mm_setzero_ps(); 2];
        for (half, out) in halves.iter_mut().enumerate() {
            let (xs, ys) = if half == 0 {
                (_mm256_cvtps_pd(_mm256_castps256_ps128(xv)), _mm256_cvtps_pd(_mm256_castps256_ps128(yv)))
            } else {
                (_mm256_cvtps_pd(_mm256_extractf128_ps::<1>(xv)), _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(yv)))
            };
            // log2: exponent and mantissa from the bits (the exponent, an integer below 2^11, is
            // made a double exactly by placing it in the mantissa of 2^52 and subtracting 2^52).
            let bits = _mm256_castpd_si256(xs);
            let two52 = _mm256_set1_pd(4503599627370496.0);
            let biased = _mm256_castsi256_pd(_mm256_or_si256(_mm256_srli_epi64::<52>(bits), _mm256_castpd_si256(two52)));
            let mut e = _mm256_sub_pd(_mm256_sub_pd(biased, two52), _mm256_set1_pd(1023.0));
            let mut m = _mm256_castsi256_pd(_mm256_or_si256(_mm256_and_si256(bits, _mm256_set1_epi64x(MANTISSA as i64)), _mm256_set1_epi64x(ONE as i64)));
            let big = _mm256_cmp_pd::<_CMP_GT_OQ>(m, _mm256_set1_pd(std::f64::consts::SQRT_2));
            m = _mm256_blendv_pd(m, _mm256_mul_pd(m, _mm256_set1_pd(0.5)), big);
            e = _mm256_blendv_pd(e, _mm256_add_pd(e, _mm256_set1_pd(1.0)), big);
            let one = _mm256_set1_pd(1.0);
            let s = _mm256_div_pd(_mm256_sub_pd(m, one), _mm256_add_pd(m, one));
            let s2 = _mm256_mul_pd(s, s);
            let mut p = _mm256_set1_pd(ATANH_SERIES[8]);
            for &c in ATANH_SERIES[..8].iter().rev() {
                p = _mm256_add_pd(_mm256_mul_pd(p, s2), _mm256_set1_pd(c));
            }
            let ln = _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(_mm256_set1_pd(2.0), s), p), _mm256_set1_pd(std::f64::consts::LOG2_E));
            let z = _mm256_mul_pd(ys, _mm256_add_pd(e, ln));
            // exp2: 2^n from the integer n (|n| < 2^11) placed in the mantissa of 2^52, its bits
            // shifted up into the exponent field.
            let n = _mm256_round_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(z);
            let t = _mm256_mul_pd(_mm256_sub_pd(z, n), _mm256_set1_pd(std::f64::consts::LN_2));
            let mut q = _mm256_set1_pd(EXP_SERIES[12]);
            for &c in EXP_SERIES[..12].iter().rev() {
                q = _mm256_add_pd(_mm256_mul_pd(q, t), _mm256_set1_pd(c));
            }
            // Lanes outside [UNDERFLOW, OVERFLOW] are replaced below; clamp n so their scale is a
            // number.
            let n_clamped = _mm256_min_pd(_mm256_max_pd(n, _mm256_set1_pd(UNDERFLOW)), _mm256_set1_pd(OVERFLOW));
            let field = _mm256_castpd_si256(_mm256_add_pd(n_clamped, _mm256_set1_pd(4503599627370496.0 + 1023.0)));
            let scale = _mm256_castsi256_pd(_mm256_slli_epi64::<52>(field));
            let mut r = _mm256_mul_pd(q, scale);
            r = _mm256_blendv_pd(r, _mm256_setzero_pd(), _mm256_cmp_pd::<_CMP_LT_OQ>(z, _mm256_set1_pd(UNDERFLOW)));
            r = _mm256_blendv_pd(r, _mm256_set1_pd(f64::INFINITY), _mm256_cmp_pd::<_CMP_GT_OQ>(z, _mm256_set1_pd(OVERFLOW)));
            r = _mm256_blendv_pd(r, _mm256_setzero_pd(), _mm256_cmp_pd::<_CMP_EQ_OQ>(xs, _mm256_setzero_pd()));
            *out = _mm256_cvtpd_ps(r);
        }
        // Lanes outside `mask` are 0.
        let lane_bits = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
        let active = _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(mask as i32), lane_bits), lane_bits);
        let mut out = [0.0f32; 8];
        _mm256_storeu_ps(out.as_mut_ptr(), _mm256_and_ps(_mm256_set_m128(halves[1], halves[0]), _mm256_castsi256_ps(active)));
        if outside != 0 {
            for (l, o) in out.iter_mut().enumerate() {
                if outside >> l & 1 != 0 {
                    *o = x[l].powf(y[l]);
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::rng::Rng;

    /// A base and an exponent as shading meets them: bases near 1 (highlights), anywhere in
    /// `[0, 1]`, exact 0 and 1, a little above 1 (rounding of `n·h`), tiny; exponents from the
    /// roughness mapping's range, integers, fractions, and the extremes of the domain.
    fn sample(rng: &mut Rng, i: usize) -> (f32, f32) {
        let x = match i % 7 {
            0 => 1.0 - rng.f32() * rng.f32() * 0.05,
            1 | 2 => rng.f32(),
            3 => [0.0, 1.0, 2.0, f32::MIN_POSITIVE, 1e-45, 1.0 + f32::EPSILON][rng.below(6)],
            4 => 1.0 + rng.f32() * 1e-3,
            5 => rng.f32() * 1e-6,
            _ => rng.range(0.9, 1.0),
        };
        let y = match i % 5 {
            0 => rng.range(0.0, 1248.0),
            1 => (1 + rng.below(256)) as f32,
            2 => rng.range(0.0, 1.0),
            3 => [f32::MIN_POSITIVE, 1e-45, 65536.0, 30.0, 0.5][rng.below(5)],
            _ => rng.range(1.0, 200.0),
        };
        (x, y)
    }

    #[test]
    fn power_is_the_correctly_rounded_power() {
        let mut rng = Rng(7);
        let (mut differ_from_libm, mut at_a_boundary) = (0, 0);
        for i in 0..1_000_000 {
            let (x, y) = sample(&mut rng, i);
            // The f64 power (within an ulp of f64) rounded once: the correctly rounded f32 unless it
            // lies next to the midpoint between two f32s, where either neighbour is as good.
            let exact = (x as f64).powf(y as f64);
            let want = exact as f32;
            let got = power(x, y);
            if got.to_bits() != want.to_bits() {
                let midpoint = (got as f64 + want as f64) / 2.0;
                let near = (exact - midpoint).abs() <= 1e-12 * exact;
                assert!(near && got.to_bits().abs_diff(want.to_bits()) == 1, "{x:e}^{y:e}: {got:e}, correctly rounded {want:e}");
                at_a_boundary += 1;
            }
            differ_from_libm += (x.powf(y).to_bits() != got.to_bits()) as u32;
        }
        assert!(at_a_boundary <= 2, "{at_a_boundary} results next to a rounding boundary");
        // Printed, not asserted: the platform's powf is not this function's oracle.
        eprintln!("of 1000000: {at_a_boundary} next to a rounding boundary; f32::powf differs in {differ_from_libm}");
    }

    #[test]
    fn outside_the_domain_it_is_powf() {
        let xs = [-1.0, -0.0, 0.0, 0.5, 1.0, 2.5, 1e30, f32::INFINITY, f32::NAN];
        let ys = [-2.0, -0.0, 0.0, 0.5, 3.0, 65536.5, 1e9, f32::INFINITY, f32::NAN];
        for x in xs {
            for y in ys {
                if in_domain(x, y) {
                    continue;
                }
                let (got, want) = (power(x, y), x.powf(y));
                assert!(got.to_bits() == want.to_bits(), "{x}^{y}: {got}, powf {want}");
            }
        }
        assert_eq!(power(0.0, 3.0).to_bits(), 0.0f32.to_bits());
        assert_eq!(power(1.0, 1248.0), 1.0);
        assert_eq!(power(0.5, 200.0), 0.0, "below half the smallest subnormal");
        assert_eq!(power(2.0, 200.0), f32::INFINITY);
        assert_eq!(power(0.5, 149.0), f32::from_bits(1), "2^-149, the smallest subnormal");
    }

    fn lanes_match<P: PowerLanes>(name: &str) {
        let mut rng = Rng(11);
        let odd = [-1.0, f32::NAN, f32::INFINITY, 3.0, 0.0, 1e-40];
        for round in 0..100_000 {
            let (mut x, mut y) = ([0.0f32; 8], [0.0f32; 8]);
            for l in 0..8 {
                (x[l], y[l]) = sample(&mut rng, round * 8 + l);
                if rng.below(50) == 0 {
                    x[l] = odd[rng.below(odd.len())];
                }
                if rng.below(50) == 0 {
                    y[l] = odd[rng.below(odd.len())];
                }
            }
            let mask = rng.below(256) as u32;
            // SAFETY: the caller checked the instruction set.
            let got = unsafe { P::power8(&x, &y, mask) };
            for l in 0..8 {
                let want = if mask >> l & 1 != 0 { power(x[l], y[l]) } else { 0.0 };
                assert!(got[l].to_bits() == want.to_bits(), "{name}, lane {l}: {}^{} = {}, scalar {want}", x[l], y[l], got[l]);
            }
        }
    }

    #[test]
    fn lanes_are_the_scalar_power_bit_for_bit() {
        lanes_match::<ScalarPower>("scalar");
        #[cfg(target_arch = "x86_64")]
        {
            #[target_feature(enable = "avx,avx2")]
            unsafe fn run() {
                lanes_match::<Avx2Power>("avx2")
            }
            if crate::accel::packet::simd::avx2::available() {
                // SAFETY: the CPU has AVX2.
                unsafe { run() }
            } else {
                eprintln!("AVX2 not available: only the scalar lanes were compared");
            }
        }
    }
}
