//! The Parquet tables of a study (polars): the `samples` schema, and atomic Parquet I/O.
//!
//! `samples.parquet` columns, in order (the README lists them with their types):
//! `sample_index` (u64); one f64 column per varied input under its scenario key; the SPEC.md
//! section 5 metrics under their keys (f64, nullable where the metric can be absent; booleans
//! for `reached_pullin` and `left_fit_range`); `status` (string); `steps` (u64),
//! `rejected_steps` (u64, adaptive step control), `newton_iters_max` (u32); `nat_freq_1_hz` .. `nat_freq_3_hz` (flexible natural frequencies,
//! ascending, null where the train has fewer modes); `min_separation_margin_pct` and
//! `separation_violation` (API 617, 10 %). Rows whose inputs did not resolve have null metrics.

use super::Row;
use crate::error::{Error, Result};
use crate::io::AtomicFile;
use crate::metrics::catalog;
use polars_core::prelude::*;
use polars_io::prelude::*;
use std::path::Path;

/// Parquet files are written with zstd.
fn compression() -> ParquetCompression {
    ParquetCompression::Zstd(None)
}

/// Maps a polars error on `path`.
pub fn pq_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Io {
        path: path.display().to_string(),
        cause: std::io::Error::other(e.to_string()),
    }
}

/// The samples table of `rows` with the input columns `inputs`.
pub fn samples_frame(study: &super::Study, inputs: &[String], rows: &[Row]) -> Result<DataFrame> {
    let mut t = Columns::new(rows.len());
    t.push(
        "sample_index",
        rows.iter().map(|r| r.index).collect::<Vec<u64>>(),
    );
    for (j, name) in inputs.iter().enumerate() {
        t.push(name, rows.iter().map(|r| r.values[j]).collect::<Vec<f64>>());
    }
    push_outcomes(&mut t, study, rows);
    t.frame()
}

/// The output columns of `rows` after their inputs (the metrics of `study.columns`, `status`,
/// the solver statistics, the natural frequencies and the separation check), in the order of
/// `samples.parquet` and of `torsim evaluate`'s output.
pub fn outcome_frame(study: &super::Study, rows: &[Row]) -> Result<DataFrame> {
    let mut t = Columns::new(rows.len());
    push_outcomes(&mut t, study, rows);
    t.frame()
}

/// The names of [`outcome_frame`]'s columns.
pub fn outcome_columns(study: &super::Study) -> Vec<String> {
    let mut v: Vec<String> = study.columns.iter().map(|c| c.name.clone()).collect();
    v.extend(
        ["status", "steps", "rejected_steps", "newton_iters_max"]
            .iter()
            .map(|s| s.to_string()),
    );
    v.extend((0..study.n_modes).map(|k| format!("nat_freq_{}_hz", k + 1)));
    v.push("min_separation_margin_pct".into());
    v.push("separation_violation".into());
    v
}

fn push_outcomes(t: &mut Columns, study: &super::Study, rows: &[Row]) {
    for c in &study.columns {
        let value = |r: &Row| r.outcome.as_ref().map(|o| c.value(o));
        if c.flag() {
            let v: Vec<Option<bool>> = rows
                .iter()
                .map(|r| value(r).map(|v| matches!(v, catalog::Value::Flag(true))))
                .collect();
            t.push(&c.name, v);
        } else {
            let v: Vec<Option<f64>> = rows
                .iter()
                .map(|r| match value(r) {
                    Some(catalog::Value::Num(x)) => x,
                    _ => None,
                })
                .collect();
            t.push(&c.name, v);
        }
    }
    t.push(
        "status",
        rows.iter().map(|r| r.status).collect::<Vec<&str>>(),
    );
    t.push(
        "steps",
        rows.iter()
            .map(|r| r.outcome.as_ref().map(|o| o.steps))
            .collect::<Vec<Option<u64>>>(),
    );
    t.push(
        "rejected_steps",
        rows.iter()
            .map(|r| r.outcome.as_ref().map(|o| o.rejected_steps))
            .collect::<Vec<Option<u64>>>(),
    );
    t.push(
        "newton_iters_max",
        rows.iter()
            .map(|r| r.outcome.as_ref().map(|o| o.newton_iters_max))
            .collect::<Vec<Option<u32>>>(),
    );
    for k in 0..study.n_modes {
        t.push(
            format!("nat_freq_{}_hz", k + 1),
            rows.iter()
                .map(|r| r.natural_frequencies_hz[k])
                .collect::<Vec<Option<f64>>>(),
        );
    }
    t.push(
        "min_separation_margin_pct",
        rows.iter()
            .map(|r| r.min_separation_margin_pct)
            .collect::<Vec<Option<f64>>>(),
    );
    t.push(
        "separation_violation",
        rows.iter()
            .map(|r| {
                r.min_separation_margin_pct
                    .map(|m| m < super::SEPARATION_MARGIN_PCT)
            })
            .collect::<Vec<Option<bool>>>(),
    );
}

