//! Lane vectors for the batched integrator ([`crate::solver::batch`]): `LANES` `f64` values, one per
//! sample, with element-wise arithmetic written as plain loops over the lanes, which LLVM turns
//! into packed instructions (SSE2 `xmm` pairs in the portable build, AVX2 `ymm` registers in
//! the kernel that [`crate::solver::batch`] compiles with `#[target_feature(enable = "avx2")]`).
//!
//! Every operation is the IEEE operation of the scalar code applied lane by lane (no fused
//! multiply-add, no reassociation), so a lane computes exactly what the scalar integrator
//! computes for its sample. Comparisons give a [`M`] (one `bool` per lane) and [`V::select`]
//! blends two vectors by it.

// Lane loops index several arrays at once; they are the loops LLVM vectorises.
#![allow(clippy::needless_range_loop)]

use super::Real;
use num_traits::Float;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Samples integrated together by one group of [`crate::solver::batch`] (one AVX2 register of `f64`).
pub const LANES: usize = 4;

/// One `f64` per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(transparent)]
pub(crate) struct V(pub(crate) [f64; LANES]);

/// One `bool` per lane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct M(pub(crate) [bool; LANES]);

macro_rules! lanewise {
    ($a:expr, |$x:ident| $body:expr) => {{
        let a_ = $a;
        let mut r_ = [0.0f64; LANES];
        for l in 0..LANES {
            let $x = a_.0[l];
            r_[l] = $body;
        }
        V(r_)
    }};
    ($a:expr, $b:expr, |$x:ident, $y:ident| $body:expr) => {{
        let (a_, b_) = ($a, $b);
        let mut r_ = [0.0f64; LANES];
        for l in 0..LANES {
            let ($x, $y) = (a_.0[l], b_.0[l]);
            r_[l] = $body;
        }
        V(r_)
    }};
}

macro_rules! compare {
    ($name:ident, $op:tt) => {
        #[inline(always)]
        pub(crate) fn $name(self, o: V) -> M {
            let mut r = [false; LANES];
            for l in 0..LANES {
                r[l] = self.0[l] $op o.0[l];
            }
            M(r)
        }
    };
}

impl V {
    /// Every lane `x`.
    #[inline(always)]
    pub(crate) const fn splat(x: f64) -> V {
        V([x; LANES])
    }

    /// `|x|`.
    #[inline(always)]
    pub(crate) fn abs(self) -> V {
        lanewise!(self, |x| x.abs())
    }

    /// `f64::max` lane by lane (a NaN operand gives the other).
    #[inline(always)]
    pub(crate) fn max(self, o: V) -> V {
        lanewise!(self, o, |x, y| x.max(y))
    }

    /// `f64::signum` lane by lane.
    #[inline(always)]
    pub(crate) fn signum(self) -> V {
        lanewise!(self, |x| x.signum())
    }

    /// `a` where `m`, else `b`.
    #[inline(always)]
    pub(crate) fn select(m: M, a: V, b: V) -> V {
        let mut r = [0.0f64; LANES];
        for l in 0..LANES {
            r[l] = if m.0[l] { a.0[l] } else { b.0[l] };
        }
        V(r)
    }

    compare!(lt, <);
    compare!(le, <=);
    compare!(gt, >);
    compare!(ge, >=);

    /// Whether each lane is finite.
    #[inline(always)]
    pub(crate) fn is_finite(self) -> M {
        let mut r = [false; LANES];
        for l in 0..LANES {
            r[l] = self.0[l].is_finite();
        }
        M(r)
    }
}

impl M {
    /// Every lane `b`.
    #[inline(always)]
    pub(crate) const fn splat(b: bool) -> M {
        M([b; LANES])
    }

    /// Whether any lane is set.
    #[inline(always)]
    pub(crate) fn any(self) -> bool {
        self.0.iter().any(|&b| b)
    }

    /// Whether every lane is set.
    #[inline(always)]
    pub(crate) fn all(self) -> bool {
        self.0.iter().all(|&b| b)
    }

    /// Lane-wise `and`.
    #[inline(always)]
    pub(crate) fn and(self, o: M) -> M {
        let mut r = [false; LANES];
        for l in 0..LANES {
            r[l] = self.0[l] & o.0[l];
        }
        M(r)
    }

