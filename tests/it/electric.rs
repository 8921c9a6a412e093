//! Studies of a motor modelled by its windings (issue 21): a fault's instant and a switch's
//! angle as study inputs. The study's largest peak must be within 1 % of a dense
//! deterministic sweep of the same input written here (every sweep point simulated on its
//! own, through the library's scenario and the CPU f64 reference); the study's samples are
//! random (Sobol), the sweep's a uniform grid, so the two meet only if the study covers the
//! input and reads the right column.

use std::path::Path;
use torsim::backend::{gpu_or_skip, Backend, CpuF64};
use torsim::model::SolverParams;
use torsim::scenario::Scenario;
use torsim::study::table::read_parquet;
use torsim::study::{run, RunOptions, Shard, Study};

/// A 2-pole induction motor driving a pump, at speed after about a second, then a bolted
/// three-phase fault at its terminals (cleared after 50 ms, the motor supplied again); the
/// study varies the fault's instant over one line cycle.
const FAULT_STUDY: &str = r#"
name = "induction-fault-study"
[motor]
model = "induction"
rotor = "double_cage"
rated_power_w = 2.0e6
poles = 2
line_frequency_hz = 50.0
rated_apparent_power_va = 2.3e6
rated_voltage_v = 6600.0
stator_resistance_ohm = 0.11
stator_leakage_h = 0.0068
magnetising_h = 0.30
rotor_resistance_ohm = 0.75
rotor_leakage_h = 0.0035
rotor2_resistance_ohm = 0.09
rotor2_leakage_h = 0.0150
load_torque_scale = 0.5

[supply]
short_circuit_mva = 60.0
x_over_r = 10.0

[[event]]
name = "fault"
kind = "short_circuit"
t_s = 1.2
duration_s = 0.05
reconnect = true
window_s = 0.3

[simulation]
dt_s = 1e-4
t_end_s = 1.6

[[train.node]]
name = "motor"
inertia_kgm2 = 12.0
[[train.node]]
name = "pump"
inertia_kgm2 = 10.0
load_share = 1.0
[[train.element]]
name = "shaft"
from = "motor"
to = "pump"
kind = "shaft"
stiffness_nm_per_rad = 2.0e6
damping_nms_per_rad = 800.0

[study]
samples = 64
seed = 3
sampler = "sobol"

[[study.vary]]
key = "event.fault.t_s"
dist = "uniform"
lo = 1.2
hi = 1.22
"#;

/// A salient-pole synchronous motor switched on direct on line: the study varies the
/// switch-on angle over a whole turn (the rotor's d axis on phase a at rest, so the angle
/// sets where the first flux lands on the salient rotor).
const SWITCH_STUDY: &str = r#"
name = "synchronous-switch-on-study"
[motor]
model = "synchronous"
rated_power_w = 2.237e6
poles = 4
line_frequency_hz = 50.0
rated_apparent_power_va = 2.6e6
rated_voltage_v = 6600.0
x_d = 1.8
x_q = 1.0
x_l = 0.12
x_d_t = 0.3
x_d_st = 0.2
x_q_st = 0.35
T_d0_t_s = 5.0
T_d0_st_s = 0.03
T_q0_st_s = 0.05
r_s = 0.005

[simulation]
dt_s = 1e-4
t_end_s = 0.25

[[train.node]]
name = "motor"
inertia_kgm2 = 60.0
[[train.node]]
name = "compressor"
inertia_kgm2 = 90.0
load_share = 1.0
[[train.element]]
name = "shaft"
from = "motor"
to = "compressor"
kind = "shaft"
stiffness_nm_per_rad = 3.0e6
damping_nms_per_rad = 1000.0

[study]
samples = 64
seed = 5
sampler = "sobol"

[[study.vary]]
key = "supply.switch_on_angle_deg"
dist = "uniform"
lo = -180.0
hi = 180.0
"#;

fn study_max(text: &str, column: &str, dir: &Path) -> f64 {
    study_max_on(&CpuF64, text, column, dir)
}

fn study_max_on(backend: &dyn Backend, text: &str, column: &str, dir: &Path) -> f64 {
    let sc = Scenario::from_toml_str(text, "study").unwrap();
    let st = Study::new(&sc, None).unwrap();
    let o = RunOptions {
        out: dir.to_path_buf(),
        shard: Shard::ALL,
        chunk: 64,
        resume: false,
        stop_after_chunks: None,
        progress: false,
    };
    run(&st, backend, &o).unwrap();
    let df = read_parquet(&dir.join("samples.parquet"), None).unwrap();
    let c = df.column(column).unwrap().f64().unwrap().clone();
    c.iter().flatten().fold(f64::NEG_INFINITY, f64::max)
}

