//! The gear coupling and the rubber coupling in series (SPEC.md section 1, paper eqs. 6-9).
//!
//! ```text
//! K_eq = K_G K_R / (K_G + K_R)                         [N m/rad]   (eq. 7)
//! C_eq = C_G C_R / (C_G + C_R),  C_G = "rigid" -> C_R  [N m s/rad] (eq. 6)
//! C_R  = K_R_now / (M w_d),  w_d = max(|w_exc|, 2 pi f_floor)       (eqs. 8-9)
//! ```
//!
//! The non-linear rubber of Table 2 is a polynomial `P(x)` in the rubber deflection `x` in
//! degrees, in kN m; the element torque is `T_R(d) = sign(d) (P(|d| deg) - P(0)) 1e3 s` N m
//! (odd, zero at zero, `s` the hardness scale). Gear spring and rubber are composed exactly in
//! series: the rubber share `d` solves `d + T_R(d)/K_G = Delta`.

use super::curves::{Poly, Poly8, Shifted};
use super::lanes::{Mask, Num};
use super::{Real, DEG_PER_RAD};
use num_traits::Float;

/// The rubber element of the coupling.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Rubber {
    /// Linear rubber of stiffness `K_R` (hardness scale already applied).
    Linear {
        /// `K_R` [N m/rad].
        stiffness_nm_per_rad: f64,
    },
    /// Polynomial torque curve (Table 2 or inline), kN m against degrees, descending powers.
    Polynomial {
        /// The curve as given (unscaled).
        torque_knm_vs_deg: Poly8,
        /// Hardness scale multiplying the whole torque curve.
        scale: f64,
        /// Stiffness used by every linear analysis (modes, FRF, `t_cross_s`), scale applied.
        linearised_stiffness_nm_per_rad: f64,
    },
}

/// Gear coupling + rubber coupling in series.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Coupling {
    /// `K_G` [N m/rad].
    pub gear_stiffness_nm_per_rad: f64,
    /// `C_G` [N m s/rad]; `None` is a rigid gear damper (`C_eq = C_R`).
    pub gear_damping_nms_per_rad: Option<f64>,
    /// The rubber element.
    pub rubber: Rubber,
    /// Dynamic magnifier `M` of the rubber grade (SPEC default 2.5).
    pub dynamic_magnifier: f64,
    /// Floor of the damping frequency `f_floor` [Hz].
    pub damping_floor_hz: f64,
}

/// Deflection range [deg] over which the Table 2 fit is trustworthy (SPEC.md section 1).
pub const FIT_RANGE_DEG: f64 = 2.0;

impl Coupling {
    /// Rubber stiffness used by the linear analyses [N m/rad].
    pub fn linear_rubber_stiffness(&self) -> f64 {
        match &self.rubber {
            Rubber::Linear {
                stiffness_nm_per_rad,
            } => *stiffness_nm_per_rad,
            Rubber::Polynomial {
                linearised_stiffness_nm_per_rad,
                ..
            } => *linearised_stiffness_nm_per_rad,
        }
    }

    /// Series stiffness `K_eq` used by the linear analyses [N m/rad].
    pub fn equivalent_stiffness(&self) -> f64 {
        series(
            self.gear_stiffness_nm_per_rad,
            self.linear_rubber_stiffness(),
        )
    }

    /// Equivalent damping `C_eq` of the linear coupling at excitation frequency `w` [rad/s].
    pub fn equivalent_damping(&self, w_rad_s: f64) -> f64 {
        let w_d = w_rad_s
            .abs()
            .max(2.0 * std::f64::consts::PI * self.damping_floor_hz);
        let c_r = self.linear_rubber_stiffness() / (self.dynamic_magnifier * w_d);
        match self.gear_damping_nms_per_rad {
            None => c_r,
            Some(c_g) => series(c_g, c_r),
        }
    }

