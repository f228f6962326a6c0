//! fmi2DoStep allocates nothing on the heap (inputs, input derivatives and outputs
//! exchanged every step, as a master does). A test binary of its own, for its global
//! allocator (which counts only the watched thread).

use std::sync::atomic::AtomicUsize;

use fmi_testkit::checks::{self, Counting, Subject};
use traction_control::fmu::variables::{vr, GUID};

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
#[global_allocator]
static A: Counting = Counting(&ALLOCATIONS);

#[test]
fn do_step_does_not_allocate() {
    let s = Subject {
        api: fmi_testkit::api!(traction_control),
        guid: GUID,
        inputs: &[vr::v_meas],
        outputs: &[vr::T_cmd, vr::v_set],
        parameter: vr::K_p,
        dependencies: &[],
        h: 0.01,
        excitation: &[0.5],
        rates: &[0.1],
    };
    checks::do_step_allocates_nothing(&s, &ALLOCATIONS);
}
