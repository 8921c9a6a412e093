//! t_pullin differences of a jittered batch against the fine fixed-step reference, with a
//! second reference at half its step and the reference's pull-in margin
//! (`Outcome::pullin_margin_s`), to tell the solve's error from the reference's and from a
//! knife edge (a development probe): `cargo run --release --example pullin_err -- paper-fig15 1000`.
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
    let diff = |x: Option<f64>, y: Option<f64>| match (x, y) {
        (Some(x), Some(y)) => x - y,
        (None, None) => 0.0,
        _ => f64::INFINITY,
    };
    // (difference, sample, solve's pull-in, reference's, reference's margin)
    type Row = (f64, usize, Option<f64>, Option<f64>, Option<f64>);
    let rows: Vec<Row> = trains
        .par_iter()
        .enumerate()
        .map(|(i, t)| {
            let p = SolverParams::<f64>::from_train(t);
            let o = simulate(&p);
            let r = simulate(&accuracy::reference(&p));
            let d = diff(o.metrics.t_pullin_s, r.metrics.t_pullin_s);
            (
                d,
                i,
                o.metrics.t_pullin_s,
                r.metrics.t_pullin_s,
                r.pullin_margin_s,
            )
        })
        .collect();
    let mut bad: Vec<_> = rows.iter().filter(|r| r.0.abs() > 3e-3).collect();
    bad.sort_by(|a, b| b.0.abs().total_cmp(&a.0.abs()));
    let bad: Vec<_> = bad
        .into_par_iter()
        .map(|r| {
            let p = SolverParams::<f64>::from_train(&trains[r.1]);
            let mut q = accuracy::reference(&p);
            q.dt /= 2.0;
            q.dt_min = q.dt;
            let h = simulate(&q);
            (r, h.metrics.t_pullin_s, h.pullin_margin_s)
        })
        .collect();
    for (r, half, half_margin) in &bad {
        println!(
            "sample {:4}: dt_pullin {:+.3e} s (solve {:?}, ref {:?} margin {:?}; ref at half its step {:?} margin {:?})",
            r.1, r.0, r.2, r.3, r.4, half, half_margin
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
