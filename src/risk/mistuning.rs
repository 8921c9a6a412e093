//! The absorber-mistuning map: the rings' stiffness scale (frequency detuning) against their
//! damping scale on a grid, each cell a small Monte-Carlo of the machine's other tolerances,
//! against the no-absorber train under the same tolerances.
//!
//! Decisions where the issue is silent:
//! - Every cell and the baseline use the same sample points (common random numbers), so a
//!   difference between cells is the detuning's, not sampling noise.
//! - The swept scales are the common `absorber.stiffness_scale` / `absorber.damping_scale`
//!   (both rings of a dual absorber move together: one supplier, one rubber batch); per-ring
//!   scales of the scenario stay as they are. Tolerances that vary absorber keys are dropped
//!   from the cells' Monte-Carlo.
//! - "Beats the no-absorber train" means a lower p95 of the peak coupling torque. The band is
//!   the contiguous range of stiffness scales around the design (1.0) on the design-damping row
//!   (scale 1) where that holds, with its edges interpolated linearly between grid points; the
//!   frequency detuning is `sqrt(stiffness scale) - 1`. A ring of a quarter of the modal inertia
//!   shifts the train's frequencies and adds damping even far off tune, so that band is wide;
//!   the map also reports the tighter band where the ring keeps at least half of its design
//!   reduction of the p95, which is the one that tells a well-tolerated design from a fragile
//!   one.

use super::{metric_f64, study_for};
use crate::backend::Backend;
use crate::error::{invalid, Result};
use crate::scenario::Scenario;
use crate::study::folder::{MISTUNING, MISTUNING_JSON, MISTUNING_PNG};
use crate::study::stats::{clopper_pearson, quantile_sorted};
use crate::study::table::Columns;
use crate::study::{run_many, Job, Row, Study, UnitPoint};
use serde::Serialize;
use std::path::Path;

/// Grid and sample size of a map.
#[derive(Clone, Debug)]
pub struct Options {
    /// Stiffness scales (ascending).
    pub stiffness_scales: Vec<f64>,
    /// Damping scales (ascending).
    pub damping_scales: Vec<f64>,
    /// Samples per cell.
    pub samples_per_cell: u64,
    /// The rings detuned (by name); empty: every ring, through the common `[absorber]`
    /// scales.
    pub rings: Vec<String>,
}

impl Options {
    /// `n_k` stiffness scales evenly in `[k_lo, k_hi]` and `n_c` damping scales evenly in log
    /// between `c_lo` and `c_hi`.
    pub fn grid(k: (f64, f64, usize), c: (f64, f64, usize), samples_per_cell: u64) -> Result<Self> {
        let ok = |name: &str, lo: f64, hi: f64, n: usize| -> Result<()> {
            if lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi && (2..=101).contains(&n) {
                Ok(())
            } else {
                Err(invalid(
                    name,
                    format!("{lo},{hi} with {n} points"),
                    "0 < lo < hi and 2 to 101 points",
                ))
            }
        };
        ok("--k-range", k.0, k.1, k.2)?;
        ok("--c-range", c.0, c.1, c.2)?;
        if samples_per_cell == 0 || samples_per_cell > 100_000 {
            return Err(invalid(
                "--samples-per-cell",
                samples_per_cell,
                "1 to 100000",
            ));
        }
        Ok(Self {
            stiffness_scales: (0..k.2)
                .map(|i| k.0 + (k.1 - k.0) * i as f64 / (k.2 - 1) as f64)
                .collect(),
            damping_scales: (0..c.2)
                .map(|i| (c.0.ln() + (c.1.ln() - c.0.ln()) * i as f64 / (c.2 - 1) as f64).exp())
                .collect(),
            samples_per_cell,
            rings: vec![],
        })
    }

    /// The same grid detuning only the rings named in `rings` (`"all"`: every ring).
    pub fn with_rings(mut self, rings: &str) -> Self {
        self.rings = if rings.trim() == "all" {
            vec![]
        } else {
            rings.split(',').map(|r| r.trim().to_string()).collect()
        };
        self
    }
}

/// Statistics of one metric over a cell's samples.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Stat {
    /// Median.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
    /// P(metric > limit) with its Clopper-Pearson interval (null without a limit).
    pub p_exceed: Option<(f64, f64, f64)>,
}

