//! `[drive]` and its `[[drive.component]]`s (issue 23): the keys, their checks and the resolved
//! [`Drive`]. Every error names the key (`drive.component[2].k`), the value and the allowed
//! range; a key the rule does not read is refused by name.

use super::check::{positive, within};
use crate::error::{invalid, Result};
use crate::model::drive::{
    Amplitude, Component, Drive, DriveKind, Ramp, Rule, MAX_RAMP_COMPONENTS, MAX_RAMP_POINTS,
};
use serde::{Deserialize, Serialize};

/// `[drive]`: a variable-frequency drive feeding the motor (issue 23).
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DriveSpec {
    /// `"lci"` or `"pwm"`.
    pub kind: String,
    /// Rectifier pulse number `p1` (LCI): 6, 12, 18 or 24.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pulses_rectifier: Option<u32>,
    /// Inverter pulse number `p2` (LCI): 6, 12, 18 or 24.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pulses_inverter: Option<u32>,
    /// Switching frequency `f_sw` [Hz] (PWM): above the motor frequency at the top speed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub switching_frequency_hz: Option<f64>,
    /// Supply frequency `f_s` [Hz] (default: `[motor] line_frequency_hz`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub supply_frequency_hz: Option<f64>,
    /// Lowest continuous operating speed of the motor [rpm].
    pub speed_min_rpm: f64,
    /// Highest continuous operating speed of the motor [rpm].
    pub speed_max_rpm: f64,
    /// Required separation margin [%] (default 10, API 617's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub required_margin_pct: Option<f64>,
    /// The Campbell diagram's mode cut-off [Hz] (default: the highest frequency a component
    /// reaches, plus the margin).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_frequency_hz: Option<f64>,
    /// `[[drive.component]]`.
    #[serde(default, rename = "component")]
    pub components: Vec<ComponentSpec>,
    /// `[drive.ramp]`: the speed-controlled ramp the start-up commands simulate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ramp: Option<RampSpec>,
}

/// `[drive.ramp]`: the drive's speed loop ramping the motor through a range (issue 23 item 4,
/// [`crate::model::drive::Ramp`]).
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RampSpec {
    /// Reference speed at the start [rpm] (default `drive.speed_min_rpm`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from_rpm: Option<f64>,
    /// Reference speed at the ramp's end [rpm] (default `drive.speed_max_rpm`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to_rpm: Option<f64>,
    /// The ramp's rate [rpm/s], > 0.
    pub rate_rpm_per_s: f64,
    /// Time at `to_rpm` after the ramp [s] (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hold_s: Option<f64>,
    /// The speed loop's bandwidth [Hz]: above 0, below the train's first torsional mode.
    pub bandwidth_hz: f64,
    /// The loop's damping ratio on the rigid train (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping_ratio: Option<f64>,
}

/// `[[drive.component]]`: one pulsating torque, as a drive vendor gives it.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ComponentSpec {
    /// Its name (letters, digits, `_` and `-`), unique in the drive.
    pub name: String,
    /// `"lci"` (`|k p1 f_s + sign m p2 f_m|`), `"pwm"` (`|m f_sw + sign n f_m|`) or `"fixed"`.
    pub rule: String,
    /// Supply-side order (rule `lci`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k: Option<u32>,
    /// Motor-side order (rule `lci`), switching-frequency order (rule `pwm`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub m: Option<u32>,
    /// Motor-frequency order (rule `pwm`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n: Option<u32>,
    /// +1 or -1 (rules `lci` and `pwm`; default +1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sign: Option<i32>,
    /// The frequency (rule `fixed`) [Hz].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frequency_hz: Option<f64>,
    /// Amplitude at every speed [% rated torque].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude_pct: Option<f64>,
    /// Amplitude against motor speed, `[[speed_rpm, pct], ...]`, speeds ascending (instead of
    /// `amplitude_pct`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude_table: Option<Vec<[f64; 2]>>,
}

