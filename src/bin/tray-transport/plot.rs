//! PNG figures: panels of labelled curves with units, rendered with an embedded font.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

/// One curve.
pub struct Series {
    pub label: String,
    pub color: RGBColor,
    pub points: Vec<(f64, f64)>,
}

/// A horizontal reference line (a limit).
pub struct Limit {
    pub label: String,
    pub value: f64,
    pub color: RGBColor,
}

/// One panel: curves over a common x axis.
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub limits: Vec<Limit>,
    /// Draw points instead of lines.
    pub markers: bool,
}

/// Planner colours used in every figure.
pub const SAMPLING: RGBColor = RGBColor(31, 119, 180);
pub const DP: RGBColor = RGBColor(214, 39, 40);
pub const SCURVE: RGBColor = RGBColor(44, 160, 44);
pub const MPC: RGBColor = RGBColor(23, 190, 207);
pub const OPTIMAL: RGBColor = RGBColor(20, 20, 20);
pub const LIMIT: RGBColor = RGBColor(90, 90, 90);
pub const EDGE: RGBColor = RGBColor(255, 127, 14);
/// Colours of the sampling planner's cases A, B, C, D (distinct from the planner colours).
pub const CASES: [RGBColor; 4] = [RGBColor(148, 103, 189), RGBColor(140, 86, 75), RGBColor(227, 119, 194), RGBColor(188, 189, 34)];

pub fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // Embedded DejaVu Sans: text renders without any system font.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

/// Renders panels on a grid of `columns` columns into a PNG file.
pub fn render(path: &Path, title: &str, panels: &[Panel], columns: usize) -> Result<(), String> {
    register_fonts();
    let rows = panels.len().div_ceil(columns);
    let (w, h) = (800 * columns as u32, 420 * rows as u32 + 60);
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    let err = |e: &dyn std::fmt::Display| format!("plot {}: {e}", path.display());
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let root = root.titled(title, ("sans-serif", 30).into_font().style(FontStyle::Bold)).map_err(|e| err(&e))?;
    let areas = root.split_evenly((rows, columns));
    for (panel, area) in panels.iter().zip(areas.iter()) {
        draw_panel(panel, area).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

fn bounds(panel: &Panel) -> ((f64, f64), (f64, f64)) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for s in &panel.series {
        for &(x, y) in &s.points {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    for l in &panel.limits {
        y0 = y0.min(l.value);
        y1 = y1.max(l.value);
    }
    if !x0.is_finite() {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    if x1 - x0 < 1e-12 {
        x1 = x0 + 1.0;
    }
    let pad = ((y1 - y0) * 0.08).max(1e-9);
    ((x0, x1), (y0 - pad, y1 + pad))
}

fn draw_panel<DB: DrawingBackend>(panel: &Panel, area: &DrawingArea<DB, plotters::coord::Shift>) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let ((x0, x1), (y0, y1)) = bounds(panel);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(&panel.x_label)
        .y_desc(&panel.y_label)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for l in &panel.limits {
        let color = l.color;
        let drawn = chart.draw_series(DashedLineSeries::new(vec![(x0, l.value), (x1, l.value)], 8, 5, color.stroke_width(2)))?;
        if !l.label.is_empty() {
            drawn.label(&l.label).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
    }
    for s in &panel.series {
        let color = s.color;
        let drawn = if panel.markers {
            chart.draw_series(s.points.iter().map(|&p| Circle::new(p, 4, color.filled())))?
        } else {
            chart.draw_series(LineSeries::new(s.points.iter().copied(), color.stroke_width(2)))?
        };
        drawn.label(&s.label).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    Ok(())
}
