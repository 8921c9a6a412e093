//! Electrical machines by their windings (SPEC.md section 9.1): the Park (dq) model of a
//! synchronous, reluctance or induction motor as one circuit in the rotor's reference frame,
//! its parameters in SI or (synchronous) as the standard parameters of IEC 60034-4, the
//! per-unit bases, and the machine's behaviour at a locked constant slip: the steady state by
//! phasors ([`Circuit::locked_slip`], the average and pulsating torque against speed of
//! `torsim motor`) and by time stepping ([`LockedRun`], the same windings integrated by the
//! trapezoidal rule, which is the integration of section 9.4, supplied or in a terminal short
//! circuit); and the windings driving one rigid rotor ([`RigidStart`]: the joint step of
//! section 9.4 on a single mass, with the field's application and pull-in), the form the
//! train's step will take on its motor node.
//!
//! **One circuit for every machine.** Each axis (d, q) has the stator winding and any number
//! of rotor windings, coupled by one mutual (magnetising) inductance per axis; every winding
//! has its own resistance and leakage inductance, rotor quantities referred to the stator:
//! `psi_s = L_ls i_s + L_m (i_s + sum i_k)`, `psi_k = L_lk i_k + L_m (i_s + sum i_j)`.
//! - synchronous: d = field `f` (first) and damper `D`, q = damper `Q1` (and `Q2`);
//! - reluctance: the same without the field;
//! - induction: the same cage (single or double) on both axes, `L_md = L_mq`. In the rotor's
//!   frame the cage is two identical windings at right angles, which is the cage's usual
//!   two-axis model; the frame is free for a symmetric rotor, the rotor's is taken for all.
//!
//! Conventions: motor convention (`v = R i + dpsi/dt`, power into the machine positive);
//! amplitude-invariant Park transform `x_dq = 2/3 (x_a + a x_b + a^2 x_c) e^(-j theta_e)`,
//! `theta_e = p phi_motor`, d on the field axis; `v_d = R_s i_d + dpsi_d/dt - w_e psi_q`,
//! `v_q = R_s i_q + dpsi_q/dt + w_e psi_d`, rotor windings `v_k = R_k i_k + dpsi_k/dt`;
//! air-gap torque `T_e = 3/2 p (psi_d i_q - psi_q i_d)`. Magnetics are linear: no saturation
//! of either axis and no cross-saturation (SPEC.md 9.6), so a machine that starts far into
//! saturation (a high-flux induction motor at locked rotor) draws less current in the model
//! than in the test bay.
//!
//! **Per unit** (only at the edges, [`Bases`]): the rated apparent power `S`, the rated
//! line-to-line rms voltage `V` and the rated frequency `f`. With the amplitude-invariant
//! transform the voltage base is the peak phase voltage `sqrt(2/3) V`, the current base the
//! peak phase current `2 S / (3 sqrt(2/3) V)`, so that `S = 3/2 V_b I_b`; then
//! `Z_b = V^2 / S`, `w_b = 2 pi f`, `L_b = Z_b / w_b`, `psi_b = V_b / w_b` and the torque base
//! `S p / w_b` (rated apparent power at synchronous speed). A reactance in per unit is the
//! inductance in per unit.

use crate::error::{Error, Result};
use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;
use std::f64::consts::PI;

/// The per-unit bases of a machine (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Bases {
    /// Rated apparent power `S` [VA].
    pub apparent_power_va: f64,
    /// Rated line-to-line rms voltage `V` [V].
    pub voltage_v: f64,
    /// Rated frequency `f` [Hz].
    pub frequency_hz: f64,
    /// Pole pairs `p`.
    pub pole_pairs: u32,
}

impl Bases {
    /// Voltage base: the peak phase voltage `sqrt(2/3) V` [V].
    pub fn voltage(&self) -> f64 {
        (2.0f64 / 3.0).sqrt() * self.voltage_v
    }
    /// Current base: the rated peak phase current `2 S / (3 V_b)` [A].
    pub fn current(&self) -> f64 {
        2.0 * self.apparent_power_va / (3.0 * self.voltage())
    }
    /// Impedance base `V^2 / S` [ohm].
    pub fn impedance(&self) -> f64 {
        self.voltage_v * self.voltage_v / self.apparent_power_va
    }
    /// Electrical angular frequency base `2 pi f` [rad/s].
    pub fn omega(&self) -> f64 {
        2.0 * PI * self.frequency_hz
    }
    /// Inductance base `Z_b / w_b` [H].
    pub fn inductance(&self) -> f64 {
        self.impedance() / self.omega()
    }
    /// Mechanical synchronous speed `w_b / p` [rad/s].
    pub fn synchronous_speed(&self) -> f64 {
        self.omega() / f64::from(self.pole_pairs)
    }
    /// Torque base `S / w_syn` [N m].
    pub fn torque(&self) -> f64 {
        self.apparent_power_va / self.synchronous_speed()
    }
}

/// A rotor winding: resistance and leakage inductance, referred to the stator.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Winding {
    /// Resistance [ohm].
    pub resistance_ohm: f64,
    /// Leakage inductance [H].
    pub leakage_h: f64,
}

/// One axis of the circuit: its magnetising inductance and its rotor windings (the field
/// winding first where there is one).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Axis {
    /// Mutual (magnetising) inductance of the axis [H].
    pub magnetising_h: f64,
    /// The field winding (synchronous machine, d axis only).
    pub field: Option<Winding>,
    /// Damper windings or cages.
    pub dampers: Vec<Winding>,
}

impl Axis {
    /// The rotor windings in state order: the field, then the dampers.
    pub fn rotor(&self) -> impl Iterator<Item = &Winding> {
        self.field.iter().chain(self.dampers.iter())
    }

    /// Windings of the axis, the stator's included.
    pub fn size(&self) -> usize {
        1 + usize::from(self.field.is_some()) + self.dampers.len()
    }

    /// The axis's inductance matrix (stator first, then [`Axis::rotor`]) for a stator
    /// leakage `l_ls` [H].
    pub fn inductance(&self, l_ls: f64) -> DMatrix<f64> {
        let n = self.size();
        let mut l = DMatrix::from_element(n, n, self.magnetising_h);
        l[(0, 0)] += l_ls;
        for (k, w) in self.rotor().enumerate() {
            l[(k + 1, k + 1)] += w.leakage_h;
        }
        l
    }
}

/// The machine's kind (SPEC.md 9.1, `[motor] model`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Salient pole, electrically excited.
    Synchronous,
    /// Salient pole, no field winding.
    Reluctance,
    /// Squirrel cage (single or double).
    Induction,
}

impl Kind {
    /// A salient rotor (synchronous or reluctance): one that pulls into synchronism.
    pub fn salient(self) -> bool {
        self != Kind::Induction
    }
}

/// SPEC.md 9.1's pull-in: synchronism, `|w/w_syn - 1| < 1e-3`, reached and held for 5
/// electrical cycles; the instant it was reached is the pull-in time. One tracker per run,
/// updated at every step end (`RigidStart` and the train's step).
///
/// Given the step's speed interpolant ([`StepSpeed`], the train's step), the band's entry and
/// exit are located inside the step, on the speed's cubic Hermite (`solver::newmark::crossing`):
/// the pull-in time is the entry's instant and a hold lasts from its entry to its exit, so
/// neither is quantised to the step (at 0.4 ms steps a hold judged at step ends decided 6 of
/// 1,000 verdicts of `sync-dol-start` by one step end, and moved pull-in times by up to a
/// step). Without it (`RigidStart`'s small steps) both are taken at step ends, a hold lasting
/// to its last step end inside the band.
///
/// It also keeps the verdict's margin ([`Synchronism::margin`]): a rotor whose slip passes
/// through the band for about 5 cycles (a slip cycle's slow turn near synchronism, not a
/// pull-in) is reached or not by a hair either way.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Synchronism<F> {
    since: Option<F>,
    /// The last step end inside the band.
    last_in: Option<F>,
    /// The hold that reached pull-in (its start), once reached.
    reached: Option<F>,
    /// Its length until it ended (`None` while it lasts).
    reached_len: Option<F>,
    /// The longest hold of an eligible rotor so far.
    longest: Option<F>,
}

/// A step's motor speed interpolant for [`Synchronism::update`]: the speed `w0` at the step's
/// start, the speed's derivatives at its two ends in units of the step (`d0`, `d1`: the
/// acceleration times `dt`), and the step `dt`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepSpeed<F> {
    /// The speed at the step's start [rad/s].
    pub w0: F,
    /// The acceleration at the step's start times `dt` [rad/s].
    pub d0: F,
    /// The acceleration at the step's end times `dt` [rad/s].
    pub d1: F,
    /// The step [s].
    pub dt: F,
}

