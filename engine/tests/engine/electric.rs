//! A motor modelled by its windings in the train's step (SPEC.md 9.4): the engine's step, with
//! the fluxes eliminated onto the motor node's row, against the same discrete equations
//! solved here by a different algorithm: absolute node angles instead of twists, the supply's
//! angle recomputed from the motor's angle each step, and one dense Newton on every unknown
//! at once (fluxes and accelerations) with a finite-difference Jacobian, to 1e-10. Both solve
//! the trapezoidal rule for the fluxes and Newmark's average acceleration for the train, so
//! they agree to Newton's tolerance (the engine's is set to 1e-12 here), not to the
//! discretisation error; the tolerances below (1e-8 of each signal's peak) leave room for
//! the engine's tolerance accumulated over the run.
//!
//! Also here: the batched lanes against the scalar step (bit for bit, as for every preset),
//! `f32` against `f64`, and the refusals of this stage.

use nalgebra::{DMatrix, DVector};
use std::f64::consts::{PI, TAU};
use torsim_engine::model::machine::{EventKind, FieldExcitation, Windings};
use torsim_engine::model::SolverParams;
use torsim_engine::scenario::Scenario;
use torsim_engine::solver::{batch, integrate, Observer, StepState};

/// A 2-pole 6.6 kV double-cage induction motor driving a pump through a damped shaft, behind
/// a source impedance (illustrative values).
const INDUCTION: &str = r#"
name = "induction-train"
[motor]
model = "induction"
rotor = "double_cage"
rated_power_w = 2.0e6
poles = 2
line_frequency_hz = 50.0
rated_apparent_power_va = 2.3e6
rated_voltage_v = 6600.0
stator_resistance_ohm = 0.11
stator_leakage_h = 0.0068
magnetising_h = 0.30
rotor_resistance_ohm = 0.75
rotor_leakage_h = 0.0035
rotor2_resistance_ohm = 0.09
rotor2_leakage_h = 0.0150
load_torque_scale = 0.0

[supply]
short_circuit_mva = 60.0
x_over_r = 10.0
switch_on_angle_deg = -50.0

[simulation]
dt_s = 1e-4
t_end_s = 0.6
newton_tolerance = 1e-12

[[train.node]]
name = "motor"
inertia_kgm2 = 40.0
[[train.node]]
name = "pump"
inertia_kgm2 = 30.0
load_share = 1.0
[[train.element]]
name = "shaft"
from = "motor"
to = "pump"
kind = "shaft"
stiffness_nm_per_rad = 2.0e6
damping_nms_per_rad = 800.0
"#;

/// A 4-pole salient-pole synchronous motor (standard parameters, classical conversion) on a
/// light train, so that it reaches the field's apply speed within a short run.
const SYNCHRONOUS: &str = r#"
name = "synchronous-train"
[motor]
model = "synchronous"
rated_power_w = 2.237e6
poles = 4
line_frequency_hz = 50.0
rated_apparent_power_va = 2.6e6
rated_voltage_v = 6600.0
x_d = 1.8
x_q = 1.2
x_l = 0.12
x_d_t = 0.3
x_d_st = 0.2
x_q_st = 0.22
T_d0_t_s = 5.0
T_d0_st_s = 0.03
T_q0_st_s = 0.05
r_s = 0.005
field_current_pu = 1.2
load_torque_scale = 0.0

[simulation]
dt_s = 2e-4
t_end_s = 4.2
newton_tolerance = 1e-12

[[train.node]]
name = "motor"
inertia_kgm2 = 12.0
[[train.node]]
name = "compressor"
inertia_kgm2 = 8.0
load_share = 1.0
[[train.element]]
name = "shaft"
from = "motor"
to = "compressor"
kind = "shaft"
stiffness_nm_per_rad = 1.5e6
damping_nms_per_rad = 600.0
"#;

/// The induction train with lighter inertias (at speed in about a second) through a voltage
/// dip with a phase jump, a bus transfer (an interruption) and a bolted three-phase fault
/// that leaves it disconnected.
const INDUCTION_EVENTS: &str = r#"
name = "induction-events"
[motor]
model = "induction"
rotor = "double_cage"
rated_power_w = 2.0e6
poles = 2
line_frequency_hz = 50.0
rated_apparent_power_va = 2.3e6
rated_voltage_v = 6600.0
stator_resistance_ohm = 0.11
stator_leakage_h = 0.0068
magnetising_h = 0.30
rotor_resistance_ohm = 0.75
rotor_leakage_h = 0.0035
rotor2_resistance_ohm = 0.09
rotor2_leakage_h = 0.0150
load_torque_scale = 0.0

[supply]
short_circuit_mva = 60.0
x_over_r = 10.0

[[event]]
name = "dip"
kind = "voltage_dip"
t_s = 1.2
duration_s = 0.1
retained = 0.3
phase_jump_deg = 20.0

[[event]]
name = "transfer"
kind = "interruption"
t_s = 1.6
duration_s = 0.12

[[event]]
name = "fault"
kind = "short_circuit"
t_s = 2.2
duration_s = 0.08

[simulation]
dt_s = 1e-4
t_end_s = 2.6
newton_tolerance = 1e-12

[[train.node]]
name = "motor"
inertia_kgm2 = 12.0
[[train.node]]
name = "pump"
inertia_kgm2 = 10.0
load_share = 1.0
[[train.element]]
name = "shaft"
from = "motor"
to = "pump"
kind = "shaft"
stiffness_nm_per_rad = 2.0e6
damping_nms_per_rad = 800.0
"#;

/// The synchronous train with its field applied by an event, then a bolted three-phase fault
/// cleared with the motor supplied again.
const SYNCHRONOUS_EVENTS: &str = r#"
name = "synchronous-events"
[motor]
model = "synchronous"
rated_power_w = 2.237e6
poles = 4
line_frequency_hz = 50.0
rated_apparent_power_va = 2.6e6
rated_voltage_v = 6600.0
x_d = 1.8
x_q = 1.2
x_l = 0.12
x_d_t = 0.3
x_d_st = 0.2
x_q_st = 0.22
T_d0_t_s = 5.0
T_d0_st_s = 0.03
T_q0_st_s = 0.05
r_s = 0.005
field_current_pu = 1.2
load_torque_scale = 0.0

[supply]
resistance_ohm = 0.05
inductance_h = 0.002
switch_on_angle_deg = 30.0

[[event]]
name = "excite"
kind = "field_apply"
t_s = 0.35

[[event]]
name = "fault"
kind = "short_circuit"
t_s = 1.4
duration_s = 0.1
reconnect = true
window_s = 0.5

[simulation]
dt_s = 2e-4
t_end_s = 2.4
newton_tolerance = 1e-12

[[train.node]]
name = "motor"
inertia_kgm2 = 12.0
[[train.node]]
name = "compressor"
inertia_kgm2 = 8.0
load_share = 1.0
[[train.element]]
name = "shaft"
from = "motor"
to = "compressor"
kind = "shaft"
stiffness_nm_per_rad = 1.5e6
damping_nms_per_rad = 600.0
"#;

fn train(text: &str) -> torsim_engine::model::Train {
    Scenario::from_toml_str(text, "test")
        .unwrap()
        .resolve()
        .unwrap()
}

/// Per accepted step: time, air-gap torque, shaft torque, motor speed, phase a's current,
/// terminal voltage.
#[derive(Default)]
struct Rec(Vec<[f64; 6]>);

impl Observer<f64> for Rec {
    fn observe(&mut self, s: &StepState<f64>) {
        self.0.push([
            s.t,
            s.motor_torque,
            s.torque[1],
            s.w[0],
            s.phase_current[0],
            s.terminal_voltage,
        ]);
    }
}

/// The stator's connection in the reference (SPEC.md 9.3).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Mode {
    /// From the source at `scale` of its voltage, phase shifted by `jump` [rad].
    Supplied { scale: f64, jump: f64 },
    /// A star-delta starter's star stage, from the source at `scale` and `jump`: written here
    /// from the windings' connection (module docs of the star stage below).
    Star { scale: f64, jump: f64 },
    /// The terminals shorted.
    Shorted,
    /// A fault fed by the source: three-phase through `r_f` per phase, or (`bc`) between
    /// lines b and c through `r_f`.
    Fault { bc: bool, r_f: f64 },
    /// No stator current.
    Open,
}

/// What happens at a switching: the stator's new connection, or the field applied.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Switch {
    Stator(Mode),
    Field,
    /// The star stage ends (a star-delta change starts).
    EndStar,
}

