//! Electrical machines (`model::machine`, SPEC.md 9.6) against independent references:
//!
//! - an induction machine at a locked slip: the mean air-gap torque of the dq model, by
//!   phasors and by time stepping the windings, against the steady-state equivalent circuit's
//!   torque in Thevenin form (written here from the per-phase circuit), single and double
//!   cage, at 10 slips, to 1e-4;
//! - a salient synchronous machine at a locked slip: the mean and twice-slip-frequency
//!   torque of the phasor solution against the same windings stepped in time and Fourier
//!   analysed here;
//! - open circuit at synchronous speed: terminal voltage = field current (p.u.) x rated;
//! - the three-phase terminal short circuit from no load: x_d', x_d'', T_d', T_d'' fitted to
//!   the simulated current (variable projection, Nelder-Mead written here) against the
//!   classical values; the line-to-line one: against a phase-coordinate model written here
//!   (angle-dependent inductances, the fault as a constraint, RK4), and its steady current
//!   against symmetrical components; the energy balance of every step;
//! - the windings driving a rigid rotor: a cage motor's direct-on-line start against RK4 on
//!   the same equations and its final slip against the equivalent circuit's equilibrium; a
//!   synchronous start with field application, pull-in, and the load angle against the
//!   steady-state dq equations;
//! - the classical conversion of IEC 60034-4's standard parameters: the circuit's reactances
//!   seen from the stator (its operational inductance, computed here from the circuit's
//!   matrices at zero and infinite frequency and at the field's own) and the bad-input errors.

use super::physics::rel;
use nalgebra::{Complex, DMatrix};
use std::f64::consts::PI;
use torsim_engine::model::machine::{
    Bases, Circuit, InductionParams, LockedRun, StandardParams, StepSpeed, Synchronism, Winding,
};

/// A 4-pole 400 V 50 Hz cage motor of about 55 kW (illustrative per-phase values, star
/// equivalent).
fn induction(double: bool) -> Circuit {
    let w = 2.0 * PI * 50.0;
    let mut cages = vec![Winding {
        resistance_ohm: 0.04,
        leakage_h: 0.2 / w,
    }];
    if double {
        // A resistive outer cage with little leakage, a deep inner one.
        cages[0] = Winding {
            resistance_ohm: 0.25,
            leakage_h: 0.08 / w,
        };
        cages.push(Winding {
            resistance_ohm: 0.03,
            leakage_h: 0.45 / w,
        });
    }
    InductionParams {
        stator_resistance_ohm: 0.05,
        stator_leakage_h: 0.2 / w,
        magnetising_h: 8.0 / w,
        cages,
    }
    .to_circuit(Bases {
        apparent_power_va: 65e3,
        voltage_v: 400.0,
        frequency_hz: 50.0,
        pole_pairs: 2,
    })
    .unwrap()
}

/// The per-phase equivalent circuit's torque (rms phase voltage `V/sqrt(3)`): Thevenin form
/// of the stator side, the rotor branch (one cage, or two cages in parallel) at slip `s`,
/// `T = 3 p |V_th|^2 Re(Z_r) / (w |Z_th + Z_r|^2)` (for one cage the textbook
/// `3 p V_th^2 (R_r/s) / (w ((R_th + R_r/s)^2 + (X_th + X_lr)^2))`).
fn equivalent_circuit_torque(c: &Circuit, s: f64) -> f64 {
    let w = c.bases.omega();
    let j = Complex::new(0.0, 1.0);
    let v_ph = Complex::new(c.bases.voltage_v / 3f64.sqrt(), 0.0);
    let zs = c.stator_resistance_ohm + j * w * c.stator_leakage_h;
    let zm = j * w * c.d.magnetising_h;
    let v_th = v_ph * zm / (zs + zm);
    let z_th = zm * zs / (zm + zs);
    let zr =
        c.d.dampers
            .iter()
            .map(|k| 1.0 / (k.resistance_ohm / s + j * w * k.leakage_h))
            .sum::<Complex<f64>>()
            .inv();
    let i_r = v_th / (z_th + zr);
    3.0 * f64::from(c.bases.pole_pairs) * i_r.norm_sqr() * zr.re / w
}

const SLIPS: [f64; 10] = [0.005, 0.01, 0.02, 0.04, 0.07, 0.1, 0.2, 0.4, 0.7, 1.0];

#[test]
fn induction_locked_slip_torque_matches_equivalent_circuit() {
    for double in [false, true] {
        let c = induction(double);
        for s in SLIPS {
            let want = equivalent_circuit_torque(&c, s);
            let got = c.locked_slip(s, 1.0).unwrap();
            // Phasors: the same linear equations solved another way (to rounding).
            assert!(
                rel(got.mean_nm, want) < 1e-9,
                "double {double} slip {s}: phasor {} vs circuit {want}",
                got.mean_nm
            );
            assert!(
                got.pulsating_nm < 1e-9 * want.abs(),
                "symmetric rotor: no 2sf torque"
            );
            // Time stepping from rest. The transients' slowest mode is the magnetising
            // flux's, nearly `L_s/R_s + L_r/R_r` (1.2 s) at standstill, faster where the
            // rotor moves: the run goes on in chunks of 0.1 s until a chunk's mean torque
            // differs from the previous one's by less than 1e-6 (the remaining transient
            // then below about 2e-5 of the torque). Trapezoidal frequency warping at
            // dt = 40 us is (w dt)^2 / 12 < 1.3e-5.
            let dt = 4e-5;
            let chunk = (0.1 / dt) as usize;
            let mut run = LockedRun::supplied(&c, s, 1.0, dt).unwrap();
            let (mut mean, mut prev) = (0.0, f64::INFINITY);
            while run.t < 30.0 {
                mean = 0.0;
                for _ in 0..chunk {
                    run.step();
                    mean += run.torque() / chunk as f64;
                }
                if (mean - prev).abs() < 1e-6 * mean.abs() {
                    break;
                }
                prev = mean;
            }
            assert!(
                rel(mean, want) < 1e-4,
                "double {double} slip {s}: stepped {mean} vs circuit {want}"
            );
        }
    }
}

