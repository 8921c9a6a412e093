//! Newmark average acceleration (`gamma = 1/2`, `beta = 1/4`) with Newton on the full residual.
//!
//! # Coordinates
//!
//! SPEC.md section 4 forbids carrying large absolute angles (they would ruin an `f32` run), so
//! the generalised coordinates are the motor angle *increment* and the element twists of the
//! tree ([`SolverParams`] layout: node `i`'s parent is `parent[i]`, the element into node `i`
//! carries the twist `q_i`):
//!
//! ```text
//! q_0 = phi_0 (increment only),  q_i = phi_parent(i) - phi_i   (referred twist)     [rad]
//! node accelerations  a_0 = x_0,  a_i = a_parent(i) - x_i,  x = q''
//! ```
//!
//! `phi_0` itself is never stored: only its increment over a step enters the excitation phase,
//! which is carried wrapped to [-pi, pi):
//!
//! ```text
//! theta_{n+1} = wrap(theta_n + p (w_syn dt - dphi_0))          [rad]
//! ```
//!
//! # Equations (node form, SPEC.md sections 1 and 8)
//!
//! ```text
//! J_i a_i = E_i + T_i - sum_{c child of i} T_c          T_i: element into i (drives i)
//! E_0 = T_m = A(n_0) + O(n_0) sin(theta),   E_i = -s_i L(n_i) tanh(w_i / 0.1 rad/s)   [N m]
//! coupling: T = n (T_s(n q) + C_eq(k_R, w_d) n q') + C' q'        (physical law, referred)
//! linear:   T = K' q + (C' + M'/w_d) q'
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
//! load slopes, every element's tangent stiffness, and the dependence of the frequency-
//! dependent damping on the motor speed and on a rubber's tangent stiffness). In absolute node
//! corrections `dy` the Newton matrix is the tree's (each element couples its two nodes) plus
//! one dense column, the motor speed that every damping law reads:
//!
//! ```text
//! A = S + u e_0^T,   S_ii = J_i + k_i + sum_c k_c (+ load or motor slope),  S_i,parent = -k_i
//! k_i = dT_i/dq b + dT_i/dq' g,   u: -m_i on row i, +m_i on row parent(i),  m_i = dT_i/dw_0 g
//! ```
//!
//! It is solved exactly in O(nodes) by **leaf-to-root elimination**: a backward loop over the
//! nodes (children before parents) folds each node's condensed row into its parent's
//! (`d_p -= k_i^2/d_i`, `r_p += k_i r_i/d_i`, `u_p += k_i u_i/d_i`), the root gives
//! `dy_0 = r_0/(d_0 + u_0)`, and a forward loop recovers `dy_i = (r_i + k_i dy_p - u_i dy_0)/d_i`
//! and the twist corrections `dx_i = dy_p - dy_i`. The ring condensation of the paper's
//! two-inertia train is the leaf case of this elimination. On the paper's shapes (rings fixed,
//! node 1 the only other free row) rows 0 and 1 are solved together by Cramer's rule, one
//! division instead of two dependent ones: the same solution, rounded differently (the paper
//! presets' metrics move by at most 3e-14 relative). The twists and speeds are accumulated in
//! split high/low parts (see [`FOLD_STEPS`]) so the `f32` path keeps the run-up of the `f64` one. A
//! step that does not converge, or a non-finite state, ends the run with a [`Status`], never a
//! panic.
//!
//! # Newton
//!
//! Newton stops when the update is below `tol (|x|_inf + T_r/J'_train)`, or after a single
//! update when the error that update leaves is estimated below that bound: Newton with the
//! exact Jacobian converges quadratically, `|dx_2| = C |dx_1|^2`, and the second update of a
//! two-update step measures `C`. A step ends after its first update when
//! [`NEWTON_MARGIN`]` C |dx_1|^2` is within the tolerance; every [`NEWTON_REFRESH`]-th step
//! (by index, so that the SIMD lanes of a device batch, which run the same step indices with
//! fixed steps, take their second update together) takes a second update to measure `C`
//! again (the first step always does: `C` starts infinite). On the paper's linear-rubber train `C |dx_1|^2` is about a fifth of the
//! tolerance, and 7 steps in 8 take one update (measured: 1.12 evaluations a step instead of
//! 2, 50 % more steps/s). The observer is handed the forces at the accepted iterate, extrapolated
//! to first order from the last evaluation (`step::Eval::extrapolate`: error of Newton's own order).
//! The iteration count is bounded and reported.
//!
//! # Step control
//!
//! With `[simulation] step_control = "fixed"` every step is `dt`. With `"adaptive"` the steps
//! are `dt_min 2^k`, `k = 0 ..= levels`, and time is counted in `dt_min` ticks (exact in any
//! float; the device counts them in 32 bits). A step is accepted when the Zienkiewicz-Xie
//! estimate of its local error, `e_i = dt^2/12 |x_i - a_i|` (the average-acceleration rule's
//! `(beta - 1/6) dt^2 (a_n+1 - a_n)`), is within `step_tol` on every coordinate's scale
//! ([`SolverParams::err_inv_scale`]: the excitation phase per radian of motor angle, each
//! element's twist at rated torque, each ring the main coupling's). A rejected attempt (or one
//! whose Newton iteration fails) is repeated with the state unchanged at the level the estimate
//! asks for (the error goes as `dt^3`: a level divides it by 8). After [`GROW_AFTER`]
//! consecutive steps with the estimate below [`GROW_BELOW`] the step doubles. Whatever the
//! estimate, a step never exceeds `2 pi / (steps_per_excitation_cycle |w_exc|)`
//! ([`SolverParams::exc_cap`]) and never passes `t_end`.
//!
//! A motor modelled by its windings adds the fluxes' own estimate, the trapezoidal rule's
//! `dt^3/12 |psi'''|` from the flux rates' second difference over the step and the last
//! accepted one, on the rated flux (`windings::flux_error`): the stator's line-frequency
//! transients after a switching, which the train's coordinates barely show, set the step
//! there. A step never passes the next switching of the events (it lands on the tick that
//! the fixed steps' rule, the step end nearest the switching's time, gives), and after a
//! switching the steps start again from the smallest (the estimate has no history across
//! it). Measured on the illustrative presets at a tolerance of 1e-6: `induction-bus-transfer`
//! meets SPEC.md 4.1's targets in 29,000 steps against 80,000 fixed 50 us ones, its run mostly
//! steady between its events. The synchronous presets would take a quarter of their fixed
//! steps, but there rounding turns an accept-or-reject decision at the tolerance's edge and
//! their ill-conditioned pull-in follows it, so the backends part; they keep fixed steps
//! (README, "Electrical events").
//!
//! # Explicit step
//!
//! `[simulation] integrator = "rk4"` replaces the Newmark step by the classical Runge-Kutta
//! method of order 4 on `q' = v`, `v' = x(q, v, theta)`, `theta' = phase_k (phase_w - v_0)`
//! (`step::step_rk4`, and `STEP_EXPLICIT` in the WGSL kernel). The accelerations of a state
//! are the Newton update of the residual at `x = 0` with the constants of `b = g = 0`: the
//! same `evaluate` with the bare inertia matrix in the elimination (the initial
//! accelerations at rest are found this way for every integrator). A step takes four
//! evaluations: its start's accelerations are the last step's end's, three give the stages,
//! one at the new state gives the accelerations and forces the observer sees (exact there,
//! not extrapolated) and the next step's first stage. The phase's stages advance by the
//! previous stage's slip, the phase itself by the stages' weighted slip, split as Newmark's.
//! Fixed steps only, a curves motor only, and `w_max dt <= 1` on the train's highest mode
//! (`scenario::resolve`). Measured cost and accuracy: README, "Integrators".
//!
//! Decisions where SPEC.md is silent: the cap of 20 steps per excitation cycle is there
//! because the local estimate does not see the error that decides `t_pullin_s`: the phase of
//! the motor's speed ripple at twice the slip frequency, accumulated over the whole run-up
//! (measured on paper-fig15 against a 0.0625 ms run: 1 ms steps in the first 3 s alone move
//! pull-in by 2.3 ms; 2 ms steps after the resonance crossing alone by 13 ms, while the peaks
//! stay within 1e-3 at 2 ms everywhere).

