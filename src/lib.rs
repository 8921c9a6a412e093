//! # torsim
//!
//! Start-up torsional vibration of a synchronous-motor-driven compressor train with tuned
//! absorbers, after Al-Bedoor, Moustafa and Al-Hussain (J. Sound Vib. 1999, "Dual dynamic
//! absorber for the torsional vibrations of synchronous motor-driven compressors"). The model,
//! its data and the metric definitions are fixed by `SPEC.md` (shared with the project).
//!
//! This is the application crate: studies and the answers built on them, reports, the command
//! line. The physics and the integrators are the engine crate's ([`torsim_engine`]), whose
//! modules are re-exported here under their own names, so `torsim::model`, `torsim::solver`,
//! `torsim::gpu`, ... are the engine's.
//!
//! Module map (dependencies flow downwards only):
//!
//! - [`cli`]: the `torsim` command line (argument parsing, output formatting, exit codes).
//! - [`api`]: what the CLI's `--json` and the Python package share (scenario loading, the
//!   one-start-up result, traces, modes).
//! - [`report`]: `torsim paper`, `torsim report`, the assessment page, figures
//!   ([`report::plot`], [`report::charts`]).
//! - [`risk`]: sensitivity, mistuning maps, fleet risk, reliability (subset simulation), ring
//!   tuning, on [`study`].
//! - [`study`]: Monte-Carlo studies (sampling, chunks, resume, shards, the Parquet folder),
//!   given-design evaluation, gates.
//! - The engine ([`torsim_engine`], re-exported): [`bench`], [`accuracy`], [`crosscheck`],
//!   [`backend`], [`gpu`], [`engine`], [`io`], [`metrics`], [`solver`], [`analysis`],
//!   [`scenario`], [`model`], [`cancel`], [`error`].
//!
//! ```
//! use torsim::{scenario::Scenario, model::SolverParams, engine::simulate};
//! let train = Scenario::preset("paper-fig08")?.resolve()?;
//! let out = simulate(&SolverParams::<f64>::from_train(&train));
//! assert!((out.metrics.max_pp_deflection_deg - 3.7).abs() < 0.111);
//! # Ok::<(), torsim::error::Error>(())
//! ```
#![warn(missing_docs)]

pub use torsim_engine::{
    accuracy, analysis, backend, bench, cancel, crosscheck, engine, error, gpu, io, metrics, model,
    scenario, solver,
};

pub mod api;
pub mod cli;
pub mod report;
pub mod risk;
pub mod study;
