//! Runs one preset on the GPU and on the CPU f64 path and prints both metric sets.
use torsim::{engine::simulate, gpu::GpuContext, model::SolverParams, scenario::Scenario};

fn main() {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "paper-fig15".into());
    let train = Scenario::preset(&name)
        .expect("preset")
        .resolve()
        .expect("valid");
    let p = SolverParams::<f64>::from_train(&train);
    let Some(ctx) = GpuContext::new().expect("gpu") else {
        println!("no adapter");
        return;
    };
    println!("adapter: {}", ctx.describe());
    let t0 = std::time::Instant::now();
    let g = ctx.run(&[p], 2048, &mut |_| {}).expect("run");
    println!(
        "gpu {:.3} s: {:?} {} {:?}",
        t0.elapsed().as_secs_f64(),
        g[0].status,
        g[0].steps,
        g[0].metrics
    );
    let c = simulate(&p);
    println!("cpu: {:?} {} {:?}", c.status, c.steps, c.metrics);
}
