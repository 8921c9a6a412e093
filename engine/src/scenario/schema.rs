//! The scenario file's schema (SPEC.md sections 7 and 8.1), as serde types.
//!
//! Every table denies unknown keys. Keys that have a paper default and that a study may vary
//! are plain values; keys whose absence means something (the shorthand's keys, overrides) are
//! `Option`s, filled by [`Scenario::normalise`] where a default applies.

use crate::model::{Placement, StiffnessRule};
use serde::{Deserialize, Serialize};

/// A scenario as written in TOML.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Scenario name.
    #[serde(default = "default_name")]
    pub name: String,
    /// One-line description (shown by `torsim scenarios`).
    #[serde(default)]
    pub description: String,
    /// `[motor]`.
    #[serde(default)]
    pub motor: MotorSpec,
    /// `[train]`: the paper shorthand or a general tree.
    #[serde(default)]
    pub train: TrainSpec,
    /// `[coupling]` (the paper shorthand's coupling; filled with its defaults by
    /// [`Scenario::normalise`] for a shorthand scenario, absent for a general train).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coupling: Option<CouplingSpec>,
    /// `[absorber]`.
    #[serde(default)]
    pub absorber: AbsorberSpec,
    /// `[simulation]`.
    #[serde(default)]
    pub simulation: SimulationSpec,
    /// `[fatigue]`.
    #[serde(default)]
    pub fatigue: FatigueSpec,
    /// `[supply]` (a motor modelled by its windings; SPEC.md 9.2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub supply: Option<SupplySpec>,
    /// `[[event]]`: electrical events (a motor modelled by its windings; SPEC.md 9.3).
    #[serde(default, rename = "event", skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<EventSpec>,
    /// `[study]`: parsed here, used by the Monte-Carlo studies.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub study: Option<StudySpec>,
    /// `[limits]`: ratings for the studies' exceedance probabilities.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limits: Option<LimitsSpec>,
    /// `[drive]`: a variable-frequency drive and its pulsating torques (`torsim campbell`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drive: Option<super::drive::DriveSpec>,
}

fn default_name() -> String {
    "unnamed".into()
}

