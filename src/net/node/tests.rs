//! Unit tests of the node: outputs, the stale rule, the one-master rule.

use super::*;
use crate::geometry::so3;
use crate::net::engine::{SimEngine, SimEngineConfig};
use crate::net::protocol::Stamp;

const MS: u64 = 1_000_000;

fn node() -> Node {
    Node::new(
        Box::new(SimEngine::new(SimEngineConfig {
            bias_compensation: false,
            ..Default::default()
        })),
        NodeConfig::default(),
    )
}

fn sample(k: u32) -> StampedMasterSample {
    StampedMasterSample {
        header: Header {
            seq: Some(k),
            stamp: Stamp {
                sec: 100 + i64::from(k),
                nanosec: k,
            },
            frame_id: "master".into(),
        },
        p_m: Vector3::new(f64::from(k), 0.0, 0.0),
        r_m: so3::exp(&Vector3::new(0.1 * f64::from(k), 0.3, 0.0)),
    }
}

#[test]
fn outputs_carry_the_master_stamp() {
    let mut n = node();
    let o = n.on_master(&sample(3), 0).unwrap();
    assert_eq!(o.header.stamp, sample(3).header.stamp);
    assert_eq!(o.header.seq, Some(3));
    assert_eq!(o.header.frame_id, "iom_slave_base");
    assert_eq!(o.mapping.header.stamp, o.header.stamp);
    assert_eq!(o.mapping.seq, 1);
    assert!(!o.mapping.stale);
    let f = o
        .frame(&n.config().topics.clone(), "/iom/mapping", Flavour::Ros2)
        .unwrap();
    assert!(
        f.contains("\"nanosec\":3") && f.contains("\"sec\":103"),
        "{f}"
    );
    assert!(
        o.frame(&Topics::default(), "/other", Flavour::Ros1)
            .is_none()
    );
}

#[test]
fn stale_after_timeout_holds_last_r_sd_once() {
    let mut n = node();
    assert_eq!(n.check_stale(10 * MS), None); // nothing to hold yet
    let live = n.on_master(&sample(1), 0).unwrap();
    assert_eq!(n.check_stale(100 * MS), None); // exactly the timeout: still live
    let held = n.check_stale(101 * MS).expect("goes stale");
    assert!(held.mapping.stale);
    assert_eq!(held.r_sd, live.r_sd);
    assert_eq!(held.header.stamp, live.header.stamp);
    assert_eq!(held.mapping.seq, 2);
    assert_eq!(n.input_state(), InputState::Stale);
    assert_eq!(n.check_stale(500 * MS), None); // reported once
    let again = n.on_master(&sample(2), 600 * MS).unwrap();
    assert!(!again.mapping.stale);
    assert_eq!(n.input_state(), InputState::Live);
    assert_eq!(n.stale_events(), 1);
}

#[test]
fn fixed_rate_ticks_map_latest_and_hold_when_stale() {
    let mut n = node();
    assert!(n.tick(0).is_none());
    n.store_master(sample(1), 0);
    n.store_master(sample(2), MS);
    let a = n.tick(2 * MS).unwrap();
    assert_eq!(a.header.seq, Some(2));
    let b = n.tick(3 * MS).unwrap();
    assert_eq!(b.header.seq, Some(2));
    assert!(!b.mapping.stale);
    let c = n.tick(200 * MS).unwrap();
    assert!(c.mapping.stale);
    assert_eq!(c.r_sd, b.r_sd);
}

fn client(id: u64) -> ClientRef {
    ClientRef {
        id,
        addr: format!("127.0.0.1:{}", 50_000 + id),
    }
}

/// R_sd of an output: what a refused sample must not change.
fn r_sd(n: &Node) -> Rot {
    n.last().expect("an output").r_sd
}

#[test]
fn first_publisher_owns_and_others_are_refused() {
    let mut n = node();
    let (a, b) = (client(1), client(2));
    assert!(n.master_owner().is_none());
    let first = n.on_master_from(&a, &sample(1), 0).unwrap();
    assert_eq!(first.mapping.master_owner, Some(1));
    assert_eq!(first.mapping.master_contention, 0);
    let owner = n.master_owner().unwrap().clone();
    assert_eq!((owner.client.id, owner.since_ns), (1, 0));

    // B's sample (a different pose) is refused: R_sd and the output sequence stay.
    let before = r_sd(&n);
    let err = n.on_master_from(&b, &sample(7), 5 * MS).unwrap_err();
    let MasterError::NotOwner { owner: o, .. } = &err else {
        panic!("{err}");
    };
    assert_eq!(o.client, a);
    let text = err.to_string();
    assert!(
        text.contains("master owned by client 1 (127.0.0.1:50001) since 0.000 s"),
        "{text}"
    );
    assert_eq!(r_sd(&n), before);
    assert_eq!(n.master_contention(), 1);
    assert!(n.store_master_from(&b, sample(8), 6 * MS).is_err());
    assert_eq!(n.master_contention(), 2);

    // The owner goes on; its outputs report the contention.
    let next = n.on_master_from(&a, &sample(2), 10 * MS).unwrap();
    assert_eq!(next.mapping.seq, 2);
    assert_eq!(next.mapping.master_contention, 2);
    assert_eq!(n.master_owner().unwrap().since_ns, 0);
    assert_eq!(n.master_handovers(), 0);
}

