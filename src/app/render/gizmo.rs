//! The transform gizmo of the frames view and the robot view: one drag helper (mouse or
//! touch), and the conversions between this app's types (nalgebra, the orbit camera) and
//! transform-gizmo-egui's (mint).

use eframe::egui;
use nalgebra::{Matrix4, Quaternion, Vector3};
use transform_gizmo_egui::math::Transform;
use transform_gizmo_egui::mint;
use transform_gizmo_egui::prelude::*;

use super::camera::OrbitCamera;
use crate::geometry::Rot;

/// Show `gizmo` at the pose (`p`, `r`) over `view` as `cam` sees it (global axes, the
/// given handles and looks); the pose it was dragged to this frame, if any.
pub fn drag(
    gizmo: &mut Gizmo,
    ui: &mut egui::Ui,
    view: egui::Rect,
    cam: &OrbitCamera,
    modes: EnumSet<GizmoMode>,
    visuals: GizmoVisuals,
    (p, r): (&Vector3<f64>, &Rot),
) -> Option<(Vector3<f64>, Rot)> {
    let aspect = view.width() / view.height().max(1.0);
    let mut visuals = visuals;
    if !ui.visuals().dark_mode {
        // The handles' colours are chosen for the dark views: turned as the scene is.
        let turn = |c: &mut _| {
            let [r, g, b, a] = Color32::to_srgba_unmultiplied(c);
            let d = super::palette::for_light(egui::Color32::from_rgba_unmultiplied(r, g, b, a))
                .to_srgba_unmultiplied();
            *c = Color32::from_rgba_unmultiplied(d[0], d[1], d[2], d[3]);
        };
        turn(&mut visuals.x_color);
        turn(&mut visuals.y_color);
        turn(&mut visuals.z_color);
        turn(&mut visuals.s_color);
    }
    gizmo.update_config(GizmoConfig {
        view_matrix: to_mint(cam.view_from_world()),
        projection_matrix: to_mint(cam.clip_from_view(aspect)),
        viewport: view,
        modes,
        orientation: GizmoOrientation::Global,
        visuals,
        ..Default::default()
    });
    let sub = ui.new_child(egui::UiBuilder::new().max_rect(view));
    if touch_press(&sub, view) {
        // A touch lands without hovering first: the press frame is the gizmo's only
        // chance to pick a handle, and its hover test (a widget under the pointer, hit
        // tested against the last frame) cannot have seen this position yet. Run that
        // frame's pick with the finger's position, then draw as usual.
        let pos = sub.input(|i| i.pointer.hover_pos()).unwrap_or_default();
        let _ = gizmo.update(
            GizmoInteraction {
                cursor_pos: (pos.x, pos.y),
                hovered: true,
                drag_started: true,
                dragging: true,
            },
            &[transform(p, r)],
        );
    }
    let (_, out) = gizmo.interact(&sub, &[transform(p, r)])?;
    out.first().and_then(pose)
}

/// True on the frame a finger comes down inside `view`, on top of everything else there.
fn touch_press(ui: &egui::Ui, view: egui::Rect) -> bool {
    ui.input(|i| i.any_touches() && i.pointer.button_pressed(egui::PointerButton::Primary))
        && ui.rect_contains_pointer(view)
}

/// A camera matrix in the gizmo's row-major f64 form.
pub fn to_mint(m: Matrix4<f32>) -> mint::RowMatrix4<f64> {
    let r = |i: usize| mint::Vector4 {
        x: m[(i, 0)] as f64,
        y: m[(i, 1)] as f64,
        z: m[(i, 2)] as f64,
        w: m[(i, 3)] as f64,
    };
    mint::RowMatrix4 {
        x: r(0),
        y: r(1),
        z: r(2),
        w: r(3),
    }
}

/// The gizmo's transform of a pose (unit scale).
pub fn transform(p: &Vector3<f64>, r: &Rot) -> Transform {
    let q = r.quaternion();
    Transform::from_scale_rotation_translation(
        mint::Vector3 {
            x: 1.0,
            y: 1.0,
            z: 1.0,
        },
        mint::Quaternion {
            v: mint::Vector3 {
                x: q.i,
                y: q.j,
                z: q.k,
            },
            s: q.w,
        },
        mint::Vector3 {
            x: p.x,
            y: p.y,
            z: p.z,
        },
    )
}

/// The pose a gizmo interaction produced, or `None` when its rotation is not a usable
/// quaternion (non-finite, or far from unit length: never feed that to the mapping).
pub fn pose(t: &Transform) -> Option<(Vector3<f64>, Rot)> {
    let q = Quaternion::new(t.rotation.s, t.rotation.v.x, t.rotation.v.y, t.rotation.v.z);
    let p = Vector3::new(t.translation.x, t.translation.y, t.translation.z);
    let finite = q.coords.iter().chain(p.iter()).all(|c| c.is_finite());
    (finite && q.norm() > 0.5).then(|| (p, Rot::from_quaternion(q)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_round_trips_and_refuses_garbage() {
        let r = crate::geometry::so3::exp(&Vector3::new(0.3, -1.2, 2.0));
        let p = Vector3::new(0.1, -0.2, 0.3);
        let (p2, r2) = pose(&transform(&p, &r)).unwrap();
        assert!((p2 - p).norm() < 1e-15);
        assert!(crate::geometry::so3::distance(&r2, &r) < 1e-12);
        let mut bad = transform(&p, &r);
        bad.rotation.s = f64::NAN;
        assert!(pose(&bad).is_none());
        let mut zero = transform(&p, &r);
        zero.rotation = mint::Quaternion {
            v: mint::Vector3 {
                x: 0.0,
                y: 0.0,
                z: 0.0,
            },
            s: 0.0,
        };
        assert!(pose(&zero).is_none());
    }
}
