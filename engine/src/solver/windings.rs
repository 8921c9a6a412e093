//! A motor modelled by its windings in the train's step (SPEC.md 9.1, 9.4): the fluxes
//! integrated by the trapezoidal rule together with the train's Newmark step, in one Newton
//! iteration on the joint residual.
//!
//! # The fluxes as a function of the motor's acceleration
//!
//! In the rotor's frame the fluxes obey `dpsi/dt = v(delta) - R L^-1 psi + p w J psi`
//! (`J` the speed voltages between the two stator rows, `delta` the supply's angle from the
//! rotor's d axis, `w` the motor speed, `p` the pole pairs). Over a step of `dt = 2h` the
//! trapezoidal rule gives, with the step's end values `w_1`, `delta_1`,
//!
//! ```text
//! (I + h R L^-1 - h p w_1 J) psi_1 = psi_0 + h f_0 + h v(delta_1)
//! ```
//!
//! which is linear in `psi_1`. The train's Newton iterates on the node accelerations `x`;
//! `w_1 = v_pred + g x_0` and `delta_1 = delta_pred - p b x_0` depend on the motor node's
//! `x_0` only. So for each iterate the fluxes are solved exactly, and the air-gap torque
//! `T_e(psi_1(x_0))` and its derivative in `x_0` enter the motor node's row as the curves'
//! `T_m` does: the fluxes are eliminated onto that row (the Schur complement of
//! [`crate::model::machine::RigidStart`], solved exactly here because the flux rows are
//! linear), and the converged step solves the joint residual of fluxes and train.
//!
//! The solve is cheap because the axes couple only through the two stator rows: with
//! `A_d = I + h R_d L_d^-1`, `A_q` likewise (constant over a step: [`WindConsts`]), `alpha`
//! and `beta` the first columns of their inverses and `c = h p w_1`,
//! `psi_d = A_d^-1 rhs_d + c psi_q0 alpha`, `psi_q = A_q^-1 rhs_q - c psi_d0 beta`, and the
//! two stator fluxes solve a 2x2 system of determinant `1 + c^2 alpha_0 beta_0`. The
//! torque needs only the stator's fluxes and currents, so an evaluation costs about forty
//! operations; the whole flux vector is formed once a step, at acceptance ([`accept`]).
//!
//! Every function here is generic on [`ln::Num`]: the scalar path runs it on one float, the
//! batched one on lanes, with the same operations in the same order.

use crate::model::lanes::{self as ln, lane_struct};
use crate::model::params::{WindingParams, AXIS_WINDINGS};
use crate::model::Real;

const W: usize = AXIS_WINDINGS;
const W2: usize = AXIS_WINDINGS * AXIS_WINDINGS;
/// Fluxes of both axes (d windings, then q).
pub(super) const FLUXES: usize = 2 * AXIS_WINDINGS;

lane_struct! {
    /// A sample's winding values that the step reads (the rest stays in
    /// [`WindingParams`]).
    pub(super) struct WindValues<T> {
        l_inv_d: [T; W2],
        l_inv_q: [T; W2],
        v_src: T,
        pp: T,
        k_te: T,
        pub(super) w_e: T,
        r_src: T,
        l_src: T,
    }
}

impl<F: Real> WindValues<F> {
    /// The values of `w`.
    pub(super) fn of(w: &WindingParams<F>) -> Self {
        Self {
            l_inv_d: w.l_inv_d,
            l_inv_q: w.l_inv_q,
            v_src: w.source_voltage,
            pp: w.pole_pairs,
            k_te: F::c(1.5) * w.pole_pairs,
            w_e: w.w_supply,
            r_src: w.source_resistance,
            l_src: w.source_inductance,
        }
    }
}

lane_struct! {
    /// Per-step constants of the flux solve: they change with the step and with the field's
    /// resistance (its discharge resistor during the run-up, its own once on the exciter).
    pub(super) struct WindConsts<T> {
        /// `A_d^-1`, `A_q^-1`, row-major.
        ad_inv: [T; W2],
        aq_inv: [T; W2],
        /// The resistances in use.
        r_d: [T; W],
        r_q: [T; W],
        /// Row 0 of `L^-1 A^-1` per axis: the stator current of a right-hand side.
        rho_d: [T; W],
        rho_q: [T; W],
        /// `h = dt/2` and `h V`.
        h: T,
        hv: T,
    }
}

