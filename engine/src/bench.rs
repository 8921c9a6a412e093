//! `torsim bench` and the batches of `torsim crosscheck`: deterministic per-index perturbations
//! of a resolved train ([`jittered_trains`]), the timed run of a batch on a backend, and the
//! bench itself ([`run`]): steps/s and start-ups/s per backend and preset, the GPU/CPU ratio,
//! and the GPU's flops per step against the adapter's fp32 peak.
//!
//! Sample `i` draws from a ChaCha8 stream selected by `i`, so any sample can be regenerated
//! alone. The Monte-Carlo samplers of the studies are separate; this is only a load generator.

use crate::backend::{Backend, CpuF32, CpuF64, CpuScalar, Gpu, Progress, GPU_F64};
use crate::engine::Outcome;
use crate::error::Result;
use crate::gpu::{GpuContext, Precision};
use crate::model::{ElementKind, Rubber, SolverParams, Train};
use crate::scenario::Scenario;
use crate::solver::Status;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;

/// `n` trains around `base`, each varied quantity multiplied by an independent uniform factor
/// in `[1 - rel, 1 + rel]`, drawn in this order: every node inertia; per coupling its rubber
/// hardness (stiffness, or the whole polynomial curve and its linearised stiffness) and its
/// dynamic magnifier; the stiffness, inertia and damping of all rings together (the built ring
/// as fitted, not redesigned); then every shaft's and gear mesh's stiffness.
pub fn jittered_trains(base: &Scenario, n: usize, rel: f64, seed: u64) -> Result<Vec<Train>> {
    let nominal = base.resolve()?;
    Ok((0..n)
        .map(|i| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(i as u64);
            let mut f = || 1.0 + rel * (2.0 * rng.random::<f64>() - 1.0);
            let mut t = nominal.clone();
            for node in &mut t.nodes {
                node.inertia_kgm2 *= f();
            }
            for e in &mut t.elements {
                if let ElementKind::Coupling(c) = &mut e.kind {
                    let h = f();
                    match &mut c.rubber {
                        Rubber::Linear {
                            stiffness_nm_per_rad,
                        } => *stiffness_nm_per_rad *= h,
                        Rubber::Polynomial {
                            scale,
                            linearised_stiffness_nm_per_rad,
                            ..
                        } => {
                            *scale *= h;
                            *linearised_stiffness_nm_per_rad *= h;
                        }
                    }
                    c.dynamic_magnifier *= f();
                    e.stiffness_nm_per_rad = c.equivalent_stiffness();
                }
            }
            let (sk, sj, sc) = (f(), f(), f());
            for r in &mut t.rings {
                r.stiffness_nm_per_rad *= sk;
                r.inertia_kgm2 *= sj;
                r.damping_nms_per_rad *= sc;
            }
            for e in &mut t.elements {
                if !matches!(e.kind, ElementKind::Coupling(_)) {
                    e.stiffness_nm_per_rad *= f();
                }
            }
            t
        })
        .collect())
}

/// The presets `torsim bench` measures: linear rubber (dual absorber) and polynomial rubber.
pub const PRESETS: [&str; 3] = ["paper-fig15", "paper-fig17", "general-gearbox-2casing"];

/// Samples of a batch whose operations are counted ([`crate::flops::Counted`]) for its
/// flops per step.
pub const FLOP_COUNT_SAMPLES: usize = 8;

/// Floating-point operations per step of a batch: counted on the CPU path over its first
/// [`FLOP_COUNT_SAMPLES`] start-ups (the same algorithm as the kernel's, metrics included),
/// weighted by their steps.
pub fn flops_per_step(params: &[SolverParams<f64>]) -> f64 {
    let k = params.len().min(FLOP_COUNT_SAMPLES);
    let (mut ops, mut steps) = (0.0, 0.0);
    for p in &params[..k] {
        let q: SolverParams<crate::flops::Counted> = p.cast();
        crate::flops::Counted::reset();
        let o = crate::engine::simulate(&q);
        ops += crate::flops::Counted::count() as f64;
        steps += o.steps as f64;
    }
    ops / steps.max(1.0)
}

