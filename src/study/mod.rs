//! Monte-Carlo studies: a scenario's `[study]` section turned into a reproducible set of
//! sampled start-ups, integrated on any [`Backend`], and summarised to Parquet.
//!
//! Data flow: [`Study::new`] validates the `[[study.vary]]` entries against the nominal
//! scenario; sample `i`'s inputs are a pure function of `(seed, i)` ([`Study::values`]); each
//! chunk of indices is resolved into trains (rayon), integrated on the backend, and written as
//! one Parquet file under `DIR/chunks/` with a SHA-256 sidecar ([`run`]); when every chunk of the
//! shard is there, [`finalize`] streams them into `samples.parquet` (one row group per chunk),
//! reads it back one column at a time for `summary.parquet` and `exceedance.parquet`, and
//! writes `manifest.json`. [`merge`] concatenates shards and calls the same [`finalize`].
//!
//! Decisions where the issue and SPEC.md are silent:
//! - The absorber is frozen at the nominal scenario's design (its inertia, stiffness and
//!   damping become explicit overrides) before sampling: the ring is built to the drawing while
//!   the machine varies around it, and the detuning scales act on that fixed ring. Without this
//!   the Kelly design would follow every sampled machine and hide the mistuning the study is
//!   about.
//! - `also = [...]` keys move by the same factor as the entry's key (`value / nominal`), e.g.
//!   one supply voltage scaling both torque curves.
//! - Rank correlation uses a Gaussian copula on the unit coordinates of the correlated entries
//!   (Pearson `r = 2 sin(pi rho_s / 6)` for Spearman `rho_s`), which keeps every sample a pure
//!   function of its index; uncorrelated entries keep their LHS/Sobol structure exactly, the
//!   correlated ones keep their marginals but not the stratification.
//! - Shards are contiguous index ranges `[I N_s / N, (I + 1) N_s / N)` on a global chunk grid,
//!   so a shard's chunks are the single run's chunks cut at the shard's ends.
//! - A sample whose inputs do not resolve (a combination that is invalid although each entry's
//!   range was checked alone, e.g. `dt_s` against a varied line frequency) keeps its row with
//!   `status = "invalid_input"` and null metrics.

pub mod dist;
pub mod evaluate;
pub mod folder;
pub mod gate;
pub mod manifest;
pub mod sampler;
pub mod stats;
pub mod table;

use crate::analysis::{modes, separation_check, LinearModel, API617_MARGIN_PCT};
use crate::backend::Backend;
use crate::engine::Outcome;
use crate::error::{invalid, Error, Result};
use crate::model::{SolverParams, Train};
use crate::scenario::Scenario;
use dist::Dist;
use nalgebra::DMatrix;
use rayon::prelude::*;
use sampler::{Sampler, SOBOL_MAX_DIMS};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// Default chunk size (samples per chunk file and Parquet row group).
pub const DEFAULT_CHUNK: u64 = 16384;

/// One varied input.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Input {
    /// Dotted scenario key (the Parquet column name).
    pub key: String,
    /// Keys that move by the same factor.
    pub also: Vec<(String, f64)>,
    /// Nominal value of `key`.
    pub nominal: f64,
    /// Its distribution.
    pub dist: Dist,
}

/// The ratings of `[limits]`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Limits {
    /// [% T_r] against `max_coupling_torque_pct`.
    pub coupling_peak_torque_pct: Option<f64>,
    /// [deg] against `max_pp_deflection_deg`.
    pub pp_deflection_deg: Option<f64>,
    /// [deg] against the larger absorber ring deflection.
    pub absorber_deflection_deg: Option<f64>,
    /// Count API 617 separation-margin violations.
    pub separation_margin: bool,
    /// Per element and ring (`[limits.element.NAME]`, `[limits.ring.NAME]`) and per rated
    /// element (its catalogue ratings, [`rating_limits`]): `(limit name, column, unit,
    /// value)`, e.g. `("elem_hs_coupling_peak_torque_pct", "elem_hs_coupling_max_torque_pct",
    /// "% rated torque", 80.0)`.
    pub named: Vec<(String, String, String, f64)>,
}

/// A validated study.
#[derive(Clone, Debug)]
pub struct Study {
    /// The scenario as given (with its `[study]`).
    pub scenario: Scenario,
    /// The nominal scenario with the absorber frozen, as a TOML table.
    base: toml::Table,
    /// Varied inputs in column order.
    pub inputs: Vec<Input>,
    /// Lower Cholesky factor of the copula correlation, and the correlated dimensions.
    copula: Option<(DMatrix<f64>, Vec<usize>)>,
    /// Sampler.
    pub sampler: Sampler,
    /// Seed.
    pub seed: u64,
    /// Number of samples `N`.
    pub samples: u64,
    /// Ratings.
    pub limits: Limits,
    /// SHA-256 of the scenario's canonical TOML.
    pub scenario_sha256: String,
    /// The metric columns of the samples (the nominal train's: every sample shares its
    /// topology), from the metric catalog.
    pub columns: Vec<crate::metrics::catalog::Column>,
    /// Flexible natural frequencies kept per sample (`nat_freq_<k>_hz`): every mode of the
    /// nominal train below 2.2 x line frequency, and at least 3.
    pub n_modes: usize,
}

