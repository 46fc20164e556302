//! Duplicate vertices merged at import (`src/import/weld.rs`): triangle soups built here, counted
//! against the grid they are cut from, and rendered with the merge and without it
//! (`LoadOptions::keep_duplicate_vertices`), which must give the same film bit for bit.

use raylit::import::{load_gltf_slice, LoadOptions, LoadedScene};
use raylit::{BvhCache, RenderSettings};
use raylit_systems::glam::{Vec2, Vec3};
use raylit_systems::{Mesh, MeshData};

use crate::glb::glb;

/// One corner of a soup triangle as the file stores it.
#[derive(Clone, Copy)]
struct Corner {
    p: Vec3,
    n: Vec3,
    uv: Vec2,
}

/// Quads of an `n × n` grid over [-1, 1]² at z = -3 + height, two triangles each, facing +Z
/// (toward the camera at the origin).
fn grid_corners(n: usize, height: impl Fn(f32, f32) -> f32) -> Vec<[Vec3; 3]> {
    let at = |i: usize, j: usize| {
        let (x, y) = (-1.0 + 2.0 * i as f32 / n as f32, -1.0 + 2.0 * j as f32 / n as f32);
        Vec3::new(x, y, -3.0 + height(x, y))
    };
    let mut tris = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let [a, b, c, d] = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)];
            tris.push([a, b, c]);
            tris.push([a, c, d]);
        }
    }
    tris
}

fn bump(x: f32, y: f32) -> f32 {
    0.3 * (2.0 * x).sin() * (3.0 * y).cos()
}

/// A GLB of one primitive with POSITION, NORMAL and TEXCOORD_0 per corner (no indices, or `indices`),
/// a point light, and no camera (raylit frames the scene).
fn soup_glb(corners: &[Corner], indices: Option<&[u32]>) -> Vec<u8> {
    let mut bin = Vec::new();
    let mut push = |values: &mut dyn Iterator<Item = f32>| {
        let start = bin.len();
        for v in values {
            bin.extend_from_slice(&v.to_le_bytes());
        }
        (start, bin.len() - start)
    };
    let (p0, pl) = push(&mut corners.iter().flat_map(|c| c.p.to_array()));
    let (n0, nl) = push(&mut corners.iter().flat_map(|c| c.n.to_array()));
    let (u0, ul) = push(&mut corners.iter().flat_map(|c| c.uv.to_array()));
    let (lo, hi) = corners.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), c| (lo.min(c.p), hi.max(c.p)));
    let count = corners.len();
    let mut views = format!(
        r#"{{"buffer":0,"byteOffset":{p0},"byteLength":{pl}}},{{"buffer":0,"byteOffset":{n0},"byteLength":{nl}}},{{"buffer":0,"byteOffset":{u0},"byteLength":{ul}}}"#
    );
    let mut accessors = format!(
        r#"{{"bufferView":0,"componentType":5126,"count":{count},"type":"VEC3","min":[{},{},{}],"max":[{},{},{}]}},
        {{"bufferView":1,"componentType":5126,"count":{count},"type":"VEC3"}},
        {{"bufferView":2,"componentType":5126,"count":{count},"type":"VEC2"}}"#,
        lo.x, lo.y, lo.z, hi.x, hi.y, hi.z
    );
    let mut index_attribute = String::new();
    if let Some(indices) = indices {
        let start = bin.len();
        for i in indices {
            bin.extend_from_slice(&i.to_le_bytes());
        }
        views.push_str(&format!(r#",{{"buffer":0,"byteOffset":{start},"byteLength":{}}}"#, bin.len() - start));
        accessors.push_str(&format!(r#",{{"bufferView":3,"componentType":5125,"count":{},"type":"SCALAR"}}"#, indices.len()));
        index_attribute = r#","indices":3"#.to_string();
    }
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"extensionsUsed":["KHR_lights_punctual"],
        "extensions":{{"KHR_lights_punctual":{{"lights":[{{"type":"point","intensity":30}}]}}}},
        "scene":0,"scenes":[{{"nodes":[0,1]}}],
        "nodes":[{{"mesh":0}},{{"translation":[0.6,0.8,0.5],"extensions":{{"KHR_lights_punctual":{{"light":0}}}}}}],
        "materials":[{{"pbrMetallicRoughness":{{"baseColorFactor":[0.8,0.7,0.6,1],"roughnessFactor":0.4}}}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"NORMAL":1,"TEXCOORD_0":2}},"material":0{index_attribute}}}]}}],
        "buffers":[{{"byteLength":{}}}],"bufferViews":[{views}],"accessors":[{accessors}]}}"#,
        bin.len()
    );
    glb(&json, &bin)
}

