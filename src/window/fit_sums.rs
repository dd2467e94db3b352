//! The exponential fits of eq. (8) over a sliding window in constant time
//! per sample: the grid moments of [`crate::recognize::fit_moments`] kept
//! over the window as samples arrive and leave.
//!
//! Besides the centring of the moments (Welford), one numerical trap:
//! `Σφ²` is dominated by the oldest samples (φ decays), so removing them
//!   from one running total cancels catastrophically, whatever the origin:
//!   the window is cut into blocks of at most `block` seconds, each with its
//!   own origin (its first sample), so a removal cancels within one block
//!   only (at most `e^(2 λ_max block)` of amplification). The blocks are
//!   merged (Chan's pairwise formulas, `φ` rescaled to a common origin)
//!   when a hypothesis needs the fits: front block, the middle blocks
//!   (merged once whenever they change), back block.

use std::collections::VecDeque;

use crate::recognize::fit_moments::decay;
pub use crate::recognize::fit_moments::{rates, FitSums, GRID};

/// One block of consecutive samples: every task's moments, `φ` from the
/// block's first sample.
#[derive(Debug, Clone)]
struct Block {
    t0: f64,
    tasks: Vec<FitSums>,
}

/// The fits of every task of a pool over a sliding window (oldest sample
/// removed first), in blocks.
///
/// The newest sample is added at once to the running total (every sample
/// of the window, `φ` from the front block's origin), which is what the
/// hypothesis reads, and joins its block only later ("pending"), so that a
/// push costs one Welford update; the block update and the merge of the
/// blocks for the next push are done by [`FitWindow::prepare`], between
/// samples, or else by the next call that needs them.
#[derive(Debug, Clone)]
pub struct FitWindow {
    rates: [f64; GRID],
    dims: Vec<usize>,
    block: f64,
    blocks: VecDeque<Block>,
    spare: Vec<Block>,
    /// The blocks between the front and the back, merged from `middle_t0`.
    middle: Vec<FitSums>,
    middle_t0: f64,
    middle_valid: bool,
    /// Every sample of the window (the pending one too), from the front
    /// block's origin, when `total_valid`.
    total: Vec<FitSums>,
    total_valid: bool,
    /// The newest sample, counted in `total`, not yet in its block: time,
    /// coordinates, `φ` from its block's origin.
    pending: Option<(f64, [f64; GRID])>,
    pending_y: Vec<f64>,
    /// Task `i`'s coordinates are `y[offsets[i]..offsets[i + 1]]` (the
    /// dimensions summed).
    offsets: Vec<usize>,
    /// `e^(−λ_g Δ)` by `Δ`: of the middle and back origins after the
    /// front's, and of the newest sample's block origin after the front's.
    scales: [(f64, [f64; GRID]); 3],
    /// Changes of the samples held (pushes, pops, clears).
    generation: u64,
}

impl FitWindow {
    /// Empty fits for tasks of the given dimensions, blocks of at most
    /// `block` seconds.
    pub fn new(dims: &[usize], block: f64) -> Self {
        let sums = || dims.iter().map(|&m| FitSums::new(m)).collect::<Vec<_>>();
        Self {
            rates: rates(),
            dims: dims.to_vec(),
            block,
            blocks: VecDeque::new(),
            spare: Vec::new(),
            middle: sums(),
            middle_t0: 0.0,
            middle_valid: false,
            total: sums(),
            total_valid: false,
            pending: None,
            pending_y: Vec::new(),
            offsets: std::iter::once(0)
                .chain(dims.iter().scan(0, |acc, &m| {
                    *acc += m;
                    Some(*acc)
                }))
                .collect(),
            scales: [(f64::NAN, [1.0; GRID]); 3],
            generation: 0,
        }
    }

    /// Forgets every sample.
    pub fn clear(&mut self) {
        self.spare.extend(self.blocks.drain(..));
        self.pending = None;
        self.middle_valid = false;
        self.total_valid = false;
        self.generation += 1;
    }

    /// Whether a sample at `t` starts a new block.
    fn starts_block(&self, t: f64) -> bool {
        self.blocks.back().is_none_or(|b| t - b.t0 >= self.block)
    }

