//! Robust ring design (`torsim::risk::optimise`, `torsim::risk::tune`, `torsim tune`).
//!
//! - The optimiser on objectives whose minimiser is known in closed form: a correlated
//!   quadratic in the logarithms of two scales (minimiser (1.3, 1.4)), Rosenbrock's valley in
//!   the logarithms (minimiser `ln x = (0.2, 0.2)`), and a case whose minimiser lies outside the
//!   box in one of three scales (the answer is that bound, the others interior); the budget
//!   is never exceeded, and the first batch is the start with the space-filling points.
//! - Design scales keep common random numbers: a scaled distribution's quantile is the scale
//!   times the original's, and a study with a scaled ring key reproduces every sample's value
//!   times the factor, the other inputs unchanged.
//! - On paper-fig15, `tune` finds a ring at least as good as the best cell of a mistuning map
//!   at equal samples: the same 64 sample points per candidate and no more candidates than the
//!   map has cells. The tuner's objective at a map cell reproduces that cell's p95 exactly
//!   (the same sample points and the same detuned ring), so the comparison is on one function.
//! - The CLI writes its files, and bad input exits 2 naming the flag.

use torsim::backend::CpuF64;
use torsim::risk::mistuning::{self, Options as MapOptions};
use torsim::risk::optimise::{minimise, Options, Stage, Stop};
use torsim::risk::tune::{Options as TuneOptions, Tuner};
use torsim::scenario::Scenario;
use torsim::study::dist::Dist;
use torsim::study::Study;

type Res = torsim::error::Result<Vec<f64>>;

/// The search of `minimise` with no space-filling points, its Nelder-Mead run by the `argmin`
/// crate (0.11) itself: the points it evaluates, in order, with the same sine transform and
/// the same budget rule (a new point past `max_evals` ends the run). An independent reference
/// for the step that `risk::optimise` writes out.
fn argmin_search(
    bounds: &[(f64, f64)],
    start: &[f64],
    o: &Options,
    f: &dyn Fn(&[f64]) -> f64,
) -> (Vec<Vec<f64>>, Stop) {
    use argmin::core::{CostFunction, Executor, State, TerminationReason, TerminationStatus};
    use argmin::solver::neldermead::NelderMead;
    use std::cell::RefCell;
    struct P<'a> {
        bounds: &'a [(f64, f64)],
        f: &'a dyn Fn(&[f64]) -> f64,
        seen: RefCell<Vec<Vec<f64>>>,
        max_evals: usize,
    }
    impl P<'_> {
        fn scales(&self, t: &[f64]) -> Vec<f64> {
            t.iter()
                .zip(self.bounds)
                .map(|(&t, &(lo, hi))| {
                    let (a, b) = (lo.ln(), hi.ln());
                    (a + (b - a) * (1.0 + t.sin()) / 2.0).exp().clamp(lo, hi)
                })
                .collect()
        }
        fn add(&self, x: Vec<f64>) {
            let mut s = self.seen.borrow_mut();
            if !s.contains(&x) {
                s.push(x);
            }
        }
    }
    impl CostFunction for &P<'_> {
        type Param = Vec<f64>;
        type Output = f64;
        fn cost(&self, t: &Vec<f64>) -> Result<f64, argmin::core::Error> {
            let x = self.scales(t);
            let new = !self.seen.borrow().contains(&x);
            if new && self.seen.borrow().len() >= self.max_evals {
                return Err(argmin::core::Error::msg("budget"));
            }
            let v = (self.f)(&x);
            self.add(x);
            Ok(if v.is_nan() { f64::INFINITY } else { v })
        }
    }
    let p = P {
        bounds,
        f,
        seen: RefCell::new(vec![start.to_vec()]),
        max_evals: o.max_evals,
    };
    let t0: Vec<f64> = start
        .iter()
        .zip(bounds)
        .map(|(&s, &(lo, hi))| {
            let u = ((s.ln() - lo.ln()) / (hi.ln() - lo.ln())).clamp(0.0, 1.0);
            (2.0 * u - 1.0).asin()
        })
        .collect();
    let mut simplex = vec![t0.clone()];
    for i in 0..t0.len() {
        let mut t = t0.clone();
        t[i] += if t0[i] + o.step <= std::f64::consts::FRAC_PI_2 {
            o.step
        } else {
            -o.step
        };
        simplex.push(t);
    }
    for t in &simplex {
        p.add(p.scales(t));
    }
    let solver = NelderMead::new(simplex).with_sd_tolerance(o.f_tol).unwrap();
    let run = Executor::new(&p, solver)
        .configure(|s| s.max_iters(o.max_evals as u64 * 4))
        .run();
    let stop = match &run {
        Ok(r) => match r.state().get_termination_status() {
            TerminationStatus::Terminated(TerminationReason::SolverConverged) => Stop::Converged,
            _ => Stop::Budget,
        },
        Err(_) => Stop::Budget,
    };
    (p.seen.into_inner(), stop)
}

