//! Per-start-up metrics of SPEC.md sections 5 and 8.4, computed by a streaming observer.
//!
//! The section 5 metrics ([`Metrics`]) belong to the train's main coupling; every train
//! element also gets its own ([`ElementMetrics`]: twists in physical degrees on its own shaft,
//! torques in % of rated, which is the same number referred or physical, and in physical N m),
//! and every ring its peak deflection ([`RingMetrics`]). An element's dynamic torque is taken
//! against the torque it would carry in a rigid train:
//!
//! ```text
//! T_rigid,e = J'_sub,e a_rigid + T_L,sub,e,   a_rigid = (T_m - T_L) / J'_tot
//! ```
//!
//! with `J'_sub,e` and `T_L,sub,e` the referred inertia (rings included) and load beyond `e`;
//! for the paper's train this is section 5's `((J_tot - J_ms) T_m + J_ms T_L) / J_tot`.
//!
//! [`MetricsObserver`] sees every step of an integration and keeps only running extremes,
//! the last turning point, the rainflow residual stack and a few times; it never stores the
//! history, so the same logic fits on a device. Angles are reported in degrees and torques in
//! % of the rated torque `T_r`, under the SPEC.md key names.
//!
//! Decisions where SPEC.md is silent:
//! - `max_pp_deflection_deg` uses interior turning points only (the start from rest and the
//!   pull-in instant are not extrema), the difference of *consecutive* ones. A turning point
//!   passes a hysteresis gate, the extraction of the rainflow count: an extremum counts once
//!   the twist has come back from it by [`PP_GATE_PU`] (3 %) of the rated torque over the
//!   element's linear stiffness, the last one at the window's end. Without a gate the metric
//!   is discontinuous: a ripple of a stiff mode that just reverses a swing's slope splits
//!   the swing in two, and over a population of samples no step converges it
//!   (`general-integrally-geared`'s meshes: a reversal of 5e-5 of the twist moved a
//!   peak-to-peak twist by 7 %; Newmark at 0.0625 ms against 7.8 us, 1,000 samples: 9 %).
//!   A gate only moves the discontinuity to reversals of its own depth, which the train's
//!   resolved modes make more rarely the deeper it lies (measured on that preset at 0.125
//!   ms, against the fine reference: 0.1 % of `T_r` still 2.9 % off on 100 samples, 1 % 4.9 %
//!   on 300, 3 % within 0.1 % on all 1,000). A swing that turns back by less than 3 % of
//!   the rated torque is one swing to a coupling's or a shaft's sizing; the paper's trains
//!   have no such reversal (their values are unchanged).
//! - `rainflow_cycles` counts full cycles as 1 and half cycles as 1/2; reversals closer than
//!   [`RAINFLOW_GATE_PU`] (0.1 % of `T_r`) are merged. Such ranges are numerical, not physical,
//!   and with `m = 6` their damage is below 1e-18 of a 1 p.u. cycle.
//! - Times of first/last threshold crossing are the step times (no interpolation);
//!   `t_pullin_s` and `t_cross_s` are interpolated linearly in the motor speed.
//! - `transient_duration_s` is the main coupling's; `left_fit_range` is set when any
//!   polynomial rubber of the train leaves its fit range.
//! - Rainflow counting (and damage) runs on the main coupling always (its S-N curve is
//!   `[fatigue]`) and on every other element that has an S-N curve of its own or a
//!   vibratory rating (`T_KW`: then only cycles are counted, no damage).
//! - The steady torque at synchronism ([`steady_torques`]) is the load beyond the element at
//!   synchronous speed: the torque API 671's service factor multiplies. It is taken from
//!   the parameters, not the integration, so every backend reports the same value.

pub mod catalog;
pub mod rainflow;

use crate::model::params::{SolverParams, MAX_EVENTS, MAX_NODES};
use crate::model::{Real, DEG_PER_RAD};
use crate::solver::{
    each_node, first_crossing, turning_point, Hermite, RunInfo, StepState, UNROLL_NODES,
};
use rainflow::Rainflow;
use serde::Serialize;

/// Hysteresis gate of the rainflow reversal extraction [p.u. torque].
pub const RAINFLOW_GATE_PU: f64 = 1e-3;

/// Hysteresis gate of the peak-to-peak twists' turning points [p.u. torque]: an element's
/// twist turns once it has come back by `PP_GATE_PU T_r / K'` (`K'` its referred linear
/// stiffness), the twist 3 % of the rated torque makes (module docs, "Decisions").
pub const PP_GATE_PU: f64 = 3e-2;

