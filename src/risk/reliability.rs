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
/// with subset simulation only; `resume` continues one subset run, so not with a target CoV
/// (whose runs are resumed one at a time by their seeds).
pub fn check_run(method: Method, target_cov: Option<f64>, resume: bool) -> Result<()> {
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
                "one subset run (resume the runs of a target CoV one at a time with their seeds)",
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

    /// Runs the analysis on `backend`; `on_level` sees each level with the checkpoint to
    /// resume from and the limit metrics of the checkpoint's samples, `resume` continues a
    /// saved subset run (with the metrics saved beside it). Returns the estimate and the limit
    /// metrics of its samples.
    pub fn run(
        &self,
        backend: &dyn Backend,
        on_level: &mut OnLevel,
        resume: Option<(Checkpoint, Vec<Vec<f64>>)>,
    ) -> Result<(Estimate, Vec<Vec<f64>>)> {
        let dims = self.study.inputs.len();
        // The limit metrics of every point evaluated, keyed by the point's bits: the samples
        // a level keeps are copies of evaluated points.
        let cache: RefCell<HashMap<Vec<u64>, Vec<f64>>> = RefCell::new(HashMap::new());
        let bits = |z: &[f64]| z.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
        let lookup = |zs: &[Vec<f64>]| -> Vec<Vec<f64>> {
            let c = cache.borrow();
            zs.iter()
                .map(|z| {
                    c.get(&bits(z))
                        .cloned()
                        .unwrap_or_else(|| vec![f64::NAN; self.limits.len()])
                })
                .collect()
        };
        let resume = resume.map(|(ck, metrics)| {
            let mut c = cache.borrow_mut();
            for (z, m) in ck.samples.iter().zip(metrics) {
                c.insert(bits(z), m);
            }
            ck
        });
        let mut model = |z: &[Vec<f64>]| -> Result<Vec<f64>> {
            let (response, metrics) = self.evaluate(z, backend, &mut |_| {})?;
            let mut c = cache.borrow_mut();
            for (z, m) in z.iter().zip(metrics) {
                c.insert(bits(z), m);
            }
            Ok(response)
        };
        let est = match self.method {
            Method::MonteCarlo => subset::monte_carlo(
                dims,
                1.0,
                self.options.level_samples,
                self.options.seed,
                &mut model,
            )?,
            Method::Subset | Method::ImportanceSampling => {
                let ss = subset::subset(
                    dims,
                    1.0,
                    &self.options,
                    &mut model,
                    &mut |lv, ck| on_level(lv, ck, &lookup(&ck.samples)),
                    resume,
                )?;
                if self.method == Method::Subset {
                    ss
                } else {
                    let Some(center) = ss.design_point.clone() else {
                        return Err(Error::Numerical(format!(
                        "importance sampling: subset simulation found no failing start-up in {} levels (P < {:.3e}); nothing to centre on",
                        ss.levels.len(),
                        ss.ci95.1
                    )));
                    };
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
                    is
                }
            }
        };
        let metrics = lookup(&est.samples);
        Ok((est, metrics))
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
/// `say`; with `target_cov`, independent subset runs (seeds `mix(seed, r)` after the first)
/// until their combined coefficient of variation is at most it (at most [`MAX_RUNS`]).
/// Returns the summary written to `reliability.json`.
pub fn run_to_folder(
    a: &Analysis,
    backend: &dyn Backend,
    out: &Path,
    resume: bool,
    target_cov: Option<f64>,
    say: &mut dyn FnMut(String),
) -> Result<Value> {
    std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    let ck_path = out.join(CHECKPOINT);
    let t0 = std::time::Instant::now();
    let mut runs: Vec<(Estimate, Vec<Vec<f64>>)> = Vec::new();
    let mut resume_from = if resume {
        let text = std::fs::read_to_string(&ck_path).map_err(|e| io_err(&ck_path, e))?;
        let bad =
            |e: serde_json::Error| invalid(CHECKPOINT, e, "a checkpoint of torsim reliability");
        let v: Value = serde_json::from_str(&text).map_err(bad)?;
        let ck: Checkpoint = serde_json::from_value(v["checkpoint"].clone()).map_err(bad)?;
        let metrics: Vec<Vec<f64>> =
            serde_json::from_value::<Vec<Vec<Option<f64>>>>(v["metrics"].clone())
                .map_err(bad)?
                .into_iter()
                .map(|m| m.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
                .collect();
        if v["scenario_sha256"] != json!(a.study.scenario_sha256)
            || v["limits"] != json!(a.limits.iter().map(|l| l.label()).collect::<Vec<_>>())
        {
            return Err(invalid(
                "--resume",
                ck_path.display().to_string(),
                "a checkpoint of the same scenario and limits",
            ));
        }
        say(format!("resuming after level {}", ck.levels.len() - 1));
        Some((ck, metrics))
    } else {
        None
    };
    loop {
        let r = runs.len();
        let mut opts = a.options;
        if r > 0 {
            opts.seed = crate::study::sampler::mix(a.options.seed, r as u64);
        }
        let run_a = Analysis {
            study: a.study.clone(),
            limits: a.limits.clone(),
            method: a.method,
            options: opts,
        };
        let labels: Vec<String> = a.limits.iter().map(|l| l.label()).collect();
        let res = run_a.run(
            backend,
            &mut |lv, ck, metrics| {
                say(format!(
                    "level {}: threshold {:.4} (response = metric / limit), P = {:.3e}, CoV {:.3}, {} start-ups{}",
                    lv.level,
                    lv.threshold,
                    lv.p_cumulative,
                    lv.cov,
                    lv.evaluations,
                    lv.acceptance.map(|x| format!(", acceptance {x:.2}")).unwrap_or_default()
                ));
                let metrics: Vec<Vec<Option<f64>>> = metrics
                    .iter()
                    .map(|m| m.iter().map(|x| x.is_finite().then_some(*x)).collect())
                    .collect();
                let v = json!({
                    "scenario_sha256": a.study.scenario_sha256,
                    "limits": labels,
                    "checkpoint": ck,
                    "metrics": metrics,
                });
                crate::io::write_atomic(&ck_path, v.to_string().as_bytes())
            },
            resume_from.take(),
        )?;
        runs.push(res);
        let Some(target) = target_cov else { break };
        let (p, cov) = combine(&runs);
        say(format!(
            "run {}: combined P = {p:.3e}, CoV {cov:.3}",
            runs.len()
        ));
        if cov <= target || runs.len() >= MAX_RUNS || a.method != Method::Subset {
            break;
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    // One run: its estimate. Several: the mean, its CoV from the runs' own, and the pooled
    // last-level samples for the importance factors and the failure point.
    let mut est = runs[0].0.clone();
    let mut metrics = runs[0].1.clone();
    if runs.len() > 1 {
        let (p, cov) = combine(&runs);
        est.p_f = p;
        est.cov = cov;
        est.ci95 = super::subset::lognormal_interval(p, cov);
        est.reached = runs.iter().all(|r| r.0.reached);
        est.evaluations = runs.iter().map(|r| r.0.evaluations).sum();
        est.samples = runs.iter().flat_map(|r| r.0.samples.clone()).collect();
        est.responses = runs.iter().flat_map(|r| r.0.responses.clone()).collect();
        metrics = runs.iter().flat_map(|r| r.1.clone()).collect();
        let (imp, dp) = super::subset::importance(&est.samples, &est.responses, 1.0);
        est.importance = imp;
        est.design_point = dp;
    }
    let mut summary = a.summary(&est, &backend.describe(), wall);
    if runs.len() > 1 {
        summary["runs"] = json!(runs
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

/// Most independent subset runs of `--target-cov`.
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
