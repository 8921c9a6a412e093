//! Bounded derivative-free minimisation of an objective evaluated in batches, over positive
//! scale factors: the search of `torsim tune` ([`super::tune`]), with no torsim types.
//!
//! **Algorithm.** A space-filling start, then Nelder-Mead:
//! 1. The start point and `explore` points of a scrambled Sobol sequence in the box of the
//!    bounds (uniform in the logarithm of each scale) are evaluated as one batch.
//! 2. From the best of them, Nelder-Mead (the `argmin` crate's `NelderMead`, standard
//!    coefficients) runs in transformed coordinates `t`, one per scale:
//!    `ln s = ln lo + (ln hi - ln lo) (1 + sin t) / 2`, which maps every real `t` into
//!    `[lo, hi]` (the bounded Nelder-Mead of D'Errico's `fminsearchbnd`): the simplex moves
//!    freely and every point it asks for is inside the bounds. The initial simplex, `step`
//!    from the start in each `t` (towards the interior), is evaluated as one batch.
//! 3. It stops when the standard deviation of the simplex's values is below `f_tol`
//!    (converged), or when `max_evals` evaluations are spent (budget; the best point so far
//!    is the answer).
//!
//! **Why Nelder-Mead.** The objective `torsim tune` minimises is a statistic of a fixed set
//! of start-ups (common random numbers): a deterministic, continuous, piecewise-smooth
//! function of a few scales (2 to 12), without gradients. Nelder-Mead needs `n + 1`
//! evaluations to start and one or two a step; CMA-ES, the other candidate, samples a
//! population of `4 + 3 ln n` points a generation and is built for noisy or multi-modal
//! objectives that common random numbers and the space-filling start already tame: it spent
//! several times the evaluations here for the same answer. `argmin` is maintained (0.11, 2025)
//! and small (no default features).
//!
//! Every point evaluated is remembered (by its bits): the simplex's repeated points cost
//! nothing, and the history is returned in evaluation order.

use crate::error::{invalid, Error, Result};
use argmin::core::{CostFunction, Executor, State, TerminationReason, TerminationStatus};
use argmin::solver::neldermead::NelderMead;
use serde::Serialize;
use std::cell::RefCell;
use std::collections::HashMap;
use std::f64::consts::FRAC_PI_2;

/// How to search.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Options {
    /// Space-filling points evaluated with the start (0: none).
    pub explore: usize,
    /// Most evaluations in all (the start and the space-filling points included).
    pub max_evals: usize,
    /// Seed of the Sobol scramble.
    pub seed: u64,
    /// Converged when the simplex's values have a standard deviation below this.
    pub f_tol: f64,
    /// Initial simplex edge in the transformed coordinates (radians of `t`; the box is `pi`
    /// wide).
    pub step: f64,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            explore: 8,
            max_evals: 60,
            seed: 1,
            f_tol: 1e-3,
            step: 0.4,
        }
    }
}

/// Where an evaluation came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stage {
    /// The start point.
    Start,
    /// The space-filling points.
    Explore,
    /// The Nelder-Mead search.
    NelderMead,
}

/// One evaluated point.
#[derive(Clone, Debug, Serialize)]
pub struct Evaluation {
    /// Stage.
    pub stage: Stage,
    /// The scales.
    pub x: Vec<f64>,
    /// Objective.
    pub f: f64,
}

/// Why the search ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stop {
    /// The simplex's values agree within `f_tol`.
    Converged,
    /// `max_evals` spent.
    Budget,
}

/// The result.
#[derive(Clone, Debug, Serialize)]
pub struct Minimum {
    /// The best point evaluated.
    pub x: Vec<f64>,
    /// Its objective.
    pub f: f64,
    /// Why the search ended.
    pub stop: Stop,
    /// Every evaluation, in order.
    pub history: Vec<Evaluation>,
}

/// The box of the bounds in `ln s`.
struct Box<'a> {
    bounds: &'a [(f64, f64)],
}

