//! What numbers are accepted where they enter: command-line flags, TOML
//! fields and recording cells are all checked against a [`Limit`] (a real
//! quantity: finite, in a physical range) or a [`Count`] (an integer that
//! memory or time depend on), and refused with an [`OutOfRange`] that states
//! the limit. The caller names the flag, field or cell.
//!
//! One place for every range, so that `revctl simulate --duration`, a
//! scenario's `duration` and the step count they imply agree.

use std::fmt;

/// The accepted range of a real quantity: finite, within `[min, max]` (or
/// `(min, max]` when `min_excluded`); an infinite bound means no bound on
/// that side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    /// What the quantity is, for the message (`"a duration"`).
    pub what: &'static str,
    /// Its unit (`"s"`; empty if none).
    pub unit: &'static str,
    /// Smallest accepted value.
    pub min: f64,
    /// Largest accepted value.
    pub max: f64,
    /// Whether `min` itself is refused (a strictly positive quantity).
    pub min_excluded: bool,
}

/// The accepted range of an integer quantity, `[min, max]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Count {
    /// What the quantity is, for the message (`"a step count"`).
    pub what: &'static str,
    /// Its unit (`"samples"`; empty if none).
    pub unit: &'static str,
    /// Smallest accepted value.
    pub min: u64,
    /// Largest accepted value.
    pub max: u64,
}

/// A number refused by its [`Limit`] or [`Count`]; the message states the
/// value and the accepted range (the caller adds which flag, field or cell).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum OutOfRange {
    /// NaN or infinite.
    #[error("{} is not a finite number ({})", num(*value), limit)]
    NotFinite {
        /// The value.
        value: f64,
        /// The range it should be in.
        limit: Limit,
    },
    /// Finite, but outside the range.
    #[error("{}{} is {} ({})", num(*value), space(limit.unit), limit.outside(), limit.what)]
    Outside {
        /// The value.
        value: f64,
        /// The range it should be in.
        limit: Limit,
    },
    /// An integer outside its range.
    #[error("{value}{} is outside {}..={}{} ({})", space(limit.unit), limit.min, limit.max, space(limit.unit), limit.what)]
    Count {
        /// The value.
        value: u64,
        /// The range it should be in.
        limit: Count,
    },
}

impl Limit {
    /// `[min, max]`.
    pub const fn new(what: &'static str, unit: &'static str, min: f64, max: f64) -> Limit {
        Limit {
            what,
            unit,
            min,
            max,
            min_excluded: false,
        }
    }

    /// `(min, max]`: `min` itself refused.
    pub const fn above(what: &'static str, unit: &'static str, min: f64, max: f64) -> Limit {
        Limit {
            what,
            unit,
            min,
            max,
            min_excluded: true,
        }
    }

    /// `[-bound, bound]`.
    pub const fn symmetric(what: &'static str, unit: &'static str, bound: f64) -> Limit {
        Limit::new(what, unit, -bound, bound)
    }

    /// Whether `x` is accepted.
    pub fn contains(&self, x: f64) -> bool {
        x.is_finite()
            && x <= self.max
            && if self.min_excluded {
                x > self.min
            } else {
                x >= self.min
            }
    }

    /// `x` if accepted, else why not.
    pub fn check(&self, x: f64) -> Result<f64, OutOfRange> {
        if self.contains(x) {
            Ok(x)
        } else if x.is_finite() {
            Err(OutOfRange::Outside {
                value: x,
                limit: *self,
            })
        } else {
            Err(OutOfRange::NotFinite {
                value: x,
                limit: *self,
            })
        }
    }

    /// Every element of `xs` checked; the index (0-based) of the first refused.
    pub fn check_all(&self, xs: &[f64]) -> Result<(), (usize, OutOfRange)> {
        for (i, &x) in xs.iter().enumerate() {
            self.check(x).map_err(|e| (i, e))?;
        }
        Ok(())
    }

    /// What decides how the range reads: whether `min` is finite, whether
    /// `max` is, whether `min` is excluded.
    fn ends(&self) -> (bool, bool, bool) {
        (
            self.min.is_finite(),
            self.max.is_finite(),
            self.min_excluded,
        )
    }

    /// The accepted range as text: `"in (0, 1000] s"`, `"of at least 1e-6 s"`.
    pub fn range(&self) -> String {
        let (lo, hi) = (num(self.min), num(self.max));
        let u = space(self.unit);
        match self.ends() {
            (true, true, false) => format!("in [{lo}, {hi}]{u}"),
            (true, true, true) => format!("in ({lo}, {hi}]{u}"),
            (true, false, false) => format!("of at least {lo}{u}"),
            (true, false, true) => format!("above {lo}{u}"),
            (false, true, _) => format!("of at most {hi}{u}"),
            (false, false, _) => "of any finite value".to_owned(),
        }
    }

