//! The resolved drive train: every number the analyses need, in SI units, after the scenario's
//! defaults, overrides and scale factors have been applied.
//!
//! A train is a **tree of inertias (nodes) joined by two-node elements** (SPEC.md section 8),
//! rooted at the motor rotor (node 0), with absorber rings on any node. Nodes are stored parent
//! before child (every node's parent has a smaller index), and element `e` is the element into
//! node `e + 1`: the tree is a flat array that every pass walks as a plain loop, forwards
//! (root to leaves) or backwards (leaves to root). The paper's train (sections 1-3) is the
//! instance with two nodes `motor`, `compressor`, one element `coupling` and rings named
//! `motor_ring`, `compressor_ring`.
//!
//! Values are stored **physical** (each on its own shaft); the solvers and linear analyses work
//! on the train referred to motor speed (SPEC.md section 8.2):
//!
//! ```text
//! n_i  = product of the gear ratios on the path from the motor     (speed ratio of node i)
//! J'_i = n_i^2 J_i,   K'_e = n_e^2 K_e,   C'_e = n_e^2 C_e            n_e: ratio of e's shaft
//! physical twist = n_e q'_e,   physical torque = T'_e / n_e                (a gear: its `from`)
//! ```

use super::{AbsorberDesign, Coupling, Poly8};
use serde::Serialize;
use std::f64::consts::PI;

/// Where absorber rings are fitted (the paper shorthand, SPEC.md section 7).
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
    /// The machine by its windings (`[motor] model`, SPEC.md 9.1); `None` for the curves
    /// model, whose `T_m` is the torque of `average` and `oscillating`.
    pub windings: Option<crate::model::machine::Windings>,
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

/// One inertia of the train.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Node {
    /// Name (unique among nodes).
    pub name: String,
    /// Physical inertia on its own shaft [kg m^2].
    pub inertia_kgm2: f64,
    /// Share of the load torque `T_L` acting here (the shares sum to 1).
    pub load_share: f64,
    /// Speed ratio `n_i` to the motor (1 up to the first gear).
    pub speed_ratio: f64,
    /// Index of the parent node (`None` for the motor, node 0).
    pub parent: Option<usize>,
}

impl Node {
    /// Inertia referred to motor speed `n_i^2 J_i` [kg m^2].
    pub fn referred_inertia(&self) -> f64 {
        self.speed_ratio * self.speed_ratio * self.inertia_kgm2
    }
}

/// What an element is.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ElementKind {
    /// A linear shaft (spring-damper) on one shaft.
    Shaft,
    /// A gear mesh: the `to` node turns `ratio` times as fast as the `from` node; stiffness and
    /// damping are referred to the `from` shaft.
    Gear {
        /// Speed of `to` / speed of `from` (> 0).
        ratio: f64,
    },
    /// The paper's gear coupling + rubber coupling in series (SPEC.md sections 1-2).
    Coupling(Coupling),
}

/// An S-N curve in p.u. torque (SPEC.md section 5).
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
    /// Mean-stress correction of each rainflow cycle's amplitude.
    pub mean_stress: MeanStress,
    /// Ultimate strength of the section as a torque [p.u.] (the correction's `S_u`; 0 when
    /// there is no correction).
    pub ultimate_pu: f64,
}

/// The mean-stress correction of an S-N curve (SPEC.md section 5, `[fatigue]`): a rainflow
/// cycle of amplitude `S_a` about mean `S_m` does the damage of a fully reversed cycle of
/// amplitude
///
/// ```text
/// Goodman:  S_ar = S_a / (1 - |S_m| / S_u)        Gerber:  S_ar = S_a / (1 - (S_m / S_u)^2)
/// ```
///
/// with `S_u` the section's ultimate strength (torsional stresses: the shear ultimate). The
/// mean is taken by magnitude: a torsional mean stress is a shear stress whose sign is a
/// direction of twist, not tension or compression (the von Mises treatment of a torsional
/// mean in Shigley's Mechanical Engineering Design, ch. 6). The stress concentration factor
/// multiplies the mean as it does the amplitude (Shigley's choice for ductile sections
/// without notch yielding: both are divided by `K_t k_s` on the way to p.u.). A cycle whose
/// mean reaches `S_u` is a static failure, not fatigue: its denominator is floored at
/// [`MEAN_STRESS_FLOOR`], so it counts as a cycle of 1000 times its amplitude and its damage
/// dominates any start.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MeanStress {
    /// Amplitude only (the S-N curve as given).
    #[default]
    None,
    /// Goodman's line.
    Goodman,
    /// Gerber's parabola.
    Gerber,
}

/// The floor of a mean-stress correction's denominator ([`MeanStress`]).
pub const MEAN_STRESS_FLOOR: f64 = 1e-3;

