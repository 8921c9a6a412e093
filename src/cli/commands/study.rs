//! Studies and their folders: `study`, `evaluate`, `merge`, `report`.

use super::*;

#[allow(clippy::too_many_arguments)]
pub(super) fn cmd_study(
    arg: &str,
    out: &Path,
    samples: Option<u64>,
    device: Device,
    shard: Option<&str>,
    resume: bool,
    chunk: u64,
    json_out: bool,
    fail_on: &[String],
) -> Result<()> {
    use crate::study::gate::{check, Gate};
    use crate::study::{run, RunOptions, Shard, Study};
    let scenario = load_scenario(arg)?;
    let study = Study::new(&scenario, samples).with_context(|| format!("scenario {arg}"))?;
    let gates: Vec<Gate> = fail_on
        .iter()
        .map(|g| Gate::parse(g, &study))
        .collect::<Result<_, _>>()?;
    let shard = shard.map(Shard::parse).transpose()?.unwrap_or(Shard::ALL);
    let b = select_noticed(device.backend, device.precision)?;
    let opts = RunOptions {
        out: out.to_path_buf(),
        shard,
        chunk,
        resume,
        stop_after_chunks: None,
        progress: true,
    };
    let report = run(&study, b.as_ref(), &opts)?;
    print_study(out, &report, json_out)?;
    if gates.is_empty() {
        return Ok(());
    }
    let rows = crate::study::run_exceedance(&report, out)?;
    let verdicts = check(&gates, &rows)?;
    for v in &verdicts {
        let e = &v.exceedance;
        let line = format!(
            "{} P = {} (95 % CI {} to {}; {} of {} start-ups) {} {}",
            v.gate.limit,
            fmt_p(e.probability),
            fmt_p(e.probability_lo),
            fmt_p(e.probability_hi),
            e.exceedances,
            e.count,
            if v.failed {
                "upper bound above"
            } else {
                "within"
            },
            v.gate.p
        );
        if v.failed {
            eprintln!("torsim: gate failed: {line}");
        } else {
            eprintln!("torsim: gate passed: {line}");
        }
    }
    let failed = verdicts.iter().filter(|v| v.failed).count();
    if failed > 0 {
        return Err(GateFailed(failed).into());
    }
    Ok(())
}

/// A design gate of `torsim study --fail-on` that failed (exit status 3).
#[derive(Debug, thiserror::Error)]
#[error("{0} design gate(s) failed (--fail-on)")]
pub struct GateFailed(pub usize);

pub(super) fn cmd_evaluate(
    arg: &str,
    inputs: &Path,
    out: &Path,
    device: Device,
    chunk: u64,
    keep_invalid: bool,
    json_out: bool,
) -> Result<()> {
    let scenario = load_scenario(arg)?;
    if !inputs.is_file() {
        return Err(Error::BadInput(format!(
            "--inputs {}: not a file (a .csv or .parquet design)",
            inputs.display()
        ))
        .into());
    }
    // The backend starts only once every row is checked.
    let open = || {
        let (b, notice) = select(device.backend, device.precision)?;
        eprintln!("{notice}");
        Ok(b)
    };
    let r = crate::study::evaluate::evaluate_file(
        &scenario,
        inputs,
        out,
        open,
        chunk.min(usize::MAX as u64) as usize,
        keep_invalid,
        true,
    )
    .with_context(|| format!("scenario {arg}"))?;
    if json_out {
        return print_json(&json!({ "out": out.display().to_string(), "report": r }));
    }
    println!(
        "{}: {} rows on {} ({} keys: {}; carried: {})",
        inputs.display(),
        r.rows,
        r.adapter,
        r.keys.len(),
        r.keys.join(", "),
        if r.carried.is_empty() {
            "none".to_string()
        } else {
            r.carried.join(", ")
        }
    );
    println!(
        "status: {} ok, {} failed start-ups, {} invalid inputs; wall {:.1} s ({:.1} s integrating, {:.3e} steps/s)",
        r.ok,
        r.failed,
        r.invalid,
        r.wall_s,
        r.integrate_s,
        if r.integrate_s > 0.0 { r.steps as f64 / r.integrate_s } else { 0.0 }
    );
    println!("wrote {}", out.display());
    Ok(())
}

