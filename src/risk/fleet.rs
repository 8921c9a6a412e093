//! Fleet risk: one Monte-Carlo study per unit of a fleet, all units in one backend batch, and
//! a ranking of which units to look at first.
//!
//! The fleet file (CSV, or Parquet with the same columns) has one row per unit:
//! `unit_id`, `scenario` (a preset or a scenario file, relative to the fleet file), and
//! optionally `starts_per_year` (default 12), `years_in_service` (0), `coupling_rating_pct`
//! (the coupling's peak torque rating, % of motor rated torque; default the scenario's
//! `limits.coupling_peak_torque_pct`), `service_factor` (1), `samples` (1000), and the main
//! coupling's catalogue ratings `nominal_torque_nm`, `max_torque_nm`, `vibratory_torque_nm`,
//! `overload_torque_nm` (N m on its own shaft; default the scenario's, `[coupling]` or the
//! main `[[train.element]]`). Every column whose name contains a `.` is a nominal override of
//! that scenario key for the unit (empty: none), e.g. `coupling.rubber_stiffness_scale` for a
//! hardened rubber or `absorber.compressor.stiffness_scale` for an aged ring. The unit's
//! tolerances are its scenario's `[study]`, or the default tolerances of
//! [`super::default_tolerances`].
//!
//! Decisions where the issue is silent:
//! - The ranking's exceedance is the start-up peak total torque of the main coupling against
//!   `T_Kmax` where the unit has one (the rating columns override the main coupling's keys, so
//!   the unit's scenario carries them), and the old `coupling_rating_pct x service_factor`
//!   against `max_coupling_torque_pct` where it has none; the `limit` column says which was
//!   applied. With `T_Kmax` the service factor applies to the steady torque against `T_KN`
//!   only (API 671), never to the peak, so a unit with a `service_factor` other than 1 and
//!   `T_Kmax` must state `T_KN` too.
//! - The other ratings of the main coupling are reported beside the ranking, per start:
//!   `p_overload` (peak above `T_KOL`), `p_vibratory` (a rainflow amplitude above `T_KW`) with
//!   the mean share of cycles above it, `p_nominal` (steady torque x SF above `T_KN`) and, for
//!   a unit on a drive (`[drive]`), `p_steady_vibratory` (the worst steady vibratory torque over
//!   the drive's operating range above `T_KW`, over the unit's tolerances), each with its
//!   Clopper-Pearson upper 95 % bound; null where the rating is not given.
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
use crate::study::table::Table;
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
    /// Threshold of the peak coupling torque [% rated] (`T_Kmax` as % of rated on the main
    /// coupling's shaft, or rating x service factor).
    pub threshold_pct: f64,
    /// Which limit the ranking applies (`T_Kmax` or `coupling_rating_pct x service_factor`).
    pub limit: String,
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
    // The design reader (CSV or Parquet, repeated columns refused), with the identifier and
    // the scenario kept as text; every cell then as text, parsed per column below.
    let df = Table::read_design_text(path, &["unit_id", "scenario"])?;
    let header = df.column_names();
    let cols: Vec<Vec<String>> = header
        .iter()
        .map(|h| df.to_strings(h))
        .collect::<Result<_>>()?;
    let records: Vec<Vec<String>> = (0..df.height())
        .map(|r| cols.iter().map(|c| c[r].clone()).collect())
        .collect();
    let known = [
        "unit_id",
        "scenario",
        "starts_per_year",
        "years_in_service",
        "coupling_rating_pct",
        "service_factor",
        "samples",
        "nominal_torque_nm",
        "max_torque_nm",
        "vibratory_torque_nm",
        "overload_torque_nm",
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
        // The rating columns as overrides of the main coupling's keys.
        let main_prefix = {
            let t = scenario.resolve()?;
            if scenario.is_general() {
                format!("train.element.{}", t.elements[t.main_coupling].name)
            } else {
                "coupling".to_string()
            }
        };
        let mut rating_cols: Vec<(String, &str, &str)> = RATING_COLUMNS
            .iter()
            .filter_map(|c| {
                get(c)
                    .filter(|v| !v.is_empty())
                    .map(|v| (format!("{main_prefix}.{c}"), *c, v))
            })
            .collect();
        let sf_col = get("service_factor").filter(|v| !v.is_empty());
        let rated_max = rating_cols.iter().any(|c| c.1 == "max_torque_nm")
            || main_rating(&scenario, |r| r.max_torque_nm.is_some());
        let rated_nominal = rating_cols.iter().any(|c| c.1 == "nominal_torque_nm")
            || main_rating(&scenario, |r| r.nominal_torque_nm.is_some());
        if let (true, Some(v)) = (rated_max, sf_col) {
            if rated_nominal {
                rating_cols.push((format!("{main_prefix}.service_factor"), "service_factor", v));
            } else if v.parse::<f64>() != Ok(1.0) {
                return Err(field_err(
                    &file,
                    row,
                    &id,
                    "service_factor",
                    v,
                    "empty or 1 for a unit rated by max_torque_nm without nominal_torque_nm (the service factor applies to the steady torque against T_KN, not to the peak)",
                ));
            }
        }
        let mut overrides: Vec<(&str, &str)> = header
            .iter()
            .enumerate()
            .map(|(i, h)| (h.as_str(), rec.get(i).map(String::as_str).unwrap_or("")))
            .filter(|(h, v)| h.contains('.') && !v.is_empty())
            .collect();
        overrides.extend(rating_cols.iter().map(|(k, _, v)| (k.as_str(), *v)));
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
        let t = scenario.resolve()?;
        let main = &t.elements[t.main_coupling];
        let (threshold_pct, limit) = match main.ratings.max_torque_nm {
            Some(tk) => (
                100.0 * tk * t.element_ratio(t.main_coupling) / t.motor.rated_torque_nm(),
                format!("T_Kmax {tk} N m (elem_{}_max_torque_nm)", main.name),
            ),
            None => {
                let rating = num(
                    "coupling_rating_pct",
                    scenario
                        .limits
                        .as_ref()
                        .and_then(|l| l.coupling_peak_torque_pct),
                    1e-9,
                    "a rating > 0 [% rated torque] (or limits.coupling_peak_torque_pct, or max_torque_nm, in the scenario)",
                )?;
                let sf = num("service_factor", Some(1.0), 1e-9, "a number > 0")?;
                (
                    rating * sf,
                    format!("coupling_rating_pct {rating} x service_factor {sf} (max_coupling_torque_pct)"),
                )
            }
        };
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
            threshold_pct,
            limit,
            samples: samples as u64,
        });
    }
    if units.is_empty() {
        return Err(invalid(&file, "no units", "at least one row"));
    }
    Ok(units)
}

