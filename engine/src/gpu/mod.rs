//! The GPU batch engine: one WGSL invocation integrates one start-up of any tree
//! (`shaders/`), with the same Newmark + Newton scheme and streaming metrics as the CPU
//! reference ([`crate::solver`], [`crate::metrics`]), in `f32` (or `f64` where the adapter
//! offers `SHADER_F64`).
//!
//! - [`layout`]: the `#[repr(C)]` parameter/state structs and the shared constants, and the
//!   generator of their WGSL mirror `shaders/params.wgsl` ([`layout::params_wgsl`]).
//! - [`GpuContext`]: adapter, device, shader module and bind-group layout, built once; one
//!   pair of compute pipelines per tree [`layout::Topology`] in use, built at its first batch
//!   and cached. The topology (node count, parents, element kinds, loaded nodes, coupling and
//!   fatigue nodes, and the step control) unrolls the kernel's loops over the tree in the WGSL
//!   text ([`specialise`]) and sets the WGSL `override` constants, so every index, parent,
//!   element-kind and step-control branch is a constant and the per-node arrays stay in
//!   registers (the paper's four-node trains run
//!   as fast as the old fixed-layout kernel did; measured on lavapipe, a little faster).
//! - [`GpuContext::run`]: a batch of any size, grouped by topology (input order kept in the
//!   result), in chunks that bound device memory, each chunk advanced by time-sliced
//!   dispatches (a fixed number of step attempts per dispatch, the state kept in a device
//!   buffer in between) so no dispatch runs long enough to trip a driver watchdog. Host memory
//!   is proportional to the samples, never to the steps.
//! - Lane refill: a chunk is integrated by at most [`GpuContext::lanes`] lanes (invocations);
//!   lane `l` starts with sample `l`, and a lane whose sample has ended takes the chunk's next
//!   sample (an atomic counter) at the start of the next dispatch, so a chunk runs at the pace
//!   of its total work, not of its longest start-up. Refilling only at dispatch boundaries
//!   keeps a slice's reversals one sample's, and keeps fixed-step lanes on the same step index
//!   modulo the Newton refresh period (a sample starts at a dispatch's first attempt and the
//!   dispatch length is a multiple of the period), so their second Newton updates stay in
//!   step. The host reads the count of finished samples after each dispatch and stops at `n`.
//!   Lanes: [`CPU_LANES_PER_CORE`] per core on a CPU adapter (lavapipe), [`GPU_LANES`] on a
//!   GPU. [`GpuContext::take_lane_stats`] gives the utilisation (useful lane attempts over
//!   dispatched ones) that `torsim bench` and the study manifest report.
//! - Two kernels per slice: `main` integrates and only extracts the rainflow reversals of every
//!   fatigue slot into a per-lane buffer (`2 steps_per_dispatch + 1` slots per fatigue slot,
//!   which a slice cannot overflow); `rainflow` then counts them, for the lane's sample,
//!   through the residual stacks. The counting is the same algorithm in the same order, out of
//!   the integrator's SIMD lanes.
//!
//! Where the device differs from the CPU path:
//! - the rainflow residual stack is bounded ([`layout::RF_STACK`] = 256 reversals per fatigue
//!   slot); when it is full, its oldest range is counted as the half cycle the full algorithm
//!   would count at the end, and the oldest point is dropped. This only changes a count when
//!   a later reversal would have closed a cycle through the dropped point; the presets never
//!   reach 64 (deepest: 54), a lightly damped branch shaft of the 8-node parity train goes
//!   above 100, and `overflow` in the counters says when a sample did;
//! - the fatigue damage is summed with Kahan compensation in `f32`;
//! - the closing of the rainflow history (the pending extreme and the residual half cycles) is
//!   done on the host, in `f64`, from the device's final stacks;
//! - the load beyond an element is summed leaves to root rather than in node order (rounding
//!   only).

pub mod layout;
pub mod specialise;

use crate::engine::Outcome;
use crate::error::{Error, Result};
use crate::metrics::rainflow::Rainflow;
use crate::metrics::{Accumulated, ElectricalAcc, ElementAcc, SlotAcc, Turns, RAINFLOW_GATE_PU};
use crate::model::SolverParams;
use crate::solver::Status;
use layout::{
    Control, GpuParams, GpuRainflow, GpuState, GpuWindState, GpuWindings, Topology, WORKGROUP_SIZE,
};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use wgpu::util::DeviceExt;

