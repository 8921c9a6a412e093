//! The step of [`super::newmark`], written once on [`ln::Num`]: one float for the scalar
//! integrator ([`super::integrate`], `f32` or `f64`), or a vector of [`ln::LANES`] `f64` lanes
//! for the batched one ([`super::batch`]). The predictors, the residual and its Newton update
//! ([`evaluate`]), the Newton iteration and its stopping tests, the step control, the
//! acceptance and accumulation, the observer's state and the pull-in test are all here; the
//! scalar path runs one sample through [`step`], the batched path keeps only the scheduling
//! of samples onto lanes (refill) around the same [`step`].
//!
//! # Lanes
//!
//! - **Values** live in structs of [`ln::Num`] ([`StepParams`], [`Consts`], [`State`],
//!   [`Eval`]), declared once with `lane_struct!`, which derives their zero, lane set and get
//!   from one sample's struct, and lane blend. A sample's own struct is the same declaration
//!   on its float (`StepParams<f64, N>`), which is what the scalar path runs on.
//! - **Structure** (node count, parents, element kinds, which nodes are loaded, coupling
//!   kinds, step control) is read from the parameters of the group's first sample, `p0`, and
//!   from the [`Shape`]: every lane of a group shares it ([`super::batch::ShapeKey`]), so every
//!   branch on structure is taken by all lanes together.
//! - **Masks.** Data-dependent branches are lane selects (the clipped speed, the damping
//!   frequency, the series solve's convergence, the phase wrap). Newton runs while any lane
//!   iterates; a lane that has converged (or failed, or reached its bound) is masked: its
//!   iterate, its last evaluation and its series-solve guess stay as they were, so every lane
//!   takes exactly the updates a run of its own takes. An attempt that a lane rejects leaves
//!   its state unchanged while the other lanes accept theirs.
//! - **Per sample** ([`Run`]): the step level, the counters, Newton's measured constant, the
//!   stopping tests, the observer: branchy, read lane by lane as plain floats.
//!
//! Every operation is the IEEE operation of the float, lane by lane, in the same order (no
//! fused multiply-add, no reassociation): a lane of a batch computes what the scalar path
//! computes for its sample, bit for bit.

// Index loops over the parallel per-node arrays are kept: they are the loops of the WGSL
// kernel, written the same way on both sides.
#![allow(clippy::needless_range_loop)]

use super::newmark::{
    first_crossing, RunInfo, Shape, Status, StepState, COMPOSE_G1, COMPOSE_G3, FOLD_STEPS,
    GROW_AFTER, GROW_BELOW, NEWTON_MARGIN, NEWTON_REFRESH, PHASE_FOLD, PHASE_WRAP_LIMIT, TAU_LO_64,
};
use super::windings::{self as wd, Connection, Pre, WindConsts, WindOut, WindState, WindValues};
use super::{each_node, Observer, UNROLL_NODES};
use crate::model::coupling::series_solve_n;
use crate::model::curves::Poly;
use crate::model::drive::MAX_RAMP_COMPONENTS as RC;
use crate::model::lanes::{self as ln, lane_struct, Mask as _};
use crate::model::machine::{StepSpeed, Synchronism};
use crate::model::params::{SolverParams, LOAD_TANH_SPEED, MAX_COUPLINGS, MAX_NODES, NO_COUPLING};
use crate::model::Real;
use num_traits::{Float, FromPrimitive};

const C: usize = MAX_COUPLINGS;

lane_struct! {
    /// The values of a sample's parameters that the step reads (its structure stays in the
    /// [`SolverParams`]).
    pub(super) struct StepParams<T, const N: usize> {
        inertia: [T; N],
        stiffness: [T; N],
        damping: [T; N],
        magnifier: [T; N],
        floor: [T; N],
        ratio: [T; N],
        load_share: [T; N],
        err_inv_scale: [T; N],
        gear_stiffness: [T; C],
        gear_damping_inv: [T; C],
        rubber_stiffness: [T; C],
        inv_magnifier: [T; C],
        rubber: [Poly<T>; C],
        torque_avg: Poly<T>,
        torque_osc: Poly<T>,
        torque_load: Poly<T>,
        w_syn: T,
        two_w_line: T,
        poles: T,
        err_coef: T,
        /// The step's phase advances by `phase_k (phase_w dt - dphi_0)`: the curves'
        /// excitation phase (`poles`, `w_syn`), or the supply's angle from the rotor's d axis
        /// (the pole pairs, the supply's synchronous speed).
        phase_w: T,
        phase_k: T,
        /// The windings (zero for the curves model).
        wv: WindValues<T>,
        /// A drive's speed loop `K_p`, `K_i` (zero without one), and each element's share of
        /// the inertia beyond it (the rigid speed the loop reads, [`rigid_speed`]).
        kp: T,
        ki: T,
        sub_frac: [T; N],
    }
}

impl<F: Real, const N: usize> StepParams<F, N> {
    /// The values of `p`.
    pub(super) fn of(p: &SolverParams<F>) -> Self {
        let node = |a: &[F; MAX_NODES]| -> [F; N] { std::array::from_fn(|i| a[i]) };
        let cp = &p.couplings;
        let (phase_w, phase_k) = p.phase_rate();
        Self {
            inertia: node(&p.inertia),
            stiffness: node(&p.stiffness),
            damping: node(&p.damping),
            magnifier: node(&p.magnifier_stiffness),
            floor: node(&p.damping_floor_rad_s),
            ratio: node(&p.ratio),
            load_share: node(&p.load_share),
            err_inv_scale: node(&p.err_inv_scale),
            gear_stiffness: std::array::from_fn(|s| cp[s].gear_stiffness),
            gear_damping_inv: std::array::from_fn(|s| cp[s].gear_damping_inv),
            rubber_stiffness: std::array::from_fn(|s| cp[s].rubber_stiffness),
            inv_magnifier: std::array::from_fn(|s| cp[s].inv_magnifier),
            rubber: std::array::from_fn(|s| Poly::of(&cp[s].rubber_poly)),
            torque_avg: Poly::of(&p.torque_avg),
            torque_osc: Poly::of(&p.torque_osc),
            torque_load: Poly::of(&p.torque_load),
            w_syn: p.w_syn,
            two_w_line: p.two_w_line,
            poles: p.poles,
            err_coef: F::one() / (F::c(12.0) * p.step_tol),
            phase_w,
            phase_k,
            wv: WindValues::of(&p.windings, p.step_tol),
            kp: p.drive.kp,
            ki: p.drive.ki,
            sub_frac: node(&p.sub_inertia_fraction),
        }
    }
}

impl<T: ln::Num, const N: usize> StepParams<T, N> {
    /// The speed ratio of the element into node `i` (the paper's shapes: 1 on node 1).
    #[inline(always)]
    fn ratio<P: Shape>(&self, i: usize) -> T {
        if P::PAIR && i == 1 {
            T::c(1.0)
        } else {
            self.ratio[i]
        }
    }

    /// The explicit damping `C'` of the element into node `i` (the paper's shapes: 0 on node
    /// 1) [N m s/rad].
    #[inline(always)]
    fn el_damping<P: Shape>(&self, i: usize) -> T {
        if P::PAIR && i == 1 {
            T::c(0.0)
        } else {
            self.damping[i]
        }
    }

    /// Node `i`'s share of the load (the paper's shapes: 1 on node 1).
    #[inline(always)]
    fn load_share<P: Shape>(&self, i: usize) -> T {
        if P::PAIR && i == 1 {
            T::c(1.0)
        } else {
            self.load_share[i]
        }
    }
}

lane_struct! {
    /// Per-step constants of the Newton iteration (they change with the step), for `N` nodes.
    pub(super) struct Consts<T, const N: usize> {
        inv_wsyn: T,
        pub(super) b: T,
        g: T,
        inv_tanh_speed: T,
        /// Constant part of each linear element's Newton stiffness `K' b + C' g`.
        k_lin: [T; N],
        /// Linear rubber: series stiffness and the rubber's share of the twist, per slot.
        k_eq: [T; C],
        rubber_share: [T; C],
        /// Nodes whose condensed Newton row is constant: a linear element without the
        /// magnifier law, no load, and only such children (a ring is the usual case). Their
        /// elimination factors are computed once here, so the step divides only for the
        /// others. Structure: the same in every lane.
        fixed: [bool; N],
        /// `1/d_i` of a fixed node's condensed row.
        inv_d_fixed: [T; N],
        /// `k_i/d_i` of a fixed node.
        f_fixed: [T; N],
        /// Constant part of each node's condensed diagonal: `sum (k_c - k_c f_c)` over its
        /// fixed children.
        d_fixed: [T; N],
        /// The flux solve's (zero for the curves model).
        wk: WindConsts<T>,
    }
}

impl<F: Real, const N: usize> Consts<F, N> {
    /// The constants of `p` for Newmark's `b = beta dt^2` and `g = gamma dt`, the windings'
    /// (if any) for the stator's connection and the field's state `cn`.
    pub(super) fn new<P: Shape>(
        p: &SolverParams<F>,
        n: usize,
        (b, g): (F, F),
        cn: &Connection<F>,
    ) -> Self {
        let zero = F::zero();
        let mut c = Consts {
            inv_wsyn: F::one() / p.w_syn,
            b,
            g,
            inv_tanh_speed: F::c(1.0 / LOAD_TANH_SPEED),
            k_lin: [zero; N],
            k_eq: [zero; MAX_COUPLINGS],
            rubber_share: [zero; MAX_COUPLINGS],
            fixed: [false; N],
            inv_d_fixed: [zero; N],
            f_fixed: [zero; N],
            d_fixed: [zero; N],
            wk: if p.has_windings {
                // `g = dt/2` is the trapezoidal rule's `h`.
                WindConsts::new(&p.windings, g, cn)
            } else {
                WindConsts::zero()
            },
        };
        for i in 1..n {
            c.k_lin[i] = p.stiffness[i] * b + p.damping[i] * g;
        }
        let mut children_fixed = [true; N];
        for i in (1..n).rev() {
            let pa = P::parent(p, i);
            let own = p.coupling_slot[i] == NO_COUPLING
                && p.magnifier_stiffness[i] == zero
                && p.load_share[i] == zero;
            c.fixed[i] = own && children_fixed[i];
            if c.fixed[i] {
                let inv = F::one() / (p.inertia[i] + c.k_lin[i] + c.d_fixed[i]);
                let f = c.k_lin[i] * inv;
                c.inv_d_fixed[i] = inv;
                c.f_fixed[i] = f;
                c.d_fixed[pa] = c.d_fixed[pa] + (c.k_lin[i] - c.k_lin[i] * f);
            } else {
                children_fixed[pa] = false;
            }
        }
        for s in 0..p.n_couplings {
            let cp = &p.couplings[s];
            if !cp.polynomial {
                let (kg, kr) = (cp.gear_stiffness, cp.rubber_stiffness);
                c.k_eq[s] = kg * kr / (kg + kr);
                c.rubber_share[s] = kg / (kg + kr);
            }
        }
        c
    }

