//! The lane-batched CPU path (`torsim_engine::solver::batch`, the `cpu` backend) against the scalar
//! reference (`torsim_engine::engine::simulate`, the `cpu-scalar` backend), which it must reproduce:
//! the same operations in the same order per lane.
//!
//! Contract: on every built-in preset, 64 samples jittered by +-10 %, with fixed and with
//! adaptive step control, every value of every [`Outcome`] (the section 5 metrics, every
//! element's and ring's, the crossing and pull-in times) agrees to [`REL`] relative, or to
//! [`ABS`] absolute for values within [`ABS`] of zero (every value is in degrees, % of `T_r`,
//! N m, seconds, cycles or damage per start: 1e-12 is far below anything reported), and the
//! status, the accepted and rejected step counts and the Newton iteration bound are equal. The
//! same holds for every step's [`StepState`] on a few samples, for a group whose size is not a
//! multiple of the lane count, for groups mixing shapes, and for samples that fail inside a
//! group (Newton not converged, non-finite state), which must end as their scalar runs end
//! while the lanes beside them carry on.

use torsim_engine::bench::jittered_trains;
use torsim_engine::engine::{run_lanes, simulate, Outcome};
use torsim_engine::model::SolverParams;
use torsim_engine::scenario::{Scenario, PRESETS};
use torsim_engine::solver::batch::{integrate_group, LANES};
use torsim_engine::solver::{integrate, Observer, RunInfo, Status, StepState};

/// Relative agreement required of every value.
const REL: f64 = 1e-12;
/// Absolute agreement accepted for values near zero.
const ABS: f64 = 1e-12;
/// Samples per preset.
const SAMPLES: usize = 64;

/// `n` jittered samples of `preset` under `step_control`. Adaptive steps are Newmark's: a
/// preset on the explicit step (`integrator = "rk4"`) takes Newmark at 0.5 ms for them.
fn samples(preset: &str, step_control: &str, n: usize) -> Vec<SolverParams<f64>> {
    samples_by(preset, step_control, None, n)
}

/// [`samples`] by `integrator` (at 0.5 ms where it is Newmark's), or the preset's own.
fn samples_by(
    preset: &str,
    step_control: &str,
    integrator: Option<&str>,
    n: usize,
) -> Vec<SolverParams<f64>> {
    let mut sc = Scenario::preset(preset).unwrap();
    sc.simulation.step_control = step_control.into();
    let integrator = integrator.or((step_control == "adaptive").then_some("newmark"));
    if let Some(i) = integrator {
        if i != sc.simulation.integrator {
            sc.simulation.integrator = i.into();
            sc.simulation.dt_s = 5e-4;
        }
    }
    let trains = jittered_trains(&sc, n, 0.1, 11).unwrap();
    trains.iter().map(SolverParams::from_train).collect()
}

/// The largest relative difference of any number in `a` and `b` (JSON of two outcomes), with
/// every non-number equal; `Err` with the path of the first mismatch.
fn worst(a: &serde_json::Value, b: &serde_json::Value, path: &str) -> Result<f64, String> {
    use serde_json::Value as J;
    match (a, b) {
        (J::Number(x), J::Number(y)) => {
            if x.is_f64() || y.is_f64() {
                let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
                let d = (x - y).abs();
                let scale = x.abs().max(y.abs());
                if d <= ABS && scale <= ABS {
                    return Ok(0.0);
                }
                let rel = d / scale;
                if rel <= REL {
                    Ok(rel)
                } else {
                    Err(format!("{path}: {x} vs {y} (rel {rel:.3e})"))
                }
            } else if x == y {
                Ok(0.0)
            } else {
                Err(format!("{path}: {x} vs {y}"))
            }
        }
        (J::Object(x), J::Object(y)) => {
            if x.len() != y.len() {
                return Err(format!("{path}: keys differ"));
            }
            let mut w = 0.0f64;
            for (k, v) in x {
                let other = y.get(k).ok_or_else(|| format!("{path}.{k} missing"))?;
                w = w.max(worst(v, other, &format!("{path}.{k}"))?);
            }
            Ok(w)
        }
        (J::Array(x), J::Array(y)) => {
            if x.len() != y.len() {
                return Err(format!("{path}: lengths differ"));
            }
            let mut w = 0.0f64;
            for (k, (v, o)) in x.iter().zip(y).enumerate() {
                w = w.max(worst(v, o, &format!("{path}[{k}]"))?);
            }
            Ok(w)
        }
        _ if a == b => Ok(0.0),
        _ => Err(format!("{path}: {a} vs {b}")),
    }
}

