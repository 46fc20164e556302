//! Question: what does sharding a sequence over a farm cost? Seconds per frame when an N-task Slurm
//! job array (farm/slurm/submit.sh on the single-node cluster of farm/slurm/test-cluster.sh) renders
//! a frame range, against one process rendering the same frames on the same machine, and where the
//! difference goes: the scene loaded once per task, the BVH built from scratch at each task's first
//! frame (later frames refit it), and the scheduler's time between submission and the last task's end.
//!
//! `cargo bench --bench farm_overhead [-- --shards 4 --repeats 3 --frames 0..47 RENDER ARGS...]`
//! (as root, with the Debian packages slurm-wlm and munge; without them it says so and exits).
//! The one-process and the array runs alternate, `--repeats` times each; the table shows medians.
//! Every run's frames are compared byte for byte with the first one-process run's.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_raylit");
const TOOLS: [&str; 6] = ["munged", "slurmctld", "slurmd", "sbatch", "squeue", "sinfo"];

struct Options {
    scene: PathBuf,
    frames: String,
    shards: u32,
    repeats: usize,
    render: Vec<String>,
}

fn options() -> Options {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut o = Options {
        scene: repo.join("assets/CesiumMan/CesiumMan.gltf"),
        frames: "0..47".into(),
        shards: 4,
        repeats: 3,
        render: Vec::new(),
    };
    let mut args = std::env::args().skip(1).filter(|a| a != "--bench");
    let mut render = Vec::new();
    while let Some(a) = args.next() {
        let mut value = || args.next().unwrap_or_else(|| panic!("{a} needs a value"));
        match a.as_str() {
            "--scene" => o.scene = PathBuf::from(value()),
            "--frames" => o.frames = value(),
            "--shards" => o.shards = value().parse().expect("--shards: a positive integer"),
            "--repeats" => o.repeats = value().parse().expect("--repeats: a positive integer"),
            _ => render.push(a),
        }
    }
    o.render = if render.is_empty() { ["--width", "320", "--height", "240"].map(String::from).to_vec() } else { render };
    o
}

fn on_path(tool: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(tool).is_file()))
}

/// The single-node cluster, stopped when dropped.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        let state = dir.join("cluster");
        let c = Cluster { dir: dir.to_path_buf(), conf: state.join("slurm.conf") };
        let out = Command::new(script("test-cluster.sh")).arg("start").arg(&state).output().unwrap();
        assert!(out.status.success(), "test-cluster.sh start: {}\n{}", out.status, String::from_utf8_lossy(&out.stderr));
        c
    }

    fn command(&self, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut path = vec![Path::new(BIN).parent().unwrap().to_path_buf()];
        path.extend(std::env::var_os("PATH").iter().flat_map(std::env::split_paths));
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf).env("PATH", std::env::join_paths(path).unwrap()).env_remove("RAYLIT");
        c
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new(script("test-cluster.sh")).arg("stop").arg(self.dir.join("cluster")).output();
    }
}

fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("farm/slurm").join(name)
}

/// What one run measured.
struct Run {
    wall: f64,
    /// Summed over the run's processes.
    load: f64,
    frames: f64,
    /// The slowest process's own wall time (from its start to its summary).
    slowest: f64,
    /// Submission to the first process's start, and the last process's end to the last `squeue`
    /// that still listed the job (the scheduler's share); 0 for one process.
    dispatch: f64,
    tail: f64,
    /// First start to last end: the time some raylit process was running.
    busy: f64,
}

fn unix_now() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs_f64()
}

fn summary(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

fn seconds(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("summary without {key}: {v}"))
}

fn one_process(o: &Options, out: &Path) -> Run {
    let sum = out.join("summary.json");
    let start = Instant::now();
    let r = Command::new(BIN)
        .arg("render")
        .arg(&o.scene)
        .args(["--frames", &o.frames, "--summary"])
        .arg(&sum)
        .arg("-o")
        .arg(out.join("frame_####.png"))
        .args(&o.render)
        .output()
        .unwrap();
    let wall = start.elapsed().as_secs_f64();
    assert!(r.status.success(), "one process: {}\n{}", r.status, String::from_utf8_lossy(&r.stderr));
    let s = summary(&sum);
    std::fs::remove_file(&sum).unwrap();
    let own = seconds(&s, "wall_seconds");
    Run { wall, load: seconds(&s, "load_seconds"), frames: seconds(&s, "frame_seconds"), slowest: own, dispatch: 0.0, tail: 0.0, busy: own }
}

