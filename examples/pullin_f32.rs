//! The pull-in time of jittered samples of a winding-model preset in f64 and f32, and where
//! the two runs' motor speeds part (conditioning probe of SPEC.md 9.1's pull-in rule in f32):
//! `cargo run --release --example pullin_f32 -- sync-dol-start 8 [SAMPLE]`.
use torsim::{
    bench::jittered_trains,
    engine::simulate,
    model::{Real, SolverParams},
    scenario::Scenario,
    solver::{integrate, Observer, StepState},
};

struct Speeds(Vec<(f64, f64, f64)>);
impl<F: Real> Observer<F> for Speeds {
    fn observe(&mut self, s: &StepState<F>) {
        self.0.push((s.t.f64(), s.w[0].f64(), s.theta.f64()));
    }
}

fn main() {
    let mut a = std::env::args().skip(1);
    let name = a.next().unwrap_or_else(|| "sync-dol-start".into());
    let n: usize = a.next().map_or(8, |s| s.parse().unwrap());
    let one: Option<usize> = a.next().map(|s| s.parse().unwrap());
    let trains = jittered_trains(&Scenario::preset(&name).unwrap(), n, 0.1, 1).unwrap();
    for (k, t) in trains.iter().enumerate() {
        if one.is_some_and(|o| o != k) {
            continue;
        }
        let p = SolverParams::<f64>::from_train(t);
        let a = simulate(&p).metrics.t_pullin_s.unwrap_or(-1.0);
        let b = simulate(&SolverParams::<f32>::from_train(t))
            .metrics
            .t_pullin_s
            .unwrap_or(-1.0);
        println!("{k}: f64 {a:.6} f32 {b:.6} diff {:+.2} ms", (b - a) * 1e3);
        if one.is_some() {
            let mut x = Speeds(vec![]);
            let mut y = Speeds(vec![]);
            integrate(&p, &mut x);
            integrate(&SolverParams::<f32>::from_train(t), &mut y);
            let every = x.0.len() / 40;
            println!("phase_w {:?} t_end {}", p.phase_rate(), p.t_end);
            for (i, (u, v)) in x.0.iter().zip(&y.0).enumerate() {
                if i % every == 0 {
                    println!(
                        "t {:.4} w64 {:.6} th64 {:+.5} dw {:+.3e} dtheta {:+.3e}",
                        u.0,
                        u.1,
                        u.2,
                        v.1 - u.1,
                        v.2 - u.2
                    );
                }
            }
        }
    }
}
