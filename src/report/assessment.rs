//! The start-up assessment page of `torsim report` (one per study folder, i.e. per scenario):
//! `<name>_assessment.md`, one table a reviewer can sign, and its charts.
//!
//! Every row is one check of one element against one allowable, read from the study's
//! `summary.parquet` and `exceedance.parquet` (nothing is recomputed from assumptions):
//!
//! | check | result | allowable |
//! |---|---|---|
//! | peak torque | p99 of `elem_NAME_max_torque_nm` (its upper 95 % bound) | `T_Kmax`, and `[limits]`' % rating |
//! | overload | the same p99 | `T_KOL` |
//! | vibratory torque | p99 of the largest rainflow amplitude, the mean share of cycles above `T_KW` | `T_KW` |
//! | steady torque x SF | the largest steady torque at synchronism x the service factor | `T_KN` |
//! | fatigue | allowable starts `1 / D` at the p99 damage per start (upper bound) | `required_starts` |
//! | separation | p01 of the smallest separation margin (lower bound) | 10 % (API 617) |
//! | ring deflection | p99 of the ring's peak deflection | `[limits]` |
//! | event peak torque | p99 of `event_EV_elem_NAME_max_torque_nm`, the element's peak in electrical event `EV`'s window (upper bound) | `T_Kmax`, `T_KOL` |
//! | rare event | `P_f` per start of a `torsim reliability` folder of the same scenario | - |
//!
//! Decisions where the issue is silent:
//! - **Acceptance quantile**: a check passes when the p99 over the study's tolerances (one
//!   start in a hundred), taken at the upper end of its 95 % order-statistic interval, is
//!   within the allowable; the separation margin uses the p01 at its lower end. The
//!   probability per start beside it is the study's exceedance (Clopper-Pearson 95 %), and
//!   per year it is the expected number of exceedances at `starts_per_year`
//!   (`torsim report --starts-per-year`, default 12, the fleet's default). A study too small
//!   for the p99's interval (fewer than about 300 samples) gives no verdict ("-").
//! - **Allowable starts** (Miner): `1 / D` at the p99 damage per start (its upper bound),
//!   per element with an S-N curve; the smallest is marked as governing. With
//!   `required_starts` it passes when the allowable is at least that.
//! - The steady torque check uses the largest steady torque over the samples (it moves only
//!   with the load scale) times the element's service factor.
//! - **`T_KW` in a start-up**: `T_KW` is a coupling's permissible *continuous* vibratory
//!   amplitude; a start-up passes its resonance in a few cycles, which DIN 740-2 judges by
//!   `T_Kmax` (the peak-torque row). So a start-up amplitude above `T_KW` is not a failure by
//!   itself where a `T_Kmax` row exists: its verdict reads "note" and the row states the
//!   share of cycles above `T_KW` (the rubber's heating and fatigue are the damage rows'
//!   business); without a `T_Kmax` it fails.
//! - A ring's probability per start is counted from the samples for that ring (the study's
//!   `absorber_deflection_deg` exceedance is of either ring).

use super::charts::exceedance_png;
use crate::error::{invalid, Result};
use crate::io::write_atomic;
use crate::model::Train;
use crate::scenario::Scenario;
use crate::study::folder::{Folder, MANIFEST};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The acceptance quantile of the checks (module docs).
pub const ACCEPT_QUANTILE: &str = "p99";

/// A verdict.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Within the allowable.
    Pass,
    /// Beyond it.
    Fail,
    /// No allowable, or too few samples for the interval.
    None,
    /// Beyond a continuous rating in a transient that another row judges (module docs).
    Note,
}

impl Verdict {
    fn text(self) -> &'static str {
        match self {
            Verdict::Pass => "**pass**",
            Verdict::Fail => "**FAIL**",
            Verdict::None => "-",
            Verdict::Note => "note: transient, see T_Kmax",
        }
    }

    fn of(ok: Option<bool>) -> Self {
        match ok {
            Some(true) => Verdict::Pass,
            Some(false) => Verdict::Fail,
            None => Verdict::None,
        }
    }
}

