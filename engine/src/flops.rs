//! Floating-point operations per step, counted: [`Counted`] is an `f64` that counts every
//! arithmetic operation it takes part in, so the CPU path, run on it, reports the operations
//! of the algorithm it implements, the one the WGSL kernel implements too (`torsim bench`'s
//! `flops_per_step`, from which it reports the share of the adapter's fp32 peak).
//!
//! **What counts** (the usual flop convention of a peak figure): an addition, subtraction,
//! multiplication or division 1; a fused multiply-add 2 (the peak counts an FMA unit's 2);
//! a square root, reciprocal, exponential, logarithm, power, trigonometric or hyperbolic
//! function 1 per call, as the hand count it replaces did (the kernel's `sin_cos` is a
//! polynomial of some 20 operations, so the count is a floor for the kernel: its share of
//! the peak is at least the figure reported). Comparisons, `min`, `max`, `abs`, negation,
//! rounding and conversions count 0: selects, not arithmetic.

use num_traits::{Float, FromPrimitive, Num, NumCast, One, ToPrimitive, Zero};
use std::cell::Cell;
use std::ops::{Add, Div, Mul, Neg, Rem, Sub};

thread_local! {
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

/// An `f64` that counts its operations (module docs), on a counter per thread.
#[derive(Clone, Copy, Debug, Default, PartialEq, PartialOrd)]
pub struct Counted(pub f64);

impl Counted {
    /// Operations counted on this thread since the last [`Counted::reset`].
    pub fn count() -> u64 {
        COUNT.with(Cell::get)
    }

    /// Sets this thread's counter to 0.
    pub fn reset() {
        COUNT.with(|c| c.set(0));
    }

    #[inline]
    fn add_count(n: u64) {
        COUNT.with(|c| c.set(c.get() + n));
    }
}

macro_rules! binary {
    ($($tr:ident $m:ident $op:tt),*) => {$(
        impl $tr for Counted {
            type Output = Counted;
            #[inline]
            fn $m(self, o: Counted) -> Counted {
                Counted::add_count(1);
                Counted(self.0 $op o.0)
            }
        }
    )*};
}
binary!(Add add +, Sub sub -, Mul mul *, Div div /, Rem rem %);

impl Neg for Counted {
    type Output = Counted;
    #[inline]
    fn neg(self) -> Counted {
        Counted(-self.0)
    }
}

impl Zero for Counted {
    fn zero() -> Self {
        Counted(0.0)
    }
    fn is_zero(&self) -> bool {
        self.0 == 0.0
    }
}

impl One for Counted {
    fn one() -> Self {
        Counted(1.0)
    }
}

impl Num for Counted {
    type FromStrRadixErr = <f64 as Num>::FromStrRadixErr;
    fn from_str_radix(s: &str, radix: u32) -> Result<Self, Self::FromStrRadixErr> {
        f64::from_str_radix(s, radix).map(Counted)
    }
}

impl ToPrimitive for Counted {
    fn to_i64(&self) -> Option<i64> {
        self.0.to_i64()
    }
    fn to_u64(&self) -> Option<u64> {
        self.0.to_u64()
    }
    fn to_f64(&self) -> Option<f64> {
        Some(self.0)
    }
}

impl NumCast for Counted {
    fn from<T: ToPrimitive>(n: T) -> Option<Self> {
        n.to_f64().map(Counted)
    }
}

impl FromPrimitive for Counted {
    fn from_i64(n: i64) -> Option<Self> {
        Some(Counted(n as f64))
    }
    fn from_u64(n: u64) -> Option<Self> {
        Some(Counted(n as f64))
    }
    fn from_f64(n: f64) -> Option<Self> {
        Some(Counted(n))
    }
}

/// Methods that count `$n` operations.
macro_rules! unary {
    ($n:expr; $($m:ident),*) => {$(
        #[inline]
        fn $m(self) -> Self {
            Counted::add_count($n);
            Counted(self.0.$m())
        }
    )*};
}

/// Two-argument methods that count one operation (`$n` = 0: selects).
macro_rules! binary_method {
    ($n:expr; $($m:ident),*) => {$(
        #[inline]
        fn $m(self, o: Self) -> Self {
            Counted::add_count($n);
            Counted(self.0.$m(o.0))
        }
    )*};
}

impl Float for Counted {
    fn nan() -> Self {
        Counted(f64::NAN)
    }
    fn infinity() -> Self {
        Counted(f64::INFINITY)
    }
    fn neg_infinity() -> Self {
        Counted(f64::NEG_INFINITY)
    }
    fn neg_zero() -> Self {
        Counted(-0.0)
    }
    fn min_value() -> Self {
        Counted(f64::MIN)
    }
    fn min_positive_value() -> Self {
        Counted(f64::MIN_POSITIVE)
    }
    fn epsilon() -> Self {
        Counted(f64::EPSILON)
    }
    fn max_value() -> Self {
        Counted(f64::MAX)
    }
    fn is_nan(self) -> bool {
        self.0.is_nan()
    }
    fn is_infinite(self) -> bool {
        self.0.is_infinite()
    }
    fn is_finite(self) -> bool {
        self.0.is_finite()
    }
    fn is_normal(self) -> bool {
        self.0.is_normal()
    }
    fn classify(self) -> std::num::FpCategory {
        self.0.classify()
    }
    unary!(0; floor, ceil, round, trunc, abs, signum);
    unary!(1; fract, recip, sqrt, exp, exp2, ln, log2, log10, cbrt, sin, cos, tan, asin, acos,
        atan, exp_m1, ln_1p, sinh, cosh, tanh, asinh, acosh, atanh);
    binary_method!(0; max, min);
    binary_method!(1; powf, log, hypot, atan2);
    fn abs_sub(self, o: Self) -> Self {
        Counted::add_count(1);
        Counted((self.0 - o.0).max(0.0))
    }
    fn is_sign_positive(self) -> bool {
        self.0.is_sign_positive()
    }
    fn is_sign_negative(self) -> bool {
        self.0.is_sign_negative()
    }
    fn mul_add(self, a: Self, b: Self) -> Self {
        Counted::add_count(2);
        Counted(self.0.mul_add(a.0, b.0))
    }
    fn powi(self, n: i32) -> Self {
        Counted::add_count(1);
        Counted(self.0.powi(n))
    }
    fn sin_cos(self) -> (Self, Self) {
        Counted::add_count(1);
        let (s, c) = self.0.sin_cos();
        (Counted(s), Counted(c))
    }
    fn integer_decode(self) -> (u64, i16, i8) {
        Float::integer_decode(self.0)
    }
}

impl crate::model::Real for Counted {
    fn c(x: f64) -> Self {
        Counted(x)
    }
    fn f64(self) -> f64 {
        self.0
    }
    fn round_even(self) -> Self {
        Counted(self.0.round_ties_even())
    }
}