/// One cell (or the baseline).
#[derive(Clone, Debug, Serialize)]
pub struct Cell {
    /// Stiffness scale (null for the baseline).
    pub stiffness_scale: Option<f64>,
    /// Damping scale.
    pub damping_scale: Option<f64>,
    /// Samples with status ok.
    pub count: u64,
    /// Samples excluded.
    pub excluded: u64,
    /// Peak coupling torque [% rated].
    pub coupling_torque: Stat,
    /// Peak-to-peak coupling deflection [deg].
    pub pp_deflection: Stat,
}

/// A finished map.
#[derive(Clone, Debug, Serialize)]
pub struct Map {
    /// Scenario name.
    pub scenario: String,
    /// Ring placement.
    pub placement: String,
    /// The rings detuned (`all`, or names joined by `+`).
    pub detuned_rings: String,
    /// Cells, stiffness-major.
    pub cells: Vec<Cell>,
    /// The no-absorber train under the same tolerances.
    pub baseline: Cell,
    /// Stiffness scales of the grid.
    pub stiffness_scales: Vec<f64>,
    /// Damping scales of the grid.
    pub damping_scales: Vec<f64>,
    /// Stiffness-scale band (lo, hi) at design damping where the absorber beats the baseline
    /// at p95; null when even the design point does not.
    pub band_stiffness_scale: Option<(f64, f64)>,
    /// The same band as frequency detuning [%].
    pub band_frequency_detuning_pct: Option<(f64, f64)>,
    /// Whether the band reaches the grid's edge on that side (the true band is wider).
    pub band_open: (bool, bool),
    /// p95 at the design cell (stiffness and damping scale 1, or the nearest grid point).
    pub design_p95: f64,
    /// Stiffness-scale band at design damping where the absorber keeps at least half of its
    /// design reduction of the p95 (p95 <= baseline - (baseline - design) / 2).
    pub half_benefit_stiffness_scale: Option<(f64, f64)>,
    /// The same band as frequency detuning [%].
    pub half_benefit_frequency_detuning_pct: Option<(f64, f64)>,
    /// Whether that band reaches the grid's edge on that side.
    pub half_benefit_open: (bool, bool),
    /// Samples (all cells and the baseline) that did not reach pull-in by `t_end`.
    pub no_pullin: u64,
}

impl Map {
    /// The cell nearest the design point (stiffness scale 1, damping scale 1): the smallest
    /// `|k - 1| + |ln c|`, the first of equals.
    pub fn design_cell(&self) -> &Cell {
        let d = |c: &Cell| {
            (c.stiffness_scale.unwrap_or(0.0) - 1.0).abs()
                + (c.damping_scale.unwrap_or(0.0).ln()).abs()
        };
        self.cells
            .iter()
            .min_by(|a, b| d(a).total_cmp(&d(b)))
            .expect("a map has cells")
    }

    /// The content of `mistuning.json`: the map without its cells (they are in
    /// `mistuning.parquet`), with the backend, the wall time [s] and the samples per cell.
    pub fn meta(&self, backend: &str, wall_s: f64, samples_per_cell: u64) -> serde_json::Value {
        let mut meta = serde_json::to_value(self).expect("a map is plain data");
        meta["backend"] = serde_json::json!(backend);
        meta["wall_s"] = serde_json::json!(wall_s);
        meta["samples_per_cell"] = serde_json::json!(samples_per_cell);
        if let Some(o) = meta.as_object_mut() {
            o.remove("cells");
        }
        meta
    }
}

/// Writes `DIR/mistuning.parquet` (see [`write`]) and `DIR/mistuning.json` (`meta`, see
/// [`Map::meta`]).
pub fn write_files(dir: &Path, m: &Map, meta: &serde_json::Value) -> Result<()> {
    write(&dir.join(MISTUNING), m)?;
    crate::io::write_atomic(
        &dir.join(MISTUNING_JSON),
        (serde_json::to_string_pretty(meta).expect("json") + "\n").as_bytes(),
    )
}

fn stat(rows: &[Row], key: &str, limit: Option<f64>) -> (Stat, u64) {
    let mut x: Vec<f64> = rows
        .iter()
        .map(|r| metric_f64(r, key))
        .filter(|v| v.is_finite())
        .collect();
    x.sort_by(f64::total_cmp);
    let n = x.len() as u64;
    let p_exceed = limit.map(|l| {
        let k = x.iter().filter(|&&v| v > l).count() as u64;
        let (lo, hi) = clopper_pearson(k, n);
        (k as f64 / n.max(1) as f64, lo, hi)
    });
    (
        Stat {
            median: quantile_sorted(&x, 0.5),
            p95: quantile_sorted(&x, 0.95),
            p_exceed,
        },
        n,
    )
}

