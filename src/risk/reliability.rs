//! `torsim reliability`: the probability per start that a start-up exceeds one or more limits,
//! by subset simulation or crude Monte-Carlo ([`super::subset`]) in the standard normal space
//! of the study's inputs.
//!
//! The inputs are the scenario's `[[study.vary]]` entries (or the default tolerances of
//! [`super::study_for`] when it has no `[study]`): point `z` (one independent standard normal
//! per entry) maps to the unit coordinates of [`Study::unit_from_normal`] (the Gaussian copula
//! of `[[study.correlate]]` included) and through each entry's marginal to its value, exactly
//! as the study's sampler maps its uniforms. Bounded marginals (uniform, truncated normal)
//! stay within their bounds however far out `z` goes.
//!
//! **The failure event** is "any of" the limits, `--limit COLUMN>VALUE` for any metric column
//! of the study's samples (main, per element, per ring; the names of `samples.parquet`). The
//! response is `max_k y_k / L_k`, failure when it exceeds 1: one scale for limits of
//! different units, on which subset simulation sets its intermediate thresholds. A start-up
//! that fails (status not `ok`) has no response and counts as a failure (see
//! [`super::subset`]).
//!
//! Output folder: `reliability.json` (estimate, interval, levels, importance factors, the most
//! likely failure point in physical units, the start-ups spent and the number crude
//! Monte-Carlo would need for the same coefficient of variation), `samples.parquet` (the last
//! level's samples: their `z`, input values, limit metrics, response and whether they fail),
//! and `checkpoint.json` after every level (`--resume` continues from it).

use super::study_for;
use super::subset::{self, Checkpoint, Estimate, Options};
use crate::backend::Backend;
use crate::error::{invalid, Error, Result};
use crate::metrics::catalog::Column;
use crate::scenario::Scenario;
use crate::study::folder::{CHECKPOINT, RELIABILITY, SAMPLES};
use crate::study::table::Columns;
use crate::study::{run_units, Row, Study, UnitPoint};
use serde_json::{json, Value};
use std::cell::RefCell;
use std::collections::HashMap;
use std::path::Path;

/// One limit of the failure event: `column > value`.
#[derive(Clone, Debug)]
pub struct Limit {
    /// The metric column.
    pub column: Column,
    /// The limit, in the column's unit (> 0).
    pub value: f64,
}

impl Limit {
    /// `COLUMN>VALUE` against the study's columns.
    pub fn parse(s: &str, study: &Study) -> Result<Self> {
        Self::parse_as("--limit", s, study)
    }

    /// The study's limits by name, as `(name, column, value)`: `[limits]`'s
    /// `coupling_peak_torque_pct` and `pp_deflection_deg`, its element and ring limits and
    /// the elements' catalogue ratings (`elem_NAME_max_torque_rating`, ...).
    pub fn named(study: &Study) -> Vec<(String, String, f64)> {
        let l = &study.limits;
        let mut out = vec![];
        if let Some(v) = l.coupling_peak_torque_pct {
            out.push((
                "coupling_peak_torque_pct".into(),
                "max_coupling_torque_pct".into(),
                v,
            ));
        }
        if let Some(v) = l.pp_deflection_deg {
            out.push((
                "pp_deflection_deg".into(),
                "max_pp_deflection_deg".into(),
                v,
            ));
        }
        for (name, column, _, v) in &l.named {
            out.push((name.clone(), column.clone(), *v));
        }
        out
    }

