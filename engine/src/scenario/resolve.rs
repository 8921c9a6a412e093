//! Resolution of the motor, the couplings, the integration settings and the S-N curves, and
//! the whole scenario ([`resolve`]); the train itself is resolved in `tree`.

use super::check::{check_rubber_curve, non_negative, poly, positive, within};
use super::schema::*;
use super::tree;
use crate::error::{invalid, Result};
use crate::model::curves::{TABLE1_AVG, TABLE1_LOAD, TABLE1_OSC, TABLE2_TORQUE_KNM};
use crate::model::{
    Coupling, Fatigue, Integrator, MeanStress, Motor, Ratings, Rubber, Simulation, Train,
};

/// Validates every value of `s` and resolves it into a [`Train`].
pub(super) fn resolve(s: &Scenario) -> Result<Train> {
    tree::check_form(s)?;
    let mut motor = motor_and_supply(s)?;
    // A drive's ramp has no excitation at twice the line frequency: its step is bounded by
    // its components instead (`drive_ramp`).
    let has_ramp = s.drive.as_ref().is_some_and(|d| d.ramp.is_some());
    let f_exc = if has_ramp {
        0.0
    } else {
        motor.line_frequency_hz
    };
    let simulation = simulation(&s.simulation, f_exc)?;
    let events = super::windings::events(&s.events, motor.windings.as_ref(), simulation.t_end_s)?;
    if let Some(w) = motor.windings.as_mut() {
        w.events = events;
        super::windings::check_fault_resistances(w, simulation.dt_s)?;
    }
    let fatigue = fatigue("fatigue", &s.fatigue)?;
    let drive = s
        .drive
        .as_ref()
        .map(|d| super::drive::resolve(d, motor.poles, motor.line_frequency_hz))
        .transpose()?;
    let mut t = tree::train(s, motor, simulation, fatigue)?;
    t.drive = drive;
    let ramp = t.drive.as_ref().and_then(|d| d.ramp.clone());
    if let Some(r) = &ramp {
        t.simulation.t_end_s = r.duration_s();
    }
    if t.motor.windings.is_some() || ramp.is_some() {
        mode_floors(s, &mut t)?;
    }
    if let Some(r) = &ramp {
        drive_ramp(s, &t, r)?;
    }
    if t.simulation.running_start {
        running_start(&t)?;
    }
    composed_step(&t)?;
    explicit_step(&t)?;
    Ok(t)
}

/// A motor modelled by its windings, or a drive's ramp (no slip excitation at all: the law's
/// frequency is the floor throughout, [`drive_ramp`]): the magnifier law's floor of every
/// `[[train.element]]`
/// that has the law and no `damping_floor_hz` of its own is the natural frequency of the mode
/// whose strain energy is most in that element (the train with its rings, rubbers at their
/// linear or linearised stiffness), not 1 Hz.
///
/// The law `C = K/(M w_d)` takes `w_d` at the excitation, twice the slip frequency, and SPEC.md
/// section 1's floor of 1 Hz only keeps it finite at synchronism: right for the paper's
/// run-up on its torque curves, whose excitation sweeps down through every mode and passes
/// each at its own frequency. A winding model runs on at synchronism, or near it (an
/// induction motor's slip of a few per cent is an excitation of 1 to 3 Hz), and its events
/// (switching on, a fault, a transfer, a change of connection) ring the train's modes at
/// their own frequencies: a floor of 1 Hz would damp a 30 Hz coupling mode thirty times over
/// and understate every event's peak. The magnifier `M` is the amplification at resonance, so
/// the floor at the element's own mode gives it exactly there, and the excitation law still
/// governs above it. A given `damping_floor_hz` (and the paper's `[coupling]` shorthand, whose
/// floor is always given) is kept.
fn mode_floors(s: &Scenario, t: &mut Train) -> Result<()> {
    use crate::model::ElementKind;
    let unset: Vec<usize> = t
        .elements
        .iter()
        .enumerate()
        .filter(|(_, el)| {
            let law = matches!(el.kind, ElementKind::Coupling(_)) || el.dynamic_magnifier.is_some();
            let given = s
                .train
                .element
                .iter()
                .find(|spec| spec.name == el.name)
                .is_none_or(|spec| spec.damping_floor_hz.is_some());
            law && !given
        })
        .map(|(e, _)| e)
        .collect();
    if unset.is_empty() {
        return Ok(());
    }
    let m = crate::model::LinearModel::from_train(t);
    let eig = m.eigen()?;
    for e in unset {
        let (i, j) = m.element_dofs[e];
        let k = -m.stiffness[(i, j)];
        let mut best = (0.0, None);
        for (f, phi) in eig.frequencies_hz.iter().zip(&eig.shapes).skip(1) {
            let share = k * (phi[i] - phi[j]).powi(2) / m.modal_stiffness(phi);
            if share > best.0 {
                best = (share, Some(*f));
            }
        }
        if let Some(f) = best.1 {
            let el = &mut t.elements[e];
            el.damping_floor_hz = f;
            if let ElementKind::Coupling(c) = &mut el.kind {
                c.damping_floor_hz = f;
            }
        }
    }
    Ok(())
}

