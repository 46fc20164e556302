//! Wall time of one f64 reference frame of the sphere scene (`testing::scenes::spheres_on_ground`).
//!
//! ```text
//! cargo run --release -p raylit-systems --example reference_time -- [WIDTH HEIGHT K LEVEL [instanced]]
//! ```
//!
//! Defaults: 320×240, k = 9, level 3 (105,728 triangles in one mesh); `instanced` places one shared
//! sphere mesh k² times instead. k = 14, level 4 is the ~1M-triangle scene. Prints the triangle count,
//! the wall time of `render_reference` and its ray/triangle tests.

use std::time::Instant;

use raylit_systems::testing::scenes::spheres_on_ground;
use raylit_systems::*;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let num = |i: usize, default: u32| args.get(i).map_or(default, |s| s.parse().expect("a number"));
    let (width, height, k, level) = (num(0, 320), num(1, 240), num(2, 9), num(3, 3));
    let instanced = args.iter().any(|a| a == "instanced");
    let mut world = spheres_on_ground(k, level, instanced);
    let triangles: usize = world.query::<&Mesh>().iter().map(|m| m.0.triangle_count()).sum();
    let settings = RenderSettings { width, height, ..Default::default() };
    let options = ReferenceOptions::default();
    let t0 = Instant::now();
    let frame = render_reference(&mut world, &settings, &options).expect("the reference renders the scene");
    let secs = t0.elapsed().as_secs_f64();
    let hits = frame.first_hits.iter().filter(|h| h.entity.is_some()).count();
    println!(
        "{width}x{height}, k={k} level={level} instanced={instanced}: {triangles} triangles (in meshes), {secs:.3} s, {} triangle tests, {hits} pixels hit",
        frame.triangle_tests
    );
}
