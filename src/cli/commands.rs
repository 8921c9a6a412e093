//! The commands behind each subcommand.

use super::args::{Backend, Cli, Command};
use crate::analysis::{frf, modes, separation_check, LinearModel};
use crate::error::{invalid, Error};
use crate::io::write_atomic;
use crate::model::{SolverParams, Train};
use crate::report::paper::{frf_panels, simulate_traced, transient_panels, write_paper};
use crate::report::plot::panels_png;
use crate::scenario::{Scenario, PRESETS};
use crate::solver::run_batch;
use anyhow::{Context, Result};
use serde_json::json;
use std::path::Path;

/// Loads a preset by name, or a scenario file by path.
pub fn load_scenario(arg: &str) -> Result<Scenario, Error> {
    if PRESETS.iter().any(|(n, _)| *n == arg) {
        return Scenario::preset(arg);
    }
    let path = Path::new(arg);
    if !path.exists() {
        return Err(Error::UnknownScenario(arg.to_string()));
    }
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: arg.to_string(),
        source,
    })?;
    Scenario::from_toml_str(&text, arg)
}

fn load_train(arg: &str) -> Result<Train> {
    let s = load_scenario(arg)?;
    s.resolve().with_context(|| format!("scenario {arg}"))
}

fn print_json(v: &serde_json::Value) -> Result<()> {
    println!("{}", serde_json::to_string_pretty(v)?);
    Ok(())
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Scenarios { json } => scenarios(json),
        Command::Modes { scenario, json } => cmd_modes(&scenario, json),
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
        Command::Bench {
            backend,
            samples,
            jitter,
            seed,
            json: _,
        } => cmd_bench(backend, samples, jitter, seed),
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
    for (n, d) in list {
        println!("{n:<14} {d}");
    }
    Ok(())
}