    /// The rubber torque curve in N m with `P(0)` removed and the scale applied, still a
    /// polynomial in **degrees** (`None` for a linear rubber). [`Coupling::rubber_shifted`]
    /// is its form for the integrator.
    pub fn rubber_poly_nm_vs_deg(&self) -> Option<Poly8> {
        match &self.rubber {
            Rubber::Linear { .. } => None,
            Rubber::Polynomial {
                torque_knm_vs_deg,
                scale,
                ..
            } => {
                let mut p = torque_knm_vs_deg.scaled(1e3 * scale);
                p.0[8] = 0.0;
                Some(p)
            }
        }
    }
}

impl Coupling {
    /// The rubber curve re-expanded on its fit range for the integrator.
    pub fn rubber_shifted<F: Real>(&self) -> Option<Shifted<F>> {
        let (lo, hi) = super::curves::RUBBER_CURVE_RANGE_DEG;
        self.rubber_poly_nm_vs_deg()
            .map(|p| Shifted::new(&p, lo, hi))
    }
}

/// Two springs (or dampers) in series.
pub fn series(a: f64, b: f64) -> f64 {
    a * b / (a + b)
}

/// Torque, tangent stiffness and its derivative of an odd polynomial rubber at deflection
/// `d` [rad]; `poly` in N m against degrees with zero constant term.
#[inline(always)]
pub fn rubber_poly_torque<F: Real>(poly: &Shifted<F>, d: F) -> (F, F, F) {
    rubber_torque(&Poly::of(poly), d)
}

/// [`rubber_poly_torque`] on an expanded curve, one float or a lane per sample (the step's
/// form).
#[inline(always)]
pub(crate) fn rubber_torque<T: Num>(poly: &Poly<T>, d: T) -> (T, T, T) {
    let r2d = T::c(DEG_PER_RAD);
    let x = d.abs() * r2d;
    let (p, dp, ddp) = poly.eval_dd(x);
    let s = T::select(d.lt(T::c(0.0)), T::c(-1.0), T::c(1.0));
    // T(d) = s P(|d| r2d); k = dT/dd = P'(|d| r2d) r2d; dk/dd = s P'' r2d^2.
    (s * p, dp * r2d, s * ddp * r2d * r2d)
}

/// The series solve: the rubber share `d` of a total coupling twist `delta` [rad], from a
/// starting guess `d0` (the previous iterate's share is a good one).
///
/// Newton on `g(d) = d + T_R(d)/K_G - delta`; `g' = 1 + k_R/K_G` stays close to one because the
/// gear is two orders stiffer than the rubber. Once an update is below `sqrt(eps) |d|` the
/// remaining error is of order `eps |d|`, so the torque is carried to the new `d` by its
/// tangent instead of a further evaluation (the error of that is of the same order).
/// Returns `(d, T_R(d), k_R(d), dk_R/dd)`.
#[inline(always)]
pub fn series_solve<F: Real>(poly: &Shifted<F>, k_gear: F, delta: F, d0: F) -> (F, F, F, F) {
    series_solve_n(&Poly::of(poly), k_gear, delta, d0)
}

/// [`series_solve`] on an expanded curve, one float or a lane per sample (the step's form):
/// each lane leaves the iteration where a scalar solve of its own would (a lane that has
/// converged is masked while the others iterate).
#[inline(always)]
pub(crate) fn series_solve_n<T: Num>(poly: &Poly<T>, k_gear: T, delta: T, d0: T) -> (T, T, T, T) {
    let small = T::splat(<T::S as Float>::epsilon().sqrt());
    let tiny = T::c(1e-15);
    let one = T::c(1.0);
    let mut d = d0;
    let (mut t, mut k, mut dk) = rubber_torque(poly, d);
    let mut active = T::M::splat(true);
    for _ in 0..16 {
        let g = d + t / k_gear - delta;
        let dd = g / (one + k / k_gear);
        d = T::select(active, d - dd, d);
        let done = active.and(dd.abs().le(small * d.abs() + tiny));
        t = T::select(done, t - k * dd, t);
        k = T::select(done, k - dk * dd, k);
        active = active.and_not(done);
        if !active.any() {
            break;
        }
        let (t2, k2, dk2) = rubber_torque(poly, d);
        t = T::select(active, t2, t);
        k = T::select(active, k2, k);
        dk = T::select(active, dk2, dk);
    }
    (d, t, k, dk)
}
