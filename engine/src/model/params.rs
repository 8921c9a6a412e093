//! The flat per-start-up parameter set the integrator reads, generic over the float type.
//!
//! This is the one definition of what a start-up needs at run time. Every torque curve is
//! pre-multiplied by its scale factor and the rated torque, so the integrator evaluates
//! `T_m = A(n) + O(n) sin(theta)` in N m directly. The GPU engine mirrors this struct as a
//! `#[repr(C)]` type; it holds scalars and fixed arrays only.
//!
//! # Layout: the tree as flat arrays (SPEC.md section 8)
//!
//! Nodes `0 .. n_train` are the train's nodes in tree order (node 0 the motor rotor, every
//! parent before its children), nodes `n_train .. n_nodes` the absorber rings, each a leaf on
//! its host. Per-element arrays are indexed by the element's **child node**: `stiffness[i]` is
//! the element joining node `i` to `parent[i]` (index 0 unused). Everything is referred to
//! motor speed (SPEC.md section 8.2); `ratio[i]` converts the element's referred twist and
//! torque back to its own shaft (physical twist `ratio q'`, physical torque `T'/ratio`).
//!
//! A coupling element (gear coupling + rubber in series, linear or polynomial) points at one
//! of [`MAX_COUPLINGS`] coupling slots, evaluated in physical units on its own shaft and then
//! referred; every other element (shaft, gear mesh, ring link) is linear:
//!
//! ```text
//! T'_i = K'_i q_i + (C'_i + M'_i / w_d,i) q_i'       M'_i = K'_i / M_i for the magnifier law
//! ```

use super::coupling::FIT_RANGE_DEG;
use super::curves::{Poly8, Shifted, TORQUE_CURVE_RANGE};
use super::{ElementKind, Real, Train, DEG_PER_RAD};

/// Most train nodes of one start-up.
pub const MAX_TRAIN_NODES: usize = 16;
/// Most absorber rings of one start-up.
pub const MAX_RINGS: usize = 4;
/// Most nodes (train nodes + rings) of one start-up.
pub const MAX_NODES: usize = MAX_TRAIN_NODES + MAX_RINGS;
/// Most coupling elements (gear coupling + rubber) of one start-up.
pub const MAX_COUPLINGS: usize = 4;
/// Most elements with an S-N curve (rainflow and damage) of one start-up, the main coupling
/// included.
pub const MAX_FATIGUE: usize = 4;

/// No coupling slot (a linear element).
pub const NO_COUPLING: usize = usize::MAX;

crate::model::real::recast_struct! {
/// One coupling element's data, physical on its own shaft.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CouplingParams<F> {
    /// Child node of the element.
    pub node: usize,
    /// Gear stiffness `K_G` [N m/rad].
    pub gear_stiffness: F,
    /// `1/C_G` [rad/(N m s)]; zero for a rigid gear damper.
    pub gear_damping_inv: F,
    /// Polynomial (true) or linear (false) rubber.
    pub polynomial: bool,
    /// Linear rubber stiffness `K_R` [N m/rad] (hardness applied).
    pub rubber_stiffness: F,
    /// Rubber torque polynomial in N m vs degrees, `P(0)` removed, hardness applied.
    pub rubber_poly: Shifted<F>,
    /// `1/M`, the inverse dynamic magnifier (0 gives an undamped rubber).
    pub inv_magnifier: F,
}
}

crate::model::real::recast_struct! {
/// One S-N curve on one element (rainflow of the element's elastic torque in p.u.).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FatigueParams<F> {
    /// Child node of the element.
    pub node: usize,
    /// Basquin exponent.
    pub basquin_exponent: F,
    /// `N_ref`.
    pub reference_cycles: F,
    /// `S_ref` [p.u.].
    pub reference_amplitude_pu: F,
    /// Endurance limit as a torque amplitude [p.u.] (0: none).
    pub endurance_limit_pu: F,
    /// Mean-stress correction code ([`super::MeanStress::code`]: 0 none, 1 Goodman, 2 Gerber).
    pub mean_stress: F,
    /// Ultimate strength as a torque [p.u.] (0: no correction).
    pub ultimate_pu: F,
    /// 1 where the element has an S-N curve (damage counted), 0 for a slot that only counts
    /// cycles against a vibratory rating.
    pub has_sn: F,
    /// The vibratory rating `T_KW` as a referred torque amplitude [p.u.] (0: none).
    pub vibratory_pu: F,
}
}

/// Most windings on one axis of a machine modelled by its windings: the stator and two rotor
/// windings (the field and a damper, two dampers, or a double cage).
pub const AXIS_WINDINGS: usize = 3;
/// Most electrical events of one start-up (SPEC.md 9.3).
pub const MAX_EVENTS: usize = 4;
/// Most switchings of the stator's connection or the field in one start-up: each event's
/// start and end.
pub const MAX_SWITCHES: usize = 2 * MAX_EVENTS;

/// What a switching does to the stator (`WindingParams::switch_mode`).
pub mod switch {
    /// Supplied from the source (at `switch_scale` of its voltage, phase shifted by
    /// `switch_jump`).
    pub const SUPPLIED: u32 = 0;
    /// The terminals shorted (a bolted fault).
    pub const SHORTED: u32 = 1;
    /// The stator open (no current).
    pub const OPEN: u32 = 2;
    /// The field voltage applied (the stator stays as it is).
    pub const FIELD: u32 = 3;
    /// A three-phase fault through a resistance (`switch_rf` per phase) with the source
    /// feeding it (a bolted one is [`SHORTED`]).
    pub const FAULTED_ABC: u32 = 4;
    /// A line-to-line fault between phases b and c through `switch_rf` (0: bolted) with
    /// the source feeding it.
    pub const FAULTED_BC: u32 = 5;
    /// A flag on a connection: the windings are in star, a star-delta starter's first stage
    /// ([`crate::model::machine::STAR_STAGE`]): a supplied stator sees the star stage's
    /// source, and the observer's line current and terminal voltage are the star's, whatever
    /// the connection (supplied, shorted or open).
    pub const STAR_STAGE: u32 = 8;
    /// The connection without its flag.
    pub const BASE: u32 = 7;
    /// Supplied in star, at `switch_scale` of the source voltage, phase shifted by
    /// `switch_jump`.
    pub const STAR: u32 = SUPPLIED | STAR_STAGE;
}

