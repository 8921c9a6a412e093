//! Rare-event probabilities (`torsim::risk::subset`, `torsim reliability`).
//!
//! Subset simulation on limit states whose probability is known independently:
//! - linear in 10 standard normal inputs, `y = a.z` with `|a| = 1`, so `P(y > beta) =
//!   Phi(-beta)` exactly, at `beta` = 3, 4.26 and 4.75 (1.35e-3, 1.02e-5, 1.02e-6);
//! - the parabolic limit state of the reliability literature (Der Kiureghian and Dakessian
//!   1998), `y = z_2 + kappa (z_1 - e)^2 > b` with `b = 5`, `kappa = 0.5`, `e = 0.1`, whose
//!   probability is the one-dimensional integral `int phi(z_1) Phi(-(b - kappa (z_1 - e)^2))`
//!   computed here by the trapezoidal rule (its error far below the estimator's).
//!
//! Each case runs 50 times from different seeds. Asserted: the mean of the 50 estimates within
//! 3 standard errors of the truth (plus a 5 % allowance for the estimator's known bias of order
//! 1/N, Au and Beck 2001); the first run within 3 of its own CoV of the truth; the mean
//! estimated CoV within a factor of 1.5 of the CoV observed over the 50 runs (the issue's
//! criterion).
//!
//! On a torsim scenario, subset simulation and crude Monte-Carlo of the same exceedance
//! (`p` about 1e-3) agree within their combined 95 % intervals.

use torsim::risk::subset::{monte_carlo, subset, subset_runs, Options};
use torsim::study::dist::phi;

const RUNS: usize = 50;

