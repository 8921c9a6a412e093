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
//! # The fluxes' increments
//!
//! `A = I + h R L^-1` is near the identity: over a step its rotor entries differ from 1 by
//! `h/T`, 8e-6 for the field of `sync-dol-start` (`T'_d0 = 5 s`, 41 us substeps). Rounded to
//! `f32`, `A^-1 rhs` carries a relative error of 6e-8 in each entry, a change of the field's
//! resistance by about 1 % that acts at every step. The fluxes are therefore advanced by
//! their increment, formed from small terms only: with `c = rhs - psi_0` (`h f_0`, the field
//! voltage; the open or faulted stator's row 0 `-psi_0`) and `E = A^-1 - I`, formed as
//! `-A^-1 (A - I)` from the exact `A - I`,
//!
//! ```text
//! psi_1 - psi_0 = c + E rhs + u alpha
//! ```
//!
//! (`u` the stator row's forcing at the step's end, `alpha` the first column of `A^-1`), and
//! accumulated split into `psi_hi + psi_lo` as the speeds are (`newmark::FOLD_STEPS`). In
//! `f64` this is the same solve rounded differently. Measured on `sync-dol-start` (256
//! samples, `f32` against `f64` on the CPU): the coupling torque's peak agreed to 1.2e-3 and
//! `t_cross_s` to 23 ms before, and to 4.5e-5 and 1.1e-5 s with the increments; the rotor's
//! angle and the supply's phase advance split as well (`step::advance_phase`), which brought
//! them to 3.2e-5 and 4.8e-6 s. The same perturbation of `A^-1` by 6e-8 in an `f64` run
//! moves `t_cross_s` of one sample by 23 ms: it was the `f32` error, not the conditioning.
//!
//! # The stator's connection: supplied (in delta or star), shorted, open, faulted
//!
//! The events of SPEC.md 9.3 switch the stator between five connections, each with its own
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
//! - **faulted** (a fault fed by the source, `switch::FAULTED_ABC` through a resistance,
//!   `switch::FAULTED_BC` between lines b and c; a bolted three-phase fault is the shorted
//!   stator): the source stays in the circuit and feeds the fault, and the connection is no
//!   longer symmetric in the rotor's frame. The stator's rows are written in the stationary
//!   frame (alpha on phase a, beta 90 deg ahead, `x_ab = e^(j theta_e) x_dq` with the rotor
//!   angle `theta_e = theta_s - delta`), each axis `k` one of
//!   - across a fault path of resistance `r_k`: `v_k = r_k (j_k - i_k)`, `j_k` the source's
//!     current, `L dj_k/dt = e_k - R j_k - v_k` (algebraic without source inductance);
//!     bolted (`r_k = 0`): `v_k = 0`, the source's current not needed. A three-phase fault
//!     through `R_f` per phase has this path in both axes with `r = R_f`; a b-c fault has it
//!     in beta with `r_b = R_f / 2` (`v_b - v_c = sqrt(3) v_beta = R_f i_f` and the fault
//!     current `i_f = sqrt(3)/2 (j_beta - i_beta)`);
//!   - supplied through the source: `d(psi_k + L i_k)/dt = e_k - (R_s + R) i_k` (a b-c
//!     fault's alpha, which carries no fault current).
//!
//!   The trapezoidal rule on each axis gives `psi_k1 + kappa_k i_k1 = R_k`, with `kappa_k`
//!   constant and `R_k` fixed by the step's start ([`fx`], [`fault_pre`]). The rotor rows stay
//!   in the rotor's frame, unchanged. With each axis's stator flux as the parameter of its
//!   rotor rows' solve (row 0 of `A` the unit row), `psi_x + kappa i_x` is affine in the
//!   stator flux `psi_x`. The two stationary rows are then a 2x2 system in `(psi_d, psi_q)`
//!   whose coefficients turn with the rotor angle at the step's end, the only quantity that
//!   the iterate `x_0` moves (no speed voltages in that frame: [`fault_torque`] gives `T_e`
//!   and its derivative). The terminal voltage solves alpha's supply with its own current's
//!   rate ([`fault_voltage`]).
//!
//!   The stator is thus integrated in another frame than in the other connections. The two
//!   agree to the rule's discretisation error: a test runs a three-phase fault through 1e-9
//!   ohm against the bolted one and finds them within 5e-4. A fault resistance whose loop
//!   the step does not resolve is refused (`scenario::windings::max_fault_resistance_ohm`).
//!
//! At a switching the currents of the inductors that stay in the circuit are continuous:
//! from supplied to shorted the stator current stays and the stator flux loses the source
//! inductance's share (and gains it back the other way); on opening the stator current drops
//! to zero with the rotor fluxes unchanged (constant flux linkage of the closed rotor
//! circuits), so the stator flux is what the rotor currents alone give ([`switch_state`]).
//! Into a faulted connection the stator flux loses the source inductance's share as into a
//! short circuit, and the source's currents start at the stator's.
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
        /// `1 / (6 psi_b step_tol)`: the fluxes' local error estimate per unit of their
        /// rates' second difference (adaptive steps, [`flux_error`]; `psi_b` the rated flux).
        pub(super) err_psi: T,
    }
}

