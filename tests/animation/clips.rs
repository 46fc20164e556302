//! Animation on the sample assets: every expected value is computed here, in f64, straight from the
//! glTF 2.0 spec formulas and the key values read from the file with the gltf crate's own readers
//! (not raylit's), then compared with what raylit's systems produce.

use std::path::{Path, PathBuf};

use raylit::animation::{animate, deform_meshes, render_animated_frame, AnimationSet};
use raylit::import::{load_animations, load_gltf, LoadOptions, LoadedScene};
use raylit_systems::glam::{DMat4, DQuat, DVec3, Quat, Vec3};
use raylit_systems::scene::propagate_transforms::propagate_transforms;
use raylit_systems::{BvhCache, Camera, Mesh, Projection, RenderSettings, Transform};

fn asset(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets").join(relative)
}

fn load(relative: &str) -> (LoadedScene, AnimationSet) {
    let path = asset(relative);
    let mut scene = load_gltf(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{relative}: {e}"));
    let set = load_animations(&mut scene).unwrap_or_else(|e| panic!("{relative}: {e}"));
    (scene, set)
}

// ---------------------------------------------------------------------------------------------------
// The reference: the file read with the gltf crate, sampled and composed in f64.

pub(crate) struct Reference {
    pub(crate) doc: gltf::Document,
    pub(crate) buffers: Vec<gltf::buffer::Data>,
    parents: Vec<Option<usize>>,
}

#[derive(Clone, Copy, PartialEq)]
enum Mode {
    Step,
    Linear,
    Cubic,
}

pub(crate) struct RefChannel {
    node: usize,
    property: gltf::animation::Property,
    mode: Mode,
    pub(crate) times: Vec<f64>,
    /// One element (width floats) per output entry (3 per key for cubic).
    outputs: Vec<Vec<f64>>,
}

impl Reference {
    pub(crate) fn new(relative: &str) -> Self {
        let (doc, buffers, _) = gltf::import(asset(relative)).unwrap();
        let mut parents = vec![None; doc.nodes().len()];
        for n in doc.nodes() {
            for c in n.children() {
                parents[c.index()] = Some(n.index());
            }
        }
        Self { doc, buffers, parents }
    }

    pub(crate) fn channels(&self, animation: usize) -> Vec<RefChannel> {
        let anim = self.doc.animations().nth(animation).unwrap();
        anim.channels()
            .map(|ch| {
                let reader = ch.reader(|b| Some(&self.buffers[b.index()].0[..]));
                let times: Vec<f64> = reader.read_inputs().unwrap().map(f64::from).collect();
                use gltf::animation::util::ReadOutputs;
                let flat: Vec<Vec<f64>> = match reader.read_outputs().unwrap() {
                    ReadOutputs::Translations(it) => it.map(|v| v.iter().map(|&x| x as f64).collect()).collect(),
                    ReadOutputs::Scales(it) => it.map(|v| v.iter().map(|&x| x as f64).collect()).collect(),
                    ReadOutputs::Rotations(r) => r.into_f32().map(|v| v.iter().map(|&x| x as f64).collect()).collect(),
                    ReadOutputs::MorphTargetWeights(w) => {
                        let all: Vec<f64> = w.into_f32().map(f64::from).collect();
                        let mode_factor = if ch.sampler().interpolation() == gltf::animation::Interpolation::CubicSpline
                        {
                            3
                        } else {
                            1
                        };
                        let width = all.len() / (times.len() * mode_factor);
                        all.chunks(width).map(|c| c.to_vec()).collect()
                    }
                };
                let mode = match ch.sampler().interpolation() {
                    gltf::animation::Interpolation::Step => Mode::Step,
                    gltf::animation::Interpolation::Linear => Mode::Linear,
                    gltf::animation::Interpolation::CubicSpline => Mode::Cubic,
                };
                RefChannel {
                    node: ch.target().node().index(),
                    property: ch.target().property(),
                    mode,
                    times,
                    outputs: flat,
                }
            })
            .collect()
    }

    /// Local matrix of `node` at `t` with `animation`'s channels applied (f64).
    fn local(&self, channels: &[RefChannel], node: usize, t: f64) -> DMat4 {
        let n = self.doc.nodes().nth(node).unwrap();
        let (mut tr, mut rot, mut sc) = match n.transform() {
            gltf::scene::Transform::Matrix { matrix } => {
                let m = DMat4::from_cols_array_2d(&matrix.map(|c| c.map(f64::from)));
                let (s, r, t) = m.to_scale_rotation_translation();
                (t, r, s)
            }
            gltf::scene::Transform::Decomposed {
                translation,
                rotation,
                scale,
            } => (
                DVec3::from(translation.map(f64::from)),
                DQuat::from_array(rotation.map(f64::from)).normalize(),
                DVec3::from(scale.map(f64::from)),
            ),
        };
        for ch in channels.iter().filter(|c| c.node == node) {
            let v = ch.sample(t);
            use gltf::animation::Property::*;
            match ch.property {
                Translation => tr = DVec3::new(v[0], v[1], v[2]),
                Scale => sc = DVec3::new(v[0], v[1], v[2]),
                Rotation => rot = DQuat::from_xyzw(v[0], v[1], v[2], v[3]).normalize(),
                MorphTargetWeights => {}
            }
        }
        DMat4::from_scale_rotation_translation(sc, rot, tr)
    }

    pub(crate) fn world(&self, channels: &[RefChannel], node: usize, t: f64) -> DMat4 {
        let mut m = self.local(channels, node, t);
        let mut cur = self.parents[node];
        while let Some(p) = cur {
            m = self.local(channels, p, t) * m;
            cur = self.parents[p];
        }
        m
    }

    pub(crate) fn weights(&self, channels: &[RefChannel], node: usize, t: f64) -> Vec<f64> {
        let n = self.doc.nodes().nth(node).unwrap();
        let mesh = n.mesh().unwrap();
        let count = mesh.primitives().next().unwrap().morph_targets().len();
        let mut w: Vec<f64> = n
            .weights()
            .or(mesh.weights())
            .map(|w| w.iter().map(|&x| x as f64).collect())
            .unwrap_or(vec![0.0; count]);
        for ch in channels
            .iter()
            .filter(|c| c.node == node && c.property == gltf::animation::Property::MorphTargetWeights)
        {
            w = ch.sample(t);
        }
        w
    }
}

impl RefChannel {
    fn value(&self, k: usize) -> &[f64] {
        if self.mode == Mode::Cubic {
            &self.outputs[3 * k + 1]
        } else {
            &self.outputs[k]
        }
    }

    /// The spec's interpolation, in f64.
    fn sample(&self, t: f64) -> Vec<f64> {
        let is_rotation = self.property == gltf::animation::Property::Rotation;
        let last = self.times.len() - 1;
        if t <= self.times[0] {
            return self.value(0).to_vec();
        }
        if t >= self.times[last] {
            return self.value(last).to_vec();
        }
        let k = self.times.iter().rposition(|&x| x <= t).unwrap();
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let u = (t - t0) / (t1 - t0);
        let (a, b) = (self.value(k), self.value(k + 1));
        match self.mode {
            Mode::Step => a.to_vec(),
            Mode::Linear if is_rotation => {
                let qa = DQuat::from_slice(a).normalize();
                let mut qb = DQuat::from_slice(b).normalize();
                let mut d = qa.dot(qb);
                if d < 0.0 {
                    qb = -qb;
                    d = -d;
                }
                let theta = d.min(1.0).acos();
                let q = if theta < 1e-9 {
                    qa * (1.0 - u) + qb * u
                } else {
                    qa * (((1.0 - u) * theta).sin() / theta.sin()) + qb * ((u * theta).sin() / theta.sin())
                };
                q.normalize().to_array().to_vec()
            }
            Mode::Linear => a.iter().zip(b).map(|(x, y)| x + u * (y - x)).collect(),
            Mode::Cubic => {
                let td = t1 - t0;
                let out_tangent = &self.outputs[3 * k + 2];
                let in_tangent = &self.outputs[3 * (k + 1)];
                let v: Vec<f64> = (0..a.len())
                    .map(|i| {
                        (2.0 * u.powi(3) - 3.0 * u * u + 1.0) * a[i]
                            + td * (u.powi(3) - 2.0 * u * u + u) * out_tangent[i]
                            + (-2.0 * u.powi(3) + 3.0 * u * u) * b[i]
                            + td * (u.powi(3) - u * u) * in_tangent[i]
                    })
                    .collect();
                if is_rotation {
                    DQuat::from_slice(&v).normalize().to_array().to_vec()
                } else {
                    v
                }
            }
        }
    }

    /// Times to test: each key, the midpoints, a quarter into each interval, and both clamps.
    fn probe_times(&self) -> Vec<f64> {
        let mut ts = vec![self.times[0] - 1.0, self.times[self.times.len() - 1] + 1.0];
        for w in self.times.windows(2) {
            ts.extend([w[0], 0.5 * (w[0] + w[1]), 0.75 * w[0] + 0.25 * w[1]]);
        }
        ts.push(*self.times.last().unwrap());
        ts
    }
}

fn close_rotation(a: Quat, b: &[f64]) -> bool {
    // q and −q are the same rotation.
    let (a, b) = (a.as_dquat(), DQuat::from_slice(b).normalize());
    (a - b).length().min((a + b).length()) < 1e-5
}

/// Every channel of every animation of `relative`, at every probe time, against the reference.
fn check_node_channels(relative: &str) -> usize {
    let (mut scene, set) = load(relative);
    let reference = Reference::new(relative);
    let mut checked = 0;
    for (a, clip) in set.clips.iter().enumerate() {
        let channels = reference.channels(a);
        assert_eq!(
            clip.channels.len(),
            channels.len(),
            "{relative} '{}': channel count",
            clip.name
        );
        for (ours, theirs) in clip.channels.iter().zip(&channels) {
            for t in theirs.probe_times() {
                animate(&mut scene.world, clip, t as f32);
                let want = theirs.sample(t);
                use gltf::animation::Property::*;
                if theirs.property == MorphTargetWeights {
                    continue; // checked through the deformed mesh in the morph tests
                }
                let transform = *scene.world.get::<&Transform>(ours.entity).unwrap();
                let ok = match theirs.property {
                    Translation => {
                        (transform.translation.as_dvec3() - DVec3::from_slice(&want)).length()
                            < 1e-5 * (1.0 + DVec3::from_slice(&want).length())
                    }
                    Scale => {
                        (transform.scale.as_dvec3() - DVec3::from_slice(&want)).length()
                            < 1e-5 * (1.0 + DVec3::from_slice(&want).length())
                    }
                    Rotation => close_rotation(transform.rotation, &want),
                    MorphTargetWeights => unreachable!(),
                };
                assert!(
                    ok,
                    "{relative} '{}' node {} {:?} at t={t}: got {transform:?}, want {want:?}",
                    clip.name, theirs.node, theirs.property
                );
                checked += 1;
            }
        }
    }
    checked
}

#[test]
fn interpolation_test_step_linear_and_cubic_spline_match_the_spec() {
    let (_, set) = load("InterpolationTest/InterpolationTest.glb");
    assert_eq!(set.clips.len(), 9);
    let names: Vec<&str> = set.clips.iter().map(|c| c.name.as_str()).collect();
    for mode in ["Step", "Linear", "CubicSpline"] {
        assert!(
            names.iter().filter(|n| n.contains(mode)).count() >= 3,
            "{mode} clips in {names:?}"
        );
    }
    assert!(check_node_channels("InterpolationTest/InterpolationTest.glb") > 100);
}

#[test]
fn asset_generator_node_animations_match_the_spec() {
    for i in 0..6 {
        let file = format!("AssetGenerator_Animation_Node/Animation_Node_{i:02}.gltf");
        assert!(check_node_channels(&file) > 0, "{file}");
    }
}

#[test]
fn animated_triangle_and_box_animated_match_the_spec() {
    assert!(check_node_channels("AnimatedTriangle/AnimatedTriangle.gltf") > 0);
    assert!(check_node_channels("BoxAnimated/BoxAnimated.glb") > 0);
}

#[test]
fn cubic_spline_between_keys_is_not_the_linear_value() {
    // Guard against a sampler that ignores the tangents: somewhere between keys the two differ.
    let reference = Reference::new("InterpolationTest/InterpolationTest.glb");
    let (mut scene, set) = load("InterpolationTest/InterpolationTest.glb");
    let a = set
        .clips
        .iter()
        .position(|c| c.name.contains("CubicSpline") && c.name.contains("Translation"))
        .unwrap();
    let ch = &reference.channels(a)[0];
    // A quarter into the interval: at the midpoint, Hermite with zero tangents equals the linear value.
    let t = 0.75 * ch.times[0] + 0.25 * ch.times[1];
    let linear: Vec<f64> = ch
        .value(0)
        .iter()
        .zip(ch.value(1))
        .map(|(x, y)| 0.75 * x + 0.25 * y)
        .collect();
    animate(&mut scene.world, &set.clips[a], t as f32);
    let got = scene
        .world
        .get::<&Transform>(set.clips[a].channels[0].entity)
        .unwrap()
        .translation
        .as_dvec3();
    assert!((got - DVec3::from_slice(&ch.sample(t))).length() < 1e-5);
    assert!(
        (got - DVec3::from_slice(&linear)).length() > 1e-3,
        "cubic equals linear a quarter into the interval"
    );
}

// ---------------------------------------------------------------------------------------------------
// Skinning.

/// Expected skinned positions of every skinned primitive at `t`: `Σ w_i · world(joint_i) · IBM_i · p`.
fn reference_skinned(reference: &Reference, animation: Option<usize>, t: f64) -> Vec<(usize, usize, Vec<DVec3>)> {
    let channels = animation.map(|a| reference.channels(a)).unwrap_or_default();
    let get = |b: gltf::Buffer| Some(&reference.buffers[b.index()].0[..]);
    let mut out = Vec::new();
    let scene = reference.doc.default_scene().or(reference.doc.scenes().next()).unwrap();
    let mut in_scene = Vec::new();
    let mut stack: Vec<gltf::Node> = scene.nodes().collect();
    while let Some(n) = stack.pop() {
        in_scene.push(n.index());
        stack.extend(n.children());
    }
    for node in reference.doc.nodes().filter(|n| in_scene.contains(&n.index())) {
        let (Some(mesh), Some(skin)) = (node.mesh(), node.skin()) else {
            continue;
        };
        let sr = skin.reader(get);
        let joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
        let ibm: Vec<DMat4> = match sr.read_inverse_bind_matrices() {
            Some(it) => it
                .map(|m| DMat4::from_cols_array_2d(&m.map(|c| c.map(f64::from))))
                .collect(),
            None => vec![DMat4::IDENTITY; joints.len()],
        };
        let mats: Vec<DMat4> = joints
            .iter()
            .zip(&ibm)
            .map(|(&j, m)| reference.world(&channels, j, t) * *m)
            .collect();
        for prim in mesh.primitives() {
            let r = prim.reader(get);
            let positions: Vec<DVec3> = r
                .read_positions()
                .unwrap()
                .map(|p| DVec3::from(p.map(f64::from)))
                .collect();
            let mut influences: Vec<Vec<(usize, f64)>> = vec![Vec::new(); positions.len()];
            for set in 0..2 {
                let (Some(js), Some(ws)) = (r.read_joints(set), r.read_weights(set)) else {
                    break;
                };
                for ((v, j), w) in js.into_u16().enumerate().zip(ws.into_f32()) {
                    for i in 0..4 {
                        influences[v].push((j[i] as usize, w[i] as f64));
                    }
                }
            }
            let skinned = positions
                .iter()
                .zip(&influences)
                .map(|(p, inf)| {
                    let sum: f64 = inf.iter().map(|x| x.1).sum();
                    inf.iter().map(|&(j, w)| mats[j].transform_point3(*p) * (w / sum)).sum()
                })
                .collect();
            out.push((node.index(), prim.index(), skinned));
        }
    }
    out
}

fn check_skin(relative: &str, clip: Option<&str>, fractions: &[f64]) {
    let (mut scene, set) = load(relative);
    let reference = Reference::new(relative);
    let c = set.choose(clip).unwrap();
    let duration = c.map_or(1.0, |c| set.clips[c].duration as f64);
    assert!(set.deformed_entities > 0, "{relative}: nothing skinned");
    for &f in fractions {
        let t = f * duration;
        if let Some(c) = c {
            animate(&mut scene.world, &set.clips[c], t as f32);
        }
        propagate_transforms(&mut scene.world);
        deform_meshes(&mut scene.world);
        let expected = reference_skinned(&reference, c, t);
        assert!(
            !expected.is_empty(),
            "{relative}: no skinned primitive in the reference"
        );
        for (node, prim, want) in expected {
            let entity = scene
                .primitive_entities
                .iter()
                .find(|p| p.0 == node && p.1 == prim)
                .unwrap()
                .2;
            let mesh = scene.world.get::<&Mesh>(entity).unwrap().0.clone();
            let extent = want.iter().fold(0.0f64, |m, p| m.max(p.abs().max_element())).max(1e-3);
            let worst = mesh
                .positions
                .iter()
                .zip(&want)
                .map(|(got, w)| (got.as_dvec3() - *w).length())
                .fold(0.0f64, f64::max);
            assert_eq!(mesh.positions.len(), want.len());
            assert!(
                worst < 1e-4 * extent,
                "{relative} clip {clip:?} t={t}: node {node} primitive {prim}: error {worst} (extent {extent})"
            );
        }
    }
}

const TIMES: &[f64] = &[0.0, 0.13, 0.5, 0.77, 1.0];

#[test]
fn rigged_simple_matches_the_skinning_formula() {
    check_skin("RiggedSimple/RiggedSimple.glb", None, TIMES);
}

#[test]
fn simple_skin_external_and_embedded_match_the_skinning_formula() {
    check_skin("SimpleSkin/glTF/SimpleSkin.gltf", None, TIMES);
    check_skin("SimpleSkin/glTF-Embedded/SimpleSkin.gltf", None, TIMES);
}

#[test]
fn cesium_man_matches_the_skinning_formula() {
    check_skin("CesiumMan/CesiumMan.gltf", None, TIMES);
}

#[test]
fn fox_all_three_clips_match_the_skinning_formula() {
    for clip in ["Survey", "Walk", "Run"] {
        check_skin("Fox/Fox.gltf", Some(clip), TIMES);
    }
}

#[test]
fn every_asset_generator_skin_matches_the_skinning_formula() {
    for i in 0..10 {
        check_skin(
            &format!("AssetGenerator_Animation_Skin/Animation_Skin_{i:02}.gltf"),
            None,
            TIMES,
        );
    }
}

#[test]
fn the_skinned_node_transform_is_ignored() {
    // Animation_Skin_02: the skinned node and its parent have transforms that must not move the mesh;
    // its skinned vertices equal Animation_Skin_00's (same skin, no such transforms).
    let positions = |file: &str| {
        let (mut scene, _) = load(file);
        propagate_transforms(&mut scene.world);
        deform_meshes(&mut scene.world);
        let e = scene.primitive_entities[0].2;
        let m = scene.world.get::<&Mesh>(e).unwrap().0.clone();
        m.positions.clone()
    };
    let a = positions("AssetGenerator_Animation_Skin/Animation_Skin_00.gltf");
    let b = positions("AssetGenerator_Animation_Skin/Animation_Skin_02.gltf");
    assert_eq!(a.len(), b.len());
    for (p, q) in a.iter().zip(&b) {
        assert!((*p - *q).length() < 1e-5, "{p} vs {q}");
    }
}

/// Centroid (x, y) of the pixels covered by geometry.
fn covered_centroid(frame: &raylit::FrameOutput, width: u32) -> (f64, f64, usize) {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0);
    for (i, h) in frame.first_hits.iter().enumerate() {
        if h.is_hit() {
            sx += (i as u32 % width) as f64;
            sy += (i as u32 / width) as f64;
            n += 1;
        }
    }
    (sx / n as f64, sy / n as f64, n)
}

