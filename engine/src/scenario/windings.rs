//! `[motor] model = ...` and the windings' keys (SPEC.md 9.1): which keys each model reads,
//! in which form, and the [`Windings`] they resolve to. A key that the chosen model does not
//! read is refused by name (a typo of the model, or a synchronous machine's keys on an
//! induction motor, must not be silently ignored).
//!
//! Decisions where SPEC.md is silent:
//! - The frequency and the pole count of the bases are `[motor]`'s `line_frequency_hz` and
//!   `poles`; `rated_power_w` stays the mechanical rating that `T_r` and every torque
//!   percentage refer to, `rated_apparent_power_va` and `rated_voltage_v` are the per-unit
//!   bases of the windings.
//! - A synchronous or reluctance machine is given either by its standard parameters (any of
//!   `x_d`, ... given) or by its circuit (any of `stator_resistance_ohm`, ... given), never a
//!   mix. `T_a_s` instead of `r_s` gives `r_s = x_2 / (w T_a)`, `x_2 = (x_d'' + x_q'') / 2`
//!   (the negative-sequence reactance of a machine with dampers).
//! - `field_discharge_ratio` defaults to 5 (a discharge resistor of 5 to 10 times the field's
//!   resistance is usual: it limits the induced field voltage during the asynchronous run-up
//!   and gives the field a useful share of the starting torque), `field_current_pu` to 1,
//!   `field_apply_speed_pu` to 0.95 (SPEC.md).

use super::check::{non_negative, positive, within};
use super::schema::{MotorSpec, SupplySpec};
use crate::error::{invalid, Result};
use crate::model::machine::{
    Axis, Bases, Circuit, FieldExcitation, InductionParams, Kind, StandardParams, Supply, Winding,
    Windings,
};

/// The standard parameters' keys.
const STANDARD: [&str; 11] = [
    "x_d",
    "x_q",
    "x_l",
    "x_d_t",
    "x_d_st",
    "x_q_st",
    "T_d0_t_s",
    "T_d0_st_s",
    "T_q0_st_s",
    "r_s",
    "T_a_s",
];
/// A synchronous or reluctance machine's circuit keys.
const SALIENT_CIRCUIT: [&str; 12] = [
    "stator_resistance_ohm",
    "stator_leakage_h",
    "magnetising_d_h",
    "magnetising_q_h",
    "field_resistance_ohm",
    "field_leakage_h",
    "damper_d_resistance_ohm",
    "damper_d_leakage_h",
    "damper_q_resistance_ohm",
    "damper_q_leakage_h",
    "damper_q2_resistance_ohm",
    "damper_q2_leakage_h",
];
/// An induction machine's keys (besides the stator's two of [`SALIENT_CIRCUIT`]).
const CAGE: [&str; 6] = [
    "magnetising_h",
    "rotor",
    "rotor_resistance_ohm",
    "rotor_leakage_h",
    "rotor2_resistance_ohm",
    "rotor2_leakage_h",
];
/// The field's start-up keys (synchronous only).
const FIELD: [&str; 4] = [
    "field_discharge_ratio",
    "field_current_pu",
    "field_voltage_v",
    "field_apply_speed_pu",
];
/// The rating (every winding model).
const RATING: [&str; 2] = ["rated_apparent_power_va", "rated_voltage_v"];

/// Whether key `k` of `[motor]` is given.
fn given(m: &MotorSpec, k: &str) -> bool {
    if k == "rotor" {
        return m.rotor.is_some();
    }
    value(m, k).is_some()
}