/// The rating columns of a fleet file (the main coupling's catalogue keys).
const RATING_COLUMNS: [&str; 4] = [
    "nominal_torque_nm",
    "max_torque_nm",
    "vibratory_torque_nm",
    "overload_torque_nm",
];

/// Whether the main coupling of `s` (as it resolves) has a rating `has`.
fn main_rating(s: &Scenario, has: impl Fn(&crate::model::Ratings) -> bool) -> bool {
    s.resolve()
        .is_ok_and(|t| has(&t.elements[t.main_coupling].ratings))
}

/// The starts that exceed the main coupling's rating limit `name` (a suffix of
/// [`crate::study::rating_limits`]) and the starts compared, `(k, n)` (`None`: the unit has
/// no such rating).
fn rating_count(study: &Study, rows: &[crate::study::Row], name: &str) -> Option<(u64, u64)> {
    let t = study.scenario.resolve().ok()?;
    let full = format!("elem_{}_{name}", t.elements[t.main_coupling].name);
    let (_, column, _, value) = study.limits.named.iter().find(|l| l.0 == full)?;
    let limit = super::reliability::Limit::parse(&format!("{column}>{value}"), study).ok()?;
    let xs: Vec<f64> = rows
        .iter()
        .map(|r| limit.of(r))
        .filter(|v| !v.is_nan())
        .collect();
    let k = xs.iter().filter(|&&v| v > *value).count() as u64;
    Some((k, xs.len() as u64))
}

/// `(k / n, upper 95 % bound)`.
fn p_hi((k, n): (u64, u64)) -> (f64, f64) {
    let p = if n > 0 { k as f64 / n as f64 } else { f64::NAN };
    (p, clopper_pearson(k, n).1)
}

