//! raylit: glTF scenes rendered by the data-oriented ray tracer of `raylit-systems`.

pub mod profile;

pub use raylit_systems;
