//! Unit tests of the driver.

use nalgebra::Vector3;

use super::*;
use crate::geometry::so3;
use crate::robot::Configuration;
use crate::session::RecordBuffer;

fn sim(methods: &[Method]) -> Sim {
    Sim::new(SessionConfig::default(), methods).unwrap()
}

#[test]
fn steps_follow_simulated_time_not_frames() {
    let mut s = sim(&[Method::Iom]);
    // 60 fps for one second at speed 1: 1000 steps, whatever the split per frame.
    let mut total = 0;
    for _ in 0..60 {
        total += s.advance(1.0 / 60.0, &mut ());
    }
    assert_eq!(total, 1000);
    assert_eq!(s.steps(), 1000);
    assert!((s.time() - 1.0).abs() < 1e-12);
    // An uneven frame rate gives the same count.
    let mut s2 = sim(&[Method::Iom]);
    let mut t2 = 0;
    for k in 0..100 {
        t2 += s2.advance(if k % 2 == 0 { 0.004 } else { 0.016 }, &mut ());
    }
    assert_eq!(t2, 1000);
}

#[test]
fn speed_scales_the_steps_and_the_cap_stops_a_spiral() {
    let mut s = sim(&[Method::Iom]);
    s.set_speed(2.0);
    assert_eq!(s.advance(0.05, &mut ()), 100);
    s.set_speed(0.5);
    assert_eq!(s.advance(0.05, &mut ()), 25);
    s.set_speed(100.0);
    assert_eq!(s.speed(), SPEED_RANGE.1);
    s.set_speed(f64::NAN);
    assert_eq!(s.speed(), SPEED_RANGE.1);
    // A 2 s frame at speed 1 takes the cap and drops the rest; the next frame is
    // normal again.
    s.set_speed(1.0);
    assert_eq!(s.advance(2.0, &mut ()), DEFAULT_MAX_STEPS_PER_FRAME);
    assert!((s.dropped() - (2.0 - 0.25)).abs() < 1e-9, "{}", s.dropped());
    assert_eq!(s.advance(0.016, &mut ()), 16);
    assert_eq!(s.advance(-1.0, &mut ()), 0);
    assert_eq!(s.advance(f64::INFINITY, &mut ()), 0);
}

#[test]
fn pause_and_single_step() {
    let mut s = sim(&[Method::Iom]);
    s.paused = true;
    assert_eq!(s.advance(0.1, &mut ()), 0);
    assert_eq!(s.steps(), 0);
    let mut n = 0;
    assert!(s.single_step(&mut |_: usize, _: &StepRecord| n += 1));
    assert_eq!(n, 1);
    assert_eq!(s.steps(), 1);
    // Time paused is not owed later.
    s.paused = false;
    assert_eq!(s.advance(0.003, &mut ()), 3);
}

#[test]
fn seek_gives_the_state_playing_gives() {
    for choice in [
        ScriptChoice::FreeMotion,
        ScriptChoice::Rotations(Configuration::Three),
    ] {
        let mut a = sim(&SIDE_BY_SIDE);
        a.set_drive(Drive::Script(choice));
        a.paused = false;
        // Play 2.5 s in irregular frames.
        let frames: [f64; 4] = [0.013, 0.021, 0.008, 0.017];
        let mut i = 0;
        while a.time() < 2.5 - 1e-9 {
            let dt = frames[i % 4].min(2.5 - a.time());
            a.advance(dt, &mut ());
            i += 1;
        }
        let mut b = sim(&SIDE_BY_SIDE);
        b.set_drive(Drive::Script(choice));
        // Put b somewhere else first: seeking must not depend on the past.
        b.paused = false;
        b.advance(0.2, &mut ());
        b.reclutch();
        b.advance(0.1, &mut ());
        let mut rec = RecordBuffer::new(3, 3000);
        b.seek(a.time(), &mut rec);
        assert_eq!(a.steps(), b.steps());
        assert_eq!(rec.lane(0).len() as u64, b.steps());
        for lane in 0..3 {
            let (la, lb) = (&a.session().lanes()[lane], &b.session().lanes()[lane]);
            assert_eq!(la.joints(), lb.joints(), "{choice:?} lane {lane}");
            assert_eq!(la.last(), lb.last());
            assert_eq!(rec.lane(lane).last(), lb.last());
        }
        assert_eq!(a.summaries(), b.summaries());
        // Seeking back to 0 is the state right after choosing the script.
        b.seek(0.0, &mut ());
        assert_eq!(b.steps(), 0);
        assert!(b.last().is_none());
        assert_eq!(
            b.session().lanes()[0].joints(),
            choice.script().q0,
            "slaves back at q0"
        );
    }
}