    /// The constants of the average-acceleration rule (`beta = 1/4`, `gamma = 1/2`) at step
    /// `dt`.
    pub(super) fn at_step<P: Shape>(
        p: &SolverParams<F>,
        n: usize,
        dt: F,
        cn: &Connection<F>,
    ) -> Self {
        Self::new::<P>(p, n, (F::c(0.25) * dt * dt, F::c(0.5) * dt), cn)
    }
}

lane_struct! {
    /// Forces at one Newton iterate, and the Newton update that cancels its residual.
    pub(super) struct Eval<T, const N: usize> {
        pub(super) dx: [T; N],
        d: [T; C],
        t_s: [T; N],
        ks: [T; N],
        tm_w: T,
        tm_th: T,
        /// Slopes of the evaluated forces in the accelerations `x` (for [`Eval::extrapolate`]):
        /// each element torque in its own `x_i` and in `x_0`, each load, the motor torque in
        /// `x_0`.
        kt: [T; N],
        m: [T; N],
        tl_x: [T; N],
        dtm_dx0: T,
        dwexc_dx0: T,
        t: [T; N],
        c: [T; N],
        /// The slopes of each element's damping coefficient `c` in its own twist and in the
        /// motor speed (the torque rate's `dc/dt q'` term, [`StepState::damping_rate`]).
        c_q: [T; N],
        c_w: [T; N],
        t_l: [T; N],
        t_m: T,
        w_exc: T,
    }
}

lane_struct! {
    /// The integrated state: twists and speeds (and their split accumulators), the
    /// accelerations, the series-solve memory, the phase and the step.
    pub(super) struct State<T, const N: usize> {
        q: [T; N],
        v: [T; N],
        q_hi: [T; N],
        q_lo: [T; N],
        v_hi: [T; N],
        v_lo: [T; N],
        a: [T; N],
        q_prev: [T; N],
        d_prev: [T; C],
        /// The phase, wrapped to [-pi, pi), and its split accumulation ([`advance_phase`]).
        theta: T,
        theta_hi: T,
        theta_lo: T,
        dt: T,
        /// The windings (zero for the curves model).
        ws: WindState<T>,
        /// A drive's speed loop: its integral `z = int (w_ref - w_0) dt` [rad]
        /// ([`crate::model::params::DriveParams`]).
        z: T,
    }
}

/// The speed in p.u. clipped to the curves' range [0, 1.1], and whether it was inside (the
/// slope factor of the clipped curve).
#[inline(always)]
fn clip_pu<T: ln::Num>(n: T) -> (T, T) {
    let (zero, one, hi) = (T::c(0.0), T::c(1.0), T::c(1.1));
    let below = n.lt(zero);
    let above = n.gt(hi);
    let c = T::select(below, zero, T::select(above, hi, n));
    let inside = T::select(below, zero, T::select(above, zero, one));
    (c, inside)
}

/// `tanh`, returning exactly +-1 where `f64`'s tanh already rounds to it.
#[inline(always)]
fn tanh_sat<F: Real>(x: F) -> F {
    if x.abs() > F::c(20.0) {
        x.signum()
    } else {
        x.tanh()
    }
}

/// The damping frequency `w_d = max(|w_exc|, floor)` and its slope in the motor speed.
#[inline(always)]
fn damping_frequency<T: ln::Num>(w_exc: T, floor: T, dwexc_dw0: T) -> (T, T) {
    let a = w_exc.abs();
    let m = a.gt(floor);
    (
        T::select(m, a, floor),
        T::select(m, w_exc.signum() * dwexc_dw0, T::c(0.0)),
    )
}

/// Residual at `q`, `v` (generalised), `x` (generalised accelerations), with the excitation
/// phase given by its sine and cosine (a drive's motor torque by `drv`, [`drive_at`]),
/// and the Newton update `J^-1 R` by leaf-to-root
/// elimination (module docs of [`super::newmark`]), written into `e`. `p0` gives the
/// structure, `sp` the values. `e` may be reused from call to call: every entry that the step
/// reads afterwards is written, the others (the root's element entries, unused coupling
/// slots) stay at the zero they start with.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn evaluate<T: ln::Num, const N: usize, P: Shape>(
    p0: &SolverParams<T::S>,
    sp: &StepParams<T, N>,
    n: usize,
    k: &Consts<T, N>,
    (q, v, x): (&[T; N], &[T; N], &[T; N]),
    (s_th, c_th): (T, T),
    d_guess: &[T; C],
    pre: &Pre<T>,
    drv: (T, T),
    e: &mut Eval<T, N>,
) {
    let zero = T::c(0.0);
    let one = T::c(1.0);
    let (b, g) = (k.b, k.g);
    // Node speeds and accelerations, root to leaves.
    let mut acc = [zero; N];
    let mut w = [zero; N];
    w[0] = v[0];
    acc[0] = x[0];
    each_node!(N, 1, n, fwd, |i| {
        let pa = P::parent(p0, i);
        w[i] = w[pa] - v[i];
        acc[i] = acc[pa] - x[i];
    });
    // Motor torque: the curves', or the windings' air-gap torque at the fluxes this iterate
    // gives (module docs of `windings`).
    let w0 = v[0];
    let dtm_dx0 = if P::WINDINGS {
        let (t_e, dte) = wd::torque(&sp.wv, &k.wk, pre, w0, (s_th, c_th), (sp.phase_k * b, g));
        e.t_m = t_e;
        e.tm_w = zero;
        e.tm_th = zero;
        dte
    } else if p0.has_drive {
        // A drive's speed loop and pulsating torques: `T_m = c_0 - sigma w_rigid` with `c_0`,
        // `sigma` fixed over the step ([`drive_at`]). Newton's row of the motor takes the
        // loop's slope in the motor's own speed only (its slopes in the twist rates,
        // `sigma f_i g` against diagonals of `J_i`, are below 1e-2 of them: the iteration
        // contracts by that factor where Newton's would square).
        let (c0, sigma) = drv;
        e.t_m = c0 - sigma * rigid_speed(sp, n, v);
        e.tm_w = zero - sigma;
        e.tm_th = zero;
        zero - sigma * g
    } else {
        let (n0, in0) = clip_pu(w0 * k.inv_wsyn);
        let (a_avg, da_avg) = sp.torque_avg.eval_d(n0);
        let (a_osc, da_osc) = sp.torque_osc.eval_d(n0);
        e.t_m = a_avg + a_osc * s_th;
        let tm_w = (da_avg + da_osc * s_th) * k.inv_wsyn * in0;
        let tm_th = a_osc * c_th;
        e.tm_w = tm_w;
        e.tm_th = tm_th;
        tm_w * g - tm_th * sp.poles * b
    };
    e.dtm_dx0 = dtm_dx0;
    // Excitation frequency: every frequency-dependent damping reads it.
    e.w_exc = sp.two_w_line * (one - w0 * k.inv_wsyn);
    let dwexc_dw0 = -sp.two_w_line * k.inv_wsyn;
    e.dwexc_dx0 = dwexc_dw0 * g;
    // Diagonal `d`, dense motor column `u`, residual `r`, link stiffness `kt` per node.
    let mut d = [zero; N];
    let mut u = [zero; N];
    let mut r = [zero; N];
    let mut kt = [zero; N];
    d[..n].copy_from_slice(&k.d_fixed[..n]);
    d[0] = d[0] + sp.inertia[0] - dtm_dx0;
    r[0] = sp.inertia[0] * acc[0] - e.t_m;
    each_node!(N, 1, n, fwd, |i| {
        // Loads.
        let mut tl_w = zero;
        if P::load_share(p0, i) > <T::S as num_traits::Zero>::zero() {
            let s = sp.load_share::<P>(i);
            let wi = w[i];
            let (ni, ini) = clip_pu(wi * k.inv_wsyn);
            let (l, dl) = sp.torque_load.eval_d(ni);
            let th = (wi * k.inv_tanh_speed).map(tanh_sat);
            e.t_l[i] = s * l * th;
            tl_w = s * (dl * k.inv_wsyn * ini * th + l * (one - th * th) * k.inv_tanh_speed);
        } else {
            e.t_l[i] = zero;
        }
        // Element into node i.
        let (t_i, ts_i, k_i, m_i, c_i, ks_i);
        let slot = P::slot(p0, i);
        if slot != NO_COUPLING {
            let cp = &p0.couplings[slot];
            let nr = sp.ratio::<P>(i);
            let c_el = sp.el_damping::<P>(i);
            let delta = nr * q[i];
            let rate = nr * v[i];
            let (dr, t_s, k_s, k_r, dk_r_ddelta) = if cp.polynomial {
                let kg = sp.gear_stiffness[slot];
                let (dr, t_r, k_r, dk_r) =
                    series_solve_n(&sp.rubber[slot], kg, delta, d_guess[slot]);
                let dd = kg / (kg + k_r);
                (dr, t_r, k_r * dd, k_r, dk_r * dd)
            } else {
                (
                    delta * k.rubber_share[slot],
                    k.k_eq[slot] * delta,
                    k.k_eq[slot],
                    sp.rubber_stiffness[slot],
                    zero,
                )
            };
            // Rubber damping C_R = k_R / (M w_d), in series with the gear damper.
            let (w_d, dwd_dw0) = damping_frequency(e.w_exc, sp.floor[i], dwexc_dw0);
            let inv_wd = one / w_d;
            let c_r = k_r * sp.inv_magnifier[slot] * inv_wd;
            let (c_eq, dceq_dcr) = if cp.gear_damping_inv > <T::S as num_traits::Zero>::zero() {
                let c_eq = one / (one / c_r + sp.gear_damping_inv[slot]);
                (c_eq, (c_eq / c_r) * (c_eq / c_r))
            } else {
                (c_r, one)
            };
            let dceq_ddelta = dceq_dcr * dk_r_ddelta * sp.inv_magnifier[slot] * inv_wd;
            let dceq_dw0 = -dceq_dcr * c_r * inv_wd * dwd_dw0;
            e.d[slot] = dr;
            ts_i = nr * t_s;
            ks_i = nr * nr * k_s;
            t_i = nr * (t_s + c_eq * rate) + c_el * v[i];
            c_i = nr * nr * c_eq + c_el;
            e.c_q[i] = nr * nr * nr * dceq_ddelta;
            e.c_w[i] = nr * nr * dceq_dw0;
            k_i = nr * nr * ((k_s + dceq_ddelta * rate) * b + c_eq * g) + c_el * g;
            m_i = nr * dceq_dw0 * rate * g;
        } else {
            let mk = sp.magnifier[i];
            let (c_law, dc_dw0) = if P::magnified(p0, i) {
                let (w_d, dwd_dw0) = damping_frequency(e.w_exc, sp.floor[i], dwexc_dw0);
                let c = mk / w_d;
                (c, -c / w_d * dwd_dw0)
            } else {
                (zero, zero)
            };
            ts_i = sp.stiffness[i] * q[i];
            ks_i = sp.stiffness[i];
            t_i = ts_i + (sp.damping[i] + c_law) * v[i];
            c_i = sp.damping[i] + c_law;
            e.c_q[i] = zero;
            e.c_w[i] = dc_dw0;
            k_i = k.k_lin[i] + c_law * g;
            m_i = dc_dw0 * v[i] * g;
        }
        e.t[i] = t_i;
        e.t_s[i] = ts_i;
        e.ks[i] = ks_i;
        e.c[i] = c_i;
        kt[i] = k_i;
        e.kt[i] = k_i;
        e.m[i] = m_i;
        e.tl_x[i] = tl_w * g;
        let pa = P::parent(p0, i);
        if !P::fixed(&k.fixed, i) {
            d[i] = d[i] + sp.inertia[i] + k_i + tl_w * g;
            d[pa] = d[pa] + k_i;
            u[i] = u[i] - m_i;
            u[pa] = u[pa] + m_i;
        }
        r[i] = r[i] + sp.inertia[i] * acc[i] - t_i + e.t_l[i];
        r[pa] = r[pa] + t_i;
    });
    // Leaf-to-root elimination, then root-to-leaf recovery.
    let mut inv_d = [zero; N];
    each_node!(N, 1, n, rev, |i| {
        let pa = P::parent(p0, i);
        if P::fixed(&k.fixed, i) {
            inv_d[i] = k.inv_d_fixed[i];
            r[pa] = r[pa] + k.f_fixed[i] * r[i];
        } else if !(P::PAIR && i == 1) {
            inv_d[i] = one / d[i];
            let f = kt[i] * inv_d[i];
            d[pa] = d[pa] - kt[i] * f;
            r[pa] = r[pa] + f * r[i];
            u[pa] = u[pa] + f * u[i];
        }
    });
    let mut dy = [zero; N];
    if P::PAIR {
        // Rows 0 and 1 as left by the fixed rows:
        // (d_0 + u_0) dy_0 - k_1 dy_1 = r_0,  (u_1 - k_1) dy_0 + d_1 dy_1 = r_1.
        let (a00, a10, d1, k1) = (d[0] + u[0], u[1] - kt[1], d[1], kt[1]);
        let inv_det = one / (a00 * d1 + k1 * a10);
        dy[0] = (r[0] * d1 + k1 * r[1]) * inv_det;
        dy[1] = (a00 * r[1] - a10 * r[0]) * inv_det;
    } else {
        dy[0] = r[0] / (d[0] + u[0]);
    }
    e.dx[0] = dy[0];
    each_node!(N, 1, n, fwd, |i| {
        let pa = P::parent(p0, i);
        if !(P::PAIR && i == 1) {
            dy[i] = (r[i] + kt[i] * dy[pa] - u[i] * dy[0]) * inv_d[i];
        }
        e.dx[i] = dy[pa] - dy[i];
    });
}

