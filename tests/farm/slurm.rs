//! farm/slurm/ on a real scheduler: each test starts a single-node Slurm cluster in a temporary
//! folder (farm/slurm/test-cluster.sh; stopped when the test ends, pass or fail), submits a frame
//! range with farm/slurm/submit.sh, running the raylit binary this build made, and compares the
//! frames the job array writes, byte for byte, with the frames one process writes with the same
//! arguments. The tests run one at a time (one cluster per machine: the ports are fixed).
//!
//! How the tests read and steer Slurm 22.05 (the test cluster has no accounting daemon, so no
//! sacct):
//! - A task's end: `scontrol -o show job ARRAY` prints one line per task with `JobState=`,
//!   `ExitCode=STATUS:SIGNAL` and `Restarts=`; the cluster keeps finished jobs for MinJobAge (1 h).
//!   raylit exits 143 after SIGTERM, so a cancelled task reads `JobState=CANCELLED
//!   ExitCode=143:0` (a process killed by the signal itself would read `0:15`).
//! - Cancelling one task mid-run: `scancel ARRAY_INDEX`. Slurm sends SIGCONT and SIGTERM to the
//!   task's processes (raylit is the batch shell: the script execs it), then SIGKILL after
//!   KillWait (10 s in the test cluster, 30 s by default): the frame in flight must finish within
//!   KillWait for the task to end on its own and write its summary.
//! - A node fault: `scontrol update nodename=NODE state=down reason=...` ends the node's tasks the
//!   same way (SIGTERM, SIGKILL after KillWait) and requeues those submitted with --requeue. With
//!   ReturnToService=2 the node is back as soon as its slurmd answers (at once here: slurmd never
//!   stopped). A requeued task waits for a begin time 121 s away (the job credential's lifetime,
//!   AuthInfo `cred_expire`, 120 s by default, plus one), which squeue shows as reason
//!   `BeginTime`; `scontrol update jobid=ARRAY StartTime=now` makes every task of the array
//!   eligible at once (`scontrol release` does not apply: the task is not held). The rerun has
//!   SLURM_RESTART_COUNT=1, which raylit-frames.sbatch prints in the task's log (`restart 1`), and
//!   scontrol then reads `Restarts=1`.

use std::collections::BTreeMap;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_raylit");
const SCENE: &str = "assets/CesiumMan/CesiumMan.gltf";
/// What the cluster and the scripts need on the PATH.
const TOOLS: [&str; 8] = ["munged", "slurmctld", "slurmd", "sbatch", "squeue", "scancel", "scontrol", "sinfo"];
/// How long a test waits for something the cluster should do in seconds before it fails with the
/// logs (a hang detector, not a speed requirement).
const PATIENCE: Duration = Duration::from_secs(300);

/// One cluster at a time.
static SERIAL: Mutex<()> = Mutex::new(());

/// A frame range and the raylit arguments every process renders it with.
struct Render {
    frames: &'static str,
    list: std::ops::Range<u32>,
    args: &'static [&'static str],
}

/// Small frames, quick to render: the whole array takes seconds.
const SMALL: Render = Render { frames: "0..47", list: 0..48, args: &["--width", "64", "--height", "48"] };
/// Frames slow enough (about half a second each on 2 cores, a second with two tasks sharing them)
/// that a test can act while a task is mid-shard, quick enough that the frame in flight finishes
/// well within KillWait.
const SLOW: Render = Render { frames: "0..15", list: 0..16, args: &["--width", "640", "--height", "480", "--spp", "6"] };

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn script(name: &str) -> PathBuf {
    repo().join("farm/slurm").join(name)
}

fn frame_name(frame: u32) -> String {
    format!("frame_{frame:04}.png")
}

fn on_path(tool: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(tool).is_file()))
}

/// PATH with the folder of the raylit under test first, for submit.sh and the tasks.
fn path_with_raylit() -> OsString {
    let mut dirs = vec![Path::new(BIN).parent().unwrap().to_path_buf()];
    if let Some(p) = std::env::var_os("PATH") {
        dirs.extend(std::env::split_paths(&p));
    }
    std::env::join_paths(dirs).unwrap()
}

