//! Latency histograms (hdrhistogram, nanoseconds, 3 significant digits) and
//! their summary: p50 / p90 / p99 / p99.9 / max, count and drops, as printed
//! and written to JSON by every command of the harness.

use hdrhistogram::Histogram;
use serde_json::{json, Map, Value};

/// Largest value a histogram records (60 s, in ns); larger ones are clamped.
const MAX_NS: u64 = 60_000_000_000;

/// A histogram of durations in nanoseconds.
#[derive(Debug, Clone)]
pub struct Recorder {
    hist: Histogram<u64>,
    clamped: u64,
}

impl Default for Recorder {
    fn default() -> Self {
        Self::new()
    }
}

impl Recorder {
    /// An empty histogram, 1 ns – 60 s, 3 significant digits.
    pub fn new() -> Recorder {
        Recorder {
            hist: Histogram::new_with_bounds(1, MAX_NS, 3).expect("valid histogram bounds"),
            clamped: 0,
        }
    }

    /// Records one duration (ns); 0 is recorded as 1 ns, above 60 s as 60 s.
    pub fn record(&mut self, ns: u64) {
        if ns > MAX_NS {
            self.clamped += 1;
        }
        self.hist.saturating_record(ns.max(1));
    }

    /// Number of values recorded.
    pub fn len(&self) -> u64 {
        self.hist.len()
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.hist.is_empty()
    }

    /// The summary, with `drops` as given by the caller.
    pub fn summary(&self, drops: u64) -> Percentiles {
        let us = |q: f64| {
            if self.hist.is_empty() {
                f64::NAN
            } else {
                self.hist.value_at_quantile(q) as f64 * 1e-3
            }
        };
        Percentiles {
            p50_us: us(0.5),
            p90_us: us(0.9),
            p99_us: us(0.99),
            p999_us: us(0.999),
            max_us: if self.hist.is_empty() {
                f64::NAN
            } else {
                self.hist.max() as f64 * 1e-3
            },
            count: self.hist.len(),
            drops,
            extra: Map::new(),
        }
    }
}

/// Percentiles of one measure, in µs.
#[derive(Debug, Clone)]
pub struct Percentiles {
    /// Median.
    pub p50_us: f64,
    /// 90th percentile.
    pub p90_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest value.
    pub max_us: f64,
    /// Values recorded.
    pub count: u64,
    /// What was lost on the way (the measure's own definition, README).
    pub drops: u64,
    /// Further fields written to JSON (breakdown of the drops, …).
    pub extra: Map<String, Value>,
}

impl Percentiles {
    /// Adds a field to the JSON object.
    pub fn with(mut self, key: &str, v: impl Into<Value>) -> Percentiles {
        self.extra.insert(key.to_owned(), v.into());
        self
    }

    /// The JSON object: `p50_us`, `p90_us`, `p99_us`, `p999_us`, `max_us`,
    /// `count`, `drops`, then the extra fields.
    pub fn to_json(&self) -> Value {
        let f = |x: f64| if x.is_finite() { json!(x) } else { Value::Null };
        let mut m = Map::new();
        m.insert("p50_us".into(), f(self.p50_us));
        m.insert("p90_us".into(), f(self.p90_us));
        m.insert("p99_us".into(), f(self.p99_us));
        m.insert("p999_us".into(), f(self.p999_us));
        m.insert("max_us".into(), f(self.max_us));
        m.insert("count".into(), json!(self.count));
        m.insert("drops".into(), json!(self.drops));
        for (k, v) in &self.extra {
            m.insert(k.clone(), v.clone());
        }
        Value::Object(m)
    }
}

/// The header of [`row`].
pub fn header(label: &str, width: usize) -> String {
    format!(
        "{:<width$} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8} {:>6}",
        label, "p50 µs", "p90 µs", "p99 µs", "p99.9 µs", "max µs", "count", "drops"
    )
}

/// One line of a table: the label, the percentiles, count and drops.
pub fn row(label: &str, width: usize, s: &Percentiles) -> String {
    let f = |x: f64| {
        if !x.is_finite() {
            "-".to_owned()
        } else if x < 10.0 {
            format!("{x:.2}")
        } else if x < 1000.0 {
            format!("{x:.1}")
        } else {
            format!("{x:.0}")
        }
    };
    format!(
        "{:<width$} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8} {:>6}",
        label,
        f(s.p50_us),
        f(s.p90_us),
        f(s.p99_us),
        f(s.p999_us),
        f(s.max_us),
        s.count,
        s.drops
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_uniform_ramp() {
        let mut r = Recorder::new();
        for ns in 1..=100_000u64 {
            r.record(ns);
        }
        let s = r.summary(3);
        assert_eq!(s.count, 100_000);
        assert_eq!(s.drops, 3);
        // 3 significant digits: within 0.1 %.
        assert!((s.p50_us - 50.0).abs() < 0.06, "{}", s.p50_us);
        assert!((s.p99_us - 99.0).abs() < 0.1, "{}", s.p99_us);
        assert!((s.max_us - 100.0).abs() < 0.1, "{}", s.max_us);
        let j = s.to_json();
        for k in [
            "p50_us", "p90_us", "p99_us", "p999_us", "max_us", "count", "drops",
        ] {
            assert!(j.get(k).is_some(), "{k}");
        }
    }

    #[test]
    fn empty_summary_is_null_not_nan() {
        let j = Recorder::new().summary(0).to_json();
        assert!(j["p99_us"].is_null());
        assert_eq!(j["count"], 0);
    }
}
