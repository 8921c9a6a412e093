//! Time integration of one start-up (SPEC.md section 4) and batches of them.
//!
//! [`newmark`] holds the implicit Newmark average-acceleration integrator with Newton
//! iterations on the full non-linear residual, generic over the float type and streaming every
//! step to an [`Observer`]; [`batch`] runs many parameter sets on rayon. Nothing here stores a
//! time history: observers decide what to keep.

pub mod batch;
pub mod newmark;

pub use batch::{run_batch, simulate, Outcome};
pub use newmark::{integrate, Observer, RunInfo, Status, StepState};
