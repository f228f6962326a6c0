"""The WheelsetBogie FMU in ecos (through ecospy), compared with fmpy.

ecos advances time in doubles (t += step), so the fmpy reference runs use the
communication points that ecos reports back; both simulators then feed the same FMU
binary the same calls, and the results must agree to ~1e-9 (relative to each signal's
range).

ecospy's native library links against libtbb.so.12, which the `tbb` wheel installs
into the environment's lib directory, outside the loader's search path. It is loaded
here with RTLD_GLOBAL before ecospy is imported, so no LD_LIBRARY_PATH is needed.
"""

from __future__ import annotations

import ctypes
import importlib.metadata
import os
import sys
from pathlib import Path

import numpy as np


def _preload_tbb() -> Path:
    """Load libtbb.so.12 from the `tbb` distribution (or sys.prefix/lib) globally."""
    candidates = []
    try:
        dist = importlib.metadata.distribution("tbb")
        candidates += [Path(dist.locate_file(f)).resolve()
                       for f in (dist.files or []) if f.name == "libtbb.so.12"]
    except importlib.metadata.PackageNotFoundError:
        pass
    candidates.append(Path(sys.prefix) / "lib" / "libtbb.so.12")
    for path in candidates:
        if path.is_file():
            ctypes.CDLL(str(path), mode=os.RTLD_GLOBAL)
            return path
    raise ImportError("libtbb.so.12 not found: install the `tbb` package "
                      "(python -m pip install -r python/requirements.txt)")


if sys.platform.startswith("linux"):
    _preload_tbb()

from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure  # noqa: E402

from fmu_helpers import INSTANCE_NAME, OUTPUTS, assert_close_scaled  # noqa: E402

DT = 0.005
RTOL = 1e-9

EcosLib.set_log_level("warn")


def run_ecos(fmu_path, n_steps: int, names, parameters=None):
    """Run the FMU alone in an ecos simulation for ``n_steps`` fixed steps.

    Returns ``(times, initial, steps)``: the communication points ecos used, the values
    of ``names`` after initialization and after each step.
    """
    structure = EcosSimulationStructure()
    try:
        structure.add_model(INSTANCE_NAME, str(fmu_path))
        if parameters:
            structure.add_parameter_set(
                "initial", {f"{INSTANCE_NAME}::{k}": float(v) for k, v in parameters.items()})
        with EcosSimulation(structure=structure, step_size=DT) as sim:
            assert sim.init(parameter_set="initial" if parameters else None), EcosLib.get_last_error()
            ids = [f"{INSTANCE_NAME}::{name}" for name in names]
            times = [sim.get_time()]
            initial = np.array([sim.get_real(i) for i in ids])
            steps = np.empty((n_steps, len(ids)))
            for k in range(n_steps):
                times.append(sim.step(1))
                steps[k] = [sim.get_real(i) for i in ids]
            sim.terminate()
    finally:
        structure.free()
    return np.array(times), initial, steps


def test_ecos_loads_the_library():
    assert str(EcosLib.version()).startswith("v0.")


def test_ecos_matches_fmpy_default(fmu_path, fmu):
    n_steps = 4000  # 20 s
    names = ["x", "F", "v1", "x_dot", "v2"]
    times, initial, got = run_ecos(fmu_path, n_steps, names)
    assert times[0] == 0.0
    assert abs(times[-1] - 20.0) < 1e-9
    ref_initial, reference = fmu.reference_run(times, names)
    assert np.ptp(reference[:, 0]) > 1e-4, "x hardly moves: nothing to compare"
    assert_close_scaled(initial[None, :], ref_initial[None, :], names, RTOL, "ecos vs fmpy at t=0")
    assert_close_scaled(got, reference, names, RTOL, "ecos vs fmpy")


def test_ecos_parameter_set(fmu_path, fmu):
    n_steps = 2000  # 10 s
    names = ["x", "F", "v1", "wheel_speed"]
    start = {"M": 3000.0, "v0": 2.0}
    times, initial, got = run_ecos(fmu_path, n_steps, names, parameters=start)
    ref_initial, reference = fmu.reference_run(times, names, start_values=start)
    assert initial[2] == 2.0, "v0 = 2 m/s did not reach the FMU"
    assert_close_scaled(initial[None, :], ref_initial[None, :], names, RTOL, "ecos vs fmpy at t=0")
    assert_close_scaled(got, reference, names, RTOL, "ecos vs fmpy, M = 3000, v0 = 2")


def test_ecos_all_outputs_readable(fmu_path):
    _, initial, steps = run_ecos(fmu_path, 10, OUTPUTS)
    assert np.all(np.isfinite(initial)) and np.all(np.isfinite(steps))
    assert not np.array_equal(steps[-1], initial), "ten steps changed nothing"
