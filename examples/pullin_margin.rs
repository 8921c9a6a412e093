//! The pull-in verdicts of a preset's jittered samples on the CPU f64 reference and the GPU
//! (f32), where they differ, with the reference's margin (`Outcome::pullin_margin_s`):
//! `cargo run --release --example pullin_margin -- PRESET N`.
use torsim::{
    backend::{Backend, CpuF64, Gpu},
    bench::jittered_trains,
    model::SolverParams,
    scenario::Scenario,
};

fn main() {
    let mut a = std::env::args().skip(1);
    let name = a.next().unwrap();
    let n: usize = a.next().unwrap().parse().unwrap();
    let trains = jittered_trains(&Scenario::preset(&name).unwrap(), n, 0.1, 1).unwrap();
    let params: Vec<SolverParams<f64>> = trains.iter().map(SolverParams::from_train).collect();
    let r = CpuF64.run(&params).unwrap();
    let ctx = torsim::gpu::GpuContext::new().unwrap().expect("an adapter");
    let g = Gpu(ctx).run(&params).unwrap();
    let mut small = 0;
    for (k, (a, b)) in r.iter().zip(&g).enumerate() {
        let m = a.pullin_margin_s.unwrap_or(f64::NAN);
        if m < params[k].dt {
            small += 1;
        }
        let (ta, tb) = (a.metrics.t_pullin_s, b.metrics.t_pullin_s);
        let off = match (ta, tb) {
            (Some(x), Some(y)) => (x - y).abs() > 5e-3,
            (None, None) => false,
            _ => true,
        };
        if off {
            println!("{k}: f64 {ta:?} gpu {tb:?} margin {m:.3e} s");
        }
    }
    println!("{small} of {n} samples with a margin below the step");
}