/// The sweep: `n` points from `lo` to `hi` of the scenario key set by `set`, each simulated
/// alone; the largest of `get`.
fn sweep_max(
    text: &str,
    (lo, hi, n): (f64, f64, usize),
    set: impl Fn(&mut Scenario, f64),
    get: impl Fn(&torsim::engine::Outcome) -> f64,
) -> f64 {
    let mut best = f64::NEG_INFINITY;
    for k in 0..n {
        let x = lo + (hi - lo) * k as f64 / (n - 1) as f64;
        let mut sc = Scenario::from_toml_str(text, "sweep").unwrap();
        sc.study = None;
        set(&mut sc, x);
        let t = sc.resolve().unwrap();
        let out = torsim::engine::simulate(&SolverParams::<f64>::from_train(&t));
        best = best.max(get(&out));
    }
    best
}

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("torsim-it-electric-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn fault_instant_study_max_is_the_dense_sweep_max() {
    let dir = scratch("fault");
    let got = study_max(FAULT_STUDY, "event_fault_elem_shaft_max_torque_nm", &dir);
    let want = sweep_max(
        FAULT_STUDY,
        (1.2, 1.22, 201),
        |sc, x| sc.events[0].t_s = x,
        |o| o.events[0][0],
    );
    println!("fault peak: study max {got:.1} N m, sweep max {want:.1} N m");
    assert!(
        ((got - want) / want).abs() < 0.01,
        "study {got}, sweep {want}"
    );
}

#[test]
fn fault_instant_study_on_the_gpu_meets_the_dense_sweep() {
    // The same study on the WGSL kernel (f32): its event column within 1 % of the CPU f64
    // sweep's maximum, and within the cross-check's 0.5 % of the CPU study's own.
    let Some(gpu) = gpu_or_skip("GPU fault study").unwrap() else {
        return;
    };
    let got = study_max_on(
        &gpu,
        FAULT_STUDY,
        "event_fault_elem_shaft_max_torque_nm",
        &scratch("fault-gpu"),
    );
    let cpu = study_max(
        FAULT_STUDY,
        "event_fault_elem_shaft_max_torque_nm",
        &scratch("fault-cpu"),
    );
    let want = sweep_max(
        FAULT_STUDY,
        (1.2, 1.22, 201),
        |sc, x| sc.events[0].t_s = x,
        |o| o.events[0][0],
    );
    println!("fault peak: gpu study max {got:.1} N m, cpu study {cpu:.1}, sweep {want:.1}");
    assert!(
        ((got - want) / want).abs() < 0.01,
        "gpu {got}, sweep {want}"
    );
    assert!(((got - cpu) / cpu).abs() < 5e-3, "gpu {got}, cpu {cpu}");
}

#[test]
fn switch_on_angle_study_max_is_the_dense_sweep_max() {
    let dir = scratch("switch");
    let got = study_max(SWITCH_STUDY, "elem_shaft_max_torque_nm", &dir);
    let want = sweep_max(
        SWITCH_STUDY,
        (-180.0, 180.0, 361),
        |sc, x| {
            sc.supply
                .get_or_insert_with(Default::default)
                .switch_on_angle_deg = Some(x);
        },
        |o| o.elements[0].max_torque_nm,
    );
    println!("switch-on peak: study max {got:.1} N m, sweep max {want:.1} N m");
    assert!(
        ((got - want) / want).abs() < 0.01,
        "study {got}, sweep {want}"
    );
}

