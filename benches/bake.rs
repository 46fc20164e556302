//! One question: how fast does the baker trace shadow rays compared with the renderer, on the same
//! scene? A 1024×1024 lightmap of a 10 m floor with nine boxes standing on it (they cast the shadows)
//! and four point lights, against a 1024×1024 render of the same scene through an orthographic camera
//! looking straight down at the floor (so both shade about the same surface points); both in this one
//! run.
//!
//! Prints texels/s and shadow rays/s for each; criterion's throughput is shadow rays per second. The
//! bake is measured with its leak test on (4 tangent rays per sample, the default) and off, since
//! those extra closest-hit rays are part of the bake's cost but not shadow rays.

use std::ops::ControlFlow;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use raylit::bake::{bake, BakeOutput, BakeSettings, Resolution};
use raylit_systems::glam::{Quat, Vec3};
use raylit_systems::{render_frame, BvhCache, Camera, Projection, RenderSettings, Transform};

#[path = "../tests/common/lightmapped.rs"]
mod common;

fn bake_once(world: &hecs::World, s: &BakeSettings) -> BakeOutput {
    bake(world, s, &mut |_| ControlFlow::Continue(())).expect("bake")
}

fn benches(c: &mut Criterion) {
    let (mut world, floor) = common::benchmark_scene();
    let threads = rayon::current_num_threads();
    let isa = raylit_systems::TracePath::Packet.isa().map(|i| i.name()).unwrap_or("scalar");
    println!("bake bench: {threads} rayon threads, packet traversal ({isa}) for both the bake and the render");
    let mut group = c.benchmark_group("bake_vs_render");
    group.sample_size(10);
    group.measurement_time(std::time::Duration::from_secs(15));

    let bake_settings = |leak_rays: u32| BakeSettings {
        resolution: Resolution::Fixed(1024),
        entities: Some(vec![floor]),
        leak_rays,
        ..Default::default()
    };
    let down = Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2);
    let camera = world.spawn((
        Transform { translation: Vec3::new(0.0, 10.0, 0.0), rotation: down, scale: Vec3::ONE },
        Camera { projection: Projection::Orthographic { xmag: 5.0, ymag: 5.0 }, znear: 0.0, zfar: None },
    ));
    let rs = RenderSettings { width: 1024, height: 1024, camera: Some(camera), ..Default::default() };
    let mut cache = BvhCache::default();
    render_frame(&mut world, &mut cache, &rs).expect("render");

    // Side by side: the machine is shared, so the three runs alternate, round after round, and the
    // ratios are taken within a round. Rates: shadow rays / wall time, and shadow rays / time spent in
    // trace_shadow_rays (thread time, × threads).
    const ROUNDS: usize = 5;
    let mut rows: Vec<[f64; 6]> = Vec::new();
    for round in 0..ROUNDS {
        let mut row = [0.0; 6];
        for (k, leak) in [4u32, 0].into_iter().enumerate() {
            let t = Instant::now();
            let out = bake_once(&world, &bake_settings(leak));
            let secs = t.elapsed().as_secs_f64();
            let st = out.stats;
            row[2 * k] = st.shadow_rays as f64 / secs / 1e6;
            row[2 * k + 1] = st.shadow_rays as f64 / st.shadow_seconds * threads as f64 / 1e6;
            println!(
                "round {round} bake 1024² leak_rays={leak}: {secs:.3} s, {:.2} M texels/s, {} shadow rays ({:.2} M/s wall, {:.2} M/s in trace_shadow_rays), {} leak rays",
                st.texels as f64 / secs / 1e6, st.shadow_rays, row[2 * k], row[2 * k + 1], st.leak_rays
            );
        }
        let t = Instant::now();
        let frame = render_frame(&mut world, &mut cache, &rs).expect("render");
        let secs = t.elapsed().as_secs_f64();
        let st = &frame.stats;
        row[4] = st.shadow_rays as f64 / secs / 1e6;
        row[5] = st.shadow_rays as f64 / st.times.shadow.as_secs_f64() * threads as f64 / 1e6;
        println!(
            "round {round} render 1024² top view: {secs:.3} s, {} primary + {} shadow rays ({:.2} M/s wall, {:.2} M/s in trace_shadow_rays)",
            st.primary_rays, st.shadow_rays, row[4], row[5]
        );
        rows.push(row);
    }
    let median = |f: &dyn Fn(&[f64; 6]) -> f64| {
        let mut v: Vec<f64> = rows.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    println!(
        "median over {ROUNDS} rounds: bake/render shadow rays per second of wall time: leak4 {:.2}×, leak0 {:.2}×; \
         in trace_shadow_rays: leak4 {:.2}×, leak0 {:.2}×",
        median(&|r| r[0] / r[4]),
        median(&|r| r[2] / r[4]),
        median(&|r| r[1] / r[5]),
        median(&|r| r[3] / r[5]),
    );

    for leak_rays in [4u32, 0] {
        let s = bake_settings(leak_rays);
        let rays = bake_once(&world, &s).stats.shadow_rays;
        group.throughput(Throughput::Elements(rays));
        group.bench_function(format!("bake_1024_leak{leak_rays}"), |b| b.iter(|| bake_once(&world, &s)));
    }
    let rays = render_frame(&mut world, &mut cache, &rs).expect("render").stats.shadow_rays;
    group.throughput(Throughput::Elements(rays));
    group.bench_function("render_1024_top", |b| b.iter(|| render_frame(&mut world, &mut cache, &rs).expect("render")));
    group.finish();
}

criterion_group!(bake_benches, benches);
criterion_main!(bake_benches);
