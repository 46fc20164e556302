//! `raylit pose`: the scene at one time as a static GLB.

use raylit::import::load_animations;
use raylit::pose::{pose_world, posed_glb};
use raylit::scene::load_scene;

use super::{CliError, PoseArgs};

pub fn run(args: PoseArgs) -> Result<(), CliError> {
    if !args.time.is_finite() {
        return Err(CliError::usage("--time must be a number of seconds"));
    }
    let glb = args.output.extension().is_some_and(|e| e.eq_ignore_ascii_case("glb"));
    if !glb {
        return Err(CliError::usage(format!("{}: the posed scene is written as a glTF binary: use a .glb name", args.output.display())));
    }
    let mut scene = load_scene(args.scene.scene.as_deref(), &args.scene.load_options()).map_err(CliError::failure)?;
    let animations = load_animations(&mut scene).map_err(CliError::failure)?;
    for w in &animations.warnings {
        eprintln!("raylit: warning: {w}");
    }
    let clip = animations.choose(args.animation.as_deref()).map_err(CliError::usage)?;
    pose_world(&mut scene.world, &animations, clip, args.time);
    let bytes = posed_glb(&scene.world);
    if let Some(dir) = args.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| CliError::failure(format!("{}: {e}", dir.display())))?;
    }
    raylit::output::atomic::write(&args.output, &bytes).map_err(|e| CliError::failure(format!("{}: {e}", args.output.display())))?;
    println!("wrote {}", args.output.display());
    Ok(())
}
