//! Accuracy of every preset's own step control against a converged run: 1,000 samples
//! jittered by +-10 %, each integrated by the backend with the preset's `[simulation]` and by
//! the CPU f64 path at a fixed 0.0625 ms step (an eighth of the default), compared under the
//! targets of `torsim_engine::accuracy` (peaks 0.1 % relative, `t_cross_s` 3 ms, damage 2 %,
//! the pull-in time's distribution, every run `ok`). The reference is converged: its own steps halve
//! to within 1e-5 of it on the peaks (the Newmark error goes as dt^2, a factor 64 below the
//! default step's).
//!
//! `t_pullin_s` is judged by its distribution (SPEC.md 4.1, `accuracy::pullin_check`): the
//! quantiles p1, p5, p50, p95 and p99 within 3 ms of the reference's, at most 1 % of the
//! samples more than 3 ms off. The fault presets meet that, and so do the paper presets by
//! their explicit order-4 step (`integrator = "rk4"`, 2 ms; `paper-fig10` and `paper-fig14` 1 ms), on every
//! backend, and so do the general presets: `general-gearbox-2casing` by adaptive Newmark at
//! a step tolerance of 3e-6 (its 1,823 Hz mesh mode rules the explicit step out; at 1e-5, 15
//! samples of 1,000 lay beyond 3 ms), `general-integrally-geared` by Newmark at 0.125 ms
//! (at the damping floor its meshes' magnifier law makes a root of -2.7e5 1/s, outside the
//! explicit step's region at any useful step; its peak-to-peak twists need the turning-point
//! gate, `metrics::PP_GATE_PU`). As everywhere, a sample whose reference is ill-conditioned
//! (a crossing that moves past the target when `J1` moves by at most 1e-5) is excused for
//! that quantity, at most 5 per 1,000.
//!
//! `general-integrally-geared` runs 250 samples here (its reference takes 600,000 steps a
//! start-up); the 1,000-sample measurement is `torsim crosscheck general-integrally-geared
//! --backend cpu --against fine --samples 1000` (README, "Integrators").

use super::gpu::gpu;
use torsim_engine::accuracy;
use torsim_engine::backend::{Backend, CpuF32, CpuF64};
use torsim_engine::bench::jittered_trains;
use torsim_engine::engine::Outcome;
use torsim_engine::model::SolverParams;
use torsim_engine::scenario::Scenario;

const SAMPLES: usize = 1000;

struct Batch {
    name: &'static str,
    train: torsim_engine::model::Train,
    params: Vec<SolverParams<f64>>,
    reference: Vec<Outcome>,
}

fn batch(name: &'static str) -> Batch {
    batch_of(name, SAMPLES)
}