#[test]
fn nelder_mead_is_argmins_step_and_speculation_takes_the_same_path_in_fewer_batches() {
    // Rosenbrock's valley in the logarithms (converges), three scales with the minimiser of
    // one outside the box (converges on the bound), and the quadratic under a budget of 20.
    let rosen = |x: &[f64]| {
        let (p, q) = (5.0 * x[0].ln(), 5.0 * x[1].ln());
        (1.0 - p).powi(2) + 100.0 * (q - p * p).powi(2)
    };
    let bound = |x: &[f64]| {
        (x[0].ln() - 3f64.ln()).powi(2) + (x[1].ln() - 0.9f64.ln()).powi(2) + x[2].ln().powi(2)
    };
    let quad = |x: &[f64]| (x[0].ln() - 0.3).powi(2) + x[1].ln().powi(2);
    type Case<'a> = (&'a dyn Fn(&[f64]) -> f64, Vec<(f64, f64)>, usize, f64);
    let cases: [Case; 3] = [
        (&rosen, vec![(0.3, 3.0); 2], 400, 1e-12),
        (&bound, vec![(0.5, 2.0); 3], 400, 1e-12),
        (&quad, vec![(0.5, 2.0); 2], 20, 0.0),
    ];
    for (k, (f, bounds, max_evals, f_tol)) in cases.into_iter().enumerate() {
        let n = bounds.len();
        let o = Options {
            explore: 0,
            max_evals,
            f_tol,
            ..Default::default()
        };
        let start = vec![1.0; n];
        let (reference, ref_stop) = argmin_search(&bounds, &start, &o, f);
        let run = |speculate: bool| {
            let mut batches = Vec::new();
            let mut g = |xs: &[Vec<f64>]| -> Res {
                batches.push(xs.len());
                Ok(xs.iter().map(|x| f(x)).collect())
            };
            let o = Options { speculate, ..o };
            let m = minimise(&bounds, &start, &o, &mut g).unwrap();
            (m, batches)
        };
        let (seq, seq_batches) = run(false);
        let xs: Vec<Vec<f64>> = seq.history.iter().map(|e| e.x.clone()).collect();
        assert_eq!(
            xs, reference,
            "case {k}: the points argmin's search evaluates, in order"
        );
        assert_eq!(seq.stop, ref_stop, "case {k}");
        assert_eq!(seq.used, seq.history.len());
        assert!(seq.used <= max_evals, "case {k}");
        let (spec, spec_batches) = run(true);
        assert_eq!(
            (&spec.x, spec.f, spec.stop),
            (&seq.x, seq.f, seq.stop),
            "case {k}"
        );
        assert_eq!(spec.used, seq.used, "case {k}");
        let key = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
        let mut a: Vec<Vec<u64>> = xs.iter().map(|x| key(x)).collect();
        let mut b: Vec<Vec<u64>> = spec
            .history
            .iter()
            .filter(|e| e.stage != Stage::Speculative)
            .map(|e| key(&e.x))
            .collect();
        a.sort();
        b.sort();
        assert_eq!(a, b, "case {k}: the points the search used");
        assert!(spec.history.len() > spec.used, "case {k}: speculated ahead");
        assert_eq!(spec.batches, spec_batches.len());
        assert_eq!(seq.batches, seq_batches.len());
        // One batch a step instead of one or two (measured: Rosenbrock 79 against 149).
        println!(
            "case {k}: {} batches speculative ({} evaluations), {} one at a time ({})",
            spec.batches,
            spec.history.len(),
            seq.batches,
            seq.history.len()
        );
        assert!(
            4 * spec.batches <= 3 * seq.batches,
            "case {k}: {} batches speculative, {} one at a time",
            spec.batches,
            seq.batches
        );
    }
}

