//! Lane vectors for the batched integrator ([`crate::solver::batch`]): `LANES` `f64` values, one per
//! sample, in one AVX `ymm` register, with explicit SIMD instructions (`std::arch`): the lane
//! code does not depend on LLVM's vectorisers, so the engine crate builds at opt-level 2,
//! where rustc runs no SLP vectoriser (ARCHITECTURE.md, "One step, two widths": the
//! opt-level 3 build of the step is not the same algorithm).
//!
//! **Only in AVX2 code.** A [`V`] is made and used only inside the batch kernel that
//! [`crate::solver::batch`] compiles with `#[target_feature(enable = "avx2")]` and calls after
//! `is_x86_feature_detected!("avx2")`; there every operation below inlines to one or a few
//! instructions. (The `unsafe` blocks below rest on that: the intrinsics need AVX.) A CPU
//! without AVX2, and any other architecture, runs the batch's samples on the scalar path,
//! which computes the same values.
//!
//! Every operation is the IEEE operation of the scalar code applied lane by lane (no fused
//! multiply-add, no reassociation), so a lane computes exactly what the scalar integrator
//! computes for its sample. Comparisons give a [`M`] (one bit per lane) and [`V::select`]
//! blends two vectors by it.

use super::Real;
use num_traits::Float;
#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Samples integrated together by one group of [`crate::solver::batch`] (one AVX register of
/// `f64`).
pub const LANES: usize = 4;

/// One `f64` per lane (module docs: only in AVX2 code).
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub(crate) struct V(__m256d);

/// One `bool` per lane, as the bits of a byte (bit `l` is lane `l`): the per-lane code of the
/// step (stopping tests, step control) reads and sets lanes in registers, and [`V::select`]
/// expands the bits to a vector mask from a table. (A vector mask read back right after one
/// lane of it is written stalls on the store: measured, the lane batch's hottest
/// instruction.)
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct M(u8);

/// Every lane set.
const ALL: u8 = (1 << LANES) - 1;

/// The vector mask of each [`M`]: all bits set in the lanes of its set bits.
#[cfg(target_arch = "x86_64")]
#[repr(C, align(32))]
struct Masks([[u64; LANES]; 1 << LANES]);

#[cfg(target_arch = "x86_64")]
static MASKS: Masks = {
    const fn lane(m: usize, l: usize) -> u64 {
        if m >> l & 1 != 0 {
            u64::MAX
        } else {
            0
        }
    }
    let mut t = [[0u64; LANES]; 1 << LANES];
    let mut m = 0;
    while m < 1 << LANES {
        t[m] = [lane(m, 0), lane(m, 1), lane(m, 2), lane(m, 3)];
        m += 1;
    }
    Masks(t)
};

#[cfg(target_arch = "x86_64")]
impl M {
    /// The mask of a comparison's vector result.
    #[inline(always)]
    fn of(v: __m256d) -> M {
        // SAFETY: as for `V` (an AVX instruction, in the AVX2 kernel only).
        M(unsafe { _mm256_movemask_pd(v) } as u8)
    }
}

