//! The train of a scenario: the paper shorthand or a general tree (SPEC.md section 8), resolved
//! into the tree-ordered [`Train`], with the ring designs of section 8.3.
//!
//! Decisions where SPEC.md is silent:
//! - Errors name an element, node or ring key as `train.element.NAME.KEY` (the same dotted
//!   form a study uses to vary it); a missing or duplicate name is named by its index.
//! - Nodes are stored in breadth-first order from the motor, children in the order their
//!   elements are written, so the flat arrays have every parent before its children.
//! - A shaft or gear takes `damping_nms_per_rad` or `dynamic_magnifier`, not both; a
//!   coupling's damping is its rubber law (its `[coupling]` keys).
//! - With no `load_share` on any node, the load acts on the last node of a chain; on a
//!   branched train that is ambiguous and refused. Shares must sum to 1 within 1e-9.
//! - The main coupling cannot carry its own `fatigue` table: its S-N curve is `[fatigue]`.
//! - A ring designed on a mode whose shape is (almost) zero at the design node is refused: the
//!   modal inertia normalised there is meaningless.

use super::check::{non_negative, positive, within};
use super::resolve;
use super::schema::*;
use crate::error::{invalid, Result};
use crate::model::absorber::{kelly_modal, AbsorberDesign};
use crate::model::params::{MAX_COUPLINGS, MAX_FATIGUE, MAX_RINGS, MAX_TRAIN_NODES};
use crate::model::{
    Element, ElementKind, Fatigue, LinearModel, Motor, Node, Placement, Ring, Simulation,
    StiffnessRule, Train,
};

/// Refuses a scenario that mixes the paper shorthand with the general form.
pub(super) fn check_form(s: &Scenario) -> Result<()> {
    let a = &s.absorber;
    if s.is_general() {
        let shorthand = [
            (
                "train.motor_inertia_kgm2",
                s.train.motor_inertia_kgm2.is_some(),
            ),
            (
                "train.compressor_inertia_kgm2",
                s.train.compressor_inertia_kgm2.is_some(),
            ),
            ("coupling", s.coupling.is_some()),
            ("absorber.placement", a.placement.is_some()),
            ("absorber.mass_ratio", a.mass_ratio.is_some()),
            (
                "absorber.design_rubber_stiffness_nm_per_rad",
                a.design_rubber_stiffness_nm_per_rad.is_some(),
            ),
            ("absorber.inertia_kgm2", a.inertia_kgm2.is_some()),
            (
                "absorber.stiffness_nm_per_rad",
                a.stiffness_nm_per_rad.is_some(),
            ),
            (
                "absorber.damping_nms_per_rad",
                a.damping_nms_per_rad.is_some(),
            ),
            ("absorber.motor", a.motor.is_some()),
            ("absorber.compressor", a.compressor.is_some()),
        ];
        if let Some((k, _)) = shorthand.iter().find(|(_, given)| *given) {
            return Err(invalid(
                k,
                "given",
                "left out of a general train ([[train.node]]): mixing the paper shorthand and the general form is not allowed (write the coupling as a [[train.element]] of kind \"coupling\" and the rings as [[absorber.ring]])",
            ));
        }
    } else {
        for (k, given) in [
            ("train.element", !s.train.element.is_empty()),
            ("absorber.ring", !s.absorber.ring.is_empty()),
            ("train.main_coupling", s.train.main_coupling.is_some()),
        ] {
            if given {
                return Err(invalid(
                    k,
                    "given",
                    "only in a general train with [[train.node]] entries (the paper shorthand has one coupling and places its rings with absorber.placement)",
                ));
            }
        }
    }
    Ok(())
}

/// Fills a coupling element's `[coupling]` keys that were left out with the `[coupling]`
/// defaults, so the serialised scenario carries every nominal value; but for
/// `damping_floor_hz`, whose default depends on the motor model (1 Hz on torque curves, the
/// element's own mode with windings: `resolve::mode_floors`), so left out it stays out.
pub(super) fn fill_coupling_defaults(e: &mut ElementSpec) {
    let c = coupling_spec(e);
    e.gear_stiffness_nm_per_rad = Some(c.gear_stiffness_nm_per_rad);
    e.gear_damping_nms_per_rad = Some(c.gear_damping_nms_per_rad);
    e.rubber = Some(c.rubber);
    e.rubber_stiffness_nm_per_rad = Some(c.rubber_stiffness_nm_per_rad);
    e.linearised_stiffness_nm_per_rad = Some(c.linearised_stiffness_nm_per_rad);
    e.rubber_stiffness_scale = Some(c.rubber_stiffness_scale);
    e.dynamic_magnifier = Some(c.dynamic_magnifier);
}

