//! Average Newton iterations per step of the f32 path for a range of tolerances.
use torsim::{
    gpu::cast_params,
    model::SolverParams,
    scenario::Scenario,
    solver::{integrate, Nothing},
};

fn main() {
    for name in ["paper-fig15", "paper-fig17"] {
        let t = Scenario::preset(name).unwrap().resolve().unwrap();
        let p64 = SolverParams::<f64>::from_train(&t);
        for tol in [1.9e-6f32, 5e-6, 1e-5, 3e-5] {
            let mut p = cast_params(&p64);
            p.newton_tol = tol;
            let info = integrate(&p, &mut Nothing);
            println!(
                "{name} tol {tol:e}: {:.3} iterations/step, max {}",
                info.newton_iters_total as f64 / info.steps as f64,
                info.newton_iters_max
            );
        }
    }
}
