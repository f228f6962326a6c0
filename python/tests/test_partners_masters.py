"""TractionDrive and TractionControl in libcosim (libcosimpy) and ecos (ecospy), each
compared with an fmpy run on the same communication points: the same conformance the
WheelsetBogie FMU passes in these masters (test_libcosim.py, test_ecos.py, whose
single-FMU runners are reused here)."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from fmu_helpers import assert_close_scaled
from test_ecos import run_ecos
from test_libcosim import STEP_NS, libcosim_times, run_libcosim
from test_partners import PARTNERS

RTOL = 1e-9

#: name -> (start values, outputs compared, steps of 5 ms)
CASES = {
    "TractionDrive": ({"T_cmd": 500.0, "wheel_speed": 3.0}, ["M", "motor_speed", "shaft_torque"], 200),
    "TractionControl": ({"v_meas": 0.5, "K_p": 1000.0}, ["T_cmd", "v_set"], 2000),
}


@pytest.fixture(scope="module")
def partner(fmu_path):
    """name -> path of the partner FMU beside WheelsetBogie.fmu."""
    return {name: fmu_path.parent / f"{name}.fmu" for name in PARTNERS}


def fmpy_run(path, tmp_path, times, names, start_values):
    """The FMU in fmpy stepped through exactly `times`; (values at times[0], after each step)."""
    md = read_model_description(str(path))
    unzip = extract(str(path), unzipdir=str(tmp_path / md.modelName))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ref")
    s.instantiate()
    s.setupExperiment(startTime=times[0])
    s.enterInitializationMode()
    if start_values:
        s.setReal([vr[n] for n in start_values], list(start_values.values()))
    s.exitInitializationMode()
    refs = [vr[n] for n in names]
    initial = np.array(s.getReal(refs))
    out = np.empty((len(times) - 1, len(names)))
    for k in range(len(times) - 1):
        s.doStep(times[k], times[k + 1] - times[k])
        out[k] = s.getReal(refs)
    s.terminate()
    s.freeInstance()
    return initial, out


@pytest.mark.parametrize("name", PARTNERS)
def test_libcosim_matches_fmpy(partner, tmp_path, name):
    start, names, n = CASES[name]
    got = run_libcosim(partner[name], n, names, initial_values=start)
    _, reference = fmpy_run(partner[name], tmp_path, libcosim_times(n), names, start)
    assert np.ptp(reference[:, 0]) > 1.0, "nothing moves: nothing to compare"
    assert_close_scaled(got, reference, names, RTOL, f"{name}: libcosim vs fmpy")
    assert STEP_NS == 5_000_000


@pytest.mark.parametrize("name", PARTNERS)
def test_ecos_matches_fmpy(partner, tmp_path, name):
    start, names, n = CASES[name]
    times, initial, got = run_ecos(partner[name], n, names, parameters=start)
    ref_initial, reference = fmpy_run(partner[name], tmp_path, times, names, start)
    assert_close_scaled(initial[None, :], ref_initial[None, :], names, RTOL, f"{name}: ecos vs fmpy at t=0")
    assert_close_scaled(got, reference, names, RTOL, f"{name}: ecos vs fmpy")