impl<T: ln::Num, const N: usize> Eval<T, N> {
    /// The forces at the accepted iterate `x - dx`, to first order in the last update `dx`:
    /// the element torques (elastic and total), the loads, the motor torque and the
    /// excitation frequency. Their error is of the order of Newton's own, `C |dx|^2`, so a step
    /// that ends after one update hands the observer forces at its accepted state, not at the
    /// predictor. (The rubber shares of the twist stay at the evaluation: the fit-range flag
    /// reads them.)
    #[inline(always)]
    fn extrapolate<P: Shape>(&mut self, p0: &SolverParams<T::S>, n: usize, b: T) {
        let dx = self.dx;
        let mut dacc = [T::c(0.0); N];
        dacc[0] = -dx[0];
        each_node!(N, 1, n, fwd, |i| {
            let pa = P::parent(p0, i);
            dacc[i] = dacc[pa] + dx[i];
            self.t_s[i] = self.t_s[i] - self.ks[i] * b * dx[i];
            self.t[i] = self.t[i] - self.kt[i] * dx[i] - self.m[i] * dx[0];
            self.t_l[i] = self.t_l[i] + self.tl_x[i] * dacc[i];
        });
        self.t_m = self.t_m - self.dtm_dx0 * dx[0];
        self.w_exc = self.w_exc - self.dwexc_dx0 * dx[0];
    }
}

/// Sine and cosine of `theta + eps` from those of `theta`, for a small Newton correction
/// `eps` (|eps| < 1e-3 rad: the series below is then exact to rounding).
#[inline(always)]
fn rotate<T: ln::Num>((s, c): (T, T), eps: T) -> (T, T) {
    let one = T::c(1.0);
    let e2 = eps * eps;
    let ce = one - e2 * T::c(0.5) * (one - e2 * T::c(1.0 / 12.0));
    let se = eps * (one - e2 * T::c(1.0 / 6.0) * (one - e2 * T::c(0.05)));
    (s * ce + c * se, c * ce - s * se)
}

/// Split accumulation of the twists and speeds (module docs of [`super::newmark`],
/// [`FOLD_STEPS`]): where `m`, `lo` is folded into `hi` (Fast2Sum, keeping the rounding
/// remainder in `lo`).
#[inline(always)]
fn fold<T: ln::Num>(m: T::M, hi: &mut T, lo: &mut T) {
    let t = *hi + *lo;
    *lo = T::select(m, *lo - (t - *hi), *lo);
    *hi = T::select(m, t, *hi);
}

/// A step's end, the same for every integrator: the increments `dq`, `dv` added to the split
/// twists and speeds where `m` (the motor angle itself is never accumulated: only its
/// increment is read), `lo` folded into `hi` where `folds` ([`fold`]), and the twists and
/// speeds set from them (kept where not `m`).
#[inline(always)]
fn accumulate<T: ln::Num, const N: usize>(
    s: &mut State<T, N>,
    n: usize,
    (m, folds): (T::M, T::M),
    dq: &[T; N],
    dv: &[T; N],
) {
    for i in 0..n {
        if i > 0 {
            s.q_lo[i] = T::select(m, s.q_lo[i] + dq[i], s.q_lo[i]);
        }
        s.v_lo[i] = T::select(m, s.v_lo[i] + dv[i], s.v_lo[i]);
    }
    if folds.any() {
        for i in 0..n {
            if i > 0 {
                fold(folds, &mut s.q_hi[i], &mut s.q_lo[i]);
            }
            fold(folds, &mut s.v_hi[i], &mut s.v_lo[i]);
        }
    }
    for i in 0..n {
        s.q[i] = if i > 0 {
            T::select(m, s.q_hi[i] + s.q_lo[i], s.q[i])
        } else {
            T::c(0.0)
        };
        s.v[i] = T::select(m, s.v_hi[i] + s.v_lo[i], s.v[i]);
    }
}

/// Advances the phase split as `hi + lo` by `inc` where `m`, and returns it wrapped to
/// [-pi, pi).
///
/// A wrapped phase added to step by step rounds each increment to the phase's own ulp
/// (`2.4e-7` rad near pi in `f32`), and alike over many steps (the increments change slowly):
/// measured on `sync-dol-start` in `f32`, the rotor's angle drifted by 4.5e-4 rad in 1.4 s.
/// The increments go instead into the small `lo`, which is folded into `hi` (Fast2Sum, the
/// remainder kept in `lo`) once beyond `newmark::PHASE_FOLD`; `hi` stays in [-pi, pi) by whole
/// turns of `TAU_HI` (exact: Sterbenz), the remainder of `2 pi` going to `lo` (Cody-Waite).
/// A shader compiler that simplified the remainder away would lose half an ulp of `hi` per
/// fold, which near synchronism (increments of 1e-5 rad) is once in thousands of steps.
#[inline(always)]
fn advance_phase<T: ln::Num>(m: T::M, hi: &mut T, lo: &mut T, inc: T) -> T {
    let pi = T::c(std::f64::consts::PI);
    let (tau_hi, tau_lo) = tau_split::<T::S>();
    let (tau_hi, tau_lo) = (T::splat(tau_hi), T::splat(tau_lo));
    let l = *lo + inc;
    let big = m.and(l.abs().gt(T::c(PHASE_FOLD)));
    let t = *hi + l;
    let mut r = l - (t - *hi);
    let up = t.ge(pi);
    let down = t.lt(-pi);
    let th = T::select(up, t - tau_hi, T::select(down, t + tau_hi, t));
    r = T::select(up, r - tau_lo, T::select(down, r + tau_lo, r));
    *hi = T::select(big, th, *hi);
    *lo = T::select(big, r, T::select(m, l, *lo));
    wrap_phase(*hi + *lo)
}

/// `2 pi = TAU_HI + TAU_LO` with `TAU_HI` the float nearest `2 pi` (Cody-Waite).
#[inline(always)]
fn tau_split<F: Real>() -> (F, F) {
    let hi = F::c(std::f64::consts::TAU);
    let lo = F::c((std::f64::consts::TAU - hi.f64()) + TAU_LO_64);
    (hi, lo)
}

/// `th` moved by whole turns into [-pi, pi). A phase that is not finite is returned as it is
/// (the loops would not end on an infinite one), and one beyond [`PHASE_WRAP_LIMIT`] as NaN
/// (nor on a huge one, where subtracting `2 pi` changes nothing: a diverging run's phase
/// increment); the run then ends as [`Status::NonFinite`].
#[inline(always)]
fn wrap_phase<T: ln::Num>(th: T) -> T {
    let pi = T::c(std::f64::consts::PI);
    let two_pi = pi + pi;
    let sane = th.abs().le(T::c(PHASE_WRAP_LIMIT));
    let finite = th.is_finite().and(sane);
    let mut t = T::select(sane, th, T::c(f64::NAN));
    loop {
        let m = finite.and(t.ge(pi));
        if !m.any() {
            break;
        }
        t = T::select(m, t - two_pi, t);
    }
    loop {
        let m = finite.and(t.lt(-pi));
        if !m.any() {
            break;
        }
        t = T::select(m, t + two_pi, t);
    }
    t
}

/// A [`StepState`] of `n` nodes at rest (every entry zero).
fn rest_state<F: Real, const N: usize>(n: usize) -> StepState<F, N> {
    let zero = F::zero();
    StepState {
        step: 0,
        t: zero,
        dt: zero,
        n_nodes: n,
        w: [zero; N],
        dphi: [zero; N],
        twist: [zero; N],
        twist_rate: [zero; N],
        twist_acc: [zero; N],
        elastic_stiffness: [zero; N],
        elastic_torque: [zero; N],
        torque: [zero; N],
        damping: [zero; N],
        damping_rate: [zero; N],
        load: [zero; N],
        rubber_deflection: [zero; MAX_COUPLINGS],
        motor_torque: zero,
        motor_torque_rate: zero,
        w_exc: zero,
        theta: zero,
        phase_current: [zero; 3],
        terminal_voltage: zero,
    }
}

