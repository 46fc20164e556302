//! The Kubernetes Indexed Job `farm/kubernetes/raylit-frames.yaml`. No cluster runs here: the test
//! reads the manifest with PyYAML (well-formed YAML, the fields an Indexed Job of raylit needs, agreeing
//! with each other), then runs its container's command as the job's pods would, one process per
//! completion index with `JOB_COMPLETION_INDEX` set, with the `raylit` under test, `/data` moved to a
//! scratch folder and fewer, smaller frames (0..7 at 32×24); the frames must be byte-identical to one
//! `raylit render` of the same frames.
//!
//! PyYAML comes from the openjd-cli virtual environment (farm::python_with_yaml) or the PATH's
//! `python3`. Without either the test is skipped with a printed reason, except where `CI=true`: there
//! it fails.

use std::process::Command;

use serde_json::Value;

use super::farm::*;

/// `value[path]`, failing with the path when it is missing.
fn at<'a>(value: &'a Value, path: &str) -> &'a Value {
    let v = value.pointer(path).unwrap_or_else(|| panic!("the manifest has no {path}"));
    assert!(!v.is_null(), "{path} is null");
    v
}

#[test]
fn kubernetes_indexed_job_is_well_formed_and_its_pods_render_the_same_frames_as_one_process() {
    let Some(python) = python_with_yaml() else {
        available("kubernetes", false, "a python3 with PyYAML", "the openjd-cli virtual environment of .ci/run, or apt-get install python3-yaml");
        return;
    };
    let manifest = repo().join("farm/kubernetes/raylit-frames.yaml");
    let docs = yaml_documents(&python, &manifest);
    let kinds: Vec<&str> = docs.iter().map(|d| at(d, "/kind").as_str().unwrap()).collect();
    assert_eq!(kinds, ["PersistentVolumeClaim", "Job"]);
    let (claim, job) = (&docs[0], &docs[1]);
    assert_eq!(at(job, "/apiVersion"), "batch/v1");
    assert!(at(claim, "/spec/accessModes").as_array().unwrap().contains(&"ReadWriteMany".into()), "the output volume is shared by pods on any node");

    let spec = at(job, "/spec");
    assert_eq!(at(spec, "/completionMode"), "Indexed");
    let completions = at(spec, "/completions").as_u64().unwrap();
    let parallelism = at(spec, "/parallelism").as_u64().unwrap();
    assert!((1..=completions).contains(&parallelism), "parallelism {parallelism}, completions {completions}");
    assert!(at(spec, "/backoffLimitPerIndex").as_u64().unwrap() >= 1);
    let pod = at(spec, "/template/spec");
    assert_eq!(at(pod, "/restartPolicy"), "Never", "podFailurePolicy needs restartPolicy Never");
    assert!(at(pod, "/terminationGracePeriodSeconds").as_u64().unwrap() >= 60, "time for raylit to finish the frame in flight after SIGTERM");
    let containers = at(pod, "/containers").as_array().unwrap();
    assert_eq!(containers.len(), 1);
    let container = &containers[0];
    let name = at(container, "/name");
    for rule in at(spec, "/podFailurePolicy/rules").as_array().unwrap() {
        if let Some(c) = rule.pointer("/onExitCodes/containerName") {
            assert_eq!(c, name, "a podFailurePolicy rule names another container");
        }
    }
    let volume = at(container, "/volumeMounts/0/name");
    let mount = at(container, "/volumeMounts/0/mountPath").as_str().unwrap();
    let claimed = at(pod, "/volumes").as_array().unwrap().iter().find(|v| at(v, "/name") == volume).expect("the mounted volume");
    assert_eq!(at(claimed, "/persistentVolumeClaim/claimName"), at(claim, "/metadata/name"));

    let mut command: Vec<String> = at(container, "/command").as_array().unwrap().iter().map(|a| a.as_str().expect("a string argument").to_string()).collect();
    assert_eq!(command[..2], ["raylit", "render"], "raylit itself is process 1 (the SIGTERM reaches it)");
    let arg = |cmd: &[String], flag: &str| cmd.iter().position(|a| a == flag).unwrap_or_else(|| panic!("the command has no {flag}")) + 1;
    assert_eq!(command[arg(&command, "--shard")], format!("auto/{completions}"), "--shard auto/N and completions agree");
    assert!(command.contains(&"--skip-existing".to_string()), "a retried index resumes");

    // The pods, here: `mount` in a scratch folder holding the scene, frames 0..7 at 32×24.
    let dir = temp_dir("kubernetes");
    let data = dir.join("data");
    let scene_arg = &command[2];
    let scene_rel = scene_arg.strip_prefix(mount).expect("the scene is on the volume").trim_start_matches('/');
    let scene = data.join(scene_rel);
    std::fs::create_dir_all(scene.parent().unwrap().parent().unwrap()).unwrap();
    let asset_dir = repo().join("assets").join(scene.parent().unwrap().file_name().unwrap());
    std::os::unix::fs::symlink(&asset_dir, scene.parent().unwrap()).unwrap();
    assert!(scene.exists(), "{scene_arg} names a repository asset ({})", scene.display());
    for (flag, value) in [("--frames", "0..7"), ("--width", "32"), ("--height", "24")] {
        let i = arg(&command, flag);
        command[i] = value.into();
    }
    let pattern = command[arg(&command, "-o")].clone();
    let pattern_rel = pattern.strip_prefix(mount).expect("the output is on the volume").trim_start_matches('/');
    for a in &mut command {
        if let Some(rest) = a.strip_prefix(mount) {
            *a = format!("{}{rest}", data.display());
        }
    }
    for index in 0..completions {
        let mut c = Command::new(raylit_exe());
        c.args(&command[1..]).env("JOB_COMPLETION_INDEX", index.to_string());
        // The index variables raylit reads before Kubernetes's (its CI may run inside a Slurm job).
        for v in raylit::shard::INDEX_VARIABLES.iter().map(|(v, _)| *v).filter(|v| *v != "JOB_COMPLETION_INDEX") {
            c.env_remove(v);
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "pod {index}: {}", stderr(&o));
    }
    let out = data.join(pattern_rel).parent().unwrap().to_path_buf();

    // One process: the same command without --shard and --skip-existing, into another folder.
    let file_pattern = std::path::Path::new(pattern_rel).file_name().unwrap().to_str().unwrap().to_string();
    let single_dir = dir.join("single");
    let mut single = command[1..].to_vec();
    let i = arg(&single, "--shard");
    single.drain(i - 1..=i);
    single.retain(|a| a != "--skip-existing");
    let i = arg(&single, "-o");
    single[i] = single_dir.join(&file_pattern).display().to_string();
    let o = Command::new(raylit_exe()).args(&single).output().unwrap();
    assert!(o.status.success(), "single process: {}", stderr(&o));
    let names: Vec<String> = (0..8).map(|f| file_pattern.replace("####", &format!("{f:04}"))).collect();
    assert_eq!(files(&single_dir).into_keys().collect::<Vec<_>>(), names, "the single process's files");
    for name in &names {
        let img = image::open(single_dir.join(name)).unwrap();
        assert_eq!((img.width(), img.height()), (32, 24), "{name}");
    }
    assert_same_files(&single_dir, &out, "the job's pods");
    let _ = std::fs::remove_dir_all(&dir);
    println!("kubernetes: manifest well-formed; {completions} pods (JOB_COMPLETION_INDEX 0..{}) match one process byte for byte", completions - 1);
}