fn sleep() {
    std::thread::sleep(Duration::from_millis(100));
}

/// A running test cluster; dropping it stops the daemons (and the tasks still running).
struct Cluster {
    /// The test's scratch folder: the cluster's state in `cluster/`, the test's files beside it.
    dir: PathBuf,
    conf: PathBuf,
    node: String,
    _serial: MutexGuard<'static, ()>,
}

impl Cluster {
    /// Starts a cluster for `test`; `None` (with the reason printed) where Slurm is not installed
    /// or the tests do not run as root, except where `CI=true`: there that fails the test.
    fn start(test: &str) -> Option<Cluster> {
        let serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let mut missing: Vec<String> = TOOLS.iter().filter(|t| !on_path(t)).map(|t| t.to_string()).collect();
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            missing.push("root (slurmd must run as root)".to_string());
        }
        if !missing.is_empty() {
            let why = format!("missing {} (apt-get install slurm-wlm munge, run as root)", missing.join(", "));
            // .ci/run installs the packages: there the Slurm tests must run, never pass by skipping.
            assert!(std::env::var("CI").as_deref() != Ok("true"), "farm::{test}: {why}, and CI=true needs the Slurm tests");
            println!("farm::{test}: SKIPPED: {why}");
            return None;
        }
        let dir = std::env::temp_dir().join(format!("raylit-farm-{}-{test}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let state = dir.join("cluster");
        // Made before the cluster starts, so that a start that fails halfway is stopped too.
        let mut cluster = Cluster { conf: state.join("slurm.conf"), dir, node: String::new(), _serial: serial };
        let out = Command::new(script("test-cluster.sh")).arg("start").arg(&state).output().unwrap();
        assert!(out.status.success(), "test-cluster.sh start: {}\n{}", out.status, String::from_utf8_lossy(&out.stderr));
        cluster.node = cluster.run("sinfo", &["-h", "-o", "%N"]).trim().to_string();
        assert!(!cluster.node.is_empty(), "sinfo lists no node");
        Some(cluster)
    }

    /// A Slurm client (or a farm script) talking to this cluster.
    fn command(&self, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf).env("PATH", path_with_raylit()).env_remove("RAYLIT");
        c
    }

    /// Runs a client; its stdout.
    fn run(&self, program: &str, args: &[&str]) -> String {
        let out = self.command(program).args(args).output().unwrap();
        assert!(out.status.success(), "{program} {args:?}: {}\n{}", out.status, String::from_utf8_lossy(&out.stderr));
        String::from_utf8(out.stdout).unwrap()
    }

    /// submit.sh: `render` as `shards` tasks writing `out/frame_####.png`, logs and summaries in
    /// `logs`; the array's job id.
    fn submit(&self, render: &Render, shards: u32, out: &Path, logs: &Path) -> String {
        let output = self
            .command(script("submit.sh"))
            .current_dir(&self.dir)
            .env("RAYLIT_LOGDIR", logs)
            .arg(repo().join(SCENE))
            .arg(render.frames)
            .arg(shards.to_string())
            .arg(out.join("frame_####.png"))
            .args(render.args)
            .output()
            .unwrap();
        assert!(output.status.success(), "submit.sh: {}\n{}", output.status, String::from_utf8_lossy(&output.stderr));
        let id = String::from_utf8(output.stdout).unwrap().trim().to_string();
        assert!(!id.is_empty() && id.bytes().all(|b| b.is_ascii_digit()), "submit.sh printed '{id}', not a job id");
        id
    }

    /// Waits until no task of array `job` is pending, running or completing; `tick` sees squeue's
    /// rows (`ID STATE REASON`) on every poll.
    fn wait(&self, job: &str, logs: &Path, mut tick: impl FnMut(&[Vec<String>])) {
        let start = Instant::now();
        loop {
            let q = self.run("squeue", &["-h", "-j", job, "-o", "%i %T %r"]);
            let rows: Vec<Vec<String>> = q.lines().map(|l| l.split_whitespace().map(str::to_string).collect()).collect();
            if rows.is_empty() {
                return;
            }
            tick(&rows);
            assert!(start.elapsed() < PATIENCE, "array {job} still in the queue after {PATIENCE:?}:\n{q}\n{}", self.diagnostics(logs));
            sleep();
        }
    }