/// Writes lane `l`'s state for the observer into `st`, which is kept across steps (entries
/// beyond `n` stay zero; so do `q_0`, `T_0`, ...: no element runs into the root).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn fill_state<T: ln::Num, const N: usize, P: Shape>(
    st: &mut StepState<T::S, N>,
    p0: &SolverParams<T::S>,
    p: &SolverParams<T::S>,
    (n, l): (usize, usize),
    (step, t, dt): (u64, T::S, T::S),
    (q, v, x, dq): (&[T; N], &[T; N], &[T; N], &[T; N]),
    e: &Eval<T, N>,
    (theta, wo, theta_s): (T::S, &WindOut<T>, T::S),
) {
    st.step = step;
    st.t = t;
    st.dt = dt;
    let v0 = v[0].lane(l);
    let x0 = x[0].lane(l);
    st.w[0] = v0;
    st.dphi[0] = dq[0].lane(l);
    st.twist_rate[0] = v0;
    st.twist_acc[0] = x0;
    each_node!(N, 1, n, fwd, |i| {
        let pa = P::parent(p0, i);
        st.w[i] = st.w[pa] - v[i].lane(l);
        st.dphi[i] = st.dphi[pa] - dq[i].lane(l);
        st.twist[i] = q[i].lane(l);
        st.twist_rate[i] = v[i].lane(l);
        st.twist_acc[i] = x[i].lane(l);
        st.elastic_stiffness[i] = e.ks[i].lane(l);
        st.elastic_torque[i] = e.t_s[i].lane(l);
        st.torque[i] = e.t[i].lane(l);
        st.damping[i] = e.c[i].lane(l);
        st.damping_rate[i] = e.c_q[i].lane(l) * st.twist_rate[i] + e.c_w[i].lane(l) * x0;
        st.load[i] = e.t_l[i].lane(l);
    });
    for s in 0..C {
        st.rubber_deflection[s] = e.d[s].lane(l);
    }
    st.w_exc = e.w_exc.lane(l);
    st.theta = theta;
    if P::WINDINGS {
        // The phase currents from the rotor's frame: phase a's axis is at `theta_e =
        // theta_s - delta` from the d axis.
        st.motor_torque = wo.te.lane(l);
        st.motor_torque_rate = wo.te_rate.lane(l);
        let (id, iq) = (wo.id.lane(l), wo.iq.lane(l));
        // Phases b and c by rotating phase a's axis by -+ 2 pi/3 (one sine and cosine).
        let (sn, cs) = ln::sin_cos(theta_s - theta);
        let (s3, c3) = (T::S::c(ln::SIN_THIRD), T::S::c(-0.5));
        st.phase_current[0] = id * cs - iq * sn;
        let (sb, cb) = (sn * c3 - cs * s3, cs * c3 + sn * s3);
        st.phase_current[1] = id * cb - iq * sb;
        let (sc, cc) = (sn * c3 + cs * s3, cs * c3 - sn * s3);
        st.phase_current[2] = id * cc - iq * sc;
        let (vd, vq) = (wo.vd.lane(l), wo.vq.lane(l));
        st.terminal_voltage = (vd * vd + vq * vq).sqrt();
    } else {
        st.motor_torque = e.t_m.lane(l);
        st.motor_torque_rate = e.tm_w.lane(l) * x0 + e.tm_th.lane(l) * p.poles * (p.w_syn - v0);
    }
}

/// A motor modelled by its windings, at an accepted step's end `t` of lane `l` (SPEC.md 9.1,
/// 9.3): the events' switchings due by then (each at the step end nearest its time), the
/// field's application when the speed first reaches its apply speed (without a
/// `field_apply` event), and pull-in, synchronism reached and held for 5 electrical cycles
/// by a salient rotor with its field applied (the run goes on after it). A switching or the
/// field changes the step's constants (the connection's, the field's resistance) from the
/// next step on, and the lane's fluxes and flux rates with them ([`wd::switch_state`]).
#[inline(never)]
fn windings_after_step<T: ln::Num, const N: usize, P: Shape>(
    r: &mut Run<'_, T::S, impl Observer<T::S>, N>,
    m: &mut Machine<T, N>,
    n: usize,
    l: usize,
    t: T::S,
    step: StepSpeed<T::S>,
) {
    use crate::model::params::switch;
    let w = &r.p.windings;
    let speed = m.s.v[0].lane(l);
    let old = r.conn;
    // How long before `t` the field should have been applied ([`wd::field_late`]).
    let mut late = T::S::c(0.0);
    // Each switching at the step end nearest its time: the nearest tick (adaptive steps land
    // on it, [`Run::switch_tick`]).
    let half = T::S::c(0.5) * r.dt_q;
    while r.next_switch < w.n_switches && t >= w.switch_t[r.next_switch] - half {
        let k = r.next_switch;
        r.next_switch += 1;
        match w.switch_mode[k] {
            switch::FIELD => {
                if !r.conn.field_on {
                    late = t - w.switch_t[k];
                }
                r.conn.field_on = true;
            }
            mode => {
                r.conn.mode = mode;
                r.conn.scale = w.switch_scale[k];
                r.conn.jump = w.switch_jump[k];
                r.conn.rf = w.switch_rf[k];
            }
        }
    }
    if w.has_field && !r.conn.field_on && speed >= w.field_apply_speed {
        r.conn.field_on = true;
        // At the speed's crossing inside the step, on its Hermite interpolant.
        let one = T::S::c(1.0);
        let StepSpeed { w0, d0, d1, dt } = step;
        let sx = first_crossing(w0, speed, d0, d1, w.field_apply_speed).unwrap_or(one);
        late = (one - sx) * dt;
    }
    if r.conn != old {
        // The lane's winding state, read only where it switches (the read is of every field).
        let mut ws = m.s.ws.get_lane(l);
        let k_old = m.k.wk.get_lane(l);
        // Adaptive steps start again from the smallest after a switching (its transients
        // are of the line frequency; the estimate has no history across it).
        if r.p.adaptive {
            r.level = 0;
        }
        r.set_level::<T, P>(n, l, m);
        let k_new = m.k.wk.get_lane(l);
        if r.conn.field_on && !old.field_on {
            wd::field_late((&k_old, &k_new), &mut ws, w.field_voltage, late);
        }
        let wv = m.sp.wv.get_lane(l);
        let sc = m.s.theta.lane(l).sin_cos();
        wd::switch_state(&wv, (&k_old, &k_new), &mut ws, speed, sc);
        ws.f_prev = ws.f;
        ws.dt_prev = r.dt;
        m.s.ws.set_lane(l, &ws);
    }
    let excited = !w.has_field || r.conn.field_on;
    let w_syn = w.w_supply / w.pole_pairs;
    let pulled = r.sync.update(
        t,
        speed,
        Some(step),
        (w_syn, w.w_supply),
        w.salient && excited,
    );
    if r.info.t_pullin.is_none() {
        r.info.t_pullin = pulled;
    }
}

/// One sample's side of a run: its parameters, observer, step control and counters (plain
/// floats, read lane by lane).
pub(super) struct Run<'a, F, O, const N: usize> {
    /// The sample's index (handed back when it ends).
    pub(super) sample: usize,
    p: &'a SolverParams<F>,
    obs: O,
    info: RunInfo<F>,
    st: StepState<F, N>,
    level: u32,
    dt: F,
    dt_q: F,
    ticks: u64,
    end_ticks: u64,
    calm: u32,
    w_exc: F,
    /// Newton's measured quadratic constant (infinite until measured: the first step takes
    /// two updates).
    newton_c: F,
    /// A motor modelled by its windings: the stator's connection and the field's state, the
    /// next switching of the events, and since when the speed has stayed within `1e-3` of
    /// synchronous (pull-in, SPEC.md 9.1).
    conn: Connection<F>,
    next_switch: usize,
    sync: Synchronism<F>,
    /// A composed step ([`SolverParams::stages`] > 1, `integrator = "newmark4"`): the
    /// substep next taken ([`substep`]), and the step's motor speed and acceleration at its
    /// start and its increments so far (the observer and the pull-in interpolant see the step
    /// `h`, not its substeps).
    sub: u32,
    dq_acc: [F; N],
    w0_c: F,
    a0_c: F,
    /// A drive's components' phases at the step's start, split ([`advance_phase`]).
    drv_hi: [F; RC],
    drv_lo: [F; RC],
}

/// Substep `k` of a composed step (`newmark::COMPOSE_G1`, `COMPOSE_G3`): which of the two
/// substep lengths' constants it takes (`Machine::k`, `k_alt`) and its length as a fraction
/// of the step.
#[inline(always)]
fn substep(k: u32) -> (usize, f64) {
    if k == 2 {
        (1, COMPOSE_G3)
    } else {
        (0, COMPOSE_G1)
    }
}

/// A composed step's constants for the connection `cn`: the first substep's length (`k`),
/// the middle one's (`k_alt`, [`Machine`]).
fn composed_consts<F: Real, const N: usize, P: Shape>(
    p: &SolverParams<F>,
    n: usize,
    cn: &Connection<F>,
) -> (Consts<F, N>, Consts<F, N>) {
    (
        Consts::at_step::<P>(p, n, F::c(COMPOSE_G1) * p.dt, cn),
        Consts::at_step::<P>(p, n, F::c(COMPOSE_G3) * p.dt, cn),
    )
}

/// A sample's lane at its start: the values [`Machine::load`] puts into a lane.
pub(super) struct Start<F, const N: usize> {
    sp: StepParams<F, N>,
    k: Consts<F, N>,
    k_alt: Consts<F, N>,
    s: State<F, N>,
}

