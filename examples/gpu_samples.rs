//! GPU, CPU f32 and CPU f64 pull-in times of chosen jittered samples (precision diagnosis).
use torsim::{
    bench::jittered_trains,
    engine::simulate,
    gpu::{cast_params, GpuContext},
    model::SolverParams,
    scenario::Scenario,
};

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "paper-fig17".into());
    let idx: Vec<usize> = args.map(|a| a.parse().unwrap()).collect();
    let n = idx.iter().max().copied().unwrap_or(0) + 1;
    let trains = jittered_trains(&Scenario::preset(&name).unwrap(), n, 0.1, 1).unwrap();
    let params: Vec<SolverParams<f64>> = idx
        .iter()
        .map(|&i| SolverParams::from_train(&trains[i]))
        .collect();
    let ctx = GpuContext::new().unwrap().expect("adapter");
    let g = ctx.run(&params, 2048, &mut |_| {}).unwrap();
    for (k, p) in params.iter().enumerate() {
        let c = simulate(p);
        let f = simulate(&cast_params(p));
        println!(
            "sample {}: t_pullin f64 {:.5} f32 {:.5} gpu {:.5}; steps {} {} {}",
            idx[k],
            c.metrics.t_pullin_s.unwrap_or(-1.0),
            f.metrics.t_pullin_s.unwrap_or(-1.0),
            g[k].metrics.t_pullin_s.unwrap_or(-1.0),
            c.steps,
            f.steps,
            g[k].steps
        );
    }
}
