//! URDF text → [`Description`]: the part of the document that kinematics and
//! inertia depend on, read tolerantly and without recursion.
//!
//! Why not urdf-rs (0.10): it deserialises the whole document through serde,
//! so one field it cannot read anywhere (iCub's and Romeo's empty
//! `<texture/>` in a `<material>`: "missing field `filename`") rejects the
//! whole robot, and its descent follows the nesting of the document (20,000
//! nested elements overflow the stack). Here quick-xml's pull reader yields
//! one tag at a time and this reader keeps the open elements on its own
//! stack, at most [`MAX_URDF_DEPTH`] deep. It reads only
//!
//! ```text
//! <robot name>
//!   <link name>
//!     <inertial>  <origin xyz rpy/> <mass value/> <inertia ixx ixy ixz iyy iyz izz/>
//!   <joint name type>
//!     <origin xyz rpy/> <parent link/> <child link/> <axis xyz/> <limit lower upper velocity/>
//! ```
//!
//! and skips every other element (`<visual>`, `<collision>`, `<material>`,
//! `<gazebo>`, `<transmission>`, `<mimic>`, `<dynamics>`, ...) whatever it
//! holds, once the XML reader has found it well-formed. As in urdfdom
//! (Pinocchio's parser), the first of repeated elements counts. Defaults are
//! urdfdom's and urdf-rs's: no `<origin>` is the identity, no `<axis>` is
//! `1 0 0`, no `<inertial>` is no mass, no `<limit>` is `lower = upper = 0`
//! with no velocity limit. A `<mimic>` joint is read as an independent
//! joint, as Pinocchio does by default.

use std::borrow::Cow;

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

use crate::model::ModelError;

/// Longest URDF text read, in bytes (16 MiB; the largest URDF of
/// example-robot-data, tiago_dual, is 211 KB).
pub const MAX_URDF_BYTES: usize = 16 << 20;

/// Deepest nesting of XML elements read, `<robot>` being level 1 (a URDF
/// needs 5: robot, link, visual, geometry, mesh; Gazebo plugin blocks a few
/// more).
pub const MAX_URDF_DEPTH: usize = 64;

/// Most links read, and most joints (example-robot-data has at most 130
/// links, tiago_dual). The model's tables grow with the tree's depth times
/// its size, so this bounds them.
pub const MAX_URDF_LINKS: usize = 4096;

/// Longest attribute value quoted in an error message.
const QUOTE: usize = 40;

/// A placement: translation, then roll-pitch-yaw angles.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Pose {
    /// `xyz` (m).
    pub xyz: [f64; 3],
    /// `rpy` (rad).
    pub rpy: [f64; 3],
}

/// A link's `<inertial>`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Inertial {
    /// Centre-of-mass frame in the link frame.
    pub origin: Pose,
    /// Mass (kg).
    pub mass: f64,
    /// `ixx ixy ixz iyy iyz izz` about the centre of mass, `origin`'s axes.
    pub inertia: [f64; 6],
}

/// A `<link>`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Link {
    /// Name.
    pub name: String,
    /// Mass properties (zero without `<inertial>`).
    pub inertial: Inertial,
}

/// The URDF joint types.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum JointType {
    /// `revolute`.
    Revolute,
    /// `continuous`.
    Continuous,
    /// `prismatic`.
    Prismatic,
    /// `fixed`.
    Fixed,
    /// `floating`.
    Floating,
    /// `planar`.
    Planar,
    /// `spherical` (not in the URDF specification; urdf-rs reads it).
    Spherical,
}

impl JointType {
    fn parse(s: &str) -> Option<JointType> {
        Some(match s {
            "revolute" => JointType::Revolute,
            "continuous" => JointType::Continuous,
            "prismatic" => JointType::Prismatic,
            "fixed" => JointType::Fixed,
            "floating" => JointType::Floating,
            "planar" => JointType::Planar,
            "spherical" => JointType::Spherical,
            _ => return None,
        })
    }

    /// The type as URDF spells it.
    pub fn name(self) -> &'static str {
        match self {
            JointType::Revolute => "revolute",
            JointType::Continuous => "continuous",
            JointType::Prismatic => "prismatic",
            JointType::Fixed => "fixed",
            JointType::Floating => "floating",
            JointType::Planar => "planar",
            JointType::Spherical => "spherical",
        }
    }
}

