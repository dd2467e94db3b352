//! URDF → [`Model`], the one conversion at the edge (as Pinocchio's URDF parser).
//!
//! The tree is visited depth first from the root link, the child joints of a
//! link in order of joint name (urdfdom keeps joints in a name-sorted map, so
//! this is the order Pinocchio builds). Fixed joints are merged: the child
//! link's inertia is added to the body of the moving joint it hangs from, and
//! the fixed joint and child link stay as frames.

use std::collections::HashMap;

use nalgebra::{Matrix3, Vector3};
use urdf_rs::JointType;

use super::{Body, Frame, FrameKind, Joint, JointKind, Model, ModelError, Se3};

fn pose(p: &urdf_rs::Pose) -> Se3 {
    Se3::from_xyz_rpy(p.xyz.0, p.rpy.0)
}

fn finite_pose(p: &urdf_rs::Pose) -> bool {
    p.xyz.0.iter().chain(p.rpy.0.iter()).all(|x| x.is_finite())
}

fn link_body(link: &urdf_rs::Link) -> Result<Body, ModelError> {
    let inertial = &link.inertial;
    let m = inertial.mass.value;
    let bad = |problem: String| ModelError::InvalidInertial {
        link: link.name.clone(),
        problem,
    };
    if !m.is_finite() || m < 0.0 {
        return Err(bad(format!("mass {m} is not a finite non-negative number")));
    }
    let i = &inertial.inertia;
    let inertia = Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    );
    if inertia.iter().any(|x| !x.is_finite()) {
        return Err(bad("inertia has a non-finite entry".into()));
    }
    let origin = pose(&inertial.origin);
    if !finite_pose(&inertial.origin) {
        return Err(bad("inertial origin is not finite".into()));
    }
    Ok(Body {
        mass: m,
        com: Vector3::zeros(),
        inertia,
    }
    .transformed(&origin))
}

struct Builder<'a> {
    robot: &'a urdf_rs::Robot,
    children: HashMap<&'a str, Vec<usize>>,
    links: HashMap<&'a str, usize>,
    joints: Vec<Joint>,
    bodies: Vec<Body>,
    frames: Vec<Frame>,
    limits: Vec<(f64, f64, f64)>,
    nq: usize,
    nv: usize,
}

impl<'a> Builder<'a> {
    fn push_joint(
        &mut self,
        name: String,
        kind: JointKind,
        parent: usize,
        placement: Se3,
    ) -> usize {
        let (nq, nv) = match kind {
            JointKind::Universe => (0, 0),
            JointKind::FreeFlyer => (7, 6),
            _ => (1, 1),
        };
        self.joints.push(Joint {
            name,
            kind,
            parent,
            placement,
            idx_q: self.nq,
            idx_v: self.nv,
            nq,
            nv,
        });
        self.nq += nq;
        self.nv += nv;
        self.bodies.push(Body::zero());
        self.limits
            .push((f64::NEG_INFINITY, f64::INFINITY, f64::INFINITY));
        self.joints.len() - 1
    }

    /// Adds `link` (placed at `placement` in the frame of `joint`) and its subtree.
    fn visit(&mut self, link: &'a str, joint: usize, placement: Se3) -> Result<(), ModelError> {
        let l = &self.robot.links[self.links[link]];
        let body = link_body(l)?.transformed(&placement);
        self.bodies[joint] = self.bodies[joint].merged(&body);
        self.frames.push(Frame {
            name: link.to_owned(),
            joint,
            placement,
            kind: FrameKind::Body,
        });
        let children = self.children.get(link).cloned().unwrap_or_default();
        for ji in children {
            let uj = &self.robot.joints[ji];
            if !finite_pose(&uj.origin) {
                return Err(ModelError::InvalidJoint {
                    joint: uj.name.clone(),
                    problem: format!(
                        "origin xyz {:?} rpy {:?} is not finite",
                        uj.origin.xyz.0, uj.origin.rpy.0
                    ),
                });
            }
            let at = placement.compose(&pose(&uj.origin));
            let axis = || -> Result<Vector3<f64>, ModelError> {
                let a = Vector3::from(uj.axis.xyz.0);
                let n = a.norm();
                if !n.is_finite() || n < 1e-12 {
                    return Err(ModelError::InvalidJoint {
                        joint: uj.name.clone(),
                        problem: format!("axis {:?} has no direction", uj.axis.xyz.0),
                    });
                }
                Ok(a / n)
            };
            let kind = match uj.joint_type {
                JointType::Fixed => None,
                JointType::Revolute | JointType::Continuous => {
                    Some(JointKind::Revolute { axis: axis()? })
                }
                JointType::Prismatic => Some(JointKind::Prismatic { axis: axis()? }),
                ref other => {
                    return Err(ModelError::UnsupportedJoint {
                        joint: uj.name.clone(),
                        what: format!("joint type {other:?} inside the tree").to_lowercase(),
                    })
                }
            };
            match kind {
                None => {
                    self.frames.push(Frame {
                        name: uj.name.clone(),
                        joint,
                        placement: at,
                        kind: FrameKind::FixedJoint,
                    });
                    self.visit(&uj.child.link, joint, at)?;
                }
                Some(kind) => {
                    if uj.mimic.is_some() {
                        return Err(ModelError::UnsupportedJoint {
                            joint: uj.name.clone(),
                            what: "mimic joint".into(),
                        });
                    }
                    let limits = if uj.joint_type == JointType::Continuous {
                        (f64::NEG_INFINITY, f64::INFINITY, uj.limit.velocity)
                    } else {
                        (uj.limit.lower, uj.limit.upper, uj.limit.velocity)
                    };
                    if limits.0.is_nan() || limits.1.is_nan() || limits.0 > limits.1 {
                        return Err(ModelError::InvalidJoint {
                            joint: uj.name.clone(),
                            problem: format!(
                                "limits lower {} upper {} are not an interval",
                                limits.0, limits.1
                            ),
                        });
                    }
                    let vel = if limits.2 > 0.0 {
                        limits.2
                    } else {
                        f64::INFINITY
                    };
                    let new = self.push_joint(uj.name.clone(), kind, joint, at);
                    self.limits[new] = (limits.0, limits.1, vel);
                    self.frames.push(Frame {
                        name: uj.name.clone(),
                        joint: new,
                        placement: Se3::identity(),
                        kind: FrameKind::Joint,
                    });
                    self.visit(&uj.child.link, new, Se3::identity())?;
                }
            }
        }
        Ok(())
    }
}

