//! Structure-aware mutations of glTF files: the JSON is parsed and edited as a tree (numbers set to
//! boundary values, indices pointed elsewhere, URIs made hostile, keys and array elements removed or
//! duplicated, node cycles), binary data (GLB chunks, `data:` URIs, image headers) has bytes and
//! 32-bit words overwritten, and GLB container headers get wrong lengths. All randomness comes from
//! [`Rng`], so a seed replays a run exactly.

use serde_json::Value;

/// SplitMix64 (Steele, Lea and Flood, "Fast splittable pseudorandom number generators", OOPSLA 2014).
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n` > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// Numbers that sit on the edges of what a reader must handle.
const NUMBERS: &[f64] = &[
    0.0, 1.0, -1.0, 2.0, 3.0, 4.0, 255.0, 256.0, 65535.0, 65536.0, 2147483647.0, 2147483648.0, 4294967295.0,
    4294967296.0, 9007199254740993.0, -2147483648.0, 1e30, -1e30, 1e-30, 0.5, 1e300, 5120.0, 5121.0, 5122.0,
    5123.0, 5125.0, 5126.0, 34962.0, 34963.0,
];

/// Strings a hostile or broken file may hold where a URI, a type or a name goes.
const STRINGS: &[&str] = &[
    "../outside.bin",
    "/etc/passwd",
    "file:///etc/passwd",
    "%2e%2e%2fx.bin",
    "%ff%fe",
    "http://example.com/x.bin",
    "data:application/octet-stream;base64,AAAA",
    "data:application/octet-stream;base64,!!!",
    "data:image/png;base64,iVBORw0KGgo=",
    "data:,",
    "",
    "\u{1b}[2J\u{1b}[31mname",
    "SCALAR",
    "VEC2",
    "VEC3",
    "VEC4",
    "MAT4",
    "orthographic",
    "perspective",
    "LINEAR",
    "STEP",
    "CUBICSPLINE",
    "weights",
    "rotation",
    "translation",
    "scale",
    "MASK",
    "BLEND",
    "OPAQUE",
    "spot",
    "point",
    "directional",
];

/// A path from the root of a JSON tree to one of its values.
type Path = Vec<Step>;

#[derive(Clone, Debug)]
enum Step {
    Key(String),
    Index(usize),
}

fn paths(v: &Value, here: &mut Path, out: &mut Vec<Path>) {
    out.push(here.clone());
    match v {
        Value::Object(m) => {
            for (k, child) in m {
                here.push(Step::Key(k.clone()));
                paths(child, here, out);
                here.pop();
            }
        }
        Value::Array(a) => {
            for (i, child) in a.iter().enumerate() {
                here.push(Step::Index(i));
                paths(child, here, out);
                here.pop();
            }
        }
        _ => {}
    }
}

fn at<'a>(v: &'a mut Value, path: &[Step]) -> Option<&'a mut Value> {
    let mut v = v;
    for s in path {
        v = match s {
            Step::Key(k) => v.get_mut(k.as_str())?,
            Step::Index(i) => v.get_mut(*i)?,
        };
    }
    Some(v)
}

/// One random edit of the JSON tree.
fn mutate_json(doc: &mut Value, rng: &mut Rng) {
    let mut all = Vec::new();
    paths(doc, &mut Vec::new(), &mut all);
    let path = rng.pick(&all).clone();
    let nodes = doc.get("nodes").and_then(Value::as_array).map_or(0, Vec::len);
    match rng.below(9) {
        // A number on an edge, or an index moved by one.
        0 | 1 => {
            if let Some(v) = at(doc, &path) {
                let n = v.as_f64();
                *v = match (n, rng.below(3)) {
                    (Some(n), 0) => serde_json::json!(n + 1.0),
                    (Some(n), 1) => serde_json::json!((n * 2.0).max(1.0)),
                    _ => serde_json::json!(*rng.pick(NUMBERS)),
                };
            }
        }
        // A string where a string (or anything) was.
        2 => {
            if let Some(v) = at(doc, &path) {
                *v = Value::String(rng.pick(STRINGS).to_string());
            }
        }
        // A key or element removed.
        3 => {
            if let Some((last, parent)) = path.split_last() {
                match (at(doc, parent), last) {
                    (Some(Value::Object(m)), Step::Key(k)) => {
                        m.remove(k);
                    }
                    (Some(Value::Array(a)), Step::Index(i)) if *i < a.len() => {
                        a.remove(*i);
                    }
                    _ => {}
                }
            }
        }
        // An element duplicated (more primitives, channels, nodes, ...).
        4 => {
            if let Some((Step::Index(i), parent)) = path.split_last() {
                if let Some(Value::Array(a)) = at(doc, parent) {
                    let copy = a[*i].clone();
                    a.push(copy);
                }
            }
        }
        // A value copied over another one of the tree (types and shapes from elsewhere in the file).
        5 => {
            let from = rng.pick(&all).clone();
            if let Some(v) = at(doc, &from).map(|v| v.clone()) {
                if let Some(target) = at(doc, &path) {
                    *target = v;
                }
            }
        }
        // Node cycles and shared children.
        6 if nodes > 0 => {
            let (a, b) = (rng.below(nodes), rng.below(nodes));
            if let Some(node) = doc["nodes"].get_mut(a).and_then(Value::as_object_mut) {
                node.insert("children".into(), serde_json::json!([b]));
            }
        }
        // A whole array made long: a deep chain of nodes, or many instances.
        7 if nodes > 0 => {
            let n = 1 + rng.below(3000);
            let list = doc["nodes"].as_array_mut().unwrap();
            let first = list.len();
            for i in 0..n {
                let child = if rng.below(2) == 0 { serde_json::json!([first + i + 1]) } else { serde_json::json!([]) };
                list.push(serde_json::json!({"children": child, "mesh": 0, "translation": [0.001, 0, 0]}));
            }
            let last = list.len() - 1;
            list[last].as_object_mut().unwrap().remove("children");
            if let Some(roots) = doc.pointer_mut("/scenes/0/nodes").and_then(Value::as_array_mut) {
                roots.push(serde_json::json!(first));
            }
        }
        // A field added where the reader may not expect it.
        _ => {
            if let Some(Value::Object(m)) = at(doc, &path) {
                let key = *rng.pick(&["count", "byteOffset", "byteLength", "byteStride", "bufferView", "uri", "index", "texCoord", "min", "max", "sparse", "extensions", "children", "mesh", "skin", "camera", "weights"]);
                let value = match rng.below(3) {
                    0 => serde_json::json!(*rng.pick(NUMBERS)),
                    1 => serde_json::json!([rng.pick(NUMBERS), rng.pick(NUMBERS), rng.pick(NUMBERS)]),
                    _ => Value::String(rng.pick(STRINGS).to_string()),
                };
                m.insert(key.into(), value);
            }
        }
    }
}

/// Overwrites a few bytes or a 32-bit word of `bytes`, or truncates it; `header` biases the edits
/// toward the first bytes (where image and container headers are).
pub fn mutate_bytes(bytes: &mut Vec<u8>, rng: &mut Rng, header: bool) {
    if bytes.is_empty() {
        bytes.extend_from_slice(&rng.next().to_le_bytes());
        return;
    }
    let span = if header { bytes.len().min(64) } else { bytes.len() };
    match rng.below(4) {
        0 => {
            for _ in 0..1 + rng.below(4) {
                let i = rng.below(span);
                bytes[i] ^= 1 << rng.below(8);
            }
        }
        1 if bytes.len() >= 4 => {
            let i = rng.below(span.max(4) - 3);
            let word = *rng.pick(&[0u32, 1, 0x7fff_ffff, 0x8000_0000, 0xffff_ffff, 0x0001_0000, 0x4000_0000]);
            bytes[i..i + 4].copy_from_slice(&word.to_le_bytes());
        }
        2 => {
            let keep = rng.below(bytes.len());
            bytes.truncate(keep);
        }
        _ => {
            let i = rng.below(span);
            bytes[i] = rng.next() as u8;
        }
    }
}

/// `data:...;base64,` payloads in the JSON: some get their decoded bytes mutated.
fn mutate_data_uris(doc: &mut Value, rng: &mut Rng) {
    use base64_lite::{decode, encode};
    let mut all = Vec::new();
    paths(doc, &mut Vec::new(), &mut all);
    let uris: Vec<Path> = all.into_iter().filter(|p| matches!(p.last(), Some(Step::Key(k)) if k == "uri")).collect();
    if uris.is_empty() {
        return;
    }
    let path = rng.pick(&uris).clone();
    let Some(Value::String(uri)) = at(doc, &path) else { return };
    let Some((head, payload)) = uri.split_once(";base64,") else { return };
    let Some(mut bytes) = decode(payload) else { return };
    let image = head.starts_with("data:image");
    mutate_bytes(&mut bytes, rng, image);
    *uri = format!("{head};base64,{}", encode(&bytes));
}

/// A mutated copy of `input` (a `.gltf` or `.glb` file's bytes): 1 to 4 edits.
pub fn mutate(input: &[u8], rng: &mut Rng) -> Vec<u8> {
    let glb = input.starts_with(b"glTF");
    let (json, bin) = if glb { split_glb(input).unwrap_or((input.to_vec(), None)) } else { (input.to_vec(), None) };
    let Ok(mut doc) = serde_json::from_slice::<Value>(&json) else {
        let mut bytes = input.to_vec();
        mutate_bytes(&mut bytes, rng, glb);
        return bytes;
    };
    let mut bin = bin;
    for _ in 0..1 + rng.below(4) {
        match rng.below(10) {
            0 if bin.is_some() => {
                let header = rng.below(2) == 0;
                mutate_bytes(bin.as_mut().unwrap(), rng, header);
            }
            1 => mutate_data_uris(&mut doc, rng),
            _ => mutate_json(&mut doc, rng),
        }
    }
    let json = serde_json::to_vec(&doc).unwrap();
    if !glb {
        return json;
    }
    let mut out = join_glb(&json, bin.as_deref());
    // Now and then, the container itself: a length field or the chunk headers.
    if rng.below(8) == 0 {
        mutate_bytes(&mut out, rng, true);
    }
    out
}

/// The JSON and BIN chunks of a GLB (glTF 2.0 §4.4), `None` when its header is unreadable.
fn split_glb(bytes: &[u8]) -> Option<(Vec<u8>, Option<Vec<u8>>)> {
    let u32_at = |i: usize| bytes.get(i..i + 4).map(|b| u32::from_le_bytes(b.try_into().unwrap()) as usize);
    let json_len = u32_at(12)?;
    let json = bytes.get(20..20 + json_len)?.to_vec();
    let bin_at = 20 + json_len;
    let bin = u32_at(bin_at).and_then(|len| bytes.get(bin_at + 8..bin_at + 8 + len)).map(<[u8]>::to_vec);
    Some((json, bin))
}

fn join_glb(json: &[u8], bin: Option<&[u8]>) -> Vec<u8> {
    let pad = |v: &mut Vec<u8>, with: u8| {
        while !v.len().is_multiple_of(4) {
            v.push(with);
        }
    };
    let mut json = json.to_vec();
    pad(&mut json, b' ');
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    if let Some(bin) = bin {
        let mut bin = bin.to_vec();
        pad(&mut bin, 0);
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&bin);
    }
    let total = out.len() as u32;
    out[8..12].copy_from_slice(&total.to_le_bytes());
    out
}

/// Base64 (RFC 4648 §4), enough for `data:` URIs.
mod base64_lite {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

    pub fn encode(bytes: &[u8]) -> String {
        let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
        for chunk in bytes.chunks(3) {
            let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
            let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
            for k in 0..4 {
                if k <= chunk.len() {
                    out.push(ALPHABET[(n >> (18 - 6 * k) & 63) as usize] as char);
                } else {
                    out.push('=');
                }
            }
        }
        out
    }

    pub fn decode(text: &str) -> Option<Vec<u8>> {
        let mut out = Vec::with_capacity(text.len() / 4 * 3);
        let (mut acc, mut bits) = (0u32, 0);
        for c in text.bytes().filter(|&c| c != b'=') {
            let v = ALPHABET.iter().position(|&a| a == c)? as u32;
            acc = (acc << 6) | v;
            bits += 6;
            if bits >= 8 {
                bits -= 8;
                out.push((acc >> bits) as u8);
            }
        }
        Some(out)
    }

    #[test]
    fn round_trips() {
        for n in 0..20 {
            let bytes: Vec<u8> = (0..n).map(|i| (i * 37 + 11) as u8).collect();
            assert_eq!(decode(&encode(&bytes)).unwrap(), bytes);
        }
        assert_eq!(encode(b"Man"), "TWFu");
        assert_eq!(encode(b"Ma"), "TWE=");
    }
}