/// x_d 1.8, x_q 1.2, x_l 0.15, x_d' 0.3, x_d'' 0.2, x_q'' 0.25, T_d0' 0.5 s (short, so
/// that a test run is short), T_d0'' 0.03 s, T_q0'' 0.05 s, r_s 0.005, on 5 MVA 6.6 kV 50 Hz
/// 4 poles.
fn standard() -> StandardParams {
    StandardParams {
        x_d: 1.8,
        x_q: 1.2,
        x_l: 0.15,
        x_d_t: 0.3,
        x_d_st: 0.2,
        x_q_st: 0.25,
        t_d0_t_s: 0.5,
        t_d0_st_s: 0.03,
        t_q0_st_s: 0.05,
        r_s: 0.005,
    }
}

fn sync_bases() -> Bases {
    Bases {
        apparent_power_va: 5e6,
        voltage_v: 6600.0,
        frequency_hz: 50.0,
        pole_pairs: 2,
    }
}

#[test]
fn synchronous_locked_slip_mean_and_pulsating_torque_match_time_stepping() {
    let c = standard().to_circuit(sync_bases(), true).unwrap();
    let tb = sync_bases().torque();
    for (s, factor) in [(0.5, 6.0), (0.2, 6.0), (0.1, 1.0), (0.05, 6.0)] {
        let ph = c.locked_slip(s, factor).unwrap();
        // Salient rotor with a field winding: a pulsating torque of the order of the mean.
        assert!(
            ph.pulsating_nm > 0.05 * tb,
            "slip {s}: pulsating {}",
            ph.pulsating_nm
        );
        let dt = 2e-5;
        let mut run = LockedRun::supplied(&c, s, factor, dt).unwrap();
        // Transients: the slowest, the field's in short circuit, T_d0' x_d'/x_d / factor
        // at most 0.083 s; 2 s is 24 of them.
        let settle = (2.0 / dt) as usize;
        for _ in 0..settle {
            run.step();
        }
        // Fourier analysis over 4 periods of the twice-slip component, by the trapezoidal
        // sum (exact for a trigonometric polynomial of the period's harmonics, to the step's
        // own resolution).
        let period = 1.0 / (2.0 * s * 50.0);
        let n = (4.0 * period / dt).round() as usize;
        let w2 = 2.0 * s * 2.0 * PI * 50.0;
        let (mut m, mut a, mut b) = (0.0, 0.0, 0.0);
        let t0 = run.t;
        for _ in 0..n {
            let te = run.torque();
            let x = w2 * (run.t - t0);
            m += te;
            a += te * x.cos();
            b += te * x.sin();
            run.step();
        }
        let (m, amp) = (m / n as f64, 2.0 * (a * a + b * b).sqrt() / n as f64);
        assert!(
            (m - ph.mean_nm).abs() < 1e-4 * tb,
            "slip {s}: mean stepped {m} vs phasor {} (T_b {tb})",
            ph.mean_nm
        );
        assert!(
            (amp - ph.pulsating_nm).abs() < 1e-4 * tb,
            "slip {s}: 2sf stepped {amp} vs phasor {}",
            ph.pulsating_nm
        );
    }
}

#[test]
fn open_circuit_voltage_at_synchronous_speed_is_field_current_times_rated() {
    let c = standard().to_circuit(sync_bases(), true).unwrap();
    for fc in [0.5, 1.0, 1.3] {
        // The short-circuit run starts from the open-circuit state: its flux at t = 0.
        let run = LockedRun::short_circuit(&c, fc, 1e-4).unwrap();
        let (pd, pq) = run.stator_flux();
        let e = c.bases.omega() * (pd * pd + pq * pq).sqrt();
        assert!(rel(e, fc * c.bases.voltage()) < 1e-12, "field {fc}: {e}");
        let (id, iq) = run.stator_current();
        assert!(
            id.abs() + iq.abs() < 1e-9 * c.bases.current(),
            "no stator current"
        );
    }
}

/// The d-axis operational inductance `L_d(j w)` seen from the stator (rotor windings closed
/// on their resistances), from the circuit's own matrices.
fn operational_d(c: &Circuit, w: f64) -> Complex<f64> {
    let l = c.d.inductance(c.stator_leakage_h);
    let n = l.nrows();
    let r: Vec<f64> = c.d.rotor().map(|k| k.resistance_ohm).collect();
    // Rotor rows: 0 = R_k i_k + j w (L_k0 i_s + sum L_kj i_j); solve for i_rotor per unit i_s.
    let m = n - 1;
    let mut a = DMatrix::<Complex<f64>>::zeros(m, m);
    let mut b = nalgebra::DVector::<Complex<f64>>::zeros(m);
    for k in 0..m {
        a[(k, k)] += Complex::new(r[k], 0.0);
        for j in 0..m {
            a[(k, j)] += Complex::new(0.0, w * l[(k + 1, j + 1)]);
        }
        b[k] = -Complex::new(0.0, w * l[(k + 1, 0)]);
    }
    let ir = a.lu().solve(&b).unwrap();
    let mut psi = Complex::new(l[(0, 0)], 0.0);
    for k in 0..m {
        psi += l[(0, k + 1)] * ir[k];
    }
    psi
}

