//! Fleet risk: one Monte-Carlo study per unit of a fleet, all units in one backend batch, and
//! a ranking of which units to look at first.
//!
//! The fleet file (CSV, or Parquet with the same columns) has one row per unit:
//! `unit_id`, `scenario` (a preset or a scenario file, relative to the fleet file), and
//! optionally `starts_per_year` (default 12), `years_in_service` (0), `coupling_rating_pct`
//! (the coupling's peak torque rating, % of motor rated torque; default the scenario's
//! `limits.coupling_peak_torque_pct`), `service_factor` (1), `samples` (1000). Every column
//! whose name contains a `.` is a nominal override of that scenario key for the unit (empty:
//! none), e.g. `coupling.rubber_stiffness_scale` for a hardened rubber or
//! `absorber.compressor.stiffness_scale` for an aged ring. The unit's tolerances are its
//! scenario's `[study]`, or the default tolerances of [`super::default_tolerances`].
//!
//! Decisions where the issue is silent:
//! - The exceedance threshold is `coupling_rating_pct x service_factor` against the peak total
//!   coupling torque of each start.
//! - Fatigue: Miner's rule over starts, so the life consumed so far is
//!   `years x starts/year x E[D per start]` and the remaining life is
//!   `(1 - consumed) / (starts/year x E[D])` years (0 when already consumed, null when the
//!   start-ups do no damage).
//! - Rank: expected threshold exceedances per year (descending), then life consumed
//!   (descending); the `driver` column says which of the two put the unit there.

use super::{metric_f64, study_for};
use crate::backend::Backend;
use crate::error::{invalid, Error, Result};
use crate::scenario::Scenario;
use crate::study::stats::{clopper_pearson, quantile_sorted};
use crate::study::table::{Columns, Table};
use crate::study::{run_many, Job, Study, UnitPoint};
use serde::Serialize;
use std::path::Path;

/// One unit of the fleet.
#[derive(Clone, Debug)]
pub struct Unit {
    /// Unit identifier.
    pub id: String,
    /// The scenario argument as written.
    pub scenario_arg: String,
    /// The unit's scenario (overrides applied).
    pub scenario: Scenario,
    /// Starts per year.
    pub starts_per_year: f64,
    /// Years in service so far.
    pub years_in_service: f64,
    /// Threshold of the peak coupling torque [% rated] (rating x service factor).
    pub threshold_pct: f64,
    /// Samples.
    pub samples: u64,
}

fn field_err(file: &str, row: usize, id: &str, col: &str, value: &str, allowed: &str) -> Error {
    invalid(
        &format!("{file} row {row} (unit {id}) column {col}"),
        value,
        allowed,
    )
}