pub(super) fn cmd_merge(
    dirs: &[std::path::PathBuf],
    out: &Path,
    chunk: u64,
    json_out: bool,
) -> Result<()> {
    if chunk == 0 {
        return Err(invalid("--chunk", chunk, "at least 1").into());
    }
    let report = crate::study::merge(dirs, out, chunk)?;
    print_study(out, &report, json_out)
}

/// A probability with 4 significant digits: fixed for >= 1e-3, scientific below.
pub(super) fn fmt_p(p: f64) -> String {
    if p == 0.0 || p >= 1e-3 {
        format!("{p:.4}")
    } else {
        format!("{p:.3e}")
    }
}

pub(super) fn print_study(out: &Path, r: &crate::study::RunReport, json_out: bool) -> Result<()> {
    let m = &r.manifest;
    let q = |name: &str| r.summaries.iter().find(|s| s.0 == name);
    for line in r.warnings() {
        eprintln!("{line}");
    }
    if json_out {
        print_json(&r.to_json(out)?)?;
        return Ok(());
    }
    if r.already_complete {
        println!(
            "{}: study already complete (manifest and file hashes check out)",
            out.display()
        );
        return Ok(());
    }
    println!(
        "{} ({} sampler, seed {}): {} samples, shard {}/{}, {} excluded (status not ok), on {}",
        m.scenario_name,
        m.sampler.as_str(),
        m.seed,
        m.rows,
        m.shard.index,
        m.shard.count,
        m.excluded,
        m.adapter,
    );
    if let Some((_, s, _)) = q("max_coupling_torque_pct") {
        let f = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.1}"));
        println!(
            "peak coupling torque [% rated]: median {:.1} (95 % CI {} to {}), p99 {:.1} (95 % CI {} to {}), max {:.1}",
            s.quantiles[2].value, f(s.quantiles[2].lo), f(s.quantiles[2].hi),
            s.quantiles[4].value, f(s.quantiles[4].lo), f(s.quantiles[4].hi), s.max
        );
    }
    if let Some((_, s, _)) = q("max_pp_deflection_deg") {
        println!(
            "peak-to-peak coupling deflection [deg]: median {:.3}, p99 {:.3}",
            s.quantiles[2].value, s.quantiles[4].value
        );
    }
    for e in &r.exceedance {
        println!(
            "P({} {} {} {}) = {} (95 % CI {} to {}; {} of {})",
            e.metric,
            if [
                "separation_margin",
                "required_starts",
                "drive_separation_margin"
            ]
            .contains(&e.limit.as_str())
            {
                "<"
            } else {
                ">"
            },
            e.limit_value,
            e.unit,
            fmt_p(e.probability),
            fmt_p(e.probability_lo),
            fmt_p(e.probability_hi),
            e.exceedances,
            e.count
        );
    }
    if let Some(w) = m.wall_s {
        println!(
            "wall {w:.1} s, {:.3e} steps/s{}",
            m.steps_per_s.unwrap_or(0.0),
            m.lane_utilisation.map_or(String::new(), |u| format!(
                ", GPU lane utilisation {:.1} %",
                100.0 * u
            ))
        );
    }
    println!(
        "files in {}: samples.parquet, summary.parquet, exceedance.parquet, manifest.json",
        out.display()
    );
    Ok(())
}

/// `PREFIX-NAME` in the current folder, NAME the scenario argument's file stem.
pub(super) fn default_out(prefix: &str, scenario: &str) -> std::path::PathBuf {
    let stem = Path::new(scenario)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| scenario.to_string());
    std::path::PathBuf::from(format!("{prefix}-{stem}"))
}

pub(super) fn cmd_report(
    dirs: &[std::path::PathBuf],
    out: Option<&Path>,
    starts_per_year: f64,
) -> Result<()> {
    let out = out.unwrap_or(&dirs[0]);
    let command = format!(
        "torsim report {}{}",
        dirs.iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(" "),
        if out == dirs[0].as_path() {
            String::new()
        } else {
            format!(" --out {}", out.display())
        }
    ) + &if starts_per_year == 12.0 {
        String::new()
    } else {
        format!(" --starts-per-year {starts_per_year}")
    };
    let files = crate::report::study::write_report(dirs, out, &command, starts_per_year)?;
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}
