//! URDF chains: the SO-100 arm (../shared/robots/so100, also copied into assets/robots) and
//! generated random 5-DoF chains. Forward kinematics against an independent product of
//! homogeneous matrices built by hand, the Jacobian against central finite differences,
//! κ against the rotations the chain can make with its tip held (from an SVD, not the
//! normal equations `kappa_from_jacobian` uses); singular configurations reported, and bad
//! URDFs refused with the error that names what is wrong.

mod fuzz_support;

use std::f64::consts::PI;

use iom_viz::geometry::so3;
use iom_viz::robot::Joints;
use iom_viz::robot::chain::{KinematicsError, SerialChain};
use iom_viz::robot::urdf::{ChainSpec, UrdfError, chain_from_urdf};
use nalgebra::{DMatrix, Matrix3, Matrix4, Vector3};

use fuzz_support::urdf::{SO100, planar_chain};

fn so100() -> SerialChain {
    chain_from_urdf(SO100, &ChainSpec::default()).expect("the SO-100 loads")
}

/// A small deterministic generator (xorshift), so failures reproduce.
struct Rng(u64);

impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

// --- an independent forward kinematics: 4×4 matrices, rotations written out by hand ---

fn rot_x(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}
fn rot_y(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}
fn rot_z(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}
/// Rodrigues: rotation by `a` about the unit axis `k`.
fn rot_axis(k: &Vector3<f64>, a: f64) -> Matrix3<f64> {
    let kx = Matrix3::new(0.0, -k.z, k.y, k.z, 0.0, -k.x, -k.y, k.x, 0.0);
    Matrix3::identity() + kx * a.sin() + kx * kx * (1.0 - a.cos())
}
fn homogeneous(r: &Matrix3<f64>, t: &Vector3<f64>) -> Matrix4<f64> {
    let mut m = Matrix4::identity();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(r);
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(t);
    m
}

/// A joint of a generated chain, as the generator wrote it into the URDF.
#[derive(Clone)]
struct GenJoint {
    name: String,
    kind: &'static str,
    xyz: [f64; 3],
    rpy: [f64; 3],
    axis: [f64; 3],
}

/// The tip pose of a generated chain by the matrices above (movable joints take q in order).
fn fk_by_hand(joints: &[GenJoint], q: &Joints) -> (Vector3<f64>, Matrix3<f64>) {
    let mut t = Matrix4::identity();
    let mut i = 0;
    for j in joints {
        let r = rot_z(j.rpy[2]) * rot_y(j.rpy[1]) * rot_x(j.rpy[0]);
        t *= homogeneous(&r, &Vector3::from(j.xyz));
        let a = Vector3::from(j.axis).normalize();
        match j.kind {
            "revolute" | "continuous" => {
                t *= homogeneous(&rot_axis(&a, q[i]), &Vector3::zeros());
                i += 1;
            }
            "prismatic" => {
                t *= homogeneous(&Matrix3::identity(), &(a * q[i]));
                i += 1;
            }
            _ => {}
        }
    }
    (
        t.fixed_view::<3, 1>(0, 3).into_owned(),
        t.fixed_view::<3, 3>(0, 0).into_owned(),
    )
}

