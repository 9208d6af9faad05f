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
use crate::robot::{JointKind, Joints, N_JOINTS, RobotModel, TeleopMan};
use crate::session::driver::Sim;

/// Margin to a revolute joint's limit (rad) below which it is drawn amber.
pub const LIMIT_WARN: f64 = 0.25;
/// Margin (rad) below which it is drawn red.
pub const LIMIT_HIT: f64 = 0.02;
/// Margin to a slide's limit (m) below which it is drawn amber.
pub const LIMIT_WARN_M: f64 = 0.05;
/// Margin (m) below which it is drawn red.
pub const LIMIT_HIT_M: f64 = 0.005;
/// The (warn, hit) margins of a joint of this kind and their unit: metres for a slide,
/// radians for a turning joint.
pub fn limit_thresholds(kind: JointKind) -> (f64, f64, &'static str) {
    match kind {
        JointKind::Prismatic => (LIMIT_WARN_M, LIMIT_HIT_M, "m"),
        _ => (LIMIT_WARN, LIMIT_HIT, "rad"),
    }
}

/// Length of the wrist and ghost triads, m.
pub const TRIAD_LEN: f64 = 0.16;
/// Height of the drawn wrist-yaw housing above the wrist centre, m.
const WRIST_STUB: f64 = 0.05;
/// Length of the drawn ram above the wrist centre, m (above the beam at every q3).
const RAM_LEN: f64 = 0.95;
/// Half the side of the drawn carriage, m.
const CARRIAGE_HALF: f64 = 0.05;

/// Default orbit distance of the robot camera, m.
pub const CAM_DISTANCE: f32 = 2.5;
/// Point the robot camera looks at (the middle of the gantry, a little below the beam).
pub const CAM_TARGET: [f32; 3] = [0.5, 0.0, 0.45];
/// Length of the drawn tool (along the wrist x axis), m.
const TOOL_LEN: f64 = 0.11;

/// Where the gantry is drawn, from the chain's joint frames ([`TeleopMan::joint_frames`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmGeometry {
    /// The portal as a polyline: its −y foot on the floor, the beam's −y and +y ends, its
    /// +y foot.
    pub portal: [Vector3<f64>; 4],
    /// The carriage's centre, on the beam (joint 2's frame).
    pub carriage: Vector3<f64>,
    /// The ram: its top (above the beam), its lower end on the wrist-yaw housing.
    pub ram: [Vector3<f64>; 2],
    /// The wrist centre (joints 4 and 5).
    pub wrist: Vector3<f64>,
    /// Where each joint is drawn.
    pub joint_pos: [Vector3<f64>; N_JOINTS],
    /// The direction each joint's axle is drawn along, world frame (unit: the axis a
    /// revolute joint turns about, the direction a slide moves in).
    pub joint_axis: [Vector3<f64>; N_JOINTS],
    /// The wrist orientation (the last joint frame, = `TeleopMan::fk`).
    pub world_from_wrist: Rot,
}