impl MeanStress {
    /// The code the solver parameters and the device carry (0, 1, 2).
    pub fn code(self) -> f64 {
        match self {
            MeanStress::None => 0.0,
            MeanStress::Goodman => 1.0,
            MeanStress::Gerber => 2.0,
        }
    }

    /// The scenario word.
    pub fn word(self) -> &'static str {
        match self {
            MeanStress::None => "none",
            MeanStress::Goodman => "goodman",
            MeanStress::Gerber => "gerber",
        }
    }
}

/// Catalogue ratings of an element, physical on its own shaft (a coupling catalogue's
/// `T_KN`, `T_Kmax`, `T_KW`, `T_KOL`; a shaft or gear may state its allowables the same way).
/// What each is compared with (SPEC.md section 8.4, ratings):
///
/// - `T_Kmax` (`max_torque_nm`): the start-up peak total torque (`max_torque_nm`);
/// - `T_KOL` (`overload_torque_nm`): the same peak (a rare exceptional event: the coupling
///   may need inspection after it);
/// - `T_KW` (`vibratory_torque_nm`, an amplitude): the rainflow amplitudes of the elastic
///   torque (count and share of cycles above it, the largest amplitude);
/// - `T_KN` (`nominal_torque_nm`): the steady torque at synchronism times the service
///   factor (API 671 applies its service factor to the continuous torque, not to transient
///   peaks).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Ratings {
    /// `T_KN` [N m].
    pub nominal_torque_nm: Option<f64>,
    /// `T_Kmax` [N m].
    pub max_torque_nm: Option<f64>,
    /// `T_KW` [N m, amplitude].
    pub vibratory_torque_nm: Option<f64>,
    /// `T_KOL` [N m].
    pub overload_torque_nm: Option<f64>,
    /// Service factor on the steady torque (default 1).
    pub service_factor: f64,
}

impl Default for Ratings {
    fn default() -> Self {
        Self {
            nominal_torque_nm: None,
            max_torque_nm: None,
            vibratory_torque_nm: None,
            overload_torque_nm: None,
            service_factor: 1.0,
        }
    }
}

impl Ratings {
    /// Whether any rating is given.
    pub fn any(&self) -> bool {
        self.nominal_torque_nm.is_some()
            || self.max_torque_nm.is_some()
            || self.vibratory_torque_nm.is_some()
            || self.overload_torque_nm.is_some()
    }
}

/// A two-node element: the `from` node is the parent (motor side), `to` the child.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Element {
    /// Name (unique among elements).
    pub name: String,
    /// Parent node.
    pub from: usize,
    /// Child node (always `from`'s child; element `e` has `to = e + 1`).
    pub to: usize,
    /// Shaft, gear or coupling.
    pub kind: ElementKind,
    /// Linear stiffness of a shaft or gear mesh, physical on its (from) shaft [N m/rad]; for a
    /// coupling its linear (linearised) series stiffness `K_eq`.
    pub stiffness_nm_per_rad: f64,
    /// Explicit viscous damping, physical [N m s/rad] (a coupling's own law is in `kind`).
    pub damping_nms_per_rad: f64,
    /// Dynamic magnifier of a shaft or gear (`C = K/(M w_d)`, SPEC.md section 1), if given.
    pub dynamic_magnifier: Option<f64>,
    /// Floor of the magnifier law's damping frequency [Hz].
    pub damping_floor_hz: f64,
    /// The element's own S-N curve (the main coupling uses the train's `[fatigue]`).
    pub fatigue: Option<Fatigue>,
    /// Catalogue ratings (none given: all `None`).
    pub ratings: Ratings,
}

impl Element {
    /// Linear (or linearised) stiffness on its own shaft [N m/rad].
    pub fn linear_stiffness(&self) -> f64 {
        match &self.kind {
            ElementKind::Coupling(c) => c.equivalent_stiffness(),
            _ => self.stiffness_nm_per_rad,
        }
    }

    /// Linear damping on its own shaft at excitation frequency `w` [rad/s] [N m s/rad]: the
    /// coupling's rubber law or the magnifier law, plus explicit and stiffness-proportional
    /// damping (`beta` [s]).
    pub fn linear_damping(&self, w_rad_s: f64, beta_s: f64) -> f64 {
        let law = match (&self.kind, self.dynamic_magnifier) {
            (ElementKind::Coupling(c), _) => c.equivalent_damping(w_rad_s),
            (_, Some(m)) => {
                let w_d = w_rad_s.abs().max(2.0 * PI * self.damping_floor_hz);
                self.stiffness_nm_per_rad / (m * w_d)
            }
            _ => 0.0,
        };
        law + self.damping_nms_per_rad + beta_s * self.linear_stiffness()
    }

