//! What the sink draws, as plain numbers: the Teleop-Man's links (a gantry) and joint axes
//! in each link's own frame (logged once, static; the per-step data is only the links' poses),
//! and the curves of the angle-axis ball B_π (eq 1) split at its boundary.
//!
//! Pure: no Rerun types, so the geometry is testable against the robot model on its own.

use std::f64::consts::PI;

use nalgebra::Vector3;

use crate::geometry::curve::{self, BallCurve};
use crate::geometry::fop;
use crate::geometry::{Axis, FopOptions, Rot};
use crate::robot::chain::SerialChain;
use crate::robot::{N_JOINTS, Pose, RobotModel, TeleopMan};

/// Height of the drawn wrist-yaw housing above the wrist centre, m (as the app's robot
/// view draws it).
pub const WRIST_STUB: f64 = 0.05;
/// Length of the drawn tool along the wrist x axis, m.
pub const TOOL_LEN: f64 = 0.11;
/// Samples of γ(θ) over θ ∈ [−π, π]: 2π/120 ≈ 0.05 rad of θ per segment, fine enough for
/// the eye and well under the π/2 per step that the boundary split needs.
pub const GAMMA_SAMPLES: usize = 121;
/// Samples of γ⊥(ζ) over ζ ∈ [0, 1].
pub const PERP_SAMPLES: usize = 31;

/// One link of the drawn arm in the frame of its joint ([`crate::robot::JointFrame`]):
/// the link's polylines and the joint's axle.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkShape {
    /// Polylines in the link frame, m.
    pub strips: Vec<Vec<Vector3<f64>>>,
    /// Where the joint's axle is drawn, link frame.
    pub joint_pos: Vector3<f64>,
    /// The joint's axis in the link frame (unit; a positive q turns about it by the
    /// right-hand rule).
    pub joint_axis: Vector3<f64>,
    /// Half length of the drawn axle, m.
    pub axle_half: f64,
}

/// Length of the drawn ram above its lower end (the wrist centre), m: it reaches above
/// the beam at every q3 (q3 + 0.95 ≥ 1.0 m > 0.85 m), as a gantry's Z ram does.
pub const RAM_LEN: f64 = 0.95;
/// Half the side of the drawn carriage, m.
pub const CARRIAGE_HALF: f64 = 0.05;

/// The five links of the gantry, joint 1 first, each in its joint's frame: link 1 the
/// portal (its beam across y at the frame's origin, its legs down to the floor rails),
/// link 2 the carriage on the beam, link 3 the vertical ram from the wrist-yaw housing up
/// through the carriage, link 4 the wrist-yaw housing, link 5 the tool with a fork across
/// its y axis (so that q4 and q5 show). A slide's axle is drawn along the direction it
/// moves. None of it depends on q: only the frames move.
pub fn link_shapes(model: &TeleopMan) -> [LinkShape; N_JOINTS] {
    let x = Vector3::x();
    let y = Vector3::y();
    let z = Vector3::z();
    let o = Vector3::zeros();
    let (h, w, c) = (model.beam_height, model.half_span, CARRIAGE_HALF);
    let tip = TOOL_LEN * x;
    let link = |strips: Vec<Vec<Vector3<f64>>>, pos, axis, half| LinkShape {
        strips,
        joint_pos: pos,
        joint_axis: axis,
        axle_half: half,
    };
    [
        link(
            vec![vec![-w * y - h * z, -w * y, w * y, w * y - h * z]],
            -w * y - h * z,
            x,
            0.09,
        ),
        link(
            vec![vec![
                -c * x - c * y,
                c * x - c * y,
                c * x + c * y,
                -c * x + c * y,
                -c * x - c * y,
            ]],
            o,
            y,
            0.06,
        ),
        link(
            vec![vec![WRIST_STUB * z, RAM_LEN * z]],
            (WRIST_STUB + 0.1) * z,
            z,
            0.06,
        ),
        link(vec![vec![o, WRIST_STUB * z]], WRIST_STUB * z, z, 0.06),
        link(
            vec![
                vec![o, tip],
                vec![
                    tip + 0.03 * x + 0.025 * y,
                    tip + 0.025 * y,
                    tip - 0.025 * y,
                    tip + 0.03 * x - 0.025 * y,
                ],
            ],
            o,
            -y,
            0.06,
        ),
    ]
}

