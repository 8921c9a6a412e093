//! `torsim tune`: the absorber ring to build when the machine varies around its drawing.
//!
//! The objective is a statistic of a metric over the study's tolerances (the scenario's
//! `[[study.vary]]` entries, or [`super::study_for`]'s default machine tolerances): a quantile
//! (`p95:max_coupling_torque_pct`), a mean, or the probability of exceeding limits
//! (`exceedance:COLUMN>VALUE[,COLUMN>VALUE...]`, any of them). It is minimised over scale
//! factors on the rings' stiffness, damping and (optionally) inertia, each within its bounds,
//! by [`super::optimise::minimise`] (a space-filling start, then a bounded Nelder-Mead).
//!
//! Decisions where the issue is silent:
//! - **Common random numbers.** Every candidate ring is evaluated on the same
//!   `--samples-per-eval` sample points of the study (indices `0..N` of its sampler, the
//!   points a mistuning map of the same seed uses), so the objective is a deterministic
//!   function of the design and a comparison between candidates is the design's, not
//!   sampling noise. The tolerances stay relative to the design: a study entry on a ring scale
//!   (e.g. `absorber.motor.stiffness_scale` +-8 %) is scaled with it
//!   ([`Study::with_scaled`]): the ring's own manufacturing tolerance is part of what the
//!   design must be robust to.
//! - **Which rings move.** `--rings all` scales every ring by one common factor per quantity
//!   (the `[absorber]` scales: one design change applied to a dual absorber's two rings, as
//!   the mistuning map's `all`); naming rings (`motor_ring,compressor_ring`) gives each named
//!   ring its own factors, so a dual absorber's rings are designed independently.
//! - **The reference** is the scenario's own ring (every factor 1): Kelly's optimum on the
//!   modal inertia unless the scenario overrides it.
//! - **Verification** runs the optimum and the reference on `--verify-samples` fresh points
//!   (the study's sampler scrambled with another seed), paired: the gain (reference minus
//!   optimum; positive is better) and its 95 % interval come from a paired bootstrap (2,000
//!   resamples of the fresh points); each design's value has its own interval (order
//!   statistics for a quantile, Clopper-Pearson for an exceedance, normal for a mean).
//! - **Detuning tolerance.** The further frequency detuning `d` the optimum tolerates is
//!   measured by scaling the stiffness of every designed ring by `(1 + d)^2` (a rubber batch
//!   that is harder or softer than ordered, the mistuning map's axis) on the fresh points,
//!   until the objective reaches `optimum + gain / 2` (half of the gain is lost): a grid of
//!   `d` = 3, 7, 15, 30 and 50 % on each side as one batch, then three bisections of the
//!   bracket and linear interpolation inside it. No crossing within 50 % is reported as
//!   open.
//! - A start-up that fails (status not ok) reads as `+infinity` in a quantile or mean and as
//!   an exceedance: a ring that makes the integration fail is not a better ring.
//! - Inertia is off by default: a heavier ring always absorbs more, so with inertia free the
//!   optimum sits on its upper bound, which is then the decision (space, weight, shaft
//!   stress) that the bound stands for. Every factor on a bound is reported as such.

use super::optimise::{self, Minimum, Stage, Stop};
use super::reliability::Limit;
use super::study_for;
use crate::backend::Backend;
use crate::error::{invalid, Error, Result};
use crate::metrics::catalog::Column;
use crate::scenario::Scenario;
use crate::study::folder::{EVALUATIONS, TUNE};
use crate::study::sampler::mix;
use crate::study::stats::{clopper_pearson, quantile_ci_ranks, quantile_sorted};
use crate::study::table::Columns;
use crate::study::{run_many, Job, Row, Study, UnitPoint};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use serde_json::{json, Value};
use std::path::Path;

/// A designed quantity of a ring.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Quantity {
    /// Stiffness (with the inertia: the tuning frequency).
    Stiffness,
    /// Damping.
    Damping,
    /// Inertia.
    Inertia,
}

impl Quantity {
    /// All, in `--vary`'s order.
    pub const ALL: [Quantity; 3] = [Quantity::Stiffness, Quantity::Damping, Quantity::Inertia];

    /// The word of `--vary`.
    pub fn name(self) -> &'static str {
        match self {
            Quantity::Stiffness => "stiffness",
            Quantity::Damping => "damping",
            Quantity::Inertia => "inertia",
        }
    }

    fn index(self) -> usize {
        match self {
            Quantity::Stiffness => 0,
            Quantity::Damping => 1,
            Quantity::Inertia => 2,
        }
    }
}