fn truth_parabolic(b: f64, kappa: f64, e: f64) -> f64 {
    let n = 200_000;
    let (lo, hi) = (-12.0f64, 12.0f64);
    let h = (hi - lo) / n as f64;
    let f = |x: f64| {
        let pdf = (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt();
        pdf * phi(-(b - kappa * (x - e) * (x - e)))
    };
    let mut s = 0.5 * (f(lo) + f(hi));
    for i in 1..n {
        s += f(lo + i as f64 * h);
    }
    s * h
}

/// Runs `RUNS` subset simulations of `y > failure_at` and checks them against `truth`.
fn check(name: &str, dims: usize, failure_at: f64, truth: f64, y: &dyn Fn(&[f64]) -> f64) {
    let mut est = Vec::new();
    let mut covs = Vec::new();
    let mut evals = 0u64;
    for r in 0..RUNS {
        let opts = Options {
            level_samples: 2000,
            p0: 0.1,
            max_levels: 12,
            seed: 1000 + r as u64,
        };
        let mut model = |z: &[Vec<f64>]| Ok(z.iter().map(|z| y(z)).collect::<Vec<f64>>());
        let e = subset(
            dims,
            failure_at,
            &opts,
            &mut model,
            &mut |_, _| Ok(()),
            None,
        )
        .unwrap();
        assert!(e.reached, "{name}: the failure threshold is reached");
        if r == 0 {
            let err = (e.p_f - truth).abs() / truth;
            eprintln!(
                "{name}: run 0 P = {:.4e} (truth {truth:.4e}), CoV {:.3}, {} levels, {} evaluations",
                e.p_f,
                e.cov,
                e.levels.len(),
                e.evaluations
            );
            assert!(
                err <= 3.0 * e.cov,
                "{name}: run 0 off by {err:.3} > 3 CoV {:.3}",
                e.cov
            );
            let (lo, hi) = e.ci95;
            assert!(lo < e.p_f && e.p_f < hi);
        }
        est.push(e.p_f);
        covs.push(e.cov);
        evals += e.evaluations;
    }
    let mean = est.iter().sum::<f64>() / RUNS as f64;
    let sd = (est.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / (RUNS as f64 - 1.0)).sqrt();
    let observed_cov = sd / mean;
    let estimated_cov = covs.iter().sum::<f64>() / RUNS as f64;
    let se = sd / (RUNS as f64).sqrt();
    eprintln!(
        "{name}: mean of {RUNS} P = {mean:.4e} (truth {truth:.4e}, {:+.1} %), observed CoV {observed_cov:.3}, \
         mean estimated CoV {estimated_cov:.3}, {:.0} evaluations a run",
        100.0 * (mean / truth - 1.0),
        evals as f64 / RUNS as f64
    );
    assert!(
        (mean - truth).abs() <= 3.0 * se + 0.05 * truth,
        "{name}: mean {mean:.4e} vs truth {truth:.4e} (se {se:.2e})"
    );
    let ratio = estimated_cov / observed_cov;
    assert!(
        (1.0 / 1.5..=1.5).contains(&ratio),
        "{name}: estimated CoV {estimated_cov:.3} vs observed {observed_cov:.3}"
    );
}

#[test]
fn subset_simulation_of_linear_limit_states_in_ten_dimensions() {
    let dims = 10;
    let a = 1.0 / (dims as f64).sqrt();
    for beta in [3.0, 4.26, 4.75] {
        let truth = phi(-beta);
        check(
            &format!("linear beta {beta}"),
            dims,
            beta,
            truth,
            &|z: &[f64]| z.iter().map(|x| a * x).sum(),
        );
    }
}

#[test]
fn subset_simulation_of_the_parabolic_limit_state() {
    let (b, kappa, e) = (5.0, 0.5, 0.1);
    let truth = truth_parabolic(b, kappa, e);
    // The integral's own check: with kappa -> 0 it is Phi(-b).
    let flat = truth_parabolic(b, 0.0, e);
    assert!((flat / phi(-b) - 1.0).abs() < 1e-6, "{flat} vs {}", phi(-b));
    check("parabolic", 2, b, truth, &|z: &[f64]| {
        z[1] + kappa * (z[0] - e) * (z[0] - e)
    });
}

#[test]
fn monte_carlo_counts_and_interval() {
    // P(z_0 > 1) = 0.1587 with 20,000 samples: within 4 sd of the binomial, and the
    // Clopper-Pearson interval brackets it.
    let truth = phi(-1.0);
    let mut model = |z: &[Vec<f64>]| Ok(z.iter().map(|z| z[0]).collect::<Vec<f64>>());
    let e = monte_carlo(3, 1.0, 20_000, 7, &mut model).unwrap();
    let sd = (truth * (1.0 - truth) / 20_000.0).sqrt();
    assert!((e.p_f - truth).abs() < 4.0 * sd, "{} vs {truth}", e.p_f);
    assert!(e.ci95.0 < truth && truth < e.ci95.1);
    // The importance factor of the only input that matters is +1.
    assert!(e.importance[0] > 0.99, "{:?}", e.importance);
}

#[test]
fn a_resumed_subset_run_continues_exactly() {
    let opts = Options {
        level_samples: 500,
        p0: 0.1,
        max_levels: 12,
        seed: 3,
    };
    let y = |z: &[Vec<f64>]| Ok(z.iter().map(|z| z[0] + 0.5 * z[1]).collect::<Vec<f64>>());
    let mut saved = vec![];
    let whole = subset(
        2,
        4.0,
        &opts,
        &mut y.clone(),
        &mut |_, ck| {
            saved.push(ck.clone());
            Ok(())
        },
        None,
    )
    .unwrap();
    assert!(saved.len() >= 3);
    let resumed = subset(
        2,
        4.0,
        &opts,
        &mut y.clone(),
        &mut |_, _| Ok(()),
        Some(saved[1].clone()),
    )
    .unwrap();
    assert_eq!(whole, resumed);
}

#[test]
fn runs_in_lockstep_equal_the_runs_one_at_a_time_in_the_batches_of_one() {
    // Three independent runs of a linear limit state (P about 1e-4) side by side: each
    // estimate is bit for bit the one it gives alone, and the model is called as often as for
    // the longest run alone, each call holding the chain steps of every run still going.
    let y = |z: &[Vec<f64>]| {
        Ok(z.iter()
            .map(|z| 0.6 * z[0] + 0.8 * z[1])
            .collect::<Vec<f64>>())
    };
    let opts: Vec<Options> = (0..3)
        .map(|r| Options {
            level_samples: 400,
            p0: 0.1,
            max_levels: 12,
            seed: 11 + r,
        })
        .collect();
    let mut alone = Vec::new();
    let mut alone_calls = Vec::new();
    for o in &opts {
        let mut calls = 0usize;
        let mut m = |z: &[Vec<f64>]| {
            calls += 1;
            y(z)
        };
        alone.push(subset(2, 3.7, o, &mut m, &mut |_, _| Ok(()), None).unwrap());
        alone_calls.push(calls);
    }
    let mut sizes = Vec::new();
    let mut finished = Vec::new();
    let mut m = |z: &[Vec<f64>]| {
        sizes.push(z.len());
        y(z)
    };
    let together = subset_runs(
        2,
        3.7,
        &opts,
        &mut m,
        &mut |done| {
            finished.push(
                done.iter()
                    .map(|d| (d.run, d.level.level))
                    .collect::<Vec<_>>(),
            );
            Ok(())
        },
        vec![],
    )
    .unwrap();
    assert_eq!(together, alone);
    assert_eq!(sizes.len(), *alone_calls.iter().max().unwrap());
    let evals: u64 = alone.iter().map(|e| e.evaluations).sum();
    assert_eq!(sizes.iter().sum::<usize>() as u64, evals);
    // Level 0 of all three is one batch of 1,200; the runs still going end each level in
    // the same batch.
    assert_eq!(sizes[0], 1200);
    assert_eq!(finished[0], vec![(0, 0), (1, 0), (2, 0)]);
    for f in &finished {
        assert!(f.iter().all(|&(_, l)| l == f[0].1), "{f:?}");
    }
    // Resumed from the checkpoints after level 1, the same estimates.
    let mut saved = vec![None; 3];
    subset_runs(
        2,
        3.7,
        &opts,
        &mut |z: &[Vec<f64>]| y(z),
        &mut |done| {
            for d in done.iter().filter(|d| d.level.level == 1) {
                saved[d.run] = Some(d.checkpoint.clone());
            }
            Ok(())
        },
        vec![],
    )
    .unwrap();
    let resumed = subset_runs(
        2,
        3.7,
        &opts,
        &mut |z: &[Vec<f64>]| y(z),
        &mut |_| Ok(()),
        saved,
    )
    .unwrap();
    assert_eq!(resumed, alone);
}

#[test]
fn bad_subset_options_name_the_option() {
    let mut model = |z: &[Vec<f64>]| Ok(z.iter().map(|z| z[0]).collect::<Vec<f64>>());
    for (opts, key) in [
        (
            Options {
                p0: 0.3,
                ..Default::default()
            },
            "p0",
        ),
        (
            Options {
                p0: 0.7,
                ..Default::default()
            },
            "p0",
        ),
        (
            Options {
                level_samples: 50,
                ..Default::default()
            },
            "level-samples",
        ),
        (
            Options {
                level_samples: 2005,
                ..Default::default()
            },
            "level-samples",
        ),
        (
            Options {
                max_levels: 0,
                ..Default::default()
            },
            "max-levels",
        ),
    ] {
        let e = subset(2, 3.0, &opts, &mut model, &mut |_, _| Ok(()), None).unwrap_err();
        assert!(e.to_string().contains(key), "{e}");
    }
}

#[test]
fn the_normal_space_maps_to_the_samplers_units_through_the_copula() {
    // Study::unit goes uniforms -> (copula dims) normals -> L -> Phi; unit_from_normal starts
    // from the normals. Fed z = Phi^-1 of the sampler's uniforms they agree (the uncorrelated
    // entries to the accuracy of Phi(Phi^-1(u)), about 1e-11 with statrs).
    let sc = torsim::scenario::Scenario::preset("paper-fig15-study").unwrap();
    let st = torsim::study::Study::new(&sc, Some(64)).unwrap();
    let d = st.inputs.len();
    for i in 0..64 {
        let raw = st.sampler.unit(st.seed, st.samples, i, d);
        let z: Vec<f64> = raw
            .iter()
            .map(|&u| torsim::study::dist::phi_inv(u))
            .collect();
        let a = st.unit(i);
        let b = st.unit_from_normal(&z);
        for k in 0..d {
            assert!(
                (a[k] - b[k]).abs() < 1e-9,
                "sample {i} entry {k}: {} vs {}",
                a[k],
                b[k]
            );
        }
    }
}

/// Whether two intervals overlap.
fn overlap(a: (f64, f64), b: (f64, f64)) -> bool {
    a.0.max(b.0) <= a.1.min(b.1)
}

#[test]
fn subset_simulation_agrees_with_crude_monte_carlo_on_the_fig15_study() {
    // P(peak coupling torque > 139 %) per start of paper-fig15-study, about 1e-3 (the study's
    // 100,000 samples: p99 136.9 %, max 141.2 %): subset simulation with 1,000 start-ups a
    // level against 8,000 independent start-ups, on the CPU f64 backend.
    use torsim::risk::reliability::{Analysis, Method};
    let sc = torsim::scenario::Scenario::preset("paper-fig15-study").unwrap();
    let limits = vec!["max_coupling_torque_pct>139".to_string()];
    let b = torsim::backend::CpuF64;
    let opts = Options {
        level_samples: 1000,
        p0: 0.1,
        max_levels: 8,
        seed: 11,
    };
    let ss = Analysis::new(&sc, &limits, Method::Subset, opts).unwrap();
    let (s, metrics) = ss.run(&b, &mut |_, _, _| Ok(()), None).unwrap();
    let mc_opts = Options {
        level_samples: 8000,
        seed: 12,
        ..opts
    };
    let mc = Analysis::new(&sc, &limits, Method::MonteCarlo, mc_opts).unwrap();
    let (m, _) = mc.run(&b, &mut |_, _, _| Ok(()), None).unwrap();
    eprintln!(
        "subset {:.3e} (CoV {:.2}, {:?}, {} start-ups), Monte-Carlo {:.3e} ({:?}, {} start-ups)",
        s.p_f, s.cov, s.ci95, s.evaluations, m.p_f, m.ci95, m.evaluations
    );
    assert!(s.reached);
    assert!(s.p_f > 2e-4 && s.p_f < 5e-3, "about 1e-3: {}", s.p_f);
    assert!(overlap(s.ci95, m.ci95), "{:?} vs {:?}", s.ci95, m.ci95);
    // The last level's metrics are those of its samples: response = metric / limit.
    for (r, m) in s.responses.iter().zip(&metrics) {
        assert!((r - m[0] / 139.0).abs() < 1e-12, "{r} vs {}", m[0]);
    }
    // The failing samples lie on the side of a stronger supply (the largest importance).
    let k = ss
        .study
        .inputs
        .iter()
        .position(|i| i.key == "motor.average_torque_scale")
        .unwrap();
    assert!(s.importance[k] > 0.3, "{:?}", s.importance);
}

#[test]
fn cli_reliability_bad_input_exits_2_naming_the_flag() {
    let dir = std::env::temp_dir().join(format!("torsim-it-{}-rel-bad", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["--limit", "max_coupling_torque_pct"],
            &["--limit", "COLUMN>VALUE"],
        ),
        (
            &["--limit", "no_such_metric>1"],
            &["--limit", "no_such_metric", "max_coupling_torque_pct"],
        ),
        (
            &["--limit", "max_coupling_torque_pct>-5"],
            &["--limit max_coupling_torque_pct", "-5", "> 0"],
        ),
        (
            &["--limit", "max_coupling_torque_pct>abc"],
            &["--limit", "VALUE a number"],
        ),
        (
            &["--limit", "max_coupling_torque_pct>150", "--p0", "0.3"],
            &["p0", "0.3"],
        ),
        (
            &[
                "--limit",
                "max_coupling_torque_pct>150",
                "--level-samples",
                "10",
            ],
            &["level-samples", "10"],
        ),
        (
            &[
                "--limit",
                "max_coupling_torque_pct>150",
                "--target-cov",
                "0",
            ],
            &["target-cov", "(0, 1)"],
        ),
        (
            &[
                "--limit",
                "max_coupling_torque_pct>150",
                "--max-levels",
                "0",
            ],
            &["max-levels", "1 to 40"],
        ),
        (
            &["--limit", "max_coupling_torque_pct>150", "--runs", "0"],
            &["runs", "1 to 50"],
        ),
        (
            &[
                "--limit",
                "max_coupling_torque_pct>150",
                "--runs",
                "2",
                "--method",
                "mc",
            ],
            &["runs", "unless the method is subset"],
        ),
    ];
    for (extra, frags) in cases {
        let mut args = vec![
            "reliability",
            "paper-fig15-study",
            "--out",
            o,
            "--backend",
            "cpu",
        ];
        args.extend_from_slice(extra);
        let r = super::cli::torsim(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{extra:?}: {err}");
        for f in *frags {
            assert!(err.contains(f), "{extra:?}: `{f}` not in {err}");
        }
        assert!(
            !out.join("reliability.json").exists(),
            "{extra:?} wrote a result"
        );
    }
}

#[test]
fn cli_reliability_writes_its_folder_and_resumes() {
    // paper-fig15 under the default tolerances, 200 start-ups a level, an event two levels do
    // not reach: the run reports an upper bound; resumed with more levels it continues from its
    // checkpoint, the saved levels unchanged.
    let dir = std::env::temp_dir().join(format!("torsim-it-{}-rel-ok", std::process::id()));
    let o = dir.to_str().unwrap();
    let run = |levels: &str, resume: bool, p0: &str| {
        let mut args = vec![
            "reliability",
            "paper-fig15",
            "--limit",
            "max_coupling_torque_pct>140",
            "--limit",
            "max_pp_deflection_deg>1.6",
            "--level-samples",
            "200",
            "--p0",
            p0,
            "--max-levels",
            levels,
            "--backend",
            "cpu",
            "--out",
            o,
            "--json",
        ];
        if resume {
            args.push("--resume");
        }
        super::cli::torsim(&args)
    };
    let r = run("2", false, "0.1");
    assert_eq!(
        r.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    for k in [
        "p_f",
        "cov",
        "ci95",
        "levels",
        "startups",
        "importance_factors",
        "most_likely_failure_point",
        "mc_startups_for_same_cov",
        "reached_failure_threshold",
    ] {
        assert!(v.get(k).is_some(), "{k} missing: {v}");
    }
    assert_eq!(v["limits"].as_array().unwrap().len(), 2);
    assert_eq!(v["levels"].as_array().unwrap().len(), 2);
    assert_eq!(v["reached_failure_threshold"], false, "{v}");
    let saved: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("reliability.json")).unwrap()).unwrap();
    assert_eq!(saved["p_f"], v["p_f"]);
    let t = torsim::study::table::Table::read(&dir.join("samples.parquet"), None).unwrap();
    assert_eq!(t.height(), 200);
    for c in [
        "response",
        "fails",
        "max_coupling_torque_pct",
        "max_pp_deflection_deg",
    ] {
        assert!(t.column_names().iter().any(|n| n == c), "{c}");
    }
    // Another p0 is another run: refused, nothing overwritten.
    let r3 = run("4", true, "0.2");
    let err = String::from_utf8_lossy(&r3.stderr);
    assert_eq!(r3.status.code(), Some(2), "{err}");
    assert!(err.contains("resume"), "{err}");
    // More levels: continues.
    let r2 = run("6", true, "0.1");
    assert_eq!(
        r2.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&r2.stderr)
    );
    let v2: serde_json::Value = serde_json::from_slice(&r2.stdout).unwrap();
    let l1 = v["levels"].as_array().unwrap();
    let l2 = v2["levels"].as_array().unwrap();
    assert!(l2.len() > 2, "{v2}");
    assert_eq!(&l2[..2], &l1[..], "the saved levels are kept");
    assert_eq!(v2["reached_failure_threshold"], true, "{v2}");
}

