//! The robot view of a URDF arm: its visuals ([`crate::robot::visual`]) in their material
//! colours, placed at the lane's joints, with the same frames as the Teleop-Man's view
//! (base frame, wrist frame R_s, κ at the controlled frame, the master after eq 30 and
//! R_sd as ghosts, a floor grid). The other lanes' arms are drawn as skeletons (the link
//! origins joined, a tip triad) in their method's colour: a second solid arm would hide
//! the first.
//!
//! Each visual's triangles are built once in its link's frame ([`UrdfScene::new`]) and
//! moved by the link's pose every frame ([`Scene3d::mesh`]); a mesh that could not be
//! loaded is a wireframe box with a label saying which, and the scene's
//! [`UrdfScene::messages`] go to the app's banner.

use std::sync::Arc;

use eframe::egui::Color32;
use nalgebra::{Isometry3, Point3, Vector3};

use super::view::{TRIAD_LEN, floor_grid, triad};
use crate::app::render::camera::OrbitCamera;
use crate::app::render::palette::{Emphasis, Layer, WARN, method_color, mix};
use crate::app::render::scene::{MarkerStyle, Scene3d};
use crate::geometry::Rot;
use crate::robot::visual::{MeshFiles, Part, RobotVisuals, VisualWarning, link_poses};
use crate::robot::{Joints, N_JOINTS, RobotModel, UrdfArm};
use crate::session::driver::Sim;

/// A URDF arm ready to draw: its chain and limits, its visuals, and every visual as
/// triangles in its link's frame.
#[derive(Debug, Clone)]
pub struct UrdfScene {
    /// The arm (the model the simulation drives).
    pub arm: Arc<UrdfArm>,
    /// The links' visuals and how to place them.
    pub visuals: RobotVisuals,
    /// Each visual ready to draw.
    pub parts: Vec<Part>,
    /// What was wrong but did not stop the drawing (the visuals' and the meshes').
    pub warnings: Vec<VisualWarning>,
}

impl UrdfScene {
    /// The scene of `arm` with `visuals`, meshes decoded from `files`.
    pub fn new(arm: Arc<UrdfArm>, visuals: RobotVisuals, files: &MeshFiles) -> Self {
        let (parts, mesh_warnings) = visuals.parts(files);
        let mut warnings = visuals.warnings.clone();
        warnings.extend(mesh_warnings);
        Self {
            arm,
            visuals,
            parts,
            warnings,
        }
    }

    /// The arm as the simulation's model.
    pub fn model(&self) -> RobotModel {
        RobotModel::Urdf(self.arm.clone())
    }

    /// Triangles drawn per frame for one arm.
    pub fn triangles(&self) -> usize {
        self.parts
            .iter()
            .map(|p| match p {
                Part::Solid { triangles, .. } => triangles.len(),
                Part::Placeholder { .. } => 0,
            })
            .sum()
    }

    /// Placeholders drawn (meshes that could not be drawn).
    pub fn placeholders(&self) -> usize {
        self.parts
            .iter()
            .filter(|p| matches!(p, Part::Placeholder { .. }))
            .count()
    }

    /// The lines for the app's banner: one per warning, naming the URDF.
    pub fn messages(&self) -> Vec<String> {
        self.warnings
            .iter()
            .map(|w| format!("URDF {}: {w}", self.arm.source))
            .collect()
    }

    /// A camera that frames the arm at its home: aimed at the middle of its link origins,
    /// back far enough to see the whole span.
    pub fn camera(&self) -> OrbitCamera {
        let poses = link_poses(&self.arm.chain, &self.visuals, &self.arm.home).unwrap_or_default();
        let (mut lo, mut hi) = (Vector3::repeat(0.0f64), Vector3::repeat(0.0f64));
        for p in &poses {
            lo = lo.inf(&p.translation.vector);
            hi = hi.sup(&p.translation.vector);
        }
        let mid = 0.5 * (lo + hi);
        let span = (hi - lo).norm().max(0.1);
        let mut c = OrbitCamera::new((2.2 * span) as f32);
        c.target = [mid.x as f32, mid.y as f32, mid.z as f32];
        c.yaw = -0.75;
        c.pitch = 0.42;
        c
    }
}

/// The 12 edges of a cube of half-edge `h` placed by `t`.
fn cube_edges(t: &Isometry3<f64>, h: f64) -> [[Vector3<f64>; 2]; 12] {
    let c = |i: usize| {
        let s = |b: usize| if i >> b & 1 == 1 { h } else { -h };
        (t * Point3::new(s(0), s(1), s(2))).coords
    };
    let mut out = [[Vector3::zeros(); 2]; 12];
    let mut k = 0;
    for i in 0..8usize {
        for b in 0..3 {
            let j = i | (1 << b);
            if j != i {
                out[k] = [c(i), c(j)];
                k += 1;
            }
        }
    }
    out
}

fn color32(c: [f32; 4]) -> Color32 {
    let u = |x: f32| (x * 255.0).round() as u8;
    Color32::from_rgba_unmultiplied(u(c[0]), u(c[1]), u(c[2]), u(c[3]))
}

