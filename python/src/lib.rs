//! `torsim._torsim`: the Rust half of the Python package `torsim` (the Python half,
//! `python/torsim/__init__.py`, converts tables and documents the API).
//!
//! Thin over the torsim library crate: every function here loads a scenario, calls the
//! library, and hands back JSON text or an in-memory Parquet buffer (tables cross the boundary
//! as Parquet: exact for every value and any column type, no Arrow dependency on either side).
//! Batches run on a worker thread with the GIL released; the calling thread waits in slices of
//! 20 ms and checks for signals between them, so Ctrl-C (`KeyboardInterrupt`) sets the batch's
//! cancel flag ([`torsim::cancel::with_cancel`]) and the batch stops at its next work unit.

use pyo3::create_exception;
use pyo3::exceptions::{PyKeyboardInterrupt, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use torsim::backend::{select, Choice};
use torsim::error::{Error, Named};
use torsim::gpu::Precision;
use torsim::scenario::Scenario;

create_exception!(
    _torsim,
    ScenarioError,
    PyValueError,
    "A scenario or input value torsim refuses: `key`, `value` and `allowed` say which, what it \
     was and what is allowed (the CLI's exit status 2)."
);
create_exception!(
    _torsim,
    TorsimError,
    PyRuntimeError,
    "A run-time failure of torsim (a numerical failure, a GPU fault)."
);

/// The library's error as a Python exception.
fn py_err(e: Error) -> PyErr {
    match e {
        Error::Invalid {
            key,
            value,
            allowed,
        } => {
            let msg = format!("invalid scenario value `{key}` = {value}: allowed {allowed}");
            let err = ScenarioError::new_err(msg);
            Python::attach(|py| {
                let v = err.value(py);
                let _ = v.setattr("key", key);
                let _ = v.setattr("value", value);
                let _ = v.setattr("allowed", allowed);
            });
            err
        }
        e @ (Error::Parse { .. } | Error::UnknownScenario(_) | Error::BadInput(_)) => {
            let err = ScenarioError::new_err(e.to_string());
            Python::attach(|py| {
                let v = err.value(py);
                let _ = v.setattr("key", py.None());
                let _ = v.setattr("value", py.None());
                let _ = v.setattr("allowed", py.None());
            });
            err
        }
        Error::Io { .. } => PyOSError::new_err(e.to_string()),
        Error::Cancelled => PyKeyboardInterrupt::new_err(e.to_string()),
        Error::Numerical(_) => TorsimError::new_err(e.to_string()),
    }
}

/// A scenario from the Python side's `(text, kind)`: kind `"any"` (a preset name, a path or
/// TOML text) or `"json"` (a dict, serialised).
fn load(scenario: &str, kind: &str) -> PyResult<Scenario> {
    match kind {
        "json" => torsim::api::scenario_from_json(scenario),
        _ => torsim::api::scenario_from_any(scenario),
    }
    .map_err(py_err)
}

fn choice(backend: &str) -> PyResult<Choice> {
    Choice::parse(backend).map_err(py_err)
}

fn precision(p: &str) -> PyResult<Precision> {
    Precision::parse(p).map_err(py_err)
}

/// Runs `f` on a worker thread with the GIL released, checking for signals every 20 ms; a
/// signal's exception (KeyboardInterrupt) cancels the batch, waits for it to stop, and is
/// raised.
fn interruptible<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce() -> torsim::error::Result<T> + Send,
{
    let flag = Arc::new(AtomicBool::new(false));
    std::thread::scope(|s| {
        let worker_flag = flag.clone();
        let h = s.spawn(move || torsim::cancel::with_cancel(&worker_flag, f));
        loop {
            py.detach(|| {
                let t0 = std::time::Instant::now();
                while !h.is_finished() && t0.elapsed() < std::time::Duration::from_millis(20) {
                    std::thread::sleep(std::time::Duration::from_millis(1));
                }
            });
            if h.is_finished() {
                break;
            }
            if let Err(e) = py.check_signals() {
                flag.store(true, Ordering::Relaxed);
                let _ = py.detach(|| h.join());
                return Err(e);
            }
        }
        match h.join() {
            Ok(r) => r.map_err(py_err),
            Err(_) => Err(TorsimError::new_err(
                "torsim panicked (a bug: please report it)",
            )),
        }
    })
}

/// `simulate(scenario, kind) -> str`: one start-up on the CPU f64 reference, as the JSON of
/// `torsim simulate --json`.
#[pyfunction]
fn simulate(py: Python<'_>, scenario: &str, kind: &str) -> PyResult<String> {
    let s = load(scenario, kind)?;
    interruptible(py, move || {
        let t = s.resolve()?;
        Ok(torsim::api::simulate_json(&t).to_string())
    })
}

/// `trace(scenario, kind, dt_s) -> (bytes, str)`: one start-up with its time history every
/// `dt_s` (rounded to whole steps of the scenario's `dt_s`) as a Parquet buffer, and the
/// result JSON.
#[pyfunction]
fn trace(py: Python<'_>, scenario: &str, kind: &str, dt_s: f64) -> PyResult<(Py<PyBytes>, String)> {
    let t = load(scenario, kind)?.resolve().map_err(py_err)?;
    let every = torsim::report::paper::trace_every(&t, dt_s).map_err(py_err)?;
    let (bytes, json) = interruptible(py, move || {
        let (json, columns, rows) = torsim::api::trace(&t, every);
        let bytes = torsim::study::table::f64_parquet_bytes(&columns, &rows)?;
        Ok((bytes, json.to_string()))
    })?;
    Ok((PyBytes::new(py, &bytes).unbind(), json))
}

/// `modes(scenario, kind) -> str`: the JSON of `torsim modes --json`.
#[pyfunction]
fn modes(scenario: &str, kind: &str) -> PyResult<String> {
    let t = load(scenario, kind)?.resolve().map_err(py_err)?;
    torsim::api::modes_json(&t)
        .map(|v| v.to_string())
        .map_err(py_err)
}

/// `campbell(scenario, kind) -> str`: the JSON of `torsim campbell --json`.
#[pyfunction]
fn campbell(scenario: &str, kind: &str) -> PyResult<String> {
    let t = load(scenario, kind)?.resolve().map_err(py_err)?;
    let (d, c) = torsim::api::campbell(&t).map_err(py_err)?;
    Ok(torsim::api::campbell_json(&t, d, &c).to_string())
}

/// `vibratory(scenario, kind, points) -> str`: the JSON of `torsim vibratory --json`.
#[pyfunction]
fn vibratory(scenario: &str, kind: &str, points: usize) -> PyResult<String> {
    let t = load(scenario, kind)?.resolve().map_err(py_err)?;
    let (d, s) = torsim::api::vibratory(&t, points).map_err(py_err)?;
    Ok(torsim::api::vibratory_json(&t, d, &s).to_string())
}

/// `motor(scenario, kind) -> str`: the JSON of `torsim motor --json`.
#[pyfunction]
fn motor(scenario: &str, kind: &str) -> PyResult<String> {
    let s = load(scenario, kind)?;
    let r = torsim::api::motor_report(&s).map_err(py_err)?;
    serde_json::to_string(&r).map_err(|e| TorsimError::new_err(e.to_string()))
}

/// `frf(scenario, kind, f_min_hz, f_max_hz, df_hz) -> str`: the JSON of `torsim frf --json`
/// (`f_max_hz` None: twice the line frequency).
#[pyfunction]
#[pyo3(signature = (scenario, kind, f_min_hz, f_max_hz, df_hz))]
fn frf(
    scenario: &str,
    kind: &str,
    f_min_hz: f64,
    f_max_hz: Option<f64>,
    df_hz: f64,
) -> PyResult<String> {
    let t = load(scenario, kind)?.resolve().map_err(py_err)?;
    let r = torsim::analysis::frf::report(&t, f_min_hz, f_max_hz, df_hz).map_err(py_err)?;
    serde_json::to_string(&r).map_err(|e| TorsimError::new_err(e.to_string()))
}

/// `crosscheck(scenario, kind, samples, jitter, seed, backend, precision, against) -> str`:
/// the JSON of `torsim crosscheck --json` (with the backend's notice under `notice`).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn crosscheck(
    py: Python<'_>,
    scenario: &str,
    kind: &str,
    samples: usize,
    jitter: f64,
    seed: u64,
    backend: &str,
    precision: &str,
    against: &str,
) -> PyResult<String> {
    let s = load(scenario, kind)?;
    let (c, p) = (choice(backend)?, self::precision(precision)?);
    let against = torsim::bench::Against::parse(against).map_err(py_err)?;
    torsim::bench::check_batch(samples, jitter).map_err(py_err)?;
    interruptible(py, move || {
        let (b, notice) = select(c, p)?;
        let r = torsim::bench::crosscheck(&s, (samples, jitter, seed), b.as_ref(), against)?;
        let mut v = serde_json::to_value(&r).map_err(|e| Error::Numerical(e.to_string()))?;
        v["notice"] = notice.into();
        Ok(v.to_string())
    })
}

