//! Arrow columns built directly from rows, for the streams written at the highest rates.
//!
//! serde_arrow walks every row field by field through serde, looking each name up in the
//! struct's schema; for `board_readings` (hundreds of thousands of rows a minute at full
//! replay speed) and `mocap_frames` (a list of marker structs per row) that walk was a sixth
//! of the acquisition graph's time (`docs/benchmarks.md`, acquisition). These helpers build
//! each column in one pass over the rows instead. Each stream that uses them is tested to
//! give the same arrays as serde_arrow (`streams::roundtrip`).

use std::sync::Arc;

use arrow::array::{ArrayRef, BinaryArray, BooleanArray, ListArray, PrimitiveArray, StringArray, StructArray};
use arrow::buffer::OffsetBuffer;
use arrow::datatypes::{ArrowPrimitiveType, DataType, FieldRef};

use crate::record::SchemaError;

/// A non-null primitive column: `value` of every row.
pub(crate) fn primitive<T: ArrowPrimitiveType, R>(rows: &[R], value: impl Fn(&R) -> T::Native) -> ArrayRef {
    Arc::new(PrimitiveArray::<T>::from_iter_values(rows.iter().map(value)))
}

/// A non-null Boolean column.
pub(crate) fn booleans<R>(rows: &[R], value: impl Fn(&R) -> bool) -> ArrayRef {
    Arc::new(BooleanArray::from(rows.iter().map(value).collect::<Vec<bool>>()))
}

/// A non-null Binary column (i32 offsets).
pub(crate) fn binaries<'a, R>(rows: &'a [R], value: impl Fn(&'a R) -> &'a [u8]) -> ArrayRef {
    Arc::new(BinaryArray::from_iter_values(rows.iter().map(value)))
}

/// A non-null Utf8 column.
pub(crate) fn strings<'a, R>(rows: &'a [R], value: impl Fn(&'a R) -> &'a str) -> ArrayRef {
    Arc::new(StringArray::from_iter_values(rows.iter().map(value)))
}

/// A non-null list-of-structs column of `field` (as declared by [`crate::struct_of`]):
/// `lengths[i]` items for row `i`, `children` the struct's columns over all items, in the
/// order of the struct's fields.
pub(crate) fn list_of_structs(
    stream: &'static str,
    field: &FieldRef,
    lengths: impl IntoIterator<Item = usize>,
    children: Vec<ArrayRef>,
) -> Result<ArrayRef, SchemaError> {
    let mismatch = |detail: String| SchemaError::Mismatch { stream, detail };
    let DataType::List(item) = field.data_type() else {
        return Err(mismatch(format!("`{}` is not a list", field.name())));
    };
    let DataType::Struct(fields) = item.data_type() else {
        return Err(mismatch(format!("`{}` is not a list of structs", field.name())));
    };
    let items = StructArray::try_new(fields.clone(), children, None).map_err(|e| mismatch(e.to_string()))?;
    let list = ListArray::try_new(item.clone(), OffsetBuffer::from_lengths(lengths), Arc::new(items), None)
        .map_err(|e| mismatch(e.to_string()))?;
    Ok(Arc::new(list))
}
