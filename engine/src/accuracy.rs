//! The accuracy a backend's step control reaches, against a converged reference: every metric
//! of a batch compared with the CPU `f64` path at a fixed step of [`REFERENCE_DT_S`] (an
//! eighth of the default 0.5 ms, or of a smaller fixed step: [`reference`]), under the targets of the step-control issue:
//!
//! - every peak (every `max_*` metric of the main coupling, of each element and of each ring)
//!   within [`PEAK_REL`] (0.1 %) relative;
//! - `t_pullin_s` and `t_cross_s` within [`TIME_S`] (3 ms);
//! - every fatigue damage within [`DAMAGE_REL`] (2 %) relative;
//! - `reached_pullin` equal, and every run `ok`.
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

/// The reference parameters of `p`: the same start-up at the fixed step [`REFERENCE_DT_S`],
/// or at an eighth of `p`'s fixed step where that is smaller (SPEC.md 4.1's fine reference,
/// `dt/8`: a motor modelled by its windings runs steps below the default 0.5 ms).
pub fn reference(p: &SolverParams<f64>) -> SolverParams<f64> {
    let mut r = *p;
    // A motor modelled by its windings: an eighth of its first step also with adaptive steps
    // (the fixed step the adaptive ones replace; the windings need far finer steps than
    // the curves' 0.5 ms).
    let dt = if p.adaptive && !p.has_windings {
        REFERENCE_DT_S
    } else {
        REFERENCE_DT_S.min(p.dt / 8.0)
    };
    r.adaptive = false;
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
        Check::Seconds(_) if name == "t_pullin_s" || name == "t_cross_s" => {
            (Kind::AbsoluteSeconds, Some(TIME_S))
        }
        Check::Seconds(_) => (Kind::AbsoluteSeconds, None),
        Check::PerUnit(_) => (Kind::AbsolutePerUnit, None),
        _ if name.ends_with("fatigue_damage") => (Kind::Relative, Some(DAMAGE_REL)),
        _ if name.starts_with("max_") || name.contains("_max_") => (Kind::Relative, Some(PEAK_REL)),
        _ => (Kind::Relative, None),
    }
}

/// Compares `other` (a backend's outcomes of `params`) with `reference` (the CPU `f64`
/// outcomes of [`reference`]`(params[i])`) under the targets, probing the conditioning of
/// the samples that miss one.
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
    crosscheck::compare_with(train, reference_outcomes, other, &ill, &target)
}
