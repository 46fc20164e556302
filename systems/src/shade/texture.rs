//! Texture lookups: glTF wrap modes, nearest or bilinear filtering within a level, mip pyramids and
//! the level choice glTF's sampler filters ask for, KHR_texture_transform on the UVs.
//!
//! A lookup's footprint (how many texels one sample covers, see [`crate::shade::footprint`]) gives its
//! level of detail `λ = log2(footprint in texels)`. Where `λ ≤ 0` the texture is magnified: the
//! binding's `mag_filter` at level 0. Where `λ > 0` it is minified: the binding's `min_filter` within
//! the level(s) its `mip_filter` picks ([`select_levels`], the rule OpenGL 4.6 §8.14.3 gives for the
//! filters glTF borrows). Without a footprint (lookups for shadow rays, alpha tests and the baker)
//! `λ = −∞`: the texture is read at full resolution.
//!
//! Pyramid levels halve each side (rounding down, at least 1) down to 1×1. Each texel of level k+1
//! is the box-filtered average of the level-k area it covers, with fractional weights where a side is
//! odd, so every level keeps the mean of level 0 (linear values, so averaging is physically right).

use glam::{Vec2, Vec4};
use rayon::prelude::*;

use crate::scene::components::{Filter, MipLevel, Texture, TextureBinding, Wrap};

/// Maps an integer texel coordinate into `0..n` by the wrap mode (shared with the f64 reference: an
/// integer rule, not a numerical kernel).
#[inline]
pub fn wrap_index(i: i64, n: u32, wrap: Wrap) -> u32 {
    let n = n as i64;
    // Inside the texture every mode is the identity (and this skips the division).
    if (0..n).contains(&i) {
        return i as u32;
    }
    let r = match wrap {
        Wrap::Repeat => i.rem_euclid(n),
        Wrap::ClampToEdge => i.clamp(0, n - 1),
        Wrap::MirroredRepeat => {
            let m = i.rem_euclid(2 * n);
            if m < n {
                m
            } else {
                2 * n - 1 - m
            }
        }
    };
    r as u32
}

/// Which pyramid levels a lookup of level of detail `lod` reads, with which filter: `(filter, a, b,
/// weight of b)` (`a == b` and weight 0 when one level is read). `levels` is the pyramid's level
/// count. Shared by the fast path and the f64 reference (a rule, not a numerical kernel).
pub fn select_levels(lod: f64, levels: usize, binding: &TextureBinding) -> (Filter, usize, usize, f64) {
    if !(lod > 0.0) || levels <= 1 {
        let filter = if lod > 0.0 { binding.min_filter } else { binding.mag_filter };
        return (filter, 0, 0, 0.0);
    }
    let last = levels - 1;
    match binding.mip_filter {
        None => (binding.min_filter, 0, 0, 0.0),
        Some(Filter::Nearest) => {
            // OpenGL: level ⌈λ + ½⌉ − 1 (rounds halves down), clamped to the pyramid.
            let k = ((lod + 0.5).ceil() - 1.0).max(0.0);
            let k = if k >= last as f64 { last } else { k as usize };
            (binding.min_filter, k, k, 0.0)
        }
        Some(Filter::Bilinear) => {
            if lod >= last as f64 {
                return (binding.min_filter, last, last, 0.0);
            }
            let a = lod.floor();
            (binding.min_filter, a as usize, a as usize + 1, lod - a)
        }
    }
}

/// Box weights of a 1-D downsampling from `n` to `m` samples: for each output sample, the input
/// samples it covers and their weights (summing to 1).
fn box_weights(n: u32, m: u32) -> Vec<Vec<(u32, f32)>> {
    let scale = n as f64 / m as f64;
    (0..m)
        .map(|i| {
            let (a, b) = (i as f64 * scale, (i + 1) as f64 * scale);
            let mut taps = Vec::with_capacity(3);
            let mut j = a.floor() as u32;
            while (j as f64) < b && j < n {
                let overlap = b.min(j as f64 + 1.0) - a.max(j as f64);
                if overlap > 0.0 {
                    taps.push((j, (overlap / scale) as f32));
                }
                j += 1;
            }
            taps
        })
        .collect()
}

