//! The scenario file of SPEC.md section 7: parse, validate, resolve into a [`Train`].
//!
//! Every key carries its unit; omitted keys take the paper's values; an unknown key, a wrong
//! type or an out-of-range value is an [`Error`] naming the key, the value and the allowed range.
//! The presets in `scenarios/` are embedded in the binary.
//!
//! Decisions where SPEC.md is silent:
//! - `rubber_stiffness_scale` (hardness) also multiplies `linearised_stiffness_nm_per_rad`: a
//!   harder rubber is stiffer in every analysis, linear or not.
//! - Detuning scales compose: a ring's value is design (or override) x the common
//!   `[absorber]` scale x the ring's own `[absorber.motor]` / `[absorber.compressor]` scale.
//! - The absorber is designed on the scenario's own inertias with the design rubber stiffness;
//!   a study that must keep the ring fixed while the machine varies sets explicit overrides.
//! - `dt_s` must resolve twice the line frequency with at least 10 steps a cycle, and
//!   `pullin_speed_pu` lies in (0, 1.1) where the torque curves are defined.

use crate::error::{invalid, Error, Result};
use crate::model::absorber::kelly;
use crate::model::curves::{TABLE1_AVG, TABLE1_LOAD, TABLE1_OSC, TABLE2_TORQUE_KNM};
use crate::model::{
    Coupling, Fatigue, Motor, Placement, Poly8, Ring, Rubber, Simulation, StiffnessRule, Train,
};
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
    /// `[train]`.
    #[serde(default)]
    pub train: TrainSpec,
    /// `[coupling]`.
    #[serde(default)]
    pub coupling: CouplingSpec,
    /// `[absorber]`.
    #[serde(default)]
    pub absorber: AbsorberSpec,
    /// `[simulation]`.
    #[serde(default)]
    pub simulation: SimulationSpec,
    /// `[fatigue]`.
    #[serde(default)]
    pub fatigue: FatigueSpec,
    /// `[study]`: parsed here, used by the Monte-Carlo studies.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub study: Option<StudySpec>,
    /// `[limits]`: ratings for the studies' exceedance probabilities.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limits: Option<LimitsSpec>,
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

/// `[train]`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TrainSpec {
    /// `J1` [kg m^2].
    pub motor_inertia_kgm2: f64,
    /// `J2` referred to motor speed [kg m^2].
    pub compressor_inertia_kgm2: f64,
}

impl Default for TrainSpec {
    fn default() -> Self {
        Self {
            motor_inertia_kgm2: 139.0,
            compressor_inertia_kgm2: 224.0,
        }
    }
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
        }
    }
}

/// `[coupling.rubber_curve]`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RubberCurveSpec {
    /// Torque in kN m against deflection in degrees, descending powers (1 to 9 coefficients).
    pub torque_knm_vs_deg: Vec<f64>,
}

/// `[absorber]`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct AbsorberSpec {
    /// Ring placement.
    pub placement: Placement,
    /// `mu = J_a / J_M`.
    pub mass_ratio: f64,
    /// Rubber stiffness of the design ("original") system [N m/rad].
    pub design_rubber_stiffness_nm_per_rad: f64,
    /// Stiffness rule.
    pub stiffness_rule: StiffnessRule,
    /// Explicit ring inertia [kg m^2].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inertia_kgm2: Option<f64>,
    /// Explicit ring stiffness [N m/rad].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stiffness_nm_per_rad: Option<f64>,
    /// Explicit ring damping [N m s/rad].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping_nms_per_rad: Option<f64>,
    /// Detuning of both rings: stiffness.
    pub stiffness_scale: f64,
    /// Detuning of both rings: inertia.
    pub inertia_scale: f64,
    /// Detuning of both rings: damping.
    pub damping_scale: f64,
    /// `[absorber.motor]` scales.
    pub motor: RingScales,
    /// `[absorber.compressor]` scales.
    pub compressor: RingScales,
}