// Index loops over the parallel per-node arrays are kept: they are the loops of the WGSL
// kernel, written the same way on both sides.
#![allow(clippy::needless_range_loop)]

use super::step;
use crate::model::params::{SolverParams, MAX_COUPLINGS, MAX_NODES, NO_COUPLING};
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
/// Arrays are indexed by node (`0 .. n_nodes`); per-element arrays by the element's child node
/// (index 0 unused), all referred to motor speed. Twists, speeds and increments are those of
/// the accepted state. The torques, the rubber deflections and the excitation frequency come
/// from the last Newton evaluation, whose iterate differs from the accepted one by less than
/// the Newton tolerance (relative); an observer that needs them exact at the accepted state
/// (e.g. an energy balance to 1e-12) runs with a tighter `newton_tol`.
#[derive(Clone, Copy, Debug)]
pub struct StepState<F, const N: usize = MAX_NODES> {
    /// Step index (0 = initial state).
    pub step: u64,
    /// Time [s].
    pub t: F,
    /// Length of the step that ended here [s] (0 at step 0).
    pub dt: F,
    /// Nodes in use.
    pub n_nodes: usize,
    /// Node speeds [rad/s].
    pub w: [F; N],
    /// Node angle increments over the last step [rad] (zero at step 0).
    pub dphi: [F; N],
    /// Element twists `q_i` [rad].
    pub twist: [F; N],
    /// Element twist rates [rad/s] (index 0: the motor speed).
    pub twist_rate: [F; N],
    /// Element twist accelerations [rad/s^2] (index 0: the motor acceleration).
    pub twist_acc: [F; N],
    /// Element elastic stiffness `dT_s/dq` at the evaluation [N m/rad].
    pub elastic_stiffness: [F; N],
    /// Element elastic torques (a coupling's `T_s`, a linear element's `K' q`) [N m].
    pub elastic_torque: [F; N],
    /// Element total torques [N m].
    pub torque: [F; N],
    /// Element total damping coefficients `dT/dq'` at the evaluation [N m s/rad].
    pub damping: [F; N],
    /// Their rates `dc/dt` along the motion (a rubber's tangent stiffness and the damping
    /// laws' frequency change) [N m/rad]: the total torque's rate is
    /// `k_s q' + c q'' + (dc/dt) q'`.
    pub damping_rate: [F; N],
    /// Load torque on each node [N m] (acts as `-T_L`).
    pub load: [F; N],
    /// Rubber share of each coupling slot's physical twist [rad].
    pub rubber_deflection: [F; MAX_COUPLINGS],
    /// Motor torque `T_m` [N m].
    pub motor_torque: F,
    /// Its rate `dT_m/dt` [N m/s] (speed and phase terms).
    pub motor_torque_rate: F,
    /// Excitation frequency `w_exc = 2 w_l (1 - w_0/w_syn)` [rad/s].
    pub w_exc: F,
    /// Excitation phase, wrapped to [-pi, pi) [rad]; for a motor modelled by its windings
    /// the supply's angle from the rotor's d axis.
    pub theta: F,
    /// A motor modelled by its windings: the stator's phase currents a, b, c [A] (zero for
    /// the curves model).
    pub phase_current: [F; 3],
    /// A motor modelled by its windings: the terminal voltage, the amplitude of its space
    /// vector (the peak phase voltage of a balanced set) [V] (zero for the curves model).
    pub terminal_voltage: F,
}

