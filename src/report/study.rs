//! `torsim report DIR...`: `report.md` and its figures from the output folders of `study`,
//! `sensitivity`, `mistuning`, `fleet` and `reliability` (each folder contributes the
//! sections whose files it holds), and a start-up assessment page per study folder
//! ([`super::assessment`]; a reliability folder of the same scenario adds its rare-event
//! probability there).

use super::charts::{bars_png, campbell_png, exceedance_png, heatmap_png, histogram_png, Bar};
use crate::error::{invalid, Error, Result};
use crate::io::write_atomic;
use crate::scenario::Scenario;
use crate::study::folder::{
    Folder, FLEET, MANIFEST, MISTUNING, MISTUNING_JSON, RELIABILITY, SENSITIVITY, SENSITIVITY_JSON,
};
use crate::study::table::Table;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn f(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => {
            if x != 0.0 && (x.abs() < 1e-3 || x.abs() >= 1e6) {
                format!("{x:.3e}")
            } else {
                format!("{x:.digits$}")
            }
        }
        _ => "-".into(),
    }
}

fn read_json(path: &Path) -> Option<serde_json::Value> {
    crate::study::read_json(path).ok()
}

fn ok_values(df: &Table, ok: &[bool], col: &str) -> Result<Vec<f64>> {
    Ok(df
        .f64(col)?
        .into_iter()
        .zip(ok)
        .filter_map(|(v, ok)| {
            if *ok {
                v.filter(|x| x.is_finite())
            } else {
                None
            }
        })
        .collect())
}

