//! Compares the f32 and f64 paths of the same integrator on one preset (precision probe).
use torsim::{engine::simulate, model::SolverParams, scenario::Scenario};

fn main() {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "paper-fig15".into());
    let train = Scenario::preset(&name)
        .expect("preset")
        .resolve()
        .expect("valid");
    let a = simulate(&SolverParams::<f64>::from_train(&train));
    let b = simulate(&SolverParams::<f32>::from_train(&train));
    println!("f64 {:?} {} {:?}", a.status, a.steps, a.metrics);
    println!("f32 {:?} {} {:?}", b.status, b.steps, b.metrics);
}