impl<F: Real, const N: usize> StepState<F, N> {
    /// Total load torque `sum_i T_L,i` [N m].
    pub fn load_total(&self) -> F {
        self.load[..self.n_nodes]
            .iter()
            .fold(F::zero(), |a, &b| a + b)
    }

    /// The same state with arrays of [`MAX_NODES`] (entries beyond `N` zero).
    pub fn widen(&self) -> StepState<F> {
        let wide = |a: &[F; N]| {
            let mut w = [F::zero(); MAX_NODES];
            w[..N].copy_from_slice(a);
            w
        };
        StepState {
            step: self.step,
            t: self.t,
            dt: self.dt,
            n_nodes: self.n_nodes,
            w: wide(&self.w),
            dphi: wide(&self.dphi),
            twist: wide(&self.twist),
            twist_rate: wide(&self.twist_rate),
            twist_acc: wide(&self.twist_acc),
            elastic_stiffness: wide(&self.elastic_stiffness),
            elastic_torque: wide(&self.elastic_torque),
            torque: wide(&self.torque),
            damping: wide(&self.damping),
            damping_rate: wide(&self.damping_rate),
            load: wide(&self.load),
            rubber_deflection: self.rubber_deflection,
            motor_torque: self.motor_torque,
            motor_torque_rate: self.motor_torque_rate,
            w_exc: self.w_exc,
            theta: self.theta,
            phase_current: self.phase_current,
            terminal_voltage: self.terminal_voltage,
        }
    }
}

/// A per-step consumer (metrics, traces, test recorders).
pub trait Observer<F: Real> {
    /// Called for the initial state and after every accepted step.
    fn observe(&mut self, s: &StepState<F>);

    /// [`Observer::observe`] for a run whose arrays have `N` nodes (`N = s.n_nodes`, or
    /// [`MAX_NODES`] for any count): the integrator calls this one, so that an observer whose
    /// per-step cost matters can take the exact arrays and unroll its node loops on `N`
    /// (`each_node!`). By default the state is widened to [`MAX_NODES`] for
    /// [`Observer::observe`].
    #[inline(always)]
    fn observe_n<const N: usize>(&mut self, s: &StepState<F, N>) {
        self.observe(&s.widen());
    }
}

