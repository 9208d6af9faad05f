//! A session step does not allocate: counted with a global allocator (this test binary
//! only), over every method and both κ modes.

use std::sync::atomic::Ordering;

use iom_viz::geometry::{Axis, EpdmAxis, Method};
use iom_viz::robot::Configuration;
use iom_viz::session::script::rotations;
use iom_viz::session::{KappaMode, RecordBuffer, Session, SessionConfig};
use nalgebra::Vector3;

#[path = "alloc_support/mod.rs"]
mod alloc_support;
use alloc_support::ALLOCS;

#[test]
fn stepping_does_not_allocate() {
    let methods = Method::ALL;
    let script = rotations(Configuration::Three);
    let samples: Vec<_> = (0..2000).map(|k| script.sample(k as f64 * 1e-3)).collect();
    for kappa in [
        KappaMode::FromJoints,
        KappaMode::Fixed(Axis::new_unchecked(Vector3::x())),
    ] {
        let config = SessionConfig {
            kappa,
            ..SessionConfig::default()
        };
        let mut s = Session::new(config, &methods, script.q0).unwrap();
        let mut rec = RecordBuffer::new(methods.len(), 1000);
        let before = ALLOCS.load(Ordering::SeqCst);
        for (k, m) in samples.iter().enumerate() {
            if k == 700 {
                s.reclutch();
                s.set_method(1, Method::Epdm(EpdmAxis::Z)).unwrap();
            }
            // Past 1000 steps the recording is full: records are counted as dropped.
            s.step_with(m, &mut rec).unwrap();
        }
        let after = ALLOCS.load(Ordering::SeqCst);
        assert_eq!(
            after - before,
            0,
            "{kappa:?}: {} allocations",
            after - before
        );
        assert_eq!(rec.dropped, 1000 * methods.len());
    }
}
