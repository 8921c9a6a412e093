//! The Newmark average-acceleration integrator (`torsim_engine::solver`), against references that do
//! not come from it:
//!
//! - the exact solution of the undamped linear two-inertia train under a constant motor torque
//!   (twist `Delta(t) = T J2/(J_tot K_eq) (1 - cos w t)`), with an error bound from Newmark's
//!   period error, and convergence order 2 as `dt` halves;
//! - the energy balance work in = kinetic + strain + dissipated, accumulated here by an
//!   observer from the forces and angle increments of every step (paper-fig15, paper-fig17);
//! - determinism of `run_batch`: bit-identical, in input order, on 1 and 2 threads.

use crate::energy::{assert_balance, energy_run, series, table2_by_hand};
use std::f64::consts::PI;
use torsim_engine::engine::{run_batch, simulate};
use torsim_engine::metrics::Metrics;
use torsim_engine::model::curves::TABLE2_TORQUE_KNM;
use torsim_engine::model::{SolverParams, Train, DEG_PER_RAD};
use torsim_engine::scenario::Scenario;
use torsim_engine::solver::{integrate, Observer, Status, StepState};

// ---------------------------------------------------------------------------------------------
// Exact solution and order.

/// Records `(t, Delta)` of every step.
struct Twist(Vec<(f64, f64)>);

impl Observer<f64> for Twist {
    fn observe(&mut self, s: &StepState<f64>) {
        self.0.push((s.t, s.twist[1]));
    }
}

/// Constant motor torque 0.5 T_r (inline curves), no load, no oscillating torque, linear
/// rubber 0.47e6, the paper's inertias; undamped by `inv_magnifier = 0`.
fn constant_torque_params(dt: f64) -> (Train, SolverParams<f64>) {
    let toml = "name = \"constant-torque\"\n\
        [motor]\ntorque_curves = \"inline\"\n[motor.curves]\navg = [0.5]\nosc = [0.0]\nload = [0.0]\n\
        [coupling]\nrubber = \"linear\"\nrubber_stiffness_nm_per_rad = 0.47e6\n\
        [simulation]\nt_end_s = 1.0\n";
    let train = Scenario::from_toml_str(toml, "constant-torque")
        .unwrap()
        .resolve()
        .unwrap();
    let mut p = SolverParams::<f64>::from_train(&train);
    p.couplings[0].inv_magnifier = 0.0;
    p.dt = dt;
    p.t_end = 1.0;
    (train, p)
}

struct ExactRun {
    /// max |Delta_n - Delta(t_n)| [rad]
    err: f64,
    /// max |Delta_n - Delta_s (1 - cos(n theta))| [rad], theta = 2 atan(w dt / 2)
    err_discrete: f64,
    delta_s: f64,
    w: f64,
}

fn exact_run(dt: f64) -> ExactRun {
    exact_run_with(dt, 1)
}

/// The composition's substep factors (`integrator = "newmark4"`, Suzuki's fractal), derived
/// here from their definition: `g1 = 1/(4 - 4^(1/3))`, the middle substep `1 - 4 g1`.
fn suzuki_factors() -> [f64; 5] {
    let g1 = 1.0 / (4.0 - 4f64.powf(1.0 / 3.0));
    [g1, g1, 1.0 - 4.0 * g1, g1, g1]
}

/// [`exact_run`] with `stages` average-acceleration solves a step (1: Newmark, 5: the
/// composition). Each substep of length `g h` turns the undamped mode by `2 atan(w g h/2)`
/// (the average-acceleration map is a rotation of `(Delta, Delta'/w)` about the static
/// twist), so the composed step turns it by the sum of its substeps' angles.
fn exact_run_with(dt: f64, stages: u32) -> ExactRun {
    let (train, mut p) = constant_torque_params(dt);
    p.stages = stages;
    exact_against(&train, &p, |w| {
        if stages == 1 {
            (2.0 * (w * dt / 2.0).atan(), 1.0)
        } else {
            let turn = suzuki_factors()
                .iter()
                .map(|g| 2.0 * (w * g * dt / 2.0).atan())
                .sum();
            (turn, 1.0)
        }
    })
}

