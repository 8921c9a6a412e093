//! The linear analyses of one train: `scenarios`, `modes`, `frf`.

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
