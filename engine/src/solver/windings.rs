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
//! # The stator's connection: supplied (in delta or star), shorted, open
//!
//! The events of SPEC.md 9.3 switch the stator between four connections, each with its own
//! constants ([`WindConsts`], formed per lane when the connection changes):
//! - **supplied**: the source's voltage (at a dip's retained share, with its phase jump)
//!   behind the source impedance, which is in the stator's resistance and leakage;
//! - **shorted** (a bolted fault at the terminals): zero terminal voltage, the machine's own
//!   stator resistance and leakage;
//! - **supplied in star** (a star-delta starter's first stage): the same with the source at
//!   `1/sqrt(3)` of its voltage, 30 deg behind, behind a third of its impedance, in the
//!   machine's frame of its running delta ([`crate::model::machine::STAR_STAGE`]); the
//!   observer's line current and terminal voltage are transformed back
//!   ([`WindConsts`]' `i_c`, `i_s`, `v_scale`);
//! - **open** (the source disconnected, a fault cleared): no stator current. The stator rows
//!   of the flux equations become the constraint `i_s = (L^-1 psi)_s = 0` (row 0 of each
//!   axis's matrix is then `L^-1`'s row 0, its right-hand side zero, and the speed voltages
//!   drop out), so the same solve gives the rotor fluxes' decay and the stator flux they
//!   leave; the terminal voltage is the machine's residual voltage,
//!   `dpsi_s/dt -+ w_r psi_(q, d)`.
//!
//! At a switching the currents of the inductors that stay in the circuit are continuous:
//! from supplied to shorted the stator current stays and the stator flux loses the source
//! inductance's share (and gains it back the other way); on opening the stator current drops
//! to zero with the rotor fluxes unchanged (constant flux linkage of the closed rotor
//! circuits), so the stator flux is what the rotor currents alone give ([`switch_state`]).
//!
//! Every function here is generic on [`ln::Num`]: the scalar path runs it on one float, the
//! batched one on lanes, with the same operations in the same order.

use crate::model::lanes::{self as ln, lane_struct};
use crate::model::params::{switch, WindingParams, AXIS_WINDINGS};
use crate::model::Real;

const W: usize = AXIS_WINDINGS;
const W2: usize = AXIS_WINDINGS * AXIS_WINDINGS;
/// Fluxes of both axes (d windings, then q).
pub(super) const FLUXES: usize = 2 * AXIS_WINDINGS;

lane_struct! {
    /// A sample's winding values that the step reads every step (the rest stays in
    /// [`WindingParams`]).
    pub(super) struct WindValues<T> {
        pp: T,
        k_te: T,
        pub(super) w_e: T,
        open_d: [T; W],
        open_q: [T; W],
    }
}

impl<F: Real> WindValues<F> {
    /// The values of `w`.
    pub(super) fn of(w: &WindingParams<F>) -> Self {
        Self {
            pp: w.pole_pairs,
            k_te: F::c(1.5) * w.pole_pairs,
            w_e: w.w_supply,
            open_d: w.open_d,
            open_q: w.open_q,
        }
    }
}

/// How the stator is connected and the field excited now (a lane's side: it changes at the
/// events' switchings and at the field's application).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Connection<F> {
    /// `switch::SUPPLIED`, `SHORTED` or `OPEN`, with the flag `switch::STAR_STAGE` in a
    /// star-delta starter's star stage.
    pub(super) mode: u32,
    /// The source voltage's scale and phase shift [rad] when supplied.
    pub(super) scale: F,
    pub(super) jump: F,
    /// The field on its exciter.
    pub(super) field_on: bool,
}

impl<F: Real> Connection<F> {
    /// Supplied at full voltage (in star with a star-delta starter), the field on its
    /// discharge resistor: the start of `w`'s run.
    pub(super) fn start(w: &WindingParams<F>) -> Self {
        Self {
            mode: w.start_mode,
            scale: F::one(),
            jump: F::zero(),
            field_on: false,
        }
    }
}