fn study_section(dir: &Path, out: &Path, md: &mut String, files: &mut Vec<PathBuf>) -> Result<()> {
    let m = Folder::new(dir)
        .manifest()
        .map_err(|_| invalid("report", dir.display(), "a study folder with manifest.json"))?;
    let scenario = Scenario::from_toml_str(&m.scenario_toml, MANIFEST)?;
    let train = scenario.resolve()?;
    let limits = scenario.limits.clone().unwrap_or_default();
    let name = &m.scenario_name;
    let _ = writeln!(md, "## Study `{name}`\n");
    let _ = writeln!(
        md,
        "{} samples ({} sampler, seed {}), {} excluded (status not ok); backend {} ({}), precision {}; torsim {} {}.\n",
        m.rows, m.sampler.as_str(), m.seed, m.excluded, m.backend,
        m.adapter, m.precision, m.torsim_version,
        m.git_commit.as_deref().map(|c| format!("(commit {})", &c[..c.len().min(12)])).unwrap_or_default()
    );
    let _ = writeln!(md, "Varied inputs:\n");
    let _ = writeln!(md, "| key | distribution |\n|---|---|");
    for i in &m.inputs {
        // The distribution's parameters in the manifest's (alphabetical) key order.
        let d = serde_json::to_value(i.dist).unwrap_or_default();
        let params: Vec<String> = d
            .as_object()
            .map(|o| {
                o.iter()
                    .filter(|(k, _)| *k != "dist")
                    .map(|(k, v)| format!("{k} {}", f(v.as_f64(), 4)))
                    .collect()
            })
            .unwrap_or_default();
        let also: Vec<&str> = i.also.iter().map(|(k, _)| k.as_str()).collect();
        let _ = writeln!(
            md,
            "| `{}`{} | {} ({}) |",
            i.key,
            if also.is_empty() {
                String::new()
            } else {
                format!(" (and `{}`)", also.join("`, `"))
            },
            d["dist"].as_str().unwrap_or(""),
            params.join(", ")
        );
    }
    let summary = Folder::new(dir).summary()?;
    let names = summary.str("quantity")?;
    let col = |c: &str| summary.f64(c);
    let (p50, p50l, p50h, p95, p99, p99l, p99h, mx, cnt) = (
        col("p50")?,
        col("p50_lo")?,
        col("p50_hi")?,
        col("p95")?,
        col("p99")?,
        col("p99_lo")?,
        col("p99_hi")?,
        col("max")?,
        col("count")?,
    );
    let _ = writeln!(
        md,
        "\nDistribution of the metrics (95 % order-statistic intervals in brackets):\n"
    );
    let _ = writeln!(
        md,
        "| metric | n | median | p95 | p99 | max |\n|---|---|---|---|---|---|"
    );
    for key in [
        "max_coupling_torque_pct",
        "max_pp_deflection_deg",
        "max_elastic_torque_pct",
        "max_dynamic_torque_pct",
        "max_absorber_deflection_deg_motor",
        "max_absorber_deflection_deg_compressor",
        "t_cross_s",
        "t_pullin_s",
        "fatigue_damage",
        "safe_starts",
    ]
    .iter()
    .map(|k| k.to_string())
    .chain(names.iter().filter(|n| n.starts_with("nat_freq_")).cloned())
    .chain(std::iter::once("min_separation_margin_pct".to_string()))
    {
        let key = key.as_str();
        if let Some(i) = names.iter().position(|n| n == key) {
            if cnt[i].unwrap_or(0.0) == 0.0 {
                continue;
            }
            let _ = writeln!(
                md,
                "| `{key}` | {} | {} [{}, {}] | {} | {} [{}, {}] | {} |",
                cnt[i].unwrap_or(0.0) as u64,
                f(p50[i], 3),
                f(p50l[i], 3),
                f(p50h[i], 3),
                f(p95[i], 3),
                f(p99[i], 3),
                f(p99l[i], 3),
                f(p99h[i], 3),
                f(mx[i], 3)
            );
        }
    }
    // Every element and ring (SPEC.md section 8.4): median and p99 of its peaks.
    let at = |key: &str| names.iter().position(|n| n == key);
    let q = |key: String| -> String {
        match at(&key) {
            Some(i) if cnt[i].unwrap_or(0.0) > 0.0 => {
                format!("{} / {}", f(p50[i], 3), f(p99[i], 3))
            }
            _ => "-".into(),
        }
    };
    let _ = writeln!(
        md,
        "\nEvery element of the train (median / p99 over the samples; twists physical, N m on the element's own shaft):\n"
    );
    let _ = writeln!(
        md,
        "| element | kind | peak torque [% rated] | dynamic torque [% rated] | p-p twist [deg] | peak torque [N m] | damage per start |\n|---|---|---|---|---|---|---|"
    );
    for e in &train.elements {
        let k = |m: &str| q(format!("elem_{}_{m}", e.name));
        let kind = match &e.kind {
            crate::model::ElementKind::Shaft => "shaft".to_string(),
            crate::model::ElementKind::Gear { ratio } => format!("gear (ratio {ratio})"),
            crate::model::ElementKind::Coupling(_) => "coupling".to_string(),
        };
        let main = train.elements[train.main_coupling].name == e.name;
        let _ = writeln!(
            md,
            "| `{}`{} | {kind} | {} | {} | {} | {} | {} |",
            e.name,
            if main { " (main)" } else { "" },
            k("max_torque_pct"),
            k("max_dynamic_torque_pct"),
            k("max_pp_twist_deg"),
            k("max_torque_nm"),
            if main {
                q("fatigue_damage".into())
            } else {
                k("fatigue_damage")
            }
        );
    }
    for r in &train.rings {
        let _ = writeln!(
            md,
            "\nRing `{}` on `{}`: peak deflection {} deg (median / p99).",
            r.name,
            train.nodes[r.node].name,
            q(format!("ring_{}_max_deflection_deg", r.name))
        );
    }
    let ex = Folder::new(dir).exceedance()?;
    if !ex.is_empty() {
        let _ = writeln!(
            md,
            "\nExceedance probabilities per start (Clopper-Pearson 95 %):\n"
        );
        let _ = writeln!(md, "| limit | metric | limit value | P | 95 % interval | count |\n|---|---|---|---|---|---|");
        for e in &ex {
            let _ = writeln!(
                md,
                "| `{}` | `{}` | {} {} | {} | {} to {} | {} of {} |",
                e.limit,
                e.metric,
                f(Some(e.limit_value), 3),
                e.unit,
                f(Some(e.probability), 4),
                f(Some(e.probability_lo), 4),
                f(Some(e.probability_hi), 4),
                e.exceedances,
                e.count
            );
        }
    }
    // Figures.
    let samples = Folder::new(dir).samples(None)?;
    let ok = samples.is("status", "ok")?;
    let _ = writeln!(md);
    let figs: [(&str, &str, &str, Option<f64>, &str); 3] = [
        (
            "max_coupling_torque_pct",
            "peak coupling torque [% rated torque]",
            "coupling_torque",
            limits.coupling_peak_torque_pct,
            "coupling rating",
        ),
        (
            "max_pp_deflection_deg",
            "peak-to-peak coupling deflection [deg]",
            "pp_deflection",
            limits.pp_deflection_deg,
            "deflection limit",
        ),
        (
            "max_absorber_deflection_deg_compressor",
            "compressor-ring absorber deflection [deg]",
            "absorber_deflection",
            limits.absorber_deflection_deg,
            "ring limit",
        ),
    ];
    for (key, label, stem, limit, lname) in figs {
        let v = ok_values(&samples, &ok, key)?;
        if v.is_empty() {
            continue;
        }
        let lim = limit.map(|l| (l, format!("{lname} {}", f(Some(l), 2))));
        let h = out.join(format!("{name}_{stem}_histogram.png"));
        histogram_png(
            &h,
            &format!("{name}: {label}"),
            label,
            &v,
            lim.as_ref().map(|(l, s)| (*l, s.as_str())),
        )?;
        let c = out.join(format!("{name}_{stem}_exceedance.png"));
        exceedance_png(
            &c,
            &format!("{name}: P(exceed) of the {label}"),
            label,
            &v,
            lim.as_ref().map(|(l, s)| (*l, s.as_str())),
        )?;
        let _ = writeln!(
            md,
            "![{label} histogram]({})\n![{label} exceedance]({})\n",
            h.file_name().unwrap().to_string_lossy(),
            c.file_name().unwrap().to_string_lossy()
        );
        files.extend([h, c]);
    }
    let mut modes = Vec::new();
    let cutoff = crate::analysis::modes::MODE_CUTOFF_LINE_MULTIPLE * train.motor.line_frequency_hz;
    let present = samples.column_names();
    for k in (1..).take_while(|k| present.contains(&format!("nat_freq_{k}_hz"))) {
        let mut v = ok_values(&samples, &vec![true; ok.len()], &format!("nat_freq_{k}_hz"))?;
        v.retain(|&f| f < cutoff);
        if v.is_empty() {
            continue;
        }
        v.sort_by(f64::total_cmp);
        let q = |p: f64| crate::study::stats::quantile_sorted(&v, p);
        modes.push((q(0.01), q(0.5), q(0.99)));
    }
    if !modes.is_empty() {
        let c = out.join(format!("{name}_campbell.png"));
        let running = train.motor.w_syn() / (2.0 * std::f64::consts::PI);
        campbell_png(
            &c,
            &format!("{name}: interference diagram, natural frequencies across the samples"),
            train.motor.line_frequency_hz,
            running,
            &modes,
        )?;
        let _ = writeln!(
            md,
            "![interference diagram]({})\n",
            c.file_name().unwrap().to_string_lossy()
        );
        files.push(c);
    }
    Ok(())
}

