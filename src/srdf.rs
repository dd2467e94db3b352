//! SRDF (MoveIt's Semantic Robot Description Format): the named
//! configurations, `<group_state name=".." group="..">` with one
//! `<joint name=".." value=".."/>` per joint. Everything else in the file
//! (groups, disabled collisions, end effectors, rotor parameters) is skipped.
//!
//! Pinocchio reads the same elements (`loadReferenceConfigurations`): a
//! multi-coordinate joint such as the free-flyer `root_joint` takes all its
//! values in one attribute (`"x y z qx qy qz qw"`).

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

/// An SRDF that cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SrdfError {
    /// Not well-formed XML.
    #[error("malformed SRDF (byte {position}): {message}")]
    Xml {
        /// Byte offset of the error.
        position: u64,
        /// The parser's message.
        message: String,
    },
    /// A `group_state` or one of its joints is unusable.
    #[error("group_state '{state}': {problem}")]
    GroupState {
        /// Name of the group state (`?` if it has none).
        state: String,
        /// What is wrong.
        problem: String,
    },
}

/// One `<group_state>`: a named configuration of some joints.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupState {
    /// Its `name` (`half_sitting`).
    pub name: String,
    /// Its `group` (`all`).
    pub group: String,
    /// Joint name and its values, in file order.
    pub joints: Vec<(String, Vec<f64>)>,
}

fn attribute(e: &BytesStart<'_>, key: &str) -> Result<Option<String>, String> {
    for a in e.attributes() {
        let a = a.map_err(|err| err.to_string())?;
        if a.key.as_ref() == key.as_bytes() {
            let v = a.unescape_value().map_err(|err| err.to_string())?;
            return Ok(Some(v.into_owned()));
        }
    }
    Ok(None)
}

/// The group states of an SRDF document, in file order.
pub fn group_states(text: &str) -> Result<Vec<GroupState>, SrdfError> {
    let mut reader = Reader::from_str(text);
    let mut states: Vec<GroupState> = Vec::new();
    let mut current: Option<GroupState> = None;
    loop {
        let xml = |reader: &Reader<&[u8]>, message: String| SrdfError::Xml {
            position: reader.buffer_position(),
            message,
        };
        let event = reader
            .read_event()
            .map_err(|e| xml(&reader, e.to_string()))?;
        let (e, empty) = match &event {
            Event::Start(e) => (e, false),
            Event::Empty(e) => (e, true),
            Event::End(e) if e.name().as_ref() == b"group_state" => {
                if let Some(s) = current.take() {
                    states.push(s);
                }
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        match e.name().as_ref() {
            b"group_state" => {
                let name = attribute(e, "name").map_err(|m| xml(&reader, m))?;
                let state = GroupState {
                    name: name.clone().unwrap_or_default(),
                    group: attribute(e, "group")
                        .map_err(|m| xml(&reader, m))?
                        .unwrap_or_default(),
                    joints: Vec::new(),
                };
                if state.name.is_empty() {
                    return Err(SrdfError::GroupState {
                        state: "?".into(),
                        problem: "no name attribute".into(),
                    });
                }
                if empty {
                    states.push(state);
                } else {
                    current = Some(state);
                }
            }
            b"joint" => {
                let Some(state) = current.as_mut() else {
                    continue; // a group's joint list, not a configuration
                };
                let bad = |problem: String| SrdfError::GroupState {
                    state: state.name.clone(),
                    problem,
                };
                let name = attribute(e, "name")
                    .map_err(|m| xml(&reader, m))?
                    .ok_or_else(|| bad("a joint without a name".into()))?;
                let value = attribute(e, "value")
                    .map_err(|m| xml(&reader, m))?
                    .ok_or_else(|| bad(format!("joint '{name}' has no value")))?;
                let values = value
                    .split_whitespace()
                    .map(|v| v.parse::<f64>().ok().filter(|x| x.is_finite()))
                    .collect::<Option<Vec<f64>>>()
                    .filter(|v| !v.is_empty())
                    .ok_or_else(|| {
                        bad(format!(
                            "joint '{name}': value '{value}' is not a list of finite numbers"
                        ))
                    })?;
                state.joints.push((name, values));
            }
            _ => {}
        }
    }
    Ok(states)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SRDF: &str = r#"<?xml version="1.0" ?>
<robot name="r">
  <group name="leg"><joint name="a" /><chain base_link="x" tip_link="y"/></group>
  <!-- <group_state name="commented" group="all"><joint name="a" value="9"/></group_state> -->
  <group_state name="half_sitting" group="all">
    <joint name="root_joint" value="0. 0. 1.01927 0. 0. 0. 1." />
    <joint name="a" value="-0.5" />
  </group_state>
  <group_state name="empty" group="leg"/>
  <disable_collisions link1="x" link2="y" reason="Adjacent" />
</robot>"#;

    #[test]
    fn reads_group_states_and_skips_the_rest() {
        let s = group_states(SRDF).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].name, "half_sitting");
        assert_eq!(s[0].group, "all");
        assert_eq!(
            s[0].joints,
            vec![
                (
                    "root_joint".to_owned(),
                    vec![0.0, 0.0, 1.01927, 0.0, 0.0, 0.0, 1.0]
                ),
                ("a".to_owned(), vec![-0.5]),
            ]
        );
        assert_eq!(s[1].name, "empty");
        assert!(s[1].joints.is_empty());
    }

    #[test]
    fn bad_values_name_the_state_and_joint() {
        let e = group_states(
            r#"<robot><group_state name="p" group="g"><joint name="a" value="x"/></group_state></robot>"#,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("group_state 'p'") && e.contains("joint 'a'"),
            "{e}"
        );
        let e = group_states("<robot><group_state name=\"p\"").unwrap_err();
        assert!(matches!(e, SrdfError::Xml { .. }), "{e}");
    }
}
