//! Catalogue ratings and the mean-stress correction (issue 10, item 3): hand-counted rainflow
//! histories with Goodman and Gerber corrections, the vibratory count and the largest
//! amplitude; a start-up's counts against a rainflow written here over its recorded history;
//! the steady torque at synchronism against the load curve by hand (paper train and a geared
//! tree); every rating exceedance of a study recounted from its samples; `reliability
//! --limit` by rating name; the fleet's `T_Kmax` ranking; bad rating and correction keys.

use std::path::PathBuf;
use torsim::backend::CpuF64;
use torsim::engine::simulate_with;
use torsim::io::trace::TraceRecorder;
use torsim::metrics::rainflow::Rainflow;
use torsim::model::curves::TABLE1_LOAD;
use torsim::model::SolverParams;
use torsim::scenario::{CouplingSpec, Scenario};
use torsim::study::table::read_parquet;
use torsim::study::{run, RunOptions, Shard, Study};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("torsim-ratings-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Reversals of `x` with a hysteresis gate (peak-valley extraction written here).
fn reversals(x: &[f64], gate: f64) -> Vec<f64> {
    let mut out = vec![x[0]];
    let (mut dir, mut cand) = (0i8, x[0]);
    for &v in &x[1..] {
        let last = *out.last().unwrap();
        match dir {
            0 if (v - last).abs() >= gate => {
                dir = if v > last { 1 } else { -1 };
                cand = v;
            }
            1 if v > cand => cand = v,
            1 if cand - v >= gate => {
                out.push(cand);
                dir = -1;
                cand = v;
            }
            -1 if v < cand => cand = v,
            -1 if v - cand >= gate => {
                out.push(cand);
                dir = 1;
                cand = v;
            }
            _ => {}
        }
    }
    if dir != 0 {
        out.push(cand);
    }
    out
}

/// ASTM E1049 section 5.4.4 on a whole reversal list: `(a, b, count)` per cycle.
fn astm(rev: &[f64]) -> Vec<(f64, f64, f64)> {
    let (mut st, mut out): (Vec<f64>, Vec<(f64, f64, f64)>) = (vec![], vec![]);
    for &r in rev {
        st.push(r);
        while st.len() >= 3 {
            let n = st.len();
            if (st[n - 1] - st[n - 2]).abs() < (st[n - 2] - st[n - 3]).abs() {
                break;
            }
            if n == 3 {
                out.push((st[0], st[1], 0.5));
                st.remove(0);
            } else {
                out.push((st[n - 3], st[n - 2], 1.0));
                let last = st[n - 1];
                st.truncate(n - 3);
                st.push(last);
            }
        }
    }
    for w in st.windows(2) {
        out.push((w[0], w[1], 0.5));
    }
    out
}

/// Goodman-corrected Basquin damage of `cycles` (`S_ref` 1 p.u.).
fn goodman_damage(cycles: &[(f64, f64, f64)], m: f64, n_ref: f64, s_u: f64) -> f64 {
    cycles
        .iter()
        .map(|&(a, b, n)| {
            let amp = 0.5 * (b - a).abs();
            let mean = 0.5 * (a + b).abs();
            n * (amp / (1.0 - mean / s_u)).powf(m) / n_ref
        })
        .sum()
}

#[test]
fn mean_stress_corrections_and_vibratory_count_on_a_hand_history() {
    // Reversals 0, 2, 1, 3: the pair (2, 1) closes as a full cycle (amplitude 0.5 about 1.5),
    // the residual (0, 3) is a half cycle (amplitude 1.5 about 1.5). S_u = 5: |S_m|/S_u = 0.3.
    let (m, n_ref, s_u) = (3.0, 1e3, 5.0);
    let cases: [(f64, f64); 3] = [(0.0, 1.0), (1.0, 1.0 - 0.3), (2.0, 1.0 - 0.09)];
    for sign in [1.0, -1.0] {
        for (code, den) in cases {
            let mut rf = Rainflow::new(1e-9, m, 1.0, n_ref)
                .with_mean_stress(code, s_u)
                .with_vibratory(1.0);
            for x in [0.0, 2.0, 1.0, 3.0] {
                rf.push_reversal(sign * x);
            }
            let (cycles, damage) = rf.finish();
            let want = ((0.5 / den).powf(m) + 0.5 * (1.5 / den).powf(m)) / n_ref;
            // The mean is taken by magnitude: the mirrored history does the same damage.
            assert!(
                (damage - want).abs() < 1e-12 * want,
                "code {code} sign {sign}: {damage} vs {want}"
            );
            assert_eq!(cycles, 1.5);
            // Only the half cycle of amplitude 1.5 exceeds T_KW = 1 (uncorrected).
            assert_eq!(rf.cycles_above(), 0.5);
            assert_eq!(rf.max_amplitude(), 1.5);
        }
    }
    // A mean at or above S_u: the denominator floors at 1e-3 (a static failure dominates).
    let mut rf = Rainflow::new(1e-9, m, 1.0, n_ref).with_mean_stress(1.0, 1.2);
    for x in [0.0, 2.0, 1.0, 3.0] {
        rf.push_reversal(x);
    }
    let want = ((0.5 / 1e-3f64).powf(m) + 0.5 * (1.5 / 1e-3f64).powf(m)) / n_ref;
    assert!((rf.finish().1 - want).abs() < 1e-12 * want);
    // The endurance limit applies to the corrected amplitude: 0.5 / 0.7 = 0.714 >= 0.6 does
    // damage, 0.5 uncorrected does not.
    let run = |code: f64| {
        let mut rf = Rainflow::new(1e-9, m, 1.0, n_ref)
            .with_endurance(0.6)
            .with_mean_stress(code, s_u);
        for x in [0.0, 2.0, 1.0, 3.0] {
            rf.push_reversal(x);
        }
        rf.finish().1
    };
    let with = (0.5f64 / 0.7).powf(m) / n_ref + 0.5 * (1.5f64 / 0.7).powf(m) / n_ref;
    assert!((run(1.0) - with).abs() < 1e-12 * with);
    let without = 0.5 * 1.5f64.powf(m) / n_ref;
    assert!((run(0.0) - without).abs() < 1e-12 * without);
    // A counter for a vibratory rating only does no damage but counts.
    let mut rf = Rainflow::new(1e-9, m, 1.0, n_ref)
        .with_vibratory(0.4)
        .without_damage();
    for x in [0.0, 2.0, 1.0, 3.0] {
        rf.push_reversal(x);
    }
    assert_eq!(rf.finish(), (1.5, 0.0));
    assert_eq!(rf.cycles_above(), 1.5);
}

#[test]
fn a_start_up_counts_as_a_rainflow_of_its_recorded_history() {
    // paper-fig15 with a stress-based S-N curve (1 p.u. = 50 MPa, S_ref 50 MPa at 1e6, m 6)
    // and Goodman at S_u = 250 MPa (5 p.u.): the observer's count (in-step turning points)
    // against the test's rainflow of the recorded step-end history of T_s/T_r.
    let mut s = Scenario::preset("paper-fig15").unwrap();
    s.fatigue.stress_per_torque_mpa = Some(50.0);
    s.fatigue.reference_amplitude_mpa = Some(50.0);
    s.fatigue.mean_stress_correction = Some("goodman".into());
    s.fatigue.ultimate_strength_mpa = Some(250.0);
    let run_with = |s: &Scenario| {
        let train = s.resolve().unwrap();
        let p = SolverParams::<f64>::from_train(&train);
        let mut rec = TraceRecorder::new(1, &train);
        let out = simulate_with(&p, &mut rec);
        rec.finish();
        (train, out, rec)
    };
    let (train, out, rec) = run_with(&s);
    let tr = train.motor.rated_torque_nm();
    let col = rec.column("elastic_torque_pct").unwrap();
    let x: Vec<f64> = rec.rows.iter().map(|r| r[col] / 100.0).collect();
    let cycles = astm(&reversals(&x, 1e-3));
    let amp = |c: &(f64, f64, f64)| 0.5 * (c.1 - c.0).abs();
    let max_amp = cycles.iter().map(amp).fold(0.0, f64::max);
    let e = &out.elements[0];
    // The largest amplitude: step-end samples against in-step turning points (0.5 %).
    let got = e.max_cycle_amplitude_nm.unwrap() / tr;
    assert!((got - max_amp).abs() < 5e-3 * max_amp, "{got} vs {max_amp}");
    // The Goodman damage of the test's cycles (2 %, the cross-check's damage tolerance).
    let d = goodman_damage(&cycles, 6.0, 1e6, 5.0);
    assert!(
        (out.metrics.fatigue_damage - d).abs() < 2e-2 * d,
        "{} vs {d}",
        out.metrics.fatigue_damage
    );
    // And the correction matters here (a start-up cycles about its steady torque).
    let plain = goodman_damage(&cycles, 6.0, 1e6, f64::INFINITY);
    assert!(d > 1.3 * plain, "{d} vs uncorrected {plain}");
    // The steady torque at synchronism is the Table 1 load at n = 1 (rated torque units).
    let steady = TABLE1_LOAD.eval(1.0) * tr * train.motor.load_torque_scale;
    assert!((e.steady_torque_nm - steady).abs() < 1e-9 * steady);
    // T_KW in the widest gap of the amplitudes between 0.1 and 1 p.u., so that no cycle sits
    // at it: the count and share of cycles above it.
    let mut amps: Vec<f64> = cycles.iter().map(amp).filter(|a| *a > 0.1).collect();
    amps.sort_by(f64::total_cmp);
    let (lo, hi) = amps
        .windows(2)
        .filter(|w| w[1] < 1.0)
        .map(|w| (w[0], w[1]))
        .max_by(|a, b| (a.1 / a.0).total_cmp(&(b.1 / b.0)))
        .unwrap();
    assert!(hi / lo > 1.05, "amplitudes too dense: {lo} {hi}");
    let t_kw = 0.5 * (lo + hi);
    let above: f64 = cycles.iter().filter(|c| amp(c) > t_kw).map(|c| c.2).sum();
    let mut rated = s.clone();
    rated
        .coupling
        .get_or_insert_with(CouplingSpec::default)
        .vibratory_torque_nm = Some(t_kw * tr);
    let (_, out2, _) = run_with(&rated);
    let e2 = &out2.elements[0];
    assert_eq!(e2.vibratory_cycles, Some(above));
    let share = above / out2.metrics.rainflow_cycles;
    assert!((e2.vibratory_share.unwrap() - share).abs() < 1e-12);
    // A rating changes no dynamics.
    assert_eq!(out2.metrics, out.metrics);
}

#[test]
fn steady_torque_of_a_geared_tree_by_hand() {
    // gpu_8node.toml: imp_a (share 0.55) behind pinion_a (3x), imp_b (0.45) behind pinion_b
    // (4x). On its own shaft an element carries the loads beyond it referred to that shaft.
    let s = Scenario::from_toml_str(
        include_str!("../../engine/tests/gpu_8node.toml"),
        "gpu_8node.toml",
    )
    .unwrap();
    let train = s.resolve().unwrap();
    let p = SolverParams::<f64>::from_train(&train);
    let out = torsim::engine::simulate(&p);
    let tl = TABLE1_LOAD.eval(1.0) * train.motor.rated_torque_nm();
    let want = [
        ("coupling", tl),
        ("ls_shaft", tl),
        ("mesh_a", 0.55 * tl),
        ("mesh_b", 0.45 * tl),
        ("hs_a", 0.55 * tl / 3.0),
        ("hs_b", 0.45 * tl / 4.0),
        ("tail", 0.0),
    ];
    for (name, t) in want {
        let e = train.elements.iter().position(|e| e.name == name).unwrap();
        let got = out.elements[e].steady_torque_nm;
        assert!((got - t).abs() <= 1e-9 * tl, "{name}: {got} vs {t}");
    }
    // hs_a has a vibratory rating only: counted, no damage columns; hs_b an S-N curve.
    let hs_a = &out.elements[train
        .elements
        .iter()
        .position(|e| e.name == "hs_a")
        .unwrap()];
    assert!(hs_a.vibratory_cycles.is_some() && hs_a.max_cycle_amplitude_nm.is_some());
    assert_eq!((hs_a.rainflow_cycles, hs_a.fatigue_damage), (None, None));
    let names: Vec<String> = torsim::metrics::catalog::columns(&train)
        .into_iter()
        .map(|c| c.name)
        .collect();
    for c in [
        "elem_hs_a_vibratory_cycles",
        "elem_hs_a_vibratory_share",
        "elem_hs_a_max_cycle_amplitude_nm",
        "elem_hs_b_fatigue_damage",
        "elem_hs_b_max_cycle_amplitude_nm",
        "elem_coupling_vibratory_cycles",
        "elem_tail_steady_torque_nm",
    ] {
        assert!(names.iter().any(|n| n == c), "{c} missing");
    }
    for c in [
        "elem_hs_a_fatigue_damage",
        "elem_tail_max_cycle_amplitude_nm",
    ] {
        assert!(!names.iter().any(|n| n == c), "{c} present");
    }
}

/// paper-fig15-study with every rating on its coupling, `samples` samples.
fn rated_study(samples: u64) -> Study {
    let mut s = Scenario::preset("paper-fig15-study").unwrap();
    let c = s.coupling.get_or_insert_with(CouplingSpec::default);
    // T_r = 14,241 N m: T_KN 1.0 T_r with SF 1.5, T_Kmax 1.25 T_r, T_KOL 1.4 T_r, T_KW 0.3 T_r
    // (values that split the samples, so every count below is a real count).
    c.nominal_torque_nm = Some(14_000.0);
    c.service_factor = Some(1.5);
    c.max_torque_nm = Some(17_800.0);
    c.overload_torque_nm = Some(19_900.0);
    c.vibratory_torque_nm = Some(4_300.0);
    Study::new(&s, Some(samples)).unwrap()
}

#[test]
fn study_exceedances_of_every_rating_recount_from_the_samples() {
    let st = rated_study(48);
    let dir = scratch("study");
    let opts = RunOptions {
        out: dir.clone(),
        shard: Shard::ALL,
        chunk: 48,
        resume: false,
        stop_after_chunks: None,
        progress: false,
    };
    run(&st, &CpuF64, &opts).unwrap();
    let samples = read_parquet(&dir.join("samples.parquet"), None).unwrap();
    let ex = read_parquet(&dir.join("exceedance.parquet"), None).unwrap();
    let names = ex.column("limit_name").unwrap().str().unwrap().clone();
    let row = |n: &str| {
        names
            .iter()
            .position(|x| x == Some(n))
            .unwrap_or_else(|| panic!("no exceedance row {n}"))
    };
    let col = |c: &str| -> Vec<f64> {
        samples
            .column(c)
            .unwrap()
            .f64()
            .unwrap()
            .iter()
            .flatten()
            .collect()
    };
    let cases = [
        (
            "elem_coupling_max_torque_rating",
            "elem_coupling_max_torque_nm",
            17_800.0,
        ),
        (
            "elem_coupling_overload_torque_rating",
            "elem_coupling_max_torque_nm",
            19_900.0,
        ),
        (
            "elem_coupling_vibratory_torque_rating",
            "elem_coupling_max_cycle_amplitude_nm",
            4_300.0,
        ),
        (
            "elem_coupling_nominal_torque_rating",
            "elem_coupling_steady_torque_nm",
            14_000.0 / 1.5,
        ),
        // The old [limits] key, unchanged.
        ("coupling_peak_torque_pct", "max_coupling_torque_pct", 130.0),
    ];
    for (limit, column, value) in cases {
        let r = row(limit);
        let k = col(column).iter().filter(|&&x| x > value).count() as u64;
        assert_eq!(
            ex.column("exceedances").unwrap().u64().unwrap().get(r),
            Some(k),
            "{limit}"
        );
        assert_eq!(
            ex.column("metric").unwrap().str().unwrap().get(r),
            Some(column)
        );
        let v = ex
            .column("limit_value")
            .unwrap()
            .f64()
            .unwrap()
            .get(r)
            .unwrap();
        assert!((v - value).abs() < 1e-9 * value, "{limit}: {v}");
    }
    // The T_KW count and share columns: the share is the count over the coupling's cycles.
    let (cnt, share, cyc) = (
        col("elem_coupling_vibratory_cycles"),
        col("elem_coupling_vibratory_share"),
        col("rainflow_cycles"),
    );
    assert_eq!(cnt.len(), 48);
    for i in 0..48 {
        assert!((share[i] - cnt[i] / cyc[i]).abs() < 1e-12);
    }
    // The paper coupling's steady torque is the same in every sample that does not vary the
    // load, and T_Kmax splits the samples.
    let k = row("elem_coupling_max_torque_rating");
    let n_ex = ex
        .column("exceedances")
        .unwrap()
        .u64()
        .unwrap()
        .get(k)
        .unwrap();
    assert!(
        n_ex > 0 && n_ex < 48,
        "T_Kmax does not split the samples: {n_ex}"
    );
    // The summary carries the new columns.
    let sm = read_parquet(&dir.join("summary.parquet"), None).unwrap();
    let q = sm.column("quantity").unwrap().str().unwrap().clone();
    assert!(q.iter().any(|x| x == Some("elem_coupling_vibratory_share")));
}

#[test]
fn reliability_limits_by_rating_name() {
    use torsim::risk::reliability::Limit;
    let st = rated_study(16);
    for (name, column, value) in [
        (
            "elem_coupling_max_torque_rating",
            "elem_coupling_max_torque_nm",
            17_800.0,
        ),
        (
            "elem_coupling_vibratory_torque_rating",
            "elem_coupling_max_cycle_amplitude_nm",
            4_300.0,
        ),
        (
            "elem_coupling_nominal_torque_rating",
            "elem_coupling_steady_torque_nm",
            14_000.0 / 1.5,
        ),
        ("coupling_peak_torque_pct", "max_coupling_torque_pct", 130.0),
    ] {
        let l = Limit::parse(name, &st).unwrap();
        assert_eq!(l.column.name, column);
        assert!((l.value - value).abs() < 1e-12 * value);
    }
    let e = Limit::parse("elem_coupling_torque_rating", &st)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("--limit") && e.contains("elem_coupling_overload_torque_rating"),
        "{e}"
    );
}

