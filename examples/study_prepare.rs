//! Cost of preparing study samples (sampling, scenario, resolve, modes) per sample.
use torsim::{
    analysis::{modes, LinearModel},
    scenario::Scenario,
    study::Study,
};

fn main() {
    let s = Scenario::preset("paper-fig15-study").unwrap();
    let st = Study::new(&s, Some(4096)).unwrap();
    let t0 = std::time::Instant::now();
    let n = 2000u64;
    let mut acc = 0.0;
    for i in 0..n {
        acc += st.values(i)[0];
    }
    let t1 = t0.elapsed().as_secs_f64();
    let mut trains = vec![];
    for i in 0..n {
        trains.push(st.scenario_at(i).unwrap());
    }
    let t2 = t0.elapsed().as_secs_f64();
    let trains: Vec<_> = trains.iter().map(|s| s.resolve().unwrap()).collect();
    let t3 = t0.elapsed().as_secs_f64();
    for t in &trains {
        acc += modes(&LinearModel::from_train(t))
            .unwrap()
            .natural_frequencies_hz[1];
    }
    let t4 = t0.elapsed().as_secs_f64();
    println!(
        "per sample: values {:.1} us, scenario {:.1} us, resolve {:.1} us, modes {:.1} us ({acc})",
        t1 / n as f64 * 1e6,
        (t2 - t1) / n as f64 * 1e6,
        (t3 - t2) / n as f64 * 1e6,
        (t4 - t3) / n as f64 * 1e6
    );
}
