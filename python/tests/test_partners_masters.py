"""TractionDrive and TractionControl in libcosim (libcosimpy) and ecos (ecospy), each
compared with an fmpy run on the same communication points: the same conformance the
WheelsetBogie FMU passes in these masters (test_libcosim.py, test_ecos.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmu_helpers import assert_close_scaled
from wheelsetbogie.fmu import ExtractedFmu
from wheelsetbogie.masters import libcosim_times, run_ecos, run_libcosim
from wheelsetbogie.paths import PARTNERS

RTOL = 1e-9

#: name -> (start values, outputs compared, steps of 5 ms)
CASES = {
    "TractionDrive": ({"T_cmd": 500.0, "wheel_speed": 3.0}, ["M", "motor_speed", "shaft_torque"], 200),
    "TractionControl": ({"v_meas": 0.5, "K_p": 1000.0}, ["T_cmd", "v_set"], 2000),
}


def fmpy_run(path: Path, tmp_path: Path, times: np.ndarray, names: list[str],
             start_values: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """The FMU in fmpy stepped through exactly ``times``: (values at times[0], after each step)."""
    return ExtractedFmu.extract(path, tmp_path / path.stem).reference_run(times, names, start_values)


@pytest.mark.parametrize("name", PARTNERS)
def test_libcosim_matches_fmpy(partner_paths: dict[str, Path], tmp_path: Path, name: str) -> None:
    start, names, n = CASES[name]
    got = run_libcosim(partner_paths[name], n, names, initial_values=start)
    _, reference = fmpy_run(partner_paths[name], tmp_path, libcosim_times(n), names, start)
    assert np.ptp(reference[:, 0]) > 1.0, "nothing moves: nothing to compare"
    assert_close_scaled(got, reference, names, RTOL, f"{name}: libcosim vs fmpy")


@pytest.mark.parametrize("name", PARTNERS)
def test_ecos_matches_fmpy(partner_paths: dict[str, Path], tmp_path: Path, name: str) -> None:
    start, names, n = CASES[name]
    times, initial, got = run_ecos(partner_paths[name], n, names, parameters=start)
    ref_initial, reference = fmpy_run(partner_paths[name], tmp_path, times, names, start)
    assert_close_scaled(initial[None, :], ref_initial[None, :], names, RTOL, f"{name}: ecos vs fmpy at t=0")
    assert_close_scaled(got, reference, names, RTOL, f"{name}: ecos vs fmpy")
