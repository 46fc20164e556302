//! A document's buffers as the importer reads them: loaded from their URIs or the GLB chunk, with every
//! `EXT_meshopt_compression` buffer view decoded (the `meshopt` crate's decoder).
//!
//! Decoding rewrites the document: the data of each compressed view is decoded into one extra buffer,
//! appended after the file's own, and the view is pointed at it, so that accessors read decoded data
//! through the ordinary readers. A placeholder buffer (tagged `fallback`, or with no URI and not the
//! GLB chunk) that only compressed views point at is not loaded. A file without compressed views is
//! loaded exactly as the gltf crate loads it.

use gltf::buffer::Data;
use gltf::json::validation::USize64;
use gltf::json::Index;
use serde::Deserialize;

use crate::budget::MemoryBudget;

use super::ImportError;

/// The name of the extension.
const MESHOPT: &str = "EXT_meshopt_compression";

/// At most this many decoded bytes per compressed byte. The densest meshopt bitstream is the attribute
/// codec's version 1, where a block of up to 256 elements can store a byte lane in 2 bits (1024 bytes
/// of a 4-byte stride per control byte); indices take at least one byte per triangle or per index.
/// A view that claims more cannot be real data, and is refused before anything is allocated for it.
const MAX_EXPANSION: usize = 1024;

/// A bufferView's `EXT_meshopt_compression` object.
#[derive(Debug, Deserialize)]
#[serde(rename_all = "camelCase")]
struct Compressed {
    buffer: usize,
    #[serde(default)]
    byte_offset: usize,
    byte_length: usize,
    byte_stride: usize,
    count: usize,
    mode: Mode,
    #[serde(default)]
    filter: Filter,
}

#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(rename_all = "UPPERCASE")]
enum Mode {
    Attributes,
    Triangles,
    Indices,
}

impl Mode {
    fn name(self) -> &'static str {
        match self {
            Mode::Attributes => "ATTRIBUTES",
            Mode::Triangles => "TRIANGLES",
            Mode::Indices => "INDICES",
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize)]
#[serde(rename_all = "UPPERCASE")]
enum Filter {
    #[default]
    None,
    Octahedral,
    Quaternion,
    Exponential,
}

