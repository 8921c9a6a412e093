//! The study-report figures (plotters, bitmap backend, the bundled font): histograms with limit
//! lines, exceedance curves on a log scale, the mistuning heatmap with its baseline contour,
//! the tornado chart of total indices, the fleet ranking, the interference (Campbell)
//! diagram with the API 617 bands and the sampled spread of natural frequencies, and the
//! motor's torque against speed (`torsim motor --plot`).

use super::plot::{ensure_font, tick, PALETTE};
use crate::error::Result;
use crate::io::write_atomic_with;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

fn render(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Area) -> std::result::Result<(), String>,
) -> Result<()> {
    ensure_font();
    write_atomic_with(path, |tmp| -> std::result::Result<(), String> {
        let root = BitMapBackend::new(tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        draw(&root)?;
        root.present().map_err(|e| e.to_string())
    })
}

fn e<E: std::fmt::Display>(x: E) -> String {
    x.to_string()
}

fn bounds(v: &[f64]) -> (f64, f64) {
    let lo = v
        .iter()
        .copied()
        .filter(|x| x.is_finite())
        .fold(f64::INFINITY, f64::min);
    let hi = v
        .iter()
        .copied()
        .filter(|x| x.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi - lo < 1e-12 * lo.abs().max(1.0) {
        (lo - 0.5, hi + 0.5)
    } else {
        (lo, hi)
    }
}

/// The legend box every chart uses.
fn legend_box<'a, CT: plotters::coord::CoordTranslate>(
    c: &mut ChartContext<'a, BitMapBackend<'a>, CT>,
    pos: SeriesLabelPosition,
) -> std::result::Result<(), String> {
    c.configure_series_labels()
        .position(pos)
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(160, 160, 160))
        .draw()
        .map_err(e)
}

/// A vertical limit line at `x` over `y`, with its legend entry.
fn limit_line<'a, X, Y>(
    c: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<X, Y>>,
    x: f64,
    y: (f64, f64),
    name: &str,
) -> std::result::Result<(), String>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    c.draw_series(LineSeries::new(
        [(x, y.0), (x, y.1)],
        PALETTE[1].stroke_width(3),
    ))
    .map_err(e)?
    .label(name.to_string())
    .legend(|(x, y)| PathElement::new([(x, y), (x + 22, y)], PALETTE[1].stroke_width(3)));
    Ok(())
}

/// A limit line: value and legend text.
pub type Limit<'a> = Option<(f64, &'a str)>;

/// Histogram of `values` (40 bins) with an optional vertical limit line.
pub fn histogram_png(
    path: &Path,
    title: &str,
    x_label: &str,
    values: &[f64],
    limit: Limit,
) -> Result<()> {
    let (mut lo, mut hi) = bounds(values);
    if let Some((l, _)) = limit {
        lo = lo.min(l);
        hi = hi.max(l);
    }
    let pad = 0.04 * (hi - lo);
    let (lo, hi) = (lo - pad, hi + pad);
    let bins = 40usize;
    let w = (hi - lo) / bins as f64;
    let mut counts = vec![0u64; bins];
    for &v in values.iter().filter(|v| v.is_finite()) {
        counts[(((v - lo) / w) as usize).min(bins - 1)] += 1;
    }
    let n = values.iter().filter(|v| v.is_finite()).count().max(1) as f64;
    let dens: Vec<f64> = counts.iter().map(|&c| c as f64 / n * 100.0).collect();
    let top = dens.iter().copied().fold(0.0, f64::max) * 1.12 + 1e-9;
    render(path, (900, 520), |root| {
        let mut c = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 22))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(70)
            .build_cartesian_2d(lo..hi, 0.0..top)
            .map_err(e)?;
        c.configure_mesh()
            .x_desc(x_label)
            .y_desc("share of samples per bin [%]")
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .light_line_style(RGBColor(235, 235, 235))
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .draw()
            .map_err(e)?;
        c.draw_series(dens.iter().enumerate().map(|(i, &d)| {
            let x0 = lo + i as f64 * w;
            Rectangle::new([(x0, 0.0), (x0 + w, d)], PALETTE[0].mix(0.75).filled())
        }))
        .map_err(e)?
        .label(format!("{} samples", n as u64))
        .legend(|(x, y)| {
            Rectangle::new([(x, y - 6), (x + 18, y + 6)], PALETTE[0].mix(0.75).filled())
        });
        if let Some((l, name)) = limit {
            limit_line(&mut c, l, (0.0, top), name)?;
        }
        legend_box(&mut c, SeriesLabelPosition::UpperRight)
    })
}

