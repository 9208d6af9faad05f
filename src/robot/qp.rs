//! The bounded controller: the two task layers of [`super::controller`] (position first,
//! orientation second) as a hierarchy of two quadratic programs, with the joint position
//! and speed limits as inequalities instead of a common speed scale and a clamp.
//!
//! With v, ω the task velocities of the pseudo-inverse controller (feedback plus
//! feed-forward, the paper's Section VI-A), λ₁ its singularity damping, λ₂ its constant
//! orientation damping, and the joint-speed box of one period
//!
//! ```text
//! lb_i = max(−q̇max_i, (q_min_i − q_i)/dt),   ub_i = min(q̇max_i, (q_max_i − q_i)/dt),
//! ```
//!
//! ```text
//! level 1:  y* = J_p q̇₁,  q̇₁ ∈ argmin ‖J_p q̇ − v‖² + λ₁²‖q̇‖²   s.t. lb ≤ q̇ ≤ ub
//! level 2:  q̇  = argmin ‖J_ω q̇ − ω‖² + λ₂²‖q̇‖²   s.t. J_p q̇ = y*,  lb ≤ q̇ ≤ ub
//! ```
//!
//! Level 2 keeps the linear velocity level 1 reached, exactly (y* is unique even where q̇₁
//! is not: the objective is strictly convex in J_p q̇), so a wrist at its limit costs
//! orientation, never position.
//!
//! With no bound active and λ₁ = 0 the result is the pseudo-inverse controller's: level 1
//! gives y* = v, and over {J_p q̇ = v} the minimum-norm solution q̇₁ = J_p⁺v is orthogonal
//! to every δ in null(J_p), so ‖q̇‖² = ‖q̇₁‖² + ‖δ‖² and level 2 is the damped least
//! squares min ‖J_ω N δ − (ω − J_ω q̇₁)‖² + λ₂²‖δ‖², which (J_ω N)^# solves. Near a
//! singularity (λ₁ > 0) the pseudo-inverse controller's N = I − J_p^# J_p is no longer a
//! projector and the two differ by design.
//!
//! Each QP is solved by Clarabel (an interior-point solver, pure Rust, wasm-safe). An
//! interior point stops a tolerance away from the boundary, so its answer is then polished
//! on the active set it found: the active bounds are fixed, the equality-constrained
//! problem on the free joints is solved in closed form (SVD), and the result is kept only
//! if it is feasible and its multipliers have the right signs (the KKT conditions);
//! otherwise Clarabel's answer, clipped into the box, is used. OSQP (a C library behind a
//! binding, first-order, accurate to ~1e-4 unless polished) was the other candidate.
//!
//! Most periods have no bound active: each level first tries that face in closed form and
//! keeps it when the KKT conditions hold, so Clarabel runs only at the limits. Unlike the
//! pseudo-inverse controller this allocates (an SVD per level, and the solver's problems
//! at the limits); see `docs/benchmarks.md` for its cost.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector, SMatrix, Vector3};

use super::{Jacobian, Joints, N_JOINTS, RobotModel};

type Mat35 = SMatrix<f64, 3, N_JOINTS>;
type Mat55 = SMatrix<f64, N_JOINTS, N_JOINTS>;

/// Why a bounded step fell back.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    /// A non-finite Jacobian, target or state: nothing to solve.
    #[error("non-finite input to the QP")]
    NonFinite,
    /// The solver could not be set up (it checks dimensions and settings).
    #[error("QP setup failed: {0}")]
    Setup(String),
    /// The solver stopped without a solution.
    #[error("QP level {level} not solved: {status}")]
    Unsolved {
        /// 1 (position) or 2 (orientation).
        level: u8,
        /// Clarabel's status.
        status: String,
    },
}