/// Asserts the batch outcomes against the scalar ones; the largest relative difference.
fn check(label: &str, reference: &[Outcome], batch: &[Outcome]) -> f64 {
    assert_eq!(reference.len(), batch.len(), "{label}");
    let mut w = 0.0f64;
    for (i, (r, b)) in reference.iter().zip(batch).enumerate() {
        let (r, b) = (
            serde_json::to_value(r).unwrap(),
            serde_json::to_value(b).unwrap(),
        );
        match worst(&r, &b, "") {
            Ok(d) => w = w.max(d),
            Err(e) => panic!("{label} sample {i}: {e}"),
        }
    }
    w
}

fn preset_names() -> Vec<&'static str> {
    PRESETS.iter().map(|(n, _)| *n).collect()
}

fn presets_agree(step_control: &str) {
    let mut overall = 0.0f64;
    for name in preset_names() {
        let sc = Scenario::preset(name).unwrap();
        let windings = sc.motor.model.is_some();
        let ramp = sc.drive.as_ref().is_some_and(|d| d.ramp.is_some());
        if (windings || ramp) && step_control == "adaptive" {
            // A motor modelled by its windings, and a drive's ramp, run fixed steps in this
            // version (the scenario refuses adaptive ones).
            continue;
        }
        let params = samples(name, step_control, SAMPLES);
        let reference: Vec<Outcome> = params.iter().map(simulate).collect();
        let batch = run_lanes(&params);
        let w = check(&format!("{name} {step_control}"), &reference, &batch);
        let rejected: u64 = batch.iter().map(|o| o.rejected_steps).sum();
        let steps: Vec<u64> = batch.iter().map(|o| o.steps).collect();
        eprintln!(
            "{name} {step_control}: max rel diff {w:.3e}, steps {}..{}, rejected {rejected}",
            steps.iter().min().unwrap(),
            steps.iter().max().unwrap()
        );
        overall = overall.max(w);
    }
    eprintln!("every preset, {step_control}: max rel diff {overall:.3e}");
}

#[test]
fn batch_matches_scalar_on_every_preset_fixed_steps() {
    presets_agree("fixed");
}

#[test]
fn batch_matches_scalar_on_every_preset_adaptive_steps() {
    presets_agree("adaptive");
}

/// The steps each sample's observer saw, as the fields of every [`StepState`].
#[derive(Default)]
struct Record(Vec<Vec<f64>>);

impl Observer<f64> for Record {
    fn observe(&mut self, s: &StepState<f64>) {
        let n = s.n_nodes;
        let mut row = vec![s.step as f64, s.t, s.dt, n as f64];
        for a in [
            &s.w,
            &s.dphi,
            &s.twist,
            &s.twist_rate,
            &s.twist_acc,
            &s.elastic_stiffness,
            &s.elastic_torque,
            &s.torque,
            &s.damping,
            &s.damping_rate,
            &s.load,
        ] {
            row.extend_from_slice(&a[..n]);
        }
        row.extend_from_slice(&s.rubber_deflection);
        row.extend([s.motor_torque, s.motor_torque_rate, s.w_exc, s.theta]);
        self.0.push(row);
    }
}

/// Runs `params[members]` as one group with recording observers; per member its record and
/// run summary, in member order.
fn group_records(params: &[SolverParams<f64>], members: &[usize]) -> Vec<(Record, RunInfo<f64>)> {
    let mut out: Vec<Option<(Record, RunInfo<f64>)>> = (0..params.len()).map(|_| None).collect();
    integrate_group(
        params,
        members,
        |_| Record::default(),
        |i, r, info| {
            assert!(out[i].is_none(), "sample {i} finished twice");
            out[i] = Some((r, info));
        },
    );
    members
        .iter()
        .map(|&i| out[i].take().expect("every member finishes"))
        .collect()
}