/// Walks a dotted key; inside an array of tables (`[[train.node]]`, `[[train.element]]`,
/// `[[absorber.ring]]`) the next part is the entry's `name`, so
/// `train.element.hs_shaft.stiffness_nm_per_rad` reaches that element's stiffness.
fn get_path<'a>(t: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    let mut parts = key.split('.');
    let mut v = t.get(parts.next()?)?;
    while let Some(p) = parts.next() {
        v = match v {
            toml::Value::Array(entries) => {
                let entry = named_entry(entries, p)?;
                entry.get(parts.next()?)?
            }
            other => other.as_table()?.get(p)?,
        };
    }
    Some(v)
}

fn named_entry<'a>(entries: &'a [toml::Value], name: &str) -> Option<&'a toml::Table> {
    entries
        .iter()
        .filter_map(|e| e.as_table())
        .find(|e| e.get("name").and_then(|n| n.as_str()) == Some(name))
}

/// Sets the dotted `key` of `t` to `value`, creating missing tables on the way (entries of an
/// array of tables are selected by name, as in [`get_path`], and must exist); false when a
/// part of the path is a value, not a table, or names no entry.
pub fn set_path(t: &mut toml::Table, key: &str, value: toml::Value) -> bool {
    let parts: Vec<&str> = key.split('.').collect();
    set_in(t, &parts, value)
}

fn set_in(t: &mut toml::Table, parts: &[&str], value: toml::Value) -> bool {
    let [first, rest @ ..] = parts else {
        return false;
    };
    if rest.is_empty() {
        t.insert(first.to_string(), value);
        return true;
    }
    match t
        .entry(first.to_string())
        .or_insert_with(|| toml::Value::Table(Default::default()))
    {
        toml::Value::Table(next) => set_in(next, rest, value),
        toml::Value::Array(entries) => {
            let [name, rest @ ..] = rest else {
                return false;
            };
            let entry = entries
                .iter_mut()
                .filter_map(|e| e.as_table_mut())
                .find(|e| e.get("name").and_then(|n| n.as_str()) == Some(*name));
            match entry {
                Some(e) if !rest.is_empty() => set_in(e, rest, value),
                _ => false,
            }
        }
        _ => false,
    }
}

/// Hex SHA-256 of bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let d = Sha256::digest(bytes);
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// `e` with the `[[study.vary]]` entry `field` (e.g. `study.vary[3]`) named by its key too:
/// `study.vary[3].lo (key = "train.motor_inertia_kgm2")`; a `.key` error already shows it.
fn name_entry(e: Error, field: &str, entry_key: &str) -> Error {
    match e {
        Error::Invalid {
            key,
            value,
            allowed,
        } if key.starts_with(field) && !key.ends_with(".key") => Error::Invalid {
            key: format!("{key} (key = \"{entry_key}\")"),
            value,
            allowed,
        },
        e => e,
    }
}

fn numeric_nominal(base: &toml::Table, field: &str, key: &str) -> Result<f64> {
    if key.starts_with("study.")
        || key.starts_with("limits.")
        || key == "name"
        || key == "description"
    {
        return Err(invalid(
            &format!("{field}.key"),
            format!("\"{key}\""),
            "a numeric machine, simulation or fatigue key, not a study setting",
        ));
    }
    match get_path(base, key) {
        Some(toml::Value::Float(x)) => Ok(*x),
        Some(toml::Value::Integer(_)) => Err(invalid(
            &format!("{field}.key"),
            format!("\"{key}\""),
            "a continuous numeric key (this one is an integer)",
        )),
        Some(other) => Err(invalid(
            &format!("{field}.key"),
            format!("\"{key}\" = {other}"),
            "a numeric key (this one is not a number)",
        )),
        None => Err(invalid(
            &format!("{field}.key"),
            format!("\"{key}\""),
            "an existing numeric scenario key such as train.motor_inertia_kgm2 (an optional key must first be given a nominal value)",
        )),
    }
}

/// Refuses `name` (at `field`) unless it is one of `names`, the names of the train's `what`s.
fn known<'a>(
    field: &str,
    name: &str,
    names: impl Iterator<Item = &'a str> + Clone,
    what: &str,
) -> Result<()> {
    if names.clone().any(|x| x == name) {
        return Ok(());
    }
    let names: Vec<&str> = names.collect();
    Err(invalid(
        field,
        format!("\"{name}\""),
        &format!("the name of {what} of the train ({})", names.join(", ")),
    ))
}

/// `[limits.element.NAME]` and `[limits.ring.NAME]`, checked against the train's names.
fn named_limits(
    t: &Train,
    l: &crate::scenario::LimitsSpec,
) -> Result<Vec<(String, String, String, f64)>> {
    let mut out = vec![];
    let positive = |k: &str, x: f64| {
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(invalid(k, x, "a finite number > 0"))
        }
    };
    for (name, e) in &l.element {
        known(
            &format!("limits.element.{name}"),
            name,
            t.elements.iter().map(|x| x.name.as_str()),
            "an element",
        )?;
        for (key, v, metric, unit) in [
            (
                "peak_torque_pct",
                e.peak_torque_pct,
                "max_torque_pct",
                "% rated torque",
            ),
            ("pp_twist_deg", e.pp_twist_deg, "max_pp_twist_deg", "deg"),
        ] {
            if let Some(v) = v {
                let v = positive(&format!("limits.element.{name}.{key}"), v)?;
                out.push((
                    format!("elem_{name}_{key}"),
                    format!("elem_{name}_{metric}"),
                    unit.to_string(),
                    v,
                ));
            }
        }
    }
    for (name, r) in &l.ring {
        known(
            &format!("limits.ring.{name}"),
            name,
            t.rings.iter().map(|x| x.name.as_str()),
            "a ring",
        )?;
        if let Some(v) = r.deflection_deg {
            let v = positive(&format!("limits.ring.{name}.deflection_deg"), v)?;
            out.push((
                format!("ring_{name}_deflection_deg"),
                format!("ring_{name}_max_deflection_deg"),
                "deg".to_string(),
                v,
            ));
        }
    }
    out.extend(rating_limits(t));
    Ok(out)
}

