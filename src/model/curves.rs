//! Degree-8 polynomials in descending powers, and the paper's tables.
//!
//! Table 1 (motor and load torque, SPEC.md section 2) is read as descending powers of the
//! per-unit speed with values in per unit of rated torque: `A0` multiplies `n^8`, `A8` is the
//! constant. Table 2 (rubber coupling) is read the same way in the rubber deflection in
//! **degrees**, giving kN m (torque row) or MN m/rad (stiffness row).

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
#[inline(always)]
fn estrin8<F: Real>(a: [F; 9], x: F, x2: F, x4: F, x8: F) -> F {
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
    (estrin8(a, x, x2, x4, x8), estrin8(da, x, x2, x4, x8))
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
        estrin8(a, x, x2, x4, x8),
        estrin8(da, x, x2, x4, x8),
        estrin8(dda, x, x2, x4, x8),
    )
}

#[inline(always)]
fn powers<F: Real>(x: F) -> (F, F, F) {
    let x2 = x * x;
    let x4 = x2 * x2;
    (x2, x4, x4 * x4)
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
