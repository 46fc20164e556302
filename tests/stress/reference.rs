//! Stress test 8: the fast path against the f64 reference renderer on every suite scene.
//!
//! Bounds, from the f32 unit roundoff u = 2⁻²⁴ ≈ 6e-8:
//! - max |error| ≤ 16·(ns + 1)·u·max(L, 1), with ns = 32 the largest Phong exponent of the suite and
//!   L the largest radiance: a pixel is ~16 chained f32 roundings deep (hit point, normal, light
//!   direction, dot products, one product per term), each a relative error ≤ u, and `(n·h)^ns`
//!   multiplies the relative error of `n·h` by ns. ≈ 3.2e-5 for L ≤ 1.
//! - RMSE ≤ 16·u·max(L, 1) ≈ 1e-6: the same chain without the exponent, which only the few highlight
//!   pixels carry.
//! - 0 pixels whose first hit differs (instance, triangle): both tests are watertight and share the
//!   tie rule, so a difference needs a ray within ~1e-7 (relative) of an edge or silhouette; at
//!   ~1e-2 rad per pixel that is expected ~1e-5 times per edge pixel, i.e. never on these scenes.
//!   (A scene change that makes this fire is worth a look, not a looser bound.)

use crate::common::*;
use raylit_systems::*;

#[test]
fn fast_path_matches_the_f64_reference() {
    println!("stress_reference (8): fast path vs f64 reference");
    println!("  {:<20} {:>10} {:>10} {:>9} {:>12} {:>9}", "scene", "RMSE", "max", "hit diff", "max(same)", ">1e-4");
    let mut failures = Vec::new();
    for mut s in suite() {
        let (fast, cache) = s.render_keep();
        let reference = render_reference(&mut s.world, &s.settings, &ReferenceOptions::default()).unwrap();
        let n = fast.film.pixels.len();
        let (w, h) = (fast.film.width as i64, fast.film.height as i64);
        let entity = |i: usize| {
            let hit = fast.first_hits[i];
            hit.is_hit().then(|| (cache.scene.instances[hit.instance as usize].entity, hit.triangle))
        };
        let agrees = |i: usize| entity(i) == reference.first_hits[i].entity.map(|e| (e, reference.first_hits[i].triangle));
        let mut sq = 0.0;
        let mut max = 0f64;
        let mut max_same = 0f64;
        let mut big = 0;
        let mut hit_diff = 0;
        for i in 0..n {
            let e = (fast.film.pixels[i].as_dvec3() - reference.film.pixels[i]).abs();
            sq += e.length_squared();
            max = max.max(e.max_element());
            if !agrees(i) {
                hit_diff += 1;
                continue;
            }
            // Pixels whose 3×3 neighbourhood all agree are away from silhouettes and edges.
            let (x, y) = ((i as i64) % w, (i as i64) / w);
            let interior = (-1..=1).all(|dy| (-1..=1).all(|dx| {
                let (a, b) = (x + dx, y + dy);
                a < 0 || b < 0 || a >= w || b >= h || agrees((b * w + a) as usize)
            }));
            if interior {
                max_same = max_same.max(e.max_element());
                big += (e.max_element() > 1e-4) as usize;
            }
        }
        let rmse = (sq / (3 * n) as f64).sqrt();
        println!("  {:<20} {rmse:>10.3e} {max:>10.3e} {hit_diff:>9} {max_same:>12.3e} {big:>9}", s.name);
        let peak = reference.film.pixels.iter().map(|p| p.max_element()).fold(1.0f64, f64::max);
        let u = f32::EPSILON as f64 / 2.0;
        let (max_bound, rmse_bound) = (16.0 * 33.0 * u * peak, 16.0 * u * peak);
        if max > max_bound || rmse > rmse_bound || hit_diff > 0 {
            failures.push(format!("{}: max {max:e} (bound {max_bound:e}), RMSE {rmse:e} (bound {rmse_bound:e}), {hit_diff} hits differ", s.name));
        }
    }
    println!("  criterion: max ≤ 16·33·u·max(L,1), RMSE ≤ 16·u·max(L,1), 0 hits differ");
    assert!(failures.is_empty(), "{failures:?}");
}
