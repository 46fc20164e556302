//! Wall time of one f64 reference frame of the sphere scene (`testing::scenes::spheres_on_ground`).
//!
//! ```text
//! cargo run --release -p raylit-systems --example reference_time -- [WIDTH HEIGHT K LEVEL [instanced] [brute]]
//! ```
//!
//! Defaults: 320×240, k = 9, level 3 (105,728 triangles in one mesh); `instanced` places one shared
//! sphere mesh k² times instead; `brute` traces by brute force (`ReferenceOptions::brute_force`) instead
//! of through the reference's BVH. k = 14, level 4 is the ~1M-triangle scene. Prints the triangle count,
//! the wall time of `render_reference`, the time of gathering the geometry and building the BVH alone
//! (`ReferenceGeometry::new`), the frame's ray/triangle tests and a hash of the frame (the same for the
//! BVH and brute force).

use std::time::Instant;

use raylit_systems::testing::scenes::spheres_on_ground;
use raylit_systems::*;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let numbers: Vec<u32> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let num = |i: usize, default: u32| numbers.get(i).copied().unwrap_or(default);
    let (width, height, k, level) = (num(0, 320), num(1, 240), num(2, 9), num(3, 3));
    let instanced = args.iter().any(|a| a == "instanced");
    let brute_force = args.iter().any(|a| a == "brute");
    let mut world = spheres_on_ground(k, level, instanced);
    let triangles: usize = world.query::<&Mesh>().iter().map(|m| m.0.triangle_count()).sum();
    let settings = RenderSettings { width, height, ..Default::default() };
    let options = ReferenceOptions { brute_force };
    let t0 = Instant::now();
    let frame = render_reference(&mut world, &settings, &options).expect("the reference renders the scene");
    let secs = t0.elapsed().as_secs_f64();
    let hits = frame.first_hits.iter().filter(|h| h.entity.is_some()).count();
    // The gathering and BVH build alone (in world space, the transforms already propagated).
    let t1 = Instant::now();
    let geometry = reference::ReferenceGeometry::new(&world);
    let build = t1.elapsed().as_secs_f64();
    drop(geometry);
    // FNV-1a over the bits of the pixels, first hits and shadow masks: equal for equal frames.
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    let mut mix = |x: u64| hash = (hash ^ x).wrapping_mul(0x0100_0000_01b3);
    for (p, (h, m)) in frame.film.pixels.iter().zip(frame.first_hits.iter().zip(&frame.shadow_mask)) {
        for c in p.to_array() {
            mix(c.to_bits());
        }
        mix(h.t.to_bits());
        mix(h.triangle as u64);
        mix(*m as u64);
    }
    println!(
        "{width}x{height}, k={k} level={level} instanced={instanced} brute_force={brute_force}: {triangles} triangles (in meshes), {secs:.3} s ({build:.3} s of it gathering and building), {} triangle tests, {hits} pixels hit, frame hash {hash:016x}",
        frame.triangle_tests
    );
}