    /// [`Limit::parse`] of the value of option `field` (for its messages): `COLUMN>VALUE`, or
    /// the name of one of the study's limits ([`Limit::named`]).
    pub fn parse_as(field: &str, s: &str, study: &Study) -> Result<Self> {
        let Some((name, v)) = s.split_once('>') else {
            let named = Self::named(study);
            if let Some((_, column, value)) = named.iter().find(|(n, _, _)| n == s.trim()) {
                return Self::parse_as(field, &format!("{column}>{value}"), study);
            }
            let names: Vec<&str> = named.iter().map(|(n, _, _)| n.as_str()).collect();
            let also = if names.is_empty() {
                String::new()
            } else {
                format!(", or a limit of the scenario: {}", names.join(", "))
            };
            return Err(invalid(
                field,
                s,
                &format!("COLUMN>VALUE, e.g. max_coupling_torque_pct>150{also}"),
            ));
        };
        let name = name.trim();
        let Some(column) = study.columns.iter().find(|c| c.name == name) else {
            let names: Vec<&str> = study
                .columns
                .iter()
                .filter(|c| !c.flag())
                .map(|c| c.name.as_str())
                .collect();
            return Err(invalid(
                field,
                name,
                &format!("a metric column of the scenario: {}", names.join(", ")),
            ));
        };
        if column.flag() {
            return Err(invalid(
                field,
                name,
                "a numeric metric (this one is a flag)",
            ));
        }
        let value: f64 = v
            .trim()
            .parse()
            .map_err(|_| invalid(field, s, "COLUMN>VALUE with VALUE a number"))?;
        if !(value.is_finite() && value > 0.0) {
            return Err(invalid(
                &format!("{field} {name}"),
                value,
                "a finite number > 0 (the response is the metric over its limit)",
            ));
        }
        Ok(Self {
            column: column.clone(),
            value,
        })
    }

    /// `COLUMN>VALUE`.
    pub fn label(&self) -> String {
        format!("{}>{}", self.column.name, self.value)
    }

    /// The limit's metric in row `r` (NaN when the start-up failed).
    pub fn of(&self, r: &Row) -> f64 {
        match &r.outcome {
            Some(o) if r.status == "ok" => self.column.value(o).f64(),
            _ => f64::NAN,
        }
    }
}

/// What [`Analysis::run`] hands each finished level: the level, the checkpoint after it, the
/// limit metrics of the checkpoint's samples.
pub type OnLevel<'a> = dyn FnMut(&subset::Level, &Checkpoint, &[Vec<f64>]) -> Result<()> + 'a;

/// What [`Analysis::run_subsets`] hands each batch that finished levels: those levels with
/// their runs' checkpoints, and the limit metrics of each checkpoint's samples.
pub type OnLevels<'a> = dyn FnMut(&[subset::LevelDone], &[Vec<Vec<f64>>]) -> Result<()> + 'a;

/// A saved subset run: its checkpoint and the limit metrics of the checkpoint's samples.
pub type Saved = (Checkpoint, Vec<Vec<f64>>);

/// The limit metrics of every point evaluated, keyed by the point's bits: the samples a level
/// keeps are copies of evaluated points.
#[derive(Default)]
struct Memo(RefCell<HashMap<Vec<u64>, Vec<f64>>>);

impl Memo {
    fn bits(z: &[f64]) -> Vec<u64> {
        z.iter().map(|x| x.to_bits()).collect()
    }

    fn insert(&self, zs: &[Vec<f64>], metrics: Vec<Vec<f64>>) {
        let mut c = self.0.borrow_mut();
        for (z, m) in zs.iter().zip(metrics) {
            c.insert(Self::bits(z), m);
        }
    }

    /// The metrics of `zs` (NaN for a point never evaluated).
    fn lookup(&self, zs: &[Vec<f64>], width: usize) -> Vec<Vec<f64>> {
        let c = self.0.borrow();
        zs.iter()
            .map(|z| {
                c.get(&Self::bits(z))
                    .cloned()
                    .unwrap_or_else(|| vec![f64::NAN; width])
            })
            .collect()
    }
}

/// The method of `torsim reliability`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Subset simulation.
    Subset,
    /// Crude Monte-Carlo (`level_samples` start-ups).
    MonteCarlo,
    /// Subset simulation to find the most likely failure point, then importance sampling
    /// (`level_samples` start-ups) centred on it.
    ImportanceSampling,
}

