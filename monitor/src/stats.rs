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

    /// (value, count) per bucket of linear width `step` ns, for a histogram plot.
    pub fn buckets(&self, step: u64) -> Vec<(u64, u64)> {
        self.0
            .iter_linear(step.max(1))
            .map(|v| (v.value_iterated_to(), v.count_since_last_iteration()))
            .collect()
    }
}
