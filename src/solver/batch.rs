//! One start-up with its metrics, and many of them on rayon.
//!
//! Determinism: every start-up is an independent pure function of its parameters, and rayon's
//! indexed `collect` keeps input order, so the results are bit-identical on any thread count.

use super::newmark::{integrate, Observer, Status};
use crate::metrics::{Metrics, MetricsObserver};
use crate::model::{Real, SolverParams};
use rayon::prelude::*;
use serde::Serialize;

/// Metrics and solver statistics of one start-up.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Outcome {
    /// The SPEC.md section 5 metrics.
    pub metrics: Metrics,
    /// How the integration ended.
    pub status: Status,
    /// Accepted steps.
    pub steps: u64,
    /// Largest Newton iteration count of any step.
    pub newton_iters_max: u32,
}

/// Runs one start-up, computing the metrics and feeding every step to `extra` as well.
pub fn simulate_with<F: Real, O: Observer<F>>(p: &SolverParams<F>, extra: &mut O) -> Outcome {
    let mut obs = (MetricsObserver::new(p), extra);
    let info = integrate(p, &mut obs);
    Outcome {
        metrics: obs.0.finish(&info),
        status: info.status,
        steps: info.steps,
        newton_iters_max: info.newton_iters_max,
    }
}

impl<F: Real, O: Observer<F>> Observer<F> for &mut O {
    #[inline(always)]
    fn observe(&mut self, s: &super::StepState<F>) {
        (**self).observe(s);
    }
}

/// An observer that ignores every step.
pub struct Nothing;

impl<F: Real> Observer<F> for Nothing {
    #[inline(always)]
    fn observe(&mut self, _s: &super::StepState<F>) {}
}

/// Runs one start-up and returns its metrics.
pub fn simulate<F: Real>(p: &SolverParams<F>) -> Outcome {
    simulate_with(p, &mut Nothing)
}

/// Runs every parameter set on the current rayon pool; results in input order.
///
/// ```
/// use torsim::{scenario::Scenario, model::SolverParams, solver::run_batch};
/// let train = Scenario::preset("paper-fig08").unwrap().resolve().unwrap();
/// let p = SolverParams::<f64>::from_train(&train);
/// let out = run_batch(&[p, p]);
/// assert_eq!(out[0], out[1]);
/// ```
pub fn run_batch<F: Real>(params: &[SolverParams<F>]) -> Vec<Outcome> {
    params.par_iter().map(simulate).collect()
}
