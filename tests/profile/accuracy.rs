//! The accuracy report (`raylit::profile::accuracy`) on every suite scene: writes `target/accuracy/SCENE.csv`
//! and `SCENE.svg`, prints the table and fails if a setting that cannot change the image did.
//! Timing work, so it is `#[ignore]`d: `cargo test --release --test profile accuracy -- --ignored --nocapture`.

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
        std::fs::write(dir.join(format!("{}.svg", s.name)), r.plot_svg()).unwrap();
        let mut table = Vec::new();
        r.write_table_to(&mut table).unwrap();
        println!("\n{}: {}", s.name, String::from_utf8_lossy(&table));
        violations.extend(r.violations.iter().map(|v| format!("{}: {v}", s.name)));
    }
    assert!(violations.is_empty(), "{violations:?}");
}
