//! The screen tiles that are the unit of parallel work, and where a pixel's samples fall.

use glam::Vec2;


/// Offset inside the pixel of sample `index` of `spp`: the pixel centre for one sample, else the R2
/// low-discrepancy sequence (Roberts 2018, "The Unreasonable Effectiveness of Quasirandom Sequences":
/// `frac(0.5 + i·(1/φ₂, 1/φ₂²))`, φ₂ the plastic number). The same for every pixel, so output
/// never depends on scheduling.
pub fn sample_offset(index: u32, spp: u32) -> Vec2 {
    if spp <= 1 {
        return Vec2::splat(0.5);
    }
    const A1: f64 = 0.754_877_666_246_692_7;
    const A2: f64 = 0.569_840_290_998_053_2;
    let i = index as f64;
    Vec2::new((0.5 + i * A1).fract() as f32, (0.5 + i * A2).fract() as f32)
}

/// A screen tile: pixels `x0..x1` × `y0..y1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tile {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl Tile {
    pub fn width(&self) -> u32 {
        self.x1 - self.x0
    }
    pub fn pixel_count(&self) -> usize {
        (self.width() * (self.y1 - self.y0)) as usize
    }
}

/// The tiles covering a `width` × `height` image, row by row.
pub fn tiles(width: u32, height: u32, size: u32) -> Vec<Tile> {
    let size = size.max(1);
    let mut out = Vec::new();
    for y0 in (0..height).step_by(size as usize) {
        for x0 in (0..width).step_by(size as usize) {
            out.push(Tile { x0, y0, x1: (x0 + size).min(width), y1: (y0 + size).min(height) });
        }
    }
    out
}