fn cell(rows: &[Row], k: Option<f64>, c: Option<f64>, study: &Study) -> Cell {
    let (tc, n) = stat(
        rows,
        "max_coupling_torque_pct",
        study.limits.coupling_peak_torque_pct,
    );
    let (pp, _) = stat(
        rows,
        "max_pp_deflection_deg",
        study.limits.pp_deflection_deg,
    );
    Cell {
        stiffness_scale: k,
        damping_scale: c,
        count: n,
        excluded: rows.len() as u64 - n,
        coupling_torque: tc,
        pp_deflection: pp,
    }
}

/// Runs the map of `scenario` (which must have an absorber) on `backend`.
pub fn run(
    scenario: &Scenario,
    o: &Options,
    backend: &dyn Backend,
    progress: &mut dyn FnMut(usize),
) -> Result<Map> {
    let nominal = scenario.resolve()?;
    if nominal.rings.is_empty() {
        return Err(invalid(
            "absorber.placement",
            "\"none\" (no ring)",
            "\"motor\", \"compressor\" or \"dual\" (or [[absorber.ring]] entries) for a mistuning map",
        ));
    }
    let study = study_for(scenario, Some(o.samples_per_cell), &["absorber."])?;
    let units: Vec<UnitPoint> = (0..o.samples_per_cell)
        .map(|i| (i, study.unit(i)))
        .collect();
    // The detuned scale keys: the common ones, or each named ring's own (whose nominal value
    // the detuning multiplies; the study's tolerances on absorber keys are left out above).
    let mut keys: Vec<(String, String, f64, f64)> = vec![];
    if o.rings.is_empty() {
        keys.push((
            "absorber.stiffness_scale".into(),
            "absorber.damping_scale".into(),
            scenario.absorber.stiffness_scale,
            scenario.absorber.damping_scale,
        ));
    } else {
        for name in &o.rings {
            let Some(r) = nominal.rings.iter().find(|r| r.name == *name) else {
                let names: Vec<&str> = nominal.rings.iter().map(|r| r.name.as_str()).collect();
                return Err(invalid(
                    "--rings",
                    format!("\"{name}\""),
                    &format!("\"all\" or ring names of the train ({})", names.join(", ")),
                ));
            };
            let prefix = if scenario.is_general() {
                format!("absorber.ring.{}", r.name)
            } else if r.name == "motor_ring" {
                "absorber.motor".to_string()
            } else {
                "absorber.compressor".to_string()
            };
            let (ks, cs) = if scenario.is_general() {
                let spec = scenario.absorber.ring.iter().find(|x| x.name == r.name);
                spec.map_or((1.0, 1.0), |x| (x.stiffness_scale, x.damping_scale))
            } else {
                let rs = if r.name == "motor_ring" {
                    &scenario.absorber.motor
                } else {
                    &scenario.absorber.compressor
                };
                rs.as_ref()
                    .map_or((1.0, 1.0), |x| (x.stiffness_scale, x.damping_scale))
            };
            keys.push((
                format!("{prefix}.stiffness_scale"),
                format!("{prefix}.damping_scale"),
                ks,
                cs,
            ));
        }
    }
    let mut studies: Vec<Study> = Vec::new();
    for &k in &o.stiffness_scales {
        for &c in &o.damping_scales {
            let mut st = study.clone();
            for (kk, ck, k0, c0) in &keys {
                st = st
                    .with_base(kk, toml::Value::Float(k * k0))?
                    .with_base(ck, toml::Value::Float(c * c0))?;
            }
            studies.push(st);
        }
    }
    studies.push(if scenario.is_general() {
        study.with_base("absorber.ring", toml::Value::Array(vec![]))?
    } else {
        study.with_base("absorber.placement", toml::Value::String("none".into()))?
    });
    let jobs: Vec<Job> = studies.iter().map(|s| (s, units.as_slice())).collect();
    let rows = run_many(&jobs, backend, progress)?;
    let nc = o.damping_scales.len();
    let mut cells = Vec::new();
    for (ik, &k) in o.stiffness_scales.iter().enumerate() {
        for (ic, &c) in o.damping_scales.iter().enumerate() {
            cells.push(cell(&rows[ik * nc + ic], Some(k), Some(c), &study));
        }
    }
    let baseline = cell(rows.last().expect("baseline"), None, None, &study);
    let no_pullin = rows.iter().map(|r| super::no_pullin(r).0).sum();

    // Band on the design-damping row.
    let ic = (0..nc)
        .min_by(|&a, &b| {
            (o.damping_scales[a].ln())
                .abs()
                .total_cmp(&(o.damping_scales[b].ln()).abs())
        })
        .expect("damping scales");
    let ks = &o.stiffness_scales;
    let i0 = (0..ks.len())
        .min_by(|&a, &b| (ks[a] - 1.0).abs().total_cmp(&(ks[b] - 1.0).abs()))
        .expect("grid");
    let p95: Vec<f64> = (0..ks.len())
        .map(|ik| cells[ik * nc + ic].coupling_torque.p95)
        .collect();
    let base = baseline.coupling_torque.p95;
    let design_p95 = p95[i0];
    let (band, open) = band_below(ks, &p95, i0, base);
    let (half, half_open) = band_below(ks, &p95, i0, base - 0.5 * (base - design_p95));
    Ok(Map {
        scenario: scenario.name.clone(),
        placement: placement_label(&nominal),
        detuned_rings: if o.rings.is_empty() {
            "all".into()
        } else {
            o.rings.join("+")
        },
        cells,
        baseline,
        stiffness_scales: o.stiffness_scales.clone(),
        damping_scales: o.damping_scales.clone(),
        band_stiffness_scale: band,
        band_frequency_detuning_pct: band
            .map(|(a, b)| ((a.sqrt() - 1.0) * 100.0, (b.sqrt() - 1.0) * 100.0)),
        band_open: open,
        design_p95,
        half_benefit_stiffness_scale: half,
        half_benefit_frequency_detuning_pct: half
            .map(|(a, b)| ((a.sqrt() - 1.0) * 100.0, (b.sqrt() - 1.0) * 100.0)),
        half_benefit_open: half_open,
        no_pullin,
    })
}

