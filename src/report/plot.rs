//! Figures: stacked line-chart panels rendered to PNG with plotters' bitmap backend and a
//! bundled font (DejaVu Sans, `assets/`), so plots work on a machine without fonts.

use crate::error::Result;
use crate::io::write_atomic_with;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();
const FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

pub(crate) fn ensure_font() {
    FONT.call_once(|| {
        // The bundled font is valid; if registration failed, text would be missing, not wrong.
        let _ = register_font("sans-serif", FontStyle::Normal, FONT_BYTES);
    });
}

/// A palette that stays distinguishable in print.
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(90, 90, 90),
];

/// One curve.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text (empty: no legend entry).
    pub name: String,
    /// `(x, y)` points.
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub color: RGBColor,
    /// Draw markers at the points instead of a line.
    pub markers: bool,
}

impl Series {
    /// A line series.
    pub fn line(name: &str, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Self {
            name: name.into(),
            points,
            color,
            markers: false,
        }
    }
    /// A marker series.
    pub fn markers(name: &str, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Self {
            name: name.into(),
            points,
            color,
            markers: true,
        }
    }
}

/// One panel of a figure.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    /// Panel caption.
    pub caption: String,
    /// Y axis label with unit.
    pub y_label: String,
    /// Curves.
    pub series: Vec<Series>,
    /// Fixed y range (auto when `None`).
    pub y_range: Option<(f64, f64)>,
}

fn range(panel: &Panel, x: bool) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for s in &panel.series {
        for &(px, py) in &s.points {
            let v = if x { px } else { py };
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        return (lo - 0.5, hi + 0.5);
    }
    if x {
        (lo, hi)
    } else {
        let pad = 0.06 * (hi - lo);
        (lo - pad, hi + pad)
    }
}

/// Axis tick text: at most three decimals, trailing zeros and a negative zero removed.
pub fn tick(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// Renders panels stacked vertically, sharing the x label, to a PNG at `path` (atomically).
pub fn panels_png(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[Panel],
    width: u32,
) -> Result<()> {
    ensure_font();
    let height = 90 + 260 * panels.len() as u32;
    write_atomic_with(path, |tmp| -> std::result::Result<(), String> {
        let root = BitMapBackend::new(tmp, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let root = root
            .titled(title, ("sans-serif", 24))
            .map_err(|e| e.to_string())?;
        let areas = root.split_evenly((panels.len(), 1));
        for (panel, area) in panels.iter().zip(areas.iter()) {
            let (x0, x1) = range(panel, true);
            let (y0, y1) = panel.y_range.unwrap_or_else(|| range(panel, false));
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.caption, ("sans-serif", 18))
                .margin(12)
                .x_label_area_size(44)
                .y_label_area_size(72)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(&panel.y_label)
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 16))
                .light_line_style(RGBColor(235, 235, 235))
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| tick(*v))
                .draw()
                .map_err(|e| e.to_string())?;
            let mut legend = false;
            for s in &panel.series {
                let color = s.color;
                let style = ShapeStyle::from(&color).stroke_width(2);
                let drawn = if s.markers {
                    chart
                        .draw_series(s.points.iter().map(|&p| Circle::new(p, 5, color.filled())))
                        .map_err(|e| e.to_string())?
                } else {
                    chart
                        .draw_series(LineSeries::new(s.points.iter().copied(), style))
                        .map_err(|e| e.to_string())?
                };
                if !s.name.is_empty() {
                    legend = true;
                    drawn.label(s.name.clone()).legend(move |(x, y)| {
                        PathElement::new(
                            vec![(x, y), (x + 22, y)],
                            ShapeStyle::from(&color).stroke_width(3),
                        )
                    });
                }
            }
            if legend {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperLeft)
                    .label_font(("sans-serif", 14))
                    .background_style(WHITE.mix(0.85))
                    .border_style(RGBColor(160, 160, 160))
                    .draw()
                    .map_err(|e| e.to_string())?;
            }
        }
        root.present().map_err(|e| e.to_string())?;
        Ok(())
    })
}
