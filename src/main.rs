use torsim::{model::SolverParams, scenario::*, solver::simulate};
fn main() {
    let n = std::env::args().nth(1).unwrap_or("paper-fig15".into());
    let t = Scenario::preset(&n).unwrap().resolve().unwrap();
    let mut p = SolverParams::<f64>::from_train(&t);
    if let Some(tol)=std::env::args().nth(2) { p.newton_tol = tol.parse().unwrap(); }
    println!("{:?}", simulate(&p).metrics);
    let t0 = std::time::Instant::now();
    let mut steps = 0; let mut it=0;
    for _ in 0..200 { let o = simulate(&p); steps += o.steps; it += o.newton_iters_max; }
    let el = t0.elapsed().as_secs_f64();
    println!("{n}: {:.3e} steps/s/thread {}", steps as f64 / el, it);
    let mut obs = torsim::solver::batch::Nothing;
    let info = torsim::solver::integrate(&p, &mut obs);
    println!("avg iters {}", info.newton_iters_total as f64 / info.steps as f64);
}
