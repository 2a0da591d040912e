//! The frontier of the delay-dependent route: for each placement, rate bound and boost, the
//! largest delay bound h it certifies, the assist its law gives, the exact delay margin of its
//! linearised loop, and the delays at which the simulated closed loop is not calm, so the
//! certificate's conservatism is a number (docs/results.md, "Delay-dependent frontier").
//!
//! Calm need not be monotone in the delay (a loop in a limit cycle from 13 ms may be calm
//! again near 230 ms), so the loss of stability is never bisected over the whole range: every
//! delay of [`loss_grid`] is simulated, each change between two neighbours of the grid is
//! refined to [`LOSS_TOL`], and the row reports the first delay that is not calm and every
//! calm window above it ([`scan`]). Each is searched with every drive of
//! [`LOSS_AMPLITUDES`]: a small one hides the instability behind stick friction.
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
/// The descriptor scalar paper-sim's delay-dependent design uses (the best of synth's
/// search at 2 ms), and the first the frontier tries.
pub const LAMBDA: f64 = 0.1;
/// The descriptor scalars the frontier tries at each h, in this order, until one certifies.
/// A fixed lambda is not enough: in the time unit h the best one falls as h grows (lambda =
/// 0.1 alone refused the boost 3 fast-varying saturating law at 2.5 ms where 0.06 certifies
/// 4 ms, 0.03 8 ms and 0.003 20 ms), so the list reaches down to 0.001; a row certified at
/// its last lambda may go further with a smaller one, and the page says so.
pub const LAMBDAS: [f64; 7] = [LAMBDA, 0.06, 0.03, 0.01, 0.003, 0.001, 0.2];
/// Frequencies (Hz) the assist ratio is measured at.
pub const ASSIST_FREQS: [f64; 3] = [0.5, 2.0, 4.0];
/// Driver torque amplitudes (N·m) of the 2 Hz sine the loss of stability is searched with.
pub const LOSS_AMPLITUDES: [f64; 3] = [2.0, 5.0, 10.0];
/// The loss scan's edges are refined to this (s).
pub const LOSS_TOL: f64 = 0.1e-3;
/// The largest delay the loss scan tries (s).
pub const LOSS_MAX: f64 = 0.5;

/// The delays the loss scan simulates (s): every 0.5 ms to 20 ms, every 2.5 ms to 100 ms,
/// every 10 ms to [`LOSS_MAX`]. A calm window or an instability narrower than the step
/// around it can be missed; the page says so.
pub fn loss_grid() -> Vec<f64> {
    let mut g: Vec<f64> = (0..40).map(|i| i as f64 * 0.5e-3).collect();
    g.extend((0..32).map(|i| 20e-3 + i as f64 * 2.5e-3));
    g.extend((0..=40).map(|i| 0.1 + i as f64 * 10e-3));
    g
}

/// Where a loop stops being calm as its delay grows, on one grid.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Loss {
    /// The smallest delay that is not calm (s), refined between the two grid points around
    /// it; None: calm at every delay of the grid.
    pub first: Option<f64>,
    /// Calm again above `first`: each window [from, to] (s), its edges refined likewise (a
    /// window that reaches the grid's end ends at its last point).
    pub windows: Vec<(f64, f64)>,
}