/// The run of `p` on the constant-torque oscillator against its exact solution and against
/// the closed-form discrete one: `map(w)` gives the angle the step turns the undamped mode's
/// deviation from the static twist by, and the factor it scales it by.
fn exact_against(
    train: &Train,
    p: &SolverParams<f64>,
    map: impl Fn(f64) -> (f64, f64),
) -> ExactRun {
    let (j1, j2) = (train.nodes[0].inertia_kgm2, train.nodes[1].inertia_kgm2);
    let j_tot = j1 + j2;
    let k_eq = series(9.77e7, 0.47e6);
    let torque = 0.5 * 2.237e6 / (50.0 * PI); // 0.5 T_r, T_r = P / w_syn, w_syn = 2 w_l / p
    let w = (k_eq * j_tot / (j1 * j2)).sqrt();
    let delta_s = torque * j2 / (j_tot * k_eq);
    let (theta, scale) = map(w);
    let mut rec = Twist(vec![]);
    let info = integrate(p, &mut rec);
    assert_eq!(info.status, Status::Ok);
    assert!(
        info.t_pullin.is_none(),
        "0.5 T_r on 363 kg m^2 needs ~8 s to pull in"
    );
    assert_eq!(rec.0.len() as u64, info.steps + 1);
    assert!((info.t_last - 1.0).abs() < 1e-9);
    let (mut err, mut err_discrete) = (0.0f64, 0.0f64);
    for (n, &(t, d)) in rec.0.iter().enumerate() {
        let exact = delta_s * (1.0 - (w * t).cos());
        let discrete = delta_s * (1.0 - scale.powi(n as i32) * (n as f64 * theta).cos());
        err = err.max((d - exact).abs());
        err_discrete = err_discrete.max((d - discrete).abs());
    }
    ExactRun {
        err,
        err_discrete,
        delta_s,
        w,
    }
}

#[test]
fn newmark_exact_solution_constant_torque() {
    // Newmark average acceleration on an undamped oscillator conserves the amplitude exactly
    // and lengthens the period: the discrete phase per step is theta = 2 atan(w dt/2)
    // = w dt (1 - (w dt)^2/12 + ...). The constant torque's static part is reproduced exactly,
    // so the twist is Delta_n = Delta_s (1 - cos(n theta)) and its error against the exact
    // solution is |cos(n theta) - cos(w t_n)| Delta_s <= Delta_s w t (w dt)^2/12, the bound
    // asserted (t = t_end = 1 s). It must also be reached to within a factor 2 (the error is a
    // phase drift that peaks once a half period), so the test sees the integrator's error.
    let dt = 5e-4;
    let r = exact_run(dt);
    let bound = r.delta_s * r.w * 1.0 * (r.w * dt).powi(2) / 12.0;
    eprintln!(
        "exact: Delta_s {:e} rad, w {} rad/s, max err {:e} rad, bound {:e}, vs discrete {:e}",
        r.delta_s, r.w, r.err, bound, r.err_discrete
    );
    assert!(r.err <= bound, "max err {} > bound {bound}", r.err);
    assert!(
        r.err >= 0.5 * bound,
        "max err {} far below the phase-error bound {bound}",
        r.err
    );
    // The closed-form discrete solution itself: rounding only (Newton on a linear residual is
    // exact after one update), 1e-9 of Delta_s.
    assert!(
        r.err_discrete <= 1e-9 * r.delta_s,
        "vs discrete {}",
        r.err_discrete
    );
}

#[test]
fn newmark_order_two() {
    // Halving dt divides the phase error (w dt)^2/12 by 4; the max error over 1 s follows it
    // (asserted 3.5 to 4.5; the higher-order terms of the period error are ~(w dt)^2/10 ~ 1e-4 relative).
    let e1 = exact_run(5e-4).err;
    let e2 = exact_run(2.5e-4).err;
    let ratio = e1 / e2;
    eprintln!("order: err(5e-4) {e1:e}, err(2.5e-4) {e2:e}, ratio {ratio}");
    assert!((3.5..=4.5).contains(&ratio), "ratio {ratio}");
}

#[test]
fn energy_balance_paper_fig15() {
    let e = energy_run("paper-fig15");
    assert!(e.samples.len() >= 4, "several checkpoints along the run");
    assert_balance("fig15", &e);
}