fn cmd_modes(arg: &str, json_out: bool) -> Result<()> {
    let t = load_train(arg)?;
    let m = modes(&LinearModel::from_train(&t))?;
    let crossings: Vec<Option<f64>> = m
        .natural_frequencies_hz
        .iter()
        .enumerate()
        .map(|(i, &f)| if i == 0 { None } else { t.crossing_speed_pu(f) })
        .collect();
    let sep = separation_check(&t, &m);
    let absorber = t.design.map(|d| {
        json!({
            "inertia_kgm2": d.inertia_kgm2,
            "stiffness_nm_per_rad": d.stiffness_nm_per_rad,
            "damping_nms_per_rad": d.damping_nms_per_rad,
            "q": d.q,
            "zeta": d.zeta,
            "mass_ratio": d.mass_ratio,
            "design_modal_inertia_kgm2": d.modal_inertia_kgm2,
            "design_modal_stiffness_nm_per_rad": d.modal_stiffness_nm_per_rad,
            "design_frequency_hz": d.design_frequency_hz,
            "stiffness_rule": d.stiffness_rule,
            "fitted_rings": { "motor": t.rings[0], "compressor": t.rings[1] },
        })
    });
    if json_out {
        return print_json(&json!({
            "scenario": t.name,
            "dofs": m.dofs,
            "natural_frequencies_hz": m.natural_frequencies_hz,
            "mode_shapes": m.mode_shapes,
            "modal_inertia_kgm2": m.modal_inertia_kgm2,
            "modal_stiffness_nm_per_rad": m.modal_stiffness_nm_per_rad,
            "absorber": absorber,
            "crossing_speeds_pu": crossings,
            "separation": sep,
        }));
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
    if let Some(d) = t.design {
        println!(
            "absorber design: mu = {:.3}, J_M = {:.2} kg m2, f = {:.3} Hz, q = {:.4}, zeta = {:.4}, J_a = {:.2} kg m2, K_a = {:.4e} N m/rad, C_a = {:.1} N m s/rad",
            d.mass_ratio, d.modal_inertia_kgm2, d.design_frequency_hz, d.q, d.zeta, d.inertia_kgm2, d.stiffness_nm_per_rad, d.damping_nms_per_rad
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
    let f_max = f_max.unwrap_or(2.0 * t.motor.line_frequency_hz);
    if !(f_min.is_finite() && f_min > 0.0) {
        return Err(invalid("--f-min-hz", f_min, "a finite number > 0").into());
    }
    if !(f_max.is_finite() && f_max > f_min) {
        return Err(invalid(
            "--f-max-hz",
            f_max,
            &format!("a finite number > --f-min-hz ({f_min})"),
        )
        .into());
    }
    if !(df.is_finite() && df > 0.0 && (f_max - f_min) / df <= 1e6) {
        return Err(invalid(
            "--df-hz",
            df,
            "a finite number > 0 giving at most 1e6 points",
        )
        .into());
    }
    let n = ((f_max - f_min) / df).floor() as usize;
    let freqs: Vec<f64> = (0..=n).map(|i| f_min + df * i as f64).collect();
    let resp = frf(&t, &freqs)?;
    if let Some(path) = csv {
        let mut s = String::from("frequency_hz,coupling_twist_deg_per_pu,motor_ring_deg_per_pu,compressor_ring_deg_per_pu,motor_deg_per_pu,compressor_deg_per_pu\n");
        let o = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.9e}"));
        for p in &resp {
            s.push_str(&format!(
                "{:.6},{:.9e},{},{},{},{}\n",
                p.frequency_hz,
                p.coupling_twist_deg_per_pu,
                o(p.motor_ring_deg_per_pu),
                o(p.compressor_ring_deg_per_pu),
                o(p.dof_deg_per_pu[0]),
                o(p.dof_deg_per_pu[1])
            ));
        }
        write_atomic(path, s.as_bytes())?;
    }
    if let Some(path) = plot {
        panels_png(
            path,
            &format!("{}: frequency response to 1 p.u. motor torque", t.name),
            "excitation frequency [Hz]",
            &frf_panels(&t, &resp),
            900,
        )?;
    }
    let peak = |g: &dyn Fn(&crate::analysis::FrfPoint) -> Option<f64>| {
        resp.iter()
            .filter_map(|p| g(p).map(|v| (p.frequency_hz, v)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(f, v)| json!({ "frequency_hz": f, "deg_per_pu": v }))
    };
    let peaks = json!({
        "coupling_twist": peak(&|p| Some(p.coupling_twist_deg_per_pu)),
        "motor_ring": peak(&|p| p.motor_ring_deg_per_pu),
        "compressor_ring": peak(&|p| p.compressor_ring_deg_per_pu),
    });
    if json_out {
        return print_json(
            &json!({ "scenario": t.name, "unit": "deg per p.u. motor torque", "peaks": peaks, "points": resp }),
        );
    }
    println!(
        "scenario {}: {} frequencies from {f_min} to {f_max} Hz",
        t.name,
        resp.len()
    );
    for (k, v) in peaks.as_object().into_iter().flatten() {
        if !v.is_null() {
            println!(
                "  peak {k:<16} {:.4} deg/p.u. at {:.3} Hz",
                v["deg_per_pu"].as_f64().unwrap_or(f64::NAN),
                v["frequency_hz"].as_f64().unwrap_or(f64::NAN)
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
    if !(trace_dt.is_finite() && trace_dt > 0.0) {
        return Err(invalid("--trace-dt-s", trace_dt, "a finite number > 0").into());
    }
    let every = ((trace_dt / t.simulation.dt_s).round() as u64).max(1);
    let t0 = std::time::Instant::now();
    let (out, rec) = if trace.is_some() || plot.is_some() {
        simulate_traced(&t, if plot.is_some() { 1 } else { every })
    } else {
        let o = crate::solver::simulate(&SolverParams::<f64>::from_train(&t));
        (
            o,
            crate::io::trace::TraceRecorder::new(1, &SolverParams::<f64>::from_train(&t)),
        )
    };
    let wall = t0.elapsed().as_secs_f64();
    if let Some(path) = trace {
        let mut dec = rec.clone();
        if plot.is_some() && every > 1 {
            let last = dec.rows.last().copied();
            dec.rows = dec.rows.iter().copied().step_by(every as usize).collect();
            if let (Some(l), Some(k)) = (last, dec.rows.last()) {
                if k[0] != l[0] {
                    dec.rows.push(l);
                }
            }
        }
        write_atomic(path, dec.to_csv().as_bytes())?;
    }
    if let Some(path) = plot {
        let title = format!(
            "{}: start-up (max p-p {:.2} deg)",
            t.name, out.metrics.max_pp_deflection_deg
        );
        panels_png(path, &title, "time [s]", &transient_panels(&t, &rec), 1000)?;
    }
    let solver = json!({
        "dt_s": t.simulation.dt_s,
        "steps": out.steps,
        "newton_iters_max": out.newton_iters_max,
    });
    if json_out {
        return print_json(&json!({
            "scenario": t.name,
            "metrics": out.metrics,
            "status": out.status,
            "solver": solver,
        }));
    }
    let v = serde_json::to_value(out.metrics)?;
    println!(
        "scenario {}: status {}, {} steps of {} s, Newton iterations <= {}, {:.3} s wall",
        t.name,
        out.status.as_str(),
        out.steps,
        t.simulation.dt_s,
        out.newton_iters_max,
        wall
    );
    for k in crate::metrics::METRIC_KEYS {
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
    Ok(())
}

fn cmd_bench(backend: Backend, samples: usize, jitter: f64, seed: u64) -> Result<()> {
    if samples == 0 || samples > 10_000_000 {
        return Err(invalid("--samples", samples, "1 to 1e7").into());
    }
    if !(jitter.is_finite() && (0.0..0.5).contains(&jitter)) {
        return Err(invalid("--jitter", jitter, "[0, 0.5)").into());
    }
    let threads = rayon::current_num_threads();
    let mut results = vec![];
    for preset in ["paper-fig15", "paper-fig17"] {
        let base = Scenario::preset(preset)?;
        let trains = crate::bench::jittered_trains(&base, samples, jitter, seed)?;
        let (steps, wall, failed) = match backend {
            Backend::Cpu => time_batch::<f64>(&trains),
            Backend::CpuF32 => time_batch::<f32>(&trains),
        };
        results.push(json!({
            "preset": preset,
            "samples": samples,
            "steps": steps,
            "wall_s": wall,
            "steps_per_s": steps as f64 / wall,
            "startups_per_s": samples as f64 / wall,
            "failed": failed,
        }));
    }
    let total = |k: &str| {
        results
            .iter()
            .map(|r| r[k].as_f64().unwrap_or(0.0))
            .sum::<f64>()
    };
    let (all_steps, all_wall) = (total("steps"), total("wall_s"));
    print_json(&json!({
        "backend": match backend { Backend::Cpu => "cpu", Backend::CpuF32 => "cpu-f32" },
        "samples": samples * results.len(),
        "wall_s": all_wall,
        "steps_per_s": all_steps / all_wall,
        "threads": threads,
        "jitter": jitter,
        "seed": seed,
        "results": results,
    }))
}

fn time_batch<F: crate::model::Real>(trains: &[Train]) -> (u64, f64, usize) {
    let params: Vec<SolverParams<F>> = trains.iter().map(SolverParams::from_train).collect();
    let t0 = std::time::Instant::now();
    let out = run_batch(&params);
    let wall = t0.elapsed().as_secs_f64();
    let steps = out.iter().map(|o| o.steps).sum();
    let failed = out
        .iter()
        .filter(|o| o.status != crate::solver::Status::Ok)
        .count();
    (steps, wall, failed)
}
