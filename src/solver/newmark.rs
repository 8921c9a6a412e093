//! Newmark average acceleration (`gamma = 1/2`, `beta = 1/4`) with Newton on the full residual.
//!
//! # Coordinates
//!
//! SPEC.md section 4 forbids carrying large absolute angles (they would ruin an `f32` run), so
//! the generalised coordinates are the motor angle *increment* and the element twists:
//!
//! ```text
//! q = [phi1, Delta, psi_m, psi_c]      Delta = phi1 - phi2, psi_m = phi1 - alpha_m,
//!                                       psi_c = phi2 - alpha_c                       [rad]
//! node accelerations  a1 = q1'', a2 = q1'' - q2'', a_m = q1'' - q3'', a_c = q1'' - q2'' - q4''
//! ```
//!
//! `phi1` itself is never stored: only its increment over a step enters the excitation phase,
//! which is carried wrapped to [-pi, pi):
//!
//! ```text
//! theta_{n+1} = wrap(theta_n + p (w_syn dt - dphi1))          [rad]
//! ```
//!
//! # Equations (node form, SPEC.md section 1)
//!
//! ```text
//! J1  a1  = T_m - T_c - T_am          T_c  = T_s(Delta) + C_eq(Delta, w1) Delta'
//! J2  a2  = T_c - T_L - T_ac          T_am = K_a,m psi_m + C_a,m psi_m'
//! Jam a_m = T_am                      T_ac = K_a,c psi_c + C_a,c psi_c'
//! Jac a_c = T_ac
//! T_m = A(n1) + O(n1) sin(theta),  T_L = L(n2) tanh(w2 / 0.1 rad/s)          [N m]
//! ```
//!
//! # Step
//!
//! With `b = beta dt^2`, `g = gamma dt`, the unknown is `x = q''_{n+1}`:
//!
//! ```text
//! q_{n+1} = q_n + dt q'_n + (1/2 - beta) dt^2 q''_n + b x
//! q'_{n+1} = q'_n + (1 - gamma) dt q''_n + g x
//! ```
//!
//! Newton solves `R(x) = 0` with the exact Jacobian (motor torque slope in speed and phase,
//! load slope, the coupling's tangent stiffness, and the dependence of the rubber damping on
//! the motor speed and on the rubber's tangent stiffness). It stops when the update is below
//! `tol (|x|_inf + T_r/(J1+J2))`; the iteration count is bounded and reported. The twists and
//! speeds are accumulated in split high/low parts (see [`fold`]) so the `f32` path keeps the
//! run-up of the `f64` one. A step that does
//! not converge, or a non-finite state, ends the run with a [`Status`], never a panic.

use crate::model::coupling::series_solve;
use crate::model::params::{SolverParams, LOAD_TANH_SPEED};
use crate::model::Real;

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Integrated to pull-in or to `t_end`.
    Ok,
    /// A step's Newton iteration hit its bound without converging.
    NewtonNotConverged,
    /// The state became non-finite.
    NonFinite,
}

impl Status {
    /// The status string used in JSON and Parquet.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::NewtonNotConverged => "newton_not_converged",
            Status::NonFinite => "non_finite",
        }
    }
}