/// Pulse numbers a converter bridge arrangement gives.
const PULSES: [u32; 4] = [6, 12, 18, 24];
/// Harmonic orders are bounded so that a typo does not make a line at a megahertz.
const MAX_ORDER: u32 = 100;

/// The resolved drive of `spec` on a motor of `poles` poles and line frequency `line_hz`.
pub fn resolve(spec: &DriveSpec, poles: u32, line_hz: f64) -> Result<Drive> {
    let kind = match spec.kind.as_str() {
        "lci" => DriveKind::Lci,
        "pwm" => DriveKind::Pwm,
        other => {
            return Err(invalid(
                "drive.kind",
                format!("{other:?}"),
                "\"lci\" or \"pwm\"",
            ))
        }
    };
    let min = within(
        "drive.speed_min_rpm",
        spec.speed_min_rpm,
        0.0,
        1e5,
        true,
        false,
    )?;
    let max = within(
        "drive.speed_max_rpm",
        spec.speed_max_rpm,
        0.0,
        1e5,
        true,
        false,
    )?;
    if max <= min {
        return Err(invalid(
            "drive.speed_max_rpm",
            max,
            &format!("above drive.speed_min_rpm ({min}): a non-empty operating range"),
        ));
    }
    let pole_pairs = poles / 2;
    let f_m_max = pole_pairs as f64 * max / 60.0;
    let pulses = |key: &str, v: Option<u32>| -> Result<u32> {
        match (kind, v) {
            (DriveKind::Lci, Some(p)) if PULSES.contains(&p) => Ok(p),
            (DriveKind::Lci, Some(p)) => Err(invalid(key, p, "6, 12, 18 or 24")),
            (DriveKind::Lci, None) => Err(invalid(key, "missing", "6, 12, 18 or 24 (an LCI)")),
            (DriveKind::Pwm, Some(p)) => Err(invalid(key, p, "absent for a PWM drive")),
            (DriveKind::Pwm, None) => Ok(0),
        }
    };
    let p1 = pulses("drive.pulses_rectifier", spec.pulses_rectifier)?;
    let p2 = pulses("drive.pulses_inverter", spec.pulses_inverter)?;
    let key = "drive.switching_frequency_hz";
    let f_sw = match (kind, spec.switching_frequency_hz) {
        (DriveKind::Pwm, Some(f)) => within(key, f, f_m_max, 1e6, true, false).map_err(|_| {
            invalid(
                key,
                f,
                &format!(
                    "above the motor frequency at drive.speed_max_rpm ({f_m_max} Hz), at most 1e6"
                ),
            )
        })?,
        (DriveKind::Pwm, None) => {
            return Err(invalid(key, "missing", "a frequency [Hz] (a PWM drive)"))
        }
        (DriveKind::Lci, Some(f)) => return Err(invalid(key, f, "absent for an LCI")),
        (DriveKind::Lci, None) => 0.0,
    };
    let f_s = match spec.supply_frequency_hz {
        Some(f) => within("drive.supply_frequency_hz", f, 0.0, 1000.0, true, false)?,
        None => line_hz,
    };
    let margin = match spec.required_margin_pct {
        Some(m) => within("drive.required_margin_pct", m, 0.0, 100.0, false, true)?,
        None => 10.0,
    };
    let max_f = spec
        .max_frequency_hz
        .map(|f| positive("drive.max_frequency_hz", f))
        .transpose()?;
    if spec.components.is_empty() {
        return Err(invalid(
            "drive.component",
            "none",
            "at least one [[drive.component]]",
        ));
    }
    let mut components = vec![];
    for (i, c) in spec.components.iter().enumerate() {
        let at = |k: &str| format!("drive.component[{i}].{k}");
        let name_ok = !c.name.is_empty()
            && c.name
                .chars()
                .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-');
        if !name_ok {
            return Err(invalid(
                &at("name"),
                format!("{:?}", c.name),
                "letters, digits, '_' and '-', not empty",
            ));
        }
        if spec.components[..i].iter().any(|o| o.name == c.name) {
            return Err(invalid(
                &at("name"),
                &c.name,
                "a name no other component has",
            ));
        }
        let refuse = |k: &str, present: bool, rule: &str| -> Result<()> {
            if present {
                Err(invalid(
                    &at(k),
                    "given",
                    &format!("absent for rule {rule:?}"),
                ))
            } else {
                Ok(())
            }
        };
        let order = |k: &str, v: Option<u32>| -> Result<u32> {
            match v {
                Some(o) if o <= MAX_ORDER => Ok(o),
                Some(o) => Err(invalid(
                    &at(k),
                    o,
                    &format!("an integer in [0, {MAX_ORDER}]"),
                )),
                None => Err(invalid(
                    &at(k),
                    "missing",
                    &format!("an integer in [0, {MAX_ORDER}]"),
                )),
            }
        };
        let sign = match c.sign {
            None | Some(1) => 1,
            Some(-1) => -1,
            Some(s) => return Err(invalid(&at("sign"), s, "1 or -1")),
        };
        let rule = match c.rule.as_str() {
            "lci" => {
                if kind != DriveKind::Lci {
                    return Err(invalid(
                        &at("rule"),
                        "\"lci\"",
                        "\"pwm\" or \"fixed\" on a PWM drive",
                    ));
                }
                refuse("n", c.n.is_some(), "lci")?;
                refuse("frequency_hz", c.frequency_hz.is_some(), "lci")?;
                let (k, m) = (order("k", c.k)?, order("m", c.m)?);
                if k == 0 && m == 0 {
                    return Err(invalid(
                        &at("m"),
                        0,
                        "k or m above 0 (k = m = 0 is no pulsation)",
                    ));
                }
                Rule::Lci { k, m, sign }
            }
            "pwm" => {
                if kind != DriveKind::Pwm {
                    return Err(invalid(
                        &at("rule"),
                        "\"pwm\"",
                        "\"lci\" or \"fixed\" on an LCI",
                    ));
                }
                refuse("k", c.k.is_some(), "pwm")?;
                refuse("frequency_hz", c.frequency_hz.is_some(), "pwm")?;
                let (m, n) = (order("m", c.m)?, order("n", c.n)?);
                if m == 0 && n == 0 {
                    return Err(invalid(
                        &at("n"),
                        0,
                        "m or n above 0 (m = n = 0 is no pulsation)",
                    ));
                }
                Rule::Pwm { m, n, sign }
            }
            "fixed" => {
                for (k, present) in [
                    ("k", c.k.is_some()),
                    ("m", c.m.is_some()),
                    ("n", c.n.is_some()),
                    ("sign", c.sign.is_some()),
                ] {
                    refuse(k, present, "fixed")?;
                }
                let f = c.frequency_hz.ok_or_else(|| {
                    invalid(
                        &at("frequency_hz"),
                        "missing",
                        "a frequency > 0 [Hz] (rule \"fixed\")",
                    )
                })?;
                Rule::Fixed {
                    frequency_hz: positive(&at("frequency_hz"), f)?,
                }
            }
            other => {
                return Err(invalid(
                    &at("rule"),
                    format!("{other:?}"),
                    "\"lci\", \"pwm\" or \"fixed\"",
                ))
            }
        };
        let amp_range = "a finite number in [0, 1000] (% rated torque)";
        let amp = |k: &str, v: f64| -> Result<f64> {
            if v.is_finite() && (0.0..=1000.0).contains(&v) {
                Ok(v)
            } else {
                Err(invalid(&at(k), v, amp_range))
            }
        };
        let amplitude_pct = match (c.amplitude_pct, &c.amplitude_table) {
            (Some(a), None) => Amplitude::Constant(amp("amplitude_pct", a)?),
            (None, Some(t)) => {
                if t.is_empty() {
                    return Err(invalid(
                        &at("amplitude_table"),
                        "[]",
                        "at least one [speed_rpm, pct] point",
                    ));
                }
                let mut pts = vec![];
                for (j, &[n, a]) in t.iter().enumerate() {
                    let key = format!("amplitude_table[{j}]");
                    let n = within(&at(&key), n, 0.0, 1e5, false, false)?;
                    if pts.last().is_some_and(|&(prev, _): &(f64, f64)| n <= prev) {
                        return Err(invalid(&at(&key), n, "a speed above the previous point's"));
                    }
                    pts.push((n, amp(&key, a)?));
                }
                Amplitude::Table(pts)
            }
            (Some(_), Some(_)) => {
                return Err(invalid(
                    &at("amplitude_table"),
                    "given",
                    "absent with amplitude_pct (one of the two)",
                ))
            }
            (None, None) => {
                return Err(invalid(&at("amplitude_pct"), "missing", amp_range));
            }
        };
        components.push(Component {
            name: c.name.clone(),
            rule,
            amplitude_pct,
        });
    }
    let ramp = spec
        .ramp
        .as_ref()
        .map(|r| ramp(r, min, max, components.len(), &components))
        .transpose()?;
    Ok(Drive {
        kind,
        pulses_rectifier: p1,
        pulses_inverter: p2,
        switching_frequency_hz: f_sw,
        supply_frequency_hz: f_s,
        pole_pairs,
        speed_min_rpm: min,
        speed_max_rpm: max,
        required_margin_pct: margin,
        max_frequency_hz: max_f,
        components,
        ramp,
    })
}

