//! Fuzzing the URDF reader (issue 13): arbitrary and mutated documents give
//! a model or an error, never a panic, a hang or a stack overflow; a model
//! that comes out is consistent and its forward kinematics run.
//!
//! Four generators, [`CASES`] cases each:
//! - generated robots: links and joints (with inertials, origins, axes,
//!   limits, mimics, skipped visuals) between a few link names, so that
//!   trees, loops, repeated names and bad numbers (NaN, ∞, 1e308, "x") reach
//!   the model builder;
//! - token soup: sequences of URDF tags, attributes and XML fragments, so
//!   that the reader's states are reached, not only its first check;
//! - mutated robots: the shipped humanoid's URDF with bytes deleted,
//!   replaced, duplicated, inserted or truncated;
//! - arbitrary text (any `char`s).

use proptest::prelude::*;
use revctl::model::{forward_kinematics, neutral, Data, Model, ModelError};

/// Cases per generator.
const CASES: u32 = 10_000;

/// Fragments the token soup is made of.
const TOKENS: &[&str] = &[
    "<robot name=\"r\">",
    "</robot>",
    "<robot>",
    "<link name=\"a\">",
    "<link name=\"b\"/>",
    "<link name=\"c\">",
    "<link>",
    "</link>",
    "<inertial>",
    "</inertial>",
    "<mass value=\"1\"/>",
    "<mass value=\"nan\"/>",
    "<mass value=\"-1\"/>",
    "<inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/>",
    "<inertia ixx=\"inf\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1e308\"/>",
    "<joint name=\"j\" type=\"revolute\">",
    "<joint name=\"k\" type=\"continuous\">",
    "<joint name=\"f\" type=\"fixed\">",
    "<joint name=\"p\" type=\"prismatic\">",
    "<joint name=\"x\" type=\"planar\">",
    "<joint name=\"y\" type=\"bogus\">",
    "</joint>",
    "<parent link=\"a\"/>",
    "<parent link=\"b\"/>",
    "<child link=\"b\"/>",
    "<child link=\"c\"/>",
    "<child link=\"a\"/>",
    "<origin xyz=\"0 0 1\" rpy=\"0.1 0.2 0.3\"/>",
    "<origin xyz=\"nan 0 0\"/>",
    "<origin xyz=\"1 2\"/>",
    "<axis xyz=\"0 0 1\"/>",
    "<axis xyz=\"0 0 0\"/>",
    "<limit lower=\"-1\" upper=\"1\" velocity=\"2\"/>",
    "<limit lower=\"1\" upper=\"-1\"/>",
    "<limit lower=\"x\"/>",
    "<mimic joint=\"j\" multiplier=\"2\"/>",
    "<visual><geometry><mesh/></geometry><material><texture/></material></visual>",
    "<gazebo>",
    "</gazebo>",
    "<a>",
    "</a>",
    "<a/>",
    "<!-- c -->",
    "<![CDATA[ <link name=\"z\"/> ]]>",
    "<?xml version=\"1.0\"?>",
    "<!DOCTYPE robot>",
    "&amp;",
    "&bogus;",
    "&#0;",
    "\"",
    "'",
    "<",
    ">",
    "/>",
    "=",
    " ",
    "\n",
    "\u{feff}",
    "é",
];

/// Numbers (and not-numbers) for attribute values.
const NUMBERS: &[&str] = &[
    "0", "1", "-1", "0.5", "2", "-0", "1e-12", "1e308", "nan", "inf", "-inf", "x", "",
];
/// Link names (few, so that joints connect them, loop and repeat).
const LINKS: &[&str] = &["a", "b", "c", "d", "e", "f", "g", "h"];
/// Joint types, with one that is not.
const TYPES: &[&str] = &[
    "revolute",
    "revolute",
    "continuous",
    "prismatic",
    "fixed",
    "fixed",
    "fixed",
    "floating",
    "hinge",
];

