//! Risk answers: the sensitivity estimators against the Ishigami function and a linear model
//! (known indices), an input without effect on the real start-up path, the Morris effects of a
//! linear model, the S-N damage of a hand-counted load history (with stress factor, stress
//! concentration and endurance limit, CPU and GPU), the mistuning band, the fleet ranking, the
//! fleet file's bad input, and the report files.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use std::path::PathBuf;
use std::process::Command;
use torsim::backend::{Backend, CpuF64};
use torsim::metrics::rainflow::Rainflow;
use torsim::model::SolverParams;
use torsim::risk::sensitivity::{
    given_data, morris_design, morris_effects, saltelli_design, saltelli_indices, MORRIS_DELTA,
};
use torsim::risk::{run_sensitivity, study_for};
use torsim::scenario::{FatigueSpec, Scenario};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("torsim-risk-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn saltelli_recovers_the_ishigami_indices() {
    // Ishigami (a = 7, b = 0.1) on U(-pi, pi)^3: closed-form variances (Sobol' and Levitan 1999).
    let (a, b) = (7.0f64, 0.1f64);
    let pi4 = PI.powi(4);
    let pi8 = PI.powi(8);
    let v1 = 0.5 * (1.0 + b * pi4 / 5.0).powi(2);
    let v2 = a * a / 8.0;
    let v13 = b * b * pi8 * (1.0 / 18.0 - 1.0 / 50.0);
    let v = v1 + v2 + v13;
    let s1_true = [v1 / v, v2 / v, 0.0];
    let st_true = [(v1 + v13) / v, v2 / v, v13 / v];
    let n = 8192;
    let pts = saltelli_design(5, n, 3);
    assert_eq!(pts.len(), n * 5);
    let f: Vec<f64> = pts
        .iter()
        .map(|u| {
            let x: Vec<f64> = u.iter().map(|&u| -PI + 2.0 * PI * u).collect();
            x[0].sin() + a * x[1].sin().powi(2) + b * x[2].powi(4) * x[0].sin()
        })
        .collect();
    let (s1, st, used) = saltelli_indices(&f, 3, 5);
    assert_eq!(used, n);
    for i in 0..3 {
        // The 95 % bootstrap interval must hold the true value (plus 0.005 for the percentile
        // interval's own sampling error at 500 replicates).
        assert!(
            s1[i].lo - 0.005 <= s1_true[i] && s1_true[i] <= s1[i].hi + 0.005,
            "S1_{i}: {:?} vs {}",
            s1[i],
            s1_true[i]
        );
        assert!(
            st[i].lo - 0.005 <= st_true[i] && st_true[i] <= st[i].hi + 0.005,
            "ST_{i}: {:?} vs {}",
            st[i],
            st_true[i]
        );
        assert!(
            (s1[i].value - s1_true[i]).abs() < 0.03 && (st[i].value - st_true[i]).abs() < 0.03,
            "input {i}"
        );
    }
}

