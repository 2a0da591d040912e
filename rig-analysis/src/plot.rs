//! PNG plots with plotters, text rendered from a font shipped in the crate (no system fonts).

use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use rig_vocab::RigError;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

/// Registers the shipped font once (every plot calls it first).
pub fn ensure_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../assets/DejaVuSans.ttf");
        // The font is a fixed, valid TTF; a failure here is a build defect.
        let _ = register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

/// One panel: a title and named (t, y) series.
pub struct Panel<'a> {
    pub title: String,
    pub series: Vec<(&'a str, &'a [f64], &'a [f64])>,
}

fn plot_err(path: &Path, e: impl std::fmt::Display) -> RigError {
    RigError::run(format!("{}: cannot draw: {e}", path.display()))
}

/// One named curve in `color`, with its legend entry.
fn curve<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    points: impl IntoIterator<Item = (X::ValueType, Y::ValueType)>,
    color: RGBColor,
    name: &str,
    path: &Path,
) -> Result<(), RigError>
where
    DB: DrawingBackend + 'a,
    X: Ranged,
    Y: Ranged,
    X::ValueType: Clone + 'static,
    Y::ValueType: Clone + 'static,
{
    chart
        .draw_series(LineSeries::new(points, color.stroke_width(2)))
        .map_err(|e| plot_err(path, e))?
        .label(name)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
    Ok(())
}

/// The curves' legend box at `position`.
fn legend<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    position: SeriesLabelPosition,
    path: &Path,
) -> Result<(), RigError>
where
    DB: DrawingBackend + 'a,
    X: Ranged,
    Y: Ranged,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(|e| plot_err(path, e))
}

/// Draws panels side by side, each with its own y range, into a PNG; the x axis is time.
pub fn panels(path: &Path, y_label: &str, panels: &[Panel]) -> Result<(), RigError> {
    panels_xy(path, "t (s)", y_label, panels)
}

/// As [`panels`], with the x axis named `x_label`.
pub fn panels_xy(
    path: &Path,
    x_label: &str,
    y_label: &str,
    panels: &[Panel],
) -> Result<(), RigError> {
    ensure_font();
    let width = 640 * panels.len() as u32;
    let root = BitMapBackend::new(path, (width, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let areas = root.split_evenly((1, panels.len()));
    let colors = [RGBColor(200, 30, 30), RGBColor(20, 80, 200), RGBColor(30, 150, 60)];
    for (area, p) in areas.iter().zip(panels) {
        let (mut y_lo, mut y_hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (_, _, y) in &p.series {
            for v in y.iter().filter(|v| v.is_finite()) {
                y_lo = y_lo.min(*v);
                y_hi = y_hi.max(*v);
            }
        }
        if y_lo == y_hi {
            // A constant curve: a range from zero to it, so that it is drawn inside the frame.
            (y_lo, y_hi) = (y_lo.min(0.0), y_hi.max(0.0));
        }
        if y_lo.partial_cmp(&y_hi) != Some(std::cmp::Ordering::Less) {
            (y_lo, y_hi) = (-1.0, 1.0);
        }
        let pad = 0.05 * (y_hi - y_lo);
        let mut t_lo =
            p.series.iter().filter_map(|s| s.1.first()).fold(f64::INFINITY, |a, &b| a.min(b));
        let mut t_hi =
            p.series.iter().filter_map(|s| s.1.last()).fold(f64::NEG_INFINITY, |a, &b| a.max(b));
        if !(t_lo < t_hi && t_hi.is_finite()) {
            // No data (a run that ended before its first sample): an empty unit frame, since
            // an infinite range would keep the mesh from ever being drawn.
            (t_lo, t_hi) = (0.0, 1.0);
        }
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(t_lo..t_hi, (y_lo - pad)..(y_hi + pad))
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .max_light_lines(2)
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        for (k, (name, t, y)) in p.series.iter().enumerate() {
            let pts = t.iter().copied().zip(y.iter().copied());
            curve(&mut chart, pts, colors[k % colors.len()], name, path)?;
        }
        legend(&mut chart, SeriesLabelPosition::MiddleRight, path)?;
    }
    root.present().map_err(|e| plot_err(path, e))
}

/// Latency histograms as cyclictest users read them: count on a log axis against the
/// latency in µs on a log axis, one curve per figure of (µs, count) points.
pub fn histograms(
    path: &Path,
    title: &str,
    curves: &[(&str, Vec<(f64, f64)>)],
) -> Result<(), RigError> {
    use plotters::coord::combinators::IntoLogRange;
    ensure_font();
    let root = BitMapBackend::new(path, (900, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let points = || curves.iter().flat_map(|(_, c)| c.iter());
    let x_lo = points().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let x_hi = points().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
    let y_hi = points().map(|p| p.1).fold(1.0, f64::max);
    // An empty run still gets a frame: 1 µs to 1 ms.
    let (x_lo, x_hi) = if x_lo < x_hi { (x_lo * 0.8, x_hi * 1.25) } else { (1e-3, 1e3) };
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d((x_lo..x_hi).log_scale(), (0.5..y_hi * 2.0).log_scale())
        .map_err(|e| plot_err(path, e))?;
    chart
        .configure_mesh()
        .x_desc("latency (µs, log scale)")
        .y_desc("count (log scale)")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| plot_err(path, e))?;
    let colors = [
        RGBColor(200, 30, 30),
        RGBColor(20, 80, 200),
        RGBColor(30, 150, 60),
        RGBColor(220, 140, 0),
        RGBColor(120, 40, 160),
        RGBColor(90, 90, 90),
    ];
    for (k, (name, c)) in curves.iter().enumerate().filter(|(_, (_, c))| !c.is_empty()) {
        curve(&mut chart, c.iter().copied(), colors[k % colors.len()], name, path)?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight, path)?;
    root.present().map_err(|e| plot_err(path, e))
}
