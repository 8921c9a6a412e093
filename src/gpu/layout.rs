//! The structs that cross to the device, `#[repr(C)]` and bytemuck-`Pod`, mirrored field by
//! field by `shaders/params.wgsl`. Only 4-byte scalars and fixed arrays of them: no `vec3`, no
//! implicit padding. `tests/it/shaders.rs` checks every WGSL member offset and struct size
//! against [`GpuParams::field_offsets`] / [`GpuState::field_offsets`] with naga, without a GPU.

use crate::model::SolverParams;

/// Depth of the device's bounded rainflow residual stack (`RF_STACK` in the WGSL). The deepest
/// residual of the presets' start-ups on the CPU is 54 (paper-fig08).
pub const RF_STACK: usize = 64;

/// Invocations per workgroup of `newmark_batch.wgsl`.
pub const WORKGROUP_SIZE: u32 = 64;

/// Flag bit: motor ring present.
pub const FLAG_RING_M: u32 = 1;
/// Flag bit: compressor ring present.
pub const FLAG_RING_C: u32 = 2;
/// Flag bit: polynomial rubber.
pub const FLAG_POLY: u32 = 4;

/// Sentinel for "never" in device floats (WGSL may assume no infinities).
pub const NEVER: f32 = 3.0e38;

/// A float type the device structs can carry (`f32`, or `f64` with `SHADER_F64`).
pub trait DeviceFloat: crate::model::Real + bytemuck::Pod {}
impl DeviceFloat for f32 {}
impl DeviceFloat for f64 {}

