//! `assets/cornell/cornell_box.gltf` is the Cornell-style box of `examples/bounce_light.rs`: the same
//! triangles (to rounding), reflectances and light after import, and the same direct-light bake as the scene built
//! in code (the file is what `benches/cycles/` bakes with raylit and with Blender Cycles).

use std::sync::Arc;

use raylit::bake::*;
use raylit_systems::glam::{Vec2, Vec3};
use raylit_systems::*;

use super::{go, lightmap, settings};

/// The example's quad: corners `o`, `o + a`, `o + a + b`, `o + b`, front toward `a × b`.
fn quad(name: &str, o: Vec3, a: Vec3, b: Vec3) -> MeshData {
    MeshData { name: name.into(), positions: vec![o, o + a, o + a + b, o + b], indices: vec![0, 1, 2, 0, 2, 3], ..Default::default() }
}

/// The example's block `[lo, hi]`, faces outward.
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

/// The example's meshes with their albedos.
fn example() -> Vec<(MeshData, Vec3)> {
    let (white, red, green) = (Vec3::splat(0.75), Vec3::new(0.63, 0.065, 0.05), Vec3::new(0.14, 0.45, 0.09));
    vec![
        (quad("floor", Vec3::new(-1.0, 0.0, -1.0), Vec3::Z * 2.0, Vec3::X * 2.0), white),
        (quad("ceiling", Vec3::new(-1.0, 2.0, -1.0), Vec3::X * 2.0, Vec3::Z * 2.0), white),
        (quad("back", Vec3::new(-1.0, 0.0, -1.0), Vec3::X * 2.0, Vec3::Y * 2.0), white),
        (quad("left", Vec3::new(-1.0, 0.0, -1.0), Vec3::Y * 2.0, Vec3::Z * 2.0), red),
        (quad("right", Vec3::new(1.0, 0.0, -1.0), Vec3::Z * 2.0, Vec3::Y * 2.0), green),
        (block(Vec3::new(-0.6, 0.0, -0.5), Vec3::new(0.0, 1.2, 0.1)), white),
    ]
}

#[test]
fn the_cornell_asset_is_the_bounce_light_examples_box_and_bakes_alike() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/cornell/cornell_box.gltf");
    let scene = raylit::scene::load_scene(Some(&path), &Default::default()).unwrap();
    let file = scene.world;

    // The light: one 4 cd white point light at (0, 1.9, 0) (the node has no parent).
    let lights: Vec<(Vec3, PointLight)> = file.query::<(&Transform, &PointLight)>().iter().map(|(t, l)| (t.translation, *l)).collect();
    assert_eq!(lights.len(), 1, "{lights:?}");
    assert_eq!(lights[0].0, Vec3::new(0.0, 1.9, 0.0));
    assert_eq!((lights[0].1.color, lights[0].1.intensity, lights[0].1.range), (Vec3::ONE, 4.0, None));

    // The same triangles in the same order, and diffuse reflectance = the albedo, no specular.
    let mut code = hecs::World::new();
    let mut pairs = Vec::new();
    for (mut mesh, albedo) in example() {
        let (imported, material) = {
            let mut q = file.query::<(&Mesh, &Material)>();
            let (m, mat) = q.iter().find(|(m, _)| m.0.name == mesh.name).unwrap_or_else(|| panic!("no mesh {}", mesh.name));
            (m.0.clone(), mat.clone())
        };
        // Within rounding: the example sums in f32 (-0.5 + 0.6 = 0.100000024), the file stores 0.1.
        assert_eq!(imported.positions.len(), mesh.positions.len(), "{}", mesh.name);
        for (a, b) in imported.positions.iter().zip(&mesh.positions) {
            assert!((*a - *b).abs().max_element() < 1e-6, "{}: {a} in the file, {b} in code", mesh.name);
        }
        assert_eq!(imported.indices, mesh.indices, "{}", mesh.name);
        // (KHR_materials_specular 0: without it the dielectric layer would give 0.96 × base + 0.04.)
        assert!((material.diffuse - albedo).abs().max_element() < 1e-6, "{}: diffuse {} for albedo {albedo}", mesh.name, material.diffuse);
        assert_eq!(material.specular, Vec3::ZERO, "{}", mesh.name);
        assert!(imported.uv1.iter().all(|t| t.cmpge(Vec2::ZERO).all() && t.cmple(Vec2::ONE).all()), "{}", mesh.name);
        mesh.uv1 = imported.uv1.clone();
        let name = mesh.name.clone();
        let e = code.spawn((Transform::IDENTITY, Mesh(Arc::new(mesh)), Material::phong(albedo, Vec3::ZERO, 1.0)));
        pairs.push((name, e));
    }
    code.spawn((Transform::from_translation(Vec3::new(0.0, 1.9, 0.0)), PointLight { color: Vec3::ONE, intensity: 4.0, range: None }));

    // Direct light over TEXCOORD_1: the file's bake is the code scene's, texel for texel.
    let s = settings(16);
    let (from_file, from_code) = (bake(&file, &s, &mut go).unwrap(), bake(&code, &s, &mut go).unwrap());
    for (name, e) in pairs {
        let entry = from_file.entities.iter().find(|x| matches!(&x.result, Baked::Lightmap(_)) && x.mesh_name == name).unwrap_or_else(|| panic!("{name} baked"));
        let Baked::Lightmap(a) = &entry.result else { unreachable!() };
        let b = lightmap(&from_code, e);
        assert_eq!((a.width, a.height), (b.width, b.height));
        for (i, (x, y)) in a.texels.iter().zip(&b.texels).enumerate() {
            assert!((*x - *y).abs().max_element() <= 1e-5 * y.max_element().max(1.0), "{name} texel {i}: {x} from the file, {y} from code");
        }
    }
}
