//! `raylit info`: what a scene contains, as text or (`--json`) as data for submit scripts.

use raylit::import::load_animations;
use raylit::scene::{load_scene, DEFAULT_SCENE_NAME};
use raylit::sequence::clip_frames;
use serde_json::json;

use super::{CliError, InfoArgs};

pub fn run(args: InfoArgs) -> Result<(), CliError> {
    if args.json && !(args.fps.is_finite() && args.fps > 0.0) {
        return Err(CliError::usage("--fps must be a positive number"));
    }
    if args.time.is_some_and(|t| !t.is_finite()) {
        return Err(CliError::usage("--time must be a number of seconds"));
    }
    let options = args.scene.load_options();
    let mut scene = load_scene(args.scene.scene.as_deref(), &options).map_err(CliError::failure)?;
    let name = args.scene.scene.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| DEFAULT_SCENE_NAME.to_string());
    if !args.json {
        print!("{}", raylit::info::describe(&scene, &name));
        return Ok(());
    }
    let r = &scene.report;
    let vec = |v: raylit::glam::DVec3| json!([v.x, v.y, v.z]);
    let mut out = json!({
        "file": name,
        "meshes": r.meshes,
        "mesh_instances": r.mesh_instances,
        "primitives": r.primitives,
        "triangles": r.triangles,
        "scene_triangles": r.scene_triangles,
        "dropped_triangles": r.dropped_triangles,
        "welded_vertices": r.welded_vertices,
        "materials": r.materials,
        "textures": r.textures,
        "lights": {"point": r.lights.point, "spot": r.lights.spot, "directional": r.lights.directional, "default_light_added": r.default_light_added},
        "cameras": r.cameras.iter().map(|c| json!({"index": c.camera, "name": c.name, "type": c.kind, "node": c.node})).collect::<Vec<_>>(),
        "animations": r.animations.iter().enumerate().map(|(i, a)| json!({
            "index": i, "name": a.name, "duration": a.duration,
            "frames": clip_frames(a.duration as f64, args.fps, false).map(|f| f.len()),
            "loop_frames": clip_frames(a.duration as f64, args.fps, true).map(|f| f.len()),
        })).collect::<Vec<_>>(),
        "fps": args.fps,
        "bounds": r.bounds.map(|(lo, hi)| json!({"min": vec(lo), "max": vec(hi)})),
        "features": r.features,
        "extensions_used": r.extensions_used,
        "extensions_not_implemented": r.unimplemented_extensions,
        "warnings": r.warnings.iter().map(|w| w.to_string()).collect::<Vec<_>>(),
    });
    if let Some(t) = args.time {
        let animations = load_animations(&mut scene).map_err(CliError::failure)?;
        let clip = animations.choose(args.animation.as_deref()).map_err(CliError::usage)?;
        raylit::pose::pose_world(&mut scene.world, &animations, clip, t);
        out["time"] = json!(t);
        out["animation"] = json!(clip.map(|c| animations.clips[c].name.clone()));
        out["instances"] = json!(raylit::pose::instance_bounds(&scene.world)
            .into_iter()
            .map(|(name, source, lo, hi)| json!({
                "name": name,
                "source_node": source.map(|s| s.node),
                "source_primitive": source.map(|s| s.primitive),
                "min": vec(lo),
                "max": vec(hi),
            }))
            .collect::<Vec<_>>());
    }
    println!("{}", serde_json::to_string_pretty(&out).expect("a Value always serialises"));
    Ok(())
}