/// One design variable: a scale factor on a quantity of the rings (relative to the
/// scenario's ring).
#[derive(Clone, Debug, Serialize)]
pub struct Variable {
    /// The ring (None: every ring, through the common `[absorber]` scale).
    pub ring: Option<String>,
    /// The quantity.
    pub quantity: Quantity,
    /// The scenario key it multiplies.
    pub key: String,
    /// Bounds `(lo, hi)` of the factor.
    pub bounds: (f64, f64),
}

impl Variable {
    /// `<ring>_<quantity>_scale`, `rings_<quantity>_scale` for the common one.
    pub fn label(&self) -> String {
        format!(
            "{}_{}_scale",
            self.ring.as_deref().unwrap_or("rings"),
            self.quantity.name()
        )
    }
}

/// The statistic minimised.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Statistic {
    /// A quantile (0 < q < 1) of the metric.
    Quantile(f64),
    /// The mean of the metric.
    Mean,
    /// The fraction of start-ups that exceed any of the limits.
    Exceedance,
}

/// The objective: a statistic of one metric column, or an exceedance of limits.
#[derive(Clone, Debug)]
pub struct Objective {
    /// The statistic.
    pub statistic: Statistic,
    /// The metric (quantile, mean).
    pub column: Option<Column>,
    /// The limits (exceedance, any of).
    pub limits: Vec<Limit>,
    /// As written.
    pub text: String,
}

const OBJECTIVE_FORM: &str = "pQ:COLUMN (0 < Q < 100, e.g. p95:max_coupling_torque_pct), mean:COLUMN or exceedance:COLUMN>VALUE[,COLUMN>VALUE...]";

impl Objective {
    /// Parses `--objective` against the study's columns.
    pub fn parse(s: &str, study: &Study) -> Result<Self> {
        let Some((stat, rest)) = s.split_once(':') else {
            return Err(invalid("--objective", s, OBJECTIVE_FORM));
        };
        let stat = stat.trim();
        if stat == "exceedance" {
            let limits = rest
                .split(',')
                .map(|l| Limit::parse_as("--objective", l, study))
                .collect::<Result<Vec<_>>>()?;
            return Ok(Self {
                statistic: Statistic::Exceedance,
                column: None,
                limits,
                text: s.to_string(),
            });
        }
        let statistic = if stat == "mean" {
            Statistic::Mean
        } else if let Some(q) = stat.strip_prefix('p') {
            match q.parse::<f64>() {
                Ok(q) if q > 0.0 && q < 100.0 => Statistic::Quantile(q / 100.0),
                _ => return Err(invalid("--objective", s, OBJECTIVE_FORM)),
            }
        } else {
            return Err(invalid("--objective", s, OBJECTIVE_FORM));
        };
        // A quantile limit of value 1 only to reuse the column check.
        let column = Limit::parse_as("--objective", &format!("{}>1", rest.trim()), study)?.column;
        Ok(Self {
            statistic,
            column: Some(column),
            limits: vec![],
            text: s.to_string(),
        })
    }

    /// The unit of the objective's value.
    pub fn unit(&self) -> &'static str {
        match (&self.column, self.statistic) {
            (_, Statistic::Exceedance) => "probability per start",
            (Some(c), _) => c.unit(),
            (None, _) => "",
        }
    }

    /// The per-start-up value the statistic reads: the metric (a failed start-up `+inf`), or
    /// 1 when any limit is exceeded (or the start-up failed), else 0.
    pub fn per_sample(&self, r: &Row) -> f64 {
        match self.statistic {
            Statistic::Exceedance => {
                let any = self.limits.iter().any(|l| {
                    let y = l.of(r);
                    y.is_nan() || y > l.value
                });
                if any {
                    1.0
                } else {
                    0.0
                }
            }
            _ => {
                let c = self
                    .column
                    .as_ref()
                    .expect("a metric objective has a column");
                let y = match &r.outcome {
                    Some(o) if r.status == "ok" => c.value(o).f64(),
                    _ => f64::NAN,
                };
                if y.is_nan() {
                    f64::INFINITY
                } else {
                    y
                }
            }
        }
    }

    /// The statistic of per-sample values.
    pub fn of(&self, v: &[f64]) -> f64 {
        match self.statistic {
            Statistic::Quantile(q) => {
                let mut x = v.to_vec();
                x.sort_by(f64::total_cmp);
                quantile_inf(&x, q)
            }
            Statistic::Mean | Statistic::Exceedance => v.iter().sum::<f64>() / v.len() as f64,
        }
    }

    /// The 95 % interval of the statistic from per-sample values (module docs).
    pub fn interval(&self, v: &[f64]) -> (f64, f64) {
        let n = v.len() as u64;
        match self.statistic {
            Statistic::Quantile(q) => {
                let mut x = v.to_vec();
                x.sort_by(f64::total_cmp);
                let (l, u) = quantile_ci_ranks(n, q);
                (
                    l.map_or(f64::NEG_INFINITY, |l| x[l as usize - 1]),
                    u.map_or(f64::INFINITY, |u| x[u as usize - 1]),
                )
            }
            Statistic::Exceedance => {
                clopper_pearson(v.iter().filter(|&&x| x > 0.5).count() as u64, n)
            }
            Statistic::Mean => {
                let m = self.of(v);
                let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n.max(2) - 1) as f64;
                let h = 1.96 * (var / n as f64).sqrt();
                (m - h, m + h)
            }
        }
    }
}

