//! Recording into the plots' `History` does not allocate, also when the rings wrap and when
//! a lane restarts (time going back): counted with a global allocator (this test binary
//! only).
#![cfg(feature = "app")]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use iom_viz::app::history::History;
use iom_viz::geometry::Method;
use iom_viz::session::script::free_motion;
use iom_viz::session::{Session, SessionConfig};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static A: Counting = Counting;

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