impl<F: Real, O: Observer<F>, const N: usize> Run<'_, F, O, N> {
    /// The ended run's sample, observer and summary, with a salient motor's pull-in margin
    /// ([`Synchronism::margin`], taken once here rather than at every step end).
    fn close(self) -> (usize, O, RunInfo<F>) {
        let mut info = self.info;
        let w = &self.p.windings;
        if self.p.has_windings && w.salient {
            info.pullin_margin = Some(self.sync.margin(w.w_supply));
        }
        (self.sample, self.obs, info)
    }

    /// The lane's time at the start of its step (a composed step: of its substep) [s]:
    /// `ticks dt_q`, exact, and a composed step's substeps taken so far.
    #[inline(always)]
    fn drive_time(&self) -> F {
        let mut t = F::from_u64(self.ticks).unwrap_or(F::zero()) * self.dt_q;
        for j in 0..self.sub {
            t = t + F::c(substep(j).1) * self.p.dt;
        }
        t
    }

    /// A drive's pulsating torque `h` seconds after the step's start `t0`,
    /// `sum_c A_c(w_ref) sin(phi_c)`, from the phases at `t0` [N m]
    /// ([`crate::model::params::DriveParams`]).
    #[inline(always)]
    fn drive_force(&self, t0: F, h: F) -> F {
        let d = &self.p.drive;
        let w = d.w_ref(t0 + h);
        let mut f = F::zero();
        for c in 0..d.n_comp {
            let ph = (self.drv_hi[c] + self.drv_lo[c]) + d.phase_advance(c, t0, h);
            f = f + d.amplitude(c, w) * ln::sin_cos(ph).0;
        }
        f
    }

    /// Advances a drive's phases over the accepted step of `h` seconds from `t0`.
    #[inline(always)]
    fn drive_advance(&mut self, t0: F, h: F) {
        let d = &self.p.drive;
        for c in 0..d.n_comp {
            let inc = d.phase_advance(c, t0, h);
            advance_phase::<F>(true, &mut self.drv_hi[c], &mut self.drv_lo[c], inc);
        }
    }

    /// The step of level `level`: `dt_min 2^level`, time counted in `dt_min` ticks.
    #[inline(always)]
    fn step_of(&self, level: u32) -> F {
        self.dt_q * F::from_u64(1u64 << level).unwrap_or(F::one())
    }

    /// The tick of the next switching of a winding model's events (the one nearest its
    /// time), which a step does not pass; `u64::MAX` without one.
    #[inline(always)]
    fn switch_tick(&self) -> u64 {
        let w = &self.p.windings;
        if !self.p.has_windings || self.next_switch >= w.n_switches {
            return u64::MAX;
        }
        // The first tick at which `windings_after_step` takes it: `t >= t_s - dt_q/2`.
        (w.switch_t[self.next_switch] / self.dt_q - F::c(0.5))
            .ceil()
            .to_u64()
            .unwrap_or(u64::MAX)
            .max(self.ticks + 1)
    }

    /// Sets the step to the lane's level, and its constants into lane `l` of `m`.
    #[inline(always)]
    fn set_level<T: ln::Num<S = F>, P: Shape>(
        &mut self,
        n: usize,
        l: usize,
        m: &mut Machine<T, N>,
    ) {
        if self.p.stages > 1 {
            // A composed step's constants, at a step's end (its next substep the first).
            self.sub = 0;
            self.dt = F::c(COMPOSE_G1) * self.p.dt;
            let (k, alt) = composed_consts::<F, N, P>(self.p, n, &self.conn);
            m.k.set_lane(l, &k);
            m.k_alt.set_lane(l, &alt);
            m.s.dt.set_lane(l, self.dt);
            self.calm = 0;
            return;
        }
        self.dt = self.step_of(self.level);
        m.k.set_lane(l, &Consts::at_step::<P>(self.p, n, self.dt, &self.conn));
        m.s.dt.set_lane(l, self.dt);
        self.calm = 0;
    }
}

/// Starts sample `p` (index `sample`) as a run from rest: the initial accelerations, the
/// first step's constants, the observer's step 0. `Err` when the run has no step to take.
#[allow(clippy::type_complexity)]
pub(super) fn start<'a, F: Real, O: Observer<F>, const N: usize, P: Shape>(
    p: &'a SolverParams<F>,
    n: usize,
    sample: usize,
    mut obs: O,
) -> Result<(Run<'a, F, O, N>, Start<F, N>), (O, RunInfo<F>)> {
    let zero = F::zero();
    let sp = StepParams::<F, N>::of(p);
    let mut s = State::<F, N>::zero();
    // Initial accelerations: at rest the residual is linear in x with the bare inertia matrix
    // (b = g = 0), so one Newton update from x = 0 is exact.
    let k0 = Consts::<F, N>::new::<P>(p, n, (zero, zero), &Connection::start(&p.windings));
    let mut e0 = Eval::<F, N>::zero();
    let mut wo = WindOut::zero();
    if P::WINDINGS {
        // At rest with no flux, the supply's angle from the d axis `a_on`; or running on the
        // supply (`WindingParams::running`): the machine's fluxes, speed and angle, the
        // field on, the train twisted by its steady torques (the rates and accelerations
        // this state gives are zero up to rounding).
        let w = &p.windings;
        let a_on = wrap_phase(w.switch_on_angle);
        s.theta = a_on;
        s.ws.theta_s = a_on;
        if w.running {
            s.theta = wrap_phase(w.init_delta);
            s.ws.set_psi(w.init_psi);
            if w.has_field {
                s.ws.v_f = w.field_voltage;
            }
            s.v[0] = w.init_speed;
            s.v_hi[0] = w.init_speed;
            for i in 1..n {
                s.q[i] = w.init_q[i];
                s.q_hi[i] = w.init_q[i];
                s.q_prev[i] = w.init_q[i];
            }
            s.d_prev[..C].copy_from_slice(&w.init_d[..C]);
        }
        let (f, out) = wd::rates(
            &sp.wv,
            &k0.wk,
            &s.ws.psi,
            s.ws.v_f,
            (s.v[0], s.theta.sin_cos()),
            None,
        );
        s.ws.f = f;
        s.ws.theta_s_hi = s.ws.theta_s;
        wo = out;
    }
    if p.has_drive {
        // A drive's ramp starts running steadily at its first speed ([`crate::model::params::DriveParams`]).
        let d = &p.drive;
        s.v[0] = d.w_from;
        s.v_hi[0] = d.w_from;
        for i in 1..n {
            s.q[i] = d.init_q[i];
            s.q_hi[i] = d.init_q[i];
            s.q_prev[i] = d.init_q[i];
        }
        s.d_prev[..C].copy_from_slice(&d.init_d[..C]);
        s.z = d.z0;
    }
    // Every phase of a drive is zero at `t = 0`: its pulsating torque is.
    let d = &p.drive;
    let drv0 = (d.kp * d.w_ref(zero) + d.ki * d.z0, d.kp);
    s.theta_hi = s.theta;
    let sc = s.theta.sin_cos();
    let pre = wd::pre(&k0.wk, &s.ws);
    evaluate::<F, N, P>(
        p,
        &sp,
        n,
        &k0,
        (&s.q, &s.v, &s.a),
        sc,
        &s.d_prev,
        &pre,
        drv0,
        &mut e0,
    );
    s.a = e0.dx.map(|d| -d);
    // Step control (module docs of `newmark`): steps of `dt_min 2^level`.
    let dt_q = p.quantum();
    let level = if p.adaptive {
        p.level0.min(p.levels)
    } else {
        0
    };
    let dt = if p.adaptive {
        dt_q * F::from_u64(1u64 << level).unwrap_or(F::one())
    } else if p.stages > 1 {
        F::c(COMPOSE_G1) * p.dt
    } else {
        p.dt
    };
    s.dt = dt;
    s.ws.f_prev = s.ws.f;
    s.ws.dt_prev = dt;
    let (k, k_alt) = if p.explicit {
        // The explicit step evaluates the bare inertia matrix's solve (b = g = 0).
        (k0, k0)
    } else if p.stages > 1 {
        composed_consts::<F, N, P>(p, n, &Connection::start(&p.windings))
    } else {
        let k = Consts::<F, N>::at_step::<P>(p, n, dt, &Connection::start(&p.windings));
        (k, k)
    };
    let mut st = rest_state::<F, N>(n);
    let rest = [zero; N];
    fill_state::<F, N, P>(
        &mut st,
        p,
        p,
        (n, 0),
        (0, zero, zero),
        (&s.q, &s.v, &s.a, &rest),
        &e0,
        (s.theta, &wo, s.ws.theta_s),
    );
    obs.observe_n::<N>(&st);
    let info = RunInfo {
        status: Status::Ok,
        steps: 0,
        rejected: 0,
        dt_range: (F::infinity(), zero),
        newton_iters_max: 0,
        newton_iters_total: 0,
        t_pullin: None,
        pullin_margin: None,
        t_last: zero,
    };
    let end_ticks = (p.t_end / dt_q).round().to_u64().unwrap_or(0);
    if end_ticks == 0 {
        return Err((obs, info));
    }
    let run = Run {
        sample,
        p,
        obs,
        info,
        st,
        level,
        dt,
        dt_q,
        ticks: 0,
        end_ticks,
        calm: 0,
        w_exc: e0.w_exc,
        newton_c: F::infinity(),
        conn: Connection::start(&p.windings),
        next_switch: 0,
        sync: Synchronism::running(p.has_windings && p.windings.running),
        sub: 0,
        dq_acc: [zero; N],
        w0_c: zero,
        a0_c: zero,
        drv_hi: [zero; RC],
        drv_lo: [zero; RC],
    };
    Ok((run, Start { sp, k, k_alt, s }))
}

/// The vector side of a run: every lane's values, state, step constants and last evaluation
/// (one lane on the scalar path).
pub(super) struct Machine<T, const N: usize> {
    sp: StepParams<T, N>,
    k: Consts<T, N>,
    /// A composed step: the constants of the substep length not in `k` (the middle
    /// substep's while `k` holds the others', swapped around the middle substep). The lanes
    /// of a group take their substeps together (refilled at step ends only, `batch`).
    k_alt: Consts<T, N>,
    s: State<T, N>,
    /// The last evaluation of each lane, and the evaluation of an iteration where some lanes
    /// are masked (blended into `last` for the iterating lanes).
    last: Eval<T, N>,
    masked: Eval<T, N>,
}

impl<T: ln::Num, const N: usize> Machine<T, N> {
    /// Every lane zero.
    #[inline(always)]
    pub(super) fn zero() -> Self {
        Self {
            sp: StepParams::zero(),
            k: Consts::zero(),
            k_alt: Consts::zero(),
            s: State::zero(),
            last: Eval::zero(),
            masked: Eval::zero(),
        }
    }

    /// Puts a started sample into lane `l`.
    #[inline(always)]
    pub(super) fn load(&mut self, l: usize, x: &Start<T::S, N>) {
        self.sp.set_lane(l, &x.sp);
        self.k.set_lane(l, &x.k);
        self.k_alt.set_lane(l, &x.k_alt);
        self.s.set_lane(l, &x.s);
    }
}

/// The rigid speed of the train, `sum_i J_i w_i / J`: the motor's speed less each twist rate
/// times the share of the inertia beyond it. A drive's speed loop reads it (a drive's
/// measured speed filtered of the torsional modes, whose mass-weighted sum it is free of):
/// the loop then moves the rigid train only, and adds neither damping nor stiffness to a
/// torsional mode, whose steady response is the free train's (`analysis::steady`).
#[inline(always)]
fn rigid_speed<T: ln::Num, const N: usize>(sp: &StepParams<T, N>, n: usize, v: &[T; N]) -> T {
    let mut w = v[0];
    for i in 1..n {
        w = w - sp.sub_frac[i] * v[i];
    }
    w
}

/// A drive's reference speed and pulsating torque at each lane's `t0 + c_k h` (`t0` its
/// step's start, `h` its step): `(w_ref, F)` per fraction `c_k`, and every lane's `t0`.
/// Zero on an idle lane.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn drive_at<T: ln::Num, O: Observer<T::S>, const N: usize, const K: usize>(
    runs: &[Option<Run<'_, T::S, O, N>>],
    fractions: [f64; K],
) -> ([(T, T); K], [T::S; ln::LANES]) {
    let zero = <T::S as num_traits::Zero>::zero();
    let mut out = [(T::c(0.0), T::c(0.0)); K];
    let mut t0s = [zero; ln::LANES];
    for l in 0..T::WIDTH {
        let Some(r) = &runs[l] else {
            continue;
        };
        let t0 = r.drive_time();
        t0s[l] = t0;
        for (k, c) in fractions.iter().enumerate() {
            let h = T::S::c(*c) * r.dt;
            out[k].0.set_lane(l, r.p.drive.w_ref(t0 + h));
            out[k].1.set_lane(
                l,
                if *c == 0.0 {
                    zero
                } else {
                    r.drive_force(t0, h)
                },
            );
        }
    }
    (out, t0s)
}

