//! General trains (SPEC.md section 8) against references that do not come from the tree
//! engine's own assembly:
//!
//! - the paper presets written out as explicit nodes and elements (built here from the
//!   shorthand's values) give the shorthand's metrics to 1e-12 relative (8.5);
//! - a free-free uniform chain of `N` equal inertias and springs has
//!   `w_k = 2 sqrt(K/J) sin(k pi / (2N))` (8.5);
//! - a geared train equals the same train referred to motor speed by hand, in modes and in a
//!   transient (8.5), and its modes equal those of a physical-coordinate assembly written here
//!   (the mesh as a spring on `phi_from - phi_to/ratio`, OpenTorsion's formulation), with no
//!   referral at all;
//! - the dynamic torques of a rigid-ish train (stiffnesses x 1e3) vanish after 0.1 s, falling
//!   as 1/K, against the rigid-train torque computed here (8.5);
//! - the energy balance holds at every step on an 8-inertia train (8.5);
//! - bad trees exit 2 naming the key, and write nothing.

use crate::energy::{assert_balance, energy_run_train};
use nalgebra::{DMatrix, SymmetricEigen};
use std::f64::consts::PI;
use std::process::Command;
use torsim::analysis::{modes, LinearModel};
use torsim::engine::{simulate, simulate_with, Outcome};
use torsim::model::{ElementKind, Rubber, SolverParams, Train};
use torsim::scenario::Scenario;
use torsim::solver::{Observer, Status, StepState};

fn resolve(toml: &str) -> Train {
    Scenario::from_toml_str(toml, "test")
        .unwrap()
        .resolve()
        .unwrap()
}

fn run(t: &Train) -> Outcome {
    let out = simulate(&SolverParams::<f64>::from_train(t));
    assert_eq!(out.status, Status::Ok, "{}", t.name);
    out
}

fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / a.abs().max(b.abs())
    }
}

/// Every number of an outcome (section 5 metrics, elements, rings), flattened with its path.
fn numbers(o: &Outcome) -> Vec<(String, f64)> {
    fn walk(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, f64)>) {
        match v {
            serde_json::Value::Number(n) => out.push((prefix.into(), n.as_f64().unwrap())),
            serde_json::Value::Bool(b) => out.push((prefix.into(), *b as u8 as f64)),
            serde_json::Value::Null => out.push((prefix.into(), f64::NAN)),
            serde_json::Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    walk(&format!("{prefix}[{i}]"), x, out);
                }
            }
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    walk(&format!("{prefix}.{k}"), x, out);
                }
            }
            _ => {}
        }
    }
    let mut out = vec![];
    walk("", &serde_json::to_value(o).unwrap(), &mut out);
    out
}

fn assert_same(a: &Outcome, b: &Outcome, tol: f64, what: &str) {
    let (x, y) = (numbers(a), numbers(b));
    assert_eq!(x.len(), y.len(), "{what}: same metric set");
    for ((k, u), (k2, w)) in x.iter().zip(&y) {
        assert_eq!(k, k2);
        if u.is_nan() || w.is_nan() {
            assert!(u.is_nan() && w.is_nan(), "{what} {k}: {u} vs {w}");
            continue;
        }
        assert!(
            rel(*u, *w) <= tol,
            "{what} {k}: {u} vs {w} (rel {})",
            rel(*u, *w)
        );
    }
}

/// The shorthand preset `name` written out as explicit nodes, element and rings, from the
/// shorthand's own (normalised) values.
fn explicit_form(name: &str) -> String {
    let s = Scenario::preset(name).unwrap();
    let c = s.coupling.clone().unwrap();
    let a = &s.absorber;
    let mut t = format!(
        "name = \"{name}-explicit\"\n\
         [[train.node]]\nname = \"motor\"\ninertia_kgm2 = {:?}\n\
         [[train.node]]\nname = \"compressor\"\ninertia_kgm2 = {:?}\nload_share = 1.0\n\
         [[train.element]]\nname = \"coupling\"\nfrom = \"motor\"\nto = \"compressor\"\nkind = \"coupling\"\n\
         gear_stiffness_nm_per_rad = {:?}\nrubber = \"{}\"\nrubber_stiffness_nm_per_rad = {:?}\n\
         linearised_stiffness_nm_per_rad = {:?}\nrubber_stiffness_scale = {:?}\n\
         dynamic_magnifier = {:?}\ndamping_floor_hz = {:?}\n",
        s.train.motor_inertia_kgm2.unwrap(),
        s.train.compressor_inertia_kgm2.unwrap(),
        c.gear_stiffness_nm_per_rad,
        c.rubber,
        c.rubber_stiffness_nm_per_rad,
        c.linearised_stiffness_nm_per_rad,
        c.rubber_stiffness_scale,
        c.dynamic_magnifier,
        c.damping_floor_hz,
    );
    t += &format!(
        "[simulation]\nintegrator = \"{}\"\ndt_s = {:?}\n",
        s.simulation.integrator, s.simulation.dt_s
    );
    t += "[absorber]\nstiffness_rule = \"ring\"\n";
    let on = a.placement.unwrap().rings();
    for (i, (ring, node)) in [("motor_ring", "motor"), ("compressor_ring", "compressor")]
        .iter()
        .enumerate()
    {
        if on[i] {
            t += &format!(
                "[[absorber.ring]]\nname = \"{ring}\"\nnode = \"{node}\"\nmass_ratio = {:?}\n\
                 design_rubber_stiffness_nm_per_rad = {:?}\n",
                a.mass_ratio.unwrap(),
                a.design_rubber_stiffness_nm_per_rad.unwrap()
            );
        }
    }
    t
}

