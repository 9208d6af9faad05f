//! One-parameter families of rotations: the geodesic (eq 7), the curve of the missing DoF
//! (eq 8) and the perpendicular curve (eq 12 / 26), plus their images in the angle-axis
//! ball for drawing.

use std::f64::consts::PI;

use super::so3::{self, Axis, Rot, RotVec};

/// The geodesic from R1 to R2 (Proposition 3, eq 7): γ(ζ) = R1 exp(ζ log(R1ᵀR2)), ζ ∈ [0, 1].
pub fn geodesic(r1: &Rot, r2: &Rot, zeta: f64) -> Rot {
    r1 * so3::exp(&(zeta * so3::log(&so3::between(r1, r2))))
}

/// The curve of the missing DoF γ_{R_m,κ}(θ) = R_m exp(θκ) (eq 8), θ ∈ (−π, π].
///
/// κ is expressed in the frame of R_m (right multiplication), as in eq 8 and eq 27.
pub fn missing_dof_curve(r_m: &Rot, kappa: &Axis, theta: f64) -> Rot {
    super::fop::on_curve(r_m, kappa, theta)
}

/// The perpendicular curve γ⊥(ζ) = R_s exp(ζ log(R_sᵀR⊥)) (Definition 5, eq 12; the
/// paper's eq 26 omits the log), the shortest path from R_s to the curve (Corollary 1.2).
pub fn perpendicular_curve(r_s: &Rot, r_perp: &Rot, zeta: f64) -> Rot {
    geodesic(r_s, r_perp, zeta)
}

/// Sample a family of rotations as points in the angle-axis ball, split into polylines
/// wherever consecutive logs jump (the curve crossed the boundary sphere ‖ω‖ = π and came
/// back in at the antipode, which is the same rotation).
///
/// Returns the pieces; a jump is detected as a step longer than π between samples, which
/// a curve sampled finer than π/2 rad per step can only make at the boundary.
pub fn ball_polylines(
    n: usize,
    mut f: impl FnMut(f64) -> Rot,
    t0: f64,
    t1: f64,
) -> Vec<Vec<RotVec>> {
    let n = n.max(2);
    let mut pieces: Vec<Vec<RotVec>> = vec![Vec::with_capacity(n)];
    let mut prev: Option<RotVec> = None;
    for i in 0..n {
        let t = t0 + (t1 - t0) * i as f64 / (n - 1) as f64;
        let w = so3::log(&f(t));
        if prev.is_some_and(|p| (w - p).norm() > PI) {
            pieces.push(Vec::with_capacity(n - i));
        }
        if let Some(last) = pieces.last_mut() {
            last.push(w);
        }
        prev = Some(w);
    }
    pieces.retain(|p| !p.is_empty());
    pieces
}

/// A point where a sampled curve leaves the ball and the antipode where it comes back
/// (one and the same rotation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// Exit point, ‖ω‖ = π.
    pub exit: RotVec,
    /// Entry point, the antipode −exit.
    pub entry: RotVec,
}

/// A curve in the angle-axis ball, in pieces split at the boundary, ready to draw: every
/// piece but the last ends on the boundary sphere and the next starts at its antipode, so
/// the wrap-around shows as two points on the sphere instead of a gap.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BallCurve {
    /// Polylines; consecutive pieces are joined through a [`Crossing`].
    pub pieces: Vec<Vec<RotVec>>,
    /// One crossing between each pair of consecutive pieces.
    pub crossings: Vec<Crossing>,
}