#[test]
fn classical_conversion_gives_the_standard_reactances() {
    let sp = standard();
    let b = sync_bases();
    let c = sp.to_circuit(b, true).unwrap();
    let lb = b.inductance();
    // Synchronous (w -> 0) and subtransient (w -> inf) reactances are exact in the classical
    // conversion; the q axis likewise.
    let x_d = operational_d(&c, 1e-9).re / lb;
    let x_d_st = operational_d(&c, 1e9).re / lb;
    assert!(rel(x_d, sp.x_d) < 1e-9, "x_d {x_d}");
    assert!(rel(x_d_st, sp.x_d_st) < 1e-6, "x_d'' {x_d_st}");
    // Open-circuit time constant of the field alone (damper open): T_d0' exactly.
    let f = c.d.field.unwrap();
    let t_f = (f.leakage_h + c.d.magnetising_h) / f.resistance_ohm;
    assert!(rel(t_f, sp.t_d0_t_s) < 1e-12);
    let pu = c.per_unit();
    assert!(rel(pu.x_md + pu.x_ls, sp.x_d) < 1e-12 && rel(pu.x_mq + pu.x_ls, sp.x_q) < 1e-12);
}

#[test]
fn standard_parameters_out_of_order_are_refused_with_the_key() {
    let b = sync_bases();
    type Edit = fn(&mut StandardParams);
    let cases: [(&str, Edit); 6] = [
        ("motor.x_d_t", |p| p.x_d_t = p.x_d_st),
        ("motor.x_d", |p| p.x_d = 0.25),
        ("motor.x_d_st", |p| p.x_d_st = 0.1),
        ("motor.T_d0_t_s", |p| p.t_d0_t_s = 0.01),
        ("motor.r_s", |p| p.r_s = 0.0),
        ("motor.x_q_st", |p| p.x_q_st = -1.0),
    ];
    for (key, f) in cases {
        let mut p = standard();
        f(&mut p);
        let e = p.to_circuit(b, true).unwrap_err().to_string();
        assert!(e.contains(&format!("`{key}`")), "{key}: {e}");
        assert!(e.contains("allowed"), "{key}: {e}");
    }
    let bad = InductionParams {
        stator_resistance_ohm: 0.05,
        stator_leakage_h: -1e-3,
        magnetising_h: 0.03,
        cages: vec![],
    };
    let e = bad.to_circuit(b).unwrap_err().to_string();
    assert!(
        e.contains("`motor.stator_leakage_h`") && e.contains("> 0"),
        "{e}"
    );
}