/// The SPEC.md section 5 metrics of one start-up, for the main coupling (JSON keys and
/// Parquet columns).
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
    /// Largest ring deflection on the motor side of the main coupling [deg] (null: no ring).
    pub max_absorber_deflection_deg_motor: Option<f64>,
    /// Largest ring deflection on the far side of the main coupling [deg] (null: no ring).
    pub max_absorber_deflection_deg_compressor: Option<f64>,
    /// Rainflow cycles of `T_s/T_r` (half cycles count 1/2).
    pub rainflow_cycles: f64,
    /// Miner damage per start.
    pub fatigue_damage: f64,
    /// `1/D` (null when `D = 0`).
    pub safe_starts: Option<f64>,
    /// Whether a non-linear rubber left the 2 deg fit range.
    pub left_fit_range: bool,
    /// Largest air-gap torque `|T_e|` [% T_r] (a motor modelled by its windings; absent
    /// for the curves model).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_airgap_torque_pct: Option<f64>,
    /// Largest stator phase current over the rated peak phase current [p.u.] (windings).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_stator_current_pu: Option<f64>,
    /// Smallest terminal voltage over the rated peak phase voltage [p.u.] (windings).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_terminal_voltage_pu: Option<f64>,
    /// A train on a drive (`[drive]`, a study's sample): the smallest API 617 separation of
    /// any mode from any of the drive's components over the operating range [%] (0 where a
    /// line crosses a mode in the range; `analysis::steady::range`). Absent without a drive
    /// and outside a study.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drive_min_margin_pct: Option<f64>,
    /// ... and the number of its crossings in the operating range.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drive_crossings_in_range: Option<f64>,
}

/// The SPEC.md section 8.4 metrics of one train element.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ElementMetrics {
    /// Largest difference of consecutive turning points of the physical twist [deg].
    pub max_pp_twist_deg: f64,
    /// Largest absolute physical twist [deg].
    pub max_abs_twist_deg: f64,
    /// Largest total torque [% T_r].
    pub max_torque_pct: f64,
    /// Largest elastic torque [% T_r].
    pub max_elastic_torque_pct: f64,
    /// Largest elastic torque less the rigid-train torque [% T_r].
    pub max_dynamic_torque_pct: f64,
    /// Largest total torque on the element's own shaft [N m].
    pub max_torque_nm: f64,
    /// Steady torque at synchronism on the element's own shaft [N m]: the load beyond it at
    /// synchronous speed (no acceleration), the torque a service factor applies to.
    pub steady_torque_nm: f64,
    /// Rainflow cycles of the elastic torque (elements with an S-N curve).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rainflow_cycles: Option<f64>,
    /// Miner damage per start (elements with an S-N curve).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fatigue_damage: Option<f64>,
    /// Largest rainflow amplitude of the elastic torque on the element's own shaft [N m]
    /// (elements with a rainflow count: the main coupling, an S-N curve or a vibratory
    /// rating).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_cycle_amplitude_nm: Option<f64>,
    /// Rainflow cycles (half cycles 1/2) with an amplitude above the vibratory rating `T_KW`
    /// (elements with one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vibratory_cycles: Option<f64>,
    /// Their share of the element's rainflow cycles (0 when none counted).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vibratory_share: Option<f64>,
    /// A train on a drive (a study's sample): the worst steady vibratory torque over the
    /// operating range, the components summed in phase, on the element's own shaft [N m
    /// amplitude] (`analysis::steady::range`). Absent without a drive and outside a study.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steady_vibratory_torque_nm: Option<f64>,
    /// ... and the motor speed where it is worst [rpm].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steady_vibratory_speed_rpm: Option<f64>,
}

/// The SPEC.md section 8.4 metric of one ring.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RingMetrics {
    /// Largest absolute physical deflection [deg].
    pub max_deflection_deg: f64,
}

/// Every metric of one start-up.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AllMetrics {
    /// The main coupling's SPEC.md section 5 metrics.
    pub metrics: Metrics,
    /// Per train element, in element order.
    pub elements: Vec<ElementMetrics>,
    /// Per ring, in ring order.
    pub rings: Vec<RingMetrics>,
    /// Per event (time order), per train element (element order): the largest total torque
    /// on the element's own shaft in the event's window [N m] (SPEC.md 9.5).
    pub events: Vec<Vec<f64>>,
}