/// The value of numeric key `k` of `[motor]`'s windings.
fn value(m: &MotorSpec, k: &str) -> Option<f64> {
    match k {
        "rated_apparent_power_va" => m.rated_apparent_power_va,
        "rated_voltage_v" => m.rated_voltage_v,
        "x_d" => m.x_d,
        "x_q" => m.x_q,
        "x_l" => m.x_l,
        "x_d_t" => m.x_d_t,
        "x_d_st" => m.x_d_st,
        "x_q_st" => m.x_q_st,
        "T_d0_t_s" => m.t_d0_t_s,
        "T_d0_st_s" => m.t_d0_st_s,
        "T_q0_st_s" => m.t_q0_st_s,
        "r_s" => m.r_s,
        "T_a_s" => m.t_a_s,
        "stator_resistance_ohm" => m.stator_resistance_ohm,
        "stator_leakage_h" => m.stator_leakage_h,
        "magnetising_d_h" => m.magnetising_d_h,
        "magnetising_q_h" => m.magnetising_q_h,
        "magnetising_h" => m.magnetising_h,
        "field_resistance_ohm" => m.field_resistance_ohm,
        "field_leakage_h" => m.field_leakage_h,
        "damper_d_resistance_ohm" => m.damper_d_resistance_ohm,
        "damper_d_leakage_h" => m.damper_d_leakage_h,
        "damper_q_resistance_ohm" => m.damper_q_resistance_ohm,
        "damper_q_leakage_h" => m.damper_q_leakage_h,
        "damper_q2_resistance_ohm" => m.damper_q2_resistance_ohm,
        "damper_q2_leakage_h" => m.damper_q2_leakage_h,
        "rotor_resistance_ohm" => m.rotor_resistance_ohm,
        "rotor_leakage_h" => m.rotor_leakage_h,
        "rotor2_resistance_ohm" => m.rotor2_resistance_ohm,
        "rotor2_leakage_h" => m.rotor2_leakage_h,
        "field_discharge_ratio" => m.field_discharge_ratio,
        "field_current_pu" => m.field_current_pu,
        "field_voltage_v" => m.field_voltage_v,
        "field_apply_speed_pu" => m.field_apply_speed_pu,
        _ => unreachable!("not a windings key: {k}"),
    }
}

fn key(k: &str) -> String {
    format!("motor.{k}")
}

/// Refuses the first given key of `keys`, which `model` does not read.
fn refuse(m: &MotorSpec, keys: &[&str], model: &str) -> Result<()> {
    if let Some(k) = keys.iter().find(|k| given(m, k)) {
        let shown = match (*k, &m.rotor) {
            ("rotor", Some(r)) => format!("\"{r}\""),
            _ => value(m, k).map_or_else(String::new, |v| v.to_string()),
        };
        return Err(invalid(
            &key(k),
            shown,
            &format!("not read by model = {model} (leave it out)"),
        ));
    }
    Ok(())
}

/// Required positive key `k` (`for_` says what needs it).
fn required(m: &MotorSpec, k: &str, for_: &str) -> Result<f64> {
    match value(m, k) {
        Some(v) => positive(&key(k), v),
        None => Err(invalid(
            &key(k),
            "missing",
            &format!("a finite number > 0 (needed by {for_})"),
        )),
    }
}

/// A winding given by its two keys (both or neither when `optional`).
fn winding(m: &MotorSpec, r: &str, l: &str, for_: &str, optional: bool) -> Result<Option<Winding>> {
    if optional && !given(m, r) && !given(m, l) {
        return Ok(None);
    }
    Ok(Some(Winding {
        resistance_ohm: required(m, r, for_)?,
        leakage_h: required(m, l, for_)?,
    }))
}