/// The integration and rainflow kernels (`shaders/newmark_batch.wgsl`) and the windings'
/// step (`shaders/windings.wgsl`), written once for any tree and any precision;
/// [`shader_source`] prefixes the struct mirror.
pub const KERNEL_SOURCE: &str = concat!(
    include_str!("../../../shaders/windings.wgsl"),
    include_str!("../../../shaders/newmark_batch.wgsl")
);

/// The WGSL source (f32): the generated struct mirror (`shaders/params.wgsl`, as committed)
/// followed by the kernels.
pub const SHADER_SOURCE: &str = concat!(
    include_str!("../../../shaders/params.wgsl"),
    include_str!("../../../shaders/windings.wgsl"),
    include_str!("../../../shaders/newmark_batch.wgsl")
);

/// Device float precision.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// `f32`: every adapter.
    F32,
    /// `f64`: adapters with `SHADER_F64`.
    F64,
}

impl crate::error::Named for Precision {
    const FIELD: &'static str = "precision";
    const VALUES: &'static [(Self, &'static str, &'static str)] = &[
        (Precision::F32, "f32", "f32 (every adapter)"),
        (Precision::F64, "f64", "f64 (adapters with SHADER_F64)"),
    ];
}

impl std::str::FromStr for Precision {
    type Err = crate::error::Error;
    fn from_str(s: &str) -> crate::error::Result<Self> {
        <Self as crate::error::Named>::parse(s)
    }
}

/// The WGSL source for `precision`: the struct mirror rendered for it
/// ([`layout::params_wgsl`]: the `real` alias and the epsilons) followed by the kernels.
pub fn shader_source(precision: Precision) -> String {
    match precision {
        Precision::F32 => SHADER_SOURCE.to_string(),
        Precision::F64 => layout::params_wgsl(Precision::F64) + KERNEL_SOURCE,
    }
}

/// Default number of Newmark steps per dispatch.
pub const STEPS_PER_DISPATCH: u32 = 1024;

/// Reversal-buffer slots per sample for a slice of `steps` step attempts: an attempt feeds
/// the extraction at most two values (an interior turning point and the step's end), each
/// yielding at most one reversal, and the start one more, so the buffer never overflows.
pub fn rev_cap(steps: u32) -> u32 {
    2 * steps.max(1) + 1
}

/// Largest number of samples per chunk.
pub const MAX_CHUNK: usize = 1 << 18;

/// Device memory one chunk may take (parameters, states, counters and the reversal buffer);
/// a chunk is shrunk to fit it.
pub const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// The pair of compute pipelines of one topology.
#[derive(Clone, Debug)]
struct Pipelines {
    main: wgpu::ComputePipeline,
    rainflow: wgpu::ComputePipeline,
}

/// Adapter, device and shader source, built once; the shader module and pipelines of each
/// topology ([`specialise::unroll`] + its `override` constants), built at first use and kept.
pub struct GpuContext {
    precision: Precision,
    device: wgpu::Device,
    queue: wgpu::Queue,
    source: String,
    pipeline_layout: wgpu::PipelineLayout,
    layout: wgpu::BindGroupLayout,
    pipelines: Mutex<HashMap<Topology, Arc<Pipelines>>>,
    max_binding: u64,
    /// Lane attempts since the last [`GpuContext::take_lane_stats`]: (useful, dispatched).
    lanes: Mutex<(u64, u64)>,
    /// Lanes per chunk (invocations that integrate; a chunk with more samples refills them).
    n_lanes: usize,
    /// The adapter.
    pub info: wgpu::AdapterInfo,
}

impl std::fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "GpuContext({})", self.describe())
    }
}

fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// Device bytes of one sample in a chunk (parameters, state, rainflow counters, and the
/// windings' numbers and state, counted for every chunk).
fn sample_bytes<R>() -> u64 {
    (std::mem::size_of::<GpuParams<R>>()
        + std::mem::size_of::<GpuState<R>>()
        + std::mem::size_of::<GpuRainflow<R>>()
        + std::mem::size_of::<GpuWindings<R>>()
        + std::mem::size_of::<GpuWindState<R>>()) as u64
}

/// Device bytes of one lane's reversal buffer for samples with `n_fatigue` fatigue slots.
fn lane_bytes<R>(n_fatigue: usize, steps_per_dispatch: u32) -> u64 {
    (n_fatigue.max(1) * rev_cap(steps_per_dispatch) as usize * std::mem::size_of::<R>()) as u64
}

