//! Running a study in chunks (sharded, resumable), finalising its files, merging shards.

use super::folder::{
    Exceedance, EXCEEDANCE, HASHED_FILES, MANIFEST, PLAN, SAMPLES, STUDY_FILES, SUMMARY,
};
use super::manifest::{Chunks, Manifest, MergedFrom, Plan, RunPlan, ShardRange, Timing};
use super::stats::{clopper_pearson, summarize, Summary, QUANTILES};
use super::table::{
    column_f64, column_is, column_u64, parquet_rows, pq_err, read_parquet, read_parquet_slice,
    samples_frame, write_parquet, Columns, StreamWriter,
};
use super::{Study, SEPARATION_MARGIN_PCT};
use crate::backend::{Backend, Progress};
use crate::error::{invalid, Error, Result};
use crate::io::write_atomic;
use crate::scenario::Scenario;
use polars_core::prelude::*;
use serde_json::{json, Value};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Shard `index` of `count` (0-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// 0-based shard index.
    pub index: u64,
    /// Number of shards.
    pub count: u64,
}

impl Shard {
    /// The whole study.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N` (0 <= I < N).
    pub fn parse(s: &str) -> Result<Self> {
        let bad = || {
            invalid("--shard", s, "I/N with 0 <= I < N, e.g. 3/16 (0-based, as SLURM_ARRAY_TASK_ID with --array=0-15)")
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (i, n): (u64, u64) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if n == 0 || i >= n {
            return Err(bad());
        }
        Ok(Self { index: i, count: n })
    }

    /// The indices `[I N_s / N, (I + 1) N_s / N)` of `samples`.
    pub fn range(self, samples: u64) -> std::ops::Range<u64> {
        let at = |k: u64| ((k as u128 * samples as u128) / self.count as u128) as u64;
        at(self.index)..at(self.index + 1)
    }
}

/// How to run a study.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Output folder.
    pub out: PathBuf,
    /// Which shard.
    pub shard: Shard,
    /// Samples per chunk (and Parquet row group).
    pub chunk: u64,
    /// Continue from completed chunks.
    pub resume: bool,
    /// Test hook: stop (with an error) after computing this many chunks, as a kill would.
    pub stop_after_chunks: Option<usize>,
    /// Show the progress bar.
    pub progress: bool,
}

/// What a finished study reports.
#[derive(Clone, Debug)]
pub struct RunReport {
    /// The manifest written.
    pub manifest: Manifest,
    /// Per summarised column: name, summary, excluded rows.
    pub summaries: Vec<(String, Summary, u64)>,
    /// Exceedance rows.
    pub exceedance: Vec<Exceedance>,
    /// Whether the study was already complete (a `--resume` of a finished study).
    pub already_complete: bool,
    /// Whether a run ends at pull-in (the curves model; a motor modelled by its windings
    /// runs to `t_end` whatever happens, so missing pull-in misses no peak).
    pub ends_at_pullin: bool,
}

fn plan(study: &Study, o: &RunOptions, backend: &dyn Backend) -> RunPlan {
    RunPlan {
        scenario_sha256: study.scenario_sha256.clone(),
        seed: study.seed,
        sampler: study.sampler,
        samples: study.samples,
        shard: [o.shard.index, o.shard.count],
        chunk: o.chunk,
        backend: backend.name().into(),
        precision: backend.precision().into(),
    }
}

/// Where a finished folder's rows came from: the manifest keys beside those [`finalize`]
/// derives from the study and the files.
#[derive(Clone, Debug)]
pub struct Provenance {
    /// The run's plan, or the merge marker.
    pub plan: Plan,
    /// Backend name.
    pub backend: String,
    /// Backend description (the adapter).
    pub adapter: String,
    /// Backend precision.
    pub precision: String,
    /// The index range.
    pub shard: ShardRange,
    /// A run's chunks.
    pub chunks: Option<Chunks>,
    /// A merge's shard folders.
    pub merged_from: Option<Vec<MergedFrom>>,
    /// A merge's sum of the shards' wall times [s].
    pub wall_s_shards_sum: Option<f64>,
}

