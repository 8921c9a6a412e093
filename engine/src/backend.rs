//! Backends that integrate a batch of start-ups: `cpu` (rayon, `f64`, the samples integrated
//! in groups over SIMD lanes: [`crate::solver::batch`]), `cpu-scalar` (rayon, `f64`, one sample
//! at a time: the reference the lanes are tested against), `cpu-f32` (the scalar Rust code in
//! `f32`, to separate precision from implementation differences) and `gpu` (the WGSL kernel,
//! `f32`). All take the same `f64` parameter sets and return [`Outcome`]s in input order.

use crate::cancel::check_cancel;
use crate::engine::{run_lanes, simulate, Outcome};
use crate::error::{Named, Result};
use crate::gpu::{cast_params, GpuContext, Precision, STEPS_PER_DISPATCH};
use crate::model::SolverParams;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// A batch integrator.
pub trait Backend {
    /// `cpu`, `cpu-scalar`, `cpu-f32`, `gpu` or `gpu-f64`.
    fn name(&self) -> &'static str;
    /// What runs it (threads, adapter, driver).
    fn describe(&self) -> String;
    /// Float precision of the integration: `f64` or `f32`.
    fn precision(&self) -> &'static str;
    /// Integrates every parameter set, results in input order; `progress(done)` is called as
    /// samples complete.
    fn run_with(
        &self,
        params: &[SolverParams<f64>],
        progress: &mut dyn FnMut(usize),
    ) -> Result<Vec<Outcome>>;
    /// The lane utilisation of the runs since the last call (useful lane steps, dispatched
    /// lane steps), and resets it; `None` for a backend without lanes (the CPU).
    fn lane_stats(&self) -> Option<(u64, u64)> {
        None
    }
    /// [`Backend::run_with`] without progress reporting.
    fn run(&self, params: &[SolverParams<f64>]) -> Result<Vec<Outcome>> {
        self.run_with(params, &mut |_| {})
    }
}

/// A borrowed backend is one (a caller that opens the backend lazily, as
/// `torsim::study::evaluate` does, can hand over one it holds).
impl<T: Backend + ?Sized> Backend for &T {
    fn name(&self) -> &'static str {
        (**self).name()
    }
    fn describe(&self) -> String {
        (**self).describe()
    }
    fn precision(&self) -> &'static str {
        (**self).precision()
    }
    fn run_with(
        &self,
        params: &[SolverParams<f64>],
        progress: &mut dyn FnMut(usize),
    ) -> Result<Vec<Outcome>> {
        (**self).run_with(params, progress)
    }
    fn lane_stats(&self) -> Option<(u64, u64)> {
        (**self).lane_stats()
    }
}

/// Samples per CPU work unit between progress updates.
const CPU_CHUNK: usize = 1024;
/// Samples per work unit of the lane-batched CPU backend between progress updates (groups of
/// [`crate::engine::LANE_GROUP`], several per thread).
const LANE_CHUNK: usize = 2048;

/// The CPU backends' loop: `run` on each chunk of `chunk` samples in turn (each chunk in
/// parallel inside `run`), `progress` after each, results in input order.
fn in_chunks(
    params: &[SolverParams<f64>],
    chunk: usize,
    progress: &mut dyn FnMut(usize),
    run: impl Fn(&[SolverParams<f64>]) -> Vec<Outcome>,
) -> Result<Vec<Outcome>> {
    let mut out = Vec::with_capacity(params.len());
    for c in params.chunks(chunk) {
        check_cancel()?;
        out.extend(run(c));
        progress(out.len());
    }
    Ok(out)
}

/// Rayon, `f64`, the samples in groups over SIMD lanes ([`crate::solver::batch`]): the
/// results of [`CpuScalar`] to 1e-12.
pub struct CpuF64;
/// The reference: rayon, `f64`, one sample at a time ([`simulate`]).
pub struct CpuScalar;
/// The same Rust integrator in `f32`.
pub struct CpuF32;
/// The WGSL kernel on a wgpu adapter.
pub struct Gpu(pub GpuContext);

