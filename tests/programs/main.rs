//! Whole programs run as child processes: the `raylit` command line as a user meets it (`cli`, `bake`, and
//! exposure and tone mapping in `exposure`), POV-Ray as an independent reference renderer
//! (`povray`), and the farm front ends around `raylit render` (`openjd`, `parallel`, `kubernetes`,
//! helpers in `farm`). One test binary:
//! `cargo test --test programs [NAME]`.

#[path = "../common/mod.rs"]
mod common;

mod bake;
mod cli;
mod exposure;
mod farm;
mod kubernetes;
mod memory;
mod openjd;
mod parallel;
mod povray;