#[test]
fn optimiser_finds_known_minima_within_bounds_and_budget() {
    // Correlated quadratic in (ln x0, ln x1), minimiser (1.3, 1.4): to 1e-3.
    let (a, b) = (1.3f64.ln(), 1.4f64.ln());
    let mut batches: Vec<usize> = Vec::new();
    let mut f = |xs: &[Vec<f64>]| -> Res {
        batches.push(xs.len());
        Ok(xs
            .iter()
            .map(|x| {
                let (u, v) = (x[0].ln() - a, x[1].ln() - b);
                3.0 * u * u + v * v + 0.5 * u * v
            })
            .collect())
    };
    let o = Options {
        f_tol: 1e-10,
        max_evals: 200,
        ..Default::default()
    };
    let m = minimise(&[(0.5, 2.0), (0.25, 4.0)], &[1.0, 1.0], &o, &mut f).unwrap();
    assert_eq!(m.stop, Stop::Converged);
    assert!(
        (m.x[0] / 1.3 - 1.0).abs() < 1e-3 && (m.x[1] / 1.4 - 1.0).abs() < 1e-3,
        "{:?}",
        m.x
    );
    // The first batch: the start and the 8 space-filling points; then the simplex (2 more).
    assert_eq!(batches[0], 1 + o.explore);
    assert_eq!(batches[1], 2);
    assert_eq!(m.history[0].stage, Stage::Start);
    assert_eq!(m.history[0].x, vec![1.0, 1.0]);
    assert!(m.history[1..=o.explore]
        .iter()
        .all(|e| e.stage == Stage::Explore));

    // Rosenbrock in (5 ln x0, 5 ln x1): minimiser ln x = (0.2, 0.2), f = 0 there.
    let mut f = |xs: &[Vec<f64>]| -> Res {
        Ok(xs
            .iter()
            .map(|x| {
                let (p, q) = (5.0 * x[0].ln(), 5.0 * x[1].ln());
                (1.0 - p).powi(2) + 100.0 * (q - p * p).powi(2)
            })
            .collect())
    };
    let o = Options {
        f_tol: 1e-12,
        max_evals: 400,
        ..Default::default()
    };
    let m = minimise(&[(0.3, 3.0), (0.3, 3.0)], &[1.0, 1.0], &o, &mut f).unwrap();
    for x in &m.x {
        assert!((x.ln() - 0.2).abs() < 2e-3, "{:?}", m.x);
    }
    assert!(m.history.len() <= 400);

    // Three scales, the first minimiser (3) outside its box [0.5, 2]: the bound 2.
    let mut f = |xs: &[Vec<f64>]| -> Res {
        Ok(xs
            .iter()
            .map(|x| {
                (x[0].ln() - 3f64.ln()).powi(2)
                    + (x[1].ln() - 0.9f64.ln()).powi(2)
                    + x[2].ln().powi(2)
            })
            .collect())
    };
    let bounds = [(0.5, 2.0); 3];
    let m = minimise(&bounds, &[1.0; 3], &o, &mut f).unwrap();
    assert!((m.x[0] - 2.0).abs() < 1e-6, "{:?}", m.x);
    assert!(
        (m.x[1] - 0.9).abs() < 1e-4 && (m.x[2] - 1.0).abs() < 1e-4,
        "{:?}",
        m.x
    );
    // Every point asked for lies in the box.
    assert!(m
        .history
        .iter()
        .all(|e| e.x.iter().zip(&bounds).all(|(x, b)| *x >= b.0 && *x <= b.1)));

    // A budget of 20 evaluations is kept (and reported).
    let mut f = |xs: &[Vec<f64>]| -> Res {
        Ok(xs
            .iter()
            .map(|x| (x[0].ln() - 0.3).powi(2) + x[1].ln().powi(2))
            .collect())
    };
    let o = Options {
        f_tol: 0.0,
        max_evals: 20,
        ..Default::default()
    };
    let m = minimise(&[(0.5, 2.0), (0.5, 2.0)], &[1.0, 1.0], &o, &mut f).unwrap();
    assert_eq!(m.stop, Stop::Budget);
    assert_eq!(m.history.len(), 20);
    // Bad options name themselves.
    let e = minimise(
        &[(0.5, 2.0)],
        &[1.0],
        &Options {
            max_evals: 5,
            ..Default::default()
        },
        &mut f,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("max-evals") && e.contains("at least 11"), "{e}");
    let e = minimise(&[(2.0, 3.0)], &[1.0], &Options::default(), &mut f)
        .unwrap_err()
        .to_string();
    assert!(e.contains("contain the start point"), "{e}");
}

