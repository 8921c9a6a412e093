//! Sensitivity of the pull-in time of one jittered sample to precision and to tiny input
//! perturbations (diagnoses the f32 cross-check of t_pullin_s).
use torsim::{
    bench::jittered_trains, engine::simulate, gpu::cast_params, model::SolverParams,
    scenario::Scenario,
};

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "paper-fig17".into());
    let idx: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(0);
    let base = Scenario::preset(&name).unwrap();
    let trains = jittered_trains(&base, idx + 1, 0.1, 1).unwrap();
    let p = SolverParams::<f64>::from_train(&trains[idx]);
    let r = simulate(&p);
    let r32 = simulate(&cast_params(&p));
    println!(
        "f64 t_pullin {:?} t_cross {:?} steps {}",
        r.metrics.t_pullin_s, r.metrics.t_cross_s, r.steps
    );
    println!(
        "f32 t_pullin {:?} t_cross {:?} steps {}",
        r32.metrics.t_pullin_s, r32.metrics.t_cross_s, r32.steps
    );
    for eps in [1e-12, 1e-9, 1e-7, 1e-6, 1e-5] {
        let mut q = p;
        q.inertia[0] *= 1.0 + eps;
        let o = simulate(&q);
        println!(
            "f64, J1 x (1 + {eps:e}): t_pullin {:?}",
            o.metrics.t_pullin_s
        );
    }
    let mut q = p;
    q.newton_tol = 1e-12;
    println!(
        "f64 tol 1e-12: t_pullin {:?}",
        simulate(&q).metrics.t_pullin_s
    );
}