crate::model::real::recast_struct! {
/// A motor modelled by its windings (SPEC.md 9.1, 9.2), as the step reads it: each axis's
/// windings in state order (the stator, then [`crate::model::machine::Axis::rotor`]),
/// padded to [`AXIS_WINDINGS`] (a padded winding has no resistance and a zero row and column
/// in `L^-1`: its flux stays zero). The source impedance is in the stator's resistance and
/// inductance ([`crate::model::machine::Supply::with_source`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WindingParams<F> {
    /// `L^-1` of the d axis, row-major [1/H].
    pub l_inv_d: [F; 9],
    /// `L^-1` of the q axis, row-major [1/H].
    pub l_inv_q: [F; 9],
    /// `L^-1` of the machine alone (no source impedance: its terminals shorted), d axis.
    pub l_inv_md: [F; 9],
    /// The same, q axis.
    pub l_inv_mq: [F; 9],
    /// `L^-1` in a star-delta starter's star stage (a third of the source inductance), d
    /// axis (zero without a `star_delta` event).
    pub l_inv_sd: [F; 9],
    /// The same, q axis.
    pub l_inv_sq: [F; 9],
    /// The stator's connection at the start: `switch::SUPPLIED`, or `switch::STAR` with a
    /// `star_delta` event.
    pub start_mode: u32,
    /// The d stator's flux with the stator open, `psi_s = open_d . psi_d` (entry 0 zero):
    /// `L_m` times the sum of the rotor currents `L_r^-1 psi_r`.
    pub open_d: [F; AXIS_WINDINGS],
    /// The same, q axis.
    pub open_q: [F; AXIS_WINDINGS],
    /// Switchings in use (each event's start and end, in time order).
    pub n_switches: usize,
    /// When each switching takes effect [s].
    pub switch_t: [F; MAX_SWITCHES],
    /// What it does (`switch::*`).
    pub switch_mode: [u32; MAX_SWITCHES],
    /// The source voltage's scale once supplied.
    pub switch_scale: [F; MAX_SWITCHES],
    /// The source voltage's phase shift once supplied [rad].
    pub switch_jump: [F; MAX_SWITCHES],
    /// The fault's resistance of a `FAULTED_*` switching [ohm].
    pub switch_rf: [F; MAX_SWITCHES],
    /// Events in use (in time order).
    pub n_events: usize,
    /// Each event's metrics window: from its start [s] ...
    pub event_from: [F; MAX_EVENTS],
    /// ... to its end plus its window [s].
    pub event_to: [F; MAX_EVENTS],
    /// Resistances of the d windings, the field's at its run-up value (with the discharge
    /// resistor) [ohm].
    pub r_d: [F; AXIS_WINDINGS],
    /// Resistances of the q windings [ohm].
    pub r_q: [F; AXIS_WINDINGS],
    /// A field winding (d-axis winding 1).
    pub has_field: bool,
    /// The field's own resistance, once on its exciter [ohm].
    pub field_resistance: F,
    /// The field voltage once applied [V].
    pub field_voltage: F,
    /// Motor speed at which the field is applied [rad/s] (infinite without a field).
    pub field_apply_speed: F,
    /// A salient rotor (synchronous or reluctance): one that pulls in.
    pub salient: bool,
    /// Source peak phase voltage `sqrt(2/3) V` [V].
    pub source_voltage: F,
    /// Source angular frequency [rad/s].
    pub w_supply: F,
    /// Pole pairs.
    pub pole_pairs: F,
    /// Phase a's source voltage angle at `t = 0` [rad].
    pub switch_on_angle: F,
    /// Source resistance per phase [ohm].
    pub source_resistance: F,
    /// Source inductance per phase [H].
    pub source_inductance: F,
    /// Rated peak phase current (the current base) [A].
    pub current_base: F,
    /// Rated peak phase voltage (the voltage base) [V].
    pub voltage_base: F,
    /// The run starts running on the supply (`[simulation] start = "running"`) from the
    /// state below, instead of from rest ([`SolverParams::running_state`]).
    pub running: bool,
    /// That start's motor speed [rad/s].
    pub init_speed: F,
    /// Its supply angle from the rotor's d axis [rad] (the step's `theta`).
    pub init_delta: F,
    /// Its fluxes (d windings, then q, padded as `l_inv_d`) [Wb].
    pub init_psi: [F; 2 * AXIS_WINDINGS],
    /// Its twists (per node, referred, as the step's `q`) [rad].
    pub init_q: [F; MAX_NODES],
    /// Its rubber shares of the polynomial couplings' twists (the series solve's memory)
    /// [rad].
    pub init_d: [F; MAX_COUPLINGS],
}
}