#[test]
fn design_scales_keep_common_random_numbers() {
    let dists = [
        Dist::Normal { mean: 2.0, sd: 0.3 },
        Dist::Lognormal {
            mu_ln: 0.1,
            sigma_ln: 0.2,
        },
        Dist::Uniform { lo: 0.92, hi: 1.08 },
        Dist::Truncnormal {
            mean: 1.0,
            sd: 0.015,
            lo: 0.97,
            hi: 1.03,
        },
        Dist::Triangular {
            lo: 0.5,
            mode: 0.8,
            hi: 1.5,
        },
    ];
    for d in dists {
        for u in [0.001, 0.2, 0.5, 0.77, 0.999] {
            let (a, b) = (d.scaled(1.37).quantile(u), 1.37 * d.quantile(u));
            assert!((a / b - 1.0).abs() < 1e-12, "{d:?} at {u}: {a} vs {b}");
        }
    }
    // paper-fig15-study varies absorber.motor.stiffness_scale (uniform +-8 %).
    let s = Scenario::preset("paper-fig15-study").unwrap();
    let st = Study::new(&s, Some(64)).unwrap();
    let key = "absorber.motor.stiffness_scale";
    let scaled = st.with_scaled(key, 1.25).unwrap();
    let cols = st.input_columns();
    let k = cols.iter().position(|c| c == key).unwrap();
    for i in 0..64 {
        let (a, b) = (st.values(i), scaled.values(i));
        for (j, (x, y)) in a.iter().zip(&b).enumerate() {
            let want = if j == k { 1.25 * x } else { *x };
            assert!((y / want - 1.0).abs() < 1e-12, "{}: {y} vs {want}", cols[j]);
        }
    }
    // A key the study does not vary moves its nominal only.
    let c = st.with_scaled("absorber.damping_scale", 2.0).unwrap();
    assert_eq!(
        c.base_scenario().unwrap().absorber.damping_scale,
        2.0 * st.base_scenario().unwrap().absorber.damping_scale
    );
    assert_eq!(c.values(3), st.values(3));
    let e = st
        .with_scaled("absorber.nope", 2.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("absorber.nope"), "{e}");
}

#[test]
fn tune_on_paper_fig15_is_at_least_as_good_as_the_best_map_cell_at_equal_samples() {
    let s = Scenario::preset("paper-fig15").unwrap();
    let n = 64;
    let map_options = MapOptions::grid((0.7, 1.5, 5), (0.5, 2.0, 5), n).unwrap();
    let cells = map_options.stiffness_scales.len() * map_options.damping_scales.len();
    let map = mistuning::run(&s, &map_options, &CpuF64, &mut |_| {}).unwrap();
    let best = map
        .cells
        .iter()
        .min_by(|a, b| a.coupling_torque.p95.total_cmp(&b.coupling_torque.p95))
        .unwrap();
    let (bk, bc) = (best.stiffness_scale.unwrap(), best.damping_scale.unwrap());

    let t = Tuner::new(
        &s,
        "p95:max_coupling_torque_pct",
        TuneOptions {
            samples_per_eval: n,
            verify_samples: 128,
            max_evals: Some(cells),
            ..Default::default()
        },
    )
    .unwrap();
    // The tuner's objective at the best cell is that cell's p95: one function.
    let mut spent = 0;
    let v = t
        .per_sample(&t.study, &[(vec![bk, bc], 0.0)], &CpuF64, &mut spent)
        .unwrap();
    let at_cell = t.objective.of(&v[0]);
    assert!(
        (at_cell - best.coupling_torque.p95).abs() < 1e-9,
        "tuner {at_cell} vs map {}",
        best.coupling_torque.p95
    );
    let r = t.run(&CpuF64, &mut |line| eprintln!("{line}")).unwrap();
    assert!(r.search.history.len() <= cells);
    eprintln!(
        "best map cell (k {bk:.3}, c {bc:.3}) p95 {:.3}; tune {:?} p95 {:.3} on the same points; Kelly {:.3}",
        best.coupling_torque.p95, r.optimum.scales, r.optimum.search_value, r.reference.search_value
    );
    assert!(
        r.optimum.search_value <= best.coupling_torque.p95,
        "tune {} > best cell {}",
        r.optimum.search_value,
        best.coupling_torque.p95
    );
    // The scenario's ring is a map cell (k = c = 1 lies on no grid point here, so the map's
    // design p95 is its nearest cell; the reference is evaluated exactly).
    assert!(r.reference.search_value.is_finite());
    // On fresh points the optimum is not significantly worse than the best cell.
    let mut spent = 0;
    let v = t
        .per_sample(
            &t.verify,
            &[(vec![bk, bc], 0.0), (r.optimum.scales.clone(), 0.0)],
            &CpuF64,
            &mut spent,
        )
        .unwrap();
    let (cell_fresh, opt_fresh) = (t.objective.of(&v[0]), t.objective.of(&v[1]));
    assert!((opt_fresh - r.optimum.value).abs() < 1e-9);
    let (lo, hi) = t.objective.interval(&v[1]);
    assert!(
        lo <= cell_fresh || opt_fresh <= cell_fresh,
        "optimum {opt_fresh} (95 % {lo} to {hi}) worse than the best cell {cell_fresh} on fresh points"
    );
    // The optimum's ring in physical units follows from its factors.
    let (g, k) = (&r.optimum.rings[0], &r.reference.rings[0]);
    assert!(
        (g.stiffness_nm_per_rad / k.stiffness_nm_per_rad / r.optimum.scales[0] - 1.0).abs() < 1e-12
    );
    assert!(
        (g.damping_nms_per_rad / k.damping_nms_per_rad / r.optimum.scales[1] - 1.0).abs() < 1e-12
    );
    assert!(
        (g.tuning_frequency_hz / k.tuning_frequency_hz - r.optimum.scales[0].sqrt()).abs() < 1e-12
    );
    // The detuning search brackets the half-gain level when there is a gain.
    if let Some(d) = &r.detuning {
        for (side, x) in [
            (-1.0, d.frequency_detuning_pct.0),
            (1.0, d.frequency_detuning_pct.1),
        ] {
            if let Some(x) = x {
                assert!(x * side > 0.0 && x.abs() <= d.beyond_pct, "{x}");
            }
        }
    }
}