impl<F: Real> WindValues<F> {
    /// The values of `w` with the adaptive steps' tolerance `step_tol`.
    pub(super) fn of(w: &WindingParams<F>, step_tol: F) -> Self {
        Self {
            pp: w.pole_pairs,
            k_te: F::c(1.5) * w.pole_pairs,
            w_e: w.w_supply,
            open_d: w.open_d,
            open_q: w.open_q,
            err_psi: err_psi(w, step_tol),
        }
    }
}

/// `1 / (6 psi_b step_tol)` of `w` ([`flux_error`]; `psi_b` the rated peak phase flux, zero
/// for the curves model).
pub(crate) fn err_psi<F: Real>(w: &WindingParams<F>, step_tol: F) -> F {
    let psi_b = w.voltage_base / w.w_supply;
    if psi_b > F::zero() {
        F::one() / (F::c(6.0) * psi_b * step_tol)
    } else {
        F::zero()
    }
}

/// The fluxes' local error estimate of a step of `dt` (adaptive steps, `solver::newmark`
/// docs): the trapezoidal rule's `dt^3/12 |psi'''|`, with `psi'''` from the rates' second
/// difference over this step and the last accepted one (`f0 - f_prev` over `dt_prev`), on
/// the rated flux and the tolerance: `dt^3 / (6 (dt + dt_prev)) |(f1 - f0)/dt - (f0 -
/// f_prev)/dt_prev|` over `psi_b step_tol`, the largest over the fluxes.
#[inline(always)]
pub(super) fn flux_error<T: ln::Num>(
    v: &WindValues<T>,
    s: &WindState<T>,
    f1: &[T; FLUXES],
    dt: T,
) -> T {
    let mut d = T::c(0.0);
    for ((&f1, &f0), &fp) in f1.iter().zip(&s.f).zip(&s.f_prev) {
        let x = (f1 - f0) / dt - (f0 - fp) / s.dt_prev;
        d = d.max(x.abs());
    }
    d * dt * dt * dt / (dt + s.dt_prev) * v.err_psi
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
    /// The fault's resistance of a `switch::FAULTED_*` connection [ohm].
    pub(super) rf: F,
}

