//! `raylit render --exposure / --tonemap / --auto-exposure` as a user runs them: exposure scales the
//! linear film exactly, the default tone map writes the bytes raylit always wrote, EXR is never tone
//! mapped, and a sequence has one automatic EV whichever frames a machine renders.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn raylit(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_raylit")).args(args).output().expect("raylit runs")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("raylit-exposure-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Renders the default scene at 64×48 to `out` with `extra` flags; panics on failure.
fn render_default(out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["render", "-o", out.to_str().unwrap(), "--width", "64", "--height", "48"];
    args.extend_from_slice(extra);
    let o = raylit(&args);
    assert!(o.status.success(), "{extra:?}: {}", stderr(&o));
    o
}

fn exr(path: &Path) -> Vec<f32> {
    image::open(path).unwrap().to_rgb32f().into_raw()
}

/// The EV of the `auto exposure: EV ±x` line, back on its 1/64-stop grid.
fn auto_ev(o: &Output) -> f32 {
    let err = stderr(o);
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("auto exposure: EV ")).collect();
    assert_eq!(lines.len(), 1, "one automatic EV per run: {err}");
    let ev: f32 = lines[0]["auto exposure: EV ".len()..].split(',').next().unwrap().trim().parse().unwrap();
    (ev * 64.0).round() / 64.0
}

#[test]
fn one_stop_of_exposure_doubles_the_linear_exr_exactly() {
    let dir = temp_dir("double");
    let (plain, zero, up, down) = (dir.join("plain.exr"), dir.join("zero.exr"), dir.join("up.exr"), dir.join("down.exr"));
    render_default(&plain, &[]);
    render_default(&zero, &["--exposure", "0"]);
    render_default(&up, &["--exposure", "1"]);
    render_default(&down, &["--exposure", "-1"]);
    assert_eq!(std::fs::read(&plain).unwrap(), std::fs::read(&zero).unwrap(), "0 EV leaves the EXR as it was");
    let base = exr(&plain);
    assert!(base.iter().any(|&v| v > 0.0), "the frame is lit");
    assert_eq!(exr(&up), base.iter().map(|v| v * 2.0).collect::<Vec<f32>>());
    assert_eq!(exr(&down), base.iter().map(|v| v * 0.5).collect::<Vec<f32>>());
}

#[test]
fn the_default_tone_map_writes_the_same_bytes_as_no_flag() {
    let dir = temp_dir("clamp");
    let (plain, clamp, zero) = (dir.join("plain.png"), dir.join("clamp.png"), dir.join("zero.png"));
    render_default(&plain, &[]);
    render_default(&clamp, &["--tonemap", "clamp"]);
    render_default(&zero, &["--tonemap", "clamp", "--exposure", "0"]);
    let bytes = std::fs::read(&plain).unwrap();
    assert_eq!(bytes, std::fs::read(&clamp).unwrap());
    assert_eq!(bytes, std::fs::read(&zero).unwrap());
}

#[test]
fn tone_maps_change_png_and_leave_exr_linear() {
    let dir = temp_dir("maps");
    let png = |name: &str, map: &str| {
        let p = dir.join(format!("{name}.png"));
        render_default(&p, &["--tonemap", map, "--exposure", "2"]);
        image::open(&p).unwrap().to_rgb8().into_raw()
    };
    let (c, n, a) = (png("clamp", "clamp"), png("neutral", "khr-pbr-neutral"), png("agx", "agx"));
    assert_ne!(c, n);
    assert_ne!(c, a);
    assert_ne!(n, a);
    // Two stops up, clamping saturates more pixels than either curve does.
    let saturated = |img: &[u8]| img.iter().filter(|&&v| v == 255).count();
    assert!(saturated(&c) > saturated(&n) && saturated(&c) > saturated(&a), "{} {} {}", saturated(&c), saturated(&n), saturated(&a));

    let (plain, agx) = (dir.join("plain.exr"), dir.join("agx.exr"));
    render_default(&plain, &[]);
    let o = render_default(&agx, &["--tonemap", "agx"]);
    assert!(stderr(&o).contains("no effect"), "{}", stderr(&o));
    assert_eq!(std::fs::read(&plain).unwrap(), std::fs::read(&agx).unwrap(), "EXR is never tone mapped");
}

