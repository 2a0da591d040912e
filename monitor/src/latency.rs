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

/// Both runs' round trip and its two hops on one log-log plot.
pub fn plot(path: &Path, a: &Histograms, b: &Histograms) -> Result<(), RigError> {
    let figures = ["round_trip_ns", "measurement_hop_ns", "command_hop_ns"];
    let mut curves: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for (run, h) in [("A", a), ("B", b)] {
        for f in figures {
            let pts = h.get(f).map(|v| Figure::from_recorded(v).log_curve()).unwrap_or_default();
            curves.push((format!("{run}: {}", f.trim_end_matches("_ns")), pts));
        }
    }
    let named: Vec<(&str, Vec<(f64, f64)>)> =
        curves.iter().map(|(n, c)| (n.as_str(), c.clone())).collect();
    rig_analysis::plot::histograms(path, "latency histograms: run A against run B", &named)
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