/// `[drive.ramp]` against the rest of the scenario: the motor on its torque curves (the
/// speed loop replaces them), fixed steps (the step control's cap is the slip excitation's,
/// which a drive has not), no `simulation.t_end_s` of its own (the run lasts the ramp and its
/// hold), the paper's `[coupling]` shorthand with a damping floor of its own (its default, 1
/// Hz, would damp the coupling's mode at that mode many times over: the speed loop has no slip
/// excitation, so the magnifier law's frequency is the floor throughout), a step that
/// resolves the fastest component by 20 steps a cycle, and a loop slower than the train's
/// first torsional mode.
fn drive_ramp(s: &Scenario, t: &Train, r: &crate::model::drive::Ramp) -> Result<()> {
    if t.motor.windings.is_some() {
        return Err(invalid(
            "motor.model",
            "a winding model",
            "\"curves\" with [drive.ramp] (the drive's speed loop drives the motor node)",
        ));
    }
    if t.simulation.adaptive {
        return Err(invalid(
            "simulation.step_control",
            "\"adaptive\"",
            "\"fixed\" with [drive.ramp]",
        ));
    }
    if s.simulation.t_end_s != SimulationSpec::default().t_end_s {
        return Err(invalid(
            "simulation.t_end_s",
            s.simulation.t_end_s,
            "absent with [drive.ramp] (the run lasts the ramp and drive.ramp.hold_s)",
        ));
    }
    let m = crate::model::LinearModel::from_train(t);
    let eig = m.eigen()?;
    if s.coupling.is_some() {
        let floor = s.coupling.as_ref().map_or(1.0, |c| c.damping_floor_hz);
        if floor == CouplingSpec::default().damping_floor_hz {
            let f = eig.frequencies_hz.get(1).copied().unwrap_or(0.0);
            return Err(invalid(
                "coupling.damping_floor_hz",
                floor,
                &format!(
                    "the coupling's mode frequency ({f:.4} Hz) with [drive.ramp]: a speed \
                     loop has no slip excitation, so the magnifier law damps at its floor \
                     throughout (or write the train as [[train.element]]s: the floor then \
                     defaults to each element's own mode)"
                ),
            ));
        }
    }
    let Some(&f1) = eig.frequencies_hz.get(1) else {
        return Ok(());
    };
    if r.bandwidth_hz >= f1 {
        return Err(invalid(
            "drive.ramp.bandwidth_hz",
            r.bandwidth_hz,
            &format!("below the train's first torsional mode ({f1:.4} Hz)"),
        ));
    }
    let d = t.drive.as_ref().expect("a ramp has its drive");
    let (lo, hi) = (r.from_rpm.min(r.to_rpm), r.from_rpm.max(r.to_rpm));
    let f_max = d.highest_hz(lo, hi);
    let dt = t.simulation.dt_s;
    let dt_max = 1.0 / (RAMP_STEPS_PER_CYCLE * f_max);
    if dt > dt_max {
        return Err(invalid(
            "simulation.dt_s",
            dt,
            &format!(
                "at most {dt_max:.4e} s with [drive.ramp]: {RAMP_STEPS_PER_CYCLE} steps a \
                 cycle of its fastest component ({f_max:.4} Hz over the ramp)"
            ),
        ));
    }
    Ok(())
}

/// The fewest steps a cycle of a drive's fastest component ([`drive_ramp`]). Newmark's
/// period error at 20 steps a cycle is `(w dt)^2 / 12 = 0.8 %`, an explicit step's
/// amplitude error far less; what the targets of SPEC.md 4.1 need is measured per preset.
pub const RAMP_STEPS_PER_CYCLE: f64 = 20.0;

/// `[simulation] integrator = "newmark4"`: no event that switches the stator's supply or
/// connection (a field application is allowed). Measured on `induction-bus-transfer` and
/// `induction-star-delta`: at a switching the stator currents, and so the air-gap torque,
/// jump, and the step after it starts from the acceleration before it, an error of the
/// order of the step that the composed step's longer steps expose (event peaks 0.30 %,
/// 0.13 %, 0.06 % off at 0.4, 0.2, 0.1 ms on the bus transfer: first order, not fourth).
fn composed_step(t: &Train) -> Result<()> {
    use crate::model::machine::EventKind;
    if t.simulation.integrator != Integrator::Newmark4 {
        return Ok(());
    }
    let Some(w) = &t.motor.windings else {
        return Ok(());
    };
    match w
        .events
        .iter()
        .find(|e| !matches!(e.kind, EventKind::FieldApply))
    {
        Some(e) => Err(invalid(
            "simulation.integrator",
            "\"newmark4\"",
            &format!(
                "\"newmark\" with event `{}` (a switching of the stator's supply or \
                 connection; the composed step takes a field application only)",
                e.name
            ),
        )),
        None => Ok(()),
    }
}