impl Default for AbsorberSpec {
    fn default() -> Self {
        Self {
            placement: Placement::None,
            mass_ratio: 0.25,
            design_rubber_stiffness_nm_per_rad: 0.47e6,
            stiffness_rule: StiffnessRule::Ring,
            inertia_kgm2: None,
            stiffness_nm_per_rad: None,
            damping_nms_per_rad: None,
            stiffness_scale: 1.0,
            inertia_scale: 1.0,
            damping_scale: 1.0,
            motor: RingScales::default(),
            compressor: RingScales::default(),
        }
    }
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
    /// Time step [s].
    pub dt_s: f64,
    /// End time [s].
    pub t_end_s: f64,
    /// Pull-in speed [p.u.].
    pub pullin_speed_pu: f64,
    /// Relative Newton tolerance.
    pub newton_tolerance: f64,
    /// Newton iteration bound.
    pub newton_max_iterations: i64,
}

impl Default for SimulationSpec {
    fn default() -> Self {
        Self {
            dt_s: 5e-4,
            t_end_s: 16.0,
            pullin_speed_pu: 0.99,
            newton_tolerance: 1e-7,
            newton_max_iterations: 25,
        }
    }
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
        }
    }
}

impl FatigueSpec {
    /// The S-N curve in p.u. torque: `(S_ref [p.u.], endurance [p.u.])`. With a stress factor,
    /// a stress amplitude `S` corresponds to the torque amplitude `S / (K_t k_s)`.
    pub fn resolved(&self) -> Result<(f64, f64)> {
        let kt = within(
            "fatigue.stress_concentration",
            self.stress_concentration,
            1.0,
            20.0,
            false,
            false,
        )?;
        match self.stress_per_torque_mpa {
            Some(ks) => {
                let ks = positive("fatigue.stress_per_torque_mpa", ks)?;
                if self.reference_amplitude_pu != 1.0 {
                    return Err(invalid("fatigue.reference_amplitude_pu", self.reference_amplitude_pu, "left out when stress_per_torque_mpa is given (use reference_amplitude_mpa)"));
                }
                if self.endurance_limit_pu.is_some() {
                    return Err(invalid(
                        "fatigue.endurance_limit_pu",
                        "given",
                        "left out when stress_per_torque_mpa is given (use endurance_limit_mpa)",
                    ));
                }
                let s_ref = self.reference_amplitude_mpa.ok_or_else(|| {
                    invalid(
                        "fatigue.reference_amplitude_mpa",
                        "missing",
                        "a stress amplitude [MPa] > 0 when stress_per_torque_mpa is given",
                    )
                })?;
                let s_ref = positive("fatigue.reference_amplitude_mpa", s_ref)?;
                let e = self
                    .endurance_limit_mpa
                    .map(|e| non_negative("fatigue.endurance_limit_mpa", e))
                    .transpose()?
                    .unwrap_or(0.0);
                Ok((s_ref / (kt * ks), e / (kt * ks)))
            }
            None => {
                for (k, v) in [
                    (
                        "fatigue.reference_amplitude_mpa",
                        self.reference_amplitude_mpa,
                    ),
                    ("fatigue.endurance_limit_mpa", self.endurance_limit_mpa),
                ] {
                    if v.is_some() {
                        return Err(invalid(
                            k,
                            "given",
                            "only together with fatigue.stress_per_torque_mpa",
                        ));
                    }
                }
                if kt != 1.0 {
                    return Err(invalid(
                        "fatigue.stress_concentration",
                        kt,
                        "1 unless fatigue.stress_per_torque_mpa is given",
                    ));
                }
                let s_ref = positive(
                    "fatigue.reference_amplitude_pu",
                    self.reference_amplitude_pu,
                )?;
                let e = self
                    .endurance_limit_pu
                    .map(|e| non_negative("fatigue.endurance_limit_pu", e))
                    .transpose()?
                    .unwrap_or(0.0);
                Ok((s_ref, e))
            }
        }
    }
}

/// `[study]`: a Monte-Carlo study around the scenario (validated and run by [`crate::study`]).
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
}

/// The built-in presets: `(name, TOML text)`.
pub const PRESETS: [(&str, &str); 7] = [
    ("paper-fig08", include_str!("../scenarios/paper-fig08.toml")),
    ("paper-fig09", include_str!("../scenarios/paper-fig09.toml")),
    ("paper-fig10", include_str!("../scenarios/paper-fig10.toml")),
    ("paper-fig14", include_str!("../scenarios/paper-fig14.toml")),
    ("paper-fig15", include_str!("../scenarios/paper-fig15.toml")),
    ("paper-fig17", include_str!("../scenarios/paper-fig17.toml")),
    (
        "paper-fig15-study",
        include_str!("../scenarios/paper-fig15-study.toml"),
    ),
];