/// The inverse of the 3x3 matrix `m` (row-major), by cofactors.
fn inv3<F: Real>(m: &[F; W2]) -> [F; W2] {
    let c = |r: usize, k: usize| m[r * W + k];
    let cof = [
        c(1, 1) * c(2, 2) - c(1, 2) * c(2, 1),
        c(1, 2) * c(2, 0) - c(1, 0) * c(2, 2),
        c(1, 0) * c(2, 1) - c(1, 1) * c(2, 0),
        c(0, 2) * c(2, 1) - c(0, 1) * c(2, 2),
        c(0, 0) * c(2, 2) - c(0, 2) * c(2, 0),
        c(0, 1) * c(2, 0) - c(0, 0) * c(2, 1),
        c(0, 1) * c(1, 2) - c(0, 2) * c(1, 1),
        c(0, 2) * c(1, 0) - c(0, 0) * c(1, 2),
        c(0, 0) * c(1, 1) - c(0, 1) * c(1, 0),
    ];
    let det = c(0, 0) * cof[0] + c(0, 1) * cof[1] + c(0, 2) * cof[2];
    let inv = F::one() / det;
    // inverse = adjugate / det, the adjugate the transposed cofactor matrix.
    std::array::from_fn(|k| cof[(k % W) * W + k / W] * inv)
}

impl<F: Real> WindConsts<F> {
    /// The constants of `w` at `h = dt/2`, the field on its exciter (`field_on`) or on its
    /// discharge resistor.
    pub(super) fn new(w: &WindingParams<F>, h: F, field_on: bool) -> Self {
        let mut r_d = w.r_d;
        if w.has_field && field_on {
            r_d[1] = w.field_resistance;
        }
        let a = |r: &[F; W], l_inv: &[F; W2]| -> [F; W2] {
            std::array::from_fn(|k| {
                let (i, j) = (k / W, k % W);
                let id = if i == j { F::one() } else { F::zero() };
                id + h * r[i] * l_inv[k]
            })
        };
        let ad_inv = inv3(&a(&r_d, &w.l_inv_d));
        let aq_inv = inv3(&a(&w.r_q, &w.l_inv_q));
        let rho = |l_inv: &[F; W2], a_inv: &[F; W2]| -> [F; W] {
            std::array::from_fn(|j| (0..W).fold(F::zero(), |s, i| s + l_inv[i] * a_inv[i * W + j]))
        };
        Self {
            ad_inv,
            aq_inv,
            r_d,
            r_q: w.r_q,
            rho_d: rho(&w.l_inv_d, &ad_inv),
            rho_q: rho(&w.l_inv_q, &aq_inv),
            h,
            hv: h * w.source_voltage,
        }
    }
}

lane_struct! {
    /// The windings' integrated state: the fluxes (d windings, then q), their rates at the
    /// last accepted step, the field voltage in use, and the supply's phase `w_e t + a_on`
    /// (wrapped: it gives the phase currents).
    pub(super) struct WindState<T> {
        pub(super) psi: [T; FLUXES],
        pub(super) f: [T; FLUXES],
        pub(super) v_f: T,
        pub(super) theta_s: T,
    }
}

/// The part of the flux solve that the step's start fixes: `A^-1 (psi_0 + h f_0 + h v_f)`
/// per axis and its stator currents (everything but the supply's and the speed's terms).
#[derive(Clone, Copy)]
pub(super) struct Pre<T> {
    a: [T; W],
    b: [T; W],
    id: T,
    iq: T,
}

impl<T: ln::Num> Pre<T> {
    /// Zero (the curves model: unused).
    #[inline(always)]
    pub(super) fn zero() -> Self {
        let z = T::c(0.0);
        Self {
            a: [z; W],
            b: [z; W],
            id: z,
            iq: z,
        }
    }
}

/// `m x` for a row-major 3x3 `m`.
#[inline(always)]
fn mul3<T: ln::Num>(m: &[T; W2], x: &[T; W]) -> [T; W] {
    std::array::from_fn(|i| m[i * W] * x[0] + m[i * W + 1] * x[1] + m[i * W + 2] * x[2])
}

