//! Bounded statistics of the live side: percentiles over the last N values
//! (revctld's latencies in its status, `revctl watch`'s received latencies),
//! the sample rate over the last N stamps.

use std::collections::VecDeque;

/// The last `capacity` values, for percentiles.
#[derive(Debug, Clone)]
pub struct Recent {
    values: VecDeque<f64>,
    capacity: usize,
}

impl Recent {
    /// Keeps at most `capacity` values.
    pub fn new(capacity: usize) -> Recent {
        Recent {
            values: VecDeque::with_capacity(capacity),
            capacity,
        }
    }

    /// Adds a value, forgetting the oldest beyond the capacity.
    pub fn push(&mut self, v: f64) {
        if self.values.len() == self.capacity {
            self.values.pop_front();
        }
        self.values.push_back(v);
    }

    /// Number of values kept.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Whether no value is kept.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// The values kept, oldest first.
    pub fn iter(&self) -> impl DoubleEndedIterator<Item = f64> + ExactSizeIterator + '_ {
        self.values.iter().copied()
    }

    /// The `p`-quantile (0..=1), nearest rank; 0 if empty.
    pub fn quantile(&self, p: f64) -> f64 {
        if self.values.is_empty() {
            return 0.0;
        }
        let mut v: Vec<f64> = self.values.iter().copied().collect();
        v.sort_by(f64::total_cmp);
        let rank = ((p * v.len() as f64).ceil() as usize).clamp(1, v.len());
        v[rank - 1]
    }

    /// Largest value; 0 if empty.
    pub fn max(&self) -> f64 {
        self.values.iter().copied().fold(0.0, f64::max)
    }
}

/// Sample rate from the stamps of the last samples.
#[derive(Debug, Clone)]
pub struct Rate {
    stamps: VecDeque<u64>,
    capacity: usize,
}

impl Rate {
    /// Over the last `capacity` stamps.
    pub fn new(capacity: usize) -> Rate {
        Rate {
            stamps: VecDeque::with_capacity(capacity),
            capacity: capacity.max(2),
        }
    }

    /// A sample stamped `ns`.
    pub fn push(&mut self, ns: u64) {
        if self.stamps.back().is_some_and(|&b| ns <= b) {
            self.stamps.clear(); // a new session
        }
        if self.stamps.len() == self.capacity {
            self.stamps.pop_front();
        }
        self.stamps.push_back(ns);
    }

    /// Samples per second over the newest `stale_ns` of stamps; 0 if fewer
    /// than two samples there or none within `stale_ns` of `now_ns`.
    pub fn hz(&self, now_ns: u64, stale_ns: u64) -> f64 {
        let Some(&b) = self.stamps.back() else {
            return 0.0;
        };
        if now_ns.saturating_sub(b) >= stale_ns {
            return 0.0;
        }
        let recent: Vec<u64> = self
            .stamps
            .iter()
            .rev()
            .copied()
            .take_while(|&s| b - s <= stale_ns)
            .collect();
        match recent.last() {
            Some(&a) if b > a => (recent.len() - 1) as f64 / ((b - a) as f64 * 1e-9),
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_by_nearest_rank() {
        let mut r = Recent::new(100);
        for k in 1..=200 {
            r.push(f64::from(k));
        }
        assert_eq!(r.len(), 100);
        assert_eq!(r.quantile(0.5), 150.0);
        assert_eq!(r.quantile(0.99), 199.0);
        assert_eq!(r.max(), 200.0);
        assert_eq!(Recent::new(4).quantile(0.5), 0.0);
    }

    #[test]
    fn rate_from_stamps() {
        let mut r = Rate::new(201);
        for k in 0..=400u64 {
            r.push(k * 5_000_000);
        }
        let now = 400 * 5_000_000;
        assert!((r.hz(now, 1_000_000_000) - 200.0).abs() < 1e-9);
        assert_eq!(r.hz(now + 2_000_000_000, 1_000_000_000), 0.0);
        // A pause: only the stamps after it count.
        let mut r = Rate::new(201);
        for k in 0..100u64 {
            r.push(k * 5_000_000);
        }
        for k in 0..100u64 {
            r.push(1_500_000_000 + k * 10_000_000);
        }
        let now = 1_500_000_000 + 99 * 10_000_000;
        assert!((r.hz(now, 1_000_000_000) - 100.0).abs() < 1e-9);
    }
}
