//! `[drive]` and `torsim campbell` (issue 23): crossing speeds and separation margins against
//! the frequency rules solved by hand on the closed-form two-inertia mode, and bad drive input
//! (exit 2 naming the key, nothing written).

use super::cli::{scratch, torsim};
use serde_json::Value;
use std::f64::consts::PI;

/// The paper's shorthand train (linear rubber 0.47 MN m/rad, no rings, 4-pole motor) under a
/// drive; `drive` is the `[drive]` body and its components.
fn scenario(drive: &str) -> String {
    format!(
        "name = \"drive-test\"\n[coupling]\nrubber = \"linear\"\nrubber_stiffness_nm_per_rad = 0.47e6\n\
         [absorber]\nplacement = \"none\"\n{drive}"
    )
}

const LCI: &str = r#"
[drive]
kind = "lci"
pulses_rectifier = 6
pulses_inverter = 6
speed_min_rpm = 1000.0
speed_max_rpm = 1800.0

[[drive.component]]
name = "6fm"
rule = "lci"
k = 0
m = 1
amplitude_pct = 1.0

[[drive.component]]
name = "6fs-6fm"
rule = "lci"
k = 1
m = 1
sign = -1
amplitude_table = [[1000.0, 0.5], [1800.0, 1.5]]

[[drive.component]]
name = "hum"
rule = "fixed"
frequency_hz = 25.0
amplitude_pct = 0.2
"#;

/// The two-inertia mode of the paper's data by its closed form: the gear (9.77e7 N m/rad) and
/// the rubber in series between J1 = 139 and J2 = 224 kg m^2 (SPEC.md section 2).
fn two_inertia_hz() -> f64 {
    let k: f64 = 1.0 / (1.0 / 9.77e7 + 1.0 / 0.47e6);
    (k * (139.0 + 224.0) / (139.0 * 224.0)).sqrt() / (2.0 * PI)
}

fn campbell_json(body: &str, name: &str) -> Value {
    let dir = scratch("drive");
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, body).unwrap();
    let out = torsim(&["campbell", path.to_str().unwrap(), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300)
}

#[test]
fn campbell_crossings_and_margins_equal_the_rules_solved_by_hand() {
    let v = campbell_json(&scenario(LCI), "lci");
    let c = &v["campbell"];
    let f1 = two_inertia_hz();
    let modes = c["modes"].as_array().unwrap();
    assert_eq!(
        modes.len(),
        1,
        "one flexible mode below the cut-off: {modes:?}"
    );
    assert!(close(modes[0][1].as_f64().unwrap(), f1, 1e-9));
    // f_m = p_p n / 60 with p_p = 2: n = 30 f_m.
    // 6fm: 6 f_m = f1 -> n = 30 f1 / 6 (below the range, on the ramp).
    // 6fs-6fm: |300 - 6 f_m| = f1 -> f_m = (300 -+ f1) / 6, both in the range.
    // hum: a fixed line crosses nothing.
    let expect = [
        (30.0 * f1 / 6.0, "6fm", false),
        (30.0 * (300.0 - f1) / 6.0, "6fs-6fm", true),
        (30.0 * (300.0 + f1) / 6.0, "6fs-6fm", true),
    ];
    let xs = c["crossings"].as_array().unwrap();
    assert_eq!(xs.len(), expect.len(), "{xs:?}");
    for (x, (n, name, in_range)) in xs.iter().zip(expect) {
        assert!(
            close(x["speed_rpm"].as_f64().unwrap(), n, 1e-9),
            "{x} against {n}"
        );
        assert_eq!(x["component"], name);
        assert_eq!(x["in_operating_range"], in_range);
        assert!(close(
            x["motor_frequency_hz"].as_f64().unwrap(),
            n / 30.0,
            1e-9
        ));
    }
    // Margins over 1000 to 1800 rpm (f_m 33.3 to 60 Hz): 6fm spans 200 to 360 Hz, nearest
    // 200 Hz at 1000 rpm; 6fs-6fm crosses the mode (0); hum |f1 - 25| / 25.
    let margin = |name: &str| -> (f64, f64, bool) {
        let s = c["separations"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["component"] == name)
            .unwrap();
        (
            s["margin_pct"].as_f64().unwrap(),
            s["nearest_speed_rpm"].as_f64().unwrap(),
            s["ok"].as_bool().unwrap(),
        )
    };
    let (m, n, ok) = margin("6fm");
    assert!(close(m, (200.0 - f1) / 200.0 * 100.0, 1e-9) && n == 1000.0 && ok);
    let (m, n, ok) = margin("6fs-6fm");
    assert!(m == 0.0 && close(n, 30.0 * (300.0 - f1) / 6.0, 1e-9) && !ok);
    let (m, _, ok) = margin("hum");
    assert!(close(m, (25.0 - f1) / 25.0 * 100.0, 1e-9) && ok);
    assert_eq!(c["pass"], false, "a crossing in the range fails the check");
    // The default cut-off: the highest line frequency from standstill to 1.1 x 1800 rpm
    // (6 f_m at 66 Hz = 396 Hz), plus the margin.
    assert!(close(
        c["max_frequency_hz"].as_f64().unwrap(),
        396.0 * 1.1,
        1e-12
    ));
    assert_eq!(v["drive"]["pole_pairs"], 2);
}

