//! `raylit profile`: the same frame traced one ray at a time and in SIMD packets, with the figures that
//! explain the difference.

use raylit::profile::{profile_frame, ProfileOptions};
use raylit::scene::load_scene;
use raylit::RenderSettings;

use super::{camera_entity, CliError, ProfileArgs};

pub fn run(args: ProfileArgs) -> Result<(), CliError> {
    if args.width == 0 || args.height == 0 {
        return Err(CliError::usage("--width and --height must be at least 1"));
    }
    if !(1..=256).contains(&args.tile_size) {
        return Err(CliError::usage(format!("--tile-size {}: must be 1 to 256", args.tile_size)));
    }
    let (isa, tuning, build_preset) = args.tracer.parse()?;
    let mut scene = load_scene(args.scene.scene.as_deref(), &args.scene.load_options()).map_err(CliError::failure)?;
    let camera = camera_entity(&scene, args.camera.as_deref())?;
    let settings = RenderSettings {
        width: args.width,
        height: args.height,
        camera,
        falloff: args.falloff.into(),
        build_preset,
        shadow_terminator: !args.no_terminator_fix,
        tile_size: args.tile_size,
        ..Default::default()
    };
    let options = ProfileOptions { threads: args.tracer.threads, repeat: args.tracer.repeat, tuning, isa };
    let (report, frame) = profile_frame(&mut scene.world, &settings, &options).map_err(CliError::failure)?;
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
    if let Some(prefix) = &args.dump_rays {
        for path in frame.write_ray_files(prefix, report.setup.lanes).map_err(CliError::failure)? {
            println!("wrote {}", path.display());
        }
    }
    if !report.images_identical {
        return Err(CliError::failure("the single-ray and packet images differ: this is a bug, please report it"));
    }
    Ok(())
}
