//! One start-up with its metrics, and many of them on rayon: the integrator
//! ([`crate::solver`]) driving the metric observer ([`crate::metrics`]).
//!
//! This module sits above both, so that neither imports the other's consumer: `solver` owns
//! the step protocol ([`crate::solver::StepState`], [`crate::solver::Observer`]), `metrics`
//! reads it, and only this module joins them.
//!
//! Determinism: every start-up is an independent pure function of its parameters, and rayon's
//! indexed `collect` keeps input order, so the results are bit-identical on any thread count.

use crate::metrics::{ElementMetrics, Metrics, MetricsObserver, RingMetrics};
use crate::model::{Real, SolverParams};
use crate::solver::{integrate, Nothing, Observer, Status};
use rayon::prelude::*;
use serde::Serialize;

/// Metrics and solver statistics of one start-up.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Outcome {
    /// The SPEC.md section 5 metrics (main coupling).
    pub metrics: Metrics,
    /// Per train element (SPEC.md section 8.4), in element order.
    pub elements: Vec<ElementMetrics>,
    /// Per ring, in ring order.
    pub rings: Vec<RingMetrics>,
    /// How the integration ended.
    pub status: Status,
    /// Accepted steps.
    pub steps: u64,
    /// Rejected step attempts (adaptive step control; 0 with fixed steps).
    pub rejected_steps: u64,
    /// Largest Newton iteration count of any step.
    pub newton_iters_max: u32,
}

/// Runs one start-up, computing the metrics and feeding every step to `extra` as well.
pub fn simulate_with<F: Real, O: Observer<F>>(p: &SolverParams<F>, extra: &mut O) -> Outcome {
    let mut obs = (MetricsObserver::new(p), extra);
    let info = integrate(p, &mut obs);
    let m = obs.0.finish(&info);
    Outcome {
        metrics: m.metrics,
        elements: m.elements,
        rings: m.rings,
        status: info.status,
        steps: info.steps,
        rejected_steps: info.rejected,
        newton_iters_max: info.newton_iters_max,
    }
}

/// Runs one start-up and returns its metrics.
pub fn simulate<F: Real>(p: &SolverParams<F>) -> Outcome {
    simulate_with(p, &mut Nothing)
}

/// Runs every parameter set on the current rayon pool; results in input order.
///
/// ```
/// use torsim::{scenario::Scenario, model::SolverParams, engine::run_batch};
/// let train = Scenario::preset("paper-fig08").unwrap().resolve().unwrap();
/// let p = SolverParams::<f64>::from_train(&train);
/// let out = run_batch(&[p, p]);
/// assert_eq!(out[0], out[1]);
/// ```
pub fn run_batch<F: Real>(params: &[SolverParams<F>]) -> Vec<Outcome> {
    params.par_iter().map(simulate).collect()
}

impl Outcome {
    /// The per-element and per-ring metrics keyed by name (the `elements` and `rings` objects
    /// of `simulate --json`, SPEC.md section 8.4).
    pub fn by_name(&self, train: &crate::model::Train) -> (serde_json::Value, serde_json::Value) {
        let elements: serde_json::Map<String, serde_json::Value> = train
            .elements
            .iter()
            .zip(&self.elements)
            .map(|(e, m)| (e.name.clone(), serde_json::to_value(m).unwrap_or_default()))
            .collect();
        let rings: serde_json::Map<String, serde_json::Value> = train
            .rings
            .iter()
            .zip(&self.rings)
            .map(|(r, m)| (r.name.clone(), serde_json::to_value(m).unwrap_or_default()))
            .collect();
        (elements.into(), rings.into())
    }
}
