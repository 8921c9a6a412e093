//! Bounded derivative-free minimisation of an objective evaluated in batches, over positive
//! scale factors: the search of `torsim tune` ([`super::tune`]), with no torsim types.
//!
//! **Algorithm.** A space-filling start, then Nelder-Mead:
//! 1. The start point and `explore` points of a scrambled Sobol sequence in the box of the
//!    bounds (uniform in the logarithm of each scale) are evaluated as one batch.
//! 2. From the best of them, Nelder-Mead runs in transformed coordinates `t`, one per scale:
//!    `ln s = ln lo + (ln hi - ln lo) (1 + sin t) / 2`, which maps every real `t` into
//!    `[lo, hi]` (the bounded Nelder-Mead of D'Errico's `fminsearchbnd`): the simplex moves
//!    freely and every point it asks for is inside the bounds. The initial simplex, `step`
//!    from the start in each `t` (towards the interior), is evaluated as one batch.
//! 3. It stops when the standard deviation of the simplex's values is below `f_tol`
//!    (converged), or when `max_evals` evaluations are spent (budget; the best point so far
//!    is the answer).
//!
//! **The Nelder-Mead step** is the `argmin` crate's (0.11), written out here so that a step's
//! candidates can go to the backend together: the standard coefficients (reflection 1,
//! expansion 2, contraction 0.5, shrink 0.5), its order of decisions and its arithmetic
//! operation for operation, so the same objective gives the same search bit for bit (a test
//! runs both). A step needs one or two evaluations in sequence (the reflection, then maybe an
//! expansion or a contraction), or a shrink of `n` points.
//!
//! **Speculative steps** (`speculate`): each step evaluates the reflection, the expansion and
//! both contractions as one batch, before its decisions, and a shrink's points as one batch.
//! The decisions are the same, so the search takes the same path to the same answer; it
//! costs up to four candidates a step instead of one or two, in fewer batches. It pays where
//! a batch of four candidates' start-ups takes the time of one (a GPU whose lanes one
//! candidate's sample points do not fill), not on a CPU. The budget counts the evaluations
//! the search used, as without speculation; the others are recorded with stage
//! `speculative` and never chosen as the answer.
//!
//! **Why Nelder-Mead.** The objective `torsim tune` minimises is a statistic of a fixed set
//! of start-ups (common random numbers): a deterministic, continuous, piecewise-smooth
//! function of a few scales (2 to 12), without gradients. Nelder-Mead needs `n + 1`
//! evaluations to start and one or two a step; CMA-ES, the other candidate, samples a
//! population of `4 + 3 ln n` points a generation and is built for noisy or multi-modal
//! objectives that common random numbers and the space-filling start already tame: it spent
//! several times the evaluations here for the same answer.
//!
//! Every point evaluated is remembered (by its bits): the simplex's repeated points cost
//! nothing, and the history is returned in evaluation order.

use crate::error::{invalid, Error, Result};
use serde::Serialize;
use std::collections::{HashMap, HashSet};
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
    /// Evaluate each step's candidates as one batch (module docs).
    pub speculate: bool,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            explore: 8,
            max_evals: 60,
            seed: 1,
            f_tol: 1e-3,
            step: 0.4,
            speculate: false,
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
    /// Evaluated ahead by a speculative step and not used by the search.
    Speculative,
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
    /// Evaluations the search used (the history less its speculative points).
    pub used: usize,
    /// Batches of the objective.
    pub batches: usize,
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

/// The search's evaluations: every point evaluated (by its bits), the points the search used,
/// the budget, and the objective.
struct Search<'a, 'f> {
    bx: Box<'a>,
    /// Where in `history` each point evaluated is.
    memo: HashMap<Vec<u64>, usize>,
    /// The points the search used (without speculation, every point evaluated).
    used: HashSet<Vec<u64>>,
    history: Vec<Evaluation>,
    max_evals: usize,
    batches: usize,
    f: &'f mut BatchObjective<'f>,
}