impl<F: Real, A: Observer<F>, B: Observer<F>> Observer<F> for (A, B) {
    #[inline(always)]
    fn observe(&mut self, s: &StepState<F>) {
        self.0.observe(s);
        self.1.observe(s);
    }

    #[inline(always)]
    fn observe_n<const N: usize>(&mut self, s: &StepState<F, N>) {
        self.0.observe_n::<N>(s);
        self.1.observe_n::<N>(s);
    }
}

impl<F: Real, O: Observer<F>> Observer<F> for &mut O {
    #[inline(always)]
    fn observe(&mut self, s: &StepState<F>) {
        (**self).observe(s);
    }

    #[inline(always)]
    fn observe_n<const N: usize>(&mut self, s: &StepState<F, N>) {
        (**self).observe_n::<N>(s);
    }
}

/// An observer that ignores every step.
pub struct Nothing;

impl<F: Real> Observer<F> for Nothing {
    #[inline(always)]
    fn observe(&mut self, _s: &StepState<F>) {}

    #[inline(always)]
    fn observe_n<const N: usize>(&mut self, _s: &StepState<F, N>) {}
}

/// Summary of one integration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunInfo<F> {
    /// How it ended.
    pub status: Status,
    /// Accepted steps.
    pub steps: u64,
    /// Rejected step attempts (adaptive steps only).
    pub rejected: u64,
    /// Shortest and longest accepted step [s].
    pub dt_range: (F, F),
    /// Largest Newton iteration count of any step.
    pub newton_iters_max: u32,
    /// Total Newton iterations.
    pub newton_iters_total: u64,
    /// Pull-in time, interpolated within the step [s].
    pub t_pullin: Option<F>,
    /// A salient motor modelled by its windings: the pull-in verdict's margin at the run's
    /// end [s] (`model::machine::Synchronism::margin`; `None` otherwise).
    pub pullin_margin: Option<F>,
    /// Time of the last accepted step [s].
    pub t_last: F,
}

/// What the step knows of the tree's shape: read from the parameters (any tree), or constant
/// for the paper's shapes, so that after unrolling every index, element kind and load flag is
/// a constant, the per-node arrays live in registers and the untaken branches vanish
/// (measured: the runtime lookups cost a quarter of a step on the paper's four-node
/// dual-absorber train, and the runtime kind and load tests another 15 %).
pub(super) trait Shape {
    /// Whether node 1 is the only node besides the root whose condensed row is not fixed, and
    /// a child of the root: the two free rows are then solved together by Cramer's rule, with
    /// one division and both corrections in parallel, instead of two dependent divisions
    /// (node 1's pivot, then the root's).
    const PAIR: bool = false;
    /// Whether the motor is modelled by its windings (their fluxes are integrated with the
    /// train, `super::windings`), not by its torque curves.
    const WINDINGS: bool = false;
    /// Node `i`'s parent.
    fn parent<F: Real>(p: &SolverParams<F>, i: usize) -> usize;
    /// The coupling slot of the element into node `i` ([`NO_COUPLING`]: a linear element).
    fn slot<F: Real>(p: &SolverParams<F>, i: usize) -> usize;
    /// Whether the linear element into node `i` follows the magnifier law.
    fn magnified<F: Real>(p: &SolverParams<F>, i: usize) -> bool;
    /// Whether node `i`'s condensed row is constant (see `step::Consts::fixed`).
    fn fixed(fixed: &[bool], i: usize) -> bool;
    /// Node `i`'s share of the load (the step reads whether it is positive: structure; the
    /// value is `step::StepParams::load_share`).
    fn load_share<F: Real>(p: &SolverParams<F>, i: usize) -> F;
    /// Couplings in use.
    fn n_couplings<F: Real>(p: &SolverParams<F>) -> usize;
    /// The node of coupling slot `s`.
    fn coupling_node<F: Real>(p: &SolverParams<F>, s: usize) -> usize;
}

/// Any tree: everything from the parameters.
pub(super) struct AnyTree;
impl Shape for AnyTree {
    #[inline(always)]
    fn parent<F: Real>(p: &SolverParams<F>, i: usize) -> usize {
        p.parent[i]
    }
    #[inline(always)]
    fn slot<F: Real>(p: &SolverParams<F>, i: usize) -> usize {
        p.coupling_slot[i]
    }
    #[inline(always)]
    fn magnified<F: Real>(p: &SolverParams<F>, i: usize) -> bool {
        p.magnifier_stiffness[i] > F::zero()
    }
    #[inline(always)]
    fn fixed(fixed: &[bool], i: usize) -> bool {
        fixed[i]
    }
    #[inline(always)]
    fn load_share<F: Real>(p: &SolverParams<F>, i: usize) -> F {
        p.load_share[i]
    }
    #[inline(always)]
    fn n_couplings<F: Real>(p: &SolverParams<F>) -> usize {
        p.n_couplings
    }
    #[inline(always)]
    fn coupling_node<F: Real>(p: &SolverParams<F>, s: usize) -> usize {
        p.couplings[s].node
    }
}