/// Loads the buffers of `document` and decodes its compressed views; returns the document (rewritten
/// where views were decoded) with the buffer data, one entry per buffer.
pub(crate) fn load(
    document: gltf::Document,
    files: &super::files::FilePolicy,
    blob: Option<Vec<u8>>,
    file: &str,
    budget: &mut MemoryBudget,
) -> Result<(gltf::Document, Vec<Data>), ImportError> {
    let invalid = |view: usize, problem: String| ImportError::Meshopt { file: file.to_string(), view, problem };
    let mut compressed = Vec::with_capacity(document.views().len());
    for view in document.views() {
        compressed.push(match view.extension_value(MESHOPT) {
            Some(value) => Some(
                Compressed::deserialize(value).map_err(|e| invalid(view.index(), format!("malformed extension: {e}")))?,
            ),
            None => None,
        });
    }
    if compressed.iter().all(Option::is_none) {
        let mut blob = blob;
        let buffers = document.buffers().map(|b| buffer_data(&b, files, &mut blob, file, budget)).collect::<Result<_, _>>()?;
        return Ok((document, buffers));
    }

    let skip = placeholders(&document, &compressed, blob.is_some());
    let mut blob = blob;
    let mut buffers = Vec::with_capacity(document.buffers().len() + 1);
    for buffer in document.buffers() {
        if skip[buffer.index()] {
            buffers.push(Data(Vec::new()));
            continue;
        }
        buffers.push(buffer_data(&buffer, files, &mut blob, file, budget)?);
    }

    let mut root = document.into_json();
    let decoded_buffer = root.buffers.len();
    let mut decoded = Vec::new();
    for (index, c) in compressed.iter().enumerate() {
        let Some(c) = c else { continue };
        let view = &root.buffer_views[index];
        // The decoded size is declared by the file: budgeted before the decoder allocates it.
        budget.charge(c.count.saturating_mul(c.byte_stride) as u64).map_err(|detail| ImportError::OverBudget {
            file: file.to_string(),
            what: format!("bufferView {index} (EXT_meshopt_compression, {} × {} bytes)", c.count, c.byte_stride),
            detail,
        })?;
        let bytes = decode(c, view.byte_length.0, view.byte_stride.map(|s| s.0), &root.buffers, &buffers)
            .map_err(|problem| invalid(index, problem))?;
        while !decoded.len().is_multiple_of(4) {
            decoded.push(0);
        }
        let view = &mut root.buffer_views[index];
        view.buffer = Index::new(u32::try_from(decoded_buffer).unwrap_or(u32::MAX));
        view.byte_offset = Some(USize64::from(decoded.len()));
        decoded.extend_from_slice(&bytes);
    }
    root.buffers.push(gltf::json::Buffer {
        byte_length: USize64::from(decoded.len()),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    buffers.push(Data(decoded));
    Ok((gltf::Document::from_json_without_validation(root), buffers))
}

/// The bytes of `buffer`: the GLB's binary chunk, or what its URI names under the file policy;
/// at least the buffer's declared length, padded to a multiple of 4 as the gltf crate pads.
fn buffer_data(
    buffer: &gltf::Buffer<'_>,
    files: &super::files::FilePolicy,
    blob: &mut Option<Vec<u8>>,
    file: &str,
    budget: &mut MemoryBudget,
) -> Result<Data, ImportError> {
    let gltf_error = |source| ImportError::Gltf { file: file.to_string(), source };
    let what = format!("buffer {}", buffer.index());
    let mut data = match buffer.source() {
        gltf::buffer::Source::Bin => blob.take().ok_or_else(|| gltf_error(gltf::Error::MissingBlob))?,
        gltf::buffer::Source::Uri(uri) => files.read(uri, file, &what, budget)?,
    };
    budget.charge(data.len() as u64).map_err(|detail| ImportError::OverBudget { file: file.to_string(), what, detail })?;
    if data.len() < buffer.length() {
        return Err(gltf_error(gltf::Error::BufferLength { buffer: buffer.index(), expected: buffer.length(), actual: data.len() }));
    }
    while !data.len().is_multiple_of(4) {
        data.push(0);
    }
    Ok(Data(data))
}

/// Which buffers need not be loaded: placeholders (tagged `fallback`, or without a URI and not the GLB
/// chunk) that no compressed view reads from and that only compressed views point at.
fn placeholders(document: &gltf::Document, compressed: &[Option<Compressed>], has_blob: bool) -> Vec<bool> {
    let n = document.buffers().len();
    let mut only_compressed_views = vec![true; n];
    let mut is_source = vec![false; n];
    for (view, c) in document.views().zip(compressed) {
        if let Some(slot) = only_compressed_views.get_mut(view.buffer().index()) {
            *slot &= c.is_some();
        }
        if let Some(slot) = c.as_ref().and_then(|c| is_source.get_mut(c.buffer)) {
            *slot = true;
        }
    }
    // The gltf crate gives the GLB chunk to the first buffer without a URI.
    let is_bin = |b: &gltf::Buffer<'_>| matches!(b.source(), gltf::buffer::Source::Bin);
    let glb_chunk = if has_blob { document.buffers().find(is_bin) } else { None };
    document
        .buffers()
        .map(|buffer| {
            let fallback = buffer
                .extension_value(MESHOPT)
                .and_then(|e| e.get("fallback"))
                .and_then(serde_json::Value::as_bool)
                .unwrap_or(false);
            let no_data = is_bin(&buffer) && glb_chunk.as_ref().map(gltf::Buffer::index) != Some(buffer.index());
            let i = buffer.index();
            (fallback || no_data) && only_compressed_views[i] && !is_source[i]
        })
        .collect()
}

/// Checks `c` against the extension's rules and the view it belongs to (`view_length` and
/// `view_stride` of the parent bufferView), then decodes it. Returns the view's bytes.
fn decode(
    c: &Compressed,
    view_length: u64,
    view_stride: Option<usize>,
    json_buffers: &[gltf::json::Buffer],
    buffers: &[Data],
) -> Result<Vec<u8>, String> {
    let (count, stride) = (c.count, c.byte_stride);
    let size = count.checked_mul(stride).filter(|&s| s as u64 == view_length).ok_or_else(|| {
        format!("count {count} × byteStride {stride} is not the bufferView's byteLength {view_length}")
    })?;
    if view_stride.is_some_and(|s| s != stride) {
        return Err(format!("byteStride {stride} differs from the bufferView's byteStride {}", view_stride.unwrap_or(0)));
    }
    match c.mode {
        Mode::Attributes if stride == 0 || !stride.is_multiple_of(4) || stride > 256 => {
            return Err(format!("ATTRIBUTES need a byteStride that is a multiple of 4 up to 256, not {stride}"));
        }
        Mode::Triangles | Mode::Indices if stride != 2 && stride != 4 => {
            return Err(format!("{} need a byteStride of 2 or 4, not {stride}", c.mode.name()));
        }
        Mode::Triangles if !count.is_multiple_of(3) => {
            return Err(format!("TRIANGLES count {count} is not a multiple of 3"));
        }
        Mode::Triangles | Mode::Indices if c.filter != Filter::None => {
            return Err(format!("{} cannot have a filter", c.mode.name()));
        }
        _ => {}
    }
    match c.filter {
        Filter::Octahedral if stride != 4 && stride != 8 => {
            return Err(format!("the OCTAHEDRAL filter needs a byteStride of 4 or 8, not {stride}"));
        }
        Filter::Quaternion if stride != 8 => {
            return Err(format!("the QUATERNION filter needs a byteStride of 8, not {stride}"));
        }
        _ => {}
    }
    let declared = json_buffers.get(c.buffer).map_or(0, |b| b.byte_length.0);
    let loaded = buffers.get(c.buffer).map_or(0, |d| d.0.len());
    let available = usize::try_from(declared).unwrap_or(usize::MAX).min(loaded);
    let source = c
        .byte_offset
        .checked_add(c.byte_length)
        .filter(|&end| end <= available)
        .and_then(|end| buffers.get(c.buffer)?.0.get(c.byte_offset..end))
        .ok_or_else(|| {
            format!(
                "compressed data (offset {}, length {}) reaches past the end of buffer {} ({available} bytes)",
                c.byte_offset, c.byte_length, c.buffer
            )
        })?;
    if size > source.len().saturating_mul(MAX_EXPANSION) {
        return Err(format!("{size} bytes cannot be decoded from {} compressed bytes", source.len()));
    }
    let malformed = |e: meshopt::Error| format!("the compressed data is malformed ({e})");
    let bytes = match (c.mode, stride) {
        (Mode::Attributes, _) => decode_attributes(source, count, stride, c.filter).map_err(malformed)?,
        (Mode::Triangles, 2) => meshopt::decode_index_buffer::<u16>(source, count)
            .map_err(malformed)?
            .iter()
            .flat_map(|i| i.to_le_bytes())
            .collect(),
        (Mode::Triangles, _) => meshopt::decode_index_buffer::<u32>(source, count)
            .map_err(malformed)?
            .iter()
            .flat_map(|i| i.to_le_bytes())
            .collect(),
        (Mode::Indices, 2) => meshopt::decode_index_sequence::<u16>(source, count)
            .map_err(malformed)?
            .iter()
            .flat_map(|i| i.to_le_bytes())
            .collect(),
        (Mode::Indices, _) => meshopt::decode_index_sequence::<u32>(source, count)
            .map_err(malformed)?
            .iter()
            .flat_map(|i| i.to_le_bytes())
            .collect(),
    };
    Ok(bytes)
}

/// Decodes `count` elements of `stride` bytes (a multiple of 4, at most 256, checked by the caller)
/// and applies `filter` (whose stride rule the caller checked too). The decoder and the filters write
/// through 16- and 32-bit pointers, so the output is kept in 32-bit words.
fn decode_attributes(source: &[u8], count: usize, stride: usize, filter: Filter) -> Result<Vec<u8>, meshopt::Error> {
    debug_assert!(stride > 0 && stride.is_multiple_of(4) && stride <= 256);
    let mut words = vec![0u32; count * stride / 4];
    let destination = words.as_mut_ptr().cast::<std::ffi::c_void>();
    // SAFETY: `words` holds `count * stride` bytes, aligned for the 16- and 32-bit writes of the
    // filters; the decoder reads at most `source.len()` bytes of `source` and is safe on untrusted
    // input; the stride rules of each function (multiple of 4 up to 256; OCTAHEDRAL 4 or 8;
    // QUATERNION 8; EXPONENTIAL a multiple of 4) were checked by the caller, so meshopt's assertions
    // hold.
    let code = unsafe {
        meshopt::ffi::meshopt_decodeVertexBuffer(destination, count, stride, source.as_ptr(), source.len())
    };
    if code != 0 {
        return Err(meshopt::Error::Native(code));
    }
    unsafe {
        match filter {
            Filter::None => {}
            Filter::Octahedral => meshopt::ffi::meshopt_decodeFilterOct(destination, count, stride),
            Filter::Quaternion => meshopt::ffi::meshopt_decodeFilterQuat(destination, count, stride),
            Filter::Exponential => meshopt::ffi::meshopt_decodeFilterExp(destination, count, stride),
        }
    }
    // The words hold the bytes in memory order.
    Ok(words.iter().flat_map(|w| w.to_ne_bytes()).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn compressed(mode: Mode, stride: usize, count: usize, filter: Filter, byte_length: usize) -> Compressed {
        Compressed { buffer: 0, byte_offset: 0, byte_length, byte_stride: stride, count, mode, filter }
    }

    fn buffer(length: usize) -> gltf::json::Buffer {
        gltf::json::Buffer {
            byte_length: USize64::from(length),
            name: None,
            uri: None,
            extensions: None,
            extras: Default::default(),
        }
    }

    #[test]
    fn attributes_round_trip_through_the_encoder() {
        let vertices: Vec<[u16; 4]> = (0..40u16).map(|i| [i, 2 * i, 3 * i + 1, 7]).collect();
        let encoded = meshopt::encode_vertex_buffer(&vertices).expect("encode");
        let c = compressed(Mode::Attributes, 8, vertices.len(), Filter::None, encoded.len());
        let bytes = decode(&c, 8 * 40, Some(8), &[buffer(encoded.len())], &[Data(encoded)]).expect("decode");
        let expected: Vec<u8> = vertices.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
        assert_eq!(bytes, expected);
    }

    #[test]
    fn triangles_round_trip_through_the_encoder() {
        let indices = [0u32, 1, 2, 2, 1, 3, 3, 1, 4];
        let encoded = meshopt::encode_index_buffer(&indices, 5).expect("encode");
        let c = compressed(Mode::Triangles, 2, indices.len(), Filter::None, encoded.len());
        let bytes = decode(&c, 18, None, &[buffer(encoded.len())], &[Data(encoded)]).expect("decode");
        let expected: Vec<u8> = indices.iter().flat_map(|&i| (i as u16).to_le_bytes()).collect();
        assert_eq!(bytes, expected);
    }

    #[test]
    fn rule_breaking_views_are_refused_before_decoding() {
        let data = [Data(vec![0; 64])];
        let buffers = [buffer(64)];
        let refuse = |c: Compressed, view_length: u64, stride: Option<usize>| {
            decode(&c, view_length, stride, &buffers, &data).expect_err("must be refused")
        };
        let e = refuse(compressed(Mode::Attributes, 6, 2, Filter::None, 64), 12, None);
        assert!(e.contains("multiple of 4"), "{e}");
        let e = refuse(compressed(Mode::Triangles, 2, 4, Filter::None, 64), 8, None);
        assert!(e.contains("multiple of 3"), "{e}");
        let e = refuse(compressed(Mode::Attributes, 4, 3, Filter::Quaternion, 64), 12, None);
        assert!(e.contains("QUATERNION"), "{e}");
        let e = refuse(compressed(Mode::Attributes, 4, 3, Filter::None, 64), 16, None);
        assert!(e.contains("byteLength"), "{e}");
        let e = refuse(compressed(Mode::Attributes, 4, 3, Filter::None, 64), 12, Some(8));
        assert!(e.contains("differs"), "{e}");
        let e = refuse(compressed(Mode::Attributes, 4, 3, Filter::None, 65), 12, None);
        assert!(e.contains("past the end"), "{e}");
        let e = refuse(compressed(Mode::Attributes, 4, 1 << 20, Filter::None, 64), 4 << 20, None);
        assert!(e.contains("cannot be decoded"), "{e}");
        let e = refuse(compressed(Mode::Attributes, 4, 3, Filter::None, 64), 12, None);
        assert!(e.contains("malformed"), "{e}");
    }
}