#[test]
fn event_peaks_against_the_ratings_in_exceedances_and_the_assessment_page() {
    // The fault study with the shaft rated (T_Kmax and T_KOL chosen to split the samples):
    // the exceedance rows of the event's peak against each rating, and the assessment page's
    // event rows, recounted here from samples.parquet.
    let (t_kmax, t_kol) = (15_600.0, 15_900.0);
    let text = FAULT_STUDY.replace(
        "damping_nms_per_rad = 800.0\n",
        &format!(
            "damping_nms_per_rad = 800.0\nmax_torque_nm = {t_kmax}\noverload_torque_nm = {t_kol}\n"
        ),
    );
    assert!(text.contains("max_torque_nm = 15600"), "the rating was set");
    let dir = scratch("rated");
    let scen = dir.join("rated.toml");
    std::fs::write(&scen, &text).unwrap();
    let (sd, out) = (dir.join("study"), dir.join("report"));
    let bin = env!("CARGO_BIN_EXE_torsim");
    for args in [
        vec![
            "study",
            scen.to_str().unwrap(),
            "--backend",
            "cpu",
            "--out",
            sd.to_str().unwrap(),
        ],
        vec![
            "report",
            sd.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    ] {
        let o = std::process::Command::new(bin)
            .args(&args)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let samples = read_parquet(&sd.join("samples.parquet"), None).unwrap();
    let peaks: Vec<f64> = samples
        .column("event_fault_elem_shaft_max_torque_nm")
        .unwrap()
        .f64()
        .unwrap()
        .iter()
        .flatten()
        .collect();
    let share = |v: f64| peaks.iter().filter(|&&x| x > v).count() as f64 / peaks.len() as f64;
    let (p_max, p_ol) = (share(t_kmax), share(t_kol));
    assert!(
        p_max > 0.0 && p_max < 1.0 && p_ol < p_max,
        "the ratings split the samples: {p_max} {p_ol}"
    );
    let ex = read_parquet(&sd.join("exceedance.parquet"), None).unwrap();
    let names = ex.column("limit_name").unwrap().str().unwrap().clone();
    let counts = ex.column("exceedances").unwrap().u64().unwrap().clone();
    for (limit, v) in [
        ("event_fault_elem_shaft_max_torque_rating", t_kmax),
        ("event_fault_elem_shaft_overload_torque_rating", t_kol),
    ] {
        let i = names
            .iter()
            .position(|x| x == Some(limit))
            .unwrap_or_else(|| panic!("no row {limit}"));
        let want = peaks.iter().filter(|&&x| x > v).count() as u64;
        assert_eq!(counts.get(i), Some(want), "{limit}");
    }
    let page = std::fs::read_to_string(out.join("induction-fault-study_assessment.md")).unwrap();
    for (check, allowable, want) in [
        ("event `fault` peak torque", "T_Kmax", p_max),
        ("event `fault` peak torque against overload", "T_KOL", p_ol),
    ] {
        let row: Vec<&str> = page
            .lines()
            .find(|l| {
                l.starts_with("| `shaft`")
                    && l.contains(&format!("| {check} |"))
                    && l.contains(allowable)
            })
            .unwrap_or_else(|| panic!("no row {check} in\n{page}"))
            .split('|')
            .map(str::trim)
            .collect();
        let p: f64 = row[5]
            .split(|c: char| !(c.is_ascii_digit() || ".e-".contains(c)))
            .find_map(|t| t.parse().ok())
            .unwrap();
        assert!(
            (p - want).abs() <= 2e-3 * want,
            "{check}: page {p}, samples {want}"
        );
    }
}

#[test]
fn an_f32_study_of_a_synchronous_motor_agrees_with_f64_and_does_not_warn() {
    // The synchronous switch-on study on 4 samples, in f32 and f64: neither warns (a winding
    // model runs to t_end, so a missed pull-in misses no peak; f32 is no longer
    // precision-limited on a synchronous motor since its fluxes advance by increments,
    // engine/tests/engine/gpu.rs), and the f32 study's summaries of every peak agree with the
    // f64 study's within the cross-check tolerance, 5e-3.
    let sc = Scenario::from_toml_str(SWITCH_STUDY, "study").unwrap();
    let st = Study::new(&sc, Some(4)).unwrap();
    let report = |backend: &dyn Backend, name: &str| {
        let o = RunOptions {
            out: scratch(name),
            shard: Shard::ALL,
            chunk: 4,
            resume: false,
            stop_after_chunks: None,
            progress: false,
        };
        run(&st, backend, &o).unwrap()
    };
    let r32 = report(&torsim::backend::CpuF32, "warn-f32");
    let r64 = report(&CpuF64, "warn-f64");
    assert!(r32.warnings().is_empty() && r64.warnings().is_empty());
    let mut compared = 0;
    for ((name, a, _), (name64, b, _)) in r32.summaries.iter().zip(&r64.summaries) {
        assert_eq!(name, name64);
        if !name.contains("max_") || b.count == 0 {
            continue;
        }
        let (x, y) = (a.max, b.max);
        assert!(
            (x - y).abs() <= 5e-3 * y.abs().max(1e-9),
            "{name}: f32 {x}, f64 {y}"
        );
        compared += 1;
    }
    assert!(compared >= 5, "{compared} peaks compared");
}
