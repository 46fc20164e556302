//! The frame: the camera as the ray generator sees it, screen tiles, the systems that generate, trace
//! and shade rays per tile, the film, and the schedule that runs them in order.

pub mod film;
pub mod generate_camera_rays;
pub mod resolve_film;
pub mod schedule;
pub mod tiles;
pub mod trace_rays;
pub mod trace_shadow_rays;
pub mod view;