/// The limits of the elements' catalogue ratings ([`crate::model::Ratings`]), per rated
/// element `NAME`: `elem_NAME_max_torque_rating` (peak total torque above `T_Kmax`),
/// `elem_NAME_overload_torque_rating` (above `T_KOL`), `elem_NAME_vibratory_torque_rating`
/// (a rainflow amplitude above `T_KW`) and `elem_NAME_nominal_torque_rating` (steady torque
/// at synchronism times the service factor above `T_KN`, i.e. the steady torque above
/// `T_KN / SF`, which is the value the row states). With a motor modelled by its windings,
/// per electrical event `EV` and element with `T_Kmax` or `T_KOL` (SPEC.md 9.5):
/// `event_EV_elem_NAME_max_torque_rating` and `event_EV_elem_NAME_overload_torque_rating`,
/// the element's peak torque in the event's window above them.
pub fn rating_limits(t: &Train) -> Vec<(String, String, String, f64)> {
    let mut out = vec![];
    let events = t.motor.windings.as_ref().map_or(&[][..], |w| &w.events[..]);
    for ev in events {
        for el in &t.elements {
            let r = &el.ratings;
            let n = &el.name;
            for (limit, what, v) in [
                (
                    "max_torque_rating",
                    "T_Kmax, catalogue maximum torque",
                    r.max_torque_nm,
                ),
                (
                    "overload_torque_rating",
                    "T_KOL, catalogue overload torque",
                    r.overload_torque_nm,
                ),
            ] {
                if let Some(v) = v {
                    out.push((
                        format!("event_{}_elem_{n}_{limit}", ev.name),
                        format!("event_{}_elem_{n}_max_torque_nm", ev.name),
                        format!("N m ({what}, in event {}'s window)", ev.name),
                        v,
                    ));
                }
            }
        }
    }
    for el in &t.elements {
        let r = &el.ratings;
        let n = &el.name;
        let rows = [
            (
                "max_torque_rating",
                "max_torque_nm",
                "N m (T_Kmax, catalogue maximum torque)".to_string(),
                r.max_torque_nm,
            ),
            (
                "overload_torque_rating",
                "max_torque_nm",
                "N m (T_KOL, catalogue overload torque)".to_string(),
                r.overload_torque_nm,
            ),
            (
                "vibratory_torque_rating",
                "max_cycle_amplitude_nm",
                "N m amplitude (T_KW, catalogue vibratory torque)".to_string(),
                r.vibratory_torque_nm,
            ),
            (
                "steady_vibratory_rating",
                "steady_vibratory_torque_nm",
                "N m amplitude (T_KW against the worst steady vibratory torque over the drive's range)"
                    .to_string(),
                r.vibratory_torque_nm.filter(|_| t.drive.is_some()),
            ),
            (
                "nominal_torque_rating",
                "steady_torque_nm",
                format!(
                    "N m (T_KN / service factor {}: steady torque x SF above T_KN)",
                    r.service_factor
                ),
                r.nominal_torque_nm.map(|v| v / r.service_factor),
            ),
        ];
        for (limit, column, unit, v) in rows {
            if let Some(v) = v {
                out.push((
                    format!("elem_{n}_{limit}"),
                    format!("elem_{n}_{column}"),
                    unit,
                    v,
                ));
            }
        }
    }
    out
}

/// Freezes every designed ring at its nominal design (physical, before detuning scales) by
/// writing it as explicit overrides, so that a sample's machine varies around a ring built to
/// the drawing.
fn freeze_rings(frozen: &mut Scenario, nominal: &crate::model::Train) {
    if frozen.is_general() {
        for spec in &mut frozen.absorber.ring {
            let Some(r) = nominal.rings.iter().find(|r| r.name == spec.name) else {
                continue;
            };
            let Some(d) = &r.design else { continue };
            let n2 = nominal.nodes[r.node].speed_ratio.powi(2);
            spec.inertia_kgm2.get_or_insert(d.inertia_kgm2 / n2);
            spec.stiffness_nm_per_rad
                .get_or_insert(d.stiffness_nm_per_rad / n2);
            spec.damping_nms_per_rad
                .get_or_insert(d.damping_nms_per_rad / n2);
        }
    } else if let Some(d) = nominal.rings.first().and_then(|r| r.design.as_ref()) {
        let a = &mut frozen.absorber;
        a.inertia_kgm2.get_or_insert(d.inertia_kgm2);
        a.stiffness_nm_per_rad.get_or_insert(d.stiffness_nm_per_rad);
        a.damping_nms_per_rad.get_or_insert(d.damping_nms_per_rad);
    }
}