#[test]
fn the_rendered_silhouette_moves_as_the_joints_do() {
    // Animation_Skin_01: joint1 rotates and bends the upper half of the mesh. An orthographic camera on
    // +Z looks down -Z, so image x follows world x and image y follows world −y. The centroid of the
    // covered pixels must move the way the centroid of the reference skinned vertices moves.
    let file = "AssetGenerator_Animation_Skin/Animation_Skin_01.gltf";
    let (mut scene, set) = load(file);
    let reference = Reference::new(file);
    let clip = set.choose(None).unwrap();
    let duration = set.clips[clip.unwrap()].duration as f64;
    let (t0, t1) = (0.0, 0.5 * duration);
    let centroid = |t: f64| {
        let v = &reference_skinned(&reference, clip, t)[0].2;
        v.iter().sum::<DVec3>() / v.len() as f64
    };
    let (c0, c1) = (centroid(t0), centroid(t1));
    let world_move = c1 - c0;
    assert!(
        world_move.truncate().length() > 0.05,
        "the joint barely moves: {world_move}"
    );
    let camera = scene.world.spawn((
        Transform::from_translation(Vec3::new(c0.x as f32, c0.y as f32, 10.0)),
        Camera {
            projection: Projection::Orthographic { xmag: 1.5, ymag: 1.5 },
            znear: 0.01,
            zfar: None,
        },
    ));
    let settings = RenderSettings {
        width: 96,
        height: 96,
        camera: Some(camera),
        ..Default::default()
    };
    let mut cache = BvhCache::default();
    let (f0, _) = render_animated_frame(&mut scene.world, &set, clip, t0 as f32, &mut cache, &settings).unwrap();
    let (f1, _) = render_animated_frame(&mut scene.world, &set, clip, t1 as f32, &mut cache, &settings).unwrap();
    let (x0, y0, n0) = covered_centroid(&f0, 96);
    let (x1, y1, n1) = covered_centroid(&f1, 96);
    assert!(n0 > 50 && n1 > 50, "mesh not in view ({n0}, {n1} pixels)");
    let image_move = DVec3::new(x1 - x0, -(y1 - y0), 0.0);
    let expected = DVec3::new(world_move.x, world_move.y, 0.0);
    let cos = image_move.normalize().dot(expected.normalize());
    assert!(image_move.length() > 0.5, "silhouette did not move: {image_move}");
    assert!(
        cos > 0.8,
        "silhouette moved {image_move}, the joints moved the mesh {expected} (cos {cos})"
    );
}