/// The joint-speed box of one period, rad/s: the speed limits and the position limits
/// reachable in `dt_s`. A joint already outside its range gets a box that only moves it
/// back (lb = ub at the nearest speed towards the range).
pub fn speed_box(model: &RobotModel, q: &Joints, dt_s: f64) -> (Joints, Joints) {
    let (q_min, q_max, qd_max) = (model.q_min(), model.q_max(), model.qd_max());
    let mut lb = Joints::zeros();
    let mut ub = Joints::zeros();
    for i in 0..N_JOINTS {
        let lo = (-qd_max[i]).max((q_min[i] - q[i]) / dt_s);
        let hi = qd_max[i].min((q_max[i] - q[i]) / dt_s);
        if lo <= hi {
            lb[i] = lo;
            ub[i] = hi;
        } else {
            let v = if q[i] < q_min[i] {
                lo.min(qd_max[i])
            } else {
                hi.max(-qd_max[i])
            };
            lb[i] = v;
            ub[i] = v;
        }
    }
    (lb, ub)
}

/// One level's problem: minimise ½ xᵀPx + cᵀx subject to E x = y (if any) and
/// lb ≤ x ≤ ub.
struct Level<'a> {
    p: &'a Mat55,
    c: &'a Joints,
    eq: Option<(&'a Mat35, &'a Vector3<f64>)>,
    lb: &'a Joints,
    ub: &'a Joints,
}

/// How a level was solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Solution {
    /// Polished on the active set: exact to rounding.
    Polished,
    /// Clarabel's interior point, clipped into the box (the polish failed its checks).
    Interior,
}

