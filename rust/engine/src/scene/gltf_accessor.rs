//! Bounds and type checks of a glTF accessor before the `gltf` crate's reader walks it.
//!
//! The reader trusts the document: an index accessor of float type reaches an
//! `unreachable!()`, a POSITION accessor of the wrong width slices past its element, and byte
//! offsets are added without overflow checks. Hostile or corrupt files must be errors naming
//! the mesh, so every accessor the importer reads is checked here first.

use gltf::accessor::{DataType, Dimensions};

/// Elements an accessor without a buffer view (all zeros, or only sparse values) may declare:
/// its memory is not bounded by the file's size, so it is bounded here (16 M elements).
pub const MAX_VIEWLESS_ELEMENTS: usize = 1 << 24;

/// What the importer can read from an accessor of one attribute.
#[derive(Clone, Copy, Debug)]
pub struct Expected {
    /// Attribute name for messages ("POSITION", "indices", ...).
    pub what: &'static str,
    pub dimensions: &'static [Dimensions],
    pub data_types: &'static [DataType],
    /// Integer components must be normalized (TEXCOORD); ignored for floats.
    pub normalized_ints: bool,
}

pub const POSITION: Expected = Expected { what: "POSITION", dimensions: &[Dimensions::Vec3], data_types: &[DataType::F32], normalized_ints: false };
pub const NORMAL: Expected = Expected { what: "NORMAL", dimensions: &[Dimensions::Vec3], data_types: &[DataType::F32], normalized_ints: false };
pub const TEXCOORD: Expected =
    Expected { what: "TEXCOORD", dimensions: &[Dimensions::Vec2], data_types: &[DataType::F32, DataType::U8, DataType::U16], normalized_ints: true };
pub const COLOR: Expected =
    Expected { what: "COLOR_0", dimensions: &[Dimensions::Vec3, Dimensions::Vec4], data_types: &[DataType::F32, DataType::U8, DataType::U16], normalized_ints: true };
pub const INDICES: Expected =
    Expected { what: "indices", dimensions: &[Dimensions::Scalar], data_types: &[DataType::U8, DataType::U16, DataType::U32], normalized_ints: false };

/// Bytes `[offset, offset + stride·(count−1) + element)` must lie inside `view`, and the view
/// inside its buffer; all with overflow checks.
fn check_range(what: &str, view: &gltf::buffer::View, buffers: &[gltf::buffer::Data], offset: usize, element: usize, count: usize) -> Result<(), String> {
    let buffer_len = buffers.get(view.buffer().index()).map(|d| d.0.len()).ok_or_else(|| format!("{what}: its buffer is missing"))?;
    let (view_offset, view_len) = (view.offset(), view.length());
    if view_offset.checked_add(view_len).is_none_or(|e| e > buffer_len) {
        return Err(format!("{what}: buffer view [{view_offset}, +{view_len}) lies outside its {buffer_len}-byte buffer"));
    }
    let stride = view.stride().unwrap_or(element);
    if stride < element {
        return Err(format!("{what}: byte stride {stride} is smaller than the {element}-byte element"));
    }
    let end = stride.checked_mul(count - 1).and_then(|x| x.checked_add(element)).and_then(|x| x.checked_add(offset));
    match end {
        Some(e) if e <= view_len => Ok(()),
        _ => Err(format!("{what}: {count} elements from byte {offset} do not fit in the {view_len}-byte buffer view")),
    }
}

/// Checks `acc` can be read as `expected` from `buffers` (the loaded buffer bytes, by index).
pub fn check(acc: &gltf::Accessor, buffers: &[gltf::buffer::Data], expected: Expected) -> Result<(), String> {
    let what = expected.what;
    if !expected.dimensions.contains(&acc.dimensions()) || !expected.data_types.contains(&acc.data_type()) {
        return Err(format!("{what} accessor has type {:?} of {:?}, expected {:?} of {:?}", acc.dimensions(), acc.data_type(), expected.dimensions, expected.data_types));
    }
    if expected.normalized_ints && acc.data_type() != DataType::F32 && !acc.normalized() {
        return Err(format!("{what} accessor has unnormalized integer components"));
    }
    check_bounds(acc, buffers, what)
}

/// Checks that every byte `acc` (of any type) reads lies inside `buffers`.
pub fn check_bounds(acc: &gltf::Accessor, buffers: &[gltf::buffer::Data], what: &str) -> Result<(), String> {
    let count = acc.count();
    if count == 0 {
        return Err(format!("{what} accessor is empty"));
    }
    let element = acc.size();
    match acc.view() {
        Some(view) => check_range(what, &view, buffers, acc.offset(), element, count)?,
        None if count > MAX_VIEWLESS_ELEMENTS => {
            return Err(format!("{what} accessor declares {count} elements without a buffer view (at most {MAX_VIEWLESS_ELEMENTS})"));
        }
        None => {}
    }
    if let Some(sparse) = acc.sparse() {
        let n = sparse.count();
        if n == 0 || n > count {
            return Err(format!("{what}: sparse count {n} is outside 1..={count}"));
        }
        let (indices, values) = (sparse.indices(), sparse.values());
        check_range(&format!("{what} sparse indices"), &indices.view(), buffers, indices.offset(), indices.index_type().size(), n)?;
        check_range(&format!("{what} sparse values"), &values.view(), buffers, values.offset(), element, n)?;
    }
    Ok(())
}
