//! Environment maps against closed forms: a constant map lights a plane as the same sky colour does,
//! a map bright over one half of the sphere lights a wall facing that half fully and the opposite
//! wall not at all (which also pins the map's orientation), and a map read from a Radiance `.hdr`
//! file; bad files are errors naming the file.

use std::sync::Arc;

use raylit::bake::*;
use raylit_systems::glam::Vec3;
use raylit_systems::*;

use super::common::lightmapped::*;
use super::{go, lightmap, scratch_dir, settings};

fn sky_bake(world: &hecs::World, entity: hecs::Entity, environment: Option<Environment>, sky: Vec3) -> Lightmap {
    let s = BakeSettings {
        bounce: Some(BounceLight { bounces: 1, samples: 256, sky }),
        environment: environment.map(Arc::new),
        entities: Some(vec![entity]),
        ..settings(4)
    };
    let out = bake(world, &s, &mut go).unwrap();
    assert_eq!(out.environment.is_some(), s.environment.is_some());
    lightmap(&out, entity).clone()
}

/// A map whose texels looking toward +X (`d.x > 0` at the texel centre) hold `c`, the rest 0.
fn half_bright(c: Vec3) -> Environment {
    let probe = Environment::constant(Vec3::ZERO);
    let (w, h) = (128, 64);
    let empty = Environment { width: w, height: h, texels: vec![Vec3::ZERO; (w * h) as usize], ..probe };
    let texels = (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).map(|(x, y)| if empty.direction(x, y).x > 0.0 { c } else { Vec3::ZERO }).collect();
    Environment::new(w, h, texels).unwrap()
}

/// A vertical quad at x = 0 facing `+X` (`toward = 1`) or `−X` (`toward = −1`), with lightmap UVs
/// (the floor's, mirrored in z for `−X`).
fn wall(toward: f32) -> MeshData {
    let mut m = floor(1.0);
    // The floor's (x, 0, z) becomes (0, x + 1, z) rotated to face ±X.
    for p in &mut m.positions {
        *p = Vec3::new(0.0, p.x + 1.0, p.z * toward);
    }
    // The map takes the floor's front (+Y) to −X for either sign: flipping the winding turns it.
    for t in m.indices.chunks_exact_mut(3) {
        t.swap(1, 2);
    }
    m
}

#[test]
fn a_constant_map_lights_a_plane_as_the_sky_colour_does() {
    let mut world = hecs::World::new();
    let plane = spawn_mesh(&mut world, floor(1.0), grey(0.8));
    let c = Vec3::new(0.2, 0.5, 1.5);
    let by_colour = sky_bake(&world, plane, None, c);
    let by_map = sky_bake(&world, plane, Some(Environment::new(8, 4, vec![c; 32]).unwrap()), Vec3::ZERO);
    for (a, b) in by_colour.texels.iter().zip(&by_map.texels) {
        assert!((*a - c).abs().max_element() < 1e-5 && (*b - c).abs().max_element() < 1e-5, "{a} and {b} against {c}");
    }
}

#[test]
fn a_map_bright_toward_plus_x_lights_the_wall_facing_it_and_not_the_other() {
    let c = Vec3::new(1.0, 0.5, 0.25);
    for (toward, want) in [(1.0, c), (-1.0, Vec3::ZERO)] {
        let mut world = hecs::World::new();
        let w = spawn_mesh(&mut world, wall(toward), grey(0.8));
        let map = sky_bake(&world, w, Some(half_bright(c)), Vec3::ZERO);
        for t in &map.texels {
            // The map's values blend across its one-texel boundary (bilinear); directions near the
            // wall's own plane carry little light (cos θ), so the blend costs well under 1 %.
            assert!((*t - want).abs().max_element() < 0.01 * c.max_element(), "wall facing {toward}: {t} against {want}");
        }
    }
    // The floor sees half of that hemisphere: c/2 up to the bounce's Monte Carlo noise.
    let mut world = hecs::World::new();
    let f = spawn_mesh(&mut world, floor(1.0), grey(0.8));
    let map = sky_bake(&world, f, Some(half_bright(c)), Vec3::ZERO);
    for t in &map.texels {
        assert!((*t - c * 0.5).abs().max_element() < 0.03 * c.max_element(), "floor: {t} against {}", c * 0.5);
    }
}

#[test]
fn a_radiance_hdr_file_is_read_and_bad_files_are_named() {
    let d = scratch_dir("environment");
    std::fs::create_dir_all(&*d).unwrap();
    let path = d.join("sky.hdr");
    let (w, h) = (16u32, 8u32);
    let pixels: Vec<image::Rgb<f32>> = (0..w * h).map(|i| image::Rgb([i as f32 * 0.5, 2.0, 0.25])).collect();
    let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    image::codecs::hdr::HdrEncoder::new(file).encode(&pixels, w as usize, h as usize).unwrap();
    let env = Environment::load(&path).unwrap();
    assert_eq!((env.width, env.height, env.name.as_str()), (w, h, "sky.hdr"));
    for (t, p) in env.texels.iter().zip(&pixels) {
        // Radiance RGBE keeps 8 bits of mantissa per channel.
        assert!((*t - Vec3::from_array(p.0)).abs().max_element() <= 0.01 * p.0[0].max(2.0), "{t} against {:?}", p.0);
    }
    let broken = d.join("broken.hdr");
    std::fs::write(&broken, b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 99999 +X 99999\n").unwrap();
    for bad in [broken, d.join("missing.exr")] {
        let e = Environment::load(&bad).unwrap_err().to_string();
        assert!(e.contains(&*bad.to_string_lossy()), "{e}");
    }
}
