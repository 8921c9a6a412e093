//! `torsim motor` end to end (SPEC.md 9.1, 9.6): the characteristic of an induction motor
//! against its per-phase equivalent circuit written here (Thevenin form), a synchronous
//! machine's standard parameters echoed with the classical short-circuit time constants
//! computed here, the curves model beside it, the plot, and the refusals.

use super::cli::{scratch, torsim};
use nalgebra::Complex;
use serde_json::Value;
use std::f64::consts::PI;

/// A 2-pole 6.6 kV 50 Hz double-cage compressor motor (illustrative SI values, star
/// equivalent).
const INDUCTION: &str = r#"
name = "induction-test"
[motor]
model = "induction"
rotor = "double_cage"
rated_power_w = 2.0e6
poles = 2
line_frequency_hz = 50.0
rated_apparent_power_va = 2.3e6
rated_voltage_v = 6600.0
stator_resistance_ohm = 0.11
stator_leakage_h = 0.0068
magnetising_h = 0.30
rotor_resistance_ohm = 0.75
rotor_leakage_h = 0.0035
rotor2_resistance_ohm = 0.09
rotor2_leakage_h = 0.0150
"#;

const SYNCHRONOUS: &str = r#"
name = "synchronous-test"
[motor]
model = "synchronous"
rated_power_w = 2.237e6
poles = 4
rated_apparent_power_va = 2.6e6
rated_voltage_v = 6600.0
x_d = 1.8
x_q = 1.2
x_l = 0.15
x_d_t = 0.3
x_d_st = 0.2
x_q_st = 0.25
T_d0_t_s = 5.0
T_d0_st_s = 0.03
T_q0_st_s = 0.05
T_a_s = 0.15
"#;

fn motor_json(dir: &std::path::Path, body: &str, extra: &[&str]) -> Value {
    let path = dir.join("m.toml");
    std::fs::write(&path, body).unwrap();
    let mut args = vec!["motor", path.to_str().unwrap(), "--json"];
    args.extend_from_slice(extra);
    let out = torsim(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// The equivalent circuit's torque at slip `s`: `3 p |I_r|^2 Re(Z_r) / w` with the stator
/// side in Thevenin form and the two cages in parallel [N m].
fn circuit_torque(s: f64) -> f64 {
    let c = |re: f64, im: f64| Complex::new(re, im);
    let w = 2.0 * PI * 50.0;
    let v = c(6600.0 / 3f64.sqrt(), 0.0);
    let zs = c(0.11, w * 0.0068);
    let zm = c(0.0, w * 0.30);
    let v_th = v * zm / (zs + zm);
    let z_th = zs * zm / (zs + zm);
    let y1 = c(0.75 / s, w * 0.0035).inv();
    let y2 = c(0.09 / s, w * 0.0150).inv();
    let zr = (y1 + y2).inv();
    let i = v_th / (z_th + zr);
    3.0 * 1.0 * i.norm_sqr() * zr.re / w
}

#[test]
fn motor_induction_characteristic_is_the_equivalent_circuit() {
    let dir = scratch("motor-induction");
    let png = dir.join("motor.png");
    let r = motor_json(&dir, INDUCTION, &["--plot", png.to_str().unwrap()]);
    assert_eq!(r["model"], "induction");
    let t_r = 2.0e6 / (2.0 * PI * 50.0);
    assert!((r["rated_torque_nm"].as_f64().unwrap() - t_r).abs() < 1e-9 * t_r);
    let i_r = 2.3e6 / (3f64.sqrt() * 6600.0);
    assert!((r["rated_current_a"].as_f64().unwrap() - i_r).abs() < 1e-9 * i_r);
    let pts = r["points"].as_array().unwrap();
    assert_eq!(pts.len(), 100);
    for p in pts {
        let s = p["slip"].as_f64().unwrap();
        let got = p["windings_average_pct"].as_f64().unwrap();
        let want = 100.0 * circuit_torque(s) / t_r;
        assert!(
            (got - want).abs() < 1e-7 * want.abs(),
            "slip {s}: {got} vs {want} % T_r"
        );
        assert!(p["windings_pulsating_pct"].as_f64().unwrap() < 1e-7 * want.abs());
    }
    // The PNG exists and is a PNG.
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
}

#[test]
fn motor_synchronous_parameters_in_both_forms() {
    let dir = scratch("motor-synchronous");
    let r = motor_json(&dir, SYNCHRONOUS, &[]);
    assert_eq!(r["model"], "synchronous");
    let sp = &r["windings"]["standard"];
    assert_eq!(sp["x_d_t"].as_f64(), Some(0.3));
    // r_s from T_a = x_2 / (w r_s), x_2 = (x_d'' + x_q'') / 2.
    let r_s = 0.225 / (2.0 * PI * 50.0 * 0.15);
    assert!((sp["r_s"].as_f64().unwrap() - r_s).abs() < 1e-12);
    // Classical short-circuit constants: T_d' = T_d0' x_d'/x_d, T_d'' = T_d0'' x_d''/x_d'.
    let sc = &r["short_circuit"];
    assert!((sc["t_d_t_s"].as_f64().unwrap() - 5.0 * 0.3 / 1.8).abs() < 1e-12);
    assert!((sc["t_d_st_s"].as_f64().unwrap() - 0.03 * 0.2 / 0.3).abs() < 1e-12);
    assert!((sc["t_a_s"].as_f64().unwrap() - 0.15).abs() < 1e-12);
    // The circuit in per unit: x_md + x_ls = x_d, x_mq + x_ls = x_q.
    let pu = &r["circuit_pu"];
    let x_ls = pu["x_ls"].as_f64().unwrap();
    assert!((pu["x_md"].as_f64().unwrap() + x_ls - 1.8).abs() < 1e-12);
    assert!((pu["x_mq"].as_f64().unwrap() + x_ls - 1.2).abs() < 1e-12);
    // Beside it, the curves model (paper Table 1 by default) at standstill: T_avg(0) and
    // T_osc(0) are the polynomials' constants, 0.30 and 0.25 (the paper's Table 1).
    let p0 = &r["points"][0];
    assert!((p0["curves_average_pct"].as_f64().unwrap() - 30.0).abs() < 1e-9);
    assert!((p0["curves_oscillating_pct"].as_f64().unwrap() - 25.0).abs() < 1e-9);
    // A salient rotor with its field closed: a pulsating torque at every slip (all > 0 here).
    for p in r["points"].as_array().unwrap() {
        assert!(p["windings_pulsating_pct"].as_f64().unwrap() > 1.0, "{p}");
    }
}