    /// Where a finite refused value lies: `"outside [0, 10] s"`, `"below 1e-6 s"`.
    fn outside(&self) -> String {
        let (lo, hi) = (num(self.min), num(self.max));
        let u = space(self.unit);
        match self.ends() {
            (true, true, false) => format!("outside [{lo}, {hi}]{u}"),
            (true, true, true) => format!("outside ({lo}, {hi}]{u}"),
            (true, false, false) => format!("below {lo}{u}"),
            (true, false, true) => format!("not above {lo}{u}"),
            (false, _, _) => format!("above {hi}{u}"),
        }
    }
}

impl Count {
    /// `[min, max]`.
    pub const fn new(what: &'static str, unit: &'static str, min: u64, max: u64) -> Count {
        Count {
            what,
            unit,
            min,
            max,
        }
    }

    /// `x` if accepted, else why not.
    pub fn check(&self, x: u64) -> Result<u64, OutOfRange> {
        if (self.min..=self.max).contains(&x) {
            Ok(x)
        } else {
            Err(OutOfRange::Count {
                value: x,
                limit: *self,
            })
        }
    }

    /// As [`Count::check`] for a `usize`.
    pub fn check_usize(&self, x: usize) -> Result<usize, OutOfRange> {
        self.check(x as u64).map(|_| x)
    }
}

impl fmt::Display for Limit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {}", self.what, self.range())
    }
}

fn space(unit: &str) -> String {
    if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    }
}