/// The nominal scenario with `[study]` and `[limits]` removed and the rings frozen at their
/// design ([`freeze_rings`]), as the TOML table every sample is built from.
fn frozen_base(scenario: &Scenario, nominal: &Train) -> Result<toml::Table> {
    let mut frozen = scenario.clone();
    frozen.study = None;
    frozen.limits = None;
    freeze_rings(&mut frozen, nominal);
    toml::Table::try_from(&frozen).map_err(|e| Error::Numerical(format!("scenario to TOML: {e}")))
}

/// The checked `[limits]` of `scenario` (with the element, ring and rating limits).
fn limits_of(scenario: &Scenario, nominal: &Train) -> Result<Limits> {
    let l = scenario.limits.clone().unwrap_or_default();
    let chk = |k: &str, v: Option<f64>| -> Result<Option<f64>> {
        v.map(|x| {
            if x.is_finite() && x > 0.0 {
                Ok(x)
            } else {
                Err(invalid(&format!("limits.{k}"), x, "a finite number > 0"))
            }
        })
        .transpose()
    };
    Ok(Limits {
        coupling_peak_torque_pct: chk("coupling_peak_torque_pct", l.coupling_peak_torque_pct)?,
        pp_deflection_deg: chk("pp_deflection_deg", l.pp_deflection_deg)?,
        absorber_deflection_deg: chk("absorber_deflection_deg", l.absorber_deflection_deg)?,
        separation_margin: l.separation_margin.unwrap_or(true),
        named: named_limits(nominal, &l)?,
    })
}

/// SHA-256 of the scenario's canonical TOML.
fn scenario_sha256(scenario: &Scenario) -> Result<String> {
    let canonical = toml::to_string(scenario).map_err(|e| Error::Numerical(e.to_string()))?;
    Ok(sha256_hex(canonical.as_bytes()))
}

/// Flexible natural frequencies kept per sample: every mode of the nominal train below 2.2 x
/// line frequency, and at least 3.
fn n_modes_of(nominal: &Train) -> usize {
    let cutoff =
        crate::analysis::modes::MODE_CUTOFF_LINE_MULTIPLE * nominal.motor.line_frequency_hz;
    let below = modes(&LinearModel::from_train(nominal))
        .map(|m| {
            m.natural_frequencies_hz
                .iter()
                .skip(1)
                .filter(|&&f| f < cutoff)
                .count()
        })
        .unwrap_or(0);
    below.max(3)
}

impl Study {
    /// Validates `scenario`'s `[study]` and `[limits]`; `samples` overrides `study.samples`.
    pub fn new(scenario: &Scenario, samples: Option<u64>) -> Result<Self> {
        let spec = scenario.study.as_ref().ok_or_else(|| {
            invalid(
                "study",
                "missing",
                "a [study] section with at least one [[study.vary]] entry",
            )
        })?;
        let nominal = scenario.resolve()?;
        let base = frozen_base(scenario, &nominal)?;

        if spec.vary.is_empty() {
            return Err(invalid(
                "study.vary",
                "empty",
                "at least one [[study.vary]] entry",
            ));
        }
        let mut inputs: Vec<Input> = Vec::new();
        let mut seen: Vec<String> = Vec::new();
        for (i, v) in spec.vary.iter().enumerate() {
            let field = format!("study.vary[{i}]");
            // An entry's error names the entry by its index and by its key.
            let input = (|| -> Result<Input> {
                let nominal = numeric_nominal(&base, &field, &v.key)?;
                let mut also = Vec::new();
                for k in std::iter::once(&v.key).chain(&v.also) {
                    if seen.contains(k) {
                        return Err(invalid(
                            &format!("{field}.key"),
                            format!("\"{k}\""),
                            "a key varied by only one entry",
                        ));
                    }
                    seen.push(k.clone());
                }
                for k in &v.also {
                    let n = numeric_nominal(&base, &format!("{field}.also"), k)?;
                    if nominal == 0.0 {
                        return Err(invalid(
                            &format!("{field}.also"),
                            "given",
                            "a key with a non-zero nominal value",
                        ));
                    }
                    also.push((k.clone(), n));
                }
                let dist = Dist::from_spec(&field, v, nominal)?;
                let input = Input {
                    key: v.key.clone(),
                    also,
                    nominal,
                    dist,
                };
                let (lo, hi) = dist.support();
                for (end, x) in [("low", lo), ("high", hi)] {
                    let mut t = base.clone();
                    apply(&mut t, &input, x);
                    let r = toml::Value::Table(t)
                        .try_into::<Scenario>()
                        .map_err(|e| Error::Numerical(e.to_string()))
                        .and_then(|s| s.resolve());
                    if let Err(e) = r {
                        return Err(invalid(
                            &field,
                            format!("{} reaching {x:.6e} at the {end} end of its range (u = 1e-9)", v.dist),
                            &format!("values the scenario accepts ({e}); use truncnormal or lognormal, or narrower bounds"),
                        ));
                    }
                }
                Ok(input)
            })()
            .map_err(|e| name_entry(e, &field, &v.key))?;
            inputs.push(input);
        }

        let sampler_name = spec.sampler.as_deref().unwrap_or("sobol");
        let sampler = Sampler::parse(sampler_name).ok_or_else(|| {
            invalid(
                "study.sampler",
                format!("\"{sampler_name}\""),
                "\"random\", \"lhs\" or \"sobol\"",
            )
        })?;
        if sampler == Sampler::Sobol && inputs.len() > SOBOL_MAX_DIMS {
            return Err(invalid(
                "study.vary",
                inputs.len(),
                "at most 256 entries with the sobol sampler",
            ));
        }
        let n = samples.or(spec.samples).unwrap_or(1000);
        if n == 0 || n > 1_000_000_000 {
            return Err(invalid("study.samples", n, "1 to 1e9"));
        }
        let copula = copula(spec, &inputs)?;
        let limits = limits_of(scenario, &nominal)?;
        Ok(Self {
            scenario: scenario.clone(),
            base,
            inputs,
            copula,
            sampler,
            seed: spec.seed.unwrap_or(1),
            samples: n,
            limits,
            scenario_sha256: scenario_sha256(scenario)?,
            columns: crate::metrics::catalog::columns(&nominal),
            n_modes: n_modes_of(&nominal),
        })
    }