impl<F> Default for Synchronism<F> {
    fn default() -> Self {
        Self {
            since: None,
            last_in: None,
            reached: None,
            reached_len: None,
            longest: None,
        }
    }
}

impl<F: crate::model::Real> Synchronism<F> {
    /// The tracker of a run that starts in synchronism (`running`: a running start, whose
    /// pull-in time is 0 once synchronism holds for 5 cycles), else [`Default`].
    pub fn running(running: bool) -> Self {
        Self {
            since: running.then(F::zero),
            ..Self::default()
        }
    }

    /// At the end `t` of a step with speed `w` there and the step's speed interpolant `step`
    /// (synchronous speed `w_syn`, supply frequency `w_e`): the pull-in time once synchronism
    /// has been held for 5 cycles and the rotor can pull in (`eligible`: salient, its field
    /// applied), else `None`.
    pub fn update(
        &mut self,
        t: F,
        w: F,
        step: Option<StepSpeed<F>>,
        (w_syn, w_e): (F, F),
        eligible: bool,
    ) -> Option<F> {
        use crate::solver::newmark::crossing;
        let band = F::c(1e-3);
        let one = F::one();
        // Where the speed passed the band's edge on the side of `side` inside the step (the
        // step's end without an interpolant).
        let edge = |side: F| match step {
            Some(s) => {
                let level = w_syn * if side < w_syn { one - band } else { one + band };
                t - s.dt + crossing(s.w0, w, s.d0, s.d1, level) * s.dt
            }
            None => t,
        };
        let cycles = F::c(5.0 * std::f64::consts::TAU) / w_e;
        if (w / w_syn - one).abs() < band {
            let since = match self.since {
                Some(x) => x,
                None => *self.since.insert(step.map_or(t, |s| edge(s.w0))),
            };
            self.last_in = Some(t);
            self.held(t - since, eligible, cycles, since)
        } else {
            let mut pulled = None;
            if let Some(since) = self.since.take() {
                // The hold ended inside the step (at the last step end inside the band
                // without an interpolant).
                let end = match step {
                    Some(_) => edge(w),
                    None => self.last_in.unwrap_or(since),
                };
                self.last_in = Some(end);
                pulled = self.held(end - since, eligible, cycles, since);
                if self.reached == Some(since) && self.reached_len.is_none() {
                    self.reached_len = Some(end - since);
                }
            }
            pulled
        }
    }

    /// A hold since `since` that has lasted `held`: the longest hold and the verdict.
    fn held(&mut self, held: F, eligible: bool, cycles: F, since: F) -> Option<F> {
        if eligible {
            self.longest = Some(self.longest.map_or(held, |l| l.max(held)));
        }
        let pulled = eligible && held >= cycles;
        if pulled && self.reached.is_none() {
            self.reached = Some(since);
        }
        pulled.then_some(since)
    }

    /// The pull-in verdict's margin at the run's end (supply frequency `w_e`): reached, how
    /// much longer than 5 cycles the hold that reached it lasted (to its last step end in the
    /// band, or to the run's end); not reached, how much the longest hold of an eligible
    /// rotor fell short (5 cycles with none). With the band located inside the steps the
    /// margin is a located duration; `crosscheck` still counts a sample whose margin is below
    /// a step as ill-conditioned in the reference (a perturbation smaller than the step's own
    /// error can turn its verdict).
    pub fn margin(&self, w_e: F) -> F {
        let cycles = F::c(5.0 * std::f64::consts::TAU) / w_e;
        match self.reached {
            Some(since) => {
                let len = self
                    .reached_len
                    .unwrap_or_else(|| self.last_in.map_or(F::zero(), |l| l - since));
                len - cycles
            }
            None => cycles - self.longest.unwrap_or(F::zero()),
        }
    }
}

/// A machine's windings in SI, referred to the stator (module docs).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Circuit {
    /// What the circuit models.
    pub kind: Kind,
    /// The per-unit bases (rating) and the pole pairs.
    pub bases: Bases,
    /// Stator resistance per phase [ohm].
    pub stator_resistance_ohm: f64,
    /// Stator leakage inductance per phase [H].
    pub stator_leakage_h: f64,
    /// Direct axis.
    pub d: Axis,
    /// Quadrature axis.
    pub q: Axis,
}

/// The steady state at a locked constant slip ([`Circuit::locked_slip`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SlipTorque {
    /// Slip `s = 1 - p w_m / w_e`.
    pub slip: f64,
    /// Mean air-gap torque [N m].
    pub mean_nm: f64,
    /// Amplitude of its component at twice slip frequency [N m] (zero for a symmetric rotor).
    pub pulsating_nm: f64,
    /// Phase of that component [rad]: `T_e = mean + pulsating cos(2 s w_e t + phase)` with
    /// phase a's voltage `V_b cos(w_e t)` and the rotor's d axis on phase a at `t = 0`.
    pub phase_rad: f64,
    /// Amplitude of the stator phase current at line frequency [A].
    pub current_a: f64,
    /// Amplitude of the stator phase current at `(1 - 2 s) f` [A]: a salient rotor's
    /// negative-sequence reaction (zero for a symmetric rotor); the phase current beats at
    /// `2 s f` between `current_a -` and `current_a + current_2s_a`.
    pub current_2s_a: f64,
}

impl Circuit {
    /// Number of winding states (fluxes) of the model: every winding of both axes.
    pub fn states(&self) -> usize {
        self.d.size() + self.q.size()
    }

    /// The block-diagonal inductance matrix (d windings, then q) [H].
    pub fn inductance(&self) -> DMatrix<f64> {
        let (nd, nq) = (self.d.size(), self.q.size());
        let mut l = DMatrix::zeros(nd + nq, nd + nq);
        l.view_mut((0, 0), (nd, nd))
            .copy_from(&self.d.inductance(self.stator_leakage_h));
        l.view_mut((nd, nd), (nq, nq))
            .copy_from(&self.q.inductance(self.stator_leakage_h));
        l
    }

    /// The inverse of [`Circuit::inductance`] (currents from fluxes).
    pub fn inductance_inverse(&self) -> Result<DMatrix<f64>> {
        self.inductance()
            .try_inverse()
            .ok_or_else(|| Error::Numerical("singular winding inductance matrix".into()))
    }

    /// The field current that gives `field_current_pu` times rated open-circuit voltage at
    /// synchronous speed, `field_current_pu V_b / (w L_md)` [A].
    pub fn no_load_field_current(&self, field_current_pu: f64) -> f64 {
        field_current_pu * self.bases.voltage() / (self.bases.omega() * self.d.magnetising_h)
    }

    /// The winding resistances in state order [ohm]; the field's multiplied by
    /// `field_resistance_factor` (1 + the discharge ratio during an asynchronous run-up, 1
    /// with the exciter).
    pub fn resistances(&self, field_resistance_factor: f64) -> DVector<f64> {
        let mut r = Vec::with_capacity(self.states());
        for axis in [&self.d, &self.q] {
            r.push(self.stator_resistance_ohm);
            if let Some(f) = &axis.field {
                r.push(f.resistance_ohm * field_resistance_factor);
            }
            r.extend(axis.dampers.iter().map(|w| w.resistance_ohm));
        }
        DVector::from_vec(r)
    }

    /// The steady-state matrix at slip `slip` on a supply of angular frequency `we`: every
    /// quantity a sinusoid at slip frequency in the rotor's frame, `x(t) = Re(X e^(j s we t))`,
    /// so `A I = V` with `A = R + j s we L` plus the speed voltages `-+ (1 - s) we psi` in
    /// rows 0 (stator d) and `nd` (stator q); the field's resistance times
    /// `field_resistance_factor`. Real at slip 0 (the synchronous running point).
    pub fn slip_matrix(
        &self,
        slip: f64,
        we: f64,
        field_resistance_factor: f64,
    ) -> DMatrix<Complex<f64>> {
        let n = self.states();
        let nd = self.d.size();
        let (wr, big_omega) = ((1.0 - slip) * we, slip * we);
        let l = self.inductance();
        let r = self.resistances(field_resistance_factor);
        let mut a = DMatrix::<Complex<f64>>::zeros(n, n);
        for i in 0..n {
            a[(i, i)] += Complex::new(r[i], 0.0);
            for j in 0..n {
                a[(i, j)] += Complex::new(0.0, big_omega * l[(i, j)]);
            }
        }
        for j in 0..n {
            a[(0, j)] -= Complex::new(wr * l[(nd, j)], 0.0);
            a[(nd, j)] += Complex::new(wr * l[(0, j)], 0.0);
        }
        a
    }