#[test]
fn disconnect_hands_over_to_the_next_publisher() {
    let mut n = node();
    let (a, b) = (client(1), client(2));
    n.on_master_from(&a, &sample(1), 0).unwrap();
    n.client_gone(2); // not the owner: nothing changes
    assert_eq!(n.master_owner().unwrap().client, a);
    n.client_gone(1);
    assert!(n.master_owner().is_none());
    let out = n.on_master_from(&b, &sample(2), MS).unwrap();
    assert_eq!(out.mapping.master_owner, Some(2));
    assert!(n.on_master_from(&a, &sample(3), 2 * MS).is_err());
    assert_eq!(n.master_handovers(), 1);
}

#[test]
fn stale_owner_hands_over_just_past_the_timeout() {
    let mut n = node();
    let (a, b) = (client(1), client(2));
    let timeout = n.config().stale_timeout_ns;
    n.on_master_from(&a, &sample(1), 3 * MS).unwrap();
    // Exactly the timeout after the owner's last sample: the owner still holds it,
    // as the input is still live then (the stale rule's boundary).
    assert!(n.on_master_from(&b, &sample(2), 3 * MS + timeout).is_err());
    assert_eq!(n.check_stale(3 * MS + timeout), None);
    let out = n
        .on_master_from(&b, &sample(2), 3 * MS + timeout + 1)
        .unwrap();
    assert_eq!(out.mapping.master_owner, Some(2));
    assert_eq!(n.master_owner().unwrap().since_ns, 3 * MS + timeout + 1);
    assert!(
        n.on_master_from(&a, &sample(3), 3 * MS + timeout + 2)
            .is_err()
    );
    assert_eq!(n.master_contention(), 2);
    assert_eq!(n.master_handovers(), 1);
}

#[test]
fn takeover_needs_authentication() {
    let mut n = node();
    let (a, b) = (client(1), client(2));
    n.on_master_from(&a, &sample(1), 0).unwrap();
    assert_eq!(
        n.take_master(&b, false, MS),
        Err(TakeoverError::NotAuthenticated)
    );
    assert_eq!(n.master_owner().unwrap().client, a);
    assert_eq!(n.take_master(&b, true, 2 * MS), Ok(Some(a.clone())));
    let o = n.master_owner().unwrap();
    assert_eq!((o.client.id, o.since_ns), (2, 2 * MS));
    // Now A is the one refused, and B maps.
    assert!(n.on_master_from(&a, &sample(2), 3 * MS).is_err());
    assert!(n.on_master_from(&b, &sample(3), 4 * MS).is_ok());
    // Taking what one owns already is no handover.
    assert_eq!(n.take_master(&b, true, 5 * MS), Ok(None));
    assert_eq!(n.master_handovers(), 1);
    // Before any sample, a takeover makes the owner.
    let mut fresh = node();
    assert_eq!(fresh.take_master(&a, true, 0), Ok(None));
    assert!(fresh.on_master_from(&b, &sample(1), MS).is_err());
}

#[test]
fn allow_multiple_maps_every_client_interleaved() {
    let mut n = Node::new(
        Box::new(SimEngine::new(SimEngineConfig {
            bias_compensation: false,
            ..Default::default()
        })),
        NodeConfig {
            allow_multiple_masters: true,
            ..Default::default()
        },
    );
    // The same samples through the one-owner-free node and through an anonymous node
    // give the same R_sd: nothing is refused, the order is the arrival order.
    let mut reference = node();
    for k in 0..6 {
        let from = client(1 + u64::from(k % 2));
        let out = n
            .on_master_from(&from, &sample(k), u64::from(k) * MS)
            .unwrap();
        let exp = reference.on_master(&sample(k), u64::from(k) * MS).unwrap();
        assert_eq!(out.r_sd, exp.r_sd, "sample {k}");
        assert_eq!(out.mapping.master_owner, Some(from.id));
    }
    assert_eq!(n.master_contention(), 0);
}