    /// The study-less form of `scenario` for a given design ([`evaluate`]): its nominal with
    /// the rings frozen at their design (as [`Study::new`] freezes them), its output columns,
    /// modes kept and limits, and no varied input (`[study]`, if any, is not read).
    pub fn nominal(scenario: &Scenario) -> Result<Self> {
        let nominal = scenario.resolve()?;
        Ok(Self {
            scenario: scenario.clone(),
            base: frozen_base(scenario, &nominal)?,
            inputs: vec![],
            copula: None,
            sampler: Sampler::Sobol,
            seed: 1,
            samples: 0,
            limits: limits_of(scenario, &nominal)?,
            scenario_sha256: scenario_sha256(scenario)?,
            columns: crate::metrics::catalog::columns(&nominal),
            n_modes: n_modes_of(&nominal),
        })
    }

    /// The names of the study's limits, in the order of `exceedance.parquet`'s rows (the
    /// `limit_name` column): `[limits]`'s keys that are set, the element, ring and rating
    /// limits, `required_starts` (with `fatigue.required_starts`) and `separation_margin`
    /// (unless `limits.separation_margin = false`).
    pub fn limit_names(&self) -> Vec<String> {
        let l = &self.limits;
        let mut out: Vec<String> = [
            ("coupling_peak_torque_pct", l.coupling_peak_torque_pct),
            ("pp_deflection_deg", l.pp_deflection_deg),
            ("absorber_deflection_deg", l.absorber_deflection_deg),
        ]
        .into_iter()
        .filter(|(_, v)| v.is_some())
        .map(|(n, _)| n.to_string())
        .collect();
        out.extend(l.named.iter().map(|n| n.0.clone()));
        if self.scenario.fatigue.required_starts.is_some() {
            out.push("required_starts".into());
        }
        if l.separation_margin {
            out.push("separation_margin".into());
        }
        if drive_margin_pct(&self.scenario).is_some() {
            out.push("drive_separation_margin".into());
        }
        out
    }

    /// The nominal scenario (absorber frozen) with the dotted `keys` set to `values`: a row of
    /// a given design ([`evaluate`]). The keys are not checked here (an unknown one is
    /// `false` from [`set_path`], reported as the key).
    pub fn scenario_with(&self, keys: &[String], values: &[f64]) -> Result<Scenario> {
        let mut t = self.base.clone();
        for (k, &x) in keys.iter().zip(values) {
            if !set_path(&mut t, k, toml::Value::Float(x)) {
                return Err(invalid(k, x, "an existing numeric scenario key"));
            }
        }
        toml::Value::Table(t)
            .try_into::<Scenario>()
            .map_err(|e| Error::Numerical(format!("design scenario: {e}")))
    }

    /// The value of the dotted `key` in the nominal scenario (absorber frozen), or an error
    /// naming `field.key` where it is not an existing continuous number or is a study setting
    /// ([`Study::new`]'s rule for `[[study.vary]]` keys).
    pub fn nominal_value(&self, field: &str, key: &str) -> Result<f64> {
        numeric_nominal(&self.base, field, key)
    }

    /// Column names of the varied inputs (entry keys, then their `also` keys).
    pub fn input_columns(&self) -> Vec<String> {
        let mut c: Vec<String> = self.inputs.iter().map(|i| i.key.clone()).collect();
        for i in &self.inputs {
            c.extend(i.also.iter().map(|(k, _)| k.clone()));
        }
        c
    }

    /// Unit coordinates of sample `index`, after the copula.
    pub fn unit(&self, index: u64) -> Vec<f64> {
        let mut u = self
            .sampler
            .unit(self.seed, self.samples, index, self.inputs.len());
        if let Some((l, dims)) = &self.copula {
            let z: Vec<f64> = dims
                .iter()
                .map(|&d| dist::phi_inv(u[d].clamp(dist::U_MIN, 1.0 - dist::U_MIN)))
                .collect();
            for (r, &d) in dims.iter().enumerate() {
                let zr: f64 = (0..=r).map(|c| l[(r, c)] * z[c]).sum();
                u[d] = dist::phi(zr);
            }
        }
        u
    }

    /// Unit coordinates (one per entry, after the copula) of a point `z` of the inputs'
    /// standard normal space: independent standard normals, one per entry, that
    /// [`Study::unit`] would reach from the sampler's uniforms (`z_k = Phi^-1(u_k)`): the
    /// correlated entries through the copula's Cholesky factor, `u_d = Phi((L z)_r)`, the
    /// others `u_k = Phi(z_k)`. The space of the rare-event methods (`risk::subset`).
    pub fn unit_from_normal(&self, z: &[f64]) -> Vec<f64> {
        let mut u: Vec<f64> = z.iter().map(|&x| dist::phi(x)).collect();
        if let Some((l, dims)) = &self.copula {
            for (r, &d) in dims.iter().enumerate() {
                let zr: f64 = (0..=r).map(|c| l[(r, c)] * z[dims[c]]).sum();
                u[d] = dist::phi(zr);
            }
        }
        u
    }

