//! The programmatic face of torsim shared by the CLI's `--json` output and the Python package
//! (`python/`): scenario loading from a preset, a file, TOML text or JSON, and the one-start-up
//! and linear results as JSON values. Both front ends are thin over these functions, so a
//! number printed by `torsim simulate --json` is the number `torsim.simulate` returns.

use crate::analysis::{modes, separation_check, LinearModel, Modes};
use crate::engine::Outcome;
use crate::error::{Error, Result};
use crate::model::{AbsorberDesign, SolverParams, Train};
use crate::scenario::{Scenario, PRESETS};
use serde_json::{json, Value};
use std::path::Path;

/// Loads a preset by name, or a scenario file by path.
pub fn load_scenario(arg: &str) -> Result<Scenario> {
    if PRESETS.iter().any(|(n, _)| *n == arg) {
        return Scenario::preset(arg);
    }
    let path = Path::new(arg);
    if !path.exists() {
        return Err(Error::UnknownScenario(arg.to_string()));
    }
    if path.is_dir() {
        return Err(Error::BadInput(format!(
            "{arg} is a folder, not a scenario: give a preset name (see `torsim scenarios`) or a scenario TOML file"
        )));
    }
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: arg.to_string(),
        cause: source,
    })?;
    Scenario::from_toml_str(&text, arg)
}

/// A scenario from any of the forms the Python package takes: a preset name, a path to a
/// scenario file, or the TOML text itself (anything with a newline or an `=`, named
/// `<string>` in messages).
pub fn scenario_from_any(arg: &str) -> Result<Scenario> {
    let looks_like_toml = arg.contains('\n') || arg.contains('=');
    if looks_like_toml && !Path::new(arg).exists() {
        return Scenario::from_toml_str(arg, "<string>");
    }
    load_scenario(arg)
}

/// A scenario from its JSON form (the Python package's `dict`, serialised), checked exactly
/// as a TOML file is (the same keys, types and ranges).
pub fn scenario_from_json(text: &str) -> Result<Scenario> {
    let bad = |m: String| Error::Parse {
        origin: "<dict>".into(),
        message: m,
    };
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
    let t = toml::Value::try_from(v).map_err(|e| {
        bad(format!(
            "{e} (a TOML value: no None, lists of one type, tables keyed by strings)"
        ))
    })?;
    let text = toml::to_string(&t).map_err(|e| bad(e.to_string()))?;
    Scenario::from_toml_str(&text, "<dict>")
}

/// A scenario as JSON text in the form [`scenario_from_json`] reads back: the TOML form's
/// tables and values (absent optional keys left out, not `null`).
pub fn scenario_json(s: &Scenario) -> Result<String> {
    let t =
        toml::Value::try_from(s).map_err(|e| Error::Numerical(format!("scenario to TOML: {e}")))?;
    serde_json::to_string(&t).map_err(|e| Error::Numerical(e.to_string()))
}

/// The built-in presets, `(name, description)`.
pub fn presets() -> Result<Vec<(String, String)>> {
    PRESETS
        .iter()
        .map(|(n, _)| Scenario::preset(n).map(|s| (n.to_string(), s.description)))
        .collect()
}

/// One start-up's result: `scenario`, `metrics` (SPEC.md section 5, main coupling),
/// `elements` and `rings` by name (section 8.4), `status`, and `solver` (step control, steps,
/// rejected steps, Newton iterations). `torsim simulate --json` prints it.
pub fn outcome_json(t: &Train, out: &Outcome) -> Value {
    let sim = &t.simulation;
    let solver = json!({
        "step_control": if sim.adaptive { "adaptive" } else { "fixed" },
        "dt_s": sim.dt_s,
        "steps": out.steps,
        "rejected_steps": out.rejected_steps,
        "newton_iters_max": out.newton_iters_max,
    });
    let (elements, rings) = out.by_name(t);
    let mut v = json!({
        "scenario": t.name,
        "metrics": out.metrics,
        "elements": elements,
        "rings": rings,
        "status": out.status,
        "solver": solver,
    });
    if let Some(w) = t.motor.windings.as_ref().filter(|w| !w.events.is_empty()) {
        // SPEC.md 9.5: per event, each element's peak torque in the event's window.
        let events: serde_json::Map<String, Value> = w
            .events
            .iter()
            .zip(&out.events)
            .map(|(e, per)| {
                let els: serde_json::Map<String, Value> = t
                    .elements
                    .iter()
                    .zip(per)
                    .map(|(el, &nm)| (el.name.clone(), json!({ "max_torque_nm": nm })))
                    .collect();
                // The kind and its own values (`kind`, `retained`, ...), then the window.
                let mut ev = json!(e.kind);
                ev["t_s"] = json!(e.t_s);
                ev["end_s"] = json!(e.end_s());
                ev["window_end_s"] = json!(e.window_end_s());
                ev["elements"] = Value::Object(els);
                (e.name.clone(), ev)
            })
            .collect();
        v["events"] = Value::Object(events);
    }
    v
}

/// One start-up of `t` on the CPU f64 reference, as [`outcome_json`].
pub fn simulate_json(t: &Train) -> Value {
    let out = crate::engine::simulate(&SolverParams::<f64>::from_train(t));
    outcome_json(t, &out)
}

/// One start-up of `t` with its time history every `every`-th step (and the last), as
/// [`outcome_json`] and the history's columns and rows (`torsim simulate --trace`'s CSV
/// columns, output units, NaN where a column does not apply).
pub fn trace(t: &Train, every: u64) -> (Value, Vec<String>, Vec<Vec<f64>>) {
    let (out, rec) = crate::report::paper::simulate_traced(t, every.max(1));
    (outcome_json(t, &out), rec.columns, rec.rows)
}