#[test]
fn general_paper_presets_explicit_equal_shorthand() {
    // SPEC 8.5: relative 1e-12 on every metric (section 5, per element, per ring).
    for name in [
        "paper-fig08",
        "paper-fig09",
        "paper-fig10",
        "paper-fig14",
        "paper-fig15",
        "paper-fig17",
    ] {
        let short = Scenario::preset(name).unwrap().resolve().unwrap();
        let long = resolve(&explicit_form(name));
        assert!(!Scenario::preset(name).unwrap().is_general());
        assert_eq!(long.nodes.len(), 2);
        assert_eq!(long.rings.len(), short.rings.len(), "{name}");
        assert_same(&run(&short), &run(&long), 1e-12, name);
    }
    // The shipped general-form preset is the same machine as paper-fig17.
    let short = Scenario::preset("paper-fig17").unwrap().resolve().unwrap();
    let long = Scenario::preset("paper-fig17-general")
        .unwrap()
        .resolve()
        .unwrap();
    assert_same(&run(&short), &run(&long), 1e-12, "paper-fig17-general");
}

/// A chain of `n` nodes of inertia `j` joined by `n - 1` shafts of stiffness `k`.
fn chain(n: usize, j: f64, k: f64) -> String {
    let mut t = String::from("name = \"chain\"\n");
    for i in 0..n {
        t += &format!("[[train.node]]\nname = \"n{i}\"\ninertia_kgm2 = {j:?}\n");
    }
    for i in 1..n {
        t += &format!(
            "[[train.element]]\nname = \"s{i}\"\nfrom = \"n{}\"\nto = \"n{i}\"\nkind = \"shaft\"\nstiffness_nm_per_rad = {k:?}\n",
            i - 1
        );
    }
    t
}

#[test]
fn general_uniform_chain_closed_form() {
    // Free-free chain of N equal inertias and springs: w_k = 2 sqrt(K/J) sin(k pi / (2N)),
    // k = 0 .. N-1 (SPEC 8.5). 1e-9 relative (the eigen-solver's tolerance is 1e-14).
    for n in [2usize, 5, 8, 16] {
        let (j, k) = (3.0, 2.0e6);
        let t = resolve(&chain(n, j, k));
        let m = modes(&LinearModel::from_train(&t)).unwrap();
        assert_eq!(m.natural_frequencies_hz.len(), n);
        for (kk, &f) in m.natural_frequencies_hz.iter().enumerate().skip(1) {
            let w = 2.0 * (k / j).sqrt() * (kk as f64 * PI / (2.0 * n as f64)).sin();
            let want = w / (2.0 * PI);
            assert!(rel(f, want) < 1e-9, "N {n} mode {kk}: {f} vs {want}");
        }
        // The base frequency (t_cross_s) is the lowest flexible mode.
        assert!(rel(t.base_frequency_hz().unwrap(), m.natural_frequencies_hz[1]) < 1e-15);
    }
}

