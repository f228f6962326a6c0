"""The WheelsetBogie FMU in libcosim (through libcosimpy), compared with fmpy.

libcosim keeps time as integer nanoseconds: the communication points are
(i * step_ns) / 1e9 seconds, and the fmpy reference runs use exactly these points, so
that both simulators feed the same FMU binary the same calls. The results must agree
to ~1e-9 (relative to each signal's range).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from fmu_helpers import CALCULATED_PARAMETERS, OUTPUTS, assert_close_scaled
from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
from libcosimpy.CosimSlave import CosimLocalSlave
from wheelsetbogie.fmu import INSTANCE_NAME, ExtractedFmu
from wheelsetbogie.masters import LIBCOSIM_STEP_NS, import_libcosim, libcosim_times, run_libcosim

RTOL = 1e-9


def test_libcosim_sees_the_interface(fmu_path: Path) -> None:
    execution = import_libcosim().CosimExecution.from_step_size(LIBCOSIM_STEP_NS)
    slave = CosimLocalSlave(fmu_path=str(fmu_path), instance_name=INSTANCE_NAME)
    index = execution.add_local_slave(slave)
    assert index >= 0
    variables = {v.name.decode(): v for v in execution.slave_variables(index)}
    expected_causality = {"M": CosimVariableCausality.INPUT}
    expected_causality.update({n: CosimVariableCausality.OUTPUT for n in OUTPUTS})
    expected_causality.update({n: CosimVariableCausality.CALCULATED_PARAMETER
                               for n in CALCULATED_PARAMETERS})
    for name, causality in expected_causality.items():
        assert name in variables, f"libcosim does not list {name}"
        assert CosimVariableType(variables[name].type) == CosimVariableType.REAL, name
        assert CosimVariableCausality(variables[name].causality) == causality, name


def test_libcosim_matches_fmpy_default(fmu_path: Path, fmu: ExtractedFmu) -> None:
    n_steps = 4000  # 20 s
    names = ["x", "F", "v1", "x_dot", "v2"]
    got = run_libcosim(fmu_path, n_steps, names)
    _, reference = fmu.reference_run(libcosim_times(n_steps), names)
    assert np.ptp(reference[:, 0]) > 1e-4, "x hardly moves: nothing to compare"
    assert_close_scaled(got, reference, names, RTOL, "libcosim vs fmpy")


def test_libcosim_initial_value_of_the_input(fmu_path: Path, fmu: ExtractedFmu) -> None:
    n_steps = 2000  # 10 s
    names = ["x", "F", "v1"]
    got = run_libcosim(fmu_path, n_steps, names, initial_values={"M": 3000.0})
    _, reference = fmu.reference_run(libcosim_times(n_steps), names, start_values={"M": 3000.0})
    _, default = fmu.reference_run(libcosim_times(n_steps), names)
    assert got[-1, 2] > default[-1, 2] + 1.0, "M = 3000 N.m did not reach the FMU"
    assert_close_scaled(got, reference, names, RTOL, "libcosim vs fmpy, M = 3000")
