//! The whole Khronos glTF-Validator test suite through the importer: no file may panic or abort the
//! process, every error names its file, and every file whose validator report has an error that
//! would make raylit read out of range or loop must be rejected.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use raylit::import::{load_gltf, LoadOptions};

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
    for path in &files {
        let relative = path.strip_prefix(&dir).unwrap_or(path).to_string_lossy().replace('\\', "/");
        let codes = expected.get(&relative).cloned().unwrap_or_default();
        let result = load_gltf(path, &LoadOptions::default());
        let ok = result.is_ok();
        if let Err(error) = &result {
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
    println!("per validator code (loaded / rejected):");
    for (code, (ok, err)) in &per_code {
        println!("  {code:50} {ok:3} / {err:3}");
    }
    for (file, _) in EXCEPTIONS {
        assert!(loaded_with_must_reject.contains(&file.to_string()), "exception {file} is stale: it no longer loads");
    }
    assert!(failures.is_empty(), "{} problem(s):\n{}", failures.len(), failures.join("\n"));
}
