//! Argument parsing and dispatch. Each subcommand lives in its own file.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};
use raylit_systems::accel::packet::{Isa, Tuning};
use raylit_systems::BuildPreset;

mod accuracy;
mod bake;
mod info;
mod interrupt;
mod profile;
mod profile_rays;
mod pose;
mod progress;
mod render;
mod summary;

/// The exit statuses, printed under `--help` (docs/cli.md has the full table).
const EXIT_STATUS: &str = "Exit status: 0 success (render --frames: every frame of the shard on disk); 1 failure (a frame \
failed, a scene could not be read, a cross-check failed; the message names the file); 2 usage error (before loading \
where possible); 130 / 143 render or bake interrupted by SIGINT / SIGTERM (the frame in flight finished, nothing partial left).";

#[derive(Parser, Debug)]
#[command(name = "raylit", version, about = "A data-oriented CPU ray tracer for glTF scenes (Phong lighting, shadow rays).", after_help = EXIT_STATUS)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render a glTF scene (or the built-in default scene) to an image.
    #[command(after_help = EXIT_STATUS)]
    Render(RenderArgs),
    /// Describe a glTF scene: meshes, triangles, materials, lights, cameras, animations, bounds.
    Info(InfoArgs),
    /// Trace the same frame one ray at a time and in SIMD packets; report where the time goes.
    Profile(ProfileArgs),
    /// Trace a ray file (another tracer's rays) one ray at a time and in SIMD packets; compare the
    /// answers with each other and with that tracer's.
    ProfileRays(ProfileRaysArgs),
    /// Run time against error: a grid of settings compared with the f64 reference renderer.
    Accuracy(AccuracyArgs),
    /// Bake light and shadows (direct; with --bounces, bounce light too) into lightmaps (EXR) or vertex colours.
    Bake(BakeArgs),
    /// Write the scene as raylit renders it at one time (animation, skins and morph targets applied)
    /// as a static glTF binary, for any viewer or tool to compare with.
    Pose(PoseArgs),
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum FalloffArg {
    /// KHR_lights_punctual: inverse square with the range window.
    InverseSquare,
    /// The lecture model: light intensity independent of distance.
    None,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ToneMapArg {
    /// Clip each channel at 1 (what raylit has always written).
    Clamp,
    /// Khronos PBR Neutral: base colours kept, highlights compressed and desaturated.
    KhrPbrNeutral,
    /// AgX (Blender's default view), polynomial approximation: a filmic curve over 16.5 stops.
    Agx,
}

impl From<ToneMapArg> for raylit::output::tonemap::ToneMap {
    fn from(t: ToneMapArg) -> Self {
        use raylit::output::tonemap::ToneMap;
        match t {
            ToneMapArg::Clamp => ToneMap::Clamp,
            ToneMapArg::KhrPbrNeutral => ToneMap::KhrPbrNeutral,
            ToneMapArg::Agx => ToneMap::Agx,
        }
    }
}

/// Options shared by every command that loads a scene.
#[derive(Args, Debug, Clone)]
pub struct SceneArgs {
    /// glTF 2.0 file (.gltf or .glb); omitted: the built-in default scene.
    pub scene: Option<PathBuf>,
    /// Which glTF scene to load (default: the file's default scene).
    #[arg(long = "scene", value_name = "N")]
    pub scene_index: Option<usize>,
    /// Let the scene's buffer and image URIs read files in DIR too (repeatable). By default only
    /// files inside the scene's own folder are read (docs/cli.md, "Which files a scene may read").
    #[arg(long = "allow-path", value_name = "DIR")]
    pub allow_paths: Vec<PathBuf>,
    /// Memory budget for what the scene file and the flags ask for (decoded textures, the frame),
    /// checked before allocating: a size such as 512M or 8G. Default: half of physical memory.
    #[arg(long = "max-memory", value_name = "SIZE", value_parser = raylit::budget::parse_size)]
    pub max_memory: Option<u64>,
}

impl SceneArgs {
    pub fn load_options(&self) -> raylit::import::LoadOptions {
        raylit::import::LoadOptions {
            scene: self.scene_index,
            allow_paths: self.allow_paths.clone(),
            max_memory: self.max_memory,
            keep_duplicate_vertices: false,
        }
    }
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
    /// Start shadow rays at the flat triangle's hit point instead of the point lifted onto the smooth
    /// surface the vertex normals describe (the shadow-terminator fix, Hanika 2021; on by default).
    #[arg(long = "no-terminator-fix")]
    pub no_terminator_fix: bool,
    /// Add a point light: `X,Y,Z,INTENSITY[,R,G,B]` (metres, candela, linear colour). Repeatable. When
    /// given, the default light raylit adds to scenes without lights is left out.
    #[arg(long = "light", value_name = "X,Y,Z,I[,R,G,B]", allow_hyphen_values = true)]
    pub lights: Vec<String>,
    /// Print per-stage timings (with --frames: one line per frame on stderr).
    #[arg(long)]
    pub stats: bool,
    /// Render an animation as numbered frames: `START..END` (inclusive), single frames and ranges
    /// separated by commas (`1,5,10..20`), or `clip` (also `all`): every frame of the chosen
    /// animation, 0 to its duration. Frame N is at N / fps seconds. `-o` becomes a pattern: each
    /// run of `#` is the zero-padded frame number (`out/frame_####.png`); without `#`, `_####` is
    /// added before the extension.
    #[arg(long, value_name = "LIST")]
    pub frames: Option<String>,
    /// With --frames: render only the I-th (from 0) of N contiguous, nearly equal chunks of the frame
    /// list. `auto/N` reads I from the array scheduler's variable: SLURM_ARRAY_TASK_ID,
    /// JOB_COMPLETION_INDEX (Kubernetes), AWS_BATCH_JOB_ARRAY_INDEX, SGE_TASK_ID (minus 1) or
    /// PBS_ARRAY_INDEX, the first that is set.
    #[arg(long, value_name = "I/N|auto/N", requires = "frames")]
    pub shard: Option<String>,
    /// With --frames: play the animation in a loop (frame time modulo the clip's duration) instead
    /// of holding its last pose past the end.
    #[arg(long = "loop", requires = "frames")]
    pub looped: bool,
    /// Write a JSON summary here when the process ends: frames written, skipped, failed (with
    /// reasons) and not rendered, seconds per frame, peak memory, the exit code (docs/cli.md).
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
    /// With --frames: take every Nth frame of each range.
    #[arg(long, value_name = "N", default_value_t = 1, requires = "frames")]
    pub step: u32,
    /// Frames per second of the sequence (frame N is at N / fps seconds).
    #[arg(long, value_name = "F", default_value_t = 24.0)]
    pub fps: f64,
    /// Which animation to play, by name or index (`raylit info` lists them); default: the first.
    #[arg(long, value_name = "NAME|INDEX")]
    pub animation: Option<String>,
    /// With --frames: a skinned or morphed mesh's refitted BVH is rebuilt once its SAH cost exceeds R
    /// times its cost at the last build (0: rebuild every frame; inf: refit forever). Never changes
    /// the image; `raylit accuracy --sequence` times the choices.
    #[arg(long, value_name = "R", default_value_t = raylit::DEFAULT_REFIT_REBUILD_RATIO, requires = "frames", allow_hyphen_values = true)]
    pub refit_rebuild_ratio: f32,
    /// With --frames: leave frames that already exist alone (resume an interrupted run).
    #[arg(long, requires = "frames")]
    pub skip_existing: bool,
    /// Exposure in stops: linear radiance × 2^EV before the tone map, in every format (EXR and HDR
    /// too; at the default 0 they hold the film as rendered). With --auto-exposure: added to the
    /// automatic EV.
    #[arg(long, value_name = "EV", default_value_t = 0.0, allow_hyphen_values = true)]
    pub exposure: f32,
    /// Tone map for PNG output (EXR and HDR are never tone mapped: they stay linear).
    #[arg(long, value_enum, value_name = "MAP", default_value_t = ToneMapArg::Clamp)]
    pub tonemap: ToneMapArg,
    /// Pick the exposure from the frame: 0.18 over the log-average luminance of the pixels that hit
    /// geometry (docs/cli.md). With --frames: one EV for the whole sequence, metered on 9 small frames
    /// spread over the clip, the same whichever frames are rendered.
    #[arg(long)]
    pub auto_exposure: bool,
}

#[derive(Args, Debug, Clone)]
pub struct ProfileArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    #[arg(long, default_value_t = 1024)]
    pub width: u32,
    #[arg(long, default_value_t = 768)]
    pub height: u32,
    #[arg(long)]
    pub camera: Option<String>,
    #[command(flatten)]
    pub tracer: TracerArgs,
    #[arg(long, value_enum, default_value_t = FalloffArg::InverseSquare)]
    pub falloff: FalloffArg,
    /// Start shadow rays at the flat triangle's hit point instead of the point lifted onto the smooth
    /// surface the vertex normals describe (the shadow-terminator fix, Hanika 2021; on by default).
    #[arg(long = "no-terminator-fix")]
    pub no_terminator_fix: bool,
    /// Write the report as JSON here, with heat maps of nodes visited per pixel beside it.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Also write the frame's rays, in world coordinates and in raylit's packets, to
    /// `PREFIX.primary.rays` and `PREFIX.shadow.rays` (the peers' format), for another tracer or
    /// `raylit profile-rays`.
    #[arg(long, value_name = "PREFIX")]
    pub dump_rays: Option<PathBuf>,
    /// Edge of the square screen tiles, the unit of parallel work (1 to 256). It decides the order
    /// of the rays (and so of `--dump-rays` files), never the image.
    #[arg(long, value_name = "N", default_value_t = raylit::RenderSettings::default().tile_size)]
    pub tile_size: u32,
}

