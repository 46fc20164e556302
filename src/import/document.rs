//! Parsing a glTF file into the gltf crate's document: the GLB container, the JSON, and validation,
//! with raylit's list of extensions ([`super::extensions`]) deciding which required extensions are
//! acceptable instead of the gltf crate's shorter one.

use std::borrow::Cow;

use gltf::json::validation::{Error as ValidationError, Validate};

use super::extensions::{remove_pointer_channels, Outline};
use super::ImportError;

/// A parsed, validated document with the GLB binary chunk (if any) and the number of
/// `KHR_animation_pointer` channels that were taken out of it.
pub(crate) struct Parsed {
    pub(crate) document: gltf::Document,
    pub(crate) blob: Option<Vec<u8>>,
    pub(crate) pointer_channels: usize,
}

/// Parses and validates a `.gltf` or `.glb` file held in `bytes`.
///
/// Before the gltf crate reads the JSON, its extension lists are checked: a required extension that
/// raylit does not implement fails with [`ImportError::UnsupportedExtension`]. `KHR_animation_pointer`
/// channels are removed (the gltf crate cannot read them). The gltf crate rejects every required
/// extension it does not know itself (`KHR_materials_specular` among them, whichever of its features
/// are on), so those reports are dropped from its validation: raylit's own check has run. The parsed
/// JSON is then pre-validated ([`super::prevalidate`]) before the crate's validation, which itself
/// panics on some of the faults the pre-validation reports.
///
/// Given the file's bytes to own, a GLB's binary chunk becomes the blob in place (the bytes before
/// and after it are cut off; nothing is copied but the JSON chunk).
pub(crate) fn parse(bytes: Cow<'_, [u8]>, file: &str) -> Result<Parsed, ImportError> {
    let gltf_error = |source| ImportError::Gltf { file: file.to_string(), source };
    let (json, blob): (Cow<[u8]>, Option<Vec<u8>>) = if bytes.starts_with(b"glTF") {
        // Where the binary chunk lies in `bytes` when the crate's chunk borrows them, else its copy.
        enum Chunk {
            At(std::ops::Range<usize>),
            Copied(Vec<u8>),
        }
        let (json, bin) = {
            let glb = gltf::Glb::from_slice(&bytes).map_err(gltf_error)?;
            let bin = glb.bin.map(|b| match b {
                Cow::Borrowed(b) => {
                    let start = b.as_ptr() as usize - bytes.as_ptr() as usize;
                    Chunk::At(start..start + b.len())
                }
                Cow::Owned(copy) => Chunk::Copied(copy),
            });
            (glb.json.into_owned(), bin)
        };
        let blob = bin.map(|bin| match (bin, bytes) {
            (Chunk::Copied(copy), _) => copy,
            (Chunk::At(range), Cow::Owned(mut owned)) => {
                owned.truncate(range.end);
                owned.drain(..range.start);
                owned
            }
            (Chunk::At(range), Cow::Borrowed(b)) => b[range].to_vec(),
        });
        (Cow::Owned(json), blob)
    } else {
        (bytes, None)
    };
    let outline = Outline::read(&json).unwrap_or_default();
    outline.check_required(file)?;
    let pointer_channels = outline.pointer_channels();
    let root: Result<gltf::json::Root, gltf::json::Error> = if pointer_channels == 0 {
        gltf::json::deserialize::from_slice(&json)
    } else {
        gltf::json::deserialize::from_slice::<serde_json::Value>(&json).and_then(|mut value| {
            remove_pointer_channels(&mut value);
            gltf::json::deserialize::from_value(value)
        })
    };
    let root = root.map_err(|e| gltf_error(gltf::Error::Deserialize(e)))?;
    super::prevalidate::check(&root, file)?;
    let document = gltf::Document::from_json_without_validation(root);
    validate(&document).map_err(gltf_error)?;
    Ok(Parsed { document, blob, pointer_channels })
}

/// The gltf crate's validation, less its reports on `extensionsRequired` (see [`parse`]).
fn validate(document: &gltf::Document) -> Result<(), gltf::Error> {
    let root = document.as_json();
    let mut errors = Vec::new();
    root.validate(root, gltf::json::Path::new, &mut |path, error| {
        let path = path();
        let required_extension = error == ValidationError::Unsupported && path.as_str().starts_with("extensionsRequired");
        if !required_extension {
            errors.push((path, error));
        }
    });
    if errors.is_empty() {
        Ok(())
    } else {
        Err(gltf::Error::Validation(errors))
    }
}
