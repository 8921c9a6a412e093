//! The accuracy a backend's step control reaches, against a converged reference: every metric
//! of a batch compared with the CPU `f64` path at a fixed step of [`REFERENCE_DT_S`] (an
//! eighth of the default 0.5 ms, or of a smaller fixed step: [`reference`]), under the targets of the step-control issue:
//!
//! - every peak (every `max_*` metric of the main coupling, of each element and of each ring)
//!   within [`PEAK_REL`] (0.1 %) relative;
//! - `t_cross_s` within [`TIME_S`] (3 ms);
//! - every fatigue damage within [`DAMAGE_REL`] (2 %) relative;
//! - the pull-in time by its distribution (SPEC.md 4.1, [`PullinCheck`]): its quantiles
//!   [`PULLIN_QUANTILES`] within [`TIME_S`] of the reference's, and at most
//!   [`PULLIN_BEYOND`] of the samples more than [`TIME_S`] off (a sample that reaches
//!   pull-in on one side only is one of them). A pull-in time is a threshold crossing of a
//!   speed whose phase carries the whole run-up, ill-conditioned per sample (a 1e-5 change
//!   of `J1` moves some samples by a slip cycle); its distribution is what a study reports;
//! - every run `ok`.
//!
//! The other metrics (cycle counts, the transient window, the step count) are reported
//! without a target. As in [`crate::crosscheck`], a sample whose difference lies within the
//! target of the reference rerun with `J1` moved by 1e-5 relative is ill-conditioned (a speed
//! maximum that just touches the pull-in speed, a ripple that does or does not make a turning
//! point) and is excused for that quantity only; callers bound how many.
//!
//! Used by `torsim crosscheck --against fine`, `torsim bench` (on a subset of its batch) and
//! the accuracy tests.

use crate::crosscheck::{self, Kind, Report};
use crate::engine::Outcome;
use crate::metrics::catalog::{Check, Column};
use crate::model::{SolverParams, Train};

/// The reference's fixed step [s]: the default 0.5 ms over 8.
pub const REFERENCE_DT_S: f64 = 5e-4 / 8.0;
/// Target on every peak metric (relative).
pub const PEAK_REL: f64 = 1e-3;
/// Target on `t_pullin_s` and `t_cross_s` [s].
pub const TIME_S: f64 = 3e-3;
/// Target on every fatigue damage (relative).
pub const DAMAGE_REL: f64 = 2e-2;
/// The pull-in time's quantiles compared (SPEC.md 4.1).
pub const PULLIN_QUANTILES: [f64; 5] = [0.01, 0.05, 0.5, 0.95, 0.99];
/// Largest share of the samples whose pull-in time may be more than [`TIME_S`] off.
pub const PULLIN_BEYOND: f64 = 0.01;

/// The pull-in time judged by its distribution against the reference's (module docs).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PullinCheck {
    /// Samples that reach pull-in in the reference and in the compared run.
    pub reached: (usize, usize),
    /// Per quantile of [`PULLIN_QUANTILES`]: `(q, reference, compared)` [s] (empty where
    /// either side has no pull-in).
    pub quantiles: Vec<(f64, f64, f64)>,
    /// The largest quantile difference [s].
    pub max_quantile_diff_s: f64,
    /// Samples more than [`TIME_S`] off, or reaching pull-in on one side only.
    pub beyond: usize,
    /// Their share of the samples.
    pub beyond_share: f64,
    /// Both targets hold.
    pub pass: bool,
}

/// The nearest-rank quantile `q` of `sorted` (non-empty).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let k = ((sorted.len() as f64 * q).ceil() as usize).clamp(1, sorted.len());
    sorted[k - 1]
}

