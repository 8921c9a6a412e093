//! Backend parity (the GPU issue's agreement contract): the same jittered samples on every
//! backend against the CPU f64 reference.
//!
//! On 1,000 samples jittered by +-10 % around paper-fig09, paper-fig15 and paper-fig17:
//! 0.5 % relative on the peak deflection, coupling and elastic torques and ring deflections,
//! 0.005 s on `t_pullin_s` and `t_cross_s`, `reached_pullin` equal, every status `ok`
//! (`torsim::crosscheck`). A sample whose pull-in or crossing time moves past the tolerance
//! when `J1` changes by at most 1e-5 relative in the f64 reference itself is reported and left
//! out of that time's tolerance only (at most 5 per 1,000). The GPU run is also repeated and must be bit-identical.
//!
//! Without an adapter the GPU tests print a skip line, unless `TORSIM_REQUIRE_GPU=1` (set by
//! `.ci/run`), where they fail.

use torsim::backend::{gpu_required, Backend, CpuF32, CpuF64, Gpu};
use torsim::bench::jittered_trains;
use torsim::crosscheck::{compare, probe_all, Report};
use torsim::gpu::GpuContext;
use torsim::model::SolverParams;
use torsim::scenario::Scenario;

const PRESETS: [&str; 3] = ["paper-fig09", "paper-fig15", "paper-fig17"];
const SAMPLES: usize = 1000;

fn batch(preset: &str) -> Vec<SolverParams<f64>> {
    let trains = jittered_trains(&Scenario::preset(preset).unwrap(), SAMPLES, 0.1, 7).unwrap();
    trains.iter().map(SolverParams::from_train).collect()
}

pub fn gpu() -> Option<Gpu> {
    match GpuContext::new().expect("GPU initialisation") {
        Some(ctx) => {
            // Written to the stderr handle itself (not eprintln!) so the CI log shows the
            // adapter even though libtest captures the output of passing tests.
            use std::io::Write;
            let _ = writeln!(std::io::stderr(), "GPU tests running on {}", ctx.describe());
            Some(Gpu(ctx))
        }
        None if gpu_required() => panic!("TORSIM_REQUIRE_GPU=1 but no GPU adapter was found"),
        None => {
            eprintln!("skipping GPU test: no adapter (install mesa-vulkan-drivers for lavapipe)");
            None
        }
    }
}

fn check(
    name: &str,
    preset: &str,
    params: &[SolverParams<f64>],
    reference: &[torsim::engine::Outcome],
    other: &[torsim::engine::Outcome],
) -> Report {
    let ill = probe_all(params, reference, other, 5e-3);
    let r = compare(reference, other, &ill);
    for m in &r.metrics {
        eprintln!(
            "{name} {preset} {:<40} max {:.3e} p99.9 {:.3e} worst {} {}",
            m.metric,
            m.max,
            m.p999,
            m.worst_sample,
            if m.pass { "" } else { "FAIL" }
        );
    }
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

#[test]
fn gpu_results_identical_run_to_run() {
    let Some(g) = gpu() else { return };
    let params = batch("paper-fig17");
    let params = &params[..256];
    let a = g.run(params).unwrap();
    let b = g.run(params).unwrap();
    for (x, y) in a.iter().zip(&b) {
        let bits = |o: &torsim::engine::Outcome| serde_json::to_string(o).unwrap();
        assert_eq!(bits(x), bits(y));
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
fn gpu_f64_agrees_with_cpu_f64_to_1e6() {
    // Where the adapter offers SHADER_F64, the f64 variant of the same kernel agrees with the
    // CPU reference to 1e-6 relative (1e-6 s on the times): same algorithm, same precision.
    let Some(ctx) = (match torsim::gpu::GpuContext::with_precision(torsim::gpu::Precision::F64) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("skipping GPU f64 test: {e}");
            return;
        }
    }) else {
        if gpu_required() {
            panic!("TORSIM_REQUIRE_GPU=1 but no GPU adapter was found");
        }
        eprintln!("skipping GPU f64 test: no adapter");
        return;
    };
    let g = Gpu(ctx);
    for preset in ["paper-fig15", "paper-fig17"] {
        let params = batch(preset);
        let params = &params[..200];
        let reference = CpuF64.run(params).unwrap();
        let other = g.run(params).unwrap();
        let r = torsim::crosscheck::with_tolerance(compare(&reference, &other, &[]), 1e-6);
        for m in &r.metrics {
            eprintln!(
                "gpu-f64 {preset} {:<40} max {:.3e} {}",
                m.metric,
                m.max,
                if m.pass { "" } else { "FAIL" }
            );
        }
        assert!(r.pass, "gpu-f64 {preset}");
    }
}
