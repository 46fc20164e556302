//! `raylit render`: load, render, write.

use std::path::Path;
use std::time::{Duration, Instant};

use raylit::animation::{render_animated_frame, AnimationSet};
use raylit::import::load_animations;
use raylit::sequence::{clip_frames, parse_frames, render_sequence, OutputPattern, Sequence, SequenceOptions};
use raylit::shard::Shard;
use raylit::output::exposure::LogAverage;
use raylit::output::tonemap::ToneMap;
use raylit::output::{write_film_with, ImageFormat, ViewSettings};
use raylit::scene::{choose_camera, load_scene};
use raylit::glam::Vec3;
use raylit::import::{LoadedScene, DEFAULT_LIGHT_NAME};
use raylit::{BvhCache, Camera, Falloff, Name, PointLight, RenderSettings, Transform};

use super::interrupt::Interrupt;
use super::progress::FrameProgress;
use super::summary::Summary;
use super::{with_threads, CliError, FalloffArg, RenderArgs};

pub fn run(args: RenderArgs) -> Result<(), CliError> {
    // Installed first, so that a signal while the scene loads also ends the process cleanly.
    let interrupt = Interrupt::install()?;
    let start = Instant::now();
    let mut summary = None;
    let result = run_with(&args, &interrupt, &mut summary);
    // The summary says how the process ends, failures included.
    if let (Some(path), Some(s)) = (&args.summary, summary) {
        let code = result.as_ref().err().map_or(0, |e| e.code);
        let by = interrupt.received().filter(|&(_, c)| c == code).map(|(name, _)| name);
        if let Err(e) = s.write(path, code, by, start.elapsed().as_secs_f64()) {
            eprintln!("raylit: could not write the summary: {e}");
        }
    }
    result
}

