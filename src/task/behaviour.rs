//! Behaviour models `ė*`: what a task's controller asks of its error.
//! The tasks do not know their behaviour; a stack entry pairs them.

use std::fmt::Debug;

/// A reference behaviour for a task error.
pub trait Behaviour: Debug + Send + Sync {
    /// Model name as in the pool TOML (`"exponential"`).
    fn name(&self) -> &'static str;
    /// The desired error rate `ė*` at time `t` since the task started, for
    /// the current error `e` and the error `e0` at the start.
    fn desired_rate(&self, t: f64, e: &[f64], e0: &[f64], out: &mut [f64]);
}

/// Exponential decrease, paper eq. (1): `ė* = −λ e`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exponential {
    /// The gain λ > 0 (1/s).
    pub gain: f64,
}

impl Behaviour for Exponential {
    fn name(&self) -> &'static str {
        "exponential"
    }

    fn desired_rate(&self, _t: f64, e: &[f64], _e0: &[f64], out: &mut [f64]) {
        for (o, x) in out.iter_mut().zip(e) {
            *o = -self.gain * x;
        }
    }
}

/// The behaviour models a pool can name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BehaviourKind {
    /// [`Exponential`].
    Exponential,
}

impl BehaviourKind {
    /// The behaviour with its generation parameter.
    pub fn with_gain(self, gain: f64) -> Box<dyn Behaviour> {
        match self {
            BehaviourKind::Exponential => Box::new(Exponential { gain }),
        }
    }

    /// Name as in the TOML.
    pub fn name(self) -> &'static str {
        match self {
            BehaviourKind::Exponential => "exponential",
        }
    }
}
