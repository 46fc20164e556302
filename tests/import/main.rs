//! The glTF importer: the sample assets in `assets/` (`assets`), the Khronos glTF-Validator test
//! suite (`validator`), and the glTF extensions on files built in the tests (`extensions`). One test
//! binary: `cargo test --test import [NAME]`.

mod assets;
mod budget;
mod extensions;
mod file_access;
mod glb;
mod validator;
