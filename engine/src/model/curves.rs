//! Degree-8 polynomials in descending powers, and the paper's tables.
//!
//! Table 1 (motor and load torque, SPEC.md section 2) is read as descending powers of the
//! per-unit speed with values in per unit of rated torque: `A0` multiplies `n^8`, `A8` is the
//! constant. Table 2 (rubber coupling) is read the same way in the rubber deflection in
//! **degrees**, giving kN m (torque row) or MN m/rad (stiffness row).

use super::lanes::Num as Lanes;
use super::Real;

/// Coefficients of a polynomial of degree at most 8, descending powers (`c[0]` multiplies
/// `x^8`, `c[8]` is the constant).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Poly8(pub [f64; 9]);

impl Poly8 {
    /// Pads a shorter descending coefficient list with leading zeros.
    ///
    /// Returns `None` when more than nine coefficients are given.
    pub fn from_descending(c: &[f64]) -> Option<Self> {
        if c.len() > 9 || c.is_empty() {
            return None;
        }
        let mut out = [0.0; 9];
        out[9 - c.len()..].copy_from_slice(c);
        Some(Self(out))
    }

    /// Value at `x`.
    pub fn eval(&self, x: f64) -> f64 {
        horner(&self.0, x).0
    }

    /// Value and first derivative at `x`.
    pub fn eval_d(&self, x: f64) -> (f64, f64) {
        horner(&self.0, x)
    }

    /// Every coefficient multiplied by `s`.
    pub fn scaled(&self, s: f64) -> Self {
        Self(self.0.map(|c| c * s))
    }

    /// The coefficients converted to the float type `F`.
    pub fn cast<F: Real>(&self) -> [F; 9] {
        self.0.map(F::c)
    }
}

/// Degree-8 polynomial in ascending coefficients `a[k] x^k`, Estrin's scheme: a tree of
/// independent products instead of Horner's chain of eight dependent multiply-adds, so the
/// integrator's critical path (latency, not throughput) is about half as long.
///
/// Generic over any copyable ring-like type, so that the batched CPU path evaluates the same
/// expression on its SIMD lane vectors (`model::lanes::V`).
#[inline(always)]
pub(crate) fn estrin8<F>(a: &[F; 9], x: F, x2: F, x4: F, x8: F) -> F
where
    F: Copy + std::ops::Add<Output = F> + std::ops::Mul<Output = F>,
{
    let p01 = a[0] + a[1] * x;
    let p23 = a[2] + a[3] * x;
    let p45 = a[4] + a[5] * x;
    let p67 = a[6] + a[7] * x;
    let q0 = p01 + p23 * x2;
    let q1 = p45 + p67 * x2;
    (q0 + q1 * x4) + a[8] * x8
}

/// Ascending coefficients of the polynomial and of its derivative.
#[inline(always)]
fn ascending<F: Real>(c: &[F; 9]) -> ([F; 9], [F; 9]) {
    let a: [F; 9] = std::array::from_fn(|k| c[8 - k]);
    let da = std::array::from_fn(|k| {
        if k < 8 {
            F::c((k + 1) as f64) * a[k + 1]
        } else {
            F::zero()
        }
    });
    (a, da)
}

/// Value and first derivative at `x`, descending coefficients (`c[0]` multiplies `x^8`).
///
/// Evaluated with Estrin's scheme (see [`estrin8`]); agrees with Horner's rule to rounding.
#[inline(always)]
pub fn horner<F: Real>(c: &[F; 9], x: F) -> (F, F) {
    let (x2, x4, x8) = powers(x);
    let (a, da) = ascending(c);
    (estrin8(&a, x, x2, x4, x8), estrin8(&da, x, x2, x4, x8))
}

/// Value, first and second derivative at `x`, descending coefficients.
#[inline(always)]
pub fn horner2<F: Real>(c: &[F; 9], x: F) -> (F, F, F) {
    let (x2, x4, x8) = powers(x);
    let (a, da) = ascending(c);
    let dda = std::array::from_fn(|k| {
        if k < 7 {
            F::c(((k + 1) * (k + 2)) as f64) * a[k + 2]
        } else {
            F::zero()
        }
    });
    (
        estrin8(&a, x, x2, x4, x8),
        estrin8(&da, x, x2, x4, x8),
        estrin8(&dda, x, x2, x4, x8),
    )
}

/// `x^2`, `x^4`, `x^8` for [`estrin8`] (generic like it).
#[inline(always)]
pub(crate) fn powers<F>(x: F) -> (F, F, F)
where
    F: Copy + std::ops::Mul<Output = F>,
{
    let x2 = x * x;
    let x4 = x2 * x2;
    (x2, x4, x4 * x4)
}

super::real::recast_struct! {
/// A [`Poly8`] re-expanded about the centre of its working interval, `x = (n - centre) /
/// half_width`, for evaluation in `f32`.
///
/// Table 1 in powers of `n` on [0, 1.1] sums terms of up to ~2000 p.u. to results of ~0.5 p.u.
/// (a cancellation factor of ~4000), so its `f32` evaluation carries ~2e-4 relative error,
/// enough to shift a run-up by milliseconds. Re-expanded on [-1, 1] the coefficients sum to
/// ~12 p.u. (factor ~20). The re-expansion is exact algebra done in `f64`; both paths use it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shifted<F> {
    /// Descending coefficients in the shifted variable.
    pub c: [F; 9],
    /// Centre of the interval.
    pub center: F,
    /// `1 / half_width`.
    pub inv_half_width: F,
}
}