// ---------------------------------------------------------------------------------------------------
// Morph targets.

fn reference_morphed(reference: &Reference, animation: Option<usize>, t: f64) -> Vec<(usize, usize, Vec<DVec3>)> {
    let channels = animation.map(|a| reference.channels(a)).unwrap_or_default();
    let get = |b: gltf::Buffer| Some(&reference.buffers[b.index()].0[..]);
    let mut out = Vec::new();
    for node in reference.doc.nodes() {
        let Some(mesh) = node.mesh() else { continue };
        if mesh.primitives().next().unwrap().morph_targets().len() == 0 {
            continue;
        }
        let w = reference.weights(&channels, node.index(), t);
        for prim in mesh.primitives() {
            let r = prim.reader(get);
            let mut p: Vec<DVec3> = r
                .read_positions()
                .unwrap()
                .map(|p| DVec3::from(p.map(f64::from)))
                .collect();
            for (i, (dp, _, _)) in r.read_morph_targets().enumerate() {
                if let Some(dp) = dp {
                    for (v, d) in p.iter_mut().zip(dp) {
                        *v += DVec3::from(d.map(f64::from)) * w[i];
                    }
                }
            }
            out.push((node.index(), prim.index(), p));
        }
    }
    out
}

fn check_morph(relative: &str, fractions: &[f64]) {
    let (mut scene, set) = load(relative);
    let reference = Reference::new(relative);
    let c = set.choose(None).unwrap();
    let duration = c.map_or(1.0, |c| set.clips[c].duration as f64);
    for &f in fractions {
        let t = f * duration;
        if let Some(c) = c {
            animate(&mut scene.world, &set.clips[c], t as f32);
        }
        propagate_transforms(&mut scene.world);
        deform_meshes(&mut scene.world);
        let expected = reference_morphed(&reference, c, t);
        assert!(!expected.is_empty());
        for (node, prim, want) in expected {
            let entity = scene
                .primitive_entities
                .iter()
                .find(|p| p.0 == node && p.1 == prim)
                .unwrap()
                .2;
            let mesh = scene.world.get::<&Mesh>(entity).unwrap().0.clone();
            let worst = mesh
                .positions
                .iter()
                .zip(&want)
                .map(|(g, w)| (g.as_dvec3() - *w).length())
                .fold(0.0, f64::max);
            assert!(
                worst < 1e-5,
                "{relative} t={t}: node {node} primitive {prim}: error {worst}"
            );
        }
    }
}

