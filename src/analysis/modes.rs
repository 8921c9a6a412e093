//! Undamped modes (paper section 4.4, Figs. 11-13) and the API 617 separation check.
//!
//! The generalised symmetric problem `K phi = w^2 J phi` with diagonal `J` is reduced to the
//! standard one `J^-1/2 K J^-1/2 y = w^2 y` and solved by nalgebra's symmetric eigen-solver.
//! Mode shapes are normalised so that their largest component is +1 (for the bare train this is
//! the paper's `A = [1, -J1/J2]`, so the modal inertia of that mode is the paper's `J_M`).

use crate::error::{Error, Result};
use crate::model::Train;
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::Serialize;
use std::f64::consts::PI;

/// Absolute-coordinate linear model of a train.
#[derive(Clone, Debug)]
pub struct LinearModel {
    /// DOF names, e.g. `["motor", "compressor", "motor_ring"]`.
    pub labels: Vec<&'static str>,
    /// Diagonal inertia [kg m^2].
    pub inertia: DVector<f64>,
    /// Stiffness matrix [N m/rad].
    pub stiffness: DMatrix<f64>,
    /// Index of each present ring's DOF and its host (`[motor ring, compressor ring]`).
    pub rings: [Option<(usize, usize)>; 2],
}

fn add_element(m: &mut DMatrix<f64>, i: usize, j: usize, k: f64) {
    m[(i, i)] += k;
    m[(j, j)] += k;
    m[(i, j)] -= k;
    m[(j, i)] -= k;
}

impl LinearModel {
    /// Builds the model: coupling `K_eq` between motor and compressor, each ring on its host.
    pub fn from_train(t: &Train) -> Self {
        let mut labels = vec!["motor", "compressor"];
        let mut inertia = vec![t.motor_inertia_kgm2, t.compressor_inertia_kgm2];
        let mut rings = [None, None];
        for (i, name) in ["motor_ring", "compressor_ring"].into_iter().enumerate() {
            if let Some(r) = t.rings[i] {
                rings[i] = Some((labels.len(), i));
                labels.push(name);
                inertia.push(r.inertia_kgm2);
            }
        }
        let n = labels.len();
        let mut k = DMatrix::zeros(n, n);
        add_element(&mut k, 0, 1, t.coupling.equivalent_stiffness());
        for (i, r) in rings.iter().enumerate() {
            if let (Some((dof, host)), Some(ring)) = (r, t.rings[i]) {
                add_element(&mut k, *host, *dof, ring.stiffness_nm_per_rad);
            }
        }
        Self {
            labels,
            inertia: DVector::from_vec(inertia),
            stiffness: k,
            rings,
        }
    }

    /// Damping matrix with the rubber damping taken at excitation frequency `w` [rad/s].
    pub fn damping(&self, t: &Train, w: f64) -> DMatrix<f64> {
        let n = self.labels.len();
        let mut c = DMatrix::zeros(n, n);
        add_element(&mut c, 0, 1, t.coupling.equivalent_damping(w));
        for (i, r) in self.rings.iter().enumerate() {
            if let (Some((dof, host)), Some(ring)) = (r, t.rings[i]) {
                add_element(&mut c, *host, *dof, ring.damping_nms_per_rad);
            }
        }
        c
    }
}

/// Natural frequencies and mode shapes.
#[derive(Clone, Debug, Serialize)]
pub struct Modes {
    /// DOF names, the order of every mode shape.
    pub dofs: Vec<&'static str>,
    /// Ascending; the rigid-body mode (0 Hz) first [Hz].
    pub natural_frequencies_hz: Vec<f64>,
    /// One shape per frequency, largest component +1.
    pub mode_shapes: Vec<Vec<f64>>,
    /// `phi^T J phi` per mode [kg m^2].
    pub modal_inertia_kgm2: Vec<f64>,
    /// `phi^T K phi` per mode [N m/rad].
    pub modal_stiffness_nm_per_rad: Vec<f64>,
}

/// Solves the undamped eigenproblem of `m`.
///
/// ```
/// use torsim::{scenario::Scenario, analysis::{modes, LinearModel}};
/// let t = Scenario::preset("paper-fig08").unwrap().resolve().unwrap();
/// let m = modes(&LinearModel::from_train(&t)).unwrap();
/// assert!((m.natural_frequencies_hz[1] - 11.75).abs() < 0.01);
/// ```
pub fn modes(m: &LinearModel) -> Result<Modes> {
    let n = m.labels.len();
    let s = m.inertia.map(|j| 1.0 / j.sqrt());
    let h = DMatrix::from_fn(n, n, |i, j| s[i] * m.stiffness[(i, j)] * s[j]);
    let eig = SymmetricEigen::try_new(h, 1e-14, 10_000)
        .ok_or_else(|| Error::Numerical("symmetric eigen-solver did not converge".into()))?;
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let mut out = Modes {
        dofs: m.labels.clone(),
        natural_frequencies_hz: vec![],
        mode_shapes: vec![],
        modal_inertia_kgm2: vec![],
        modal_stiffness_nm_per_rad: vec![],
    };
    for (rank, &i) in order.iter().enumerate() {
        let y = eig.eigenvectors.column(i);
        let mut phi: Vec<f64> = (0..n).map(|r| s[r] * y[r]).collect();
        let big = phi
            .iter()
            .copied()
            .fold(0.0f64, |acc, x| if x.abs() > acc.abs() { x } else { acc });
        phi.iter_mut().for_each(|x| *x /= big);
        let pv = DVector::from_vec(phi.clone());
        let jm: f64 = (0..n).map(|r| m.inertia[r] * phi[r] * phi[r]).sum();
        let km = (pv.transpose() * &m.stiffness * &pv)[(0, 0)];
        // The rigid-body mode is exactly 0 Hz; round-off would otherwise give ~1e-6 Hz.
        let f = if rank == 0 {
            0.0
        } else {
            eig.eigenvalues[i].max(0.0).sqrt() / (2.0 * PI)
        };
        out.natural_frequencies_hz.push(f);
        out.mode_shapes.push(phi);
        out.modal_inertia_kgm2.push(jm);
        out.modal_stiffness_nm_per_rad
            .push(if rank == 0 { 0.0 } else { km });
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

/// Each flexible natural frequency against 1x and 2x line frequency and 1x running speed.
pub fn separation_check(t: &Train, m: &Modes) -> Vec<Separation> {
    let f_l = t.motor.line_frequency_hz;
    let f_run = t.motor.w_syn() / (2.0 * PI);
    let mut out = vec![];
    for (i, &f) in m.natural_frequencies_hz.iter().enumerate().skip(1) {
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
