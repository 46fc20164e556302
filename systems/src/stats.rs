//! Counters and timings of a frame: what was traced, what was skipped, where the time went.

use std::time::Duration;

/// Per-ray traversal counters, reported by the profiler.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TraversalCounts {
    pub nodes: u32,
    pub leaves: u32,
    pub triangles: u32,
}

impl std::ops::AddAssign for TraversalCounts {
    fn add_assign(&mut self, o: Self) {
        self.nodes += o.nodes;
        self.leaves += o.leaves;
        self.triangles += o.triangles;
    }
}

/// Shadow rays that shading did not emit, by the rule that saved them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SkipCounters {
    /// The surface faces away from the light (`n·l ≤ 0`).
    pub facing_away: u64,
    /// Beyond the light's range, outside its cone, or at the light itself.
    pub out_of_range: u64,
    /// The diffuse + specular term is exactly zero.
    pub zero_contribution: u64,
    /// The material reflects no direct light at all (no diffuse, no specular).
    pub no_direct_term: u64,
    /// Specular evaluations skipped because the material has none.
    pub specular_skipped: u64,
    /// Below [`crate::settings::RenderSettings::light_cull_threshold`] (not emitted, not added: changes the image).
    pub culled: u64,
    /// Not visited: the light cannot reach the hit instance's bounds (`FeatureSkips::instance_lights`).
    pub not_near_instance: u64,
}

impl std::ops::AddAssign for SkipCounters {
    fn add_assign(&mut self, o: Self) {
        self.facing_away += o.facing_away;
        self.out_of_range += o.out_of_range;
        self.zero_contribution += o.zero_contribution;
        self.no_direct_term += o.no_direct_term;
        self.specular_skipped += o.specular_skipped;
        self.culled += o.culled;
        self.not_near_instance += o.not_near_instance;
    }
}

/// Time per stage, summed over tiles (thread time, not wall time).
#[derive(Clone, Copy, Debug, Default)]
pub struct StageTimes {
    pub bvh_build: Duration,
    pub ray_generation: Duration,
    pub primary: Duration,
    pub shading: Duration,
    pub shadow: Duration,
    pub resolve: Duration,
}

impl std::ops::AddAssign for StageTimes {
    fn add_assign(&mut self, o: Self) {
        self.bvh_build += o.bvh_build;
        self.ray_generation += o.ray_generation;
        self.primary += o.primary;
        self.shading += o.shading;
        self.shadow += o.shadow;
        self.resolve += o.resolve;
    }
}

/// Counters and timings of one frame. The traversal counts (`primary_counts`, `shadow_counts`) and
/// packet statistics (`packets`, `shadow_packets`) are gathered only when the frame records per-pixel
/// counts (`RenderSettings::record_pixel_counts`): the walks that do not count skip them.
#[derive(Clone, Debug, Default)]
pub struct FrameStats {
    pub primary_rays: u64,
    pub primary_hits: u64,
    pub shadow_rays: u64,
    pub shadow_occluded: u64,
    pub primary_counts: TraversalCounts64,
    pub shadow_counts: TraversalCounts64,
    pub skipped: SkipCounters,
    pub times: StageTimes,
    /// Packet statistics of the primary rays (zero on the single-ray path).
    pub packets: PacketStats,
    /// Packet statistics of the shadow rays (zero on the single-ray path).
    pub shadow_packets: PacketStats,
}

/// [`TraversalCounts`] summed over many rays.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TraversalCounts64 {
    pub nodes: u64,
    pub leaves: u64,
    pub triangles: u64,
}

impl std::ops::AddAssign<TraversalCounts> for TraversalCounts64 {
    fn add_assign(&mut self, o: TraversalCounts) {
        self.nodes += o.nodes as u64;
        self.leaves += o.leaves as u64;
        self.triangles += o.triangles as u64;
    }
}

impl std::ops::AddAssign for TraversalCounts64 {
    fn add_assign(&mut self, o: Self) {
        self.nodes += o.nodes;
        self.leaves += o.leaves;
        self.triangles += o.triangles;
    }
}

/// Lane utilisation of the packet tracer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PacketStats {
    pub packets: u64,
    /// Node visits by a packet, and the active lanes summed over those visits.
    pub node_visits: u64,
    pub node_active_lanes: u64,
    pub triangle_tests: u64,
    pub triangle_active_lanes: u64,
    /// Packets that dropped to single rays for part of their traversal.
    pub fallbacks: u64,
    /// Single-ray walks the packets started (one per lane and subtree handed over), and the node
    /// visits those walks made.
    pub single_walks: u64,
    pub single_nodes: u64,
    pub lanes: u32,
}

impl std::ops::AddAssign for PacketStats {
    fn add_assign(&mut self, o: Self) {
        self.packets += o.packets;
        self.node_visits += o.node_visits;
        self.node_active_lanes += o.node_active_lanes;
        self.triangle_tests += o.triangle_tests;
        self.triangle_active_lanes += o.triangle_active_lanes;
        self.fallbacks += o.fallbacks;
        self.single_walks += o.single_walks;
        self.single_nodes += o.single_nodes;
        self.lanes = self.lanes.max(o.lanes);
    }
}

impl std::ops::AddAssign for FrameStats {
    fn add_assign(&mut self, o: Self) {
        self.primary_rays += o.primary_rays;
        self.primary_hits += o.primary_hits;
        self.shadow_rays += o.shadow_rays;
        self.shadow_occluded += o.shadow_occluded;
        self.primary_counts += o.primary_counts;
        self.shadow_counts += o.shadow_counts;
        self.skipped += o.skipped;
        self.times += o.times;
        self.packets += o.packets;
        self.shadow_packets += o.shadow_packets;
    }
}