/// Reads a fleet file (`.csv` or `.parquet`).
pub fn read(path: &Path) -> Result<Vec<Unit>> {
    let file = path.display().to_string();
    let (header, records): (Vec<String>, Vec<Vec<String>>) =
        if path.extension().is_some_and(|e| e == "parquet") {
            let df = Table::read(path, None)?;
            let header = df.column_names();
            let cols: Vec<Vec<String>> = header
                .iter()
                .map(|h| df.to_strings(h))
                .collect::<Result<_>>()?;
            let recs = (0..df.height())
                .map(|r| cols.iter().map(|c| c[r].clone()).collect())
                .collect();
            (header, recs)
        } else {
            let mut rd = csv::ReaderBuilder::new()
                .trim(csv::Trim::All)
                .comment(Some(b'#'))
                .from_path(path)
                .map_err(|e| crate::study::table::pq_err(path, e))?;
            let header = rd
                .headers()
                .map_err(|e| crate::study::table::pq_err(path, e))?
                .iter()
                .map(|s| s.to_string())
                .collect();
            let recs = rd
                .records()
                .map(|r| {
                    r.map(|r| r.iter().map(|s| s.to_string()).collect())
                        .map_err(|e| crate::study::table::pq_err(path, e))
                })
                .collect::<Result<_>>()?;
            (header, recs)
        };
    let known = [
        "unit_id",
        "scenario",
        "starts_per_year",
        "years_in_service",
        "coupling_rating_pct",
        "service_factor",
        "samples",
    ];
    for h in &header {
        if !known.contains(&h.as_str()) && !h.contains('.') {
            return Err(invalid(
                &format!("{file} header"),
                h,
                &format!("one of {known:?} or a dotted scenario key"),
            ));
        }
    }
    for req in ["unit_id", "scenario"] {
        if !header.iter().any(|h| h == req) {
            return Err(invalid(
                &format!("{file} header"),
                "missing",
                &format!("a `{req}` column"),
            ));
        }
    }
    let base_dir = path.parent().unwrap_or(Path::new("."));
    let mut units = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for (r, rec) in records.iter().enumerate() {
        let row = r + 2;
        let get = |name: &str| {
            header
                .iter()
                .position(|h| h == name)
                .map(|i| rec.get(i).map(String::as_str).unwrap_or(""))
        };
        let id = get("unit_id").unwrap_or("").to_string();
        if id.is_empty() || !seen.insert(id.clone()) {
            return Err(invalid(
                &format!("{file} row {row} column unit_id"),
                format!("\"{id}\""),
                "a non-empty id, unique in the fleet",
            ));
        }
        let num = |name: &str, default: Option<f64>, lo: f64, allowed: &str| -> Result<f64> {
            match get(name).filter(|s| !s.is_empty()) {
                None => default.ok_or_else(|| field_err(&file, row, &id, name, "missing", allowed)),
                Some(s) => s
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite() && *v >= lo)
                    .ok_or_else(|| field_err(&file, row, &id, name, s, allowed)),
            }
        };
        let sc_arg = get("scenario").unwrap_or("").to_string();
        let scenario = if crate::scenario::PRESETS.iter().any(|(n, _)| *n == sc_arg) {
            Scenario::preset(&sc_arg)?
        } else {
            let p = base_dir.join(&sc_arg);
            let text = std::fs::read_to_string(&p).map_err(|_| {
                field_err(
                    &file,
                    row,
                    &id,
                    "scenario",
                    &sc_arg,
                    "a preset name or a scenario file next to the fleet file",
                )
            })?;
            Scenario::from_toml_str(&text, &p.display().to_string())?
        };
        let base = toml::Table::try_from(&scenario).map_err(|e| Error::Numerical(e.to_string()))?;
        let overrides: Vec<(&str, &str)> = header
            .iter()
            .enumerate()
            .map(|(i, h)| (h.as_str(), rec.get(i).map(String::as_str).unwrap_or("")))
            .filter(|(h, v)| h.contains('.') && !v.is_empty())
            .collect();
        // The unit's scenario with `cols` applied: the column at fault (when a path part is a
        // value), or the message and the allowed values of the failure.
        let apply = |cols: &[(&str, &str)]| -> std::result::Result<Scenario, (Option<Error>, String, &str)> {
            let mut table = base.clone();
            for (h, v) in cols {
                let value = v
                    .parse::<f64>()
                    .map(toml::Value::Float)
                    .unwrap_or_else(|_| toml::Value::String(v.to_string()));
                if !crate::study::set_path(&mut table, h, value) {
                    return Err((Some(field_err(&file, row, &id, h, v, "a scenario key")), String::new(), ""));
                }
            }
            let mut scenario: Scenario = toml::Value::Table(table).try_into().map_err(
                |e: toml::de::Error| {
                    (None, e.message().replace('\n', " "), "valid scenario keys and values")
                },
            )?;
            scenario.name = format!("{}:{}", id, scenario.name);
            scenario
                .resolve()
                .map_err(|e| (None, e.to_string(), "values the scenario accepts"))?;
            Ok(scenario)
        };
        let scenario = match apply(&overrides) {
            Ok(s) => s,
            Err((Some(e), _, _)) => return Err(e),
            Err((None, message, allowed)) => {
                // Name the column at fault: the first that fails alone, else all of them.
                for c in &overrides {
                    if let Err((e, m, a)) = apply(std::slice::from_ref(c)) {
                        return Err(e.unwrap_or_else(|| field_err(&file, row, &id, c.0, &m, a)));
                    }
                }
                let cols: Vec<&str> = overrides.iter().map(|c| c.0).collect();
                return Err(field_err(
                    &file,
                    row,
                    &id,
                    &format!("overrides ({})", cols.join(", ")),
                    &message,
                    allowed,
                ));
            }
        };
        let rating = num(
            "coupling_rating_pct",
            scenario
                .limits
                .as_ref()
                .and_then(|l| l.coupling_peak_torque_pct),
            1e-9,
            "a rating > 0 [% rated torque] (or limits.coupling_peak_torque_pct in the scenario)",
        )?;
        let sf = num("service_factor", Some(1.0), 1e-9, "a number > 0")?;
        let samples = num("samples", Some(1000.0), 1.0, "an integer from 1 to 1e6")?;
        if samples.fract() != 0.0 || samples > 1e6 {
            return Err(field_err(
                &file,
                row,
                &id,
                "samples",
                &samples.to_string(),
                "an integer from 1 to 1e6",
            ));
        }
        let starts_per_year = num("starts_per_year", Some(12.0), 1e-9, "a number > 0")?;
        let years_in_service = num("years_in_service", Some(0.0), 0.0, "a number >= 0")?;
        units.push(Unit {
            id,
            scenario_arg: sc_arg,
            scenario,
            starts_per_year,
            years_in_service,
            threshold_pct: rating * sf,
            samples: samples as u64,
        });
    }
    if units.is_empty() {
        return Err(invalid(&file, "no units", "at least one row"));
    }
    Ok(units)
}

