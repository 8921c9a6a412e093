//! The linear analyses of one train: `scenarios`, `modes`, `frf`; and `motor`.

use super::*;

pub(super) fn scenarios(json: bool) -> Result<()> {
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

pub(super) fn cmd_vibratory(
    arg: &str,
    points: usize,
    json_out: bool,
    plot: Option<&Path>,
) -> Result<()> {
    let t = load_train(arg)?;
    let (d, s) = crate::api::vibratory(&t, points)?;
    if let Some(path) = plot {
        crate::report::paper::vibratory_png(
            path,
            &format!("{}: steady vibratory response", t.name),
            &t,
            &s,
        )?;
    }
    if json_out {
        return print_json(&crate::api::vibratory_json(&t, d, &s));
    }
    println!(
        "scenario {}  {} speeds from {:.0} to {:.0} rpm, {} components (amplitudes summed in phase; RSS beside)",
        t.name,
        s.points.len(),
        d.speed_min_rpm,
        d.speed_max_rpm,
        s.components.len()
    );
    for e in &s.element_summary {
        let opt = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.1}"));
        println!(
            "  {:<18} worst {:>10.1} N m at {:>6.0} rpm (RSS {:>10.1})  T_KW {:>10}  endurance {:>10}  {}",
            e.name,
            e.worst_sum_nm,
            e.worst_speed_rpm,
            e.worst_rss_nm,
            opt(e.vibratory_rating_nm),
            opt(e.endurance_limit_nm),
            if e.ok { "ok" } else { "EXCEEDED" }
        );
    }
    for r in &s.ring_summary {
        println!(
            "  ring {:<13} worst {:>10.4} deg at {:>6.0} rpm",
            r.name, r.worst_sum_deg, r.worst_speed_rpm
        );
    }
    if s.points.iter().any(|p| p.left_fit_range) {
        println!("  a rubber's operating torque lies beyond its curve's fit range at some speeds");
    }
    match &s.worst {
        Some((name, speed, u)) => println!(
            "worst: {name} at {speed:.0} rpm, {:.1} % of its limit",
            u * 100.0
        ),
        None => println!("worst: no element has a T_KW or an endurance limit"),
    }
    println!("verdict: {}", if s.pass { "pass" } else { "FAIL" });
    Ok(())
}

pub(super) fn cmd_campbell(arg: &str, json_out: bool, plot: Option<&Path>) -> Result<()> {
    let t = load_train(arg)?;
    let (d, c) = crate::api::campbell(&t)?;
    if let Some(path) = plot {
        crate::report::paper::campbell_png(path, &format!("{}: Campbell diagram", t.name), &c)?;
    }
    if json_out {
        return print_json(&crate::api::campbell_json(&t, d, &c));
    }
    println!(
        "scenario {}  drive {:?}, operating range {:.0} to {:.0} rpm, required margin {} %",
        t.name, d.kind, c.speed_range_rpm[0], c.speed_range_rpm[1], c.required_margin_pct
    );
    println!("modes below {:.1} Hz:", c.max_frequency_hz);
    for (i, f) in &c.modes {
        println!("  mode {i}: {f:.3} Hz");
    }
    println!("components (f_m = {} n / 60):", d.pole_pairs);
    for l in &c.lines {
        println!(
            "  {:<16} {:<24} {:>9.2} Hz at {:.0} rpm, {:>9.2} Hz at {:.0} rpm",
            l.name,
            l.formula,
            l.frequency_at_min_hz,
            c.speed_range_rpm[0],
            l.frequency_at_max_hz,
            c.speed_range_rpm[1]
        );
    }
    println!("crossings from standstill to {:.0} rpm:", c.axis_rpm[1]);
    for x in &c.crossings {
        println!(
            "  {:>8.1} rpm  mode {} ({:.3} Hz) x {:<16} {}",
            x.speed_rpm,
            x.mode,
            x.natural_frequency_hz,
            x.component,
            if x.in_operating_range { "IN RANGE" } else { "" }
        );
    }
    println!(
        "separation over the operating range (margin >= {} %):",
        c.required_margin_pct
    );
    for s in &c.separations {
        println!(
            "  mode {} {:>9.3} Hz vs {:<16} {:>9.2} Hz at {:>6.0} rpm: margin {:>7.1} %  {}",
            s.mode,
            s.natural_frequency_hz,
            s.component,
            s.nearest_frequency_hz,
            s.nearest_speed_rpm,
            s.margin_pct,
            if s.ok { "ok" } else { "VIOLATED" }
        );
    }
    println!("verdict: {}", if c.pass { "pass" } else { "FAIL" });
    Ok(())
}

