//! Steady-state frequency response to a unit per-unit motor torque (paper Fig. 16, SPEC.md
//! section 3).
//!
//! ```text
//! (K - w^2 J + i w C(w)) X = F,   F = [T_r, 0, ...]                 [rad]
//! element twist = n_e |X_from - X_to|,  ring = n_h |X_host - X_ring|  [deg per p.u. torque]
//! dof_i = n_i |X_i| (absolute; grows without bound as w -> 0 on the free-free train)
//! ```
//!
//! Referred to motor speed (SPEC.md section 8.2); amplitudes are reported physical. `C(w)`
//! takes every frequency-dependent damping at the excitation frequency `w`
//! (`C_R = K_R/(M max(w, w_floor))`, the magnifier law likewise).

use super::modes::LinearModel;
use crate::error::{Error, Result};
use crate::model::{Train, DEG_PER_RAD};
use nalgebra::{Complex, DVector};
use serde::Serialize;

/// One frequency of the response.
#[derive(Clone, Debug, Serialize)]
pub struct FrfPoint {
    /// Excitation frequency [Hz].
    pub frequency_hz: f64,
    /// Physical absolute amplitude of each DOF (order of [`LinearModel::labels`])
    /// [deg per p.u. torque].
    pub dof_deg_per_pu: Vec<f64>,
    /// Physical twist amplitude of each train element (element order) [deg per p.u. torque].
    pub element_twist_deg_per_pu: Vec<f64>,
    /// Physical deflection amplitude of each ring (ring order) [deg per p.u. torque].
    pub ring_deg_per_pu: Vec<f64>,
    /// Main coupling twist amplitude [deg per p.u. torque].
    pub coupling_twist_deg_per_pu: f64,
    /// Largest ring deflection amplitude on the motor side of the main coupling
    /// [deg per p.u. torque] (null without such a ring).
    pub motor_ring_deg_per_pu: Option<f64>,
    /// Largest ring deflection amplitude on the far side of the main coupling
    /// [deg per p.u. torque] (null without such a ring).
    pub compressor_ring_deg_per_pu: Option<f64>,
}

/// The response at each frequency of `freqs_hz` (all > 0).
pub fn frf(t: &Train, freqs_hz: &[f64]) -> Result<Vec<FrfPoint>> {
    let m = LinearModel::from_train(t);
    let n = m.labels.len();
    let mut f = DVector::<Complex<f64>>::zeros(n);
    f[0] = Complex::new(t.motor.rated_torque_nm(), 0.0);
    freqs_hz
        .iter()
        .map(|&fh| {
            let w = 2.0 * std::f64::consts::PI * fh;
            let x = m
                .response(&m.stiffness, &m.damping(t, w), w, &f)
                .ok_or_else(|| Error::Numerical(format!("singular FRF matrix at {fh} Hz")))?;
            let dof: Vec<f64> = (0..n)
                .map(|i| x[i].norm() * m.speed_ratio[i] * DEG_PER_RAD)
                .collect();
            let element_twist: Vec<f64> = m
                .element_dofs
                .iter()
                .enumerate()
                .map(|(e, &(a, b))| (x[a] - x[b]).norm() * t.element_ratio(e) * DEG_PER_RAD)
                .collect();
            let rings: Vec<f64> = m
                .ring_dofs
                .iter()
                .map(|&(d, h)| (x[h] - x[d]).norm() * m.speed_ratio[d] * DEG_PER_RAD)
                .collect();
            let side = |motor_side: bool| {
                t.rings
                    .iter()
                    .zip(&rings)
                    .filter(|(r, _)| t.ring_on_motor_side(r) == motor_side)
                    .map(|(_, &a)| a)
                    .reduce(f64::max)
            };
            Ok(FrfPoint {
                frequency_hz: fh,
                coupling_twist_deg_per_pu: element_twist[t.main_coupling],
                motor_ring_deg_per_pu: side(true),
                compressor_ring_deg_per_pu: side(false),
                dof_deg_per_pu: dof,
                element_twist_deg_per_pu: element_twist,
                ring_deg_per_pu: rings,
            })
        })
        .collect()
}

