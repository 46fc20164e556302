//! Texture filtering: a 1 spp frame of a checkered floor that runs to the horizon does not alias
//! (mip-mapped lookups sized by ray cones), measured against a supersampled full-resolution render
//! and the closed form of the far field; the sampler's filters are honoured; both trace paths and
//! the f64 reference agree.
//!
//! The floor is 40 m × 80 m in front of a camera 1 m above it, unlit, white × a 32 × 32 texture of
//! 2 × 2-texel black and white checks repeated every metre: where a pixel covers many checks its
//! exact value is their mean, 0.5.

use std::sync::Arc;

use glam::{Vec2, Vec3, Vec4};
use hecs::World;
use raylit_systems::testing::scenes::spawn_camera;
use raylit_systems::testing::shapes::grid_plane;
use raylit_systems::*;

const W: u32 = 64;
const H: u32 = 48;

fn checker() -> Arc<Texture> {
    let n = 32u32;
    let texels = (0..n * n).map(|i| if ((i % n) / 2 + (i / n) / 2).is_multiple_of(2) { Vec4::ZERO } else { Vec4::ONE }).collect();
    Arc::new(Texture::new(n, n, texels))
}

fn floor_world(binding: TextureBinding) -> World {
    floor_seen_from(binding, Vec3::new(0.3, 1.0, 2.0), Vec3::new(0.0, 0.0, -10.0))
}

fn floor_seen_from(binding: TextureBinding, eye: Vec3, at: Vec3) -> World {
    let mut mesh = grid_plane(Vec2::new(40.0, 80.0), 1, 1);
    // One UV unit per metre.
    for (uv, p) in mesh.uv0.iter_mut().zip(&mesh.positions) {
        *uv = Vec2::new(p.x, p.z);
    }
    let mut material = Material::phong(Vec3::ONE, Vec3::ZERO, 1.0);
    material.unlit = true;
    material.base_color_texture = Some(binding);
    let mut world = World::new();
    world.spawn((Transform { translation: Vec3::new(0.0, 0.0, -38.0), ..Transform::IDENTITY }, Mesh(Arc::new(mesh)), material));
    spawn_camera(&mut world, eye, at, 45.0);
    world
}

/// The film (grey: the red channel) and which pixels saw the floor.
fn render(world: &mut World, settings: &RenderSettings) -> (Vec<f32>, Vec<bool>) {
    let out = render_frame(world, &mut BvhCache::default(), settings).unwrap();
    (out.film.pixels.iter().map(|p| p.x).collect(), out.first_hits.iter().map(|h| h.is_hit()).collect())
}

fn settings(spp: u32, filter: Option<Filter>) -> RenderSettings {
    RenderSettings { width: W, height: H, spp, texture_filter: filter, ..Default::default() }
}

fn rmse(a: &[f32], b: &[f32], mask: &[bool]) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for i in 0..a.len() {
        if mask[i] {
            sum += ((a[i] - b[i]) as f64).powi(2);
            n += 1;
        }
    }
    (sum / n as f64).sqrt()
}

#[test]
fn a_one_sample_checkered_floor_does_not_alias() {
    let mut world = floor_world(TextureBinding::new(checker()));
    // The converged image: 256 samples per pixel, every lookup at full resolution.
    let (truth, floor) = render(&mut world, &settings(256, Some(Filter::Bilinear)));
    let (mipped, _) = render(&mut world, &settings(1, None));
    let (raw, _) = render(&mut world, &settings(1, Some(Filter::Bilinear)));
    assert!(floor.iter().filter(|&&f| f).count() > (W * H / 3) as usize, "the floor fills the lower image");

    let (e_mip, e_raw) = (rmse(&mipped, &truth, &floor), rmse(&raw, &truth, &floor));
    eprintln!("RMSE against the converged image: mip-mapped {e_mip:.4}, full resolution {e_raw:.4}");
    assert!(e_mip < 0.3 * e_raw, "RMSE against the converged image: mip-mapped {e_mip:.4}, full resolution {e_raw:.4}");

    // The far field, where the converged value is the checks' mean: every mip-mapped pixel is close
    // to it, while full-resolution lookups land on single checks.
    let far: Vec<usize> = (0..truth.len()).filter(|&i| floor[i] && (truth[i] - 0.5).abs() < 0.02).collect();
    assert!(far.len() > 200, "{} far-field pixels", far.len());
    let worst = far.iter().map(|&i| (mipped[i] - 0.5).abs()).fold(0.0f32, f32::max);
    assert!(worst < 0.1, "a far-field pixel is {worst} from the mean");
    let aliased = far.iter().filter(|&&i| (raw[i] - 0.5).abs() > 0.25).count();
    assert!(aliased * 4 > far.len(), "full-resolution lookups alias: {aliased} of {} far pixels off by > 0.25", far.len());
}

#[test]
fn both_paths_and_the_reference_read_the_same_levels() {
    let mut world = floor_world(TextureBinding::new(checker()));
    for spp in [1, 4] {
        let mut films = Vec::new();
        for path in [TracePath::Single, TracePath::Packet] {
            films.push(render(&mut world, &RenderSettings { path, ..settings(spp, None) }).0);
        }
        assert_eq!(films[0], films[1], "single rays and packets disagree at {spp} spp");
        let reference = render_reference(&mut world, &settings(spp, None), &ReferenceOptions::default()).unwrap();
        let worst = films[0].iter().zip(&reference.film.pixels).map(|(a, b)| (*a as f64 - b.x).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-4, "{spp} spp: fast path and f64 reference differ by {worst}");
    }
}

#[test]
fn the_samplers_filters_are_honoured() {
    let full = |filter| render(&mut floor_world(TextureBinding::new(checker())), &settings(1, Some(filter))).0;
    // glTF's LINEAR and NEAREST minification filters read level 0 only: with the magnification
    // filter the same, the image is the full-resolution one, bit for bit.
    for f in [Filter::Nearest, Filter::Bilinear] {
        let mut b = TextureBinding::new(checker());
        (b.mag_filter, b.min_filter, b.mip_filter) = (f, f, None);
        assert_eq!(render(&mut floor_world(b), &settings(1, None)).0, full(f), "{f:?} without mip levels");
    }
    // NEAREST magnification: only texel values (0 or 1) where the floor is magnified; LINEAR blends.
    // Seen from 0.3 m straight down, a pixel covers a sixth of a texel.
    let near = |f: Filter| {
        let mut b = TextureBinding::new(checker());
        b.mag_filter = f;
        render(&mut floor_seen_from(b, Vec3::new(0.3, 0.3, 2.0), Vec3::new(0.3, 0.0, 1.99)), &settings(1, None)).0
    };
    let nearest = near(Filter::Nearest);
    assert!(!nearest.is_empty() && nearest.iter().all(|&v| v == 0.0 || v == 1.0), "{nearest:?}");
    assert!(near(Filter::Bilinear).iter().any(|&v| v > 0.05 && v < 0.95));
    // Nearest-level mip-mapping gives texel values of whole levels: of this checker, 0, 1 or 0.5.
    let mut b = TextureBinding::new(checker());
    (b.mag_filter, b.min_filter, b.mip_filter) = (Filter::Nearest, Filter::Nearest, Some(Filter::Nearest));
    let (film, floor) = render(&mut floor_world(b), &settings(1, None));
    assert!(film.iter().zip(&floor).filter(|(_, &f)| f).all(|(&v, _)| v == 0.0 || v == 1.0 || v == 0.5));
    assert!(film.iter().zip(&floor).any(|(&v, &f)| f && v == 0.5), "far pixels read a coarse level");
}
