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
use crate::solver::{batch, integrate, Nothing, Observer, RunInfo, Status};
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
    /// Per event (time order), per train element (element order): the largest total torque
    /// on the element's own shaft in the event's window [N m] (SPEC.md 9.5; empty without
    /// events).
    pub events: Vec<Vec<f64>>,
    /// How the integration ended.
    pub status: Status,
    /// Accepted steps.
    pub steps: u64,
    /// Rejected step attempts (adaptive step control; 0 with fixed steps).
    pub rejected_steps: u64,
    /// Largest Newton iteration count of any step.
    pub newton_iters_max: u32,
    /// A salient motor modelled by its windings, on the CPU: the pull-in verdict's margin
    /// [s] (`model::machine::Synchronism::margin`), which `crosscheck` reads of the
    /// reference; not printed (`None` from the GPU, which does not keep it).
    #[serde(skip)]
    pub pullin_margin_s: Option<f64>,
}

/// Runs one start-up, computing the metrics and feeding every step to `extra` as well.
pub fn simulate_with<F: Real, O: Observer<F>>(p: &SolverParams<F>, extra: &mut O) -> Outcome {
    let mut obs = (MetricsObserver::new(p), extra);
    let info = integrate(p, &mut obs);
    outcome(obs.0, &info)
}

/// The outcome of a finished run from its metrics observer.
fn outcome<F: Real>(obs: MetricsObserver<F>, info: &RunInfo<F>) -> Outcome {
    let m = obs.finish(info);
    Outcome {
        metrics: m.metrics,
        elements: m.elements,
        rings: m.rings,
        events: m.events,
        status: info.status,
        steps: info.steps,
        rejected_steps: info.rejected,
        newton_iters_max: info.newton_iters_max,
        pullin_margin_s: info.pullin_margin.map(|m| m.f64()),
    }
}

/// Runs one start-up and returns its metrics.
pub fn simulate<F: Real>(p: &SolverParams<F>) -> Outcome {
    simulate_with(p, &mut Nothing)
}

/// Runs every parameter set on the current rayon pool; results in input order.
///
/// ```
/// use torsim_engine::{scenario::Scenario, model::SolverParams, engine::run_batch};
/// let train = Scenario::preset("paper-fig08").unwrap().resolve().unwrap();
/// let p = SolverParams::<f64>::from_train(&train);
/// let out = run_batch(&[p, p]);
/// assert_eq!(out[0], out[1]);
/// ```
pub fn run_batch<F: Real>(params: &[SolverParams<F>]) -> Vec<Outcome> {
    params.par_iter().map(simulate).collect()
}

/// Samples per group of the lane-batched path ([`run_lanes`]): enough that the lanes refill
/// many times (a group's last samples run with lanes idle), few enough that a batch makes
/// several groups per thread.
pub const LANE_GROUP: usize = 64;

/// [`run_batch`] in `f64` on the lane-batched integrator ([`crate::solver::batch`]): the
/// samples grouped by tree shape, groups of [`LANE_GROUP`] on the current rayon pool; the
/// same outcomes as [`simulate`] (to rounding, 1e-12 relative), in input order.
///
/// ```
/// use torsim_engine::{scenario::Scenario, model::SolverParams, engine::{run_lanes, simulate}};
/// let train = Scenario::preset("paper-fig08").unwrap().resolve().unwrap();
/// let p = SolverParams::<f64>::from_train(&train);
/// let out = run_lanes(&[p; 3]);
/// assert_eq!(out[2].steps, simulate(&p).steps);
/// ```
pub fn run_lanes(params: &[SolverParams<f64>]) -> Vec<Outcome> {
    let groups = batch::groups(params, LANE_GROUP);
    let parts: Vec<Vec<(usize, Outcome)>> = groups
        .par_iter()
        .map(|members| {
            let mut done = Vec::with_capacity(members.len());
            batch::integrate_group(
                params,
                members,
                |i| MetricsObserver::new(&params[i]),
                |i, obs, info| done.push((i, outcome(obs, &info))),
            );
            done
        })
        .collect();
    let mut out: Vec<Option<Outcome>> = vec![None; params.len()];
    for (i, o) in parts.into_iter().flatten() {
        out[i] = Some(o);
    }
    // Every index is in exactly one group, and every group member finishes once.
    out.into_iter().flatten().collect()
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
