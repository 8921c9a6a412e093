//! The batched CPU integrator: a group of samples of one tree shape integrated in lock-step
//! over [`LANES`] SIMD lanes, each lane computing exactly what [`integrate`] computes for its
//! sample (the same operations in the same order: the same results, bit for bit where the
//! scalar code's own specialisation is the same; the tests hold it to 1e-12).
//!
//! # Design
//!
//! - **Structure of arrays.** Every per-node quantity is a [`V`], one `f64` per lane: the
//!   state (twists, speeds, split accumulators, accelerations, phase), the per-sample
//!   parameters ([`LaneParams`]: inertias, stiffnesses, curve coefficients, ...) and the
//!   per-step constants of the Newton matrix ([`ConstsV`], per lane because each lane has its
//!   own step). The predictors, the residual and Newton matrix, the leaf-to-root elimination,
//!   the Newton update, the extrapolation of the forces and the accumulation are written once
//!   on [`V`], as the scalar [`super::newmark`] code is written on `f64`, and compile to packed
//!   instructions.
//! - **Shape.** The lanes of a group share the tree's structure ([`ShapeKey`]: node count,
//!   parents, element kinds, which nodes are loaded, coupling kinds, step control) and the
//!   step's specialisation (the paper's shapes with every index a constant, or any tree), so
//!   every branch on structure is taken by all lanes together. Values (inertias, stiffnesses,
//!   curves, steps, tolerances) may differ from lane to lane. A group member of another shape
//!   runs on the scalar path.
//! - **Masking.** Data-dependent branches of the scalar code become lane selects (the clipped
//!   speed, the damping frequency, the convergence of the series solve). Newton runs while
//!   any lane iterates; a lane that has converged (or failed, or reached its bound) is masked:
//!   its iterate, its last evaluation and its series-solve guess stay as they were, so every
//!   lane takes exactly the updates the scalar code takes. Each lane keeps its own step level,
//!   rejections, Newton constant and counters; an attempt that a lane rejects leaves its state
//!   unchanged while the other lanes accept theirs.
//! - **Per-lane scalar parts.** The sine and cosine of the phase and the load's `tanh` (libm
//!   calls), the step control decisions, Newton's stopping tests, and the observer (metrics,
//!   rainflow) run lane by lane on plain `f64`: they are branchy, and the observer is the
//!   caller's [`Observer`], handed each lane's [`StepState`] as the scalar path hands it.
//! - **Refill.** A lane whose sample has ended takes the next sample of the group, so the
//!   lanes stay busy until the group's last samples. With fixed steps a new sample starts only
//!   on a group iteration that is a multiple of [`NEWTON_REFRESH`]: then every lane's step
//!   index is the same modulo [`NEWTON_REFRESH`], and the lanes take the refresh steps' second
//!   Newton update together instead of each at its own (a lane waits at most 7 steps of a run
//!   of tens of thousands).
//! - **Dispatch.** The release build targets baseline x86-64 (SSE2: two lanes a register). On a
//!   CPU with AVX2 (checked once per group with `is_x86_feature_detected!`) the kernel runs a
//!   copy compiled with `#[target_feature(enable = "avx2")]`, where the lane loops become
//!   `ymm` instructions. Neither copy contracts a product and a sum into an FMA (Rust never
//!   does without `mul_add`), so both give the scalar code's results.
//!
//! The phase wrap of a lane whose phase is not finite does nothing, as the scalar
//! `wrap_phase` does; the lane then ends as [`Status::NonFinite`].

// Index loops over the parallel per-node arrays are kept, as in `newmark`.
#![allow(clippy::needless_range_loop)]

use super::lanes::{M, V};
use super::newmark::{
    evaluate, fill_state, first_crossing, fold, integrate, tanh_sat, AnyTree, Consts, Eval,
    Observer, Paper, RunInfo, Shape, Specialised, Status, StepState, FOLD_STEPS, GROW_AFTER,
    GROW_BELOW, NEWTON_MARGIN, NEWTON_REFRESH,
};
use crate::model::curves::{estrin8, powers, Shifted};
use crate::model::params::{SolverParams, LOAD_TANH_SPEED, MAX_COUPLINGS, MAX_NODES, NO_COUPLING};
use crate::model::DEG_PER_RAD;
use crate::solver::{each_node, UNROLL_NODES};

pub use super::lanes::LANES;

const C: usize = MAX_COUPLINGS;
const Z: V = V::ZERO;

/// What the lanes of one group must share: the tree's structure and the step's
/// specialisation (module docs, "Shape"). Two samples with equal keys run in one group.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ShapeKey {
    kind: Specialised,
    n_nodes: usize,
    parent: [usize; MAX_NODES],
    slot: [usize; MAX_NODES],
    /// Per node: magnifier stiffness non-zero, positive; load share non-zero, positive.
    flags: [[bool; 4]; MAX_NODES],
    n_couplings: usize,
    coupling_node: [usize; C],
    /// Per coupling: polynomial rubber, gear damper.
    coupling_kind: [[bool; 2]; C],
    adaptive: bool,
}

impl ShapeKey {
    /// The key of `p`.
    pub fn of(p: &SolverParams<f64>) -> Self {
        Self {
            kind: Specialised::of(p),
            n_nodes: p.n_nodes,
            parent: p.parent,
            slot: p.coupling_slot,
            flags: std::array::from_fn(|i| {
                let (m, s) = (p.magnifier_stiffness[i], p.load_share[i]);
                [m != 0.0, m > 0.0, s != 0.0, s > 0.0]
            }),
            n_couplings: p.n_couplings,
            coupling_node: std::array::from_fn(|s| p.couplings[s].node),
            coupling_kind: std::array::from_fn(|s| {
                let c = &p.couplings[s];
                [c.polynomial, c.gear_damping_inv > 0.0]
            }),
            adaptive: p.adaptive,
        }
    }
}

