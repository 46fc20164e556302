//! `raylit render --frames`: the binary run the way a render farm or GNU parallel runs it.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_raylit");

fn asset(relative: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets")
        .join(relative)
        .display()
        .to_string()
}

/// A fresh, empty folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("raylit-seq-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const SKINNED: &str = "CesiumMan/CesiumMan.gltf";

fn render(dir: &Path, frames: &str, extra: &[&str]) -> Output {
    let pattern = dir.join("frame_####.png");
    Command::new(BIN)
        .args([
            "render",
            &asset(SKINNED),
            "--frames",
            frames,
            "--fps",
            "12",
            "--width",
            "40",
            "--height",
            "40",
        ])
        .arg("-o")
        .arg(&pattern)
        .args(extra)
        .output()
        .unwrap()
}

/// File name → bytes of every file in `dir`.
fn contents(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    files.sort();
    files
}

#[test]
fn a_split_run_writes_the_same_bytes_as_one_process() {
    let whole = scratch("whole");
    let out = render(&whole, "0..11", &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // Two processes at once, each with half of the frames (what `parallel` does with two jobs).
    let split = scratch("split");
    let spawn = |frames: &str| {
        Command::new(BIN)
            .args([
                "render",
                &asset(SKINNED),
                "--frames",
                frames,
                "--fps",
                "12",
                "--width",
                "40",
                "--height",
                "40",
            ])
            .arg("-o")
            .arg(split.join("frame_####.png"))
            .stdout(Stdio::null())
            .spawn()
            .unwrap()
    };
    let (mut a, mut b) = (spawn("0..5"), spawn("6,7,8..11"));
    assert!(a.wait().unwrap().success() && b.wait().unwrap().success());
    let (w, s) = (contents(&whole), contents(&split));
    assert_eq!(w.len(), 12);
    assert_eq!(
        w.iter().map(|f| &f.0).collect::<Vec<_>>(),
        s.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for ((name, x), (_, y)) in w.iter().zip(&s) {
        assert!(x == y, "{name} differs between the split and the single run");
    }
    // The animation moves: not every frame is the same picture.
    assert!(w.windows(2).any(|p| p[0].1 != p[1].1));
    // A `started` line, then one JSON line per frame on stdout (not a terminal here).
    let stdout = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<serde_json::Value> = stdout.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 13);
    assert_eq!((lines[0]["status"].as_str(), lines[0]["frames"].as_u64()), (Some("started"), Some(12)));
    let frame3 = &lines[4];
    assert_eq!(frame3["frame"], 3);
    assert_eq!(frame3["status"], "written");
    assert!(frame3["rays"].as_u64().unwrap() > 0);
    assert!(frame3["file"].as_str().unwrap().ends_with("frame_0003.png"));
}

#[test]
fn an_interrupted_run_resumed_with_skip_existing_matches_an_uninterrupted_one() {
    let reference = scratch("reference");
    let frames = "0..47";
    let heavy = ["--spp", "4"];
    assert!(render(&reference, frames, &heavy).status.success());

    let dir = scratch("interrupted");
    let mut child = Command::new(BIN)
        .args([
            "render",
            &asset(SKINNED),
            "--frames",
            frames,
            "--fps",
            "12",
            "--width",
            "40",
            "--height",
            "40",
            "--spp",
            "4",
        ])
        .arg("-o")
        .arg(dir.join("frame_####.png"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    // The `started` line, then the first frame's.
    let mut first = String::new();
    stdout.read_line(&mut first).unwrap();
    assert!(first.contains("\"started\""), "{first}");
    first.clear();
    stdout.read_line(&mut first).unwrap();
    assert!(first.contains("\"written\""), "{first}");
    // SIGTERM after the first frame: the frame in flight finishes, then the run stops.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    let status = child.wait().unwrap();
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stdout, &mut rest).unwrap();
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    assert_eq!(status.code(), Some(143), "128 + SIGTERM; stderr: {stderr}");
    assert!(stderr.contains("interrupted by SIGTERM"), "{stderr}");
    let partial = contents(&dir);
    assert!(
        !partial.is_empty() && partial.len() < 48,
        "{} frames on disk",
        partial.len()
    );
    let full = contents(&reference);
    for (name, bytes) in &partial {
        assert!(!name.ends_with(".tmp"), "temporary file {name} left behind");
        let same = full.iter().find(|f| &f.0 == name).unwrap();
        assert!(&same.1 == bytes, "{name}: an interrupted frame is not whole");
    }

    let out = render(&dir, frames, &["--spp", "4", "--skip-existing"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let skipped = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .filter(|l| l.contains("\"skipped\""))
        .count();
    assert_eq!(skipped, partial.len());
    assert!(contents(&dir) == full, "resumed run differs from the uninterrupted one");
}

#[test]
fn a_failed_frame_does_not_stop_the_others_and_exits_with_1() {
    let dir = scratch("failure");
    // A folder where frame 2's file should go: writing that frame fails.
    std::fs::create_dir_all(dir.join("frame_0002.png")).unwrap();
    let out = render(&dir, "0..4", &[]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("1 of 5 frames failed") && stderr.contains("frame 2"),
        "{stderr}"
    );
    for f in [0, 1, 3, 4] {
        assert!(dir.join(format!("frame_{f:04}.png")).is_file(), "frame {f} missing");
    }
}

#[test]
fn usage_errors_exit_with_2() {
    let dir = scratch("usage");
    for args in [
        vec!["--frames", "5..1"],
        vec!["--frames", "x"],
        vec!["--frames", "1", "--step", "0"],
        vec!["--frames", "1", "--animation", "nope"],
        vec!["--fps", "0"],
    ] {
        let out = Command::new(BIN)
            .args(["render", &asset(SKINNED), "--width", "8", "--height", "8", "-o"])
            .arg(dir.join("x.png"))
            .args(&args)
            .output()
            .unwrap();
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let out = Command::new(BIN).args(["render", "--skip-existing"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "--skip-existing needs --frames");
}

#[test]
fn a_pattern_without_hashes_gets_a_frame_number_and_a_single_render_still_works() {
    let dir = scratch("pattern");
    let out = Command::new(BIN)
        .args([
            "render",
            &asset("BoxAnimated/BoxAnimated.glb"),
            "--frames",
            "7",
            "--width",
            "16",
            "--height",
            "16",
            "-o",
        ])
        .arg(dir.join("box.png"))
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(dir.join("box_0007.png").is_file());
    let out = Command::new(BIN)
        .args([
            "render",
            &asset("BoxAnimated/BoxAnimated.glb"),
            "--width",
            "16",
            "--height",
            "16",
            "-o",
        ])
        .arg(dir.join("single.png"))
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(dir.join("single.png").is_file());
}

#[test]
fn info_lists_the_animations_with_index_and_duration() {
    let out = Command::new(BIN)
        .args(["info", &asset("Fox/Fox.gltf")])
        .output()
        .unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("animations:  3"), "{text}");
    assert!(
        text.contains("0: 'Survey' 3.417 s") && text.contains("1: 'Walk'") && text.contains("2: 'Run'"),
        "{text}"
    );
}

#[test]
fn skip_existing_renders_again_what_is_not_a_whole_frame_and_removes_stale_temporary_files() {
    let (reference, dir) = (scratch("whole-ref"), scratch("whole"));
    assert!(render(&reference, "0..4", &[]).status.success());
    let full = contents(&reference);
    for (name, bytes) in &full {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
    // Frame 1 cut in half (a copy cut short), frame 2 empty, frame 3 a whole PNG of another size.
    let f1 = &full.iter().find(|f| f.0 == "frame_0001.png").unwrap().1;
    std::fs::write(dir.join("frame_0001.png"), &f1[..f1.len() / 2]).unwrap();
    std::fs::write(dir.join("frame_0002.png"), b"").unwrap();
    image::RgbImage::new(20, 40).save(dir.join("frame_0003.png")).unwrap();
    // The temporary file of a raylit of this machine killed before its rename: `true`'s PID, gone.
    // Its name is the one raylit would give it (checked against one made by the library below).
    let mut gone = Command::new("true").spawn().unwrap();
    gone.wait().unwrap();
    let tag = raylit::output::atomic::temp_path(Path::new("frame_0004.png")).unwrap();
    let tag = tag.to_str().unwrap().strip_prefix(".frame_0004.png.").unwrap().strip_suffix(".tmp").unwrap();
    let (host, _pid) = tag.split_once('-').unwrap();
    let stale = format!(".frame_0004.png.{host}-{}.tmp", gone.id());
    std::fs::write(dir.join(&stale), b"half a frame").unwrap();

    let out = render(&dir, "0..4", &["--skip-existing"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let status = |f: u64| lines.iter().find(|l| l["frame"] == f).map(|l| l["status"].as_str().unwrap().to_string());
    let got: Vec<_> = (0..5).map(|f| status(f).unwrap()).collect();
    assert_eq!(got, ["skipped", "written", "written", "written", "skipped"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains(&stale), "the stale file's removal is reported");
    assert!(contents(&dir) == full, "the frames are those of an uninterrupted run, and nothing else is in the folder");
}
