//! Tests of the URDF reader and of the model it builds.

use nalgebra::{Matrix3, Vector3};

use crate::model::frame_jacobian::tests::{hrp2, test_model, Rng, TEST_URDF};
use crate::model::se3::{axis_angle, rpy_to_matrix};
use crate::model::{forward_kinematics, Data, FrameKind, JointKind, Model, ModelError, Se3};

fn build(urdf: &str) -> Result<Model, ModelError> {
    Model::from_urdf_str(urdf, false)
}

fn err(urdf: &str) -> ModelError {
    match build(urdf) {
        Ok(_) => panic!("accepted:\n{urdf}"),
        Err(e) => e,
    }
}

const LIMIT: &str = r#"<limit lower="-1" upper="1" effort="1" velocity="1"/>"#;

/// `<joint>` element.
fn joint(name: &str, kind: &str, parent: &str, child: &str, extra: &str) -> String {
    format!(
        r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>{extra}</joint>"#
    )
}

fn rev(name: &str, parent: &str, child: &str) -> String {
    joint(name, "revolute", parent, child, LIMIT)
}

fn link(name: &str) -> String {
    format!(r#"<link name="{name}"/>"#)
}

fn massive_link(name: &str, mass: f64) -> String {
    format!(
        r#"<link name="{name}"><inertial><mass value="{mass}"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#
    )
}

fn robot(parts: &[String]) -> String {
    format!("<robot name=\"r\">{}</robot>", parts.concat())
}

/// Roll, pitch, yaw of a rotation matrix (inverse of `rpy_to_matrix`).
fn rpy_of(r: &Matrix3<f64>) -> [f64; 3] {
    [
        r[(2, 1)].atan2(r[(2, 2)]),
        (-r[(2, 0)]).asin(),
        r[(1, 0)].atan2(r[(0, 0)]),
    ]
}

fn fmt3(v: &[f64]) -> String {
    format!("{:.17e} {:.17e} {:.17e}", v[0], v[1], v[2])
}

fn close(a: &Se3, b: &Se3, tol: f64) -> bool {
    (a.rotation - b.rotation).norm() <= tol && (a.translation - b.translation).norm() <= tol
}

/// Link inertial parameters: mass, com and rpy of the inertial origin, inertia.
struct Inertial {
    mass: f64,
    com: [f64; 3],
    rpy: [f64; 3],
    inertia: Matrix3<f64>,
}

impl Inertial {
    fn xml(&self) -> String {
        let i = &self.inertia;
        format!(
            r#"<inertial><origin xyz="{}" rpy="{}"/><mass value="{:.17e}"/><inertia ixx="{:.17e}" ixy="{:.17e}" ixz="{:.17e}" iyy="{:.17e}" iyz="{:.17e}" izz="{:.17e}"/></inertial>"#,
            fmt3(&self.com),
            fmt3(&self.rpy),
            self.mass,
            i[(0, 0)],
            i[(0, 1)],
            i[(0, 2)],
            i[(1, 1)],
            i[(1, 2)],
            i[(2, 2)]
        )
    }

    /// Mass, com and inertia about the com in the frame where the link
    /// frame sits at `(r, p)`.
    fn seen_from(&self, r: &Matrix3<f64>, p: &Vector3<f64>) -> (f64, Vector3<f64>, Matrix3<f64>) {
        let ri = r * rpy_to_matrix(self.rpy);
        (
            self.mass,
            r * Vector3::from(self.com) + p,
            ri * self.inertia * ri.transpose(),
        )
    }
}

const F_XYZ: [f64; 3] = [0.3, 0.02, -0.01];
const F_RPY: [f64; 3] = [0.4, -0.3, 0.2];
const AFTER_XYZ: [f64; 3] = [0.05, -0.03, 0.01];
const AFTER_RPY: [f64; 3] = [-0.2, 0.1, 0.6];

fn arm() -> Inertial {
    Inertial {
        mass: 2.0,
        com: [0.1, 0.0, 0.0],
        rpy: [0.0, 0.0, 0.0],
        inertia: Matrix3::new(0.002, 0.0, 0.0, 0.0, 0.02, 0.0, 0.0, 0.0, 0.02),
    }
}

fn hand() -> Inertial {
    Inertial {
        mass: 0.5,
        com: [0.03, -0.01, 0.02],
        rpy: [0.1, 0.2, -0.3],
        inertia: Matrix3::new(
            0.001, 0.0002, 0.0, 0.0002, 0.0015, -0.0001, 0.0, -0.0001, 0.0012,
        ),
    }
}

fn base_and_finger() -> (String, String) {
    (
        r#"<link name="base"><inertial><origin xyz="0 0 0.05"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>"#.into(),
        r#"<link name="finger"><inertial><origin xyz="0.02 0 0"/><mass value="0.1"/><inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial></link>"#.into(),
    )
}

const J: &str = r#"<joint name="j" type="revolute"><parent link="base"/><child link="arm"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>"#;

/// base —j (revolute)→ arm —f (fixed)→ hand —f2 (fixed)→ fingertip,
/// and hand —j_after (revolute)→ finger.
fn with_fixed_joint() -> String {
    let (base, finger) = base_and_finger();
    format!(
        r#"<robot name="fold">{base}<link name="arm">{}</link><link name="hand">{}</link><link name="fingertip"/>{finger}{J}
        <joint name="f" type="fixed"><parent link="arm"/><child link="hand"/><origin xyz="{}" rpy="{}"/></joint>
        <joint name="f2" type="fixed"><parent link="hand"/><child link="fingertip"/><origin xyz="0.05 0 0"/></joint>
        <joint name="j_after" type="revolute"><parent link="hand"/><child link="finger"/><origin xyz="{}" rpy="{}"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
        </robot>"#,
        arm().xml(),
        hand().xml(),
        fmt3(&F_XYZ),
        fmt3(&F_RPY),
        fmt3(&AFTER_XYZ),
        fmt3(&AFTER_RPY),
    )
}

/// The same robot with `hand` folded into `arm` by hand (parallel-axis
/// theorem, written out here) and `j_after` re-attached to `arm`.
fn folded_by_hand() -> String {
    let (base, finger) = base_and_finger();
    let rf = rpy_to_matrix(F_RPY);
    let pf = Vector3::from(F_XYZ);
    let (ma, ca, ia) = arm().seen_from(&Matrix3::identity(), &Vector3::zeros());
    let (mh, ch, ih) = hand().seen_from(&rf, &pf);
    let m = ma + mh;
    let c = (ca * ma + ch * mh) / m;
    let steiner = |mass: f64, d: Vector3<f64>| {
        (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * mass
    };
    let inertia = ia + steiner(ma, ca - c) + ih + steiner(mh, ch - c);
    let folded = Inertial {
        mass: m,
        com: [c.x, c.y, c.z],
        rpy: [0.0; 3],
        inertia,
    };
    let after_r = rf * rpy_to_matrix(AFTER_RPY);
    let after_p = rf * Vector3::from(AFTER_XYZ) + pf;
    format!(
        r#"<robot name="fold">{base}<link name="arm">{}</link>{finger}{J}
        <joint name="j_after" type="revolute"><parent link="arm"/><child link="finger"/><origin xyz="{}" rpy="{}"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
        </robot>"#,
        folded.xml(),
        fmt3(after_p.as_slice()),
        fmt3(&rpy_of(&after_r)),
    )
}

#[test]
fn fixed_joints_are_merged_like_folding_the_link_by_hand() {
    for free_flyer in [false, true] {
        let a = Model::from_urdf_str(&with_fixed_joint(), free_flyer).unwrap();
        let b = Model::from_urdf_str(&folded_by_hand(), free_flyer).unwrap();
        assert_eq!(a.joints.len(), b.joints.len());
        assert_eq!(a.coordinate_names, b.coordinate_names);
        assert_eq!((a.nq, a.nv), (b.nq, b.nv));
        // total mass conserved: 1 + 2 + 0.5 + 0.1 (a fixed base's root link, 1 kg, does not count)
        let expected = if free_flyer { 3.6 } else { 2.6 };
        assert!((a.total_mass - expected).abs() < 1e-12, "{}", a.total_mass);
        assert!((b.total_mass - a.total_mass).abs() < 1e-12);
        for (ba, bb) in a.bodies.iter().zip(&b.bodies) {
            assert!((ba.mass - bb.mass).abs() < 1e-12);
            assert!((ba.com - bb.com).norm() < 1e-12);
            assert!((ba.inertia - bb.inertia).norm() < 1e-12);
        }
        let mut rng = Rng::new(31);
        for _ in 0..20 {
            let q = rng.configuration(&a);
            let (mut da, mut db) = (Data::new(&a), Data::new(&b));
            let ka = forward_kinematics(&a, &mut da, &q).unwrap();
            let kb = forward_kinematics(&b, &mut db, &q).unwrap();
            assert!((ka.com() - kb.com()).norm() < 1e-12);
            let (fa, fb) = (a.frame_id("finger").unwrap(), b.frame_id("finger").unwrap());
            assert!(close(
                &ka.frame_placement(fa),
                &kb.frame_placement(fb),
                1e-12
            ));
        }
    }
}

#[test]
fn fixed_joint_frames_are_kept_with_their_placement() {
    let model = build(&with_fixed_joint()).unwrap();
    let j = model.joint_index("j").unwrap();
    let pf = Se3::from_xyz_rpy(F_XYZ, F_RPY);
    let expect = [
        ("universe", 0, Se3::identity(), FrameKind::FixedJoint),
        ("base", 0, Se3::identity(), FrameKind::Body),
        ("j", j, Se3::identity(), FrameKind::Joint),
        ("arm", j, Se3::identity(), FrameKind::Body),
        ("f", j, pf, FrameKind::FixedJoint),
        ("hand", j, pf, FrameKind::Body),
        (
            "f2",
            j,
            pf.compose(&Se3::from_translation(Vector3::new(0.05, 0.0, 0.0))),
            FrameKind::FixedJoint,
        ),
        (
            "fingertip",
            j,
            pf.compose(&Se3::from_translation(Vector3::new(0.05, 0.0, 0.0))),
            FrameKind::Body,
        ),
    ];
    for (name, joint, placement, kind) in expect {
        let f = model.frame(model.frame_id(name).unwrap());
        assert_eq!(f.joint, joint, "{name}");
        assert_eq!(f.kind, kind, "{name}");
        assert!(close(&f.placement, &placement, 1e-15), "{name}");
    }
    // the moving joint after the fixed one hangs from `j`, placed through `f`
    let after = &model.joints[model.joint_index("j_after").unwrap()];
    assert_eq!(after.parent, j);
    assert!(close(
        &after.placement,
        &pf.compose(&Se3::from_xyz_rpy(AFTER_XYZ, AFTER_RPY)),
        1e-15
    ));
    // world placement at q, written out: T(0 0 0.1) Ry(q_j) · f
    let mut q = vec![0.0; model.nq];
    q[model.coordinate_index("j").unwrap()] = 0.7;
    let mut data = Data::new(&model);
    let kin = forward_kinematics(&model, &mut data, &q).unwrap();
    let tj = Se3::new(axis_angle(&Vector3::y(), 0.7), Vector3::new(0.0, 0.0, 0.1));
    let hand = kin.frame_placement(model.frame_id("hand").unwrap());
    assert!(close(&hand, &tj.compose(&pf), 1e-15));
    // every link and every joint has a frame, plus the universe
    assert_eq!(model.frames.len(), 1 + 5 + 4);
}

#[test]
fn shipped_robot_mass_is_the_sum_of_its_links() {
    // the masses as written in the file, read without the URDF reader
    let sum: f64 = crate::robot::HRP2_URDF
        .split("<mass value=\"")
        .skip(1)
        .map(|rest| rest[..rest.find('"').unwrap()].parse::<f64>().unwrap())
        .sum();
    let model = hrp2();
    assert!((model.total_mass - sum).abs() < 1e-9);
    assert!((model.total_mass - 58.1).abs() < 1e-9);
    let bodies: f64 = model.bodies.iter().map(|b| b.mass).sum();
    assert!((bodies - sum).abs() < 1e-9);
    // 30 moving joints + universe + free-flyer
    assert_eq!(model.joints.len(), 32);
    assert_eq!((model.nq, model.nv), (37, 36));
    for name in [
        "left_sole",
        "right_sole",
        "left_hand",
        "right_hand",
        "head",
        "chest",
        "head_camera",
        "L_FOOT_FIXED",
    ] {
        let f = model.frame(model.frame_id(name).unwrap());
        assert_ne!(f.kind, FrameKind::Joint, "{name}");
    }
}

#[test]
fn test_urdf_sizes_and_joint_kinds() {
    let model = test_model(true);
    assert_eq!((model.nq, model.nv), (11, 10));
    assert_eq!(model.n_actuated(), 4);
    let kind = |n: &str| model.joints[model.joint_index(n).unwrap()].kind.clone();
    let axis = Vector3::new(0.3, -0.5, 0.8).normalize();
    assert_eq!(kind("root_joint"), JointKind::FreeFlyer);
    assert!(matches!(kind("j_rev"), JointKind::Revolute { axis: a } if (a - axis).norm() < 1e-15));
    assert!(matches!(kind("j_pri"), JointKind::Prismatic { axis: a }
        if (a - Vector3::new(1.0, 1.0, 0.0).normalize()).norm() < 1e-15));
    assert!(matches!(kind("j_cont"), JointKind::Revolute { .. }));
    assert!(model.joint_index("f_tool").is_none());
    let c = model.coordinate_index("j_cont").unwrap();
    assert_eq!(model.lower_limit[c], f64::NEG_INFINITY);
    assert_eq!(model.upper_limit[c], f64::INFINITY);
    let p = model.coordinate_index("j_pri").unwrap();
    assert_eq!((model.lower_limit[p], model.upper_limit[p]), (-0.3, 0.4));
    assert_eq!(
        model.velocity_limit[model.joints[model.joint_index("j_pri").unwrap()].idx_v],
        1.0
    );
    assert_eq!(
        model.velocity_limit[model.joints[model.joint_index("j_cont").unwrap()].idx_v],
        f64::INFINITY
    );
}

#[test]
fn sibling_joints_are_visited_in_joint_name_order_depth_first() {
    // declared zeta, alpha, mid; alpha's subtree comes before mid
    let urdf = robot(&[
        link("base"),
        link("z"),
        link("a"),
        link("m"),
        link("g"),
        rev("zeta", "base", "z"),
        rev("zz_grand", "a", "g"),
        rev("alpha", "base", "a"),
        rev("mid", "base", "m"),
    ]);
    let model = build(&urdf).unwrap();
    assert_eq!(model.coordinate_names, ["alpha", "zz_grand", "mid", "zeta"]);
    let names: Vec<&str> = model.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["universe", "alpha", "zz_grand", "mid", "zeta"]);
    for (i, j) in model.joints.iter().enumerate().skip(1) {
        assert!(j.parent < i, "parents first");
        assert_eq!((j.idx_q, j.idx_v), (i - 1, i - 1));
    }
    let ff = Model::from_urdf_str(&urdf, true).unwrap();
    assert_eq!(
        ff.coordinate_names,
        [
            "root.x", "root.y", "root.z", "root.qx", "root.qy", "root.qz", "root.qw", "alpha",
            "zz_grand", "mid", "zeta"
        ]
    );
    assert_eq!(ff.joints[1].name, "root_joint");
    assert_eq!((ff.joints[2].idx_q, ff.joints[2].idx_v), (7, 6));
}

#[test]
fn shipped_robot_coordinates_are_in_pinocchio_order() {
    let model = hrp2();
    let mut expect: Vec<String> = ["x", "y", "z", "qx", "qy", "qz", "qw"]
        .iter()
        .map(|c| format!("root.{c}"))
        .collect();
    for (chain, n) in [
        ("CHEST", 2),
        ("HEAD", 2),
        ("LARM", 7),
        ("RARM", 7),
        ("LLEG", 6),
        ("RLEG", 6),
    ] {
        expect.extend((0..n).map(|i| format!("{chain}_JOINT{i}")));
    }
    assert_eq!(model.coordinate_names, expect);
    let fixed = Model::from_urdf_str(crate::robot::HRP2_URDF, false).unwrap();
    assert_eq!(fixed.coordinate_names, expect[7..]);
}

// ---- bad input ----

#[test]
fn malformed_and_truncated_xml_is_an_xml_error() {
    for text in [
        "",
        "not xml at all",
        "<robot name=\"r\"><link name=\"a\"></robot>",
        "<robot name=\"r\"><link name=\"a\"/><joint name=\"j\" type=\"revolute\"><parent link=\"a\"/></robot>",
        &TEST_URDF[..TEST_URDF.len() / 2],
        &TEST_URDF[..TEST_URDF.len() - 10],
    ] {
        assert!(
            matches!(build(text), Err(ModelError::Xml { .. })),
            "{text:?}: {:?}",
            build(text).map(|m| m.name)
        );
    }
    // a bad number is an element error naming the joint and the attribute
    let bad = robot(&[
        link("a"),
        link("b"),
        joint(
            "j",
            "revolute",
            "a",
            "b",
            r#"<limit lower="x" upper="1" effort="1" velocity="1"/>"#,
        ),
    ]);
    let e = err(&bad);
    assert_eq!(
        e,
        ModelError::Element {
            line: 1,
            element: "joint 'j', <limit>".into(),
            problem: "lower=\"x\" is not a number".into()
        }
    );
    assert_eq!(
        e.to_string(),
        "URDF line 1: joint 'j', <limit>: lower=\"x\" is not a number"
    );
}

#[test]
fn unknown_link_in_a_joint() {
    let e = err(&robot(&[link("a"), rev("j", "a", "nowhere")]));
    assert_eq!(
        e,
        ModelError::UnknownLink {
            joint: "j".into(),
            link: "nowhere".into()
        }
    );
    let e = err(&robot(&[link("a"), rev("k", "ghost", "a")]));
    assert!(
        matches!(e, ModelError::UnknownLink { ref joint, ref link } if joint == "k" && link == "ghost")
    );
}

#[test]
fn two_roots_are_refused() {
    let e = err(&robot(&[
        link("a"),
        link("b"),
        link("c"),
        rev("j", "a", "b"),
    ]));
    assert_eq!(
        e,
        ModelError::Roots {
            roots: vec!["a".into(), "c".into()]
        }
    );
    assert!(matches!(
        err("<robot name=\"r\"></robot>"),
        ModelError::Roots { roots } if roots.is_empty()
    ));
}

#[test]
fn closed_loops_are_refused() {
    // a link with two parent joints
    let e = err(&robot(&[
        link("a"),
        link("b"),
        link("c"),
        rev("j1", "a", "b"),
        rev("j2", "a", "c"),
        rev("j3", "b", "c"),
    ]));
    assert_eq!(
        e,
        ModelError::ClosedLoop {
            joint: "j3".into(),
            link: "c".into()
        }
    );
    // a cycle of joints beside a root
    let e = err(&robot(&[
        link("root"),
        link("a"),
        link("b"),
        rev("ab", "a", "b"),
        rev("ba", "b", "a"),
    ]));
    assert!(
        matches!(e, ModelError::ClosedLoop { ref joint, ref link }
            if ["ab", "ba"].contains(&joint.as_str()) && ["a", "b"].contains(&link.as_str())),
        "{e:?}"
    );
    // a cycle through every link: no root at all
    let e = err(&robot(&[
        link("a"),
        link("b"),
        rev("ab", "a", "b"),
        rev("ba", "b", "a"),
    ]));
    assert!(
        matches!(e, ModelError::ClosedLoop { ref joint, ref link }
            if ["ab", "ba"].contains(&joint.as_str()) && ["a", "b"].contains(&link.as_str())),
        "{e:?}"
    );
    // a cycle below a proper tree: the link closing it has two parents
    let e = err(&robot(&[
        link("root"),
        link("a"),
        link("b"),
        link("c"),
        rev("ra", "root", "a"),
        rev("ab", "a", "b"),
        rev("bc", "b", "c"),
        rev("cb", "c", "b"),
    ]));
    assert_eq!(
        e,
        ModelError::ClosedLoop {
            joint: "cb".into(),
            link: "b".into()
        }
    );
    // a joint from a link to itself
    let e = err(&robot(&[link("a"), rev("self", "a", "a")]));
    assert!(
        matches!(e, ModelError::ClosedLoop { ref joint, .. } if joint == "self"),
        "{e:?}"
    );
}

/// Mimic joints are independent joints, as in Pinocchio's default
/// (`buildModelFromUrdf(..., mimic=False)`): a coordinate each, their own
/// limits, and the `<mimic>` element ignored.
#[test]
fn mimic_joints_are_independent_joints() {
    for kind in ["revolute", "continuous", "prismatic"] {
        let urdf = robot(&[
            massive_link("a", 1.0),
            massive_link("b", 1.0),
            massive_link("c", 0.5),
            rev("driver", "a", "b"),
            joint(
                "follower",
                kind,
                "b",
                "c",
                r#"<limit lower="-0.5" upper="0.25" effort="1" velocity="2"/><mimic joint="driver" multiplier="2" offset="0.1"/>"#,
            ),
        ]);
        let model = build(&urdf).unwrap();
        assert_eq!(model.coordinate_names, ["driver", "follower"], "{kind}");
        assert_eq!((model.nq, model.nv), (2, 2));
        let without =
            build(&urdf.replace(r#"<mimic joint="driver" multiplier="2" offset="0.1"/>"#, ""))
                .unwrap();
        assert_eq!(model.lower_limit, without.lower_limit);
        assert_eq!(model.upper_limit, without.upper_limit);
        assert_eq!(model.velocity_limit, [1.0, 2.0]);
        let q = [0.3, -0.2];
        let (mut d, mut dw) = (Data::new(&model), Data::new(&without));
        let k = forward_kinematics(&model, &mut d, &q).unwrap();
        let kw = forward_kinematics(&without, &mut dw, &q).unwrap();
        let c = model.frame_id("c").unwrap();
        assert!(close(&k.frame_placement(c), &kw.frame_placement(c), 0.0));
    }
}

#[test]
fn mimic_on_a_fixed_joint_is_accepted() {
    // Talos' URDF has those (gripper passive joints declared fixed).
    let urdf = robot(&[
        massive_link("a", 1.0),
        massive_link("b", 1.0),
        massive_link("c", 0.5),
        rev("driver", "a", "b"),
        joint(
            "passive",
            "fixed",
            "b",
            "c",
            r#"<mimic joint="driver" multiplier="-1"/>"#,
        ),
    ]);
    let model = build(&urdf).unwrap();
    assert_eq!(model.coordinate_names, ["driver"]);
    // b and c move (the fixed base root link a does not count, as in Pinocchio)
    assert_eq!(model.total_mass, 1.5);
    assert_eq!(
        model.frame(model.frame_id("passive").unwrap()).kind,
        FrameKind::FixedJoint
    );
}

#[test]
fn planar_floating_and_spherical_joints_in_the_tree_are_refused_naming_them() {
    for kind in ["planar", "floating", "spherical"] {
        let urdf = robot(&[
            link("a"),
            link("b"),
            link("c"),
            rev("ok", "a", "b"),
            joint("odd", kind, "b", "c", ""),
        ]);
        let e = err(&urdf);
        assert!(
            matches!(e, ModelError::UnsupportedJoint { ref joint, ref what }
                if joint == "odd" && what.contains(kind)),
            "{kind}: {e:?}"
        );
        assert!(e.to_string().contains("'odd'"));
    }
}

#[test]
fn bad_inertials_are_refused() {
    for mass in ["-1", "-1e-9", "nan", "inf"] {
        let urdf = robot(&[
            link("a"),
            format!(
                r#"<link name="heavy"><inertial><mass value="{mass}"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#
            ),
            rev("j", "a", "heavy"),
        ]);
        let e = err(&urdf);
        assert!(
            matches!(e, ModelError::InvalidInertial { ref link, .. } if link == "heavy"),
            "mass {mass}: {e:?}"
        );
    }
    // also through a fixed joint (merged body)
    let urdf = robot(&[
        link("a"),
        r#"<link name="heavy"><inertial><mass value="-2"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#.to_owned(),
        joint("f", "fixed", "a", "heavy", ""),
    ]);
    assert!(matches!(err(&urdf), ModelError::InvalidInertial { .. }));
    // zero mass is fine
    build(&robot(&[
        link("a"),
        massive_link("b", 0.0),
        rev("j", "a", "b"),
    ]))
    .unwrap();
}

#[test]
fn bad_joint_limits_and_axes_are_refused() {
    let urdf = robot(&[
        link("a"),
        link("b"),
        joint(
            "inverted",
            "revolute",
            "a",
            "b",
            r#"<limit lower="1" upper="-1" effort="1" velocity="1"/>"#,
        ),
    ]);
    let e = err(&urdf);
    assert!(
        matches!(e, ModelError::InvalidJoint { ref joint, .. } if joint == "inverted"),
        "{e:?}"
    );
    let urdf = robot(&[
        link("a"),
        link("b"),
        joint(
            "slide",
            "prismatic",
            "a",
            "b",
            r#"<limit lower="0.5" upper="0.2" effort="1" velocity="1"/>"#,
        ),
    ]);
    assert!(matches!(err(&urdf), ModelError::InvalidJoint { ref joint, .. } if joint == "slide"));
    for kind in ["revolute", "continuous", "prismatic"] {
        let urdf = robot(&[
            link("a"),
            link("b"),
            joint(
                "nowhere",
                kind,
                "a",
                "b",
                &format!(r#"<axis xyz="0 0 0"/>{LIMIT}"#),
            ),
        ]);
        let e = err(&urdf);
        assert!(
            matches!(e, ModelError::InvalidJoint { ref joint, ref problem }
                if joint == "nowhere" && problem.contains("axis")),
            "{kind}: {e:?}"
        );
    }
    // a zero axis on a fixed joint does not matter
    build(&robot(&[
        link("a"),
        link("b"),
        joint("f", "fixed", "a", "b", r#"<axis xyz="0 0 0"/>"#),
    ]))
    .unwrap();
    // lower == upper is an interval
    build(&robot(&[
        link("a"),
        link("b"),
        joint(
            "locked",
            "revolute",
            "a",
            "b",
            r#"<limit lower="0.3" upper="0.3" effort="1" velocity="1"/>"#,
        ),
    ]))
    .unwrap();
}

/// Non-finite `<origin>` values (urdf-rs parses "nan" and "inf") must be
/// refused like a non-finite mass or inertia.
///
/// Fails: `urdf::pose` never checks its xyz/rpy and `link_body` checks
/// only the inertial origin's translation, so a joint origin
/// `xyz="nan 0 0"` or an inertial `rpy="nan 0 0"` builds a model whose
/// placements (or inertias) are NaN; `revctl model --json` then prints
/// `null`s and exits 0.
#[test]
fn non_finite_origins_are_refused() {
    for origin in [r#"xyz="nan 0 0""#, r#"xyz="0 inf 0""#, r#"rpy="0 nan 0""#] {
        for kind in ["revolute", "fixed"] {
            let urdf = robot(&[
                link("a"),
                link("b"),
                joint(
                    "j",
                    kind,
                    "a",
                    "b",
                    &format!(r#"<origin {origin}/>{LIMIT}"#),
                ),
            ]);
            let e = build(&urdf).map(|m| m.joints.len());
            assert!(
                matches!(e, Err(ModelError::InvalidJoint { ref joint, .. }) if joint == "j"),
                "{kind} joint, origin {origin}: {e:?}"
            );
        }
    }
    let urdf = robot(&[
        link("a"),
        r#"<link name="b"><inertial><origin rpy="nan 0 0"/><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#.to_owned(),
        rev("j", "a", "b"),
    ]);
    let e = build(&urdf).map(|m| m.bodies[1].inertia);
    assert!(
        matches!(e, Err(ModelError::InvalidInertial { ref link, .. }) if link == "b"),
        "{e:?}"
    );
}

#[test]
fn duplicate_names_are_refused() {
    let e = err(&robot(&[link("a"), link("a")]));
    assert_eq!(
        e,
        ModelError::Duplicate {
            what: "link",
            name: "a".into()
        }
    );
    let e = err(&robot(&[
        link("a"),
        link("b"),
        link("c"),
        rev("j", "a", "b"),
        rev("j", "b", "c"),
    ]));
    assert_eq!(
        e,
        ModelError::Duplicate {
            what: "joint",
            name: "j".into()
        }
    );
}

#[test]
fn a_single_link_robot_builds() {
    let model = build(&robot(&[massive_link("alone", 3.0)])).unwrap();
    assert_eq!((model.nq, model.nv), (0, 0));
    // fixed to the world, the root link does not move: no moving mass (as Pinocchio)
    assert_eq!(model.total_mass, 0.0);
    let ff = Model::from_urdf_str(&robot(&[massive_link("alone", 3.0)]), true).unwrap();
    assert_eq!((ff.nq, ff.nv), (7, 6));
    assert_eq!(ff.bodies[1].mass, 3.0);
}

// ---- what kinematics does not depend on is skipped, whatever it holds ----

/// A link with a visual and a collision whose material has an empty
/// `<texture/>` (iCub, icub_reduced), an unknown geometry and attributes
/// urdf-rs could not read.
const ODD_VISUAL: &str = r#"<visual name="v"><origin xyz="a b c"/><geometry><mesh/><blob size="?"/></geometry>
    <material name="m"><texture/><color rgba="red"/></material></visual>
    <collision><geometry><box size="1 2"/></geometry></collision>"#;

#[test]
fn empty_textures_and_odd_geometry_are_skipped() {
    let plain = robot(&[
        massive_link("a", 1.0),
        massive_link("b", 2.0),
        rev("j", "a", "b"),
    ]);
    let odd = robot(&[
        // robot-level material with an empty texture (romeo_laas_small, line 3)
        r#"<material name="LightGrey"><texture /><color rgba="0.9 0.9 0.9 1" /></material>"#.into(),
        massive_link("a", 1.0).replace("</link>", &format!("{ODD_VISUAL}</link>")),
        massive_link("b", 2.0).replace("<inertial>", &format!("{ODD_VISUAL}<inertial>")),
        rev("j", "a", "b"),
    ]);
    let (a, b) = (build(&plain).unwrap(), build(&odd).unwrap());
    assert_eq!(a.coordinate_names, b.coordinate_names);
    assert_eq!(a.bodies, b.bodies);
    assert_eq!(a.frames.len(), b.frames.len());
}

#[test]
fn other_elements_are_skipped_whatever_they_hold() {
    // Gazebo and transmission blocks (with a nested <joint> that is not a
    // robot joint), namespaced xacro leftovers, comments, CDATA, a DOCTYPE,
    // processing instructions, <calibration>, <dynamics>, <safety_controller>.
    let urdf = format!(
        r#"<?xml version="1.0" encoding="utf-8"?>
<!DOCTYPE robot>
<!-- a <joint> in a comment -->
<robot name="r" xmlns:xacro="http://ros.org/wiki/xacro">
  <?some instruction?>
  {a}
  <gazebo reference="a"><joint name="ghost" type="revolute"><parent link="nowhere"/></joint><mu1>0.9</mu1></gazebo>
  <transmission name="t"><joint name="j"><hardwareInterface>x</hardwareInterface></joint></transmission>
  <xacro:if value="${{x}}"><xacro:error/></xacro:if>
  <sensor:contact xmlns:sensor="s"><![CDATA[ <link name="cdata"/> ]]></sensor:contact>
  {b}
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
    <calibration rising="0.1"/><dynamics damping="lots"/><safety_controller k_velocity="?"/>
    {LIMIT}</joint>
</robot>"#,
        a = massive_link("a", 1.0),
        b = massive_link("b", 2.0),
    );
    let model = build(&urdf).unwrap();
    assert_eq!(model.coordinate_names, ["j"]);
    assert_eq!(model.frames.len(), 4);
    assert_eq!(model.total_mass, 2.0);
}

#[test]
fn the_first_of_repeated_elements_counts_as_in_urdfdom() {
    let urdf = robot(&[
        r#"<link name="a"/><link name="b">
          <inertial><mass value="2"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
          <inertial><mass value="5"/><inertia ixx="9" ixy="0" ixz="0" iyy="9" iyz="0" izz="9"/></inertial></link>"#
            .into(),
        joint(
            "j",
            "prismatic",
            "a",
            "b",
            r#"<origin xyz="1 0 0"/><origin xyz="2 0 0"/><axis xyz="0 1 0"/><axis xyz="0 0 1"/>
               <limit lower="-1" upper="1" velocity="3"/><limit lower="-5" upper="5" velocity="9"/>"#,
        ),
    ]);
    let model = build(&urdf).unwrap();
    assert_eq!(model.total_mass, 2.0);
    let j = &model.joints[1];
    assert_eq!(j.placement.translation, Vector3::new(1.0, 0.0, 0.0));
    assert_eq!(j.kind, JointKind::Prismatic { axis: Vector3::y() });
    assert_eq!((model.lower_limit[0], model.upper_limit[0]), (-1.0, 1.0));
    assert_eq!(model.velocity_limit[0], 3.0);
}

#[test]
fn defaults_are_urdfdoms() {
    // no origin: identity; no axis: x; no inertial: no mass; a robot with no
    // name (ur3.urdf); a limit without velocity: none; no limit: 0, 0
    let urdf = r#"<robot><link name="a"/><link name="b"/><link name="c"/>
        <joint name="j" type="revolute"><parent link="a"/><child link="b"/><limit lower="-1" upper="2"/></joint>
        <joint name="k" type="revolute"><parent link="b"/><child link="c"/></joint></robot>"#;
    let model = build(urdf).unwrap();
    assert_eq!(model.name, "");
    assert_eq!(model.joints[1].placement, Se3::identity());
    assert_eq!(
        model.joints[1].kind,
        JointKind::Revolute { axis: Vector3::x() }
    );
    assert_eq!(model.total_mass, 0.0);
    assert_eq!(model.lower_limit, [-1.0, 0.0]);
    assert_eq!(model.upper_limit, [2.0, 0.0]);
    assert_eq!(model.velocity_limit, [f64::INFINITY; 2]);
}

#[test]
fn a_byte_order_mark_is_not_an_error() {
    let urdf = format!("\u{feff}{TEST_URDF}");
    assert_eq!(build(&urdf).unwrap().nq, test_model(false).nq);
}

// ---- real errors name the element and the line ----

#[test]
fn missing_or_unreadable_kinematic_values_name_the_element_and_line() {
    let cases: [(&str, &str, &str); 11] = [
        (r#"<link/>"#, "<link>", "has no name attribute"),
        (
            r#"<joint type="fixed"/>"#,
            "<joint>",
            "has no name attribute",
        ),
        (r#"<joint name="j"/>"#, "joint 'j'", "has no type attribute"),
        (
            r#"<joint name="j" type="hinge"/>"#,
            "joint 'j'",
            r#"type="hinge" is not a URDF joint type"#,
        ),
        (
            r#"<joint name="j" type="fixed"><child link="a"/></joint>"#,
            "joint 'j'",
            "has no <parent link=...>",
        ),
        (
            r#"<joint name="j" type="fixed"><parent link="a"/></joint>"#,
            "joint 'j'",
            "has no <child link=...>",
        ),
        (
            r#"<joint name="j" type="fixed"><parent/></joint>"#,
            "joint 'j', <parent>",
            "has no link attribute",
        ),
        (
            r#"<joint name="j" type="fixed"><origin xyz="1 2"/></joint>"#,
            "joint 'j', <origin>",
            r#"xyz="1 2" is not three numbers"#,
        ),
        (
            r#"<joint name="j" type="fixed"><axis xyz="1 0 0 0"/></joint>"#,
            "joint 'j', <axis>",
            r#"xyz="1 0 0 0" is not three numbers"#,
        ),
        (
            r#"<link name="l"><inertial><mass value="1"/></inertial></link>"#,
            "link 'l', <inertial>",
            "has no <inertia>",
        ),
        (
            r#"<link name="l"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0"/></inertial></link>"#,
            "link 'l', <inertia>",
            "has no izz attribute",
        ),
    ];
    for (element_xml, element, problem) in cases {
        let urdf = format!("<robot name=\"r\">\n<link name=\"a\"/>\n{element_xml}\n</robot>");
        assert_eq!(
            err(&urdf),
            ModelError::Element {
                line: 3,
                element: element.into(),
                problem: problem.into()
            },
            "{element_xml}"
        );
    }
    // a long value is cut in the message, which stays one line
    let long = format!(
        r#"<robot name="r"><link name="l"><inertial><mass value="{}&#10;x"/></inertial></link></robot>"#,
        "9".repeat(100)
    );
    let e = err(&long).to_string();
    assert!(e.ends_with("\"... is not a number"), "{e}");
    assert!(e.len() < 120 && !e.contains('\n'), "{e}");
}

#[test]
fn xml_errors_give_the_line() {
    for (text, line, what) in [
        (
            "<robot name=\"r\">\n<link name=\"a\">\n</robot>",
            3,
            "expected `</link>`",
        ),
        (
            "<robot name=\"r\">\n<link name=\"a\" name=\"b\"/>\n</robot>",
            2,
            "duplicate",
        ),
        ("<robot name=\"r\">\n<link name=\"a\"/>\n", 1, "ends inside"),
        ("<robot name=\"r\"/>\n<robot name=\"s\"/>", 2, "second root"),
        (
            "<?xml version=\"1.0\"?>\n<model name=\"r\"/>",
            2,
            "not <robot>",
        ),
        ("<robot name=\"a&bogus;\"/>", 1, "attribute name"),
        ("just text", 1, "no <robot>"),
    ] {
        let e = err(text);
        assert!(
            matches!(&e, ModelError::Xml { line: l, problem } if *l == line && problem.contains(what)),
            "{text:?}: {e:?}, expected line {line} and {what:?}"
        );
    }
}

// ---- bounded input (issue 13): no recursion over the document's depth ----

/// `depth` nested `<a>` elements inside the robot, as the acceptance check's
/// deep.urdf (20,000 levels there).
fn nested(depth: usize) -> String {
    format!(
        "<robot name=\"deep\"><link name=\"base\"/>\n{}{}</robot>",
        "<a>".repeat(depth),
        "</a>".repeat(depth)
    )
}

#[test]
fn nesting_deeper_than_the_limit_is_refused_naming_it() {
    use crate::model::MAX_URDF_DEPTH;
    // <robot> is level 1: MAX_URDF_DEPTH - 1 levels inside it are fine
    build(&nested(MAX_URDF_DEPTH - 1)).unwrap();
    for depth in [MAX_URDF_DEPTH, 20_000, 200_000] {
        let started = std::time::Instant::now();
        let e = err(&nested(depth));
        assert_eq!(
            e,
            ModelError::TooDeep {
                line: 2,
                limit: MAX_URDF_DEPTH
            }
        );
        assert!(
            started.elapsed().as_secs_f64() < 1.0,
            "{depth}: {:?}",
            started.elapsed()
        );
    }
    assert_eq!(
        err(&nested(20_000)).to_string(),
        "URDF line 2: elements nest deeper than the limit of 64 levels"
    );
}

#[test]
fn text_longer_than_the_limit_is_refused_naming_it() {
    use crate::model::MAX_URDF_BYTES;
    let pad = |n: usize| format!("{}{}", TEST_URDF, " ".repeat(n - TEST_URDF.len()));
    build(&pad(MAX_URDF_BYTES)).unwrap();
    let e = err(&pad(MAX_URDF_BYTES + 1));
    assert_eq!(
        e,
        ModelError::TooLarge {
            bytes: MAX_URDF_BYTES + 1,
            limit: MAX_URDF_BYTES
        }
    );
    assert_eq!(
        e.to_string(),
        "URDF of 16777217 bytes is larger than the limit of 16777216 bytes"
    );
}

/// A chain of `n` links and `n - 1` revolute joints.
fn chain(n: usize) -> String {
    let mut parts = vec![link("l0")];
    for i in 1..n {
        parts.push(link(&format!("l{i}")));
        parts.push(rev(
            &format!("j{i}"),
            &format!("l{}", i - 1),
            &format!("l{i}"),
        ));
    }
    robot(&parts)
}

#[test]
fn more_links_than_the_limit_are_refused_naming_it() {
    use crate::model::MAX_URDF_LINKS;
    let e = err(&chain(MAX_URDF_LINKS + 1));
    assert!(
        matches!(
            e,
            ModelError::TooMany {
                what: "link",
                limit: MAX_URDF_LINKS,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(
        e.to_string().contains("more than the limit of 4096 links"),
        "{e}"
    );
    let mut joints: Vec<String> = vec![link("a"), link("b")];
    joints.extend((0..=MAX_URDF_LINKS).map(|i| rev(&format!("j{i}"), "a", "b")));
    assert!(matches!(
        err(&robot(&joints)),
        ModelError::TooMany { what: "joint", .. }
    ));
}

/// The deepest tree the reader takes builds on a small stack: the tree is
/// walked with an explicit stack, not by recursion.
#[test]
fn the_deepest_chain_builds_on_a_small_stack() {
    use crate::model::MAX_URDF_LINKS;
    let urdf = chain(MAX_URDF_LINKS);
    let model = std::thread::Builder::new()
        .stack_size(128 * 1024)
        .spawn(move || Model::from_urdf_str(&urdf, true).map(|m| (m.nq, m.joints.len())))
        .unwrap()
        .join()
        .expect("no stack overflow")
        .unwrap();
    assert_eq!(model, (7 + MAX_URDF_LINKS - 1, 2 + MAX_URDF_LINKS - 1));
}