fn run_with(args: &RenderArgs, interrupt: &Interrupt, summary: &mut Option<Summary>) -> Result<(), CliError> {
    if args.width == 0 || args.height == 0 {
        return Err(CliError::usage("--width and --height must be at least 1"));
    }
    if args.spp == 0 {
        return Err(CliError::usage("--spp must be at least 1"));
    }
    let pixels = u64::from(args.width) * u64::from(args.height);
    if pixels > raylit::MAX_PIXELS {
        return Err(CliError::usage(format!("--width {} --height {}: {pixels} pixels, more than a frame may have ({})", args.width, args.height, raylit::MAX_PIXELS)));
    }
    let budget = raylit::budget::MemoryBudget::with_limit(args.scene.max_memory);
    budget
        .check(pixels.saturating_mul(raylit::budget::FRAME_BYTES_PER_PIXEL))
        .map_err(|e| CliError::usage(format!("--width {} --height {}: a frame of {pixels} pixels {e}", args.width, args.height)))?;
    if !(args.fps.is_finite() && args.fps > 0.0) {
        return Err(CliError::usage("--fps must be a positive number"));
    }
    if !(args.exposure.is_finite() && args.exposure.abs() <= MAX_EXPOSURE) {
        return Err(CliError::usage(format!("--exposure must be a number of stops from -{MAX_EXPOSURE} to {MAX_EXPOSURE}")));
    }
    if !(args.refit_rebuild_ratio >= 0.0) {
        return Err(CliError::usage("--refit-rebuild-ratio must be 0 or more (inf: never rebuild)"));
    }
    // Frame lists and the output are checked before anything is loaded (`clip` needs the scene).
    let whole_clip = args.frames.as_deref().is_some_and(|f| matches!(f.trim(), "clip" | "all"));
    let listed = match &args.frames {
        Some(spec) if !whole_clip => Some(parse_frames(spec, args.step).map_err(CliError::usage)?),
        _ => None,
    };
    let shard = match &args.shard {
        Some(spec) => Some(Shard::parse(spec, |v| std::env::var(v).ok()).map_err(CliError::usage)?),
        None => None,
    };
    let pattern = OutputPattern::new(&args.output);
    let first_output = if args.frames.is_some() { pattern.path(listed.as_ref().map_or(0, |f| f[0])) } else { args.output.clone() };
    check_output(&first_output)?;
    let tone_map = ToneMap::from(args.tonemap);
    if tone_map != ToneMap::Clamp && matches!(ImageFormat::from_path(&args.output), Some(ImageFormat::Exr | ImageFormat::Hdr)) {
        eprintln!("raylit: warning: --tonemap {} has no effect on {}: EXR and HDR stay linear", tone_map.name(), args.output.display());
    }
    if args.frames.is_none() {
        *summary = Some(Summary::new(None, None));
    }

    let t_load = Instant::now();
    let options = args.scene.load_options();
    let path = args.scene.scene.as_deref();
    let mut scene = load_scene(path, &options).map_err(CliError::failure)?;
    for w in scene.report.load_warnings() {
        eprintln!("raylit: warning: {w}");
    }
    let animations = load_animations(&mut scene).map_err(CliError::failure)?;
    for w in &animations.warnings {
        eprintln!("raylit: warning: {w}");
    }
    let clip = animations.choose(args.animation.as_deref()).map_err(CliError::usage)?;
    refuse_overwriting_inputs(args, listed.as_deref(), &pattern, &scene.report.files_read)?;
    let duration = clip.map(|c| animations.clips[c].duration as f64);
    let load_time = t_load.elapsed();
    add_lights(&mut scene, &args.lights)?;
    let camera = match &args.camera {
        Some(c) => Some(choose_camera(&scene, c).map_err(CliError::usage)?),
        None => None,
    };
    check_camera(&scene, camera, path)?;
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
    if args.frames.is_none() {
        return single(args, &mut scene, &animations, clip, &settings, load_time, interrupt, summary);
    }
    let all = match listed {
        Some(frames) => frames,
        None => {
            let d = duration.ok_or_else(|| CliError::usage("--frames clip: the scene has no animation"))?;
            let frames = clip_frames(d, args.fps, args.looped)
                .ok_or_else(|| CliError::usage(format!("--frames clip: the clip is longer than {} frames at {} fps", raylit::sequence::MAX_FRAMES, args.fps)))?;
            frames.into_iter().step_by(args.step.max(1) as usize).collect()
        }
    };
    let loop_duration = match (args.looped, duration) {
        (true, Some(d)) if d > 0.0 => Some(d),
        (true, _) => {
            eprintln!("raylit: warning: --loop: the scene has no animation of positive duration; nothing is looped");
            None
        }
        _ => None,
    };
    if let (Some(d), None, Some(c)) = (duration, loop_duration, clip) {
        let past = all.iter().filter(|&&f| f as f64 / args.fps > d * (1.0 + 1e-9)).count();
        if past > 0 {
            let last = clip_frames(d, args.fps, false).and_then(|f| f.last().copied()).unwrap_or(0);
            eprintln!(
                "raylit: warning: {past} of the {} frames are past the end of animation '{}' ({d:.3} s: frames 0..{last} at {} fps) and repeat its last pose; --loop plays it again instead",
                all.len(),
                animations.clips[c].name,
                args.fps
            );
        }
    }
    let frames = match shard {
        Some(s) => s.frames(&all).to_vec(),
        None => all,
    };
    *summary = Some(Summary::new(shard, Some(frames.clone())));
    summary.as_mut().expect("set above").load_seconds = Some(load_time.as_secs_f64());
    if frames.is_empty() {
        println!("shard {}: no frames (the list has fewer frames than shards)", shard.map(|s| s.to_string()).unwrap_or_default());
        return Ok(());
    }
    let job = Job { frames: &frames, shard, loop_duration, pattern: &pattern };
    let summary = summary.as_mut().expect("set above");
    sequence(args, &mut scene, &animations, clip, &settings, &job, interrupt, summary)
}

