//! System: assemble the tiles' radiance sums into the frame's [`Film`] (average over samples).
//!
//! Reads: every [`TileResult`]. Writes: the film. Runs last.

use crate::render::film::{Film, TileResult};

pub fn resolve_film(width: u32, height: u32, spp: u32, tiles: &[TileResult]) -> Film {
    let mut film = Film::new(width, height);
    let inv = 1.0 / spp.max(1) as f32;
    for t in tiles {
        let w = t.tile.width();
        for (i, r) in t.radiance.iter().enumerate() {
            let (x, y) = (t.tile.x0 + i as u32 % w, t.tile.y0 + i as u32 / w);
            let v = *r * inv;
            // Never a NaN or infinite pixel: non-finite sums become 0 (documented in the README).
            film.pixels[(y * width + x) as usize] = if v.is_finite() { v } else { glam::Vec3::ZERO };
        }
    }
    film
}
