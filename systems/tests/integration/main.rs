//! Integration tests of the systems, one test binary (`cargo test -p raylit-systems --test integration
//! [NAME]`): the BVH against brute force (`bvh`), one film whatever the thread count (`determinism`),
//! the lighting model against closed forms (`lighting`), packets against single rays (`packets`), the
//! f64 reference's BVH against its brute force (`reference`), the shadow-terminator fix on a coarse
//! smooth sphere (`shadow_terminator`), mip-mapped texture lookups (`textures`), the exact skips of
//! scene analysis (`skips`).

mod alpha;
mod bvh;
mod determinism;
mod lighting;
mod materials;
mod packets;
mod reference;
mod shadow_terminator;
mod skips;
mod textures;
