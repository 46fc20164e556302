//! The Open Job Description template `farm/openjd/raylit-frames.yaml`, checked and run by the
//! reference implementation, openjd-cli: `openjd check`, then `openjd run` of the whole job (two chunks
//! of frames, each task one `raylit render --frames ... --skip-existing` of the `raylit` under test, put
//! first on the PATH), whose frames must be byte-identical to one `raylit render` of the same frames.
//! Then a resumed run (one frame deleted: it alone is rendered again), a frame list with a step, whose
//! chunks OpenJD writes as `1-5:2` and `7,9`, and a cancelled run (raylit exits 143 after whole frames)
//! completed by running the job again.
//!
//! `openjd` is `$RAYLIT_OPENJD` when set (a path, e.g. `/opt/raylit-venv/bin/openjd`), else `openjd` on
//! the PATH, else `/opt/raylit-venv/bin/openjd`, where `.ci/run` installs it
//! (`python3 -m venv /opt/raylit-venv && /opt/raylit-venv/bin/pip install openjd-cli==0.8.0`).
//! Without it the test is skipped with a printed reason, except where `CI=true`: there it fails.

use std::path::Path;
use std::process::{Command, Output, Stdio};

use super::farm::*;

fn template() -> std::path::PathBuf {
    repo().join("farm/openjd/raylit-frames.yaml")
}

/// `openjd` `run` of the template's job rendering CesiumMan into `out` (`man_####.png`), `width`×`height`,
/// with these further job parameters; the `raylit` under test first on the PATH.
fn job_command(openjd: &Path, out: &Path, (width, height): (u32, u32), params: &[&str]) -> Command {
    let mut c = Command::new(openjd);
    c.arg("run").arg(template());
    let scene = repo().join("assets/CesiumMan/CesiumMan.gltf");
    let fixed = [format!("SceneFile={}", scene.display()), format!("OutputDir={}", out.display()), "OutputPattern=man_####.png".into(), format!("Width={width}"), format!("Height={height}")];
    for p in fixed.iter().map(String::as_str).chain(params.iter().copied()) {
        c.args(["--job-param", p]);
    }
    c.env("PATH", path_with_raylit()).stdin(Stdio::null());
    c
}

/// [`job_command`] run to its end, which must be a success.
fn run_job_sized(openjd: &Path, out: &Path, size: (u32, u32), params: &[&str]) -> Output {
    let o = job_command(openjd, out, size, params).output().unwrap();
    assert!(o.status.success(), "openjd run {params:?} failed:\n{}\n{}", stdout(&o), stderr(&o));
    o
}

/// The job at 24×24.
fn run_job(openjd: &Path, out: &Path, params: &[&str]) -> Output {
    run_job_sized(openjd, out, (24, 24), params)
}

#[test]
fn openjd_template_renders_the_same_frames_as_one_process() {
    let Some(openjd) = openjd() else {
        available("openjd", false, "openjd (openjd-cli)", "python3 -m venv /opt/raylit-venv && /opt/raylit-venv/bin/pip install openjd-cli==0.8.0, or set RAYLIT_OPENJD");
        return;
    };
    let check = Command::new(&openjd).arg("check").arg(template()).output().unwrap();
    assert!(check.status.success(), "openjd check: {}{}", stdout(&check), stderr(&check));
    assert!(stdout(&check).contains("passes validation checks"), "{}", stdout(&check));

    let dir = temp_dir("openjd");
    let scene = repo().join("assets/CesiumMan/CesiumMan.gltf");
    let single = dir.join("single");
    single_render(&scene, &[], "0..9", (24, 24), &single.join("man_####.png"), &frame_names("man", 0..10));

    // Frames 0-9 in chunks of 5: two tasks, handed `0-4` and `5-9`, rendering raylit's `0..4`, `5..9`.
    let out = dir.join("openjd");
    let o = run_job(&openjd, &out, &["Frames=0-9", "ChunkSize=5"]);
    let log = stdout(&o);
    for (chunk, frames) in [("0-4", "0..4"), ("5-9", "5..9")] {
        assert!(log.contains(&format!("Frame(CHUNK[INT]) = {chunk}\n")), "no task for chunk {chunk}:\n{log}");
        assert!(log.contains(&format!("openjd_status: frames {frames}\n")), "chunk {chunk} did not render {frames}:\n{log}");
    }
    assert!(log.contains("Chunks run: 2"), "{log}");
    assert_eq!(frame_lines(&log, "written"), 10, "{log}");
    assert_same_files(&single, &out, "openjd run");

    // Resuming: with one frame gone, the same job renders that frame alone and skips the others.
    std::fs::remove_file(out.join("man_0005.png")).unwrap();
    let log = stdout(&run_job(&openjd, &out, &["Frames=0-9", "ChunkSize=5"]));
    assert_eq!((frame_lines(&log, "written"), frame_lines(&log, "skipped")), (1, 9), "{log}");
    assert_same_files(&single, &out, "resumed openjd run");

    // A frame list with a step: at most 3 of 1, 3, 5, 7, 9 per chunk are `1-5:2` and `7,9`.
    let stepped = dir.join("stepped");
    let log = stdout(&run_job(&openjd, &stepped, &["Frames=1-9:2", "ChunkSize=3"]));
    for (chunk, frames) in [("1-5:2", "1,3,5"), ("7,9", "7,9")] {
        assert!(log.contains(&format!("Frame(CHUNK[INT]) = {chunk}\n")), "no task for chunk {chunk}:\n{log}");
        assert!(log.contains(&format!("openjd_status: frames {frames}\n")), "chunk {chunk} did not render {frames}:\n{log}");
    }
    let expected = files(&single);
    let got = files(&stepped);
    assert_eq!(got.keys().cloned().collect::<Vec<_>>(), frame_names("man", [1, 3, 5, 7, 9]));
    for (name, bytes) in &got {
        assert!(expected[name] == *bytes, "{name} differs from the single process's");
    }
    let _ = std::fs::remove_dir_all(&dir);
    println!("openjd: check passed; 2 chunks, a resume and a stepped list match one process byte for byte");
}