/// Any tree driven by a motor modelled by its windings.
pub(super) struct Electric;
impl Shape for Electric {
    const WINDINGS: bool = true;
    #[inline(always)]
    fn parent<F: Real>(p: &SolverParams<F>, i: usize) -> usize {
        AnyTree::parent(p, i)
    }
    #[inline(always)]
    fn slot<F: Real>(p: &SolverParams<F>, i: usize) -> usize {
        AnyTree::slot(p, i)
    }
    #[inline(always)]
    fn magnified<F: Real>(p: &SolverParams<F>, i: usize) -> bool {
        AnyTree::magnified(p, i)
    }
    #[inline(always)]
    fn fixed(fixed: &[bool], i: usize) -> bool {
        AnyTree::fixed(fixed, i)
    }
    #[inline(always)]
    fn load_share<F: Real>(p: &SolverParams<F>, i: usize) -> F {
        AnyTree::load_share(p, i)
    }
    #[inline(always)]
    fn n_couplings<F: Real>(p: &SolverParams<F>) -> usize {
        AnyTree::n_couplings(p)
    }
    #[inline(always)]
    fn coupling_node<F: Real>(p: &SolverParams<F>, s: usize) -> usize {
        AnyTree::coupling_node(p, s)
    }
}

/// The paper's shapes: the motor (node 0), the compressor (node 1, behind coupling slot 0 with
/// ratio 1 and no parallel damper, carrying the whole load), and `N - 2` rings as nodes 2 and 3,
/// on nodes `R0` and `R1`. Every ring is a plain linear element (no magnifier law), so its row
/// is fixed. [`Paper::matches`] checks a train against the shape before the specialised step
/// runs it.
pub(super) struct Paper<const N: usize, const R0: usize, const R1: usize>;
impl<const N: usize, const R0: usize, const R1: usize> Paper<N, R0, R1> {
    const PARENT: [usize; 4] = [0, 0, R0, R1];

    /// Whether `p` has this shape.
    pub(super) fn matches<F: Real>(p: &SolverParams<F>) -> bool {
        let zero = F::zero();
        p.n_nodes == N
            && p.n_train == 2
            && p.n_couplings == 1
            && p.couplings[0].node == 1
            && p.coupling_slot[1] == 0
            && p.parent[1] == 0
            && p.load_share[0] == zero
            && p.load_share[1] == F::one()
            && p.ratio[1] == F::one()
            && p.damping[1] == zero
            && (2..N).all(|i| {
                p.parent[i] == Self::PARENT[i]
                    && p.coupling_slot[i] == NO_COUPLING
                    && p.load_share[i] == zero
                    && p.magnifier_stiffness[i] == zero
            })
    }
}
impl<const N: usize, const R0: usize, const R1: usize> Shape for Paper<N, R0, R1> {
    const PAIR: bool = true;
    #[inline(always)]
    fn parent<F: Real>(_p: &SolverParams<F>, i: usize) -> usize {
        Self::PARENT[i]
    }
    #[inline(always)]
    fn slot<F: Real>(_p: &SolverParams<F>, i: usize) -> usize {
        if i == 1 {
            0
        } else {
            NO_COUPLING
        }
    }
    #[inline(always)]
    fn magnified<F: Real>(_p: &SolverParams<F>, _i: usize) -> bool {
        false
    }
    #[inline(always)]
    fn fixed(_fixed: &[bool], i: usize) -> bool {
        i >= 2
    }
    #[inline(always)]
    fn load_share<F: Real>(_p: &SolverParams<F>, i: usize) -> F {
        if i == 1 {
            F::one()
        } else {
            F::zero()
        }
    }
    #[inline(always)]
    fn n_couplings<F: Real>(_p: &SolverParams<F>) -> usize {
        1
    }
    #[inline(always)]
    fn coupling_node<F: Real>(_p: &SolverParams<F>, _s: usize) -> usize {
        1
    }
}

/// Largest node count whose per-node loops are unrolled by hand (see [`each_node`]).
pub(crate) const UNROLL_NODES: usize = 4;
const _: () = assert!(UNROLL_NODES == 4, "each_node! writes out four copies");

