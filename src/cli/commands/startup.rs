//! One start-up and jittered batches: `simulate`, `crosscheck`, `bench`.

use super::*;

pub(super) fn cmd_simulate(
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
    for k in crate::metrics::catalog::main_keys(t.motor.windings.is_some()) {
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
    if let Some(w) = &t.motor.windings {
        // SPEC.md 9.5: each event's window and every element's peak torque in it.
        for (e, per) in w.events.iter().zip(&out.events) {
            let kind = serde_json::to_value(e.kind)?;
            println!(
                "  event {:<10} {:<14} {:.4} to {:.4} s, window to {:.4} s",
                e.name,
                kind["kind"].as_str().unwrap_or_default(),
                e.t_s,
                e.end_s(),
                e.window_end_s()
            );
            for (el, nm) in t.elements.iter().zip(per) {
                println!("    {:<16} max torque {nm:>12.1} N m", el.name);
            }
        }
    }
    Ok(())
}

pub(super) fn cmd_crosscheck(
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
pub(super) fn print_crosscheck(r: &crate::bench::Crosscheck, json_out: bool) -> Result<bool> {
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
                crate::crosscheck::Kind::AbsolutePerUnit => " p.u.",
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
        if let Some(pc) = &report.pullin {
            let qs: Vec<String> = pc
                .quantiles
                .iter()
                .map(|(q, a, b)| format!("p{} {a:.4} / {b:.4}", q * 100.0))
                .collect();
            println!(
                "t_pullin_s by its distribution (reference / compared, s): {}; largest quantile difference {:.3e} s (target 3e-3); {} of {} samples more than 3 ms off (at most 1 %): {}",
                if qs.is_empty() { "no pull-in".to_string() } else { qs.join(", ") },
                pc.max_quantile_diff_s,
                pc.beyond,
                report.samples,
                if pc.pass { "pass" } else { "FAIL" }
            );
        }
        for (metric, samples) in &report.ill_conditioned {
            if samples.is_empty() {
                continue;
            }
            let m = report.metrics.iter().find(|m| m.metric == *metric);
            println!(
                "{metric} ill-conditioned in the reference (moves past the tolerance, or spans the value compared, under relative changes of J1 <= 1e-5{}): samples {samples:?}; max difference elsewhere {:.3e} s",
                if metric == "t_pullin_s" { ", or its pull-in held within a step of 5 cycles" } else { "" },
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

pub(super) fn cmd_bench(
    backend: &[Choice],
    selection: crate::bench::Selection,
    precision: crate::gpu::Precision,
    (samples, jitter, seed): (usize, f64, u64),
) -> Result<()> {
    crate::bench::check_batch(samples, jitter)?;
    crate::bench::check_rounds(selection.rounds)?;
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