impl Box<'_> {
    /// Scale of a transformed coordinate.
    fn scale(&self, i: usize, t: f64) -> f64 {
        let (a, b) = (self.bounds[i].0.ln(), self.bounds[i].1.ln());
        (a + (b - a) * (1.0 + t.sin()) / 2.0)
            .exp()
            .clamp(self.bounds[i].0, self.bounds[i].1)
    }

    /// The transformed coordinate (in `[-pi/2, pi/2]`) of a scale.
    fn coordinate(&self, i: usize, s: f64) -> f64 {
        let (a, b) = (self.bounds[i].0.ln(), self.bounds[i].1.ln());
        let u = ((s.ln() - a) / (b - a)).clamp(0.0, 1.0);
        (2.0 * u - 1.0).asin()
    }

    /// The point of unit-box coordinates `u` (uniform in `ln s`).
    fn point_at(&self, u: &[f64]) -> Vec<f64> {
        u.iter()
            .zip(self.bounds)
            .map(|(&u, &(lo, hi))| (lo.ln() + (hi.ln() - lo.ln()) * u).exp().clamp(lo, hi))
            .collect()
    }

    fn scales(&self, t: &[f64]) -> Vec<f64> {
        t.iter()
            .enumerate()
            .map(|(i, &t)| self.scale(i, t))
            .collect()
    }
}

/// An objective evaluated on a batch of points: their values, in order.
pub type BatchObjective<'a> = dyn FnMut(&[Vec<f64>]) -> Result<Vec<f64>> + 'a;

fn key(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

/// The evaluator argmin calls, with the memory of every point and the budget.
struct Problem<'a> {
    bx: Box<'a>,
    memo: RefCell<HashMap<Vec<u64>, f64>>,
    history: RefCell<Vec<Evaluation>>,
    f: RefCell<&'a mut BatchObjective<'a>>,
    max_evals: usize,
    /// The error of the objective, or that the budget is spent, to return after argmin.
    failed: RefCell<Option<Error>>,
    over_budget: RefCell<bool>,
}

impl Problem<'_> {
    /// Evaluates the points not seen yet in one batch and records them.
    fn batch(&self, xs: &[Vec<f64>], stage: Stage) -> Result<Vec<f64>> {
        let mut fresh: Vec<Vec<f64>> = Vec::new();
        {
            let memo = self.memo.borrow();
            for x in xs {
                if !memo.contains_key(&key(x)) && !fresh.iter().any(|y| key(y) == key(x)) {
                    fresh.push(x.clone());
                }
            }
        }
        if !fresh.is_empty() {
            let values = (self.f.borrow_mut())(&fresh)?;
            if values.len() != fresh.len() {
                return Err(Error::Numerical(format!(
                    "objective returned {} values for {} points",
                    values.len(),
                    fresh.len()
                )));
            }
            let mut memo = self.memo.borrow_mut();
            let mut h = self.history.borrow_mut();
            for (x, v) in fresh.into_iter().zip(values) {
                memo.insert(key(&x), v);
                h.push(Evaluation { stage, x, f: v });
            }
        }
        let memo = self.memo.borrow();
        Ok(xs.iter().map(|x| memo[&key(x)]).collect())
    }
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, t: &Self::Param) -> std::result::Result<f64, argmin::core::Error> {
        let x = self.bx.scales(t);
        if let Some(&v) = self.memo.borrow().get(&key(&x)) {
            return Ok(v);
        }
        if self.history.borrow().len() >= self.max_evals {
            *self.over_budget.borrow_mut() = true;
            return Err(argmin::core::Error::msg("evaluation budget spent"));
        }
        match self.batch(std::slice::from_ref(&x), Stage::NelderMead) {
            Ok(v) => Ok(v[0]),
            Err(e) => {
                let msg = e.to_string();
                *self.failed.borrow_mut() = Some(e);
                Err(argmin::core::Error::msg(msg))
            }
        }
    }
}

/// Checks the bounds (`0 < lo < hi`, finite; `names` for messages) and that `start` lies
/// within them.
pub fn check_bounds(names: &[String], bounds: &[(f64, f64)], start: &[f64]) -> Result<()> {
    for ((n, &(lo, hi)), &s) in names.iter().zip(bounds).zip(start) {
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi) {
            return Err(invalid(n, format!("{lo},{hi}"), "bounds 0 < lo < hi"));
        }
        if !(s >= lo && s <= hi) {
            return Err(invalid(
                n,
                format!("{lo},{hi}"),
                &format!("bounds that contain the start point {s}"),
            ));
        }
    }
    Ok(())
}

