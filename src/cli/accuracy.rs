//! `raylit accuracy`: run time against error over a grid of settings, against the f64 reference.

use std::time::Duration;

use raylit::import::load_animations;
use raylit::output::atomic::Staged;
use raylit::profile::accuracy::{accuracy_report, AccuracyOptions, Budget, TimingOptions};
use raylit::profile::refit::{refit_report, RefitOptions};
use raylit::scene::load_scene;
use raylit::RenderSettings;

use super::{camera_entity, AccuracyArgs, CliError};

pub fn run(args: AccuracyArgs) -> Result<(), CliError> {
    if args.width == 0 || args.height == 0 || args.converged_spp == 0 || args.spp.is_empty() || args.spp.contains(&0) {
        return Err(CliError::usage("--width, --height, --converged-spp and every --spp level must be at least 1"));
    }
    let valid = args.time_budget >= 0.0 && args.time_budget.is_finite() && args.target_spread >= 0.0;
    if !valid {
        return Err(CliError::usage("--time-budget and --target-spread must be finite and not negative"));
    }
    let mut budgets = Vec::new();
    budgets.extend(args.max_flip.map(Budget::MaxFlip));
    budgets.extend(args.max_rmse.map(Budget::MaxRmse));
    if args.recommend && budgets.is_empty() {
        return Err(CliError::usage("--recommend needs an error budget: --max-flip X and/or --max-rmse X"));
    }
    if !args.recommend && !budgets.is_empty() {
        return Err(CliError::usage("--max-flip and --max-rmse are budgets for --recommend"));
    }
    if args.sequence {
        if args.recommend {
            return Err(CliError::usage("--recommend chooses among the still frame's settings, not with --sequence"));
        }
        if args.sequence_frames < 2 || !(args.fps.is_finite() && args.fps > 0.0) || args.refit_ratios.iter().any(|r| !(*r >= 0.0)) {
            return Err(CliError::usage("--sequence-frames must be at least 2, --fps positive and every --refit-ratios value 0 or more"));
        }
    }
    let mut scene = load_scene(args.scene.scene.as_deref(), &args.scene.load_options()).map_err(CliError::failure)?;
    let camera = camera_entity(&scene, args.camera.as_deref())?;
    let settings = RenderSettings { width: args.width, height: args.height, camera, falloff: args.falloff.into(), ..Default::default() };
    let timing = TimingOptions {
        min_sample: Duration::from_millis(args.min_sample_ms),
        min_passes: args.min_passes.max(1),
        target_spread: args.target_spread,
        budget: Duration::from_secs_f64(args.time_budget),
        ..Default::default()
    };
    if args.sequence {
        return sequence(&args, &mut scene, &settings, timing);
    }
    let options = AccuracyOptions { spp: args.spp.clone(), converged_spp: args.converged_spp, timing, ..Default::default() };
    let report = accuracy_report(&mut scene.world, &settings, &options).map_err(CliError::failure)?;
    let mut table = Vec::new();
    report.write_table_to(&mut table).map_err(CliError::failure)?;
    print!("{}", String::from_utf8_lossy(&table));

    std::fs::create_dir_all(args.output.join("flip")).map_err(|e| CliError::failure(format!("{}: {e}", args.output.display())))?;
    let csv = args.output.join("accuracy.csv");
    let plot = args.output.join("accuracy.svg");
    // Every file is renamed into place once all are written: a failed run leaves no partial report.
    let fail = |path: &std::path::Path, e: &dyn std::fmt::Display| CliError::failure(format!("{}: {e}", path.display()));
    let mut staged = Staged::new();
    staged.write(&csv, |w| report.write_csv_to(w)).map_err(|e| fail(&csv, &e))?;
    staged.write(&plot, |w| std::io::Write::write_all(w, report.plot_svg().as_bytes())).map_err(|e| fail(&plot, &e))?;
    for i in 0..report.rows.len() {
        let path = args.output.join("flip").join(report.flip_file_name(i));
        staged.write(&path, |w| report.flip_image(i).write_to(w, image::ImageFormat::Png)).map_err(|e| fail(&path, &e))?;
    }
    let written = staged.commit().map_err(CliError::failure)?;
    println!("wrote {}, {} and {} FLIP maps in {}", csv.display(), plot.display(), report.rows.len(), args.output.join("flip").display());
    drop(written);
    if args.recommend {
        match report.recommend(&budgets) {
            Some(r) => println!(
                "recommended: {} ({:.2} ms per frame, mean FLIP {:.4}, RMSE {:.3e} against the converged image)",
                r.setting,
                r.timing.median.as_secs_f64() * 1e3,
                r.total.mean_flip,
                r.total.rmse
            ),
            None => println!("recommended: none of the settings is within the budget"),
        }
    }
    if !report.exact_settings_ok() {
        return Err(CliError::failure(format!("settings that cannot change the image did: {:?}", report.violations)));
    }
    Ok(())
}

/// `--sequence`: the refit report over the clip, printed and written to accuracy-sequence.csv.
fn sequence(args: &AccuracyArgs, scene: &mut raylit::import::LoadedScene, settings: &RenderSettings, timing: TimingOptions) -> Result<(), CliError> {
    let animations = load_animations(scene).map_err(CliError::failure)?;
    let clip = animations.choose(args.animation.as_deref()).map_err(CliError::usage)?;
    let options = RefitOptions { ratios: args.refit_ratios.clone(), frames: args.sequence_frames, fps: args.fps, timing };
    let report = refit_report(&mut scene.world, &animations, clip, settings, &options).map_err(CliError::failure)?;
    let mut table = Vec::new();
    report.write_table_to(&mut table).map_err(CliError::failure)?;
    print!("{}", String::from_utf8_lossy(&table));
    let csv = args.output.join("accuracy-sequence.csv");
    std::fs::create_dir_all(&args.output).map_err(|e| CliError::failure(format!("{}: {e}", args.output.display())))?;
    raylit::output::atomic::write_with(&csv, |w| report.write_csv_to(w)).map_err(|e| CliError::failure(format!("{}: {e}", csv.display())))?;
    println!("wrote {}", csv.display());
    let violations = report.violations();
    if !violations.is_empty() {
        return Err(CliError::failure(format!("ratios that cannot change the image did: {violations:?}")));
    }
    Ok(())
}