/// One row of the assessment table.
#[derive(Clone, Debug)]
pub struct Check {
    /// Element, ring or `train`.
    pub item: String,
    /// What is checked.
    pub check: String,
    /// The result (with its interval).
    pub result: String,
    /// The allowable.
    pub allowable: String,
    /// Probability per start (with its interval), where one applies.
    pub per_start: String,
    /// Per year at the starts per year.
    pub per_year: String,
    /// The verdict.
    pub verdict: Verdict,
}

/// A study's `summary.parquet`, by quantity.
struct Summary {
    names: Vec<String>,
    cols: std::collections::HashMap<String, Vec<Option<f64>>>,
}

impl Summary {
    fn read(dir: &Path) -> Result<Self> {
        let t = Folder::new(dir).summary()?;
        let names = t.str("quantity")?;
        let mut cols = std::collections::HashMap::new();
        for c in [
            "count", "mean", "max", "p01", "p01_lo", "p50", "p99", "p99_hi",
        ] {
            cols.insert(c.to_string(), t.f64(c)?);
        }
        Ok(Self { names, cols })
    }

    fn get(&self, quantity: &str, stat: &str) -> Option<f64> {
        let i = self.names.iter().position(|n| n == quantity)?;
        if self.cols["count"][i].unwrap_or(0.0) == 0.0 {
            return None;
        }
        self.cols[stat][i].filter(|x| x.is_finite())
    }
}

/// A study's exceedance rows ([`crate::study::folder::Exceedance`]), by limit name.
struct Exceedances(Vec<crate::study::Exceedance>);

impl Exceedances {
    fn read(dir: &Path) -> Result<Self> {
        crate::study::folder::Folder::new(dir)
            .exceedance()
            .map(Self)
    }

    /// `(probability, lo, hi)` of limit `name`.
    fn get(&self, name: &str) -> Option<(f64, f64, f64)> {
        self.0
            .iter()
            .find(|e| e.limit == name)
            .map(|e| (e.probability, e.probability_lo, e.probability_hi))
    }
}

fn num(x: f64) -> String {
    if x.fract() == 0.0 && x.abs() < 1e6 {
        format!("{x:.0}")
    } else if x != 0.0 && (x.abs() < 1e-3 || x.abs() >= 1e6) {
        format!("{x:.3e}")
    } else if x.abs() >= 100.0 {
        format!("{x:.0}")
    } else {
        format!("{x:.3}")
    }
}

fn prob(p: Option<(f64, f64, f64)>) -> String {
    match p {
        Some((p, lo, hi)) if p.is_finite() => {
            format!("{} [{} to {}]", num(p), num(lo), num(hi))
        }
        _ => "-".into(),
    }
}

fn per_year(p: Option<(f64, f64, f64)>, n: f64) -> String {
    match p {
        Some((p, _, hi)) if p.is_finite() => format!("{} (<= {})", num(p * n), num(hi * n)),
        _ => "-".into(),
    }
}

/// The p99 of `q` with its upper bound, as text, and the value the verdict uses (the bound).
fn p99(s: &Summary, q: &str, unit: &str) -> (String, Option<f64>) {
    match (s.get(q, "p99"), s.get(q, "p99_hi")) {
        (Some(v), Some(hi)) => (format!("{} {unit} (<= {})", num(v), num(hi)), Some(hi)),
        (Some(v), None) => (
            format!("{} {unit} (interval: too few samples)", num(v)),
            None,
        ),
        _ => ("-".into(), None),
    }
}