/// One step attempt on every lane that runs a sample (`runs[l]` is lane `l`'s sample, `None`
/// for an idle lane): step control, predictors, Newton, acceptance and accumulation; the
/// accepted steps are handed to their observers, and a sample that has ended (pull-in, the
/// end time, a failure) is handed to `finish` with its observer and summary, and its lane
/// left idle. `p0` is the group's first sample (its structure is every lane's).
#[inline(always)]
pub(super) fn step<T, O, D, const N: usize, P>(
    m: &mut Machine<T, N>,
    p0: &SolverParams<T::S>,
    n: usize,
    runs: &mut [Option<Run<'_, T::S, O, N>>],
    finish: &mut D,
) where
    T: ln::Num,
    O: Observer<T::S>,
    D: FnMut(usize, O, RunInfo<T::S>),
    P: Shape,
{
    debug_assert_eq!(runs.len(), T::WIDTH);
    if p0.explicit {
        return step_rk4::<T, O, D, N, P>(m, p0, n, runs, finish);
    }
    // A composed step: the group's substep (every running lane's, `Machine::k_alt`).
    let phase = runs.iter().flatten().next().map(|r| r.sub);
    debug_assert!(runs.iter().flatten().all(|r| Some(r.sub) == phase));
    let zero = <T::S as num_traits::Zero>::zero();
    let one = <T::S as num_traits::One>::one();
    let adaptive = p0.adaptive;
    let mut running = T::M::splat(false);
    for l in 0..T::WIDTH {
        running.set_lane(l, runs[l].is_some());
    }
    // Step control: the largest step the excitation and the end time allow.
    if adaptive {
        for l in 0..T::WIDTH {
            let Some(r) = runs[l].as_mut() else {
                continue;
            };
            let mut new_level = r.level;
            let land = r.switch_tick();
            while new_level > 0
                && (r.step_of(new_level) * r.w_exc.abs() > r.p.exc_cap
                    || r.ticks + (1u64 << new_level) > r.end_ticks
                    || r.ticks + (1u64 << new_level) > land)
            {
                new_level -= 1;
            }
            if new_level != r.level {
                r.level = new_level;
                r.set_level::<T, P>(n, l, m);
            }
        }
    }
    let (quarter, half) = (T::c(0.25), T::c(0.5));
    // A drive: `T_m = c_0 - sigma w_0` at the step's end, the loop's integral by the
    // trapezoidal rule (`z_1 = z_0 + h/2 (e_0 + e_1)`, `e = w_ref - w_0`: Newmark's own rule
    // for a twist), the pulsating torque at the step's end.
    let mut drv = (T::c(0.0), T::c(0.0));
    let mut wref = (T::c(0.0), T::c(0.0));
    let mut t0s = [zero; ln::LANES];
    let mut w_rigid0 = T::c(0.0);
    if p0.has_drive {
        let ([(w0r, _), (w1r, f1)], t0) = drive_at::<T, O, N, 2>(runs, [0.0, 1.0]);
        let (s, sp) = (&m.s, &m.sp);
        let h = s.dt;
        w_rigid0 = rigid_speed(sp, n, &s.v);
        let c0 = sp.kp * w1r + sp.ki * (s.z + half * h * ((w0r - w_rigid0) + w1r)) + f1;
        drv = (c0, sp.kp + sp.ki * half * h);
        wref = (w0r, w1r);
        t0s = t0;
    }
    let s = &mut m.s;
    let sp = &m.sp;
    let dt = s.dt;
    let b = m.k.b;
    let g = m.k.g;
    // Predictors.
    let mut q_pred = [T::c(0.0); N];
    let mut v_pred = [T::c(0.0); N];
    for i in 0..n {
        q_pred[i] = dt * s.v[i] + quarter * dt * dt * s.a[i];
        if i > 0 {
            q_pred[i] = q_pred[i] + s.q[i];
        }
        v_pred[i] = s.v[i] + half * dt * s.a[i];
    }
    // Phase advance without the unknown part: p (w_syn dt - dphi0_pred).
    // The slip speed from the split speed: `w_syn - v_hi` is exact near synchronism.
    let slip = (sp.phase_w - s.v_hi[0]) - s.v_lo[0];
    let dth_pred = sp.phase_k * (slip * dt - quarter * dt * dt * s.a[0]);
    let mut x = s.a;
    let x0_first = x[0];
    let th_base = s.theta + dth_pred;
    let mut sc_first = (T::c(0.0), T::c(0.0));
    (th_base - sp.phase_k * b * x0_first).sin_cos_where(running, &mut sc_first);
    // The flux solve's part that the step's start fixes.
    let pre = if P::WINDINGS {
        let mut pre = wd::pre(&m.k.wk, &s.ws);
        // A fault fed by the source: the stationary frame's stator rows (`wd` module docs).
        let faulted = m.k.wk.fault.gt(T::c(0.5)).and(running);
        if faulted.any() {
            wd::fault_pre(&sp.wv, &m.k.wk, &s.ws, s.theta, &mut pre, faulted);
        }
        pre
    } else {
        Pre::zero()
    };
    // Newton, lane by lane masked (module docs).
    let mut act = running;
    let mut conv = T::M::splat(false);
    let mut iters = [0u32; ln::LANES];
    let mut dmax_prev = [<T::S as num_traits::Float>::infinity(); ln::LANES];
    let noise_tol = <T::S as num_traits::Float>::epsilon() * T::S::c(1e4);
    let mut it = 0u32;
    loop {
        for l in 0..T::WIDTH {
            if let Some(r) = &runs[l] {
                if it >= r.p.newton_max_iter {
                    act.set_lane(l, false);
                }
            }
        }
        if !act.any() {
            break;
        }
        it += 1;
        let mut qi = [T::c(0.0); N];
        let mut vi = [T::c(0.0); N];
        for i in 0..n {
            qi[i] = q_pred[i] + b * x[i];
            vi[i] = v_pred[i] + g * x[i];
        }
        // The phase's sine and cosine rotated by the iteration's correction, or anew where
        // the correction is not small.
        let eps = -sp.phase_k * b * (x[0] - x0_first);
        let mut sc = rotate(sc_first, eps);
        let far = act.and_not(eps.abs().lt(T::c(1e-3)));
        if far.any() {
            (th_base - sp.phase_k * b * x[0]).sin_cos_where(far, &mut sc);
        }
        // The rubber takes almost all of a twist change (K_G >> k_R): a good series-solve
        // guess.
        let mut guess = [T::c(0.0); C];
        for c in 0..P::n_couplings(p0) {
            let i = P::coupling_node(p0, c);
            guess[c] = s.d_prev[c] + sp.ratio::<P>(i) * (qi[i] - s.q_prev[i]);
        }
        // Every lane iterating (always, on one lane): the evaluation goes straight into the
        // last one; else into `masked`, blended below. Two calls, not one through a chosen
        // pointer: with stores to a known struct LLVM keeps its fields in registers (SROA;
        // measured: a store through a selected pointer cost the scalar path a fifth of its
        // instructions).
        let all = T::WIDTH == 1 || act.all();
        if all {
            let e = &mut m.last;
            evaluate::<T, N, P>(p0, sp, n, &m.k, (&qi, &vi, &x), sc, &guess, &pre, drv, e);
        } else {
            let e = &mut m.masked;
            evaluate::<T, N, P>(p0, sp, n, &m.k, (&qi, &vi, &x), sc, &guess, &pre, drv, e);
        }
        let e = if all { &m.last } else { &m.masked };
        let mut dmax = T::c(0.0);
        let mut xmax = T::c(0.0);
        for i in 0..n {
            x[i] = T::select(act, x[i] - e.dx[i], x[i]);
            dmax = dmax.max(e.dx[i].abs());
            xmax = xmax.max(x[i].abs());
        }
        for c in 0..P::n_couplings(p0) {
            let i = P::coupling_node(p0, c);
            s.d_prev[c] = T::select(act, e.d[c], s.d_prev[c]);
            s.q_prev[i] = T::select(act, qi[i], s.q_prev[i]);
        }
        if !all {
            m.last.blend(act, &m.masked, n);
        }
        // Stopping tests, lane by lane.
        for l in 0..T::WIDTH {
            if !act.lane(l) {
                continue;
            }
            let Some(r) = runs[l].as_mut() else {
                continue;
            };
            iters[l] = it;
            let (dm, xm) = (dmax.lane(l), xmax.lane(l));
            if !(dm.is_finite() && xm.is_finite()) {
                act.set_lane(l, false);
                continue;
            }
            let scale = xm + r.p.a_ref;
            let tol = r.p.newton_tol;
            if it == 2 {
                // Quadratic convergence: the second update measures the constant of
                // |dx_2| = C |dx_1|^2 for the steps that follow.
                r.newton_c = dm / (dmax_prev[l] * dmax_prev[l]).max(T::S::min_positive_value());
            }
            // One update is enough when the error it leaves, C |dx_1|^2, is below the
            // tolerance with a margin (module docs, "Newton"); every NEWTON_REFRESH-th step
            // (by step index, so that the lanes of a batch refresh together) takes a second
            // update to measure C again.
            let one_update = it == 1
                && (r.info.steps + 1) % NEWTON_REFRESH as u64 != 0
                && T::S::c(NEWTON_MARGIN) * r.newton_c * dm * dm <= tol * scale;
            // In f32 the iterate can stall on a two-point cycle at the rounding floor of the
            // residual (the speeds and twists no longer change with x at that level); an
            // update that stops shrinking while below the noise floor counts as converged.
            if one_update
                || dm <= tol * scale
                || (it >= 3 && dm >= T::S::c(0.5) * dmax_prev[l] && dm <= noise_tol * scale)
            {
                conv.set_lane(l, true);
                act.set_lane(l, false);
                continue;
            }
            dmax_prev[l] = dm;
        }
    }
    // Acceptance, lane by lane: the Zienkiewicz-Xie local error of the average-acceleration
    // rule, e_i = dt^2/12 |x_i - a_i|, against `step_tol` on each coordinate's scale.
    let mut err_v = T::c(0.0);
    if adaptive {
        for i in 0..n {
            err_v = err_v.max((x[i] - s.a[i]).abs() * sp.err_inv_scale[i]);
        }
        err_v = err_v * dt * dt * sp.err_coef;
        if P::WINDINGS {
            // The fluxes' own estimate, at the converged iterate's fluxes and rates.
            let mut sc = (T::c(0.0), T::c(0.0));
            (th_base - sp.phase_k * b * x[0]).sin_cos_where(running, &mut sc);
            let w1 = v_pred[0] + g * x[0];
            let f1 = wd::accept(&sp.wv, &m.k.wk, &pre, (s.ws.v_f, s.ws.j), w1, sc).f;
            err_v = err_v.max(wd::flux_error(&sp.wv, &s.ws, &f1, dt));
        }
    }
    let mut accepted = T::M::splat(false);
    let mut folds = T::M::splat(false);
    for l in 0..T::WIDTH {
        let Some(r) = runs[l].as_mut() else {
            continue;
        };
        r.info.newton_iters_max = r.info.newton_iters_max.max(iters[l]);
        r.info.newton_iters_total += iters[l] as u64;
        if iters[l] == 0 {
            if let Some(mut r) = runs[l].take() {
                r.info.status = Status::NewtonNotConverged;
                let (sample, obs, info) = r.close();
                finish(sample, obs, info);
            }
            continue;
        }
        if adaptive {
            let err = err_v.lane(l);
            let good = conv.lane(l) && err.is_finite() && (0..n).all(|i| x[i].lane(l).is_finite());
            if (!good || err > one) && r.level > 0 {
                // Rejected: the state stays; the step shrinks by the levels the estimate asks
                // for (the error goes as dt^3: a level divides it by 8).
                r.info.rejected += 1;
                let mut e = if good { err } else { T::S::c(1e30) };
                while e > one && r.level > 0 {
                    r.level -= 1;
                    e = e * T::S::c(0.125);
                }
                r.set_level::<T, P>(n, l, m);
                continue;
            }
        }
        accepted.set_lane(l, true);
        folds.set_lane(l, (r.info.steps + 1) % FOLD_STEPS == 0);
    }
    if !accepted.any() {
        return;
    }
    let s = &mut m.s;
    let sp = &m.sp;
    m.last.extrapolate::<P>(p0, n, b);
    let w0_old = s.v[0];
    let a0_old = s.a[0];
    // Increments, accumulated in split high/low parts (see `newmark::FOLD_STEPS`).
    let mut dq = [T::c(0.0); N];
    let mut dv = [T::c(0.0); N];
    for i in 0..n {
        dq[i] = dt * s.v[i] + quarter * dt * dt * s.a[i] + b * x[i];
        dv[i] = half * dt * s.a[i] + g * x[i];
    }
    accumulate(s, n, (accepted, folds), &dq, &dv);
    for i in 0..n {
        s.a[i] = T::select(accepted, x[i], s.a[i]);
    }
    if p0.has_drive {
        let w_rigid1 = rigid_speed(sp, n, &s.v);
        let z1 = s.z + half * dt * ((wref.0 - w_rigid0) + (wref.1 - w_rigid1));
        s.z = T::select(accepted, z1, s.z);
    }
    let dth = dth_pred - sp.phase_k * b * x[0];
    let theta = advance_phase(accepted, &mut s.theta_hi, &mut s.theta_lo, dth);
    s.theta = T::select(accepted, theta, s.theta);
    // The windings at the accepted step: the fluxes solved exactly for its motor speed and
    // supply angle, their rates (the next step's `f_0`), the supply's phase.
    let mut wo = WindOut::zero();
    if P::WINDINGS {
        let mut sc = (T::c(0.0), T::c(0.0));
        theta.sin_cos_where(accepted, &mut sc);
        let acc = wd::accept(&sp.wv, &m.k.wk, &pre, (s.ws.v_f, s.ws.j), s.v[0], sc);
        let (f, out, js) = (acc.f, acc.out, acc.j);
        let ws = &mut s.ws;
        for j in 0..wd::FLUXES {
            // The fluxes accumulated split, as the speeds are (`wd` module docs).
            ws.psi_lo[j] = T::select(accepted, ws.psi_lo[j] + acc.dpsi[j], ws.psi_lo[j]);
            if folds.any() {
                fold(folds, &mut ws.psi_hi[j], &mut ws.psi_lo[j]);
            }
            ws.psi[j] = T::select(accepted, ws.psi_hi[j] + ws.psi_lo[j], ws.psi[j]);
            ws.f_prev[j] = T::select(accepted, ws.f[j], ws.f_prev[j]);
            ws.f[j] = T::select(accepted, f[j], ws.f[j]);
        }
        s.ws.dt_prev = T::select(accepted, dt, s.ws.dt_prev);
        for (j, v) in js.into_iter().enumerate() {
            s.ws.j[j] = T::select(accepted, v, s.ws.j[j]);
        }
        let ws = &mut s.ws;
        let th_s = advance_phase(
            accepted,
            &mut ws.theta_s_hi,
            &mut ws.theta_s_lo,
            sp.wv.w_e * dt,
        );
        ws.theta_s = T::select(accepted, th_s, ws.theta_s);
        wo = out;
    }
    // The accepted steps: end, observe, pull-in, growth.
    for l in 0..T::WIDTH {
        if !accepted.lane(l) {
            continue;
        }
        let Some(r) = runs[l].as_mut() else {
            continue;
        };
        let s = &m.s;
        let th = s.theta.lane(l);
        let finite = (0..n).all(|i| s.q[i].lane(l).is_finite() && s.v[i].lane(l).is_finite())
            && th.is_finite();
        let status = if !finite {
            Some(Status::NonFinite)
        } else if !conv.lane(l) {
            Some(Status::NewtonNotConverged)
        } else {
            None
        };
        if let Some(status) = status {
            if let Some(mut r) = runs[l].take() {
                r.info.status = status;
                let (sample, obs, info) = r.close();
                finish(sample, obs, info);
            }
            continue;
        }
        if p0.has_drive {
            r.drive_advance(t0s[l], r.dt);
        }
        // The increments the observer sees: the step's (a composed step's sum, in `dq_c`).
        let mut dq_c;
        let mut dq_obs = &dq;
        let (mut w0_l, mut a0_l) = (w0_old.lane(l), a0_old.lane(l));
        if r.p.stages > 1 {
            if r.sub == 0 {
                r.w0_c = w0_l;
                r.a0_c = a0_l;
                r.dq_acc = [zero; N];
            }
            for i in 0..n {
                r.dq_acc[i] = r.dq_acc[i] + dq[i].lane(l);
            }
            // The next substep's length (the first of the next step's after the last); its
            // constants are swapped in below, for the group.
            r.sub = (r.sub + 1) % r.p.stages;
            r.dt = T::S::c(substep(r.sub).1) * r.p.dt;
            m.s.dt.set_lane(l, r.dt);
            if r.sub != 0 {
                continue;
            }
            dq_c = dq;
            for i in 0..n {
                dq_c[i].set_lane(l, r.dq_acc[i]);
            }
            dq_obs = &dq_c;
            (w0_l, a0_l) = (r.w0_c, r.a0_c);
        }
        let s = &m.s;
        let dt = if r.p.stages > 1 { r.p.dt } else { r.dt };
        r.ticks += 1u64 << r.level;
        let t = T::S::from_u64(r.ticks).unwrap_or(zero) * r.dt_q;
        r.info.steps += 1;
        r.info.t_last = t;
        r.info.dt_range = (r.info.dt_range.0.min(dt), r.info.dt_range.1.max(dt));
        r.w_exc = m.last.w_exc.lane(l);
        let step = r.info.steps;
        let state = (&s.q, &s.v, &x, dq_obs);
        let wind = (th, &wo, s.ws.theta_s.lane(l));
        if N <= UNROLL_NODES {
            // A fresh state each step: not carried across steps, an inlined observer reads it
            // from registers. Larger trains update one state in place (a fresh one would
            // copy all [`MAX_NODES`] entries).
            let mut fresh = r.st;
            let k = (step, t, dt);
            fill_state::<T, N, P>(&mut fresh, p0, r.p, (n, l), k, state, &m.last, wind);
            r.obs.observe_n::<N>(&fresh);
        } else {
            let k = (step, t, dt);
            fill_state::<T, N, P>(&mut r.st, p0, r.p, (n, l), k, state, &m.last, wind);
            r.obs.observe_n::<N>(&r.st);
        }

        // Pull-in inside the step, on the motor speed's Hermite interpolant (also when a
        // slip-cycle maximum only grazes the pull-in speed between two step ends).
        let (w0, w1) = (w0_l, m.s.v[0].lane(l));
        let (d0, d1) = (a0_l * dt, x[0].lane(l) * dt);
        if P::WINDINGS {
            let step = StepSpeed { w0, d0, d1, dt };
            windings_after_step::<T, N, P>(r, m, n, l, t, step);
        }
        let pulled_in = first_crossing(w0, w1, d0, d1, r.p.w_pullin);
        if let Some(sx) = pulled_in {
            r.info.t_pullin = Some(t - dt + sx * dt);
        } else if adaptive && r.level < r.p.levels {
            let err = err_v.lane(l);
            r.calm = if err <= T::S::c(GROW_BELOW) {
                r.calm + 1
            } else {
                0
            };
            if r.calm >= GROW_AFTER && r.step_of(r.level + 1) * r.w_exc.abs() <= r.p.exc_cap {
                r.level += 1;
                r.set_level::<T, P>(n, l, m);
            }
        }
        if pulled_in.is_some() || r.ticks >= r.end_ticks {
            if let Some(r) = runs[l].take() {
                let (sample, obs, info) = r.close();
                finish(sample, obs, info);
            }
        }
    }
    // A composed step: the next substep's constants, where its length changes.
    if let Some(k) = phase.filter(|_| p0.stages > 1) {
        if substep(k).0 != substep((k + 1) % p0.stages).0 {
            std::mem::swap(&mut m.k, &mut m.k_alt);
        }
    }
}

/// The accelerations `x = M^-1 f(q, v, theta)` (the generalised ones, twists' second
/// derivatives) and the forces at that state, into `e`: [`evaluate`] at `x = 0` with the
/// constants of `b = g = 0` (the explicit step's `Machine::k`), whose Newton update is then
/// `-M^-1 f`. The series solve starts from `guess` and leaves its deflections in `e.d`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn accelerations<T: ln::Num, const N: usize, P: Shape>(
    p0: &SolverParams<T::S>,
    sp: &StepParams<T, N>,
    n: usize,
    k: &Consts<T, N>,
    (q, v): (&[T; N], &[T; N]),
    sc: (T, T),
    guess: &[T; C],
    drv: (T, T),
    e: &mut Eval<T, N>,
) -> [T; N] {
    let zero = [T::c(0.0); N];
    evaluate::<T, N, P>(p0, sp, n, k, (q, v, &zero), sc, guess, &Pre::zero(), drv, e);
    let mut x = zero;
    for i in 0..n {
        x[i] = -e.dx[i];
    }
    x
}

