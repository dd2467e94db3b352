//! URDF → [`Model`], the one conversion at the edge (as Pinocchio's URDF parser).
//!
//! [`read`] takes from the text what kinematics and inertia depend on
//! (tolerantly: visuals, collisions, materials and the rest are skipped
//! whatever they hold; mimic joints are independent joints, as in
//! Pinocchio's default), then the tree is built here.
//!
//! The tree is visited depth first from the root link, the child joints of a
//! link in order of joint name (urdfdom keeps joints in a name-sorted map, so
//! this is the order Pinocchio builds), with an explicit stack: a tree as
//! deep as it has links needs no deeper call stack. Fixed joints are merged:
//! the child link's inertia is added to the body of the moving joint it
//! hangs from, and the fixed joint and child link stay as frames.

mod read;

use std::collections::{HashMap, HashSet};

use nalgebra::{Matrix3, Vector3};

use read::{Description, JointType, Pose};
pub use read::{MAX_URDF_BYTES, MAX_URDF_DEPTH, MAX_URDF_LINKS};

use super::{Body, Frame, FrameKind, Joint, JointIndex, JointKind, Model, ModelError, Se3};

fn pose(p: &Pose) -> Se3 {
    Se3::from_xyz_rpy(p.xyz, p.rpy)
}

fn finite_pose(p: &Pose) -> bool {
    p.xyz.iter().chain(p.rpy.iter()).all(|x| x.is_finite())
}

fn link_body(link: &read::Link) -> Result<Body, ModelError> {
    let inertial = &link.inertial;
    let m = inertial.mass;
    let bad = |problem: String| ModelError::InvalidInertial {
        link: link.name.clone(),
        problem,
    };
    if !m.is_finite() || m < 0.0 {
        return Err(bad(format!("mass {m} is not a finite non-negative number")));
    }
    let [ixx, ixy, ixz, iyy, iyz, izz] = inertial.inertia;
    let inertia = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
    if inertia.iter().any(|x| !x.is_finite()) {
        return Err(bad("inertia has a non-finite entry".into()));
    }
    if !finite_pose(&inertial.origin) {
        return Err(bad("inertial origin is not finite".into()));
    }
    Ok(Body {
        mass: m,
        com: Vector3::zeros(),
        inertia,
    }
    .transformed(&pose(&inertial.origin)))
}

struct Builder<'a> {
    robot: &'a Description,
    children: HashMap<&'a str, Vec<usize>>,
    links: HashMap<&'a str, usize>,
    joints: Vec<Joint>,
    bodies: Vec<Body>,
    frames: Vec<Frame>,
    limits: Vec<(f64, f64, f64)>,
    nq: usize,
    nv: usize,
}

/// A URDF joint still to be added: its index, the model joint its parent
/// link moves with and the parent link's placement in that joint's frame.
type Pending = (usize, JointIndex, Se3);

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

    /// Adds `link` (placed at `placement` in the frame of `joint`): its
    /// body and frame; its child joints go on `stack`, the first to be
    /// added on top.
    fn add_link(
        &mut self,
        link: &'a str,
        joint: JointIndex,
        placement: Se3,
        stack: &mut Vec<Pending>,
    ) -> Result<(), ModelError> {
        let l = &self.robot.links[self.links[link]];
        let body = link_body(l)?.transformed(&placement);
        self.bodies[joint] = self.bodies[joint].merged(&body);
        self.frames.push(Frame {
            name: link.to_owned(),
            joint,
            placement,
            kind: FrameKind::Body,
        });
        if let Some(children) = self.children.get(link) {
            stack.extend(children.iter().rev().map(|&ji| (ji, joint, placement)));
        }
        Ok(())
    }

    /// Adds URDF joint `ji`, whose parent link is at `placement` in the
    /// frame of model joint `joint`; returns its child link, the model joint
    /// that link moves with and its placement there.
    fn add_joint(
        &mut self,
        ji: usize,
        joint: JointIndex,
        placement: Se3,
    ) -> Result<(&'a str, JointIndex, Se3), ModelError> {
        let uj = &self.robot.joints[ji];
        if !finite_pose(&uj.origin) {
            return Err(ModelError::InvalidJoint {
                joint: uj.name.clone(),
                problem: format!(
                    "origin xyz {:?} rpy {:?} is not finite",
                    uj.origin.xyz, uj.origin.rpy
                ),
            });
        }
        let at = placement.compose(&pose(&uj.origin));
        let axis = || -> Result<Vector3<f64>, ModelError> {
            let a = Vector3::from(uj.axis);
            let n = a.norm();
            if !n.is_finite() || n < 1e-12 {
                return Err(ModelError::InvalidJoint {
                    joint: uj.name.clone(),
                    problem: format!("axis {:?} has no direction", uj.axis),
                });
            }
            Ok(a / n)
        };
        let kind = match uj.joint_type {
            JointType::Fixed => {
                self.frames.push(Frame {
                    name: uj.name.clone(),
                    joint,
                    placement: at,
                    kind: FrameKind::FixedJoint,
                });
                return Ok((&uj.child, joint, at));
            }
            JointType::Revolute | JointType::Continuous => JointKind::Revolute { axis: axis()? },
            JointType::Prismatic => JointKind::Prismatic { axis: axis()? },
            other => {
                return Err(ModelError::UnsupportedJoint {
                    joint: uj.name.clone(),
                    what: format!("joint type {} inside the tree", other.name()),
                })
            }
        };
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
        Ok((&uj.child, new, Se3::identity()))
    }
}

/// Reads a URDF document and builds its model.
pub(super) fn build_str(text: &str, free_flyer: bool) -> Result<Model, ModelError> {
    build(&read::read(text)?, free_flyer)
}

/// Builds the model of a read URDF.
fn build(robot: &Description, free_flyer: bool) -> Result<Model, ModelError> {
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
        for link in [&j.parent, &j.child] {
            if !links.contains_key(link.as_str()) {
                return Err(ModelError::UnknownLink {
                    joint: j.name.clone(),
                    link: link.clone(),
                });
            }
        }
        if j.parent == j.child || parent_of.contains_key(j.child.as_str()) {
            return Err(ModelError::ClosedLoop {
                joint: j.name.clone(),
                link: j.child.clone(),
            });
        }
        parent_of.insert(j.child.as_str(), j.name.as_str());
        children.entry(j.parent.as_str()).or_default().push(i);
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
                    link: j.child.clone(),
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
    // Depth first, without recursion: the joints still to add, next on top.
    let mut stack: Vec<Pending> = Vec::new();
    let root = robot.links[b.links[roots[0].as_str()]].name.as_str();
    b.add_link(root, root_joint, Se3::identity(), &mut stack)?;
    while let Some((ji, joint, placement)) = stack.pop() {
        let (link, joint, placement) = b.add_joint(ji, joint, placement)?;
        b.add_link(link, joint, placement, &mut stack)?;
    }
    // Links unreachable from the root hang on a loop of joints.
    let visited: HashSet<&str> = b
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