/// The settings both profilers take: threads, timing passes, and the tracer's trade-offs.
#[derive(Args, Debug, Clone)]
pub struct TracerArgs {
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Timed rounds; medians and spreads are reported.
    #[arg(long, default_value_t = 3)]
    pub repeat: u32,
    /// Packets hand their lanes to single rays below this many active lanes (1: never).
    #[arg(long, default_value_t = raylit_systems::accel::packet::FALLBACK_LANES)]
    pub fallback_below: u32,
    /// Test every leaf triangle against all of a packet's lanes, never K / 4 lanes × 4 triangles at a
    /// time (to see what the grouped test saves).
    #[arg(long)]
    pub no_grouped_leaves: bool,
    /// Packet instruction set (and so width K): scalar, sse2, avx2, avx512f or neon (default: the
    /// widest this CPU has; one it lacks is refused).
    #[arg(long)]
    pub isa: Option<String>,
    /// BVH build preset: fastest, fast, medium or slow.
    #[arg(long, default_value = "medium")]
    pub bvh: String,
}

#[derive(Args, Debug, Clone)]
pub struct ProfileRaysArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Ray file to trace (the peers' format: `embree_bench --dump-rays P` writes `P.primary.rays` and
    /// `P.shadow.rays`).
    #[arg(long, value_name = "FILE")]
    pub rays: PathBuf,
    /// Another tracer's answers for the same rays (`P.primary.hits`, `P.shadow.hits`), to compare with.
    #[arg(long, value_name = "FILE")]
    pub hits: Option<PathBuf>,
    /// Ask whether anything is hit (shadow rays), not for the closest hit.
    #[arg(long)]
    pub occlusion: bool,
    /// Packets from: `slots` (the file's runs of K slots, holes as inactive lanes), `compact` (each
    /// 256-slot job's rays without the holes), `grouped` (those grouped by direction octant and
    /// origin) or `adaptive` (file order where consecutive origins are close, else grouped: what the
    /// renderer does with shadow rays).
    #[arg(long, default_value = "slots")]
    pub order: String,
    #[command(flatten)]
    pub tracer: TracerArgs,
    /// Write the report as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

#[derive(Args, Debug, Clone)]
pub struct AccuracyArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    #[arg(long, default_value_t = 320)]
    pub width: u32,
    #[arg(long, default_value_t = 240)]
    pub height: u32,
    #[arg(long)]
    pub camera: Option<String>,
    #[arg(long, value_enum, default_value_t = FalloffArg::InverseSquare)]
    pub falloff: FalloffArg,
    /// Samples-per-pixel levels of the grid, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [1u32, 4, 16])]
    pub spp: Vec<u32>,
    /// Samples per pixel of the converged image the total error is measured against (f64 reference).
    #[arg(long, default_value_t = 64)]
    pub converged_spp: u32,
    /// Each timed sample renders frames until it lasts this long (milliseconds).
    #[arg(long, default_value_t = 100)]
    pub min_sample_ms: u64,
    /// Passes of interleaved timing before the spread may stop it.
    #[arg(long, default_value_t = 5)]
    pub min_passes: usize,
    /// Stop timing once every setting's spread (half the interquartile range over the median) is
    /// at most this.
    #[arg(long, default_value_t = 0.02)]
    pub target_spread: f64,
    /// Stop timing after this many seconds (once --min-passes are done), spread reached or not.
    #[arg(long, default_value_t = 120.0)]
    pub time_budget: f64,
    /// Print the fastest setting whose total error is within --max-flip and/or --max-rmse.
    #[arg(long)]
    pub recommend: bool,
    /// Error budget for --recommend: mean FLIP against the converged image.
    #[arg(long)]
    pub max_flip: Option<f64>,
    /// Error budget for --recommend: RMSE (linear radiance) against the converged image.
    #[arg(long)]
    pub max_rmse: Option<f64>,
    /// Folder for accuracy.csv, accuracy.svg and the FLIP maps in flip/ (with --sequence:
    /// accuracy-sequence.csv).
    #[arg(short = 'o', long = "output", default_value = "accuracy")]
    pub output: PathBuf,
    /// Instead of the still frame's grid, time the refit-vs-rebuild ratios of skinned and morphed
    /// meshes over an animated sequence (BVH quality against build time per frame).
    #[arg(long)]
    pub sequence: bool,
    /// With --sequence: the animation played, by name or index; default: the first.
    #[arg(long, value_name = "NAME|INDEX", requires = "sequence")]
    pub animation: Option<String>,
    /// With --sequence: frames 0..N-1 of the clip.
    #[arg(long, value_name = "N", default_value_t = 48, requires = "sequence")]
    pub sequence_frames: u32,
    /// With --sequence: frames per second (frame N is at N / fps seconds).
    #[arg(long, value_name = "F", default_value_t = 24.0, requires = "sequence")]
    pub fps: f64,
    /// With --sequence: the refit-rebuild ratios compared, comma-separated (0: rebuild every frame,
    /// inf: never); the default ratio is always included.
    #[arg(long, value_delimiter = ',', default_values_t = [0.0f32, 1.1, 1.25, 1.5, 2.0, 4.0, f32::INFINITY], requires = "sequence")]
    pub refit_ratios: Vec<f32>,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum BakeKindArg {
    /// Light arriving at the surface, without albedo.
    Irradiance,
    /// Light leaving the surface: diffuse albedo × irradiance + ambient + emission.
    Radiance,
}

#[derive(Args, Debug, Clone)]
pub struct BakeArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Output folder (atlas pages or per-instance maps as EXR, a GLB showing the bake, manifest.json).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// Atlas page edge in texels: every instance gets a rectangle on a shared page, over lightmap UVs
    /// generated where a mesh has no usable TEXCOORD_1 (the default way, with 1024).
    #[arg(long, value_name = "TEXELS", default_value_t = 1024)]
    pub atlas: u32,
    /// Texels per metre in the atlas, on as many pages as needed (default: the highest density that
    /// fits one page).
    #[arg(long = "atlas-density", value_name = "D", conflicts_with_all = ["resolution", "texel_density"])]
    pub atlas_density: Option<f32>,
    /// Empty texels around each atlas chart.
    #[arg(long, value_name = "TEXELS", default_value_t = 2)]
    pub padding: u32,
    /// Generate lightmap UVs for every mesh, even those with a usable TEXCOORD_1.
    #[arg(long, conflicts_with_all = ["resolution", "texel_density"])]
    pub unwrap: bool,
    /// One N×N map per instance over its own TEXCOORD_1 instead of an atlas (instances without usable
    /// lightmap UVs are baked per vertex).
    #[arg(long, value_name = "N")]
    pub resolution: Option<u32>,
    /// One map per instance over its TEXCOORD_1, sized at this many texels per metre.
    #[arg(long = "texel-density", value_name = "D")]
    pub texel_density: Option<f32>,
    /// n×n samples per texel.
    #[arg(long, default_value_t = 1)]
    pub supersample: u32,
    /// Texels to extend charts outward by.
    #[arg(long, default_value_t = 2)]
    pub dilate: u32,
    #[arg(long, value_enum, default_value_t = BakeKindArg::Irradiance)]
    pub kind: BakeKindArg,
    /// Ambient occlusion with this many hemisphere rays per sample.
    #[arg(long)]
    pub ao: Option<u32>,
    /// Metres an AO ray must travel unblocked.
    #[arg(long = "ao-distance", default_value_t = 1.0)]
    pub ao_distance: f32,
    /// Add the scene's ambient light to the baked values (off: an engine adds its own at run time).
    #[arg(long)]
    pub ambient: bool,
    /// Bounce light: diffuse light off other surfaces, emissive surfaces and the sky, with up to N
    /// reflections (0: direct light only).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub bounces: u32,
    /// With --bounces: paths per sample point (noise falls as 1/√N).
    #[arg(long = "bounce-samples", value_name = "N", default_value_t = 64)]
    pub bounce_samples: u32,
    /// With --bounces: filter the bounce light of lightmaps in texel space (edge-avoiding, guided by
    /// position and normal, never across UV charts; direct light is not filtered).
    #[arg(long)]
    pub denoise: bool,
    /// With --bounces: the sky's colour `R,G,B` (linear; a plane open to the sky receives this much).
    #[arg(long, value_name = "R,G,B", default_value = "0,0,0")]
    pub sky: String,
    /// With --bounces: an equirectangular environment map (.hdr, .exr, or an 8-bit image taken as
    /// sRGB) that paths leaving the scene see instead of --sky; the image's centre looks along −Z,
    /// its top straight up (+Y).
    #[arg(long, value_name = "FILE")]
    pub environment: Option<PathBuf>,
    /// Worker threads (default: one per core); the result does not depend on it.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Directional lightmaps: also write each lightmap's dominant light direction and
    /// directionality (`<map>.direction.exr`), to relight normal-mapped surfaces.
    #[arg(long, conflicts_with = "vertex")]
    pub directional: bool,
    /// Shadow mask for mixed lighting: also write the visibility of the scene's first four lights,
    /// one per RGBA channel (`<map>.shadowmask.exr`; the manifest names the lights).
    #[arg(long = "shadow-mask", conflicts_with = "vertex")]
    pub shadow_mask: bool,
    /// Bake per-vertex colours (written into a copy of the glTF as _BAKED_LIGHT).
    #[arg(long)]
    pub vertex: bool,
    /// With --vertex: also write the light as COLOR_0, which viewers show (multiplied into the base colour).
    #[arg(long = "vertex-color", requires = "vertex")]
    pub vertex_color: bool,
    /// Also write PNG previews.
    #[arg(long)]
    pub previews: bool,
    #[arg(long, value_enum, default_value_t = FalloffArg::InverseSquare)]
    pub falloff: FalloffArg,
    /// Start shadow rays at the flat triangle's hit point instead of the point lifted onto the smooth
    /// surface the vertex normals describe (the shadow-terminator fix, Hanika 2021; on by default).
    #[arg(long = "no-terminator-fix")]
    pub no_terminator_fix: bool,
    /// Also bake light probes (L2 spherical harmonics, probes.json + probes.bin) at the cell centres
    /// of an NX×NY×NZ grid over the scene's bounds.
    #[arg(long = "probe-grid", value_name = "NX,NY,NZ", conflicts_with = "probe_points")]
    pub probe_grid: Option<String>,
    /// Also bake light probes at the points of FILE: a JSON array of [x, y, z] (world space, metres).
    #[arg(long = "probe-points", value_name = "FILE")]
    pub probe_points: Option<PathBuf>,
    /// With --probe-grid or --probe-points: sample directions per probe.
    #[arg(long = "probe-samples", value_name = "N", default_value_t = 256)]
    pub probe_samples: u32,
    /// Leave the texels along UV seams as baked (by default they are stitched, least squares, so that
    /// bilinear lookups on the two sides of a seam agree).
    #[arg(long = "no-seam-stitch")]
    pub no_seam_stitch: bool,
}