/// The explicit step's bound on the highest mode: `w_max dt` at most this (RK4's stability
/// interval on the imaginary axis is `2 sqrt(2)`; at 1 a free vibration of that mode loses
/// 0.6 % of its amplitude a step, at the 0.23 of `paper-fig15`'s 18.2 Hz mode at 2 ms
/// 2e-6).
pub const RK4_MODE_BOUND: f64 = 1.0;

/// The explicit step's margin on the damped train's roots: RK4 must be stable on every root
/// of the linearised, damped train at this multiple of the step (a study's jitter moves the
/// roots; a run that diverges all the same ends as `non_finite`).
pub const RK4_DAMPED_MARGIN: f64 = 1.25;

/// `[simulation] integrator = "rk4"`: a motor modelled by its curves (the windings' flux
/// equations carry the stator's decay and line-frequency transients, for an implicit step),
/// a step that resolves the train's highest mode, `w_max dt <= RK4_MODE_BOUND` (modes of
/// the linearised train, its rings included), and a step inside RK4's stability region on
/// every root of the damped train ([`rk4_damped_bound`]).
fn explicit_step(t: &Train) -> Result<()> {
    if !t.simulation.integrator.explicit() {
        return Ok(());
    }
    if t.motor.windings.is_some() {
        return Err(invalid(
            "simulation.integrator",
            "\"rk4\"",
            "\"newmark\" or \"newmark4\" with a motor modelled by its windings (its flux \
             equations need the implicit step)",
        ));
    }
    let lin = crate::model::LinearModel::from_train(t);
    let eig = lin.eigen()?;
    let f_max = eig.frequencies_hz.iter().copied().fold(0.0, f64::max);
    let w_max = std::f64::consts::TAU * f_max;
    let dt = t.simulation.dt_s;
    if w_max * dt > RK4_MODE_BOUND {
        return Err(invalid(
            "simulation.dt_s",
            dt,
            &format!(
                "(0, {:.3e}] s with integrator = \"rk4\": the train's highest mode, {f_max:.1} \
                 Hz, needs w dt <= {RK4_MODE_BOUND} (or integrator = \"newmark\")",
                RK4_MODE_BOUND / w_max
            ),
        ));
    }
    let b = rk4_damped_bound(t, &lin, dt)?;
    if b.dt_max < dt {
        return Err(invalid(
            "simulation.dt_s",
            dt,
            &format!(
                "(0, {:.3e}] s with integrator = \"rk4\": the damped train's root {:.4e} \
                 {:+.4e}i 1/s (damping taken at an excitation of {:.2} Hz) leaves RK4's \
                 stability region at {RK4_DAMPED_MARGIN} times the step (or integrator = \
                 \"newmark\", whose step is stable on every damped root)",
                b.dt_max, b.root.re, b.root.im, b.f_exc_hz
            ),
        ));
    }
    Ok(())
}

/// RK4's amplification factor of one step on `y' = lambda y`, at `z = lambda dt`:
/// `|1 + z + z^2/2 + z^3/6 + z^4/24|`.
pub fn rk4_gain(z: nalgebra::Complex<f64>) -> f64 {
    let one = nalgebra::Complex::new(1.0, 0.0);
    (one + z * (one + z * (one / 2.0 + z * (one / 6.0 + z / 24.0)))).norm()
}

/// The largest explicit step that [`explicit_step`] admits on the damped train
/// ([`rk4_damped_bound`]) and the root that bounds it.
#[derive(Clone, Copy, Debug)]
pub struct DampedBound {
    /// The largest step [s] (`dt` itself, or less) whose `RK4_DAMPED_MARGIN` multiple keeps
    /// every root's amplification at most 1.
    pub dt_max: f64,
    /// The root that bounds it [1/s] (the fastest root when none does).
    pub root: nalgebra::Complex<f64>,
    /// The excitation frequency its damping was taken at [Hz] (the lowest damping floor for
    /// any below it, where the damping is the floor's).
    pub f_exc_hz: f64,
}