crate::table_rows! {
/// The risk of one unit: a row of `fleet.parquet` (the column names are the fields').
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
    /// The limit applied.
    pub limit: String,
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
    /// P(peak above `T_KOL`) per start (null: no overload rating).
    pub p_overload: Option<f64>,
    /// Its upper 95 % bound.
    pub p_overload_hi: Option<f64>,
    /// P(a rainflow amplitude above `T_KW`) per start (null: no vibratory rating).
    pub p_vibratory: Option<f64>,
    /// Its upper 95 % bound.
    pub p_vibratory_hi: Option<f64>,
    /// Mean share of the rainflow cycles above `T_KW`.
    pub vibratory_share_mean: Option<f64>,
    /// A unit on a drive (`[drive]`): P(the worst steady vibratory torque over the drive's
    /// operating range above `T_KW`) over the tolerances (null: no drive or no vibratory
    /// rating).
    pub p_steady_vibratory: Option<f64>,
    /// Its upper 95 % bound.
    pub p_steady_vibratory_hi: Option<f64>,
    /// P(steady torque x SF above `T_KN`) per start (null: no nominal rating).
    pub p_nominal: Option<f64>,
    /// Its upper 95 % bound.
    pub p_nominal_hi: Option<f64>,
    /// What ranks the unit: `exceedance` or `fatigue` (or `none`).
    pub driver: String,
}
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
        .zip(&studies)
        .map(|((u, rows), study)| {
            let mut tc: Vec<f64> = rows
                .iter()
                .map(|r| metric_f64(r, "max_coupling_torque_pct"))
                .filter(|v| v.is_finite())
                .collect();
            tc.sort_by(f64::total_cmp);
            // T_Kmax: the exact comparison in N m on the coupling's own shaft.
            let (k, n) = rating_count(study, rows, "max_torque_rating").unwrap_or((
                tc.iter().filter(|&&v| v > u.threshold_pct).count() as u64,
                tc.len() as u64,
            ));
            let overload = rating_count(study, rows, "overload_torque_rating").map(p_hi);
            let vibratory = rating_count(study, rows, "vibratory_torque_rating").map(p_hi);
            let nominal = rating_count(study, rows, "nominal_torque_rating").map(p_hi);
            let steady = rating_count(study, rows, "steady_vibratory_rating").map(p_hi);
            let share = vibratory.and_then(|_| {
                let t = study.scenario.resolve().ok()?;
                let c = format!("elem_{}_vibratory_share", t.elements[t.main_coupling].name);
                let col = study.columns.iter().find(|x| x.name == c)?;
                let xs: Vec<f64> = rows
                    .iter()
                    .filter_map(|r| match &r.outcome {
                        Some(o) if r.status == "ok" => Some(col.value(o).f64()),
                        _ => None,
                    })
                    .filter(|v| !v.is_nan())
                    .collect();
                Some(xs.iter().sum::<f64>() / xs.len().max(1) as f64)
            });
            let dmg: Vec<f64> = rows
                .iter()
                .map(|r| metric_f64(r, "fatigue_damage"))
                .filter(|v| v.is_finite())
                .collect();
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
                limit: u.limit.clone(),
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
                p_overload: overload.map(|x| x.0),
                p_overload_hi: overload.map(|x| x.1),
                p_vibratory: vibratory.map(|x| x.0),
                p_vibratory_hi: vibratory.map(|x| x.1),
                vibratory_share_mean: share,
                p_steady_vibratory: steady.map(|x| x.0),
                p_steady_vibratory_hi: steady.map(|x| x.1),
                p_nominal: nominal.map(|x| x.0),
                p_nominal_hi: nominal.map(|x| x.1),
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
    UnitRisk::write_rows(path, r)
}

/// A fleet run written to its folder: what `torsim fleet` prints and the Python package's
/// `fleet` returns.
#[derive(Clone, Debug, Serialize)]
pub struct Written {
    /// The folder.
    pub out: String,
    /// The backend in words.
    pub backend: String,
    /// Wall time of the run [s].
    pub wall_s: f64,
    /// Start-ups run (every unit's samples, one batch).
    pub startups: usize,
    /// The units, ranked.
    pub units: Vec<UnitRisk>,
    /// Warnings for the user (units whose samples did not all reach pull-in).
    pub warnings: Vec<String>,
}

/// Runs the fleet's `units` ([`read`]) on `backend` ([`run`]) and writes `out/fleet.parquet`.
pub fn run_to_folder(
    units: &[Unit],
    backend: &dyn Backend,
    out: &Path,
    progress: &mut dyn FnMut(usize),
) -> Result<Written> {
    let startups = units.iter().map(|u| u.samples as usize).sum();
    let t0 = std::time::Instant::now();
    let risk = run(units, backend, progress)?;
    let wall_s = t0.elapsed().as_secs_f64();
    write(&out.join(crate::study::folder::FLEET), &risk)?;
    let warnings = risk
        .iter()
        .filter(|u| {
            u.p_no_pullin > 0.0
                && units
                    .iter()
                    .find(|x| x.id == u.unit_id)
                    .is_none_or(|x| crate::study::ends_at_pullin(&x.scenario))
        })
        .map(|u| {
            crate::study::no_pullin_warning(&format!(
                "unit {}: {:.1} % of the samples",
                u.unit_id,
                u.p_no_pullin * 100.0
            ))
        })
        .collect();
    Ok(Written {
        out: out.display().to_string(),
        backend: backend.describe(),
        wall_s,
        startups,
        units: risk,
        warnings,
    })
}
