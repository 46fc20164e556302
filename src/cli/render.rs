//! `raylit render`: load, render, write.

use std::time::Instant;

use raylit::import::LoadOptions;
use raylit::output::write_film;
use raylit::scene::{choose_camera, load_scene};
use raylit::{render_frame, BvhCache, Falloff, RenderSettings};

use super::{with_threads, CliError, FalloffArg, RenderArgs};

pub fn run(args: RenderArgs) -> Result<(), CliError> {
    if args.width == 0 || args.height == 0 {
        return Err(CliError::usage("--width and --height must be at least 1"));
    }
    if args.spp == 0 {
        return Err(CliError::usage("--spp must be at least 1"));
    }
    let t_load = Instant::now();
    let options = LoadOptions { scene: args.scene.scene_index };
    let mut scene = load_scene(args.scene.scene.as_deref(), &options).map_err(CliError::failure)?;
    let load_time = t_load.elapsed();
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
        ..Default::default()
    };
    let t_render = Instant::now();
    let frame = with_threads(args.threads, || render_frame(&mut scene.world, &mut BvhCache::default(), &settings))?
        .map_err(CliError::failure)?;
    let render_time = t_render.elapsed();
    let t_out = Instant::now();
    write_film(&frame.film, &args.output).map_err(CliError::failure)?;
    let out_time = t_out.elapsed();
    if args.stats {
        let s = &frame.stats;
        let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
        eprintln!("load {:.1} ms | bvh build {:.1} ms | render {:.1} ms wall (thread time: ray gen {:.1}, primary {:.1}, shading {:.1}, shadow {:.1} ms) | output {:.1} ms",
            ms(load_time), ms(s.times.bvh_build), ms(render_time), ms(s.times.ray_generation), ms(s.times.primary), ms(s.times.shading), ms(s.times.shadow), ms(out_time));
        eprintln!("{} primary rays ({} hits), {} shadow rays ({} occluded)", s.primary_rays, s.primary_hits, s.shadow_rays, s.shadow_occluded);
    }
    println!("wrote {}", args.output.display());
    Ok(())
}
