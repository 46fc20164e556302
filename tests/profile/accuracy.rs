//! The accuracy report (`raylit::profile::accuracy`) on every suite scene: writes `target/accuracy/SCENE.csv`
//! and `SCENE.png`, prints the table and fails if a setting that cannot change the image did.
//! Timing work, so it is `#[ignore]`d: `cargo test --test profile accuracy -- --ignored --nocapture`.

use crate::common::*;
use raylit::profile::accuracy::{accuracy_report, AccuracyOptions};

#[test]
#[ignore]
fn accuracy_report_on_the_suite() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/accuracy");
    std::fs::create_dir_all(&dir).unwrap();
    let mut violations = Vec::new();
    for mut s in suite() {
        let options = AccuracyOptions::default();
        let r = accuracy_report(&mut s.world, &s.settings, &options).unwrap();
        r.write_csv(&dir.join(format!("{}.csv", s.name))).unwrap();
        r.write_plot(&dir.join(format!("{}.png", s.name))).unwrap();
        println!("\n{} ({}×{}, ground truth: f64 reference at {} spp, {:.3} s)", s.name, r.width, r.height, options.reference_spp, r.reference_time.as_secs_f64());
        println!("| setting | time ms | speed-up | RMSE | relMSE | max | ≥1 code | ≥8 codes | mean FLIP | shadow mism. | Δ base px |");
        println!("|---|---|---|---|---|---|---|---|---|---|---|");
        let front = r.pareto_front();
        for (i, row) in r.rows.iter().enumerate() {
            println!(
                "| {}{} | {:.2} | {:.1} | {:.2e} | {:.2e} | {:.2e} | {:.2}% | {:.2}% | {:.4} | {} | {} |",
                row.setting,
                if front.contains(&i) { " *" } else { "" },
                row.time.as_secs_f64() * 1e3,
                row.speedup,
                row.rmse,
                row.rel_mse,
                row.max_error,
                100.0 * row.share_off1,
                100.0 * row.share_off8,
                row.mean_flip,
                row.shadow_mismatch,
                row.diff_vs_base.map_or("-".to_string(), |d| d.to_string())
            );
        }
        violations.extend(r.violations.iter().map(|v| format!("{}: {v}", s.name)));
    }
    assert!(violations.is_empty(), "{violations:?}");
}
