"""Formula (17) of the paper, the contact-force amplitude that goes with it and the
FMU's calculated parameters, as the FMU computes them (``src/model/steady.rs``), for one
vehicle or, broadcast over numpy arrays, for many (design maps, Monte Carlo samples).

Both amplitudes are proportional to the eccentricity e, so the study works with the
amplitude *per unit e*: the largest e that keeps an amplitude under its limit over a
speed range is the limit divided by the largest amplitude per unit e there.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

#: A parameter value: one number, or an array that broadcasts against the speeds.
Value = Any
FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass
class ModelConstants:
    """The parameters and the derived quantities of formula (17) (SI units).

    ``p`` maps the FMU's parameter names to values; values may be numpy arrays (one
    vehicle per element), which broadcast against the speeds given to the amplitudes.
    """

    p: Mapping[str, Value]

    @property
    def m2_eff(self) -> Value:
        """Effective wheelset mass m2* = m2 + Theta/R^2."""
        return self.p["m2"] + self.p["Theta"] / self.p["R"] ** 2

    @property
    def omega1_sq(self) -> Value:
        """omega1^2 = s/m1."""
        return self.p["s"] / self.p["m1"]

    @property
    def omega_sq(self) -> Value:
        """omega^2 = s/m1 + s/m2*."""
        return self.omega1_sq + self.p["s"] / self.m2_eff

    @property
    def kappa1(self) -> Value:
        """kappa1 = k/m1."""
        return self.p["k"] / self.p["m1"]

    @property
    def kappa(self) -> Value:
        """kappa = k/m1 + k/m2* (the corrected kappa2)."""
        return self.kappa1 + self.p["k"] / self.m2_eff

    @property
    def v_res(self) -> Value:
        """Resonance speed R*omega [m/s]."""
        return self.p["R"] * np.sqrt(self.omega_sq)

    @property
    def delta(self) -> Value:
        """delta = c R/m1, the drag's coefficient in the bogie's equation."""
        return self.p["c"] * self.p["R"] / self.p["m1"]

    def calculated_parameters(self) -> dict[str, Value]:
        """The FMU's calculated parameters as its description defines them, by name."""
        return {"omega": np.sqrt(self.omega_sq), "kappa": self.kappa, "epsilon": self.epsilon(),
                "delta": self.delta, "v_res": self.v_res}

    def epsilon(self, e: Value | None = None) -> Value:
        """epsilon = e m2 R/(m2 R^2 + Theta), for the FMU's e or the one given."""
        p = self.p
        e = p["e"] if e is None else e
        return e * p["m2"] * p["R"] / (p["m2"] * p["R"] ** 2 + p["Theta"])

    def x_amplitude(self, v: Value, e: Value | None = None) -> Value:
        """Formula (17): A(v) = eps R v^2 / sqrt((R^2 w^2 - v^2)^2 + (R kappa v)^2) [m]."""
        R, v = self.p["R"], np.asarray(v, dtype=float)
        return self.epsilon(e) * R * v**2 / np.hypot(R**2 * self.omega_sq - v**2,
                                                     R * self.kappa * v)

    def force_amplitude(self, v: Value, e: Value | None = None) -> Value:
        """Amplitude of the contact force that goes with (17) [N].

        |F_h| = Theta eps v^2 sqrt((R^2 w1^2 - v^2)^2 + (R kappa1 v)^2)
                / (R^3 sqrt((R^2 w^2 - v^2)^2 + (R kappa v)^2)).
        """
        R, v = self.p["R"], np.asarray(v, dtype=float)
        num = np.hypot(R**2 * self.omega1_sq - v**2, R * self.kappa1 * v)
        den = np.hypot(R**2 * self.omega_sq - v**2, R * self.kappa * v)
        return self.p["Theta"] * self.epsilon(e) * v**2 * num / (R**3 * den)


#: Golden-section iterations: the bracket of two grid cells shrinks by 0.618 each, so
#: 60 of them put the worst speed within 1e-12 of the cell width.
GOLDEN_ITERATIONS = 60
INV_PHI = (np.sqrt(5.0) - 1.0) / 2.0


def speed_grid_size(lo: float, hi: float, resonance_width: float, minimum: int = 801) -> int:
    """Grid points over [lo, hi] so that the resonance peak (half-power width about
    R*kappa) spans at least 8 of them: the grid only has to find the right cell, the
    refinement does the rest."""
    cells = (hi - lo) / max(resonance_width / 8.0, 1e-12)
    return int(min(max(minimum, np.ceil(cells) + 1), 200_001))


def worst_over_range(amplitude: Callable[[FloatArray], FloatArray], lo: float, hi: float,
                     n: int, rows: int) -> tuple[FloatArray, FloatArray]:
    """Largest value of ``amplitude(v)`` over lo <= v <= hi, and where, for ``rows``
    vehicles at once.

    ``amplitude`` takes speeds of shape (1, n) or (rows, 1) and returns (rows, n) or
    (rows, 1). The maximum on an n-point grid picks each row's cell; golden-section
    search on the two cells around it refines it (the amplitudes are smooth and have
    one peak per cell at the grid sizes of :func:`speed_grid_size`). Returns
    ``(peak, speed)``, both of shape (rows,).
    """
    v = np.linspace(lo, hi, n)
    values = np.broadcast_to(amplitude(v[None, :]), (rows, n))
    i = np.argmax(values, axis=1)
    a = v[np.maximum(i - 1, 0)][:, None]
    b = v[np.minimum(i + 1, n - 1)][:, None]
    c = b - INV_PHI * (b - a)
    d = a + INV_PHI * (b - a)
    fc, fd = amplitude(c), amplitude(d)
    for _ in range(GOLDEN_ITERATIONS):
        left = fc > fd  # the maximum lies in [a, d]
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        c_new = b - INV_PHI * (b - a)
        d_new = a + INV_PHI * (b - a)
        # Reuse the point that stays inside; evaluate the new one (both, for simplicity
        # and vectorization: the amplitude is cheap).
        c, d = c_new, d_new
        fc, fd = amplitude(c), amplitude(d)
    # The refined point, or the grid point if it was better (an end of the range).
    mid = 0.5 * (a + b)
    f_mid = np.broadcast_to(amplitude(mid), (rows, 1))[:, 0]
    grid_best = values[np.arange(rows), i]
    better = f_mid >= grid_best
    peak = np.where(better, f_mid, grid_best)
    speed = np.where(better, mid[:, 0], v[i])
    return peak, speed
