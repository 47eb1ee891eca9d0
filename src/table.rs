//! In-memory column tables: the plain data that aggregation computes on and
//! the io layer persists (`io::table` writes and reads them as
//! Parquet and CSV). Kept apart from io so that the layers computing tables
//! import no writer (docs/DESIGN.md §9).

use std::path::PathBuf;

use crate::error::VbcvError;
use crate::hash::Fnv1a;

/// Column kinds supported.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColumnKind {
    /// 64-bit IEEE float (`Float64`).
    F64,
    /// Signed 64-bit integer (`Int64`).
    I64,
    /// Unsigned 64-bit integer (`UInt64`).
    U64,
    /// Boolean (`Boolean`).
    Bool,
    /// UTF-8 string (`Utf8`).
    Str,
}

impl ColumnKind {
    /// A one-byte code of the kind, hashed by [`Table::content_hash`].
    pub(crate) fn tag(self) -> u8 {
        match self {
            ColumnKind::F64 => 1,
            ColumnKind::I64 => 2,
            ColumnKind::U64 => 3,
            ColumnKind::Bool => 4,
            ColumnKind::Str => 5,
        }
    }

    /// An empty column of this kind.
    pub(crate) fn empty_data(self) -> ColumnData {
        match self {
            ColumnKind::F64 => ColumnData::F64(Vec::new()),
            ColumnKind::I64 => ColumnData::I64(Vec::new()),
            ColumnKind::U64 => ColumnData::U64(Vec::new()),
            ColumnKind::Bool => ColumnData::Bool(Vec::new()),
            ColumnKind::Str => ColumnData::Str(Vec::new()),
        }
    }
}

/// A column of values. NaN allowed in F64 (stored as NaN, not null).
#[derive(Clone, Debug, PartialEq)]
pub enum ColumnData {
    /// 64-bit floats; NaN and ±inf are kept as values.
    F64(Vec<f64>),
    /// Signed 64-bit integers.
    I64(Vec<i64>),
    /// Unsigned 64-bit integers.
    U64(Vec<u64>),
    /// Booleans.
    Bool(Vec<bool>),
    /// UTF-8 strings (empty strings are values, not nulls).
    Str(Vec<String>),
}

impl ColumnData {
    /// Number of values in the column.
    pub fn len(&self) -> usize {
        match self {
            ColumnData::F64(v) => v.len(),
            ColumnData::I64(v) => v.len(),
            ColumnData::U64(v) => v.len(),
            ColumnData::Bool(v) => v.len(),
            ColumnData::Str(v) => v.len(),
        }
    }

    /// Whether the column holds no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The kind of this column.
    pub fn kind(&self) -> ColumnKind {
        match self {
            ColumnData::F64(_) => ColumnKind::F64,
            ColumnData::I64(_) => ColumnKind::I64,
            ColumnData::U64(_) => ColumnKind::U64,
            ColumnData::Bool(_) => ColumnKind::Bool,
            ColumnData::Str(_) => ColumnKind::Str,
        }
    }

    /// Appends `other` (which must be of the same kind) to `self`.
    pub(crate) fn extend_from(&mut self, other: &ColumnData) -> bool {
        match (self, other) {
            (ColumnData::F64(a), ColumnData::F64(b)) => a.extend_from_slice(b),
            (ColumnData::I64(a), ColumnData::I64(b)) => a.extend_from_slice(b),
            (ColumnData::U64(a), ColumnData::U64(b)) => a.extend_from_slice(b),
            (ColumnData::Bool(a), ColumnData::Bool(b)) => a.extend_from_slice(b),
            (ColumnData::Str(a), ColumnData::Str(b)) => a.extend_from_slice(b),
            _ => return false,
        }
        true
    }

