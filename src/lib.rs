//! raylit: a data-oriented CPU ray tracer. The per-frame systems live in `raylit_systems`; this crate
//! adds what needs I/O or more than one frame: the accuracy report (run time against error) and LDR
//! FLIP.
pub mod accuracy;
pub mod flip;

pub use raylit_systems;
