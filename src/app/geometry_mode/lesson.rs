//! Lesson mode: a short guided sequence through the geometry of IOM, each step a few
//! sentences with the paper's equation numbers, its layers highlighted and the rest
//! dimmed, with next / previous.

use eframe::egui;

use crate::app::render::palette::Layer;

/// One lesson step.
#[derive(Debug, Clone, Copy)]
pub struct Step {
    /// Title.
    pub title: &'static str,
    /// What to look at.
    pub text: &'static str,
    /// Highlighted layers.
    pub layers: &'static [Layer],
    /// Whether the ball view shows Lemma 1's ball of R_mᵀR_s.
    pub lemma: bool,
}

/// The steps, in order.
pub const STEPS: [Step; 7] = [
    Step {
        title: "1. The angle-axis ball (eq 1-3)",
        text: "Every rotation is a vector ω in the ball B_π of radius π (eq 1): direction = axis, length = angle. \
               On the boundary ω and −ω are the same rotation, so the half-sphere S² (eq 2-3: ωx < 0, then ωy < 0 on ωx = 0, ...) \
               is excluded; the shaded red half is S², the rest of the boundary is kept.",
        layers: &[Layer::Ball, Layer::Excluded, Layer::Boundary],
        lemma: false,
    },
    Step {
        title: "2. Distance and geodesic (eq 4-7)",
        text: "The distance d(R1, R2) = |log(R1^TR2)| (eq 4) is the angle between two orientations; the geodesic \
               R1 exp(ζ log(R1^TR2)) (eq 7) is the shortest rotation from one to the other. In the frames view the \
               teal arcs are the axis tips travelling along the geodesic from R_s to R_sd.",
        layers: &[
            Layer::Slave,
            Layer::Desired,
            Layer::Kept,
            Layer::Perpendicular,
        ],
        lemma: false,
    },
    Step {
        title: "3. The curve of the missing DoF (eq 8)",
        text: "The slave cannot rotate about κ, so every R_m exp(θκ), θ in (−π, π], is as good as R_m (eq 8). This curve \
               is a geodesic; in the ball it leaves through the boundary and comes back at the antipode: the ring \
               markers A and A' are one and the same rotation.",
        layers: &[Layer::Master, Layer::Curve, Layer::Boundary],
        lemma: false,
    },
    Step {
        title: "4. The foot of perpendicular (eq 9-11)",
        text: "IOM picks the point of the curve closest to the current slave orientation: θ_min minimises \
               d(R_s, R_m exp(θκ)) (eq 11), and R_perp = R_m exp(θ_min κ) (eq 10) is the foot of perpendicular. The plot \
               on the right shows that distance over θ.",
        layers: &[Layer::Slave, Layer::Curve, Layer::Fop, Layer::Desired],
        lemma: false,
    },
    Step {
        title: "5. The perpendicular curve (eq 12, 26)",
        text: "γ_perp(ζ) = R_s exp(ζ log(R_s^TR_perp)) (eq 12) is the shortest path from R_s to the curve (Corollary 1.2). IOM \
               keeps this part of the motion and discards the rotation along the curve (R_sd -> R_m about κ, dashed \
               magenta) - like splitting a vector into its parts along and perpendicular to a line.",
        layers: &[
            Layer::Slave,
            Layer::Perpendicular,
            Layer::Kept,
            Layer::Discarded,
            Layer::Fop,
        ],
        lemma: false,
    },
    Step {
        title: "6. Lemma 1's construction (eq 13-17, 24)",
        text: "Seen from R_m, the curve is the diameter θκ. ω1 = log(R_m^TR_s) (eq 14) and its mirror ω2 about that \
               diameter (eq 15) are equally far from every point of it (eq 23). ω_bar joins exp(ω1) to exp(ω2) (eq 16); the \
               midpoint R_c (eq 17) is the foot of perpendicular if it lies on the diameter, else the midpoint of \
               the longer arc is (eq 24).",
        layers: &[
            Layer::Lemma,
            Layer::Curve,
            Layer::Slave,
            Layer::Fop,
            Layer::Perpendicular,
            Layer::Master,
        ],
        lemma: true,
    },
    Step {
        title: "7. The degenerate set",
        text: "When R_m^TR_s is a rotation by π about an axis perpendicular to κ (the red circle), every point of the \
               curve is at distance π: the foot of perpendicular is not unique (ω_bar = 0 in eq 13). Near it θ_min jumps; \
               the readouts show the margin and warn, and the mapper keeps the previous θ.",
        layers: &[Layer::Degenerate, Layer::Slave, Layer::Curve],
        lemma: true,
    },
];

/// Apply the view settings of the current step `step` (clamped to the last): whether the
/// ball view shows Lemma 1's construction.
pub fn apply_step(step: &mut Option<usize>, lemma: &mut bool) {
    if let Some(i) = *step {
        let i = i.min(STEPS.len() - 1);
        *step = Some(i);
        *lemma = STEPS[i].lemma;
    }
}

/// The lesson panel: the current step's text with previous / next.
pub struct LessonPanel<'a> {
    /// The current step; `None` ends the lesson.
    pub step: &'a mut Option<usize>,
    /// Lemma 1's construction in the ball view (set by the steps).
    pub lemma: &'a mut bool,
}

impl LessonPanel<'_> {
    /// Draw the panel.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        let Some(i) = *self.step else { return };
        let mut i = i.min(STEPS.len() - 1);
        // Arrow keys and Page Up/Down move between steps, as in slides (not while text is
        // being typed).
        let (next, prev) = ui.input(|inp| {
            (
                inp.key_pressed(egui::Key::ArrowRight) || inp.key_pressed(egui::Key::PageDown),
                inp.key_pressed(egui::Key::ArrowLeft) || inp.key_pressed(egui::Key::PageUp),
            )
        });
        if !ui.ctx().egui_wants_keyboard_input() {
            let to = if next && i + 1 < STEPS.len() {
                Some(i + 1)
            } else if prev && i > 0 {
                Some(i - 1)
            } else {
                None
            };
            if let Some(to) = to {
                *self.step = Some(to);
                apply_step(self.step, self.lemma);
                i = to;
            }
        }
        let s = &STEPS[i];
        ui.add_space(4.0);
        ui.horizontal(|ui| {
            if ui
                .add_enabled(i > 0, egui::Button::new("◀ Previous"))
                .clicked()
            {
                *self.step = Some(i - 1);
                apply_step(self.step, self.lemma);
            }
            if ui
                .add_enabled(i + 1 < STEPS.len(), egui::Button::new("Next ▶"))
                .clicked()
            {
                *self.step = Some(i + 1);
                apply_step(self.step, self.lemma);
            }
            ui.label(format!("step {} of {}", i + 1, STEPS.len()));
            ui.strong(s.title);
            if ui.button("End lesson").clicked() {
                *self.step = None;
            }
        });
        ui.label(s.text);
        ui.add_space(4.0);
    }
}
