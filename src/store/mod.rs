//! Results on disk: Parquet tables (zstd, with key-value metadata), part files written
//! to a temporary name and renamed, compaction in job-id order, and the manifest.

pub mod branches;
pub mod compare;
pub mod curves;
pub mod dir;
pub mod manifest;
pub mod rows;
pub mod schema;
pub mod view;

use arrow_array::builder::{Float64Builder, ListBuilder};
use arrow_array::{ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt32Array, UInt64Array};
use arrow_schema::Schema;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use schema::{Kind, TableSchema};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A storage failure (exit code 1): what and where.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct StoreError {
    /// the file or directory
    pub path: String,
    /// what went wrong
    pub message: String,
}

impl StoreError {
    /// A failure at `path` with the message of `e`.
    pub fn at(path: &Path, e: impl std::fmt::Display) -> Self {
        StoreError { path: path.display().to_string(), message: e.to_string() }
    }
}

/// One column being filled.
#[derive(Debug, Clone)]
enum Col {
    U64(Vec<u64>),
    U32(Vec<Option<u32>>),
    F64(Vec<Option<f64>>),
    Str(Vec<Option<String>>),
    Bool(Vec<bool>),
    ListF64(Vec<Option<Vec<f64>>>),
}

impl Col {
    fn of(kind: Kind) -> Col {
        match kind {
            Kind::U64 => Col::U64(vec![]),
            Kind::U32 => Col::U32(vec![]),
            Kind::F64 => Col::F64(vec![]),
            Kind::Str => Col::Str(vec![]),
            Kind::Bool => Col::Bool(vec![]),
            Kind::ListF64 => Col::ListF64(vec![]),
        }
    }
}

/// A value pushed where the declared schema does not expect it: a bug in the row code,
/// returned as an error (never a silent drop, never a panic on the writer).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("table {table}: {problem}")]
pub struct SchemaError {
    /// the table
    pub table: &'static str,
    /// what did not match
    pub problem: String,
}

/// A table being filled row by row, in the column order its [`TableSchema`] declares.
/// Every value names its column; a name or type out of order is a [`SchemaError`], and
/// a row ends only when every column has its value.
#[derive(Debug, Clone)]
pub struct Columns {
    schema: &'static TableSchema,
    data: Vec<Col>,
    next: usize,
    rows: usize,
}