#[test]
fn animated_morph_cube_and_simple_morph_blend_as_the_weights_say() {
    check_morph("AnimatedMorphCube/AnimatedMorphCube.glb", TIMES);
    check_morph("SimpleMorph/SimpleMorph.gltf", TIMES);
}

#[test]
fn morph_primitives_test_uses_the_static_default_weights() {
    let (scene, _) = load("MorphPrimitivesTest/MorphPrimitivesTest.glb");
    let reference = Reference::new("MorphPrimitivesTest/MorphPrimitivesTest.glb");
    let node = reference.doc.nodes().find(|n| n.mesh().is_some()).unwrap();
    assert_eq!(reference.weights(&[], node.index(), 0.0), vec![0.5]);
    check_morph("MorphPrimitivesTest/MorphPrimitivesTest.glb", &[0.0]);
    assert_eq!(scene.primitive_entities.len(), 2);
}

// ---------------------------------------------------------------------------------------------------
// What is recomputed per frame.

fn run_frames(relative: Option<&str>, frames: u32) -> Vec<raylit_systems::accel::build_bvh::BuildCounters> {
    let (mut scene, set) = match relative {
        Some(r) => load(r),
        None => {
            let mut s = raylit::scene::load_scene(None, &LoadOptions::default()).unwrap();
            let set = load_animations(&mut s).unwrap();
            (s, set)
        }
    };
    let clip = set.choose(None).unwrap();
    let mut cache = BvhCache::default();
    let settings = RenderSettings {
        width: 32,
        height: 24,
        ..Default::default()
    };
    (0..frames)
        .map(|f| {
            render_animated_frame(&mut scene.world, &set, clip, f as f32 / 24.0, &mut cache, &settings)
                .unwrap()
                .1
                .counters
        })
        .collect()
}