/// fp32 peak of known adapters [flop/s], with how it was derived.
pub fn fp32_peak(name: &str) -> Option<(f64, String)> {
    let n = name.to_lowercase();
    for (key, peak) in [
        ("h200", 67e12),
        ("h100 pcie", 51e12),
        ("h100", 67e12),
        ("a100", 19.5e12),
        ("l40s", 91.6e12),
    ] {
        if n.contains(key) {
            return Some((peak, format!("NVIDIA datasheet fp32 peak for {key}")));
        }
    }
    if n.contains("llvmpipe") {
        // "llvmpipe (LLVM 15.0.6, 256 bits)": lanes = bits/32 per core, 2 FMA units of 2 flop.
        let head = &n[..n.find(" bits")?];
        let bits: f64 = head.rsplit([' ', ',']).next()?.parse().ok()?;
        let cores = std::thread::available_parallelism().ok()?.get() as f64;
        let mhz: f64 = std::fs::read_to_string("/proc/cpuinfo")
            .ok()?
            .lines()
            .find(|l| l.starts_with("cpu MHz"))?
            .split(':')
            .nth(1)?
            .trim()
            .parse()
            .ok()?;
        let peak = cores * (bits / 32.0) * 4.0 * mhz * 1e6;
        return Some((
            peak,
            format!(
                "{cores} cores x {} lanes x 2 FMA units x 2 flop x {mhz} MHz",
                bits / 32.0
            ),
        ));
    }
    None
}

/// Which batches the bench measures.
#[derive(Clone, Debug, Default)]
pub struct Selection {
    /// Preset names (empty: [`PRESETS`]).
    pub presets: Vec<String>,
    /// `"fixed"` or `"adaptive"` for every preset (`None`: each preset's own).
    pub step_control: Option<String>,
    /// The integrator of every preset (`"newmark"`, `"newmark4"`, `"rk4"`; `None`: each
    /// preset's own), validated as the scenario key `simulation.integrator`.
    pub integrator: Option<String>,
    /// The time step of every preset [s] (`None`: each preset's own), validated as
    /// `simulation.dt_s`.
    pub dt_s: Option<f64>,
    /// Timed rounds (1 to 100): each round runs every preset once in order, on each backend,
    /// and a preset's rate is the median of its rounds, so that a machine whose speed drifts
    /// within the run (1.7 times, measured) hits every preset alike.
    pub rounds: usize,
}

/// A list of backends.
pub type Backends = Vec<Box<dyn Backend>>;

/// Every backend of this machine: the CPU in f64 (lanes and scalar) and f32, and the GPU in
/// f32 and (where the adapter offers `SHADER_F64`) f64; with a notice when there is no GPU
/// adapter.
pub fn all_backends() -> Result<(Backends, Vec<String>)> {
    let mut backends: Vec<Box<dyn Backend>> =
        vec![Box::new(CpuF64), Box::new(CpuScalar), Box::new(CpuF32)];
    let mut notices = vec![];
    match GpuContext::new()? {
        Some(ctx) => {
            backends.push(Box::new(Gpu(ctx)));
            // The f64 variant too, where the adapter offers SHADER_F64.
            if let Ok(Some(ctx)) = GpuContext::with_precision(Precision::F64) {
                backends.push(Box::new(Gpu(ctx)));
            }
        }
        None => notices.push("no GPU adapter found: GPU not measured".to_string()),
    }
    Ok((backends, notices))
}

/// Runs `params` on `b` with a progress bar labelled `label`; returns the outcomes and the
/// wall time [s].
pub fn timed_run(
    b: &dyn Backend,
    params: &[SolverParams<f64>],
    label: &str,
) -> Result<(Vec<Outcome>, f64)> {
    let mut bar = Progress::new(params.len(), label);
    let t0 = std::time::Instant::now();
    let out = b.run_with(params, &mut |d| bar.set(d))?;
    let wall = t0.elapsed().as_secs_f64();
    bar.finish();
    Ok((out, wall))
}

/// Samples of each bench batch whose accuracy is measured against the fine reference.
pub const ACCURACY_SUBSET: usize = 64;

