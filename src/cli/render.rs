//! `raylit render`: load, render, write.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use raylit::animation::{render_animated_frame, AnimationSet};
use raylit::import::{load_animations, LoadOptions};
use raylit::sequence::{parse_frames, render_sequence, OutputPattern, Sequence, SequenceOptions};
use signal_hook::consts::{SIGINT, SIGTERM};
use raylit::output::exposure::LogAverage;
use raylit::output::tonemap::ToneMap;
use raylit::output::{write_film_with, ImageFormat, ViewSettings};
use raylit::scene::{choose_camera, load_scene};
use raylit::glam::Vec3;
use raylit::import::{LoadedScene, DEFAULT_LIGHT_NAME};
use raylit::{BvhCache, Falloff, Name, PointLight, RenderSettings, Transform};

use super::progress::FrameProgress;
use super::{with_threads, CliError, FalloffArg, RenderArgs};

pub fn run(args: RenderArgs) -> Result<(), CliError> {
    if args.width == 0 || args.height == 0 {
        return Err(CliError::usage("--width and --height must be at least 1"));
    }
    if args.spp == 0 {
        return Err(CliError::usage("--spp must be at least 1"));
    }
    if !(args.fps.is_finite() && args.fps > 0.0) {
        return Err(CliError::usage("--fps must be a positive number"));
    }
    if !(args.exposure.is_finite() && args.exposure.abs() <= MAX_EXPOSURE) {
        return Err(CliError::usage(format!("--exposure must be a number of stops from -{MAX_EXPOSURE} to {MAX_EXPOSURE}")));
    }
    if !(args.refit_rebuild_ratio >= 0.0) {
        return Err(CliError::usage("--refit-rebuild-ratio must be 0 or more (inf: never rebuild)"));
    }
    let tone_map = ToneMap::from(args.tonemap);
    if tone_map != ToneMap::Clamp && matches!(ImageFormat::from_path(&args.output), Some(ImageFormat::Exr | ImageFormat::Hdr)) {
        eprintln!("raylit: warning: --tonemap {} has no effect on {}: EXR and HDR stay linear", tone_map.name(), args.output.display());
    }
    let frames = match &args.frames {
        Some(spec) => Some(parse_frames(spec, args.step).map_err(CliError::usage)?),
        None => None,
    };
    let t_load = Instant::now();
    let options = LoadOptions { scene: args.scene.scene_index };
    let path = args.scene.scene.as_deref();
    let mut scene = load_scene(path, &options).map_err(CliError::failure)?;
    for w in scene.report.extension_warnings() {
        eprintln!("raylit: warning: {w}");
    }
    let animations = load_animations(&mut scene).map_err(CliError::failure)?;
    for w in &animations.warnings {
        eprintln!("raylit: warning: {w}");
    }
    let clip = animations.choose(args.animation.as_deref()).map_err(CliError::usage)?;
    let load_time = t_load.elapsed();
    add_lights(&mut scene, &args.lights)?;
    let camera = match &args.camera {
        Some(c) => Some(choose_camera(&scene, c).map_err(CliError::usage)?),
        None => None,
    };
    let settings = RenderSettings {
        width: args.width,
        height: args.height,
        spp: args.spp,
        camera,
        falloff: match args.falloff {
            FalloffArg::InverseSquare => Falloff::InverseSquare,
            FalloffArg::None => Falloff::None,
        },
        shadow_terminator: !args.no_terminator_fix,
        refit_rebuild_ratio: args.refit_rebuild_ratio,
        ..Default::default()
    };
    match frames {
        Some(frames) => sequence(&args, &mut scene, &animations, clip, &settings, &frames),
        None => single(&args, &mut scene, &animations, clip, &settings, load_time),
    }
}