fn sensitivity_section(
    dir: &Path,
    out: &Path,
    md: &mut String,
    files: &mut Vec<PathBuf>,
) -> Result<()> {
    let df = Folder::new(dir).sensitivity()?;
    let meta = read_json(&dir.join(SENSITIVITY_JSON)).unwrap_or_default();
    let (method, input, metric) = (df.str("method")?, df.str("input")?, df.str("metric")?);
    let g = |c: &str| df.f64(c);
    let (s1, s1l, s1h, st, stl, sth, mu, mul, muh, sig, src, srcl, srch, prcc, r2, n) = (
        g("s1")?,
        g("s1_lo")?,
        g("s1_hi")?,
        g("st")?,
        g("st_lo")?,
        g("st_hi")?,
        g("mu_star")?,
        g("mu_star_lo")?,
        g("mu_star_hi")?,
        g("sigma")?,
        g("src")?,
        g("src_lo")?,
        g("src_hi")?,
        g("prcc")?,
        g("r2")?,
        g("n")?,
    );
    let m0 = method.first().cloned().unwrap_or_default();
    let _ = writeln!(
        md,
        "## Sensitivity ({m0}){}\n",
        meta["scenario"]
            .as_str()
            .map(|s| format!(", `{s}`"))
            .unwrap_or_default()
    );
    if let Some(note) = meta["note"].as_str() {
        let _ = writeln!(md, "{note}\n");
    }
    let metrics: Vec<String> = {
        let mut v: Vec<String> = Vec::new();
        for m in &metric {
            if !v.contains(m) {
                v.push(m.clone());
            }
        }
        v
    };
    for m in &metrics {
        let rows: Vec<usize> = (0..df.height()).filter(|&i| &metric[i] == m).collect();
        let _ = writeln!(md, "`{m}` (n = {}):\n", n[rows[0]].unwrap_or(0.0) as u64);
        let mut bars: Vec<Bar> = Vec::new();
        match m0.as_str() {
            "saltelli" => {
                let _ = writeln!(md, "| input | S1 [95 % CI] | ST [95 % CI] |\n|---|---|---|");
                for &i in &rows {
                    let _ = writeln!(
                        md,
                        "| `{}` | {} [{}, {}] | {} [{}, {}] |",
                        input[i],
                        f(s1[i], 3),
                        f(s1l[i], 3),
                        f(s1h[i], 3),
                        f(st[i], 3),
                        f(stl[i], 3),
                        f(sth[i], 3)
                    );
                    bars.push(Bar {
                        label: input[i].clone(),
                        value: st[i].unwrap_or(0.0),
                        interval: stl[i].zip(sth[i]),
                        marker: s1[i],
                    });
                }
            }
            "morris" => {
                let _ = writeln!(md, "| input | mu* [95 % CI] | sigma |\n|---|---|---|");
                for &i in &rows {
                    let _ = writeln!(
                        md,
                        "| `{}` | {} [{}, {}] | {} |",
                        input[i],
                        f(mu[i], 4),
                        f(mul[i], 4),
                        f(muh[i], 4),
                        f(sig[i], 4)
                    );
                    bars.push(Bar {
                        label: input[i].clone(),
                        value: mu[i].unwrap_or(0.0),
                        interval: mul[i].zip(muh[i]),
                        marker: sig[i],
                    });
                }
            }
            _ => {
                let _ = writeln!(
                    md,
                    "| input | SRC [95 % CI] | PRCC | R^2 of the linear fit |\n|---|---|---|---|"
                );
                for &i in &rows {
                    let _ = writeln!(
                        md,
                        "| `{}` | {} [{}, {}] | {} | {} |",
                        input[i],
                        f(src[i], 3),
                        f(srcl[i], 3),
                        f(srch[i], 3),
                        f(prcc[i], 3),
                        f(r2[i], 3)
                    );
                    bars.push(Bar {
                        label: input[i].clone(),
                        value: src[i].unwrap_or(0.0).abs(),
                        interval: None,
                        marker: prcc[i].map(f64::abs),
                    });
                }
            }
        }
        let _ = writeln!(md);
        if m == "max_coupling_torque_pct" || m == "max_pp_deflection_deg" {
            bars.sort_by(|a, b| b.value.total_cmp(&a.value));
            let (x_label, legend) = match m0.as_str() {
                "saltelli" => (
                    "Sobol index",
                    ("total index ST (95 % bootstrap CI)", Some("first-order S1")),
                ),
                "morris" => (
                    "elementary effect [metric unit per unit of the input's probability scale]",
                    ("mu* (95 % bootstrap CI)", Some("sigma")),
                ),
                _ => ("|coefficient|", ("|SRC|", Some("|PRCC|"))),
            };
            let p = out.join(format!("sensitivity_{m0}_{m}.png"));
            let what = if m == "max_coupling_torque_pct" {
                "the peak coupling torque"
            } else {
                "the peak-to-peak coupling deflection"
            };
            let how = match m0.as_str() {
                "saltelli" => "Sobol indices, Saltelli design",
                "morris" => "Morris elementary effects",
                _ => "regression on the study's samples",
            };
            bars_png(
                &p,
                &format!("What drives {what} ({how})"),
                x_label,
                &bars,
                legend,
            )?;
            let _ = writeln!(
                md,
                "![tornado]({})\n",
                p.file_name().unwrap().to_string_lossy()
            );
            files.push(p);
        }
    }
    Ok(())
}

