//! A sample's sensitivity: f32 against f64 runs with `J1` perturbed by small relative amounts
//! (is an f32 difference rounding or conditioning?):
//! `cargo run --release --example f32_sens -- PRESET N SAMPLE`.
use torsim::{bench::jittered_trains, engine::simulate, model::SolverParams, scenario::Scenario};

fn main() {
    let mut a = std::env::args().skip(1);
    let name = a.next().unwrap();
    let n: usize = a.next().unwrap().parse().unwrap();
    let i: usize = a.next().unwrap().parse().unwrap();
    let t = &jittered_trains(&Scenario::preset(&name).unwrap(), n, 0.1, 1).unwrap()[i];
    let p = SolverParams::<f64>::from_train(t);
    let show = |label: &str, m: &torsim::metrics::Metrics| {
        println!(
            "{label:>10}: t_pullin {:?} t_cross {:?} coupling {:.6}",
            m.t_pullin_s, m.t_cross_s, m.max_coupling_torque_pct
        )
    };
    show("f64", &simulate(&p).metrics);
    show(
        "f32",
        &simulate(&SolverParams::<f32>::from_train(t)).metrics,
    );
    for e in [-1e-5, -1e-6, -1e-7, 1e-7, 1e-6, 1e-5] {
        let mut q = p;
        q.inertia[0] *= 1.0 + e;
        show(&format!("J1 {e:+.0e}"), &simulate(&q).metrics);
    }
}
