//! fmi2DoStep allocates nothing on the heap, under every solver: the testkit's counting
//! allocator watches this thread through long runs (with outputs read, and the input
//! and its derivative changed every step, as a master does).

mod common;

use std::sync::atomic::{AtomicUsize, Ordering};

use common::*;
use fmi_testkit::checks::{watched, Counting};
use wheelset_bogie::wheelset::variables::{solver, vr};

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
#[global_allocator]
static A: Counting = Counting(&ALLOCATIONS);

#[test]
fn do_step_does_not_allocate() {
    let mut total_steps = 0;
    let mut allocations = 0;
    for &(name, solver) in solver::ITEMS {
        let f = Fmu::new();
        assert_eq!(f.set_int(&[vr::solver], &[solver]), OK, "{name}");
        f.start();
        let vrs = OUTPUTS;
        let mut out = [0.0; OUTPUTS.len()];
        // Warm up (first step picks the initial step size), then count.
        assert_eq!(f.step(0.0, 0.001), OK);
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        watched(|| {
            for k in 1..5_000 {
                let t = k as f64 * 0.005;
                let m = [1500.0 + (k % 7) as f64];
                let s =
                    unsafe { wheelset_bogie::fmi2SetReal(f.c, [vr::M].as_ptr(), 1, m.as_ptr()) };
                assert_eq!(s, OK);
                let rate = [10.0 * (k % 3) as f64];
                let s = unsafe {
                    wheelset_bogie::fmi2SetRealInputDerivatives(
                        f.c,
                        [vr::M].as_ptr(),
                        1,
                        [1].as_ptr(),
                        rate.as_ptr(),
                    )
                };
                assert_eq!(s, OK);
                assert_eq!(f.step(t - 0.004, 0.005), OK);
                let s = unsafe {
                    wheelset_bogie::fmi2GetReal(f.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
                };
                assert_eq!(s, OK);
                total_steps += 1;
            }
        });
        let n = ALLOCATIONS.load(Ordering::SeqCst) - before;
        eprintln!("{name}: {n} allocations");
        allocations += n;
    }
    assert_eq!(
        allocations, 0,
        "{allocations} allocations in {total_steps} steps"
    );
    // The counter does count: an allocation shows up.
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let v = watched(|| vec![1u8; 16]);
    assert!(ALLOCATIONS.load(Ordering::SeqCst) > before, "{v:?}");
}