fn mistuning_section(
    dir: &Path,
    out: &Path,
    md: &mut String,
    files: &mut Vec<PathBuf>,
) -> Result<()> {
    let meta = read_json(&dir.join(MISTUNING_JSON)).ok_or_else(|| {
        invalid(
            "report",
            dir.display(),
            "a mistuning folder with mistuning.json",
        )
    })?;
    let name = meta["scenario"].as_str().unwrap_or("mistuning");
    let _ = writeln!(
        md,
        "## Absorber mistuning, `{name}` ({} absorber)\n",
        meta["placement"].as_str().unwrap_or("")
    );
    let base = meta["baseline"]["coupling_torque"]["p95"].as_f64();
    let _ = writeln!(md, "Each cell: {} samples of the other tolerances (the same samples in every cell). No-absorber train under the same tolerances: p95 peak coupling torque {} % rated.\n", meta["baseline"]["count"], f(base, 1));
    match (
        meta["band_stiffness_scale"].as_array(),
        meta["band_frequency_detuning_pct"].as_array(),
    ) {
        (Some(k), Some(fd)) => {
            let open = meta["band_open"].as_array().cloned().unwrap_or_default();
            let _ = writeln!(
                md,
                "At the design damping the absorber beats the no-absorber train (p95) for ring stiffness scales {}{} to {}{}, i.e. frequency detuning {} % to {} %.\n",
                if open.first().and_then(|v| v.as_bool()).unwrap_or(false) { "<= " } else { "" },
                f(k[0].as_f64(), 3),
                if open.get(1).and_then(|v| v.as_bool()).unwrap_or(false) { ">= " } else { "" },
                f(k[1].as_f64(), 3),
                f(fd[0].as_f64(), 1),
                f(fd[1].as_f64(), 1)
            );
        }
        _ => {
            let _ = writeln!(md, "At the design damping the absorber does not beat the no-absorber train at p95 anywhere on the grid.\n");
        }
    }
    let p = out.join(format!("{name}_mistuning.png"));
    mistuning_png(dir, &p, &meta)?;
    let _ = writeln!(
        md,
        "![mistuning map]({})\n",
        p.file_name().unwrap().to_string_lossy()
    );
    files.push(p);
    Ok(())
}

