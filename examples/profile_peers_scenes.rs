//! Runs the profiler on the peers' scenes built in code (spheres100k, spheres1m, slivers) at
//! 1024×768 with 1 and 2 threads, printing the report and writing JSON + heat maps to `$OUT`
//! (default `/tmp/raylit-profile`). A `.glb`/`.gltf` path instead of a scene name loads that file
//! (e.g. the peers' `make_scenes.py` output, which carries their camera and light). Usage: `cargo run --release --example profile_peers_scenes
//! [scene ...] [--repeat N] [--threads 1,2]`.

use raylit::profile::{profile, ProfileOptions};
use raylit_systems::{scenes, RenderSettings};

fn main() {
    let mut names = Vec::new();
    let mut repeat = 3;
    let mut threads = vec![1, 2];
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--repeat" => repeat = args.next().and_then(|s| s.parse().ok()).unwrap_or(3),
            "--threads" => threads = args.next().unwrap_or_default().split(',').filter_map(|s| s.parse().ok()).collect(),
            _ => names.push(a),
        }
    }
    if names.is_empty() {
        names = vec!["spheres100k".into(), "spheres1m".into(), "slivers".into()];
    }
    let out = std::path::PathBuf::from(std::env::var("OUT").unwrap_or_else(|_| "/tmp/raylit-profile".into()));
    std::fs::create_dir_all(&out).unwrap();
    for name in &names {
        let mut world = match name.as_str() {
            n if n.ends_with(".glb") || n.ends_with(".gltf") => {
                raylit::import::load_gltf(std::path::Path::new(n), &raylit::import::LoadOptions { scene: None })
                    .unwrap_or_else(|e| panic!("{n}: {e}"))
                    .world
            }
            "spheres100k" => scenes::spheres_on_ground(9, 3, false),
            "spheres100k_instanced" => scenes::spheres_on_ground(9, 3, true),
            "spheres1m" => scenes::spheres_on_ground(14, 4, false),
            "slivers" => scenes::slivers(100_000, 4096),
            other => panic!("unknown scene {other}"),
        };
        let settings = RenderSettings { width: 1024, height: 768, ..Default::default() };
        for &t in &threads {
            let report = profile(&mut world, &settings, &ProfileOptions { threads: Some(t), repeat, ..Default::default() }).unwrap();
            println!("== {name}, {t} thread(s)\n{report}\n");
            let stem = std::path::Path::new(name).file_stem().unwrap().to_string_lossy().into_owned();
            report.write_json(&out.join(format!("{stem}_{t}T.json"))).unwrap();
            report.write_heatmaps(&out.join(format!("{stem}_{t}T"))).unwrap();
        }
    }
}