    /// Lane-wise `and not`.
    #[inline(always)]
    pub(crate) fn and_not(self, o: M) -> M {
        let mut r = [false; LANES];
        for l in 0..LANES {
            r[l] = self.0[l] & !o.0[l];
        }
        M(r)
    }
}

impl Add for V {
    type Output = V;
    #[inline(always)]
    fn add(self, o: V) -> V {
        lanewise!(self, o, |x, y| x + y)
    }
}

impl Sub for V {
    type Output = V;
    #[inline(always)]
    fn sub(self, o: V) -> V {
        lanewise!(self, o, |x, y| x - y)
    }
}

impl Mul for V {
    type Output = V;
    #[inline(always)]
    fn mul(self, o: V) -> V {
        lanewise!(self, o, |x, y| x * y)
    }
}

impl Div for V {
    type Output = V;
    #[inline(always)]
    fn div(self, o: V) -> V {
        lanewise!(self, o, |x, y| x / y)
    }
}

impl Neg for V {
    type Output = V;
    #[inline(always)]
    fn neg(self) -> V {
        lanewise!(self, |x| -x)
    }
}

/// A number the step algorithm ([`crate::solver::step`]) is written on: one float (`f32`, `f64`: the
/// scalar path, one lane) or a [`V`] of [`LANES`] `f64` lanes (the batched path). Data-dependent
/// branches of the step are written as [`Num::select`] on a [`Num::M`] mask, which for one
/// float is a `bool`; branchy parts that read one sample (Newton's stopping tests, the step
/// control, the observer) loop over [`Num::WIDTH`] lanes and read each with [`Num::lane`].
///
/// Every operation is the IEEE operation of the float type, lane by lane: a scalar run and a
/// lane of a batch compute the same values bit for bit.
pub(crate) trait Num:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// The float of one lane.
    type S: Real;
    /// One `bool` per lane.
    type M: Mask;
    /// Lanes.
    const WIDTH: usize;
    /// Every lane `x`.
    fn splat(x: Self::S) -> Self;
    /// Every lane the constant `x` (rounded to the lane float).
    #[inline(always)]
    fn c(x: f64) -> Self {
        Self::splat(<Self::S as Real>::c(x))
    }
    /// Lane `l`.
    fn lane(self, l: usize) -> Self::S;
    /// Sets lane `l`.
    fn set_lane(&mut self, l: usize, x: Self::S);
    /// `|x|`.
    fn abs(self) -> Self;
    /// `max` lane by lane (a NaN operand gives the other).
    fn max(self, o: Self) -> Self;
    /// `signum` lane by lane.
    fn signum(self) -> Self;
    /// `a` where `m`, else `b`.
    fn select(m: Self::M, a: Self, b: Self) -> Self;
    /// `<` lane by lane.
    fn lt(self, o: Self) -> Self::M;
    /// `<=` lane by lane.
    fn le(self, o: Self) -> Self::M;
    /// `>` lane by lane.
    fn gt(self, o: Self) -> Self::M;
    /// `>=` lane by lane.
    fn ge(self, o: Self) -> Self::M;
    /// Whether each lane is finite.
    fn is_finite(self) -> Self::M;
    /// `f` applied to each lane (the libm calls: `tanh`).
    fn map(self, f: impl Fn(Self::S) -> Self::S) -> Self;
}

/// The lane mask of a [`Num`].
pub(crate) trait Mask: Copy {
    /// Every lane `b`.
    fn splat(b: bool) -> Self;
    /// Lane `l`.
    fn lane(self, l: usize) -> bool;
    /// Sets lane `l`.
    fn set_lane(&mut self, l: usize, b: bool);
    /// Whether any lane is set.
    fn any(self) -> bool;
    /// Whether every lane is set.
    fn all(self) -> bool;
    /// Lane-wise `and`.
    fn and(self, o: Self) -> Self;
    /// Lane-wise `and not`.
    fn and_not(self, o: Self) -> Self;
}

