//! SSE2 lanes (K = 4), part of the x86-64 baseline: always available on x86-64.

use std::arch::x86_64::*;

use super::Backend;

/// Four lanes in one `__m128`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Sse;

impl Backend<4> for Sse {
    type F = __m128;
    type M = __m128;
    const NAME: &'static str = "sse2";

    #[inline(always)]
    unsafe fn splat(x: f32) -> __m128 {
        _mm_set1_ps(x)
    }
    #[inline(always)]
    unsafe fn load(a: &[f32; 4]) -> __m128 {
        _mm_loadu_ps(a.as_ptr())
    }
    #[inline(always)]
    unsafe fn store(a: &mut [f32; 4], v: __m128) {
        _mm_storeu_ps(a.as_mut_ptr(), v)
    }
    #[inline(always)]
    unsafe fn add(a: __m128, b: __m128) -> __m128 {
        _mm_add_ps(a, b)
    }
    #[inline(always)]
    unsafe fn sub(a: __m128, b: __m128) -> __m128 {
        _mm_sub_ps(a, b)
    }
    #[inline(always)]
    unsafe fn mul(a: __m128, b: __m128) -> __m128 {
        _mm_mul_ps(a, b)
    }
    #[inline(always)]
    unsafe fn div(a: __m128, b: __m128) -> __m128 {
        _mm_div_ps(a, b)
    }
    #[inline(always)]
    unsafe fn min(a: __m128, b: __m128) -> __m128 {
        _mm_min_ps(a, b)
    }
    #[inline(always)]
    unsafe fn max(a: __m128, b: __m128) -> __m128 {
        _mm_max_ps(a, b)
    }
    #[inline(always)]
    unsafe fn sqrt(a: __m128) -> __m128 {
        _mm_sqrt_ps(a)
    }
    #[inline(always)]
    unsafe fn abs(a: __m128) -> __m128 {
        _mm_andnot_ps(_mm_set1_ps(-0.0), a)
    }
    #[inline(always)]
    unsafe fn copysign(mag: __m128, sign: __m128) -> __m128 {
        let s = _mm_set1_ps(-0.0);
        _mm_or_ps(_mm_andnot_ps(s, mag), _mm_and_ps(s, sign))
    }
    #[inline(always)]
    unsafe fn lt(a: __m128, b: __m128) -> __m128 {
        _mm_cmplt_ps(a, b)
    }
    #[inline(always)]
    unsafe fn le(a: __m128, b: __m128) -> __m128 {
        _mm_cmple_ps(a, b)
    }
    #[inline(always)]
    unsafe fn gt(a: __m128, b: __m128) -> __m128 {
        _mm_cmpgt_ps(a, b)
    }
    #[inline(always)]
    unsafe fn eq(a: __m128, b: __m128) -> __m128 {
        _mm_cmpeq_ps(a, b)
    }
    #[inline(always)]
    unsafe fn or(a: __m128, b: __m128) -> __m128 {
        _mm_or_ps(a, b)
    }
    #[inline(always)]
    unsafe fn and(a: __m128, b: __m128) -> __m128 {
        _mm_and_ps(a, b)
    }
    #[inline(always)]
    unsafe fn bits(m: __m128) -> u32 {
        _mm_movemask_ps(m) as u32
    }
    #[inline(always)]
    unsafe fn from_bits(bits: u32) -> __m128 {
        let lane = _mm_setr_epi32(1, 2, 4, 8);
        let b = _mm_and_si128(_mm_set1_epi32(bits as i32), lane);
        _mm_castsi128_ps(_mm_cmpeq_epi32(b, lane))
    }
    #[inline(always)]
    unsafe fn select(m: __m128, a: __m128, b: __m128) -> __m128 {
        _mm_or_ps(_mm_and_ps(m, a), _mm_andnot_ps(m, b))
    }
    // A group is one ray at this width: a broadcast of one lane, through memory (SSE2 has no
    // variable permute).
    type I = [u32; 4];
    #[inline(always)]
    unsafe fn group_index(active: u32, g: usize) -> [u32; 4] {
        super::group_lanes(active, g)
    }
    #[inline(always)]
    unsafe fn permute(v: __m128, from: [u32; 4]) -> __m128 {
        super::permute_through_memory::<Self>(v, from)
    }
    #[inline(always)]
    unsafe fn repeat4(a: &[f32; 4]) -> __m128 {
        _mm_loadu_ps(a.as_ptr())
    }
}
