//! From a bag's messages to a robot's motion: joints matched by name,
//! stamps, the free-flyer (from the base topic, or placed on the pool's
//! first contact), resampling onto a uniform grid.

use crate::limits;
use crate::model::{forward_kinematics, normalize, Data, Model, QUATERNION_NORM_TOLERANCE};
use crate::recording::Trajectory;
use crate::task::{place_free_flyer, Pool};

use super::read::{Bag, BaseKind, BaseMessage};
use super::resample::{self, Timing};
use super::BagError;

/// Where the times of the samples come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StampSource {
    /// Every message's `header.stamp`.
    Header,
    /// The records' log times: some messages have no header stamp (zero).
    LogTime {
        /// Messages without a header stamp.
        unstamped: usize,
    },
}

impl StampSource {
    /// In words.
    pub fn name(self) -> &'static str {
        match self {
            StampSource::Header => "header.stamp",
            StampSource::LogTime { .. } => "the log time",
        }
    }
}

/// Where the free-flyer's coordinates come from.
#[derive(Debug, Clone, PartialEq)]
pub enum FreeFlyer {
    /// The robot has none.
    None,
    /// The base topic's poses, interpolated at the joint states' stamps.
    Topic {
        /// The topic.
        topic: String,
        /// Its message type.
        kind: BaseKind,
        /// Poses read.
        poses: usize,
        /// Joint states before the first or after the last pose (within a
        /// period), given the nearest pose.
        held: usize,
    },
    /// Placed so that the pool's first contact stays where it starts
    /// (`revctl::task::place_free_flyer`, as the generator does).
    Placed {
        /// The contact's name in the pool.
        contact: String,
        /// Its frame.
        frame: String,
        /// The configuration whose contact placement is kept (a posture name).
        start: String,
        /// The contact frame's position there (world, m).
        position: [f64; 3],
    },
}

/// What reading a bag as a motion did.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// The joint-state topic.
    pub topic: String,
    /// Joint-state messages read.
    pub messages: usize,
    /// Where the times come from.
    pub stamps: StampSource,
    /// The timing of the messages (period, jitter, gaps).
    pub timing: Timing,
    /// Samples on the uniform grid, if resampled (`None`: kept as they are).
    pub resampled: Option<usize>,
    /// The free-flyer.
    pub free_flyer: FreeFlyer,
    /// Joints of the messages that the robot does not have (not used).
    pub ignored: Vec<String>,
    /// Whether every message carries velocities (then used, as a
    /// recording's `v.JOINT` columns).
    pub velocities: bool,
    /// Stamp of the first message (ns, in the stamps' clock): time 0 of
    /// the trajectory.
    pub origin_ns: i64,
}

/// A bag read as a robot's motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    /// The configurations (the model's coordinates; times from 0 at the
    /// first message).
    pub trajectory: Trajectory,
    /// What was done.
    pub report: Report,
}

/// Where a free-flyer without a base topic starts.
#[derive(Debug, Clone, Copy)]
pub struct Start<'a> {
    /// Its name, for the report (`posture half_sitting`).
    pub name: &'a str,
    /// A configuration (nq): the pool's first contact stays where it is in it.
    pub q: &'a [f64],
}