#[test]
fn auto_exposure_scales_the_frame_by_the_ev_it_reports() {
    let dir = temp_dir("auto");
    let (plain, auto, comp) = (dir.join("plain.exr"), dir.join("auto.exr"), dir.join("comp.exr"));
    render_default(&plain, &[]);
    let ev = auto_ev(&render_default(&auto, &["--auto-exposure"]));
    assert!(ev.abs() <= 16.0);
    let scale = raylit::output::exposure::scale(ev);
    let base = exr(&plain);
    assert_eq!(exr(&auto), base.iter().map(|v| v * scale).collect::<Vec<f32>>());
    // --exposure adds to the automatic EV (compensation).
    let o = render_default(&comp, &["--auto-exposure", "--exposure", "-1"]);
    assert_eq!(auto_ev(&o), ev, "the same automatic EV");
    let scale = raylit::output::exposure::scale(ev - 1.0);
    assert_eq!(exr(&comp), base.iter().map(|v| v * scale).collect::<Vec<f32>>());
}

/// CesiumMan walking, frames `frames` at 12 fps, 40×40, EXR, into `dir`.
fn render_walk(dir: &Path, frames: &str, extra: &[&str]) -> Output {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/CesiumMan/CesiumMan.gltf");
    let pattern = dir.join("f_#.exr");
    let mut args = vec!["render", scene.to_str().unwrap(), "--frames", frames, "--fps", "12", "--width", "40", "--height", "40"];
    args.extend_from_slice(&["-o", pattern.to_str().unwrap()]);
    args.extend_from_slice(extra);
    let o = raylit(&args);
    assert!(o.status.success(), "{frames} {extra:?}: {}", stderr(&o));
    o
}

#[test]
fn a_sequence_has_one_automatic_ev_whichever_frames_are_rendered() {
    let (all, last, plain) = (temp_dir("seq-all"), temp_dir("seq-last"), temp_dir("seq-plain"));
    let ev = auto_ev(&render_walk(&all, "0..2", &["--auto-exposure"]));
    // Another machine of the farm, given only frame 2.
    assert_eq!(auto_ev(&render_walk(&last, "2", &["--auto-exposure"])), ev);
    render_walk(&plain, "0..2", &[]);
    let f = |dir: &Path, n: u32| dir.join(format!("f_{n}.exr"));
    assert_eq!(std::fs::read(f(&all, 2)).unwrap(), std::fs::read(f(&last, 2)).unwrap(), "frame 2 is the same file on both");
    // Every frame is the unexposed frame times the same 2^EV: no frame-to-frame change.
    let scale = raylit::output::exposure::scale(ev);
    for n in 0..=2 {
        let base = exr(&f(&plain, n));
        assert!(base.iter().any(|&v| v > 0.0), "frame {n} is lit");
        assert_eq!(exr(&f(&all, n)), base.iter().map(|v| v * scale).collect::<Vec<f32>>(), "frame {n}");
    }
}

#[test]
fn exposures_out_of_range_are_usage_errors() {
    let dir = temp_dir("bad");
    let out = dir.join("x.png");
    for ev in ["nan", "inf", "33", "-40", "two"] {
        let o = raylit(&["render", "-o", out.to_str().unwrap(), "--width", "8", "--height", "8", "--exposure", ev]);
        assert_eq!(o.status.code(), Some(2), "--exposure {ev}: {}", stderr(&o));
        assert!(stderr(&o).contains("exposure"), "{}", stderr(&o));
    }
    let o = raylit(&["render", "-o", out.to_str().unwrap(), "--tonemap", "filmic"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!out.exists());
}
