//! `raylit pose` / `raylit::pose`: the posed scene written as a static GLB holds, for every mesh
//! instance, the world-space vertices that an independent f64 evaluation of the file gives (node
//! animation, morph targets and skins composed from the spec's formulas, in `clips::Reference`), and
//! rendering that GLB finds the hits that rendering the animated scene at the same time finds.

use std::path::{Path, PathBuf};

use raylit::animation::render_animated_frame;
use raylit::import::{load_animations, load_gltf, load_gltf_slice, LoadOptions};
use raylit::pose::{pose_world, posed_glb};
use raylit_systems::glam::{DMat4, DVec3, Quat, Vec3};
use raylit_systems::{BvhCache, Camera, RenderSettings, Transform};

use crate::clips::{RefChannel, Reference};

fn asset(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets").join(relative)
}

/// World-space positions and triangle indices of every triangle-list primitive of the file's scene
/// at `t`, evaluated in f64: morph targets blended by the node's weights, then skinned (Σ w·joint
/// world·inverse bind) or placed by the node's world matrix. Keyed by (node, primitive).
/// (node, primitive), world-space positions, triangle indices.
type Posed = ((usize, usize), Vec<DVec3>, Vec<u32>);

fn reference_posed(r: &Reference, channels: &[RefChannel], t: f64) -> Vec<Posed> {
    let get = |b: gltf::Buffer| Some(&r.buffers[b.index()].0[..]);
    let scene = r.doc.default_scene().or(r.doc.scenes().next()).unwrap();
    let mut stack: Vec<gltf::Node> = scene.nodes().collect();
    let mut out = Vec::new();
    while let Some(node) = stack.pop() {
        stack.extend(node.children());
        let Some(mesh) = node.mesh() else { continue };
        let has_morph = mesh.primitives().next().is_some_and(|p| p.morph_targets().len() > 0);
        let weights = if has_morph { r.weights(channels, node.index(), t) } else { Vec::new() };
        let skin = node.skin().map(|skin| {
            let sr = skin.reader(get);
            let joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
            let ibm: Vec<DMat4> = match sr.read_inverse_bind_matrices() {
                Some(it) => it.map(|m| DMat4::from_cols_array_2d(&m.map(|c| c.map(f64::from)))).collect(),
                None => vec![DMat4::IDENTITY; joints.len()],
            };
            joints.iter().zip(&ibm).map(|(&j, m)| r.world(channels, j, t) * *m).collect::<Vec<DMat4>>()
        });
        let world = r.world(channels, node.index(), t);
        for prim in mesh.primitives().filter(|p| p.mode() == gltf::mesh::Mode::Triangles) {
            let pr = prim.reader(get);
            let mut p: Vec<DVec3> = pr.read_positions().unwrap().map(|p| DVec3::from(p.map(f64::from))).collect();
            for (i, (dp, _, _)) in pr.read_morph_targets().enumerate() {
                if let Some(dp) = dp {
                    for (v, d) in p.iter_mut().zip(dp) {
                        *v += DVec3::from(d.map(f64::from)) * weights[i];
                    }
                }
            }
            let placed: Vec<DVec3> = match &skin {
                Some(mats) => {
                    let mut influences: Vec<Vec<(usize, f64)>> = vec![Vec::new(); p.len()];
                    for set in 0..2 {
                        let (Some(js), Some(ws)) = (pr.read_joints(set), pr.read_weights(set)) else { break };
                        for ((v, j), w) in js.into_u16().enumerate().zip(ws.into_f32()) {
                            for i in 0..4 {
                                influences[v].push((j[i] as usize, w[i] as f64));
                            }
                        }
                    }
                    p.iter()
                        .zip(&influences)
                        .map(|(x, inf)| {
                            let sum: f64 = inf.iter().map(|i| i.1).sum();
                            inf.iter().map(|&(j, w)| mats[j].transform_point3(*x) * (w / sum)).sum()
                        })
                        .collect()
                }
                None => p.iter().map(|x| world.transform_point3(*x)).collect(),
            };
            let indices: Vec<u32> = match pr.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..placed.len() as u32).collect(),
            };
            out.push(((node.index(), prim.index()), placed, indices));
        }
    }
    out
}

/// Times that probe a clip: before its first key, on keys, between keys, at and past the end.
fn probe_times(channels: &[RefChannel], duration: f64) -> Vec<f64> {
    let mut ts = vec![-0.5, 0.0, 0.37 * duration, duration, duration + 0.5];
    if let Some(c) = channels.iter().find(|c| c.times.len() > 2) {
        ts.push(c.times[1]);
        ts.push(c.times[c.times.len() - 2]);
        ts.push(0.5 * (c.times[1] + c.times[2]));
    }
    ts
}

