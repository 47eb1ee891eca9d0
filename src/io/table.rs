//! The persistence of column tables ([`crate::table`], re-exported here) as
//! Parquet, CSV and raw bytes.
//!
//! Every writer in this module is atomic: output goes to a temporary file in the
//! destination directory (`.NAME.tmp-<pid>-<seq>`), which is fsynced and then renamed
//! over the destination. On any error the temporary is removed and an existing file at
//! the destination is left untouched.
//!
//! Parquet files are written with Snappy compression, statistics enabled, dictionary
//! encoding disabled for `F64` columns, and non-nullable columns (tables hold no nulls).

pub use crate::table::{ColumnData, ColumnKind, Table, TableError};
use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use arrow::array::{
    Array, ArrayRef, BooleanArray, Float64Array, Int64Array, LargeStringArray, StringArray,
    StringViewArray, UInt64Array,
};
use arrow::datatypes::{DataType, Field, Schema, SchemaRef};
use arrow::record_batch::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::basic::Compression;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::{EnabledStatistics, WriterProperties};
use parquet::schema::types::ColumnPath;

/// Key under which the Arrow writer stores the serialized Arrow schema; it is reserved
/// and hidden from the metadata returned by [`read_parquet`].
const ARROW_SCHEMA_KEY: &str = "ARROW:schema";

/// Maximum number of rows buffered into one Parquet row group.
const ROW_GROUP_ROWS: usize = 128 * 1024;

/// Maximum estimated encoded size of one buffered Parquet row group.
const ROW_GROUP_BYTES: usize = 64 * 1024 * 1024;

/// Rows converted to Arrow at a time when writing.
const CONVERT_ROWS: usize = 16 * 1024;

/// Rows decoded per batch when reading.
const READ_BATCH_ROWS: usize = 8192;

/// The Arrow type a column kind is stored as.
fn arrow_type(kind: ColumnKind) -> DataType {
    match kind {
        ColumnKind::F64 => DataType::Float64,
        ColumnKind::I64 => DataType::Int64,
        ColumnKind::U64 => DataType::UInt64,
        ColumnKind::Bool => DataType::Boolean,
        ColumnKind::Str => DataType::Utf8,
    }
}

/// The column kind of an Arrow type (`None`: unsupported).
fn kind_from_arrow(dt: &DataType) -> Option<ColumnKind> {
    match dt {
        DataType::Float64 => Some(ColumnKind::F64),
        DataType::Int64 => Some(ColumnKind::I64),
        DataType::UInt64 => Some(ColumnKind::U64),
        DataType::Boolean => Some(ColumnKind::Bool),
        DataType::Utf8 | DataType::LargeUtf8 | DataType::Utf8View => Some(ColumnKind::Str),
        _ => None,
    }
}

/// Copies the rows `range` (which must be in bounds) into an Arrow array.
fn to_arrow(col: &ColumnData, range: std::ops::Range<usize>) -> ArrayRef {
    match col {
        ColumnData::F64(v) => Arc::new(Float64Array::from(v[range].to_vec())),
        ColumnData::I64(v) => Arc::new(Int64Array::from(v[range].to_vec())),
        ColumnData::U64(v) => Arc::new(UInt64Array::from(v[range].to_vec())),
        ColumnData::Bool(v) => Arc::new(BooleanArray::from(v[range].to_vec())),
        ColumnData::Str(v) => Arc::new(StringArray::from_iter_values(v[range].iter())),
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> TableError + '_ {
    move |source| TableError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn pq_err<E: std::fmt::Display>(path: &Path) -> impl FnOnce(E) -> TableError + '_ {
    move |e| TableError::Parquet {
        path: path.to_path_buf(),
        detail: e.to_string(),
    }
}

// ---------------------------------------------------------------------------
// Atomic temp-file discipline
// ---------------------------------------------------------------------------

static TEMP_SEQ: AtomicU64 = AtomicU64::new(0);

/// A temporary file next to `dest`, removed on drop unless committed.
#[derive(Debug)]
struct TempPath {
    tmp: PathBuf,
    dest: PathBuf,
    committed: bool,
}

impl TempPath {
    /// Creates `.NAME.tmp-<pid>-<seq>` in the directory of `dest` (exclusively).
    fn create(dest: &Path) -> Result<(TempPath, File), TableError> {
        let name = dest.file_name().ok_or_else(|| TableError::InvalidPath {
            path: dest.to_path_buf(),
            detail: "the path has no file name".into(),
        })?;
        let dir = match dest.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let mut tmp_name = std::ffi::OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(
            ".tmp-{}-{}",
            std::process::id(),
            TEMP_SEQ.fetch_add(1, Ordering::Relaxed)
        ));
        let tmp = dir.join(tmp_name);
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(io_err(dest))?;
        Ok((
            TempPath {
                tmp,
                dest: dest.to_path_buf(),
                committed: false,
            },
            file,
        ))
    }

    /// Fsyncs `file`, closes it and renames the temporary over the destination.
    fn commit(mut self, file: File) -> Result<(), TableError> {
        file.sync_all().map_err(io_err(&self.dest))?;
        drop(file);
        fs::rename(&self.tmp, &self.dest).map_err(io_err(&self.dest))?;
        self.committed = true;
        // Best effort: make the rename itself durable. The new file is in place
        // whatever happens here, so a failure is not reported.
        if let Some(dir) = self.dest.parent() {
            let dir = if dir.as_os_str().is_empty() {
                Path::new(".")
            } else {
                dir
            };
            if let Ok(d) = File::open(dir) {
                let _ = d.sync_all();
            }
        }
        Ok(())
    }
}