fn assert_runs_match(label: &str, p: &SolverParams<f64>, got: &(Record, RunInfo<f64>)) {
    let mut want = Record::default();
    let info = integrate(p, &mut want);
    let (rec, got_info) = got;
    assert_eq!(got_info.status, info.status, "{label}");
    assert_eq!(got_info.steps, info.steps, "{label}");
    assert_eq!(got_info.rejected, info.rejected, "{label}");
    assert_eq!(got_info.newton_iters_max, info.newton_iters_max, "{label}");
    assert_eq!(
        got_info.newton_iters_total, info.newton_iters_total,
        "{label}"
    );
    assert_eq!(rec.0.len(), want.0.len(), "{label}: observed steps");
    let close = |a: f64, b: f64| {
        (a == b) || (a.is_nan() && b.is_nan()) || (a - b).abs() <= REL * a.abs().max(b.abs())
    };
    for (k, (r, w)) in rec.0.iter().zip(&want.0).enumerate() {
        for (j, (a, b)) in r.iter().zip(w).enumerate() {
            assert!(close(*a, *b), "{label}: step {k} field {j}: {a} vs {b}");
        }
    }
    let t = |x: Option<f64>| x.unwrap_or(-1.0);
    assert!(close(t(got_info.t_pullin), t(info.t_pullin)), "{label}");
    assert!(close(got_info.t_last, info.t_last), "{label}");
}

#[test]
fn batch_hands_every_step_state_of_the_scalar_path() {
    for (name, ctl) in [
        ("paper-fig15", "fixed"),
        ("paper-fig17", "adaptive"),
        ("paper-fig08", "adaptive"),
        ("general-gearbox-2casing", "adaptive"),
        ("general-integrally-geared", "fixed"),
    ] {
        let params = samples(name, ctl, 2 * LANES + 1);
        let members: Vec<usize> = (0..params.len()).collect();
        let got = group_records(&params, &members);
        for (i, g) in got.iter().enumerate() {
            assert_runs_match(&format!("{name} {ctl} sample {i}"), &params[i], g);
        }
    }
}

#[test]
fn batch_group_of_any_size_matches_scalar() {
    // 1, LANES - 1, LANES + 1 and 2 LANES + 3 members: lanes idle from the start, and a
    // last refill that leaves lanes empty.
    let params = samples("paper-fig09", "fixed", 2 * LANES + 3);
    for size in [1, LANES - 1, LANES + 1, 2 * LANES + 3] {
        let members: Vec<usize> = (0..size).rev().collect();
        let got = group_records(&params, &members);
        for (k, &i) in members.iter().enumerate() {
            assert_runs_match(&format!("size {size} sample {i}"), &params[i], &got[k]);
        }
    }
}

#[test]
fn batch_failing_samples_end_as_on_the_scalar_path() {
    let mut params = samples_by("paper-fig15", "fixed", Some("newmark"), 2 * LANES + 2);
    // One Newton update a step: the first step needs two.
    params[1].newton_max_iter = 1;
    // A NaN inertia: the first step is non-finite.
    params[4].inertia[1] = f64::NAN;
    // No Newton update at all.
    params[6].newton_max_iter = 0;
    let mut adaptive = samples("paper-fig15", "adaptive", LANES + 3);
    // Adaptive: a failed Newton iteration is a rejection while the step can shrink.
    adaptive[2].newton_max_iter = 1;
    adaptive[5].inertia[2] = f64::NAN;
    // The explicit step: a NaN inertia, its first step non-finite.
    let mut explicit = samples("paper-fig15", "fixed", LANES + 2);
    assert!(explicit[0].explicit);
    explicit[3].inertia[1] = f64::NAN;
    for (label, params, failing) in [
        ("fixed", &params, vec![1, 4, 6]),
        ("adaptive", &adaptive, vec![2, 5]),
        ("explicit", &explicit, vec![3]),
    ] {
        let members: Vec<usize> = (0..params.len()).collect();
        let got = group_records(params, &members);
        for (i, g) in got.iter().enumerate() {
            assert_runs_match(&format!("{label} sample {i}"), &params[i], g);
            if !failing.contains(&i) {
                assert_eq!(g.1.status, Status::Ok, "{label} sample {i}");
            }
        }
        let statuses: Vec<Status> = failing.iter().map(|&i| got[i].1.status).collect();
        eprintln!("{label}: failing samples end {statuses:?}");
        assert!(
            statuses.iter().any(|s| *s != Status::Ok),
            "{label}: a failing sample"
        );
        let reference: Vec<Outcome> = params.iter().map(simulate).collect();
        check(label, &reference, &run_lanes(params));
    }
}