pub(super) fn cmd_modes(arg: &str, json_out: bool, plot: Option<&Path>) -> Result<()> {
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
pub(super) fn cmd_frf(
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

pub(super) fn cmd_motor(arg: &str, json_out: bool, plot: Option<&Path>) -> Result<()> {
    let s = load_scenario(arg)?;
    let r = crate::api::motor_report(&s).with_context(|| format!("scenario {arg}"))?;
    if let Some(path) = plot {
        crate::report::charts::motor_png(path, &r)?;
    }
    if json_out {
        return print_json(&serde_json::to_value(&r)?);
    }
    println!(
        "scenario {}  motor model {}  P_rated {:.4e} W  {:.1} rpm  T_r {:.4e} N m",
        r.scenario, r.model, r.rated_power_w, r.synchronous_speed_rpm, r.rated_torque_nm
    );
    if let Some(w) = &r.windings {
        let b = &w.circuit.bases;
        println!(
            "rating S {:.4e} VA  V {:.1} V  f {} Hz  {} pole pairs  rated current {:.2} A rms",
            b.apparent_power_va,
            b.voltage_v,
            b.frequency_hz,
            b.pole_pairs,
            r.rated_current_a.unwrap_or(f64::NAN)
        );
        if let Some(s) = &w.standard {
            println!(
                "standard parameters (p.u., s): x_d {} x_q {} x_l {} x_d' {} x_d'' {} x_q'' {} T_d0' {} T_d0'' {} T_q0'' {} r_s {:.5}",
                s.x_d, s.x_q, s.x_l, s.x_d_t, s.x_d_st, s.x_q_st, s.t_d0_t_s, s.t_d0_st_s, s.t_q0_st_s, s.r_s
            );
        }
        if let Some(sc) = &r.short_circuit {
            println!(
                "short-circuit time constants (classical): T_d' {:.4} s  T_d'' {:.5} s  T_q'' {:.5} s  T_a {:.4} s",
                sc.t_d_t_s, sc.t_d_st_s, sc.t_q_st_s, sc.t_a_s
            );
        }
        let c = &w.circuit;
        println!(
            "circuit (SI, referred to the stator): R_s {:.5} ohm  L_ls {:.5e} H  L_md {:.5e} H  L_mq {:.5e} H",
            c.stator_resistance_ohm, c.stator_leakage_h, c.d.magnetising_h, c.q.magnetising_h
        );
        let winding = |name: &str, k: &crate::model::machine::Winding| {
            println!(
                "  {name:<8} R {:.5e} ohm  L_l {:.5e} H",
                k.resistance_ohm, k.leakage_h
            );
        };
        if let Some(f) = &c.d.field {
            winding("field", f);
        }
        for (i, k) in c.d.dampers.iter().enumerate() {
            winding(&format!("d rotor{}", i + 1), k);
        }
        for (i, k) in c.q.dampers.iter().enumerate() {
            winding(&format!("q rotor{}", i + 1), k);
        }
        if let Some(pu) = &r.circuit_pu {
            let f = |x: &[(f64, f64)]| {
                x.iter()
                    .map(|(r, x)| format!("({r:.5}, {x:.4})"))
                    .collect::<Vec<_>>()
                    .join(" ")
            };
            println!(
                "circuit (p.u.): r_s {:.5} x_ls {:.4} x_md {:.4} x_mq {:.4} field (r, x) {} d rotor {} q rotor {}",
                pu.r_s,
                pu.x_ls,
                pu.x_md,
                pu.x_mq,
                pu.field.map_or("-".into(), |(r, x)| format!("({r:.5}, {x:.4})")),
                f(&pu.d_dampers),
                f(&pu.q_dampers)
            );
        }
        let b = &w.circuit.bases;
        match (&r.running_point, &r.running_note) {
            (Some(p), _) => {
                println!(
                "running on its supply under the whole load ([simulation] start = \"running\"): \
                 {:.2} rpm (slip {:.3e}), T_e {:.1} % T_r, delta {:.2} deg from the d axis, \
                 stator current {:.3} p.u., largest steady torque ({}) {:.1} % T_r",
                p.speed_rad_s * 60.0 / std::f64::consts::TAU,
                p.slip,
                100.0 * p.torque_nm / r.rated_torque_nm,
                p.delta_rad.to_degrees(),
                p.stator_current_a / b.current(),
                if w.circuit.kind.salient() { "pull-out" } else { "breakdown" },
                100.0 * p.max_torque_nm / r.rated_torque_nm
            )
            }
            (None, Some(note)) => println!("no steady running point on the supply: {note}"),
            _ => {}
        }
    }
    println!(
        "{:>6} {:>12} {:>12} {:>10} {:>12} {:>12}",
        "n [pu]", "T_avg [%]", "T_puls [%]", "I [pu]", "curves avg", "curves osc"
    );
    let opt = |x: Option<f64>, p: usize| x.map_or("-".into(), |v| format!("{v:.p$}"));
    for p in r.points.iter().step_by(5) {
        println!(
            "{:>6.2} {:>12} {:>12} {:>10} {:>12.1} {:>12.1}",
            p.speed_pu,
            opt(p.windings_average_pct, 1),
            opt(p.windings_pulsating_pct, 1),
            opt(p.windings_current_pu, 3),
            p.curves_average_pct,
            p.curves_oscillating_pct
        );
    }
    Ok(())
}