/// Checks that `dir` is a folder holding each of `files` (e.g. [`STUDY_FILES`]); the error
/// (bad input) says what it lacks: `DIR is not a torsim study folder: no manifest.json`.
pub fn check_study_folder(dir: &Path, files: &[&str]) -> Result<()> {
    let not = |what: &str| {
        Err(Error::BadInput(format!(
            "{} is not a torsim study folder: {what}",
            dir.display()
        )))
    };
    if !dir.exists() {
        return not("no such folder");
    }
    if !dir.is_dir() {
        return not("not a folder");
    }
    for f in files {
        if !dir.join(f).is_file() {
            return not(&format!("no {f}"));
        }
    }
    Ok(())
}

/// Reads a JSON file.
pub fn read_json(path: &Path) -> Result<Value> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.display().to_string(),
        cause: source,
    })?;
    serde_json::from_str(&text).map_err(|e| pq_err(path, e))
}

/// Writes `v` to `path` atomically: pretty JSON and a final newline.
pub(super) fn write_json(path: &Path, v: &Value) -> Result<()> {
    write_atomic(
        path,
        (serde_json::to_string_pretty(v).expect("json") + "\n").as_bytes(),
    )
}

/// Streaming SHA-256 of a file.
pub fn file_sha256(path: &Path) -> Result<String> {
    use std::io::Read;
    let mut f = std::fs::File::open(path).map_err(|source| Error::Io {
        path: path.display().to_string(),
        cause: source,
    })?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf).map_err(|source| Error::Io {
            path: path.display().to_string(),
            cause: source,
        })?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

fn chunk_paths(dir: &Path, first: u64) -> (PathBuf, PathBuf) {
    (
        dir.join(format!("chunk-{first:012}.parquet")),
        dir.join(format!("chunk-{first:012}.json")),
    )
}

/// A completed chunk is one whose sidecar names its range and whose file has that SHA-256 and
/// row count; anything else (missing, partial, corrupt) is recomputed.
fn chunk_valid(dir: &Path, first: u64, end: u64) -> bool {
    let (pq, side) = chunk_paths(dir, first);
    let Ok(meta) = read_json(&side) else {
        return false;
    };
    if meta["first"] != json!(first) || meta["end"] != json!(end) {
        return false;
    }
    match file_sha256(&pq) {
        Ok(h) if meta["sha256"] == json!(h) => {}
        _ => return false,
    }
    matches!(parquet_rows(&pq), Ok(r) if r as u64 == end - first)
}

fn git_commit() -> Option<&'static str> {
    option_env!("TORSIM_GIT_COMMIT").filter(|s| !s.is_empty())
}