    /// Values of the input columns of sample `index`.
    pub fn values(&self, index: u64) -> Vec<f64> {
        self.values_from_unit(&self.unit(index))
    }

    /// Values of the input columns (entry keys, then `also` keys) at unit coordinates `u`
    /// (one per entry, after any copula).
    pub fn values_from_unit(&self, u: &[f64]) -> Vec<f64> {
        let main: Vec<f64> = self
            .inputs
            .iter()
            .zip(u)
            .map(|(i, &u)| i.dist.quantile(u))
            .collect();
        let mut out = main.clone();
        for (i, &x) in self.inputs.iter().zip(&main) {
            out.extend(i.also.iter().map(|(_, n)| n * (x / i.nominal)));
        }
        out
    }

    /// The scenario of sample `index` (absorber frozen at the nominal design).
    pub fn scenario_at(&self, index: u64) -> Result<Scenario> {
        self.scenario_from_values(&self.values(index))
    }

    /// The scenario with the entries' keys at `values` (the first entry-count values of
    /// [`Study::values_from_unit`]; their `also` keys follow from them).
    pub fn scenario_from_values(&self, values: &[f64]) -> Result<Scenario> {
        let mut t = self.base.clone();
        for (i, &x) in self.inputs.iter().zip(values) {
            apply(&mut t, i, x);
        }
        toml::Value::Table(t)
            .try_into::<Scenario>()
            .map_err(|e| Error::Numerical(format!("sample scenario: {e}")))
    }

    /// The same study with the nominal of `key` (dotted, existing, numeric) multiplied by
    /// `factor > 0`, its tolerance kept relative: where `key` is a `[[study.vary]]` entry (or
    /// one of its `also` keys), its distribution is scaled too, so that every sample's value of
    /// `key` is `factor` times what it was (the same unit coordinates: common random numbers).
    /// A ring design of `torsim tune`, e.g. `absorber.motor.stiffness_scale` x 1.2 under a
    /// +-8 % tolerance on that scale.
    pub fn with_scaled(&self, key: &str, factor: f64) -> Result<Self> {
        if !(factor.is_finite() && factor > 0.0) {
            return Err(invalid(key, format!("x {factor}"), "a finite factor > 0"));
        }
        let v = match get_path(&self.base, key) {
            Some(toml::Value::Float(x)) => *x,
            Some(toml::Value::Integer(i)) => *i as f64,
            _ => return Err(invalid(key, "missing", "an existing numeric scenario key")),
        };
        let mut st = self.with_base(key, toml::Value::Float(v * factor))?;
        for i in &mut st.inputs {
            if i.key == key {
                i.nominal *= factor;
                i.dist = i.dist.scaled(factor);
            }
            for (k, n) in &mut i.also {
                if k == key {
                    *n *= factor;
                }
            }
        }
        Ok(st)
    }

    /// The nominal scenario of the study (absorber frozen, every [`Study::with_base`] and
    /// [`Study::with_scaled`] applied), without `[study]`.
    pub fn base_scenario(&self) -> Result<Scenario> {
        toml::Value::Table(self.base.clone())
            .try_into::<Scenario>()
            .map_err(|e| Error::Numerical(format!("base scenario: {e}")))
    }

    /// The same study around a changed nominal: `key` (dotted, existing) set to `value` in the
    /// frozen base scenario (e.g. a mistuning cell's absorber scales, or `absorber.placement =
    /// "none"` for the no-absorber baseline under the same tolerances).
    pub fn with_base(&self, key: &str, value: toml::Value) -> Result<Self> {
        let mut st = self.clone();
        if get_path(&st.base, key).is_none() {
            return Err(invalid(key, "missing", "an existing scenario key"));
        }
        set_path(&mut st.base, key, value);
        toml::Value::Table(st.base.clone())
            .try_into::<Scenario>()
            .map_err(|e| Error::Numerical(e.to_string()))?
            .resolve()?;
        Ok(st)
    }
}

fn apply(t: &mut toml::Table, i: &Input, x: f64) {
    // Keys checked at validation: every part exists and is a table.
    set_path(t, &i.key, toml::Value::Float(x));
    for (k, n) in &i.also {
        set_path(t, k, toml::Value::Float(n * (x / i.nominal)));
    }
}