/// Running extremes of one element (referred SI units).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ElementAcc {
    /// Largest consecutive turning-point difference of the referred twist [rad].
    pub max_pp_rad: f64,
    /// Largest absolute referred twist [rad].
    pub max_abs_rad: f64,
    /// Largest referred total torque [N m].
    pub max_torque_nm: f64,
    /// Largest referred elastic torque [N m].
    pub max_elastic_nm: f64,
    /// Largest referred dynamic torque [N m].
    pub max_dynamic_nm: f64,
}

/// The raw accumulators of one start-up in referred SI units, from any backend (the CPU
/// observer or a device's final state), before conversion to the reported units.
#[derive(Clone, Debug, PartialEq)]
pub struct Accumulated {
    /// Per train element (element order).
    pub elements: Vec<ElementAcc>,
    /// Largest referred ring deflections [rad] (ring order).
    pub max_ring_rad: Vec<f64>,
    /// First instant at or above the transient threshold [s].
    pub first_transient_s: Option<f64>,
    /// Last instant at or above the transient threshold [s].
    pub last_transient_s: Option<f64>,
    /// Crossing time [s].
    pub t_cross_s: Option<f64>,
    /// Pull-in time [s].
    pub t_pullin_s: Option<f64>,
    /// Whether a rubber left the fit range.
    pub left_fit_range: bool,
    /// Per S-N slot (closed history; slot 0 the main coupling).
    pub fatigue: Vec<SlotAcc>,
    /// A motor modelled by its windings: its electrical extremes.
    pub electrical: Option<ElectricalAcc>,
}

/// The electrical extremes of a run whose motor is modelled by its windings (SPEC.md 9.5).
#[derive(Clone, Debug, PartialEq)]
pub struct ElectricalAcc {
    /// Largest `|T_e|` [N m].
    pub max_airgap_nm: f64,
    /// Largest stator phase current [A].
    pub max_phase_current_a: f64,
    /// Smallest terminal voltage (space-vector amplitude) [V].
    pub min_terminal_voltage_v: f64,
    /// Per event (time order), per train element (element order): the largest total torque
    /// in the event's window, referred [N m].
    pub event_max_torque_nm: Vec<Vec<f64>>,
}

/// The closed rainflow count of one S-N slot.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SlotAcc {
    /// Cycles (half cycles 1/2).
    pub cycles: f64,
    /// Miner damage.
    pub damage: f64,
    /// Cycles above the vibratory rating.
    pub above: f64,
    /// Largest amplitude [referred p.u.].
    pub max_amplitude: f64,
}

impl SlotAcc {
    /// The totals of a finished counter.
    pub fn of<F: Real>(r: &mut Rainflow<F>) -> Self {
        let (c, d) = r.finish();
        Self {
            cycles: c.f64(),
            damage: d.f64(),
            above: r.cycles_above().f64(),
            max_amplitude: r.max_amplitude().f64(),
        }
    }
}

/// The steady torque at synchronism of the element into each train node, referred [N m]:
/// every node turns at synchronous speed with no acceleration, so an element carries the
/// load beyond it, `sum_j share_j T_L(1) tanh(w_syn / w_tanh)` over its subtree (the
/// integrator's load law at `n = 1`).
pub fn steady_torques<F: Real>(p: &SolverParams<F>) -> [f64; MAX_NODES] {
    let l = p.torque_load.eval_d(F::one()).0.f64()
        * (p.w_syn.f64() / crate::model::params::LOAD_TANH_SPEED).tanh();
    let mut t = [0.0; MAX_NODES];
    for i in (1..p.n_train).rev() {
        t[i] += p.load_share[i].f64() * l;
        let up = p.parent[i];
        if up > 0 {
            t[up] += t[i];
        }
    }
    t
}