/// What an observer sees after each step (and once for the initial state, `step = 0`).
///
/// Twists, speeds and increments are those of the accepted state. The torques, the rubber
/// deflection and the excitation frequency come from the last Newton evaluation, whose iterate
/// differs from the accepted one by less than the Newton tolerance (relative); an observer
/// that needs them exact at the accepted state (e.g. an energy balance to 1e-12) runs with a
/// tighter `newton_tol`.
#[derive(Clone, Copy, Debug)]
pub struct StepState<F> {
    /// Step index (0 = initial state).
    pub step: u64,
    /// Time [s].
    pub t: F,
    /// Node speeds `[w1, w2, w_ring_m, w_ring_c]` [rad/s].
    pub w: [F; 4],
    /// Node angle increments over the last step [rad] (zero at step 0).
    pub dphi: [F; 4],
    /// Coupling twist `Delta` [rad].
    pub delta: F,
    /// Twist rate `Delta'` [rad/s].
    pub delta_rate: F,
    /// Ring deflections `[psi_m, psi_c]` [rad].
    pub psi: [F; 2],
    /// Ring deflection rates [rad/s].
    pub psi_rate: [F; 2],
    /// Rubber share of the twist [rad].
    pub rubber_deflection: F,
    /// Elastic coupling torque `T_s` [N m].
    pub elastic_torque: F,
    /// Total coupling torque `T_c = T_s + C_eq Delta'` [N m].
    pub coupling_torque: F,
    /// Coupling damping `C_eq` [N m s/rad].
    pub coupling_damping: F,
    /// Ring link torques `[T_am, T_ac]` [N m].
    pub ring_torque: [F; 2],
    /// Motor torque `T_m` [N m].
    pub motor_torque: F,
    /// Load torque `T_L` [N m] (acts as `-T_L` on the compressor).
    pub load_torque: F,
    /// Excitation frequency `w_exc = 2 w_l (1 - w1/w_syn)` [rad/s].
    pub w_exc: F,
    /// Excitation phase, wrapped to [-pi, pi) [rad].
    pub theta: F,
}

/// A per-step consumer (metrics, traces, test recorders).
pub trait Observer<F: Real> {
    /// Called for the initial state and after every accepted step.
    fn observe(&mut self, s: &StepState<F>);
}

impl<F: Real, A: Observer<F>, B: Observer<F>> Observer<F> for (A, B) {
    #[inline(always)]
    fn observe(&mut self, s: &StepState<F>) {
        self.0.observe(s);
        self.1.observe(s);
    }
}

/// Summary of one integration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunInfo<F> {
    /// How it ended.
    pub status: Status,
    /// Accepted steps.
    pub steps: u64,
    /// Largest Newton iteration count of any step.
    pub newton_iters_max: u32,
    /// Total Newton iterations.
    pub newton_iters_total: u64,
    /// Pull-in time, interpolated within the step [s].
    pub t_pullin: Option<F>,
    /// Time of the last accepted step [s].
    pub t_last: F,
}

/// Per-run constants of the Newton iteration (hoisted out of the step loop).
struct Consts<F> {
    inv_wsyn: F,
    b: F,
    g: F,
    inv_tanh_speed: F,
    /// Linear rubber: series stiffness and the rubber's share of the twist.
    k_eq: F,
    rubber_share: F,
    /// Ring link stiffness in the Newton matrix, `K_a b + C_a g`.
    ring_k: [F; 2],
    /// Ring condensation factors `k/(J+k)` and `k J/(J+k)` (zero for an absent ring).
    ring_kf: [F; 2],
    ring_kjf: [F; 2],
    /// `1/(J+k)` and `J/(J+k)` to recover the ring update.
    ring_f: [F; 2],
    ring_jf: [F; 2],
}

impl<F: Real> Consts<F> {
    fn new(p: &SolverParams<F>, b: F, g: F) -> Self {
        let zero = F::zero();
        let kg = p.gear_stiffness;
        let kr = p.rubber_stiffness;
        let mut c = Consts {
            inv_wsyn: F::one() / p.w_syn,
            b,
            g,
            inv_tanh_speed: F::c(1.0 / LOAD_TANH_SPEED),
            k_eq: if p.rubber_polynomial {
                zero
            } else {
                kg * kr / (kg + kr)
            },
            rubber_share: if p.rubber_polynomial {
                zero
            } else {
                kg / (kg + kr)
            },
            ring_k: [zero; 2],
            ring_kf: [zero; 2],
            ring_kjf: [zero; 2],
            ring_f: [zero; 2],
            ring_jf: [zero; 2],
        };
        for i in 0..2 {
            if p.ring_on[i] {
                let j = p.inertia[2 + i];
                let k = p.ring_stiffness[i] * b + p.ring_damping[i] * g;
                let f = F::one() / (j + k);
                c.ring_k[i] = k;
                c.ring_f[i] = f;
                c.ring_jf[i] = j * f;
                c.ring_kf[i] = k * f;
                c.ring_kjf[i] = k * j * f;
            }
        }
        c
    }
}

