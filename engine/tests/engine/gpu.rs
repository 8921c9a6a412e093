//! Backend parity (the GPU issue's agreement contract): the same jittered samples on every
//! backend against the CPU f64 reference.
//!
//! On 1,000 samples jittered by +-10 % around paper-fig09, paper-fig15 and paper-fig17:
//! 0.5 % relative on the peak deflection, coupling and elastic torques and ring deflections,
//! 0.005 s on `t_pullin_s` and `t_cross_s`, `reached_pullin` equal, every status `ok`
//! (`torsim_engine::crosscheck`). A sample whose pull-in or crossing time moves past the tolerance
//! when `J1` changes by at most 1e-5 relative in the f64 reference itself is reported and left
//! out of that time's tolerance only (at most 5 per 1,000). The GPU run is also repeated and must be bit-identical.
//!
//! On 1,000 samples jittered by +-10 % around an 8-node general train (a coupling with the
//! non-linear rubber, a bull gear driving two pinions, branches, a ring on the hub, a second
//! S-N curve; `gpu_8node.toml`): the same contract for the main coupling's section 5 keys,
//! and for every element 0.5 % relative on each peak (`max_pp_twist_deg`, `max_abs_twist_deg`,
//! `max_torque_pct`, `max_elastic_torque_pct`, `max_dynamic_torque_pct`), or 1e-3 of the
//! element's own scale (its peak total torque for torques, its peak twist for twists) where
//! the peak is tiny; 0.5 % on every ring's deflection; for every fatigue slot 2 % relative on
//! the damage and 2 % (or one cycle) on the cycle count.
//!
//! On 1,000 samples jittered by +-10 % around each general preset (`general-gearbox-2casing`,
//! `general-integrally-geared`, `paper-fig17-general`): the catalog's tolerances
//! (`torsim_engine::metrics::catalog`) on every metric of every element and ring, with the same
//! conditioning rule (now applied to every toleranced quantity).
//!
//! The f64 variant of the kernel (where the adapter offers `SHADER_F64`) agrees with the CPU
//! reference to 1e-6 relative on the presets and on every value of the 8-node tree.
//!
//! A drive's ramp (`[drive.ramp]`, issue 23): on 16 samples jittered by +-10 % around each ramp
//! preset (`lci-compressor-ramp`, the paper's two-inertia train on an LCI; and
//! `pwm-compressor-ramp`, a 4-node geared train on a PWM inverter), the catalog's tolerances on
//! every metric of every element, in f32 against the CPU f64 reference, and to 1e-6 in f64; and
//! the same for the Newmark kernel at the paper's step form (`newmark` at 0.125 ms on the LCI
//! ramp: the loop's integral by the trapezoidal rule, Newton's motor row at its slope).
//!
//! Without an adapter the GPU tests print a skip line, unless `TORSIM_REQUIRE_GPU=1` (set by
//! `.ci/run`), where they fail.

use torsim_engine::backend::{gpu_required, Backend, CpuF32, CpuF64, Gpu};
use torsim_engine::bench::jittered_trains;
use torsim_engine::crosscheck::{compare, probe_all, Report};
use torsim_engine::gpu::GpuContext;
use torsim_engine::model::SolverParams;
use torsim_engine::scenario::Scenario;
use torsim_engine::solver::Status;

const PRESETS: [&str; 3] = ["paper-fig09", "paper-fig15", "paper-fig17"];
const SAMPLES: usize = 1000;

fn batch(preset: &str) -> Vec<SolverParams<f64>> {
    let trains = jittered_trains(&Scenario::preset(preset).unwrap(), SAMPLES, 0.1, 7).unwrap();
    trains.iter().map(SolverParams::from_train).collect()
}

pub fn gpu() -> Option<Gpu> {
    torsim_engine::backend::gpu_or_skip("GPU test").unwrap()
}

