//! Given-design evaluation (`torsim evaluate`, `torsim.evaluate` in Python): one start-up per
//! row of a table that someone else designed (a SALib Saltelli matrix, an OpenTURNS level, a
//! DOE from a spreadsheet), the outputs of a study's `samples.parquet` per row, in input
//! order.
//!
//! Columns. A column whose name contains a `.` is a scenario key, set to the row's value: the
//! keys a `[[study.vary]]` entry takes (existing, continuous numeric keys of the scenario,
//! general-train keys by entry name such as `train.element.hs_shaft.stiffness_nm_per_rad`; an
//! optional key must first be given a nominal value in the scenario; `study.*` and `limits.*`
//! are refused). Any other column (an id, a weight, a SALib group) is carried through to the
//! output unchanged. The output is the input's columns in their order, then the columns of
//! [`super::table::outcome_columns`] (every metric column, `status`, the solver statistics,
//! the natural frequencies and the API 617 check) exactly as `samples.parquet` has them.
//!
//! Decisions where the issue is silent:
//! - The rings are frozen at the nominal scenario's design before the rows are applied, as a
//!   study freezes them ([`Study::new`]): the design varies the machine around a ring built
//!   to the drawing, so the study's own sample values give the study's rows bit for bit. A
//!   row that sets a ring key (`absorber.motor.stiffness_scale`, `absorber.inertia_kgm2`)
//!   detunes or replaces that frozen ring.
//! - Every row is checked before anything is integrated, so a bad row fails in seconds, not
//!   after the batch: a missing, non-finite or non-numeric key value, or a row whose scenario
//!   does not resolve, is an error naming the row and the column (the first column that fails
//!   alone; all key columns where only their combination fails). With `keep_invalid` such a
//!   row is kept instead, as a study keeps it: `status = "invalid_input"`, null metrics.
//! - A row whose start-up fails (Newton, non-finite state) always keeps its row, with its
//!   status and null-free solver statistics, as in a study.
//! - A carried column may not take the name of an output column (it would be ambiguous):
//!   rename it.

use super::table::{outcome_columns, outcome_frame, Table};
use super::{integrate, prepare_scenario, Prepared, Study};
use crate::backend::{Backend, Progress};
use crate::error::{invalid, Error, Result};
use crate::scenario::Scenario;
use polars_core::prelude::DataFrame;
use rayon::prelude::*;
use std::time::Instant;

/// How rows are named in messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RowLabels {
    /// `row N`, N counted from 1 after the header (files: a spreadsheet's row numbers less
    /// the header); CSV adds the line.
    FromOne {
        /// The file is CSV (its line `N + 1` is named too).
        csv: bool,
    },
    /// `row N`, N the 0-based position (Python tables).
    FromZero,
}

impl RowLabels {
    fn label(self, source: &str, r: usize) -> String {
        match self {
            RowLabels::FromOne { csv: true } => format!("{source} row {} (line {})", r + 1, r + 2),
            RowLabels::FromOne { csv: false } => format!("{source} row {}", r + 1),
            RowLabels::FromZero => format!("{source} row {r}"),
        }
    }
}

/// A validated given design on a scenario.
pub struct Evaluation {
    /// The scenario's study-less form (frozen rings, output columns).
    pub study: Study,
    /// Where the design came from (messages).
    pub source: String,
    design: Table,
    /// The scenario-key columns, in design order.
    pub keys: Vec<String>,
    /// The key values, row-major (`keys.len()` per row).
    values: Vec<f64>,
    /// Rows whose inputs do not resolve (kept with `invalid_input`).
    invalid: Vec<bool>,
}

/// What an evaluation did.
#[derive(Clone, Debug, serde::Serialize)]
pub struct EvalReport {
    /// Rows evaluated.
    pub rows: u64,
    /// Rows with `status = "ok"`.
    pub ok: u64,
    /// Rows whose start-up failed (`newton_not_converged`, `non_finite`).
    pub failed: u64,
    /// Rows kept with `invalid_input`.
    pub invalid: u64,
    /// The scenario-key columns.
    pub keys: Vec<String>,
    /// The carried-through columns.
    pub carried: Vec<String>,
    /// Backend name and what ran it.
    pub backend: String,
    /// Adapter or CPU description.
    pub adapter: String,
    /// Integration precision.
    pub precision: String,
    /// Accepted steps integrated.
    pub steps: u64,
    /// Seconds checking the rows.
    pub check_s: f64,
    /// Seconds integrating.
    pub integrate_s: f64,
    /// Seconds of the whole evaluation (writing included, for a file).
    pub wall_s: f64,
}

