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
use super::schema::{EventSpec, MotorSpec, SupplySpec};
use crate::error::{invalid, Result};
use crate::model::machine::{
    Axis, Bases, Circuit, Event, EventKind, FieldExcitation, InductionParams, Kind, StandardParams,
    Supply, Winding, Windings,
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
        events: vec![],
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

/// `[[event]]` (SPEC.md 9.3) of a run of `t_end_s` driven by `w` (`None`: the curves model,
/// which has no events), in time order.
///
/// Every key is named `event.NAME.key` in errors (the form a study varies). Refused: an
/// event of the curves model, a name that is empty, repeated or not a plain identifier, an
/// unknown kind, a key the kind does not read, a start outside `(0, t_end_s)`, an end past
/// `t_end_s`, two supply events (a dip, a short circuit, an interruption) whose intervals
/// overlap, an event after a short circuit that leaves the motor disconnected, and an event
/// that does not fit the machine (`field_apply` without a field winding, `star_delta` on a
/// synchronous or reluctance machine).
///
/// Decisions where SPEC.md is silent:
/// - An event takes effect at the step end nearest its time (fixed steps: within `dt / 2`).
/// - A short circuit's clearing disconnects the motor for the rest of the run unless
///   `reconnect = true`, which supplies it again from the clearing instant (the fault cleared
///   by its own breaker, the motor staying on its bus).
/// - A voltage dip's phase jump holds during the dip; the voltage recovers in its old phase.
/// - `window_s` (default 1 s) extends an event's metrics window past its end.
/// - A `star_delta` event makes the motor start in star; its parameters are those of its
///   running connection, delta ([`crate::model::machine::STAR_STAGE`]). Events before it
///   act on the star stage (a dip, a fault reconnected in star).
/// - A `field_apply` event replaces the speed rule (`field_apply_speed_pu` is then unused).
pub(super) fn events(
    specs: &[EventSpec],
    w: Option<&Windings>,
    t_end_s: f64,
) -> Result<Vec<Event>> {
    let Some(w) = w else {
        return match specs.first() {
            Some(e) => Err(invalid(
                &format!("event.{}", e.name),
                format!("\"{}\"", e.kind),
                "events only with a motor modelled by its windings (motor.model = \
                 \"synchronous\", \"reluctance\" or \"induction\")",
            )),
            None => Ok(vec![]),
        };
    };
    let kind = w.circuit.kind;
    let mut out: Vec<Event> = vec![];
    for (i, e) in specs.iter().enumerate() {
        let plain = !e.name.is_empty()
            && e.name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !plain {
            return Err(invalid(
                &format!("event[{i}].name"),
                format!("\"{}\"", e.name),
                "a name of letters, digits and _ (it names the event's keys and columns)",
            ));
        }
        if out.iter().any(|o| o.name == e.name) {
            return Err(invalid(
                &format!("event[{i}].name"),
                format!("\"{}\"", e.name),
                "a name no other event has",
            ));
        }
        let k = |key: &str| format!("event.{}.{key}", e.name);
        // The keys each kind reads.
        let reads: &[&str] = match e.kind.as_str() {
            "voltage_dip" => &["duration_s", "retained", "phase_jump_deg", "window_s"],
            "short_circuit" => &[
                "duration_s",
                "phases",
                "fault_resistance_ohm",
                "reconnect",
                "window_s",
            ],
            "interruption" | "star_delta" => &["duration_s", "window_s"],
            "field_apply" => &["window_s"],
            other => {
                return Err(invalid(
                    &k("kind"),
                    format!("\"{other}\""),
                    "\"voltage_dip\", \"short_circuit\", \"interruption\", \"star_delta\" or \
                     \"field_apply\"",
                ))
            }
        };
        let given = [
            ("duration_s", e.duration_s.is_some()),
            ("retained", e.retained.is_some()),
            ("phase_jump_deg", e.phase_jump_deg.is_some()),
            ("phases", e.phases.is_some()),
            ("fault_resistance_ohm", e.fault_resistance_ohm.is_some()),
            ("reconnect", e.reconnect.is_some()),
            ("window_s", e.window_s.is_some()),
        ];
        if let Some((key, _)) = given.iter().find(|(key, g)| *g && !reads.contains(key)) {
            return Err(invalid(
                &k(key),
                "given",
                &format!("not read by kind = \"{}\"", e.kind),
            ));
        }
        let t_s = within(&k("t_s"), e.t_s, 0.0, t_end_s, true, true).map_err(|_| {
            invalid(
                &k("t_s"),
                e.t_s,
                &format!("(0, t_end_s = {t_end_s}) s: inside the run"),
            )
        })?;
        let duration_s = if reads.contains(&"duration_s") {
            let d = e
                .duration_s
                .ok_or_else(|| invalid(&k("duration_s"), "missing", "a duration > 0 s"))?;
            within(&k("duration_s"), d, 0.0, t_end_s - t_s, true, false).map_err(|_| {
                invalid(
                    &k("duration_s"),
                    d,
                    &format!(
                        "(0, t_end_s - t_s = {}] s: the event ends within the run",
                        t_end_s - t_s
                    ),
                )
            })?
        } else {
            0.0
        };
        let ek = match e.kind.as_str() {
            "voltage_dip" => {
                let r = e
                    .retained
                    .ok_or_else(|| invalid(&k("retained"), "missing", "[0, 1)"))?;
                EventKind::VoltageDip {
                    retained: within(&k("retained"), r, 0.0, 1.0, false, true)?,
                    phase_jump_rad: within(
                        &k("phase_jump_deg"),
                        e.phase_jump_deg.unwrap_or(0.0),
                        -180.0,
                        180.0,
                        false,
                        false,
                    )?
                    .to_radians(),
                }
            }
            "short_circuit" => {
                let line_to_line = match e.phases.as_deref().unwrap_or("abc") {
                    "abc" => false,
                    "bc" => true,
                    other => {
                        return Err(invalid(
                            &k("phases"),
                            format!("\"{other}\""),
                            "\"abc\" (three-phase) or \"bc\" (line to line)",
                        ))
                    }
                };
                let r_f = non_negative(
                    &k("fault_resistance_ohm"),
                    e.fault_resistance_ohm.unwrap_or(0.0),
                )?;
                EventKind::ShortCircuit {
                    reconnect: e.reconnect.unwrap_or(false),
                    line_to_line,
                    resistance_ohm: r_f,
                }
            }
            "interruption" => EventKind::Interruption,
            "star_delta" => {
                if kind != Kind::Induction {
                    return Err(invalid(
                        &k("kind"),
                        "\"star_delta\"",
                        "an induction motor's event: a synchronous or reluctance machine is not \
                         started star-delta",
                    ));
                }
                if out.iter().any(|o| o.kind == EventKind::StarDelta) {
                    return Err(invalid(
                        &k("kind"),
                        "\"star_delta\"",
                        "one star-delta change per run (the motor starts in star and runs in \
                         delta)",
                    ));
                }
                EventKind::StarDelta
            }
            _ => {
                if kind != Kind::Synchronous {
                    return Err(invalid(
                        &k("kind"),
                        "\"field_apply\"",
                        "an event of a synchronous machine (one with a field winding)",
                    ));
                }
                if out.iter().any(|o| o.kind == EventKind::FieldApply) {
                    return Err(invalid(
                        &k("kind"),
                        "\"field_apply\"",
                        "one field application per run",
                    ));
                }
                EventKind::FieldApply
            }
        };
        let window_s = non_negative(&k("window_s"), e.window_s.unwrap_or(1.0))?;
        out.push(Event {
            name: e.name.clone(),
            kind: ek,
            t_s,
            duration_s,
            window_s,
        });
    }
    out.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    // A star-delta starter's star stage takes the bolted three-phase fault only: the
    // line-to-line and the resistive faults are modelled in the running connection.
    if let Some(sd) = out.iter().find(|e| e.kind == EventKind::StarDelta) {
        for e in out.iter().filter(|e| e.t_s < sd.t_s) {
            if let EventKind::ShortCircuit {
                line_to_line,
                resistance_ohm,
                ..
            } = e.kind
            {
                if line_to_line || resistance_ohm > 0.0 {
                    return Err(invalid(
                        &format!("event.{}.t_s", e.name),
                        e.t_s,
                        &format!(
                            ">= the star-delta change at {} s for a line-to-line or resistive \
                             fault (in the star stage: phases = \"abc\", \
                             fault_resistance_ohm = 0)",
                            sd.t_s
                        ),
                    ));
                }
            }
        }
    }
    let supply: Vec<&Event> = out
        .iter()
        .filter(|e| e.kind != EventKind::FieldApply)
        .collect();
    for pair in supply.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        if b.t_s <= a.t_s + a.duration_s {
            return Err(invalid(
                &format!("event.{}.t_s", b.name),
                b.t_s,
                &format!(
                    "after event {}'s end at {} s: supply events do not overlap",
                    a.name,
                    a.t_s + a.duration_s
                ),
            ));
        }
        if matches!(
            a.kind,
            EventKind::ShortCircuit {
                reconnect: false,
                ..
            }
        ) {
            return Err(invalid(
                &format!("event.{}.t_s", b.name),
                b.t_s,
                &format!(
                    "before event {}: the short circuit leaves the motor disconnected from \
                     its clearing on (reconnect = true supplies it again)",
                    a.name
                ),
            ));
        }
    }
    Ok(out)
}

