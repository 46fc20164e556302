//! Type and bounds checks on an accessor before the gltf crate's reader touches it.
//!
//! The gltf 1.4.1 reader trusts the file: it `debug_assert`s that the accessor type matches what it is
//! read as, computes `count - 1` without checking for zero, and silently returns `None` when a range
//! is out of its buffer. Every accessor raylit reads goes through [`check`] first so that a bad file
//! gets an error that says what is wrong instead.

use gltf::accessor::{Accessor, DataType, Dimensions, Item, Iter};
use gltf::buffer::{Data, View};

use super::weld::Weld;
use crate::animation::sample::{decode_i16, decode_i8, decode_u16, decode_u8};

/// The bytes of `buffer`, for the gltf crate's readers.
pub(crate) fn buffer_bytes<'s>(buffers: &'s [Data], buffer: gltf::Buffer<'_>) -> Option<&'s [u8]> {
    buffers.get(buffer.index()).map(|data| &data.0[..])
}

/// Checks that `accessor` has one of the `allowed` element types and that every element it names,
/// dense or sparse, lies inside its buffer view and buffer. Sparse indices must be strictly increasing
/// and below the accessor's count. Returns the problem as text.
pub(crate) fn check(
    accessor: &Accessor<'_>,
    allowed: &[(DataType, Dimensions)],
    buffers: &[Data],
) -> Result<(), String> {
    let index = accessor.index();
    let kind = (accessor.data_type(), accessor.dimensions());
    if !allowed.contains(&kind) {
        return Err(format!("accessor {index} is {:?} {:?}, expected one of {allowed:?}", kind.0, kind.1));
    }
    let count = accessor.count();
    if count == 0 {
        return Err(format!("accessor {index} has no elements"));
    }
    let element_size = accessor.size();
    match accessor.view() {
        Some(view) => {
            let view_len = check_view(&view, buffers).map_err(|p| format!("accessor {index}: {p}"))?;
            check_range(view.stride(), element_size, accessor.offset(), count, view_len)
                .map_err(|p| format!("accessor {index}: {p}"))?;
        }
        None if accessor.sparse().is_none() => {
            return Err(format!("accessor {index} has neither a bufferView nor sparse data"));
        }
        None => {}
    }
    if let Some(sparse) = accessor.sparse() {
        let n = sparse.count();
        if n == 0 || n > count {
            return Err(format!("accessor {index}: sparse count {n} is not in 1..={count}"));
        }
        let indices = sparse.indices();
        let view = indices.view();
        let index_size = indices.index_type().size();
        let view_len = check_view(&view, buffers).map_err(|p| format!("accessor {index} sparse indices: {p}"))?;
        check_range(view.stride(), index_size, indices.offset(), n, view_len)
            .map_err(|p| format!("accessor {index} sparse indices: {p}"))?;
        let bytes = buffer_bytes(buffers, view.buffer())
            .and_then(|b| b.get(view.offset() + indices.offset()..view.offset() + view_len))
            .ok_or_else(|| format!("accessor {index} sparse indices: buffer data missing"))?;
        let stride = view.stride().unwrap_or(index_size);
        let mut previous: Option<u64> = None;
        for i in 0..n {
            let at = i * stride;
            let value = bytes
                .get(at..at + index_size)
                .map(|b| b.iter().rev().fold(0u64, |acc, &byte| (acc << 8) | u64::from(byte)))
                .ok_or_else(|| format!("accessor {index} sparse indices: element {i} out of range"))?;
            if value >= count as u64 {
                return Err(format!("accessor {index}: sparse index {value} out of range for {count} elements"));
            }
            if previous.is_some_and(|p| p >= value) {
                return Err(format!("accessor {index}: sparse indices are not strictly increasing"));
            }
            previous = Some(value);
        }
        let values = sparse.values();
        let view = values.view();
        let view_len = check_view(&view, buffers).map_err(|p| format!("accessor {index} sparse values: {p}"))?;
        check_range(view.stride(), element_size, values.offset(), n, view_len)
            .map_err(|p| format!("accessor {index} sparse values: {p}"))?;
    }
    Ok(())
}

