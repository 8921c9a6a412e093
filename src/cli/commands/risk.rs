//! Answers over many start-ups: `sensitivity`, `reliability`, `tune`, `mistuning`, `fleet`.

use super::*;

#[allow(clippy::too_many_arguments)]
pub(super) fn cmd_sensitivity(
    scenario: Option<&str>,
    out: Option<&Path>,
    from: Option<&Path>,
    method: crate::risk::SensMethod,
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
        let design = SensDesign::new(&s, samples, method == crate::risk::SensMethod::Morris)?;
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

pub(super) fn parse_range(flag: &str, s: &str) -> Result<(f64, f64), Error> {
    let bad = || invalid(flag, s, "two numbers lo,hi");
    let (a, b) = s.split_once(',').ok_or_else(bad)?;
    Ok((
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    ))
}

#[allow(clippy::too_many_arguments)]
pub(super) fn cmd_reliability(
    arg: &str,
    limits: &[String],
    method: crate::risk::reliability::Method,
    (level_samples, p0, max_levels, seed): (usize, f64, usize, Option<u64>),
    (target_cov, runs): (Option<f64>, usize),
    (out, resume): (&Path, bool),
    device: Device,
    json_out: bool,
) -> Result<()> {
    use crate::risk::reliability::{check_run, default_seed, run_to_folder, Analysis};
    use crate::risk::subset::Options;
    let s = load_scenario(arg)?;
    check_run(method, target_cov, resume, runs)?;
    let seed = default_seed(&s, seed);
    let options = Options {
        level_samples,
        p0,
        max_levels,
        seed,
    };
    let a = Analysis::new(&s, limits, method, options)?;
    let b = select_noticed(device.backend, device.precision)?;
    let summary = run_to_folder(
        &a,
        b.as_ref(),
        out,
        (resume, target_cov, runs),
        &mut |line| {
            if !json_out {
                eprintln!("{line}");
            }
        },
    )?;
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

pub(super) fn cmd_tune(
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
pub(super) fn cmd_mistuning(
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

pub(super) fn cmd_fleet(file: &Path, out: &Path, device: Device, json_out: bool) -> Result<()> {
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
