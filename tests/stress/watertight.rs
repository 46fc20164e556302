//! Stress test 1: watertightness of the fast path (BVH traversal + triangle test) on closed meshes.
//!
//! Rays are aimed exactly at mesh vertices, exactly at points on shared edges and at random surface
//! points of a subdivided sphere and a grid-tessellated cube whose vertices sit at a translation
//! T ∈ {0, 1e3, 1e4, 1e5} (baked into the vertices, identity instance transform, render origin 0: the
//! worst case, which camera-relative rendering normally avoids). Vertices and ray origins are snapped
//! to a dyadic grid coarse enough that `target − origin` is exact in f32, so each line passes exactly
//! through its vertex or edge point (checked in f64 per ray; rays that would not be exact are
//! counted and replaced). Every line then runs on through the mesh's interior, so a closed mesh
//! must be hit, at or before the aimed point (`t ≤ 1 + 1e-3`; `t = 1` is the aimed point).
//! A leak is a miss, or a first hit beyond that (the ray slipped through). Random surface points are
//! not exact at large T (f32 rounding puts them up to an ulp of T off the surface), so for them only
//! a miss or a hit on the far side (t > 1.5, see `run`) is a leak.
//! Rays from random interior points in random directions must hit too.
//!
//! Pass criterion: 0 leaks in every configuration (≥ 1e6 aimed rays and 2.5e5 interior rays each).

use crate::common::*;
use rayon::prelude::*;
use raylit_systems::accel::bvh::SceneBvh;
use raylit_systems::stats::TraversalCounts;
use raylit_systems::glam::Vec3;
use raylit_systems::accel::ray::Ray;
use raylit_systems::MeshData;

const VERTEX_RAYS: usize = 400_000;
const EDGE_RAYS: usize = 400_000;
const SURFACE_RAYS: usize = 250_000;
const INSIDE_RAYS: usize = 250_000;

#[derive(Default, Clone, Copy)]
struct Tally {
    rays: u64,
    leaks: u64,
    replaced: u64,
}

impl std::ops::Add for Tally {
    type Output = Tally;
    fn add(self, o: Tally) -> Tally {
        Tally { rays: self.rays + o.rays, leaks: self.leaks + o.leaks, replaced: self.replaced + o.replaced }
    }
}

fn ulp(x: f32) -> f32 {
    x.next_up() - x
}

/// Whether `a − b` is exact in f32 (so `b + 1·(a − b)` passes exactly through `a`).
fn exact_difference(a: Vec3, b: Vec3) -> bool {
    let d = a - b;
    (0..3).all(|i| a[i] as f64 - b[i] as f64 == d[i] as f64)
}

fn is_exact_f32(x: f64) -> bool {
    x as f32 as f64 == x
}

struct Target {
    mesh: MeshData,
    edges: Vec<(u32, u32)>,
    centre: Vec3,
    grid: f32,
}

fn prepare(mut mesh: MeshData, t: Vec3) -> Target {
    // Grid: midpoints of vertices must be representable at the translation.
    let grid = (2.0 * ulp(t.abs().max_element() + 3.0)).max(1.0 / 2048.0);
    for p in &mut mesh.positions {
        *p = snap(*p, grid) + t;
    }
    let mut edges: Vec<(u32, u32)> = mesh.indices.chunks(3).flat_map(|c| [(c[0], c[1]), (c[1], c[2]), (c[2], c[0])]).map(|(a, b)| (a.min(b), a.max(b))).collect();
    edges.sort_unstable();
    edges.dedup();
    Target { mesh, edges, centre: t, grid }
}

/// Traces one aimed ray: from `origin` through `target` (at t = 1). Returns whether it leaked: a
/// miss, or a first hit beyond `t_late`.
fn aimed_leaks(scene: &SceneBvh, origin: Vec3, target: Vec3, t_late: f32) -> bool {
    let ray = Ray::new(origin, target - origin, 0.0, f32::INFINITY);
    let hit = scene.intersect(&ray, &mut TraversalCounts::default());
    !hit.is_hit() || hit.t > t_late
}

fn origin_for(rng: &mut Rng, tg: &Target, target: Vec3) -> Vec3 {
    // Toward a point deep inside (within 0.3 of the centre), from 0.25..2 outside the target.
    let inner = tg.centre + rng.in_ball(0.3);
    let u = (target - inner).normalize();
    snap(target + u * (0.25 + 1.75 * rng.f32()), tg.grid)
}

