//! The acceleration structure and its walks: rays and hits, the robust scalar tests, the two-level BVH
//! (build, the N-wide layout every tracer walks), single-ray and packet traversal with its SIMD
//! backends, and the SoA ray streams the tracers consume.
//!
//! Reads the scene's meshes; knows nothing of shading or the frame.

pub mod build_bvh;
pub mod bvh;
pub mod intersect;
pub mod packet;
pub mod ray;
pub mod streams;
pub mod wide_bvh;
