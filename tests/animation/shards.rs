//! `raylit render --frames` as an array job runs it: `--shard I/N` and `auto/N`, `--frames clip`,
//! `--loop`, `--summary`, exit codes 130 / 143, and the output checked before the scene is loaded.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_raylit");

fn asset(relative: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets").join(relative).display().to_string()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("raylit-shards-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// File name → bytes of every file in `dir`.
fn contents(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.path().is_file())
        .map(|e| (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap()))
        .collect()
}

fn raylit(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(BIN);
    c.args(args);
    for v in raylit::shard::INDEX_VARIABLES.map(|v| v.0) {
        c.env_remove(v);
    }
    c.envs(env.iter().copied()).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn summary(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

const SKINNED: &str = "CesiumMan/CesiumMan.gltf";
const SMALL: [&str; 4] = ["--width", "24", "--height", "24"];

#[test]
fn four_shards_write_what_one_process_writes() {
    let one = scratch("one");
    let pattern = |d: &Path| d.join("f_####.png").display().to_string();
    let base = |d: &Path| -> Vec<String> {
        let mut a: Vec<String> = ["render", &asset(SKINNED), "--frames", "0..13", "-o", &pattern(d)].map(String::from).to_vec();
        a.extend(SMALL.map(String::from));
        a
    };
    let args: Vec<String> = base(&one);
    let o = raylit(&args.iter().map(String::as_str).collect::<Vec<_>>(), &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let sharded = scratch("sharded");
    let mut seen = Vec::new();
    for i in 0..4 {
        let mut args = base(&sharded);
        let sum = sharded.join(format!("summary-{i}.json")).display().to_string();
        // Shards 0 and 1 name their index, 2 and 3 read it as Slurm and Grid Engine pass it.
        let (spec, env): (String, Vec<(&str, String)>) = match i {
            0 | 1 => (format!("{i}/4"), vec![]),
            2 => ("auto/4".into(), vec![("SLURM_ARRAY_TASK_ID", "2".into())]),
            _ => ("auto/4".into(), vec![("SGE_TASK_ID", "4".into())]),
        };
        args.extend(["--shard".into(), spec, "--summary".into(), sum.clone()]);
        let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
        let o = raylit(&args.iter().map(String::as_str).collect::<Vec<_>>(), &env);
        assert!(o.status.success(), "shard {i}: {}", stderr(&o));
        let s = summary(Path::new(&sum));
        assert_eq!(s["shard"]["index"], i);
        assert_eq!(s["exit_code"], 0);
        let frames: Vec<u64> = s["frames"].as_array().unwrap().iter().map(|f| f.as_u64().unwrap()).collect();
        assert_eq!(s["written"], s["frames"]);
        assert!(s["peak_memory_bytes"].as_u64().unwrap() > 1 << 20);
        // The wall time holds the load and every frame.
        let (load, frames_s, wall) = (s["load_seconds"].as_f64().unwrap(), s["frame_seconds"].as_f64().unwrap(), s["wall_seconds"].as_f64().unwrap());
        assert!(load > 0.0 && frames_s > 0.0 && load + frames_s <= wall, "load {load}, frames {frames_s}, wall {wall}");
        seen.extend(frames);
        std::fs::remove_file(&sum).unwrap();
    }
    // 14 frames in 4 contiguous chunks of 3 or 4, covering the list once.
    assert_eq!(seen, (0..14).collect::<Vec<u64>>());
    assert_eq!(contents(&sharded), contents(&one), "sharded frames differ from one process's");
}

#[test]
fn clip_and_loop_follow_the_animation_s_duration() {
    // AnimatedTriangle: a 1 s clip; at 8 fps frame times are exact binary fractions.
    let scene = asset("AnimatedTriangle/AnimatedTriangle.gltf");
    let dir = scratch("clip");
    let out = dir.join("c_##.png").display().to_string();
    let o = raylit(&["render", &scene, "--frames", "clip", "--fps", "8", "-o", &out, "--width", "16", "--height", "16"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let clip = contents(&dir);
    assert_eq!(clip.keys().cloned().collect::<Vec<_>>(), (0..=8).map(|f| format!("c_{f:02}.png")).collect::<Vec<_>>());
    // Past the end without --loop: a warning, and the last pose held.
    let held = scratch("held");
    let out = held.join("c_##.png").display().to_string();
    let o = raylit(&["render", &scene, "--frames", "8..11", "--fps", "8", "-o", &out, "--width", "16", "--height", "16"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("3 of the 4 frames are past the end"), "{}", stderr(&o));
    let h = contents(&held);
    assert!(h.values().all(|b| *b == clip["c_08.png"]));
    // With --loop, frame 8 + k is frame k, and `clip` stops before the loop's end.
    let looped = scratch("looped");
    let out = looped.join("c_##.png").display().to_string();
    let o = raylit(&["render", &scene, "--frames", "9..11", "--loop", "--fps", "8", "-o", &out, "--width", "16", "--height", "16"], &[]);
    assert!(o.status.success() && !stderr(&o).contains("past the end"), "{}", stderr(&o));
    let l = contents(&looped);
    for k in 1..=3 {
        assert_eq!(l[&format!("c_{:02}.png", 8 + k)], clip[&format!("c_{k:02}.png")], "frame {}", 8 + k);
    }
    assert_ne!(clip["c_01.png"], clip["c_08.png"], "the clip moves");
    let lc = scratch("loop-clip");
    let out = lc.join("c_##.png").display().to_string();
    let o = raylit(&["render", &scene, "--frames", "clip", "--loop", "--fps", "8", "-o", &out, "--width", "16", "--height", "16"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(contents(&lc).len(), 8, "frames 0..7: frame 8 is the next loop's frame 0");
}

#[test]
fn sigint_and_sigterm_exit_130_and_143_with_a_summary_and_nothing_partial() {
    for (signal, code, name) in [(libc::SIGINT, 130, "SIGINT"), (libc::SIGTERM, 143, "SIGTERM")] {
        let dir = scratch(&format!("signal-{code}"));
        let sum = dir.join("summary.json");
        let mut child = Command::new(BIN)
            .args(["render", &asset(SKINNED), "--frames", "0..47", "--width", "48", "--height", "48", "--spp", "4", "-o"])
            .arg(dir.join("f_####.png"))
            .arg("--summary")
            .arg(&sum)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        while !line.contains("\"written\"") {
            line.clear();
            assert!(stdout.read_line(&mut line).unwrap() > 0, "no frame written");
        }
        unsafe { libc::kill(child.id() as libc::pid_t, signal) };
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(code), "{name}");
        let s = summary(&sum);
        assert_eq!((s["exit_code"].as_u64(), s["interrupted_by"].as_str()), (Some(code as u64), Some(name)));
        let written = s["written"].as_array().unwrap().len();
        let not_rendered = s["not_rendered"].as_array().unwrap().len();
        assert!(written >= 1 && not_rendered >= 1 && written + not_rendered == 48, "{s}");
        let files = contents(&dir);
        assert!(files.keys().all(|n| !n.ends_with(".tmp")), "{:?}", files.keys());
        assert_eq!(files.len(), written + 1, "the frames written and the summary");
    }
}

#[test]
fn usage_is_checked_before_the_scene_is_loaded() {
    let dir = scratch("usage");
    let missing = "/nonexistent/scene.gltf";
    for (args, needle) in [
        (vec!["render", missing, "-o", "x.jpg"], "unknown image format"),
        (vec!["render", missing, "--frames", "0..3", "-o", "f_#.tiff"], "unknown image format"),
        (vec!["render", missing, "--frames", "0..3", "--shard", "auto/4", "-o", "f.png"], "no array index"),
        (vec!["render", missing, "--frames", "0..3", "--shard", "4/4", "-o", "f.png"], "not below"),
        (vec!["render", missing, "--frames", "0..4294967295", "-o", "f.png"], "more than"),
    ] {
        let o = raylit(&args, &[]);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
    // An output folder that cannot be created (a file is in the way).
    std::fs::write(dir.join("file"), b"").unwrap();
    let out = dir.join("file/sub/f.png").display().to_string();
    let o = raylit(&["render", missing, "-o", &out], &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("output folder"), "{}", stderr(&o));
    // A scene without animation has no clip.
    let o = raylit(&["render", "--frames", "clip", "-o", &dir.join("d.png").display().to_string()], &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // More shards than frames: an empty shard (0 of 4 over 2 frames) succeeds and says so.
    let sum = dir.join("empty.json");
    let o = raylit(
        &["render", &asset(SKINNED), "--frames", "0..1", "--shard", "0/4", "-o", &dir.join("e.png").display().to_string(), "--summary", &sum.display().to_string()],
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(summary(&sum)["frames"].as_array().unwrap().len(), 0);
}

#[test]
fn a_failed_frame_is_in_the_summary_and_exits_1() {
    let dir = scratch("failed");
    std::fs::create_dir_all(dir.join("f_0002.png")).unwrap();
    let sum = dir.join("s.json");
    let o = raylit(
        &["render", &asset(SKINNED), "--frames", "0..3", "--width", "16", "--height", "16", "-o", &dir.join("f_####.png").display().to_string(), "--summary", &sum.display().to_string()],
        &[],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let s = summary(&sum);
    assert_eq!(s["exit_code"], 1);
    assert_eq!(s["failed"][0]["frame"], 2);
    assert!(s["failed"][0]["file"].as_str().unwrap().ends_with("f_0002.png"));
    assert_eq!(s["written"], serde_json::json!([0, 1, 3]));
    assert!(s["interrupted_by"].is_null());
}