/// The gantry's fixed part in the base frame: the two floor rails the portal's legs run
/// on, 0.1 m beyond q1's range at each end.
pub fn base_strips(model: &TeleopMan) -> Vec<Vec<Vector3<f64>>> {
    let (x0, x1) = (model.q_min[0] - 0.1, model.q_max[0] + 0.1);
    [-model.half_span, model.half_span]
        .map(|y| vec![Vector3::new(x0, y, 0.0), Vector3::new(x1, y, 0.0)])
        .to_vec()
}

/// The fixed part of any arm in the base frame: the gantry's rails ([`base_strips`]);
/// nothing for a URDF chain (its base link is drawn by the links).
pub fn model_base_strips(model: &RobotModel) -> Vec<Vec<Vector3<f64>>> {
    match model {
        RobotModel::TeleopMan(m) => base_strips(m),
        RobotModel::Urdf(_) => Vec::new(),
    }
}

/// The links of any arm: the Teleop-Man's ([`link_shapes`]), or a URDF chain's
/// ([`chain_link_shapes`]).
pub fn model_link_shapes(model: &RobotModel) -> [LinkShape; N_JOINTS] {
    match model {
        RobotModel::TeleopMan(m) => link_shapes(m),
        RobotModel::Urdf(a) => chain_link_shapes(&a.chain),
    }
}

/// A URDF chain's links, each in its joint's frame: a segment from the joint to the next
/// joint (the last to the tip), and the joint's axle along its axis. Constant, as the
/// Teleop-Man's: the next joint sits at a fixed place in this joint's frame.
pub fn chain_link_shapes(chain: &SerialChain) -> [LinkShape; N_JOINTS] {
    std::array::from_fn(|i| {
        let next = match chain.joints.get(i + 1) {
            Some(j) => j.parent_from_joint.translation.vector,
            None => chain.joint5_from_tip.translation.vector,
        };
        LinkShape {
            strips: vec![vec![Vector3::zeros(), next]],
            joint_pos: Vector3::zeros(),
            joint_axis: chain.joints[i].axis,
            axle_half: 0.04,
        }
    })
}

/// The links' poses at `q` in the base frame (the world of the robot view); the base
/// frame itself for joints where a chain's kinematics are not defined (non-finite q).
pub fn link_poses(model: &RobotModel, q: &crate::robot::Joints) -> [Pose; N_JOINTS] {
    match model.joint_frames(q) {
        Ok(frames) => frames.map(|f| f.world_from_joint),
        Err(_) => {
            [Pose {
                p: Vector3::zeros(),
                r: Rot::identity(),
            }; N_JOINTS]
        }
    }
}

/// The ball's curves at one instant: γ(θ) = R_m exp(θκ) over θ ∈ [−π, π] (eq 8) and the
/// perpendicular curve γ⊥ from R_s to the foot of perpendicular R⊥ (eq 10–12), each split
/// at the boundary sphere ‖ω‖ = π as [`BallCurve::sample`] does for the app.
#[derive(Debug, Clone, PartialEq)]
pub struct BallCurves {
    /// γ(θ), in pieces.
    pub gamma: BallCurve,
    /// γ⊥(ζ), in pieces.
    pub perpendicular: BallCurve,
}

