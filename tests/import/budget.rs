//! The memory budget (`raylit::budget`): an image whose header declares more texels than the budget
//! holds is refused before it is decoded, naming the file, the image and the size; one image used
//! by several textures is decoded once and charged once.

use std::path::{Path, PathBuf};

use raylit::import::{load_gltf, ImportError, LoadOptions};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("raylit-budget-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// CRC-32 (ISO-HDLC, the PNG chunk checksum), bit by bit.
fn crc32(bytes: &[u8]) -> u32 {
    !bytes.iter().fold(!0u32, |mut c, &b| {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 == 1 { (c >> 1) ^ 0xedb8_8320 } else { c >> 1 };
        }
        c
    })
}

/// A `width` × `height` grey PNG of 8-bit RGBA, encoded by the `image` crate.
fn png(width: u32, height: u32) -> Vec<u8> {
    let mut bytes = Vec::new();
    image::RgbaImage::from_pixel(width, height, image::Rgba([128, 128, 128, 255]))
        .write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
        .unwrap();
    bytes
}

/// `png` with the header's size changed to `width` × `height` (checksum fixed): a small file that
/// declares a huge image.
fn lying_png(mut bytes: Vec<u8>, width: u32, height: u32) -> Vec<u8> {
    // Signature (8), IHDR length (4), "IHDR" (4), width (4), height (4), ... its CRC at 29.
    bytes[16..20].copy_from_slice(&width.to_be_bytes());
    bytes[20..24].copy_from_slice(&height.to_be_bytes());
    let crc = crc32(&bytes[12..29]);
    bytes[29..33].copy_from_slice(&crc.to_be_bytes());
    bytes
}

/// A quad with UVs whose material uses `image.png` as base colour and as emissive texture (two
/// textures, one image: read sRGB both times).
fn textured_scene(dir: &Path, image: &[u8]) -> PathBuf {
    let positions: [f32; 12] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0];
    let uvs: [f32; 8] = [0.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0];
    let indices: [u16; 6] = [0, 1, 2, 0, 2, 3];
    let mut bin: Vec<u8> = positions.iter().chain(&uvs).flat_map(|f| f.to_le_bytes()).collect();
    bin.extend(indices.iter().flat_map(|i| i.to_le_bytes()));
    std::fs::write(dir.join("quad.bin"), &bin).unwrap();
    std::fs::write(dir.join("image.png"), image).unwrap();
    let doc = serde_json::json!({
        "asset": {"version": "2.0"},
        "buffers": [{"uri": "quad.bin", "byteLength": bin.len()}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 32},
            {"buffer": 0, "byteOffset": 80, "byteLength": 12}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}
        ],
        "images": [{"uri": "image.png"}],
        "textures": [{"source": 0}, {"source": 0}],
        "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}, "emissiveTexture": {"index": 1}, "emissiveFactor": [1, 1, 1]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0
    });
    let path = dir.join("scene.gltf");
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    path
}

fn load(path: &Path, max_memory: Option<u64>) -> Result<raylit::import::LoadedScene, ImportError> {
    load_gltf(path, &LoadOptions { max_memory, ..Default::default() })
}

#[test]
fn an_image_declaring_more_texels_than_the_budget_is_refused_before_decoding() {
    let dir = scratch("lying");
    // 1 kB on disk, 100000 × 100000 declared: 10^10 texels, 220 GB as linear RGBA f32 with mips.
    let bytes = lying_png(png(4, 4), 100_000, 100_000);
    assert!(bytes.len() < 1024);
    let scene = textured_scene(&dir, &bytes);
    let budget = 8u64 << 30;
    match load(&scene, Some(budget)) {
        Err(e @ ImportError::OverBudget { .. }) => {
            let m = e.to_string();
            assert!(m.contains("scene.gltf") && m.contains("image 0 (100000×100000)") && m.contains("--max-memory"), "{m}");
            assert!(m.contains("8.0 GiB"), "the budget is named: {m}");
        }
        Err(e) => panic!("not refused for its size: {e}"),
        Ok(_) => panic!("loaded"),
    }
    // Under the default budget (half of this machine's memory) as well: 540 GB at the peak.
    assert!(matches!(load(&scene, None), Err(ImportError::OverBudget { .. })));
}