/// A coupling element's keys as a `[coupling]` table, each one not given at its
/// [`CouplingSpec::default`] value.
fn coupling_spec(e: &ElementSpec) -> CouplingSpec {
    let d = CouplingSpec::default();
    CouplingSpec {
        gear_stiffness_nm_per_rad: e
            .gear_stiffness_nm_per_rad
            .unwrap_or(d.gear_stiffness_nm_per_rad),
        gear_damping_nms_per_rad: e
            .gear_damping_nms_per_rad
            .clone()
            .unwrap_or(d.gear_damping_nms_per_rad),
        rubber: e.rubber.clone().unwrap_or(d.rubber),
        rubber_curve: e.rubber_curve.clone().or(d.rubber_curve),
        rubber_stiffness_nm_per_rad: e
            .rubber_stiffness_nm_per_rad
            .unwrap_or(d.rubber_stiffness_nm_per_rad),
        linearised_stiffness_nm_per_rad: e
            .linearised_stiffness_nm_per_rad
            .unwrap_or(d.linearised_stiffness_nm_per_rad),
        rubber_stiffness_scale: e.rubber_stiffness_scale.unwrap_or(d.rubber_stiffness_scale),
        dynamic_magnifier: e.dynamic_magnifier.unwrap_or(d.dynamic_magnifier),
        damping_floor_hz: e.damping_floor_hz.unwrap_or(d.damping_floor_hz),
        nominal_torque_nm: e.nominal_torque_nm,
        max_torque_nm: e.max_torque_nm,
        vibratory_torque_nm: e.vibratory_torque_nm,
        overload_torque_nm: e.overload_torque_nm,
        service_factor: e.service_factor,
    }
}

/// The train of `s` (shorthand or general), with its rings.
pub(super) fn train(
    s: &Scenario,
    motor: Motor,
    simulation: Simulation,
    fatigue: Fatigue,
) -> Result<Train> {
    let beta = non_negative(
        "train.stiffness_proportional_damping_s",
        s.train.stiffness_proportional_damping_s.unwrap_or(0.0),
    )?;
    let mut t = Train {
        name: s.name.clone(),
        motor,
        nodes: vec![],
        elements: vec![],
        rings: vec![],
        main_coupling: 0,
        stiffness_proportional_damping_s: beta,
        placement: None,
        simulation,
        fatigue,
        drive: None,
    };
    if s.is_general() {
        general(s, &mut t)?;
    } else {
        shorthand(s, &mut t)?;
    }
    Ok(t)
}