impl ArmGeometry {
    /// The geometry at `q`.
    pub fn new(model: &TeleopMan, q: &Joints) -> Self {
        let frames = model.joint_frames(q);
        let origin = |j: usize| frames[j].world_from_joint.p;
        let (beam, carriage, wrist) = (origin(0), origin(1), origin(4));
        let (y, z) = (Vector3::y(), Vector3::z());
        let (w, h) = (model.half_span, model.beam_height);
        let foot = beam - w * y - h * z;
        Self {
            portal: [foot, beam - w * y, beam + w * y, beam + w * y - h * z],
            carriage,
            ram: [wrist + RAM_LEN * z, wrist + WRIST_STUB * z],
            wrist,
            // Joint 1 at the −y foot (where the portal runs on its rail), joint 3 on the
            // ram just under the carriage and joint 4 on the yaw housing, so that the
            // joints at one point stay apart on screen.
            joint_pos: [
                foot,
                carriage,
                carriage - 0.1 * z,
                wrist + WRIST_STUB * z,
                wrist,
            ],
            joint_axis: frames.map(|f| f.axis_world),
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
    let near = |a: &[Vector3<f64>], b: &[Vector3<f64>]| {
        a.iter().zip(b).all(|(p, q)| (p - q).norm() < 1e-4)
    };
    if !over.is_some_and(|o| near(&o.portal, &g.portal)) {
        s.polyline(&g.portal, col, w);
    }
    if !over.is_some_and(|o| near(&[o.carriage], &[g.carriage])) {
        let (x, y) = (CARRIAGE_HALF * Vector3::x(), CARRIAGE_HALF * Vector3::y());
        let c = g.carriage;
        s.polyline(
            &[c - x - y, c + x - y, c + x + y, c - x + y, c - x - y],
            col,
            w * 0.6,
        );
    }
    if !over.is_some_and(|o| near(&o.ram, &g.ram)) {
        s.segment(&g.ram[0], &g.ram[1], col, w * 0.8);
    }
    s.segment(&g.wrist, &g.ram[1], col, w * 0.7);
    // A tool along the wrist x axis with a fork across y, so that the wrist's
    // orientation (q4, q5) shows on every arm, ghosts included.
    let r = g.world_from_wrist;
    let (x, y) = (r * Vector3::x(), r * Vector3::y());
    let tip = g.wrist + TOOL_LEN * x;
    s.segment(&g.wrist, &tip, col, w * 0.6);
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
        let (lo, hi) = (model.q_min[j], model.q_max[j]);
        let name = format!("q{}", j + 1);
        let (jc, label) = joint_limit(&name, TeleopMan::JOINT_KINDS[j], q[j], lo, hi);
        let p = g.joint_pos[j];
        let a = g.joint_axis[j];
        let half = if j == 0 { 0.09 } else { 0.06 };
        s.segment(&(p - half * a), &(p + half * a), jc, 4.0);
        s.marker(&p, jc, 6.5, MarkerStyle::Disc);
        limit_label(s, &p, jc, label);
    }
}

/// A joint's colour by its margin to the nearer limit (within [`limit_thresholds`]:
/// amber near, red at it, else [`JOINT`]) and, when near, its label: which joint, how far
/// and from which end.
pub(super) fn joint_limit(
    name: &str,
    kind: JointKind,
    q: f64,
    lo: f64,
    hi: f64,
) -> (Color32, Option<String>) {
    let margin = (q - lo).min(hi - q);
    let (warn, hit, unit) = limit_thresholds(kind);
    let color = if margin <= hit {
        JOINT_LIMIT_HIT
    } else if margin <= warn {
        WARN
    } else {
        JOINT
    };
    let which = if q - lo < hi - q { "min" } else { "max" };
    let label =
        (margin <= warn).then(|| format!("{name} {:.2} {unit} from {which}", margin.max(0.0)));
    (color, label)
}

/// A joint's limit label ([`joint_limit`]) at `p`, offset clear of the gizmo, which sits
/// on the wrist when tracking.
pub(super) fn limit_label(
    s: &mut Scene3d,
    p: &Vector3<f64>,
    color: Color32,
    label: Option<String>,
) {
    if let Some(text) = label {
        s.label_at(p, text, color, [-120.0, -56.0]);
    }
}

/// The ghosts of a lane: the master after eq 30 (a faint triad and a ring) and R_sd (a
/// dashed triad), `len` the triads' length.
pub(super) fn ghosts(
    s: &mut Scene3d,
    sim: &Sim,
    last: Option<&crate::session::StepRecord>,
    e: &Emphasis,
    len: f64,
) {
    let (p_m, r_m) = sim.master_world();
    triad(s, &p_m, &r_m, len * 1.25, 2.0, false, Some(e.background));
    s.marker(&p_m, e.color(Layer::Master), 7.0, MarkerStyle::Ring);
    s.label_at(&p_m, "R_m (master)", e.color(Layer::Master), [8.0, 18.0]);
    if let Some(r) = last {
        triad(s, &r.p_sd, &r.r_sd, len * 1.1, 2.5, true, None);
        let tip = r.p_sd + r.r_sd * Vector3::x() * len * 1.1;
        s.marker(&tip, e.color(Layer::Desired), 4.0, MarkerStyle::Disc);
        s.label(&tip, "R_sd", e.color(Layer::Desired));
    }
}

/// Build the robot view's scene from the simulation's current state.
pub fn build(sim: &Sim, e: &Emphasis) -> Scene3d {
    let mut s = Scene3d::new();
    let model = &sim.config().model;
    floor_grid(&mut s, e);
    // Base frame and the gantry's floor rails.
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
    if let Some(tm) = model.teleop_man() {
        let (x0, x1) = (tm.q_min[0] - 0.1, tm.q_max[0] + 0.1);
        for y in [-tm.half_span, tm.half_span] {
            s.segment(
                &Vector3::new(x0, y, 0.0),
                &Vector3::new(x1, y, 0.0),
                JOINT,
                3.0,
            );
        }
    }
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
    s.set_overlay(true);
    ghosts(&mut s, sim, lane.last(), e, TRIAD_LEN);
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
    let (names, kinds) = (model.joint_names(), model.joint_kinds());
    let (q_min, q_max) = (model.q_min(), model.q_max());
    for (j, f) in frames.iter().enumerate() {
        let (jc, label) = joint_limit(&names[j], kinds[j], q[j], q_min[j], q_max[j]);
        let p = f.world_from_joint.p;
        let a = f.axis_world;
        s.segment(&(p - 0.04 * a), &(p + 0.04 * a), jc, 4.0);
        s.marker(&p, jc, 6.5, MarkerStyle::Disc);
        limit_label(s, &p, jc, label);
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
            Joints::from([0.2, -0.3, 0.5, 1.1, -0.4]),
            Joints::from([0.9, 0.35, 0.06, -2.0, 1.9]),
        ] {
            let g = ArmGeometry::new(&m, &q);
            let fk = m.fk(&q);
            assert!((g.wrist - fk.p).norm() < 1e-14);
            // Joint 5's axis is the wrist's −y (module docs of `robot`).
            let y = fk.r * Vector3::y();
            assert!((g.joint_axis[4] + y).norm() < 1e-14);
            // The slides along the base axes; the portal's feet on the floor; the ram
            // vertical through the carriage, which is on the beam.
            for (j, a) in [Vector3::x(), Vector3::y(), Vector3::z()]
                .iter()
                .enumerate()
            {
                assert_eq!(g.joint_axis[j], *a);
            }
            assert!(g.portal[0].z.abs() < 1e-14 && g.portal[3].z.abs() < 1e-14);
            assert!((g.portal[1].z - g.carriage.z).abs() < 1e-14);
            assert!((g.ram[0].xy() - g.carriage.xy()).norm() < 1e-14);
            assert!(g.ram[0].z > g.carriage.z && g.ram[1].z < g.carriage.z);
        }
    }
}
