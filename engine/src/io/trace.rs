//! Decimated time histories for `--trace` CSV files and the paper-style plots.
//!
//! This is the one place a history is kept, and only for a single start-up; batches and the
//! metrics never store one.
//!
//! Columns: the ten of the paper's train first ([`MAIN_COLUMNS`], for the main coupling; the
//! "compressor" speed is the physical speed of the main coupling's far node, the absorber
//! columns the largest ring deflection on each side, empty without a ring there), then for every
//! train element `elem_<name>_twist_deg` (physical) and `elem_<name>_torque_pct`, for every
//! ring `ring_<name>_deflection_deg`, and for every node `node_<name>_speed_rpm` (physical);
//! for a motor modelled by its windings, last, [`WINDING_COLUMNS`]: the air-gap torque, the
//! three phase currents in per unit of the rated peak phase current and the terminal voltage
//! in per unit of the rated peak phase voltage.

use crate::metrics::RigidTorque;
use crate::model::{Real, SolverParams, Train, DEG_PER_RAD};
use crate::solver::{Observer, StepState};

/// The first ten columns, with their units.
pub const MAIN_COLUMNS: [&str; 10] = [
    "time_s",
    "motor_speed_rpm",
    "compressor_speed_rpm",
    "coupling_twist_deg",
    "coupling_torque_pct",
    "elastic_torque_pct",
    "dynamic_torque_pct",
    "absorber_deflection_deg_motor",
    "absorber_deflection_deg_compressor",
    "excitation_frequency_hz",
];

/// The columns of a motor modelled by its windings (after every other column).
pub const WINDING_COLUMNS: [&str; 5] = [
    "airgap_torque_pct",
    "phase_a_current_pu",
    "phase_b_current_pu",
    "phase_c_current_pu",
    "terminal_voltage_pu",
];

/// Index of `coupling_twist_deg`.
pub const COL_TWIST: usize = 3;
/// Index of `coupling_torque_pct`.
pub const COL_TORQUE: usize = 4;
/// Index of `motor_speed_rpm`.
pub const COL_MOTOR_SPEED: usize = 1;
/// Index of `absorber_deflection_deg_motor`.
pub const COL_RING_MOTOR: usize = 7;
/// Index of `absorber_deflection_deg_compressor`.
pub const COL_RING_FAR: usize = 8;

/// Keeps every `every`-th step (and the last one) in output units.
#[derive(Clone, Debug)]
pub struct TraceRecorder {
    every: u64,
    p: SolverParams<f64>,
    rigid: RigidTorque,
    node_ratio: Vec<f64>,
    /// Column names.
    pub columns: Vec<String>,
    /// The recorded rows, in the order of [`TraceRecorder::columns`].
    pub rows: Vec<Vec<f64>>,
    last: Option<Vec<f64>>,
}

impl TraceRecorder {
    /// Records every `every`-th step of a run of `train`.
    pub fn new(every: u64, train: &Train) -> Self {
        let mut columns: Vec<String> = MAIN_COLUMNS.iter().map(|s| s.to_string()).collect();
        for e in &train.elements {
            columns.push(format!("elem_{}_twist_deg", e.name));
            columns.push(format!("elem_{}_torque_pct", e.name));
        }
        for r in &train.rings {
            columns.push(format!("ring_{}_deflection_deg", r.name));
        }
        for n in &train.nodes {
            columns.push(format!("node_{}_speed_rpm", n.name));
        }
        if train.motor.windings.is_some() {
            columns.extend(WINDING_COLUMNS.iter().map(|s| s.to_string()));
        }
        let p = SolverParams::from_train(train);
        Self {
            every: every.max(1),
            rigid: RigidTorque::new(&p),
            p,
            node_ratio: train.nodes.iter().map(|n| n.speed_ratio).collect(),
            columns,
            rows: vec![],
            last: None,
        }
    }

    /// Index of a column by name.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// Appends the last step if decimation skipped it; call after the run.
    pub fn finish(&mut self) {
        if let Some(l) = self.last.take() {
            if self.rows.last().map(|r| r[0]) != Some(l[0]) {
                self.rows.push(l);
            }
        }
    }

    /// Every `every`-th recorded row, and the last one (a trace recorded at every step for a
    /// plot, decimated for its CSV).
    pub fn decimated(&self, every: u64) -> Self {
        let mut dec = self.clone();
        if every > 1 {
            let last = dec.rows.last().cloned();
            dec.rows = dec.rows.iter().cloned().step_by(every as usize).collect();
            if let (Some(l), Some(k)) = (last, dec.rows.last()) {
                if k[0] != l[0] {
                    dec.rows.push(l);
                }
            }
        }
        dec
    }

    /// The CSV text (header + rows).
    pub fn to_csv(&self) -> String {
        let mut s = self.columns.join(",");
        s.push('\n');
        for r in &self.rows {
            let cells: Vec<String> = r
                .iter()
                .map(|x| {
                    if x.is_nan() {
                        String::new()
                    } else {
                        format!("{x:.9e}")
                    }
                })
                .collect();
            s.push_str(&cells.join(","));
            s.push('\n');
        }
        s
    }

    /// One column as `(time, value)` pairs.
    pub fn series(&self, col: usize) -> Vec<(f64, f64)> {
        self.rows
            .iter()
            .filter(|r| !r[col].is_nan())
            .map(|r| (r[0], r[col]))
            .collect()
    }
}

impl<F: Real> Observer<F> for TraceRecorder {
    fn observe(&mut self, s: &StepState<F>) {
        let p = &self.p;
        let rpm = 30.0 / std::f64::consts::PI;
        let pct = 100.0 / p.rated_torque;
        let f = |x: F| x.f64();
        let m = p.main;
        let t_rigid = f(self.rigid.at(s, m, F::c(p.sub_inertia_fraction[m])));
        let side = |far: bool| {
            p.ring_nodes()
                .filter(|&i| p.far_side[i] == far)
                .map(|i| f(s.twist[i]).abs() * p.ratio[i] * DEG_PER_RAD)
                .reduce(f64::max)
                .unwrap_or(f64::NAN)
        };
        let mut row = vec![
            f(s.t),
            f(s.w[0]) * rpm,
            f(s.w[m]) * rpm * self.node_ratio[m],
            f(s.twist[m]) * p.ratio[m] * DEG_PER_RAD,
            f(s.torque[m]) * pct,
            f(s.elastic_torque[m]) * pct,
            (f(s.elastic_torque[m]) - t_rigid) * pct,
            side(false),
            side(true),
            f(s.w_exc) / (2.0 * std::f64::consts::PI),
        ];
        for i in p.train_elements() {
            row.push(f(s.twist[i]) * p.ratio[i] * DEG_PER_RAD);
            row.push(f(s.torque[i]) * pct);
        }
        for i in p.ring_nodes() {
            row.push(f(s.twist[i]) * p.ratio[i] * DEG_PER_RAD);
        }
        for i in 0..p.n_train {
            row.push(f(s.w[i]) * rpm * self.node_ratio[i]);
        }
        if p.has_windings {
            let (i_b, v_b) = (p.windings.current_base, p.windings.voltage_base);
            row.push(f(s.motor_torque) * pct);
            row.extend(s.phase_current.iter().map(|&i| f(i) / i_b));
            row.push(f(s.terminal_voltage) / v_b);
        }
        if s.step % self.every == 0 {
            self.rows.push(row);
            self.last = None;
        } else {
            self.last = Some(row);
        }
    }
}