/// `mistuning(scenario, kind, out, k_range, k_points, c_range, c_points, samples_per_cell,
/// rings, coupling_limit_pct, pp_limit_deg, backend, precision) -> (str, list)`: `torsim
/// mistuning` into folder `out`; the JSON it prints (`mistuning.json`) and its warnings.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (scenario, kind, out, k_range, k_points, c_range, c_points, samples_per_cell, rings, coupling_limit_pct, pp_limit_deg, backend, precision))]
fn mistuning(
    py: Python<'_>,
    scenario: &str,
    kind: &str,
    out: &str,
    k_range: (f64, f64),
    k_points: usize,
    c_range: (f64, f64),
    c_points: usize,
    samples_per_cell: u64,
    rings: &str,
    coupling_limit_pct: Option<f64>,
    pp_limit_deg: Option<f64>,
    backend: &str,
    precision: &str,
) -> PyResult<(String, Vec<String>)> {
    use torsim::risk::mistuning::{run_to_folder, set_limits, Options};
    let mut s = load(scenario, kind)?;
    let (c, p) = (choice(backend)?, self::precision(precision)?);
    let o = Options::grid(
        (k_range.0, k_range.1, k_points),
        (c_range.0, c_range.1, c_points),
        samples_per_cell,
    )
    .map_err(py_err)?
    .with_rings(rings);
    set_limits(&mut s, coupling_limit_pct, pp_limit_deg).map_err(py_err)?;
    let out = std::path::PathBuf::from(out);
    interruptible(py, move || {
        let (b, _) = select(c, p)?;
        let w = run_to_folder(&s, &o, b.as_ref(), &out, &mut |_| {})?;
        Ok((w.meta.to_string(), w.warnings))
    })
}