impl crate::error::Named for Method {
    const FIELD: &'static str = "method";
    const VALUES: &'static [(Self, &'static str, &'static str)] = &[
        (
            Method::Subset,
            "subset",
            "Subset simulation (Au and Beck 2001): levels of conditional samples, for 1e-3 to 1e-8",
        ),
        (
            Method::MonteCarlo,
            "mc",
            "Crude Monte-Carlo: `level-samples` independent start-ups",
        ),
        (
            Method::ImportanceSampling,
            "is",
            "Subset simulation, then importance sampling (`level-samples` start-ups) centred on the most likely failure point it found",
        ),
    ];
}

/// The seed of a reliability run: the one given, else the scenario's `[study] seed`, else 1
/// (the study's own default), so a run without `--seed` samples the study's stream.
pub fn default_seed(scenario: &Scenario, seed: Option<u64>) -> u64 {
    seed.unwrap_or_else(|| scenario.study.as_ref().and_then(|st| st.seed).unwrap_or(1))
}

/// Checks the run options of `run_to_folder` against the method: a target CoV in (0, 1) and
/// with subset simulation only; `runs` in 1 to [`MAX_RUNS`], several only with subset
/// simulation; `resume` continues the saved runs (as many as `runs`), so not with a target CoV
/// (whose rounds are resumed one run at a time by their seeds).
pub fn check_run(method: Method, target_cov: Option<f64>, resume: bool, runs: usize) -> Result<()> {
    if !(1..=MAX_RUNS).contains(&runs) {
        return Err(invalid("runs", runs, &format!("1 to {MAX_RUNS}")));
    }
    if runs > 1 && method != Method::Subset {
        return Err(invalid("runs", runs, "1, unless the method is subset"));
    }
    if let Some(c) = target_cov {
        if !(c.is_finite() && c > 0.0 && c < 1.0) {
            return Err(invalid("target-cov", c, "a number in (0, 1)"));
        }
        if method != Method::Subset {
            return Err(invalid("target-cov", c, "only with method subset"));
        }
        if resume {
            return Err(invalid(
                "resume",
                "with target-cov",
                "the runs of one checkpoint (resume the runs of a target CoV one at a time with their seeds)",
            ));
        }
    }
    Ok(())
}

/// A reliability analysis: the study, its limits, how.
pub struct Analysis {
    /// The study whose inputs are sampled.
    pub study: Study,
    /// The failure event: any of these.
    pub limits: Vec<Limit>,
    /// Method.
    pub method: Method,
    /// Subset options (`level_samples` and `seed` also for Monte-Carlo).
    pub options: Options,
}