/// `[motor]`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MotorSpec {
    /// Rated power [W].
    pub rated_power_w: f64,
    /// Line frequency [Hz].
    pub line_frequency_hz: f64,
    /// Number of poles (even).
    pub poles: i64,
    /// `"paper-table1"` or `"inline"` (then `[motor.curves]`).
    pub torque_curves: String,
    /// Inline torque curves.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub curves: Option<CurvesSpec>,
    /// `s_avg`.
    pub average_torque_scale: f64,
    /// `s_osc`.
    pub oscillating_torque_scale: f64,
    /// `s_L`.
    pub load_torque_scale: f64,
    /// `"curves"` (the default: the torque-speed model of SPEC.md section 2),
    /// `"synchronous"`, `"reluctance"` or `"induction"` (the windings, section 9.1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
    // The windings' keys (SPEC.md 9.1), read only with a winding model: the rating (the
    // per-unit bases), the parameters (IEC 60034-4 standard parameters in per unit, or the
    // circuit in SI) and the field's start-up settings. `resolve` says which a model needs.
    /// Rated apparent power [VA].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rated_apparent_power_va: Option<f64>,
    /// Rated line-to-line rms voltage [V].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rated_voltage_v: Option<f64>,
    /// Standard parameters (per unit): synchronous reactances.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x_d: Option<f64>,
    /// Synchronous reactance, q axis (per unit).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x_q: Option<f64>,
    /// Stator leakage reactance.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x_l: Option<f64>,
    /// Transient and subtransient reactances.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x_d_t: Option<f64>,
    /// Subtransient reactance, d axis (per unit).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x_d_st: Option<f64>,
    /// Subtransient reactance, q axis (per unit).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x_q_st: Option<f64>,
    /// Open-circuit time constants [s].
    #[serde(rename = "T_d0_t_s", skip_serializing_if = "Option::is_none")]
    pub t_d0_t_s: Option<f64>,
    /// Open-circuit subtransient time constant, d axis [s].
    #[serde(rename = "T_d0_st_s", skip_serializing_if = "Option::is_none")]
    pub t_d0_st_s: Option<f64>,
    /// Open-circuit subtransient time constant, q axis [s].
    #[serde(rename = "T_q0_st_s", skip_serializing_if = "Option::is_none")]
    pub t_q0_st_s: Option<f64>,
    /// Stator resistance (per unit), or the armature time constant `T_a_s` [s].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub r_s: Option<f64>,
    /// Armature time constant [s] (instead of `r_s`).
    #[serde(rename = "T_a_s", skip_serializing_if = "Option::is_none")]
    pub t_a_s: Option<f64>,
    /// Equivalent circuit (SI, referred to the stator): stator.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stator_resistance_ohm: Option<f64>,
    /// Stator leakage inductance [H].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stator_leakage_h: Option<f64>,
    /// Magnetising inductances: per axis (synchronous, reluctance) or one (induction).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub magnetising_d_h: Option<f64>,
    /// q-axis magnetising inductance [H].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub magnetising_q_h: Option<f64>,
    /// Magnetising inductance of an induction machine [H].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub magnetising_h: Option<f64>,
    /// Field winding (synchronous).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field_resistance_ohm: Option<f64>,
    /// Field leakage inductance [H].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field_leakage_h: Option<f64>,
    /// Dampers: d axis, q axis, a second q-axis damper (optional).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damper_d_resistance_ohm: Option<f64>,
    /// d-axis damper leakage inductance [H].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damper_d_leakage_h: Option<f64>,
    /// q-axis damper resistance [ohm].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damper_q_resistance_ohm: Option<f64>,
    /// q-axis damper leakage inductance [H].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damper_q_leakage_h: Option<f64>,
    /// Second q-axis damper resistance [ohm].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damper_q2_resistance_ohm: Option<f64>,
    /// Second q-axis damper leakage inductance [H].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damper_q2_leakage_h: Option<f64>,
    /// Induction: `"single_cage"` (default) or `"double_cage"`, and the cages.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotor: Option<String>,
    /// Cage resistance [ohm] (the outer cage of a double cage).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotor_resistance_ohm: Option<f64>,
    /// Cage leakage inductance [H].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotor_leakage_h: Option<f64>,
    /// Inner cage resistance [ohm] (double cage).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotor2_resistance_ohm: Option<f64>,
    /// Inner cage leakage inductance [H].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotor2_leakage_h: Option<f64>,
    /// Synchronous start: the field closed through this many times its resistance during
    /// the asynchronous run-up (default 5).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field_discharge_ratio: Option<f64>,
    /// The field current applied, per unit of the one that gives rated open-circuit voltage
    /// (default 1), or the field voltage [V].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field_current_pu: Option<f64>,
    /// The field voltage applied [V] (instead of `field_current_pu`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field_voltage_v: Option<f64>,
    /// The per-unit speed at which the field is applied (default 0.95).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field_apply_speed_pu: Option<f64>,
}

impl Default for MotorSpec {
    fn default() -> Self {
        Self {
            rated_power_w: 2.237e6,
            line_frequency_hz: 50.0,
            poles: 4,
            torque_curves: "paper-table1".into(),
            curves: None,
            average_torque_scale: 1.0,
            oscillating_torque_scale: 1.0,
            load_torque_scale: 1.0,
            model: None,
            rated_apparent_power_va: None,
            rated_voltage_v: None,
            x_d: None,
            x_q: None,
            x_l: None,
            x_d_t: None,
            x_d_st: None,
            x_q_st: None,
            t_d0_t_s: None,
            t_d0_st_s: None,
            t_q0_st_s: None,
            r_s: None,
            t_a_s: None,
            stator_resistance_ohm: None,
            stator_leakage_h: None,
            magnetising_d_h: None,
            magnetising_q_h: None,
            magnetising_h: None,
            field_resistance_ohm: None,
            field_leakage_h: None,
            damper_d_resistance_ohm: None,
            damper_d_leakage_h: None,
            damper_q_resistance_ohm: None,
            damper_q_leakage_h: None,
            damper_q2_resistance_ohm: None,
            damper_q2_leakage_h: None,
            rotor: None,
            rotor_resistance_ohm: None,
            rotor_leakage_h: None,
            rotor2_resistance_ohm: None,
            rotor2_leakage_h: None,
            field_discharge_ratio: None,
            field_current_pu: None,
            field_voltage_v: None,
            field_apply_speed_pu: None,
        }
    }
}

