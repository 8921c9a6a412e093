//! Physics only: the drive train of SPEC.md sections 1-3.
//!
//! Owns the motor and load torque curves, the gear + rubber coupling in series (linear or the
//! paper's Table 2 polynomial), the absorber design (Kelly's optimum), and the resolved
//! [`Train`] that every analysis starts from. It never touches files, wgpu or polars: the
//! scenario file is turned into a [`Train`] by [`crate::scenario`], and the solvers read the flat
//! [`SolverParams`] that a [`Train`] produces. The laws the step evaluates (the expanded curves,
//! the rubber's series solve) are written on [`lanes::Num`], one float or a vector of lanes, so
//! that the scalar and the batched integrators run the same code.

pub mod absorber;
pub mod coupling;
pub mod curves;
pub mod drive;
pub(crate) mod lanes;
pub mod linear;
pub mod machine;
pub mod params;
pub mod real;
pub mod train;

pub use absorber::{AbsorberDesign, StiffnessRule};
pub use coupling::{Coupling, Rubber};
pub use curves::Poly8;
pub use linear::LinearModel;
pub use params::SolverParams;
pub use real::Real;
pub use train::{
    Element, ElementKind, Fatigue, Integrator, MeanStress, Motor, Node, Placement, Ratings, Ring,
    Simulation, Train,
};

/// Degrees per radian.
pub const DEG_PER_RAD: f64 = 180.0 / std::f64::consts::PI;