/// Draws the mistuning heatmap of a `mistuning` folder.
pub fn mistuning_png(dir: &Path, path: &Path, meta: &serde_json::Value) -> Result<()> {
    let df = Table::read(&dir.join(MISTUNING), None)?;
    let kind = df.str("kind")?;
    let (k, c, p95) = (
        df.f64("stiffness_scale")?,
        df.f64("damping_scale")?,
        df.f64("coupling_torque_pct_p95")?,
    );
    let mut ks: Vec<f64> = Vec::new();
    let mut cs: Vec<f64> = Vec::new();
    for i in 0..df.height() {
        if kind[i] != "cell" {
            continue;
        }
        let (a, b) = (k[i].unwrap_or(f64::NAN), c[i].unwrap_or(f64::NAN));
        if !ks.contains(&a) {
            ks.push(a);
        }
        if !cs.contains(&b) {
            cs.push(b);
        }
    }
    let mut z = vec![vec![f64::NAN; cs.len()]; ks.len()];
    let mut base = f64::NAN;
    for i in 0..df.height() {
        if kind[i] == "cell" {
            let ik = ks.iter().position(|&x| Some(x) == k[i]).unwrap();
            let ic = cs.iter().position(|&x| Some(x) == c[i]).unwrap();
            z[ik][ic] = p95[i].unwrap_or(f64::NAN);
        } else {
            base = p95[i].unwrap_or(f64::NAN);
        }
    }
    let name = meta["scenario"].as_str().unwrap_or("");
    let label = format!("no-absorber p95 = {} %", f(Some(base), 1));
    heatmap_png(
        path,
        &format!(
            "{name} ({} absorber): p95 of the peak coupling torque",
            meta["placement"].as_str().unwrap_or("")
        ),
        "ring stiffness scale (the ring's tuning frequency scales with its square root)",
        "ring damping scale (log)",
        &ks,
        &cs,
        &z,
        "p95 peak coupling torque [% rated]",
        base.is_finite().then_some((base, label.as_str())),
        Some((1.0, 1.0, "Kelly design point")),
    )
}