#[derive(Args, Debug, Clone)]
pub struct InfoArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Print machine-readable JSON (docs/cli.md lists the keys).
    #[arg(long)]
    pub json: bool,
    /// With --json: frame counts of the animations at this frame rate.
    #[arg(long, value_name = "F", default_value_t = 24.0, requires = "json")]
    pub fps: f64,
    /// With --json: also the world-space bounds of every mesh instance at T seconds of the animation.
    #[arg(long, value_name = "T", requires = "json", allow_hyphen_values = true)]
    pub time: Option<f32>,
    /// With --time: the animation played, by name or index; default: the first.
    #[arg(long, value_name = "NAME|INDEX", requires = "time")]
    pub animation: Option<String>,
}

#[derive(Args, Debug, Clone)]
pub struct PoseArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Seconds into the animation (clamped to the clip as a render is).
    #[arg(long, value_name = "T", default_value_t = 0.0, allow_hyphen_values = true)]
    pub time: f32,
    /// The animation played, by name or index; default: the first.
    #[arg(long, value_name = "NAME|INDEX")]
    pub animation: Option<String>,
    /// Output file (.glb).
    #[arg(short = 'o', long = "output", default_value = "posed.glb")]
    pub output: PathBuf,
}

impl From<FalloffArg> for raylit::Falloff {
    fn from(f: FalloffArg) -> Self {
        match f {
            FalloffArg::InverseSquare => raylit::Falloff::InverseSquare,
            FalloffArg::None => raylit::Falloff::None,
        }
    }
}

