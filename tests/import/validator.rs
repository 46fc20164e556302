//! The whole Khronos glTF-Validator test suite through the importer: no file may panic or abort the
//! process, every error names its file, and every file whose validator report has an error that
//! would make raylit read out of range or loop must be rejected.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use raylit::import::{load_gltf, LoadOptions};

use crate::glb::glb;

/// Validator error codes that would make raylit read outside a buffer, trust bad geometry or loop.
const MUST_REJECT: &[&str] = &[
    "ACCESSOR_INDEX_OOB",
    "ACCESSOR_INDEX_PRIMITIVE_RESTART",
    "ACCESSOR_TOO_LONG",
    "ACCESSOR_SMALL_BYTESTRIDE",
    "ACCESSOR_SPARSE_COUNT_OUT_OF_RANGE",
    "BUFFER_VIEW_TOO_LONG",
    "BUFFER_BYTE_LENGTH_MISMATCH",
    "BUFFER_MISSING_GLB_DATA",
    "UNRESOLVED_REFERENCE",
    "NODE_LOOP",
    "IO_ERROR",
    "INVALID_JSON",
    "UNKNOWN_ASSET_MAJOR_VERSION",
    "MESH_PRIMITIVE_UNEQUAL_ACCESSOR_COUNT",
    "MESH_PRIMITIVE_ATTRIBUTES_ACCESSOR_INVALID_FORMAT",
    "GLB_INVALID_MAGIC",
    "GLB_INVALID_VERSION",
    "GLB_LENGTH_TOO_SMALL",
    "GLB_LENGTH_MISMATCH",
    "GLB_CHUNK_TOO_BIG",
    "GLB_UNEXPECTED_END_OF_HEADER",
    "GLB_UNEXPECTED_END_OF_CHUNK_HEADER",
    "GLB_UNEXPECTED_END_OF_CHUNK_DATA",
];

/// Files with a [`MUST_REJECT`] code that load anyway, each with why that is harmless to raylit.
const EXCEPTIONS: &[(&str, &str)] = &[];

fn suite_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/glTF-Validator-tests")
}

fn find_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            find_files(&path, out);
        } else if matches!(path.extension().and_then(|e| e.to_str()), Some("gltf" | "glb")) {
            out.push(path);
        }
    }
}

/// relative path → validator error codes, from EXPECTED.tsv (column 4).
fn expected_codes() -> HashMap<String, Vec<String>> {
    let tsv = std::fs::read_to_string(suite_dir().join("EXPECTED.tsv")).expect("EXPECTED.tsv");
    tsv.lines()
        .skip(1)
        .filter_map(|line| {
            let columns: Vec<&str> = line.split('\t').collect();
            let codes = columns.get(3)?.split(',').filter(|c| !c.is_empty()).map(str::to_string).collect();
            Some((columns[0].to_string(), codes))
        })
        .collect()
}

