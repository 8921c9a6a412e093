//! The GPU batch engine: one WGSL invocation integrates one start-up (`shaders/`), with the
//! same Newmark + Newton scheme and streaming metrics as the CPU reference ([`crate::solver`],
//! [`crate::metrics`]), in `f32`.
//!
//! - [`layout`]: the `#[repr(C)]` parameter/state structs mirrored by `shaders/params.wgsl`.
//! - [`GpuContext`]: adapter, device and pipeline, built once and reused for every batch.
//! - [`GpuContext::run`]: a batch of any size in chunks that bound device memory, each chunk
//!   advanced by time-sliced dispatches (a fixed number of steps per dispatch, the state kept in
//!   a device buffer in between) so no dispatch runs long enough to trip a driver watchdog.
//!   Host memory is proportional to the samples, never to the steps.
//! - Two kernels per slice: `main` integrates and only extracts the rainflow reversals into a
//!   per-sample buffer (`steps_per_dispatch + 1` slots, which a slice cannot overflow);
//!   `rainflow` then counts them through the residual stack. The counting is the same
//!   algorithm in the same order, out of the integrator's SIMD lanes.
//!
//! Where the device differs from the CPU path:
//! - the rainflow residual stack is bounded ([`layout::RF_STACK`] = 64 reversals); when it is
//!   full, its oldest range is counted as the half cycle the full algorithm would count at
//!   the end, and the oldest point is dropped. This only changes a count when a later reversal
//!   would have closed a cycle through the dropped point; the presets never reach 64
//!   (deepest: 54), and `rf_overflow` in the state says when a sample did;
//! - the fatigue damage is summed with Kahan compensation in `f32`;
//! - the closing of the rainflow history (the pending extreme and the residual half cycles) is
//!   done on the host, in `f64`, from the device's final stack.

pub mod layout;

use crate::engine::Outcome;
use crate::error::{Error, Result};
use crate::metrics::rainflow::Rainflow;
use crate::metrics::{Accumulated, ElementAcc, RAINFLOW_GATE_PU};
use crate::model::SolverParams;
use crate::solver::Status;
use layout::{Control, GpuParams, GpuState, WORKGROUP_SIZE};
use wgpu::util::DeviceExt;