/// Runs (or resumes) shard `o.shard` of `study` on `backend` and finalises its files.
pub fn run(study: &Study, backend: &dyn Backend, o: &RunOptions) -> Result<RunReport> {
    let t0 = Instant::now();
    backend.lane_stats();
    if o.chunk == 0 || o.chunk > 10_000_000 {
        return Err(invalid("--chunk", o.chunk, "1 to 1e7 samples"));
    }
    let dir = &o.out;
    let chunks = dir.join("chunks");
    let manifest_path = dir.join(MANIFEST);
    let plan_now = plan(study, o, backend);
    if manifest_path.exists() {
        if !o.resume {
            return Err(invalid(
                "--out",
                dir.display(),
                "a folder without a finished study (use --resume to check it, or a new --out)",
            ));
        }
        let m = Manifest::read(&manifest_path)?;
        if m.plan == Plan::Run(plan_now.clone()) && verify_files(dir, &m).is_ok() {
            return Ok(RunReport {
                manifest: m,
                summaries: vec![],
                exceedance: vec![],
                already_complete: true,
                ends_at_pullin: super::ends_at_pullin(&study.scenario),
            });
        }
        return Err(invalid(
            "--out",
            dir.display(),
            "the same study (its manifest.json describes a different study or its files changed)",
        ));
    }
    let plan_path = chunks.join(PLAN);
    if plan_path.exists() {
        if !o.resume {
            return Err(invalid(
                "--out",
                dir.display(),
                "a folder without a started study (it holds chunks: add --resume to continue)",
            ));
        }
        let old = read_json(&plan_path)?;
        let plan_now = plan_json(&plan_now);
        if old != plan_now {
            let field = [
                "scenario_sha256",
                "seed",
                "sampler",
                "samples",
                "shard",
                "chunk",
                "backend",
                "precision",
            ]
            .into_iter()
            .find(|k| old[*k] != plan_now[*k])
            .unwrap_or("plan");
            return Err(invalid(
                "--resume",
                field,
                &format!("the value of the interrupted run ({})", old[field]),
            ));
        }
    } else {
        std::fs::create_dir_all(&chunks).map_err(|source| Error::Io {
            path: chunks.display().to_string(),
            cause: source,
        })?;
        write_json(&plan_path, &plan_json(&plan_now))?;
    }

    let range = o.shard.range(study.samples);
    let mut grid: Vec<(u64, u64)> = Vec::new();
    let mut c = range.start / o.chunk;
    while c * o.chunk < range.end {
        let first = (c * o.chunk).max(range.start);
        let end = ((c + 1) * o.chunk).min(range.end);
        if first < end {
            grid.push((first, end));
        }
        c += 1;
    }
    let total = (range.end - range.start) as usize;
    let mut bar = o.progress.then(|| Progress::new(total, "study"));
    let (mut done, mut computed, mut reused) = (0usize, 0usize, 0usize);
    let (mut steps, mut integrate_s, mut write_s) = (0u64, 0.0f64, 0.0f64);
    let inputs = study.input_columns();
    for &(first, end) in &grid {
        if o.resume && chunk_valid(&chunks, first, end) {
            done += (end - first) as usize;
            reused += 1;
            if let Some(b) = bar.as_mut() {
                b.set(done);
            }
            continue;
        }
        if o.stop_after_chunks.is_some_and(|k| computed >= k) {
            return Err(Error::Numerical(format!(
                "stopped after {computed} chunks (test hook)"
            )));
        }
        let ti = Instant::now();
        let base = done;
        let rows = super::run_indices(study, first..end, backend, &mut |k| {
            if let Some(b) = bar.as_mut() {
                b.set(base + k);
            }
        })?;
        integrate_s += ti.elapsed().as_secs_f64();
        steps += rows
            .iter()
            .filter_map(|r| r.outcome.as_ref().map(|o| o.steps))
            .sum::<u64>();
        let tw = Instant::now();
        let mut df = samples_frame(study, &inputs, &rows)?;
        let (pq, side) = chunk_paths(&chunks, first);
        write_parquet(&pq, &mut df)?;
        write_json(
            &side,
            &json!({"first": first, "end": end, "rows": end - first, "sha256": file_sha256(&pq)?}),
        )?;
        write_s += tw.elapsed().as_secs_f64();
        done += (end - first) as usize;
        computed += 1;
        if let Some(b) = bar.as_mut() {
            b.set(done);
        }
    }
    if let Some(b) = bar {
        b.finish();
    }
    let tf = Instant::now();
    let frames = grid
        .iter()
        .map(|&(first, _)| read_parquet(&chunk_paths(&chunks, first).0, None));
    let mut report = finalize(
        dir,
        study,
        range.clone(),
        frames,
        Provenance {
            plan: Plan::Run(plan_now),
            backend: backend.name().into(),
            adapter: backend.describe(),
            precision: backend.precision().into(),
            shard: ShardRange {
                index: o.shard.index,
                count: o.shard.count,
                first: range.start,
                end: range.end,
            },
            chunks: Some(Chunks {
                size: o.chunk,
                count: grid.len() as u64,
                computed_now: computed as u64,
                resumed: reused as u64,
            }),
            merged_from: None,
            wall_s_shards_sum: None,
        },
    )?;
    let finalize_s = tf.elapsed().as_secs_f64();
    let wall = t0.elapsed().as_secs_f64();
    let m = &mut report.manifest;
    m.wall_s = Some(wall);
    m.timing_s = Some(Timing {
        integrate: integrate_s,
        write_chunks: write_s,
        finalize: finalize_s,
    });
    m.steps_computed_now = Some(steps);
    m.steps_per_s = Some(if integrate_s > 0.0 {
        steps as f64 / integrate_s
    } else {
        0.0
    });
    m.lane_utilisation = backend
        .lane_stats()
        .filter(|l| l.1 > 0)
        .map(|(useful, dispatched)| useful as f64 / dispatched as f64);
    m.write(&dir.join(MANIFEST))?;
    let _ = std::fs::remove_dir_all(&chunks);
    Ok(report)
}