/// A joint's `<limit>` (urdf-rs's defaults: 0, 0, no velocity limit).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Limit {
    /// `lower`.
    pub lower: f64,
    /// `upper`.
    pub upper: f64,
    /// `velocity`; 0 when absent (no limit).
    pub velocity: f64,
}

/// A `<joint>`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Joint {
    /// Name.
    pub name: String,
    /// `type`.
    pub joint_type: JointType,
    /// Joint frame in the parent link's frame.
    pub origin: Pose,
    /// Parent link name.
    pub parent: String,
    /// Child link name.
    pub child: String,
    /// `<axis xyz>`, in the joint frame (not normalised).
    pub axis: [f64; 3],
    /// Position and velocity limits.
    pub limit: Limit,
}

/// What a URDF document says of a robot's kinematics and inertia, in
/// document order.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Description {
    /// `<robot name>` (empty if absent).
    pub name: String,
    /// The links.
    pub links: Vec<Link>,
    /// The joints.
    pub joints: Vec<Joint>,
}

/// The element an open tag is, for what its children mean.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Open {
    Robot,
    Link,
    Inertial,
    Joint,
    /// Anything else: its content is skipped.
    Skipped,
}

#[derive(Debug)]
struct PartialLink {
    name: String,
    inertial: Option<Inertial>,
    /// An `<inertial>` was seen (the first counts, even if it was unusable).
    inertial_seen: bool,
}

#[derive(Debug)]
struct PartialInertial {
    at: u64,
    origin: Option<Pose>,
    mass: Option<f64>,
    inertia: Option<[f64; 6]>,
}

#[derive(Debug)]
struct PartialJoint {
    name: String,
    joint_type: JointType,
    at: u64,
    origin: Option<Pose>,
    parent: Option<String>,
    child: Option<String>,
    axis: Option<[f64; 3]>,
    limit: Option<Limit>,
}

/// The reader's state between tags.
struct State<'t> {
    text: &'t str,
    name: Option<String>,
    links: Vec<Link>,
    joints: Vec<Joint>,
    link: Option<PartialLink>,
    inertial: Option<PartialInertial>,
    joint: Option<PartialJoint>,
    /// `</robot>` was read.
    closed: bool,
}

