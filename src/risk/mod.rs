//! Risk answers built on the studies: global sensitivity ([`sensitivity`]), the absorber
//! mistuning map ([`mistuning`]), fleet risk ([`fleet`]), rare-event probabilities
//! ([`reliability`], by the subset simulation of [`subset`]). Each reads and writes Parquet through
//! [`crate::study::table`] and runs its start-ups through [`crate::study::run_units`] /
//! [`crate::study::run_many`] on any backend.

pub mod fleet;
pub mod mistuning;
pub mod optimise;
pub mod reliability;
pub mod sensitivity;
pub mod subset;
pub mod tune;

use crate::backend::Backend;
use crate::error::{invalid, Result};
use crate::scenario::{CorrelateSpec, Scenario, StudySpec, VarySpec};
use crate::study::folder::{SAMPLES, SENSITIVITY, SENSITIVITY_JSON};
use crate::study::table::{Columns, Table};
use crate::study::{run_units, Row, Study, UnitPoint};
use sensitivity::Est;
use serde_json::json;
use std::path::Path;

/// Metrics the sensitivity analysis reports (those that are present).
pub const SENS_METRICS: [&str; 7] = [
    "max_coupling_torque_pct",
    "max_pp_deflection_deg",
    "max_elastic_torque_pct",
    "max_absorber_deflection_deg_motor",
    "max_absorber_deflection_deg_compressor",
    "fatigue_damage",
    "t_pullin_s",
];

/// Rows (status ok) that did not reach pull-in by `t_end`, and the rows with status ok.
pub fn no_pullin(rows: &[Row]) -> (u64, u64) {
    let ok: Vec<&Row> = rows.iter().filter(|r| r.status == "ok").collect();
    (
        ok.iter()
            .filter(|r| {
                r.outcome
                    .as_ref()
                    .is_some_and(|o| !o.metrics.reached_pullin)
            })
            .count() as u64,
        ok.len() as u64,
    )
}

/// A metric of a row as `f64`: NaN when the sample failed or the metric is absent.
pub fn metric_f64(r: &Row, key: &str) -> f64 {
    match &r.outcome {
        Some(o) if r.status == "ok" => crate::metrics::catalog::main_value(&o.metrics, key).f64(),
        _ => f64::NAN,
    }
}

fn vary(key: &str, dist: &str) -> VarySpec {
    VarySpec {
        key: key.into(),
        dist: dist.into(),
        ..Default::default()
    }
}

/// The tolerances a study-less scenario is analysed under (the machine tolerances of the
/// `paper-fig15-study` preset, without its absorber detuning): inertias truncated normal, sd
/// 1.5 %, +-3 %; rubber hardness uniform +-15 %; dynamic magnifier uniform +-20 %, rank
/// correlation -0.5 with the hardness; supply torque scale uniform 0.8-1.0 of its nominal on
/// both torque curves.
pub fn default_tolerances() -> StudySpec {
    let mut v = Vec::new();
    for k in ["train.motor_inertia_kgm2", "train.compressor_inertia_kgm2"] {
        v.push(VarySpec {
            rel_sd: Some(0.015),
            rel_lo: Some(0.97),
            rel_hi: Some(1.03),
            ..vary(k, "truncnormal")
        });
    }
    v.push(VarySpec {
        rel_lo: Some(0.85),
        rel_hi: Some(1.15),
        ..vary("coupling.rubber_stiffness_scale", "uniform")
    });
    v.push(VarySpec {
        rel_lo: Some(0.8),
        rel_hi: Some(1.2),
        ..vary("coupling.dynamic_magnifier", "uniform")
    });
    v.push(VarySpec {
        also: vec!["motor.oscillating_torque_scale".into()],
        rel_lo: Some(0.8),
        rel_hi: Some(1.0),
        ..vary("motor.average_torque_scale", "uniform")
    });
    StudySpec {
        samples: None,
        seed: Some(1),
        sampler: Some("sobol".into()),
        vary: v,
        correlate: vec![CorrelateSpec {
            keys: [
                "coupling.rubber_stiffness_scale".into(),
                "coupling.dynamic_magnifier".into(),
            ],
            rank: -0.5,
        }],
    }
}

/// Shortest `simulation.t_end_s` under the default tolerances [s]: a start at 80 % supply
/// torque takes over 16 s (the paper's `t_end`) to pull in, and a run cut off before it
/// crosses the resonance would miss the very peak the analysis is about.
pub const DEFAULT_TOLERANCES_T_END_S: f64 = 40.0;