/// Exceedance curve `P(X > x)` on a log axis, with an optional limit line.
pub fn exceedance_png(
    path: &Path,
    title: &str,
    x_label: &str,
    values: &[f64],
    limit: Limit,
) -> Result<()> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let n = v.len().max(1) as f64;
    let floor = 0.5 / n;
    let pts: Vec<(f64, f64)> = v
        .iter()
        .enumerate()
        .map(|(i, &x)| (x, ((n - i as f64 - 1.0) / n).max(floor)))
        .collect();
    let (mut lo, mut hi) = bounds(&v);
    if let Some((l, _)) = limit {
        lo = lo.min(l);
        hi = hi.max(l);
    }
    let pad = 0.04 * (hi - lo);
    render(path, (900, 520), |root| {
        let mut c = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 22))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(80)
            .build_cartesian_2d((lo - pad)..(hi + pad), (floor * 0.8..1.2f64).log_scale())
            .map_err(e)?;
        c.configure_mesh()
            .x_desc(x_label)
            .y_desc("probability of exceedance per start")
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .light_line_style(RGBColor(235, 235, 235))
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()
            .map_err(e)?;
        c.draw_series(LineSeries::new(
            pts.iter().copied(),
            PALETTE[0].stroke_width(2),
        ))
        .map_err(e)?
        .label(format!("1 - CDF, {} samples (floor 1/2N)", n as u64))
        .legend(|(x, y)| PathElement::new([(x, y), (x + 22, y)], PALETTE[0].stroke_width(3)));
        if let Some((l, name)) = limit {
            limit_line(&mut c, l, (floor * 0.8, 1.2), name)?;
        }
        legend_box(&mut c, SeriesLabelPosition::UpperRight)
    })
}

fn viridis(t: f64) -> RGBColor {
    use plotters::style::colors::colormaps::{ColorMap, ViridisRGB};
    ViridisRGB.get_color(t.clamp(0.0, 1.0))
}

/// Line segments of the level-`level` contour of `z[ix][iy]` on the grid `xs x ys`
/// (marching squares, linear interpolation on cell edges).
pub fn contour(xs: &[f64], ys: &[f64], z: &[Vec<f64>], level: f64) -> Vec<[(f64, f64); 2]> {
    let mut segs = Vec::new();
    for i in 0..xs.len().saturating_sub(1) {
        for j in 0..ys.len().saturating_sub(1) {
            let corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
            let mut pts = Vec::new();
            for k in 0..4 {
                let (a, b) = (corners[k], corners[(k + 1) % 4]);
                let (za, zb) = (z[a.0][a.1] - level, z[b.0][b.1] - level);
                if (za < 0.0) != (zb < 0.0) {
                    let t = za / (za - zb);
                    let p = |c: (usize, usize)| (xs[c.0], ys[c.1]);
                    let (pa, pb) = (p(a), p(b));
                    pts.push((pa.0 + t * (pb.0 - pa.0), pa.1 + t * (pb.1 - pa.1)));
                }
            }
            if pts.len() == 2 {
                segs.push([pts[0], pts[1]]);
            } else if pts.len() == 4 {
                segs.push([pts[0], pts[1]]);
                segs.push([pts[2], pts[3]]);
            }
        }
    }
    segs
}