/// `[motor.curves]`: descending coefficients in per-unit speed, per-unit torque (1 to 9 each).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CurvesSpec {
    /// Average torque.
    pub avg: Vec<f64>,
    /// Oscillating torque amplitude.
    pub osc: Vec<f64>,
    /// Load torque.
    pub load: Vec<f64>,
}

/// `[train]`: the paper shorthand (two inertias) or a general tree (SPEC.md section 8.1).
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TrainSpec {
    /// Shorthand: `J1` [kg m^2] (default 139).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motor_inertia_kgm2: Option<f64>,
    /// Shorthand: `J2` referred to motor speed [kg m^2] (default 224).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub compressor_inertia_kgm2: Option<f64>,
    /// `[[train.node]]`: the inertias; the first is the motor rotor.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub node: Vec<NodeSpec>,
    /// `[[train.element]]`: the two-node elements.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub element: Vec<ElementSpec>,
    /// Stiffness-proportional damping `beta` [s] on every train element (default 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stiffness_proportional_damping_s: Option<f64>,
    /// The element whose metrics are the SPEC.md section 5 keys (default: the first coupling,
    /// else the first element).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub main_coupling: Option<String>,
}

/// Paper shorthand defaults of `[train]` (SPEC.md section 2).
pub const SHORTHAND_INERTIA_KGM2: (f64, f64) = (139.0, 224.0);

/// One `[[train.node]]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NodeSpec {
    /// Unique name.
    pub name: String,
    /// Physical inertia on its own shaft [kg m^2].
    pub inertia_kgm2: f64,
    /// Share of the load torque acting here (default 0; shares sum to 1).
    #[serde(default)]
    pub load_share: f64,
}

/// One `[[train.element]]`. Which keys apply depends on `kind`; a key given for a kind that
/// does not take it is an input error naming it.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ElementSpec {
    /// Unique name.
    pub name: String,
    /// The parent node (motor side).
    pub from: String,
    /// The child node.
    pub to: String,
    /// `"shaft"`, `"gear"` or `"coupling"`.
    pub kind: String,
    /// Shaft: physical stiffness on its own shaft [N m/rad].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stiffness_nm_per_rad: Option<f64>,
    /// Gear: speed of `to` / speed of `from` (> 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ratio: Option<f64>,
    /// Gear: torsional mesh stiffness referred to the `from` shaft [N m/rad].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh_stiffness_nm_per_rad: Option<f64>,
    /// Shaft or gear: explicit viscous damping [N m s/rad] (default 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping_nms_per_rad: Option<f64>,
    /// Dynamic magnifier `M` (`C = K/(M w_d)`); a coupling's rubber law (default 2.5), a
    /// shaft's or gear's instead of `damping_nms_per_rad`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dynamic_magnifier: Option<f64>,
    /// Floor of the magnifier law's damping frequency [Hz] (default 1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping_floor_hz: Option<f64>,
    /// Coupling: `K_G` [N m/rad].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gear_stiffness_nm_per_rad: Option<f64>,
    /// Coupling: `C_G` [N m s/rad] or `"rigid"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gear_damping_nms_per_rad: Option<DampingSpec>,
    /// Coupling: `"linear"`, `"paper-table2"` or `"inline"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rubber: Option<String>,
    /// Coupling: inline rubber curve.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rubber_curve: Option<RubberCurveSpec>,
    /// Coupling: linear `K_R` [N m/rad].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rubber_stiffness_nm_per_rad: Option<f64>,
    /// Coupling: stiffness of a non-linear rubber for linear analyses [N m/rad].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub linearised_stiffness_nm_per_rad: Option<f64>,
    /// Coupling: hardness scale.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rubber_stiffness_scale: Option<f64>,
    /// The element's own S-N curve (rainflow and damage of its torque); the main coupling's
    /// is `[fatigue]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fatigue: Option<FatigueSpec>,
    /// Catalogue nominal torque `T_KN` [N m], against the steady torque at synchronism times
    /// `service_factor`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nominal_torque_nm: Option<f64>,
    /// Catalogue maximum torque `T_Kmax` [N m], against the start-up peak total torque.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_torque_nm: Option<f64>,
    /// Catalogue permissible vibratory torque `T_KW` [N m, amplitude], against the rainflow
    /// amplitudes of the elastic torque.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vibratory_torque_nm: Option<f64>,
    /// Catalogue overload torque `T_KOL` [N m], against the start-up peak total torque.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub overload_torque_nm: Option<f64>,
    /// Service factor on the steady torque (API 671; default 1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub service_factor: Option<f64>,
}