fn plan_json(p: &RunPlan) -> Value {
    serde_json::to_value(p).expect("a plan is plain data")
}

fn verify_files(dir: &Path, m: &Manifest) -> Result<()> {
    if m.files.is_empty() {
        return Err(pq_err(&dir.join(MANIFEST), "no files"));
    }
    for (name, h) in &m.files {
        let got = file_sha256(&dir.join(name))?;
        if got != *h {
            return Err(pq_err(
                &dir.join(name),
                "SHA-256 differs from manifest.json",
            ));
        }
    }
    Ok(())
}

/// Writes `samples.parquet` from `frames` (which must hold the indices of `range` in order),
/// then `summary.parquet`, `exceedance.parquet` and `manifest.json` (with `from`'s keys).
pub fn finalize(
    dir: &Path,
    study: &Study,
    range: std::ops::Range<u64>,
    frames: impl Iterator<Item = Result<DataFrame>>,
    from: Provenance,
) -> Result<RunReport> {
    let samples_path = dir.join(SAMPLES);
    let mut w = StreamWriter::new(&samples_path)?;
    let mut next = range.start;
    let mut steps_total = 0u64;
    for df in frames {
        let df = df?;
        let idx = column_u64(&df, "sample_index")?;
        for v in &idx {
            if *v != Some(next) {
                return Err(pq_err(
                    &samples_path,
                    format!("sample index {v:?} where {next} was expected (missing or doubled)"),
                ));
            }
            next += 1;
        }
        steps_total += column_u64(&df, "steps")?.iter().flatten().sum::<u64>();
        w.write(&df)?;
    }
    if next != range.end {
        return Err(pq_err(
            &samples_path,
            format!("indices end at {next}, expected {}", range.end),
        ));
    }
    w.finish()?;

    // Summaries, one column at a time (memory: 8 bytes x samples).
    let ok: Vec<bool> = column_is(
        &read_parquet(&samples_path, Some(&["status"]))?,
        "status",
        "ok",
    )?;
    let n_bad = ok.iter().filter(|b| !**b).count() as u64;
    let inputs = study.input_columns();
    let mut columns: Vec<(String, &str)> = inputs.iter().map(|c| (c.clone(), "input")).collect();
    columns.extend(study.columns.iter().map(|c| (c.name.clone(), "metric")));
    for k in 0..study.n_modes {
        columns.push((format!("nat_freq_{}_hz", k + 1), "derived"));
    }
    for k in ["min_separation_margin_pct", "steps"] {
        columns.push((k.to_string(), "derived"));
    }
    let mut summaries = Vec::new();
    let mut cache: std::collections::HashMap<String, Vec<Option<f64>>> = Default::default();
    let wanted = [
        "max_coupling_torque_pct",
        "max_pp_deflection_deg",
        "max_absorber_deflection_deg_motor",
        "max_absorber_deflection_deg_compressor",
        "min_separation_margin_pct",
        "safe_starts",
        "fatigue_damage",
    ];
    for (name, kind) in &columns {
        let v = column_f64(&read_parquet(&samples_path, Some(&[name.as_str()]))?, name)?;
        let only_ok = *kind != "input";
        let mut x: Vec<f64> = v
            .iter()
            .zip(&ok)
            .filter(|(_, ok)| !only_ok || **ok)
            .filter_map(|(v, _)| v.filter(|x| x.is_finite()))
            .collect();
        let excluded = if only_ok { n_bad } else { 0 };
        summaries.push((name.clone(), summarize(&mut x), excluded));
        if wanted.contains(&name.as_str()) {
            cache.insert(name.clone(), v);
        }
    }
    let mut st = Columns::new(columns.len());
    st.push(
        "quantity",
        columns.iter().map(|c| c.0.as_str()).collect::<Vec<_>>(),
    )
    .push("kind", columns.iter().map(|c| c.1).collect::<Vec<_>>())
    .push(
        "count",
        summaries.iter().map(|s| s.1.count).collect::<Vec<u64>>(),
    )
    .push(
        "excluded",
        summaries.iter().map(|s| s.2).collect::<Vec<u64>>(),
    )
    .push(
        "mean",
        summaries.iter().map(|s| s.1.mean).collect::<Vec<f64>>(),
    )
    .push("sd", summaries.iter().map(|s| s.1.sd).collect::<Vec<f64>>())
    .push(
        "min",
        summaries.iter().map(|s| s.1.min).collect::<Vec<f64>>(),
    );
    for (q, (qname, _)) in QUANTILES.iter().enumerate() {
        st.push(
            qname,
            summaries
                .iter()
                .map(|s| s.1.quantiles[q].value)
                .collect::<Vec<f64>>(),
        );
        st.push(
            format!("{qname}_lo"),
            summaries
                .iter()
                .map(|s| s.1.quantiles[q].lo)
                .collect::<Vec<Option<f64>>>(),
        );
        st.push(
            format!("{qname}_hi"),
            summaries
                .iter()
                .map(|s| s.1.quantiles[q].hi)
                .collect::<Vec<Option<f64>>>(),
        );
    }
    st.push(
        "max",
        summaries.iter().map(|s| s.1.max).collect::<Vec<f64>>(),
    );
    st.write(&dir.join(SUMMARY))?;

    // Exceedance of each limit.
    let l = &study.limits;
    let mut ex = Vec::new();
    let mut count =
        |limit: &str, metric: &str, unit: &str, value: f64, xs: Vec<Option<f64>>, above: bool| {
            let (mut k, mut n) = (0u64, 0u64);
            for (x, ok) in xs.iter().zip(&ok) {
                if let (Some(x), true) = (x, *ok) {
                    n += 1;
                    if (above && *x > value) || (!above && *x < value) {
                        k += 1;
                    }
                }
            }
            let (lo, hi) = clopper_pearson(k, n);
            ex.push(Exceedance {
                limit: limit.into(),
                metric: metric.into(),
                limit_value: value,
                unit: unit.into(),
                exceedances: k,
                count: n,
                excluded: ok.len() as u64 - n,
                probability: if n > 0 { k as f64 / n as f64 } else { f64::NAN },
                probability_lo: lo,
                probability_hi: hi,
            });
        };
    if let Some(v) = l.coupling_peak_torque_pct {
        count(
            "coupling_peak_torque_pct",
            "max_coupling_torque_pct",
            "% rated torque",
            v,
            cache["max_coupling_torque_pct"].clone(),
            true,
        );
    }
    if let Some(v) = l.pp_deflection_deg {
        count(
            "pp_deflection_deg",
            "max_pp_deflection_deg",
            "deg",
            v,
            cache["max_pp_deflection_deg"].clone(),
            true,
        );
    }
    if let Some(v) = l.absorber_deflection_deg {
        let m = &cache["max_absorber_deflection_deg_motor"];
        let c = &cache["max_absorber_deflection_deg_compressor"];
        let both: Vec<Option<f64>> = m
            .iter()
            .zip(c)
            .map(|(a, b)| match (a, b) {
                (Some(a), Some(b)) => Some(a.max(*b)),
                (a, b) => a.or(*b),
            })
            .collect();
        count(
            "absorber_deflection_deg",
            "max_absorber_deflection_deg",
            "deg",
            v,
            both,
            true,
        );
    }
    for (limit, column, unit, value) in &l.named {
        let v = column_f64(
            &read_parquet(&samples_path, Some(&[column.as_str()]))?,
            column,
        )?;
        count(limit, column, unit, *value, v, true);
    }
    if let Some(req) = study.scenario.fatigue.required_starts {
        // A start that does no damage has infinite safe starts (null in the samples).
        let safe: Vec<Option<f64>> = cache["safe_starts"]
            .iter()
            .zip(&cache["fatigue_damage"])
            .map(|(s, d)| s.or(d.map(|_| f64::INFINITY)))
            .collect();
        count(
            "required_starts",
            "safe_starts",
            "starts (fatigue.required_starts, below is a shortfall)",
            req,
            safe,
            false,
        );
    }
    if l.separation_margin {
        count(
            "separation_margin",
            "min_separation_margin_pct",
            "% (API 617, below is a violation)",
            SEPARATION_MARGIN_PCT,
            cache["min_separation_margin_pct"].clone(),
            false,
        );
    }
    if let Some(need) = super::drive_margin_pct(&study.scenario) {
        // A drive's Campbell separation (issue 23): the smallest separation of any mode from
        // any component over the operating range, below the drive's required margin.
        let v = column_f64(
            &read_parquet(&samples_path, Some(&["drive_min_margin_pct"]))?,
            "drive_min_margin_pct",
        )?;
        count(
            "drive_separation_margin",
            "drive_min_margin_pct",
            "% (the drive's required margin, below is a violation)",
            need,
            v,
            false,
        );
    }
    Exceedance::write_rows(&dir.join(EXCEEDANCE), &ex)?;

    let mut files = std::collections::BTreeMap::new();
    for f in HASHED_FILES {
        files.insert(f.to_string(), file_sha256(&dir.join(f))?);
    }
    let manifest = Manifest {
        torsim_version: env!("CARGO_PKG_VERSION").into(),
        git_commit: git_commit().map(String::from),
        scenario_name: study.scenario.name.clone(),
        scenario_sha256: study.scenario_sha256.clone(),
        scenario_toml: toml::to_string(&study.scenario)
            .map_err(|e| Error::Numerical(e.to_string()))?,
        seed: study.seed,
        sampler: study.sampler,
        samples: study.samples,
        rows: range.end - range.start,
        excluded: n_bad,
        steps: steps_total,
        inputs: study.inputs.clone(),
        limits: study.limits.clone(),
        files,
        plan: from.plan,
        backend: from.backend,
        adapter: from.adapter,
        precision: from.precision,
        shard: from.shard,
        chunks: from.chunks,
        wall_s: None,
        timing_s: None,
        steps_computed_now: None,
        steps_per_s: None,
        lane_utilisation: None,
        merged_from: from.merged_from,
        wall_s_shards_sum: from.wall_s_shards_sum,
    };
    manifest.write(&dir.join(MANIFEST))?;
    Ok(RunReport {
        manifest,
        summaries,
        exceedance: ex,
        already_complete: false,
        ends_at_pullin: super::ends_at_pullin(&study.scenario),
    })
}

