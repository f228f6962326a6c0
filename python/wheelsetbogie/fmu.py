"""The WheelsetBogie FMU through fmpy: where it is, what its description says, the
parameter check it does at initialization, its resonance outputs at a speed, and the
exact solver held at a constant speed.

Everything here is plain data or a function of plain data, so that worker processes
(:mod:`wheelsetbogie.parallel`) can run it: a worker opens its own FMU instance from
the extracted directory and reuses it through ``fmi2Reset``.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from ctypes import byref
from dataclasses import dataclass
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

from .formula17 import ModelConstants
from .vehicle import ParameterInfo

REPO_ROOT = Path(__file__).resolve().parent.parent.parent
FMU_NAME = "WheelsetBogie.fmu"
#: The outputs of one held run that the fit needs.
HELD_OUTPUTS = ("x", "F", "x2", "v1")
RESONANCE_OUTPUTS = ("x_amplitude", "F_amplitude", "v_fund")


def default_fmu_path() -> Path:
    """``$WHEELSET_FMU``, else the FMU that ``cargo xtask fmu`` builds under
    ``$CARGO_TARGET_DIR`` (relative to the repository) or ``<repo>/target``."""
    explicit = os.environ.get("WHEELSET_FMU")
    if explicit:
        return Path(explicit)
    target = os.environ.get("CARGO_TARGET_DIR")
    base = Path(target) if target else Path("target")
    if not base.is_absolute():
        base = REPO_ROOT / base
    return base / "fmu" / FMU_NAME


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