/// Reads an accessor of `N` components (checked by [`check`] first) as floats, whatever its component
/// type: integers are decoded with the glTF spec's rules for normalized values when `normalized`
/// (`max(c / 127, -1)` for signed bytes, `c / 255` for unsigned bytes, likewise for shorts), and
/// converted as they are otherwise. With `weld`, only the vertices it keeps are returned. Errors: the
/// buffer data is missing, the type is `U32`, or the memory for the values cannot be allocated.
pub(crate) fn read_floats<const N: usize>(
    accessor: &Accessor<'_>,
    normalized: bool,
    buffers: &[Data],
    weld: Option<&Weld>,
) -> Result<Vec<[f32; N]>, String>
where
    [f32; N]: Item,
    [i8; N]: Item,
    [u8; N]: Item,
    [i16; N]: Item,
    [u16; N]: Item,
{
    fn read<T: Item + Copy, const N: usize>(
        accessor: &Accessor<'_>,
        buffers: &[Data],
        weld: Option<&Weld>,
        f: impl Fn(T) -> f32,
    ) -> Result<Vec<[f32; N]>, String>
    where
        [T; N]: Item,
    {
        let iter = Iter::<[T; N]>::new(accessor.clone(), |b| buffer_bytes(buffers, b)).ok_or("buffer data missing")?;
        let elements = iter.map(|element| element.map(&f));
        match weld {
            Some(weld) => weld.select(elements),
            None => crate::budget::try_collect(elements, accessor.count()),
        }
        .map_err(|refused| format!("accessor {}: {refused}", accessor.index()))
    }
    let w = weld;
    match (accessor.data_type(), normalized) {
        (DataType::F32, _) => read::<f32, N>(accessor, buffers, w, |x| x),
        (DataType::I8, true) => read::<i8, N>(accessor, buffers, w, decode_i8),
        (DataType::U8, true) => read::<u8, N>(accessor, buffers, w, decode_u8),
        (DataType::I16, true) => read::<i16, N>(accessor, buffers, w, decode_i16),
        (DataType::U16, true) => read::<u16, N>(accessor, buffers, w, decode_u16),
        (DataType::I8, false) => read::<i8, N>(accessor, buffers, w, f32::from),
        (DataType::U8, false) => read::<u8, N>(accessor, buffers, w, f32::from),
        (DataType::I16, false) => read::<i16, N>(accessor, buffers, w, f32::from),
        (DataType::U16, false) => read::<u16, N>(accessor, buffers, w, f32::from),
        (DataType::U32, _) => Err(format!("accessor {} is unsigned int, which is not read as floats", accessor.index())),
    }
}

/// Checks that `view` lies inside its buffer (declared length and loaded data); returns its length.
fn check_view(view: &View<'_>, buffers: &[Data]) -> Result<usize, String> {
    let buffer = view.buffer();
    let loaded = buffers.get(buffer.index()).map_or(0, |d| d.0.len());
    let available = buffer.length().min(loaded);
    let end = view.offset().checked_add(view.length());
    match end {
        Some(end) if end <= available => Ok(view.length()),
        _ => Err(format!(
            "bufferView {} (offset {}, length {}) reaches past the end of buffer {} ({available} bytes)",
            view.index(),
            view.offset(),
            view.length(),
            buffer.index()
        )),
    }
}

/// Checks that `count` elements of `element_size` bytes, `stride` apart, starting at `offset`, fit in
/// `view_len` bytes.
pub(crate) fn check_range(
    stride: Option<usize>,
    element_size: usize,
    offset: usize,
    count: usize,
    view_len: usize,
) -> Result<(), String> {
    let stride = stride.unwrap_or(element_size);
    if stride < element_size {
        return Err(format!("byteStride {stride} is smaller than the element size {element_size}"));
    }
    let end = count
        .checked_sub(1)
        .and_then(|last| last.checked_mul(stride))
        .and_then(|bytes| bytes.checked_add(offset))
        .and_then(|bytes| bytes.checked_add(element_size));
    match end {
        Some(end) if end <= view_len => Ok(()),
        _ => Err(format!(
            "{count} elements of {element_size} bytes (stride {stride}) from offset {offset} do not fit in {view_len} bytes"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::check_range;

    #[test]
    fn range_fits_exactly() {
        assert!(check_range(None, 12, 0, 3, 36).is_ok());
        assert!(check_range(Some(16), 12, 4, 3, 4 + 32 + 12).is_ok());
    }

    #[test]
    fn range_one_byte_too_long_is_rejected() {
        assert!(check_range(None, 12, 1, 3, 36).is_err());
        assert!(check_range(Some(8), 12, 0, 1, 100).is_err(), "stride below element size");
        assert!(check_range(None, 4, usize::MAX - 2, 2, 100).is_err(), "overflow must not wrap");
    }
}
