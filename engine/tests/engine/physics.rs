//! Physics of the train against independent references:
//!
//! - every row of SPEC.md section 6 (the paper's published values) with the tolerance given
//!   there, and the absorber values SPEC.md section 3 prints for `mu = 0.25`;
//! - the closed-form natural frequency of the two-inertia train, on scenarios parsed from TOML;
//! - the paper's relative-coordinate matrices (eqs. 10 and 22), assembled here and solved by a
//!   Cholesky reduction, against the library's absolute-coordinate `modes()`;
//! - Den Hartog's fixed points of a Kelly-tuned absorber on a grounded primary system, from
//!   `analysis::frf`: equal height `sqrt(1 + 2/mu)` times the static deflection;
//! - the exact inversion of the gear + rubber series element (`series_solve`).

use nalgebra::{DMatrix, SymmetricEigen};
use std::f64::consts::PI;
use torsim_engine::analysis::{frf, modes, LinearModel};
use torsim_engine::engine::simulate;
use torsim_engine::model::coupling::series_solve;
use torsim_engine::model::curves::TABLE2_TORQUE_KNM;
use torsim_engine::model::{SolverParams, Train, DEG_PER_RAD};
use torsim_engine::scenario::Scenario;
use torsim_engine::solver::Status;

// Paper data (section 4.1, SPEC.md section 2).
const J1: f64 = 139.0;
const J2: f64 = 224.0;
const K_G: f64 = 9.77e7;
const K_R_ORIGINAL: f64 = 0.47e6;
const K_R_STIFF: f64 = 0.987e6;
const MU: f64 = 0.25;

fn preset(name: &str) -> Train {
    Scenario::preset(name).unwrap().resolve().unwrap()
}

fn series(a: f64, b: f64) -> f64 {
    1.0 / (1.0 / a + 1.0 / b)
}

/// `|a - b| / |b|` (also the machine tests').
pub(crate) fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// Max p-p deflection of a preset's start-up [deg]; the run must end normally at pull-in.
fn max_pp(name: &str) -> f64 {
    let out = simulate(&SolverParams::<f64>::from_train(&preset(name)));
    assert_eq!(out.status, Status::Ok, "{name}: {:?}", out.status);
    assert!(out.metrics.reached_pullin, "{name} never pulled in");
    eprintln!(
        "{name}: max_pp_deflection_deg = {}",
        out.metrics.max_pp_deflection_deg
    );
    out.metrics.max_pp_deflection_deg
}

/// Kelly's optimum computed here from SPEC.md section 3 (`K_a = (q w)^2 J_a`, "ring" rule):
/// returns `(J_M, q, zeta, J_a, K_a, C_a)`.
fn kelly_by_hand(j1: f64, j2: f64, k_eq: f64, mu: f64) -> (f64, f64, f64, f64, f64, f64) {
    let j_m = j1 + j1 * j1 / j2;
    let k_m = k_eq * (1.0 + j1 / j2).powi(2);
    let w = (k_m / j_m).sqrt();
    let q = 1.0 / (1.0 + mu);
    let zeta = (3.0 * mu / (8.0 * (1.0 + mu))).sqrt();
    let j_a = mu * j_m;
    let k_a = (q * w).powi(2) * j_a;
    let c_a = 2.0 * zeta * (k_a * j_a).sqrt();
    (j_m, q, zeta, j_a, k_a, c_a)
}

// ---------------------------------------------------------------------------------------------
// SPEC.md section 6, row by row.

#[test]
fn base_frequency_paper_fig08() {
    // Paper section 4.4: 11.75 Hz for K_R = 0.47 MN m/rad. Tolerance 0.01 Hz (SPEC.md 6).
    let train = preset("paper-fig08");
    let m = modes(&LinearModel::from_train(&train)).unwrap();
    let f = m.natural_frequencies_hz[1];
    eprintln!(
        "fig08 base frequency {f} Hz, train.base_frequency_hz {}",
        train.base_frequency_hz().unwrap()
    );
    assert!((f - 11.75).abs() <= 0.01, "f = {f}");
    assert_eq!(m.natural_frequencies_hz[0], 0.0, "rigid-body mode first");
    // The metric's base frequency (t_cross) is the same mode: 1e-9 relative.
    assert!(rel(train.base_frequency_hz().unwrap(), f) < 1e-9);
}

