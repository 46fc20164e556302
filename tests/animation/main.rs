//! Animation: clips, skins and morph targets against the glTF spec (`clips`), `raylit render --frames`
//! as a render farm runs it (`sequence`), and how far refitting degrades a skinned BLAS
//! (`refit_quality`) and what the refit-rebuild ratio trades (`refit_ratio`). One test binary: `cargo test --test animation [NAME]`.

mod clips;
mod refit_quality;
mod refit_ratio;
mod sequence;
mod shards;
