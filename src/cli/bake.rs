//! `raylit bake`: lightmaps (or vertex colours) of direct light and shadows, and bounce light and
//! light probes on request, written to a folder.

use std::ops::ControlFlow;

use raylit::bake::{
    bake_to_dir_with_progress, AmbientOcclusion, AtlasSettings, BakeKind, BakeMode, BakeSettings, BounceLight, ProbePlacement,
    ProbeSettings, Resolution, Unwrap, WriteOptions, MAX_PROBES, MAX_PROBE_SAMPLES,
};
use glam::Vec3;
use raylit::scene::load_scene;

use super::interrupt::Interrupt;
use super::{progress, BakeArgs, BakeKindArg, CliError};

pub fn run(args: BakeArgs) -> Result<(), CliError> {
    // SIGINT / SIGTERM cancel the bake between batches: nothing is written, the previous bake in the
    // folder stays as it was, and the exit status is 130 / 143.
    let interrupt = Interrupt::install()?;
    let resolution = match (args.resolution, args.texel_density) {
        (Some(_), Some(_)) => return Err(CliError::usage("give --resolution or --texel-density, not both")),
        (Some(n), None) => Some(Resolution::Fixed(n)),
        (None, Some(d)) if d > 0.0 && d.is_finite() => Some(Resolution::TexelDensity { texels_per_metre: d, max: 4096 }),
        (None, Some(_)) => return Err(CliError::usage("--texel-density must be a positive number")),
        (None, None) => None,
    };
    // Per-instance maps when a size per instance is given; an atlas otherwise.
    let atlas = resolution.is_none().then_some(AtlasSettings {
        page_size: args.atlas,
        padding: args.padding,
        texels_per_metre: args.atlas_density,
        unwrap: if args.unwrap { Unwrap::Always } else { Unwrap::WhereMissing },
    });
    let bounce = parse_bounce(&args)?;
    let probes = parse_probes(&args)?;
    let probe = BakeSettings { atlas, bounce, probes: probes.clone(), threads: args.threads, resolution: resolution.unwrap_or(Resolution::Fixed(256)), ..Default::default() };
    if let Err(e) = raylit::bake::check_settings(&probe) {
        return Err(CliError::usage(e));
    }
    // Read before the scene, so that a bad map costs no loading.
    let environment = match &args.environment {
        Some(path) => Some(std::sync::Arc::new(raylit::bake::Environment::load(path).map_err(CliError::failure)?)),
        None => None,
    };
    let scene_path = args.scene.scene.clone();
    // The per-vertex bake lines up with the file's own vertices (its copy of the file gets one colour
    // per stored vertex), so none are merged.
    let options = raylit::import::LoadOptions { keep_duplicate_vertices: true, ..args.scene.load_options() };
    let scene = load_scene(scene_path.as_deref(), &options).map_err(CliError::failure)?;
    for w in scene.report.load_warnings() {
        eprintln!("warning: {w}");
    }
    let settings = BakeSettings {
        resolution: resolution.unwrap_or(Resolution::Fixed(256)),
        atlas,
        // Ambient occlusion scales the ambient term, so asking for it asks for the ambient too.
        ambient: args.ambient || args.ao.is_some(),
        supersample: args.supersample,
        dilation: args.dilate,
        kind: match args.kind {
            BakeKindArg::Irradiance => BakeKind::Irradiance,
            BakeKindArg::Radiance => BakeKind::Radiance,
        },
        ambient_occlusion: args.ao.map(|samples| AmbientOcclusion { samples, max_distance: args.ao_distance }),
        mode: if args.vertex { BakeMode::Vertex } else { BakeMode::LightmapOrVertex },
        falloff: args.falloff.into(),
        shadow_terminator: !args.no_terminator_fix,
        stitch_seams: !args.no_seam_stitch,
        bounce,
        denoise: args.denoise,
        environment,
        directional: args.directional,
        shadow_mask: args.shadow_mask,
        threads: args.threads,
        probes,
        ..Default::default()
    };
    let options = WriteOptions {
        png_previews: args.previews,
        preview_exposure: 1.0,
        source_gltf: scene_path,
        inputs: scene.report.files_read.clone(),
        vertex_color_0: args.vertex_color,
    };
    let mut bar = None;
    let mut progress = |p: raylit::bake::BakeProgress| {
        if p.samples_total > 0 {
            bar.get_or_insert_with(|| progress::bake_bar(p.samples_total, p.entities)).set(p.samples_done, p.samples_total);
        }
        if interrupt.stop.load(std::sync::atomic::Ordering::SeqCst) {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    };
    let summary = bake_to_dir_with_progress(&scene.world, &settings, &args.output, &options, &mut progress);
    if let Some(bar) = &bar {
        bar.finish();
    }
    if let (Err(raylit::bake::BakeError::Cancelled { .. }), Some((name, code))) = (&summary, interrupt.received()) {
        return Err(CliError { message: format!("interrupted by {name}: nothing written to {}", args.output.display()), code });
    }
    let summary = summary.map_err(CliError::failure)?;
    for w in &summary.output.warnings {
        eprintln!("warning: {w}");
    }
    for f in &summary.files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// `--bounces`, `--bounce-samples` and `--sky` as the library's setting (`None` without bounces).
fn parse_bounce(args: &BakeArgs) -> Result<Option<BounceLight>, CliError> {
    let sky = match super::finite_numbers(&args.sky).as_deref() {
        Some([r, g, b]) => Vec3::new(*r, *g, *b),
        _ => return Err(CliError::usage(format!("--sky '{}': expected R,G,B (three finite numbers)", args.sky))),
    };
    if args.denoise && args.bounces == 0 {
        return Err(CliError::usage("--denoise filters bounce light: it needs --bounces"));
    }
    if args.environment.is_some() && args.bounces == 0 {
        return Err(CliError::usage("--environment lights the scene through bounce paths: it needs --bounces"));
    }
    Ok((args.bounces > 0).then_some(BounceLight { bounces: args.bounces, samples: args.bounce_samples, sky }))
}

/// `--probe-grid`, `--probe-points` and `--probe-samples` as the library's setting (`None` without
/// either placement). The points file is read here, before the scene.
fn parse_probes(args: &BakeArgs) -> Result<Option<ProbeSettings>, CliError> {
    let placement = match (&args.probe_grid, &args.probe_points) {
        (Some(grid), _) => {
            let counts: Result<Vec<u32>, _> = grid.split(',').map(|v| v.trim().parse::<u32>()).collect();
            let counts = match counts.as_deref() {
                Ok(&[x, y, z]) => [x, y, z],
                _ => return Err(CliError::usage(format!("--probe-grid '{grid}': expected NX,NY,NZ (three whole numbers)"))),
            };
            if counts.contains(&0) {
                return Err(CliError::usage(format!("--probe-grid '{grid}': every count must be at least 1")));
            }
            if counts.iter().map(|&c| c as u64).product::<u64>() > MAX_PROBES as u64 {
                return Err(CliError::usage(format!("--probe-grid '{grid}': at most {MAX_PROBES} probes")));
            }
            ProbePlacement::Grid { counts, bounds: None }
        }
        (None, Some(file)) => {
            let bytes = std::fs::read(file).map_err(|e| CliError::usage(format!("--probe-points {}: {e}", file.display())))?;
            let points: Vec<[f32; 3]> = serde_json::from_slice(&bytes)
                .map_err(|e| CliError::usage(format!("--probe-points {}: expected a JSON array of [x, y, z]: {e}", file.display())))?;
            if points.is_empty() || points.len() > MAX_PROBES {
                return Err(CliError::usage(format!("--probe-points {}: 1 to {MAX_PROBES} points", file.display())));
            }
            if let Some(i) = points.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
                return Err(CliError::usage(format!("--probe-points {}: point {i} is not finite", file.display())));
            }
            ProbePlacement::Points(points.into_iter().map(Vec3::from).collect())
        }
        (None, None) => return Ok(None),
    };
    if args.probe_samples == 0 || args.probe_samples > MAX_PROBE_SAMPLES {
        return Err(CliError::usage(format!("--probe-samples must be 1..={MAX_PROBE_SAMPLES}")));
    }
    Ok(Some(ProbeSettings { placement, samples: args.probe_samples }))
}
