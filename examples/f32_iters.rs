//! Average Newton iterations per solve (a composed step's substeps each a solve) in f64 and in
//! the f32 path, per preset: `cargo run --release --example f32_iters -- [PRESET ...]`.
use torsim::{
    gpu::cast_params,
    model::SolverParams,
    scenario::Scenario,
    solver::{integrate, Nothing},
};

fn main() {
    let mut names: Vec<String> = std::env::args().skip(1).collect();
    if names.is_empty() {
        names = vec!["paper-fig15".into(), "paper-fig17".into()];
    }
    for name in &names {
        let t = Scenario::preset(name).unwrap().resolve().unwrap();
        let p64 = SolverParams::<f64>::from_train(&t);
        let solves = |steps: u64| steps as f64 * p64.stages as f64;
        let i64 = integrate(&p64, &mut Nothing);
        let p32 = cast_params(&p64);
        let i32 = integrate(&p32, &mut Nothing);
        println!(
            "{name}: f64 {:.3} iterations/solve (max {}), f32 {:.3} (max {})",
            i64.newton_iters_total as f64 / solves(i64.steps),
            i64.newton_iters_max,
            i32.newton_iters_total as f64 / solves(i32.steps),
            i32.newton_iters_max
        );
    }
}