#[test]
fn energy_balance_paper_fig17() {
    // Non-linear rubber: the trapezoid of avg(T_s) dDelta is not the exact strain energy, so U
    // is the accumulated trapezoid sum (the balance then checks the equations of motion, as for
    // the linear case). Separately, that sum must be the exact strain energy of the series
    // element, T_s^2/(2 K_G) + integral_0^d T_R (evaluated here from Table 2), up to the
    // trapezoid's truncation error: per step -dDelta^3/12 T_s'' + O(dDelta^5). With the
    // Euler-Maclaurin end correction -dDelta^2/12 (k_{n+1} - k_n) the remainder is O(dDelta^5)
    // per step, and the corrected sum must match the exact energy to 1e-6 relative (the raw
    // sum differs by ~5e-4: the O(dDelta^3) terms, which the correction must remove; asserted
    // as a reduction of at least a factor 100, so the comparison is not vacuous).
    let e = energy_run("paper-fig17");
    assert_balance("fig17", &e);
    let (delta, d, t_s) = e.last_delta;
    let c = TABLE2_TORQUE_KNM.0;
    let x = d.abs() * DEG_PER_RAD;
    let int_p: f64 = (0..8)
        .map(|i| c[i] * x.powi(9 - i as i32) / (9 - i) as f64)
        .sum();
    let u_exact = t_s * t_s / (2.0 * 9.77e7) + 1e3 * int_p / DEG_PER_RAD;
    // The reported elastic torque is the series element's: T_s = T_R(d), d + T_R(d)/K_G = Delta.
    let (t_hand, _) = table2_by_hand(d);
    assert!((t_s - t_hand).abs() <= 1e-9 * t_hand.abs());
    assert!((d + t_hand / 9.77e7 - delta).abs() <= 1e-9 * delta.abs());
    // strain sums hold the coupling only (the rings are linear and not part of them).
    let strain = e.strain_acc[e.main];
    let err = (strain - u_exact).abs() / u_exact;
    let err_c = (e.strain_corrected - u_exact).abs() / u_exact;
    eprintln!(
        "fig17 final twist {delta:e} rad: strain trapezoid {:e} J (rel {err:e}), corrected {:e} J (rel {err_c:e}), exact {u_exact:e} J",
        strain, e.strain_corrected
    );
    assert!(err_c < 1e-6, "corrected strain vs exact: {err_c}");
    assert!(
        err_c < 0.01 * err,
        "the end correction must remove the trapezoid error"
    );
}

// ---------------------------------------------------------------------------------------------
// Batch determinism.

fn metric_bits(m: &Metrics) -> Vec<u64> {
    let opt = |o: Option<f64>| [o.is_some() as u64, o.map_or(0, f64::to_bits)];
    let mut v = vec![
        m.max_pp_deflection_deg.to_bits(),
        m.max_abs_deflection_deg.to_bits(),
        m.max_coupling_torque_pct.to_bits(),
        m.max_elastic_torque_pct.to_bits(),
        m.max_dynamic_torque_pct.to_bits(),
        m.transient_duration_s.to_bits(),
        m.rainflow_cycles.to_bits(),
        m.fatigue_damage.to_bits(),
        m.reached_pullin as u64,
        m.left_fit_range as u64,
    ];
    for o in [
        m.t_pullin_s,
        m.t_cross_s,
        m.max_absorber_deflection_deg_motor,
        m.max_absorber_deflection_deg_compressor,
        m.safe_starts,
    ] {
        v.extend(opt(o));
    }
    v
}

/// 16 jittered scenarios (paper-fig08/10/15/17 in turn, inertias and rubber stiffness moved by
/// up to +-5 % with a fixed LCG), shortened to 3 s.
fn jittered() -> Vec<SolverParams<f64>> {
    let mut state: u64 = 0x2545_f491_4f6c_dd1d;
    let mut u = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64 * 0.1 - 0.05
    };
    let names = ["paper-fig08", "paper-fig10", "paper-fig15", "paper-fig17"];
    (0..16)
        .map(|i| {
            let mut s = Scenario::preset(names[i % 4]).unwrap();
            for x in [
                &mut s.train.motor_inertia_kgm2,
                &mut s.train.compressor_inertia_kgm2,
            ] {
                *x = x.map(|v| v * (1.0 + u()));
            }
            let c = s.coupling.as_mut().unwrap();
            c.rubber_stiffness_nm_per_rad *= 1.0 + u();
            c.rubber_stiffness_scale *= 1.0 + u();
            s.simulation.t_end_s = 3.0;
            SolverParams::<f64>::from_train(&s.resolve().unwrap())
        })
        .collect()
}