    /// The pending sample joins its block (a new one if it starts one).
    fn flush(&mut self) {
        let Some((t, phi)) = self.pending.take() else {
            return;
        };
        if self.starts_block(t) {
            let mut b = self.spare.pop().unwrap_or_else(|| Block {
                t0: t,
                tasks: self.dims.iter().map(|&m| FitSums::new(m)).collect(),
            });
            b.t0 = t;
            for f in &mut b.tasks {
                f.clear();
            }
            self.blocks.push_back(b);
            self.middle_valid = false;
        }
        let b = self.blocks.back_mut().expect("a block");
        let (y, offsets) = (&self.pending_y, &self.offsets);
        for (i, f) in b.tasks.iter_mut().enumerate() {
            f.update(&phi, &y[offsets[i]..offsets[i + 1]], 1.0);
        }
    }

    /// Adds the newest sample: time `t`, task `i`'s coordinates
    /// `y[offsets[i]..offsets[i + 1]]` (offsets: the task dimensions summed,
    /// as the evaluator stacks them). Returns its `φ` (from its block's
    /// origin), to be given back to [`FitWindow::pop`].
    pub fn push(&mut self, t: f64, y: &[f64]) -> [f64; GRID] {
        self.flush();
        self.total();
        let t0 = if self.starts_block(t) {
            t
        } else {
            self.blocks.back().expect("a block").t0
        };
        let front = self.blocks.front().map_or(t0, |b| b.t0);
        let phi = decay(&self.rates, t - t0);
        let s = scaled(&self.rates, &mut self.scales[2], t0 - front);
        let phi_front: [f64; GRID] = std::array::from_fn(|g| phi[g] * s[g]);
        let offsets = &self.offsets;
        for (i, f) in self.total.iter_mut().enumerate() {
            f.update(&phi_front, &y[offsets[i]..offsets[i + 1]], 1.0);
        }
        self.pending = Some((t, phi));
        self.pending_y.clear();
        self.pending_y.extend_from_slice(y);
        self.generation += 1;
        phi
    }

    /// Removes the oldest sample: its `φ` as [`FitWindow::push`] returned
    /// it (the same block: samples and blocks leave in order), coordinates
    /// as given to `push`.
    pub fn pop(&mut self, phi: &[f64; GRID], y: &[f64]) {
        self.flush();
        let Some(b) = self.blocks.front_mut() else {
            return;
        };
        let offsets = &self.offsets;
        for (i, f) in b.tasks.iter_mut().enumerate() {
            f.update(phi, &y[offsets[i]..offsets[i + 1]], -1.0);
        }
        if b.tasks.first().is_none_or(|f| f.count() < 1.0) {
            let b = self.blocks.pop_front().expect("front");
            self.spare.push(b);
            self.middle_valid = false;
        }
        self.total_valid = false;
        self.generation += 1;
    }

    /// A count of the changes of the samples held: equal, the fits are.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Does ahead what the next [`FitWindow::push`] would otherwise do
    /// first: the pending sample joins its block, and the blocks are
    /// merged into the total if a removal invalidated it.
    pub fn prepare(&mut self) {
        self.flush();
        self.total();
    }

    /// `total` from the blocks (front, middle merged once per change of
    /// the blocks, back), if a removal or a clear invalidated it; no sample
    /// is pending then (a removal first moves it into its block).
    fn total(&mut self) {
        if self.total_valid {
            return;
        }
        debug_assert!(self.pending.is_none(), "pending sample in an invalid total");
        let nb = self.blocks.len();
        if !self.middle_valid && nb > 2 {
            self.middle_t0 = self.blocks[1].t0;
            for f in &mut self.middle {
                f.clear();
            }
            for b in self.blocks.range(1..nb - 1) {
                // φ from middle_t0 = e^(−λ (b.t0 − middle_t0)) × φ from b.t0
                let s = decay(&self.rates, b.t0 - self.middle_t0);
                for (m, f) in self.middle.iter_mut().zip(&b.tasks) {
                    m.merge_scaled(f, &s);
                }
            }
            self.middle_valid = true;
        }
        let Some(front) = self.blocks.front() else {
            for tot in &mut self.total {
                tot.clear();
            }
            self.total_valid = true;
            return;
        };
        let t0 = front.t0;
        for (tot, f) in self.total.iter_mut().zip(&front.tasks) {
            tot.clone_from(f);
        }
        if nb > 2 {
            let s = scaled(&self.rates, &mut self.scales[0], self.middle_t0 - t0);
            for (tot, m) in self.total.iter_mut().zip(&self.middle) {
                tot.merge_scaled(m, &s);
            }
        }
        if nb > 1 {
            let back = &self.blocks[nb - 1];
            let s = scaled(&self.rates, &mut self.scales[1], back.t0 - t0);
            for (tot, f) in self.total.iter_mut().zip(&back.tasks) {
                tot.merge_scaled(f, &s);
            }
        }
        self.total_valid = true;
    }