/// `r . x`.
#[inline(always)]
fn dot3<T: ln::Num>(r: &[T], x: &[T; W]) -> T {
    r[0] * x[0] + r[1] * x[1] + r[2] * x[2]
}

/// [`Pre`] of the state `s` with the constants `k`.
#[inline(always)]
pub(super) fn pre<T: ln::Num>(k: &WindConsts<T>, s: &WindState<T>) -> Pre<T> {
    let h = k.h;
    let mut bd: [T; W] = std::array::from_fn(|i| s.psi[i] + h * s.f[i]);
    bd[1] = bd[1] + h * s.v_f;
    let bq: [T; W] = std::array::from_fn(|i| s.psi[W + i] + h * s.f[W + i]);
    Pre {
        a: mul3(&k.ad_inv, &bd),
        b: mul3(&k.aq_inv, &bq),
        id: dot3(&k.rho_d, &bd),
        iq: dot3(&k.rho_q, &bq),
    }
}

/// The stator's fluxes and currents at the step's end for the motor speed `w1` and the
/// supply angle's sine and cosine `(s, c)`: `(psi_d0, psi_q0, i_d0, i_q0, c = h p w1,
/// 1/det)`.
#[inline(always)]
fn stator<T: ln::Num>(
    v: &WindValues<T>,
    k: &WindConsts<T>,
    pre: &Pre<T>,
    w1: T,
    (s, c): (T, T),
) -> (T, T, T, T, T, T) {
    let one = T::c(1.0);
    let cw = k.h * v.pp * w1;
    let (al, be) = (k.ad_inv[0], k.aq_inv[0]);
    let (gd, gq) = (k.rho_d[0], k.rho_q[0]);
    let a0 = pre.a[0] + k.hv * c * al;
    let b0 = pre.b[0] + k.hv * s * be;
    let inv_det = one / (one + cw * cw * al * be);
    let pd = (a0 + cw * al * b0) * inv_det;
    let pq = (b0 - cw * be * a0) * inv_det;
    let id = pre.id + gd * (k.hv * c + cw * pq);
    let iq = pre.iq + gq * (k.hv * s - cw * pd);
    (pd, pq, id, iq, cw, inv_det)
}

/// The air-gap torque `T_e = 3/2 p (psi_d i_q - psi_q i_d)` at the fluxes that the iterate
/// `x_0` gives (module docs), and its derivative in `x_0`: the motor speed `w1` moves with
/// `g x_0`, the supply angle `(s, c)` with `-p b x_0` (`pb` = `p b`).
#[inline(always)]
pub(super) fn torque<T: ln::Num>(
    v: &WindValues<T>,
    k: &WindConsts<T>,
    pre: &Pre<T>,
    w1: T,
    (s, c): (T, T),
    (pb, g): (T, T),
) -> (T, T) {
    let (pd, pq, id, iq, cw, inv_det) = stator(v, k, pre, w1, (s, c));
    let te = v.k_te * (pd * iq - pq * id);
    let (al, be) = (k.ad_inv[0], k.aq_inv[0]);
    let (gd, gq) = (k.rho_d[0], k.rho_q[0]);
    let dc = k.h * v.pp * g;
    let dcos = s * pb;
    let dsin = -(c * pb);
    let u = k.hv * al * dcos + dc * al * pq;
    let w = k.hv * be * dsin - dc * be * pd;
    let dpd = (u + cw * al * w) * inv_det;
    let dpq = (w - cw * be * u) * inv_det;
    let did = gd * (k.hv * dcos + dc * pq + cw * dpq);
    let diq = gq * (k.hv * dsin - dc * pd - cw * dpd);
    let dte = v.k_te * (dpd * iq + pd * diq - dpq * id - pq * did);
    (te, dte)
}

/// What the observer reads of the windings at a step's end.
#[derive(Clone, Copy)]
pub(super) struct WindOut<T> {
    /// Air-gap torque [N m] and its rate [N m/s].
    pub(super) te: T,
    pub(super) te_rate: T,
    /// Stator current, d and q [A].
    pub(super) id: T,
    pub(super) iq: T,
    /// Terminal voltage, d and q [V].
    pub(super) vd: T,
    pub(super) vq: T,
}