#[test]
fn the_budget_is_charged_once_per_image_and_refuses_what_does_not_fit() {
    let dir = scratch("charge");
    let scene = textured_scene(&dir, &png(64, 64));
    // 64 × 64 texels: 22 B each kept (level 0 and mips), 54 B at the peak of decoding.
    // The buffer (quad.bin, 92 bytes) is charged first, then what the file declares: one node, one
    // mesh instance, the quad's 4 vertices (position, UV) and 6 indices.
    use raylit::import::{INSTANCE_BYTES, NODE_BYTES, VERTEX_OVERHEAD_BYTES};
    let before = 92 + NODE_BYTES + INSTANCE_BYTES + 4 * (12 + 8 + VERTEX_OVERHEAD_BYTES) + 6 * 4;
    let peak = before + 64 * 64 * raylit::import::TEXEL_PEAK_BYTES;
    assert_eq!(raylit::import::TEXEL_PEAK_BYTES, 54);
    let s = load(&scene, Some(peak)).expect("fits exactly");
    assert_eq!(s.report.textures, 1, "one image, two textures: decoded once");
    match load(&scene, Some(peak - 1)) {
        Err(ImportError::OverBudget { what, detail, .. }) => {
            assert_eq!(what, "image 0 (64×64)");
            assert_eq!((detail.requested, detail.used, detail.limit), (peak - before, before, peak - 1));
        }
        other => panic!("{:?}", other.map(drop)),
    }
}

#[test]
fn a_sparse_accessor_declaring_more_elements_than_the_budget_is_refused_before_reading() {
    let dir = scratch("sparse");
    // One sparse value at index 0 of an accessor of 2^30 VEC3 elements: 12 GiB of zeros from 16
    // bytes of buffer.
    let bin: Vec<u8> = 0u32.to_le_bytes().into_iter().chain([1.0f32, 2.0, 3.0].iter().flat_map(|f| f.to_le_bytes())).collect();
    std::fs::write(dir.join("sparse.bin"), &bin).unwrap();
    let count = 1u64 << 30;
    let doc = serde_json::json!({
        "asset": {"version": "2.0"},
        "buffers": [{"uri": "sparse.bin", "byteLength": 16}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 4}, {"buffer": 0, "byteOffset": 4, "byteLength": 12}],
        "accessors": [{
            "componentType": 5126, "count": count, "type": "VEC3", "min": [0, 0, 0], "max": [1, 2, 3],
            "sparse": {"count": 1, "indices": {"bufferView": 0, "componentType": 5125}, "values": {"bufferView": 1}}
        }],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0
    });
    let path = dir.join("sparse.gltf");
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    match load(&path, Some(8 << 30)) {
        Err(e @ ImportError::OverBudget { .. }) => {
            let m = e.to_string();
            assert!(m.contains("sparse.gltf: accessor 0 (sparse, 1073741824 elements) needs 12.0 GiB"), "{m}");
        }
        other => panic!("{:?}", other.map(drop)),
    }
}

#[test]
fn a_buffer_file_larger_than_the_budget_is_not_read() {
    let dir = scratch("big-buffer");
    let scene = textured_scene(&dir, &png(4, 4));
    // quad.bin is 92 bytes: a budget of 64 refuses it before reading, naming the buffer and its URI.
    match load(&scene, Some(64)) {
        Err(ImportError::OverBudget { what, detail, .. }) => {
            assert_eq!(what, "buffer 0 (URI 'quad.bin', 92 bytes)");
            assert_eq!((detail.requested, detail.limit), (92, 64));
        }
        other => panic!("{:?}", other.map(drop)),
    }
}

fn load_glb(bytes: &[u8], max_memory: u64) -> Result<raylit::import::LoadedScene, ImportError> {
    let options = LoadOptions { max_memory: Some(max_memory), ..Default::default() };
    raylit::import::load_gltf_slice(bytes, None, "declared.glb", &options)
}

fn over_budget(result: Result<raylit::import::LoadedScene, ImportError>) -> (String, String) {
    match result {
        Err(e @ ImportError::OverBudget { .. }) => {
            let ImportError::OverBudget { what, .. } = &e else { unreachable!() };
            (what.clone(), e.to_string())
        }
        other => panic!("expected OverBudget, got {:?}", other.map(drop)),
    }
}