/// Splits `params` into groups of at most `size` samples of one [`ShapeKey`] each (indices
/// into `params`, in input order within a shape).
pub fn groups(params: &[SolverParams<f64>], size: usize) -> Vec<Vec<usize>> {
    let mut classes: Vec<(ShapeKey, Vec<usize>)> = vec![];
    for (i, p) in params.iter().enumerate() {
        let key = ShapeKey::of(p);
        match classes.iter_mut().find(|(k, _)| *k == key) {
            Some((_, members)) => members.push(i),
            None => classes.push((key, vec![i])),
        }
    }
    classes
        .into_iter()
        .flat_map(|(_, members)| {
            members
                .chunks(size.max(1))
                .map(<[usize]>::to_vec)
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Integrates the samples `members` (indices into `params`) as one group: `start(i)` makes
/// sample `i`'s observer when a lane takes it, `finish(i, observer, info)` receives it when
/// the sample has ended (in the order the samples end). Each sample sees exactly the steps
/// [`integrate`] would show it. Members whose [`ShapeKey`] differs from the first member's
/// run on the scalar path.
///
/// ```
/// use torsim_engine::{scenario::Scenario, solver::{integrate, batch, Nothing}, model::SolverParams};
/// let train = Scenario::preset("paper-fig08").unwrap().resolve().unwrap();
/// let p = SolverParams::<f64>::from_train(&train);
/// let params = vec![p; 5];
/// let mut infos = vec![None; 5];
/// batch::integrate_group(&params, &[0, 1, 2, 3, 4], |_| Nothing, |i, _, info| infos[i] = Some(info));
/// assert!(infos.iter().all(|i| *i == Some(integrate(&p, &mut Nothing))));
/// ```
pub fn integrate_group<O, S, D>(
    params: &[SolverParams<f64>],
    members: &[usize],
    mut start: S,
    mut finish: D,
) where
    O: Observer<f64>,
    S: FnMut(usize) -> O,
    D: FnMut(usize, O, RunInfo<f64>),
{
    let Some(&first) = members.first() else {
        return;
    };
    let key = ShapeKey::of(&params[first]);
    let (same, other): (Vec<usize>, Vec<usize>) = members
        .iter()
        .partition(|&&i| ShapeKey::of(&params[i]) == key);
    for i in other {
        let mut obs = start(i);
        let info = integrate(&params[i], &mut obs);
        finish(i, obs, info);
    }
    let g = Group {
        params,
        members: &same,
    };
    match key.kind {
        Specialised::Paper2 => kernel::<O, S, D, 2, Paper<2, 0, 0>>(g, &mut start, &mut finish),
        Specialised::Paper3Motor => {
            kernel::<O, S, D, 3, Paper<3, 0, 0>>(g, &mut start, &mut finish)
        }
        Specialised::Paper3Far => kernel::<O, S, D, 3, Paper<3, 1, 0>>(g, &mut start, &mut finish),
        Specialised::Paper4 => kernel::<O, S, D, 4, Paper<4, 0, 1>>(g, &mut start, &mut finish),
        Specialised::Any2 => kernel::<O, S, D, 2, AnyTree>(g, &mut start, &mut finish),
        Specialised::Any3 => kernel::<O, S, D, 3, AnyTree>(g, &mut start, &mut finish),
        Specialised::Any4 => kernel::<O, S, D, 4, AnyTree>(g, &mut start, &mut finish),
        Specialised::AnyMax => kernel::<O, S, D, MAX_NODES, AnyTree>(g, &mut start, &mut finish),
    }
}

/// The samples of one group (one shape).
#[derive(Clone, Copy)]
struct Group<'a> {
    params: &'a [SolverParams<f64>],
    members: &'a [usize],
}

/// Whether the kernel runs its AVX2 copy on this CPU.
pub fn uses_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The kernel, on AVX2 where the CPU has it (module docs, "Dispatch").
fn kernel<O, S, D, const N: usize, P: Shape>(g: Group<'_>, start: &mut S, finish: &mut D)
where
    O: Observer<f64>,
    S: FnMut(usize) -> O,
    D: FnMut(usize, O, RunInfo<f64>),
{
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        unsafe { run_avx2::<O, S, D, N, P>(g, start, finish) };
        return;
    }
    run::<O, S, D, N, P>(g, start, finish);
}

/// [`run`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn run_avx2<O, S, D, const N: usize, P: Shape>(g: Group<'_>, start: &mut S, finish: &mut D)
where
    O: Observer<f64>,
    S: FnMut(usize) -> O,
    D: FnMut(usize, O, RunInfo<f64>),
{
    run::<O, S, D, N, P>(g, start, finish);
}

/// A polynomial curve ([`Shifted`]) per lane, its ascending coefficients and those of its
/// first two derivatives expanded once (the scalar code expands them at each evaluation, to
/// the same values).
#[derive(Clone, Copy)]
struct PolyV {
    a: [V; 9],
    da: [V; 9],
    dda: [V; 9],
    center: V,
    ihw: V,
}

impl PolyV {
    const ZERO: PolyV = PolyV {
        a: [Z; 9],
        da: [Z; 9],
        dda: [Z; 9],
        center: Z,
        ihw: Z,
    };

    fn set(&mut self, l: usize, s: &Shifted<f64>) {
        let a: [f64; 9] = std::array::from_fn(|k| s.c[8 - k]);
        for k in 0..9 {
            self.a[k].0[l] = a[k];
            self.da[k].0[l] = if k < 8 {
                (k + 1) as f64 * a[k + 1]
            } else {
                0.0
            };
            self.dda[k].0[l] = if k < 7 {
                ((k + 1) * (k + 2)) as f64 * a[k + 2]
            } else {
                0.0
            };
        }
        self.center.0[l] = s.center;
        self.ihw.0[l] = s.inv_half_width;
    }

    /// `Shifted::eval_d`.
    #[inline(always)]
    fn eval_d(&self, x: V) -> (V, V) {
        let y = (x - self.center) * self.ihw;
        let (y2, y4, y8) = powers(y);
        (
            estrin8(&self.a, y, y2, y4, y8),
            estrin8(&self.da, y, y2, y4, y8) * self.ihw,
        )
    }

    /// `Shifted::eval_dd`.
    #[inline(always)]
    fn eval_dd(&self, x: V) -> (V, V, V) {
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

/// `coupling::rubber_poly_torque`.
#[inline(always)]
fn rubber_poly_torque(poly: &PolyV, d: V) -> (V, V, V) {
    let r2d = V::splat(DEG_PER_RAD);
    let x = d.abs() * r2d;
    let (p, dp, ddp) = poly.eval_dd(x);
    let s = V::select(d.lt(Z), V::splat(-1.0), V::ONE);
    (s * p, dp * r2d, s * ddp * r2d * r2d)
}

/// `coupling::series_solve`, each lane leaving the iteration where the scalar code does.
#[inline(always)]
fn series_solve(poly: &PolyV, k_gear: V, delta: V, d0: V) -> (V, V, V, V) {
    let small = V::splat(f64::EPSILON.sqrt());
    let tiny = V::splat(1e-15);
    let mut d = d0;
    let (mut t, mut k, mut dk) = rubber_poly_torque(poly, d);
    let mut active = M::splat(true);
    for _ in 0..16 {
        let g = d + t / k_gear - delta;
        let dd = g / (V::ONE + k / k_gear);
        d = V::select(active, d - dd, d);
        let done = active.and(dd.abs().le(small * d.abs() + tiny));
        t = V::select(done, t - k * dd, t);
        k = V::select(done, k - dk * dd, k);
        active = active.and_not(done);
        if !active.any() {
            break;
        }
        let (t2, k2, dk2) = rubber_poly_torque(poly, d);
        t = V::select(active, t2, t);
        k = V::select(active, k2, k);
        dk = V::select(active, dk2, dk);
    }
    (d, t, k, dk)
}

/// `newmark::clip_pu`.
#[inline(always)]
fn clip_pu(n: V) -> (V, V) {
    let hi = V::splat(1.1);
    let below = n.lt(Z);
    let above = n.gt(hi);
    let c = V::select(below, Z, V::select(above, hi, n));
    let inside = V::select(below, Z, V::select(above, Z, V::ONE));
    (c, inside)
}

/// `newmark::damping_frequency`.
#[inline(always)]
fn damping_frequency(w_exc: V, floor: V, dwexc_dw0: V) -> (V, V) {
    let a = w_exc.abs();
    let m = a.gt(floor);
    (
        V::select(m, a, floor),
        V::select(m, w_exc.signum() * dwexc_dw0, Z),
    )
}

/// `newmark::rotate`.
#[inline(always)]
fn rotate((s, c): (V, V), eps: V) -> (V, V) {
    let e2 = eps * eps;
    let ce = V::ONE - e2 * V::splat(0.5) * (V::ONE - e2 * V::splat(1.0 / 12.0));
    let se = eps * (V::ONE - e2 * V::splat(1.0 / 6.0) * (V::ONE - e2 * V::splat(0.05)));
    (s * ce + c * se, c * ce - s * se)
}

/// `newmark::wrap_phase` lane by lane (a lane whose phase is not finite is left as it is:
/// module docs).
#[inline(always)]
fn wrap_phase(th: V) -> V {
    let pi = V::splat(std::f64::consts::PI);
    let two_pi = pi + pi;
    let finite = th.is_finite();
    let mut t = th;
    loop {
        let m = finite.and(t.ge(pi));
        if !m.any() {
            break;
        }
        t = V::select(m, t - two_pi, t);
    }
    loop {
        let m = finite.and(t.lt(-pi));
        if !m.any() {
            break;
        }
        t = V::select(m, t + two_pi, t);
    }
    t
}

/// The per-sample parameters that the vector code reads, one lane per sample.
#[derive(Clone, Copy)]
struct LaneParams<const N: usize> {
    inertia: [V; N],
    stiffness: [V; N],
    damping: [V; N],
    magnifier: [V; N],
    floor: [V; N],
    ratio: [V; N],
    load_share: [V; N],
    err_inv_scale: [V; N],
    gear_stiffness: [V; C],
    gear_damping_inv: [V; C],
    rubber_stiffness: [V; C],
    inv_magnifier: [V; C],
    rubber: [PolyV; C],
    torque_avg: PolyV,
    torque_osc: PolyV,
    torque_load: PolyV,
    w_syn: V,
    two_w_line: V,
    poles: V,
    err_coef: V,
}

impl<const N: usize> LaneParams<N> {
    fn zero() -> Self {
        Self {
            inertia: [Z; N],
            stiffness: [Z; N],
            damping: [Z; N],
            magnifier: [Z; N],
            floor: [Z; N],
            ratio: [Z; N],
            load_share: [Z; N],
            err_inv_scale: [Z; N],
            gear_stiffness: [Z; C],
            gear_damping_inv: [Z; C],
            rubber_stiffness: [Z; C],
            inv_magnifier: [Z; C],
            rubber: [PolyV::ZERO; C],
            torque_avg: PolyV::ZERO,
            torque_osc: PolyV::ZERO,
            torque_load: PolyV::ZERO,
            w_syn: Z,
            two_w_line: Z,
            poles: Z,
            err_coef: Z,
        }
    }

    fn set(&mut self, l: usize, p: &SolverParams<f64>) {
        for i in 0..N {
            self.inertia[i].0[l] = p.inertia[i];
            self.stiffness[i].0[l] = p.stiffness[i];
            self.damping[i].0[l] = p.damping[i];
            self.magnifier[i].0[l] = p.magnifier_stiffness[i];
            self.floor[i].0[l] = p.damping_floor_rad_s[i];
            self.ratio[i].0[l] = p.ratio[i];
            self.load_share[i].0[l] = p.load_share[i];
            self.err_inv_scale[i].0[l] = p.err_inv_scale[i];
        }
        for s in 0..C {
            let cp = &p.couplings[s];
            self.gear_stiffness[s].0[l] = cp.gear_stiffness;
            self.gear_damping_inv[s].0[l] = cp.gear_damping_inv;
            self.rubber_stiffness[s].0[l] = cp.rubber_stiffness;
            self.inv_magnifier[s].0[l] = cp.inv_magnifier;
            self.rubber[s].set(l, &cp.rubber_poly);
        }
        self.torque_avg.set(l, &p.torque_avg);
        self.torque_osc.set(l, &p.torque_osc);
        self.torque_load.set(l, &p.torque_load);
        self.w_syn.0[l] = p.w_syn;
        self.two_w_line.0[l] = p.two_w_line;
        self.poles.0[l] = p.poles;
        self.err_coef.0[l] = 1.0 / (12.0 * p.step_tol);
    }

    /// `Shape::ratio`: the paper's shapes have a constant 1 on node 1.
    #[inline(always)]
    fn ratio<P: Shape>(&self, i: usize) -> V {
        if P::PAIR && i == 1 {
            V::ONE
        } else {
            self.ratio[i]
        }
    }

    /// `Shape::damping`: the paper's shapes have a constant 0 on node 1.
    #[inline(always)]
    fn el_damping<P: Shape>(&self, i: usize) -> V {
        if P::PAIR && i == 1 {
            Z
        } else {
            self.damping[i]
        }
    }

    /// `Shape::load_share`: the paper's shapes have a constant 1 on node 1.
    #[inline(always)]
    fn load_share<P: Shape>(&self, i: usize) -> V {
        if P::PAIR && i == 1 {
            V::ONE
        } else {
            self.load_share[i]
        }
    }
}

/// [`Consts`] per lane (each lane has its own step).
#[derive(Clone, Copy)]
struct ConstsV<const N: usize> {
    inv_wsyn: V,
    b: V,
    g: V,
    k_lin: [V; N],
    k_eq: [V; C],
    rubber_share: [V; C],
    inv_d_fixed: [V; N],
    f_fixed: [V; N],
    d_fixed: [V; N],
}

impl<const N: usize> ConstsV<N> {
    fn zero() -> Self {
        Self {
            inv_wsyn: Z,
            b: Z,
            g: Z,
            k_lin: [Z; N],
            k_eq: [Z; C],
            rubber_share: [Z; C],
            inv_d_fixed: [Z; N],
            f_fixed: [Z; N],
            d_fixed: [Z; N],
        }
    }

    fn set(&mut self, l: usize, k: &Consts<f64, N>) {
        self.inv_wsyn.0[l] = k.inv_wsyn;
        self.b.0[l] = k.b;
        self.g.0[l] = k.g;
        for i in 0..N {
            self.k_lin[i].0[l] = k.k_lin[i];
            self.inv_d_fixed[i].0[l] = k.inv_d_fixed[i];
            self.f_fixed[i].0[l] = k.f_fixed[i];
            self.d_fixed[i].0[l] = k.d_fixed[i];
        }
        for s in 0..C {
            self.k_eq[s].0[l] = k.k_eq[s];
            self.rubber_share[s].0[l] = k.rubber_share[s];
        }
    }
}

/// [`Eval`] per lane.
#[derive(Clone, Copy)]
struct EvalV<const N: usize> {
    dx: [V; N],
    d: [V; C],
    t_s: [V; N],
    ks: [V; N],
    tm_w: V,
    tm_th: V,
    kt: [V; N],
    m: [V; N],
    tl_x: [V; N],
    dtm_dx0: V,
    dwexc_dx0: V,
    t: [V; N],
    c: [V; N],
    t_l: [V; N],
    t_m: V,
    w_exc: V,
}

impl<const N: usize> EvalV<N> {
    fn zero() -> Self {
        Self {
            dx: [Z; N],
            d: [Z; C],
            t_s: [Z; N],
            ks: [Z; N],
            tm_w: Z,
            tm_th: Z,
            kt: [Z; N],
            m: [Z; N],
            tl_x: [Z; N],
            dtm_dx0: Z,
            dwexc_dx0: Z,
            t: [Z; N],
            c: [Z; N],
            t_l: [Z; N],
            t_m: Z,
            w_exc: Z,
        }
    }

    /// Takes `e`'s lanes where `m`.
    #[inline(always)]
    fn blend(&mut self, m: M, e: &EvalV<N>, n: usize) {
        let sel = |a: &mut V, b: V| *a = V::select(m, b, *a);
        for i in 0..n {
            sel(&mut self.dx[i], e.dx[i]);
            sel(&mut self.t_s[i], e.t_s[i]);
            sel(&mut self.ks[i], e.ks[i]);
            sel(&mut self.kt[i], e.kt[i]);
            sel(&mut self.m[i], e.m[i]);
            sel(&mut self.tl_x[i], e.tl_x[i]);
            sel(&mut self.t[i], e.t[i]);
            sel(&mut self.c[i], e.c[i]);
            sel(&mut self.t_l[i], e.t_l[i]);
        }
        for s in 0..C {
            sel(&mut self.d[s], e.d[s]);
        }
        sel(&mut self.tm_w, e.tm_w);
        sel(&mut self.tm_th, e.tm_th);
        sel(&mut self.dtm_dx0, e.dtm_dx0);
        sel(&mut self.dwexc_dx0, e.dwexc_dx0);
        sel(&mut self.t_m, e.t_m);
        sel(&mut self.w_exc, e.w_exc);
    }

    /// `Eval::extrapolate`.
    #[inline(always)]
    fn extrapolate<P: Shape>(&mut self, p0: &SolverParams<f64>, n: usize, b: V) {
        let dx = self.dx;
        let mut dacc = [Z; N];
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

/// `newmark::evaluate` on lanes: the residual and the Newton update by leaf-to-root
/// elimination, the same operations in the same order. `p0` gives the structure (shared by
/// the lanes), `lp` the values. Written into `e`, which is reused from call to call (no
/// clearing): every entry that the step reads afterwards is written, the others (the root's
/// element entries, unused coupling slots) stay at the zero they start with.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn evaluate_v<const N: usize, P: Shape>(
    p0: &SolverParams<f64>,
    fixed: &[bool; N],
    n: usize,
    lp: &LaneParams<N>,
    k: &ConstsV<N>,
    q: &[V; N],
    v: &[V; N],
    x: &[V; N],
    (s_th, c_th): (V, V),
    d_guess: &[V; C],
    e: &mut EvalV<N>,
) {
    let one = V::ONE;
    let (b, g) = (k.b, k.g);
    let inv_tanh_speed = V::splat(1.0 / LOAD_TANH_SPEED);
    let mut acc = [Z; N];
    let mut w = [Z; N];
    w[0] = v[0];
    acc[0] = x[0];
    each_node!(N, 1, n, fwd, |i| {
        let pa = P::parent(p0, i);
        w[i] = w[pa] - v[i];
        acc[i] = acc[pa] - x[i];
    });
    let w0 = v[0];
    let (n0, in0) = clip_pu(w0 * k.inv_wsyn);
    let (a_avg, da_avg) = lp.torque_avg.eval_d(n0);
    let (a_osc, da_osc) = lp.torque_osc.eval_d(n0);
    e.t_m = a_avg + a_osc * s_th;
    let tm_w = (da_avg + da_osc * s_th) * k.inv_wsyn * in0;
    let tm_th = a_osc * c_th;
    e.tm_w = tm_w;
    e.tm_th = tm_th;
    let dtm_dx0 = tm_w * g - tm_th * lp.poles * b;
    e.dtm_dx0 = dtm_dx0;
    e.w_exc = lp.two_w_line * (one - w0 * k.inv_wsyn);
    let dwexc_dw0 = -lp.two_w_line * k.inv_wsyn;
    e.dwexc_dx0 = dwexc_dw0 * g;
    let mut d = [Z; N];
    let mut u = [Z; N];
    let mut r = [Z; N];
    let mut kt = [Z; N];
    d[..n].copy_from_slice(&k.d_fixed[..n]);
    d[0] = d[0] + lp.inertia[0] - dtm_dx0;
    r[0] = lp.inertia[0] * acc[0] - e.t_m;
    each_node!(N, 1, n, fwd, |i| {
        let mut tl_w = Z;
        if P::load_share(p0, i) > 0.0 {
            let s = lp.load_share::<P>(i);
            let wi = w[i];
            let (ni, ini) = clip_pu(wi * k.inv_wsyn);
            let (l, dl) = lp.torque_load.eval_d(ni);
            let arg = wi * inv_tanh_speed;
            let mut th = Z;
            for ln in 0..crate::solver::lanes::LANES {
                th.0[ln] = tanh_sat(arg.0[ln]);
            }
            e.t_l[i] = s * l * th;
            tl_w = s * (dl * k.inv_wsyn * ini * th + l * (one - th * th) * inv_tanh_speed);
        } else {
            e.t_l[i] = Z;
        }
        let (t_i, ts_i, k_i, m_i, c_i, ks_i);
        let slot = P::slot(p0, i);
        if slot != NO_COUPLING {
            let cp = &p0.couplings[slot];
            let nr = lp.ratio::<P>(i);
            let c_el = lp.el_damping::<P>(i);
            let delta = nr * q[i];
            let rate = nr * v[i];
            let (dr, t_s, k_s, k_r, dk_r_ddelta) = if cp.polynomial {
                let kg = lp.gear_stiffness[slot];
                let (dr, t_r, k_r, dk_r) = series_solve(&lp.rubber[slot], kg, delta, d_guess[slot]);
                let dd = kg / (kg + k_r);
                (dr, t_r, k_r * dd, k_r, dk_r * dd)
            } else {
                (
                    delta * k.rubber_share[slot],
                    k.k_eq[slot] * delta,
                    k.k_eq[slot],
                    lp.rubber_stiffness[slot],
                    Z,
                )
            };
            let (w_d, dwd_dw0) = damping_frequency(e.w_exc, lp.floor[i], dwexc_dw0);
            let inv_wd = one / w_d;
            let c_r = k_r * lp.inv_magnifier[slot] * inv_wd;
            let (c_eq, dceq_dcr) = if cp.gear_damping_inv > 0.0 {
                let c_eq = one / (one / c_r + lp.gear_damping_inv[slot]);
                (c_eq, (c_eq / c_r) * (c_eq / c_r))
            } else {
                (c_r, one)
            };
            let dceq_ddelta = dceq_dcr * dk_r_ddelta * lp.inv_magnifier[slot] * inv_wd;
            let dceq_dw0 = -dceq_dcr * c_r * inv_wd * dwd_dw0;
            e.d[slot] = dr;
            ts_i = nr * t_s;
            ks_i = nr * nr * k_s;
            t_i = nr * (t_s + c_eq * rate) + c_el * v[i];
            c_i = nr * nr * c_eq + c_el;
            k_i = nr * nr * ((k_s + dceq_ddelta * rate) * b + c_eq * g) + c_el * g;
            m_i = nr * dceq_dw0 * rate * g;
        } else {
            let mk = lp.magnifier[i];
            let (c_law, dc_dw0) = if P::magnified(p0, i) {
                let (w_d, dwd_dw0) = damping_frequency(e.w_exc, lp.floor[i], dwexc_dw0);
                let c = mk / w_d;
                (c, -c / w_d * dwd_dw0)
            } else {
                (Z, Z)
            };
            ts_i = lp.stiffness[i] * q[i];
            ks_i = lp.stiffness[i];
            t_i = ts_i + (lp.damping[i] + c_law) * v[i];
            c_i = lp.damping[i] + c_law;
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
        if !P::fixed(fixed, i) {
            d[i] = d[i] + lp.inertia[i] + k_i + tl_w * g;
            d[pa] = d[pa] + k_i;
            u[i] = u[i] - m_i;
            u[pa] = u[pa] + m_i;
        }
        r[i] = r[i] + lp.inertia[i] * acc[i] - t_i + e.t_l[i];
        r[pa] = r[pa] + t_i;
    });
    let mut inv_d = [Z; N];
    each_node!(N, 1, n, rev, |i| {
        let pa = P::parent(p0, i);
        if P::fixed(fixed, i) {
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
    let mut dy = [Z; N];
    if P::PAIR {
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

/// The vector state of a group: one lane per running sample.
struct StateV<const N: usize> {
    q: [V; N],
    v: [V; N],
    q_hi: [V; N],
    q_lo: [V; N],
    v_hi: [V; N],
    v_lo: [V; N],
    a: [V; N],
    q_prev: [V; N],
    d_prev: [V; C],
    theta: V,
    dt: V,
}

impl<const N: usize> StateV<N> {
    fn zero() -> Self {
        Self {
            q: [Z; N],
            v: [Z; N],
            q_hi: [Z; N],
            q_lo: [Z; N],
            v_hi: [Z; N],
            v_lo: [Z; N],
            a: [Z; N],
            q_prev: [Z; N],
            d_prev: [Z; C],
            theta: Z,
            dt: Z,
        }
    }

    /// Lane `l` at rest, with initial accelerations `a` and step `dt`.
    fn start(&mut self, l: usize, a: &[f64; N], dt: f64) {
        for i in 0..N {
            for x in [
                &mut self.q[i],
                &mut self.v[i],
                &mut self.q_hi[i],
                &mut self.q_lo[i],
                &mut self.v_hi[i],
                &mut self.v_lo[i],
                &mut self.q_prev[i],
            ] {
                x.0[l] = 0.0;
            }
            self.a[i].0[l] = a[i];
        }
        for s in 0..C {
            self.d_prev[s].0[l] = 0.0;
        }
        self.theta.0[l] = 0.0;
        self.dt.0[l] = dt;
    }
}

/// The scalar side of one lane: its sample, observer, step control and counters.
struct Lane<'a, O, const N: usize> {
    sample: usize,
    p: &'a SolverParams<f64>,
    obs: O,
    info: RunInfo<f64>,
    st: StepState<f64, N>,
    level: u32,
    dt: f64,
    dt_q: f64,
    ticks: u64,
    end_ticks: u64,
    calm: u32,
    w_exc: f64,
    newton_c: f64,
}

impl<O, const N: usize> Lane<'_, O, N> {
    #[inline(always)]
    fn step_of(&self, level: u32) -> f64 {
        self.dt_q * (1u64 << level) as f64
    }

    /// Sets the step to the lane's level and its constants into lane `l` of `kv`.
    fn set_level<P: Shape>(&mut self, n: usize, l: usize, kv: &mut ConstsV<N>, dt_v: &mut V) {
        self.dt = self.step_of(self.level);
        let dt = self.dt;
        kv.set(
            l,
            &Consts::<f64, N>::new::<P>(self.p, n, 0.25 * dt * dt, 0.5 * dt),
        );
        dt_v.0[l] = dt;
    }
}

/// Starts sample `p` on a lane, as `integrate_n` starts a run: the initial accelerations, the
/// first step's constants, the observer's step 0. `Err` when the run has no step to take.
#[allow(clippy::type_complexity)]
fn start_lane<'a, O: Observer<f64>, const N: usize, P: Shape>(
    p: &'a SolverParams<f64>,
    n: usize,
    sample: usize,
    mut obs: O,
) -> Result<(Lane<'a, O, N>, [f64; N], Consts<f64, N>), (O, RunInfo<f64>)> {
    let zero = 0.0;
    let q = [zero; N];
    let v = [zero; N];
    let theta = zero;
    let d_prev = [zero; MAX_COUPLINGS];
    let k0 = Consts::<f64, N>::new::<P>(p, n, zero, zero);
    let e0: Eval<f64, N> =
        evaluate::<f64, N, P>(p, n, &k0, &q, &v, &[zero; N], theta.sin_cos(), &d_prev);
    let a = e0.dx.map(|d| -d);
    let dt_q = p.quantum();
    let level = if p.adaptive {
        p.level0.min(p.levels)
    } else {
        0
    };
    let dt = if p.adaptive {
        dt_q * (1u64 << level) as f64
    } else {
        p.dt
    };
    let k = Consts::<f64, N>::new::<P>(p, n, 0.25 * dt * dt, 0.5 * dt);
    let mut st = StepState::<f64, N> {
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
        load: [zero; N],
        rubber_deflection: [zero; MAX_COUPLINGS],
        motor_torque: zero,
        motor_torque_rate: zero,
        w_exc: zero,
        theta: zero,
    };
    fill_state::<f64, N, P>(
        &mut st,
        p,
        n,
        (0, zero, zero),
        (&q, &v, &a, &[zero; N]),
        &e0,
        theta,
    );
    obs.observe_n::<N>(&st);
    let info = RunInfo {
        status: Status::Ok,
        steps: 0,
        rejected: 0,
        dt_range: (f64::INFINITY, zero),
        newton_iters_max: 0,
        newton_iters_total: 0,
        t_pullin: None,
        t_last: zero,
    };
    let end_ticks = num_traits::ToPrimitive::to_u64(&(p.t_end / dt_q).round()).unwrap_or(0);
    if end_ticks == 0 {
        return Err((obs, info));
    }
    Ok((
        Lane {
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
            newton_c: f64::INFINITY,
        },
        a,
        k,
    ))
}

/// Lane `l`'s state for the observer: `newmark::fill_state` reading the vectors.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn fill_lane<const N: usize, P: Shape>(
    st: &mut StepState<f64, N>,
    p0: &SolverParams<f64>,
    p: &SolverParams<f64>,
    n: usize,
    l: usize,
    (step, t, dt): (u64, f64, f64),
    (q, v, x, dq): (&[V; N], &[V; N], &[V; N], &[V; N]),
    e: &EvalV<N>,
    theta: f64,
) {
    st.step = step;
    st.t = t;
    st.dt = dt;
    let v0 = v[0].0[l];
    let x0 = x[0].0[l];
    st.w[0] = v0;
    st.dphi[0] = dq[0].0[l];
    st.twist_rate[0] = v0;
    st.twist_acc[0] = x0;
    each_node!(N, 1, n, fwd, |i| {
        let pa = P::parent(p0, i);
        st.w[i] = st.w[pa] - v[i].0[l];
        st.dphi[i] = st.dphi[pa] - dq[i].0[l];
        st.twist[i] = q[i].0[l];
        st.twist_rate[i] = v[i].0[l];
        st.twist_acc[i] = x[i].0[l];
        st.elastic_stiffness[i] = e.ks[i].0[l];
        st.elastic_torque[i] = e.t_s[i].0[l];
        st.torque[i] = e.t[i].0[l];
        st.damping[i] = e.c[i].0[l];
        st.load[i] = e.t_l[i].0[l];
    });
    for s in 0..C {
        st.rubber_deflection[s] = e.d[s].0[l];
    }
    st.motor_torque = e.t_m.0[l];
    st.motor_torque_rate = e.tm_w.0[l] * x0 + e.tm_th.0[l] * p.poles * (p.w_syn - v0);
    st.w_exc = e.w_exc.0[l];
    st.theta = theta;
}

/// The group's loop: refill the lanes, one step attempt on every running lane, hand the
/// accepted steps to the observers, end the samples that are done. Mirrors `integrate_n`
/// statement by statement (the comments there explain the algorithm).
#[inline(always)]
fn run<O, S, D, const N: usize, P: Shape>(g: Group<'_>, start: &mut S, finish: &mut D)
where
    O: Observer<f64>,
    S: FnMut(usize) -> O,
    D: FnMut(usize, O, RunInfo<f64>),
{
    let Some(&first) = g.members.first() else {
        return;
    };
    let p0 = &g.params[first];
    let n = if N == MAX_NODES { p0.n_nodes } else { N };
    let fixed = Consts::<f64, N>::new::<P>(p0, n, 0.0, 0.0).fixed;
    let adaptive = p0.adaptive;
    let mut lp = Box::new(LaneParams::<N>::zero());
    let mut kv = ConstsV::<N>::zero();
    let mut s = StateV::<N>::zero();
    let mut lanes: [Option<Lane<'_, O, N>>; LANES] = std::array::from_fn(|_| None);
    // The last evaluation of each lane, and the evaluation of an iteration where some lanes
    // are masked (blended into `last` for the iterating lanes).
    let mut last = EvalV::<N>::zero();
    let mut masked = EvalV::<N>::zero();
    let mut next = 0usize;
    let mut gi = 0u64;
    let quarter = V::splat(0.25);
    let halfv = V::splat(0.5);
    let noise_tol = f64::EPSILON * 1e4;
    loop {
        // Refill (module docs): with fixed steps only on multiples of NEWTON_REFRESH.
        if adaptive || gi % NEWTON_REFRESH as u64 == 0 {
            for l in 0..LANES {
                while lanes[l].is_none() && next < g.members.len() {
                    let i = g.members[next];
                    next += 1;
                    let p = &g.params[i];
                    let obs = start(i);
                    match start_lane::<O, N, P>(p, n, i, obs) {
                        Ok((lane, a, k)) => {
                            lp.set(l, p);
                            kv.set(l, &k);
                            s.start(l, &a, lane.dt);
                            lanes[l] = Some(lane);
                        }
                        Err((obs, info)) => finish(i, obs, info),
                    }
                }
            }
        }
        let running = M(std::array::from_fn(|l| lanes[l].is_some()));
        if !running.any() {
            if next >= g.members.len() {
                break;
            }
            gi += 1;
            continue;
        }
        gi += 1;

        // Step control: the largest step the excitation and the end time allow.
        if adaptive {
            for l in 0..LANES {
                let Some(ln) = lanes[l].as_mut() else {
                    continue;
                };
                let mut new_level = ln.level;
                while new_level > 0
                    && (ln.step_of(new_level) * ln.w_exc.abs() > ln.p.exc_cap
                        || ln.ticks + (1u64 << new_level) > ln.end_ticks)
                {
                    new_level -= 1;
                }
                if new_level != ln.level {
                    ln.level = new_level;
                    ln.set_level::<P>(n, l, &mut kv, &mut s.dt);
                    ln.calm = 0;
                }
            }
        }
        let dt = s.dt;
        let b = kv.b;
        let gg = kv.g;
        // Predictors.
        let mut q_pred = [Z; N];
        let mut v_pred = [Z; N];
        for i in 0..n {
            q_pred[i] = dt * s.v[i] + quarter * dt * dt * s.a[i];
            if i > 0 {
                q_pred[i] = q_pred[i] + s.q[i];
            }
            v_pred[i] = s.v[i] + halfv * dt * s.a[i];
        }
        let dth_pred = lp.poles * ((lp.w_syn - s.v[0]) * dt - quarter * dt * dt * s.a[0]);
        let mut x = s.a;
        let x0_first = x[0];
        let th_base = s.theta + dth_pred;
        let arg_first = th_base - lp.poles * b * x0_first;
        let mut sc_first = (Z, Z);
        for l in 0..LANES {
            if running.0[l] {
                let (sn, cs) = arg_first.0[l].sin_cos();
                sc_first.0 .0[l] = sn;
                sc_first.1 .0[l] = cs;
            }
        }
        // Newton, lane by lane masked (module docs).
        let mut act = running;
        let mut conv = M::splat(false);
        let mut iters = [0u32; LANES];
        let mut dmax_prev = [f64::INFINITY; LANES];
        let mut it = 0u32;
        loop {
            for l in 0..LANES {
                if let Some(ln) = &lanes[l] {
                    if it >= ln.p.newton_max_iter {
                        act.0[l] = false;
                    }
                }
            }
            if !act.any() {
                break;
            }
            it += 1;
            let mut qi = [Z; N];
            let mut vi = [Z; N];
            for i in 0..n {
                qi[i] = q_pred[i] + b * x[i];
                vi[i] = v_pred[i] + gg * x[i];
            }
            let eps = -lp.poles * b * (x[0] - x0_first);
            let mut sc = rotate(sc_first, eps);
            let near = eps.abs().lt(V::splat(1e-3));
            if !act.and_not(near).any() {
                // Every iterating lane takes the rotation (the usual case).
            } else {
                let arg = th_base - lp.poles * b * x[0];
                for l in 0..LANES {
                    if act.0[l] && !near.0[l] {
                        let (sn, cs) = arg.0[l].sin_cos();
                        sc.0 .0[l] = sn;
                        sc.1 .0[l] = cs;
                    }
                }
            }
            let mut guess = [Z; C];
            for c in 0..P::n_couplings(p0) {
                let i = P::coupling_node(p0, c);
                guess[c] = s.d_prev[c] + lp.ratio::<P>(i) * (qi[i] - s.q_prev[i]);
            }
            let all = act.all();
            let e = if all {
                evaluate_v::<N, P>(p0, &fixed, n, &lp, &kv, &qi, &vi, &x, sc, &guess, &mut last);
                &last
            } else {
                evaluate_v::<N, P>(
                    p0,
                    &fixed,
                    n,
                    &lp,
                    &kv,
                    &qi,
                    &vi,
                    &x,
                    sc,
                    &guess,
                    &mut masked,
                );
                &masked
            };
            let mut dmax = Z;
            let mut xmax = Z;
            for i in 0..n {
                x[i] = V::select(act, x[i] - e.dx[i], x[i]);
                dmax = dmax.max(e.dx[i].abs());
                xmax = xmax.max(x[i].abs());
            }
            for c in 0..P::n_couplings(p0) {
                let i = P::coupling_node(p0, c);
                s.d_prev[c] = V::select(act, e.d[c], s.d_prev[c]);
                s.q_prev[i] = V::select(act, qi[i], s.q_prev[i]);
            }
            if !all {
                last.blend(act, &masked, n);
            }
            for l in 0..LANES {
                if !act.0[l] {
                    continue;
                }
                let Some(ln) = lanes[l].as_mut() else {
                    continue;
                };
                iters[l] = it;
                let (dm, xm) = (dmax.0[l], xmax.0[l]);
                if !(dm.is_finite() && xm.is_finite()) {
                    act.0[l] = false;
                    continue;
                }
                let scale = xm + ln.p.a_ref;
                let tol = ln.p.newton_tol;
                if it == 2 {
                    ln.newton_c = dm / (dmax_prev[l] * dmax_prev[l]).max(f64::MIN_POSITIVE);
                }
                if it == 1
                    && (ln.info.steps + 1) % NEWTON_REFRESH as u64 != 0
                    && NEWTON_MARGIN * ln.newton_c * dm * dm <= tol * scale
                {
                    conv.0[l] = true;
                    act.0[l] = false;
                    continue;
                }
                if dm <= tol * scale
                    || (it >= 3 && dm >= 0.5 * dmax_prev[l] && dm <= noise_tol * scale)
                {
                    conv.0[l] = true;
                    act.0[l] = false;
                    continue;
                }
                dmax_prev[l] = dm;
            }
        }
        // Acceptance, lane by lane.
        let mut err_v = Z;
        if adaptive {
            for i in 0..n {
                err_v = err_v.max((x[i] - s.a[i]).abs() * lp.err_inv_scale[i]);
            }
            err_v = err_v * dt * dt * lp.err_coef;
        }
        let mut accepted = M::splat(false);
        let mut folds = M::splat(false);
        for l in 0..LANES {
            let Some(ln) = lanes[l].as_mut() else {
                continue;
            };
            ln.info.newton_iters_max = ln.info.newton_iters_max.max(iters[l]);
            ln.info.newton_iters_total += iters[l] as u64;
            if iters[l] == 0 {
                if let Some(mut ln) = lanes[l].take() {
                    ln.info.status = Status::NewtonNotConverged;
                    finish(ln.sample, ln.obs, ln.info);
                }
                continue;
            }
            if adaptive {
                let err = err_v.0[l];
                let good = conv.0[l] && err.is_finite() && (0..n).all(|i| x[i].0[l].is_finite());
                if (!good || err > 1.0) && ln.level > 0 {
                    ln.info.rejected += 1;
                    let mut r = if good { err } else { 1e30 };
                    while r > 1.0 && ln.level > 0 {
                        ln.level -= 1;
                        r *= 0.125;
                    }
                    ln.set_level::<P>(n, l, &mut kv, &mut s.dt);
                    ln.calm = 0;
                    continue;
                }
            }
            accepted.0[l] = true;
            folds.0[l] = (ln.info.steps + 1) % FOLD_STEPS == 0;
        }
        if !accepted.any() {
            continue;
        }
        last.extrapolate::<P>(p0, n, b);
        let w0_old = s.v[0];
        let a0_old = s.a[0];
        let mut dq = [Z; N];
        for i in 0..n {
            dq[i] = dt * s.v[i] + quarter * dt * dt * s.a[i] + b * x[i];
            let dv = halfv * dt * s.a[i] + gg * x[i];
            if i > 0 {
                s.q_lo[i] = V::select(accepted, s.q_lo[i] + dq[i], s.q_lo[i]);
            }
            s.v_lo[i] = V::select(accepted, s.v_lo[i] + dv, s.v_lo[i]);
        }
        if folds.any() {
            for l in 0..LANES {
                if folds.0[l] {
                    for i in 0..n {
                        if i > 0 {
                            fold(&mut s.q_hi[i].0[l], &mut s.q_lo[i].0[l]);
                        }
                        fold(&mut s.v_hi[i].0[l], &mut s.v_lo[i].0[l]);
                    }
                }
            }
        }
        for i in 0..n {
            s.q[i] = if i > 0 {
                V::select(accepted, s.q_hi[i] + s.q_lo[i], s.q[i])
            } else {
                Z
            };
            s.v[i] = V::select(accepted, s.v_hi[i] + s.v_lo[i], s.v[i]);
            s.a[i] = V::select(accepted, x[i], s.a[i]);
        }
        let theta = wrap_phase(th_base - lp.poles * b * x[0]);
        s.theta = V::select(accepted, theta, s.theta);
        // The accepted steps: end, observe, pull-in, growth.
        for l in 0..LANES {
            if !accepted.0[l] {
                continue;
            }
            let Some(ln) = lanes[l].as_mut() else {
                continue;
            };
            let th = s.theta.0[l];
            let finite = (0..n).all(|i| s.q[i].0[l].is_finite() && s.v[i].0[l].is_finite())
                && th.is_finite();
            let status = if !finite {
                Some(Status::NonFinite)
            } else if !conv.0[l] {
                Some(Status::NewtonNotConverged)
            } else {
                None
            };
            if let Some(status) = status {
                if let Some(mut ln) = lanes[l].take() {
                    ln.info.status = status;
                    finish(ln.sample, ln.obs, ln.info);
                }
                continue;
            }
            let dt = ln.dt;
            ln.ticks += 1u64 << ln.level;
            let t = ln.ticks as f64 * ln.dt_q;
            ln.info.steps += 1;
            ln.info.t_last = t;
            ln.info.dt_range = (ln.info.dt_range.0.min(dt), ln.info.dt_range.1.max(dt));
            ln.w_exc = last.w_exc.0[l];
            let step = ln.info.steps;
            if N <= UNROLL_NODES {
                // A fresh state each step, as the scalar path hands it: an inlined observer
                // can read it from registers.
                let mut fresh = ln.st;
                fill_lane::<N, P>(
                    &mut fresh,
                    p0,
                    ln.p,
                    n,
                    l,
                    (step, t, dt),
                    (&s.q, &s.v, &x, &dq),
                    &last,
                    th,
                );
                ln.obs.observe_n::<N>(&fresh);
            } else {
                fill_lane::<N, P>(
                    &mut ln.st,
                    p0,
                    ln.p,
                    n,
                    l,
                    (step, t, dt),
                    (&s.q, &s.v, &x, &dq),
                    &last,
                    th,
                );
                ln.obs.observe_n::<N>(&ln.st);
            }
            let pulled_in = first_crossing(
                w0_old.0[l],
                s.v[0].0[l],
                a0_old.0[l] * dt,
                x[0].0[l] * dt,
                ln.p.w_pullin,
            );
            if let Some(sx) = pulled_in {
                ln.info.t_pullin = Some(t - dt + sx * dt);
            } else if adaptive && ln.level < ln.p.levels {
                let err = err_v.0[l];
                ln.calm = if err <= GROW_BELOW { ln.calm + 1 } else { 0 };
                if ln.calm >= GROW_AFTER
                    && ln.step_of(ln.level + 1) * ln.w_exc.abs() <= ln.p.exc_cap
                {
                    ln.level += 1;
                    ln.set_level::<P>(n, l, &mut kv, &mut s.dt);
                    ln.calm = 0;
                }
            }
            if pulled_in.is_some() || ln.ticks >= ln.end_ticks {
                if let Some(ln) = lanes[l].take() {
                    finish(ln.sample, ln.obs, ln.info);
                }
            }
        }
    }
}
