//! The application's test suite: one integration binary (`cargo test --release --test it`),
//! the studies, risk answers, reports and the command line of `torsim`. The engine's physics
//! and integrators are tested by its own binary (`engine/tests/engine`).
//!
//! Every test compares the library with a value derived independently of it: a closed form,
//! a different algorithm written here, or a figure published in the paper / fixed by SPEC.md
//! (section 6). Each assertion states its tolerance and where it comes from.
//!
//! - [`general`]: general trains (SPEC.md section 8.5): explicit paper presets, chain closed
//!   form, geared train referred by hand and assembled physically, rigid limit, energy, bad trees.
//! - [`evaluate`]: given-design evaluation against the study's own rows (bit for bit on the
//!   CPU, the GPU against its study), CSV and Parquet designs, carried columns, failed and
//!   invalid rows, bad designs, and the `--fail-on` design gate.
//! - [`cli`]: the binary end to end: bad-input table, JSON keys, atomic files.
//! - [`drive`]: `[drive]` and `torsim campbell`: crossing speeds and margins against the
//!   frequency rules solved by hand on the closed-form two-inertia mode, bad drive input.
//! - [`electric`]: studies of a motor modelled by its windings: a fault's instant and a
//!   switch-on angle as inputs, the study's maximum against a dense sweep.
//! - [`motor`]: `torsim motor`: an induction motor's characteristic against its equivalent
//!   circuit, a synchronous machine's parameters in both forms, the plot.
//! - [`study`]: Monte-Carlo samplers, Parquet outputs, shards, merge and resume.
//! - [`reliability`]: subset simulation against exact rare-event probabilities, Monte-Carlo,
//!   resume, the inputs' normal space.
//! - [`ratings`]: catalogue ratings (T_KN, T_Kmax, T_KW, T_KOL, service factor) and the
//!   Goodman/Gerber mean-stress correction: hand rainflow histories, a start-up against a
//!   rainflow of its recorded history, steady torques by hand, study, reliability and fleet.
//! - [`tune`]: the ring-design optimiser on known minima, common random numbers under design
//!   scales, `tune` against the best mistuning-map cell at equal samples, the CLI.
//! - [`risk`]: sensitivity estimators (Ishigami, linear model), S-N damage, mistuning, fleet, report.

mod cli;
mod drive;
mod electric;
// The energy-balance observer of the engine's tests (one definition for both binaries).
#[path = "../../engine/tests/engine/energy.rs"]
#[allow(dead_code)]
mod energy;
mod evaluate;
mod general;
mod motor;
mod ratings;
mod reliability;
mod risk;
mod study;
mod tune;

/// The GPU backend of a test, `None` (with a printed reason) without an adapter; under
/// `TORSIM_REQUIRE_GPU=1` a missing adapter fails the test.
pub fn gpu() -> Option<torsim::backend::Gpu> {
    torsim::backend::gpu_or_skip("GPU test").unwrap()
}
