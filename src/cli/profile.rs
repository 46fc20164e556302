//! `raylit profile`: the same frame traced one ray at a time and in SIMD packets, with the figures that
//! explain the difference.

use raylit::import::LoadOptions;
use raylit::profile::{profile, ProfileOptions};
use raylit::scene::load_scene;
use raylit::RenderSettings;
use raylit_systems::packet::{Isa, Tuning};
use raylit_systems::BuildPreset;

use super::{camera_entity, CliError, ProfileArgs};

pub fn run(args: ProfileArgs) -> Result<(), CliError> {
    if args.width == 0 || args.height == 0 || args.repeat == 0 {
        return Err(CliError::usage("--width, --height and --repeat must be at least 1"));
    }
    if args.threads == Some(0) {
        return Err(CliError::usage("--threads must be at least 1"));
    }
    let mut scene = load_scene(args.scene.scene.as_deref(), &LoadOptions { scene: args.scene.scene_index }).map_err(CliError::failure)?;
    let camera = camera_entity(&scene, args.camera.as_deref())?;
    let build_preset = BuildPreset::ALL.into_iter().find(|p| p.name() == args.bvh).ok_or_else(|| {
        CliError::usage(format!("--bvh {}: not one of {}", args.bvh, BuildPreset::ALL.map(|p| p.name()).join(", ")))
    })?;
    let settings =
        RenderSettings { width: args.width, height: args.height, camera, falloff: args.falloff.into(), build_preset, ..Default::default() };
    let isa = match args.isa.as_deref() {
        None => None,
        Some(name) => {
            let isa = Isa::ALL.into_iter().find(|i| i.name() == name).ok_or_else(|| {
                CliError::usage(format!("--isa {name}: not one of {}", Isa::ALL.map(|i| i.name()).join(", ")))
            })?;
            if !isa.is_available() {
                return Err(CliError::usage(format!("--isa {name}: this CPU does not have it")));
            }
            Some(isa)
        }
    };
    if args.fallback_below == 0 {
        return Err(CliError::usage("--fallback-below must be at least 1"));
    }
    let options = ProfileOptions {
        threads: args.threads,
        repeat: args.repeat,
        tuning: Tuning { fallback_below: args.fallback_below, grouped_leaves: !args.no_grouped_leaves },
        isa,
    };
    let report = profile(&mut scene.world, &settings, &options).map_err(CliError::failure)?;
    println!("{report}");
    if let Some(path) = &args.json {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| CliError::failure(format!("{}: {e}", dir.display())))?;
        }
        report.write_json(path).map_err(|e| CliError::failure(format!("{}: {e}", path.display())))?;
        let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(std::path::Path::new("."));
        let maps = report.write_heatmaps(dir).map_err(|e| CliError::failure(format!("{}: {e}", dir.display())))?;
        println!("wrote {}", path.display());
        for m in maps {
            println!("wrote {}", m.display());
        }
    }
    if !report.images_identical {
        return Err(CliError::failure("the single-ray and packet images differ: this is a bug, please report it"));
    }
    Ok(())
}