impl<F: Real> Connection<F> {
    /// Supplied at full voltage (in star with a star-delta starter), the field on its
    /// discharge resistor (on its exciter in a running start): the start of `w`'s run.
    pub(super) fn start(w: &WindingParams<F>) -> Self {
        Self {
            mode: w.start_mode,
            scale: F::one(),
            jump: F::zero(),
            field_on: w.running && w.has_field,
            rf: F::zero(),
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
        /// `A_d^-1 - I`, `A_q^-1 - I`, row-major, formed as `-A^-1 (A - I)` so that its small
        /// entries keep their own precision (module docs, "The fluxes' increments").
        ed: [T; W2],
        eq: [T; W2],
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
        /// the open stator's constraint `i_s = 0` or the faulted stator's (module docs).
        closed: T,
        /// 1 where the stator carries current (supplied, shorted, faulted), 0 where open.
        live: T,
        /// 1 with a fault fed by the source (`switch::FAULTED_*`, module docs): the stator
        /// rows are then the stationary frame's `psi_k + kappa_k i_k = R_k`.
        pub(super) fault: T,
        /// The faulted stator's constants of the axes alpha and beta ([`fx`]).
        fa: [T; fx::N],
        fb: [T; fx::N],
        /// 1 where alpha is supplied through the source (a line-to-line fault), 0 where it
        /// has a fault path.
        sup_a: T,
        /// The source's resistance and inductance in alpha's supply (a line-to-line fault).
        r_sa: T,
        l_sa: T,
        /// The source voltage's phasor at the supply angle 0 in a faulted connection.
        er: T,
        ei: T,
        /// The line current from the state's stator current, `(i_c - j i_s)`-rotation and
        /// scale, and the terminal voltage's scale: `1/sqrt(3)` ahead by 30 deg and
        /// `sqrt(3)` in the star stage, supplied, shorted or open
        /// ([`crate::model::machine::STAR_STAGE`]), else 1, 0, 1.
        i_c: T,
        i_s: T,
        v_scale: T,
    }
}

/// The faulted stator's constants of one stationary axis `k` (alpha or beta, module docs):
/// the stator row `psi_k1 + kappa i_k1 = psi_k0 + ci i_k0 + cj j_k0 + ce0 e_k0 + ce1 e_k1`,
/// the source current's update `j_k1 = js j_k0 + jt0 e_k0 + jt1 e_k1 + jn0 i_k0 + jn1 i_k1`,
/// and the fault path's resistance `rf` (the axis voltage `rf (j_k - i_k)`).
pub(crate) mod fx {
    pub(crate) const KAPPA: usize = 0;
    pub(crate) const CI: usize = 1;
    pub(crate) const CJ: usize = 2;
    pub(crate) const CE0: usize = 3;
    pub(crate) const CE1: usize = 4;
    pub(crate) const JS: usize = 5;
    pub(crate) const JT0: usize = 6;
    pub(crate) const JT1: usize = 7;
    pub(crate) const JN0: usize = 8;
    pub(crate) const JN1: usize = 9;
    pub(crate) const RF: usize = 10;
    /// The number of constants.
    pub(crate) const N: usize = 11;
}

/// [`fx`]'s constants of an axis supplied through the source (`r_src`, `l_src`; `rs` the
/// stator's resistance, `h = dt/2`): the source's and the stator's flux equations summed,
/// `d(psi + L i)/dt = e - (R_s + R) i`, and the source current the stator's.
fn supplied_axis<F: Real>(h: F, rs: F, (r_src, l_src): (F, F)) -> [F; fx::N] {
    let mut c = [F::zero(); fx::N];
    let r = h * (rs + r_src);
    c[fx::KAPPA] = l_src + r;
    c[fx::CI] = l_src - r;
    c[fx::CE0] = h;
    c[fx::CE1] = h;
    c[fx::JN1] = F::one();
    c
}

/// [`fx`]'s constants of an axis with a fault path of resistance `rf` beside the source
/// (`rs` the stator's resistance): the stator's voltage `v = rf (j - i)`, the source
/// current `j` by the trapezoidal rule on `L dj/dt = e - R j - v` (algebraic without source
/// inductance); bolted (`rf = 0`): `v = 0` and the source's current is not needed.
fn fault_axis<F: Real>(h: F, rs: F, rf: F, (r_src, l_src): (F, F)) -> [F; fx::N] {
    let mut c = [F::zero(); fx::N];
    let zero = F::zero();
    if rf == zero {
        c[fx::KAPPA] = h * rs;
        c[fx::CI] = -(h * rs);
        return c;
    }
    if l_src > zero {
        let d = F::one() / (l_src + h * (r_src + rf));
        c[fx::JS] = (l_src - h * (r_src + rf)) * d;
        c[fx::JT0] = h * d;
        c[fx::JT1] = h * d;
        c[fx::JN0] = h * rf * d;
        c[fx::JN1] = h * rf * d;
    } else {
        let d = F::one() / (r_src + rf);
        c[fx::JT1] = d;
        c[fx::JN1] = rf * d;
    }
    // psi_1 - psi_0 = h (v_0 + v_1) - h R_s (i_0 + i_1), v = rf (j - i), j_1 as above.
    c[fx::KAPPA] = h * (rs + rf * (F::one() - c[fx::JN1]));
    c[fx::CI] = h * (rf * c[fx::JN0] - rs - rf);
    c[fx::CJ] = h * rf * (F::one() + c[fx::JS]);
    c[fx::CE0] = h * rf * c[fx::JT0];
    c[fx::CE1] = h * rf * c[fx::JT1];
    c[fx::RF] = rf;
    c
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
        let faulted = base == switch::FAULTED_ABC || base == switch::FAULTED_BC;
        let closed = supplied || base == switch::SHORTED;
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
                if i == 0 && faulted {
                    // The faulted stator's flux is the parameter of the rotor rows' solve.
                    if j == 0 {
                        F::one()
                    } else {
                        zero
                    }
                } else if i == 0 && !closed {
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
        // A^-1 - I = -A^-1 (A - I), with A - I formed entry by entry (never as A minus one).
        let e = |r: &[F; W], l_inv: &[F; W2], a_inv: &[F; W2]| -> [F; W2] {
            let d: [F; W2] = std::array::from_fn(|k| {
                let (i, j) = (k / W, k % W);
                if i == 0 && faulted {
                    zero
                } else if i == 0 && !closed {
                    if j == 0 {
                        l_inv[k] - F::one()
                    } else {
                        l_inv[k]
                    }
                } else {
                    h * r[i] * l_inv[k]
                }
            });
            std::array::from_fn(|k| {
                let (i, j) = (k / W, k % W);
                -(a_inv[i * W] * d[j]
                    + a_inv[i * W + 1] * d[W + j]
                    + a_inv[i * W + 2] * d[2 * W + j])
            })
        };
        let ed = e(&r_d, &l_inv_d, &ad_inv);
        let eq = e(&r_q, &l_inv_q, &aq_inv);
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
        // The faulted stator's axes (module docs): three-phase, both with the fault path
        // per phase; line to line, alpha supplied and beta across the fault, whose
        // resistance is twice beta's (`v_b - v_c = sqrt(3) v_beta`, the fault current
        // `sqrt(3)/2` of beta's source-less current).
        let rs = r_d[0];
        let src = (w.source_resistance, w.source_inductance);
        let (fa, fb, sup_a) = match base {
            switch::FAULTED_ABC => (
                fault_axis(h, rs, cn.rf, src),
                fault_axis(h, rs, cn.rf, src),
                false,
            ),
            switch::FAULTED_BC => (
                supplied_axis(h, rs, src),
                fault_axis(h, rs, F::c(0.5) * cn.rf, src),
                true,
            ),
            _ => ([zero; fx::N], [zero; fx::N], false),
        };
        let (er, ei) = if faulted {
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
            ed,
            eq,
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
            live: if closed || faulted { F::one() } else { zero },
            fault: if faulted { F::one() } else { zero },
            fa,
            fb,
            sup_a: if sup_a { F::one() } else { zero },
            r_sa: if sup_a { src.0 } else { zero },
            l_sa: if sup_a { src.1 } else { zero },
            er,
            ei,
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
        /// The fluxes, `psi_hi + psi_lo` rounded: what every reader takes.
        pub(super) psi: [T; FLUXES],
        /// Their split accumulation (module docs, "The fluxes' increments"): `psi_lo` the
        /// increments since the last fold into `psi_hi` (`newmark::FOLD_STEPS`).
        pub(super) psi_hi: [T; FLUXES],
        pub(super) psi_lo: [T; FLUXES],
        pub(super) f: [T; FLUXES],
        pub(super) v_f: T,
        pub(super) theta_s: T,
        /// The supply phase's split accumulation (`step::advance_phase`).
        pub(super) theta_s_hi: T,
        pub(super) theta_s_lo: T,
        /// The source's currents in alpha and beta while a fault is fed through a
        /// resistance (module docs).
        pub(super) j: [T; 2],
        /// The rates at the start of the last accepted step (adaptive steps:
        /// [`flux_error`]).
        pub(super) f_prev: [T; FLUXES],
        /// That step's length.
        pub(super) dt_prev: T,
    }
}

/// The part of the flux solve that the step's start fixes: `A^-1 (psi_0 + h f_0 + h v_f)`
/// per axis and its stator currents (everything but the supply's and the speed's terms).
#[derive(Clone, Copy)]
pub(super) struct Pre<T: ln::Num> {
    a: [T; W],
    b: [T; W],
    /// `a - psi_d0`, `b - psi_q0`: the increments, formed from small terms only.
    da: [T; W],
    db: [T; W],
    id: T,
    iq: T,
    /// The faulted stator's part, where a lane has a fault fed by the source
    /// ([`fault_pre`]).
    fz: Option<FaultPre<T>>,
}

impl<T: ln::Num> Pre<T> {
    /// Zero (the curves model: unused).
    #[inline(always)]
    pub(super) fn zero() -> Self {
        let z = T::c(0.0);
        Self {
            a: [z; W],
            b: [z; W],
            da: [z; W],
            db: [z; W],
            id: z,
            iq: z,
            fz: None,
        }
    }
}

/// The part of the faulted stator's solve that the step's start fixes (module docs): the
/// stationary axes' right-hand sides, the stator flux's coefficients there, the source's
/// voltage and the stator's currents at both ends, and the supply's phase at the end.
#[derive(Clone, Copy)]
pub(super) struct FaultPre<T: ln::Num> {
    /// The lanes with a fault.
    on: T::M,
    /// `sin, cos` of the supply's phase at the step's end.
    ts1: (T, T),
    /// `R_alpha`, `R_beta`.
    r: (T, T),
    /// `psi_x + kappa_k i_x = p_kx + q_kx psi_x` on the stator flux `psi_x` of axis x: `(p,
    /// q)` of (alpha, d), (alpha, q), (beta, d), (beta, q).
    ad: (T, T),
    aq: (T, T),
    bd: (T, T),
    bq: (T, T),
    /// The stator current per stator flux of each axis (`i_x = m_x + n_x psi_x`, `m_x` in
    /// [`Pre`]'s `id`, `iq`).
    n: (T, T),
    /// The source's voltage (alpha, beta) at the step's start and end, the stator's current
    /// at its start.
    e0: (T, T),
    e1: (T, T),
    i0: (T, T),
}

/// `(x_alpha, x_beta)` of `(x_d, x_q)` at the rotor angle's `(sin, cos)`.
#[inline(always)]
fn to_ab<T: ln::Num>((s, c): (T, T), (xd, xq): (T, T)) -> (T, T) {
    (c * xd - s * xq, s * xd + c * xq)
}

/// The source's voltage `(e_alpha, e_beta)` at the supply phase's `(sin, cos)`.
#[inline(always)]
fn source_ab<T: ln::Num>(k: &WindConsts<T>, (s, c): (T, T)) -> (T, T) {
    (k.er * c - k.ei * s, k.er * s + k.ei * c)
}

/// The rotor angle's `(sin, cos)` from the supply phase's and the supply angle's: `theta_e
/// = theta_s - delta`.
#[inline(always)]
fn rotor_angle<T: ln::Num>((st, ct): (T, T), (sd, cd): (T, T)) -> (T, T) {
    (st * cd - ct * sd, ct * cd + st * sd)
}

/// [`FaultPre`] into `pre` for the lanes `on` (those with `k.fault`), from the state `s` at
/// the step's start, its supply angle `delta0` and the step's `2 h`.
#[inline(always)]
pub(super) fn fault_pre<T: ln::Num>(
    v: &WindValues<T>,
    k: &WindConsts<T>,
    s: &WindState<T>,
    delta0: T,
    pre: &mut Pre<T>,
    on: T::M,
) {
    let one = T::c(1.0);
    let unit = (T::c(0.0), one);
    let (mut ts0, mut ts1, mut th0) = (unit, unit, unit);
    s.theta_s.sin_cos_where(on, &mut ts0);
    (s.theta_s + v.w_e * (k.h + k.h)).sin_cos_where(on, &mut ts1);
    (s.theta_s - delta0).sin_cos_where(on, &mut th0);
    let (pd, pq) = split(&s.psi);
    let i0 = to_ab(
        th0,
        (dot3(&k.l_inv_d[..W], &pd), dot3(&k.l_inv_q[..W], &pq)),
    );
    let psi0 = to_ab(th0, (pd[0], pq[0]));
    let e0 = source_ab(k, ts0);
    let e1 = source_ab(k, ts1);
    let rhs = |c: &[T; fx::N], psi: T, i: T, j: T, e0: T, e1: T| {
        psi + c[fx::CI] * i + c[fx::CJ] * j + c[fx::CE0] * e0 + c[fx::CE1] * e1
    };
    let r = (
        rhs(&k.fa, psi0.0, i0.0, s.j[0], e0.0, e1.0),
        rhs(&k.fb, psi0.1, i0.1, s.j[1], e0.1, e1.1),
    );
    let (ka, kb) = (k.fa[fx::KAPPA], k.fb[fx::KAPPA]);
    let n = (k.rho_d[0], k.rho_q[0]);
    pre.fz = Some(FaultPre {
        on,
        ts1,
        r,
        ad: (ka * pre.id, one + ka * n.0),
        aq: (ka * pre.iq, one + ka * n.1),
        bd: (kb * pre.id, one + kb * n.0),
        bq: (kb * pre.iq, one + kb * n.1),
        n,
        e0,
        e1,
        i0,
    });
}

/// The faulted stator's fluxes at the step's end for the supply angle `sc` (module docs):
/// `(psi_d, psi_q, (sin, cos) of the rotor angle, 1/det, r_1, r_2)`.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn fault_stator<T: ln::Num>(fz: &FaultPre<T>, sc: (T, T)) -> (T, T, (T, T), T, T, T) {
    let th = rotor_angle(fz.ts1, sc);
    let (s, c) = th;
    let r1 = fz.r.0 - c * fz.ad.0 + s * fz.aq.0;
    let r2 = fz.r.1 - s * fz.bd.0 - c * fz.bq.0;
    let inv = T::c(1.0) / (c * c * fz.ad.1 * fz.bq.1 + s * s * fz.aq.1 * fz.bd.1);
    let pd = (c * fz.bq.1 * r1 + s * fz.aq.1 * r2) * inv;
    let pq = (c * fz.ad.1 * r2 - s * fz.bd.1 * r1) * inv;
    (pd, pq, th, inv, r1, r2)
}

/// The faulted stator's air-gap torque and its derivative in `x_0` (module docs): the rotor
/// angle moves with `p b x_0` (`pb`); the stationary frame has no speed voltages.
#[inline(always)]
fn fault_torque<T: ln::Num>(
    v: &WindValues<T>,
    pre: &Pre<T>,
    fz: &FaultPre<T>,
    sc: (T, T),
    pb: T,
) -> (T, T) {
    let (pd, pq, (s, c), inv, _, _) = fault_stator(fz, sc);
    let id = pre.id + fz.n.0 * pd;
    let iq = pre.iq + fz.n.1 * pq;
    let te = v.k_te * (pd * iq - pq * id);
    let (dc, ds) = (-(s * pb), c * pb);
    let y1 = -(dc * fz.ad.0) + ds * fz.aq.0 - (dc * fz.ad.1 * pd - ds * fz.aq.1 * pq);
    let y2 = -(ds * fz.bd.0) - dc * fz.bq.0 - (ds * fz.bd.1 * pd + dc * fz.bq.1 * pq);
    let dpd = (c * fz.bq.1 * y1 + s * fz.aq.1 * y2) * inv;
    let dpq = (c * fz.ad.1 * y2 - s * fz.bd.1 * y1) * inv;
    let did = fz.n.0 * dpd;
    let diq = fz.n.1 * dpq;
    let dte = v.k_te * (dpd * iq + pd * diq - dpq * id - pq * did);
    (te, dte)
}

/// `m x` for a row-major 3x3 `m`.
///
/// The hot functions here build their arrays with loops, not `std::array::from_fn`: the
/// batched path's kernel is compiled for AVX2 (`solver::batch`), and `from_fn`'s
/// `try_from_fn`, left out of line, is compiled without it, so every lane operation inside
/// became a call (measured on `sync-dol-start`: `_mm256_mul_pd` and `_mm256_add_pd` out of
/// line took 30 % of the batch, `try_from_fn` 9 %, the lanes ran at 0.57 of the scalar path).
#[inline(always)]
fn mul3<T: ln::Num>(m: &[T; W2], x: &[T; W]) -> [T; W] {
    let mut y = [T::c(0.0); W];
    for i in 0..W {
        y[i] = m[i * W] * x[0] + m[i * W + 1] * x[1] + m[i * W + 2] * x[2];
    }
    y
}

/// The d and q halves of a flux vector.
#[inline(always)]
fn split<T: Copy>(x: &[T; FLUXES]) -> ([T; W], [T; W]) {
    let mut d = [x[0]; W];
    let mut q = [x[W]; W];
    d.copy_from_slice(&x[..W]);
    q.copy_from_slice(&x[W..]);
    (d, q)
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
    // The right-hand sides' parts beyond the fluxes, `rhs - psi_0` (the open or faulted
    // stator's row 0: `-psi_0`, its right-hand side zero).
    let open = k.closed - T::c(1.0);
    let (mut cd, mut cq) = split(&s.f);
    for i in 0..W {
        cd[i] = h * cd[i];
        cq[i] = h * cq[i];
    }
    cd[0] = cd[0] * k.closed + open * s.psi[0];
    cd[1] = cd[1] + h * s.v_f;
    cq[0] = cq[0] * k.closed + open * s.psi[W];
    let (mut bd, mut bq) = split(&s.psi);
    for i in 0..W {
        bd[i] = bd[i] + cd[i];
        bq[i] = bq[i] + cq[i];
    }
    // A^-1 rhs - psi_0 = (rhs - psi_0) + (A^-1 - I) rhs.
    let ed = mul3(&k.ed, &bd);
    let eq = mul3(&k.eq, &bq);
    let (mut a, mut b) = split(&s.psi);
    let (mut da, mut db) = (cd, cq);
    for i in 0..W {
        da[i] = cd[i] + ed[i];
        db[i] = cq[i] + eq[i];
        a[i] = a[i] + da[i];
        b[i] = b[i] + db[i];
    }
    Pre {
        a,
        b,
        da,
        db,
        id: dot3(&k.rho_d, &bd),
        iq: dot3(&k.rho_q, &bq),
        fz: None,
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
    if let Some(fz) = &pre.fz {
        let (tf, dtf) = fault_torque(v, pre, fz, sc, pb);
        return (T::select(fz.on, tf, te), T::select(fz.on, dtf, dte));
    }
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
/// them); its terminal voltage is then `open . f_r -+ w_r psi` (module docs). A faulted
/// stator's voltage ([`fault_voltage`]) needs the supply phase's `(sin, cos)` and the
/// source's currents: `fault`, where a lane is faulted.
#[inline(always)]
pub(super) fn rates<T: ln::Num>(
    v: &WindValues<T>,
    k: &WindConsts<T>,
    psi: &[T; FLUXES],
    v_f: T,
    (w, sc): (T, (T, T)),
    fault: Option<((T, T), [T; 2])>,
) -> ([T; FLUXES], WindOut<T>) {
    let one = T::c(1.0);
    let (pd, pq) = split(psi);
    let i_d = mul3(&k.l_inv_d, &pd);
    let i_q = mul3(&k.l_inv_q, &pq);
    let wr = v.pp * w;
    let (mut vsd, mut vsq) = source(k, sc, false);
    let mut f = [T::c(0.0); FLUXES];
    for i in 0..W {
        f[i] = -(k.r_d[i] * i_d[i]);
        f[W + i] = -(k.r_q[i] * i_q[i]);
    }
    let (id, iq) = (i_d[0], i_q[0]);
    if let Some((ts, j)) = fault {
        let mut f0 = f;
        f0[0] = f0[0] + wr * pq[0];
        f0[1] = f0[1] + v_f;
        f0[W] = f0[W] - wr * pd[0];
        let (vd, vq) = fault_voltage(k, &f0, (id, iq), wr, rotor_angle(ts, sc), (ts, j));
        vsd = vsd + k.fault * vd;
        vsq = vsq + k.fault * vq;
    }
    f[0] = f[0] + (vsd + wr * pq[0]);
    f[1] = f[1] + v_f;
    f[W] = f[W] + (vsq - wr * pd[0]);
    let (fd, fq) = split(&f);
    let did = dot3(&k.l_inv_d[..W], &fd) * k.live;
    let diq = dot3(&k.l_inv_q[..W], &fq) * k.live;
    let open = one - k.live;
    let vd =
        vsd - k.r_src * id - k.l_src * (did - wr * iq) + open * (dot3(&v.open_d, &fd) - wr * pq[0]);
    let vq =
        vsq - k.r_src * iq - k.l_src * (diq + wr * id) + open * (dot3(&v.open_q, &fq) + wr * pd[0]);
    let out = WindOut {
        te: v.k_te * (pd[0] * iq - pq[0] * id),
        te_rate: v.k_te * (fd[0] * iq + pd[0] * diq - fq[0] * id - pq[0] * did) * k.live,
        id: k.i_c * id - k.i_s * iq,
        iq: k.i_s * id + k.i_c * iq,
        vd: k.v_scale * vd,
        vq: k.v_scale * vq,
    };
    (f, out)
}

/// A faulted stator's terminal voltage in the rotor's frame (module docs) from the flux
/// rates `f0` without it, the stator currents `i`, the rotor's electrical speed `wr` and
/// angle `th`, the supply phase `ts` and the source's currents `j`: across a fault path
/// `v_k = rf (j_k - i_k)`; alpha supplied (line to line) `v_a = e_a - R i_a - L di_a/dt`,
/// solved with `di_a/dt`, which depends on `v_a` through the stator's inverse inductance.
#[inline(always)]
fn fault_voltage<T: ln::Num>(
    k: &WindConsts<T>,
    f0: &[T; FLUXES],
    (id, iq): (T, T),
    wr: T,
    (s, c): (T, T),
    (ts, j): ((T, T), [T; 2]),
) -> (T, T) {
    let one = T::c(1.0);
    let (ia, ib) = to_ab((s, c), (id, iq));
    let vb = k.fb[fx::RF] * (j[1] - ib);
    let va_fault = k.fa[fx::RF] * (j[0] - ia);
    // di/dt in the rotor's frame without the stator voltage, and per unit of it.
    let (f0d, f0q) = split(f0);
    let kd = dot3(&k.l_inv_d[..W], &f0d);
    let kq = dot3(&k.l_inv_q[..W], &f0q);
    let (ld, lq) = (k.l_inv_d[0], k.l_inv_q[0]);
    let (ea, _) = source_ab(k, ts);
    // di_a/dt = Re(e^(j th) (di/dt + j wr i)) with v_d = c v_a + s v_b, v_q = c v_b - s v_a.
    let known = c * s * (ld - lq) * vb + c * kd - s * kq - wr * (c * iq + s * id);
    let va_sup = (ea - k.r_sa * ia - k.l_sa * known) / (one + k.l_sa * (c * c * ld + s * s * lq));
    let va = k.sup_a * va_sup + (one - k.sup_a) * va_fault;
    (c * va + s * vb, c * vb - s * va)
}

/// The fluxes at the step's end for the accepted motor speed `w1` and supply angle `sc`
/// (the exact solve of the module docs), with their rates, the observer's values and the
/// source's currents `j` (from `j0` at the step's start, where a lane is faulted).
#[inline(always)]
pub(super) fn accept<T: ln::Num>(
    v: &WindValues<T>,
    k: &WindConsts<T>,
    pre: &Pre<T>,
    (v_f, j0): (T, [T; 2]),
    w1: T,
    sc: (T, T),
) -> Accepted<T> {
    let (pd, pq, _, _, cw, _, hvd, hvq) = stator(v, k, pre, w1, sc);
    let mut psi = [T::c(0.0); FLUXES];
    let mut dpsi = [T::c(0.0); FLUXES];
    // The stator rows' forcing at the step's end, on the first columns of A^-1.
    let (ud, uq) = (hvd + cw * pq, hvq - cw * pd);
    for i in 0..W {
        let al = k.ad_inv[i * W];
        let be = k.aq_inv[i * W];
        dpsi[i] = pre.da[i] + ud * al;
        dpsi[W + i] = pre.db[i] + uq * be;
        psi[i] = pre.a[i] + ud * al;
        psi[W + i] = pre.b[i] + uq * be;
    }
    let mut j = j0;
    let mut fault = None;
    if let Some(fz) = &pre.fz {
        let (fd, fq, th, _, _, _) = fault_stator(fz, sc);
        for i in 0..W {
            let (al, be) = (k.ad_inv[i * W], k.aq_inv[i * W]);
            psi[i] = T::select(fz.on, pre.a[i] + fd * al, psi[i]);
            psi[W + i] = T::select(fz.on, pre.b[i] + fq * be, psi[W + i]);
            dpsi[i] = T::select(fz.on, pre.da[i] + fd * al, dpsi[i]);
            dpsi[W + i] = T::select(fz.on, pre.db[i] + fq * be, dpsi[W + i]);
        }
        let i1 = to_ab(th, (pre.id + fz.n.0 * fd, pre.iq + fz.n.1 * fq));
        let upd = |c: &[T; fx::N], j0: T, e0: T, e1: T, i0: T, i1: T| {
            c[fx::JS] * j0 + c[fx::JT0] * e0 + c[fx::JT1] * e1 + c[fx::JN0] * i0 + c[fx::JN1] * i1
        };
        let ja = upd(&k.fa, j0[0], fz.e0.0, fz.e1.0, fz.i0.0, i1.0);
        let jb = upd(&k.fb, j0[1], fz.e0.1, fz.e1.1, fz.i0.1, i1.1);
        j = [T::select(fz.on, ja, j0[0]), T::select(fz.on, jb, j0[1])];
        fault = Some((fz.ts1, j));
    }
    let (f, out) = rates(v, k, &psi, v_f, (w1, sc), fault);
    Accepted { dpsi, f, out, j }
}

/// The windings at an accepted step's end ([`accept`]).
pub(super) struct Accepted<T> {
    /// The fluxes' increments over the step (formed from small terms only: module docs).
    pub(super) dpsi: [T; FLUXES],
    /// Their rates, the observer's values, the source's currents.
    pub(super) f: [T; FLUXES],
    pub(super) out: WindOut<T>,
    pub(super) j: [T; 2],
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
    let zero = F::zero();
    for (off, l_inv, open) in [(0, &old.l_inv_d, &v.open_d), (W, &old.l_inv_q, &v.open_q)] {
        let psi: [F; W] = std::array::from_fn(|i| s.psi[off + i]);
        if new.live == zero {
            s.psi[off] = dot3(open, &psi);
        } else {
            // From an open stator the current is zero and nothing changes.
            let i_s = dot3(&l_inv[..W], &psi) * old.live;
            s.psi[off] = s.psi[off] + (new.l_src - old.l_src) * i_s;
        }
    }
    let ts = s.theta_s.sin_cos();
    if new.fault != zero {
        // The source's currents are the stator's at the fault's start (no fault current
        // yet through the inductances).
        let pd: [F; W] = std::array::from_fn(|i| s.psi[i]);
        let pq: [F; W] = std::array::from_fn(|i| s.psi[W + i]);
        let i = (dot3(&new.l_inv_d[..W], &pd), dot3(&new.l_inv_q[..W], &pq));
        let (ia, ib) = to_ab(rotor_angle(ts, sc), i);
        s.j = [ia, ib];
    }
    s.f = rates(v, new, &s.psi, s.v_f, (w, sc), Some((ts, s.j))).0;
    s.set_psi(s.psi);
}

/// The field applied `late` seconds after its instant (`t_step_end - t_apply`, negative when
/// early): its flux corrected by what the field circuit's rate would have added in between,
/// `late ((v_f,new - v_f,old) - (r_f,new - r_f,old) i_f)`, with `i_f` of the old connection
/// (`old`, `new` the constants before and after; `v_f_new` the exciter's voltage). Taken
/// before [`switch_state`] so that the rates follow from the corrected fluxes.
///
/// A field applied at a step end rather than at its instant (its speed's crossing inside the
/// step, a `field_apply` event's time) is applied late by up to a step: an error of the first
/// order in the step, which moves the rotor's angle at pull-in and with it the pull-in time
/// (measured on `sync-dol-start` at 0.4 ms composed steps: pull-ins up to 4 ms off the
/// converged run's). With the correction the application's error is of the second order
/// (what the other windings' rates change over the delay, and the field rate's own change).
pub(super) fn field_late<F: Real>(
    (old, new): (&WindConsts<F>, &WindConsts<F>),
    s: &mut WindState<F>,
    v_f_new: F,
    late: F,
) {
    let (pd, _) = split(&s.psi);
    let i_f = dot3(&old.l_inv_d[W..2 * W], &pd);
    let df = (v_f_new - s.v_f) - (new.r_d[1] - old.r_d[1]) * i_f;
    s.psi[1] = s.psi[1] + late * df;
    s.v_f = v_f_new;
}

impl<F: Real> WindState<F> {
    /// The fluxes set to `psi` (the split accumulation started anew from them).
    pub(super) fn set_psi(&mut self, psi: [F; FLUXES]) {
        self.psi = psi;
        self.psi_hi = psi;
        self.psi_lo = [F::zero(); FLUXES];
    }
}
