//! Question: what does each obvhs build preset cost to build, and what does it buy in traversal?
//! Build throughput in triangles per second; after each group, one traced pass per preset prints
//! primary rays per second (single rays and packets) on the tree it built.

mod common;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use raylit::profile::{prepare_frame, trace_primary_pass};
use raylit_systems::accel::build_bvh::build_blas;
use raylit_systems::accel::packet::{Isa, Tuning};
use raylit_systems::{BuildPreset, Mesh, TracePath};

fn bench(c: &mut Criterion) {
    common::print_isa();
    let pool = common::one_thread();
    for name in ["spheres", "slivers"] {
        let (world, mut settings) = common::scene(name);
        let mesh = world.query::<&Mesh>().iter().map(|m| m.0.clone()).max_by_key(|m| m.triangle_count()).unwrap();
        let mut g = c.benchmark_group(format!("build/{name}"));
        g.throughput(Throughput::Elements(mesh.triangle_count() as u64));
        g.sample_size(10);
        for preset in BuildPreset::ALL {
            g.bench_function(preset.name(), |b| b.iter(|| build_blas(&mesh, preset)));
        }
        g.finish();
        for preset in BuildPreset::ALL {
            let (mut world, _) = common::scene(name);
            settings.build_preset = preset;
            let frame = prepare_frame(&mut world, &settings).unwrap();
            let s = pool.install(|| trace_primary_pass(&frame, TracePath::Single, Tuning::default(), false));
            let p = pool.install(|| trace_primary_pass(&frame, TracePath::PacketIsa(Isa::detect()), Tuning::default(), false));
            println!(
                "{name} {:>8}: primary single {:.2} Mrays/s, packet ({}) {:.2} Mrays/s (one pass each)",
                preset.name(),
                s.mrays_per_s(),
                Isa::detect().name(),
                p.mrays_per_s()
            );
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
