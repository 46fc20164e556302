//! The profilers: `profile_rays` on ray files against a brute-force oracle (`profile_rays`), and the
//! accuracy report on the suite scenes (`accuracy`, ignored by default). One test binary:
//! `cargo test --test profile [NAME]`.

#[path = "../common/mod.rs"]
mod common;

mod accuracy;
mod profile_rays;