fn number() -> impl Strategy<Value = &'static str> {
    prop_oneof![
        200 => proptest::sample::select(&NUMBERS[..5]),
        1 => proptest::sample::select(NUMBERS),
    ]
}

fn vector3() -> impl Strategy<Value = String> {
    proptest::collection::vec(number(), 3).prop_map(|v| v.join(" "))
}

/// An optional child element.
fn maybe(s: impl Strategy<Value = String>) -> impl Strategy<Value = String> {
    proptest::option::of(s).prop_map(Option::unwrap_or_default)
}

fn origin() -> impl Strategy<Value = String> {
    (vector3(), vector3()).prop_map(|(x, r)| format!(r#"<origin xyz="{x}" rpy="{r}"/>"#))
}

/// A `<link>` named `name`, maybe with an inertial.
fn link(name: &'static str) -> impl Strategy<Value = String> {
    let inertial = (
        maybe(origin()),
        number(),
        proptest::collection::vec(number(), 6),
    )
        .prop_map(|(o, m, i)| {
            format!(
                r#"<inertial>{o}<mass value="{m}"/><inertia ixx="{}" ixy="{}" ixz="{}" iyy="{}" iyz="{}" izz="{}"/></inertial>"#,
                i[0], i[1], i[2], i[3], i[4], i[5]
            )
        });
    maybe(inertial).prop_map(move |i| {
        format!(r#"<link name="{name}">{i}<visual><material><texture/></material></visual></link>"#)
    })
}

/// The `<joint>` of link `i` (mostly: its name, its child link `i`, a
/// parent link before `i`, a known type).
fn joint(i: usize) -> impl Strategy<Value = String> {
    let limit = (number(), number(), number())
        .prop_map(|(l, u, v)| format!(r#"<limit lower="{l}" upper="{u}" velocity="{v}"/>"#));
    let kind = prop_oneof![
        30 => proptest::sample::select(&TYPES[..TYPES.len() - 2]),
        1 => proptest::sample::select(TYPES),
    ];
    (
        prop_oneof![9 => Just(i), 1 => 0..LINKS.len()],
        kind,
        prop_oneof![19 => 0..i.max(1), 1 => 0..LINKS.len()],
        prop_oneof![19 => Just(i), 1 => 0..LINKS.len()],
        maybe(origin()),
        maybe(vector3().prop_map(|a| format!(r#"<axis xyz="{a}"/>"#))),
        maybe(limit),
        any::<bool>(),
    )
        .prop_map(|(n, t, p, c, o, a, l, mimic)| {
            let mimic = if mimic { r#"<mimic joint="j1"/>"# } else { "" };
            format!(
                r#"<joint name="j{n}" type="{t}"><parent link="{}"/><child link="{}"/>{o}{a}{l}{mimic}</joint>"#,
                LINKS[p], LINKS[c]
            )
        })
}

/// A `<robot>`: a tree of `k` links (each after the first with its joint
/// from an earlier link), sometimes broken (an extra joint, a stray
/// token, a joint naming another link or a repeated name), shuffled.
fn robot() -> impl Strategy<Value = String> {
    let stray = prop_oneof![
        30 => Just(String::new()),
        1 => proptest::sample::select(TOKENS).prop_map(str::to_owned),
        1 => (1..LINKS.len()).prop_flat_map(joint),
    ];
    (1..=LINKS.len())
        .prop_flat_map(move |k| {
            let links: Vec<_> = LINKS[..k].iter().map(|&n| link(n)).collect();
            let joints: Vec<_> = (1..k).map(joint).collect();
            (links, joints, proptest::collection::vec(stray.clone(), 3))
        })
        .prop_flat_map(|(links, joints, stray)| {
            Just([links, joints, stray].concat()).prop_shuffle()
        })
        .prop_map(|e| format!("<robot name=\"r\">{}</robot>", e.concat()))
}

/// A model that came out of the reader is consistent and usable.
fn check(result: Result<Model, ModelError>) {
    match result {
        Ok(model) => {
            assert_eq!(model.nq, model.joints.iter().map(|j| j.nq).sum::<usize>());
            assert_eq!(model.nv, model.joints.iter().map(|j| j.nv).sum::<usize>());
            assert_eq!(model.coordinate_names.len(), model.nq);
            assert!(model.frames.iter().all(|f| f.joint < model.joints.len()));
            let q = neutral(&model);
            // finite inputs were checked: forward kinematics runs
            forward_kinematics(&model, &mut Data::new(&model), &q).unwrap();
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
}

/// One edit of a document: at a fraction of its length, what to do.
#[derive(Debug, Clone)]
enum Edit {
    Delete(f64, usize),
    Replace(f64, u8),
    Duplicate(f64, usize),
    Insert(f64, usize),
    Truncate(f64),
}

fn edit() -> impl Strategy<Value = Edit> {
    let at = 0.0..1.0f64;
    prop_oneof![
        (at.clone(), 1..64usize).prop_map(|(a, n)| Edit::Delete(a, n)),
        (at.clone(), 0x20..0x7fu8).prop_map(|(a, b)| Edit::Replace(a, b)),
        (at.clone(), 1..256usize).prop_map(|(a, n)| Edit::Duplicate(a, n)),
        (at.clone(), 0..TOKENS.len()).prop_map(|(a, t)| Edit::Insert(a, t)),
        at.prop_map(Edit::Truncate),
    ]
}

/// Byte `i` of `s` (clamped), moved back to a char boundary.
fn boundary(s: &str, i: usize) -> usize {
    let mut i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// The byte at fraction `a` of `s`.
fn at(s: &str, a: f64) -> usize {
    boundary(s, (s.len() as f64 * a) as usize)
}

fn apply(mut s: String, edits: &[Edit]) -> String {
    for e in edits {
        match *e {
            Edit::Delete(a, n) => {
                let i = at(&s, a);
                let j = boundary(&s, i + n);
                s.replace_range(i..j, "");
            }
            Edit::Replace(a, b) => {
                let i = at(&s, a);
                if let Some(c) = s[i..].chars().next() {
                    s.replace_range(i..i + c.len_utf8(), &char::from(b).to_string());
                }
            }
            Edit::Duplicate(a, n) => {
                let i = at(&s, a);
                let j = boundary(&s, i + n);
                let copy = s[i..j].to_owned();
                s.insert_str(j, &copy);
            }
            Edit::Insert(a, t) => {
                let i = at(&s, a);
                s.insert_str(i, TOKENS[t]);
            }
            Edit::Truncate(a) => {
                let i = at(&s, a);
                s.truncate(i);
            }
        }
    }
    s
}

proptest! {
    #![proptest_config(ProptestConfig { cases: CASES, ..ProptestConfig::default() })]

    #[test]
    fn token_soup_gives_a_model_or_an_error(
        tokens in proptest::collection::vec(0..TOKENS.len(), 0..120),
        free_flyer: bool,
    ) {
        let text: String = tokens.iter().map(|&t| TOKENS[t]).collect();
        check(Model::from_urdf_str(&text, free_flyer));
    }

    #[test]
    fn generated_robots_give_a_model_or_an_error(text in robot(), free_flyer: bool) {
        check(Model::from_urdf_str(&text, free_flyer));
    }

    #[test]
    fn mutated_robots_give_a_model_or_an_error(
        edits in proptest::collection::vec(edit(), 1..6),
        free_flyer: bool,
    ) {
        let text = apply(revctl::robot::HRP2_URDF.to_owned(), &edits);
        check(Model::from_urdf_str(&text, free_flyer));
    }

    #[test]
    fn arbitrary_text_gives_an_error_or_a_model(text in any::<String>(), free_flyer: bool) {
        check(Model::from_urdf_str(&text, free_flyer));
    }
}
