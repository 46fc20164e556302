//! raylit: a data-oriented CPU ray tracer. glTF scenes are imported into a `hecs::World`
//! ([`import`]), the systems of `raylit-systems` render them.

pub mod import;
pub mod info;

pub use raylit_systems as systems;