impl<T: ln::Num> WindOut<T> {
    /// Zero (the curves model: unused).
    #[inline(always)]
    pub(super) fn zero() -> Self {
        let z = T::c(0.0);
        Self {
            te: z,
            te_rate: z,
            id: z,
            iq: z,
            vd: z,
            vq: z,
        }
    }
}

/// The flux rates `f = v - R L^-1 psi + p w J psi` of the fluxes `psi` at speed `w` and
/// supply angle `(s, c)`, the field voltage `v_f` and the resistances of `k`, and the
/// observer's values there.
#[inline(always)]
pub(super) fn rates<T: ln::Num>(
    v: &WindValues<T>,
    k: &WindConsts<T>,
    psi: &[T; FLUXES],
    v_f: T,
    w: T,
    (s, c): (T, T),
) -> ([T; FLUXES], WindOut<T>) {
    let pd: [T; W] = std::array::from_fn(|i| psi[i]);
    let pq: [T; W] = std::array::from_fn(|i| psi[W + i]);
    let i_d = mul3(&v.l_inv_d, &pd);
    let i_q = mul3(&v.l_inv_q, &pq);
    let wr = v.pp * w;
    let mut f = [T::c(0.0); FLUXES];
    for i in 0..W {
        f[i] = -(k.r_d[i] * i_d[i]);
        f[W + i] = -(k.r_q[i] * i_q[i]);
    }
    f[0] = f[0] + (v.v_src * c + wr * pq[0]);
    f[1] = f[1] + v_f;
    f[W] = f[W] + (v.v_src * s - wr * pd[0]);
    let fd: [T; W] = std::array::from_fn(|i| f[i]);
    let fq: [T; W] = std::array::from_fn(|i| f[W + i]);
    let did = dot3(&v.l_inv_d[..W], &fd);
    let diq = dot3(&v.l_inv_q[..W], &fq);
    let (id, iq) = (i_d[0], i_q[0]);
    let out = WindOut {
        te: v.k_te * (pd[0] * iq - pq[0] * id),
        te_rate: v.k_te * (fd[0] * iq + pd[0] * diq - fq[0] * id - pq[0] * did),
        id,
        iq,
        vd: v.v_src * c - v.r_src * id - v.l_src * (did - wr * iq),
        vq: v.v_src * s - v.r_src * iq - v.l_src * (diq + wr * id),
    };
    (f, out)
}

/// The fluxes at the step's end for the accepted motor speed `w1` and supply angle `(s, c)`
/// (the exact solve of the module docs), with their rates and the observer's values.
#[inline(always)]
pub(super) fn accept<T: ln::Num>(
    v: &WindValues<T>,
    k: &WindConsts<T>,
    pre: &Pre<T>,
    v_f: T,
    w1: T,
    (s, c): (T, T),
) -> ([T; FLUXES], [T; FLUXES], WindOut<T>) {
    let (pd, pq, _, _, cw, _) = stator(v, k, pre, w1, (s, c));
    let mut psi = [T::c(0.0); FLUXES];
    for i in 0..W {
        let al = k.ad_inv[i * W];
        let be = k.aq_inv[i * W];
        psi[i] = pre.a[i] + k.hv * c * al + cw * pq * al;
        psi[W + i] = pre.b[i] + k.hv * s * be - cw * pd * be;
    }
    let (f, out) = rates(v, k, &psi, v_f, w1, (s, c));
    (psi, f, out)
}

/// The flux rates of lane `l` after the field's application (its resistance `k`'s, its
/// voltage `v_f`): the field row of `f` anew.
pub(super) fn field_rate<F: Real>(
    v: &WindValues<F>,
    k: &WindConsts<F>,
    psi: &[F; FLUXES],
    f: &mut [F; FLUXES],
    v_f: F,
) {
    let i_f = (0..W).fold(F::zero(), |s, j| s + v.l_inv_d[W + j] * psi[j]);
    f[1] = -(k.r_d[1] * i_f) + v_f;
}
