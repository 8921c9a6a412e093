//! The engine's test suite: one integration binary (`cargo test --release -p torsim-engine-tests`),
//! the physics and the integrators of `torsim-engine` with nothing of the application crate,
//! so it compiles while the application does. The studies, risk answers, reports and the CLI
//! are tested by the application's binary (`tests/it` at the repository root).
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
//! - [`flops`]: the operation-counting float of `torsim bench`'s flops per step.
//! - [`rainflow`]: ASTM E1049-85 rainflow counting and Miner damage.
//! - [`machine`]: the dq machine models of SPEC.md 9.6: locked-slip torque against the
//!   equivalent circuit and against time stepping, open-circuit voltage, the classical
//!   conversion of the standard parameters.
//! - [`electric`]: a motor modelled by its windings in the train's step against a dense
//!   Newton reference of the same discrete equations, the lanes against the scalar step.
//! - [`curves`]: the Table 1 torque curves (paper Fig. 5) and the Table 2 rubber slope.
//! - [`shaders`]: WGSL parsed and validated by naga, struct layouts against the Rust mirror.
//! - [`gpu`]: backend parity (GPU f32 and CPU f32 against CPU f64) on jittered presets.
//!
//! Without an adapter the GPU tests print a skip line, unless `TORSIM_REQUIRE_GPU=1` (set by
//! CI), which makes them fail (`torsim_engine::backend::gpu_or_skip`).

mod accuracy;
mod batch;
mod curves;
mod electric;
mod energy;
mod flops;
mod gpu;
mod integrator;
mod machine;
mod physics;
mod rainflow;
mod shaders;