fn design_json(d: &AbsorberDesign) -> Value {
    json!({
        "inertia_kgm2": d.inertia_kgm2,
        "stiffness_nm_per_rad": d.stiffness_nm_per_rad,
        "damping_nms_per_rad": d.damping_nms_per_rad,
        "q": d.q,
        "zeta": d.zeta,
        "mass_ratio": d.mass_ratio,
        "design_modal_inertia_kgm2": d.modal_inertia_kgm2,
        "design_modal_stiffness_nm_per_rad": d.modal_stiffness_nm_per_rad,
        "design_frequency_hz": d.design_frequency_hz,
        "stiffness_rule": d.stiffness_rule,
    })
}

/// The interference crossing speed [p.u.] of each mode of `m` (none for the rigid mode 0).
pub fn crossing_speeds(t: &Train, m: &Modes) -> Vec<Option<f64>> {
    m.natural_frequencies_hz
        .iter()
        .enumerate()
        .map(|(i, &f)| if i == 0 { None } else { t.crossing_speed_pu(f) })
        .collect()
}

/// The drive of `t` and its Campbell diagram (`torsim campbell`, `torsim.campbell`); a train
/// without `[drive]` is refused by name.
pub fn campbell(t: &Train) -> Result<(&crate::model::drive::Drive, crate::analysis::Campbell)> {
    let d = t.drive.as_ref().ok_or_else(|| {
        crate::error::invalid("drive", "absent", "a [drive] section (campbell reads it)")
    })?;
    Ok((d, crate::analysis::campbell(t, d)?))
}

/// `torsim campbell --json`: the scenario's name, its resolved drive and the diagram.
pub fn campbell_json(
    t: &Train,
    d: &crate::model::drive::Drive,
    c: &crate::analysis::Campbell,
) -> Value {
    json!({ "scenario": t.name, "drive": d, "campbell": c })
}

/// The drive of `t` and its steady vibratory response at `points` speeds over the operating
/// range (`torsim vibratory`, `torsim.vibratory`); a train without `[drive]` is refused by
/// name.
pub fn vibratory(
    t: &Train,
    points: usize,
) -> Result<(&crate::model::drive::Drive, crate::analysis::Steady)> {
    let d = t.drive.as_ref().ok_or_else(|| {
        crate::error::invalid("drive", "absent", "a [drive] section (vibratory reads it)")
    })?;
    Ok((d, crate::analysis::steady(t, d, points)?))
}

/// `torsim vibratory --json`: the scenario's name, its resolved drive and the response.
pub fn vibratory_json(
    t: &Train,
    d: &crate::model::drive::Drive,
    s: &crate::analysis::Steady,
) -> Value {
    json!({ "scenario": t.name, "drive": d, "steady": s })
}

/// The linear analysis of `t` (`torsim modes --json`): DOFs, natural frequencies, mode
/// shapes by DOF, modal inertia and stiffness, the absorber design, every ring, the
/// interference crossing speeds and the API 617 separation check.
pub fn modes_json(t: &Train) -> Result<Value> {
    Ok(modes_json_of(t, &modes(&LinearModel::from_train(t))?))
}

/// [`modes_json`] of modes `m` already computed for `t`.
pub fn modes_json_of(t: &Train, m: &Modes) -> Value {
    let crossings = crossing_speeds(t, m);
    let sep = separation_check(t, m);
    let fitted = |name: &str| t.rings.iter().find(|r| r.name == name);
    let absorber = t.rings.first().and_then(|r| r.design.as_ref()).map(|d| {
        let mut a = design_json(d);
        a["fitted_rings"] =
            json!({ "motor": fitted("motor_ring"), "compressor": fitted("compressor_ring") });
        a
    });
    let rings: serde_json::Map<String, Value> = t
        .rings
        .iter()
        .map(|r| {
            (
                r.name.clone(),
                json!({
                    "node": t.nodes[r.node].name,
                    "inertia_kgm2": r.inertia_kgm2,
                    "stiffness_nm_per_rad": r.stiffness_nm_per_rad,
                    "damping_nms_per_rad": r.damping_nms_per_rad,
                    "design": r.design.as_ref().map(design_json),
                }),
            )
        })
        .collect();
    let shapes: Vec<serde_json::Map<String, Value>> = m
        .mode_shapes
        .iter()
        .map(|phi| {
            m.dofs
                .iter()
                .zip(phi)
                .map(|(d, x)| (d.clone(), json!(x)))
                .collect()
        })
        .collect();
    json!({
        "scenario": t.name,
        "dofs": m.dofs,
        "natural_frequencies_hz": m.natural_frequencies_hz,
        "mode_shapes": shapes,
        "modal_inertia_kgm2": m.modal_inertia_kgm2,
        "modal_stiffness_nm_per_rad": m.modal_stiffness_nm_per_rad,
        "absorber": absorber,
        "rings": rings,
        "crossing_speeds_pu": crossings,
        "separation": sep,
    })
}

/// `torsim motor`: the motor report of scenario `s`, both motor models (the CLI prints it,
/// `--json` and the Python package's `torsim.motor` give it whole).
pub fn motor_report(s: &Scenario) -> Result<crate::analysis::MotorReport> {
    crate::analysis::motor_report(&s.name, &s.resolve_motor()?)
}
