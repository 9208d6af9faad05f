//! The frames view: RGB triads of R_m (solid), R_s (thin) and R_sd (dashed) at the
//! origin, the κ arrow (R_m κ in the world), and the two parts of the rotation as arcs
//! traced by the axis tips: the discarded part R_sd → R_m (about κ for IOM) and the kept
//! part R_s → R_sd (along γ⊥, eq 12).

use nalgebra::Vector3;

use super::model::{Derived, Inputs};
use crate::app::render::palette::{AXIS_COLORS, Emphasis, Layer};
use crate::app::render::{MarkerStyle, Scene3d};
use crate::geometry::curve;
use crate::geometry::so3::Rot;

/// Length of the triad axes.
pub const AXIS_LEN: f64 = 1.0;

fn triad(s: &mut Scene3d, r: &Rot, e: &Emphasis, l: Layer, width: f32, dashed: bool, name: &str) {
    let m = r.to_rotation_matrix();
    for (i, c) in AXIS_COLORS.iter().enumerate() {
        let tip: Vector3<f64> = m.matrix().column(i) * AXIS_LEN;
        let col = e.tint(l, *c);
        if dashed {
            s.dashed(&[Vector3::zeros(), tip], col, e.width(l, width), 0.07);
        } else {
            s.segment(&Vector3::zeros(), &tip, col, e.width(l, width));
        }
        s.marker(&tip, e.color(l), e.width(l, 4.5), MarkerStyle::Disc);
        if i == 2 {
            s.label(&tip, name, e.color(l));
        }
    }
}

fn tip_arcs(s: &mut Scene3d, f: impl Fn(f64) -> Rot, e: &Emphasis, l: Layer, dashed: bool) {
    let n = 41;
    for i in 0..3 {
        let pts: Vec<Vector3<f64>> = (0..n)
            .map(|k| {
                let t = k as f64 / (n - 1) as f64;
                f(t).to_rotation_matrix().matrix().column(i) * AXIS_LEN
            })
            .collect();
        if dashed {
            s.dashed(&pts, e.color(l), e.width(l, 2.5), 0.05);
        } else {
            s.polyline(&pts, e.color(l), e.width(l, 2.5));
        }
    }
}

/// Build the frames view's scene.
pub fn build(inp: &Inputs, d: &Derived, e: &Emphasis) -> Scene3d {
    let mut s = Scene3d::new();
    let faint = e.color(Layer::Ball).gamma_multiply(0.35);
    s.circle(
        &Vector3::zeros(),
        &Vector3::x(),
        &Vector3::y(),
        AXIS_LEN,
        faint,
        1.0,
    );
    let r_m = inp.r_m;
    let r_s = inp.r_s;
    let r_sd = d.out.r_sd;
    // Kept part: R_s → R_sd along the geodesic (γ⊥ for IOM).
    tip_arcs(
        &mut s,
        |t| curve::geodesic(&r_s, &r_sd, t),
        e,
        Layer::Kept,
        false,
    );
    // Discarded part: R_sd → R_m (a rotation about κ for IOM, since R_sd = R_m exp(θ_min κ)).
    tip_arcs(
        &mut s,
        |t| curve::geodesic(&r_sd, &r_m, t),
        e,
        Layer::Discarded,
        true,
    );
    let k_world = r_m * d.kappa.into_inner();
    let kc = e.color(Layer::Curve);
    s.arrow(
        &(-1.35 * k_world),
        &(1.45 * k_world),
        kc,
        e.width(Layer::Curve, 3.0),
        0.18,
    );
    s.label(&(1.45 * k_world), "κ", kc);
    triad(&mut s, &r_s, e, Layer::Slave, 2.5, false, "R_s");
    triad(&mut s, &r_sd, e, Layer::Desired, 3.0, true, "R_sd");
    triad(&mut s, &r_m, e, Layer::Master, 4.5, false, "R_m");
    s
}