#[test]
fn campbell_of_a_pwm_drive_and_its_plot() {
    let pwm = r#"
[drive]
kind = "pwm"
switching_frequency_hz = 600.0
speed_min_rpm = 1200.0
speed_max_rpm = 1700.0
required_margin_pct = 5.0

[[drive.component]]
name = "fsw-12fm"
rule = "pwm"
m = 1
n = 12
sign = -1
amplitude_pct = 0.3
"#;
    let v = campbell_json(&scenario(pwm), "pwm");
    let c = &v["campbell"];
    let f1 = two_inertia_hz();
    // |600 - 12 f_m| = f1 -> f_m = (600 -+ f1) / 12, n = 30 f_m; the axis ends at 1.05 x 1700.
    let xs: Vec<f64> = c["crossings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["speed_rpm"].as_f64().unwrap())
        .collect();
    let expect = [30.0 * (600.0 - f1) / 12.0, 30.0 * (600.0 + f1) / 12.0];
    assert_eq!(xs.len(), 2, "{xs:?}");
    for (x, e) in xs.iter().zip(expect) {
        assert!(close(*x, e, 1e-9), "{x} against {e}");
    }
    // The line folds at 1500 rpm, inside the range: both crossings are in it.
    assert_eq!(c["pass"], false);
    let dir = scratch("drive-plot");
    let toml = dir.join("pwm.toml");
    std::fs::write(&toml, scenario(pwm)).unwrap();
    let png = dir.join("campbell.png");
    let out = torsim(&[
        "campbell",
        toml.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("verdict: FAIL") && text.contains("IN RANGE"),
        "{text}"
    );
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
}

#[test]
fn bad_drive_input_exits_2_naming_the_key_and_writes_nothing() {
    let lci_head = "[drive]\nkind = \"lci\"\npulses_rectifier = 6\npulses_inverter = 6\n";
    let comp =
        "[[drive.component]]\nname = \"a\"\nrule = \"lci\"\nk = 0\nm = 1\namplitude_pct = 1.0\n";
    let range = "speed_min_rpm = 1000.0\nspeed_max_rpm = 1800.0\n";
    let cases: Vec<(String, &[&str])> = vec![
        (
            format!("{lci_head}{range}[[drive.component]]\nname = \"a\"\nrule = \"sideband\"\namplitude_pct = 1.0\n"),
            &["drive.component[0].rule", "sideband", "\"lci\", \"pwm\" or \"fixed\""],
        ),
        (
            format!("{lci_head}{range}[[drive.component]]\nname = \"a\"\nrule = \"lci\"\nk = 0\nm = 1\namplitude_pct = -1.0\n"),
            &["drive.component[0].amplitude_pct", "-1", "[0, 1000]"],
        ),
        (
            format!("{lci_head}speed_min_rpm = 1800.0\nspeed_max_rpm = 1800.0\n{comp}"),
            &["drive.speed_max_rpm", "1800", "non-empty operating range"],
        ),
        (
            format!("{lci_head}speed_min_rpm = 1800.0\nspeed_max_rpm = 1000.0\n{comp}"),
            &["drive.speed_max_rpm", "1000", "above drive.speed_min_rpm"],
        ),
        (
            format!("[drive]\nkind = \"pwm\"\nswitching_frequency_hz = 50.0\n{range}[[drive.component]]\nname = \"a\"\nrule = \"pwm\"\nm = 1\nn = 2\namplitude_pct = 1.0\n"),
            &["drive.switching_frequency_hz", "50", "above the motor frequency", "60 Hz"],
        ),
        (
            format!("[drive]\nkind = \"lci\"\npulses_rectifier = 5\npulses_inverter = 6\n{range}{comp}"),
            &["drive.pulses_rectifier", "5", "6, 12, 18 or 24"],
        ),
        (
            format!("{lci_head}{range}"),
            &["drive.component", "at least one"],
        ),
        (
            format!("{lci_head}{range}[[drive.component]]\nname = \"a\"\nrule = \"lci\"\nk = 0\nm = 1\nn = 2\namplitude_pct = 1.0\n"),
            &["drive.component[0].n", "absent for rule \"lci\""],
        ),
        (
            format!("[drive]\nkind = \"vfd\"\n{range}{comp}"),
            &["drive.kind", "vfd", "\"lci\" or \"pwm\""],
        ),
        (
            format!("{lci_head}{range}{comp}[[drive.component]]\nname = \"b\"\nrule = \"fixed\"\nfrequency_hz = 20.0\namplitude_table = [[1200.0, 1.0], [1100.0, 2.0]]\n"),
            &["drive.component[1].amplitude_table[1]", "1100", "above the previous point"],
        ),
    ];
    let dir = scratch("drive-bad");
    let png = dir.join("campbell.png");
    for (i, (drive, fragments)) in cases.iter().enumerate() {
        std::fs::write(&png, "previous contents\n").unwrap();
        let path = dir.join(format!("case{i}.toml"));
        std::fs::write(&path, scenario(drive)).unwrap();
        let out = torsim(&[
            "campbell",
            path.to_str().unwrap(),
            "--plot",
            png.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "case {i}: {err}");
        assert_eq!(
            err.trim().lines().count(),
            1,
            "case {i}: one message: {err}"
        );
        for f in *fragments {
            assert!(err.contains(f), "case {i}: message lacks {f:?}: {err}");
        }
        assert!(out.stdout.is_empty(), "case {i}: nothing on stdout");
        assert_eq!(
            std::fs::read_to_string(&png).unwrap(),
            "previous contents\n",
            "case {i}"
        );
        // Every command resolves the drive: `modes` refuses the same file.
        let out = torsim(&["modes", path.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "case {i}: modes");
    }
    // A train without a drive: campbell names the missing section.
    let out = torsim(&["campbell", "paper-fig08"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("drive"));
}

/// The two-inertia train with a coupling rating, one LCI component crossing its mode in the
/// range.
const ONE_COMPONENT: &str = r#"
[drive]
kind = "lci"
pulses_rectifier = 6
pulses_inverter = 6
speed_min_rpm = 1300.0
speed_max_rpm = 1700.0

[[drive.component]]
name = "6fs-6fm"
rule = "lci"
k = 1
m = 1
sign = -1
amplitude_pct = 1.0
"#;

fn resolved(body: &str) -> torsim::model::Train {
    torsim::scenario::Scenario::from_toml_str(body, "test")
        .unwrap()
        .resolve()
        .unwrap()
}

#[test]
fn vibratory_torque_of_a_two_inertia_train_equals_its_closed_form() {
    let body = format!(
        "name = \"two-inertia\"\n[coupling]\nrubber = \"linear\"\nrubber_stiffness_nm_per_rad = 0.47e6\n\
         dynamic_magnifier = 2.5\ndamping_floor_hz = 1.0\nvibratory_torque_nm = 3000.0\n\
         [absorber]\nplacement = \"none\"\n{ONE_COMPONENT}"
    );
    let t = resolved(&body);
    let d = t.drive.as_ref().unwrap();
    let s = torsim::analysis::steady(&t, d, 81).unwrap();
    let tr = s.rated_torque_nm;
    // The coupling's torque amplitude at motor speed `n` [rpm], in closed form
    // ([`two_inertia_torque`]: SPEC.md 2's J1, J2, the gear and the rubber in series,
    // C = K_R / (M w) with the floor, the gear damper rigid).
    let expect_at = |n: f64| two_inertia_torque(n, 224.0, 1.0, tr);
    let mut peak: (f64, f64) = (0.0, 0.0);
    for p in &s.points {
        let fm = 2.0 * p.speed_rpm / 60.0;
        let f = (300.0 - 6.0 * fm).abs();
        if f == 0.0 {
            // The line's fold: a steady torque, no vibratory part (steady.rs's docs).
            assert_eq!(p.element_torque_nm[0][0], 0.0, "{} rpm", p.speed_rpm);
            continue;
        }
        let expect = expect_at(p.speed_rpm);
        let got = p.element_torque_nm[0][0];
        assert!(
            close(got, expect, 1e-9),
            "{} rpm: {got} against {expect}",
            p.speed_rpm
        );
        assert!(close(p.element_sum_nm[0], expect, 1e-12));
        assert!(close(p.element_rss_nm[0], expect, 1e-12));
        assert!(close(p.component_frequency_hz[0], f, 1e-12));
        if got > peak.0 {
            peak = (got, p.speed_rpm);
        }
    }
    // The worst value is the grid's largest refined between its neighbours: the closed form's
    // largest on a scan of 10^6 speeds over the range (1e-6, and within 0.01 rpm), at least
    // the grid's, and next to a crossing: 5 (300 -+ f_n).
    let e = &s.element_summary[0];
    let dense = (0..=1_000_000)
        .map(|i| 1300.0 + 400.0 * i as f64 / 1e6)
        .map(|n| (expect_at(n), n))
        .fold((0.0, 0.0), |a: (f64, f64), b| if b.0 > a.0 { b } else { a });
    assert!(
        close(e.worst_sum_nm, dense.0, 1e-6),
        "{} against the scan's {}",
        e.worst_sum_nm,
        dense.0
    );
    assert!(
        (e.worst_speed_rpm - dense.1).abs() <= 0.01,
        "{e:?} {dense:?}"
    );
    assert!(
        e.worst_sum_nm >= peak.0,
        "{} below the grid's {}",
        e.worst_sum_nm,
        peak.0
    );
    eprintln!(
        "worst {:.6} N m at {:.4} rpm; the scan's {:.6} at {:.4}; the grid's {:.6} at {}",
        e.worst_sum_nm, e.worst_speed_rpm, dense.0, dense.1, peak.0, peak.1
    );
    let f1 = two_inertia_hz();
    let near = [5.0 * (300.0 - f1), 5.0 * (300.0 + f1)]
        .iter()
        .map(|x| (x - e.worst_speed_rpm).abs())
        .fold(f64::INFINITY, f64::min);
    assert!(
        near <= 5.0,
        "the peak at {} rpm is within a grid step of a crossing",
        e.worst_speed_rpm
    );
    assert_eq!(e.vibratory_rating_nm, Some(3000.0));
    assert_eq!(e.ok, e.worst_sum_nm <= 3000.0);
    assert!(close(
        e.utilisation.unwrap(),
        e.worst_sum_nm / 3000.0,
        1e-12
    ));
    let w = s.worst.as_ref().unwrap();
    assert_eq!((w.0.as_str(), w.1), ("coupling", e.worst_speed_rpm));
}

/// A dense complex solve of the referred train, written here: the inertia, stiffness and
/// damping matrices assembled element by element and ring by ring, Gaussian elimination with
/// partial pivoting.
fn dense_element_torques(t: &torsim::model::Train, w: f64, force: f64) -> Vec<f64> {
    use nalgebra::Complex;
    let nn = t.nodes.len();
    let n = nn + t.rings.len();
    let mut a = vec![vec![Complex::new(0.0, 0.0); n]; n];
    for (i, node) in t.nodes.iter().enumerate() {
        a[i][i] -= w * w * node.referred_inertia();
    }
    let beta = t.stiffness_proportional_damping_s;
    let add = |a: &mut [Vec<Complex<f64>>], i: usize, j: usize, z: Complex<f64>| {
        a[i][i] += z;
        a[j][j] += z;
        a[i][j] -= z;
        a[j][i] -= z;
    };
    let mut z_el = vec![];
    for (e, el) in t.elements.iter().enumerate() {
        let n2 = t.element_ratio(e).powi(2);
        let z = Complex::new(el.linear_stiffness(), w * el.linear_damping(w, beta));
        add(&mut a, el.from, el.to, z * n2);
        z_el.push(z);
    }
    for (r, ring) in t.rings.iter().enumerate() {
        let (j, k, c) = t.ring_referred(ring);
        a[nn + r][nn + r] -= w * w * j;
        add(&mut a, ring.node, nn + r, Complex::new(k, w * c));
    }
    let mut b = vec![Complex::new(0.0, 0.0); n];
    b[0] = Complex::new(force, 0.0);
    for col in 0..n {
        let piv = (col..n)
            .max_by(|&p, &q| a[p][col].norm().total_cmp(&a[q][col].norm()))
            .unwrap();
        a.swap(col, piv);
        b.swap(col, piv);
        let pivot = a[col].clone();
        for row in col + 1..n {
            let f = a[row][col] / pivot[col];
            for (v, p) in a[row].iter_mut().zip(&pivot).skip(col) {
                *v -= f * p;
            }
            let v = b[col];
            b[row] -= f * v;
        }
    }
    let mut x = vec![Complex::new(0.0, 0.0); n];
    for row in (0..n).rev() {
        let mut s = b[row];
        for k in row + 1..n {
            s -= a[row][k] * x[k];
        }
        x[row] = s / a[row][row];
    }
    t.elements
        .iter()
        .enumerate()
        .map(|(e, el)| (z_el[e] * (x[el.from] - x[el.to]) * t.element_ratio(e)).norm())
        .collect()
}

#[test]
fn vibratory_torque_of_a_many_node_train_equals_a_dense_complex_solve() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/general-gearbox-2casing.toml"
    ))
    .unwrap();
    let drive = r#"
[drive]
kind = "pwm"
switching_frequency_hz = 900.0
speed_min_rpm = 900.0
speed_max_rpm = 1600.0

[[drive.component]]
name = "6fm"
rule = "pwm"
m = 0
n = 6
amplitude_table = [[900.0, 0.5], [1600.0, 1.5]]

[[drive.component]]
name = "fsw-18fm"
rule = "pwm"
m = 1
n = 18
sign = -1
amplitude_pct = 0.4
"#;
    let t = resolved(&format!("{text}\n{drive}"));
    assert!(t.nodes.len() >= 7 && !t.rings.is_empty());
    assert!(
        t.elements.iter().all(|e| match &e.kind {
            torsim::model::ElementKind::Coupling(c) => c.rubber_poly_nm_vs_deg().is_none(),
            _ => true,
        }),
        "linear couplings only: the dense solve takes each element's linear stiffness"
    );
    let d = t.drive.as_ref().unwrap();
    let s = torsim::analysis::steady(&t, d, 29).unwrap();
    let tr = s.rated_torque_nm;
    for p in &s.points {
        let mut sum = vec![0.0; t.elements.len()];
        for (c, comp) in d.components.iter().enumerate() {
            let f = d.frequency_hz(comp, p.speed_rpm);
            let amp = comp.amplitude_pct.pct_at(p.speed_rpm);
            assert!(close(p.component_amplitude_pct[c], amp, 1e-15));
            let expect = if f == 0.0 {
                // The fold at 1,500 rpm: no vibratory part.
                vec![0.0; t.elements.len()]
            } else {
                dense_element_torques(&t, 2.0 * PI * f, amp / 100.0 * tr)
            };
            for (e, x) in expect.iter().enumerate() {
                let got = p.element_torque_nm[e][c];
                assert!(
                    close(got, *x, 1e-9),
                    "{} rpm, {}, element {e}: {got} against {x}",
                    p.speed_rpm,
                    comp.name
                );
                sum[e] += x;
            }
        }
        for (e, x) in sum.iter().enumerate() {
            assert!(close(p.element_sum_nm[e], *x, 1e-9));
        }
    }
}

#[test]
fn a_non_linear_rubber_takes_its_tangent_at_the_operating_torque() {
    // paper-fig10's Table 2 rubber: at each speed the coupling carries the load torque
    // TL(n) s_L T_r (the paper's Table 1 curve), and the response is that of the linear
    // train whose rubber stiffness is the curve's slope there, found here by a central
    // difference on the curve solved for the deflection by Newton's method.
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/paper-fig10.toml"
    ))
    .unwrap();
    let t = resolved(&format!("{text}\n{ONE_COMPONENT}"));
    let d = t.drive.as_ref().unwrap();
    let s = torsim::analysis::steady(&t, d, 9).unwrap();
    let torsim::model::ElementKind::Coupling(c) = &t.elements[0].kind else {
        panic!("the shorthand's coupling")
    };
    let poly = c.rubber_poly_nm_vs_deg().unwrap();
    for p in &s.points {
        let n_pu = p.speed_rpm / t.motor.speed_rpm();
        let load = t.motor.load.eval(n_pu) * t.motor.load_torque_scale * s.rated_torque_nm;
        assert!(close(p.element_steady_nm[0], load, 1e-12));
        // Newton on P(x) = load from 1 deg, then the slope by a central difference.
        let mut x = 1.0;
        for _ in 0..50 {
            let (v, dv) = poly.eval_d(x);
            x -= (v - load) / dv;
        }
        let h = 1e-6;
        let k_r = (poly.eval(x + h) - poly.eval(x - h)) / (2.0 * h) * 180.0 / PI;
        let mut lin = t.clone();
        if let torsim::model::ElementKind::Coupling(cc) = &mut lin.elements[0].kind {
            cc.rubber = torsim::model::Rubber::Linear {
                stiffness_nm_per_rad: k_r,
            };
        }
        let f = d.frequency_hz(&d.components[0], p.speed_rpm);
        if f == 0.0 {
            continue;
        }
        let expect = dense_element_torques(&lin, 2.0 * PI * f, 0.01 * s.rated_torque_nm)[0];
        assert!(
            close(p.element_torque_nm[0][0], expect, 1e-6),
            "{} rpm: {} against {expect} (K_R {k_r})",
            p.speed_rpm,
            p.element_torque_nm[0][0]
        );
        assert!(!p.left_fit_range);
    }
}

