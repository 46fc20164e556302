//! The glTF importer: the sample assets in `assets/` (`assets`) and the Khronos glTF-Validator test
//! suite (`validator`). One test binary: `cargo test --test import [NAME]`.

mod assets;
mod glb;
mod validator;