/// The switchings of the scenario's events, written here from SPEC.md 9.3 and the decisions
/// of `scenario::windings::events`: a dip at its retained voltage and phase jump, then back;
/// a short circuit, then open or (reconnect) supplied; an interruption open, then supplied;
/// a field application.
fn switchings(w: &Windings) -> Vec<(f64, Switch)> {
    let delta_from = w
        .events
        .iter()
        .find(|e| e.kind == EventKind::StarDelta)
        .map_or(f64::NEG_INFINITY, |e| e.t_s);
    let supplied = |t: f64, scale: f64, jump: f64| {
        if t < delta_from {
            Mode::Star { scale, jump }
        } else {
            Mode::Supplied { scale, jump }
        }
    };
    let mut out = vec![];
    for e in &w.events {
        let end = e.t_s + e.duration_s;
        let full = Switch::Stator(supplied(e.t_s, 1.0, 0.0));
        match e.kind {
            EventKind::StarDelta => {
                out.push((e.t_s, Switch::EndStar));
                out.push((e.t_s, Switch::Stator(Mode::Open)));
                out.push((end, Switch::Stator(supplied(end, 1.0, 0.0))));
            }
            EventKind::VoltageDip {
                retained,
                phase_jump_rad,
            } => {
                let dip = supplied(e.t_s, retained, phase_jump_rad);
                out.push((e.t_s, Switch::Stator(dip)));
                out.push((end, full));
            }
            EventKind::ShortCircuit {
                reconnect,
                line_to_line,
                resistance_ohm,
            } => {
                let fault = if line_to_line || resistance_ohm > 0.0 {
                    Mode::Fault {
                        bc: line_to_line,
                        r_f: resistance_ohm,
                    }
                } else {
                    Mode::Shorted
                };
                out.push((e.t_s, Switch::Stator(fault)));
                out.push((
                    end,
                    if reconnect {
                        full
                    } else {
                        Switch::Stator(Mode::Open)
                    },
                ));
            }
            EventKind::Interruption => {
                out.push((e.t_s, Switch::Stator(Mode::Open)));
                out.push((end, full));
            }
            EventKind::FieldApply => out.push((e.t_s, Switch::Field)),
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// The reference: the windings and two inertias joined by a damped shaft, in absolute
/// coordinates, stepped by one dense Newton on `[psi_1, a_0, a_1]`.
struct Reference {
    /// The circuit with the source impedance in the stator (supplied), with a third of it
    /// (in star), and without it.
    l_src: DMatrix<f64>,
    l_star: DMatrix<f64>,
    l_mach: DMatrix<f64>,
    r_src_circ: DVector<f64>,
    r_star: DVector<f64>,
    r_mach: DVector<f64>,
    nd: usize,
    pp: f64,
    vb: f64,
    we: f64,
    j: [f64; 2],
    k: f64,
    c: f64,
    src_r: f64,
    src_l: f64,
    /// Field: (apply speed, or none with a field_apply event; own resistance; voltage once
    /// applied).
    field: Option<(Option<f64>, f64, f64)>,
    field_on: bool,
    v_f: f64,
    mode: Mode,
    /// The windings in star (until a star-delta change): line current and terminal voltage
    /// are the star's, whatever the connection.
    stage_star: bool,
    switches: Vec<(f64, Switch)>,
    next: usize,
    // State.
    psi: DVector<f64>,
    phi: [f64; 2],
    w: [f64; 2],
    a: [f64; 2],
    /// The motor's speed and acceleration at the last step's start.
    w0_prev: f64,
    a0_prev: f64,
    delta: f64,
    /// The supply's angle at `t = 0` and the steps taken: `delta = delta_0 + w_e k dt - p
    /// phi_0`, recomputed from the motor's angle each step (not accumulated).
    delta0: f64,
    steps: u32,
    t: f64,
    /// The source's currents in alpha and beta (phase a's axis and 90 deg ahead), integrated
    /// with a fault fed through a resistance.
    js: [f64; 2],
}

impl Reference {
    fn new(w: &Windings, j: [f64; 2], k: f64, c: f64) -> Self {
        let src = w.supply.with_source(&w.circuit);
        let by_event = w.events.iter().any(|e| e.kind == EventKind::FieldApply);
        let field = src.d.field.map(|f| {
            let v = match w.excitation {
                FieldExcitation::CurrentPu(x) => {
                    f.resistance_ohm * w.circuit.no_load_field_current(x)
                }
                FieldExcitation::Voltage(v) => v,
            };
            let speed = w.field_apply_speed_pu * src.bases.synchronous_speed();
            ((!by_event).then_some(speed), f.resistance_ohm, v)
        });
        // The star stage: each winding on the source's phase voltage, carrying the line
        // current. In the machine's frame of its running delta (winding voltage over
        // sqrt(3) e^(j30), winding current times sqrt(3) e^(-j30)): the source at 1/sqrt(3),
        // 30 deg behind, through a third of its impedance.
        let mut third = w.supply;
        third.resistance_ohm /= 3.0;
        third.inductance_h /= 3.0;
        let star = third.with_source(&w.circuit);
        let star_delta = w.events.iter().any(|e| e.kind == EventKind::StarDelta);
        Self {
            l_src: src.inductance(),
            l_star: star.inductance(),
            l_mach: w.circuit.inductance(),
            r_src_circ: src.resistances(w.run_up_field_factor()),
            r_star: star.resistances(w.run_up_field_factor()),
            r_mach: w.circuit.resistances(w.run_up_field_factor()),
            nd: src.d.size(),
            pp: f64::from(src.bases.pole_pairs),
            vb: w.supply.peak_phase_voltage(),
            we: w.supply.omega(),
            j,
            k,
            c,
            src_r: w.supply.resistance_ohm,
            src_l: w.supply.inductance_h,
            field,
            field_on: false,
            v_f: 0.0,
            stage_star: star_delta,
            mode: if star_delta {
                Mode::Star {
                    scale: 1.0,
                    jump: 0.0,
                }
            } else {
                Mode::Supplied {
                    scale: 1.0,
                    jump: 0.0,
                }
            },
            switches: switchings(w),
            next: 0,
            psi: DVector::zeros(src.states()),
            phi: [0.0; 2],
            w: [0.0; 2],
            a: [0.0; 2],
            w0_prev: 0.0,
            a0_prev: 0.0,
            delta: w.supply.switch_on_angle_rad,
            delta0: w.supply.switch_on_angle_rad,
            steps: 0,
            t: 0.0,
            js: [0.0; 2],
        }
    }

    /// The inductance matrix and resistances of the connection `m`.
    fn circuit(&self, m: Mode) -> (&DMatrix<f64>, DVector<f64>) {
        let (l, mut r) = match m {
            Mode::Supplied { .. } => (&self.l_src, self.r_src_circ.clone()),
            Mode::Star { .. } => (&self.l_star, self.r_star.clone()),
            _ => (&self.l_mach, self.r_mach.clone()),
        };
        if let (Some((_, r_f, _)), true) = (self.field, self.field_on) {
            r[1] = r_f;
        }
        (l, r)
    }

    /// The source voltage (d, q) in the rotor's frame for the connection `m`.
    fn source(&self, m: Mode, delta: f64) -> (f64, f64) {
        match m {
            Mode::Supplied { scale, jump } => {
                let v = self.vb * scale;
                (v * (delta + jump).cos(), v * (delta + jump).sin())
            }
            Mode::Star { scale, jump } => {
                let v = self.vb * scale / 3f64.sqrt();
                let a = delta + jump - PI / 6.0;
                (v * a.cos(), v * a.sin())
            }
            _ => (0.0, 0.0),
        }
    }

    fn f(&self, psi: &DVector<f64>, w: f64, delta: f64) -> DVector<f64> {
        let (l, r) = self.circuit(self.mode);
        let i = l.clone().try_inverse().unwrap() * psi;
        let mut d = -i.component_mul(&r);
        let wr = self.pp * w;
        let (vd, vq) = self.source(self.mode, delta);
        d[0] += vd + wr * psi[self.nd];
        d[self.nd] += vq - wr * psi[0];
        if self.field.is_some() {
            d[1] += self.v_f;
        }
        d
    }

    fn currents(&self, psi: &DVector<f64>) -> DVector<f64> {
        self.circuit(self.mode).0.clone().try_inverse().unwrap() * psi
    }

    fn torque(&self, psi: &DVector<f64>) -> f64 {
        let i = self.currents(psi);
        1.5 * self.pp * (psi[0] * i[self.nd] - psi[self.nd] * i[0])
    }

    /// The residual of the step of `dt` at `z = [psi_1, a_0, a_1]`: the trapezoidal rule on
    /// the fluxes (an open stator's rows: its current zero), Newmark on the two inertias.
    fn residual(&self, dt: f64, z: &DVector<f64>) -> DVector<f64> {
        let n = self.psi.len();
        let h = 0.5 * dt;
        let psi1 = z.rows(0, n).into_owned();
        let a1 = [z[n], z[n + 1]];
        let js1 = [z[n + 2], z[n + 3]];
        let w1: [f64; 2] = std::array::from_fn(|k| self.w[k] + h * (self.a[k] + a1[k]));
        let phi1: [f64; 2] = std::array::from_fn(|k| {
            self.phi[k] + dt * self.w[k] + 0.25 * dt * dt * (self.a[k] + a1[k])
        });
        let delta1 = self.delta + self.we * dt - self.pp * (phi1[0] - self.phi[0]);
        let f0 = self.f(&self.psi, self.w[0], self.delta);
        let f1 = self.f(&psi1, w1[0], delta1);
        let mut r_psi = &psi1 - &self.psi - (f0 + f1) * h;
        if self.mode == Mode::Open {
            let i = self.currents(&psi1);
            r_psi[0] = i[0];
            r_psi[self.nd] = i[self.nd];
        }
        // The source's currents are held unless a fault is fed.
        let mut r_j = [js1[0] - self.js[0], js1[1] - self.js[1]];
        if let Mode::Fault { bc, r_f } = self.mode {
            let t1 = self.t + dt;
            let (rows, rj) = self.fault_rows(dt, (&psi1, phi1[0], t1), js1, (bc, r_f));
            r_psi[0] = rows[0];
            r_psi[self.nd] = rows[1];
            r_j = rj;
        }
        let t_sh = self.k * (phi1[0] - phi1[1]) + self.c * (w1[0] - w1[1]);
        let t_e = self.torque(&psi1);
        let mut out = DVector::zeros(n + 4);
        out.rows_mut(0, n).copy_from(&r_psi);
        out[n] = self.j[0] * a1[0] - (t_e - t_sh);
        out[n + 1] = self.j[1] * a1[1] - t_sh;
        out[n + 2] = r_j[0];
        out[n + 3] = r_j[1];
        out
    }

    /// The source's phase voltages in alpha and beta at `t` (amplitude-invariant Clarke
    /// transform of `sqrt(2/3) V cos(w t + a_on - k 120 deg)`).
    fn source_ab(&self, t: f64) -> [f64; 2] {
        let a = self.we * t + self.delta0;
        [self.vb * a.cos(), self.vb * a.sin()]
    }

    /// The stator's flux and current in alpha and beta with the rotor's d axis at `p phi`.
    fn stationary(&self, psi: &DVector<f64>, phi: f64) -> ([f64; 2], [f64; 2]) {
        let i = self.l_mach.clone().try_inverse().unwrap() * psi;
        let th = self.pp * phi;
        let rot = |d: f64, q: f64| [d * th.cos() - q * th.sin(), d * th.sin() + q * th.cos()];
        (rot(psi[0], psi[self.nd]), rot(i[0], i[self.nd]))
    }

    /// The fault's axes: for each of alpha and beta, its fault path's resistance (`None`:
    /// supplied through the source, no fault current in it). Written here from the phase
    /// quantities: a three-phase fault through `r_f` per phase, `v_k = r_f (j_k - i_k)` in
    /// either axis; between lines b and c, no fault current in alpha (it enters b and leaves
    /// c), and beta's `v_beta = (v_b - v_c)/sqrt(3) = r_f i_f / sqrt(3)` with the fault
    /// current `i_f = sqrt(3)/2 (j_beta - i_beta)`: `r_f / 2`.
    fn fault_paths(bc: bool, r_f: f64) -> [Option<f64>; 2] {
        if bc {
            [None, Some(0.5 * r_f)]
        } else {
            [Some(r_f); 2]
        }
    }

    /// A fed fault's rows at the step's end (`psi1`, motor angle `phi1`, time `t1`): the
    /// trapezoidal rule in the stationary frame on the stator's `dpsi_k/dt = v_k - R_s i_k`
    /// and on the source's `L dj_k/dt = e_k - R j_k - v_k` (algebraic without `L`), with
    /// `v_k = r (j_k - i_k)` across a fault path (bolted: `v_k = 0`, the source's current not
    /// needed), and an axis without a fault path supplied, `j_k = i_k`.
    fn fault_rows(
        &self,
        dt: f64,
        (psi1, phi1, t1): (&DVector<f64>, f64, f64),
        js1: [f64; 2],
        (bc, r_f): (bool, f64),
    ) -> ([f64; 2], [f64; 2]) {
        let h = 0.5 * dt;
        let rs = self.r_mach[0];
        let (p0, i0) = self.stationary(&self.psi, self.phi[0]);
        let (p1, i1) = self.stationary(psi1, phi1);
        let (e0, e1) = (self.source_ab(self.t), self.source_ab(t1));
        let (rsrc, lsrc) = (self.src_r, self.src_l);
        let mut rows = [0.0; 2];
        let mut rj = [0.0; 2];
        for (k, path) in Self::fault_paths(bc, r_f).into_iter().enumerate() {
            match path {
                None => {
                    let v0 = e0[k] + e1[k];
                    rows[k] = (p1[k] + lsrc * i1[k]) - (p0[k] + lsrc * i0[k]) - h * v0
                        + h * (rs + rsrc) * (i0[k] + i1[k]);
                    rj[k] = js1[k] - i1[k];
                }
                Some(0.0) => {
                    rows[k] = p1[k] - p0[k] + h * rs * (i0[k] + i1[k]);
                    rj[k] = js1[k];
                }
                Some(r) => {
                    let v0 = r * (self.js[k] - i0[k]);
                    let v1 = r * (js1[k] - i1[k]);
                    rows[k] = p1[k] - p0[k] - h * (v0 + v1) + h * rs * (i0[k] + i1[k]);
                    rj[k] = if lsrc > 0.0 {
                        lsrc * (js1[k] - self.js[k])
                            - h * (e0[k] + e1[k] - rsrc * (self.js[k] + js1[k]) - (v0 + v1))
                    } else {
                        e1[k] - rsrc * js1[k] - v1
                    };
                }
            }
        }
        (rows, rj)
    }

    /// One step: dense Newton with a central-difference Jacobian, each unknown on its own
    /// scale, to 1e-10 of it (the absolute angles' rounding, 1e-14 of some hundred radians
    /// times the shaft's stiffness, is the residual's noise floor).
    fn step(&mut self, dt: f64, psi_scale: f64, a_scale: f64) {
        let n = self.psi.len();
        let mut z = DVector::zeros(n + 4);
        z.rows_mut(0, n).copy_from(&self.psi);
        z[n] = self.a[0];
        z[n + 1] = self.a[1];
        z[n + 2] = self.js[0];
        z[n + 3] = self.js[1];
        let m = n + 4;
        let i_scale = psi_scale / self.src_l.max(1e-3);
        let scale = |j: usize| {
            if j < n {
                psi_scale
            } else if j < n + 2 {
                a_scale
            } else {
                i_scale
            }
        };
        let mut converged = false;
        for _ in 0..30 {
            let r0 = self.residual(dt, &z);
            let mut jac = DMatrix::zeros(m, m);
            for j in 0..m {
                let e = 1e-6 * scale(j);
                let mut zp = z.clone();
                zp[j] += e;
                let mut zm = z.clone();
                zm[j] -= e;
                let col = (self.residual(dt, &zp) - self.residual(dt, &zm)) / (2.0 * e);
                jac.set_column(j, &col);
            }
            let dz = jac.lu().solve(&r0).unwrap();
            z -= &dz;
            if (0..m).all(|j| dz[j].abs() <= 1e-10 * scale(j)) {
                converged = true;
                break;
            }
        }
        assert!(converged, "reference Newton at t = {}", self.t);
        let h = 0.5 * dt;
        let a1 = [z[n], z[n + 1]];
        (self.w0_prev, self.a0_prev) = (self.w[0], self.a[0]);
        for (k, a1k) in a1.into_iter().enumerate() {
            self.phi[k] += dt * self.w[k] + 0.25 * dt * dt * (self.a[k] + a1k);
            self.w[k] += h * (self.a[k] + a1k);
        }
        self.steps += 1;
        self.t = f64::from(self.steps) * dt;
        let d = self.delta0 + self.we * self.t - self.pp * self.phi[0];
        self.delta = (d + PI).rem_euclid(TAU) - PI;
        self.a = a1;
        self.psi = z.rows(0, n).into_owned();
        self.js = [z[n + 2], z[n + 3]];
    }

    /// The switchings due at the step's end just taken (each at the step end nearest its
    /// time) and the field's speed rule: they hold from the next step on (the step's end
    /// is observed before them).
    fn switch(&mut self, dt: f64) {
        while self.next < self.switches.len() && self.t >= self.switches[self.next].0 - 0.5 * dt {
            let (t_s, sw) = self.switches[self.next];
            self.next += 1;
            match sw {
                Switch::Field => self.apply_field(self.t - t_s),
                Switch::EndStar => self.stage_star = false,
                Switch::Stator(m) => self.reconnect(m),
            }
        }
        if let Some((Some(w_apply), _, _)) = self.field {
            if !self.field_on && self.w[0] >= w_apply {
                // Applied at this step end, later than the speed's crossing inside the step
                // (on the step's cubic Hermite interpolant of the speed).
                let (w0, w1) = (self.w0_prev, self.w[0]);
                let sx = hermite_root(w0, w1, self.a0_prev * dt, self.a[0] * dt, w_apply);
                self.apply_field((1.0 - sx) * dt);
            }
        }
    }

    /// The field on its exciter, `late` seconds after its instant: the field's flux given
    /// what the field circuit's rate would have added meanwhile, `late ((v_new - v_old) -
    /// (R_new - R_old) i_f)` (the engine's rule, SPEC.md 9.4: a switching at a step end).
    fn apply_field(&mut self, late: f64) {
        if let Some((_, r_f, v)) = self.field {
            let (l, r) = self.circuit(self.mode);
            let i = l.clone().try_inverse().unwrap() * &self.psi;
            self.psi[1] += late * ((v - self.v_f) - (r_f - r[1]) * i[1]);
            self.field_on = true;
            self.v_f = v;
        }
    }

    /// The stator to the connection `m`: the currents of the inductors that stay in the
    /// circuit continuous (from an open stator, or between supplied and shorted), or, on
    /// opening, the rotor's flux linkages (closed rotor circuits) with no stator current.
    fn reconnect(&mut self, m: Mode) {
        let nd = self.nd;
        let n = self.psi.len();
        if m == Mode::Open {
            // Rotor fluxes kept; the stator flux is what the rotor currents alone give.
            let l = self.l_mach.clone();
            for (s0, len) in [(0, nd), (nd, n - nd)] {
                let lr = l.view((s0 + 1, s0 + 1), (len - 1, len - 1)).into_owned();
                let psi_r = self.psi.rows(s0 + 1, len - 1).into_owned();
                let i_r = lr.try_inverse().unwrap() * psi_r;
                let mut psi_s = 0.0;
                for k in 0..len - 1 {
                    psi_s += l[(s0, s0 + 1 + k)] * i_r[k];
                }
                self.psi[s0] = psi_s;
            }
        } else {
            let i = self.currents(&self.psi.clone());
            let (l_new, _) = self.circuit(m);
            self.psi = l_new * i;
        }
        self.mode = m;
        if let Mode::Fault { .. } = m {
            // The source's currents at the fault's start are the stator's.
            self.js = self.stationary(&self.psi, self.phi[0]).1;
        }
    }

    /// Phase a's line current and the terminal (phase) voltage (space-vector amplitude) now;
    /// in star the winding's: the state's current over sqrt(3) and 30 deg ahead, the state's
    /// voltage times sqrt(3).
    fn observed(&self) -> (f64, f64) {
        let i = self.currents(&self.psi);
        let (id, iq) = (i[0], i[self.nd]);
        let th_e = self.pp * self.phi[0];
        let (th_i, i_scale) = if self.stage_star {
            (th_e + PI / 6.0, 1.0 / 3f64.sqrt())
        } else {
            (th_e, 1.0)
        };
        let z_scale = if matches!(self.mode, Mode::Star { .. }) {
            1.0 / 3.0
        } else {
            1.0
        };
        let ia = i_scale * (id * th_i.cos() - iq * th_i.sin());
        let wr = self.pp * self.w[0];
        let f = self.f(&self.psi, self.w[0], self.delta);
        let (vd, vq) = match self.mode {
            Mode::Supplied { .. } | Mode::Star { .. } => {
                let di = self.circuit(self.mode).0.clone().try_inverse().unwrap() * &f;
                let (did, diq) = (di[0], di[self.nd]);
                let (sd, sq) = self.source(self.mode, self.delta);
                let (r, l) = (z_scale * self.src_r, z_scale * self.src_l);
                let k = 1.0 / i_scale;
                (
                    k * (sd - r * id - l * (did - wr * iq)),
                    k * (sq - r * iq - l * (diq + wr * id)),
                )
            }
            Mode::Shorted => (0.0, 0.0),
            Mode::Fault { bc, r_f } => self.fault_voltage(bc, r_f),
            Mode::Open => {
                // The residual voltage: the stator flux's rate from the rotor's, less the
                // speed voltage.
                let l = &self.l_mach;
                let n = self.psi.len();
                let mut dpsi = [0.0; 2];
                for (a, (s0, len)) in [(0, self.nd), (self.nd, n - self.nd)]
                    .into_iter()
                    .enumerate()
                {
                    let lr = l.view((s0 + 1, s0 + 1), (len - 1, len - 1)).into_owned();
                    let di_r = lr.try_inverse().unwrap() * f.rows(s0 + 1, len - 1);
                    for k in 0..len - 1 {
                        dpsi[a] += l[(s0, s0 + 1 + k)] * di_r[k];
                    }
                }
                // In the star stage the windings' own voltage.
                let k = 1.0 / i_scale;
                (
                    k * (dpsi[0] - wr * self.psi[self.nd]),
                    k * (dpsi[1] + wr * self.psi[0]),
                )
            }
        };
        (ia, vd.hypot(vq))
    }
}

impl Reference {
    /// A fed fault's terminal voltage (d, q) now: across a fault path `r (j_k - i_k)`; an
    /// axis supplied through the source `e - R i - L di/dt`, whose current's rate depends
    /// on the voltage itself: linear in it, so solved from two evaluations of the stator's
    /// rates at trial voltages.
    fn fault_voltage(&self, bc: bool, r_f: f64) -> (f64, f64) {
        let (_, i) = self.stationary(&self.psi, self.phi[0]);
        let th = self.pp * self.phi[0];
        let wr = self.pp * self.w[0];
        let l_inv = self.l_mach.clone().try_inverse().unwrap();
        let r = &self.circuit(self.mode).1;
        let e = self.source_ab(self.t);
        let paths = Self::fault_paths(bc, r_f);
        let mut v = [0.0; 2];
        for k in 0..2 {
            if let Some(rk) = paths[k] {
                v[k] = rk * (self.js[k] - i[k]);
            }
        }
        // d/dt of the stator's alpha current at stationary voltages `v`.
        let rate_a = |v: [f64; 2]| {
            let (vd, vq) = (
                v[0] * th.cos() + v[1] * th.sin(),
                -v[0] * th.sin() + v[1] * th.cos(),
            );
            let ir = &l_inv * &self.psi;
            let mut f = -ir.component_mul(r);
            f[0] += vd + wr * self.psi[self.nd];
            f[self.nd] += vq - wr * self.psi[0];
            if self.field.is_some() {
                f[1] += self.v_f;
            }
            let di = &l_inv * f;
            let (did, diq) = (di[0] - wr * ir[self.nd], di[self.nd] + wr * ir[0]);
            did * th.cos() - diq * th.sin()
        };
        if paths[0].is_none() {
            let g = |va: f64| va - (e[0] - self.src_r * i[0] - self.src_l * rate_a([va, v[1]]));
            let (g0, g1) = (g(0.0), g(1.0));
            v[0] = -g0 / (g1 - g0);
        }
        (
            v[0] * th.cos() + v[1] * th.sin(),
            -v[0] * th.sin() + v[1] * th.cos(),
        )
    }
}

/// Where the cubic Hermite interpolant of `(y0, d0)` to `(y1, d1)` (derivatives per unit `s`)
/// passes `level` in [0, 1], for `y0 < level <= y1`: by bisection on the Hermite basis
/// (written here apart from the engine's Newton on its power form).
fn hermite_root(y0: f64, y1: f64, d0: f64, d1: f64, level: f64) -> f64 {
    let y = |s: f64| {
        let (s2, s3) = (s * s, s * s * s);
        (2.0 * s3 - 3.0 * s2 + 1.0) * y0
            + (s3 - 2.0 * s2 + s) * d0
            + (3.0 * s2 - 2.0 * s3) * y1
            + (s3 - s2) * d1
    };
    let up = y1 >= y0;
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if (y(mid) < level) == up {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Runs the engine and the reference on `text` and compares every step; the engine's steps,
/// its pull-in time, and the reference's `(t, w_motor, a_motor)`.
#[allow(clippy::type_complexity)]
fn against_reference(text: &str) -> (Vec<[f64; 6]>, Option<f64>, Vec<(f64, f64, f64)>) {
    let t = train(text);
    let w = t.motor.windings.clone().expect("windings");
    let p = SolverParams::<f64>::from_train(&t);
    let mut rec = Rec::default();
    let info = integrate(&p, &mut rec);
    assert_eq!(info.status, torsim_engine::solver::Status::Ok);
    let el = &t.elements[0];
    let j = [t.nodes[0].inertia_kgm2, t.nodes[1].inertia_kgm2];
    let mut r = Reference::new(&w, j, el.linear_stiffness(), el.damping_nms_per_rad);
    let dt = t.simulation.dt_s;
    let psi_b = w.circuit.bases.voltage() / w.circuit.bases.omega();
    let a_b = t.motor.rated_torque_nm() / j[0];
    let mut peak = [0.0f64; 6];
    let mut diff = [0.0f64; 6];
    let mut speeds = vec![];
    for (k, e) in rec.0.iter().enumerate() {
        if k > 0 {
            r.step(dt, psi_b, a_b);
        }
        let (ia, vt) = r.observed();
        let t_sh = r.k * (r.phi[0] - r.phi[1]) + r.c * (r.w[0] - r.w[1]);
        let want = [r.t, r.torque(&r.psi), t_sh, r.w[0], ia, vt];
        speeds.push((r.t, r.w[0], r.a[0]));
        r.switch(dt);
        for q in 0..6 {
            peak[q] = peak[q].max(want[q].abs());
            diff[q] = diff[q].max((e[q] - want[q]).abs());
        }
    }
    let names = ["t", "T_e", "T_shaft", "w_motor", "i_a", "v_t"];
    for q in 1..6 {
        let rel = diff[q] / peak[q];
        println!(
            "{}: largest difference {:.2e} of its peak {:.4e}",
            names[q], rel, peak[q]
        );
        assert!(rel < 1e-8, "{}: {rel:.3e} of the peak", names[q]);
    }
    assert!(diff[0] < 1e-9, "times");
    (rec.0, info.t_pullin, speeds)
}

#[test]
fn induction_start_behind_a_source_matches_a_dense_newton_reference() {
    let (rec, t_pullin, _) = against_reference(INDUCTION);
    assert_eq!(t_pullin, None, "an induction motor does not pull in");
    // The source impedance dips the terminal voltage during the start (SPEC.md 9.2): the
    // inrush current through X_src = |Z| x/r / sqrt(1 + (x/r)^2) of 60 MVA at 6.6 kV.
    let v_b = (2.0f64 / 3.0).sqrt() * 6600.0;
    let v_min = rec.iter().map(|e| e[5]).fold(f64::INFINITY, f64::min) / v_b;
    assert!(v_min < 0.97 && v_min > 0.5, "terminal voltage dip {v_min}");
}

#[test]
fn synchronous_start_with_field_application_matches_a_dense_newton_reference() {
    let (_, t_pullin, speeds) = against_reference(SYNCHRONOUS);
    // SPEC.md 9.1's pull-in on the reference's speeds: the first instant from which
    // |w/w_syn - 1| < 1e-3 holds for 5 electrical cycles (the field is applied long before:
    // the speed passes 0.95 w_syn in the first 0.2 s; T_d0' = 5 s makes the field current
    // build up slowly, so synchronism comes at about 3.8 s). The band's entry and exit are
    // taken inside the steps, on each step's cubic Hermite interpolant of the speed.
    let w_syn = 2.0 * PI * 50.0 / 2.0;
    let hold = 5.0 / 50.0;
    let dt = 2e-4;
    let edge = |side: f64| w_syn * if side < w_syn { 1.0 - 1e-3 } else { 1.0 + 1e-3 };
    let mut since: Option<f64> = None;
    let mut want = None;
    for k in 1..speeds.len() {
        let ((_, w0, a0), (t, w, a)) = (speeds[k - 1], speeds[k]);
        let at = |level: f64| t - dt + hermite_root(w0, w, a0 * dt, a * dt, level) * dt;
        if (w / w_syn - 1.0).abs() < 1e-3 {
            let s0 = *since.get_or_insert_with(|| at(edge(w0)));
            if want.is_none() && t - s0 >= hold {
                want = Some(s0);
            }
        } else if let Some(s0) = since.take() {
            if want.is_none() && at(edge(w)) - s0 >= hold {
                want = Some(s0);
            }
        }
    }
    let want = want.expect("the reference pulls in within the run");
    let got = t_pullin.expect("the engine reports pull-in");
    // The speeds agree to 1e-8 of their peak (asserted above; measured 8e-13): the located
    // entry's time then within 1e-9 s (measured 2.3e-12 s).
    println!("t_pullin {got} s, reference {want} s");
    assert!(
        (got - want).abs() < 1e-9,
        "t_pullin {got} s, reference {want} s"
    );
    assert!(want > 3.0 && want < 4.1, "pull-in at {want} s");
}

/// Each event's largest shaft torque in its window, from the reference's step ends (the
/// engine also takes the turning points inside the steps: at least these, and within the
/// sampling error of a resolved oscillation, 1e-3 here).
fn event_windows_match(text: &str, rec: &[[f64; 6]]) {
    let t = train(text);
    let w = t.motor.windings.clone().unwrap();
    let out = torsim_engine::engine::simulate(&SolverParams::<f64>::from_train(&t));
    assert_eq!(out.events.len(), w.events.len());
    for (e, per) in w.events.iter().zip(&out.events) {
        let (from, to) = (e.t_s, e.t_s + e.duration_s + e.window_s);
        let want = rec
            .iter()
            .filter(|x| x[0] >= from && x[0] <= to)
            .map(|x| x[2].abs())
            .fold(0.0, f64::max);
        let got = per[0];
        println!(
            "event {}: shaft peak {got:.1} N m, reference step ends {want:.1}",
            e.name
        );
        assert!(
            got >= want * (1.0 - 1e-9) && got <= want * (1.0 + 1e-3),
            "{}",
            e.name
        );
    }
}

#[test]
fn induction_dip_transfer_and_fault_match_the_dense_newton_reference() {
    let (rec, _, _) = against_reference(INDUCTION_EVENTS);
    let v_b = (2.0f64 / 3.0).sqrt() * 6600.0;
    let at = |t0: f64| rec.iter().find(|x| x[0] >= t0).unwrap();
    // During the dip the terminal voltage is near the retained 0.3 (between the dipped
    // source and the machine's own voltage, which feeds back into it while its flux
    // decays); in the interruption the stator current is zero and the terminal shows the
    // machine's residual voltage; in the fault the terminal voltage is zero.
    let dip = at(1.25)[5] / v_b;
    assert!(dip > 0.25 && dip < 0.45, "dip {dip}");
    let open = at(1.65);
    assert!(
        open[4].abs() < 1e-6 && open[1].abs() < 1e-6,
        "no current while open"
    );
    assert!(open[5] / v_b > 0.3, "residual voltage {}", open[5] / v_b);
    assert!(at(2.25)[5] < 1e-9, "shorted terminals");
    event_windows_match(INDUCTION_EVENTS, &rec);
}

#[test]
fn synchronous_field_event_and_cleared_fault_match_the_dense_newton_reference() {
    let (rec, _, _) = against_reference(SYNCHRONOUS_EVENTS);
    event_windows_match(SYNCHRONOUS_EVENTS, &rec);
}

/// `base` with its events replaced by `events` (the text from its first `[[event]]` to its
/// `[simulation]`).
fn with_events(base: &str, events: &str) -> String {
    let from = base.find("[[event]]").expect("events");
    let to = base.find("[simulation]").expect("simulation");
    format!("{}{events}{}", &base[..from], &base[to..])
}

/// The induction train through the faults fed by the source: a bolted line-to-line fault
/// and a three-phase one through 2 ohm per phase, each cleared with the motor supplied
/// again, then a line-to-line fault through 1 ohm that leaves it disconnected.
fn induction_fed_faults() -> String {
    with_events(
        INDUCTION_EVENTS,
        r#"[[event]]
name = "bc"
kind = "short_circuit"
phases = "bc"
t_s = 1.2
duration_s = 0.08
reconnect = true

[[event]]
name = "abc_r"
kind = "short_circuit"
fault_resistance_ohm = 2.0
t_s = 1.6
duration_s = 0.1
reconnect = true

[[event]]
name = "bc_r"
kind = "short_circuit"
phases = "bc"
fault_resistance_ohm = 1.0
t_s = 2.1
duration_s = 0.1

"#,
    )
}

#[test]
fn induction_faults_fed_by_the_source_match_the_dense_newton_reference() {
    let text = induction_fed_faults();
    let (rec, _, _) = against_reference(&text);
    let v_b = (2.0f64 / 3.0).sqrt() * 6600.0;
    let at = |t0: f64| rec.iter().find(|x| x[0] >= t0).unwrap();
    // A line-to-line fault leaves the alpha axis fed (the terminal voltage is not zero, as
    // in a bolted three-phase fault), and 2 ohm per phase against the source's 0.72 ohm
    // holds a good part of the voltage.
    let bc = at(1.25)[5] / v_b;
    assert!(
        bc > 0.2 && bc < 0.9,
        "line-to-line fault: terminal voltage {bc}"
    );
    let abc = at(1.65)[5] / v_b;
    assert!(
        abc > 0.3 && abc < 0.95,
        "resistive fault: terminal voltage {abc}"
    );
    event_windows_match(&text, &rec);
}

/// Every step's record of `text` (the engine's).
fn records(text: &str) -> Vec<[f64; 6]> {
    let p = SolverParams::<f64>::from_train(&train(text));
    let mut rec = Rec::default();
    assert_eq!(
        integrate(&p, &mut rec).status,
        torsim_engine::solver::Status::Ok
    );
    rec.0
}

/// The largest difference of each recorded signal between two runs over their peak.
fn differences(a: &[[f64; 6]], b: &[[f64; 6]]) -> [f64; 6] {
    assert_eq!(a.len(), b.len());
    let mut peak = [0.0f64; 6];
    let mut diff = [0.0f64; 6];
    for (x, y) in a.iter().zip(b) {
        for q in 0..6 {
            peak[q] = peak[q].max(x[q].abs());
            diff[q] = diff[q].max((x[q] - y[q]).abs());
        }
    }
    std::array::from_fn(|q| diff[q] / peak[q].max(1e-300))
}

/// A three-phase fault through a vanishing resistance against the bolted one: the
/// faulted connection integrates the stator in the stationary frame (module docs of the
/// windings' step), the shorted one in the rotor's, so they agree to the trapezoidal rule's
/// discretisation error, `(w dt)^2/12` of about 1e-4 at 50 Hz and 0.1 ms, not to
/// rounding: 1e-3 of each signal's peak.
#[test]
fn a_fault_through_a_vanishing_resistance_is_the_bolted_one() {
    let event = |r: f64| {
        with_events(
            INDUCTION_EVENTS,
            &format!(
                "[[event]]\nname = \"f\"\nkind = \"short_circuit\"\n\
                 fault_resistance_ohm = {r:e}\nt_s = 1.2\nduration_s = 0.1\nreconnect = true\n\n"
            ),
        )
    };
    let d = differences(&records(&event(1e-9)), &records(&event(0.0)));
    let show: Vec<String> = d[1..].iter().map(|x| format!("{x:.2e}")).collect();
    println!("T_e, T_shaft, w, i_a, v_t through 1e-9 ohm against bolted: {show:?}");
    assert!(d[1..].iter().all(|&x| x < 1e-3), "{show:?}");
}

/// A single-cage induction motor held at standstill by a huge inertia behind a 60 MVA
/// source, supplied from `t = 0`, then a fault from 0.3 s to the end of the run; `FAULT`
/// is replaced by the event's keys.
const STANDSTILL_FAULT: &str = r#"
name = "standstill-fault"
[motor]
model = "induction"
rotor = "single_cage"
rated_power_w = 2.0e6
poles = 2
line_frequency_hz = 50.0
rated_apparent_power_va = 2.3e6
rated_voltage_v = 6600.0
stator_resistance_ohm = 0.3
stator_leakage_h = 0.0068
magnetising_h = 0.30
rotor_resistance_ohm = 0.5
rotor_leakage_h = 0.0035
load_torque_scale = 0.0

[supply]
short_circuit_mva = 60.0
x_over_r = 10.0
switch_on_angle_deg = 25.0

[[event]]
name = "fault"
kind = "short_circuit"
t_s = 0.3
duration_s = 0.7
FAULT

[simulation]
dt_s = 1e-4
t_end_s = 1.0

[[train.node]]
name = "motor"
inertia_kgm2 = 1.0e12
[[train.node]]
name = "pump"
inertia_kgm2 = 1.0e12
load_share = 1.0
[[train.element]]
name = "shaft"
from = "motor"
to = "pump"
kind = "shaft"
stiffness_nm_per_rad = 2.0e6
"#;

/// Every step's time and phase currents.
#[derive(Default)]
struct Phases(Vec<(f64, [f64; 3])>);

impl Observer<f64> for Phases {
    fn observe(&mut self, s: &StepState<f64>) {
        self.0.push((s.t, s.phase_current));
    }
}

/// The fault's steady state at standstill against a phasor solution written here in phase
/// coordinates: at standstill the machine is a linear, time-invariant impedance per phase,
/// `Z_m = Z_ss - Z_sr Z_rr^-1 Z_rs` at the line frequency from its circuit's matrices (`R +
/// j w L`, the rotor shorted), in star with an isolated neutral; the source `E_k` behind
/// `Z_s = R + j w L` per phase; the fault between b and c through `R_f`, or from each phase
/// through `R_f` to a floating star point; nodal analysis on the terminals, the machine's
/// neutral and the fault's star point (no Park transform, no symmetrical components). The
/// simulated currents' fundamentals over the last 10 cycles (the transients, with time
/// constants of at most some 20 ms, have decayed over 0.5 s) agree within 1e-3 of their
/// amplitude: the trapezoidal rule's phase error at 1/200 of a cycle is `(w dt)^2/12`,
/// about 1e-4.
#[test]
fn fed_faults_at_standstill_match_a_phasor_solution_in_phase_coordinates() {
    use nalgebra::{Complex, DMatrix, DVector};
    let j = Complex::new(0.0, 1.0);
    let cases = [
        ("phases = \"bc\"", true, 0.0),
        ("phases = \"bc\"\nfault_resistance_ohm = 5.0", true, 5.0),
        ("fault_resistance_ohm = 3.0", false, 3.0),
    ];
    for (keys, bc, r_f) in cases {
        let text = STANDSTILL_FAULT.replace("FAULT", keys);
        let t = train(&text);
        let w = t.motor.windings.clone().unwrap();
        let p = SolverParams::<f64>::from_train(&t);
        let mut rec = Phases::default();
        assert_eq!(
            integrate(&p, &mut rec).status,
            torsim_engine::solver::Status::Ok
        );
        let we = w.supply.omega();
        // The machine per phase at standstill (one axis: the cage is symmetric).
        let c = &w.circuit;
        let nd = c.d.size();
        let l = c.inductance();
        let r = c.resistances(1.0);
        let z = DMatrix::<Complex<f64>>::from_fn(nd, nd, |a, b| {
            let rr = if a == b { r[a] } else { 0.0 };
            Complex::new(rr, 0.0) + j * we * l[(a, b)]
        });
        let zrr = z.view((1, 1), (nd - 1, nd - 1)).into_owned();
        let zrr_inv = zrr.try_inverse().unwrap();
        let zsr = z.view((0, 1), (1, nd - 1)).into_owned();
        let zrs = z.view((1, 0), (nd - 1, 1)).into_owned();
        let z_m = z[(0, 0)] - (zsr * zrr_inv * zrs)[(0, 0)];
        let z_s = Complex::new(w.supply.resistance_ohm, we * w.supply.inductance_h);
        let e = |k: usize| {
            let a = w.supply.switch_on_angle_rad - k as f64 * 2.0 * PI / 3.0;
            Complex::new(a.cos(), a.sin()) * w.supply.peak_phase_voltage()
        };
        // Nodes: terminals a, b, c, the machine's neutral n, the fault's star point f.
        let mut y = DMatrix::<Complex<f64>>::zeros(5, 5);
        let mut inj = DVector::<Complex<f64>>::zeros(5);
        let branch = |y: &mut DMatrix<Complex<f64>>, a: usize, b: usize, g: Complex<f64>| {
            y[(a, a)] += g;
            y[(b, b)] += g;
            y[(a, b)] -= g;
            y[(b, a)] -= g;
        };
        let one = Complex::new(1.0, 0.0);
        for k in 0..3 {
            y[(k, k)] += one / z_s;
            inj[k] += e(k) / z_s;
            branch(&mut y, k, 3, one / z_m);
        }
        if bc {
            if r_f > 0.0 {
                branch(&mut y, 1, 2, one / r_f);
            }
        } else {
            for k in 0..3 {
                branch(&mut y, k, 4, one / r_f);
            }
        }
        // A bolted b-c fault: b and c at one potential (c's row becomes the constraint, its
        // currents go into b's). The sources tie the terminals to ground through Z_s, so the
        // machine's neutral and the fault's star point are determined; a line-to-line fault
        // has no star point (its row pinned to zero).
        if bc && r_f == 0.0 {
            // v_b = v_c: replace c's row by the constraint and add c's injection to b's.
            let row_c = y.row(2).into_owned();
            let inj_c = inj[2];
            for col in 0..5 {
                y[(1, col)] += row_c[col];
                y[(2, col)] = Complex::new(0.0, 0.0);
            }
            inj[1] += inj_c;
            inj[2] = Complex::new(0.0, 0.0);
            y[(2, 1)] = one;
            y[(2, 2)] = -one;
        }
        if bc {
            y[(4, 4)] = one;
        }
        let v = y.lu().solve(&inj).unwrap();
        let want: Vec<Complex<f64>> = (0..3).map(|k| (v[k] - v[3]) / z_m).collect();
        // The simulation's fundamentals over the last 10 cycles: i_k = Re(I_k e^(j w t)).
        let period = 2.0 * PI / we;
        let from = 1.0 - 10.0 * period;
        let tail: Vec<&(f64, [f64; 3])> = rec.0.iter().filter(|(t, _)| *t > from + 1e-9).collect();
        assert_eq!(tail.len(), 2000);
        let peak = want.iter().map(|x| x.norm()).fold(0.0, f64::max);
        for (k, want_k) in want.iter().enumerate() {
            let got: Complex<f64> = tail
                .iter()
                .map(|(t, i)| Complex::new(0.0, -we * t).exp() * i[k])
                .sum::<Complex<f64>>()
                * (2.0 / tail.len() as f64);
            let err = (got - want_k).norm() / peak;
            println!(
                "{keys:?}: phase {k} current {:.2} A at {:.2} deg, phasor {:.2} A at {:.2} deg: {err:.2e}",
                got.norm(),
                got.arg().to_degrees(),
                want_k.norm(),
                want_k.arg().to_degrees()
            );
            assert!(err < 1e-3, "{keys}: phase {k} {err:.3e}");
        }
    }
}

/// The synchronous train with its field applied by an event, then a bolted line-to-line
/// fault cleared with the motor supplied again, behind a source without inductance (the
/// source's currents algebraic), and a resistive three-phase fault.
fn synchronous_fed_faults() -> String {
    with_events(
        SYNCHRONOUS_EVENTS,
        r#"[[event]]
name = "excite"
kind = "field_apply"
t_s = 0.35

[[event]]
name = "bc"
kind = "short_circuit"
phases = "bc"
t_s = 1.0
duration_s = 0.1
reconnect = true
window_s = 0.3

[[event]]
name = "abc_r"
kind = "short_circuit"
fault_resistance_ohm = 0.5
t_s = 1.6
duration_s = 0.1
reconnect = true
window_s = 0.3

"#,
    )
    .replace(
        "resistance_ohm = 0.05\ninductance_h = 0.002",
        "resistance_ohm = 0.3\ninductance_h = 0.0",
    )
}

#[test]
fn synchronous_faults_fed_by_the_source_match_the_dense_newton_reference() {
    let text = synchronous_fed_faults();
    assert!(
        text.contains("inductance_h = 0.0\n"),
        "the source without inductance"
    );
    let (rec, _, _) = against_reference(&text);
    event_windows_match(&text, &rec);
}

/// The induction train started star-delta: a dip and a cleared fault in the star stage, the
/// change to delta with an open transition of 60 ms at 1.1 s, then a bus transfer in delta.
const INDUCTION_STAR_DELTA: &str = r#"
name = "induction-star-delta"
[motor]
model = "induction"
rotor = "double_cage"
rated_power_w = 2.0e6
poles = 2
line_frequency_hz = 50.0
rated_apparent_power_va = 2.3e6
rated_voltage_v = 6600.0
stator_resistance_ohm = 0.11
stator_leakage_h = 0.0068
magnetising_h = 0.30
rotor_resistance_ohm = 0.75
rotor_leakage_h = 0.0035
rotor2_resistance_ohm = 0.09
rotor2_leakage_h = 0.0150
load_torque_scale = 0.0

[supply]
short_circuit_mva = 60.0
x_over_r = 10.0
switch_on_angle_deg = 35.0

[[event]]
name = "dip"
kind = "voltage_dip"
t_s = 0.5
duration_s = 0.08
retained = 0.6
phase_jump_deg = -15.0

[[event]]
name = "star_fault"
kind = "short_circuit"
t_s = 0.8
duration_s = 0.04
reconnect = true

[[event]]
name = "to_delta"
kind = "star_delta"
t_s = 1.1
duration_s = 0.06
window_s = 0.4

[[event]]
name = "transfer"
kind = "interruption"
t_s = 1.8
duration_s = 0.1

[simulation]
dt_s = 1e-4
t_end_s = 2.2
newton_tolerance = 1e-12

[[train.node]]
name = "motor"
inertia_kgm2 = 12.0
[[train.node]]
name = "pump"
inertia_kgm2 = 10.0
load_share = 1.0
[[train.element]]
name = "shaft"
from = "motor"
to = "pump"
kind = "shaft"
stiffness_nm_per_rad = 2.0e6
damping_nms_per_rad = 800.0
"#;

#[test]
fn induction_star_delta_start_matches_the_dense_newton_reference() {
    let (rec, _, _) = against_reference(INDUCTION_STAR_DELTA);
    let at = |t0: f64| rec.iter().find(|x| x[0] >= t0).unwrap();
    // Open transition: no current, the machine's residual voltage at the terminals.
    let open = at(1.13);
    assert!(
        open[4].abs() < 1e-6 && open[1].abs() < 1e-6,
        "no current while open"
    );
    event_windows_match(INDUCTION_STAR_DELTA, &rec);
}

/// Air-gap torque and the line current's space-vector amplitude per step.
#[derive(Default)]
struct Amplitudes(Vec<[f64; 3]>);

impl Observer<f64> for Amplitudes {
    fn observe(&mut self, s: &StepState<f64>) {
        let i = &s.phase_current;
        let amp = ((2.0 / 3.0) * (i[0] * i[0] + i[1] * i[1] + i[2] * i[2])).sqrt();
        self.0.push([s.t, s.motor_torque, amp]);
    }
}

/// A star start at a standstill held by a huge inertia, without source impedance, against
/// the same machine direct on line (in delta) with the supply's phase 30 deg behind: the
/// textbook star-delta ratios (each winding at 1/sqrt(3) of its voltage: a third of the
/// torque and of the line current) at every instant, the machine being linear and the speed
/// staying at rest to 1e-7 of synchronous.
#[test]
fn star_stage_gives_a_third_of_the_direct_on_line_torque_and_line_current() {
    let run = |star: bool| {
        let mut text = INDUCTION
            .replace(
                "short_circuit_mva = 60.0\nx_over_r = 10.0\nswitch_on_angle_deg = -50.0",
                if star {
                    "resistance_ohm = 0.0\ninductance_h = 0.0\nswitch_on_angle_deg = 10.0"
                } else {
                    "resistance_ohm = 0.0\ninductance_h = 0.0\nswitch_on_angle_deg = -20.0"
                },
            )
            .replace("inertia_kgm2 = 40.0", "inertia_kgm2 = 4.0e9")
            .replace("inertia_kgm2 = 30.0", "inertia_kgm2 = 3.0e9")
            .replace("t_end_s = 0.6", "t_end_s = 0.3");
        if star {
            text.push_str(
                "\n[[event]]\nname = \"to_delta\"\nkind = \"star_delta\"\nt_s = 0.29\nduration_s = 0.005\n",
            );
        }
        assert!(
            text.contains("inductance_h = 0.0"),
            "the supply was replaced"
        );
        let t = train(&text);
        let mut rec = Amplitudes::default();
        integrate(&SolverParams::<f64>::from_train(&t), &mut rec);
        rec.0
    };
    let (star, dol) = (run(true), run(false));
    assert_eq!(star.len(), dol.len());
    let (mut te, mut ia, mut peak_te, mut peak_ia) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (s, d) in star.iter().zip(&dol).filter(|(s, _)| s[0] <= 0.285) {
        te = te.max((3.0 * s[1] - d[1]).abs());
        peak_te = peak_te.max(d[1].abs());
        ia = ia.max((3.0 * s[2] - d[2]).abs());
        peak_ia = peak_ia.max(d[2].abs());
    }
    println!(
        "star stage: 3 T_e within {:.2e}, 3 |i| within {:.2e} of the direct-on-line peaks",
        te / peak_te,
        ia / peak_ia
    );
    assert!(peak_te > 0.0 && peak_ia > 0.0);
    assert!(te / peak_te < 1e-6 && ia / peak_ia < 1e-6);
}

#[test]
fn winding_lanes_equal_the_scalar_step() {
    // Jittered copies of the trains, with fixed and adaptive steps and the composed step,
    // batched (4 lanes) against one at a time: bit for bit.
    let mut params = vec![];
    for text in [
        INDUCTION.to_string(),
        SYNCHRONOUS.to_string(),
        INDUCTION_EVENTS.to_string(),
        SYNCHRONOUS_EVENTS.to_string(),
        INDUCTION_STAR_DELTA.to_string(),
        induction_fed_faults(),
        synchronous_fed_faults(),
        adaptive(&induction_fed_faults(), 1e-6),
        adaptive(SYNCHRONOUS_EVENTS, 1e-6),
        running(&induction_fed_faults(), "2.5", "0.6"),
        "sync-fault-bc".to_string(),
        // The composed step (`integrator = "newmark4"`).
        "sync-dol-start".to_string(),
    ] {
        let t = if text.contains('\n') {
            train(&text)
        } else {
            Scenario::preset(&text).unwrap().resolve().unwrap()
        };
        for k in 0..6 {
            let mut p = SolverParams::<f64>::from_train(&t);
            if text == SYNCHRONOUS_EVENTS && k >= 3 {
                // The composed step's lanes across the events' switchings (a scenario may not
                // combine them, for their accuracy: `scenario::resolve`; the lanes must still
                // equal the scalar path).
                p.stages = 5;
            }
            let s = 1.0 + 0.03 * (k as f64 - 2.5);
            p.inertia[1] *= s;
            p.stiffness[1] /= s;
            p.windings.switch_on_angle += 0.4 * k as f64;
            params.push(p);
        }
    }
    let mut batched: Vec<Option<Vec<[f64; 6]>>> = vec![None; params.len()];
    for g in batch::groups(&params, 64) {
        batch::integrate_group(
            &params,
            &g,
            |_| Rec::default(),
            |i, o, _| batched[i] = Some(o.0),
        );
    }
    for (i, p) in params.iter().enumerate() {
        let mut one = Rec::default();
        integrate(p, &mut one);
        let b = batched[i].as_ref().expect("every sample");
        assert_eq!(b.len(), one.0.len(), "sample {i}: steps");
        for (x, y) in b.iter().zip(&one.0) {
            for q in 0..6 {
                assert_eq!(x[q].to_bits(), y[q].to_bits(), "sample {i}");
            }
        }
    }
}

/// `text` with adaptive steps from 50 us to 4 ms at the local error tolerance `tol`.
fn adaptive(text: &str, tol: f64) -> String {
    text.replacen(
        "[simulation]\n",
        &format!(
            "[simulation]\nstep_control = \"adaptive\"\ndt_max_s = 4e-3\ndt_min_s = 5e-5\n\
             step_tolerance = {tol:e}\n"
        ),
        1,
    )
}

/// Adaptive steps with the fluxes' error estimate (`solver::windings::flux_error`) against the
/// fine reference, the same trains at fixed steps of 12.5 us (an eighth of the fixed 0.1 ms):
/// every metric of SPEC.md 4.1's per-sample targets (the start-up's peaks and each event's
/// peak element torques within 0.1 %) at a local tolerance of 1e-6; each switching is taken
/// at its tick (the steps land on it). These short trains switch every few tenths of a
/// second and each switching restarts the steps from the smallest, so they take about as
/// many steps as the fixed 0.1 ms (printed); the presets' long steady stretches are where
/// the steps grow (README, bench).
#[test]
fn adaptive_steps_with_windings_meet_the_fine_reference() {
    use torsim_engine::engine::simulate;
    for (name, text) in [
        ("induction-events", INDUCTION_EVENTS.to_string()),
        ("induction-fed-faults", induction_fed_faults()),
        ("synchronous-fed-faults", synchronous_fed_faults()),
    ] {
        let fixed = |dt: f64| {
            let mut p = SolverParams::<f64>::from_train(&train(&text));
            p.dt = dt;
            p.dt_min = dt;
            p
        };
        let fine = simulate(&fixed(1.25e-5));
        let coarse = simulate(&fixed(1e-4));
        let a = simulate(&SolverParams::<f64>::from_train(&train(&adaptive(
            &text, 1e-6,
        ))));
        assert_eq!(a.status, torsim_engine::solver::Status::Ok);
        let rel = |x: f64, y: f64| (x - y).abs() / y.abs();
        let mut worst = rel(
            a.metrics.max_coupling_torque_pct,
            fine.metrics.max_coupling_torque_pct,
        );
        for (e, (pa, pf)) in a.events.iter().zip(&fine.events).enumerate() {
            for (x, y) in pa.iter().zip(pf) {
                let r = rel(*x, *y);
                println!("{name}: event {e}: adaptive {x:.2}, fine {y:.2} N m: {r:.2e}");
                worst = worst.max(r);
            }
        }
        println!(
            "{name}: {} adaptive steps against {} fixed 0.1 ms steps; worst peak {worst:.2e}",
            a.steps, coarse.steps
        );
        assert!(worst < 1e-3, "{name}: {worst:.3e}");
    }
}

/// `text` started running on its supply (`[simulation] start = "running"`) at the load
/// `load_torque_scale` for `t_end` seconds.
fn running(text: &str, load_scale: &str, t_end: &str) -> String {
    text.replacen("[simulation]\n", "[simulation]\nstart = \"running\"\n", 1)
        .replacen(
            "load_torque_scale = 0.0",
            &format!("load_torque_scale = {load_scale}"),
            1,
        )
        .replacen("t_end_s = 0.6", &format!("t_end_s = {t_end}"), 1)
        .replacen("t_end_s = 4.2", &format!("t_end_s = {t_end}"), 1)
}

/// A running start (the steady state solved by phasors, `RunningPoint`) is a fixed point of
/// the time step (a different algorithm: the trapezoidal rule and Newmark with Newton): over
/// 0.3 s without an event the air-gap torque and the shaft's stay at the load's, the speed
/// at its steady value, the terminal voltage and the phase current's amplitude constant, to
/// 1e-9 of their values (speed 1e-10). The synchronous machine's are constant in the rotor's
/// frame, met to rounding (1e-13); the induction machine's turn at slip frequency there, so
/// the discrete rule's own steady state differs from the phasor one by its discretisation
/// error (1.6e-10 of the torque, measured).
#[test]
fn a_running_start_stays_at_its_operating_point() {
    for (text, scale) in [(SYNCHRONOUS, "2.0"), (INDUCTION, "2.5")] {
        let text = running(text, scale, "0.3");
        let t = train(&text);
        let r = SolverParams::<f64>::running_state(&t).unwrap();
        let load = r.torque_nm[1];
        assert!(load > 0.0);
        let rec = records(&text);
        let i_amp = r.point.stator_current_a;
        let (mut de, mut ds, mut dw, mut dv, mut di) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let v0 = rec[1][5];
        for x in &rec[1..] {
            de = de.max((x[1] - load).abs() / load);
            ds = ds.max((x[2] - load).abs() / load);
            dw = dw.max((x[3] - r.point.speed_rad_s).abs() / r.point.speed_rad_s);
            dv = dv.max((x[5] - v0).abs() / v0);
            di = di.max(x[4].abs() / i_amp - 1.0);
        }
        // Phase a's current never passes its amplitude, and reaches it to within the step's
        // sampling of a line cycle (100 steps: cos(pi/100) = 0.9995).
        let top = rec.iter().map(|x| x[4].abs()).fold(0.0, f64::max) / i_amp;
        println!(
            "{}: load {load:.3} N m, slip {:.4e}, delta {:.4} rad, I {i_amp:.2} A: T_e {de:.1e}, \
             shaft {ds:.1e}, speed {dw:.1e}, v_t {dv:.1e}, |i_a|max/I {top:.10}",
            t.name, r.point.slip, r.point.delta_rad
        );
        assert!(
            de < 1e-9 && ds < 1e-9 && dw < 1e-10 && dv < 1e-9,
            "{}",
            t.name
        );
        assert!(di < 1e-9 && top > 0.9995, "{}", t.name);
    }
}

/// The synchronous machine's running point against the steady phasor equations written
/// here in the reduced form of a textbook (the dampers carry no current, the field's current
/// is `v_f / R_f`, so the stator obeys `v_d = R i_d - X_q i_q`, `v_q = R i_q + X_d i_d + E`
/// with `E = w L_md i_f`, R and X with the source's): the model's load angle gives the
/// load's torque (1e-9), the torque rises through it, it is the stable root nearest the
/// no-load angle, and the pull-out torque is the largest torque of a dense scan (1e-6).
#[test]
fn the_synchronous_running_point_solves_the_phasor_equations() {
    let text = format!(
        "{}[supply]\nshort_circuit_mva = 80.0\nx_over_r = 12.0\nswitch_on_angle_deg = 30.0\n",
        running(SYNCHRONOUS, "2.0", "0.3")
            .replace("field_current_pu = 1.2", "field_current_pu = 2.0")
    );
    let t = train(&text);
    let w = t.motor.windings.as_ref().unwrap();
    let c = w.supply.with_source(&w.circuit);
    let we = w.supply.omega();
    let pp = f64::from(c.bases.pole_pairs);
    let v = w.supply.peak_phase_voltage();
    let r = c.stator_resistance_ohm;
    let (l_d, l_q) = (
        c.stator_leakage_h + c.d.magnetising_h,
        c.stator_leakage_h + c.q.magnetising_h,
    );
    let i_f = w.field_voltage().unwrap() / w.circuit.d.field.unwrap().resistance_ohm;
    let e = we * c.d.magnetising_h * i_f;
    let torque = |delta: f64| {
        // [R, -X_q; X_d, R] (i_d, i_q) = (V cos d, V sin d - E).
        let (xd, xq) = (we * l_d, we * l_q);
        let (a, b) = (v * delta.cos(), v * delta.sin() - e);
        let det = r * r + xd * xq;
        let id = (r * a + xq * b) / det;
        let iq = (r * b - xd * a) / det;
        let psi_d = l_d * id + c.d.magnetising_h * i_f;
        let psi_q = l_q * iq;
        1.5 * pp * (psi_d * iq - psi_q * id)
    };
    let rs = SolverParams::<f64>::running_state(&t).unwrap();
    let pt = &rs.point;
    let load = rs.torque_nm[1];
    let at = torque(pt.delta_rad);
    println!(
        "delta {:.6} rad, T {at:.6} against the load {load:.6} N m, pull-out {:.6e} N m",
        pt.delta_rad, pt.max_torque_nm
    );
    assert!((at - load).abs() < 1e-9 * load);
    assert!(torque(pt.delta_rad + 1e-4) > torque(pt.delta_rad - 1e-4));
    let scan: Vec<f64> = (0..200_000)
        .map(|k| -PI + TAU * k as f64 / 200_000.0)
        .collect();
    let max = scan
        .iter()
        .map(|&d| torque(d))
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        (pt.max_torque_nm - max).abs() < 1e-6 * max,
        "{} {max}",
        pt.max_torque_nm
    );
    // The no-load angle, and no rising root of the load between it and the model's.
    let d0 = scan
        .windows(2)
        .find(|s| torque(s[0]) < 0.0 && torque(s[1]) >= 0.0)
        .map(|s| s[0])
        .unwrap();
    let wrap = |x: f64| (x + PI).rem_euclid(TAU) - PI;
    let span = wrap(pt.delta_rad - d0);
    let steps = 10_000;
    for k in 1..steps {
        let d = d0 + span * k as f64 / steps as f64;
        let d1 = d0 + span * (k + 1) as f64 / steps as f64;
        let rising = torque(d) < load && torque(d1) >= load;
        assert!(!rising || (d1 - d0 - span).abs() <= span.abs() / steps as f64 * 1.5);
    }
    // The same machine's phase current, on the supply, against the reduced form's.
    let (xd, xq) = (we * l_d, we * l_q);
    let (a, b) = (v * pt.delta_rad.cos(), v * pt.delta_rad.sin() - e);
    let det = r * r + xd * xq;
    let amp = ((r * a + xq * b) / det).hypot((r * b - xd * a) / det);
    assert!((pt.stator_current_a - amp).abs() < 1e-9 * amp);
}

/// The induction machine's running slip against the equivalent circuit (SPEC.md 9.6's
/// torque, exact for a single cage): at the model's slip the circuit's torque, with the
/// source's impedance in the stator's, equals the load's at that speed (1e-8), and the slip
/// lies below the breakdown slip of that circuit.
#[test]
fn the_induction_running_slip_solves_the_equivalent_circuit() {
    let text = running(INDUCTION, "2.5", "0.3")
        .replace("rotor = \"double_cage\"", "rotor = \"single_cage\"")
        .replace("rotor2_resistance_ohm = 0.09\n", "")
        .replace("rotor2_leakage_h = 0.0150\n", "")
        .replace("rotor_resistance_ohm = 0.75", "rotor_resistance_ohm = 0.12")
        .replace("rotor_leakage_h = 0.0035", "rotor_leakage_h = 0.0090");
    let t = train(&text);
    let w = t.motor.windings.as_ref().unwrap();
    let c = w.supply.with_source(&w.circuit);
    let we = w.supply.omega();
    let pp = f64::from(c.bases.pole_pairs);
    let v = w.supply.peak_phase_voltage();
    let cage = c.d.dampers[0];
    let torque = |s: f64| {
        // Per phase: Z_s + (Z_m || Z_r(s)), the rotor branch's current by the divider.
        let zs = nalgebra::Complex::new(c.stator_resistance_ohm, we * c.stator_leakage_h);
        let zm = nalgebra::Complex::new(0.0, we * c.d.magnetising_h);
        let zr = nalgebra::Complex::new(cage.resistance_ohm / s, we * cage.leakage_h);
        let i_s = v / (zs + zm * zr / (zm + zr));
        let i_r = i_s * zm / (zm + zr);
        1.5 * pp / we * i_r.norm_sqr() * cage.resistance_ohm / s
    };
    let rs = SolverParams::<f64>::running_state(&t).unwrap();
    let s = rs.point.slip;
    let load = rs.torque_nm[1];
    println!(
        "slip {s:.6e}: circuit {:.6} N m, load {load:.6} N m",
        torque(s)
    );
    assert!((torque(s) - load).abs() < 1e-8 * load);
    assert!(torque(s * 1.01) > torque(s), "the stable branch");
}

/// A motor modelled by its windings takes each magnifier-law element's floor at the natural
/// frequency of the mode whose strain energy is most in it (`scenario::resolve::mode_floors`):
/// on `induction-dol-pump`'s three-inertia chain `J1 -k1- J2 -k2- J3` the two modes' squared
/// circular frequencies are the roots of `l^2 - b l + c = 0`, `b = k1 (1/J1 + 1/J2) + k2 (1/J2 +
/// 1/J3)`, `c = k1 k2 (J1 + J2 + J3)/(J1 J2 J3)` (the characteristic polynomial of the chain,
/// rigid-body root removed): the soft coupling's floor is the lower, the shaft's the upper, to
/// 1e-9. A given `damping_floor_hz` is kept, and the curves model keeps SPEC.md's 1 Hz.
#[test]
fn a_winding_models_magnifier_floor_is_its_elements_own_mode() {
    use torsim_engine::model::ElementKind;
    let text = torsim_engine::scenario::PRESETS
        .iter()
        .find(|p| p.0 == "induction-dol-pump")
        .unwrap()
        .1;
    let t = train(text);
    let j: Vec<f64> = t.nodes.iter().map(|n| n.inertia_kgm2).collect();
    let k: Vec<f64> = t.elements.iter().map(|e| e.linear_stiffness()).collect();
    let b = k[0] * (1.0 / j[0] + 1.0 / j[1]) + k[1] * (1.0 / j[1] + 1.0 / j[2]);
    let c = k[0] * k[1] * (j[0] + j[1] + j[2]) / (j[0] * j[1] * j[2]);
    let root = (b * b - 4.0 * c).sqrt();
    let hz = |l: f64| l.sqrt() / (2.0 * std::f64::consts::PI);
    let (low, high) = (hz((b - root) / 2.0), hz((b + root) / 2.0));
    println!("modes {low:.6} Hz, {high:.6} Hz");
    let floors: Vec<f64> = t.elements.iter().map(|e| e.damping_floor_hz).collect();
    assert!(
        (floors[0] - low).abs() < 1e-9 * low,
        "coupling {}",
        floors[0]
    );
    assert!(
        (floors[1] - high).abs() < 1e-9 * high,
        "shaft {}",
        floors[1]
    );
    // The coupling's rubber law reads its own copy.
    let ElementKind::Coupling(cp) = &t.elements[0].kind else {
        panic!("coupling")
    };
    assert_eq!(cp.damping_floor_hz, floors[0]);
    // A floor given is kept.
    let given = text.replace(
        "dynamic_magnifier = 50.0\n",
        "dynamic_magnifier = 50.0\ndamping_floor_hz = 7.0\n",
    );
    let t = train(&given);
    assert_eq!(t.elements[1].damping_floor_hz, 7.0);
    assert!((t.elements[0].damping_floor_hz - low).abs() < 1e-9 * low);
    // The same train on torque curves: SPEC.md section 1's 1 Hz.
    let tree = &text[text.find("[[train.node]]").unwrap()..text.find("[study]").unwrap()];
    let t = train(&format!("name = \"curves\"\n{tree}"));
    assert!(t.motor.windings.is_none());
    assert_eq!(t.elements[0].damping_floor_hz, 1.0);
    assert_eq!(t.elements[1].damping_floor_hz, 1.0);
}
