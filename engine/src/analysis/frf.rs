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
use nalgebra::{Complex, DMatrix, DVector};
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
            let c = m.damping(t, w);
            let a = DMatrix::from_fn(n, n, |i, j| {
                let jw2 = if i == j { m.inertia[i] * w * w } else { 0.0 };
                Complex::new(m.stiffness[(i, j)] - jw2, w * c[(i, j)])
            });
            let x = a
                .lu()
                .solve(&f)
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
