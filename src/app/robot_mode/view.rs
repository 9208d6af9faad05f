//! The robot view: the simulated Teleop-Man drawn from its kinematics (paper Section V,
//! Fig. 3; the chain of `robot`'s module docs), with the wrist frame R_s, κ at the wrist
//! (eq 27, drawn as R_s κ in the world), the master after eq 30 as a ghost frame and R_sd
//! as a second (dashed) ghost, a floor grid and the base frame.
//!
//! Side by side, the other lanes' slaves are overlaid as dimmer ghost arms in their
//! method's colour (one view, so the arms can be compared in place).
//!
//! Joints turn amber within [`LIMIT_WARN`] of a limit and red within [`LIMIT_HIT`], with
//! a label saying which joint and how far.

use eframe::egui::Color32;
use nalgebra::Vector3;

use crate::app::render::palette::{
    AXIS_COLORS, Emphasis, JOINT, JOINT_LIMIT_HIT, Layer, WARN, method_color, mix,
};
use crate::app::render::scene::{MarkerStyle, Scene3d};
use crate::geometry::Rot;
use crate::robot::{Joints, N_JOINTS, RobotModel, TeleopMan};
use crate::session::driver::Sim;

/// Margin to a joint limit (rad) below which a joint is drawn amber.
pub const LIMIT_WARN: f64 = 0.25;
/// Margin (rad) below which it is drawn red.
pub const LIMIT_HIT: f64 = 0.02;
/// Length of the wrist and ghost triads, m.
pub const TRIAD_LEN: f64 = 0.16;
/// Height of the drawn wrist-yaw housing above the wrist centre, m.
const WRIST_STUB: f64 = 0.05;

/// Default orbit distance of the robot camera, m.
pub const CAM_DISTANCE: f32 = 1.35;
/// Point the robot camera looks at (between base and the home wrist).
pub const CAM_TARGET: [f32; 3] = [0.32, 0.0, 0.3];
/// Length of the drawn tool (along the wrist x axis), m.
const TOOL_LEN: f64 = 0.11;

/// Where the arm is drawn, from the chain's joint frames ([`TeleopMan::joint_frames`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmGeometry {
    /// Base (joint 1 at the floor), shoulder (joints 2), elbow (joint 3), wrist centre
    /// (joints 4 and 5).
    pub points: [Vector3<f64>; 4],
    /// Where each joint is drawn.
    pub joint_pos: [Vector3<f64>; N_JOINTS],
    /// The direction each joint's axle is drawn along, world frame (unit; the joint
    /// axis up to its sign).
    pub joint_axis: [Vector3<f64>; N_JOINTS],
    /// The wrist orientation (the last joint frame, = `TeleopMan::fk`).
    pub world_from_wrist: Rot,
}

impl ArmGeometry {
    /// The geometry at `q`.
    pub fn new(model: &TeleopMan, q: &Joints) -> Self {
        let frames = model.joint_frames(q);
        let origin = |j: usize| frames[j].world_from_joint.p;
        let (base, shoulder, elbow, wrist) = (origin(0), origin(1), origin(2), origin(4));
        Self {
            points: [base, shoulder, elbow, wrist],
            // Joint 1 halfway up the pedestal and joint 4 on the yaw housing, so that the
            // joints on one axis or at one point stay apart on screen.
            joint_pos: [
                base + 0.5 * (shoulder - base),
                shoulder,
                elbow,
                wrist + WRIST_STUB * Vector3::z(),
                wrist,
            ],
            // The shoulder and elbow axles are drawn from their link's −y end to its +y
            // end (against the joint axis), the others along it: the pixels of a segment
            // depend on the order of its ends, and the snapshots fix that order.
            joint_axis: [
                frames[0].axis_world,
                -frames[1].axis_world,
                -frames[2].axis_world,
                frames[3].axis_world,
                frames[4].axis_world,
            ],
            world_from_wrist: frames[N_JOINTS - 1].world_from_joint.r,
        }
    }
}

pub(super) fn triad(
    s: &mut Scene3d,
    p: &Vector3<f64>,
    r: &Rot,
    len: f64,
    width: f32,
    dashed: bool,
    dim: Option<Color32>,
) {
    let m = r.to_rotation_matrix();
    for (i, c) in AXIS_COLORS.iter().enumerate() {
        let tip = p + m.matrix().column(i) * len;
        let col = dim.map_or(*c, |bg| mix(*c, bg, 0.45));
        if dashed {
            s.dashed(&[*p, tip], col, width, 0.012);
        } else {
            s.segment(p, &tip, col, width);
        }
    }
}

pub(super) fn floor_grid(s: &mut Scene3d, e: &Emphasis) {
    let c = mix(Layer::Ball.color(), e.background, 0.78);
    let (lo, hi, step): (f64, f64, f64) = (-0.8, 1.0, 0.1);
    let n = ((hi - lo) / step).round() as i32;
    for i in 0..=n {
        let v = lo + i as f64 * step;
        let w = if v.abs() < 1e-9 { 1.6 } else { 1.0 };
        s.segment(&Vector3::new(v, lo, 0.0), &Vector3::new(v, hi, 0.0), c, w);
        s.segment(&Vector3::new(lo, v, 0.0), &Vector3::new(hi, v, 0.0), c, w);
    }
}