fn array(c: &Cluster, o: &Options, out: &Path, logs: &Path) -> Run {
    let (start, submitted) = (Instant::now(), unix_now());
    let r = c
        .command(script("submit.sh"))
        .env("RAYLIT_LOGDIR", logs)
        .arg(&o.scene)
        .arg(&o.frames)
        .arg(o.shards.to_string())
        .arg(out.join("frame_####.png"))
        .args(&o.render)
        .output()
        .unwrap();
    assert!(r.status.success(), "submit.sh: {}\n{}", r.status, String::from_utf8_lossy(&r.stderr));
    let job = String::from_utf8(r.stdout).unwrap().trim().to_string();
    loop {
        let q = c.command("squeue").args(["-h", "-j", &job, "-o", "%i"]).output().unwrap();
        if q.status.success() && q.stdout.is_empty() {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(3600), "array {job} still queued after an hour");
        std::thread::sleep(Duration::from_millis(20));
    }
    let (wall, finished) = (start.elapsed().as_secs_f64(), unix_now());
    let mut run = Run { wall, load: 0.0, frames: 0.0, slowest: 0.0, dispatch: 0.0, tail: 0.0, busy: 0.0 };
    let (mut first, mut last) = (f64::INFINITY, 0.0f64);
    for i in 0..o.shards {
        let s = summary(&logs.join(format!("summary-{i}.json")));
        assert_eq!(s["exit_code"], 0, "task {i} failed: {s}");
        run.load += seconds(&s, "load_seconds");
        run.frames += seconds(&s, "frame_seconds");
        run.slowest = run.slowest.max(seconds(&s, "wall_seconds"));
        first = first.min(seconds(&s, "started_unix"));
        last = last.max(seconds(&s, "ended_unix"));
    }
    (run.dispatch, run.tail, run.busy) = (first - submitted, finished - last, last - first);
    run
}

fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e != "json"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() {
    let o = options();
    let mut missing: Vec<&str> = TOOLS.into_iter().filter(|t| !on_path(t)).collect();
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        missing.push("root");
    }
    if !missing.is_empty() {
        println!("farm_overhead: needs {} (apt-get install slurm-wlm munge; run as root): not measured", missing.join(", "));
        return;
    }
    let dir = std::env::temp_dir().join(format!("raylit-farm-overhead-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let cluster = Cluster::start(&dir);

    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| c.lines().find(|l| l.starts_with("model name")).map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string()))
        .unwrap_or_default();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("farm_overhead: {} --frames {} {}; {} shards; {cpu}, {cores} logical CPUs", o.scene.display(), o.frames, o.render.join(" "), o.shards);

    let mut reference: Option<BTreeMap<String, Vec<u8>>> = None;
    let (mut ones, mut arrays) = (Vec::new(), Vec::new());
    for r in 0..o.repeats {
        // Alternating which goes first spreads drifts in the machine's speed over both.
        for which in if r % 2 == 0 { [0, 1] } else { [1, 0] } {
            let out = dir.join(format!("run-{r}-{which}"));
            std::fs::create_dir_all(&out).unwrap();
            let run = if which == 0 { one_process(&o, &out) } else { array(&cluster, &o, &out, &dir.join(format!("logs-{r}"))) };
            let got = files(&out);
            match &reference {
                None => reference = Some(got),
                Some(want) => assert!(&got == want, "run {r} ({}): frames differ from the first run's", ["one process", "array"][which]),
            }
            std::fs::remove_dir_all(&out).unwrap();
            if which == 0 { ones.push(run) } else { arrays.push(run) }
        }
    }
    let n = reference.as_ref().map_or(0, |f| f.len()) as f64;
    let m = |runs: &[Run], f: fn(&Run) -> f64| median(runs.iter().map(f).collect());
    let (one_wall, farm_wall) = (m(&ones, |r| r.wall), m(&arrays, |r| r.wall));
    println!("{:<34} {:>12} {:>12}", "median of each", "one process", format!("{}-task array", o.shards));
    println!("{:<34} {:>12.3} {:>12.3}", "wall s, submit to last frame", one_wall, farm_wall);
    println!("{:<34} {:>12.4} {:>12.4}", "wall s per frame", one_wall / n, farm_wall / n);
    println!("{:<34} {:>12.3} {:>12.3}", "scene loads, s (summed)", m(&ones, |r| r.load), m(&arrays, |r| r.load));
    println!("{:<34} {:>12.3} {:>12.3}", "frames, s (summed over processes)", m(&ones, |r| r.frames), m(&arrays, |r| r.frames));
    println!("{:<34} {:>12.3} {:>12.3}", "slowest process's own wall, s", m(&ones, |r| r.slowest), m(&arrays, |r| r.slowest));
    println!("{:<34} {:>12.3} {:>12.3}", "submit to first task's start, s", m(&ones, |r| r.dispatch), m(&arrays, |r| r.dispatch));
    println!("{:<34} {:>12.3} {:>12.3}", "first start to last end, s", m(&ones, |r| r.busy), m(&arrays, |r| r.busy));
    println!("{:<34} {:>12.3} {:>12.3}", "last end to job gone, s", m(&ones, |r| r.tail), m(&arrays, |r| r.tail));
    println!("array / one process, wall per frame: {:.3}", farm_wall / one_wall);
    drop(cluster);
    let _ = std::fs::remove_dir_all(&dir);
}
