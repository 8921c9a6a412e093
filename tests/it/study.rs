//! Monte-Carlo studies: sampler marginals (Kolmogorov-Smirnov against statrs' distributions),
//! LHS stratification, Sobol against the crate, per-index reproducibility, shard + merge and
//! resume against a single uninterrupted run, the Parquet round trip and schema, the coverage
//! of the exceedance interval, and the bad-input table of `[[study.vary]]`.

use polars_core::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use statrs::distribution::{ContinuousCDF, LogNormal, Normal, Triangular, Uniform};
use std::path::{Path, PathBuf};
use std::process::Command;
use torsim::backend::CpuF64;
use torsim::scenario::Scenario;
use torsim::study::stats::{clopper_pearson, quantile_ci_ranks};
use torsim::study::table::read_parquet;
use torsim::study::{merge, run, run_indices, RunOptions, Shard, Study};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("torsim-study-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const MARGINALS: &str = r#"
[study]
samples = 10000
seed = 7
sampler = "random"
[[study.vary]]
key = "train.motor_inertia_kgm2"
dist = "normal"
rel_sd = 0.03
[[study.vary]]
key = "train.compressor_inertia_kgm2"
dist = "lognormal"
rel_sd = 0.1
[[study.vary]]
key = "coupling.rubber_stiffness_scale"
dist = "uniform"
lo = 0.85
hi = 1.15
[[study.vary]]
key = "coupling.dynamic_magnifier"
dist = "truncnormal"
sd = 0.5
lo = 2.0
hi = 3.2
[[study.vary]]
key = "absorber.stiffness_scale"
dist = "triangular"
lo = 0.9
mode = 1.05
hi = 1.1
[absorber]
placement = "dual"
"#;

/// Kolmogorov-Smirnov statistic of `x` against `cdf`.
fn ks(mut x: Vec<f64>, cdf: impl Fn(f64) -> f64) -> f64 {
    x.sort_by(f64::total_cmp);
    let n = x.len() as f64;
    x.iter()
        .enumerate()
        .map(|(i, &v)| {
            let f = cdf(v);
            (f - i as f64 / n).abs().max(((i + 1) as f64 / n - f).abs())
        })
        .fold(0.0, f64::max)
}

#[test]
fn sampler_marginals_pass_kolmogorov_smirnov() {
    // Critical value at alpha = 0.001: 1.949 / sqrt(n) (asymptotic Kolmogorov distribution).
    let s = Scenario::from_toml_str(MARGINALS, "marginals").unwrap();
    for sampler in ["random", "lhs", "sobol"] {
        let text = MARGINALS.replace("sampler = \"random\"", &format!("sampler = \"{sampler}\""));
        let st = Study::new(&Scenario::from_toml_str(&text, "m").unwrap(), None).unwrap();
        let n = st.samples as usize;
        let crit = 1.949 / (n as f64).sqrt();
        let cols: Vec<Vec<f64>> = (0..5)
            .map(|j| (0..n as u64).map(|i| st.values(i)[j]).collect())
            .collect();
        let (m1, m2) = (
            s.train.motor_inertia_kgm2.unwrap(),
            s.train.compressor_inertia_kgm2.unwrap(),
        );
        let normal = Normal::new(m1, 0.03 * m1).unwrap();
        // Log-normal with arithmetic mean m2 and coefficient of variation 0.1.
        let s2 = (1.0f64 + 0.01).ln();
        let logn = LogNormal::new(m2.ln() - 0.5 * s2, s2.sqrt()).unwrap();
        let unif = Uniform::new(0.85, 1.15).unwrap();
        let parent = Normal::new(2.5, 0.5).unwrap();
        let (pa, pb) = (parent.cdf(2.0), parent.cdf(3.2));
        let tri = Triangular::new(0.9, 1.1, 1.05).unwrap();
        let d = [
            ks(cols[0].clone(), |x| normal.cdf(x)),
            ks(cols[1].clone(), |x| logn.cdf(x)),
            ks(cols[2].clone(), |x| unif.cdf(x)),
            ks(cols[3].clone(), |x| {
                ((parent.cdf(x) - pa) / (pb - pa)).clamp(0.0, 1.0)
            }),
            ks(cols[4].clone(), |x| tri.cdf(x)),
        ];
        for (j, dj) in d.iter().enumerate() {
            assert!(
                *dj < crit,
                "{sampler}: entry {j}: KS D = {dj:.5} >= {crit:.5}"
            );
        }
        // Truncation holds exactly.
        assert!(cols[3].iter().all(|x| (2.0..=3.2).contains(x)));
    }
}

#[test]
fn lhs_is_exactly_stratified() {
    let text = MARGINALS
        .replace("sampler = \"random\"", "sampler = \"lhs\"")
        .replace("samples = 10000", "samples = 997");
    let st = Study::new(&Scenario::from_toml_str(&text, "m").unwrap(), None).unwrap();
    let n = st.samples;
    for d in 0..5 {
        let mut hit = vec![0u32; n as usize];
        for i in 0..n {
            let u = st.unit(i)[d];
            hit[(u * n as f64).floor() as usize] += 1;
        }
        assert!(
            hit.iter().all(|&h| h == 1),
            "dimension {d}: a stratum holds {:?} samples",
            hit.iter().max()
        );
    }
}

#[test]
fn sobol_matches_the_crate_and_stratifies_power_of_two_prefixes() {
    let text = MARGINALS.replace("sampler = \"random\"", "sampler = \"sobol\"");
    let st = Study::new(&Scenario::from_toml_str(&text, "m").unwrap(), None).unwrap();
    let seed = torsim::study::sampler::mix(7, 0) as u32;
    for i in 0..16u64 {
        let u = st.unit(i);
        for (d, &ud) in u.iter().enumerate() {
            assert_eq!(ud, sobol_burley::sample(i as u32, d as u32, seed) as f64);
        }
    }
    // An Owen-scrambled Sobol sequence puts exactly one of its first 2^k points in each
    // interval [j / 2^k, (j + 1) / 2^k) of every dimension.
    for k in [4u32, 8, 10] {
        let m = 1u64 << k;
        for d in 0..5 {
            let mut hit = vec![0u32; m as usize];
            for i in 0..m {
                hit[(st.unit(i)[d] * m as f64) as usize] += 1;
            }
            assert!(hit.iter().all(|&h| h == 1), "k {k}, dimension {d}");
        }
    }
}

#[test]
fn rank_correlation_is_reached() {
    let text = format!(
        "{MARGINALS}\n[[study.correlate]]\nkeys = [\"coupling.rubber_stiffness_scale\", \"coupling.dynamic_magnifier\"]\nrank = -0.5\n"
    )
    .replace("samples = 10000", "samples = 4000");
    let st = Study::new(&Scenario::from_toml_str(&text, "m").unwrap(), None).unwrap();
    let n = st.samples as usize;
    let rank = |j: usize| -> Vec<f64> {
        let x: Vec<f64> = (0..n as u64).map(|i| st.values(i)[j]).collect();
        let mut idx: Vec<usize> = (0..n).collect();
        idx.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
        let mut r = vec![0.0; n];
        for (k, &i) in idx.iter().enumerate() {
            r[i] = k as f64;
        }
        r
    };
    let (a, b) = (rank(2), rank(3));
    let mean = (n as f64 - 1.0) / 2.0;
    let cov: f64 = a.iter().zip(&b).map(|(x, y)| (x - mean) * (y - mean)).sum();
    let var: f64 = a.iter().map(|x| (x - mean).powi(2)).sum();
    let rho = cov / var;
    // Sampling sd of Spearman's rho at n = 4000 is about (1 - rho^2) / sqrt(n) = 0.012.
    assert!((rho + 0.5).abs() < 0.05, "Spearman rho = {rho:.4}");
}

const SMALL: &str = r#"
name = "small-study"
[coupling]
rubber = "linear"
rubber_stiffness_nm_per_rad = 0.987e6
[absorber]
placement = "dual"
[simulation]
t_end_s = 6.0
dt_s = 1e-3
[limits]
coupling_peak_torque_pct = 105.0
pp_deflection_deg = 0.8
[study]
samples = 150
seed = 3
sampler = "sobol"
[[study.vary]]
key = "train.motor_inertia_kgm2"
dist = "normal"
rel_sd = 0.03
[[study.vary]]
key = "coupling.rubber_stiffness_scale"
dist = "uniform"
rel_lo = 0.85
rel_hi = 1.15
[[study.vary]]
key = "absorber.compressor.stiffness_scale"
dist = "triangular"
rel_lo = 0.9
rel_hi = 1.1
"#;

fn small() -> Study {
    Study::new(&Scenario::from_toml_str(SMALL, "small").unwrap(), None).unwrap()
}

fn opts(out: &Path, shard: Shard, chunk: u64) -> RunOptions {
    RunOptions {
        out: out.to_path_buf(),
        shard,
        chunk,
        resume: false,
        stop_after_chunks: None,
        progress: false,
    }
}

fn frame(dir: &Path, file: &str) -> DataFrame {
    read_parquet(&dir.join(file), None).unwrap()
}

fn same_frames(a: &Path, b: &Path) {
    for f in ["samples.parquet", "summary.parquet", "exceedance.parquet"] {
        let (x, y) = (frame(a, f), frame(b, f));
        assert!(
            x.equals_missing(&y),
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

#[test]
fn shards_merged_equal_a_single_run() {
    let st = small();
    let root = scratch("shards");
    let single = root.join("single");
    run(&st, &CpuF64, &opts(&single, Shard::ALL, 32)).unwrap();
    let mut dirs = vec![];
    for i in 0..3 {
        let d = root.join(format!("shard{i}"));
        run(&st, &CpuF64, &opts(&d, Shard { index: i, count: 3 }, 32)).unwrap();
        dirs.push(d);
    }
    let merged = root.join("merged");
    merge(&dirs, &merged, 32).unwrap();
    same_frames(&single, &merged);
    // The typed manifest of a run and of a merge reads back to the JSON it was written as
    // (every key, in the same order; compared as parsed JSON, since serde_json's default float
    // parser may move a timing's last digit).
    for d in [&single, &merged] {
        let path = d.join("manifest.json");
        let text = std::fs::read_to_string(&path).unwrap();
        let m = torsim::study::Manifest::read(&path).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(
            serde_json::to_string_pretty(&m.to_json()).unwrap(),
            serde_json::to_string_pretty(&v).unwrap()
        );
    }
    // A missing shard is refused, naming the gap.
    let err = merge(&dirs[..2], &root.join("bad"), 32)
        .unwrap_err()
        .to_string();
    assert!(err.contains("exactly once"), "{err}");
    // Indices [k, k + m) regenerated alone equal the study's rows.
    let rows = run_indices(&st, 40..47, &CpuF64, &mut |_| {}).unwrap();
    let df = frame(&single, "samples.parquet");
    let col = df
        .column("max_coupling_torque_pct")
        .unwrap()
        .f64()
        .unwrap()
        .clone();
    let inp = df
        .column("train.motor_inertia_kgm2")
        .unwrap()
        .f64()
        .unwrap()
        .clone();
    for r in &rows {
        let i = r.index as usize;
        assert_eq!(
            col.get(i),
            Some(r.outcome.as_ref().unwrap().metrics.max_coupling_torque_pct)
        );
        assert_eq!(inp.get(i), Some(r.values[0]));
    }
}

#[test]
fn resume_after_a_kill_equals_an_uninterrupted_run() {
    let st = small();
    let root = scratch("resume");
    let whole = root.join("whole");
    run(&st, &CpuF64, &opts(&whole, Shard::ALL, 40)).unwrap();
    let part = root.join("part");
    let mut o = opts(&part, Shard::ALL, 40);
    o.stop_after_chunks = Some(2);
    assert!(run(&st, &CpuF64, &o).is_err());
    assert!(!part.join("manifest.json").exists());
    // Without --resume the started folder is refused and left as it is.
    o.stop_after_chunks = None;
    let err = run(&st, &CpuF64, &o).unwrap_err().to_string();
    assert!(err.contains("--resume"), "{err}");
    // Corrupt the second completed chunk: resume must recompute it, not use it.
    let chunk = part.join("chunks").join("chunk-000000000040.parquet");
    let mut bytes = std::fs::read(&chunk).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xff;
    std::fs::write(&chunk, &bytes).unwrap();
    o.resume = true;
    let r = run(&st, &CpuF64, &o).unwrap();
    assert_eq!(
        r.manifest.chunks.unwrap().resumed,
        1,
        "one intact chunk reused"
    );
    assert_eq!(
        r.manifest.chunks.unwrap().computed_now,
        3,
        "the corrupt one and two missing recomputed"
    );
    same_frames(&whole, &part);
    for f in ["samples.parquet", "summary.parquet", "exceedance.parquet"] {
        assert_eq!(
            r.manifest.files[f],
            torsim::study::sha256_hex(&std::fs::read(whole.join(f)).unwrap()),
            "{f} bytes"
        );
    }
    // A resume of a finished study checks it and reports it complete.
    assert!(run(&st, &CpuF64, &o).unwrap().already_complete);
}

#[test]
fn parquet_round_trip_has_the_documented_schema() {
    let st = small();
    let dir = scratch("schema");
    let r = run(&st, &CpuF64, &opts(&dir, Shard::ALL, 64)).unwrap();
    let df = frame(&dir, "samples.parquet");
    assert_eq!(df.height(), 150);
    let schema = df.schema();
    let want: &[(&str, DataType)] = &[
        ("sample_index", DataType::UInt64),
        ("train.motor_inertia_kgm2", DataType::Float64),
        ("coupling.rubber_stiffness_scale", DataType::Float64),
        ("absorber.compressor.stiffness_scale", DataType::Float64),
        ("max_pp_deflection_deg", DataType::Float64),
        ("max_coupling_torque_pct", DataType::Float64),
        ("t_pullin_s", DataType::Float64),
        ("reached_pullin", DataType::Boolean),
        ("max_absorber_deflection_deg_motor", DataType::Float64),
        ("fatigue_damage", DataType::Float64),
        ("left_fit_range", DataType::Boolean),
        ("status", DataType::String),
        ("steps", DataType::UInt64),
        ("rejected_steps", DataType::UInt64),
        ("newton_iters_max", DataType::UInt32),
        ("nat_freq_1_hz", DataType::Float64),
        ("min_separation_margin_pct", DataType::Float64),
        ("separation_violation", DataType::Boolean),
        // SPEC 8.4: per element (the shorthand's one `coupling`) and per ring.
        ("elem_coupling_max_torque_pct", DataType::Float64),
        ("elem_coupling_max_torque_nm", DataType::Float64),
        ("ring_compressor_ring_max_deflection_deg", DataType::Float64),
    ];
    for (name, dt) in want {
        assert_eq!(schema.get(name), Some(dt), "column {name}");
    }
    // index, 3 inputs, 15 section 5 metrics, 8 of the coupling element (6 torques and twists,
    // the steady torque, the largest rainflow amplitude of the main coupling), 1 per ring (2),
    // status, steps, rejected steps and Newton count, 3 natural frequencies, the separation
    // margin and flag.
    assert_eq!(schema.len(), 1 + 3 + 15 + 8 + 2 + 1 + 3 + 3 + 2);
    // The main coupling's element columns are its section 5 metrics.
    let a = df
        .column("elem_coupling_max_torque_pct")
        .unwrap()
        .f64()
        .unwrap()
        .clone();
    let b = df
        .column("max_coupling_torque_pct")
        .unwrap()
        .f64()
        .unwrap()
        .clone();
    assert!((0..a.len()).all(|i| a.get(i) == b.get(i)));
    // Values read back equal the in-memory rows (a second, independent run of the same indices).
    let rows = run_indices(&st, 0..150, &CpuF64, &mut |_| {}).unwrap();
    let col = df
        .column("max_pp_deflection_deg")
        .unwrap()
        .f64()
        .unwrap()
        .clone();
    let t = df.column("t_pullin_s").unwrap().f64().unwrap().clone();
    for r in &rows {
        let m = r.outcome.as_ref().unwrap().metrics;
        assert_eq!(col.get(r.index as usize), Some(m.max_pp_deflection_deg));
        assert_eq!(t.get(r.index as usize), m.t_pullin_s);
    }
    // The summary's median is the type-7 median of the column, recomputed here.
    let mut x: Vec<f64> = col.iter().flatten().collect();
    x.sort_by(f64::total_cmp);
    let med = 0.5 * (x[74] + x[75]);
    let s = frame(&dir, "summary.parquet");
    let names = s.column("quantity").unwrap().str().unwrap().clone();
    let k = names
        .iter()
        .position(|n| n == Some("max_pp_deflection_deg"))
        .unwrap();
    assert_eq!(s.column("p50").unwrap().f64().unwrap().get(k), Some(med));
    // The exceedance count is the count of the column above the limit.
    let e = frame(&dir, "exceedance.parquet");
    let k_pp = x.iter().filter(|&&v| v > 0.8).count() as u64;
    let limits = e.column("limit_name").unwrap().str().unwrap().clone();
    let row = limits
        .iter()
        .position(|n| n == Some("pp_deflection_deg"))
        .unwrap();
    assert_eq!(
        e.column("exceedances").unwrap().u64().unwrap().get(row),
        Some(k_pp)
    );
    assert!(r.manifest.files.contains_key("samples.parquet"));
}

#[test]
fn failed_samples_keep_their_rows_and_are_excluded() {
    // One Newton iteration with the default tolerance cannot converge on the first step.
    let text = SMALL
        .replace("[simulation]", "[simulation]\nnewton_max_iterations = 1")
        .replace("samples = 150", "samples = 20");
    let st = Study::new(&Scenario::from_toml_str(&text, "fail").unwrap(), None).unwrap();
    let dir = scratch("fail");
    let r = run(&st, &CpuF64, &opts(&dir, Shard::ALL, 64)).unwrap();
    let df = frame(&dir, "samples.parquet");
    assert_eq!(df.height(), 20);
    let status = df.column("status").unwrap().str().unwrap().clone();
    assert!(status.iter().all(|s| s == Some("newton_not_converged")));
    assert_eq!(r.manifest.excluded, 20);
    let (_, s, excluded) = r
        .summaries
        .iter()
        .find(|s| s.0 == "max_coupling_torque_pct")
        .unwrap();
    assert_eq!((s.count, *excluded), (0, 20));
}

#[test]
fn clopper_pearson_covers_at_its_nominal_level() {
    // Exact coverage of the Clopper-Pearson 95 % interval is >= 0.95 for every (n, p); 4000
    // simulated binomial experiments per case estimate it to +-0.0035 (1 sd), so >= 0.94 holds.
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for (n, p) in [(50u64, 0.02), (200, 0.1), (1000, 0.005), (30, 0.5)] {
        let reps = 4000;
        let mut covered = 0;
        for _ in 0..reps {
            let k = (0..n).filter(|_| rng.random::<f64>() < p).count() as u64;
            let (lo, hi) = clopper_pearson(k, n);
            if lo <= p && p <= hi {
                covered += 1;
            }
        }
        let c = covered as f64 / reps as f64;
        assert!(c >= 0.94, "n {n}, p {p}: coverage {c:.4}");
    }
    // Zero events: the upper bound is 1 - 0.025^(1/n) in closed form.
    let (lo, hi) = clopper_pearson(0, 100);
    assert_eq!(lo, 0.0);
    assert!((hi - (1.0 - 0.025f64.powf(0.01))).abs() < 1e-6, "{hi}");
}

#[test]
fn quantile_interval_ranks_match_direct_binomial_sums() {
    // Direct summation of the binomial pmf (a different algorithm from the regularised beta).
    for (n, p) in [(20u64, 0.5f64), (100, 0.05), (100, 0.95), (57, 0.3)] {
        let pmf = |k: u64| -> f64 {
            let lg = |x: f64| statrs::function::gamma::ln_gamma(x);
            (lg(n as f64 + 1.0) - lg(k as f64 + 1.0) - lg((n - k) as f64 + 1.0)
                + k as f64 * p.ln()
                + (n - k) as f64 * (1.0 - p).ln())
            .exp()
        };
        let cdf = |k: i64| -> f64 {
            (0..=k.max(-1)).map(|j| pmf(j as u64)).sum::<f64>() * (k >= 0) as u8 as f64
        };
        let (l, u) = quantile_ci_ranks(n, p);
        if let Some(l) = l {
            assert!(
                cdf(l as i64 - 1) <= 0.025 + 1e-12 && cdf(l as i64) > 0.025 - 1e-12,
                "n {n} p {p} l {l}"
            );
        }
        if let Some(u) = u {
            assert!(
                cdf(u as i64 - 1) >= 0.975 - 1e-12 && cdf(u as i64 - 2) < 0.975 + 1e-12,
                "n {n} p {p} u {u}"
            );
        }
    }
}

/// Bad `[[study.vary]]` entries: body appended to a minimal study, then message fragments.
const BAD: &[(&str, &[&str])] = &[
    (
        "key = \"train.motor_inertia_kgm2\"\ndist = \"normal\"\nsd = -3.0\n",
        &["study.vary[0].sd", "-3", "> 0"],
    ),
    (
        "key = \"coupling.rubber_stiffness_scale\"\ndist = \"uniform\"\nlo = 1.2\nhi = 0.8\n",
        &["study.vary[0].lo", "lo < hi"],
    ),
    (
        "key = \"train.motor_inertia\"\ndist = \"normal\"\nrel_sd = 0.03\n",
        &[
            "study.vary[0].key",
            "train.motor_inertia",
            "existing numeric",
        ],
    ),
    (
        "key = \"coupling.rubber\"\ndist = \"normal\"\nrel_sd = 0.03\n",
        &["study.vary[0].key", "coupling.rubber", "not a number"],
    ),
    (
        "key = \"motor.poles\"\ndist = \"uniform\"\nlo = 2.0\nhi = 6.0\n",
        &["study.vary[0].key", "motor.poles", "integer"],
    ),
    (
        "key = \"train.motor_inertia_kgm2\"\ndist = \"normal\"\nrel_sd = 0.3\n",
        &[
            "study.vary[0]",
            "normal",
            "low end",
            "truncnormal or lognormal",
        ],
    ),
    (
        "key = \"train.motor_inertia_kgm2\"\ndist = \"gamma\"\nrel_sd = 0.3\n",
        &["study.vary[0].dist", "gamma", "truncnormal"],
    ),
    (
        "key = \"train.motor_inertia_kgm2\"\ndist = \"uniform\"\nrel_lo = 0.9\n",
        &["study.vary[0].hi", "missing"],
    ),
    (
        "key = \"study.samples\"\ndist = \"uniform\"\nlo = 1.0\nhi = 2.0\n",
        &["study.vary[0].key", "study setting"],
    ),
    (
        "key = \"train.motor_inertia_kgm2\"\ndist = \"triangular\"\nlo = 100.0\nhi = 120.0\n",
        &["study.vary[0].mode", "139", "[100, 120]"],
    ),
];

#[test]
fn cli_bad_study_entries_exit_2_naming_the_entry() {
    let dir = scratch("bad");
    for (i, (body, fragments)) in BAD.iter().enumerate() {
        let path = dir.join(format!("bad{i}.toml"));
        std::fs::write(
            &path,
            format!("[study]\nsamples = 10\n[[study.vary]]\n{body}"),
        )
        .unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_torsim"))
            .args([
                "study",
                path.to_str().unwrap(),
                "--out",
                dir.join(format!("o{i}")).to_str().unwrap(),
                "--backend",
                "cpu",
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "case {i}: {err}");
        for f in *fragments {
            assert!(err.contains(f), "case {i}: `{f}` not in: {err}");
        }
        assert!(!dir.join(format!("o{i}")).join("manifest.json").exists());
    }
    let out = Command::new(env!("CARGO_BIN_EXE_torsim"))
        .args([
            "study",
            "paper-fig15-study",
            "--out",
            dir.join("s").to_str().unwrap(),
            "--shard",
            "3/3",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--shard"));
}

#[test]
fn cli_study_prints_the_headline_and_refuses_to_overwrite() {
    let dir = scratch("cli");
    let out_dir = dir.join("out");
    let args = [
        "study",
        "paper-fig15-study",
        "--out",
        out_dir.to_str().unwrap(),
        "--samples",
        "24",
        "--backend",
        "cpu",
    ];
    let out = Command::new(env!("CARGO_BIN_EXE_torsim"))
        .args(args)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in [
        "peak coupling torque",
        "median",
        "p99",
        "P(max_coupling_torque_pct > 130",
        "samples.parquet",
    ] {
        assert!(text.contains(f), "`{f}` not in: {text}");
    }
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("manifest.json")).unwrap())
            .unwrap();
    for k in [
        "torsim_version",
        "git_commit",
        "scenario_toml",
        "seed",
        "sampler",
        "samples",
        "shard",
        "backend",
        "adapter",
        "precision",
        "wall_s",
        "steps_per_s",
        "files",
    ] {
        assert!(manifest.get(k).is_some(), "manifest lacks {k}");
    }
    let before = std::fs::read(out_dir.join("samples.parquet")).unwrap();
    let again = Command::new(env!("CARGO_BIN_EXE_torsim"))
        .args(args)
        .output()
        .unwrap();
    assert_eq!(again.status.code(), Some(2));
    assert_eq!(
        std::fs::read(out_dir.join("samples.parquet")).unwrap(),
        before
    );
}

#[test]
fn type7_quantile_matches_numpy() {
    // numpy.quantile([1, 2, 3, 4, 10], [0.01, 0.5, 0.95]) = [1.04, 3.0, 8.8]
    use torsim::study::stats::quantile_sorted;
    let x = [1.0, 2.0, 3.0, 4.0, 10.0];
    assert!((quantile_sorted(&x, 0.01) - 1.04).abs() < 1e-12);
    assert_eq!(quantile_sorted(&x, 0.5), 3.0);
    assert!((quantile_sorted(&x, 0.95) - 8.8).abs() < 1e-12);
}

#[test]
fn sample_index_permutation_is_a_bijection() {
    use torsim::study::sampler::permute;
    for n in [1u64, 2, 3, 5, 17, 1000, 4097] {
        let mut seen = vec![false; n as usize];
        for i in 0..n {
            let j = permute(i, n, 42) as usize;
            assert!(!seen[j], "n {n}: {j} hit twice");
            seen[j] = true;
        }
    }
}
