//! The flat per-start-up parameter set the integrator reads, generic over the float type.
//!
//! This is the one definition of what a start-up needs at run time. Every torque curve is
//! pre-multiplied by its scale factor and the rated torque, so the integrator evaluates
//! `T_m = A(n) + O(n) sin(theta)` in N m directly. The GPU issue mirrors this struct as a
//! `#[repr(C)]` type; keep it to scalars and fixed arrays.
//!
//! Node layout (fixed, so the same code serves the GPU): 0 motor, 1 compressor, 2 motor ring,
//! 3 compressor ring. Elements: coupling (0 -> 1), motor absorber (0 -> 2), compressor
//! absorber (1 -> 3). A general train would add nodes and elements up to a fixed maximum.

use super::coupling::FIT_RANGE_DEG;
use super::curves::{Poly8, Shifted, TORQUE_CURVE_RANGE};
use super::{Real, Train, DEG_PER_RAD};

/// Maximum number of inertias (nodes) of the fixed layout.
pub const MAX_NODES: usize = 4;

/// Everything one start-up integration needs, in float type `F` (SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverParams<F> {
    /// Node inertias `[J1, J2, J_a,m, J_a,c]` [kg m^2] (0 for an absent ring).
    pub inertia: [F; MAX_NODES],
    /// Whether the motor ring and the compressor ring exist.
    pub ring_on: [bool; 2],
    /// Ring stiffness [N m/rad].
    pub ring_stiffness: [F; 2],
    /// Ring damping [N m s/rad].
    pub ring_damping: [F; 2],
    /// Gear stiffness `K_G` [N m/rad].
    pub gear_stiffness: F,
    /// `1/C_G` [rad/(N m s)]; zero for a rigid gear damper.
    pub gear_damping_inv: F,
    /// Polynomial (true) or linear (false) rubber.
    pub rubber_polynomial: bool,
    /// Linear rubber stiffness `K_R` [N m/rad] (hardness applied).
    pub rubber_stiffness: F,
    /// Rubber torque polynomial in N m vs degrees, `P(0)` removed, hardness applied.
    pub rubber_poly: Shifted<F>,
    /// `1/M`, the inverse dynamic magnifier (0 gives an undamped rubber).
    pub inv_magnifier: F,
    /// Damping frequency floor `2 pi f_floor` [rad/s].
    pub damping_floor_rad_s: F,
    /// Average motor torque `s_avg T_r Tavg(n)` [N m], descending in per-unit speed.
    pub torque_avg: Shifted<F>,
    /// Oscillating amplitude `s_osc T_r Tosc(n)` [N m].
    pub torque_osc: Shifted<F>,
    /// Load torque `s_L T_r TL(n)` [N m].
    pub torque_load: Shifted<F>,
    /// Rated torque `T_r` [N m].
    pub rated_torque: F,
    /// Synchronous speed `w_syn` [rad/s].
    pub w_syn: F,
    /// Twice the line angular frequency `2 w_l` [rad/s].
    pub two_w_line: F,
    /// Number of poles `p`.
    pub poles: F,
    /// Time step [s].
    pub dt: F,
    /// End time [s].
    pub t_end: F,
    /// Pull-in motor speed [rad/s].
    pub w_pullin: F,
    /// Motor speed at which `f_exc` meets the base natural frequency [rad/s] (infinite if never).
    pub w_cross: F,
    /// Relative Newton tolerance.
    pub newton_tol: F,
    /// Newton iteration bound.
    pub newton_max_iter: u32,
    /// `J_ms / J_tot` for the rigid-shaft torque `T_rigid = (1 - r) T_m + r T_L`.
    pub motor_side_fraction: F,
    /// Threshold of the dynamic torque for `transient_duration_s` [N m] (0.5 T_r).
    pub transient_threshold: F,
    /// Basquin exponent.
    pub basquin_exponent: F,
    /// `N_ref`.
    pub reference_cycles: F,
    /// `S_ref` [p.u.].
    pub reference_amplitude_pu: F,
    /// Endurance limit as a torque amplitude [p.u.] (0: none).
    pub endurance_limit_pu: F,
    /// Rubber deflection beyond which the fit is not trusted [rad].
    pub fit_range_rad: F,
}