fn fleet_section(dir: &Path, out: &Path, md: &mut String, files: &mut Vec<PathBuf>) -> Result<()> {
    let df = Folder::new(dir).fleet()?;
    let (id, sc, drv) = (df.str("unit_id")?, df.str("scenario")?, df.str("driver")?);
    let g = |c: &str| df.f64(c);
    let (rank, thr, p95, p, plo, phi, epy, epyh, life, rem, spy) = (
        g("rank")?,
        g("threshold_pct")?,
        g("coupling_torque_p95_pct")?,
        g("p_exceed")?,
        g("p_exceed_lo")?,
        g("p_exceed_hi")?,
        g("exceedances_per_year")?,
        g("exceedances_per_year_hi")?,
        g("life_consumed")?,
        g("remaining_life_years")?,
        g("starts_per_year")?,
    );
    let epyl = g("exceedances_per_year_lo")?;
    let _ = writeln!(md, "## Fleet ranking ({} units)\n", df.height());
    let _ = writeln!(md, "| rank | unit | scenario | starts/yr | threshold [%] | p95 peak [%] | P(exceed)/start [95 % CI] | exceedances/yr | life consumed | remaining [yr] | driver |\n|---|---|---|---|---|---|---|---|---|---|---|");
    for i in 0..df.height() {
        let _ = writeln!(
            md,
            "| {} | {} | `{}` | {} | {} | {} | {} [{}, {}] | {} | {} | {} | {} |",
            rank[i].unwrap_or(0.0) as u64,
            id[i],
            sc[i],
            f(spy[i], 0),
            f(thr[i], 1),
            f(p95[i], 1),
            f(p[i], 4),
            f(plo[i], 4),
            f(phi[i], 4),
            f(epy[i], 3),
            f(life[i], 3),
            f(rem[i], 1),
            drv[i]
        );
    }
    let _ = writeln!(md);
    let bars: Vec<Bar> = (0..df.height())
        .map(|i| Bar {
            label: id[i].clone(),
            value: epy[i].unwrap_or(0.0),
            interval: Some((epyl[i].unwrap_or(0.0), epyh[i].unwrap_or(0.0))),
            marker: None,
        })
        .collect();
    let pth = out.join("fleet_ranking.png");
    bars_png(
        &pth,
        "Fleet ranking: expected coupling-rating exceedances per year",
        "exceedances per year (bar: estimate, whisker: 95 % Clopper-Pearson interval)",
        &bars,
        ("expected exceedances per year", None),
    )?;
    let life_bars: Vec<Bar> = (0..df.height())
        .map(|i| Bar {
            label: id[i].clone(),
            value: life[i].unwrap_or(0.0) * 100.0,
            interval: None,
            marker: None,
        })
        .collect();
    let pth2 = out.join("fleet_life.png");
    bars_png(
        &pth2,
        "Fleet: fatigue life consumed so far (Miner)",
        "life consumed [%]",
        &life_bars,
        ("life consumed", None),
    )?;
    let _ = writeln!(
        md,
        "![fleet ranking]({})\n![fleet life]({})\n",
        pth.file_name().unwrap().to_string_lossy(),
        pth2.file_name().unwrap().to_string_lossy()
    );
    files.extend([pth, pth2]);
    Ok(())
}