/// The explicit step's bound on the damped train: the roots of the linearised train
/// `J q'' + C(w) q' + K q = 0` (eigenvalues of `[[0, I], [-J^-1/2 K J^-1/2, -J^-1/2 C
/// J^-1/2]]`, mass-normalised, the rigid rotation taken out), with every frequency-dependent
/// damping taken at 25 excitation frequencies log-spaced from half the lowest damping floor
/// to twice the line frequency, must keep RK4's amplification at most 1 at
/// `RK4_DAMPED_MARGIN dt`. That is the start-up's range: the magnifier law's
/// `C = K/(M w_d)` is largest at its floor, where an overdamped stiff mode's fast root,
/// about `w^2/(M w_d)` for a mode of frequency `w`, lies far beyond `w` itself
/// (`general-integrally-geared`'s meshes: 2.65e5 1/s beside their 9.1e3 rad/s). The step is
/// bisected down to the largest that passes (RK4's stability region is star-shaped about the
/// origin in the left half-plane). Not covered: the slopes of the motor's and the load's
/// torque-speed curves (a damping on the motor and load nodes, small beside the elements')
/// and the non-linear rubber's tangent stiffness beyond its linearised value.
pub fn rk4_damped_bound(
    t: &Train,
    lin: &crate::model::LinearModel,
    dt: f64,
) -> Result<DampedBound> {
    use nalgebra::{Complex, DMatrix, DVector};
    let n = lin.labels.len();
    let s: Vec<f64> = lin.inertia.iter().map(|j| 1.0 / j.sqrt()).collect();
    // The rigid rotation (every referred node alike, `J^1/2 1` mass-normalised) is a double
    // root at 0 (a Jordan block: rounding moves it by ~sqrt(eps |A|), off the stability
    // region's edge); the roots are taken on its orthogonal complement, where K and C have
    // no null space.
    let u = DVector::from_iterator(n, lin.inertia.iter().map(|j| j.sqrt())).normalize();
    let basis = {
        let proj = DMatrix::<f64>::identity(n, n) - &u * u.transpose();
        let e = nalgebra::SymmetricEigen::new(proj);
        let cols: Vec<DVector<f64>> = (0..n)
            .filter(|&i| e.eigenvalues[i] > 0.5)
            .map(|i| e.eigenvectors.column(i).into_owned())
            .collect();
        DMatrix::from_columns(&cols)
    };
    let m = basis.ncols();
    let reduce = |x: &DMatrix<f64>| {
        let scaled = DMatrix::from_fn(n, n, |i, j| s[i] * x[(i, j)] * s[j]);
        basis.transpose() * scaled * &basis
    };
    let k = reduce(&lin.stiffness);
    let floor_hz = t
        .elements
        .iter()
        .map(|e| match e.coupling() {
            Some(c) => c.damping_floor_hz.min(e.damping_floor_hz),
            None => e.damping_floor_hz,
        })
        .fold(f64::INFINITY, f64::min);
    let (lo, hi) = (
        0.5 * floor_hz.min(t.motor.line_frequency_hz),
        2.0 * t.motor.line_frequency_hz,
    );
    let mut roots: Vec<(Complex<f64>, f64)> = Vec::new();
    const GRID: usize = 25;
    for g in 0..GRID {
        let f = lo * (hi / lo).powf(g as f64 / (GRID - 1) as f64);
        let c = reduce(&lin.damping(t, std::f64::consts::TAU * f));
        let mut a = DMatrix::<f64>::zeros(2 * m, 2 * m);
        for i in 0..m {
            a[(i, m + i)] = 1.0;
            for j in 0..m {
                a[(m + i, j)] = -k[(i, j)];
                a[(m + i, m + j)] = -c[(i, j)];
            }
        }
        let schur = nalgebra::linalg::Schur::try_new(a, 1e-14, 100_000).ok_or_else(|| {
            crate::error::Error::Numerical("the damped train's eigenvalues did not converge".into())
        })?;
        roots.extend(
            schur
                .complex_eigenvalues()
                .iter()
                .map(|&z| (z, f.max(floor_hz))),
        );
    }
    let stable = |h: f64| {
        roots
            .iter()
            .find(|(z, _)| rk4_gain(z * (RK4_DAMPED_MARGIN * h)) > 1.0 + 1e-9)
            .copied()
    };
    let Some(first) = stable(dt) else {
        let &(root, f) = roots
            .iter()
            .max_by(|a, b| a.0.norm().total_cmp(&b.0.norm()))
            .expect("a train has roots");
        return Ok(DampedBound {
            dt_max: dt,
            root,
            f_exc_hz: f,
        });
    };
    let (mut ok, mut bad, mut worst) = (0.0, dt, first);
    for _ in 0..60 {
        let mid = 0.5 * (ok + bad);
        match stable(mid) {
            None => ok = mid,
            Some(r) => {
                bad = mid;
                worst = r;
            }
        }
    }
    Ok(DampedBound {
        dt_max: ok,
        root: worst.0,
        f_exc_hz: worst.1,
    })
}

/// `[simulation] start = "running"`: a motor modelled by its windings, in its running
/// connection with its field on from the start (no star-delta change, no field application
/// to come), and a load it carries on its supply.
fn running_start(t: &Train) -> Result<()> {
    use crate::model::machine::EventKind;
    if let Some(w) = &t.motor.windings {
        for e in &w.events {
            let what = match e.kind {
                EventKind::StarDelta => "a star-delta change",
                EventKind::FieldApply => "a field application",
                _ => continue,
            };
            return Err(invalid(
                "simulation.start",
                "\"running\"",
                &format!(
                    "\"rest\" with event `{}` ({what}): a running start is in the running \
                     connection with the field on",
                    e.name
                ),
            ));
        }
    }
    crate::model::SolverParams::<f64>::running_state(t).map(|_| ())
}

