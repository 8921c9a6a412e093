//! The commands behind each subcommand.

use super::args::{Cli, Command, Device};
use crate::analysis::{modes, separation_check, LinearModel};
use crate::backend::Choice;
use crate::backend::{select, Backend, Progress};
use crate::error::{invalid, Error};
use crate::model::Train;
use crate::report::paper::write_paper;
use crate::scenario::{Scenario, PRESETS};
use crate::study::folder::{FLEET, SENSITIVITY};
use anyhow::{Context, Result};
use serde_json::json;
use std::path::Path;

/// The chosen backend, with its one-line notice (which adapter, or the CPU fallback) on stderr.
fn select_noticed(backend: Choice, precision: crate::gpu::Precision) -> Result<Box<dyn Backend>> {
    let (b, notice) = select(backend, precision)?;
    eprintln!("{notice}");
    Ok(b)
}

use crate::api::load_scenario;

fn load_train(arg: &str) -> Result<Train> {
    let s = load_scenario(arg)?;
    s.resolve().with_context(|| format!("scenario {arg}"))
}

fn print_json(v: &serde_json::Value) -> Result<()> {
    println!("{}", serde_json::to_string_pretty(v)?);
    Ok(())
}

/// A cross-check whose tolerance was exceeded (exit status 3).
#[derive(Debug, thiserror::Error)]
#[error("cross-check tolerance exceeded")]
pub struct CrosscheckFailed;

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Scenarios { json } => scenarios(json),
        Command::Modes {
            scenario,
            json,
            plot,
        } => cmd_modes(&scenario, json, plot.as_deref()),
        Command::Frf {
            scenario,
            json,
            csv,
            plot,
            f_min_hz,
            f_max_hz,
            df_hz,
        } => cmd_frf(
            &scenario,
            json,
            csv.as_deref(),
            plot.as_deref(),
            f_min_hz,
            f_max_hz,
            df_hz,
        ),
        Command::Simulate {
            scenario,
            json,
            trace,
            trace_dt_s,
            plot,
        } => cmd_simulate(
            &scenario,
            json,
            trace.as_deref(),
            trace_dt_s,
            plot.as_deref(),
        ),
        Command::Paper { out, json } => {
            let files = write_paper(&out)?;
            if json {
                print_json(&json!({ "out": out, "files": files }))
            } else {
                println!("wrote {} files to {}", files.len(), out.display());
                for f in files {
                    println!("  {f}");
                }
                Ok(())
            }
        }
        Command::Study {
            scenario,
            out,
            samples,
            device,
            shard,
            resume,
            chunk,
            json,
            fail_on,
        } => cmd_study(
            &scenario,
            &out,
            samples,
            device,
            shard.as_deref(),
            resume,
            chunk,
            json,
            &fail_on,
        ),
        Command::Evaluate {
            scenario,
            inputs,
            out,
            device,
            chunk,
            keep_invalid,
            json,
        } => cmd_evaluate(&scenario, &inputs, &out, device, chunk, keep_invalid, json),
        Command::Merge {
            dirs,
            out,
            chunk,
            json,
        } => cmd_merge(&dirs, &out, chunk, json),
        Command::Sensitivity {
            scenario,
            out,
            from,
            method,
            samples,
            device,
            json,
        } => cmd_sensitivity(
            scenario.as_deref(),
            out.as_deref(),
            from.as_deref(),
            method,
            samples,
            device,
            json,
        ),
        Command::Mistuning {
            scenario,
            out,
            k_range,
            k_points,
            c_range,
            c_points,
            samples_per_cell,
            rings,
            coupling_limit_pct,
            pp_limit_deg,
            device,
            json,
        } => {
            let out = out.unwrap_or_else(|| default_out("mistuning", &scenario));
            cmd_mistuning(
                &scenario,
                &out,
                (&k_range, k_points),
                (&c_range, c_points),
                (samples_per_cell, &rings),
                (coupling_limit_pct, pp_limit_deg),
                device,
                json,
            )
        }
        Command::Reliability {
            scenario,
            limits,
            method,
            level_samples,
            p0,
            max_levels,
            target_cov,
            seed,
            out,
            resume,
            device,
            json,
        } => {
            let out = out.unwrap_or_else(|| default_out("reliability", &scenario));
            cmd_reliability(
                &scenario,
                &limits,
                method,
                (level_samples, p0, max_levels, seed),
                target_cov,
                (&out, resume),
                device,
                json,
            )
        }
        Command::Tune {
            scenario,
            rings,
            vary,
            objective,
            samples_per_eval,
            verify_samples,
            stiffness_range,
            damping_range,
            inertia_range,
            explore,
            max_evals,
            seed,
            out,
            device,
            json,
        } => {
            let out = out.unwrap_or_else(|| default_out("tune", &scenario));
            let range = |name: &str, v: &str| -> Result<(f64, f64)> {
                let p: Vec<f64> = v
                    .split(',')
                    .map(|x| x.trim().parse::<f64>())
                    .collect::<std::result::Result<_, _>>()
                    .map_err(|_| invalid(name, v, "lo,hi with two numbers"))?;
                match p[..] {
                    [lo, hi] => Ok((lo, hi)),
                    _ => Err(invalid(name, v, "lo,hi with two numbers").into()),
                }
            };
            let options = crate::risk::tune::Options {
                rings,
                vary,
                bounds: [
                    range("--stiffness-range", &stiffness_range)?,
                    range("--damping-range", &damping_range)?,
                    range("--inertia-range", &inertia_range)?,
                ],
                samples_per_eval,
                verify_samples,
                explore,
                max_evals,
                seed,
                ..Default::default()
            };
            cmd_tune(&scenario, &objective, options, &out, device, json)
        }
        Command::Fleet {
            file,
            out,
            device,
            json,
        } => cmd_fleet(&file, &out, device, json),
        Command::Report {
            dirs,
            out,
            starts_per_year,
        } => cmd_report(&dirs, out.as_deref(), starts_per_year),
        Command::Crosscheck {
            scenario,
            samples,
            jitter,
            seed,
            backend,
            precision,
            against,
            json,
        } => {
            if cmd_crosscheck(
                &scenario,
                (samples, jitter, seed),
                (backend, precision),
                against,
                json,
            )? {
                Ok(())
            } else {
                Err(CrosscheckFailed.into())
            }
        }
        Command::Bench {
            backend,
            preset,
            step_control,
            precision,
            samples,
            jitter,
            seed,
            json: _,
        } => cmd_bench(
            &backend,
            crate::bench::Selection {
                presets: preset,
                step_control,
            },
            precision,
            (samples, jitter, seed),
        ),
    }
}

