//! System: the camera rays of one tile for one sample index.
//!
//! Reads: the frame's [`View`]. Writes: the tile's [`RayBatch`] (cleared first): the tile is cut into
//! `block` = (width, height) pixel blocks, row by row, and each block's rays are emitted together, in
//! row order inside the block, with `RayBatch::blocks` marking where each block starts. Neighbouring
//! rays are neighbouring pixels, and a block is one packet for the packet tracer (4×4 pixels for
//! K = 16, 4×2 for K = 8, 2×2 for K = 4). `(1, 1)` gives plain row order.

use crate::accel::streams::RayBatch;
use crate::render::tiles::{sample_offset, Tile};
use crate::accel::packet::simd::{scalar::Scalar, Backend};
use crate::render::view::{View, LANES};

pub fn generate_camera_rays(view: &View, tile: &Tile, sample: u32, spp: u32, block: (u32, u32), batch: &mut RayBatch) {
    #[cfg(target_arch = "x86_64")]
    if crate::accel::packet::simd::avx2::available() {
        // SAFETY: the CPU has AVX2 and the bit-manipulation instructions (`avx2::available`).
        return unsafe { generate_avx2(view, tile, sample, spp, block, batch) };
    }
    // SAFETY: the scalar backend runs anywhere.
    unsafe { generate::<Scalar>(view, tile, sample, spp, block, batch) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2,bmi1,bmi2,lzcnt,popcnt")]
unsafe fn generate_avx2(view: &View, tile: &Tile, sample: u32, spp: u32, block: (u32, u32), batch: &mut RayBatch) {
    generate::<crate::accel::packet::simd::avx2::Avx2>(view, tile, sample, spp, block, batch)
}

#[inline(always)]
unsafe fn generate<B: Backend<LANES>>(view: &View, tile: &Tile, sample: u32, spp: u32, block: (u32, u32), batch: &mut RayBatch) {
    batch.rays.clear();
    batch.pixel.clear();
    batch.weight.clear();
    batch.blocks.clear();
    let offset = sample_offset(sample, spp);
    let (bw, bh) = (block.0.max(1), block.1.max(1));
    let w = tile.width();
    let n = tile.pixel_count();
    batch.rays.reserve(n);
    batch.pixel.reserve(n);
    batch.blocks.reserve(n.div_ceil((bw * bh) as usize));
    // Each column's and each row's part of the ray once per tile (see `RayGenerator`); then the
    // pixels in emission order, LANES rays at a time, straight into the batch.
    let g = view.ray_generator();
    // On the stack for tiles up to STACK pixels wide and high (the default is 16), without an
    // allocation per tile.
    const STACK: usize = 64;
    let (mut column_stack, mut row_stack) = ([0.0f32; STACK], [0.0f32; STACK]);
    let (mut column_heap, mut row_heap) = (Vec::new(), Vec::new());
    let columns = scratch(&mut column_stack, &mut column_heap, (tile.x1 - tile.x0) as usize);
    for (c, x) in columns.iter_mut().zip(tile.x0..tile.x1) {
        *c = g.column(x, offset.x);
    }
    let rows = scratch(&mut row_stack, &mut row_heap, (tile.y1 - tile.y0) as usize);
    for (r, y) in rows.iter_mut().zip(tile.y0..tile.y1) {
        *r = g.row(y, offset.y);
    }
    let (columns, rows): (&[f32], &[f32]) = (columns, rows);
    let (mut xs, mut ys, mut lanes) = ([0.0f32; LANES], [0.0f32; LANES], 0);
    let h = tile.y1 - tile.y0;
    // Blocks 4 pixels wide and an even number of rows high (the 4×2 and 4×4 packets) fill the lanes
    // with two of their rows at a time, built in registers: inside the tile they skip the per-pixel
    // bookkeeping (and the round trip of the coordinates through memory).
    let pairs = LANES == 8 && bw == 4 && bh % 2 == 0 && g.is_perspective();
    let low = B::from_bits(0x0f);
    for by in (0..h).step_by(bh as usize) {
        let y_end = (by + bh).min(h);
        for bx in (0..w).step_by(bw as usize) {
            batch.blocks.push(batch.pixel.len() as u32);
            if pairs && bx + 4 <= w && y_end == by + bh {
                if lanes > 0 {
                    g.lane_rays::<B>(&xs, &ys, lanes, &mut batch.rays);
                    lanes = 0;
                }
                let x = B::repeat4(&[columns[bx as usize], columns[bx as usize + 1], columns[bx as usize + 2], columns[bx as usize + 3]]);
                let mut y = by;
                while y < y_end {
                    let yv = B::select(low, B::splat(rows[y as usize]), B::splat(rows[y as usize + 1]));
                    g.lane_rays_of::<B>(x, yv, LANES, &mut batch.rays);
                    let (p0, p1) = (y * w + bx, (y + 1) * w + bx);
                    batch.pixel.extend_from_slice(&[p0, p0 + 1, p0 + 2, p0 + 3, p1, p1 + 1, p1 + 2, p1 + 3]);
                    y += 2;
                }
                continue;
            }
            for y in by..y_end {
                for x in bx..(bx + bw).min(w) {
                    (xs[lanes], ys[lanes]) = (columns[x as usize], rows[y as usize]);
                    batch.pixel.push(y * w + x);
                    lanes += 1;
                    if lanes == LANES {
                        g.lane_rays::<B>(&xs, &ys, LANES, &mut batch.rays);
                        lanes = 0;
                    }
                }
            }
        }
    }
    if lanes > 0 {
        g.lane_rays::<B>(&xs, &ys, lanes, &mut batch.rays);
    }
}

/// The first `n` floats of `stack` when they fit, else `heap` grown to `n`.
#[inline(always)]
fn scratch<'a, const S: usize>(stack: &'a mut [f32; S], heap: &'a mut Vec<f32>, n: usize) -> &'a mut [f32] {
    if n <= S {
        &mut stack[..n]
    } else {
        heap.resize(n, 0.0);
        heap
    }
}

#[cfg(test)]
mod tests {
    use glam::{DAffine3, DQuat, Vec2};

    use super::*;
    use crate::scene::components::{Camera, Projection};

    /// Each ray of a tile is the one `View::ray` gives for its pixel, bit for bit, for both
    /// projections, any sample offset and any block shape.
    #[test]
    fn rays_are_view_ray_of_their_pixel() {
        let place = DAffine3::from_rotation_translation(DQuat::from_euler(glam::EulerRot::YXZ, 0.7, -0.3, 0.1), glam::DVec3::new(1.0, 2.0, 3.0));
        let cameras = [
            Camera { projection: Projection::Perspective { yfov: 0.9, aspect_ratio: None }, znear: 0.05, zfar: Some(80.0) },
            Camera { projection: Projection::Orthographic { xmag: 3.0, ymag: 2.0 }, znear: 0.0, zfar: None },
        ];
        for camera in cameras {
            let view = View::new(camera, &place, 37, 23);
            let tile = Tile { x0: 5, y0: 3, x1: 22, y1: 17 };
            for (sample, spp) in [(0, 1), (3, 8)] {
                let offset: Vec2 = sample_offset(sample, spp);
                for block in [(1, 1), (4, 2), (4, 4), (2, 2), (3, 2), (8, 1)] {
                    let mut batch = RayBatch::default();
                    generate_camera_rays(&view, &tile, sample, spp, block, &mut batch);
                    assert_eq!(batch.rays.len(), tile.pixel_count());
                    // Block by block, each block's pixels in row order.
                    let (w, h) = (tile.width(), tile.y1 - tile.y0);
                    let (mut order, mut starts) = (Vec::new(), Vec::new());
                    for by in (0..h).step_by(block.1 as usize) {
                        for bx in (0..w).step_by(block.0 as usize) {
                            starts.push(order.len() as u32);
                            for y in by..(by + block.1).min(h) {
                                order.extend((bx..(bx + block.0).min(w)).map(|x| y * w + x));
                            }
                        }
                    }
                    assert_eq!((&batch.pixel, &batch.blocks), (&order, &starts), "block {block:?}");
                    // The baseline backend gives the same rays.
                    let mut baseline = RayBatch::default();
                    // SAFETY: the scalar backend runs anywhere.
                    unsafe { generate::<Scalar>(&view, &tile, sample, spp, block, &mut baseline) };
                    assert_eq!((&baseline.rays, &baseline.pixel), (&batch.rays, &batch.pixel), "block {block:?}");
                    let mut seen = vec![false; tile.pixel_count()];
                    for (ray, &p) in batch.rays.iter().zip(&batch.pixel) {
                        let (x, y) = (tile.x0 + p % tile.width(), tile.y0 + p / tile.width());
                        assert!(!std::mem::replace(&mut seen[p as usize], true), "pixel {p} twice");
                        assert_eq!(*ray, view.ray(x, y, offset), "{camera:?} block {block:?} pixel ({x}, {y})");
                    }
                }
            }
        }
    }
}