impl<F: Real> WindingParams<F> {
    /// The step's values of `w` (zero for the curves model).
    pub fn of(w: Option<&crate::model::machine::Windings>) -> Self {
        let zero = F::zero();
        let mut p = Self {
            l_inv_d: [zero; 9],
            l_inv_q: [zero; 9],
            l_inv_md: [zero; 9],
            l_inv_mq: [zero; 9],
            l_inv_sd: [zero; 9],
            l_inv_sq: [zero; 9],
            start_mode: switch::SUPPLIED,
            open_d: [zero; AXIS_WINDINGS],
            open_q: [zero; AXIS_WINDINGS],
            n_switches: 0,
            switch_t: [zero; MAX_SWITCHES],
            switch_mode: [0; MAX_SWITCHES],
            switch_scale: [zero; MAX_SWITCHES],
            switch_jump: [zero; MAX_SWITCHES],
            switch_rf: [zero; MAX_SWITCHES],
            n_events: 0,
            event_from: [zero; MAX_EVENTS],
            event_to: [zero; MAX_EVENTS],
            r_d: [zero; AXIS_WINDINGS],
            r_q: [zero; AXIS_WINDINGS],
            has_field: false,
            field_resistance: zero,
            field_voltage: zero,
            field_apply_speed: F::infinity(),
            salient: false,
            source_voltage: zero,
            w_supply: zero,
            pole_pairs: zero,
            switch_on_angle: zero,
            source_resistance: zero,
            source_inductance: zero,
            current_base: zero,
            voltage_base: zero,
            running: false,
            init_speed: zero,
            init_delta: zero,
            init_psi: [zero; 2 * AXIS_WINDINGS],
            init_q: [zero; MAX_NODES],
            init_d: [zero; MAX_COUPLINGS],
        };
        let Some(w) = w else {
            return p;
        };
        use crate::model::machine::EventKind;
        let c = w.supply.with_source(&w.circuit);
        let b = c.bases;
        let r = c.resistances(w.run_up_field_factor());
        let nd = c.d.size();
        let inverse = |l: nalgebra::DMatrix<f64>| {
            l.try_inverse()
                .expect("positive inductances: a positive definite matrix")
        };
        // A star-delta change: its instant (the star stage is before it).
        let delta_from = w
            .events
            .iter()
            .find(|e| e.kind == EventKind::StarDelta)
            .map(|e| e.t_s);
        let star_leakage = w.circuit.stator_leakage_h
            + crate::model::machine::STAR_STAGE.impedance_scale * w.supply.inductance_h;
        for (axis, l_inv, l_inv_m, l_inv_s, open, r_ax, off) in [
            (
                &c.d,
                &mut p.l_inv_d,
                &mut p.l_inv_md,
                &mut p.l_inv_sd,
                &mut p.open_d,
                &mut p.r_d,
                0,
            ),
            (
                &c.q,
                &mut p.l_inv_q,
                &mut p.l_inv_mq,
                &mut p.l_inv_sq,
                &mut p.open_q,
                &mut p.r_q,
                nd,
            ),
        ] {
            let full = axis.inductance(c.stator_leakage_h);
            let l = inverse(full.clone());
            let lm = inverse(axis.inductance(w.circuit.stator_leakage_h));
            let ls = delta_from.map(|_| inverse(axis.inductance(star_leakage)));
            let n = axis.size();
            assert!(n <= AXIS_WINDINGS);
            for i in 0..n {
                r_ax[i] = F::c(r[off + i]);
                for j in 0..n {
                    l_inv[i * AXIS_WINDINGS + j] = F::c(l[(i, j)]);
                    l_inv_m[i * AXIS_WINDINGS + j] = F::c(lm[(i, j)]);
                    if let Some(ls) = &ls {
                        l_inv_s[i * AXIS_WINDINGS + j] = F::c(ls[(i, j)]);
                    }
                }
            }
            // Open stator: the rotor block alone; psi_s = L_m sum_k i_k.
            let lr = inverse(full.view((1, 1), (n - 1, n - 1)).into_owned());
            for j in 1..n {
                let s: f64 = (1..n).map(|k| lr[(k - 1, j - 1)]).sum();
                open[j] = F::c(axis.magnetising_h * s);
            }
        }
        // The switchings of the events, and their metrics windows. Before a star-delta
        // change the stator is supplied in star.
        if delta_from.is_some() {
            p.start_mode = switch::STAR;
        }
        let delta_from = delta_from.unwrap_or(f64::NEG_INFINITY);
        let mut sw: Vec<(f64, u32, f64, f64, f64)> = vec![];
        for e in &w.events {
            let end = e.end_s();
            // The star stage's flag on every connection before the change.
            let stage = if e.t_s < delta_from {
                switch::STAR_STAGE
            } else {
                0
            };
            let supplied = switch::SUPPLIED | stage;
            match e.kind {
                EventKind::VoltageDip {
                    retained,
                    phase_jump_rad,
                } => {
                    sw.push((e.t_s, supplied, retained, phase_jump_rad, 0.0));
                    sw.push((end, supplied, 1.0, 0.0, 0.0));
                }
                EventKind::ShortCircuit {
                    reconnect,
                    line_to_line,
                    resistance_ohm,
                } => {
                    // A bolted three-phase fault is the shorted stator; the others need the
                    // source's currents (`switch::FAULTED_*`, never in a star stage: the
                    // scenario refuses them there).
                    let mode = if line_to_line {
                        switch::FAULTED_BC
                    } else if resistance_ohm > 0.0 {
                        switch::FAULTED_ABC
                    } else {
                        switch::SHORTED | stage
                    };
                    sw.push((e.t_s, mode, 1.0, 0.0, resistance_ohm));
                    let after = if reconnect {
                        supplied
                    } else {
                        switch::OPEN | stage
                    };
                    sw.push((end, after, 1.0, 0.0, 0.0));
                }
                EventKind::Interruption => {
                    sw.push((e.t_s, switch::OPEN | stage, 0.0, 0.0, 0.0));
                    sw.push((end, supplied, 1.0, 0.0, 0.0));
                }
                EventKind::StarDelta => {
                    sw.push((e.t_s, switch::OPEN, 0.0, 0.0, 0.0));
                    sw.push((end, switch::SUPPLIED, 1.0, 0.0, 0.0));
                }
                EventKind::FieldApply => sw.push((e.t_s, switch::FIELD, 0.0, 0.0, 0.0)),
            }
        }
        sw.sort_by(|a, b| a.0.total_cmp(&b.0));
        assert!(sw.len() <= MAX_SWITCHES && w.events.len() <= MAX_EVENTS);
        p.n_switches = sw.len();
        for (k, (t, m, s, j, rf)) in sw.into_iter().enumerate() {
            p.switch_t[k] = F::c(t);
            p.switch_mode[k] = m;
            p.switch_scale[k] = F::c(s);
            p.switch_jump[k] = F::c(j);
            p.switch_rf[k] = F::c(rf);
        }
        p.n_events = w.events.len();
        for (k, e) in w.events.iter().enumerate() {
            p.event_from[k] = F::c(e.t_s);
            p.event_to[k] = F::c(e.window_end_s());
        }
        if let (Some(f), Some(v)) = (c.d.field, w.field_voltage()) {
            p.has_field = true;
            p.field_resistance = F::c(f.resistance_ohm);
            p.field_voltage = F::c(v);
            // A field_apply event replaces the speed rule.
            let by_event = w.events.iter().any(|e| e.kind == EventKind::FieldApply);
            p.field_apply_speed = if by_event {
                F::infinity()
            } else {
                F::c(w.field_apply_speed_pu * b.synchronous_speed())
            };
        }
        p.salient = c.kind.salient();
        p.source_voltage = F::c(w.supply.peak_phase_voltage());
        p.w_supply = F::c(w.supply.omega());
        p.pole_pairs = F::c(f64::from(b.pole_pairs));
        p.switch_on_angle = F::c(w.supply.switch_on_angle_rad);
        p.source_resistance = F::c(w.supply.resistance_ohm);
        p.source_inductance = F::c(w.supply.inductance_h);
        p.current_base = F::c(b.current());
        p.voltage_base = F::c(b.voltage());
        p
    }
}

