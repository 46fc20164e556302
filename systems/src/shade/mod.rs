//! Shading: what a hit point knows (position with its error bound, interpolated attributes), texture
//! footprints and lookups, the Phong lighting model that turns hits into film radiance and shadow rays, and the
//! analysis that finds the shading work a scene does not need.

pub mod analyse_scene;
pub mod footprint;
pub mod light_lanes;
pub mod material;
pub mod metallic_roughness;
pub mod power;
pub mod shade_hits;
pub mod surface;
pub mod texture;