fn copula(
    spec: &crate::scenario::StudySpec,
    inputs: &[Input],
) -> Result<Option<(DMatrix<f64>, Vec<usize>)>> {
    if spec.correlate.is_empty() {
        return Ok(None);
    }
    let idx = |field: &str, k: &str| -> Result<usize> {
        inputs.iter().position(|i| i.key == k).ok_or_else(|| {
            invalid(
                field,
                format!("\"{k}\""),
                "the key of a [[study.vary]] entry",
            )
        })
    };
    let mut dims: Vec<usize> = Vec::new();
    let mut pairs = Vec::new();
    for (j, c) in spec.correlate.iter().enumerate() {
        let field = format!("study.correlate[{j}]");
        let a = idx(&format!("{field}.keys"), &c.keys[0])?;
        let b = idx(&format!("{field}.keys"), &c.keys[1])?;
        if a == b {
            return Err(invalid(
                &format!("{field}.keys"),
                format!("{:?}", c.keys),
                "two different keys",
            ));
        }
        if !(c.rank.is_finite() && c.rank > -1.0 && c.rank < 1.0) {
            return Err(invalid(&format!("{field}.rank"), c.rank, "(-1, 1)"));
        }
        for d in [a, b] {
            if !dims.contains(&d) {
                dims.push(d);
            }
        }
        pairs.push((a, b, 2.0 * (std::f64::consts::PI * c.rank / 6.0).sin()));
    }
    dims.sort_unstable();
    let m = dims.len();
    let mut r = DMatrix::<f64>::identity(m, m);
    for (a, b, rho) in pairs {
        let (ia, ib) = (
            dims.iter().position(|&d| d == a).unwrap(),
            dims.iter().position(|&d| d == b).unwrap(),
        );
        r[(ia, ib)] = rho;
        r[(ib, ia)] = rho;
    }
    let chol = nalgebra::Cholesky::new(r).ok_or_else(|| {
        invalid(
            "study.correlate",
            "the given ranks",
            "a positive-definite correlation matrix",
        )
    })?;
    Ok(Some((chol.l(), dims)))
}

/// One sample's row.
#[derive(Clone, Debug)]
pub struct Row {
    /// Sample index.
    pub index: u64,
    /// Input column values.
    pub values: Vec<f64>,
    /// Metrics (None when the inputs did not resolve).
    pub outcome: Option<Outcome>,
    /// `ok`, `newton_not_converged`, `non_finite` or `invalid_input`.
    pub status: &'static str,
    /// Flexible natural frequencies, ascending ([`Study::n_modes`] of them, null beyond the
    /// train's).
    pub natural_frequencies_hz: Vec<Option<f64>>,
    /// Smallest API 617 separation margin of any mode against any excitation [%].
    pub min_separation_margin_pct: Option<f64>,
}

struct Prepared {
    index: u64,
    values: Vec<f64>,
    params: Option<SolverParams<f64>>,
    /// Rigid-body estimate of the integration length [s] (work ordering only).
    length_s: f64,
    freqs: Vec<Option<f64>>,
    margin: Option<f64>,
    /// A train on a drive: its steady range, written into the outcome's columns.
    range: Option<crate::analysis::steady::Range>,
}

fn prepare(study: &Study, index: u64, u: &[f64]) -> Prepared {
    let values = study.values_from_unit(u);
    let scenario = study.scenario_from_values(&values[..study.inputs.len()]);
    prepare_scenario(study.n_modes, index, values, scenario)
}

/// A sample's train, its parameters, modes and separation margin (`None` where `scenario` does
/// not resolve: the row's `invalid_input`).
fn prepare_scenario(
    n_modes: usize,
    index: u64,
    values: Vec<f64>,
    scenario: Result<Scenario>,
) -> Prepared {
    let train: Option<Train> = scenario.and_then(|s| s.resolve()).ok();
    let mut freqs = vec![None; n_modes];
    let mut margin = None;
    // A drive's steady range (issue 23 item 5): a train whose range does not solve (a
    // singular response) is an input that did not resolve.
    let mut range = None;
    let mut train = train;
    if let Some(t) = &train {
        match crate::analysis::steady::range(t) {
            Ok(r) => range = r,
            Err(_) => train = None,
        }
    }
    if let Some(t) = &train {
        if let Ok(m) = modes(&LinearModel::from_train(t)) {
            for (f, v) in freqs
                .iter_mut()
                .zip(m.natural_frequencies_hz.iter().skip(1))
            {
                *f = Some(*v);
            }
            margin = separation_check(t, &m)
                .iter()
                .map(|s| s.margin_pct)
                .reduce(f64::min);
        }
    }
    Prepared {
        index,
        values,
        length_s: train.as_ref().map_or(0.0, rigid_length_s),
        params: train.as_ref().map(SolverParams::from_train),
        freqs,
        margin,
        range,
    }
}

/// Integrates prepared samples on `backend` (longest first, see [`run_indices`]); rows in the
/// order of `prepared`.
fn integrate(
    prepared: Vec<Prepared>,
    backend: &dyn Backend,
    progress: &mut dyn FnMut(usize),
) -> Result<Vec<Row>> {
    let mut order: Vec<usize> = (0..prepared.len())
        .filter(|&i| prepared[i].params.is_some())
        .collect();
    // Longest first: lanes that refill take the long start-ups first and end on short ones.
    order.sort_by(|&a, &b| prepared[b].length_s.total_cmp(&prepared[a].length_s));
    let params: Vec<SolverParams<f64>> = order.iter().filter_map(|&i| prepared[i].params).collect();
    let sorted = backend.run_with(&params, progress)?;
    let mut outcomes: Vec<Option<Outcome>> = vec![None; prepared.len()];
    for (&i, mut o) in order.iter().zip(sorted) {
        if let Some(r) = &prepared[i].range {
            r.apply(&mut o);
        }
        outcomes[i] = Some(o);
    }
    Ok(prepared
        .into_iter()
        .zip(outcomes)
        .map(|(p, outcome)| Row {
            index: p.index,
            values: p.values,
            status: outcome
                .as_ref()
                .map_or("invalid_input", |o| o.status.as_str()),
            outcome,
            natural_frequencies_hz: p.freqs,
            min_separation_margin_pct: p.margin,
        })
        .collect())
}