/// The curves of [`BallCurves`] for (R_m, R_s, κ). `previous_theta` (the lane's θ_min)
/// only matters in the degenerate case, where the FOP is held as the mapping holds it.
pub fn ball_curves(
    r_m: &Rot,
    r_s: &Rot,
    kappa: &Axis,
    opts: &FopOptions,
    previous_theta: Option<f64>,
) -> BallCurves {
    let gamma = BallCurve::sample(
        GAMMA_SAMPLES,
        |t| curve::missing_dof_curve(r_m, kappa, t),
        -PI,
        PI,
    );
    let r_perp = fop::fop_twist(r_m, r_s, kappa, opts, previous_theta).r_perp;
    let perpendicular = BallCurve::sample(
        PERP_SAMPLES,
        |z| curve::perpendicular_curve(r_s, &r_perp, z),
        0.0,
        1.0,
    );
    BallCurves {
        gamma,
        perpendicular,
    }
}

/// A vector as Rerun's f32 triple.
pub fn f32x3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// A rotation as Rerun's quaternion, x, y, z, w, with the sign it has (no
/// canonicalisation: the logged quaternion is the one the session computed).
pub fn f32xyzw(r: &Rot) -> [f32; 4] {
    let c = r.coords;
    [c.x as f32, c.y as f32, c.z as f32, c.w as f32]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::so3;
    use crate::robot::Joints;

    fn configurations() -> Vec<Joints> {
        vec![
            TeleopMan::HOME,
            Joints::from([0.2, -0.3, 0.5, 1.1, -0.4]),
            Joints::from([0.9, 0.35, 0.06, -2.0, 1.9]),
            Joints::from([0.4, 0.1, 0.2, 0.4, 1.2]),
        ]
    }

    /// The static link shapes, moved by the per-step link poses, make a gantry wherever
    /// the chain is: the portal's feet on the rails, its beam through the carriage, the
    /// ram from the wrist up through the carriage; their axles are the chain's axes.
    #[test]
    fn link_shapes_follow_the_joint_frames() {
        let m = TeleopMan::default();
        let shapes = link_shapes(&m);
        let rails = base_strips(&m);
        for q in configurations() {
            let frames = m.joint_frames(&q);
            let fk = m.fk(&q);
            let world = |j: usize, v: &Vector3<f64>| {
                let p = frames[j].world_from_joint;
                p.p + p.r * v
            };
            let portal = &shapes[0].strips[0];
            // Feet on the floor, each on a rail (within its length).
            for (foot, rail) in [(portal[0], &rails[0]), (portal[3], &rails[1])] {
                let f = world(0, &foot);
                assert!(
                    f.z.abs() < 1e-12 && (f.y - rail[0].y).abs() < 1e-12,
                    "{f:?}"
                );
                assert!(f.x > rail[0].x && f.x < rail[1].x, "{f:?}");
            }
            // The carriage sits on the beam, between the legs.
            let carriage = frames[1].world_from_joint.p;
            let (b0, b1) = (world(0, &portal[1]), world(0, &portal[2]));
            let along = (carriage - b0).dot(&(b1 - b0)) / (b1 - b0).norm_squared();
            assert!((b0 + along * (b1 - b0) - carriage).norm() < 1e-12);
            assert!(along > 0.0 && along < 1.0, "{along}");
            // The ram runs from the housing's top up through the carriage.
            let (r0, r1) = (
                world(2, &shapes[2].strips[0][0]),
                world(2, &shapes[2].strips[0][1]),
            );
            assert!((r0 - fk.p - WRIST_STUB * Vector3::z()).norm() < 1e-12);
            assert!((r1 - r0).cross(&(carriage - r0)).norm() < 1e-12);
            assert!(r1.z > carriage.z + 0.1, "{r1:?}");
            // The housing points up from the wrist; the tool along the wrist's x.
            let up = world(3, &shapes[3].strips[0][1]) - fk.p;
            assert!((up - WRIST_STUB * Vector3::z()).norm() < 1e-12);
            let tool = world(4, &shapes[4].strips[0][1]) - fk.p;
            assert!((tool - TOOL_LEN * (fk.r * Vector3::x())).norm() < 1e-12);
            for (j, s) in shapes.iter().enumerate() {
                let a = frames[j].world_from_joint.r * s.joint_axis;
                assert!(
                    (a - frames[j].axis_world).norm() < 1e-12,
                    "joint {j}: {a:?} vs {:?}",
                    frames[j].axis_world
                );
            }
            let poses = link_poses(&m.into(), &q);
            assert!((poses[4].p - fk.p).norm() < 1e-12);
            assert!(so3::distance(&poses[4].r, &fk.r) < 1e-12);
        }
    }

    /// A URDF chain's drawn links join its joints and end at its tip: each link's segment
    /// end, placed by its joint's pose, is the next joint's origin (the tip for the last).
    #[test]
    fn chain_links_join_the_joints_and_end_at_the_tip() {
        let text = include_str!("../../assets/robots/so100/so100.urdf");
        let chain = crate::robot::urdf::chain_from_urdf(text, &Default::default()).unwrap();
        let model: RobotModel = crate::robot::UrdfArm::new(chain, "so100").into();
        let shapes = model_link_shapes(&model);
        for q in [
            model.home(),
            model.home() + crate::robot::Joints::from([0.3, -0.2, 0.4, -0.5, 1.0]),
        ] {
            let poses = link_poses(&model, &q);
            let frames = model.joint_frames(&q).unwrap();
            for j in 0..N_JOINTS {
                let end = poses[j].p + poses[j].r * shapes[j].strips[0][1];
                let want = match frames.get(j + 1) {
                    Some(f) => f.world_from_joint.p,
                    None => model.fk(&q).unwrap().p,
                };
                assert!((end - want).norm() < 1e-12, "link {j}");
                let a = poses[j].r * shapes[j].joint_axis;
                assert!((a - frames[j].axis_world).norm() < 1e-12);
            }
        }
    }

    /// Every sample of γ lies on the curve R_m exp(θκ) (R_mᵀ exp(p) turns about κ), the
    /// points added on the boundary within one sampling step of it (2π/120 rad), all
    /// within the ball; and γ⊥ runs from log R_s to log R⊥.
    #[test]
    fn ball_curves_stay_on_their_curves() {
        let r_m = so3::exp(&Vector3::new(1.2, 1.6, 0.0));
        let r_s = so3::exp(&Vector3::new(-0.3, 0.4, 0.9));
        let k = so3::axis_from("k", [1.0, 0.0, 0.0]).unwrap();
        let c = ball_curves(&r_m, &r_s, &k, &FopOptions::default(), None);
        assert!(c.gamma.pieces.len() >= 2, "this γ crosses the boundary");
        for p in c.gamma.pieces.iter().flatten() {
            assert!(p.norm() <= PI + 1e-9);
            // R_mᵀ exp(p) is a rotation about κ: its log is parallel to κ.
            let w = so3::log(&so3::between(&r_m, &so3::exp(p)));
            let off = w.cross(&k).norm();
            let added = (p.norm() - PI).abs() < 1e-12;
            assert!(
                off < if added { 2.0 * PI / 120.0 } else { 1e-9 },
                "{p:?}: {off}"
            );
        }
        let perp = &c.perpendicular.pieces;
        let first = perp[0][0];
        let last = *perp.last().unwrap().last().unwrap();
        let fop = fop::fop_twist(&r_m, &r_s, &k, &FopOptions::default(), None);
        assert!(so3::distance(&so3::exp(&first), &r_s) < 1e-12);
        assert!(so3::distance(&so3::exp(&last), &fop.r_perp) < 1e-9);
    }

    #[test]
    fn quaternion_order_is_xyzw_with_its_sign() {
        let r = Rot::new_unchecked(nalgebra::Quaternion::new(-0.5, 0.5, -0.5, 0.5));
        assert_eq!(f32xyzw(&r), [0.5, -0.5, 0.5, -0.5]);
        assert_eq!(f32x3(&Vector3::new(1.0, -2.0, 0.5)), [1.0, -2.0, 0.5]);
    }
}
