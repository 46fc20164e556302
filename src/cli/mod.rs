//! Argument parsing and dispatch. Each subcommand lives in its own file.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};

mod info;
mod render;

#[derive(Parser, Debug)]
#[command(name = "raylit", version, about = "A data-oriented CPU ray tracer for glTF scenes (Phong lighting, shadow rays).")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render a glTF scene (or the built-in default scene) to an image.
    Render(RenderArgs),
    /// Describe a glTF scene: meshes, triangles, materials, lights, cameras, animations, bounds.
    Info(InfoArgs),
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum FalloffArg {
    /// KHR_lights_punctual: inverse square with the range window.
    InverseSquare,
    /// The lecture model: light intensity independent of distance.
    None,
}

/// Options shared by every command that loads a scene.
#[derive(Args, Debug, Clone)]
pub struct SceneArgs {
    /// glTF 2.0 file (.gltf or .glb); omitted: the built-in default scene.
    pub scene: Option<PathBuf>,
    /// Which glTF scene to load (default: the file's default scene).
    #[arg(long = "scene", value_name = "N")]
    pub scene_index: Option<usize>,
}

#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Output image; the extension picks the format (.png sRGB 8-bit, .exr linear f32, .hdr).
    #[arg(short = 'o', long = "output", default_value = "render.png")]
    pub output: PathBuf,
    #[arg(long, default_value_t = 1280)]
    pub width: u32,
    #[arg(long, default_value_t = 720)]
    pub height: u32,
    /// Samples per pixel (fixed pattern per pixel: deterministic).
    #[arg(long, default_value_t = 1)]
    pub spp: u32,
    /// Camera by name or index (glTF node order); default: the first camera, or an automatic framing.
    #[arg(long)]
    pub camera: Option<String>,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    #[arg(long, value_enum, default_value_t = FalloffArg::InverseSquare)]
    pub falloff: FalloffArg,
    /// Add a point light: `X,Y,Z,INTENSITY[,R,G,B]` (metres, candela, linear colour). Repeatable. When
    /// given, the default light raylit adds to scenes without lights is left out.
    #[arg(long = "light", value_name = "X,Y,Z,I[,R,G,B]", allow_hyphen_values = true)]
    pub lights: Vec<String>,
    /// Print per-stage timings.
    #[arg(long)]
    pub stats: bool,
}

#[derive(Args, Debug, Clone)]
pub struct InfoArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
}

/// An error on its way to the user: a message and the exit code.
pub struct CliError {
    pub message: String,
    pub code: u8,
}

impl CliError {
    pub fn failure(message: impl std::fmt::Display) -> Self {
        Self { message: message.to_string(), code: 1 }
    }
    pub fn usage(message: impl std::fmt::Display) -> Self {
        Self { message: message.to_string(), code: 2 }
    }
}

/// Runs `f` on a rayon pool of `threads` workers (default: one per core).
pub fn with_threads<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> Result<T, CliError> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        if n == 0 {
            return Err(CliError::usage("--threads must be at least 1"));
        }
        b = b.num_threads(n);
    }
    let pool = b.build().map_err(|e| CliError::failure(format!("could not start worker threads: {e}")))?;
    Ok(pool.install(f))
}

pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let result = match cli.command {
        // No subcommand: render the built-in default scene with the default settings.
        None => render::run(RenderArgs::parse_from_defaults()),
        Some(Command::Render(a)) => render::run(a),
        Some(Command::Info(a)) => info::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("raylit: {}", e.message);
            ExitCode::from(e.code)
        }
    }
}

impl RenderArgs {
    fn parse_from_defaults() -> Self {
        #[derive(Parser)]
        struct Wrapper {
            #[command(flatten)]
            args: RenderArgs,
        }
        Wrapper::parse_from(["raylit"]).args
    }
}
