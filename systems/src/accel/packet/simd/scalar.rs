//! The scalar twin: every lane operation as a plain loop over `[f32; K]`. Always built; it is the oracle
//! the SIMD backends are tested against and the backend on CPUs without one.

use super::Backend;

/// Plain-Rust lanes of any width.
#[derive(Clone, Copy, Debug, Default)]
pub struct Scalar;

#[inline(always)]
fn map<const K: usize>(a: [f32; K], b: [f32; K], f: impl Fn(f32, f32) -> f32) -> [f32; K] {
    let mut r = [0.0; K];
    for i in 0..K {
        r[i] = f(a[i], b[i]);
    }
    r
}

#[inline(always)]
fn cmp<const K: usize>(a: [f32; K], b: [f32; K], f: impl Fn(f32, f32) -> bool) -> u32 {
    let mut m = 0;
    for i in 0..K {
        m |= (f(a[i], b[i]) as u32) << i;
    }
    m
}

impl<const K: usize> Backend<K> for Scalar {
    type F = [f32; K];
    type M = u32;
    const NAME: &'static str = "scalar";

    #[inline(always)]
    unsafe fn splat(x: f32) -> [f32; K] {
        [x; K]
    }
    #[inline(always)]
    unsafe fn load(a: &[f32; K]) -> [f32; K] {
        *a
    }
    #[inline(always)]
    unsafe fn store(a: &mut [f32; K], v: [f32; K]) {
        *a = v;
    }
    #[inline(always)]
    unsafe fn add(a: [f32; K], b: [f32; K]) -> [f32; K] {
        map(a, b, |x, y| x + y)
    }
    #[inline(always)]
    unsafe fn sub(a: [f32; K], b: [f32; K]) -> [f32; K] {
        map(a, b, |x, y| x - y)
    }
    #[inline(always)]
    unsafe fn mul(a: [f32; K], b: [f32; K]) -> [f32; K] {
        map(a, b, |x, y| x * y)
    }
    #[inline(always)]
    unsafe fn div(a: [f32; K], b: [f32; K]) -> [f32; K] {
        map(a, b, |x, y| x / y)
    }
    #[inline(always)]
    unsafe fn min(a: [f32; K], b: [f32; K]) -> [f32; K] {
        map(a, b, |x, y| if x < y { x } else { y })
    }
    #[inline(always)]
    unsafe fn max(a: [f32; K], b: [f32; K]) -> [f32; K] {
        map(a, b, |x, y| if x > y { x } else { y })
    }
    #[inline(always)]
    unsafe fn sqrt(a: [f32; K]) -> [f32; K] {
        a.map(f32::sqrt)
    }
    #[inline(always)]
    unsafe fn abs(a: [f32; K]) -> [f32; K] {
        a.map(f32::abs)
    }
    #[inline(always)]
    unsafe fn copysign(mag: [f32; K], sign: [f32; K]) -> [f32; K] {
        map(mag, sign, f32::copysign)
    }
    #[inline(always)]
    unsafe fn lt(a: [f32; K], b: [f32; K]) -> u32 {
        cmp(a, b, |x, y| x < y)
    }
    #[inline(always)]
    unsafe fn le(a: [f32; K], b: [f32; K]) -> u32 {
        cmp(a, b, |x, y| x <= y)
    }
    #[inline(always)]
    unsafe fn gt(a: [f32; K], b: [f32; K]) -> u32 {
        cmp(a, b, |x, y| x > y)
    }
    #[inline(always)]
    unsafe fn eq(a: [f32; K], b: [f32; K]) -> u32 {
        cmp(a, b, |x, y| x == y)
    }
    #[inline(always)]
    unsafe fn or(a: u32, b: u32) -> u32 {
        a | b
    }
    #[inline(always)]
    unsafe fn and(a: u32, b: u32) -> u32 {
        a & b
    }
    #[inline(always)]
    unsafe fn bits(m: u32) -> u32 {
        m
    }
    #[inline(always)]
    unsafe fn from_bits(bits: u32) -> u32 {
        bits
    }
    #[inline(always)]
    unsafe fn select(m: u32, a: [f32; K], b: [f32; K]) -> [f32; K] {
        let mut r = b;
        for i in 0..K {
            if m >> i & 1 != 0 {
                r[i] = a[i];
            }
        }
        r
    }
    type I = [u32; K];
    #[inline(always)]
    unsafe fn group_index(active: u32, g: usize) -> [u32; K] {
        super::group_lanes(active, g)
    }
    #[inline(always)]
    unsafe fn permute(v: [f32; K], from: [u32; K]) -> [f32; K] {
        std::array::from_fn(|i| v[from[i] as usize])
    }
    #[inline(always)]
    unsafe fn repeat4(a: &[f32; 4]) -> [f32; K] {
        std::array::from_fn(|i| a[i % 4])
    }
}

impl super::PairBackend for Scalar {
    #[inline(always)]
    unsafe fn load_pair(lo: &[f32; 4], hi: &[f32; 4]) -> [f32; 8] {
        [lo[0], lo[1], lo[2], lo[3], hi[0], hi[1], hi[2], hi[3]]
    }
}