impl Bag {
    /// The joint states as a motion of `model`: each message's joints
    /// matched by name (any order; joints the robot lacks are ignored; a
    /// missing one is an error naming them all), values checked as a
    /// recording's cells, stamps from `header.stamp` (the log time when
    /// any message but the first has none: a zero stamp is ROS' "not
    /// stamped", except on the first message, where it is time 0 of a clock
    /// starting there), sorted; with `resample`, jittered stamps or
    /// lost messages are resampled onto a uniform grid (`resample.rs`).
    /// The free-flyer comes from the base topic, or is placed so that
    /// `pool`'s first contact stays where it is in `start`.
    pub fn motion(
        &self,
        model: &Model,
        pool: &Pool,
        start: Start<'_>,
        resample: bool,
    ) -> Result<Motion, BagError> {
        let topic = &self.topics.joint_states;
        let n = self.joint_states.len();
        if n < 2 {
            return Err(BagError::NoMessages {
                topic: topic.clone(),
                got: n,
                needed: 2,
            });
        }
        let free_flyer = model.has_free_flyer();
        let offset = if free_flyer { 7 } else { 0 };
        let joints = &model.coordinate_names[offset..];
        // each distinct name list → the position of every robot joint in it
        let mut maps: Vec<Option<Vec<usize>>> = vec![None; self.names.len()];
        let mut ignored: Vec<String> = Vec::new();
        let ranges: Vec<limits::Limit> = (offset..model.nq)
            .map(|c| limits::coordinate_limit(model, c))
            .collect();
        let velocities = self.joint_states.iter().all(|m| !m.velocity.is_empty());
        let mut q = Vec::with_capacity(n);
        let mut v = velocities.then(|| Vec::with_capacity(n));
        for m in &self.joint_states {
            let names = &self.names[m.names];
            if maps[m.names].is_none() {
                let mut cols = Vec::with_capacity(joints.len());
                let mut missing = Vec::new();
                for j in joints {
                    match names.iter().position(|x| x == j) {
                        Some(i) => cols.push(i),
                        None => missing.push(j.clone()),
                    }
                }
                if !missing.is_empty() {
                    return Err(BagError::MissingJoints {
                        topic: topic.clone(),
                        index: m.index,
                        robot: model.name.clone(),
                        of: joints.len(),
                        missing,
                    });
                }
                for x in names {
                    if !joints.contains(x) && !ignored.contains(x) {
                        ignored.push(x.clone());
                    }
                }
                maps[m.names] = Some(cols);
            }
            let cols = maps[m.names].as_ref().expect("just made");
            let value = |k: usize, x: f64, limit: limits::Limit| {
                limit.check(x).map_err(|error| BagError::Value {
                    topic: topic.clone(),
                    index: m.index,
                    joint: joints[k].clone(),
                    error: Box::new(error),
                })
            };
            let mut qk = vec![0.0; model.nq];
            if free_flyer {
                qk[6] = 1.0;
            }
            for (k, &i) in cols.iter().enumerate() {
                qk[offset + k] = value(k, m.position[i], ranges[k])?;
            }
            q.push(qk);
            if let Some(v) = &mut v {
                let vk = cols
                    .iter()
                    .enumerate()
                    .map(|(k, &i)| value(k, m.velocity[i], limits::VELOCITY))
                    .collect::<Result<Vec<f64>, _>>()?;
                v.push(vk);
            }
        }
        // stamps: the header's, unless some message lacks one (a zero
        // stamp on the first message alone is time 0 of a clock that starts
        // there, as simulation time does)
        let rest = self.joint_states[1..]
            .iter()
            .filter(|m| m.stamp.is_zero())
            .count();
        let unstamped = if rest == 0 {
            0
        } else {
            rest + usize::from(self.joint_states[0].stamp.is_zero())
        };
        let stamps = if unstamped == 0 {
            StampSource::Header
        } else {
            StampSource::LogTime { unstamped }
        };
        let ns: Vec<i64> = self
            .joint_states
            .iter()
            .map(|m| match stamps {
                StampSource::Header => m.stamp.ns(),
                StampSource::LogTime { .. } => log_ns(m.log_time),
            })
            .collect();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&i| ns[i]);
        let min_step = limits::SAMPLE_STEP_MIN_NS as i64;
        for w in order.windows(2) {
            let step = ns[w[1]].saturating_sub(ns[w[0]]);
            if step < min_step {
                return Err(BagError::Stamps {
                    topic: topic.clone(),
                    first: self.joint_states[w[0]].index,
                    second: self.joint_states[w[1]].index,
                    step_ns: step,
                    clock: stamps.name(),
                });
            }
        }
        let origin_ns = ns[order[0]];
        let times: Vec<f64> = order
            .iter()
            .map(|&i| (ns[i] as i128 - origin_ns as i128) as f64 * 1e-9)
            .collect();
        let span = times[n - 1];
        if !limits::TIME.contains(span) {
            return Err(BagError::Span {
                topic: topic.clone(),
                seconds: span,
            });
        }
        let mut q: Vec<Vec<f64>> = order.iter().map(|&i| std::mem::take(&mut q[i])).collect();
        let mut v: Option<Vec<Vec<f64>>> =
            v.map(|mut v| order.iter().map(|&i| std::mem::take(&mut v[i])).collect());
        let timing = resample::timing(&times);
        if resample && timing.missing > n {
            return Err(BagError::Gaps {
                topic: topic.clone(),
                messages: n,
                missing: timing.missing,
                longest: timing.longest_step,
            });
        }