/// An output that would replace a file the scene was read from (its glTF, a buffer, a texture) is
/// a usage error. For `--frames clip` the frames are not known yet: the pattern's frame 0 and a
/// pattern without `#` are checked.
fn refuse_overwriting_inputs(args: &RenderArgs, listed: Option<&[u32]>, pattern: &OutputPattern, inputs: &[std::path::PathBuf]) -> Result<(), CliError> {
    let refuse = |input: &Path| CliError::usage(format!("{}: the output would overwrite this input of the scene", input.display()));
    if args.frames.is_none() {
        return raylit::output::overwrites_input(&args.output, inputs).map_or(Ok(()), |i| Err(refuse(i)));
    }
    // Only inputs in the output's folder can be hit; each is matched against the frames' names.
    let frames = listed.map_or(vec![0], <[u32]>::to_vec);
    let dir = args.output.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let near: Vec<std::path::PathBuf> = dir.canonicalize().map_or_else(|_| Vec::new(), |d| inputs.iter().filter(|i| i.parent() == Some(d.as_path())).cloned().collect());
    if near.is_empty() {
        return Ok(());
    }
    for f in frames {
        if let Some(i) = raylit::output::overwrites_input(&pattern.path(f), &near) {
            return Err(refuse(i));
        }
    }
    Ok(())
}

/// The output's format must be known and its folder writable (created when missing): checked
/// before the scene is loaded, so that a typo costs nothing.
fn check_output(path: &Path) -> Result<(), CliError> {
    if ImageFormat::from_path(path).is_none() {
        return Err(CliError::usage(format!("{}: unknown image format (use .png, .exr or .hdr)", path.display())));
    }
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| CliError::usage(format!("{}: cannot create the output folder: {e}", dir.display())))?;
    let probe = raylit::output::atomic::temp_path(&dir.join("raylit-probe")).map_err(|e| CliError::usage(e.to_string()))?;
    std::fs::File::create(&probe).map_err(|e| CliError::usage(format!("{}: cannot write to the output folder: {e}", dir.display())))?;
    let _ = std::fs::remove_file(&probe);
    for stale in raylit::output::atomic::remove_stale(dir) {
        eprintln!("raylit: removed {}, left by a raylit process of this machine that ended before renaming it", stale.display());
    }
    Ok(())
}

/// A camera that can show nothing (see [`raylit::Camera::problem`]) is an error before the first
/// frame, naming the file and the camera; without `--camera` the one checked is the one rendered
/// through (the first camera entity).
fn check_camera(scene: &LoadedScene, chosen: Option<hecs::Entity>, path: Option<&Path>) -> Result<(), CliError> {
    let entity = raylit::render::view::camera_entity(&scene.world, chosen).ok().flatten();
    let problem = entity.and_then(|e| scene.world.get::<&Camera>(e).ok().and_then(|c| c.problem()).map(|why| (e, why)));
    let Some((entity, why)) = problem else { return Ok(()) };
    let (index, name) = scene.cameras.iter().enumerate().find(|(_, (e, _))| *e == entity).map_or((0, ""), |(i, (_, n))| (i, n.as_str()));
    let file = path.map_or_else(|| "the default scene".to_string(), |p| p.display().to_string());
    Err(CliError::failure(format!("{file}: camera {index} '{}': {why}", raylit::import::files::printable(name))))
}

