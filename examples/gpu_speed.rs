//! GPU steps/s on a jittered paper-fig15 / paper-fig17 batch, best of three (shader tuning).
use torsim::{
    backend::{Backend, Gpu},
    bench::jittered_trains,
    gpu::GpuContext,
    model::SolverParams,
    scenario::Scenario,
};

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(4096);
    let g = Gpu(GpuContext::new().unwrap().expect("adapter"));
    for name in ["paper-fig15", "paper-fig17"] {
        let trains = jittered_trains(&Scenario::preset(name).unwrap(), n, 0.1, 1).unwrap();
        let params: Vec<SolverParams<f64>> = trains.iter().map(SolverParams::from_train).collect();
        let mut best = 0.0f64;
        for _ in 0..3 {
            let t0 = std::time::Instant::now();
            let out = g.run(&params).unwrap();
            let steps: u64 = out.iter().map(|o| o.steps).sum();
            best = best.max(steps as f64 / t0.elapsed().as_secs_f64());
        }
        println!("{name}: {best:.3e} steps/s");
    }
}
