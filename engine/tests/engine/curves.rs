//! The paper's tables read as SPEC.md section 2 fixes them: the Table 1 torque-speed curves
//! must reproduce the values read off the paper's Fig. 5 (to 0.005 p.u., SPEC.md section 2),
//! and the Table 2 torque row's slope at zero deflection must be 5.38 kN m/deg = 0.308e6 N m/rad
//! (SPEC.md section 1), both as a bare polynomial and as the coupling element's tangent.

use torsim_engine::model::coupling::rubber_poly_torque;
use torsim_engine::model::curves::{TABLE1_AVG, TABLE1_LOAD, TABLE1_OSC, TABLE2_TORQUE_KNM};
use torsim_engine::model::DEG_PER_RAD;
use torsim_engine::scenario::Scenario;

/// Tolerance on every Fig. 5 value [p.u.] (SPEC.md section 2: "these values to 0.005").
const FIG5_TOL: f64 = 0.005;

#[test]
fn average_torque_standstill() {
    // Fig. 5: 0.30 p.u. at standstill.
    let v = TABLE1_AVG.eval(0.0);
    eprintln!("Tavg(0) = {v}");
    assert!((v - 0.30).abs() <= FIG5_TOL, "Tavg(0) = {v}");
}

#[test]
fn average_torque_synchronous() {
    // Fig. 5: 0.60 p.u. at synchronous speed.
    let v = TABLE1_AVG.eval(1.0);
    eprintln!("Tavg(1) = {v}");
    assert!((v - 0.60).abs() <= FIG5_TOL, "Tavg(1) = {v}");
}

#[test]
fn average_torque_peak() {
    // Fig. 5: peak of 0.87 p.u. near 0.88 p.u. speed. The maximum is searched on a grid of
    // 1e-5 p.u. over [0, 1] (grid error in the location 5e-6, far below the 0.01 tolerance; in
    // the value second order, ~1e-9). Tolerances: value 0.005 (SPEC), location 0.01 p.u.
    let (mut n_max, mut v_max) = (0.0, f64::MIN);
    for i in 0..=100_000 {
        let n = i as f64 * 1e-5;
        let v = TABLE1_AVG.eval(n);
        if v > v_max {
            (n_max, v_max) = (n, v);
        }
    }
    eprintln!("Tavg peak {v_max} at n = {n_max}");
    assert!((v_max - 0.87).abs() <= FIG5_TOL, "peak value {v_max}");
    assert!((n_max - 0.88).abs() <= 0.01, "peak speed {n_max}");
    // The peak is a true interior maximum (not the end of the grid): derivative changes sign.
    assert!(TABLE1_AVG.eval_d(n_max - 0.005).1 > 0.0 && TABLE1_AVG.eval_d(n_max + 0.005).1 < 0.0);
}

#[test]
fn oscillating_torque_standstill() {
    // Fig. 5: oscillating amplitude 0.25 p.u. at standstill.
    let v = TABLE1_OSC.eval(0.0);
    eprintln!("Tosc(0) = {v}");
    assert!((v - 0.25).abs() <= FIG5_TOL, "Tosc(0) = {v}");
}

#[test]
fn oscillating_torque_synchronous() {
    // Fig. 5: oscillating amplitude rising to 0.87 p.u. at n = 1.
    let v = TABLE1_OSC.eval(1.0);
    eprintln!("Tosc(1) = {v}");
    assert!((v - 0.87).abs() <= FIG5_TOL, "Tosc(1) = {v}");
}

#[test]
fn load_torque_standstill() {
    // Fig. 5: load 0.07 p.u. at standstill.
    let v = TABLE1_LOAD.eval(0.0);
    eprintln!("TL(0) = {v}");
    assert!((v - 0.07).abs() <= FIG5_TOL, "TL(0) = {v}");
}

#[test]
fn load_torque_synchronous() {
    // Fig. 5: load rising to 0.30 p.u. at n = 1.
    let v = TABLE1_LOAD.eval(1.0);
    eprintln!("TL(1) = {v}");
    assert!((v - 0.30).abs() <= FIG5_TOL, "TL(1) = {v}");
}

#[test]
fn curve_descending_reading_matches_naive_powers() {
    // The "descending powers" reading (A0 multiplies n^8), checked against a naive power sum
    // written here (no Horner): at n = 0.37 the two agree to rounding, 1e-12 absolute (values
    // are O(1), the terms O(100), so rounding is ~1e-13).
    for poly in [TABLE1_AVG, TABLE1_OSC, TABLE1_LOAD] {
        let n: f64 = 0.37;
        let naive: f64 = (0..9).map(|i| poly.0[i] * n.powi(8 - i as i32)).sum();
        assert!(
            (poly.eval(n) - naive).abs() < 1e-12,
            "{} vs {naive}",
            poly.eval(n)
        );
    }
}

#[test]
fn rubber_slope_table2_zero() {
    // SPEC.md section 1: the Table 2 torque row's slope at zero deflection is 5.38 kN m/deg,
    // i.e. 5.38e3 * 180/pi = 0.3083e6 N m/rad, quoted as 0.308e6. Tolerance 0.5 % (the quoted value has three digits; 0.3083 vs 0.308 is 0.08 %).
    let slope_knm_per_deg = TABLE2_TORQUE_KNM.eval_d(0.0).1;
    let slope_nm_per_rad = slope_knm_per_deg * 1e3 * DEG_PER_RAD;
    eprintln!("Table 2 slope at 0: {slope_knm_per_deg} kN m/deg = {slope_nm_per_rad} N m/rad");
    assert!((slope_knm_per_deg - 5.38).abs() <= 0.005 * 5.38);
    assert!((slope_nm_per_rad - 0.308e6).abs() <= 0.005 * 0.308e6);
}

#[test]
fn rubber_slope_element_tangent_zero() {
    // The coupling element built from the paper-table2 scenario (P(0) removed, N m vs deg)
    // must have tangent stiffness 0.308e6 N m/rad at zero deflection (0.5 %), and zero torque.
    let train = Scenario::preset("paper-fig10").unwrap().resolve().unwrap();
    let poly = train
        .main_coupling()
        .unwrap()
        .rubber_shifted::<f64>()
        .expect("polynomial rubber");
    let (t, k, _) = rubber_poly_torque(&poly, 0.0);
    eprintln!("element at 0: T = {t}, k = {k}");
    assert_eq!(t, 0.0, "T_R(0) must be exactly zero (P(0) removed)");
    assert!((k - 0.308e6).abs() <= 0.005 * 0.308e6, "k(0) = {k}");
    // Oddness: T_R(-d) = -T_R(d) exactly (sign applied to P(|d|)), k even.
    let d = 1.3 / DEG_PER_RAD;
    let (tp, kp, _) = rubber_poly_torque(&poly, d);
    let (tm, km, _) = rubber_poly_torque(&poly, -d);
    assert_eq!(tp, -tm);
    assert_eq!(kp, km);
}