/// `[motor]` and, for a motor modelled by its windings, `[supply]`.
pub(super) fn motor_and_supply(s: &Scenario) -> Result<Motor> {
    let mut motor = motor(&s.motor)?;
    let supply = super::windings::supply(s.supply.as_ref(), motor.windings.as_ref())?;
    if let (Some(w), Some(supply)) = (motor.windings.as_mut(), supply) {
        w.supply = supply;
    }
    Ok(motor)
}

/// `[motor]`.
pub(super) fn motor(m: &MotorSpec) -> Result<Motor> {
    let f_l = within(
        "motor.line_frequency_hz",
        m.line_frequency_hz,
        1.0,
        1000.0,
        false,
        false,
    )?;
    if m.poles < 2 || m.poles % 2 != 0 || m.poles > 200 {
        return Err(invalid(
            "motor.poles",
            m.poles,
            "an even integer from 2 to 200",
        ));
    }
    let (average, oscillating, load) = match (m.torque_curves.as_str(), &m.curves) {
        ("paper-table1", None) => (TABLE1_AVG, TABLE1_OSC, TABLE1_LOAD),
        ("inline", Some(c)) => (
            poly("motor.curves.avg", &c.avg)?,
            poly("motor.curves.osc", &c.osc)?,
            poly("motor.curves.load", &c.load)?,
        ),
        ("paper-table1", Some(_)) => {
            return Err(invalid(
                "motor.torque_curves",
                "\"paper-table1\"",
                "\"inline\" when [motor.curves] is given",
            ))
        }
        ("inline", None) => {
            return Err(invalid(
                "motor.curves",
                "missing",
                "a [motor.curves] table with avg, osc, load",
            ))
        }
        (other, _) => {
            return Err(invalid(
                "motor.torque_curves",
                format!("\"{other}\""),
                "\"paper-table1\" or \"inline\"",
            ))
        }
    };
    let motor = Motor {
        rated_power_w: positive("motor.rated_power_w", m.rated_power_w)?,
        line_frequency_hz: f_l,
        poles: m.poles as u32,
        average,
        oscillating,
        load,
        average_torque_scale: non_negative("motor.average_torque_scale", m.average_torque_scale)?,
        oscillating_torque_scale: non_negative(
            "motor.oscillating_torque_scale",
            m.oscillating_torque_scale,
        )?,
        load_torque_scale: non_negative("motor.load_torque_scale", m.load_torque_scale)?,
        windings: super::windings::windings(m, f_l, m.poles as u32)?,
    };
    Ok(motor)
}

/// A coupling's keys (the shorthand's `[coupling]`, or a coupling element's own keys with
/// their defaults filled), under key prefix `k`.
pub(super) fn coupling(k: &str, c: &CouplingSpec) -> Result<Coupling> {
    let k_g = positive(
        &format!("{k}.gear_stiffness_nm_per_rad"),
        c.gear_stiffness_nm_per_rad,
    )?;
    let c_g = match &c.gear_damping_nms_per_rad {
        DampingSpec::Word(w) if w == "rigid" => None,
        DampingSpec::Word(w) => {
            return Err(invalid(
                &format!("{k}.gear_damping_nms_per_rad"),
                format!("\"{w}\""),
                "\"rigid\" or a finite number > 0",
            ))
        }
        DampingSpec::Value(v) => Some(positive(&format!("{k}.gear_damping_nms_per_rad"), *v)?),
    };
    let scale = positive(
        &format!("{k}.rubber_stiffness_scale"),
        c.rubber_stiffness_scale,
    )?;
    let rubber = match (c.rubber.as_str(), &c.rubber_curve) {
        ("linear", _) => Rubber::Linear {
            stiffness_nm_per_rad: scale
                * positive(
                    &format!("{k}.rubber_stiffness_nm_per_rad"),
                    c.rubber_stiffness_nm_per_rad,
                )?,
        },
        ("paper-table2", _) | ("inline", Some(_)) => {
            let curve = if c.rubber == "inline" {
                poly(
                    &format!("{k}.rubber_curve.torque_knm_vs_deg"),
                    c.rubber_curve
                        .as_ref()
                        .map_or(&[][..], |r| &r.torque_knm_vs_deg[..]),
                )?
            } else {
                TABLE2_TORQUE_KNM
            };
            check_rubber_curve(&format!("{k}.rubber_curve"), &curve)?;
            Rubber::Polynomial {
                torque_knm_vs_deg: curve,
                scale,
                linearised_stiffness_nm_per_rad: scale
                    * positive(
                        &format!("{k}.linearised_stiffness_nm_per_rad"),
                        c.linearised_stiffness_nm_per_rad,
                    )?,
            }
        }
        ("inline", None) => {
            return Err(invalid(
                &format!("{k}.rubber_curve"),
                "missing",
                "a [coupling.rubber_curve] table with torque_knm_vs_deg",
            ))
        }
        (other, _) => {
            return Err(invalid(
                &format!("{k}.rubber"),
                format!("\"{other}\""),
                "\"linear\", \"paper-table2\" or \"inline\"",
            ))
        }
    };
    let coupling = Coupling {
        gear_stiffness_nm_per_rad: k_g,
        gear_damping_nms_per_rad: c_g,
        rubber,
        dynamic_magnifier: positive(&format!("{k}.dynamic_magnifier"), c.dynamic_magnifier)?,
        damping_floor_hz: positive(&format!("{k}.damping_floor_hz"), c.damping_floor_hz)?,
    };

    Ok(coupling)
}