macro_rules! gpu_struct {
    ($(#[$m:meta])* pub struct $name:ident<R> { $( $(#[$fm:meta])* pub $field:ident : $ty:ty ),* $(,)? }) => {
        $(#[$m])*
        ///
        /// Generic over the device float `R`; every float field precedes every integer field
        /// and the integer fields come in even numbers, so neither `f32` nor `f64` leaves
        /// padding (checked at compile time below, which is what makes `Pod` sound).
        #[repr(C)]
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct $name<R> { $( $(#[$fm])* pub $field: $ty ),* }
        impl<R: DeviceFloat> $name<R> {
            /// Every field's name and byte offset, in declaration order.
            pub fn field_offsets() -> Vec<(&'static str, usize)> {
                vec![ $( (stringify!($field), std::mem::offset_of!($name<R>, $field)) ),* ]
            }
        }
        const _: () = {
            #[allow(dead_code)]
            type T32 = $name<f32>;
            type T64 = $name<f64>;
            assert!(std::mem::size_of::<T32>() == 0 $( + { #[allow(dead_code)] type R = f32; std::mem::size_of::<$ty>() } )*);
            assert!(std::mem::size_of::<T64>() == 0 $( + { #[allow(dead_code)] type R = f64; std::mem::size_of::<$ty>() } )*);
        };
        // SAFETY: repr(C), only plain scalars and arrays of them, no padding (asserted above).
        unsafe impl bytemuck::Zeroable for $name<f32> {}
        unsafe impl bytemuck::Pod for $name<f32> {}
        unsafe impl bytemuck::Zeroable for $name<f64> {}
        unsafe impl bytemuck::Pod for $name<f64> {}
    };
    ($(#[$m:meta])* pub struct $name:ident { $( $(#[$fm:meta])* pub $field:ident : $ty:ty ),* $(,)? }) => {
        $(#[$m])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
        pub struct $name { $( $(#[$fm])* pub $field: $ty ),* }
        impl $name {
            /// Every field's name and byte offset, in declaration order.
            pub fn field_offsets() -> Vec<(&'static str, usize)> {
                vec![ $( (stringify!($field), std::mem::offset_of!($name, $field)) ),* ]
            }
        }
    };
}

gpu_struct! {
    /// One start-up's parameters on the device: [`SolverParams<f32>`] flattened.
    pub struct GpuParams<R> {
        /// Node inertias.
        pub inertia: [R; 4],
        /// Ring stiffness.
        pub ring_stiffness: [R; 2],
        /// Ring damping.
        pub ring_damping: [R; 2],
        /// `K_G`.
        pub gear_stiffness: R,
        /// `1/C_G` (0 rigid).
        pub gear_damping_inv: R,
        /// Linear `K_R`.
        pub rubber_stiffness: R,
        /// `1/M`.
        pub inv_magnifier: R,
        /// `2 pi f_floor`.
        pub damping_floor_rad_s: R,
        /// `T_r`.
        pub rated_torque: R,
        /// `w_syn`.
        pub w_syn: R,
        /// `2 w_l`.
        pub two_w_line: R,
        /// Poles.
        pub poles: R,
        /// Step.
        pub dt: R,
        /// Pull-in speed.
        pub w_pullin: R,
        /// Crossing speed ([`NEVER`] if none).
        pub w_cross: R,
        /// Newton tolerance.
        pub newton_tol: R,
        /// `J_ms/J_tot`.
        pub motor_side_fraction: R,
        /// `0.5 T_r`.
        pub transient_threshold: R,
        /// Basquin exponent.
        pub basquin_exponent: R,
        /// `N_ref`.
        pub reference_cycles: R,
        /// `S_ref`.
        pub reference_amplitude_pu: R,
        /// Endurance limit [p.u. amplitude] (0: none).
        pub endurance_limit_pu: R,
        /// Fit range [rad].
        pub fit_range_rad: R,
        /// Rainflow hysteresis gate [p.u.].
        pub rainflow_gate_pu: R,
        /// Centre of the torque curves' shifted variable.
        pub curve_center: R,
        /// Inverse half width of the torque curves' interval.
        pub curve_inv_half_width: R,
        /// Centre of the rubber curve's shifted variable [deg].
        pub rubber_center: R,
        /// Inverse half width of the rubber curve's interval [1/deg].
        pub rubber_inv_half_width: R,
        /// Rubber polynomial (shifted variable).
        pub rubber_poly: [R; 9],
        /// Average torque.
        pub torque_avg: [R; 9],
        /// Oscillating torque.
        pub torque_osc: [R; 9],
        /// Load torque.
        pub torque_load: [R; 9],
        /// [`FLAG_RING_M`] | [`FLAG_RING_C`] | [`FLAG_POLY`].
        pub flags: u32,
        /// Newton iteration bound.
        pub newton_max_iter: u32,
        /// `round(t_end/dt)`.
        pub max_steps: u32,
        /// Padding.
        pub pad0: u32,
    }
}

gpu_struct! {
    /// One start-up's integration state and metric accumulators, kept on the device between
    /// time-sliced dispatches and read back at the end.
    pub struct GpuState<R> {
        /// Generalised displacements (`q[0]` unused: no absolute angle is kept).
        pub q: [R; 4],
        /// Generalised velocities.
        pub v: [R; 4],
        /// Generalised accelerations.
        pub a: [R; 4],
        /// High part of `q` (split accumulation).
        pub q_hi: [R; 4],
        /// Low part of `q`.
        pub q_lo: [R; 4],
        /// High part of `v`.
        pub v_hi: [R; 4],
        /// Low part of `v`.
        pub v_lo: [R; 4],
        /// Wrapped excitation phase.
        pub theta: R,
        /// Last rubber share.
        pub d_prev: R,
        /// Twist of the last rubber share.
        pub delta_prev: R,
        /// Pull-in time (-1 none).
        pub t_pullin: R,
        /// Previous twist.
        pub prev_delta: R,
        /// Last turning point.
        pub last_turn: R,
        /// Max p-p twist [rad].
        pub max_pp: R,
        /// Max abs twist [rad].
        pub max_abs: R,
        /// Max total coupling torque [N m].
        pub max_tc: R,
        /// Max elastic torque [N m].
        pub max_ts: R,
        /// Max dynamic torque [N m].
        pub max_dyn: R,
        /// Max motor-ring deflection [rad].
        pub max_psi_m: R,
        /// Max compressor-ring deflection [rad].
        pub max_psi_c: R,
        /// First transient instant (-1 none).
        pub first_transient: R,
        /// Last transient instant (-1 none).
        pub last_transient: R,
        /// Previous motor speed.
        pub prev_w1: R,
        /// Previous time.
        pub prev_t: R,
        /// Crossing time (-1 none).
        pub t_cross: R,
        /// Rainflow: last reversal.
        pub rf_last_rev: R,
        /// Rainflow: pending extreme.
        pub rf_cand: R,
        /// Rainflow: counted cycles.
        pub rf_cycles: R,
        /// Rainflow: Miner damage (Kahan sum).
        pub rf_damage: R,
        /// Rainflow: Kahan compensation.
        pub rf_damage_c: R,
        /// Rainflow: residual stack.
        pub rf_stack: [R; RF_STACK],
        /// Accepted steps.
        pub step: u32,
        /// 0 running, 1 ok, 2 Newton not converged, 3 non-finite.
        pub status: u32,
        /// Largest Newton count.
        pub iters_max: u32,
        /// Direction of the twist.
        pub dir: i32,
        /// Whether a turning point exists.
        pub has_turn: u32,
        /// Left the fit range.
        pub left_fit: u32,
        /// Rainflow started.
        pub rf_started: u32,
        /// Rainflow direction.
        pub rf_dir: i32,
        /// Rainflow stack length.
        pub rf_len: u32,
        /// Times the bounded stack overflowed.
        pub rf_overflow: u32,
        /// Reversals written to the reversal buffer in this slice, not yet counted.
        pub rev_n: u32,
        /// Padding.
        pub pad1: u32,
    }
}

gpu_struct! {
    /// Per-dispatch control (uniform).
    pub struct Control {
        /// Samples in this chunk.
        pub n_samples: u32,
        /// Steps per dispatch.
        pub steps_per_dispatch: u32,
        /// Reversal-buffer slots per sample (`steps_per_dispatch + 1`).
        pub rev_cap: u32,
        /// Padding.
        pub pad1: u32,
    }
}

impl<R: DeviceFloat> GpuParams<R> {
    /// Flattens the solver parameters; `max_steps = round(t_end/dt)` as on the CPU.
    ///
    /// The kernel integrates the paper's two-inertia layout (motor, compressor, one coupling,
    /// up to one ring on each); any other train is refused with an error naming the CPU
    /// backends, which take every tree.
    pub fn from_params(p: &SolverParams<R>) -> crate::error::Result<Self> {
        let zero = R::zero();
        let rings: Vec<usize> = p.ring_nodes().collect();
        let host = |h: usize| rings.iter().filter(|&&i| p.parent[i] == h).count();
        let paper_shape = p.n_train == 2
            && p.n_couplings == 1
            && p.couplings[0].node == 1
            && p.damping[1] == zero
            && p.ratio[1] == R::one()
            && p.n_fatigue == 1
            && p.load_share[1] == R::one()
            && host(0) <= 1
            && host(1) <= 1
            && host(0) + host(1) == rings.len();
        if !paper_shape {
            return Err(crate::error::Error::Numerical(
                "the GPU kernel integrates the paper's two-inertia train (motor, coupling, compressor, a ring on either); run this train on --backend cpu or cpu-f32".into(),
            ));
        }
        let ring = |h: usize| rings.iter().copied().find(|&i| p.parent[i] == h);
        let pick =
            |h: usize, a: &[R; crate::model::params::MAX_NODES]| ring(h).map_or(zero, |i| a[i]);
        let flag = |on: bool, bit: u32| if on { bit } else { 0 };
        let cp = &p.couplings[0];
        let flags = flag(ring(0).is_some(), FLAG_RING_M)
            | flag(ring(1).is_some(), FLAG_RING_C)
            | flag(cp.polynomial, FLAG_POLY);
        let sn = &p.fatigue[0];
        Ok(Self {
            inertia: [
                p.inertia[0],
                p.inertia[1],
                pick(0, &p.inertia),
                pick(1, &p.inertia),
            ],
            ring_stiffness: [pick(0, &p.stiffness), pick(1, &p.stiffness)],
            ring_damping: [pick(0, &p.damping), pick(1, &p.damping)],
            gear_stiffness: cp.gear_stiffness,
            gear_damping_inv: cp.gear_damping_inv,
            rubber_stiffness: cp.rubber_stiffness,
            inv_magnifier: cp.inv_magnifier,
            damping_floor_rad_s: p.damping_floor_rad_s[1],
            rated_torque: p.rated_torque,
            w_syn: p.w_syn,
            two_w_line: p.two_w_line,
            poles: p.poles,
            dt: p.dt,
            w_pullin: p.w_pullin,
            w_cross: if p.w_cross.is_finite() {
                p.w_cross
            } else {
                R::c(NEVER as f64)
            },
            newton_tol: p.newton_tol,
            motor_side_fraction: R::one() - p.sub_inertia_fraction[1],
            transient_threshold: p.transient_threshold,
            basquin_exponent: sn.basquin_exponent,
            reference_cycles: sn.reference_cycles,
            reference_amplitude_pu: sn.reference_amplitude_pu,
            endurance_limit_pu: sn.endurance_limit_pu,
            fit_range_rad: p.fit_range_rad,
            rainflow_gate_pu: R::c(crate::metrics::RAINFLOW_GATE_PU),
            curve_center: p.torque_avg.center,
            curve_inv_half_width: p.torque_avg.inv_half_width,
            rubber_center: cp.rubber_poly.center,
            rubber_inv_half_width: cp.rubber_poly.inv_half_width,
            rubber_poly: cp.rubber_poly.c,
            torque_avg: p.torque_avg.c,
            torque_osc: p.torque_osc.c,
            torque_load: p.torque_load.c,
            flags,
            newton_max_iter: p.newton_max_iter,
            max_steps: (p.t_end / p.dt).round().f64() as u32,
            pad0: 0,
        })
    }
}
