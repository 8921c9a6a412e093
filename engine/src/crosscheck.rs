//! Agreement of a backend with the CPU `f64` reference, metric by metric.
//!
//! For every numeric metric of the catalog ([`crate::metrics::catalog`]: the section 5
//! metrics, every element's and every ring's): the largest and the 99.9th-percentile
//! difference over the samples, and the index of the worst sample. Relative differences are
//! `|x - ref| / max(|ref|, floor)`; times are compared absolutely. The tolerances are declared
//! in the catalog, those of the GPU issue: 0.5 % on the peaks (the main coupling's deflection,
//! coupling and elastic torques, every element's twists and torques, every ring's deflection),
//! 0.005 s on `t_pullin_s` and `t_cross_s`, 2 % on an element's own fatigue damage,
//! `reached_pullin` equal for every sample. The other metrics are reported without a
//! tolerance.
//!
//! Pull-in is a threshold crossing of a speed that oscillates at the slip frequency: when a
//! speed maximum just touches `0.99 w_syn`, a change of 1e-5 in an input (measured: `J1` by
//! 1e-5 relative, in `f64`) decides whether the motor pulls in on this slip cycle or one slip
//! period (about 0.35 s) later. `f32` rounding is a perturbation of that size, so for such
//! samples `t_pullin_s` is ill-conditioned in the reference itself. The same holds for
//! `t_cross_s` (near resonance the motor speed oscillates, and its first crossing of the
//! crossing speed can move by a fraction of an oscillation period), and for the peak-to-peak
//! twist of a stiff element (the largest difference of consecutive turning points jumps when a
//! small ripple does or does not make a turning point; measured: 1 % to 4 % on a shaft and a
//! gear mesh of the 8-node test train when `J1` moves by 1e-5). [`probe_all`] finds such
//! samples for every toleranced quantity: one whose backend value is within tolerance of the
//! reference run with `J1` perturbed by at most [`PROBES`] (1e-5 relative), or within the
//! range that the reference and its probed runs span (a quantity that moves continuously under
//! the probes takes the values between them: measured on `sync-dol-start`, a pull-in time that
//! moves by 6.5 ms per 1e-6 of `J1`), is counted as ill-conditioned, reported, and excluded from that quantity's tolerance (never from the
//! others). Callers bound how many may be excluded (the tests: 5 per 1,000 samples).
//!
//! A motor modelled by its windings pulls in when its speed has stayed in the band for 5
//! electrical cycles (SPEC.md 9.1). Where the slip passes slowly through the band (a slip
//! cycle's turn near synchronism) the hold can last 5 cycles to within a step: a perturbation
//! that moves the band's crossings by a fraction of a step turns the verdict, while `J1`'s
//! probes move both crossings alike and keep it (measured on `sync-dol-start` when the hold
//! was judged at step ends: a hold 0.3 ms longer than 5 cycles at 0.2 ms steps, reached in
//! `f64` and missed in `f32`, the rotor slipping a pole a second later; the band's crossings
//! are now located inside the step, `model::machine::Synchronism`, which leaves such verdicts
//! to the step's own error). A sample whose reference verdict has a margin of at most one
//! step ([`crate::engine::Outcome::pullin_margin_s`]) is therefore counted as ill-conditioned
//! for `t_pullin_s` too, and its `reached_pullin` is not counted as a mismatch.

use crate::engine::{simulate, Outcome};
use crate::metrics::catalog::{self, columns, Check, Column, Value};
use crate::model::{SolverParams, Train};
use crate::solver::Status;
use serde::Serialize;

/// How a metric is compared.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Relative difference.
    Relative,
    /// Absolute difference in seconds.
    AbsoluteSeconds,
    /// Absolute difference in per unit (a smallest voltage, which may be near zero).
    AbsolutePerUnit,
}

/// The comparison of one metric over all samples.
#[derive(Clone, Debug, Serialize)]
pub struct MetricDiff {
    /// Metric key (element and ring metrics: their column name).
    pub metric: String,
    /// Relative or absolute.
    pub kind: Kind,
    /// Largest difference.
    pub max: f64,
    /// 99.9th percentile of the differences.
    pub p999: f64,
    /// Sample index of the largest difference.
    pub worst_sample: usize,
    /// Tolerance (`None`: reported only).
    pub tolerance: Option<f64>,
    /// Within tolerance (or no tolerance), ill-conditioned samples excluded.
    pub pass: bool,
    /// Largest difference over the samples not excluded as ill-conditioned.
    pub max_well_conditioned: f64,
}

