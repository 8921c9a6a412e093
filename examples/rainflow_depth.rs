//! Deepest rainflow residual stack of the presets' start-ups (sizes the device's bounded stack).
use torsim::metrics::{rainflow::Rainflow, RAINFLOW_GATE_PU};
use torsim::model::SolverParams;
use torsim::scenario::{Scenario, PRESETS};
use torsim::solver::{integrate, Observer, StepState};

struct Rf(Rainflow<f64>, f64);
impl Observer<f64> for Rf {
    fn observe(&mut self, s: &StepState<f64>) {
        self.0.push(s.elastic_torque[1] / self.1);
    }
}

fn main() {
    for (name, _) in PRESETS {
        let t = Scenario::preset(name).unwrap().resolve().unwrap();
        let p = SolverParams::<f64>::from_train(&t);
        let mut o = Rf(
            Rainflow::new(RAINFLOW_GATE_PU, 6.0, 1.0, 1e6),
            p.rated_torque,
        );
        integrate(&p, &mut o);
        println!("{name}: max residual depth {}", o.0.max_depth());
    }
}