    /// Waits until `ready` holds.
    fn wait_for(&self, what: &str, logs: &Path, ready: impl Fn() -> bool) {
        let start = Instant::now();
        while !ready() {
            assert!(start.elapsed() < PATIENCE, "no {what} after {PATIENCE:?}\n{}", self.diagnostics(logs));
            sleep();
        }
    }

    /// Task index → how it ended, from `scontrol -o show job`.
    fn tasks(&self, job: &str) -> BTreeMap<u32, Task> {
        self.run("scontrol", &["-o", "show", "job", job])
            .lines()
            .filter_map(|line| {
                let field = |key: &str| line.split_whitespace().find_map(|w| w.strip_prefix(key)).unwrap_or("").to_string();
                let index = field("ArrayTaskId=").parse().ok()?;
                Some((index, Task { state: field("JobState="), exit_code: field("ExitCode="), restarts: field("Restarts=").parse().unwrap_or(0) }))
            })
            .collect()
    }

    /// The task logs and summaries in `logs`, and the ends of the daemons' logs, for a failure's message.
    fn diagnostics(&self, logs: &Path) -> String {
        let mut text = String::new();
        let mut files: Vec<PathBuf> = std::fs::read_dir(logs).map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).collect()).unwrap_or_default();
        files.sort();
        for f in files {
            text += &format!("---- {}\n{}\n", f.display(), std::fs::read_to_string(&f).unwrap_or_default());
        }
        for daemon in ["slurmctld", "slurmd"] {
            let f = self.dir.join("cluster/log").join(format!("{daemon}.log"));
            let log = std::fs::read_to_string(&f).unwrap_or_default();
            let tail: Vec<&str> = log.lines().rev().take(30).collect();
            text += &format!("---- {} (end)\n", f.display());
            for l in tail.iter().rev() {
                text += l;
                text.push('\n');
            }
        }
        text
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let out = Command::new(script("test-cluster.sh")).arg("stop").arg(self.dir.join("cluster")).output();
        if !matches!(&out, Ok(o) if o.status.success()) {
            eprintln!("test-cluster.sh stop {}: {out:?}", self.dir.display());
        }
        if std::thread::panicking() {
            eprintln!("farm: the failed test's files are kept in {}", self.dir.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

#[derive(Debug)]
struct Task {
    state: String,
    exit_code: String,
    restarts: u32,
}

/// Renders `render` in one process into `out` (no shard, no summary): the bytes the farm must
/// reproduce. Its wall-clock seconds.
fn single_process(render: &Render, out: &Path) -> f64 {
    let start = Instant::now();
    let o = Command::new(BIN)
        .arg("render")
        .arg(repo().join(SCENE))
        .args(["--frames", render.frames])
        .arg("-o")
        .arg(out.join("frame_####.png"))
        .args(render.args)
        .output()
        .unwrap();
    let seconds = start.elapsed().as_secs_f64();
    assert!(o.status.success(), "the single-process render: {}\n{}", o.status, String::from_utf8_lossy(&o.stderr));
    seconds
}

/// Name → bytes of each file in `dir` (`None` for a folder). Fails on a temporary or hidden file:
/// raylit renames every file into place, so none may be left behind.
fn listing(dir: &Path) -> BTreeMap<String, Option<Vec<u8>>> {
    let mut files = BTreeMap::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let e = e.unwrap();
        let name = e.file_name().to_string_lossy().into_owned();
        assert!(!name.starts_with('.') && !name.ends_with(".tmp"), "{name} left behind in {}", dir.display());
        let bytes = if e.file_type().unwrap().is_dir() { None } else { Some(std::fs::read(e.path()).unwrap()) };
        files.insert(name, bytes);
    }
    files
}

/// Asserts that `got` holds exactly the files of `want` named by `frames`, with the same bytes.
fn assert_frames(got: &BTreeMap<String, Option<Vec<u8>>>, want: &BTreeMap<String, Option<Vec<u8>>>, frames: impl IntoIterator<Item = u32>, context: &str) {
    let expected: Vec<String> = frames.into_iter().map(frame_name).collect();
    let names: Vec<&String> = got.keys().collect();
    assert_eq!(names, expected.iter().collect::<Vec<_>>(), "{context}: the frames on disk");
    let differ: Vec<&String> = expected.iter().filter(|n| got[*n].is_none() || got[*n] != want[*n]).collect();
    assert!(differ.is_empty(), "{context}: frames not byte-identical to the single-process render: {differ:?}");
}

fn summary(logs: &Path, task: u32) -> Value {
    let f = logs.join(format!("summary-{task}.json"));
    serde_json::from_slice(&std::fs::read(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()))).unwrap()
}

