"""The tolerance Monte Carlo: the share of a production batch's wheelsets whose
amplitude of x or of F exceeds its limit anywhere in the speed range.

Each wheelset draws its GPE (and, if the file asks, a scatter of other vehicle
parameters); its largest amplitude per unit e over the speed range comes from
formula (17), so a wheelset exceeds a limit when |e| times that peak does. With only e
scattered the peak is the same for all, and the share has a closed form
(:func:`analytic_share`) that the tests compare with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial

import numpy as np
from scipy.special import ndtr

from .formula17 import BoolArray, FloatArray, ModelConstants, speed_grid_size, worst_over_range
from .vehicle import Limits, Tolerance

#: z of a two-sided 95 % interval.
Z95 = 1.959963984540054
#: Wheelsets per block: bounds the memory of the (block x speeds) amplitude table.
BLOCK = 1000


@dataclass(frozen=True)
class Share:
    """How many of the batch exceed a limit, with a 95 % Wilson score interval."""

    count: int
    samples: int
    low: float
    high: float

    @property
    def share(self) -> float:
        """count/samples."""
        return self.count / self.samples

    def text(self) -> str:
        """'2.31 % (95 % CI 2.11..2.53 %)'."""
        return (f"{self.share * 100:.2f} % (95 % CI {self.low * 100:.2f}..{self.high * 100:.2f} %, "
                f"{self.count} of {self.samples})")


def wilson(count: int, samples: int, z: float = Z95) -> tuple[float, float]:
    """Wilson's score interval of a binomial share: keeps its coverage near 0 and 1,
    where the batch risk usually lies (the normal approximation collapses there)."""
    p, n = count / samples, samples
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def share_of(exceeds: BoolArray) -> Share:
    """The :class:`Share` of True values."""
    count, n = int(np.count_nonzero(exceeds)), int(exceeds.size)
    low, high = wilson(count, n)
    return Share(count, n, low, high)


def draw_e(tol: Tolerance, rng: np.random.Generator, n: int) -> FloatArray:
    """n GPEs of the batch [m]. A normal draw below zero is an eccentricity on the
    other side of the axle: the amplitudes depend on |e|, so its magnitude is kept."""
    if tol.distribution == "normal":
        return np.abs(rng.normal(tol.e_a, tol.e_b, n))
    return rng.uniform(tol.e_a, tol.e_b, n)


def analytic_share(tol: Tolerance, e_limit: float) -> float:
    """P(|e| > e_limit) for the batch's distribution of e (closed form)."""
    if tol.distribution == "normal":
        mu, sd = tol.e_a, tol.e_b
        return float(1 - ndtr((e_limit - mu) / sd) + ndtr((-e_limit - mu) / sd))
    return float(np.clip((tol.e_b - e_limit) / (tol.e_b - tol.e_a), 0.0, 1.0))


def draw_parameters(params: dict[str, float], tol: Tolerance, rng: np.random.Generator,
                    n: int) -> dict[str, FloatArray]:
    """n parameter sets: each scattered parameter normal about its value with its
    relative standard deviation, drawn again where it falls to <= 0 (truncated)."""
    out: dict[str, FloatArray] = {}
    for name, value in params.items():
        rel = tol.scatter.get(name)
        if rel is None:
            out[name] = np.full(n, value)
            continue
        x = value * (1 + rel * rng.standard_normal(n))
        while np.any(bad := x <= 0):
            x[bad] = value * (1 + rel * rng.standard_normal(int(np.count_nonzero(bad))))
        out[name] = x
    return out


@dataclass(frozen=True)
class MonteCarlo:
    """The batch and what each of its wheelsets reaches."""

    tolerance: Tolerance
    e: FloatArray  # |e| of each wheelset [m]
    params: dict[str, FloatArray]  # each wheelset's vehicle parameters
    utilization_x: FloatArray  # peak amplitude of x over the range / its limit
    utilization_F: FloatArray
    worst_speed_x: FloatArray  # [m/s]
    worst_speed_F: FloatArray

    @property
    def exceed_x(self) -> Share:
        """Share of the batch exceeding the limit on x somewhere in the range."""
        return share_of(self.utilization_x > 1)

    @property
    def exceed_F(self) -> Share:
        """Share exceeding the limit on F."""
        return share_of(self.utilization_F > 1)

    @property
    def exceed_any(self) -> Share:
        """Share exceeding either limit."""
        return share_of(np.maximum(self.utilization_x, self.utilization_F) > 1)


def peaks_per_e(params: dict[str, FloatArray], limits: Limits,
                grid: int) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(peak x per e, its speed, peak F per e, its speed) over the speed range, for
    parameter arrays of one length, computed in blocks."""
    n = len(next(iter(params.values())))
    lo, hi = limits.speed_range
    out = [np.empty(n) for _ in range(4)]
    for start in range(0, n, BLOCK):
        block = {k: v[start:start + BLOCK, None] for k, v in params.items()}
        m = ModelConstants(block)
        rows = len(block["m1"])
        px, vx = worst_over_range(partial(m.x_amplitude, e=1.0), lo, hi, grid, rows)
        pf, vf = worst_over_range(partial(m.force_amplitude, e=1.0), lo, hi, grid, rows)
        for arr, values in zip(out, (px, vx, pf, vf), strict=True):
            arr[start:start + rows] = values
    return out[0], out[1], out[2], out[3]


def monte_carlo(params: dict[str, float], limits: Limits, tol: Tolerance) -> MonteCarlo:
    """Draws the batch (seeded: the same file gives the same answer) and evaluates it."""
    rng = np.random.default_rng(tol.seed)
    e = draw_e(tol, rng, tol.samples)
    nominal = ModelConstants(params)
    grid = speed_grid_size(*limits.speed_range, params["R"] * float(nominal.kappa) * 0.5)
    if tol.scatter:
        drawn = draw_parameters(params, tol, rng, tol.samples)
        px, vx, pf, vf = peaks_per_e(drawn, limits, grid)
    else:  # one vehicle: one peak for all wheelsets
        drawn = {k: np.full(tol.samples, v) for k, v in params.items()}
        one = {k: np.array([v]) for k, v in params.items()}
        px, vx, pf, vf = (np.full(tol.samples, a[0]) for a in peaks_per_e(one, limits, grid))
    return MonteCarlo(tolerance=tol, e=e, params=drawn,
                      utilization_x=e * px / limits.max_x_amplitude,
                      utilization_F=e * pf / limits.max_force_amplitude,
                      worst_speed_x=vx, worst_speed_F=vf)
