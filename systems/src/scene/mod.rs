//! The scene as data: the components entities are made of, and the systems that turn the World into
//! per-frame data (world transforms, the frame's lights).
//!
//! Depends on nothing else in the crate; everything else depends on it.

pub mod components;
pub mod gather_lights;
pub mod lights;
pub mod propagate_transforms;