#[test]
fn a_script_stops_at_its_end() {
    let mut s = sim(&[Method::Iom]);
    s.set_drive(Drive::Script(ScriptChoice::FreeMotion));
    assert!(s.paused, "a new script waits for play");
    let d = ScriptChoice::FreeMotion.script().duration();
    s.seek(d - 0.01, &mut ());
    s.paused = false;
    let n = s.advance(0.2, &mut ());
    assert_eq!(n, 10);
    assert!(s.finished() && s.paused);
    assert!(!s.single_step(&mut ()));
    s.seek(f64::NAN, &mut ());
    assert_eq!(s.steps(), 0);
}

#[test]
fn side_by_side_lanes_get_the_same_master_input() {
    let mut s = sim(&SIDE_BY_SIDE);
    s.set_drive(Drive::Script(ScriptChoice::Rotations(Configuration::Two)));
    s.paused = false;
    let mut raw: Vec<Vec<(f64, Vector3<f64>, Rot)>> = vec![Vec::new(); 3];
    let mut biases = Vec::new();
    // 10 s: into the combined rotations, where the methods' slaves part (before them,
    // each single-axis turn is either reachable or purely about κ for every method).
    for _ in 0..200 {
        s.advance(0.05, &mut |lane: usize, r: &StepRecord| {
            raw[lane].push((r.t, r.p_m, r.r_m))
        });
    }
    for l in s.session().lanes() {
        biases.push(*l.bias());
    }
    assert_eq!(raw[0].len(), 10_000);
    // Undo each lane's eq 30 offsets: every lane saw the script's raw master at
    // each t.
    let script = ScriptChoice::Rotations(Configuration::Two).script();
    for (lane, recs) in raw.iter().enumerate() {
        for (k, (t, p, r)) in recs.iter().enumerate() {
            assert_eq!(*t, k as f64 * 1e-3);
            let m = script.sample(*t);
            let (pr, rr) = biases[lane].raw_from_compensated(p, r);
            assert!((pr - m.p).norm() < 1e-12, "k {k} lane {lane}");
            assert!(so3::distance(&rr, &m.r) < 1e-12, "k {k} lane {lane}");
        }
    }
    // ... and the slaves differ (each its own), far beyond rounding: IOM's and DMM's
    // targets differ only at second order in the unreachable part here (measured 7.5e-5).
    let q = |i: usize| s.session().lanes()[i].joints();
    assert!((q(0) - q(1)).norm() > 1e-6);
    assert_eq!(s.summaries().len(), 3);
    assert!(s.summaries().iter().all(|x| x.steps == 10_000));
}

