"""The WheelsetBogie FMU in libcosim (through libcosimpy), compared with fmpy.

libcosim keeps time as integer nanoseconds: the communication points are
(i * step_ns) / 1e9 seconds, and the fmpy reference runs use exactly these points, so
that both simulators feed the same FMU binary the same calls. The results must agree
to ~1e-9 (relative to each signal's range).
"""

from __future__ import annotations

import numpy as np
import pytest
from libcosimpy.CosimEnums import CosimErrorCode, CosimVariableCausality, CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave
from libcosimpy._internal import get_last_error_message

from fmu_helpers import CALCULATED_PARAMETERS, INSTANCE_NAME, OUTPUTS, assert_close_scaled

STEP_NS = 5_000_000  # 0.005 s, the DefaultExperiment's stepSize
RTOL = 1e-9

# libcosim ignores Enumeration variables (the `solver` parameter) with a warning; keep
# the test output to errors.
log_output_level(CosimLogLevel.ERROR)


def libcosim_times(n_steps: int) -> np.ndarray:
    """The communication points libcosim uses, as doubles: i*step_ns/1e9."""
    return np.array([(i * STEP_NS) / 1e9 for i in range(n_steps + 1)])


def run_libcosim(fmu_path, n_steps: int, names, initial_values=None) -> np.ndarray:
    """Run the FMU alone in a libcosim execution for ``n_steps`` fixed steps.

    Returns the values of ``names`` after each step, shape (n_steps, len(names)).
    """
    execution = CosimExecution.from_step_size(STEP_NS)
    slave = CosimLocalSlave(fmu_path=str(fmu_path), instance_name=INSTANCE_NAME)
    index = execution.add_local_slave(slave)
    assert index >= 0, f"libcosim did not load the FMU: {get_last_error_message()}"

    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    for name, value in (initial_values or {}).items():
        assert execution.real_initial_value(index, refs[name], float(value)), get_last_error_message()

    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer), get_last_error_message()

    vrs = [refs[name] for name in names]
    out = np.empty((n_steps, len(vrs)))
    for i in range(n_steps):
        assert execution.step(), f"step {i} failed: {get_last_error_message()}"
        out[i] = observer.last_real_values(index, vrs)

    status = execution.status()
    assert CosimErrorCode(status.error_code) == CosimErrorCode.SUCCESS
    assert status.current_time == n_steps * STEP_NS
    return out


def test_libcosim_sees_the_interface(fmu_path):
    execution = CosimExecution.from_step_size(STEP_NS)
    slave = CosimLocalSlave(fmu_path=str(fmu_path), instance_name=INSTANCE_NAME)
    index = execution.add_local_slave(slave)
    assert index >= 0, get_last_error_message()
    variables = {v.name.decode(): v for v in execution.slave_variables(index)}
    expected_causality = {"M": CosimVariableCausality.INPUT}
    expected_causality.update({n: CosimVariableCausality.OUTPUT for n in OUTPUTS})
    expected_causality.update({n: CosimVariableCausality.CALCULATED_PARAMETER
                               for n in CALCULATED_PARAMETERS})
    for name, causality in expected_causality.items():
        assert name in variables, f"libcosim does not list {name}"
        assert CosimVariableType(variables[name].type) == CosimVariableType.REAL, name
        assert CosimVariableCausality(variables[name].causality) == causality, name


def test_libcosim_matches_fmpy_default(fmu_path, fmu):
    n_steps = 4000  # 20 s
    names = ["x", "F", "v1", "x_dot", "v2"]
    got = run_libcosim(fmu_path, n_steps, names)
    _, reference = fmu.reference_run(libcosim_times(n_steps), names)
    assert np.ptp(reference[:, 0]) > 1e-4, "x hardly moves: nothing to compare"
    assert_close_scaled(got, reference, names, RTOL, "libcosim vs fmpy")


def test_libcosim_initial_value_of_the_input(fmu_path, fmu):
    n_steps = 2000  # 10 s
    names = ["x", "F", "v1"]
    got = run_libcosim(fmu_path, n_steps, names, initial_values={"M": 3000.0})
    _, reference = fmu.reference_run(libcosim_times(n_steps), names, start_values={"M": 3000.0})
    _, default = fmu.reference_run(libcosim_times(n_steps), names)
    assert got[-1, 2] > default[-1, 2] + 1.0, "M = 3000 N.m did not reach the FMU"
    assert_close_scaled(got, reference, names, RTOL, "libcosim vs fmpy, M = 3000")