/// `[simulation]`; `f_l` is the line frequency [Hz].
///
/// Fixed steps: `dt_s` resolves twice the line frequency with at least 10 steps a cycle.
/// Adaptive steps are `dt_max_s / 2^k`, `k = 0 ..= levels` with `levels` the smallest count
/// that reaches `dt_min_s` (so the smallest step is at or below it); the first step is the
/// largest of them at or below `dt_s`. `dt_max_s` is at most 10 ms (the controller also keeps
/// 8 steps per cycle of the excitation, `solver` docs), and the run at the smallest step must
/// fit 2^31 steps (the device counts time in smallest steps, in 32 bits).
/// `f_l`: the line frequency whose twice bounds a fixed step (0: no bound, a drive's ramp).
pub(super) fn simulation(s: &SimulationSpec, f_l: f64) -> Result<Simulation> {
    let adaptive = match s.step_control.as_str() {
        "fixed" => false,
        "adaptive" => true,
        other => {
            return Err(invalid(
                "simulation.step_control",
                format!("\"{other}\""),
                "\"fixed\" or \"adaptive\"",
            ))
        }
    };
    let integrator = match s.integrator.as_str() {
        "newmark" => Integrator::Newmark,
        // The composed and the explicit step take fixed steps only.
        name @ ("newmark4" | "rk4") if adaptive => {
            let which = if name == "rk4" {
                "explicit"
            } else {
                "composed"
            };
            return Err(invalid(
                "simulation.integrator",
                format!("\"{name}\""),
                &format!(
                    "\"newmark\" with step_control = \"adaptive\" (the {which} step takes fixed \
                     steps only)"
                ),
            ));
        }
        "newmark4" => Integrator::Newmark4,
        "rk4" => Integrator::Rk4,
        other => {
            return Err(invalid(
                "simulation.integrator",
                format!("\"{other}\""),
                "\"newmark\", \"newmark4\" or \"rk4\"",
            ))
        }
    };
    let running_start = match s.start.as_str() {
        "rest" => false,
        "running" => true,
        other => {
            return Err(invalid(
                "simulation.start",
                format!("\"{other}\""),
                "\"rest\" or \"running\"",
            ))
        }
    };
    let t_end = within("simulation.t_end_s", s.t_end_s, 0.0, 3600.0, true, false)?;
    let steps_per_cycle = within(
        "simulation.steps_per_excitation_cycle",
        s.steps_per_excitation_cycle,
        4.0,
        1000.0,
        false,
        false,
    )?;
    let (dt, dt_min, dt_max, levels, tol) = if adaptive {
        let dt_max = within("simulation.dt_max_s", s.dt_max_s, 0.0, 0.01, true, false)?;
        let dt_min = within("simulation.dt_min_s", s.dt_min_s, 0.0, dt_max, true, false)?;
        let levels = (dt_max / dt_min).log2().ceil().max(0.0);
        if levels > 20.0 {
            return Err(invalid(
                "simulation.dt_min_s",
                dt_min,
                &format!("at least dt_max_s / 2^20 = {} s", dt_max / 2f64.powi(20)),
            ));
        }
        let levels = levels as u32;
        let dt_min = dt_max / 2f64.powi(levels as i32);
        let dt = within("simulation.dt_s", s.dt_s, 0.0, dt_max, true, false).map_err(|_| {
            invalid(
                "simulation.dt_s",
                s.dt_s,
                &format!("(0, dt_max_s = {dt_max}] s: the first adaptive step"),
            )
        })?;
        let first = ((dt_max / dt).log2() - 1e-9)
            .ceil()
            .clamp(0.0, levels as f64);
        let tol = within(
            "simulation.step_tolerance",
            s.step_tolerance,
            1e-9,
            0.1,
            false,
            false,
        )?;
        if t_end / dt_min > 2f64.powi(31) {
            return Err(invalid(
                "simulation.t_end_s",
                t_end,
                &format!("at most 2^31 steps of the smallest adaptive step ({dt_min} s)"),
            ));
        }
        (
            dt_max / 2f64.powi(first as i32),
            dt_min,
            dt_max,
            levels,
            tol,
        )
    } else {
        // The order-4 steps resolve the excitation at standstill with fewer steps a cycle.
        let per_cycle = if integrator == Integrator::Newmark {
            10.0
        } else {
            4.0
        };
        let dt_max = 1.0 / (per_cycle * 2.0 * f_l);
        let dt = within("simulation.dt_s", s.dt_s, 0.0, dt_max, true, false).map_err(|_| {
            invalid(
                "simulation.dt_s",
                s.dt_s,
                &format!(
                    "(0, {dt_max}] s: at least {per_cycle} steps a cycle of 2 x line frequency \
                     ({} Hz) with integrator = \"{}\"",
                    2.0 * f_l,
                    s.integrator
                ),
            )
        })?;
        (dt, dt, dt, 0, s.step_tolerance)
    };
    if t_end / dt_min > 1e9 {
        return Err(invalid(
            "simulation.t_end_s",
            t_end,
            "at most 1e9 steps of dt_s",
        ));
    }
    let simulation = Simulation {
        running_start,
        adaptive,
        integrator,
        dt_s: dt,
        step_tolerance: tol,
        dt_min_s: dt_min,
        dt_max_s: dt_max,
        levels,
        steps_per_excitation_cycle: steps_per_cycle,
        t_end_s: t_end,
        pullin_speed_pu: within(
            "simulation.pullin_speed_pu",
            s.pullin_speed_pu,
            0.0,
            1.1,
            true,
            true,
        )?,
        newton_tolerance: within(
            "simulation.newton_tolerance",
            s.newton_tolerance,
            0.0,
            1e-3,
            true,
            false,
        )?,
        newton_max_iterations: {
            let n = s.newton_max_iterations;
            if !(1..=200).contains(&n) {
                return Err(invalid(
                    "simulation.newton_max_iterations",
                    n,
                    "an integer from 1 to 200",
                ));
            }
            n as u32
        },
    };
    Ok(simulation)
}

