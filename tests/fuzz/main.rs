//! A structure-aware fuzzer for the loader and the whole pipeline, on stable Rust. Each input is a
//! glTF or GLB of `assets/` with a few mutations ([`mutate`]); it is loaded (under a 1 GiB memory
//! budget and the file-access policy, resolving URIs in the asset's own folder), its animations
//! read, a small frame rendered at two times, its pose written as a GLB, its `info` text made, and
//! (up to 2000 triangles) the posed scene baked into a 64-texel atlas and written. Errors are the
//! expected outcome; a panic, or an input that uses more than [`HANG`] of processor time (or
//! [`HANG_WALL`] of wall time), is a failure: the input is written to `target/fuzz-failures/` and
//! the test fails naming it. Copy such a file into `tests/fuzz/regressions/` once fixed: `regressions_load_without_a_crash` replays
//! every file there.
//!
//! - The fixed-seed run in CI: `cargo test --test fuzz` (`RAYLIT_FUZZ_ITERATIONS`, default 5000;
//!   `RAYLIT_FUZZ_SEED`, default 1).
//! - A long run: `RAYLIT_FUZZ_SECONDS=3600 RAYLIT_FUZZ_SEED=$RANDOM cargo test --release --test fuzz
//!   fixed_seed -- --nocapture` (runs until the time is up, whatever the iteration count).
//!
//! An allocation the memory budget does not cover, or a stack overflow, aborts the process instead
//! of failing one input: the progress line printed each minute bounds the iteration, and the same
//! seed with `RAYLIT_FUZZ_ITERATIONS` set replays the inputs up to it (the mutations depend on the
//! seed alone; `RAYLIT_FUZZ_FROM=N` skips running those before iteration N). A hang's input is saved
//! like a panic's.

mod mutate;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use raylit::import::{load_animations, load_gltf_slice, LoadOptions};
use raylit::{BvhCache, RenderSettings};

/// An input that uses more processor time than this (all threads together) is reported as a hang.
/// Processor time, not wall time, so that a long run beside other work (at a low priority) does not
/// report an input that was merely waiting for a processor.
const HANG: Duration = Duration::from_secs(60);
/// An input that takes longer than this in wall time is reported as a hang whatever the processor
/// time (a wait on something that never comes).
const HANG_WALL: Duration = Duration::from_secs(900);

/// Processor time of the whole process so far, in milliseconds.
fn cpu_ms() -> u64 {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: a valid clock id and a pointer to a timespec we own.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) };
    t.tv_sec as u64 * 1000 + t.tv_nsec as u64 / 1_000_000
}
/// Inputs larger than this are left out of the corpus (the run stays quick).
const MAX_INPUT: u64 = 2 << 20;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Every `.gltf` and `.glb` under `assets/`, sorted, with its folder.
fn corpus() -> Vec<(PathBuf, Vec<u8>)> {
    let mut files = Vec::new();
    let mut dirs = vec![repo().join("assets")];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "gltf" || x == "glb") && e.metadata().is_ok_and(|m| m.len() <= MAX_INPUT) {
                files.push(p);
            }
        }
    }
    files.sort();
    files.into_iter().map(|p| {
        let bytes = std::fs::read(&p).unwrap();
        (p, bytes)
    }).collect()
}