/// A line on the stderr handle itself (not `eprintln!`, which libtest captures): why a GPU
/// test skipped (only without `TORSIM_REQUIRE_GPU=1`).
pub fn say(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// Every compared metric of `r`: its largest difference, 99.9th percentile, worst sample.
fn print_report(name: &str, preset: &str, r: &Report) {
    for m in &r.metrics {
        eprintln!(
            "{name} {preset} {:<48} max {:.3e} p99.9 {:.3e} worst {} {}",
            m.metric,
            m.max,
            m.p999,
            m.worst_sample,
            if m.pass { "" } else { "FAIL" }
        );
    }
}

fn check(
    name: &str,
    preset: &str,
    params: &[SolverParams<f64>],
    reference: &[torsim_engine::engine::Outcome],
    other: &[torsim_engine::engine::Outcome],
) -> Report {
    let ill = probe_all(params, reference, other, 5e-3);
    let r = compare(reference, other, &ill);
    print_report(name, preset, &r);
    for (metric, samples) in &r.ill_conditioned {
        eprintln!(
            "{name} {preset}: {metric} ill-conditioned in the reference: samples {samples:?}"
        );
        // A handful per thousand at most: more would mean the backend, not the reference, moved.
        assert!(
            samples.len() <= SAMPLES / 200,
            "{metric}: too many ill-conditioned samples"
        );
    }
    assert!(r.pass, "{name} {preset}: cross-check failed");
    r
}

#[test]
fn gpu_f32_agrees_with_cpu_f64_on_jittered_presets() {
    let Some(g) = gpu() else { return };
    for preset in PRESETS {
        let params = batch(preset);
        let reference = CpuF64.run(&params).unwrap();
        let other = g.run(&params).unwrap();
        check("gpu", preset, &params, &reference, &other);
    }
}

/// The 8-node general train of the parity contract (module docs).
const GENERAL_8NODE: &str = include_str!("../gpu_8node.toml");

/// One compared value: (name, value, floor of the relative difference's denominator,
/// tolerance).
type TreeValue = (String, f64, f64, f64);

/// Every per-element, per-ring and per-fatigue-slot value of one outcome that the general-tree
/// contract compares: (name, value, floor of the relative difference's denominator,
/// tolerance). See the module docs.
fn tree_values(o: &torsim_engine::engine::Outcome, names: &[String]) -> Vec<TreeValue> {
    let mut v = vec![];
    for (e, m) in o.elements.iter().enumerate() {
        // 0.5 % relative, or 1e-3 of the element's own scale: a floor of 0.2 x the scale.
        let twist = 0.2 * m.max_abs_twist_deg;
        let torque = 0.2 * m.max_torque_pct;
        let n = &names[e];
        v.push((
            format!("{n} max_pp_twist_deg"),
            m.max_pp_twist_deg,
            twist,
            5e-3,
        ));
        v.push((
            format!("{n} max_abs_twist_deg"),
            m.max_abs_twist_deg,
            twist,
            5e-3,
        ));
        v.push((
            format!("{n} max_torque_pct"),
            m.max_torque_pct,
            torque,
            5e-3,
        ));
        let elastic = m.max_elastic_torque_pct;
        v.push((format!("{n} max_elastic_torque_pct"), elastic, torque, 5e-3));
        let dynamic = m.max_dynamic_torque_pct;
        v.push((format!("{n} max_dynamic_torque_pct"), dynamic, torque, 5e-3));
        if let (Some(c), Some(d)) = (m.rainflow_cycles, m.fatigue_damage) {
            v.push((format!("{n} rainflow_cycles"), c, 50.0, 2e-2));
            v.push((format!("{n} fatigue_damage"), d, 0.0, 2e-2));
        }
        if let Some(a) = m.max_cycle_amplitude_nm {
            v.push((format!("{n} max_cycle_amplitude_nm"), a, 0.0, 5e-3));
        }
        // A cycle at the rating may count on one side only: 1 cycle in 50.
        if let Some(c) = m.vibratory_cycles {
            v.push((format!("{n} vibratory_cycles"), c, 50.0, 2e-2));
        }
    }
    for (i, r) in o.rings.iter().enumerate() {
        v.push((
            format!("ring {i} max_deflection_deg"),
            r.max_deflection_deg,
            0.0,
            5e-3,
        ));
    }
    v
}

fn rel_diff(x: f64, reference: f64, floor: f64) -> f64 {
    (x - reference).abs() / reference.abs().max(floor).max(1e-300)
}

/// Every element, ring and fatigue slot of `other` against `reference` (module docs). A
/// sample out of tolerance whose backend value is within tolerance of the reference run with
/// `J1` perturbed by at most 1e-5 (`torsim_engine::crosscheck::PROBES`) is ill-conditioned in the
/// reference itself (a turning point that a rounding-level change creates or removes):
/// reported, and allowed for at most 5 samples per 1,000 and metric.
fn check_elements(
    label: &str,
    params: &[SolverParams<f64>],
    reference: &[torsim_engine::engine::Outcome],
    other: &[torsim_engine::engine::Outcome],
    names: &[String],
) {
    let mut worst: Vec<(String, f64, usize, f64)> = vec![];
    let mut ill: Vec<(String, Vec<usize>)> = vec![];
    let mut fail = vec![];
    for (k, (r, o)) in reference.iter().zip(other).enumerate() {
        assert_eq!(r.elements.len(), o.elements.len());
        assert_eq!(r.rings.len(), o.rings.len());
        let (rv, ov) = (tree_values(r, names), tree_values(o, names));
        assert_eq!(rv.len(), ov.len(), "{label}: fatigue slots differ");
        let mut probes: Option<Vec<Vec<TreeValue>>> = None;
        for (m, ((name, a, floor, tol), (_, b, _, _))) in rv.iter().zip(&ov).enumerate() {
            let d = rel_diff(*b, *a, *floor);
            if worst.len() <= m {
                worst.push((name.clone(), 0.0, 0, *tol));
            }
            if d > worst[m].1 {
                worst[m].1 = d;
                worst[m].2 = k;
            }
            if d <= *tol {
                continue;
            }
            let probes = probes.get_or_insert_with(|| {
                torsim_engine::crosscheck::PROBES
                    .iter()
                    .map(|&h| {
                        let mut p = params[k];
                        p.inertia[0] *= 1.0 + h;
                        tree_values(&torsim_engine::engine::simulate(&p), names)
                    })
                    .collect()
            });
            if probes
                .iter()
                .any(|pv| rel_diff(*b, pv[m].1, *floor) <= *tol)
            {
                match ill.iter_mut().find(|(n, _)| n == name) {
                    Some((_, s)) => s.push(k),
                    None => ill.push((name.clone(), vec![k])),
                }
            } else {
                fail.push(format!("{name} sample {k}: {b} vs {a}"));
            }
        }
    }
    for (name, max, sample, tol) in &worst {
        eprintln!("{label} {name:<40} max {max:.3e} (sample {sample}, tolerance {tol:.0e})");
    }
    for (name, samples) in &ill {
        eprintln!("{label}: {name} ill-conditioned in the reference: samples {samples:?}");
        assert!(
            samples.len() <= reference.len() / 200,
            "{label}: {name}: too many ill-conditioned samples"
        );
    }
    assert!(fail.is_empty(), "{label}: out of tolerance: {fail:#?}");
}

#[test]
fn gpu_f32_agrees_with_cpu_f64_on_a_general_8_node_tree() {
    let Some(g) = gpu() else { return };
    let scenario = Scenario::from_toml_str(GENERAL_8NODE, "gpu_8node.toml").unwrap();
    let trains = jittered_trains(&scenario, SAMPLES, 0.1, 11).unwrap();
    let names: Vec<String> = trains[0].elements.iter().map(|e| e.name.clone()).collect();
    let params: Vec<SolverParams<f64>> = trains.iter().map(SolverParams::from_train).collect();
    assert_eq!(params[0].n_nodes, 9);
    // The main coupling, hs_b's S-N curve, hs_a's vibratory rating.
    assert_eq!(params[0].n_fatigue, 3);
    let reference = CpuF64.run(&params).unwrap();
    let other = g.run(&params).unwrap();
    check("gpu", "general-8node", &params, &reference, &other);
    check_elements("gpu general-8node", &params, &reference, &other, &names);
}

#[test]
fn gpu_f32_agrees_with_cpu_f64_on_the_general_presets() {
    // Issue 8: 1,000 jittered samples of each general preset, the catalog's tolerances on
    // every metric of every element and ring (`torsim_engine::crosscheck`, the same contract as the
    // paper presets).
    let Some(g) = gpu() else { return };
    for preset in [
        "general-gearbox-2casing",
        "general-integrally-geared",
        "paper-fig17-general",
    ] {
        let params = batch(preset);
        let reference = CpuF64.run(&params).unwrap();
        let other = g.run(&params).unwrap();
        let r = check("gpu", preset, &params, &reference, &other);
        // Every element and ring was compared, not only the main coupling.
        let n_el = reference[0].elements.len();
        assert!(
            r.metrics
                .iter()
                .filter(|m| m.metric.starts_with("elem_"))
                .count()
                >= 6 * n_el
        );
    }
}

#[test]
fn gpu_results_identical_run_to_run() {
    let Some(g) = gpu() else { return };
    let params = batch("paper-fig17");
    let params = &params[..256];
    let a = g.run(params).unwrap();
    let b = g.run(params).unwrap();
    for (x, y) in a.iter().zip(&b) {
        let bits = |o: &torsim_engine::engine::Outcome| serde_json::to_string(o).unwrap();
        assert_eq!(bits(x), bits(y));
    }
}

#[test]
fn gpu_a_diverging_explicit_run_ends_non_finite() {
    // The explicit step forced past RK4's stability bound on the overdamped train's fast
    // root (`integrator::diverging_rk4_params`): the lane ends non-finite, as on the CPU,
    // and the kernel does not spin in the phase wrap (`PHASE_WRAP_LIMIT`), beside a lane of
    // the same train at a stable step, which ends ok.
    let Some(g) = gpu() else { return };
    let bad = super::integrator::diverging_rk4_params();
    let mut good = bad;
    good.dt = bad.dt / 10.0;
    good.dt_min = good.dt;
    let out = g.run(&[bad, good]).unwrap();
    assert_eq!(out[0].status, Status::NonFinite);
    assert_eq!(out[1].status, Status::Ok);
}

#[test]
fn gpu_lane_refill_changes_no_result_and_fills_the_lanes() {
    // Lane refill (engine/src/gpu/mod.rs): a sample's arithmetic does not depend on the lane that
    // runs it or on when it starts, so a chunk run by 16 lanes (each taking about eight
    // samples in turn, a partial workgroup) must give bit-identical outcomes to one lane per
    // sample, with fixed (paper-fig15) and adaptive (general-gearbox-2casing) steps. The
    // refilled run's lane utilisation (useful lane attempts over dispatched ones, counted,
    // not timed) must be at least 0.9 and above the one-lane-per-sample run's, whose chunk
    // runs at the pace of its longest start-up.
    let Some(g) = gpu() else { return };
    let one_per_sample = g.0;
    let Some(few) = GpuContext::new().expect("GPU initialisation") else {
        unreachable!("an adapter was found above")
    };
    let few = Gpu(few.with_lanes(16));
    let one = Gpu(one_per_sample);
    for preset in ["paper-fig15", "general-gearbox-2casing"] {
        let trains = jittered_trains(&Scenario::preset(preset).unwrap(), 128, 0.1, 11).unwrap();
        let params: Vec<SolverParams<f64>> = trains.iter().map(SolverParams::from_train).collect();
        assert!(
            one.0.lanes() >= params.len(),
            "the reference run has a lane per sample"
        );
        let _ = one.0.take_lane_stats();
        let a = one.run(&params).unwrap();
        let (ua, da) = one.0.take_lane_stats();
        let _ = few.0.take_lane_stats();
        let b = few.run(&params).unwrap();
        let (ub, db) = few.0.take_lane_stats();
        for (k, (x, y)) in a.iter().zip(&b).enumerate() {
            let bits = |o: &torsim_engine::engine::Outcome| serde_json::to_string(o).unwrap();
            assert_eq!(
                bits(x),
                bits(y),
                "{preset} sample {k}: refill changed the outcome"
            );
        }
        let (fa, fb) = (ua as f64 / da as f64, ub as f64 / db as f64);
        eprintln!("{preset}: lane utilisation one lane per sample {fa:.3}, 16 lanes {fb:.3}");
        assert_eq!(ua, ub, "{preset}: the same useful attempts");
        assert!(
            fb >= 0.9 && fb > fa,
            "{preset}: utilisation {fb:.3} (one per sample {fa:.3})"
        );
    }
}

#[test]
fn gpu_a_batch_beyond_one_binding_runs_in_chunks_and_changes_no_result() {
    // A chunk's rainflow counters (their residual stacks, 4.2 kB a sample in f32) are its
    // largest per-sample buffer: on lavapipe's 128 MiB bindings 31,895 samples. Before the
    // chunk length counted them, a batch above that panicked in wgpu's validation (`torsim
    // study --chunk 33334` on the main job). A batch of one chunk's length and a few more
    // (short start-ups: 20 ms, every status ok at t_end) must run, in chunks of equal length,
    // and give each sample the outcome it has alone (bit for bit: a sample's arithmetic does
    // not depend on its chunk).
    use torsim_engine::gpu::layout::GpuRainflow;
    let Some(g) = gpu() else { return };
    let mut sc = Scenario::preset("paper-fig15").unwrap();
    sc.simulation.t_end_s = 0.02;
    let train = sc.resolve().unwrap();
    let nominal = SolverParams::<f64>::from_train(&train);
    let len = g.0.chunk_len::<f32>(nominal.n_fatigue);
    let counters = len as u64 * std::mem::size_of::<GpuRainflow<f32>>() as u64;
    assert!(
        counters <= g.0.max_binding(),
        "a chunk's counters, {counters} bytes, exceed the binding limit {}",
        g.0.max_binding()
    );
    let n = len + 37;
    eprintln!(
        "chunk length {len} (counters {counters} bytes of {}), batch {n}",
        g.0.max_binding()
    );
    let trains = jittered_trains(&sc, n, 0.1, 5).unwrap();
    let params: Vec<SolverParams<f64>> = trains.iter().map(SolverParams::from_train).collect();
    let all = g.run(&params).unwrap();
    assert_eq!(all.len(), n);
    let picks: Vec<usize> = (0..4).chain(len - 2..len + 2).chain(n - 3..n).collect();
    let alone = g
        .run(&picks.iter().map(|&k| params[k]).collect::<Vec<_>>())
        .unwrap();
    for (o, &k) in alone.iter().zip(&picks) {
        let bits = |o: &torsim_engine::engine::Outcome| serde_json::to_string(o).unwrap();
        assert_eq!(bits(&all[k]), bits(o), "sample {k} of {n}");
        assert_eq!(o.status, Status::Ok, "sample {k}");
    }
}

#[test]
fn cpu_f32_agrees_with_cpu_f64_on_jittered_presets() {
    // The same Rust code in f32 meets the same contract: precision alone is not the limit.
    for preset in ["paper-fig15", "paper-fig17"] {
        let params = batch(preset);
        let params = &params[..400];
        let reference = CpuF64.run(params).unwrap();
        let other = CpuF32.run(params).unwrap();
        check("cpu-f32", preset, params, &reference, &other);
    }
}

#[test]
fn cpu_f32_keeps_the_f64_run_up_of_a_synchronous_start() {
    // sync-dol-start's rotor runs up for 2.4 s and creeps into synchronism: its fluxes (the
    // field's time constant 5 s, 2e-5 of it a substep) and its load angle carry the whole
    // run-up. The f32 path keeps the f64 one's: every peak within 2e-4 relative, t_cross_s
    // within 1e-4 s and the pull-in time within 5 ms on every sample but one whose verdict a
    // step end decides (crosscheck's probes). Measured on 256 samples (seed 1): 3.2e-5,
    // 4.8e-6 s, 0.4 ms, one knife-edge sample. Before the fluxes advanced by their increments
    // and the phases split (engine/src/solver/windings.rs, "The fluxes' increments"): 1.2e-3,
    // 23 ms and a pull-in verdict changed.
    let trains = jittered_trains(&Scenario::preset("sync-dol-start").unwrap(), 24, 0.1, 1).unwrap();
    let params: Vec<SolverParams<f64>> = trains.iter().map(SolverParams::from_train).collect();
    let reference = CpuF64.run(&params).unwrap();
    let other = CpuF32.run(&params).unwrap();
    let tol = |c: &torsim_engine::metrics::catalog::Column| {
        use torsim_engine::crosscheck::Kind;
        use torsim_engine::metrics::catalog::Check;
        match c.check() {
            Check::Seconds(_) if c.name == "t_cross_s" => (Kind::AbsoluteSeconds, Some(1e-4)),
            Check::Seconds(t) => (Kind::AbsoluteSeconds, t),
            Check::Relative(Some(_)) => (Kind::Relative, Some(2e-4)),
            Check::Relative(t) => (Kind::Relative, t),
            Check::PerUnit(t) => (Kind::AbsolutePerUnit, t),
            Check::Not => (Kind::Relative, None),
        }
    };
    let ill = torsim_engine::crosscheck::probe_all_with(
        None,
        &params,
        &reference,
        &other,
        &tol,
        &torsim_engine::crosscheck::PROBES,
    );
    let excluded: usize = ill.iter().map(|(_, v)| v.len()).sum();
    assert!(excluded <= 1, "ill-conditioned: {ill:?}");
    let r = torsim_engine::crosscheck::compare_with(None, &reference, &other, &ill, &tol);
    print_report("cpu-f32", "sync-dol-start", &r);
    assert!(r.pass, "cpu f32 against cpu f64 on sync-dol-start");
}

/// The f64 kernel where the adapter offers `SHADER_F64`; under `TORSIM_REQUIRE_GPU=1`
/// neither a missing adapter nor one that refuses f64 skips.
fn gpu_f64() -> Option<Gpu> {
    match torsim_engine::gpu::GpuContext::with_precision(torsim_engine::gpu::Precision::F64) {
        Ok(Some(c)) => Some(Gpu(c)),
        Ok(None) if gpu_required() => {
            panic!("TORSIM_REQUIRE_GPU=1 but no GPU adapter was found")
        }
        Err(e) if gpu_required() => {
            panic!("TORSIM_REQUIRE_GPU=1 but the f64 kernel failed: {e}")
        }
        Ok(None) => {
            say("skipping GPU f64 test: no adapter");
            None
        }
        Err(e) => {
            say(&format!("skipping GPU f64 test: {e}"));
            None
        }
    }
}

#[test]
fn gpu_f64_agrees_with_cpu_f64_to_1e6() {
    // Where the adapter offers SHADER_F64, the f64 variant of the same kernel agrees with the
    // CPU reference to 1e-6 relative (1e-6 s on the times): same algorithm, same precision.
    // Under TORSIM_REQUIRE_GPU=1 neither a missing adapter nor one that refuses f64 skips.
    let Some(g) = gpu_f64() else { return };
    for preset in ["paper-fig15", "paper-fig17"] {
        let params = batch(preset);
        let params = &params[..200];
        let reference = CpuF64.run(params).unwrap();
        let other = g.run(params).unwrap();
        let mut r =
            torsim_engine::crosscheck::with_tolerance(compare(&reference, &other, &[]), 1e-6);
        // The pull-in time to 2e-6 s: on the explicit step's 2 ms steps the crossing's
        // interpolant turns the two paths' rounding into up to 1.03e-6 s (paper-fig17,
        // measured; every other time within 2e-8 s).
        for m in &mut r.metrics {
            if m.metric == "t_pullin_s" {
                m.tolerance = Some(2e-6);
                m.pass = m.max_well_conditioned <= 2e-6;
            }
        }
        r.pass = r.metrics.iter().all(|m| m.pass)
            && r.reached_pullin_mismatches == 0
            && r.status_mismatches == 0;
        print_report("gpu-f64", preset, &r);
        assert!(r.pass, "gpu-f64 {preset}");
    }
    // The general 8-node tree: every element, ring and fatigue slot to 1e-6 as well.
    let scenario = Scenario::from_toml_str(GENERAL_8NODE, "gpu_8node.toml").unwrap();
    let trains = jittered_trains(&scenario, 100, 0.1, 11).unwrap();
    let names: Vec<String> = trains[0].elements.iter().map(|e| e.name.clone()).collect();
    let params: Vec<SolverParams<f64>> = trains.iter().map(SolverParams::from_train).collect();
    let reference = CpuF64.run(&params).unwrap();
    let other = g.run(&params).unwrap();
    let r = torsim_engine::crosscheck::with_tolerance(compare(&reference, &other, &[]), 1e-6);
    assert!(r.pass, "gpu-f64 general-8node");
    let mut worst = 0.0f64;
    for (a, b) in reference.iter().zip(&other) {
        for (x, y) in tree_values(a, &names).iter().zip(&tree_values(b, &names)) {
            let d = rel_diff(y.1, x.1, x.2);
            assert!(
                d <= 1e-6,
                "gpu-f64 general-8node {}: {} vs {}",
                x.0,
                y.1,
                x.1
            );
            worst = worst.max(d);
        }
    }
    eprintln!("gpu-f64 general-8node: every element, ring and fatigue slot within {worst:.3e}");
}

/// Samples per ramp preset (a ramp is 97,000 to 120,000 steps: 16 keep the test to about a
/// minute on lavapipe, f32 and f64 together).
const RAMP_SAMPLES: usize = 16;

fn ramp_batch(preset: &str, integrator: Option<(&str, f64)>) -> Vec<SolverParams<f64>> {
    let mut sc = Scenario::preset(preset).unwrap();
    if let Some((name, dt)) = integrator {
        sc.simulation.integrator = name.into();
        sc.simulation.dt_s = dt;
    }
    let trains = jittered_trains(&sc, RAMP_SAMPLES, 0.1, 7).unwrap();
    trains.iter().map(SolverParams::from_train).collect()
}

#[test]
fn gpu_agrees_with_cpu_f64_on_the_ramp_presets() {
    let Some(g) = gpu() else { return };
    let g64 = gpu_f64();
    let cases = [
        ("lci-compressor-ramp", None),
        ("pwm-compressor-ramp", None),
        ("lci-compressor-ramp", Some(("newmark", 1.25e-4))),
    ];
    for (preset, integrator) in cases {
        let label = match integrator {
            Some((name, _)) => format!("{preset} ({name})"),
            None => preset.to_string(),
        };
        let params = ramp_batch(preset, integrator);
        assert!(params.iter().all(|p| p.has_drive), "{label}: a ramp");
        let reference = CpuF64.run(&params).unwrap();
        assert!(
            reference.iter().all(|o| o.status == Status::Ok),
            "{label}: every reference ramp runs to its end"
        );
        let other = g.run(&params).unwrap();
        // The catalog's tolerances: the same contract as every preset's (SAMPLES / 200 of the
        // ill-conditioned allowance is 5; a ramp has no pull-in or crossing time to be so).
        let ill = probe_all(&params, &reference, &other, 5e-3);
        let r = compare(&reference, &other, &ill);
        print_report("gpu", &label, &r);
        assert!(
            r.ill_conditioned.is_empty(),
            "{label}: {:?}",
            r.ill_conditioned
        );
        assert!(r.pass, "gpu {label}: cross-check failed");
        if let Some(g64) = &g64 {
            let other = g64.run(&params).unwrap();
            let r =
                torsim_engine::crosscheck::with_tolerance(compare(&reference, &other, &[]), 1e-6);
            print_report("gpu-f64", &label, &r);
            assert!(r.pass, "gpu-f64 {label}");
        }
    }
}

/// The winding-model presets (SPEC.md 9): a synchronous and an induction motor's start, a
/// star-delta start, a bolted three-phase fault, a line-to-line fault through an arc, a bus
/// transfer.
const WINDING_PRESETS: [&str; 6] = [
    "induction-dol-pump",
    "induction-bus-transfer",
    "induction-star-delta",
    "sync-dol-start",
    "sync-fault-abc",
    "sync-fault-bc",
];

/// Per preset, samples of the winding-model parity tests (each start-up is 30,000 to 130,000
/// steps of 50 or 100 us).
const WINDING_SAMPLES: usize = 48;

fn winding_batch(preset: &str, n: usize) -> Vec<SolverParams<f64>> {
    let trains = jittered_trains(&Scenario::preset(preset).unwrap(), n, 0.1, 7).unwrap();
    trains.iter().map(SolverParams::from_train).collect()
}

#[test]
fn gpu_f32_agrees_with_cpu_on_winding_presets() {
    // The WGSL winding step (shaders/windings.wgsl) against the CPU on jittered samples of
    // every winding preset, with the catalog's tolerances on every metric (the section 5 keys,
    // every element's, the electrical ones and every event's peak element torques):
    // - against the CPU in f32 (the same algorithm in the same precision), every sample;
    // - against the CPU f64 reference, every sample except, quantity by quantity, those where
    //   the CPU's own f32 run is outside the tolerance too (their difference would be the
    //   precision's, not the kernel's), at most one in 24 per quantity, and with the probes
    //   for the reference's own conditioning as everywhere (`J1`, and a pull-in held within a
    //   step of 5 cycles: `crosscheck` module docs). Measured with seed 7 since the fluxes
    //   advance by their increments and the phases split (engine/src/solver/windings.rs):
    //   no sample of any preset is precision-limited; before, a third of sync-dol-start's
    //   pull-in times were, its coupling peak 1.2e-3 off and t_cross_s 23 ms.
    let Some(g) = gpu() else { return };
    for preset in WINDING_PRESETS {
        let params = winding_batch(preset, WINDING_SAMPLES);
        let reference = CpuF64.run(&params).unwrap();
        let cpu32 = CpuF32.run(&params).unwrap();
        let other = g.run(&params).unwrap();
        let same = compare(&cpu32, &other, &[]);
        print_report("gpu-vs-cpu-f32", preset, &same);
        assert!(same.pass, "gpu f32 against cpu f32 on {preset}");
        let mut limited: Vec<(String, Vec<usize>)> = vec![];
        for k in 0..params.len() {
            let one = compare(&reference[k..k + 1], &cpu32[k..k + 1], &[]);
            for m in one.metrics.iter().filter(|m| !m.pass) {
                match limited.iter_mut().find(|(n, _)| *n == m.metric) {
                    Some((_, v)) => v.push(k),
                    None => limited.push((m.metric.clone(), vec![k])),
                }
            }
        }
        let mut ill = probe_all(&params, &reference, &other, 5e-3);
        // The pull-in time's differences, reported as their distribution.
        let salient = reference
            .iter()
            .any(|o| o.metrics.t_pullin_s.is_some_and(|t| t > 0.0));
        if salient {
            let mut d: Vec<f64> = reference
                .iter()
                .zip(&other)
                .filter_map(|(r, o)| Some(o.metrics.t_pullin_s? - r.metrics.t_pullin_s?))
                .collect();
            d.sort_by(f64::total_cmp);
            let q = |x: f64| d[((d.len() - 1) as f64 * x).round() as usize] * 1e3;
            eprintln!(
                "gpu {preset}: t_pullin_s f32 - f64 [ms]: min {:+.2} p5 {:+.2} p50 {:+.2} p95 {:+.2} max {:+.2} ({} samples)",
                q(0.0),
                q(0.05),
                q(0.5),
                q(0.95),
                q(1.0),
                d.len()
            );
        }
        // At most one sample in 24 per quantity is precision-limited.
        for (metric, samples) in &limited {
            eprintln!("gpu {preset}: {metric} precision-limited (cpu-f32 off too): {samples:?}");
            assert!(
                samples.len() * 24 <= params.len(),
                "{preset}: {metric} precision-limited on {} of {} samples",
                samples.len(),
                params.len()
            );
            match ill.iter_mut().find(|(n, _)| n == metric) {
                Some((_, v)) => v.extend(samples),
                None => ill.push((metric.clone(), samples.clone())),
            }
        }
        let r = compare(&reference, &other, &ill);
        print_report("gpu", preset, &r);
        assert!(
            r.metrics.iter().all(|m| m.pass) && r.status_mismatches == 0,
            "gpu f32 against cpu f64 on {preset}"
        );
        // Whether pull-in is reached at all may differ only where the CPU's f32 run differs
        // from the reference too, and the same way.
        let reached = |o: &torsim_engine::engine::Outcome| o.metrics.reached_pullin;
        for k in 0..params.len() {
            if reached(&reference[k]) != reached(&other[k]) {
                eprintln!("gpu {preset}: sample {k} reached_pullin precision-limited");
                assert_eq!(
                    reached(&cpu32[k]),
                    reached(&other[k]),
                    "{preset} sample {k}"
                );
            }
        }
    }
}

/// Jittered samples of a winding preset with adaptive steps from 50 us to 4 ms at the local
/// tolerance 1e-6 (the fluxes' error estimate and the steps' landing on the switchings).
fn adaptive_winding_batch(preset: &str, n: usize) -> Vec<SolverParams<f64>> {
    let mut sc = Scenario::preset(preset).unwrap();
    sc.simulation.step_control = "adaptive".into();
    sc.simulation.dt_max_s = 4e-3;
    sc.simulation.dt_min_s = 5e-5;
    sc.simulation.dt_s = 5e-5;
    sc.simulation.step_tolerance = 1e-6;
    let trains = jittered_trains(&sc, n, 0.1, 7).unwrap();
    trains.iter().map(SolverParams::from_train).collect()
}

#[test]
fn gpu_f64_agrees_with_cpu_f64_on_adaptive_winding_steps() {
    // The kernel's adaptive step with a winding model (the flux constants at each level, the
    // fluxes' estimate, the landing on the switchings, the restart from the smallest step
    // after one) is the CPU's: 1e-6 relative on every metric. The step sequence itself may
    // part where rounding turns an accept-or-reject decision at the tolerance's edge
    // (measured: up to 3.3e-4 of the steps), which moves an ill-conditioned pull-in time
    // (measured on sync-fault-bc when it ran up from rest: up to 0.84 ms): the step count is
    // reported, `t_pullin_s` held to the cross-check's 5 ms. sync-fault-bc now starts running
    // on its supply: the running start's state and the first switching's landing under
    // adaptive steps.
    let Some(g) = gpu_f64() else { return };
    for preset in ["induction-bus-transfer", "sync-fault-bc"] {
        let params = adaptive_winding_batch(preset, 8);
        let reference = CpuF64.run(&params).unwrap();
        let other = g.run(&params).unwrap();
        let r = torsim_engine::crosscheck::with_tolerance(compare(&reference, &other, &[]), 1e-6);
        print_report("gpu-f64-adaptive", preset, &r);
        for m in &r.metrics {
            let ok = match m.metric.as_str() {
                "steps" => true,
                "t_pullin_s" => m.max <= 5e-3,
                _ => m.pass,
            };
            assert!(ok, "gpu-f64 adaptive {preset}: {} {:.3e}", m.metric, m.max);
        }
        assert_eq!(r.status_mismatches, 0, "{preset}: statuses");
    }
}

#[test]
fn gpu_f64_agrees_with_cpu_f64_on_winding_presets() {
    // The f64 kernel runs the winding step to the CPU reference's rounding: 1e-6 relative (and
    // 1e-6 s) on every metric of every winding preset, pull-in times and event peaks included.
    let Some(g) = gpu_f64() else { return };
    for preset in WINDING_PRESETS {
        let params = winding_batch(preset, 8);
        let reference = CpuF64.run(&params).unwrap();
        let other = g.run(&params).unwrap();
        let r = torsim_engine::crosscheck::with_tolerance(compare(&reference, &other, &[]), 1e-6);
        print_report("gpu-f64", preset, &r);
        assert!(r.pass, "gpu-f64 {preset}");
        assert!(
            r.metrics.iter().any(|m| m.metric.starts_with("event_")) || !preset.contains("fault"),
            "{preset}: the event columns are compared"
        );
    }
}

/// A switching ends its lane's dispatch (the kernel takes it after the dispatch's loop), so a
/// lone sample with fixed steps and two switchings can need two dispatches more than its steps
/// alone: `induction-bus-transfer` at fixed 50 us steps on one lane, its breaker opening after
/// step 56,321 (= 55 x 1,024 + 1) and closing 1,025 steps later, runs 56 + 2 + 23 dispatches
/// of at most 1,024 steps where its 80,000 steps alone take 79. It runs to its end, `t_end /
/// dt` = 80,000 steps (4 s / 50 us), and agrees with the CPU's f32 path on its peak coupling
/// torque to the cross-check's 1e-3. (The host's bound on dispatches, 79 + 1 without the
/// switchings, failed it.)
#[test]
fn a_lone_sample_with_switchings_runs_to_its_end_on_the_gpu() {
    let Some(g) = gpu() else { return };
    let mut s = Scenario::preset("induction-bus-transfer").unwrap();
    s.simulation.step_control = "fixed".into();
    s.events[0].t_s = 56_321.0 * 50e-6;
    s.events[0].duration_s = Some(1_025.0 * 50e-6);
    let t = s.resolve().unwrap();
    let params = vec![SolverParams::from_train(&t)];
    let out = g.run(&params).unwrap();
    assert_eq!(out[0].status, torsim_engine::solver::Status::Ok);
    assert_eq!(out[0].steps, 80_000);
    let cpu = CpuF32.run(&params).unwrap();
    let (a, b) = (
        out[0].metrics.max_coupling_torque_pct,
        cpu[0].metrics.max_coupling_torque_pct,
    );
    assert!((a - b).abs() <= 1e-3 * b, "{a} against {b}");
}