fn positive(key: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(key, v, "a finite number > 0"))
    }
}

fn non_negative(key: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(invalid(key, v, "a finite number >= 0"))
    }
}

fn within(key: &str, v: f64, lo: f64, hi: f64, lo_open: bool, hi_open: bool) -> Result<f64> {
    let ok_lo = if lo_open { v > lo } else { v >= lo };
    let ok_hi = if hi_open { v < hi } else { v <= hi };
    if v.is_finite() && ok_lo && ok_hi {
        Ok(v)
    } else {
        let l = if lo_open { "(" } else { "[" };
        let h = if hi_open { ")" } else { "]" };
        Err(invalid(key, v, &format!("{l}{lo}, {hi}{h}")))
    }
}

fn poly(key: &str, c: &[f64]) -> Result<Poly8> {
    if let Some(bad) = c.iter().find(|x| !x.is_finite()) {
        return Err(invalid(key, bad, "finite coefficients"));
    }
    Poly8::from_descending(c).ok_or_else(|| {
        invalid(
            key,
            format!("{} coefficients", c.len()),
            "1 to 9 coefficients",
        )
    })
}

impl Scenario {
    /// Parses TOML text; `origin` names the file or preset in messages.
    ///
    /// ```
    /// let s = torsim::scenario::Scenario::from_toml_str("[train]\nmotor_inertia_kgm2 = 150.0", "x").unwrap();
    /// assert_eq!(s.train.motor_inertia_kgm2, 150.0);
    /// let e = torsim::scenario::Scenario::from_toml_str("[train]\nmotr_inertia = 1.0", "x").unwrap_err();
    /// assert!(e.to_string().contains("motr_inertia"));
    /// ```
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self> {
        toml::from_str::<Scenario>(text).map_err(|e| {
            let mut message = e.message().trim().replace('\n', " ");
            if let Some(span) = e.span() {
                let line_no = text[..span.start.min(text.len())].matches('\n').count() + 1;
                let line = text.lines().nth(line_no - 1).unwrap_or("").trim();
                message = format!("line {line_no} (`{line}`): {message}");
            }
            Error::Parse {
                origin: origin.to_string(),
                message,
            }
        })
    }