/// A tap that counts what it sees and reports fixed losses.
struct Counting {
    seen: std::sync::Arc<std::sync::Mutex<[u32; 5]>>,
    drops: TapDrops,
}

impl NodeTap for Counting {
    fn input(&mut self, _: &StampedMasterSample) {
        self.seen.lock().unwrap()[0] += 1;
    }
    fn joints(&mut self, _: &JointState) {
        self.seen.lock().unwrap()[1] += 1;
    }
    fn reclutch(&mut self) {
        self.seen.lock().unwrap()[2] += 1;
    }
    fn output(&mut self, _: &OutputSet) {
        self.seen.lock().unwrap()[3] += 1;
    }
    fn record(&mut self, _: &OutputSet, _: &StepRecord) {
        self.seen.lock().unwrap()[4] += 1;
    }
    fn drops(&self) -> TapDrops {
        self.drops
    }
}

fn counting(drops: TapDrops) -> (Box<dyn NodeTap>, std::sync::Arc<std::sync::Mutex<[u32; 5]>>) {
    let seen = std::sync::Arc::new(std::sync::Mutex::new([0; 5]));
    (
        Box::new(Counting {
            seen: seen.clone(),
            drops,
        }),
        seen,
    )
}

#[test]
fn a_fan_out_feeds_every_tap_and_reports_each_kind_of_loss() {
    let (rec, rec_seen) = counting(TapDrops {
        recording: Some(3),
        rerun: None,
    });
    let (live, live_seen) = counting(TapDrops {
        recording: None,
        rerun: Some(7),
    });
    let mut n = node();
    n.set_tap(FanOut::of(vec![rec, live]).unwrap());
    let o = n.on_master(&sample(1), 0).unwrap();
    assert_eq!(o.mapping.recording_dropped, Some(3));
    assert_eq!(o.mapping.rerun_dropped, Some(7));
    n.reclutch();
    let held = n.check_stale(10 * n.config().stale_timeout_ns).unwrap();
    assert!(held.mapping.stale);
    for seen in [rec_seen, live_seen] {
        // The ideal engine keeps no session record: `record` is never called.
        assert_eq!(*seen.lock().unwrap(), [1, 0, 1, 2, 0]);
    }
    let f = o
        .frame(&Topics::default(), "/iom/mapping", Flavour::Ros1)
        .unwrap();
    assert!(
        f.contains("\"recording_dropped\":3") && f.contains("\"rerun_dropped\":7"),
        "{f}"
    );
}

#[test]
fn loss_fields_name_only_the_taps_that_run() {
    let mut n = node();
    let o = n.on_master(&sample(1), 0).unwrap();
    assert_eq!(
        (o.mapping.recording_dropped, o.mapping.rerun_dropped),
        (None, None)
    );
    let f = o
        .frame(&Topics::default(), "/iom/mapping", Flavour::Ros1)
        .unwrap();
    assert!(!f.contains("dropped"), "{f}");
    let (live, _) = counting(TapDrops {
        recording: None,
        rerun: Some(0),
    });
    assert!(FanOut::of(Vec::new()).is_none());
    n.set_tap(FanOut::of(vec![live]).unwrap());
    let o = n.on_master(&sample(2), MS).unwrap();
    assert_eq!(
        (o.mapping.recording_dropped, o.mapping.rerun_dropped),
        (None, Some(0))
    );
    let f = o
        .frame(&Topics::default(), "/iom/mapping", Flavour::Ros1)
        .unwrap();
    assert!(
        f.contains("\"rerun_dropped\":0") && !f.contains("recording_dropped"),
        "{f}"
    );
}

#[test]
fn the_session_engine_hands_its_record_to_the_tap() {
    use crate::net::engine::SessionEngine;
    let engine = SessionEngine::new(
        crate::session::SessionConfig::default(),
        Method::Iom,
        crate::robot::TeleopMan::HOME,
        ["q1", "q2", "q3", "q4", "q5"].map(String::from),
    )
    .unwrap();
    let mut n = Node::new(Box::new(engine), NodeConfig::default());
    let (tap, seen) = counting(TapDrops::default());
    n.set_tap(tap);
    let o = n.on_master(&sample(1), 0).unwrap();
    assert_eq!(*seen.lock().unwrap(), [1, 0, 0, 1, 1]);
    assert_eq!(
        (o.mapping.recording_dropped, o.mapping.rerun_dropped),
        (None, None)
    );
}