/// Type-7 quantile of sorted values that may end in `+inf` (a failed start-up): `+inf` when
/// the interpolation reaches one.
fn quantile_inf(x: &[f64], q: f64) -> f64 {
    let h = (x.len() - 1) as f64 * q;
    let hi = (h.floor() as usize + 1).min(x.len() - 1);
    if x[hi].is_infinite() && h > h.floor() || x[h.floor() as usize].is_infinite() {
        f64::INFINITY
    } else {
        quantile_sorted(x, q)
    }
}

/// How to tune.
#[derive(Clone, Debug)]
pub struct Options {
    /// `all` or ring names `a,b`.
    pub rings: String,
    /// Quantities, e.g. `stiffness,damping`.
    pub vary: String,
    /// Bounds of the stiffness, damping and inertia factors.
    pub bounds: [(f64, f64); 3],
    /// Sample points of the study each candidate is evaluated on.
    pub samples_per_eval: u64,
    /// Fresh sample points of the verification.
    pub verify_samples: u64,
    /// Space-filling points (None: the power of two at or above 4 per variable).
    pub explore: Option<usize>,
    /// Most candidates evaluated (None: the start, the space-filling points, the simplex and
    /// 20 per variable).
    pub max_evals: Option<usize>,
    /// Converged when the simplex's values agree within this fraction of the best.
    pub f_rtol: f64,
    /// Speculative Nelder-Mead steps ([`super::optimise`]): the same search in fewer batches.
    pub speculate: bool,
    /// Seed (None: the study's seed).
    pub seed: Option<u64>,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            rings: "all".into(),
            vary: "stiffness,damping".into(),
            bounds: [(0.5, 2.0), (0.25, 4.0), (0.5, 2.0)],
            samples_per_eval: 256,
            verify_samples: 1024,
            explore: None,
            max_evals: None,
            f_rtol: 1e-3,
            speculate: false,
            seed: None,
        }
    }
}

/// `(detuning, objective)` inside (below the level) and outside (at or above it) a crossing.
type Bracket = Option<((f64, f64), (f64, f64))>;

/// Detuning points of the tolerance search (fractions of frequency), each side.
const DETUNE_GRID: [f64; 5] = [0.03, 0.07, 0.15, 0.3, 0.5];
/// Bisections of the detuning bracket.
const DETUNE_BISECTIONS: usize = 3;
/// Bootstrap resamples of the gain's interval.
const BOOTSTRAP: usize = 2000;

/// A prepared tuning problem.
pub struct Tuner {
    /// The study whose `samples_per_eval` points every candidate is evaluated on.
    pub study: Study,
    /// The verification study: the same inputs, fresh points.
    pub verify: Study,
    /// The objective.
    pub objective: Objective,
    /// The design variables.
    pub variables: Vec<Variable>,
    /// The stiffness keys a frequency detuning scales: one per designed ring set.
    pub detune_keys: Vec<String>,
    /// Options.
    pub options: Options,
    /// The optimiser's options.
    pub search: optimise::Options,
}

fn check_range(name: &str, (lo, hi): (f64, f64)) -> Result<()> {
    if lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < 1.0 && hi > 1.0 {
        Ok(())
    } else {
        Err(invalid(
            name,
            format!("{lo},{hi}"),
            "0 < lo < 1 < hi (factors on the scenario's ring, which is the start)",
        ))
    }
}

