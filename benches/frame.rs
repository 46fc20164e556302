//! Question: how long does a whole frame take (BVH cached, so: ray generation, traversal, shading,
//! shadow rays, output) on the single-ray and the packet path, on one and on all threads? Throughput in
//! primary rays per second.

mod common;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use raylit_systems::accel::packet::Isa;
use raylit_systems::{render_frame, BvhCache, RenderSettings, TracePath};

fn bench(c: &mut Criterion) {
    common::print_isa();
    let threads = rayon::current_num_threads();
    for name in ["spheres", "slivers"] {
        let (mut world, settings) = common::scene(name);
        let mut g = c.benchmark_group(format!("frame/{name}"));
        g.throughput(Throughput::Elements((settings.width * settings.height) as u64));
        g.sample_size(10);
        for n in [1, threads] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
            for (label, path) in [("single", TracePath::Single), ("packet", TracePath::PacketIsa(Isa::detect()))] {
                let s = RenderSettings { path, ..settings.clone() };
                let mut cache = BvhCache::default();
                g.bench_function(format!("{label}_{n}T"), |b| {
                    b.iter(|| pool.install(|| render_frame(&mut world, &mut cache, &s).unwrap()))
                });
            }
        }
        g.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