/// The next level of a pyramid: each side halved (rounded down, at least 1), box-filtered.
fn downsample(width: u32, height: u32, texels: &[Vec4]) -> MipLevel {
    let (w, h) = ((width / 2).max(1), (height / 2).max(1));
    let (wx, wy) = (box_weights(width, w), box_weights(height, h));
    let mut out = vec![Vec4::ZERO; w as usize * h as usize];
    out.par_chunks_mut(w as usize).enumerate().for_each(|(y, row)| {
        for (x, texel) in row.iter_mut().enumerate() {
            let mut sum = Vec4::ZERO;
            for &(sy, fy) in &wy[y] {
                let line = &texels[sy as usize * width as usize..];
                for &(sx, fx) in &wx[x] {
                    sum += line[sx as usize] * (fx * fy);
                }
            }
            *texel = sum;
        }
    });
    MipLevel { width: w, height: h, texels: out }
}

impl Texture {
    /// A texture of `width × height` linear RGBA texels, rows top to bottom, with its mip pyramid.
    /// Texel data of the wrong length is kept (the texture reads as white) and gets no pyramid.
    pub fn new(width: u32, height: u32, texels: Vec<Vec4>) -> Self {
        let mut mips = Vec::new();
        if width > 0 && height > 0 && texels.len() == width as usize * height as usize {
            let (mut w, mut h) = (width, height);
            while w > 1 || h > 1 {
                let level = {
                    let src = mips.last().map_or(&texels[..], |l: &MipLevel| &l.texels[..]);
                    downsample(w, h, src)
                };
                (w, h) = (level.width, level.height);
                mips.push(level);
            }
        }
        Self { width, height, texels, mips }
    }

    /// Levels in the pyramid, level 0 included (0 for a texture that reads as white).
    pub fn level_count(&self) -> usize {
        if self.is_readable() {
            1 + self.mips.len()
        } else {
            0
        }
    }

    /// Level `k`'s size and texels (level 0 is the texture itself). Panics if `k ≥ level_count()`.
    pub fn level(&self, k: usize) -> (u32, u32, &[Vec4]) {
        if k == 0 {
            (self.width, self.height, &self.texels)
        } else {
            let l = &self.mips[k - 1];
            (l.width, l.height, &l.texels)
        }
    }

    /// Whether the texture has texels to read (else every lookup gives white).
    fn is_readable(&self) -> bool {
        self.width > 0 && self.height > 0 && self.texels.len() >= self.width as usize * self.height as usize
    }

    /// Samples level 0 at `uv` (origin at the top-left texel's corner, v downwards, as glTF defines).
    pub fn sample(&self, uv: Vec2, wrap_s: Wrap, wrap_t: Wrap, filter: Filter) -> Vec4 {
        // A texture with no texels (or fewer than width × height, which validation upstream should
        // have caught) and a non-finite UV both read as white: finite, never a panic.
        if !self.is_readable() || !uv.is_finite() {
            return Vec4::ONE;
        }
        self.sample_level(0, uv, wrap_s, wrap_t, filter)
    }

    /// Samples level `k` (which must exist; `uv` finite).
    fn sample_level(&self, k: usize, uv: Vec2, wrap_s: Wrap, wrap_t: Wrap, filter: Filter) -> Vec4 {
        let (width, height, texels) = self.level(k);
        let texel = |x: u32, y: u32| texels[y as usize * width as usize + x as usize];
        let x = uv.x as f64 * width as f64;
        let y = uv.y as f64 * height as f64;
        match filter {
            Filter::Nearest => {
                let (ix, iy) = (x.floor() as i64, y.floor() as i64);
                texel(wrap_index(ix, width, wrap_s), wrap_index(iy, height, wrap_t))
            }
            Filter::Bilinear => {
                let (fx, fy) = (x - 0.5, y - 0.5);
                let (x0, y0) = (fx.floor(), fy.floor());
                let (tx, ty) = ((fx - x0) as f32, (fy - y0) as f32);
                let (x0, y0) = (x0 as i64, y0 as i64);
                // Saturating: a UV of 1e30 turns into i64::MAX (every texel is as good there).
                let xs = [wrap_index(x0, width, wrap_s), wrap_index(x0.saturating_add(1), width, wrap_s)];
                let ys = [wrap_index(y0, height, wrap_t), wrap_index(y0.saturating_add(1), height, wrap_t)];
                let top = texel(xs[0], ys[0]).lerp(texel(xs[1], ys[0]), tx);
                let bottom = texel(xs[0], ys[1]).lerp(texel(xs[1], ys[1]), tx);
                top.lerp(bottom, ty)
            }
        }
    }
}

