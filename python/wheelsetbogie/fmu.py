"""The FMUs through fmpy: what a description says (start values, outputs),
:class:`ExtractedFmu` (an extracted FMU whose slaves the tests, the demo and the coupled
master drive by variable name), and for the study the parameter check the FMU does at
initialization, its resonance outputs at a speed, and the exact solver held at a
constant speed.

The study's part (:class:`FmuHandle`, :class:`Instance`) is plain data or a function of
plain data, so that worker processes (:mod:`wheelsetbogie.parallel`) can run it: a
worker opens its own FMU instance from the extracted directory and reuses it through
``fmi2Reset``.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from ctypes import byref
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from .formula17 import FloatArray, ModelConstants
from .vehicle import ParameterInfo

#: The instance name of slaves made by :class:`ExtractedFmu` unless told otherwise.
INSTANCE_NAME = "wb"
#: The outputs of one held run that the fit needs.
HELD_OUTPUTS = ("x", "F", "x2", "v1")
RESONANCE_OUTPUTS = ("x_amplitude", "F_amplitude", "v_fund")


def real_starts(md: Any) -> dict[str, float]:
    """Start values of the Real parameters and inputs of the description ``md`` (fmpy's
    ModelDescription), by name, in SI units."""
    return {v.name: float(v.start) for v in md.modelVariables
            if v.type == "Real" and v.start is not None and v.causality in ("parameter", "input")}


def output_names(md: Any) -> list[str]:
    """Names of the output variables of ``md``, in description order."""
    return [v.name for v in md.modelVariables if v.causality == "output"]


@cache
def description(fmu_path: Path) -> Any:
    """The parsed modelDescription.xml of the FMU file ``fmu_path`` (read once)."""
    return read_model_description(str(fmu_path))


class ExtractedFmu:
    """An FMU extracted into a directory, with its description: makes FMU2Slave
    instances of it and drives them by variable name."""

    def __init__(self, unzip_dir: Path, md: Any):
        self.unzip_dir = Path(unzip_dir)
        self.md = md
        self.variables = {v.name: v for v in md.modelVariables}

    @classmethod
    def extract(cls, fmu_path: Path, unzip_dir: Path) -> ExtractedFmu:
        """Extracts ``fmu_path`` into ``unzip_dir`` (made if missing)."""
        md = description(Path(fmu_path))
        extract(str(fmu_path), unzipdir=str(unzip_dir))
        return cls(unzip_dir, md)

    def vr(self, name: str) -> int:
        """Value reference of the variable ``name``."""
        return int(self.variables[name].valueReference)

    def vrs(self, names: Iterable[str]) -> list[int]:
        """Value references of ``names``, in order."""
        return [self.vr(n) for n in names]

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

    def set_values(self, slave: FMU2Slave, values: Mapping[str, float]) -> None:
        """Sets variables by name, with the FMI setter that fits each variable's type."""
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

    def initialize(self, slave: FMU2Slave, start_values: Mapping[str, float] | None = None,
                   start_time: float = 0.0) -> None:
        """setupExperiment (no tolerance, no stop time, as libcosim and ecos do), start
        values, enter and exit initialization mode."""
        slave.setupExperiment(tolerance=None, startTime=start_time, stopTime=None)
        if start_values:
            self.set_values(slave, start_values)
        slave.enterInitializationMode()
        slave.exitInitializationMode()

    @contextmanager
    def started(self, start_values: Mapping[str, float] | None = None, start_time: float = 0.0,
                instance_name: str = INSTANCE_NAME) -> Iterator[FMU2Slave]:
        """An instantiated and initialized slave, freed on exit."""
        slave = self.instantiate(instance_name)
        try:
            self.initialize(slave, start_values, start_time)
            yield slave
        finally:
            slave.freeInstance()

    def get(self, slave: FMU2Slave, names: Sequence[str]) -> FloatArray:
        """Current Real values of ``names``."""
        return np.array(slave.getReal(self.vrs(names)), dtype=float)

    def run(self, slave: FMU2Slave, times: Sequence[float] | FloatArray,
            names: Sequence[str] = ()) -> FloatArray:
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

    def reference_run(self, times: Sequence[float] | FloatArray, names: Sequence[str],
                      start_values: Mapping[str, float] | None = None,
                      ) -> tuple[FloatArray, FloatArray]:
        """A complete fmpy run over the communication points ``times``, the reference the
        other masters are compared with.

        Returns ``(initial, steps)``: the values of ``names`` after initialization, and
        after each step (shape (len(times) - 1, len(names))).
        """
        with self.started(start_values, start_time=float(times[0])) as slave:
            initial = self.get(slave, names)
            steps = self.run(slave, times, names)
            slave.terminate()
        return initial, steps


