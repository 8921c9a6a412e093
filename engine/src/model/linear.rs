//! The linear(ised) train referred to motor speed, in absolute node coordinates, and its
//! undamped eigen-solution.
//!
//! ```text
//! DOFs: the train nodes in tree order, then the rings       (referred angles [rad])
//! J = diag(n_i^2 J_i),  K = sum_e n_e^2 K_e (e_from - e_to)(e_from - e_to)^T
//! K phi = w^2 J phi  ->  J^-1/2 K J^-1/2 y = w^2 y          (nalgebra's symmetric solver)
//! ```
//!
//! A non-linear rubber takes its linearised stiffness; a gear mesh its mesh stiffness referred
//! to its `from` shaft. Mode shapes are normalised so that their largest component is +1 (for
//! the paper's bare train this is `A = [1, -J1/J2]`, so that mode's modal inertia is `J_M`).
//! Ring design (SPEC.md section 8.3) and `t_cross_s` read this model without the rings.

use super::Train;
use crate::error::{Error, Result};
use nalgebra::{Complex, DMatrix, DVector, SymmetricEigen};
use std::f64::consts::PI;

/// Absolute-coordinate linear model of a train, referred to motor speed.
#[derive(Clone, Debug)]
pub struct LinearModel {
    /// DOF names: node names, then ring names.
    pub labels: Vec<String>,
    /// Referred diagonal inertia [kg m^2].
    pub inertia: DVector<f64>,
    /// Referred stiffness matrix [N m/rad].
    pub stiffness: DMatrix<f64>,
    /// Speed ratio of each DOF (a ring: its host's), to report physical shapes.
    pub speed_ratio: Vec<f64>,
    /// Per train element: `(from DOF, to DOF)`.
    pub element_dofs: Vec<(usize, usize)>,
    /// Per ring: `(ring DOF, host DOF)`.
    pub ring_dofs: Vec<(usize, usize)>,
    /// Number of train nodes (the first DOFs).
    pub n_nodes: usize,
}

/// Adds a two-node element of value `k` between DOFs `i` and `j`.
pub fn add_element(m: &mut DMatrix<f64>, i: usize, j: usize, k: f64) {
    m[(i, i)] += k;
    m[(j, j)] += k;
    m[(i, j)] -= k;
    m[(j, i)] -= k;
}

/// Natural frequencies and mode shapes of a [`LinearModel`] (referred shapes).
#[derive(Clone, Debug)]
pub struct Eigen {
    /// Ascending; the rigid-body mode (exactly 0 Hz) first [Hz].
    pub frequencies_hz: Vec<f64>,
    /// One referred shape per frequency, largest component +1.
    pub shapes: Vec<Vec<f64>>,
}

impl LinearModel {
    /// The model with the rings.
    pub fn from_train(t: &Train) -> Self {
        Self::build(t, true, None)
    }

    /// The model of the bare train (no rings).
    pub fn from_train_without_rings(t: &Train) -> Self {
        Self::build(t, false, None)
    }

    /// The bare train with the main coupling's rubber stiffness replaced by `k_rubber` (the
    /// absorber design train, SPEC.md section 8.3).
    pub fn design_train(t: &Train, k_rubber: Option<f64>) -> Self {
        Self::build(t, false, k_rubber)
    }

    fn build(t: &Train, with_rings: bool, design_rubber: Option<f64>) -> Self {
        let mut labels: Vec<String> = t.nodes.iter().map(|n| n.name.clone()).collect();
        let mut inertia: Vec<f64> = t.nodes.iter().map(|n| n.referred_inertia()).collect();
        let mut speed_ratio: Vec<f64> = t.nodes.iter().map(|n| n.speed_ratio).collect();
        let mut ring_dofs = vec![];
        if with_rings {
            for r in &t.rings {
                ring_dofs.push((labels.len(), r.node));
                labels.push(r.name.clone());
                inertia.push(t.ring_referred(r).0);
                speed_ratio.push(t.nodes[r.node].speed_ratio);
            }
        }
        let n = labels.len();
        let mut k = DMatrix::zeros(n, n);
        let mut element_dofs = vec![];
        for (e, el) in t.elements.iter().enumerate() {
            let n2 = t.element_ratio(e).powi(2);
            let k_lin = match (design_rubber, el.coupling()) {
                (Some(kr), Some(c)) if e == t.main_coupling => {
                    super::coupling::series(c.gear_stiffness_nm_per_rad, kr)
                }
                _ => el.linear_stiffness(),
            };
            add_element(&mut k, el.from, el.to, n2 * k_lin);
            element_dofs.push((el.from, el.to));
        }
        for (r, &(dof, host)) in ring_dofs.iter().enumerate() {
            add_element(&mut k, host, dof, t.ring_referred(&t.rings[r]).1);
        }
        Self {
            labels,
            inertia: DVector::from_vec(inertia),
            stiffness: k,
            speed_ratio,
            element_dofs,
            ring_dofs,
            n_nodes: t.nodes.len(),
        }
    }