/// Section 7's two-inertia train as nodes `motor`, `compressor`, element `coupling`, rings
/// `motor_ring`, `compressor_ring` (SPEC.md section 8.1).
fn shorthand(s: &Scenario, t: &mut Train) -> Result<()> {
    let (d1, d2) = SHORTHAND_INERTIA_KGM2;
    let j1 = positive(
        "train.motor_inertia_kgm2",
        s.train.motor_inertia_kgm2.unwrap_or(d1),
    )?;
    let j2 = positive(
        "train.compressor_inertia_kgm2",
        s.train.compressor_inertia_kgm2.unwrap_or(d2),
    )?;
    let default_coupling = CouplingSpec::default();
    let spec = s.coupling.as_ref().unwrap_or(&default_coupling);
    let c = resolve::coupling("coupling", spec)?;
    let ratings = resolve::ratings("coupling", &spec.ratings_spec())?;
    let floor = c.damping_floor_hz;
    t.nodes = vec![
        node("motor", j1, 0.0, 1.0, None),
        node("compressor", j2, 1.0, 1.0, Some(0)),
    ];
    t.elements = vec![Element {
        name: "coupling".into(),
        from: 0,
        to: 1,
        stiffness_nm_per_rad: c.equivalent_stiffness(),
        kind: ElementKind::Coupling(c),
        damping_nms_per_rad: 0.0,
        dynamic_magnifier: None,
        damping_floor_hz: floor,
        fatigue: None,
        ratings,
    }];
    let a = &s.absorber;
    let placement = a.placement.unwrap_or(Placement::None);
    t.placement = Some(placement);
    let mu = within(
        "absorber.mass_ratio",
        a.mass_ratio.unwrap_or(SHORTHAND_ABSORBER.0),
        0.0,
        1.0,
        true,
        false,
    )?;
    let k_design = positive(
        "absorber.design_rubber_stiffness_nm_per_rad",
        a.design_rubber_stiffness_nm_per_rad
            .unwrap_or(SHORTHAND_ABSORBER.1),
    )?;
    let common = common_scales(a)?;
    let overrides = Overrides {
        inertia: a
            .inertia_kgm2
            .map(|v| positive("absorber.inertia_kgm2", v))
            .transpose()?,
        stiffness: a
            .stiffness_nm_per_rad
            .map(|v| positive("absorber.stiffness_nm_per_rad", v))
            .transpose()?,
        damping: a
            .damping_nms_per_rad
            .map(|v| non_negative("absorber.damping_nms_per_rad", v))
            .transpose()?,
    };
    let default_scales = RingScales::default();
    let on = placement.rings();
    for (i, (name, key, scales)) in [
        ("motor_ring", "absorber.motor", &a.motor),
        ("compressor_ring", "absorber.compressor", &a.compressor),
    ]
    .into_iter()
    .enumerate()
    {
        // Scales are checked whether or not their ring is fitted.
        let r = scales.as_ref().unwrap_or(&default_scales);
        let own = [
            positive(&format!("{key}.stiffness_scale"), r.stiffness_scale)?,
            positive(&format!("{key}.inertia_scale"), r.inertia_scale)?,
            non_negative(&format!("{key}.damping_scale"), r.damping_scale)?,
        ];
        if !on[i] {
            continue;
        }
        let design = design_ring(t, "absorber", 1, 0, Some(k_design), mu, a.stiffness_rule)?;
        let ring = fit_ring(t, name, i, design, &overrides, common, own);
        t.rings.push(ring);
    }
    Ok(())
}

fn node(name: &str, j: f64, share: f64, ratio: f64, parent: Option<usize>) -> Node {
    Node {
        name: name.into(),
        inertia_kgm2: j,
        load_share: share,
        speed_ratio: ratio,
        parent,
    }
}

/// `[absorber]`'s common detuning scales `[stiffness, inertia, damping]`.
fn common_scales(a: &AbsorberSpec) -> Result<[f64; 3]> {
    Ok([
        positive("absorber.stiffness_scale", a.stiffness_scale)?,
        positive("absorber.inertia_scale", a.inertia_scale)?,
        non_negative("absorber.damping_scale", a.damping_scale)?,
    ])
}

/// A ring's explicit physical overrides.
struct Overrides {
    inertia: Option<f64>,
    stiffness: Option<f64>,
    damping: Option<f64>,
}

/// Kelly's design (referred) of a ring on node `host`: mode `mode` of the bare linearised train
/// (main rubber stiffness `k_rubber` if given), normalised to unit amplitude at `design_node`.
#[allow(clippy::too_many_arguments)]
fn design_ring(
    t: &Train,
    key: &str,
    mode: i64,
    design_node: usize,
    k_rubber: Option<f64>,
    mu: f64,
    rule: StiffnessRule,
) -> Result<AbsorberDesign> {
    let lm = LinearModel::design_train(t, k_rubber);
    let eig = lm.eigen()?;
    let n_flex = eig.frequencies_hz.len() - 1;
    if mode < 1 || mode as usize > n_flex {
        return Err(invalid(
            &format!("{key}.design_mode"),
            mode,
            &format!("a flexible mode of the train, 1 to {n_flex}"),
        ));
    }
    let phi = &eig.shapes[mode as usize];
    let at = phi[design_node];
    if at.abs() < 1e-6 {
        return Err(invalid(
            &format!("{key}.design_node"),
            format!("\"{}\"", t.nodes[design_node].name),
            &format!("a node where mode {mode} moves (its shape there is {at:.2e} of its largest amplitude)"),
        ));
    }
    let shape: Vec<f64> = phi.iter().map(|x| x / at).collect();
    let j_m = lm.modal_inertia(&shape);
    let k_m = lm.modal_stiffness(&shape);
    Ok(kelly_modal(j_m, k_m, mu, rule))
}

