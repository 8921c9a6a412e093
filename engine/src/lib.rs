//! # torsim-engine
//!
//! The engine of torsim: one drive train's physics and its start-up integration, on every
//! backend. A scenario (TOML) is validated and resolved into a [`model::Train`]; the linear
//! analyses ([`analysis`]) and the Newmark integrator ([`solver`], observed by [`metrics`])
//! read it; [`engine`] runs one start-up or a batch on the CPU, [`gpu`] a batch in WGSL, and
//! [`backend`] puts them behind one trait. The application crate (`torsim`: studies, risk,
//! reports, the CLI, the Python package's library calls) is built on this crate and
//! re-exports its modules under the same names (`torsim::model`, `torsim::solver`, ...).
//!
//! This crate holds the hot path and its codegen settings (one codegen unit, see the workspace
//! `Cargo.toml`); it never imports polars, plotters or clap, so it compiles beside them.
//!
//! Module map (dependencies flow downwards only; a module imports only those below it):
//!
//! - [`bench`]: `torsim bench`'s jittered batches, timings and accuracy.
//! - [`accuracy`]: a step control's accuracy against the fine fixed-step reference.
//! - [`crosscheck`]: a backend's agreement with the CPU f64 reference, metric by metric.
//! - [`backend`]: the `Backend` trait (`cpu`, `cpu-scalar`, `cpu-f32`, `gpu`, `gpu-f64`),
//!   backend selection, the progress bar.
//! - [`gpu`]: the WGSL batch engine (device, pipelines per topology, lane refill, outcomes).
//! - [`engine`]: `simulate` and the rayon batches of the CPU paths: the integrator driving the
//!   metric observer, `Outcome`.
//! - [`io`]: atomic file writes, trace and FRF CSV (an observer of the step stream).
//! - [`metrics`]: streaming per-start-up metrics (SPEC.md section 5), the metric catalog,
//!   rainflow.
//! - [`solver`]: Newmark integration of one start-up on any tree (scalar and lane-batched),
//!   step control, the `Observer` interface.
//! - [`analysis`]: linear analyses: modes, interference diagram, separation check, FRF.
//! - [`scenario`]: the TOML scenario, validation, presets, resolution into a `Train`.
//! - [`model`]: physics only (curves, coupling, absorber design, the resolved train, the flat
//!   solver parameters).
//! - [`cancel`], [`error`]: leaves every module may use (the per-thread cancel flag, the error
//!   type).
#![warn(missing_docs)]

pub mod accuracy;
pub mod analysis;
pub mod backend;
pub mod bench;
pub mod cancel;
pub mod crosscheck;
pub mod engine;
pub mod error;
pub mod flops;
pub mod gpu;
pub mod io;
pub mod metrics;
pub mod model;
pub mod scenario;
pub mod solver;