/// The camera `--camera` names, or `None` (first camera / automatic framing).
pub fn camera_entity(scene: &raylit::import::LoadedScene, wanted: Option<&str>) -> Result<Option<hecs::Entity>, CliError> {
    match wanted {
        Some(c) => Ok(Some(raylit::scene::choose_camera(scene, c).map_err(CliError::usage)?)),
        None => Ok(None),
    }
}

impl TracerArgs {
    /// The packet instruction set (`None`: the widest this CPU has), the packet tuning and the BVH
    /// preset these arguments ask for; usage errors for names that are not known or not available.
    pub fn parse(&self) -> Result<(Option<Isa>, Tuning, BuildPreset), CliError> {
        let preset = BuildPreset::ALL.into_iter().find(|p| p.name() == self.bvh).ok_or_else(|| {
            CliError::usage(format!("--bvh {}: not one of {}", self.bvh, BuildPreset::ALL.map(|p| p.name()).join(", ")))
        })?;
        let isa = match self.isa.as_deref() {
            None => None,
            Some(name) => {
                let isa = Isa::ALL.into_iter().find(|i| i.name() == name).ok_or_else(|| {
                    CliError::usage(format!("--isa {name}: not one of {}", Isa::ALL.map(|i| i.name()).join(", ")))
                })?;
                if !isa.is_available() {
                    return Err(CliError::usage(format!("--isa {name}: this CPU does not have it")));
                }
                Some(isa)
            }
        };
        if self.fallback_below == 0 {
            return Err(CliError::usage("--fallback-below must be at least 1"));
        }
        if self.repeat == 0 {
            return Err(CliError::usage("--repeat must be at least 1"));
        }
        if self.threads == Some(0) {
            return Err(CliError::usage("--threads must be at least 1"));
        }
        Ok((isa, Tuning { fallback_below: self.fallback_below, grouped_leaves: !self.no_grouped_leaves }, preset))
    }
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

/// Runs `f` on a rayon pool of `--threads` workers (default: one per core), [`raylit::threads`].
pub fn with_threads<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> Result<T, CliError> {
    if threads == Some(0) {
        return Err(CliError::usage("--threads must be at least 1"));
    }
    raylit::threads::install(threads, f).map_err(|e| CliError::failure(format!("could not start worker threads: {e}")))
}

pub fn main() -> ExitCode {
    // Printing to a pipe the reader has closed (`raylit profile … | head`) ends the process quietly,
    // as other command-line tools do, instead of panicking in `println!`. Files are written through a
    // temporary name and a rename, so this never leaves a partly written output.
    #[cfg(unix)]
    // SAFETY: restoring the default action of a signal, before any thread is started.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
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
        Some(Command::Profile(a)) => profile::run(a),
        Some(Command::ProfileRays(a)) => profile_rays::run(a),
        Some(Command::Accuracy(a)) => accuracy::run(a),
        Some(Command::Bake(a)) => bake::run(a),
        Some(Command::Pose(a)) => pose::run(a),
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

/// The comma-separated numbers of a flag's value (`1, 2.5,3`), or `None` unless every one is a
/// finite number.
pub(crate) fn finite_numbers(spec: &str) -> Option<Vec<f32>> {
    spec.split(',').map(|v| v.trim().parse::<f32>().ok().filter(|x| x.is_finite())).collect()
}