/// Heatmap of `z[ix][iy]` over `xs` (linear) x `ys` (log), with a colour bar, the contour
/// `z = level` and a marked point.
#[allow(clippy::too_many_arguments)]
pub fn heatmap_png(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    xs: &[f64],
    ys: &[f64],
    z: &[Vec<f64>],
    z_label: &str,
    level: Option<(f64, &str)>,
    mark: Option<(f64, f64, &str)>,
) -> Result<()> {
    let flat: Vec<f64> = z.iter().flatten().copied().collect();
    let (zlo, zhi) = bounds(&flat);
    // Cell edges halfway between grid points (geometric in y).
    let edges = |v: &[f64], log: bool| -> Vec<f64> {
        let m = |a: f64, b: f64| if log { (a * b).sqrt() } else { 0.5 * (a + b) };
        let mut out = vec![if log {
            v[0] * v[0] / m(v[0], v[1])
        } else {
            2.0 * v[0] - m(v[0], v[1])
        }];
        for k in 0..v.len() - 1 {
            out.push(m(v[k], v[k + 1]));
        }
        let n = v.len();
        out.push(if log {
            v[n - 1] * v[n - 1] / m(v[n - 2], v[n - 1])
        } else {
            2.0 * v[n - 1] - m(v[n - 2], v[n - 1])
        });
        out
    };
    let (xe, ye) = (edges(xs, false), edges(ys, true));
    // The y axis is drawn in log2 coordinates with ticks at powers of two.
    let l2 = |v: f64| v.log2();
    let ye: Vec<f64> = ye.iter().map(|&v| l2(v)).collect();
    let ys_l: Vec<f64> = ys.iter().map(|&v| l2(v)).collect();
    render(path, (1000, 640), |root| {
        let (main, bar) = root.split_horizontally(860);
        let mut c = ChartBuilder::on(&main)
            .caption(title, ("sans-serif", 21))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(xe[0]..xe[xe.len() - 1], ye[0]..ye[ye.len() - 1])
            .map_err(e)?;
        let y_ticks = (ye[ye.len() - 1].floor() - ye[0].ceil()) as usize + 1;
        c.configure_mesh()
            .disable_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .y_labels(y_ticks.max(2) * 2 - 1)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| {
                if (v - v.round()).abs() < 1e-6 {
                    tick(2f64.powf(v.round()))
                } else {
                    String::new()
                }
            })
            .draw()
            .map_err(e)?;
        let mut cells = Vec::new();
        for (i, row) in z.iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                let t = (v - zlo) / (zhi - zlo);
                cells.push(Rectangle::new(
                    [(xe[i], ye[j]), (xe[i + 1], ye[j + 1])],
                    viridis(t).filled(),
                ));
            }
        }
        c.draw_series(cells).map_err(e)?;
        if let Some((lvl, name)) = level {
            let segs = contour(xs, &ys_l, z, lvl);
            if segs.is_empty() {
                // Keep the baseline in the legend even where the map never reaches it.
                c.draw_series(std::iter::once(PathElement::new(
                    Vec::<(f64, f64)>::new(),
                    ShapeStyle::from(&WHITE),
                )))
                .map_err(e)?
                .label(format!("{name} (not reached on this map)"))
                .legend(|(x, y)| {
                    PathElement::new(
                        [(x, y), (x + 22, y)],
                        ShapeStyle::from(&BLACK).stroke_width(3),
                    )
                });
            }
            let style = ShapeStyle::from(&BLACK).stroke_width(3);
            let mut first = true;
            for s in segs {
                let d = c.draw_series(LineSeries::new(s, style)).map_err(e)?;
                if first {
                    d.label(name.to_string()).legend(move |(x, y)| {
                        PathElement::new(
                            [(x, y), (x + 22, y)],
                            ShapeStyle::from(&BLACK).stroke_width(3),
                        )
                    });
                    first = false;
                }
            }
        }
        if let Some((mx, my, name)) = mark {
            c.draw_series(std::iter::once(Cross::new(
                (mx, l2(my)),
                9,
                ShapeStyle::from(&RED).stroke_width(3),
            )))
            .map_err(e)?
            .label(name.to_string())
            .legend(|(x, y)| Cross::new((x + 10, y), 6, ShapeStyle::from(&RED).stroke_width(3)));
        }
        legend_box(&mut c, SeriesLabelPosition::UpperRight)?;
        // Colour bar.
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(60)
            .margin_bottom(66)
            .margin_right(8)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..1.0, zlo..zhi)
            .map_err(e)?;
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(z_label)
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 14))
            .y_label_formatter(&|v| tick(*v))
            .draw()
            .map_err(e)?;
        let steps = 100;
        cb.draw_series((0..steps).map(|k| {
            let a = zlo + (zhi - zlo) * k as f64 / steps as f64;
            let b = zlo + (zhi - zlo) * (k + 1) as f64 / steps as f64;
            Rectangle::new(
                [(0.0, a), (1.0, b)],
                viridis(k as f64 / (steps - 1) as f64).filled(),
            )
        }))
        .map_err(e)?;
        Ok(())
    })
}

/// One bar of a horizontal bar chart: label, value, interval, second value (drawn as a marker).
#[derive(Clone, Debug)]
pub struct Bar {
    /// Label on the y axis.
    pub label: String,
    /// Bar length.
    pub value: f64,
    /// Whisker `(lo, hi)`.
    pub interval: Option<(f64, f64)>,
    /// A second value drawn as a dot (e.g. S1 next to ST).
    pub marker: Option<f64>,
}

