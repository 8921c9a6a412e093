//! `torsim paper`: the paper's figures and reference values, regenerated into `reports/paper/`.
//!
//! Everything written is a pure function of the built-in presets (no timestamps, fixed
//! formatting), so the committed report is byte for byte what the command writes.

use super::plot::{panels_png, Panel, Series, PALETTE};
use crate::analysis::{frf, modes, FrfPoint, LinearModel};
use crate::engine::{simulate_with, Outcome};
use crate::error::Result;
use crate::io::trace::{TraceRecorder, COL_MOTOR_SPEED, COL_TORQUE, COL_TWIST};
use crate::io::write_atomic;
use crate::model::coupling::FIT_RANGE_DEG;
use crate::model::curves::{
    TABLE1_AVG, TABLE1_LOAD, TABLE1_OSC, TABLE2_STIFFNESS_MNM, TABLE2_TORQUE_KNM,
};
use crate::model::{Placement, SolverParams, Train, DEG_PER_RAD};
use crate::scenario::Scenario;
use std::fmt::Write as _;
use std::path::Path;

/// Runs one start-up and records its history every `every` steps.
pub fn simulate_traced(train: &Train, every: u64) -> (Outcome, TraceRecorder) {
    let p = SolverParams::<f64>::from_train(train);
    let mut rec = TraceRecorder::new(every, train);
    let out = simulate_with(&p, &mut rec);
    rec.finish();
    (out, rec)
}

/// The paper-style transient panels: speed, coupling deflection, coupling torque and, with
/// rings, absorber deflection.
pub fn transient_panels(train: &Train, rec: &TraceRecorder) -> Vec<Panel> {
    let mut panels = vec![
        Panel {
            caption: "(a) motor speed".into(),
            y_label: "speed [rpm]".into(),
            series: vec![Series::line("", rec.series(COL_MOTOR_SPEED), PALETTE[0])],
            ..Default::default()
        },
        Panel {
            caption: "(b) coupling deflection".into(),
            y_label: "twist [deg]".into(),
            series: vec![Series::line("", rec.series(COL_TWIST), PALETTE[1])],
            ..Default::default()
        },
        Panel {
            caption: "(c) coupling torque".into(),
            y_label: "torque [% rated]".into(),
            series: vec![Series::line("", rec.series(COL_TORQUE), PALETTE[2])],
            ..Default::default()
        },
    ];
    if train.elements.len() > 1 {
        let series = train
            .elements
            .iter()
            .enumerate()
            .filter_map(|(e, el)| {
                let c = rec.column(&format!("elem_{}_torque_pct", el.name))?;
                Some(Series::line(
                    &el.name,
                    rec.series(c),
                    PALETTE[e % PALETTE.len()],
                ))
            })
            .collect();
        panels.push(Panel {
            caption: "(c') every element's torque".into(),
            y_label: "torque [% rated]".into(),
            series,
            ..Default::default()
        });
    }
    if !train.rings.is_empty() {
        let series = train
            .rings
            .iter()
            .enumerate()
            .filter_map(|(r, ring)| {
                let c = rec.column(&format!("ring_{}_deflection_deg", ring.name))?;
                Some(Series::line(
                    &ring.name.replace('_', " "),
                    rec.series(c),
                    PALETTE[(3 + ring_slot(train, r)) % PALETTE.len()],
                ))
            })
            .collect();
        panels.push(Panel {
            caption: "(d) absorber deflection".into(),
            y_label: "deflection [deg]".into(),
            series,
            ..Default::default()
        });
    }
    panels
}

/// A ring's colour slot: 0 for the paper's motor ring, 1 for its compressor ring, else its
/// index.
fn ring_slot(train: &Train, r: usize) -> usize {
    match train.rings[r].name.as_str() {
        "motor_ring" => 0,
        "compressor_ring" => 1,
        _ => r,
    }
}