impl Search<'_, '_> {
    /// Evaluates the points not evaluated yet, in one batch, recorded with `stage`.
    fn evaluate(&mut self, xs: &[Vec<f64>], stage: Stage) -> Result<()> {
        let mut fresh: Vec<Vec<f64>> = Vec::new();
        for x in xs {
            if !self.memo.contains_key(&key(x)) && !fresh.iter().any(|y| key(y) == key(x)) {
                fresh.push(x.clone());
            }
        }
        if fresh.is_empty() {
            return Ok(());
        }
        let values = (self.f)(&fresh)?;
        self.batches += 1;
        if values.len() != fresh.len() {
            return Err(Error::Numerical(format!(
                "objective returned {} values for {} points",
                values.len(),
                fresh.len()
            )));
        }
        for (x, v) in fresh.into_iter().zip(values) {
            self.memo.insert(key(&x), self.history.len());
            self.history.push(Evaluation { stage, x, f: v });
        }
        Ok(())
    }

    /// The values at `xs`, evaluated in one batch where new, all used.
    fn batch(&mut self, xs: &[Vec<f64>], stage: Stage) -> Result<Vec<f64>> {
        self.evaluate(xs, stage)?;
        Ok(xs.iter().map(|x| self.take(x)).collect())
    }

    /// The value of an evaluated point, now used by the search (a speculative point becomes
    /// one of the search's).
    fn take(&mut self, x: &[f64]) -> f64 {
        let k = key(x);
        let i = self.memo[&k];
        if self.used.insert(k) && self.history[i].stage == Stage::Speculative {
            self.history[i].stage = Stage::NelderMead;
        }
        self.history[i].f
    }

    /// The value at transformed point `t`, one evaluation of the search (free when used
    /// before); `None` when it is new and the budget is spent.
    fn cost(&mut self, t: &[f64]) -> Result<Option<f64>> {
        let x = self.bx.scales(t);
        if !self.used.contains(&key(&x)) && self.used.len() >= self.max_evals {
            return Ok(None);
        }
        self.evaluate(std::slice::from_ref(&x), Stage::NelderMead)?;
        Ok(Some(self.take(&x)))
    }

    /// Evaluates ahead, as one batch, the transformed points `ts` a run of the search would
    /// evaluate in turn before its budget is spent.
    fn speculate(&mut self, ts: &[Vec<f64>]) -> Result<()> {
        let room = self.max_evals.saturating_sub(self.used.len());
        let mut new: HashSet<Vec<u64>> = HashSet::new();
        let mut xs = Vec::new();
        for t in ts {
            let x = self.bx.scales(t);
            let k = key(&x);
            if !self.used.contains(&k) && !new.contains(&k) {
                if new.len() == room {
                    break;
                }
                new.insert(k);
            }
            xs.push(x);
        }
        self.evaluate(&xs, Stage::Speculative)
    }
}

/// Nelder-Mead coefficients: reflection, expansion, contraction, shrink (argmin's defaults,
/// the standard ones).
const ALPHA: f64 = 1.0;
const GAMMA: f64 = 2.0;
const RHO: f64 = 0.5;
const SIGMA: f64 = 0.5;

/// `x0 + (x - x0) c`, component by component. With `c = -ALPHA` it is argmin's reflection
/// `x0 + (x0 - x) ALPHA` to the bit: IEEE negation and rounding are symmetric.
fn toward(x0: &[f64], x: &[f64], c: f64) -> Vec<f64> {
    x0.iter().zip(x).map(|(a, b)| a + (b - a) * c).collect()
}

/// The centroid of all vertices but the worst, summed from the best and scaled by the
/// reciprocal of their number (argmin's order of operations).
fn centroid(simplex: &[(Vec<f64>, f64)]) -> Vec<f64> {
    let k = simplex.len() - 1;
    let mut c = simplex[0].0.clone();
    for (v, _) in &simplex[1..k] {
        for (ci, vi) in c.iter_mut().zip(v) {
            *ci += vi;
        }
    }
    let s = 1.0 / k as f64;
    c.iter_mut().for_each(|x| *x *= s);
    c
}