        // the free-flyer from the base topic
        let mut ff = FreeFlyer::None;
        if let Some((kind, poses)) = &self.base {
            let base_topic = self.topics.base.clone().unwrap_or_default();
            if !free_flyer {
                return Err(BagError::NoFreeFlyer {
                    topic: base_topic,
                    robot: model.name.clone(),
                });
            }
            let held = base_poses(
                &base_topic,
                poses,
                stamps,
                origin_ns,
                &times,
                timing.period,
                &order,
                &self.joint_states,
                &mut q,
            )?;
            ff = FreeFlyer::Topic {
                topic: base_topic,
                kind: *kind,
                poses: poses.len(),
                held,
            };
        }

        // onto the uniform grid
        let (times, resampled) = if resample && !timing.is_uniform() {
            let grid = resample::grid(&times, timing.period);
            q = resample::interpolate(&times, &q, &grid);
            v = v.map(|v| resample::interpolate(&times, &v, &grid));
            let m = grid.len();
            (grid, Some(m))
        } else if resample {
            // within a millionth of a period of the grid: the values as
            // they are, the times on the grid
            let t0 = times[0];
            let on_grid = (0..times.len())
                .map(|k| t0 + k as f64 * timing.period)
                .collect();
            (on_grid, None)
        } else {
            (times, None)
        };

        // the free-flyer placed on the first contact, or checked
        let mut data = Data::new(model);
        let sample = |index: usize| move |error| BagError::Sample { index, error };
        if free_flyer && ff == FreeFlyer::None {
            let Some(contact) = pool.contacts.first() else {
                return Err(BagError::NoContact {
                    pool: pool.name.clone(),
                    robot: model.name.clone(),
                });
            };
            let anchor = forward_kinematics(model, &mut data, start.q)
                .map_err(sample(0))?
                .frame_placement(contact.contact.frame);
            for (k, qk) in q.iter_mut().enumerate() {
                place_free_flyer(model, pool, &mut data, qk, &anchor).map_err(sample(k + 1))?;
            }
            let t = anchor.translation;
            ff = FreeFlyer::Placed {
                contact: contact.name.clone(),
                frame: model.frame(contact.contact.frame).name.clone(),
                start: start.name.to_owned(),
                position: [t.x, t.y, t.z],
            };
        } else {
            for (k, qk) in q.iter_mut().enumerate() {
                normalize(model, qk);
                forward_kinematics(model, &mut data, qk).map_err(sample(k + 1))?;
            }
        }
        Ok(Motion {
            trajectory: Trajectory { times, q, qdot: v },
            report: Report {
                topic: topic.clone(),
                messages: n,
                stamps,
                timing,
                resampled,
                free_flyer: ff,
                ignored,
                velocities,
                origin_ns,
            },
        })
    }
}

/// A log time as signed nanoseconds.
fn log_ns(t: u64) -> i64 {
    i64::try_from(t).unwrap_or(i64::MAX)
}