impl Table {
    /// Reads a given design (`torsim evaluate`'s `--inputs`): a `.parquet` file, any other
    /// extension as CSV, every column kept as it came (the carried-through columns are
    /// written back unchanged).
    ///
    /// CSV: a header row, `,`-separated, cells trimmed, `#` comment lines skipped; each
    /// column's type is inferred from its non-empty cells: all integers → `Int64`, else all
    /// numbers (`NaN` and `inf` included) → `Float64`, else `String`; an empty cell is null.
    pub fn read_design(path: &Path) -> Result<Self> {
        Self::read_design_text(path, &[])
    }

    /// [`Table::read_design`] with the CSV columns named in `text` kept as text whatever they
    /// hold (identifiers: `007` stays `007`, not the integer 7).
    pub fn read_design_text(path: &Path, text: &[&str]) -> Result<Self> {
        if path.extension().is_some_and(|e| e == "parquet") {
            return read_parquet(path, None).map(Self);
        }
        let mut rd = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_path(path)
            .map_err(|e| pq_err(path, e))?;
        let header: Vec<String> = rd
            .headers()
            .map_err(|e| pq_err(path, e))?
            .iter()
            .map(|s| s.to_string())
            .collect();
        unique_columns(&path.display().to_string(), &header)?;
        let mut cells: Vec<Vec<String>> = vec![vec![]; header.len()];
        for rec in rd.records() {
            let rec = rec.map_err(|e| pq_err(path, e))?;
            for (j, c) in cells.iter_mut().enumerate() {
                c.push(rec.get(j).unwrap_or("").to_string());
            }
        }
        let rows = cells.first().map_or(0, Vec::len);
        let mut t = Columns::new(rows);
        for (name, col) in header.iter().zip(&cells) {
            let filled = || col.iter().filter(|c| !c.is_empty());
            let as_text = text.contains(&name.as_str());
            if !as_text && filled().all(|c| c.parse::<i64>().is_ok()) {
                t.push(
                    name,
                    col.iter()
                        .map(|c| c.parse::<i64>().ok())
                        .collect::<Vec<Option<i64>>>(),
                );
            } else if !as_text && filled().all(|c| c.parse::<f64>().is_ok()) {
                t.push(
                    name,
                    col.iter()
                        .map(|c| c.parse::<f64>().ok())
                        .collect::<Vec<Option<f64>>>(),
                );
            } else {
                t.push(
                    name,
                    col.iter()
                        .map(|c| (!c.is_empty()).then_some(c.as_str()))
                        .collect::<Vec<Option<&str>>>(),
                );
            }
        }
        t.frame().map(Self)
    }

    /// Reads an in-memory Parquet buffer (the Python package hands its table over this way).
    pub fn from_parquet_bytes(bytes: &[u8]) -> Result<Self> {
        ParquetReader::new(std::io::Cursor::new(bytes))
            .finish()
            .map(Self)
            .map_err(|e| Error::BadInput(format!("inputs: not a readable table ({e})")))
    }

    /// Column `name` as `f64` when its type is numeric (integers and floats), `None` when it
    /// is not (text, booleans, dates).
    pub fn numeric(&self, name: &str) -> Result<Option<Vec<Option<f64>>>> {
        let c = self
            .0
            .column(name)
            .map_err(|e| Error::Numerical(e.to_string()))?;
        if !c.dtype().is_primitive_numeric() {
            return Ok(None);
        }
        column_f64(&self.0, name).map(Some)
    }

    /// The type of column `name` as polars names it (messages).
    pub fn dtype(&self, name: &str) -> String {
        self.0
            .column(name)
            .map_or_else(|_| "missing".into(), |c| c.dtype().to_string())
    }

    /// Rows `[offset, offset + len)` with `outputs` (same height) appended on the right.
    pub fn with_outputs(&self, offset: usize, outputs: &DataFrame) -> Result<DataFrame> {
        self.0
            .slice(offset as i64, outputs.height())
            .hstack(outputs.columns())
            .map_err(|e| Error::Numerical(e.to_string()))
    }
}