/// The fitted physical ring: design referred to the host's shaft, explicit overrides
/// (physical; an inertia or stiffness override without a damping keeps the design damping
/// ratio), then the common and own detuning scales.
fn fit_ring(
    t: &Train,
    name: &str,
    host: usize,
    d: AbsorberDesign,
    o: &Overrides,
    common: [f64; 3],
    own: [f64; 3],
) -> Ring {
    let n2 = t.nodes[host].speed_ratio.powi(2);
    let j = o.inertia.unwrap_or(d.inertia_kgm2 / n2);
    let k = o.stiffness.unwrap_or(d.stiffness_nm_per_rad / n2);
    let c = match o.damping {
        Some(c) => c,
        None if o.inertia.is_some() || o.stiffness.is_some() => 2.0 * d.zeta * (k * j).sqrt(),
        None => d.damping_nms_per_rad / n2,
    };
    Ring {
        name: name.into(),
        node: host,
        inertia_kgm2: j * common[1] * own[1],
        stiffness_nm_per_rad: k * common[0] * own[0],
        damping_nms_per_rad: c * common[2] * own[2],
        design: Some(d),
    }
}

/// A general tree of `[[train.node]]` and `[[train.element]]`, and its `[[absorber.ring]]`s.
fn general(s: &Scenario, t: &mut Train) -> Result<()> {
    let nodes = &s.train.node;
    let elements = &s.train.element;
    if nodes.len() > MAX_TRAIN_NODES {
        return Err(invalid(
            "train.node",
            format!("{} nodes", nodes.len()),
            &format!("at most {MAX_TRAIN_NODES} nodes"),
        ));
    }
    let names = unique_names("train.node", nodes.iter().map(|n| n.name.as_str()))?;
    unique_names("train.element", elements.iter().map(|e| e.name.as_str()))?;
    let find = |key: String, name: &str| -> Result<usize> {
        names.iter().position(|n| *n == name).ok_or_else(|| {
            invalid(
                &key,
                format!("\"{name}\""),
                &format!("the name of a [[train.node]] ({})", names.join(", ")),
            )
        })
    };
    // Topology: every node but the motor is the `to` of exactly one element.
    let mut parent_el: Vec<Option<usize>> = vec![None; nodes.len()];
    let mut ends = vec![];
    for (e, el) in elements.iter().enumerate() {
        let k = format!("train.element.{}", el.name);
        let from = find(format!("{k}.from"), &el.from)?;
        let to = find(format!("{k}.to"), &el.to)?;
        if to == 0 {
            return Err(invalid(
                &format!("{k}.to"),
                format!("\"{}\"", el.to),
                "a node other than the motor (the first [[train.node]] is the root of the tree)",
            ));
        }
        if from == to {
            return Err(invalid(
                &format!("{k}.to"),
                format!("\"{}\"", el.to),
                "a node other than `from`",
            ));
        }
        if let Some(other) = parent_el[to] {
            return Err(invalid(
                &format!("{k}.to"),
                format!("\"{}\"", el.to),
                &format!(
                    "a node with one parent: \"{}\" is already the `to` of element \"{}\" (a node with two parents closes a loop)",
                    el.to, elements[other].name
                ),
            ));
        }
        parent_el[to] = Some(e);
        ends.push((from, to));
    }
    for (i, p) in parent_el.iter().enumerate().skip(1) {
        if p.is_none() {
            return Err(invalid(
                &format!("train.node.{}", names[i]),
                "not the `to` of any element",
                "a node reachable from the motor: every node but the first must be the `to` of one [[train.element]]",
            ));
        }
    }
    // Breadth-first order from the motor; a node never reached sits on a loop.
    let mut order = vec![0usize];
    let mut head = 0;
    while head < order.len() {
        let u = order[head];
        head += 1;
        for &(f, to) in &ends {
            if f == u && !order.contains(&to) {
                order.push(to);
            }
        }
    }
    if order.len() < nodes.len() {
        let lost = (0..nodes.len()).find(|i| !order.contains(i)).unwrap_or(0);
        return Err(invalid(
            &format!("train.node.{}", names[lost]),
            "on a loop",
            "a tree: following the elements from the motor must reach every node (the elements into this node form a loop)",
        ));
    }
    let pos = |i: usize| order.iter().position(|&o| o == i).unwrap_or(0);
    // Nodes in tree order, with their speed ratios.
    let mut ratio = vec![1.0; nodes.len()];
    for &i in order.iter().skip(1) {
        let e = parent_el[i].unwrap_or(0);
        let el = &elements[e];
        let (from, _) = ends[e];
        let r = if el.kind == "gear" {
            let k = format!("train.element.{}.ratio", el.name);
            let r = el.ratio.ok_or_else(|| {
                invalid(
                    &k,
                    "missing",
                    "the gear's speed ratio (speed of `to` / speed of `from`) > 0",
                )
            })?;
            positive(&k, r)?
        } else {
            1.0
        };
        ratio[i] = ratio[from] * r;
    }
    for &i in &order {
        let n = &nodes[i];
        let k = format!("train.node.{}", n.name);
        t.nodes.push(Node {
            name: n.name.clone(),
            inertia_kgm2: positive(&format!("{k}.inertia_kgm2"), n.inertia_kgm2)?,
            load_share: non_negative(&format!("{k}.load_share"), n.load_share)?,
            speed_ratio: ratio[i],
            parent: parent_el[i].map(|e| pos(ends[e].0)),
        });
    }
    loads(t)?;
    // Elements in the order of their child nodes.
    let mut n_couplings = 0;
    for &i in order.iter().skip(1) {
        let e = parent_el[i].unwrap_or(0);
        let el = element(&elements[e], pos(ends[e].0), pos(i))?;
        if el.coupling().is_some() {
            n_couplings += 1;
        }
        t.elements.push(el);
    }
    if n_couplings > MAX_COUPLINGS {
        return Err(invalid(
            "train.element",
            format!("{n_couplings} couplings"),
            &format!("at most {MAX_COUPLINGS} elements of kind \"coupling\""),
        ));
    }
    // The main coupling.
    t.main_coupling = match &s.train.main_coupling {
        Some(name) => t
            .elements
            .iter()
            .position(|e| e.name == *name)
            .ok_or_else(|| {
                invalid(
                    "train.main_coupling",
                    format!("\"{name}\""),
                    "the name of a [[train.element]]",
                )
            })?,
        None => {
            let first = elements
                .iter()
                .find(|e| e.kind == "coupling")
                .or(elements.first())
                .map(|e| e.name.clone())
                .unwrap_or_default();
            t.elements.iter().position(|e| e.name == first).unwrap_or(0)
        }
    };
    if t.elements.is_empty() {
        return Err(invalid(
            "train.element",
            "none",
            "at least one [[train.element]] (a train of one inertia has no torsion)",
        ));
    }
    if t.elements[t.main_coupling].fatigue.is_some() {
        return Err(invalid(
            &format!("train.element.{}.fatigue", t.elements[t.main_coupling].name),
            "given",
            "left out on the main coupling (its S-N curve is [fatigue])",
        ));
    }
    // Rainflow slots besides the main coupling's: an S-N curve or a vibratory rating.
    let n_rainflow = t
        .elements
        .iter()
        .enumerate()
        .filter(|(e, el)| {
            *e != t.main_coupling
                && (el.fatigue.is_some() || el.ratings.vibratory_torque_nm.is_some())
        })
        .count();
    if n_rainflow + 1 > MAX_FATIGUE {
        return Err(invalid(
            "train.element",
            format!("{n_rainflow} elements with a fatigue table or a vibratory_torque_nm"),
            &format!("at most {} besides the main coupling", MAX_FATIGUE - 1),
        ));
    }
    rings(s, t)
}