/// The pipeline on one input; whether it loaded (a refused file is the usual outcome). A panic
/// propagates to the caller.
fn run(bytes: &[u8], dir: &Path, name: &str) -> bool {
    let options = LoadOptions { max_memory: Some(1 << 30), ..Default::default() };
    let Ok(mut scene) = load_gltf_slice(bytes, Some(dir), name, &options) else { return false };
    let _ = raylit::info::describe(&scene, name);
    let animations = load_animations(&mut scene).unwrap_or_default();
    let clip = animations.choose(None).ok().flatten();
    let duration = clip.map_or(0.0, |c| animations.clips[c].duration);
    let settings = RenderSettings { width: 12, height: 8, ..Default::default() };
    let mut cache = BvhCache::default();
    for t in [0.0, 0.5 * duration] {
        let _ = raylit::animation::render_animated_frame(&mut scene.world, &animations, clip, t, &mut cache, &settings);
    }
    raylit::pose::pose_world(&mut scene.world, &animations, clip, duration);
    let _ = raylit::pose::posed_glb(&scene.world);
    // The posed scene baked into a small atlas (UVs generated or repacked), where it is small enough
    // for the run to stay quick.
    let triangles: usize = scene.world.query::<&raylit::Mesh>().iter().map(|m| m.0.triangle_count()).sum();
    if triangles <= MAX_BAKED_TRIANGLES {
        let atlas = raylit::bake::AtlasSettings { page_size: 64, ..Default::default() };
        let settings = raylit::bake::BakeSettings { atlas: Some(atlas), leak_rays: 0, ..Default::default() };
        if let Ok(out) = raylit::bake::bake(&scene.world, &settings, &mut |_| std::ops::ControlFlow::Continue(())) {
            let _ = raylit::bake::write_bake(&out, &std::env::temp_dir().join(format!("raylit-fuzz-bake-{}", std::process::id())), &Default::default());
        }
    }
    true
}

/// Scenes with more triangles than this are not baked.
const MAX_BAKED_TRIANGLES: usize = 2000;

/// Runs `iterations` mutated inputs (or until `seconds` are up) from `seed`; the failures' files.
fn fuzz(seed: u64, iterations: u64, seconds: Option<u64>) -> Vec<PathBuf> {
    let corpus = corpus();
    assert!(corpus.len() > 100, "the corpus is assets/: {} files found", corpus.len());
    let out = repo().join("target/fuzz-failures");
    // The input running now, and when it started (seconds since `epoch` + 1; 0: none) and the
    // process's processor time then.
    let current = Arc::new(AtomicU64::new(0));
    let started = Arc::new(AtomicU64::new(0));
    let started_cpu = Arc::new(AtomicU64::new(0));
    // The input running now and its corpus file's name, which the watchdog saves on a hang.
    let running: Arc<Mutex<(Vec<u8>, String)>> = Arc::default();
    let epoch = Instant::now();
    // A watchdog: an input running longer than HANG cannot be stopped from inside, so the watchdog
    // names it and ends the process.
    {
        let (current, started, started_cpu, running, out) = (current.clone(), started.clone(), started_cpu.clone(), running.clone(), out.clone());
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_secs(1));
            let since = started.load(Ordering::SeqCst);
            let cpu = cpu_ms().saturating_sub(started_cpu.load(Ordering::SeqCst));
            let wall = (epoch.elapsed().as_secs() + 1).saturating_sub(since);
            if since > 0 && (cpu > HANG.as_millis() as u64 || wall > HANG_WALL.as_secs()) {
                let i = current.load(Ordering::SeqCst);
                let (input, name) = running.lock().unwrap_or_else(|e| e.into_inner()).clone();
                let file = failure_file(&out, seed, i, &name, &input);
                let _ = std::fs::create_dir_all(&out).and_then(|()| std::fs::write(&file, &input));
                eprintln!("fuzz: seed {seed} iteration {i} has used {cpu} ms of processor time ({wall} s): a hang; input saved as {}", file.display());
                std::process::exit(70);
            }
        });
    }
    // Iterations before this one are generated (the mutations depend on the seed alone) but not run:
    // a replay of a long run's late iteration starts at once.
    let from = env_u64("RAYLIT_FUZZ_FROM").unwrap_or(0);
    // Three inputs in four start from a file that loads as it is, so that most mutants get past the
    // parser into the importer, the animation, the renderer and the pose writer.
    let loadable: Vec<&(PathBuf, Vec<u8>)> = corpus
        .iter()
        .filter(|(p, b)| catch_unwind(AssertUnwindSafe(|| run(b, p.parent().unwrap(), "corpus"))).unwrap_or(false))
        .collect();
    assert!(loadable.len() > 30, "{} files of the corpus load", loadable.len());
    let deadline = seconds.map(|s| Instant::now() + Duration::from_secs(s));
    let mut rng = mutate::Rng::new(seed);
    let mut failures = Vec::new();
    let (mut i, mut loaded) = (0u64, 0u64);
    let (begun, mut reported) = (Instant::now(), Instant::now());
    while deadline.map_or(i < iterations, |d| Instant::now() < d) {
        // A line a minute: an abort (which no `catch_unwind` sees) is then bounded to the last
        // minute's iterations, and `RAYLIT_FUZZ_ITERATIONS` with the same seed replays up to it.
        if reported.elapsed() >= Duration::from_secs(60) {
            eprintln!("fuzz: seed {seed}: {i} inputs in {:.0} s, {loaded} loaded, {} failures", begun.elapsed().as_secs_f64(), failures.len());
            reported = Instant::now();
        }
        let (path, original) = if rng.below(4) == 0 { rng.pick(&corpus) } else { *rng.pick(&loadable) };
        let input = mutate::mutate(original, &mut rng);
        let dir = path.parent().unwrap();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if i < from {
            i += 1;
            continue;
        }
        *running.lock().unwrap_or_else(|e| e.into_inner()) = (input.clone(), name.clone());
        current.store(i, Ordering::SeqCst);
        started_cpu.store(cpu_ms(), Ordering::SeqCst);
        started.store(epoch.elapsed().as_secs() + 1, Ordering::SeqCst);
        let result = catch_unwind(AssertUnwindSafe(|| run(&input, dir, &name)));
        started.store(0, Ordering::SeqCst);
        loaded += u64::from(matches!(result, Ok(true)));
        if let Err(panic) = result {
            let message = panic.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| panic.downcast_ref::<String>().cloned()).unwrap_or_default();
            std::fs::create_dir_all(&out).unwrap();
            let file = failure_file(&out, seed, i, &name, &input);
            std::fs::write(&file, &input).unwrap();
            eprintln!("fuzz: {} panicked: {message}", file.display());
            failures.push(file);
        }
        i += 1;
    }
    println!(
        "fuzz: seed {seed}: {i} inputs from {} files ({} of which load unmutated), {loaded} loaded and rendered, the rest refused; {} failures",
        corpus.len(),
        loadable.len(),
        failures.len()
    );
    failures
}

