//! The stress suite: watertightness, shadow acne, invariance under translation, scale and mirroring,
//! degenerate input, trace-path agreement and the f64 reference, on scenes from `tests/common/`.
//! One test binary: `cargo test --test stress [NAME]`, e.g. `cargo test --test stress watertight`.

#[path = "../common/mod.rs"]
mod common;

mod degenerate;
mod far_vertices;
mod invariance;
mod reference;
mod shadow_acne;
mod trace_paths;
mod watertight;