#[test]
fn cli_reliability_runs_side_by_side_and_resumes_them() {
    // `--runs 2`: the first run is the single run of the same seed, the estimate the mean of
    // the two; a checkpoint of two runs resumes as two runs (with more levels, the levels of
    // the uninterrupted runs), and not as one.
    let base = std::env::temp_dir().join(format!("torsim-it-{}-rel-runs", std::process::id()));
    let run = |dir: &str, runs: &str, levels: &str, resume: bool| {
        let out = base.join(dir);
        let mut args = vec![
            "reliability",
            "paper-fig15",
            "--limit",
            "max_coupling_torque_pct>140",
            "--level-samples",
            "100",
            "--max-levels",
            levels,
            "--runs",
            runs,
            "--backend",
            "cpu",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ];
        if resume {
            args.push("--resume");
        }
        let r = super::cli::torsim(&args);
        (
            r.status.code(),
            r.stdout,
            String::from_utf8_lossy(&r.stderr).to_string(),
        )
    };
    let json = |(code, out, err): (Option<i32>, Vec<u8>, String)| -> serde_json::Value {
        assert_eq!(code, Some(0), "{err}");
        serde_json::from_slice(&out).unwrap()
    };
    let one = json(run("one", "1", "2", false));
    let two = json(run("two", "2", "2", false));
    let r = two["runs"].as_array().unwrap();
    assert_eq!(r.len(), 2, "{two}");
    assert_eq!(r[0]["p_f"], one["p_f"]);
    assert_eq!(r[0]["startups"], one["startups"]);
    let mean = 0.5 * (r[0]["p_f"].as_f64().unwrap() + r[1]["p_f"].as_f64().unwrap());
    assert!(
        (two["p_f"].as_f64().unwrap() - mean).abs() <= 1e-15 * mean,
        "{two}"
    );
    // Two levels do not reach 140 %: both estimates are p0^2, their CoVs the seeds' own.
    assert_ne!(r[0]["cov"], r[1]["cov"], "two seeds, two runs");
    assert_eq!(r[0]["cov"], one["cov"]);
    // As one run: refused, naming --runs; nothing written over.
    let (code, _, err) = run("two", "1", "3", true);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--runs") && err.contains("2, the runs of the checkpoint"),
        "{err}"
    );
    let resumed = json(run("two", "2", "3", true));
    let whole = json(run("whole", "2", "3", false));
    assert_eq!(resumed["runs"], whole["runs"]);
    assert_eq!(resumed["p_f"], whole["p_f"]);
    assert_eq!(resumed["levels"], whole["levels"]);
}

