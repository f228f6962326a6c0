"""What the FMU tests share: the interface contract (the names and start values the
description must declare), time grids and array comparisons. Driving the FMU is
:class:`wheelsetbogie.fmu.ExtractedFmu`'s, the formulas are :mod:`wheelsetbogie.formula17`'s."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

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


def time_grid(t_start: float, t_stop: float, dt: float) -> np.ndarray:
    """Communication points t_start + i*dt, i = 0..n, like fmpy.simulate_fmu uses."""
    n = round((t_stop - t_start) / dt)
    return t_start + np.arange(n + 1) * dt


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