/// `for i in lo..n` (`rev`: from `n - 1` down) over the nodes, written out for arrays of at
/// most [`UNROLL_NODES`] nodes so that every `i` is a constant in its copy of the body. LLVM
/// unrolls neither the step's node loops (their bodies are too large) nor a closure called
/// four times (it outlines it), which leaves the per-node arrays on the stack and every shape
/// test at run time (measured: a third more instructions per paper-train step).
macro_rules! each_node {
    (@at $i:ident = $k:literal, $lo:expr, $n:expr, $body:block) => {{
        let $i: usize = $k;
        let (lo_, n_): (usize, usize) = ($lo, $n);
        if $i >= lo_ && $i < n_ $body
    }};
    ($N:expr, $lo:expr, $n:expr, fwd, |$i:ident| $body:block) => {
        if $N <= $crate::solver::UNROLL_NODES {
            let n_ = $N.min($n);
            each_node!(@at $i = 0, $lo, n_, $body);
            each_node!(@at $i = 1, $lo, n_, $body);
            each_node!(@at $i = 2, $lo, n_, $body);
            each_node!(@at $i = 3, $lo, n_, $body);
        } else {
            for $i in $lo..$n $body
        }
    };
    ($N:expr, $lo:expr, $n:expr, rev, |$i:ident| $body:block) => {
        if $N <= $crate::solver::UNROLL_NODES {
            let n_ = $N.min($n);
            each_node!(@at $i = 3, $lo, n_, $body);
            each_node!(@at $i = 2, $lo, n_, $body);
            each_node!(@at $i = 1, $lo, n_, $body);
            each_node!(@at $i = 0, $lo, n_, $body);
        } else {
            for $i in ($lo..$n).rev() $body
        }
    };
}
pub(crate) use each_node;

/// Steps between folds of the low part of the split accumulators into the high part.
///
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
pub const FOLD_STEPS: u64 = 256;

/// A phase's low part is folded into its high part once it exceeds this [rad] (the split
/// phase of `step::advance_phase`: the slip phase and the supply's).
pub const PHASE_FOLD: f64 = 1.0 / 16.0;

/// A phase beyond this [rad] before its wrap to [-pi, pi) is taken as a diverged run's
/// (`step::wrap_phase`: NaN on the CPU, beyond the kernel's finite bound in the WGSL; the run
/// ends as non-finite). A step's phase increment is at most `2 w_line dt` (a fraction of a
/// turn at every admitted step) and every input angle lies within a turn: 64 pi is far
/// beyond both, yet the wrap's loops stay short.
pub const PHASE_WRAP_LIMIT: f64 = 64.0 * std::f64::consts::PI;

/// `2 pi` minus the `f64` nearest it (`2 pi` to 33 digits less `std::f64::consts::TAU`): the
/// low part of the Cody-Waite split by which a split phase is kept in [-pi, pi).
pub const TAU_LO_64: f64 = 2.449_293_598_294_706_4e-16;

/// The cubic Hermite interpolant of one step, `y(s)` for `s` in [0, 1], from the values
/// `y0`, `y1` and the derivatives `d0`, `d1` at the two ends, both in units of `s` (the time
/// derivative times the step).
#[derive(Clone, Copy, Debug)]
pub struct Hermite<F> {
    c: [F; 4],
}

impl<F: Real> Hermite<F> {
    /// The interpolant of `(y0, d0)` to `(y1, d1)`.
    #[inline(always)]
    pub fn new(y0: F, y1: F, d0: F, d1: F) -> Self {
        let dy = y1 - y0;
        let c2 = F::c(3.0) * dy - (d0 + d0) - d1;
        let c3 = d0 + d1 - (dy + dy);
        Self {
            c: [y0, d0, c2, c3],
        }
    }

    /// `y(s)`.
    #[inline(always)]
    pub fn at(&self, s: F) -> F {
        let c = &self.c;
        c[0] + s * (c[1] + s * (c[2] + s * c[3]))
    }

    /// `y'(s)` (per unit `s`).
    #[inline(always)]
    pub fn slope(&self, s: F) -> F {
        let c = &self.c;
        c[1] + s * (F::c(2.0) * c[2] + s * F::c(3.0) * c[3])
    }

    /// Where `y(s) = level` in [0, `s_hi`], for `y(0) < level <= y(s_hi)` and `y` rising
    /// there: linear first guess, then three Newton steps, kept in [0, `s_hi`].
    #[inline(always)]
    fn crossing_below(&self, level: F, s_hi: F, y_hi: F) -> F {
        let zero = F::zero();
        let y0 = self.c[0];
        let mut s = if y_hi != y0 {
            (s_hi * (level - y0) / (y_hi - y0)).max(zero).min(s_hi)
        } else {
            s_hi
        };
        for _ in 0..3 {
            let d = self.slope(s);
            if d > zero {
                s = (s - (self.at(s) - level) / d).max(zero).min(s_hi);
            }
        }
        s
    }
}