/// The contiguous range of `ks` around index `i0` where `p95 < level` (edges interpolated
/// linearly), and whether it reaches the grid's ends; None when `p95[i0] >= level`.
pub fn band_below(
    ks: &[f64],
    p95: &[f64],
    i0: usize,
    level: f64,
) -> (Option<(f64, f64)>, (bool, bool)) {
    let margin: Vec<f64> = p95.iter().map(|p| level - p).collect();
    if margin[i0].is_nan() || margin[i0] <= 0.0 {
        return (None, (false, false));
    }
    let (mut lo_i, mut hi_i) = (i0, i0);
    while lo_i > 0 && margin[lo_i - 1] > 0.0 {
        lo_i -= 1;
    }
    while hi_i + 1 < ks.len() && margin[hi_i + 1] > 0.0 {
        hi_i += 1;
    }
    let edge = |a: usize, b: usize| ks[a] + (ks[b] - ks[a]) * margin[a] / (margin[a] - margin[b]);
    let lo = if lo_i == 0 {
        ks[0]
    } else {
        edge(lo_i, lo_i - 1)
    };
    let hi = if hi_i + 1 == ks.len() {
        ks[ks.len() - 1]
    } else {
        edge(hi_i, hi_i + 1)
    };
    (Some((lo, hi)), (lo_i == 0, hi_i + 1 == ks.len()))
}

