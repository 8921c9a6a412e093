//! One schema of the folders torsim writes: every file name, and the typed readers of the
//! files that more than one module reads. A study folder (`torsim study`, `evaluate` with
//! `--out`, `merge`) holds [`MANIFEST`], [`SAMPLES`], [`SUMMARY`] and [`EXCEEDANCE`]; the
//! other analyses write their own folders ([`SENSITIVITY`], [`FLEET`], [`RELIABILITY`],
//! [`MISTUNING`], [`TUNE`]). The report, the assessment page, the
//! gates, the fleet, the merge and the Python package read them through this module, so a
//! file name or a column is spelled once.
//!
//! The row types of the tables are declared with [`crate::table_rows!`], which derives their
//! column names, writer and typed reader from one field list: [`Exceedance`] here,
//! `risk::fleet::UnitRisk` for the fleet.

use super::manifest::Manifest;
use super::table::Table;
use crate::error::Result;
use std::path::{Path, PathBuf};

/// The run's provenance: scenario, sampler, seed, files and their SHA-256.
pub const MANIFEST: &str = "manifest.json";
/// One row per start-up: its inputs and every metric.
pub const SAMPLES: &str = "samples.parquet";
/// One row per metric: count, mean, quantiles with their intervals.
pub const SUMMARY: &str = "summary.parquet";
/// One row per limit: exceedance probability per start with its interval ([`Exceedance`]).
pub const EXCEEDANCE: &str = "exceedance.parquet";
/// The files of a study folder whose SHA-256 the manifest records, in order.
pub const HASHED_FILES: [&str; 3] = [SAMPLES, SUMMARY, EXCEEDANCE];
/// The files of a finished study folder.
pub const STUDY_FILES: [&str; 4] = [MANIFEST, SAMPLES, SUMMARY, EXCEEDANCE];
/// Sensitivity indices, one row per input and metric.
pub const SENSITIVITY: &str = "sensitivity.parquet";
/// The sensitivity run's settings.
pub const SENSITIVITY_JSON: &str = "sensitivity.json";
/// The mistuning map's cells (`torsim mistuning`).
pub const MISTUNING: &str = "mistuning.parquet";
/// The mistuning map without its cells.
pub const MISTUNING_JSON: &str = "mistuning.json";
/// The mistuning heat map.
pub const MISTUNING_PNG: &str = "mistuning.png";
/// One row per fleet unit, ranked (`risk::fleet::UnitRisk`).
pub const FLEET: &str = "fleet.parquet";
/// The reliability estimate.
pub const RELIABILITY: &str = "reliability.json";
/// A reliability run's checkpoint (`--resume`).
pub const CHECKPOINT: &str = "checkpoint.json";
/// The robust tuning's result.
pub const TUNE: &str = "tune.json";
/// The robust tuning's evaluations.
pub const EVALUATIONS: &str = "evaluations.parquet";
/// A chunked study's plan (in its chunk folder).
pub const PLAN: &str = "plan.json";

crate::table_rows! {
    /// One exceedance row of [`EXCEEDANCE`].
    #[derive(Clone, Debug, serde::Serialize)]
    pub struct Exceedance {
        /// The `[limits]` key.
        pub limit: String => "limit_name",
        /// The compared column.
        pub metric: String,
        /// The limit value.
        pub limit_value: f64,
        /// Its unit.
        pub unit: String,
        /// Samples beyond the limit.
        pub exceedances: u64,
        /// Samples compared.
        pub count: u64,
        /// Rows excluded (status not ok, or the metric absent).
        pub excluded: u64,
        /// `exceedances / count`.
        pub probability: f64,
        /// Clopper-Pearson 95 % lower bound.
        pub probability_lo: f64,
        /// Clopper-Pearson 95 % upper bound.
        pub probability_hi: f64,
    }
}

/// A folder written by torsim.
#[derive(Clone, Debug)]
pub struct Folder(pub PathBuf);

impl Folder {
    /// The folder `dir`.
    pub fn new(dir: &Path) -> Self {
        Self(dir.to_path_buf())
    }

    /// The path of file `name` in it.
    pub fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    /// Whether file `name` exists in it.
    pub fn has(&self, name: &str) -> bool {
        self.path(name).exists()
    }

    /// Its [`MANIFEST`].
    pub fn manifest(&self) -> Result<Manifest> {
        Manifest::read(&self.path(MANIFEST))
    }

    /// Its [`SAMPLES`] (only `columns` when given).
    pub fn samples(&self, columns: Option<&[&str]>) -> Result<Table> {
        Table::read(&self.path(SAMPLES), columns)
    }

    /// Its [`SUMMARY`].
    pub fn summary(&self) -> Result<Table> {
        Table::read(&self.path(SUMMARY), None)
    }

    /// Its [`EXCEEDANCE`] rows, in file order.
    pub fn exceedance(&self) -> Result<Vec<Exceedance>> {
        Exceedance::read_rows(&self.path(EXCEEDANCE))
    }

    /// Its [`SENSITIVITY`].
    pub fn sensitivity(&self) -> Result<Table> {
        Table::read(&self.path(SENSITIVITY), None)
    }

    /// Its [`FLEET`].
    pub fn fleet(&self) -> Result<Table> {
        Table::read(&self.path(FLEET), None)
    }
}