impl Analysis {
    /// The analysis of `scenario` with limits `COLUMN>VALUE`.
    pub fn new(
        scenario: &Scenario,
        limits: &[String],
        method: Method,
        options: Options,
    ) -> Result<Self> {
        match method {
            Method::Subset | Method::ImportanceSampling => options.validate()?,
            Method::MonteCarlo if options.level_samples == 0 => {
                return Err(invalid("level-samples", 0, "at least 1"))
            }
            Method::MonteCarlo => {}
        }
        let study = study_for(scenario, None, &[])?;
        if limits.is_empty() {
            return Err(invalid("--limit", "none", "at least one COLUMN>VALUE"));
        }
        let limits = limits
            .iter()
            .map(|l| Limit::parse(l, &study))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            study,
            limits,
            method,
            options,
        })
    }

    /// The responses (`max_k y_k / L_k`) and the limit metrics of the start-ups at `z`.
    pub fn evaluate(
        &self,
        z: &[Vec<f64>],
        backend: &dyn Backend,
        progress: &mut dyn FnMut(usize),
    ) -> Result<(Vec<f64>, Vec<Vec<f64>>)> {
        let units: Vec<UnitPoint> = z
            .iter()
            .enumerate()
            .map(|(i, z)| (i as u64, self.study.unit_from_normal(z)))
            .collect();
        let rows = run_units(&self.study, &units, backend, progress)?;
        let metrics: Vec<Vec<f64>> = rows
            .iter()
            .map(|r| self.limits.iter().map(|l| l.of(r)).collect())
            .collect();
        let response = metrics
            .iter()
            .map(|m| {
                self.limits
                    .iter()
                    .zip(m)
                    .fold(f64::NEG_INFINITY, |a, (l, &y)| {
                        if a.is_nan() || y.is_nan() {
                            f64::NAN
                        } else {
                            a.max(y / l.value)
                        }
                    })
            })
            .collect();
        Ok((response, metrics))
    }

    /// The model of the subset engine: the responses of a batch of points, their limit metrics
    /// remembered in `memo`.
    fn model<'s>(
        &'s self,
        backend: &'s dyn Backend,
        memo: &'s Memo,
    ) -> impl FnMut(&[Vec<f64>]) -> Result<Vec<f64>> + 's {
        move |z: &[Vec<f64>]| {
            let (response, metrics) = self.evaluate(z, backend, &mut |_| {})?;
            memo.insert(z, metrics);
            Ok(response)
        }
    }

    /// Runs the analysis on `backend`; `on_level` sees each level with the checkpoint to
    /// resume from and the limit metrics of the checkpoint's samples, `resume` continues a
    /// saved subset run (with the metrics saved beside it). Returns the estimate and the limit
    /// metrics of its samples.
    pub fn run(
        &self,
        backend: &dyn Backend,
        on_level: &mut OnLevel,
        resume: Option<Saved>,
    ) -> Result<(Estimate, Vec<Vec<f64>>)> {
        let dims = self.study.inputs.len();
        if self.method == Method::MonteCarlo {
            let memo = Memo::default();
            let mut model = self.model(backend, &memo);
            let est = subset::monte_carlo(
                dims,
                1.0,
                self.options.level_samples,
                self.options.seed,
                &mut model,
            )?;
            let metrics = memo.lookup(&est.samples, self.limits.len());
            return Ok((est, metrics));
        }
        let (ss, ss_metrics) = self
            .run_subsets(
                backend,
                std::slice::from_ref(&self.options),
                &mut |done, metrics| {
                    for (d, m) in done.iter().zip(metrics) {
                        on_level(&d.level, &d.checkpoint, m)?;
                    }
                    Ok(())
                },
                vec![resume],
            )?
            .pop()
            .expect("one run");
        if self.method == Method::Subset {
            return Ok((ss, ss_metrics));
        }
        let Some(center) = ss.design_point.clone() else {
            return Err(Error::Numerical(format!(
                "importance sampling: subset simulation found no failing start-up in {} levels (P < {:.3e}); nothing to centre on",
                ss.levels.len(),
                ss.ci95.1
            )));
        };
        let memo = Memo::default();
        let mut model = self.model(backend, &memo);
        let mut is = subset::importance_sampling(
            1.0,
            &center,
            self.options.level_samples,
            self.options.seed,
            &mut model,
        )?;
        // The subset levels stay on record; the estimate is the sampling's.
        let mut levels = ss.levels.clone();
        levels.extend(is.levels.iter().cloned().map(|mut l| {
            l.level = ss.levels.len();
            l
        }));
        is.levels = levels;
        is.evaluations += ss.evaluations;
        is.design_point = is.design_point.or(Some(center));
        let metrics = memo.lookup(&is.samples, self.limits.len());
        Ok((is, metrics))
    }

    /// Independent subset runs, one per entry of `opts`, in lockstep
    /// ([`subset::subset_runs`]: one backend batch per chain step of all of them).
    /// `on_levels` sees the levels each batch finished, with their checkpoints and the limit
    /// metrics of the checkpoints' samples; `resume` holds a saved run (with its metrics) per
    /// entry, or is empty. Returns each run's estimate and the limit metrics of its samples.
    pub fn run_subsets(
        &self,
        backend: &dyn Backend,
        opts: &[Options],
        on_levels: &mut OnLevels,
        resume: Vec<Option<Saved>>,
    ) -> Result<Vec<(Estimate, Vec<Vec<f64>>)>> {
        let width = self.limits.len();
        let memo = Memo::default();
        let resume: Vec<Option<Checkpoint>> = resume
            .into_iter()
            .map(|r| {
                r.map(|(ck, metrics)| {
                    memo.insert(&ck.samples, metrics);
                    ck
                })
            })
            .collect();
        let mut model = self.model(backend, &memo);
        let estimates = subset::subset_runs(
            self.study.inputs.len(),
            1.0,
            opts,
            &mut model,
            &mut |done| {
                let metrics: Vec<Vec<Vec<f64>>> = done
                    .iter()
                    .map(|d| memo.lookup(&d.checkpoint.samples, width))
                    .collect();
                on_levels(done, &metrics)
            },
            resume,
        )?;
        Ok(estimates
            .into_iter()
            .map(|e| {
                let m = memo.lookup(&e.samples, width);
                (e, m)
            })
            .collect())
    }

    /// The input values (input columns) at `z`.
    pub fn values(&self, z: &[f64]) -> Vec<f64> {
        self.study.values_from_unit(&self.study.unit_from_normal(z))
    }

    /// `reliability.json`'s object.
    pub fn summary(&self, e: &Estimate, backend: &str, wall_s: f64) -> Value {
        let inputs: Vec<String> = self.study.inputs.iter().map(|i| i.key.clone()).collect();
        let columns = self.study.input_columns();
        let importance: serde_json::Map<String, Value> = inputs
            .iter()
            .zip(&e.importance)
            .map(|(k, a)| (k.clone(), json!(a)))
            .collect();
        let design = e.design_point.as_ref().map(|z| {
            let values: serde_json::Map<String, Value> = columns
                .iter()
                .zip(self.values(z))
                .map(|(k, v)| (k.clone(), json!(v)))
                .collect();
            let r = z.iter().map(|x| x * x).sum::<f64>().sqrt();
            json!({"z": z, "distance": r, "values": values})
        });
        // Crude Monte-Carlo needs (1 - p) / (p cov^2) start-ups for the same CoV.
        let mc_equivalent = if e.p_f > 0.0 && e.cov.is_finite() && e.cov > 0.0 {
            Some((1.0 - e.p_f) / (e.p_f * e.cov * e.cov))
        } else {
            None
        };
        json!({
            "scenario": self.study.scenario.name,
            "method": match self.method {
                Method::Subset => "subset",
                Method::MonteCarlo => "mc",
                Method::ImportanceSampling => "is",
            },
            "limits": self.limits.iter().map(|l| json!({
                "column": l.column.name, "unit": l.column.unit(), "value": l.value,
            })).collect::<Vec<_>>(),
            "event": "any of the limits exceeded (response = max over limits of metric / limit > 1)",
            "options": self.options,
            "inputs": inputs,
            "p_f": e.p_f,
            "cov": e.cov,
            "ci95": [e.ci95.0, e.ci95.1],
            "reached_failure_threshold": e.reached,
            "startups": e.evaluations,
            "mc_startups_for_same_cov": mc_equivalent,
            "levels": e.levels,
            "importance_factors": importance,
            "most_likely_failure_point": design,
            "backend": backend,
            "wall_s": wall_s,
        })
    }

    /// Writes `samples.parquet`: the last level's samples.
    pub fn write_samples(&self, path: &Path, e: &Estimate, metrics: &[Vec<f64>]) -> Result<()> {
        let n = e.samples.len();
        let mut t = Columns::new(n);
        t.push("sample", (0..n as u64).collect::<Vec<u64>>());
        for (k, i) in self.study.inputs.iter().enumerate() {
            t.push(
                format!("z_{}", i.key),
                e.samples.iter().map(|z| z[k]).collect::<Vec<f64>>(),
            );
        }
        let values: Vec<Vec<f64>> = e.samples.iter().map(|z| self.values(z)).collect();
        for (k, c) in self.study.input_columns().iter().enumerate() {
            t.push(c, values.iter().map(|v| v[k]).collect::<Vec<f64>>());
        }
        for (k, l) in self.limits.iter().enumerate() {
            t.push(
                &l.column.name,
                metrics
                    .iter()
                    .map(|m| m.get(k).copied().filter(|v| v.is_finite()))
                    .collect::<Vec<Option<f64>>>(),
            );
        }
        t.push(
            "response",
            e.responses
                .iter()
                .map(|v| v.is_finite().then_some(*v))
                .collect::<Vec<Option<f64>>>(),
        );
        t.push(
            "fails",
            e.responses
                .iter()
                .map(|v| v.is_nan() || *v > 1.0)
                .collect::<Vec<bool>>(),
        );
        t.write(path)
    }
}