#[test]
fn animation_channels_sharing_one_sampler_are_charged_once_each_before_any_key_is_decoded() {
    // 50,000 keys of time and translation (800 kB of buffer), read by each of 200 channels: 160 MB
    // decoded. The file is under 1 MB.
    let keys = 50_000usize;
    let mut bin: Vec<u8> = (0..keys).flat_map(|k| (k as f32 * 0.01).to_le_bytes()).collect();
    bin.extend((0..keys * 3).flat_map(|v| (v as f32).to_le_bytes()));
    let nodes = 200;
    let channels: Vec<_> = (0..nodes)
        .map(|n| serde_json::json!({"sampler": 0, "target": {"node": n, "path": "translation"}}))
        .collect();
    let doc = serde_json::json!({
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": [{"buffer": 0, "byteLength": keys * 4}, {"buffer": 0, "byteOffset": keys * 4, "byteLength": keys * 12}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": keys, "type": "SCALAR", "min": [0.0], "max": [(keys - 1) as f32 * 0.01]},
            {"bufferView": 1, "componentType": 5126, "count": keys, "type": "VEC3"}
        ],
        "animations": [{"samplers": [{"input": 0, "output": 1}], "channels": channels}],
        "nodes": (0..nodes).map(|_| serde_json::json!({})).collect::<Vec<_>>(),
        "scenes": [{"nodes": (0..nodes).collect::<Vec<_>>()}],
        "scene": 0
    });
    let bytes = crate::glb::glb(&serde_json::to_string(&doc).unwrap(), &bin);
    assert!(bytes.len() < 1 << 20);
    let (what, message) = over_budget(load_glb(&bytes, 64 << 20));
    assert!(what.starts_with("animation 'animation 0' channel "), "{message}");
    assert!(message.contains("(50000 keys) needs 781.2 KiB"), "{message}");
    // With room for every channel's keys it loads.
    load_glb(&bytes, 1 << 30).unwrap();
}

#[test]
fn a_primitive_is_charged_its_decoded_size_and_the_scene_graph_its_node_count() {
    // 300,000 vertices of positions and normals: 7.2 MB of buffer, more once decoded.
    let vertices = 300_000usize;
    let bin: Vec<u8> = (0..vertices * 6).flat_map(|v| ((v % 7) as f32).to_le_bytes()).collect();
    let doc = serde_json::json!({
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": [{"buffer": 0, "byteLength": vertices * 12}, {"buffer": 0, "byteOffset": vertices * 12, "byteLength": vertices * 12}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": vertices, "type": "VEC3", "min": [0, 0, 0], "max": [6, 6, 6]},
            {"bufferView": 1, "componentType": 5126, "count": vertices, "type": "VEC3"}
        ],
        "meshes": [{"name": "soup", "primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0
    });
    let bytes = crate::glb::glb(&serde_json::to_string(&doc).unwrap(), &bin);
    // The buffer fits in 10 MB; its decoded primitive (12 + 12 bytes and 16 of bookkeeping per
    // vertex, 4 per index) does not.
    let (what, message) = over_budget(load_glb(&bytes, 10 << 20));
    assert_eq!(what, "mesh 'soup' primitive 0 (300000 vertices)", "{message}");
    assert!(message.contains(&format!("needs {}", raylit::budget::human(300_000 * (12 + 12 + 16 + 4)))), "{message}");

    // 100,000 empty nodes: 256 bytes each charged before the scene graph is built.
    let doc = serde_json::json!({
        "asset": {"version": "2.0"},
        "nodes": (0..100_000).map(|_| serde_json::json!({})).collect::<Vec<_>>(),
        "scenes": [{"nodes": (0..100_000).collect::<Vec<_>>()}],
        "scene": 0
    });
    let bytes = serde_json::to_vec(&doc).unwrap();
    let (what, _) = over_budget(load_glb(&bytes, 16 << 20));
    assert_eq!(what, "100000 nodes");
    load_glb(&bytes, 64 << 20).unwrap();
}
