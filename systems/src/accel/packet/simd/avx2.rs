//! AVX2 lanes (K = 8). Only the float part of AVX is used for arithmetic; AVX2 is required for the
//! integer mask expansion. Chosen at run time ([`crate::accel::packet::Isa::detect`]).

use std::arch::x86_64::*;

use super::Backend;

/// Whether this CPU runs the AVX2 kernels: AVX and AVX2, and the bit-manipulation instructions that
/// every AVX2 CPU also has (BMI1, BMI2, LZCNT, POPCNT), which the kernels are compiled with so that
/// lane masks are counted and walked in one instruction each (without POPCNT, `count_ones` is a
/// dozen instructions, and the packet walk counts its active lanes at every node).
/// Detected once; the single-ray walks ask for every ray.
#[inline]
pub fn available() -> bool {
    static DETECTED: std::sync::LazyLock<bool> =
        std::sync::LazyLock::new(|| is_x86_feature_detected!("avx") && is_x86_feature_detected!("avx2") && has_bit_manipulation());
    *DETECTED
}

/// Whether this CPU has the bit-manipulation instructions the AVX2 and AVX-512 kernels are compiled
/// with: BMI1, BMI2, LZCNT and POPCNT.
pub(super) fn has_bit_manipulation() -> bool {
    is_x86_feature_detected!("bmi1") && is_x86_feature_detected!("bmi2") && is_x86_feature_detected!("lzcnt") && is_x86_feature_detected!("popcnt")
}

/// Eight lanes in one `__m256`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Avx2;

impl Backend<8> for Avx2 {
    type F = __m256;
    type M = __m256;
    const NAME: &'static str = "avx2";

