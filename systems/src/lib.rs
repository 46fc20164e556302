//! raylit-systems: the components of a raylit scene and the plain-function systems that render it.
pub mod components;
pub use components::*;
pub use glam;
pub use hecs;
