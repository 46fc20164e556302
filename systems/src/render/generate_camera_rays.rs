//! System: the camera rays of one tile for one sample index.
//!
//! Reads: the frame's [`View`]. Writes: the tile's [`RayBatch`] (cleared first): the tile is cut into
//! `block` = (width, height) pixel blocks, row by row, and each block's rays are emitted together, in
//! row order inside the block, with `RayBatch::blocks` marking where each block starts. Neighbouring
//! rays are neighbouring pixels, and a block is one packet for the packet tracer (4×4 pixels for
//! K = 16, 4×2 for K = 8, 2×2 for K = 4). `(1, 1)` gives plain row order.

use crate::accel::streams::RayBatch;
use crate::render::tiles::{sample_offset, Tile};
use crate::render::view::View;

pub fn generate_camera_rays(view: &View, tile: &Tile, sample: u32, spp: u32, block: (u32, u32), batch: &mut RayBatch) {
    batch.rays.clear();
    batch.pixel.clear();
    batch.weight.clear();
    batch.blocks.clear();
    let offset = sample_offset(sample, spp);
    let (bw, bh) = (block.0.max(1), block.1.max(1));
    let w = tile.width();
    for by in (tile.y0..tile.y1).step_by(bh as usize) {
        for bx in (tile.x0..tile.x1).step_by(bw as usize) {
            batch.blocks.push(batch.rays.len() as u32);
            for y in by..(by + bh).min(tile.y1) {
                for x in bx..(bx + bw).min(tile.x1) {
                    batch.rays.push(view.ray(x, y, offset));
                    batch.pixel.push((y - tile.y0) * w + (x - tile.x0));
                }
            }
        }
    }
}