/// `fleet(file, out, backend, precision) -> str`: `torsim fleet FILE --out OUT`; the JSON it
/// prints.
#[pyfunction]
fn fleet(
    py: Python<'_>,
    file: &str,
    out: &str,
    backend: &str,
    precision: &str,
) -> PyResult<String> {
    let (c, p) = (choice(backend)?, self::precision(precision)?);
    let units = torsim::risk::fleet::read(std::path::Path::new(file)).map_err(py_err)?;
    let out = std::path::PathBuf::from(out);
    interruptible(py, move || {
        let (b, _) = select(c, p)?;
        let w = torsim::risk::fleet::run_to_folder(&units, b.as_ref(), &out, &mut |_| {})?;
        serde_json::to_string(&w).map_err(|e| Error::Numerical(e.to_string()))
    })
}

/// `folder_files() -> dict`: the file names of the folders torsim writes
/// (`torsim::study::folder`), by role, so that the Python readers spell none of them.
#[pyfunction]
fn folder_files() -> std::collections::HashMap<&'static str, &'static str> {
    use torsim::study::folder as f;
    [
        ("manifest", f::MANIFEST),
        ("samples", f::SAMPLES),
        ("summary", f::SUMMARY),
        ("exceedance", f::EXCEEDANCE),
        ("sensitivity", f::SENSITIVITY),
        ("fleet", f::FLEET),
        ("reliability", f::RELIABILITY),
        ("tune", f::TUNE),
    ]
    .into_iter()
    .collect()
}

/// `evaluate(scenario, kind, inputs, backend, precision, chunk, keep_invalid, progress) ->
/// (bytes, str)`: `torsim evaluate` on a design given as a Parquet buffer; the output table as
/// a Parquet buffer and the report JSON (with the backend's notice).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn evaluate(
    py: Python<'_>,
    scenario: &str,
    kind: &str,
    inputs: &[u8],
    backend: &str,
    precision: &str,
    chunk: usize,
    keep_invalid: bool,
    progress: bool,
) -> PyResult<(Py<PyBytes>, String)> {
    let s = load(scenario, kind)?;
    let (c, p) = (choice(backend)?, self::precision(precision)?);
    let inputs = inputs.to_vec();
    let (bytes, json) = interruptible(py, move || {
        // The backend starts only once every row is checked.
        let mut notice = String::new();
        let open = || {
            let (b, n) = select(c, p)?;
            notice = n;
            Ok(b)
        };
        let (bytes, report) = torsim::study::evaluate::evaluate_bytes(
            &s,
            &inputs,
            open,
            chunk,
            keep_invalid,
            progress,
        )?;
        let mut v = serde_json::to_value(&report).map_err(|e| Error::Numerical(e.to_string()))?;
        v["notice"] = notice.into();
        Ok((bytes, v.to_string()))
    })?;
    Ok((PyBytes::new(py, &bytes).unbind(), json))
}

