//! Scoring a timeline of hypotheses against the phases of a sequence: how
//! soon each phase's stack is recognised, how much of the time it is, how
//! often the hypothesis changes inside a phase. The same semantics as the
//! acceptance checks' `timeline.py`:
//!
//! - a phase runs from its start `s` to the next phase's start (the last
//!   one to the recording's `end`);
//! - a hypothesis belongs to the phase its time `t` (the newest sample it
//!   took into account, in the recording's seconds) falls in, `s ≤ t < e`;
//! - **delay**: the first such `t` whose active set equals the phase's
//!   stack (as sets), minus `s`; none if it never does;
//! - **right**: of the phase's hypotheses with `t ≥ s + grace`, those
//!   equal to the stack;
//! - **flicker**: changes of the set between consecutive hypotheses of the
//!   phase from its first right one on.
//!
//! Pure: the caller names the tasks (pool names) on both sides.

use std::collections::BTreeSet;

/// A set of task names.
pub type TaskSet = BTreeSet<String>;

/// One phase scored.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseScore {
    /// Start (s).
    pub start: f64,
    /// End (s): the next phase's start, or the recording's end.
    pub end: f64,
    /// The stack to recognise.
    pub want: TaskSet,
    /// Time from the start to the first right hypothesis (s); `None`: never.
    pub delay: Option<f64>,
    /// Right hypotheses from `start + grace` on ...
    pub right: usize,
    /// ... of this many counted.
    pub counted: usize,
    /// Changes of the set from the first right hypothesis on.
    pub flicker: usize,
    /// Hypotheses in the phase.
    pub hypotheses: usize,
}

/// The phases together.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Right / counted over every phase (0 when nothing was counted).
    pub share: f64,
    /// Hypotheses counted (after the grace).
    pub counted: usize,
    /// The largest delay; `None` if some phase was never right.
    pub max_delay: Option<f64>,
    /// The most flicker of a phase.
    pub flicker: usize,
    /// Hypotheses in every phase.
    pub hypotheses: usize,
}

/// Scores `timeline` (time, active set; in time order) against `phases`
/// (start, stack; sorted by start), the last phase ending at `end`.
pub fn score(
    phases: &[(f64, TaskSet)],
    timeline: &[(f64, TaskSet)],
    end: f64,
    grace: f64,
) -> Vec<PhaseScore> {
    phases
        .iter()
        .enumerate()
        .map(|(k, (s, want))| {
            let s = *s;
            let e = phases.get(k + 1).map_or(end, |p| p.0);
            let inside: Vec<&(f64, TaskSet)> =
                timeline.iter().filter(|(t, _)| s <= *t && *t < e).collect();
            let first = inside.iter().find(|(_, a)| a == want).map(|(t, _)| *t);
            let counted: Vec<bool> = inside
                .iter()
                .filter(|(t, _)| *t >= s + grace)
                .map(|(_, a)| a == want)
                .collect();
            let after: Vec<&TaskSet> = match first {
                Some(f) => inside
                    .iter()
                    .filter(|(t, _)| *t >= f)
                    .map(|(_, a)| a)
                    .collect(),
                None => Vec::new(),
            };
            let flicker = after.windows(2).filter(|w| w[0] != w[1]).count();
            PhaseScore {
                start: s,
                end: e,
                want: want.clone(),
                delay: first.map(|f| f - s),
                right: counted.iter().filter(|&&r| r).count(),
                counted: counted.len(),
                flicker,
                hypotheses: inside.len(),
            }
        })
        .collect()
}

/// The phases' scores together.
pub fn summary(scores: &[PhaseScore]) -> Summary {
    let right: usize = scores.iter().map(|p| p.right).sum();
    let counted: usize = scores.iter().map(|p| p.counted).sum();
    let max_delay = scores
        .iter()
        .map(|p| p.delay)
        .try_fold(f64::NEG_INFINITY, |m, d| d.map(|d| m.max(d)))
        .filter(|_| !scores.is_empty());
    Summary {
        share: if counted > 0 {
            right as f64 / counted as f64
        } else {
            0.0
        },
        counted,
        max_delay,
        flicker: scores.iter().map(|p| p.flicker).max().unwrap_or(0),
        hypotheses: scores.iter().map(|p| p.hypotheses).sum(),
    }
}

