"""Monolithic reference of the coupled system: wheelset + drive + controller as ONE ODE
system, integrated by scipy's solve_ivp (DOP853, tight tolerance). Written from the
equations (docs/physics.md §2 and §10), independently of the FMUs' code and
of the co-simulation master :mod:`wheelsetbogie.coupled`, whose reference it is.

State y = (x1, v1, x, x_dot, w_m, phi, z, T):

  wheelset (m2* = m2 + Theta/R^2, x2 = x1 + x, v2 = v1 + x_dot, w_w = v2/R)
    m1  v1' =  s x + k x_dot - c v1|v1|
    m2* v2' = -s x - k x_dot + (m2 e/R^2) v2^2 cos(x2/R) + M/R
  drive
    T_c = k_c phi + d_c (w_m - i w_w),   M = i T_c
    J_m w_m' = T - T_c,                  phi' = w_m - i w_w
  controller (setpoint ramp v_set(t), error e_v = v_set - v1)
    T_dem = K_p e_v + z,  T_sat = clamp(T_dem, T_min, T_max)
    z' = (K_p/T_i) e_v + (T_sat - T_dem)/T_t
    T' = clamp((T_sat - T)/tau, -dTdt_max, dTdt_max)

The setpoint's corners (t_start, t_reach) end an integration piece each.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np
from scipy.integrate import solve_ivp


@dataclass(frozen=True)
class Coupled:
    """The parameters of the coupled system (SI units), by the FMUs' variable names;
    Theta is the wheelset's alone (the drive carries the motor rotor)."""

    # wheelset (WheelsetBogie)
    m1: float
    m2: float
    Theta: float
    R: float
    s: float
    k: float
    c: float
    e: float
    v0: float
    # drive (TractionDrive)
    J_m: float
    i: float
    k_c: float
    d_c: float
    # controller (TractionControl)
    v_start: float
    v_target: float
    a_ref: float
    t_start: float
    K_p: float
    T_i: float
    T_t: float
    T_max: float
    T_min: float
    dTdt_max: float
    tau: float
    T0: float

    @classmethod
    def from_fmu_parameters(cls, p: Mapping[str, Mapping[str, float]]) -> Coupled:
        """From every component's start values (the form of
        :func:`wheelsetbogie.coupled.start_values`); the wheelset's phi0 (wheel angle) is
        not the drive's phi0 (twist), and neither is a field: both start at 0 here."""
        names = {f.name for f in fields(cls)}
        merged: dict[str, float] = {}
        for values in p.values():
            merged.update({k: v for k, v in values.items() if k in names})
        return cls(**merged)

    @property
    def t_reach(self) -> float:
        return self.t_start + abs(self.v_target - self.v_start) / self.a_ref

    def v_set(self, t: float) -> float:
        span = self.v_target - self.v_start
        return self.v_start + math.copysign(min(self.a_ref * max(0.0, t - self.t_start), abs(span)), span)

    def initial_state(self) -> np.ndarray:
        w_w = self.v0 / self.R
        return np.array([0.0, self.v0, 0.0, 0.0, self.i * w_w, 0.0, self.T0, self.T0])

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        x1, v1, x, xd, w_m, phi, z, T = y
        m2s = self.m2 + self.Theta / self.R**2
        v2, x2 = v1 + xd, x1 + x
        w_w = v2 / self.R
        Tc = self.k_c * phi + self.d_c * (w_m - self.i * w_w)
        M = self.i * Tc
        a1 = (self.s * x + self.k * xd - self.c * v1 * abs(v1)) / self.m1
        a2 = (-self.s * x - self.k * xd + self.m2 * self.e / self.R**2 * v2 * v2 * math.cos(x2 / self.R)
              + M / self.R) / m2s
        ev = self.v_set(t) - v1
        dem = self.K_p * ev + z
        sat = min(max(dem, self.T_min), self.T_max)
        return np.array([
            v1, a1, xd, a2 - a1,
            (T - Tc) / self.J_m,
            w_m - self.i * w_w,
            self.K_p / self.T_i * ev + (sat - dem) / self.T_t,
            min(max((sat - T) / self.tau, -self.dTdt_max), self.dTdt_max),
        ])

    def limits_active(self, t: float, y: np.ndarray) -> bool:
        """Whether a torque or rate limit acts at (t, y)."""
        _, v1, _, _, _, _, z, T = y
        dem = self.K_p * (self.v_set(t) - v1) + z
        sat = min(max(dem, self.T_min), self.T_max)
        return bool(dem != sat or abs((sat - T) / self.tau) > self.dTdt_max)


