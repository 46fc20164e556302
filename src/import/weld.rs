//! Exact-duplicate vertices merged at import.
//!
//! A primitive written as a triangle soup (no indices, or indices that never share a vertex, as many
//! converters write it) stores a vertex once per triangle that uses it: three times the positions,
//! normals and texture coordinates that the surface needs. [`plan`] finds the vertices whose stored
//! bytes are equal in every attribute raylit reads from the primitive, keeps the first of each, and
//! maps the others onto it. Merged vertices decode to the same values bit for bit, so the triangles,
//! the tree built over them and every interpolated attribute are unchanged: a render is the same bytes
//! with or without the merge. Values that are equal but stored differently (`0.0` and `-0.0`, or
//! different integer encodings) are left apart, which costs memory and nothing else.
//!
//! A flat-shaded soup also stores a triangle's normal at each of its three corners, so that no two
//! corners of neighbouring triangles are the same vertex. When every triangle's corners agree bit for
//! bit, [`face_normals`] keeps one normal per triangle instead (`MeshData::face_normals`), which
//! shading reads as three equal corner normals: the same arithmetic on the same values, and the
//! vertices are then merged on their other attributes.
//!
//! Not searched: primitives whose indices already use each vertex twice or more on average (their
//! vertices are shared; on a 1M-triangle indexed grid the search found nothing and took 20–110 ms).
//! Not merged: primitives with sparse accessors, and those whose vertex order matters beyond the
//! triangles (the importer leaves out skinned and morphed primitives and those whose tangents it
//! derives; [`super::LoadOptions::keep_duplicate_vertices`] turns the merge off for a whole load).

use std::hash::{BuildHasher, Hasher};

use gltf::accessor::Accessor;
use gltf::buffer::Data;
use hashbrown::HashTable;
use raylit_systems::glam::Vec3;

use super::accessors::buffer_bytes;
use crate::budget::AllocationRefused;

/// Which vertices a primitive keeps.
#[derive(Debug)]
pub(crate) struct Weld {
    /// The file's index of each kept vertex, ascending.
    pub(crate) kept: Vec<u32>,
    /// For each of the file's vertices, the index of the kept vertex it becomes.
    pub(crate) remap: Vec<u32>,
}

impl Weld {
    /// The entries of `all` (one per vertex of the file) at the kept vertices, in order.
    pub(crate) fn select<T>(&self, all: impl IntoIterator<Item = T>) -> Result<Vec<T>, AllocationRefused> {
        let mut out = crate::budget::try_collect(std::iter::empty(), self.kept.len())?;
        let mut next = self.kept.iter().copied().peekable();
        for (i, item) in all.into_iter().enumerate() {
            if next.peek() == Some(&(i as u32)) {
                out.push(item);
                next.next();
            }
        }
        Ok(out)
    }

    /// Maps indices into the file's vertices onto the kept ones, in place.
    pub(crate) fn remap_indices(&self, indices: &mut [u32]) {
        for i in indices {
            *i = self.remap[*i as usize];
        }
    }
}

/// One normal per triangle, when every triangle's three corners have the same normal bit for bit
/// (a flat-shaded soup); `None` otherwise. `indices` must be in range for `normals`.
pub(crate) fn face_normals(normals: &[Vec3], indices: &[u32]) -> Option<Vec<Vec3>> {
    let bits = |i: u32| normals[i as usize].to_array().map(f32::to_bits);
    let flat = indices.chunks_exact(3).all(|t| bits(t[0]) == bits(t[1]) && bits(t[1]) == bits(t[2]));
    (flat && !indices.is_empty()).then(|| indices.chunks_exact(3).map(|t| normals[t[0] as usize]).collect())
}

/// The stored elements of one accessor: element `i` is `bytes[i * stride..][..size]`.
struct Column<'a> {
    bytes: &'a [u8],
    stride: usize,
    size: usize,
}

impl<'a> Column<'a> {
    /// `None` for a sparse accessor, one without a buffer view, or one whose data is not all there.
    fn new(accessor: &Accessor<'_>, buffers: &'a [Data], count: usize) -> Option<Self> {
        if accessor.sparse().is_some() || accessor.count() != count || count == 0 {
            return None;
        }
        let view = accessor.view()?;
        let size = accessor.size();
        let stride = view.stride().unwrap_or(size);
        let start = view.offset().checked_add(accessor.offset())?;
        let len = (count - 1).checked_mul(stride)?.checked_add(size)?;
        let bytes = buffer_bytes(buffers, view.buffer())?.get(start..start.checked_add(len)?)?;
        Some(Column { bytes, stride, size })
    }

    fn element(&self, i: usize) -> &'a [u8] {
        &self.bytes[i * self.stride..i * self.stride + self.size]
    }
}

/// The merge for a primitive of `count` vertices whose attributes are `accessors`, or `None` when
/// it has no duplicate vertex or cannot be merged (see the module doc). The accessors must have
/// passed [`super::accessors::check`].
pub(crate) fn plan(accessors: &[Accessor<'_>], buffers: &[Data], count: usize) -> Option<Weld> {
    let count_u32 = u32::try_from(count).ok()?;
    let columns: Vec<Column<'_>> = accessors.iter().map(|a| Column::new(a, buffers, count)).collect::<Option<_>>()?;
    // The hash only places vertices in the table; which vertex is kept does not depend on it.
    let state = foldhash::fast::FixedState::with_seed(0x7261_796c_6974);
    let hash = |i: u32| {
        let mut h = state.build_hasher();
        for c in &columns {
            h.write(c.element(i as usize));
        }
        h.finish()
    };
    let equal = |a: u32, b: u32| columns.iter().all(|c| c.element(a as usize) == c.element(b as usize));

    let mut kept: Vec<u32> = Vec::new();
    let mut remap: Vec<u32> = crate::budget::try_collect(std::iter::empty(), count).ok()?;
    // Entries: (index into `kept`, the vertex's hash). Keeping the hash makes a resize read no
    // vertex bytes; the 32-bit hash is spread over 64 bits (Knuth's multiplicative constant) for the
    // table's bucket and tag bits.
    let spread = |h: u32| u64::from(h).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    let mut table: HashTable<(u32, u32)> = HashTable::with_capacity(count / 8);
    for i in 0..count_u32 {
        let h = hash(i) as u32;
        let found = table.find(spread(h), |&(k, kh)| kh == h && equal(kept[k as usize], i)).map(|&(k, _)| k);
        match found {
            Some(k) => remap.push(k),
            None => {
                let k = kept.len() as u32;
                table.insert_unique(spread(h), (k, h), |&(_, kh)| spread(kh));
                kept.push(i);
                remap.push(k);
            }
        }
    }
    if kept.len() == count {
        return None;
    }
    kept.shrink_to_fit();
    Some(Weld { kept, remap })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn select_takes_the_kept_entries_in_order() {
        let weld = Weld { kept: vec![0, 2, 3], remap: vec![0, 0, 1, 2, 1] };
        assert_eq!(weld.select(['a', 'b', 'c', 'd', 'e']).unwrap(), vec!['a', 'c', 'd']);
        let mut indices = [4, 3, 2, 1, 0];
        weld.remap_indices(&mut indices);
        assert_eq!(indices, [1, 2, 1, 0, 0]);
    }
}