/// A damping value or the word `"rigid"`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(untagged)]
pub enum DampingSpec {
    /// A finite damping [N m s/rad].
    Value(f64),
    /// `"rigid"`.
    Word(String),
}

/// `[coupling]`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CouplingSpec {
    /// `K_G` [N m/rad].
    pub gear_stiffness_nm_per_rad: f64,
    /// `C_G` [N m s/rad] or `"rigid"`.
    pub gear_damping_nms_per_rad: DampingSpec,
    /// `"linear"`, `"paper-table2"` or `"inline"` (then `[coupling.rubber_curve]`).
    pub rubber: String,
    /// Inline rubber curve.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rubber_curve: Option<RubberCurveSpec>,
    /// Linear `K_R` [N m/rad].
    pub rubber_stiffness_nm_per_rad: f64,
    /// Stiffness of a non-linear rubber for linear analyses [N m/rad].
    pub linearised_stiffness_nm_per_rad: f64,
    /// Hardness scale.
    pub rubber_stiffness_scale: f64,
    /// Dynamic magnifier `M`.
    pub dynamic_magnifier: f64,
    /// Damping frequency floor [Hz].
    pub damping_floor_hz: f64,
    /// Catalogue nominal torque `T_KN` [N m], against the steady torque at synchronism times
    /// `service_factor`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nominal_torque_nm: Option<f64>,
    /// Catalogue maximum torque `T_Kmax` [N m], against the start-up peak total torque.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_torque_nm: Option<f64>,
    /// Catalogue permissible vibratory torque `T_KW` [N m, amplitude], against the rainflow
    /// amplitudes of the elastic torque.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vibratory_torque_nm: Option<f64>,
    /// Catalogue overload torque `T_KOL` [N m], against the start-up peak total torque.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub overload_torque_nm: Option<f64>,
    /// Service factor on the steady torque (API 671; default 1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub service_factor: Option<f64>,
}

impl Default for CouplingSpec {
    fn default() -> Self {
        Self {
            gear_stiffness_nm_per_rad: 9.77e7,
            gear_damping_nms_per_rad: DampingSpec::Word("rigid".into()),
            rubber: "linear".into(),
            rubber_curve: None,
            rubber_stiffness_nm_per_rad: 0.47e6,
            linearised_stiffness_nm_per_rad: 0.47e6,
            rubber_stiffness_scale: 1.0,
            dynamic_magnifier: 2.5,
            damping_floor_hz: 1.0,
            nominal_torque_nm: None,
            max_torque_nm: None,
            vibratory_torque_nm: None,
            overload_torque_nm: None,
            service_factor: None,
        }
    }
}

/// The catalogue rating keys of a coupling or element (`[coupling]`, `[[train.element]]`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RatingsSpec {
    /// `nominal_torque_nm`.
    pub nominal_torque_nm: Option<f64>,
    /// `max_torque_nm`.
    pub max_torque_nm: Option<f64>,
    /// `vibratory_torque_nm`.
    pub vibratory_torque_nm: Option<f64>,
    /// `overload_torque_nm`.
    pub overload_torque_nm: Option<f64>,
    /// `service_factor`.
    pub service_factor: Option<f64>,
}