/// The arm's visuals at `q`: solids in their material colours, placeholders as wireframe
/// boxes labelled with what is missing. Nothing is drawn for joints the chain refuses
/// (non-finite q).
pub fn draw_arm(s: &mut Scene3d, u: &UrdfScene, q: &Joints) {
    let Ok(poses) = link_poses(&u.arm.chain, &u.visuals, q) else {
        return;
    };
    for part in &u.parts {
        let pose = &poses[part.link()];
        match part {
            Part::Solid {
                triangles, color, ..
            } => s.mesh(
                pose,
                &triangles.positions,
                &triangles.normals,
                color32(color.0),
            ),
            Part::Placeholder {
                link_from_box,
                half,
                reason,
                ..
            } => {
                let t = pose * link_from_box;
                for [a, b] in cube_edges(&t, *half) {
                    s.segment(&a, &b, WARN, 2.0);
                }
                let short = reason.split(": ").last().unwrap_or(reason);
                s.label_at(
                    &t.translation.vector,
                    format!("⚠ {}: {short}", u.visuals.links[part.link()].name),
                    WARN,
                    [8.0, 4.0],
                );
            }
        }
    }
}

/// A lane's arm as a skeleton: the link origins from the base joined, and a tip triad.
fn skeleton(s: &mut Scene3d, u: &UrdfScene, q: &Joints, color: Color32) {
    let Ok(frames) = u.arm.chain.joint_frames(q) else {
        return;
    };
    let mut pts = vec![Vector3::zeros()];
    pts.extend(frames.iter().map(|f| f.world_from_joint.p));
    if let Ok(tip) = u.arm.chain.fk(q) {
        pts.push(tip.p);
    }
    s.polyline(&pts, color, 3.0);
}

/// Markers and labels for the joints near a limit (amber and red by
/// [`super::view::limit_thresholds`]), on top of the meshes.
fn limit_marks(s: &mut Scene3d, u: &UrdfScene, q: &Joints) {
    let Ok(frames) = u.arm.chain.joint_frames(q) else {
        return;
    };
    s.set_overlay(true);
    for (j, f) in frames.iter().enumerate().take(N_JOINTS) {
        let joint = &u.arm.chain.joints[j];
        let (lo, hi) = joint.limits;
        let (jc, label) = super::view::joint_limit(&joint.name, joint.kind, q[j], lo, hi);
        // Only the joints near a limit are marked over the meshes.
        if label.is_some() {
            let p = f.world_from_joint.p;
            s.marker(&p, jc, 6.5, MarkerStyle::Disc);
            super::view::limit_label(s, &p, jc, label);
        }
    }
    s.set_overlay(false);
}

fn base(s: &mut Scene3d, e: &Emphasis, len: f64) {
    floor_grid(s, e);
    triad(
        s,
        &Vector3::zeros(),
        &Rot::identity(),
        len,
        2.5,
        false,
        None,
    );
    s.label(&Vector3::new(0.0, 0.0, -0.02), "base", Layer::Ball.color());
}

/// The robot view's scene of a simulation whose model is `u`'s arm: the selected lane's
/// arm with its frames, the others as skeletons, the master and R_sd ghosts.
pub fn build(sim: &Sim, u: &UrdfScene, e: &Emphasis) -> Scene3d {
    let mut s = Scene3d::new();
    // Frames scaled to the arm (the SO-100 is a third of the Teleop-Man's size).
    let len = (TRIAD_LEN
        * u.arm
            .chain
            .fk(&u.arm.home)
            .map_or(1.0, |p| p.p.norm() / 0.6))
    .clamp(0.03, TRIAD_LEN);
    base(&mut s, e, len);
    let lanes = sim.session().lanes();
    let sel = sim.selected().min(lanes.len().saturating_sub(1));
    for (i, l) in lanes.iter().enumerate() {
        if i == sel {
            continue;
        }
        let c = mix(method_color(l.method()), e.background, 0.25);
        skeleton(&mut s, u, &l.joints(), c);
        let pose = l.pose();
        triad(
            &mut s,
            &pose.p,
            &pose.r,
            len * 0.6,
            2.0,
            false,
            Some(e.background),
        );
        s.label(&pose.p, l.method().name(), c);
    }
    let Some(lane) = lanes.get(sel) else {
        return s;
    };
    let q = lane.joints();
    draw_arm(&mut s, u, &q);
    limit_marks(&mut s, u, &q);
    let pose = lane.pose();
    s.set_overlay(true);
    triad(&mut s, &pose.p, &pose.r, len, 3.5, false, None);
    s.marker(&pose.p, e.color(Layer::Slave), 5.0, MarkerStyle::Disc);
    s.label(
        &(pose.p + pose.r * Vector3::z() * len),
        "R_s",
        e.color(Layer::Slave),
    );
    let kappa = match lane.last() {
        Some(r) => Some(r.kappa),
        None => match sim.session().config().kappa {
            crate::session::KappaMode::FromJoints => u.arm.chain.kappa(&q).ok(),
            crate::session::KappaMode::Fixed(k) => Some(k),
        },
    };
    if let Some(kappa) = kappa {
        let kw = pose.r * kappa.into_inner();
        let kc = e.color(Layer::Curve);
        s.arrow(
            &(pose.p - 0.4 * len * kw),
            &(pose.p + 1.3 * len * kw),
            kc,
            e.width(Layer::Curve, 3.0),
            0.22 * len,
        );
        s.label(&(pose.p + 1.3 * len * kw), "κ", kc);
    }
    super::view::ghosts(&mut s, sim, lane.last(), e, len);
    s.set_overlay(false);
    s
}
