//! Shared set-up of the benchmarks: the scenes (built in code, scaled down from the peers' scenes for
//! bench time) and their prepared rays, traced on one thread unless a benchmark says otherwise.
#![allow(dead_code)]

use raylit::profile::{prepare_frame, FrameRays};
use raylit_systems::accel::packet::Isa;
use raylit_systems::testing::scenes;
use raylit_systems::RenderSettings;

/// Name, world builder and image size of each benchmark scene.
pub fn scene(name: &str) -> (hecs::World, RenderSettings) {
    let settings = RenderSettings { width: 320, height: 240, ..Default::default() };
    let world = match name {
        // spheres100k scaled to 6×6 spheres (~48k triangles), as one mesh like the peers' soup.
        "spheres" => scenes::spheres_on_ground(6, 3, false),
        // The same spheres as 36 instances of one mesh: exercises the top level.
        "spheres_instanced" => scenes::spheres_on_ground(6, 3, true),
        // slivers scaled to 25k needles.
        "slivers" => scenes::slivers(25_000, 1024),
        other => panic!("unknown bench scene {other}"),
    };
    (world, settings)
}

pub fn prepared(name: &str) -> FrameRays {
    let (mut world, settings) = scene(name);
    prepare_frame(&mut world, &settings).expect("bench scenes render")
}

pub fn one_thread() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap()
}

pub fn print_isa() {
    let isa = Isa::detect();
    println!("packet instruction set: {isa}; available: {:?}", Isa::available().iter().map(|i| i.name()).collect::<Vec<_>>());
}