/// The accuracy of a bench batch's subset (`crate::accuracy`): the largest relative
/// difference of any peak, of the crossing time and of the damage, the pull-in time's
/// largest quantile difference and share of samples beyond 3 ms, against the fine
/// fixed-step reference, and whether every target holds.
fn accuracy_summary(r: &crate::crosscheck::Report) -> serde_json::Value {
    let worst = |pred: &dyn Fn(&str) -> bool| {
        r.metrics
            .iter()
            .filter(|m| m.tolerance.is_some() && pred(&m.metric))
            .map(|m| m.max_well_conditioned)
            .fold(0.0f64, f64::max)
    };
    json!({
        "subset": r.samples,
        "against": format!("cpu f64, fixed {} s or dt/8", crate::accuracy::REFERENCE_DT_S),
        "peak_rel_max": worst(&|m| m.contains("max_")),
        "t_pullin_quantile_diff_max_s": r.pullin.as_ref().map(|p| p.max_quantile_diff_s),
        "t_pullin_beyond_3ms_share": r.pullin.as_ref().map(|p| p.beyond_share),
        "t_cross_max_s": worst(&|m| m == "t_cross_s"),
        "damage_rel_max": worst(&|m| m.ends_with("fatigue_damage")),
        "meets_target": r.pass,
    })
}

/// The bench: `samples` start-ups of each of [`PRESETS`] (or of the selection's presets, with
/// its step control) jittered by `jitter` (seed `seed`) on each of `backends`, after an untimed
/// warm-up; the JSON object `torsim bench` prints.
/// With [`Selection::rounds`] above 1 the presets run that many times, interleaved, and a
/// rate is the median of a preset's rounds (`wall_s_rounds` lists them); with `paper-fig15`
/// in the selection each result carries `share_of_paper_fig15`, its rate over the median of
/// all of `paper-fig15`'s rounds on the same backend.
/// Each result carries the accuracy reached on its first [`ACCURACY_SUBSET`] samples
/// against the fine fixed-step CPU f64 reference (not timed), so that no speed is reported
/// without its accuracy.
pub fn run(
    backends: &[Box<dyn Backend>],
    selection: &Selection,
    samples: usize,
    jitter: f64,
    seed: u64,
) -> Result<serde_json::Value> {
    let presets: Vec<&str> = if selection.presets.is_empty() {
        PRESETS.to_vec()
    } else {
        selection.presets.iter().map(String::as_str).collect()
    };
    let scenario = |p: &str| -> Result<Scenario> {
        let mut s = Scenario::preset(p)?;
        if let Some(c) = &selection.step_control {
            s.simulation.step_control = c.clone();
        }
        if let Some(i) = &selection.integrator {
            s.simulation.integrator = i.clone();
        }
        if let Some(dt) = selection.dt_s {
            s.simulation.dt_s = dt;
        }
        Ok(s)
    };
    let batches: Vec<Vec<SolverParams<f64>>> = presets
        .iter()
        .map(|p| -> Result<_> {
            let base = scenario(p)?;
            let trains = jittered_trains(&base, samples, jitter, seed)?;
            Ok(trains.iter().map(SolverParams::from_train).collect())
        })
        .collect::<Result<_>>()?;
    // The accuracy subset: the first ACCURACY_SUBSET samples of each batch, integrated once by
    // the fine fixed-step reference (crate::accuracy).
    let references: Vec<Vec<Outcome>> = batches
        .iter()
        .map(|batch| {
            let sub: Vec<SolverParams<f64>> = batch[..batch.len().min(ACCURACY_SUBSET)]
                .iter()
                .map(crate::accuracy::reference)
                .collect();
            CpuF64.run(&sub)
        })
        .collect::<Result<_>>()?;
    let mut per_backend = vec![];
    let mut rates = std::collections::BTreeMap::new();
    for b in backends {
        let mut results = vec![];
        let (mut all_steps, mut all_wall) = (0.0, 0.0);
        // Warm-up, not timed: a Vulkan driver may compile the pipelines at their first
        // dispatch (lavapipe takes about a second), which is not throughput; the GPU builds
        // one pipeline per train topology, so every preset is warmed up.
        for batch in &batches {
            b.run(&batch[..batch.len().min(64)])?;
        }
        // The rounds, interleaved: every preset once a round; the first round's outcomes are
        // the ones whose accuracy is measured (every round computes the same).
        let mut walls: Vec<Vec<f64>> = vec![vec![]; presets.len()];
        let mut firsts = vec![];
        let n_rounds = selection.rounds.max(1);
        for round in 0..n_rounds {
            for (i, (preset, params)) in presets.iter().zip(&batches).enumerate() {
                b.lane_stats();
                let label = format!("{} {preset} ({}/{n_rounds})", b.name(), round + 1);
                let (out, wall) = timed_run(b.as_ref(), params, &label)?;
                let lanes = b.lane_stats();
                walls[i].push(wall);
                if round == 0 {
                    firsts.push((out, lanes));
                }
            }
        }
        // paper-fig15's rate: the median of all its rounds (the selection may name it twice).
        let paper: Vec<f64> = presets
            .iter()
            .zip(&walls)
            .filter(|(p, _)| **p == "paper-fig15")
            .flat_map(|(_, w)| w.iter().map(|w| samples as f64 / w))
            .collect();
        let paper_rate = (!paper.is_empty()).then(|| median(&paper));
        for (((preset, params), reference), ((out, lanes), rounds)) in presets
            .iter()
            .zip(&batches)
            .zip(&references)
            .zip(firsts.into_iter().zip(&walls))
        {
            let wall = median(rounds);
            let k = reference.len();
            let train = scenario(preset)?.resolve()?;
            let acc = crate::accuracy::compare(Some(&train), &params[..k], reference, &out[..k]);
            let steps: u64 = out.iter().map(|o| o.steps).sum();
            let failed = out.iter().filter(|o| o.status != Status::Ok).count();
            let rate = steps as f64 / wall;
            rates.insert((b.name(), *preset), rate);
            all_steps += steps as f64;
            all_wall += wall;
            let mut r = json!({
                "preset": preset,
                "samples": samples,
                "steps": steps,
                "wall_s": wall,
                "steps_per_s": rate,
                "startups_per_s": samples as f64 / wall,
                "wall_s_rounds": rounds,
                "failed": failed,
                "accuracy": accuracy_summary(&acc),
            });
            if let Some(p) = paper_rate {
                r["share_of_paper_fig15"] = json!(samples as f64 / wall / p);
            }
            if let Some((useful, dispatched)) = lanes.filter(|l| l.1 > 0) {
                r["lane_utilisation"] = json!(useful as f64 / dispatched as f64);
            }
            if b.name() == "gpu" {
                let flops = flops_per_step(params);
                r["flops_per_step"] = json!(flops);
                r["flop_per_s"] = json!(flops * rate);
                if let Some((peak, how)) = fp32_peak(&b.describe()) {
                    r["fp32_peak_flop_per_s"] = json!(peak);
                    r["fp32_peak_basis"] = json!(how);
                    r["pct_of_fp32_peak"] = json!(100.0 * flops * rate / peak);
                }
            }
            results.push(r);
        }
        per_backend.push(json!({
            "backend": b.name(),
            "describe": b.describe(),
            "samples": samples * presets.len(),
            "wall_s": all_wall,
            "steps_per_s": all_steps / all_wall,
            "results": results,
        }));
    }
    let mut ratios = serde_json::Map::new();
    let mut cpu_over_scalar = serde_json::Map::new();
    for &preset in &presets {
        if let (Some(g), Some(c)) = (rates.get(&("gpu", preset)), rates.get(&("cpu", preset))) {
            ratios.insert(preset.to_string(), json!(g / c));
        }
        let scalar = rates.get(&("cpu-scalar", preset));
        if let (Some(c), Some(s)) = (rates.get(&("cpu", preset)), scalar) {
            cpu_over_scalar.insert(preset.to_string(), json!(c / s));
        }
    }
    Ok(json!({
        "threads": rayon::current_num_threads(),
        "samples": samples,
        "jitter": jitter,
        "seed": seed,
        "backends": per_backend,
        "step_control": selection.step_control,
        "integrator": selection.integrator,
        "dt_s": selection.dt_s,
        "gpu_over_cpu": ratios,
        "cpu_over_cpu_scalar": cpu_over_scalar,
    }))
}