/// Minimises `f` (a batch of points in, their values out; NaN is treated as +infinity) over
/// the box `bounds` (per scale `(lo, hi)`, `0 < lo < hi`) from `start` (module docs).
pub fn minimise(
    bounds: &[(f64, f64)],
    start: &[f64],
    o: &Options,
    f: &mut BatchObjective,
) -> Result<Minimum> {
    let n = bounds.len();
    let names: Vec<String> = (0..n).map(|i| format!("bounds[{i}]")).collect();
    if n == 0 || start.len() != n {
        return Err(invalid(
            "bounds",
            format!("{n} bounds for {} scales", start.len()),
            "one bound per scale, at least one",
        ));
    }
    check_bounds(&names, bounds, start)?;
    if o.max_evals < o.explore + n + 2 {
        return Err(invalid(
            "max-evals",
            o.max_evals,
            &format!(
                "at least {} (the start, {} space-filling points and a simplex of {} more)",
                o.explore + n + 2,
                o.explore,
                n
            ),
        ));
    }
    if !(o.f_tol.is_finite() && o.f_tol >= 0.0 && o.step > 0.0 && o.step <= FRAC_PI_2) {
        return Err(invalid(
            "optimiser options",
            format!("f_tol {}, step {}", o.f_tol, o.step),
            "f_tol >= 0 and 0 < step <= pi/2",
        ));
    }
    // NaN sorts badly in a simplex: a point whose objective is undefined is the worst.
    let mut guarded = |xs: &[Vec<f64>]| -> Result<Vec<f64>> {
        Ok(f(xs)?
            .into_iter()
            .map(|v| if v.is_nan() { f64::INFINITY } else { v })
            .collect())
    };
    let p = Problem {
        bx: Box { bounds },
        memo: RefCell::new(HashMap::new()),
        history: RefCell::new(Vec::new()),
        f: RefCell::new(&mut guarded),
        max_evals: o.max_evals,
        failed: RefCell::new(None),
        over_budget: RefCell::new(false),
    };
    // 1. The start and the space-filling points, one batch (one backend run).
    let scramble = o.seed as u32 ^ (o.seed >> 32) as u32;
    let explore: Vec<Vec<f64>> = (0..o.explore as u32)
        .map(|i| {
            let u: Vec<f64> = (0..n as u32)
                .map(|d| sobol_burley::sample(i, d, scramble) as f64)
                .collect();
            p.bx.point_at(&u)
        })
        .collect();
    let mut first = vec![start.to_vec()];
    first.extend(explore);
    let values = p.batch(&first, Stage::Explore)?;
    p.history.borrow_mut()[0].stage = Stage::Start;
    let ib = (0..first.len())
        .min_by(|&a, &b| values[a].total_cmp(&values[b]))
        .expect("points");
    // 2. The initial simplex around the best, one batch.
    let t0: Vec<f64> = first[ib]
        .iter()
        .enumerate()
        .map(|(i, &s)| p.bx.coordinate(i, s))
        .collect();
    let mut simplex = vec![t0.clone()];
    for i in 0..n {
        let mut t = t0.clone();
        t[i] += if t0[i] + o.step <= FRAC_PI_2 {
            o.step
        } else {
            -o.step
        };
        simplex.push(t);
    }
    let points: Vec<Vec<f64>> = simplex.iter().map(|t| p.bx.scales(t)).collect();
    p.batch(&points, Stage::NelderMead)?;
    // 3. Nelder-Mead.
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(o.f_tol)
        .map_err(|e| Error::Numerical(e.to_string()))?;
    let run = Executor::new(&p, solver)
        .configure(|s| s.max_iters(o.max_evals as u64 * 4))
        .run();
    if let Some(e) = p.failed.borrow_mut().take() {
        return Err(e);
    }
    let stop = match &run {
        Ok(r) => match r.state().get_termination_status() {
            TerminationStatus::Terminated(TerminationReason::SolverConverged) => Stop::Converged,
            _ => Stop::Budget,
        },
        Err(_) if *p.over_budget.borrow() => Stop::Budget,
        Err(e) => return Err(Error::Numerical(format!("Nelder-Mead: {e}"))),
    };
    let history = p.history.into_inner();
    let best = history
        .iter()
        .min_by(|a, b| a.f.total_cmp(&b.f))
        .expect("evaluations");
    Ok(Minimum {
        x: best.x.clone(),
        f: best.f,
        stop,
        history,
    })
}

impl CostFunction for &Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, t: &Self::Param) -> std::result::Result<f64, argmin::core::Error> {
        (*self).cost(t)
    }
}