crate::model::real::recast_struct! {
/// Everything one start-up integration needs, in float type `F` (SI units, referred).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverParams<F> {
    /// Nodes in use: train nodes then rings.
    pub n_nodes: usize,
    /// Train nodes (the first `n_train` nodes).
    pub n_train: usize,
    /// Parent node of each node (`parent[0] = 0`, unused).
    pub parent: [usize; MAX_NODES],
    /// Referred node inertias [kg m^2].
    pub inertia: [F; MAX_NODES],
    /// Share of the load torque on each node.
    pub load_share: [F; MAX_NODES],
    /// Referred linear stiffness of the element into each node [N m/rad] (a coupling's
    /// linearised series stiffness, unused by its own torque law).
    pub stiffness: [F; MAX_NODES],
    /// Referred constant damping of the element into each node [N m s/rad] (explicit plus
    /// stiffness-proportional).
    pub damping: [F; MAX_NODES],
    /// Referred `K'/M` of a magnifier-law element [N m/rad] (0: none).
    pub magnifier_stiffness: [F; MAX_NODES],
    /// Damping frequency floor `2 pi f_floor` of each element [rad/s].
    pub damping_floor_rad_s: [F; MAX_NODES],
    /// Speed ratio of each element's shaft.
    pub ratio: [F; MAX_NODES],
    /// Coupling slot of each element ([`NO_COUPLING`] for a linear element).
    pub coupling_slot: [usize; MAX_NODES],
    /// Couplings in use.
    pub n_couplings: usize,
    /// Coupling slots.
    pub couplings: [CouplingParams<F>; MAX_COUPLINGS],
    /// Child node of the main coupling element.
    pub main: usize,
    /// `J'_sub / J'_tot` of each element: the referred inertia beyond it, rings included.
    pub sub_inertia_fraction: [F; MAX_NODES],
    /// For a ring node: whether it sits beyond the main coupling (the far side).
    pub far_side: [bool; MAX_NODES],
    /// S-N curves in use (slot 0 the main coupling's).
    pub n_fatigue: usize,
    /// S-N curves.
    pub fatigue: [FatigueParams<F>; MAX_FATIGUE],
    /// Average motor torque `s_avg T_r Tavg(n)` [N m], descending in per-unit speed.
    pub torque_avg: Shifted<F>,
    /// Oscillating amplitude `s_osc T_r Tosc(n)` [N m].
    pub torque_osc: Shifted<F>,
    /// Load torque `s_L T_r TL(n)` [N m].
    pub torque_load: Shifted<F>,
    /// Rated torque `T_r` [N m].
    pub rated_torque: F,
    /// Synchronous speed `w_syn` [rad/s].
    pub w_syn: F,
    /// Twice the line angular frequency `2 w_l` [rad/s].
    pub two_w_line: F,
    /// Number of poles `p`.
    pub poles: F,
    /// Time step [s] (adaptive: the first step).
    pub dt: F,
    /// Error-controlled steps ([`crate::solver`] docs, "Step control").
    pub adaptive: bool,
    /// Substeps of one step: 1, the average-acceleration step; 5, that step composed in
    /// Suzuki's fractal (order 4).
    pub stages: u32,
    /// The explicit step (`integrator = "rk4"`, [`crate::solver`] docs, "Explicit step").
    pub explicit: bool,
    /// Smallest step `dt_max / 2^levels` [s]: the time quantum, `t = ticks dt_min` (fixed
    /// steps: `dt`).
    pub dt_min: F,
    /// Step levels: steps are `dt_min 2^k`, `k = 0 ..= levels` (fixed steps: 0).
    pub levels: u32,
    /// Level of the first step (`dt = dt_min 2^level0`).
    pub level0: u32,
    /// Local error tolerance per step (relative to [`SolverParams::err_inv_scale`]).
    pub step_tol: F,
    /// Largest adaptive step times `|w_exc|`: `2 pi / steps_per_excitation_cycle` [rad].
    pub exc_cap: F,
    /// Inverse error scale of each generalised coordinate: node 0 the excitation phase
    /// (`poles`, per radian of motor angle), a train element its twist at rated torque
    /// (`K'/T_r`), a ring the main coupling's (rings deflect as much as the coupling they tame).
    pub err_inv_scale: [F; MAX_NODES],
    /// End time [s].
    pub t_end: F,
    /// Pull-in motor speed [rad/s].
    pub w_pullin: F,
    /// Motor speed at which `f_exc` meets the base natural frequency [rad/s] (infinite if never).
    pub w_cross: F,
    /// Relative Newton tolerance.
    pub newton_tol: F,
    /// Newton iteration bound.
    pub newton_max_iter: u32,
    /// Reference acceleration of the Newton test, `T_r / J'_train` [rad/s^2].
    pub a_ref: F,
    /// Threshold of the dynamic torque for `transient_duration_s` [N m] (0.5 T_r).
    pub transient_threshold: F,
    /// Rubber deflection beyond which the fit is not trusted [rad].
    pub fit_range_rad: F,
    /// The motor is modelled by its windings (`windings`), not by its torque curves.
    pub has_windings: bool,
    /// The windings (zero for the curves model).
    pub windings: WindingParams<F>,
    /// The motor node is driven by a drive's speed loop and pulsating torques
    /// (`[drive.ramp]`), not by its torque curves.
    pub has_drive: bool,
    /// The drive (zero without one).
    pub drive: DriveParams<F>,
}
}

use super::drive::{MAX_RAMP_COMPONENTS as RC, MAX_RAMP_POINTS as RP};