/// The series solve's guess at twists `q`: the rubber takes almost all of a twist change
/// from the last solve (as Newton's guess).
#[inline(always)]
fn series_guess<T: ln::Num, const N: usize, P: Shape>(
    p0: &SolverParams<T::S>,
    sp: &StepParams<T, N>,
    s: &State<T, N>,
    q: &[T; N],
) -> [T; C] {
    let mut g = [T::c(0.0); C];
    for c in 0..P::n_couplings(p0) {
        let i = P::coupling_node(p0, c);
        g[c] = s.d_prev[c] + sp.ratio::<P>(i) * (q[i] - s.q_prev[i]);
    }
    g
}

/// Keeps the series solve's result at twists `q` for the next guess (running lanes).
#[inline(always)]
fn series_remember<T: ln::Num, const N: usize, P: Shape>(
    p0: &SolverParams<T::S>,
    s: &mut State<T, N>,
    q: &[T; N],
    e: &Eval<T, N>,
    running: T::M,
) {
    for c in 0..P::n_couplings(p0) {
        let i = P::coupling_node(p0, c);
        s.d_prev[c] = T::select(running, e.d[c], s.d_prev[c]);
        s.q_prev[i] = T::select(running, q[i], s.q_prev[i]);
    }
}

/// One stage of the explicit step at `c` (a fraction of the step, in seconds) after the
/// step's start `s`, along the previous stage's rates `(v, a)` and slip: the stage's speeds,
/// accelerations and slip. (A function, not a closure: a closure does not inherit the
/// batch's target features, and its lane arithmetic would not be inlined.)
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn rk4_stage<T: ln::Num, const N: usize, P: Shape>(
    p0: &SolverParams<T::S>,
    sp: &StepParams<T, N>,
    n: usize,
    k: &Consts<T, N>,
    (s, e): (&mut State<T, N>, &mut Eval<T, N>),
    c: T,
    (v, a): (&[T; N], &[T; N]),
    slip: T,
    drv: (T, T),
    running: T::M,
) -> ([T; N], [T; N], T) {
    let zero = T::c(0.0);
    let mut q = [zero; N];
    let mut w = [zero; N];
    for i in 0..n {
        q[i] = if i > 0 { s.q[i] + c * v[i] } else { zero };
        w[i] = s.v[i] + c * a[i];
    }
    let mut sc = (zero, zero);
    (s.theta + sp.phase_k * c * slip).sin_cos_where(running, &mut sc);
    let g = series_guess::<T, N, P>(p0, sp, s, &q);
    let x = accelerations::<T, N, P>(p0, sp, n, k, (&q, &w), sc, &g, drv, e);
    series_remember::<T, N, P>(p0, s, &q, e, running);
    // This stage's slip: the start's less the speed change to it.
    let slip0 = (sp.phase_w - s.v_hi[0]) - s.v_lo[0];
    (w, x, slip0 - c * a[0])
}