/// Motor - coupling - hub - gear (ratio r) - pinion - shaft - impeller, and the same train
/// referred to motor speed by hand (ratio 1, `J' = r^2 J`, `K' = r^2 K`).
fn geared(r: f64, by_hand: bool) -> String {
    let n2 = if by_hand { r * r } else { 1.0 };
    let (pinion, imp, shaft) = (1.5 * n2, 4.0 * n2, 6.0e5 * n2);
    let gear = if by_hand {
        "kind = \"shaft\"\nstiffness_nm_per_rad = 8.0e8\ndynamic_magnifier = 50.0\n".to_string()
    } else {
        format!("kind = \"gear\"\nratio = {r:?}\nmesh_stiffness_nm_per_rad = 8.0e8\ndynamic_magnifier = 50.0\n")
    };
    format!(
        "name = \"geared\"\n[simulation]\nt_end_s = 20.0\n\
         [[train.node]]\nname = \"motor\"\ninertia_kgm2 = 139.0\n\
         [[train.node]]\nname = \"hub\"\ninertia_kgm2 = 20.0\n\
         [[train.node]]\nname = \"pinion\"\ninertia_kgm2 = {pinion:?}\n\
         [[train.node]]\nname = \"impeller\"\ninertia_kgm2 = {imp:?}\n\
         [[train.element]]\nname = \"coupling\"\nfrom = \"motor\"\nto = \"hub\"\nkind = \"coupling\"\n\
         rubber = \"paper-table2\"\nlinearised_stiffness_nm_per_rad = 0.47e6\n\
         [[train.element]]\nname = \"mesh\"\nfrom = \"hub\"\nto = \"pinion\"\n{gear}\
         [[train.element]]\nname = \"shaft\"\nfrom = \"pinion\"\nto = \"impeller\"\nkind = \"shaft\"\n\
         stiffness_nm_per_rad = {shaft:?}\ndynamic_magnifier = 40.0\n\
         [[absorber.ring]]\nname = \"ring\"\nnode = \"impeller\"\nmass_ratio = 0.1\ndesign_node = \"host\"\n"
    )
}

#[test]
fn general_geared_train_equals_hand_referred() {
    let r = 3.5;
    let g = resolve(&geared(r, false));
    let h = resolve(&geared(r, true));
    assert_eq!(g.nodes[3].speed_ratio, r);
    // Modes: the same frequencies (1e-10); shapes reported physical, so the geared train's
    // pinion and impeller amplitudes are r times the hand-referred ones.
    let (mg, mh) = (
        modes(&LinearModel::from_train(&g)).unwrap(),
        modes(&LinearModel::from_train(&h)).unwrap(),
    );
    for (i, (a, b)) in mg
        .natural_frequencies_hz
        .iter()
        .zip(&mh.natural_frequencies_hz)
        .enumerate()
        .skip(1)
    {
        assert!(rel(*a, *b) < 1e-10, "mode {i}: {a} vs {b}");
        let (sg, sh) = (&mg.mode_shapes[i], &mh.mode_shapes[i]);
        for d in 0..sg.len() {
            let factor = if d >= 2 { r } else { 1.0 };
            assert!(
                (sg[d] - factor * sh[d]).abs() < 1e-8 * factor,
                "mode {i} dof {d}"
            );
        }
    }
    // The ring, designed on the host's referred mode and fitted physical: J_phys = J'/r^2.
    assert!(rel(g.rings[0].inertia_kgm2 * r * r, h.rings[0].inertia_kgm2) < 1e-10);
    // Transient: torques in % of rated are the same number referred or physical; twists on
    // the geared shafts are r times the referred ones (mesh: its `from` shaft, ratio 1).
    // 1e-8 relative: both runs integrate the same referred numbers, up to the rounding of
    // r^2 K done in two places.
    let (og, oh) = (run(&g), run(&h));
    assert!(
        rel(
            og.metrics.t_pullin_s.unwrap(),
            oh.metrics.t_pullin_s.unwrap()
        ) < 1e-8
    );
    for (e, (a, b)) in og.elements.iter().zip(&oh.elements).enumerate() {
        let factor = if e == 2 { r } else { 1.0 };
        assert!(
            rel(a.max_torque_pct, b.max_torque_pct) < 1e-8,
            "element {e}"
        );
        assert!(rel(a.max_dynamic_torque_pct, b.max_dynamic_torque_pct) < 1e-8);
        assert!(rel(a.max_abs_twist_deg, factor * b.max_abs_twist_deg) < 1e-8);
        assert!(rel(a.max_pp_twist_deg, factor * b.max_pp_twist_deg) < 1e-8);
        // Physical torque on its own shaft: T'/n.
        assert!(rel(a.max_torque_nm * factor, b.max_torque_nm) < 1e-8);
    }
    assert!(
        rel(
            og.rings[0].max_deflection_deg,
            r * oh.rings[0].max_deflection_deg
        ) < 1e-8
    );
}