/// Merges shard folders into `out`: checks that their manifests describe the same study (same
/// scenario hash, seed, sampler, sample count, shard count, backend and precision) and that the
/// shards cover every index exactly once, then writes the files a single run writes.
pub fn merge(dirs: &[PathBuf], out: &Path, chunk: u64) -> Result<RunReport> {
    if dirs.is_empty() {
        return Err(invalid("merge", "no folders", "one or more shard folders"));
    }
    let mut shards: Vec<(u64, PathBuf, Manifest)> = Vec::new();
    for d in dirs {
        check_study_folder(d, &STUDY_FILES)?;
        let m = Manifest::read(&d.join(MANIFEST))?;
        verify_files(d, &m)?;
        shards.push((m.shard.index, d.clone(), m));
    }
    let first = shards[0].2.clone();
    // The keys every shard must share, as JSON (for the message).
    let shared = |m: &Manifest| {
        [
            ("scenario_sha256", json!(m.scenario_sha256)),
            ("seed", json!(m.seed)),
            ("sampler", json!(m.sampler)),
            ("samples", json!(m.samples)),
            ("backend", json!(m.backend)),
            ("precision", json!(m.precision)),
        ]
    };
    for (_, d, m) in &shards {
        for ((k, v), (_, want)) in shared(m).into_iter().zip(shared(&first)) {
            if v != want {
                return Err(invalid(
                    &format!("{}/manifest.json: {k}", d.display()),
                    &v,
                    &format!("the value of the other shards ({want})"),
                ));
            }
        }
        if m.shard.count != first.shard.count {
            return Err(invalid(
                &format!("{}/manifest.json: shard.count", d.display()),
                m.shard.count,
                &format!("{}", first.shard.count),
            ));
        }
    }
    let count = first.shard.count;
    shards.sort_by_key(|s| s.0);
    let got: Vec<u64> = shards.iter().map(|s| s.0).collect();
    let want: Vec<u64> = (0..count).collect();
    if got != want {
        return Err(invalid(
            "merge",
            format!("shards {got:?}"),
            &format!("each of the shards 0..{count} exactly once"),
        ));
    }
    let scenario = Scenario::from_toml_str(&first.scenario_toml, MANIFEST)?;
    let study = Study::new(&scenario, Some(first.samples))?;
    if study.scenario_sha256 != first.scenario_sha256 {
        return Err(invalid(
            "merge",
            "scenario_toml",
            "a scenario whose hash matches scenario_sha256",
        ));
    }
    if out.join(MANIFEST).exists() {
        return Err(invalid(
            "--out",
            out.display(),
            "a folder without a finished study",
        ));
    }
    std::fs::create_dir_all(out).map_err(|source| Error::Io {
        path: out.display().to_string(),
        cause: source,
    })?;
    let mut slices: Vec<(PathBuf, usize, usize)> = Vec::new();
    for (_, d, _) in &shards {
        let p = d.join(SAMPLES);
        let rows = parquet_rows(&p)?;
        let mut off = 0;
        while off < rows {
            let len = (chunk as usize).min(rows - off);
            slices.push((p.clone(), off, len));
            off += len;
        }
    }
    let frames = slices
        .iter()
        .map(|(p, off, len)| read_parquet_slice(p, *off, *len));
    let merged_from: Vec<MergedFrom> = shards
        .iter()
        .map(|(i, d, m)| MergedFrom {
            shard: *i,
            dir: d.display().to_string(),
            samples_sha256: m.files.get(SAMPLES).cloned(),
        })
        .collect();
    let wall: f64 = shards.iter().filter_map(|s| s.2.wall_s).sum();
    finalize(
        out,
        &study,
        0..study.samples,
        frames,
        Provenance {
            plan: Plan::Merged { merged: true },
            backend: first.backend,
            adapter: first.adapter,
            precision: first.precision,
            shard: ShardRange {
                index: 0,
                count: 1,
                first: 0,
                end: study.samples,
            },
            chunks: None,
            merged_from: Some(merged_from),
            wall_s_shards_sum: Some(wall),
        },
    )
}