    /// The steady state at a locked slip `slip` under balanced rated voltage of rated
    /// frequency, the field winding closed through `field_resistance_factor` times its own
    /// resistance (no field voltage): every quantity is then a sinusoid at slip frequency in
    /// the rotor's frame, solved as phasors (`x(t) = Re(X e^(j s w t))`), and the torque, a
    /// product of two such sinusoids, is its mean plus a component at twice slip frequency.
    /// (At slip 0 the two parts are one constant, `mean + pulsating cos(phase)`, which
    /// depends on where the locked rotor stands.)
    pub fn locked_slip(&self, slip: f64, field_resistance_factor: f64) -> Result<SlipTorque> {
        let n = self.states();
        let nd = self.d.size();
        let we = self.bases.omega();
        let l = self.inductance();
        let a = self.slip_matrix(slip, we, field_resistance_factor);
        // v_d = V_b cos(s w t), v_q = V_b sin(s w t): phasors V_b and -j V_b.
        let vb = self.bases.voltage();
        let mut v = DVector::<Complex<f64>>::zeros(n);
        v[0] = Complex::new(vb, 0.0);
        v[nd] = Complex::new(0.0, -vb);
        let i = a
            .lu()
            .solve(&v)
            .ok_or_else(|| Error::Numerical(format!("locked-slip solve at slip {slip}")))?;
        let lc = l.map(|x| Complex::new(x, 0.0));
        let psi = &lc * &i;
        let k = 1.5 * f64::from(self.bases.pole_pairs);
        let (pd, pq, id, iq) = (psi[0], psi[nd], i[0], i[nd]);
        let mean = 0.5 * k * (pd * iq.conj() - pq * id.conj()).re;
        let puls = 0.5 * k * (pd * iq - pq * id);
        // The stator current space vector i_d + j i_q = I_+ e^(j s w t) + I_- e^(-j s w t).
        let i_plus = 0.5 * (id + Complex::new(0.0, 1.0) * iq);
        let i_minus = 0.5 * (id.conj() + Complex::new(0.0, 1.0) * iq.conj());
        Ok(SlipTorque {
            slip,
            mean_nm: mean,
            pulsating_nm: puls.norm(),
            phase_rad: puls.arg(),
            current_a: i_plus.norm(),
            current_2s_a: i_minus.norm(),
        })
    }

    /// The circuit's values in per unit on its bases, for printing (`torsim motor`).
    pub fn per_unit(&self) -> CircuitPu {
        let (zb, lb) = (self.bases.impedance(), self.bases.inductance());
        let w = |x: &Winding| (x.resistance_ohm / zb, x.leakage_h / lb);
        CircuitPu {
            r_s: self.stator_resistance_ohm / zb,
            x_ls: self.stator_leakage_h / lb,
            x_md: self.d.magnetising_h / lb,
            x_mq: self.q.magnetising_h / lb,
            field: self.d.field.as_ref().map(w),
            d_dampers: self.d.dampers.iter().map(w).collect(),
            q_dampers: self.q.dampers.iter().map(w).collect(),
        }
    }
}

/// A circuit's values in per unit (reactances equal inductances in per unit): each rotor
/// winding as `(r, x_l)`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CircuitPu {
    /// Stator resistance.
    pub r_s: f64,
    /// Stator leakage reactance.
    pub x_ls: f64,
    /// d-axis magnetising reactance.
    pub x_md: f64,
    /// q-axis magnetising reactance.
    pub x_mq: f64,
    /// Field winding.
    pub field: Option<(f64, f64)>,
    /// d-axis dampers.
    pub d_dampers: Vec<(f64, f64)>,
    /// q-axis dampers.
    pub q_dampers: Vec<(f64, f64)>,
}

/// The standard parameters of a synchronous machine (IEC 60034-4), per unit on the machine's
/// bases, time constants in seconds. `x_q_t`/`T_q0_t_s` are absent: the q axis has one damper
/// (`Q1`), the usual model of a salient-pole machine with a laminated or bar-damper rotor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct StandardParams {
    /// Synchronous reactance, d axis.
    pub x_d: f64,
    /// Synchronous reactance, q axis.
    pub x_q: f64,
    /// Stator leakage reactance.
    pub x_l: f64,
    /// Transient reactance, d axis.
    pub x_d_t: f64,
    /// Subtransient reactance, d axis.
    pub x_d_st: f64,
    /// Subtransient reactance, q axis.
    pub x_q_st: f64,
    /// Open-circuit transient time constant, d axis [s].
    pub t_d0_t_s: f64,
    /// Open-circuit subtransient time constant, d axis [s].
    pub t_d0_st_s: f64,
    /// Open-circuit subtransient time constant, q axis [s].
    pub t_q0_st_s: f64,
    /// Stator resistance.
    pub r_s: f64,
}

/// The short-circuit time constants of [`StandardParams`] under the classical conversion.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ShortCircuitConstants {
    /// `T_d' = T_d0' x_d' / x_d` [s].
    pub t_d_t_s: f64,
    /// `T_d'' = T_d0'' x_d'' / x_d'` [s].
    pub t_d_st_s: f64,
    /// `T_q'' = T_q0'' x_q'' / x_q` [s].
    pub t_q_st_s: f64,
    /// Armature time constant `T_a = x_2 / (w r_s)`, `x_2 = (x_d'' + x_q'') / 2` [s].
    pub t_a_s: f64,
}

/// The air-gap torque `3/2 p (psi_d i_q - psi_q i_d)` [N m] of fluxes `psi` and currents `i`
/// in state order (the stator's q row at `nd`), `p` pole pairs.
fn airgap_torque(p: f64, nd: usize, psi: &DVector<f64>, i: &DVector<f64>) -> f64 {
    1.5 * p * (psi[0] * i[nd] - psi[nd] * i[0])
}

fn invalid(key: &str, value: f64, allowed: impl AsRef<str>) -> Error {
    crate::error::invalid(&format!("motor.{key}"), value, allowed.as_ref())
}

/// `Ok` for a finite `v > 0`, else the error naming `motor.{key}`.
fn positive(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(key, v, "a finite number > 0"))
    }
}

impl StandardParams {
    /// Checks the ordering a physical machine has: `x_d > x_d' > x_d'' > x_l > 0`,
    /// `x_q > x_q'' > x_l`, `T_d0' > T_d0'' > 0`, `T_q0'' > 0`, `r_s > 0`; without a field
    /// winding (`field = false`) `x_d'` and `T_d0'` are not read and `x_d > x_d''`. The error
    /// names the key and its allowed range.
    pub fn check(&self, field: bool) -> Result<()> {
        positive("x_l", self.x_l)?;
        positive("r_s", self.r_s)?;
        positive("T_d0_st_s", self.t_d0_st_s)?;
        positive("T_q0_st_s", self.t_q0_st_s)?;
        let above = |k: &str, v: f64, lo: f64, lo_name: &str| {
            if v.is_finite() && v > lo {
                Ok(())
            } else {
                Err(invalid(k, v, format!("> {lo_name} = {lo}")))
            }
        };
        above("x_d_st", self.x_d_st, self.x_l, "x_l")?;
        if field {
            above("x_d_t", self.x_d_t, self.x_d_st, "x_d_st")?;
            above("x_d", self.x_d, self.x_d_t, "x_d_t")?;
            above("T_d0_t_s", self.t_d0_t_s, self.t_d0_st_s, "T_d0_st_s")?;
        } else {
            above("x_d", self.x_d, self.x_d_st, "x_d_st")?;
        }
        above("x_q_st", self.x_q_st, self.x_l, "x_l")?;
        above("x_q", self.x_q, self.x_q_st, "x_q_st")?;
        Ok(())
    }

    /// The short-circuit time constants of the classical conversion.
    pub fn short_circuit_constants(&self, frequency_hz: f64) -> ShortCircuitConstants {
        let w = 2.0 * PI * frequency_hz;
        ShortCircuitConstants {
            t_d_t_s: self.t_d0_t_s * self.x_d_t / self.x_d,
            t_d_st_s: self.t_d0_st_s * self.x_d_st / self.x_d_t,
            t_q_st_s: self.t_q0_st_s * self.x_q_st / self.x_q,
            t_a_s: 0.5 * (self.x_d_st + self.x_q_st) / (w * self.r_s),
        }
    }