#[test]
fn a_static_scene_rendered_as_a_sequence_builds_its_bvh_once() {
    let counters = run_frames(None, 5);
    let first = counters[0];
    assert_eq!(first.tlas_builds, 1);
    assert!(first.blas_builds > 0);
    let last = counters.last().unwrap();
    assert_eq!(
        (last.blas_builds, last.tlas_builds, last.blas_refits),
        (first.blas_builds, 1, 0)
    );
}

#[test]
fn a_rigid_animation_rebuilds_the_tlas_but_no_blas() {
    let counters = run_frames(Some("BoxAnimated/BoxAnimated.glb"), 5);
    let (first, last) = (counters[0], *counters.last().unwrap());
    assert_eq!(last.blas_builds, first.blas_builds, "no BLAS rebuilt for rigid motion");
    assert_eq!(last.blas_refits, 0);
    assert_eq!(last.tlas_builds, 5, "one TLAS per frame");
}

#[test]
fn a_skinned_animation_refits_its_blas() {
    let counters = run_frames(Some("Fox/Fox.gltf"), 6);
    let last = *counters.last().unwrap();
    assert_eq!(counters[0].blas_builds, 1);
    assert_eq!(
        last.blas_refits + last.blas_degraded_rebuilds,
        5,
        "every later frame refits (or rebuilds a degraded tree)"
    );
    assert!(last.blas_refits >= 3, "{last:?}");
}

