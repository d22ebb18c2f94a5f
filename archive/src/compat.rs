//! Our streams' Arrow types mapped onto the types a Delta table holds.
//!
//! Delta has no unsigned integers, no fixed-size lists and microsecond timestamps only, so a
//! stream's columns are widened where they must be: `u8`/`u16`/`u32` to the next signed
//! width (exact), `u64` to `i64` (exact below 2⁶³; a larger value is an error, never a
//! wrap), fixed-size lists to lists, large and view strings and binaries to their plain
//! kind, dictionaries to their values, timestamps and durations to their `i64` count (the
//! unit stays in the column's metadata, so nanoseconds are kept). Field metadata (units)
//! is kept on every column.

use std::sync::Arc;

use deltalake::arrow::array::{ArrayRef, RecordBatch, StringArray};
use deltalake::arrow::compute::{CastOptions, cast_with_options};
use deltalake::arrow::datatypes::{DataType, Field, FieldRef, Fields, Schema, SchemaRef};

/// The column every stream table is partitioned by.
pub const SESSION_COLUMN: &str = "session_id";

/// The Delta-compatible type of `dt`, or `None` if Delta has no counterpart.
pub fn delta_type(dt: &DataType) -> Option<DataType> {
    use DataType as D;
    Some(match dt {
        D::Boolean | D::Int8 | D::Int16 | D::Int32 | D::Int64 | D::Float32 | D::Float64 | D::Utf8 | D::Binary => {
            dt.clone()
        }
        D::Date32 => D::Date32,
        D::Float16 => D::Float32,
        D::UInt8 => D::Int16,
        D::UInt16 => D::Int32,
        D::UInt32 | D::UInt64 => D::Int64,
        D::LargeUtf8 | D::Utf8View => D::Utf8,
        D::LargeBinary | D::BinaryView | D::FixedSizeBinary(_) => D::Binary,
        D::Timestamp(_, _) | D::Duration(_) | D::Date64 => D::Int64,
        D::Decimal128(p, s) if *p <= 38 => D::Decimal128(*p, *s),
        D::List(f) | D::LargeList(f) | D::FixedSizeList(f, _) | D::ListView(f) | D::LargeListView(f) => {
            D::List(Arc::new(delta_field(f)?))
        }
        D::Struct(fields) => {
            D::Struct(fields.iter().map(|f| delta_field(f).map(Arc::new)).collect::<Option<Fields>>()?)
        }
        D::Dictionary(_, values) => delta_type(values)?,
        _ => return None,
    })
}

fn delta_field(f: &FieldRef) -> Option<Field> {
    Some(Field::new(f.name(), delta_type(f.data_type())?, f.is_nullable()).with_metadata(f.metadata().clone()))
}

/// The table schema for a stream whose segments have `schema`: the session column first,
/// then every column in its Delta type. Errors name the column that does not fit.
pub fn table_schema(schema: &Schema) -> Result<SchemaRef, String> {
    let mut fields = vec![Field::new(SESSION_COLUMN, DataType::Utf8, false)];
    for f in schema.fields() {
        if f.name() == SESSION_COLUMN {
            return Err(format!("has a column named `{SESSION_COLUMN}`, which the archive reserves"));
        }
        let field = delta_field(f)
            .ok_or_else(|| format!("column `{}` is {}, which a Delta table cannot hold", f.name(), f.data_type()))?;
        fields.push(field);
    }
    Ok(Arc::new(Schema::new_with_metadata(fields, schema.metadata().clone())))
}

