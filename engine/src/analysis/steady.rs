//! The steady vibratory response of a drive-fed train over its operating range (`torsim
//! vibratory`, issue 23 item 3): at each speed of a grid, each drive component through the
//! linear(ised) train, every element's vibratory torque and every ring's deflection, against
//! the element's `T_KW` and its S-N curve's endurance limit.
//!
//! ```text
//! at motor speed n:   T_L(n) = TL(n / n_syn) s_L T_r            load torque, referred [N m]
//!                     T_e(n) = sum of the load shares beyond element e, times T_L(n)
//! per component c:    w = 2 pi f_c(n),  F = [A_c(n) T_r / 100, 0, ...]
//!                     (K(n) - w^2 J + i w C(w, n)) X = F                  (as in `frf`)
//!                     T_e,c = (k_e + i w c_e) (X_from - X_to) / n_e      physical [N m]
//!                     psi_r,c = n_h |X_host - X_ring|                    physical [rad]
//! per element:        sum_c |T_e,c| (the components in phase: the bound) and
//!                     sqrt(sum_c |T_e,c|^2) (the RSS: uncorrelated phases)
//! ```
//!
//! Decisions (the issue names the quantities, not these):
//! - A non-linear rubber is linearised at the operating torque: its tangent stiffness where
//!   the rubber carries the steady load torque of speed `n`, `K_R = dT_R/dd` at
//!   `T_R(d) = |T_e(n)|` (Table 2's curve is stiffening, so the tangent grows with load); the
//!   magnifier law's damping `K_R / (M w_d)` takes the same tangent. A torque beyond the
//!   curve's fit range (2 deg) takes the tangent at its end and sets `left_fit_range`.
//! - The comparison is of the **sum** (every component in phase at the worst instant, the
//!   conservative bound a coupling vendor's `T_KW` is checked against); the RSS is reported
//!   beside it.
//! - A component's line at 0 Hz (its fold landing on a grid speed) is a steady torque, not a
//!   vibratory one: it contributes nothing there.
//! - The endurance limit is the element's S-N curve's (`[fatigue]` or its own), in referred
//!   p.u. as the rainflow counts it, reported physical on the element's own shaft.
//! - The worst value of each element and ring is the grid's largest refined by golden-section
//!   search between the grid speeds either side of it (a resonance peak spans a few grid
//!   cells; the grid alone reads it low by up to half a per cent at 401 speeds). The RSS's
//!   worst is refined the same way; the grid itself is reported as computed.

use crate::error::{invalid, Error, Result};
use crate::model::coupling::{series, FIT_RANGE_DEG};
use crate::model::drive::Drive;
use crate::model::linear::add_element;
use crate::model::{ElementKind, LinearModel, Train, DEG_PER_RAD};
use nalgebra::{Complex, DVector};
use serde::Serialize;
use std::f64::consts::PI;

/// Most grid speeds.
pub const MAX_POINTS: usize = 100_000;

/// Golden-section steps that refine each worst value between the grid speeds either side of
/// the grid's largest (the bracket shrinks to 0.618^60 of two grid cells: below a
/// micro-rpm).
pub const REFINE_ITERATIONS: usize = 60;

/// Grid speeds of a study's steady range per sample ([`range`]), `torsim vibratory`'s default.
pub const RANGE_POINTS: usize = 401;

/// What a study's sample of a train on a drive carries beyond its integration (issue 23
/// item 5): the Campbell diagram's smallest separation and its crossings in the operating
/// range, and every element's worst steady vibratory torque ([`steady`] at
/// [`RANGE_POINTS`] speeds, refined). The study puts them into the sample's outcome
/// ([`Range::apply`]): `drive_min_margin_pct`, `drive_crossings_in_range` and per element
/// `steady_vibratory_torque_nm`, `steady_vibratory_speed_rpm`, so that `reliability`, the
/// fleet and the assessment page take them as any column.
#[derive(Clone, Debug, PartialEq)]
pub struct Range {
    /// Smallest separation of any mode below the cut-off from any component over the range [%]
    /// (`None`: no mode below the cut-off).
    pub min_margin_pct: Option<f64>,
    /// Crossings in the operating range.
    pub crossings_in_range: usize,
    /// Per element: the worst sum of the components [N m, own shaft] and its speed [rpm].
    pub element_worst: Vec<(f64, f64)>,
}

