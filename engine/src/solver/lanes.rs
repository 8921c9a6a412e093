//! Lane vectors for the batched integrator ([`super::batch`]): `LANES` `f64` values, one per
//! sample, with element-wise arithmetic written as plain loops over the lanes, which LLVM turns
//! into packed instructions (SSE2 `xmm` pairs in the portable build, AVX2 `ymm` registers in
//! the kernel that [`super::batch`] compiles with `#[target_feature(enable = "avx2")]`).
//!
//! Every operation is the IEEE operation of the scalar code applied lane by lane (no fused
//! multiply-add, no reassociation), so a lane computes exactly what the scalar integrator
//! computes for its sample. Comparisons give a [`M`] (one `bool` per lane) and [`V::select`]
//! blends two vectors by it.

// Lane loops index several arrays at once; they are the loops LLVM vectorises.
#![allow(clippy::needless_range_loop)]

use std::ops::{Add, Div, Mul, Neg, Sub};

/// Samples integrated together by one group (one AVX2 register of `f64`).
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

    /// Zero in every lane.
    pub(crate) const ZERO: V = V::splat(0.0);
    /// One in every lane.
    pub(crate) const ONE: V = V::splat(1.0);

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