/// Horizontal bars, first bar on top (a tornado chart when sorted by value).
pub fn bars_png(
    path: &Path,
    title: &str,
    x_label: &str,
    bars: &[Bar],
    legend: (&str, Option<&str>),
) -> Result<()> {
    let n = bars.len().max(1);
    let hi = bars
        .iter()
        .flat_map(|b| {
            [
                b.value,
                b.interval.map_or(0.0, |i| i.1),
                b.marker.unwrap_or(0.0),
            ]
        })
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max)
        * 1.08
        + 1e-12;
    let lo = bars
        .iter()
        .flat_map(|b| [b.value, b.interval.map_or(0.0, |i| i.0)])
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::min);
    let label_w = bars.iter().map(|b| b.label.len()).max().unwrap_or(10) as u32 * 8 + 20;
    let height = 140 + 34 * n as u32;
    let labels: Vec<String> = bars.iter().map(|b| b.label.clone()).collect();
    render(path, (1000, height), |root| {
        let mut c = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 21))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(label_w.min(420))
            .build_cartesian_2d(lo..hi, -0.5..(n as f64 - 0.5))
            .map_err(e)?;
        c.configure_mesh()
            .disable_y_mesh()
            .y_labels(n)
            .x_desc(x_label)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .light_line_style(RGBColor(235, 235, 235))
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| {
                let k = v.round();
                if (v - k).abs() > 1e-6 || k < 0.0 {
                    return String::new();
                }
                labels.get(n - 1 - k as usize).cloned().unwrap_or_default()
            })
            .draw()
            .map_err(e)?;
        let y = |i: usize| (n - 1 - i) as f64;
        c.draw_series(bars.iter().enumerate().map(|(i, b)| {
            Rectangle::new(
                [(0.0, y(i) - 0.32), (b.value, y(i) + 0.32)],
                PALETTE[0].mix(0.8).filled(),
            )
        }))
        .map_err(e)?
        .label(legend.0.to_string())
        .legend(|(x, y)| {
            Rectangle::new([(x, y - 6), (x + 18, y + 6)], PALETTE[0].mix(0.8).filled())
        });
        for (i, b) in bars.iter().enumerate() {
            if let Some((l, h)) = b.interval {
                c.draw_series(LineSeries::new(
                    [(l, y(i)), (h, y(i))],
                    BLACK.stroke_width(2),
                ))
                .map_err(e)?;
                for x in [l, h] {
                    c.draw_series(LineSeries::new(
                        [(x, y(i) - 0.15), (x, y(i) + 0.15)],
                        BLACK.stroke_width(2),
                    ))
                    .map_err(e)?;
                }
            }
        }
        if let Some(name) = legend.1 {
            c.draw_series(bars.iter().enumerate().filter_map(|(i, b)| {
                b.marker
                    .map(|m| Circle::new((m, y(i)), 6, PALETTE[1].filled()))
            }))
            .map_err(e)?
            .label(name.to_string())
            .legend(|(x, y)| Circle::new((x + 9, y), 5, PALETTE[1].filled()));
        }
        legend_box(&mut c, SeriesLabelPosition::LowerRight)
    })
}

/// A natural frequency's spread across the samples [Hz]: (p01, p50, p99).
pub type Spread = (f64, f64, f64);

