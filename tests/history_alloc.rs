//! Recording into the plots' `History` does not allocate, also when the rings wrap and when
//! a lane restarts (time going back): counted with a global allocator (this test binary
//! only).

use std::sync::atomic::Ordering;

use iom_viz::geometry::Method;
use iom_viz::session::history::History;
use iom_viz::session::script::free_motion;
use iom_viz::session::{Session, SessionConfig};

#[path = "alloc_support/mod.rs"]
mod alloc_support;
use alloc_support::ALLOCS;

#[test]
fn recording_does_not_allocate() {
    let methods = Method::ALL;
    let script = free_motion();
    let samples: Vec<_> = (0..2500).map(|k| script.sample(k as f64 * 1e-3)).collect();
    let mut s = Session::new(SessionConfig::default(), &methods, script.q0).unwrap();
    let mut h = History::new(&methods, 1000);
    let before = ALLOCS.load(Ordering::SeqCst);
    for (k, m) in samples.iter().enumerate() {
        if k == 2000 {
            // A seek without clearing: the lanes start over.
            s.reset(script.q0).unwrap();
        }
        let mut m = *m;
        if k >= 2000 {
            m.t -= 2.0;
        }
        s.step_with(&m, &mut h).unwrap();
    }
    let after = ALLOCS.load(Ordering::SeqCst);
    assert_eq!(after - before, 0, "{} allocations", after - before);
    for lane in 0..methods.len() {
        assert_eq!(h.len(lane), 500, "restarted at the seek");
    }
    h.clear();
    assert!(h.is_empty());
}