#[test]
fn fleet_ranks_by_t_kmax_where_given_and_says_so() {
    let dir = scratch("fleet");
    let csv = dir.join("fleet.csv");
    // R1: T_Kmax far below any peak (P = 1) and T_KOL far above (P = 0); R2 the old rating.
    std::fs::write(
        &csv,
        "unit_id,scenario,coupling_rating_pct,max_torque_nm,overload_torque_nm,samples,simulation.dt_s\n\
         R1,paper-fig15,,1000,1e6,6,1e-3\n\
         R2,paper-fig15,1000,,,6,1e-3\n",
    )
    .unwrap();
    let units = torsim::risk::fleet::read(&csv).unwrap();
    let tr = Scenario::preset("paper-fig15")
        .unwrap()
        .resolve()
        .unwrap()
        .motor
        .rated_torque_nm();
    assert!((units[0].threshold_pct - 100.0 * 1000.0 / tr).abs() < 1e-9);
    assert!(units[0].limit.contains("T_Kmax 1000"), "{}", units[0].limit);
    assert_eq!(units[1].threshold_pct, 1000.0);
    assert!(units[1].limit.contains("coupling_rating_pct"));
    let r = torsim::risk::fleet::run(&units, &CpuF64, &mut |_| {}).unwrap();
    assert_eq!((r[0].unit_id.as_str(), r[0].p_exceed), ("R1", 1.0));
    assert_eq!(r[0].p_overload, Some(0.0));
    assert_eq!((r[1].p_exceed, r[1].p_overload), (0.0, None));
    // A service factor other than 1 with T_Kmax and no T_KN names the column.
    std::fs::write(
        &csv,
        "unit_id,scenario,max_torque_nm,service_factor\nR1,paper-fig15,20000,1.5\n",
    )
    .unwrap();
    let e = torsim::risk::fleet::read(&csv).unwrap_err().to_string();
    assert!(e.contains("unit R1") && e.contains("service_factor"), "{e}");
    // With T_KN the service factor goes to the steady torque.
    std::fs::write(
        &csv,
        "unit_id,scenario,max_torque_nm,nominal_torque_nm,service_factor\nR1,paper-fig15,20000,14000,1.5\n",
    )
    .unwrap();
    let u = torsim::risk::fleet::read(&csv).unwrap();
    let t = u[0].scenario.resolve().unwrap();
    assert_eq!(t.elements[0].ratings.service_factor, 1.5);
}