impl Evaluation {
    /// Checks `design` (read from `source`) against `scenario`: the key columns, their
    /// values, and that every row's scenario resolves (in parallel); `keep_invalid` keeps rows
    /// that do not resolve instead of refusing them.
    pub fn new(
        scenario: &Scenario,
        design: Table,
        source: &str,
        labels: RowLabels,
        keep_invalid: bool,
    ) -> Result<Self> {
        let study = Study::nominal(scenario)?;
        let n = design.height();
        if n == 0 {
            return Err(invalid(source, "no rows", "at least one row"));
        }
        let names = design.column_names();
        let outputs = outcome_columns(&study);
        let mut keys = vec![];
        let mut columns = vec![];
        for name in &names {
            let field = format!("{source} column {name}");
            if !name.contains('.') {
                if outputs.contains(name) {
                    return Err(invalid(
                        &field,
                        format!("\"{name}\""),
                        "a carried-through column name that is not an output column (rename it)",
                    ));
                }
                continue;
            }
            match study.nominal_value(&field, name) {
                Ok(_) => {}
                // `numeric_nominal` names `FIELD.key`: here the field is the column.
                Err(Error::Invalid { value, allowed, .. }) => {
                    return Err(invalid(&field, value, &allowed))
                }
                Err(e) => return Err(e),
            }
            let Some(col) = design.numeric(name)? else {
                return Err(invalid(
                    &field,
                    format!("a {} column", design.dtype(name)),
                    "a numeric column (integers or floats)",
                ));
            };
            keys.push(name.clone());
            columns.push(col);
        }
        if keys.is_empty() {
            return Err(invalid(
                &format!("{source} header"),
                format!("{names:?}"),
                "at least one column named by a dotted scenario key, e.g. coupling.rubber_stiffness_scale",
            ));
        }
        let mut values = Vec::with_capacity(n * keys.len());
        for r in 0..n {
            for (k, col) in keys.iter().zip(&columns) {
                match col[r] {
                    Some(x) if x.is_finite() => values.push(x),
                    other => {
                        return Err(invalid(
                            &format!("{} column {k}", labels.label(source, r)),
                            other.map_or("null (empty)".to_string(), |x| x.to_string()),
                            "a finite number",
                        ))
                    }
                }
            }
        }
        let width = keys.len();
        let check: Vec<Option<Error>> = (0..n)
            .into_par_iter()
            .map(|r| {
                study
                    .scenario_with(&keys, &values[r * width..(r + 1) * width])
                    .and_then(|s| s.resolve())
                    .err()
            })
            .collect();
        let mut invalid_rows = vec![false; n];
        for (r, e) in check.into_iter().enumerate() {
            let Some(e) = e else { continue };
            if keep_invalid {
                invalid_rows[r] = true;
                continue;
            }
            return Err(row_error(
                &study,
                &keys,
                &values[r * width..(r + 1) * width],
                &labels.label(source, r),
                e,
            ));
        }
        Ok(Self {
            study,
            source: source.to_string(),
            design,
            keys,
            values,
            invalid: invalid_rows,
        })
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.design.height()
    }

    /// The carried-through columns.
    pub fn carried(&self) -> Vec<String> {
        self.design
            .column_names()
            .into_iter()
            .filter(|c| !c.contains('.'))
            .collect()
    }

    /// Integrates every row on `backend` in chunks of `chunk` rows, handing each chunk's
    /// output table (the design's rows with the outputs appended) to `sink` in input order;
    /// `progress` shows the bar of a study.
    pub fn run(
        &self,
        backend: &dyn Backend,
        chunk: usize,
        progress: bool,
        sink: &mut dyn FnMut(DataFrame) -> Result<()>,
    ) -> Result<EvalReport> {
        if chunk == 0 || chunk > 10_000_000 {
            return Err(invalid("--chunk", chunk, "1 to 1e7 rows"));
        }
        let t0 = Instant::now();
        backend.lane_stats();
        let n = self.rows();
        let width = self.keys.len();
        let mut bar = progress.then(|| Progress::new(n, "evaluate"));
        let (mut ok, mut failed, mut invalid_n, mut steps) = (0u64, 0u64, 0u64, 0u64);
        let mut integrate_s = 0.0;
        let mut first = 0;
        while first < n {
            let end = (first + chunk).min(n);
            let prepared: Vec<Prepared> = (first..end)
                .into_par_iter()
                .map(|r| {
                    let v = &self.values[r * width..(r + 1) * width];
                    let scenario = if self.invalid[r] {
                        Err(Error::BadInput("invalid input".into()))
                    } else {
                        self.study.scenario_with(&self.keys, v)
                    };
                    prepare_scenario(self.study.n_modes, r as u64, v.to_vec(), scenario)
                })
                .collect();
            let ti = Instant::now();
            let base = first;
            let rows = integrate(prepared, backend, &mut |k| {
                if let Some(b) = bar.as_mut() {
                    b.set(base + k);
                }
            })?;
            integrate_s += ti.elapsed().as_secs_f64();
            for r in &rows {
                match r.status {
                    "ok" => ok += 1,
                    "invalid_input" => invalid_n += 1,
                    _ => failed += 1,
                }
                steps += r.outcome.as_ref().map_or(0, |o| o.steps);
            }
            let out = outcome_frame(&self.study, &rows)?;
            sink(self.design.with_outputs(first, &out)?)?;
            first = end;
            if let Some(b) = bar.as_mut() {
                b.set(first);
            }
        }
        if let Some(b) = bar {
            b.finish();
        }
        Ok(EvalReport {
            rows: n as u64,
            ok,
            failed,
            invalid: invalid_n,
            keys: self.keys.clone(),
            carried: self.carried(),
            backend: backend.name().into(),
            adapter: backend.describe(),
            precision: backend.precision().into(),
            steps,
            check_s: 0.0,
            integrate_s,
            wall_s: t0.elapsed().as_secs_f64(),
        })
    }
}

