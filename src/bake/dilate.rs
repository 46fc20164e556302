//! Completing a lightmap after baking: texels whose every sample was inside geometry take the mean of
//! their valid neighbours, then the baked area grows by whole rings of texels (dilation), so that
//! bilinear filtering and mip-mapping near chart edges never read unbaked texels.
//!
//! Both grow ring by ring over the 8-neighbourhood: each ring gives every target texel that touches a
//! source texel the mean of those sources' values (from the previous ring, so the order of the scan
//! does not matter), and the texels filled become sources for the next ring. `k` rings of dilation reach
//! exactly the empty texels within Chebyshev distance `k` of a baked texel; baked texels never change.

use std::ops::{AddAssign, Div};

use super::{TEXEL_CONSERVATIVE, TEXEL_DILATED, TEXEL_EMPTY, TEXEL_FILLED, TEXEL_SAMPLED, TEXEL_UNRESOLVED};

/// A texel value that fills and dilation average: the light ([`glam::Vec3`]) or a layer
/// ([`glam::Vec4`]).
pub(crate) trait Texel: Copy + Default + AddAssign + Div<f32, Output = Self> {}
impl<T: Copy + Default + AddAssign + Div<f32, Output = T>> Texel for T {}

/// Grows `mask == target` texels from `is_source` neighbours for at most `rings` rings; filled texels
/// get `new_state`. Returns how many texels were filled.
#[allow(clippy::too_many_arguments)]
fn grow<T: Texel>(
    width: u32,
    height: u32,
    texels: &mut [T],
    mask: &mut [u8],
    target: u8,
    is_source: fn(u8) -> bool,
    new_state: u8,
    rings: u32,
) -> u64 {
    let (w, h) = (width as i64, height as i64);
    let mut pending: Vec<usize> = (0..mask.len()).filter(|&i| mask[i] == target).collect();
    let mut filled = 0;
    let mut ring = Vec::new();
    for _ in 0..rings {
        ring.clear();
        pending.retain(|&i| {
            let (x, y) = ((i as i64) % w, (i as i64) / w);
            let mut sum = T::default();
            let mut n = 0u32;
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (x + dx, y + dy);
                    if (dx, dy) == (0, 0) || nx < 0 || ny < 0 || nx >= w || ny >= h {
                        continue;
                    }
                    let j = (ny * w + nx) as usize;
                    if is_source(mask[j]) {
                        sum += texels[j];
                        n += 1;
                    }
                }
            }
            if n > 0 {
                ring.push((i, sum / n as f32));
            }
            n == 0
        });
        if ring.is_empty() {
            break;
        }
        for &(i, v) in &ring {
            texels[i] = v;
            mask[i] = new_state;
        }
        filled += ring.len() as u64;
    }
    filled
}

/// Gives `TEXEL_UNRESOLVED` texels the mean of their valid neighbours, ring after ring until none is
/// reachable; the rest stay unresolved (value 0). Returns the number filled.
pub(crate) fn fill_unresolved<T: Texel>(width: u32, height: u32, texels: &mut [T], mask: &mut [u8]) -> u64 {
    for (t, m) in texels.iter_mut().zip(mask.iter()) {
        if *m == TEXEL_UNRESOLVED {
            *t = T::default();
        }
    }
    let source = |m: u8| matches!(m, TEXEL_SAMPLED | TEXEL_CONSERVATIVE | TEXEL_FILLED);
    grow(width, height, texels, mask, TEXEL_UNRESOLVED, source, TEXEL_FILLED, u32::MAX)
}

/// Extends the baked area by `rings` texels into `TEXEL_EMPTY` texels. Returns the number dilated.
pub(crate) fn dilate<T: Texel>(width: u32, height: u32, texels: &mut [T], mask: &mut [u8], rings: u32) -> u64 {
    let source = |m: u8| matches!(m, TEXEL_SAMPLED | TEXEL_CONSERVATIVE | TEXEL_FILLED | TEXEL_DILATED);
    grow(width, height, texels, mask, TEXEL_EMPTY, source, TEXEL_DILATED, rings)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn one_texel_grows_by_exact_chebyshev_rings() {
        let (w, h) = (9u32, 9u32);
        let mut texels = vec![Vec3::ZERO; 81];
        let mut mask = vec![TEXEL_EMPTY; 81];
        texels[4 * 9 + 4] = Vec3::ONE;
        mask[4 * 9 + 4] = TEXEL_SAMPLED;
        assert_eq!(dilate(w, h, &mut texels, &mut mask, 2), 24);
        for y in 0..9i32 {
            for x in 0..9i32 {
                let d = (x - 4).abs().max((y - 4).abs());
                let m = mask[(y * 9 + x) as usize];
                let expect = match d {
                    0 => TEXEL_SAMPLED,
                    1 | 2 => TEXEL_DILATED,
                    _ => TEXEL_EMPTY,
                };
                assert_eq!(m, expect, "({x}, {y})");
                if d <= 2 {
                    assert_eq!(texels[(y * 9 + x) as usize], Vec3::ONE);
                }
            }
        }
    }
}