crate::model::real::recast_struct! {
/// A drive's speed-controlled ramp as the step reads it ([`super::drive::Ramp`], issue 23
/// item 4). The motor node carries
///
/// ```text
/// T_m = K_p (w_ref(t) - w_0) + K_i z + sum_c A_c(w_ref(t)) sin(phi_c(t)),   z' = w_ref(t) - w_0
/// w_ref(t) = w_from + alpha min(t, t_ramp)
/// phi_c' = |a_c + b_c w_ref(t)|,  phi_c(0) = 0
/// ```
///
/// **The components' frequencies follow the reference**, `w_ref`, the frequency the drive's
/// modulator synthesises (a PWM inverter's; an LCI's follows the rotor, whose mean speed
/// tracks the ramp with no steady error under a PI, while its torsional vibration would
/// modulate a component's phase by `b_c` times the motor's vibratory angle, of the order of
/// 1e-3 rad here): so each phase is a function of time, integrated exactly over every step
/// (`|a + b w_ref|` is piecewise linear in `t`), carried wrapped, and the drive's torques are
/// forcing, not unknowns of Newton. The amplitudes are read at the reference speed too.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveParams<F> {
    /// Components in use.
    pub n_comp: usize,
    /// The reference at `t = 0` [rad/s].
    pub w_from: F,
    /// Its acceleration on the ramp, signed [rad/s^2].
    pub alpha: F,
    /// The ramp's duration [s] (the reference holds after it).
    pub t_ramp: F,
    /// `K_p` [N m s/rad] and `K_i` [N m/rad] ([`super::drive::Ramp::gains`]).
    pub kp: F,
    /// `K_i` [N m/rad].
    pub ki: F,
    /// The loop's integral at `t = 0` [rad]: `K_i z_0` carries the load at `w_from` and
    /// accelerates the rigid train at `alpha`.
    pub z0: F,
    /// Each component's `a_c = 2 pi a` [rad/s] and `b_c = b p_p` [-]: its angular frequency
    /// is `|a_c + b_c w|` at motor speed `w` [rad/s].
    pub a: [F; RC],
    /// Each component's `b_c` [-].
    pub b: [F; RC],
    /// Each component's amplitude table: points in use, speeds [rad/s] ascending and
    /// amplitudes [N m] (linear between, the end values beyond).
    pub n_pts: [usize; RC],
    /// The tables' speeds [rad/s].
    pub amp_w: [[F; RP]; RC],
    /// The tables' amplitudes [N m].
    pub amp_nm: [[F; RP]; RC],
    /// The start's twists (per node, referred) [rad] and polynomial rubbers' shares [rad]:
    /// every element carrying the loads beyond it at `w_from` and the torque that
    /// accelerates the inertia beyond it at `alpha`.
    pub init_q: [F; MAX_NODES],
    /// The start's polynomial rubber shares [rad].
    pub init_d: [F; MAX_COUPLINGS],
}
}

impl<F: Real> DriveParams<F> {
    /// No drive.
    pub fn zero() -> Self {
        let z = F::zero();
        Self {
            n_comp: 0,
            w_from: z,
            alpha: z,
            t_ramp: z,
            kp: z,
            ki: z,
            z0: z,
            a: [z; RC],
            b: [z; RC],
            n_pts: [0; RC],
            amp_w: [[z; RP]; RC],
            amp_nm: [[z; RP]; RC],
            init_q: [z; MAX_NODES],
            init_d: [z; MAX_COUPLINGS],
        }
    }

    /// The drive of `t` (its `[drive.ramp]`), the start's state left at zero
    /// ([`SolverParams::ramp_state`] fills it).
    fn of(t: &Train) -> Self {
        let mut d = Self::zero();
        let Some(dr) = t.drive.as_ref() else {
            return d;
        };
        let Some(r) = dr.ramp.as_ref() else {
            return d;
        };
        use super::drive::{Amplitude, RAD_S_PER_RPM};
        let tr = t.motor.rated_torque_nm();
        let (kp, ki) = r.gains(t.total_inertia());
        d.n_comp = dr.components.len();
        d.w_from = F::c(r.from_rpm * RAD_S_PER_RPM);
        d.alpha = F::c(r.acceleration_rad_s2());
        d.t_ramp = F::c(r.ramp_s());
        d.kp = F::c(kp);
        d.ki = F::c(ki);
        for (c, comp) in dr.components.iter().enumerate() {
            let (a, b) = dr.line(comp);
            d.a[c] = F::c(2.0 * std::f64::consts::PI * a);
            d.b[c] = F::c(b * dr.pole_pairs as f64);
            let pts: Vec<(f64, f64)> = match &comp.amplitude_pct {
                Amplitude::Constant(v) => vec![(0.0, *v)],
                Amplitude::Table(p) => p.clone(),
            };
            d.n_pts[c] = pts.len();
            for (k, (n, pct)) in pts.into_iter().enumerate() {
                d.amp_w[c][k] = F::c(n * RAD_S_PER_RPM);
                d.amp_nm[c][k] = F::c(pct / 100.0 * tr);
            }
        }
        d
    }

    /// The reference speed at `t` [rad/s].
    #[inline(always)]
    pub fn w_ref(&self, t: F) -> F {
        self.w_from + self.alpha * t.max(F::zero()).min(self.t_ramp)
    }

    /// Component `c`'s amplitude at reference speed `w` [N m].
    #[inline(always)]
    pub fn amplitude(&self, c: usize, w: F) -> F {
        let (xs, ys, n) = (&self.amp_w[c], &self.amp_nm[c], self.n_pts[c]);
        if n == 1 || w <= xs[0] {
            return ys[0];
        }
        for k in 1..n {
            if w <= xs[k] {
                return ys[k - 1] + (ys[k] - ys[k - 1]) * (w - xs[k - 1]) / (xs[k] - xs[k - 1]);
            }
        }
        ys[n - 1]
    }

    /// Component `c`'s phase advance over the `h` seconds from `t0`, `int |a_c + b_c w_ref| dt`
    /// [rad] (`h < 0`: negative, a composed step's backward substep), exact: the integrand is
    /// piecewise linear, split where the reference stops and where it folds at zero. The
    /// step's length is `h` itself, not a difference of two instants: in `f32` an instant of
    /// tens of seconds carries an ulp of a few microseconds, which a difference would put
    /// into every step's advance (a random walk of the phase), while the instant only sets
    /// the frequency read.
    #[inline(always)]
    pub fn phase_advance(&self, c: usize, t0: F, h: F) -> F {
        let tr = self.t_ramp;
        if (t0 - tr) * (t0 + h - tr) < F::zero() {
            let h1 = tr - t0;
            return self.linear_advance(c, t0, h1) + self.linear_advance(c, tr, h - h1);
        }
        self.linear_advance(c, t0, h)
    }

    /// [`DriveParams::phase_advance`] over an interval on which the reference is linear.
    #[inline(always)]
    fn linear_advance(&self, c: usize, t0: F, h: F) -> F {
        let g0 = self.a[c] + self.b[c] * self.w_ref(t0);
        let g1 = self.a[c] + self.b[c] * self.w_ref(t0 + h);
        let half = F::c(0.5);
        if g0 * g1 >= F::zero() {
            h * half * (g0.abs() + g1.abs())
        } else {
            // The line folds inside: two triangles.
            h * half * (g0 * g0 + g1 * g1) / (g0 - g1).abs()
        }
    }
}

/// Speed scale of the `tanh` that removes the load's jump at standstill [rad/s].
pub const LOAD_TANH_SPEED: f64 = 0.1;