#[test]
fn base_frequency_paper_fig10_linearised() {
    // The non-linear rubber's linear analyses use the linearised 0.47 MN m/rad (SPEC.md 1):
    // same 11.75 Hz, 0.01 Hz.
    let m = modes(&LinearModel::from_train(&preset("paper-fig10"))).unwrap();
    let f = m.natural_frequencies_hz[1];
    eprintln!("fig10 base frequency {f} Hz");
    assert!((f - 11.75).abs() <= 0.01, "f = {f}");
}

#[test]
fn modal_inertia_paper_fig15_design() {
    // Paper section 4.4: J_M = 225 kg m^2. Tolerance 0.5 kg m^2 (SPEC.md 6).
    let d = preset("paper-fig15").rings[0]
        .design
        .expect("fig15 has an absorber design");
    eprintln!("fig15 design J_M = {}", d.modal_inertia_kgm2);
    assert!((d.modal_inertia_kgm2 - 225.0).abs() <= 0.5);
    // Closed form J1 + J1^2/J2 = 225.254 (SPEC.md 3), to 1e-12 relative.
    assert!(rel(d.modal_inertia_kgm2, J1 + J1 * J1 / J2) < 1e-12);
}

#[test]
fn modal_inertia_paper_fig08_mode_shape() {
    // The shape normalisation (largest component +1) makes mode 1 the paper's A = [1, -J1/J2]
    // (J1 < J2), so its modal inertia is J_M: 225 +- 0.5 (SPEC.md 6), and the shape and
    // J_M = J1 + J1^2/J2 to 1e-9 relative (eigenvector accuracy of the symmetric solver).
    let m = modes(&LinearModel::from_train(&preset("paper-fig08"))).unwrap();
    let jm = m.modal_inertia_kgm2[1];
    eprintln!(
        "fig08 mode-1 modal inertia {jm}, shape {:?}",
        m.mode_shapes[1]
    );
    assert!((jm - 225.0).abs() <= 0.5);
    assert!(rel(jm, J1 + J1 * J1 / J2) < 1e-9);
    assert!((m.mode_shapes[1][0] - 1.0).abs() < 1e-12);
    assert!(rel(m.mode_shapes[1][1], -J1 / J2) < 1e-9);
}

#[test]
fn damping_ratio_kelly_mu025() {
    // Kelly's optimum zeta = sqrt(3 mu / (8 (1 + mu))) = 0.2739 for mu = 0.25 (SPEC.md 6:
    // "formula exact"): 1e-15 absolute.
    let d = preset("paper-fig15").rings[0].design.unwrap();
    let want = (3.0 * 0.25 / (8.0 * 1.25f64)).sqrt();
    eprintln!("zeta = {} (formula {want})", d.zeta);
    assert!((d.zeta - want).abs() <= 1e-15);
    assert_eq!(d.mass_ratio, MU);
}

#[test]
fn crossing_speed_paper_fig08() {
    // Interference diagram: f_exc = 2 f_l (1 - n) meets 11.75 Hz at n = 1 - 11.75/100 = 0.8825.
    // SPEC.md 6: between 0.85 and 0.90 p.u. at 50 Hz, for the quoted and the computed frequency.
    let train = preset("paper-fig08");
    assert_eq!(train.motor.line_frequency_hz, 50.0);
    let f = modes(&LinearModel::from_train(&train))
        .unwrap()
        .natural_frequencies_hz[1];
    for f_hz in [11.75, f] {
        let n = train
            .crossing_speed_pu(f_hz)
            .expect("a crossing below synchronous speed");
        eprintln!("crossing for {f_hz} Hz: {n} p.u.");
        assert!((0.85..=0.90).contains(&n), "n = {n}");
        // Closed form 1 - f/(2 f_l), 1e-12.
        assert!((n - (1.0 - f_hz / 100.0)).abs() < 1e-12);
    }
}

#[test]
fn max_pp_deflection_paper_fig08() {
    // Paper section 4.3 / Fig. 8: 3.7 deg peak to peak. Tolerance 3 % (SPEC.md 6).
    let v = max_pp("paper-fig08");
    assert!((v - 3.7).abs() <= 0.03 * 3.7, "fig08 max p-p = {v}");
}