/// Working interval of the torque curves [p.u. speed] (the speed is clipped to it).
pub const TORQUE_CURVE_RANGE: (f64, f64) = (0.0, 1.1);
/// Interval of the rubber curve's variable [deg]: (-1, 1) is the identity, so the rubber stays
/// in its own powers of the deflection and `T_R(0) = 0` holds exactly (an odd element must not
/// produce torque at zero twist); its cancellation on [0, 2] deg (~250) costs ~1.5e-5 relative
/// in `f32`, well inside the cross-check tolerances.
pub const RUBBER_CURVE_RANGE_DEG: (f64, f64) = (-1.0, 1.0);

impl<F: Real> Shifted<F> {
    /// Re-expands `p` about the centre of `[lo, hi]`.
    pub fn new(p: &Poly8, lo: f64, hi: f64) -> Self {
        let center = 0.5 * (lo + hi);
        let h = 0.5 * (hi - lo);
        // a_i (center + h x)^i = sum_j a_i C(i, j) center^(i-j) h^j x^j, ascending in x.
        let mut asc = [0.0f64; 9];
        for i in 0..9 {
            let a = p.0[8 - i];
            let mut binom = 1.0;
            for (j, slot) in asc.iter_mut().enumerate().take(i + 1) {
                *slot += a * binom * center.powi((i - j) as i32) * h.powi(j as i32);
                binom = binom * (i - j) as f64 / (j + 1) as f64;
            }
        }
        Self {
            c: std::array::from_fn(|k| F::c(asc[8 - k])),
            center: F::c(center),
            inv_half_width: F::c(1.0 / h),
        }
    }

    /// Value and first derivative at `x` (original variable).
    #[inline(always)]
    pub fn eval_d(&self, x: F) -> (F, F) {
        let (p, dp) = horner(&self.c, (x - self.center) * self.inv_half_width);
        (p, dp * self.inv_half_width)
    }

    /// Value, first and second derivative at `x` (original variable).
    #[inline(always)]
    pub fn eval_dd(&self, x: F) -> (F, F, F) {
        let ih = self.inv_half_width;
        let (p, dp, ddp) = horner2(&self.c, (x - self.center) * ih);
        (p, dp * ih, ddp * ih * ih)
    }

    /// Every coefficient rounded to another float type.
    pub fn cast<G: Real>(&self) -> Shifted<G> {
        super::real::Recast::<G>::recast(self)
    }
}

super::lanes::lane_struct! {
    /// A [`Shifted`] curve expanded for the step: its ascending coefficients and those of its
    /// first two derivatives, computed once (by the same operations as [`horner`] and
    /// [`horner2`], which expand them at each call: the same values), on a [`Lanes`] number (one float,
    /// or one curve per lane of a batch).
    pub(crate) struct Poly<T> {
        a: [T; 9],
        da: [T; 9],
        dda: [T; 9],
        center: T,
        ihw: T,
    }
}

impl<F: Real> Poly<F> {
    /// The expansion of `s`.
    pub(crate) fn of(s: &Shifted<F>) -> Self {
        let (a, da) = ascending(&s.c);
        let dda = std::array::from_fn(|k| {
            if k < 7 {
                F::c(((k + 1) * (k + 2)) as f64) * a[k + 2]
            } else {
                F::zero()
            }
        });
        Self {
            a,
            da,
            dda,
            center: s.center,
            ihw: s.inv_half_width,
        }
    }
}

impl<T: Lanes> Poly<T> {
    /// [`Shifted::eval_d`]: value and slope at `x`.
    #[inline(always)]
    pub(crate) fn eval_d(&self, x: T) -> (T, T) {
        let y = (x - self.center) * self.ihw;
        let (y2, y4, y8) = powers(y);
        (
            estrin8(&self.a, y, y2, y4, y8),
            estrin8(&self.da, y, y2, y4, y8) * self.ihw,
        )
    }

    /// [`Shifted::eval_dd`]: value, slope and curvature at `x`.
    #[inline(always)]
    pub(crate) fn eval_dd(&self, x: T) -> (T, T, T) {
        let ih = self.ihw;
        let y = (x - self.center) * ih;
        let (y2, y4, y8) = powers(y);
        (
            estrin8(&self.a, y, y2, y4, y8),
            estrin8(&self.da, y, y2, y4, y8) * ih,
            estrin8(&self.dda, y, y2, y4, y8) * ih * ih,
        )
    }
}

/// Table 1, average motor torque `Tavg(n)` (p.u. torque, p.u. speed).
pub const TABLE1_AVG: Poly8 = Poly8([
    191.4, -748.8, 1162.0, -924.6, 407.1, -98.8, 12.4, -0.400, 0.30,
]);
/// Table 1, amplitude of the oscillating motor torque `Tosc(n)`.
pub const TABLE1_OSC: Poly8 = Poly8([
    20.72, -145.38, 323.81, -336.82, 184.21, -53.19, 7.54, -0.269, 0.25,
]);
/// Table 1, load torque `TL(n)` (speed of the compressor referred to the motor).
pub const TABLE1_LOAD: Poly8 = Poly8([
    61.50, -224.23, 318.75, -218.43, 69.48, -6.17, -0.53, -0.139, 0.07,
]);
/// Table 2, rubber torque in kN m against rubber deflection in degrees.
pub const TABLE2_TORQUE_KNM: Poly8 = Poly8([
    6.07, -45.80, 143.84, -244.99, 246.57, -143.0, 42.0, 5.38, 0.045,
]);
/// Table 2, rubber stiffness in MN m/rad against deflection in degrees (shown in the report
/// only: it is not consistent with the torque row, SPEC.md section 1).
pub const TABLE2_STIFFNESS_MNM: Poly8 = Poly8([
    3.42, -27.69, 91.056, -154.94, 144.71, -72.37, 17.42, -1.217, 0.509,
]);
