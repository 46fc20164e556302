//! The frame: the camera as the ray generator sees it, screen tiles, the stages that prepare a frame,
//! render its tiles and resolve its film, and the schedule that writes their order down once
//! ([`schedule`]).

pub mod alpha;
pub mod film;
pub mod generate_camera_rays;
pub mod prepare_frame;
pub mod render_tiles;
pub mod resolve_film;
pub mod schedule;
pub mod tiles;
pub mod trace_rays;
pub mod trace_shadow_rays;
pub mod view;
