"""The WheelsetBogie FMU under fmpy: validation, interface contract, the default
experiment's physics, the FMI 2.0 state machine, FMU state save/restore/serialization
and reset."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from fmu_helpers import (
    CALCULATED_PARAMETERS,
    INPUT_START,
    OUTPUTS,
    PARAMETER_START,
    assert_bit_identical,
    time_grid,
)
from wheelsetbogie import demo
from wheelsetbogie.fmu import ExtractedFmu
from wheelsetbogie.formula17 import ModelConstants

DT = 0.005


# ---------------------------------------------------------------------------------------
# Static checks of the FMU archive and its model description
# ---------------------------------------------------------------------------------------

def test_validate_fmu_reports_no_problems(fmu_path: Path) -> None:
    assert validate_fmu(str(fmu_path)) == []


def test_interface_contract(model_description: Any) -> None:
    md = model_description
    assert md.fmiVersion == "2.0"
    cs = md.coSimulation
    assert cs is not None, "not a Co-Simulation FMU"
    assert cs.modelIdentifier == "WheelsetBogie"
    assert cs.canGetAndSetFMUstate
    assert cs.canSerializeFMUstate

    variables = {v.name: v for v in md.modelVariables}

    m = variables["M"]
    assert (m.type, m.causality) == ("Real", "input")
    assert float(m.start) == INPUT_START["M"]

    for name, start in PARAMETER_START.items():
        v = variables[name]
        assert (v.type, v.causality, v.variability) == ("Real", "parameter", "fixed"), name
        assert float(v.start) == start, name

    solver = variables["solver"]
    assert (solver.type, solver.causality, solver.variability) == ("Enumeration", "parameter", "fixed")
    assert int(solver.start) == 1
    items = {int(item.value): item.name for item in solver.declaredType.items}
    assert items.get(1) == "exact"

    for name in CALCULATED_PARAMETERS:
        v = variables[name]
        assert (v.type, v.causality) == ("Real", "calculatedParameter"), name

    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert set(OUTPUTS) <= set(outputs)
    for name in OUTPUTS:
        assert variables[name].type == "Real", name

    experiment = md.defaultExperiment
    assert float(experiment.startTime) == 0.0
    assert float(experiment.stopTime) == 100.0
    assert float(experiment.stepSize) == DT
    assert float(experiment.tolerance) == pytest.approx(1e-8)


# ---------------------------------------------------------------------------------------
# Calculated parameters and initial values
# ---------------------------------------------------------------------------------------

def test_calculated_parameters_default(fmu: ExtractedFmu) -> None:
    with fmu.started() as slave:
        got = dict(zip(CALCULATED_PARAMETERS, fmu.get(slave, CALCULATED_PARAMETERS), strict=True))
    expected = ModelConstants(PARAMETER_START).calculated_parameters()
    for name in CALCULATED_PARAMETERS:
        assert got[name] == pytest.approx(expected[name], rel=1e-12), name
    # The figures of the specification, independently of the formulas above.
    assert got["omega"] == pytest.approx(45.84, abs=0.01)
    assert got["kappa"] == pytest.approx(4.203, abs=0.001)
    assert got["epsilon"] == pytest.approx(5.586e-4, rel=1e-3)
    assert got["delta"] == pytest.approx(4.3e-5, rel=1e-3)
    assert got["v_res"] == pytest.approx(19.71, abs=0.01)
    assert got["v_res"] == pytest.approx(PARAMETER_START["R"] * got["omega"], rel=1e-15)


def test_calculated_parameters_follow_parameters(fmu: ExtractedFmu) -> None:
    changed = {"m1": 20000.0, "m2": 1200.0, "Theta": 500.0, "R": 0.5, "s": 4e6, "k": 2e4,
               "c": 2.0, "e": 1e-3}
    with fmu.started(changed) as slave:
        got = dict(zip(CALCULATED_PARAMETERS, fmu.get(slave, CALCULATED_PARAMETERS), strict=True))
    expected = ModelConstants({**PARAMETER_START, **changed}).calculated_parameters()
    default = ModelConstants(PARAMETER_START).calculated_parameters()
    for name in CALCULATED_PARAMETERS:
        assert got[name] == pytest.approx(expected[name], rel=1e-12), name
        assert got[name] != pytest.approx(default[name], rel=1e-3), name


def test_initial_outputs_follow_initial_conditions(fmu: ExtractedFmu) -> None:
    init = {"v0": 3.0, "x0": 1e-3, "xdot0": 0.02, "phi0": 0.5}
    with fmu.started(init) as slave:
        got = dict(zip(OUTPUTS, fmu.get(slave, OUTPUTS), strict=True))
    R = PARAMETER_START["R"]
    x2 = R * init["phi0"]
    expected = {
        "x": init["x0"], "x_dot": init["xdot0"],
        "x2": x2, "x1": x2 - init["x0"],
        "v1": init["v0"], "v2": init["v0"] + init["xdot0"],
        "wheel_speed": (init["v0"] + init["xdot0"]) / R,
    }
    for name, value in expected.items():
        assert got[name] == pytest.approx(value, rel=1e-12, abs=1e-15), name
    assert math.isfinite(got["F"])


# ---------------------------------------------------------------------------------------
# The default experiment with fmpy.simulate_fmu
# ---------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def default_run(fmu_path: Path, fmu: ExtractedFmu) -> tuple[Any, dict[str, float]]:
    """simulate_fmu with the DefaultExperiment (output interval = stepSize), plus the
    calculated parameters of the default parameter set."""
    result = simulate_fmu(str(fmu_path), output_interval=DT)
    with fmu.started() as slave:
        calculated = dict(zip(CALCULATED_PARAMETERS, fmu.get(slave, CALCULATED_PARAMETERS), strict=True))
    return result, calculated


def test_default_experiment_time_grid_and_finite_outputs(default_run: tuple[Any, dict[str, float]]) -> None:
    result, _ = default_run
    t = result["time"]
    assert len(t) == 20001
    assert t[0] == 0.0
    assert t[-1] == pytest.approx(100.0, abs=1e-9)
    np.testing.assert_allclose(np.diff(t), DT, rtol=1e-9)
    for name in OUTPUTS:
        assert np.all(np.isfinite(result[name])), name


def test_default_experiment_kinematic_identities(default_run: tuple[Any, dict[str, float]]) -> None:
    result, calculated = default_run
    R = PARAMETER_START["R"]
    np.testing.assert_allclose(result["x"], result["x2"] - result["x1"], rtol=0, atol=1e-10)
    np.testing.assert_allclose(result["x_dot"], result["v2"] - result["v1"], rtol=0, atol=1e-10)
    np.testing.assert_allclose(result["wheel_speed"], result["v2"] / R, rtol=1e-12)
    assert calculated["v_res"] == pytest.approx(R * calculated["omega"], rel=1e-15)


def test_default_experiment_velocities_are_derivatives(default_run: tuple[Any, dict[str, float]]) -> None:
    """Central differences of the positions agree with the velocity outputs."""
    result, _ = default_run
    t = result["time"]
    # Central differences at this step size are accurate to about (omega*dt)^2/6 ~ 1 %
    # of the oscillating velocity; 3 % of the largest relative velocity is the bound.
    tol = 0.03 * np.max(np.abs(result["x_dot"]))
    assert tol > 0
    for pos, vel in (("x1", "v1"), ("x2", "v2"), ("x", "x_dot")):
        derivative = np.gradient(result[pos], t)[1:-1]
        error = np.max(np.abs(derivative - result[vel][1:-1]))
        assert error < tol, f"d{pos}/dt differs from {vel} by up to {error:.3e} (> {tol:.3e})"


def test_default_experiment_accelerates_through_resonance(default_run: tuple[Any, dict[str, float]]) -> None:
    result, calculated = default_run
    t, v1 = result["time"], result["v1"]
    v_res = calculated["v_res"]
    assert v1[0] == pytest.approx(PARAMETER_START["v0"], abs=1e-12)
    once_a_second = v1[::200]
    assert np.all(np.diff(once_a_second) > 0), "v1 does not increase steadily"
    assert v1[-1] > v_res
    t_res = t[np.argmax(v1 > v_res)]
    assert 60.0 < t_res < 90.0, f"v_res reached at t = {t_res} s, expected around 75 s"


def test_default_experiment_oscillation_amplitude(default_run: tuple[Any, dict[str, float]]) -> None:
    result, calculated = default_run
    omega, v_res = calculated["omega"], calculated["v_res"]
    period = 2 * math.pi / omega
    _, amplitude = demo.oscillation_envelope(result["x"], DT, period)
    slow_speed, _ = demo.oscillation_envelope(result["v1"], DT, period)
    i_peak = int(np.argmax(amplitude))
    peak = amplitude[i_peak]
    assert 1.5e-3 < peak < 4e-3, f"peak amplitude {peak * 1e3:.3f} mm, expected about 2.6 mm"
    assert 0.95 * v_res < slow_speed[i_peak] < 1.1 * v_res, (
        f"peak amplitude at v1 = {slow_speed[i_peak]:.2f} m/s, v_res = {v_res:.2f} m/s")
    # Well below the resonance (after the start transient) the oscillation is small.
    t = result["time"]
    quiet = (t > 15.0) & (slow_speed < 0.5 * v_res)
    assert np.any(quiet)
    assert np.max(amplitude[quiet]) < 0.2 * peak
    # The envelope is not the raw extreme of x, which includes the static offset.
    assert np.max(np.abs(result["x"])) > peak


def test_default_experiment_contact_force(default_run: tuple[Any, dict[str, float]]) -> None:
    result, _ = default_run
    t, F, v2 = result["time"], result["F"], result["v2"]
    p = PARAMETER_START
    M_over_R = INPUT_START["M"] / p["R"]
    assert 0.5 * M_over_R < np.mean(F) < 1.2 * M_over_R
    # F = M/R - Theta*x2''/R^2: on average over a quiet stretch, with the mean
    # acceleration of the wheelset taken from v2.
    stretch = (t >= 20.0) & (t <= 40.0)
    i0, i1 = np.flatnonzero(stretch)[[0, -1]]
    mean_a2 = (v2[i1] - v2[i0]) / (t[i1] - t[i0])
    expected = M_over_R - p["Theta"] * mean_a2 / p["R"] ** 2
    assert np.mean(F[stretch]) == pytest.approx(expected, rel=5e-3)


# ---------------------------------------------------------------------------------------
# FMI state machine, GUID check, inputs and parameters
# ---------------------------------------------------------------------------------------

def test_wrong_guid_is_refused(fmu: ExtractedFmu, model_description: Any) -> None:
    guid = model_description.guid
    i = next(i for i, ch in enumerate(guid) if ch in "0123456789abcdefABCDEF")
    wrong = guid[:i] + ("1" if guid[i] != "1" else "2") + guid[i + 1:]
    assert wrong != guid
    slave = fmu.new_slave(guid=wrong)
    try:
        with pytest.raises(Exception, match="Failed to instantiate"):
            slave.instantiate()
    finally:
        slave.freeLibrary()
    # Control: the right GUID is accepted.
    slave = fmu.instantiate()
    slave.freeInstance()


def test_do_step_before_initialization_is_refused(fmu: ExtractedFmu) -> None:
    slave = fmu.instantiate()
    try:
        slave.setupExperiment(startTime=0.0)
        with pytest.raises(FMICallException, match="fmi2DoStep"):
            slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=DT)
    finally:
        slave.freeInstance()


def test_solver_can_be_set_to_exact(fmu: ExtractedFmu) -> None:
    times = time_grid(0.0, 5.0, DT)
    with fmu.started({"solver": 1}) as slave:
        assert slave.getInteger([fmu.vr("solver")]) == [1]
        explicit = fmu.run(slave, times, OUTPUTS)
    with fmu.started() as slave:
        assert slave.getInteger([fmu.vr("solver")]) == [1]
        default = fmu.run(slave, times, OUTPUTS)
    assert_bit_identical(explicit, default, "solver=1 vs default")


def test_invalid_solver_is_refused(fmu: ExtractedFmu) -> None:
    slave = fmu.instantiate()
    try:
        slave.setupExperiment(startTime=0.0)
        with pytest.raises(FMICallException):
            slave.setInteger([fmu.vr("solver")], [99])
            slave.enterInitializationMode()
            slave.exitInitializationMode()
    finally:
        slave.freeInstance()


def test_contact_force_depends_directly_on_torque(fmu: ExtractedFmu) -> None:
    """F = M/R - Theta*x2''/R^2 with x2'' = (M/R - ...)/(m2 + Theta/R^2): changing M
    changes F at once, by dM*m2/(R*(m2 + Theta/R^2)), without a step."""
    p = PARAMETER_START
    with fmu.started() as slave:
        fmu.run(slave, time_grid(0.0, 2.0, DT))
        F_before = fmu.get(slave, ["F"])[0]
        slave.setReal([fmu.vr("M")], [INPUT_START["M"] + 1000.0])
        F_after = fmu.get(slave, ["F"])[0]
        slave.setReal([fmu.vr("M")], [INPUT_START["M"]])
        F_back = fmu.get(slave, ["F"])[0]
    m2_eff = p["m2"] + p["Theta"] / p["R"] ** 2
    expected = 1000.0 * p["m2"] / (p["R"] * m2_eff)
    assert F_after - F_before == pytest.approx(expected, rel=2e-2)
    assert F_back == pytest.approx(F_before, rel=1e-12)


def test_input_torque_drives_the_bogie(fmu: ExtractedFmu) -> None:
    times = time_grid(0.0, 10.0, DT)
    with fmu.started() as slave:
        default = fmu.run(slave, times, ["v1"])[-1, 0]
    with fmu.started({"M": 3000.0}) as slave:
        stronger = fmu.run(slave, times, ["v1"])[-1, 0]
    # The mean acceleration roughly doubles with twice the torque (air drag is small).
    assert (stronger - 1.0) / (default - 1.0) == pytest.approx(2.0, rel=0.05)


# ---------------------------------------------------------------------------------------
# FMU state: get/set, serialize/deserialize, reset
# ---------------------------------------------------------------------------------------

T_SAVE, T_END = 50.0, 60.0


def test_get_and_set_fmu_state_is_bit_identical(fmu: ExtractedFmu) -> None:
    head = time_grid(0.0, T_SAVE, DT)
    tail = time_grid(T_SAVE, T_END, DT)
    with fmu.started() as slave:
        fmu.run(slave, head)
        at_save = fmu.get(slave, OUTPUTS)
        state = slave.getFMUstate()
        first = fmu.run(slave, tail, OUTPUTS)
        assert not np.array_equal(first[-1], at_save), "the run from 50 to 60 s changed nothing"
        slave.setFMUstate(state)
        assert_bit_identical(fmu.get(slave, OUTPUTS), at_save, "outputs right after setFMUstate")
        second = fmu.run(slave, tail, OUTPUTS)
        slave.freeFMUstate(state)
    assert_bit_identical(second, first, "50..60 s after setFMUstate")


def test_serialized_fmu_state_round_trip_is_bit_identical(fmu: ExtractedFmu) -> None:
    head = time_grid(0.0, T_SAVE, DT)
    tail = time_grid(T_SAVE, T_END, DT)
    with fmu.started() as slave:
        fmu.run(slave, head)
        at_save = fmu.get(slave, OUTPUTS)
        state = slave.getFMUstate()
        blob = slave.serializeFMUstate(state)
        slave.freeFMUstate(state)
        assert len(blob) > 0
        first = fmu.run(slave, tail, OUTPUTS)

        restored = slave.deSerializeFMUstate(blob)
        assert slave.serializeFMUstate(restored) == blob, "re-serialization differs"
        slave.setFMUstate(restored)
        slave.freeFMUstate(restored)
        assert_bit_identical(fmu.get(slave, OUTPUTS), at_save, "outputs right after restore")
        second = fmu.run(slave, tail, OUTPUTS)
    assert_bit_identical(second, first, "50..60 s after deSerializeFMUstate")

    # The serialized state also moves to another, freshly initialized instance.
    with fmu.started(instance_name="other") as other:
        moved = other.deSerializeFMUstate(blob)
        other.setFMUstate(moved)
        other.freeFMUstate(moved)
        third = fmu.run(other, tail, OUTPUTS)
    assert_bit_identical(third, first, "50..60 s in another instance")


def test_deserializing_a_truncated_state_is_refused(fmu: ExtractedFmu) -> None:
    with fmu.started() as slave:
        fmu.run(slave, time_grid(0.0, 1.0, DT))
        state = slave.getFMUstate()
        blob = slave.serializeFMUstate(state)
        slave.freeFMUstate(state)
        with pytest.raises(FMICallException, match="fmi2DeSerializeFMUstate"):
            slave.deSerializeFMUstate(blob[: len(blob) // 2])


def test_reset_restores_start_values_and_rerun_is_bit_identical(fmu: ExtractedFmu) -> None:
    times = time_grid(0.0, 10.0, DT)
    with fmu.started() as slave:
        reference = fmu.run(slave, times, OUTPUTS)

    changed = {"M": 2500.0, "m1": 12000.0}
    with fmu.started(changed) as slave:
        other = fmu.run(slave, times, OUTPUTS)
        assert not np.array_equal(other, reference), "changed M and m1 had no effect"
        for _ in range(2):  # reset twice: a reset must leave nothing behind
            slave.reset()
            fmu.initialize(slave)
            assert fmu.get(slave, ["M", "m1"]).tolist() == [INPUT_START["M"], PARAMETER_START["m1"]]
            again = fmu.run(slave, times, OUTPUTS)
            assert_bit_identical(again, reference, "run after reset")
