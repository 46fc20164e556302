//! The glTF importer: the sample assets in `assets/` (`assets`), the Khronos glTF-Validator test
//! suite (`validator`), the glTF extensions on files built in the tests (`extensions`), and the faults
//! the gltf crate itself would panic on (`gltf_crate_panics`). One test
//! binary: `cargo test --test import [NAME]`.

mod assets;
mod budget;
mod gltf_crate_panics;
mod extensions;
mod file_access;
mod glb;
mod validator;
mod weld;
