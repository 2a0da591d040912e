//! The frontier of the delay-dependent route: for each placement, rate bound and boost, the
//! largest delay bound h it certifies, the assist its law gives, and the delay at which the
//! closed loop actually loses stability in simulation, so the certificate's conservatism is a
//! number (docs/results.md, "Delay-dependent frontier").
//!
//! h is searched on a doubling ladder from [`H_START`] until the LMIs fail twice in a row,
//! then bisected [`BISECTIONS`] times between the largest certified h and the first refusal
//! above it: the reported h is certified, and the next step up was not. The solver does not
//! always agree with monotonicity (with lambda fixed in the time unit h, the problems at two
//! h are not nested, and clarabel can stop short at a small h that a larger one passes):
//! refusals below the reported h are counted in the row, not hidden.

use super::closed_loop::{run, LoopConfig};
use super::metrics::metrics;
use crate::law::Pdc;
use crate::lmi::synth::synthesize_dd;
use eps_design::cert::Certificate;
use eps_design::lmi::delay_dependent::{DelayDependent, Rcc, Saturation};
use eps_design::lmi::design::{Design, DesignPlacement};
use plant_proc::signals::DriverTorque;
use plant_proc::Params;
use rig_analysis::plot::{panels_xy, Panel};
use rig_vocab::{DelayProfile, RigError};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// First delay bound tried (s).
pub const H_START: f64 = 0.5e-3;
/// Largest delay bound tried (s).
pub const H_MAX: f64 = 64e-3;
/// Bisection steps after the ladder brackets the frontier.
pub const BISECTIONS: usize = 2;
/// The descriptor scalar the frontier uses (the best of synth's search at 2 ms).
pub const LAMBDA: f64 = 0.1;
/// Frequencies (Hz) the assist ratio is measured at.
pub const ASSIST_FREQS: [f64; 3] = [0.5, 2.0, 4.0];

/// One row of the frontier.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FrontierRow {
    /// How the current limit enters the certificate (one table per choice).
    #[serde(default)]
    pub saturation: Saturation,
    pub placement: DesignPlacement,
    /// Rate bound; `None`: fast-varying.
    pub eps: Option<f64>,
    /// Boost ratio (assist torque at the pinion per N·m of T_sen).
    pub boost: f64,
    /// Largest certified h (s); `None` when even [`H_START`] is not.
    pub h: Option<f64>,
    /// The smallest h tried above the certified one that was not certified (s).
    pub h_refused: Option<f64>,
    /// Ladder steps below the reported h that were refused.
    pub refused_below: usize,
    /// Assist ratio of the law certified at h, at [`ASSIST_FREQS`].
    pub assist: Vec<f64>,
    /// Smallest delay (s) at which the simulated loop is no longer calm: constant, sawtooth.
    pub loss_constant: Option<f64>,
    pub loss_saw: Option<f64>,
}

/// The law certified for `h`, if the route is feasible there.
pub fn certify(
    preset: &str,
    p: &Params,
    (placement, eps, boost): Cell,
    saturation: Saturation,
    h: f64,
) -> Option<Certificate> {
    let kb = crate::law::Boost::gain_for_ratio(p, boost);
    let base = Design::new(p, placement, Some(rig_vocab::defaults::CURRENT_LIMIT_A), kb);
    let s = synthesize_dd(DelayDependent {
        base,
        h,
        eps,
        lambda: LAMBDA,
        saturation,
        rcc: Rcc::default(),
    });
    s.success().then(|| s.certificate(preset, p))
}

/// A 2 N·m sine at `freq` through `law`, with the delay on the placement's path.
fn loop_with(
    p: &Params,
    law: &mut Pdc,
    placement: DesignPlacement,
    delay: DelayProfile,
    freq: f64,
) -> Result<super::metrics::Metrics, RigError> {
    let mut lc = LoopConfig::new(DriverTorque::Sine { amp: 2.0, freq }, 8.0);
    match placement {
        DesignPlacement::Io => lc.meas_delay = delay,
        DesignPlacement::Paper => lc.plant_delay = delay,
    }
    let tr = run(p, &lc, law)?;
    Ok(metrics(p, &tr, freq, 2.0))
}

