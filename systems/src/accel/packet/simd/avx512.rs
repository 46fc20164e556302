//! AVX-512F lanes (K = 16), with the comparison results in mask registers. Chosen at run time
//! ([`crate::accel::packet::Isa::detect`]).

use std::arch::x86_64::*;

use super::Backend;

/// Whether this CPU runs the AVX-512 kernels: AVX-512F and the bit-manipulation instructions they are
/// compiled with (as for AVX2, [`super::avx2::available`]).
pub fn available() -> bool {
    static DETECTED: std::sync::LazyLock<bool> = std::sync::LazyLock::new(|| is_x86_feature_detected!("avx512f") && super::avx2::has_bit_manipulation());
    *DETECTED
}

/// Sixteen lanes in one `__m512`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Avx512;

impl Backend<16> for Avx512 {
    type F = __m512;
    type M = __mmask16;
    const NAME: &'static str = "avx512f";

    #[inline(always)]
    unsafe fn splat(x: f32) -> __m512 {
        _mm512_set1_ps(x)
    }
    #[inline(always)]
    unsafe fn load(a: &[f32; 16]) -> __m512 {
        _mm512_loadu_ps(a.as_ptr())
    }
    #[inline(always)]
    unsafe fn store(a: &mut [f32; 16], v: __m512) {
        _mm512_storeu_ps(a.as_mut_ptr(), v)
    }
    #[inline(always)]
    unsafe fn add(a: __m512, b: __m512) -> __m512 {
        _mm512_add_ps(a, b)
    }
    #[inline(always)]
    unsafe fn sub(a: __m512, b: __m512) -> __m512 {
        _mm512_sub_ps(a, b)
    }
    #[inline(always)]
    unsafe fn mul(a: __m512, b: __m512) -> __m512 {
        _mm512_mul_ps(a, b)
    }
    #[inline(always)]
    unsafe fn div(a: __m512, b: __m512) -> __m512 {
        _mm512_div_ps(a, b)
    }
    #[inline(always)]
    unsafe fn min(a: __m512, b: __m512) -> __m512 {
        _mm512_min_ps(a, b)
    }
    #[inline(always)]
    unsafe fn max(a: __m512, b: __m512) -> __m512 {
        _mm512_max_ps(a, b)
    }
    #[inline(always)]
    unsafe fn sqrt(a: __m512) -> __m512 {
        _mm512_sqrt_ps(a)
    }
    #[inline(always)]
    unsafe fn abs(a: __m512) -> __m512 {
        _mm512_abs_ps(a)
    }
    #[inline(always)]
    unsafe fn copysign(mag: __m512, sign: __m512) -> __m512 {
        let s = _mm512_set1_epi32(i32::MIN);
        let m = _mm512_castps_si512(mag);
        let g = _mm512_castps_si512(sign);
        _mm512_castsi512_ps(_mm512_or_si512(_mm512_andnot_si512(s, m), _mm512_and_si512(s, g)))
    }
    #[inline(always)]
    unsafe fn lt(a: __m512, b: __m512) -> __mmask16 {
        _mm512_cmp_ps_mask::<_CMP_LT_OQ>(a, b)
    }
    #[inline(always)]
    unsafe fn le(a: __m512, b: __m512) -> __mmask16 {
        _mm512_cmp_ps_mask::<_CMP_LE_OQ>(a, b)
    }
    #[inline(always)]
    unsafe fn gt(a: __m512, b: __m512) -> __mmask16 {
        _mm512_cmp_ps_mask::<_CMP_GT_OQ>(a, b)
    }
    #[inline(always)]
    unsafe fn eq(a: __m512, b: __m512) -> __mmask16 {
        _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(a, b)
    }
    #[inline(always)]
    unsafe fn or(a: __mmask16, b: __mmask16) -> __mmask16 {
        a | b
    }
    #[inline(always)]
    unsafe fn and(a: __mmask16, b: __mmask16) -> __mmask16 {
        a & b
    }
    #[inline(always)]
    unsafe fn bits(m: __mmask16) -> u32 {
        m as u32
    }
    #[inline(always)]
    unsafe fn from_bits(bits: u32) -> __mmask16 {
        bits as __mmask16
    }
    #[inline(always)]
    unsafe fn select(m: __mmask16, a: __m512, b: __m512) -> __m512 {
        _mm512_mask_blend_ps(m, b, a)
    }
    type I = __m512i;
    #[inline(always)]
    unsafe fn group_index(active: u32, g: usize) -> __m512i {
        // The active lanes' numbers packed to the bottom, then each of the group's K/4 repeated 4×.
        let iota = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
        let packed = _mm512_maskz_compress_epi32(active as __mmask16, iota);
        let spread = _mm512_add_epi32(_mm512_srli_epi32::<2>(iota), _mm512_set1_epi32(4 * g as i32));
        // Lanes past the last active one read lane 0 (the compress fills with zeros).
        _mm512_permutexvar_epi32(spread, packed)
    }
    #[inline(always)]
    unsafe fn permute(v: __m512, from: __m512i) -> __m512 {
        _mm512_permutexvar_ps(from, v)
    }
    #[inline(always)]
    unsafe fn repeat4(a: &[f32; 4]) -> __m512 {
        _mm512_broadcast_f32x4(_mm_loadu_ps(a.as_ptr()))
    }
}
