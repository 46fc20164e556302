//! What the farm tests (`openjd`, `parallel`, `kubernetes`) share: the real `raylit` binary, scratch
//! folders, finding an external tool (a missing one skips the test with a printed reason, except where
//! `CI=true`: there it fails), and comparing a farm run's frames with a single process's, byte for byte.

use std::collections::BTreeMap;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Where `.ci/run` installs openjd-cli (a Python virtual environment), the place the tests look last.
pub const CI_VENV: &str = "/opt/raylit-venv";

pub fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

pub fn raylit_exe() -> &'static Path {
    Path::new(env!("CARGO_BIN_EXE_raylit"))
}

/// `PATH` with the folder of the `raylit` under test first, so that a command line's `raylit` is it.
pub fn path_with_raylit() -> OsString {
    let dir = raylit_exe().parent().unwrap().to_path_buf();
    let rest = std::env::var_os("PATH").unwrap_or_default();
    std::env::join_paths(std::iter::once(dir).chain(std::env::split_paths(&rest))).unwrap()
}

/// An empty scratch folder for one test.
pub fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("raylit-farm-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// True when the test can go on; otherwise prints why it is skipped and returns false, or fails the
/// test where `CI=true` (CI installs every tool these tests use: `.ci/run`).
pub fn available(test: &str, found: bool, what: &str, install: &str) -> bool {
    if found {
        return true;
    }
    assert!(std::env::var("CI").as_deref() != Ok("true"), "{test}: {what} is missing, and CI=true needs this test ({install})");
    println!("{test}: SKIPPED — {what} is missing ({install})");
    false
}

/// Whether `program ARGS` starts and exits with status 0.
pub fn runs(program: impl AsRef<std::ffi::OsStr>, args: &[&str]) -> bool {
    Command::new(program).args(args).output().is_ok_and(|o| o.status.success())
}

/// The `openjd` program: `$RAYLIT_OPENJD` when set (it must then exist), else `openjd` on the PATH,
/// else the virtual environment `.ci/run` makes ([`CI_VENV`]).
pub fn openjd() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("RAYLIT_OPENJD") {
        let p = PathBuf::from(p);
        assert!(runs(&p, &["--version"]), "RAYLIT_OPENJD={} does not run `--version`", p.display());
        return Some(p);
    }
    if runs("openjd", &["--version"]) {
        return Some("openjd".into());
    }
    let venv = Path::new(CI_VENV).join("bin/openjd");
    runs(&venv, &["--version"]).then_some(venv)
}

/// A Python that can `import yaml`: the one beside `openjd` in its virtual environment (openjd-cli
/// depends on PyYAML), else `python3` on the PATH.
pub fn python_with_yaml() -> Option<PathBuf> {
    let mut candidates = Vec::new();
    if let Some(dir) = openjd().and_then(|o| o.parent().map(Path::to_path_buf)).filter(|d| !d.as_os_str().is_empty()) {
        candidates.push(dir.join("python3"));
    }
    candidates.push("python3".into());
    candidates.into_iter().find(|p| runs(p, &["-c", "import yaml"]))
}

/// Every YAML document in `file`, as JSON values (read by PyYAML's safe loader).
pub fn yaml_documents(python: &Path, file: &Path) -> Vec<serde_json::Value> {
    let o = Command::new(python)
        .args(["-c", "import json, sys, yaml\njson.dump(list(yaml.safe_load_all(open(sys.argv[1], encoding='utf-8'))), sys.stdout)"])
        .arg(file)
        .output()
        .unwrap();
    assert!(o.status.success(), "{} is not well-formed YAML: {}", file.display(), String::from_utf8_lossy(&o.stderr));
    match serde_json::from_slice(&o.stdout).unwrap() {
        serde_json::Value::Array(docs) => docs,
        other => panic!("expected a list of documents, got {other}"),
    }
}

/// Every entry of `dir` (hidden ones too, so a leftover temporary file shows), by name, with its bytes.
pub fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| {
            let e = e.unwrap();
            assert!(e.file_type().unwrap().is_file(), "{} is not a file", e.path().display());
            (e.file_name().into_string().unwrap(), std::fs::read(e.path()).unwrap())
        })
        .collect()
}

/// Asserts that `got` holds exactly the files of `expected` (no more, no fewer, no `*.tmp`), with the
/// same bytes.
pub fn assert_same_files(expected: &Path, got: &Path, what: &str) {
    let (a, b) = (files(expected), files(got));
    assert!(b.keys().all(|n| !n.ends_with(".tmp")), "{what}: temporary files left in {}: {:?}", got.display(), b.keys().collect::<Vec<_>>());
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>(), "{what}: other files than the single process wrote");
    for (name, bytes) in &a {
        assert!(b[name] == *bytes, "{what}: {name} differs from the single process's");
    }
}

/// Renders `frames` of `scene` in one `raylit render` process into `out` (a pattern); asserts it wrote
/// `names` and nothing else, as `width`×`height` PNGs.
pub fn single_render(scene: &Path, extra: &[&str], frames: &str, (width, height): (u32, u32), out: &Path, names: &[String]) {
    let o = Command::new(raylit_exe())
        .arg("render")
        .arg(scene)
        .args(extra)
        .args(["--frames", frames, "--width", &width.to_string(), "--height", &height.to_string(), "-o"])
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "single render: {}", stderr(&o));
    let dir = out.parent().unwrap();
    let written = files(dir);
    assert_eq!(written.keys().cloned().collect::<Vec<_>>(), names, "single render's files");
    for name in names {
        let img = image::open(dir.join(name)).unwrap();
        assert_eq!((img.width(), img.height()), (width, height), "{name}");
    }
}

/// `base_0000.png` .. for each frame.
pub fn frame_names(base: &str, frames: impl IntoIterator<Item = u32>) -> Vec<String> {
    frames.into_iter().map(|f| format!("{base}_{f:04}.png")).collect()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// How many lines of `text` are raylit's JSON frame line with this `status` (`written`, `skipped`).
pub fn frame_lines(text: &str, status: &str) -> usize {
    let needle = format!("\"status\":\"{status}\"");
    text.lines().filter(|l| l.contains("\"frame\":") && l.contains(&needle)).count()
}