    /// Selects values by index; all indices must be in range.
    pub(crate) fn select(&self, idx: &[usize]) -> ColumnData {
        match self {
            ColumnData::F64(v) => ColumnData::F64(idx.iter().map(|&i| v[i]).collect()),
            ColumnData::I64(v) => ColumnData::I64(idx.iter().map(|&i| v[i]).collect()),
            ColumnData::U64(v) => ColumnData::U64(idx.iter().map(|&i| v[i]).collect()),
            ColumnData::Bool(v) => ColumnData::Bool(idx.iter().map(|&i| v[i]).collect()),
            ColumnData::Str(v) => ColumnData::Str(idx.iter().map(|&i| v[i].clone()).collect()),
        }
    }
}

/// An in-memory column table (all columns the same length).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    /// Named columns, in order. Use [`Table::push`] to keep the invariants (equal
    /// lengths, unique names); writers re-check them with [`Table::validate`].
    pub columns: Vec<(String, ColumnData)>,
}

impl Table {
    /// An empty table with no columns.
    pub fn new() -> Self {
        Table {
            columns: Vec::new(),
        }
    }

    /// Adds a column. Fails with [`TableError::Schema`] if the name is already used or
    /// the length differs from the existing columns.
    pub fn push(&mut self, name: impl Into<String>, data: ColumnData) -> Result<(), TableError> {
        let name = name.into();
        if self.columns.iter().any(|(n, _)| *n == name) {
            return Err(TableError::Schema {
                detail: format!("duplicate column name {name:?}"),
            });
        }
        if let Some((first, col)) = self.columns.first()
            && col.len() != data.len()
        {
            return Err(TableError::Schema {
                detail: format!(
                    "column {name:?} has {} rows but column {first:?} has {}",
                    data.len(),
                    col.len()
                ),
            });
        }
        self.columns.push((name, data));
        Ok(())
    }

    /// Number of rows (length of the first column; 0 without columns).
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, |(_, c)| c.len())
    }

    /// The column with this name.
    pub fn column(&self, name: &str) -> Option<&ColumnData> {
        self.columns.iter().find(|(n, _)| n == name).map(|(_, c)| c)
    }

    /// The values of the `F64` column with this name (`None` if absent or not `F64`).
    pub fn f64_column(&self, name: &str) -> Option<&[f64]> {
        match self.column(name) {
            Some(ColumnData::F64(v)) => Some(v),
            _ => None,
        }
    }

    /// Column names and kinds, in order.
    pub fn schema(&self) -> Vec<(String, ColumnKind)> {
        self.columns
            .iter()
            .map(|(n, c)| (n.clone(), c.kind()))
            .collect()
    }

    /// Checks the invariants: unique column names and equal column lengths.
    pub fn validate(&self) -> Result<(), TableError> {
        let rows = self.rows();
        for (i, (name, col)) in self.columns.iter().enumerate() {
            if self.columns[..i].iter().any(|(n, _)| n == name) {
                return Err(TableError::Schema {
                    detail: format!("duplicate column name {name:?}"),
                });
            }
            if col.len() != rows {
                return Err(TableError::Schema {
                    detail: format!(
                        "column {name:?} has {} rows but the table has {rows}",
                        col.len()
                    ),
                });
            }
        }
        Ok(())
    }

    /// Appends the rows of `other`, which must have the same schema (names, kinds and
    /// order). A table without columns adopts `other` as it is.
    pub fn append(&mut self, other: &Table) -> Result<(), TableError> {
        other.validate()?;
        if self.columns.is_empty() {
            self.columns = other.columns.clone();
            return Ok(());
        }
        self.validate()?;
        if self.schema() != other.schema() {
            return Err(TableError::Schema {
                detail: format!(
                    "cannot append: schema {:?} differs from {:?}",
                    other.schema(),
                    self.schema()
                ),
            });
        }
        for ((_, a), (_, b)) in self.columns.iter_mut().zip(&other.columns) {
            // Kinds were checked above, so this always succeeds.
            let same_kind = a.extend_from(b);
            debug_assert!(same_kind);
        }
        Ok(())
    }

    /// A new table with the rows at `idx`, in that order (repeats allowed).
    ///
    /// # Panics
    /// If an index is `>= self.rows()`, like slice indexing, or if the table is invalid
    /// (see [`Table::validate`]); see
    /// [`Table::try_select_rows`] for a checked version.
    pub fn select_rows(&self, idx: &[usize]) -> Table {
        match self.try_select_rows(idx) {
            Ok(t) => t,
            Err(e) => panic!("{e}"),
        }
    }

    /// Like [`Table::select_rows`], but returns [`TableError::Schema`] for an index out
    /// of range or columns of unequal length instead of panicking.
    pub fn try_select_rows(&self, idx: &[usize]) -> Result<Table, TableError> {
        self.validate()?;
        let rows = self.rows();
        if let Some(&bad) = idx.iter().find(|&&i| i >= rows) {
            return Err(TableError::Schema {
                detail: format!("row index {bad} out of range for a table of {rows} rows"),
            });
        }
        Ok(Table {
            columns: self
                .columns
                .iter()
                .map(|(n, c)| (n.clone(), c.select(idx)))
                .collect(),
        })
    }

    /// Order-sensitive FNV-1a 64 hash of the schema and of the exact bits of every value
    /// (f64 by `to_bits`, integers little-endian, strings length-prefixed). Stable across
    /// platforms and releases.
    pub fn content_hash(&self) -> u64 {
        let mut h = Fnv1a::new();
        h.u64(self.columns.len() as u64);
        for (name, col) in &self.columns {
            h.str(name);
            h.bytes(&[col.kind().tag()]);
            h.u64(col.len() as u64);
            match col {
                ColumnData::F64(v) => v.iter().for_each(|x| h.u64(x.to_bits())),
                ColumnData::I64(v) => v.iter().for_each(|&x| h.u64(x as u64)),
                ColumnData::U64(v) => v.iter().for_each(|&x| h.u64(x)),
                ColumnData::Bool(v) => v.iter().for_each(|&x| h.bytes(&[u8::from(x)])),
                ColumnData::Str(v) => v.iter().for_each(|s| h.str(s)),
            }
        }
        h.finish()
    }
}