/// The checks of the study in `dir` (module docs).
pub fn checks(
    dir: &Path,
    reliability: &[serde_json::Value],
    starts_per_year: f64,
) -> Result<(Scenario, Train, Vec<Check>)> {
    let m = Folder::new(dir)
        .manifest()
        .map_err(|_| invalid("report", dir.display(), "a study folder with manifest.json"))?;
    let scenario = Scenario::from_toml_str(&m.scenario_toml, MANIFEST)?;
    let train = scenario.resolve()?;
    let s = Summary::read(dir)?;
    let ex = Exceedances::read(dir)?;
    let limits = scenario.limits.clone().unwrap_or_default();
    let n_y = starts_per_year;
    let mut out = vec![];
    let row = |item: &str,
               check: &str,
               result: String,
               allowable: String,
               p: Option<(f64, f64, f64)>,
               verdict: Verdict| Check {
        item: item.to_string(),
        check: check.to_string(),
        result,
        allowable,
        per_start: prob(p),
        per_year: per_year(p, n_y),
        verdict,
    };
    let main = train.main_coupling;
    let mut fatigue: Vec<(usize, f64)> = vec![];
    for (e, el) in train.elements.iter().enumerate() {
        let n = &el.name;
        let r = &el.ratings;
        let col = |k: &str| format!("elem_{n}_{k}");
        let label = if e == main {
            format!("`{n}` (main)")
        } else {
            format!("`{n}`")
        };
        // Peak torque: T_Kmax, else a % rating of [limits].
        let pct_rating = if e == main {
            limits
                .coupling_peak_torque_pct
                .map(|v| (v, "coupling_peak_torque_pct".to_string()))
        } else {
            limits
                .element
                .get(n)
                .and_then(|l| l.peak_torque_pct)
                .map(|v| (v, format!("elem_{n}_peak_torque_pct")))
        };
        if let Some(tk) = r.max_torque_nm {
            let (res, hi) = p99(&s, &col("max_torque_nm"), "N m");
            out.push(row(
                &label,
                "start-up peak torque",
                res,
                format!("T_Kmax {} N m", num(tk)),
                ex.get(&col("max_torque_rating")),
                Verdict::of(hi.map(|h| h <= tk)),
            ));
        }
        if let Some((v, limit)) = &pct_rating {
            let (res, hi) = p99(&s, &col("max_torque_pct"), "% rated");
            out.push(row(
                &label,
                "start-up peak torque",
                res,
                format!("{} % rated (`{limit}`)", num(*v)),
                ex.get(limit),
                Verdict::of(hi.map(|h| h <= *v)),
            ));
        }
        if r.max_torque_nm.is_none() && pct_rating.is_none() {
            let (res, _) = p99(&s, &col("max_torque_nm"), "N m");
            out.push(row(
                &label,
                "start-up peak torque",
                res,
                "none given".into(),
                None,
                Verdict::None,
            ));
        }
        if let Some(tol) = r.overload_torque_nm {
            let (res, hi) = p99(&s, &col("max_torque_nm"), "N m");
            out.push(row(
                &label,
                "peak torque against overload",
                res,
                format!("T_KOL {} N m", num(tol)),
                ex.get(&col("overload_torque_rating")),
                Verdict::of(hi.map(|h| h <= tol)),
            ));
        }
        if let Some(tkw) = r.vibratory_torque_nm {
            let (res, hi) = p99(&s, &col("max_cycle_amplitude_nm"), "N m");
            let share = s
                .get(&col("vibratory_share"), "mean")
                .map(|x| format!("; mean share of cycles above T_KW {:.2} %", 100.0 * x))
                .unwrap_or_default();
            out.push(row(
                &label,
                "largest vibratory amplitude",
                format!("{res}{share}"),
                format!("T_KW {} N m", num(tkw)),
                ex.get(&col("vibratory_torque_rating")),
                match hi.map(|h| h <= tkw) {
                    Some(false) if r.max_torque_nm.is_some() => Verdict::Note,
                    ok => Verdict::of(ok),
                },
            ));
        }
        if let (Some(tkw), Some(_)) = (r.vibratory_torque_nm, &train.drive) {
            // A drive's steady vibratory torque over its operating range (issue 23): the worst
            // speed's sum of the components, against T_KW.
            let (res, hi) = p99(&s, &col("steady_vibratory_torque_nm"), "N m");
            out.push(row(
                &label,
                "steady vibratory torque over the drive's range",
                res,
                format!("T_KW {} N m", num(tkw)),
                ex.get(&col("steady_vibratory_rating")),
                Verdict::of(hi.map(|h| h <= tkw)),
            ));
        }
        if let Some(tkn) = r.nominal_torque_nm {
            let sf = r.service_factor;
            let st = s.get(&col("steady_torque_nm"), "max");
            out.push(row(
                &label,
                &format!("steady torque x service factor {sf}"),
                st.map_or("-".into(), |v| format!("{} N m (largest)", num(v * sf))),
                format!("T_KN {} N m", num(tkn)),
                ex.get(&col("nominal_torque_rating")),
                Verdict::of(st.map(|v| v * sf <= tkn)),
            ));
        }
        // Fatigue: the main coupling's [fatigue], an element's own curve.
        let (damage, required) = if e == main {
            (
                Some("fatigue_damage".to_string()),
                scenario.fatigue.required_starts,
            )
        } else if el.fatigue.is_some() {
            let spec = scenario
                .train
                .element
                .iter()
                .find(|x| &x.name == n)
                .and_then(|x| x.fatigue.as_ref());
            (
                Some(col("fatigue_damage")),
                spec.and_then(|f| f.required_starts),
            )
        } else {
            (None, None)
        };
        if let Some(d) = damage {
            let hi = s.get(&d, "p99_hi");
            let allowed = hi.map(|h| if h > 0.0 { 1.0 / h } else { f64::INFINITY });
            if let Some(a) = allowed {
                fatigue.push((out.len(), a));
            }
            let mean = s.get(&d, "mean");
            out.push(row(
                &label,
                "allowable starts (Miner, p99 damage)",
                match allowed {
                    Some(a) if a.is_finite() => format!(
                        "{} starts ({} years at {} a year){}",
                        num(a),
                        num(a / n_y),
                        num(n_y),
                        mean.filter(|m| *m > 0.0)
                            .map(|m| format!("; {} at the mean damage", num(1.0 / m)))
                            .unwrap_or_default()
                    ),
                    Some(_) => "unlimited (no damage)".into(),
                    None => "- (interval: too few samples)".into(),
                },
                required.map_or("none given".into(), |r| format!("{} starts", num(r))),
                if e == main {
                    ex.get("required_starts")
                } else {
                    None
                },
                Verdict::of(required.and_then(|r| allowed.map(|a| a >= r))),
            ));
        }
    }
    if let Some(&(k, _)) = fatigue.iter().min_by(|a, b| a.1.total_cmp(&b.1)) {
        if fatigue.len() > 1 {
            out[k].check.push_str(", governs");
        }
    }
    // SPEC.md 9.5 and issue 21: each electrical event's peak torque per element in the
    // event's window, against T_Kmax and T_KOL, with its probability over the study's inputs.
    let events = train
        .motor
        .windings
        .as_ref()
        .map_or(&[][..], |w| &w.events[..]);
    for ev in events {
        for el in &train.elements {
            let (n, r) = (&el.name, &el.ratings);
            let col = format!("event_{}_elem_{n}_max_torque_nm", ev.name);
            for (check, allowable, v, limit) in [
                (
                    "peak torque",
                    "T_Kmax",
                    r.max_torque_nm,
                    "max_torque_rating",
                ),
                (
                    "peak torque against overload",
                    "T_KOL",
                    r.overload_torque_nm,
                    "overload_torque_rating",
                ),
            ] {
                let Some(v) = v else { continue };
                let (res, hi) = p99(&s, &col, "N m");
                out.push(row(
                    &format!("`{n}`"),
                    &format!("event `{}` {check}", ev.name),
                    res,
                    format!("{allowable} {} N m", num(v)),
                    ex.get(&format!("event_{}_elem_{n}_{limit}", ev.name)),
                    Verdict::of(hi.map(|h| h <= v)),
                ));
            }
        }
    }
    let samples = Folder::new(dir).samples(None)?;
    let ok = samples.is("status", "ok")?;
    for ring in &train.rings {
        let q = format!("ring_{}_max_deflection_deg", ring.name);
        let values: Vec<f64> = samples
            .f64(&q)?
            .into_iter()
            .zip(&ok)
            .filter_map(|(x, ok)| x.filter(|_| *ok))
            .collect();
        let lim = limits
            .ring
            .get(&ring.name)
            .and_then(|l| l.deflection_deg)
            .map(|v| (v, format!("ring_{}_deflection_deg", ring.name)))
            .or(limits
                .absorber_deflection_deg
                .map(|v| (v, "absorber_deflection_deg".to_string())));
        let (res, hi) = p99(&s, &q, "deg");
        out.push(row(
            &format!("ring `{}`", ring.name),
            "peak deflection",
            res,
            lim.as_ref().map_or("none given".into(), |(v, k)| {
                format!("{} deg (`{k}`)", num(*v))
            }),
            lim.as_ref().map(|(v, _)| {
                let k = values.iter().filter(|&&x| x > *v).count() as u64;
                let n = values.len() as u64;
                let (lo, hi) = crate::study::stats::clopper_pearson(k, n);
                (k as f64 / n.max(1) as f64, lo, hi)
            }),
            Verdict::of(lim.and_then(|(v, _)| hi.map(|h| h <= v))),
        ));
    }
    let q = "min_separation_margin_pct";
    let margin = crate::study::SEPARATION_MARGIN_PCT;
    out.push(row(
        "train",
        "separation margin of every mode (API 617)",
        match (s.get(q, "p01"), s.get(q, "p01_lo")) {
            (Some(v), Some(lo)) => format!("p01 {} % (>= {})", num(v), num(lo)),
            (Some(v), None) => format!("p01 {} % (interval: too few samples)", num(v)),
            _ => "-".into(),
        },
        format!("at least {margin} %"),
        ex.get("separation_margin"),
        Verdict::of(s.get(q, "p01_lo").map(|lo| lo >= margin)),
    ));
    if let Some(d) = &train.drive {
        // The drive's Campbell diagram (issue 23): the smallest separation of any mode from
        // any component over the operating range, against the drive's required margin.
        let q = "drive_min_margin_pct";
        let need = d.required_margin_pct;
        let values: Vec<f64> = samples
            .f64(q)?
            .into_iter()
            .zip(&ok)
            .filter_map(|(x, ok)| x.filter(|_| *ok))
            .collect();
        let least = values.iter().copied().reduce(f64::min);
        out.push(row(
            "train",
            "separation of every mode from the drive's components over its range (Campbell)",
            least.map_or("-".into(), |v| format!("smallest {} %", num(v))),
            format!("at least {} % (`[drive] required_margin_pct`)", num(need)),
            ex.get("drive_separation_margin"),
            Verdict::of(least.map(|v| v >= need)),
        ));
    }
    for r in reliability {
        let limits: Vec<String> = r["limits"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|l| format!("{}>{}", l["column"].as_str().unwrap_or(""), l["value"]))
                    .collect()
            })
            .unwrap_or_default();
        let p = r["p_f"].as_f64();
        let ci = r["ci95"].as_array();
        let (lo, hi) = (
            ci.and_then(|c| c.first()).and_then(|v| v.as_f64()),
            ci.and_then(|c| c.get(1)).and_then(|v| v.as_f64()),
        );
        let pp = match (p, lo, hi) {
            (Some(p), Some(lo), Some(hi)) => Some((p, lo, hi)),
            _ => None,
        };
        out.push(row(
            "train",
            &format!(
                "rare event ({}): any of {}",
                r["method"].as_str().unwrap_or("?"),
                limits.join(", ")
            ),
            format!(
                "CoV {}, {} start-ups",
                r["cov"].as_f64().map_or("-".into(), num),
                r["startups"].as_u64().unwrap_or(0)
            ),
            "-".into(),
            pp,
            Verdict::None,
        ));
    }
    Ok((scenario, train, out))
}