/// The first rising crossing of `level` inside a step, on its cubic Hermite interpolant (see
/// [`Hermite`]): `s` in (0, 1] where `y` first reaches `level`, for `y0 < level`, when the step
/// ends at or above it or when its interior maximum reaches it (a grazing crossing, which a
/// test at the step ends misses). `None` when `y` stays below.
#[inline(always)]
pub fn first_crossing<F: Real>(y0: F, y1: F, d0: F, d1: F, level: F) -> Option<F> {
    if y0 >= level {
        return None;
    }
    let h = Hermite::new(y0, y1, d0, d1);
    if d0 > F::zero() {
        if let Some((s, y)) = turning_point(y0, y1, d0, d1) {
            if y >= level {
                return Some(h.crossing_below(level, s, y));
            }
        }
    }
    (y1 >= level).then(|| h.crossing_below(level, F::one(), y1))
}

/// Where the step's cubic Hermite interpolant (see [`Hermite`]) passes `level`, `s` in [0, 1],
/// for `y0` and `y1` on either side of it, rising or falling (a band's edge passed by the
/// motor speed: [`crate::model::machine::Synchronism`]).
#[inline(always)]
pub fn crossing<F: Real>(y0: F, y1: F, d0: F, d1: F, level: F) -> F {
    if y0 <= y1 {
        Hermite::new(y0, y1, d0, d1).crossing_below(level, F::one(), y1)
    } else {
        Hermite::new(-y0, -y1, -d0, -d1).crossing_below(-level, F::one(), -y1)
    }
}

/// The interior turning point of the step's cubic Hermite interpolant (see [`Hermite`]), where
/// its slope changes sign between the ends (`d0` and `d1` of opposite signs, `d1` may be 0):
/// `(s, y(s))`. The sign test comes first: most steps have no turning point.
///
/// The slope `p(s) = d0 + 2 c2 s + 3 c3 s^2` is quadratic and of opposite signs at the ends, so
/// it has exactly one root in (0, 1]. It is taken as the root of the slope's chord,
/// `s0 = d0 / (d0 - d1)`, refined by one Newton step on `p` (kept when it stays in [0, 1], else
/// `s0`): no square root and no branch on which root of the quadratic is inside, which costs
/// the SIMD lanes of the device kernel less (measured 7 % of the lavapipe step). `y` is
/// stationary at the root, so the value's error is second order in the root's: on a sinusoid
/// resolved by 8 or more steps per period the turning value agrees with the exact root's to
/// 1e-9 of the amplitude (`engine/tests/engine/integrator.rs`).
#[inline(always)]
pub fn turning_point<F: Real>(y0: F, y1: F, d0: F, d1: F) -> Option<(F, F)> {
    let zero = F::zero();
    if !((d0 > zero && d1 <= zero) || (d0 < zero && d1 >= zero)) {
        return None;
    }
    let h = Hermite::new(y0, y1, d0, d1);
    let b = F::c(2.0) * h.c[2];
    let a = F::c(3.0) * h.c[3];
    let s0 = d0 / (d0 - d1);
    let p = d0 + s0 * (b + s0 * a);
    let dp = b + F::c(2.0) * a * s0;
    let s1 = if dp != zero { s0 - p / dp } else { s0 };
    let s = if s1 >= zero && s1 <= F::one() { s1 } else { s0 };
    Some((s, h.at(s)))
}

/// Suzuki's fractal composition of the symmetric average-acceleration step (order 4,
/// [`crate::model::Integrator::Newmark4`]): substeps `G1 h, G1 h, G3 h, G1 h, G1 h`,
/// `G1 = 1/(4 - 4^(1/3))`.
pub const COMPOSE_G1: f64 = 0.414_490_771_794_375_7;
/// The middle substep's factor, `1 - 4 G1` (negative: backwards in time).
pub const COMPOSE_G3: f64 = 1.0 - 4.0 * COMPOSE_G1;

/// Every `NEWTON_REFRESH`-th step (by index) takes a second Newton update to measure Newton's
/// quadratic constant again; the others may end after one.
pub const NEWTON_REFRESH: u32 = 8;

/// Safety factor on the error estimate `C |dx_1|^2` of a one-update step.
pub const NEWTON_MARGIN: f64 = 4.0;

/// Error ratio below which a step may double (`2^3 x` it stays under 1/2).
pub const GROW_BELOW: f64 = 1.0 / 16.0;

/// Consecutive steps below [`GROW_BELOW`] before the step doubles.
pub const GROW_AFTER: u32 = 2;