/// Builds the model of a parsed URDF.
pub(super) fn build(robot: &urdf_rs::Robot, free_flyer: bool) -> Result<Model, ModelError> {
    let mut links = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if links.insert(l.name.as_str(), i).is_some() {
            return Err(ModelError::Duplicate {
                what: "link",
                name: l.name.clone(),
            });
        }
    }
    let mut joint_names = HashMap::new();
    let mut parent_of: HashMap<&str, &str> = HashMap::new();
    let mut children: HashMap<&str, Vec<usize>> = HashMap::new();
    for (i, j) in robot.joints.iter().enumerate() {
        if joint_names.insert(j.name.as_str(), i).is_some() {
            return Err(ModelError::Duplicate {
                what: "joint",
                name: j.name.clone(),
            });
        }
        for link in [&j.parent.link, &j.child.link] {
            if !links.contains_key(link.as_str()) {
                return Err(ModelError::UnknownLink {
                    joint: j.name.clone(),
                    link: link.clone(),
                });
            }
        }
        if j.parent.link == j.child.link || parent_of.contains_key(j.child.link.as_str()) {
            return Err(ModelError::ClosedLoop {
                joint: j.name.clone(),
                link: j.child.link.clone(),
            });
        }
        parent_of.insert(j.child.link.as_str(), j.name.as_str());
        children.entry(j.parent.link.as_str()).or_default().push(i);
    }
    for list in children.values_mut() {
        list.sort_by(|a, b| robot.joints[*a].name.cmp(&robot.joints[*b].name));
    }
    let roots: Vec<String> = robot
        .links
        .iter()
        .filter(|l| !parent_of.contains_key(l.name.as_str()))
        .map(|l| l.name.clone())
        .collect();
    if roots.len() != 1 {
        // With no root every link has a parent: the joints form a loop.
        if roots.is_empty() {
            if let Some(j) = robot.joints.last() {
                return Err(ModelError::ClosedLoop {
                    joint: j.name.clone(),
                    link: j.child.link.clone(),
                });
            }
        }
        return Err(ModelError::Roots { roots });
    }
    let mut b = Builder {
        robot,
        children,
        links,
        joints: Vec::new(),
        bodies: Vec::new(),
        frames: Vec::new(),
        limits: Vec::new(),
        nq: 0,
        nv: 0,
    };
    b.push_joint("universe".into(), JointKind::Universe, 0, Se3::identity());
    b.frames.push(Frame {
        name: "universe".into(),
        joint: 0,
        placement: Se3::identity(),
        kind: FrameKind::FixedJoint,
    });
    let root_joint = if free_flyer {
        let j = b.push_joint(
            "root_joint".into(),
            JointKind::FreeFlyer,
            0,
            Se3::identity(),
        );
        b.frames.push(Frame {
            name: "root_joint".into(),
            joint: j,
            placement: Se3::identity(),
            kind: FrameKind::Joint,
        });
        j
    } else {
        0
    };
    b.visit(
        &robot.links[b.links[roots[0].as_str()]].name,
        root_joint,
        Se3::identity(),
    )?;
    // Links unreachable from the root hang on a loop of joints.
    let visited: std::collections::HashSet<&str> = b
        .frames
        .iter()
        .filter(|f| f.kind == FrameKind::Body)
        .map(|f| f.name.as_str())
        .collect();
    if let Some(l) = robot
        .links
        .iter()
        .find(|l| !visited.contains(l.name.as_str()))
    {
        return Err(ModelError::ClosedLoop {
            joint: parent_of[l.name.as_str()].to_owned(),
            link: l.name.clone(),
        });
    }
    Ok(Model::finish(
        robot.name.clone(),
        b.joints,
        b.bodies,
        b.frames,
        b.limits,
    ))
}

#[cfg(test)]
mod tests;