/// The interference (Campbell) diagram of a train: the excitation `2 f_l (1 - n)` against
/// motor speed, every natural frequency below 2.2 x line frequency as a line, and the
/// crossings (paper Figs. 12-13).
pub fn interference_png(
    path: &Path,
    title: &str,
    t: &Train,
    m: &crate::analysis::Modes,
) -> crate::error::Result<()> {
    let fl = t.motor.line_frequency_hz;
    let cutoff = crate::analysis::modes::MODE_CUTOFF_LINE_MULTIPLE * fl;
    let mut series = vec![Series::line(
        "excitation 2 f_l (1 - n)",
        vec![(0.0, 2.0 * fl), (1.0, 0.0)],
        PALETTE[1],
    )];
    let mut crossings = vec![];
    let mut top = 2.0 * fl;
    for (i, &fnat) in m.natural_frequencies_hz.iter().enumerate().skip(1) {
        if fnat >= cutoff {
            continue;
        }
        top = top.max(1.05 * fnat);
        series.push(Series::line(
            &format!("mode {i}: {fnat:.2} Hz"),
            vec![(0.0, fnat), (1.0, fnat)],
            PALETTE[(i + 1) % 6],
        ));
        if let Some(n) = t.crossing_speed_pu(fnat) {
            crossings.push((n, fnat));
        }
    }
    series.push(Series::markers("", crossings, PALETTE[5]));
    panels_png(
        path,
        title,
        "motor speed [p.u.]",
        &[Panel {
            caption: String::new(),
            y_label: "frequency [Hz]".into(),
            series,
            y_range: Some((0.0, top)),
        }],
        900,
    )
}

/// The Campbell diagram of a drive-fed train (`torsim campbell --plot`): each mode below the
/// cut-off as a horizontal line, each component's line, the crossings as markers, the
/// operating range's ends as vertical lines.
pub fn campbell_png(
    path: &Path,
    title: &str,
    c: &crate::analysis::Campbell,
) -> crate::error::Result<()> {
    // Up to a quarter above the highest mode shown: a line far above every mode crosses none.
    let top_f = match c.modes.iter().map(|m| m.1).reduce(f64::max) {
        Some(f) => 1.25 * f,
        None => c.max_frequency_hz,
    };
    let [lo, hi] = c.speed_range_rpm;
    let mut series = vec![
        Series::line("operating range", vec![(lo, 0.0), (lo, top_f)], PALETTE[0]),
        Series::line("", vec![(hi, 0.0), (hi, top_f)], PALETTE[0]),
    ];
    for (k, l) in c.lines.iter().enumerate() {
        // The plot clamps points to its range, which would bend a line: cut it at the top.
        for (j, piece) in clip_below(&l.points, top_f).into_iter().enumerate() {
            let name = if j == 0 {
                format!("{}: {}", l.name, l.formula)
            } else {
                String::new()
            };
            series.push(Series::line(&name, piece, PALETTE[(k + 1) % 6]));
        }
    }
    for (i, f) in &c.modes {
        series.push(Series::line(
            &format!("mode {i}: {f:.2} Hz"),
            vec![(c.axis_rpm[0], *f), (c.axis_rpm[1], *f)],
            PALETTE[5],
        ));
    }
    let crossings = c
        .crossings
        .iter()
        .map(|x| (x.speed_rpm, x.natural_frequency_hz))
        .collect();
    series.push(Series::markers("", crossings, PALETTE[5]));
    panels_png(
        path,
        title,
        "motor speed [rpm]",
        &[Panel {
            caption: String::new(),
            y_label: "frequency [Hz]".into(),
            series,
            y_range: Some((0.0, top_f)),
        }],
        900,
    )
}

/// The steady response over a drive's range (`torsim vibratory --plot`): each element's
/// summed amplitude against speed with its `T_KW` (a horizontal line of its colour), and each
/// ring's deflection.
pub fn vibratory_png(
    path: &Path,
    title: &str,
    t: &Train,
    s: &crate::analysis::Steady,
) -> crate::error::Result<()> {
    let speeds: Vec<f64> = s.points.iter().map(|p| p.speed_rpm).collect();
    let (lo, hi) = (speeds[0], speeds[speeds.len() - 1]);
    let mut torque = vec![];
    for (e, name) in s.elements.iter().enumerate() {
        let colour = PALETTE[e % 6];
        torque.push(Series::line(
            name,
            s.points
                .iter()
                .map(|p| (p.speed_rpm, p.element_sum_nm[e]))
                .collect(),
            colour,
        ));
        if let Some(v) = t.elements[e].ratings.vibratory_torque_nm {
            torque.push(Series::line(
                &format!("{name} T_KW"),
                vec![(lo, v), (hi, v)],
                colour,
            ));
        }
    }
    let mut panels = vec![Panel {
        caption: "element vibratory torque, components summed".into(),
        y_label: "torque amplitude [N m]".into(),
        series: torque,
        y_range: None,
    }];
    if !s.rings.is_empty() {
        panels.push(Panel {
            caption: "ring deflection, components summed".into(),
            y_label: "deflection amplitude [deg]".into(),
            series: s
                .rings
                .iter()
                .enumerate()
                .map(|(r, name)| {
                    Series::line(
                        name,
                        s.points
                            .iter()
                            .map(|p| (p.speed_rpm, p.ring_sum_deg[r]))
                            .collect(),
                        PALETTE[r % 6],
                    )
                })
                .collect(),
            y_range: None,
        });
    }
    panels_png(path, title, "motor speed [rpm]", &panels, 900)
}