/// The state a run of a train starts from with `[simulation] start = "running"`: the motor
/// in its steady state on the supply ([`crate::model::machine::RunningPoint`]) and the train
/// turning with it at that speed, every element twisted by the torque it carries (the loads
/// of the nodes beyond it, at that speed), no twist rate and no absorber deflection.
///
/// **The first switching on the step grid.** A switching is taken at the step end nearest
/// its time, so a run at steps of `dt` meets an event up to `dt/2` early or late: a first
/// order error in the event's instant, which a fault's peak torque feels (measured on
/// `sync-fault-bc`: the coupling's peak in the fault's window moves by 2.8e-4 when the fault
/// comes 50 us later, against the accuracy target's 1e-3). A steady start has no instant of
/// its own, so the run starts at the
/// instant `shift` of the steady solution's time that puts the first switching on a tick
/// (`t_s - shift = k dt_q`, `dt_q` the step quantum): every event's time and metrics window
/// moves by `-shift` and the supply's angle at `t = 0` by `w shift`, so the event meets the
/// same supply phase and rotor position, exactly, on every step grid that `dt_q` divides
/// (the fine reference's among them). Later switchings land on ticks where their distance
/// from the first is a multiple of `dt_q` (a fault's duration of 0.1 s at 50 us steps), else
/// at the nearest tick as in a start from rest. A start from rest is not shifted: its
/// instant 0 is the supply's closing.
#[derive(Clone, Debug, PartialEq)]
pub struct RunningState {
    /// The machine's operating point.
    pub point: crate::model::machine::RunningPoint,
    /// Its fluxes padded as [`WindingParams::init_psi`] [Wb].
    pub psi: [f64; 2 * AXIS_WINDINGS],
    /// The twists (per node, referred) [rad].
    pub q: [f64; MAX_NODES],
    /// The polynomial couplings' rubber shares [rad].
    pub d: [f64; MAX_COUPLINGS],
    /// The instant of the steady solution the run starts at [s] (see above).
    pub shift_s: f64,
    /// The torque each element carries (per node, referred) [N m].
    pub torque_nm: [f64; MAX_NODES],
}

impl SolverParams<f64> {
    /// Node `i`'s share of the load at motor speed `w` [rad/s] (all speeds referred to the
    /// motor's), as the step takes it: the load curve clipped to its range, the `tanh` at
    /// standstill.
    fn node_load(&self, i: usize, w: f64) -> f64 {
        let x = (w / self.w_syn).clamp(TORQUE_CURVE_RANGE.0, TORQUE_CURVE_RANGE.1);
        self.load_share[i] * self.torque_load.eval_d(x).0 * (w / LOAD_TANH_SPEED).tanh()
    }

    /// The twists (per node, referred) and the polynomial rubbers' shares under the element
    /// torques `torque` (per node, referred) [rad]: a linear element's twist is its torque
    /// over its stiffness; a polynomial rubber's share solves its curve for the coupling's
    /// torque (Newton), and the gear mesh in series takes that torque over its stiffness.
    fn twists(&self, torque: &[f64; MAX_NODES]) -> ([f64; MAX_NODES], [f64; MAX_COUPLINGS]) {
        let p = self;
        let mut q = [0.0; MAX_NODES];
        let mut d = [0.0; MAX_COUPLINGS];
        for i in 1..p.n_nodes {
            let slot = p.coupling_slot[i];
            if slot != NO_COUPLING && p.couplings[slot].polynomial {
                let cp = &p.couplings[slot];
                let nr = p.ratio[i];
                let own = torque[i] / nr;
                let poly = super::curves::Poly::of(&cp.rubber_poly);
                let mut x = own / cp.rubber_stiffness;
                for _ in 0..100 {
                    let (tr, kr, _) = super::coupling::rubber_torque(&poly, x);
                    let dx = (tr - own) / kr;
                    x -= dx;
                    if dx.abs() <= 1e-15 * x.abs().max(1e-12) {
                        break;
                    }
                }
                d[slot] = x;
                q[i] = (x + own / cp.gear_stiffness) / nr;
            } else {
                q[i] = torque[i] / p.stiffness[i];
            }
        }
        (q, d)
    }

    /// The ramp's start ([`DriveParams`]): the train turning at `w_from`, every element
    /// carrying the loads beyond it at that speed and the torque that accelerates the inertia
    /// beyond it at the ramp's `alpha` (the rigid train's state on the ramp), and the loop's
    /// integral `z_0` that supplies the whole load and acceleration torque: `(q, d, z_0)`.
    pub fn ramp_state(t: &Train) -> ([f64; MAX_NODES], [f64; MAX_COUPLINGS], f64) {
        let p = Self::build(t);
        let n = p.n_nodes;
        let w = p.drive.w_from;
        let mut torque = [0.0; MAX_NODES];
        for (i, t) in torque.iter_mut().enumerate().take(n).skip(1) {
            *t = p.node_load(i, w) + p.inertia[i] * p.drive.alpha;
        }
        let total = torque[1..n].iter().sum::<f64>() + p.inertia[0] * p.drive.alpha;
        for i in (1..n).rev() {
            let pa = p.parent[i];
            if pa != 0 {
                torque[pa] += torque[i];
            }
        }
        let (q, d) = p.twists(&torque);
        (q, d, total / p.drive.ki)
    }

    /// The running start of `t` ([`RunningState`]). The load is the step's own: every
    /// node's share of the load curve at the motor's speed (all speeds referred to the
    /// motor's). A linear element's twist is its torque over its stiffness; a polynomial
    /// rubber's share solves its curve for the coupling's torque (Newton), and the gear
    /// mesh in series takes that torque over its stiffness. `Err` without a winding model or
    /// where the machine cannot carry the load on its supply.
    pub fn running_state(t: &Train) -> crate::error::Result<RunningState> {
        let Some(w) = t.motor.windings.as_ref() else {
            return Err(crate::error::invalid(
                "simulation.start",
                "\"running\"",
                "\"rest\" for a motor modelled by its torque curves (model = \"curves\")",
            ));
        };
        let p = Self::build(t);
        let n = p.n_nodes;
        let share = |i: usize, wm: f64| p.node_load(i, wm);
        let load = |wm: f64| (1..n).map(|i| share(i, wm)).sum::<f64>();
        let dt_q = p.quantum();
        let shift_s = if p.windings.n_switches > 0 {
            let t1 = p.windings.switch_t[0];
            t1 - (t1 / dt_q - 0.5).ceil().max(1.0) * dt_q
        } else {
            0.0
        };
        let point = w.running_point(&load, shift_s)?;
        let mut torque = [0.0; MAX_NODES];
        for (i, t) in torque.iter_mut().enumerate().take(n).skip(1) {
            *t = share(i, point.speed_rad_s);
        }
        for i in (1..n).rev() {
            let pa = p.parent[i];
            if pa != 0 {
                torque[pa] += torque[i];
            }
        }
        let (q, d) = p.twists(&torque);
        let nd = w.circuit.d.size();
        let mut psi = [0.0; 2 * AXIS_WINDINGS];
        for (k, &x) in point.psi.iter().enumerate() {
            let at = if k < nd { k } else { AXIS_WINDINGS + k - nd };
            psi[at] = x;
        }
        Ok(RunningState {
            point,
            psi,
            q,
            d,
            shift_s,
            torque_nm: torque,
        })
    }
}

