//! Prints the step sizes an adaptive run takes over time (a development probe):
//! `cargo run --release --example step_profile -- scenario.toml` prints, per 0.5 s window,
//! the steps taken, the mean step and the motor speed at its end.
use torsim::{
    model::SolverParams,
    scenario::Scenario,
    solver::{integrate, Observer, StepState},
};

struct Rec(Vec<(f64, f64, f64)>);
impl Observer<f64> for Rec {
    fn observe(&mut self, s: &StepState<f64>) {
        self.0.push((s.t, s.dt, s.w[0]));
    }
}

fn main() {
    let path = std::env::args().nth(1).expect("scenario");
    let sc = Scenario::from_toml_str(&std::fs::read_to_string(&path).expect("file"), &path)
        .expect("scenario");
    let train = sc.resolve().expect("valid");
    let p = SolverParams::<f64>::from_train(&train);
    let mut r = Rec(vec![]);
    let info = integrate(&p, &mut r);
    println!(
        "steps {} rejected {} newton/step {:.3} t_pullin {:?} dt {:?}",
        info.steps,
        info.rejected,
        info.newton_iters_total as f64 / info.steps as f64,
        info.t_pullin,
        info.dt_range
    );
    let mut w = 0.0;
    let mut n = 0;
    let mut sum = 0.0;
    for &(t, dt, w0) in &r.0[1..] {
        n += 1;
        sum += dt;
        if t >= w + 0.5 {
            println!(
                "{:5.1} s: {:6} steps, mean {:.2e} s, w0 {:.1}",
                w,
                n,
                sum / n as f64,
                w0
            );
            w += 0.5;
            n = 0;
            sum = 0.0;
        }
    }
}
