//! The file-access policy (`raylit::import::files`): a scene reads buffers and images only inside its
//! own folder or a folder it is allowed, only regular files, and a refusal names the URI and the rule
//! but never the content or size of the file it points at.

use std::path::{Path, PathBuf};

use raylit::import::{load_gltf, ImportError, LoadOptions};

/// The size of the file outside the scene's folder: its first 36 bytes are a valid triangle, so that
/// reading it would load; the size appears in no message.
const SECRET_LEN: usize = 7777;

struct Layout {
    top: PathBuf,
    scene_dir: PathBuf,
    secret: PathBuf,
}

fn layout(name: &str) -> Layout {
    let top = std::env::temp_dir().join(format!("raylit-files-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&top);
    let scene_dir = top.join("scene");
    std::fs::create_dir_all(&scene_dir).unwrap();
    let mut bytes: Vec<u8> = [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0].iter().flat_map(|f| f.to_le_bytes()).collect();
    bytes.resize(SECRET_LEN, 0x5a);
    let secret = top.join("secret.bin");
    std::fs::write(&secret, &bytes).unwrap();
    std::fs::write(scene_dir.join("inside.bin"), &bytes).unwrap();
    Layout { top, scene_dir, secret }
}

/// A one-triangle scene whose buffer is `uri`, written into the scene folder.
fn scene_with_buffer(l: &Layout, uri: &str) -> PathBuf {
    let doc = serde_json::json!({
        "asset": {"version": "2.0"},
        "buffers": [{"uri": uri, "byteLength": 36}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0
    });
    let path = l.scene_dir.join("scene.gltf");
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    path
}

fn load(path: &Path, allow: &[PathBuf]) -> Result<(), ImportError> {
    load_gltf(path, &LoadOptions { allow_paths: allow.to_vec(), ..Default::default() }).map(drop)
}

#[test]
fn uris_outside_the_scene_folder_are_refused_with_the_rule_named() {
    let l = layout("outside");
    let secret = l.secret.display().to_string();
    std::os::unix::fs::symlink(&l.secret, l.scene_dir.join("link.bin")).unwrap();
    let fifo = std::ffi::CString::new(l.scene_dir.join("pipe.bin").display().to_string()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(fifo.as_ptr(), 0o600) }, 0);
    for (uri, rule) in [
        ("../secret.bin".to_string(), "outside the scene's folder"),
        ("%2e%2e%2fsecret.bin".to_string(), "outside the scene's folder"),
        ("sub/../../secret.bin".to_string(), "does not exist"),
        ("link.bin".to_string(), "outside the scene's folder"),
        (secret.clone(), "absolute paths"),
        (format!("file://{secret}"), "absolute paths"),
        ("/dev/zero".to_string(), "absolute paths"),
        ("http://example.com/secret.bin".to_string(), "'http:' URIs are not read"),
        ("pipe.bin".to_string(), "not a regular file"),
        ("%ff%fe".to_string(), "UTF-8"),
        ("missing.bin".to_string(), "does not exist"),
    ] {
        let path = scene_with_buffer(&l, &uri);
        let e = load(&path, &[]).expect_err(&uri);
        let message = e.to_string();
        assert!(matches!(e, ImportError::UriRefused { .. } | ImportError::MissingFile { .. }), "{uri}: {message}");
        assert!(message.contains(rule), "{uri}: {message}");
        assert!(message.contains("scene.gltf") && message.contains("buffer 0"), "{uri}: {message}");
        assert!(!message.contains(&SECRET_LEN.to_string()), "{uri}: the message gives the file's size: {message}");
    }
    // The missing file is named as the path it resolved to.
    let e = load(&scene_with_buffer(&l, "missing.bin"), &[]).unwrap_err().to_string();
    assert!(e.contains(&l.scene_dir.join("missing.bin").display().to_string()) || e.contains("missing.bin"), "{e}");
}

#[test]
fn files_inside_the_folder_and_allowed_folders_are_read() {
    let l = layout("inside");
    assert!(load(&scene_with_buffer(&l, "inside.bin"), &[]).is_ok());
    assert!(load(&scene_with_buffer(&l, "./inside.bin"), &[]).is_ok());
    // A data: URI is always read.
    let data = "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA";
    assert!(load(&scene_with_buffer(&l, data), &[]).is_ok());
    // --allow-path widens the policy: the parent folder's file, by relative and absolute path.
    let allow = [l.top.clone()];
    assert!(load(&scene_with_buffer(&l, "../secret.bin"), &allow).is_ok());
    assert!(load(&scene_with_buffer(&l, &l.secret.display().to_string()), &allow).is_ok());
    assert!(load(&scene_with_buffer(&l, &format!("file://{}", l.secret.display())), &allow).is_ok());
    // Allowed folders do not make devices readable.
    assert!(load(&scene_with_buffer(&l, "/dev/zero"), &[PathBuf::from("/dev")]).is_err());
}

#[test]
fn an_image_outside_the_folder_is_refused_like_a_buffer() {
    let l = layout("image");
    let png = l.top.join("outside.png");
    image::RgbImage::from_pixel(2, 2, image::Rgb([200, 10, 10])).save(&png).unwrap();
    let doc = serde_json::json!({
        "asset": {"version": "2.0"},
        "buffers": [{"uri": "inside.bin", "byteLength": 36}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}],
        "images": [{"uri": "../outside.png"}],
        "textures": [{"source": 0}],
        "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "material": 0}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0
    });
    let path = l.scene_dir.join("textured.gltf");
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    let e = load(&path, &[]).unwrap_err().to_string();
    assert!(e.contains("image 0") && e.contains("../outside.png") && e.contains("outside the scene's folder"), "{e}");
    assert!(load(&path, std::slice::from_ref(&l.top)).is_ok());
}

#[test]
fn names_from_the_file_reach_the_terminal_with_control_characters_escaped() {
    let l = layout("names");
    let doc = serde_json::json!({
        "asset": {"version": "2.0"},
        "buffers": [{"uri": "inside.bin", "byteLength": 36}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "cameras": [{"name": "cam\u{1b}]0;owned\u{7}", "type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1}}],
        "nodes": [{"mesh": 0}, {"camera": 0, "name": "n\u{1b}[2J"}],
        "scenes": [{"nodes": [0, 1]}],
        "scene": 0
    });
    let path = l.scene_dir.join("names.gltf");
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    let scene = load_gltf(&path, &LoadOptions::default()).unwrap();
    let text = raylit::info::describe(&scene, "names.gltf");
    assert!(!text.contains('\u{1b}') && !text.contains('\u{7}'), "{text:?}");
    assert!(text.contains("\\u{1b}"), "{text}");
}
