//! The structs and constants that cross to the device, and the generator of their WGSL mirror.
//!
//! Every struct here is `#[repr(C)]` and bytemuck-`Pod`, made of 4-byte (or, for the `f64`
//! variant, 8-byte) scalars and fixed arrays of them: no `vec3`, no implicit padding. The Rust
//! side is the source of truth: [`params_wgsl`] renders `shaders/params.wgsl` (the WGSL
//! structs, field by field from the table each [`gpu_struct!`] builds, every shared constant,
//! the pipeline-overridable constants of the tree structure and their lookup functions).
//! `engine/tests/engine/shaders.rs` fails when the committed file differs from the rendered text
//! (`TORSIM_BLESS=1 cargo test --release -p torsim-engine-tests --test engine shaders_params_wgsl_is_generated` rewrites
//! it), and checks every WGSL member offset and struct size against
//! [`GpuParams::field_offsets`] & co. with naga, without a GPU.
//!
//! # The tree on the device
//!
//! [`GpuParams`] holds the numbers of one start-up in the [`SolverParams`] layout (per node
//! arrays of [`MAX_NODES`], per coupling slot, per fatigue slot). The *structure* of the tree
//! (node count, parents, element kinds, which nodes are loaded, fatigue nodes) is not in it:
//! it is a [`Topology`], the pipeline key: its loops over the tree are unrolled in the WGSL
//! text ([`super::specialise`]) and its words are set as WGSL `override` constants, so every
//! index, parent and element-kind branch is a constant and the per-node arrays stay in
//! registers, as they did in the old fixed four-node kernel. One module and pipeline pair is
//! built per topology in use (a jittered batch or a study has one; the paper's linear and
//! non-linear dual trains share one, the rubber law being a per-sample flag), and a batch is
//! run in groups of samples that share it.

use super::Precision;
use crate::model::drive::{MAX_RAMP_COMPONENTS as RC, MAX_RAMP_POINTS as RP};
use crate::model::machine::STAR_STAGE;
use crate::model::params::{
    switch, SolverParams, AXIS_WINDINGS, LOAD_TANH_SPEED, MAX_COUPLINGS, MAX_EVENTS, MAX_FATIGUE,
    MAX_NODES, MAX_SWITCHES, NO_COUPLING,
};
use crate::solver::windings::fx;

/// Depth of the device's bounded rainflow residual stack, per fatigue slot. The deepest
/// residual of the presets' start-ups on the CPU is 54 (paper-fig08); a lightly damped branch
/// shaft of a general train rings down through more (the 8-node parity train's `hs_b`: above
/// 100).
pub const RF_STACK: usize = 256;

/// Invocations per workgroup of both kernels.
pub const WORKGROUP_SIZE: u32 = 64;

/// Sentinel for "never" in device floats (WGSL may assume no infinities).
pub const NEVER: f32 = 3.0e38;

/// [`Topology::node`]: the parent index occupies the low bits.
pub const TOPO_PARENT_MASK: u32 = 0xff;
/// [`Topology::node`]: the element into this node is a coupling (gear coupling + rubber).
pub const TOPO_COUPLING: u32 = 1 << 8;
/// [`Topology::node`]: shift of the coupling slot (2 bits).
pub const TOPO_SLOT_SHIFT: u32 = 9;
/// [`Topology::node`]: a linear element with the dynamic-magnifier damping law.
pub const TOPO_MAGNIFIER: u32 = 1 << 11;
/// [`Topology::node`]: the node carries a share of the load torque.
pub const TOPO_LOADED: u32 = 1 << 12;
/// [`Topology::node`]: the node's condensed Newton row is constant (factored once per
/// dispatch; see `Consts` in `engine/src/solver/newmark.rs`).
pub const TOPO_FIXED: u32 = 1 << 13;
/// [`Topology::node`]: a coupling element whose rubber is polynomial (its series solve is
/// compiled in; [`GpuParams::coupling_flags`] says the same per sample). A CPU adapter runs
/// code under a mask whatever the mask, so a linear rubber's train paid for the series
/// solve's first Newton iteration in every force evaluation: the paper's fig15 ran 1.24 times
/// the steps/s without it (lavapipe, `examples/shader_ab`, outcomes bit-identical).
pub const TOPO_POLY: u32 = 1 << 14;
/// [`GpuParams::coupling_flags`]: polynomial rubber (else linear).
pub const COUPLING_POLY: u32 = 1;

/// [`Control::n_lanes`]: the lane-to-sample map's entry of a lane with no sample left.
pub const NO_SAMPLE: u32 = u32::MAX;
/// Index in the schedule buffer (binding 5) of the count of samples finished.
pub const SCHED_DONE: u32 = 0;
/// Index in the schedule buffer of the next sample a lane takes (host starts it at the lane
/// count: lane `l` starts with sample `l`).
pub const SCHED_NEXT: u32 = 1;

/// Run status on the device: still integrating.
pub const STATUS_RUNNING: u32 = 0;
/// Run status: reached pull-in or `t_end`.
pub const STATUS_OK: u32 = 1;
/// Run status: a Newton iteration hit its bound.
pub const STATUS_NEWTON: u32 = 2;
/// Run status: the state became non-finite.
pub const STATUS_NON_FINITE: u32 = 3;

/// A float type the device structs can carry (`f32`, or `f64` with `SHADER_F64`).
pub trait DeviceFloat: crate::model::Real + bytemuck::Pod + WgslType {}
impl DeviceFloat for f32 {}
impl DeviceFloat for f64 {}

/// The WGSL spelling of a field type (`real` for the device float).
pub trait WgslType {
    /// The type as written in WGSL.
    fn wgsl() -> String;
}
impl WgslType for f32 {
    fn wgsl() -> String {
        "real".into()
    }
}
impl WgslType for f64 {
    fn wgsl() -> String {
        "real".into()
    }
}
impl WgslType for u32 {
    fn wgsl() -> String {
        "u32".into()
    }
}
impl WgslType for i32 {
    fn wgsl() -> String {
        "i32".into()
    }
}
impl<T: WgslType, const N: usize> WgslType for [T; N] {
    fn wgsl() -> String {
        format!("array<{}, {}>", T::wgsl(), N)
    }
}

/// One row of a struct's field table: what the WGSL mirror declares.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WgslField {
    /// Field name (the same in Rust and WGSL).
    pub name: &'static str,
    /// WGSL type (`real`, `u32`, `array<real, 20>`, ...).
    pub ty: String,
    /// The field's doc comment, first line.
    pub doc: &'static str,
}

