//! `raylit accuracy`: run time against error over a grid of settings, against the f64 reference.

use raylit::profile::accuracy::{accuracy_report, AccuracyOptions};
use raylit::import::LoadOptions;
use raylit::output::atomic::Staged;
use raylit::scene::load_scene;
use raylit::RenderSettings;

use super::{camera_entity, AccuracyArgs, CliError};

pub fn run(args: AccuracyArgs) -> Result<(), CliError> {
    if args.width == 0 || args.height == 0 || args.repeat == 0 {
        return Err(CliError::usage("--width, --height and --repeat must be at least 1"));
    }
    let mut scene = load_scene(args.scene.scene.as_deref(), &LoadOptions { scene: args.scene.scene_index }).map_err(CliError::failure)?;
    let camera = camera_entity(&scene, args.camera.as_deref())?;
    let settings = RenderSettings { width: args.width, height: args.height, camera, falloff: args.falloff.into(), ..Default::default() };
    let options = AccuracyOptions { repeats: args.repeat as usize, ..Default::default() };
    let report = accuracy_report(&mut scene.world, &settings, &options).map_err(CliError::failure)?;
    println!("{:<28} {:>10} {:>9} {:>10} {:>10} {:>8} {:>8} {:>8} {:>7}", "setting", "time ms", "speed-up", "RMSE", "max err", ">=1 code", ">=8 code", "FLIP", "shadow");
    for r in &report.rows {
        println!(
            "{:<28} {:>10.2} {:>9.2} {:>10.3e} {:>10.3e} {:>7.3}% {:>7.3}% {:>8.4} {:>7}",
            r.setting,
            r.time.as_secs_f64() * 1e3,
            r.speedup,
            r.rmse,
            r.max_error,
            100.0 * r.share_off1,
            100.0 * r.share_off8,
            r.mean_flip,
            r.shadow_mismatch
        );
    }
    std::fs::create_dir_all(&args.output).map_err(|e| CliError::failure(format!("{}: {e}", args.output.display())))?;
    let csv = args.output.join("accuracy.csv");
    let plot = args.output.join("accuracy.png");
    // Both files are renamed into place once both are written: a failed run leaves no partial report.
    let fail = |path: &std::path::Path, e: &dyn std::fmt::Display| CliError::failure(format!("{}: {e}", path.display()));
    let mut staged = Staged::new();
    staged.write(&csv, |w| report.write_csv_to(w)).map_err(|e| fail(&csv, &e))?;
    staged.write(&plot, |w| report.plot().write_to(w, image::ImageFormat::Png)).map_err(|e| fail(&plot, &e))?;
    for written in staged.commit().map_err(CliError::failure)? {
        println!("wrote {}", written.display());
    }
    if !report.exact_settings_ok() {
        return Err(CliError::failure(format!("settings that cannot change the image did: {:?}", report.violations)));
    }
    Ok(())
}