fn load(bytes: &[u8], keep: bool) -> LoadedScene {
    let options = LoadOptions { keep_duplicate_vertices: keep, ..Default::default() };
    load_gltf_slice(bytes, None, "soup.glb", &options).unwrap_or_else(|e| panic!("{e}"))
}

fn only_mesh(scene: &LoadedScene) -> MeshData {
    let mut meshes = scene.world.query::<&Mesh>();
    let all: Vec<MeshData> = meshes.iter().map(|m| (*m.0).clone()).collect();
    assert_eq!(all.len(), 1);
    all.into_iter().next().unwrap()
}

/// The film of `bytes` loaded with and without the merge: they must be equal bit for bit.
fn assert_same_render(bytes: &[u8]) {
    let settings = RenderSettings { width: 96, height: 72, ..Default::default() };
    let film = |keep| {
        let mut scene = load(bytes, keep);
        raylit::render_frame(&mut scene.world, &mut BvhCache::default(), &settings).unwrap().film
    };
    let (merged, kept) = (film(false), film(true));
    let bits = |f: &raylit::Film| f.pixels.iter().flat_map(|p| p.to_array().map(f32::to_bits)).collect::<Vec<_>>();
    assert!(merged.pixels.iter().any(|p| p.max_element() > 0.05), "the grid is lit and in view");
    assert_eq!(bits(&merged), bits(&kept), "merging duplicate vertices changed the render");
}

fn flat_soup(n: usize) -> Vec<Corner> {
    grid_corners(n, bump)
        .into_iter()
        .flat_map(|[a, b, c]| {
            let normal = (b - a).cross(c - a).normalize();
            [a, b, c].map(|p| Corner { p, n: normal, uv: Vec2::new(p.x, p.y) })
        })
        .collect()
}

fn smooth_soup(n: usize) -> Vec<Corner> {
    let normal = |p: Vec3| Vec3::new(-0.6 * (2.0 * p.x).cos() * (3.0 * p.y).cos(), 0.9 * (2.0 * p.x).sin() * (3.0 * p.y).sin(), 1.0).normalize();
    grid_corners(n, bump).into_iter().flat_map(|t| t.map(|p| Corner { p, n: normal(p), uv: Vec2::new(p.x, p.y) })).collect()
}

#[test]
fn a_flat_shaded_soup_keeps_one_vertex_per_grid_point_and_one_normal_per_triangle() {
    let n = 12;
    let bytes = soup_glb(&flat_soup(n), None);
    let scene = load(&bytes, false);
    let mesh = only_mesh(&scene);
    let triangles = 2 * n * n;
    assert_eq!(mesh.triangle_count(), triangles);
    assert_eq!(mesh.positions.len(), (n + 1) * (n + 1), "one vertex per grid point");
    assert_eq!(scene.report.welded_vertices, 3 * triangles - (n + 1) * (n + 1));
    assert!(mesh.normals.is_empty());
    assert_eq!(mesh.face_normals.len(), triangles);
    assert_eq!(mesh.uv0.len(), mesh.positions.len());
    mesh.validate().unwrap();
    // The same triangles, corner for corner, as the file's.
    let kept = only_mesh(&load(&bytes, true));
    assert_eq!(kept.positions.len(), 3 * triangles);
    assert!(kept.face_normals.is_empty() && kept.normals.len() == 3 * triangles);
    for t in 0..triangles {
        let merged = mesh.triangle(t).map(|i| (mesh.positions[i as usize], mesh.uv0[i as usize]));
        let file = kept.triangle(t).map(|i| (kept.positions[i as usize], kept.uv0[i as usize]));
        assert_eq!(merged, file, "triangle {t}");
        assert_eq!(mesh.corner_normals(t), kept.corner_normals(t), "triangle {t}");
    }
    assert!(mesh.heap_bytes() * 2 < kept.heap_bytes(), "{} vs {} bytes", mesh.heap_bytes(), kept.heap_bytes());
    assert_same_render(&bytes);
}