/// Line (from 1) of byte `at` of `text`.
fn line_of(text: &str, at: u64) -> usize {
    let end = usize::try_from(at).map_or(text.len(), |a| a.min(text.len()));
    1 + text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

/// A value as quoted in an error message: escaped, at most [`QUOTE`] characters.
fn quote(value: &str) -> String {
    match value.char_indices().nth(QUOTE) {
        Some((cut, _)) => format!("{:?}...", &value[..cut]),
        None => format!("{value:?}"),
    }
}

impl<'t> State<'t> {
    fn xml(&self, at: u64, problem: impl Into<String>) -> ModelError {
        ModelError::Xml {
            line: line_of(self.text, at),
            problem: problem.into(),
        }
    }

    fn element(&self, at: u64, element: String, problem: impl Into<String>) -> ModelError {
        ModelError::Element {
            line: line_of(self.text, at),
            element,
            problem: problem.into(),
        }
    }

    /// Whether a link or joint can be added to `count` of them.
    fn room(&self, count: usize, what: &'static str, at: u64) -> Result<(), ModelError> {
        if count < MAX_URDF_LINKS {
            return Ok(());
        }
        Err(ModelError::TooMany {
            what,
            limit: MAX_URDF_LINKS,
            line: line_of(self.text, at),
        })
    }

    /// How errors name the element `tag` inside the link or joint being read.
    fn owner(&self, inside: Open, tag: &str) -> String {
        match (inside, &self.link, &self.joint) {
            (Open::Link | Open::Inertial, Some(l), _) => format!("link '{}', <{tag}>", l.name),
            (Open::Joint, _, Some(j)) => format!("joint '{}', <{tag}>", j.name),
            _ => format!("<{tag}>"),
        }
    }

    /// The unescaped value of attribute `key` of `e`, if present.
    fn attr<'e>(
        &self,
        e: &'e BytesStart<'_>,
        key: &str,
        at: u64,
    ) -> Result<Option<Cow<'e, str>>, ModelError> {
        let Some(a) = e
            .try_get_attribute(key)
            .map_err(|err| self.xml(at, err.to_string()))?
        else {
            return Ok(None);
        };
        a.unescape_value()
            .map(Some)
            .map_err(|err| self.xml(at, format!("attribute {key}: {err}")))
    }

    /// A required attribute.
    fn required<'e>(
        &self,
        e: &'e BytesStart<'_>,
        key: &str,
        at: u64,
        element: impl FnOnce() -> String,
    ) -> Result<Cow<'e, str>, ModelError> {
        self.attr(e, key, at)?
            .ok_or_else(|| self.element(at, element(), format!("has no {key} attribute")))
    }

    /// An attribute holding one number.
    fn number(
        &self,
        e: &BytesStart<'_>,
        key: &str,
        at: u64,
        element: impl FnOnce() -> String,
    ) -> Result<Option<f64>, ModelError> {
        let Some(v) = self.attr(e, key, at)? else {
            return Ok(None);
        };
        v.trim().parse().map(Some).map_err(|_| {
            self.element(
                at,
                element(),
                format!("{key}={} is not a number", quote(&v)),
            )
        })
    }

    /// An attribute holding three numbers.
    fn vector3(
        &self,
        e: &BytesStart<'_>,
        key: &str,
        at: u64,
        element: impl FnOnce() -> String,
    ) -> Result<Option<[f64; 3]>, ModelError> {
        let Some(v) = self.attr(e, key, at)? else {
            return Ok(None);
        };
        let numbers: Option<Vec<f64>> = v
            .split_whitespace()
            .take(4)
            .map(|t| t.parse().ok())
            .collect();
        match numbers.as_deref() {
            Some(&[x, y, z]) => Ok(Some([x, y, z])),
            _ => Err(self.element(
                at,
                element(),
                format!("{key}={} is not three numbers", quote(&v)),
            )),
        }
    }

    fn pose(&self, e: &BytesStart<'_>, at: u64, inside: Open) -> Result<Pose, ModelError> {
        let name = || self.owner(inside, "origin");
        Ok(Pose {
            xyz: self.vector3(e, "xyz", at, name)?.unwrap_or_default(),
            rpy: self.vector3(e, "rpy", at, name)?.unwrap_or_default(),
        })
    }

    /// Opens element `e` at byte `at`, a child of `parent` (`None`: the root).
    fn start(
        &mut self,
        e: &BytesStart<'_>,
        parent: Option<Open>,
        at: u64,
    ) -> Result<Open, ModelError> {
        // Every element's attributes must be well-formed XML (no duplicate, quoted values).
        for a in e.attributes() {
            a.map_err(|err| self.xml(at, err.to_string()))?;
        }
        let tag = e.name();
        let tag = tag.as_ref();
        let Some(parent) = parent else {
            let shown = String::from_utf8_lossy(tag);
            if self.closed || self.name.is_some() {
                return Err(self.xml(at, format!("a second root element <{shown}>")));
            }
            if tag != b"robot" {
                return Err(self.xml(at, format!("the root element is <{shown}>, not <robot>")));
            }
            self.name = Some(self.attr(e, "name", at)?.unwrap_or_default().into_owned());
            return Ok(Open::Robot);
        };
        match (parent, tag) {
            (Open::Robot, b"link") => {
                self.room(self.links.len(), "link", at)?;
                let name = self
                    .required(e, "name", at, || "<link>".into())?
                    .into_owned();
                self.link = Some(PartialLink {
                    name,
                    inertial: None,
                    inertial_seen: false,
                });
                Ok(Open::Link)
            }
            (Open::Robot, b"joint") => {
                self.room(self.joints.len(), "joint", at)?;
                let name = self
                    .required(e, "name", at, || "<joint>".into())?
                    .into_owned();
                let named = || format!("joint '{name}'");
                let kind = self.required(e, "type", at, named)?;
                let joint_type = JointType::parse(&kind).ok_or_else(|| {
                    self.element(
                        at,
                        named(),
                        format!("type={} is not a URDF joint type", quote(&kind)),
                    )
                })?;
                self.joint = Some(PartialJoint {
                    name,
                    joint_type,
                    at,
                    origin: None,
                    parent: None,
                    child: None,
                    axis: None,
                    limit: None,
                });
                Ok(Open::Joint)
            }
            (Open::Link, b"inertial") => match &mut self.link {
                Some(l) if !l.inertial_seen => {
                    l.inertial_seen = true;
                    self.inertial = Some(PartialInertial {
                        at,
                        origin: None,
                        mass: None,
                        inertia: None,
                    });
                    Ok(Open::Inertial)
                }
                _ => Ok(Open::Skipped),
            },
            (Open::Inertial, b"origin" | b"mass" | b"inertia") => {
                self.inertial_child(e, tag, at)?;
                Ok(Open::Skipped)
            }
            (Open::Joint, b"origin" | b"parent" | b"child" | b"axis" | b"limit") => {
                self.joint_child(e, tag, at)?;
                Ok(Open::Skipped)
            }
            _ => Ok(Open::Skipped),
        }
    }

    fn inertial_child(
        &mut self,
        e: &BytesStart<'_>,
        tag: &[u8],
        at: u64,
    ) -> Result<(), ModelError> {
        let Some(i) = &self.inertial else {
            return Ok(());
        };
        match tag {
            b"origin" if i.origin.is_none() => {
                let pose = self.pose(e, at, Open::Inertial)?;
                self.inertial.as_mut().expect("open inertial").origin = Some(pose);
            }
            b"mass" if i.mass.is_none() => {
                let name = || self.owner(Open::Inertial, "mass");
                let mass = self
                    .number(e, "value", at, name)?
                    .ok_or_else(|| self.element(at, name(), "has no value attribute"))?;
                self.inertial.as_mut().expect("open inertial").mass = Some(mass);
            }
            b"inertia" if i.inertia.is_none() => {
                let name = || self.owner(Open::Inertial, "inertia");
                let mut inertia = [0.0; 6];
                for (slot, key) in inertia
                    .iter_mut()
                    .zip(["ixx", "ixy", "ixz", "iyy", "iyz", "izz"])
                {
                    *slot = self.number(e, key, at, name)?.ok_or_else(|| {
                        self.element(at, name(), format!("has no {key} attribute"))
                    })?;
                }
                self.inertial.as_mut().expect("open inertial").inertia = Some(inertia);
            }
            _ => {}
        }
        Ok(())
    }

    fn joint_child(&mut self, e: &BytesStart<'_>, tag: &[u8], at: u64) -> Result<(), ModelError> {
        let Some(j) = &self.joint else {
            return Ok(());
        };
        let tag_name = String::from_utf8_lossy(tag);
        let name = || self.owner(Open::Joint, &tag_name);
        match tag {
            b"origin" if j.origin.is_none() => {
                let pose = self.pose(e, at, Open::Joint)?;
                self.joint.as_mut().expect("open joint").origin = Some(pose);
            }
            b"parent" if j.parent.is_none() => {
                let link = self.required(e, "link", at, name)?.into_owned();
                self.joint.as_mut().expect("open joint").parent = Some(link);
            }
            b"child" if j.child.is_none() => {
                let link = self.required(e, "link", at, name)?.into_owned();
                self.joint.as_mut().expect("open joint").child = Some(link);
            }
            b"axis" if j.axis.is_none() => {
                let axis = self.vector3(e, "xyz", at, name)?.unwrap_or([1.0, 0.0, 0.0]);
                self.joint.as_mut().expect("open joint").axis = Some(axis);
            }
            b"limit" if j.limit.is_none() => {
                let limit = Limit {
                    lower: self.number(e, "lower", at, name)?.unwrap_or(0.0),
                    upper: self.number(e, "upper", at, name)?.unwrap_or(0.0),
                    velocity: self.number(e, "velocity", at, name)?.unwrap_or(0.0),
                };
                self.joint.as_mut().expect("open joint").limit = Some(limit);
            }
            _ => {}
        }
        Ok(())
    }

    /// Closes an element opened as `open`.
    fn end(&mut self, open: Open) -> Result<(), ModelError> {
        match open {
            Open::Robot => self.closed = true,
            Open::Link => {
                if let Some(l) = self.link.take() {
                    self.links.push(Link {
                        name: l.name,
                        inertial: l.inertial.unwrap_or_default(),
                    });
                }
            }
            Open::Inertial => {
                if let Some(i) = self.inertial.take() {
                    let name = |tag: &str| self.owner(Open::Inertial, tag);
                    let mass = i
                        .mass
                        .ok_or_else(|| self.element(i.at, name("inertial"), "has no <mass>"))?;
                    let inertia = i
                        .inertia
                        .ok_or_else(|| self.element(i.at, name("inertial"), "has no <inertia>"))?;
                    if let Some(l) = &mut self.link {
                        l.inertial = Some(Inertial {
                            origin: i.origin.unwrap_or_default(),
                            mass,
                            inertia,
                        });
                    }
                }
            }
            Open::Joint => {
                if let Some(j) = self.joint.take() {
                    let missing = |tag: &str| {
                        self.element(
                            j.at,
                            format!("joint '{}'", j.name),
                            format!("has no <{tag} link=...>"),
                        )
                    };
                    let Some(parent) = j.parent else {
                        return Err(missing("parent"));
                    };
                    let Some(child) = j.child else {
                        return Err(missing("child"));
                    };
                    self.joints.push(Joint {
                        name: j.name,
                        joint_type: j.joint_type,
                        origin: j.origin.unwrap_or_default(),
                        parent,
                        child,
                        axis: j.axis.unwrap_or([1.0, 0.0, 0.0]),
                        limit: j.limit.unwrap_or_default(),
                    });
                }
            }
            Open::Skipped => {}
        }
        Ok(())
    }
}

