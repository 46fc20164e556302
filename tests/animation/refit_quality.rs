//! One question: how much does refitting degrade a skinned mesh's BLAS over a clip? For every frame
//! (24 fps) it prints the SAH cost of the BLAS refitted from the first frame's tree, the cost of a
//! fresh build of the same pose, and their ratio (what `DEFAULT_REFIT_REBUILD_RATIO` is compared against is
//! refit / cost-at-last-build; this shows refit / fresh, the degradation itself).
//!
//! `cargo test --release --test animation refit_quality -- --nocapture`. Asserts that refitting never
//! degrades a tree past the rebuild rule's ratio over these clips (times are printed, never asserted).

use std::path::Path;
use std::time::Instant;

use raylit::animation::{animate, deform_meshes};
use raylit::import::{load_animations, load_gltf, LoadOptions};
use raylit_systems::accel::build_bvh::{build_blas, refit_blas, sah_cost, BuildPreset, DEFAULT_REFIT_REBUILD_RATIO};
use raylit_systems::scene::propagate_transforms::propagate_transforms;
use raylit_systems::{DeformingMesh, Mesh};

#[test]
fn refitting_skinned_clips_stays_within_the_rebuild_ratio() {
    for (file, clip) in [
        ("CesiumMan/CesiumMan.gltf", None),
        ("Fox/Fox.gltf", Some("Survey")),
        ("Fox/Fox.gltf", Some("Walk")),
        ("Fox/Fox.gltf", Some("Run")),
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets").join(file);
        let mut scene = load_gltf(&path, &LoadOptions::default()).unwrap();
        let set = load_animations(&mut scene).unwrap();
        let c = set.choose(clip).unwrap().unwrap();
        let frames = (set.clips[c].duration * 24.0).ceil() as u32 + 1;
        let mut tree = None;
        let (mut worst, mut refit_s, mut build_s) = (0.0f32, 0.0, 0.0);
        for f in 0..frames {
            animate(&mut scene.world, &set.clips[c], f as f32 / 24.0);
            propagate_transforms(&mut scene.world);
            deform_meshes(&mut scene.world);
            let mesh = scene
                .world
                .query::<(&Mesh, &DeformingMesh)>()
                .iter()
                .next()
                .unwrap()
                .0
                 .0
                .clone();
            let t0 = Instant::now();
            let fresh = build_blas(&mesh, BuildPreset::Medium);
            build_s += t0.elapsed().as_secs_f64();
            let base = tree.get_or_insert_with(|| build_blas(&mesh, BuildPreset::Medium));
            let t1 = Instant::now();
            let refit = refit_blas(base, &mesh);
            refit_s += t1.elapsed().as_secs_f64();
            let ratio = sah_cost(&refit) / sah_cost(&fresh);
            worst = worst.max(ratio);
        }
        println!(
            "{file} {:>7}: {frames:3} frames, {} triangles: refit/fresh SAH worst {worst:.3}; build {:.3} ms, refit {:.3} ms per frame",
            set.clips[c].name,
            scene.world.query::<(&Mesh, &DeformingMesh)>().iter().next().unwrap().0 .0.triangle_count(),
            build_s * 1e3 / frames as f64,
            refit_s * 1e3 / frames as f64
        );
        assert!(worst < DEFAULT_REFIT_REBUILD_RATIO, "{file}: refit degraded the tree {worst}× past a fresh build");
    }
}