#[test]
fn linear_model_indices_are_exact() {
    // y = sum b_i x_i, x_i ~ U(lo_i, hi_i) independent: S1_i = ST_i = b_i^2 var_i / sum.
    let b = [2.0f64, -1.0, 0.5, 0.0];
    let lo = [0.0f64, 1.0, -2.0, 5.0];
    let hi = [1.0f64, 4.0, 2.0, 6.0];
    let var: Vec<f64> = (0..4).map(|i| (hi[i] - lo[i]).powi(2) / 12.0).collect();
    let total: f64 = (0..4).map(|i| b[i] * b[i] * var[i]).sum();
    let model = |u: &[f64]| -> f64 {
        (0..4)
            .map(|i| b[i] * (lo[i] + (hi[i] - lo[i]) * u[i]))
            .sum()
    };
    let pts = saltelli_design(9, 4096, 4);
    let f: Vec<f64> = pts.iter().map(|u| model(u)).collect();
    let (s1, st, _) = saltelli_indices(&f, 4, 9);
    for i in 0..4 {
        let t = b[i] * b[i] * var[i] / total;
        assert!(
            s1[i].lo - 0.005 <= t && t <= s1[i].hi + 0.005,
            "S1_{i} {:?} vs {t}",
            s1[i]
        );
        assert!(
            st[i].lo - 0.005 <= t && t <= st[i].hi + 0.005,
            "ST_{i} {:?} vs {t}",
            st[i]
        );
    }
    // An input without effect: ST is exactly 0 (f(AB_i) == f(A) bit for bit).
    assert_eq!(st[3].value, 0.0);

    // Morris: the elementary effect of a linear model in unit coordinates is b_i (hi_i - lo_i)
    // on every trajectory: mu* = |b_i| (hi_i - lo_i), sigma = 0.
    let (pts, moves) = morris_design(3, 50, 4);
    assert!(pts.iter().flatten().all(|u| (0.0..=1.0).contains(u)));
    let f: Vec<f64> = pts.iter().map(|u| model(u)).collect();
    let (mu, sigma, r) = morris_effects(&f, &moves, 4, 3);
    assert_eq!(r, 50);
    for i in 0..4 {
        let want = b[i].abs() * (hi[i] - lo[i]);
        assert!(
            (mu[i].value - want).abs() < 1e-9 * want.max(1.0),
            "mu*_{i} {} vs {want}",
            mu[i].value
        );
        assert!(sigma[i] < 1e-9, "sigma_{i} {}", sigma[i]);
    }
    assert_eq!(MORRIS_DELTA, 0.5);

    // Given data: SRC_i = b_i sd_i / sd_y exactly for a noise-free linear model (population
    // values), within the bootstrap interval of the estimate from 5000 random samples.
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let x: Vec<Vec<f64>> = (0..4)
        .map(|i| {
            (0..5000)
                .map(|_| lo[i] + (hi[i] - lo[i]) * rng.random::<f64>())
                .collect()
        })
        .collect();
    let y: Vec<f64> = (0..5000)
        .map(|r| (0..4).map(|i| b[i] * x[i][r]).sum())
        .collect();
    let (src, prcc, r2) = given_data(&x, &y, 2);
    assert!((r2 - 1.0).abs() < 1e-9, "R^2 {r2}");
    for i in 0..4 {
        let t = b[i] * var[i].sqrt() / total.sqrt();
        assert!(
            src[i].lo - 0.01 <= t && t <= src[i].hi + 0.01,
            "SRC_{i} {:?} vs {t}",
            src[i]
        );
        // PRCC has the sign of the effect, and is near 0 for the inert input.
        if b[i] != 0.0 {
            assert_eq!(prcc[i].value.signum(), b[i].signum(), "PRCC_{i}");
        } else {
            assert!(prcc[i].value.abs() < 0.05, "PRCC_{i} {}", prcc[i].value);
        }
    }
}

#[test]
fn saltelli_on_start_ups_gives_zero_to_an_input_without_effect() {
    // `fatigue.reference_cycles` changes only the damage: its indices for the peak coupling
    // torque are exactly 0 on the real start-up path, and positive for the damage.
    let text = r#"
name = "sens"
[coupling]
rubber_stiffness_nm_per_rad = 0.987e6
[absorber]
placement = "dual"
[simulation]
dt_s = 1e-3
t_end_s = 3.0
[study]
[[study.vary]]
key = "train.motor_inertia_kgm2"
dist = "uniform"
rel_lo = 0.9
rel_hi = 1.1
[[study.vary]]
key = "fatigue.reference_cycles"
dist = "uniform"
lo = 5e5
hi = 2e6
"#;
    let st = study_for(
        &Scenario::from_toml_str(text, "sens").unwrap(),
        Some(16),
        &[],
    )
    .unwrap();
    let rows = run_sensitivity(&st, 16, false, &CpuF64, &mut |_| {}).unwrap();
    let get = |m: &str, i: &str| rows.iter().find(|r| r.metric == m && r.input == i).unwrap();
    let r = get("max_coupling_torque_pct", "fatigue.reference_cycles");
    assert_eq!((r.s1.unwrap().value, r.st.unwrap().value), (0.0, 0.0));
    assert!(
        get("max_coupling_torque_pct", "train.motor_inertia_kgm2")
            .st
            .unwrap()
            .value
            > 0.0
    );
    assert!(
        get("fatigue_damage", "fatigue.reference_cycles")
            .st
            .unwrap()
            .value
            > 0.0
    );
}

