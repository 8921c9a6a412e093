//! The float type the integrator is generic over (`f64` for the reference, `f32` to mirror the
//! GPU path).

use num_traits::{Float, FromPrimitive};

/// A real scalar usable by the integrator and the metric observers.
pub trait Real: Float + FromPrimitive + std::fmt::Debug + Send + Sync + 'static {
    /// Converts an `f64` constant (exact for `f64`, rounded to nearest for `f32`).
    fn c(x: f64) -> Self;
    /// Converts back to `f64` for reporting.
    fn f64(self) -> f64;
    /// The nearest integer, ties to even (WGSL's `round`, AVX's `roundpd` to nearest).
    fn round_even(self) -> Self;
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
    #[inline(always)]
    fn round_even(self) -> Self {
        self.round_ties_even()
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
    #[inline(always)]
    fn round_even(self) -> Self {
        self.round_ties_even()
    }
}

/// A value whose floats are rounded to another float type `G`, everything else copied: the
/// `f64` parameters of a start-up become the `f32` ones of `cpu-f32` and the GPU mirror
/// (`SolverParams::cast`). Implemented for every [`Real`], the integers and flags the
/// parameter structs hold, arrays of such values, and (through [`recast_struct!`]) the
/// parameter structs themselves, so the conversion of a struct is derived from its one field
/// list.
pub trait Recast<G: Real> {
    /// The same value in `G`.
    type Out;
    /// Rounds every float to `G` (nearest), copies the rest.
    fn recast(&self) -> Self::Out;
}

impl<F: Real, G: Real> Recast<G> for F {
    type Out = G;
    #[inline]
    fn recast(&self) -> G {
        G::c(self.f64())
    }
}

macro_rules! recast_copy {
    ($($t:ty),*) => {$(
        impl<G: Real> Recast<G> for $t {
            type Out = $t;
            #[inline]
            fn recast(&self) -> $t {
                *self
            }
        }
    )*};
}
recast_copy!(usize, u32, bool);

impl<G: Real, X: Recast<G>, const K: usize> Recast<G> for [X; K] {
    type Out = [X::Out; K];
    #[inline]
    fn recast(&self) -> Self::Out {
        std::array::from_fn(|k| self[k].recast())
    }
}

/// Declares a struct generic over its float `F` and derives [`Recast`] from its one field
/// list: `Name<F>` becomes `Name<G>` field by field.
macro_rules! recast_struct {
    (
        $(#[$m:meta])*
        $vis:vis struct $name:ident<F> {
            $( $(#[$fm:meta])* $fvis:vis $f:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $(#[$m])*
        $vis struct $name<F> {
            $( $(#[$fm])* $fvis $f: $ty ),*
        }
        impl<F: $crate::model::Real, G: $crate::model::Real> $crate::model::real::Recast<G>
            for $name<F>
        {
            type Out = $name<G>;
            fn recast(&self) -> $name<G> {
                $name { $( $f: $crate::model::real::Recast::<G>::recast(&self.$f) ),* }
            }
        }
    };
}
pub(crate) use recast_struct;