/// The whole comparison.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// Samples compared.
    pub samples: usize,
    /// Per-metric differences.
    pub metrics: Vec<MetricDiff>,
    /// Samples whose `reached_pullin` differs.
    pub reached_pullin_mismatches: usize,
    /// Samples whose status differs, or is not `ok` on either side.
    pub status_mismatches: usize,
    /// Per quantity, the samples ill-conditioned in the reference (see [`probe_all`]).
    pub ill_conditioned: Vec<(String, Vec<usize>)>,
    /// The pull-in time judged by its distribution (the accuracy targets,
    /// [`crate::accuracy::PullinCheck`]); `None` under the cross-check tolerances.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pullin: Option<crate::accuracy::PullinCheck>,
    /// Every tolerance holds.
    pub pass: bool,
}

/// The compared quantities of a train: every column of the metric catalog
/// ([`crate::metrics::catalog`]: the section 5 metrics, every element's and every ring's) that
/// declares a check. Element and ring columns are named as in the study outputs when `train`
/// is given, else by index (`elem_0_...`).
pub fn compared(train: Option<&Train>, sample: &Outcome) -> Vec<Column> {
    let all = match train {
        Some(t) => columns(t),
        None => catalog::columns_by_index(sample),
    };
    all.into_iter()
        .filter(|c| c.check() != Check::Not)
        .collect()
}

/// One compared quantity: name, kind, tolerance, accessor.
type Quantity = (String, Kind, Option<f64>, Getter);
/// An accessor of a compared quantity.
type Getter = Box<dyn Fn(&Outcome) -> Option<f64>>;

fn value(o: &Outcome, c: &Column) -> Option<f64> {
    match c.value(o) {
        Value::Num(x) => x,
        Value::Flag(b) => Some(b as u8 as f64),
    }
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let k = ((sorted.len() - 1) as f64 * q).ceil() as usize;
    sorted[k.min(sorted.len() - 1)]
}

/// Relative perturbations of `J1` that probe the reference's conditioning.
pub const PROBES: [f64; 4] = [1e-6, -1e-6, 1e-5, -1e-5];

/// Whether `b` lies within the range that the reference `a` and its probed values span,
/// widened by the tolerance (every value present): a quantity that moves continuously under
/// the probes takes every value between them for some perturbation within theirs.
fn within_hull(
    kind: Kind,
    tol: f64,
    a: Option<f64>,
    probed: &[Option<f64>],
    b: Option<f64>,
) -> bool {
    let (Some(a), Some(b)) = (a, b) else {
        return false;
    };
    let mut lo = a;
    let mut hi = a;
    for p in probed {
        let Some(p) = *p else { return false };
        lo = lo.min(p);
        hi = hi.max(p);
    }
    let w = match kind {
        Kind::Relative => tol * a.abs().max(1e-12),
        Kind::AbsoluteSeconds | Kind::AbsolutePerUnit => tol,
    };
    b >= lo - w && b <= hi + w
}

/// The pull-in time's column.
const PULLIN: &str = "t_pullin_s";

/// Whether the reference's pull-in verdict is decided by one step end: its margin
/// ([`Outcome::pullin_margin_s`]) below the step (module docs).
fn knife_edge(r: &Outcome, p: &SolverParams<f64>) -> bool {
    // Within a step and a half of 5 cycles (when the hold was judged at step ends its margin
    // was a multiple of the step: none or one step).
    r.pullin_margin_s.is_some_and(|m| m < 1.5 * p.dt)
}

/// The difference of `b` from the reference `a` for a quantity of `kind`: relative (floor
/// 1e-12) or absolute; both absent is 0, one absent infinite.
fn diff(kind: Kind, a: Option<f64>, b: Option<f64>) -> f64 {
    let d = match (a, b) {
        (Some(a), Some(b)) => match kind {
            Kind::Relative => (b - a).abs() / a.abs().max(1e-12),
            Kind::AbsoluteSeconds | Kind::AbsolutePerUnit => (b - a).abs(),
        },
        (None, None) => 0.0,
        _ => f64::INFINITY,
    };
    if d.is_nan() {
        f64::INFINITY
    } else {
        d
    }
}

