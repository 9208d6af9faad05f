//! The session engine on a URDF arm (the SO-100): the same mapping, κ from the chain's
//! Jacobian, both controllers, and the singular configurations reported, not hidden.

use iom_viz::geometry::so3;
use iom_viz::geometry::{EpdmAxis, Method};
use iom_viz::robot::urdf::{ChainSpec, chain_from_urdf};
use iom_viz::robot::{ControllerConfig, ControllerKind, Joints, RobotModel, UrdfArm};
use iom_viz::session::driver::{Drive, ScriptChoice, Sim};
use iom_viz::session::script::free_motion;
use iom_viz::session::{RecordBuffer, Session, SessionConfig, StepRecord};

const SO100: &str = include_str!("../assets/robots/so100/so100.urdf");

fn so100() -> RobotModel {
    let chain = chain_from_urdf(SO100, &ChainSpec::default()).expect("the SO-100 loads");
    UrdfArm::new(chain, "assets/robots/so100/so100.urdf").into()
}

fn config(kind: ControllerKind) -> SessionConfig {
    let model = so100();
    let mut c = SessionConfig {
        controller: ControllerConfig::default().sized_for(&model),
        model,
        ..SessionConfig::default()
    };
    c.controller.kind = kind;
    c
}

/// The free-motion script (Figs. 6/7) on the SO-100, scaled down to its size: the master
/// moves about the home pose by a third of the Teleop-Man's amplitude and turns as much.
fn run(kind: ControllerKind, methods: &[Method], steps: usize) -> (Session, RecordBuffer) {
    let cfg = config(kind);
    let home = cfg.model.home();
    let script = free_motion();
    let mut s = Session::new(cfg, methods, home).unwrap();
    let mut rec = RecordBuffer::new(methods.len(), steps);
    let p0 = script.sample(0.0).p;
    for k in 0..steps {
        let mut m = script.sample(k as f64 * 1e-3);
        m.p = p0 + (m.p - p0) / 3.0;
        s.step_with(&m, &mut rec).unwrap();
    }
    (s, rec)
}

#[test]
fn iom_on_the_so100_discards_only_the_chains_kappa() {
    let methods = [Method::Iom, Method::Dmm, Method::Epdm(EpdmAxis::X)];
    let (s, rec) = run(ControllerKind::PseudoInverse, &methods, 4000);
    let model = s.config().model.clone();
    let chain = &model.urdf().unwrap().chain;
    let mut q_before = model.home();
    let (mut worst_axis, mut discarded) = (0.0f64, 0.0f64);
    for r in rec.lane(0) {
        // κ is the chain's own at the joints the step started from (not eq 27).
        let k = chain.kappa(&q_before).unwrap();
        assert!((r.kappa.into_inner() - k.into_inner()).norm() < 1e-12);
        assert!(!r.kappa_singular);
        // IOM's R_sd is on γ(θ) = R_m exp(θκ): what it discards is a rotation about κ.
        let d = r.e_bias.norm();
        if d > 1e-3 {
            discarded = discarded.max(d);
            worst_axis = worst_axis.max(r.e_bias.cross(&r.kappa).norm() / d);
        }
        q_before = r.q;
    }
    assert!(discarded > 0.05, "the run turns about κ: {discarded} rad");
    assert!(worst_axis < 1e-9, "IOM discarded off κ: {worst_axis}");
    // The desired pose is reachable: IOM's tracking error is well below DMM's, whose
    // targets turn about κ, and the position follows the master (the primary task).
    let mean = |lane: usize| {
        let l = rec.lane(lane);
        l.iter().map(StepRecord::tracking_error).sum::<f64>() / l.len() as f64
    };
    let (iom, dmm) = (mean(0), mean(1));
    assert!(iom < 0.2 * dmm, "IOM {iom} vs DMM {dmm}");
    let worst_p = rec.lane(0)[500..]
        .iter()
        .map(|r| (r.p_s - r.p_sd).norm())
        .fold(0.0, f64::max);
    assert!(worst_p < 5e-3, "position error {worst_p} m");
    // Every joint stays inside the URDF's limits.
    let (lo, hi) = (model.q_min(), model.q_max());
    for lane in 0..methods.len() {
        for r in rec.lane(lane) {
            for i in 0..5 {
                assert!(
                    r.q[i] >= lo[i] && r.q[i] <= hi[i],
                    "lane {lane} q{i} {}",
                    r.q[i]
                );
            }
        }
    }
}

#[test]
fn the_bounded_controller_drives_the_so100_within_its_speed_limits() {
    let (s, rec) = run(ControllerKind::HierarchicalQp, &[Method::Iom], 3000);
    let model = &s.config().model;
    let qd_max = model.qd_max();
    let mut q = model.home();
    for r in rec.lane(0) {
        assert!(!r.controller.qp_fallback);
        for i in 0..5 {
            assert!((r.q[i] - q[i]).abs() <= qd_max[i] * 1e-3 * (1.0 + 1e-9));
        }
        q = r.q;
    }
    let (_, pinv) = run(ControllerKind::PseudoInverse, &[Method::Iom], 3000);
    // Nothing saturates in this run, so the two controllers agree closely.
    let diff = rec
        .lane(0)
        .iter()
        .zip(pinv.lane(0))
        .map(|(a, b)| (a.q - b.q).amax())
        .fold(0.0, f64::max);
    assert!(diff < 1e-6, "QP vs pseudo-inverse {diff} rad");
}

