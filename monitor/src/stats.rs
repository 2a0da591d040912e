//! Latency figures: hdrhistogram percentiles in one JSON shape.

use hdrhistogram::Histogram;
use serde::Serialize;

/// p50 ... max of one quantity, in nanoseconds, and how many values it holds.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Percentiles {
    pub count: u64,
    pub p50: u64,
    pub p90: u64,
    pub p99: u64,
    pub p99_9: u64,
    pub p99_99: u64,
    pub max: u64,
}

/// A histogram of nanosecond values from 1 ns to 10 s, three significant digits.
pub struct Figure(Histogram<u64>);

impl Default for Figure {
    fn default() -> Self {
        Self(Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("valid histogram bounds"))
    }
}

impl Figure {
    pub fn record(&mut self, ns: u64) {
        let _ = self.0.record(ns.clamp(1, 10_000_000_000));
    }

    pub fn percentiles(&self) -> Percentiles {
        let h = &self.0;
        Percentiles {
            count: h.len(),
            p50: h.value_at_quantile(0.5),
            p90: h.value_at_quantile(0.9),
            p99: h.value_at_quantile(0.99),
            p99_9: h.value_at_quantile(0.999),
            p99_99: h.value_at_quantile(0.9999),
            max: h.max(),
        }
    }

    /// Every recorded value at the histogram's resolution (3 significant digits) and its
    /// count: the histogram itself, which a later reader can merge or overlay.
    pub fn recorded(&self) -> Vec<(u64, u64)> {
        self.0.iter_recorded().map(|v| (v.value_iterated_to(), v.count_at_value())).collect()
    }

    /// The histogram of exported (value, count) pairs ([`Figure::recorded`]), read back.
    pub fn from_recorded(h: &[(u64, u64)]) -> Self {
        let mut f = Self::default();
        for &(v, n) in h {
            let _ = f.0.record_n(v.clamp(1, 10_000_000_000), n);
        }
        f
    }

    /// The histogram as a curve for a log-log plot: (µs, count) per bucket, the buckets
    /// growing by 20 %.
    pub fn log_curve(&self) -> Vec<(f64, f64)> {
        self.log_buckets(1.2).iter().map(|(v, n)| (*v as f64 / 1000.0, *n as f64)).collect()
    }

    /// The plot's curve of this figure: its log buckets (µs, count) in runs of adjacent
    /// non-empty ones, with its p99.9 and maximum (µs), in `color`, dashed or not.
    pub fn hist_curve(
        &self,
        name: &str,
        color: usize,
        dashed: bool,
    ) -> rig_analysis::plot::HistCurve {
        let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
        let mut open = false;
        if !self.0.is_empty() {
            for v in self.0.iter_log(1, 1.2) {
                let n = v.count_since_last_iteration();
                if n == 0 {
                    open = false;
                    continue;
                }
                if !open {
                    runs.push(Vec::new());
                    open = true;
                }
                if let Some(r) = runs.last_mut() {
                    r.push((v.value_iterated_to() as f64 / 1000.0, n as f64));
                }
            }
        }
        let p = self.percentiles();
        rig_analysis::plot::HistCurve {
            name: name.to_string(),
            runs,
            p99_9_us: p.p99_9 as f64 / 1000.0,
            max_us: p.max as f64 / 1000.0,
            color,
            dashed,
        }
    }

    /// (upper edge, count) per bucket, the buckets growing by `ratio` from 1 ns, for a plot
    /// on a log axis; empty buckets left out.
    pub fn log_buckets(&self, ratio: f64) -> Vec<(u64, u64)> {
        if self.0.is_empty() {
            return Vec::new();
        }
        self.0
            .iter_log(1, ratio)
            .map(|v| (v.value_iterated_to(), v.count_since_last_iteration()))
            .filter(|(_, n)| *n > 0)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_recorded_histogram_and_its_log_buckets_hold_every_value() {
        let mut f = Figure::default();
        for ns in [2_000, 2_000, 2_100, 1_000_000, 4_000_000] {
            f.record(ns);
        }
        let r = f.recorded();
        assert_eq!(r.iter().map(|(_, n)| n).sum::<u64>(), 5);
        assert_eq!(r.len(), 4, "{r:?}");
        assert_eq!(r[0], (2_000, 2), "{r:?}");
        // Three significant digits: 1,000,000 is kept as the top of its bucket.
        assert!(r[2].0.abs_diff(1_000_000) < 1_000, "{r:?}");
        let b = f.log_buckets(1.25);
        assert_eq!(b.iter().map(|(_, n)| n).sum::<u64>(), 5);
        assert!(b.windows(2).all(|w| w[0].0 < w[1].0));
        assert!(Figure::default().log_buckets(1.25).is_empty());
    }
}