macro_rules! ratings_spec {
    ($t:ty) => {
        impl $t {
            /// Its catalogue rating keys.
            pub fn ratings_spec(&self) -> RatingsSpec {
                RatingsSpec {
                    nominal_torque_nm: self.nominal_torque_nm,
                    max_torque_nm: self.max_torque_nm,
                    vibratory_torque_nm: self.vibratory_torque_nm,
                    overload_torque_nm: self.overload_torque_nm,
                    service_factor: self.service_factor,
                }
            }
        }
    };
}
ratings_spec!(CouplingSpec);
ratings_spec!(ElementSpec);

/// `[coupling.rubber_curve]`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RubberCurveSpec {
    /// Torque in kN m against deflection in degrees, descending powers (1 to 9 coefficients).
    pub torque_knm_vs_deg: Vec<f64>,
}

/// `[absorber]`: the paper shorthand (`placement` and its ring design) or the general
/// `[[absorber.ring]]` list (SPEC.md section 8.3); the stiffness rule and the common detuning
/// scales apply to every ring in both forms.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct AbsorberSpec {
    /// Shorthand: ring placement (default `"none"`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub placement: Option<Placement>,
    /// Shorthand: `mu = J_a / J_M` (default 0.25).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mass_ratio: Option<f64>,
    /// Shorthand: rubber stiffness of the design ("original") system [N m/rad] (default 0.47e6).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub design_rubber_stiffness_nm_per_rad: Option<f64>,
    /// Stiffness rule of every ring.
    pub stiffness_rule: StiffnessRule,
    /// Shorthand: explicit ring inertia [kg m^2].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inertia_kgm2: Option<f64>,
    /// Shorthand: explicit ring stiffness [N m/rad].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stiffness_nm_per_rad: Option<f64>,
    /// Shorthand: explicit ring damping [N m s/rad].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping_nms_per_rad: Option<f64>,
    /// Detuning of every ring: stiffness.
    pub stiffness_scale: f64,
    /// Detuning of every ring: inertia.
    pub inertia_scale: f64,
    /// Detuning of every ring: damping.
    pub damping_scale: f64,
    /// Shorthand: `[absorber.motor]` scales.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motor: Option<RingScales>,
    /// Shorthand: `[absorber.compressor]` scales.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub compressor: Option<RingScales>,
    /// `[[absorber.ring]]`: rings of a general train.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub ring: Vec<RingSpec>,
}

impl Default for AbsorberSpec {
    fn default() -> Self {
        Self {
            placement: None,
            mass_ratio: None,
            design_rubber_stiffness_nm_per_rad: None,
            stiffness_rule: StiffnessRule::Ring,
            inertia_kgm2: None,
            stiffness_nm_per_rad: None,
            damping_nms_per_rad: None,
            stiffness_scale: 1.0,
            inertia_scale: 1.0,
            damping_scale: 1.0,
            motor: None,
            compressor: None,
            ring: vec![],
        }
    }
}

/// Paper shorthand defaults of `[absorber]`: `(mass_ratio, design_rubber_stiffness_nm_per_rad)`.
pub const SHORTHAND_ABSORBER: (f64, f64) = (0.25, 0.47e6);