#[test]
fn miner_damage_of_a_hand_counted_history() {
    // Reversals 0, 1, 0.2, 0.8, 0 [p.u.]: ASTM E1049 counts one full cycle of range 0.6 and
    // two half cycles of range 1 (hand count: 0.2-0.8 closes inside 1-0; the rest is residue).
    // Section: 100 MPa per p.u., K_t = 2: amplitudes 60 MPa (full) and 100 MPa (halves).
    // S-N: 200 MPa at 1e6 cycles, m = 5, endurance 80 MPa: the 60 MPa cycle does no damage,
    // D = 2 x 0.5 x (100/200)^5 / 1e6 = 3.125e-8; without the endurance limit
    // D = 3.125e-8 + (60/200)^5 / 1e6 = 3.368e-8.
    let spec = FatigueSpec {
        basquin_exponent: 5.0,
        reference_cycles: 1e6,
        stress_per_torque_mpa: Some(100.0),
        stress_concentration: 2.0,
        reference_amplitude_mpa: Some(200.0),
        endurance_limit_mpa: Some(80.0),
        ..Default::default()
    };
    let (s_ref, e) = spec.resolved().unwrap();
    assert_eq!((s_ref, e), (1.0, 0.4));
    let damage = |endurance: f64| {
        let mut rf = Rainflow::new(1e-9, 5.0, s_ref, 1e6)
            .with_endurance(endurance)
            .keeping_counts();
        for x in [0.0, 1.0, 0.2, 0.8, 0.0] {
            rf.push_reversal(x);
        }
        rf.finish()
    };
    let (cycles, d) = damage(e);
    assert_eq!(cycles, 2.0);
    assert!((d - 3.125e-8).abs() < 1e-20, "{d}");
    let (_, d0) = damage(0.0);
    assert!(
        (d0 - (3.125e-8 + 0.3f64.powi(5) / 1e6)).abs() < 1e-20,
        "{d0}"
    );
    // Mixed units are refused, naming the key.
    let bad = FatigueSpec {
        endurance_limit_pu: Some(0.3),
        ..spec.clone()
    };
    assert!(bad
        .resolved()
        .unwrap_err()
        .to_string()
        .contains("fatigue.endurance_limit_pu"));
    let bad = FatigueSpec {
        stress_per_torque_mpa: None,
        ..spec
    };
    assert!(bad
        .resolved()
        .unwrap_err()
        .to_string()
        .contains("fatigue.reference_amplitude_mpa"));
}

#[test]
fn endurance_limit_agrees_between_cpu_and_gpu() {
    // A start-up with a stress-based S-N curve and an endurance limit that removes most small
    // cycles: the GPU f32 damage agrees with the CPU f64 damage (0.5 % as the GPU issue's
    // tolerance on the peak metrics) and is below the damage without the limit.
    let text = r#"
[coupling]
rubber_stiffness_nm_per_rad = 0.987e6
[absorber]
placement = "dual"
[fatigue]
basquin_exponent = 6.0
stress_per_torque_mpa = 50.0
stress_concentration = 2.0
reference_amplitude_mpa = 150.0
endurance_limit_mpa = 30.0
"#;
    let s = Scenario::from_toml_str(text, "endurance").unwrap();
    let p = SolverParams::<f64>::from_train(&s.resolve().unwrap());
    let mut none = s.clone();
    none.fatigue.endurance_limit_mpa = None;
    let p0 = SolverParams::<f64>::from_train(&none.resolve().unwrap());
    let cpu = CpuF64.run(&[p, p0]).unwrap();
    let (d, d0) = (cpu[0].metrics.fatigue_damage, cpu[1].metrics.fatigue_damage);
    assert!(d > 0.0 && d < d0, "{d} vs {d0}");
    if let Some(g) = super::gpu() {
        let gpu = g.run(&[p]).unwrap();
        let rel = (gpu[0].metrics.fatigue_damage - d).abs() / d;
        assert!(
            rel < 5e-3,
            "GPU damage {} vs CPU {d} ({rel:.2e})",
            gpu[0].metrics.fatigue_damage
        );
    }
}

#[test]
fn mistuning_band_edges_interpolate() {
    use torsim::risk::mistuning::band_below;
    let ks = [0.8, 0.9, 1.0, 1.1, 1.2];
    let p95 = [180.0, 150.0, 130.0, 160.0, 175.0];
    // Level 170: below it at 0.9..1.1; edges where the linear interpolants cross 170:
    // 0.9 + (0.8 - 0.9) * 20 / 30 = 0.8333 and 1.1 + 0.1 * 10 / 15 = 1.1667.
    let (band, open) = band_below(&ks, &p95, 2, 170.0);
    let (lo, hi) = band.unwrap();
    assert!(
        (lo - (0.9 - 0.1 * 20.0 / 30.0)).abs() < 1e-12
            && (hi - (1.1 + 0.1 * 10.0 / 15.0)).abs() < 1e-12,
        "{lo} {hi}"
    );
    assert_eq!(open, (false, false));
    assert_eq!(band_below(&ks, &p95, 2, 120.0).0, None);
    assert_eq!(band_below(&ks, &p95, 2, 200.0).1, (true, true));
}

