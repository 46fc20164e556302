//! `raylit render`: load, render, write.

use std::time::Instant;

use raylit::import::LoadOptions;
use raylit::output::write_film;
use raylit::scene::{choose_camera, load_scene};
use raylit::glam::Vec3;
use raylit::import::{LoadedScene, DEFAULT_LIGHT_NAME};
use raylit::{render_frame, BvhCache, Falloff, Name, PointLight, RenderSettings, Transform};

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