/// An S-N curve (`[fatigue]`, or an element's `fatigue` table) under key prefix `k`.
pub(super) fn fatigue(k: &str, f: &FatigueSpec) -> Result<Fatigue> {
    let (s_ref_pu, endurance_pu) = f.resolved_at(k)?;
    if let Some(n) = f.required_starts {
        positive(&format!("{k}.required_starts"), n)?;
    }
    let (mean_stress, ultimate_pu) = f.mean_stress_at(k)?;
    let fatigue = Fatigue {
        basquin_exponent: positive(&format!("{k}.basquin_exponent"), f.basquin_exponent)?,
        reference_cycles: positive(&format!("{k}.reference_cycles"), f.reference_cycles)?,
        reference_amplitude_pu: s_ref_pu,
        endurance_limit_pu: endurance_pu,
        mean_stress,
        ultimate_pu,
    };
    Ok(fatigue)
}

/// Catalogue ratings under key prefix `k` (each > 0; `T_Kmax >= T_KN`, `T_KOL >= T_Kmax`
/// where both are given, as catalogues state them; service factor 1 to 5).
pub(super) fn ratings(k: &str, r: &RatingsSpec) -> Result<Ratings> {
    let pos = |key: &str, v: Option<f64>| v.map(|v| positive(&format!("{k}.{key}"), v)).transpose();
    let out = Ratings {
        nominal_torque_nm: pos("nominal_torque_nm", r.nominal_torque_nm)?,
        max_torque_nm: pos("max_torque_nm", r.max_torque_nm)?,
        vibratory_torque_nm: pos("vibratory_torque_nm", r.vibratory_torque_nm)?,
        overload_torque_nm: pos("overload_torque_nm", r.overload_torque_nm)?,
        service_factor: match r.service_factor {
            Some(sf) => within(&format!("{k}.service_factor"), sf, 1.0, 5.0, false, false)?,
            None => 1.0,
        },
    };
    let order = [
        (
            "max_torque_nm",
            out.max_torque_nm,
            "nominal_torque_nm",
            out.nominal_torque_nm,
        ),
        (
            "overload_torque_nm",
            out.overload_torque_nm,
            "max_torque_nm",
            out.max_torque_nm,
        ),
    ];
    for (key, v, below, w) in order {
        if let (Some(v), Some(w)) = (v, w) {
            if v < w {
                return Err(invalid(
                    &format!("{k}.{key}"),
                    v,
                    &format!("at least {k}.{below} ({w} N m): catalogues rate it so"),
                ));
            }
        }
    }
    if r.service_factor.is_some() && out.nominal_torque_nm.is_none() {
        return Err(invalid(
            &format!("{k}.service_factor"),
            "given",
            &format!("only together with {k}.nominal_torque_nm (it applies to the steady torque)"),
        ));
    }
    Ok(out)
}

