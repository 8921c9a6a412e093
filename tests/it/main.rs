//! The physics test suite of `torsim`: one integration binary (`cargo test --release --test it`).
//!
//! Every test compares the library with a value derived independently of it: a closed form,
//! a different algorithm written here, or a figure published in the paper / fixed by SPEC.md
//! (section 6). Each assertion states its tolerance and where it comes from.
//!
//! - [`accuracy`]: every preset's step control against a converged fixed-step run (the
//!   step-control targets: peaks 0.1 %, crossing times 3 ms, damage 2 %), on every backend.
//! - [`physics`]: SPEC.md section 6 reference values, closed-form 2-DOF modes, absolute versus
//!   relative (paper eqs. 10, 22) assemblies, Den Hartog's fixed points, the series coupling.
//! - [`batch`]: the lane-batched CPU path against the scalar reference (1e-12 on every value,
//!   equal step counts and statuses), every preset, fixed and adaptive steps, failing samples.
//! - [`integrator`]: exact solution and convergence order of the Newmark integrator, energy
//!   balance, batch determinism.
//! - [`general`]: general trains (SPEC.md section 8.5): explicit paper presets, chain closed
//!   form, geared train referred by hand and assembled physically, rigid limit, energy, bad trees.
//! - [`evaluate`]: given-design evaluation against the study's own rows (bit for bit on the
//!   CPU, the GPU against its study), CSV and Parquet designs, carried columns, failed and
//!   invalid rows, bad designs, and the `--fail-on` design gate.
//! - [`rainflow`]: ASTM E1049-85 rainflow counting and Miner damage.
//! - [`curves`]: the Table 1 torque curves (paper Fig. 5) and the Table 2 rubber slope.
//! - [`cli`]: the binary end to end: bad-input table, JSON keys, atomic files.
//! - [`shaders`]: WGSL parsed and validated by naga, struct layouts against the Rust mirror.
//! - [`gpu`]: backend parity (GPU f32 and CPU f32 against CPU f64) on jittered presets.
//! - [`study`]: Monte-Carlo samplers, Parquet outputs, shards, merge and resume.
//! - [`reliability`]: subset simulation against exact rare-event probabilities, Monte-Carlo,
//!   resume, the inputs' normal space.
//! - [`ratings`]: catalogue ratings (T_KN, T_Kmax, T_KW, T_KOL, service factor) and the
//!   Goodman/Gerber mean-stress correction: hand rainflow histories, a start-up against a
//!   rainflow of its recorded history, steady torques by hand, study, reliability and fleet.
//! - [`tune`]: the ring-design optimiser on known minima, common random numbers under design
//!   scales, `tune` against the best mistuning-map cell at equal samples, the CLI.
//! - [`risk`]: sensitivity estimators (Ishigami, linear model), S-N damage, mistuning, fleet, report.

mod accuracy;
mod batch;
mod cli;
mod curves;
mod evaluate;
mod general;
mod gpu;
mod integrator;
mod physics;
mod rainflow;
mod ratings;
mod reliability;
mod risk;
mod shaders;
mod study;
mod tune;