#[test]
fn batch_mixed_shapes_keep_input_order() {
    // Samples of several shapes interleaved: grouped by shape, returned in input order.
    let names = [
        "paper-fig08",
        "paper-fig10",
        "paper-fig15",
        "general-gearbox-2casing",
    ];
    let sets: Vec<Vec<SolverParams<f64>>> = names.iter().map(|n| samples(n, "fixed", 5)).collect();
    let params: Vec<SolverParams<f64>> = (0..5)
        .flat_map(|k| sets.iter().map(move |s| s[k]))
        .collect();
    let reference: Vec<Outcome> = params.iter().map(simulate).collect();
    check("mixed", &reference, &run_lanes(&params));
}

/// The lane vector's operations (AVX intrinsics written by hand in `model::lanes`) against
/// the scalar `f64` operations they stand for, bit for bit, on every ordered pair of values
/// that exercise IEEE's corners: signed zeros, subnormals, infinities, NaN, and values whose
/// products and quotients round. (The presets above reach only finite, mostly positive
/// operands of `max` and `signum`.)
#[test]
fn lane_operations_match_scalar_f64_bit_for_bit() {
    let values = [
        0.0,
        -0.0,
        1.0,
        -1.0,
        2.5,
        -3.75,
        1.0 / 3.0,
        -7.1e-3,
        f64::MIN_POSITIVE,
        -f64::MIN_POSITIVE / 8.0,
        5e-324,
        f64::MAX,
        -f64::MAX,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        -f64::NAN,
        std::f64::consts::PI,
        1e154,
        -1e-154,
        20.5,
        // sin_cos's quadrant boundaries.
        std::f64::consts::FRAC_PI_4,
        -3.0 * std::f64::consts::FRAC_PI_4,
        5.0 * std::f64::consts::FRAC_PI_4,
        -7.0,
    ];
    match torsim_engine::solver::batch::lane_ops_match_scalar(&values) {
        Some(r) => r.unwrap(),
        None => {
            eprintln!("skip: this CPU has no AVX2; the batch runs its samples on the scalar path")
        }
    }
}

/// The step's sine and cosine (`model::lanes::sin_cos`, the kernel's algorithm: Cody-Waite and
/// Taylor polynomials) against libm's (to about half an ulp) on 400,001 points of [-8, 8],
/// the phases' range: in `f64` within 4e-16 absolute (measured 3.3e-16, 1.5 ulp of 1), in
/// `f32` within 1.8e-7 of the `f64` value of the `f32` argument (measured 1.44e-7, 1.2 ulp of
/// 1 in `f32`).
#[test]
fn sin_cos_is_libm_to_an_ulp() {
    let (mut e64, mut e32) = (0.0f64, 0.0f64);
    for k in -200_000..=200_000 {
        let x = k as f64 * 4e-5;
        let ((s, c), (s32, c32)) = torsim_engine::solver::batch::step_sin_cos(x);
        let (ls, lc) = x.sin_cos();
        e64 = e64.max((s - ls).abs()).max((c - lc).abs());
        let (ls, lc) = f64::from(x as f32).sin_cos();
        e32 = e32
            .max((f64::from(s32) - ls).abs())
            .max((f64::from(c32) - lc).abs());
    }
    eprintln!("sin_cos against libm on [-8, 8]: f64 {e64:.3e}, f32 {e32:.3e}");
    assert!(e64 <= 4e-16, "f64: {e64:e}");
    assert!(e32 <= 1.8e-7, "f32: {e32:e}");
}