    /// Every task's moments over the whole window, `φ` from its oldest sample.
    pub fn merged(&mut self) -> &[FitSums] {
        self.total();
        &self.total
    }
}

/// `e^(−λ_g Δ)`, cached in `slot` by `Δ`.
fn scaled(rates: &[f64; GRID], slot: &mut (f64, [f64; GRID]), delta: f64) -> [f64; GRID] {
    if slot.0 != delta {
        *slot = (delta, decay(rates, delta));
    }
    slot.1
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Least squares of `a φ + c` at each grid rate, centred (the reference).
    fn direct(ts: &[f64], ys: &[f64], rate: f64) -> f64 {
        let phi: Vec<f64> = ts.iter().map(|t| (-rate * (t - ts[0])).exp()).collect();
        let n = ts.len() as f64;
        let (mp, my) = (phi.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
        let sxx: f64 = phi.iter().map(|p| (p - mp) * (p - mp)).sum();
        let sxy: f64 = phi.iter().zip(ys).map(|(p, y)| (p - mp) * (y - my)).sum();
        let a = if sxx > 0.0 { sxy / sxx } else { 0.0 };
        phi.iter()
            .zip(ys)
            .map(|(p, y)| {
                let r = y - my - a * (p - mp);
                r * r
            })
            .sum()
    }

    /// Slides a window of `width + 1` samples of one coordinate over
    /// `(ts, ys)` in blocks of `block` s, calling `visit(k, fits)` after
    /// sample `k` joined; returns the fits at the end.
    fn slide(
        ts: &[f64],
        ys: &[f64],
        width: usize,
        block: f64,
        mut visit: impl FnMut(usize, &mut FitWindow),
    ) -> FitWindow {
        let mut f = FitWindow::new(&[1], block);
        let mut phis = Vec::new();
        for k in 0..ts.len() {
            if k > width {
                let j = k - width - 1;
                f.pop(&phis[j], &ys[j..j + 1]);
            }
            phis.push(f.push(ts[k], &ys[k..k + 1]));
            visit(k, &mut f);
        }
        f
    }

    /// The windowed fits against a direct, centred least-squares fit of
    /// the same samples, at every grid rate, as the window fills and slides
    /// (blocks created and retired), for several block lengths.
    #[test]
    #[allow(clippy::needless_range_loop)]
    fn sliding_fits_match_direct_least_squares() {
        let rates = rates();
        let dt = 0.005;
        let ts: Vec<f64> = (0..900).map(|k| k as f64 * dt).collect();
        let ys: Vec<f64> = ts
            .iter()
            .map(|t| 0.3 * (-2.7 * t).exp() + 0.01 * (7.0 * t).sin() + 0.05)
            .collect();
        let width = 200;
        for block in [0.05, 0.25, 10.0] {
            slide(&ts, &ys, width, block, |k, f| {
                let lo = k.saturating_sub(width);
                if k - lo < 10 || (block > 1.0 && k > width + 50) {
                    return;
                }
                let merged = f.merged()[0].clone();
                for g in 0..GRID {
                    let want = direct(&ts[lo..=k], &ys[lo..=k], rates[g]);
                    let got = merged.residual(g);
                    assert!(
                        (got - want).abs() <= 1e-9 * want + 1e-15,
                        "block {block}, sample {k}, rate {}: {got} vs {want}",
                        rates[g]
                    );
                }
            });
        }
    }

    /// One block (no retirement) drifts once the window slides: the
    /// reason for blocks. Kept as a check that the test above can fail.
    #[test]
    fn one_block_loses_digits_when_sliding() {
        let rates = rates();
        let dt = 0.005;
        let ts: Vec<f64> = (0..700).map(|k| k as f64 * dt).collect();
        let ys: Vec<f64> = ts.iter().map(|t| 0.3 * (-2.7 * t).exp() + 0.05).collect();
        let width = 200;
        let mut f = slide(&ts, &ys, width, 100.0, |_, _| {});
        let lo = ts.len() - 1 - width;
        let want = direct(&ts[lo..], &ys[lo..], rates[GRID - 1]);
        let got = f.merged()[0].residual(GRID - 1);
        assert!((got - want).abs() > 1e-6 * want, "{got} vs {want}");
    }
}