/// One `[[absorber.ring]]` (SPEC.md section 8.3).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RingSpec {
    /// Unique name.
    pub name: String,
    /// Host node.
    pub node: String,
    /// `mu = J_a / J_M` of the Kelly design (default 0.25).
    #[serde(default = "default_mass_ratio")]
    pub mass_ratio: f64,
    /// Flexible mode the ring is designed on (1 = lowest, default 1).
    #[serde(default = "default_design_mode")]
    pub design_mode: i64,
    /// Node where the design mode is normalised to unit amplitude: a node name or `"host"`
    /// (default: the motor node).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub design_node: Option<String>,
    /// Rubber stiffness of the main coupling in the design train [N m/rad] (default: the
    /// main coupling's own linear or linearised stiffness).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub design_rubber_stiffness_nm_per_rad: Option<f64>,
    /// Explicit ring inertia, physical [kg m^2].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inertia_kgm2: Option<f64>,
    /// Explicit ring stiffness, physical [N m/rad].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stiffness_nm_per_rad: Option<f64>,
    /// Explicit ring damping, physical [N m s/rad].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping_nms_per_rad: Option<f64>,
    /// Detuning: stiffness scale.
    #[serde(default = "one")]
    pub stiffness_scale: f64,
    /// Detuning: inertia scale.
    #[serde(default = "one")]
    pub inertia_scale: f64,
    /// Detuning: damping scale.
    #[serde(default = "one")]
    pub damping_scale: f64,
}

fn default_mass_ratio() -> f64 {
    SHORTHAND_ABSORBER.0
}

fn default_design_mode() -> i64 {
    1
}

fn one() -> f64 {
    1.0
}

/// Per-ring detuning scales.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RingScales {
    /// Stiffness scale.
    pub stiffness_scale: f64,
    /// Inertia scale.
    pub inertia_scale: f64,
    /// Damping scale.
    pub damping_scale: f64,
}

impl Default for RingScales {
    fn default() -> Self {
        Self {
            stiffness_scale: 1.0,
            inertia_scale: 1.0,
            damping_scale: 1.0,
        }
    }
}

/// `[simulation]`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSpec {
    /// `"fixed"`: every step is `dt_s`; `"adaptive"`: error-controlled steps of
    /// `dt_max_s / 2^k` (the first the largest at or below `dt_s`).
    pub step_control: String,
    /// `"newmark"` (the default): the paper's average-acceleration step; `"newmark4"`: that
    /// step composed to order 4 (`model::train::Integrator`), fixed steps only; `"rk4"`: the
    /// classical explicit Runge-Kutta method of order 4, fixed steps, curves motors.
    pub integrator: String,
    /// Time step [s] (adaptive: the first step).
    pub dt_s: f64,
    /// Adaptive: local error per step, relative (see `solver` docs).
    pub step_tolerance: f64,
    /// Adaptive: smallest step [s] (rounded down to `dt_max_s / 2^k`).
    pub dt_min_s: f64,
    /// Adaptive: largest step [s].
    pub dt_max_s: f64,
    /// Adaptive: fewest steps per cycle of the excitation (twice the slip frequency).
    pub steps_per_excitation_cycle: f64,
    /// End time [s].
    pub t_end_s: f64,
    /// Pull-in speed [p.u.].
    pub pullin_speed_pu: f64,
    /// Relative Newton tolerance.
    pub newton_tolerance: f64,
    /// Newton iteration bound.
    pub newton_max_iterations: i64,
    /// `"rest"` (the default: a start-up from standstill) or `"running"`: a motor modelled by
    /// its windings starts in its steady state on the supply under the train's load
    /// (`model::machine::RunningPoint`), for an event met in service.
    pub start: String,
}

impl Default for SimulationSpec {
    fn default() -> Self {
        Self {
            step_control: "fixed".into(),
            integrator: "newmark".into(),
            dt_s: 5e-4,
            step_tolerance: 1e-4,
            dt_min_s: 1e-5,
            dt_max_s: 4e-3,
            steps_per_excitation_cycle: 20.0,
            t_end_s: 16.0,
            pullin_speed_pu: 0.99,
            newton_tolerance: 1e-7,
            newton_max_iterations: 25,
            start: "rest".into(),
        }
    }
}