impl Drop for TempPath {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

/// Atomically write arbitrary bytes (same temp+rename discipline) — used for JSON,
/// Markdown, SVG.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), TableError> {
    let (tmp, mut file) = TempPath::create(path)?;
    file.write_all(bytes).map_err(io_err(path))?;
    tmp.commit(file)
}

// ---------------------------------------------------------------------------
// Parquet
// ---------------------------------------------------------------------------

fn check_schema(path: &Path, schema: &[(String, ColumnKind)]) -> Result<(), TableError> {
    if schema.is_empty() {
        return Err(TableError::Schema {
            detail: format!(
                "{}: a Parquet table needs at least one column",
                path.display()
            ),
        });
    }
    for (i, (name, _)) in schema.iter().enumerate() {
        if schema[..i].iter().any(|(n, _)| n == name) {
            return Err(TableError::Schema {
                detail: format!("{}: duplicate column name {name:?}", path.display()),
            });
        }
    }
    Ok(())
}

fn arrow_schema(schema: &[(String, ColumnKind)]) -> SchemaRef {
    Arc::new(Schema::new(
        schema
            .iter()
            .map(|(n, k)| Field::new(n.clone(), arrow_type(*k), false))
            .collect::<Vec<_>>(),
    ))
}

fn writer_props(
    path: &Path,
    schema: &[(String, ColumnKind)],
    metadata: &[(String, String)],
) -> Result<WriterProperties, TableError> {
    if let Some((k, _)) = metadata.iter().find(|(k, _)| k == ARROW_SCHEMA_KEY) {
        return Err(TableError::Schema {
            detail: format!("{}: metadata key {k:?} is reserved", path.display()),
        });
    }
    let kv = metadata
        .iter()
        .map(|(k, v)| KeyValue::new(k.clone(), v.clone()))
        .collect::<Vec<_>>();
    let mut b = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .set_statistics_enabled(EnabledStatistics::Page)
        .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
        .set_max_row_group_bytes(Some(ROW_GROUP_BYTES))
        .set_key_value_metadata((!kv.is_empty()).then_some(kv));
    for (name, kind) in schema {
        if *kind == ColumnKind::F64 {
            b = b.set_column_dictionary_enabled(ColumnPath::from(name.as_str()), false);
        }
    }
    Ok(b.build())
}

/// Converts rows `range` of a validated table (range in bounds) to a record batch.
fn to_record_batch(
    path: &Path,
    schema: &SchemaRef,
    table: &Table,
    range: std::ops::Range<usize>,
) -> Result<RecordBatch, TableError> {
    let arrays = table
        .columns
        .iter()
        .map(|(_, c)| to_arrow(c, range.clone()))
        .collect::<Vec<_>>();
    RecordBatch::try_new(schema.clone(), arrays).map_err(pq_err(path))
}

/// Write atomically: to a temporary file in the same directory (`.NAME.tmp-<pid>-<seq>`),
/// fsync, then rename over `path`. On any error the temporary is removed and an
/// existing file at `path` is left untouched. `metadata` goes to the Parquet key-value
/// metadata (e.g. engine version, units); the key `ARROW:schema` is reserved.
///
/// The table must be valid (see [`Table::validate`]) and have at least one column.
pub fn write_parquet(
    path: &Path,
    table: &Table,
    metadata: &[(String, String)],
) -> Result<(), TableError> {
    let mut w = ParquetStreamWriter::create(path, &table.schema(), metadata)?;
    w.write_batch(table)?;
    w.finish()
}

/// Streaming writer so that peak memory does not grow with the row count: rows from
/// `write_batch` are encoded straight away and buffered into a row group of at most
/// 128 Ki rows (or 64 MiB), which is then flushed to disk; `finish` closes and
/// atomically renames; dropping without `finish` removes the temporary file.
pub struct ParquetStreamWriter {
    path: PathBuf,
    schema: Vec<(String, ColumnKind)>,
    arrow_schema: SchemaRef,
    writer: Option<ArrowWriter<File>>,
    // Declared after `writer` so the file is closed before the temporary is removed.
    tmp: Option<TempPath>,
    rows: usize,
    poisoned: bool,
}

impl std::fmt::Debug for ParquetStreamWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ParquetStreamWriter")
            .field("path", &self.path)
            .field("schema", &self.schema)
            .field("rows", &self.rows)
            .field("poisoned", &self.poisoned)
            .finish_non_exhaustive()
    }
}

impl ParquetStreamWriter {
    /// Starts writing a Parquet file with this schema (at least one column, unique
    /// names) and key-value metadata to a temporary next to `path`.
    pub fn create(
        path: &Path,
        schema: &[(String, ColumnKind)],
        metadata: &[(String, String)],
    ) -> Result<Self, TableError> {
        check_schema(path, schema)?;
        let props = writer_props(path, schema, metadata)?;
        let arrow_schema = arrow_schema(schema);
        let (tmp, file) = TempPath::create(path)?;
        let writer =
            ArrowWriter::try_new(file, arrow_schema.clone(), Some(props)).map_err(pq_err(path))?;
        Ok(ParquetStreamWriter {
            path: path.to_path_buf(),
            schema: schema.to_vec(),
            arrow_schema,
            writer: Some(writer),
            tmp: Some(tmp),
            rows: 0,
            poisoned: false,
        })
    }