/// Lanes of a CPU adapter (lavapipe) per core: a few SIMD groups of workgroups per thread keep
/// every core busy; more lanes would only put more samples in the chunk's tail.
pub const CPU_LANES_PER_CORE: usize = 512;

/// Lanes of a GPU: enough resident invocations for the largest devices (an H100 holds about
/// 270,000 at full occupancy; this kernel's register use allows a fraction of that).
pub const GPU_LANES: usize = 1 << 17;

impl GpuContext {
    /// Finds an adapter and builds the f32 shader module; `Ok(None)` when the machine has no
    /// adapter.
    pub fn new() -> Result<Option<Self>> {
        Self::with_precision(Precision::F32)
    }

    /// As [`GpuContext::new`] for `precision`; `f64` on an adapter without `SHADER_F64` is an
    /// error naming the adapter.
    pub fn with_precision(precision: Precision) -> Result<Option<Self>> {
        pollster::block_on(Self::new_async(precision, shader_source(precision)))
    }

    /// As [`GpuContext::with_precision`] with another kernel text (the struct mirror and the
    /// kernels, as [`shader_source`] returns them): for measuring a kernel variant against the
    /// built-in one in the same process (`examples/shader_ab.rs`). The text must keep the
    /// bindings and structs of the built-in kernel.
    pub fn with_source(precision: Precision, source: String) -> Result<Option<Self>> {
        pollster::block_on(Self::new_async(precision, source))
    }