/// `[supply]`: the source of a motor modelled by its windings (SPEC.md 9.2). Every key is
/// optional: the machine's rated voltage and frequency, no source impedance, `a_on = 0`.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SupplySpec {
    /// Source line-to-line rms voltage [V].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub voltage_v: Option<f64>,
    /// Source frequency [Hz].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frequency_hz: Option<f64>,
    /// Source resistance per phase [ohm].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resistance_ohm: Option<f64>,
    /// Source inductance per phase [H].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inductance_h: Option<f64>,
    /// Short-circuit power at the motor's bus [MVA] (with `x_over_r`, instead of the
    /// resistance and inductance).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub short_circuit_mva: Option<f64>,
    /// `X/R` of the source impedance (with `short_circuit_mva`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x_over_r: Option<f64>,
    /// Phase a's source voltage angle at `t = 0` [deg] (-90: a sine source).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub switch_on_angle_deg: Option<f64>,
}

/// `[[event]]`: one electrical event (SPEC.md 9.3). Which keys a kind reads is checked when
/// the scenario is resolved (`scenario::windings::events`).
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EventSpec {
    /// Its name (letters, digits and `_`): study inputs are `event.NAME.t_s`, ...
    pub name: String,
    /// `"voltage_dip"`, `"short_circuit"`, `"interruption"`, `"star_delta"`, `"field_apply"`.
    pub kind: String,
    /// Start [s].
    pub t_s: f64,
    /// Duration [s] (every kind but `field_apply`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
    /// `voltage_dip`: retained voltage (0..1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub retained: Option<f64>,
    /// `voltage_dip`: phase jump during the dip [deg].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase_jump_deg: Option<f64>,
    /// `short_circuit`: `"abc"` (three-phase) or `"bc"` (line to line).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phases: Option<String>,
    /// `short_circuit`: fault resistance [ohm].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault_resistance_ohm: Option<f64>,
    /// `short_circuit`: the motor is supplied again after the clearing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reconnect: Option<bool>,
    /// The event's metrics window extends this long past its end [s] (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window_s: Option<f64>,
}

/// `[fatigue]`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct FatigueSpec {
    /// Basquin exponent `m`.
    pub basquin_exponent: f64,
    /// `N_ref`.
    pub reference_cycles: f64,
    /// `S_ref` [p.u.].
    pub reference_amplitude_pu: f64,
    /// Name of the shaft or coupling section the S-N curve belongs to (reports only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub section: Option<String>,
    /// Nominal stress in that section at 1 p.u. (rated) torque [MPa]; with it the S-N curve
    /// is given in stress (`reference_amplitude_mpa`, `endurance_limit_mpa`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stress_per_torque_mpa: Option<f64>,
    /// Stress concentration factor `K_t` of the section (keyway, shoulder fillet).
    pub stress_concentration: f64,
    /// `S_ref` as a stress amplitude [MPa] (needs `stress_per_torque_mpa`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference_amplitude_mpa: Option<f64>,
    /// Endurance limit as a stress amplitude [MPa]: smaller cycles do no damage.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub endurance_limit_mpa: Option<f64>,
    /// Endurance limit as a torque amplitude [p.u.].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub endurance_limit_pu: Option<f64>,
    /// Starts the section must survive (API 617 practice: often 1,000-5,000); studies report
    /// P(safe_starts < required_starts).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub required_starts: Option<f64>,
    /// Mean-stress correction of each rainflow cycle: `"none"` (default), `"goodman"` or
    /// `"gerber"` (needs `stress_per_torque_mpa` and `ultimate_strength_mpa`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_stress_correction: Option<String>,
    /// Ultimate strength of the section in the S-N curve's stress measure [MPa] (torsional
    /// shear stresses: the shear ultimate, about 0.67 x the tensile one for steels).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ultimate_strength_mpa: Option<f64>,
}

impl Default for FatigueSpec {
    fn default() -> Self {
        Self {
            basquin_exponent: 6.0,
            reference_cycles: 1e6,
            reference_amplitude_pu: 1.0,
            section: None,
            stress_per_torque_mpa: None,
            stress_concentration: 1.0,
            reference_amplitude_mpa: None,
            endurance_limit_mpa: None,
            endurance_limit_pu: None,
            required_starts: None,
            mean_stress_correction: None,
            ultimate_strength_mpa: None,
        }
    }
}