    fn poisoned_err(&self) -> TableError {
        TableError::Parquet {
            path: self.path.clone(),
            detail: "the writer failed earlier and cannot continue".into(),
        }
    }

    /// Appends the rows of `batch`, whose schema must equal the one given to
    /// [`ParquetStreamWriter::create`]. A schema error leaves the writer usable; an
    /// encoding or I/O error makes every later call fail.
    pub fn write_batch(&mut self, batch: &Table) -> Result<(), TableError> {
        if self.poisoned {
            return Err(self.poisoned_err());
        }
        batch.validate().map_err(|e| TableError::Schema {
            detail: format!("{}: {e}", self.path.display()),
        })?;
        let got = batch.schema();
        if got != self.schema {
            return Err(TableError::Schema {
                detail: format!(
                    "{}: batch schema {got:?} differs from the file schema {:?}",
                    self.path.display(),
                    self.schema
                ),
            });
        }
        if batch.rows() == 0 {
            return Ok(());
        }
        // Convert in slices so that the Arrow copy of a large table stays small.
        let rows = batch.rows();
        let mut start = 0;
        while start < rows {
            let end = rows.min(start + CONVERT_ROWS);
            let rb = match to_record_batch(&self.path, &self.arrow_schema, batch, start..end) {
                Ok(rb) => rb,
                Err(e) => {
                    // Earlier slices may already be in the file.
                    self.poisoned = true;
                    return Err(e);
                }
            };
            let Some(writer) = self.writer.as_mut() else {
                return Err(self.poisoned_err());
            };
            if let Err(e) = writer.write(&rb) {
                self.poisoned = true;
                return Err(pq_err(&self.path)(e));
            }
            start = end;
        }
        self.rows += rows;
        Ok(())
    }

    /// Number of rows accepted so far.
    pub fn rows_written(&self) -> usize {
        self.rows
    }

    /// Writes the footer, fsyncs and renames the file over the destination.
    pub fn finish(mut self) -> Result<(), TableError> {
        if self.poisoned {
            return Err(self.poisoned_err());
        }
        let (Some(writer), Some(tmp)) = (self.writer.take(), self.tmp.take()) else {
            return Err(self.poisoned_err());
        };
        // On error, `tmp` is dropped here, which removes the temporary.
        let file = writer.into_inner().map_err(pq_err(&self.path))?;
        tmp.commit(file)
    }
}

impl Drop for ParquetStreamWriter {
    fn drop(&mut self) {
        // Close the file before removing the temporary.
        drop(self.writer.take());
        drop(self.tmp.take());
    }
}

fn schema_err(path: &Path, detail: impl std::fmt::Display) -> TableError {
    TableError::Schema {
        detail: format!("{}: {detail}", path.display()),
    }
}

fn append_array(
    path: &Path,
    name: &str,
    dst: &mut ColumnData,
    arr: &dyn Array,
) -> Result<(), TableError> {
    if arr.null_count() > 0 {
        return Err(schema_err(
            path,
            format!("column {name:?} contains nulls, which tables cannot hold"),
        ));
    }
    let any = arr.as_any();
    let mismatch = || schema_err(path, format!("column {name:?} changed type mid-file"));
    match dst {
        ColumnData::F64(v) => {
            let a = any.downcast_ref::<Float64Array>().ok_or_else(mismatch)?;
            v.extend_from_slice(a.values());
        }
        ColumnData::I64(v) => {
            let a = any.downcast_ref::<Int64Array>().ok_or_else(mismatch)?;
            v.extend_from_slice(a.values());
        }
        ColumnData::U64(v) => {
            let a = any.downcast_ref::<UInt64Array>().ok_or_else(mismatch)?;
            v.extend_from_slice(a.values());
        }
        ColumnData::Bool(v) => {
            let a = any.downcast_ref::<BooleanArray>().ok_or_else(mismatch)?;
            v.extend(a.values().iter());
        }
        ColumnData::Str(v) => {
            if let Some(a) = any.downcast_ref::<StringArray>() {
                v.extend(a.iter().map(|s| s.unwrap_or_default().to_owned()));
            } else if let Some(a) = any.downcast_ref::<LargeStringArray>() {
                v.extend(a.iter().map(|s| s.unwrap_or_default().to_owned()));
            } else if let Some(a) = any.downcast_ref::<StringViewArray>() {
                v.extend(a.iter().map(|s| s.unwrap_or_default().to_owned()));
            } else {
                return Err(mismatch());
            }
        }
    }
    Ok(())
}

/// Read back a whole file written by this module (or any Parquet file with these
/// primitive types: Float64, Int64, UInt64, Boolean, Utf8/LargeUtf8/Utf8View, without
/// nulls), plus its key-value metadata in file order (the internal `ARROW:schema` entry
/// is left out; a key without value reads as an empty string).
pub fn read_parquet(path: &Path) -> Result<(Table, Vec<(String, String)>), TableError> {
    let file = File::open(path).map_err(io_err(path))?;
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(pq_err(path))?;
    let metadata = builder
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .map(|kvs| {
            kvs.iter()
                .filter(|kv| kv.key != ARROW_SCHEMA_KEY)
                .map(|kv| (kv.key.clone(), kv.value.clone().unwrap_or_default()))
                .collect::<Vec<_>>()
        })
        .unwrap_or_default();
    let mut table = Table::new();
    for field in builder.schema().fields() {
        let kind = kind_from_arrow(field.data_type()).ok_or_else(|| {
            schema_err(
                path,
                format!(
                    "column {:?} has unsupported type {}",
                    field.name(),
                    field.data_type()
                ),
            )
        })?;
        table
            .push(field.name().clone(), kind.empty_data())
            .map_err(|e| schema_err(path, e))?;
    }
    let reader = builder
        .with_batch_size(READ_BATCH_ROWS)
        .build()
        .map_err(pq_err(path))?;
    for batch in reader {
        let batch = batch.map_err(pq_err(path))?;
        if batch.num_columns() != table.columns.len() {
            return Err(schema_err(
                path,
                "batch column count differs from the schema",
            ));
        }
        for ((name, dst), arr) in table.columns.iter_mut().zip(batch.columns()) {
            append_array(path, name, dst, arr.as_ref())?;
        }
    }
    table.validate().map_err(|e| schema_err(path, e))?;
    Ok((table, metadata))
}