/// The risk of one unit.
#[derive(Clone, Debug, Serialize)]
pub struct UnitRisk {
    /// 1 = look at first.
    pub rank: u64,
    /// Unit id.
    pub unit_id: String,
    /// Scenario argument.
    pub scenario: String,
    /// Ring placement.
    pub placement: String,
    /// Samples run.
    pub samples: u64,
    /// Samples excluded (status not ok).
    pub excluded: u64,
    /// Starts per year.
    pub starts_per_year: f64,
    /// Years in service.
    pub years_in_service: f64,
    /// Threshold [% rated].
    pub threshold_pct: f64,
    /// Median peak coupling torque [% rated].
    pub coupling_torque_median_pct: f64,
    /// p95 peak coupling torque [% rated].
    pub coupling_torque_p95_pct: f64,
    /// P(peak > threshold) per start.
    pub p_exceed: f64,
    /// Clopper-Pearson 95 % bounds.
    pub p_exceed_lo: f64,
    /// Upper bound.
    pub p_exceed_hi: f64,
    /// Expected exceedances per year.
    pub exceedances_per_year: f64,
    /// Lower 95 % bound of that.
    pub exceedances_per_year_lo: f64,
    /// Upper 95 % bound of that.
    pub exceedances_per_year_hi: f64,
    /// Mean Miner damage per start.
    pub damage_per_start_mean: f64,
    /// Life consumed so far (Miner sum).
    pub life_consumed: f64,
    /// Remaining life [years] (null: no damage per start).
    pub remaining_life_years: Option<f64>,
    /// Share of the samples that did not reach pull-in by `t_end` (their peaks may be missed).
    pub p_no_pullin: f64,
    /// What ranks the unit: `exceedance` or `fatigue` (or `none`).
    pub driver: String,
}