class FmuRefused(Exception):
    """The FMU refused a call; ``str()`` is its own log message."""


@dataclass(frozen=True)
class FmuHandle:
    """An extracted FMU: enough to open instances of it in any process."""

    unzip_dir: str
    guid: str
    model_identifier: str
    value_references: dict[str, int]
    parameters: dict[str, ParameterInfo]


@contextmanager
def opened(fmu_path: Path) -> Iterator[FmuHandle]:
    """Extracts the FMU into a temporary directory for the duration of the block."""
    md = read_model_description(str(fmu_path))
    tmp = tempfile.mkdtemp(prefix="wheelsetbogie-study-")
    try:
        unzip_dir = extract(str(fmu_path), unzipdir=os.path.join(tmp, "fmu"))
        params = {}
        for v in md.modelVariables:
            if v.type == "Real" and v.causality in ("parameter", "input") and v.start is not None:
                params[v.name] = ParameterInfo(
                    unit=v.unit or (v.declaredType.unit if v.declaredType else "") or "1",
                    start=float(v.start),
                    min=None if v.min is None else float(v.min),
                    max=None if v.max is None else float(v.max))
        yield FmuHandle(unzip_dir=str(unzip_dir), guid=md.guid,
                        model_identifier=md.coSimulation.modelIdentifier,
                        value_references={v.name: v.valueReference for v in md.modelVariables},
                        parameters=params)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


class Instance:
    """One FMU instance whose log messages are kept, so that a refusal can be
    reported with the FMU's own words."""

    def __init__(self, handle: FmuHandle):
        self.handle = handle
        self.messages: list[str] = []
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        # fmpy's allocator pair, and its C proxy that formats the variadic message.
        from fmpy import calloc, free
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(byref(self._callbacks))
        except ImportError:  # older fmpy: the message arrives unformatted ("%s")
            pass
        self.slave = FMU2Slave(guid=handle.guid, unzipDirectory=handle.unzip_dir,
                               modelIdentifier=handle.model_identifier, instanceName="study")
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=False)
        self.fresh = True

    def _log(self, _env: Any, _name: Any, status: int, _category: Any, message: bytes) -> None:
        if status >= 2:  # discard, error, fatal: what explains a refusal
            self.messages.append(message.decode("utf-8", "replace"))

    def vr(self, names: tuple[str, ...] | list[str]) -> list[int]:
        """Value references of ``names``."""
        return [self.handle.value_references[n] for n in names]

    def start(self, values: Mapping[str, float]) -> None:
        """Resets (unless fresh), sets ``values`` and initializes at t = 0; raises
        :class:`FmuRefused` with the FMU's message if it refuses."""
        if not self.fresh:
            self.slave.reset()
        self.fresh = False
        self.messages.clear()
        try:
            self.slave.setupExperiment(startTime=0.0)
            self.slave.enterInitializationMode()
            names = list(values)
            self.slave.setReal(self.vr(names), [float(values[n]) for n in names])
            self.slave.exitInitializationMode()
        except Exception as err:
            raise FmuRefused("; ".join(self.messages) or str(err)) from err

    def get(self, names: tuple[str, ...] | list[str]) -> list[float]:
        """Current values of ``names``."""
        return [float(x) for x in self.slave.getReal(self.vr(names))]

    def step(self, t: float, h: float) -> None:
        """One communication step; raises :class:`FmuRefused` if the FMU discards it."""
        try:
            self.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        except Exception as err:
            raise FmuRefused("; ".join(self.messages) or str(err)) from err

    def close(self) -> None:
        """Frees the instance."""
        with contextlib.suppress(Exception):  # a refused instance may not terminate
            self.slave.terminate()
        self.slave.freeInstance()


def holding_values(params: Mapping[str, float], speed: float) -> dict[str, float]:
    """Start values that hold the vehicle at ``speed``: M = c R v^2 balances the drag."""
    out = {k: float(v) for k, v in params.items()}
    out["M"] = params["c"] * params["R"] * speed**2
    out["v0"] = speed
    return out