#[test]
fn batch_determinism_threads() {
    let ps = jittered();
    let run_on = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| run_batch(&ps))
    };
    let one = run_on(1);
    let two = run_on(2);
    assert_eq!(one.len(), ps.len());
    assert_eq!(two.len(), ps.len());
    for (i, p) in ps.iter().enumerate() {
        let single = simulate(p);
        let b = metric_bits(&single.metrics);
        // Bit-identical on 1 and 2 threads, and equal to the serial run of the same input
        // (so the order is the input order).
        assert_eq!(metric_bits(&one[i].metrics), b, "input {i}, 1 thread");
        assert_eq!(metric_bits(&two[i].metrics), b, "input {i}, 2 threads");
        for o in [&one[i], &two[i]] {
            assert_eq!(
                (o.status, o.steps, o.newton_iters_max),
                (single.status, single.steps, single.newton_iters_max)
            );
        }
    }
    // The order check is only meaningful if the inputs give distinct results.
    for i in 0..ps.len() {
        for j in 0..i {
            assert_ne!(
                one[i].metrics.max_pp_deflection_deg.to_bits(),
                one[j].metrics.max_pp_deflection_deg.to_bits(),
                "inputs {i} and {j} give the same result"
            );
        }
    }
}

#[test]
fn turning_point_matches_the_exact_root_of_the_hermite_slope() {
    // `solver::turning_point` takes the slope's chord root refined by one Newton step; here
    // the root of the slope quadratic d0 + 2 c2 s + 3 c3 s^2 is solved exactly (quadratic
    // formula, the root in [0, 1]) and the Hermite evaluated there. On a sinusoid A sin(phi)
    // stepped by h = 2 pi / k (k = 8 to 64 steps per period) at 360 phases: the turning
    // values agree to 1e-9 A (y is stationary at the root, so the value's error is second
    // order in the root's), and both are within the cubic Hermite's own interpolation error of
    // the true peak A (h^4 / 384 A, with a factor 2 for the interior maximum's location).
    use torsim_engine::solver::{turning_point, Hermite};
    let amp = 1.7;
    let mut found = 0;
    for k in [8.0, 12.0, 20.0, 64.0] {
        let h = 2.0 * PI / k;
        for j in 0..360 {
            let p0 = j as f64 * PI / 180.0;
            let (y0, y1) = (amp * p0.sin(), amp * (p0 + h).sin());
            let (d0, d1) = (amp * h * p0.cos(), amp * h * (p0 + h).cos());
            let Some((s, y)) = turning_point(y0, y1, d0, d1) else {
                continue;
            };
            found += 1;
            let dy = y1 - y0;
            let c2 = 3.0 * dy - 2.0 * d0 - d1;
            let c3 = d0 + d1 - 2.0 * dy;
            let (qa, qb) = (3.0 * c3, 2.0 * c2);
            // The cancellation-free pair: q = -(b + sign(b) sqrt(disc)) / 2, roots d0/q, q/a.
            let disc = (qb * qb - 4.0 * qa * d0).max(0.0).sqrt();
            let q = -0.5 * (qb + qb.signum() * disc);
            let roots = [d0 / q, q / qa];
            let exact = roots
                .into_iter()
                .find(|r| (-1e-12..=1.0 + 1e-12).contains(r))
                .expect("a root in [0, 1]");
            let y_exact = Hermite::new(y0, y1, d0, d1).at(exact);
            assert!(
                (y - y_exact).abs() <= 1e-9 * amp,
                "k {k} phase {j}: {y} vs exact root's {y_exact} (s {s} vs {exact})"
            );
            let bound = 2.0 * h.powi(4) / 384.0 * amp;
            assert!(
                (y.abs() - amp).abs() <= bound,
                "k {k} phase {j}: |{y}| vs {amp}"
            );
        }
    }
    // Every period has two turning points: each k finds them in some of its 360 phases.
    assert!(found >= 4 * 2 * 5, "{found} turning points");
}