#[test]
fn every_validator_file_loads_or_is_rejected_without_panicking() {
    let dir = suite_dir();
    let mut files = Vec::new();
    find_files(&dir, &mut files);
    assert_eq!(files.len(), 289, "the suite has 289 .gltf/.glb files");
    let expected = expected_codes();

    let (mut loaded, mut rejected) = (0, 0);
    let mut per_code: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    let mut failures = Vec::new();
    let mut loaded_with_must_reject = Vec::new();
    let mut per_variant: BTreeMap<String, usize> = BTreeMap::new();
    for path in &files {
        let relative = path.strip_prefix(&dir).unwrap_or(path).to_string_lossy().replace('\\', "/");
        let codes = expected.get(&relative).cloned().unwrap_or_default();
        let result = load_gltf(path, &LoadOptions::default());
        let ok = result.is_ok();
        if let Err(error) = &result {
            let debug = format!("{error:?}");
            let variant = debug.split([' ', '{', '(']).next().unwrap_or("").to_string();
            *per_variant.entry(variant).or_default() += 1;
            let message = error.to_string();
            let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            if !message.contains(&name) {
                failures.push(format!("{relative}: error message does not name the file: {message}"));
            }
        }
        if ok {
            loaded += 1;
        } else {
            rejected += 1;
        }
        for code in &codes {
            let entry = per_code.entry(code.clone()).or_default();
            if ok {
                entry.0 += 1;
            } else {
                entry.1 += 1;
            }
        }
        let must_reject: Vec<&String> = codes.iter().filter(|c| MUST_REJECT.contains(&c.as_str())).collect();
        if ok && !must_reject.is_empty() {
            if EXCEPTIONS.iter().any(|(f, _)| *f == relative) {
                loaded_with_must_reject.push(relative.clone());
            } else {
                failures.push(format!("{relative}: loaded although the validator reports {must_reject:?}"));
            }
        }
        let outcome = match &result {
            Ok(_) => "OK".to_string(),
            Err(e) => format!("ERR {e}"),
        };
        println!("{relative}\t{}\t{outcome}", codes.join(","));
    }

    println!("\n{} files: {loaded} loaded, {rejected} rejected", files.len());
    println!("rejections by ImportError variant:");
    for (variant, n) in &per_variant {
        println!("  {variant:20} {n:3}");
    }
    println!("per validator code (loaded / rejected):");
    for (code, (ok, err)) in &per_code {
        println!("  {code:50} {ok:3} / {err:3}");
    }
    for (file, _) in EXCEPTIONS {
        assert!(loaded_with_must_reject.contains(&file.to_string()), "exception {file} is stale: it no longer loads");
    }
    assert!(failures.is_empty(), "{} problem(s):\n{}", failures.len(), failures.join("\n"));
}

// ---------------------------------------------------------------------------------------------------
// The suite's bad-data files mostly have no scene, so they are rejected before any mesh is read. The
// tests below put the same faults inside a scene (a GLB built here) so that raylit's own checks are
// what rejects them.

/// Three vertices (36 bytes) then three u16 indices (6 bytes, padded to 8): 44 bytes.
fn triangle_bin(positions: [[f32; 3]; 3], indices: [u16; 3]) -> Vec<u8> {
    let mut bin = Vec::new();
    for p in positions.iter().flatten() {
        bin.extend_from_slice(&p.to_le_bytes());
    }
    for i in indices {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    bin.extend_from_slice(&[0, 0]);
    bin
}

const TRIANGLE: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

/// A one-triangle scene. `views` and `accessors` are JSON arrays; accessor 0 is POSITION and accessor 1
/// the indices unless `attributes` / `extra_nodes` say otherwise.
fn scene_json(views: &str, accessors: &str, attributes: &str, nodes: &str, byte_length: usize) -> String {
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":{nodes},
        "meshes":[{{"name":"Tri","primitives":[{{"attributes":{attributes},"indices":1}}]}}],
        "buffers":[{{"byteLength":{byte_length}}}],"bufferViews":{views},"accessors":{accessors}}}"#
    )
}

const VIEWS: &str = r#"[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":6}]"#;
const POSITION_ACCESSOR: &str =
    r#"{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}"#;
const INDEX_ACCESSOR: &str = r#"{"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}"#;
const ONE_NODE: &str = r#"[{"mesh":0}]"#;

fn load_bytes(bytes: &[u8], name: &str) -> Result<raylit::import::LoadedScene, raylit::import::ImportError> {
    raylit::import::load_gltf_slice(bytes, None, name, &LoadOptions::default())
}

fn expect_err(bytes: &[u8], name: &str, needle: &str) -> raylit::import::ImportError {
    match load_bytes(bytes, name) {
        Ok(_) => panic!("{name} must be rejected"),
        Err(e) => {
            let message = e.to_string();
            assert!(message.contains(name), "message does not name the file: {message}");
            assert!(message.contains(needle), "{name}: expected {needle:?} in {message:?}");
            e
        }
    }
}

