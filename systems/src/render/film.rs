//! The film a frame resolves into, and what one tile hands back to it.

use glam::Vec3;

use crate::accel::ray::Hit;
use crate::render::tiles::Tile;
use crate::render::view::View;
use crate::shade::analyse_scene::SceneFeatures;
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

/// A rendered frame.
#[derive(Clone, Debug)]
pub struct FrameOutput {
    pub film: Film,
    pub stats: FrameStats,
    /// Nodes visited per pixel (primary + shadow rays, all samples), when `record_pixel_counts`.
    pub pixel_nodes: Option<Vec<u32>>,
    /// Closest hit of each pixel's first sample, row by row.
    pub first_hits: Vec<Hit>,
    /// The entity of each instance (`Hit::instance` indexes this).
    pub instance_entities: Vec<hecs::Entity>,
    pub view: View,
    /// Shadow rays of each pixel's first sample, row by row: bit 0 some reached their light, bit 1
    /// some were blocked (the f64 reference reports the same, for counting shadow mismatches).
    pub shadow_mask: Vec<u8>,
    /// What `analyse_scene` found (and so what shading skipped, when `settings.skips` allows), with
    /// `unchanged` set when nothing moved since the BVH cache's previous frame.
    pub features: SceneFeatures,
}
