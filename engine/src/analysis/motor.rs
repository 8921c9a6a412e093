//! `torsim motor`: the motor in both its forms (SPEC.md 9.1, 9.6). For a machine modelled by
//! its windings: the parameters (the standard ones where given, the circuit in SI and in per
//! unit, the short-circuit time constants), the rated current and torque, and the average
//! and pulsating (twice slip frequency) air-gap torque and the stator current against speed,
//! each at a locked constant slip under rated voltage ([`Circuit::locked_slip`]), the field
//! closed through its discharge resistor as in the asynchronous run-up. Beside it, the
//! scenario's torque-speed curves (`torque_curves`: the curves model's `T_avg` and `T_osc`,
//! paper Table 1 by default), so that the two motor models can be compared on one plot (the
//! form of the paper's Fig. 5). And the machine's steady running point on its supply under the
//! scenario's whole load (the load curve at `load_torque_scale`: load shares sum to 1), as a
//! run with `[simulation] start = "running"` starts from.
//!
//! [`Circuit::locked_slip`]: crate::model::machine::Circuit::locked_slip

use crate::error::Result;
use crate::model::machine::{CircuitPu, Kind, RunningPoint, ShortCircuitConstants, Windings};
use crate::model::Motor;
use serde::Serialize;

/// One speed of the characteristic.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MotorPoint {
    /// Speed [p.u. of synchronous].
    pub speed_pu: f64,
    /// Slip `1 - speed`.
    pub slip: f64,
    /// The windings' mean air-gap torque [% T_r] (winding models only).
    pub windings_average_pct: Option<f64>,
    /// Their torque at twice slip frequency, amplitude [% T_r].
    pub windings_pulsating_pct: Option<f64>,
    /// Stator current at line frequency, amplitude [p.u. of rated].
    pub windings_current_pu: Option<f64>,
    /// The curves model's `s_avg T_avg(n)` [% T_r].
    pub curves_average_pct: f64,
    /// The curves model's `s_osc T_osc(n)` [% T_r].
    pub curves_oscillating_pct: f64,
}

/// `torsim motor`'s report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MotorReport {
    /// Scenario name.
    pub scenario: String,
    /// `"curves"`, `"synchronous"`, `"reluctance"` or `"induction"`.
    pub model: String,
    /// Rated (shaft) power [W].
    pub rated_power_w: f64,
    /// Synchronous speed [rpm].
    pub synchronous_speed_rpm: f64,
    /// Rated torque `T_r = P_rated / w_syn` [N m] (every percentage's base).
    pub rated_torque_nm: f64,
    /// Rated line current `S / (sqrt(3) V)` [A rms] (winding models).
    pub rated_current_a: Option<f64>,
    /// The windings as resolved: the circuit in SI, the standard parameters where given, the
    /// field settings.
    pub windings: Option<Windings>,
    /// The circuit in per unit of the machine's bases.
    pub circuit_pu: Option<CircuitPu>,
    /// Short-circuit time constants of the classical conversion (standard parameters given).
    pub short_circuit: Option<ShortCircuitConstants>,
    /// The characteristic, speed 0 to 0.99 p.u. in steps of 0.01.
    pub points: Vec<MotorPoint>,
    /// The steady running point on the supply under the whole load (winding models; `None`
    /// where the load exceeds the largest steady torque: [`MotorReport::running_note`]).
    pub running_point: Option<RunningPoint>,
    /// Why there is no running point, for a winding model without one.
    pub running_note: Option<String>,
}

/// The report of motor `m` of scenario `scenario` (`Scenario::resolve_motor`).
pub fn motor_report(scenario: &str, m: &Motor) -> Result<MotorReport> {
    let tr = m.rated_torque_nm();
    // Slip 0 is left out: there the torque's two parts are one constant that depends on
    // where the locked rotor stands (a synchronous machine's load angle), not a property of
    // the machine.
    let mut points = Vec::with_capacity(100);
    for k in 0..100 {
        let n = f64::from(k) / 100.0;
        let slip = 1.0 - n;
        let (avg, osc, cur) = match &m.windings {
            Some(w) => {
                let s = w.circuit.locked_slip(slip, w.run_up_field_factor())?;
                (
                    Some(100.0 * s.mean_nm / tr),
                    Some(100.0 * s.pulsating_nm / tr),
                    Some(s.current_a / w.circuit.bases.current()),
                )
            }
            None => (None, None, None),
        };
        points.push(MotorPoint {
            speed_pu: n,
            slip,
            windings_average_pct: avg,
            windings_pulsating_pct: osc,
            windings_current_pu: cur,
            curves_average_pct: 100.0 * m.average_torque_scale * m.average.eval(n),
            curves_oscillating_pct: 100.0 * m.oscillating_torque_scale * m.oscillating.eval(n),
        });
    }
    let w = m.windings.as_ref();
    let (running_point, running_note) = match w {
        Some(w) => {
            let w_syn = m.w_syn();
            let load = |wm: f64| {
                let n = (wm / w_syn).clamp(0.0, 1.1);
                tr * m.load_torque_scale
                    * m.load.eval(n)
                    * (wm / crate::model::params::LOAD_TANH_SPEED).tanh()
            };
            match w.running_point(&load, 0.0) {
                Ok(p) => (Some(p), None),
                Err(e) => (None, Some(e.to_string())),
            }
        }
        None => (None, None),
    };
    Ok(MotorReport {
        scenario: scenario.into(),
        model: match w.map(|w| w.circuit.kind) {
            None => "curves",
            Some(Kind::Synchronous) => "synchronous",
            Some(Kind::Reluctance) => "reluctance",
            Some(Kind::Induction) => "induction",
        }
        .into(),
        rated_power_w: m.rated_power_w,
        synchronous_speed_rpm: m.speed_rpm(),
        rated_torque_nm: tr,
        rated_current_a: w.map(|w| {
            let b = &w.circuit.bases;
            b.apparent_power_va / (3f64.sqrt() * b.voltage_v)
        }),
        windings: w.cloned(),
        circuit_pu: w.map(|w| w.circuit.per_unit()),
        short_circuit: w.and_then(|w| {
            w.standard
                .map(|s| s.short_circuit_constants(w.circuit.bases.frequency_hz))
        }),
        points,
        running_point,
        running_note,
    })
}