#[test]
fn a_skin_that_does_not_move_is_not_deformed_again() {
    // Animation_Skin_00 has no animation: after the first frame the skinned mesh is kept, so its BLAS is
    // neither refitted nor rebuilt and the TLAS stays.
    let counters = run_frames(Some("AssetGenerator_Animation_Skin/Animation_Skin_00.gltf"), 4);
    let last = *counters.last().unwrap();
    assert_eq!((last.blas_builds, last.blas_refits, last.tlas_builds), (1, 0, 1));
}

#[test]
fn refitted_frames_render_exactly_what_a_fresh_build_renders() {
    // Frame k rendered after frames 0..k (refits) equals frame k rendered alone (fresh build).
    let file = "CesiumMan/CesiumMan.gltf";
    let settings = RenderSettings {
        width: 48,
        height: 48,
        ..Default::default()
    };
    let (mut a, set_a) = load(file);
    let mut cache = BvhCache::default();
    let mut sequential = Vec::new();
    for f in 0..6 {
        sequential.push(
            render_animated_frame(&mut a.world, &set_a, Some(0), f as f32 * 0.1, &mut cache, &settings)
                .unwrap()
                .0
                .film,
        );
    }
    assert!(cache.counters.blas_refits > 0);
    for f in [5u32, 3] {
        let (mut b, set_b) = load(file);
        let alone = render_animated_frame(
            &mut b.world,
            &set_b,
            Some(0),
            f as f32 * 0.1,
            &mut BvhCache::default(),
            &settings,
        )
        .unwrap()
        .0
        .film;
        assert!(
            alone == sequential[f as usize],
            "frame {f} differs between a refitted and a fresh BVH"
        );
    }
}