#[test]
fn bad_ratings_and_corrections_name_the_key() {
    let cases: &[(&str, &[&str])] = &[
        ("[coupling]\nmax_torque_nm = -5.0\n", &["coupling.max_torque_nm", "> 0"]),
        (
            "[coupling]\nnominal_torque_nm = 20000.0\nmax_torque_nm = 15000.0\n",
            &["coupling.max_torque_nm", "nominal_torque_nm"],
        ),
        (
            "[coupling]\nmax_torque_nm = 20000.0\noverload_torque_nm = 15000.0\n",
            &["coupling.overload_torque_nm", "max_torque_nm"],
        ),
        (
            "[coupling]\nnominal_torque_nm = 20000.0\nservice_factor = 0.8\n",
            &["coupling.service_factor", "[1, 5]"],
        ),
        (
            "[coupling]\nservice_factor = 1.5\n",
            &["coupling.service_factor", "nominal_torque_nm"],
        ),
        (
            "[fatigue]\nmean_stress_correction = \"soderberg\"\n",
            &["fatigue.mean_stress_correction", "goodman"],
        ),
        (
            "[fatigue]\nmean_stress_correction = \"goodman\"\nultimate_strength_mpa = 500.0\n",
            &["fatigue.mean_stress_correction", "stress_per_torque_mpa"],
        ),
        (
            "[fatigue]\nstress_per_torque_mpa = 50.0\nreference_amplitude_mpa = 100.0\nmean_stress_correction = \"gerber\"\n",
            &["fatigue.ultimate_strength_mpa", "missing"],
        ),
        (
            "[fatigue]\nstress_per_torque_mpa = 50.0\nreference_amplitude_mpa = 100.0\nmean_stress_correction = \"gerber\"\nultimate_strength_mpa = 80.0\n",
            &["fatigue.ultimate_strength_mpa", "reference_amplitude_mpa"],
        ),
        (
            "[fatigue]\nultimate_strength_mpa = 500.0\n",
            &["fatigue.ultimate_strength_mpa", "goodman"],
        ),
    ];
    for (i, (toml, frags)) in cases.iter().enumerate() {
        let text = format!("name = \"bad\"\n{toml}");
        let e = Scenario::from_toml_str(&text, "bad.toml")
            .and_then(|s| s.resolve().map(|_| ()))
            .unwrap_err()
            .to_string();
        for f in *frags {
            assert!(e.contains(f), "case {i}: `{f}` not in {e}");
        }
    }
    // A shaft of a general train takes ratings too; one element too many rainflow slots is
    // refused, naming the vibratory rating.
    let mut s = Scenario::from_toml_str(
        include_str!("../../engine/tests/gpu_8node.toml"),
        "gpu_8node.toml",
    )
    .unwrap();
    for e in s.train.element.iter_mut() {
        if ["ls_shaft", "tail"].contains(&e.name.as_str()) {
            e.vibratory_torque_nm = Some(100.0);
        }
    }
    let e = s.resolve().unwrap_err().to_string();
    assert!(
        e.contains("vibratory_torque_nm") && e.contains("at most 3"),
        "{e}"
    );
}