/// Nelder-Mead minimisation of `f` from `x0` with initial steps `step` (for the fit below).
fn nelder_mead(f: &dyn Fn(&[f64]) -> f64, x0: &[f64], step: &[f64], iters: usize) -> Vec<f64> {
    let n = x0.len();
    let mut pts: Vec<(Vec<f64>, f64)> = (0..=n)
        .map(|k| {
            let mut x = x0.to_vec();
            if k > 0 {
                x[k - 1] += step[k - 1];
            }
            let v = f(&x);
            (x, v)
        })
        .collect();
    for _ in 0..iters {
        pts.sort_by(|a, b| a.1.total_cmp(&b.1));
        let centroid: Vec<f64> = (0..n)
            .map(|i| pts[..n].iter().map(|p| p.0[i]).sum::<f64>() / n as f64)
            .collect();
        let along = |t: f64| -> Vec<f64> {
            (0..n)
                .map(|i| centroid[i] + t * (pts[n].0[i] - centroid[i]))
                .collect()
        };
        let xr = along(-1.0);
        let fr = f(&xr);
        if fr < pts[0].1 {
            let xe = along(-2.0);
            let fe = f(&xe);
            pts[n] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < pts[n - 1].1 {
            pts[n] = (xr, fr);
        } else {
            let xc = along(0.5);
            let fc = f(&xc);
            if fc < pts[n].1 {
                pts[n] = (xc, fc);
            } else {
                let best = pts[0].0.clone();
                for p in pts.iter_mut().skip(1) {
                    for (x, b) in p.0.iter_mut().zip(&best) {
                        *x = b + 0.5 * (*x - b);
                    }
                    p.1 = f(&p.0);
                }
            }
        }
    }
    pts.sort_by(|a, b| a.1.total_cmp(&b.1));
    pts.swap_remove(0).0
}

#[test]
fn three_phase_short_circuit_current_follows_the_standard_parameters() {
    // SPEC.md 9.6's machine: x_d 1.8, x_d' 0.3, x_d'' 0.2, T_d0' 5 s, T_d0'' 0.03 s.
    let sp = StandardParams {
        t_d0_t_s: 5.0,
        ..standard()
    };
    let b = sync_bases();
    let c = sp.to_circuit(b, true).unwrap();
    let dt = 5e-5;
    let mut run = LockedRun::short_circuit(&c, 1.0, dt).unwrap();
    // The stator current in the rotor frame, per unit: its slowly varying part is the AC
    // component of the phase currents (`sqrt(2) E [...]` in rms terms, `E [...]` in peak
    // per unit), its line-frequency part the decaying DC offset.
    let (mut ts, mut ys) = (vec![], vec![]);
    for k in 0..(4.0 / dt) as usize {
        run.step();
        if k % 8 == 0 {
            ts.push(run.t);
            ys.push(run.stator_current().0 / b.current());
        }
    }
    let w = b.omega();
    // Variable projection: for given time constants and DC-offset frequency, the amplitudes
    // by linear least squares; Nelder-Mead on the logarithms of the time constants.
    let basis = |x: &[f64]| {
        let (t1, t2, ta, wf) = (x[0].exp(), x[1].exp(), x[2].exp(), w * x[3]);
        DMatrix::from_fn(ts.len(), 5, |i, j| {
            let t = ts[i];
            match j {
                0 => 1.0,
                1 => (-t / t1).exp(),
                2 => (-t / t2).exp(),
                3 => (-t / ta).exp() * (wf * t).cos(),
                _ => (-t / ta).exp() * (wf * t).sin(),
            }
        })
    };
    let y = nalgebra::DVector::from_vec(ys.clone());
    let fit = |x: &[f64]| {
        let a = basis(x);
        let coef = a.clone().svd(true, true).solve(&y, 1e-14).unwrap();
        ((&a * &coef) - &y).norm_squared()
    };
    let sc = sp.short_circuit_constants(50.0);
    // Started 30 % off the expected constants.
    let x0 = [
        (1.3 * sc.t_d_t_s).ln(),
        (1.3 * sc.t_d_st_s).ln(),
        (1.3 * sc.t_a_s).ln(),
        1.0,
    ];
    let x = nelder_mead(&fit, &x0, &[0.2, 0.2, 0.2, 0.01], 600);
    let a = basis(&x);
    let coef = a.svd(true, true).solve(&y, 1e-14).unwrap();
    let x_d = 1.0 / coef[0].abs();
    let x_d_t = 1.0 / (coef[1].abs() + 1.0 / x_d);
    let x_d_st = 1.0 / (coef[2].abs() + 1.0 / x_d_t);
    let (t_d_t, t_d_st) = (x[0].exp(), x[1].exp());
    eprintln!(
        "fitted x_d {x_d:.4} x_d' {x_d_t:.4} x_d'' {x_d_st:.4} T_d' {t_d_t:.4} T_d'' {t_d_st:.5} T_a {:.4} (classical T_d' {:.4} T_d'' {:.5} T_a {:.4})",
        x[2].exp(),
        sc.t_d_t_s,
        sc.t_d_st_s,
        sc.t_a_s
    );
    // SPEC.md 9.6: within 3 % of the parameters with the classical conversion (measured
    // 2026-12-23: x_d' 0.2940 (2.0 %), x_d'' 0.2003 (0.2 %), T_d' 0.842 s (1.0 %), T_d''
    // 19.6 ms (1.8 %): the classical conversion's own error, of the order of T_d0''/T_d0'
    // and x_d''/x_d', as SPEC.md records for the same machine).
    assert!(rel(x_d, sp.x_d) < 1e-3, "x_d {x_d}");
    assert!(rel(x_d_t, sp.x_d_t) < 0.03, "x_d' {x_d_t}");
    assert!(rel(x_d_st, sp.x_d_st) < 0.03, "x_d'' {x_d_st}");
    assert!(rel(t_d_t, sc.t_d_t_s) < 0.03, "T_d' {t_d_t}");
    assert!(rel(t_d_st, sc.t_d_st_s) < 0.03, "T_d'' {t_d_st}");
}

#[test]
fn windings_energy_balance_holds_per_step() {
    // Per step of the trapezoidal rule, with every quantity at the step's midpoint (the
    // average of its ends): electrical input 3/2 dt v.i = losses 3/2 dt i.R.i + the change of
    // magnetic energy 3/4 psi.L^-1.psi + the mechanical work dt (w_r/p) T_e (SPEC.md 9.6,
    // 1e-6 of the input; the identity is exact for this rule, so rounding is what is left).
    let sync = standard().to_circuit(sync_bases(), true).unwrap();
    for (c, slip, factor) in [(induction(true), 0.3, 1.0), (sync, 0.2, 6.0)] {
        let dt = 1e-4;
        let mut run = LockedRun::supplied(&c, slip, factor, dt).unwrap();
        let r = c.resistances(factor);
        let l = c.inductance();
        let l_inv = l.clone().try_inverse().unwrap();
        let energy = |psi: &nalgebra::DVector<f64>| 0.75 * psi.dot(&(&l_inv * psi));
        let p = f64::from(c.bases.pole_pairs);
        let nd = c.d.size();
        let mut worst = 0.0f64;
        let mut scale = 0.0f64;
        for _ in 0..3000 {
            let (t0, psi0, i0) = (run.t, run.psi.clone(), run.currents());
            run.step();
            let (psi1, i1) = (run.psi.clone(), run.currents());
            let v = (run.voltage(t0) + run.voltage(t0 + dt)) * 0.5;
            let i = (&i0 + &i1) * 0.5;
            let psi = (&psi0 + &psi1) * 0.5;
            let e_in = 1.5 * dt * v.dot(&i);
            let e_loss = 1.5 * dt * i.component_mul(&r).dot(&i);
            let t_e = 1.5 * p * (psi[0] * i[nd] - psi[nd] * i[0]);
            let e_mech = dt * run.rotor_speed() / p * t_e;
            let residual = e_in - e_loss - (energy(&psi1) - energy(&psi0)) - e_mech;
            worst = worst.max(residual.abs());
            scale = scale.max(e_in.abs());
        }
        assert!(
            worst <= 1e-6 * scale,
            "{:?} slip {slip}: residual {worst:.3e} of input {scale:.3e}",
            c.kind
        );
    }
}

#[test]
fn line_to_line_short_circuit_settles_at_the_symmetrical_components_current() {
    // SPEC.md 9.6: a machine with x_q = x_d and x_q'' = x_d'' (r_s 0.005, classical
    // conversion): after the DC part and the transients, the fault current's amplitude is
    // sqrt(3) E / (x_d + x_2) with x_2 ~ x_d'' (symmetrical components: the positive and
    // negative sequence networks in series), within 2 % (SPEC.md measured 1.6 %).
    let sp = StandardParams {
        x_q: 1.8,
        x_q_st: 0.2,
        t_q0_st_s: 0.03,
        t_d0_t_s: 5.0,
        ..standard()
    };
    let b = sync_bases();
    let c = sp.to_circuit(b, true).unwrap();
    let ib = b.current();
    let want = 3f64.sqrt() / (sp.x_d + sp.x_d_st);
    let period = 1.0 / 50.0;
    for theta0 in [0.0, 1.0] {
        let dt = 1e-4;
        let mut run = LockedRun::line_to_line_short_circuit(&c, 1.0, theta0, dt).unwrap();
        // The fundamental of i_b over the last 10 cycles, by Fourier analysis (the current
        // also carries odd harmonics: the d and q axes' operational impedances differ at
        // twice line frequency, the q damper's loss there).
        let (mut fc, mut fs, mut nf) = (0.0, 0.0, 0usize);
        let w = b.omega();
        // The transient's time constant is T_d0' (x_d' + x_2)/(x_d + x_2) = 1.25 s: 12 s
        // leave e^-9.6 of it.
        let steps = (12.0 / dt) as usize;
        for k in 0..steps {
            run.step();
            let [ia, ibc, ic] = run.phase_currents();
            assert!(ia.abs() < 1e-9 * ib, "i_a = {ia} under the fault");
            assert!((ibc + ic).abs() < 1e-9 * ib, "i_b = -i_c");
            if k >= steps - (10.0 * period / dt).round() as usize {
                fc += ibc / ib * (w * run.t).cos();
                fs += ibc / ib * (w * run.t).sin();
                nf += 1;
            }
        }
        // Measured 2026-12-23: 0.8633 p.u. against 0.8660 (0.3 %) at theta0 = 0.
        let fundamental = 2.0 * (fc * fc + fs * fs).sqrt() / nf as f64;
        assert!(
            rel(fundamental, want) < 0.02,
            "theta0 {theta0}: steady amplitude {fundamental:.4} p.u. vs {want:.4}"
        );
    }
}

/// The line-to-line fault b-c from no load in phase coordinates, written here independently
/// of the dq model: the stator's self and mutual inductances as functions of the rotor angle
/// (`L_aa = L_ls + L_0 + L_2 cos 2theta`, `L_ab = -L_0/2 + L_2 cos(2theta - 2pi/3)`, ... with
/// `L_0 = (L_md + L_mq)/3`, `L_2 = (L_md - L_mq)/3`), the stator-rotor mutuals
/// `L_md cos theta_ph` (d windings) and `-L_mq sin theta_ph` (q windings), the rotor's fluxes
/// from the stator currents through `i_d = 2/3 sum i_ph cos theta_ph`,
/// `i_q = -2/3 sum i_ph sin theta_ph`; the fault as the constraint `i_a = 0`, `i_b = -i_c = j`
/// with the loop equation `0 = 2 R_s j + d(psi_b - psi_c)/dt`. The state is the loop flux and
/// the rotor fluxes, integrated by classical RK4. Returns `(t, i_b, T_e)` samples.
fn phase_domain_line_to_line(
    c: &Circuit,
    i_f0: f64,
    theta0: f64,
    dt: f64,
    t_end: f64,
) -> Vec<(f64, f64, f64)> {
    let w = c.bases.omega();
    let p = f64::from(c.bases.pole_pairs);
    let (lmd, lmq, lls) = (c.d.magnetising_h, c.q.magnetising_h, c.stator_leakage_h);
    let (l0, l2) = ((lmd + lmq) / 3.0, (lmd - lmq) / 3.0);
    let third = 2.0 * PI / 3.0;
    // Rotor windings: (axis d?, resistance, leakage, field voltage).
    let mut rotor: Vec<(bool, f64, f64, f64)> = vec![];
    for (k, wd) in c.d.rotor().enumerate() {
        let vf = if k == 0 && c.d.field.is_some() {
            wd.resistance_ohm * i_f0
        } else {
            0.0
        };
        rotor.push((true, wd.resistance_ohm, wd.leakage_h, vf));
    }
    for wq in c.q.rotor() {
        rotor.push((false, wq.resistance_ohm, wq.leakage_h, 0.0));
    }
    let nr = rotor.len();
    let n = 1 + nr;
    // Phase fluxes (a, b, c) and rotor fluxes for phase currents `i` and rotor currents `ir`.
    let fluxes = |th: f64, i: [f64; 3], ir: &[f64]| -> ([f64; 3], Vec<f64>) {
        let ang = [th, th - third, th + third];
        let mut psi = [0.0; 3];
        for a in 0..3 {
            for b in 0..3 {
                let l = if a == b {
                    lls + l0 + l2 * (2.0 * ang[a]).cos()
                } else {
                    -0.5 * l0 + l2 * (ang[a] + ang[b]).cos()
                };
                psi[a] += l * i[b];
            }
            for (k, r) in rotor.iter().enumerate() {
                psi[a] += if r.0 {
                    lmd * ang[a].cos()
                } else {
                    -lmq * ang[a].sin()
                } * ir[k];
            }
        }
        let id = 2.0 / 3.0 * (0..3).map(|a| i[a] * ang[a].cos()).sum::<f64>();
        let iq = -2.0 / 3.0 * (0..3).map(|a| i[a] * ang[a].sin()).sum::<f64>();
        let (sd, sq): (f64, f64) =
            rotor.iter().zip(ir).fold(
                (0.0, 0.0),
                |(d, q), (r, &x)| if r.0 { (d + x, q) } else { (d, q + x) },
            );
        let pr = rotor
            .iter()
            .zip(ir)
            .map(|(r, &x)| {
                if r.0 {
                    lmd * (id + sd) + r.2 * x
                } else {
                    lmq * (iq + sq) + r.2 * x
                }
            })
            .collect();
        (psi, pr)
    };
    // lambda = G(theta) y with y = (j, rotor currents), lambda = (psi_b - psi_c, rotor fluxes).
    let g_matrix = |th: f64| {
        DMatrix::from_fn(n, n, |row, col| {
            let mut y = vec![0.0; n];
            y[col] = 1.0;
            let (ps, pr) = fluxes(th, [0.0, y[0], -y[0]], &y[1..]);
            if row == 0 {
                ps[1] - ps[2]
            } else {
                pr[row - 1]
            }
        })
    };
    let rhs = |t: f64, lam: &nalgebra::DVector<f64>| {
        let y = g_matrix(theta0 + w * t).lu().solve(lam).unwrap();
        nalgebra::DVector::from_fn(n, |row, _| {
            if row == 0 {
                -2.0 * c.stator_resistance_ohm * y[0]
            } else {
                let r = rotor[row - 1];
                r.3 - r.1 * y[row]
            }
        })
    };
    let mut y0 = nalgebra::DVector::zeros(n);
    y0[1] = i_f0;
    let mut lam = g_matrix(theta0) * y0;
    let mut t = 0.0;
    let mut out = vec![];
    while t < t_end - 0.5 * dt {
        let k1 = rhs(t, &lam);
        let k2 = rhs(t + 0.5 * dt, &(&lam + &k1 * (0.5 * dt)));
        let k3 = rhs(t + 0.5 * dt, &(&lam + &k2 * (0.5 * dt)));
        let k4 = rhs(t + dt, &(&lam + &k3 * dt));
        lam += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
        t += dt;
        let th = theta0 + w * t;
        let y = g_matrix(th).lu().solve(&lam).unwrap();
        let i = [0.0, y[0], -y[0]];
        let (ps, _) = fluxes(th, i, &y.as_slice()[1..]);
        // The torque from the phase quantities by Park: 3/2 p (psi_d i_q - psi_q i_d).
        let ang = [th, th - third, th + third];
        let park = |x: [f64; 3]| {
            (
                2.0 / 3.0 * (0..3).map(|a| x[a] * ang[a].cos()).sum::<f64>(),
                -2.0 / 3.0 * (0..3).map(|a| x[a] * ang[a].sin()).sum::<f64>(),
            )
        };
        let ((pd, pq), (id, iq)) = (park(ps), park(i));
        out.push((t, y[0], 1.5 * p * (pd * iq - pq * id)));
    }
    out
}

#[test]
fn line_to_line_short_circuit_agrees_with_a_phase_domain_model() {
    // SPEC.md 9.6 (a): current and torque to 1e-6 of their peaks, over the first 5 cycles
    // (the subtransient and DC parts, where the two models differ most if they differ).
    // Measured 2026-12-23: 3.9e-8 and 4.7e-8; a fault instant 1 mrad off gives 9e-4.
    let c = standard().to_circuit(sync_bases(), true).unwrap();
    let theta0 = 0.7;
    let i_f0 = c.bases.voltage() / (c.bases.omega() * c.d.magnetising_h);
    let reference = phase_domain_line_to_line(&c, i_f0, theta0, 1e-5, 0.1);
    // The trapezoidal rule at 1 us: phase error (w dt)^2 / 12 per radian, 3e-7 over 5 cycles.
    let mut run = LockedRun::line_to_line_short_circuit(&c, 1.0, theta0, 1e-6).unwrap();
    let (mut di, mut dt_e, mut pi, mut pt) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for &(t, ib, te) in &reference {
        while run.t < t - 0.5e-6 {
            run.step();
        }
        let got = run.phase_currents()[1];
        di = di.max((got - ib).abs());
        dt_e = dt_e.max((run.torque() - te).abs());
        pi = pi.max(ib.abs());
        pt = pt.max(te.abs());
    }
    eprintln!(
        "line-to-line: current {:.2e}, torque {:.2e} of their peaks",
        di / pi,
        dt_e / pt
    );
    assert!(di <= 1e-6 * pi, "current: {di:.3e} of peak {pi:.3e}");
    assert!(dt_e <= 1e-6 * pt, "torque: {dt_e:.3e} of peak {pt:.3e}");
}

#[test]
fn direct_on_line_start_of_a_rigid_rotor_matches_rk4_and_settles_at_the_circuit_slip() {
    use torsim_engine::model::machine::RigidStart;
    let c = induction(false);
    let j = 1.0;
    let w_s = c.bases.synchronous_speed();
    let t0 = 200.0;
    let load = |w: f64| (t0 * (w / w_s).powi(2), 2.0 * t0 * w / (w_s * w_s));
    // The same equations integrated by classical RK4 at 5 us, written here: fluxes, speed,
    // the supply's angle from the rotor's d axis.
    let l_inv = c.inductance().try_inverse().unwrap();
    let r = c.resistances(1.0);
    let (nd, p, we, vb) = (c.d.size(), 2.0, c.bases.omega(), c.bases.voltage());
    let n = c.states();
    let deriv = |y: &nalgebra::DVector<f64>| {
        let psi = y.rows(0, n).into_owned();
        let (w, delta) = (y[n], y[n + 1]);
        let i = &l_inv * &psi;
        let mut d = nalgebra::DVector::zeros(n + 2);
        for k in 0..n {
            d[k] = -r[k] * i[k];
        }
        d[0] += vb * delta.cos() + p * w * psi[nd];
        d[nd] += vb * delta.sin() - p * w * psi[0];
        let te = 1.5 * p * (psi[0] * i[nd] - psi[nd] * i[0]);
        d[n] = (te - load(w).0) / j;
        d[n + 1] = we - p * w;
        d
    };
    let mut y = nalgebra::DVector::zeros(n + 2);
    y[n + 1] = 0.3;
    let h = 5e-6;
    let mut run = RigidStart::new(&c, j, &load, 0.3, 1.0).unwrap();
    let dt = 5e-5;
    let mut worst = 0.0f64;
    let mut t = 0.0;
    for k in 1..=(3.0 / dt) as usize {
        run.step(dt).unwrap();
        while t < k as f64 * dt - 0.5 * h {
            let k1 = deriv(&y);
            let k2 = deriv(&(&y + &k1 * (0.5 * h)));
            let k3 = deriv(&(&y + &k2 * (0.5 * h)));
            let k4 = deriv(&(&y + &k3 * h));
            y += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
            t += h;
        }
        worst = worst.max((run.w - y[n]).abs() / w_s);
    }
    // The trapezoidal rule at 50 us against RK4: second order, (w dt)^2 / 12 = 2e-5 of a
    // line-frequency phase; the speed integrates it.
    eprintln!(
        "rigid DOL start: speed against RK4 within {worst:.2e} of w_syn, final {}",
        run.w / w_s
    );
    assert!(
        worst < 1e-4,
        "speed differs from RK4 by {worst:.3e} of w_syn"
    );
    // Steady state: T_e(s) = T_L at the slip the equivalent circuit gives, found here by
    // bisection on the Thevenin torque.
    let (mut lo, mut hi) = (1e-6, 0.2);
    for _ in 0..200 {
        let s = 0.5 * (lo + hi);
        let f = equivalent_circuit_torque(&c, s) - load((1.0 - s) * w_s).0;
        if f > 0.0 {
            hi = s;
        } else {
            lo = s;
        }
    }
    let s_eq = 0.5 * (lo + hi);
    let s_run = 1.0 - run.w / w_s;
    assert!(
        rel(s_run, s_eq) < 1e-4,
        "slip {s_run:.6e} vs circuit {s_eq:.6e}"
    );
}

#[test]
fn synchronous_start_applies_the_field_pulls_in_and_settles_at_the_load_angle() {
    use torsim_engine::model::machine::{FieldExcitation, RigidStart, Supply, Windings};
    let c = standard().to_circuit(sync_bases(), true).unwrap();
    let w = Windings {
        circuit: c.clone(),
        standard: Some(standard()),
        field_discharge_ratio: 5.0,
        excitation: FieldExcitation::CurrentPu(1.2),
        field_apply_speed_pu: 0.95,
        supply: Supply::rated(&sync_bases()),
        events: vec![],
    };
    let b = sync_bases();
    let (w_s, t_b) = (b.synchronous_speed(), b.torque());
    let t_load = 0.3 * t_b;
    let load = |x: f64| (t_load * (x / w_s).powi(2), 2.0 * t_load * x / (w_s * w_s));
    let mut run = RigidStart::new(&c, 300.0, &load, 0.0, 1.0 + w.field_discharge_ratio)
        .unwrap()
        .with_field(&w)
        .unwrap();
    let dt = 1e-4;
    while run.t < 12.0 {
        run.step(dt).unwrap();
    }
    let t_field = run.t_field_s.expect("the field is applied at 0.95 p.u.");
    let t_pullin = run.t_pullin_s.expect("pull-in");
    assert!(
        t_pullin > t_field,
        "pull-in {t_pullin} after the field {t_field}"
    );
    assert!(
        (run.w / w_s - 1.0).abs() < 1e-6,
        "synchronous: {}",
        run.w / w_s
    );
    // The steady state from the dq equations written here (d/dt = 0, no damper current,
    // i_f = 1.2 i_f0): V cos d = R i_d - w L_q i_q, V sin d = R i_q + w (L_d i_d + L_md i_f),
    // T = 3/2 p (psi_d i_q - psi_q i_d); the load angle where T = T_L, by bisection near the
    // run's.
    let (we, vb, rs) = (b.omega(), b.voltage(), c.stator_resistance_ohm);
    let (ld, lq) = (
        c.stator_leakage_h + c.d.magnetising_h,
        c.stator_leakage_h + c.q.magnetising_h,
    );
    let i_f = 1.2 * vb / (we * c.d.magnetising_h);
    let torque = |d: f64| {
        let m = nalgebra::Matrix2::new(rs, -we * lq, we * ld, rs);
        let rhs = nalgebra::Vector2::new(vb * d.cos(), vb * d.sin() - we * c.d.magnetising_h * i_f);
        let i = m.lu().solve(&rhs).unwrap();
        let (pd, pq) = (ld * i[0] + c.d.magnetising_h * i_f, lq * i[1]);
        1.5 * 2.0 * (pd * i[1] - pq * i[0])
    };
    let f = |d: f64| torque(d) - t_load;
    let (mut lo, mut hi) = (run.delta - 0.4, run.delta + 0.4);
    assert!(
        f(lo) * f(hi) < 0.0,
        "a root near the run's angle {}",
        run.delta
    );
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if f(lo) * f(mid) <= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let d_eq = 0.5 * (lo + hi);
    eprintln!(
        "synchronous start: field at {t_field:.3} s, pull-in at {t_pullin:.3} s, load angle {:.6} vs {d_eq:.6} rad",
        run.delta
    );
    assert!(
        (run.delta - d_eq).abs() < 1e-4,
        "load angle {} vs {d_eq}",
        run.delta
    );
}

#[test]
fn direct_on_line_start_energy_balance_holds_per_step() {
    // SPEC.md 9.6, on the joint step (windings and rotor): per step, with every quantity at
    // the step's midpoint (the average of its ends), electrical input 3/2 dt v.i = winding
    // losses 3/2 dt i.R.i + the change of magnetic energy 3/4 psi.L^-1.psi + the work on
    // the rotor dt T_e w, to 1e-6 of the largest step input. The trapezoidal rule averages
    // the products `w J psi` (speed voltage) and `T_e(psi)` over the step's ends, not at its
    // midpoint, so the balance holds to their second-order term, `dt dw dpsi`: measured
    // 1.7e-6 at 50 us, 4.4e-7 at 25 us (the step here). Evaluating those two products at the
    // midpoint would make it exact; the train's step decides that with its Newmark residual.
    use torsim_engine::model::machine::RigidStart;
    let c = induction(false);
    let w_s = c.bases.synchronous_speed();
    let load = |w: f64| (200.0 * (w / w_s).powi(2), 400.0 * w / (w_s * w_s));
    let mut run = RigidStart::new(&c, 1.0, &load, 0.3, 1.0).unwrap();
    let l_inv = c.inductance().try_inverse().unwrap();
    let r = c.resistances(1.0);
    let (nd, p, vb) = (c.d.size(), 2.0, c.bases.voltage());
    let v_of = |delta: f64| {
        let mut v = nalgebra::DVector::zeros(c.states());
        v[0] = vb * delta.cos();
        v[nd] = vb * delta.sin();
        v
    };
    let energy = |psi: &nalgebra::DVector<f64>| 0.75 * psi.dot(&(&l_inv * psi));
    let dt = 2.5e-5;
    let (mut worst, mut scale) = (0.0f64, 0.0f64);
    for _ in 0..(1.5 / dt) as usize {
        let (psi0, w0, d0) = (run.psi.clone(), run.w, run.delta);
        run.step(dt).unwrap();
        let (psi1, w1, d1) = (run.psi.clone(), run.w, run.delta);
        let psi = (&psi0 + &psi1) * 0.5;
        let i = &l_inv * &psi;
        let v = (v_of(d0) + v_of(d1)) * 0.5;
        let e_in = 1.5 * dt * v.dot(&i);
        let e_loss = 1.5 * dt * i.component_mul(&r).dot(&i);
        let t_e = 1.5 * p * (psi[0] * i[nd] - psi[nd] * i[0]);
        let e_mech = dt * 0.5 * (w0 + w1) * t_e;
        let residual = e_in - e_loss - (energy(&psi1) - energy(&psi0)) - e_mech;
        worst = worst.max(residual.abs());
        scale = scale.max(e_in.abs());
    }
    eprintln!(
        "DOL energy: worst step residual {:.2e} of the largest input",
        worst / scale
    );
    assert!(worst <= 1e-6 * scale, "residual {worst:.3e} of {scale:.3e}");
}

/// SPEC.md 9.1's pull-in rule with the band located inside the step
/// (`model::machine::Synchronism`), against a speed whose passages through the `1e-3` band
/// are known in closed form: `w = w_syn (1 + 2e-3 cos(W t + p))` is inside while `|cos| <
/// 1/2`, for `pi/3 / W` from `W t + p = pi/3`. Passages lasting a quarter of a 0.4 ms step
/// more and less than 5 cycles (0.1 s at 50 Hz) are and are not pull-ins, with the pull-in
/// time the closed-form entry and the margins `+-1e-4` s, to 1e-9 s (the speed's Hermite
/// interpolant at 0.4 ms steps of a 10 rad/s cosine is exact to about 1e-13 s here), for
/// entries at several offsets from the step grid.
#[test]
fn synchronism_locates_the_band_inside_the_step() {
    let w_e = 2.0 * PI * 50.0;
    let w_syn = w_e / 2.0;
    let cycles = 5.0 * 2.0 * PI / w_e;
    let dt = 4e-4;
    for (len, pulls) in [(cycles + 1e-4, true), (cycles - 1e-4, false)] {
        let om = PI / 3.0 / len;
        for p in [-0.3, -0.3137, -0.33, -0.3512] {
            let w = |t: f64| w_syn * (1.0 + 2e-3 * (om * t + p).cos());
            let dw = |t: f64| -w_syn * 2e-3 * om * (om * t + p).sin();
            let t_in = (PI / 3.0 - p) / om;
            let mut sync = Synchronism::<f64>::default();
            let mut got = None;
            let mut k = 1u32;
            while f64::from(k) * dt < t_in + len + 0.05 {
                let t = f64::from(k) * dt;
                let step = StepSpeed {
                    w0: w(t - dt),
                    d0: dw(t - dt) * dt,
                    d1: dw(t) * dt,
                    dt,
                };
                let pulled = sync.update(t, w(t), Some(step), (w_syn, w_e), true);
                got = got.or(pulled);
                k += 1;
            }
            let margin = sync.margin(w_e);
            if pulls {
                let t = got.expect("a hold of 5 cycles and a quarter step pulls in");
                assert!((t - t_in).abs() < 1e-9, "entry {t} s, closed form {t_in} s");
                assert!((margin - 1e-4).abs() < 1e-9, "margin {margin} s");
            } else {
                assert_eq!(got, None, "a hold a quarter step short of 5 cycles");
                assert!((margin - 1e-4).abs() < 1e-9, "margin {margin} s");
            }
        }
    }
}