    /// The equivalent circuit by the **classical conversion** (Kundur, *Power System Stability
    /// and Control*, section 4.2; IEC 60034-4's approximate relations): each open-circuit time
    /// constant is taken as one rotor circuit's own (`T_d0' = (x_md + x_lf) / (w r_f)`, the
    /// damper open; `T_d0'' = (x_lD + x_md || x_lf) / (w r_D)`, the field's resistance
    /// neglected), and each reactance from the leakages in parallel
    /// (`x_d' = x_l + x_md || x_lf`, `x_d'' = x_l + x_md || x_lf || x_lD`,
    /// `x_q'' = x_l + x_mq || x_lQ`). The reactances are then exact, the time constants exact
    /// when `T_d0'' << T_d0'` (the error is of the order of `T_d0''/T_d0'`). Without a field
    /// winding (`field = false`, a reluctance machine) `x_d'` and `T_d0'` are not used and
    /// the d-axis damper is found from `x_d''` and `T_d0''` alone.
    pub fn to_circuit(&self, bases: Bases, field: bool) -> Result<Circuit> {
        self.check(field)?;
        let w = bases.omega();
        let (zb, lb) = (bases.impedance(), bases.inductance());
        let x_md = self.x_d - self.x_l;
        let x_mq = self.x_q - self.x_l;
        let par = |a: f64, b: f64| a * b / (a + b);
        let (field_w, x_rest) = if field {
            // x_d' - x_l = x_md || x_lf.
            let x_lf = 1.0 / (1.0 / (self.x_d_t - self.x_l) - 1.0 / x_md);
            let r_f = (x_md + x_lf) / (w * self.t_d0_t_s);
            (Some((r_f, x_lf)), par(x_md, x_lf))
        } else {
            (None, x_md)
        };
        // x_d'' - x_l = x_rest || x_lD.
        let x_ld = 1.0 / (1.0 / (self.x_d_st - self.x_l) - 1.0 / x_rest);
        let r_d = (x_ld + x_rest) / (w * self.t_d0_st_s);
        let x_lq = 1.0 / (1.0 / (self.x_q_st - self.x_l) - 1.0 / x_mq);
        let r_q = (x_lq + x_mq) / (w * self.t_q0_st_s);
        let si = |(r, x): (f64, f64)| Winding {
            resistance_ohm: r * zb,
            leakage_h: x * lb,
        };
        for (key, x) in [
            ("x_d_t", field_w.map_or(1.0, |f| f.1)),
            ("x_d_st", x_ld),
            ("x_q_st", x_lq),
        ] {
            if !(x.is_finite() && x > 0.0) {
                return Err(invalid(
                    key,
                    x,
                    "a value that leaves the rotor winding a positive leakage reactance",
                ));
            }
        }
        Ok(Circuit {
            kind: if field {
                Kind::Synchronous
            } else {
                Kind::Reluctance
            },
            bases,
            stator_resistance_ohm: self.r_s * zb,
            stator_leakage_h: self.x_l * lb,
            d: Axis {
                magnetising_h: x_md * lb,
                field: field_w.map(si),
                dampers: vec![si((r_d, x_ld))],
            },
            q: Axis {
                magnetising_h: x_mq * lb,
                field: None,
                dampers: vec![si((r_q, x_lq))],
            },
        })
    }
}

/// How the field is excited once applied: a current per unit of the one that gives rated
/// open-circuit voltage at synchronous speed, or a voltage.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FieldExcitation {
    /// Field current [p.u. of the no-load rated-voltage current].
    CurrentPu(f64),
    /// Field voltage [V].
    Voltage(f64),
}

/// A motor modelled by its windings (`[motor] model` other than `"curves"`): the circuit, the
/// standard parameters it was converted from (when given so), and the field's start-up
/// settings (synchronous machine; SPEC.md 9.1).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Windings {
    /// The windings in SI.
    pub circuit: Circuit,
    /// The standard parameters, when the scenario gave them.
    pub standard: Option<StandardParams>,
    /// The field closed through this many times its own resistance during the asynchronous
    /// run-up (the discharge resistor).
    pub field_discharge_ratio: f64,
    /// The field's excitation once applied (its voltage: [`Windings::field_voltage`]).
    pub excitation: FieldExcitation,
    /// The per-unit speed at which the field is applied.
    pub field_apply_speed_pu: f64,
    /// The supply the stator is connected to (SPEC.md 9.2).
    pub supply: Supply,
    /// The electrical events of the run, in time order (SPEC.md 9.3).
    pub events: Vec<Event>,
}

/// What an electrical event does (SPEC.md 9.3).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum EventKind {
    /// The source voltage drops to `retained` of itself for the event's duration, its phase
    /// shifted by `phase_jump_rad` meanwhile.
    VoltageDip {
        /// Retained voltage (0..1).
        retained: f64,
        /// Phase jump during the dip [rad].
        phase_jump_rad: f64,
    },
    /// A fault at the motor's terminals for the event's duration, with the source still
    /// feeding it: three-phase (a bolted one holds the terminal voltage at zero) or between
    /// lines b and c, through a resistance; then the fault is cleared and the motor is either
    /// disconnected for the rest of the run or, with `reconnect`, supplied again.
    ShortCircuit {
        /// Whether the motor is supplied again after the clearing.
        reconnect: bool,
        /// A line-to-line fault between phases b and c (else three-phase).
        line_to_line: bool,
        /// The fault's resistance [ohm]: per phase to the fault's star point (three-phase),
        /// or between the two lines (line to line); 0 for a bolted fault.
        resistance_ohm: f64,
    },
    /// The source is disconnected for the event's duration and closed again at whatever
    /// phase the run has reached then (a bus transfer, an auto-reclose).
    Interruption,
    /// The field voltage is applied at the event's time instead of at a speed.
    FieldApply,
    /// An induction motor started in star changes to delta, its running connection: the
    /// stator opens at the event's time and is supplied again in delta after the event's
    /// duration (an open transition). Until then every winding has `1/sqrt(3)` of its
    /// running voltage (see [`STAR_STAGE`]).
    StarDelta,
}

/// A star-delta starter's star stage in the machine's circuit (SPEC.md 9.3, `star_delta`).
///
/// The machine's parameters are those of its running connection, delta, given as every
/// machine's here: the star-equivalent circuit per phase at the rated line voltage. Its
/// states are the windings' in that frame (winding voltage over `sqrt(3) e^(j 30 deg)`,
/// winding current times `sqrt(3) e^(-j 30 deg)`: the delta's star-equivalent voltage and
/// line current), the same in both connections, so the fluxes are continuous across the
/// change. In star each winding sees the source's phase voltage and carries the line
/// current, which in that frame is a source of `1/sqrt(3)` of the voltage, 30 deg behind,
/// behind a third of the source impedance; the line current is the state's current over
/// `sqrt(3)`, 30 deg ahead, and the terminal (phase) voltage `sqrt(3)` times the state's.
/// The delta is the usual starter's: winding U across lines L1 and L2 (U2 to V1), so its
/// voltage leads the star's by 30 deg (the other sequence, U across L3 and L1, lags: the
/// phase shift's sign flips, which moves only the reclosing angle of the change).
/// Hence the textbook star start: a third of the direct-on-line torque and line current
/// (exactly, with no source impedance; `engine/tests/engine/electric.rs`). The dq model has
/// no zero sequence: a delta's circulating current is not modelled (it is zero for a
/// balanced supply and a symmetric, unsaturated machine).
pub const STAR_STAGE: StarStage = StarStage {
    voltage_scale: 0.577_350_269_189_625_8,
    phase_shift_rad: -std::f64::consts::FRAC_PI_6,
    impedance_scale: 1.0 / 3.0,
};

/// The factors of [`STAR_STAGE`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StarStage {
    /// Source voltage scale in the machine's frame, `1/sqrt(3)`.
    pub voltage_scale: f64,
    /// Source phase shift in the machine's frame [rad], -30 deg.
    pub phase_shift_rad: f64,
    /// Source impedance scale, 1/3.
    pub impedance_scale: f64,
}

/// A named electrical event (SPEC.md 9.3).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Event {
    /// Its name (the key of its metrics and of its study inputs).
    pub name: String,
    /// What it does.
    pub kind: EventKind,
    /// When it starts [s].
    pub t_s: f64,
    /// How long it lasts [s] (0 for a field application).
    pub duration_s: f64,
    /// Its metrics' window extends this long past its end [s].
    pub window_s: f64,
}

impl Event {
    /// Its end, `t_s + duration_s` [s].
    pub fn end_s(&self) -> f64 {
        self.t_s + self.duration_s
    }

