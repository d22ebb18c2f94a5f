//! Parquet segments: immutable, zstd-compressed, written atomically.

use std::fs::File;
use std::path::{Path, PathBuf};

use arrow::datatypes::{DataType, Field, SchemaRef};
use arrow::record_batch::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::{ParquetRecordBatchReader, ParquetRecordBatchReaderBuilder};
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;

use crate::error::SessionError;
use crate::paths::sync_dir;

/// Rows per Parquet row group. The writer holds a row group's encoded columns in memory
/// until it is complete, so this bounds what a compaction holds at once (about 2 MB for the
/// widest stream) regardless of the segment's size.
pub const ROW_GROUP_ROWS: usize = 16_384;

/// Writes `batches` as the Parquet segment `path`: to `path.tmp`, fsync, rename, dir fsync.
///
/// The batches are consumed one at a time, so a caller that streams them (compaction reads
/// a WAL batch by batch) never holds the whole segment in memory.
pub fn write_segment(
    path: &Path,
    schema: &SchemaRef,
    batches: impl IntoIterator<Item = RecordBatch>,
) -> Result<u64, SessionError> {
    let tmp = PathBuf::from(format!("{}.tmp", path.display()));
    let perr = |source| SessionError::Parquet { path: tmp.clone(), source };
    let file = File::create(&tmp).map_err(SessionError::io(&tmp, "creating the segment"))?;
    let props = WriterProperties::builder()
        .set_compression(Compression::ZSTD(ZstdLevel::default()))
        // Plain encoding under zstd: the streams are raw bytes and measured floats, nearly
        // every value unique, and building a dictionary that then overflowed was a third of
        // what closing a session cost (`docs/benchmarks.md`, acquisition).
        .set_dictionary_enabled(false)
        .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
        .set_key_value_metadata(Some(footer_metadata(schema)))
        .build();
    let mut writer = ArrowWriter::try_new(file, schema.clone(), Some(props)).map_err(perr)?;
    let mut rows = 0u64;
    for batch in batches {
        writer.write(&batch).map_err(perr)?;
        rows += batch.num_rows() as u64;
    }
    let file = writer.into_inner().map_err(perr)?;
    file.sync_all().map_err(SessionError::io(&tmp, "fsync of the segment"))?;
    drop(file);
    std::fs::rename(&tmp, path).map_err(SessionError::io(path, "renaming the segment into place"))?;
    if let Some(dir) = path.parent() {
        sync_dir(dir).map_err(SessionError::io(dir, "fsync of the stream directory"))?;
    }
    Ok(rows)
}

/// The footer's key-value entries beside `ARROW:schema`, for readers that do not decode
/// the Arrow schema (DuckDB's `parquet_kv_metadata`, Spark): the schema's own metadata
/// (`stretchcap.schema`, `.schema_version`, `.time_column`) and `stretchcap.unit.COLUMN`
/// for every column with a unit, `COLUMN` its dotted path (`markers.x_mm`; a list's unit is
/// its items').
pub fn footer_metadata(schema: &SchemaRef) -> Vec<KeyValue> {
    let mut kv: Vec<KeyValue> = schema.metadata().iter().map(|(k, v)| KeyValue::new(k.clone(), v.clone())).collect();
    kv.sort_by(|a, b| a.key.cmp(&b.key));
    for field in schema.fields() {
        push_units(field, field.name(), &mut kv);
    }
    kv
}

fn push_units(field: &Field, path: &str, kv: &mut Vec<KeyValue>) {
    if let Some(unit) = field.metadata().get(stretchcap_schemas::UNIT_KEY) {
        kv.push(KeyValue::new(format!("stretchcap.unit.{path}"), unit.clone()));
    }
    match field.data_type() {
        DataType::List(item) | DataType::LargeList(item) | DataType::FixedSizeList(item, _) => {
            push_units(item, path, kv)
        }
        DataType::Struct(children) => {
            for child in children {
                push_units(child, &format!("{path}.{}", child.name()), kv);
            }
        }
        _ => {}
    }
}

/// Opens a segment's footer (schema and metadata) without reading its data.
pub fn open_footer(path: &Path) -> Result<ParquetRecordBatchReaderBuilder<File>, SessionError> {
    let file = File::open(path).map_err(SessionError::io(path, "opening the segment"))?;
    ParquetRecordBatchReaderBuilder::try_new(file)
        .map_err(|source| SessionError::Parquet { path: path.to_path_buf(), source })
}

/// The number of rows a segment's footer records.
pub fn footer_rows(footer: &ParquetRecordBatchReaderBuilder<File>) -> u64 {
    u64::try_from(footer.metadata().file_metadata().num_rows()).unwrap_or(0)
}

/// Opens a segment for reading batches, checking its footer.
pub fn open_segment(path: &Path) -> Result<(SchemaRef, ParquetRecordBatchReader), SessionError> {
    let footer = open_footer(path)?;
    let schema = footer.schema().clone();
    let reader = footer
        .with_batch_size(8192)
        .build()
        .map_err(|source| SessionError::Parquet { path: path.to_path_buf(), source })?;
    Ok((schema, reader))
}