/// The steady range of train `t` on its drive (`None` without one).
pub fn range(t: &Train) -> Result<Option<Range>> {
    let Some(d) = t.drive.as_ref() else {
        return Ok(None);
    };
    let c = super::campbell::campbell(t, d)?;
    let s = steady(t, d, RANGE_POINTS)?;
    Ok(Some(Range {
        min_margin_pct: c.separations.iter().map(|x| x.margin_pct).reduce(f64::min),
        crossings_in_range: c.crossings.iter().filter(|x| x.in_operating_range).count(),
        element_worst: s
            .element_summary
            .iter()
            .map(|e| (e.worst_sum_nm, e.worst_speed_rpm))
            .collect(),
    }))
}

impl Range {
    /// Writes the range's columns into a start-up's outcome of the same train.
    pub fn apply(&self, o: &mut crate::engine::Outcome) {
        o.metrics.drive_min_margin_pct = self.min_margin_pct;
        o.metrics.drive_crossings_in_range = Some(self.crossings_in_range as f64);
        for (m, &(nm, rpm)) in o.elements.iter_mut().zip(&self.element_worst) {
            m.steady_vibratory_torque_nm = Some(nm);
            m.steady_vibratory_speed_rpm = Some(rpm);
        }
    }
}

/// One speed of the grid.
#[derive(Clone, Debug, Serialize)]
pub struct SteadyPoint {
    /// Motor speed [rpm].
    pub speed_rpm: f64,
    /// Each component's frequency here [Hz] (component order).
    pub component_frequency_hz: Vec<f64>,
    /// Each component's amplitude here [% rated torque].
    pub component_amplitude_pct: Vec<f64>,
    /// Per element, per component: the vibratory torque amplitude [N m, own shaft].
    pub element_torque_nm: Vec<Vec<f64>>,
    /// Per element: the components' amplitudes summed [N m].
    pub element_sum_nm: Vec<f64>,
    /// Per element: their root sum of squares [N m].
    pub element_rss_nm: Vec<f64>,
    /// Per ring: the deflection amplitudes summed [deg].
    pub ring_sum_deg: Vec<f64>,
    /// Per ring: their root sum of squares [deg].
    pub ring_rss_deg: Vec<f64>,
    /// The steady (load) torque each element carries here [N m, own shaft].
    pub element_steady_nm: Vec<f64>,
    /// A non-linear rubber's operating torque lies beyond its curve's fit range.
    pub left_fit_range: bool,
}

/// One element over the range.
#[derive(Clone, Debug, Serialize)]
pub struct ElementSteady {
    /// Element name.
    pub name: String,
    /// The largest summed amplitude over the grid [N m].
    pub worst_sum_nm: f64,
    /// The speed where it occurs [rpm].
    pub worst_speed_rpm: f64,
    /// The largest RSS amplitude [N m].
    pub worst_rss_nm: f64,
    /// `T_KW` [N m] (none rated: null).
    pub vibratory_rating_nm: Option<f64>,
    /// `worst_sum_nm / T_KW` (null without a rating).
    pub utilisation: Option<f64>,
    /// The endurance limit as a torque amplitude on the element's shaft [N m] (null without
    /// an S-N curve with one).
    pub endurance_limit_nm: Option<f64>,
    /// Every rated limit holds at every grid speed.
    pub ok: bool,
}

/// One ring over the range.
#[derive(Clone, Debug, Serialize)]
pub struct RingSteady {
    /// Ring name.
    pub name: String,
    /// The largest summed deflection amplitude [deg].
    pub worst_sum_deg: f64,
    /// Where [rpm].
    pub worst_speed_rpm: f64,
}

