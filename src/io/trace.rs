//! Decimated time histories for `--trace` CSV files and the paper-style plots.
//!
//! This is the one place a history is kept, and only for a single start-up; batches and the
//! metrics never store one.

use crate::model::{Real, DEG_PER_RAD};
use crate::solver::{Observer, StepState};

/// Column names of the trace CSV, with their units.
pub const TRACE_COLUMNS: [&str; 10] = [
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

/// One recorded row, in the units of [`TRACE_COLUMNS`].
pub type TraceRow = [f64; 10];

/// Keeps every `every`-th step (and the last one) in output units.
#[derive(Clone, Debug)]
pub struct TraceRecorder {
    every: u64,
    inv_tr_pct: f64,
    motor_side_fraction: f64,
    ring_on: [bool; 2],
    /// The recorded rows.
    pub rows: Vec<TraceRow>,
    last: Option<TraceRow>,
}

impl TraceRecorder {
    /// Records every `every`-th step of a run with parameters `p`.
    pub fn new<F: Real>(every: u64, p: &crate::model::SolverParams<F>) -> Self {
        Self {
            every: every.max(1),
            inv_tr_pct: 100.0 / p.rated_torque.f64(),
            motor_side_fraction: p.motor_side_fraction.f64(),
            ring_on: p.ring_on,
            rows: vec![],
            last: None,
        }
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
            let last = dec.rows.last().copied();
            dec.rows = dec.rows.iter().copied().step_by(every as usize).collect();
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
        let mut s = TRACE_COLUMNS.join(",");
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
        let rpm = 30.0 / std::f64::consts::PI;
        let r = self.motor_side_fraction;
        let t_rigid = (1.0 - r) * s.motor_torque.f64() + r * s.load_torque.f64();
        let ring = |i: usize| {
            if self.ring_on[i] {
                s.psi[i].f64() * DEG_PER_RAD
            } else {
                f64::NAN
            }
        };
        let row = [
            s.t.f64(),
            s.w[0].f64() * rpm,
            s.w[1].f64() * rpm,
            s.delta.f64() * DEG_PER_RAD,
            s.coupling_torque.f64() * self.inv_tr_pct,
            s.elastic_torque.f64() * self.inv_tr_pct,
            (s.elastic_torque.f64() - t_rigid) * self.inv_tr_pct,
            ring(0),
            ring(1),
            s.w_exc.f64() / (2.0 * std::f64::consts::PI),
        ];
        if s.step % self.every == 0 {
            self.rows.push(row);
            self.last = None;
        } else {
            self.last = Some(row);
        }
    }
}
