//! Writes a glTF whose scene graph is large, to time `raylit info`, `render` and `bake` against the
//! number of nodes or instances:
//!
//! ```text
//! cargo run --example scene_graph -- chain 1000000 chain.gltf       # nodes nested 1,000,000 deep
//! cargo run --example scene_graph -- instances 200000 inst.gltf    # 200,000 nodes, one mesh
//! for f in chain inst; do time raylit info $f.gltf >/dev/null; time raylit bake $f.gltf --vertex -o $f-baked; done
//! ```
//!
//! `chain N`: node i is the only child of node i − 1, each moved by 1 µm, and the last carries a
//! one-triangle mesh. `instances N`: N root nodes use the same one-triangle mesh, on a 1 m grid
//! 1000 wide. The triangle is in `NAME.bin` beside `NAME.gltf`.

use std::path::PathBuf;

use serde_json::{json, Value};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: scene_graph chain|instances N OUT.gltf";
    let [kind, n, out] = args.as_slice() else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let Ok(n) = n.parse::<usize>() else {
        eprintln!("{usage}: N must be a whole number");
        std::process::exit(2);
    };
    let n = n.max(1);
    let (nodes, roots): (Vec<Value>, Vec<usize>) = match kind.as_str() {
        "chain" => {
            let mut nodes: Vec<Value> = (1..n).map(|i| json!({ "children": [i], "translation": [1e-6, 0.0, 0.0] })).collect();
            nodes.push(json!({ "mesh": 0 }));
            (nodes, vec![0])
        }
        "instances" => {
            let nodes = (0..n).map(|i| json!({ "mesh": 0, "translation": [(i % 1000) as f64, (i / 1000) as f64, 0.0] })).collect();
            (nodes, (0..n).collect())
        }
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    };
    let out = PathBuf::from(out);
    let bin = out.with_extension("bin");
    let triangle: Vec<u8> = [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0].iter().flat_map(|v| v.to_le_bytes()).collect();
    let doc = json!({
        "asset": { "version": "2.0", "generator": "raylit examples/scene_graph.rs" },
        "scene": 0,
        "scenes": [{ "nodes": roots }],
        "nodes": nodes,
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 } }] }],
        "buffers": [{ "uri": bin.file_name().unwrap().to_string_lossy(), "byteLength": triangle.len() }],
        "bufferViews": [{ "buffer": 0, "byteLength": triangle.len() }],
        "accessors": [{ "bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0] }],
    });
    let write = |path: &PathBuf, bytes: &[u8]| {
        if let Err(e) = std::fs::write(path, bytes) {
            eprintln!("{}: {e}", path.display());
            std::process::exit(1);
        }
    };
    write(&bin, &triangle);
    write(&out, &serde_json::to_vec(&doc).expect("JSON serialises"));
    println!("wrote {} ({n} nodes) and {}", out.display(), bin.display());
}