/// The exceedance rows of a finished study folder (`exceedance.parquet`), in file order.
pub fn read_exceedance(dir: &Path) -> Result<Vec<Exceedance>> {
    super::folder::Folder::new(dir).exceedance()
}

impl RunReport {
    /// The report's warnings for the user: samples that did not reach pull-in by `t_end`
    /// (only where a run ends at pull-in: otherwise no peak is missed).
    pub fn warnings(&self) -> Vec<String> {
        self.pullin_warnings()
    }

    fn pullin_warnings(&self) -> Vec<String> {
        let reached = self.summaries.iter().find(|s| s.0 == "reached_pullin");
        match reached {
            Some((_, s, _)) if self.ends_at_pullin && s.count > 0 && s.mean < 1.0 => {
                vec![super::no_pullin_warning(&format!(
                    "{:.1} % of the samples",
                    (1.0 - s.mean) * 100.0
                ))]
            }
            _ => vec![],
        }
    }

    /// The report of a run into `dir` as `torsim study --json` prints it and `torsim.study`
    /// returns it: the folder, whether it was already complete, the manifest, the headline
    /// (median and p99 of the peak coupling torque), the exceedance rows (read back from
    /// `dir` for a study that was already complete), every column's summary, the warnings.
    pub fn to_json(&self, dir: &Path) -> Result<Value> {
        let q = |name: &str| self.summaries.iter().find(|s| s.0 == name);
        let head = q("max_coupling_torque_pct").map(
            |(_, s, _)| json!({"p50": s.quantiles[2], "p99": s.quantiles[4], "count": s.count}),
        );
        let summary: Vec<Value> = self
            .summaries
            .iter()
            .map(|(name, s, excluded)| json!({"column": name, "excluded": excluded, "summary": s}))
            .collect();
        Ok(json!({
            "out": dir.display().to_string(),
            "already_complete": self.already_complete,
            "manifest": self.manifest,
            "max_coupling_torque_pct": head,
            "exceedance": run_exceedance(self, dir)?,
            "summary": summary,
            "warnings": self.warnings(),
        }))
    }
}

/// The exceedance rows of a run of [`run`] into `dir`: the report's, or, for a study that was
/// already complete (its report carries none), `dir`'s `exceedance.parquet`.
pub fn run_exceedance(report: &RunReport, dir: &Path) -> Result<Vec<Exceedance>> {
    if report.already_complete {
        read_exceedance(dir)
    } else {
        Ok(report.exceedance.clone())
    }
}