/// The study of `scenario` for an analysis: its own `[study]`, or [`default_tolerances`] when
/// it has none (then `t_end_s` is raised to [`DEFAULT_TOLERANCES_T_END_S`]); entries whose key
/// starts with one of `exclude` are dropped (a mistuning map sets the absorber scales itself),
/// with the correlations that name them.
pub fn study_for(scenario: &Scenario, samples: Option<u64>, exclude: &[&str]) -> Result<Study> {
    let mut s = scenario.clone();
    if s.study.is_none() {
        s.simulation.t_end_s = s.simulation.t_end_s.max(DEFAULT_TOLERANCES_T_END_S);
    }
    let mut spec = s.study.clone().unwrap_or_else(default_tolerances);
    let dropped = |k: &str| exclude.iter().any(|e| k.starts_with(e));
    spec.vary
        .retain(|v| !dropped(&v.key) && !v.also.iter().any(|a| dropped(a)));
    spec.correlate
        .retain(|c| !c.keys.iter().any(|k| dropped(k)));
    if spec.vary.is_empty() {
        return Err(invalid(
            "study.vary",
            "no entries left",
            "at least one tolerance besides the swept keys",
        ));
    }
    s.study = Some(spec);
    Study::new(&s, samples)
}

/// One row of `sensitivity.parquet`.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct SensRow {
    /// `saltelli`, `morris` or `given-data`.
    pub method: String,
    /// Input column.
    pub input: String,
    /// Metric.
    pub metric: String,
    /// Base rows / trajectories / samples used.
    pub n: u64,
    /// First-order index.
    pub s1: Option<Est>,
    /// Total index.
    pub st: Option<Est>,
    /// Morris mu*.
    pub mu_star: Option<Est>,
    /// Morris sigma.
    pub sigma: Option<f64>,
    /// Standardised regression coefficient.
    pub src: Option<Est>,
    /// Partial rank correlation coefficient.
    pub prcc: Option<Est>,
    /// `R^2` of the linear fit behind SRC.
    pub r2: Option<f64>,
}

/// Writes `rows` as `path` (schema in the README).
pub fn write_sensitivity(path: &Path, rows: &[SensRow]) -> Result<()> {
    let s = |f: fn(&SensRow) -> &str| rows.iter().map(f).collect::<Vec<&str>>();
    let mut t = Columns::new(rows.len());
    t.push("method", s(|r| &r.method))
        .push("input", s(|r| &r.input))
        .push("metric", s(|r| &r.metric))
        .push("n", rows.iter().map(|r| r.n).collect::<Vec<u64>>());
    type Field = fn(&SensRow) -> Option<Est>;
    let ests: [(&str, Field); 4] = [
        ("s1", |r| r.s1),
        ("st", |r| r.st),
        ("mu_star", |r| r.mu_star),
        ("src", |r| r.src),
    ];
    for (name, f) in ests {
        t.push(
            name,
            rows.iter()
                .map(|r| f(r).map(|e| e.value))
                .collect::<Vec<_>>(),
        );
        t.push(
            format!("{name}_lo"),
            rows.iter().map(|r| f(r).map(|e| e.lo)).collect::<Vec<_>>(),
        );
        t.push(
            format!("{name}_hi"),
            rows.iter().map(|r| f(r).map(|e| e.hi)).collect::<Vec<_>>(),
        );
    }
    t.push("sigma", rows.iter().map(|r| r.sigma).collect::<Vec<_>>());
    t.push(
        "prcc",
        rows.iter()
            .map(|r| r.prcc.map(|e| e.value))
            .collect::<Vec<_>>(),
    );
    t.push(
        "prcc_lo",
        rows.iter()
            .map(|r| r.prcc.map(|e| e.lo))
            .collect::<Vec<_>>(),
    );
    t.push(
        "prcc_hi",
        rows.iter()
            .map(|r| r.prcc.map(|e| e.hi))
            .collect::<Vec<_>>(),
    );
    t.push("r2", rows.iter().map(|r| r.r2).collect::<Vec<_>>());
    t.write(path)
}

/// A sensitivity answer: the rows of `sensitivity.parquet` and the content of
/// `sensitivity.json` (method, provenance, a note on how to read it).
#[derive(Clone, Debug)]
pub struct Sensitivity {
    /// The rows.
    pub rows: Vec<SensRow>,
    /// `sensitivity.json`.
    pub meta: serde_json::Value,
}