impl<F: Real> SolverParams<F> {
    /// Flattens a train into the integrator's parameters.
    ///
    /// The train must fit the capacity ([`MAX_TRAIN_NODES`], [`MAX_RINGS`], [`MAX_COUPLINGS`],
    /// [`MAX_FATIGUE`]), and a running start must have its operating point
    /// ([`SolverParams::running_state`]); the scenario resolution refuses one that does not.
    pub fn from_train(t: &Train) -> Self {
        let mut p = Self::build(t);
        if p.has_drive {
            let (q, d, z0) = SolverParams::<f64>::ramp_state(t);
            p.drive.init_q = q.map(F::c);
            p.drive.init_d = d.map(F::c);
            p.drive.z0 = F::c(z0);
        }
        if p.has_windings && t.simulation.running_start {
            let r = SolverParams::<f64>::running_state(t)
                .expect("a resolved train has its running point (scenario resolution)");
            let w = &mut p.windings;
            w.running = true;
            w.init_speed = F::c(r.point.speed_rad_s);
            w.init_delta = F::c(r.point.delta_rad);
            w.init_psi = r.psi.map(F::c);
            w.init_q = r.q.map(F::c);
            w.init_d = r.d.map(F::c);
            w.switch_on_angle = F::c(r.point.supply_angle_rad);
            let shift = F::c(r.shift_s);
            for k in 0..w.n_switches {
                w.switch_t[k] = w.switch_t[k] - shift;
            }
            for e in 0..w.n_events {
                w.event_from[e] = w.event_from[e] - shift;
                w.event_to[e] = w.event_to[e] - shift;
            }
        }
        p
    }