/// Where a failing input is saved: `seed<S>-iter<I>-<corpus file>.<gltf|glb>` in `out`.
fn failure_file(out: &Path, seed: u64, i: u64, name: &str, input: &[u8]) -> PathBuf {
    let ext = if input.starts_with(b"glTF") { "glb" } else { "gltf" };
    out.join(format!("seed{seed}-iter{i}-{}.{ext}", name.replace('.', "_")))
}

fn env_u64(name: &str) -> Option<u64> {
    std::env::var(name).ok().map(|v| v.parse().unwrap_or_else(|_| panic!("{name}={v}: not a number")))
}

#[test]
fn fixed_seed_run_finds_no_panic_and_no_hang() {
    let seed = env_u64("RAYLIT_FUZZ_SEED").unwrap_or(1);
    let failures = fuzz(seed, env_u64("RAYLIT_FUZZ_ITERATIONS").unwrap_or(5000), env_u64("RAYLIT_FUZZ_SECONDS"));
    assert!(failures.is_empty(), "inputs that panicked: {failures:?}");
}

#[test]
fn regressions_load_without_a_crash() {
    let dir = repo().join("tests/fuzz/regressions");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|x| x == "gltf" || x == "glb")).collect();
    files.sort();
    for f in &files {
        let bytes = std::fs::read(f).unwrap();
        // Resolved against the regressions folder: what they name outside it is refused.
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        if let Err(p) = catch_unwind(AssertUnwindSafe(|| run(&bytes, &dir, &name))) {
            panic!("{}: panicked again: {:?}", f.display(), p.downcast_ref::<String>().map(String::as_str).or(p.downcast_ref::<&str>().copied()));
        }
    }
}

#[test]
fn mutations_are_deterministic_and_change_the_input() {
    let corpus = corpus();
    let (a, b) = (mutate::mutate(&corpus[0].1, &mut mutate::Rng::new(7)), mutate::mutate(&corpus[0].1, &mut mutate::Rng::new(7)));
    assert_eq!(a, b, "a seed replays the same mutation");
    let changed = (0..50).filter(|&s| mutate::mutate(&corpus[s as usize % corpus.len()].1, &mut mutate::Rng::new(s)) != corpus[s as usize % corpus.len()].1).count();
    assert!(changed >= 40, "{changed} of 50 mutations changed their input");
}
