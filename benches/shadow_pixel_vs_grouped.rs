//! Question: is a tile's shadow-ray stream traced faster in emission (pixel) order or grouped by light,
//! octant and origin Morton code, single rays and packets? One thread; rays per second.

mod common;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use raylit::profile::trace_shadow_pass;
use raylit_systems::accel::packet::{Isa, Tuning};
use raylit_systems::render::trace_shadow_rays::grouped_order;
use raylit_systems::{ShadowOrder, TracePath};

fn bench(c: &mut Criterion) {
    common::print_isa();
    let pool = common::one_thread();
    for name in ["spheres", "slivers"] {
        let frame = common::prepared(name);
        let mut g = c.benchmark_group(format!("shadow/{name}"));
        g.throughput(Throughput::Elements(frame.shadow_rays() as u64));
        g.sample_size(10);
        for (label, path) in [("single", TracePath::Single), ("packet", TracePath::PacketIsa(Isa::detect()))] {
            for (o, order) in [("pixel", ShadowOrder::Pixel), ("grouped", ShadowOrder::Grouped)] {
                g.bench_function(format!("{label}_{o}"), |b| {
                    b.iter(|| pool.install(|| trace_shadow_pass(&frame, path, order, Tuning::default(), false)))
                });
            }
        }
        // What grouping itself costs (the traced passes above use orders computed beforehand).
        g.bench_function("grouped_order_sort_only", |b| {
            b.iter(|| frame.tiles.iter().map(|t| grouped_order(&t.shadow).len()).sum::<usize>())
        });
        g.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