    /// [`SolverParams::from_train`] from rest.
    fn build(t: &Train) -> Self {
        let zero = F::zero();
        let m = &t.motor;
        let tr = m.rated_torque_nm();
        let w_syn = m.w_syn();
        let n_train = t.nodes.len();
        let n_nodes = n_train + t.rings.len();
        assert!(n_train <= MAX_TRAIN_NODES && t.rings.len() <= MAX_RINGS);
        let (lo, hi) = TORQUE_CURVE_RANGE;
        let curve = |p: &Poly8, s: f64| Shifted::new(&p.scaled(tr * s), lo, hi);
        let w_cross = match t.base_frequency_hz().and_then(|f| t.crossing_speed_pu(f)) {
            Some(n) => n * w_syn,
            None => f64::INFINITY,
        };
        let empty_poly = Shifted::new(&Poly8([0.0; 9]), -1.0, 1.0);
        let empty_coupling = CouplingParams {
            node: 0,
            gear_stiffness: zero,
            gear_damping_inv: zero,
            polynomial: false,
            rubber_stiffness: zero,
            rubber_poly: empty_poly,
            inv_magnifier: zero,
        };
        // A rainflow slot: the element's S-N curve (damage) or only its vibratory rating
        // (cycles counted against T_KW, the curve's values unused); T_KW [N m, own shaft] as
        // the referred p.u. amplitude the slot counts in.
        let fat = |e: usize, f: Option<&super::Fatigue>| {
            let el = &t.elements[e];
            let vib = el
                .ratings
                .vibratory_torque_nm
                .map_or(0.0, |v| v * t.element_ratio(e) / tr);
            let d = super::Fatigue {
                basquin_exponent: 1.0,
                reference_cycles: 1.0,
                reference_amplitude_pu: 1.0,
                endurance_limit_pu: 0.0,
                mean_stress: super::MeanStress::None,
                ultimate_pu: 0.0,
            };
            let g = f.unwrap_or(&d);
            FatigueParams {
                node: el.to,
                basquin_exponent: F::c(g.basquin_exponent),
                reference_cycles: F::c(g.reference_cycles),
                reference_amplitude_pu: F::c(g.reference_amplitude_pu),
                endurance_limit_pu: F::c(g.endurance_limit_pu),
                mean_stress: F::c(g.mean_stress.code()),
                ultimate_pu: F::c(g.ultimate_pu),
                has_sn: F::c(f.is_some() as u8 as f64),
                vibratory_pu: F::c(vib),
            }
        };
        let main = t.elements[t.main_coupling].to;
        let mut p = Self {
            n_nodes,
            n_train,
            parent: [0; MAX_NODES],
            inertia: [zero; MAX_NODES],
            load_share: [zero; MAX_NODES],
            stiffness: [zero; MAX_NODES],
            damping: [zero; MAX_NODES],
            magnifier_stiffness: [zero; MAX_NODES],
            damping_floor_rad_s: [F::one(); MAX_NODES],
            ratio: [F::one(); MAX_NODES],
            coupling_slot: [NO_COUPLING; MAX_NODES],
            n_couplings: 0,
            couplings: [empty_coupling; MAX_COUPLINGS],
            main,
            sub_inertia_fraction: [zero; MAX_NODES],
            far_side: [false; MAX_NODES],
            n_fatigue: 1,
            fatigue: [fat(t.main_coupling, Some(&t.fatigue)); MAX_FATIGUE],
            torque_avg: curve(&m.average, m.average_torque_scale),
            torque_osc: curve(&m.oscillating, m.oscillating_torque_scale),
            torque_load: curve(&m.load, m.load_torque_scale),
            rated_torque: F::c(tr),
            w_syn: F::c(w_syn),
            two_w_line: F::c(4.0 * std::f64::consts::PI * m.line_frequency_hz),
            poles: F::c(m.poles as f64),
            dt: F::c(t.simulation.dt_s),
            adaptive: t.simulation.adaptive,
            stages: t.simulation.integrator.stages(),
            explicit: t.simulation.integrator.explicit(),
            dt_min: F::c(t.simulation.dt_min_s),
            levels: t.simulation.levels,
            level0: (t.simulation.dt_s / t.simulation.dt_min_s).log2().round() as u32,
            step_tol: F::c(t.simulation.step_tolerance),
            exc_cap: F::c(std::f64::consts::TAU / t.simulation.steps_per_excitation_cycle),
            err_inv_scale: [zero; MAX_NODES],
            t_end: F::c(t.simulation.t_end_s),
            w_pullin: F::c(t.simulation.pullin_speed_pu * w_syn),
            w_cross: F::c(w_cross),
            newton_tol: F::c(t.simulation.newton_tolerance.max(F::epsilon().f64() * 16.0)),
            newton_max_iter: t.simulation.newton_max_iterations,
            a_ref: F::c(tr / t.train_inertia()),
            transient_threshold: F::c(0.5 * tr),
            fit_range_rad: F::c(FIT_RANGE_DEG / DEG_PER_RAD),
            has_windings: m.windings.is_some(),
            windings: WindingParams::of(m.windings.as_ref()),
            has_drive: t.drive.as_ref().is_some_and(|d| d.ramp.is_some()),
            drive: DriveParams::of(t),
        };
        if p.has_drive {
            // The speed loop drives the motor: no slip excitation (every magnifier law at its
            // floor, the element's own mode: `scenario::resolve::mode_floors`), no pull-in
            // and no crossing of a falling excitation.
            p.two_w_line = zero;
            p.w_pullin = F::infinity();
            p.w_cross = F::infinity();
        }
        if p.has_windings {
            // The run goes on after synchronism (an event may follow): no pull-in speed ends
            // it; the pull-in time is synchronism reached and held (SPEC.md 9.1).
            p.w_pullin = F::infinity();
        }
        let j_tot = t.total_inertia();
        let beta = t.stiffness_proportional_damping_s;
        for (i, n) in t.nodes.iter().enumerate() {
            p.inertia[i] = F::c(n.referred_inertia());
            p.load_share[i] = F::c(n.load_share);
            p.parent[i] = n.parent.unwrap_or(0);
        }
        for (e, el) in t.elements.iter().enumerate() {
            let i = el.to;
            let n_e = t.element_ratio(e);
            let n2 = n_e * n_e;
            p.ratio[i] = F::c(n_e);
            p.stiffness[i] = F::c(n2 * el.linear_stiffness());
            p.damping[i] = F::c(n2 * (el.damping_nms_per_rad + beta * el.linear_stiffness()));
            p.damping_floor_rad_s[i] = F::c(2.0 * std::f64::consts::PI * el.damping_floor_hz);
            p.sub_inertia_fraction[i] = F::c(t.subtree_inertia(i) / j_tot);
            match &el.kind {
                ElementKind::Coupling(c) => {
                    let s = p.n_couplings;
                    p.n_couplings += 1;
                    p.coupling_slot[i] = s;
                    let (polynomial, rubber_poly) = match c.rubber_shifted() {
                        Some(poly) => (true, poly),
                        None => (false, empty_poly),
                    };
                    p.couplings[s] = CouplingParams {
                        node: i,
                        gear_stiffness: F::c(c.gear_stiffness_nm_per_rad),
                        gear_damping_inv: F::c(c.gear_damping_nms_per_rad.map_or(0.0, |c| 1.0 / c)),
                        polynomial,
                        rubber_stiffness: F::c(c.linear_rubber_stiffness()),
                        rubber_poly,
                        inv_magnifier: F::c(1.0 / c.dynamic_magnifier),
                    };
                    p.damping_floor_rad_s[i] =
                        F::c(2.0 * std::f64::consts::PI * c.damping_floor_hz);
                }
                _ => {
                    if let Some(mag) = el.dynamic_magnifier {
                        p.magnifier_stiffness[i] = F::c(n2 * el.stiffness_nm_per_rad / mag);
                    }
                }
            }
            if e != t.main_coupling
                && (el.fatigue.is_some() || el.ratings.vibratory_torque_nm.is_some())
            {
                p.fatigue[p.n_fatigue] = fat(e, el.fatigue.as_ref());
                p.n_fatigue += 1;
            }
        }
        for (r, ring) in t.rings.iter().enumerate() {
            let i = n_train + r;
            let (j, k, c) = t.ring_referred(ring);
            p.parent[i] = ring.node;
            p.inertia[i] = F::c(j);
            p.stiffness[i] = F::c(k);
            p.damping[i] = F::c(c);
            p.ratio[i] = F::c(t.nodes[ring.node].speed_ratio);
            p.sub_inertia_fraction[i] = F::c(j / j_tot);
            p.far_side[i] = !t.ring_on_motor_side(ring);
        }
        p.err_inv_scale[0] = p.poles;
        for i in 1..n_nodes {
            let k = if i < n_train {
                p.stiffness[i]
            } else {
                p.stiffness[main]
            };
            p.err_inv_scale[i] = k / p.rated_torque;
        }
        p
    }

    /// The step's wrapped phase `(w, k)`: it advances by `k (w dt - dphi_0)` over a step
    /// (`dphi_0` the motor node's angle increment). The curves model's excitation phase
    /// (`w_syn`, the poles: twice the slip angle), or a winding model's supply angle from the
    /// rotor's d axis (the supply's synchronous speed, the pole pairs).
    pub fn phase_rate(&self) -> (F, F) {
        if self.has_windings {
            (
                self.windings.w_supply / self.windings.pole_pairs,
                self.windings.pole_pairs,
            )
        } else {
            (self.w_syn, self.poles)
        }
    }

    /// The time quantum: `dt_min` with adaptive steps, `dt` with fixed ones.
    pub fn quantum(&self) -> F {
        if self.adaptive {
            self.dt_min
        } else {
            self.dt
        }
    }

    /// The element-into-node indices `1 .. n_train` of the train elements.
    pub fn train_elements(&self) -> std::ops::Range<usize> {
        1..self.n_train
    }

    /// The ring node indices.
    pub fn ring_nodes(&self) -> std::ops::Range<usize> {
        self.n_train..self.n_nodes
    }

    /// The S-N slot of the element into node `i`, if it has one.
    pub fn fatigue_slot(&self, i: usize) -> Option<usize> {
        (0..self.n_fatigue).find(|&s| self.fatigue[s].node == i)
    }

    /// Whether any coupling has a polynomial rubber.
    pub fn any_polynomial(&self) -> bool {
        self.couplings[..self.n_couplings]
            .iter()
            .any(|c| c.polynomial)
    }
}

impl<F: Real> SolverParams<F> {
    /// Every float rounded to another float type (the `f32` mirror of the `f64` reference).
    pub fn cast<G: Real>(&self) -> SolverParams<G> {
        let mut p: SolverParams<G> = super::real::Recast::<G>::recast(self);
        p.newton_tol = p.newton_tol.max(G::epsilon() * G::c(16.0));
        p
    }
}