impl FatigueSpec {
    /// The mean-stress correction and the ultimate strength as a torque [p.u.] (the stress
    /// `S_u` over `K_t k_s`, as the S-N curve's stresses), under key prefix `k`.
    pub fn mean_stress_at(&self, k: &str) -> Result<(MeanStress, f64)> {
        let kind = match self.mean_stress_correction.as_deref() {
            None | Some("none") => MeanStress::None,
            Some("goodman") => MeanStress::Goodman,
            Some("gerber") => MeanStress::Gerber,
            Some(other) => {
                return Err(invalid(
                    &format!("{k}.mean_stress_correction"),
                    format!("\"{other}\""),
                    "\"none\", \"goodman\" or \"gerber\"",
                ))
            }
        };
        let uk = format!("{k}.ultimate_strength_mpa");
        match (kind, self.ultimate_strength_mpa, self.stress_per_torque_mpa) {
            (MeanStress::None, None, _) => Ok((kind, 0.0)),
            (MeanStress::None, Some(_), _) => Err(invalid(
                &uk,
                "given",
                &format!("only with {k}.mean_stress_correction \"goodman\" or \"gerber\""),
            )),
            (_, _, None) => Err(invalid(
                &format!("{k}.mean_stress_correction"),
                format!("\"{}\"", kind.word()),
                &format!("\"none\" unless {k}.stress_per_torque_mpa is given (the correction works in stress)"),
            )),
            (_, None, Some(_)) => Err(invalid(
                &uk,
                "missing",
                "the section's ultimate strength [MPa] > 0 with a mean-stress correction",
            )),
            (_, Some(su), Some(ks)) => {
                let su = positive(&uk, su)?;
                let s_ref = self.reference_amplitude_mpa.unwrap_or(0.0);
                if su <= s_ref {
                    return Err(invalid(
                        &uk,
                        su,
                        &format!("above {k}.reference_amplitude_mpa ({s_ref} MPa)"),
                    ));
                }
                Ok((kind, su / (self.stress_concentration * ks)))
            }
        }
    }

    /// The S-N curve in p.u. torque: `(S_ref [p.u.], endurance [p.u.])`. With a stress factor,
    /// a stress amplitude `S` corresponds to the torque amplitude `S / (K_t k_s)`.
    pub fn resolved(&self) -> Result<(f64, f64)> {
        self.resolved_at("fatigue")
    }

    /// [`FatigueSpec::resolved`] with its keys named under prefix `k`.
    pub fn resolved_at(&self, k: &str) -> Result<(f64, f64)> {
        let kt = within(
            &format!("{k}.stress_concentration"),
            self.stress_concentration,
            1.0,
            20.0,
            false,
            false,
        )?;
        match self.stress_per_torque_mpa {
            Some(ks) => {
                let ks = positive(&format!("{k}.stress_per_torque_mpa"), ks)?;
                if self.reference_amplitude_pu != 1.0 {
                    return Err(invalid(&format!("{k}.reference_amplitude_pu"), self.reference_amplitude_pu, "left out when stress_per_torque_mpa is given (use reference_amplitude_mpa)"));
                }
                if self.endurance_limit_pu.is_some() {
                    return Err(invalid(
                        &format!("{k}.endurance_limit_pu"),
                        "given",
                        "left out when stress_per_torque_mpa is given (use endurance_limit_mpa)",
                    ));
                }
                let s_ref = self.reference_amplitude_mpa.ok_or_else(|| {
                    invalid(
                        &format!("{k}.reference_amplitude_mpa"),
                        "missing",
                        "a stress amplitude [MPa] > 0 when stress_per_torque_mpa is given",
                    )
                })?;
                let s_ref = positive(&format!("{k}.reference_amplitude_mpa"), s_ref)?;
                let e = self
                    .endurance_limit_mpa
                    .map(|e| non_negative(&format!("{k}.endurance_limit_mpa"), e))
                    .transpose()?
                    .unwrap_or(0.0);
                Ok((s_ref / (kt * ks), e / (kt * ks)))
            }
            None => {
                for (k, v) in [
                    (
                        &format!("{k}.reference_amplitude_mpa"),
                        self.reference_amplitude_mpa,
                    ),
                    (
                        &format!("{k}.endurance_limit_mpa"),
                        self.endurance_limit_mpa,
                    ),
                ] {
                    if v.is_some() {
                        return Err(invalid(
                            k,
                            "given",
                            &format!("only together with {k}.stress_per_torque_mpa"),
                        ));
                    }
                }
                if kt != 1.0 {
                    return Err(invalid(
                        &format!("{k}.stress_concentration"),
                        kt,
                        "1 unless fatigue.stress_per_torque_mpa is given",
                    ));
                }
                let s_ref = positive(
                    &format!("{k}.reference_amplitude_pu"),
                    self.reference_amplitude_pu,
                )?;
                let e = self
                    .endurance_limit_pu
                    .map(|e| non_negative(&format!("{k}.endurance_limit_pu"), e))
                    .transpose()?
                    .unwrap_or(0.0);
                Ok((s_ref, e))
            }
        }
    }
}