macro_rules! setter {
    ($(#[$doc:meta])* $fn:ident, $kind:ident, $t:ty, $conv:expr) => {
        $(#[$doc])*
        pub fn $fn(&mut self, name: &str, v: $t) -> Result<(), SchemaError> {
            match self.slot(name, Kind::$kind)? {
                Col::$kind(c) => {
                    c.push($conv(v));
                    Ok(())
                }
                _ => unreachable!("columns are built from their kinds"),
            }
        }
    };
}

impl Columns {
    /// An empty table of `schema`.
    pub fn new(schema: &'static TableSchema) -> Self {
        Columns { schema, data: schema.columns.iter().map(|c| Col::of(c.kind)).collect(), next: 0, rows: 0 }
    }
    /// The schema.
    pub fn schema(&self) -> &'static TableSchema {
        self.schema
    }

    fn slot(&mut self, name: &str, kind: Kind) -> Result<&mut Col, SchemaError> {
        let table = self.schema.name;
        let Some(c) = self.schema.columns.get(self.next) else {
            return Err(SchemaError { table, problem: format!("value for {name} after the last column") });
        };
        if c.name != name || c.kind != kind {
            return Err(SchemaError {
                table,
                problem: format!("{} value for {name} where column {} ({}) comes", kind.as_str(), c.name, c.kind.as_str()),
            });
        }
        self.next += 1;
        Ok(&mut self.data[self.next - 1])
    }

    setter!(/// Appends a u64 value.
        u64, U64, u64, |v| v);
    setter!(/// Appends a u32 value or null.
        u32, U32, Option<u32>, |v| v);
    setter!(/// Appends an f64 value or null.
        f64, F64, Option<f64>, |v| v);
    setter!(/// Appends a string or null.
        str, Str, Option<&str>, |v: Option<&str>| v.map(str::to_string));
    setter!(/// Appends a boolean.
        bool, Bool, bool, |v| v);
    setter!(/// Appends a list of f64 or null.
        list, ListF64, Option<Vec<f64>>, |v| v);

    /// Ends a row: every column must have had its value.
    pub fn end_row(&mut self) -> Result<(), SchemaError> {
        if let Some(c) = self.schema.columns.get(self.next) {
            return Err(SchemaError { table: self.schema.name, problem: format!("row ended before column {}", c.name) });
        }
        self.next = 0;
        self.rows += 1;
        Ok(())
    }

    /// Complete rows held.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The Arrow record batch, fields from the schema.
    pub fn batch(&self) -> Result<RecordBatch, SchemaError> {
        if self.next != 0 {
            return Err(SchemaError { table: self.schema.name, problem: "a row is unfinished".into() });
        }
        let arrays: Vec<ArrayRef> = self
            .data
            .iter()
            .map(|c| -> ArrayRef {
                match c {
                    Col::U64(v) => Arc::new(UInt64Array::from(v.clone())),
                    Col::U32(v) => Arc::new(UInt32Array::from(v.clone())),
                    Col::F64(v) => Arc::new(Float64Array::from(v.clone())),
                    Col::Str(v) => Arc::new(StringArray::from(v.clone())),
                    Col::Bool(v) => Arc::new(BooleanArray::from(v.clone())),
                    Col::ListF64(v) => {
                        let mut b = ListBuilder::new(Float64Builder::new());
                        for item in v {
                            match item {
                                Some(xs) => {
                                    b.values().append_slice(xs);
                                    b.append(true);
                                }
                                None => b.append(false),
                            }
                        }
                        Arc::new(b.finish())
                    }
                }
            })
            .collect();
        RecordBatch::try_new(Arc::new(Schema::new(self.schema.fields())), arrays)
            .map_err(|e| SchemaError { table: self.schema.name, problem: e.to_string() })
    }
}

/// Writes `batch` to `path` atomically (temporary name, fsync, rename), zstd, with the
/// given key-value metadata.
pub fn write_parquet(path: &Path, batch: &RecordBatch, meta: &[(String, String)]) -> Result<(), StoreError> {
    let tmp = tmp_name(path);
    let result = (|| -> Result<(), StoreError> {
        let batch = with_meta(batch, meta).map_err(|e| StoreError::at(&tmp, e))?;
        let f = File::create(&tmp).map_err(|e| StoreError::at(&tmp, e))?;
        let mut w = ArrowWriter::try_new(f, batch.schema(), Some(writer_props(meta))).map_err(|e| StoreError::at(&tmp, e))?;
        w.write(&batch).map_err(|e| StoreError::at(&tmp, e))?;
        let f = w.into_inner().map_err(|e| StoreError::at(&tmp, e))?;
        f.sync_all().map_err(|e| StoreError::at(&tmp, e))?;
        std::fs::rename(&tmp, path).map_err(|e| StoreError::at(path, e))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Rows per row group of the tables the engine writes: small enough that a merge of
/// many shards, which holds one row group of each open file, stays in bounded memory.
pub const ROW_GROUP_ROWS: usize = 16_384;

/// The batch with `meta` as its Arrow schema metadata too: readers that take metadata
/// from the embedded Arrow schema (pyarrow does) see the same keys as the Parquet footer.
fn with_meta(batch: &RecordBatch, meta: &[(String, String)]) -> Result<RecordBatch, arrow_schema::ArrowError> {
    let map: std::collections::HashMap<String, String> = meta.iter().cloned().collect();
    let schema = Arc::new(batch.schema().as_ref().clone().with_metadata(map));
    batch.clone().with_schema(schema)
}

fn writer_props(meta: &[(String, String)]) -> WriterProperties {
    WriterProperties::builder()
        .set_compression(Compression::ZSTD(ZstdLevel::try_new(3).expect("valid level")))
        .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
        .set_key_value_metadata(Some(meta.iter().map(|(k, v)| KeyValue::new(k.clone(), v.clone())).collect()))
        .build()
}

/// A table written batch by batch to a temporary name and renamed on `finish`, so a
/// table of any size streams through bounded memory and is never seen half-written.
pub struct TableWriter {
    path: PathBuf,
    tmp: PathBuf,
    meta: Vec<(String, String)>,
    writer: Option<ArrowWriter<File>>,
}

impl TableWriter {
    /// A writer of `path` with key-value metadata `meta`; nothing is created before the first batch.
    pub fn new(path: &Path, meta: &[(String, String)]) -> Self {
        TableWriter { path: path.to_path_buf(), tmp: tmp_name(path), meta: meta.to_vec(), writer: None }
    }

    /// Appends a batch (the file is created with the first non-empty one).
    pub fn append(&mut self, batch: &RecordBatch) -> Result<(), StoreError> {
        if batch.num_rows() == 0 {
            return Ok(());
        }
        let batch = with_meta(batch, &self.meta).map_err(|e| StoreError::at(&self.tmp, e))?;
        if self.writer.is_none() {
            let f = File::create(&self.tmp).map_err(|e| StoreError::at(&self.tmp, e))?;
            let w = ArrowWriter::try_new(f, batch.schema(), Some(writer_props(&self.meta)))
                .map_err(|e| StoreError::at(&self.tmp, e))?;
            self.writer = Some(w);
        }
        self.writer.as_mut().expect("opened").write(&batch).map_err(|e| StoreError::at(&self.tmp, e))
    }

    /// Closes, fsyncs and renames; a table that received no rows writes no file.
    pub fn finish(mut self) -> Result<bool, StoreError> {
        let Some(w) = self.writer.take() else { return Ok(false) };
        let r = (|| {
            let f = w.into_inner().map_err(|e| StoreError::at(&self.tmp, e))?;
            f.sync_all().map_err(|e| StoreError::at(&self.tmp, e))?;
            std::fs::rename(&self.tmp, &self.path).map_err(|e| StoreError::at(&self.path, e))
        })();
        if r.is_err() {
            let _ = std::fs::remove_file(&self.tmp);
        }
        r.map(|_| true)
    }
}

impl Drop for TableWriter {
    fn drop(&mut self) {
        if self.writer.is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Reads a Parquet file batch by batch.
pub fn read_batches(path: &Path, batch_size: usize) -> Result<impl Iterator<Item = Result<RecordBatch, StoreError>>, StoreError> {
    let f = File::open(path).map_err(|e| StoreError::at(path, e))?;
    let r = ParquetRecordBatchReaderBuilder::try_new(f)
        .map_err(|e| StoreError::at(path, e))?
        .with_batch_size(batch_size)
        .build()
        .map_err(|e| StoreError::at(path, e))?;
    let p = path.to_path_buf();
    Ok(r.map(move |b| b.map_err(|e| StoreError::at(&p, e))))
}

/// Writes a text file atomically.
pub fn write_text(path: &Path, text: &str) -> Result<(), StoreError> {
    let tmp = tmp_name(path);
    let r = (|| {
        std::fs::write(&tmp, text)?;
        File::open(&tmp)?.sync_all()?;
        std::fs::rename(&tmp, path)
    })()
    .map_err(|e| StoreError::at(path, e));
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}

fn tmp_name(path: &Path) -> PathBuf {
    let mut n = path.file_name().unwrap_or_default().to_os_string();
    n.push(format!(".tmp-{}", std::process::id()));
    path.with_file_name(n)
}

/// Reads a whole Parquet file: its batches concatenated, and its key-value metadata.
pub fn read_parquet(path: &Path) -> Result<(RecordBatch, Vec<(String, String)>), StoreError> {
    let f = File::open(path).map_err(|e| StoreError::at(path, e))?;
    let b = ParquetRecordBatchReaderBuilder::try_new(f).map_err(|e| StoreError::at(path, e))?;
    let meta = b
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .map(|kv| kv.iter().map(|k| (k.key.clone(), k.value.clone().unwrap_or_default())).collect())
        .unwrap_or_default();
    let schema = b.schema().clone();
    let batches: Vec<RecordBatch> =
        b.build().map_err(|e| StoreError::at(path, e))?.collect::<Result<_, _>>().map_err(|e| StoreError::at(path, e))?;
    let batch = arrow_select::concat::concat_batches(&schema, &batches).map_err(|e| StoreError::at(path, e))?;
    Ok((batch, meta))
}

/// The key-value metadata of a Parquet file, without reading its rows.
pub fn read_meta(path: &Path) -> Result<Vec<(String, String)>, StoreError> {
    let f = File::open(path).map_err(|e| StoreError::at(path, e))?;
    let b = ParquetRecordBatchReaderBuilder::try_new(f).map_err(|e| StoreError::at(path, e))?;
    Ok(b.metadata()
        .file_metadata()
        .key_value_metadata()
        .map(|kv| {
            kv.iter().filter(|k| k.key != "ARROW:schema").map(|k| (k.key.clone(), k.value.clone().unwrap_or_default())).collect()
        })
        .unwrap_or_default())
}

/// The `job_id` column of a batch.
pub fn job_ids(batch: &RecordBatch) -> Result<&UInt64Array, String> {
    batch
        .column_by_name("job_id")
        .and_then(|c| c.as_any().downcast_ref::<UInt64Array>())
        .ok_or_else(|| "table has no u64 job_id column".to_string())
}
