//! Stability maps: one PNG per controller and placement, tau against eps, each cell coloured
//! by its verdict and labelled with its ripple, the certified region outlined.

use plotters::prelude::*;
use rig_analysis::plot::ensure_font;
use rig_analysis::verdict::Class;
use rig_vocab::RigError;
use std::path::Path;

/// One cell of a map.
pub struct MapCell {
    pub row: usize,
    pub col: usize,
    /// None: the run failed to give a verdict.
    pub class: Option<Class>,
    pub ripple: f64,
    pub certified: bool,
}

pub fn color(c: Option<Class>) -> RGBColor {
    match c {
        Some(Class::Stable) => RGBColor(90, 170, 100),
        Some(Class::LimitCycle) => RGBColor(240, 170, 60),
        Some(Class::Unstable) => RGBColor(205, 60, 55),
        Some(Class::Bounded) => RGBColor(160, 160, 160),
        None => RGBColor(70, 70, 70),
    }
}

pub fn draw(
    path: &Path,
    title: &str,
    rows: &[String],
    cols: &[String],
    cells: &[MapCell],
) -> Result<(), RigError> {
    ensure_font();
    let err =
        |e: &dyn std::fmt::Display| RigError::run(format!("{}: cannot draw: {e}", path.display()));
    let (cw, ch, left, top) = (96i32, 40i32, 110i32, 64i32);
    let w = (left + cw * cols.len() as i32 + 30) as u32;
    let h = (top + ch * rows.len() as i32 + 110) as u32;
    let root = BitMapBackend::new(path, (w.max(560), h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let font = |size: i32| ("sans-serif", size).into_font();
    root.draw_text(title, &font(18).color(&BLACK), (12, 12)).map_err(|e| err(&e))?;
    root.draw_text("tau (ms) \\ eps", &font(14).color(&BLACK), (12, top - 22))
        .map_err(|e| err(&e))?;
    for (j, c) in cols.iter().enumerate() {
        let x = left + cw * j as i32 + cw / 2 - 4 * c.len() as i32;
        root.draw_text(c, &font(14).color(&BLACK), (x, top - 22)).map_err(|e| err(&e))?;
    }
    for (i, r) in rows.iter().enumerate() {
        let y = top + ch * i as i32 + ch / 2 - 7;
        root.draw_text(r, &font(14).color(&BLACK), (24, y)).map_err(|e| err(&e))?;
    }
    let rect = |i: usize, j: usize| {
        let (x, y) = (left + cw * j as i32, top + ch * i as i32);
        ((x, y), (x + cw, y + ch))
    };
    for c in cells {
        let (a, b) = rect(c.row, c.col);
        root.draw(&Rectangle::new([a, b], color(c.class).filled())).map_err(|e| err(&e))?;
        root.draw(&Rectangle::new([a, b], WHITE.stroke_width(1))).map_err(|e| err(&e))?;
        let label = if c.ripple.is_finite() { format!("{:.3}", c.ripple) } else { "-".to_string() };
        root.draw_text(&label, &font(13).color(&BLACK), (a.0 + 22, a.1 + 13))
            .map_err(|e| err(&e))?;
    }
    // The certified region is a block of columns over all rows; outline its bounding box.
    let cert: Vec<&MapCell> = cells.iter().filter(|c| c.certified).collect();
    if !cert.is_empty() {
        let (r0, r1) = cert.iter().fold((usize::MAX, 0), |a, c| (a.0.min(c.row), a.1.max(c.row)));
        let (c0, c1) = cert.iter().fold((usize::MAX, 0), |a, c| (a.0.min(c.col), a.1.max(c.col)));
        let (a, _) = rect(r0, c0);
        let (_, b) = rect(r1, c1);
        for k in 0..3 {
            root.draw(&Rectangle::new(
                [(a.0 + k, a.1 + k), (b.0 - k, b.1 - k)],
                BLACK.stroke_width(1),
            ))
            .map_err(|e| err(&e))?;
        }
    }
    let ly = top + ch * rows.len() as i32 + 16;
    let legend = [
        (Some(Class::Stable), "stable"),
        (Some(Class::LimitCycle), "limit cycle"),
        (Some(Class::Unstable), "unstable"),
        (None, "no verdict"),
    ];
    for (k, (c, name)) in legend.iter().enumerate() {
        let x = 12 + 130 * k as i32;
        root.draw(&Rectangle::new([(x, ly), (x + 16, ly + 16)], color(*c).filled()))
            .map_err(|e| err(&e))?;
        root.draw_text(name, &font(14).color(&BLACK), (x + 22, ly + 1)).map_err(|e| err(&e))?;
    }
    root.draw_text(
        "cell text: ripple RMS of T_sen (N·m); black frame: the certificate's region",
        &font(13).color(&BLACK),
        (12, ly + 30),
    )
    .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}
