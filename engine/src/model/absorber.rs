//! Absorber design: Kelly's optimum on the modal inertia of the bare train (paper eqs. 11-21,
//! SPEC.md section 3).
//!
//! ```text
//! A   = [1, -J1/J2]^T           rigid-body mode removed (eq. 16)
//! J_M = A^T J A = J1 + J1^2/J2  modal inertia [kg m^2] (eq. 17)
//! K_M = A^T K A                 modal stiffness [N m/rad] (eq. 18)
//! w   = sqrt(K_M / J_M)         [rad/s]
//! mu  = J_a / J_M,  q = 1/(1+mu),  zeta = sqrt(3 mu / (8 (1+mu)))      (eq. 21)
//! K_a = (q w)^2 J_a   ("ring" rule, default)   or   (q w)^2 J_M   ("printed" rule)
//! C_a = 2 zeta sqrt(K_a J_a)
//! ```
//!
//! The paper prints `K_a = (q w)^2 J_M`, which contradicts its own `q = w_a/w` unless `mu = 1`;
//! the "ring" rule is the default and the printed one an option (SPEC.md section 3).

use serde::Serialize;

/// Which formula turns `q` into the ring stiffness.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StiffnessRule {
    /// `K_a = (q w)^2 J_a`: the ring's own frequency is `q w` (consistent with eq. 19).
    Ring,
    /// `K_a = (q w)^2 J_M`: as printed in eq. 21.
    Printed,
}

/// A designed absorber ring (before any override or detuning scale).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct AbsorberDesign {
    /// `mu = J_a / J_M`.
    pub mass_ratio: f64,
    /// Optimal frequency ratio `q = 1/(1+mu)`.
    pub q: f64,
    /// Optimal damping ratio `zeta`.
    pub zeta: f64,
    /// Modal inertia `J_M` of the bare design train [kg m^2].
    pub modal_inertia_kgm2: f64,
    /// Modal stiffness `K_M` of the bare design train [N m/rad].
    pub modal_stiffness_nm_per_rad: f64,
    /// Natural frequency of the bare design train [Hz].
    pub design_frequency_hz: f64,
    /// Ring inertia `J_a` [kg m^2].
    pub inertia_kgm2: f64,
    /// Ring stiffness `K_a` [N m/rad].
    pub stiffness_nm_per_rad: f64,
    /// Ring damping `C_a` [N m s/rad].
    pub damping_nms_per_rad: f64,
    /// The stiffness rule used.
    pub stiffness_rule: StiffnessRule,
}

/// Kelly's optimum for a two-inertia train `j1`, `j2` joined by `k_eq` (the design system).
///
/// ```
/// use torsim_engine::model::{absorber::kelly, StiffnessRule};
/// let d = kelly(139.0, 224.0, 9.77e7 * 0.47e6 / (9.77e7 + 0.47e6), 0.25, StiffnessRule::Ring);
/// assert!((d.modal_inertia_kgm2 - 225.25).abs() < 0.01);
/// assert!((d.q - 0.8).abs() < 1e-12);
/// ```
pub fn kelly(j1: f64, j2: f64, k_eq: f64, mass_ratio: f64, rule: StiffnessRule) -> AbsorberDesign {
    let a2 = -j1 / j2;
    let j_m = j1 + j2 * a2 * a2;
    let k_m = k_eq * (1.0 - a2) * (1.0 - a2);
    kelly_modal(j_m, k_m, mass_ratio, rule)
}

/// Kelly's optimum on a mode of modal inertia `j_m` [kg m^2] and modal stiffness `k_m`
/// [N m/rad] (the general-train design of SPEC.md section 8.3: the mode normalised to unit
/// amplitude at the design node).
///
/// ```
/// use torsim_engine::model::{absorber::kelly_modal, StiffnessRule};
/// let d = kelly_modal(225.25, 225.25 * (2.0 * std::f64::consts::PI * 11.75f64).powi(2), 0.25, StiffnessRule::Ring);
/// assert!((d.design_frequency_hz - 11.75).abs() < 1e-12);
/// assert!((d.inertia_kgm2 - 56.3125).abs() < 1e-9);
/// ```
pub fn kelly_modal(j_m: f64, k_m: f64, mass_ratio: f64, rule: StiffnessRule) -> AbsorberDesign {
    let w = (k_m / j_m).sqrt();
    let mu = mass_ratio;
    let q = 1.0 / (1.0 + mu);
    let zeta = (3.0 * mu / (8.0 * (1.0 + mu))).sqrt();
    let j_a = mu * j_m;
    let k_a = match rule {
        StiffnessRule::Ring => (q * w).powi(2) * j_a,
        StiffnessRule::Printed => (q * w).powi(2) * j_m,
    };
    let c_a = 2.0 * zeta * (k_a * j_a).sqrt();
    AbsorberDesign {
        mass_ratio: mu,
        q,
        zeta,
        modal_inertia_kgm2: j_m,
        modal_stiffness_nm_per_rad: k_m,
        design_frequency_hz: w / (2.0 * std::f64::consts::PI),
        inertia_kgm2: j_a,
        stiffness_nm_per_rad: k_a,
        damping_nms_per_rad: c_a,
        stiffness_rule: rule,
    }
}