/// The largest fault resistance that a step of `dt_s` resolves on a machine with the
/// circuit `w` behind its source, per fault path (a line-to-line fault's resistance is twice
/// its path's): with a source inductance `L`, a fault through `r` closes a loop of the
/// source's and the machine's inductances whose rate is `r (1/L + 1/L'')` (`1/L''` the
/// stator's current per flux at fixed rotor fluxes, its larger axis). The trapezoidal rule
/// damps a mode of rate `a` by `|1 - h a|/(1 + h a)` a step (`h = dt/2`): unresolved (`h a`
/// far above 1) the loop rings at the step's frequency and keeps the start's inconsistency
/// (the fault path's current starts at zero) in the terminal voltage for the whole fault.
/// `h a <= 4` damps it to 0.6 a step (1e-3 within 14 steps). A fault through more
/// resistance barely loads the source (for the illustrative presets' machines the bound is
/// several times the base impedance); a smaller step models it. Without source inductance
/// the fault only divides the source's resistance and no bound applies (`None`).
pub fn max_fault_resistance_ohm(w: &Windings, dt_s: f64) -> Option<f64> {
    let l_src = w.supply.inductance_h;
    if l_src <= 0.0 {
        return None;
    }
    let l_inv = w.circuit.inductance_inverse().ok()?;
    let nd = w.circuit.d.size();
    let lam = l_inv[(0, 0)].max(l_inv[(nd, nd)]);
    Some(4.0 / (0.5 * dt_s * (1.0 / l_src + lam)))
}

