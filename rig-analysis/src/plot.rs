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

/// At most this many points and a curve of `panels_xy` gets a marker at each.
pub const FEW_POINTS: usize = 40;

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
            let color = colors[k % colors.len()];
            let pts = || t.iter().copied().zip(y.iter().copied());
            curve(&mut chart, pts(), color, name, path)?;
            if t.len() <= FEW_POINTS {
                // A curve of few points is a set of computed values, not a sampled signal:
                // each is marked, so that two points do not read as a measured line.
                let dots =
                    pts().filter(|p| p.1.is_finite()).map(|p| Circle::new(p, 4, color.filled()));
                chart.draw_series(dots).map_err(|e| plot_err(path, e))?;
            }
        }
        legend(&mut chart, SeriesLabelPosition::MiddleRight, path)?;
    }
    root.present().map_err(|e| plot_err(path, e))
}

/// One latency histogram on the plot: its buckets as runs of adjacent non-empty ones, (µs,
/// count) each (a gap where buckets are empty, so no line crosses latencies nothing had), the
/// tail's marks (p99.9 and max, µs), its colour and whether it is drawn dashed (the second
/// run of a comparison).
pub struct HistCurve {
    pub name: String,
    pub runs: Vec<Vec<(f64, f64)>>,
    pub p99_9_us: f64,
    pub max_us: f64,
    pub color: usize,
    pub dashed: bool,
}

const COLORS: [RGBColor; 6] = [
    RGBColor(200, 30, 30),
    RGBColor(20, 80, 200),
    RGBColor(30, 150, 60),
    RGBColor(220, 140, 0),
    RGBColor(120, 40, 160),
    RGBColor(90, 90, 90),
];

/// The count drawn at latency `x` on `c`: that of the last bucket at or below it.
fn count_at(c: &HistCurve, x: f64) -> f64 {
    c.runs.iter().flatten().rev().find(|p| p.0 <= x * (1.0 + 1e-9)).map_or(1.0, |p| p.1)
}