/// `frames` (one schema) as one in-memory Parquet file, a row group per frame.
pub fn parquet_bytes(frames: &[DataFrame]) -> Result<Vec<u8>> {
    let Some(first) = frames.first() else {
        return Err(Error::Numerical("no rows to write".into()));
    };
    let mut buf = Vec::new();
    let err = |e: PolarsError| Error::Numerical(format!("in-memory Parquet: {e}"));
    {
        let mut w = ParquetWriter::new(&mut buf)
            .with_compression(ParquetCompression::Uncompressed)
            .batched(first.schema())
            .map_err(err)?;
        for f in frames {
            w.write_batch(f).map_err(err)?;
        }
        w.finish().map_err(err)?;
    }
    Ok(buf)
}

/// A table of `f64` columns (NaN: null) as an in-memory Parquet file (a trace).
pub fn f64_parquet_bytes(names: &[String], rows: &[Vec<f64>]) -> Result<Vec<u8>> {
    let mut t = Columns::new(rows.len());
    for (j, name) in names.iter().enumerate() {
        t.push(
            name,
            rows.iter()
                .map(|r| r.get(j).copied().filter(|x| !x.is_nan()))
                .collect::<Vec<Option<f64>>>(),
        );
    }
    parquet_bytes(&[t.frame()?])
}

/// The one Parquet writer of torsim: zstd, row groups of `row_group` rows.
fn parquet_writer(f: std::fs::File, row_group: usize) -> ParquetWriter<std::fs::File> {
    ParquetWriter::new(f)
        .with_compression(compression())
        .with_row_group_size(Some(row_group.max(1)))
}

/// Writes `df` to `path` atomically (one row group).
pub fn write_parquet(path: &Path, df: &mut DataFrame) -> Result<()> {
    let out = AtomicFile::new(path)?;
    let f = out.file().try_clone().map_err(|e| pq_err(path, e))?;
    parquet_writer(f, df.height())
        .finish(df)
        .map_err(|e| pq_err(path, e))?;
    out.commit()
}

/// A Parquet file written row group by row group, renamed into place by [`StreamWriter::finish`].
pub struct StreamWriter {
    out: AtomicFile,
    writer: Option<polars_io::parquet::write::BatchedWriter<std::fs::File>>,
}

impl StreamWriter {
    /// Starts `path` (under a temporary name).
    pub fn new(path: &Path) -> Result<Self> {
        Ok(Self {
            out: AtomicFile::new(path)?,
            writer: None,
        })
    }

    /// Appends `df` as one row group (the first frame fixes the schema).
    pub fn write(&mut self, df: &DataFrame) -> Result<()> {
        let path = self.out.path();
        if self.writer.is_none() {
            let f = self.out.file().try_clone().map_err(|e| pq_err(path, e))?;
            let w = parquet_writer(f, df.height())
                .batched(df.schema())
                .map_err(|e| pq_err(path, e))?;
            self.writer = Some(w);
        }
        let w = self.writer.as_mut().expect("writer");
        w.write_batch(df).map_err(|e| pq_err(path, e))
    }

    /// Finishes the file and renames it into place.
    pub fn finish(self) -> Result<()> {
        match self.writer {
            Some(w) => {
                w.finish().map_err(|e| pq_err(self.out.path(), e))?;
                self.out.commit()
            }
            None => Err(pq_err(self.out.path(), "no rows to write")),
        }
    }
}

/// A table under construction, column by column in order, written as Parquet by
/// [`Columns::write`]: every Parquet table of torsim is built here, so polars stays in this
/// module.
pub struct Columns {
    rows: usize,
    cols: Vec<Column>,
}

impl Columns {
    /// An empty table of `rows` rows.
    pub fn new(rows: usize) -> Self {
        Self {
            rows,
            cols: Vec::new(),
        }
    }

    /// Appends column `name` (`Vec` of `u64`, `u32`, `f64`, `bool`, `&str`, or `Option` of
    /// those for nullable columns).
    pub fn push<T, P: ?Sized>(&mut self, name: impl AsRef<str>, values: T) -> &mut Self
    where
        Series: NamedFrom<T, P>,
    {
        self.cols.push(Column::new(name.as_ref().into(), values));
        self
    }

    /// The polars frame (for the study's own streaming writer).
    pub fn frame(self) -> Result<DataFrame> {
        DataFrame::new(self.rows, self.cols).map_err(|e| Error::Numerical(e.to_string()))
    }

    /// Writes the table to `path` atomically (one row group).
    pub fn write(self, path: &Path) -> Result<()> {
        write_parquet(path, &mut self.frame()?)
    }
}

/// A Parquet table read back, with its columns as plain vectors.
pub struct Table(DataFrame);

impl Table {
    /// Reads `path` (only `columns` when given).
    pub fn read(path: &Path, columns: Option<&[&str]>) -> Result<Self> {
        read_parquet(path, columns).map(Self)
    }