/// The error of a row whose scenario does not resolve, naming the column at fault: the first
/// key column that fails alone (the others at their nominal values), else all of them.
fn row_error(study: &Study, keys: &[String], values: &[f64], row: &str, e: Error) -> Error {
    let (message, allowed) = parts(&e);
    for (k, &x) in keys.iter().zip(values) {
        let alone = study
            .scenario_with(std::slice::from_ref(k), &[x])
            .and_then(|s| s.resolve());
        if let Err(e) = alone {
            let (m, a) = parts(&e);
            return invalid(&format!("{row} column {k}"), x, &format!("{a} ({m})"));
        }
    }
    invalid(
        &format!("{row} columns {}", keys.join(", ")),
        format!("{values:?}"),
        &format!("{allowed} together ({message})"),
    )
}

/// A resolve error as (what was refused, what is allowed).
fn parts(e: &Error) -> (String, String) {
    match e {
        Error::Invalid {
            key,
            value,
            allowed,
        } => (format!("{key} = {value}"), allowed.clone()),
        other => (other.to_string(), "values the scenario accepts".into()),
    }
}

/// `torsim evaluate`: reads `inputs` (`.csv` or `.parquet`) and checks every row; only then
/// opens the backend (`backend()`: a bad design fails before any device starts), runs every
/// row on it, and writes `out` (Parquet, a row group per chunk) under a temporary name renamed into place
/// when every row is done, so an error leaves nothing behind and an old `out` intact.
pub fn evaluate_file<'b>(
    scenario: &Scenario,
    inputs: &std::path::Path,
    out: &std::path::Path,
    backend: impl FnOnce() -> Result<Box<dyn Backend + 'b>>,
    chunk: usize,
    keep_invalid: bool,
    progress: bool,
) -> Result<EvalReport> {
    let t0 = Instant::now();
    let csv = inputs.extension().is_none_or(|e| e != "parquet");
    let design = Table::read_design(inputs)?;
    let source = inputs.display().to_string();
    let ev = Evaluation::new(
        scenario,
        design,
        &source,
        RowLabels::FromOne { csv },
        keep_invalid,
    )?;
    let check_s = t0.elapsed().as_secs_f64();
    let backend = backend()?;
    let mut w = super::table::StreamWriter::new(out)?;
    let mut report = ev.run(backend.as_ref(), chunk, progress, &mut |df| w.write(&df))?;
    w.finish()?;
    report.check_s = check_s;
    report.wall_s = t0.elapsed().as_secs_f64();
    Ok(report)
}

/// [`evaluate_file`] in memory: the design as a Parquet buffer (rows named from 0), the
/// output as one (the Python package's boundary: exact for every value, any column type).
pub fn evaluate_bytes<'b>(
    scenario: &Scenario,
    inputs: &[u8],
    backend: impl FnOnce() -> Result<Box<dyn Backend + 'b>>,
    chunk: usize,
    keep_invalid: bool,
    progress: bool,
) -> Result<(Vec<u8>, EvalReport)> {
    let t0 = Instant::now();
    let design = Table::from_parquet_bytes(inputs)?;
    let ev = Evaluation::new(
        scenario,
        design,
        "inputs",
        RowLabels::FromZero,
        keep_invalid,
    )?;
    let check_s = t0.elapsed().as_secs_f64();
    let backend = backend()?;
    let mut frames = vec![];
    let mut report = ev.run(backend.as_ref(), chunk, progress, &mut |df| {
        frames.push(df);
        Ok(())
    })?;
    let bytes = super::table::parquet_bytes(&frames)?;
    report.check_s = check_s;
    report.wall_s = t0.elapsed().as_secs_f64();
    Ok((bytes, report))
}
