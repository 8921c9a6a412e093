//! Time integration of one start-up (SPEC.md section 4) on any tree-structured train.
//!
//! [`newmark`] holds the implicit Newmark average-acceleration integrator with Newton
//! iterations on the full non-linear residual, generic over the float type and streaming every
//! step to an [`Observer`]. Nothing here stores a time history or computes a metric: observers
//! decide what to keep ([`crate::metrics`]), and [`crate::engine`] joins the two. The step
//! itself is written once, in `step`, on one float or a vector of lanes: [`integrate`] runs it
//! on one sample, [`batch`] on [`batch::LANES`] samples at a time.

pub mod batch;
pub mod newmark;
mod step;
pub(crate) mod windings;

pub(crate) use newmark::{each_node, UNROLL_NODES};
pub use newmark::{
    first_crossing, integrate, integrate_any_tree, turning_point, Hermite, Nothing, Observer,
    RunInfo, Status, StepState,
};