fn unique_names<'a>(key: &str, names: impl Iterator<Item = &'a str>) -> Result<Vec<&'a str>> {
    let mut seen: Vec<&str> = vec![];
    for (i, n) in names.enumerate() {
        let valid = !n.is_empty() && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !valid {
            return Err(invalid(
                &format!("{key}[{i}].name"),
                format!("\"{n}\""),
                "a non-empty name of ASCII letters, digits and '_' (it becomes part of keys and column names)",
            ));
        }
        if seen.contains(&n) {
            return Err(invalid(
                &format!("{key}[{i}].name"),
                format!("\"{n}\""),
                "a name used once",
            ));
        }
        seen.push(n);
    }
    Ok(seen)
}

/// Load shares: given ones sum to 1; none given puts the load on the end of a chain.
fn loads(t: &mut Train) -> Result<()> {
    let total: f64 = t.nodes.iter().map(|n| n.load_share).sum();
    if total == 0.0 {
        let n = t.nodes.len();
        let branched = (0..n).any(|p| t.nodes.iter().filter(|c| c.parent == Some(p)).count() > 1);
        if branched {
            return Err(invalid(
                "train.node.load_share",
                "none given",
                "load_share on the loaded nodes (summing to 1): the train branches, so the node farthest from the motor is ambiguous",
            ));
        }
        t.nodes[n - 1].load_share = 1.0;
        return Ok(());
    }
    if (total - 1.0).abs() > 1e-9 {
        return Err(invalid(
            "train.node.load_share",
            format!("shares summing to {total}"),
            "shares summing to 1",
        ));
    }
    Ok(())
}

