//! `raylit info`: what a scene contains.

use raylit::import::LoadOptions;
use raylit::scene::{load_scene, DEFAULT_SCENE_NAME};

use super::{CliError, InfoArgs};

pub fn run(args: InfoArgs) -> Result<(), CliError> {
    let options = LoadOptions { scene: args.scene.scene_index };
    let scene = load_scene(args.scene.scene.as_deref(), &options).map_err(CliError::failure)?;
    let name = args.scene.scene.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| DEFAULT_SCENE_NAME.to_string());
    print!("{}", raylit::info::describe(&scene, &name));
    Ok(())
}