    /// The precision of the pipelines.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    async fn new_async(precision: Precision, source: String) -> Result<Option<Self>> {
        // Mesa's Vulkan drivers (lavapipe included) print "XDG_RUNTIME_DIR is invalid or not
        // set in the environment" twice on stderr when the variable is unset or not a folder,
        // as on a headless server or in CI. torsim draws nothing, so any private folder does:
        // once per process, before the first instance, point it at a fresh 0700 temporary
        // folder of this process (left behind, empty, when it ends). Done before any other
        // thread reads the environment's copy of it: the driver reads it at instance creation.
        static XDG: std::sync::Once = std::sync::Once::new();
        XDG.call_once(|| {
            let ok = std::env::var_os("XDG_RUNTIME_DIR")
                .is_some_and(|d| std::path::Path::new(&d).is_dir());
            if !ok {
                let mut b = tempfile::Builder::new();
                b.prefix("torsim-xdg-");
                #[cfg(unix)]
                {
                    use std::os::unix::fs::PermissionsExt;
                    b.permissions(std::fs::Permissions::from_mode(0o700));
                }
                if let Ok(dir) = b.tempdir() {
                    std::env::set_var("XDG_RUNTIME_DIR", dir.keep());
                }
            }
        });
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = match instance
            .request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: false,
                compatible_surface: None,
                apply_limit_buckets: false,
            })
            .await
        {
            Ok(a) => a,
            Err(_) => return Ok(None),
        };
        let info = adapter.get_info();
        let limits = adapter.limits();
        let features = match precision {
            Precision::F32 => wgpu::Features::empty(),
            Precision::F64 => {
                if !adapter.features().contains(wgpu::Features::SHADER_F64) {
                    return Err(Error::Numerical(format!(
                        "--precision f64: adapter {} does not offer SHADER_F64",
                        info.name
                    )));
                }
                wgpu::Features::SHADER_F64
            }
        };
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("torsim"),
                required_features: features,
                required_limits: limits.clone(),
                ..Default::default()
            })
            .await
            .map_err(|e| Error::Numerical(format!("GPU device request failed: {e}")))?;
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("newmark_batch"),
            entries: &[
                storage_entry(0, true),
                storage_entry(1, false),
                storage_entry(3, false),
                storage_entry(4, false),
                storage_entry(5, false),
                storage_entry(6, false),
                storage_entry(7, true),
                storage_entry(8, false),
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("newmark_batch"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let max_binding = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        // A CPU adapter runs a workgroup's invocations in SIMD groups on one thread: a few
        // groups per core fill it, and the fewer the lanes, the more samples each lane takes
        // in turn (a shorter tail). A GPU needs its resident invocations.
        let n_lanes = match info.device_type {
            wgpu::DeviceType::Cpu => {
                CPU_LANES_PER_CORE * std::thread::available_parallelism().map_or(1, |n| n.get())
            }
            _ => GPU_LANES,
        };
        Ok(Some(Self {
            precision,
            device,
            queue,
            source,
            pipeline_layout,
            layout,
            pipelines: Mutex::new(HashMap::new()),
            max_binding,
            lanes: Mutex::new((0, 0)),
            n_lanes,
            info,
        }))
    }

    /// The lane utilisation of the runs since the last call, and resets it: (useful lane
    /// attempts, dispatched lane attempts). A dispatch gives each of the chunk's lanes
    /// `steps_per_dispatch` step attempts; a sample's accepted and rejected steps are the
    /// useful ones; a lane idles from the end of its sample to the end of that dispatch, and
    /// for good once the chunk has no sample left for it.
    pub fn take_lane_stats(&self) -> (u64, u64) {
        std::mem::take(&mut *self.lanes.lock().unwrap_or_else(|e| e.into_inner()))
    }

    /// Lanes per chunk: a chunk with more samples than lanes refills a lane whose sample has
    /// ended with the next one.
    pub fn lanes(&self) -> usize {
        self.n_lanes
    }

    /// The same context with `n` lanes per chunk (tests of the refill; tuning).
    pub fn with_lanes(mut self, n: usize) -> Self {
        self.n_lanes = n.max(1);
        self
    }

    /// The graphics API of the adapter: `Vulkan`, `Metal`, `DX12` or `GL` (torsim is built with
    /// the first three; `Cargo.toml`).
    pub fn api(&self) -> &'static str {
        match self.info.backend {
            wgpu::Backend::Vulkan => "Vulkan",
            wgpu::Backend::Metal => "Metal",
            wgpu::Backend::Dx12 => "DX12",
            wgpu::Backend::Gl => "GL",
            wgpu::Backend::BrowserWebGpu => "WebGPU",
            wgpu::Backend::Noop => "noop",
        }
    }

    /// `name (driver, backend)` of the adapter.
    pub fn describe(&self) -> String {
        let i = &self.info;
        format!(
            "{} ({} {}, {:?})",
            i.name, i.driver, i.driver_info, i.backend
        )
    }

    /// The pipelines of `topo`, built on first use.
    fn pipelines(&self, topo: &Topology) -> Arc<Pipelines> {
        let mut cache = self.pipelines.lock().unwrap_or_else(|e| e.into_inner());
        cache
            .entry(*topo)
            .or_insert_with(|| {
                let module = self
                    .device
                    .create_shader_module(wgpu::ShaderModuleDescriptor {
                        label: Some("newmark_batch"),
                        source: wgpu::ShaderSource::Wgsl(
                            specialise::unroll(&self.source, topo).into(),
                        ),
                    });
                let constants = topo.constants();
                let constants: Vec<(&str, f64)> =
                    constants.iter().map(|(k, v)| (k.as_str(), *v)).collect();
                let build = |entry: &str| {
                    self.device
                        .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                            label: Some(entry),
                            layout: Some(&self.pipeline_layout),
                            module: &module,
                            entry_point: Some(entry),
                            compilation_options: wgpu::PipelineCompilationOptions {
                                constants: &constants,
                                zero_initialize_workgroup_memory: false,
                            },
                            cache: None,
                        })
                };
                Arc::new(Pipelines {
                    main: build("main"),
                    rainflow: build("rainflow"),
                })
            })
            .clone()
    }

    /// Lanes for a chunk of `n` samples with `n_fatigue` fatigue slots: at most
    /// [`GpuContext::lanes`], and their reversal buffers within the largest binding and half
    /// of [`MAX_CHUNK_BYTES`].
    fn chunk_lanes(&self, n: usize, n_fatigue: usize) -> usize {
        let per_lane = lane_bytes::<f64>(n_fatigue, STEPS_PER_DISPATCH);
        let by_binding = self.max_binding / per_lane;
        let by_total = MAX_CHUNK_BYTES / 2 / per_lane;
        n.min(self.n_lanes)
            .min(by_binding.min(by_total) as usize)
            .max(1)
    }

    /// Samples per chunk for this device, for samples with `n_fatigue` fatigue slots in the
    /// device float `R`: every per-sample buffer (parameters, states, rainflow counters, the
    /// windings' numbers and states) within the largest binding, and the chunk with the
    /// lanes' reversal buffers within [`MAX_CHUNK_BYTES`]. The counters are the largest
    /// (their residual stacks: 4.2 kB a sample in `f32`, twice in `f64`), so on lavapipe's
    /// 128 MiB bindings a chunk holds at most 31,895 samples in `f32`.
    pub fn chunk_len<R: layout::DeviceFloat>(&self, n_fatigue: usize) -> usize {
        let lanes = self.chunk_lanes(usize::MAX, n_fatigue) as u64;
        let largest = [
            std::mem::size_of::<GpuParams<R>>(),
            std::mem::size_of::<GpuState<R>>(),
            std::mem::size_of::<GpuRainflow<R>>(),
            std::mem::size_of::<GpuWindings<R>>(),
            std::mem::size_of::<GpuWindState<R>>(),
        ]
        .into_iter()
        .max()
        .unwrap_or(1) as u64;
        let by_binding = self.max_binding / largest;
        let by_total = (MAX_CHUNK_BYTES - lanes * lane_bytes::<R>(n_fatigue, STEPS_PER_DISPATCH))
            / sample_bytes::<R>();
        (by_binding.min(by_total) as usize).clamp(WORKGROUP_SIZE as usize, MAX_CHUNK)
    }

    /// The largest storage binding this device allows [bytes].
    pub fn max_binding(&self) -> u64 {
        self.max_binding
    }

    /// Integrates every sample; `progress(done)` is called after each dispatch with an
    /// estimate of the samples done (progress bars). Samples are grouped by [`Topology`]
    /// (one pipeline each); the outcomes come back in input order.
    pub fn run(
        &self,
        params: &[SolverParams<f64>],
        steps_per_dispatch: u32,
        progress: &mut dyn FnMut(usize),
    ) -> Result<Vec<Outcome>> {
        match self.precision {
            Precision::F32 => self.run_as::<f32>(params, steps_per_dispatch, progress, cast_params),
            Precision::F64 => self.run_as::<f64>(params, steps_per_dispatch, progress, |p| *p),
        }
    }

    fn run_as<R: layout::DeviceFloat>(
        &self,
        params: &[SolverParams<f64>],
        steps_per_dispatch: u32,
        progress: &mut dyn FnMut(usize),
        convert: impl Fn(&SolverParams<f64>) -> SolverParams<R>,
    ) -> Result<Vec<Outcome>>
    where
        GpuParams<R>: bytemuck::Pod,
        GpuState<R>: bytemuck::Pod,
        GpuRainflow<R>: bytemuck::Pod,
        GpuWindings<R>: bytemuck::Pod,
        GpuWindState<R>: bytemuck::Pod,
    {
        // Group by topology, groups in order of first appearance, input order within a group.
        let mut groups: Vec<(Topology, Vec<usize>)> = vec![];
        let mut index: HashMap<Topology, usize> = HashMap::new();
        for (i, p) in params.iter().enumerate() {
            let t = Topology::of(p);
            let g = *index.entry(t).or_insert_with(|| {
                groups.push((t, vec![]));
                groups.len() - 1
            });
            groups[g].1.push(i);
        }
        let mut out: Vec<Option<Outcome>> = vec![None; params.len()];
        let mut done = 0usize;
        for (topo, members) in &groups {
            // Chunks of equal length (within one), so no chunk is a short remainder whose
            // lanes drain at once: a chunk's lanes idle only in its tail.
            let len = self.chunk_len::<R>(topo.n_fatigue as usize);
            let len = members
                .len()
                .div_ceil(members.len().div_ceil(len).max(1))
                .max(1);
            for chunk in members.chunks(len) {
                let converted: Vec<SolverParams<R>> =
                    chunk.iter().map(|&i| convert(&params[i])).collect();
                let gp: Vec<GpuParams<R>> = converted
                    .iter()
                    .map(GpuParams::from_params)
                    .collect::<Result<_>>()?;
                let gw: Vec<GpuWindings<R>> = if topo.windings != 0 {
                    converted.iter().map(GpuWindings::of).collect()
                } else {
                    vec![]
                };
                let results = self.run_chunk(topo, (&gp, &gw), steps_per_dispatch, &mut |f| {
                    progress(done + (f * chunk.len() as f64) as usize)
                })?;
                for ((s, c, w), &i) in results.iter().zip(chunk) {
                    out[i] = Some(outcome(s, c, w.as_ref(), &params[i]));
                }
                done += chunk.len();
                progress(done);
            }
        }
        Ok(out
            .into_iter()
            .map(|o| o.expect("every sample run"))
            .collect())
    }

    /// Runs one chunk of samples that share `topo` to completion and returns the final device
    /// states, rainflow counters and (a winding model's) winding states; `progress(fraction)`
    /// after each dispatch. `gw` holds one [`GpuWindings`] per sample when `topo.windings` is
    /// set, else none (the kernel's winding bindings then get one zero entry it never reads).
    #[allow(clippy::type_complexity)]
    pub fn run_chunk<R: layout::DeviceFloat>(
        &self,
        topo: &Topology,
        (gp, gw): (&[GpuParams<R>], &[GpuWindings<R>]),
        steps_per_dispatch: u32,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Vec<(GpuState<R>, GpuRainflow<R>, Option<GpuWindState<R>>)>>
    where
        GpuParams<R>: bytemuck::Pod,
        GpuState<R>: bytemuck::Pod,
        GpuRainflow<R>: bytemuck::Pod,
        GpuWindings<R>: bytemuck::Pod,
        GpuWindState<R>: bytemuck::Pod,
    {
        let n = gp.len();
        if n == 0 {
            return Ok(vec![]);
        }
        let pipes = self.pipelines(topo);
        let d = &self.device;
        let params_buf = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::cast_slice(gp),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let zeroed = |label, bytes: usize| {
            d.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes as u64,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            })
        };
        // wgpu zero-initialises new buffers: every state starts at rest, not started.
        let state_size = n * std::mem::size_of::<GpuState<R>>();
        let counter_size = n * std::mem::size_of::<GpuRainflow<R>>();
        let state_buf = zeroed("states", state_size);
        let counter_buf = zeroed("counters", counter_size);
        // A winding model's numbers and states (one zero entry each for a curves chunk).
        let windings = topo.windings != 0;
        if windings && gw.len() != n {
            return Err(Error::Numerical(format!(
                "GPU chunk of {n} winding-model samples given {} winding parameter sets",
                gw.len()
            )));
        }
        let wind_zero = [bytemuck::Zeroable::zeroed()];
        let wind_params: &[GpuWindings<R>] = if windings { gw } else { &wind_zero };
        let wparams_buf = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("winding params"),
            contents: bytemuck::cast_slice(wind_params),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let wstate_size = wind_params.len() * std::mem::size_of::<GpuWindState<R>>();
        let wstate_buf = zeroed("winding states", wstate_size);
        // Lanes: lane l starts with sample l; the schedule counts the samples finished (the
        // kernel counts each as it ends, so the host knows when the chunk is done: with lane
        // refill and adaptive steps the dispatch count is not known in advance) and holds the
        // next sample a lane takes.
        let lanes = self.chunk_lanes(n, topo.n_fatigue as usize);
        let lane_init: Vec<u32> = (0..lanes as u32).collect();
        let lane_buf = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("lane samples"),
            contents: bytemuck::cast_slice(&lane_init),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let mut sched_init = [0u32; 2];
        sched_init[layout::SCHED_NEXT as usize] = lanes as u32;
        let sched_buf = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("schedule"),
            contents: bytemuck::cast_slice(&sched_init),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        });
        let done_read = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("done readback"),
            size: 4,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let ctrl = Control {
            n_samples: n as u32,
            steps_per_dispatch: steps_per_dispatch.max(1),
            rev_cap: rev_cap(steps_per_dispatch),
            n_lanes: lanes as u32,
        };
        let ctrl_buf = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("control"),
            contents: bytemuck::bytes_of(&ctrl),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let n_fat = topo.n_fatigue.max(1) as usize;
        let revs_buf = zeroed(
            "reversals",
            lanes * n_fat * ctrl.rev_cap as usize * std::mem::size_of::<R>(),
        );
        let readback = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: (state_size + counter_size + wstate_size) as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        fn entry(binding: u32, buf: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
            wgpu::BindGroupEntry {
                binding,
                resource: buf.as_entire_binding(),
            }
        }
        let bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("newmark_batch"),
            layout: &self.layout,
            entries: &[
                entry(0, &params_buf),
                entry(1, &state_buf),
                entry(2, &ctrl_buf),
                entry(3, &revs_buf),
                entry(4, &counter_buf),
                entry(5, &sched_buf),
                entry(6, &lane_buf),
                entry(7, &wparams_buf),
                entry(8, &wstate_buf),
            ],
        });
        // Every attempt advances a fixed-step sample by one tick; an adaptive one by at least
        // one tick or one rejection (and each rejection follows a growth or the first step),
        // so twice the ticks bound the attempts. A lane runs its samples one after another,
        // each from the start of a dispatch, and a winding model's switching (an event's, or
        // the field's by speed) ends its lane's dispatch: the dispatches of the busiest lane
        // are bounded by the sum over all samples (a bound, not an estimate: the loop ends on
        // the done count).
        let spd = ctrl.steps_per_dispatch as u64;
        let dispatches: u64 = gp
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let attempts = if p.adaptive != 0 {
                    2 * p.max_ticks as u64 + 1
                } else {
                    // A composed step: one attempt a substep.
                    p.max_ticks as u64 * p.stages.max(1) as u64
                };
                let switchings = gw.get(k).map_or(0, |w| w.n_switches as u64 + 1);
                attempts.div_ceil(spd).max(1) + 1 + switchings
            })
            .sum();
        let groups = (lanes as u32).div_ceil(WORKGROUP_SIZE);
        let wait = || {
            d.poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: None,
            })
            .map_err(|e| Error::Numerical(format!("GPU poll failed: {e}")))
        };
        // Maps a readback buffer for reading and waits until it is mapped.
        let map_read = |buf: &wgpu::Buffer| -> Result<()> {
            let (tx, rx) = std::sync::mpsc::channel();
            buf.slice(..).map_async(wgpu::MapMode::Read, move |r| {
                let _ = tx.send(r);
            });
            wait()?;
            rx.recv()
                .map_err(|e| Error::Numerical(format!("GPU readback lost: {e}")))?
                .map_err(|e| Error::Numerical(format!("GPU readback failed: {e}")))
        };
        let read_u32 = |buf: &wgpu::Buffer| -> Result<u32> {
            map_read(buf)?;
            let v = {
                let view = buf
                    .slice(..)
                    .get_mapped_range()
                    .map_err(|e| Error::Numerical(format!("GPU map failed: {e}")))?;
                u32::from_le_bytes([view[0], view[1], view[2], view[3]])
            };
            buf.unmap();
            Ok(v)
        };
        let mut ran = 0u64;
        let mut finished = false;
        while ran < dispatches {
            ran += 1;
            let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("slice"),
            });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("slice"),
                    timestamp_writes: None,
                });
                pass.set_bind_group(0, &bind, &[]);
                // Integrate a slice, then count its reversals (WebGPU orders the two
                // dispatches' storage accesses).
                pass.set_pipeline(&pipes.main);
                pass.dispatch_workgroups(groups, 1, 1);
                pass.set_pipeline(&pipes.rainflow);
                pass.dispatch_workgroups(groups, 1, 1);
            }
            enc.copy_buffer_to_buffer(&sched_buf, layout::SCHED_DONE as u64 * 4, &done_read, 0, 4);
            self.queue.submit([enc.finish()]);
            wait()?;
            let done = read_u32(&done_read)?;
            progress(done as f64 / n as f64);
            crate::cancel::check_cancel()?;
            if done as usize >= n {
                finished = true;
                break;
            }
        }
        if !finished {
            return Err(Error::Numerical(format!(
                "GPU chunk of {n} samples not finished after {ran} dispatches (the bound on \
                 its step attempts): kernel fault"
            )));
        }
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("readback"),
        });
        enc.copy_buffer_to_buffer(&state_buf, 0, &readback, 0, state_size as u64);
        enc.copy_buffer_to_buffer(
            &counter_buf,
            0,
            &readback,
            state_size as u64,
            counter_size as u64,
        );
        enc.copy_buffer_to_buffer(
            &wstate_buf,
            0,
            &readback,
            (state_size + counter_size) as u64,
            wstate_size as u64,
        );
        self.queue.submit([enc.finish()]);
        wait()?;
        map_read(&readback)?;
        let slice = readback.slice(..);
        let out = {
            let view = slice
                .get_mapped_range()
                .map_err(|e| Error::Numerical(format!("GPU map failed: {e}")))?;
            let states: &[GpuState<R>] = bytemuck::cast_slice(&view[..state_size]);
            let counters: &[GpuRainflow<R>] =
                bytemuck::cast_slice(&view[state_size..state_size + counter_size]);
            let wstates: &[GpuWindState<R>] =
                bytemuck::cast_slice(&view[state_size + counter_size..]);
            let useful: u64 = states
                .iter()
                .map(|s| s.step as u64 + s.rejected as u64)
                .sum();
            // The chunk's lanes (the invocations of a partial last workgroup beyond them
            // return at once and are not counted).
            let dispatched = lanes as u64 * spd * ran;
            let mut l = self.lanes.lock().unwrap_or_else(|e| e.into_inner());
            l.0 += useful;
            l.1 += dispatched;
            states
                .iter()
                .zip(counters)
                .enumerate()
                .map(|(k, (s, c))| (*s, *c, windings.then(|| wstates[k])))
                .collect()
        };
        readback.unmap();
        Ok(out)
    }
}