/// Writes `out/report.md`, its figures and an assessment page per study folder at
/// `starts_per_year`; returns the files written.
pub fn write_report(
    dirs: &[PathBuf],
    out: &Path,
    command: &str,
    starts_per_year: f64,
) -> Result<Vec<PathBuf>> {
    if !(starts_per_year.is_finite() && starts_per_year > 0.0) {
        return Err(invalid(
            "--starts-per-year",
            starts_per_year,
            "a number of starts a year > 0",
        ));
    }
    if dirs.is_empty() {
        return Err(invalid(
            "report",
            "no folders",
            "one or more output folders",
        ));
    }
    // Every folder is checked before anything is written (`out` is the first folder by
    // default: a mistyped name must not become a new empty folder).
    let kinds: Vec<[bool; 5]> = dirs
        .iter()
        .map(|d| {
            let f = Folder::new(d);
            let k = [
                f.has(MANIFEST),
                f.has(SENSITIVITY),
                f.has(MISTUNING),
                f.has(FLEET),
                f.has(RELIABILITY),
            ];
            if k[0] {
                crate::study::check_study_folder(d, &crate::study::STUDY_FILES)?;
            } else if !k.iter().any(|x| *x) {
                crate::study::check_study_folder(d, &[])?;
                return Err(Error::BadInput(format!(
                    "{} is not a torsim study folder: no manifest.json (nor the sensitivity.parquet, mistuning.parquet, fleet.parquet or reliability.json of the other commands)",
                    d.display()
                )));
            }
            Ok(k)
        })
        .collect::<Result<_>>()?;
    std::fs::create_dir_all(out).map_err(|source| Error::Io {
        path: out.display().to_string(),
        cause: source,
    })?;
    let mut md = String::from("# torsim report\n\n");
    let _ = writeln!(md, "Generated by `{command}`; every number and figure below is re-created by that command from the Parquet outputs.\n");
    let mut files = Vec::new();
    for (d, k) in dirs.iter().zip(&kinds) {
        if k[0] {
            study_section(d, out, &mut md, &mut files)?;
        }
        if k[1] {
            sensitivity_section(d, out, &mut md, &mut files)?;
        }
        if k[2] {
            mistuning_section(d, out, &mut md, &mut files)?;
        }
        if k[3] {
            fleet_section(d, out, &mut md, &mut files)?;
        }
    }
    // The rare-event results, and an assessment page per study folder with those of its
    // scenario.
    let reliability: Vec<serde_json::Value> = dirs
        .iter()
        .zip(&kinds)
        .filter(|(_, k)| k[4])
        .map(|(d, _)| crate::study::read_json(&d.join(RELIABILITY)))
        .collect::<Result<_>>()?;
    for r in &reliability {
        let _ = writeln!(
            md,
            "## Rare event `{}`\n\nP(any of {}) per start = {} (CoV {}, 95 % {} to {}), {} method, {} start-ups.\n",
            r["scenario"].as_str().unwrap_or(""),
            r["limits"]
                .as_array()
                .map(|a| a
                    .iter()
                    .map(|l| format!("`{}>{}`", l["column"].as_str().unwrap_or(""), l["value"]))
                    .collect::<Vec<_>>()
                    .join(", "))
                .unwrap_or_default(),
            f(r["p_f"].as_f64(), 4),
            f(r["cov"].as_f64(), 3),
            f(r["ci95"][0].as_f64(), 4),
            f(r["ci95"][1].as_f64(), 4),
            r["method"].as_str().unwrap_or(""),
            r["startups"].as_u64().unwrap_or(0)
        );
    }
    for (d, _) in dirs.iter().zip(&kinds).filter(|(_, k)| k[0]) {
        let m = Folder::new(d).manifest()?;
        let own: Vec<serde_json::Value> = reliability
            .iter()
            .filter(|r| r["scenario"].as_str() == Some(m.scenario_name.as_str()))
            .cloned()
            .collect();
        let pages = super::assessment::write_page(d, &own, starts_per_year, out)?;
        let _ = writeln!(
            md,
            "## Start-up assessment `{}`\n\nThe signable table of every element against its allowables: [{}]({}).\n",
            m.scenario_name,
            pages[0].file_name().unwrap().to_string_lossy(),
            pages[0].file_name().unwrap().to_string_lossy()
        );
        files.extend(pages);
    }
    let p = out.join("report.md");
    write_atomic(&p, md.as_bytes())?;
    files.push(p);
    Ok(files)
}
