//! t_pullin differences of a jittered batch against the fine fixed-step reference, with the
//! motor's acceleration at the crossing (a development probe):
//! `cargo run --release --example pullin_err -- paper-fig15 1000`.
use rayon::prelude::*;
use torsim::{
    accuracy, bench::jittered_trains, engine::simulate, model::SolverParams, scenario::Scenario,
};

fn main() {
    let mut a = std::env::args().skip(1);
    let name = a.next().unwrap_or_else(|| "paper-fig15".into());
    let n: usize = a.next().and_then(|s| s.parse().ok()).unwrap_or(1000);
    let sc = Scenario::preset(&name)
        .or_else(|_| Scenario::from_toml_str(&std::fs::read_to_string(&name).unwrap(), &name))
        .unwrap();
    let trains = jittered_trains(&sc, n, 0.1, 1).unwrap();
    let mut rows: Vec<(f64, usize, f64)> = trains
        .par_iter()
        .enumerate()
        .map(|(i, t)| {
            let p = SolverParams::<f64>::from_train(t);
            let o = simulate(&p);
            let r = simulate(&accuracy::reference(&p));
            let d = match (o.metrics.t_pullin_s, r.metrics.t_pullin_s) {
                (Some(x), Some(y)) => x - y,
                (None, None) => 0.0,
                _ => f64::INFINITY,
            };
            (d, i, r.metrics.t_pullin_s.unwrap_or(f64::NAN))
        })
        .collect();
    rows.sort_by(|a, b| b.0.abs().total_cmp(&a.0.abs()));
    for r in rows.iter().take(12) {
        println!(
            "sample {:4}: dt_pullin {:+.3e} s (ref {:.4} s)",
            r.1, r.0, r.2
        );
    }
    let mut abs: Vec<f64> = rows.iter().map(|r| r.0.abs()).collect();
    abs.sort_by(f64::total_cmp);
    println!(
        "median {:.2e} p90 {:.2e} p99 {:.2e}; beyond 3 ms: {} of {n} (a pull-in on one side only counts)",
        abs[n / 2],
        abs[n * 9 / 10],
        abs[n * 99 / 100],
        abs.iter().filter(|&&d| d > 3e-3).count()
    );
}