impl Tuner {
    /// Prepares the tuning of `scenario`'s rings.
    pub fn new(scenario: &Scenario, objective: &str, o: Options) -> Result<Self> {
        let nominal = scenario.resolve()?;
        if nominal.rings.is_empty() {
            return Err(invalid(
                "absorber.placement",
                "\"none\" (no ring)",
                "\"motor\", \"compressor\" or \"dual\" (or [[absorber.ring]] entries) to tune",
            ));
        }
        if !(1..=100_000).contains(&o.samples_per_eval) {
            return Err(invalid(
                "--samples-per-eval",
                o.samples_per_eval,
                "1 to 100000",
            ));
        }
        if !(2..=1_000_000).contains(&o.verify_samples) {
            return Err(invalid(
                "--verify-samples",
                o.verify_samples,
                "2 to 1000000",
            ));
        }
        if !(o.f_rtol.is_finite() && o.f_rtol >= 0.0) {
            return Err(invalid("--f-rtol", o.f_rtol, "a number >= 0"));
        }
        for (q, b) in Quantity::ALL.iter().zip(o.bounds) {
            check_range(&format!("--{}-range", q.name()), b)?;
        }
        let mut quantities: Vec<Quantity> = Vec::new();
        for w in o.vary.split(',').map(str::trim) {
            let Some(q) = Quantity::ALL.iter().find(|q| q.name() == w) else {
                return Err(invalid(
                    "--vary",
                    format!("\"{w}\""),
                    "a list of stiffness, damping, inertia",
                ));
            };
            if quantities.contains(q) {
                return Err(invalid(
                    "--vary",
                    format!("\"{w}\" twice"),
                    "each quantity once",
                ));
            }
            quantities.push(*q);
        }
        // The ring sets and their key prefixes.
        let sets: Vec<(Option<String>, String)> = if o.rings.trim() == "all" {
            vec![(None, "absorber".into())]
        } else {
            let mut v = Vec::new();
            for name in o.rings.split(',').map(str::trim) {
                let Some(r) = nominal.rings.iter().find(|r| r.name == name) else {
                    let names: Vec<&str> = nominal.rings.iter().map(|r| r.name.as_str()).collect();
                    return Err(invalid(
                        "--rings",
                        format!("\"{name}\""),
                        &format!("\"all\" or ring names of the train ({})", names.join(", ")),
                    ));
                };
                if v.iter()
                    .any(|(n, _): &(Option<String>, String)| n.as_deref() == Some(name))
                {
                    return Err(invalid(
                        "--rings",
                        format!("\"{name}\" twice"),
                        "each ring once",
                    ));
                }
                let prefix = if scenario.is_general() {
                    format!("absorber.ring.{}", r.name)
                } else if r.name == "motor_ring" {
                    "absorber.motor".into()
                } else {
                    "absorber.compressor".into()
                };
                v.push((Some(r.name.clone()), prefix));
            }
            v
        };
        let mut variables = Vec::new();
        for (ring, prefix) in &sets {
            for &q in &quantities {
                variables.push(Variable {
                    ring: ring.clone(),
                    quantity: q,
                    key: format!("{prefix}.{}_scale", q.name()),
                    bounds: o.bounds[q.index()],
                });
            }
        }
        let detune_keys = sets
            .iter()
            .map(|(_, p)| format!("{p}.stiffness_scale"))
            .collect();
        let mut study = study_for(scenario, Some(o.samples_per_eval), &[])?;
        if let Some(s) = o.seed {
            study.seed = s;
        }
        let mut verify = study_for(scenario, Some(o.verify_samples), &[])?;
        verify.seed = mix(study.seed, 0x7475_6e65);
        let objective = Objective::parse(objective, &study)?;
        let n = variables.len();
        let explore = o.explore.unwrap_or((4 * n).next_power_of_two());
        let search = optimise::Options {
            explore,
            max_evals: o.max_evals.unwrap_or(explore + 1 + n + 20 * n),
            seed: study.seed,
            f_tol: 0.0,
            step: 0.4,
            speculate: o.speculate,
        };
        let t = Self {
            study,
            verify,
            objective,
            variables,
            detune_keys,
            options: o,
            search,
        };
        // Every key must exist in the scenario: apply the start design once.
        t.design(&t.study, &vec![1.0; n], 0.0)?;
        Ok(t)
    }

    /// `base` with design `x` (one factor per variable) and a frequency detuning `d` of every
    /// designed ring (stiffness x `(1 + d)^2`).
    pub fn design(&self, base: &Study, x: &[f64], d: f64) -> Result<Study> {
        let mut st = base.clone();
        for (v, &f) in self.variables.iter().zip(x) {
            st = st.with_scaled(&v.key, f)?;
        }
        if d != 0.0 {
            for k in &self.detune_keys {
                st = st.with_scaled(k, (1.0 + d).powi(2))?;
            }
        }
        Ok(st)
    }