/// Parses a recording's `phases` metadata, `0=a+b+c; 2=a+b+c+d; 4=a+b+d`
/// (what `revctl simulate` writes for a sequence): per phase its start (s)
/// and stack, sorted by start.
pub fn parse_phases(text: &str) -> Result<Vec<(f64, TaskSet)>, String> {
    let mut out = Vec::new();
    for part in text.split(';').map(str::trim).filter(|p| !p.is_empty()) {
        let (t, tasks) = part
            .split_once('=')
            .ok_or_else(|| format!("'{part}' is not TIME=TASK+TASK..."))?;
        let t: f64 = t
            .trim()
            .parse()
            .map_err(|_| format!("'{}' is not a time", t.trim()))?;
        crate::limits::TIME.check(t).map_err(|e| e.to_string())?;
        let set: TaskSet = tasks
            .split('+')
            .map(str::trim)
            .filter(|x| !x.is_empty())
            .map(str::to_owned)
            .collect();
        out.push((t, set));
    }
    if out.is_empty() {
        return Err("no phase".into());
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(out)
}

/// The `p`-quantile (nearest rank) of some values; `None` if there are none.
pub fn quantile(values: &[f64], p: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let k = ((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
    Some(v[k])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(names: &[&str]) -> TaskSet {
        names.iter().map(|s| s.to_string()).collect()
    }

    /// Phases 0 = {a, b}, 1 = {a, b, c}, 2 = {a, c}; end 3.
    fn phases() -> Vec<(f64, TaskSet)> {
        vec![
            (0.0, set(&["a", "b"])),
            (1.0, set(&["a", "b", "c"])),
            (2.0, set(&["a", "c"])),
        ]
    }

    /// One hypothesis every 0.1 s at t = 0.1 .. 2.9 from `f(t)`.
    fn timeline(f: impl Fn(f64) -> TaskSet) -> Vec<(f64, TaskSet)> {
        (1..30).map(|k| k as f64 * 0.1).map(|t| (t, f(t))).collect()
    }

    #[test]
    fn a_perfect_timeline_scores_full_marks() {
        let tl = timeline(|t| {
            phases()
                .iter()
                .rev()
                .find(|p| p.0 <= t + 1e-12)
                .unwrap()
                .1
                .clone()
        });
        let r = score(&phases(), &tl, 3.0, 0.15);
        assert_eq!(r.len(), 3);
        assert_eq!(r[2].end, 3.0);
        for p in &r {
            assert_eq!(p.right, p.counted);
            assert_eq!(p.flicker, 0);
        }
        let s = summary(&r);
        assert_eq!(s.share, 1.0);
        assert_eq!(s.hypotheses, 29);
        assert!(s.max_delay.unwrap() < 0.1 + 1e-9);
    }

    #[test]
    fn delays_grace_and_flicker_follow_the_definitions() {
        // Phase 1 recognised at 1.3 (delay 0.3), wrong at 1.5 once (two
        // changes: flicker 2), phase 2 never right.
        let tl = timeline(|t| {
            if t < 1.0 - 1e-9 {
                set(&["a", "b"])
            } else if t < 1.25 || (t > 1.45 && t < 1.55) {
                set(&["a", "b", "d"])
            } else if t < 2.0 - 1e-9 {
                set(&["a", "b", "c"])
            } else {
                set(&["a"])
            }
        });
        let r = score(&phases(), &tl, 3.0, 0.15);
        assert!((r[1].delay.unwrap() - 0.3).abs() < 1e-9, "{:?}", r[1]);
        assert_eq!(r[1].flicker, 2);
        // counted from 1.15: 1.2 .. 1.9 (8), right: 1.3, 1.4, 1.6 .. 1.9 (6)
        assert_eq!((r[1].right, r[1].counted), (6, 8));
        assert_eq!(r[2].delay, None);
        assert_eq!(r[2].flicker, 0);
        assert_eq!((r[2].right, r[2].counted), (0, 8));
        let s = summary(&r);
        assert_eq!(s.max_delay, None);
        assert_eq!(s.flicker, 2);
        // phase 0: t = 0.2 .. 0.9 counted (0.1 < 0.15), all right
        assert_eq!((r[0].right, r[0].counted), (8, 8));
        assert!((s.share - 14.0 / 24.0).abs() < 1e-12);
        // a hypothesis at exactly a phase's start belongs to it
        let tl = vec![(1.0, set(&["a", "b", "c"]))];
        let r = score(&phases(), &tl, 3.0, 0.15);
        assert_eq!(r[1].delay, Some(0.0));
        assert_eq!(r[0].hypotheses, 0);
    }

    #[test]
    fn empty_timelines_and_phase_texts() {
        let r = score(&phases(), &[], 3.0, 0.15);
        let s = summary(&r);
        assert_eq!(s.share, 0.0);
        assert_eq!(s.max_delay, None);
        assert_eq!(s.hypotheses, 0);
        let p = parse_phases(
            "0=twofeet+com+right_grab; 2=twofeet+com+right_grab+left_grab; 4=twofeet+com+left_grab",
        )
        .unwrap();
        assert_eq!(p.len(), 3);
        assert_eq!(p[1].0, 2.0);
        assert_eq!(p[2].1, set(&["twofeet", "com", "left_grab"]));
        assert!(parse_phases("").is_err());
        assert!(parse_phases("x=a").is_err());
        assert!(parse_phases("0 a").is_err());
        assert!(parse_phases("inf=a").is_err());
        assert_eq!(quantile(&[3.0, 1.0, 2.0], 0.5), Some(2.0));
        assert_eq!(quantile(&[3.0, 1.0, 2.0, 4.0], 0.5), Some(2.0));
        assert_eq!(quantile(&[], 0.5), None);
    }
}