def check_parameters(handle: FmuHandle, params: Mapping[str, float]) -> None:
    """Initializes the FMU with ``params``; raises :class:`FmuRefused` with the FMU's
    message if it refuses them (a range, or a relation such as e < R)."""
    inst = Instance(handle)
    try:
        inst.start(params)
    finally:
        inst.close()


def resonance_outputs(handle: FmuHandle, params: Mapping[str, float],
                      speeds: np.ndarray) -> dict[str, np.ndarray]:
    """The FMU's outputs x_amplitude, F_amplitude and v_fund right after initializing
    it at each speed (held there): formula (17) and its force amplitude as the FMU
    computes them."""
    inst = Instance(handle)
    out = {n: np.empty(len(speeds)) for n in RESONANCE_OUTPUTS}
    try:
        for i, v in enumerate(speeds):
            inst.start(holding_values(params, float(v)))
            for name, value in zip(RESONANCE_OUTPUTS, inst.get(RESONANCE_OUTPUTS), strict=True):
                out[name][i] = value
    finally:
        inst.close()
    return out


@dataclass(frozen=True)
class HeldRun:
    """Amplitudes of x and F of the exact solver held at a constant speed."""

    speed: float  # requested [m/s]
    mean_speed: float  # mean of v1 over the fit window [m/s]
    e: float  # [m]
    x_amplitude: float  # [m]
    F_amplitude: float  # [N]


def fit_harmonic(t: np.ndarray, phase: np.ndarray, y: np.ndarray) -> float:
    """Amplitude of the harmonic of ``y`` at ``phase``: least squares on
    [1, t, cos(phase), sin(phase)] (the linear term takes up a slow drift)."""
    tc = t - t.mean()
    basis = np.column_stack([np.ones_like(t), tc, np.cos(phase), np.sin(phase)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return float(math.hypot(coef[2], coef[3]))


def held_run_plan(params: Mapping[str, float], speed: float) -> tuple[float, float, float]:
    """(settle time, fit window, output interval) of a held run [s].

    The run starts on the steady state of formula (17), so what has to die away is
    only its small error; it decays as exp(-kappa t/2), and 16/kappa leaves e^-8 of
    it. The fit needs many periods of the wheel's rotation and of the natural
    oscillation, sampled 24 times per shorter period.
    """
    m = ModelConstants(params)
    omega, kappa = math.sqrt(m.omega_sq), float(m.kappa)
    rotation = speed / params["R"]
    settle = max(1.0, 16.0 / kappa)
    slowest = 2 * math.pi / max(min(omega, rotation), 1e-9)
    window = min(max(2.0, 30 * slowest), 12.0)
    fastest = 2 * math.pi / max(omega, rotation)
    return settle, window, fastest / 24


def hold_speed(inst: Instance, params: Mapping[str, float], speed: float, e: float) -> HeldRun:
    """The exact solver held at ``speed`` with GPE ``e``: the amplitudes of x and F at
    the wheel's rotation frequency, fitted on the wheel phase x2/R once the start has
    died away."""
    p = dict(params)
    p["e"] = e
    m = ModelConstants(p)
    R, v = p["R"], speed
    # Start on (17): x = x_bar + A cos(theta - phi) with theta(0) = phi0 = 0.
    amp = float(m.x_amplitude(v))
    phi = math.atan2(R * float(m.kappa) * v, R**2 * float(m.omega_sq) - v**2)
    values = holding_values(p, v)
    values["x0"] = p["c"] * v**2 / p["s"] + amp * math.cos(phi)
    values["xdot0"] = amp * (v / R) * math.sin(phi)
    values["phi0"] = 0.0
    settle, window, dt = held_run_plan(p, v)
    inst.start(values)
    t, h_settle = 0.0, min(0.05, settle / 20)
    n_settle = math.ceil(settle / h_settle)
    for _ in range(n_settle):
        inst.step(t, h_settle)
        t += h_settle
    n = math.ceil(window / dt)
    samples = np.empty((n, len(HELD_OUTPUTS)))
    times = t + dt * np.arange(1, n + 1)
    for i in range(n):
        inst.step(t, dt)
        t = float(times[i])
        samples[i] = inst.get(HELD_OUTPUTS)
    phase = samples[:, 2] / R
    return HeldRun(speed=speed, mean_speed=float(np.mean(samples[:, 3])), e=e,
                   x_amplitude=fit_harmonic(times, phase, samples[:, 0]),
                   F_amplitude=fit_harmonic(times, phase, samples[:, 1]))