#[test]
fn cli_reliability_keeps_the_checkpoint_of_a_run_that_finished_before_the_resume() {
    // At 130 % the first run's level 0 already reaches the limit and the second's does not
    // (100 start-ups a level, the default seed): after one level the first run is finished.
    // Resumed, only the second goes on; the checkpoint it writes keeps the first run's, so a
    // second resume is again one of two runs, and both resumes end where the uninterrupted
    // runs end.
    let base = std::env::temp_dir().join(format!("torsim-it-{}-rel-keep", std::process::id()));
    let run = |dir: &str, levels: &str, resume: bool| {
        let out = base.join(dir);
        let mut args = vec![
            "reliability",
            "paper-fig15",
            "--limit",
            "max_coupling_torque_pct>130",
            "--level-samples",
            "100",
            "--max-levels",
            levels,
            "--runs",
            "2",
            "--backend",
            "cpu",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ];
        if resume {
            args.push("--resume");
        }
        let r = super::cli::torsim(&args);
        assert_eq!(
            r.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&r.stderr)
        );
        serde_json::from_slice::<serde_json::Value>(&r.stdout).unwrap()
    };
    let first = run("keep", "1", false);
    let r = first["runs"].as_array().unwrap();
    assert_eq!(
        r[0]["startups"], 100,
        "the first run finished at level 0: {first}"
    );
    assert_eq!(
        r[1]["startups"], 100,
        "the second ran out of levels: {first}"
    );
    assert!(first["reached_failure_threshold"] == false, "{first}");
    let resumed = run("keep", "3", true);
    let ck: serde_json::Value =
        serde_json::from_slice(&std::fs::read(base.join("keep").join("checkpoint.json")).unwrap())
            .unwrap();
    assert_eq!(
        ck["checkpoints"].as_array().map(Vec::len),
        Some(2),
        "both runs kept"
    );
    assert_eq!(resumed["runs"], run("whole3", "3", false)["runs"]);
    let again = run("keep", "4", true);
    assert_eq!(again["runs"], run("whole4", "4", false)["runs"]);
}

