//! The film a frame resolves into, and what one tile hands back to it.

use glam::Vec3;

use crate::accel::ray::Hit;
use crate::render::tiles::Tile;
use crate::stats::FrameStats;

/// A linear-light image (rows top to bottom).
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Vec3>,
}

impl Film {
    pub fn new(width: u32, height: u32) -> Self {
        Self { width, height, pixels: vec![Vec3::ZERO; (width * height) as usize] }
    }
    pub fn get(&self, x: u32, y: u32) -> Vec3 {
        self.pixels[(y * self.width + x) as usize]
    }
}

/// What one tile produced.
#[derive(Clone, Debug)]
pub struct TileResult {
    pub tile: Tile,
    /// Sum over samples of each tile pixel's radiance.
    pub radiance: Vec<Vec3>,
    /// Nodes visited by each pixel's rays (primary + shadow), when recorded.
    pub pixel_nodes: Vec<u32>,
    /// Closest hit of each pixel's first sample (for comparing tracers).
    pub first_hits: Vec<Hit>,
    /// Shadow rays of each pixel's first sample: bit 0 some reached their light, bit 1 some were blocked.
    pub shadow_mask: Vec<u8>,
    pub stats: FrameStats,
}
