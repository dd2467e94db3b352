//! The engine's rolling hypothesis ([`window::Hypothesis`], seconds since
//! the session's first sample) as the wire's [`Hypothesis`] (CLOCK_MONOTONIC
//! ns, pool indices as bytes, fixed capacity). Here rather than in `msg`,
//! so that the wire format does not depend on the recogniser.

use crate::msg::{
    Hypothesis, HYPOTHESIS_HELD, HYPOTHESIS_MEASURED, HYPOTHESIS_SWITCHED, MAX_ACTIVE,
};
use crate::window;

/// Encodes the engine's hypothesis. Its times are seconds after
/// `origin_ns` (the session's first stamp); `stamp_ns` is the newest
/// sample's exact stamp. Counters and hashes are left at 0 for the caller.
/// Tasks beyond [`MAX_ACTIVE`] (or with an index above 255) are cut.
pub fn encode_hypothesis(
    h: &window::Hypothesis,
    seq: u64,
    stamp_ns: u64,
    origin_ns: u64,
) -> Hypothesis {
    let to_ns = |t: f64| origin_ns.saturating_add((t.max(0.0) * 1e9).round() as u64);
    let mut m = Hypothesis {
        seq,
        stamp_ns,
        window_start_ns: to_ns(h.window.0),
        window_end_ns: to_ns(h.window.1),
        flags: if h.switched { HYPOTHESIS_SWITCHED } else { 0 }
            | if h.held { HYPOTHESIS_HELD } else { 0 }
            | if h.measured { HYPOTHESIS_MEASURED } else { 0 },
        norm_initial: h.norm_initial,
        norm_final: h.norm_final,
        samples: h.samples.min(u32::MAX as usize) as u32,
        ..Hypothesis::ZERO
    };
    let mut n = 0;
    for (k, &i) in h.active.iter().enumerate().take(MAX_ACTIVE) {
        let Ok(i) = u8::try_from(i) else { break };
        m.active[k] = i;
        m.residues[k] = h.residues.get(k).copied().unwrap_or(f64::NAN);
        m.gains[k] = h.gains.get(k).copied().unwrap_or(f64::NAN);
        n += 1;
    }
    m.n_active = n as u32;
    let norms = h.norms_after.len().min(MAX_ACTIVE);
    m.norms_after[..norms].copy_from_slice(&h.norms_after[..norms]);
    m.n_norms = norms as u32;
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encode_keeps_order_and_converts_times() {
        let h = window::Hypothesis {
            stamp: 1.0,
            window: (0.5, 1.0),
            active: vec![3, 1],
            residues: vec![0.1, 0.2],
            gains: vec![2.0, 3.0],
            norms_after: vec![0.5, 0.01],
            norm_initial: 1.0,
            norm_final: 0.01,
            samples: 101,
            switched: false,
            held: false,
            lag: 0.0,
            noise_sigma: 0.0,
            measured: true,
        };
        let m = encode_hypothesis(&h, 9, 2_000_000_000, 1_000_000_000);
        assert_eq!(m.active(), &[3, 1]);
        assert_eq!(m.gains(), &[2.0, 3.0]);
        assert_eq!(m.window_start_ns, 1_500_000_000);
        assert_eq!(m.window_end_ns, 2_000_000_000);
        assert_eq!(m.norms_after(), &[0.5, 0.01]);
        assert_eq!(m.flags, crate::msg::HYPOTHESIS_MEASURED);
    }
}