fn csc_upper(p: &Mat55) -> CscMatrix<f64> {
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    for j in 0..N_JOINTS {
        for i in 0..=j {
            rowval.push(i);
            nzval.push(p[(i, j)]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(N_JOINTS, N_JOINTS, colptr, rowval, nzval)
}

/// The constraint matrix [E; I; −I] (E's rows first, if any) in Clarabel's form
/// A x + s = b, s in the cones.
fn csc_constraints(e: Option<&Mat35>) -> CscMatrix<f64> {
    let m_eq = if e.is_some() { 3 } else { 0 };
    let m = m_eq + 2 * N_JOINTS;
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    for j in 0..N_JOINTS {
        if let Some(e) = e {
            for i in 0..3 {
                rowval.push(i);
                nzval.push(e[(i, j)]);
            }
        }
        rowval.push(m_eq + j);
        nzval.push(1.0);
        rowval.push(m_eq + N_JOINTS + j);
        nzval.push(-1.0);
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, N_JOINTS, colptr, rowval, nzval)
}

impl Level<'_> {
    /// `x` clamped into the box (a solution may sit a rounding error outside it).
    fn clip(&self, x: &Joints) -> Joints {
        x.zip_zip_map(self.lb, self.ub, |x, l, u| x.clamp(l, u))
    }

    /// Joint i's box is a single speed (a joint outside its range, see [`speed_box`]): it
    /// is fixed at its lower bound on every face.
    fn pinned(&self, i: usize) -> bool {
        self.ub[i] - self.lb[i] <= 0.0
    }

    fn interior(&self, level: u8) -> Result<Joints, QpError> {
        let mut b = Vec::with_capacity(3 + 2 * N_JOINTS);
        let mut cones = Vec::with_capacity(2);
        if let Some((_, y)) = self.eq {
            b.extend(y.iter());
            cones.push(SupportedConeT::ZeroConeT(3));
        }
        b.extend(self.ub.iter());
        b.extend(self.lb.iter().map(|x| -x));
        cones.push(SupportedConeT::NonnegativeConeT(2 * N_JOINTS));
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(100)
            .tol_gap_abs(1e-11)
            .tol_gap_rel(1e-11)
            .tol_feas(1e-11)
            .build()
            .map_err(|e| QpError::Setup(e.to_string()))?;
        let p = csc_upper(self.p);
        let a = csc_constraints(self.eq.map(|(e, _)| e));
        let c: Vec<f64> = self.c.iter().copied().collect();
        let mut solver = DefaultSolver::new(&p, &c, &a, &b, &cones, settings)
            .map_err(|e| QpError::Setup(e.to_string()))?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            s => {
                return Err(QpError::Unsolved {
                    level,
                    status: format!("{s:?}"),
                });
            }
        }
        Ok(self.clip(&Joints::from_iterator(solver.solution.x.iter().copied())))
    }

    /// The exact solution on the active set that `guess` suggests, if it satisfies the
    /// KKT conditions.
    fn polish(&self, guess: &Joints) -> Option<Joints> {
        // Bound i is active when the interior point sits within `tol` of it: the solver's
        // tolerances (1e-11) leave it ~1e-6 away at most for these well-scaled problems.
        let mut state = [0i8; N_JOINTS];
        for i in 0..N_JOINTS {
            let tol = 1e-6 * (1.0 + self.ub[i] - self.lb[i]);
            if self.pinned(i) || guess[i] - self.lb[i] <= tol {
                state[i] = -1;
            } else if self.ub[i] - guess[i] <= tol {
                state[i] = 1;
            }
        }
        self.on_active_set(&state)
    }

    /// The exact minimiser with joint i fixed at its lower bound (`state[i] = −1`), its
    /// upper bound (+1) or free (0), if it satisfies the KKT conditions: then, the
    /// problem being convex, it is the solution.
    fn on_active_set(&self, state: &[i8; N_JOINTS]) -> Option<Joints> {
        let (x, mu) = self.face(state)?;
        self.kkt_holds(state, &x, &mu).then(|| self.clip(&x))
    }

    /// The minimiser on the face `state` (see [`Level::on_active_set`]) and the equality's
    /// multipliers, bounds unchecked; `None` if the reduced system has no solution.
    fn face(&self, state: &[i8; N_JOINTS]) -> Option<(Joints, Vector3<f64>)> {
        let free: Vec<usize> = (0..N_JOINTS).filter(|&i| state[i] == 0).collect();
        let mut x = Joints::zeros();
        for i in 0..N_JOINTS {
            x[i] = match state[i] {
                -1 => self.lb[i],
                1 => self.ub[i],
                _ => 0.0,
            };
        }
        let nf = free.len();
        let m_eq = if self.eq.is_some() { 3 } else { 0 };
        let n = nf + m_eq;
        let mut mu = Vector3::zeros();
        if n > 0 {
            // KKT of the reduced problem: [P_FF E_Fᵀ; E_F 0] [x_F; μ] = [−c_F − P_FA x_A; y − E_A x_A].
            let fixed = x;
            let mut k = DMatrix::<f64>::zeros(n, n);
            let mut rhs = DVector::<f64>::zeros(n);
            for (a, &i) in free.iter().enumerate() {
                for (b, &j) in free.iter().enumerate() {
                    k[(a, b)] = self.p[(i, j)];
                }
                rhs[a] = -self.c[i] - (self.p.row(i) * fixed)[0];
                if let Some((e, _)) = self.eq {
                    for r in 0..3 {
                        k[(a, nf + r)] = e[(r, i)];
                        k[(nf + r, a)] = e[(r, i)];
                    }
                }
            }
            if let Some((e, y)) = self.eq {
                let ex = e * fixed;
                for r in 0..3 {
                    rhs[nf + r] = y[r] - ex[r];
                }
            }
            let scale = k.amax().max(1.0);
            let sol = k.svd(true, true).solve(&rhs, 1e-13 * scale).ok()?;
            for (a, &i) in free.iter().enumerate() {
                x[i] = sol[a];
            }
            if m_eq > 0 {
                mu = Vector3::new(sol[nf], sol[nf + 1], sol[nf + 2]);
            }
        }
        Some((x, mu))
    }

    /// Feasibility (bounds, equality) and the multipliers' signs of a face's minimiser.
    fn kkt_holds(&self, state: &[i8; N_JOINTS], x: &Joints, mu: &Vector3<f64>) -> bool {
        let span = (self.ub - self.lb).amax().max(1.0);
        for i in 0..N_JOINTS {
            if x[i] < self.lb[i] - 1e-12 * span || x[i] > self.ub[i] + 1e-12 * span {
                return false;
            }
        }
        let px = self.p * x;
        let mut g = px + self.c;
        if let Some((e, y)) = self.eq {
            if (e * x - y).amax() > 1e-10 * (1.0 + y.amax()) {
                return false;
            }
            g += e.transpose() * mu;
        }
        let gtol = 1e-9 * (1.0 + self.c.amax() + px.amax());
        for i in 0..N_JOINTS {
            let ok = match state[i] {
                // A lower bound holds x back from decreasing: ∂f/∂x_i ≥ 0 there.
                -1 => self.pinned(i) || g[i] >= -gtol,
                1 => g[i] <= gtol,
                _ => g[i].abs() <= gtol,
            };
            if !ok {
                return false;
            }
        }
        true
    }

    fn solve(&self, level: u8) -> Result<(Joints, Solution), QpError> {
        // Most periods have no bound active: the unconstrained face first, which the KKT
        // check either proves optimal or rejects, so the solver runs only at the limits.
        // At a limit the joints that the unconstrained face pushes out of their box are
        // usually the active ones: fix them and try again, a few times, before the solver.
        let mut state: [i8; N_JOINTS] = std::array::from_fn(|i| -i8::from(self.pinned(i)));
        for _ in 0..3 {
            let Some((x, mu)) = self.face(&state) else {
                break;
            };
            if self.kkt_holds(&state, &x, &mu) {
                return Ok((self.clip(&x), Solution::Polished));
            }
            let mut next = state;
            for i in 0..N_JOINTS {
                if x[i] < self.lb[i] {
                    next[i] = -1;
                } else if x[i] > self.ub[i] {
                    next[i] = 1;
                }
            }
            if next == state {
                break;
            }
            state = next;
        }
        let guess = self.interior(level)?;
        Ok(match self.polish(&guess) {
            Some(x) => (x, Solution::Polished),
            None => (guess, Solution::Interior),
        })
    }
}

/// The hierarchical QP's joint speeds towards the task velocities (v, ω) of one period:
/// see the module docs. `lambda1`/`lambda2` are the two layers' dampings.
pub fn joint_velocity(
    jacobian: &Jacobian,
    v: &Vector3<f64>,
    w: &Vector3<f64>,
    lambda1: f64,
    lambda2: f64,
    lb: &Joints,
    ub: &Joints,
) -> Result<(Joints, [Solution; 2]), QpError> {
    let finite = jacobian
        .iter()
        .chain(v.iter())
        .chain(w.iter())
        .chain(lb.iter())
        .chain(ub.iter())
        .chain([&lambda1, &lambda2])
        .all(|x| x.is_finite());
    if !finite {
        return Err(QpError::NonFinite);
    }
    let jp: Mat35 = jacobian.fixed_rows::<3>(0).into_owned();
    let jw: Mat35 = jacobian.fixed_rows::<3>(3).into_owned();
    let id = Mat55::identity();
    let p1 = jp.transpose() * jp + id * (lambda1 * lambda1);
    let c1 = -(jp.transpose() * v);
    let (x1, s1) = Level {
        p: &p1,
        c: &c1,
        eq: None,
        lb,
        ub,
    }
    .solve(1)?;
    let y = jp * x1;
    let p2 = jw.transpose() * jw + id * (lambda2 * lambda2);
    let c2 = -(jw.transpose() * w);
    match (Level {
        p: &p2,
        c: &c2,
        eq: Some((&jp, &y)),
        lb,
        ub,
    })
    .solve(2)
    {
        Ok((x2, s2)) => Ok((x2, [s1, s2])),
        // x1 is feasible for level 2 by construction; only a solver failure lands here.
        Err(QpError::Unsolved { .. }) => Ok((x1, [s1, Solution::Interior])),
        Err(e) => Err(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::TeleopMan;

    /// Brute force: every assignment of the five joints to free / lower / upper, each
    /// solved in closed form; the best feasible one. Independent of Clarabel and of the
    /// polish's active-set guess.
    fn brute(level: &Level) -> Joints {
        let mut best: Option<(f64, Joints)> = None;
        for code in 0..3usize.pow(N_JOINTS as u32) {
            let mut st = [0i8; N_JOINTS];
            let mut c = code;
            for s in st.iter_mut() {
                *s = (c % 3) as i8 - 1;
                c /= 3;
            }
            // Each face's own minimiser, judged by the objective and feasibility only.
            if let Some(x) = reduced(level, &st) {
                let f = 0.5 * (x.transpose() * level.p * x)[0] + level.c.dot(&x);
                if best.as_ref().is_none_or(|(bf, _)| f < *bf - 1e-15) {
                    best = Some((f, x));
                }
            }
        }
        best.expect("a feasible assignment").1
    }

    /// The face's own minimiser (the reduced KKT solve the polish uses), if feasible:
    /// judged here by feasibility and the objective only, not by its multipliers.
    fn reduced(level: &Level, st: &[i8; N_JOINTS]) -> Option<Joints> {
        let (x, _) = level.face(st)?;
        let ok_bounds =
            (0..N_JOINTS).all(|i| x[i] >= level.lb[i] - 1e-12 && x[i] <= level.ub[i] + 1e-12);
        let ok_eq = level.eq.is_none_or(|(e, y)| (e * x - y).amax() < 1e-9);
        (ok_bounds && ok_eq).then_some(x)
    }

    fn random_level_data(seed: u64) -> (Mat55, Joints, Joints, Joints) {
        // A small deterministic generator: the test needs spread, not statistics.
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut r = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let a = SMatrix::<f64, 3, N_JOINTS>::from_fn(|_, _| r());
        let p = a.transpose() * a + Mat55::identity() * 1e-2;
        let c = Joints::from_fn(|_, _| 3.0 * r());
        let lb = Joints::from_fn(|_, _| -0.2 - r().abs());
        let ub = Joints::from_fn(|_, _| 0.2 + r().abs());
        (p, c, lb, ub)
    }

    #[test]
    fn polished_levels_match_brute_force() {
        let (mut active, mut polished, mut worst_interior) = (0, 0, 0.0f64);
        for seed in 0..120 {
            let (p, c, lb, ub) = random_level_data(seed);
            let l1 = Level {
                p: &p,
                c: &c,
                eq: None,
                lb: &lb,
                ub: &ub,
            };
            let (x, how) = l1.solve(1).unwrap();
            let b = brute(&l1);
            assert!((x - b).amax() < 1e-12, "seed {seed}: {x} vs {b} ({how:?})");
            if (0..N_JOINTS).any(|i| b[i] <= lb[i] + 1e-12 || b[i] >= ub[i] - 1e-12) {
                active += 1;
            }
            // Level 2 with an equality that a point inside the box satisfies.
            let e = SMatrix::<f64, 3, N_JOINTS>::from_fn(|i, j| {
                ((i * 7 + j * 3 + seed as usize) % 5) as f64 - 2.0
            });
            let inside = (lb + ub) * 0.5
                + (ub - lb).component_mul(&Joints::from_fn(|i, _| 0.3 * ((i as f64) - 2.0) / 2.0));
            let y = e * inside;
            let l2 = Level {
                p: &p,
                c: &c,
                eq: Some((&e, &y)),
                lb: &lb,
                ub: &ub,
            };
            let (x2, how2) = l2.solve(2).unwrap();
            let b2 = brute(&l2);
            assert!(
                (x2 - b2).amax() < 1e-12,
                "seed {seed} level 2: {x2} vs {b2} ({how2:?})"
            );
            polished +=
                usize::from(how == Solution::Polished) + usize::from(how2 == Solution::Polished);
            // The solver's path on its own (solve() may settle a case by its closed-form
            // guesses first): the interior point polished on the active set it found.
            for (l, b, lvl) in [(&l1, b, 1), (&l2, b2, 2)] {
                let raw = l.interior(lvl).unwrap();
                let x = l
                    .polish(&raw)
                    .expect("the polish accepts the solver's active set");
                assert!(
                    (x - b).amax() < 1e-12,
                    "seed {seed} level {lvl}: polish {x} vs {b}"
                );
                // The interior point alone is off by up to ~1e-9 here: the polish is what
                // brings these to rounding.
                worst_interior = worst_interior.max((raw - b).amax());
            }
        }
        assert!(
            worst_interior > 1e-12,
            "the interior point alone already matched: {worst_interior:e}"
        );
        // The data must exercise the bounds, or the comparison proves little.
        assert!(
            active > 30,
            "only {active} of 120 cases had an active bound"
        );
        assert!(polished == 240, "polished {polished} of 240");
    }

    use crate::geometry::so3;
    use crate::robot::{Controller, ControllerConfig, ControllerKind, Feedforward};
    use proptest::prelude::*;

    fn controller(kind: ControllerKind) -> Controller {
        Controller::new(ControllerConfig {
            kind,
            ..ControllerConfig::default()
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Nothing active, away from singularities: the pseudo-inverse controller's speeds
        /// (the module docs' argument), to 1e-9 rad/s.
        #[test]
        fn equals_the_pseudo_inverse_when_no_bound_is_active(
            q in prop::array::uniform5(-0.5f64..0.5),
            dp in prop::array::uniform3(-0.01f64..0.01),
            dr in prop::array::uniform3(-0.05f64..0.05),
        ) {
            let m = TeleopMan::default();
            let q = TeleopMan::HOME + Joints::from(q);
            let kin = m.kinematics(&q);
            let p_sd = kin.pose.p + Vector3::from(dp);
            let r_sd = so3::exp(&Vector3::from(dr)) * kin.pose.r;
            let ff = Feedforward::default();
            let pinv = controller(ControllerKind::PseudoInverse);
            let (qd_pinv, st) = pinv.joint_velocity(&kin, &p_sd, &r_sd, &ff);
            prop_assume!(st.damping == 0.0);
            let (lb, ub) = speed_box(&m.into(), &q, pinv.config.dt);
            // Inactive by a margin, so the case is the one the claim is about.
            prop_assume!((0..N_JOINTS).all(|i| qd_pinv[i] > lb[i] + 1e-3 && qd_pinv[i] < ub[i] - 1e-3));
            let c = &pinv.config;
            let t = super::super::controller::Task::new(c, &kin, &p_sd, &r_sd, &ff);
            let (qd, how) = joint_velocity(&kin.jacobian, &t.v, &t.w, t.lambda, c.damping_orientation, &lb, &ub).unwrap();
            prop_assert_eq!(how, [Solution::Polished; 2]);
            prop_assert!((qd - qd_pinv).amax() < 1e-9, "{} vs {}", qd, qd_pinv);
        }

        /// Any target, any start inside the limits: every step stays inside the position
        /// limits and under the speed limits, per joint.
        #[test]
        fn limits_hold_per_joint(
            q in prop::array::uniform5(-1.0f64..1.0),
            dp in prop::array::uniform3(-0.3f64..0.3),
            dr in prop::array::uniform3(-3.0f64..3.0),
        ) {
            let m = TeleopMan::default();
            let mut q = m.clamp(&(TeleopMan::HOME + Joints::from(q) * 2.0));
            let kin = m.kinematics(&q);
            let p_sd = kin.pose.p + Vector3::from(dp);
            let r_sd = so3::exp(&Vector3::from(dr)) * kin.pose.r;
            let c = controller(ControllerKind::HierarchicalQp);
            for _ in 0..30 {
                let before = q;
                let st = c.step(&m.into(), &mut q, &p_sd, &r_sd);
                prop_assert!(!st.qp_fallback);
                for i in 0..N_JOINTS {
                    prop_assert!(q[i] >= m.q_min[i] && q[i] <= m.q_max[i]);
                    prop_assert!((q[i] - before[i]).abs() <= m.qd_max[i] * c.config.dt * (1.0 + 1e-9));
                }
            }
        }
    }

    /// The target moves at 0.05 m/s and turns about the base z axis at 5 rad/s: only the
    /// wrist yaw q4 can follow the turn (q1 belongs to the position), and it is limited to
    /// 3 rad/s. Returns the largest position error over 0.4 s and the final q.
    fn track(kind: ControllerKind, model: &TeleopMan) -> (f64, Joints) {
        let c = controller(kind);
        let start = model.fk(&TeleopMan::HOME);
        let mut q = TeleopMan::HOME;
        let mut worst: f64 = 0.0;
        for k in 1..=400 {
            let t = k as f64 * c.config.dt;
            let p_sd = start.p + Vector3::new(0.0, 0.05, 0.02) * t;
            let r_sd = so3::exp(&(Vector3::z() * (5.0 * t))) * start.r;
            let st = c.step(&(*model).into(), &mut q, &p_sd, &r_sd);
            assert!(!st.qp_fallback);
            worst = worst.max((model.fk(&q).p - p_sd).norm());
        }
        (worst, q)
    }

    #[test]
    fn a_saturated_wrist_costs_orientation_not_position() {
        let limited = TeleopMan::default();
        let free = TeleopMan {
            q_min: Joints::repeat(-1e9),
            q_max: Joints::repeat(1e9),
            qd_max: Joints::repeat(1e9),
            ..limited
        };
        let (e_free, q_free) = track(ControllerKind::PseudoInverse, &free);
        let (e_qp, q_qp) = track(ControllerKind::HierarchicalQp, &limited);
        let (e_pinv, _) = track(ControllerKind::PseudoInverse, &limited);
        // The position joints move exactly as without limits; the wrist falls behind.
        assert!(
            (e_qp - e_free).abs() < 1e-12,
            "QP {e_qp} vs unconstrained {e_free}"
        );
        assert!((q_qp.fixed_rows::<3>(0) - q_free.fixed_rows::<3>(0)).amax() < 1e-12);
        // q4 ramps up with the error and then runs at its 3 rad/s for most of the 0.4 s.
        assert!(
            q_qp[3] <= 3.0 * 0.4 && q_qp[3] > 1.1,
            "q4 at its speed limit: {}",
            q_qp[3]
        );
        assert!(
            q_free[3] > 1.8,
            "the unconstrained wrist follows the turn: {}",
            q_free[3]
        );
        // The common speed scale gives the position up: the case exercises the limit.
        assert!(
            e_pinv > 5.0 * e_free,
            "pinv {e_pinv} vs unconstrained {e_free}"
        );
    }

    #[test]
    fn a_position_limit_is_met_exactly_and_held() {
        let m = TeleopMan::default();
        let c = controller(ControllerKind::HierarchicalQp);
        // Turn the wrist yaw past q4's upper limit 2.9 rad, position held.
        let home = m.fk(&TeleopMan::HOME);
        let r_sd = so3::exp(&(Vector3::z() * 3.1)) * home.r;
        let mut q = TeleopMan::HOME;
        q[3] = 2.5;
        let mut hit = None;
        for k in 0..300 {
            let st = c.step(&m.into(), &mut q, &home.p, &r_sd);
            assert!(q[3] <= m.q_max[3]);
            if st.at_limit & (1 << 3) != 0 && hit.is_none() {
                hit = Some(k);
            }
            assert!((m.fk(&q).p - home.p).norm() < 1e-12);
        }
        assert!(hit.is_some(), "q4 never reached its limit");
        assert_eq!(q[3], m.q_max[3]);
    }
}