#[test]
fn animations_are_read_from_the_import_not_from_the_file_again() {
    // A copy of Fox (document, buffer, texture), deleted between the import and load_animations.
    let dir = std::env::temp_dir().join(format!("raylit-animation-read-once-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for file in ["Fox.gltf", "Fox.bin", "Texture.png"] {
        std::fs::copy(asset("Fox").join(file), dir.join(file)).unwrap();
    }
    let mut scene = load_gltf(&dir.join("Fox.gltf"), &LoadOptions::default()).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let set = load_animations(&mut scene).expect("animations from the document the import kept");
    let (_, expected) = load("Fox/Fox.gltf");
    assert_eq!(set.clips.len(), 3);
    assert_eq!(set.clips.len(), expected.clips.len());
    assert_eq!(set.deformed_entities, expected.deformed_entities);
    assert!(set.deformed_entities > 0);
    for (a, b) in set.clips.iter().zip(&expected.clips) {
        assert_eq!((&a.name, a.duration, a.channels.len()), (&b.name, b.duration, b.channels.len()));
        for (x, y) in a.channels.iter().zip(&b.channels) {
            assert_eq!((x.node, x.property), (y.node, y.property));
            assert_eq!((&x.sampler.times, &x.sampler.values), (&y.sampler.times, &y.sampler.values));
        }
    }
}