/// Errors of tables and of their persistence (`io::table`). Those tied
/// to a file name its path (the destination, for
/// writers).
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// An I/O operation on `path` failed.
    #[error("I/O error on {}: {source}", path.display())]
    Io {
        /// The file the operation was for.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Encoding or decoding Parquet for `path` failed.
    #[error("Parquet error on {}: {detail}", path.display())]
    Parquet {
        /// The file the operation was for.
        path: PathBuf,
        /// What the Parquet/Arrow library reported.
        detail: String,
    },
    /// The table's shape or schema is invalid for the operation (duplicate names, unequal
    /// lengths, mismatched schema, unsupported or nullable column in a file, ...).
    #[error("schema error: {detail}")]
    Schema {
        /// What is wrong, naming the file where one is involved.
        detail: String,
    },
    /// The path cannot be written to (it has no file name).
    #[error("invalid path {}: {detail}", path.display())]
    InvalidPath {
        /// The offending path.
        path: PathBuf,
        /// Why it is invalid.
        detail: String,
    },
}

// The conversions live here, not in `error`, so that the error layer
// imports nothing above it (docs/DESIGN.md §9).
impl VbcvError {
    /// An output-writing error of the table layer, as a typed error
    /// (plain I/O stays [`VbcvError::Io`]).
    pub fn from_write(path: &std::path::Path, e: TableError) -> Self {
        match e {
            TableError::Io { path, source } => VbcvError::Io { path, source },
            other => VbcvError::Write {
                path: path.to_path_buf(),
                detail: other.to_string(),
            },
        }
    }

    /// An input-reading error of the table layer: a missing or unreadable
    /// file is [`VbcvError::Input`], a corrupt one [`VbcvError::BadFile`].
    pub fn from_read(path: &std::path::Path, e: TableError) -> Self {
        match e {
            TableError::Io { source, .. } => VbcvError::Input {
                path: path.to_path_buf(),
                source,
            },
            other => VbcvError::BadFile {
                path: path.to_path_buf(),
                detail: other.to_string(),
            },
        }
    }
}
