//! The float type the integrator is generic over (`f64` for the reference, `f32` to mirror the
//! GPU path).

use num_traits::{Float, FromPrimitive};

/// A real scalar usable by the integrator and the metric observers.
pub trait Real: Float + FromPrimitive + std::fmt::Debug + Send + Sync + 'static {
    /// Converts an `f64` constant (exact for `f64`, rounded to nearest for `f32`).
    fn c(x: f64) -> Self;
    /// Converts back to `f64` for reporting.
    fn f64(self) -> f64;
}

impl Real for f64 {
    #[inline(always)]
    fn c(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn f64(self) -> f64 {
        self
    }
}

impl Real for f32 {
    #[inline(always)]
    fn c(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn f64(self) -> f64 {
        self as f64
    }
}
