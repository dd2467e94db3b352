//! Robot description files: a URDF plus a TOML beside it naming the root
//! joint and named postures (see `config/robots/hrp2.toml`).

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

/// The schema of a robot description TOML.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotToml {
    /// URDF path, relative to the TOML file.
    pub urdf: String,
    /// Whether a free-flyer root joint is added.
    #[serde(default = "default_true")]
    pub free_flyer: bool,
    #[serde(default)]
    postures: BTreeMap<String, PostureToml>,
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
        toml::from_str(toml_text).map_err(|e| RobotError::Toml(one_line(&e.to_string())))
    }

    /// A robot from its description TOML and the text of the URDF it names.
    pub fn from_toml_and_urdf(toml_text: &str, urdf: &str) -> Result<Robot, RobotError> {
        let desc = Self::parse_toml(toml_text)?;
        let model = Model::from_urdf_str(urdf, desc.free_flyer)?;
        let mut postures = BTreeMap::new();
        for (name, p) in &desc.postures {
            let bad = |problem: String| RobotError::Posture {
                posture: name.clone(),
                problem,
            };
            let mut q = crate::model::neutral(&model);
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

/// Folds a multi-line message onto one line.
pub fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}