fn batch_of(name: &'static str, n: usize) -> Batch {
    let sc = Scenario::preset(name).unwrap();
    let trains = jittered_trains(&sc, n, 0.1, 3).unwrap();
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

/// [`check`] with the pull-in time held to `(quantile difference [s], share beyond 3 ms)`.
fn check_with(b: &Batch, backend: &str, other: &[Outcome], (q_max, share): (f64, f64)) {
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
        if !m.pass {
            failed.push(m.metric.clone());
        }
    }
    for (metric, samples) in &r.ill_conditioned {
        eprintln!(
            "{backend} {}: {metric} ill-conditioned: {samples:?}",
            b.name
        );
        assert!(
            samples.len() <= b.params.len() / 200,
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
    assert_eq!(r.status_mismatches, 0, "{backend} {}", b.name);
    let pc = r
        .pullin
        .as_ref()
        .expect("the accuracy report judges pull-in");
    eprintln!(
        "{backend} {}: t_pullin_s quantiles (reference, compared) {:?}: largest difference \
         {:.3e} s; {} of {} samples beyond 3 ms",
        b.name,
        pc.quantiles,
        pc.max_quantile_diff_s,
        pc.beyond,
        b.params.len()
    );
    assert!(
        pc.max_quantile_diff_s <= q_max && pc.beyond_share <= share,
        "{backend} {}: t_pullin_s distribution",
        b.name
    );
}

/// SPEC.md 4.1's pull-in bounds.
const SPEC_PULLIN: (f64, f64) = (accuracy::TIME_S, accuracy::PULLIN_BEYOND);

/// Each preset's batch (its fine reference the longest part) once: `explicit` says whether
/// its defaults must take the explicit step.
fn presets_on_cpu(names: &[&'static str], explicit: bool, pullin: (f64, f64)) {
    for &name in names {
        let b = batch(name);
        assert_eq!(b.params[0].explicit, explicit, "{name}: explicit step");
        let other = CpuF64.run(&b.params).unwrap();
        check_with(&b, "cpu", &other, pullin);
    }
}

#[test]
fn paper_presets_meet_the_accuracy_target_on_cpu_f64() {
    presets_on_cpu(
        &["paper-fig08", "paper-fig09", "paper-fig10", "paper-fig14"],
        true,
        SPEC_PULLIN,
    );
}

#[test]
fn general_presets_meet_the_accuracy_target_on_cpu_f64() {
    presets_on_cpu(&["paper-fig17-general"], true, SPEC_PULLIN);
    presets_on_cpu(&["general-gearbox-2casing"], false, SPEC_PULLIN);
    let b = batch_of("general-integrally-geared", 250);
    assert!(!b.params[0].explicit && !b.params[0].adaptive);
    check_with(&b, "cpu", &CpuF64.run(&b.params).unwrap(), SPEC_PULLIN);
}

#[test]
fn dual_absorber_presets_meet_the_accuracy_target_on_every_backend() {
    let g = gpu();
    for name in ["paper-fig15", "paper-fig17"] {
        let b = batch(name);
        check_with(&b, "cpu", &CpuF64.run(&b.params).unwrap(), SPEC_PULLIN);
        check_with(&b, "cpu-f32", &CpuF32.run(&b.params).unwrap(), SPEC_PULLIN);
        if let Some(g) = &g {
            check_with(&b, "gpu", &g.run(&b.params).unwrap(), SPEC_PULLIN);
        }
    }
}

/// The fault presets, which start running on the supply at rated load (`[simulation] start =
/// "running"`), on the CPU and the GPU, on 64 samples: their fine reference is an eighth of a
/// 31 us step over 1.1 s (280,000 steps a start-up). The 1,000-sample measurement is the
/// README's (`torsim crosscheck sync-fault-bc --against fine --samples 1000`, every backend).
#[test]
fn fault_presets_meet_the_accuracy_target_on_every_backend() {
    let g = gpu();
    for name in ["sync-fault-abc", "sync-fault-bc"] {
        let b = batch_of(name, 64);
        let spec = (accuracy::TIME_S, accuracy::PULLIN_BEYOND);
        check_with(&b, "cpu", &CpuF64.run(&b.params).unwrap(), spec);
        if let Some(g) = &g {
            check_with(&b, "gpu", &g.run(&b.params).unwrap(), spec);
        }
    }
}

/// `sync-dol-start` by its composed step (`integrator = "newmark4"`, 0.4 ms) against the fine
/// reference (Newmark at 10 us, an eighth of the step per solve), on 48 samples, SPEC.md
/// 4.1's targets including the pull-in time's distribution (measured on 1,000 samples, CPU
/// f64: peaks within 2.4e-5, the air-gap torque's 2.0e-6, damage 1.7e-4, `t_cross_s` 1.4e-5
/// s, the pull-in quantiles within 0.22 ms and 6 samples beyond 3 ms, each the reference's own
/// error: its rerun at 5 us moves them by 4 to 17 ms towards the composed run; Newmark itself
/// at 50 us put 16 % of the samples beyond). The GPU's f64 kernel equals the CPU's
/// (`gpu::gpu_f64_agrees_with_cpu_f64_on_winding_presets`); its f32 kernel meets the same
/// targets (README, "Electrical events", for the 1,000-sample figures on lavapipe).
#[test]
fn sync_dol_start_meets_the_accuracy_target_by_the_composed_step() {
    let g = gpu();
    let b = batch_of("sync-dol-start", 48);
    assert_eq!(b.params[0].stages, 5, "the preset composes its step");
    assert!((b.params[0].dt - 4e-4).abs() < 1e-12);
    let spec = (accuracy::TIME_S, accuracy::PULLIN_BEYOND);
    check_with(&b, "cpu", &CpuF64.run(&b.params).unwrap(), spec);
    if let Some(g) = &g {
        check_with(&b, "gpu", &g.run(&b.params).unwrap(), spec);
    }
}