/// Forces at one Newton iterate, and the Newton update that cancels its residual.
struct Eval<F> {
    dx: [F; 4],
    d: F,
    t_s: F,
    t_c: F,
    c_eq: F,
    t_ring: [F; 2],
    t_m: F,
    t_l: F,
    w_exc: F,
}

#[inline(always)]
fn clip_pu<F: Real>(n: F) -> (F, F) {
    let hi = F::c(1.1);
    if n < F::zero() {
        (F::zero(), F::zero())
    } else if n > hi {
        (hi, F::zero())
    } else {
        (n, F::one())
    }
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

/// Residual at `q`, `v` (generalised), `x` (generalised accelerations), with the excitation
/// phase given by its sine and cosine, and the Newton update `J^-1 R`.
///
/// The Newton matrix has the fixed structure of the train: the ring rows couple only to their
/// host, so the two ring unknowns are condensed onto the motor/twist pair and a 2x2 system
/// remains (exact elimination, no approximation).
#[inline(always)]
fn evaluate<F: Real>(
    p: &SolverParams<F>,
    k: &Consts<F>,
    q: &[F; 4],
    v: &[F; 4],
    x: &[F; 4],
    (s_th, c_th): (F, F),
    d_guess: F,
) -> Eval<F> {
    let one = F::one();
    let zero = F::zero();
    let (b, g) = (k.b, k.g);
    // Motor torque.
    let w1 = v[0];
    let (n1, in1) = clip_pu(w1 * k.inv_wsyn);
    let (a_avg, da_avg) = p.torque_avg.eval_d(n1);
    let (a_osc, da_osc) = p.torque_osc.eval_d(n1);
    let t_m = a_avg + a_osc * s_th;
    let tm_w = (da_avg + da_osc * s_th) * k.inv_wsyn * in1;
    let tm_th = a_osc * c_th;
    // Load torque on the compressor.
    let w2 = v[0] - v[1];
    let (n2, in2) = clip_pu(w2 * k.inv_wsyn);
    let (l, dl) = p.torque_load.eval_d(n2);
    let th = tanh_sat(w2 * k.inv_tanh_speed);
    let t_l = l * th;
    let tl_w = dl * k.inv_wsyn * in2 * th + l * (one - th * th) * k.inv_tanh_speed;
    // Coupling: elastic part.
    let delta = q[1];
    let (d, t_s, k_s, k_r, dk_r_ddelta) = if p.rubber_polynomial {
        let (d, t_r, k_r, dk_r) = series_solve(&p.rubber_poly, p.gear_stiffness, delta, d_guess);
        let kg = p.gear_stiffness;
        let dd = kg / (kg + k_r);
        (d, t_r, k_r * dd, k_r, dk_r * dd)
    } else {
        (
            delta * k.rubber_share,
            k.k_eq * delta,
            k.k_eq,
            p.rubber_stiffness,
            zero,
        )
    };
    // Coupling: rubber damping C_R = k_R / (M w_d), in series with the gear damper.
    let w_exc = p.two_w_line * (one - w1 * k.inv_wsyn);
    let (w_d, dwd_dw1) = if w_exc.abs() > p.damping_floor_rad_s {
        (w_exc.abs(), -w_exc.signum() * p.two_w_line * k.inv_wsyn)
    } else {
        (p.damping_floor_rad_s, zero)
    };
    let inv_wd = one / w_d;
    let c_r = k_r * p.inv_magnifier * inv_wd;
    let (c_eq, dceq_dcr) = if p.gear_damping_inv > zero {
        let c_eq = one / (one / c_r + p.gear_damping_inv);
        (c_eq, (c_eq / c_r) * (c_eq / c_r))
    } else {
        (c_r, one)
    };
    let dceq_ddelta = dceq_dcr * dk_r_ddelta * p.inv_magnifier * inv_wd;
    let dceq_dw1 = -dceq_dcr * c_r * inv_wd * dwd_dw1;
    let rate = v[1];
    let t_c = t_s + c_eq * rate;
    let dtc_dx1 = (k_s + dceq_ddelta * rate) * b + c_eq * g;
    let dtc_dx0 = dceq_dw1 * rate * g;
    // Rings.
    let t_am = p.ring_stiffness[0] * q[2] + p.ring_damping[0] * v[2];
    let t_ac = p.ring_stiffness[1] * q[3] + p.ring_damping[1] * v[3];
    let dtm_dx0 = tm_w * g - tm_th * p.poles * b;
    let [j1, j2, jm, jc] = p.inertia;
    let r0 = j1 * x[0] - t_m + t_c + t_am;
    let r1 = j2 * (x[0] - x[1]) - t_c + t_l + t_ac;
    let r2 = if p.ring_on[0] {
        jm * (x[0] - x[2]) - t_am
    } else {
        zero
    };
    let r3 = if p.ring_on[1] {
        jc * (x[0] - x[1] - x[3]) - t_ac
    } else {
        zero
    };
    // Newton matrix rows 0, 1 (rows 2, 3: [jm, 0, -jm-km, 0], [jc, -jc, 0, -jc-kc]).
    let a00 = j1 - dtm_dx0 + dtc_dx0;
    let a01 = dtc_dx1;
    let a10 = j2 - dtc_dx0 + tl_w * g;
    let a11 = -j2 - dtc_dx1 - tl_w * g;
    // Condense the rings: d2 = (jm d0 - r2)/(jm+km), d3 = (jc d0 - jc d1 - r3)/(jc+kc).
    let b00 = a00 + k.ring_kjf[0];
    let b10 = a10 + k.ring_kjf[1];
    let b11 = a11 - k.ring_kjf[1];
    let s0 = r0 + k.ring_kf[0] * r2;
    let s1 = r1 + k.ring_kf[1] * r3;
    let inv_det = one / (b00 * b11 - a01 * b10);
    let d0 = (s0 * b11 - a01 * s1) * inv_det;
    let d1 = (b00 * s1 - b10 * s0) * inv_det;
    let d2 = k.ring_jf[0] * d0 - k.ring_f[0] * r2;
    let d3 = k.ring_jf[1] * (d0 - d1) - k.ring_f[1] * r3;
    Eval {
        dx: [d0, d1, d2, d3],
        d,
        t_s,
        t_c,
        c_eq,
        t_ring: [t_am, t_ac],
        t_m,
        t_l,
        w_exc,
    }
}

/// Sine and cosine of `theta + eps` from those of `theta`, for a small Newton correction
/// `eps` (|eps| < 1e-3 rad: the series below is then exact to rounding).
#[inline(always)]
fn rotate<F: Real>((s, c): (F, F), eps: F) -> (F, F) {
    let e2 = eps * eps;
    let ce = F::one() - e2 * F::c(0.5) * (F::one() - e2 * F::c(1.0 / 12.0));
    let se = eps * (F::one() - e2 * F::c(1.0 / 6.0) * (F::one() - e2 * F::c(0.05)));
    (s * ce + c * se, c * ce - s * se)
}

/// Steps between folds of the low part of the split accumulators into the high part.
pub const FOLD_STEPS: u64 = 256;

/// Split accumulation of the twists and speeds: each step's increment goes into a small
/// low part `lo`; every [`FOLD_STEPS`] steps `lo` is folded into the high part `hi` (Fast2Sum,
/// keeping the rounding remainder in `lo`). The state used by the step is `hi + lo`.
///
/// In `f32` the motor speed (~150 rad/s) grows by ~1e-3 rad/s a step, about 70 ulps, so plain
/// accumulation rounds every increment alike and biases the run-up (measured: pull-in up to
/// 0.36 s late in 14 s). Added to a small `lo`, an increment loses ~1e-5 of itself instead,
/// and a fold every 256 steps costs at most half an ulp of `hi` even where a shader compiler
/// simplifies the remainder `lo - (t - hi)` away (Mesa's NIR applies such inexact algebra to
/// SPIR-V without `NoContraction`, which defeats per-step Kahan compensation: measured on
/// lavapipe, Kahan made the GPU run-up worse, not better).
#[inline(always)]
fn fold<F: Real>(hi: &mut F, lo: &mut F) {
    let t = *hi + *lo;
    *lo = *lo - (t - *hi);
    *hi = t;
}

#[inline(always)]
fn wrap_phase<F: Real>(th: F) -> F {
    let pi = F::c(std::f64::consts::PI);
    let two_pi = pi + pi;
    let mut t = th;
    while t >= pi {
        t = t - two_pi;
    }
    while t < -pi {
        t = t + two_pi;
    }
    t
}

/// Integrates one start-up from rest to pull-in or `t_end`, streaming every step to `obs`.
///
/// ```
/// use torsim::{scenario::Scenario, solver::integrate, model::SolverParams};
/// let train = Scenario::preset("paper-fig08").unwrap().resolve().unwrap();
/// let p = SolverParams::<f64>::from_train(&train);
/// let mut steps = 0u64;
/// struct Count<'a>(&'a mut u64);
/// impl torsim::solver::Observer<f64> for Count<'_> {
///     fn observe(&mut self, _s: &torsim::solver::StepState<f64>) { *self.0 += 1; }
/// }
/// let info = integrate(&p, &mut Count(&mut steps));
/// assert!(info.t_pullin.is_some());
/// assert_eq!(steps, info.steps + 1);
/// ```
pub fn integrate<F: Real, O: Observer<F>>(p: &SolverParams<F>, obs: &mut O) -> RunInfo<F> {
    let zero = F::zero();
    let half = F::c(0.5);
    let beta = F::c(0.25);
    let gamma = half;
    let dt = p.dt;
    let b = beta * dt * dt;
    let g = gamma * dt;
    let a_ref = p.rated_torque / (p.inertia[0] + p.inertia[1]);

    let mut q = [zero; 4];
    let mut v = [zero; 4];
    let (mut q_hi, mut q_lo) = ([zero; 4], [zero; 4]);
    let (mut v_hi, mut v_lo) = ([zero; 4], [zero; 4]);
    let mut theta = zero;
    let mut d_prev = zero;
    let mut delta_prev = zero;
    // Initial accelerations: at rest the residual is linear in x with the bare inertia matrix
    // (b = g = 0), so one Newton update from x = 0 is exact.
    let k0 = Consts::new(p, zero, zero);
    let e0 = evaluate(p, &k0, &q, &v, &[zero; 4], theta.sin_cos(), zero);
    let mut a = e0.dx.map(|d| -d);
    let k = Consts::new(p, b, g);
    let state =
        |step: u64, t: F, q: &[F; 4], v: &[F; 4], dq: &[F; 4], e: &Eval<F>, e_theta: F| StepState {
            step,
            t,
            w: [v[0], v[0] - v[1], v[0] - v[2], v[0] - v[1] - v[3]],
            dphi: [dq[0], dq[0] - dq[1], dq[0] - dq[2], dq[0] - dq[1] - dq[3]],
            delta: q[1],
            delta_rate: v[1],
            psi: [q[2], q[3]],
            psi_rate: [v[2], v[3]],
            rubber_deflection: e.d,
            elastic_torque: e.t_s,
            coupling_torque: e.t_c,
            coupling_damping: e.c_eq,
            ring_torque: e.t_ring,
            motor_torque: e.t_m,
            load_torque: e.t_l,
            w_exc: e.w_exc,
            theta: e_theta,
        };
    obs.observe(&state(0, zero, &q, &v, &[zero; 4], &e0, theta));

    let mut info = RunInfo {
        status: Status::Ok,
        steps: 0,
        newton_iters_max: 0,
        newton_iters_total: 0,
        t_pullin: None,
        t_last: zero,
    };
    let n_max = (p.t_end / dt).round().to_u64().unwrap_or(0);
    let tol = p.newton_tol;
    let noise_tol = F::epsilon() * F::c(1e4);
    for step in 1..=n_max {
        // Predictors.
        let mut q_pred = [zero; 4];
        let mut v_pred = [zero; 4];
        for i in 0..4 {
            q_pred[i] = dt * v[i] + (half - beta) * dt * dt * a[i];
            if i > 0 {
                q_pred[i] = q_pred[i] + q[i];
            }
            v_pred[i] = v[i] + (F::one() - gamma) * dt * a[i];
        }
        // Phase advance without the unknown part: p (w_syn dt - dphi1_pred).
        let dth_pred = p.poles * ((p.w_syn - v[0]) * dt - (half - beta) * dt * dt * a[0]);
        let mut x = a;
        let mut converged = false;
        let mut iters = 0u32;
        let mut last: Option<Eval<F>> = None;
        let mut dmax_prev = F::infinity();
        let x0_first = x[0];
        let sc_first = (theta + dth_pred - p.poles * b * x0_first).sin_cos();
        while iters < p.newton_max_iter {
            iters += 1;
            let mut qi = [zero; 4];
            let mut vi = [zero; 4];
            for i in 0..4 {
                qi[i] = q_pred[i] + b * x[i];
                vi[i] = v_pred[i] + g * x[i];
            }
            let eps = -p.poles * b * (x[0] - x0_first);
            let sc = if eps.abs() < F::c(1e-3) {
                rotate(sc_first, eps)
            } else {
                (theta + dth_pred - p.poles * b * x[0]).sin_cos()
            };
            // The rubber takes almost all of a twist change (K_G >> k_R): a good series-solve guess.
            let e = evaluate(p, &k, &qi, &vi, &x, sc, d_prev + (qi[1] - delta_prev));
            let mut dmax = zero;
            let mut xmax = zero;
            for (xi, &di) in x.iter_mut().zip(e.dx.iter()) {
                *xi = *xi - di;
                dmax = dmax.max(di.abs());
                xmax = xmax.max(xi.abs());
            }
            d_prev = e.d;
            delta_prev = qi[1];
            last = Some(e);
            if !(dmax.is_finite() && xmax.is_finite()) {
                break;
            }
            let scale = xmax + a_ref;
            // In f32 the iterate can stall on a two-point cycle at the rounding floor of the
            // residual (the speeds and twists no longer change with x at that level); an update
            // that stops shrinking while below the noise floor counts as converged.
            if dmax <= tol * scale
                || (iters >= 3 && dmax >= F::c(0.5) * dmax_prev && dmax <= noise_tol * scale)
            {
                converged = true;
                break;
            }
            dmax_prev = dmax;
        }
        info.newton_iters_max = info.newton_iters_max.max(iters);
        info.newton_iters_total += iters as u64;
        let Some(e) = last else {
            info.status = Status::NewtonNotConverged;
            break;
        };
        let mut dq = [zero; 4];
        let w1_old = v[0];
        for i in 0..4 {
            // Increments, accumulated in split high/low parts (see `fold`).
            dq[i] = dt * v[i] + (half - beta) * dt * dt * a[i] + b * x[i];
            let dv = (F::one() - gamma) * dt * a[i] + g * x[i];
            q_lo[i] = q_lo[i] + dq[i];
            v_lo[i] = v_lo[i] + dv;
            if step % FOLD_STEPS == 0 {
                fold(&mut q_hi[i], &mut q_lo[i]);
                fold(&mut v_hi[i], &mut v_lo[i]);
            }
            q[i] = if i > 0 { q_hi[i] + q_lo[i] } else { zero };
            v[i] = v_hi[i] + v_lo[i];
        }
        a = x;
        theta = wrap_phase(theta + dth_pred - p.poles * b * x[0]);
        let finite = q.iter().chain(v.iter()).all(|z| z.is_finite()) && theta.is_finite();
        if !finite {
            info.status = Status::NonFinite;
            break;
        }
        if !converged {
            info.status = Status::NewtonNotConverged;
            break;
        }
        let t = F::from_u64(step).unwrap_or(zero) * dt;
        info.steps = step;
        info.t_last = t;
        obs.observe(&state(step, t, &q, &v, &dq, &e, theta));
        if v[0] >= p.w_pullin {
            let frac = (p.w_pullin - w1_old) / (v[0] - w1_old);
            info.t_pullin = Some(t - dt + frac * dt);
            break;
        }
    }
    info
}