/// Calm: bounded and the ripple below 0.5 N·m at 2 Hz (docs/results.md's ripple scale).
fn calm(p: &Params, law: &mut Pdc, placement: DesignPlacement, delay: DelayProfile) -> bool {
    loop_with(p, law, placement, delay, 2.0).is_ok_and(|m| m.bounded && m.ripple_rms < 0.5)
}

/// The smallest delay (s, to 1 ms) at which `make(delay)` is no longer calm, up to 0.5 s.
fn loss(
    p: &Params,
    law: &mut Pdc,
    placement: DesignPlacement,
    make: impl Fn(f64) -> DelayProfile,
) -> Option<f64> {
    let (mut lo, mut hi) = (0.0, 0.5);
    if calm(p, law, placement, make(hi)) {
        return None;
    }
    while hi - lo > 1e-3 {
        let mid = 0.5 * (lo + hi);
        if calm(p, law, placement, make(mid)) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(hi)
}

/// One row: the ladder, the bisection, then the simulations of the law certified at h.
pub fn row(
    preset: &str,
    p: &Params,
    cell: Cell,
    saturation: Saturation,
) -> Result<FrontierRow, RigError> {
    let (placement, eps, boost) = cell;
    let try_h = |h: f64| certify(preset, p, cell, saturation, h);
    let mut best: Option<(f64, Certificate)> = None;
    let (mut refused, mut pending, mut refused_below) = (None, 0, 0);
    let mut h = H_START;
    while h <= H_MAX && pending < 2 {
        match try_h(h) {
            Some(c) => {
                best = Some((h, c));
                refused_below += pending;
                (refused, pending) = (None, 0);
            }
            None => {
                refused = refused.or(Some(h));
                pending += 1;
            }
        }
        h *= 2.0;
    }
    if let (Some(mut lo), Some(mut hi)) = (best.as_ref().map(|b| b.0), refused) {
        for _ in 0..BISECTIONS {
            let mid = 0.5 * (lo + hi);
            match try_h(mid) {
                Some(c) => {
                    lo = mid;
                    best = Some((mid, c));
                }
                None => hi = mid,
            }
        }
        refused = Some(hi);
    }
    let mut out = FrontierRow {
        saturation,
        placement,
        eps,
        boost,
        h: best.as_ref().map(|b| b.0),
        h_refused: refused,
        refused_below,
        assist: Vec::new(),
        loss_constant: None,
        loss_saw: None,
    };
    if let Some((_, cert)) = best {
        measure(p, &cert, &mut out)?;
    }
    Ok(out)
}

/// A row's simulated figures from the law certified at its h: the assist at
/// [`ASSIST_FREQS`] and the delays at which the loop is no longer calm.
pub fn measure(p: &Params, cert: &Certificate, row: &mut FrontierRow) -> Result<(), RigError> {
    let mut law = Pdc::from_certificate(cert, "frontier")?;
    row.assist.clear();
    for f in ASSIST_FREQS {
        let m = loop_with(p, &mut law, row.placement, DelayProfile::Constant(0.0), f)?;
        row.assist.push(m.assist_ratio);
    }
    row.loss_constant = loss(p, &mut law, row.placement, DelayProfile::Constant);
    row.loss_saw = loss(p, &mut law, row.placement, |max| DelayProfile::Saw { max, eps: 0.9 });
    Ok(())
}

fn ms(v: Option<f64>) -> String {
    v.map_or("-".into(), |s| format!("{:.2}", s * 1e3))
}

/// The frontier table in markdown.
pub fn table(rows: &[FrontierRow]) -> String {
    let mut md = String::from(
        "| placement | rate bound | boost ratio | certified h (ms) | refused at (ms) | refused below h | assist 0.5 / 2 / 4 Hz | loses stability, constant delay (ms) | sawtooth delay (ms) |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let assist = if r.assist.is_empty() {
            "-".to_string()
        } else {
            r.assist.iter().map(|a| format!("{a:.2}")).collect::<Vec<_>>().join(" / ")
        };
        let rate = r.eps.map_or("any (fast)".to_string(), |e| format!("{e}"));
        let placement = match r.placement {
            DesignPlacement::Io => "io",
            DesignPlacement::Paper => "paper",
        };
        let never =
            |v: Option<f64>| if r.h.is_some() && v.is_none() { "> 500".to_string() } else { ms(v) };
        md.push_str(&format!(
            "| {placement} | {rate} | {} | {} | {} | {} | {assist} | {} | {} |\n",
            r.boost,
            ms(r.h),
            ms(r.h_refused),
            r.refused_below,
            never(r.loss_constant),
            never(r.loss_saw)
        ));
    }
    md
}