impl TextureBinding {
    /// The UVs this binding reads at a surface point whose UV sets are `uvs[0]`, `uvs[1]`
    /// (`KHR_texture_transform` applied).
    #[inline]
    fn uv(&self, uvs: [Vec2; 2]) -> Vec2 {
        let uv = uvs[(self.uv_set as usize).min(1)];
        let [r0, r1] = self.uv_transform;
        Vec2::new(r0[0] * uv.x + r0[1] * uv.y + r0[2], r1[0] * uv.x + r1[1] * uv.y + r1[2])
    }

    /// How many texels of level 0 a footprint `uv_footprint` wide (in the units of each UV set, see
    /// `SurfacePoint::uv_footprint`) covers along a side: scaled by the UV transform's area scale and
    /// the texture's size (the geometric mean of its sides).
    #[inline]
    pub fn texel_footprint(&self, uv_footprint: [f32; 2]) -> f32 {
        let [r0, r1] = self.uv_transform;
        let det = (r0[0] * r1[1] - r0[1] * r1[0]).abs();
        let size = (self.texture.width as f32 * self.texture.height as f32).sqrt();
        uv_footprint[(self.uv_set as usize).min(1)] * det.sqrt() * size
    }

    /// The texture at full resolution with the binding's magnification filter (lookups with no
    /// footprint: shadow rays, alpha tests, the baker).
    #[inline]
    pub fn sample(&self, uvs: [Vec2; 2]) -> Vec4 {
        self.sample_filtered(uvs, self.mag_filter)
    }

    /// The texture at full resolution with `filter`.
    #[inline]
    pub fn sample_filtered(&self, uvs: [Vec2; 2], filter: Filter) -> Vec4 {
        self.texture.sample(self.uv(uvs), self.wrap_s, self.wrap_t, filter)
    }

