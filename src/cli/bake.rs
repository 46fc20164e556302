//! `raylit bake`: lightmaps (or vertex colours) of direct light and shadows, written to a folder.

use std::io::{IsTerminal, Write};
use std::ops::ControlFlow;

use raylit::bake::{bake_to_dir_with_progress, AmbientOcclusion, BakeKind, BakeMode, BakeSettings, Resolution, WriteOptions};
use raylit::import::LoadOptions;
use raylit::scene::load_scene;

use super::{BakeArgs, BakeKindArg, CliError};

pub fn run(args: BakeArgs) -> Result<(), CliError> {
    let resolution = match (args.resolution, args.texel_density) {
        (Some(_), Some(_)) => return Err(CliError::usage("give --resolution or --texel-density, not both")),
        (Some(n), None) => Resolution::Fixed(n),
        (None, Some(d)) if d > 0.0 && d.is_finite() => Resolution::TexelDensity { texels_per_metre: d, max: 4096 },
        (None, Some(_)) => return Err(CliError::usage("--texel-density must be a positive number")),
        (None, None) => Resolution::Fixed(256),
    };
    let scene_path = args.scene.scene.clone();
    let scene = load_scene(scene_path.as_deref(), &LoadOptions { scene: args.scene.scene_index }).map_err(CliError::failure)?;
    let settings = BakeSettings {
        resolution,
        supersample: args.supersample,
        dilation: args.dilate,
        kind: match args.kind {
            BakeKindArg::Irradiance => BakeKind::Irradiance,
            BakeKindArg::Radiance => BakeKind::Radiance,
        },
        ambient_occlusion: args.ao.map(|samples| AmbientOcclusion { samples, max_distance: args.ao_distance }),
        mode: if args.vertex { BakeMode::Vertex } else { BakeMode::LightmapOrVertex },
        falloff: args.falloff.into(),
        ..Default::default()
    };
    let options = WriteOptions { png_previews: args.previews, preview_exposure: 1.0, source_gltf: scene_path };
    let terminal = std::io::stderr().is_terminal();
    let mut progress = |p: raylit::bake::BakeProgress| {
        if terminal && p.samples_total > 0 {
            let share = p.samples_done as f64 / p.samples_total as f64;
            let filled = (share * 30.0) as usize;
            eprint!("\rbaking {} entities [{}{}] {:5.1}%", p.entities, "#".repeat(filled), " ".repeat(30 - filled.min(30)), 100.0 * share);
            let _ = std::io::stderr().flush();
        }
        ControlFlow::Continue(())
    };
    let summary = bake_to_dir_with_progress(&scene.world, &settings, &args.output, &options, &mut progress).map_err(CliError::failure)?;
    if terminal {
        eprintln!();
    }
    for w in &summary.output.warnings {
        eprintln!("warning: {w}");
    }
    for f in &summary.files {
        println!("wrote {}", f.display());
    }
    Ok(())
}