/// Runs `a` on `backend` into folder `out` (module docs), printing a line per level through
/// `say`. `runs` independent subset runs (seeds: the given one, then `mix(seed, r)` for run
/// `r`) go in lockstep, one backend batch per chain step of all of them
/// ([`Analysis::run_subsets`]), and their mean is the estimate. With `target_cov`, rounds of
/// runs until the combined coefficient of variation is at most it (at most [`MAX_RUNS`]): the
/// first round holds `runs` runs, and each later one as many more as the CoV so far says are
/// needed (it falls as `1 / sqrt(R)`), so a round's runs share its batches. The runs and their
/// seeds are those of one run after the other; a round may end one or two runs past where
/// runs one at a time would have stopped. Returns the summary written to `reliability.json`.
pub fn run_to_folder(
    a: &Analysis,
    backend: &dyn Backend,
    out: &Path,
    (resume, target_cov, runs): (bool, Option<f64>, usize),
    say: &mut dyn FnMut(String),
) -> Result<Value> {
    check_run(a.method, target_cov, resume, runs)?;
    std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    let ck_path = out.join(CHECKPOINT);
    let t0 = std::time::Instant::now();
    let labels: Vec<String> = a.limits.iter().map(|l| l.label()).collect();
    let mut resume_from = if resume {
        let saved = read_checkpoints(a, &ck_path, &labels, runs)?;
        say(format!(
            "resuming after level {}",
            saved
                .iter()
                .map(|(ck, _)| ck.levels.len() - 1)
                .max()
                .unwrap_or(0)
        ));
        saved.into_iter().map(Some).collect()
    } else {
        vec![]
    };
    let seed_of = |r: usize| {
        if r == 0 {
            a.options.seed
        } else {
            crate::study::sampler::mix(a.options.seed, r as u64)
        }
    };
    let mut done_runs: Vec<(Estimate, Vec<Vec<f64>>)> = Vec::new();
    let mut round = runs;
    let many = runs > 1 || target_cov.is_some();
    loop {
        let first = done_runs.len();
        let res = if a.method == Method::Subset {
            let opts: Vec<Options> = (first..first + round)
                .map(|r| Options {
                    seed: seed_of(r),
                    ..a.options
                })
                .collect();
            // Every run's latest checkpoint, the resumed ones to begin with: a resumed run
            // that had already finished ends no level and keeps its saved one.
            let mut latest: Vec<Option<Saved>> = if resume_from.is_empty() {
                vec![None; opts.len()]
            } else {
                resume_from.clone()
            };
            a.run_subsets(
                backend,
                &opts,
                &mut |done, metrics| {
                    for (d, m) in done.iter().zip(metrics) {
                        say(level_line(&d.level, many.then_some(first + d.run + 1)));
                        latest[d.run] = Some((d.checkpoint.clone(), m.clone()));
                    }
                    write_checkpoints(a, &ck_path, &labels, &latest)
                },
                std::mem::take(&mut resume_from),
            )?
        } else {
            let labels = &labels;
            vec![a.run(
                backend,
                &mut |lv, ck, metrics| {
                    say(level_line(lv, None));
                    write_checkpoints(a, &ck_path, labels, &[Some((ck.clone(), metrics.to_vec()))])
                },
                resume_from.pop().flatten(),
            )?]
        };
        done_runs.extend(res);
        let Some(target) = target_cov else { break };
        let (p, cov) = combine(&done_runs);
        let r = done_runs.len();
        say(format!("runs 1 to {r}: combined P = {p:.3e}, CoV {cov:.3}"));
        if cov <= target || r >= MAX_RUNS {
            break;
        }
        // The combined CoV falls as 1 / sqrt(R): the runs still needed, one at least.
        let needed = if cov.is_finite() {
            (r as f64 * (cov / target).powi(2)).ceil() as usize
        } else {
            2 * r
        };
        round = needed.saturating_sub(r).clamp(1, MAX_RUNS - r);
    }
    let wall = t0.elapsed().as_secs_f64();
    // One run: its estimate. Several: the mean, its CoV from the runs' own, and the pooled
    // last-level samples for the importance factors and the failure point.
    let mut est = done_runs[0].0.clone();
    let mut metrics = done_runs[0].1.clone();
    if done_runs.len() > 1 {
        let (p, cov) = combine(&done_runs);
        est.p_f = p;
        est.cov = cov;
        est.ci95 = super::subset::lognormal_interval(p, cov);
        est.reached = done_runs.iter().all(|r| r.0.reached);
        est.evaluations = done_runs.iter().map(|r| r.0.evaluations).sum();
        est.samples = done_runs.iter().flat_map(|r| r.0.samples.clone()).collect();
        est.responses = done_runs
            .iter()
            .flat_map(|r| r.0.responses.clone())
            .collect();
        metrics = done_runs.iter().flat_map(|r| r.1.clone()).collect();
        let (imp, dp) = super::subset::importance(&est.samples, &est.responses, 1.0);
        est.importance = imp;
        est.design_point = dp;
    }
    let mut summary = a.summary(&est, &backend.describe(), wall);
    if done_runs.len() > 1 {
        summary["runs"] = json!(done_runs
            .iter()
            .map(|r| json!({"p_f": r.0.p_f, "cov": r.0.cov, "startups": r.0.evaluations}))
            .collect::<Vec<_>>());
    }
    a.write_samples(&out.join(SAMPLES), &est, &metrics)?;
    crate::io::write_atomic(
        &out.join(RELIABILITY),
        (serde_json::to_string_pretty(&summary).expect("json") + "\n").as_bytes(),
    )?;
    Ok(summary)
}