/// Every fault's resistance within [`max_fault_resistance_ohm`] at the step `dt_s`.
pub(super) fn check_fault_resistances(w: &Windings, dt_s: f64) -> Result<()> {
    let Some(per_path) = max_fault_resistance_ohm(w, dt_s) else {
        return Ok(());
    };
    for e in &w.events {
        if let EventKind::ShortCircuit {
            line_to_line,
            resistance_ohm,
            ..
        } = e.kind
        {
            let max = if line_to_line {
                2.0 * per_path
            } else {
                per_path
            };
            if resistance_ohm > max {
                return Err(invalid(
                    &format!("event.{}.fault_resistance_ohm", e.name),
                    resistance_ohm,
                    &format!(
                        "[0, {max:.4}] ohm at simulation.dt_s = {dt_s}: above it the fault \
                         loop through the source's and the machine's inductances is faster than \
                         the step resolves (a smaller dt_s models it)"
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The optional numeric keys of a motor modelled by its windings filled with their defaults
/// in `s` (`Scenario::normalise`: every key a study may vary then has a nominal value): the
/// supply's voltage, frequency and switch-on angle (the machine's rating, 0), the field's
/// discharge ratio, excitation and apply speed (a synchronous machine), each event's window
/// and a dip's phase jump. The curves model's scenario is left as it is.
pub(super) fn fill_defaults(s: &mut super::Scenario) {
    let m = &mut s.motor;
    let model = m.model.as_deref().unwrap_or("curves");
    if model == "curves" {
        return;
    }
    let sup = s.supply.get_or_insert_with(SupplySpec::default);
    if let Some(v) = m.rated_voltage_v {
        sup.voltage_v.get_or_insert(v);
    }
    sup.frequency_hz.get_or_insert(m.line_frequency_hz);
    sup.switch_on_angle_deg.get_or_insert(0.0);
    if model == "synchronous" {
        m.field_discharge_ratio.get_or_insert(5.0);
        m.field_apply_speed_pu.get_or_insert(0.95);
        if m.field_voltage_v.is_none() {
            m.field_current_pu.get_or_insert(1.0);
        }
    }
    for e in &mut s.events {
        e.window_s.get_or_insert(1.0);
        if e.kind == "voltage_dip" {
            e.phase_jump_deg.get_or_insert(0.0);
        }
        if e.kind == "short_circuit" {
            e.fault_resistance_ohm.get_or_insert(0.0);
        }
    }
}