/// Samples whose backend value of a toleranced quantity misses the reference by more than
/// its tolerance but lies within it of the reference run with `J1` perturbed by one of
/// [`PROBES`]: the reference itself is ill-conditioned there (see the module docs), per
/// quantity. Names as in [`compare`] (element and ring columns by index); `tol_s` replaces the
/// tolerance of the times.
pub fn probe_all(
    params: &[SolverParams<f64>],
    reference: &[Outcome],
    other: &[Outcome],
    tol_s: f64,
) -> Vec<(String, Vec<usize>)> {
    probe_all_train(None, params, reference, other, tol_s)
}

/// [`probe_all`] with the element and ring columns named after `train`'s.
pub fn probe_all_train(
    train: Option<&Train>,
    params: &[SolverParams<f64>],
    reference: &[Outcome],
    other: &[Outcome],
    tol_s: f64,
) -> Vec<(String, Vec<usize>)> {
    let tolerance = |c: &Column| match c.check() {
        Check::Seconds(Some(_)) => (Kind::AbsoluteSeconds, Some(tol_s)),
        other => catalog_tolerance(other),
    };
    probe_all_with(train, params, reference, other, &tolerance, &PROBES)
}

/// How a column is compared by default: its catalog check.
fn catalog_tolerance(check: Check) -> (Kind, Option<f64>) {
    match check {
        Check::Seconds(t) => (Kind::AbsoluteSeconds, t),
        Check::PerUnit(t) => (Kind::AbsolutePerUnit, t),
        Check::Relative(t) => (Kind::Relative, t),
        Check::Not => (Kind::Relative, None),
    }
}

/// A comparison's kind and tolerance per column (`None`: reported only).
pub type Tolerance<'a> = &'a dyn Fn(&Column) -> (Kind, Option<f64>);

/// [`probe_all_train`] with the tolerances of `tolerance` and the relative `J1` perturbations
/// `probes`; `params` are the reference's (the probes rerun the reference with `J1`
/// perturbed).
pub fn probe_all_with(
    train: Option<&Train>,
    params: &[SolverParams<f64>],
    reference: &[Outcome],
    other: &[Outcome],
    tolerance: Tolerance,
    probes: &[f64],
) -> Vec<(String, Vec<usize>)> {
    let Some(first) = reference.first() else {
        return vec![];
    };
    let mut probed: std::collections::HashMap<usize, Vec<Outcome>> = Default::default();
    let mut out = vec![];
    for c in compared(train, first) {
        let (kind, tol) = match tolerance(&c) {
            (k, Some(t)) => (k, t),
            _ => continue,
        };
        let mut ill = vec![];
        for (i, (r, o)) in reference.iter().zip(other).enumerate() {
            let b = value(o, &c);
            if diff(kind, value(r, &c), b) <= tol {
                continue;
            }
            if c.name == PULLIN && knife_edge(r, &params[i]) {
                ill.push(i);
                continue;
            }
            let runs = probed.entry(i).or_insert_with(|| {
                probes
                    .iter()
                    .map(|e| {
                        let mut q = params[i];
                        q.inertia[0] *= 1.0 + e;
                        simulate(&q)
                    })
                    .collect()
            });
            let probed: Vec<Option<f64>> = runs.iter().map(|p| value(p, &c)).collect();
            if probed.iter().any(|&p| diff(kind, p, b) <= tol)
                || within_hull(kind, tol, value(r, &c), &probed, b)
            {
                ill.push(i);
            }
        }
        if !ill.is_empty() {
            out.push((c.name, ill));
        }
    }
    out
}

/// Compares `other` against the reference `reference` (same samples, same order); the samples
/// listed per crossing time in `ill_conditioned` (from [`probe_all`]) are left out of that
/// metric's tolerance only.
pub fn compare(
    reference: &[Outcome],
    other: &[Outcome],
    ill_conditioned: &[(String, Vec<usize>)],
) -> Report {
    compare_train(None, reference, other, ill_conditioned)
}