/// The parts of polyline `pts` (non-negative `y`) at or below `top`, each a polyline, cut
/// where a segment crosses `top`.
fn clip_below(pts: &[(f64, f64)], top: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = vec![];
    let mut cur: Vec<(f64, f64)> = vec![];
    let cut = |a: (f64, f64), b: (f64, f64)| (a.0 + (b.0 - a.0) * (top - a.1) / (b.1 - a.1), top);
    for (i, &p) in pts.iter().enumerate() {
        if i > 0 {
            let q = pts[i - 1];
            if (q.1 <= top) != (p.1 <= top) {
                cur.push(cut(q, p));
                if q.1 <= top {
                    out.push(std::mem::take(&mut cur));
                }
            }
        }
        if p.1 <= top {
            cur.push(p);
        }
    }
    if cur.len() > 1 {
        out.push(cur);
    }
    out.retain(|piece| piece.len() > 1);
    out
}

/// Steps of `t` between two rows of a trace every `dt_s` seconds (rounded to whole steps, at
/// least one); `dt_s` must be a finite number > 0.
pub fn trace_every(t: &Train, dt_s: f64) -> Result<u64> {
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(crate::error::invalid(
            "trace_dt_s",
            dt_s,
            "a finite number > 0",
        ));
    }
    Ok(((dt_s / t.simulation.dt_s).round() as u64).max(1))
}

/// One start-up of `t` and its files, each where asked (written to a temporary name, then
/// renamed): the time history every `every` steps as CSV at `trace`, the paper-style panels
/// (every step) as a PNG at `plot`. Without either, the plain run.
pub fn simulate_to_files(
    t: &Train,
    trace: Option<&Path>,
    every: u64,
    plot: Option<&Path>,
) -> Result<Outcome> {
    if trace.is_none() && plot.is_none() {
        return Ok(crate::engine::simulate(&SolverParams::<f64>::from_train(t)));
    }
    let (out, rec) = simulate_traced(t, if plot.is_some() { 1 } else { every });
    if let Some(path) = trace {
        // A plot records every step: the CSV keeps every `every`-th.
        let dec = if plot.is_some() {
            rec.decimated(every)
        } else {
            rec.clone()
        };
        write_atomic(path, dec.to_csv().as_bytes())?;
    }
    if let Some(path) = plot {
        let title = format!(
            "{}: start-up (max p-p {:.2} deg)",
            t.name, out.metrics.max_pp_deflection_deg
        );
        panels_png(path, &title, "time [s]", &transient_panels(t, &rec), 1000)?;
    }
    Ok(out)
}

/// Writes a frequency response's files: its CSV (`crate::io::frf_csv`) and its panels as a
/// PNG, each where asked (written to a temporary name, then renamed).
pub fn write_frf(
    train: &Train,
    r: &crate::analysis::FrfReport,
    csv: Option<&std::path::Path>,
    png: Option<&std::path::Path>,
) -> Result<()> {
    if let Some(path) = csv {
        crate::io::write_atomic(path, crate::io::frf_csv(train, &r.points).as_bytes())?;
    }
    if let Some(path) = png {
        super::plot::panels_png(
            path,
            &format!("{}: frequency response to 1 p.u. motor torque", train.name),
            "excitation frequency [Hz]",
            &frf_panels(train, &r.points),
            900,
        )?;
    }
    Ok(())
}