/// The median of `x` (the mean of the middle two for an even count); `x` not empty.
fn median(x: &[f64]) -> f64 {
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The bench's rounds: 1 to 100; the error names the field.
pub fn check_rounds(rounds: usize) -> Result<()> {
    if !(1..=100).contains(&rounds) {
        return Err(crate::error::invalid("rounds", rounds, "1 to 100"));
    }
    Ok(())
}

/// The range of a jittered batch: 1 to 1e7 samples, a relative jitter in [0, 0.5); errors
/// name the field.
pub fn check_batch(samples: usize, jitter: f64) -> Result<()> {
    if samples == 0 || samples > 10_000_000 {
        return Err(crate::error::invalid("samples", samples, "1 to 1e7"));
    }
    if !(jitter.is_finite() && (0.0..0.5).contains(&jitter)) {
        return Err(crate::error::invalid("jitter", jitter, "[0, 0.5)"));
    }
    Ok(())
}

/// The reference a cross-check compares a backend with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Against {
    /// The CPU f64 path with the scenario's own steps, under the cross-check tolerances
    /// (SPEC.md section 6; 1e-6 for the GPU in f64).
    Cpu,
    /// The CPU f64 path by Newmark at a fixed fine step ([`crate::accuracy::reference`]:
    /// 0.0625 ms, or an eighth of the scenario's step per solve where smaller), under the
    /// accuracy targets (SPEC.md 4.1).
    Fine,
}