fn scenarios(json: bool) -> Result<()> {
    let list: Vec<(String, String)> = PRESETS
        .iter()
        .map(|(n, _)| Scenario::preset(n).map(|s| (n.to_string(), s.description)))
        .collect::<Result<_, _>>()?;
    if json {
        let v: Vec<_> = list
            .iter()
            .map(|(n, d)| json!({ "name": n, "description": d }))
            .collect();
        return print_json(&json!({ "scenarios": v }));
    }
    let w = list.iter().map(|(n, _)| n.len()).max().unwrap_or(0);
    for (n, d) in list {
        println!("{n:<w$}  {d}");
    }
    Ok(())
}

fn cmd_modes(arg: &str, json_out: bool, plot: Option<&Path>) -> Result<()> {
    let t = load_train(arg)?;
    let m = modes(&LinearModel::from_train(&t))?;
    let crossings = crate::api::crossing_speeds(&t, &m);
    let sep = separation_check(&t, &m);
    if let Some(path) = plot {
        crate::report::paper::interference_png(
            path,
            &format!("{}: interference diagram", t.name),
            &t,
            &m,
        )?;
    }
    if json_out {
        return print_json(&crate::api::modes_json_of(&t, &m));
    }
    println!("scenario {}  (DOFs: {})", t.name, m.dofs.join(", "));
    println!(
        "{:>4} {:>10} {:>14} {:>16} {:>12}  shape",
        "mode", "f [Hz]", "J_mod [kg m2]", "K_mod [N m/rad]", "crossing [pu]"
    );
    for (i, crossing) in crossings.iter().enumerate() {
        let shape: Vec<String> = m.mode_shapes[i]
            .iter()
            .map(|x| format!("{x:+.3}"))
            .collect();
        println!(
            "{:>4} {:>10.3} {:>14.2} {:>16.4e} {:>12}  [{}]",
            i,
            m.natural_frequencies_hz[i],
            m.modal_inertia_kgm2[i],
            m.modal_stiffness_nm_per_rad[i],
            crossing.map_or("-".into(), |c| format!("{c:.4}")),
            shape.join(", ")
        );
    }
    for r in &t.rings {
        let Some(d) = &r.design else { continue };
        println!(
            "ring {} on {}: mu = {:.3}, J_M = {:.2} kg m2, f = {:.3} Hz, q = {:.4}, zeta = {:.4}, J_a = {:.2} kg m2, K_a = {:.4e} N m/rad, C_a = {:.1} N m s/rad",
            r.name, t.nodes[r.node].name, d.mass_ratio, d.modal_inertia_kgm2, d.design_frequency_hz, d.q, d.zeta, d.inertia_kgm2, d.stiffness_nm_per_rad, d.damping_nms_per_rad
        );
    }
    println!("API 617 separation (margin >= 10 %):");
    for s in sep {
        println!(
            "  mode {} {:>8.3} Hz vs {:<17} {:>7.2} Hz: margin {:>6.1} %  {}",
            s.mode,
            s.natural_frequency_hz,
            s.excitation,
            s.excitation_hz,
            s.margin_pct,
            if s.ok { "ok" } else { "VIOLATED" }
        );
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn cmd_frf(
    arg: &str,
    json_out: bool,
    csv: Option<&Path>,
    plot: Option<&Path>,
    f_min: f64,
    f_max: Option<f64>,
    df: f64,
) -> Result<()> {
    let t = load_train(arg)?;
    let r = crate::analysis::frf::report(&t, f_min, f_max, df)?;
    crate::report::paper::write_frf(&t, &r, csv, plot)?;
    if json_out {
        return print_json(&serde_json::to_value(&r)?);
    }
    println!(
        "scenario {}: {} frequencies from {} to {} Hz",
        r.scenario,
        r.points.len(),
        r.f_min_hz,
        r.f_max_hz
    );
    let p = &r.peaks;
    for (k, v) in [
        ("coupling_twist", p.coupling_twist),
        ("motor_ring", p.motor_ring),
        ("compressor_ring", p.compressor_ring),
    ] {
        if let Some(v) = v {
            println!(
                "  peak {k:<16} {:.4} deg/p.u. at {:.3} Hz",
                v.deg_per_pu, v.frequency_hz
            );
        }
    }
    Ok(())
}

fn cmd_simulate(
    arg: &str,
    json_out: bool,
    trace: Option<&Path>,
    trace_dt: f64,
    plot: Option<&Path>,
) -> Result<()> {
    let t = load_train(arg)?;
    let every = crate::report::paper::trace_every(&t, trace_dt)?;
    let t0 = std::time::Instant::now();
    let out = crate::report::paper::simulate_to_files(&t, trace, every, plot)?;
    let wall = t0.elapsed().as_secs_f64();
    if json_out {
        return print_json(&crate::api::outcome_json(&t, &out));
    }
    let sim = &t.simulation;
    let v = serde_json::to_value(out.metrics)?;
    println!(
        "scenario {}: status {}, {} steps {} ({} rejected), Newton iterations <= {}, {:.3} s wall",
        t.name,
        out.status.as_str(),
        out.steps,
        if sim.adaptive {
            format!("of {} to {} s", sim.dt_min_s, sim.dt_max_s)
        } else {
            format!("of {} s", sim.dt_s)
        },
        out.rejected_steps,
        out.newton_iters_max,
        wall
    );
    for k in crate::metrics::catalog::main_keys() {
        let val = &v[k];
        let s = match val {
            serde_json::Value::Number(n) => {
                let x = n.as_f64().unwrap_or(f64::NAN);
                if x != 0.0 && (x.abs() < 1e-3 || x.abs() >= 1e6) {
                    format!("{x:.6e}")
                } else {
                    format!("{x:.6}")
                }
            }
            other => other.to_string(),
        };
        println!("  {k:<40} {s}");
    }
    println!(
        "  {:<16} {:>10} {:>10} {:>10} {:>10} {:>10} {:>12} {:>11}",
        "element", "p-p [deg]", "|q| [deg]", "T [%]", "T_s [%]", "T_dyn [%]", "T [N m]", "damage"
    );
    for (e, m) in t.elements.iter().zip(&out.elements) {
        println!(
            "  {:<16} {:>10.4} {:>10.4} {:>10.2} {:>10.2} {:>10.2} {:>12.1} {:>11}",
            e.name,
            m.max_pp_twist_deg,
            m.max_abs_twist_deg,
            m.max_torque_pct,
            m.max_elastic_torque_pct,
            m.max_dynamic_torque_pct,
            m.max_torque_nm,
            m.fatigue_damage.map_or("-".into(), |d| format!("{d:.3e}"))
        );
    }
    for (r, m) in t.rings.iter().zip(&out.rings) {
        println!(
            "  ring {:<11} on {:<12} max deflection {:.4} deg",
            r.name, t.nodes[r.node].name, m.max_deflection_deg
        );
    }
    Ok(())
}

fn cmd_crosscheck(
    arg: &str,
    batch: (usize, f64, u64),
    (backend, precision): (Choice, crate::gpu::Precision),
    against: crate::bench::Against,
    json_out: bool,
) -> Result<bool> {
    let base = load_scenario(arg)?;
    crate::bench::check_batch(batch.0, batch.1)?;
    let b = select_noticed(backend, precision)?;
    let r = crate::bench::crosscheck(&base, batch, b.as_ref(), against)?;
    print_crosscheck(&r, json_out)
}

/// Prints a cross-check or accuracy report; whether it passed.
fn print_crosscheck(r: &crate::bench::Crosscheck, json_out: bool) -> Result<bool> {
    let report = &r.report;
    if json_out {
        print_json(&serde_json::to_value(r)?)?;
    } else {
        println!(
            "{}: {} samples jittered by +-{} %, {} against {}",
            r.scenario,
            r.samples,
            r.jitter * 100.0,
            r.adapter,
            r.against.describe()
        );
        let w = report
            .metrics
            .iter()
            .map(|m| m.metric.len() + 9)
            .max()
            .unwrap_or(40);
        println!(
            "{:<w$} {:>12} {:>12} {:>8} {:>10}  check",
            "metric", "max", "p99.9", "worst", "tolerance"
        );
        for m in &report.metrics {
            let unit = match m.kind {
                crate::crosscheck::Kind::Relative => "",
                crate::crosscheck::Kind::AbsoluteSeconds => " s",
            };
            println!(
                "{:<w$} {:>12.3e} {:>12.3e} {:>8} {:>10}  {}",
                format!(
                    "{}{}",
                    m.metric,
                    if unit.is_empty() {
                        " (rel)"
                    } else {
                        " (abs, s)"
                    }
                ),
                m.max,
                m.p999,
                m.worst_sample,
                m.tolerance.map_or("-".into(), |t| format!("{t:.0e}{unit}")),
                match (m.tolerance, m.pass) {
                    (None, _) => "info",
                    (_, true) => "pass",
                    _ => "FAIL",
                }
            );
        }
        println!(
            "reached_pullin mismatches: {}, status mismatches or failures: {}",
            report.reached_pullin_mismatches, report.status_mismatches
        );
        for (metric, samples) in &report.ill_conditioned {
            if samples.is_empty() {
                continue;
            }
            let m = report.metrics.iter().find(|m| m.metric == *metric);
            println!(
                "{metric} ill-conditioned in the reference (moves past the tolerance under a relative change of J1 <= 1e-5): samples {samples:?}; max difference elsewhere {:.3e} s",
                m.map_or(0.0, |m| m.max_well_conditioned)
            );
        }
        println!(
            "{}",
            if report.pass {
                "cross-check passed"
            } else {
                "cross-check FAILED"
            }
        );
    }
    Ok(report.pass)
}

fn cmd_bench(
    backend: &[Choice],
    selection: crate::bench::Selection,
    precision: crate::gpu::Precision,
    (samples, jitter, seed): (usize, f64, u64),
) -> Result<()> {
    crate::bench::check_batch(samples, jitter)?;
    let (backends, notices) = if backend.is_empty() {
        crate::bench::all_backends()?
    } else {
        let mut backends: crate::bench::Backends = vec![];
        let mut notices = vec![];
        for b in backend {
            let (b, n) = select(*b, precision)?;
            backends.push(b);
            notices.push(n);
        }
        (backends, notices)
    };
    for n in &notices {
        eprintln!("{n}");
    }
    print_json(&crate::bench::run(
        &backends, &selection, samples, jitter, seed,
    )?)
}

#[allow(clippy::too_many_arguments)]
fn cmd_study(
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

fn cmd_evaluate(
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

fn cmd_merge(dirs: &[std::path::PathBuf], out: &Path, chunk: u64, json_out: bool) -> Result<()> {
    if chunk == 0 {
        return Err(invalid("--chunk", chunk, "at least 1").into());
    }
    let report = crate::study::merge(dirs, out, chunk)?;
    print_study(out, &report, json_out)
}

/// A probability with 4 significant digits: fixed for >= 1e-3, scientific below.
fn fmt_p(p: f64) -> String {
    if p == 0.0 || p >= 1e-3 {
        format!("{p:.4}")
    } else {
        format!("{p:.3e}")
    }
}

fn print_study(out: &Path, r: &crate::study::RunReport, json_out: bool) -> Result<()> {
    let m = &r.manifest;
    let q = |name: &str| r.summaries.iter().find(|s| s.0 == name);
    if json_out {
        let head = q("max_coupling_torque_pct").map(
            |(_, s, _)| json!({"p50": s.quantiles[2], "p99": s.quantiles[4], "count": s.count}),
        );
        print_json(&json!({
            "out": out.display().to_string(),
            "already_complete": r.already_complete,
            "manifest": m,
            "max_coupling_torque_pct": head,
            "exceedance": r.exceedance,
            "summary": r.summaries.iter().map(|(name, s, excluded)| json!({"column": name, "excluded": excluded, "summary": s})).collect::<Vec<_>>(),
        }))?;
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
            if e.limit == "separation_margin" || e.limit == "required_starts" {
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
    if let Some((_, s, _)) = q("reached_pullin") {
        if s.count > 0 && s.mean < 1.0 {
            eprintln!(
                "warning: {:.1} % of the samples did not reach pull-in by t_end (raise simulation.t_end_s: their peaks may be missed)",
                (1.0 - s.mean) * 100.0
            );
        }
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
fn default_out(prefix: &str, scenario: &str) -> std::path::PathBuf {
    let stem = Path::new(scenario)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| scenario.to_string());
    std::path::PathBuf::from(format!("{prefix}-{stem}"))
}

#[allow(clippy::too_many_arguments)]
fn cmd_sensitivity(
    scenario: Option<&str>,
    out: Option<&Path>,
    from: Option<&Path>,
    method: super::args::SensMethod,
    samples: usize,
    device: Device,
    json_out: bool,
) -> Result<()> {
    use crate::risk::{given_data_sensitivity, write_sensitivity_files, SensDesign};
    let (sens, dir) = if let Some(from) = from {
        (
            given_data_sensitivity(from)?,
            out.unwrap_or(from).to_path_buf(),
        )
    } else {
        let arg = scenario.expect("clap requires a scenario without --from");
        let default = default_out("sensitivity", arg);
        let out = out.unwrap_or(&default);
        if !(8..=1_000_000).contains(&samples) {
            return Err(invalid("--samples", samples, "8 to 1e6 base rows / trajectories").into());
        }
        let s = load_scenario(arg)?;
        let design = SensDesign::new(&s, samples, method == super::args::SensMethod::Morris)?;
        let b = select_noticed(device.backend, device.precision)?;
        let mut bar = Progress::new(design.runs(), "sensitivity");
        let sens = design.run(b.as_ref(), &mut |d| bar.set(d))?;
        bar.finish();
        if design.drops_correlations() {
            eprintln!("note: sensitivity samples the inputs independently (the [[study.correlate]] entries are not applied)");
        }
        (sens, out.to_path_buf())
    };
    write_sensitivity_files(&dir, &sens)?;
    let (rows, meta) = (&sens.rows, &sens.meta);
    if json_out {
        return print_json(&json!({"out": dir.display().to_string(), "meta": meta, "rows": rows}));
    }
    println!("{}", meta["note"].as_str().unwrap_or(""));
    let mut last = String::new();
    for r in rows {
        if r.metric != last {
            println!("{}:", r.metric);
            last = r.metric.clone();
        }
        let e = |x: Option<crate::risk::sensitivity::Est>| {
            x.map_or("-".to_string(), |e| {
                format!("{:.3} [{:.3}, {:.3}]", e.value, e.lo, e.hi)
            })
        };
        match r.method.as_str() {
            "saltelli" => println!("  {:42} S1 {:24} ST {}", r.input, e(r.s1), e(r.st)),
            "morris" => println!(
                "  {:42} mu* {:24} sigma {:.4}",
                r.input,
                e(r.mu_star),
                r.sigma.unwrap_or(f64::NAN)
            ),
            _ => println!(
                "  {:42} SRC {:24} PRCC {}  (R^2 {:.3})",
                r.input,
                e(r.src),
                e(r.prcc),
                r.r2.unwrap_or(f64::NAN)
            ),
        }
    }
    println!("wrote {}", dir.join(SENSITIVITY).display());
    Ok(())
}

fn parse_range(flag: &str, s: &str) -> Result<(f64, f64), Error> {
    let bad = || invalid(flag, s, "two numbers lo,hi");
    let (a, b) = s.split_once(',').ok_or_else(bad)?;
    Ok((
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    ))
}

#[allow(clippy::too_many_arguments)]
fn cmd_reliability(
    arg: &str,
    limits: &[String],
    method: super::args::ReliabilityMethod,
    (level_samples, p0, max_levels, seed): (usize, f64, usize, Option<u64>),
    target_cov: Option<f64>,
    (out, resume): (&Path, bool),
    device: Device,
    json_out: bool,
) -> Result<()> {
    use crate::risk::reliability::{run_to_folder, Analysis, Method};
    use crate::risk::subset::Options;
    let s = load_scenario(arg)?;
    let method = match method {
        super::args::ReliabilityMethod::Subset => Method::Subset,
        super::args::ReliabilityMethod::Mc => Method::MonteCarlo,
        super::args::ReliabilityMethod::Is => Method::ImportanceSampling,
    };
    if let Some(c) = target_cov {
        if !(c.is_finite() && c > 0.0 && c < 1.0) {
            return Err(invalid("--target-cov", c, "a number in (0, 1)").into());
        }
        if method != Method::Subset {
            return Err(invalid("--target-cov", c, "only with --method subset").into());
        }
    }
    let seed = match seed {
        Some(v) => v,
        None => s.study.as_ref().and_then(|st| st.seed).unwrap_or(1),
    };
    if resume && target_cov.is_some() {
        return Err(invalid(
            "--resume",
            "with --target-cov",
            "one subset run (resume the runs of --target-cov one at a time with --seed)",
        )
        .into());
    }
    let options = Options {
        level_samples,
        p0,
        max_levels,
        seed,
    };
    let a = Analysis::new(&s, limits, method, options)?;
    let b = select_noticed(device.backend, device.precision)?;
    let summary = run_to_folder(&a, b.as_ref(), out, resume, target_cov, &mut |line| {
        if !json_out {
            eprintln!("{line}");
        }
    })?;
    if json_out {
        return print_json(&summary);
    }
    let f = |k: &str| summary[k].as_f64().unwrap_or(f64::NAN);
    println!(
        "{}: P(any of {}) per start = {:.3e}, CoV {:.2}, 95 % interval {:.3e} to {:.3e}{}",
        a.study.scenario.name,
        a.limits
            .iter()
            .map(|l| l.label())
            .collect::<Vec<_>>()
            .join(", "),
        f("p_f"),
        f("cov"),
        summary["ci95"][0].as_f64().unwrap_or(f64::NAN),
        summary["ci95"][1].as_f64().unwrap_or(f64::NAN),
        if summary["reached_failure_threshold"] == true {
            ""
        } else {
            " (failure threshold not reached: an upper bound)"
        }
    );
    println!(
        "{} start-ups on {} in {:.1} s{}",
        summary["startups"],
        b.describe(),
        f("wall_s"),
        summary["mc_startups_for_same_cov"]
            .as_f64()
            .map(|m| format!("; crude Monte-Carlo would need {m:.3e} for the same CoV"))
            .unwrap_or_default()
    );
    if let Some(imp) = summary["importance_factors"].as_object() {
        let mut v: Vec<(&String, f64)> = imp
            .iter()
            .map(|(k, x)| (k, x.as_f64().unwrap_or(0.0)))
            .collect();
        v.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
        for (k, x) in v {
            println!("  importance {x:+.3}  {k}");
        }
    }
    if let Some(vals) = summary["most_likely_failure_point"]["values"].as_object() {
        println!(
            "most likely failure point found ({:.2} sd from nominal):",
            summary["most_likely_failure_point"]["distance"]
                .as_f64()
                .unwrap_or(f64::NAN)
        );
        for (k, x) in vals {
            println!(
                "  {k} = {}",
                x.as_f64().map_or("-".into(), |x| format!("{x:.6}"))
            );
        }
    }
    println!("wrote {}", out.display());
    Ok(())
}

fn cmd_tune(
    arg: &str,
    objective: &str,
    options: crate::risk::tune::Options,
    out: &Path,
    device: Device,
    json_out: bool,
) -> Result<()> {
    use crate::risk::tune::{run_to_folder, Tuner};
    let s = load_scenario(arg)?;
    let t = Tuner::new(&s, objective, options)?;
    let b = select_noticed(device.backend, device.precision)?;
    let (r, summary) = run_to_folder(&t, b.as_ref(), out, &mut |line| {
        if !json_out {
            eprintln!("{line}");
        }
    })?;
    if json_out {
        return print_json(&summary);
    }
    let unit = t.objective.unit();
    println!(
        "{}: {} over the tolerances, {} fresh start-ups each",
        s.name, t.objective.text, t.verify.samples
    );
    for (name, d) in [
        ("reference (scenario's ring)", &r.reference),
        ("optimum", &r.optimum),
    ] {
        let bound = |x: f64| {
            if x.is_finite() {
                format!("{x:.4}")
            } else {
                "unbounded (too few samples)".to_string()
            }
        };
        println!(
            "  {name:<28} {:.4} {unit} (95 % {} to {})  factors {}",
            d.value,
            bound(d.ci95.0),
            bound(d.ci95.1),
            t.describe(&d.scales, 3)
        );
    }
    println!(
        "  gain {:.4} {unit} (95 % {:.4} to {:.4}), {:.1} % of the reference",
        r.gain,
        r.gain_ci95.0,
        r.gain_ci95.1,
        100.0 * r.gain / r.reference.value
    );
    println!("rings to build (optimum; physical, on their own shafts):");
    for (g, k) in r.optimum.rings.iter().zip(&r.reference.rings) {
        println!(
            "  {} on {}: J {:.4} kg m^2, K {:.4e} N m/rad, C {:.2} N m s/rad, tuned {:.3} Hz ({:+.1} % on the reference's {:.3} Hz), damping ratio {:.3}",
            g.name,
            g.node,
            g.inertia_kgm2,
            g.stiffness_nm_per_rad,
            g.damping_nms_per_rad,
            g.tuning_frequency_hz,
            100.0 * (g.tuning_frequency_hz / k.tuning_frequency_hz - 1.0),
            k.tuning_frequency_hz,
            g.damping_ratio
        );
    }
    if !r.at_bound.is_empty() {
        println!(
            "  on a bound (widen its range, or the bound is the decision): {}",
            r.at_bound.join(", ")
        );
    }
    match &r.detuning {
        Some(d) => {
            let side = |x: Option<f64>| {
                x.map_or(format!("beyond {:.0} %", d.beyond_pct), |v| {
                    format!("{v:+.1} %")
                })
            };
            println!(
                "further frequency detuning before half of the gain is lost ({} >= {:.4}): {} / {}",
                t.objective.text,
                d.level,
                side(d.frequency_detuning_pct.0),
                side(d.frequency_detuning_pct.1)
            );
        }
        None => println!(
            "the optimum does not beat the reference on the fresh samples: keep the reference"
        ),
    }
    println!(
        "{} start-ups ({} candidates searched, {}) on {} in {:.1} s",
        r.startups,
        r.search.history.len(),
        summary["optimiser"]["stop"].as_str().unwrap_or(""),
        b.describe(),
        r.wall_s
    );
    println!("wrote {}", out.display());
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn cmd_mistuning(
    arg: &str,
    out: &Path,
    k: (&str, usize),
    c: (&str, usize),
    (samples_per_cell, rings): (u64, &str),
    limits: (Option<f64>, Option<f64>),
    device: Device,
    json_out: bool,
) -> Result<()> {
    use crate::risk::mistuning::{run_to_folder, set_limits, Options};
    let (k_lo, k_hi) = parse_range("--k-range", k.0)?;
    let (c_lo, c_hi) = parse_range("--c-range", c.0)?;
    let o =
        Options::grid((k_lo, k_hi, k.1), (c_lo, c_hi, c.1), samples_per_cell)?.with_rings(rings);
    let mut s = load_scenario(arg)?;
    set_limits(&mut s, limits.0, limits.1)?;
    let b = select_noticed(device.backend, device.precision)?;
    let total = (o.stiffness_scales.len() * o.damping_scales.len() + 1) * samples_per_cell as usize;
    let mut bar = Progress::new(total, "mistuning");
    let w = run_to_folder(&s, &o, b.as_ref(), out, &mut |d| bar.set(d))?;
    bar.finish();
    let (map, meta) = (&w.map, &w.meta);
    let wall = meta["wall_s"].as_f64().unwrap_or(f64::NAN);
    for line in &w.warnings {
        eprintln!("{line}");
    }
    if json_out {
        return print_json(meta);
    }
    println!(
        "{} ({} absorber): {} x {} cells x {} samples + no-absorber baseline on {}, {:.1} s",
        map.scenario,
        map.placement,
        o.stiffness_scales.len(),
        o.damping_scales.len(),
        samples_per_cell,
        b.describe(),
        wall
    );
    let design = map.design_cell();
    println!(
        "p95 peak coupling torque: no absorber {:.1} %, design cell (k x{:.3}, c x{:.3}) {:.1} %",
        map.baseline.coupling_torque.p95,
        design.stiffness_scale.unwrap_or(1.0),
        design.damping_scale.unwrap_or(1.0),
        design.coupling_torque.p95
    );
    if let (Some((pb, _, _)), Some((pd, lo, hi)), Some(lim)) = (
        map.baseline.coupling_torque.p_exceed,
        design.coupling_torque.p_exceed,
        s.limits.as_ref().and_then(|l| l.coupling_peak_torque_pct),
    ) {
        println!("P(peak coupling torque > {lim} %): no absorber {pb:.4}, design cell {pd:.4} (95 % CI {lo:.4} to {hi:.4})");
    }
    match (map.band_stiffness_scale, map.band_frequency_detuning_pct) {
        (Some((a, b2)), Some((fa, fb))) => println!(
            "absorber beats the no-absorber train at p95 for stiffness scale {}{a:.3} to {}{b2:.3} (frequency detuning {fa:+.1} % to {fb:+.1} %) at design damping",
            if map.band_open.0 { "<= " } else { "" },
            if map.band_open.1 { ">= " } else { "" }
        ),
        _ => println!("absorber does not beat the no-absorber train at p95 at design damping anywhere on the grid"),
    }
    if let (Some((a, b2)), Some((fa, fb))) = (
        map.half_benefit_stiffness_scale,
        map.half_benefit_frequency_detuning_pct,
    ) {
        println!(
            "absorber keeps at least half of its design reduction ({:.1} -> {:.1} %) for stiffness scale {}{a:.3} to {}{b2:.3} (frequency detuning {fa:+.1} % to {fb:+.1} %)",
            map.baseline.coupling_torque.p95,
            map.design_p95,
            if map.half_benefit_open.0 { "<= " } else { "" },
            if map.half_benefit_open.1 { ">= " } else { "" }
        );
    }
    println!("wrote {}/{}", out.display(), w.files.join(", "));
    Ok(())
}

fn cmd_fleet(file: &Path, out: &Path, device: Device, json_out: bool) -> Result<()> {
    let units = crate::risk::fleet::read(file)?;
    let b = select_noticed(device.backend, device.precision)?;
    let mut bar = Progress::new(units.iter().map(|u| u.samples as usize).sum(), "fleet");
    let w = crate::risk::fleet::run_to_folder(&units, b.as_ref(), out, &mut |d| bar.set(d))?;
    bar.finish();
    for line in &w.warnings {
        eprintln!("{line}");
    }
    if json_out {
        return print_json(&serde_json::to_value(&w)?);
    }
    println!(
        "{} units, {} start-ups in one batch on {}, {:.1} s",
        w.units.len(),
        w.startups,
        w.backend,
        w.wall_s
    );
    println!(
        "{:>4}  {:10} {:>10} {:>12} {:>22} {:>10} {:>10}  driver",
        "rank", "unit", "p95 [%]", "threshold", "P(exceed)/start", "exc./yr", "life used"
    );
    let risk = &w.units;
    for u in risk {
        println!(
            "{:>4}  {:10} {:>10.1} {:>12.1} {:>9.4} [{:.4},{:.4}] {:>10.3} {:>9.1}%  {}",
            u.rank,
            u.unit_id,
            u.coupling_torque_p95_pct,
            u.threshold_pct,
            u.p_exceed,
            u.p_exceed_lo,
            u.p_exceed_hi,
            u.exceedances_per_year,
            u.life_consumed * 100.0,
            u.driver
        );
    }
    for u in risk {
        let mut rated = vec![format!("limit {}", u.limit)];
        for (name, p) in [
            ("P(peak > T_KOL)", u.p_overload.zip(u.p_overload_hi)),
            ("P(amplitude > T_KW)", u.p_vibratory.zip(u.p_vibratory_hi)),
            ("P(steady x SF > T_KN)", u.p_nominal.zip(u.p_nominal_hi)),
        ] {
            if let Some((p, hi)) = p {
                rated.push(format!("{name} {p:.4} (<= {hi:.4})"));
            }
        }
        if let Some(sh) = u.vibratory_share_mean {
            rated.push(format!("mean share of cycles > T_KW {:.2} %", sh * 100.0));
        }
        println!("  {}: {}", u.unit_id, rated.join("; "));
    }
    println!("wrote {}", out.join(FLEET).display());
    Ok(())
}

fn cmd_report(dirs: &[std::path::PathBuf], out: Option<&Path>, starts_per_year: f64) -> Result<()> {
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