/// Writes the base poses, interpolated at each joint state's time (`times`,
/// from `origin_ns`), into the free-flyer coordinates of `q` (time order):
/// positions linearly, orientations by normalised linear interpolation on
/// the shorter arc. A joint state up to one `period` before the first pose
/// or after the last gets that pose; further out is an error. Returns how
/// many were held so.
#[allow(clippy::too_many_arguments)]
fn base_poses(
    topic: &str,
    poses: &[BaseMessage],
    stamps: StampSource,
    origin_ns: i64,
    times: &[f64],
    period: f64,
    order: &[usize],
    joint_states: &[super::read::JointMessage],
    q: &mut [Vec<f64>],
) -> Result<usize, BagError> {
    if poses.is_empty() {
        return Err(BagError::NoMessages {
            topic: topic.to_owned(),
            got: 0,
            needed: 1,
        });
    }
    let mut at: Vec<(f64, [f64; 7], usize)> = Vec::with_capacity(poses.len());
    for p in poses {
        let ns = match stamps {
            StampSource::Header => {
                // as for the joint states: zero is time 0 on the first only
                if p.stamp.is_zero() && p.index > 1 {
                    return Err(BagError::BaseUnstamped {
                        topic: topic.to_owned(),
                        index: p.index,
                    });
                }
                p.stamp.ns()
            }
            StampSource::LogTime { .. } => log_ns(p.log_time),
        };
        let names = ["position.x", "position.y", "position.z"];
        for (k, name) in names.iter().enumerate() {
            limits::POSITION
                .check(p.pose[k])
                .map_err(|error| BagError::Value {
                    topic: topic.to_owned(),
                    index: p.index,
                    joint: (*name).to_owned(),
                    error: Box::new(error),
                })?;
        }
        let norm = p.pose[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
        if !norm.is_finite() || (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
            return Err(BagError::Quaternion {
                topic: topic.to_owned(),
                index: p.index,
                norm,
            });
        }
        at.push((
            (ns as i128 - origin_ns as i128) as f64 * 1e-9,
            p.pose,
            p.index,
        ));
    }
    at.sort_by(|a, b| a.0.total_cmp(&b.0));
    at.dedup_by(|b, a| b.0 == a.0);
    let (from, to) = (at[0].0, at[at.len() - 1].0);
    let mut held = 0;
    let mut i = 0;
    for (k, &t) in times.iter().enumerate() {
        let pose = if t <= from || t >= to {
            if t < from - period || t > to + period {
                return Err(BagError::BaseOutside {
                    topic: topic.to_owned(),
                    index: joint_states[order[k]].index,
                    t,
                    from,
                    to,
                });
            }
            if t != from && t != to {
                held += 1;
            }
            if t <= from {
                at[0].1
            } else {
                at[at.len() - 1].1
            }
        } else {
            while at[i + 1].0 < t {
                i += 1;
            }
            let (ta, a) = (at[i].0, &at[i].1);
            let (tb, b) = (at[i + 1].0, &at[i + 1].1);
            interpolate_pose(a, b, (t - ta) / (tb - ta))
        };
        q[k][..7].copy_from_slice(&pose);
    }
    Ok(held)
}

/// The pose a fraction `w` of the way from `a` to `b`.
fn interpolate_pose(a: &[f64; 7], b: &[f64; 7], w: f64) -> [f64; 7] {
    if w == 0.0 {
        return *a;
    }
    if w == 1.0 {
        return *b;
    }
    let mut out = [0.0; 7];
    for k in 0..3 {
        out[k] = a[k] + w * (b[k] - a[k]);
    }
    let dot: f64 = (3..7).map(|k| a[k] * b[k]).sum();
    let sign = if dot < 0.0 { -1.0 } else { 1.0 };
    for k in 3..7 {
        out[k] = a[k] + w * (sign * b[k] - a[k]);
    }
    let norm = out[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
    for x in &mut out[3..7] {
        *x /= norm;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_interpolate_on_the_shorter_arc() {
        let a = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        let s = std::f64::consts::FRAC_1_SQRT_2;
        // the same rotation written with the opposite sign
        let b = [2.0, 0.0, 0.0, 0.0, 0.0, -s, -s];
        let m = interpolate_pose(&a, &b, 0.5);
        assert!((m[0] - 1.0).abs() < 1e-15);
        // half of 90° about z
        let half = (std::f64::consts::PI / 8.0).sin();
        assert!((m[5] - half).abs() < 1e-12, "{m:?}");
        assert!(m[6] > 0.9);
    }
}