fn check(relative: &str, clip: Option<&str>) -> usize {
    let path = asset(relative);
    let reference = Reference::new(relative);
    let mut compared = 0;
    let mut scene = load_gltf(&path, &LoadOptions::default()).unwrap();
    let set = load_animations(&mut scene).unwrap();
    let c = set.choose(clip).unwrap();
    let channels = c.map(|c| reference.channels(c)).unwrap_or_default();
    let duration = c.map_or(1.0, |c| set.clips[c].duration as f64);
    for t in probe_times(&channels, duration) {
        pose_world(&mut scene.world, &set, c, t as f32);
        let glb = posed_glb(&scene.world);
        let posed = gltf::Gltf::from_slice(&glb).unwrap_or_else(|e| panic!("{relative} t={t}: the GLB does not parse: {e}"));
        let blob = posed.blob.clone().unwrap();
        // The JSON chunk, for the nodes' extras (GLB header 12 bytes, chunk header 8).
        let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
        let json: serde_json::Value = serde_json::from_slice(&glb[20..20 + json_len]).unwrap();
        let expected = reference_posed(&reference, &channels, t);
        let extent = expected
            .iter()
            .flat_map(|e| e.1.iter())
            .fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let extent = (extent.1 - extent.0).max_element().max(1e-6);
        for node in posed.nodes().filter(|n| n.mesh().is_some()) {
            let extras = &json["nodes"][node.index()]["extras"];
            let key = (extras["source_node"].as_u64().unwrap() as usize, extras["source_primitive"].as_u64().unwrap() as usize);
            let Some((_, want, src_indices)) = expected.iter().find(|e| e.0 == key) else { continue };
            let prim = node.mesh().unwrap().primitives().next().unwrap();
            let reader = prim.reader(|_| Some(&blob[..]));
            let got: Vec<Vec3> = reader.read_positions().unwrap().map(Vec3::from).collect();
            let indices: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
            assert_eq!(indices.len(), src_indices.len(), "{relative} node {key:?}: the triangles are kept one for one");
            let worst = indices
                .iter()
                .zip(src_indices)
                .map(|(&g, &w)| (got[g as usize].as_dvec3() - want[w as usize]).length())
                .fold(0.0, f64::max);
            assert!(worst <= 1e-5 * extent, "{relative} {clip:?} t={t}: node {key:?}: error {worst} of extent {extent}");
            compared += 1;
        }
    }
    assert!(compared > 0, "{relative}: nothing compared");
    compared
}

#[test]
fn posed_vertices_agree_with_an_f64_evaluation_of_the_file() {
    let mut n = 0;
    for (file, clip) in [
        ("CesiumMan/CesiumMan.gltf", None),
        ("Fox/Fox.gltf", Some("Survey")),
        ("Fox/Fox.gltf", Some("Run")),
        ("RiggedSimple/RiggedSimple.glb", None),
        ("AnimatedMorphCube/AnimatedMorphCube.glb", None),
        ("InterpolationTest/InterpolationTest.glb", None),
        ("BoxAnimated/BoxAnimated.glb", None),
    ] {
        n += check(file, clip);
    }
    for i in 0..6 {
        n += check(&format!("AssetGenerator_Animation_Node/Animation_Node_{i:02}.gltf"), None);
    }
    for i in 0..7 {
        n += check(&format!("AssetGenerator_Animation_Skin/Animation_Skin_{i:02}.gltf"), None);
    }
    assert!(n > 100, "{n} primitive poses compared");
}

#[test]
fn rendering_the_posed_file_finds_the_hits_of_the_animated_scene() {
    let path = asset("CesiumMan/CesiumMan.gltf");
    let mut scene = load_gltf(&path, &LoadOptions::default()).unwrap();
    let set = load_animations(&mut scene).unwrap();
    let clip = set.choose(None).unwrap();
    let t = 0.6;
    pose_world(&mut scene.world, &set, clip, t);
    let glb = posed_glb(&scene.world);
    let mut posed = load_gltf_slice(&glb, None, "posed.glb", &LoadOptions::default()).unwrap();
    // The same camera in both worlds: in front of the figure, looking back at it.
    let camera = Transform { translation: Vec3::new(0.0, 0.9, 3.0), rotation: Quat::IDENTITY, scale: Vec3::ONE };
    let settings = |e| RenderSettings { width: 96, height: 96, camera: Some(e), ..Default::default() };
    let e1 = scene.world.spawn((camera, Camera::default()));
    let e2 = posed.world.spawn((camera, Camera::default()));
    let (a, _) = render_animated_frame(&mut scene.world, &set, clip, t, &mut BvhCache::default(), &settings(e1)).unwrap();
    let none = raylit::animation::AnimationSet::default();
    let (b, _) = render_animated_frame(&mut posed.world, &none, None, 0.0, &mut BvhCache::default(), &settings(e2)).unwrap();
    let hit = |h: &raylit_systems::accel::ray::Hit| h.instance != raylit_systems::accel::ray::Hit::NONE;
    let (mut both, mut differ, mut worst) = (0, 0, 0f32);
    for (x, y) in a.first_hits.iter().zip(&b.first_hits) {
        match (hit(x), hit(y)) {
            (true, true) => {
                both += 1;
                worst = worst.max((x.t - y.t).abs() / x.t);
            }
            (false, false) => {}
            _ => differ += 1,
        }
    }
    assert!(both > 500, "{both} pixels see the figure");
    assert!(differ <= 2, "{differ} pixels hit in one render and miss in the other");
    assert!(worst < 1e-4, "hit distances differ by {worst} (relative)");
}