#[test]
fn general_geared_modes_against_physical_assembly() {
    // The branched integrally geared preset, assembled here in PHYSICAL angles (no referral):
    // a shaft adds K (e_i - e_j)(e_i - e_j)^T; a mesh of ratio r referred to its `from` shaft
    // adds K_m (e_f - e_t / r)(e_f - e_t / r)^T (the mesh deflection is phi_f - phi_t / r);
    // a coupling its linearised series stiffness. K phi = w^2 J phi by a Cholesky reduction.
    let t = Scenario::preset("general-integrally-geared")
        .unwrap()
        .resolve()
        .unwrap();
    let n = t.nodes.len();
    let mut k = DMatrix::<f64>::zeros(n, n);
    for e in &t.elements {
        let (i, j) = (e.from, e.to);
        let (kv, s) = match &e.kind {
            ElementKind::Gear { ratio } => (e.stiffness_nm_per_rad, 1.0 / ratio),
            ElementKind::Coupling(c) => (c.equivalent_stiffness(), 1.0),
            ElementKind::Shaft => (e.stiffness_nm_per_rad, 1.0),
        };
        k[(i, i)] += kv;
        k[(j, j)] += kv * s * s;
        k[(i, j)] -= kv * s;
        k[(j, i)] -= kv * s;
    }
    let jd: Vec<f64> = t.nodes.iter().map(|x| x.inertia_kgm2).collect();
    let h = DMatrix::from_fn(n, n, |a, b| k[(a, b)] / (jd[a] * jd[b]).sqrt());
    let mut w2: Vec<f64> = SymmetricEigen::new(h).eigenvalues.iter().copied().collect();
    w2.sort_by(f64::total_cmp);
    let m = modes(&LinearModel::from_train(&t)).unwrap();
    for (i, w2i) in w2.iter().enumerate().skip(1) {
        let want = w2i.sqrt() / (2.0 * PI);
        let got = m.natural_frequencies_hz[i];
        eprintln!("integrally geared mode {i}: {got} Hz (physical assembly {want} Hz)");
        assert!(rel(got, want) < 1e-9, "mode {i}: {got} vs {want}");
    }
}

/// Scales every stiffness of a train (shafts, meshes, the coupling's gear and rubber).
fn stiffen(t: &Train, s: f64) -> Train {
    let mut t = t.clone();
    t.rings.clear();
    for e in &mut t.elements {
        if let ElementKind::Coupling(c) = &mut e.kind {
            c.gear_stiffness_nm_per_rad *= s;
            match &mut c.rubber {
                Rubber::Linear {
                    stiffness_nm_per_rad,
                } => *stiffness_nm_per_rad *= s,
                Rubber::Polynomial {
                    scale,
                    linearised_stiffness_nm_per_rad,
                    ..
                } => {
                    *scale *= s;
                    *linearised_stiffness_nm_per_rad *= s;
                }
            }
        }
        e.stiffness_nm_per_rad *= s;
    }
    t
}

/// Largest `|T_e - T_rigid,e|` per element after `t0` (`T_e` the total torque, elastic plus
/// damping), with `T_rigid,e = J'_sub,e a_rigid + T_L,sub,e` computed here from the train
/// (subtrees found by walking each node's parents).
struct DynamicAfter {
    t0: f64,
    sub_j_frac: Vec<f64>,
    sub_nodes: Vec<Vec<usize>>,
    max: Vec<f64>,
}

impl DynamicAfter {
    fn new(t: &Train, t0: f64) -> Self {
        let n = t.nodes.len();
        let below = |e: usize, mut i: usize| loop {
            if i == e {
                return true;
            }
            match t.nodes[i].parent {
                Some(p) => i = p,
                None => return false,
            }
        };
        let j: Vec<f64> = t
            .nodes
            .iter()
            .map(|x| x.inertia_kgm2 * x.speed_ratio * x.speed_ratio)
            .collect();
        let j_tot: f64 = j.iter().sum();
        let sub_nodes: Vec<Vec<usize>> = (1..n)
            .map(|e| (0..n).filter(|&i| below(e, i)).collect())
            .collect();
        Self {
            t0,
            sub_j_frac: sub_nodes
                .iter()
                .map(|s| s.iter().map(|&i| j[i]).sum::<f64>() / j_tot)
                .collect(),
            sub_nodes,
            max: vec![0.0; n - 1],
        }
    }
}

impl Observer<f64> for DynamicAfter {
    fn observe(&mut self, s: &StepState<f64>) {
        if s.t < self.t0 {
            return;
        }
        let t_l: f64 = s.load[..s.n_nodes].iter().sum();
        for (e, sub) in self.sub_nodes.iter().enumerate() {
            let i = e + 1;
            let load_sub: f64 = sub.iter().map(|&k| s.load[k]).sum();
            let rigid = self.sub_j_frac[e] * (s.motor_torque - t_l) + load_sub;
            self.max[e] = self.max[e].max((s.torque[i] - rigid).abs());
        }
    }
}