/// The frequency-response panels: coupling twist, then each present ring.
pub fn frf_panels(train: &Train, resp: &[FrfPoint]) -> Vec<Panel> {
    let col = |g: &dyn Fn(&FrfPoint) -> Option<f64>| {
        resp.iter()
            .filter_map(|p| g(p).map(|v| (p.frequency_hz, v)))
            .collect::<Vec<_>>()
    };
    let mut panels = vec![Panel {
        caption: "(a) coupling deflection".into(),
        y_label: "deg per p.u. torque".into(),
        series: vec![Series::line(
            "",
            col(&|p| Some(p.coupling_twist_deg_per_pu)),
            PALETTE[0],
        )],
        y_range: None,
    }];
    if train.elements.len() > 1 {
        let letter = (b'a' + panels.len() as u8) as char;
        panels.push(Panel {
            caption: format!("({letter}) every element's twist"),
            y_label: "deg per p.u. torque".into(),
            series: train
                .elements
                .iter()
                .enumerate()
                .map(|(e, el)| {
                    Series::line(
                        &el.name,
                        col(&|p| Some(p.element_twist_deg_per_pu[e])),
                        PALETTE[e % PALETTE.len()],
                    )
                })
                .collect(),
            y_range: None,
        });
    }
    for (r, ring) in train.rings.iter().enumerate() {
        let name = match ring.name.as_str() {
            "motor_ring" => "motor-side absorber".to_string(),
            "compressor_ring" => "compressor-side absorber".to_string(),
            other => format!("ring {other}"),
        };
        let letter = (b'a' + panels.len() as u8) as char;
        panels.push(Panel {
            caption: format!("({letter}) {name}"),
            y_label: "deg per p.u. torque".into(),
            series: vec![Series::line(
                "",
                col(&|p| Some(p.ring_deg_per_pu[r])),
                PALETTE[(3 + ring_slot(train, r)) % PALETTE.len()],
            )],
            y_range: None,
        });
    }
    panels
}

fn grid(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
    (0..=n).map(move |i| lo + (hi - lo) * i as f64 / n as f64)
}

struct Row {
    quantity: String,
    paper: String,
    torsim: f64,
    unit: &'static str,
    paper_value: Option<f64>,
    accepted: String,
    pass: Option<bool>,
    note: String,
}