/// Writes `mistuning.parquet` (one row per cell, then the baseline with null scales).
pub fn write(path: &Path, m: &Map) -> Result<()> {
    let all: Vec<&Cell> = m.cells.iter().chain(std::iter::once(&m.baseline)).collect();
    let f = |g: fn(&Cell) -> Option<f64>| all.iter().map(|c| g(c)).collect::<Vec<Option<f64>>>();
    let mut t = Columns::new(all.len());
    t.push(
        "kind",
        all.iter()
            .map(|c| {
                if c.stiffness_scale.is_some() {
                    "cell"
                } else {
                    "no_absorber"
                }
            })
            .collect::<Vec<_>>(),
    )
    .push("stiffness_scale", f(|c| c.stiffness_scale))
    .push("damping_scale", f(|c| c.damping_scale))
    .push(
        "frequency_detuning_pct",
        f(|c| c.stiffness_scale.map(|k| (k.sqrt() - 1.0) * 100.0)),
    )
    .push("count", all.iter().map(|c| c.count).collect::<Vec<u64>>())
    .push(
        "excluded",
        all.iter().map(|c| c.excluded).collect::<Vec<u64>>(),
    );
    for (name, g) in [
        (
            "coupling_torque_pct",
            (|c: &Cell| c.coupling_torque) as fn(&Cell) -> Stat,
        ),
        ("pp_deflection_deg", |c: &Cell| c.pp_deflection),
    ] {
        t.push(
            format!("{name}_median"),
            all.iter().map(|c| g(c).median).collect::<Vec<f64>>(),
        );
        t.push(
            format!("{name}_p95"),
            all.iter().map(|c| g(c).p95).collect::<Vec<f64>>(),
        );
        t.push(
            format!("{name}_p_exceed"),
            all.iter()
                .map(|c| g(c).p_exceed.map(|p| p.0))
                .collect::<Vec<_>>(),
        );
        t.push(
            format!("{name}_p_exceed_lo"),
            all.iter()
                .map(|c| g(c).p_exceed.map(|p| p.1))
                .collect::<Vec<_>>(),
        );
        t.push(
            format!("{name}_p_exceed_hi"),
            all.iter()
                .map(|c| g(c).p_exceed.map(|p| p.2))
                .collect::<Vec<_>>(),
        );
    }
    let base = m.baseline.coupling_torque.p95;
    t.push(
        "beats_no_absorber_p95",
        all.iter()
            .map(|c| c.stiffness_scale.map(|_| c.coupling_torque.p95 < base))
            .collect::<Vec<Option<bool>>>(),
    );
    t.write(path)
}

/// The shorthand's placement word, or the ring names of a general train.
pub fn placement_label(t: &crate::model::Train) -> String {
    match t.placement {
        Some(p) => format!("{p:?}").to_lowercase(),
        None => t
            .rings
            .iter()
            .map(|r| r.name.as_str())
            .collect::<Vec<_>>()
            .join("+"),
    }
}

/// Sets the limits a map reports exceedance probabilities against (`None`: the scenario's
/// own `[limits]`): the peak coupling torque [% rated] and the peak-to-peak coupling
/// deflection [deg], each a finite number > 0.
pub fn set_limits(
    s: &mut Scenario,
    coupling_limit_pct: Option<f64>,
    pp_limit_deg: Option<f64>,
) -> Result<()> {
    let l = s.limits.get_or_insert_with(Default::default);
    for (name, v, slot) in [
        (
            "coupling_limit_pct",
            coupling_limit_pct,
            &mut l.coupling_peak_torque_pct,
        ),
        ("pp_limit_deg", pp_limit_deg, &mut l.pp_deflection_deg),
    ] {
        if let Some(v) = v {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(name, v, "a finite number > 0"));
            }
            *slot = Some(v);
        }
    }
    Ok(())
}

/// A map written to its folder: what `torsim mistuning` prints and the Python package's
/// `mistuning` returns.
#[derive(Clone, Debug)]
pub struct Written {
    /// The map.
    pub map: Map,
    /// The content of `mistuning.json` ([`Map::meta`]; `torsim mistuning --json`).
    pub meta: serde_json::Value,
    /// The files written, in `out`.
    pub files: Vec<&'static str>,
    /// Warnings for the user ([`crate::study::no_pullin_warning`]).
    pub warnings: Vec<String>,
}

/// Runs the map of `scenario` ([`run`]) and writes its folder `out`: `mistuning.parquet`,
/// `mistuning.json` and the heat map `mistuning.png`.
pub fn run_to_folder(
    scenario: &Scenario,
    o: &Options,
    backend: &dyn Backend,
    out: &Path,
    progress: &mut dyn FnMut(usize),
) -> Result<Written> {
    let t0 = std::time::Instant::now();
    let map = run(scenario, o, backend, progress)?;
    let wall = t0.elapsed().as_secs_f64();
    let meta = map.meta(&backend.describe(), wall, o.samples_per_cell);
    write_files(out, &map, &meta)?;
    crate::report::study::mistuning_png(out, &out.join(MISTUNING_PNG), &meta)?;
    let mut warnings = vec![];
    if map.no_pullin > 0 && crate::study::ends_at_pullin(scenario) {
        warnings.push(crate::study::no_pullin_warning(&format!(
            "{} samples",
            map.no_pullin
        )));
    }
    Ok(Written {
        map,
        meta,
        files: vec![MISTUNING, MISTUNING_JSON, MISTUNING_PNG],
        warnings,
    })
}
