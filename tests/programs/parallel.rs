//! The GNU parallel command lines of docs/cli.md ("Interrupting, resuming, farms"), run as written with
//! the `raylit` under test first on the PATH, on fewer and smaller frames (frames 0..7 instead of
//! 0..239, `--width 32 --height 24` added) and with `-S :` (this machine alone) for the host list:
//! four `--shard {}/4` chunks, and one frame per job. Each run's files must be byte-identical to those
//! of the single-process line above them.
//!
//! Skipped, with a printed reason, when `parallel` is not on the PATH (`apt-get install parallel`),
//! except where `CI=true`: there it fails.

use std::path::Path;
use std::process::{Command, Stdio};

use super::farm::*;

/// The shell commands of the first `sh` block after the heading, continuation lines joined, comments
/// and blank lines dropped.
fn doc_commands(markdown: &str, heading: &str) -> Vec<String> {
    let section = &markdown[markdown.find(heading).unwrap_or_else(|| panic!("docs/cli.md has no '{heading}'"))..];
    let block = &section[section.find("```sh\n").expect("an sh block") + 6..];
    let block = &block[..block.find("```").unwrap()];
    block.replace("\\\n", "").lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with('#')).map(String::from).collect()
}

/// Replaces `from` by `to` in `line`, which must contain it `count` times.
fn substitute(line: &str, from: &str, to: &str, count: usize) -> String {
    assert_eq!(line.matches(from).count(), count, "expected '{from}' {count} time(s) in: {line}");
    line.replace(from, to)
}

/// Runs `line` with bash in `dir` (which gets an `assets` link to the repository's), the `raylit`
/// under test first on the PATH; returns its stdout.
fn run_in(dir: &Path, line: &str) -> String {
    std::fs::create_dir_all(dir).unwrap();
    std::os::unix::fs::symlink(repo().join("assets"), dir.join("assets")).unwrap();
    // parallel keeps its state in ~/.parallel: a home of the test's own.
    let home = dir.join("home");
    std::fs::create_dir_all(&home).unwrap();
    let o = Command::new("bash").args(["-c", line]).current_dir(dir).env("PATH", path_with_raylit()).env("HOME", &home).stdin(Stdio::null()).output().unwrap();
    assert!(o.status.success(), "`{line}` exited with {:?}:\n{}", o.status.code(), stderr(&o));
    stdout(&o)
}

#[test]
fn gnu_parallel_lines_of_the_docs_render_the_same_frames_as_one_process() {
    if !available("parallel", runs("parallel", &["--version"]), "GNU parallel", "apt-get install parallel") {
        return;
    }
    let docs = std::fs::read_to_string(repo().join("docs/cli.md")).unwrap();
    let lines = doc_commands(&docs, "### Interrupting, resuming, farms");
    assert_eq!(lines.len(), 3, "expected the single-process line and two parallel lines: {lines:#?}");
    assert!(lines[0].starts_with("raylit render ") && !lines[0].contains("parallel"), "{}", lines[0]);
    assert!(lines[1].starts_with("parallel ") && lines[1].contains("--shard {}/4") && lines[1].ends_with("::: 0 1 2 3"), "{}", lines[1]);
    assert!(lines[2].starts_with("seq 0 239 | parallel ") && lines[2].contains("--frames {}"), "{}", lines[2]);
    let small = |l: &str| substitute(l, "raylit render ", "raylit render --width 32 --height 24 ", 1);
    let single = substitute(&small(&lines[0]), "--frames 0..239", "--frames 0..7", 1);
    let shards = substitute(&small(&lines[1]), "--frames 0..239", "--frames 0..7", 1);
    let per_frame = substitute(&substitute(&small(&lines[2]), "seq 0 239", "seq 0 7", 1), "-S host1,host2,:", "-S :", 1);

    let dir = temp_dir("parallel");
    run_in(&dir.join("single"), &single);
    let expected = dir.join("single/out");
    let names = files(&expected).into_keys().collect::<Vec<_>>();
    assert_eq!(names, frame_names("fox", 0..8), "the single-process line's files");
    for name in &names {
        let img = image::open(expected.join(name)).unwrap();
        assert_eq!((img.width(), img.height()), (32, 24), "{name}");
    }
    for (name, line) in [("shards", &shards), ("per_frame", &per_frame)] {
        let log = run_in(&dir.join(name), line);
        // stdout is parallel's pipe: raylit prints one JSON line per frame.
        assert_eq!(frame_lines(&log, "written"), 8, "{line}:\n{log}");
        assert_same_files(&expected, &dir.join(name).join("out"), line);
    }
    // Run again, the chunks resume: every frame is on disk, so each is skipped.
    let log = run_in(&dir.join("shards_again"), &format!("cp -r ../shards/out out && {shards}"));
    assert_eq!((frame_lines(&log, "written"), frame_lines(&log, "skipped")), (0, 8), "{log}");
    assert_same_files(&expected, &dir.join("shards_again/out"), "resumed shards");
    let _ = std::fs::remove_dir_all(&dir);
    println!("parallel: the docs' four shards and one-frame-per-job lines match one process byte for byte");
}