/// The steady response over the range.
#[derive(Clone, Debug, Serialize)]
pub struct Steady {
    /// The motor's rated torque `T_r`, the base of the components' amplitudes [N m].
    pub rated_torque_nm: f64,
    /// Component names (the order of every per-component list).
    pub components: Vec<String>,
    /// Element names (the order of every per-element list).
    pub elements: Vec<String>,
    /// Ring names.
    pub rings: Vec<String>,
    /// Every grid speed.
    pub points: Vec<SteadyPoint>,
    /// Each element's worst over the grid, against its limits.
    pub element_summary: Vec<ElementSteady>,
    /// Each ring's worst.
    pub ring_summary: Vec<RingSteady>,
    /// The element with the highest utilisation of a limit (its `T_KW`, else its endurance
    /// limit), and the speed: `(element, speed [rpm], utilisation)`; null when no element has
    /// a limit.
    pub worst: Option<(String, f64, f64)>,
    /// Every limit holds at every speed.
    pub pass: bool,
}

/// A non-linear rubber's tangent stiffness [N m/rad] where it carries `torque_nm`, and
/// whether that torque lies beyond the fit range.
fn rubber_tangent(poly: &crate::model::Poly8, torque_nm: f64) -> (f64, bool) {
    let t = torque_nm.abs();
    let (t_end, _) = poly.eval_d(FIT_RANGE_DEG);
    if t >= t_end {
        return (poly.eval_d(FIT_RANGE_DEG).1 * DEG_PER_RAD, t > t_end);
    }
    // The curve rises monotonically on the fit range (checked when the scenario resolves):
    // bisection to the last bit.
    let (mut lo, mut hi) = (0.0f64, FIT_RANGE_DEG);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if poly.eval_d(mid).0 < t {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (poly.eval_d(0.5 * (lo + hi)).1 * DEG_PER_RAD, false)
}

/// The steady response of train `t` under drive `d` at `points` speeds evenly spaced over the
/// operating range (`points` in `[2, MAX_POINTS]`).
pub fn steady(t: &Train, d: &Drive, points: usize) -> Result<Steady> {
    if !(2..=MAX_POINTS).contains(&points) {
        return Err(invalid(
            "points",
            points,
            &format!("an integer in [2, {MAX_POINTS}]"),
        ));
    }
    let base = LinearModel::from_train(t);
    let n = base.labels.len();
    let tr = t.motor.rated_torque_nm();
    let n_syn = t.motor.speed_rpm();
    let beta = t.stiffness_proportional_damping_s;
    let ne = t.elements.len();
    // Load share beyond each element (element e joins node e + 1 to its parent).
    let share: Vec<f64> = (0..ne)
        .map(|e| {
            (0..t.nodes.len())
                .filter(|&i| t.in_subtree(e + 1, i))
                .map(|i| t.nodes[i].load_share)
                .sum()
        })
        .collect();
    let (lo, hi) = (d.speed_min_rpm, d.speed_max_rpm);
    let point = |speed: f64| -> Result<SteadyPoint> {
        let t_load = t.motor.load.eval(speed / n_syn) * t.motor.load_torque_scale * tr;
        let steady_nm: Vec<f64> = (0..ne)
            .map(|e| share[e] * t_load / t.element_ratio(e))
            .collect();
        // Each polynomial rubber at its operating tangent: (stiffness, its rubber share).
        let mut left = false;
        let tangent: Vec<Option<f64>> = (0..ne)
            .map(|e| match &t.elements[e].kind {
                ElementKind::Coupling(c) => c.rubber_poly_nm_vs_deg().map(|p| {
                    let (k_r, out) = rubber_tangent(&p, steady_nm[e]);
                    left |= out;
                    k_r
                }),
                _ => None,
            })
            .collect();
        // Element e's (stiffness, damping at w) on its own shaft, the rubber at its tangent.
        let element_kc = |e: usize, w: f64| -> (f64, f64) {
            let el = &t.elements[e];
            match (&el.kind, tangent[e]) {
                (ElementKind::Coupling(c), Some(k_r)) => {
                    let k = series(c.gear_stiffness_nm_per_rad, k_r);
                    let w_d = w.abs().max(2.0 * PI * c.damping_floor_hz);
                    let c_r = k_r / (c.dynamic_magnifier * w_d);
                    let law = match c.gear_damping_nms_per_rad {
                        None => c_r,
                        Some(c_g) => series(c_g, c_r),
                    };
                    (k, law + el.damping_nms_per_rad + beta * k)
                }
                _ => (el.linear_stiffness(), el.linear_damping(w, beta)),
            }
        };
        let mut stiff = base.stiffness.clone();
        let rubbers: Vec<usize> = (0..ne).filter(|&e| tangent[e].is_some()).collect();
        for &e in &rubbers {
            let (a, b) = base.element_dofs[e];
            let n2 = t.element_ratio(e).powi(2);
            let k_op = element_kc(e, 0.0).0;
            add_element(
                &mut stiff,
                a,
                b,
                n2 * (k_op - t.elements[e].linear_stiffness()),
            );
        }
        let mut p = SteadyPoint {
            speed_rpm: speed,
            component_frequency_hz: vec![],
            component_amplitude_pct: vec![],
            element_torque_nm: vec![vec![]; ne],
            element_sum_nm: vec![0.0; ne],
            element_rss_nm: vec![0.0; ne],
            ring_sum_deg: vec![0.0; t.rings.len()],
            ring_rss_deg: vec![0.0; t.rings.len()],
            element_steady_nm: steady_nm.clone(),
            left_fit_range: left,
        };
        for c in &d.components {
            let f = d.frequency_hz(c, speed);
            let a_pct = c.amplitude_pct.pct_at(speed);
            p.component_frequency_hz.push(f);
            p.component_amplitude_pct.push(a_pct);
            if f <= 0.0 {
                for e in 0..ne {
                    p.element_torque_nm[e].push(0.0);
                }
                continue;
            }
            let w = 2.0 * PI * f;
            // The damping matrix with each element at (k, c) of this speed and frequency.
            let mut damp = base.damping(t, w);
            for &e in &rubbers {
                let (a, b) = base.element_dofs[e];
                let n2 = t.element_ratio(e).powi(2);
                let lin = t.elements[e].linear_damping(w, beta);
                add_element(&mut damp, a, b, n2 * (element_kc(e, w).1 - lin));
            }
            let mut force = DVector::<Complex<f64>>::zeros(n);
            force[0] = Complex::new(a_pct / 100.0 * tr, 0.0);
            let x = base.response(&stiff, &damp, w, &force).ok_or_else(|| {
                Error::Numerical(format!("singular response matrix at {f} Hz, {speed} rpm"))
            })?;
            for e in 0..ne {
                let (a, b) = base.element_dofs[e];
                let (k, cd) = element_kc(e, w);
                let ratio = t.element_ratio(e);
                // Referred (n^2 k + i w n^2 c) times the referred twist, over n: physical.
                let torque = Complex::new(k, w * cd) * (x[a] - x[b]) * ratio;
                let amp = torque.norm();
                p.element_torque_nm[e].push(amp);
                p.element_sum_nm[e] += amp;
                p.element_rss_nm[e] += amp * amp;
            }
            for (r, &(dof, host)) in base.ring_dofs.iter().enumerate() {
                let psi = (x[host] - x[dof]).norm() * base.speed_ratio[dof] * DEG_PER_RAD;
                p.ring_sum_deg[r] += psi;
                p.ring_rss_deg[r] += psi * psi;
            }
        }
        p.element_rss_nm.iter_mut().for_each(|v| *v = v.sqrt());
        p.ring_rss_deg.iter_mut().for_each(|v| *v = v.sqrt());
        Ok(p)
    };
    let step = (hi - lo) / (points - 1) as f64;
    let out_points: Vec<SteadyPoint> = (0..points)
        .map(|k| point(lo + step * k as f64))
        .collect::<Result<_>>()?;
    // The worst of `g` over the range: the grid's largest, then refined by golden-section
    // search over the grid cells either side of it (a resonance peak is a few grid cells
    // wide at the default 401 speeds: the grid alone reads it up to 0.5 % low).
    let worst_of =
        |g: &dyn Fn(&SteadyPoint) -> f64| -> Result<(f64, f64)> {
            let (mut best, mut at) = out_points.iter().map(|p| (g(p), p.speed_rpm)).fold(
                (f64::NEG_INFINITY, lo),
                |a, b| if b.0 > a.0 { b } else { a },
            );
            let (mut a, mut b) = ((at - step).max(lo), (at + step).min(hi));
            let r = 0.5 * (5f64.sqrt() - 1.0);
            let (mut x1, mut x2) = (b - r * (b - a), a + r * (b - a));
            let (mut f1, mut f2) = (g(&point(x1)?), g(&point(x2)?));
            for _ in 0..REFINE_ITERATIONS {
                if f1 >= f2 {
                    (b, x2, f2) = (x2, x1, f1);
                    x1 = b - r * (b - a);
                    f1 = g(&point(x1)?);
                } else {
                    (a, x1, f1) = (x1, x2, f2);
                    x2 = a + r * (b - a);
                    f2 = g(&point(x2)?);
                }
            }
            for (f, x) in [(f1, x1), (f2, x2)] {
                if f > best {
                    (best, at) = (f, x);
                }
            }
            Ok((best, at))
        };
    let mut element_summary = vec![];
    let mut worst: Option<(String, f64, f64)> = None;
    for (e, el) in t.elements.iter().enumerate() {
        let (sum, at) = worst_of(&|p| p.element_sum_nm[e])?;
        let (rss, _) = worst_of(&|p| p.element_rss_nm[e])?;
        let fatigue = if e == t.main_coupling {
            Some(&t.fatigue)
        } else {
            el.fatigue.as_ref()
        };
        let endurance = fatigue
            .filter(|f| f.endurance_limit_pu > 0.0)
            .map(|f| f.endurance_limit_pu * tr / t.element_ratio(e));
        let t_kw = el.ratings.vibratory_torque_nm;
        let utilisation = t_kw.map(|v| sum / v);
        let limit = t_kw.or(endurance);
        if let Some(l) = limit {
            let u = sum / l;
            if worst.as_ref().is_none_or(|w| u > w.2) {
                worst = Some((el.name.clone(), at, u));
            }
        }
        element_summary.push(ElementSteady {
            name: el.name.clone(),
            worst_sum_nm: sum,
            worst_speed_rpm: at,
            worst_rss_nm: rss,
            vibratory_rating_nm: t_kw,
            utilisation,
            endurance_limit_nm: endurance,
            ok: t_kw.is_none_or(|v| sum <= v) && endurance.is_none_or(|v| sum <= v),
        });
    }
    let ring_summary = t
        .rings
        .iter()
        .enumerate()
        .map(|(r, ring)| {
            let (sum, at) = worst_of(&|p| p.ring_sum_deg[r])?;
            Ok(RingSteady {
                name: ring.name.clone(),
                worst_sum_deg: sum,
                worst_speed_rpm: at,
            })
        })
        .collect::<Result<_>>()?;
    let pass = element_summary.iter().all(|e| e.ok);
    Ok(Steady {
        rated_torque_nm: tr,
        components: d.components.iter().map(|c| c.name.clone()).collect(),
        elements: t.elements.iter().map(|e| e.name.clone()).collect(),
        rings: t.rings.iter().map(|r| r.name.clone()).collect(),
        points: out_points,
        element_summary,
        ring_summary,
        worst,
        pass,
    })
}
