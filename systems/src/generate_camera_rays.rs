//! System: the camera rays of one tile for one sample index.
//!
//! Reads: the frame's [`View`]. Writes: the tile's [`RayBatch`] (cleared first), one ray per pixel in
//! row order, so neighbouring rays are neighbouring pixels.

use crate::frame::{sample_offset, RayBatch, Tile};
use crate::view::View;

pub fn generate_camera_rays(view: &View, tile: &Tile, sample: u32, spp: u32, batch: &mut RayBatch) {
    batch.rays.clear();
    batch.pixel.clear();
    let offset = sample_offset(sample, spp);
    let mut local = 0u32;
    for y in tile.y0..tile.y1 {
        for x in tile.x0..tile.x1 {
            batch.rays.push(view.ray(x, y, offset));
            batch.pixel.push(local);
            local += 1;
        }
    }
}