impl crate::error::Named for Against {
    const FIELD: &'static str = "against";
    const VALUES: &'static [(Self, &'static str, &'static str)] = &[
        (
            Against::Cpu,
            "cpu",
            "The CPU f64 path with the scenario's own steps (cross-check tolerances)",
        ),
        (
            Against::Fine,
            "fine",
            "The CPU f64 path by Newmark at a fixed fine step: 0.0625 ms, or an eighth of the \
             scenario's step per solve where smaller (accuracy targets)",
        ),
    ];
}

impl Against {
    /// What the report is against, in words.
    pub fn describe(self) -> &'static str {
        match self {
            Against::Cpu => "the CPU f64 reference",
            Against::Fine => {
                "the CPU f64 reference by Newmark at a fixed fine step (0.0625 ms, or an eighth \
                 of the scenario's step per solve)"
            }
        }
    }
}

/// Wall times of a cross-check [s].
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Walls {
    /// The reference run.
    pub reference: f64,
    /// The backend's run.
    pub backend: f64,
}

/// A cross-check of a backend on a jittered batch: what `torsim crosscheck --json` prints and
/// the Python package's `crosscheck` returns.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Crosscheck {
    /// Scenario name.
    pub scenario: String,
    /// The backend's name (`gpu`, `gpu-f64`, `cpu-f32`, ...).
    pub backend: String,
    /// The backend in words (adapter, threads).
    pub adapter: String,
    /// Samples, jitter and seed of the batch ([`jittered_trains`]).
    pub samples: usize,
    /// Relative jitter half-width.
    pub jitter: f64,
    /// Seed of the jitter.
    pub seed: u64,
    /// The reference.
    pub against: Against,
    /// Wall times.
    pub wall_s: Walls,
    /// The comparison, metric by metric.
    pub report: crate::crosscheck::Report,
}

/// Runs the jittered batch of `base` (`samples`, `jitter`, `seed`) on `b` and on the CPU f64
/// reference `against`, and compares them: against [`Against::Cpu`] under the cross-check
/// tolerances (1e-6 relative and 1e-6 s for the GPU in f64, whose only difference from the
/// reference is the implementation), against [`Against::Fine`] under the accuracy targets.
pub fn crosscheck(
    base: &Scenario,
    (samples, jitter, seed): (usize, f64, u64),
    b: &dyn Backend,
    against: Against,
) -> Result<Crosscheck> {
    check_batch(samples, jitter)?;
    let trains = jittered_trains(base, samples, jitter, seed)?;
    let params: Vec<SolverParams<f64>> = trains.iter().map(SolverParams::from_train).collect();
    let (other, wall_other) = timed_run(b, &params, b.name())?;
    let nominal = base.resolve()?;
    let (report, wall_ref) = match against {
        Against::Fine => {
            let ref_params: Vec<SolverParams<f64>> =
                params.iter().map(crate::accuracy::reference).collect();
            let (reference, wall_ref) = timed_run(&CpuF64, &ref_params, "cpu fine")?;
            let r = crate::accuracy::compare(Some(&nominal), &params, &reference, &other);
            (r, wall_ref)
        }
        Against::Cpu => {
            let (reference, wall_ref) = timed_run(&CpuF64, &params, "cpu")?;
            let ill = crate::crosscheck::probe_all_train(
                Some(&nominal),
                &params,
                &reference,
                &other,
                5e-3,
            );
            let mut r = crate::crosscheck::compare_train(Some(&nominal), &reference, &other, &ill);
            if b.name() == GPU_F64 {
                r = crate::crosscheck::with_tolerance(r, 1e-6);
            }
            (r, wall_ref)
        }
    };
    Ok(Crosscheck {
        scenario: base.name.clone(),
        backend: b.name().to_string(),
        adapter: b.describe(),
        samples,
        jitter,
        seed,
        against,
        wall_s: Walls {
            reference: wall_ref,
            backend: wall_other,
        },
        report,
    })
}
