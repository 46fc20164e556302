//! `raylit bake` as a new user meets it: any sample file, no flags, a folder that can be moved, and a
//! glTF copy whose lightmap UVs address baked texels.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

use super::farm::{raylit_exe, stderr, temp_dir};

/// The sample scenes of `assets/` stored as `.glb` (the glTF validator's suite left out).
fn sample_glbs() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    let mut out = Vec::new();
    for dir in std::fs::read_dir(&root).unwrap() {
        let dir = dir.unwrap().path();
        if !dir.is_dir() || dir.file_name().is_some_and(|n| n == "glTF-Validator-tests") {
            continue;
        }
        for f in std::fs::read_dir(&dir).unwrap() {
            let f = f.unwrap().path();
            if f.extension().is_some_and(|e| e == "glb") {
                out.push(f);
            }
        }
    }
    out.sort();
    out
}

/// The JSON chunk and the binary chunk of a GLB.
fn split_glb(bytes: &[u8]) -> (Value, &[u8]) {
    assert_eq!(&bytes[0..4], b"glTF");
    let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap()) as usize;
    assert_eq!(u32_at(8), bytes.len(), "GLB length field");
    let json_len = u32_at(12);
    assert_eq!(&bytes[16..20], b"JSON");
    let doc: Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
    let bin_start = 20 + json_len;
    assert_eq!(&bytes[bin_start + 4..bin_start + 8], b"BIN\0");
    let bin_len = u32_at(bin_start);
    (doc, &bytes[bin_start + 8..bin_start + 8 + bin_len])
}

fn view<'a>(doc: &Value, bin: &'a [u8], view: usize) -> &'a [u8] {
    let v = &doc["bufferViews"][view];
    let (offset, len) = (v["byteOffset"].as_u64().unwrap_or(0) as usize, v["byteLength"].as_u64().unwrap() as usize);
    &bin[offset..offset + len]
}

fn floats(doc: &Value, bin: &[u8], accessor: u64) -> Vec<f32> {
    let a = &doc["accessors"][accessor as usize];
    assert_eq!(a["componentType"], 5126);
    view(doc, bin, a["bufferView"].as_u64().unwrap() as usize).chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect()
}

fn any_uri(v: &Value) -> bool {
    match v {
        Value::Object(m) => m.contains_key("uri") || m.values().any(any_uri),
        Value::Array(a) => a.iter().any(any_uri),
        _ => false,
    }
}

/// Checks the baked folder `dir` of a scene whose copy is `copy_name`: the copy is self-contained, each
/// of its primitives shows a page over `TEXCOORD_1`, and the texel under every triangle's centroid is
/// valid (alpha 1) in that page's EXR. Returns the number of triangles checked.
fn check_baked_folder(dir: &Path, copy_name: &str) -> usize {
    let manifest: Value = serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["gltf"], copy_name);
    let pages: Vec<image::Rgba32FImage> = manifest["pages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| image::open(dir.join(p["file"].as_str().unwrap())).unwrap().to_rgba32f())
        .collect();
    assert!(!pages.is_empty());
    let bytes = std::fs::read(dir.join(copy_name)).unwrap();
    let (doc, bin) = split_glb(&bytes);
    assert!(!any_uri(&doc), "the copy refers to no other file");
    let mut triangles = 0;
    for mesh in doc["meshes"].as_array().unwrap() {
        for prim in mesh["primitives"].as_array().unwrap() {
            let material = &doc["materials"][prim["material"].as_u64().unwrap() as usize];
            let emissive = &material["emissiveTexture"];
            assert_eq!(emissive["texCoord"], 1);
            let texture = &doc["textures"][emissive["index"].as_u64().unwrap() as usize];
            let image = &doc["images"][texture["source"].as_u64().unwrap() as usize];
            assert_eq!(image["mimeType"], "image/png");
            let png = image::load_from_memory(view(&doc, bin, image["bufferView"].as_u64().unwrap() as usize)).unwrap();
            let page = emissive["index"].as_u64().unwrap() as usize;
            assert_eq!((png.width(), png.height()), pages[page].dimensions(), "the embedded preview is the page");
            let uv = floats(&doc, bin, prim["attributes"]["TEXCOORD_1"].as_u64().unwrap());
            let idx = &doc["accessors"][prim["indices"].as_u64().unwrap() as usize];
            assert_eq!(idx["componentType"], 5125);
            let indices: Vec<u32> = view(&doc, bin, idx["bufferView"].as_u64().unwrap() as usize)
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
                .collect();
            let (w, h) = pages[page].dimensions();
            for tri in indices.chunks_exact(3) {
                let p: Vec<(f32, f32)> = tri.iter().map(|&i| (uv[2 * i as usize], uv[2 * i as usize + 1])).collect();
                assert!(p.iter().all(|&(u, v)| (0.0..=1.0).contains(&u) && (0.0..=1.0).contains(&v)), "{p:?}");
                let area = ((p[1].0 - p[0].0) * (p[2].1 - p[0].1) - (p[2].0 - p[0].0) * (p[1].1 - p[0].1)).abs() * 0.5;
                // Triangles under a texel's area may hold no texel centre of their own (conservative
                // coverage still bakes the texels they cross, which the centroid lies in).
                if area == 0.0 {
                    continue;
                }
                let (cu, cv) = ((p[0].0 + p[1].0 + p[2].0) / 3.0, (p[0].1 + p[1].1 + p[2].1) / 3.0);
                let (x, y) = (((cu * w as f32) as u32).min(w - 1), ((cv * h as f32) as u32).min(h - 1));
                assert_eq!(pages[page].get_pixel(x, y)[3], 1.0, "{copy_name}: texel ({x},{y}) under a triangle is baked");
                triangles += 1;
            }
        }
    }
    triangles
}