impl BallCurve {
    /// Sample `f` on [t0, t1] with [`ball_polylines`] and close the gaps at the
    /// boundary: each piece is extended to the sphere and the next starts at the antipode.
    pub fn sample(n: usize, f: impl FnMut(f64) -> Rot, t0: f64, t1: f64) -> Self {
        let mut pieces = ball_polylines(n, f, t0, t1);
        let mut crossings = Vec::new();
        for i in 1..pieces.len() {
            let (Some(&end), Some(&start)) = (pieces[i - 1].last(), pieces[i].first()) else {
                continue;
            };
            // The jump joins two near-antipodal samples; the crossing lies between them.
            let dir = end - start;
            if dir.norm() == 0.0 {
                continue;
            }
            let exit = dir.normalize() * PI;
            crossings.push(Crossing { exit, entry: -exit });
            pieces[i - 1].push(exit);
            pieces[i].insert(0, -exit);
        }
        Self { pieces, crossings }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn geodesic_ends() {
        let a = so3::exp(&Vector3::new(0.1, 0.2, 0.3));
        let b = so3::exp(&Vector3::new(-1.0, 0.5, 2.0));
        assert!(so3::distance(&geodesic(&a, &b, 0.0), &a) < 1e-15);
        assert!(so3::distance(&geodesic(&a, &b, 1.0), &b) < 1e-14);
        let mid = geodesic(&a, &b, 0.5);
        let d = so3::distance(&a, &b);
        assert!((so3::distance(&a, &mid) - d / 2.0).abs() < 1e-14);
    }

    #[test]
    fn curve_through_boundary_splits() {
        let k = so3::axis_from("k", [1.0, 0.0, 0.0]).unwrap();
        let curve = |t| missing_dof_curve(&Rot::identity(), &k, t);
        let pieces = ball_polylines(101, curve, -PI, PI);
        // θκ from −π to π passes straight through the centre: one piece from −πx to +πx.
        // The half-sphere rule does not apply at θ = −π: cos(−π/2) rounds to 6e-17, not 0,
        // so log keeps −x·2·atan2(1, 6e-17) = −πx (to ulp) and no step exceeds π.
        assert_eq!(pieces.len(), 1);
        assert_eq!(pieces[0].len(), 101);
        let (first, last) = (pieces[0][0], *pieces[0].last().unwrap());
        assert!((first + PI * Vector3::x()).norm() < 1e-15, "{first:?}");
        assert!((last - PI * Vector3::x()).norm() < 1e-15, "{last:?}");
        // An exact π rotation (w = 0) at the start is put on +πx by the half-sphere rule
        // (eq 2–3), so the next sample near −πx is a jump across the ball: a piece of its own.
        let exact_start = |t: f64| {
            if t == -PI {
                Rot::new_unchecked(nalgebra::Quaternion::new(0.0, -1.0, 0.0, 0.0))
            } else {
                curve(t)
            }
        };
        let pieces = ball_polylines(101, exact_start, -PI, PI);
        assert_eq!(pieces.len(), 2);
        assert_eq!(pieces[0], vec![PI * Vector3::x()]);
        assert_eq!(pieces[1].len(), 100);
        // w(θ) = cos 1 cos(θ/2) − 0.6 sin 1 sin(θ/2) vanishes once inside (−π, π), so the
        // curve leaves the ball there and comes back in at the antipode.
        let r_m = so3::exp(&Vector3::new(1.2, 1.6, 0.0));
        let pieces = ball_polylines(400, |t| missing_dof_curve(&r_m, &k, t), -PI, PI);
        assert_eq!(pieces.len(), 2);
        let end = pieces[0].last().unwrap();
        let start = pieces[1][0];
        assert!((end.norm() - PI).abs() < 0.05 && (start.norm() - PI).abs() < 0.05);
        assert!((end + start).norm() < 0.1, "the jump joins antipodes");
    }

    #[test]
    fn ball_curve_closes_the_wrap_at_antipodes() {
        let k = so3::axis_from("k", [1.0, 0.0, 0.0]).unwrap();
        let r_m = so3::exp(&Vector3::new(1.2, 1.6, 0.0));
        let f = |t| missing_dof_curve(&r_m, &k, t);
        let c = BallCurve::sample(400, f, -PI, PI);
        assert_eq!(c.pieces.len(), 2);
        assert_eq!(c.crossings.len(), 1);
        let x = c.crossings[0];
        assert!((x.exit.norm() - PI).abs() < 1e-12);
        assert_eq!(x.entry, -x.exit);
        assert_eq!(*c.pieces[0].last().unwrap(), x.exit);
        assert_eq!(c.pieces[1][0], x.entry);
        // The points added at the boundary lie between the samples either side of the
        // jump: within one sampling step (2π/399 rad of θ, here < 0.05) of each.
        let raw = ball_polylines(400, f, -PI, PI);
        assert!((raw[0].last().unwrap() - x.exit).norm() < 0.05);
        assert!((raw[1][0] - x.entry).norm() < 0.05);
        // A curve that stays inside is one piece with no crossing.
        let inside = BallCurve::sample(50, |t| so3::exp(&(t * Vector3::z())), 0.0, 1.0);
        assert_eq!((inside.pieces.len(), inside.crossings.len()), (1, 0));
    }
}