    /// Referred damping matrix with every frequency-dependent damping taken at excitation
    /// frequency `w` [rad/s].
    pub fn damping(&self, t: &Train, w: f64) -> DMatrix<f64> {
        let n = self.labels.len();
        let mut c = DMatrix::zeros(n, n);
        for (e, el) in t.elements.iter().enumerate() {
            let n2 = t.element_ratio(e).powi(2);
            let (i, j) = self.element_dofs[e];
            add_element(
                &mut c,
                i,
                j,
                n2 * el.linear_damping(w, t.stiffness_proportional_damping_s),
            );
        }
        for (r, &(dof, host)) in self.ring_dofs.iter().enumerate() {
            add_element(&mut c, host, dof, t.ring_referred(&t.rings[r]).2);
        }
        c
    }

    /// The steady complex response `x` to `force` at `w` [rad/s]: `(K - w^2 J + i w C) x =
    /// force`, with the stiffness and damping matrices given (`self.stiffness` and
    /// [`LinearModel::damping`], or a linearisation of them); `None` where the matrix is
    /// singular.
    pub fn response(
        &self,
        stiffness: &DMatrix<f64>,
        damping: &DMatrix<f64>,
        w: f64,
        force: &DVector<Complex<f64>>,
    ) -> Option<DVector<Complex<f64>>> {
        let n = self.labels.len();
        let a = DMatrix::from_fn(n, n, |i, j| {
            let jw2 = if i == j { self.inertia[i] * w * w } else { 0.0 };
            Complex::new(stiffness[(i, j)] - jw2, w * damping[(i, j)])
        });
        a.lu().solve(force)
    }

    /// Undamped eigen-solution, ascending.
    pub fn eigen(&self) -> Result<Eigen> {
        let n = self.labels.len();
        let s = self.inertia.map(|j| 1.0 / j.sqrt());
        let h = DMatrix::from_fn(n, n, |i, j| s[i] * self.stiffness[(i, j)] * s[j]);
        let eig = SymmetricEigen::try_new(h, 1e-14, 10_000)
            .ok_or_else(|| Error::Numerical("symmetric eigen-solver did not converge".into()))?;
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let mut out = Eigen {
            frequencies_hz: vec![],
            shapes: vec![],
        };
        for (rank, &i) in order.iter().enumerate() {
            let y = eig.eigenvectors.column(i);
            let mut phi: Vec<f64> = (0..n).map(|r| s[r] * y[r]).collect();
            let big = phi
                .iter()
                .copied()
                .fold(0.0f64, |acc, x| if x.abs() > acc.abs() { x } else { acc });
            phi.iter_mut().for_each(|x| *x /= big);
            // The rigid-body mode is exactly 0 Hz; round-off would otherwise give ~1e-6 Hz.
            let f = if rank == 0 {
                0.0
            } else {
                eig.eigenvalues[i].max(0.0).sqrt() / (2.0 * PI)
            };
            out.frequencies_hz.push(f);
            out.shapes.push(phi);
        }
        Ok(out)
    }

    /// `phi^T J phi` [kg m^2].
    pub fn modal_inertia(&self, phi: &[f64]) -> f64 {
        (0..phi.len())
            .map(|r| self.inertia[r] * phi[r] * phi[r])
            .sum()
    }

    /// `phi^T K phi` [N m/rad].
    pub fn modal_stiffness(&self, phi: &[f64]) -> f64 {
        let pv = DVector::from_vec(phi.to_vec());
        (pv.transpose() * &self.stiffness * &pv)[(0, 0)]
    }
}
