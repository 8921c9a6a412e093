//! Steady-state frequency response to a unit per-unit motor torque (paper Fig. 16, SPEC.md
//! section 3).
//!
//! ```text
//! (K - w^2 J + i w C(w)) X = F,   F = [T_r, 0, ...]                 [rad]
//! twist = |X_motor - X_compressor|,  ring = |X_host - X_ring|     [deg per p.u. torque]
//! dof_i = |X_i| (absolute; grows without bound as w -> 0 on the free-free train)
//! ```
//!
//! `C(w)` takes the rubber damping at the excitation frequency `w`, `C_R = K_R/(M max(w, w_floor))`.

use super::modes::LinearModel;
use crate::error::{Error, Result};
use crate::model::{Train, DEG_PER_RAD};
use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;

/// One frequency of the response.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct FrfPoint {
    /// Excitation frequency [Hz].
    pub frequency_hz: f64,
    /// Absolute amplitude of each DOF (order of [`LinearModel::labels`]) [deg per p.u. torque].
    pub dof_deg_per_pu: [Option<f64>; 4],
    /// Coupling twist amplitude [deg per p.u. torque].
    pub coupling_twist_deg_per_pu: f64,
    /// Motor ring deflection amplitude [deg per p.u. torque] (null without that ring).
    pub motor_ring_deg_per_pu: Option<f64>,
    /// Compressor ring deflection amplitude [deg per p.u. torque] (null without that ring).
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
            let ring =
                |r: Option<(usize, usize)>| r.map(|(d, h)| (x[h] - x[d]).norm() * DEG_PER_RAD);
            let mut dof = [None; 4];
            for (i, d) in dof.iter_mut().enumerate().take(n) {
                *d = Some(x[i].norm() * DEG_PER_RAD);
            }
            Ok(FrfPoint {
                frequency_hz: fh,
                dof_deg_per_pu: dof,
                coupling_twist_deg_per_pu: (x[0] - x[1]).norm() * DEG_PER_RAD,
                motor_ring_deg_per_pu: ring(m.rings[0]),
                compressor_ring_deg_per_pu: ring(m.rings[1]),
            })
        })
        .collect()
}