impl Accumulated {
    /// Converts to the reported metrics (degrees, % of `T_r`, physical N m) with the layout of
    /// `p`.
    pub fn into_metrics<F: Real>(self, p: &SolverParams<F>) -> AllMetrics {
        let tr = p.rated_torque.f64();
        let pct = |x: f64| x / tr * 100.0;
        let steady = steady_torques(p);
        let el = |e: usize| {
            let i = e + 1;
            let a = &self.elements[e];
            let ratio = p.ratio[i].f64();
            let slot = p.fatigue_slot(i);
            let sn = slot.filter(|&s| p.fatigue[s].has_sn > F::zero());
            let vib = slot.filter(|&s| p.fatigue[s].vibratory_pu > F::zero());
            let f = |s: usize| self.fatigue[s];
            ElementMetrics {
                max_pp_twist_deg: a.max_pp_rad * ratio * DEG_PER_RAD,
                max_abs_twist_deg: a.max_abs_rad * ratio * DEG_PER_RAD,
                max_torque_pct: pct(a.max_torque_nm),
                max_elastic_torque_pct: pct(a.max_elastic_nm),
                max_dynamic_torque_pct: pct(a.max_dynamic_nm),
                max_torque_nm: a.max_torque_nm / ratio,
                steady_torque_nm: steady[i] / ratio,
                rainflow_cycles: sn.map(|s| f(s).cycles),
                fatigue_damage: sn.map(|s| f(s).damage),
                max_cycle_amplitude_nm: slot.map(|s| f(s).max_amplitude * tr / ratio),
                vibratory_cycles: vib.map(|s| f(s).above),
                vibratory_share: vib.map(|s| {
                    let c = f(s);
                    if c.cycles > 0.0 {
                        c.above / c.cycles
                    } else {
                        0.0
                    }
                }),
                steady_vibratory_torque_nm: None,
                steady_vibratory_speed_rpm: None,
            }
        };
        let elements: Vec<ElementMetrics> = p.train_elements().map(|i| el(i - 1)).collect();
        let rings: Vec<RingMetrics> = p
            .ring_nodes()
            .enumerate()
            .map(|(r, i)| RingMetrics {
                max_deflection_deg: self.max_ring_rad[r] * p.ratio[i].f64() * DEG_PER_RAD,
            })
            .collect();
        let side = |far: bool| {
            p.ring_nodes()
                .zip(&rings)
                .filter(|(i, _)| p.far_side[*i] == far)
                .map(|(_, r)| r.max_deflection_deg)
                .reduce(f64::max)
        };
        let main = &elements[p.main - 1];
        let SlotAcc { cycles, damage, .. } = self.fatigue[0];
        let metrics = Metrics {
            max_pp_deflection_deg: main.max_pp_twist_deg,
            max_abs_deflection_deg: main.max_abs_twist_deg,
            max_coupling_torque_pct: main.max_torque_pct,
            max_elastic_torque_pct: main.max_elastic_torque_pct,
            max_dynamic_torque_pct: main.max_dynamic_torque_pct,
            t_pullin_s: self.t_pullin_s,
            reached_pullin: self.t_pullin_s.is_some(),
            t_cross_s: self.t_cross_s,
            transient_duration_s: match (self.first_transient_s, self.last_transient_s) {
                (Some(a), Some(b)) => b - a,
                _ => 0.0,
            },
            max_absorber_deflection_deg_motor: side(false),
            max_absorber_deflection_deg_compressor: side(true),
            rainflow_cycles: cycles,
            fatigue_damage: damage,
            safe_starts: (damage > 0.0).then(|| 1.0 / damage),
            left_fit_range: self.left_fit_range,
            max_airgap_torque_pct: self.electrical.as_ref().map(|e| pct(e.max_airgap_nm)),
            max_stator_current_pu: self
                .electrical
                .as_ref()
                .map(|e| e.max_phase_current_a / p.windings.current_base.f64()),
            min_terminal_voltage_pu: self
                .electrical
                .as_ref()
                .map(|e| e.min_terminal_voltage_v / p.windings.voltage_base.f64()),
            drive_min_margin_pct: None,
            drive_crossings_in_range: None,
        };
        let events = self.electrical.map_or(vec![], |e| {
            e.event_max_torque_nm
                .iter()
                .map(|per| {
                    per.iter()
                        .zip(p.train_elements())
                        .map(|(t, i)| t / p.ratio[i].f64())
                        .collect()
                })
                .collect()
        });
        AllMetrics {
            metrics,
            elements,
            rings,
            events,
        }
    }
}

/// The rigid-train torque of every element (module docs), from the loads of one step:
/// `T_rigid,e = (J'_sub,e / J'_tot) (T_m - T_L) + T_L,sub,e`. Per node the bit mask of the
/// nodes in its subtree (bit `j` for node `j`) is kept, so the load beyond an element is a
/// masked sum: over the loaded nodes (listed once), or over every node where the node count
/// is a small constant and the sum unrolls (an unloaded node's load is zero).
#[derive(Clone, Debug)]
pub struct RigidTorque {
    loaded: Vec<usize>,
    subtree: [u32; MAX_NODES],
}

