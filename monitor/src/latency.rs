//! Two runs' latency histograms side by side (`monitor compare A B` on run folders): each
//! folder's `latency_histograms.csv` read back, the percentiles taken from it, and an overlay
//! plot. The exported histogram is the run's own (every sample, three significant digits), so
//! its percentiles are summary.json's.

use crate::stats::Figure;
use rig_vocab::RigError;
use std::collections::BTreeMap;
use std::path::Path;

/// figure → (value_ns, count), ascending.
pub type Histograms = BTreeMap<String, Vec<(u64, u64)>>;

/// A run folder's latency_histograms.csv; None when the folder has none (an older run, or a
/// CSV file rather than a folder).
pub fn read(dir: &Path) -> Result<Option<Histograms>, RigError> {
    let path = dir.join("latency_histograms.csv");
    if !path.is_file() {
        return Ok(None);
    }
    let bad = |e: &dyn std::fmt::Display| RigError::usage(format!("{}: {e}", path.display()));
    let mut r = csv::Reader::from_path(&path).map_err(|e| bad(&e))?;
    let mut out = Histograms::new();
    for rec in r.deserialize::<(String, u64, u64)>() {
        let (figure, v, n) = rec.map_err(|e| bad(&e))?;
        out.entry(figure).or_default().push((v, n));
    }
    out.values_mut().for_each(|h| h.sort_unstable());
    Ok(Some(out))
}

/// The value below which a fraction `q` of the counts lie (hdrhistogram's definition: the
/// first recorded value whose cumulative count reaches q of the total); 0 for no counts.
pub fn quantile(h: &[(u64, u64)], q: f64) -> u64 {
    let total: u64 = h.iter().map(|(_, n)| n).sum();
    let want = ((q * total as f64).ceil() as u64).max(1);
    let mut seen = 0;
    for (v, n) in h {
        seen += n;
        if seen >= want {
            return *v;
        }
    }
    0
}

/// The quantiles the comparison prints.
pub const QUANTILES: [(&str, f64); 4] =
    [("p50", 0.5), ("p99", 0.99), ("p99.9", 0.999), ("max", 1.0)];

/// One figure's quantiles in both runs (ns).
#[derive(Debug, Clone, PartialEq)]
pub struct Side {
    pub figure: String,
    pub a: [u64; 4],
    pub b: [u64; 4],
}

/// Every figure both runs have, its quantiles in each.
pub fn side_by_side(a: &Histograms, b: &Histograms) -> Vec<Side> {
    let q = |h: &[(u64, u64)]| QUANTILES.map(|(_, q)| quantile(h, q));
    a.iter()
        .filter_map(|(f, ha)| b.get(f).map(|hb| Side { figure: f.clone(), a: q(ha), b: q(hb) }))
        .collect()
}

/// The names two run folders go by on a plot: their own, or with their parents' when those
/// are the same (`a/run` and `b/run`).
pub fn run_names(a: &Path, b: &Path) -> (String, String) {
    let last = |p: &Path, n: usize| {
        let parts: Vec<_> = p.components().rev().take(n).collect();
        parts.iter().rev().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/")
    };
    for n in 1..4 {
        let (x, y) = (last(a, n), last(b, n));
        if x != y {
            return (x, y);
        }
    }
    ("A".into(), "B".into())
}

/// Both runs' round trip and its two hops on one log-log plot: a colour per figure, run A
/// solid and run B dashed, each named by its folder (`names`).
pub fn plot(
    path: &Path,
    a: &Histograms,
    b: &Histograms,
    names: (&str, &str),
) -> Result<(), RigError> {
    let figures = ["round_trip_ns", "measurement_hop_ns", "command_hop_ns"];
    let mut curves = Vec::new();
    for (run, h, dashed) in [(names.0, a, false), (names.1, b, true)] {
        for (k, f) in figures.iter().enumerate() {
            let Some(v) = h.get(*f) else { continue };
            let name = format!("{}: {run}", f.trim_end_matches("_ns"));
            curves.push(Figure::from_recorded(v).hist_curve(&name, k, dashed));
        }
    }
    let title = format!("latency histograms: {} (solid) against {} (dashed)", names.0, names.1);
    rig_analysis::plot::histograms(path, &title, &curves)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The percentiles read back from the exported histogram are summary.json's.
    #[test]
    fn quantiles_of_the_export_equal_the_runs_own() {
        let mut f = Figure::default();
        for k in 0..10_000u64 {
            f.record(1_500 + (k * 7919) % 3_000 + if k % 997 == 0 { 2_000_000 } else { 0 });
        }
        let h = f.recorded();
        let p = f.percentiles();
        assert_eq!(quantile(&h, 0.5), p.p50);
        assert_eq!(quantile(&h, 0.99), p.p99);
        assert_eq!(quantile(&h, 0.999), p.p99_9);
        assert_eq!(quantile(&h, 1.0), p.max);
        assert_eq!(quantile(&[], 0.5), 0);
    }

    /// Runs are named by their folders, with the parents' names where the folders' are alike.
    #[test]
    fn runs_are_named_by_their_folders() {
        let n = |a: &str, b: &str| run_names(Path::new(a), Path::new(b));
        assert_eq!(n("out/pdc", "out/pid"), ("pdc".into(), "pid".into()));
        assert_eq!(n("x/before/run", "x/after/run"), ("before/run".into(), "after/run".into()));
        assert_eq!(n("same", "same"), ("A".into(), "B".into()));
    }

    /// A histogram's curve breaks where buckets are empty (no line joins latencies nothing
    /// had) and carries its tail's marks, which are the figure's own percentiles.
    #[test]
    fn a_histogram_curve_breaks_at_empty_buckets_and_marks_its_tail() {
        let mut f = Figure::default();
        for k in 0..1000u64 {
            f.record(2_000 + k % 50);
        }
        f.record(900_000);
        let c = f.hist_curve("round_trip", 0, false);
        assert_eq!(c.runs.len(), 2, "the 900 µs outlier is a run of its own");
        assert_eq!(c.runs.iter().flatten().map(|p| p.1).sum::<f64>(), 1001.0);
        let p = f.percentiles();
        assert_eq!((c.p99_9_us, c.max_us), (p.p99_9 as f64 / 1e3, p.max as f64 / 1e3));
        assert!(c.max_us > 800.0 && c.p99_9_us < 3.0, "{} {}", c.p99_9_us, c.max_us);
    }

    #[test]
    fn only_figures_both_runs_have_are_compared() {
        let a: Histograms = [("round_trip_ns".into(), vec![(2_000, 9), (9_000, 1)])].into();
        let mut b = a.clone();
        b.insert("wake_latency_ns".into(), vec![(100, 1)]);
        b.get_mut("round_trip_ns").unwrap()[0].0 = 3_000;
        let s = side_by_side(&a, &b);
        assert_eq!(s.len(), 1);
        assert_eq!((s[0].a[0], s[0].b[0], s[0].a[3]), (2_000, 3_000, 9_000));
        let curve = Figure::from_recorded(&a["round_trip_ns"]).log_curve();
        assert_eq!(curve.iter().map(|p| p.1).sum::<f64>(), 10.0);
    }
}