/// The line `say` hears for a finished level (of run `run`, counted from 1, where several go).
fn level_line(lv: &subset::Level, run: Option<usize>) -> String {
    format!(
        "{}level {}: threshold {:.4} (response = metric / limit), P = {:.3e}, CoV {:.3}, {} start-ups{}",
        run.map(|r| format!("run {r}, ")).unwrap_or_default(),
        lv.level,
        lv.threshold,
        lv.p_cumulative,
        lv.cov,
        lv.evaluations,
        lv.acceptance
            .map(|x| format!(", acceptance {x:.2}"))
            .unwrap_or_default()
    )
}

/// `checkpoint.json`: the scenario's hash, the limits, and the runs' latest checkpoints with
/// the limit metrics of their samples; one run's as `checkpoint` and `metrics`, several as
/// `checkpoints` and `metrics` (a list per run).
fn write_checkpoints(
    a: &Analysis,
    path: &Path,
    labels: &[String],
    latest: &[Option<Saved>],
) -> Result<()> {
    let opt = |m: &[Vec<f64>]| -> Vec<Vec<Option<f64>>> {
        m.iter()
            .map(|m| m.iter().map(|x| x.is_finite().then_some(*x)).collect())
            .collect()
    };
    let saved: Vec<&Saved> = latest.iter().flatten().collect();
    let mut v = json!({
        "scenario_sha256": a.study.scenario_sha256,
        "limits": labels,
    });
    if let [(ck, m)] = saved.as_slice() {
        v["checkpoint"] = json!(ck);
        v["metrics"] = json!(opt(m));
    } else {
        v["checkpoints"] = json!(saved.iter().map(|(ck, _)| ck).collect::<Vec<_>>());
        v["metrics"] = json!(saved.iter().map(|(_, m)| opt(m)).collect::<Vec<_>>());
    }
    crate::io::write_atomic(path, v.to_string().as_bytes())
}