/// Declares a device struct: `#[repr(C)]`, `Pod`, its field offsets and its WGSL field table.
macro_rules! gpu_struct {
    ($(#[doc = $d:literal])* pub struct $name:ident<R> { $( $(#[doc = $fd:literal])* pub $field:ident : $ty:ty ),* $(,)? }) => {
        $(#[doc = $d])*
        ///
        /// Generic over the device float `R`; every float field precedes every integer field
        /// and the integer fields come in even numbers, so neither `f32` nor `f64` leaves
        /// padding (checked at compile time below, which is what makes `Pod` sound).
        #[repr(C)]
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct $name<R> { $( $(#[doc = $fd])* pub $field: $ty ),* }
        impl<R: DeviceFloat> $name<R> {
            /// Every field's name and byte offset, in declaration order.
            pub fn field_offsets() -> Vec<(&'static str, usize)> {
                vec![ $( (stringify!($field), std::mem::offset_of!($name<R>, $field)) ),* ]
            }
            /// Every field's name, WGSL type and doc line, in declaration order.
            pub fn wgsl_fields() -> Vec<WgslField> {
                vec![ $( WgslField {
                    name: stringify!($field),
                    ty: <$ty as WgslType>::wgsl(),
                    doc: first_doc(&[$($fd),*]),
                } ),* ]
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
    ($(#[doc = $d:literal])* pub struct $name:ident { $( $(#[doc = $fd:literal])* pub $field:ident : $ty:ty ),* $(,)? }) => {
        $(#[doc = $d])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
        pub struct $name { $( $(#[doc = $fd])* pub $field: $ty ),* }
        impl $name {
            /// Every field's name and byte offset, in declaration order.
            pub fn field_offsets() -> Vec<(&'static str, usize)> {
                vec![ $( (stringify!($field), std::mem::offset_of!($name, $field)) ),* ]
            }
            /// Every field's name, WGSL type and doc line, in declaration order.
            pub fn wgsl_fields() -> Vec<WgslField> {
                vec![ $( WgslField {
                    name: stringify!($field),
                    ty: <$ty as WgslType>::wgsl(),
                    doc: first_doc(&[$($fd),*]),
                } ),* ]
            }
        }
    };
}

fn first_doc(lines: &[&'static str]) -> &'static str {
    lines.first().map_or("", |l| l.trim())
}

gpu_struct! {
    /// One start-up's numbers on the device: [`SolverParams`] in the device float, per node
    /// (train nodes then rings; per-element arrays indexed by the element's child node), per
    /// coupling slot and per fatigue slot. The tree's structure is the pipeline's
    /// [`Topology`].
    pub struct GpuParams<R> {
        /// Referred node inertias [kg m^2].
        pub inertia: [R; MAX_NODES],
        /// Share of the load torque on each node.
        pub load_share: [R; MAX_NODES],
        /// Referred linear stiffness of the element into each node [N m/rad].
        pub stiffness: [R; MAX_NODES],
        /// Referred constant damping of the element into each node [N m s/rad].
        pub damping: [R; MAX_NODES],
        /// Referred `K'/M` of a magnifier-law element [N m/rad].
        pub magnifier_stiffness: [R; MAX_NODES],
        /// Damping frequency floor of each element [rad/s].
        pub damping_floor_rad_s: [R; MAX_NODES],
        /// Speed ratio of each element's shaft.
        pub ratio: [R; MAX_NODES],
        /// `J'_sub / J'_tot` of each element.
        pub sub_inertia_fraction: [R; MAX_NODES],
        /// Coupling slots: `K_G` [N m/rad].
        pub gear_stiffness: [R; MAX_COUPLINGS],
        /// Coupling slots: `1/C_G` (0: rigid gear damper).
        pub gear_damping_inv: [R; MAX_COUPLINGS],
        /// Coupling slots: linear `K_R` [N m/rad].
        pub rubber_stiffness: [R; MAX_COUPLINGS],
        /// Coupling slots: `1/M`.
        pub inv_magnifier: [R; MAX_COUPLINGS],
        /// Coupling slots: centre of the rubber curve's shifted variable [deg].
        pub rubber_center: [R; MAX_COUPLINGS],
        /// Coupling slots: inverse half width of the rubber curve's interval [1/deg].
        pub rubber_inv_half_width: [R; MAX_COUPLINGS],
        /// Coupling slots: rubber polynomial in the shifted variable (descending powers).
        pub rubber_poly: [[R; 9]; MAX_COUPLINGS],
        /// Fatigue slots: Basquin exponent.
        pub basquin_exponent: [R; MAX_FATIGUE],
        /// Fatigue slots: `N_ref`.
        pub reference_cycles: [R; MAX_FATIGUE],
        /// Fatigue slots: `S_ref` [p.u.].
        pub reference_amplitude_pu: [R; MAX_FATIGUE],
        /// Fatigue slots: endurance limit [p.u. amplitude] (0: none).
        pub endurance_limit_pu: [R; MAX_FATIGUE],
        /// Fatigue slots: mean-stress correction (0 none, 1 Goodman, 2 Gerber).
        pub mean_stress: [R; MAX_FATIGUE],
        /// Fatigue slots: `1 / S_u` [1/p.u.] (0: no correction).
        pub inv_ultimate_pu: [R; MAX_FATIGUE],
        /// Fatigue slots: 1 with an S-N curve (damage counted), 0 for a vibratory rating only.
        pub has_sn: [R; MAX_FATIGUE],
        /// Fatigue slots: vibratory rating `T_KW` [referred p.u. amplitude] (0: none).
        pub vibratory_pu: [R; MAX_FATIGUE],
        /// Average motor torque [N m] (shifted variable).
        pub torque_avg: [R; 9],
        /// Oscillating motor torque amplitude [N m].
        pub torque_osc: [R; 9],
        /// Load torque [N m].
        pub torque_load: [R; 9],
        /// Centre of the torque curves' shifted variable.
        pub curve_center: R,
        /// Inverse half width of the torque curves' interval.
        pub curve_inv_half_width: R,
        /// `T_r` [N m].
        pub rated_torque: R,
        /// `w_syn` [rad/s].
        pub w_syn: R,
        /// `2 w_l` [rad/s].
        pub two_w_line: R,
        /// Number of poles.
        pub poles: R,
        /// The step's phase advances by `phase_k (phase_w dt - dphi_0)`: the curves'
        /// excitation phase (`poles`, `w_syn`), or a winding model's supply angle from the
        /// rotor's d axis (the pole pairs, the supply's synchronous speed).
        pub phase_w: R,
        /// See `phase_w`.
        pub phase_k: R,
        /// Time step [s] (adaptive: the first step).
        pub dt: R,
        /// Smallest step, the time quantum [s] (fixed steps: `dt`).
        pub dt_min: R,
        /// Local error tolerance of the adaptive step.
        pub step_tol: R,
        /// Largest adaptive step times `|w_exc|` [rad].
        pub exc_cap: R,
        /// Inverse error scale of each generalised coordinate.
        pub err_inv_scale: [R; MAX_NODES],
        /// Pull-in motor speed [rad/s].
        pub w_pullin: R,
        /// Crossing motor speed [rad/s] (`NEVER` if none).
        pub w_cross: R,
        /// Relative Newton tolerance.
        pub newton_tol: R,
        /// Reference acceleration of the Newton test [rad/s^2].
        pub a_ref: R,
        /// Dynamic-torque threshold of the transient window [N m].
        pub transient_threshold: R,
        /// Rubber fit range [rad].
        pub fit_range_rad: R,
        /// A drive's ramp ([`crate::model::params::DriveParams`]; zero without one): the
        /// reference at `t = 0` [rad/s].
        pub drive_w_from: R,
        /// The reference's acceleration on the ramp [rad/s^2].
        pub drive_alpha: R,
        /// The ramp's duration [s].
        pub drive_t_ramp: R,
        /// The speed loop's `K_p` [N m s/rad].
        pub drive_kp: R,
        /// The speed loop's `K_i` [N m/rad].
        pub drive_ki: R,
        /// The loop's integral at `t = 0` [rad].
        pub drive_z0: R,
        /// Each component's `a_c` [rad/s].
        pub drive_a: [R; RC],
        /// Each component's `b_c` [-].
        pub drive_b: [R; RC],
        /// Each component's amplitude table: speeds [rad/s] ascending.
        pub drive_amp_w: [[R; RP]; RC],
        /// ... and amplitudes [N m].
        pub drive_amp_nm: [[R; RP]; RC],
        /// The start's twists per node (referred) [rad].
        pub drive_init_q: [R; MAX_NODES],
        /// The start's polynomial rubber shares [rad].
        pub drive_init_d: [R; MAX_COUPLINGS],
        /// Coupling slots: `COUPLING_POLY` or 0.
        pub coupling_flags: [u32; MAX_COUPLINGS],
        /// Newton iteration bound.
        pub newton_max_iter: u32,
        /// `round(t_end/dt_min)`: the end time in smallest steps.
        pub max_ticks: u32,
        /// 1: adaptive step control, 0: fixed steps.
        pub adaptive: u32,
        /// Step levels above `dt_min`.
        pub levels: u32,
        /// Level of the first step.
        pub level0: u32,
        /// Average-acceleration solves a step (`SolverParams::stages`: 1, or 5 for the
        /// composed step).
        pub stages: u32,
        /// A drive's amplitude tables: points in use per component.
        pub drive_n_pts: [u32; RC],
    }
}

gpu_struct! {
    /// One start-up's integration state, metric accumulators and rainflow reversal extraction,
    /// kept on the device between time-sliced dispatches and read back at the end.
    pub struct GpuState<R> {
        /// Generalised displacements (`q[0]` unused: no absolute angle is kept) [rad].
        pub q: [R; MAX_NODES],
        /// Generalised velocities [rad/s].
        pub v: [R; MAX_NODES],
        /// Generalised accelerations [rad/s^2].
        pub a: [R; MAX_NODES],
        /// High part of `q` (split accumulation).
        pub q_hi: [R; MAX_NODES],
        /// Low part of `q`.
        pub q_lo: [R; MAX_NODES],
        /// High part of `v`.
        pub v_hi: [R; MAX_NODES],
        /// Low part of `v`.
        pub v_lo: [R; MAX_NODES],
        /// Per coupling slot: last rubber share of the physical twist [rad].
        pub d_prev: [R; MAX_COUPLINGS],
        /// Per coupling slot: referred twist at that rubber share [rad].
        pub q_prev: [R; MAX_COUPLINGS],
        /// Per node: previous twist [rad] (the in-step interpolation keeps the previous
        /// step's values, `Prev` in engine/src/metrics/mod.rs).
        pub prev_twist: [R; MAX_NODES],
        /// Per node: previous twist rate [rad/s].
        pub prev_v: [R; MAX_NODES],
        /// Per element: previous elastic torque [N m].
        pub prev_ts: [R; MAX_NODES],
        /// Per element: previous elastic torque rate [N m/s].
        pub prev_dts: [R; MAX_NODES],
        /// Per element: previous total torque [N m].
        pub prev_tt: [R; MAX_NODES],
        /// Per element: previous total torque rate [N m/s].
        pub prev_dtt: [R; MAX_NODES],
        /// Per element: previous dynamic torque (signed) [N m].
        pub prev_dy: [R; MAX_NODES],
        /// Per element: previous load part of the rigid torque [N m].
        pub prev_lpart: [R; MAX_NODES],
        /// Per node: last turning point [rad].
        pub last_turn: [R; MAX_NODES],
        /// Per element: the extremum not yet past the turning-point gate [rad].
        pub turn_cand: [R; MAX_NODES],
        /// Per element: largest consecutive turning-point difference [rad].
        pub max_pp: [R; MAX_NODES],
        /// Per node: largest absolute twist (rings: deflection) [rad].
        pub max_abs: [R; MAX_NODES],
        /// Per element: largest total torque [N m].
        pub max_t: [R; MAX_NODES],
        /// Per element: largest elastic torque [N m].
        pub max_ts: [R; MAX_NODES],
        /// Per element: largest dynamic torque [N m].
        pub max_dyn: [R; MAX_NODES],
        /// Per fatigue slot: last reversal.
        pub rf_last_rev: [R; MAX_FATIGUE],
        /// Per fatigue slot: pending extreme.
        pub rf_cand: [R; MAX_FATIGUE],
        /// Wrapped excitation phase [rad].
        pub theta: R,
        /// Its split accumulation's high part [rad] (`advance_phase`).
        pub theta_hi: R,
        /// Its split accumulation's low part [rad].
        pub theta_lo: R,
        /// Pull-in time [s] (-1: none).
        pub t_pullin: R,
        /// First transient instant [s] (-1: none).
        pub first_transient: R,
        /// Last transient instant [s] (-1: none).
        pub last_transient: R,
        /// Previous motor speed [rad/s].
        pub prev_w0: R,
        /// Previous time [s].
        pub prev_t: R,
        /// Previous motor acceleration [rad/s^2].
        pub prev_a0: R,
        /// Previous motor torque rate [N m/s].
        pub prev_tm_rate: R,
        /// Newton's measured quadratic constant (`solver::newmark`; `NEVER` until measured).
        pub newton_c: R,
        /// Excitation frequency of the last accepted step [rad/s].
        pub w_exc: R,
        /// Crossing time [s] (-1: none).
        pub t_cross: R,
        /// A composed step: the motor speed at its start [rad/s] (`Run::w0_c` in
        /// engine/src/solver/step.rs).
        pub w0_c: R,
        /// ... and the motor acceleration [rad/s^2].
        pub a0_c: R,
        /// A drive's speed loop: its integral `z = int (w_ref - w_rigid) dt` [rad].
        pub drive_z: R,
        /// A drive's components' phases, wrapped, split: high parts [rad].
        pub drive_hi: [R; RC],
        /// ... and low parts [rad].
        pub drive_lo: [R; RC],
        /// Per node: whether a turning point exists.
        pub has_turn: [u32; MAX_NODES],
        /// Per element: the pending extremum's kind (1 a maximum, -1 a minimum, 0 none).
        pub turn_dir: [i32; MAX_NODES],
        /// Per fatigue slot: extraction started.
        pub rf_started: [u32; MAX_FATIGUE],
        /// Per fatigue slot: extraction direction.
        pub rf_dir: [i32; MAX_FATIGUE],
        /// Per fatigue slot: reversals written to the reversal buffer in this slice.
        pub rev_n: [u32; MAX_FATIGUE],
        /// Accepted steps.
        pub step: u32,
        /// Time in smallest steps (`t = ticks dt_min`).
        pub ticks: u32,
        /// Current step level (`dt = dt_min 2^level`).
        pub level: u32,
        /// Consecutive steps below the growth threshold.
        pub calm: u32,
        /// Rejected step attempts.
        pub rejected: u32,
        /// `STATUS_RUNNING`, `STATUS_OK`, `STATUS_NEWTON` or `STATUS_NON_FINITE`.
        pub status: u32,
        /// Largest Newton iteration count.
        pub iters_max: u32,
        /// A polynomial rubber left its fit range.
        pub left_fit: u32,
        /// The initial state has been set up.
        pub started: u32,
        /// A composed step: the substep next taken (0 at a step's start).
        pub sub: u32,
    }
}

gpu_struct! {
    /// One start-up's rainflow counters (the `rainflow` kernel's state), per fatigue slot.
    pub struct GpuRainflow<R> {
        /// Counted cycles (half cycles count 1/2).
        pub cycles: [R; MAX_FATIGUE],
        /// Miner damage (Kahan sum).
        pub damage: [R; MAX_FATIGUE],
        /// Kahan compensation of the damage.
        pub damage_c: [R; MAX_FATIGUE],
        /// Cycles above the vibratory rating (half cycles 1/2).
        pub above: [R; MAX_FATIGUE],
        /// Largest amplitude counted [p.u.].
        pub max_amp: [R; MAX_FATIGUE],
        /// Residual stacks.
        pub stack: [[R; RF_STACK]; MAX_FATIGUE],
        /// Residual stack lengths.
        pub len: [u32; MAX_FATIGUE],
        /// Times each bounded stack overflowed.
        pub overflow: [u32; MAX_FATIGUE],
    }
}

gpu_struct! {
    /// A motor modelled by its windings: one start-up's winding numbers on the device
    /// ([`crate::model::params::WindingParams`] in the device float; SPEC.md 9). Bound only
    /// for a pipeline whose [`Topology::windings`] is set (a curves pipeline binds one zero
    /// entry and never reads it).
    pub struct GpuWindings<R> {
        /// `L^-1` of the d axis with the source inductance, row-major [1/H].
        pub l_inv_d: [R; 9],
        /// `L^-1` of the q axis with the source inductance, row-major [1/H].
        pub l_inv_q: [R; 9],
        /// `L^-1` of the machine alone (terminals shorted), d axis [1/H].
        pub l_inv_md: [R; 9],
        /// `L^-1` of the machine alone, q axis [1/H].
        pub l_inv_mq: [R; 9],
        /// `L^-1` in a star-delta starter's star stage, d axis [1/H].
        pub l_inv_sd: [R; 9],
        /// The same, q axis [1/H].
        pub l_inv_sq: [R; 9],
        /// The d stator's flux with the stator open, `psi_s = open_d . psi_d`.
        pub open_d: [R; AXIS_WINDINGS],
        /// The same, q axis.
        pub open_q: [R; AXIS_WINDINGS],
        /// Resistances of the d windings, the field's with its discharge resistor [ohm].
        pub r_d: [R; AXIS_WINDINGS],
        /// Resistances of the q windings [ohm].
        pub r_q: [R; AXIS_WINDINGS],
        /// When each switching takes effect [s].
        pub switch_t: [R; MAX_SWITCHES],
        /// The source voltage's scale once supplied.
        pub switch_scale: [R; MAX_SWITCHES],
        /// The source voltage's phase shift once supplied [rad].
        pub switch_jump: [R; MAX_SWITCHES],
        /// The fault's resistance of a `SWITCH_FAULTED_*` switching [ohm].
        pub switch_rf: [R; MAX_SWITCHES],
        /// Each event's metrics window: from its start [s] ...
        pub event_from: [R; MAX_EVENTS],
        /// ... to its end plus its window [s].
        pub event_to: [R; MAX_EVENTS],
        /// The field's own resistance, once on its exciter [ohm].
        pub field_resistance: R,
        /// The field voltage once applied [V].
        pub field_voltage: R,
        /// Motor speed at which the field is applied [rad/s] (`NEVER`: not by speed).
        pub field_apply_speed: R,
        /// Source peak phase voltage [V].
        pub source_voltage: R,
        /// Source angular frequency [rad/s].
        pub w_supply: R,
        /// Pole pairs.
        pub pole_pairs: R,
        /// Phase a's source voltage angle at `t = 0` [rad].
        pub switch_on_angle: R,
        /// Source resistance per phase [ohm].
        pub source_resistance: R,
        /// Source inductance per phase [H].
        pub source_inductance: R,
        /// `1 / (6 psi_b step_tol)`: the fluxes' local error per unit of their rates' second
        /// difference (adaptive steps; `flux_error` in engine/src/solver/windings.rs).
        pub err_psi: R,
        /// A running start's motor speed [rad/s] (`WindingParams::running`).
        pub init_speed: R,
        /// Its supply angle from the rotor's d axis [rad].
        pub init_delta: R,
        /// Its fluxes, d windings then q [Wb].
        pub init_psi: [R; 6],
        /// Its twists per node (referred) [rad].
        pub init_q: [R; MAX_NODES],
        /// Its polynomial couplings' rubber shares [rad].
        pub init_d: [R; MAX_COUPLINGS],
        /// What each switching does (`SWITCH_*`).
        pub switch_mode: [u32; MAX_SWITCHES],
        /// Switchings in use.
        pub n_switches: u32,
        /// Events in use.
        pub n_events: u32,
        /// 1 with a field winding (d-axis winding 1).
        pub has_field: u32,
        /// 1 for a salient rotor (one that pulls in).
        pub salient: u32,
        /// The stator's connection at the start (`SWITCH_SUPPLIED`, with `SWITCH_STAR_STAGE`
        /// for a star-delta starter).
        pub start_mode: u32,
        /// 1: the run starts running on its supply from the `init_*` state (else from rest).
        pub running: u32,
    }
}

gpu_struct! {
    /// A motor modelled by its windings: one start-up's winding state and electrical
    /// accumulators on the device (`WindState`, `Connection`, the pull-in rule's memory and
    /// the electrical part of `MetricsObserver`).
    pub struct GpuWindState<R> {
        /// Flux linkages, d windings then q [Wb].
        pub psi: [R; 6],
        /// Their split accumulation's high parts [Wb].
        pub psi_hi: [R; 6],
        /// Their split accumulation's low parts [Wb].
        pub psi_lo: [R; 6],
        /// Their rates at the last accepted step [V].
        pub f: [R; 6],
        /// Field voltage in use [V].
        pub v_f: R,
        /// Supply phase `w_e t + a_on`, wrapped [rad].
        pub theta_s: R,
        /// Its split accumulation's high part [rad].
        pub theta_s_hi: R,
        /// Its split accumulation's low part [rad].
        pub theta_s_lo: R,
        /// Source voltage scale of the connection.
        pub scale: R,
        /// Source phase shift of the connection [rad].
        pub jump: R,
        /// Largest `|T_e|` [N m].
        pub max_te: R,
        /// `T_e` at the last step's end [N m] (the in-step turning point's interpolant).
        pub prev_te: R,
        /// Largest phase current [A].
        pub max_current: R,
        /// Smallest terminal voltage [V].
        pub min_voltage: R,
        /// Since when the speed has stayed within 1e-3 of synchronous [s] (-1: not).
        pub sync_since: R,
        /// The fault's resistance of the connection [ohm].
        pub rf: R,
        /// The source's currents in alpha and beta with a fault fed through a resistance [A].
        pub j: [R; 2],
        /// The flux rates at the start of the last accepted step [V] (adaptive steps' error
        /// estimate).
        pub f_prev: [R; 6],
        /// That step's length [s].
        pub dt_prev: R,
        /// Per event, per element: largest total torque in the event's window [N m].
        pub event_t: [[R; MAX_NODES]; MAX_EVENTS],
        /// Stator connection (`SWITCH_SUPPLIED`, `SWITCH_SHORTED`, `SWITCH_OPEN`; flag `SWITCH_STAR_STAGE`).
        pub mode: u32,
        /// 1 once the field is on its exciter.
        pub field_on: u32,
        /// Next switching to apply.
        pub next_switch: u32,
        /// Padding.
        pub pad_u: u32,
    }
}

gpu_struct! {
    /// Per-dispatch control (uniform).
    pub struct Control {
        /// Samples in this chunk.
        pub n_samples: u32,
        /// Steps per dispatch.
        pub steps_per_dispatch: u32,
        /// Reversal-buffer slots per lane and fatigue slot (`2 steps_per_dispatch + 1`).
        pub rev_cap: u32,
        /// Lanes (invocations that integrate; each takes the chunk's next sample when its
        /// own has ended, at the start of a dispatch).
        pub n_lanes: u32,
    }
}

/// The structure of one start-up's tree and its step control, the pipeline key: samples with equal topologies
/// run in one pipeline, whose `override` constants it sets ([`Topology::constants`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Topology {
    /// Nodes in use (train nodes then rings).
    pub n_nodes: u32,
    /// Train nodes.
    pub n_train: u32,
    /// Coupling slots in use.
    pub n_couplings: u32,
    /// Fatigue slots in use.
    pub n_fatigue: u32,
    /// Child node of the main coupling.
    pub main: u32,
    /// Per node: parent | `TOPO_*` bits | coupling slot << `TOPO_SLOT_SHIFT`.
    pub node: [u32; MAX_NODES],
    /// Per coupling slot: the element's child node.
    pub coupling_node: [u32; MAX_COUPLINGS],
    /// Per fatigue slot: the element's child node.
    pub fatigue_node: [u32; MAX_FATIGUE],
    /// Step control: 1 adaptive, 0 fixed (a pipeline per mode, so a fixed-step kernel holds
    /// no adaptive code: measured 12 % faster on lavapipe).
    pub adaptive: u32,
    /// Average-acceleration solves a step (`SolverParams::stages`; a plain step's pipeline
    /// holds no composition code).
    pub stages: u32,
    /// 1: the explicit step (`integrator = "rk4"`, `SolverParams::explicit`): the pipeline
    /// holds no Newton code, a Newmark pipeline no explicit code.
    pub explicit: u32,
    /// 1: the motor is modelled by its windings (the pipeline binds [`GpuWindings`] and
    /// [`GpuWindState`] and integrates them), 0: the curves model (none of that code).
    pub windings: u32,
    /// 1: a switching can fault the stator (a `short_circuit` event): the faulted stator's
    /// code is compiled in. A CPU adapter runs both sides of every branch under a mask, so
    /// code a start-up cannot reach still costs it every step: without it `sync-dol-start`
    /// ran 41 % more steps/s on lavapipe (`examples/shader_ab`).
    pub wind_fault: u32,
    /// 1: the windings can be in a star-delta starter's star stage.
    pub wind_star: u32,
    /// 1: the start-up has switchings (`[[event]]`s, `field_apply` included): the loop that
    /// takes them is compiled in.
    pub wind_switches: u32,
    /// A drive's ramp (`[drive.ramp]`): its components in use (their loops unrolled), 0
    /// without a drive (none of its code compiled in).
    pub drive: u32,
}

impl Topology {
    /// The structure of `p`. A node's row is constant ([`TOPO_FIXED`]) by the same rule as the
    /// CPU integrator's: a linear element without the magnifier law, no load, and only such
    /// children.
    pub fn of<F: crate::model::Real>(p: &SolverParams<F>) -> Self {
        let zero = F::zero();
        let mut node = [0u32; MAX_NODES];
        let mut children_fixed = [true; MAX_NODES];
        for i in (1..p.n_nodes).rev() {
            let mut d = p.parent[i] as u32;
            let coupling = p.coupling_slot[i] != NO_COUPLING;
            if coupling {
                d |= TOPO_COUPLING | ((p.coupling_slot[i] as u32) << TOPO_SLOT_SHIFT);
                if p.couplings[p.coupling_slot[i]].polynomial {
                    d |= TOPO_POLY;
                }
            } else if p.magnifier_stiffness[i] != zero {
                d |= TOPO_MAGNIFIER;
            }
            let loaded = p.load_share[i] > zero;
            if loaded {
                d |= TOPO_LOADED;
            }
            let own = !coupling && p.magnifier_stiffness[i] == zero && p.load_share[i] == zero;
            if own && children_fixed[i] {
                d |= TOPO_FIXED;
            } else {
                children_fixed[p.parent[i]] = false;
            }
            node[i] = d;
        }
        let mut coupling_node = [0u32; MAX_COUPLINGS];
        for (s, c) in p.couplings[..p.n_couplings].iter().enumerate() {
            coupling_node[s] = c.node as u32;
        }
        let mut fatigue_node = [0u32; MAX_FATIGUE];
        // The connections a winding model's start-up can be in: its first and its switchings'.
        let w = &p.windings;
        let w_modes =
            || std::iter::once(w.start_mode).chain(w.switch_mode[..w.n_switches].iter().copied());
        for (s, f) in p.fatigue[..p.n_fatigue].iter().enumerate() {
            fatigue_node[s] = f.node as u32;
        }
        Self {
            n_nodes: p.n_nodes as u32,
            n_train: p.n_train as u32,
            n_couplings: p.n_couplings as u32,
            n_fatigue: p.n_fatigue as u32,
            main: p.main as u32,
            node,
            coupling_node,
            fatigue_node,
            adaptive: p.adaptive as u32,
            stages: p.stages,
            explicit: p.explicit as u32,
            windings: p.has_windings as u32,
            wind_fault: (p.has_windings
                && w_modes().any(|m| {
                    let base = m & switch::BASE;
                    base == switch::FAULTED_ABC || base == switch::FAULTED_BC
                })) as u32,
            wind_star: (p.has_windings && w_modes().any(|m| m & switch::STAR_STAGE != 0)) as u32,
            wind_switches: (p.has_windings && w.n_switches > 0) as u32,
            drive: if p.has_drive {
                // At least one: a ramp without components still runs its speed loop.
                (p.drive.n_comp as u32).max(1)
            } else {
                0
            },
        }
    }

    /// The pipeline-overridable constants of `shaders/params.wgsl` for this topology.
    pub fn constants(&self) -> Vec<(String, f64)> {
        let mut c = vec![
            ("N_NODES".to_string(), self.n_nodes as f64),
            ("N_TRAIN".to_string(), self.n_train as f64),
            ("N_COUPLINGS".to_string(), self.n_couplings as f64),
            ("N_FATIGUE".to_string(), self.n_fatigue as f64),
            ("MAIN".to_string(), self.main as f64),
            ("STEP_ADAPTIVE".to_string(), self.adaptive as f64),
            ("STEP_STAGES".to_string(), self.stages as f64),
            ("STEP_EXPLICIT".to_string(), self.explicit as f64),
            ("WINDINGS".to_string(), self.windings as f64),
            ("WIND_FAULT".to_string(), self.wind_fault as f64),
            ("WIND_STAR".to_string(), self.wind_star as f64),
            ("WIND_SWITCHES".to_string(), self.wind_switches as f64),
            ("DRIVE".to_string(), self.drive as f64),
        ];
        for (i, &d) in self.node.iter().enumerate() {
            c.push((format!("TOPO_{i}"), d as f64));
        }
        for (s, &n) in self.coupling_node.iter().enumerate() {
            c.push((format!("COUPLING_NODE_{s}"), n as f64));
        }
        for (s, &n) in self.fatigue_node.iter().enumerate() {
            c.push((format!("FATIGUE_NODE_{s}"), n as f64));
        }
        c
    }
}

impl<R: DeviceFloat> GpuParams<R> {
    /// Flattens the solver parameters; `max_ticks = round(t_end/dt_min)` as on the CPU. Every
    /// train that fits [`SolverParams`] fits (the structure goes to [`Topology::of`]).
    pub fn from_params(p: &SolverParams<R>) -> crate::error::Result<Self> {
        let cp = &p.couplings;
        let (phase_w, phase_k) = p.phase_rate();
        let slots = |f: &dyn Fn(usize) -> R| std::array::from_fn(f);
        let fat = &p.fatigue;
        Ok(Self {
            inertia: p.inertia,
            load_share: p.load_share,
            stiffness: p.stiffness,
            damping: p.damping,
            magnifier_stiffness: p.magnifier_stiffness,
            damping_floor_rad_s: p.damping_floor_rad_s,
            ratio: p.ratio,
            sub_inertia_fraction: p.sub_inertia_fraction,
            gear_stiffness: slots(&|s| cp[s].gear_stiffness),
            gear_damping_inv: slots(&|s| cp[s].gear_damping_inv),
            rubber_stiffness: slots(&|s| cp[s].rubber_stiffness),
            inv_magnifier: slots(&|s| cp[s].inv_magnifier),
            rubber_center: slots(&|s| cp[s].rubber_poly.center),
            rubber_inv_half_width: slots(&|s| cp[s].rubber_poly.inv_half_width),
            rubber_poly: std::array::from_fn(|s| cp[s].rubber_poly.c),
            basquin_exponent: std::array::from_fn(|s| fat[s].basquin_exponent),
            reference_cycles: std::array::from_fn(|s| fat[s].reference_cycles),
            reference_amplitude_pu: std::array::from_fn(|s| fat[s].reference_amplitude_pu),
            endurance_limit_pu: std::array::from_fn(|s| fat[s].endurance_limit_pu),
            mean_stress: std::array::from_fn(|s| fat[s].mean_stress),
            inv_ultimate_pu: std::array::from_fn(|s| {
                let u = fat[s].ultimate_pu;
                if u > R::zero() {
                    R::one() / u
                } else {
                    R::zero()
                }
            }),
            has_sn: std::array::from_fn(|s| fat[s].has_sn),
            vibratory_pu: std::array::from_fn(|s| fat[s].vibratory_pu),
            torque_avg: p.torque_avg.c,
            torque_osc: p.torque_osc.c,
            torque_load: p.torque_load.c,
            curve_center: p.torque_avg.center,
            curve_inv_half_width: p.torque_avg.inv_half_width,
            rated_torque: p.rated_torque,
            w_syn: p.w_syn,
            two_w_line: p.two_w_line,
            poles: p.poles,
            phase_w,
            phase_k,
            dt: p.dt,
            dt_min: p.quantum(),
            step_tol: p.step_tol,
            exc_cap: p.exc_cap,
            err_inv_scale: p.err_inv_scale,
            w_pullin: or_never(p.w_pullin),
            w_cross: or_never(p.w_cross),
            newton_tol: p.newton_tol,
            a_ref: p.a_ref,
            transient_threshold: p.transient_threshold,
            fit_range_rad: p.fit_range_rad,
            drive_w_from: p.drive.w_from,
            drive_alpha: p.drive.alpha,
            drive_t_ramp: p.drive.t_ramp,
            drive_kp: p.drive.kp,
            drive_ki: p.drive.ki,
            drive_z0: p.drive.z0,
            drive_a: p.drive.a,
            drive_b: p.drive.b,
            drive_amp_w: p.drive.amp_w,
            drive_amp_nm: p.drive.amp_nm,
            drive_init_q: p.drive.init_q,
            drive_init_d: p.drive.init_d,
            coupling_flags: std::array::from_fn(|s| {
                if s < p.n_couplings && cp[s].polynomial {
                    COUPLING_POLY
                } else {
                    0
                }
            }),
            newton_max_iter: p.newton_max_iter,
            max_ticks: (p.t_end / p.quantum()).round().f64() as u32,
            adaptive: p.adaptive as u32,
            levels: p.levels,
            level0: p.level0,
            stages: p.stages,
            drive_n_pts: p.drive.n_pts.map(|n| n as u32),
        })
    }
}

impl<R: DeviceFloat> GpuWindings<R> {
    /// The winding numbers of `p` (all zero for the curves model).
    pub fn of(p: &SolverParams<R>) -> Self {
        let w = &p.windings;
        Self {
            l_inv_d: w.l_inv_d,
            l_inv_q: w.l_inv_q,
            l_inv_md: w.l_inv_md,
            l_inv_mq: w.l_inv_mq,
            l_inv_sd: w.l_inv_sd,
            l_inv_sq: w.l_inv_sq,
            open_d: w.open_d,
            open_q: w.open_q,
            r_d: w.r_d,
            r_q: w.r_q,
            switch_t: w.switch_t,
            switch_scale: w.switch_scale,
            switch_jump: w.switch_jump,
            switch_rf: w.switch_rf,
            event_from: w.event_from,
            event_to: w.event_to,
            field_resistance: w.field_resistance,
            field_voltage: w.field_voltage,
            field_apply_speed: or_never(w.field_apply_speed),
            source_voltage: w.source_voltage,
            w_supply: w.w_supply,
            pole_pairs: w.pole_pairs,
            switch_on_angle: w.switch_on_angle,
            source_resistance: w.source_resistance,
            source_inductance: w.source_inductance,
            err_psi: crate::solver::windings::err_psi(w, p.step_tol),
            init_speed: w.init_speed,
            init_delta: w.init_delta,
            init_psi: w.init_psi,
            init_q: w.init_q,
            init_d: w.init_d,
            switch_mode: w.switch_mode,
            n_switches: w.n_switches as u32,
            n_events: w.n_events as u32,
            has_field: w.has_field as u32,
            salient: w.salient as u32,
            start_mode: w.start_mode,
            running: w.running as u32,
        }
    }
}

/// `x`, or [`NEVER`] where it is infinite ("never": WGSL may assume no infinities).
fn or_never<R: DeviceFloat>(x: R) -> R {
    if x.is_finite() {
        x
    } else {
        R::c(NEVER as f64)
    }
}

/// A WGSL float literal of `x` in `precision` (shortest round-trip spelling).
fn real_literal(x: f64, precision: Precision) -> String {
    let s = match precision {
        Precision::F32 => format!("{:?}", x as f32),
        Precision::F64 => format!("{x:?}"),
    };
    if s.contains('.') || s.contains('e') {
        s
    } else {
        format!("{s}.0")
    }
}

/// Every constant shared by Rust and WGSL: `(name, WGSL type, value literal, comment)`.
pub fn wgsl_constants(precision: Precision) -> Vec<(&'static str, &'static str, String, String)> {
    let u = |v: u32| format!("{v}u");
    let r = |v: f64| real_literal(v, precision);
    let (eps, sqrt_eps) = match precision {
        Precision::F32 => (f32::EPSILON as f64, (f32::EPSILON as f64).sqrt()),
        Precision::F64 => (f64::EPSILON, f64::EPSILON.sqrt()),
    };
    let min_positive = match precision {
        Precision::F32 => f32::MIN_POSITIVE as f64,
        Precision::F64 => f64::MIN_POSITIVE,
    };
    use crate::model::lanes::{COS_TAYLOR, PIO2_HI, PIO2_LO, SIN_TAYLOR};
    const SIN_NAMES: [&str; 8] = [
        "SIN_C0", "SIN_C1", "SIN_C2", "SIN_C3", "SIN_C4", "SIN_C5", "SIN_C6", "SIN_C7",
    ];
    const COS_NAMES: [&str; 8] = [
        "COS_C0", "COS_C1", "COS_C2", "COS_C3", "COS_C4", "COS_C5", "COS_C6", "COS_C7",
    ];
    let taylor = SIN_NAMES
        .iter()
        .zip(SIN_TAYLOR)
        .map(|(n, c)| {
            (
                *n,
                c,
                "sin_cos: Taylor coefficient of sin (model::lanes::SIN_TAYLOR)",
            )
        })
        .chain(COS_NAMES.iter().zip(COS_TAYLOR).map(|(n, c)| {
            (
                *n,
                c,
                "sin_cos: Taylor coefficient of cos (model::lanes::COS_TAYLOR)",
            )
        }))
        .map(|(n, c, d)| (n, "real", format!("{c:?}"), d.to_string()));
    let mut v = vec![
        ("EPS", "real", r(eps), "machine epsilon of `real`".into()),
        ("SQRT_EPS", "real", r(sqrt_eps), "its square root".into()),
        (
            "MIN_POSITIVE",
            "real",
            r(min_positive),
            "smallest positive normal `real`".into(),
        ),
        (
            "PIO2_HI",
            "real",
            format!("{PIO2_HI:?}"),
            "pi/2 split for argument reduction: PIO2_HI has 24 bits, so k * PIO2_HI is exact"
                .into(),
        ),
        (
            "PIO2_LO",
            "real",
            format!("{PIO2_LO:?}"),
            "pi/2 - PIO2_HI".into(),
        ),
        (
            "SIN_THIRD",
            "real",
            format!("{:?}", crate::model::lanes::SIN_THIRD),
            "sin(2 pi/3): the phases' axes turn by -+ 2 pi/3 (model::lanes::SIN_THIRD)".into(),
        ),
        (
            "PI",
            "real",
            format!("{:?}", std::f64::consts::PI),
            "pi".into(),
        ),
        (
            "TWO_PI",
            "real",
            format!("{:?}", std::f64::consts::TAU),
            "2 pi".into(),
        ),
        (
            "TAU_HI",
            "real",
            r(std::f64::consts::TAU),
            "2 pi rounded to `real`: the high part of the split phases' turn".into(),
        ),
        (
            "TAU_LO",
            "real",
            r(match precision {
                Precision::F32 => {
                    (std::f64::consts::TAU - std::f64::consts::TAU as f32 as f64)
                        + crate::solver::newmark::TAU_LO_64
                }
                Precision::F64 => crate::solver::newmark::TAU_LO_64,
            }),
            "2 pi - TAU_HI (Cody-Waite)".into(),
        ),
        (
            "PHASE_FOLD",
            "real",
            r(crate::solver::newmark::PHASE_FOLD),
            "a split phase's low part is folded beyond this [rad] (solver::newmark)".into(),
        ),
        (
            "PHASE_WRAP_LIMIT",
            "real",
            r(crate::solver::newmark::PHASE_WRAP_LIMIT),
            "a phase beyond this [rad] is a diverged run's (solver::newmark)".into(),
        ),
        (
            "R2D",
            "real",
            format!("{:?}", crate::model::DEG_PER_RAD),
            "degrees per radian".into(),
        ),
        (
            "INV_TANH_SPEED",
            "real",
            r(1.0 / LOAD_TANH_SPEED),
            "1 / LOAD_TANH_SPEED (model::params) [s/rad]".into(),
        ),
        (
            "RF_GATE_PU",
            "real",
            r(crate::metrics::RAINFLOW_GATE_PU),
            "rainflow hysteresis gate [p.u.] (metrics::RAINFLOW_GATE_PU)".into(),
        ),
        (
            "PP_GATE_PU",
            "real",
            r(crate::metrics::PP_GATE_PU),
            "turning-point gate of the peak-to-peak twists [p.u.] (metrics::PP_GATE_PU)".into(),
        ),
        (
            "MEAN_STRESS_FLOOR",
            "real",
            r(crate::model::train::MEAN_STRESS_FLOOR),
            "floor of a mean-stress correction's denominator (model::MeanStress)".into(),
        ),
        (
            "NEVER",
            "real",
            r(NEVER as f64),
            "\"never\" sentinel".into(),
        ),
        (
            "MAX_NODES",
            "u32",
            u(MAX_NODES as u32),
            "nodes per start-up, rings included".into(),
        ),
        (
            "MAX_COUPLINGS",
            "u32",
            u(MAX_COUPLINGS as u32),
            "coupling slots".into(),
        ),
        (
            "MAX_FATIGUE",
            "u32",
            u(MAX_FATIGUE as u32),
            "fatigue (S-N) slots".into(),
        ),
        (
            "RF_STACK",
            "u32",
            u(RF_STACK as u32),
            "rainflow residual stack depth per slot".into(),
        ),
        (
            "WORKGROUP_SIZE",
            "u32",
            u(WORKGROUP_SIZE),
            "invocations per workgroup".into(),
        ),
        (
            "FOLD_STEPS",
            "u32",
            u(crate::solver::newmark::FOLD_STEPS as u32),
            "steps between folds of the split accumulators (solver::newmark)".into(),
        ),
        (
            "GROW_BELOW",
            "real",
            r(crate::solver::newmark::GROW_BELOW),
            "error ratio below which a step may double (solver::newmark)".into(),
        ),
        (
            "GROW_AFTER",
            "u32",
            u(crate::solver::newmark::GROW_AFTER),
            "steps below GROW_BELOW before the step doubles (solver::newmark)".into(),
        ),
        (
            "NEWTON_REFRESH",
            "u32",
            u(crate::solver::newmark::NEWTON_REFRESH),
            "every NEWTON_REFRESH-th step measures Newton's constant (solver::newmark)".into(),
        ),
        (
            "COMPOSE_G1",
            "real",
            r(crate::solver::newmark::COMPOSE_G1),
            "a composed step's substep, as a fraction of the step (solver::newmark)".into(),
        ),
        (
            "COMPOSE_G3",
            "real",
            r(crate::solver::newmark::COMPOSE_G3),
            "a composed step's middle substep, backwards (solver::newmark)".into(),
        ),
        (
            "NEWTON_MARGIN",
            "real",
            r(crate::solver::newmark::NEWTON_MARGIN),
            "safety factor of the one-update error estimate (solver::newmark)".into(),
        ),
        (
            "TOPO_PARENT_MASK",
            "u32",
            u(TOPO_PARENT_MASK),
            "topology word: parent".into(),
        ),
        (
            "TOPO_COUPLING",
            "u32",
            u(TOPO_COUPLING),
            "topology word: coupling element".into(),
        ),
        (
            "TOPO_SLOT_SHIFT",
            "u32",
            u(TOPO_SLOT_SHIFT),
            "topology word: coupling slot shift".into(),
        ),
        (
            "TOPO_MAGNIFIER",
            "u32",
            u(TOPO_MAGNIFIER),
            "topology word: magnifier damping law".into(),
        ),
        (
            "TOPO_LOADED",
            "u32",
            u(TOPO_LOADED),
            "topology word: loaded node".into(),
        ),
        (
            "TOPO_FIXED",
            "u32",
            u(TOPO_FIXED),
            "topology word: constant Newton row".into(),
        ),
        (
            "TOPO_POLY",
            "u32",
            u(TOPO_POLY),
            "topology word: coupling with a polynomial rubber".into(),
        ),
        (
            "COUPLING_POLY",
            "u32",
            u(COUPLING_POLY),
            "coupling flag: polynomial rubber".into(),
        ),
        (
            "NO_SAMPLE",
            "u32",
            u(NO_SAMPLE),
            "lane map: no sample left for the lane".into(),
        ),
        (
            "SCHED_DONE",
            "u32",
            u(SCHED_DONE),
            "schedule buffer: samples finished".into(),
        ),
        (
            "SCHED_NEXT",
            "u32",
            u(SCHED_NEXT),
            "schedule buffer: next sample to take".into(),
        ),
        (
            "SWITCH_SUPPLIED",
            "u32",
            u(switch::SUPPLIED),
            "stator connection: supplied (model::params::switch)".into(),
        ),
        (
            "SWITCH_SHORTED",
            "u32",
            u(switch::SHORTED),
            "stator connection: terminals shorted".into(),
        ),
        (
            "SWITCH_OPEN",
            "u32",
            u(switch::OPEN),
            "stator connection: open".into(),
        ),
        (
            "SWITCH_FAULTED_ABC",
            "u32",
            u(switch::FAULTED_ABC),
            "stator connection: a three-phase fault through a resistance, fed by the source".into(),
        ),
        (
            "SWITCH_FAULTED_BC",
            "u32",
            u(switch::FAULTED_BC),
            "stator connection: a line-to-line fault b-c, fed by the source".into(),
        ),
        (
            "SWITCH_FIELD",
            "u32",
            u(switch::FIELD),
            "switching: the field voltage applied".into(),
        ),
        (
            "SWITCH_STAR_STAGE",
            "u32",
            u(switch::STAR_STAGE),
            "stator connection flag: the windings in star (a star-delta starter's first stage)"
                .into(),
        ),
        (
            "SWITCH_BASE",
            "u32",
            u(switch::BASE),
            "stator connection without its flag".into(),
        ),
        (
            "STAR_VOLTAGE_SCALE",
            "real",
            r(STAR_STAGE.voltage_scale),
            "star stage: source voltage scale (model::machine::STAR_STAGE)".into(),
        ),
        (
            "STAR_PHASE_SHIFT",
            "real",
            r(STAR_STAGE.phase_shift_rad),
            "star stage: source phase shift [rad]".into(),
        ),
        (
            "STAR_IMPEDANCE_SCALE",
            "real",
            r(STAR_STAGE.impedance_scale),
            "star stage: source impedance scale".into(),
        ),
        (
            "MAX_EVENTS",
            "u32",
            u(MAX_EVENTS as u32),
            "electrical events per start-up".into(),
        ),
        (
            "FX_N",
            "u32",
            u(fx::N as u32),
            "a faulted stator's constants per stationary axis (solver::windings::fx)".into(),
        ),
        ("FX_KAPPA", "u32", u(fx::KAPPA as u32), "fx: kappa".into()),
        ("FX_CI", "u32", u(fx::CI as u32), "fx: ci".into()),
        ("FX_CJ", "u32", u(fx::CJ as u32), "fx: cj".into()),
        ("FX_CE0", "u32", u(fx::CE0 as u32), "fx: ce0".into()),
        ("FX_CE1", "u32", u(fx::CE1 as u32), "fx: ce1".into()),
        ("FX_JS", "u32", u(fx::JS as u32), "fx: js".into()),
        ("FX_JT0", "u32", u(fx::JT0 as u32), "fx: jt0".into()),
        ("FX_JT1", "u32", u(fx::JT1 as u32), "fx: jt1".into()),
        ("FX_JN0", "u32", u(fx::JN0 as u32), "fx: jn0".into()),
        ("FX_JN1", "u32", u(fx::JN1 as u32), "fx: jn1".into()),
        ("FX_RF", "u32", u(fx::RF as u32), "fx: rf".into()),
        (
            "STATUS_RUNNING",
            "u32",
            u(STATUS_RUNNING),
            "status: integrating".into(),
        ),
        (
            "STATUS_OK",
            "u32",
            u(STATUS_OK),
            "status: pull-in or t_end".into(),
        ),
        (
            "STATUS_NEWTON",
            "u32",
            u(STATUS_NEWTON),
            "status: Newton not converged".into(),
        ),
        (
            "STATUS_NON_FINITE",
            "u32",
            u(STATUS_NON_FINITE),
            "status: non-finite state".into(),
        ),
    ];
    v.extend(taylor);
    v
}

fn render_struct(out: &mut String, doc: &str, name: &str, fields: &[WgslField]) {
    out.push_str(&format!("// {doc}\nstruct {name} {{\n"));
    for f in fields {
        if !f.doc.is_empty() {
            out.push_str(&format!("    // {}\n", f.doc));
        }
        out.push_str(&format!("    {}: {},\n", f.name, f.ty));
    }
    out.push_str("}\n\n");
}

/// The text of `shaders/params.wgsl` for `precision` (the committed file is the `f32` one;
/// the `f64` kernel is built from the `f64` rendering).
pub fn params_wgsl(precision: Precision) -> String {
    let mut s = String::new();
    s.push_str(
        "// GENERATED by torsim::gpu::layout::params_wgsl from engine/src/gpu/layout.rs: do not edit.\n\
         // Regenerate: TORSIM_BLESS=1 cargo test --release -p torsim-engine-tests --test engine shaders_params_wgsl_is_generated\n\
         //\n\
         // The structs that cross to the device (field by field from the Rust #[repr(C)] types),\n\
         // the constants shared with Rust, and the pipeline-overridable constants of the tree\n\
         // structure (gpu::layout::Topology::constants sets them per pipeline).\n\n",
    );
    let real = match precision {
        Precision::F32 => "f32",
        Precision::F64 => "f64",
    };
    s.push_str(&format!("alias real = {real};\n\n"));
    for (name, ty, value, comment) in wgsl_constants(precision) {
        s.push_str(&format!("// {comment}\nconst {name}: {ty} = {value};\n"));
    }
    s.push_str(
        "\n// Tree structure of the pipeline's start-ups (gpu::layout::Topology). The defaults\n\
         // describe a two-node train (motor, coupling, compressor) for validation only.\n",
    );
    s.push_str("override N_NODES: u32 = 2u;\noverride N_TRAIN: u32 = 2u;\n");
    s.push_str("override N_COUPLINGS: u32 = 1u;\noverride N_FATIGUE: u32 = 1u;\n");
    s.push_str("override MAIN: u32 = 1u;\n");
    s.push_str("// Step control of the pipeline's start-ups: 1 adaptive, 0 fixed.\n");
    s.push_str("override STEP_ADAPTIVE: u32 = 0u;\n");
    s.push_str(
        "// Average-acceleration solves a step: 1, or 5 for the composed step (Suzuki's \
         fractal).\n",
    );
    s.push_str("override STEP_STAGES: u32 = 1u;\n");
    s.push_str(
        "// 1: the explicit step (classical Runge-Kutta of order 4), 0: Newmark with Newton.\n",
    );
    s.push_str("override STEP_EXPLICIT: u32 = 0u;\n");
    s.push_str("// Motor model of the pipeline's start-ups: 1 by its windings, 0 by its curves.\n");
    s.push_str("override WINDINGS: u32 = 0u;\n");
    s.push_str(
        "// What a winding model's start-ups can reach (1: the code is compiled in): a faulted \
         stator,\n// a star stage, switchings.\n",
    );
    s.push_str("override WIND_FAULT: u32 = 1u;\noverride WIND_STAR: u32 = 1u;\n");
    s.push_str("override WIND_SWITCHES: u32 = 1u;\n");
    s.push_str("// A drive's ramp ([drive.ramp]): its components in use, 0 without a drive.\n");
    s.push_str("override DRIVE: u32 = 0u;\n");
    for i in 0..MAX_NODES {
        let default = if i == 1 {
            TOPO_COUPLING | TOPO_LOADED
        } else {
            0
        };
        s.push_str(&format!("override TOPO_{i}: u32 = {default}u;\n"));
    }
    for c in 0..MAX_COUPLINGS {
        let default = if c == 0 { 1 } else { 0 };
        s.push_str(&format!("override COUPLING_NODE_{c}: u32 = {default}u;\n"));
    }
    for f in 0..MAX_FATIGUE {
        let default = if f == 0 { 1 } else { 0 };
        s.push_str(&format!("override FATIGUE_NODE_{f}: u32 = {default}u;\n"));
    }
    s.push_str("\n// Topology word of node i (constant once the pipeline's loops are unrolled).\n");
    s.push_str("fn topo(i: u32) -> u32 {\n    switch i {\n");
    for i in 0..MAX_NODES {
        s.push_str(&format!("        case {i}u: {{ return TOPO_{i}; }}\n"));
    }
    s.push_str("        default: { return 0u; }\n    }\n}\n\n");
    s.push_str("// Child node of the element of coupling slot c.\n");
    s.push_str("fn coupling_node(c: u32) -> u32 {\n    switch c {\n");
    for c in 0..MAX_COUPLINGS {
        s.push_str(&format!(
            "        case {c}u: {{ return COUPLING_NODE_{c}; }}\n"
        ));
    }
    s.push_str("        default: { return 0u; }\n    }\n}\n\n");
    s.push_str("// Child node of the element of fatigue slot f.\n");
    s.push_str("fn fatigue_node(f: u32) -> u32 {\n    switch f {\n");
    for f in 0..MAX_FATIGUE {
        s.push_str(&format!(
            "        case {f}u: {{ return FATIGUE_NODE_{f}; }}\n"
        ));
    }
    s.push_str("        default: { return 0u; }\n    }\n}\n\n");
    render_struct(
        &mut s,
        "One start-up's numbers (GpuParams).",
        "Params",
        &GpuParams::<f32>::wgsl_fields(),
    );
    render_struct(
        &mut s,
        "One start-up's integration state and accumulators (GpuState).",
        "State",
        &GpuState::<f32>::wgsl_fields(),
    );
    render_struct(
        &mut s,
        "One start-up's rainflow counters (GpuRainflow).",
        "Rainflow",
        &GpuRainflow::<f32>::wgsl_fields(),
    );
    render_struct(
        &mut s,
        "One start-up's winding numbers (GpuWindings).",
        "Windings",
        &GpuWindings::<f32>::wgsl_fields(),
    );
    render_struct(
        &mut s,
        "One start-up's winding state and electrical accumulators (GpuWindState).",
        "WindState",
        &GpuWindState::<f32>::wgsl_fields(),
    );
    render_struct(
        &mut s,
        "Per-dispatch control (Control).",
        "Control",
        &Control::wgsl_fields(),
    );
    s.truncate(s.trim_end().len());
    s.push('\n');
    s
}