/// Given-data SRC and PRCC of the study folder `from` ([`sensitivity_from`], seed 1).
pub fn given_data_sensitivity(from: &Path) -> Result<Sensitivity> {
    Ok(Sensitivity {
        rows: sensitivity_from(from, 1)?,
        meta: json!({"method": "given-data", "from": from.display().to_string(), "note": "Given-data SRC and PRCC on the study's own samples (status ok); SRC is meaningful where the linear fit's R^2 is near 1, PRCC for monotone effects."}),
    })
}

/// The design of `torsim sensitivity`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SensMethod {
    /// Saltelli design: S1 (Saltelli 2010) and ST (Jansen), N (k + 2) runs.
    Saltelli,
    /// Morris elementary effects, N (k + 1) runs.
    Morris,
}

impl crate::error::Named for SensMethod {
    const FIELD: &'static str = "method";
    const VALUES: &'static [(Self, &'static str, &'static str)] = &[
        (
            SensMethod::Saltelli,
            "saltelli",
            "Saltelli design, S1 (Saltelli 2010) and ST (Jansen)",
        ),
        (SensMethod::Morris, "morris", "Morris elementary effects"),
    ];
}

/// A Saltelli or Morris design on a scenario's tolerances ([`study_for`]).
pub struct SensDesign<'a> {
    scenario: &'a Scenario,
    /// The study whose inputs are varied.
    pub study: Study,
    samples: usize,
    morris: bool,
}

impl<'a> SensDesign<'a> {
    /// The design of `samples` base rows (Saltelli) or trajectories (`morris`) on `scenario`.
    pub fn new(scenario: &'a Scenario, samples: usize, morris: bool) -> Result<Self> {
        Ok(Self {
            scenario,
            study: study_for(scenario, Some(samples as u64), &[])?,
            samples,
            morris,
        })
    }

    /// Start-ups the design runs: `N (k + 1)` (Morris) or `N (k + 2)` (Saltelli).
    pub fn runs(&self) -> usize {
        let k = self.study.inputs.len();
        if self.morris {
            self.samples * (k + 1)
        } else {
            self.samples * (k + 2)
        }
    }

    /// Whether the scenario's tolerances (or the default ones) hold rank correlations, which
    /// the design does not apply (it samples the inputs independently).
    pub fn drops_correlations(&self) -> bool {
        self.scenario
            .study
            .as_ref()
            .map_or(!default_tolerances().correlate.is_empty(), |st| {
                !st.correlate.is_empty()
            })
    }

    /// Runs the design on `backend`.
    pub fn run(
        &self,
        backend: &dyn Backend,
        progress: &mut dyn FnMut(usize),
    ) -> Result<Sensitivity> {
        let t0 = std::time::Instant::now();
        let (samples, morris, runs) = (self.samples, self.morris, self.runs());
        let rows = run_sensitivity(&self.study, samples, morris, backend, progress)?;
        let wall = t0.elapsed().as_secs_f64();
        let mut note = format!(
            "{} design, {} base rows, {} runs on {}; inputs sampled independently from their marginals.",
            if morris { "Morris" } else { "Saltelli" },
            samples,
            runs,
            backend.describe()
        );
        if self.drops_correlations() {
            note.push_str(" The scenario's rank correlations are not applied: variance-based indices assume independent inputs.");
        }
        if self.scenario.study.is_none() {
            note.push_str(" The scenario has no [study]: the default tolerances were used.");
        }
        Ok(Sensitivity {
            rows,
            meta: json!({"method": if morris { "morris" } else { "saltelli" }, "scenario": self.scenario.name, "samples": samples, "runs": runs, "backend": backend.describe(), "wall_s": wall, "note": note, "inputs": self.study.inputs}),
        })
    }
}

/// Writes `DIR/sensitivity.parquet` and `DIR/sensitivity.json`; refuses an answer without
/// rows (no metric had finite values).
pub fn write_sensitivity_files(dir: &Path, s: &Sensitivity) -> Result<()> {
    if s.rows.is_empty() {
        return Err(invalid(
            "sensitivity",
            "no metric",
            "at least one metric with finite values",
        ));
    }
    write_sensitivity(&dir.join(SENSITIVITY), &s.rows)?;
    crate::io::write_atomic(
        &dir.join(SENSITIVITY_JSON),
        (serde_json::to_string_pretty(&s.meta).expect("json") + "\n").as_bytes(),
    )
}