#[test]
fn importance_sampling_at_the_design_point_of_a_linear_limit_state() {
    // y = a.z > beta in 6 dimensions, centred on the exact design point beta a: P = Phi(-beta)
    // within 3 of the estimate's CoV, and a CoV far below crude Monte-Carlo's for the same
    // draws (the estimator's point); centred on the origin it is crude Monte-Carlo.
    use torsim::risk::subset::importance_sampling;
    let dims = 6;
    let a = 1.0 / (dims as f64).sqrt();
    let beta = 4.26;
    let truth = phi(-beta);
    let mut model = |z: &[Vec<f64>]| Ok(z.iter().map(|z| z.iter().map(|x| a * x).sum()).collect());
    let center = vec![beta * a; dims];
    let e = importance_sampling(beta, &center, 4000, 5, &mut model).unwrap();
    eprintln!("IS: {:.4e} (truth {truth:.4e}), CoV {:.3}", e.p_f, e.cov);
    assert!(
        (e.p_f - truth).abs() <= 3.0 * e.cov * truth,
        "{} vs {truth}",
        e.p_f
    );
    assert!(e.cov < 0.05, "{}", e.cov);
    let zero = vec![0.0; dims];
    let mut step = |z: &[Vec<f64>]| Ok(z.iter().map(|z| z[0]).collect());
    let m = importance_sampling(1.0, &zero, 20_000, 5, &mut step).unwrap();
    let sd = (phi(-1.0) * (1.0 - phi(-1.0)) / 20_000.0).sqrt();
    assert!((m.p_f - phi(-1.0)).abs() < 4.0 * sd, "{}", m.p_f);
}

#[test]
fn chain_gamma_of_frozen_chains_is_their_length_less_one() {
    // Chains that never move: every state equals its seed's, so the indicator is fully
    // correlated along a chain: gamma = 2 sum_{k=1}^{Ns-1} (1 - k/Ns) = Ns - 1.
    use torsim::risk::subset::chain_gamma;
    let frozen: Vec<Vec<bool>> = (0..10).map(|j| vec![j < 3; 5]).collect();
    let g = chain_gamma(&frozen, 0.3);
    assert!((g - 4.0).abs() < 1e-12, "{g}");
}

#[test]
fn lognormal_interval_brackets_the_estimate_symmetrically_in_log() {
    use torsim::risk::subset::lognormal_interval;
    let (lo, hi) = lognormal_interval(1e-4, 0.2);
    assert!(lo < 1e-4 && hi > 1e-4);
    // exp(-z s) exp(z s) = 1: the bounds' product is p^2.
    assert!((lo * hi - 1e-8).abs() < 1e-20);
}
