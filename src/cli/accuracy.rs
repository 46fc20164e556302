//! `raylit accuracy`: run time against error over a grid of settings, against the f64 reference.

use raylit::accuracy::{accuracy_report, AccuracyOptions};
use raylit::import::LoadOptions;
use raylit::output::write_atomically;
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
    // Write to temporaries, then rename: a failed run leaves no partial report.
    let tmp_csv = args.output.join(".accuracy.csv.tmp");
    let tmp_plot = args.output.join(".accuracy.tmp.png");
    report.write_csv(&tmp_csv).map_err(|e| CliError::failure(format!("{}: {e}", csv.display())))?;
    report.write_plot(&tmp_plot).map_err(|e| CliError::failure(format!("{}: {e}", plot.display())))?;
    for (tmp, dst) in [(&tmp_csv, &csv), (&tmp_plot, &plot)] {
        let bytes = std::fs::read(tmp).map_err(|e| CliError::failure(format!("{}: {e}", tmp.display())))?;
        write_atomically(dst, &bytes).map_err(CliError::failure)?;
        let _ = std::fs::remove_file(tmp);
        println!("wrote {}", dst.display());
    }
    if !report.exact_settings_ok() {
        return Err(CliError::failure(format!("settings that cannot change the image did: {:?}", report.violations)));
    }
    Ok(())
}