/// Runs the Saltelli (`morris = false`) or Morris design of `study` with `n` base rows /
/// trajectories on `backend`; returns the rows of `sensitivity.parquet`.
pub fn run_sensitivity(
    study: &Study,
    n: usize,
    morris: bool,
    backend: &dyn Backend,
    progress: &mut dyn FnMut(usize),
) -> Result<Vec<SensRow>> {
    let k = study.inputs.len();
    if k > 128 {
        return Err(invalid(
            "study.vary",
            k,
            "at most 128 entries for a Saltelli design",
        ));
    }
    let (points, moves) = if morris {
        let (p, m) = sensitivity::morris_design(study.seed, n, k);
        (p, Some(m))
    } else {
        (sensitivity::saltelli_design(study.seed, n, k), None)
    };
    let units: Vec<UnitPoint> = points
        .into_iter()
        .enumerate()
        .map(|(i, u)| (i as u64, u))
        .collect();
    let rows = run_units(study, &units, backend, progress)?;
    let mut out = Vec::new();
    for m in SENS_METRICS {
        let f: Vec<f64> = rows.iter().map(|r| metric_f64(r, m)).collect();
        if f.iter().all(|v| v.is_nan()) {
            continue;
        }
        match &moves {
            Some(mv) => {
                let (mu, sigma, used) = sensitivity::morris_effects(&f, mv, k, study.seed);
                for (i, inp) in study.inputs.iter().enumerate() {
                    out.push(SensRow {
                        method: "morris".into(),
                        input: inp.key.clone(),
                        metric: m.into(),
                        n: used as u64,
                        mu_star: Some(mu[i]),
                        sigma: Some(sigma[i]),
                        ..Default::default()
                    });
                }
            }
            None => {
                let (s1, st, used) = sensitivity::saltelli_indices(&f, k, study.seed);
                for (i, inp) in study.inputs.iter().enumerate() {
                    out.push(SensRow {
                        method: "saltelli".into(),
                        input: inp.key.clone(),
                        metric: m.into(),
                        n: used as u64,
                        s1: Some(s1[i]),
                        st: Some(st[i]),
                        ..Default::default()
                    });
                }
            }
        }
    }
    Ok(out)
}

/// Given-data SRC and PRCC from an existing `samples.parquet` (its `ok` rows): inputs are the
/// columns named in `manifest.json`'s `inputs`, or every column with a `.` in its name.
pub fn sensitivity_from(dir: &Path, seed: u64) -> Result<Vec<SensRow>> {
    crate::study::check_study_folder(dir, &[SAMPLES])?;
    let path = dir.join(SAMPLES);
    let df = Table::read(&path, None)?;
    let ok = df.is("status", "ok")?;
    let inputs: Vec<String> = df
        .column_names()
        .into_iter()
        .filter(|s| s.contains('.'))
        .collect();
    // Inputs that move together (`also` keys) are collinear: keep the first of identical ratios.
    let mut cols: Vec<(String, Vec<f64>)> = Vec::new();
    for name in &inputs {
        let v: Vec<f64> = df
            .f64(name)?
            .into_iter()
            .map(|x| x.unwrap_or(f64::NAN))
            .collect();
        let dup = cols.iter().any(|(_, c)| {
            let r0 = v[0] / c[0];
            v.iter()
                .zip(c)
                .all(|(a, b)| ((a / b) - r0).abs() <= 1e-12 * r0.abs())
        });
        if !dup && v.iter().any(|x| *x != v[0]) {
            cols.push((name.clone(), v));
        }
    }
    if cols.is_empty() {
        return Err(invalid(
            "--from",
            dir.display(),
            "a study folder whose samples.parquet has varied input columns",
        ));
    }
    let mut out = Vec::new();
    for m in SENS_METRICS {
        let Ok(y) = df.f64(m) else { continue };
        let rows: Vec<usize> = (0..df.height())
            .filter(|&i| {
                ok[i]
                    && y[i].is_some_and(f64::is_finite)
                    && cols.iter().all(|(_, c)| c[i].is_finite())
            })
            .collect();
        if rows.len() < cols.len() + 3 {
            continue;
        }
        let x: Vec<Vec<f64>> = cols
            .iter()
            .map(|(_, c)| rows.iter().map(|&i| c[i]).collect())
            .collect();
        let yv: Vec<f64> = rows.iter().map(|&i| y[i].unwrap()).collect();
        if yv.iter().all(|v| *v == yv[0]) {
            continue;
        }
        let (src, prcc, r2) = sensitivity::given_data(&x, &yv, seed);
        for (i, (name, _)) in cols.iter().enumerate() {
            out.push(SensRow {
                method: "given-data".into(),
                input: name.clone(),
                metric: m.into(),
                n: rows.len() as u64,
                src: Some(src[i]),
                prcc: Some(prcc[i]),
                r2: Some(r2),
                ..Default::default()
            });
        }
    }
    Ok(out)
}
