//! Undamped modes (paper section 4.4, Figs. 11-13) and the API 617 separation check.
//!
//! The eigen-solution is [`LinearModel::eigen`] on the train referred to motor speed (SPEC.md
//! section 8.2); shapes are reported physical, per node and ring name. Modes are normalised so
//! that their largest referred component is +1 (for the paper's bare train this is
//! `A = [1, -J1/J2]`, so the modal inertia of that mode is the paper's `J_M`).

use crate::error::Result;
pub use crate::model::LinearModel;
use crate::model::Train;
use serde::Serialize;
use std::f64::consts::PI;

/// Natural frequencies and mode shapes.
#[derive(Clone, Debug, Serialize)]
pub struct Modes {
    /// DOF names (nodes, then rings), the order of every mode shape.
    pub dofs: Vec<String>,
    /// Ascending; the rigid-body mode (0 Hz) first [Hz].
    pub natural_frequencies_hz: Vec<f64>,
    /// One shape per frequency, physical (each node's referred amplitude times its speed
    /// ratio), scaled so that the largest referred component is +1.
    pub mode_shapes: Vec<Vec<f64>>,
    /// `phi^T J' phi` per mode, referred shape [kg m^2].
    pub modal_inertia_kgm2: Vec<f64>,
    /// `phi^T K' phi` per mode, referred shape [N m/rad].
    pub modal_stiffness_nm_per_rad: Vec<f64>,
}

/// Solves the undamped eigenproblem of `m`.
///
/// ```
/// use torsim_engine::{scenario::Scenario, analysis::{modes, LinearModel}};
/// let t = Scenario::preset("paper-fig08").unwrap().resolve().unwrap();
/// let m = modes(&LinearModel::from_train(&t)).unwrap();
/// assert!((m.natural_frequencies_hz[1] - 11.75).abs() < 0.01);
/// ```
pub fn modes(m: &LinearModel) -> Result<Modes> {
    let eig = m.eigen()?;
    let mut out = Modes {
        dofs: m.labels.clone(),
        natural_frequencies_hz: eig.frequencies_hz.clone(),
        mode_shapes: vec![],
        modal_inertia_kgm2: vec![],
        modal_stiffness_nm_per_rad: vec![],
    };
    for (rank, phi) in eig.shapes.iter().enumerate() {
        out.modal_inertia_kgm2.push(m.modal_inertia(phi));
        out.modal_stiffness_nm_per_rad.push(if rank == 0 {
            0.0
        } else {
            m.modal_stiffness(phi)
        });
        out.mode_shapes
            .push(phi.iter().zip(&m.speed_ratio).map(|(x, n)| x * n).collect());
    }
    Ok(out)
}

/// One line of the API 617 separation check.
#[derive(Clone, Debug, Serialize)]
pub struct Separation {
    /// Mode index (1 = first flexible mode).
    pub mode: usize,
    /// Natural frequency [Hz].
    pub natural_frequency_hz: f64,
    /// `"1x line"`, `"2x line"` or `"1x running speed"`.
    pub excitation: &'static str,
    /// Excitation frequency [Hz].
    pub excitation_hz: f64,
    /// `|f_n - f_e| / f_e` [%].
    pub margin_pct: f64,
    /// Margin >= the required 10 %.
    pub ok: bool,
}

/// Required separation margin of API 617 [%].
pub const API617_MARGIN_PCT: f64 = 10.0;

/// Modes above this multiple of the line frequency are outside the separation check and the
/// interference diagram (no start-up excitation reaches them; SPEC.md section 8.4).
pub const MODE_CUTOFF_LINE_MULTIPLE: f64 = 2.2;

/// Each flexible natural frequency below 2.2 x line frequency against 1x and 2x line frequency
/// and 1x running speed.
pub fn separation_check(t: &Train, m: &Modes) -> Vec<Separation> {
    let f_l = t.motor.line_frequency_hz;
    let f_run = t.motor.w_syn() / (2.0 * PI);
    let mut out = vec![];
    for (i, &f) in m.natural_frequencies_hz.iter().enumerate().skip(1) {
        if f >= MODE_CUTOFF_LINE_MULTIPLE * f_l {
            continue;
        }
        for (name, fe) in [
            ("1x line", f_l),
            ("2x line", 2.0 * f_l),
            ("1x running speed", f_run),
        ] {
            let margin = (f - fe).abs() / fe * 100.0;
            out.push(Separation {
                mode: i,
                natural_frequency_hz: f,
                excitation: name,
                excitation_hz: fe,
                margin_pct: margin,
                ok: margin >= API617_MARGIN_PCT,
            });
        }
    }
    out
}
