//! The resolved drive train: every number the analyses need, in SI units, after the scenario's
//! defaults, overrides and scale factors have been applied.

use super::{AbsorberDesign, Coupling, Poly8};
use serde::Serialize;
use std::f64::consts::PI;

/// Where absorber rings are fitted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Placement {
    /// No absorber.
    None,
    /// One ring on the motor.
    Motor,
    /// One ring on the compressor.
    Compressor,
    /// One ring on each side (the paper's dual absorber).
    Dual,
}

impl Placement {
    /// Whether the motor ring (index 0) and the compressor ring (index 1) exist.
    pub fn rings(self) -> [bool; 2] {
        match self {
            Placement::None => [false, false],
            Placement::Motor => [true, false],
            Placement::Compressor => [false, true],
            Placement::Dual => [true, true],
        }
    }
}

/// Synchronous motor and load (SPEC.md section 2).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Motor {
    /// Rated power [W].
    pub rated_power_w: f64,
    /// Line frequency `f_l` [Hz].
    pub line_frequency_hz: f64,
    /// Number of poles `p` (even).
    pub poles: u32,
    /// Average torque curve `Tavg(n)` [p.u.].
    pub average: Poly8,
    /// Oscillating torque amplitude `Tosc(n)` [p.u.].
    pub oscillating: Poly8,
    /// Load torque `TL(n)` [p.u.].
    pub load: Poly8,
    /// `s_avg`.
    pub average_torque_scale: f64,
    /// `s_osc`.
    pub oscillating_torque_scale: f64,
    /// `s_L`.
    pub load_torque_scale: f64,
}

impl Motor {
    /// Synchronous speed `w_syn = 2 w_l / p` [rad/s].
    pub fn w_syn(&self) -> f64 {
        4.0 * PI * self.line_frequency_hz / self.poles as f64
    }
    /// Synchronous speed [rpm].
    pub fn speed_rpm(&self) -> f64 {
        self.w_syn() * 30.0 / PI
    }
    /// Rated torque `T_r = P_rated / w_syn` [N m].
    pub fn rated_torque_nm(&self) -> f64 {
        self.rated_power_w / self.w_syn()
    }
    /// Excitation frequency `f_exc(n) = 2 f_l (1 - n)` [Hz] at per-unit speed `n`.
    pub fn excitation_hz(&self, n_pu: f64) -> f64 {
        2.0 * self.line_frequency_hz * (1.0 - n_pu)
    }
}

/// One absorber ring as fitted (design, overrides and detuning scales applied).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Ring {
    /// `J_a` [kg m^2].
    pub inertia_kgm2: f64,
    /// `K_a` [N m/rad].
    pub stiffness_nm_per_rad: f64,
    /// `C_a` [N m s/rad].
    pub damping_nms_per_rad: f64,
}

/// Integration settings (SPEC.md section 4).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Simulation {
    /// Time step [s].
    pub dt_s: f64,
    /// End time when pull-in is never reached [s].
    pub t_end_s: f64,
    /// Pull-in speed [p.u. of synchronous speed].
    pub pullin_speed_pu: f64,
    /// Relative Newton tolerance on the acceleration update.
    pub newton_tolerance: f64,
    /// Newton iteration bound per step.
    pub newton_max_iterations: u32,
}

/// S-N curve for the rainflow damage (SPEC.md section 5).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Fatigue {
    /// Basquin exponent `m`.
    pub basquin_exponent: f64,
    /// `N_ref` cycles at the reference amplitude.
    pub reference_cycles: f64,
    /// Reference amplitude `S_ref` [p.u. torque].
    pub reference_amplitude_pu: f64,
    /// Endurance limit as a torque amplitude [p.u.]: smaller cycles do no damage (0: none).
    pub endurance_limit_pu: f64,
}

/// A fully resolved drive train.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Train {
    /// Scenario name.
    pub name: String,
    /// Motor and load.
    pub motor: Motor,
    /// Motor inertia `J1` [kg m^2].
    pub motor_inertia_kgm2: f64,
    /// Compressor inertia `J2` referred to motor speed [kg m^2].
    pub compressor_inertia_kgm2: f64,
    /// Gear + rubber coupling.
    pub coupling: Coupling,
    /// Absorber placement.
    pub placement: Placement,
    /// Kelly design the rings were derived from (`None` when `placement = "none"`).
    pub design: Option<AbsorberDesign>,
    /// Fitted rings: `[motor, compressor]`.
    pub rings: [Option<Ring>; 2],
    /// Integration settings.
    pub simulation: Simulation,
    /// S-N curve.
    pub fatigue: Fatigue,
}

impl Train {
    /// Motor-side inertia `J_ms`: `J1` plus a motor ring [kg m^2].
    pub fn motor_side_inertia(&self) -> f64 {
        self.motor_inertia_kgm2 + self.rings[0].map_or(0.0, |r| r.inertia_kgm2)
    }
    /// Total inertia `J_tot` including the rings [kg m^2].
    pub fn total_inertia(&self) -> f64 {
        self.motor_side_inertia()
            + self.compressor_inertia_kgm2
            + self.rings[1].map_or(0.0, |r| r.inertia_kgm2)
    }
    /// Base natural frequency [Hz]: the flexible mode of the two inertias without rings, with the
    /// linear (or linearised) coupling stiffness.
    pub fn base_frequency_hz(&self) -> f64 {
        let (j1, j2) = (self.motor_inertia_kgm2, self.compressor_inertia_kgm2);
        (self.coupling.equivalent_stiffness() * (j1 + j2) / (j1 * j2)).sqrt() / (2.0 * PI)
    }
    /// Per-unit speed at which `f_exc` meets `f_hz` (`None` outside `(0, 1)`).
    pub fn crossing_speed_pu(&self, f_hz: f64) -> Option<f64> {
        let n = 1.0 - f_hz / (2.0 * self.motor.line_frequency_hz);
        (n > 0.0 && n < 1.0).then_some(n)
    }
}