/// Checks that keys not taken by an element's kind are absent.
fn refuse(k: &str, kind: &str, keys: &[(&str, bool)]) -> Result<()> {
    if let Some((key, _)) = keys.iter().find(|(_, given)| *given) {
        return Err(invalid(
            &format!("{k}.{key}"),
            "given",
            &format!("left out for kind = \"{kind}\""),
        ));
    }
    Ok(())
}

/// One element, with its nodes already in tree order.
fn element(el: &ElementSpec, from: usize, to: usize) -> Result<Element> {
    let k = format!("train.element.{}", el.name);
    let coupling_keys = [
        (
            "gear_stiffness_nm_per_rad",
            el.gear_stiffness_nm_per_rad.is_some(),
        ),
        (
            "gear_damping_nms_per_rad",
            el.gear_damping_nms_per_rad.is_some(),
        ),
        ("rubber", el.rubber.is_some()),
        ("rubber_curve", el.rubber_curve.is_some()),
        (
            "rubber_stiffness_nm_per_rad",
            el.rubber_stiffness_nm_per_rad.is_some(),
        ),
        (
            "linearised_stiffness_nm_per_rad",
            el.linearised_stiffness_nm_per_rad.is_some(),
        ),
        (
            "rubber_stiffness_scale",
            el.rubber_stiffness_scale.is_some(),
        ),
    ];
    let floor = positive(
        &format!("{k}.damping_floor_hz"),
        el.damping_floor_hz.unwrap_or(1.0),
    )?;
    let fatigue = el
        .fatigue
        .as_ref()
        .map(|f| resolve::fatigue(&format!("{k}.fatigue"), f))
        .transpose()?;
    let linear_damping = |k: &str| -> Result<(f64, Option<f64>)> {
        match (el.damping_nms_per_rad, el.dynamic_magnifier) {
            (Some(_), Some(_)) => Err(invalid(
                &format!("{k}.dynamic_magnifier"),
                "given with damping_nms_per_rad",
                "one of damping_nms_per_rad or dynamic_magnifier",
            )),
            (Some(c), None) => Ok((non_negative(&format!("{k}.damping_nms_per_rad"), c)?, None)),
            (None, Some(m)) => Ok((0.0, Some(positive(&format!("{k}.dynamic_magnifier"), m)?))),
            (None, None) => Ok((0.0, None)),
        }
    };
    let (kind, stiffness, damping, magnifier) = match el.kind.as_str() {
        "shaft" => {
            refuse(&k, "shaft", &coupling_keys)?;
            refuse(
                &k,
                "shaft",
                &[
                    ("ratio", el.ratio.is_some()),
                    (
                        "mesh_stiffness_nm_per_rad",
                        el.mesh_stiffness_nm_per_rad.is_some(),
                    ),
                ],
            )?;
            let sk = format!("{k}.stiffness_nm_per_rad");
            let kv = el.stiffness_nm_per_rad.ok_or_else(|| {
                invalid(
                    &sk,
                    "missing",
                    "the shaft's torsional stiffness [N m/rad] > 0",
                )
            })?;
            let (c, m) = linear_damping(&k)?;
            (ElementKind::Shaft, positive(&sk, kv)?, c, m)
        }
        "gear" => {
            refuse(&k, "gear", &coupling_keys)?;
            refuse(
                &k,
                "gear",
                &[("stiffness_nm_per_rad", el.stiffness_nm_per_rad.is_some())],
            )?;
            let mk = format!("{k}.mesh_stiffness_nm_per_rad");
            let kv = el.mesh_stiffness_nm_per_rad.ok_or_else(|| {
                invalid(
                    &mk,
                    "missing",
                    "the mesh stiffness referred to the `from` shaft [N m/rad] > 0",
                )
            })?;
            let (c, m) = linear_damping(&k)?;
            let ratio = positive(&format!("{k}.ratio"), el.ratio.unwrap_or(f64::NAN))?;
            (ElementKind::Gear { ratio }, positive(&mk, kv)?, c, m)
        }
        "coupling" => {
            refuse(
                &k,
                "coupling",
                &[
                    ("stiffness_nm_per_rad", el.stiffness_nm_per_rad.is_some()),
                    ("ratio", el.ratio.is_some()),
                    (
                        "mesh_stiffness_nm_per_rad",
                        el.mesh_stiffness_nm_per_rad.is_some(),
                    ),
                    ("damping_nms_per_rad", el.damping_nms_per_rad.is_some()),
                ],
            )?;
            let spec = coupling_spec(el);
            let c = resolve::coupling(&k, &spec)?;
            let kl = c.equivalent_stiffness();
            (ElementKind::Coupling(c), kl, 0.0, None)
        }
        other => {
            return Err(invalid(
                &format!("{k}.kind"),
                format!("\"{other}\""),
                "\"shaft\", \"gear\" or \"coupling\"",
            ))
        }
    };
    Ok(Element {
        name: el.name.clone(),
        from,
        to,
        kind,
        stiffness_nm_per_rad: stiffness,
        damping_nms_per_rad: damping,
        dynamic_magnifier: magnifier,
        damping_floor_hz: floor,
        fatigue,
        ratings: resolve::ratings(&k, &el.ratings_spec())?,
    })
}