/// `[drive.ramp]` checked (the checks that need the train, the step and the motor model are
/// in `scenario::resolve::drive_ramp`).
fn ramp(r: &RampSpec, min: f64, max: f64, n: usize, components: &[Component]) -> Result<Ramp> {
    let from = match r.from_rpm {
        Some(v) => within("drive.ramp.from_rpm", v, 0.0, 1e5, false, false)?,
        None => min,
    };
    let to = match r.to_rpm {
        Some(v) => within("drive.ramp.to_rpm", v, 0.0, 1e5, false, false)?,
        None => max,
    };
    if to == from {
        return Err(invalid(
            "drive.ramp.to_rpm",
            to,
            &format!("a speed other than drive.ramp.from_rpm ({from}): a ramp"),
        ));
    }
    let rate = within(
        "drive.ramp.rate_rpm_per_s",
        r.rate_rpm_per_s,
        0.0,
        1e5,
        true,
        false,
    )?;
    let hold = match r.hold_s {
        Some(v) => within("drive.ramp.hold_s", v, 0.0, 1e4, false, false)?,
        None => 0.0,
    };
    let bandwidth = within(
        "drive.ramp.bandwidth_hz",
        r.bandwidth_hz,
        0.0,
        1e3,
        true,
        false,
    )?;
    let zeta = match r.damping_ratio {
        Some(v) => within("drive.ramp.damping_ratio", v, 0.0, 10.0, true, false)?,
        None => 1.0,
    };
    if n > MAX_RAMP_COMPONENTS {
        return Err(invalid(
            "drive.component",
            format!("{n} components"),
            &format!("at most {MAX_RAMP_COMPONENTS} with [drive.ramp]"),
        ));
    }
    for (i, c) in components.iter().enumerate() {
        if let Amplitude::Table(t) = &c.amplitude_pct {
            if t.len() > MAX_RAMP_POINTS {
                return Err(invalid(
                    &format!("drive.component[{i}].amplitude_table"),
                    format!("{} points", t.len()),
                    &format!("at most {MAX_RAMP_POINTS} points with [drive.ramp]"),
                ));
            }
        }
    }
    let ramp = Ramp {
        from_rpm: from,
        to_rpm: to,
        rate_rpm_per_s: rate,
        hold_s: hold,
        bandwidth_hz: bandwidth,
        damping_ratio: zeta,
    };
    if ramp.duration_s() > 1e4 {
        return Err(invalid(
            "drive.ramp.rate_rpm_per_s",
            rate,
            "a rate that ends the ramp and its hold within 1e4 s",
        ));
    }
    Ok(ramp)
}