#[test]
fn general_rigid_limit_dynamic_torques_vanish() {
    // SPEC 8.5: with every stiffness x 1e3 the dynamic torques tend to zero after the first
    // 0.1 s. What remains is the quasi-static response to the pulsating torque, of relative
    // size (w_exc / w_n)^2, so it falls as 1/K: x 1e3 must give at most 0.15 of x 1e2 (ideal
    // 0.1; measured 0.07) and at most 1 % of rated torque on every element (nominal train:
    // 30-110 %).
    // The element's TOTAL torque is compared: with the magnifier law C = K/(M w_d) the damping
    // torque stays a fixed share (about 1/M) of the elastic one at any stiffness, so the
    // elastic torque alone (the section 5 dynamic torque) differs from the rigid torque by
    // that share (measured: 15 % of rated on the rubber coupling at x1e2 and x1e3 alike).
    let base = Scenario::preset("general-gearbox-2casing")
        .unwrap()
        .resolve()
        .unwrap();
    let tr = base.motor.rated_torque_nm();
    let dyn_after = |s: f64| {
        let t = stiffen(&base, s);
        let mut obs = DynamicAfter::new(&t, 0.1);
        let out = simulate_with(&SolverParams::<f64>::from_train(&t), &mut obs);
        assert_eq!(out.status, Status::Ok);
        obs.max
    };
    let (d2, d3) = (dyn_after(1e2), dyn_after(1e3));
    for (e, (a, b)) in d2.iter().zip(&d3).enumerate() {
        eprintln!(
            "element {}: max dynamic torque after 0.1 s: x1e2 {:.3} %, x1e3 {:.3} %",
            base.elements[e].name,
            100.0 * a / tr,
            100.0 * b / tr
        );
        assert!(
            *b <= 0.01 * tr,
            "element {e}: {} % of rated",
            100.0 * b / tr
        );
        assert!(
            *b <= 0.15 * a,
            "element {e}: does not fall as 1/K ({b} vs {a})"
        );
    }
}

#[test]
fn general_energy_balance_eight_inertias() {
    // SPEC 8.5 / section 6 on an 8-inertia train (7 nodes with a gear, a motor ring, magnifier
    // and explicit damping): work in = kinetic + strain + dissipated, to 1e-6 of W and of D.
    let t = Scenario::preset("general-gearbox-2casing")
        .unwrap()
        .resolve()
        .unwrap();
    assert_eq!(t.nodes.len() + t.rings.len(), 8);
    let e = energy_run_train("gearbox-2casing", &t);
    assert!(e.samples.len() >= 10);
    assert_balance("gearbox-2casing", &e);
    // And on the branched, non-linear integrally geared train.
    let t = Scenario::preset("general-integrally-geared")
        .unwrap()
        .resolve()
        .unwrap();
    let e = energy_run_train("integrally-geared", &t);
    assert_balance("integrally-geared", &e);
}

/// A small valid general train with one line replaced.
fn tree_with(extra_nodes: &str, elements: &str, rest: &str) -> String {
    format!(
        "[[train.node]]\nname = \"motor\"\ninertia_kgm2 = 139.0\n\
         [[train.node]]\nname = \"a\"\ninertia_kgm2 = 10.0\n\
         [[train.node]]\nname = \"b\"\ninertia_kgm2 = 5.0\n{extra_nodes}{elements}{rest}"
    )
}

const E_MA: &str =
    "[[train.element]]\nname = \"c\"\nfrom = \"motor\"\nto = \"a\"\nkind = \"coupling\"\n";
const E_AB: &str =
    "[[train.element]]\nname = \"s\"\nfrom = \"a\"\nto = \"b\"\nkind = \"shaft\"\nstiffness_nm_per_rad = 1e6\n";