#: Error scales of the states for the absolute tolerance (atol_i = rtol * scale_i):
#: positions to a wheel-phase accuracy, the rest to their natural magnitudes.
SCALES = np.array([0.43, 1.0, 1e-3, 1e-2, 1.0, 1e-3, 100.0, 100.0])


def simulate(p: Coupled, times: np.ndarray, rtol: float = 1e-12) -> dict[str, np.ndarray]:
    """The reference at the points ``times`` (starting at 0): states and derived outputs."""
    times = np.asarray(times, dtype=float)
    y = p.initial_state()
    t = float(times[0])
    out = np.empty((len(times), 8))
    out[0] = y
    corners = [c for c in (p.t_start, p.t_reach) if times[0] < c < times[-1]]
    edges = [t, *corners, float(times[-1])]
    for a, b in itertools.pairwise(edges):
        inside = (times > a) & (times <= b)
        te = times[inside]
        if len(te) == 0 or te[-1] != b:
            te = np.append(te, b)  # end the piece exactly at the corner
        sol = solve_ivp(p.rhs, (a, b), y, method="DOP853", t_eval=te,
                        rtol=rtol, atol=rtol * SCALES)
        if not sol.success:
            raise RuntimeError(sol.message)
        out[inside] = sol.y.T[: int(inside.sum())]
        y = sol.y[:, -1]
    return outputs(p, times, out)


def outputs(p: Coupled, times: np.ndarray, y: np.ndarray) -> dict[str, np.ndarray]:
    _x1, v1, x, xd, w_m, phi, _z, T = y.T
    v2 = v1 + xd
    w_w = v2 / p.R
    Tc = p.k_c * phi + p.d_c * (w_m - p.i * w_w)
    rates = np.array([p.rhs(t, yy) for t, yy in zip(times, y, strict=True)])
    a2 = rates[:, 1] + rates[:, 3]
    M = p.i * Tc
    return {
        "time": times,
        "WheelsetBogie.x": x, "WheelsetBogie.x_dot": xd, "WheelsetBogie.v1": v1,
        "WheelsetBogie.v2": v2, "WheelsetBogie.wheel_speed": w_w,
        "WheelsetBogie.F": M / p.R - p.Theta * a2 / p.R**2,
        "TractionDrive.M": M, "TractionDrive.shaft_torque": Tc, "TractionDrive.motor_speed": w_m,
        "TractionControl.T_cmd": T,
        "TractionControl.v_set": np.array([p.v_set(t) for t in times]),
        "limits_active": np.array([p.limits_active(t, yy) for t, yy in zip(times, y, strict=True)]),
    }


def eigenfrequencies(p: Coupled, v: float) -> np.ndarray:
    """Undamped-mode frequencies [rad/s] of the linearised wheelset + drive (controller
    and drag left out, e = 0) around the steady run at speed v: the two nonzero modes
    (relative wheelset/bogie motion, drive torsion); the rigid-body mode is 0."""
    m2s = p.m2 + p.Theta / p.R**2
    # coordinates q = (x1, x2, theta_m) with the motor angle theta_m;
    # twist phi = theta_m - i x2/R; potential s (x2-x1)^2/2 + k_c phi^2/2
    Mm = np.diag([p.m1, m2s, p.J_m])
    g = np.array([0.0, -p.i / p.R, 1.0])  # d phi / d q
    K = p.s * np.array([[1, -1, 0], [-1, 1, 0], [0, 0, 0]]) + p.k_c * np.outer(g, g)
    w2 = np.linalg.eigvals(np.linalg.solve(Mm, K)).real
    return np.sort(np.sqrt(np.clip(w2, 0.0, None)))