/// `batch` cast column by column (by name) to `target`, with `session` in the session
/// column. A value that does not fit (a `u64` at or above 2⁶³) is an error naming its column.
pub fn to_table_batch(batch: &RecordBatch, target: &SchemaRef, session: &str) -> Result<RecordBatch, String> {
    let options = CastOptions { safe: false, ..Default::default() };
    let mut columns: Vec<ArrayRef> = Vec::with_capacity(target.fields().len());
    for f in target.fields() {
        if f.name() == SESSION_COLUMN {
            columns.push(Arc::new(StringArray::from(vec![session; batch.num_rows()])));
            continue;
        }
        let source = batch
            .column_by_name(f.name())
            .ok_or_else(|| format!("has no column `{}`, which the archive's table has", f.name()))?;
        let cast = cast_with_options(source, f.data_type(), &options)
            .map_err(|e| format!("column `{}` ({} to {}): {e}", f.name(), source.data_type(), f.data_type()))?;
        columns.push(cast);
    }
    if let Some(extra) = batch.schema().fields().iter().find(|f| target.field_with_name(f.name()).is_err()) {
        return Err(format!("has a column `{}` that the archive's table does not", extra.name()));
    }
    RecordBatch::try_new(target.clone(), columns).map_err(|e| format!("building the table's batch: {e}"))
}

#[cfg(test)]
mod tests {
    use deltalake::arrow::array::{Array, FixedSizeListArray, Float32Array, Int64Array, ListArray, UInt64Array};

    use super::*;

    fn schema_of(fields: Vec<Field>) -> Schema {
        Schema::new(fields)
    }

    #[test]
    fn unsigned_and_fixed_size_columns_widen_and_keep_their_units() {
        let unit = [("stretchcap.unit".to_string(), "ns".to_string())].into_iter().collect();
        let item = Arc::new(Field::new("item", DataType::Float32, false));
        let s = schema_of(vec![
            Field::new("host_time_ns", DataType::UInt64, false).with_metadata(unit),
            Field::new("p", DataType::FixedSizeList(item, 3), false),
        ]);
        let t = table_schema(&s).unwrap();
        assert_eq!(t.field(0).name(), SESSION_COLUMN);
        assert_eq!(t.field(1).data_type(), &DataType::Int64);
        assert_eq!(t.field(1).metadata()["stretchcap.unit"], "ns");
        assert!(matches!(t.field(2).data_type(), DataType::List(_)));

        let times = UInt64Array::from(vec![1u64, 2, 3]);
        let values = Float32Array::from(vec![0.0f32, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
        let field = Arc::new(Field::new("item", DataType::Float32, false));
        let p = FixedSizeListArray::try_new(field, 3, Arc::new(values), None).unwrap();
        let batch = RecordBatch::try_new(Arc::new(s), vec![Arc::new(times), Arc::new(p)]).unwrap();
        let out = to_table_batch(&batch, &t, "take-1").unwrap();
        assert_eq!(out.num_rows(), 3);
        let sess = out.column(0).as_any().downcast_ref::<StringArray>().unwrap();
        assert_eq!(sess.value(2), "take-1");
        let t_ns = out.column(1).as_any().downcast_ref::<Int64Array>().unwrap();
        assert_eq!(t_ns.values(), &[1, 2, 3]);
        let lists = out.column(2).as_any().downcast_ref::<ListArray>().unwrap();
        assert_eq!(lists.value(1).len(), 3);
    }

    #[test]
    fn a_u64_past_i64_is_an_error_naming_the_column_not_a_wrap() {
        let s = Arc::new(schema_of(vec![Field::new("count", DataType::UInt64, false)]));
        let t = table_schema(&s).unwrap();
        let batch = RecordBatch::try_new(s, vec![Arc::new(UInt64Array::from(vec![u64::MAX]))]).unwrap();
        let e = to_table_batch(&batch, &t, "x").unwrap_err();
        assert!(e.contains("`count`"), "{e}");
    }

    #[test]
    fn the_session_column_is_reserved_and_unknown_types_are_named() {
        let s = schema_of(vec![Field::new(SESSION_COLUMN, DataType::Utf8, false)]);
        assert!(table_schema(&s).unwrap_err().contains("reserves"));
        let s = schema_of(vec![Field::new("u", DataType::Null, true)]);
        let e = table_schema(&s).unwrap_err();
        assert!(e.contains("column `u`"), "{e}");
    }
}
