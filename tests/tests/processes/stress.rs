//! The graph under CPU stress. Busy loops load every core for the whole run; the
//! chair must still not collide (the guard and the watchdogs hold when the loops run late), and
//! the lateness must be reported, not hidden: the summary carries the deadline misses per
//! process and the DAC loop's lateness.

use stack_tests::*;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Busy loops on every core until dropped.
struct Load {
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<u64>>,
}

impl Load {
    fn every_core() -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let n = std::thread::available_parallelism().map_or(2, |n| n.get());
        let threads = (0..n)
            .map(|_| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = 0u64;
                    while !stop.load(Ordering::Relaxed) {
                        x = std::hint::black_box(
                            x.wrapping_mul(6364136223846793005).wrapping_add(1),
                        );
                    }
                    x
                })
            })
            .collect();
        Self { stop, threads }
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

#[test]
fn under_load_on_every_core_the_chair_stays_safe_and_lateness_is_reported() {
    let g = TestGraph::alone("stress");
    let (args, json) = g.launch_args(None, Some("14"));
    let out = {
        let _load = Load::every_core();
        run_stack(&args, Duration::from_secs(180))
    };
    let t = text(&out);
    // Clean or degraded (late loops may end the run in a guard hold), never failed.
    assert!(matches!(out.status.code(), Some(0) | Some(3)), "{t}");
    let s = summary(&json);
    assert_eq!(s["collisions"].as_u64(), Some(0), "{t}");
    assert!(s["min_clearance_m"].as_f64() > Some(0.0), "{t}");
    for p in ["plant", "dac", "mpc", "classifier"] {
        assert!(
            s["deadline_misses"][p].is_u64(),
            "deadline misses of {p} reported: {t}"
        );
    }
    let lateness = s["dac_lateness_us"].as_array().cloned().unwrap_or_default();
    assert_eq!(lateness.len(), 3, "p50, p99, max of the DAC loop: {t}");
    eprintln!(
        "under load: deadline misses {}, dac lateness p50/p99/max {:?} us, guard stops {}, min clearance {}",
        s["deadline_misses"], lateness, s["guard_stops"], s["min_clearance_m"]
    );
}
