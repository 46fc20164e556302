//! raylit: a data-oriented CPU ray tracer. The per-frame systems live in [`raylit_systems`]; this crate
//! adds what touches files and engines: the lighting baker ([`bake`]).
pub mod bake;

pub use raylit_systems;