fn frame_list(v: &Value) -> Vec<u32> {
    v.as_array().unwrap_or_else(|| panic!("not a frame list: {v}")).iter().map(|f| f.as_u64().unwrap() as u32).collect()
}

/// Shard `index` of `count` of `list` (raylit's split: contiguous, nearly equal chunks).
fn shard(list: &std::ops::Range<u32>, index: u32, count: u32) -> Vec<u32> {
    let len = list.len() as u32;
    (list.start + index * len / count..list.start + (index + 1) * len / count).collect()
}

fn task_log(logs: &Path, job: &str, task: u32) -> String {
    std::fs::read_to_string(logs.join(format!("task-{job}_{task}.log"))).unwrap()
}

#[test]
fn four_shards_write_the_bytes_of_one_process() {
    let Some(c) = Cluster::start("shards") else { return };
    let (reference, out, logs) = (c.dir.join("reference"), c.dir.join("frames"), c.dir.join("logs"));
    let one = single_process(&SMALL, &reference);
    let want = listing(&reference);

    let start = Instant::now();
    let job = c.submit(&SMALL, 4, &out, &logs);
    c.wait(&job, &logs, |_| {});
    let farm = start.elapsed().as_secs_f64();

    let tasks = c.tasks(&job);
    assert_eq!(tasks.keys().copied().collect::<Vec<_>>(), [0, 1, 2, 3], "{tasks:?}");
    for (i, t) in &tasks {
        assert_eq!((t.state.as_str(), t.exit_code.as_str()), ("COMPLETED", "0:0"), "task {i}\n{}", c.diagnostics(&logs));
    }
    let mut medians = Vec::new();
    for i in 0..4 {
        let s = summary(&logs, i);
        let frames = shard(&SMALL.list, i, 4);
        assert_eq!(s["shard"], serde_json::json!({"index": i, "count": 4}), "summary {i}");
        assert_eq!(frame_list(&s["frames"]), frames, "summary {i}: the shard's frames");
        assert_eq!(frame_list(&s["written"]), frames, "summary {i}: written");
        assert_eq!((s["exit_code"].as_u64(), s["interrupted_by"].is_null()), (Some(0), true), "summary {i}");
        medians.push(s["seconds_per_frame"]["median"].as_f64().unwrap());
        // The task renders on the CPUs Slurm gave it (the script's `cpus N`), not on every CPU of
        // the node: raylit's `started` line says how many worker threads it started.
        let log = task_log(&logs, &job, i);
        let cpus: usize = log
            .split(", cpus ")
            .nth(1)
            .and_then(|r| r.split(',').next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("task {i}: no 'cpus N' in the log:\n{log}"));
        let started: Value = log
            .lines()
            .find_map(|l| serde_json::from_str::<Value>(l).ok().filter(|v| v["status"] == "started"))
            .unwrap_or_else(|| panic!("task {i}: no started line:\n{log}"));
        assert_eq!(started["threads"].as_u64(), Some(cpus as u64), "task {i}: worker threads\n{log}");
    }
    assert_frames(&listing(&out), &want, SMALL.list.clone(), "4-shard array");

    // Printed, never asserted: the farm's overhead on this machine.
    let n = SMALL.list.len() as f64;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "farm overhead, {} frames of {SCENE} {:?}, {cores} cores: one process {one:.2} s ({:.3} s/frame); \
         4-shard Slurm array {farm:.2} s from sbatch to the last task's end ({:.3} s/frame); \
         the tasks' median render time per frame {medians:.3?} s",
        n as u32,
        SMALL.args,
        one / n,
        farm / n
    );
}