    /// `label factor, ...` of design `x`, factors to `digits` decimals.
    pub fn describe(&self, x: &[f64], digits: usize) -> String {
        self.variables
            .iter()
            .zip(x)
            .map(|(v, s)| format!("{} {s:.digits$}", v.label()))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The per-sample objective values of each `(design, detuning)` on the first `n` points
    /// of `base`, in one backend batch; `spent` counts the start-ups.
    pub fn per_sample(
        &self,
        base: &Study,
        designs: &[(Vec<f64>, f64)],
        backend: &dyn Backend,
        spent: &mut u64,
    ) -> Result<Vec<Vec<f64>>> {
        let units: Vec<UnitPoint> = (0..base.samples).map(|i| (i, base.unit(i))).collect();
        let studies = designs
            .iter()
            .map(|(x, d)| self.design(base, x, *d))
            .collect::<Result<Vec<_>>>()?;
        let jobs: Vec<Job> = studies.iter().map(|s| (s, units.as_slice())).collect();
        let rows = run_many(&jobs, backend, &mut |_| {})?;
        *spent += (designs.len() * units.len()) as u64;
        Ok(rows
            .iter()
            .map(|r| r.iter().map(|row| self.objective.per_sample(row)).collect())
            .collect())
    }

    /// Runs the search, the verification and the detuning tolerance on `backend`; `say`
    /// hears a line per batch.
    pub fn run(&self, backend: &dyn Backend, say: &mut dyn FnMut(String)) -> Result<Tuned> {
        let t0 = std::time::Instant::now();
        let n = self.variables.len();
        let mut spent = 0u64;
        let bounds: Vec<(f64, f64)> = self.variables.iter().map(|v| v.bounds).collect();
        let start = vec![1.0; n];
        let mut candidates = 0usize;
        let mut search = self.search;
        // The reference first, alone: the search's convergence tolerance is relative to its
        // value (`--f-rtol`); the space-filling batch then skips it.
        let reference =
            self.per_sample(&self.study, &[(start.clone(), 0.0)], backend, &mut spent)?;
        let f_ref_search = self.objective.of(&reference[0]);
        search.f_tol = if f_ref_search.is_finite() {
            self.options.f_rtol * f_ref_search.abs()
        } else {
            0.0
        };
        if self.objective.statistic == Statistic::Exceedance {
            // At least half a start-up of the search points.
            search.f_tol = search.f_tol.max(0.5 / self.study.samples as f64);
        }
        say(format!(
            "reference (the scenario's ring) on the {} search points: {} = {}",
            self.study.samples,
            self.objective.text,
            fmt(f_ref_search)
        ));
        let mut err: Option<Error> = None;
        let known = (start.clone(), f_ref_search);
        let mut best = f_ref_search;
        let min: Minimum = {
            let mut f = |xs: &[Vec<f64>]| -> Result<Vec<f64>> {
                // The reference is already known.
                let fresh: Vec<(Vec<f64>, f64)> = xs
                    .iter()
                    .filter(|x| **x != known.0)
                    .map(|x| (x.clone(), 0.0))
                    .collect();
                let vals = match self.per_sample(&self.study, &fresh, backend, &mut spent) {
                    Ok(v) => v,
                    Err(e) => {
                        let msg = e.to_string();
                        err = Some(e);
                        return Err(Error::Numerical(msg));
                    }
                };
                let mut it = vals.iter().map(|v| self.objective.of(v));
                let out: Vec<f64> = xs
                    .iter()
                    .map(|x| {
                        if *x == known.0 {
                            known.1
                        } else {
                            it.next().expect("a value per fresh point")
                        }
                    })
                    .collect();
                for (x, v) in xs.iter().zip(&out) {
                    if *x == known.0 {
                        continue;
                    }
                    candidates += 1;
                    best = best.min(*v);
                    say(format!(
                        "candidate {candidates}{}: {} -> {} (best {})",
                        if xs.len() > 1 { " (of a batch)" } else { "" },
                        self.describe(x, 4),
                        fmt(*v),
                        fmt(best)
                    ));
                }
                Ok(out)
            };
            match optimise::minimise(&bounds, &start, &search, &mut f) {
                Ok(m) => m,
                Err(e) => return Err(err.take().unwrap_or(e)),
            }
        };
        say(format!(
            "search ended ({}) after {} candidates{} in {} batches: {} = {} at {}",
            match min.stop {
                Stop::Converged => "converged",
                Stop::Budget => "evaluation budget spent",
            },
            min.used,
            if min.history.len() > min.used {
                format!(" (and {} speculative)", min.history.len() - min.used)
            } else {
                String::new()
            },
            min.batches,
            self.objective.text,
            fmt(min.f),
            self.describe(&min.x, 4)
        ));

        // Verification on fresh points, paired.
        let ver = self.per_sample(
            &self.verify,
            &[(start.clone(), 0.0), (min.x.clone(), 0.0)],
            backend,
            &mut spent,
        )?;
        let (f_ref, f_opt) = (self.objective.of(&ver[0]), self.objective.of(&ver[1]));
        let gain = f_ref - f_opt;
        let gain_ci = self.paired_interval(&ver[0], &ver[1]);
        say(format!(
            "verification on {} fresh points: reference {}, optimum {}, gain {} (95 % {} to {})",
            self.verify.samples,
            fmt(f_ref),
            fmt(f_opt),
            fmt(gain),
            fmt(gain_ci.0),
            fmt(gain_ci.1)
        ));

        let detuning = if gain > 0.0 && gain.is_finite() {
            Some(self.detuning(&min.x, f_opt, f_opt + 0.5 * gain, backend, &mut spent)?)
        } else {
            None
        };
        let rings = |x: &[f64]| -> Result<Vec<RingDesign>> {
            let st = self.design(&self.study, x, 0.0)?;
            let train = st.base_scenario()?.resolve()?;
            Ok(train
                .rings
                .iter()
                .map(|r| {
                    let (j, k, c) = (
                        r.inertia_kgm2,
                        r.stiffness_nm_per_rad,
                        r.damping_nms_per_rad,
                    );
                    RingDesign {
                        name: r.name.clone(),
                        node: train.nodes[r.node].name.clone(),
                        inertia_kgm2: j,
                        stiffness_nm_per_rad: k,
                        damping_nms_per_rad: c,
                        tuning_frequency_hz: (k / j).sqrt() / (2.0 * std::f64::consts::PI),
                        damping_ratio: c / (2.0 * (k * j).sqrt()),
                    }
                })
                .collect())
        };
        let at_bound = self
            .variables
            .iter()
            .zip(&min.x)
            .filter(|(v, &x)| (x / v.bounds.0).ln() < 0.005 || (v.bounds.1 / x).ln() < 0.005)
            .map(|(v, _)| v.label())
            .collect();
        Ok(Tuned {
            reference: Design {
                scales: start.clone(),
                search_value: f_ref_search,
                value: f_ref,
                ci95: self.objective.interval(&ver[0]),
                rings: rings(&start)?,
            },
            optimum: Design {
                scales: min.x.clone(),
                search_value: min.f,
                value: f_opt,
                ci95: self.objective.interval(&ver[1]),
                rings: rings(&min.x)?,
            },
            gain,
            gain_ci95: gain_ci,
            at_bound,
            detuning,
            search: min,
            f_tol: search.f_tol,
            startups: spent,
            wall_s: t0.elapsed().as_secs_f64(),
        })
    }

    /// The 95 % paired-bootstrap interval of `of(a) - of(b)`.
    fn paired_interval(&self, a: &[f64], b: &[f64]) -> (f64, f64) {
        let n = a.len();
        let mut rng = ChaCha8Rng::seed_from_u64(mix(self.study.seed, 0x626f_6f74));
        let mut d: Vec<f64> = (0..BOOTSTRAP)
            .map(|_| {
                let idx: Vec<usize> = (0..n).map(|_| rng.random_range(0..n)).collect();
                let ra: Vec<f64> = idx.iter().map(|&i| a[i]).collect();
                let rb: Vec<f64> = idx.iter().map(|&i| b[i]).collect();
                self.objective.of(&ra) - self.objective.of(&rb)
            })
            .collect();
        d.sort_by(f64::total_cmp);
        (quantile_sorted(&d, 0.025), quantile_sorted(&d, 0.975))
    }

    /// The detuning (fraction of frequency, each side) at which the optimum's objective on
    /// the verification points (`f_opt` there, below `level`) reaches `level` (module docs).
    fn detuning(
        &self,
        x: &[f64],
        f_opt: f64,
        level: f64,
        backend: &dyn Backend,
        spent: &mut u64,
    ) -> Result<Detuning> {
        let mut points: Vec<(f64, f64)> = Vec::new();
        let mut eval = |ds: &[f64], spent: &mut u64| -> Result<Vec<f64>> {
            let designs: Vec<(Vec<f64>, f64)> = ds.iter().map(|&d| (x.to_vec(), d)).collect();
            let v = self.per_sample(&self.verify, &designs, backend, spent)?;
            let f: Vec<f64> = v.iter().map(|v| self.objective.of(v)).collect();
            points.extend(ds.iter().copied().zip(f.iter().copied()));
            Ok(f)
        };
        let grid: Vec<f64> = DETUNE_GRID
            .iter()
            .map(|d| -d)
            .chain(DETUNE_GRID.iter().copied())
            .collect();
        let g = eval(&grid, spent)?;
        // Per side: the bracket (inside, outside) around the first crossing, with values.
        let m = DETUNE_GRID.len();
        let mut brackets: Vec<Bracket> = Vec::new();
        for side in 0..2 {
            let vals: Vec<(f64, f64)> = (0..m)
                .map(|j| {
                    let i = if side == 0 { j } else { m + j };
                    (grid[i], g[i])
                })
                .collect();
            let mut inside = (0.0, f_opt);
            let mut found = None;
            for &(d, f) in &vals {
                if f >= level {
                    found = Some((inside, (d, f)));
                    break;
                }
                inside = (d, f);
            }
            brackets.push(found);
        }
        for _ in 0..DETUNE_BISECTIONS {
            let mids: Vec<f64> = brackets
                .iter()
                .flatten()
                .map(|(a, b)| 0.5 * (a.0 + b.0))
                .collect();
            if mids.is_empty() {
                break;
            }
            let f = eval(&mids, spent)?;
            for (k, b) in brackets.iter_mut().flatten().enumerate() {
                let (d, v) = (mids[k], f[k]);
                if v >= level {
                    b.1 = (d, v);
                } else {
                    b.0 = (d, v);
                }
            }
        }
        // Linear interpolation of the crossing inside the final bracket (inside below the
        // level, outside at or above it).
        let edge =
            |b: &Bracket| b.map(|((d0, f0), (d1, f1))| d0 + (d1 - d0) * (level - f0) / (f1 - f0));
        let lo = edge(&brackets[0]);
        let hi = edge(&brackets[1]);
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        Ok(Detuning {
            level,
            frequency_detuning_pct: (lo.map(|d| d * 100.0), hi.map(|d| d * 100.0)),
            beyond_pct: DETUNE_GRID[m - 1] * 100.0,
            points,
        })
    }
}

fn fmt(x: f64) -> String {
    if x.abs() >= 0.01 || x == 0.0 || !x.is_finite() {
        format!("{x:.3}")
    } else {
        format!("{x:.3e}")
    }
}

/// A ring in physical units (its own shaft's: inertia, stiffness, damping as fitted).
#[derive(Clone, Debug, Serialize)]
pub struct RingDesign {
    /// Ring name.
    pub name: String,
    /// Host node.
    pub node: String,
    /// Inertia [kg m^2].
    pub inertia_kgm2: f64,
    /// Stiffness [N m/rad].
    pub stiffness_nm_per_rad: f64,
    /// Damping [N m s/rad].
    pub damping_nms_per_rad: f64,
    /// `sqrt(K_a / J_a) / 2 pi` [Hz].
    pub tuning_frequency_hz: f64,
    /// `C_a / (2 sqrt(K_a J_a))`.
    pub damping_ratio: f64,
}

/// One verified design.
#[derive(Clone, Debug, Serialize)]
pub struct Design {
    /// One factor per variable.
    pub scales: Vec<f64>,
    /// The objective on the search points.
    pub search_value: f64,
    /// The objective on the fresh points.
    pub value: f64,
    /// Its 95 % interval.
    pub ci95: (f64, f64),
    /// Every ring of the train with this design.
    pub rings: Vec<RingDesign>,
}

/// The detuning the optimum tolerates.
#[derive(Clone, Debug, Serialize)]
pub struct Detuning {
    /// The objective at which half of the gain is lost.
    pub level: f64,
    /// The frequency detuning [%] (negative: softer) that reaches it, each side; None when
    /// not within `beyond_pct`.
    pub frequency_detuning_pct: (Option<f64>, Option<f64>),
    /// The largest detuning tried [%].
    pub beyond_pct: f64,
    /// Every `(detuning fraction, objective)` evaluated.
    pub points: Vec<(f64, f64)>,
}

/// The result of [`Tuner::run`].
#[derive(Clone, Debug, Serialize)]
pub struct Tuned {
    /// The scenario's ring.
    pub reference: Design,
    /// The best ring found.
    pub optimum: Design,
    /// `reference.value - optimum.value` on the fresh points (positive: the optimum is better).
    pub gain: f64,
    /// Its 95 % paired-bootstrap interval.
    pub gain_ci95: (f64, f64),
    /// Variables whose optimum lies on a bound.
    pub at_bound: Vec<String>,
    /// The detuning the optimum tolerates (None when it does not beat the reference).
    pub detuning: Option<Detuning>,
    /// The search.
    pub search: Minimum,
    /// The search's convergence tolerance.
    pub f_tol: f64,
    /// Start-ups run.
    pub startups: u64,
    /// Wall time [s].
    pub wall_s: f64,
}

impl Tuner {
    /// `tune.json`'s object.
    pub fn summary(&self, t: &Tuned, backend: &str) -> Value {
        let labels: Vec<String> = self.variables.iter().map(|v| v.label()).collect();
        let named = |x: &[f64]| -> serde_json::Map<String, Value> {
            labels
                .iter()
                .zip(x)
                .map(|(l, v)| (l.clone(), json!(v)))
                .collect()
        };
        let design = |d: &Design| {
            json!({
                "scales": named(&d.scales),
                "search_value": finite(d.search_value),
                "value": finite(d.value),
                "ci95": [finite(d.ci95.0), finite(d.ci95.1)],
                "rings": d.rings,
            })
        };
        json!({
            "scenario": self.study.scenario.name,
            "objective": {
                "text": self.objective.text,
                "statistic": self.objective.statistic,
                "unit": self.objective.unit(),
            },
            "rings": self.options.rings,
            "variables": self.variables,
            "samples_per_eval": self.study.samples,
            "verify_samples": self.verify.samples,
            "seed": self.study.seed,
            "optimiser": {
                "method": "space-filling start (scrambled Sobol) + Nelder-Mead (argmin 0.11's step), bounds by the sine transform",
                "explore": self.search.explore,
                "max_evals": self.search.max_evals,
                "f_tol": t.f_tol,
                "stop": t.search.stop,
                "evaluations": t.search.used,
                "speculate": self.search.speculate,
                "speculative_evaluations": t.search.history.len() - t.search.used,
                "batches": t.search.batches,
            },
            "reference": design(&t.reference),
            "optimum": design(&t.optimum),
            "gain": {
                "value": finite(t.gain),
                "ci95": [finite(t.gain_ci95.0), finite(t.gain_ci95.1)],
                "relative_pct": finite(100.0 * t.gain / t.reference.value),
                "unit": self.objective.unit(),
            },
            "at_bound": t.at_bound,
            "detuning_tolerance": t.detuning.as_ref().map(|d| json!({
                "half_gain_level": d.level,
                "frequency_detuning_pct": [d.frequency_detuning_pct.0, d.frequency_detuning_pct.1],
                "beyond_pct": d.beyond_pct,
                "points": d.points.iter().map(|(x, f)| json!({"frequency_detuning_pct": x * 100.0, "value": finite(*f)})).collect::<Vec<_>>(),
            })),
            "startups": t.startups,
            "backend": backend,
            "wall_s": t.wall_s,
        })
    }