/// Writes `<name>_assessment.md` and its charts into `out` for the study in `dir`, with the
/// `reliability.json` objects of the same scenario; returns the page's path (first) and the
/// charts.
pub fn write_page(
    dir: &Path,
    reliability: &[serde_json::Value],
    starts_per_year: f64,
    out: &Path,
) -> Result<Vec<PathBuf>> {
    let (scenario, train, rows) = checks(dir, reliability, starts_per_year)?;
    let m = Folder::new(dir).manifest()?;
    let name = &m.scenario_name;
    let mut md = String::new();
    let _ = writeln!(md, "# Start-up assessment: `{name}`\n");
    if !scenario.description.is_empty() {
        let _ = writeln!(md, "{}\n", scenario.description);
    }
    let _ = writeln!(
        md,
        "Scenario SHA-256 `{}`; {} start-ups over the study's tolerances ({} sampler, seed {}, {} excluded); backend {}; torsim {}{}.\n",
        m.scenario_sha256,
        m.rows,
        m.sampler.as_str(),
        m.seed,
        m.excluded,
        m.backend,
        m.torsim_version,
        m.git_commit
            .as_deref()
            .map(|c| format!(" (commit {})", &c[..c.len().min(12)]))
            .unwrap_or_default()
    );
    let _ = writeln!(
        md,
        "A check passes when the {ACCEPT_QUANTILE} over the tolerances (one start in a hundred), at the \
         upper end of its 95 % interval, is within the allowable (the separation margin: its p01 at \
         the lower end). Probabilities are per start with their Clopper-Pearson 95 % interval; per \
         year is the expected number at {} starts a year (and its upper bound). Torques are N m on \
         the element's own shaft.\n",
        num(starts_per_year)
    );
    let _ = writeln!(
        md,
        "| item | check | result | allowable | P per start [95 %] | per year | verdict |\n|---|---|---|---|---|---|---|"
    );
    for r in &rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} |",
            r.item,
            r.check,
            r.result,
            r.allowable,
            r.per_start,
            r.per_year,
            r.verdict.text()
        );
    }
    let count = |v: Verdict| rows.iter().filter(|r| r.verdict == v).count();
    let (passes, fails, notes) = (
        count(Verdict::Pass),
        count(Verdict::Fail),
        count(Verdict::Note),
    );
    let _ = writeln!(
        md,
        "\n{passes} checks pass, {fails} fail, {notes} noted, {} without an allowable or a verdict.\n",
        rows.len() - passes - fails - notes
    );
    let _ = writeln!(
        md,
        "| | name | signature | date |\n|---|---|---|---|\n| prepared | | | |\n| reviewed | | | |\n| approved | | | |\n"
    );
    // Charts: the peak torque of every element with a torque allowable, against it.
    let samples = Folder::new(dir).samples(None)?;
    let ok = samples.is("status", "ok")?;
    let mut files = vec![];
    for el in &train.elements {
        let Some(tk) = el.ratings.max_torque_nm else {
            continue;
        };
        let col = format!("elem_{}_max_torque_nm", el.name);
        let v: Vec<f64> = samples
            .f64(&col)?
            .into_iter()
            .zip(&ok)
            .filter_map(|(x, ok)| x.filter(|_| *ok))
            .collect();
        if v.is_empty() {
            continue;
        }
        let p = out.join(format!("{name}_assessment_{}_peak.png", el.name));
        let legend = format!("T_Kmax {} N m", num(tk));
        exceedance_png(
            &p,
            &format!(
                "{name}: P(exceed) of the start-up peak torque of {}",
                el.name
            ),
            &format!("peak torque of {} [N m]", el.name),
            &v,
            Some((tk, legend.as_str())),
        )?;
        let _ = writeln!(
            md,
            "![peak torque of {}]({})\n",
            el.name,
            p.file_name().unwrap().to_string_lossy()
        );
        files.push(p);
    }
    let page = out.join(format!("{name}_assessment.md"));
    write_atomic(&page, md.as_bytes())?;
    files.insert(0, page);
    Ok(files)
}
