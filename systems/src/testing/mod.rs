//! Geometry as code for tests, benchmarks and the profiler's checks (feature `testing`): shapes
//! (planes, boxes, icospheres), whole test scenes, and the one seeded generator tests draw from.

pub mod rng;
pub mod scenes;
pub mod shapes;