    /// The end of its metrics window, `end_s + window_s` [s].
    pub fn window_end_s(&self) -> f64 {
        self.end_s() + self.window_s
    }
}

/// The supply of a machine modelled by its windings (SPEC.md 9.2): a balanced three-phase
/// source of line-to-line rms voltage `voltage_v` and frequency `frequency_hz` behind a
/// series impedance `R + j w L` per phase, closed at `t = 0` with phase a's source voltage
/// `sqrt(2/3) V cos(w t + a_on)`.
///
/// The source impedance is in series with each stator phase, so in the machine's dq circuit
/// it adds to the stator's resistance and leakage ([`Supply::with_source`]); the terminal
/// voltage is the source's less the drop across that impedance.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Supply {
    /// Source line-to-line rms voltage [V].
    pub voltage_v: f64,
    /// Source frequency [Hz].
    pub frequency_hz: f64,
    /// Source resistance per phase [ohm].
    pub resistance_ohm: f64,
    /// Source inductance per phase [H].
    pub inductance_h: f64,
    /// Phase a's source voltage angle at `t = 0`, `a_on` [rad].
    pub switch_on_angle_rad: f64,
}

impl Supply {
    /// The machine's rated voltage and frequency, no source impedance, `a_on = 0`.
    pub fn rated(b: &Bases) -> Self {
        Self {
            voltage_v: b.voltage_v,
            frequency_hz: b.frequency_hz,
            resistance_ohm: 0.0,
            inductance_h: 0.0,
            switch_on_angle_rad: 0.0,
        }
    }

    /// Peak phase voltage `sqrt(2/3) V` [V].
    pub fn peak_phase_voltage(&self) -> f64 {
        (2.0f64 / 3.0).sqrt() * self.voltage_v
    }

    /// Angular frequency `2 pi f` [rad/s].
    pub fn omega(&self) -> f64 {
        2.0 * PI * self.frequency_hz
    }

    /// `c` with the source impedance in series with its stator: the stator resistance and
    /// leakage inductance increased by the source's.
    pub fn with_source(&self, c: &Circuit) -> Circuit {
        let mut c = c.clone();
        c.stator_resistance_ohm += self.resistance_ohm;
        c.stator_leakage_h += self.inductance_h;
        c
    }
}

impl Windings {
    /// The field voltage once applied [V]: `excitation`'s voltage, or `R_f` times the field
    /// current that gives `field_current_pu` times rated open-circuit voltage (`None` without
    /// a field winding).
    pub fn field_voltage(&self) -> Option<f64> {
        let f = self.circuit.d.field?;
        Some(match self.excitation {
            FieldExcitation::CurrentPu(k) => {
                f.resistance_ohm * self.circuit.no_load_field_current(k)
            }
            FieldExcitation::Voltage(v) => v,
        })
    }

    /// The field's resistance factor during the asynchronous run-up: 1 + the discharge
    /// ratio for a synchronous machine (1 where there is no field).
    pub fn run_up_field_factor(&self) -> f64 {
        if self.circuit.d.field.is_some() {
            1.0 + self.field_discharge_ratio
        } else {
            1.0
        }
    }
}

/// A machine running steadily on its supply (`[simulation] start = "running"`): the state a
/// run starts from instead of rest, so that an event (a terminal fault, a dip, a transfer)
/// is simulated from the operating point it meets in service rather than after a start-up
/// whose residual transients it would inherit.
///
/// - **Synchronous and reluctance machines** run at synchronous speed with the field on its
///   exciter (its current `v_f / R_f`) and no damper current. In the rotor's frame every
///   quantity is constant, so with the source impedance in the stator's circuit
///   ([`Supply::with_source`]) the currents solve the linear system
///   `R i - w_e J L i = v(delta)`, `v_d = V cos delta`, `v_q = V sin delta` (`delta` the
///   supply's angle from the d axis, the state `theta` of the step). The load angle is the
///   root of `T_e(delta) = T_load` on the stable branch (`dT_e/d delta > 0`) nearest the
///   no-load angle; the largest `T_e` over `delta` is the pull-out torque on this supply.
/// - **Induction machines** run at the slip where the mean air-gap torque equals the
///   load's at that speed, on the stable branch (below the breakdown slip); the fluxes are
///   the phasor solution at that slip (as [`Circuit::locked_slip`], with the supply's voltage
///   and impedance), taken at `t = 0` with the rotor's d axis on phase a.
///
/// `load` is the total load on the motor at a motor speed [rad/s] (every node's, referred).
/// The point is steady, so it is given at any instant `t0` of its own time (the supply's
/// angle `w t0 + a_on`): a run may start at the instant that puts an event's switching on its
/// step grid ([`crate::model::SolverParams::running_state`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunningPoint {
    /// Slip `1 - p w_m / w_s` (0 for a synchronous or reluctance machine).
    pub slip: f64,
    /// Motor speed [rad/s].
    pub speed_rad_s: f64,
    /// The supply's angle from the rotor's d axis at `t0` [rad]: a synchronous machine's
    /// load angle measured from its d axis (`pi/2` plus the angle by which the supply leads
    /// the excitation voltage); for an induction machine `a_on + s w t0`, the rotor's d
    /// axis on phase a at `t = 0`.
    pub delta_rad: f64,
    /// Phase a's supply angle at `t0`, `w t0 + a_on`, wrapped [rad].
    pub supply_angle_rad: f64,
    /// The winding fluxes at `t0` in state order (d windings, then q) [Wb].
    pub psi: Vec<f64>,
    /// The air-gap torque [N m] (the load's).
    pub torque_nm: f64,
    /// The largest steady torque on this supply [N m]: pull-out (synchronous, reluctance)
    /// or breakdown (induction).
    pub max_torque_nm: f64,
    /// Peak phase current of the stator [A].
    pub stator_current_a: f64,
}

