//! The input panel: method, κ (from q5, eq 27, or a free direction), R_m and R_s as
//! rotation vectors (the gizmo in the frames view rotates them with the mouse), the
//! gizmo's target, and the legend.

use eframe::egui;
use nalgebra::Vector3;

use super::GizmoTarget;
use super::model::{Inputs, KappaSource};
use crate::app::labels::{method_label_long, method_picker};
use crate::app::render::palette::{self, Layer};
use crate::geometry::Axis;
use crate::geometry::so3::{self, Rot};

fn rotvec_editor(ui: &mut egui::Ui, id: &str, r: &mut Rot) -> bool {
    let mut w = so3::log(r);
    let mut changed = false;
    ui.horizontal(|ui| {
        for (i, n) in ["x", "y", "z"].iter().enumerate() {
            ui.label(*n);
            changed |= ui
                .add(
                    egui::DragValue::new(&mut w[i])
                        .speed(0.01)
                        .range(-std::f64::consts::PI..=std::f64::consts::PI)
                        .max_decimals(3),
                )
                .on_hover_text(format!("{id}: rotation vector component ω{n} (rad)"))
                .changed();
        }
    });
    if changed {
        *r = so3::exp(&w);
    }
    changed
}

/// The input panel of geometry mode.
pub struct Controls<'a> {
    /// What the panel edits.
    pub inputs: &'a mut Inputs,
    /// The unit κ the inputs give now (kept when switching between q5 and a free κ).
    pub kappa: Axis,
    /// Which frame the frames view's gizmo rotates.
    pub gizmo_target: &'a mut GizmoTarget,
}

impl Controls<'_> {
    /// Draw the panel; `true` when the inputs changed (the caller recomputes).
    pub fn ui(&mut self, ui: &mut egui::Ui) -> bool {
        let changed = inputs_ui(self.inputs, self.kappa, self.gizmo_target, ui);
        ui.separator();
        legend(ui);
        changed
    }
}

fn inputs_ui(
    inputs: &mut Inputs,
    k: Axis,
    gizmo_target: &mut GizmoTarget,
    ui: &mut egui::Ui,
) -> bool {
    ui.heading("Inputs");
    let mut changed = method_picker(ui, "Method", &mut inputs.method, method_label_long);
    ui.add_space(6.0);
    ui.label("Missing DoF κ");
    let mut from_q5 = matches!(inputs.kappa, KappaSource::Q5(_));
    ui.horizontal(|ui| {
        if ui
            .radio_value(&mut from_q5, true, "from q5 (eq 27)")
            .changed()
            || ui.radio_value(&mut from_q5, false, "free").changed()
        {
            inputs.kappa = if from_q5 {
                KappaSource::Q5((-k.z).atan2(k.x))
            } else {
                KappaSource::Free([k.x, k.y, k.z])
            };
            changed = true;
        }
    });
    match &mut inputs.kappa {
        KappaSource::Q5(q5) => {
            changed |= ui
                .add(egui::Slider::new(q5, -std::f64::consts::PI..=std::f64::consts::PI).text("q5"))
                .changed();
        }
        KappaSource::Free(v) => {
            let k = Vector3::from(*v).normalize();
            let mut az = k.y.atan2(k.x);
            let mut el = k.z.clamp(-1.0, 1.0).asin();
            let a = ui.add(
                egui::Slider::new(&mut az, -std::f64::consts::PI..=std::f64::consts::PI)
                    .text("azimuth"),
            );
            let b = ui.add(
                egui::Slider::new(
                    &mut el,
                    -std::f64::consts::FRAC_PI_2..=std::f64::consts::FRAC_PI_2,
                )
                .text("elevation"),
            );
            if a.changed() || b.changed() {
                *v = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
                changed = true;
            }
        }
    }
    ui.monospace(format!(
        "κ = [{:.3}, {:.3}, {:.3}] (R_m frame)",
        k.x, k.y, k.z
    ));
    ui.add_space(6.0);
    ui.label("R_m (master), rotation vector");
    changed |= rotvec_editor(ui, "R_m", &mut inputs.r_m);
    ui.label("R_s (slave), rotation vector");
    changed |= rotvec_editor(ui, "R_s", &mut inputs.r_s);
    ui.horizontal(|ui| {
        ui.label("Gizmo rotates");
        ui.radio_value(gizmo_target, GizmoTarget::Master, "R_m");
        ui.radio_value(gizmo_target, GizmoTarget::Slave, "R_s");
    });
    ui.small("Drag in a view to orbit, scroll to zoom, double-click to reset.");
    changed
}

/// The legend: one row per layer, with the colour used in every view.
pub fn legend(ui: &mut egui::Ui) {
    ui.heading("Legend");
    for l in Layer::ALL {
        ui.horizontal(|ui| {
            let (r, _) = ui.allocate_exact_size(egui::vec2(22.0, 12.0), egui::Sense::hover());
            ui.painter().rect_filled(
                r.shrink2(egui::vec2(0.0, 3.0)),
                2.0,
                palette::themed(ui, l.color()),
            );
            ui.label(l.description());
        });
    }
    ui.horizontal(|ui| {
        for (c, n) in palette::AXIS_COLORS.iter().zip(["x", "y", "z"]) {
            ui.colored_label(palette::themed(ui, *c), format!("■ {n}"));
        }
        ui.label("triad axes: R_m solid, R_s thin, R_sd dashed");
    });
}
