//! Where a sample's peak total coupling torque lies, on the scenario's own steps and on the
//! fine reference (a development probe for the integrators' accuracy):
//! `cargo run --release --example peak_probe -- scenario.toml SAMPLE [N]`.
use torsim::{
    accuracy::reference,
    bench::jittered_trains,
    model::SolverParams,
    scenario::Scenario,
    solver::{integrate, Observer, StepState},
};

#[derive(Default)]
struct Peak {
    max: f64,
    t: f64,
    elastic: f64,
    rate: f64,
    damping: f64,
    w_exc: f64,
}

impl Observer<f64> for Peak {
    fn observe(&mut self, s: &StepState<f64>) {
        let t = s.torque[1].abs();
        if t > self.max {
            *self = Peak {
                max: t,
                t: s.t,
                elastic: s.elastic_torque[1],
                rate: s.twist_rate[1],
                damping: s.damping[1],
                w_exc: s.w_exc,
            };
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let text = std::fs::read_to_string(&args[0]).expect("scenario file");
    let sc = Scenario::from_toml_str(&text, &args[0]).expect("scenario");
    let i: usize = args[1].parse().expect("sample");
    let n: usize = args.get(2).map_or(1000, |s| s.parse().expect("count"));
    let trains = jittered_trains(&sc, n, 0.1, 1).expect("trains");
    let p = SolverParams::<f64>::from_train(&trains[i]);
    for (name, q) in [("own", p), ("fine", reference(&p))] {
        let mut o = Peak::default();
        let info = integrate(&q, &mut o);
        println!(
            "{name}: max |T| {:.6} N m at t {:.5} s (elastic {:.3}, rate {:.5}, C {:.1}, w_exc {:.3}), pull-in {:?}",
            o.max, o.t, o.elastic, o.rate, o.damping, o.w_exc, info.t_pullin
        );
    }
}