    /// Number of rows.
    pub fn height(&self) -> usize {
        self.0.height()
    }

    /// Column names in order.
    pub fn column_names(&self) -> Vec<String> {
        self.0
            .get_column_names()
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    /// Column `name` as `f64` (see [`column_f64`]).
    pub fn f64(&self, name: &str) -> Result<Vec<Option<f64>>> {
        column_f64(&self.0, name)
    }

    /// String column `name` (see [`column_str`]).
    pub fn str(&self, name: &str) -> Result<Vec<String>> {
        column_str(&self.0, name)
    }

    /// Whether each value of string column `name` equals `value` (see [`column_is`]).
    pub fn is(&self, name: &str, value: &str) -> Result<Vec<bool>> {
        column_is(&self.0, name, value)
    }

    /// Column `name` of any type as text (null: empty).
    pub fn to_strings(&self, name: &str) -> Result<Vec<String>> {
        let s = self
            .0
            .column(name)
            .map_err(|e| Error::Numerical(e.to_string()))?
            .as_materialized_series()
            .cast(&DataType::String)
            .map_err(|e| Error::Numerical(e.to_string()))?;
        Ok(s.str()
            .map_err(|e| Error::Numerical(e.to_string()))?
            .iter()
            .map(|v| v.unwrap_or("").to_string())
            .collect())
    }
}

/// Reads `path` (only `columns` when given).
pub fn read_parquet(path: &Path, columns: Option<&[&str]>) -> Result<DataFrame> {
    let f = std::fs::File::open(path).map_err(|e| pq_err(path, e))?;
    ParquetReader::new(f)
        .with_columns(columns.map(|c| c.iter().map(|s| s.to_string()).collect()))
        .finish()
        .map_err(|e| pq_err(path, e))
}

/// Refuses a design whose header names a column twice (`source column NAME` in the message):
/// a repeated scenario key would set the key twice, a repeated carried column is ambiguous.
pub fn unique_columns(source: &str, names: &[String]) -> Result<()> {
    for (i, n) in names.iter().enumerate() {
        if let Some(j) = names[i + 1..].iter().position(|m| m == n) {
            return Err(crate::error::invalid(
                &format!("{source} column {n}"),
                format!("columns {} and {} (counted from 1)", i + 1, i + j + 2),
                "each column name once",
            ));
        }
    }
    Ok(())
}

/// Reads rows `[offset, offset + len)` of `path`.
pub fn read_parquet_slice(path: &Path, offset: usize, len: usize) -> Result<DataFrame> {
    let f = std::fs::File::open(path).map_err(|e| pq_err(path, e))?;
    ParquetReader::new(f)
        .with_slice(Some((offset, len)))
        .finish()
        .map_err(|e| pq_err(path, e))
}

/// Number of rows of `path`.
pub fn parquet_rows(path: &Path) -> Result<usize> {
    let f = std::fs::File::open(path).map_err(|e| pq_err(path, e))?;
    ParquetReader::new(f)
        .num_rows()
        .map_err(|e| pq_err(path, e))
}

/// A column as `f64` values (booleans as 0/1, nulls as None).
pub fn column_f64(df: &DataFrame, name: &str) -> Result<Vec<Option<f64>>> {
    let c = df
        .column(name)
        .map_err(|e| Error::Numerical(e.to_string()))?;
    let s = c.as_materialized_series();
    let out = match s.dtype() {
        DataType::Boolean => s
            .bool()
            .map_err(|e| Error::Numerical(e.to_string()))?
            .iter()
            .map(|v| v.map(|b| b as u8 as f64))
            .collect(),
        DataType::Float64 => s
            .f64()
            .map_err(|e| Error::Numerical(e.to_string()))?
            .iter()
            .collect(),
        _ => s
            .cast(&DataType::Float64)
            .map_err(|e| Error::Numerical(e.to_string()))?
            .f64()
            .map_err(|e| Error::Numerical(e.to_string()))?
            .iter()
            .collect(),
    };
    Ok(out)
}

/// A string column.
pub fn column_str(df: &DataFrame, name: &str) -> Result<Vec<String>> {
    let c = df
        .column(name)
        .map_err(|e| Error::Numerical(e.to_string()))?;
    Ok(c.as_materialized_series()
        .str()
        .map_err(|e| Error::Numerical(e.to_string()))?
        .iter()
        .map(|v| v.unwrap_or("").to_string())
        .collect())
}

/// Whether each value of string column `name` equals `value` (null: false).
pub fn column_is(df: &DataFrame, name: &str, value: &str) -> Result<Vec<bool>> {
    let c = df
        .column(name)
        .map_err(|e| Error::Numerical(e.to_string()))?;
    Ok(c.as_materialized_series()
        .str()
        .map_err(|e| Error::Numerical(e.to_string()))?
        .iter()
        .map(|v| v == Some(value))
        .collect())
}

/// A u64 column.
pub fn column_u64(df: &DataFrame, name: &str) -> Result<Vec<Option<u64>>> {
    let c = df
        .column(name)
        .map_err(|e| Error::Numerical(e.to_string()))?;
    Ok(c.as_materialized_series()
        .u64()
        .map_err(|e| Error::Numerical(e.to_string()))?
        .iter()
        .collect())
}

/// A value of a [`table_rows!`] column: how a column of it is written and read back.
pub trait Cell: Sized + Clone {
    /// Appends the column `name` of `values`.
    fn push_column(t: &mut Columns, name: &str, values: Vec<Self>);
    /// Reads the column `name` of `t`.
    fn read_column(t: &Table, name: &str) -> Result<Vec<Self>>;
}

impl Cell for f64 {
    fn push_column(t: &mut Columns, name: &str, values: Vec<Self>) {
        t.push(name, values);
    }
    fn read_column(t: &Table, name: &str) -> Result<Vec<Self>> {
        Ok(t.f64(name)?
            .into_iter()
            .map(|v| v.unwrap_or(f64::NAN))
            .collect())
    }
}

impl Cell for Option<f64> {
    fn push_column(t: &mut Columns, name: &str, values: Vec<Self>) {
        t.push(name, values);
    }
    fn read_column(t: &Table, name: &str) -> Result<Vec<Self>> {
        t.f64(name)
    }
}

impl Cell for u64 {
    fn push_column(t: &mut Columns, name: &str, values: Vec<Self>) {
        t.push(name, values);
    }
    fn read_column(t: &Table, name: &str) -> Result<Vec<Self>> {
        Ok(t.f64(name)?
            .into_iter()
            .map(|v| v.unwrap_or(0.0) as u64)
            .collect())
    }
}

impl Cell for String {
    fn push_column(t: &mut Columns, name: &str, values: Vec<Self>) {
        t.push(name, values.iter().map(String::as_str).collect::<Vec<_>>());
    }
    fn read_column(t: &Table, name: &str) -> Result<Vec<Self>> {
        t.str(name)
    }
}

/// Declares a row struct of a Parquet table of a study folder, and derives from its one list
/// of fields the table's column names (`COLUMNS`, each field's name or the name after `=>`),
/// its writer (`write_rows`, atomic) and its typed reader (`read_rows`). Every field is a
/// [`Cell`].
#[macro_export]
macro_rules! table_rows {
    (
        $(#[$m:meta])*
        $vis:vis struct $name:ident {
            $( $(#[$fm:meta])* $fvis:vis $f:ident : $ty:ty $(=> $col:literal)? ),* $(,)?
        }
    ) => {
        $(#[$m])*
        $vis struct $name {
            $( $(#[$fm])* $fvis $f: $ty ),*
        }
        impl $name {
            /// The table's column names, in order.
            pub const COLUMNS: &'static [&'static str] =
                &[$( $crate::table_rows!(@col $f $($col)?) ),*];

            /// Writes `rows` to `path` (to a temporary name, then renamed).
            pub fn write_rows(path: &std::path::Path, rows: &[Self]) -> $crate::error::Result<()> {
                use $crate::study::table::Cell;
                let mut t = $crate::study::table::Columns::new(rows.len());
                $( <$ty as Cell>::push_column(
                    &mut t,
                    $crate::table_rows!(@col $f $($col)?),
                    rows.iter().map(|r| r.$f.clone()).collect(),
                ); )*
                t.write(path)
            }

            /// Reads the rows of `path`, in file order (a missing column is an error naming
            /// the file and the column).
            pub fn read_rows(path: &std::path::Path) -> $crate::error::Result<Vec<Self>> {
                use $crate::study::table::Cell;
                let t = $crate::study::table::Table::read(path, None)?;
                let n = t.height();
                $(
                    let mut $f = <$ty as Cell>::read_column(&t, $crate::table_rows!(@col $f $($col)?))
                        .map_err(|e| $crate::study::table::pq_err(path, e))?
                        .into_iter();
                )*
                Ok((0..n)
                    .map(|_| Self { $( $f: $f.next().expect("a column of the table's height") ),* })
                    .collect())
            }
        }
    };
    (@col $f:ident $col:literal) => { $col };
    (@col $f:ident) => { stringify!($f) };
}