fn run(scene: &SceneBvh, tg: &Target, kind: &str, n: usize, seed: u64) -> Tally {
    const CHUNK: usize = 4096;
    (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut rng = Rng(seed ^ (c as u64).wrapping_mul(0x2545_f491_4f6c_dd1d));
            let mut t = Tally::default();
            let m = &tg.mesh;
            for _ in 0..CHUNK.min(n - c * CHUNK) {
                let leaked = match kind {
                    "inside" => {
                        let o = snap(tg.centre + rng.in_ball(0.5), tg.grid);
                        let ray = Ray::new(o, rng.unit(), 0.0, f32::INFINITY);
                        !scene.intersect(&ray, &mut TraversalCounts::default()).is_hit()
                    }
                    _ => {
                        let target = match kind {
                            "vertex" => m.positions[rng.below(m.positions.len())],
                            "edge" => {
                                let (a, b) = tg.edges[rng.below(tg.edges.len())];
                                let (a, b) = (m.positions[a as usize].as_dvec3(), m.positions[b as usize].as_dvec3());
                                let k = (1 + rng.below(7)) as f64;
                                let p = a + (b - a) * (k / 8.0);
                                if (0..3).all(|i| is_exact_f32(p[i])) {
                                    p.as_vec3()
                                } else {
                                    t.replaced += 1;
                                    ((a + b) * 0.5).as_vec3() // exact by the choice of grid
                                }
                            }
                            _ => {
                                let tri = m.triangle(rng.below(m.triangle_count())).map(|i| m.positions[i as usize]);
                                let (mut u, mut v) = (rng.f32(), rng.f32());
                                if u + v > 1.0 {
                                    (u, v) = (1.0 - u, 1.0 - v);
                                }
                                tri[0] + u * (tri[1] - tri[0]) + v * (tri[2] - tri[0])
                            }
                        };
                        let mut o = origin_for(&mut rng, tg, target);
                        while kind != "surface" && !exact_difference(target, o) {
                            t.replaced += 1;
                            o = origin_for(&mut rng, tg, target);
                        }
                        // Exact targets lie on the surface: the hit is at t ≤ 1 up to rounding. A
                        // random surface point is rounded to f32 (off the surface by up to an ulp
                        // of T, 0.008 at 1e5, i.e. t up to 1.03 for the nearest origins), so for
                        // it only a hit on the far side counts: the chord toward the inner point is
                        // ≥ 1.4 and origins are ≤ 2 away, so the far side is at t ≥ 1.7.
                        let t_late = if kind == "surface" { 1.5 } else { 1.0 + 1e-3 };
                        aimed_leaks(scene, o, target, t_late)
                    }
                };
                t.rays += 1;
                t.leaks += leaked as u64;
            }
            t
        })
        .reduce(Tally::default, |a, b| a + b)
}

#[test]
fn closed_meshes_do_not_leak_at_vertices_edges_or_anywhere() {
    let mut total_leaks = 0;
    println!("stress_watertight: leaks per configuration (criterion: 0 everywhere)");
    println!("{:>14} {:>8} {:>9} {:>12} {:>12} {:>12} {:>12} {:>10}", "mesh", "T", "grid", "vertex", "edge", "surface", "inside", "replaced");
    for (name, mesh) in [("icosphere(4)", icosphere(4, 0.0)), ("grid_cube(16)", grid_cube(16))] {
        for (i, t) in [0.0f32, 1e3, 1e4, 1e5].into_iter().enumerate() {
            let translation = Vec3::new(t, 0.5 * t, -0.25 * t);
            let tg = prepare(mesh.clone(), translation);
            let (_world, cache) = single_mesh_bvh(tg.mesh.clone());
            let seed = 0x5eed_0000 + i as u64;
            let v = run(&cache.scene, &tg, "vertex", VERTEX_RAYS, seed);
            let e = run(&cache.scene, &tg, "edge", EDGE_RAYS, seed + 100);
            let s = run(&cache.scene, &tg, "surface", SURFACE_RAYS, seed + 200);
            let inside = run(&cache.scene, &tg, "inside", INSIDE_RAYS, seed + 300);
            let aimed = v + e + s;
            assert!(aimed.rays >= 1_000_000);
            println!(
                "{name:>14} {t:>8.0e} {:>9.2e} {:>5}/{:<6} {:>5}/{:<6} {:>5}/{:<6} {:>5}/{:<6} {:>10}",
                tg.grid, v.leaks, v.rays, e.leaks, e.rays, s.leaks, s.rays, inside.leaks, inside.rays, v.replaced + e.replaced
            );
            total_leaks += aimed.leaks + inside.leaks;
        }
    }
    assert_eq!(total_leaks, 0, "rays leaked through closed meshes");
}