/// The pull-in times of `other` against `reference` (same samples, same order).
pub fn pullin_check(reference: &[Outcome], other: &[Outcome]) -> PullinCheck {
    let times = |o: &[Outcome]| -> Vec<f64> {
        let mut t: Vec<f64> = o.iter().filter_map(|x| x.metrics.t_pullin_s).collect();
        t.sort_by(f64::total_cmp);
        t
    };
    let (a, b) = (times(reference), times(other));
    let quantiles: Vec<(f64, f64, f64)> = if a.is_empty() || b.is_empty() {
        vec![]
    } else {
        PULLIN_QUANTILES
            .iter()
            .map(|&q| (q, quantile(&a, q), quantile(&b, q)))
            .collect()
    };
    let max_quantile_diff_s = quantiles
        .iter()
        .map(|(_, x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    let beyond = reference
        .iter()
        .zip(other)
        .filter(
            |(r, o)| match (r.metrics.t_pullin_s, o.metrics.t_pullin_s) {
                (Some(x), Some(y)) => (x - y).abs() > TIME_S,
                (None, None) => false,
                _ => true,
            },
        )
        .count();
    let beyond_share = beyond as f64 / reference.len().max(1) as f64;
    let one_sided = a.is_empty() != b.is_empty();
    PullinCheck {
        reached: (a.len(), b.len()),
        quantiles,
        max_quantile_diff_s,
        beyond,
        beyond_share,
        pass: !one_sided && max_quantile_diff_s <= TIME_S && beyond_share <= PULLIN_BEYOND,
    }
}

/// The reference parameters of `p`: the same start-up by Newmark average acceleration at
/// the fixed step [`REFERENCE_DT_S`], or at an eighth of `p`'s fixed step per
/// average-acceleration solve where that is smaller (SPEC.md 4.1's fine reference, `dt/8`: a
/// motor modelled by its windings runs steps below the default 0.5 ms; a composed step of
/// `s` solves, `integrator = "newmark4"`, is referred to its mean substep `dt/s`, so its
/// reference takes eight Newmark steps for each of its solves).
pub fn reference(p: &SolverParams<f64>) -> SolverParams<f64> {
    let mut r = *p;
    // A motor modelled by its windings: an eighth of its first step also with adaptive steps
    // (the fixed step the adaptive ones replace; the windings need far finer steps than
    // the curves' 0.5 ms).
    let dt = if p.adaptive && !p.has_windings {
        REFERENCE_DT_S
    } else {
        REFERENCE_DT_S.min(p.dt / (8.0 * p.stages as f64))
    };
    r.adaptive = false;
    r.stages = 1;
    r.dt = dt;
    r.dt_min = dt;
    r.levels = 0;
    r.level0 = 0;
    r
}

/// The target of a compared column: kind and tolerance (`None`: reported only).
pub fn target(c: &Column) -> (Kind, Option<f64>) {
    let name = c.name.as_str();
    match c.check() {
        Check::Seconds(_) if name == "t_cross_s" => (Kind::AbsoluteSeconds, Some(TIME_S)),
        Check::Seconds(_) => (Kind::AbsoluteSeconds, None),
        Check::PerUnit(_) => (Kind::AbsolutePerUnit, None),
        _ if name.ends_with("fatigue_damage") => (Kind::Relative, Some(DAMAGE_REL)),
        _ if name.starts_with("max_") || name.contains("_max_") => (Kind::Relative, Some(PEAK_REL)),
        _ => (Kind::Relative, None),
    }
}

/// Compares `other` (a backend's outcomes of `params`) with `reference` (the CPU `f64`
/// outcomes of [`reference`]`(params[i])`) under the targets, probing the conditioning of
/// the samples that miss one; `t_pullin_s` is reported per sample without a target and
/// judged by [`pullin_check`] (the report's `pullin`), which also counts the samples whose
/// `reached_pullin` differs.
pub fn compare(
    train: Option<&Train>,
    params: &[SolverParams<f64>],
    reference_outcomes: &[Outcome],
    other: &[Outcome],
) -> Report {
    let ref_params: Vec<SolverParams<f64>> = params.iter().map(reference).collect();
    let ill = crosscheck::probe_all_with(
        train,
        &ref_params,
        reference_outcomes,
        other,
        &target,
        &crosscheck::PROBES,
    );
    let mut r = crosscheck::compare_with(train, reference_outcomes, other, &ill, &target);
    let pullin = pullin_check(reference_outcomes, other);
    r.pass = r.metrics.iter().all(|m| m.pass) && r.status_mismatches == 0 && pullin.pass;
    r.pullin = Some(pullin);
    r
}