/// One arm. `ghost` = another lane: thinner, dimmer, no joints or limit labels, and
/// no link drawn where it coincides with the selected arm's (`over`): only where the
/// arms part does a ghost show.
fn arm(
    s: &mut Scene3d,
    model: &TeleopMan,
    q: &Joints,
    color: Color32,
    ghost: bool,
    over: Option<&ArmGeometry>,
    e: &Emphasis,
) {
    let g = ArmGeometry::new(model, q);
    let col = if ghost {
        mix(color, e.background, 0.35)
    } else {
        color
    };
    let w = if ghost { 4.0 } else { 9.0 };
    for k in 0..3 {
        let same = over.is_some_and(|o| {
            (o.points[k] - g.points[k]).norm() < 1e-4
                && (o.points[k + 1] - g.points[k + 1]).norm() < 1e-4
        });
        if !same {
            s.segment(&g.points[k], &g.points[k + 1], col, w);
        }
    }
    s.segment(
        &g.points[3],
        &(g.points[3] + WRIST_STUB * Vector3::z()),
        col,
        w * 0.7,
    );
    // A tool along the wrist x axis with a fork across y, so that the wrist's
    // orientation (q4, q5) shows on every arm, ghosts included.
    let r = g.world_from_wrist;
    let (x, y) = (r * Vector3::x(), r * Vector3::y());
    let tip = g.points[3] + TOOL_LEN * x;
    s.segment(&g.points[3], &tip, col, w * 0.6);
    s.polyline(
        &[
            tip + 0.03 * x + 0.025 * y,
            tip + 0.025 * y,
            tip - 0.025 * y,
            tip + 0.03 * x - 0.025 * y,
        ],
        col,
        w * 0.45,
    );
    if ghost {
        return;
    }
    for j in 0..N_JOINTS {
        let margin = (q[j] - model.q_min[j]).min(model.q_max[j] - q[j]);
        let jc = if margin <= LIMIT_HIT {
            JOINT_LIMIT_HIT
        } else if margin <= LIMIT_WARN {
            WARN
        } else {
            JOINT
        };
        let p = g.joint_pos[j];
        let a = g.joint_axis[j];
        let half = if j == 0 { 0.09 } else { 0.06 };
        s.segment(&(p - half * a), &(p + half * a), jc, 4.0);
        s.marker(&p, jc, 6.5, MarkerStyle::Disc);
        if margin <= LIMIT_WARN {
            let which = if q[j] - model.q_min[j] < model.q_max[j] - q[j] {
                "min"
            } else {
                "max"
            };
            // Offset clear of the gizmo, which sits on the wrist when tracking.
            s.label_at(
                &p,
                format!("q{} {:.2} rad from {which}", j + 1, margin.max(0.0)),
                jc,
                [-120.0, -56.0],
            );
        }
    }
}