/// `[[absorber.ring]]` of a general train (SPEC.md section 8.3).
fn rings(s: &Scenario, t: &mut Train) -> Result<()> {
    let specs = &s.absorber.ring;
    if specs.len() > MAX_RINGS {
        return Err(invalid(
            "absorber.ring",
            format!("{} rings", specs.len()),
            &format!("at most {MAX_RINGS} rings"),
        ));
    }
    unique_names("absorber.ring", specs.iter().map(|r| r.name.as_str()))?;
    let common = common_scales(&s.absorber)?;
    let node_names: Vec<String> = t.nodes.iter().map(|n| n.name.clone()).collect();
    let find = |key: &str, name: &str| -> Result<usize> {
        node_names.iter().position(|n| n == name).ok_or_else(|| {
            invalid(
                key,
                format!("\"{name}\""),
                &format!("the name of a [[train.node]] ({})", node_names.join(", ")),
            )
        })
    };
    for r in specs {
        let k = format!("absorber.ring.{}", r.name);
        let host = find(&format!("{k}.node"), &r.node)?;
        let design_node = match r.design_node.as_deref() {
            None => 0,
            Some("host") => host,
            Some(n) => find(&format!("{k}.design_node"), n)?,
        };
        let mu = within(
            &format!("{k}.mass_ratio"),
            r.mass_ratio,
            0.0,
            1.0,
            true,
            false,
        )?;
        let k_rubber = r
            .design_rubber_stiffness_nm_per_rad
            .map(|v| positive(&format!("{k}.design_rubber_stiffness_nm_per_rad"), v))
            .transpose()?;
        if k_rubber.is_some() && t.main_coupling().is_none() {
            return Err(invalid(
                &format!("{k}.design_rubber_stiffness_nm_per_rad"),
                "given",
                "left out when the main element is not a coupling",
            ));
        }
        let design = design_ring(
            t,
            &k,
            r.design_mode,
            design_node,
            k_rubber,
            mu,
            s.absorber.stiffness_rule,
        )?;
        let overrides = Overrides {
            inertia: r
                .inertia_kgm2
                .map(|v| positive(&format!("{k}.inertia_kgm2"), v))
                .transpose()?,
            stiffness: r
                .stiffness_nm_per_rad
                .map(|v| positive(&format!("{k}.stiffness_nm_per_rad"), v))
                .transpose()?,
            damping: r
                .damping_nms_per_rad
                .map(|v| non_negative(&format!("{k}.damping_nms_per_rad"), v))
                .transpose()?,
        };
        let own = [
            positive(&format!("{k}.stiffness_scale"), r.stiffness_scale)?,
            positive(&format!("{k}.inertia_scale"), r.inertia_scale)?,
            non_negative(&format!("{k}.damping_scale"), r.damping_scale)?,
        ];
        let ring = fit_ring(t, &r.name, host, design, &overrides, common, own);
        t.rings.push(ring);
    }
    Ok(())
}