/// A random chain of 5 movable joints (one of them sometimes prismatic) with fixed
/// joints in between and after, a side branch of fixed and 2 movable joints that must
/// not be taken as the tip, written to the URDF in shuffled order.
fn random_chain(rng: &mut Rng) -> (String, Vec<GenJoint>) {
    let mut joints = Vec::new();
    let mut movable = 0;
    while movable < 5 {
        let kind = if rng.unit() < 0.25 {
            "fixed"
        } else {
            movable += 1;
            match (rng.unit() * 10.0) as u32 {
                0 => "prismatic",
                1 | 2 => "continuous",
                _ => "revolute",
            }
        };
        joints.push(kind);
    }
    if rng.unit() < 0.5 {
        joints.push("fixed");
    }
    let gen_joints: Vec<GenJoint> = joints
        .iter()
        .enumerate()
        .map(|(i, kind)| GenJoint {
            name: format!("j{i}"),
            kind,
            xyz: [0; 3].map(|_| rng.range(-0.3, 0.3)),
            rpy: [0; 3].map(|_| rng.range(-PI, PI)),
            axis: [0; 3].map(|_| rng.range(-1.0, 1.0)),
        })
        .collect();
    let mut parts: Vec<String> = (0..=gen_joints.len())
        .map(|i| format!(r#"<link name="l{i}"/>"#))
        .collect();
    for (i, j) in gen_joints.iter().enumerate() {
        let limit = match j.kind {
            "revolute" => r#"<limit lower="-3" upper="3" effort="1" velocity="2"/>"#,
            "prismatic" => r#"<limit lower="-0.2" upper="0.2" effort="1" velocity="0.5"/>"#,
            _ => "",
        };
        parts.push(format!(
            r#"<joint name="{}" type="{}"><parent link="l{}"/><child link="l{}"/><origin xyz="{} {} {}" rpy="{} {} {}"/><axis xyz="{} {} {}"/>{limit}</joint>"#,
            j.name,
            j.kind,
            i,
            i + 1,
            j.xyz[0],
            j.xyz[1],
            j.xyz[2],
            j.rpy[0],
            j.rpy[1],
            j.rpy[2],
            j.axis[0],
            j.axis[1],
            j.axis[2],
        ));
    }
    // Side branch off the base: two movable joints, never five.
    parts.push(r#"<link name="side1"/><link name="side2"/>"#.into());
    parts.push(r#"<joint name="s1" type="continuous"><parent link="l0"/><child link="side1"/><axis xyz="0 0 1"/></joint>"#.into());
    parts.push(r#"<joint name="s2" type="continuous"><parent link="side1"/><child link="side2"/><axis xyz="1 0 0"/></joint>"#.into());
    // Shuffle (Fisher–Yates) so joints and links come in any order.
    for i in (1..parts.len()).rev() {
        let k = (rng.unit() * (i + 1) as f64) as usize;
        parts.swap(i, k.min(i));
    }
    (
        format!(r#"<robot name="random">{}</robot>"#, parts.join("\n")),
        gen_joints,
    )
}

fn random_q(chain: &SerialChain, rng: &mut Rng) -> Joints {
    Joints::from_fn(|i, _| {
        let (lo, hi) = chain.joints[i].limits;
        rng.range(lo.max(-PI), hi.min(PI))
    })
}

/// Central differences of the tip pose: linear velocity and base-frame angular velocity
/// per joint, against the Jacobian (1e-7).
fn check_jacobian(chain: &SerialChain, q: &Joints) {
    const H: f64 = 1e-6;
    let jac = chain.kinematics(q).unwrap().jacobian;
    for i in 0..5 {
        let mut qp = *q;
        let mut qm = *q;
        qp[i] += H;
        qm[i] -= H;
        let (a, b) = (chain.fk(&qp).unwrap(), chain.fk(&qm).unwrap());
        let v = (a.p - b.p) / (2.0 * H);
        let w = so3::log(&(a.r * b.r.inverse())) / (2.0 * H);
        let col = jac.column(i);
        let err_v = (v - col.fixed_rows::<3>(0)).norm();
        let err_w = (w - col.fixed_rows::<3>(3)).norm();
        assert!(
            err_v < 1e-7 && err_w < 1e-7,
            "joint {i} at {q:?}: {err_v:e} {err_w:e}"
        );
    }
}

/// κ (tip frame, unit) is orthogonal to every rotation the chain can make with its tip
/// held: the columns of J_ω N, N the null-space projector of J_p from an SVD. Returns
/// false where the chain reports the configuration singular.
fn check_kappa(chain: &SerialChain, q: &Joints) -> bool {
    let k = chain.kinematics(q).unwrap();
    let kappa = match chain.kappa(q) {
        Ok(kappa) => kappa,
        Err(KinematicsError::Singular(_)) => return false,
        Err(e) => panic!("{e}"),
    };
    assert!((kappa.norm() - 1.0).abs() < 1e-12);
    let jp = DMatrix::from_fn(3, 5, |r, c| k.jacobian[(r, c)]);
    let jw = DMatrix::from_fn(3, 5, |r, c| k.jacobian[(r + 3, c)]);
    let pinv = jp.clone().pseudo_inverse(1e-12).unwrap();
    let n = DMatrix::<f64>::identity(5, 5) - pinv * jp;
    let reach = jw * n;
    let kappa_base = k.pose.r * kappa.into_inner();
    for c in 0..5 {
        let col = Vector3::new(reach[(0, c)], reach[(1, c)], reach[(2, c)]);
        assert!(
            col.dot(&kappa_base).abs() < 1e-9,
            "κ {kappa:?} not ⊥ reachable rotation {col:?} at {q:?}"
        );
    }
    true
}

#[test]
fn so100_chain_is_the_arm_without_the_gripper_jaw() {
    let c = so100();
    assert_eq!(c.name, "so_arm100");
    assert_eq!(
        (c.base_link.as_str(), c.tip_link.as_str()),
        ("base", "gripper")
    );
    let names: Vec<&str> = c.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "shoulder_pan",
            "shoulder_lift",
            "elbow_flex",
            "wrist_flex",
            "wrist_roll"
        ]
    );
    assert_eq!(c.joints[1].limits, (0.0, 3.5));
    assert_eq!(c.joints[4].velocity_limit, Some(1.0));
}

#[test]
fn so100_fk_matches_the_urdf_by_hand() {
    // The SO-100's joints as its URDF gives them (origin, axis), composed by hand. The
    // file writes its quarter turns as 1.57079, not π/2.
    #[allow(clippy::approx_constant)]
    const Q: f64 = 1.57079;
    let j = |name: &str, xyz: [f64; 3], rpy: [f64; 3], axis: [f64; 3]| GenJoint {
        name: name.into(),
        kind: "revolute",
        xyz,
        rpy,
        axis,
    };
    let hand = [
        j(
            "shoulder_pan",
            [0.0, -0.0452, 0.0165],
            [Q, 0.0, 0.0],
            [0.0, 1.0, 0.0],
        ),
        j(
            "shoulder_lift",
            [0.0, 0.1025, 0.0306],
            [-1.8, 0.0, 0.0],
            [1.0, 0.0, 0.0],
        ),
        j(
            "elbow_flex",
            [0.0, 0.11257, 0.028],
            [Q, 0.0, 0.0],
            [1.0, 0.0, 0.0],
        ),
        j(
            "wrist_flex",
            [0.0, 0.0052, 0.1349],
            [-1.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
        ),
        j(
            "wrist_roll",
            [0.0, -0.0601, 0.0],
            [0.0, Q, 0.0],
            [0.0, 1.0, 0.0],
        ),
    ];
    let c = so100();
    let mut rng = Rng(0x50_100);
    for _ in 0..200 {
        let q = random_q(&c, &mut rng);
        let pose = c.fk(&q).unwrap();
        let (p, r) = fk_by_hand(&hand, &q);
        assert!((pose.p - p).norm() < 1e-12, "{q:?}");
        assert!((pose.r.to_rotation_matrix().into_inner() - r).norm() < 1e-12);
    }
}

#[test]
fn so100_jacobian_and_kappa_over_its_workspace() {
    let c = so100();
    let mut rng = Rng(0xA11CE);
    let mut regular = 0;
    for _ in 0..300 {
        let q = random_q(&c, &mut rng);
        check_jacobian(&c, &q);
        regular += usize::from(check_kappa(&c, &q));
    }
    assert!(regular > 250, "only {regular} of 300 regular");
}

#[test]
fn random_chains_fk_jacobian_and_kappa() {
    let mut rng = Rng(0x005E_ED0F_C4A1);
    for case in 0..40 {
        let (text, generated) = random_chain(&mut rng);
        let c = chain_from_urdf(&text, &ChainSpec::default())
            .unwrap_or_else(|e| panic!("case {case}: {e}\n{text}"));
        // The deepest link with 5 movable joints above it: the last link of the main
        // chain (after any trailing fixed joint), never the side branch.
        assert_eq!(c.tip_link, format!("l{}", generated.len()), "case {case}");
        let movable: Vec<&str> = generated
            .iter()
            .filter(|j| j.kind != "fixed")
            .map(|j| j.name.as_str())
            .collect();
        let names: Vec<&str> = c.joints.iter().map(|j| j.name.as_str()).collect();
        assert_eq!(names, movable);
        let mut regular = 0;
        for _ in 0..25 {
            let q = random_q(&c, &mut rng);
            let pose = c.fk(&q).unwrap();
            let (p, r) = fk_by_hand(&generated, &q);
            assert!((pose.p - p).norm() < 1e-12, "case {case}");
            assert!((pose.r.to_rotation_matrix().into_inner() - r).norm() < 1e-12);
            check_jacobian(&c, &q);
            regular += usize::from(check_kappa(&c, &q));
        }
        assert!(regular > 0, "case {case}: never regular");
    }
}

/// A planar arm (every axis z) can never move its tip out of the plane: κ is undefined
/// everywhere, reported as singular, and FK stays finite.
#[test]
fn planar_chain_is_singular_not_nan() {
    let text = planar_chain();
    let c = chain_from_urdf(&text, &ChainSpec::default()).unwrap();
    let q = Joints::from([0.1, 0.2, -0.3, 0.4, 0.5]);
    assert!(matches!(c.kappa(&q), Err(KinematicsError::Singular(_))));
    assert!(c.fk(&q).unwrap().p.iter().all(|x| x.is_finite()));
    let nan = Joints::from([0.0, f64::NAN, 0.0, 0.0, 0.0]);
    assert!(matches!(
        c.fk(&nan),
        Err(KinematicsError::NonFinite { index: 2, ref name, .. }) if name == "j1"
    ));
    assert!(c.kappa(&nan).is_err());
}

fn err(text: &str, spec: ChainSpec) -> UrdfError {
    chain_from_urdf(text, &spec).expect_err("refused")
}

#[test]
fn bad_urdfs_say_what_is_wrong() {
    // Six movable joints up to the jaw.
    let e = err(
        SO100,
        ChainSpec {
            tip: Some("jaw".into()),
            ..Default::default()
        },
    );
    assert!(
        matches!(&e, UrdfError::NotFive { joints, .. } if joints.len() == 6),
        "{e}"
    );
    assert!(e.to_string().contains("has 6 movable joints"), "{e}");
    // An unknown tip, an unknown link in a joint.
    let e = err(
        SO100,
        ChainSpec {
            tip: Some("hand".into()),
            ..Default::default()
        },
    );
    assert_eq!(
        e,
        UrdfError::UnknownLink {
            context: "the tip".into(),
            link: "hand".into()
        }
    );
    let unknown = SO100.replace(r#"<child link="jaw"/>"#, r#"<child link="claw"/>"#);
    assert!(
        matches!(err(&unknown, ChainSpec::default()), UrdfError::UnknownLink { link, .. } if link == "claw")
    );
    // A loop: the jaw hangs from the gripper and from the wrist.
    let looped = SO100.replace(
        "</robot>",
        r#"<joint name="extra" type="fixed"><parent link="wrist"/><child link="jaw"/></joint></robot>"#,
    );
    let e = err(&looped, ChainSpec::default());
    assert!(
        matches!(&e, UrdfError::Loop { link, .. } if link == "jaw"),
        "{e}"
    );
    // A non-numeric origin.
    let e = err(
        &SO100.replacen(r#"xyz="0 -0.0452 0.0165""#, r#"xyz="0 oops 0.0165""#, 1),
        ChainSpec::default(),
    );
    assert!(matches!(e, UrdfError::Parse(_)), "{e}");
    // Not XML at all; a truncated file.
    assert!(matches!(
        err("<robot", ChainSpec::default()),
        UrdfError::Parse(_)
    ));
    assert!(matches!(
        err(&SO100[..SO100.len() / 2], ChainSpec::default()),
        UrdfError::Parse(_)
    ));
    // A mimic joint in the chain.
    let mimic = SO100.replacen(
        r#"<limit lower="-2.5" upper="1.2" effort="35" velocity="1"/>"#,
        r#"<limit lower="-2.5" upper="1.2" effort="35" velocity="1"/><mimic joint="elbow_flex"/>"#,
        1,
    );
    let e = err(&mimic, ChainSpec::default());
    assert!(
        matches!(&e, UrdfError::Mimic { joint, .. } if joint == "wrist_flex"),
        "{e}"
    );
    // A planar joint in the chain.
    let planar = SO100.replacen(
        r#"<joint name="elbow_flex" type="revolute">"#,
        r#"<joint name="elbow_flex" type="planar">"#,
        1,
    );
    let e = err(
        &planar,
        ChainSpec {
            tip: Some("gripper".into()),
            ..Default::default()
        },
    );
    assert!(
        matches!(&e, UrdfError::UnsupportedJoint { joint, .. } if joint == "elbow_flex"),
        "{e}"
    );
    // Nested thousands deep (found by fuzzing: the XML parser recursed until the stack
    // overflowed): refused before parsing.
    let deep = SO100.replace(
        "</robot>",
        &format!("{}{}</robot>", "<a>".repeat(5000), "</a>".repeat(5000)),
    );
    let e = err(&deep, ChainSpec::default());
    assert!(e.to_string().contains("nested 5001 deep"), "{e}");
    // A zero axis.
    let zero = SO100.replacen(r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="0 0 0"/>"#, 1);
    let e = err(&zero, ChainSpec::default());
    assert!(
        matches!(&e, UrdfError::BadValue { joint, .. } if joint == "shoulder_pan"),
        "{e}"
    );
}

#[test]
fn two_five_joint_branches_are_ambiguous() {
    let mut text = String::from(r#"<robot name="y"><link name="root"/>"#);
    for b in ["a", "b"] {
        let mut parent = "root".to_string();
        for i in 0..5 {
            let child = format!("{b}{i}");
            text.push_str(&format!(
                r#"<link name="{child}"/><joint name="{b}j{i}" type="continuous"><parent link="{parent}"/><child link="{child}"/><origin xyz="0.1 0.0 0.05" rpy="0.3 0.2 0.1"/><axis xyz="{} 1 0"/></joint>"#,
                i % 2
            ));
            parent = child;
        }
    }
    text.push_str("</robot>");
    let e = err(&text, ChainSpec::default());
    assert_eq!(e, UrdfError::AmbiguousTip(vec!["a4".into(), "b4".into()]));
    assert!(e.to_string().contains("a4, b4"));
    let c = chain_from_urdf(
        &text,
        &ChainSpec {
            tip: Some("b4".into()),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(c.joints[0].name, "bj0");
}
