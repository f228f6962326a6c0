"""The WheelsetBogie FMU in ecos (through ecospy), compared with fmpy.

ecos advances time in doubles (t += step), so the fmpy reference runs use the
communication points that ecos reports back; both simulators then feed the same FMU
binary the same calls, and the results must agree to ~1e-9 (relative to each signal's
range).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from fmu_helpers import OUTPUTS, assert_close_scaled
from wheelsetbogie.fmu import ExtractedFmu
from wheelsetbogie.masters import import_ecospy, run_ecos

RTOL = 1e-9


def test_ecos_loads_the_library() -> None:
    assert str(import_ecospy().EcosLib.version()).startswith("v0.")


def test_ecos_matches_fmpy_default(fmu_path: Path, fmu: ExtractedFmu) -> None:
    n_steps = 4000  # 20 s
    names = ["x", "F", "v1", "x_dot", "v2"]
    times, initial, got = run_ecos(fmu_path, n_steps, names)
    assert times[0] == 0.0
    assert abs(times[-1] - 20.0) < 1e-9
    ref_initial, reference = fmu.reference_run(times, names)
    assert np.ptp(reference[:, 0]) > 1e-4, "x hardly moves: nothing to compare"
    assert_close_scaled(initial[None, :], ref_initial[None, :], names, RTOL, "ecos vs fmpy at t=0")
    assert_close_scaled(got, reference, names, RTOL, "ecos vs fmpy")


def test_ecos_parameter_set(fmu_path: Path, fmu: ExtractedFmu) -> None:
    n_steps = 2000  # 10 s
    names = ["x", "F", "v1", "wheel_speed"]
    start = {"M": 3000.0, "v0": 2.0}
    times, initial, got = run_ecos(fmu_path, n_steps, names, parameters=start)
    ref_initial, reference = fmu.reference_run(times, names, start_values=start)
    assert initial[2] == 2.0, "v0 = 2 m/s did not reach the FMU"
    assert_close_scaled(initial[None, :], ref_initial[None, :], names, RTOL, "ecos vs fmpy at t=0")
    assert_close_scaled(got, reference, names, RTOL, "ecos vs fmpy, M = 3000, v0 = 2")


def test_ecos_all_outputs_readable(fmu_path: Path) -> None:
    _, initial, steps = run_ecos(fmu_path, 10, OUTPUTS)
    assert np.all(np.isfinite(initial)) and np.all(np.isfinite(steps))
    assert not np.array_equal(steps[-1], initial), "ten steps changed nothing"