#[test]
fn a_smooth_soup_keeps_its_vertex_normals_on_the_merged_vertices() {
    let n = 10;
    let bytes = soup_glb(&smooth_soup(n), None);
    let mesh = only_mesh(&load(&bytes, false));
    assert_eq!(mesh.positions.len(), (n + 1) * (n + 1));
    assert_eq!(mesh.normals.len(), mesh.positions.len());
    assert!(mesh.face_normals.is_empty());
    assert_same_render(&bytes);
}

#[test]
fn vertices_that_differ_in_any_stored_bit_stay_apart() {
    let n = 6;
    let mut corners = smooth_soup(n);
    // A UV seam down the middle: the right half's copies of the middle column get other UVs.
    let mut seam = 0;
    for tri in corners.chunks_exact_mut(3) {
        if tri.iter().any(|c| c.p.x > 0.01) {
            for c in tri.iter_mut().filter(|c| c.p.x.abs() < 1e-6) {
                c.uv.x += 1.0;
                seam += 1;
            }
        }
    }
    assert!(seam > 0);
    // 0.0 and -0.0 are equal values with different bits: the copies stay apart.
    let corner = corners.iter().position(|c| c.p.x.abs() < 1e-6 && c.p.y == 0.0 && c.uv.x < 0.5).unwrap();
    assert_eq!(corners[corner].p.x.to_bits(), 0.0f32.to_bits());
    corners[corner].p.x = -0.0;
    let mesh = only_mesh(&load(&soup_glb(&corners, None), false));
    // The seam's column (n + 1 points) twice, and one extra vertex for the -0.0 corner.
    assert_eq!(mesh.positions.len(), (n + 1) * (n + 1) + (n + 1) + 1);
}

#[test]
fn an_indexed_mesh_with_repeated_vertices_is_remapped_through_its_indices() {
    let corners = flat_soup(4);
    // The corners stored back to front, and an index list that puts them in order again.
    let len = corners.len() as u32;
    let reversed: Vec<Corner> = corners.iter().rev().copied().collect();
    let indices: Vec<u32> = (0..len).map(|k| len - 1 - k).collect();
    let bytes = soup_glb(&reversed, Some(&indices));
    let mesh = only_mesh(&load(&bytes, false));
    assert_eq!(mesh.positions.len(), 25);
    let kept = only_mesh(&load(&bytes, true));
    for t in 0..mesh.triangle_count() {
        assert_eq!(mesh.triangle(t).map(|i| mesh.positions[i as usize]), kept.triangle(t).map(|i| kept.positions[i as usize]));
    }
    assert_same_render(&bytes);
}

#[test]
fn keeping_duplicate_vertices_keeps_the_files_vertices() {
    let n = 3;
    let scene = load(&soup_glb(&flat_soup(n), None), true);
    assert_eq!(scene.report.welded_vertices, 0);
    let mesh = only_mesh(&scene);
    assert_eq!(mesh.positions.len(), 3 * 2 * n * n);
    assert_eq!(mesh.normals.len(), mesh.positions.len());
}

#[test]
fn an_indexed_mesh_that_shares_its_vertices_keeps_its_layout() {
    // An indexed flat grid: every normal is +Z (so each triangle's corners agree), but the
    // triangles outnumber the vertices, so face normals would take more memory, and the indices
    // use each vertex about six times, so there is nothing to merge.
    let n = 8;
    let at = |i: usize, j: usize| Vec3::new(-1.0 + 2.0 * i as f32 / n as f32, -1.0 + 2.0 * j as f32 / n as f32, -3.0);
    let corners: Vec<Corner> =
        (0..=n).flat_map(|j| (0..=n).map(move |i| (i, j))).map(|(i, j)| Corner { p: at(i, j), n: Vec3::Z, uv: Vec2::new(i as f32, j as f32) }).collect();
    let v = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    let indices: Vec<u32> =
        (0..n).flat_map(|j| (0..n).flat_map(move |i| [v(i, j), v(i + 1, j), v(i + 1, j + 1), v(i, j), v(i + 1, j + 1), v(i, j + 1)])).collect();
    let bytes = soup_glb(&corners, Some(&indices));
    let scene = load(&bytes, false);
    let mesh = only_mesh(&scene);
    assert_eq!(scene.report.welded_vertices, 0);
    assert_eq!(mesh.positions.len(), (n + 1) * (n + 1));
    assert_eq!(mesh.normals.len(), mesh.positions.len(), "vertex normals kept");
    assert!(mesh.face_normals.is_empty());
    assert_same_render(&bytes);
}