impl RigidTorque {
    /// The loaded nodes and subtrees of `p`.
    pub fn new<F: Real>(p: &SolverParams<F>) -> Self {
        let loaded: Vec<usize> = (0..p.n_train)
            .filter(|&i| p.load_share[i] > F::zero())
            .collect();
        let mut subtree = [0u32; MAX_NODES];
        for i in (0..p.n_train).rev() {
            subtree[i] |= 1 << i;
            if i > 0 {
                subtree[p.parent[i]] |= subtree[i];
            }
        }
        Self { loaded, subtree }
    }

    /// The load beyond node `i` (its subtree, `i` included; node 0: the whole load) [N m].
    #[inline(always)]
    pub fn load_beyond<F: Real>(&self, s: &StepState<F>, i: usize) -> F {
        self.load_beyond_n::<F, MAX_NODES>(s, i)
    }

    /// [`RigidTorque::load_beyond`] for a run with arrays of `N` nodes.
    #[inline(always)]
    pub fn load_beyond_n<F: Real, const N: usize>(&self, s: &StepState<F, N>, i: usize) -> F {
        let mask = self.subtree[i];
        let mut t = F::zero();
        if N <= UNROLL_NODES {
            each_node!(N, 0, N, fwd, |j| {
                if mask & (1 << j) != 0 {
                    t = t + s.load[j];
                }
            });
        } else {
            for &j in &self.loaded {
                if mask & (1 << j) != 0 {
                    t = t + s.load[j];
                }
            }
        }
        t
    }

    /// `T_rigid` of the element into node `i`, with `sub_inertia_fraction` its
    /// `J'_sub / J'_tot` [N m].
    #[inline(always)]
    pub fn at<F: Real>(&self, s: &StepState<F>, i: usize, sub_inertia_fraction: F) -> F {
        let drive = s.motor_torque - self.load_beyond(s, 0);
        sub_inertia_fraction * drive + self.load_beyond(s, i)
    }
}

/// Streaming turning-point tracker of one signal (consecutive extrema difference). The
/// turning points are found inside the steps (where the rate changes sign, on the step's
/// cubic Hermite interpolant: `solver::turning_point`) and pass a hysteresis gate: an
/// extremum is a turning point once the signal has come back from it by at least the gate
/// ([`PP_GATE_PU`] of the rated torque, as a twist of the element's linear stiffness), the
/// extraction of `metrics::rainflow` (module docs, "Decisions"). The last extremum counts at
/// the window's end.
#[derive(Clone, Copy, Debug)]
pub struct Turns<F> {
    /// The last turning point.
    last_turn: Option<F>,
    /// The extremum not yet confirmed by a return of at least the gate.
    cand: F,
    /// Its kind: 1 a maximum, -1 a minimum, 0 none yet.
    dir: i8,
    max_pp: F,
}

impl<F: Real> Default for Turns<F> {
    fn default() -> Self {
        Self::new()
    }
}

impl<F: Real> Turns<F> {
    /// No extremum yet.
    pub fn new() -> Self {
        Self {
            last_turn: None,
            cand: F::zero(),
            dir: 0,
            max_pp: F::zero(),
        }
    }

    /// An extremum `y` of the signal (a maximum when `is_max`), gated by `gate`.
    #[inline(always)]
    pub fn turn(&mut self, y: F, is_max: bool, gate: F) {
        match self.dir {
            0 => {
                self.cand = y;
                self.dir = if is_max { 1 } else { -1 };
            }
            1 => {
                if y > self.cand {
                    self.cand = y;
                } else if self.cand - y >= gate {
                    self.confirm();
                    self.dir = -1;
                    self.cand = y;
                }
            }
            _ => {
                if y < self.cand {
                    self.cand = y;
                } else if y - self.cand >= gate {
                    self.confirm();
                    self.dir = 1;
                    self.cand = y;
                }
            }
        }
    }

    #[inline(always)]
    fn confirm(&mut self) {
        if let Some(lt) = self.last_turn {
            raise(&mut self.max_pp, (self.cand - lt).abs());
        }
        self.last_turn = Some(self.cand);
    }

    /// The state read back from elsewhere (the GPU's per-element turning-point state): the
    /// last turning point, the pending extremum and its kind (1 a maximum, -1 a minimum, 0
    /// none), the largest difference so far.
    pub fn from_parts(last_turn: Option<F>, cand: F, dir: i8, max_pp: F) -> Self {
        Self {
            last_turn,
            cand,
            dir,
            max_pp,
        }
    }