impl Mask for bool {
    #[inline(always)]
    fn splat(b: bool) -> Self {
        b
    }
    #[inline(always)]
    fn lane(self, _l: usize) -> bool {
        self
    }
    #[inline(always)]
    fn set_lane(&mut self, _l: usize, b: bool) {
        *self = b;
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        self & o
    }
    #[inline(always)]
    fn and_not(self, o: Self) -> Self {
        self & !o
    }
}

impl Mask for M {
    #[inline(always)]
    fn splat(b: bool) -> Self {
        M::splat(b)
    }
    #[inline(always)]
    fn lane(self, l: usize) -> bool {
        self.0[l]
    }
    #[inline(always)]
    fn set_lane(&mut self, l: usize, b: bool) {
        self.0[l] = b;
    }
    #[inline(always)]
    fn any(self) -> bool {
        M::any(self)
    }
    #[inline(always)]
    fn all(self) -> bool {
        M::all(self)
    }
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        M::and(self, o)
    }
    #[inline(always)]
    fn and_not(self, o: Self) -> Self {
        M::and_not(self, o)
    }
}

/// One float is one lane (the scalar path).
impl<F: Real> Num for F {
    type S = F;
    type M = bool;
    const WIDTH: usize = 1;
    #[inline(always)]
    fn splat(x: F) -> Self {
        x
    }
    #[inline(always)]
    fn lane(self, _l: usize) -> F {
        self
    }
    #[inline(always)]
    fn set_lane(&mut self, _l: usize, x: F) {
        *self = x;
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Float::abs(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Float::max(self, o)
    }
    #[inline(always)]
    fn signum(self) -> Self {
        Float::signum(self)
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self <= o
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn ge(self, o: Self) -> bool {
        self >= o
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        Float::is_finite(self)
    }
    #[inline(always)]
    fn map(self, f: impl Fn(F) -> F) -> Self {
        f(self)
    }
}

impl Num for V {
    type S = f64;
    type M = M;
    const WIDTH: usize = LANES;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        V::splat(x)
    }
    #[inline(always)]
    fn lane(self, l: usize) -> f64 {
        self.0[l]
    }
    #[inline(always)]
    fn set_lane(&mut self, l: usize, x: f64) {
        self.0[l] = x;
    }
    #[inline(always)]
    fn abs(self) -> Self {
        V::abs(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        V::max(self, o)
    }
    #[inline(always)]
    fn signum(self) -> Self {
        V::signum(self)
    }
    #[inline(always)]
    fn select(m: M, a: Self, b: Self) -> Self {
        V::select(m, a, b)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> M {
        V::lt(self, o)
    }
    #[inline(always)]
    fn le(self, o: Self) -> M {
        V::le(self, o)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> M {
        V::gt(self, o)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> M {
        V::ge(self, o)
    }
    #[inline(always)]
    fn is_finite(self) -> M {
        V::is_finite(self)
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        lanewise!(self, |x| f(x))
    }
}

/// A field of a struct of lanes ([`lane_struct!`]): zero, one lane set from the field of the
/// one-sample struct, a lane blend. Implemented for a [`Num`], arrays of fields, and `bool`
/// (a structural flag, the same in every lane of a group: set, never blended).
pub(crate) trait Field<T: Num>: Copy {
    /// The field of one sample.
    type One: Copy;
    /// Zero in every lane.
    fn zero() -> Self;
    /// Sets lane `l` from `x`.
    fn set_lane(&mut self, l: usize, x: &Self::One);
    /// Lane `l`.
    fn get_lane(&self, l: usize) -> Self::One;
    /// Takes `o`'s lanes where `m`.
    fn blend(&mut self, m: T::M, o: &Self);
}

impl<T: Num> Field<T> for T {
    type One = T::S;
    #[inline(always)]
    fn zero() -> Self {
        T::splat(num_traits::Zero::zero())
    }
    #[inline(always)]
    fn set_lane(&mut self, l: usize, x: &T::S) {
        Num::set_lane(self, l, *x);
    }
    #[inline(always)]
    fn get_lane(&self, l: usize) -> T::S {
        self.lane(l)
    }
    #[inline(always)]
    fn blend(&mut self, m: T::M, o: &Self) {
        *self = T::select(m, *o, *self);
    }
}

impl<T: Num> Field<T> for bool {
    type One = bool;
    #[inline(always)]
    fn zero() -> Self {
        false
    }
    #[inline(always)]
    fn set_lane(&mut self, _l: usize, x: &bool) {
        *self = *x;
    }
    #[inline(always)]
    fn get_lane(&self, _l: usize) -> bool {
        *self
    }
    #[inline(always)]
    fn blend(&mut self, _m: T::M, _o: &Self) {}
}

impl<T: Num, X: Field<T>, const K: usize> Field<T> for [X; K] {
    type One = [X::One; K];
    #[inline(always)]
    fn zero() -> Self {
        [X::zero(); K]
    }
    #[inline(always)]
    fn set_lane(&mut self, l: usize, x: &Self::One) {
        for k in 0..K {
            self[k].set_lane(l, &x[k]);
        }
    }
    #[inline(always)]
    fn get_lane(&self, l: usize) -> Self::One {
        std::array::from_fn(|k| self[k].get_lane(l))
    }
    #[inline(always)]
    fn blend(&mut self, m: T::M, o: &Self) {
        for k in 0..K {
            self[k].blend(m, &o[k]);
        }
    }
}

/// Declares a struct generic over a [`Num`] `T` (and a node count `N`) whose every field is a
/// [`Field`], and derives from the one list of fields its zero, its lane set and get from the
/// struct of one sample (`Name<T::S, N>`), and its lane blend. The scalar path uses the struct
/// of one float (`WIDTH` 1: set and get are copies), the batched path the struct of [`V`].
macro_rules! lane_struct {
    (
        $(#[$m:meta])*
        $vis:vis struct $name:ident<T $(, const $n:ident: usize)?> {
            $( $(#[$fm:meta])* $fvis:vis $f:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $(#[$m])*
        #[derive(Clone, Copy)]
        $vis struct $name<T $(, const $n: usize)?> {
            $( $(#[$fm])* $fvis $f: $ty ),*
        }
        impl<T: $crate::model::lanes::Num $(, const $n: usize)?> $name<T $(, $n)?> {
            /// Zero in every lane.
            #[allow(dead_code)]
            #[inline(always)]
            pub(crate) fn zero() -> Self {
                use $crate::model::lanes::Field;
                Self { $( $f: <$ty as Field<T>>::zero() ),* }
            }
            /// Sets lane `l` from one sample's values.
            #[allow(dead_code)]
            #[inline(always)]
            pub(crate) fn set_lane(&mut self, l: usize, x: &$name<T::S $(, $n)?>) {
                use $crate::model::lanes::Field;
                $( <$ty as Field<T>>::set_lane(&mut self.$f, l, &x.$f); )*
            }
            /// Lane `l`'s values.
            #[allow(dead_code)]
            #[inline(always)]
            pub(crate) fn get_lane(&self, l: usize) -> $name<T::S $(, $n)?> {
                use $crate::model::lanes::Field;
                $name { $( $f: <$ty as Field<T>>::get_lane(&self.$f, l) ),* }
            }
            /// Takes `o`'s lanes where `m`.
            #[allow(dead_code)]
            #[inline(always)]
            pub(crate) fn blend(&mut self, m: T::M, o: &Self) {
                use $crate::model::lanes::Field;
                $( <$ty as Field<T>>::blend(&mut self.$f, m, &o.$f); )*
            }
        }
        impl<T: $crate::model::lanes::Num $(, const $n: usize)?> $crate::model::lanes::Field<T>
            for $name<T $(, $n)?>
        {
            type One = $name<T::S $(, $n)?>;
            #[inline(always)]
            fn zero() -> Self {
                $name::zero()
            }
            #[inline(always)]
            fn set_lane(&mut self, l: usize, x: &Self::One) {
                $name::set_lane(self, l, x)
            }
            #[inline(always)]
            fn get_lane(&self, l: usize) -> Self::One {
                $name::get_lane(self, l)
            }
            #[inline(always)]
            fn blend(&mut self, m: T::M, o: &Self) {
                $name::blend(self, m, o)
            }
        }
    };
}
pub(crate) use lane_struct;