#[test]
fn every_sample_glb_bakes_with_no_flags_into_a_folder_that_can_be_moved() {
    let samples = sample_glbs();
    assert!(samples.len() >= 5, "{samples:?}");
    for scene in samples {
        let stem = scene.file_stem().unwrap().to_string_lossy().into_owned();
        let d = temp_dir(&format!("bake-{stem}"));
        let first = d.join("first");
        let o = Command::new(raylit_exe()).arg("bake").arg(&scene).arg("-o").arg(&first).output().unwrap();
        assert!(o.status.success(), "{}: {}", scene.display(), stderr(&o));
        let copy = format!("{stem}.baked.glb");
        let mut names: Vec<String> = std::fs::read_dir(&first).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        names.sort();
        assert_eq!(names, [copy.clone(), "lightmap-0.exr".into(), "manifest.json".into()], "{}", scene.display());
        // Moved: nothing in it points back to the scene's folder or to the old place.
        let moved = d.join("moved");
        std::fs::rename(&first, &moved).unwrap();
        let triangles = check_baked_folder(&moved, &copy);
        assert!(triangles > 0, "{}", scene.display());
        let o = Command::new(raylit_exe()).arg("info").arg(moved.join(&copy)).output().unwrap();
        assert!(o.status.success(), "{}: the copy loads: {}", scene.display(), stderr(&o));
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn the_default_scene_bakes_into_an_atlas_and_a_copy_named_after_it() {
    let d = temp_dir("bake-default");
    let o = Command::new(raylit_exe()).args(["bake", "--previews", "-o"]).arg(&d).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(check_baked_folder(&d, "scene.baked.glb") > 100);
    assert!(d.join("lightmap-0.png").is_file(), "--previews writes the page's PNG");
    let names: Vec<String> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(!names.iter().any(|n| n.ends_with(".colors.bin")), "{names:?}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_atlas_and_bounce_flags_are_usage_errors_before_loading() {
    let d = temp_dir("bake-flags");
    for args in [
        vec!["--atlas", "4"],
        vec!["--padding", "900"],
        vec!["--atlas-density", "0"],
        vec!["--atlas-density", "10", "--resolution", "64"],
        vec!["--vertex-color"],
        vec!["--bounces", "1", "--sky", "1,2"],
        vec!["--bounces", "1", "--sky", "-1,0,0"],
        vec!["--bounces", "99"],
        vec!["--bounces", "1", "--bounce-samples", "0"],
        vec!["--denoise"],
        vec!["--directional", "--vertex"],
        vec!["--shadow-mask", "--vertex"],
        vec!["--environment", "sky.hdr"],
        vec!["--threads", "0"],
        vec!["--probe-grid", "2,0,2"],
        vec!["--probe-grid", "2,2"],
        vec!["--probe-grid", "2,x,2"],
        vec!["--probe-grid", "1024,1024,2"],
        vec!["--probe-grid", "2,2,2", "--probe-samples", "0"],
        vec!["--probe-grid", "2,2,2", "--probe-points", "points.json"],
    ] {
        // A scene that does not exist: a usage error must come before it is looked for.
        let o = Command::new(raylit_exe()).args(["bake", "missing.glb", "-o"]).arg(&d).args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("missing.glb"), "{args:?}: {}", stderr(&o));
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn directional_and_shadow_mask_layers_are_written_beside_each_page_and_named_in_the_manifest() {
    let d = temp_dir("bake-layers");
    let o = Command::new(raylit_exe()).args(["bake", "--atlas", "128", "--directional", "--shadow-mask", "-o"]).arg(&d).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let manifest: Value = serde_json::from_slice(&std::fs::read(d.join("manifest.json")).unwrap()).unwrap();
    let page = &manifest["pages"][0];
    assert_eq!((page["direction_file"].as_str(), page["shadow_mask_file"].as_str()), (Some("lightmap-0.direction.exr"), Some("lightmap-0.shadowmask.exr")), "{page}");
    assert!(manifest["directional"].as_str().is_some_and(|s| s.contains("directionality")), "{manifest}");
    assert!(manifest["color_space"].as_str().is_some_and(|s| s.starts_with("linear")) && manifest["units"].as_str().is_some_and(|s| s.starts_with("irradiance")), "{manifest}");
    let lights = manifest["shadow_mask"]["lights"].as_array().expect("the mask's lights");
    assert!(!lights.is_empty() && lights.len() <= 4, "{lights:?}");
    for entry in manifest["entries"].as_array().unwrap() {
        assert_eq!(entry["direction_file"], page["direction_file"], "{entry}");
    }
    let light = image::open(d.join("lightmap-0.exr")).unwrap().into_rgba32f();
    let direction = image::open(d.join("lightmap-0.direction.exr")).unwrap().into_rgba32f();
    let mask = image::open(d.join("lightmap-0.shadowmask.exr")).unwrap().into_rgba32f();
    assert_eq!((direction.dimensions(), mask.dimensions()), (light.dimensions(), light.dimensions()));
    // Where light arrives, the direction is a unit vector; the mask's values are fractions.
    let mut lit = 0;
    for ((l, dir), m) in light.pixels().zip(direction.pixels()).zip(mask.pixels()) {
        // (Texels the seam stitch takes from 0 to a trace of light may have no direction.)
        if l.0[3] > 0.0 && l.0[0] > 1e-3 {
            let len = (dir.0[0].powi(2) + dir.0[1].powi(2) + dir.0[2].powi(2)).sqrt();
            assert!((len - 1.0).abs() < 1e-3 && dir.0[3] > 0.0 && dir.0[3] <= 1.0, "{dir:?} at light {l:?}");
            lit += 1;
        }
        assert!(m.0.iter().all(|v| (0.0..=1.0).contains(v)), "{m:?}");
    }
    assert!(lit > 100);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn an_environment_map_lights_the_bounce_paths_and_a_bad_one_is_named_before_loading() {
    let d = temp_dir("bake-environment");
    std::fs::create_dir_all(&d).unwrap();
    let sky = d.join("sky.hdr");
    let pixels = vec![image::Rgb([0.5f32, 0.5, 0.5]); 32 * 16];
    image::codecs::hdr::HdrEncoder::new(std::fs::File::create(&sky).unwrap()).encode(&pixels, 32, 16).unwrap();
    let out = d.join("out");
    let o = Command::new(raylit_exe()).args(["bake", "--atlas", "64", "--bounces", "1", "--bounce-samples", "4", "--environment"]).arg(&sky).arg("-o").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let manifest: Value = serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["bounce"]["environment"], serde_json::json!({"name": "sky.hdr", "resolution": [32, 16]}), "{manifest}");
    let o = Command::new(raylit_exe()).args(["bake", "missing.glb", "--bounces", "1", "--environment"]).arg(d.join("nope.exr")).arg("-o").arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("nope.exr") && !stderr(&o).contains("missing.glb"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bounce_light_brightens_the_default_scene_bake() {
    // The same bake with and without two bounces under a grey sky: the manifest counts the paths'
    // rays, and the page is brighter on average (bounce light only adds).
    let mean = |d: &Path| {
        let img = image::open(d.join("lightmap-0.exr")).unwrap().into_rgba32f();
        let lit: Vec<f32> = img.pixels().filter(|p| p.0[3] > 0.0).map(|p| p.0[0] + p.0[1] + p.0[2]).collect();
        lit.iter().sum::<f32>() / lit.len() as f32
    };
    let (a, b) = (temp_dir("bake-direct"), temp_dir("bake-bounce"));
    let o = Command::new(raylit_exe()).args(["bake", "--atlas", "128", "-o"]).arg(&a).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let o = Command::new(raylit_exe()).args(["bake", "--atlas", "128", "--bounces", "2", "--bounce-samples", "8", "--denoise", "--sky", "0.2,0.2,0.2", "-o"]).arg(&b).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let manifest: Value = serde_json::from_slice(&std::fs::read(b.join("manifest.json")).unwrap()).unwrap();
    assert!(manifest["stats"]["bounce_rays"].as_u64().unwrap() > 0, "{}", manifest["stats"]);
    assert_eq!(manifest["bounce"], serde_json::json!({"bounces": 2, "samples": 8, "sky": [0.2, 0.2, 0.2]}), "{manifest}");
    assert_eq!(manifest["denoised"], true);
    let direct: Value = serde_json::from_slice(&std::fs::read(a.join("manifest.json")).unwrap()).unwrap();
    assert!(direct["bounce"].is_null() && direct["denoised"] == false, "{direct}");
    let (direct, bounced) = (mean(&a), mean(&b));
    assert!(bounced > direct * 1.05, "mean texel {bounced} with bounces against {direct} without");
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn the_default_scene_bake_is_stitched_across_its_seams_unless_asked_not_to() {
    // The built-in scene's spheres are unwrapped into charts: the manifest reports the seams' steps,
    // and `--no-seam-stitch` leaves them (and reports no seam work); the coverage is the same.
    let (a, b) = (temp_dir("bake-stitched"), temp_dir("bake-unstitched"));
    let o = Command::new(raylit_exe()).args(["bake", "--atlas", "128", "-o"]).arg(&a).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let o = Command::new(raylit_exe()).args(["bake", "--atlas", "128", "--no-seam-stitch", "-o"]).arg(&b).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let stats = |d: &Path| {
        let m: Value = serde_json::from_slice(&std::fs::read(d.join("manifest.json")).unwrap()).unwrap();
        m["stats"].clone()
    };
    let (on, off) = (stats(&a), stats(&b));
    let step = |s: &Value, k: &str| s[k].as_f64().unwrap();
    assert!(on["seam_samples"].as_u64().unwrap() > 100, "{on}");
    assert!(step(&on, "seam_step_before") > 0.0 && step(&on, "seam_step_after") < 0.1 * step(&on, "seam_step_before"), "{on}");
    assert_eq!((off["seam_samples"].as_u64(), step(&off, "seam_step_before")), (Some(0), 0.0), "{off}");
    let page = |d: &Path| image::open(d.join("lightmap-0.exr")).unwrap().into_rgba32f();
    let (p, q) = (page(&a), page(&b));
    assert!(p.pixels().zip(q.pixels()).all(|(x, y)| x.0[3] == y.0[3]), "the same texels are valid");
    assert!(p.as_raw() != q.as_raw(), "stitching changed texels");
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn a_vertex_bake_of_a_glb_writes_a_self_contained_gltf_copy() {
    let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/VertexColorTest/VertexColorTest.glb");
    let d = temp_dir("bake-vertex-glb");
    let o = Command::new(raylit_exe()).args(["bake", "--vertex"]).arg(&source).arg("-o").arg(&d).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let copy = d.join("VertexColorTest.baked.gltf");
    let doc: Value = serde_json::from_slice(&std::fs::read(&copy).unwrap()).unwrap();
    let baked = doc["meshes"].as_array().unwrap().iter().flat_map(|m| m["primitives"].as_array().unwrap()).filter(|p| p["attributes"]["_BAKED_LIGHT"].is_u64()).count();
    assert!(baked > 0, "no primitive carries _BAKED_LIGHT");
    for item in doc["buffers"].as_array().into_iter().chain(doc["images"].as_array()).flatten() {
        let uri = item["uri"].as_str();
        assert!(uri.is_none_or(|u| u.starts_with("data:")), "{item} refers to a file");
    }
    assert!(doc["buffers"][0]["uri"].as_str().is_some_and(|u| u.starts_with("data:")), "the GLB's own buffer is embedded");
    assert!(!std::fs::read_dir(&d).unwrap().any(|e| e.unwrap().file_name().to_string_lossy().ends_with(".colors.bin")));
    // Moved on its own, it loads, with the source's meshes.
    let moved = temp_dir("bake-vertex-glb-moved");
    std::fs::create_dir_all(&moved).unwrap();
    std::fs::copy(&copy, moved.join("copy.gltf")).unwrap();
    let o = Command::new(raylit_exe()).arg("info").arg(moved.join("copy.gltf")).output().unwrap();
    assert!(o.status.success(), "the copy loads: {}", stderr(&o));
    let _ = std::fs::remove_dir_all(&d);
    let _ = std::fs::remove_dir_all(&moved);
}

#[test]
fn a_probe_grid_bake_writes_the_probe_files_and_names_them_in_the_manifest() {
    let d = temp_dir("bake-probes");
    let o = Command::new(raylit_exe()).args(["bake", "--atlas", "128", "--probe-grid", "2,2,2", "--probe-samples", "16", "-o"]).arg(&d).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let manifest: Value = serde_json::from_slice(&std::fs::read(d.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["probes"], serde_json::json!({"file": "probes.json", "binary": "probes.bin", "count": 8}), "{manifest}");
    let probes: Value = serde_json::from_slice(&std::fs::read(d.join("probes.json")).unwrap()).unwrap();
    assert_eq!((probes["count"].as_u64(), probes["samples"].as_u64()), (Some(8), Some(16)));
    assert_eq!(probes["positions"].as_array().unwrap().len(), 8);
    assert_eq!(probes["validity"].as_array().unwrap().len(), 8);
    assert_eq!(std::fs::metadata(d.join("probes.bin")).unwrap().len(), 8 * 27 * 4);
    let _ = std::fs::remove_dir_all(&d);

    // Given points; and a bake without probe flags writes no probe file.
    let d = temp_dir("bake-probe-points");
    std::fs::create_dir_all(&d).unwrap();
    let points = d.join("points.json");
    std::fs::write(&points, "[[0, 1, 0], [0.5, 0.5, -0.5], [1, 2, 3]]").unwrap();
    let out = d.join("out");
    let o = Command::new(raylit_exe()).args(["bake", "--atlas", "128", "--probe-samples", "16", "--probe-points"]).arg(&points).arg("-o").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::metadata(out.join("probes.bin")).unwrap().len(), 3 * 27 * 4);
    let plain = d.join("plain");
    let o = Command::new(raylit_exe()).args(["bake", "--atlas", "128", "-o"]).arg(&plain).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!plain.join("probes.json").exists() && !plain.join("probes.bin").exists());
    let manifest: Value = serde_json::from_slice(&std::fs::read(plain.join("manifest.json")).unwrap()).unwrap();
    assert!(manifest.get("probes").is_none(), "{manifest}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_bad_probe_points_file_is_a_usage_error_naming_it_before_loading() {
    let d = temp_dir("bake-probe-file");
    std::fs::create_dir_all(&d).unwrap();
    for (name, text) in [("absent.json", None), ("object.json", Some(r#"{"x": 1}"#)), ("pairs.json", Some("[[1, 2]]")), ("empty.json", Some("[]")), ("huge.json", Some("[[1e39, 0, 0]]"))] {
        let file = d.join(name);
        if let Some(text) = text {
            std::fs::write(&file, text).unwrap();
        }
        let o = Command::new(raylit_exe()).args(["bake", "missing.glb", "--probe-points"]).arg(&file).arg("-o").arg(d.join("out")).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains(name) && stderr(&o).contains("--probe-points"), "{name}: {}", stderr(&o));
        assert!(!stderr(&o).contains("missing.glb"), "{name}: {}", stderr(&o));
    }
    let _ = std::fs::remove_dir_all(&d);
}
