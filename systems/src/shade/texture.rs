//! Texture lookups: glTF wrap modes, nearest or bilinear filtering, KHR_texture_transform on the UVs.

use glam::{Vec2, Vec4};

use crate::scene::components::{Filter, Texture, TextureBinding, Wrap};

/// Maps an integer texel coordinate into `0..n` by the wrap mode (shared with the f64 reference: an
/// integer rule, not a numerical kernel).
#[inline]
pub fn wrap_index(i: i64, n: u32, wrap: Wrap) -> u32 {
    let n = n as i64;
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

impl Texture {
    #[inline]
    fn texel(&self, x: u32, y: u32) -> Vec4 {
        self.texels[(y as usize) * self.width as usize + x as usize]
    }

    /// Samples at `uv` (origin at the top-left texel's corner, v downwards, as glTF defines).
    pub fn sample(&self, uv: Vec2, wrap_s: Wrap, wrap_t: Wrap, filter: Filter) -> Vec4 {
        // A texture with no texels (or fewer than width × height, which validation upstream should
        // have caught) and a non-finite UV both read as white: finite, never a panic.
        if self.width == 0 || self.height == 0 || !uv.is_finite() || self.texels.len() < self.width as usize * self.height as usize {
            return Vec4::ONE;
        }
        let x = uv.x as f64 * self.width as f64;
        let y = uv.y as f64 * self.height as f64;
        match filter {
            Filter::Nearest => {
                let (ix, iy) = (x.floor() as i64, y.floor() as i64);
                self.texel(wrap_index(ix, self.width, wrap_s), wrap_index(iy, self.height, wrap_t))
            }
            Filter::Bilinear => {
                let (fx, fy) = (x - 0.5, y - 0.5);
                let (x0, y0) = (fx.floor(), fy.floor());
                let (tx, ty) = ((fx - x0) as f32, (fy - y0) as f32);
                let (x0, y0) = (x0 as i64, y0 as i64);
                let xs = [wrap_index(x0, self.width, wrap_s), wrap_index(x0 + 1, self.width, wrap_s)];
                let ys = [wrap_index(y0, self.height, wrap_t), wrap_index(y0 + 1, self.height, wrap_t)];
                let top = self.texel(xs[0], ys[0]).lerp(self.texel(xs[1], ys[0]), tx);
                let bottom = self.texel(xs[0], ys[1]).lerp(self.texel(xs[1], ys[1]), tx);
                top.lerp(bottom, ty)
            }
        }
    }
}

impl TextureBinding {
    /// The texture at a surface point whose UV sets are `uvs[0]`, `uvs[1]`.
    #[inline]
    pub fn sample(&self, uvs: [Vec2; 2]) -> Vec4 {
        self.sample_filtered(uvs, self.filter)
    }

    /// [`TextureBinding::sample`] with `filter` in place of the binding's own.
    #[inline]
    pub fn sample_filtered(&self, uvs: [Vec2; 2], filter: Filter) -> Vec4 {
        let uv = uvs[(self.uv_set as usize).min(1)];
        let [r0, r1] = self.uv_transform;
        let uv = Vec2::new(r0[0] * uv.x + r0[1] * uv.y + r0[2], r1[0] * uv.x + r1[1] * uv.y + r1[2]);
        self.texture.sample(uv, self.wrap_s, self.wrap_t, filter)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checker() -> Texture {
        Texture { width: 2, height: 2, texels: vec![Vec4::ZERO, Vec4::ONE, Vec4::ONE, Vec4::ZERO] }
    }

    #[test]
    fn nearest_and_bilinear_at_texel_centres_return_the_texel() {
        let t = checker();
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
}