/// The sample standard deviation of the simplex's values (argmin's convergence test).
fn value_sd(simplex: &[(Vec<f64>, f64)]) -> f64 {
    let n = simplex.len() as f64;
    let c0: f64 = simplex.iter().map(|(_, c)| *c).sum::<f64>() / n;
    (1.0 / (n - 1.0) * simplex.iter().map(|(_, c)| (*c - c0).powi(2)).sum::<f64>()).sqrt()
}

fn sort(simplex: &mut [(Vec<f64>, f64)]) {
    simplex.sort_by(|a, b| a.1.partial_cmp(&b.1).unwrap_or(std::cmp::Ordering::Equal));
}

/// Nelder-Mead from `simplex` (vertices in `t` with their values) until its values agree
/// within `f_tol` or the budget (`max_evals`, and `4 max_evals` steps) is spent (module docs).
fn nelder_mead(p: &mut Search, simplex: &mut [(Vec<f64>, f64)], o: &Options) -> Result<Stop> {
    sort(simplex);
    let m = simplex.len();
    for _ in 0..o.max_evals * 4 {
        if value_sd(simplex) < o.f_tol {
            return Ok(Stop::Converged);
        }
        let x0 = centroid(simplex);
        let (best, second, worst) = (simplex[0].1, simplex[m - 2].1, simplex[m - 1].1);
        let xw = simplex[m - 1].0.clone();
        let xr = toward(&x0, &xw, -ALPHA);
        if o.speculate {
            let ahead = [
                xr.clone(),
                toward(&x0, &xr, GAMMA),
                toward(&x0, &xr, RHO),
                toward(&x0, &xw, RHO),
            ];
            p.speculate(&ahead)?;
        }
        macro_rules! cost {
            ($t:expr) => {
                match p.cost(&$t)? {
                    Some(v) => v,
                    None => return Ok(Stop::Budget),
                }
            };
        }
        let fr = cost!(xr);
        let mut shrink = false;
        if fr < second && fr >= best {
            simplex[m - 1] = (xr, fr);
        } else if fr < best {
            let xe = toward(&x0, &xr, GAMMA);
            let fe = cost!(xe);
            simplex[m - 1] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr >= second {
            // Contracted outside the simplex (the reflection better than the worst) or
            // inside it.
            let outside = fr < worst;
            let xc = toward(&x0, if outside { &xr } else { &xw }, RHO);
            let fc = cost!(xc);
            if (outside && fc <= fr) || (!outside && fc < worst) {
                simplex[m - 1] = (xc, fc);
            } else {
                shrink = true;
            }
        } else {
            return Err(Error::Numerical(format!(
                "Nelder-Mead: the reflection's value {fr} compares with none of the simplex's"
            )));
        }
        if shrink {
            let shrunk: Vec<Vec<f64>> = simplex[1..]
                .iter()
                .map(|(v, _)| toward(&simplex[0].0, v, SIGMA))
                .collect();
            if o.speculate {
                p.speculate(&shrunk)?;
            }
            for (i, t) in shrunk.into_iter().enumerate() {
                let c = cost!(t);
                simplex[i + 1] = (t, c);
            }
        }
        sort(simplex);
    }
    Ok(if value_sd(simplex) < o.f_tol {
        Stop::Converged
    } else {
        Stop::Budget
    })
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
    let mut p = Search {
        bx: Box { bounds },
        memo: HashMap::new(),
        used: HashSet::new(),
        history: Vec::new(),
        max_evals: o.max_evals,
        batches: 0,
        f: &mut guarded,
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
    p.history[0].stage = Stage::Start;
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
    let values = p.batch(&points, Stage::NelderMead)?;
    // 3. Nelder-Mead.
    let mut vertices: Vec<(Vec<f64>, f64)> = simplex.into_iter().zip(values).collect();
    let stop = nelder_mead(&mut p, &mut vertices, o)?;
    let used = p.used.len();
    let best = p
        .history
        .iter()
        .filter(|e| e.stage != Stage::Speculative)
        .min_by(|a, b| a.f.total_cmp(&b.f))
        .expect("evaluations");
    Ok(Minimum {
        x: best.x.clone(),
        f: best.f,
        stop,
        used,
        batches: p.batches,
        history: p.history,
    })
}