/// `study(scenario, kind, out, samples, backend, precision, chunk, resume, shard, progress) ->
/// str`: `torsim study`; the manifest, the headline numbers and the exceedance rows as JSON.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (scenario, kind, out, samples, backend, precision, chunk, resume, shard, progress))]
fn study(
    py: Python<'_>,
    scenario: &str,
    kind: &str,
    out: &str,
    samples: Option<u64>,
    backend: &str,
    precision: &str,
    chunk: u64,
    resume: bool,
    shard: Option<String>,
    progress: bool,
) -> PyResult<String> {
    let s = load(scenario, kind)?;
    let (c, p) = (choice(backend)?, self::precision(precision)?);
    let out = std::path::PathBuf::from(out);
    interruptible(py, move || {
        use torsim::study::{run, RunOptions, Shard, Study};
        let st = Study::new(&s, samples)?;
        let shard = shard
            .as_deref()
            .map(Shard::parse)
            .transpose()?
            .unwrap_or(Shard::ALL);
        let (b, notice) = select(c, p)?;
        let opts = RunOptions {
            out: out.clone(),
            shard,
            chunk,
            resume,
            stop_after_chunks: None,
            progress,
        };
        let r = run(&st, b.as_ref(), &opts)?;
        let mut v = r.to_json(&out)?;
        v["notice"] = notice.into();
        Ok(v.to_string())
    })
}

/// `merge(dirs, out, chunk) -> str`: `torsim merge`: the shard folders `dirs` (each a
/// `study(..., shard="I/N")` folder of one study) into the folder `out` with the files a
/// single run writes (`chunk` rows per row group of `samples.parquet`); the manifest, the
/// headline numbers and the exceedance rows as JSON, as `study` returns them.
#[pyfunction]
fn merge(py: Python<'_>, dirs: Vec<String>, out: &str, chunk: u64) -> PyResult<String> {
    if chunk == 0 {
        return Err(py_err(torsim::error::invalid("chunk", chunk, "at least 1")));
    }
    let dirs: Vec<std::path::PathBuf> = dirs.into_iter().map(Into::into).collect();
    let out = std::path::PathBuf::from(out);
    interruptible(py, move || {
        let r = torsim::study::merge(&dirs, &out, chunk)?;
        Ok(r.to_json(&out)?.to_string())
    })
}

/// `scenario(scenario, kind, frozen) -> str`: the scenario in its normalised form (every
/// default filled in) as JSON, the form a `dict` scenario takes; `frozen` with the rings
/// frozen at their nominal design and without `[study]` and `[limits]` (the scenario every
/// row of `evaluate` starts from).
#[pyfunction]
fn scenario(scenario: &str, kind: &str, frozen: bool) -> PyResult<String> {
    let s = load(scenario, kind)?;
    let s = if frozen {
        torsim::study::Study::nominal(&s)
            .and_then(|st| st.base_scenario())
            .map_err(py_err)?
    } else {
        s
    };
    torsim::api::scenario_json(&s).map_err(py_err)
}

/// `study_inputs(scenario, kind) -> str`: the `[[study.vary]]` entries as the study resolves
/// them (key, nominal value, distribution with its parameters in the key's units, `also`
/// keys with their nominal values) as JSON.
#[pyfunction]
fn study_inputs(scenario: &str, kind: &str) -> PyResult<String> {
    let s = load(scenario, kind)?;
    let st = torsim::study::Study::new(&s, None).map_err(py_err)?;
    serde_json::to_string(&st.inputs).map_err(|e| TorsimError::new_err(e.to_string()))
}

/// `presets() -> list[tuple[str, str]]`: the built-in scenarios, `(name, description)`.
#[pyfunction]
fn presets() -> PyResult<Vec<(String, String)>> {
    torsim::api::presets().map_err(py_err)
}

/// `cli(argv) -> int`: the `torsim` command line in this process (`python -m torsim`);
/// `argv[0]` is the program name. Returns the exit status.
#[pyfunction]
fn cli(py: Python<'_>, argv: Vec<String>) -> u8 {
    py.detach(move || torsim::cli::main_from(argv))
}

/// The Rust half of the `torsim` Python package.
#[pymodule]
mod _torsim {
    #[pymodule_export]
    use super::{
        campbell, cli, crosscheck, evaluate, fleet, folder_files, frf, merge, mistuning, modes,
        motor, presets, scenario, simulate, study, study_inputs, trace, vibratory,
    };

    use pyo3::prelude::*;

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        let py = m.py();
        m.add("ScenarioError", py.get_type::<super::ScenarioError>())?;
        m.add("TorsimError", py.get_type::<super::TorsimError>())?;
        m.add("__version__", env!("CARGO_PKG_VERSION"))?;
        Ok(())
    }
}