/// `[motor]`'s windings: `None` for the curves model (after refusing every windings key).
pub(super) fn windings(m: &MotorSpec, frequency_hz: f64, poles: u32) -> Result<Option<Windings>> {
    let model = m.model.as_deref().unwrap_or("curves");
    let all: Vec<&str> = RATING
        .iter()
        .chain(&STANDARD)
        .chain(&SALIENT_CIRCUIT)
        .chain(&CAGE)
        .chain(&FIELD)
        .copied()
        .collect();
    let kind = match model {
        "curves" => {
            refuse(m, &all, "\"curves\"")?;
            return Ok(None);
        }
        "synchronous" => Kind::Synchronous,
        "reluctance" => Kind::Reluctance,
        "induction" => Kind::Induction,
        other => {
            return Err(invalid(
                "motor.model",
                format!("\"{other}\""),
                "\"curves\", \"synchronous\", \"reluctance\" or \"induction\"",
            ))
        }
    };
    let shown = format!("model = \"{model}\"");
    let need = |k: &str| required(m, k, &shown);
    let bases = Bases {
        apparent_power_va: need("rated_apparent_power_va")?,
        voltage_v: need("rated_voltage_v")?,
        frequency_hz,
        pole_pairs: poles / 2,
    };
    if kind != Kind::Synchronous {
        refuse(m, &FIELD, &format!("\"{model}\""))?;
    }
    let (circuit, standard) = match kind {
        Kind::Induction => {
            refuse(m, &STANDARD, "\"induction\"")?;
            refuse(m, &SALIENT_CIRCUIT[2..], "\"induction\"")?;
            let double = match m.rotor.as_deref().unwrap_or("single_cage") {
                "single_cage" => false,
                "double_cage" => true,
                other => {
                    return Err(invalid(
                        "motor.rotor",
                        format!("\"{other}\""),
                        "\"single_cage\" or \"double_cage\"",
                    ))
                }
            };
            if !double {
                refuse(m, &CAGE[4..], "\"induction\" with rotor = \"single_cage\"")?;
            }
            let mut cages =
                vec![
                    winding(m, "rotor_resistance_ohm", "rotor_leakage_h", &shown, false)?
                        .expect("required"),
                ];
            if double {
                let w = "rotor = \"double_cage\"";
                cages.push(
                    winding(m, "rotor2_resistance_ohm", "rotor2_leakage_h", w, false)?
                        .expect("required"),
                );
            }
            let p = InductionParams {
                stator_resistance_ohm: need("stator_resistance_ohm")?,
                stator_leakage_h: need("stator_leakage_h")?,
                magnetising_h: need("magnetising_h")?,
                cages,
            };
            (p.to_circuit(bases)?, None)
        }
        Kind::Synchronous | Kind::Reluctance => {
            refuse(m, &CAGE, &format!("\"{model}\""))?;
            let field = kind == Kind::Synchronous;
            let by_standard = STANDARD.iter().any(|k| given(m, k));
            if by_standard {
                if let Some(k) = SALIENT_CIRCUIT.iter().find(|k| given(m, k)) {
                    return Err(invalid(
                        &key(k),
                        value(m, k).unwrap_or(f64::NAN),
                        "not with the standard parameters (x_d, ...): give one form",
                    ));
                }
                if !field {
                    refuse(
                        m,
                        &["x_d_t", "T_d0_t_s"],
                        "\"reluctance\" (no field winding)",
                    )?;
                }
                let x_d_st = need("x_d_st")?;
                let x_q_st = need("x_q_st")?;
                let r_s = match (m.r_s, m.t_a_s) {
                    (Some(_), Some(t)) => {
                        return Err(invalid(
                            "motor.T_a_s",
                            t,
                            "not with r_s: give one of the two",
                        ))
                    }
                    (Some(r), None) => positive("motor.r_s", r)?,
                    (None, Some(t)) => {
                        0.5 * (x_d_st + x_q_st)
                            / (2.0
                                * std::f64::consts::PI
                                * frequency_hz
                                * positive("motor.T_a_s", t)?)
                    }
                    (None, None) => {
                        return Err(invalid(
                            "motor.r_s",
                            "missing",
                            &format!("r_s > 0 or T_a_s > 0 (needed by {shown})"),
                        ))
                    }
                };
                let sp = StandardParams {
                    x_d: need("x_d")?,
                    x_q: need("x_q")?,
                    x_l: need("x_l")?,
                    x_d_t: if field { need("x_d_t")? } else { f64::NAN },
                    x_d_st,
                    x_q_st,
                    t_d0_t_s: if field { need("T_d0_t_s")? } else { f64::NAN },
                    t_d0_st_s: need("T_d0_st_s")?,
                    t_q0_st_s: need("T_q0_st_s")?,
                    r_s,
                };
                (sp.to_circuit(bases, field)?, Some(sp))
            } else {
                if !field {
                    refuse(
                        m,
                        &["field_resistance_ohm", "field_leakage_h"],
                        "\"reluctance\" (no field winding)",
                    )?;
                }
                let d_damper = winding(
                    m,
                    "damper_d_resistance_ohm",
                    "damper_d_leakage_h",
                    &shown,
                    false,
                )?;
                let q1 = winding(
                    m,
                    "damper_q_resistance_ohm",
                    "damper_q_leakage_h",
                    &shown,
                    false,
                )?;
                let q2 = winding(
                    m,
                    "damper_q2_resistance_ohm",
                    "damper_q2_leakage_h",
                    "a second q-axis damper",
                    true,
                )?;
                let c = Circuit {
                    kind,
                    bases,
                    stator_resistance_ohm: need("stator_resistance_ohm")?,
                    stator_leakage_h: need("stator_leakage_h")?,
                    d: Axis {
                        magnetising_h: need("magnetising_d_h")?,
                        field: if field {
                            winding(m, "field_resistance_ohm", "field_leakage_h", &shown, false)?
                        } else {
                            None
                        },
                        dampers: d_damper.into_iter().collect(),
                    },
                    q: Axis {
                        magnetising_h: need("magnetising_q_h")?,
                        field: None,
                        dampers: q1.into_iter().chain(q2).collect(),
                    },
                };
                (c, None)
            }
        }
    };
    let excitation = match (m.field_current_pu, m.field_voltage_v) {
        (Some(_), Some(v)) => {
            return Err(invalid(
                "motor.field_voltage_v",
                v,
                "not with field_current_pu: give one of the two",
            ))
        }
        (None, Some(v)) => FieldExcitation::Voltage(positive("motor.field_voltage_v", v)?),
        (c, None) => FieldExcitation::CurrentPu(within(
            "motor.field_current_pu",
            c.unwrap_or(1.0),
            0.0,
            10.0,
            true,
            false,
        )?),
    };
    Ok(Some(Windings {
        circuit,
        standard,
        field_discharge_ratio: non_negative(
            "motor.field_discharge_ratio",
            m.field_discharge_ratio.unwrap_or(5.0),
        )?,
        excitation,
        field_apply_speed_pu: within(
            "motor.field_apply_speed_pu",
            m.field_apply_speed_pu.unwrap_or(0.95),
            0.0,
            1.1,
            true,
            false,
        )?,
        supply: Supply::rated(&bases),
    }))
}