#[test]
fn rk4_order_four_against_the_closed_form() {
    // The explicit step (`integrator = "rk4"`) on the undamped oscillator under a constant
    // torque: RK4 keeps the static twist exactly and multiplies the deviation from it, in
    // (Delta, Delta'/w), by its amplification factor R(i y) = 1 - y^2/2 + y^4/24 +
    // i (y - y^3/6), y = w h: a turn by arg R and a scaling by |R| a step, so the run is
    // Delta_n = Delta_s (1 - |R|^n cos(n arg R)) to rounding (1e-9 of Delta_s). Against the
    // exact solution its error over 1 s is O(h^4): halving dt divides it by 16 (asserted 14
    // to 18), and at 2 ms (4 evaluations a step, the evaluations of Newmark at 0.5 ms) it is
    // below a tenth of Newmark's at 0.5 ms (measured: 6.4e-8 against 7.9e-5 rad).
    let run = |dt: f64| {
        let (train, mut p) = constant_torque_params(dt);
        p.explicit = true;
        exact_against(&train, &p, |w| {
            let y = w * dt;
            let (re, im) = (1.0 - y * y / 2.0 + y.powi(4) / 24.0, y - y.powi(3) / 6.0);
            (im.atan2(re), re.hypot(im))
        })
    };
    let (r1, r2) = (run(2e-3), run(1e-3));
    let n = exact_run(5e-4);
    let ratio = r1.err / r2.err;
    eprintln!(
        "rk4: err(2e-3) {:e}, err(1e-3) {:e}, ratio {ratio}, newmark(5e-4) {:e}, vs discrete {:e}",
        r1.err, r2.err, n.err, r1.err_discrete
    );
    assert!((14.0..=18.0).contains(&ratio), "ratio {ratio}");
    assert!(r1.err < 0.1 * n.err, "{} vs newmark {}", r1.err, n.err);
    for r in [&r1, &r2] {
        assert!(
            r.err_discrete <= 1e-9 * r.delta_s,
            "vs discrete {} (Delta_s {})",
            r.err_discrete,
            r.delta_s
        );
    }
}

/// Two inertias of 20 kg m^2 on a shaft of 1e6 N m/rad with a constant viscous damper of
/// 2e5 N m s/rad (no magnifier law: the roots do not move with the excitation), driven by a
/// constant half rated torque, under `integrator = "rk4"` at `dt` (its resolution, or the
/// error).
fn overdamped_rk4(dt: f64) -> torsim_engine::error::Result<Train> {
    let toml = format!(
        "name = \"overdamped\"\n\
         [motor]\ntorque_curves = \"inline\"\n[motor.curves]\navg = [0.5]\nosc = [0.0]\nload = [0.0]\n\
         [simulation]\nintegrator = \"rk4\"\ndt_s = {dt:e}\nt_end_s = 1.0\n\
         [[train.node]]\nname = \"motor\"\ninertia_kgm2 = 20.0\n\
         [[train.node]]\nname = \"load\"\ninertia_kgm2 = 20.0\nload_share = 1.0\n\
         [[train.element]]\nname = \"shaft\"\nfrom = \"motor\"\nto = \"load\"\nkind = \"shaft\"\n\
         stiffness_nm_per_rad = 1e6\ndamping_nms_per_rad = 2e5\n"
    );
    Scenario::from_toml_str(&toml, "overdamped")
        .unwrap()
        .resolve()
}