#[test]
fn general_bad_trees_exit_2_naming_the_key() {
    let dir = std::env::temp_dir().join(format!("torsim-it-{}-general-bad", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let many: String = (0..17)
        .map(|i| format!("[[train.node]]\nname = \"x{i}\"\ninertia_kgm2 = 1.0\n"))
        .collect();
    let cases: Vec<(String, Vec<&str>)> = vec![
        // unknown node in `from` / `to`
        (
            tree_with("", &E_MA.replace("to = \"a\"", "to = \"q\""), E_AB),
            vec!["train.element.c.to", "\"q\"", "motor, a, b"],
        ),
        (
            tree_with("", E_MA, &E_AB.replace("from = \"a\"", "from = \"zz\"")),
            vec!["train.element.s.from", "\"zz\""],
        ),
        // a node with two parents
        (
            tree_with("", E_MA, &format!("{E_AB}{}", E_AB.replace("name = \"s\"", "name = \"s2\"").replace("from = \"a\"", "from = \"motor\""))),
            vec!["train.element.s2.to", "one parent", "\"s\""],
        ),
        // a loop: a <- b, b <- a, motor joined to nothing
        (
            tree_with(
                "",
                &E_MA.replace("from = \"motor\"", "from = \"b\""),
                E_AB,
            ),
            vec!["train.node", "loop"],
        ),
        // unreachable from the motor (never a `to`)
        (
            tree_with("", E_MA, ""),
            vec!["train.node.b", "not the `to` of any element"],
        ),
        // load shares not summing to 1
        (
            tree_with("", E_MA, E_AB).replace(
                "inertia_kgm2 = 5.0\n",
                "inertia_kgm2 = 5.0\nload_share = 0.7\n",
            ),
            vec!["train.node.load_share", "0.7", "summing to 1"],
        ),
        // a gear ratio <= 0
        (
            tree_with(
                "",
                E_MA,
                "[[train.element]]\nname = \"g\"\nfrom = \"a\"\nto = \"b\"\nkind = \"gear\"\nratio = -2.0\nmesh_stiffness_nm_per_rad = 1e9\n",
            ),
            vec!["train.element.g.ratio", "-2", "> 0"],
        ),
        // more nodes than the capacity
        (
            tree_with(&many, E_MA, E_AB),
            vec!["train.node", "20 nodes", "at most 16"],
        ),
        // mixing the shorthand and the general form
        (
            tree_with("", E_MA, E_AB) + "[coupling]\nrubber = \"linear\"\n",
            vec!["coupling", "mixing the paper shorthand"],
        ),
        (
            "[train]\nmotor_inertia_kgm2 = 100.0\n".to_string() + &tree_with("", E_MA, E_AB),
            vec!["train.motor_inertia_kgm2", "mixing"],
        ),
        // a key the kind does not take, a missing stiffness, an unknown kind
        (
            tree_with("", E_MA, &E_AB.replace("kind = \"shaft\"", "kind = \"shaft\"\nrubber = \"linear\"")),
            vec!["train.element.s.rubber", "kind = \"shaft\""],
        ),
        (
            tree_with("", E_MA, &E_AB.replace("stiffness_nm_per_rad = 1e6\n", "")),
            vec!["train.element.s.stiffness_nm_per_rad", "missing"],
        ),
        (
            tree_with("", E_MA, &E_AB.replace("kind = \"shaft\"", "kind = \"spring\"")),
            vec!["train.element.s.kind", "\"spring\""],
        ),
        // a ring on an unknown node, too many rings
        (
            tree_with("", E_MA, E_AB) + "[[absorber.ring]]\nname = \"r\"\nnode = \"nowhere\"\n",
            vec!["absorber.ring.r.node", "\"nowhere\""],
        ),
        (
            tree_with("", E_MA, E_AB)
                + &(0..5)
                    .map(|i| format!("[[absorber.ring]]\nname = \"r{i}\"\nnode = \"a\"\n"))
                    .collect::<String>(),
            vec!["absorber.ring", "5 rings", "at most 4"],
        ),
        // a design mode the train does not have
        (
            tree_with("", E_MA, E_AB) + "[[absorber.ring]]\nname = \"r\"\nnode = \"a\"\ndesign_mode = 3\n",
            vec!["absorber.ring.r.design_mode", "3", "1 to 2"],
        ),
    ];
    let keep = dir.join("keep.csv");
    for (i, (body, fragments)) in cases.iter().enumerate() {
        let path = dir.join(format!("tree{i:02}.toml"));
        std::fs::write(&path, body).unwrap();
        std::fs::write(&keep, "old").unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_torsim"))
            .args(["simulate", path.to_str().unwrap(), "--trace"])
            .arg(&keep)
            .output()
            .unwrap();
        assert_refused(&out, i, fragments);
        assert_eq!(
            std::fs::read_to_string(&keep).unwrap(),
            "old",
            "case {i}: nothing written"
        );
    }
}

#[test]
fn general_metric_catalog_matches_json_keys() {
    // The serde keys of the metric structs are the catalog's names, in order (one definition):
    // checked on a train with every kind of column (an element with an S-N curve and a
    // vibratory rating, a ring).
    let mut sc = Scenario::preset("general-gearbox-2casing").unwrap();
    for e in sc
        .train
        .element
        .iter_mut()
        .filter(|e| e.name == "hs_coupling")
    {
        e.vibratory_torque_nm = Some(500.0);
    }
    let t = sc.resolve().unwrap();
    let o = run(&t);
    let keys =
        |v: serde_json::Value| -> Vec<String> { v.as_object().unwrap().keys().cloned().collect() };
    let mut main: Vec<String> = torsim::metrics::catalog::main_keys(false)
        .map(String::from)
        .collect();
    main.sort();
    assert_eq!(keys(serde_json::to_value(o.metrics).unwrap()), main);
    let hs = t
        .elements
        .iter()
        .position(|e| e.name == "hs_coupling")
        .unwrap();
    use torsim::metrics::catalog::{Needs, ELEMENT, MAIN};
    let mut el: Vec<String> = ELEMENT
        .iter()
        .filter(|d| d.needs != Needs::Drive)
        .map(|d| d.key.to_string())
        .collect();
    el.sort();
    assert_eq!(keys(serde_json::to_value(o.elements[hs]).unwrap()), el);
    // A drive's steady range (a study's sample, `Range::apply`) adds the `Needs::Drive` keys.
    let mut od = o.clone();
    torsim::analysis::steady::Range {
        min_margin_pct: Some(1.0),
        crossings_in_range: 2,
        element_worst: vec![(1.0, 2.0); t.elements.len()],
    }
    .apply(&mut od);
    let mut el_all: Vec<String> = ELEMENT.iter().map(|d| d.key.to_string()).collect();
    el_all.sort();
    assert_eq!(keys(serde_json::to_value(od.elements[hs]).unwrap()), el_all);
    let mut main_drive: Vec<String> = MAIN
        .iter()
        .filter(|d| d.needs != Needs::Windings)
        .map(|d| d.key.to_string())
        .collect();
    main_drive.sort();
    assert_eq!(keys(serde_json::to_value(od.metrics).unwrap()), main_drive);
    let cols = torsim::metrics::catalog::columns(&t);
    // 15 main + 6 elements x 7 (torques, twists, steady torque) + hs_coupling's 2 S-N, its
    // largest cycle amplitude and 2 vibratory columns + the main coupling's largest cycle
    // amplitude + 1 ring.
    assert_eq!(cols.len(), 15 + 6 * 7 + 5 + 1 + 1);
    let c = cols
        .iter()
        .find(|c| c.name == "elem_hs_coupling_fatigue_damage")
        .unwrap();
    assert_eq!(
        c.value(&o),
        torsim::metrics::catalog::Value::Num(o.elements[hs].fatigue_damage)
    );
    assert!(cols
        .iter()
        .any(|c| c.name == "ring_motor_ring_max_deflection_deg"));
}

#[test]
fn general_mistuning_named_ring_equals_all_on_a_one_ring_train() {
    // On a train with one ring, detuning that ring by name must give the same map as the
    // common [absorber] scales (the same common random numbers, the same scales): an exact
    // check that `--rings` reaches the ring's own keys. A named ring that does not exist is
    // refused with the names it could be.
    use torsim::backend::CpuF64;
    use torsim::risk::mistuning::{run as map, Options};
    let s = Scenario::preset("general-gearbox-2casing").unwrap();
    let o = Options::grid((0.8, 1.2, 3), (0.5, 2.0, 2), 6).unwrap();
    let all = map(&s, &o, &CpuF64, &mut |_| {}).unwrap();
    let named = map(
        &s,
        &o.clone().with_rings("motor_ring"),
        &CpuF64,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(all.cells.len(), 6);
    for (a, b) in all.cells.iter().zip(&named.cells) {
        assert_eq!(a.coupling_torque, b.coupling_torque);
        assert_eq!(a.pp_deflection, b.pp_deflection);
    }
    assert_eq!(named.detuned_rings, "motor_ring");
    let err = map(&s, &o.with_rings("nope"), &CpuF64, &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("motor_ring"), "{err}");
}

#[test]
fn general_fleet_rows_name_a_general_train() {
    // A fleet row may name a general-train preset and override its entries by name; the
    // override reaches the element (a much stiffer diaphragm coupling moves the unit's peak),
    // the placement column names the rings, and a mistyped entry name is refused naming the
    // column.
    let dir = std::env::temp_dir().join(format!("torsim-it-{}-general-fleet", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("fleet.csv");
    std::fs::write(
        &csv,
        "unit_id,scenario,starts_per_year,years_in_service,coupling_rating_pct,samples,simulation.t_end_s,train.element.hs_coupling.stiffness_nm_per_rad\n\
         G1,general-gearbox-2casing,10,5,1000,8,16,\n\
         G2,general-gearbox-2casing,10,5,10,8,16,2.5e6\n",
    )
    .unwrap();
    let units = torsim::risk::fleet::read(&csv).unwrap();
    let g2 = units[1].scenario.resolve().unwrap();
    let hs = g2
        .elements
        .iter()
        .find(|e| e.name == "hs_coupling")
        .unwrap();
    assert_eq!(hs.stiffness_nm_per_rad, 2.5e6);
    let r = torsim::risk::fleet::run(&units, &torsim::backend::CpuF64, &mut |_| {}).unwrap();
    assert_eq!(r[0].unit_id, "G2");
    assert_eq!((r[0].p_exceed, r[1].p_exceed), (1.0, 0.0));
    assert_eq!(r[0].placement, "motor_ring");
    std::fs::write(
        &csv,
        "unit_id,scenario,coupling_rating_pct,train.element.nosuch.stiffness_nm_per_rad\nA,general-gearbox-2casing,150,1e6\n",
    )
    .unwrap();
    let err = torsim::risk::fleet::read(&csv).unwrap_err().to_string();
    assert!(
        err.contains("train.element.nosuch.stiffness_nm_per_rad"),
        "{err}"
    );
}

/// The specialised integrator (2-4 nodes written out, the paper's shapes with constant element
/// kinds and the Cramer solve of the two free rows) against the general loops on the same
/// trains: every metric of every element and ring within 1e-12 relative (rounding only: the
/// two solve the same Newton system in a different order). Covers every specialised shape: no
/// ring (2 nodes), one ring on the motor or on the compressor (3), the dual absorber linear
/// and non-linear (4), and a 3-node shape that is not the paper's (a third inertia in series).
#[test]
fn general_specialised_step_equals_general_loops() {
    use torsim::metrics::MetricsObserver;
    use torsim::solver::{integrate, integrate_any_tree};
    let motor_ring = std::fs::read_to_string("scenarios/paper-fig14.toml")
        .unwrap()
        .replace("placement = \"compressor\"", "placement = \"motor\"");
    assert!(motor_ring.contains("placement = \"motor\""), "{motor_ring}");
    let mut trains: Vec<Train> = ["paper-fig08", "paper-fig14", "paper-fig15", "paper-fig17"]
        .iter()
        .map(|n| Scenario::preset(n).unwrap().resolve().unwrap())
        .collect();
    trains.push(resolve(&motor_ring));
    trains.push(resolve(&chain(3, 50.0, 2.0e5)));
    for t in &trains {
        let p = SolverParams::<f64>::from_train(t);
        let metrics = |general: bool| {
            let mut obs = MetricsObserver::new(&p);
            let info = if general {
                integrate_any_tree(&p, &mut obs)
            } else {
                integrate(&p, &mut obs)
            };
            assert_eq!(info.status, Status::Ok, "{}", t.name);
            (info.steps, obs.finish(&info))
        };
        let ((steps_s, fast), (steps_g, general)) = (metrics(false), metrics(true));
        assert_eq!(steps_s, steps_g, "{}: steps", t.name);
        let as_outcome = |m: torsim::metrics::AllMetrics| Outcome {
            metrics: m.metrics,
            elements: m.elements,
            rings: m.rings,
            events: m.events,
            status: Status::Ok,
            steps: steps_s,
            rejected_steps: 0,
            newton_iters_max: 0,
            pullin_margin_s: None,
        };
        assert_same(
            &as_outcome(fast),
            &as_outcome(general),
            1e-12,
            &format!("{} specialised vs general", t.name),
        );
    }
}

/// `[limits.element.NAME]` / `[limits.ring.NAME]` naming nothing of the train: `study` exits 2
/// with one line naming the table and listing the train's names, and writes no output folder.
#[test]
fn general_limits_naming_an_unknown_entry_are_refused() {
    let dir = std::env::temp_dir().join(format!("torsim-it-{}-general-limits", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let base = std::fs::read_to_string("scenarios/general-gearbox-2casing.toml").unwrap();
    let cases = [
        (
            "[limits.element.nope]\npeak_torque_pct = 100.0\n",
            vec![
                "limits.element.nope",
                "an element of the train",
                "ls_coupling, ls_shaft, mesh, hs_coupling, lp_shaft, interstage",
            ],
        ),
        (
            "[limits.ring.nope]\ndeflection_deg = 1.0\n",
            vec!["limits.ring.nope", "a ring of the train (motor_ring)"],
        ),
    ];
    for (i, (extra, fragments)) in cases.iter().enumerate() {
        let path = dir.join(format!("limits{i}.toml"));
        std::fs::write(&path, format!("{base}\n{extra}")).unwrap();
        let out_dir = dir.join(format!("out{i}"));
        let out = Command::new(env!("CARGO_BIN_EXE_torsim"))
            .args(["study", path.to_str().unwrap(), "--samples", "4", "--out"])
            .arg(&out_dir)
            .output()
            .unwrap();
        assert_refused(&out, i, fragments);
        assert!(!out_dir.exists(), "case {i}: nothing written");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Case `i` of a bad-input table was refused: exit status 2 and one line of stderr holding
/// every fragment.
fn assert_refused(out: &std::process::Output, i: usize, fragments: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "case {i}: {err}");
    assert_eq!(err.trim().lines().count(), 1, "case {i}: one line: {err}");
    for f in fragments {
        assert!(err.contains(f), "case {i}: {f:?} not in {err}");
    }
}
