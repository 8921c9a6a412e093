use torsim::{model::SolverParams, scenario::*, solver::simulate};
fn main() {
    for (n, _) in PRESETS {
        let t = Scenario::preset(n).unwrap().resolve().unwrap();
        let t0 = std::time::Instant::now();
        let o = simulate(&SolverParams::<f64>::from_train(&t));
        let el = t0.elapsed().as_secs_f64();
        let o32 = simulate(&SolverParams::<f32>::from_train(&t));
        println!("{n}: {:.4} s {:?} steps {} it {}\n  {:?}\n  f32 pp {} {:?}", el, o.status, o.steps, o.newton_iters_max, o.metrics, o32.metrics.max_pp_deflection_deg, o32.status);
    }
}