lane_struct! {
    /// Per-step constants of the flux solve for the connection in use: they change with the
    /// step, the stator's connection and the field's resistance (its discharge resistor
    /// during the run-up, its own once on the exciter).
    pub(super) struct WindConsts<T> {
        /// `L^-1` of the connection (with or without the source inductance), row-major.
        l_inv_d: [T; W2],
        l_inv_q: [T; W2],
        /// `A_d^-1`, `A_q^-1`, row-major.
        ad_inv: [T; W2],
        aq_inv: [T; W2],
        /// The resistances in use.
        r_d: [T; W],
        r_q: [T; W],
        /// Row 0 of `L^-1 A^-1` per axis: the stator current of a right-hand side.
        rho_d: [T; W],
        rho_q: [T; W],
        /// `h = dt/2`.
        h: T,
        /// The source voltage at the supply angle 0 (its scale and phase shift applied), and
        /// `h` times it (zero unless supplied).
        vr: T,
        vi: T,
        hvr: T,
        hvi: T,
        /// The source impedance in the circuit (zero unless supplied).
        r_src: T,
        l_src: T,
        /// 1 where the stator rows are flux equations (supplied, shorted), 0 where they are
        /// the open stator's constraint `i_s = 0`.
        closed: T,
        /// The line current from the state's stator current, `(i_c - j i_s)`-rotation and
        /// scale, and the terminal voltage's scale: `1/sqrt(3)` ahead by 30 deg and
        /// `sqrt(3)` in the star stage, supplied, shorted or open
        /// ([`crate::model::machine::STAR_STAGE`]), else 1, 0, 1.
        i_c: T,
        i_s: T,
        v_scale: T,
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
    /// The constants of `w` at `h = dt/2` for the connection `cn`.
    pub(super) fn new(w: &WindingParams<F>, h: F, cn: &Connection<F>) -> Self {
        let zero = F::zero();
        let base = cn.mode & switch::BASE;
        let stage_star = cn.mode & switch::STAR_STAGE != 0;
        let supplied = base == switch::SUPPLIED;
        let star = supplied && stage_star;
        let closed = base != switch::OPEN;
        let stage = crate::model::machine::STAR_STAGE;
        let mut r_d = w.r_d;
        let mut r_q = w.r_q;
        // The source impedance in the circuit: a third of it in a star stage.
        let (r_src, l_src) = if star {
            let k = F::c(stage.impedance_scale);
            (k * w.source_resistance, k * w.source_inductance)
        } else if supplied {
            (w.source_resistance, w.source_inductance)
        } else {
            (zero, zero)
        };
        let (l_inv_d, l_inv_q) = if star {
            r_d[0] = r_d[0] - w.source_resistance + r_src;
            r_q[0] = r_q[0] - w.source_resistance + r_src;
            (w.l_inv_sd, w.l_inv_sq)
        } else if supplied {
            (w.l_inv_d, w.l_inv_q)
        } else {
            r_d[0] = r_d[0] - w.source_resistance;
            r_q[0] = r_q[0] - w.source_resistance;
            (w.l_inv_md, w.l_inv_mq)
        };
        if w.has_field && cn.field_on {
            r_d[1] = w.field_resistance;
        }
        let a = |r: &[F; W], l_inv: &[F; W2]| -> [F; W2] {
            std::array::from_fn(|k| {
                let (i, j) = (k / W, k % W);
                if i == 0 && !closed {
                    // The open stator's constraint: its current is zero.
                    l_inv[k]
                } else {
                    let id = if i == j { F::one() } else { zero };
                    id + h * r[i] * l_inv[k]
                }
            })
        };
        let ad_inv = inv3(&a(&r_d, &l_inv_d));
        let aq_inv = inv3(&a(&r_q, &l_inv_q));
        let rho = |l_inv: &[F; W2], a_inv: &[F; W2]| -> [F; W] {
            std::array::from_fn(|j| (0..W).fold(zero, |s, i| s + l_inv[i] * a_inv[i * W + j]))
        };
        let (vr, vi) = if star {
            let v = w.source_voltage * cn.scale * F::c(stage.voltage_scale);
            let (sj, cj) = (cn.jump + F::c(stage.phase_shift_rad)).sin_cos();
            (v * cj, v * sj)
        } else if supplied {
            let v = w.source_voltage * cn.scale;
            let (sj, cj) = cn.jump.sin_cos();
            (v * cj, v * sj)
        } else {
            (zero, zero)
        };
        let (i_c, i_s, v_scale) = if stage_star {
            // The line current: 1/sqrt(3) of the state's, 30 deg ahead.
            let k = F::c(stage.voltage_scale);
            let (s, c) = F::c(-stage.phase_shift_rad).sin_cos();
            (k * c, k * s, F::one() / k)
        } else {
            (F::one(), zero, F::one())
        };
        Self {
            l_inv_d,
            l_inv_q,
            ad_inv,
            aq_inv,
            r_d,
            r_q,
            rho_d: rho(&l_inv_d, &ad_inv),
            rho_q: rho(&l_inv_q, &aq_inv),
            h,
            vr,
            vi,
            hvr: h * vr,
            hvi: h * vi,
            r_src,
            l_src,
            closed: if closed { F::one() } else { zero },
            i_c,
            i_s,
            v_scale,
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

/// [`Pre`] of the state `s` with the constants `k` (the open stator's rows: zero).
#[inline(always)]
pub(super) fn pre<T: ln::Num>(k: &WindConsts<T>, s: &WindState<T>) -> Pre<T> {
    let h = k.h;
    let mut bd: [T; W] = std::array::from_fn(|i| s.psi[i] + h * s.f[i]);
    bd[0] = bd[0] * k.closed;
    bd[1] = bd[1] + h * s.v_f;
    let mut bq: [T; W] = std::array::from_fn(|i| s.psi[W + i] + h * s.f[W + i]);
    bq[0] = bq[0] * k.closed;
    Pre {
        a: mul3(&k.ad_inv, &bd),
        b: mul3(&k.aq_inv, &bq),
        id: dot3(&k.rho_d, &bd),
        iq: dot3(&k.rho_q, &bq),
    }
}

/// The source voltage in the rotor's frame at the supply angle's sine and cosine `(s, c)`
/// (`h` times it with `hv`).
#[inline(always)]
fn source<T: ln::Num>(k: &WindConsts<T>, (s, c): (T, T), hv: bool) -> (T, T) {
    let (vr, vi) = if hv { (k.hvr, k.hvi) } else { (k.vr, k.vi) };
    (vr * c - vi * s, vr * s + vi * c)
}

/// The stator's fluxes and currents at the step's end for the motor speed `w1` and the
/// supply angle's sine and cosine `sc`: `(psi_d0, psi_q0, i_d0, i_q0, c = h p w1, 1/det,
/// h v_d, h v_q)`.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn stator<T: ln::Num>(
    v: &WindValues<T>,
    k: &WindConsts<T>,
    pre: &Pre<T>,
    w1: T,
    sc: (T, T),
) -> (T, T, T, T, T, T, T, T) {
    let one = T::c(1.0);
    let cw = k.h * v.pp * w1 * k.closed;
    let (hvd, hvq) = source(k, sc, true);
    let (al, be) = (k.ad_inv[0], k.aq_inv[0]);
    let (gd, gq) = (k.rho_d[0], k.rho_q[0]);
    let a0 = pre.a[0] + hvd * al;
    let b0 = pre.b[0] + hvq * be;
    let inv_det = one / (one + cw * cw * al * be);
    let pd = (a0 + cw * al * b0) * inv_det;
    let pq = (b0 - cw * be * a0) * inv_det;
    let id = pre.id + gd * (hvd + cw * pq);
    let iq = pre.iq + gq * (hvq - cw * pd);
    (pd, pq, id, iq, cw, inv_det, hvd, hvq)
}

/// The air-gap torque `T_e = 3/2 p (psi_d i_q - psi_q i_d)` at the fluxes that the iterate
/// `x_0` gives (module docs), and its derivative in `x_0`: the motor speed `w1` moves with
/// `g x_0`, the supply angle with `-p b x_0` (`pb` = `p b`), which turns the source voltage
/// `(v_d, v_q)` at the rate `(pb v_q, -pb v_d)`.
#[inline(always)]
pub(super) fn torque<T: ln::Num>(
    v: &WindValues<T>,
    k: &WindConsts<T>,
    pre: &Pre<T>,
    w1: T,
    sc: (T, T),
    (pb, g): (T, T),
) -> (T, T) {
    let (pd, pq, id, iq, cw, inv_det, hvd, hvq) = stator(v, k, pre, w1, sc);
    let te = v.k_te * (pd * iq - pq * id);
    let (al, be) = (k.ad_inv[0], k.aq_inv[0]);
    let (gd, gq) = (k.rho_d[0], k.rho_q[0]);
    let dc = k.h * v.pp * g * k.closed;
    let dvd = hvq * pb;
    let dvq = -(hvd * pb);
    let u = al * dvd + dc * al * pq;
    let w = be * dvq - dc * be * pd;
    let dpd = (u + cw * al * w) * inv_det;
    let dpq = (w - cw * be * u) * inv_det;
    let did = gd * (dvd + dc * pq + cw * dpq);
    let diq = gq * (dvq - dc * pd - cw * dpd);
    let dte = v.k_te * (dpd * iq + pd * diq - dpq * id - pq * did);
    (te, dte)
}

/// What the observer reads of the windings at a step's end.
#[derive(Clone, Copy)]
pub(super) struct WindOut<T> {
    /// Air-gap torque [N m] and its rate [N m/s].
    pub(super) te: T,
    pub(super) te_rate: T,
    /// Line current, d and q [A] (the stator current but in a star stage).
    pub(super) id: T,
    pub(super) iq: T,
    /// Terminal (phase) voltage, d and q [V] (its magnitude is what is read).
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
/// supply angle `sc`, the field voltage `v_f` and the connection of `k`, and the observer's
/// values there. With the stator open its rows of `f` are not used (the constraint replaces
/// them); its terminal voltage is then `open . f_r -+ w_r psi` (module docs).
#[inline(always)]
pub(super) fn rates<T: ln::Num>(
    v: &WindValues<T>,
    k: &WindConsts<T>,
    psi: &[T; FLUXES],
    v_f: T,
    w: T,
    sc: (T, T),
) -> ([T; FLUXES], WindOut<T>) {
    let one = T::c(1.0);
    let pd: [T; W] = std::array::from_fn(|i| psi[i]);
    let pq: [T; W] = std::array::from_fn(|i| psi[W + i]);
    let i_d = mul3(&k.l_inv_d, &pd);
    let i_q = mul3(&k.l_inv_q, &pq);
    let wr = v.pp * w;
    let (vsd, vsq) = source(k, sc, false);
    let mut f = [T::c(0.0); FLUXES];
    for i in 0..W {
        f[i] = -(k.r_d[i] * i_d[i]);
        f[W + i] = -(k.r_q[i] * i_q[i]);
    }
    f[0] = f[0] + (vsd + wr * pq[0]);
    f[1] = f[1] + v_f;
    f[W] = f[W] + (vsq - wr * pd[0]);
    let fd: [T; W] = std::array::from_fn(|i| f[i]);
    let fq: [T; W] = std::array::from_fn(|i| f[W + i]);
    let did = dot3(&k.l_inv_d[..W], &fd) * k.closed;
    let diq = dot3(&k.l_inv_q[..W], &fq) * k.closed;
    let (id, iq) = (i_d[0], i_q[0]);
    let open = one - k.closed;
    let vd =
        vsd - k.r_src * id - k.l_src * (did - wr * iq) + open * (dot3(&v.open_d, &fd) - wr * pq[0]);
    let vq =
        vsq - k.r_src * iq - k.l_src * (diq + wr * id) + open * (dot3(&v.open_q, &fq) + wr * pd[0]);
    let out = WindOut {
        te: v.k_te * (pd[0] * iq - pq[0] * id),
        te_rate: v.k_te * (fd[0] * iq + pd[0] * diq - fq[0] * id - pq[0] * did) * k.closed,
        id: k.i_c * id - k.i_s * iq,
        iq: k.i_s * id + k.i_c * iq,
        vd: k.v_scale * vd,
        vq: k.v_scale * vq,
    };
    (f, out)
}

/// The fluxes at the step's end for the accepted motor speed `w1` and supply angle `sc`
/// (the exact solve of the module docs), with their rates and the observer's values.
#[inline(always)]
pub(super) fn accept<T: ln::Num>(
    v: &WindValues<T>,
    k: &WindConsts<T>,
    pre: &Pre<T>,
    v_f: T,
    w1: T,
    sc: (T, T),
) -> ([T; FLUXES], [T; FLUXES], WindOut<T>) {
    let (pd, pq, _, _, cw, _, hvd, hvq) = stator(v, k, pre, w1, sc);
    let mut psi = [T::c(0.0); FLUXES];
    for i in 0..W {
        let al = k.ad_inv[i * W];
        let be = k.aq_inv[i * W];
        psi[i] = pre.a[i] + hvd * al + cw * pq * al;
        psi[W + i] = pre.b[i] + hvq * be - cw * pd * be;
    }
    let (f, out) = rates(v, k, &psi, v_f, w1, sc);
    (psi, f, out)
}

/// A lane's windings across a switching from the constants `old` to `new` (module docs): the
/// stator fluxes that keep the inductor currents continuous, then every flux rate anew at
/// speed `w` and supply angle `sc`.
pub(super) fn switch_state<F: Real>(
    v: &WindValues<F>,
    (old, new): (&WindConsts<F>, &WindConsts<F>),
    s: &mut WindState<F>,
    w: F,
    sc: (F, F),
) {
    for (off, l_inv, open) in [(0, &old.l_inv_d, &v.open_d), (W, &old.l_inv_q, &v.open_q)] {
        let psi: [F; W] = std::array::from_fn(|i| s.psi[off + i]);
        if new.closed == F::zero() {
            s.psi[off] = dot3(open, &psi);
        } else {
            // From an open stator the current is zero and nothing changes.
            let i_s = dot3(&l_inv[..W], &psi) * old.closed;
            s.psi[off] = s.psi[off] + (new.l_src - old.l_src) * i_s;
        }
    }
    s.f = rates(v, new, &s.psi, s.v_f, w, sc).0;
}