/// Build the robot view's scene from the simulation's current state.
pub fn build(sim: &Sim, e: &Emphasis) -> Scene3d {
    let mut s = Scene3d::new();
    let model = &sim.config().model;
    floor_grid(&mut s, e);
    // Base frame and pedestal.
    triad(
        &mut s,
        &Vector3::zeros(),
        &Rot::identity(),
        0.18,
        2.5,
        false,
        None,
    );
    s.label(&Vector3::new(0.0, 0.0, -0.02), "base", Layer::Ball.color());
    s.circle(
        &Vector3::zeros(),
        &Vector3::x(),
        &Vector3::y(),
        0.07,
        JOINT,
        2.0,
    );
    let lanes = sim.session().lanes();
    let sel = sim.selected().min(lanes.len().saturating_sub(1));
    for (i, l) in lanes.iter().enumerate() {
        if i != sel {
            match model {
                RobotModel::TeleopMan(tm) => {
                    let over = lanes.get(sel).map(|x| ArmGeometry::new(tm, &x.joints()));
                    arm(
                        &mut s,
                        tm,
                        &l.joints(),
                        method_color(l.method()),
                        true,
                        over.as_ref(),
                        e,
                    );
                }
                _ => chain_arm(
                    &mut s,
                    model,
                    &l.joints(),
                    method_color(l.method()),
                    true,
                    e,
                ),
            }
            let pose = l.pose();
            let tip = pose.p + pose.r * Vector3::x() * (TOOL_LEN + 0.03);
            s.label(
                &tip,
                l.method().name(),
                mix(method_color(l.method()), e.background, 0.2),
            );
        }
    }
    let Some(lane) = lanes.get(sel) else {
        return s;
    };
    match model {
        RobotModel::TeleopMan(tm) => arm(
            &mut s,
            tm,
            &lane.joints(),
            method_color(lane.method()),
            false,
            None,
            e,
        ),
        _ => chain_arm(
            &mut s,
            model,
            &lane.joints(),
            method_color(lane.method()),
            false,
            e,
        ),
    }
    let pose = lane.pose();
    // Wrist frame R_s and κ at the wrist.
    triad(&mut s, &pose.p, &pose.r, TRIAD_LEN, 3.5, false, None);
    s.marker(&pose.p, e.color(Layer::Slave), 5.0, MarkerStyle::Disc);
    s.label(
        &(pose.p + pose.r * Vector3::z() * TRIAD_LEN),
        "R_s",
        e.color(Layer::Slave),
    );
    let kappa = match lane.last() {
        Some(r) => r.kappa,
        None => match sim.session().config().kappa {
            crate::session::KappaMode::FromJoints => model
                .kappa(&lane.joints())
                .unwrap_or_else(|_| crate::geometry::Axis::new_unchecked(Vector3::x())),
            crate::session::KappaMode::Fixed(k) => k,
        },
    };
    let kw = pose.r * kappa.into_inner();
    let kc = e.color(Layer::Curve);
    s.arrow(
        &(pose.p - 0.06 * kw),
        &(pose.p + 0.2 * kw),
        kc,
        e.width(Layer::Curve, 3.0),
        0.035,
    );
    s.label(&(pose.p + 0.2 * kw), "κ", kc);
    // Ghosts: the master after eq 30, and R_sd (dashed).
    let (p_m, r_m) = sim.master_world();
    s.set_overlay(true);
    triad(
        &mut s,
        &p_m,
        &r_m,
        TRIAD_LEN * 1.25,
        2.0,
        false,
        Some(e.background),
    );
    s.marker(&p_m, e.color(Layer::Master), 7.0, MarkerStyle::Ring);
    s.label_at(&p_m, "R_m (master)", e.color(Layer::Master), [8.0, 18.0]);
    if let Some(r) = lane.last() {
        triad(&mut s, &r.p_sd, &r.r_sd, TRIAD_LEN * 1.1, 2.5, true, None);
        let tip = r.p_sd + r.r_sd * Vector3::x() * TRIAD_LEN * 1.1;
        s.marker(&tip, e.color(Layer::Desired), 4.0, MarkerStyle::Disc);
        s.label(&tip, "R_sd", e.color(Layer::Desired));
    }
    s.set_overlay(false);
    s
}

/// Any five-joint arm drawn from its kinematics alone: links from joint origin to joint
/// origin to the controlled frame, each joint an axle along its axis with the same limit
/// colours and labels as the Teleop-Man's.
fn chain_arm(
    s: &mut Scene3d,
    model: &RobotModel,
    q: &Joints,
    color: Color32,
    ghost: bool,
    e: &Emphasis,
) {
    let (Ok(frames), Ok(tip)) = (model.joint_frames(q), model.fk(q)) else {
        return;
    };
    let col = if ghost {
        mix(color, e.background, 0.35)
    } else {
        color
    };
    let w = if ghost { 4.0 } else { 9.0 };
    let mut pts: Vec<Vector3<f64>> = vec![Vector3::zeros()];
    pts.extend(frames.iter().map(|f| f.world_from_joint.p));
    pts.push(tip.p);
    s.polyline(&pts, col, w);
    if ghost {
        return;
    }
    let margins = model.limit_margin(q);
    let (names, q_min) = (model.joint_names(), model.q_min());
    for (j, f) in frames.iter().enumerate() {
        let margin = margins[j];
        let jc = if margin <= LIMIT_HIT {
            JOINT_LIMIT_HIT
        } else if margin <= LIMIT_WARN {
            WARN
        } else {
            JOINT
        };
        let p = f.world_from_joint.p;
        let a = f.axis_world;
        s.segment(&(p - 0.04 * a), &(p + 0.04 * a), jc, 4.0);
        s.marker(&p, jc, 6.5, MarkerStyle::Disc);
        if margin <= LIMIT_WARN {
            let which = if (q[j] - q_min[j]).abs() <= margin {
                "min"
            } else {
                "max"
            };
            s.label_at(
                &p,
                format!("{} {:.2} from {which}", names[j], margin.max(0.0)),
                jc,
                [-120.0, -56.0],
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometry_ends_at_the_forward_kinematics() {
        let m = TeleopMan::default();
        for q in [
            TeleopMan::HOME,
            Joints::from([0.7, -0.3, -2.0, 1.1, -0.4]),
            Joints::from([-2.5, 1.4, -0.2, -2.0, 1.9]),
        ] {
            let g = ArmGeometry::new(&m, &q);
            let fk = m.fk(&q);
            assert!((g.points[3] - fk.p).norm() < 1e-14);
            // Joint 5's axis is the wrist's −y (module docs of `robot`).
            let y = fk.r * Vector3::y();
            assert!((g.joint_axis[4] + y).norm() < 1e-14);
            // Joints 2 and 3 turn about the normal of the arm plane.
            let arm = g.points[3] - g.points[1];
            assert!(arm.dot(&g.joint_axis[1]).abs() < 1e-14);
        }
    }
}