/// An elbow arm with a yaw–pitch wrist at the tip: stretched (elbow q3 = 0) its tip
/// cannot move along the arm, so J_p loses rank and κ is not defined.
const ELBOW_ARM: &str = r#"<robot name="elbow">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/><link name="tip"/>
  <joint name="yaw" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2"/></joint>
  <joint name="shoulder" type="revolute"><parent link="l1"/><child link="l2"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" velocity="2"/></joint>
  <joint name="elbow" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="0.5" velocity="2"/></joint>
  <joint name="wrist_yaw" type="revolute"><parent link="l3"/><child link="l4"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="3"/></joint>
  <joint name="wrist_pitch" type="revolute"><parent link="l4"/><child link="tip"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" velocity="3"/></joint>
</robot>"#;

#[test]
fn a_singular_configuration_holds_kappa_and_says_so() {
    let chain = chain_from_urdf(ELBOW_ARM, &ChainSpec::default()).unwrap();
    let model: RobotModel = UrdfArm::new(chain, "elbow").into();
    let mut q = model.home();
    assert!(model.kappa(&q).is_ok());
    q[2] = 0.0;
    assert!(
        model.kappa(&q).is_err(),
        "expected a singular configuration"
    );
    let cfg = SessionConfig {
        model: model.clone(),
        ..SessionConfig::default()
    };
    let mut s = Session::new(cfg, &[Method::Iom], model.home()).unwrap();
    let pose = model.fk(&model.home()).unwrap();
    let sample = iom_viz::session::MasterSample {
        t: 0.0,
        p: pose.p,
        r: pose.r,
    };
    s.step(&sample).unwrap();
    let held = s.lanes()[0].last().unwrap().kappa;
    assert!(!s.lanes()[0].last().unwrap().kappa_singular);
    s.set_joints(0, q).unwrap();
    let mut rec = RecordBuffer::new(1, 1);
    s.step_with(
        &iom_viz::session::MasterSample { t: 1e-3, ..sample },
        &mut rec,
    )
    .unwrap();
    let r = rec.lane(0)[0];
    assert!(r.kappa_singular);
    assert_eq!(r.kappa, held);
    assert!(r.r_sd.coords.iter().all(|x| x.is_finite()));
    assert!(r.q.iter().all(|x| x.is_finite()));
    // The singular set is a set of measure zero: the next step has left it and κ is the
    // chain's again.
    s.step(&iom_viz::session::MasterSample { t: 2e-3, ..sample })
        .unwrap();
    let next = s.lanes()[0].last().unwrap();
    if model.kappa(&r.q).is_ok() {
        assert!(!next.kappa_singular);
    }
}

#[test]
fn the_simulator_switches_arms_and_scripts_start_at_the_arms_home() {
    let mut sim = Sim::new(SessionConfig::default(), &[Method::Iom]).unwrap();
    sim.advance(0.05, &mut ());
    let so = so100();
    sim.set_config(
        SessionConfig {
            model: so.clone(),
            ..SessionConfig::default()
        },
        &[Method::Iom, Method::Dmm],
    )
    .unwrap();
    assert_eq!(sim.steps(), 0);
    assert_eq!(sim.home, so.home());
    for lane in sim.session().lanes() {
        assert_eq!(lane.joints(), so.home());
    }
    sim.set_drive(Drive::Script(ScriptChoice::FreeMotion));
    assert_eq!(sim.session().lanes()[0].joints(), so.home());
    sim.paused = false;
    sim.advance(0.2, &mut ());
    assert!(sim.steps() > 100);
    let q = sim.session().lanes()[0].joints();
    assert!(q.iter().all(|x| x.is_finite()) && q != so.home());
    // The same arm with other speed limits keeps the joints (a tuning change).
    let faster = so.with_qd_max(Joints::repeat(2.0));
    sim.set_config(
        SessionConfig {
            model: faster,
            ..SessionConfig::default()
        },
        &[Method::Iom, Method::Dmm],
    )
    .unwrap();
    assert_eq!(sim.session().lanes()[0].joints(), q);
    assert!(so3::distance(&sim.session().lanes()[0].pose().r, &so.fk(&q).unwrap().r) < 1e-15);
}

#[test]
fn the_controller_is_sized_for_the_arm() {
    let so = so100();
    let tm = RobotModel::default();
    // The Teleop-Man's own parameters are the defaults, bit for bit.
    assert_eq!(
        ControllerConfig::default().sized_for(&tm),
        ControllerConfig::default()
    );
    let sized = ControllerConfig::default().sized_for(&so);
    let s = so.reach() / iom_viz::robot::model::REFERENCE_REACH;
    assert!(s > 0.2 && s < 0.8, "the SO-100 is smaller: {s}");
    assert!((sized.damping_max - 0.05 * s).abs() < 1e-15);
    assert!((sized.manipulability_threshold - 0.01 * s.powi(3)).abs() < 1e-15);
    // At home the SO-100 is regular, so the sized controller does not damp it there.
    let (_, rec) = run(ControllerKind::PseudoInverse, &[Method::Iom], 1);
    assert_eq!(rec.lane(0)[0].controller.damping, 0.0);
}