/// The largest value of one response quantity over the frequencies, and where.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FrfPeak {
    /// Excitation frequency of the peak [Hz].
    pub frequency_hz: f64,
    /// Amplitude there [deg per p.u. motor torque].
    pub deg_per_pu: f64,
}

/// The peaks of a response: the main coupling's twist and the rings on either side of it
/// (null where the train has no such ring).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FrfPeaks {
    /// Main coupling twist.
    pub coupling_twist: Option<FrfPeak>,
    /// The largest ring deflection on the motor side.
    pub motor_ring: Option<FrfPeak>,
    /// The largest ring deflection on the far side.
    pub compressor_ring: Option<FrfPeak>,
}

/// A frequency response on an even grid, with its peaks: what `torsim frf --json` prints and
/// the Python package's `frf` returns.
#[derive(Clone, Debug, Serialize)]
pub struct FrfReport {
    /// Scenario name.
    pub scenario: String,
    /// Unit of every amplitude.
    pub unit: &'static str,
    /// First frequency of the grid [Hz].
    pub f_min_hz: f64,
    /// Upper end of the grid (the last point is the last `f_min_hz + k df_hz` at or below
    /// it) [Hz].
    pub f_max_hz: f64,
    /// Spacing [Hz].
    pub df_hz: f64,
    /// The peaks over the grid.
    pub peaks: FrfPeaks,
    /// Every frequency.
    pub points: Vec<FrfPoint>,
}

/// The response of `t` from `f_min_hz` to `f_max_hz` (default: twice the line frequency, the
/// start-up's excitation at standstill) every `df_hz`, and its peaks. Each bound is checked
/// (finite, positive, ordered, at most 1e6 points) with an error naming it.
pub fn report(t: &Train, f_min_hz: f64, f_max_hz: Option<f64>, df_hz: f64) -> Result<FrfReport> {
    use crate::error::invalid;
    let f_max = f_max_hz.unwrap_or(2.0 * t.motor.line_frequency_hz);
    if !(f_min_hz.is_finite() && f_min_hz > 0.0) {
        return Err(invalid("f_min_hz", f_min_hz, "a finite number > 0"));
    }
    if !(f_max.is_finite() && f_max > f_min_hz) {
        return Err(invalid(
            "f_max_hz",
            f_max,
            &format!("a finite number > f_min_hz ({f_min_hz})"),
        ));
    }
    if !(df_hz.is_finite() && df_hz > 0.0 && (f_max - f_min_hz) / df_hz <= 1e6) {
        return Err(invalid(
            "df_hz",
            df_hz,
            "a finite number > 0 giving at most 1e6 points",
        ));
    }
    let n = ((f_max - f_min_hz) / df_hz).floor() as usize;
    let freqs: Vec<f64> = (0..=n).map(|i| f_min_hz + df_hz * i as f64).collect();
    let points = frf(t, &freqs)?;
    let peak = |g: &dyn Fn(&FrfPoint) -> Option<f64>| {
        points
            .iter()
            .filter_map(|p| g(p).map(|v| (p.frequency_hz, v)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(frequency_hz, deg_per_pu)| FrfPeak {
                frequency_hz,
                deg_per_pu,
            })
    };
    let peaks = FrfPeaks {
        coupling_twist: peak(&|p| Some(p.coupling_twist_deg_per_pu)),
        motor_ring: peak(&|p| p.motor_ring_deg_per_pu),
        compressor_ring: peak(&|p| p.compressor_ring_deg_per_pu),
    };
    Ok(FrfReport {
        scenario: t.name.clone(),
        unit: "deg per p.u. motor torque",
        f_min_hz,
        f_max_hz: f_max,
        df_hz,
        peaks,
        points,
    })
}
