//! fmi2DoStep allocates nothing on the heap (inputs, input derivatives and outputs
//! exchanged every step, as a master does). A test binary of its own, for its global
//! allocator (which counts only the watched thread).

use std::sync::atomic::AtomicUsize;

use fmi_testkit::checks::{self, Counting, Subject};
use traction_drive::fmu::variables::{vr, GUID};

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
#[global_allocator]
static A: Counting = Counting(&ALLOCATIONS);

#[test]
fn do_step_does_not_allocate() {
    let s = Subject {
        api: fmi_testkit::api!(traction_drive),
        guid: GUID,
        inputs: &[vr::T_cmd, vr::wheel_speed],
        outputs: &[vr::M, vr::motor_speed, vr::shaft_torque],
        parameter: vr::J_m,
        dependencies: &[],
        h: 0.001,
        excitation: &[500.0, 3.0],
        rates: &[100.0, 1.0],
    };
    checks::do_step_allocates_nothing(&s, &ALLOCATIONS);
}
