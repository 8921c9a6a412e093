//! Steps/s of the scalar and the lane-batched integrator on one thread, with and without the
//! metrics observer (a development probe for `solver::batch`):
//! `cargo run --release --example lanes_profile -- paper-fig15 64 [fixed|adaptive] [half]`,
//! `half` one of `scalar-metrics`, `scalar-bare`, `lanes-metrics`, `lanes-bare` to run only
//! that one (for profiles). The first argument may be a scenario file (`*.toml`).
use torsim::{
    bench::jittered_trains,
    engine::simulate,
    metrics::MetricsObserver,
    model::SolverParams,
    scenario::Scenario,
    solver::{batch, integrate, Nothing},
};

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "paper-fig15".into());
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(64);
    let ctl = args.next();
    let only = args.next();
    let mut sc = if name.ends_with(".toml") {
        let text = std::fs::read_to_string(&name).expect("scenario file");
        Scenario::from_toml_str(&text, &name).expect("scenario")
    } else {
        Scenario::preset(&name).expect("preset")
    };
    if let Some(c) = &ctl {
        sc.simulation.step_control = c.clone();
    }
    let params: Vec<SolverParams<f64>> = jittered_trains(&sc, n, 0.1, 1)
        .expect("valid")
        .iter()
        .map(SolverParams::from_train)
        .collect();
    let members: Vec<usize> = (0..n).collect();
    let time = |label: &str, f: &dyn Fn() -> u64| {
        if only.as_deref().is_some_and(|o| o != label) {
            return;
        }
        let t0 = std::time::Instant::now();
        let steps = f();
        let wall = t0.elapsed().as_secs_f64();
        println!(
            "{name} {label:<15} {:.3e} steps/s, {:.1} start-ups/s (one thread, {steps} steps)",
            steps as f64 / wall,
            n as f64 / wall
        );
    };
    time("scalar-metrics", &|| {
        params.iter().map(|p| simulate(p).steps).sum()
    });
    time("scalar-bare", &|| {
        params
            .iter()
            .map(|p| integrate(p, &mut Nothing).steps)
            .sum()
    });
    time("lanes-metrics", &|| {
        let mut steps = 0;
        batch::integrate_group(
            &params,
            &members,
            |i| MetricsObserver::new(&params[i]),
            |_, _, info| steps += info.steps,
        );
        steps
    });
    time("lanes-bare", &|| {
        let mut steps = 0;
        batch::integrate_group(
            &params,
            &members,
            |_| Nothing,
            |_, _, info| steps += info.steps,
        );
        steps
    });
}
