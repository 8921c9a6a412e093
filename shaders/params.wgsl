// Per-sample parameters and state of the GPU batch engine.
//
// Mirrors `src/gpu/layout.rs` (`GpuParams`, `GpuState`) field by field: the Rust structs are the
// source of truth and `tests/it/shaders.rs` checks every member offset and the struct sizes
// with naga, without a GPU. `real` is f32; the f64 variant (SHADER_F64) rewrites the alias
// and the two epsilons below (src/gpu/mod.rs, `shader_source`).

alias real = f32;
// Machine epsilon of `real` and its square root (the f64 variant rewrites both).
const EPS: real = 1.1920929e-7;
const SQRT_EPS: real = 3.4526698e-4;
// pi/2 split for argument reduction: PIO2_HI has few enough bits that k * PIO2_HI is exact.
const PIO2_HI: real = 1.5707963705062866;
const PIO2_LO: real = -4.371139000186243e-8;

// Rainflow residual stack depth on the device (see src/gpu/mod.rs for the overflow rule).
const RF_STACK: u32 = 64u;

struct Params {
    inertia: array<real, 4>,
    ring_stiffness: array<real, 2>,
    ring_damping: array<real, 2>,
    gear_stiffness: real,
    gear_damping_inv: real,
    rubber_stiffness: real,
    inv_magnifier: real,
    damping_floor_rad_s: real,
    rated_torque: real,
    w_syn: real,
    two_w_line: real,
    poles: real,
    dt: real,
    w_pullin: real,
    w_cross: real,
    newton_tol: real,
    motor_side_fraction: real,
    transient_threshold: real,
    basquin_exponent: real,
    reference_cycles: real,
    reference_amplitude_pu: real,
    endurance_limit_pu: real,
    fit_range_rad: real,
    rainflow_gate_pu: real,
    curve_center: real,
    curve_inv_half_width: real,
    rubber_center: real,
    rubber_inv_half_width: real,
    rubber_poly: array<real, 9>,
    torque_avg: array<real, 9>,
    torque_osc: array<real, 9>,
    torque_load: array<real, 9>,
    flags: u32,
    newton_max_iter: u32,
    max_steps: u32,
    pad0: u32,
}

struct State {
    q: array<real, 4>,
    v: array<real, 4>,
    a: array<real, 4>,
    q_hi: array<real, 4>,
    q_lo: array<real, 4>,
    v_hi: array<real, 4>,
    v_lo: array<real, 4>,
    theta: real,
    d_prev: real,
    delta_prev: real,
    t_pullin: real,
    prev_delta: real,
    last_turn: real,
    max_pp: real,
    max_abs: real,
    max_tc: real,
    max_ts: real,
    max_dyn: real,
    max_psi_m: real,
    max_psi_c: real,
    first_transient: real,
    last_transient: real,
    prev_w1: real,
    prev_t: real,
    t_cross: real,
    rf_last_rev: real,
    rf_cand: real,
    rf_cycles: real,
    rf_damage: real,
    rf_damage_c: real,
    rf_stack: array<real, 64>,
    step: u32,
    status: u32,
    iters_max: u32,
    dir: i32,
    has_turn: u32,
    left_fit: u32,
    rf_started: u32,
    rf_dir: i32,
    rf_len: u32,
    rf_overflow: u32,
    rev_n: u32,
    pad1: u32,
}

struct Control {
    n_samples: u32,
    steps_per_dispatch: u32,
    rev_cap: u32,
    pad1: u32,
}