/// The first number in a table cell.
fn first_number(cell: &str) -> Option<f64> {
    cell.split(|c: char| !(c.is_ascii_digit() || "+-.e".contains(c)))
        .filter(|t| !t.is_empty())
        .find_map(|t| t.parse::<f64>().ok())
}

#[test]
fn assessment_page_states_every_check_as_its_sources_give_it() {
    // A rated study (512 samples: the p99's interval needs about 370), a crude Monte-Carlo
    // reliability run of the same scenario, and the report at 20 starts a year; every row is
    // recomputed here from the study's own files.
    let dir = scratch("assessment");
    let st = rated_study(512);
    let scen = dir.join("rated.toml");
    std::fs::write(&scen, toml::to_string(&st.scenario).unwrap()).unwrap();
    let bin = env!("CARGO_BIN_EXE_torsim");
    let run_cli = |args: &[&str]| {
        let o = std::process::Command::new(bin).args(args).output().unwrap();
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    };
    let (sd, rd, out) = (dir.join("study"), dir.join("rel"), dir.join("report"));
    let s = scen.to_str().unwrap();
    run_cli(&[
        "study",
        s,
        "--samples",
        "512",
        "--backend",
        "cpu",
        "--out",
        sd.to_str().unwrap(),
    ]);
    run_cli(&[
        "reliability",
        s,
        "--limit",
        "elem_coupling_max_torque_rating",
        "--method",
        "mc",
        "--level-samples",
        "300",
        "--backend",
        "cpu",
        "--out",
        rd.to_str().unwrap(),
    ]);
    run_cli(&[
        "report",
        sd.to_str().unwrap(),
        rd.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--starts-per-year",
        "20",
    ]);
    let name = &st.scenario.name;
    let page = std::fs::read_to_string(out.join(format!("{name}_assessment.md"))).unwrap();
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains(&format!("{name}_assessment.md")));
    assert!(out
        .join(format!("{name}_assessment_coupling_peak.png"))
        .exists());
    let rows: Vec<Vec<String>> = page
        .lines()
        .filter(|l| {
            l.starts_with("| `coupling`") || l.starts_with("| train") || l.starts_with("| ring")
        })
        .map(|l| l.split('|').map(|c| c.trim().to_string()).collect())
        .collect();
    let find = |item: &str, check: &str, allowable: &str| -> &Vec<String> {
        rows.iter()
            .find(|r| r[1].starts_with(item) && r[2].starts_with(check) && r[4].contains(allowable))
            .unwrap_or_else(|| panic!("no row {item} / {check} / {allowable} in\n{page}"))
    };
    let summary = read_parquet(&sd.join("summary.parquet"), None).unwrap();
    let q = summary.column("quantity").unwrap().str().unwrap().clone();
    let stat = |quantity: &str, c: &str| {
        let i = q.iter().position(|x| x == Some(quantity)).unwrap();
        summary.column(c).unwrap().f64().unwrap().get(i).unwrap()
    };
    let samples = read_parquet(&sd.join("samples.parquet"), None).unwrap();
    let above = |col: &str, v: f64| {
        let x: Vec<f64> = samples
            .column(col)
            .unwrap()
            .f64()
            .unwrap()
            .iter()
            .flatten()
            .collect();
        x.iter().filter(|&&y| y > v).count() as f64 / x.len() as f64
    };
    let close = |a: f64, b: f64| (a - b).abs() <= 2e-3 * b.abs().max(1e-12);
    // Peak torque against T_Kmax (17.8 kN m): the p99's upper bound decides; P per start and
    // per year (x 20) are the study's exceedance.
    let r = find("`coupling`", "start-up peak torque", "T_Kmax");
    let hi = stat("elem_coupling_max_torque_nm", "p99_hi");
    assert!(close(
        first_number(&r[3]).unwrap(),
        stat("elem_coupling_max_torque_nm", "p99")
    ));
    assert_eq!(
        r[7],
        if hi <= 17_800.0 {
            "**pass**"
        } else {
            "**FAIL**"
        }
    );
    let p = above("elem_coupling_max_torque_nm", 17_800.0);
    assert!(close(first_number(&r[5]).unwrap(), p), "{} vs {p}", r[5]);
    assert!(close(first_number(&r[6]).unwrap(), 20.0 * p), "{}", r[6]);
    // The old % rating row beside it.
    let r = find(
        "`coupling`",
        "start-up peak torque",
        "coupling_peak_torque_pct",
    );
    let hi = stat("elem_coupling_max_torque_pct", "p99_hi");
    assert_eq!(r[7], if hi <= 130.0 { "**pass**" } else { "**FAIL**" });
    // Overload, vibratory amplitude and steady torque x SF.
    let r = find("`coupling`", "peak torque against overload", "T_KOL");
    let hi = stat("elem_coupling_max_torque_nm", "p99_hi");
    assert_eq!(
        r[7],
        if hi <= 19_900.0 {
            "**pass**"
        } else {
            "**FAIL**"
        }
    );
    // A start-up amplitude above the continuous T_KW is noted, not failed, where T_Kmax
    // judges the resonance passage (DIN 740-2).
    let r = find("`coupling`", "largest vibratory amplitude", "T_KW");
    let hi = stat("elem_coupling_max_cycle_amplitude_nm", "p99_hi");
    assert_eq!(
        r[7],
        if hi <= 4_300.0 {
            "**pass**"
        } else {
            "note: transient, see T_Kmax"
        }
    );
    let r = find("`coupling`", "steady torque x service factor 1.5", "T_KN");
    let st_max = stat("elem_coupling_steady_torque_nm", "max");
    assert!(close(first_number(&r[3]).unwrap(), 1.5 * st_max));
    assert_eq!(
        r[7],
        if 1.5 * st_max <= 14_000.0 {
            "**pass**"
        } else {
            "**FAIL**"
        }
    );
    // Allowable starts: 1 / the p99 damage's upper bound, against required_starts (5000).
    let r = find("`coupling`", "allowable starts", "5000 starts");
    let allowed = 1.0 / stat("fatigue_damage", "p99_hi");
    assert!(
        close(first_number(&r[3]).unwrap(), allowed),
        "{} vs {allowed}",
        r[3]
    );
    assert_eq!(
        r[7],
        if allowed >= 5000.0 {
            "**pass**"
        } else {
            "**FAIL**"
        }
    );
    // Separation margin: the p01's lower bound against 10 %.
    let r = find("train", "separation margin", "10 %");
    let lo = stat("min_separation_margin_pct", "p01_lo");
    assert_eq!(r[7], if lo >= 10.0 { "**pass**" } else { "**FAIL**" });
    // The rare-event row is the reliability run's P_f, per year x 20.
    let rel: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(rd.join("reliability.json")).unwrap())
            .unwrap();
    let pf = rel["p_f"].as_f64().unwrap();
    let r = find("train", "rare event (mc)", "-");
    assert!(close(first_number(&r[5]).unwrap(), pf), "{} vs {pf}", r[5]);
    assert!(close(first_number(&r[6]).unwrap(), 20.0 * pf));
    // Both rings against absorber_deflection_deg, each with its own probability.
    assert_eq!(rows.iter().filter(|r| r[1].starts_with("ring")).count(), 2);
    let r = find("ring `compressor_ring`", "peak deflection", "1.1");
    let p = above("ring_compressor_ring_max_deflection_deg", 1.1);
    assert!(close(first_number(&r[5]).unwrap(), p), "{} vs {p}", r[5]);
    // The signature block.
    assert!(page.contains("| reviewed |"));
}
