//! Per-start-up metrics of SPEC.md section 5, computed by a streaming observer.
//!
//! [`MetricsObserver`] sees every step of an integration and keeps only running extremes,
//! the last turning point, the rainflow residual stack and a few times; it never stores the
//! history, so the same logic fits on a device. Angles are reported in degrees and torques in
//! % of the rated torque `T_r`, under the SPEC.md key names.
//!
//! Decisions where SPEC.md is silent:
//! - `max_pp_deflection_deg` uses interior turning points only (the start from rest and the
//!   pull-in instant are not extrema), the difference of *consecutive* ones.
//! - `rainflow_cycles` counts full cycles as 1 and half cycles as 1/2; reversals closer than
//!   [`RAINFLOW_GATE_PU`] (0.1 % of `T_r`) are merged. Such ranges are numerical, not physical,
//!   and with `m = 6` their damage is below 1e-18 of a 1 p.u. cycle.
//! - Times of first/last threshold crossing are the step times (no interpolation);
//!   `t_pullin_s` and `t_cross_s` are interpolated linearly in the motor speed.

pub mod rainflow;

use crate::model::{Real, SolverParams, DEG_PER_RAD};
use crate::solver::{RunInfo, StepState};
use rainflow::Rainflow;
use serde::Serialize;

/// Hysteresis gate of the rainflow reversal extraction [p.u. torque].
pub const RAINFLOW_GATE_PU: f64 = 1e-3;

/// The SPEC.md section 5 metrics of one start-up (JSON keys and Parquet columns).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// Largest difference of consecutive turning points of the coupling twist [deg].
    pub max_pp_deflection_deg: f64,
    /// Largest absolute coupling twist [deg].
    pub max_abs_deflection_deg: f64,
    /// Largest total coupling torque `|T_s + C_eq Delta'|` [% T_r].
    pub max_coupling_torque_pct: f64,
    /// Largest elastic coupling torque `|T_s|` [% T_r].
    pub max_elastic_torque_pct: f64,
    /// Largest `|T_s - T_rigid|` [% T_r].
    pub max_dynamic_torque_pct: f64,
    /// Pull-in time [s] (null if never reached).
    pub t_pullin_s: Option<f64>,
    /// Whether the motor reached the pull-in speed.
    pub reached_pullin: bool,
    /// First time `f_exc` falls to the base natural frequency [s].
    pub t_cross_s: Option<f64>,
    /// First to last instant with `|T_s - T_rigid| >= 0.5 T_r` [s].
    pub transient_duration_s: f64,
    /// Largest `|psi_m|` [deg] (null without a motor ring).
    pub max_absorber_deflection_deg_motor: Option<f64>,
    /// Largest `|psi_c|` [deg] (null without a compressor ring).
    pub max_absorber_deflection_deg_compressor: Option<f64>,
    /// Rainflow cycles of `T_s/T_r` (half cycles count 1/2).
    pub rainflow_cycles: f64,
    /// Miner damage per start.
    pub fatigue_damage: f64,
    /// `1/D` (null when `D = 0`).
    pub safe_starts: Option<f64>,
    /// Whether the non-linear rubber left the 2 deg fit range.
    pub left_fit_range: bool,
}

/// Metric names in output order.
pub const METRIC_KEYS: [&str; 15] = [
    "max_pp_deflection_deg",
    "max_abs_deflection_deg",
    "max_coupling_torque_pct",
    "max_elastic_torque_pct",
    "max_dynamic_torque_pct",
    "t_pullin_s",
    "reached_pullin",
    "t_cross_s",
    "transient_duration_s",
    "max_absorber_deflection_deg_motor",
    "max_absorber_deflection_deg_compressor",
    "rainflow_cycles",
    "fatigue_damage",
    "safe_starts",
    "left_fit_range",
];

/// Streaming observer computing [`Metrics`].
#[derive(Clone, Debug)]
pub struct MetricsObserver<F: Real> {
    p: SolverParams<F>,
    inv_tr: F,
    prev_delta: F,
    dir: i8,
    last_turn: Option<F>,
    max_pp: F,
    max_abs: F,
    max_tc: F,
    max_ts: F,
    max_dyn: F,
    max_psi: [F; 2],
    first_transient: Option<F>,
    last_transient: Option<F>,
    prev_w1: F,
    prev_t: F,
    t_cross: Option<F>,
    left_fit: bool,
    rainflow: Rainflow<F>,
}

impl<F: Real> MetricsObserver<F> {
    /// A fresh observer for a run with parameters `p`.
    pub fn new(p: &SolverParams<F>) -> Self {
        Self {
            p: *p,
            inv_tr: F::one() / p.rated_torque,
            prev_delta: F::zero(),
            dir: 0,
            last_turn: None,
            max_pp: F::zero(),
            max_abs: F::zero(),
            max_tc: F::zero(),
            max_ts: F::zero(),
            max_dyn: F::zero(),
            max_psi: [F::zero(); 2],
            first_transient: None,
            last_transient: None,
            prev_w1: F::zero(),
            prev_t: F::zero(),
            t_cross: None,
            left_fit: false,
            rainflow: Rainflow::new(
                F::c(RAINFLOW_GATE_PU),
                p.basquin_exponent,
                p.reference_amplitude_pu,
                p.reference_cycles,
            )
            .with_endurance(p.endurance_limit_pu),
        }
    }