/// Runs every unit (one backend batch) and ranks them.
pub fn run(
    units: &[Unit],
    backend: &dyn Backend,
    progress: &mut dyn FnMut(usize),
) -> Result<Vec<UnitRisk>> {
    let studies: Vec<Study> = units
        .iter()
        .map(|u| {
            study_for(&u.scenario, Some(u.samples), &[])
                .map_err(|e| invalid(&format!("unit {}", u.id), e, "a valid study"))
        })
        .collect::<Result<_>>()?;
    let points: Vec<Vec<UnitPoint>> = studies
        .iter()
        .map(|s| (0..s.samples).map(|i| (i, s.unit(i))).collect())
        .collect();
    let jobs: Vec<Job> = studies
        .iter()
        .zip(&points)
        .map(|(s, p)| (s, p.as_slice()))
        .collect();
    let rows = run_many(&jobs, backend, progress)?;
    let mut out: Vec<UnitRisk> = units
        .iter()
        .zip(&rows)
        .map(|(u, rows)| {
            let mut tc: Vec<f64> = rows
                .iter()
                .map(|r| metric_f64(r, "max_coupling_torque_pct"))
                .filter(|v| v.is_finite())
                .collect();
            tc.sort_by(f64::total_cmp);
            let dmg: Vec<f64> = rows
                .iter()
                .map(|r| metric_f64(r, "fatigue_damage"))
                .filter(|v| v.is_finite())
                .collect();
            let n = tc.len() as u64;
            let k = tc.iter().filter(|&&v| v > u.threshold_pct).count() as u64;
            let (lo, hi) = clopper_pearson(k, n);
            let p = if n > 0 { k as f64 / n as f64 } else { f64::NAN };
            let d = dmg.iter().sum::<f64>() / dmg.len().max(1) as f64;
            let consumed = u.years_in_service * u.starts_per_year * d;
            let remaining =
                (d > 0.0).then(|| ((1.0 - consumed) / (u.starts_per_year * d)).max(0.0));
            let placement = u
                .scenario
                .resolve()
                .map(|t| super::mistuning::placement_label(&t))
                .unwrap_or_default();
            let (np, nok) = super::no_pullin(rows);
            UnitRisk {
                rank: 0,
                unit_id: u.id.clone(),
                scenario: u.scenario_arg.clone(),
                placement,
                samples: rows.len() as u64,
                excluded: rows.len() as u64 - n,
                starts_per_year: u.starts_per_year,
                years_in_service: u.years_in_service,
                threshold_pct: u.threshold_pct,
                coupling_torque_median_pct: quantile_sorted(&tc, 0.5),
                coupling_torque_p95_pct: quantile_sorted(&tc, 0.95),
                p_exceed: p,
                p_exceed_lo: lo,
                p_exceed_hi: hi,
                exceedances_per_year: p * u.starts_per_year,
                exceedances_per_year_lo: lo * u.starts_per_year,
                exceedances_per_year_hi: hi * u.starts_per_year,
                damage_per_start_mean: d,
                life_consumed: consumed,
                remaining_life_years: remaining,
                p_no_pullin: np as f64 / nok.max(1) as f64,
                driver: String::new(),
            }
        })
        .collect();
    out.sort_by(|a, b| {
        b.exceedances_per_year
            .total_cmp(&a.exceedances_per_year)
            .then(b.life_consumed.total_cmp(&a.life_consumed))
            .then(a.unit_id.cmp(&b.unit_id))
    });
    for (i, u) in out.iter_mut().enumerate() {
        u.rank = i as u64 + 1;
        u.driver = if u.exceedances_per_year > 0.0 {
            "exceedance".into()
        } else if u.life_consumed > 0.0 {
            "fatigue".into()
        } else {
            "none".into()
        };
    }
    Ok(out)
}

/// Writes `fleet.parquet`.
pub fn write(path: &Path, r: &[UnitRisk]) -> Result<()> {
    let f = |g: fn(&UnitRisk) -> f64| r.iter().map(g).collect::<Vec<f64>>();
    let s = |g: fn(&UnitRisk) -> &str| r.iter().map(g).collect::<Vec<&str>>();
    let mut t = Columns::new(r.len());
    t.push("rank", r.iter().map(|u| u.rank).collect::<Vec<u64>>())
        .push("unit_id", s(|u| &u.unit_id))
        .push("scenario", s(|u| &u.scenario))
        .push("placement", s(|u| &u.placement))
        .push("samples", r.iter().map(|u| u.samples).collect::<Vec<u64>>())
        .push(
            "excluded",
            r.iter().map(|u| u.excluded).collect::<Vec<u64>>(),
        )
        .push("starts_per_year", f(|u| u.starts_per_year))
        .push("years_in_service", f(|u| u.years_in_service))
        .push("threshold_pct", f(|u| u.threshold_pct))
        .push(
            "coupling_torque_median_pct",
            f(|u| u.coupling_torque_median_pct),
        )
        .push("coupling_torque_p95_pct", f(|u| u.coupling_torque_p95_pct))
        .push("p_exceed", f(|u| u.p_exceed))
        .push("p_exceed_lo", f(|u| u.p_exceed_lo))
        .push("p_exceed_hi", f(|u| u.p_exceed_hi))
        .push("exceedances_per_year", f(|u| u.exceedances_per_year))
        .push("exceedances_per_year_lo", f(|u| u.exceedances_per_year_lo))
        .push("exceedances_per_year_hi", f(|u| u.exceedances_per_year_hi))
        .push("damage_per_start_mean", f(|u| u.damage_per_start_mean))
        .push("life_consumed", f(|u| u.life_consumed))
        .push(
            "remaining_life_years",
            r.iter()
                .map(|u| u.remaining_life_years)
                .collect::<Vec<Option<f64>>>(),
        )
        .push("p_no_pullin", f(|u| u.p_no_pullin))
        .push("driver", s(|u| &u.driver));
    t.write(path)
}