impl Windings {
    /// The steady running point on the supply under the load `load(w_m)` [N m], at the
    /// instant `t0` [s] (see [`RunningPoint`]). `Err` naming `motor.load_torque_scale` when the
    /// load exceeds the largest steady torque the machine develops on its supply.
    pub fn running_point(&self, load: &dyn Fn(f64) -> f64, t0: f64) -> Result<RunningPoint> {
        let c = self.supply.with_source(&self.circuit);
        let we = self.supply.omega();
        let pp = f64::from(c.bases.pole_pairs);
        let vs = self.supply.peak_phase_voltage();
        let n = c.states();
        let nd = c.d.size();
        let l = c.inductance();
        let k_te = 1.5 * pp;
        let wrap = |x: f64| (x + PI).rem_euclid(2.0 * PI) - PI;
        let torque = |i: &DVector<f64>| {
            let psi = &l * i;
            k_te * (psi[0] * i[nd] - psi[nd] * i[0])
        };
        let too_much = |max: f64, t: f64| Error::Invalid {
            key: "motor.load_torque_scale".into(),
            value: format!("{t:.6e} N m of load at the running speed"),
            allowed: format!(
                "a load the machine carries on its supply with simulation.start = \"running\" \
                 (its largest steady torque there: {max:.6e} N m)"
            ),
        };
        if c.kind.salient() {
            let w_m = we / pp;
            let t_l = load(w_m);
            let lu = c.slip_matrix(0.0, we, 1.0).map(|z| z.re).lu();
            let unit = |k: usize, x: f64| -> Result<DVector<f64>> {
                let mut v = DVector::zeros(n);
                v[k] = x;
                lu.solve(&v)
                    .ok_or_else(|| Error::Numerical("running point: singular circuit".into()))
            };
            let ic = unit(0, vs)?;
            let is = unit(nd, vs)?;
            let i_f = match (c.d.field.is_some(), self.field_voltage()) {
                (true, Some(v_f)) => unit(1, v_f)?,
                _ => DVector::zeros(n),
            };
            let current = |d: f64| &ic * d.cos() + &is * d.sin() + &i_f;
            let t_of = |d: f64| torque(&current(d));
            // The torque over a whole turn of the load angle: the stable roots, the no-load
            // angle and the pull-out torque.
            const GRID: usize = 3600;
            let at = |k: usize| -PI + 2.0 * PI * k as f64 / GRID as f64;
            let ts: Vec<f64> = (0..=GRID).map(|k| t_of(at(k))).collect();
            let max = ts.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let rising = |level: f64| -> Vec<usize> {
                (0..GRID)
                    .filter(|&k| ts[k] - level < 0.0 && ts[k + 1] - level >= 0.0)
                    .collect()
            };
            let refine = |k: usize, level: f64| {
                let (mut lo, mut hi) = (at(k), at(k + 1));
                for _ in 0..80 {
                    let mid = 0.5 * (lo + hi);
                    if t_of(mid) < level {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                0.5 * (lo + hi)
            };
            let d0 = rising(0.0)
                .first()
                .map(|&k| refine(k, 0.0))
                .ok_or_else(|| too_much(max, t_l))?;
            let delta = rising(t_l)
                .into_iter()
                .map(|k| refine(k, t_l))
                .min_by(|a, b| wrap(a - d0).abs().total_cmp(&wrap(b - d0).abs()))
                .ok_or_else(|| too_much(max, t_l))?;
            let i = current(delta);
            let psi = &l * &i;
            return Ok(RunningPoint {
                slip: 0.0,
                speed_rad_s: w_m,
                delta_rad: wrap(delta),
                supply_angle_rad: wrap(we * t0 + self.supply.switch_on_angle_rad),
                psi: psi.iter().copied().collect(),
                torque_nm: torque(&i),
                max_torque_nm: max,
                stator_current_a: i[0].hypot(i[nd]),
            });
        }
        // Induction: the phasors at a slip, then the slip of the load on the stable branch.
        let d0 = self.supply.switch_on_angle_rad;
        let phasors = |slip: f64| -> Result<DVector<Complex<f64>>> {
            let a = c.slip_matrix(slip, we, 1.0);
            let rot = Complex::from_polar(vs, d0);
            let mut v = DVector::<Complex<f64>>::zeros(n);
            v[0] = rot;
            v[nd] = Complex::new(0.0, -1.0) * rot;
            a.lu()
                .solve(&v)
                .ok_or_else(|| Error::Numerical(format!("running point at slip {slip}")))
        };
        let lc = l.map(|x| Complex::new(x, 0.0));
        let mean = |slip: f64| -> Result<f64> {
            let i = phasors(slip)?;
            let psi = &lc * &i;
            Ok(0.5 * k_te * (psi[0] * i[nd].conj() - psi[nd] * i[0].conj()).re)
        };
        let speed = |slip: f64| (1.0 - slip) * we / pp;
        // Breakdown: the largest mean torque over slips in (0, 1] on a logarithmic grid.
        let grid: Vec<f64> = (0..=600)
            .map(|k| 1e-6 * 1e6f64.powf(k as f64 / 600.0))
            .collect();
        let torques: Vec<f64> = grid.iter().map(|&s| mean(s)).collect::<Result<_>>()?;
        let (kb, max) =
            torques
                .iter()
                .copied()
                .enumerate()
                .fold(
                    (0, f64::NEG_INFINITY),
                    |a, (k, t)| if t > a.1 { (k, t) } else { a },
                );
        let excess = |s: f64| -> Result<f64> { Ok(mean(s)? - load(speed(s))) };
        let slip = if excess(grid[0])? >= 0.0 {
            grid[0]
        } else {
            let k = (0..kb)
                .find(|&k| excess(grid[k + 1]).is_ok_and(|e| e >= 0.0))
                .ok_or_else(|| too_much(max, load(speed(grid[kb]))))?;
            let (mut lo, mut hi) = (grid[k], grid[k + 1]);
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if excess(mid)? < 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            0.5 * (lo + hi)
        };
        let i = phasors(slip)?;
        // At t0: every rotor-frame quantity turned by the slip angle `s w t0`.
        let turn = Complex::from_polar(1.0, slip * we * t0);
        let i0: DVector<f64> = i.map(|x| (x * turn).re);
        let psi = &l * &i0;
        Ok(RunningPoint {
            slip,
            speed_rad_s: speed(slip),
            delta_rad: wrap(d0 + slip * we * t0),
            supply_angle_rad: wrap(we * t0 + d0),
            psi: psi.iter().copied().collect(),
            torque_nm: mean(slip)?,
            max_torque_nm: max,
            stator_current_a: (0.5 * (i[0] + Complex::new(0.0, 1.0) * i[nd])).norm(),
        })
    }
}

/// An induction machine's equivalent circuit in SI (per phase, star equivalent, rotor
/// referred to the stator): a single cage, or a double cage as two rotor branches in parallel
/// behind the magnetising reactance.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InductionParams {
    /// Stator resistance [ohm].
    pub stator_resistance_ohm: f64,
    /// Stator leakage inductance [H].
    pub stator_leakage_h: f64,
    /// Magnetising inductance [H].
    pub magnetising_h: f64,
    /// The cage or cages.
    pub cages: Vec<Winding>,
}

impl InductionParams {
    /// The circuit (the cages on both axes; module docs), after checking that every
    /// resistance and inductance is positive and that there are one or two cages.
    pub fn to_circuit(&self, bases: Bases) -> Result<Circuit> {
        positive("stator_resistance_ohm", self.stator_resistance_ohm)?;
        positive("stator_leakage_h", self.stator_leakage_h)?;
        positive("magnetising_h", self.magnetising_h)?;
        if !(1..=2).contains(&self.cages.len()) {
            return Err(invalid("rotor", self.cages.len() as f64, "1 or 2 cages"));
        }
        let names = [
            ("rotor_resistance_ohm", "rotor_leakage_h"),
            ("rotor2_resistance_ohm", "rotor2_leakage_h"),
        ];
        for (c, (kr, kl)) in self.cages.iter().zip(names) {
            positive(kr, c.resistance_ohm)?;
            positive(kl, c.leakage_h)?;
        }
        let axis = Axis {
            magnetising_h: self.magnetising_h,
            field: None,
            dampers: self.cages.clone(),
        };
        Ok(Circuit {
            kind: Kind::Induction,
            bases,
            stator_resistance_ohm: self.stator_resistance_ohm,
            stator_leakage_h: self.stator_leakage_h,
            d: axis.clone(),
            q: axis,
        })
    }
}

/// The windings at a locked rotor speed, integrated in time by the trapezoidal rule (the
/// average-acceleration Newmark rule for first-order states, SPEC.md 9.4): the fluxes `psi`
/// with `dpsi/dt = v - R L^-1 psi + w_r J psi` (`J` the speed-voltage rotation of the two
/// stator rows, `w_r` the rotor's electrical speed). The stator is supplied with balanced
/// voltages of amplitude `V_b` at the rated frequency ([`LockedRun::supplied`]) or shorted
/// ([`LockedRun::short_circuit`]); the field winding, where there is one, has a constant
/// voltage. Linear at a fixed speed, so each step is one product with matrices formed once.
pub struct LockedRun {
    nd: usize,
    slip: f64,
    we: f64,
    /// Stator voltage amplitude (0: shorted) [V].
    supply_v: f64,
    /// Field voltage (row 1) [V].
    field_v: f64,
    has_field: bool,
    dt: f64,
    /// The rotor's d axis from phase a at `t = 0` [rad].
    theta0: f64,
    /// A line-to-line fault between phases b and c (the stator voltage is then the
    /// constraint's, [`LockedRun::line_to_line_short_circuit`]).
    bc_fault: bool,
    /// The voltages applied at `t` (the previous step's end).
    applied: DVector<f64>,
    /// `A` of `dpsi/dt = A psi + v`.
    a: DMatrix<f64>,
    /// `(I - dt/2 A)^-1` and `(I + dt/2 A)`.
    lhs_inv: DMatrix<f64>,
    rhs: DMatrix<f64>,
    l_inv: DMatrix<f64>,
    pole_pairs: f64,
    /// Time [s].
    pub t: f64,
    /// Winding flux linkages, d windings then q, in [`Circuit::inductance`]'s order [Wb].
    pub psi: DVector<f64>,
}

impl LockedRun {
    fn with(c: &Circuit, slip: f64, field_resistance_factor: f64, dt: f64) -> Result<Self> {
        let n = c.states();
        let nd = c.d.size();
        let l_inv = c.inductance_inverse()?;
        let r = c.resistances(field_resistance_factor);
        let we = c.bases.omega();
        let wr = (1.0 - slip) * we;
        // A = -R L^-1 + the speed rows: dpsi_d/dt += w_r psi_q, dpsi_q/dt -= w_r psi_d.
        let mut a = -DMatrix::from_diagonal(&r) * &l_inv;
        a[(0, nd)] += wr;
        a[(nd, 0)] -= wr;
        let id = DMatrix::<f64>::identity(n, n);
        let lhs_inv = (&id - &a * (0.5 * dt))
            .try_inverse()
            .ok_or_else(|| Error::Numerical("singular trapezoidal matrix".into()))?;
        let rhs = &id + &a * (0.5 * dt);
        Ok(Self {
            nd,
            slip,
            we,
            supply_v: c.bases.voltage(),
            field_v: 0.0,
            has_field: c.d.field.is_some(),
            dt,
            theta0: 0.0,
            bc_fault: false,
            applied: DVector::zeros(n),
            a,
            lhs_inv,
            rhs,
            l_inv,
            pole_pairs: f64::from(c.bases.pole_pairs),
            t: 0.0,
            psi: DVector::zeros(n),
        })
    }