    /// The largest difference of consecutive turning points, the pending extremum counted.
    pub fn max_pp(&self) -> F {
        match self.last_turn {
            Some(lt) if self.dir != 0 => self.max_pp.max((self.cand - lt).abs()),
            _ => self.max_pp,
        }
    }
}

/// What the observer keeps of the previous step of each node, for the in-step interpolation.
#[derive(Clone, Copy, Debug)]
struct Prev<F> {
    q: F,
    v: F,
    ts: F,
    dts: F,
    tt: F,
    dtt: F,
    dy: F,
    /// The load part of the rigid torque, `T_L,sub - (J'_sub/J'_tot) T_L`.
    lpart: F,
}

impl<F: Real> Prev<F> {
    fn new() -> Self {
        let z = F::zero();
        Self {
            q: z,
            v: z,
            ts: z,
            dts: z,
            tt: z,
            dtt: z,
            dy: z,
            lpart: z,
        }
    }
}

/// Streaming observer computing every metric of one start-up.
#[derive(Clone, Debug)]
pub struct MetricsObserver<F: Real> {
    p: SolverParams<F>,
    inv_tr: F,
    rigid: RigidTorque,
    turns: [Turns<F>; MAX_NODES],
    max_abs: [F; MAX_NODES],
    max_t: [F; MAX_NODES],
    max_ts: [F; MAX_NODES],
    max_dyn: [F; MAX_NODES],
    first_transient: Option<F>,
    last_transient: Option<F>,
    prev: [Prev<F>; MAX_NODES],
    prev_w0: F,
    prev_a0: F,
    prev_tm: F,
    prev_tm_rate: F,
    prev_t: F,
    t_cross: Option<F>,
    left_fit: bool,
    rainflow: Vec<Rainflow<F>>,
    /// Per node, the S-N slot of the element into it (`usize::MAX`: none).
    fatigue_slot: [usize; MAX_NODES],
    /// A motor modelled by its windings: largest `|T_e|` (at step ends and turning points
    /// inside steps), largest phase current, smallest terminal voltage (at step ends).
    max_te: F,
    max_current: F,
    min_voltage: F,
    /// Events with metrics windows: the step's largest element torques, and each event's
    /// largest element torques in its window (referred N m).
    windows: bool,
    step_t: [F; MAX_NODES],
    event_t: [[F; MAX_NODES]; MAX_EVENTS],
}

impl<F: Real> MetricsObserver<F> {
    /// A fresh observer for a run with parameters `p`.
    pub fn new(p: &SolverParams<F>) -> Self {
        let zero = F::zero();
        let rainflow = (0..p.n_fatigue)
            .map(|s| Rainflow::for_slot(F::c(RAINFLOW_GATE_PU), &p.fatigue[s]))
            .collect();
        Self {
            p: *p,
            inv_tr: F::one() / p.rated_torque,
            rigid: RigidTorque::new(p),
            turns: [Turns::new(); MAX_NODES],
            max_abs: [zero; MAX_NODES],
            max_t: [zero; MAX_NODES],
            max_ts: [zero; MAX_NODES],
            max_dyn: [zero; MAX_NODES],
            first_transient: None,
            last_transient: None,
            prev: [Prev::new(); MAX_NODES],
            prev_w0: zero,
            prev_a0: zero,
            prev_tm: zero,
            prev_tm_rate: zero,
            prev_t: zero,
            t_cross: None,
            left_fit: false,
            rainflow,
            fatigue_slot: std::array::from_fn(|i| p.fatigue_slot(i).unwrap_or(usize::MAX)),
            max_te: zero,
            max_current: zero,
            min_voltage: F::infinity(),
            windows: p.has_windings && p.windings.n_events > 0,
            step_t: [zero; MAX_NODES],
            event_t: [[zero; MAX_NODES]; MAX_EVENTS],
        }
    }