    /// Writes `evaluations.parquet`: every candidate of the search, in order.
    pub fn write_evaluations(&self, path: &Path, t: &Tuned) -> Result<()> {
        let h = &t.search.history;
        let mut c = Columns::new(h.len());
        c.push("evaluation", (0..h.len() as u64).collect::<Vec<u64>>());
        c.push(
            "stage",
            h.iter()
                .map(|e| match e.stage {
                    Stage::Start => "start",
                    Stage::Explore => "explore",
                    Stage::NelderMead => "nelder-mead",
                    Stage::Speculative => "speculative",
                })
                .collect::<Vec<_>>(),
        );
        for (k, v) in self.variables.iter().enumerate() {
            c.push(v.label(), h.iter().map(|e| e.x[k]).collect::<Vec<f64>>());
        }
        c.push(
            "objective",
            h.iter()
                .map(|e| e.f.is_finite().then_some(e.f))
                .collect::<Vec<Option<f64>>>(),
        );
        c.write(path)
    }
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// Runs `t` into folder `out`: `tune.json` and `evaluations.parquet`. Returns the summary.
pub fn run_to_folder(
    t: &Tuner,
    backend: &dyn Backend,
    out: &Path,
    say: &mut dyn FnMut(String),
) -> Result<(Tuned, Value)> {
    std::fs::create_dir_all(out).map_err(|e| Error::Io {
        path: out.display().to_string(),
        cause: e,
    })?;
    let r = t.run(backend, say)?;
    let summary = t.summary(&r, &backend.describe());
    t.write_evaluations(&out.join(EVALUATIONS), &r)?;
    crate::io::write_atomic(
        &out.join(TUNE),
        (serde_json::to_string_pretty(&summary).expect("json") + "\n").as_bytes(),
    )?;
    Ok((r, summary))
}