#[test]
fn a_cancelled_task_leaves_whole_frames_and_resubmitting_completes_the_range() {
    let Some(c) = Cluster::start("cancel") else { return };
    let (reference, out, logs) = (c.dir.join("reference"), c.dir.join("frames"), c.dir.join("logs"));
    single_process(&SLOW, &reference);
    let want = listing(&reference);

    let job = c.submit(&SLOW, 4, &out, &logs);
    // Task 1 renders frames 4..=7: once frame 4 is on disk, it is in the middle of frame 5.
    c.wait_for("frame 4", &logs, || out.join(frame_name(4)).exists());
    c.run("scancel", &[&format!("{job}_1")]);
    c.wait(&job, &logs, |_| {});

    let tasks = c.tasks(&job);
    for (i, t) in &tasks {
        let expected = if *i == 1 { ("CANCELLED", "143:0") } else { ("COMPLETED", "0:0") };
        assert_eq!((t.state.as_str(), t.exit_code.as_str()), expected, "task {i}\n{}", c.diagnostics(&logs));
    }
    let s = summary(&logs, 1);
    assert_eq!((s["interrupted_by"].as_str(), s["exit_code"].as_u64()), (Some("SIGTERM"), Some(143)), "summary 1: {s}");
    let (written, not_rendered) = (frame_list(&s["written"]), frame_list(&s["not_rendered"]));
    assert!(written.starts_with(&[4]) && !not_rendered.is_empty(), "summary 1: {s}");
    let mut accounted = [written.clone(), not_rendered.clone()].concat();
    accounted.sort();
    assert_eq!(accounted, [4, 5, 6, 7], "summary 1: every frame of the shard written or not rendered: {s}");
    assert!(s["failed"].as_array().unwrap().is_empty() && frame_list(&s["skipped"]).is_empty(), "summary 1: {s}");
    // The frame in flight was finished or dropped: what is on disk is whole.
    assert_frames(&listing(&out), &want, SLOW.list.clone().filter(|f| !not_rendered.contains(f)), "after scancel");

    // The same submission again resumes: each task renders only what is missing.
    let again = c.submit(&SLOW, 4, &out, &logs);
    c.wait(&again, &logs, |_| {});
    for (i, t) in c.tasks(&again) {
        assert_eq!((t.state.as_str(), t.exit_code.as_str()), ("COMPLETED", "0:0"), "resubmitted task {i}\n{}", c.diagnostics(&logs));
    }
    let s = summary(&logs, 1);
    assert_eq!((frame_list(&s["skipped"]), frame_list(&s["written"])), (written, not_rendered), "resubmitted summary 1: {s}");
    for i in [0, 2, 3] {
        let s = summary(&logs, i);
        assert_eq!(frame_list(&s["skipped"]), shard(&SLOW.list, i, 4), "resubmitted summary {i}: {s}");
        assert!(frame_list(&s["written"]).is_empty(), "resubmitted summary {i}: {s}");
    }
    assert_frames(&listing(&out), &want, SLOW.list.clone(), "after the resubmission");
}