/// The `f64` parameters rounded to `f32`.
pub fn cast_params(p: &SolverParams<f64>) -> SolverParams<f32> {
    p.cast()
}

/// The metrics of a finished device state, its rainflow counters and (a winding model's)
/// winding state (the rainflow history of every fatigue slot is closed here, in `f64`).
pub fn outcome<R: layout::DeviceFloat>(
    s: &GpuState<R>,
    c: &GpuRainflow<R>,
    w: Option<&GpuWindState<R>>,
    p: &SolverParams<f64>,
) -> Outcome {
    let f = |x: R| x.f64();
    let opt = |x: R| (x >= R::zero()).then_some(x.f64());
    let fatigue = (0..p.n_fatigue)
        .map(|slot| {
            let len = (c.len[slot] as usize).min(layout::RF_STACK);
            let stack: Vec<f64> = c.stack[slot][..len].iter().map(|&x| x.f64()).collect();
            let sn = &p.fatigue[slot];
            let mut rf = Rainflow::resume(
                RAINFLOW_GATE_PU,
                sn.basquin_exponent,
                sn.reference_amplitude_pu,
                sn.reference_cycles,
                &stack,
                f(c.cycles[slot]),
                f(c.damage[slot]) - f(c.damage_c[slot]),
            )
            .with_endurance(sn.endurance_limit_pu)
            .with_mean_stress(sn.mean_stress, sn.ultimate_pu)
            .with_vibratory(sn.vibratory_pu)
            .with_totals(f(c.above[slot]), f(c.max_amp[slot]));
            if sn.has_sn == 0.0 {
                rf = rf.without_damage();
            }
            if s.rf_dir[slot] != 0 {
                rf.push_reversal(f(s.rf_cand[slot]));
            }
            SlotAcc::of(&mut rf)
        })
        .collect();
    let m = Accumulated {
        elements: p
            .train_elements()
            .map(|i| ElementAcc {
                // The pending extremum counts at the window's end.
                max_pp_rad: Turns::from_parts(
                    (s.has_turn[i] != 0).then(|| f(s.last_turn[i])),
                    f(s.turn_cand[i]),
                    s.turn_dir[i].signum() as i8,
                    f(s.max_pp[i]),
                )
                .max_pp(),
                max_abs_rad: f(s.max_abs[i]),
                max_torque_nm: f(s.max_t[i]),
                max_elastic_nm: f(s.max_ts[i]),
                max_dynamic_nm: f(s.max_dyn[i]),
            })
            .collect(),
        max_ring_rad: p.ring_nodes().map(|i| f(s.max_abs[i])).collect(),
        first_transient_s: opt(s.first_transient),
        last_transient_s: opt(s.last_transient),
        t_cross_s: opt(s.t_cross),
        t_pullin_s: opt(s.t_pullin),
        left_fit_range: s.left_fit != 0,
        fatigue,
        electrical: w.map(|w| ElectricalAcc {
            max_airgap_nm: f(w.max_te),
            max_phase_current_a: f(w.max_current),
            min_terminal_voltage_v: f(w.min_voltage),
            event_max_torque_nm: (0..p.windings.n_events)
                .map(|e| p.train_elements().map(|i| f(w.event_t[e][i])).collect())
                .collect(),
        }),
    }
    .into_metrics(p);
    let status = match s.status {
        layout::STATUS_OK => Status::Ok,
        layout::STATUS_NEWTON => Status::NewtonNotConverged,
        _ => Status::NonFinite,
    };
    Outcome {
        metrics: m.metrics,
        elements: m.elements,
        rings: m.rings,
        events: m.events,
        status,
        steps: s.step as u64,
        rejected_steps: s.rejected as u64,
        newton_iters_max: s.iters_max,
        pullin_margin_s: None,
    }
}
