//! The energy balance of SPEC.md section 6 as an observer of the step stream, shared by the
//! engine's integrator tests and the application's general-train tests (included there with
//! `#[path]`): written here, independently of the metrics it checks.

use torsim_engine::model::curves::TABLE2_TORQUE_KNM;
use torsim_engine::model::{SolverParams, Train, DEG_PER_RAD};
use torsim_engine::scenario::Scenario;
use torsim_engine::solver::{integrate, Observer, Status, StepState};
// ---------------------------------------------------------------------------------------------
// Energy balance.

/// Accumulates the work and energy terms of SPEC.md section 6's energy balance with the
/// trapezoidal rule (average of the forces at steps n and n+1 times the step's increments), on
/// any tree (referred quantities: the energies are invariant under the referral).
pub(crate) struct Energy {
    pub(crate) n: usize,
    pub(crate) n_train: usize,
    pub(crate) j: Vec<f64>,
    /// Per node `i` (its element): `Some(K')` for a linear element (strain 1/2 K' q^2), `None`
    /// for a polynomial coupling (strain = accumulated trapezoid sum of avg(T_s) dq).
    pub(crate) k_lin: Vec<Option<f64>>,
    pub(crate) main: usize,
    pub(crate) prev: Option<StepState<f64>>,
    pub(crate) work: f64,
    pub(crate) dissipated: f64,
    pub(crate) strain_acc: Vec<f64>,
    /// The main coupling's trapezoid sum with the Euler-Maclaurin end correction
    /// `- dDelta^2/12 (k_{n+1} - k_n)`, `k` the series tangent stiffness computed here from
    /// Table 2 (non-linear runs only).
    pub(crate) strain_corrected: f64,
    /// `(t, W, KE, U, D)` at every 1000th step and at the last one.
    pub(crate) samples: Vec<[f64; 5]>,
    pub(crate) last: [f64; 5],
    /// Main coupling: last twist, rubber share and elastic torque.
    pub(crate) last_delta: (f64, f64, f64),
    /// Largest `|W - (KE + U + D)|` over every step [J].
    pub(crate) max_resid: f64,
}

impl Energy {
    pub(crate) fn new(p: &SolverParams<f64>) -> Self {
        let k_lin = (0..p.n_nodes)
            .map(|i| {
                let slot = p.coupling_slot[i];
                let poly = slot != torsim_engine::model::params::NO_COUPLING
                    && p.couplings[slot].polynomial;
                (!poly).then_some(p.stiffness[i])
            })
            .collect();
        Self {
            n: p.n_nodes,
            n_train: p.n_train,
            j: p.inertia[..p.n_nodes].to_vec(),
            k_lin,
            main: p.main,
            prev: None,
            work: 0.0,
            dissipated: 0.0,
            strain_acc: vec![0.0; p.n_nodes],
            strain_corrected: 0.0,
            samples: vec![],
            last: [0.0; 5],
            last_delta: (0.0, 0.0, 0.0),
            max_resid: 0.0,
        }
    }
}

impl Observer<f64> for Energy {
    fn observe(&mut self, s: &StepState<f64>) {
        let n = self.n;
        if let Some(p) = &self.prev {
            let avg = |a: f64, b: f64| 0.5 * (a + b);
            self.work += avg(p.motor_torque, s.motor_torque) * s.dphi[0];
            for i in 1..self.n_train {
                self.work -= avg(p.load[i], s.load[i]) * s.dphi[i];
            }
            for i in 1..n {
                let dq = s.twist[i] - p.twist[i];
                self.dissipated += avg(
                    p.torque[i] - p.elastic_torque[i],
                    s.torque[i] - s.elastic_torque[i],
                ) * dq;
                self.strain_acc[i] += avg(p.elastic_torque[i], s.elastic_torque[i]) * dq;
            }
            let m = self.main;
            if self.k_lin[m].is_none() {
                let dd = s.twist[m] - p.twist[m];
                let dk =
                    series_tangent(s.rubber_deflection[0]) - series_tangent(p.rubber_deflection[0]);
                self.strain_corrected +=
                    avg(p.elastic_torque[m], s.elastic_torque[m]) * dd - dd * dd / 12.0 * dk;
            }
        }
        let ke: f64 = (0..n).map(|i| 0.5 * self.j[i] * s.w[i] * s.w[i]).sum();
        let u: f64 = (1..n)
            .map(|i| match self.k_lin[i] {
                Some(k) => 0.5 * k * s.twist[i] * s.twist[i],
                None => self.strain_acc[i],
            })
            .sum();
        self.last = [s.t, self.work, ke, u, self.dissipated];
        self.max_resid = self
            .max_resid
            .max((self.work - (ke + u + self.dissipated)).abs());
        let m = self.main;
        self.last_delta = (s.twist[m], s.rubber_deflection[0], s.elastic_torque[m]);
        if s.step % 1000 == 0 && s.step > 0 {
            self.samples.push(self.last);
        }
        self.prev = Some(*s);
    }
}

