//! Runs one preset many times on one thread, with and without the metrics observer (for
//! profiling the integrator): `cargo run --release --example profile_one -- paper-fig15 200`;
//! a third argument `metrics` or `integrator` runs only that half (for instruction counts).
//! The first argument may be a scenario file (`*.toml`).
use torsim::{
    engine::simulate,
    model::SolverParams,
    scenario::Scenario,
    solver::{integrate, Nothing},
};

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "paper-fig15".into());
    let reps: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(200);
    let only = args.next();
    let run = |half: &str| only.as_deref().is_none_or(|o| o == half);
    let scenario = if name.ends_with(".toml") {
        let text = std::fs::read_to_string(&name).expect("scenario file");
        Scenario::from_toml_str(&text, &name).expect("scenario")
    } else {
        Scenario::preset(&name).expect("preset")
    };
    let train = scenario.resolve().expect("valid");
    let p = SolverParams::<f64>::from_train(&train);
    if run("metrics") {
        let t0 = std::time::Instant::now();
        let mut steps = 0;
        for _ in 0..reps {
            steps += simulate(&p).steps;
        }
        let wall = t0.elapsed().as_secs_f64();
        println!(
            "{name}: {:.3e} steps/s on one thread with metrics",
            steps as f64 / wall
        );
    }
    if !run("integrator") {
        return;
    }
    let t0 = std::time::Instant::now();
    let mut steps = 0;
    for _ in 0..reps {
        steps += integrate(&p, &mut Nothing).steps;
    }
    let wall = t0.elapsed().as_secs_f64();
    println!(
        "{name}: {:.3e} steps/s on one thread, integrator only",
        steps as f64 / wall
    );
}
