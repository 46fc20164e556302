//! The command line as a user meets it: exit codes, readable errors, files written, same bytes for any
//! thread count.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn raylit(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_raylit")).args(args).output().expect("raylit runs")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("raylit-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn asset(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets").join(rel).display().to_string()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn renders_the_default_scene_with_no_scene_argument() {
    let dir = temp_dir("default");
    let out = dir.join("default.png");
    let o = raylit(&["render", "-o", out.to_str().unwrap(), "--width", "96", "--height", "54"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let img = image::open(&out).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (96, 54));
    // The default scene is lit: plenty of pixels are neither black nor saturated.
    let lit = img.pixels().filter(|p| p.0.iter().any(|&c| c > 20 && c < 250)).count();
    assert!(lit > 96 * 54 / 4, "only {lit} lit pixels");
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "no temporary files left behind");
}

#[test]
fn one_and_two_threads_write_identical_bytes() {
    let dir = temp_dir("threads");
    let (a, b) = (dir.join("one.png"), dir.join("two.png"));
    for (path, threads) in [(&a, "1"), (&b, "2")] {
        let o = raylit(&["render", "-o", path.to_str().unwrap(), "--width", "120", "--height", "80", "--spp", "2", "--threads", threads]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
}

#[test]
fn exr_output_is_linear_and_png_is_srgb_of_the_same_film() {
    let dir = temp_dir("exr");
    let (png, exr) = (dir.join("a.png"), dir.join("a.exr"));
    for p in [&png, &exr] {
        let o = raylit(&["render", "-o", p.to_str().unwrap(), "--width", "40", "--height", "30"]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let lin = image::open(&exr).unwrap().to_rgb32f();
    let srgb = image::open(&png).unwrap().to_rgb8();
    for (l, s) in lin.pixels().zip(srgb.pixels()) {
        for c in 0..3 {
            assert_eq!(raylit::output::srgb8(l.0[c]), s.0[c]);
        }
    }
}

#[test]
fn renders_a_gltf_file_through_a_named_and_an_indexed_camera() {
    let dir = temp_dir("cameras");
    let scene = asset("Cameras/Cameras.gltf");
    for cam in ["0", "1"] {
        let out = dir.join(format!("cam{cam}.png"));
        let o = raylit(&["render", &scene, "-o", out.to_str().unwrap(), "--width", "32", "--height", "32", "--camera", cam]);
        assert!(o.status.success(), "camera {cam}: {}", stderr(&o));
        assert!(out.exists());
    }
    let o = raylit(&["render", &scene, "-o", dir.join("x.png").to_str().unwrap(), "--camera", "no such camera"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no such camera"), "{}", stderr(&o));
}

#[test]
fn a_missing_file_is_a_readable_error_with_exit_code_1() {
    let o = raylit(&["render", "/nonexistent/scene.gltf", "-o", "/tmp/never.png"]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("/nonexistent/scene.gltf"), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    assert!(!Path::new("/tmp/never.png").exists());
}

#[test]
fn a_broken_file_is_a_readable_error_and_writes_nothing() {
    let dir = temp_dir("broken");
    let bad = dir.join("broken.gltf");
    std::fs::write(&bad, b"{ \"asset\": { \"version\": \"2.0\" }, \"nodes\": [ { \"mesh\": 7 } ] ").unwrap();
    let out = dir.join("out.png");
    let o = raylit(&["render", bad.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("broken.gltf") && !e.contains("panicked"), "{e}");
    assert!(!out.exists());
    // An invalid file from the validator suite that the gltf crate itself panics on.
    let o = raylit(&["info", &asset("glTF-Validator-tests/base/mesh/unresolved_positions.gltf")]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("unresolved_positions.gltf"));
}

#[test]
fn usage_errors_exit_with_code_2() {
    for args in [
        &["render", "--width", "0"][..],
        &["render", "--spp", "zero"],
        &["render", "--light", "1,2"],
        &["render", "--threads", "0", "-o", "/tmp/x.png"],
        &["no-such-command"],
    ] {
        let o = raylit(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    }
    // An output format raylit does not write is a usage error, found before the scene is loaded.
    let o = raylit(&["render", "no-such-scene.gltf", "-o", "/tmp/raylit-test.bmp"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("raylit-test.bmp: unknown image format") && !stderr(&o).contains("no-such-scene"), "{}", stderr(&o));
}

#[test]
fn info_lists_what_the_scene_contains() {
    let o = raylit(&["info", &asset("LightsPunctualLamp/LightsPunctualLamp.gltf")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("5 point"), "{s}");
    let o = raylit(&["info", &asset("TriangleWithoutIndices/TriangleWithoutIndices.gltf")]);
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("default light"), "{s}");
}

#[test]
fn profile_takes_the_packet_width_fallback_leaf_test_and_preset_it_is_asked_for() {
    let d = temp_dir("profile");
    let json = d.join("p.json");
    let o = raylit(&[
        "profile", "--width", "32", "--height", "24", "--repeat", "1", "--threads", "1", "--isa", "scalar", "--fallback-below", "1",
        "--bvh", "fast", "--no-grouped-leaves", "--json", json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(report["isa"], "scalar");
    assert_eq!(report["lanes"], 8);
    assert_eq!(report["fallback_below"], 1);
    assert_eq!(report["grouped_leaves"], false);
    assert!(report["single_ray_kernels"].as_str().is_some_and(|k| !k.is_empty()), "the single-ray kernels are reported");
    assert_eq!(report["images_identical"], true);
    for args in [&["profile", "--isa", "mmx"][..], &["profile", "--bvh", "best"], &["profile", "--fallback-below", "0"], &["profile", "--tile-size", "0"], &["profile", "--tile-size", "257"]] {
        let o = raylit(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(args[1]), "{args:?} names the option: {}", stderr(&o));
    }
}

#[test]
fn profile_rays_traces_a_ray_file_and_refuses_bad_files_and_options() {
    use raylit::profile::ray_file::{write_hits, write_rays, RaySlots, ReferenceHits};
    use raylit::systems::glam::Vec3;
    use raylit::systems::accel::ray::Ray;
    let d = temp_dir("profile-rays");
    let rays = d.join("r.rays");
    let mut slots = RaySlots::default();
    for i in 0..40 {
        let target = Vec3::new(-2.0 + 0.1 * i as f32, 0.5, 0.0);
        let eye = Vec3::new(0.0, 1.5, 6.0);
        slots.rays.push(if i % 7 == 3 { RaySlots::EMPTY } else { Ray::new(eye, (target - eye).normalize(), 0.0, f32::INFINITY) });
    }
    write_rays(&rays, &slots).unwrap();
    let json = d.join("r.json");
    let o = raylit(&["profile-rays", "--rays", rays.to_str().unwrap(), "--repeat", "1", "--threads", "1", "--order", "grouped", "--json", json.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(report["rays"], slots.ray_count());
    assert_eq!(report["slots"], 40);
    assert_eq!(report["order"], "grouped");
    assert_eq!(report["query"], "closest");
    assert_eq!(report["paths_identical"], true);
    assert!(report["packet"]["mrays_per_s"].as_f64().unwrap() > 0.0);

    // Occlusion answers given for a closest-hit run: a usage error naming the file.
    let hits = d.join("r.hits");
    write_hits(&hits, &ReferenceHits::Occlusion(vec![Some(false); 40])).unwrap();
    let o = raylit(&["profile-rays", "--rays", rays.to_str().unwrap(), "--hits", hits.to_str().unwrap(), "--repeat", "1"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("r.hits") && stderr(&o).contains("--occlusion"), "{}", stderr(&o));
    let o = raylit(&["profile-rays", "--rays", rays.to_str().unwrap(), "--hits", hits.to_str().unwrap(), "--repeat", "1", "--occlusion"]);
    assert!(o.status.success(), "{}", stderr(&o));

    // A truncated ray file: exit code 1, the file and the problem named.
    let bytes = std::fs::read(&rays).unwrap();
    std::fs::write(&rays, &bytes[..bytes.len() - 3]).unwrap();
    let o = raylit(&["profile-rays", "--rays", rays.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("r.rays") && stderr(&o).contains("header announces 40 slots"), "{}", stderr(&o));
    let o = raylit(&["profile-rays", "--rays", rays.to_str().unwrap(), "--order", "zigzag"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--order zigzag"), "{}", stderr(&o));
}

#[test]
fn profile_dumps_the_frames_rays_for_another_tracer() {
    let d = temp_dir("dump-rays");
    let prefix = d.join("frame");
    let o = raylit(&["profile", "--width", "24", "--height", "16", "--repeat", "1", "--isa", "scalar", "--dump-rays", prefix.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    for kind in ["primary", "shadow"] {
        let path = d.join(format!("frame.{kind}.rays"));
        let slots = raylit::profile::ray_file::read_rays(&path).unwrap();
        assert_eq!(slots.rays.len() % 8, 0, "{kind}: whole packets of the scalar twin's 8 lanes");
        assert!(slots.ray_count() > 0, "{kind}");
        assert!(String::from_utf8_lossy(&o.stdout).contains(&format!("wrote {}", path.display())));
    }
    assert_eq!(raylit::profile::ray_file::read_rays(&d.join("frame.primary.rays")).unwrap().ray_count(), 24 * 16);
    // Another tile size: the same camera rays in another order.
    let other = d.join("tiles8");
    let o = raylit(&["profile", "--width", "24", "--height", "16", "--repeat", "1", "--isa", "scalar", "--tile-size", "8", "--dump-rays", other.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rays = |p: &Path| {
        let slots = raylit::profile::ray_file::read_rays(p).unwrap();
        let mut bits: Vec<[u32; 6]> = slots.rays.iter().filter(|r| !raylit::profile::ray_file::RaySlots::is_empty_slot(r)).map(|r| [r.origin.x, r.origin.y, r.origin.z, r.direction.x, r.direction.y, r.direction.z].map(f32::to_bits)).collect();
        let order = bits.clone();
        bits.sort_unstable();
        (order, bits)
    };
    let ((order32, set32), (order8, set8)) = (rays(&d.join("frame.primary.rays")), rays(&d.join("tiles8.primary.rays")));
    assert_eq!(set32, set8, "the same rays");
    assert_ne!(order32, order8, "in another order");
}

/// Writes a one-triangle `.gltf` (with its `.bin`) into `dir`; `root_extra` adds root properties.
fn write_triangle_gltf(dir: &Path, name: &str, root_extra: &str) -> String {
    let bin: Vec<u8> = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]].iter().flatten().flat_map(|c| c.to_le_bytes()).collect();
    std::fs::write(dir.join(format!("{name}.bin")), &bin).unwrap();
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},{root_extra}"scene":0,"scenes":[{{"nodes":[0,1]}}],
        "nodes":[{{"mesh":0}},{{"camera":0,"translation":[0.3,0.3,2]}}],
        "cameras":[{{"type":"perspective","perspective":{{"yfov":0.8,"znear":0.1}}}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
        "buffers":[{{"uri":"{name}.bin","byteLength":36}}],"bufferViews":[{{"buffer":0,"byteLength":36}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}]}}"#
    );
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, json).unwrap();
    path.display().to_string()
}

#[test]
fn a_camera_that_can_show_nothing_is_an_error_naming_the_file_and_the_camera() {
    let d = temp_dir("degenerate-camera");
    let good = r#""cameras":[{"type":"perspective","perspective":{"yfov":0.8,"znear":0.1}}]"#;
    let cases = [
        ("wide", r#""cameras":[{"name":"fisheye","type":"perspective","perspective":{"yfov":3.5,"znear":0.1}}]"#, "yfov 3.5 rad is not between 0 and π"),
        ("planes", r#""cameras":[{"name":"shut","type":"perspective","perspective":{"yfov":0.8,"znear":0.1,"zfar":0.05}}]"#, "zfar 0.05 is not beyond znear 0.1"),
        ("flat", r#""cameras":[{"name":"slit","type":"orthographic","orthographic":{"xmag":0,"ymag":1,"znear":0,"zfar":10}}]"#, "xmag 0, ymag 1 is zero"),
    ];
    for (name, camera, why) in cases {
        let scene = write_triangle_gltf(&d, name, "");
        let json = std::fs::read_to_string(&scene).unwrap();
        assert!(json.contains(good));
        std::fs::write(&scene, json.replace(good, camera)).unwrap();
        let png = d.join(format!("{name}.png"));
        let o = raylit(&["render", &scene, "-o", png.to_str().unwrap(), "--width", "8", "--height", "8"]);
        assert_eq!(o.status.code(), Some(1), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains(&scene) && stderr(&o).contains("camera 0 '") && stderr(&o).contains(why), "{name}: {}", stderr(&o));
        assert!(!png.exists(), "{name}: nothing written");
        let o = raylit(&["info", &scene]);
        assert!(o.status.success(), "{name}: info describes the file: {}", stderr(&o));
        assert!(String::from_utf8_lossy(&o.stdout).contains(why), "{name}: info warns: {}", String::from_utf8_lossy(&o.stdout));
    }
}

/// The one-triangle scene of [`write_triangle_gltf`] with every length (vertices, camera position,
/// near plane) multiplied by `scale`.
fn write_scaled_triangle(dir: &Path, name: &str, scale: f32) -> String {
    let v = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]].map(|p| p.map(|c| c * scale));
    let bin: Vec<u8> = v.iter().flatten().flat_map(|c| c.to_le_bytes()).collect();
    std::fs::write(dir.join(format!("{name}.bin")), &bin).unwrap();
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0,1]}}],
        "nodes":[{{"mesh":0}},{{"camera":0,"translation":[{c:e},{c:e},{z:e}]}}],
        "cameras":[{{"type":"perspective","perspective":{{"yfov":0.8,"znear":{n:e}}}}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
        "buffers":[{{"uri":"{name}.bin","byteLength":36}}],"bufferViews":[{{"buffer":0,"byteLength":36}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[{scale:e},{scale:e},0]}}]}}"#,
        c = 0.3 * scale,
        z = 2.0 * scale,
        n = 0.1 * scale,
    );
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, json).unwrap();
    path.display().to_string()
}

#[test]
fn a_scene_too_large_or_too_small_for_single_precision_is_warned_about_and_sensible_sizes_render_alike() {
    let d = temp_dir("scale");
    let render = |name: &str, scale: f32| {
        let scene = write_scaled_triangle(&d, name, scale);
        let png = d.join(format!("{name}.png"));
        let o = raylit(&["render", &scene, "-o", png.to_str().unwrap(), "--width", "32", "--height", "32"]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        (image::open(&png).unwrap().to_rgb8(), stderr(&o))
    };
    let (unit, quiet) = render("unit", 1.0);
    assert!(!quiet.contains("single-precision"), "{quiet}");
    let covered = unit.pixels().filter(|p| p.0 != unit.get_pixel(0, 0).0).count();
    assert!(covered > 100, "the triangle covers part of the image ({covered} pixels)");
    // Inside the limits the image is the unit scene's, give or take pixels on the edges (at 1e11 m
    // a triangle's |e1 × e2|² passes f32::MAX: the geometric normal must come from scaled edges).
    for (name, scale) in [("large", 1e11f32), ("small", 1e-11)] {
        let (image, warned) = render(name, scale);
        assert!(!warned.contains("single-precision"), "{name}: {warned}");
        let differ = image.pixels().zip(unit.pixels()).filter(|(a, b)| a.0.iter().zip(b.0).any(|(x, y)| x.abs_diff(y) > 2)).count();
        assert!(differ <= 8, "{name}: {differ} of 1024 pixels differ from the unit scene");
    }
    for (name, scale, what) in [("huge", 1e14f32, "scale the scene down"), ("tiny", 1e-14, "scale the scene up")] {
        let (_, warned) = render(name, scale);
        assert_eq!(warned.matches("single-precision").count(), 1, "{name}: {warned}");
        assert!(warned.contains(what), "{name}: {warned}");
    }
}

#[test]
fn render_and_bake_warn_once_about_an_extension_raylit_does_not_implement() {
    let d = temp_dir("extensions");
    let scene = write_triangle_gltf(&d, "clearcoat", r#""extensionsUsed":["KHR_materials_clearcoat"],"#);
    let png = d.join("clearcoat.png");
    let o = raylit(&["render", &scene, "-o", png.to_str().unwrap(), "--width", "8", "--height", "8"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stderr(&o).matches("KHR_materials_clearcoat").count(), 1, "{}", stderr(&o));
    let baked = d.join("baked");
    let o = raylit(&["bake", &scene, "-o", baked.to_str().unwrap(), "--vertex"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stderr(&o).matches("KHR_materials_clearcoat").count(), 1, "{}", stderr(&o));
    let o = raylit(&["info", &scene]);
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("extensions used: KHR_materials_clearcoat (not implemented: KHR_materials_clearcoat)"), "{s}");
}

#[test]
fn a_file_with_animation_pointer_channels_is_described_but_not_rendered() {
    let d = temp_dir("pointer");
    let scene = write_triangle_gltf(
        &d,
        "pointer",
        r#""extensionsUsed":["KHR_animation_pointer"],"animations":[{"samplers":[{"input":0,"output":0}],
           "channels":[{"sampler":0,"target":{"path":"pointer","extensions":{"KHR_animation_pointer":{"pointer":"/cameras/0/perspective/yfov"}}}}]}],"#,
    );
    let o = raylit(&["info", &scene]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("1 KHR_animation_pointer channel(s)"));
    let png = d.join("pointer.png");
    let o = raylit(&["render", &scene, "-o", png.to_str().unwrap(), "--width", "8", "--height", "8"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("pointer.gltf") && stderr(&o).contains("KHR_animation_pointer"), "{}", stderr(&o));
    assert!(!png.exists(), "nothing written");
}

#[test]
fn accuracy_writes_its_report_and_recommends_within_a_budget() {
    let dir = temp_dir("accuracy");
    let out = dir.join("report");
    let quick = ["accuracy", "--width", "32", "--height", "24", "--spp", "1,4", "--converged-spp", "8", "--min-sample-ms", "0", "--min-passes", "1", "--time-budget", "0"];
    let mut args: Vec<&str> = quick.to_vec();
    args.extend(["-o", out.to_str().unwrap(), "--recommend", "--max-flip", "1"]);
    let o = raylit(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("recommended: "), "{stdout}");
    let csv = std::fs::read_to_string(out.join("accuracy.csv")).unwrap();
    let svg = std::fs::read_to_string(out.join("accuracy.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("Pareto front"));
    let maps = std::fs::read_dir(out.join("flip")).unwrap().count();
    assert_eq!(maps, csv.lines().count() - 1, "one FLIP map per row");
    // A budget is required with --recommend, and checked before anything is loaded.
    let mut args: Vec<&str> = quick.to_vec();
    args.extend(["-o", out.to_str().unwrap(), "--recommend", "/nonexistent/scene.gltf"]);
    let o = raylit(&args);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--max-flip"), "{}", stderr(&o));
}

#[test]
fn accuracy_sequence_times_the_refit_ratios_and_render_checks_its_ratio() {
    let dir = temp_dir("accuracy-sequence");
    let out = dir.join("report");
    let scene = asset("RiggedSimple/RiggedSimple.glb");
    let args = [
        "accuracy", &scene, "--sequence", "--sequence-frames", "4", "--refit-ratios", "0,inf", "--width", "24", "--height", "18",
        "--min-sample-ms", "0", "--min-passes", "1", "--time-budget", "0", "-o", out.to_str().unwrap(),
    ];
    let o = raylit(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("accuracy-sequence.csv")).unwrap();
    let ratios: Vec<&str> = csv.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
    assert_eq!(ratios, ["1.5", "0", "inf"], "{csv}");
    // Ratio 0 rebuilds all 3 frames after the first; inf none.
    let rebuilds: Vec<&str> = csv.lines().skip(1).map(|l| l.split(',').nth(9).unwrap()).collect();
    assert_eq!(rebuilds[1..], ["3", "0"], "{csv}");
    // A static scene has nothing to refit: a failure naming why.
    let o = raylit(&["accuracy", "--sequence", "--sequence-frames", "2", "--width", "8", "--height", "6", "-o", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("nothing to refit"), "{}", stderr(&o));
    // A negative ratio is a usage error before loading.
    let o = raylit(&["render", "/nonexistent/scene.gltf", "--frames", "0..1", "--refit-rebuild-ratio", "-1", "-o", dir.join("f.png").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--refit-rebuild-ratio"), "{}", stderr(&o));
}

#[test]
fn info_json_and_pose_give_submit_scripts_and_viewers_what_they_need() {
    let fox = asset("Fox/Fox.gltf");
    let o = raylit(&["info", &fox, "--json", "--fps", "30"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let anims = j["animations"].as_array().unwrap();
    assert_eq!(anims.len(), 3);
    assert_eq!(anims[2]["name"], "Run");
    // Run lasts 1.1583 s: frames 0..34 at 30 fps (34 / 30 = 1.133 s), 35 as a loop.
    assert_eq!((anims[2]["frames"].as_u64(), anims[2]["loop_frames"].as_u64()), (Some(35), Some(35)));
    assert_eq!(j["scene_triangles"], 576);
    assert!(j.get("instances").is_none(), "bounds per instance only with --time");
    // Instance bounds at a time differ from the rest pose's.
    let at = |t: &str| -> serde_json::Value {
        let o = raylit(&["info", &fox, "--json", "--time", t, "--animation", "Run"]);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let (a, b) = (at("0"), at("0.5"));
    assert_eq!(a["instances"].as_array().unwrap().len(), 1);
    assert_ne!(a["instances"][0]["max"], b["instances"][0]["max"], "the fox moves");
    // pose: a GLB that raylit itself loads back, with the posed bounds.
    let dir = temp_dir("pose");
    let glb = dir.join("fox.glb");
    let o = raylit(&["pose", &fox, "--animation", "Run", "--time", "0.5", "-o", glb.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = raylit(&["info", glb.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let p: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(p["scene_triangles"], 576);
    assert!(p["animations"].as_array().unwrap().is_empty());
    for k in 0..3 {
        let (got, want) = (p["bounds"]["min"][k].as_f64().unwrap(), b["instances"][0]["min"][k].as_f64().unwrap());
        assert!((got - want).abs() <= 1e-4 * want.abs().max(1.0), "axis {k}: {got} vs {want}");
    }
    let o = raylit(&["pose", &fox, "-o", dir.join("fox.gltf").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "a .gltf name is a usage error");
}

#[test]
fn a_scene_reads_outside_its_folder_only_with_allow_path() {
    let dir = temp_dir("allow-path");
    std::fs::create_dir_all(dir.join("scene")).unwrap();
    let triangle: Vec<u8> = [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0].iter().flat_map(|f| f.to_le_bytes()).collect();
    std::fs::write(dir.join("shared.bin"), &triangle).unwrap();
    let doc = serde_json::json!({
        "asset": {"version": "2.0"},
        "buffers": [{"uri": "../shared.bin", "byteLength": 36}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}], "scene": 0
    });
    let scene = dir.join("scene/scene.gltf");
    std::fs::write(&scene, serde_json::to_vec(&doc).unwrap()).unwrap();
    let out = dir.join("out.png");
    let o = raylit(&["render", scene.to_str().unwrap(), "--width", "8", "--height", "8", "-o", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("'../shared.bin' is not read") && stderr(&o).contains("--allow-path"), "{}", stderr(&o));
    assert!(!out.exists());
    let o = raylit(&["render", scene.to_str().unwrap(), "--width", "8", "--height", "8", "-o", out.to_str().unwrap(), "--allow-path", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.is_file());
}

#[test]
fn sigterm_cancels_a_bake_with_143_and_leaves_the_previous_bake_as_it_was() {
    let dir = temp_dir("bake-sigterm");
    let out = dir.join("baked");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("manifest.json"), b"the previous bake").unwrap();
    // A bake far longer than the wait below: 2048² texels, 16 samples each, 16 AO rays per sample.
    let scene = write_textured_quad(&dir, "quad.bin");
    let mut child = Command::new(env!("CARGO_BIN_EXE_raylit"))
        .args(["bake", &scene, "--resolution", "2048", "--supersample", "4", "--ao", "16", "-o"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    assert!(child.try_wait().unwrap().is_none(), "the bake ended before the signal");
    // SAFETY: kill with a valid signal on our own child.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(143), "{}", stderr(&o));
    assert!(stderr(&o).contains("interrupted by SIGTERM"), "{}", stderr(&o));
    let names: Vec<String> = std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(names, ["manifest.json"], "nothing new, nothing temporary");
    assert_eq!(std::fs::read(out.join("manifest.json")).unwrap(), b"the previous bake");
}

/// A textured quad in `dir`: `quad.gltf` reading `buffer` (its geometry) and `tex.png`; its UVs are
/// also its lightmap UVs (`TEXCOORD_1`).
fn write_textured_quad(dir: &Path, buffer: &str) -> String {
    let positions: [f32; 12] = [-1.0, -1.0, 0.0, 1.0, -1.0, 0.0, 1.0, 1.0, 0.0, -1.0, 1.0, 0.0];
    let uvs: [f32; 8] = [0.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0];
    let mut bin: Vec<u8> = positions.iter().chain(&uvs).flat_map(|f| f.to_le_bytes()).collect();
    bin.extend([0u16, 1, 2, 0, 2, 3].iter().flat_map(|i| i.to_le_bytes()));
    std::fs::write(dir.join(buffer), &bin).unwrap();
    image::RgbImage::from_pixel(4, 4, image::Rgb([200, 50, 50])).save(dir.join("tex.png")).unwrap();
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0,1]}}],
        "nodes":[{{"mesh":0}},{{"camera":0,"translation":[0,0,3]}}],
        "cameras":[{{"type":"perspective","perspective":{{"yfov":0.8,"znear":0.1}}}}],
        "images":[{{"uri":"tex.png"}}],"textures":[{{"source":0}}],
        "materials":[{{"pbrMetallicRoughness":{{"baseColorTexture":{{"index":0}}}}}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"TEXCOORD_0":1,"TEXCOORD_1":1}},"indices":2,"material":0}}]}}],
        "buffers":[{{"uri":"{buffer}","byteLength":{}}}],
        "bufferViews":[{{"buffer":0,"byteLength":48}},{{"buffer":0,"byteOffset":48,"byteLength":32}},{{"buffer":0,"byteOffset":80,"byteLength":12}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[-1,-1,0],"max":[1,1,0]}},
          {{"bufferView":1,"componentType":5126,"count":4,"type":"VEC2"}},{{"bufferView":2,"componentType":5123,"count":6,"type":"SCALAR"}}]}}"#,
        bin.len()
    );
    let path = dir.join("quad.gltf");
    std::fs::write(&path, json).unwrap();
    path.display().to_string()
}

#[test]
fn an_output_that_would_overwrite_an_input_of_the_scene_is_refused() {
    let d = temp_dir("inputs");
    let scene = write_textured_quad(&d, "manifest.json");
    let texture = std::fs::read(d.join("tex.png")).unwrap();
    // A still written over the texture, through `..` and through a symbolic link.
    std::os::unix::fs::symlink(d.join("tex.png"), d.join("link.png")).unwrap();
    std::fs::create_dir_all(d.join("sub")).unwrap();
    for out in [d.join("sub/../tex.png"), d.join("link.png")] {
        let o = raylit(&["render", &scene, "-o", out.to_str().unwrap(), "--width", "8", "--height", "8"]);
        assert_eq!(o.status.code(), Some(2), "{}: {}", out.display(), stderr(&o));
        assert!(stderr(&o).contains("tex.png: the output would overwrite this input of the scene"), "{}", stderr(&o));
    }
    // A frame list whose frame 1 is the texture: `tex#.png` over a scene reading `tex1.png`.
    std::fs::copy(d.join("tex.png"), d.join("tex1.png")).unwrap();
    let scene1 = d.join("quad1.gltf");
    std::fs::write(&scene1, std::fs::read_to_string(&scene).unwrap().replace("\"tex.png\"", "\"tex1.png\"")).unwrap();
    let pattern = d.join("tex#.png");
    let o = raylit(&["render", scene1.to_str().unwrap(), "--frames", "0..2", "-o", pattern.to_str().unwrap(), "--width", "8", "--height", "8"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("tex1.png: the output would overwrite"), "{}", stderr(&o));
    assert!(!d.join("tex0.png").exists(), "refused before any frame is rendered");
    // The bake into the scene's own folder: its manifest.json is the scene's buffer here.
    let o = raylit(&["bake", &scene, "-o", d.to_str().unwrap(), "--resolution", "8"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("manifest.json: the bake would overwrite this input of the scene"), "{}", stderr(&o));
    assert_eq!(std::fs::read(d.join("tex.png")).unwrap(), texture, "the texture is untouched");
    assert!(raylit(&["info", &scene]).status.success(), "the buffer is untouched: the scene still loads");
    let left: Vec<String> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).filter(|n| n.ends_with(".tmp") || n.ends_with(".exr")).collect();
    assert!(left.is_empty(), "{left:?}");
}
