//! Whole programs run as child processes: the `raylit` command line as a user meets it (`cli`, and
//! exposure and tone mapping in `exposure`), and POV-Ray as an independent reference renderer
//! (`povray`). One test binary:
//! `cargo test --test programs [NAME]`.

#[path = "../common/mod.rs"]
mod common;

mod cli;
mod exposure;
mod povray;