/// Scans `grid` (ascending) with `calm`, then refines each change of verdict between two
/// neighbours by bisection to `tol`: the first delay not calm and the calm windows above it.
/// Pure in `calm`'s answers, so that it is tested on a known verdict.
pub fn scan(grid: &[f64], tol: f64, mut calm: impl FnMut(f64) -> bool) -> Loss {
    let verdicts: Vec<bool> = grid.iter().map(|&d| calm(d)).collect();
    // Between grid[i] (verdict v) and grid[i + 1] (not v): the last delay with v and the first
    // without, tol apart.
    let mut edge = |i: usize| {
        let (mut lo, mut hi) = (grid[i], grid[i + 1]);
        while hi - lo > tol {
            let mid = 0.5 * (lo + hi);
            if calm(mid) == verdicts[i] {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        (lo, hi)
    };
    let Some(j) = verdicts.iter().position(|c| !c) else { return Loss::default() };
    let first = if j == 0 { grid[0] } else { edge(j - 1).1 };
    let mut windows = Vec::new();
    let mut start = None;
    for i in j + 1..grid.len() {
        match (verdicts[i - 1], verdicts[i]) {
            (false, true) => start = Some(edge(i - 1).1),
            (true, false) => {
                if let Some(from) = start.take() {
                    windows.push((from, edge(i - 1).0));
                }
            }
            _ => {}
        }
    }
    if let Some(from) = start {
        windows.push((from, grid[grid.len() - 1]));
    }
    Loss { first: Some(first), windows }
}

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
    /// The descriptor scalar of the law certified at h (the first of [`LAMBDAS`] that
    /// certified it).
    #[serde(default)]
    pub lambda: Option<f64>,
    /// Assist ratio of the law certified at h, at [`ASSIST_FREQS`].
    pub assist: Vec<f64>,
    /// The exact delay margin of the law's loop linearised with each T-S rule frozen, the
    /// smaller of the two (io: a measurement delay; not computed for the paper placement).
    #[serde(default)]
    pub linear_margin: Option<eps_design::margin::DelayMargin>,
    /// Where the simulated loop stops being calm, per drive of [`LOSS_AMPLITUDES`]: a constant
    /// delay, and a sawtooth rising at 0.9 to that bound.
    #[serde(default)]
    pub losses_constant: Vec<Loss>,
    #[serde(default)]
    pub losses_saw: Vec<Loss>,
}

/// The law certified for `h` at the first of [`LAMBDAS`] that certifies it, if one does.
pub fn certify(
    preset: &str,
    p: &Params,
    cell: Cell,
    saturation: Saturation,
    h: f64,
) -> Option<Certificate> {
    certify_from(preset, p, cell, saturation, (h, LAMBDA))
}

/// [`LAMBDAS`] from `start`: `start`, the smaller ones downwards, then the larger upwards.
/// The ladder starts each h from the lambda that certified the last, and the best lambda
/// falls as h grows, so a certified step mostly costs one solve; a refusal still tries them
/// all.
fn lambda_order(start: f64) -> Vec<f64> {
    let mut below: Vec<f64> = LAMBDAS.iter().copied().filter(|&l| l < start).collect();
    let mut above: Vec<f64> = LAMBDAS.iter().copied().filter(|&l| l > start).collect();
    below.sort_by(|a, b| b.total_cmp(a));
    above.sort_by(f64::total_cmp);
    let first = LAMBDAS.iter().copied().filter(|&l| l == start);
    first.chain(below).chain(above).collect()
}

/// [`certify`] trying the lambdas in [`lambda_order`] from `start`.
pub fn certify_from(
    preset: &str,
    p: &Params,
    (placement, eps, boost): Cell,
    saturation: Saturation,
    (h, start): (f64, f64),
) -> Option<Certificate> {
    let kb = crate::law::Boost::gain_for_ratio(p, boost);
    let base = Design::new(p, placement, Some(rig_vocab::defaults::CURRENT_LIMIT_A), kb);
    let route = DelayDependent {
        base,
        h,
        eps,
        lambda: LAMBDA,
        saturation,
        rcc: Rcc::default(),
        disturbance: None,
        robust: None,
        output: None,
        statics: None,
    };
    lambda_order(start).into_iter().find_map(|lambda| {
        let s = synthesize_dd(DelayDependent { lambda, ..route.clone() });
        s.success().then(|| s.certificate(preset, p))
    })
}

/// An `amp` N·m sine at `freq` through `law`, with the delay on the placement's path.
fn loop_with(
    p: &Params,
    law: &mut Pdc,
    placement: DesignPlacement,
    delay: DelayProfile,
    (amp, freq): (f64, f64),
) -> Result<super::metrics::Metrics, RigError> {
    let mut lc = LoopConfig::new(DriverTorque::Sine { amp, freq }, 8.0);
    match placement {
        DesignPlacement::Io => lc.meas_delay = delay,
        DesignPlacement::Paper => lc.plant_delay = delay,
    }
    let tr = run(p, &lc, law)?;
    // Judged from 2 s on, after the start's transient.
    Ok(metrics(p, &tr, freq, 2.0))
}

/// Calm: bounded and the ripple below 0.5 N·m at 2 Hz (docs/results.md's ripple scale; the
/// shipped laws' ripple without delay is 0.07-0.17 N·m from 2 to 10 N·m, a limit cycle's
/// 13-75 N·m).
fn calm(
    p: &Params,
    law: &mut Pdc,
    placement: DesignPlacement,
    delay: DelayProfile,
    amp: f64,
) -> bool {
    loop_with(p, law, placement, delay, (amp, 2.0)).is_ok_and(|m| m.bounded && m.ripple_rms < 0.5)
}

/// The loss scans of one law: for each drive of [`LOSS_AMPLITUDES`], `make(delay)` over
/// [`loss_grid`]; the drives side by side on the machine's cores.
fn losses(
    p: &Params,
    law: &Pdc,
    placement: DesignPlacement,
    make: impl Fn(f64) -> DelayProfile + Sync,
) -> Vec<Loss> {
    let grid = loss_grid();
    std::thread::scope(|s| {
        let jobs: Vec<_> = LOSS_AMPLITUDES
            .iter()
            .map(|&amp| {
                let (grid, make) = (&grid, &make);
                let mut law = law.clone();
                s.spawn(move || {
                    scan(grid, LOSS_TOL, |d| calm(p, &mut law, placement, make(d), amp))
                })
            })
            .collect();
        jobs.into_iter().map(|j| j.join().unwrap_or_default()).collect()
    })
}

/// The exact delay margin of `cert`'s law on the io loop linearised with each rule frozen:
/// x' = A_i x + B u, u = (k_b C - F_i) x(t - tau), A_i = A1_i + A2 (no plant delay); the
/// smaller of the two rules' margins.
pub fn linear_margin(cert: &Certificate, p: &Params) -> eps_design::margin::DelayMargin {
    use eps_design::margin::{delay_margin, DelayMargin};
    let fuzzy = eps_design::fuzzy::FuzzyModel::new(p);
    let gains = cert.gains();
    let margins = (0..2).map(|i| {
        let r = &fuzzy.rules[i];
        let k = gains[i] - r.c * cert.law_boost();
        delay_margin(&(r.a1 + r.a2), &r.b1, &k)
    });
    margins.fold(DelayMargin::Any, |a, b| match (a, b) {
        (DelayMargin::UnstableAtZero, _) | (_, DelayMargin::UnstableAtZero) => {
            DelayMargin::UnstableAtZero
        }
        (DelayMargin::Any, m) | (m, DelayMargin::Any) => m,
        (DelayMargin::Finite { tau: t1, .. }, DelayMargin::Finite { tau: t2, .. }) => {
            if t1 <= t2 {
                a
            } else {
                b
            }
        }
    })
}

/// One row: the ladder, the bisection, then the simulations of the law certified at h.
pub fn row(
    preset: &str,
    p: &Params,
    cell: Cell,
    saturation: Saturation,
) -> Result<FrontierRow, RigError> {
    let (placement, eps, boost) = cell;
    let mut best: Option<(f64, Certificate)> = None;
    let lambda_of = |b: &Option<(f64, Certificate)>| {
        b.as_ref().and_then(|b| b.1.delay_dependent.as_ref()).map_or(LAMBDA, |d| d.lambda)
    };
    let try_h = |h: f64, start: f64| certify_from(preset, p, cell, saturation, (h, start));
    let (mut refused, mut pending, mut refused_below) = (None, 0, 0);
    let mut h = H_START;
    while h <= H_MAX && pending < 2 {
        match try_h(h, lambda_of(&best)) {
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
            match try_h(mid, lambda_of(&best)) {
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
        lambda: best.as_ref().and_then(|b| b.1.delay_dependent.as_ref()).map(|d| d.lambda),
        assist: Vec::new(),
        linear_margin: None,
        losses_constant: Vec::new(),
        losses_saw: Vec::new(),
    };
    if let Some((_, cert)) = best {
        measure(p, &cert, &mut out)?;
    }
    Ok(out)
}

/// A row's figures from the law certified at its h: the assist at [`ASSIST_FREQS`], the
/// linear delay margin, and where the simulated loop is no longer calm.
pub fn measure(p: &Params, cert: &Certificate, row: &mut FrontierRow) -> Result<(), RigError> {
    let mut law = Pdc::from_certificate(cert, "frontier")?;
    row.assist.clear();
    for f in ASSIST_FREQS {
        let m = loop_with(p, &mut law, row.placement, DelayProfile::Constant(0.0), (2.0, f))?;
        row.assist.push(m.assist_ratio);
    }
    row.linear_margin = (row.placement == DesignPlacement::Io).then(|| linear_margin(cert, p));
    let [(_, constant), (_, saw)] = loss_scans(p, &law, row.placement);
    (row.losses_constant, row.losses_saw) = (constant, saw);
    Ok(())
}

/// The loss scans of `law` with a constant delay and with a sawtooth rising at 0.9 to it,
/// each per drive of [`LOSS_AMPLITUDES`].
pub fn loss_scans(
    p: &Params,
    law: &Pdc,
    placement: DesignPlacement,
) -> [(&'static str, Vec<Loss>); 2] {
    [
        ("constant", losses(p, law, placement, DelayProfile::Constant)),
        ("sawtooth", losses(p, law, placement, |max| DelayProfile::Saw { max, eps: 0.9 })),
    ]
}

fn ms(v: Option<f64>) -> String {
    v.map_or("-".into(), |s| format!("{:.2}", s * 1e3))
}

/// A delay of the loss scans (ms, to its 0.1 ms refinement).
fn loss_ms(l: &Loss) -> String {
    l.first.map_or(format!("> {:.0}", LOSS_MAX * 1e3), |s| format!("{:.1}", s * 1e3))
}

/// The calm windows above the first loss, each named by its profile and drive.
fn windows(r: &FrontierRow) -> String {
    let mut out = Vec::new();
    for (what, ls) in [("constant", &r.losses_constant), ("sawtooth", &r.losses_saw)] {
        for (l, amp) in ls.iter().zip(LOSS_AMPLITUDES) {
            for (a, b) in &l.windows {
                out.push(format!("{what} {amp} N·m: {:.1}-{:.1}", a * 1e3, b * 1e3));
            }
        }
    }
    if out.is_empty() {
        "none".into()
    } else {
        out.join("; ")
    }
}

/// The frontier table in markdown.
pub fn table(rows: &[FrontierRow]) -> String {
    use eps_design::margin::DelayMargin;
    let amps = LOSS_AMPLITUDES.map(|a| a.to_string()).join(" / ");
    let mut md = format!(
        "| placement | rate bound | boost ratio | certified h (ms) | refused at (ms) | refused below h | assist 0.5 / 2 / 4 Hz | linear delay margin (ms) | first loss, constant delay, {amps} N·m (ms) | first loss, sawtooth, {amps} N·m (ms) | calm again above the first loss (ms) | lambda at h |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let joined = |v: Vec<String>| if v.is_empty() { "-".to_string() } else { v.join(" / ") };
        let assist = joined(r.assist.iter().map(|a| format!("{a:.2}")).collect());
        let rate = r.eps.map_or("any (fast)".to_string(), |e| format!("{e}"));
        let placement = match r.placement {
            DesignPlacement::Io => "io",
            DesignPlacement::Paper => "paper",
        };
        let margin = match r.linear_margin {
            None => "-".to_string(),
            Some(DelayMargin::Any) => "any".to_string(),
            Some(DelayMargin::UnstableAtZero) => "0 (unstable)".to_string(),
            Some(DelayMargin::Finite { tau, .. }) => format!("{:.2}", tau * 1e3),
        };
        let constant = joined(r.losses_constant.iter().map(loss_ms).collect());
        let saw = joined(r.losses_saw.iter().map(loss_ms).collect());
        let calm_again = if r.losses_constant.is_empty() { "-".into() } else { windows(r) };
        md.push_str(&format!(
            "| {placement} | {rate} | {} | {} | {} | {} | {assist} | {margin} | {constant} | {saw} | {calm_again} | {} |\n",
            r.boost,
            ms(r.h),
            ms(r.h_refused),
            r.refused_below,
            r.lambda.map_or("-".into(), |l| l.to_string()),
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
        "# Delay-dependent frontier\n\n## Frontier\n\nPreset {preset}, {limit}, lambda: the first of {LAMBDAS:?} that certifies each h, no reciprocally convex slack (`--rcc zero`); h on a doubling ladder from {} ms, until two refusals in a row, then {BISECTIONS} bisections. Assist: 2 N·m sine, 8 s at 1 kHz. Linear delay margin: exact, of the loop linearised with each T-S rule frozen, continuous time (no hold), the smaller of the two rules'. Stability loss: a 2 Hz sine of each drive, 8 s at 1 kHz, the delay on the placement's path (io: measurement), a constant delay and a sawtooth rising at 0.9 to it; calm = bounded with ripple below 0.5 N·m. Every delay of the grid 0-20 ms by 0.5 ms, 20-100 ms by 2.5 ms, 100-{} ms by 10 ms was simulated and each change of verdict between neighbours refined to {} ms: \"> {}\" means calm at every delay of that grid; a window narrower than the grid's step there can be missed.\n\n{}",
        H_START * 1e3,
        LOSS_MAX * 1e3,
        LOSS_TOL * 1e3,
        LOSS_MAX * 1e3,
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Every lambda of the list is tried, the one that certified the last h first, then the
    /// smaller ones downwards and the larger upwards.
    #[test]
    fn the_ladder_tries_every_lambda_from_the_last_down_then_up() {
        let order = lambda_order(0.03);
        assert_eq!(order, vec![0.03, 0.01, 0.003, 0.001, 0.06, 0.1, 0.2]);
        assert_eq!(lambda_order(LAMBDA)[0], LAMBDA);
        let mut all = order.clone();
        all.sort_by(f64::total_cmp);
        let mut list = LAMBDAS.to_vec();
        list.sort_by(f64::total_cmp);
        assert_eq!(all, list);
    }

    /// The scan reports the first delay that is not calm and each calm window above it, its
    /// edges refined between grid points, on a verdict that is not monotone.
    #[test]
    fn the_loss_scan_finds_the_first_loss_and_every_window_above_it() {
        let grid: Vec<f64> = (0..=50).map(|i| i as f64 * 0.01).collect();
        // Calm below 0.123, unstable to 0.2205, calm to 0.3333, unstable to 0.4, calm beyond.
        let calm = |d: f64| d < 0.123 || (0.2205..0.3333).contains(&d) || d >= 0.4;
        let l = scan(&grid, 1e-4, calm);
        let near = |a: f64, b: f64| (a - b).abs() <= 1e-4;
        assert!(near(l.first.unwrap(), 0.123), "{l:?}");
        assert_eq!(l.windows.len(), 2, "{l:?}");
        assert!(near(l.windows[0].0, 0.2205) && near(l.windows[0].1, 0.3333), "{l:?}");
        assert!(near(l.windows[1].0, 0.4) && l.windows[1].1 == 0.5, "{l:?}");
        assert_eq!(scan(&grid, 1e-4, |_| true), Loss::default(), "calm everywhere");
        let l = scan(&grid, 1e-4, |d| d > 0.25);
        assert_eq!(l.first, Some(0.0), "not calm at the first delay");
        assert!(near(l.windows[0].0, 0.25) && l.windows.len() == 1, "{l:?}");
    }

    #[test]
    fn the_loss_grid_rises_and_reaches_its_end() {
        let g = loss_grid();
        assert!(g.windows(2).all(|w| w[1] > w[0]), "ascending");
        assert_eq!((g[0], g[1]), (0.0, 0.5e-3));
        assert!((g[g.len() - 1] - LOSS_MAX).abs() < 1e-12);
        assert!(g.windows(2).all(|w| w[1] - w[0] <= 10e-3 + 1e-12), "no gap wider than 10 ms");
    }
}