/// `[study]`: a Monte-Carlo study around the scenario (validated and run by the application
/// crate's `torsim::study`).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StudySpec {
    /// Number of samples (default 1000).
    pub samples: Option<u64>,
    /// Seed (default 1).
    pub seed: Option<u64>,
    /// Sampler: `random`, `lhs` or `sobol` (default `sobol`).
    pub sampler: Option<String>,
    /// Varied inputs, in column order.
    #[serde(default)]
    pub vary: Vec<VarySpec>,
    /// Rank (Spearman) correlations between varied inputs.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub correlate: Vec<CorrelateSpec>,
}

/// One `[[study.vary]]` entry: a distribution on a numeric scenario key.
///
/// Parameters are absolute (`mean`, `sd`, `lo`, `hi`, `mode`) or relative to the key's
/// nominal value (`rel_sd` = sd / nominal; `rel_lo`, `rel_hi`, `rel_mode` = factors of the
/// nominal, so `rel_lo = 0.97` is 3 % below it). `mean` and `mode` default to the nominal.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct VarySpec {
    /// Dotted scenario key, e.g. `train.motor_inertia_kgm2`.
    pub key: String,
    /// Further keys that take the same sampled value (e.g. both torque scales for one supply
    /// voltage).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub also: Vec<String>,
    /// `normal`, `lognormal`, `uniform`, `truncnormal` or `triangular`.
    pub dist: String,
    /// Mean (normal, truncnormal: of the parent normal; lognormal: arithmetic mean).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean: Option<f64>,
    /// Standard deviation (normal, truncnormal: of the parent normal; lognormal: arithmetic).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sd: Option<f64>,
    /// `sd` relative to the nominal (lognormal: the coefficient of variation).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rel_sd: Option<f64>,
    /// Lower bound (uniform, truncnormal, triangular).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lo: Option<f64>,
    /// Upper bound.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hi: Option<f64>,
    /// Lower bound as a factor of the nominal.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rel_lo: Option<f64>,
    /// Upper bound as a factor of the nominal.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rel_hi: Option<f64>,
    /// Mode (triangular).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mode: Option<f64>,
    /// Mode as a factor of the nominal.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rel_mode: Option<f64>,
}

/// One `[[study.correlate]]` entry: a Spearman rank correlation between two varied keys.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CorrelateSpec {
    /// The two `key`s of `[[study.vary]]` entries.
    pub keys: [String; 2],
    /// Spearman rank correlation in (-1, 1).
    pub rank: f64,
}

/// `[limits]`: the ratings a study's exceedance probabilities are computed against.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LimitsSpec {
    /// Coupling peak torque rating [% T_r], against `max_coupling_torque_pct`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coupling_peak_torque_pct: Option<f64>,
    /// Peak-to-peak coupling deflection limit [deg], against `max_pp_deflection_deg`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pp_deflection_deg: Option<f64>,
    /// Absorber ring deflection limit [deg], against the larger of the two rings.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub absorber_deflection_deg: Option<f64>,
    /// Whether to count samples with a natural frequency within the API 617 separation
    /// margin (10 %) of 1x / 2x line frequency or 1x running speed (default true).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub separation_margin: Option<bool>,
    /// `[limits.element.NAME]`: ratings of one train element (a general train's couplings,
    /// shafts, meshes), keyed by element name.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub element: std::collections::BTreeMap<String, ElementLimitsSpec>,
    /// `[limits.ring.NAME]`: ratings of one ring, keyed by ring name.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub ring: std::collections::BTreeMap<String, RingLimitsSpec>,
}

/// `[limits.element.NAME]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ElementLimitsSpec {
    /// Peak total torque rating [% T_r], against `elem_NAME_max_torque_pct`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peak_torque_pct: Option<f64>,
    /// Peak-to-peak twist limit [deg, physical], against `elem_NAME_max_pp_twist_deg`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pp_twist_deg: Option<f64>,
}

/// `[limits.ring.NAME]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RingLimitsSpec {
    /// Deflection limit [deg, physical], against `ring_NAME_max_deflection_deg`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deflection_deg: Option<f64>,
}
