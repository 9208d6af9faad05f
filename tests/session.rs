//! The session engine: determinism, clutching, bad input, measured joints, shared input.

use iom_viz::geometry::so3;
use iom_viz::geometry::{EpdmAxis, Method};
use iom_viz::robot::{Configuration, Joints, TeleopMan};
use iom_viz::session::script::{free_motion, rotations};
use iom_viz::session::{
    MasterSample, RecordBuffer, Session, SessionConfig, SessionError, SlaveMode, StepRecord,
};

const ALL: [Method; 4] = [
    Method::Iom,
    Method::IomPaper,
    Method::Dmm,
    Method::Epdm(EpdmAxis::X),
];

fn record_run(steps: usize) -> RecordBuffer {
    let script = rotations(Configuration::Two);
    let mut s = Session::new(SessionConfig::default(), &ALL, script.q0).unwrap();
    let mut rec = RecordBuffer::new(ALL.len(), steps);
    for k in 0..steps {
        s.step_with(&script.sample(k as f64 * 1e-3), &mut rec)
            .unwrap();
    }
    rec
}

fn bits(r: &StepRecord) -> Vec<u64> {
    let mut v = vec![r.t.to_bits()];
    for x in r
        .p_m
        .iter()
        .chain(r.r_m.coords.iter())
        .chain(r.p_sd.iter())
        .chain(r.r_sd.coords.iter())
        .chain(r.p_s.iter())
        .chain(r.r_s.coords.iter())
        .chain(r.q.iter())
        .chain(r.q_cmd.iter())
        .chain(r.kappa.iter())
        .chain(r.e_track.iter())
        .chain(r.e_bias.iter())
        .chain(r.kappa_bar.iter())
    {
        v.push(x.to_bits());
    }
    v.push(r.theta_min.map(f64::to_bits).unwrap_or(u64::MAX));
    v
}

#[test]
fn same_input_gives_bit_identical_output() {
    let a = record_run(3000);
    let b = record_run(3000);
    assert_eq!(a.dropped, 0);
    for lane in 0..ALL.len() {
        assert_eq!(a.lane(lane).len(), 3000);
        for (x, y) in a.lane(lane).iter().zip(b.lane(lane)) {
            assert_eq!(bits(x), bits(y));
            assert_eq!(x.status, y.status);
        }
    }
    // And the lanes really differ from each other (the test would be empty otherwise).
    assert_ne!(bits(&a.lane(0)[2999]), bits(&a.lane(2)[2999]));
}

#[test]
fn every_lane_sees_the_same_master_input() {
    let rec = record_run(500);
    for k in 0..500 {
        let m0 = &rec.lane(0)[k];
        for lane in 1..ALL.len() {
            let m = &rec.lane(lane)[k];
            assert_eq!(m.p_m, m0.p_m);
            assert_eq!(m.r_m, m0.r_m);
        }
    }
}

#[test]
fn first_sample_clutches_master_onto_slave() {
    let script = free_motion();
    let mut s = Session::new(SessionConfig::default(), &[Method::Dmm], script.q0).unwrap();
    s.step(&script.sample(0.0)).unwrap();
    let r = *s.lanes()[0].last().unwrap();
    let home = TeleopMan::default().fk(&TeleopMan::HOME);
    assert!((r.p_m - home.p).norm() < 1e-15);
    assert!(so3::distance(&r.r_m, &home.r) < 1e-15);
    assert!(r.tracking_error() < 1e-12);
}

#[test]
fn reclutch_recaptures_offsets_after_placing_the_slave() {
    let script = free_motion();
    let mut s = Session::new(SessionConfig::default(), &[Method::Iom], script.q0).unwrap();
    for k in 0..2000 {
        s.step(&script.sample(k as f64 * 1e-3)).unwrap();
    }
    let q = Configuration::Three.joints();
    s.set_joints(0, q).unwrap();
    s.reclutch();
    let sample = script.sample(2.0);
    s.step(&sample).unwrap();
    let r = *s.lanes()[0].last().unwrap();
    let placed = TeleopMan::default().fk(&q);
    assert!((r.p_m - placed.p).norm() < 1e-12);
    assert!(so3::distance(&r.r_m, &placed.r) < 1e-12);
    // Without a re-clutch the master would map to where the old offsets put it.
    let mut s2 = Session::new(SessionConfig::default(), &[Method::Iom], script.q0).unwrap();
    for k in 0..2000 {
        s2.step(&script.sample(k as f64 * 1e-3)).unwrap();
    }
    s2.set_joints(0, q).unwrap();
    s2.step(&sample).unwrap();
    let r2 = *s2.lanes()[0].last().unwrap();
    assert!(so3::distance(&r2.r_m, &placed.r) > 0.5);
}

