//! How mesh attributes may be stored: the core glTF formats, and those `KHR_mesh_quantization` adds
//! (integer positions, normals, tangents and texture coordinates). Every format is read to `f32`.
//!
//! Without the extension a file gets the core rules, so a core file with an integer position is
//! still an error. With it (it is in the file's `extensionsUsed`), the extension's table applies:
//!
//! | attribute  | component types                                     | integers are        |
//! |------------|-----------------------------------------------------|---------------------|
//! | POSITION   | float, byte, unsigned byte, short, unsigned short   | normalized or not   |
//! | NORMAL     | float, byte, short                                  | normalized, always  |
//! | TEXCOORD_n | float, byte, unsigned byte, short, unsigned short   | normalized or not   |
//! | TANGENT    | float, byte, short                                  | normalized, always  |
//!
//! Normalized integers decode as `max(c / 127, −1)`, `c / 255`, `max(c / 32767, −1)`, `c / 65535`;
//! others are converted as they are (`c as f32`), the node transform carrying the dequantization
//! scale and offset, as exporters write it.

use gltf::accessor::{Accessor, DataType, Dimensions, Item};

use super::accessors::{check, read_floats};
use super::weld::Weld;

/// The name of the extension.
pub(crate) const KHR_MESH_QUANTIZATION: &str = "KHR_mesh_quantization";

/// How the integer components of an attribute are read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Integers {
    /// The accessor must be `normalized`.
    Normalized,
    /// As the accessor's `normalized` says.
    AsDeclared,
    /// As normalized values whatever the accessor says (the core rule for texture coordinates, which
    /// allows no other kind of integer).
    AlwaysNormalized,
}

/// The component types and types an attribute may have, and how its integers are read.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Format {
    pub(crate) allowed: &'static [(DataType, Dimensions)],
    pub(crate) integers: Integers,
}

/// The formats of the attributes raylit reads to `f32`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct AttributeFormats {
    pub(crate) position: Format,
    pub(crate) normal: Format,
    pub(crate) tex_coord: Format,
    pub(crate) tangent: Format,
}

/// Core glTF 2.0.
pub(crate) const CORE: AttributeFormats = AttributeFormats {
    position: Format { allowed: &[(DataType::F32, Dimensions::Vec3)], integers: Integers::Normalized },
    normal: Format { allowed: &[(DataType::F32, Dimensions::Vec3)], integers: Integers::Normalized },
    tex_coord: Format {
        allowed: &[(DataType::F32, Dimensions::Vec2), (DataType::U8, Dimensions::Vec2), (DataType::U16, Dimensions::Vec2)],
        integers: Integers::AlwaysNormalized,
    },
    tangent: Format { allowed: &[(DataType::F32, Dimensions::Vec4)], integers: Integers::Normalized },
};

/// With `KHR_mesh_quantization`.
pub(crate) const QUANTIZED: AttributeFormats = AttributeFormats {
    position: Format {
        allowed: &[
            (DataType::F32, Dimensions::Vec3),
            (DataType::I8, Dimensions::Vec3),
            (DataType::U8, Dimensions::Vec3),
            (DataType::I16, Dimensions::Vec3),
            (DataType::U16, Dimensions::Vec3),
        ],
        integers: Integers::AsDeclared,
    },
    normal: Format {
        allowed: &[(DataType::F32, Dimensions::Vec3), (DataType::I8, Dimensions::Vec3), (DataType::I16, Dimensions::Vec3)],
        integers: Integers::Normalized,
    },
    tex_coord: Format {
        allowed: &[
            (DataType::F32, Dimensions::Vec2),
            (DataType::I8, Dimensions::Vec2),
            (DataType::U8, Dimensions::Vec2),
            (DataType::I16, Dimensions::Vec2),
            (DataType::U16, Dimensions::Vec2),
        ],
        integers: Integers::AsDeclared,
    },
    tangent: Format {
        allowed: &[(DataType::F32, Dimensions::Vec4), (DataType::I8, Dimensions::Vec4), (DataType::I16, Dimensions::Vec4)],
        integers: Integers::Normalized,
    },
};

/// The attribute formats for a file whose `extensionsUsed` is `used`.
pub(crate) fn formats(used: &[String]) -> &'static AttributeFormats {
    if used.iter().any(|e| e == KHR_MESH_QUANTIZATION) {
        &QUANTIZED
    } else {
        &CORE
    }
}

/// Checks `accessor` against `format` (types, bounds, normalization) and reads it as floats (only
/// the vertices `weld` keeps, with one).
pub(crate) fn read_attribute<const N: usize>(
    accessor: &Accessor<'_>,
    format: &Format,
    buffers: &[gltf::buffer::Data],
    weld: Option<&Weld>,
) -> Result<Vec<[f32; N]>, String>
where
    [f32; N]: Item,
    [i8; N]: Item,
    [u8; N]: Item,
    [i16; N]: Item,
    [u16; N]: Item,
{
    check(accessor, format.allowed, buffers)?;
    let integer = accessor.data_type() != DataType::F32;
    let normalized = match format.integers {
        Integers::Normalized if integer && !accessor.normalized() => {
            return Err(format!("accessor {} holds integers but is not normalized", accessor.index()));
        }
        Integers::Normalized | Integers::AlwaysNormalized => true,
        Integers::AsDeclared => accessor.normalized(),
    };
    read_floats(accessor, normalized, buffers, weld)
}
