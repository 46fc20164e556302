//! Question: how much faster are packets than single rays for primary rays, and below how many active
//! lanes should a packet drop to single rays? One thread; throughput in rays per second.

mod common;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use raylit::profile::trace_primary_pass;
use raylit_systems::accel::packet::{Isa, Tuning, FALLBACK_LANES};
use raylit_systems::TracePath;

fn bench(c: &mut Criterion) {
    common::print_isa();
    let pool = common::one_thread();
    for name in ["spheres", "spheres_instanced", "slivers"] {
        let frame = common::prepared(name);
        let mut g = c.benchmark_group(format!("primary/{name}"));
        g.throughput(Throughput::Elements(frame.primary_rays() as u64));
        g.sample_size(10);
        g.bench_function("single", |b| b.iter(|| pool.install(|| trace_primary_pass(&frame, TracePath::Single, Tuning::default(), false))));
        for isa in Isa::available() {
            let k = isa.lanes() as u32;
            let mut thresholds = vec![FALLBACK_LANES];
            if isa == Isa::detect() {
                thresholds = vec![1, 2, 3, 4, 6, k / 2, k];
                thresholds.sort();
                thresholds.dedup();
            }
            if isa == Isa::detect() {
                let tuning = Tuning { grouped_leaves: false, ..Tuning::default() };
                g.bench_function(format!("packet_{}_per_triangle_leaves", isa.name()), |b| {
                    b.iter(|| pool.install(|| trace_primary_pass(&frame, TracePath::PacketIsa(isa), tuning, false)))
                });
            }
            for t in thresholds {
                g.bench_function(format!("packet_{}_fallback_below_{t}", isa.name()), |b| {
                    b.iter(|| pool.install(|| trace_primary_pass(&frame, TracePath::PacketIsa(isa), Tuning { fallback_below: t, ..Tuning::default() }, false)))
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