    /// The texture as a lookup with footprint `uv_footprint` sees it: filtered by the binding's
    /// sampler over the mip levels the footprint selects (see the module doc); `filter`, when given,
    /// replaces all of that by a full-resolution lookup with that filter.
    #[inline]
    pub fn sample_footprint(&self, uvs: [Vec2; 2], uv_footprint: [f32; 2], filter: Option<Filter>) -> Vec4 {
        if let Some(f) = filter {
            return self.sample_filtered(uvs, f);
        }
        let tex = &*self.texture;
        let uv = self.uv(uvs);
        if !tex.is_readable() || !uv.is_finite() {
            return Vec4::ONE;
        }
        let lod = self.texel_footprint(uv_footprint).log2();
        let (filter, a, b, t) = select_levels(lod as f64, tex.level_count(), self);
        let va = tex.sample_level(a, uv, self.wrap_s, self.wrap_t, filter);
        if t > 0.0 {
            va.lerp(tex.sample_level(b, uv, self.wrap_s, self.wrap_t, filter), t as f32)
        } else {
            va
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    fn checker(n: u32) -> Texture {
        let texels = (0..n * n).map(|i| if (i % n + i / n).is_multiple_of(2) { Vec4::ZERO } else { Vec4::ONE }).collect();
        Texture::new(n, n, texels)
    }

    #[test]
    fn nearest_and_bilinear_at_texel_centres_return_the_texel() {
        let t = checker(2);
        assert_eq!(t.sample(Vec2::new(0.25, 0.25), Wrap::Repeat, Wrap::Repeat, Filter::Bilinear), Vec4::ZERO);
        assert_eq!(t.sample(Vec2::new(0.75, 0.25), Wrap::Repeat, Wrap::Repeat, Filter::Nearest), Vec4::ONE);
        // Halfway between texels: the average.
        assert_eq!(t.sample(Vec2::new(0.5, 0.25), Wrap::Repeat, Wrap::Repeat, Filter::Bilinear), Vec4::splat(0.5));
    }

    #[test]
    fn wrap_modes() {
        assert_eq!(wrap_index(-1, 4, Wrap::Repeat), 3);
        assert_eq!(wrap_index(-1, 4, Wrap::ClampToEdge), 0);
        assert_eq!(wrap_index(4, 4, Wrap::MirroredRepeat), 3);
        assert_eq!(wrap_index(-1, 4, Wrap::MirroredRepeat), 0);
        assert_eq!(wrap_index(9, 4, Wrap::ClampToEdge), 3);
    }

    #[test]
    fn pyramid_halves_down_to_one_texel_and_a_checker_averages_to_grey() {
        let t = checker(8);
        assert_eq!(t.level_count(), 4);
        assert_eq!((t.level(1).0, t.level(1).1), (4, 4));
        assert_eq!((t.level(3).0, t.level(3).1), (1, 1));
        // A one-texel checker has exactly half its texels white in every 2×2 block.
        for k in 1..4 {
            assert!(t.level(k).2.iter().all(|&v| v == Vec4::splat(0.5)), "level {k}");
        }
    }

    #[test]
    fn odd_and_non_square_sizes_keep_the_mean() {
        let (w, h) = (7u32, 3u32);
        let texels: Vec<Vec4> = (0..w * h).map(|i| Vec4::splat((i * 37 % 11) as f32)).collect();
        let mean0 = texels.iter().map(|v| v.x as f64).sum::<f64>() / (w * h) as f64;
        let t = Texture::new(w, h, texels);
        let sizes: Vec<(u32, u32)> = (0..t.level_count()).map(|k| (t.level(k).0, t.level(k).1)).collect();
        assert_eq!(sizes, vec![(7, 3), (3, 1), (1, 1)]);
        for k in 1..t.level_count() {
            let (lw, lh, l) = t.level(k);
            let mean = l.iter().map(|v| v.x as f64).sum::<f64>() / (lw * lh) as f64;
            assert!((mean - mean0).abs() < 1e-5 * mean0, "level {k}: {mean} vs {mean0}");
        }
    }

    #[test]
    fn wrong_length_texels_read_white_and_get_no_pyramid() {
        let t = Texture::new(4, 4, vec![Vec4::ZERO; 3]);
        assert_eq!(t.level_count(), 0);
        let b = TextureBinding::new(Arc::new(t));
        assert_eq!(b.sample_footprint([Vec2::splat(0.3); 2], [1.0; 2], None), Vec4::ONE);
    }

    #[test]
    fn level_choice_follows_the_sampler_filters() {
        let mut b = TextureBinding::new(Arc::new(checker(8)));
        // Magnified: the magnification filter at level 0, whatever the mip filter.
        b.mag_filter = Filter::Nearest;
        assert_eq!(select_levels(-1.0, 4, &b), (Filter::Nearest, 0, 0, 0.0));
        assert_eq!(select_levels(f64::NEG_INFINITY, 4, &b), (Filter::Nearest, 0, 0, 0.0));
        // Trilinear: the two levels around λ.
        assert_eq!(select_levels(1.25, 4, &b), (Filter::Bilinear, 1, 2, 0.25));
        assert_eq!(select_levels(7.0, 4, &b), (Filter::Bilinear, 3, 3, 0.0));
        assert_eq!(select_levels(f64::INFINITY, 4, &b), (Filter::Bilinear, 3, 3, 0.0));
        // Nearest level: ⌈λ + ½⌉ − 1.
        b.mip_filter = Some(Filter::Nearest);
        assert_eq!(select_levels(1.5, 4, &b).1, 1);
        assert_eq!(select_levels(1.51, 4, &b).1, 2);
        // No mip-mapping: the minification filter at level 0.
        b.mip_filter = None;
        b.min_filter = Filter::Nearest;
        assert_eq!(select_levels(3.0, 4, &b), (Filter::Nearest, 0, 0, 0.0));
    }

    #[test]
    fn a_footprint_of_four_texels_reads_level_two() {
        let b = TextureBinding::new(Arc::new(checker(8)));
        // 8×8 texels over the unit square: a footprint of 0.5 UV units is 4 texels, λ = 2.
        assert_eq!(b.texel_footprint([0.5, 0.0]), 4.0);
        assert_eq!(b.sample_footprint([Vec2::new(0.1, 0.1), Vec2::ZERO], [0.5, 0.0], None), Vec4::splat(0.5));
        // A footprint under a texel is magnification: the texel itself at its centre.
        assert_eq!(b.sample_footprint([Vec2::new(1.0 / 16.0, 1.0 / 16.0), Vec2::ZERO], [0.01, 0.0], None), Vec4::ZERO);
        // The override reads level 0.
        assert_eq!(b.sample_footprint([Vec2::new(1.0 / 16.0, 1.0 / 16.0), Vec2::ZERO], [0.5, 0.0], Some(Filter::Nearest)), Vec4::ZERO);
    }
}
