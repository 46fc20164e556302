//! NEON lanes (K = 4), part of the aarch64 baseline: always available on aarch64.
//!
//! `min`/`max` use a compare and a bit-select, not `vminq_f32`/`vmaxq_f32`, so that they follow the
//! same `a < b ? a : b` rule as the other backends (`vminq_f32` returns NaN when either input is).
//! Note: this file is compiled only on aarch64; it was not built on the x86-64 development machine.

use std::arch::aarch64::*;

use super::Backend;

/// Four lanes in one `float32x4_t`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Neon;

impl Backend<4> for Neon {
    type F = float32x4_t;
    type M = uint32x4_t;
    const NAME: &'static str = "neon";

    #[inline(always)]
    unsafe fn splat(x: f32) -> float32x4_t {
        vdupq_n_f32(x)
    }
    #[inline(always)]
    unsafe fn load(a: &[f32; 4]) -> float32x4_t {
        vld1q_f32(a.as_ptr())
    }
    #[inline(always)]
    unsafe fn store(a: &mut [f32; 4], v: float32x4_t) {
        vst1q_f32(a.as_mut_ptr(), v)
    }
    #[inline(always)]
    unsafe fn add(a: float32x4_t, b: float32x4_t) -> float32x4_t {
        vaddq_f32(a, b)
    }
    #[inline(always)]
    unsafe fn sub(a: float32x4_t, b: float32x4_t) -> float32x4_t {
        vsubq_f32(a, b)
    }
    #[inline(always)]
    unsafe fn mul(a: float32x4_t, b: float32x4_t) -> float32x4_t {
        vmulq_f32(a, b)
    }
    #[inline(always)]
    unsafe fn div(a: float32x4_t, b: float32x4_t) -> float32x4_t {
        vdivq_f32(a, b)
    }
    #[inline(always)]
    unsafe fn min(a: float32x4_t, b: float32x4_t) -> float32x4_t {
        vbslq_f32(vcltq_f32(a, b), a, b)
    }
    #[inline(always)]
    unsafe fn max(a: float32x4_t, b: float32x4_t) -> float32x4_t {
        vbslq_f32(vcgtq_f32(a, b), a, b)
    }
    #[inline(always)]
    unsafe fn sqrt(a: float32x4_t) -> float32x4_t {
        vsqrtq_f32(a)
    }
    #[inline(always)]
    unsafe fn abs(a: float32x4_t) -> float32x4_t {
        vabsq_f32(a)
    }
    #[inline(always)]
    unsafe fn copysign(mag: float32x4_t, sign: float32x4_t) -> float32x4_t {
        vbslq_f32(vdupq_n_u32(0x8000_0000), sign, mag)
    }
    #[inline(always)]
    unsafe fn lt(a: float32x4_t, b: float32x4_t) -> uint32x4_t {
        vcltq_f32(a, b)
    }
    #[inline(always)]
    unsafe fn le(a: float32x4_t, b: float32x4_t) -> uint32x4_t {
        vcleq_f32(a, b)
    }
    #[inline(always)]
    unsafe fn gt(a: float32x4_t, b: float32x4_t) -> uint32x4_t {
        vcgtq_f32(a, b)
    }
    #[inline(always)]
    unsafe fn eq(a: float32x4_t, b: float32x4_t) -> uint32x4_t {
        vceqq_f32(a, b)
    }
    #[inline(always)]
    unsafe fn or(a: uint32x4_t, b: uint32x4_t) -> uint32x4_t {
        vorrq_u32(a, b)
    }
    #[inline(always)]
    unsafe fn and(a: uint32x4_t, b: uint32x4_t) -> uint32x4_t {
        vandq_u32(a, b)
    }
    #[inline(always)]
    unsafe fn bits(m: uint32x4_t) -> u32 {
        let weights: [u32; 4] = [1, 2, 4, 8];
        vaddvq_u32(vandq_u32(m, vld1q_u32(weights.as_ptr())))
    }
    #[inline(always)]
    unsafe fn from_bits(bits: u32) -> uint32x4_t {
        let weights: [u32; 4] = [1, 2, 4, 8];
        let w = vld1q_u32(weights.as_ptr());
        vceqq_u32(vandq_u32(vdupq_n_u32(bits), w), w)
    }
    #[inline(always)]
    unsafe fn select(m: uint32x4_t, a: float32x4_t, b: float32x4_t) -> float32x4_t {
        vbslq_f32(m, a, b)
    }
    // A group is one ray at this width: a broadcast of one lane, through memory.
    type I = [u32; 4];
    #[inline(always)]
    unsafe fn group_index(active: u32, g: usize) -> [u32; 4] {
        super::group_lanes(active, g)
    }
    #[inline(always)]
    unsafe fn permute(v: float32x4_t, from: [u32; 4]) -> float32x4_t {
        super::permute_through_memory::<Self>(v, from)
    }
    #[inline(always)]
    unsafe fn repeat4(a: &[f32; 4]) -> float32x4_t {
        vld1q_f32(a.as_ptr())
    }
}