/// Writes the figures and `README.md` into `dir`; returns the list of files written.
pub fn write_paper(dir: &Path) -> Result<Vec<String>> {
    let mut files = vec![];
    let load = |n: &str| -> Result<Train> { Scenario::preset(n)?.resolve() };
    let fig08 = load("paper-fig08")?;

    // Fig. 5: torque-speed curves.
    let n_grid: Vec<f64> = grid(0.0, 1.0, 400).collect();
    let curve =
        |p: &crate::model::Poly8| n_grid.iter().map(|&n| (n, p.eval(n))).collect::<Vec<_>>();
    let f = "fig05_torque_speed.png";
    panels_png(
        &dir.join(f),
        "Fig. 5: synchronous motor torque-speed curves (Table 1)",
        "motor speed [p.u. of synchronous speed]",
        &[Panel {
            caption: String::new(),
            y_label: "torque [p.u. of rated]".into(),
            series: vec![
                Series::line("average torque Tavg", curve(&TABLE1_AVG), PALETTE[0]),
                Series::line("oscillating amplitude Tosc", curve(&TABLE1_OSC), PALETTE[1]),
                Series::line("load torque TL", curve(&TABLE1_LOAD), PALETTE[2]),
            ],
            y_range: Some((0.0, 1.0)),
        }],
        900,
    )?;
    files.push(f.to_string());

    // Figs. 6-7: rubber torque and stiffness.
    let d_grid: Vec<f64> = grid(0.0, FIT_RANGE_DEG, 200).collect();
    let p0 = TABLE2_TORQUE_KNM.eval(0.0);
    let f = "fig06_rubber_torque.png";
    panels_png(
        &dir.join(f),
        "Fig. 6: rubber coupling torque vs deflection (Table 2, P(0) removed)",
        "rubber deflection [deg]",
        &[Panel {
            caption: format!("shown over the fit range, 0 to {FIT_RANGE_DEG} deg"),
            y_label: "torque [kN m]".into(),
            series: vec![
                Series::line(
                    "Table 2 torque row",
                    d_grid
                        .iter()
                        .map(|&d| (d, TABLE2_TORQUE_KNM.eval(d) - p0))
                        .collect(),
                    PALETTE[0],
                ),
                Series::line(
                    "linear 0.47 MN m/rad",
                    d_grid
                        .iter()
                        .map(|&d| (d, 0.47e3 * d / DEG_PER_RAD))
                        .collect(),
                    PALETTE[5],
                ),
            ],
            y_range: None,
        }],
        900,
    )?;
    files.push(f.to_string());
    let f = "fig07_rubber_stiffness.png";
    panels_png(
        &dir.join(f),
        "Fig. 7: rubber coupling stiffness vs deflection",
        "rubber deflection [deg]",
        &[Panel {
            caption: "the two rows of Table 2 are not mutually consistent (SPEC.md section 1)"
                .into(),
            y_label: "stiffness [MN m/rad]".into(),
            series: vec![
                Series::line(
                    "slope of the torque row (used)",
                    d_grid
                        .iter()
                        .map(|&d| (d, TABLE2_TORQUE_KNM.eval_d(d).1 * DEG_PER_RAD / 1e3))
                        .collect(),
                    PALETTE[0],
                ),
                Series::line(
                    "Table 2 stiffness row (shown only)",
                    d_grid
                        .iter()
                        .map(|&d| (d, TABLE2_STIFFNESS_MNM.eval(d)))
                        .collect(),
                    PALETTE[1],
                ),
            ],
            y_range: None,
        }],
        900,
    )?;
    files.push(f.to_string());

    // Transients.
    let mut results = std::collections::BTreeMap::new();
    for (name, title) in [
        ("paper-fig08", "Fig. 8: linear rubber K_R = 0.47 MN m/rad"),
        ("paper-fig09", "Fig. 9: linear rubber K_R = 0.987 MN m/rad"),
        (
            "paper-fig10",
            "Fig. 10: non-linear rubber coupling (Table 2)",
        ),
        (
            "paper-fig14",
            "Fig. 14: K_R = 0.987 MN m/rad, single absorber on the compressor",
        ),
        (
            "paper-fig15",
            "Fig. 15: K_R = 0.987 MN m/rad, dual absorber",
        ),
        ("paper-fig17", "Fig. 17: non-linear rubber, dual absorber"),
    ] {
        let t = load(name)?;
        let (out, rec) = simulate_traced(&t, 1);
        let f = format!("{}_transient.png", name.replace("paper-", ""));
        let title = format!(
            "{title}  (max p-p {:.2} deg)",
            out.metrics.max_pp_deflection_deg
        );
        panels_png(
            &dir.join(&f),
            &title,
            "time [s]",
            &transient_panels(&t, &rec),
            1000,
        )?;
        files.push(f);
        results.insert(name, (t, out));
    }

    // Fig. 11: mode shape of the original system.
    let m08 = modes(&LinearModel::from_train(&fig08))?;
    let shape = &m08.mode_shapes[1];
    let f = "fig11_mode_shape.png";
    panels_png(
        &dir.join(f),
        &format!(
            "Fig. 11: original system flexible mode, {:.2} Hz",
            m08.natural_frequencies_hz[1]
        ),
        "station (0 = motor, 1 = compressor)",
        &[Panel {
            caption: "normalised to the largest component".into(),
            y_label: "relative amplitude [-]".into(),
            series: vec![
                Series::line(
                    "mode shape",
                    vec![(0.0, shape[0]), (1.0, shape[1])],
                    PALETTE[0],
                ),
                Series::markers("", vec![(0.0, shape[0]), (1.0, shape[1])], PALETTE[0]),
                Series::line("zero", vec![(0.0, 0.0), (1.0, 0.0)], PALETTE[5]),
            ],
            y_range: Some((-1.1, 1.1)),
        }],
        800,
    )?;
    files.push(f.to_string());

    // Figs. 12-13: interference diagrams.
    let mut single = Scenario::preset("paper-fig08")?;
    single.absorber.placement = Some(Placement::Compressor);
    let single = single.resolve()?;
    let m_single = modes(&LinearModel::from_train(&single))?;
    for (f, title, t, m) in [
        (
            "fig12_interference.png",
            "Fig. 12: original system interference diagram",
            &fig08,
            &m08,
        ),
        (
            "fig13_interference_single.png",
            "Fig. 13: interference diagram, single absorber on the compressor",
            &single,
            &m_single,
        ),
    ] {
        interference_png(&dir.join(f), title, t, m)?;
        files.push(f.to_string());
    }

    // Fig. 16: frequency response of the dual-absorber system.
    let fig15 = &results["paper-fig15"].0;
    let freqs: Vec<f64> = grid(0.5, 40.0, 790).collect();
    let resp = frf(fig15, &freqs)?;
    let f = "fig16_frf.png";
    panels_png(
        &dir.join(f),
        "Fig. 16: frequency response, K_R = 0.987 MN m/rad with dual absorber",
        "excitation frequency [Hz]",
        &frf_panels(fig15, &resp),
        900,
    )?;
    files.push(f.to_string());
    let frf_peak = resp
        .iter()
        .max_by(|a, b| {
            a.coupling_twist_deg_per_pu
                .total_cmp(&b.coupling_twist_deg_per_pu)
        })
        .cloned();

    // The reference table (SPEC.md section 6 and the paper's other quoted numbers).
    let pp = |n: &str| results[n].1.metrics.max_pp_deflection_deg;
    let design = results["paper-fig15"].0.rings[0]
        .design
        .expect("fig15 has an absorber");
    let cross = fig08
        .crossing_speed_pu(m08.natural_frequencies_hz[1])
        .unwrap_or(f64::NAN);
    let in_range = |v: f64, lo: f64, hi: f64| Some(v >= lo && v <= hi);
    let mut rows = vec![
        Row {
            quantity: "base natural frequency, K_R = 0.47 MN m/rad".into(),
            paper: "11.75".into(),
            torsim: m08.natural_frequencies_hz[1],
            unit: "Hz",
            paper_value: Some(11.75),
            accepted: "+-0.01 Hz".into(),
            pass: Some((m08.natural_frequencies_hz[1] - 11.75).abs() <= 0.01),
            note: "gear and rubber in series (eq. 7)".into(),
        },
        Row {
            quantity: "modal inertia J_M".into(),
            paper: "225".into(),
            torsim: design.modal_inertia_kgm2,
            unit: "kg m^2",
            paper_value: Some(225.0),
            accepted: "+-0.5 kg m^2".into(),
            pass: Some((design.modal_inertia_kgm2 - 225.0).abs() <= 0.5),
            note: "J1 + J1^2/J2 (eq. 17)".into(),
        },
        Row {
            quantity: "optimum damping ratio, mu = 0.25".into(),
            paper: "0.278".into(),
            torsim: design.zeta,
            unit: "",
            paper_value: Some(0.278),
            accepted: "Kelly formula exact (0.2739)".into(),
            pass: Some((design.zeta - (0.75f64 / 10.0).sqrt()).abs() < 1e-12),
            note: "the paper's 0.278 is not what its own eq. 21 gives".into(),
        },
        Row {
            quantity: "interference crossing, K_R = 0.47".into(),
            paper: "around 0.80".into(),
            torsim: cross,
            unit: "p.u.",
            paper_value: Some(0.80),
            accepted: "0.85-0.90 p.u. at 50 Hz".into(),
            pass: in_range(cross, 0.85, 0.90),
            note:
                "n = 1 - f/(2 f_l) = 0.8825 at 50 Hz; 'around 80 %' is read off the paper's Fig. 12"
                    .into(),
        },
        Row {
            quantity: "max p-p deflection, linear K_R = 0.47 (Fig. 8)".into(),
            paper: "3.7".into(),
            torsim: pp("paper-fig08"),
            unit: "deg",
            paper_value: Some(3.7),
            accepted: "+-3 %".into(),
            pass: Some((pp("paper-fig08") / 3.7 - 1.0).abs() <= 0.03),
            note: "dynamic magnifier M = 2.5 (the paper gives none)".into(),
        },
        Row {
            quantity: "max p-p deflection, linear K_R = 0.987 (Fig. 9)".into(),
            paper: "not quoted".into(),
            torsim: pp("paper-fig09"),
            unit: "deg",
            paper_value: None,
            accepted: "-".into(),
            pass: None,
            note: "reference for Figs. 14-15".into(),
        },
        Row {
            quantity: "max p-p deflection, non-linear (Fig. 10)".into(),
            paper: "2.0-2.2".into(),
            torsim: pp("paper-fig10"),
            unit: "deg",
            paper_value: Some(2.1),
            accepted: "2.0-2.2 deg".into(),
            pass: in_range(pp("paper-fig10"), 2.0, 2.2),
            note: "Table 2 torque row, descending powers in degrees, in series with K_G".into(),
        },
        Row {
            quantity: "max p-p deflection, K_R = 0.987 + single absorber (Fig. 14)".into(),
            paper: "no significant reduction vs Fig. 9".into(),
            torsim: pp("paper-fig14"),
            unit: "deg",
            paper_value: None,
            accepted: "-".into(),
            pass: None,
            note: format!(
                "{:.0} % below Fig. 9",
                (1.0 - pp("paper-fig14") / pp("paper-fig09")) * 100.0
            ),
        },
        Row {
            quantity: "max p-p deflection, K_R = 0.987 + dual absorber (Fig. 15)".into(),
            paper: "almost the same as Fig. 10".into(),
            torsim: pp("paper-fig15"),
            unit: "deg",
            paper_value: None,
            accepted: "below Fig. 9's value".into(),
            pass: Some(pp("paper-fig15") < pp("paper-fig09")),
            note: format!(
                "{:.0} % below Fig. 9",
                (1.0 - pp("paper-fig15") / pp("paper-fig09")) * 100.0
            ),
        },
        Row {
            quantity: "max p-p deflection, non-linear + dual absorber (Fig. 17)".into(),
            paper: "about 1.2".into(),
            torsim: pp("paper-fig17"),
            unit: "deg",
            paper_value: Some(1.2),
            accepted: "1.0-1.6 deg".into(),
            pass: in_range(pp("paper-fig17"), 1.0, 1.6),
            note: "absorber designed on K_R = 0.47, fitted to the non-linear train".into(),
        },
    ];
    if m_single.natural_frequencies_hz.len() >= 3 {
        rows.push(Row {
            quantity: "single-absorber natural frequencies (Fig. 13), lower".into(),
            paper: "10.97".into(),
            torsim: m_single.natural_frequencies_hz[1],
            unit: "Hz",
            paper_value: Some(10.97),
            accepted: "not a test (SPEC.md section 3)".into(),
            pass: None,
            note: "cannot be reproduced under either K_a rule; not tuned to".into(),
        });
        rows.push(Row {
            quantity: "single-absorber natural frequencies (Fig. 13), upper".into(),
            paper: "12.84".into(),
            torsim: m_single.natural_frequencies_hz[2],
            unit: "Hz",
            paper_value: Some(12.84),
            accepted: "not a test".into(),
            pass: None,
            note: "as above".into(),
        });
    }
    if let Some(pk) = frf_peak {
        rows.push(Row {
            quantity: "FRF coupling deflection peak, dual absorber (Fig. 16a)".into(),
            paper: "about 2.2 at around 10 Hz".into(),
            torsim: pk.coupling_twist_deg_per_pu,
            unit: "deg/p.u.",
            paper_value: Some(2.2),
            accepted: "not a test".into(),
            pass: None,
            note: format!(
                "torsim peak at {:.2} Hz; C_R taken at the excitation frequency",
                pk.frequency_hz
            ),
        });
    }
    for (n, paper) in [
        ("paper-fig09", "about 4 (Fig. 7/9)"),
        ("paper-fig14", "about 2.5"),
    ] {
        rows.push(Row { quantity: format!("transient duration, {n}"), paper: paper.into(), torsim: results[n].1.metrics.transient_duration_s, unit: "s", paper_value: None, accepted: "not a test".into(), pass: None, note: "torsim: first to last instant with abs(T_s - T_rigid) >= 0.5 T_r (SPEC.md section 5); the paper's is read by eye off its plots".into() });
    }

    let mut md = String::new();
    let _ = writeln!(
        md,
        "# torsim: reproduction of Al-Bedoor, Moustafa and Al-Hussain (1999)\n"
    );
    let _ = writeln!(md, "Generated by `torsim paper` from the built-in presets; do not edit by hand. Data: four-pole motor, 2237 kW, 50 Hz (1500 rpm), J1 = 139 kg m^2, J2 = 224 kg m^2, K_G = 9.77e7 N m/rad, dynamic magnifier M = 2.5, Newmark average acceleration with dt = 0.5 ms, pull-in at 0.99 p.u. speed.\n");
    let _ = writeln!(
        md,
        "## Reference values (SPEC.md section 6 and other numbers the paper quotes)\n"
    );
    let _ = writeln!(
        md,
        "| quantity | paper | torsim | difference | accepted | check | decision behind the gap |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for r in &rows {
        let diff = match r.paper_value {
            Some(pv) => format!(
                "{:+.4} {} ({:+.1} %)",
                r.torsim - pv,
                r.unit,
                (r.torsim / pv - 1.0) * 100.0
            ),
            None => "-".into(),
        };
        let check = match r.pass {
            Some(true) => "pass",
            Some(false) => "FAIL",
            None => "-",
        };
        let _ = writeln!(
            md,
            "| {} | {} | {:.4} {} | {} | {} | {} | {} |",
            r.quantity, r.paper, r.torsim, r.unit, diff, r.accepted, check, r.note
        );
    }
    let _ = writeln!(
        md,
        "\n## Absorber design (mu = 0.25, designed on K_R = 0.47 MN m/rad)\n"
    );
    let _ = writeln!(md, "| J_M [kg m^2] | design frequency [Hz] | q | zeta | J_a [kg m^2] | K_a [N m/rad] | C_a [N m s/rad] | rule |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
    let _ = writeln!(
        md,
        "| {:.2} | {:.3} | {:.4} | {:.4} | {:.2} | {:.4e} | {:.1} | K_a = (q w)^2 J_a |",
        design.modal_inertia_kgm2,
        design.design_frequency_hz,
        design.q,
        design.zeta,
        design.inertia_kgm2,
        design.stiffness_nm_per_rad,
        design.damping_nms_per_rad
    );
    let _ = writeln!(md, "\n## Start-up metrics of the six transients\n");
    let _ = writeln!(md, "| preset | max p-p [deg] | max coupling torque [% rated] | max dynamic torque [% rated] | t_cross [s] | t_pullin [s] | transient duration [s] | max ring deflection motor / compressor [deg] | Newton iterations max |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
    for (n, (_, o)) in &results {
        let m = &o.metrics;
        let opt = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.3}"));
        let _ = writeln!(
            md,
            "| {n} | {:.3} | {:.1} | {:.1} | {} | {} | {:.3} | {} / {} | {} |",
            m.max_pp_deflection_deg,
            m.max_coupling_torque_pct,
            m.max_dynamic_torque_pct,
            opt(m.t_cross_s),
            opt(m.t_pullin_s),
            m.transient_duration_s,
            opt(m.max_absorber_deflection_deg_motor),
            opt(m.max_absorber_deflection_deg_compressor),
            o.newton_iters_max
        );
    }
    let _ = writeln!(md, "\n## Figures\n");
    for f in &files {
        let _ = writeln!(md, "### {f}\n\n![{f}]({f})\n");
    }
    let _ = writeln!(md, "## Decisions behind the gaps\n");
    for d in [
        "Table 1 is read as descending powers of per-unit speed with per-unit torque values; the literal 'ascending, percent' reading stalls the motor at 0.76 p.u.",
        "The paper prints `+T_L` in eq. 22 and `-T_L` in eqs. 5 and 10; the load opposes rotation, so `-T_L` is used.",
        "The paper's `K_a = (q w)^2 J_M` contradicts its own `q = w_a/w` unless mu = 1; `K_a = (q w)^2 J_a` is the default, the printed rule is the scenario option `stiffness_rule = \"printed\"`.",
        "The dynamic magnifier is not given in the paper; M = 2.5 reproduces the quoted 3.7 deg of Fig. 8.",
        "The rubber damping `C_R = K_R/(M w_exc)` would be infinite at synchronism; the damping frequency is floored at 1 Hz.",
        "The Table 2 stiffness row (0.509 MN m/rad at zero) and the slope of its torque row (0.308 MN m/rad) disagree; the torque row is used for the time integration and 0.47 MN m/rad (the paper's 'original system') for every linear analysis.",
        "50 Hz, 4 poles, 1500 rpm is the default (the paper also says 60 Hz, which would be 1800 rpm); the crossing speed is therefore 0.88 p.u., where the paper's Fig. 12 reads 'around 80 %'.",
        "The paper's single-absorber frequencies 10.97/12.84 Hz cannot be reproduced under either stiffness rule and are not tuned to.",
        "The paper's transient durations are read by eye; torsim's `transient_duration_s` is the span with dynamic torque at or above 0.5 p.u., a stricter measure, so the numbers are not comparable, only their ordering.",
        "The run ends at pull-in (0.99 p.u. speed): the torque-speed model does not describe synchronisation itself.",
    ] {
        let _ = writeln!(md, "- {d}");
    }
    write_atomic(&dir.join("README.md"), md.as_bytes())?;
    files.push("README.md".into());
    Ok(files)
}