/// [`compare`] with the element and ring columns named after `train`'s (all samples share its
/// topology).
pub fn compare_train(
    train: Option<&Train>,
    reference: &[Outcome],
    other: &[Outcome],
    ill_conditioned: &[(String, Vec<usize>)],
) -> Report {
    let tolerance = |c: &Column| catalog_tolerance(c.check());
    compare_with(train, reference, other, ill_conditioned, &tolerance)
}

/// [`compare_train`] with the tolerances of `tolerance` instead of the catalog's.
pub fn compare_with(
    train: Option<&Train>,
    reference: &[Outcome],
    other: &[Outcome],
    ill_conditioned: &[(String, Vec<usize>)],
    tolerance: Tolerance,
) -> Report {
    assert_eq!(
        reference.len(),
        other.len(),
        "compare needs the same samples on both sides"
    );
    let mut metrics = vec![];
    let Some(first) = reference.first() else {
        return Report {
            samples: 0,
            metrics,
            reached_pullin_mismatches: 0,
            status_mismatches: 0,
            ill_conditioned: ill_conditioned.to_vec(),
            pullin: None,
            pass: true,
        };
    };
    let steps = |o: &Outcome| Some(o.steps as f64);
    let mut quantities: Vec<Quantity> = compared(train, first)
        .into_iter()
        .map(|c| {
            let (kind, tol) = tolerance(&c);
            let name = c.name.clone();
            let get: Getter = Box::new(move |o: &Outcome| value(o, &c));
            (name, kind, tol, get)
        })
        .collect();
    quantities.push(("steps".into(), Kind::Relative, None, Box::new(steps)));
    for (name, kind, tol, get) in quantities {
        let mut diffs: Vec<(f64, usize)> = vec![];
        for (i, (r, o)) in reference.iter().zip(other).enumerate() {
            diffs.push((diff(kind, get(r), get(o)), i));
        }
        let (max, worst) =
            diffs.iter().fold(
                (0.0f64, 0usize),
                |acc, &(d, i)| if d > acc.0 { (d, i) } else { acc },
            );
        let excused = |i: usize| {
            ill_conditioned
                .iter()
                .any(|(m, v)| *m == name && v.contains(&i))
        };
        let max_well_conditioned = diffs
            .iter()
            .filter(|(_, i)| !excused(*i))
            .map(|d| d.0)
            .fold(0.0f64, f64::max);
        let mut sorted: Vec<f64> = diffs.iter().map(|d| d.0).collect();
        sorted.sort_by(f64::total_cmp);
        metrics.push(MetricDiff {
            metric: name,
            kind,
            max,
            p999: percentile(&sorted, 0.999),
            worst_sample: worst,
            tolerance: tol,
            pass: tol.is_none_or(|t| max_well_conditioned <= t),
            max_well_conditioned,
        });
    }
    // A sample ill-conditioned for the pull-in time is not a mismatch of its verdict either.
    let pullin_ill = |i: usize| {
        ill_conditioned
            .iter()
            .any(|(m, v)| m == PULLIN && v.contains(&i))
    };
    let reached_pullin_mismatches = reference
        .iter()
        .zip(other)
        .enumerate()
        .filter(|(i, (r, o))| {
            r.metrics.reached_pullin != o.metrics.reached_pullin && !pullin_ill(*i)
        })
        .count();
    let status_mismatches = reference
        .iter()
        .zip(other)
        .filter(|(r, o)| r.status != o.status || r.status != Status::Ok)
        .count();
    let pass =
        metrics.iter().all(|m| m.pass) && reached_pullin_mismatches == 0 && status_mismatches == 0;
    Report {
        samples: reference.len(),
        metrics,
        reached_pullin_mismatches,
        status_mismatches,
        ill_conditioned: ill_conditioned.to_vec(),
        pullin: None,
        pass,
    }
}

/// The same report judged with every tolerance set to `tol` (relative, or seconds for the
/// times): GPU f64 against CPU f64 must agree to 1e-6.
pub fn with_tolerance(mut r: Report, tol: f64) -> Report {
    for m in &mut r.metrics {
        if m.tolerance.is_some() {
            m.tolerance = Some(tol);
            m.pass = m.max_well_conditioned <= tol;
        }
    }
    r.pass = r.metrics.iter().all(|m| m.pass)
        && r.reached_pullin_mismatches == 0
        && r.status_mismatches == 0;
    r
}
