//! What bounce light costs and what it buys: a Cornell-style box (white floor, ceiling and back wall,
//! a red and a green side wall, a white block, a point light under the ceiling) baked into one atlas
//! with two bounces at 4 to 256 paths per sample point, each bake's time and its error against a
//! 4096-path bake of the same scene.
//!
//! ```text
//! cargo run --release --example bounce_light [REFERENCE_PATHS]
//! ```
//!
//! (`REFERENCE_PATHS` defaults to 4096; a smaller one gives a quicker, noisier reference.)
//!
//! It prints, per path count: the wall time, the mean texel value (direct light alone first), the
//! root-mean-square relative error of the texels against the 4096-path reference, and the same bake
//! with its bounce light denoised (`BakeSettings::denoise`): its time and error. Monte Carlo noise
//! falls as 1/√paths, so each fourfold increase should about halve the unfiltered error.

use std::ops::ControlFlow;
use std::sync::Arc;
use std::time::Instant;

use raylit::bake::{bake, AtlasSettings, BakeOutput, BakeSettings, BounceLight, TEXEL_CONSERVATIVE, TEXEL_SAMPLED};
use raylit_systems::glam::Vec3;
use raylit_systems::*;

/// A quad with corners `o`, `o + a`, `o + a + b`, `o + b`, its front side toward `a × b`.
fn quad(name: &str, o: Vec3, a: Vec3, b: Vec3) -> MeshData {
    MeshData { name: name.into(), positions: vec![o, o + a, o + a + b, o + b], indices: vec![0, 1, 2, 0, 2, 3], ..Default::default() }
}

/// An axis-aligned block `[lo, hi]`, faces outward.
fn block(lo: Vec3, hi: Vec3) -> MeshData {
    let d = hi - lo;
    let (x, y, z) = (Vec3::X * d.x, Vec3::Y * d.y, Vec3::Z * d.z);
    let faces = [(lo, z, y), (lo + x, y, z), (lo, x, z), (lo + y, z, x), (lo, y, x), (lo + z, x, y)];
    let mut m = MeshData { name: "block".into(), ..Default::default() };
    for (o, a, b) in faces {
        let q = quad("", o, a, b);
        let base = m.positions.len() as u32;
        m.positions.extend(q.positions);
        m.indices.extend(q.indices.iter().map(|i| i + base));
    }
    m
}

fn main() {
    let mut world = hecs::World::new();
    let phong = |c: Vec3| Material::phong(c, Vec3::ZERO, 1.0);
    let (white, red, green) = (phong(Vec3::splat(0.75)), phong(Vec3::new(0.63, 0.065, 0.05)), phong(Vec3::new(0.14, 0.45, 0.09)));
    let mut spawn = |mesh: MeshData, m: &Material| world.spawn((Transform::IDENTITY, Mesh(Arc::new(mesh)), m.clone()));
    // The room [-1, 1] × [0, 2] × [-1, 1], open toward +z, every face's front inside.
    spawn(quad("floor", Vec3::new(-1.0, 0.0, -1.0), Vec3::Z * 2.0, Vec3::X * 2.0), &white);
    spawn(quad("ceiling", Vec3::new(-1.0, 2.0, -1.0), Vec3::X * 2.0, Vec3::Z * 2.0), &white);
    spawn(quad("back", Vec3::new(-1.0, 0.0, -1.0), Vec3::X * 2.0, Vec3::Y * 2.0), &white);
    spawn(quad("left", Vec3::new(-1.0, 0.0, -1.0), Vec3::Y * 2.0, Vec3::Z * 2.0), &red);
    spawn(quad("right", Vec3::new(1.0, 0.0, -1.0), Vec3::Z * 2.0, Vec3::Y * 2.0), &green);
    spawn(block(Vec3::new(-0.6, 0.0, -0.5), Vec3::new(0.0, 1.2, 0.1)), &white);
    world.spawn((Transform::from_translation(Vec3::new(0.0, 1.9, 0.0)), PointLight { color: Vec3::ONE, intensity: 4.0, range: None }));

    let go = &mut |_| ControlFlow::Continue(());
    let atlas = Some(AtlasSettings { page_size: 256, ..Default::default() });
    let run = |bounce: Option<BounceLight>, denoise: bool, go: &mut dyn FnMut(_) -> ControlFlow<()>| {
        let s = BakeSettings { atlas, bounce, denoise, ..Default::default() };
        let start = Instant::now();
        let out = bake(&world, &s, go).expect("bake");
        (out, start.elapsed().as_secs_f64())
    };
    let paths = |samples| Some(BounceLight { bounces: 2, samples, sky: Vec3::ZERO });
    let texels = |out: &BakeOutput| -> Vec<Vec3> {
        let page = &out.pages[0];
        (0..page.height).flat_map(|y| (0..page.width).map(move |x| (x, y))).filter(|&(x, y)| matches!(page.state(x, y), TEXEL_SAMPLED | TEXEL_CONSERVATIVE)).map(|(x, y)| page.get(x, y)).collect()
    };
    let mean = |t: &[Vec3]| t.iter().map(|v| v.element_sum() / 3.0).sum::<f32>() / t.len() as f32;

    let reference_paths = std::env::args().nth(1).map(|a| a.parse().expect("REFERENCE_PATHS: a number")).unwrap_or(4096);
    let (reference, ref_seconds) = run(paths(reference_paths), false, go);
    let reference = texels(&reference);
    let (direct, direct_seconds) = run(None, false, go);
    println!("Cornell-style box, one 256-texel atlas page, {} texels, {} threads", reference.len(), rayon::current_num_threads());
    println!("reference: 2 bounces, {reference_paths} paths per point, {ref_seconds:.2} s, mean texel {:.4}", mean(&reference));
    println!("{:>12} {:>9} {:>11} {:>10} {:>19}", "paths/point", "seconds", "mean texel", "RMS error", "denoised: seconds");
    println!("{:>12} {:>9.3} {:>11.4} {:>10} {:>19}", "direct only", direct_seconds, mean(&texels(&direct)), "-", "-");
    let error = |t: &[Vec3]| {
        let (mut sum, mut n) = (0.0f64, 0usize);
        for (a, r) in t.iter().zip(&reference) {
            for c in 0..3 {
                if r[c] > 1e-4 {
                    sum += ((a[c] - r[c]) as f64 / r[c] as f64).powi(2);
                    n += 1;
                }
            }
        }
        100.0 * (sum / n as f64).sqrt()
    };
    for samples in [4, 16, 64, 256] {
        let (out, seconds) = run(paths(samples), false, go);
        let (filtered, filtered_seconds) = run(paths(samples), true, go);
        let t = texels(&out);
        println!(
            "{samples:>12} {seconds:>9.3} {:>11.4} {:>9.1}% {filtered_seconds:>9.3}, {:>5.1}% error",
            mean(&t),
            error(&t),
            error(&texels(&filtered))
        );
    }
}