/// The WGSL source (f32): the struct mirror followed by the kernel.
pub const SHADER_SOURCE: &str = concat!(
    include_str!("../../shaders/params.wgsl"),
    include_str!("../../shaders/newmark_batch.wgsl")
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

/// The WGSL source for `precision`: the f64 variant rewrites the `real` alias and the
/// epsilons of `shaders/params.wgsl`.
pub fn shader_source(precision: Precision) -> String {
    match precision {
        Precision::F32 => SHADER_SOURCE.to_string(),
        Precision::F64 => SHADER_SOURCE
            .replace("alias real = f32;", "alias real = f64;")
            .replace(
                "const EPS: real = 1.1920929e-7;",
                "const EPS: real = 2.220446049250313e-16;",
            )
            .replace(
                "const SQRT_EPS: real = 3.4526698e-4;",
                "const SQRT_EPS: real = 1.4901161193847656e-8;",
            ),
    }
}

/// Default number of Newmark steps per dispatch.
pub const STEPS_PER_DISPATCH: u32 = 1024;

/// Reversal-buffer slots per sample for a slice of `steps` steps: a step yields at most one
/// reversal, and the start one more, so the buffer never overflows.
pub fn rev_cap(steps: u32) -> u32 {
    steps.max(1) + 1
}

/// Largest number of samples per chunk (bounds device memory: about 5 KB a sample in f32 with
/// the reversal buffer).
pub const MAX_CHUNK: usize = 1 << 18;

/// Adapter, device and compute pipeline, built once.
pub struct GpuContext {
    precision: Precision,
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::ComputePipeline,
    rainflow: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    max_binding: u64,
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

impl GpuContext {
    /// Finds an adapter and builds the f32 pipeline; `Ok(None)` when the machine has no
    /// adapter.
    pub fn new() -> Result<Option<Self>> {
        Self::with_precision(Precision::F32)
    }

    /// As [`GpuContext::new`] for `precision`; `f64` on an adapter without `SHADER_F64` is an
    /// error naming the adapter.
    pub fn with_precision(precision: Precision) -> Result<Option<Self>> {
        pollster::block_on(Self::new_async(precision))
    }

    /// The precision of the pipeline.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    async fn new_async(precision: Precision) -> Result<Option<Self>> {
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
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("newmark_batch"),
            source: wgpu::ShaderSource::Wgsl(shader_source(precision).into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("newmark_batch"),
            entries: &[
                storage_entry(0, true),
                storage_entry(1, false),
                storage_entry(3, false),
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
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("newmark_batch"),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
        let rainflow = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("rainflow"),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some("rainflow"),
            compilation_options: Default::default(),
            cache: None,
        });
        let max_binding = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        Ok(Some(Self {
            precision,
            device,
            queue,
            pipeline,
            rainflow,
            layout,
            max_binding,
            info,
        }))
    }

    /// `name (driver, backend)` of the adapter.
    pub fn describe(&self) -> String {
        let i = &self.info;
        format!(
            "{} ({} {}, {:?})",
            i.name, i.driver, i.driver_info, i.backend
        )
    }

    /// Samples per chunk for this device.
    pub fn chunk_len(&self) -> usize {
        let by_state = (self.max_binding / std::mem::size_of::<GpuState<f64>>() as u64) as usize;
        let by_revs = (self.max_binding / (8 * rev_cap(STEPS_PER_DISPATCH) as u64)) as usize;
        by_state
            .min(by_revs)
            .clamp(WORKGROUP_SIZE as usize, MAX_CHUNK)
    }

    /// Integrates every sample; `progress(done)` is called after each dispatch with an
    /// estimate of the samples done (progress bars).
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
    {
        let mut out = Vec::with_capacity(params.len());
        for chunk in params.chunks(self.chunk_len()) {
            let gp: Vec<GpuParams<R>> = chunk
                .iter()
                .map(|p| GpuParams::from_params(&convert(p)))
                .collect::<Result<Vec<_>>>()?
                .into_iter()
                .collect();
            let done = out.len();
            let states = self.run_chunk(&gp, steps_per_dispatch, &mut |f| {
                progress(done + (f * chunk.len() as f64) as usize)
            })?;
            out.extend(states.iter().zip(chunk).map(|(s, p)| outcome(s, p)));
            progress(out.len());
        }
        Ok(out)
    }

    /// Runs one chunk to completion and returns the final device states; `progress(fraction)`
    /// after each dispatch.
    pub fn run_chunk<R: layout::DeviceFloat>(
        &self,
        gp: &[GpuParams<R>],
        steps_per_dispatch: u32,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Vec<GpuState<R>>>
    where
        GpuParams<R>: bytemuck::Pod,
        GpuState<R>: bytemuck::Pod,
    {
        let n = gp.len();
        if n == 0 {
            return Ok(vec![]);
        }
        let d = &self.device;
        let params_buf = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::cast_slice(gp),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let zero_states = vec![<GpuState<R> as bytemuck::Zeroable>::zeroed(); n];
        let state_buf = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("states"),
            contents: bytemuck::cast_slice(&zero_states),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        });
        drop(zero_states);
        let ctrl = Control {
            n_samples: n as u32,
            steps_per_dispatch: steps_per_dispatch.max(1),
            rev_cap: rev_cap(steps_per_dispatch),
            pad1: 0,
        };
        let ctrl_buf = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("control"),
            contents: bytemuck::bytes_of(&ctrl),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let revs_buf = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("reversals"),
            size: (n * ctrl.rev_cap as usize * std::mem::size_of::<R>()) as u64,
            usage: wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        });
        let size = (n * std::mem::size_of::<GpuState<R>>()) as u64;
        let readback = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("newmark_batch"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: params_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: state_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: ctrl_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: revs_buf.as_entire_binding(),
                },
            ],
        });
        let max_steps = gp.iter().map(|p| p.max_steps).max().unwrap_or(0);
        let dispatches = max_steps.div_ceil(ctrl.steps_per_dispatch).max(1);
        let groups = (n as u32).div_ceil(WORKGROUP_SIZE);
        for k in 0..dispatches {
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
                pass.set_pipeline(&self.pipeline);
                pass.dispatch_workgroups(groups, 1, 1);
                pass.set_pipeline(&self.rainflow);
                pass.dispatch_workgroups(groups, 1, 1);
            }
            if k + 1 == dispatches {
                enc.copy_buffer_to_buffer(&state_buf, 0, &readback, 0, size);
            }
            self.queue.submit([enc.finish()]);
            d.poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: None,
            })
            .map_err(|e| Error::Numerical(format!("GPU poll failed: {e}")))?;
            progress((k + 1) as f64 / dispatches as f64);
        }
        let slice = readback.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        d.poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: None,
        })
        .map_err(|e| Error::Numerical(format!("GPU poll failed: {e}")))?;
        rx.recv()
            .map_err(|e| Error::Numerical(format!("GPU readback lost: {e}")))?
            .map_err(|e| Error::Numerical(format!("GPU readback failed: {e}")))?;
        let states = {
            let view = slice
                .get_mapped_range()
                .map_err(|e| Error::Numerical(format!("GPU map failed: {e}")))?;
            bytemuck::cast_slice::<u8, GpuState<R>>(&view).to_vec()
        };
        readback.unmap();
        Ok(states)
    }
}