    /// The coupling data, for a coupling element.
    pub fn coupling(&self) -> Option<&Coupling> {
        match &self.kind {
            ElementKind::Coupling(c) => Some(c),
            _ => None,
        }
    }
}

/// One absorber ring as fitted (design, overrides and detuning scales applied), physical.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Ring {
    /// Name (unique among rings).
    pub name: String,
    /// Host node.
    pub node: usize,
    /// `J_a` [kg m^2].
    pub inertia_kgm2: f64,
    /// `K_a` [N m/rad].
    pub stiffness_nm_per_rad: f64,
    /// `C_a` [N m s/rad].
    pub damping_nms_per_rad: f64,
    /// The Kelly design it came from (referred values), when designed by rule.
    pub design: Option<AbsorberDesign>,
}

/// The step algorithm (`[simulation] integrator`, SPEC.md 4.1).
///
/// - `Newmark`: the paper's Newmark average acceleration (`gamma = 1/2`, `beta = 1/4`, the
///   trapezoidal rule for the windings' first-order states), order 2; the reference method.
/// - `Newmark4`: the same step composed in Suzuki's fractal (M. Suzuki, Phys. Lett. A 146
///   (1990) 319; H. Yoshida, Phys. Lett. A 150 (1990) 262): one step `h` is five average-
///   acceleration substeps of `g1 h, g1 h, (1 - 4 g1) h, g1 h, g1 h`,
///   `g1 = 1/(4 - 4^(1/3)) = 0.41449`, the middle one backwards in time (`-0.65797 h`). The
///   average-acceleration step is symmetric (its adjoint is itself), so the composition is
///   of order 4; each substep is the reference step itself (the same Newton on the same
///   residual), so the composition inherits its stability on the oscillatory modes (a mode
///   far above `1/h` is carried at amplitude 1, as by the plain step). Its backward substep
///   solves `I + 0.33 h J` on the damped modes: singular only for a real decay rate of
///   `3.04/h` (15,000 1/s at `h` = 0.2 ms), far from the windings' time constants
///   (milliseconds and above) and the trains' modal damping. Metrics, events and pull-in are
///   taken at the step ends `h` (the observer's in-step Hermite location applies over `h`);
///   the substeps' intermediate states, out of time order, are not observed. Measured cost
///   and accuracy: README, "Integrators". A scenario may not combine it with an event that
///   switches the stator's supply or connection (`scenario::resolve`: the step after a
///   switching starts from the acceleration before it, a first-order error).
/// - `Rk4`: the classical explicit Runge-Kutta method of order 4, four force evaluations a
///   step and no Newton ([`crate::solver`] docs, "Explicit step"); fixed steps, a curves
///   motor, and a step that resolves the train's highest mode (`w_max dt <= 1`). The paper
///   presets' default (2 ms; `paper-fig10` 1 ms): SPEC.md 4.1's targets at 2.8 times
///   Newmark's start-ups/s on the CPU (README, "Integrators").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Integrator {
    /// Newmark average acceleration, one solve a step.
    Newmark,
    /// Five average-acceleration substeps a step, order 4.
    Newmark4,
    /// The classical explicit Runge-Kutta method of order 4 (four force evaluations a
    /// step, no Newton), for trains whose highest mode the step resolves.
    Rk4,
}

impl Integrator {
    /// Average-acceleration solves per step.
    pub fn stages(self) -> u32 {
        match self {
            Integrator::Newmark => 1,
            Integrator::Newmark4 => 5,
            Integrator::Rk4 => 1,
        }
    }

    /// An explicit method (no Newton iteration, a step bounded by the train's highest mode).
    pub fn explicit(self) -> bool {
        self == Integrator::Rk4
    }
}

/// Integration settings (SPEC.md section 4).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Simulation {
    /// Error-controlled steps (`step_control = "adaptive"`) instead of fixed ones.
    pub adaptive: bool,
    /// The step algorithm.
    pub integrator: Integrator,
    /// Time step [s] (adaptive: the first step, a power-of-two fraction of `dt_max_s`).
    pub dt_s: f64,
    /// Adaptive: local error tolerance per step (relative).
    pub step_tolerance: f64,
    /// Adaptive: smallest step [s], `dt_max_s / 2^levels`.
    pub dt_min_s: f64,
    /// Adaptive: largest step [s].
    pub dt_max_s: f64,
    /// Adaptive: step levels below `dt_max_s` (`dt_min_s = dt_max_s / 2^levels`).
    pub levels: u32,
    /// Adaptive: fewest steps per cycle of the excitation.
    pub steps_per_excitation_cycle: f64,
    /// End time when pull-in is never reached [s].
    pub t_end_s: f64,
    /// Pull-in speed [p.u. of synchronous speed].
    pub pullin_speed_pu: f64,
    /// Relative Newton tolerance on the acceleration update.
    pub newton_tolerance: f64,
    /// Newton iteration bound per step.
    pub newton_max_iterations: u32,
    /// A motor modelled by its windings starts running on its supply
    /// (`[simulation] start = "running"`, [`crate::model::machine::RunningPoint`]) instead of
    /// from rest.
    pub running_start: bool,
}