impl Backend for CpuF64 {
    fn name(&self) -> &'static str {
        "cpu"
    }
    fn describe(&self) -> String {
        let lanes = if crate::solver::batch::uses_avx2() {
            format!("{} lanes (AVX2)", crate::solver::batch::LANES)
        } else {
            "one sample at a time (no AVX2 for the lanes)".to_string()
        };
        format!(
            "CPU f64, {lanes}, rayon, {} threads",
            rayon::current_num_threads()
        )
    }
    fn precision(&self) -> &'static str {
        "f64"
    }
    fn run_with(
        &self,
        params: &[SolverParams<f64>],
        progress: &mut dyn FnMut(usize),
    ) -> Result<Vec<Outcome>> {
        in_chunks(params, LANE_CHUNK, progress, run_lanes)
    }
}

impl Backend for CpuScalar {
    fn name(&self) -> &'static str {
        "cpu-scalar"
    }
    fn describe(&self) -> String {
        format!(
            "CPU f64, scalar, rayon, {} threads",
            rayon::current_num_threads()
        )
    }
    fn precision(&self) -> &'static str {
        "f64"
    }
    fn run_with(
        &self,
        params: &[SolverParams<f64>],
        progress: &mut dyn FnMut(usize),
    ) -> Result<Vec<Outcome>> {
        in_chunks(params, CPU_CHUNK, progress, |c| {
            c.par_iter().map(simulate).collect()
        })
    }
}

impl Backend for CpuF32 {
    fn name(&self) -> &'static str {
        "cpu-f32"
    }
    fn describe(&self) -> String {
        format!("CPU f32, rayon, {} threads", rayon::current_num_threads())
    }
    fn precision(&self) -> &'static str {
        "f32"
    }
    fn run_with(
        &self,
        params: &[SolverParams<f64>],
        progress: &mut dyn FnMut(usize),
    ) -> Result<Vec<Outcome>> {
        in_chunks(params, CPU_CHUNK, progress, |c| {
            c.par_iter().map(|p| simulate(&cast_params(p))).collect()
        })
    }
}

/// The name of the GPU backend in `f64` ([`Backend::name`]): the cross-check holds it to
/// 1e-6 ([`crate::bench::crosscheck`]).
pub const GPU_F64: &str = "gpu-f64";

impl Backend for Gpu {
    fn name(&self) -> &'static str {
        match self.0.precision() {
            Precision::F32 => "gpu",
            Precision::F64 => GPU_F64,
        }
    }
    fn describe(&self) -> String {
        format!("GPU {}, {}", self.precision(), self.0.describe())
    }
    fn precision(&self) -> &'static str {
        match self.0.precision() {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
    fn run_with(
        &self,
        params: &[SolverParams<f64>],
        progress: &mut dyn FnMut(usize),
    ) -> Result<Vec<Outcome>> {
        self.0.run(params, STEPS_PER_DISPATCH, progress)
    }
    fn lane_stats(&self) -> Option<(u64, u64)> {
        Some(self.0.take_lane_stats())
    }
}

/// Which backend a command asked for: the one backend type of the CLI (`--backend`), the
/// Python package (`backend=`) and the reports, named through [`Named`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Choice {
    /// A GPU adapter when one exists, else the CPU reference.
    Auto,
    /// [`CpuF64`].
    Cpu,
    /// [`CpuScalar`].
    CpuScalar,
    /// [`CpuF32`].
    CpuF32,
    /// [`Gpu`] (an error when no adapter exists).
    Gpu,
}

impl Named for Choice {
    const FIELD: &'static str = "backend";
    const VALUES: &'static [(Self, &'static str, &'static str)] = &[
        (
            Choice::Auto,
            "auto",
            "A GPU adapter when one exists, else the CPU reference (with a notice)",
        ),
        (
            Choice::Cpu,
            "cpu",
            "rayon, f64, samples in groups over SIMD lanes (the results of cpu-scalar to 1e-12)",
        ),
        (
            Choice::CpuScalar,
            "cpu-scalar",
            "rayon, f64, one sample at a time: the reference path",
        ),
        (
            Choice::CpuF32,
            "cpu-f32",
            "The same Rust code in f32 (separates precision from implementation differences)",
        ),
        (
            Choice::Gpu,
            "gpu",
            "The WGSL kernel on a wgpu adapter (f32)",
        ),
    ];
}

