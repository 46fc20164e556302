//! `RenderSettings::refit_rebuild_ratio` and the refit report (`raylit::profile::refit`): over a
//! skinned walk, every ratio gives the same frames bit for bit, 0 rebuilds every frame into fresh
//! trees, infinity never rebuilds, and rebuilds fall as the ratio rises.

use std::path::Path;
use std::time::Duration;

use raylit::import::{load_animations, load_gltf, LoadOptions};
use raylit::profile::accuracy::TimingOptions;
use raylit::profile::refit::{refit_report, RefitError, RefitOptions};
use raylit::RenderSettings;

fn quick() -> TimingOptions {
    TimingOptions { min_sample: Duration::ZERO, min_passes: 1, max_passes: 1, budget: Duration::ZERO, ..Default::default() }
}

#[test]
fn every_ratio_renders_the_same_frames_and_rebuilds_as_its_rule_says() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/CesiumMan/CesiumMan.gltf");
    let mut scene = load_gltf(&path, &LoadOptions::default()).unwrap();
    let set = load_animations(&mut scene).unwrap();
    let clip = set.choose(None).unwrap();
    let settings = RenderSettings { width: 40, height: 30, ..Default::default() };
    let frames = 12;
    let options = RefitOptions { ratios: vec![0.0, 1.02, 1.1, 2.0, f32::INFINITY], frames, fps: 24.0, timing: quick() };
    let r = refit_report(&mut scene.world, &set, clip, &settings, &options).unwrap();
    assert_eq!(r.rows[0].ratio, raylit::DEFAULT_REFIT_REBUILD_RATIO, "the default ratio comes first");
    assert_eq!(r.rows.len(), 6);
    assert_eq!((r.deforming_meshes, r.deforming_triangles), (1, 4672));
    assert!(r.violations().is_empty(), "{:?}", r.violations());
    for row in &r.rows {
        assert_eq!(row.rebuilds + row.refits, u64::from(frames - 1), "ratio {}: the pose changes every frame", row.ratio);
        assert!(row.sah_worst >= row.sah_mean && row.sah_mean > 0.0);
        assert!(row.timing.median > Duration::ZERO && row.bvh <= row.timing.median);
    }
    let by = |ratio: f32| r.rows.iter().find(|row| row.ratio == ratio).unwrap();
    // 0: every frame rebuilt, so every tree is a fresh build (the builder is deterministic).
    assert_eq!((by(0.0).rebuilds, by(0.0).refits), (u64::from(frames - 1), 0));
    assert_eq!((by(0.0).sah_mean, by(0.0).sah_worst), (1.0, 1.0));
    assert_eq!(by(f32::INFINITY).rebuilds, 0);
    // Rebuilds never rise with the ratio, and a tight ratio does rebuild on this walk.
    let mut sorted: Vec<_> = r.rows.iter().collect();
    sorted.sort_by(|a, b| a.ratio.total_cmp(&b.ratio));
    assert!(sorted.windows(2).all(|w| w[0].rebuilds >= w[1].rebuilds), "{:?}", sorted.iter().map(|r| (r.ratio, r.rebuilds)).collect::<Vec<_>>());
    assert!(by(1.02).rebuilds > 0 && by(1.02).rebuilds < u64::from(frames - 1));
}

#[test]
fn a_scene_without_skins_or_morphs_has_nothing_to_refit() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/BoxAnimated/BoxAnimated.glb");
    let mut scene = load_gltf(&path, &LoadOptions::default()).unwrap();
    let set = load_animations(&mut scene).unwrap();
    let clip = set.choose(None).unwrap();
    let settings = RenderSettings { width: 16, height: 12, ..Default::default() };
    let options = RefitOptions { frames: 3, timing: quick(), ..Default::default() };
    let r = refit_report(&mut scene.world, &set, clip, &settings, &options);
    assert!(matches!(r, Err(RefitError::NothingDeforms)), "{r:?}");
}