    /// The raw accumulators of the finished run.
    pub fn accumulated(mut self, info: &RunInfo<F>) -> Accumulated {
        let p = &self.p;
        Accumulated {
            elements: p
                .train_elements()
                .map(|i| ElementAcc {
                    max_pp_rad: self.turns[i].max_pp().f64(),
                    max_abs_rad: self.max_abs[i].f64(),
                    max_torque_nm: self.max_t[i].f64(),
                    max_elastic_nm: self.max_ts[i].f64(),
                    max_dynamic_nm: self.max_dyn[i].f64(),
                })
                .collect(),
            max_ring_rad: p.ring_nodes().map(|i| self.max_abs[i].f64()).collect(),
            first_transient_s: self.first_transient.map(|t| t.f64()),
            last_transient_s: self.last_transient.map(|t| t.f64()),
            t_cross_s: self.t_cross.map(|t| t.f64()),
            t_pullin_s: info.t_pullin.map(|t| t.f64()),
            left_fit_range: self.left_fit,
            fatigue: self.rainflow.iter_mut().map(SlotAcc::of).collect(),
            electrical: p.has_windings.then(|| ElectricalAcc {
                max_airgap_nm: self.max_te.f64(),
                max_phase_current_a: self.max_current.f64(),
                min_terminal_voltage_v: self.min_voltage.f64(),
                event_max_torque_nm: (0..p.windings.n_events)
                    .map(|e| {
                        p.train_elements()
                            .map(|i| self.event_t[e][i].f64())
                            .collect()
                    })
                    .collect(),
            }),
        }
    }

    /// The metrics of the finished run.
    pub fn finish(self, info: &RunInfo<F>) -> AllMetrics {
        let p = self.p;
        self.accumulated(info).into_metrics(&p)
    }
}