/// `[supply]` of a motor modelled by its windings (SPEC.md 9.2); `Err` naming the table for
/// the curves model, whose supply is its torque curves' scale.
///
/// Decisions where SPEC.md is silent: every key defaults to the machine's rating (its rated
/// voltage and frequency), a stiff source (no impedance) and `a_on = 0` (phase a's voltage
/// at its positive peak at switch-on). The impedance is given either as `resistance_ohm` and
/// `inductance_h` or as `short_circuit_mva` and `x_over_r` (`|Z| = V^2 / S_sc` at the source
/// voltage), never a mix.
pub(super) fn supply(s: Option<&SupplySpec>, w: Option<&Windings>) -> Result<Option<Supply>> {
    let Some(w) = w else {
        if s.is_some() {
            return Err(invalid(
                "supply",
                "a [supply] table",
                "only with a motor modelled by its windings (motor.model = \"synchronous\", \
                 \"reluctance\" or \"induction\"); the curves model's supply is its torque \
                 scales",
            ));
        }
        return Ok(None);
    };
    let d = SupplySpec::default();
    let s = s.unwrap_or(&d);
    let rated = Supply::rated(&w.circuit.bases);
    let voltage_v = within(
        "supply.voltage_v",
        s.voltage_v.unwrap_or(rated.voltage_v),
        0.0,
        1e7,
        true,
        false,
    )?;
    let frequency_hz = within(
        "supply.frequency_hz",
        s.frequency_hz.unwrap_or(rated.frequency_hz),
        1.0,
        1000.0,
        false,
        false,
    )?;
    let by_rl = s.resistance_ohm.is_some() || s.inductance_h.is_some();
    let (resistance_ohm, inductance_h) = match (s.short_circuit_mva, s.x_over_r) {
        (None, None) => (
            non_negative("supply.resistance_ohm", s.resistance_ohm.unwrap_or(0.0))?,
            non_negative("supply.inductance_h", s.inductance_h.unwrap_or(0.0))?,
        ),
        (Some(mva), Some(xr)) => {
            if by_rl {
                let (k, v) = match s.resistance_ohm {
                    Some(r) => ("supply.resistance_ohm", r),
                    None => ("supply.inductance_h", s.inductance_h.unwrap_or(f64::NAN)),
                };
                return Err(invalid(
                    k,
                    v,
                    "not with short_circuit_mva and x_over_r: give one form of the impedance",
                ));
            }
            let mva = within("supply.short_circuit_mva", mva, 0.0, 1e6, true, false)?;
            let xr = within("supply.x_over_r", xr, 0.0, 1000.0, false, false)?;
            let z = voltage_v * voltage_v / (mva * 1e6);
            let r = z / (1.0 + xr * xr).sqrt();
            (r, xr * r / (2.0 * std::f64::consts::PI * frequency_hz))
        }
        (Some(_), None) => {
            return Err(invalid(
                "supply.x_over_r",
                "missing",
                "X/R >= 0 (needed with short_circuit_mva)",
            ))
        }
        (None, Some(_)) => {
            return Err(invalid(
                "supply.short_circuit_mva",
                "missing",
                "S_sc > 0 MVA (needed with x_over_r)",
            ))
        }
    };
    let a_on = within(
        "supply.switch_on_angle_deg",
        s.switch_on_angle_deg.unwrap_or(0.0),
        -360.0,
        360.0,
        false,
        false,
    )?;
    Ok(Some(Supply {
        voltage_v,
        frequency_hz,
        resistance_ohm,
        inductance_h,
        switch_on_angle_rad: a_on.to_radians(),
    }))
}