#[test]
fn a_node_fault_requeues_the_running_tasks_and_they_finish_the_range() {
    let Some(c) = Cluster::start("node-fault") else { return };
    let (reference, out, logs) = (c.dir.join("reference"), c.dir.join("frames"), c.dir.join("logs"));
    single_process(&SLOW, &reference);
    let want = listing(&reference);

    let job = c.submit(&SLOW, 4, &out, &logs);
    // Tasks 0 and 1 start first (one core each); once frame 0 is on disk, task 0 is mid-shard.
    c.wait_for("frame 0", &logs, || out.join(frame_name(0)).exists());
    c.run("scontrol", &["update", &format!("nodename={}", c.node), "state=down", "reason=farm-test"]);
    // The requeued tasks wait for a begin time two minutes away: make them eligible now.
    let mut made_eligible = 0;
    c.wait(&job, &logs, |rows| {
        for id in rows.iter().filter(|r| r.get(2).map(String::as_str) == Some("BeginTime")).map(|r| &r[0]) {
            // The task may start between squeue and scontrol: "no longer pending" is that race.
            let out = c.command("scontrol").args(["update", &format!("jobid={id}"), "StartTime=now"]).output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(out.status.success() || err.contains("no longer pending"), "scontrol update jobid={id} StartTime=now: {}\n{err}", out.status);
            made_eligible += 1;
        }
    });
    assert!(made_eligible > 0, "no task was requeued\n{}", c.diagnostics(&logs));
    // ReturnToService=2: the node came back by itself (the tasks could not have finished otherwise).
    assert_eq!(c.run("sinfo", &["-h", "-n", &c.node, "-o", "%T"]).trim(), "idle");

    let tasks = c.tasks(&job);
    for (i, t) in &tasks {
        assert_eq!((t.state.as_str(), t.exit_code.as_str()), ("COMPLETED", "0:0"), "task {i}\n{}", c.diagnostics(&logs));
    }
    assert!(tasks[&0].restarts >= 1, "task 0 ran on the faulty node but was not requeued: {tasks:?}");
    for i in tasks.iter().filter(|(_, t)| t.restarts >= 1).map(|(i, _)| i) {
        let log = task_log(&logs, &job, *i);
        // raylit-frames.sbatch prints SLURM_RESTART_COUNT on each run; append mode keeps both.
        assert!(log.contains(", restart 0\n") && log.contains(", restart 1\n"), "task {i} log:\n{log}");
        let s = summary(&logs, *i);
        let mut done = [frame_list(&s["skipped"]), frame_list(&s["written"])].concat();
        done.sort();
        assert_eq!(done, shard(&SLOW.list, *i, 4), "requeued task {i}'s summary: {s}");
    }
    // Task 0's first run wrote frame 0 before the fault; the rerun left it alone.
    assert!(frame_list(&summary(&logs, 0)["skipped"]).contains(&0), "{}", c.diagnostics(&logs));
    assert_frames(&listing(&out), &want, SLOW.list.clone(), "after the node fault");
}

#[test]
fn a_frame_that_cannot_be_written_fails_its_task_and_the_other_shards_finish() {
    let Some(c) = Cluster::start("failed-frame") else { return };
    let (reference, out, logs) = (c.dir.join("reference"), c.dir.join("frames"), c.dir.join("logs"));
    single_process(&SMALL, &reference);
    let want = listing(&reference);
    // A folder where frame 30 (task 2: frames 24..=35) is to be written: the rename onto it fails,
    // as root too.
    std::fs::create_dir_all(out.join(frame_name(30))).unwrap();

    let job = c.submit(&SMALL, 4, &out, &logs);
    c.wait(&job, &logs, |_| {});

    for (i, t) in c.tasks(&job) {
        let expected = if i == 2 { ("FAILED", "1:0") } else { ("COMPLETED", "0:0") };
        assert_eq!((t.state.as_str(), t.exit_code.as_str()), expected, "task {i}\n{}", c.diagnostics(&logs));
    }
    let s = summary(&logs, 2);
    assert_eq!(s["exit_code"].as_u64(), Some(1), "summary 2: {s}");
    let failed = s["failed"].as_array().unwrap();
    assert!(
        failed.len() == 1 && failed[0]["frame"] == 30 && failed[0]["file"].as_str().unwrap().ends_with(&frame_name(30)) && !failed[0]["error"].as_str().unwrap().is_empty(),
        "summary 2: {s}"
    );
    assert_eq!(frame_list(&s["written"]), (24..36).filter(|&f| f != 30).collect::<Vec<_>>(), "summary 2: {s}");
    // The task's log (raylit's stdout) names the frame.
    let log = task_log(&logs, &job, 2);
    let reported = log.lines().filter_map(|l| serde_json::from_str::<Value>(l).ok()).any(|v| v["status"] == "failed" && v["frame"] == 30);
    assert!(reported, "task 2's log has no failed line for frame 30:\n{log}");

    let mut got = listing(&out);
    assert_eq!(got.remove(&frame_name(30)), Some(None), "frame 30's path is still the folder");
    assert!(std::fs::read_dir(out.join(frame_name(30))).unwrap().next().is_none(), "something was written into the folder");
    assert_frames(&got, &want, SMALL.list.clone().filter(|&f| f != 30), "with frame 30 failed");
}
