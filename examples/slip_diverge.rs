//! Where a sample's slip trajectory at a coarse step leaves the fine reference's (a
//! development probe): `cargo run --release --example slip_diverge -- PRESET SAMPLE`.
use torsim::solver::newmark::{Observer, StepState};
use torsim::{
    accuracy, bench::jittered_trains, engine::simulate_with, model::SolverParams,
    scenario::Scenario,
};

struct Rec(Vec<(f64, f64)>, f64);
impl Observer<f64> for Rec {
    fn observe(&mut self, s: &StepState<f64>) {
        self.0.push((s.t, s.w[0] / self.1 - 1.0));
    }
}
fn at(r: &[(f64, f64)], t: f64) -> f64 {
    let i = r.partition_point(|x| x.0 < t).min(r.len() - 1);
    if i == 0 {
        return r[0].1;
    }
    let (a, b) = (r[i - 1], r[i]);
    a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0)
}
fn main() {
    let mut a = std::env::args().skip(1);
    let name = a.next().unwrap();
    let i: usize = a.next().unwrap().parse().unwrap();
    let sc = Scenario::preset(&name)
        .or_else(|_| Scenario::from_toml_str(&std::fs::read_to_string(&name).unwrap(), &name))
        .unwrap();
    let t = &jittered_trains(&sc, i + 1, 0.1, 1).unwrap()[i];
    let p = SolverParams::<f64>::from_train(t);
    let wsyn = p.windings.w_supply / p.windings.pole_pairs;
    let run = |q: &SolverParams<f64>| {
        let mut r = Rec(Vec::new(), wsyn);
        let o = simulate_with(q, &mut r);
        (r.0, o.metrics.t_pullin_s)
    };
    let f = accuracy::reference(&p);
    let (rf, tf) = run(&f);
    let mut runs = vec![];
    for k in [1.0, 2.0, 4.0] {
        let mut q = f;
        q.dt = p.dt / k;
        q.dt_min = q.dt;
        runs.push(run(&q));
    }
    println!(
        "pullin fine {:?} coarse {:?}",
        tf,
        runs.iter().map(|r| r.1).collect::<Vec<_>>()
    );
    let mut t = 0.05;
    while t < 4.0 {
        let s = at(&rf, t);
        print!("{t:.2} slip {s:+.6}");
        for r in &runs {
            print!(" {:+.2e}", at(&r.0, t) - s);
        }
        println!();
        t += 0.05;
    }
}