#[test]
fn mistuning_map_runs_cells_against_the_baseline() {
    use torsim::risk::mistuning::{run, Options};
    let text = r#"
name = "mis"
[coupling]
rubber_stiffness_nm_per_rad = 0.987e6
[absorber]
placement = "dual"
[simulation]
dt_s = 1e-3
"#;
    let o = Options::grid((0.8, 1.2, 3), (0.5, 2.0, 2), 6).unwrap();
    let m = run(
        &Scenario::from_toml_str(text, "mis").unwrap(),
        &o,
        &CpuF64,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(m.cells.len(), 6);
    assert_eq!(m.baseline.count, 6);
    assert_eq!(m.no_pullin, 0, "default tolerances raise t_end to 40 s");
    // The dual absorber at design stiffness beats the no-absorber train (paper Figs. 9, 15).
    let design = m
        .cells
        .iter()
        .find(|c| c.stiffness_scale == Some(1.0))
        .unwrap();
    assert!(design.coupling_torque.p95 < m.baseline.coupling_torque.p95);
    assert!(Options::grid((1.2, 0.8, 3), (0.5, 2.0, 2), 6)
        .unwrap_err()
        .to_string()
        .contains("--k-range"));
}

#[test]
fn fleet_ranks_units_and_refuses_bad_rows() {
    let dir = scratch("fleet");
    let csv = dir.join("fleet.csv");
    // U2's rating is far below any start's peak (P = 1), U1's far above (P = 0).
    std::fs::write(
        &csv,
        "unit_id,scenario,starts_per_year,years_in_service,coupling_rating_pct,samples,simulation.dt_s\n\
         U1,paper-fig15,10,5,1000,8,1e-3\n\
         U2,paper-fig09,20,5,10,8,1e-3\n",
    )
    .unwrap();
    let units = torsim::risk::fleet::read(&csv).unwrap();
    // The same fleet as Parquet (numeric columns typed as numbers) reads to the same units.
    {
        use polars_core::prelude::*;
        let mut df = DataFrame::new(
            2,
            vec![
                Column::new("unit_id".into(), vec!["U1", "U2"]),
                Column::new("scenario".into(), vec!["paper-fig15", "paper-fig09"]),
                Column::new("starts_per_year".into(), vec![10.0f64, 20.0]),
                Column::new("years_in_service".into(), vec![5.0f64, 5.0]),
                Column::new("coupling_rating_pct".into(), vec![1000.0f64, 10.0]),
                Column::new("samples".into(), vec![8u64, 8]),
                Column::new("simulation.dt_s".into(), vec![1e-3f64, 1e-3]),
            ],
        )
        .unwrap();
        let pq = dir.join("fleet.parquet");
        torsim::study::table::write_parquet(&pq, &mut df).unwrap();
        let from_pq = torsim::risk::fleet::read(&pq).unwrap();
        assert_eq!(from_pq.len(), 2);
        for (a, b) in units.iter().zip(&from_pq) {
            assert_eq!(
                (&a.id, a.threshold_pct, a.samples, a.starts_per_year),
                (&b.id, b.threshold_pct, b.samples, b.starts_per_year)
            );
            assert_eq!(a.scenario.simulation.dt_s, b.scenario.simulation.dt_s);
        }
    }
    let r = torsim::risk::fleet::run(&units, &CpuF64, &mut |_| {}).unwrap();
    assert_eq!(r[0].unit_id, "U2");
    assert_eq!(
        (r[0].rank, r[0].p_exceed, r[0].exceedances_per_year),
        (1, 1.0, 20.0)
    );
    assert_eq!((r[1].p_exceed, r[1].p_exceed_lo), (0.0, 0.0));
    // Consumed life is years x starts x mean damage per start.
    assert!((r[0].life_consumed - 5.0 * 20.0 * r[0].damage_per_start_mean).abs() < 1e-18);
    let bad: &[(&str, &[&str])] = &[
        (
            "unit_id,scenario,coupling_rating_pct\nA,paper-fig15,150\nA,paper-fig15,150\n",
            &["row 3", "unit_id", "unique"],
        ),
        ("scenario\npaper-fig15\n", &["unit_id"]),
        (
            "unit_id,scenario,coupling_rating_pct,starts_per_year\nA,paper-fig15,150,-3\n",
            &["unit A", "starts_per_year", "-3", "> 0"],
        ),
        (
            "unit_id,scenario,coupling_rating_pct\nA,paper-fig15,\n",
            &["unit A", "coupling_rating_pct", "missing"],
        ),
        (
            "unit_id,scenario,train.motor_inertia\nA,paper-fig15,100\n",
            &["unit A", "motor_inertia"],
        ),
        (
            "unit_id,scenario,train.motor_inertia_kgm2\nA,paper-fig15,-100\n",
            &["unit A", "train.motor_inertia_kgm2"],
        ),
        (
            "unit_id,scenario,colour\nA,paper-fig15,red\n",
            &["header", "colour"],
        ),
        (
            "unit_id,scenario\nA,paper-fig99\n",
            &["unit A", "scenario", "paper-fig99"],
        ),
    ];
    for (i, (body, frags)) in bad.iter().enumerate() {
        let p = dir.join(format!("bad{i}.csv"));
        std::fs::write(&p, body).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_torsim"))
            .args([
                "fleet",
                p.to_str().unwrap(),
                "--out",
                dir.join("o").to_str().unwrap(),
                "--backend",
                "cpu",
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "case {i}: {err}");
        for f in *frags {
            assert!(err.contains(f), "case {i}: `{f}` not in {err}");
        }
    }
}

#[test]
fn report_writes_markdown_and_figures_for_each_output() {
    let dir = scratch("report");
    let study_dir = dir.join("study");
    let bin = env!("CARGO_BIN_EXE_torsim");
    let run = |args: &[&str]| {
        let o = Command::new(bin).args(args).output().unwrap();
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    };
    run(&[
        "study",
        "paper-fig15-study",
        "--out",
        study_dir.to_str().unwrap(),
        "--samples",
        "16",
        "--backend",
        "cpu",
    ]);
    run(&["sensitivity", "--from", study_dir.to_str().unwrap()]);
    let rep = dir.join("rep");
    run(&[
        "report",
        study_dir.to_str().unwrap(),
        "--out",
        rep.to_str().unwrap(),
    ]);
    let md = std::fs::read_to_string(rep.join("report.md")).unwrap();
    for s in [
        "## Study `paper-fig15-study`",
        "Exceedance probabilities",
        "## Sensitivity (given-data)",
        "interference diagram",
    ] {
        assert!(md.contains(s), "`{s}` not in report.md");
    }
    // Every figure the markdown links exists and is a PNG.
    for line in md.lines().filter(|l| l.starts_with("![")) {
        let name = &line[line.find("](").unwrap() + 2..line.len() - 1];
        let bytes = std::fs::read(rep.join(name)).unwrap_or_else(|_| panic!("{name} missing"));
        assert_eq!(&bytes[1..4], b"PNG", "{name}");
    }
    let o = Command::new(bin)
        .args(["report", dir.join("nothing").to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn issue_20_fleet_ids_stay_text_and_a_repeated_column_is_refused() {
    // The fleet reads its CSV through the design reader with the identifier kept as text:
    // `007` and `7` are two units, written back as they were given.
    let dir = scratch("fleet-ids");
    let csv = dir.join("fleet.csv");
    std::fs::write(
        &csv,
        "unit_id,scenario,coupling_rating_pct,samples,simulation.dt_s\n\
         007,paper-fig15,1000,2,1e-3\n\
         7,paper-fig15,1000,2,1e-3\n",
    )
    .unwrap();
    let units = torsim::risk::fleet::read(&csv).unwrap();
    let ids: Vec<&str> = units.iter().map(|u| u.id.as_str()).collect();
    assert_eq!(ids, ["007", "7"]);
    let w = torsim::risk::fleet::run_to_folder(&units, &CpuF64, &dir, &mut |_| {}).unwrap();
    let back = torsim::study::folder::Folder::new(&dir).fleet().unwrap();
    let mut got = back.str("unit_id").unwrap();
    got.sort();
    assert_eq!(got, ["007", "7"]);
    assert_eq!(w.startups, 4);
    // A repeated column is refused naming both positions (the design reader's rule).
    std::fs::write(
        &csv,
        "unit_id,scenario,samples,unit_id\nA,paper-fig15,2,B\n",
    )
    .unwrap();
    let e = torsim::risk::fleet::read(&csv).unwrap_err().to_string();
    assert!(e.contains("columns 1 and 4"), "{e}");
}