// ---------------------------------------------------------------------------
// CSV
// ---------------------------------------------------------------------------

fn csv_field(out: &mut impl Write, s: &str) -> std::io::Result<()> {
    if s.contains([',', '"', '\r', '\n']) {
        out.write_all(b"\"")?;
        out.write_all(s.replace('"', "\"\"").as_bytes())?;
        out.write_all(b"\"")
    } else {
        out.write_all(s.as_bytes())
    }
}

/// Shortest round-tripping text for an f64: plain decimal for moderate magnitudes,
/// scientific notation (`1e300`) otherwise; `NaN`, `inf`, `-inf` for non-finite values.
fn fmt_f64(x: f64) -> String {
    let a = x.abs();
    if x.is_finite() && a != 0.0 && !(1e-5..1e16).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

fn write_csv_body(out: &mut impl Write, table: &Table) -> std::io::Result<()> {
    for (i, (name, _)) in table.columns.iter().enumerate() {
        if i > 0 {
            out.write_all(b",")?;
        }
        csv_field(out, name)?;
    }
    out.write_all(b"\n")?;
    for r in 0..table.rows() {
        for (i, (_, col)) in table.columns.iter().enumerate() {
            if i > 0 {
                out.write_all(b",")?;
            }
            match col {
                ColumnData::F64(v) => out.write_all(fmt_f64(v[r]).as_bytes())?,
                ColumnData::I64(v) => write!(out, "{}", v[r])?,
                ColumnData::U64(v) => write!(out, "{}", v[r])?,
                ColumnData::Bool(v) => out.write_all(if v[r] { b"true" } else { b"false" })?,
                ColumnData::Str(v) => csv_field(out, &v[r])?,
            }
        }
        out.write_all(b"\n")?;
    }
    Ok(())
}

/// CSV writer for the same Table (header row of column names; RFC 4180 quoting of
/// fields containing `,` `"` CR or LF; `\n` line ends; f64 printed with the shortest
/// text that round-trips, non-finite as `NaN`/`inf`/`-inf`; booleans as `true`/`false`),
/// atomic like [`write_parquet`].
pub fn write_csv(path: &Path, table: &Table) -> Result<(), TableError> {
    table.validate().map_err(|e| schema_err(path, e))?;
    let (tmp, file) = TempPath::create(path)?;
    let mut out = BufWriter::new(file);
    write_csv_body(&mut out, table).map_err(io_err(path))?;
    let file = out.into_inner().map_err(|e| io_err(path)(e.into_error()))?;
    tmp.commit(file)
}

// ---------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;
    use std::process::Command;

    /// A fresh, empty directory under the system temp dir, removed on drop.
    struct TestDir(PathBuf);

    impl TestDir {
        fn new(tag: &str) -> Self {
            static N: AtomicU64 = AtomicU64::new(0);
            let p = std::env::temp_dir().join(format!(
                "vbcv-table-test-{}-{}-{tag}",
                std::process::id(),
                N.fetch_add(1, Ordering::Relaxed)
            ));
            let _ = fs::remove_dir_all(&p);
            fs::create_dir_all(&p).expect("create test dir");
            TestDir(p)
        }

        fn path(&self, name: &str) -> PathBuf {
            self.0.join(name)
        }

        fn entries(&self) -> Vec<String> {
            let mut v: Vec<String> = fs::read_dir(&self.0)
                .expect("read test dir")
                .map(|e| {
                    e.expect("dir entry")
                        .file_name()
                        .to_string_lossy()
                        .into_owned()
                })
                .collect();
            v.sort();
            v
        }
    }

    impl Drop for TestDir {
        fn drop(&mut self) {
            let _ = fs::remove_dir_all(&self.0);
        }
    }

    fn sample(rows: usize, offset: usize) -> Table {
        let specials = [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -0.0,
            f64::MIN_POSITIVE,
            f64::MAX,
            5e-324,
            0.1,
        ];
        let f: Vec<f64> = (0..rows)
            .map(|i| {
                let j = i + offset;
                if j.is_multiple_of(3) {
                    specials[j % specials.len()]
                } else {
                    j as f64 * 1.25 - 7.0
                }
            })
            .collect();
        let strs = ["", "plain", "ünïcødé ✓ 𝔘", "comma,quote\"nl\n", "日本語"];
        let mut t = Table::new();
        t.push("f", ColumnData::F64(f)).unwrap();
        t.push(
            "i",
            ColumnData::I64(
                (0..rows)
                    .map(|i| [i64::MIN, i64::MAX, -1, 0][(i + offset) % 4] ^ (i as i64))
                    .collect(),
            ),
        )
        .unwrap();
        t.push(
            "u",
            ColumnData::U64((0..rows).map(|i| u64::MAX - (i + offset) as u64).collect()),
        )
        .unwrap();
        t.push(
            "b",
            ColumnData::Bool((0..rows).map(|i| (i + offset) % 3 == 1).collect()),
        )
        .unwrap();
        t.push(
            "s",
            ColumnData::Str(
                (0..rows)
                    .map(|i| strs[(i + offset) % strs.len()].to_string())
                    .collect(),
            ),
        )
        .unwrap();
        t
    }

    /// Equality that compares f64 by bits (NaN == NaN, -0.0 != 0.0).
    fn assert_same(a: &Table, b: &Table) {
        assert_eq!(a.schema(), b.schema());
        for ((_, x), (_, y)) in a.columns.iter().zip(&b.columns) {
            match (x, y) {
                (ColumnData::F64(x), ColumnData::F64(y)) => {
                    let xb: Vec<u64> = x.iter().map(|v| v.to_bits()).collect();
                    let yb: Vec<u64> = y.iter().map(|v| v.to_bits()).collect();
                    assert_eq!(xb, yb);
                }
                _ => assert_eq!(x, y),
            }
        }
        assert_eq!(a.content_hash(), b.content_hash());
    }

    fn meta() -> Vec<(String, String)> {
        vec![
            ("engine".into(), "vbcv 0.1.0".into()),
            ("units.f".into(), "m/s²".into()),
            ("empty".into(), String::new()),
        ]
    }

    #[test]
    fn round_trip_all_kinds() {
        let d = TestDir::new("rt");
        for rows in [0usize, 1, 7, 1000] {
            let t = sample(rows, 0);
            let p = d.path(&format!("t{rows}.parquet"));
            write_parquet(&p, &t, &meta()).unwrap();
            let (back, m) = read_parquet(&p).unwrap();
            assert_eq!(back.rows(), rows);
            assert_same(&t, &back);
            assert_eq!(m, meta());
        }
        // Only the final files remain: no temporaries.
        assert!(d.entries().iter().all(|e| !e.starts_with('.')));
    }

    #[test]
    fn special_values_survive() {
        let d = TestDir::new("special");
        let mut t = Table::new();
        let f = vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.0, 0.0];
        let nan_payload = f64::from_bits(0x7ff8_0000_0000_0abc);
        let mut f2 = f.clone();
        f2[0] = nan_payload;
        t.push("f", ColumnData::F64(f)).unwrap();
        t.push("g", ColumnData::F64(f2)).unwrap();
        t.push(
            "s",
            ColumnData::Str(vec![
                String::new(),
                "∑ é 😀".into(),
                " ".into(),
                "\0".into(),
                "x".repeat(10_000),
            ]),
        )
        .unwrap();
        let p = d.path("sp.parquet");
        write_parquet(&p, &t, &[]).unwrap();
        let (back, m) = read_parquet(&p).unwrap();
        assert!(m.is_empty());
        assert_same(&t, &back);
        let g = back.f64_column("g").unwrap();
        assert_eq!(g[0].to_bits(), nan_payload.to_bits());
    }

    #[test]
    fn odd_column_names_and_many_row_groups() {
        let d = TestDir::new("names");
        let mut t = Table::new();
        let n = ROW_GROUP_ROWS * 2 + 17;
        t.push("a.b", ColumnData::F64((0..n).map(|i| i as f64).collect()))
            .unwrap();
        t.push("с пробелом", ColumnData::U64((0..n as u64).collect()))
            .unwrap();
        let p = d.path("n.parquet");
        write_parquet(&p, &t, &[]).unwrap();
        let md = ParquetRecordBatchReaderBuilder::try_new(File::open(&p).unwrap())
            .unwrap()
            .metadata()
            .clone();
        assert_eq!(md.num_row_groups(), 3);
        let (back, _) = read_parquet(&p).unwrap();
        assert_same(&t, &back);
    }

    #[test]
    fn file_properties() {
        use parquet::basic::Encoding;
        let d = TestDir::new("props");
        let p = d.path("p.parquet");
        let n = ROW_GROUP_ROWS + 5;
        let mut t = Table::new();
        t.push("f", ColumnData::F64(vec![1.0; n])).unwrap();
        t.push("s", ColumnData::Str(vec!["same".into(); n]))
            .unwrap();
        let mut w = ParquetStreamWriter::create(&p, &t.schema(), &[]).unwrap();
        // Many small batches still give row groups of ROW_GROUP_ROWS rows.
        let chunk: Vec<usize> = (0..1000).collect();
        let small = t.select_rows(&chunk);
        let mut written = 0;
        while written + 1000 <= n {
            w.write_batch(&small).unwrap();
            written += 1000;
        }
        let rest: Vec<usize> = (0..n - written).collect();
        w.write_batch(&t.select_rows(&rest)).unwrap();
        assert_eq!(w.rows_written(), n);
        w.finish().unwrap();

        let file = File::open(&p).unwrap();
        let b = ParquetRecordBatchReaderBuilder::try_new(file).unwrap();
        let md = b.metadata();
        assert_eq!(md.num_row_groups(), 2);
        assert_eq!(md.row_group(0).num_rows() as usize, ROW_GROUP_ROWS);
        for rg in md.row_groups() {
            for c in rg.columns() {
                assert_eq!(c.compression(), Compression::SNAPPY);
                assert!(c.statistics().is_some());
            }
            let f = rg.column(0);
            assert!(f.dictionary_page_offset().is_none());
            assert!(
                !f.encodings()
                    .any(|e| matches!(e, Encoding::RLE_DICTIONARY | Encoding::PLAIN_DICTIONARY))
            );
            // Strings keep the default dictionary encoding.
            assert!(rg.column(1).dictionary_page_offset().is_some());
        }
    }

    #[test]
    fn streaming_equals_one_shot() {
        let d = TestDir::new("stream");
        let parts = [sample(5, 0), sample(0, 5), sample(300, 5), sample(1, 305)];
        let mut whole = Table::new();
        for p in &parts {
            whole.append(p).unwrap();
        }
        assert_eq!(whole.rows(), 306);

        let one = d.path("one.parquet");
        write_parquet(&one, &whole, &meta()).unwrap();

        let st = d.path("stream.parquet");
        let mut w = ParquetStreamWriter::create(&st, &whole.schema(), &meta()).unwrap();
        let mut expect = 0;
        for p in &parts {
            w.write_batch(p).unwrap();
            expect += p.rows();
            assert_eq!(w.rows_written(), expect);
        }
        // Not visible before finish.
        assert!(!st.exists());
        w.finish().unwrap();

        let (a, ma) = read_parquet(&one).unwrap();
        let (b, mb) = read_parquet(&st).unwrap();
        assert_eq!(a.content_hash(), b.content_hash());
        assert_eq!(a.content_hash(), whole.content_hash());
        assert_same(&a, &b);
        assert_eq!(ma, mb);
        assert_eq!(d.entries(), vec!["one.parquet", "stream.parquet"]);
    }

    #[test]
    fn drop_without_finish_leaves_nothing() {
        let d = TestDir::new("drop");
        let p = d.path("x.parquet");
        {
            let t = sample(50, 0);
            let mut w = ParquetStreamWriter::create(&p, &t.schema(), &[]).unwrap();
            w.write_batch(&t).unwrap();
            assert_eq!(d.entries().len(), 1, "temporary exists while writing");
        }
        assert!(!p.exists());
        assert!(d.entries().is_empty(), "left behind: {:?}", d.entries());
    }

    #[test]
    fn stream_schema_error_leaves_existing_file() {
        let d = TestDir::new("schemaerr");
        let p = d.path("x.parquet");
        fs::write(&p, b"previous contents").unwrap();
        let t = sample(10, 0);
        let mut w = ParquetStreamWriter::create(&p, &t.schema(), &[]).unwrap();
        w.write_batch(&t).unwrap();
        let mut bad = Table::new();
        bad.push("f", ColumnData::I64(vec![1])).unwrap();
        let e = w.write_batch(&bad).unwrap_err();
        assert!(matches!(e, TableError::Schema { .. }), "{e}");
        assert!(e.to_string().contains("x.parquet"), "{e}");
        assert_eq!(w.rows_written(), 10);
        drop(w);
        assert_eq!(fs::read(&p).unwrap(), b"previous contents");
        assert_eq!(d.entries(), vec!["x.parquet"]);
    }

    #[test]
    fn failing_writes_name_the_path_and_keep_existing_file() {
        let d = TestDir::new("ioerr");
        let t = sample(3, 0);

        // Parent does not exist.
        let missing = d.path("no/such/dir/x.parquet");
        let e = write_parquet(&missing, &t, &[]).unwrap_err();
        match &e {
            TableError::Io { path, .. } => assert_eq!(path, &missing),
            other => panic!("expected Io, got {other:?}"),
        }
        assert!(e.to_string().contains("no/such/dir/x.parquet"), "{e}");

        // Parent is a regular file (root ignores permission bits, not this).
        let file_parent = d.path("plain");
        fs::write(&file_parent, b"i am a file").unwrap();
        let under = file_parent.join("x.parquet");
        for e in [
            write_parquet(&under, &t, &[]).unwrap_err(),
            write_csv(&under, &t).unwrap_err(),
            write_atomic(&under, b"hi").unwrap_err(),
            ParquetStreamWriter::create(&under, &t.schema(), &[]).unwrap_err(),
        ] {
            match &e {
                TableError::Io { path, .. } => assert_eq!(path, &under),
                other => panic!("expected Io, got {other:?}"),
            }
            assert!(e.to_string().contains("plain/x.parquet"), "{e}");
        }
        assert_eq!(fs::read(&file_parent).unwrap(), b"i am a file");

        // The rename fails (destination is a non-empty directory): temporary removed.
        let dest_dir = d.path("occupied");
        fs::create_dir(&dest_dir).unwrap();
        fs::write(dest_dir.join("keep"), b"k").unwrap();
        let e = write_parquet(&dest_dir, &t, &[]).unwrap_err();
        assert!(matches!(e, TableError::Io { .. }), "{e}");
        assert_eq!(fs::read(dest_dir.join("keep")).unwrap(), b"k");
        assert_eq!(d.entries(), vec!["occupied", "plain"]);

        // Invalid table: existing destination untouched, nothing left behind.
        let existing = d.path("keep.parquet");
        write_parquet(&existing, &t, &meta()).unwrap();
        let before = fs::read(&existing).unwrap();
        let mut bad = t.clone();
        if let ColumnData::F64(v) = &mut bad.columns[0].1 {
            v.push(1.0);
        }
        let e = write_parquet(&existing, &bad, &[]).unwrap_err();
        assert!(matches!(e, TableError::Schema { .. }), "{e}");
        let e = write_csv(&existing, &bad).unwrap_err();
        assert!(matches!(e, TableError::Schema { .. }), "{e}");
        let e = write_parquet(&existing, &t, &[(ARROW_SCHEMA_KEY.into(), "x".into())]).unwrap_err();
        assert!(matches!(e, TableError::Schema { .. }), "{e}");
        let e = write_parquet(&existing, &Table::new(), &[]).unwrap_err();
        assert!(matches!(e, TableError::Schema { .. }), "{e}");
        assert_eq!(fs::read(&existing).unwrap(), before);
        assert_eq!(d.entries(), vec!["keep.parquet", "occupied", "plain"]);

        // A path without a file name.
        let e = write_atomic(Path::new("/"), b"x").unwrap_err();
        assert!(matches!(e, TableError::InvalidPath { .. }), "{e}");
    }

    #[test]
    fn overwrite_replaces_atomically() {
        let d = TestDir::new("over");
        let p = d.path("o.parquet");
        write_parquet(&p, &sample(4, 0), &[]).unwrap();
        let t2 = sample(9, 1);
        write_parquet(&p, &t2, &meta()).unwrap();
        let (back, m) = read_parquet(&p).unwrap();
        assert_same(&t2, &back);
        assert_eq!(m, meta());
        assert_eq!(d.entries(), vec!["o.parquet"]);
    }

    #[test]
    fn read_errors() {
        let d = TestDir::new("readerr");
        let p = d.path("missing.parquet");
        match read_parquet(&p).unwrap_err() {
            TableError::Io { path, .. } => assert_eq!(path, p),
            other => panic!("expected Io, got {other:?}"),
        }
        let junk = d.path("junk.parquet");
        fs::write(&junk, b"this is not parquet at all").unwrap();
        let e = read_parquet(&junk).unwrap_err();
        assert!(matches!(e, TableError::Parquet { .. }), "{e}");
        assert!(e.to_string().contains("junk.parquet"), "{e}");

        // Truncated file.
        let good = d.path("good.parquet");
        write_parquet(&good, &sample(100, 0), &[]).unwrap();
        let bytes = fs::read(&good).unwrap();
        let cut = d.path("cut.parquet");
        fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        assert!(read_parquet(&cut).is_err());
    }

    #[test]
    fn content_hash_sensitivity() {
        let t = sample(20, 0);
        assert_eq!(t.content_hash(), t.clone().content_hash());

        let mut bit = t.clone();
        if let ColumnData::F64(v) = &mut bit.columns[0].1 {
            v[1] = f64::from_bits(v[1].to_bits() ^ 1);
        }
        assert_ne!(t.content_hash(), bit.content_hash());

        let mut idx: Vec<usize> = (0..t.rows()).collect();
        idx.swap(2, 3);
        let swapped = t.select_rows(&idx);
        assert_ne!(t.content_hash(), swapped.content_hash());
        assert_eq!(
            t.content_hash(),
            swapped.select_rows(&idx).content_hash(),
            "swapping back restores the hash"
        );

        // Schema matters: renaming a column or changing kind changes the hash.
        let mut renamed = t.clone();
        renamed.columns[0].0 = "g".into();
        assert_ne!(t.content_hash(), renamed.content_hash());
        let mut a = Table::new();
        a.push("x", ColumnData::I64(vec![1])).unwrap();
        let mut b = Table::new();
        b.push("x", ColumnData::U64(vec![1])).unwrap();
        assert_ne!(a.content_hash(), b.content_hash());
        // String boundaries matter.
        let mut s1 = Table::new();
        s1.push("s", ColumnData::Str(vec!["ab".into(), "c".into()]))
            .unwrap();
        let mut s2 = Table::new();
        s2.push("s", ColumnData::Str(vec!["a".into(), "bc".into()]))
            .unwrap();
        assert_ne!(s1.content_hash(), s2.content_hash());
        // -0.0 and 0.0 differ by bits.
        let mut z1 = Table::new();
        z1.push("z", ColumnData::F64(vec![0.0])).unwrap();
        let mut z2 = Table::new();
        z2.push("z", ColumnData::F64(vec![-0.0])).unwrap();
        assert_ne!(z1.content_hash(), z2.content_hash());
        // Pinned values (computed independently with a Python FNV-1a over the same
        // byte layout): the hash must stay stable across platforms and releases.
        assert_eq!(Table::new().content_hash(), 0xa8c7_f832_281a_39c5);
        assert_eq!(a.content_hash(), 0xc191_a062_314a_14ff);
    }

    #[test]
    fn table_api() {
        let mut t = Table::new();
        assert_eq!(t.rows(), 0);
        t.push("a", ColumnData::F64(vec![1.0, 2.0])).unwrap();
        assert!(matches!(
            t.push("a", ColumnData::I64(vec![1, 2])),
            Err(TableError::Schema { .. })
        ));
        assert!(matches!(
            t.push("b", ColumnData::I64(vec![1])),
            Err(TableError::Schema { .. })
        ));
        t.push("b", ColumnData::Str(vec!["x".into(), "y".into()]))
            .unwrap();
        assert_eq!(t.rows(), 2);
        assert_eq!(t.f64_column("a"), Some(&[1.0, 2.0][..]));
        assert_eq!(t.f64_column("b"), None);
        assert_eq!(t.f64_column("zz"), None);
        assert_eq!(t.column("b").map(ColumnData::kind), Some(ColumnKind::Str));
        assert_eq!(
            t.schema(),
            vec![("a".into(), ColumnKind::F64), ("b".into(), ColumnKind::Str)]
        );

        let mut u = t.clone();
        u.append(&t).unwrap();
        assert_eq!(u.rows(), 4);
        assert_eq!(u.f64_column("a"), Some(&[1.0, 2.0, 1.0, 2.0][..]));
        let mut other = Table::new();
        other.push("a", ColumnData::F64(vec![0.0])).unwrap();
        assert!(matches!(u.append(&other), Err(TableError::Schema { .. })));
        assert_eq!(u.rows(), 4, "failed append changes nothing");
        let mut empty = Table::new();
        empty.append(&t).unwrap();
        assert_eq!(empty, t);

        let s = t.select_rows(&[1, 1, 0]);
        assert_eq!(s.f64_column("a"), Some(&[2.0, 2.0, 1.0][..]));
        assert_eq!(s.select_rows(&[]).rows(), 0);
        assert!(matches!(
            t.try_select_rows(&[2]),
            Err(TableError::Schema { .. })
        ));
    }

    #[test]
    fn csv_output() {
        let d = TestDir::new("csv");
        let mut t = Table::new();
        t.push(
            "x,y",
            ColumnData::F64(vec![0.1, 1.0, 1e300, -2.5e-10, f64::NAN, f64::NEG_INFINITY]),
        )
        .unwrap();
        t.push("i", ColumnData::I64(vec![-1, 0, 1, i64::MIN, i64::MAX, 2]))
            .unwrap();
        t.push("u", ColumnData::U64(vec![u64::MAX, 0, 1, 2, 3, 4]))
            .unwrap();
        t.push(
            "b",
            ColumnData::Bool(vec![true, false, true, false, true, false]),
        )
        .unwrap();
        t.push(
            "s",
            ColumnData::Str(vec![
                "plain".into(),
                "a,b".into(),
                "say \"hi\"".into(),
                "line\nbreak".into(),
                String::new(),
                "ü".into(),
            ]),
        )
        .unwrap();
        let p = d.path("t.csv");
        write_csv(&p, &t).unwrap();
        let text = fs::read_to_string(&p).unwrap();
        let expected = "\"x,y\",i,u,b,s\n\
            0.1,-1,18446744073709551615,true,plain\n\
            1,0,0,false,\"a,b\"\n\
            1e300,1,1,true,\"say \"\"hi\"\"\"\n\
            -2.5e-10,-9223372036854775808,2,false,\"line\nbreak\"\n\
            NaN,9223372036854775807,3,true,\n\
            -inf,2,4,false,ü\n";
        assert_eq!(text, expected);
        // Every finite value round-trips through its text.
        for x in [
            0.1,
            1.0 / 3.0,
            1e300,
            5e-324,
            f64::MAX,
            -1e-5,
            1e16,
            123456.789,
        ] {
            assert_eq!(fmt_f64(x).parse::<f64>().unwrap().to_bits(), x.to_bits());
        }
        assert_eq!(d.entries(), vec!["t.csv"]);
    }

    #[test]
    fn atomic_bytes() {
        let d = TestDir::new("bytes");
        let p = d.path("r.json");
        write_atomic(&p, b"{\"a\":1}").unwrap();
        write_atomic(&p, b"{}").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"{}");
        let rel = Path::new("relative-name-no-parent-test.tmpfile");
        // A bare file name resolves against the current directory.
        write_atomic(rel, b"x").unwrap();
        assert_eq!(fs::read(rel).unwrap(), b"x");
        fs::remove_file(rel).unwrap();
        assert_eq!(d.entries(), vec!["r.json"]);
    }

    #[test]
    fn pyarrow_reads_our_file() {
        // Required, not optional: a missing pyarrow fails the test (the
        // README's test command installs it).
        let ok = Command::new("python3")
            .args(["-c", "import pyarrow"])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false);
        assert!(
            ok,
            "pyarrow is required by this test: python3 -m pip install pyarrow"
        );
        let d = TestDir::new("pyarrow");
        let p = d.path("py.parquet");
        let mut t = Table::new();
        t.push("f", ColumnData::F64(vec![1.5, f64::NAN, f64::INFINITY]))
            .unwrap();
        t.push("i", ColumnData::I64(vec![-3, 0, i64::MAX])).unwrap();
        t.push("u", ColumnData::U64(vec![0, 7, u64::MAX])).unwrap();
        t.push("b", ColumnData::Bool(vec![true, false, true]))
            .unwrap();
        t.push(
            "s",
            ColumnData::Str(vec!["".into(), "ü✓".into(), "x".into()]),
        )
        .unwrap();
        write_parquet(&p, &t, &[("engine".into(), "vbcv".into())]).unwrap();
        let script = r#"
import math, sys
import pyarrow.parquet as pq
t = pq.read_table(sys.argv[1])
assert t.column_names == ["f", "i", "u", "b", "s"], t.column_names
types = [str(t.schema.field(n).type) for n in t.column_names]
assert types == ["double", "int64", "uint64", "bool", "string"], types
d = t.to_pydict()
f = d["f"]
assert f[0] == 1.5 and math.isnan(f[1]) and f[2] == math.inf, f
assert d["i"] == [-3, 0, 2**63 - 1], d["i"]
assert d["u"] == [0, 7, 2**64 - 1], d["u"]
assert d["b"] == [True, False, True], d["b"]
assert d["s"] == ["", "ü✓", "x"], d["s"]
md = pq.read_metadata(sys.argv[1]).metadata
assert md[b"engine"] == b"vbcv", md
print("ok")
"#;
        let out = Command::new("python3")
            .arg("-c")
            .arg(script)
            .arg(&p)
            .output()
            .expect("run python3");
        assert!(
            out.status.success(),
            "pyarrow check failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}