#[test]
fn bad_input_is_refused_and_changes_nothing() {
    let script = free_motion();
    let mut s = Session::new(SessionConfig::default(), &[Method::Iom], script.q0).unwrap();
    s.step(&script.sample(0.0)).unwrap();
    let before = s.clone();
    let mut bad = script.sample(0.001);
    bad.p.x = f64::NAN;
    assert!(matches!(
        s.step(&bad),
        Err(SessionError::NonFiniteSample { .. })
    ));
    assert_eq!(s, before);
    assert!(MasterSample::from_parts(0.0, [0.0; 3], [0.0; 4]).is_err());
    assert!(MasterSample::from_parts(f64::INFINITY, [0.0; 3], [1.0, 0.0, 0.0, 0.0]).is_err());
    assert!(MasterSample::from_parts(0.0, [0.0; 3], [1.0, 0.0, 0.0, 0.0]).is_ok());
    assert!(matches!(
        s.set_joints(3, TeleopMan::HOME),
        Err(SessionError::NoSuchLane { index: 3, lanes: 1 })
    ));
    let mut q = TeleopMan::HOME;
    q[2] = f64::NAN;
    assert!(s.set_joints(0, q).is_err());
    assert!(Session::new(SessionConfig::default(), &[], TeleopMan::HOME).is_err());
}

#[test]
fn measured_mode_reports_the_command_but_keeps_the_measured_joints() {
    let script = rotations(Configuration::One);
    let mut s = Session::new(SessionConfig::default(), &[Method::Dmm], script.q0).unwrap();
    s.set_mode(0, SlaveMode::Measured).unwrap();
    s.step(&script.sample(0.0)).unwrap();
    let measured: Joints = Configuration::One.joints();
    for k in 1..1500 {
        s.set_joints(0, measured).unwrap();
        s.step(&script.sample(k as f64 * 1e-3)).unwrap();
    }
    let r = s.lanes()[0].last().unwrap();
    assert_eq!(r.q, measured);
    assert_ne!(
        r.q_cmd, measured,
        "the master is rotating: the command must move"
    );
}

#[test]
fn reset_gives_the_state_of_a_new_session() {
    let script = rotations(Configuration::Two);
    let fresh = Session::new(SessionConfig::default(), &ALL, script.q0).unwrap();
    let mut s = fresh.clone();
    for k in 0..300 {
        s.step(&script.sample(k as f64 * 1e-3)).unwrap();
    }
    s.reset(script.q0).unwrap();
    assert_eq!(s, fresh);
}

#[test]
fn a_degenerate_iom_case_is_reported_and_stays_finite() {
    use iom_viz::geometry::{Degeneracy, Rot};
    let home = TeleopMan::default().fk(&TeleopMan::HOME);
    let mut s = Session::new(
        SessionConfig::default(),
        &[Method::Iom, Method::Dmm],
        TeleopMan::HOME,
    )
    .unwrap();
    let rest = MasterSample {
        t: 0.0,
        p: home.p,
        r: Rot::identity(),
    };
    s.step(&rest).unwrap();
    // A jump by π about y (⊥ κ = x): R_mᵀR_s is a half-turn ⊥ κ, the degenerate set.
    let flipped = MasterSample {
        t: 0.001,
        p: home.p,
        r: so3::exp(&nalgebra::Vector3::new(0.0, std::f64::consts::PI, 0.0)),
    };
    s.step(&flipped).unwrap();
    let r = *s.lanes()[0].last().unwrap();
    assert_eq!(r.status, Degeneracy::Degenerate);
    for lane in 0..2 {
        for k in 0..500 {
            let mut m = flipped;
            m.t += k as f64 * 1e-3;
            s.step(&m).unwrap();
        }
        let r = s.lanes()[lane].last().unwrap();
        assert!(r.q.iter().all(|x| x.is_finite()));
        assert!(r.r_s.coords.iter().all(|x| x.is_finite()));
        assert!(r.tracking_error().is_finite());
    }
    let mut bad = s.config().controller;
    bad.dt = 0.0;
    assert!(s.set_controller(bad).is_err());
}
