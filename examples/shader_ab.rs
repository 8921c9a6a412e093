//! Kernel variants against each other in one process (shader tuning): steps/s of each WGSL file
//! given on the command line (the full text: struct mirror + kernels, as
//! `torsim::gpu::shader_source` returns it; `-` is the built-in kernel) on the same jittered
//! batch, the variants interleaved round by round so that machine noise hits them alike.
//!
//! `cargo run --release --example shader_ab -- 4096 paper-fig15 - /tmp/variant.wgsl -@256`
//! (`FILE@N`: that kernel with N lanes per chunk).
use torsim::{
    backend::{Backend, Gpu},
    bench::jittered_trains,
    gpu::{shader_source, GpuContext, Precision},
    model::SolverParams,
    scenario::Scenario,
};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = args[0].parse().expect("sample count");
    let preset = &args[1];
    let files = &args[2..];
    let trains = jittered_trains(&Scenario::preset(preset).unwrap(), n, 0.1, 1).unwrap();
    let params: Vec<SolverParams<f64>> = trains.iter().map(SolverParams::from_train).collect();
    let gpus: Vec<Gpu> = files
        .iter()
        .map(|spec| {
            let (f, lanes) = match spec.split_once('@') {
                Some((f, n)) => (f, Some(n.parse::<usize>().expect("lane count"))),
                None => (spec.as_str(), None),
            };
            let src = if f == "-" {
                shader_source(Precision::F32)
            } else {
                std::fs::read_to_string(f).expect("shader file")
            };
            let ctx = GpuContext::with_source(Precision::F32, src)
                .unwrap()
                .expect("adapter");
            Gpu(match lanes {
                Some(n) => ctx.with_lanes(n),
                None => ctx,
            })
        })
        .collect();
    // Warm-up (pipeline build), and the first variant's outcomes as the reference.
    let reference = gpus[0].run(&params).unwrap();
    for g in &gpus[1..] {
        let out = g.run(&params).unwrap();
        let worst = out
            .iter()
            .zip(&reference)
            .map(|(a, b)| {
                let (x, y) = (
                    a.metrics.max_coupling_torque_pct,
                    b.metrics.max_coupling_torque_pct,
                );
                (x - y).abs() / y.abs().max(1e-12)
            })
            .fold(0.0, f64::max);
        // Whole outcomes (every metric, status and counter) that differ from the first
        // variant's in any bit: a restructured kernel that claims the same arithmetic has 0.
        let differ = out
            .iter()
            .zip(&reference)
            .filter(|(a, b)| serde_json::to_string(a).ok() != serde_json::to_string(b).ok())
            .count();
        println!(
            "{}: peak torque vs first variant max rel {worst:.2e}, outcomes differing {differ} of {}",
            g.0.describe(),
            out.len()
        );
    }
    let mut best = vec![0.0f64; gpus.len()];
    let rounds: usize = std::env::var("ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(3);
    for _ in 0..rounds {
        for (k, g) in gpus.iter().enumerate() {
            let t0 = std::time::Instant::now();
            let out = g.run(&params).unwrap();
            let steps: u64 = out.iter().map(|o| o.steps).sum();
            best[k] = best[k].max(steps as f64 / t0.elapsed().as_secs_f64());
        }
    }
    for (f, b) in files.iter().zip(&best) {
        println!("{f}: {b:.3e} steps/s");
    }
}
