//! Robot description files: a URDF plus a TOML beside it naming the root
//! joint, named postures (its own, and those of an SRDF it names) and extra
//! frames (see `config/robots/hrp2.toml`, `config/robots/talos.toml`).

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::model::{Model, ModelError};

/// The shipped humanoid's URDF, embedded.
pub const HRP2_URDF: &str = include_str!("../config/robots/hrp2.urdf");
/// The shipped humanoid's description TOML, embedded.
pub const HRP2_TOML: &str = include_str!("../config/robots/hrp2.toml");

/// What can go wrong reading a robot description.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RobotError {
    /// The TOML does not parse or does not match the schema.
    #[error("{0}")]
    Toml(String),
    /// The URDF is refused.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A posture names a joint the model does not have, or misses one.
    #[error("posture '{posture}': {problem}")]
    Posture {
        /// Posture name.
        posture: String,
        /// What is wrong.
        problem: String,
    },
    /// The SRDF is refused.
    #[error("SRDF: {0}")]
    Srdf(#[from] crate::srdf::SrdfError),
    /// The TOML names an SRDF but none was handed in.
    #[error("key 'srdf': names an SRDF, but its text was not read")]
    SrdfMissing,
    /// An extra frame of the TOML is unusable.
    #[error("frame '{frame}': {problem}")]
    Frame {
        /// Frame name.
        frame: String,
        /// What is wrong.
        problem: String,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RootPlacement {
    translation: [f64; 3],
    quaternion: [f64; 4],
}

#[derive(Debug, Clone, Deserialize)]
struct PostureToml {
    root: Option<RootPlacement>,
    #[serde(flatten)]
    joints: BTreeMap<String, f64>,
}

/// An operational frame added to the model: a placement in a frame of the URDF.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct FrameToml {
    parent: String,
    #[serde(default)]
    xyz: [f64; 3],
    #[serde(default)]
    rpy: [f64; 3],
}

/// The schema of a robot description TOML.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotToml {
    /// URDF path, relative to the TOML file, or a `package://` URI.
    pub urdf: String,
    /// SRDF path (same forms), whose `group_state`s become named postures.
    pub srdf: Option<String>,
    /// Whether a free-flyer root joint is added.
    #[serde(default = "default_true")]
    pub free_flyer: bool,
    #[serde(default)]
    postures: BTreeMap<String, PostureToml>,
    #[serde(default)]
    frames: BTreeMap<String, FrameToml>,
}

fn default_true() -> bool {
    true
}

/// A robot: its model and its named postures (full configurations).
#[derive(Debug, Clone)]
pub struct Robot {
    /// The kinematic model.
    pub model: Model,
    /// Named configurations (size nq each), e.g. `half_sitting`.
    pub postures: BTreeMap<String, Vec<f64>>,
}

impl Robot {
    /// The shipped HRP-2-like humanoid.
    pub fn hrp2() -> Robot {
        Robot::from_toml_and_urdf(HRP2_TOML, HRP2_URDF).expect("the embedded robot is valid")
    }

    /// A robot from a bare URDF (no postures), with or without free-flyer.
    pub fn from_urdf(urdf: &str, free_flyer: bool) -> Result<Robot, RobotError> {
        Ok(Robot {
            model: Model::from_urdf_str(urdf, free_flyer)?,
            postures: BTreeMap::new(),
        })
    }

    /// Parses the description TOML (for its `urdf` path).
    pub fn parse_toml(toml_text: &str) -> Result<RobotToml, RobotError> {
        toml::from_str(toml_text)
            .map_err(|e| RobotError::Toml(crate::text::one_line(&e.to_string())))
    }

    /// A robot from its description TOML and the text of the URDF it names
    /// (a TOML naming an SRDF needs [`Robot::from_description`]).
    pub fn from_toml_and_urdf(toml_text: &str, urdf: &str) -> Result<Robot, RobotError> {
        Self::from_description(toml_text, urdf, None)
    }