impl std::str::FromStr for Choice {
    type Err = crate::error::Error;
    fn from_str(s: &str) -> Result<Self> {
        Self::parse(s)
    }
}

/// Whether the environment demands a GPU (`TORSIM_REQUIRE_GPU=1`, set by CI).
pub fn gpu_required() -> bool {
    std::env::var("TORSIM_REQUIRE_GPU").is_ok_and(|v| v == "1")
}

/// The GPU of a test or a benchmark: the `f32` kernel on the adapter when one exists (named on
/// stderr), else `None` with the reason on stderr, unless the environment demands a GPU
/// ([`gpu_required`], set by CI), which makes a missing adapter an error: under
/// `TORSIM_REQUIRE_GPU=1` no GPU test skips. The lines go to the stderr handle itself, which
/// libtest does not capture, so a test log shows where each GPU test ran or why it skipped.
pub fn gpu_or_skip(what: &str) -> Result<Option<Gpu>> {
    use std::io::Write;
    match GpuContext::new()? {
        Some(ctx) => {
            let _ = writeln!(std::io::stderr(), "{what} running on {}", ctx.describe());
            Ok(Some(Gpu(ctx)))
        }
        None if gpu_required() => Err(crate::error::Error::Numerical(format!(
            "{what}: TORSIM_REQUIRE_GPU=1 but no GPU adapter was found"
        ))),
        None => {
            let _ = writeln!(
                std::io::stderr(),
                "skipping {what}: no GPU adapter (install mesa-vulkan-drivers for lavapipe)"
            );
            Ok(None)
        }
    }
}

/// Builds the chosen backend (`precision` applies to the GPU); the second value is a one-line
/// notice for the user (which adapter `auto` picked, or that it fell back to the CPU).
pub fn select(choice: Choice, precision: Precision) -> Result<(Box<dyn Backend>, String)> {
    match choice {
        Choice::Cpu => Ok((Box::new(CpuF64), CpuF64.describe())),
        Choice::CpuScalar => Ok((Box::new(CpuScalar), CpuScalar.describe())),
        Choice::CpuF32 => Ok((Box::new(CpuF32), CpuF32.describe())),
        Choice::Gpu => match GpuContext::with_precision(precision)? {
            Some(ctx) => {
                let b = Gpu(ctx);
                let d = b.describe();
                Ok((Box::new(b), d))
            }
            None => Err(crate::error::Error::Numerical(
                "--backend gpu: no GPU adapter found (install a Vulkan driver, e.g. mesa-vulkan-drivers for lavapipe)".into(),
            )),
        },
        Choice::Auto => match GpuContext::with_precision(precision)? {
            Some(ctx) => {
                let b = Gpu(ctx);
                let d = format!(
                    "backend auto: picked the {} adapter, using {}",
                    b.0.api(),
                    b.describe()
                );
                Ok((Box::new(b), d))
            }
            None => Ok((Box::new(CpuF64), format!("backend auto: no GPU adapter found, using {}", CpuF64.describe()))),
        },
    }
}

/// A progress bar on stderr that appears only once a run has lasted 2 s (and only on a
/// terminal): samples done and start-ups per second.
pub struct Progress {
    bar: ProgressBar,
    start: Instant,
    shown: bool,
}

impl Progress {
    /// A bar for `total` samples, labelled `what`.
    pub fn new(total: usize, what: &str) -> Self {
        let bar = ProgressBar::with_draw_target(Some(total as u64), ProgressDrawTarget::hidden());
        bar.set_style(
            ProgressStyle::with_template(
                "{msg} {bar:40} {pos}/{len} start-ups, {per_sec}, eta {eta}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar.set_message(what.to_string());
        Self {
            bar,
            start: Instant::now(),
            shown: false,
        }
    }

    /// Records `done` samples.
    pub fn set(&mut self, done: usize) {
        if !self.shown && self.start.elapsed() > Duration::from_secs(2) {
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
            self.shown = true;
        }
        self.bar.set_position(done as u64);
    }

    /// Removes the bar.
    pub fn finish(self) {
        self.bar.finish_and_clear();
    }
}