    /// The metrics of the finished run.
    pub fn finish(mut self, info: &RunInfo<F>) -> Metrics {
        let (cycles, damage) = self.rainflow.finish();
        Accumulated {
            max_pp_rad: self.max_pp.f64(),
            max_abs_rad: self.max_abs.f64(),
            max_coupling_torque_nm: self.max_tc.f64(),
            max_elastic_torque_nm: self.max_ts.f64(),
            max_dynamic_torque_nm: self.max_dyn.f64(),
            max_psi_rad: self.max_psi.map(|x| x.f64()),
            first_transient_s: self.first_transient.map(|t| t.f64()),
            last_transient_s: self.last_transient.map(|t| t.f64()),
            t_cross_s: self.t_cross.map(|t| t.f64()),
            t_pullin_s: info.t_pullin.map(|t| t.f64()),
            left_fit_range: self.left_fit,
            rainflow_cycles: cycles.f64(),
            fatigue_damage: damage.f64(),
        }
        .into_metrics(self.p.rated_torque.f64(), self.p.ring_on)
    }
}

/// The raw accumulators of one start-up in SI units, from any backend (the CPU observer or a
/// device's final state), before conversion to the reported units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Accumulated {
    /// Largest consecutive turning-point difference of the twist [rad].
    pub max_pp_rad: f64,
    /// Largest absolute twist [rad].
    pub max_abs_rad: f64,
    /// Largest total coupling torque [N m].
    pub max_coupling_torque_nm: f64,
    /// Largest elastic coupling torque [N m].
    pub max_elastic_torque_nm: f64,
    /// Largest dynamic torque [N m].
    pub max_dynamic_torque_nm: f64,
    /// Largest ring deflections [rad].
    pub max_psi_rad: [f64; 2],
    /// First instant at or above the transient threshold [s].
    pub first_transient_s: Option<f64>,
    /// Last instant at or above the transient threshold [s].
    pub last_transient_s: Option<f64>,
    /// Crossing time [s].
    pub t_cross_s: Option<f64>,
    /// Pull-in time [s].
    pub t_pullin_s: Option<f64>,
    /// Whether the rubber left the fit range.
    pub left_fit_range: bool,
    /// Rainflow cycles (closed history).
    pub rainflow_cycles: f64,
    /// Miner damage (closed history).
    pub fatigue_damage: f64,
}

impl Accumulated {
    /// Converts to the reported [`Metrics`] (degrees, % of `T_r` [N m]).
    pub fn into_metrics(self, rated_torque_nm: f64, ring_on: [bool; 2]) -> Metrics {
        let deg = |x: f64| x * DEG_PER_RAD;
        let pct = |x: f64| x / rated_torque_nm * 100.0;
        let damage = self.fatigue_damage;
        Metrics {
            max_pp_deflection_deg: deg(self.max_pp_rad),
            max_abs_deflection_deg: deg(self.max_abs_rad),
            max_coupling_torque_pct: pct(self.max_coupling_torque_nm),
            max_elastic_torque_pct: pct(self.max_elastic_torque_nm),
            max_dynamic_torque_pct: pct(self.max_dynamic_torque_nm),
            t_pullin_s: self.t_pullin_s,
            reached_pullin: self.t_pullin_s.is_some(),
            t_cross_s: self.t_cross_s,
            transient_duration_s: match (self.first_transient_s, self.last_transient_s) {
                (Some(a), Some(b)) => b - a,
                _ => 0.0,
            },
            max_absorber_deflection_deg_motor: ring_on[0].then(|| deg(self.max_psi_rad[0])),
            max_absorber_deflection_deg_compressor: ring_on[1].then(|| deg(self.max_psi_rad[1])),
            rainflow_cycles: self.rainflow_cycles,
            fatigue_damage: damage,
            safe_starts: (damage > 0.0).then(|| 1.0 / damage),
            left_fit_range: self.left_fit_range,
        }
    }
}

impl<F: Real> crate::solver::Observer<F> for MetricsObserver<F> {
    #[inline(always)]
    fn observe(&mut self, s: &StepState<F>) {
        // Turning points of the twist.
        let d = s.delta;
        if s.step > 0 {
            let diff = d - self.prev_delta;
            if diff != F::zero() {
                let nd: i8 = if diff > F::zero() { 1 } else { -1 };
                if self.dir != 0 && nd != self.dir {
                    if let Some(lt) = self.last_turn {
                        self.max_pp = self.max_pp.max((self.prev_delta - lt).abs());
                    }
                    self.last_turn = Some(self.prev_delta);
                }
                self.dir = nd;
            }
        }
        self.prev_delta = d;
        self.max_abs = self.max_abs.max(d.abs());
        self.max_tc = self.max_tc.max(s.coupling_torque.abs());
        self.max_ts = self.max_ts.max(s.elastic_torque.abs());
        let r = self.p.motor_side_fraction;
        let t_rigid = (F::one() - r) * s.motor_torque + r * s.load_torque;
        let dyn_t = (s.elastic_torque - t_rigid).abs();
        self.max_dyn = self.max_dyn.max(dyn_t);
        if dyn_t >= self.p.transient_threshold {
            if self.first_transient.is_none() {
                self.first_transient = Some(s.t);
            }
            self.last_transient = Some(s.t);
        }
        for i in 0..2 {
            self.max_psi[i] = self.max_psi[i].max(s.psi[i].abs());
        }
        let w1 = s.w[0];
        if self.t_cross.is_none() && s.step > 0 && w1 >= self.p.w_cross {
            let frac = (self.p.w_cross - self.prev_w1) / (w1 - self.prev_w1);
            self.t_cross = Some(self.prev_t + frac * (s.t - self.prev_t));
        }
        self.prev_w1 = w1;
        self.prev_t = s.t;
        if self.p.rubber_polynomial && s.rubber_deflection.abs() > self.p.fit_range_rad {
            self.left_fit = true;
        }
        self.rainflow.push(s.elastic_torque * self.inv_tr);
    }
}