impl<F: Real> MetricsObserver<F> {
    /// One step, with the per-node loops unrolled for arrays of `N` nodes.
    ///
    /// Every extreme is taken at the step's end and, where the quantity turns inside the
    /// step, at its turning point on the step's cubic Hermite interpolant (module docs): the
    /// twist from its rate, the elastic torque from `k_s q'` (at the twist's turning point:
    /// `T_s` is monotone in the twist), the total torque from `k_s q' + C q''`, the dynamic
    /// torque from `k_s q'` less the rigid torque's rate (`dT_m/dt` at each end, the load part
    /// as the step's chord).
    #[inline(always)]
    fn step<const N: usize>(&mut self, s: &StepState<F, N>) {
        let p = &self.p;
        let first = s.step == 0;
        let dt = s.dt;
        let t0 = self.prev_t;
        let thr = p.transient_threshold;
        // a_rigid J'_tot = T_m - T_L.
        let load_tot = self.rigid.load_beyond_n::<F, N>(s, 0);
        // Every node index below is a constant once unrolled (`each_node`), so an inlined
        // observer reads the state from registers.
        each_node!(N, 1, p.n_train, fwd, |i| {
            let pr = self.prev[i];
            let q = s.twist[i];
            let v = s.twist_rate[i];
            let ts = s.elastic_torque[i];
            let dts = s.elastic_stiffness[i] * v;
            let tt = s.torque[i];
            let dtt = dts + s.damping[i] * s.twist_acc[i] + s.damping_rate[i] * v;
            let frac = p.sub_inertia_fraction[i];
            let lpart = self.rigid.load_beyond_n::<F, N>(s, i) - frac * load_tot;
            let dy = ts - (frac * s.motor_torque + lpart);
            let slot = self.fatigue_slot[i];
            let mut dyn_peak = None;
            if !first {
                if let Some((sx, qx)) = turning_point(pr.q, q, pr.v * dt, v * dt) {
                    let gate = F::c(PP_GATE_PU) * p.rated_torque / p.stiffness[i];
                    self.turns[i].turn(qx, pr.v > F::zero(), gate);
                    raise(&mut self.max_abs[i], qx.abs());
                    let tsx = Hermite::new(pr.ts, ts, pr.dts * dt, dts * dt).at(sx);
                    raise(&mut self.max_ts[i], tsx.abs());
                    if slot != usize::MAX {
                        self.rainflow[slot].push(tsx * self.inv_tr);
                    }
                }
                if let Some((_, tx)) = turning_point(pr.tt, tt, pr.dtt * dt, dtt * dt) {
                    raise(&mut self.max_t[i], tx.abs());
                    if self.windows {
                        raise(&mut self.step_t[i], tx.abs());
                    }
                }
                let chord = lpart - pr.lpart;
                let d0 = (pr.dts - frac * self.prev_tm_rate) * dt - chord;
                let d1 = (dts - frac * s.motor_torque_rate) * dt - chord;
                if let Some((sx, yx)) = turning_point(pr.dy, dy, d0, d1) {
                    raise(&mut self.max_dyn[i], yx.abs());
                    dyn_peak = Some((sx, yx.abs()));
                }
            }
            raise(&mut self.max_abs[i], q.abs());
            raise(&mut self.max_t[i], tt.abs());
            if self.windows {
                raise(&mut self.step_t[i], tt.abs());
            }
            raise(&mut self.max_ts[i], ts.abs());
            raise(&mut self.max_dyn[i], dy.abs());
            if slot != usize::MAX {
                self.rainflow[slot].push(ts * self.inv_tr);
            }
            if i == p.main {
                // The transient window: threshold crossings inside the step, linear in
                // |dynamic torque| between the step's ends, or at its interior peak.
                let (y0, y1) = (pr.dy.abs(), dy.abs());
                let mut hit = |t: F| {
                    if self.first_transient.is_none() {
                        self.first_transient = Some(t);
                    }
                    self.last_transient = Some(t);
                };
                if first {
                    if y1 >= thr {
                        hit(s.t);
                    }
                } else if y0 < thr && y1 >= thr {
                    hit(t0 + dt * (thr - y0) / (y1 - y0));
                    hit(s.t);
                } else if y0 >= thr && y1 >= thr {
                    hit(s.t);
                } else if y0 >= thr && y1 < thr {
                    hit(t0 + dt * (y0 - thr) / (y0 - y1));
                } else if let Some((sx, yx)) = dyn_peak {
                    if yx >= thr {
                        hit(t0 + sx * dt);
                    }
                }
            }
            self.prev[i] = Prev {
                q,
                v,
                ts,
                dts,
                tt,
                dtt,
                dy,
                lpart,
            };
        });
        each_node!(N, p.n_train, p.n_nodes, fwd, |i| {
            let q = s.twist[i];
            let v = s.twist_rate[i];
            if !first {
                let pr = &self.prev[i];
                if let Some((_, qx)) = turning_point(pr.q, q, pr.v * dt, v * dt) {
                    raise(&mut self.max_abs[i], qx.abs());
                }
            }
            raise(&mut self.max_abs[i], q.abs());
            self.prev[i].q = q;
            self.prev[i].v = v;
        });
        let w0 = s.w[0];
        let a0 = s.twist_acc[0];
        if self.t_cross.is_none() && !first {
            if let Some(sc) =
                first_crossing(self.prev_w0, w0, self.prev_a0 * dt, a0 * dt, p.w_cross)
            {
                self.t_cross = Some(t0 + sc * dt);
            }
        }
        self.prev_w0 = w0;
        self.prev_a0 = a0;
        if self.windows {
            // Each event's window takes the step's largest element torques when the step
            // ends inside it.
            let w = &p.windings;
            for e in 0..w.n_events {
                if s.t >= w.event_from[e] && s.t <= w.event_to[e] {
                    for i in p.train_elements() {
                        raise(&mut self.event_t[e][i], self.step_t[i]);
                    }
                }
            }
            self.step_t = [F::zero(); MAX_NODES];
        }
        if p.has_windings {
            // `T_e` at its turning point inside the step, on the step's Hermite interpolant
            // from its values and rates at both ends, as the element torques are.
            let (tm, dtm) = (s.motor_torque, s.motor_torque_rate);
            if !first {
                let (d0, d1) = (self.prev_tm_rate * dt, dtm * dt);
                if let Some((_, tx)) = turning_point(self.prev_tm, tm, d0, d1) {
                    raise(&mut self.max_te, tx.abs());
                }
            }
            raise(&mut self.max_te, tm.abs());
            for k in 0..3 {
                raise(&mut self.max_current, s.phase_current[k].abs());
            }
            if s.terminal_voltage < self.min_voltage {
                self.min_voltage = s.terminal_voltage;
            }
        }
        self.prev_tm = s.motor_torque;
        self.prev_tm_rate = s.motor_torque_rate;
        self.prev_t = s.t;
        for c in 0..p.n_couplings {
            if p.couplings[c].polynomial && s.rubber_deflection[c].abs() > p.fit_range_rad {
                self.left_fit = true;
            }
        }
    }
}

/// `*m = max(*m, x)` for a running maximum that starts at zero: a NaN `x` leaves it as it is,
/// as `F::max` does, in one compare (without `max`'s NaN handling of `*m`, which is never NaN).
#[inline(always)]
fn raise<F: Real>(m: &mut F, x: F) {
    if x > *m {
        *m = x;
    }
}

impl<F: Real> crate::solver::Observer<F> for MetricsObserver<F> {
    #[inline(always)]
    fn observe(&mut self, s: &StepState<F>) {
        self.step::<MAX_NODES>(s);
    }

    #[inline(always)]
    fn observe_n<const N: usize>(&mut self, s: &StepState<F, N>) {
        self.step::<N>(s);
    }
}