/// Cancelling a running job (SIGINT to `openjd run`, as Ctrl-C does) makes OpenJD send the task's
/// process SIGTERM: that is raylit itself (the script `exec`s it), which finishes the frame in flight
/// and exits with 143, leaving whole frames and no temporary file; the same job run again completes
/// the rest, and the frames are byte-identical to one process's.
#[test]
fn openjd_cancel_stops_raylit_after_the_frame_in_flight_and_a_rerun_completes() {
    let Some(openjd) = openjd() else {
        available("openjd cancel", false, "openjd (openjd-cli)", "python3 -m venv /opt/raylit-venv && /opt/raylit-venv/bin/pip install openjd-cli==0.8.0, or set RAYLIT_OPENJD");
        return;
    };
    let dir = temp_dir("openjd-cancel");
    let out = dir.join("openjd");
    let scene = repo().join("assets/CesiumMan/CesiumMan.gltf");
    // One task of 100 frames: a few seconds of rendering, cancelled once the first frame is on disk.
    let params = ["Frames=0-99", "ChunkSize=100", "Spp=8"];
    let log_path = dir.join("log.txt");
    let log_file = std::fs::File::create(&log_path).unwrap();
    let mut child = job_command(&openjd, &out, (64, 64), &params).stdout(log_file).stderr(Stdio::null()).spawn().unwrap();
    let first = out.join("man_0000.png");
    let finished_early = loop {
        if first.exists() {
            break None;
        }
        if let Some(status) = child.try_wait().unwrap() {
            break Some(status);
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    };
    assert!(finished_early.is_none(), "openjd run ended before writing a frame: {finished_early:?}\n{}", std::fs::read_to_string(&log_path).unwrap());
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let status = child.wait().unwrap();
    let log = std::fs::read_to_string(&log_path).unwrap();
    let written = files(&out);
    assert!(written.keys().all(|n| !n.ends_with(".tmp")), "temporary files left: {:?}", written.keys().collect::<Vec<_>>());
    let done = written.len();
    if log.contains("Process pid") && log.contains("exited with code: 143 ") {
        assert_eq!(status.code(), Some(1), "openjd run's status after a cancel\n{log}");
        assert!(log.contains("Sending signal \"term\""), "{log}");
        assert!((1..100).contains(&done), "{done} frames on disk after the cancel");
        assert_eq!(written.keys().cloned().collect::<Vec<_>>(), frame_names("man", 0..done as u32), "the frames before the cancel");
    } else {
        // The machine rendered all 100 frames before the signal arrived: nothing was cancelled.
        assert!(status.success() && done == 100, "openjd run: {status:?}, {done} frames\n{log}");
        println!("openjd cancel: every frame was done before the cancel; only the resume is checked");
    }
    let log = stdout(&run_job_sized(&openjd, &out, (64, 64), &params));
    assert_eq!((frame_lines(&log, "written"), frame_lines(&log, "skipped")), (100 - done, done), "{log}");
    let single = dir.join("single");
    single_render(&scene, &["--spp", "8"], "0..99", (64, 64), &single.join("man_####.png"), &frame_names("man", 0..100));
    assert_same_files(&single, &out, "cancelled and resumed openjd run");
    let _ = std::fs::remove_dir_all(&dir);
    println!("openjd cancel: raylit exited 143 after {done} whole frames; the rerun rendered the other {}", 100 - done);
}