/// The `f64` parameters rounded to `f32`.
pub fn cast_params(p: &SolverParams<f64>) -> SolverParams<f32> {
    p.cast()
}

/// The metrics of a finished device state (the rainflow history is closed here, in `f64`).
pub fn outcome<R: layout::DeviceFloat>(s: &GpuState<R>, p: &SolverParams<f64>) -> Outcome {
    let f = |x: R| x.f64();
    let opt = |x: R| (x >= R::zero()).then_some(x.f64());
    let len = (s.rf_len as usize).min(layout::RF_STACK);
    let stack: Vec<f64> = s.rf_stack[..len].iter().map(|&x| x.f64()).collect();
    let sn = &p.fatigue[0];
    let mut rf = Rainflow::resume(
        RAINFLOW_GATE_PU,
        sn.basquin_exponent,
        sn.reference_amplitude_pu,
        sn.reference_cycles,
        &stack,
        f(s.rf_cycles),
        f(s.rf_damage) - f(s.rf_damage_c),
    )
    .with_endurance(sn.endurance_limit_pu);
    if s.rf_dir != 0 {
        rf.push_reversal(f(s.rf_cand));
    }
    let (cycles, damage) = rf.finish();
    let m = Accumulated {
        elements: vec![ElementAcc {
            max_pp_rad: f(s.max_pp),
            max_abs_rad: f(s.max_abs),
            max_torque_nm: f(s.max_tc),
            max_elastic_nm: f(s.max_ts),
            max_dynamic_nm: f(s.max_dyn),
        }],
        max_ring_rad: p
            .ring_nodes()
            .map(|i| {
                if p.parent[i] == 0 {
                    f(s.max_psi_m)
                } else {
                    f(s.max_psi_c)
                }
            })
            .collect(),
        first_transient_s: opt(s.first_transient),
        last_transient_s: opt(s.last_transient),
        t_cross_s: opt(s.t_cross),
        t_pullin_s: opt(s.t_pullin),
        left_fit_range: s.left_fit != 0,
        fatigue: vec![(cycles, damage)],
    }
    .into_metrics(p);
    let status = match s.status {
        1 => Status::Ok,
        2 => Status::NewtonNotConverged,
        _ => Status::NonFinite,
    };
    Outcome {
        metrics: m.metrics,
        elements: m.elements,
        rings: m.rings,
        status,
        steps: s.step as u64,
        newton_iters_max: s.iters_max,
    }
}