/// A fully resolved drive train.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Train {
    /// Scenario name.
    pub name: String,
    /// Motor and load.
    pub motor: Motor,
    /// Nodes, parent before child; node 0 is the motor rotor.
    pub nodes: Vec<Node>,
    /// Elements; element `e` joins `nodes[e + 1]` to its parent.
    pub elements: Vec<Element>,
    /// Absorber rings.
    pub rings: Vec<Ring>,
    /// Index of the main coupling element (the SPEC.md section 5 metrics).
    pub main_coupling: usize,
    /// Stiffness-proportional damping `beta` [s] on every train element.
    pub stiffness_proportional_damping_s: f64,
    /// The paper shorthand's placement, when the scenario used the shorthand.
    pub placement: Option<Placement>,
    /// Integration settings.
    pub simulation: Simulation,
    /// S-N curve of the main coupling.
    pub fatigue: Fatigue,
    /// The variable-frequency drive feeding the motor (`[drive]`), if any.
    pub drive: Option<crate::model::drive::Drive>,
}

impl Train {
    /// Total referred inertia including the rings [kg m^2].
    pub fn total_inertia(&self) -> f64 {
        self.train_inertia()
            + self
                .rings
                .iter()
                .map(|r| self.ring_referred(r).0)
                .sum::<f64>()
    }

    /// Total referred inertia of the train nodes (no rings) [kg m^2].
    pub fn train_inertia(&self) -> f64 {
        self.nodes.iter().map(Node::referred_inertia).sum()
    }

    /// Speed ratio of element `e`'s shaft (for a gear: its `from` shaft).
    pub fn element_ratio(&self, e: usize) -> f64 {
        self.nodes[self.elements[e].from].speed_ratio
    }

    /// A ring's referred `(J', K', C')`.
    pub fn ring_referred(&self, r: &Ring) -> (f64, f64, f64) {
        let n2 = self.nodes[r.node].speed_ratio.powi(2);
        (
            n2 * r.inertia_kgm2,
            n2 * r.stiffness_nm_per_rad,
            n2 * r.damping_nms_per_rad,
        )
    }

    /// Whether node `i` lies in the subtree of node `root` (itself included).
    pub fn in_subtree(&self, root: usize, mut i: usize) -> bool {
        loop {
            if i == root {
                return true;
            }
            match self.nodes[i].parent {
                Some(p) => i = p,
                None => return false,
            }
        }
    }

    /// Whether a ring is on the motor side of the main coupling (else on its far side).
    pub fn ring_on_motor_side(&self, r: &Ring) -> bool {
        !self.in_subtree(self.elements[self.main_coupling].to, r.node)
    }

    /// The main coupling.
    pub fn main_coupling(&self) -> Option<&Coupling> {
        self.elements[self.main_coupling].coupling()
    }

    /// Base natural frequency [Hz]: the lowest flexible mode of the linearised train without
    /// rings (SPEC.md sections 5 and 8.4); `None` for a single node.
    pub fn base_frequency_hz(&self) -> Option<f64> {
        let lm = super::linear::LinearModel::from_train_without_rings(self);
        lm.eigen()
            .ok()
            .and_then(|e| e.frequencies_hz.get(1).copied())
    }

    /// Per-unit speed at which `f_exc` meets `f_hz` (`None` outside `(0, 1)`).
    pub fn crossing_speed_pu(&self, f_hz: f64) -> Option<f64> {
        let n = 1.0 - f_hz / (2.0 * self.motor.line_frequency_hz);
        (n > 0.0 && n < 1.0).then_some(n)
    }

    /// Node index by name.
    pub fn node_index(&self, name: &str) -> Option<usize> {
        self.nodes.iter().position(|n| n.name == name)
    }

    /// Referred inertia of node `i`'s subtree, rings on it included [kg m^2].
    pub fn subtree_inertia(&self, root: usize) -> f64 {
        let nodes: f64 = (0..self.nodes.len())
            .filter(|&i| self.in_subtree(root, i))
            .map(|i| self.nodes[i].referred_inertia())
            .sum();
        let rings: f64 = self
            .rings
            .iter()
            .filter(|r| self.in_subtree(root, r.node))
            .map(|r| self.ring_referred(r).0)
            .sum();
        nodes + rings
    }
}