#[test]
fn cli_vibratory_prints_the_worst_speed_and_refuses_bad_points() {
    let dir = scratch("vibratory");
    let path = dir.join("two.toml");
    std::fs::write(
        &path,
        format!(
            "name = \"two\"\n[coupling]\nrubber = \"linear\"\nrubber_stiffness_nm_per_rad = 0.47e6\n\
             vibratory_torque_nm = 3000.0\n[absorber]\nplacement = \"none\"\n{ONE_COMPONENT}"
        ),
    )
    .unwrap();
    let p = path.to_str().unwrap();
    let png = dir.join("v.png");
    let out = torsim(&[
        "vibratory",
        p,
        "--points",
        "41",
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("worst: coupling at") && text.contains("verdict:"),
        "{text}"
    );
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    let json: Value =
        serde_json::from_slice(&torsim(&["vibratory", p, "--points", "41", "--json"]).stdout)
            .unwrap();
    assert_eq!(json["steady"]["points"].as_array().unwrap().len(), 41);
    std::fs::write(&png, "previous contents\n").unwrap();
    let out = torsim(&[
        "vibratory",
        p,
        "--points",
        "1",
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("points") && err.contains("[2, 100000]"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(&png).unwrap(),
        "previous contents\n"
    );
}

// ---- The speed-controlled ramp (issue 23 item 4) ----

/// The paper's shorthand train (linear rubber, `M` = 8, the magnifier's floor at the coupling
/// mode's own frequency) on a PWM drive whose one component runs at the motor frequency
/// (`f = f_m`, 5 % rated), ramped through its crossing with the coupling mode (352.5 rpm on a
/// 4-pole motor) from 300 to 400 rpm at `rate` rpm/s; `integrator` and `dt_s` in
/// `[simulation]`.
fn ramp_scenario(rate: f64, integrator: &str, dt: f64) -> String {
    format!(
        "name = \"ramp-test\"\n[coupling]\nrubber = \"linear\"\nrubber_stiffness_nm_per_rad = 0.47e6\n\
         dynamic_magnifier = 8.0\ndamping_floor_hz = {f1}\n[absorber]\nplacement = \"none\"\n\
         [simulation]\nintegrator = \"{integrator}\"\ndt_s = {dt}\n\
         [drive]\nkind = \"pwm\"\nswitching_frequency_hz = 1000.0\nspeed_min_rpm = 300.0\n\
         speed_max_rpm = 400.0\n[drive.ramp]\nrate_rpm_per_s = {rate}\nbandwidth_hz = 1.0\n\
         [[drive.component]]\nname = \"fm\"\nrule = \"pwm\"\nm = 0\nn = 1\namplitude_pct = 5.0\n",
        f1 = two_inertia_hz(),
    )
}

/// The ramp of [`ramp_scenario`] integrated by a plain classical RK4 loop written here, at
/// `dt` (the scenario's numbers: SPEC.md section 2's inertias and gear, the rubber's linear
/// stiffness with the magnifier law at its floor, Table 1's load on the compressor): the
/// largest total coupling torque [N m]. The speed loop `K_p (w_ref - w_rigid) + K_i z`,
/// `z' = w_ref - w_rigid`, reads the rigid speed `(J1 w1 + J2 w2) / (J1 + J2)`, with
/// `K_p = 2 w_n J`, `K_i = w_n^2 J` at `w_n = 2 pi 1 Hz`; the component's phase is
/// `2 int w_ref dt` (`n = 1`, two pole pairs), in closed form.
fn ramp_by_hand(rate: f64, dt: f64) -> f64 {
    let (j1, j2) = (139.0, 224.0);
    let j = j1 + j2;
    let kr = 0.47e6;
    let k = 1.0 / (1.0 / 9.77e7 + 1.0 / kr);
    let c = kr / (8.0 * 2.0 * PI * two_inertia_hz());
    let t_r = resolved(&ramp_scenario(rate, "newmark", 5e-4))
        .motor
        .rated_torque_nm();
    let w_syn = 2.0 * PI * 50.0 / 2.0;
    let rpm = PI / 30.0;
    let (w_from, alpha) = (300.0 * rpm, rate * rpm);
    let t_end = 100.0 / rate;
    let wn = 2.0 * PI * 1.0;
    let (kp, ki) = (2.0 * wn * j, wn * wn * j);
    let amp = 0.05 * t_r;
    let load = |w: f64| {
        let n = (w / w_syn).clamp(0.0, 1.1);
        t_r * torsim::model::curves::TABLE1_LOAD.eval(n) * (w / 0.1).tanh()
    };
    let w_ref = |t: f64| w_from + alpha * t.min(t_end);
    let phase = |t: f64| 2.0 * (w_from * t + 0.5 * alpha * t * t);
    // State: motor speed, compressor speed, twist, the loop's integral.
    let rates = |t: f64, y: [f64; 4]| -> [f64; 4] {
        let [w1, w2, q, z] = y;
        let w_rigid = (j1 * w1 + j2 * w2) / j;
        let tm = kp * (w_ref(t) - w_rigid) + ki * z + amp * phase(t).sin();
        let tc = k * q + c * (w1 - w2);
        [
            (tm - tc) / j1,
            (tc - load(w2)) / j2,
            w1 - w2,
            w_ref(t) - w_rigid,
        ]
    };
    let t0 = load(w_from) + j2 * alpha;
    let mut y = [w_from, w_from, t0 / k, (load(w_from) + j * alpha) / ki];
    let steps = (t_end / dt).round() as usize;
    let mut peak = f64::NEG_INFINITY;
    for s in 0..steps {
        let t = s as f64 * dt;
        let add = |y: [f64; 4], d: [f64; 4], h: f64| std::array::from_fn(|i| y[i] + h * d[i]);
        let k1 = rates(t, y);
        let k2 = rates(t + dt / 2.0, add(y, k1, dt / 2.0));
        let k3 = rates(t + dt / 2.0, add(y, k2, dt / 2.0));
        let k4 = rates(t + dt, add(y, k3, dt));
        y = std::array::from_fn(|i| y[i] + dt / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]));
        peak = peak.max(k * y[2] + c * (y[0] - y[1]));
    }
    peak
}

/// The steady twist amplitude of the coupling at the crossing, the largest over the motor
/// speed of the closed-form two-inertia response to the component `F e^{i w t}` on the motor,
/// `|q| = F J2 / |K (J1 + J2) - w^2 J1 J2 + i w C (J1 + J2)|`, `w = 2 pi f_m` [rad].
fn steady_peak_twist(t_r: f64) -> f64 {
    let (j1, j2) = (139.0, 224.0);
    let kr = 0.47e6;
    let k = 1.0 / (1.0 / 9.77e7 + 1.0 / kr);
    let c = kr / (8.0 * 2.0 * PI * two_inertia_hz());
    let amp = 0.05 * t_r;
    (0..=200_000)
        .map(|i| {
            let n = 300.0 + 100.0 * i as f64 / 200_000.0;
            let w = 2.0 * PI * 2.0 * n / 60.0;
            let re = k * (j1 + j2) - w * w * j1 * j2;
            let im = w * c * (j1 + j2);
            amp * j2 / (re * re + im * im).sqrt()
        })
        .fold(0.0, f64::max)
}

fn ramp_params(rate: f64, integrator: &str, dt: f64) -> torsim::model::SolverParams<f64> {
    torsim::model::SolverParams::from_train(&resolved(&ramp_scenario(rate, integrator, dt)))
}

#[test]
fn a_slow_ramp_approaches_the_steady_peak_and_every_rate_agrees_with_an_independent_integration() {
    let t_r = resolved(&ramp_scenario(6.0, "newmark", 5e-4))
        .motor
        .rated_torque_nm();
    let steady = steady_peak_twist(t_r);
    let rates = [96.0, 24.0, 6.0];
    let mut shares = vec![];
    for &rate in &rates {
        let p = ramp_params(rate, "newmark", 5e-4);
        let out = torsim::engine::simulate(&p);
        assert_eq!(out.status, torsim::solver::Status::Ok, "{rate}");
        // SPEC.md 4.1: a peak within 1e-3 of the reference (here the hand-written RK4 at
        // 20 us, whose own error is below 1e-6).
        let by_hand = ramp_by_hand(rate, 2e-5);
        let got = out.metrics.max_coupling_torque_pct / 100.0 * t_r;
        assert!(
            close(got, by_hand, 1e-3),
            "rate {rate}: {got} against {by_hand}"
        );
        // The explicit step on the same ramp.
        let rk = torsim::engine::simulate(&ramp_params(rate, "rk4", 1e-3));
        let got_rk = rk.metrics.max_coupling_torque_pct / 100.0 * t_r;
        assert!(
            close(got_rk, by_hand, 1e-3),
            "rk4, rate {rate}: {got_rk} against {by_hand}"
        );
        // The composed order-4 step (its middle substep runs backward in time: the drive's
        // phases and reference are taken at each substep's own instant).
        let nm4 = torsim::engine::simulate(&ramp_params(rate, "newmark4", 1e-3));
        let got_nm4 = nm4.metrics.max_coupling_torque_pct / 100.0 * t_r;
        assert!(
            close(got_nm4, by_hand, 1e-3),
            "newmark4, rate {rate}: {got_nm4} against {by_hand}"
        );
        // The f32 path (the GPU's precision: phases wrapped and split, twists and speeds
        // split) within the cross-check tolerance of peaks (README, "GPU agreement": 0.5 %).
        let t = resolved(&ramp_scenario(rate, "newmark", 5e-4));
        let f32_out = torsim::engine::simulate(&torsim::model::SolverParams::<f32>::from_train(&t));
        let got32 = f32_out.metrics.max_coupling_torque_pct / 100.0 * t_r;
        assert!(
            close(got32, got, 5e-3),
            "f32, rate {rate}: {got32} against {got}"
        );
        eprintln!(
            "  f32: {got32:.3} N m ({:.1e} from f64)",
            (got32 / got - 1.0).abs()
        );
        let amplitude = out.metrics.max_pp_deflection_deg / 2.0 / torsim::model::DEG_PER_RAD;
        shares.push(amplitude / steady);
        eprintln!(
            "rate {rate} rpm/s: peak torque {got:.3} N m (by hand {by_hand:.3}, rk4 {got_rk:.3}, \
             newmark4 {got_nm4:.3}), \
             twist amplitude {:.4e} rad, {:.4} of the steady peak",
            amplitude,
            amplitude / steady
        );
    }
    // Slower, closer: the passage's amplitude grows toward the steady peak and stays below it.
    assert!(shares.windows(2).all(|w| w[1] > w[0]), "{shares:?}");
    assert!(shares[2] > 0.98 && shares[2] < 1.0 + 1e-3, "{shares:?}");
    // The lanes take the ramps together (ends at different times, refills) as each alone.
    let batch: Vec<_> = rates
        .iter()
        .map(|&r| ramp_params(r, "newmark", 5e-4))
        .collect();
    let lanes = torsim::engine::run_lanes(&batch);
    for (p, l) in batch.iter().zip(&lanes) {
        let s = torsim::engine::simulate(p);
        assert_eq!(
            s.metrics.max_coupling_torque_pct,
            l.metrics.max_coupling_torque_pct
        );
        assert_eq!(
            s.metrics.max_pp_deflection_deg,
            l.metrics.max_pp_deflection_deg
        );
    }
}

#[test]
fn bad_ramp_input_exits_2_naming_the_key_and_writes_nothing() {
    let good = ramp_scenario(24.0, "newmark", 5e-4);
    let cases: Vec<(String, &[&str])> = vec![
        (
            good.replace("rate_rpm_per_s = 24", "rate_rpm_per_s = 0"),
            &["drive.ramp.rate_rpm_per_s", "(0, 100000]"],
        ),
        (
            good.replace("[drive.ramp]\n", "[drive.ramp]\nfrom_rpm = 400.0\n"),
            &["drive.ramp.to_rpm", "other than drive.ramp.from_rpm"],
        ),
        (
            good.replace("bandwidth_hz = 1.0", "bandwidth_hz = 12.0"),
            &[
                "drive.ramp.bandwidth_hz",
                "12",
                "below the train's first torsional mode",
                "11.7",
            ],
        ),
        (
            good.replace("dt_s = 0.0005", "dt_s = 0.005"),
            &["simulation.dt_s", "0.005", "20 steps a cycle", "13.33"],
        ),
        (
            good.replace("[simulation]\n", "[simulation]\nt_end_s = 5.0\n"),
            &["simulation.t_end_s", "absent with [drive.ramp]"],
        ),
        (
            good.replace(&format!("damping_floor_hz = {}\n", two_inertia_hz()), ""),
            &["coupling.damping_floor_hz", "1", "mode frequency (11.75"],
        ),
        (
            good.replace("bandwidth_hz = 1.0", "bandwidth_hz = 1.0\nbandwith = 2.0"),
            &["bandwith"],
        ),
        (
            good.replace(
                "[simulation]\n",
                "[simulation]\nstep_control = \"adaptive\"\n",
            ),
            &["simulation.step_control", "\"fixed\" with [drive.ramp]"],
        ),
    ];
    let dir = scratch("ramp-bad");
    let json = dir.join("trace.csv");
    for (i, (body, fragments)) in cases.iter().enumerate() {
        assert_ne!(body, &good, "case {i} changes the scenario");
        std::fs::write(&json, "previous contents\n").unwrap();
        let path = dir.join(format!("case{i}.toml"));
        std::fs::write(&path, body).unwrap();
        let out = torsim(&[
            "simulate",
            path.to_str().unwrap(),
            "--trace",
            json.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "case {i}: {err}");
        for f in *fragments {
            assert!(err.contains(f), "case {i}: message lacks {f:?}: {err}");
        }
        assert_eq!(
            std::fs::read_to_string(&json).unwrap(),
            "previous contents\n",
            "case {i}"
        );
    }
}

#[test]
fn a_study_of_a_ramp_varies_the_components_amplitude_and_warns_of_no_pull_in() {
    // The linear ramp's twist swing is proportional to the component's amplitude: the study's
    // spread of the swing is the amplitude's (the dotted key reaches the component by name).
    let body = format!(
        "{}[study]\nsamples = 16\nseed = 1\nsampler = \"sobol\"\n[[study.vary]]\n\
         key = \"drive.component.fm.amplitude_pct\"\ndist = \"uniform\"\nrel_lo = 0.5\nrel_hi = 1.5\n",
        ramp_scenario(24.0, "newmark", 5e-4)
    );
    let dir = scratch("ramp-study");
    let path = dir.join("ramp.toml");
    std::fs::write(&path, body).unwrap();
    let out_dir = dir.join("study");
    let out = torsim(&[
        "study",
        path.to_str().unwrap(),
        "--backend",
        "cpu",
        "--out",
        out_dir.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    // A ramp has no pull-in to miss: no warning.
    assert_eq!(
        v["warnings"].as_array().unwrap().len(),
        0,
        "{}",
        v["warnings"]
    );
    let col = |name: &str| {
        v["summary"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["column"] == name)
            .unwrap_or_else(|| panic!("no column {name}"))["summary"]
            .clone()
    };
    let (amp, pp) = (
        col("drive.component.fm.amplitude_pct"),
        col("max_pp_deflection_deg"),
    );
    let ratio = |s: &Value| s["max"].as_f64().unwrap() / s["min"].as_f64().unwrap();
    assert!(ratio(&amp) > 2.0, "{amp}");
    assert!(close(ratio(&pp), ratio(&amp), 1e-4), "{pp} against {amp}");
}

/// The coupling's steady torque amplitude of the two-inertia train (compressor inertia `j2`)
/// under one LCI component `|300 - 6 f_m|` of `amp_pct` % rated, at motor speed `n` [rpm], in
/// closed form (the magnifier `M` = 2.5, the floor 1 Hz; `tr` the rated torque):
/// `[z - w^2 J1, -z; -z, z - w^2 J2] X = [F, 0]` by Cramer's rule, `T = z (X1 - X2)`.
fn two_inertia_torque(n: f64, j2: f64, amp_pct: f64, tr: f64) -> f64 {
    let (j1, kg, kr, mag) = (139.0, 9.77e7, 0.47e6, 2.5);
    let k = 1.0 / (1.0 / kg + 1.0 / kr);
    let f = (300.0 - 6.0 * 2.0 * n / 60.0).abs();
    if f == 0.0 {
        return 0.0;
    }
    let w = 2.0 * PI * f;
    let c = kr / (mag * w.max(2.0 * PI));
    let z = nalgebra::Complex::new(k, w * c);
    let det = (z - w * w * j1) * (z - w * w * j2) - z * z;
    (z * (amp_pct / 100.0 * tr * (-w * w * j2) / det)).norm()
}

#[test]
fn a_study_carries_the_steady_range_into_its_columns_exceedances_reliability_and_page() {
    // The two-inertia train on one LCI component (no ramp: each sample integrates the motor's
    // start-up, and carries its drive's steady range), the compressor inertia and the
    // component's amplitude varied, T_KW set inside the spread of the steady torque.
    let t_kw = 235.0;
    let body = format!(
        "name = \"two-inertia-study\"\n[coupling]\nrubber = \"linear\"\nrubber_stiffness_nm_per_rad = 0.47e6\n\
         dynamic_magnifier = 2.5\ndamping_floor_hz = 1.0\nvibratory_torque_nm = {t_kw}\n\
         [absorber]\nplacement = \"none\"\n{ONE_COMPONENT}\n[study]\nsamples = 12\nseed = 2\n\
         sampler = \"sobol\"\n[[study.vary]]\nkey = \"train.compressor_inertia_kgm2\"\n\
         dist = \"uniform\"\nrel_lo = 0.9\nrel_hi = 1.1\n[[study.vary]]\n\
         key = \"drive.component.6fs-6fm.amplitude_pct\"\ndist = \"uniform\"\nrel_lo = 0.5\nrel_hi = 1.5\n"
    );
    let tr = resolved(&body).motor.rated_torque_nm();
    let dir = scratch("steady-study");
    let scen = dir.join("s.toml");
    std::fs::write(&scen, &body).unwrap();
    let (sd, report, rel) = (dir.join("study"), dir.join("report"), dir.join("rel"));
    for args in [
        vec![
            "study",
            scen.to_str().unwrap(),
            "--backend",
            "cpu",
            "--out",
            sd.to_str().unwrap(),
        ],
        vec![
            "report",
            sd.to_str().unwrap(),
            "--out",
            report.to_str().unwrap(),
        ],
    ] {
        let o = torsim(&args);
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let samples = torsim::study::table::read_parquet(&sd.join("samples.parquet"), None).unwrap();
    let col = |c: &str| -> Vec<f64> {
        samples
            .column(c)
            .unwrap()
            .f64()
            .unwrap()
            .iter()
            .map(|x| x.unwrap())
            .collect()
    };
    let (j2s, amps) = (
        col("train.compressor_inertia_kgm2"),
        col("drive.component.6fs-6fm.amplitude_pct"),
    );
    let (worst, at) = (
        col("elem_coupling_steady_vibratory_torque_nm"),
        col("elem_coupling_steady_vibratory_speed_rpm"),
    );
    let (margin, crossings) = (col("drive_min_margin_pct"), col("drive_crossings_in_range"));
    let mut above = 0u64;
    for i in 0..worst.len() {
        // Each sample's worst against the closed form's largest on 4e5 speeds (1e-6).
        let (best, n_best) = (0..=400_000)
            .map(|k| 1300.0 + 400.0 * k as f64 / 4e5)
            .map(|n| (two_inertia_torque(n, j2s[i], amps[i], tr), n))
            .fold((0.0, 0.0), |a: (f64, f64), b| if b.0 > a.0 { b } else { a });
        assert!(
            close(worst[i], best, 1e-6),
            "sample {i}: {} against {best}",
            worst[i]
        );
        assert!(
            (at[i] - n_best).abs() <= 0.01,
            "sample {i}: {} against {n_best}",
            at[i]
        );
        // The mode's two crossings 5 (300 -+ f_1) are in the range whatever J2: margin 0.
        let f1 = (1.0 / (1.0 / 9.77e7 + 1.0 / 0.47e6) * (139.0 + j2s[i]) / (139.0 * j2s[i])).sqrt()
            / (2.0 * PI);
        assert!(5.0 * (300.0 + f1) < 1700.0 && 5.0 * (300.0 - f1) > 1300.0);
        assert_eq!((margin[i], crossings[i]), (0.0, 2.0), "sample {i}");
        above += (worst[i] > t_kw) as u64;
    }
    assert!(
        above > 0 && above < worst.len() as u64,
        "T_KW splits the samples: {above}"
    );
    // The exceedance row counts them.
    let ex = torsim::study::table::read_parquet(&sd.join("exceedance.parquet"), None).unwrap();
    let names = ex.column("limit_name").unwrap().str().unwrap().clone();
    let counts = ex.column("exceedances").unwrap().u64().unwrap().clone();
    let row = names
        .iter()
        .position(|x| x == Some("elem_coupling_steady_vibratory_rating"))
        .expect("the steady range's exceedance row");
    assert_eq!(counts.get(row), Some(above));
    // The assessment page's row states the same share.
    let page = std::fs::read_to_string(report.join("two-inertia-study_assessment.md")).unwrap();
    let line = page
        .lines()
        .find(|l| l.contains("steady vibratory torque over the drive's range"))
        .unwrap_or_else(|| panic!("no steady row in\n{page}"));
    let share = above as f64 / worst.len() as f64;
    assert!(line.contains(&format!("T_KW {t_kw:.0} N m")), "{line}");
    assert!(
        line.contains(&format!("{share:.4}")) || line.contains(&format!("{share:.3}")),
        "{share} in {line}"
    );
    assert!(
        page.contains("separation of every mode from the drive's components"),
        "{page}"
    );
    // `reliability` takes the column as a limit: crude Monte-Carlo of 16 start-ups, whose
    // failures are the samples above T_KW (its own samples.parquet, recounted).
    let o = torsim(&[
        "reliability",
        scen.to_str().unwrap(),
        "--limit",
        &format!("elem_coupling_steady_vibratory_torque_nm>{t_kw}"),
        "--method",
        "mc",
        "--level-samples",
        "16",
        "--backend",
        "cpu",
        "--out",
        rel.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: Value =
        serde_json::from_str(&std::fs::read_to_string(rel.join("reliability.json")).unwrap())
            .unwrap();
    let rs = torsim::study::table::read_parquet(&rel.join("samples.parquet"), None).unwrap();
    let v: Vec<f64> = rs
        .column("elem_coupling_steady_vibratory_torque_nm")
        .unwrap()
        .f64()
        .unwrap()
        .iter()
        .map(|x| x.unwrap())
        .collect();
    let k = v.iter().filter(|&&x| x > t_kw).count() as f64;
    let p = r["p_f"].as_f64().unwrap();
    assert!(
        close(p, k / v.len() as f64, 1e-12),
        "p_f {p}, {k} of {}",
        v.len()
    );
    // The fleet: a unit of this scenario with its study's 12 samples (the same sampler and
    // seed, so the same trains) gives the study's share above T_KW as `p_steady_vibratory`.
    let fleet = dir.join("fleet.csv");
    std::fs::write(
        &fleet,
        format!(
            "unit_id,scenario,samples,coupling_rating_pct\nU1,{},12,130\n",
            scen.display()
        ),
    )
    .unwrap();
    let o = torsim(&[
        "fleet",
        fleet.to_str().unwrap(),
        "--backend",
        "cpu",
        "--out",
        dir.join("fleet").to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let f: Value = serde_json::from_slice(&o.stdout).unwrap();
    let u = &f["units"][0];
    assert_eq!(u["p_steady_vibratory"].as_f64(), Some(share), "{u}");
    assert!(u["p_steady_vibratory_hi"].as_f64().unwrap() > share);
}
