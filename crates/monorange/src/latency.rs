//! Latency in constant memory: a histogram with 2 % wide logarithmic bins
//! from 1 µs to about 100 s, so a run of any length keeps the same few kilobytes.

use serde::Serialize;

const MIN_MS: f64 = 0.001;
/// Bin width as a ratio: each bin spans 2 %.
const GROWTH: f64 = 1.02;
const BINS: usize = 940;

/// Latencies in fixed buckets, for percentiles without keeping every sample.
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    counts: Vec<u64>,
    total: u64,
    sum_ms: f64,
    max_ms: f64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        LatencyHistogram {
            counts: vec![0; BINS],
            total: 0,
            sum_ms: 0.0,
            max_ms: 0.0,
        }
    }
}

/// Summary figures of one stage, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LatencySummary {
    /// Samples.
    pub count: u64,
    /// Mean, milliseconds.
    pub mean_ms: f64,
    /// Median, milliseconds.
    pub median_ms: f64,
    /// 90th percentile, milliseconds.
    pub p90_ms: f64,
    /// 99th percentile, milliseconds.
    pub p99_ms: f64,
    /// Largest, milliseconds.
    pub max_ms: f64,
}

impl LatencyHistogram {
    /// Records one latency, milliseconds.
    pub fn record_ms(&mut self, ms: f64) {
        let bin = if ms <= MIN_MS {
            0
        } else {
            ((ms / MIN_MS).ln() / GROWTH.ln()) as usize
        };
        self.counts[bin.min(BINS - 1)] += 1;
        self.total += 1;
        self.sum_ms += ms;
        self.max_ms = self.max_ms.max(ms);
    }

    /// Records one latency.
    pub fn record(&mut self, elapsed: std::time::Duration) {
        self.record_ms(elapsed.as_secs_f64() * 1e3);
    }

    /// Adds another histogram's samples.
    pub fn merge(&mut self, other: &LatencyHistogram) {
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a += b;
        }
        self.total += other.total;
        self.sum_ms += other.sum_ms;
        self.max_ms = self.max_ms.max(other.max_ms);
    }

    /// The q-quantile (0..1), at the geometric centre of its bin: within 1 %.
    pub fn quantile_ms(&self, q: f64) -> f64 {
        if self.total == 0 {
            return 0.0;
        }
        let rank = ((q * self.total as f64).ceil() as u64).clamp(1, self.total);
        let mut seen = 0;
        for (bin, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return (MIN_MS * GROWTH.powf(bin as f64 + 0.5)).min(self.max_ms);
            }
        }
        self.max_ms
    }

    /// Count, mean and percentiles.
    pub fn summary(&self) -> LatencySummary {
        LatencySummary {
            count: self.total,
            mean_ms: if self.total == 0 {
                0.0
            } else {
                self.sum_ms / self.total as f64
            },
            median_ms: self.quantile_ms(0.5),
            p90_ms: self.quantile_ms(0.9),
            p99_ms: self.quantile_ms(0.99),
            max_ms: self.max_ms,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_within_two_percent() {
        let mut h = LatencyHistogram::default();
        for i in 1..=1000 {
            h.record_ms(i as f64 / 10.0); // 0.1 .. 100 ms, uniform
        }
        let s = h.summary();
        assert_eq!(s.count, 1000);
        assert!((s.median_ms / 50.0 - 1.0).abs() < 0.02, "{s:?}");
        assert!((s.p90_ms / 90.0 - 1.0).abs() < 0.02, "{s:?}");
        assert!((s.p99_ms / 99.0 - 1.0).abs() < 0.02, "{s:?}");
        assert!((s.mean_ms - 50.05).abs() < 1e-9 && s.max_ms == 100.0);
        let mut both = LatencyHistogram::default();
        both.merge(&h);
        both.merge(&h);
        assert_eq!(both.summary().count, 2000);
        assert_eq!(LatencyHistogram::default().quantile_ms(0.5), 0.0);
    }
}