    /// A robot from its description TOML and the texts of the URDF and (if
    /// the TOML names one) the SRDF. Postures: the SRDF's `group_state`s
    /// first (joints the model lacks are skipped, as Pinocchio does; the
    /// free-flyer `root_joint` takes `x y z qx qy qz qw`), then the TOML's:
    /// a TOML posture named like an SRDF one amends it (its joints and root
    /// replace the SRDF's values), any other starts from the neutral one. The TOML's
    /// `[frames.NAME]` are added to the model as operational frames.
    pub fn from_description(
        toml_text: &str,
        urdf: &str,
        srdf: Option<&str>,
    ) -> Result<Robot, RobotError> {
        let desc = Self::parse_toml(toml_text)?;
        let mut model = Model::from_urdf_str(urdf, desc.free_flyer)?;
        add_frames(&mut model, &desc.frames)?;
        let mut postures = BTreeMap::new();
        match (&desc.srdf, srdf) {
            (Some(_), None) => return Err(RobotError::SrdfMissing),
            (_, Some(text)) => {
                for state in crate::srdf::group_states(text)? {
                    let q = srdf_posture(&model, &state)?;
                    postures.insert(state.name.clone(), q);
                }
            }
            (None, None) => {}
        }
        for (name, p) in &desc.postures {
            let bad = |problem: String| RobotError::Posture {
                posture: name.clone(),
                problem,
            };
            let mut q = postures
                .remove(name)
                .unwrap_or_else(|| crate::model::neutral(&model));
            if let Some(root) = &p.root {
                if !model.has_free_flyer() {
                    return Err(bad(
                        "has a root placement but the model has no free-flyer".into()
                    ));
                }
                crate::limits::POSITION
                    .check_all(&root.translation)
                    .map_err(|(i, e)| bad(format!("root translation, element {}: {e}", i + 1)))?;
                crate::limits::QUATERNION
                    .check_all(&root.quaternion)
                    .map_err(|(i, e)| bad(format!("root quaternion, element {}: {e}", i + 1)))?;
                q[0..3].copy_from_slice(&root.translation);
                q[3..7].copy_from_slice(&root.quaternion);
            }
            for (joint, value) in &p.joints {
                let i = model
                    .coordinate_index(joint)
                    .filter(|_| model.joint_index(joint).is_some())
                    .ok_or_else(|| bad(format!("unknown joint '{joint}'")))?;
                crate::limits::coordinate_limit(&model, i)
                    .check(*value)
                    .map_err(|e| bad(format!("joint '{joint}': {e}")))?;
                q[i] = *value;
            }
            crate::model::forward_kinematics(&model, &mut crate::model::Data::new(&model), &q)
                .map_err(|e| bad(e.to_string()))?;
            postures.insert(name.clone(), q);
        }
        Ok(Robot { model, postures })
    }

    /// A named posture, or an error listing the known ones.
    pub fn posture(&self, name: &str) -> Result<&[f64], RobotError> {
        self.postures
            .get(name)
            .map(|q| q.as_slice())
            .ok_or_else(|| RobotError::Posture {
                posture: name.to_owned(),
                problem: format!(
                    "no such posture (known: {})",
                    self.postures.keys().cloned().collect::<Vec<_>>().join(", ")
                ),
            })
    }
}

/// Adds the TOML's operational frames, each on the joint of its parent frame.
fn add_frames(model: &mut Model, frames: &BTreeMap<String, FrameToml>) -> Result<(), RobotError> {
    for (name, f) in frames {
        let bad = |problem: String| RobotError::Frame {
            frame: name.clone(),
            problem,
        };
        if model.frame_id(name).is_ok() {
            return Err(bad("the URDF already has a frame of this name".into()));
        }
        if !f.xyz.iter().chain(&f.rpy).all(|x| x.is_finite()) {
            return Err(bad("xyz and rpy must be finite".into()));
        }
        let parent = model.frame_id(&f.parent).map_err(|_| {
            bad(format!(
                "unknown parent frame '{}' in robot '{}'",
                f.parent, model.name
            ))
        })?;
        let parent = model.frame(parent).clone();
        let local = crate::model::Se3::from_xyz_rpy(f.xyz, f.rpy);
        model.frames.push(crate::model::Frame {
            name: name.clone(),
            joint: parent.joint,
            placement: parent.placement.compose(&local),
            kind: crate::model::FrameKind::Body,
        });
    }
    Ok(())
}