/// Latency histograms as cyclictest users read them: count on a log axis against the
/// latency in µs on a log axis, one curve per figure, each with its p99.9 (triangle) and its
/// maximum (cross) marked, so that the tail reads off the plot.
pub fn histograms(path: &Path, title: &str, curves: &[HistCurve]) -> Result<(), RigError> {
    use plotters::coord::combinators::IntoLogRange;
    ensure_font();
    let root = BitMapBackend::new(path, (900, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let points = || curves.iter().flat_map(|c| c.runs.iter().flatten());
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
        .x_desc("latency (µs, log scale); ▲ p99.9, ✕ max")
        .y_desc("count (log scale)")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| plot_err(path, e))?;
    for c in curves.iter().filter(|c| !c.runs.is_empty()) {
        let color = COLORS[c.color % COLORS.len()];
        let style = color.stroke_width(2);
        for (k, run) in c.runs.iter().enumerate() {
            if let [alone] = run.as_slice() {
                // A bucket between empty ones: a dot, which a line of one point would not draw.
                chart
                    .draw_series([Circle::new(*alone, 3, color.filled())])
                    .map_err(|e| plot_err(path, e))?;
            }
            let drawn = if c.dashed {
                chart.draw_series(DashedLineSeries::new(run.iter().copied(), 6, 4, style))
            } else {
                chart.draw_series(LineSeries::new(run.iter().copied(), style))
            }
            .map_err(|e| plot_err(path, e))?;
            if k == 0 {
                let dashed = c.dashed;
                drawn.label(c.name.as_str()).legend(move |(x, y)| {
                    let to = if dashed { x + 8 } else { x + 18 };
                    PathElement::new(vec![(x, y), (to, y)], style)
                });
            }
        }
        let (p, m) = (c.p99_9_us, c.max_us);
        chart
            .draw_series([TriangleMarker::new((p, count_at(c, p)), 7, color.filled())])
            .map_err(|e| plot_err(path, e))?;
        chart
            .draw_series([Cross::new((m, count_at(c, m)), 7, color.stroke_width(2))])
            .map_err(|e| plot_err(path, e))?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight, path)?;
    root.present().map_err(|e| plot_err(path, e))
}

/// An instant marked on a timeline: a vertical line on every row, labelled on the first.
pub struct Mark {
    pub t: f64,
    pub label: String,
    /// 0: a fault, 1: the watchdog, 2: an overrun, 3: anything else.
    pub kind: usize,
}

/// One row of a timeline: a y label and named (t, y) series over the shared time axis.
pub struct Row<'a> {
    pub y_label: String,
    pub series: Vec<(&'a str, &'a [f64], &'a [f64])>,
}

const MARK_COLORS: [RGBColor; 4] =
    [RGBColor(200, 30, 30), RGBColor(220, 140, 0), RGBColor(120, 40, 160), RGBColor(90, 90, 90)];

/// Rows stacked over one time axis `t_range` (s), the marks drawn across every row: what
/// happened when, beside what the signals did.
pub fn timeline(
    path: &Path,
    title: &str,
    t_range: (f64, f64),
    rows: &[Row],
    marks: &[Mark],
) -> Result<(), RigError> {
    ensure_font();
    let (t_lo, t_hi) =
        if t_range.0 < t_range.1 && t_range.1.is_finite() { t_range } else { (0.0, 1.0) };
    let root =
        BitMapBackend::new(path, (1280, 60 + 260 * rows.len().max(1) as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(|e| plot_err(path, e))?;
    let areas = root.split_evenly((rows.len().max(1), 1));
    for (k, (area, row)) in areas.iter().zip(rows).enumerate() {
        let (mut y_lo, mut y_hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in row.series.iter().flat_map(|s| s.2.iter()).filter(|v| v.is_finite()) {
            y_lo = y_lo.min(*v);
            y_hi = y_hi.max(*v);
        }
        if y_lo.partial_cmp(&y_hi) != Some(std::cmp::Ordering::Less) {
            let c = if y_lo.is_finite() { y_lo } else { 0.0 };
            (y_lo, y_hi) = (c.min(0.0) - 1.0, c.max(0.0) + 1.0);
        }
        let pad = 0.08 * (y_hi - y_lo);
        let (y_lo, y_hi) = (y_lo - pad, y_hi + pad);
        let mut chart = ChartBuilder::on(area)
            .margin(10)
            .x_label_area_size(32)
            .y_label_area_size(64)
            .build_cartesian_2d(t_lo..t_hi, y_lo..y_hi)
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .max_light_lines(2)
            .x_desc("t (s)")
            .y_desc(row.y_label.as_str())
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        for (i, m) in marks.iter().enumerate() {
            let c = MARK_COLORS[m.kind.min(3)];
            // Labels of nearby marks on three heights, so that they do not print over each
            // other.
            let label_y = y_hi - (i % 3) as f64 * 0.07 * (y_hi - y_lo);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(m.t, y_lo), (m.t, y_hi)],
                    c.mix(0.7).stroke_width(1),
                )))
                .map_err(|e| plot_err(path, e))?;
            if k == 0 {
                chart
                    .draw_series(std::iter::once(Text::new(
                        m.label.clone(),
                        (m.t, label_y),
                        ("sans-serif", 13).into_font().color(&c),
                    )))
                    .map_err(|e| plot_err(path, e))?;
            }
        }
        for (j, (name, t, y)) in row.series.iter().enumerate() {
            let pts = t.iter().copied().zip(y.iter().copied()).filter(|p| p.1.is_finite());
            curve(&mut chart, pts, COLORS[j % COLORS.len()], name, path)?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight, path)?;
    }
    root.present().map_err(|e| plot_err(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The red pixels' tallest column left of the legend: a horizontal line of width 2 is 2-3
    /// pixels tall, a marker of radius 4 about 9.
    fn tallest_red_column(png_path: &Path) -> usize {
        let decoder = png::Decoder::new(std::fs::File::open(png_path).unwrap());
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        let (w, h, px) = (info.width as usize, info.height as usize, info.color_type.samples());
        let red = |x: usize, y: usize| buf[(y * w + x) * px..][..3] == [200, 30, 30];
        (0..w / 2).map(|x| (0..h).filter(|&y| red(x, y)).count()).max().unwrap()
    }

    #[test]
    fn a_curve_of_few_points_has_a_marker_at_each_and_a_signal_has_none() {
        let dir = std::env::temp_dir().join(format!("rig-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let draw = |n: usize, name: &str| {
            let x: Vec<f64> = (0..n).map(|i| i as f64).collect();
            let y = vec![2.0; n];
            let series = vec![("h", x.as_slice(), y.as_slice())];
            let path = dir.join(name);
            panels_xy(&path, "boost", "h (ms)", &[Panel { title: "t".into(), series }]).unwrap();
            tallest_red_column(&path)
        };
        let two = draw(2, "two.png");
        let many = draw(FEW_POINTS + 1, "many.png");
        assert!(two >= 7, "a two-point curve's markers: {two} px tall");
        assert!(many <= 4, "a sampled signal is a line only: {many} px tall");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