/// The explicit step (`integrator = "rk4"`, [`super::newmark`] docs, "Explicit step"): the
/// classical Runge-Kutta method of order 4 on `q' = v`, `v' = M^-1 f(q, v, theta)`,
/// `theta' = phase_k (phase_w - v_0)`, every lane the same fixed step. The step's start
/// has its accelerations from the last step's end (the first stage), three more
/// evaluations give the stages, and a fourth at the new state gives its accelerations and
/// forces exactly: the observer's, and the next step's first stage. The increments are
/// accumulated split as Newmark's are; the phase is advanced by the stages' slip.
#[inline(always)]
fn step_rk4<T, O, D, const N: usize, P>(
    m: &mut Machine<T, N>,
    p0: &SolverParams<T::S>,
    n: usize,
    runs: &mut [Option<Run<'_, T::S, O, N>>],
    finish: &mut D,
) where
    T: ln::Num,
    O: Observer<T::S>,
    D: FnMut(usize, O, RunInfo<T::S>),
    P: Shape,
{
    let mut running = T::M::splat(false);
    for l in 0..T::WIDTH {
        running.set_lane(l, runs[l].is_some());
    }
    let s = &mut m.s;
    let sp = &m.sp;
    let h = s.dt;
    let hh = T::c(0.5) * h;
    let zero = T::c(0.0);
    // Stage 1: the step's start.
    let slip1 = (sp.phase_w - s.v_hi[0]) - s.v_lo[0];
    let (v1, a1) = (s.v, s.a);
    let e = &mut m.masked;
    let k = &m.k;
    // A drive: the reference and the pulsating torque at the stages' instants; the loop's
    // integral is a state of the method (`z' = w_ref - w_0`), each stage's from the previous
    // stage's slope.
    let ([(wr0, _), (wrh, fh), (wr1, f1)], t0s) = if p0.has_drive {
        drive_at::<T, O, N, 3>(runs, [0.0, 0.5, 1.0])
    } else {
        (
            [(zero, zero); 3],
            [<T::S as num_traits::Zero>::zero(); ln::LANES],
        )
    };
    let (kp, ki) = (sp.kp, sp.ki);
    let z0 = s.z;
    let drive = p0.has_drive;
    let (mut k1, mut k2, mut k3) = (zero, zero, zero);
    let mut drv2 = (zero, zero);
    if drive {
        k1 = wr0 - rigid_speed(sp, n, &v1);
        drv2 = (kp * wrh + ki * (z0 + hh * k1) + fh, kp);
    }
    // Each stage's phase from the previous stage's slip (the phase's own stage slope).
    let (v2, a2, slip2) =
        rk4_stage::<T, N, P>(p0, sp, n, k, (s, e), hh, (&v1, &a1), slip1, drv2, running);
    let mut drv3 = (zero, zero);
    if drive {
        k2 = wrh - rigid_speed(sp, n, &v2);
        drv3 = (kp * wrh + ki * (z0 + hh * k2) + fh, kp);
    }
    let (v3, a3, slip3) =
        rk4_stage::<T, N, P>(p0, sp, n, k, (s, e), hh, (&v2, &a2), slip2, drv3, running);
    let mut drv4 = (zero, zero);
    if drive {
        k3 = wrh - rigid_speed(sp, n, &v3);
        drv4 = (kp * wr1 + ki * (z0 + h * k3) + f1, kp);
    }
    let (v4, a4, slip4) =
        rk4_stage::<T, N, P>(p0, sp, n, k, (s, e), h, (&v3, &a3), slip3, drv4, running);
    let (sixth, two) = (h * T::c(1.0 / 6.0), T::c(2.0));
    let mut drv1 = (zero, zero);
    if drive {
        let k4 = wr1 - rigid_speed(sp, n, &v4);
        let z1 = z0 + sixth * (k1 + two * (k2 + k3) + k4);
        s.z = T::select(running, z1, s.z);
        drv1 = (kp * wr1 + ki * z1 + f1, kp);
    }
    let mut dq = [zero; N];
    let mut dv = [zero; N];
    let mut folds = T::M::splat(false);
    for l in 0..T::WIDTH {
        if let Some(r) = &runs[l] {
            folds.set_lane(l, (r.info.steps + 1) % FOLD_STEPS == 0);
        }
    }
    for i in 0..n {
        dq[i] = sixth * (v1[i] + two * (v2[i] + v3[i]) + v4[i]);
        dv[i] = sixth * (a1[i] + two * (a2[i] + a3[i]) + a4[i]);
    }
    accumulate(s, n, (running, folds), &dq, &dv);
    let (q_new, v_new) = (s.q, s.v);
    // The phase: theta' = phase_k slip at each stage.
    let dth = sp.phase_k * sixth * (slip1 + two * (slip2 + slip3) + slip4);
    let theta = advance_phase(running, &mut s.theta_hi, &mut s.theta_lo, dth);
    s.theta = T::select(running, theta, s.theta);
    // The new state's accelerations and forces: the observer's, and the next first stage.
    let mut sc = (zero, zero);
    theta.sin_cos_where(running, &mut sc);
    let g = series_guess::<T, N, P>(p0, sp, s, &q_new);
    let e = &mut m.last;
    let x = accelerations::<T, N, P>(p0, sp, n, &m.k, (&q_new, &v_new), sc, &g, drv1, e);
    series_remember::<T, N, P>(p0, s, &q_new, e, running);
    let w0_old = v1[0];
    let a0_old = a1[0];
    for i in 0..n {
        s.a[i] = T::select(running, x[i], s.a[i]);
    }
    for l in 0..T::WIDTH {
        let Some(r) = runs[l].as_mut() else {
            continue;
        };
        let s = &m.s;
        let th = s.theta.lane(l);
        let finite = (0..n).all(|i| s.q[i].lane(l).is_finite() && s.v[i].lane(l).is_finite())
            && th.is_finite();
        if !finite {
            if let Some(mut r) = runs[l].take() {
                r.info.status = Status::NonFinite;
                let (sample, obs, info) = r.close();
                finish(sample, obs, info);
            }
            continue;
        }
        let dt = r.dt;
        if p0.has_drive {
            r.drive_advance(t0s[l], dt);
        }
        r.ticks += 1;
        let t = T::S::from_u64(r.ticks).unwrap_or(T::S::c(0.0)) * r.dt_q;
        r.info.steps += 1;
        r.info.t_last = t;
        r.info.dt_range = (r.info.dt_range.0.min(dt), r.info.dt_range.1.max(dt));
        r.w_exc = m.last.w_exc.lane(l);
        let step = r.info.steps;
        let state = (&s.q, &s.v, &x, &dq);
        let wo = WindOut::zero();
        let wind = (th, &wo, T::S::c(0.0));
        let k = (step, t, dt);
        if N <= UNROLL_NODES {
            let mut fresh = r.st;
            fill_state::<T, N, P>(&mut fresh, p0, r.p, (n, l), k, state, &m.last, wind);
            r.obs.observe_n::<N>(&fresh);
        } else {
            fill_state::<T, N, P>(&mut r.st, p0, r.p, (n, l), k, state, &m.last, wind);
            r.obs.observe_n::<N>(&r.st);
        }
        let (w0, w1) = (w0_old.lane(l), m.s.v[0].lane(l));
        let (d0, d1) = (a0_old.lane(l) * dt, x[0].lane(l) * dt);
        let pulled_in = first_crossing(w0, w1, d0, d1, r.p.w_pullin);
        if let Some(sx) = pulled_in {
            r.info.t_pullin = Some(t - dt + sx * dt);
        }
        if pulled_in.is_some() || r.ticks >= r.end_ticks {
            if let Some(r) = runs[l].take() {
                let (sample, obs, info) = r.close();
                finish(sample, obs, info);
            }
        }
    }
}

/// Runs one sample on the scalar path: [`start`], then [`step`] on one lane until it ends.
#[inline(always)]
pub(super) fn run_one<F: Real, O: Observer<F>, const N: usize, P: Shape>(
    p: &SolverParams<F>,
    n: usize,
    obs: &mut O,
) -> RunInfo<F> {
    let (run, lane) = match start::<F, &mut O, N, P>(p, n, 0, obs) {
        Ok(x) => x,
        Err((_, info)) => return info,
    };
    let mut m = Machine::<F, N>::zero();
    m.load(0, &lane);
    let mut runs = [Some(run)];
    let mut out = None;
    let mut done = |_: usize, _: &mut O, info: RunInfo<F>| out = Some(info);
    while runs[0].is_some() {
        step::<F, &mut O, _, N, P>(&mut m, p, n, &mut runs, &mut done);
    }
    out.expect("a run ends with a summary")
}