/// The runs saved in `checkpoint.json` ([`write_checkpoints`]), checked against the scenario,
/// the limits and the number of runs asked for.
fn read_checkpoints(
    a: &Analysis,
    path: &Path,
    labels: &[String],
    runs: usize,
) -> Result<Vec<Saved>> {
    let text = std::fs::read_to_string(path).map_err(|e| io_err(path, e))?;
    let bad = |e: serde_json::Error| invalid(CHECKPOINT, e, "a checkpoint of torsim reliability");
    let v: Value = serde_json::from_str(&text).map_err(bad)?;
    if v["scenario_sha256"] != json!(a.study.scenario_sha256) || v["limits"] != json!(labels) {
        return Err(invalid(
            "--resume",
            path.display().to_string(),
            "a checkpoint of the same scenario and limits",
        ));
    }
    let metrics = |m: &Value| -> Result<Vec<Vec<f64>>> {
        Ok(serde_json::from_value::<Vec<Vec<Option<f64>>>>(m.clone())
            .map_err(bad)?
            .into_iter()
            .map(|m| m.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
            .collect())
    };
    let saved: Vec<Saved> = if v.get("checkpoints").is_some() {
        let cks: Vec<Checkpoint> = serde_json::from_value(v["checkpoints"].clone()).map_err(bad)?;
        let ms = v["metrics"].as_array().cloned().unwrap_or_default();
        if ms.len() != cks.len() {
            return Err(invalid(
                CHECKPOINT,
                format!("{} checkpoints, {} metric lists", cks.len(), ms.len()),
                "one metric list per checkpoint",
            ));
        }
        cks.into_iter()
            .zip(&ms)
            .map(|(ck, m)| Ok((ck, metrics(m)?)))
            .collect::<Result<_>>()?
    } else {
        let ck: Checkpoint = serde_json::from_value(v["checkpoint"].clone()).map_err(bad)?;
        vec![(ck, metrics(&v["metrics"])?)]
    };
    if saved.len() != runs {
        return Err(invalid(
            "--runs",
            runs,
            &format!(
                "{}, the runs of the checkpoint in {}",
                saved.len(),
                path.display()
            ),
        ));
    }
    Ok(saved)
}

/// Most independent subset runs (`--runs`, `--target-cov`).
pub const MAX_RUNS: usize = 50;

/// The mean of independent runs' estimates and its coefficient of variation (from each run's
/// own: `sqrt(sum (cov_r p_r)^2) / (R mean)`).
fn combine(runs: &[(Estimate, Vec<Vec<f64>>)]) -> (f64, f64) {
    let r = runs.len() as f64;
    let p = runs.iter().map(|x| x.0.p_f).sum::<f64>() / r;
    let var = runs
        .iter()
        .map(|x| (x.0.cov * x.0.p_f).powi(2))
        .sum::<f64>()
        / (r * r);
    (
        p,
        if p > 0.0 {
            var.sqrt() / p
        } else {
            f64::INFINITY
        },
    )
}

fn io_err(path: &Path, cause: std::io::Error) -> Error {
    Error::Io {
        path: path.display().to_string(),
        cause,
    }
}