/// Speed scale of the `tanh` that removes the load's jump at standstill [rad/s].
pub const LOAD_TANH_SPEED: f64 = 0.1;

impl<F: Real> SolverParams<F> {
    /// Flattens a train into the integrator's parameters.
    pub fn from_train(t: &Train) -> Self {
        let m = &t.motor;
        let tr = m.rated_torque_nm();
        let w_syn = m.w_syn();
        let ring = |i: usize| t.rings[i];
        let inertia = [
            t.motor_inertia_kgm2,
            t.compressor_inertia_kgm2,
            ring(0).map_or(0.0, |r| r.inertia_kgm2),
            ring(1).map_or(0.0, |r| r.inertia_kgm2),
        ];
        let (rubber_polynomial, rubber_poly) = match t.coupling.rubber_shifted() {
            Some(p) => (true, p),
            None => (false, Shifted::new(&Poly8([0.0; 9]), -1.0, 1.0)),
        };
        let (lo, hi) = TORQUE_CURVE_RANGE;
        let curve = |p: &Poly8, s: f64| Shifted::new(&p.scaled(tr * s), lo, hi);
        let w_cross = match t.crossing_speed_pu(t.base_frequency_hz()) {
            Some(n) => n * w_syn,
            None => f64::INFINITY,
        };
        Self {
            inertia: inertia.map(F::c),
            ring_on: [ring(0).is_some(), ring(1).is_some()],
            ring_stiffness: [0, 1].map(|i| F::c(ring(i).map_or(0.0, |r| r.stiffness_nm_per_rad))),
            ring_damping: [0, 1].map(|i| F::c(ring(i).map_or(0.0, |r| r.damping_nms_per_rad))),
            gear_stiffness: F::c(t.coupling.gear_stiffness_nm_per_rad),
            gear_damping_inv: F::c(t.coupling.gear_damping_nms_per_rad.map_or(0.0, |c| 1.0 / c)),
            rubber_polynomial,
            rubber_stiffness: F::c(t.coupling.linear_rubber_stiffness()),
            rubber_poly,
            inv_magnifier: F::c(1.0 / t.coupling.dynamic_magnifier),
            damping_floor_rad_s: F::c(2.0 * std::f64::consts::PI * t.coupling.damping_floor_hz),
            torque_avg: curve(&m.average, m.average_torque_scale),
            torque_osc: curve(&m.oscillating, m.oscillating_torque_scale),
            torque_load: curve(&m.load, m.load_torque_scale),
            rated_torque: F::c(tr),
            w_syn: F::c(w_syn),
            two_w_line: F::c(4.0 * std::f64::consts::PI * m.line_frequency_hz),
            poles: F::c(m.poles as f64),
            dt: F::c(t.simulation.dt_s),
            t_end: F::c(t.simulation.t_end_s),
            w_pullin: F::c(t.simulation.pullin_speed_pu * w_syn),
            w_cross: F::c(w_cross),
            newton_tol: F::c(t.simulation.newton_tolerance.max(F::epsilon().f64() * 16.0)),
            newton_max_iter: t.simulation.newton_max_iterations,
            motor_side_fraction: F::c(t.motor_side_inertia() / t.total_inertia()),
            transient_threshold: F::c(0.5 * tr),
            basquin_exponent: F::c(t.fatigue.basquin_exponent),
            reference_cycles: F::c(t.fatigue.reference_cycles),
            reference_amplitude_pu: F::c(t.fatigue.reference_amplitude_pu),
            endurance_limit_pu: F::c(t.fatigue.endurance_limit_pu),
            fit_range_rad: F::c(FIT_RANGE_DEG / DEG_PER_RAD),
        }
    }
}