    /// A built-in preset by name.
    pub fn preset(name: &str) -> Result<Self> {
        let text = PRESETS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, t)| *t)
            .ok_or_else(|| Error::UnknownScenario(name.to_string()))?;
        Self::from_toml_str(text, name)
    }

    /// Validates every value and resolves defaults, the absorber design, overrides and scales.
    pub fn resolve(&self) -> Result<Train> {
        let m = &self.motor;
        let f_l = within(
            "motor.line_frequency_hz",
            m.line_frequency_hz,
            1.0,
            1000.0,
            false,
            false,
        )?;
        if m.poles < 2 || m.poles % 2 != 0 || m.poles > 200 {
            return Err(invalid(
                "motor.poles",
                m.poles,
                "an even integer from 2 to 200",
            ));
        }
        let (average, oscillating, load) = match (m.torque_curves.as_str(), &m.curves) {
            ("paper-table1", None) => (TABLE1_AVG, TABLE1_OSC, TABLE1_LOAD),
            ("inline", Some(c)) => (
                poly("motor.curves.avg", &c.avg)?,
                poly("motor.curves.osc", &c.osc)?,
                poly("motor.curves.load", &c.load)?,
            ),
            ("paper-table1", Some(_)) => {
                return Err(invalid(
                    "motor.torque_curves",
                    "\"paper-table1\"",
                    "\"inline\" when [motor.curves] is given",
                ))
            }
            ("inline", None) => {
                return Err(invalid(
                    "motor.curves",
                    "missing",
                    "a [motor.curves] table with avg, osc, load",
                ))
            }
            (other, _) => {
                return Err(invalid(
                    "motor.torque_curves",
                    format!("\"{other}\""),
                    "\"paper-table1\" or \"inline\"",
                ))
            }
        };
        let motor = Motor {
            rated_power_w: positive("motor.rated_power_w", m.rated_power_w)?,
            line_frequency_hz: f_l,
            poles: m.poles as u32,
            average,
            oscillating,
            load,
            average_torque_scale: non_negative(
                "motor.average_torque_scale",
                m.average_torque_scale,
            )?,
            oscillating_torque_scale: non_negative(
                "motor.oscillating_torque_scale",
                m.oscillating_torque_scale,
            )?,
            load_torque_scale: non_negative("motor.load_torque_scale", m.load_torque_scale)?,
        };
        let j1 = positive("train.motor_inertia_kgm2", self.train.motor_inertia_kgm2)?;
        let j2 = positive(
            "train.compressor_inertia_kgm2",
            self.train.compressor_inertia_kgm2,
        )?;

        let c = &self.coupling;
        let k_g = positive(
            "coupling.gear_stiffness_nm_per_rad",
            c.gear_stiffness_nm_per_rad,
        )?;
        let c_g = match &c.gear_damping_nms_per_rad {
            DampingSpec::Word(w) if w == "rigid" => None,
            DampingSpec::Word(w) => {
                return Err(invalid(
                    "coupling.gear_damping_nms_per_rad",
                    format!("\"{w}\""),
                    "\"rigid\" or a finite number > 0",
                ))
            }
            DampingSpec::Value(v) => Some(positive("coupling.gear_damping_nms_per_rad", *v)?),
        };
        let scale = positive("coupling.rubber_stiffness_scale", c.rubber_stiffness_scale)?;
        let rubber = match (c.rubber.as_str(), &c.rubber_curve) {
            ("linear", _) => Rubber::Linear {
                stiffness_nm_per_rad: scale
                    * positive(
                        "coupling.rubber_stiffness_nm_per_rad",
                        c.rubber_stiffness_nm_per_rad,
                    )?,
            },
            ("paper-table2", _) | ("inline", Some(_)) => {
                let curve = if c.rubber == "inline" {
                    poly(
                        "coupling.rubber_curve.torque_knm_vs_deg",
                        c.rubber_curve
                            .as_ref()
                            .map_or(&[][..], |r| &r.torque_knm_vs_deg[..]),
                    )?
                } else {
                    TABLE2_TORQUE_KNM
                };
                check_rubber_curve(&curve)?;
                Rubber::Polynomial {
                    torque_knm_vs_deg: curve,
                    scale,
                    linearised_stiffness_nm_per_rad: scale
                        * positive(
                            "coupling.linearised_stiffness_nm_per_rad",
                            c.linearised_stiffness_nm_per_rad,
                        )?,
                }
            }
            ("inline", None) => {
                return Err(invalid(
                    "coupling.rubber_curve",
                    "missing",
                    "a [coupling.rubber_curve] table with torque_knm_vs_deg",
                ))
            }
            (other, _) => {
                return Err(invalid(
                    "coupling.rubber",
                    format!("\"{other}\""),
                    "\"linear\", \"paper-table2\" or \"inline\"",
                ))
            }
        };
        let coupling = Coupling {
            gear_stiffness_nm_per_rad: k_g,
            gear_damping_nms_per_rad: c_g,
            rubber,
            dynamic_magnifier: positive("coupling.dynamic_magnifier", c.dynamic_magnifier)?,
            damping_floor_hz: positive("coupling.damping_floor_hz", c.damping_floor_hz)?,
        };

        let a = &self.absorber;
        let mu = within("absorber.mass_ratio", a.mass_ratio, 0.0, 1.0, true, false)?;
        let k_design = positive(
            "absorber.design_rubber_stiffness_nm_per_rad",
            a.design_rubber_stiffness_nm_per_rad,
        )?;
        let s_k = positive("absorber.stiffness_scale", a.stiffness_scale)?;
        let s_j = positive("absorber.inertia_scale", a.inertia_scale)?;
        let s_c = non_negative("absorber.damping_scale", a.damping_scale)?;
        let ring_scale = |k: &str, r: &RingScales| -> Result<[f64; 3]> {
            Ok([
                positive(&format!("{k}.stiffness_scale"), r.stiffness_scale)?,
                positive(&format!("{k}.inertia_scale"), r.inertia_scale)?,
                non_negative(&format!("{k}.damping_scale"), r.damping_scale)?,
            ])
        };
        let ring_scales = [
            ring_scale("absorber.motor", &a.motor)?,
            ring_scale("absorber.compressor", &a.compressor)?,
        ];
        let j_over = a
            .inertia_kgm2
            .map(|v| positive("absorber.inertia_kgm2", v))
            .transpose()?;
        let k_over = a
            .stiffness_nm_per_rad
            .map(|v| positive("absorber.stiffness_nm_per_rad", v))
            .transpose()?;
        let c_over = a
            .damping_nms_per_rad
            .map(|v| non_negative("absorber.damping_nms_per_rad", v))
            .transpose()?;
        let (design, rings) = if a.placement == Placement::None {
            (None, [None, None])
        } else {
            let k_eq_design = crate::model::coupling::series(k_g, k_design);
            let d = kelly(j1, j2, k_eq_design, mu, a.stiffness_rule);
            let base = Ring {
                inertia_kgm2: j_over.unwrap_or(d.inertia_kgm2),
                stiffness_nm_per_rad: k_over.unwrap_or(d.stiffness_nm_per_rad),
                damping_nms_per_rad: c_over.unwrap_or(d.damping_nms_per_rad),
            };
            let on = a.placement.rings();
            let ring = |i: usize| {
                on[i].then(|| Ring {
                    inertia_kgm2: base.inertia_kgm2 * s_j * ring_scales[i][1],
                    stiffness_nm_per_rad: base.stiffness_nm_per_rad * s_k * ring_scales[i][0],
                    damping_nms_per_rad: base.damping_nms_per_rad * s_c * ring_scales[i][2],
                })
            };
            (Some(d), [ring(0), ring(1)])
        };

        let s = &self.simulation;
        let dt_max = 1.0 / (10.0 * 2.0 * f_l);
        let dt = within("simulation.dt_s", s.dt_s, 0.0, dt_max, true, false).map_err(|_| {
            invalid(
                "simulation.dt_s",
                s.dt_s,
                &format!(
                    "(0, {dt_max}] s: at least 10 steps a cycle of 2 x line frequency ({} Hz)",
                    2.0 * f_l
                ),
            )
        })?;
        let t_end = within("simulation.t_end_s", s.t_end_s, 0.0, 3600.0, true, false)?;
        if t_end / dt > 1e9 {
            return Err(invalid(
                "simulation.t_end_s",
                t_end,
                "at most 1e9 steps of dt_s",
            ));
        }
        let simulation = Simulation {
            dt_s: dt,
            t_end_s: t_end,
            pullin_speed_pu: within(
                "simulation.pullin_speed_pu",
                s.pullin_speed_pu,
                0.0,
                1.1,
                true,
                true,
            )?,
            newton_tolerance: within(
                "simulation.newton_tolerance",
                s.newton_tolerance,
                0.0,
                1e-3,
                true,
                false,
            )?,
            newton_max_iterations: {
                let n = s.newton_max_iterations;
                if !(1..=200).contains(&n) {
                    return Err(invalid(
                        "simulation.newton_max_iterations",
                        n,
                        "an integer from 1 to 200",
                    ));
                }
                n as u32
            },
        };
        let f = &self.fatigue;
        let (s_ref_pu, endurance_pu) = f.resolved()?;
        if let Some(n) = f.required_starts {
            positive("fatigue.required_starts", n)?;
        }
        let fatigue = Fatigue {
            basquin_exponent: positive("fatigue.basquin_exponent", f.basquin_exponent)?,
            reference_cycles: positive("fatigue.reference_cycles", f.reference_cycles)?,
            reference_amplitude_pu: s_ref_pu,
            endurance_limit_pu: endurance_pu,
        };
        Ok(Train {
            name: self.name.clone(),
            motor,
            motor_inertia_kgm2: j1,
            compressor_inertia_kgm2: j2,
            coupling,
            placement: a.placement,
            design,
            rings,
            simulation,
            fatigue,
        })
    }
}

/// A rubber curve must give a positive tangent stiffness over the fit range (0 to 2 deg).
fn check_rubber_curve(p: &Poly8) -> Result<()> {
    for i in 0..=200 {
        let x = crate::model::coupling::FIT_RANGE_DEG * i as f64 / 200.0;
        let (_, k) = p.eval_d(x);
        if k.is_nan() || k <= 0.0 {
            return Err(invalid(
                "coupling.rubber_curve",
                format!("slope {k:.4} kN m/deg at {x:.2} deg"),
                "a torque curve with positive slope from 0 to 2 deg",
            ));
        }
    }
    Ok(())
}
