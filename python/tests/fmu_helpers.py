"""Helpers shared by the WheelsetBogie FMU tests: the interface contract, a thin layer
over fmpy's FMU2Slave, time grids and array comparisons."""

from __future__ import annotations

import math
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Iterator, Mapping, Sequence

import numpy as np
from fmpy.fmi2 import FMU2Slave

INSTANCE_NAME = "wb"

#: Input and its start value.
INPUT_START = {"M": 1500.0}

#: Real parameters (causality="parameter", variability="fixed") and their start values.
PARAMETER_START = {
    "m1": 10000.0,
    "m2": 1500.0,
    "Theta": 300.0,
    "R": 0.43,
    "s": 5e6,
    "k": 1e4,
    "c": 1.0,
    "e": 5e-4,
    "v0": 1.0,
    "x0": 0.0,
    "xdot0": 0.0,
    "phi0": 0.0,
}

CALCULATED_PARAMETERS = ["omega", "kappa", "epsilon", "delta", "v_res"]
OUTPUTS = ["x", "x_dot", "F", "x1", "v1", "x2", "v2", "wheel_speed", "x_amplitude", "F_amplitude", "v_fund"]


def expected_calculated_parameters(p: Mapping[str, float]) -> dict[str, float]:
    """The calculated parameters as the model description defines them.

    omega^2 = s/m1 + s/(m2 + Theta/R^2), kappa = k/m1 + k/(m2 + Theta/R^2),
    epsilon = e*m2*R/(m2*R^2 + Theta), delta = c*R/m1, v_res = R*omega.
    """
    m2_eff = p["m2"] + p["Theta"] / p["R"] ** 2
    omega = math.sqrt(p["s"] / p["m1"] + p["s"] / m2_eff)
    return {
        "omega": omega,
        "kappa": p["k"] / p["m1"] + p["k"] / m2_eff,
        "epsilon": p["e"] * p["m2"] * p["R"] / (p["m2"] * p["R"] ** 2 + p["Theta"]),
        "delta": p["c"] * p["R"] / p["m1"],
        "v_res": p["R"] * omega,
    }


def time_grid(t_start: float, t_stop: float, dt: float) -> np.ndarray:
    """Communication points t_start + i*dt, i = 0..n, like fmpy.simulate_fmu uses."""
    n = int(round((t_stop - t_start) / dt))
    return t_start + np.arange(n + 1) * dt