/// One image at t = 0 (the first frame of the chosen animation, the rest pose when there is none).
#[allow(clippy::too_many_arguments)]
fn single(
    args: &RenderArgs,
    scene: &mut LoadedScene,
    animations: &AnimationSet,
    clip: Option<usize>,
    settings: &RenderSettings,
    load_time: Duration,
    interrupt: &Interrupt,
    summary: &mut Option<Summary>,
) -> Result<(), CliError> {
    let t_render = Instant::now();
    let (frame, anim) = with_threads(args.threads, || {
        render_animated_frame(&mut scene.world, animations, clip, 0.0, &mut BvhCache::default(), settings)
    })?
    .map_err(CliError::failure)?;
    let render_time = t_render.elapsed();
    if let Some((name, code)) = interrupt.received() {
        return Err(CliError { message: format!("interrupted by {name}: {} not written", args.output.display()), code });
    }
    let auto = args.auto_exposure.then(|| LogAverage::of(&frame).auto_ev());
    let t_out = Instant::now();
    write_film_with(&frame.film, &args.output, &view(args, auto)).map_err(CliError::failure)?;
    let out_time = t_out.elapsed();
    if let Some(s) = summary.as_mut() {
        s.image((render_time + out_time).as_secs_f64());
        s.load_seconds = Some(load_time.as_secs_f64());
    }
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

/// What a sequence run renders: its frames (this shard's), where, and how time runs.
struct Job<'a> {
    frames: &'a [u32],
    shard: Option<Shard>,
    loop_duration: Option<f64>,
    pattern: &'a OutputPattern,
}

/// Numbered frames. Exit status 1 when a frame failed, 128 + the signal when interrupted.
#[allow(clippy::too_many_arguments)]
fn sequence(
    args: &RenderArgs,
    scene: &mut LoadedScene,
    animations: &AnimationSet,
    clip: Option<usize>,
    settings: &RenderSettings,
    job: &Job<'_>,
    interrupt: &Interrupt,
    summary: &mut Summary,
) -> Result<(), CliError> {
    let frames = job.frames;
    let mut cache = BvhCache::default();
    let auto = if args.auto_exposure {
        let metered = with_threads(args.threads, || {
            Sequence { world: &mut scene.world, animations, clip, cache: &mut cache, settings }.auto_exposure()
        })?;
        Some(metered.map_err(CliError::failure)?)
    } else {
        None
    };
    let options = SequenceOptions { fps: args.fps, loop_duration: job.loop_duration, skip_existing: args.skip_existing, view: view(args, auto) };
    let mut progress = FrameProgress::new(frames.len(), args.stats);
    let outcome = with_threads(args.threads, || {
        progress.started(frames, job.shard, args.fps, job.loop_duration.is_some(), rayon::current_num_threads());
        let mut seq = Sequence { world: &mut scene.world, animations, clip, cache: &mut cache, settings };
        render_sequence(&mut seq, frames, job.pattern, &options, &interrupt.stop, |outcome| {
            progress.frame(outcome);
            summary.frame(outcome);
        })
    })?;
    progress.finish();
    summary.not_rendered = outcome.not_rendered.clone();
    if let Some((name, code)) = interrupt.received() {
        let list: Vec<String> = outcome.not_rendered.iter().map(u32::to_string).collect();
        let mut message = format!("interrupted by {name}: {} of {} frames not rendered ({})", list.len(), frames.len(), list.join(","));
        if !outcome.failed.is_empty() {
            message += &format!("; {} failed", outcome.failed.len());
        }
        return Err(CliError { message, code });
    }
    if outcome.complete() {
        return Ok(());
    }
    let mut message = format!("{} of {} frames failed:", outcome.failed.len(), frames.len());
    for (frame, path, error) in &outcome.failed {
        message += &format!("\n  frame {frame} ({}): {error}", path.display());
    }
    Err(CliError::failure(message))
}

/// Parses `X,Y,Z,I[,R,G,B]` into a position, an intensity and a colour.
pub fn parse_light(spec: &str) -> Result<(Vec3, f32, Vec3), CliError> {
    let bad = || CliError::usage(format!("--light '{spec}': expected X,Y,Z,INTENSITY[,R,G,B] (numbers)"));
    let v = super::finite_numbers(spec).filter(|v| v.len() == 4 || v.len() == 7).ok_or_else(bad)?;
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