/// The configuration of an SRDF group state: the neutral one with the
/// state's joints set.
fn srdf_posture(model: &Model, state: &crate::srdf::GroupState) -> Result<Vec<f64>, RobotError> {
    let bad = |problem: String| RobotError::Posture {
        posture: state.name.clone(),
        problem: format!("SRDF group_state: {problem}"),
    };
    let mut q = crate::model::neutral(model);
    for (joint, values) in &state.joints {
        let Some(j) = model.joint_index(joint) else {
            continue; // a joint of a fuller model (Pinocchio skips it too)
        };
        let j = &model.joints[j];
        if values.len() != j.nq {
            return Err(bad(format!(
                "joint '{joint}' has {} coordinates, the value gives {}",
                j.nq,
                values.len()
            )));
        }
        q[j.idx_q..j.idx_q + j.nq].copy_from_slice(values);
    }
    crate::model::forward_kinematics(model, &mut crate::model::Data::new(model), &q)
        .map_err(|e| bad(e.to_string()))?;
    Ok(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SRDF: &str = r#"<robot name="hrp2">
  <group_state name="half_sitting" group="all">
    <joint name="root_joint" value="0 0 0.7 0 0 0 1"/>
    <joint name="RLEG_JOINT3" value="0.5"/>
    <joint name="NOT_IN_THIS_MODEL" value="1.0"/>
  </group_state>
  <group_state name="crouch" group="all"><joint name="LLEG_JOINT3" value="1.2"/></group_state>
</robot>"#;

    #[test]
    fn srdf_postures_then_toml_postures_and_extra_frames() {
        let toml = r#"
urdf = "hrp2.urdf"
srdf = "hrp2.srdf"
[postures.crouch]
LLEG_JOINT3 = 0.3
[frames.tool]
parent = "right_hand"
xyz = [0.0, 0.0, 0.1]
"#;
        let r = Robot::from_description(toml, HRP2_URDF, Some(SRDF)).unwrap();
        let m = &r.model;
        let q = r.posture("half_sitting").unwrap();
        assert_eq!(q[2], 0.7);
        assert_eq!(q[m.coordinate_index("RLEG_JOINT3").unwrap()], 0.5);
        // The TOML replaces the SRDF's posture of the same name.
        let c = r.posture("crouch").unwrap();
        assert_eq!(c[m.coordinate_index("LLEG_JOINT3").unwrap()], 0.3);
        // The frame moves with its parent's joint, 0.1 m along its z.
        let tool = m.frame(m.frame_id("tool").unwrap());
        let hand = m.frame(m.frame_id("right_hand").unwrap());
        assert_eq!(tool.joint, hand.joint);
        let expected = hand.placement.act(&nalgebra::Vector3::new(0.0, 0.0, 0.1));
        assert!((tool.placement.translation - expected).norm() < 1e-15);
        // Named, not read: an error; a frame of an existing name: an error.
        assert!(matches!(
            Robot::from_description(toml, HRP2_URDF, None),
            Err(RobotError::SrdfMissing)
        ));
        let dup = "urdf = \"x\"\n[frames.head]\nparent = \"chest\"\n";
        let e = Robot::from_description(dup, HRP2_URDF, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("frame 'head'"), "{e}");
        let bad = SRDF.replace("value=\"0.5\"", "value=\"0.5 0.1\"");
        let e = Robot::from_description(toml, HRP2_URDF, Some(&bad))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("posture 'half_sitting'") && e.contains("RLEG_JOINT3"),
            "{e}"
        );
    }
}