/// The overdamped train's fast root [1/s] and RK4's real stability bound `z*` (as a
/// positive number), both in closed form (the test below).
pub fn overdamped_closed_form() -> (f64, f64) {
    let (k, c, j): (f64, f64, f64) = (1e6, 2e5, 20.0 * 20.0 / 40.0);
    assert!(
        (k / j).sqrt() * 2e-3 < 1.0,
        "the undamped bound holds at 2 ms"
    );
    let lambda = (c + (c * c - 4.0 * j * k).sqrt()) / (2.0 * j);
    let cubic = |z: f64| 1.0 + z / 2.0 + z * z / 6.0 + z * z * z / 24.0;
    let (mut lo, mut hi) = (-4.0, -1.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if cubic(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (lambda, -0.5 * (lo + hi))
}

/// The overdamped train's explicit step forced past RK4's stability bound on its fast root
/// (`1.5 z*/|lambda|`, a gain of 6 a step), on the solver parameters (`resolve` refuses
/// it), for 2,000 steps (the gain lifts rounding past the f64 range in 400).
pub fn diverging_rk4_params() -> SolverParams<f64> {
    let (lambda, z_star) = overdamped_closed_form();
    let mut p = SolverParams::<f64>::from_train(&overdamped_rk4(1e-5).unwrap());
    p.dt = 1.5 * z_star / lambda;
    p.dt_min = p.dt;
    p.t_end = 2000.0 * p.dt;
    p
}

#[test]
fn rk4_refuses_a_step_outside_its_region_on_the_damped_train() {
    // A damper of 2e5 N m s/rad makes the two-inertia train overdamped: its fast root
    // lambda = -(C + sqrt(C^2 - 4 J K))/(2 J) (J = J1 J2/(J1 + J2)) lies far beyond its
    // undamped w = sqrt(K/J): w dt is 0.63 at 2 ms, lambda dt 40. RK4 is stable on the
    // negative real axis down to -z*, the negative root of 1 + z/2 + z^2/6 + z^3/24 (found
    // by bisection: z* = 2.785), so the largest step `resolve` admits is
    // z* / (RK4_DAMPED_MARGIN |lambda|): it refuses 2 ms naming that bound (to the message's
    // 4 digits), and admits 0.99 of it, where the run ends ok. Forced past the stability
    // bound itself (`diverging_rk4_params`), the run diverges and ends non-finite (before, a
    // diverging run could spin for ever in the phase wrap).
    let (lambda, z_star) = overdamped_closed_form();
    let expected = z_star / (torsim_engine::scenario::RK4_DAMPED_MARGIN * lambda);
    let e = overdamped_rk4(2e-3).unwrap_err().to_string();
    eprintln!("z* {z_star}, lambda {lambda:e}, expected {expected:e}: {e}");
    assert!((z_star - 2.785).abs() < 1e-3, "z* {z_star}");
    assert!(e.contains("simulation.dt_s"), "{e}");
    let bound: f64 = e
        .split("allowed (0, ")
        .nth(1)
        .and_then(|r| r.split(']').next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("no bound in: {e}"));
    assert!(
        (bound / expected - 1.0).abs() < 1e-3,
        "bound {bound:e} against {expected:e}"
    );
    let p = SolverParams::<f64>::from_train(&overdamped_rk4(0.99 * expected).unwrap());
    assert!(p.explicit);
    assert_eq!(integrate(&p, &mut Twist(vec![])).status, Status::Ok);
    let info = integrate(&diverging_rk4_params(), &mut Twist(vec![]));
    assert_eq!(info.status, Status::NonFinite);
}

#[test]
fn newmark4_order_four() {
    // The composed step on the undamped oscillator under a constant torque: its phase per step
    // is the sum of its substeps' (`exact_run_with`), which equals w h to fourth order
    // (Suzuki's condition: sum g = 1, sum g^3 = 0), so the phase error per step is O(h^5)
    // and over 1 s O(h^4): halving dt divides it by 16 (asserted 14 to 18). The run matches
    // the closed-form discrete solution to rounding (1e-9 of Delta_s), and at 0.5 ms its
    // error is below a hundredth of Newmark's at the same step (measured: 1.5e-5 of it,
    // 1.2e-9 against 7.9e-5 rad).
    let g = suzuki_factors();
    assert!((g.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    assert!(g.iter().map(|g| g.powi(3)).sum::<f64>().abs() < 1e-15);
    let c1 = exact_run_with(5e-4, 5);
    let c2 = exact_run_with(2.5e-4, 5);
    let n1 = exact_run(5e-4);
    let ratio = c1.err / c2.err;
    eprintln!(
        "newmark4: err(5e-4) {:e}, err(2.5e-4) {:e}, ratio {ratio}, vs newmark {:e}, vs discrete {:e}",
        c1.err, c2.err, n1.err, c1.err_discrete
    );
    assert!((14.0..=18.0).contains(&ratio), "ratio {ratio}");
    assert!(c1.err < 0.01 * n1.err, "{} vs newmark {}", c1.err, n1.err);
    for r in [&c1, &c2] {
        assert!(
            r.err_discrete <= 1e-9 * r.delta_s,
            "vs discrete {}",
            r.err_discrete
        );
    }
}