#[test]
fn max_pp_deflection_paper_fig10() {
    // Fig. 10 (non-linear rubber): 2.0 to 2.2 deg (SPEC.md 6).
    let v = max_pp("paper-fig10");
    assert!((2.0..=2.2).contains(&v), "fig10 max p-p = {v}");
}

#[test]
fn max_pp_deflection_paper_fig15_below_fig09() {
    // Fig. 15 (K_R = 0.987 + dual absorber) must be below Fig. 9 (same coupling, no absorber)
    // (SPEC.md 6).
    let with = max_pp("paper-fig15");
    let without = max_pp("paper-fig09");
    assert!(with < without, "fig15 {with} vs fig09 {without}");
}

#[test]
fn max_pp_deflection_paper_fig17() {
    // Fig. 17 (non-linear rubber + dual absorber): about 1.2 deg; SPEC.md 6: 1.0 to 1.6 deg.
    let v = max_pp("paper-fig17");
    assert!((1.0..=1.6).contains(&v), "fig17 max p-p = {v}");
}

#[test]
fn absorber_values_mu025() {
    // SPEC.md section 3 prints, for mu = 0.25: J_a = 56.31 kg m^2, q = 0.8, zeta = 0.274,
    // K_a = 1.965e5 N m/rad, C_a = 1822 N m s/rad. Tolerance: half a unit of the last printed
    // digit (0.005, 0.0005, 0.0005e5, 0.5); q = 1/(1 + mu) to rounding (1e-15).
    let train = preset("paper-fig15");
    let d = train.rings[0].design.unwrap();
    eprintln!(
        "design: J_a {} q {} zeta {} K_a {} C_a {} f {}",
        d.inertia_kgm2,
        d.q,
        d.zeta,
        d.stiffness_nm_per_rad,
        d.damping_nms_per_rad,
        d.design_frequency_hz
    );
    assert!(
        (d.inertia_kgm2 - 56.31).abs() <= 0.005,
        "J_a = {}",
        d.inertia_kgm2
    );
    assert!((d.q - 0.8).abs() <= 1e-15, "q = {}", d.q);
    assert!((d.zeta - 0.274).abs() <= 0.0005, "zeta = {}", d.zeta);
    assert!(
        (d.stiffness_nm_per_rad - 1.965e5).abs() <= 0.0005e5,
        "K_a = {}",
        d.stiffness_nm_per_rad
    );
    assert!(
        (d.damping_nms_per_rad - 1822.0).abs() <= 0.5,
        "C_a = {}",
        d.damping_nms_per_rad
    );
    // The design is done on the original system (0.47), not the fitted one (0.987): the design
    // frequency is the 11.75 Hz of Fig. 8 (0.01 Hz).
    assert!((d.design_frequency_hz - 11.75).abs() <= 0.01);
    // Both fitted rings are that same design (no override, no detuning): exact.
    assert_eq!(train.rings.len(), 2, "dual absorber has both rings");
    for r in &train.rings {
        assert_eq!(r.inertia_kgm2, d.inertia_kgm2);
        assert_eq!(r.stiffness_nm_per_rad, d.stiffness_nm_per_rad);
        assert_eq!(r.damping_nms_per_rad, d.damping_nms_per_rad);
    }
    // And the SPEC formulas evaluated here agree to 1e-12 relative.
    let (j_m, q, zeta, j_a, k_a, c_a) = kelly_by_hand(J1, J2, series(K_G, K_R_ORIGINAL), MU);
    assert!(rel(d.modal_inertia_kgm2, j_m) < 1e-12);
    assert!(rel(d.q, q) < 1e-12 && rel(d.zeta, zeta) < 1e-12);
    assert!(rel(d.inertia_kgm2, j_a) < 1e-12 && rel(d.stiffness_nm_per_rad, k_a) < 1e-12);
    assert!(rel(d.damping_nms_per_rad, c_a) < 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Closed-form two-inertia frequency.

#[test]
fn two_dof_frequency_closed_form() {
    // f = sqrt(K_eq (J1 + J2) / (J1 J2)) / (2 pi), K_eq = K_G K_R / (K_G + K_R) (eq. 7), and
    // the flexible shape [1, -J1/J2] up to scale. Tolerance 1e-9 relative (the symmetric
    // eigen-solver is accurate to ~1e-14 of the largest eigenvalue; the rigid mode is exact 0).
    // (J1, J2, K_G, K_R, hardness scale)
    let cases = [
        (139.0, 224.0, 9.77e7, 0.47e6, 1.0),
        (50.0, 500.0, 1.0e8, 2.0e6, 1.0),
        (1000.0, 10.0, 5.0e7, 1.0e5, 1.0),
        (300.0, 300.0, 1.0e9, 3.0e6, 1.5),
        (2.5, 7.0, 2.0e6, 1.5e6, 0.5),
    ];
    for (j1, j2, kg, kr, s) in cases {
        let toml = format!(
            "name = \"two-dof\"\n[train]\nmotor_inertia_kgm2 = {j1:e}\ncompressor_inertia_kgm2 = {j2:e}\n\
             [coupling]\nrubber = \"linear\"\ngear_stiffness_nm_per_rad = {kg:e}\n\
             rubber_stiffness_nm_per_rad = {kr:e}\nrubber_stiffness_scale = {s:e}\n"
        );
        let train = Scenario::from_toml_str(&toml, "two-dof")
            .unwrap()
            .resolve()
            .unwrap();
        let k_eq = series(kg, s * kr);
        let want = (k_eq * (j1 + j2) / (j1 * j2)).sqrt() / (2.0 * PI);
        let m = modes(&LinearModel::from_train(&train)).unwrap();
        assert_eq!(m.natural_frequencies_hz.len(), 2);
        let f = m.natural_frequencies_hz[1];
        eprintln!("2-DOF J1 {j1} J2 {j2} K_G {kg} K_R {kr} x{s}: {f} Hz, closed form {want}");
        assert!(rel(f, want) < 1e-9, "f = {f}, want {want}");
        assert!(rel(train.base_frequency_hz().unwrap(), want) < 1e-9);
        let phi = &m.mode_shapes[1];
        assert!(rel(phi[1] / phi[0], -j1 / j2) < 1e-9, "shape {phi:?}");
        // Modal stiffness / modal inertia is w^2 (Rayleigh quotient): 1e-9.
        let w2 = m.modal_stiffness_nm_per_rad[1] / m.modal_inertia_kgm2[1];
        assert!(rel(w2, (2.0 * PI * want).powi(2)) < 1e-9);
    }
}

// ---------------------------------------------------------------------------------------------
// Absolute (library) versus relative (paper eqs. 10, 22) assemblies.

/// Eigenvalues `w^2` of `K x = w^2 M x`, ascending, by Cholesky `M = L L^T` and the symmetric
/// problem `L^-1 K L^-T` (a different reduction from the library's diagonal `J^-1/2`).
fn generalised_eigenvalues(m: DMatrix<f64>, k: DMatrix<f64>) -> Vec<f64> {
    let l = m.cholesky().expect("mass matrix positive definite").l();
    let li = l.try_inverse().unwrap();
    let a = &li * k * li.transpose();
    let a = (&a + a.transpose()) * 0.5;
    let mut ev: Vec<f64> = SymmetricEigen::new(a).eigenvalues.iter().copied().collect();
    ev.sort_by(|a, b| a.total_cmp(b));
    ev
}

fn library_eigenvalues(train: &Train) -> Vec<f64> {
    let m = modes(&LinearModel::from_train(train)).unwrap();
    m.natural_frequencies_hz
        .iter()
        .map(|f| (2.0 * PI * f).powi(2))
        .collect()
}

/// Compares the zero mode absolutely (|w0^2| <= 1e-9 of the largest) and the others to 1e-8
/// relative.
fn assert_same_spectrum(rel_form: &[f64], lib: &[f64]) {
    eprintln!("relative form w^2 {rel_form:?}\nlibrary       w^2 {lib:?}");
    assert_eq!(rel_form.len(), lib.len());
    let top = rel_form[rel_form.len() - 1];
    assert!(rel_form[0].abs() <= 1e-9 * top && lib[0] == 0.0);
    for (a, b) in rel_form.iter().zip(lib).skip(1) {
        assert!(rel(*b, *a) < 1e-8, "{b} vs {a}");
    }
}

/// The fitted ring of the paper's absorber (designed on K_R = 0.47), by the SPEC formulas,
/// checked against the train's ring to 1e-12.
fn paper_ring(train: &Train, side: usize) -> (f64, f64) {
    let (_, _, _, j_a, k_a, _) = kelly_by_hand(J1, J2, series(K_G, K_R_ORIGINAL), MU);
    let name = ["motor_ring", "compressor_ring"][side];
    let r = train
        .rings
        .iter()
        .find(|r| r.name == name)
        .expect("ring present");
    assert!(rel(r.inertia_kgm2, j_a) < 1e-12 && rel(r.stiffness_nm_per_rad, k_a) < 1e-12);
    (j_a, k_a)
}

#[test]
fn relative_assembly_paper_fig14_eq10() {
    // Eq. 10, single absorber on the compressor, Psi = alpha - phi2 (relative).
    let train = preset("paper-fig14");
    let k_eq = series(K_G, K_R_STIFF);
    assert!(rel(train.main_coupling().unwrap().equivalent_stiffness(), k_eq) < 1e-14);
    let (ja, ka) = paper_ring(&train, 1);
    #[rustfmt::skip]
    let m = DMatrix::from_row_slice(3, 3, &[
        J1,  0.0,     0.0,
        0.0, J2 + ja, ja,
        0.0, ja,      ja,
    ]);
    #[rustfmt::skip]
    let k = DMatrix::from_row_slice(3, 3, &[
        k_eq,  -k_eq, 0.0,
        -k_eq, k_eq,  0.0,
        0.0,   0.0,   ka,
    ]);
    let ev = generalised_eigenvalues(m, k);
    let lib = library_eigenvalues(&train);
    eprintln!(
        "fig14 frequencies {:?} Hz",
        lib.iter()
            .map(|l| l.sqrt() / (2.0 * PI))
            .collect::<Vec<_>>()
    );
    assert_same_spectrum(&ev, &lib);
}

#[test]
fn relative_assembly_paper_fig15_eq22() {
    // Eq. 22, dual absorber, DOFs (Psi1, Phi1, Phi2, Psi2), Psi_i = alpha_i - phi_host.
    let train = preset("paper-fig15");
    let k_eq = series(K_G, K_R_STIFF);
    let (ja, ka) = paper_ring(&train, 0);
    assert_eq!(paper_ring(&train, 1), (ja, ka));
    #[rustfmt::skip]
    let m = DMatrix::from_row_slice(4, 4, &[
        ja,  ja,      0.0,     0.0,
        ja,  J1 + ja, 0.0,     0.0,
        0.0, 0.0,     J2 + ja, ja,
        0.0, 0.0,     ja,      ja,
    ]);
    #[rustfmt::skip]
    let k = DMatrix::from_row_slice(4, 4, &[
        ka,  0.0,   0.0,   0.0,
        0.0, k_eq,  -k_eq, 0.0,
        0.0, -k_eq, k_eq,  0.0,
        0.0, 0.0,   0.0,   ka,
    ]);
    let ev = generalised_eigenvalues(m, k);
    let lib = library_eigenvalues(&train);
    eprintln!(
        "fig15 frequencies {:?} Hz",
        lib.iter()
            .map(|l| l.sqrt() / (2.0 * PI))
            .collect::<Vec<_>>()
    );
    assert_same_spectrum(&ev, &lib);
}

// ---------------------------------------------------------------------------------------------
// Den Hartog fixed points.

/// The grounded primary system: J2 = 1e9 (the compressor barely moves, so the coupling twist is
/// the motor's absolute motion to ~J1/J2 = 1.4e-7), an undamped coupling (M = 1e12, C_R ~ 1e-8
/// N m s/rad), a Kelly absorber on the motor; `damping` overrides the ring damping.
fn grounded(damping: Option<f64>) -> Train {
    let mut toml = String::from(
        "name = \"den-hartog\"\n[train]\ncompressor_inertia_kgm2 = 1e9\n\
         [coupling]\nrubber = \"linear\"\nrubber_stiffness_nm_per_rad = 0.47e6\ndynamic_magnifier = 1e12\n\
         [absorber]\nplacement = \"motor\"\nstiffness_rule = \"ring\"\nmass_ratio = 0.25\n\
         design_rubber_stiffness_nm_per_rad = 0.47e6\n",
    );
    if let Some(c) = damping {
        toml += &format!("damping_nms_per_rad = {c:e}\n");
    }
    Scenario::from_toml_str(&toml, "den-hartog")
        .unwrap()
        .resolve()
        .unwrap()
}

fn twist(train: &Train, f_hz: &[f64]) -> Vec<f64> {
    frf(train, f_hz)
        .unwrap()
        .iter()
        .map(|p| p.coupling_twist_deg_per_pu)
        .collect()
}

#[test]
fn den_hartog_fixed_points_equal_height() {
    let base = grounded(None);
    let d = base.rings[0].design.unwrap();
    // The design, checked here: J_M = J1 (1 + J1/J2) ~ J1, J_a = 0.25 J_M, and the ring's own
    // frequency sqrt(K_a/J_a) is q = 1/(1+mu) times the primary frequency
    // sqrt(K_eq (J1+J2)/(J1 J2)) (Den Hartog's optimal tuning). 1e-12 relative.
    let k_eq = series(K_G, K_R_ORIGINAL);
    let j2 = 1e9;
    let r = base.rings[0].clone();
    let w_n = (k_eq * (J1 + j2) / (J1 * j2)).sqrt();
    assert!(rel(d.modal_inertia_kgm2, J1 * (1.0 + J1 / j2)) < 1e-12);
    assert!(rel(r.inertia_kgm2, MU * d.modal_inertia_kgm2) < 1e-12);
    assert!(
        rel(
            (r.stiffness_nm_per_rad / r.inertia_kgm2).sqrt(),
            w_n / (1.0 + MU)
        ) < 1e-12
    );
    assert_eq!(base.rings.len(), 1);
    let c_opt = r.damping_nms_per_rad;
    eprintln!(
        "grounded design: J_a {} K_a {} C_a {} f_n {} Hz",
        r.inertia_kgm2,
        r.stiffness_nm_per_rad,
        c_opt,
        w_n / (2.0 * PI)
    );

    let (lo, hi) = (grounded(Some(0.05 * c_opt)), grounded(Some(20.0 * c_opt)));
    assert_eq!(lo.rings[0].damping_nms_per_rad, 0.05 * c_opt);
    let f_n = w_n / (2.0 * PI);
    // Two curves of different ring damping cross only where |H| does not depend on the
    // damping: Den Hartog's fixed points (w = 0 aside). Grid 0.5 to 1.5 f_n, then bisection.
    let grid: Vec<f64> = (0..=2000)
        .map(|i| f_n * (0.5 + i as f64 / 2000.0))
        .collect();
    let diff = |f: &[f64]| -> Vec<f64> {
        twist(&lo, f)
            .iter()
            .zip(twist(&hi, f))
            .map(|(a, b)| a - b)
            .collect()
    };
    let g = diff(&grid);
    let mut fixed = vec![];
    for i in 0..grid.len() - 1 {
        if g[i].signum() != g[i + 1].signum() {
            let (mut a, mut b) = (grid[i], grid[i + 1]);
            let sa = g[i].signum();
            for _ in 0..60 {
                let m = 0.5 * (a + b);
                if diff(&[m])[0].signum() == sa {
                    a = m;
                } else {
                    b = m;
                }
            }
            fixed.push(0.5 * (a + b));
        }
    }
    let h: Vec<f64> = fixed.iter().map(|&f| twist(&lo, &[f])[0]).collect();
    let h_opt: Vec<f64> = fixed.iter().map(|&f| twist(&base, &[f])[0]).collect();
    // Static deflection of the primary system T_r / K_eq, in deg per p.u. torque.
    let t_r = 2.237e6 / (2.0 * PI * 50.0 / 2.0);
    let x_st = t_r / k_eq * DEG_PER_RAD;
    let want = (1.0 + 2.0 / MU).sqrt() * x_st;
    eprintln!("fixed points {fixed:?} Hz, heights {h:?} (optimum damping {h_opt:?}); want {want} = 3 x {x_st}");
    assert_eq!(fixed.len(), 2, "exactly two fixed points, got {fixed:?}");
    // Den Hartog: equal height (1 %) and height sqrt(1 + 2/mu) x_st = 3 x_st (1 %).
    assert!(rel(h[0], h[1]) < 0.01);
    for &hi in &h {
        assert!(rel(hi, want) < 0.01, "height {hi} vs {want}");
    }
    // Every damping passes through the same points: the optimum-damped curve too (1 %).
    for (&a, &b) in h_opt.iter().zip(&h) {
        assert!(rel(a, b) < 0.01);
    }
    // Locations: g^2 = (1 -+ sqrt(mu/(2+mu)))/(1+mu) in units of f_n (Den Hartog, optimal
    // tuning); 1e-4 relative (the primary is grounded and undamped to ~1e-7).
    let s = (MU / (2.0 + MU)).sqrt();
    for (f, sign) in fixed.iter().zip([-1.0, 1.0]) {
        let want_f = f_n * ((1.0 + sign * s) / (1.0 + MU)).sqrt();
        assert!(rel(*f, want_f) < 1e-4, "fixed point {f} vs {want_f}");
    }
}

// ---------------------------------------------------------------------------------------------
// Series solve of the gear + non-linear rubber.

/// `T_R(d)` [N m] of Table 2 evaluated here by naive powers: `sign(d) (P(|d| deg) - P(0)) 1e3`,
/// and its slope [N m/rad].
fn rubber_by_hand(d: f64) -> (f64, f64) {
    let c = TABLE2_TORQUE_KNM.0;
    let x = d.abs() * DEG_PER_RAD;
    let p: f64 = (0..8).map(|i| c[i] * x.powi(8 - i as i32)).sum();
    let dp: f64 = (0..8)
        .map(|i| (8 - i) as f64 * c[i] * x.powi(7 - i as i32))
        .sum();
    (d.signum() * p * 1e3, dp * 1e3 * DEG_PER_RAD)
}

#[test]
fn series_solve_table2_inverse() {
    // d + T_R(d)/K_G = delta, residual with T_R evaluated here, 1e-12 relative to delta
    // (Newton converged to sqrt(eps) then one tangent correction: error ~eps |d|). Returned
    // torque and tangent match T_R(d), k_R(d) to 1e-10 (rounding of the degree-8 sums with
    // cancellation). Deltas from -3 to 3 deg, four starting guesses each.
    let train = preset("paper-fig10");
    let poly = train
        .main_coupling()
        .unwrap()
        .rubber_shifted::<f64>()
        .unwrap();
    let k_g = train.main_coupling().unwrap().gear_stiffness_nm_per_rad;
    assert_eq!(k_g, K_G);
    let mut worst = 0.0f64;
    for i in -30..=30 {
        let delta = i as f64 * 0.1 / DEG_PER_RAD;
        let mut first: Option<f64> = None;
        for d0 in [0.0, delta, -delta, 0.5 * delta] {
            let (d, t, k, _) = series_solve(&poly, k_g, delta, d0);
            let (t_hand, k_hand) = rubber_by_hand(d);
            let resid = d + t_hand / k_g - delta;
            if delta == 0.0 {
                assert!(d.abs() <= 1e-18, "delta 0: d = {d}");
                continue;
            }
            worst = worst.max(resid.abs() / delta.abs());
            assert!(
                resid.abs() <= 1e-12 * delta.abs(),
                "delta {delta} d0 {d0}: residual {resid}"
            );
            assert!(
                (t - t_hand).abs() <= 1e-10 * t_hand.abs().max(1.0),
                "T {t} vs {t_hand}"
            );
            assert!(
                (k - k_hand).abs() <= 1e-10 * k_hand.abs(),
                "k {k} vs {k_hand}"
            );
            // The same root from every guess (the residual is monotone: g' = 1 + k_R/K_G > 0).
            match first {
                None => first = Some(d),
                Some(d1) => assert!((d - d1).abs() <= 1e-12 * d1.abs(), "{d} vs {d1}"),
            }
        }
    }
    eprintln!("series solve worst relative residual {worst:e}");
}