/// A comparison of [`V`]: the ordered, quiet `_mm256_cmp_pd` predicate `$p`, as a [`M`].
#[cfg(target_arch = "x86_64")]
macro_rules! compare {
    ($(#[$doc:meta])* $name:ident, $p:ident) => {
        $(#[$doc])*
        #[inline(always)]
        pub(crate) fn $name(self, o: V) -> M {
            // SAFETY: as for `V`'s methods.
            M::of(unsafe { _mm256_cmp_pd::<$p>(self.0, o.0) })
        }
    };
}

/// An arithmetic operator of [`V`]: the AVX instruction `$f`, lane by lane.
#[cfg(target_arch = "x86_64")]
macro_rules! arithmetic {
    ($($tr:ident $m:ident $f:ident),*) => {$(
        impl $tr for V {
            type Output = V;
            #[inline(always)]
            fn $m(self, o: V) -> V {
                // SAFETY: as for `V`'s methods.
                V(unsafe { $f(self.0, o.0) })
            }
        }
    )*};
}

#[cfg(target_arch = "x86_64")]
arithmetic!(Add add _mm256_add_pd, Sub sub _mm256_sub_pd, Mul mul _mm256_mul_pd, Div div _mm256_div_pd);

// SAFETY (every `unsafe` block of `V`): the intrinsics need AVX (and `_mm256_cmp_pd` only
// AVX); a `V` exists only in the AVX2 kernel, called after the CPU was checked (module docs).
// The loads read a 32-byte aligned table entry of `MASKS`.
#[cfg(target_arch = "x86_64")]
impl V {
    /// Every lane `x`.
    #[inline(always)]
    pub(crate) fn splat(x: f64) -> V {
        V(unsafe { _mm256_set1_pd(x) })
    }

    /// `|x|` (clears the sign bit, as `f64::abs`).
    #[inline(always)]
    pub(crate) fn abs(self) -> V {
        V(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
    }

    /// `f64::max` lane by lane: a NaN operand gives the other, and of two equal operands the
    /// first (as LLVM lowers `f64::max` on x86: `maxpd` returns its second operand when the
    /// two compare equal or either is NaN).
    #[inline(always)]
    pub(crate) fn max(self, o: V) -> V {
        unsafe {
            let m = _mm256_max_pd(o.0, self.0);
            let nan = _mm256_cmp_pd::<_CMP_UNORD_Q>(self.0, self.0);
            V(_mm256_blendv_pd(m, o.0, nan))
        }
    }

    /// `f64::signum` lane by lane: `1` with the sign of `x`, a NaN where `x` is one.
    #[inline(always)]
    pub(crate) fn signum(self) -> V {
        unsafe {
            let s = _mm256_or_pd(
                _mm256_and_pd(self.0, _mm256_set1_pd(-0.0)),
                _mm256_set1_pd(1.0),
            );
            let nan = _mm256_cmp_pd::<_CMP_UNORD_Q>(self.0, self.0);
            V(_mm256_blendv_pd(s, self.0, nan))
        }
    }

    /// `a` where `m`, else `b`.
    #[inline(always)]
    pub(crate) fn select(m: M, a: V, b: V) -> V {
        unsafe {
            let mask = _mm256_load_pd(MASKS.0[m.0 as usize].as_ptr().cast::<f64>());
            V(_mm256_blendv_pd(b.0, a.0, mask))
        }
    }

    compare!(
        /// `<` lane by lane (false where either is NaN, as every comparison below).
        lt, _CMP_LT_OQ
    );
    compare!(
        /// `<=` lane by lane.
        le, _CMP_LE_OQ
    );
    compare!(
        /// `>` lane by lane.
        gt, _CMP_GT_OQ
    );
    compare!(
        /// `>=` lane by lane.
        ge, _CMP_GE_OQ
    );

    /// The nearest integer lane by lane, ties to even (`f64::round_ties_even`).
    #[inline(always)]
    pub(crate) fn round_even(self) -> V {
        V(unsafe { _mm256_round_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(self.0) })
    }

    /// Whether each lane is finite: `|x| < inf` (false for an infinity and a NaN).
    #[inline(always)]
    pub(crate) fn is_finite(self) -> M {
        self.abs().lt(V::splat(f64::INFINITY))
    }

    /// The lanes as an array.
    #[inline(always)]
    fn to_array(self) -> [f64; LANES] {
        let mut a = [0.0; LANES];
        unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
        a
    }

    /// The vector of an array of lanes.
    #[inline(always)]
    fn of_array(a: [f64; LANES]) -> V {
        V(unsafe { _mm256_loadu_pd(a.as_ptr()) })
    }

    /// `f` on each lane.
    #[inline(always)]
    fn each(self, f: impl Fn(f64) -> f64) -> V {
        let a = self.to_array();
        V::of_array([f(a[0]), f(a[1]), f(a[2]), f(a[3])])
    }
}

impl M {
    /// Every lane `b`.
    #[inline(always)]
    pub(crate) const fn splat(b: bool) -> M {
        M(if b { ALL } else { 0 })
    }

    /// Whether any lane is set.
    #[inline(always)]
    pub(crate) fn any(self) -> bool {
        self.0 != 0
    }

    /// Whether every lane is set.
    #[inline(always)]
    pub(crate) fn all(self) -> bool {
        self.0 == ALL
    }

    /// Lane-wise `and`.
    #[inline(always)]
    pub(crate) fn and(self, o: M) -> M {
        M(self.0 & o.0)
    }

    /// Lane-wise `and not`.
    #[inline(always)]
    pub(crate) fn and_not(self, o: M) -> M {
        M(self.0 & !o.0)
    }

    /// Lane `l`.
    #[inline(always)]
    fn get(self, l: usize) -> bool {
        self.0 >> l & 1 != 0
    }

    /// Sets lane `l`.
    #[inline(always)]
    fn set(&mut self, l: usize, b: bool) {
        self.0 = (self.0 & !(1 << l)) | (u8::from(b) << l);
    }
}

#[cfg(target_arch = "x86_64")]
impl Neg for V {
    type Output = V;
    #[inline(always)]
    fn neg(self) -> V {
        // SAFETY: as for `V`'s methods.
        V(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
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
    fn lane(&self, l: usize) -> Self::S;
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
    /// The nearest integer lane by lane, ties to even.
    fn round_even(self) -> Self;
    /// `(sin x, cos x)` by [`sin_cos`] into the lanes of `out` where `m`; the other lanes of
    /// `out` stay.
    fn sin_cos_where(self, m: Self::M, out: &mut (Self, Self));
}

/// The Taylor coefficients of [`sin_cos`]: `sin r = r + r^3 (S[0] + r^2 (S[1] + ...))` and
/// `cos r = 1 - r^2/2 + r^4 (C[0] + r^2 (C[1] + ...))`, to `r^17` and `r^16` (generated into
/// the kernel's `params.wgsl`, `SIN_C*` and `COS_C*`).
pub const SIN_TAYLOR: [f64; 8] = [
    -0.16666666666666666,
    0.008333333333333333,
    -0.0001984126984126984,
    2.7557319223985893e-6,
    -2.505210838544172e-8,
    1.6059043836821613e-10,
    -7.647163731819816e-13,
    2.8114572543455206e-15,
];
/// See [`SIN_TAYLOR`].
pub const COS_TAYLOR: [f64; 8] = [
    0.041666666666666664,
    -0.001388888888888889,
    2.48015873015873e-5,
    -2.755731922398589e-7,
    2.08767569878681e-9,
    -1.1470745597729725e-11,
    4.779477332387385e-14,
    -1.5619206968586225e-16,
];
/// `sin(2 pi/3)`: the phases' axes turn by `-+ 2 pi/3` from phase a's (`cos(2 pi/3) = -1/2`).
pub const SIN_THIRD: f64 = 0.866_025_403_784_438_6;

/// `pi/2` rounded to `f32`: the high part of [`sin_cos`]'s Cody-Waite reduction (24 bits, so
/// `k PIO2_HI` is exact in `f64` for every `k` the phases reach).
pub const PIO2_HI: f64 = std::f64::consts::FRAC_PI_2 as f32 as f64;
/// `pi/2 - PIO2_HI` (the low part).
pub const PIO2_LO: f64 = std::f64::consts::FRAC_PI_2 - PIO2_HI;

/// `(sin x, cos x)`, the kernel's algorithm (`sin_cos` in shaders/newmark_batch.wgsl) written
/// once on [`Num`], so that the lanes, the scalar path and the kernel compute alike: `x`
/// reduced by Cody-Waite to `r = x - k pi/2` in [-pi/4, pi/4] (`k` the nearest integer, ties
/// to even), the Taylor polynomials of [`SIN_TAYLOR`] and [`COS_TAYLOR`] (truncation below
/// 5e-16 there), and the quadrant `k mod 4`. Measured on [-8, 8] (`sin_cos_is_libm_to_an_ulp`
/// in the engine tests): in `f64` within 3.3e-16 of libm's values (1.5 ulp of 1), in `f32`
/// within 1.44e-7 of the exact value of its argument (1.2 ulp of 1).
///
/// Replaces libm lane by lane in the step (the phase's sine and cosine): on `sync-dol-start`
/// libm's `sincos` was 27 % of the CPU batch, four scalar calls a vector.
#[inline(always)]
pub(crate) fn sin_cos<T: Num>(x: T) -> (T, T) {
    let k = (x * T::c(std::f64::consts::FRAC_2_PI)).round_even();
    let r = (x - k * T::c(PIO2_HI)) - k * T::c(PIO2_LO);
    let r2 = r * r;
    // Horner's rule written out in the body: a closure is not inlined into the AVX2 kernel,
    // and its lane operations would become calls (`solver::batch`).
    let (mut ps, mut pc) = (T::c(SIN_TAYLOR[7]), T::c(COS_TAYLOR[7]));
    for k in (0..7).rev() {
        ps = T::c(SIN_TAYLOR[k]) + r2 * ps;
        pc = T::c(COS_TAYLOR[k]) + r2 * pc;
    }
    let sr = r + r * r2 * ps;
    let cr = T::c(1.0) - T::c(0.5) * r2 + r2 * r2 * pc;
    // The quadrant as k - 4 round(k / 4), in {-2, -1, 0, 1, 2}.
    let q = k - T::c(4.0) * (k * T::c(0.25)).round_even();
    let aq = q.abs();
    let odd = aq.gt(T::c(0.5)).and(aq.lt(T::c(1.5)));
    let (s0, c0) = (T::select(odd, cr, sr), T::select(odd, sr, cr));
    // sin keeps its sign in quadrants 0 and 1, cos in quadrants 0 and -1 (3).
    let sin = T::select(q.gt(T::c(-0.5)).and(q.lt(T::c(1.5))), s0, -s0);
    let cos = T::select(q.gt(T::c(-1.5)).and(q.lt(T::c(0.5))), c0, -c0);
    (sin, cos)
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
        M::get(self, l)
    }
    #[inline(always)]
    fn set_lane(&mut self, l: usize, b: bool) {
        M::set(self, l, b);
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
    fn lane(&self, _l: usize) -> F {
        *self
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
    #[inline(always)]
    fn round_even(self) -> Self {
        Real::round_even(self)
    }
    #[inline(always)]
    fn sin_cos_where(self, m: bool, out: &mut (Self, Self)) {
        if m {
            *out = sin_cos(self);
        }
    }
}

#[cfg(target_arch = "x86_64")]
impl Num for V {
    type S = f64;
    type M = M;
    const WIDTH: usize = LANES;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        V::splat(x)
    }
    #[inline(always)]
    fn lane(&self, l: usize) -> f64 {
        // Read from where the vector is (its lanes are `f64`s in order): most lane reads are
        // of the step's arrays and the last evaluation, in memory; a copy to a temporary
        // first would be two more memory operations (measured: the observer's state fill
        // was an eighth of the batch's time).
        assert!(l < LANES);
        // SAFETY: `V` is `repr(transparent)` over `__m256d`, four `f64` lanes in order; `l`
        // is below `LANES`.
        unsafe { (self as *const V).cast::<f64>().add(l).read() }
    }
    #[inline(always)]
    fn set_lane(&mut self, l: usize, x: f64) {
        let mut a = self.to_array();
        a[l] = x;
        *self = V::of_array(a);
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
        V::each(self, f)
    }
    #[inline(always)]
    fn round_even(self) -> Self {
        V::round_even(self)
    }
    #[inline(always)]
    fn sin_cos_where(self, m: M, out: &mut (Self, Self)) {
        if m.any() {
            let (s, c) = sin_cos(self);
            *out = (V::select(m, s, out.0), V::select(m, c, out.1));
        }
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
    /// Takes `o`'s lanes where `m`, in the first `n` entries of every array (the entries a
    /// train of `n` nodes reads: node arrays are indexed below `n`, coupling slots below
    /// `n - 1`; an array of [`crate::model::params::MAX_NODES`] blended whole would cost a
    /// small train's masked Newton iteration more than its evaluation).
    fn blend(&mut self, m: T::M, o: &Self, n: usize);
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
    fn blend(&mut self, m: T::M, o: &Self, _n: usize) {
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
    fn blend(&mut self, _m: T::M, _o: &Self, _n: usize) {}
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
    fn blend(&mut self, m: T::M, o: &Self, n: usize) {
        for k in 0..K.min(n) {
            self[k].blend(m, &o[k], n);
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
            /// Takes `o`'s lanes where `m`, in the first `n` entries of every array
            /// ([`Field::blend`]).
            #[allow(dead_code)]
            #[inline(always)]
            pub(crate) fn blend(&mut self, m: T::M, o: &Self, n: usize) {
                use $crate::model::lanes::Field;
                $( <$ty as Field<T>>::blend(&mut self.$f, m, &o.$f, n); )*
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
            fn blend(&mut self, m: T::M, o: &Self, n: usize) {
                $name::blend(self, m, o, n)
            }
        }
    };
}
pub(crate) use lane_struct;

/// Checks every lane operation against the scalar `f64` operation it stands for, on every
/// ordered pair of `values` four pairs a vector, bit for bit (a NaN result only as a NaN:
/// `f64::signum` returns the canonical NaN, the lanes the operand's), and every mask
/// operation against `bool`s, for [`crate::solver::batch::lane_ops_match_scalar`]. `None`
/// where the CPU has no AVX2 (the lanes never run there).
pub(crate) fn check_against_scalar(values: &[f64]) -> Option<Result<(), String>> {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return Some(unsafe { check_avx2(values) });
    }
    let _ = values;
    None
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn check_avx2(values: &[f64]) -> Result<(), String> {
    let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
    let pairs: Vec<(f64, f64)> = values
        .iter()
        .flat_map(|&x| values.iter().map(move |&y| (x, y)))
        .collect();
    type Unary = (&'static str, fn(V) -> V, fn(f64) -> f64);
    type Binary = (&'static str, fn(V, V) -> V, fn(f64, f64) -> f64);
    type Compare = (&'static str, fn(V, V) -> M, fn(f64, f64) -> bool);
    let unary: [Unary; 7] = [
        ("neg", |a| -a, |x| -x),
        ("abs", V::abs, f64::abs),
        ("signum", V::signum, f64::signum),
        ("map(tanh)", |a| Num::map(a, f64::tanh), f64::tanh),
        ("round_even", V::round_even, f64::round_ties_even),
        ("sin_cos.0", |a| sin_cos(a).0, |x| sin_cos(x).0),
        ("sin_cos.1", |a| sin_cos(a).1, |x| sin_cos(x).1),
    ];
    let binary: [Binary; 5] = [
        ("add", |a, b| a + b, |x, y| x + y),
        ("sub", |a, b| a - b, |x, y| x - y),
        ("mul", |a, b| a * b, |x, y| x * y),
        ("div", |a, b| a / b, |x, y| x / y),
        ("max", V::max, f64::max),
    ];
    let compare: [Compare; 5] = [
        ("lt", V::lt, |x, y| x < y),
        ("le", V::le, |x, y| x <= y),
        ("gt", V::gt, |x, y| x > y),
        ("ge", V::ge, |x, y| x >= y),
        ("is_finite", |a, _| a.is_finite(), |x, _| x.is_finite()),
    ];
    for chunk in pairs.chunks(LANES) {
        let mut xs = [0.0; LANES];
        let mut ys = [0.0; LANES];
        for (l, &(x, y)) in chunk.iter().enumerate() {
            xs[l] = x;
            ys[l] = y;
        }
        let (a, b) = (V::of_array(xs), V::of_array(ys));
        let n = chunk.len();
        for (name, v, s) in unary {
            let r = v(a).to_array();
            if let Some(l) = (0..n).find(|&l| !same(r[l], s(xs[l]))) {
                return Err(format!(
                    "{name}({:e}): lane {:e}, scalar {:e}",
                    xs[l],
                    r[l],
                    s(xs[l])
                ));
            }
        }
        for (name, v, s) in binary {
            let r = v(a, b).to_array();
            if let Some(l) = (0..n).find(|&l| !same(r[l], s(xs[l], ys[l]))) {
                let e = s(xs[l], ys[l]);
                return Err(format!(
                    "{name}({:e}, {:e}): lane {:e}, scalar {e:e}",
                    xs[l], ys[l], r[l]
                ));
            }
        }
        let mut sc = (V::splat(0.5), V::splat(-0.5));
        let m = a.lt(b);
        a.sin_cos_where(m, &mut sc);
        let (sv, cv) = (sc.0.to_array(), sc.1.to_array());
        for l in 0..n {
            let want = if xs[l] < ys[l] {
                sin_cos(xs[l])
            } else {
                (0.5, -0.5)
            };
            if !same(sv[l], want.0) || !same(cv[l], want.1) {
                return Err(format!("sin_cos_where({:e}), lane {l}", xs[l]));
            }
        }
        for (name, v, s) in compare {
            let m = v(a, b);
            if let Some(l) = (0..n).find(|&l| m.get(l) != s(xs[l], ys[l])) {
                return Err(format!(
                    "{name}({:e}, {:e}): lane {}",
                    xs[l],
                    ys[l],
                    m.get(l)
                ));
            }
        }
        // Every mask: select, the lane reads and writes, any, all, and, and_not.
        for bits in 0..1u8 << LANES {
            let m = M(bits);
            let r = V::select(m, a, b).to_array();
            for l in 0..LANES {
                let want = if bits >> l & 1 != 0 { xs[l] } else { ys[l] };
                if !same(r[l], want) || m.get(l) != (bits >> l & 1 != 0) {
                    return Err(format!("select/lane with mask {bits:04b}, lane {l}"));
                }
            }
            let mut w = M::splat(false);
            for l in 0..LANES {
                w.set(l, bits >> l & 1 != 0);
            }
            if w != m || m.any() != (bits != 0) || m.all() != (bits == ALL) {
                return Err(format!("set/any/all with mask {bits:04b}"));
            }
            for other in 0..1u8 << LANES {
                let o = M(other);
                if m.and(o) != M(bits & other) || m.and_not(o) != M(bits & !other) {
                    return Err(format!("and/and_not of {bits:04b} and {other:04b}"));
                }
            }
        }
        // Lane reads and writes of a vector.
        let mut c = a;
        for l in 0..LANES {
            Num::set_lane(&mut c, l, ys[l]);
            if !same(Num::lane(&c, l), ys[l]) || !same(Num::lane(&V::splat(xs[l]), 0), xs[l]) {
                return Err(format!("lane set/get, lane {l}"));
            }
        }
    }
    Ok(())
}