#[test]
fn cli_tune_writes_its_files_and_bad_input_exits_2_naming_the_flag() {
    let dir = std::env::temp_dir().join(format!("torsim-it-{}-tune", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let base = [
        "tune",
        "paper-fig15",
        "--out",
        o,
        "--backend",
        "cpu",
        "--samples-per-eval",
        "8",
        "--verify-samples",
        "8",
        "--explore",
        "4",
        "--max-evals",
        "10",
    ];
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["--vary", "stiffness,mass"],
            &["--vary", "mass", "stiffness, damping, inertia"],
        ),
        (&["--vary", "damping,damping"], &["--vary", "twice"]),
        (
            &["--rings", "motor_ring,nope"],
            &["--rings", "nope", "motor_ring, compressor_ring"],
        ),
        (
            &["--objective", "p100:max_coupling_torque_pct"],
            &["--objective", "0 < Q < 100"],
        ),
        (
            &["--objective", "p95:no_such_metric"],
            &["--objective", "no_such_metric"],
        ),
        (
            &["--objective", "exceedance:max_coupling_torque_pct>abc"],
            &["--objective", "VALUE a number"],
        ),
        (
            &["--stiffness-range", "1.2,2"],
            &["--stiffness-range", "0 < lo < 1 < hi"],
        ),
        (&["--damping-range", "0.5"], &["--damping-range", "lo,hi"]),
        (
            &["--verify-samples", "1"],
            &["--verify-samples", "2 to 1000000"],
        ),
        (
            &["--explore", "4", "--max-evals", "6"],
            &["max-evals", "at least 8"],
        ),
    ];
    for (extra, frags) in cases {
        let mut args = base[..6].to_vec();
        args.extend_from_slice(extra);
        let r = super::cli::torsim(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{extra:?}: {err}");
        for f in *frags {
            assert!(err.contains(f), "{extra:?}: `{f}` not in {err}");
        }
        assert!(!out.join("tune.json").exists(), "{extra:?} wrote a result");
    }
    let r = super::cli::torsim(&["tune", "paper-fig08", "--out", o, "--backend", "cpu"]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("absorber.placement"));

    let mut args = base.to_vec();
    args.extend_from_slice(&["--rings", "motor_ring,compressor_ring", "--json"]);
    let r = super::cli::torsim(&args);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("tune.json")).unwrap()).unwrap();
    assert_eq!(v["optimum"], file["optimum"]);
    let scales = v["optimum"]["scales"].as_object().unwrap();
    for k in [
        "motor_ring_stiffness_scale",
        "motor_ring_damping_scale",
        "compressor_ring_stiffness_scale",
        "compressor_ring_damping_scale",
    ] {
        assert!(scales.contains_key(k), "{k} missing in {scales:?}");
    }
    assert_eq!(v["optimiser"]["evaluations"].as_u64().unwrap(), 10);
    assert_eq!(v["optimum"]["rings"].as_array().unwrap().len(), 2);
    assert!(out.join("evaluations.parquet").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