/// Table 2 rubber (N m, rad) by naive powers here: `(T_R(d), k_R(d))`.
pub(crate) fn table2_by_hand(d: f64) -> (f64, f64) {
    let c = TABLE2_TORQUE_KNM.0;
    let x = d.abs() * DEG_PER_RAD;
    let p: f64 = (0..8).map(|i| c[i] * x.powi(8 - i as i32)).sum();
    let dp: f64 = (0..8)
        .map(|i| (8 - i) as f64 * c[i] * x.powi(7 - i as i32))
        .sum();
    (d.signum() * p * 1e3, dp * 1e3 * DEG_PER_RAD)
}

/// Series combination of two stiffnesses.
pub(crate) fn series(a: f64, b: f64) -> f64 {
    1.0 / (1.0 / a + 1.0 / b)
}

/// Tangent of the gear + rubber series element at rubber share `d`: `K_G k_R / (K_G + k_R)`.
fn series_tangent(d: f64) -> f64 {
    series(9.77e7, table2_by_hand(d).1)
}

/// The balance of preset `name` under Newmark at 0.5 ms: the per-step identity below is the
/// average-acceleration rule's (a preset on the explicit step meets it only to its
/// truncation error, 2e-4 of the work on paper-fig15 at 2 ms).
pub(crate) fn energy_run(name: &str) -> Energy {
    let mut sc = Scenario::preset(name).unwrap();
    sc.simulation.integrator = "newmark".into();
    sc.simulation.dt_s = 5e-4;
    let train = sc.resolve().unwrap();
    energy_run_train(name, &train)
}

pub(crate) fn energy_run_train(name: &str, train: &Train) -> Energy {
    let mut p = SolverParams::<f64>::from_train(train);
    p.newton_tol = 1e-13;
    let mut e = Energy::new(&p);
    let info = integrate(&p, &mut e);
    assert_eq!(info.status, Status::Ok, "{name}");
    assert!(info.t_pullin.is_some(), "{name} pulls in");
    e.samples.push(e.last);
    e
}

/// Newmark average acceleration: dq = dt (v_n + v_{n+1})/2 and dv = dt (a_n + a_{n+1})/2, so
/// with the equations of motion M a = f_ext - f_int holding at both ends of a step,
/// avg(f_ext - f_int) . dq = dq . M (a_n + a_{n+1})/2 = (v_{n+1} + v_n) . M (v_{n+1} - v_n)/2
/// = change of kinetic energy, exactly. With linear springs avg(K x) dx = d(1/2 K x^2)
/// exactly too, so the trapezoidal work balance closes up to the Newton tolerance (1e-13 here)
/// and rounding, not the O(dt^2) truncation error. 1e-6 of W (the required tolerance) is therefore loose; the
/// vibration part is checked more tightly below against the dissipated energy itself.
pub(crate) fn assert_balance(name: &str, e: &Energy) {
    for &[t, w, ke, u, d] in &e.samples {
        let resid = w - (ke + u + d);
        eprintln!("{name} t {t:.3}: W {w:.6e} KE {ke:.6e} U {u:.6e} D {d:.6e} resid {resid:e} ({:e} of W, {:e} of D)", resid / w, resid / d);
        assert!(
            resid.abs() / w < 1e-6,
            "{name} t {t}: |W - (KE+U+D)|/W = {}",
            resid.abs() / w
        );
        // Tighter: against the dissipated energy (vibration-scale), 1e-6 as well.
        assert!(
            resid.abs() / d < 1e-6,
            "{name} t {t}: residual / D = {}",
            resid.abs() / d
        );
    }
    let [_, w, ke, u, d] = e.last;
    // Every step, not only the checkpoints: the largest residual of any step against the
    // final work and dissipated energy, 1e-6 of each.
    assert!(
        e.max_resid <= 1e-6 * w.min(d),
        "{name}: largest per-step residual {} (W {w}, D {d})",
        e.max_resid
    );
    assert!(
        d > 0.0 && u > 0.0 && ke > 0.5 * w,
        "{name}: plausible split W {w} KE {ke} U {u} D {d}"
    );
}