    #[inline(always)]
    unsafe fn splat(x: f32) -> __m256 {
        _mm256_set1_ps(x)
    }
    #[inline(always)]
    unsafe fn load(a: &[f32; 8]) -> __m256 {
        _mm256_loadu_ps(a.as_ptr())
    }
    #[inline(always)]
    unsafe fn store(a: &mut [f32; 8], v: __m256) {
        _mm256_storeu_ps(a.as_mut_ptr(), v)
    }
    #[inline(always)]
    unsafe fn add(a: __m256, b: __m256) -> __m256 {
        _mm256_add_ps(a, b)
    }
    #[inline(always)]
    unsafe fn sub(a: __m256, b: __m256) -> __m256 {
        _mm256_sub_ps(a, b)
    }
    #[inline(always)]
    unsafe fn mul(a: __m256, b: __m256) -> __m256 {
        _mm256_mul_ps(a, b)
    }
    #[inline(always)]
    unsafe fn div(a: __m256, b: __m256) -> __m256 {
        _mm256_div_ps(a, b)
    }
    #[inline(always)]
    unsafe fn min(a: __m256, b: __m256) -> __m256 {
        _mm256_min_ps(a, b)
    }
    #[inline(always)]
    unsafe fn max(a: __m256, b: __m256) -> __m256 {
        _mm256_max_ps(a, b)
    }
    #[inline(always)]
    unsafe fn sqrt(a: __m256) -> __m256 {
        _mm256_sqrt_ps(a)
    }
    #[inline(always)]
    unsafe fn abs(a: __m256) -> __m256 {
        _mm256_andnot_ps(_mm256_set1_ps(-0.0), a)
    }
    #[inline(always)]
    unsafe fn copysign(mag: __m256, sign: __m256) -> __m256 {
        let s = _mm256_set1_ps(-0.0);
        _mm256_or_ps(_mm256_andnot_ps(s, mag), _mm256_and_ps(s, sign))
    }
    #[inline(always)]
    unsafe fn lt(a: __m256, b: __m256) -> __m256 {
        _mm256_cmp_ps::<_CMP_LT_OQ>(a, b)
    }
    #[inline(always)]
    unsafe fn le(a: __m256, b: __m256) -> __m256 {
        _mm256_cmp_ps::<_CMP_LE_OQ>(a, b)
    }
    #[inline(always)]
    unsafe fn gt(a: __m256, b: __m256) -> __m256 {
        _mm256_cmp_ps::<_CMP_GT_OQ>(a, b)
    }
    #[inline(always)]
    unsafe fn eq(a: __m256, b: __m256) -> __m256 {
        _mm256_cmp_ps::<_CMP_EQ_OQ>(a, b)
    }
    #[inline(always)]
    unsafe fn or(a: __m256, b: __m256) -> __m256 {
        _mm256_or_ps(a, b)
    }
    #[inline(always)]
    unsafe fn and(a: __m256, b: __m256) -> __m256 {
        _mm256_and_ps(a, b)
    }
    #[inline(always)]
    unsafe fn bits(m: __m256) -> u32 {
        _mm256_movemask_ps(m) as u32
    }
    #[inline(always)]
    unsafe fn from_bits(bits: u32) -> __m256 {
        let lane = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
        let b = _mm256_and_si256(_mm256_set1_epi32(bits as i32), lane);
        _mm256_castsi256_ps(_mm256_cmpeq_epi32(b, lane))
    }
    #[inline(always)]
    unsafe fn select(m: __m256, a: __m256, b: __m256) -> __m256 {
        _mm256_blendv_ps(b, a, m)
    }
    type I = __m256i;
    #[inline(always)]
    unsafe fn group_index(active: u32, g: usize) -> __m256i {
        let from: [u32; 8] = super::group_lanes(active, g);
        _mm256_loadu_si256(from.as_ptr() as *const __m256i)
    }
    #[inline(always)]
    unsafe fn permute(v: __m256, from: __m256i) -> __m256 {
        _mm256_permutevar8x32_ps(v, from)
    }
    #[inline(always)]
    unsafe fn repeat4(a: &[f32; 4]) -> __m256 {
        let x = _mm_loadu_ps(a.as_ptr());
        _mm256_set_m128(x, x)
    }
    /// Each vector loaded as 8 + 4 bytes (no read past its 12) into `(x, y, z, 0)`, then the two
    /// 4×4 halves transposed.
    #[inline(always)]
    unsafe fn gather3(base: *const [f32; 3], index: &[usize; 8]) -> [__m256; 3] {
        let row = |i: usize| {
            let p = base.add(index[i]) as *const f32;
            _mm_movelh_ps(_mm_castpd_ps(_mm_load_sd(p as *const f64)), _mm_load_ss(p.add(2)))
        };
        let a0 = _mm256_set_m128(row(4), row(0));
        let a1 = _mm256_set_m128(row(5), row(1));
        let a2 = _mm256_set_m128(row(6), row(2));
        let a3 = _mm256_set_m128(row(7), row(3));
        let (t0, t1) = (_mm256_unpacklo_ps(a0, a1), _mm256_unpackhi_ps(a0, a1));
        let (t2, t3) = (_mm256_unpacklo_ps(a2, a3), _mm256_unpackhi_ps(a2, a3));
        [_mm256_shuffle_ps::<0b01_00_01_00>(t0, t2), _mm256_shuffle_ps::<0b11_10_11_10>(t0, t2), _mm256_shuffle_ps::<0b01_00_01_00>(t1, t3)]
    }
    #[inline(always)]
    unsafe fn cross_scale(m: __m256) -> __m256 {
        let e = _mm256_and_si256(_mm256_srli_epi32::<23>(_mm256_castps_si256(m)), _mm256_set1_epi32(0xff));
        let k = _mm256_slli_epi32::<23>(_mm256_max_epi32(_mm256_sub_epi32(_mm256_set1_epi32(254), e), _mm256_set1_epi32(1)));
        let unscaled = _mm256_or_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(e, _mm256_set1_epi32(0xff))), _mm256_cmp_ps::<_CMP_EQ_OQ>(m, _mm256_setzero_ps()));
        _mm256_blendv_ps(_mm256_castsi256_ps(k), _mm256_set1_ps(1.0), unscaled)
    }
    #[inline(always)]
    unsafe fn store_interleaved(v: &[__m256; 3], out: *mut [f32; 3]) {
        // The 24 floats x0 y0 z0 x1 … z7 as three vectors: lane j of vector q is component
        // (8q + j) % 3 of point (8q + j) / 3, so each axis is permuted to the points of vector q
        // and the lanes blended by component (blend bit j set: the second operand).
        let out = out as *mut f32;
        let p0 = _mm256_setr_epi32(0, 0, 0, 1, 1, 1, 2, 2);
        let p1 = _mm256_setr_epi32(2, 3, 3, 3, 4, 4, 4, 5);
        let p2 = _mm256_setr_epi32(5, 5, 6, 6, 6, 7, 7, 7);
        let [x, y, z] = *v;
        let q0 = _mm256_blend_ps::<0x24>(_mm256_blend_ps::<0x92>(_mm256_permutevar8x32_ps(x, p0), _mm256_permutevar8x32_ps(y, p0)), _mm256_permutevar8x32_ps(z, p0));
        let q1 = _mm256_blend_ps::<0x49>(_mm256_blend_ps::<0x24>(_mm256_permutevar8x32_ps(x, p1), _mm256_permutevar8x32_ps(y, p1)), _mm256_permutevar8x32_ps(z, p1));
        let q2 = _mm256_blend_ps::<0x92>(_mm256_blend_ps::<0x49>(_mm256_permutevar8x32_ps(x, p2), _mm256_permutevar8x32_ps(y, p2)), _mm256_permutevar8x32_ps(z, p2));
        _mm256_storeu_ps(out, q0);
        _mm256_storeu_ps(out.add(8), q1);
        _mm256_storeu_ps(out.add(16), q2);
    }
    #[inline(always)]
    unsafe fn nudge(x: __m256, direction: __m256) -> __m256 {
        // `next_down(x)` is `-next_up(-x)`: flip the sign where going down, step up, flip back.
        // `next_up` on the bits: ±0 becomes the smallest subnormal, NaN and +∞ stay, other values
        // step one away from zero when positive and toward it when negative.
        let zero = _mm256_setzero_ps();
        let down = _mm256_cmp_ps::<_CMP_LT_OQ>(direction, zero);
        let moved = _mm256_or_ps(down, _mm256_cmp_ps::<_CMP_GT_OQ>(direction, zero));
        let flip = _mm256_and_si256(_mm256_castps_si256(down), _mm256_set1_epi32(i32::MIN));
        let y = _mm256_xor_si256(_mm256_castps_si256(x), flip);
        let magnitude = _mm256_and_si256(y, _mm256_set1_epi32(i32::MAX));
        let step = _mm256_or_si256(_mm256_srai_epi32::<31>(y), _mm256_set1_epi32(1));
        let stepped = _mm256_add_epi32(y, step);
        let infinity = _mm256_set1_epi32(0x7f80_0000);
        let keep = _mm256_or_si256(_mm256_cmpgt_epi32(magnitude, infinity), _mm256_cmpeq_epi32(y, infinity));
        let up = _mm256_blendv_epi8(stepped, y, keep);
        let up = _mm256_blendv_epi8(up, _mm256_set1_epi32(1), _mm256_cmpeq_epi32(magnitude, _mm256_setzero_si256()));
        let result = _mm256_castsi256_ps(_mm256_xor_si256(up, flip));
        _mm256_blendv_ps(x, result, moved)
    }
}

impl super::PairBackend for Avx2 {
    #[inline(always)]
    unsafe fn load_pair(lo: &[f32; 4], hi: &[f32; 4]) -> __m256 {
        _mm256_loadu2_m128(hi.as_ptr(), lo.as_ptr())
    }
}