    /// From zero flux, the supply (rated voltage and frequency) closed at `t = 0`: phase a's
    /// voltage `V_b cos(w_e t)`, the rotor's d axis on phase a at `t = 0`, the rotor at slip
    /// `slip`, the field (if any) closed through `field_resistance_factor` times its
    /// resistance.
    pub fn supplied(c: &Circuit, slip: f64, field_resistance_factor: f64, dt: f64) -> Result<Self> {
        let mut run = Self::with(c, slip, field_resistance_factor, dt)?;
        run.applied = run.voltage(0.0);
        Ok(run)
    }

    /// A three-phase terminal short circuit at `t = 0` from no load at synchronous speed, the
    /// field current `field_current_pu` times the one that gives rated open-circuit voltage
    /// (`i_f0 = field_current_pu V_b / (w L_md)`), held by a constant field voltage
    /// `R_f i_f0`.
    pub fn short_circuit(c: &Circuit, field_current_pu: f64, dt: f64) -> Result<Self> {
        let Some(f) = c.d.field else {
            return Err(Error::BadInput(
                "a terminal short circuit from no load needs a field winding (a synchronous machine)"
                    .into(),
            ));
        };
        let mut run = Self::with(c, 0.0, 1.0, dt)?;
        let i_f0 = c.no_load_field_current(field_current_pu);
        let mut i0 = DVector::zeros(c.states());
        i0[1] = i_f0;
        run.psi = c.inductance() * i0;
        run.supply_v = 0.0;
        run.field_v = f.resistance_ohm * i_f0;
        run.applied = run.voltage(0.0);
        Ok(run)
    }

    /// A line-to-line terminal short circuit between phases b and c at `t = 0` from no load
    /// at synchronous speed (star stator, isolated neutral), the field as in
    /// [`LockedRun::short_circuit`], the rotor's d axis at `theta0` from phase a at the
    /// fault. The fault is the constraint `i_a = 0` and `v_b = v_c`: in the rotor frame the
    /// stator voltage is `u (cos theta, -sin theta)` (`u` = `v_a`) and the current lies
    /// along `(sin theta, cos theta)`; each step solves for the `u` that keeps `i_a = 0` at
    /// its end (the trapezoidal step is linear in `u`), and the first step starts from the
    /// `u` that keeps `di_a/dt = 0` at `t = 0`.
    pub fn line_to_line_short_circuit(
        c: &Circuit,
        field_current_pu: f64,
        theta0: f64,
        dt: f64,
    ) -> Result<Self> {
        let mut run = Self::short_circuit(c, field_current_pu, dt)?;
        run.theta0 = theta0;
        run.bc_fault = true;
        let e = run.direction(0.0);
        let v_f = run.voltage(0.0);
        let li = &run.l_inv;
        let u0 = -(e.dot(&(li * (&run.a * &run.psi + &v_f)))) / e.dot(&(li * &e));
        run.applied = v_f + e * u0;
        Ok(run)
    }

    /// The rotor's d axis from phase a at time `t` [rad].
    pub fn rotor_angle(&self, t: f64) -> f64 {
        self.theta0 + self.rotor_speed() * t
    }

    /// `(cos theta, -sin theta)` on the two stator rows at time `t`: phase a's direction
    /// (`x_a = e . x_dq`).
    fn direction(&self, t: f64) -> DVector<f64> {
        let th = self.rotor_angle(t);
        let mut e = DVector::zeros(self.psi.len());
        e[0] = th.cos();
        e[self.nd] = -th.sin();
        e
    }

    /// The winding voltages of the supply and the field at time `t`, in
    /// [`LockedRun::psi`]'s order [V] (under a line-to-line fault the stator's are the
    /// constraint's: [`LockedRun::applied`]).
    pub fn voltage(&self, t: f64) -> DVector<f64> {
        let mut v = DVector::zeros(self.psi.len());
        let ang = self.slip * self.we * t;
        v[0] = self.supply_v * ang.cos();
        v[self.nd] = self.supply_v * ang.sin();
        if self.has_field {
            v[1] = self.field_v;
        }
        v
    }

    /// One step of the trapezoidal rule.
    pub fn step(&mut self) {
        let t1 = self.t + self.dt;
        let v1 = self.voltage(t1);
        let h = 0.5 * self.dt;
        let known = &self.lhs_inv * (&self.rhs * &self.psi + (&self.applied + &v1) * h);
        if self.bc_fault {
            // i_a(t1) = e . L^-1 (known + u g) = 0, with g the flux per unit of u.
            let e = self.direction(t1);
            let g = &self.lhs_inv * &e * h;
            let u = -e.dot(&(&self.l_inv * &known)) / e.dot(&(&self.l_inv * &g));
            self.psi = known + g * u;
            self.applied = v1 + e * u;
        } else {
            self.psi = known;
            self.applied = v1;
        }
        self.t = t1;
    }

    /// The winding voltages applied at the present time [V].
    pub fn applied(&self) -> &DVector<f64> {
        &self.applied
    }

    /// The stator's phase currents `(i_a, i_b, i_c)` [A] (no zero sequence).
    pub fn phase_currents(&self) -> [f64; 3] {
        let (id, iq) = self.stator_current();
        let th = self.rotor_angle(self.t);
        let third = 2.0 * PI / 3.0;
        [0.0, -third, third].map(|o| id * (th + o).cos() - iq * (th + o).sin())
    }

    /// The rotor's electrical speed `w_r` [rad/s].
    pub fn rotor_speed(&self) -> f64 {
        (1.0 - self.slip) * self.we
    }

    /// The step [s].
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The winding currents, in [`LockedRun::psi`]'s order [A].
    pub fn currents(&self) -> DVector<f64> {
        &self.l_inv * &self.psi
    }

    /// The stator's d and q current [A].
    pub fn stator_current(&self) -> (f64, f64) {
        let i = self.currents();
        (i[0], i[self.nd])
    }

    /// The stator's d and q flux linkage [Wb] (at no load, the terminal voltage is `w psi`).
    pub fn stator_flux(&self) -> (f64, f64) {
        (self.psi[0], self.psi[self.nd])
    }

    /// The air-gap torque `3/2 p (psi_d i_q - psi_q i_d)` [N m].
    pub fn torque(&self) -> f64 {
        airgap_torque(self.pole_pairs, self.nd, &self.psi, &self.currents())
    }
}

/// The windings driving one rigid rotor (inertia `J`, load torque `T_L(w)`), switched on to
/// the rated supply at `t = 0` from rest: the single-mass form of the joint step of SPEC.md
/// 9.4, integrated by the trapezoidal rule (the average-acceleration Newmark rule for
/// first-order states) with Newton on the joint residual of the fluxes and the speed. The
/// fluxes are eliminated onto the speed row ([`RigidStart::step`]), which is how the train's
/// step couples the windings to its motor node: only that node's diagonal and residual
/// change.
///
/// States: the fluxes `psi` in the rotor's frame, the mechanical speed `w`, and the supply's
/// angle from the rotor's d axis `delta = w_e t + a_on - p phi` (wrapped to `[-pi, pi)`),
/// so that the stator voltage is `V_b (cos delta, sin delta)` and no absolute angle is
/// carried. `dpsi/dt = v(delta) - R L^-1 psi + p w J psi`, `J dw/dt = T_e(psi) - T_L(w)`,
/// `ddelta/dt = w_e - p w`.
pub struct RigidStart<'a> {
    nd: usize,
    vb: f64,
    we: f64,
    p: f64,
    inertia: f64,
    load: &'a dyn Fn(f64) -> (f64, f64),
    r: DVector<f64>,
    l_inv: DMatrix<f64>,
    /// The field's start: (apply speed [rad/s], its resistance [ohm], the field voltage
    /// once applied [V]), synchronous machines only.
    field: Option<(f64, f64, f64)>,
    /// Field voltage now [V] (zero before the field is applied).
    field_v: f64,
    /// Pull-in (SPEC.md 9.1).
    sync: Synchronism<f64>,
    /// A salient machine (synchronous or reluctance): one that can pull in.
    salient: bool,
    /// Time [s].
    pub t: f64,
    /// Fluxes [Wb].
    pub psi: DVector<f64>,
    /// Mechanical speed [rad/s].
    pub w: f64,
    /// Supply angle from the rotor's d axis [rad].
    pub delta: f64,
    /// Newton updates of the last step.
    pub newton_iters: u32,
    /// When the field was applied [s].
    pub t_field_s: Option<f64>,
    /// Pull-in (a synchronous machine with its field applied, or a reluctance machine):
    /// synchronism reached and held, `|w/w_syn - 1| < 1e-3` for 5 electrical cycles; the
    /// time it was first reached [s].
    pub t_pullin_s: Option<f64>,
}

