//! A reusable orbit camera (z up): drag (or one finger) to rotate, scroll or pinch to
//! zoom, reset.
//!
//! Right-handed world, wgpu clip space (depth 0..1). Used by every 3D view.

use eframe::egui;
use nalgebra::{Matrix4, Point3, Vector3, Vector4};
use serde::{Deserialize, Serialize};

/// Orbit camera around a target point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OrbitCamera {
    /// Azimuth about +z, radians.
    pub yaw: f32,
    /// Elevation above the xy plane, radians.
    pub pitch: f32,
    /// Distance from the target.
    pub distance: f32,
    /// The point looked at.
    pub target: [f32; 3],
    /// Vertical field of view, radians.
    pub fov_y: f32,
}

impl OrbitCamera {
    /// A camera at `distance` looking at the origin from a three-quarter view.
    pub fn new(distance: f32) -> Self {
        Self {
            yaw: -0.45,
            pitch: 0.38,
            distance,
            target: [0.0; 3],
            fov_y: 35f32.to_radians(),
        }
    }

    /// The eye position.
    pub fn eye(&self) -> Point3<f32> {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        let t = Point3::from(self.target);
        t + self.distance * Vector3::new(cp * cy, cp * sy, sp)
    }

    /// world → view (right-handed look-at).
    pub fn view_from_world(&self) -> Matrix4<f32> {
        Matrix4::look_at_rh(&self.eye(), &Point3::from(self.target), &Vector3::z())
    }

    /// view → clip, wgpu depth range 0..1.
    pub fn clip_from_view(&self, aspect: f32) -> Matrix4<f32> {
        let near = 0.05 * self.distance;
        let far = 10.0 * self.distance;
        let f = 1.0 / (0.5 * self.fov_y).tan();
        let a = aspect.max(1e-3);
        Matrix4::new(
            f / a,
            0.0,
            0.0,
            0.0,
            0.0,
            f,
            0.0,
            0.0,
            0.0,
            0.0,
            far / (near - far),
            near * far / (near - far),
            0.0,
            0.0,
            -1.0,
            0.0,
        )
    }

    /// world → clip.
    pub fn clip_from_world(&self, aspect: f32) -> Matrix4<f32> {
        self.clip_from_view(aspect) * self.view_from_world()
    }

    /// Update from a drag/scroll/pinch response on the view's rect; returns `true` if
    /// moved. One finger orbits as the mouse does (the browser turns the first touch into
    /// the primary pointer); a pinch over the view zooms and, while two fingers are down,
    /// does not orbit (the first finger's pointer drag is part of the pinch). Ctrl+scroll
    /// and trackpad pinch zoom too (egui reports them as a zoom factor).
    pub fn handle(&mut self, ui: &egui::Ui, response: &egui::Response) -> bool {
        let mut moved = false;
        let touch = ui.input(|i| i.multi_touch());
        if touch.is_none()
            && (response.dragged_by(egui::PointerButton::Primary)
                || response.dragged_by(egui::PointerButton::Secondary))
        {
            let d = response.drag_delta();
            self.yaw -= d.x * 0.008;
            self.pitch = (self.pitch + d.y * 0.008).clamp(-1.55, 1.55);
            moved = d != egui::Vec2::ZERO;
        }
        let zoom = match touch {
            Some(t) if response.rect.contains(t.start_pos) => t.zoom_delta,
            Some(_) => 1.0,
            None if response.hovered() => ui.input(|i| i.zoom_delta()),
            None => 1.0,
        };
        if zoom.is_finite() && zoom > 0.0 && zoom != 1.0 {
            self.distance = (self.distance / zoom).clamp(1.0, 100.0);
            moved = true;
        }
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.distance = (self.distance * (-scroll * 0.002).exp()).clamp(1.0, 100.0);
                moved = true;
            }
        }
        moved
    }
}

/// Project a world point to screen coordinates inside `rect`; `None` behind the camera.
pub fn project(
    clip_from_world: &Matrix4<f32>,
    rect: egui::Rect,
    p: [f32; 3],
) -> Option<egui::Pos2> {
    let c = clip_from_world * Vector4::new(p[0], p[1], p[2], 1.0);
    if c.w <= 1e-6 {
        return None;
    }
    let x = c.x / c.w;
    let y = c.y / c.w;
    Some(egui::pos2(
        rect.center().x + x * 0.5 * rect.width(),
        rect.center().y - y * 0.5 * rect.height(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_projects_to_centre_and_depth_in_range() {
        let cam = OrbitCamera::new(10.0);
        let m = cam.clip_from_world(1.5);
        let rect = egui::Rect::from_min_size(egui::pos2(10.0, 20.0), egui::vec2(300.0, 200.0));
        let p = project(&m, rect, [0.0; 3]).unwrap();
        assert!((p - rect.center()).length() < 1e-3);
        let c = m * Vector4::new(0.0, 0.0, 0.0, 1.0);
        let z = c.z / c.w;
        assert!(z > 0.0 && z < 1.0, "{z}");
        // +z is up on screen.
        let up = project(&m, rect, [0.0, 0.0, 1.0]).unwrap();
        assert!(up.y < p.y);
    }
}
