//! The batched CPU integrator: a group of samples of one tree shape integrated in lock-step
//! over [`LANES`] SIMD lanes, each lane computing exactly what [`integrate`] computes for its
//! sample: both run the one step of `solver::step`, this path on a vector of lanes (`V`), the
//! scalar one on one float, so the results are the same bit for bit (the tests hold every
//! observed state to 1e-12 and the summaries exactly).
//!
//! This module keeps only the scheduling of samples onto lanes:
//!
//! - **Shape.** The lanes of a group share the tree's structure ([`ShapeKey`]: node count,
//!   parents, element kinds, which nodes are loaded, coupling kinds, step control) and the
//!   step's specialisation (the paper's shapes with every index a constant, or any tree), so
//!   every branch on structure is taken by all lanes together. Values (inertias, stiffnesses,
//!   curves, steps, tolerances) may differ from lane to lane. A group member of another shape
//!   runs on the scalar path.
//! - **Masking** is the step's (`solver::step`, "Lanes"): data-dependent branches are lane
//!   selects, Newton runs while any lane iterates, and a lane that rejects an attempt keeps
//!   its state while the others accept theirs.
//! - **Refill.** A lane whose sample has ended takes the next sample of the group, so the
//!   lanes stay busy until the group's last samples. With fixed steps a new sample starts only
//!   on a group iteration that is a multiple of [`NEWTON_REFRESH`]: then every lane's step
//!   index is the same modulo [`NEWTON_REFRESH`], and the lanes take the refresh steps' second
//!   Newton update together instead of each at its own (a lane waits at most 7 steps of a run
//!   of tens of thousands).
//! - **Dispatch.** The release build targets baseline x86-64. On a CPU with AVX2 (checked
//!   once per group with `is_x86_feature_detected!`) the kernel runs the lanes, compiled with
//!   `#[target_feature(enable = "avx2")]` on explicit `ymm` instructions
//!   ([`crate::model::lanes`]); elsewhere (no AVX2, another architecture) each sample of the
//!   group runs on the scalar path, which gives the same results. No product and sum is
//!   contracted into an FMA (Rust never does without `mul_add`; the lanes use no FMA
//!   instruction).
//!
//! The sine and cosine of the phase and the load's `tanh` (libm calls), the step control
//! decisions, Newton's stopping tests and the observer (metrics, rainflow) run lane by lane on
//! plain `f64`: they are branchy, and the observer is the caller's [`Observer`], handed each
//! lane's [`super::StepState`] as the scalar path hands it.

use super::newmark::{
    integrate, AnyTree, Electric, Observer, Paper, RunInfo, Shape, Specialised, NEWTON_REFRESH,
};
#[cfg(target_arch = "x86_64")]
use super::step::{self, Machine, Run};
#[cfg(target_arch = "x86_64")]
use crate::model::lanes::V;
use crate::model::params::{SolverParams, MAX_COUPLINGS, MAX_NODES};

pub use crate::model::lanes::LANES;

const C: usize = MAX_COUPLINGS;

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
    stages: u32,
    explicit: bool,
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
            stages: p.stages,
            explicit: p.explicit,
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
    scalar(params, &other, &mut start, &mut finish);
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
        Specialised::Electric3 => kernel::<O, S, D, 3, Electric>(g, &mut start, &mut finish),
        Specialised::Electric => kernel::<O, S, D, MAX_NODES, Electric>(g, &mut start, &mut finish),
    }
}

/// The samples of one group (one shape).
#[derive(Clone, Copy)]
struct Group<'a> {
    params: &'a [SolverParams<f64>],
    members: &'a [usize],
}

/// Checks the lane vector's operations (`model::lanes`) against the scalar `f64` operations
/// they stand for, bit for bit, on every ordered pair of `values` (for the engine's tests):
/// `None` where the CPU has no AVX2 (the lanes never run there), else `Err` naming the first
/// operation and operands that differ.
#[doc(hidden)]
pub fn lane_ops_match_scalar(values: &[f64]) -> Option<Result<(), String>> {
    crate::model::lanes::check_against_scalar(values)
}

/// The step's `(sin x, cos x)` (`model::lanes::sin_cos`, the kernel's algorithm) in `f64` and
/// in `f32` (for the engine's tests).
#[doc(hidden)]
pub fn step_sin_cos(x: f64) -> ((f64, f64), (f32, f32)) {
    (
        crate::model::lanes::sin_cos(x),
        crate::model::lanes::sin_cos(x as f32),
    )
}

/// Whether the kernel runs its lanes (AVX2) on this CPU.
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

/// The kernel: the lanes on a CPU with AVX2, else each sample on the scalar path (module
/// docs, "Dispatch").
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
    scalar(g.params, g.members, start, finish);
}

/// Samples `members` one at a time on the scalar path, in order.
fn scalar<O, S, D>(params: &[SolverParams<f64>], members: &[usize], start: &mut S, finish: &mut D)
where
    O: Observer<f64>,
    S: FnMut(usize) -> O,
    D: FnMut(usize, O, RunInfo<f64>),
{
    for &i in members {
        let mut obs = start(i);
        let info = integrate(&params[i], &mut obs);
        finish(i, obs, info);
    }
}

/// [`run`] compiled for AVX2, the only place a lane vector ([`V`]) is used.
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

/// The group's loop: refill the lanes, one step attempt on every running lane (the step of
/// the scalar path, [`step::step`], on [`V`]), until every member has ended.
#[cfg(target_arch = "x86_64")]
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
    // On the stack, not boxed: LLVM keeps the fields of a local struct in registers where it
    // can (SROA), never those of a heap allocation.
    let mut m = Machine::<V, N>::zero();
    let mut lanes: [Option<Run<'_, f64, O, N>>; LANES] = std::array::from_fn(|_| None);
    let mut next = 0usize;
    let mut gi = 0u64;
    loop {
        // Refill (module docs): with fixed steps only on multiples of NEWTON_REFRESH, and a
        // composed step's only at a step's end (counted in substeps: the lanes take their
        // substeps together, `step::Machine::k_alt`).
        if p0.adaptive || gi % (NEWTON_REFRESH as u64 * p0.stages as u64) == 0 {
            for (l, lane) in lanes.iter_mut().enumerate() {
                while lane.is_none() && next < g.members.len() {
                    let i = g.members[next];
                    next += 1;
                    match step::start::<f64, O, N, P>(&g.params[i], n, i, start(i)) {
                        Ok((run, at_rest)) => {
                            m.load(l, &at_rest);
                            *lane = Some(run);
                        }
                        Err((obs, info)) => finish(i, obs, info),
                    }
                }
            }
        }
        gi += 1;
        if lanes.iter().all(Option::is_none) {
            if next >= g.members.len() {
                break;
            }
            continue;
        }
        step::step::<V, O, D, N, P>(&mut m, p0, n, &mut lanes, finish);
    }
}