/// Reads the kinematic description of a URDF document.
///
/// Errors: [`ModelError::TooLarge`], [`ModelError::TooDeep`],
/// [`ModelError::TooMany`] past the limits; [`ModelError::Xml`] for text
/// that is not well-formed XML or not a `<robot>`; [`ModelError::Element`]
/// for a missing attribute or child, a value that is not a number, an
/// unknown joint type.
pub(crate) fn read(text: &str) -> Result<Description, ModelError> {
    if text.len() > MAX_URDF_BYTES {
        return Err(ModelError::TooLarge {
            bytes: text.len(),
            limit: MAX_URDF_BYTES,
        });
    }
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut reader = Reader::from_str(text);
    reader.config_mut().check_end_names = true;
    let mut state = State {
        text,
        name: None,
        links: Vec::new(),
        joints: Vec::new(),
        link: None,
        inertial: None,
        joint: None,
        closed: false,
    };
    // The open elements, innermost last: the explicit stack, bounded.
    let mut open: Vec<(Open, u64)> = Vec::new();
    loop {
        let at = reader.buffer_position();
        let event = reader
            .read_event()
            .map_err(|err| state.xml(reader.error_position(), err.to_string()))?;
        match event {
            Event::Start(ref e) | Event::Empty(ref e) => {
                if open.len() == MAX_URDF_DEPTH {
                    return Err(ModelError::TooDeep {
                        limit: MAX_URDF_DEPTH,
                        line: line_of(text, at),
                    });
                }
                let kind = state.start(e, open.last().map(|o| o.0), at)?;
                if matches!(event, Event::Empty(_)) {
                    state.end(kind)?;
                } else {
                    open.push((kind, at));
                }
            }
            Event::End(_) => {
                let (kind, _) = open
                    .pop()
                    .ok_or_else(|| state.xml(at, "a closing tag without an opening one"))?;
                state.end(kind)?;
            }
            Event::Eof => {
                if let Some((_, at)) = open.last() {
                    return Err(state.xml(*at, "the document ends inside this element"));
                }
                break;
            }
            _ => {}
        }
    }
    if !state.closed {
        return Err(state.xml(0, "no <robot> element"));
    }
    Ok(Description {
        name: state.name.unwrap_or_default(),
        links: state.links,
        joints: state.joints,
    })
}
