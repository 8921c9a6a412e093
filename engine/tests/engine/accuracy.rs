//! Accuracy of every preset's own step control against a converged run: 1,000 samples
//! jittered by +-10 %, each integrated by the backend with the preset's `[simulation]` and by
//! the CPU f64 path at a fixed 0.0625 ms step (an eighth of the default), compared under the
//! targets of `torsim_engine::accuracy` (peaks 0.1 % relative, `t_cross_s` 3 ms, damage 2 %,
//! `reached_pullin` equal, every run `ok`). The reference is converged: its own steps halve
//! to within 1e-5 of it on the peaks (the Newmark error goes as dt^2, a factor 64 below the
//! default step's).
//!
//! `t_pullin_s` is held to 3 ms on all but [`PULLIN_LATE`] samples per 1,000 and to
//! [`PULLIN_MAX_S`] on every one: at the default 0.5 ms step, 2 to 5 samples per 1,000 of the
//! paper presets pull in 3.9 to 7.4 ms late (measured; the median error is 0.5 ms, p99
//! 2.8 ms). They are not ill-conditioned under a 1e-5 change of `J1`, and a fixed 0.25 ms
//! step brings them within 2.7 ms: the late tail is the step's. As everywhere, a sample whose
//! reference is ill-conditioned (a crossing that moves past the target when `J1` moves by at
//! most 1e-5) is excused for that quantity, at most 5 per 1,000; for `t_pullin_s`, whose
//! target of 3 ms is close to the step's own error, a 1e-5 change of `J1` brings up to 13
//! samples per 1,000 within it (a slip cycle late, or 3 to 4 ms off), and [`PULLIN_EXCUSED`]
//! are allowed.
//!
//! `general-integrally-geared` is not held to the targets: its pinion shafts' modes at 1.1 and
//! 1.45 kHz are resolved neither by the preset's steps nor by the reference (0.57 rad of phase
//! a reference step); its peak-to-peak twists differ by up to 8 % between the two.

use super::gpu::gpu;
use torsim_engine::accuracy::{self, TIME_S};
use torsim_engine::backend::{Backend, CpuF32, CpuF64};
use torsim_engine::bench::jittered_trains;
use torsim_engine::engine::Outcome;
use torsim_engine::model::SolverParams;
use torsim_engine::scenario::Scenario;

const SAMPLES: usize = 1000;
/// Samples per 1,000 allowed to miss the `t_pullin_s` target of 3 ms (module docs).
const PULLIN_LATE: usize = 10;
/// Largest `t_pullin_s` difference of any sample [s] (module docs).
const PULLIN_MAX_S: f64 = 20e-3;
/// Samples per 1,000 whose `t_pullin_s` may be excused as ill-conditioned (module docs).
const PULLIN_EXCUSED: usize = 20;

struct Batch {
    name: &'static str,
    train: torsim_engine::model::Train,
    params: Vec<SolverParams<f64>>,
    reference: Vec<Outcome>,
}

fn batch(name: &'static str) -> Batch {
    let sc = Scenario::preset(name).unwrap();
    let trains = jittered_trains(&sc, SAMPLES, 0.1, 3).unwrap();
    let params: Vec<SolverParams<f64>> = trains.iter().map(SolverParams::from_train).collect();
    let ref_params: Vec<SolverParams<f64>> = params.iter().map(accuracy::reference).collect();
    let reference = CpuF64.run(&ref_params).unwrap();
    Batch {
        name,
        train: sc.resolve().unwrap(),
        params,
        reference,
    }
}

fn check(b: &Batch, backend: &str, other: &[Outcome]) {
    let r = accuracy::compare(Some(&b.train), &b.params, &b.reference, other);
    let mut failed = vec![];
    for m in &r.metrics {
        if m.tolerance.is_some() {
            eprintln!(
                "{backend} {} {:<44} max {:.3e} (well-conditioned {:.3e}) target {:?} {}",
                b.name,
                m.metric,
                m.max,
                m.max_well_conditioned,
                m.tolerance,
                if m.pass { "" } else { "MISS" }
            );
        }
        if !m.pass && m.metric != "t_pullin_s" {
            failed.push(m.metric.clone());
        }
    }
    for (metric, samples) in &r.ill_conditioned {
        eprintln!(
            "{backend} {}: {metric} ill-conditioned: {samples:?}",
            b.name
        );
        let bound = if metric == "t_pullin_s" {
            PULLIN_EXCUSED
        } else {
            SAMPLES / 200
        };
        assert!(
            samples.len() <= bound,
            "{backend} {}: {metric}: {} ill-conditioned samples",
            b.name,
            samples.len()
        );
    }
    assert!(
        failed.is_empty(),
        "{backend} {}: {failed:?} miss the target",
        b.name
    );
    assert_eq!(r.reached_pullin_mismatches, 0, "{backend} {}", b.name);
    assert_eq!(r.status_mismatches, 0, "{backend} {}", b.name);
    // t_pullin_s: the late tail (module docs), excused samples left out.
    let excused: Vec<usize> = r
        .ill_conditioned
        .iter()
        .filter(|(m, _)| m == "t_pullin_s")
        .flat_map(|(_, v)| v.clone())
        .collect();
    let diffs: Vec<f64> = b
        .reference
        .iter()
        .zip(other)
        .enumerate()
        .filter(|(i, _)| !excused.contains(i))
        .filter_map(|(_, (r, o))| Some((o.metrics.t_pullin_s? - r.metrics.t_pullin_s?).abs()))
        .collect();
    let late = diffs.iter().filter(|&&d| d > TIME_S).count();
    let worst = diffs.iter().fold(0.0f64, |a, &d| a.max(d));
    eprintln!(
        "{backend} {}: t_pullin_s beyond 3 ms on {late} of {} samples, worst {worst:.3e} s",
        b.name,
        diffs.len()
    );
    assert!(
        late <= PULLIN_LATE,
        "{backend} {}: {late} late pull-ins",
        b.name
    );
    assert!(
        worst <= PULLIN_MAX_S,
        "{backend} {}: t_pullin_s off by {worst}",
        b.name
    );
}

fn presets_on_cpu(names: &[&'static str]) {
    for &name in names {
        let b = batch(name);
        let other = CpuF64.run(&b.params).unwrap();
        check(&b, "cpu", &other);
    }
}

#[test]
fn paper_presets_meet_the_accuracy_target_on_cpu_f64() {
    presets_on_cpu(&["paper-fig08", "paper-fig09", "paper-fig10", "paper-fig14"]);
}

#[test]
fn general_presets_meet_the_accuracy_target_on_cpu_f64() {
    presets_on_cpu(&["paper-fig17-general", "general-gearbox-2casing"]);
}

#[test]
fn dual_absorber_presets_meet_the_accuracy_target_on_every_backend() {
    let g = gpu();
    for name in ["paper-fig15", "paper-fig17"] {
        let b = batch(name);
        check(&b, "cpu", &CpuF64.run(&b.params).unwrap());
        check(&b, "cpu-f32", &CpuF32.run(&b.params).unwrap());
        if let Some(g) = &g {
            check(&b, "gpu", &g.run(&b.params).unwrap());
        }
    }
}
