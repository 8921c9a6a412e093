//! The Campbell diagram of a drive-fed train (`torsim campbell`, issue 23): every torsional
//! mode below the cut-off against motor speed, every drive component's line
//! (`model::drive`), each crossing, and each mode's separation from each component over the
//! operating range against the required margin.
//!
//! Decisions (the issue and SPEC.md are silent):
//! - The modes are those of `torsim modes`: the undamped train with its rings, a non-linear
//!   rubber at its linearised stiffness ([`LinearModel::from_train`]), the same at every speed
//!   (a torsional train has no gyroscopic stiffening).
//! - Crossings are reported from standstill (where a drive's ramp starts) to the top of the
//!   range plus the required margin; each says whether it lies in the operating range.
//! - The separation of mode `f_n` from component `c` is API 617's frequency margin, taken at
//!   the speed of the range where it is smallest: `min |f_n - f_c(n)| / f_c(n)` over
//!   `[speed_min, speed_max]`, 0 when the line crosses the mode inside the range. `f_c` is
//!   piecewise linear in speed and `|f_n / f - 1|` falls monotonically towards `f = f_n`, so
//!   the minimum is at the end of the line's frequency range nearer `f_n`.
//! - The verdict passes when every separation meets the margin. A crossing inside the range
//!   fails it: such a train needs the steady vibratory torque at the crossing against `T_KW`
//!   (the item 3) to be accepted.

use crate::error::Result;
use crate::model::drive::Drive;
use crate::model::{LinearModel, Train};
use serde::Serialize;

/// A mode crossed by a component's line.
#[derive(Clone, Debug, Serialize)]
pub struct Crossing {
    /// Mode index (1 = the first flexible mode).
    pub mode: usize,
    /// Its natural frequency [Hz].
    pub natural_frequency_hz: f64,
    /// The component.
    pub component: String,
    /// Motor speed at the crossing [rpm].
    pub speed_rpm: f64,
    /// Motor frequency there [Hz].
    pub motor_frequency_hz: f64,
    /// Inside `[speed_min_rpm, speed_max_rpm]`.
    pub in_operating_range: bool,
}

/// One mode's separation from one component over the operating range.
#[derive(Clone, Debug, Serialize)]
pub struct Separation {
    /// Mode index.
    pub mode: usize,
    /// Natural frequency [Hz].
    pub natural_frequency_hz: f64,
    /// The component.
    pub component: String,
    /// The component's frequency nearest the mode over the range [Hz].
    pub nearest_frequency_hz: f64,
    /// Where in the range it is reached [rpm].
    pub nearest_speed_rpm: f64,
    /// `|f_n - f_c| / f_c` there [%] (0: a crossing in the range).
    pub margin_pct: f64,
    /// `margin_pct >= required_margin_pct`.
    pub ok: bool,
}

/// A component's line on the diagram.
#[derive(Clone, Debug, Serialize)]
pub struct Line {
    /// Name.
    pub name: String,
    /// The rule with the drive's numbers, e.g. `|600 - 6 f_m|`.
    pub formula: String,
    /// `(speed [rpm], frequency [Hz])` from standstill to the axis' top: the ends and the fold.
    pub points: Vec<(f64, f64)>,
    /// Frequency at the range's ends [Hz].
    pub frequency_at_min_hz: f64,
    /// Frequency at the range's top [Hz].
    pub frequency_at_max_hz: f64,
}

/// The Campbell diagram and its check.
#[derive(Clone, Debug, Serialize)]
pub struct Campbell {
    /// `[speed_min_rpm, speed_max_rpm]`.
    pub speed_range_rpm: [f64; 2],
    /// The speed axis, `[0, top]` [rpm].
    pub axis_rpm: [f64; 2],
    /// Required margin [%].
    pub required_margin_pct: f64,
    /// Mode cut-off [Hz].
    pub max_frequency_hz: f64,
    /// `(mode index, natural frequency [Hz])` of every flexible mode below the cut-off.
    pub modes: Vec<(usize, f64)>,
    /// Every component's line.
    pub lines: Vec<Line>,
    /// Every crossing on the axis, by speed.
    pub crossings: Vec<Crossing>,
    /// Every (mode, component) pair, smallest margin first.
    pub separations: Vec<Separation>,
    /// Every separation meets the margin.
    pub pass: bool,
}

/// The Campbell diagram of train `t` under drive `d`.
pub fn campbell(t: &Train, d: &Drive) -> Result<Campbell> {
    let eig = LinearModel::from_train(t).eigen()?;
    let cutoff = d.max_frequency_hz.unwrap_or_else(|| d.reach_hz());
    let top = d.plot_top_rpm();
    let (lo, hi) = (d.speed_min_rpm, d.speed_max_rpm);
    let modes: Vec<(usize, f64)> = eig
        .frequencies_hz
        .iter()
        .enumerate()
        .skip(1)
        .filter(|(_, f)| **f <= cutoff)
        .map(|(i, f)| (i, *f))
        .collect();
    let mut lines = vec![];
    let mut crossings = vec![];
    let mut separations = vec![];
    for c in &d.components {
        let mut speeds = vec![0.0, top];
        if let Some(n) = d.fold_rpm(c).filter(|n| *n > 0.0 && *n < top) {
            speeds.insert(1, n);
        }
        lines.push(Line {
            name: c.name.clone(),
            formula: d.formula(c),
            points: speeds.iter().map(|&n| (n, d.frequency_hz(c, n))).collect(),
            frequency_at_min_hz: d.frequency_hz(c, lo),
            frequency_at_max_hz: d.frequency_hz(c, hi),
        });
        let (f_min, f_max) = d.frequency_range_hz(c, lo, hi);
        for &(mode, f_n) in &modes {
            for n in d.crossings_rpm(c, f_n, 0.0, top) {
                crossings.push(Crossing {
                    mode,
                    natural_frequency_hz: f_n,
                    component: c.name.clone(),
                    speed_rpm: n,
                    motor_frequency_hz: d.motor_frequency_hz(n),
                    in_operating_range: n >= lo && n <= hi,
                });
            }
            let (f_near, n_near) = if f_n >= f_min && f_n <= f_max {
                let n = d
                    .crossings_rpm(c, f_n, lo, hi)
                    .first()
                    .copied()
                    .unwrap_or(lo);
                (f_n, n)
            } else {
                // The end of the range whose frequency is nearer the mode's.
                let target = if f_n < f_min { f_min } else { f_max };
                let at_lo = d.frequency_hz(c, lo);
                let n = if (at_lo - target).abs() <= (d.frequency_hz(c, hi) - target).abs() {
                    lo
                } else {
                    hi
                };
                (target, n)
            };
            let margin = if f_near > 0.0 {
                (f_n - f_near).abs() / f_near * 100.0
            } else {
                f64::INFINITY
            };
            separations.push(Separation {
                mode,
                natural_frequency_hz: f_n,
                component: c.name.clone(),
                nearest_frequency_hz: f_near,
                nearest_speed_rpm: n_near,
                margin_pct: margin,
                ok: margin >= d.required_margin_pct,
            });
        }
    }
    crossings.sort_by(|a, b| a.speed_rpm.total_cmp(&b.speed_rpm));
    separations.sort_by(|a, b| a.margin_pct.total_cmp(&b.margin_pct));
    let pass = separations.iter().all(|s| s.ok);
    Ok(Campbell {
        speed_range_rpm: [lo, hi],
        axis_rpm: [0.0, top],
        required_margin_pct: d.required_margin_pct,
        max_frequency_hz: cutoff,
        modes,
        lines,
        crossings,
        separations,
        pass,
    })
}
