//! Stress test 7: every trace path finds the same hits (triangle, instance and t, bit for bit) on every
//! suite scene; so does every BVH build preset and shadow-ray order, and switching `analyse_scene`'s
//! exact skips off, and one thread against several (images bit-identical too).

use raylit::profile::accuracy::trace_paths;
use crate::common::*;
use raylit_systems::*;

/// Every `TracePath` variant. **Add `TracePath::Packet` here when the packet path lands**; the
/// exhaustive match below stops compiling until the list is updated.
fn same_hits(a: &FrameOutput, b: &FrameOutput) -> usize {
    a.first_hits
        .iter()
        .zip(&b.first_hits)
        .filter(|(x, y)| x.instance != y.instance || x.triangle != y.triangle || x.t.to_bits() != y.t.to_bits())
        .count()
}

/// Pass: 0 pixels whose first hit or film value differs from the default configuration.
#[test]
fn every_path_preset_and_shadow_order_finds_identical_hits() {
    println!("stress_trace_paths (7): pixels with a different hit / film value (criterion: 0 / 0)");
    let mut total = 0;
    for mut s in suite() {
        let base = s.render();
        let mut line = format!("  {:<20}", s.name);
        let mut configs = Vec::new();
        for path in trace_paths() {
            configs.push((format!("{path:?}"), RenderSettings { path, ..s.settings.clone() }));
        }
        for preset in BuildPreset::ALL {
            configs.push((preset.name().to_string(), RenderSettings { build_preset: preset, ..s.settings.clone() }));
        }
        for order in ShadowOrder::ALL {
            configs.push((format!("{order:?}"), RenderSettings { shadow_order: order, ..s.settings.clone() }));
        }
        configs.push(("no skips".into(), RenderSettings { skips: FeatureSkips::NONE, ..s.settings.clone() }));
        configs.push(("1 thread".into(), s.settings.clone()));
        for (name, settings) in configs {
            let saved = std::mem::replace(&mut s.settings, settings);
            let out = if name == "1 thread" {
                rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap().install(|| s.render())
            } else {
                s.render()
            };
            s.settings = saved;
            let hits = same_hits(&base, &out);
            let film = base.film.pixels.iter().zip(&out.film.pixels).filter(|(a, b)| a != b).count();
            line += &format!("  {name}: {hits}/{film}");
            total += hits + film;
        }
        println!("{line}");
    }
    assert_eq!(total, 0);
}
