//! A structure-aware fuzzer for the loader and the whole pipeline, on stable Rust. Each input is a
//! glTF or GLB of `assets/` with a few mutations ([`mutate`]); it is loaded (under a 1 GiB memory
//! budget and the file-access policy, resolving URIs in the asset's own folder), its animations
//! read, a small frame rendered at two times, its pose written as a GLB, its `info` text made, and
//! (up to 2000 triangles) the posed scene baked into a 64-texel atlas and written.
//! Errors are the expected outcome; a panic, or an input that takes longer than [`HANG`], is a
//! failure: the input is written to `target/fuzz-failures/` and the test fails naming it. Copy such
//! a file into `tests/fuzz/regressions/` once fixed: `regressions_load_without_a_crash` replays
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
//! seed alone).

mod mutate;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use raylit::import::{load_animations, load_gltf_slice, LoadOptions};
use raylit::{BvhCache, RenderSettings};

/// An input that takes longer than this is reported as a hang.
const HANG: Duration = Duration::from_secs(60);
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
    // The input running now, and when it started (seconds since `epoch` + 1; 0: none).
    let current = Arc::new(AtomicU64::new(0));
    let started = Arc::new(AtomicU64::new(0));
    let epoch = Instant::now();
    // A watchdog: an input running longer than HANG cannot be stopped from inside, so the watchdog
    // names it and ends the process.
    {
        let (current, started) = (current.clone(), started.clone());
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_secs(1));
            let since = started.load(Ordering::SeqCst);
            if since > 0 && epoch.elapsed().as_secs() + 1 - since > HANG.as_secs() {
                eprintln!("fuzz: seed {seed} iteration {} has run for more than {HANG:?}: a hang", current.load(Ordering::SeqCst));
                std::process::exit(70);
            }
        });
    }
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
        current.store(i, Ordering::SeqCst);
        started.store(epoch.elapsed().as_secs() + 1, Ordering::SeqCst);
        let result = catch_unwind(AssertUnwindSafe(|| run(&input, dir, &name)));
        started.store(0, Ordering::SeqCst);
        loaded += u64::from(matches!(result, Ok(true)));
        if let Err(panic) = result {
            let message = panic.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| panic.downcast_ref::<String>().cloned()).unwrap_or_default();
            std::fs::create_dir_all(&out).unwrap();
            let ext = if input.starts_with(b"glTF") { "glb" } else { "gltf" };
            let file = out.join(format!("seed{seed}-iter{i}-{}.{ext}", name.replace('.', "_")));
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