/// The rigid-train start-up time to pull-in, `J_tot w_syn / T_r * integral dn / (T_avg - T_L)`
/// (64-point midpoint rule), capped at `t_end`; `t_end` when the motor torque does not exceed
/// the load somewhere below pull-in.
pub fn rigid_length_s(t: &Train) -> f64 {
    let m = &t.motor;
    let n_end = t.simulation.pullin_speed_pu;
    let k = 64;
    let mut integral = 0.0;
    for i in 0..k {
        let n = (i as f64 + 0.5) / k as f64 * n_end;
        let net = m.average_torque_scale * m.average.eval(n) - m.load_torque_scale * m.load.eval(n);
        if net <= 0.0 {
            return t.simulation.t_end_s;
        }
        integral += n_end / k as f64 / net;
    }
    (t.total_inertia() * m.w_syn() / m.rated_torque_nm() * integral).min(t.simulation.t_end_s)
}

/// Integrates samples `indices` on `backend`; rows in index order.
///
/// The backend gets the samples ordered by their rigid-body start-up time, longest first, so
/// that start-ups of similar length share SIMD lanes and workgroups on a device (a SIMD group
/// runs at the pace of its slowest lane), and so that the device's lanes, which refill with
/// the next sample as theirs ends, end the chunk on the shortest ones (longest processing
/// time first: a short tail); every start-up is independent, so the order changes no result,
/// only the wall time.
pub fn run_indices(
    study: &Study,
    indices: std::ops::Range<u64>,
    backend: &dyn Backend,
    progress: &mut dyn FnMut(usize),
) -> Result<Vec<Row>> {
    let units: Vec<UnitPoint> = indices
        .into_par_iter()
        .map(|i| (i, study.unit(i)))
        .collect();
    run_units(study, &units, backend, progress)
}

/// A sample to run: its id (the row's `sample_index`) and its unit coordinates, one per entry.
pub type UnitPoint = (u64, Vec<f64>);

/// One study and the points to run in it, for [`run_many`].
pub type Job<'a> = (&'a Study, &'a [UnitPoint]);

/// Integrates samples given by their unit coordinates (`(id, u)`, one coordinate per entry);
/// rows in input order. The core of every study-like analysis (Saltelli and Morris designs,
/// mistuning cells, fleet units).
pub fn run_units(
    study: &Study,
    units: &[UnitPoint],
    backend: &dyn Backend,
    progress: &mut dyn FnMut(usize),
) -> Result<Vec<Row>> {
    run_many(&[(study, units)], backend, progress).map(|mut v| v.pop().unwrap_or_default())
}

/// [`run_units`] for several studies in one backend batch (e.g. every unit of a fleet); one
/// row list per study.
pub fn run_many(
    jobs: &[Job],
    backend: &dyn Backend,
    progress: &mut dyn FnMut(usize),
) -> Result<Vec<Vec<Row>>> {
    let flat: Vec<(usize, u64, &[f64])> = jobs
        .iter()
        .enumerate()
        .flat_map(|(j, (_, units))| units.iter().map(move |(id, u)| (j, *id, u.as_slice())))
        .collect();
    let prepared: Vec<Prepared> = flat
        .par_iter()
        .map(|&(j, id, u)| prepare(jobs[j].0, id, u))
        .collect();
    let rows = integrate(prepared, backend, progress)?;
    let mut out: Vec<Vec<Row>> = jobs
        .iter()
        .map(|(_, u)| Vec::with_capacity(u.len()))
        .collect();
    for (row, &(j, _, _)) in rows.into_iter().zip(&flat) {
        out[j].push(row);
    }
    Ok(out)
}

/// A drive's required separation margin [%] (`[drive] required_margin_pct`, resolved), the
/// limit of the exceedance row `drive_separation_margin` (the samples' `drive_min_margin_pct`
/// below it); `None` without a drive.
pub fn drive_margin_pct(s: &Scenario) -> Option<f64> {
    s.drive.as_ref()?;
    s.resolve().ok()?.drive.map(|d| d.required_margin_pct)
}

/// The separation-margin limit [%] (API 617).
pub const SEPARATION_MARGIN_PCT: f64 = API617_MARGIN_PCT;

/// Whether `scenario`'s runs end at pull-in: the curves model's (SPEC.md 4), not a motor
/// modelled by its windings, whose runs go on to `t_end` (SPEC.md 9.1), nor a drive's ramp
/// (`[drive.ramp]`: the run lasts the ramp, and has no pull-in), so that a sample that does
/// not pull in misses no peak and [`no_pullin_warning`] does not apply.
pub fn ends_at_pullin(scenario: &Scenario) -> bool {
    let ramp = scenario.drive.as_ref().is_some_and(|d| d.ramp.is_some());
    !ramp
        && scenario
            .motor
            .model
            .as_deref()
            .is_none_or(|m| m == "curves")
}

/// The warning of a run whose samples did not all reach pull-in by `t_end`: `what` says which
/// (`"12 samples"`, `"3.0 % of the samples"`). One wording for every command and Python.
pub fn no_pullin_warning(what: &str) -> String {
    format!(
        "warning: {what} did not reach pull-in by t_end (raise simulation.t_end_s: their peaks may be missed)"
    )
}

mod run;
pub use folder::{Exceedance, STUDY_FILES};
pub use manifest::Manifest;
pub use run::{
    check_study_folder, finalize, merge, read_exceedance, read_json, run, run_exceedance,
    Provenance, RunOptions, RunReport, Shard,
};