/// Integrates one start-up from rest to pull-in or `t_end`, streaming every step to `obs`.
///
/// ```
/// use torsim_engine::{scenario::Scenario, solver::integrate, model::SolverParams};
/// let train = Scenario::preset("paper-fig08").unwrap().resolve().unwrap();
/// let p = SolverParams::<f64>::from_train(&train);
/// let mut steps = 0u64;
/// struct Count<'a>(&'a mut u64);
/// impl torsim_engine::solver::Observer<f64> for Count<'_> {
///     fn observe(&mut self, _s: &torsim_engine::solver::StepState<f64>) { *self.0 += 1; }
/// }
/// let info = integrate(&p, &mut Count(&mut steps));
/// assert!(info.t_pullin.is_some());
/// assert_eq!(steps, info.steps + 1);
/// ```
pub fn integrate<F: Real, O: Observer<F>>(p: &SolverParams<F>, obs: &mut O) -> RunInfo<F> {
    // Specialised on the node count (2 to 4 nodes: every loop unrolls, every array is exact)
    // and on the paper's shapes (every index, element kind and load flag a constant); any
    // other tree runs the general loops.
    match Specialised::of(p) {
        Specialised::Paper2 => integrate_n::<F, O, 2, Paper<2, 0, 0>>(p, obs),
        Specialised::Paper3Motor => integrate_n::<F, O, 3, Paper<3, 0, 0>>(p, obs),
        Specialised::Paper3Far => integrate_n::<F, O, 3, Paper<3, 1, 0>>(p, obs),
        Specialised::Paper4 => integrate_n::<F, O, 4, Paper<4, 0, 1>>(p, obs),
        Specialised::Any2 => integrate_n::<F, O, 2, AnyTree>(p, obs),
        Specialised::Any3 => integrate_n::<F, O, 3, AnyTree>(p, obs),
        Specialised::Any4 => integrate_n::<F, O, 4, AnyTree>(p, obs),
        Specialised::AnyMax => integrate_n::<F, O, MAX_NODES, AnyTree>(p, obs),
        Specialised::Electric3 => integrate_n::<F, O, 3, Electric>(p, obs),
        Specialised::Electric => integrate_n::<F, O, MAX_NODES, Electric>(p, obs),
    }
}

/// Which specialisation of the step [`integrate`] runs a train on (the batched path,
/// [`super::batch`], groups samples by it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(super) enum Specialised {
    /// The paper's two-inertia train.
    Paper2,
    /// One ring, on the motor.
    Paper3Motor,
    /// One ring, on the compressor.
    Paper3Far,
    /// The dual absorber.
    Paper4,
    /// Any tree of two nodes.
    Any2,
    /// Any tree of three nodes.
    Any3,
    /// Any tree of four nodes.
    Any4,
    /// Any tree (runtime node loops).
    AnyMax,
    /// Any tree of three nodes driven by a motor modelled by its windings (the presets'
    /// size: the node loops written out).
    Electric3,
    /// Any tree driven by a motor modelled by its windings (runtime node loops).
    Electric,
}

impl Specialised {
    /// The specialisation of `p`.
    pub(super) fn of<F: Real>(p: &SolverParams<F>) -> Self {
        if p.has_windings {
            return if p.n_nodes == 3 {
                Self::Electric3
            } else {
                Self::Electric
            };
        }
        match p.n_nodes {
            2 if Paper::<2, 0, 0>::matches(p) => Self::Paper2,
            3 if Paper::<3, 0, 0>::matches(p) => Self::Paper3Motor,
            3 if Paper::<3, 1, 0>::matches(p) => Self::Paper3Far,
            4 if Paper::<4, 0, 1>::matches(p) => Self::Paper4,
            2 => Self::Any2,
            3 => Self::Any3,
            4 => Self::Any4,
            _ => Self::AnyMax,
        }
    }
}

/// [`integrate`] on the general loops whatever the train (arrays of [`MAX_NODES`], parents and
/// element kinds read from `p`, the plain elimination): the reference that the specialised
/// code of [`integrate`] is tested against (same results up to rounding).
pub fn integrate_any_tree<F: Real, O: Observer<F>>(p: &SolverParams<F>, obs: &mut O) -> RunInfo<F> {
    integrate_n::<F, O, MAX_NODES, AnyTree>(p, obs)
}

/// [`integrate`] with arrays of `N` nodes (`N = n_nodes`, or [`MAX_NODES`] with runtime loops).
/// Kept out of line: one function per shape, rather than all of them inlined into the
/// dispatch of [`integrate`].
#[inline(never)]
fn integrate_n<F: Real, O: Observer<F>, const N: usize, P: Shape>(
    p: &SolverParams<F>,
    obs: &mut O,
) -> RunInfo<F> {
    let n = if N == MAX_NODES { p.n_nodes } else { N };
    step::run_one::<F, O, N, P>(p, n, obs)
}
