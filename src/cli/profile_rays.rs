//! `raylit profile-rays`: another tracer's rays traced one at a time and in SIMD packets, with the
//! answers compared.

use raylit::profile::ProfileOptions;
use raylit::profile::rays::{profile_rays, ProfileRaysError, Query, SlotOrder};
use raylit::profile::ray_file::{read_hits, read_rays};
use raylit::scene::load_scene;

use super::{CliError, ProfileRaysArgs};

pub fn run(args: ProfileRaysArgs) -> Result<(), CliError> {
    let (isa, tuning, preset) = args.tracer.parse()?;
    let order = SlotOrder::ALL.into_iter().find(|o| o.name() == args.order).ok_or_else(|| {
        CliError::usage(format!("--order {}: not one of {}", args.order, SlotOrder::ALL.map(|o| o.name()).join(", ")))
    })?;
    let rays = read_rays(&args.rays).map_err(CliError::failure)?;
    let reference = args.hits.as_deref().map(read_hits).transpose().map_err(CliError::failure)?;
    let mut scene = load_scene(args.scene.scene.as_deref(), &args.scene.load_options()).map_err(CliError::failure)?;
    let query = if args.occlusion { Query::Occlusion } else { Query::Closest };
    let options = ProfileOptions { threads: args.tracer.threads, repeat: args.tracer.repeat, tuning, isa };
    let hits_name = || args.hits.as_deref().map(|p| p.display().to_string()).unwrap_or_default();
    let report = profile_rays(&mut scene.world, &rays, query, order, reference.as_ref(), preset, &options).map_err(|e| match e {
        ProfileRaysError::Kind { reference: Query::Occlusion, .. } => {
            CliError::usage(format!("{}: holds occlusion answers; add --occlusion", hits_name()))
        }
        ProfileRaysError::Kind { .. } => CliError::usage(format!("{}: holds closest-hit answers; leave out --occlusion", hits_name())),
        e => CliError::failure(format!("{}: {e} ({})", hits_name(), args.rays.display())),
    })?;
    println!("{report}");
    if let Some(path) = &args.json {
        raylit::output::atomic::write(path, report.to_json().as_bytes()).map_err(|e| CliError::failure(format!("{}: could not write: {e}", path.display())))?;
        println!("wrote {}", path.display());
    }
    if !report.paths_identical {
        return Err(CliError::failure("the single-ray and packet answers differ: this is a bug, please report it"));
    }
    Ok(())
}
