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
