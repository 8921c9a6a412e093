//! The largest f32-vs-f64 pull-in time differences of a jittered batch, with the f64
//! reference's own sensitivity to 1e-6 and 1e-5 relative changes of J1 (diagnoses the
//! cross-check of t_pullin_s).
use rayon::prelude::*;
use torsim::{
    bench::jittered_trains, engine::simulate, gpu::cast_params, model::SolverParams,
    scenario::Scenario,
};

fn main() {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "paper-fig17".into());
    let n: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000);
    let trains = jittered_trains(&Scenario::preset(&name).unwrap(), n, 0.1, 1).unwrap();
    let mut res: Vec<(usize, f64, f64, f64)> = trains
        .par_iter()
        .enumerate()
        .filter_map(|(i, t)| {
            let p = SolverParams::<f64>::from_train(t);
            let a = simulate(&p).metrics.t_pullin_s?;
            let b = simulate(&cast_params(&p)).metrics.t_pullin_s?;
            if (a - b).abs() < 1e-3 {
                return None;
            }
            let sens = |e: f64| {
                [e, -e]
                    .iter()
                    .map(|e| {
                        let mut q = p;
                        q.inertia[0] *= 1.0 + e;
                        simulate(&q)
                            .metrics
                            .t_pullin_s
                            .map_or(f64::INFINITY, |c| (c - a).abs())
                    })
                    .fold(0.0f64, f64::max)
            };
            Some((i, b - a, sens(1e-6), sens(1e-5)))
        })
        .collect();
    res.sort_by(|x, y| y.1.abs().total_cmp(&x.1.abs()));
    println!("{name}: {} of {n} samples differ by >= 1 ms", res.len());
    for r in res.iter().take(20) {
        println!(
            "  sample {:>5} f32-f64 {:+.4} s; f64 moves {:.2e} s under 1e-6, {:.2e} s under 1e-5",
            r.0, r.1, r.2, r.3
        );
    }
}