/// A number as a person writes it: `1e300`, not 301 digits; `0.005`.
pub fn num(x: f64) -> String {
    let a = x.abs();
    if x.is_finite() && a != 0.0 && !(1e-4..1e6).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

// ------------------------------------------------------------ the limits

/// Time stamps of a recording (about 30 years either side of 0).
pub const TIME: Limit = Limit::symmetric("a time", "s", 1e9);
/// The step between two samples of a recording (1 MHz at most).
pub const SAMPLE_STEP: Limit = Limit::new("a sample period", "s", 1e-6, f64::INFINITY);
/// [`SAMPLE_STEP`]'s least step in nanoseconds (stamps on the wire and in bags).
pub const SAMPLE_STEP_MIN_NS: u64 = 1_000;
/// A configuration coordinate without finite joint limits (free-flyer
/// translation, continuous joint), in a recording or a posture.
pub const COORDINATE: Limit = Limit::symmetric("a coordinate", "m or rad", 1e3);
/// A joint velocity (a recording's `v.` columns).
pub const VELOCITY: Limit = Limit::symmetric("a joint velocity", "m/s or rad/s", 1e3);
/// A position in the world (targets, offsets, scene and gaze points, root placements).
pub const POSITION: Limit = Limit::symmetric("a position", "m", 1e3);
/// An image coordinate of a Gaze target (normalised: x/z, y/z).
pub const IMAGE: Limit = Limit::symmetric("an image coordinate", "", 10.0);
/// An angle of an orientation (roll, pitch, yaw).
pub const ANGLE: Limit = Limit::symmetric("an angle", "rad", 10.0);
/// A quaternion component (its norm is checked too).
pub const QUATERNION: Limit = Limit::symmetric("a quaternion component", "", 2.0);

/// The recogniser's absolute stop threshold on `∫‖P q̇‖² dt`.
pub const EPSILON: Limit = Limit::new("a stop threshold", "rad²/s", 0.0, 1e6);
/// The recogniser's Savitzky–Golay window.
pub const SMOOTH: Limit = Limit::new("a smoothing window", "s", 0.0, 10.0);
/// Joint-angle noise σ (emulated sensors).
pub const NOISE: Limit = Limit::new("a noise standard deviation", "rad", 0.0, 0.1);
/// Joint-velocity noise σ (emulated sensors).
pub const VELOCITY_NOISE: Limit =
    Limit::new("a velocity noise standard deviation", "rad/s", 0.0, 10.0);
/// Stamp jitter, as a fraction of the sample period (below a half: the
/// stamps stay increasing).
pub const JITTER: Limit = Limit::new("a stamp jitter", "periods", 0.0, 0.45);

/// A scenario's (or sequence's) duration.
pub const DURATION: Limit = Limit::above("a duration", "s", 0.0, 1000.0);
/// How long `revctl record` records (a day at most).
pub const RECORD_DURATION: Limit = Limit::above("a recording duration", "s", 0.0, 86_400.0);
/// A control period.
pub const DT: Limit = Limit::new("a control period", "s", 1e-4, 0.1);
/// Control steps of a simulation (memory grows with them).
pub const STEPS: Count = Count::new("a step count (duration / dt)", "steps", 10, 200_000);
/// A task's gain λ.
pub const GAIN: Limit = Limit::above("a gain", "1/s", 0.0, 100.0);
/// Gain × control period: the discrete law needs two samples per time constant.
pub const GAIN_DT: f64 = 0.5;
/// Publication rate (`simulate --publish --rate`; 0: as fast as possible).
pub const RATE: Limit = Limit::new("a rate", "Hz", 0.0, 100_000.0);
/// Encoder resolution of `simulate --quantize`.
pub const QUANTIZE_BITS: Count = Count::new("an encoder resolution", "bits", 4, 32);

/// Noise seeds per level of `revctl evaluate`.
pub const SEEDS: Count = Count::new("a number of noise seeds", "", 0, 1000);
/// Random stacks of `revctl evaluate --random`.
pub const RANDOM_CASES: Count = Count::new("a number of random stacks", "", 1, 10_000);
/// Worker threads.
pub const JOBS: Count = Count::new("a number of worker threads", "", 1, 256);
/// Good samples around the faulty one of `revctl inject` (200 Hz).
pub const INJECT_SAMPLES: Count = Count::new("a number of samples", "samples", 0, 10_000);

/// The daemon's window length.
pub const WINDOW: Limit = Limit::new("a window length", "s", 0.01, 10.0);
/// The daemon's hop.
pub const HOP: Count = Count::new("a hop", "samples", 1, 100_000);
/// Samples buffered by the daemon's subscriber.
pub const SUBSCRIBER_BUFFER: Count = Count::new("a buffer size", "samples", 1, 4096);
/// Hypotheses kept for late joiners.
pub const HISTORY: Count = Count::new("a history size", "hypotheses", 0, 1024);
/// Publishers per service.
pub const PUBLISHERS: Count = Count::new("a number of publishers", "", 1, 16);
/// Subscribers per service.
pub const SUBSCRIBERS: Count = Count::new("a number of subscribers", "", 1, 64);
/// Clients of the status service.
pub const CLIENTS: Count = Count::new("a number of clients", "", 1, 64);

/// The values a recording may hold for a joint with finite limits: the
/// limits widened by their width (at least 1 rad or m) on each side, so that
/// noise and calibration offsets pass and a value that is no reading of the
/// joint does not.
pub fn joint_range(lower: f64, upper: f64) -> Limit {
    let w = (upper - lower).max(1.0);
    Limit::new(
        "a value of this joint (its limits widened by their width on each side)",
        "",
        lower - w,
        upper + w,
    )
}

/// The values a configuration coordinate `c` of `model` may take where a
/// configuration enters (recordings, postures): free-flyer translation and
/// joints without limits within [`COORDINATE`], quaternion components
/// within [`QUATERNION`], other joints within [`joint_range`].
pub fn coordinate_limit(model: &crate::model::Model, c: usize) -> Limit {
    let free_flyer = model.has_free_flyer();
    let (lo, hi) = (model.lower_limit[c], model.upper_limit[c]);
    if free_flyer && c < 3 {
        COORDINATE
    } else if free_flyer && c < 7 {
        QUATERNION
    } else if lo.is_finite() && hi.is_finite() {
        joint_range(lo, hi)
    } else {
        COORDINATE
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_state_value_and_range() {
        let e = DURATION.check(1e9).unwrap_err().to_string();
        assert_eq!(e, "1e9 s is outside (0, 1000] s (a duration)");
        let e = SMOOTH.check(f64::INFINITY).unwrap_err().to_string();
        assert_eq!(
            e,
            "inf is not a finite number (a smoothing window in [0, 10] s)"
        );
        let e = EPSILON.check(-1.0).unwrap_err().to_string();
        assert!(e.starts_with("-1 rad²/s is outside [0, 1e6]"), "{e}");
        let e = HISTORY.check(1_000_000_000).unwrap_err().to_string();
        assert_eq!(
            e,
            "1000000000 hypotheses is outside 0..=1024 hypotheses (a history size)"
        );
        assert_eq!(SAMPLE_STEP.range(), "of at least 1e-6 s");
        assert_eq!(SAMPLE_STEP_MIN_NS as f64, (SAMPLE_STEP.min * 1e9).round());
        let e = SAMPLE_STEP.check(5e-303).unwrap_err().to_string();
        assert_eq!(e, "5e-303 s is below 1e-6 s (a sample period)");
    }

    #[test]
    fn bounds_are_inclusive_unless_excluded() {
        assert!(DURATION.check(0.0).is_err());
        assert!(DURATION.check(1000.0).is_ok());
        assert!(SMOOTH.check(0.0).is_ok());
        assert!(SMOOTH.check(f64::NAN).is_err());
        assert!(SMOOTH.check(-0.0).is_ok());
        assert!(QUANTIZE_BITS.check(3).is_err());
        assert_eq!(QUANTIZE_BITS.check(32), Ok(32));
    }
}