impl<'a> RigidStart<'a> {
    /// From rest and zero flux, the supply closed at `t = 0` with phase a's voltage
    /// `V_b cos(w_e t + a_on)`; `load(w)` gives `T_L` and `dT_L/dw`; the field (if any) closed
    /// through `field_resistance_factor` times its resistance.
    pub fn new(
        c: &Circuit,
        inertia_kgm2: f64,
        load: &'a dyn Fn(f64) -> (f64, f64),
        switch_on_angle_rad: f64,
        field_resistance_factor: f64,
    ) -> Result<Self> {
        let l_inv = c.inductance_inverse()?;
        Ok(Self {
            nd: c.d.size(),
            vb: c.bases.voltage(),
            we: c.bases.omega(),
            p: f64::from(c.bases.pole_pairs),
            inertia: inertia_kgm2,
            load,
            r: c.resistances(field_resistance_factor),
            l_inv,
            field: None,
            field_v: 0.0,
            sync: Synchronism::default(),
            salient: c.kind.salient(),
            t_field_s: None,
            t_pullin_s: None,
            t: 0.0,
            psi: DVector::zeros(c.states()),
            w: 0.0,
            delta: wrap(switch_on_angle_rad),
            newton_iters: 0,
        })
    }

    /// A synchronous machine's start (SPEC.md 9.1): the field closed through its discharge
    /// resistor ([`Windings::run_up_field_factor`], whatever [`RigidStart::new`] was given),
    /// then, when the speed first reaches
    /// `w.field_apply_speed_pu`, closed on its exciter: its own resistance and the voltage of
    /// `w.excitation` (a current per unit of the no-load rated-voltage one, `R_f i_f`).
    pub fn with_field(mut self, w: &Windings) -> Result<Self> {
        let c = &w.circuit;
        let Some(f) = c.d.field else {
            return Err(Error::BadInput(
                "a field start needs a field winding (a synchronous machine)".into(),
            ));
        };
        let v_f = w.field_voltage().expect("a field winding");
        self.field = Some((
            w.field_apply_speed_pu * c.bases.synchronous_speed(),
            f.resistance_ohm,
            v_f,
        ));
        self.r[1] = f.resistance_ohm * w.run_up_field_factor();
        Ok(self)
    }

    /// The flux derivative at `(psi, w, delta)`.
    fn f(&self, psi: &DVector<f64>, w: f64, delta: f64) -> DVector<f64> {
        let i = &self.l_inv * psi;
        let mut d = -i.component_mul(&self.r);
        let wr = self.p * w;
        d[0] += self.vb * delta.cos() + wr * psi[self.nd];
        d[self.nd] += self.vb * delta.sin() - wr * psi[0];
        if self.field.is_some() {
            d[1] += self.field_v;
        }
        d
    }

    /// The air-gap torque of `psi` and its gradient in `psi`.
    fn torque(&self, psi: &DVector<f64>) -> (f64, DVector<f64>) {
        let (nd, k) = (self.nd, 1.5 * self.p);
        let i = &self.l_inv * psi;
        let t = airgap_torque(self.p, nd, psi, &i);
        let mut g =
            (self.l_inv.row(nd).transpose() * psi[0] - self.l_inv.row(0).transpose() * psi[nd]) * k;
        g[0] += k * i[nd];
        g[nd] -= k * i[0];
        (t, g)
    }

    /// The air-gap torque [N m].
    pub fn airgap_torque(&self) -> f64 {
        self.torque(&self.psi).0
    }

    /// The stator's d and q current [A].
    pub fn stator_current(&self) -> (f64, f64) {
        let i = &self.l_inv * &self.psi;
        (i[0], i[self.nd])
    }

    /// One step of `dt`: Newton on the joint residual, the fluxes eliminated onto the speed
    /// (Schur complement), until the speed update is below `1e-12` of the synchronous speed
    /// and the flux update below `1e-12` of the fluxes (at most 20 updates; `Err` if it does
    /// not converge).
    pub fn step(&mut self, dt: f64) -> Result<()> {
        let h = 0.5 * dt;
        let n = self.psi.len();
        let (nd, p, j) = (self.nd, self.p, self.inertia);
        let f0 = self.f(&self.psi, self.w, self.delta);
        let (te0, _) = self.torque(&self.psi);
        let (tl0, _) = (self.load)(self.w);
        let (mut psi1, mut w1) = (self.psi.clone(), self.w);
        let w_syn = self.we / p;
        let psi_b = self.vb / self.we;
        for it in 1..=20 {
            let delta1 = self.delta + h * (2.0 * self.we - p * (self.w + w1));
            let f1 = self.f(&psi1, w1, delta1);
            let (te1, g) = self.torque(&psi1);
            let (tl1, dtl1) = (self.load)(w1);
            let r_psi = &psi1 - &self.psi - (&f0 + &f1) * h;
            let r_w = w1 - self.w - (h / j) * (te0 - tl0 + te1 - tl1);
            // dR_psi/dpsi1 = I - h (-R L^-1 + p w1 J); dR_psi/dw1 = -h (p J psi1 + dv/ddelta
            // ddelta/dw1) with ddelta/dw1 = -h p.
            let mut dpsi =
                DMatrix::<f64>::identity(n, n) + DMatrix::from_diagonal(&self.r) * &self.l_inv * h;
            dpsi[(0, nd)] -= h * p * w1;
            dpsi[(nd, 0)] += h * p * w1;
            let mut dw = DVector::zeros(n);
            dw[0] = -h * (p * psi1[nd] + self.vb * (-delta1.sin()) * (-h * p));
            dw[nd] = -h * (-p * psi1[0] + self.vb * delta1.cos() * (-h * p));
            // dR_w/dpsi1 = -(h/J) g, dR_w/dw1 = 1 + (h/J) dT_L/dw.
            let lu = dpsi.lu();
            let y_r = lu
                .solve(&r_psi)
                .ok_or_else(|| Error::Numerical("singular winding Newton matrix".into()))?;
            let y_w = lu
                .solve(&dw)
                .ok_or_else(|| Error::Numerical("singular winding Newton matrix".into()))?;
            // Condensed speed row: (dRw/dw - B D^-1 C) dw = -(R_w - B D^-1 R_psi), B = -(h/J) g.
            let a = 1.0 + (h / j) * dtl1 + (h / j) * g.dot(&y_w);
            let rhs = -(r_w + (h / j) * g.dot(&y_r));
            let d_w = rhs / a;
            let d_psi = -(y_r + y_w * d_w);
            psi1 += &d_psi;
            w1 += d_w;
            self.newton_iters = it;
            if d_w.abs() <= 1e-12 * w_syn && d_psi.norm() <= 1e-12 * (psi1.norm() + psi_b) {
                self.delta = wrap(self.delta + h * (2.0 * self.we - p * (self.w + w1)));
                self.psi = psi1;
                self.w = w1;
                self.t += dt;
                self.after_step();
                return Ok(());
            }
        }
        Err(Error::Numerical(format!(
            "winding Newton did not converge at t = {} s",
            self.t
        )))
    }
}

impl RigidStart<'_> {
    /// The field's application and the pull-in test at a step's end (the field's voltage and
    /// resistance change from the next step on).
    fn after_step(&mut self) {
        if let (Some((w_apply, r_f, v_f)), None) = (self.field, self.t_field_s) {
            if self.w >= w_apply {
                self.t_field_s = Some(self.t);
                self.r[1] = r_f;
                self.field_v = v_f;
            }
        }
        let excited = self.field.is_none() || self.t_field_s.is_some();
        let w_syn = self.we / self.p;
        let pulled = self.sync.update(
            self.t,
            self.w,
            None,
            (w_syn, self.we),
            self.salient && excited,
        );
        if self.t_pullin_s.is_none() {
            self.t_pullin_s = pulled;
        }
    }
}

/// `x` wrapped to `[-pi, pi)`.
fn wrap(x: f64) -> f64 {
    (x + PI).rem_euclid(2.0 * PI) - PI
}
