//! # torsim
//!
//! Start-up torsional vibration of a synchronous-motor-driven compressor train with tuned
//! absorbers, after Al-Bedoor, Moustafa and Al-Hussain (J. Sound Vib. 1999, "Dual dynamic
//! absorber for the torsional vibrations of synchronous motor-driven compressors"). The model,
//! its data and the metric definitions are fixed by `SPEC.md` (shared with the project).
//!
//! Module map (dependencies flow downwards only):
//!
//! - [`cli`]: the `torsim` command line (argument parsing, output formatting, exit codes).
//! - [`report`]: `torsim paper`, figures ([`report::plot`]).
//! - [`io`]: atomic file writes, CSV traces.
//! - [`analysis`]: linear analyses: modes, interference diagram, separation check, FRF.
//! - [`solver`]: Newmark integration of one start-up, batches on rayon.
//! - [`metrics`]: streaming per-start-up metrics (SPEC.md section 5), rainflow.
//! - [`scenario`]: the TOML scenario, validation, presets.
//! - [`model`]: physics only (curves, coupling, absorber design, the resolved train).
//!
//! ```
//! use torsim::{scenario::Scenario, model::SolverParams, engine::simulate};
//! let train = Scenario::preset("paper-fig08")?.resolve()?;
//! let out = simulate(&SolverParams::<f64>::from_train(&train));
//! assert!((out.metrics.max_pp_deflection_deg - 3.7).abs() < 0.111);
//! # Ok::<(), torsim::error::Error>(())
//! ```
#![warn(missing_docs)]

pub mod accuracy;
pub mod analysis;
pub mod api;
pub mod backend;
pub mod bench;
pub mod cli;
pub mod crosscheck;
pub mod engine;
pub mod error;
pub mod gpu;
pub mod io;
pub mod metrics;
pub mod model;
pub mod report;
pub mod risk;
pub mod scenario;
pub mod solver;
pub mod study;