/// A cell of the grid: placement, rate bound (`None`: fast-varying), boost ratio.
pub type Cell = (DesignPlacement, Option<f64>, f64);

/// The frontier's grid.
pub fn grid() -> Vec<Cell> {
    let mut out = Vec::new();
    for placement in [DesignPlacement::Io, DesignPlacement::Paper] {
        for eps in [Some(0.0), Some(0.5), None] {
            for boost in [0.3, 1.0, 2.5, 3.0] {
                out.push((placement, eps, boost));
            }
        }
    }
    out
}

/// frontier.md: the heading the page's section is generated from, and the table of rows
/// certified with `saturation`.
pub fn markdown(preset: &str, saturation: Saturation, rows: &[FrontierRow]) -> String {
    let limit = match saturation {
        Saturation::Excluded => "80 A current limit",
        Saturation::Sector => "80 A current limit, the law saturating there (sector condition)",
    };
    format!(
        "# Delay-dependent frontier\n\n## Frontier\n\nPreset {preset}, {limit}, lambda = {LAMBDA}, no reciprocally convex slack (`--rcc zero`); h on a doubling ladder from {} ms, until two refusals in a row, then {BISECTIONS} bisections. Assist and stability loss: 2 N·m sine, 8 s at 1 kHz, the delay on the placement's path (io: measurement), calm = bounded with ripple below 0.5 N·m at 2 Hz; sawtooth rate 0.9.\n\n{}",
        H_START * 1e3,
        table(rows)
    )
}

/// Rows computed apart (`--only`, one job each) in the grid's order, each cell once.
pub fn assemble(mut rows: Vec<FrontierRow>) -> Vec<FrontierRow> {
    let g = grid();
    let at = |r: &FrontierRow| {
        g.iter().position(|&(pl, e, b)| pl == r.placement && e == r.eps && b == r.boost)
    };
    rows.sort_by_key(|r| at(r).unwrap_or(usize::MAX));
    rows.dedup_by(|a, b| at(a) == at(b));
    rows
}

/// frontier.png: the certified h against the boost ratio, a curve per io rate bound (the
/// paper placement certifies none).
pub fn plot(path: &Path, rows: &[FrontierRow]) -> Result<(), RigError> {
    let mut curves: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
    for r in rows.iter().filter(|r| r.placement == DesignPlacement::Io) {
        let name = format!("io, rate {}", r.eps.map_or("any".to_string(), |e| e.to_string()));
        let h = r.h.map_or(0.0, |h| h * 1e3);
        match curves.iter_mut().find(|c| c.0 == name) {
            Some(c) => {
                c.1.push(r.boost);
                c.2.push(h);
            }
            None => curves.push((name, vec![r.boost], vec![h])),
        }
    }
    let series = curves.iter().map(|(n, x, y)| (n.as_str(), x.as_slice(), y.as_slice())).collect();
    let panel = Panel { title: "largest certified h (0: none)".into(), series };
    panels_xy(path, "boost ratio", "h (ms)", &[panel])
}