/// One image at t = 0 (the first frame of the chosen animation, the rest pose when there is none).
fn single(
    args: &RenderArgs,
    scene: &mut LoadedScene,
    animations: &AnimationSet,
    clip: Option<usize>,
    settings: &RenderSettings,
    load_time: Duration,
) -> Result<(), CliError> {
    let t_render = Instant::now();
    let (frame, anim) = with_threads(args.threads, || {
        render_animated_frame(&mut scene.world, animations, clip, 0.0, &mut BvhCache::default(), settings)
    })?
    .map_err(CliError::failure)?;
    let render_time = t_render.elapsed();
    let auto = args.auto_exposure.then(|| LogAverage::of(&frame).auto_ev());
    let t_out = Instant::now();
    write_film_with(&frame.film, &args.output, &view(args, auto)).map_err(CliError::failure)?;
    let out_time = t_out.elapsed();
    if args.stats {
        let s = &frame.stats;
        eprintln!("load {:.1} ms | animation {:.1} ms | skin/morph {:.1} ms | bvh build {:.1} ms | render {:.1} ms wall (thread time: ray gen {:.1}, primary {:.1}, shading {:.1}, shadow {:.1} ms) | output {:.1} ms",
            ms(load_time), ms(anim.times.animation), ms(anim.times.deform), ms(s.times.bvh_build), ms(render_time), ms(s.times.ray_generation), ms(s.times.primary), ms(s.times.shading), ms(s.times.shadow), ms(out_time));
        eprintln!("{} primary rays ({} hits), {} shadow rays ({} occluded)", s.primary_rays, s.primary_hits, s.shadow_rays, s.shadow_occluded);
    }
    println!("wrote {}", args.output.display());
    Ok(())
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// `--exposure` beyond this many stops is refused: larger factors push ordinary radiance toward f32
/// overflow, and an infinity is nothing a linear file should hold.
const MAX_EXPOSURE: f32 = 32.0;

/// The view the flags ask for: `--exposure` plus the automatic EV when there is one (reported on
/// stderr), and `--tonemap`.
fn view(args: &RenderArgs, auto_ev: Option<f32>) -> ViewSettings {
    let exposure_ev = args.exposure + auto_ev.unwrap_or(0.0);
    match auto_ev {
        Some(ev) if args.exposure != 0.0 => eprintln!("auto exposure: EV {ev:+.4}, with --exposure {}: EV {exposure_ev:+.4}", args.exposure),
        Some(ev) => eprintln!("auto exposure: EV {ev:+.4}"),
        None => {}
    }
    ViewSettings { exposure_ev, tone_map: args.tonemap.into() }
}

/// Numbered frames; exit status 1 when a frame failed or the run was interrupted.
fn sequence(
    args: &RenderArgs,
    scene: &mut LoadedScene,
    animations: &AnimationSet,
    clip: Option<usize>,
    settings: &RenderSettings,
    frames: &[u32],
) -> Result<(), CliError> {
    // SIGINT / SIGTERM raise `stop`: the frame in flight finishes and is written, then the run ends.
    // A second signal while `stop` is raised exits at once (any frame being written is either whole
    // or not there: writes are atomic).
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [SIGINT, SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(signal, 1, stop.clone())
            .and_then(|_| signal_hook::flag::register(signal, stop.clone()))
            .map_err(|e| CliError::failure(format!("could not install the signal handler: {e}")))?;
    }
    let pattern = OutputPattern::new(&args.output);
    let mut cache = BvhCache::default();
    let auto = if args.auto_exposure {
        let metered = with_threads(args.threads, || {
            Sequence { world: &mut scene.world, animations, clip, cache: &mut cache, settings }.auto_exposure()
        })?;
        Some(metered.map_err(CliError::failure)?)
    } else {
        None
    };
    let options = SequenceOptions { fps: args.fps, skip_existing: args.skip_existing, view: view(args, auto) };
    let mut progress = FrameProgress::new(frames.len(), args.stats);
    let summary = with_threads(args.threads, || {
        let mut seq = Sequence { world: &mut scene.world, animations, clip, cache: &mut cache, settings };
        render_sequence(&mut seq, frames, &pattern, &options, &stop, |outcome| progress.frame(outcome))
    })?;
    progress.finish();
    if summary.complete() {
        return Ok(());
    }
    let mut message = String::new();
    if !summary.failed.is_empty() {
        message += &format!("{} of {} frames failed:", summary.failed.len(), frames.len());
        for (frame, path, error) in &summary.failed {
            message += &format!("\n  frame {frame} ({}): {error}", path.display());
        }
    }
    if !summary.not_rendered.is_empty() {
        if !message.is_empty() {
            message += "\n";
        }
        let list: Vec<String> = summary.not_rendered.iter().map(u32::to_string).collect();
        message += &format!("interrupted: {} frames not rendered ({})", list.len(), list.join(","));
    }
    Err(CliError::failure(message))
}

/// Parses `X,Y,Z,I[,R,G,B]` into a position, an intensity and a colour.
pub fn parse_light(spec: &str) -> Result<(Vec3, f32, Vec3), CliError> {
    let values: Result<Vec<f32>, _> = spec.split(',').map(|v| v.trim().parse::<f32>()).collect();
    let bad = || CliError::usage(format!("--light '{spec}': expected X,Y,Z,INTENSITY[,R,G,B] (numbers)"));
    let v = values.map_err(|_| bad())?;
    if !(v.len() == 4 || v.len() == 7) || v.iter().any(|x| !x.is_finite()) {
        return Err(bad());
    }
    let color = if v.len() == 7 { Vec3::new(v[4], v[5], v[6]) } else { Vec3::ONE };
    Ok((Vec3::new(v[0], v[1], v[2]), v[3], color))
}

fn add_lights(scene: &mut LoadedScene, specs: &[String]) -> Result<(), CliError> {
    if specs.is_empty() {
        return Ok(());
    }
    let parsed = specs.iter().map(|s| parse_light(s)).collect::<Result<Vec<_>, _>>()?;
    if scene.report.default_light_added {
        let defaults: Vec<_> = scene
            .world
            .query::<(hecs::Entity, &Name)>()
            .iter()
            .filter(|(_, n)| n.0 == DEFAULT_LIGHT_NAME)
            .map(|(e, _)| e)
            .collect();
        for e in defaults {
            let _ = scene.world.despawn(e);
        }
    }
    for (position, intensity, color) in parsed {
        scene.world.spawn((Transform::from_translation(position), PointLight { color, intensity, range: None }));
    }
    Ok(())
}