#[test]
fn manual_master_moves_the_slave_and_iom_stays_on_gamma() {
    let mut s = sim(&SIDE_BY_SIDE);
    s.advance(0.01, &mut ());
    let (p0, r0) = s.master_world();
    let pose0 = s.session().slave_pose(0).unwrap();
    // After the first clutch the compensated master is the slave's pose.
    assert!((p0 - pose0.p).norm() < 1e-12);
    assert!(so3::distance(&r0, &pose0.r) < 1e-12);
    let target_p = p0 + Vector3::new(0.05, -0.03, 0.04);
    let target_r = so3::exp(&Vector3::new(0.3, -0.2, 0.4)) * r0;
    s.set_master_world(target_p, target_r);
    let (p1, r1) = s.master_world();
    assert!((p1 - target_p).norm() < 1e-12);
    assert!(so3::distance(&r1, &target_r) < 1e-12);
    let mut worst: f64 = 0.0;
    for _ in 0..60 {
        s.advance(1.0 / 30.0, &mut |lane: usize, r: &StepRecord| {
            if lane == 0 {
                worst = worst.max(r.kappa_misalignment().unwrap_or(0.0));
            }
        });
    }
    assert!(worst <= 1e-9, "IOM κ misalignment {worst}");
    assert!(s.summaries()[0].kappa_max <= 1e-9);
    let last = s.last().unwrap();
    assert!(
        (last.p_s - target_p).norm() < 1e-3,
        "{}",
        (last.p_s - target_p).norm()
    );
    assert!(last.tracking_error() < 1e-3, "{}", last.tracking_error());
    assert!(so3::distance(&last.r_s, &pose0.r) > 0.1, "R_s followed");
    // DMM asks for R_m itself, which needs the missing rotation about κ = x: the
    // 5-DoF wrist cannot follow.
    assert!(
        s.summaries()[1].tracking_now > 0.05,
        "{:?}",
        s.summaries()[1]
    );
    assert_eq!(s.summaries()[1].kappa_steps, 0, "DMM discards nothing");
    assert!(s.summaries()[0].kappa_steps > 0);
}

#[test]
fn reclutch_maps_the_current_master_to_the_current_slave() {
    let mut s = sim(&[Method::Iom]);
    s.advance(0.01, &mut ());
    let (p0, r0) = s.master_world();
    s.set_master_world(p0 + Vector3::new(0.0, 0.0, 0.05), r0);
    s.advance(0.5, &mut ());
    let slave = s.session().slave_pose(0).unwrap();
    let raw = s.master_raw();
    s.reclutch();
    s.single_step(&mut ());
    let b = s.session().lanes()[0].bias();
    assert!((b.p_m0 - raw.0).norm() < 1e-15);
    assert!((b.p_s0 - slave.p).norm() < 1e-15);
    // The master now maps onto where the slave was: the slave stays put.
    let (pm, _) = s.master_world();
    assert!((pm - slave.p).norm() < 1e-12);
    let before = s.session().slave_pose(0).unwrap();
    s.advance(0.2, &mut ());
    assert!((s.session().slave_pose(0).unwrap().p - before.p).norm() < 1e-6);
}

#[test]
fn joints_placement_reset_and_reconfiguration() {
    let mut s = sim(&[Method::Iom, Method::Dmm]);
    let mut q = crate::robot::TeleopMan::HOME;
    q[4] = 9.0; // beyond the limit: clamped
    q[0] = 0.4;
    s.set_joints(q).unwrap();
    let got = s.session().lanes()[1].joints();
    assert_eq!(got[4], s.config().model.q_max()[4]);
    assert_eq!(got[0], 0.4);
    assert!(s.limit_margins(1).unwrap()[4].abs() < 1e-15);
    assert!(s.set_joints(Joints::from([f64::NAN; 5])).is_err());
    s.advance(0.1, &mut ());
    // A new lane set keeps the joints of the methods that stay.
    s.select(1);
    let q_dmm = s.session().lanes()[1].joints();
    s.set_config(SessionConfig::default(), &[Method::Dmm, Method::Iom])
        .unwrap();
    assert_eq!(s.session().lanes()[0].joints(), q_dmm);
    assert_eq!(s.methods()[s.selected()], Method::Dmm);
    assert!(s.set_config(SessionConfig::default(), &[]).is_err());
    s.reset();
    assert_eq!(s.steps(), 0);
    assert_eq!(
        s.session().lanes()[0].joints(),
        crate::robot::TeleopMan::HOME
    );
}