#[test]
fn well_formed_generated_scene_loads() {
    let json = scene_json(VIEWS, &format!("[{POSITION_ACCESSOR},{INDEX_ACCESSOR}]"), r#"{"POSITION":0}"#, ONE_NODE, 44);
    let scene = load_bytes(&glb(&json, &triangle_bin(TRIANGLE, [0, 1, 2])), "ok.glb").expect("loads");
    assert_eq!(scene.report.triangles, 1);
}

#[test]
fn index_out_of_range_in_scene_is_rejected() {
    let json = scene_json(VIEWS, &format!("[{POSITION_ACCESSOR},{INDEX_ACCESSOR}]"), r#"{"POSITION":0}"#, ONE_NODE, 44);
    let e = expect_err(
        &glb(&json, &triangle_bin(TRIANGLE, [0, 1, 57])),
        "oob.glb",
        "index 57 is out of range for 3 vertices",
    );
    assert!(e.to_string().contains("mesh 'Tri' primitive 0"), "{e}");
}

#[test]
fn accessor_too_long_in_scene_is_rejected() {
    let long = r#"{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}"#;
    let json = scene_json(VIEWS, &format!("[{long},{INDEX_ACCESSOR}]"), r#"{"POSITION":0}"#, ONE_NODE, 44);
    expect_err(&glb(&json, &triangle_bin(TRIANGLE, [0, 1, 2])), "too_long.glb", "do not fit in 36 bytes");
}

#[test]
fn buffer_view_too_long_in_scene_is_rejected() {
    let views = r#"[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":60}]"#;
    let json = scene_json(views, &format!("[{POSITION_ACCESSOR},{INDEX_ACCESSOR}]"), r#"{"POSITION":0}"#, ONE_NODE, 44);
    expect_err(
        &glb(&json, &triangle_bin(TRIANGLE, [0, 1, 2])),
        "view_too_long.glb",
        "reaches past the end of buffer 0",
    );
}

#[test]
fn wrong_accessor_type_in_scene_is_rejected() {
    // NORMAL as VEC2: the gltf crate's reader would debug-assert (or misread); raylit rejects it first.
    let vec2 = r#"{"bufferView":0,"componentType":5126,"count":3,"type":"VEC2"}"#;
    let json = scene_json(
        VIEWS,
        &format!("[{POSITION_ACCESSOR},{INDEX_ACCESSOR},{vec2}]"),
        r#"{"POSITION":0,"NORMAL":2}"#,
        ONE_NODE,
        44,
    );
    expect_err(&glb(&json, &triangle_bin(TRIANGLE, [0, 1, 2])), "vec2.glb", "NORMAL: accessor 2 is F32 Vec2");
}

#[test]
fn zero_count_accessor_in_scene_is_rejected() {
    let empty = r#"{"bufferView":0,"componentType":5126,"count":0,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}"#;
    let json = scene_json(VIEWS, &format!("[{empty},{INDEX_ACCESSOR}]"), r#"{"POSITION":0}"#, ONE_NODE, 44);
    expect_err(&glb(&json, &triangle_bin(TRIANGLE, [0, 1, 2])), "empty.glb", "no elements");
}

#[test]
fn unequal_attribute_counts_in_scene_are_rejected() {
    // NORMAL (accessor 2) has 2 elements for 3 positions.
    let normal = r#"{"bufferView":0,"componentType":5126,"count":2,"type":"VEC3"}"#;
    let json = scene_json(
        VIEWS,
        &format!("[{POSITION_ACCESSOR},{INDEX_ACCESSOR},{normal}]"),
        r#"{"POSITION":0,"NORMAL":2}"#,
        ONE_NODE,
        44,
    );
    // The positions double as (non-unit, one zero) normals; the count mismatch is found first.
    let bin = triangle_bin([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [0, 1, 2]);
    expect_err(&glb(&json, &bin), "unequal.glb", "normals has 2 entries for 3 vertices");
}

#[test]
fn sparse_index_out_of_range_in_scene_is_rejected() {
    // Sparse substitution of element 7 of a 3-element accessor: indices in view 1 (u16 7), values in view 0.
    let sparse = r#"{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0],
        "sparse":{"count":1,"indices":{"bufferView":1,"componentType":5123},"values":{"bufferView":0}}}"#;
    let json = scene_json(VIEWS, &format!("[{sparse},{INDEX_ACCESSOR}]"), r#"{"POSITION":0}"#, ONE_NODE, 44);
    expect_err(&glb(&json, &triangle_bin(TRIANGLE, [7, 1, 2])), "sparse.glb", "sparse index 7 out of range");
}

#[test]
fn node_loop_reachable_from_the_scene_is_rejected() {
    let nodes = r#"[{"mesh":0,"children":[1]},{"children":[0]}]"#;
    let json = scene_json(VIEWS, &format!("[{POSITION_ACCESSOR},{INDEX_ACCESSOR}]"), r#"{"POSITION":0}"#, nodes, 44);
    let e = expect_err(&glb(&json, &triangle_bin(TRIANGLE, [0, 1, 2])), "loop.glb", "node loop");
    assert!(matches!(e, raylit::import::ImportError::NodeLoop { .. }));
}

#[test]
fn node_with_two_parents_gets_one_entity() {
    // Scene roots 0 and 1 both list node 2 as a child (invalid, but not a loop).
    let nodes = r#"[{"children":[2]},{"children":[2]},{"mesh":0}]"#;
    let json = scene_json(VIEWS, &format!("[{POSITION_ACCESSOR},{INDEX_ACCESSOR}]"), r#"{"POSITION":0}"#, nodes, 44)
        .replace(r#""scenes":[{"nodes":[0]}]"#, r#""scenes":[{"nodes":[0,1]}]"#);
    let scene = load_bytes(&glb(&json, &triangle_bin(TRIANGLE, [0, 1, 2])), "two_parents.glb").expect("loads");
    assert_eq!(scene.report.mesh_instances, 1);
    assert!(
        scene.report.warnings.iter().any(|w| w.contains("node 2 is reachable twice")),
        "{:?}",
        scene.report.warnings
    );
    assert_eq!(scene.world.query::<&raylit_systems::Mesh>().iter().count(), 1);
}

#[test]
fn nan_vertex_triangle_is_dropped_not_fatal() {
    let json = scene_json(VIEWS, &format!("[{POSITION_ACCESSOR},{INDEX_ACCESSOR}]"), r#"{"POSITION":0}"#, ONE_NODE, 44);
    let nan = [[0.0, 0.0, 0.0], [f32::NAN, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let scene = load_bytes(&glb(&json, &triangle_bin(nan, [0, 1, 2])), "nan.glb").expect("loads");
    assert_eq!(scene.report.dropped_triangles, 1);
    assert_eq!(scene.report.triangles, 0);
}

#[test]
fn zero_normals_are_dropped_with_a_warning() {
    let normal = r#"{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}"#;
    let json = scene_json(
        VIEWS,
        &format!("[{POSITION_ACCESSOR},{INDEX_ACCESSOR},{normal}]"),
        r#"{"POSITION":0,"NORMAL":2}"#,
        ONE_NODE,
        44,
    );
    // Normals share the position data: the first "normal" is (0, 0, 0).
    let scene = load_bytes(&glb(&json, &triangle_bin(TRIANGLE, [0, 1, 2])), "zero_normal.glb").expect("loads");
    let mut query = scene.world.query::<&raylit_systems::Mesh>();
    let mesh = query.iter().next().expect("mesh");
    assert!(mesh.0.normals.is_empty());
    assert!(scene.report.warnings.iter().any(|w| w.contains("NORMAL")));
}