class FmuUnderTest:
    """The extracted FMU with its model description: creates and drives FMU2Slave instances."""

    def __init__(self, unzip_dir: Path, model_description):
        self.unzip_dir = Path(unzip_dir)
        self.md = model_description
        self.variables = {v.name: v for v in model_description.modelVariables}

    # -- value references -------------------------------------------------------------

    def vr(self, name: str) -> int:
        """Value reference of the variable ``name``."""
        return self.variables[name].valueReference

    def vrs(self, names: Iterable[str]) -> list[int]:
        """Value references of ``names``, in order."""
        return [self.vr(n) for n in names]

    # -- instances --------------------------------------------------------------------

    def new_slave(self, guid: str | None = None, instance_name: str = INSTANCE_NAME) -> FMU2Slave:
        """A not yet instantiated FMU2Slave (optionally with a different GUID)."""
        return FMU2Slave(
            guid=self.md.guid if guid is None else guid,
            unzipDirectory=str(self.unzip_dir),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )

    def instantiate(self, instance_name: str = INSTANCE_NAME) -> FMU2Slave:
        """A freshly instantiated slave (state: instantiated)."""
        slave = self.new_slave(instance_name=instance_name)
        slave.instantiate()
        return slave

    def set_values(self, slave: FMU2Slave, values: Mapping[str, float | int]) -> None:
        """Set variables by name, with the FMI setter that fits each variable's type."""
        for name, value in values.items():
            var = self.variables[name]
            if var.type == "Real":
                slave.setReal([var.valueReference], [float(value)])
            elif var.type in ("Integer", "Enumeration"):
                slave.setInteger([var.valueReference], [int(value)])
            elif var.type == "Boolean":
                slave.setBoolean([var.valueReference], [bool(value)])
            else:
                raise TypeError(f"cannot set {name} of type {var.type}")

    def initialize(self, slave: FMU2Slave, start_values: Mapping[str, float | int] | None = None,
                   start_time: float = 0.0) -> None:
        """setupExperiment (no tolerance, no stop time, as libcosim and ecos do), start
        values, enter and exit initialization mode."""
        slave.setupExperiment(tolerance=None, startTime=start_time, stopTime=None)
        if start_values:
            self.set_values(slave, start_values)
        slave.enterInitializationMode()
        slave.exitInitializationMode()

    @contextmanager
    def started(self, start_values: Mapping[str, float | int] | None = None,
                start_time: float = 0.0, instance_name: str = INSTANCE_NAME) -> Iterator[FMU2Slave]:
        """An instantiated and initialized slave, freed on exit."""
        slave = self.instantiate(instance_name)
        try:
            self.initialize(slave, start_values, start_time)
            yield slave
        finally:
            slave.freeInstance()

    # -- stepping ---------------------------------------------------------------------

    def get(self, slave: FMU2Slave, names: Sequence[str]) -> np.ndarray:
        """Current Real values of ``names``."""
        return np.array(slave.getReal(self.vrs(names)), dtype=float)

    def run(self, slave: FMU2Slave, times: Sequence[float], names: Sequence[str] = ()) -> np.ndarray:
        """doStep from times[i] to times[i+1] for all i; returns the values of ``names``
        after each step, shape (len(times) - 1, len(names))."""
        vrs = self.vrs(names)
        out = np.empty((len(times) - 1, len(vrs)))
        for i in range(len(times) - 1):
            slave.doStep(currentCommunicationPoint=float(times[i]),
                         communicationStepSize=float(times[i + 1] - times[i]))
            if vrs:
                out[i] = slave.getReal(vrs)
        return out

    def reference_run(self, times: Sequence[float], names: Sequence[str],
                      start_values: Mapping[str, float | int] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """A complete fmpy run over the communication points ``times``.

        Returns ``(initial, steps)``: the values of ``names`` after initialization, and
        after each step (shape (len(times) - 1, len(names))).
        """
        with self.started(start_values, start_time=float(times[0])) as slave:
            initial = self.get(slave, names)
            steps = self.run(slave, times, names)
            slave.terminate()
        return initial, steps


def assert_bit_identical(actual: np.ndarray, expected: np.ndarray, what: str) -> None:
    """Assert that two float arrays are identical bit for bit."""
    actual = np.ascontiguousarray(actual, dtype=float)
    expected = np.ascontiguousarray(expected, dtype=float)
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    if actual.tobytes() != expected.tobytes():
        differ = np.argwhere(actual.view(np.int64) != expected.view(np.int64))
        first = tuple(differ[0])
        raise AssertionError(
            f"{what}: not bit-identical; {len(differ)} of {actual.size} values differ, first at "
            f"{first}: {actual[first]!r} vs {expected[first]!r}; max abs difference "
            f"{np.nanmax(np.abs(actual - expected)):.3e}")


def assert_close_scaled(actual: np.ndarray, expected: np.ndarray, names: Sequence[str],
                        rtol: float, what: str) -> None:
    """Column-wise comparison: |actual - expected| <= rtol * (|expected| + max|expected column|).

    Scaling by the column's maximum keeps signals that cross zero (x, x_dot) from
    demanding an impossible relative accuracy at their zero crossings.
    """
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    for j, name in enumerate(names):
        scale = float(np.max(np.abs(expected[:, j])))
        np.testing.assert_allclose(actual[:, j], expected[:, j], rtol=rtol, atol=rtol * scale,
                                   err_msg=f"{what}: {name}")