/// The interference (Campbell) diagram of a start-up: the excitation `2 s f_l` against speed,
/// each natural frequency as its sampled p01-p99 band with the median line, and the API 617
/// +-10 % bands around 1x and 2x line frequency and 1x running speed.
pub fn campbell_png(
    path: &Path,
    title: &str,
    line_hz: f64,
    running_hz: f64,
    modes: &[Spread],
) -> Result<()> {
    let f_top = 2.0 * line_hz * 1.15;
    render(path, (1000, 620), |root| {
        let mut c = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 21))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..1.0, 0.0..f_top)
            .map_err(e)?;
        c.configure_mesh()
            .x_desc("motor speed [p.u. of synchronous]")
            .y_desc("frequency [Hz]")
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .light_line_style(RGBColor(235, 235, 235))
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .draw()
            .map_err(e)?;
        let bands = [
            (line_hz, "1x line"),
            (2.0 * line_hz, "2x line"),
            (running_hz, "1x running speed"),
        ];
        let mut first = true;
        for (f, _) in bands {
            let d = c
                .draw_series(std::iter::once(Rectangle::new(
                    [(0.0, 0.9 * f), (1.0, (1.1 * f).min(f_top))],
                    RGBColor(255, 190, 120).mix(0.35).filled(),
                )))
                .map_err(e)?;
            if first {
                d.label("API 617 +-10 % of 1x/2x line, 1x running")
                    .legend(|(x, y)| {
                        Rectangle::new(
                            [(x, y - 6), (x + 18, y + 6)],
                            RGBColor(255, 190, 120).mix(0.6).filled(),
                        )
                    });
                first = false;
            }
        }
        for (name, f) in bands.iter().map(|(f, n)| (n, f)) {
            c.draw_series(std::iter::once(Text::new(
                name.to_string(),
                (0.01, *f * 1.0 + 0.012 * f_top),
                ("sans-serif", 13).into_font().color(&RGBColor(150, 80, 0)),
            )))
            .map_err(e)?;
        }
        for (k, &(lo, mid, hi)) in modes.iter().enumerate() {
            let col = PALETTE[(k + 2) % PALETTE.len()];
            c.draw_series(std::iter::once(Rectangle::new(
                [(0.0, lo), (1.0, hi)],
                col.mix(0.3).filled(),
            )))
            .map_err(e)?;
            c.draw_series(LineSeries::new(
                [(0.0, mid), (1.0, mid)],
                col.stroke_width(2),
            ))
            .map_err(e)?
            .label(format!(
                "mode {}: {} Hz (p01-p99 {}-{})",
                k + 1,
                tick(mid),
                tick(lo),
                tick(hi)
            ))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 22, y)], col.stroke_width(3)));
        }
        c.draw_series(LineSeries::new(
            [(0.0, 2.0 * line_hz), (1.0, 0.0)],
            PALETTE[1].stroke_width(3),
        ))
        .map_err(e)?
        .label("excitation 2 x slip frequency")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 22, y)], PALETTE[1].stroke_width(3)));
        legend_box(&mut c, SeriesLabelPosition::UpperRight)
    })
}

/// `torsim motor --plot`: the average and the pulsating (twice slip frequency) torque against
/// speed at locked slips, the windings' beside the torque-speed curves (the form of the
/// paper's Fig. 5), and the windings' stator current.
pub fn motor_png(path: &Path, r: &crate::analysis::MotorReport) -> Result<()> {
    use super::plot::{panels_png, Panel, Series};
    let pts = |f: &dyn Fn(&crate::analysis::MotorPoint) -> Option<f64>| -> Vec<(f64, f64)> {
        r.points
            .iter()
            .filter_map(|p| f(p).map(|y| (p.speed_pu, y)))
            .collect()
    };
    let windings = format!("{} (windings, locked slip)", r.model);
    let mut avg = vec![Series::line(
        "curves model",
        pts(&|p| Some(p.curves_average_pct)),
        PALETTE[5],
    )];
    let mut osc = vec![Series::line(
        "curves model",
        pts(&|p| Some(p.curves_oscillating_pct)),
        PALETTE[5],
    )];
    let mut panels = vec![];
    if r.windings.is_some() {
        avg.insert(
            0,
            Series::line(&windings, pts(&|p| p.windings_average_pct), PALETTE[0]),
        );
        osc.insert(
            0,
            Series::line(&windings, pts(&|p| p.windings_pulsating_pct), PALETTE[1]),
        );
    }
    panels.push(Panel {
        caption: "average torque".into(),
        y_label: "torque [% T_r]".into(),
        series: avg,
        y_range: None,
    });
    panels.push(Panel {
        caption: "pulsating torque at twice slip frequency (amplitude)".into(),
        y_label: "torque [% T_r]".into(),
        series: osc,
        y_range: None,
    });
    if r.windings.is_some() {
        panels.push(Panel {
            caption: "stator current at line frequency (amplitude)".into(),
            y_label: "current [p.u. of rated]".into(),
            series: vec![Series::line(
                &windings,
                pts(&|p| p.windings_current_pu),
                PALETTE[2],
            )],
            y_range: None,
        });
    }
    panels_png(
        path,
        &format!("{}: motor torque against speed", r.scenario),
        "motor speed [p.u. of synchronous]",
        &panels,
        1000,
    )
}
