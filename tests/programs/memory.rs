//! The memory budget as `raylit render` applies it: a frame whose size the budget cannot hold is a
//! usage error before the scene is loaded, and the figure the check uses,
//! `raylit::budget::FRAME_BYTES_PER_PIXEL`, covers what a frame really takes (peak resident memory
//! of the process at two frame sizes, from `--summary`).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_raylit");

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("raylit-memory-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn render(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN).arg("render").args(args).arg("-o").arg(dir.join("out.png")).arg("--summary").arg(dir.join("summary.json")).output().unwrap()
}

fn peak(dir: &Path, width: u32, height: u32, spp: u32) -> u64 {
    let o = render(dir, &["--width", &width.to_string(), "--height", &height.to_string(), "--spp", &spp.to_string(), "--threads", "2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    s["peak_memory_bytes"].as_u64().expect("this system reports peak memory")
}

#[test]
fn a_frame_the_budget_cannot_hold_is_refused_before_loading() {
    let dir = temp_dir("refused");
    // 65536 × 65536: more pixels than a frame may have.
    let o = render(&dir, &["--width", "65536", "--height", "65536"]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("more than a frame may have"));
    // 1000 × 1000 under a 1 MiB budget: named with the budget and the flag that sets it.
    let o = render(&dir, &["--width", "1000", "--height", "1000", "--max-memory", "1M", "no-such-scene.gltf"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--width 1000 --height 1000") && err.contains("1.0 MiB") && err.contains("--max-memory"), "{err}");
    assert!(!err.contains("no-such-scene"), "checked before the scene is read: {err}");
    assert!(!dir.join("out.png").exists());
    // The same frame with room for it renders.
    let o = render(&dir, &["--width", "100", "--height", "100", "--max-memory", "2M"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn the_bytes_per_pixel_the_budget_assumes_cover_a_frame_s_peak_memory() {
    let dir = temp_dir("per-pixel");
    // 256² and 1024² pixels: the difference in peak memory is what the extra pixels cost (the scene,
    // the BVH and the threads are the same in both).
    let small = peak(&dir, 256, 256, 1);
    let large = peak(&dir, 1024, 1024, 1);
    let large_spp = peak(&dir, 1024, 1024, 4);
    let pixels = (1024 * 1024 - 256 * 256) as f64;
    let per_pixel = large.saturating_sub(small) as f64 / pixels;
    let per_pixel_spp = large_spp.saturating_sub(small) as f64 / pixels;
    println!("peak memory per pixel: {per_pixel:.1} B at 1 sample, {per_pixel_spp:.1} B at 4");
    let assumed = raylit::budget::FRAME_BYTES_PER_PIXEL as f64;
    assert!(per_pixel > 8.0, "the frame's own buffers are measured: {per_pixel:.1} B per pixel");
    assert!(per_pixel.max(per_pixel_spp) <= assumed, "{per_pixel:.1} / {per_pixel_spp:.1} B per pixel, the budget assumes {assumed}");
}
