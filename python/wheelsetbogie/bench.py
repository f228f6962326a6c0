"""Benchmark of the WheelsetBogie FMU against what a Python user would write instead.

``cargo xtask bench`` first runs the Rust ``bench`` binary (the built library loaded
through the FMI C ABI, every solver at several tolerances), which writes its figures to
a TSV file and the reference solution (x at the communication points of the
DefaultExperiment, exact solver at rtol 1e-13) to a binary file. This script then

* solves the same equations (docs/physics.md §2, state (x1, v1, x, x')) with scipy's
  ``solve_ivp`` (DOP853 and LSODA) at several tolerances, output at the same
  communication points, and measures the error in x against the same reference;
* times one ``fmi2DoStep`` at H = 1 ms through fmpy's ``FMU2Slave`` against fmpy's
  identical call path ending in a do-nothing C function, so the FMU's share of the
  per-step cost is visible;

and prints one combined table (Markdown) with the ratios at matched accuracy and the
targets. Figures are printed only, never asserted.

Usage::

    python -m wheelsetbogie.bench --fmu WheelsetBogie.fmu --fmu-results fmu.tsv --reference ref.f64

Without ``--reference`` the reference is computed through fmpy (rtol 1e-13); without
``--fmu-results`` the table has no rows for the C ABI runs.
"""

from __future__ import annotations

import argparse
import csv
import ctypes
import math
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from scipy.integrate import solve_ivp

from .fmu import real_starts

#: Tolerances tried for scipy (rtol; atol = rtol times each state's natural scale).
SCIPY_TOLERANCES = [1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12]
#: The accuracy target: max |error in x| over the run [m].
TARGET_ERROR = 1e-9
#: Target wall time of the default experiment [s].
TARGET_TIME = 10e-3
#: Target speed-up over scipy's DOP853 at matched accuracy.
TARGET_SPEEDUP = 100.0
#: Communication step, calls per round and rounds (median) for the per-step cost through fmpy.
STEP_H = 1e-3
STEP_CALLS = 20_000
STEP_ROUNDS = 5
#: Stop timing a scipy configuration after this many seconds of repeated runs.
REPEAT_BUDGET = 1.5

NOOP_C = "int noop(void *c, double t, double h, int no_set_state) { return 0; }\n"


@dataclass
class Row:
    """One line of the table: a configuration and what it cost."""

    implementation: str
    solver: str
    rtol: float
    seconds: float
    steps: str
    rhs_evals: str
    max_error_x: float


def communication_points(md: Any) -> np.ndarray:
    """start + i*stepSize, i = 0..n, of the DefaultExperiment."""
    ex = md.defaultExperiment
    t0, t1, h = float(ex.startTime or 0.0), float(ex.stopTime), float(ex.stepSize)
    n = round((t1 - t0) / h)
    return t0 + np.arange(n + 1) * h


def make_rhs(p: dict[str, float]) -> Callable[[float, Sequence[float]], list[float]]:
    """The exact equations of motion with F eliminated, state y = (x1, v1, x, x').

    x1'' = (s x + k x' - c v1|v1|)/m1,
    x2'' = (-s x - k x' + (m2 e/R^2) v2^2 cos(x2/R) + M/R)/m2*, m2* = m2 + Theta/R^2,
    with x = x2 - x1, v2 = v1 + x' (docs/physics.md §2); written the way a Python
    user would: plain floats and math.cos, constants hoisted out of the function.
    """
    m1, s, k, c, R = p["m1"], p["s"], p["k"], p["c"], p["R"]
    m2_eff = p["m2"] + p["Theta"] / R**2
    ecc = p["m2"] * p["e"] / R**2
    torque = p["M"] / R
    cos = math.cos

    def rhs(_t: float, y: Sequence[float]) -> list[float]:
        x1, v1, x, xd = y
        v2 = v1 + xd
        coupling = s * x + k * xd
        a1 = (coupling - c * v1 * abs(v1)) / m1
        a2 = (-coupling + ecc * v2 * v2 * cos((x1 + x) / R) + torque) / m2_eff
        return [v1, a1, xd, a2 - a1]

    return rhs


def initial_state(p: dict[str, float]) -> list[float]:
    """(x1, v1, x, x') at t = 0 as the FMU sets it: x2(0) = R phi0, x1(0) = x2(0) - x0."""
    x2 = p["R"] * p["phi0"]
    return [x2 - p["x0"], p["v0"], p["x0"], p["xdot0"]]


def state_scales(p: dict[str, float]) -> np.ndarray:
    """Natural scales of (x1, v1, x, x'), for the absolute tolerances."""
    m2_eff = p["m2"] + p["Theta"] / p["R"] ** 2
    omega = math.sqrt(p["s"] / p["m1"] + p["s"] / m2_eff)
    return np.array([p["R"], p["R"] * omega, 1e-3, 1e-3 * omega])


def time_scipy(method: str, rtol: float, p: dict[str, float], times: np.ndarray,
               reference: np.ndarray) -> Row:
    """solve_ivp over the DefaultExperiment with output at ``times``; median wall time."""
    rhs, y0, atol = make_rhs(p), initial_state(p), rtol * state_scales(p)
    durations: list[float] = []
    spent = 0.0
    while not durations or (spent < REPEAT_BUDGET and len(durations) < 5):
        t = time.perf_counter()
        sol = solve_ivp(rhs, (times[0], times[-1]), y0, method=method, t_eval=times,
                        rtol=rtol, atol=atol)
        durations.append(time.perf_counter() - t)
        spent += durations[-1]
    if not sol.success:
        raise RuntimeError(f"solve_ivp {method} rtol {rtol:g}: {sol.message}")
    error = float(np.max(np.abs(sol.y[2] - reference)))
    return Row("scipy solve_ivp", method, rtol, statistics.median(durations), "n/a",
               str(sol.nfev), error)


def read_fmu_results(path: Path) -> tuple[list[Row], float | None, list[str]]:
    """Rows, per-step cost [s] and notes from the Rust bench's TSV file."""
    rows, step_cost, notes = [], None, []
    with path.open() as f:
        for r in csv.DictReader(f, delimiter="\t"):
            if r["kind"] == "fmu":
                rows.append(Row("FMU via C ABI", r["solver"], float(r["rtol"]),
                                float(r["seconds"]), r["steps"], r["rhs_evals"],
                                float(r["max_error_x"])))
            elif r["kind"] == "step_cost":
                step_cost = float(r["seconds"])
            elif r["kind"] == "note":
                notes.append(r["solver"])
    return rows, step_cost, notes


def reference_through_fmpy(fmu: Path, times: np.ndarray) -> np.ndarray:
    """x at ``times`` from the FMU's exact solver at rtol 1e-13 (when no file is given)."""
    r = simulate_fmu(str(fmu), start_time=times[0], stop_time=times[-1],
                     output_interval=times[1] - times[0], relative_tolerance=1e-13,
                     output=["x"])
    return np.asarray(r["x"], dtype=float)


def compile_noop(directory: Path) -> ctypes.CDLL | None:
    """A shared library with ``int noop(void*, double, double, int)`` (None without cc)."""
    src, lib = directory / "noop.c", directory / "noop.so"
    src.write_text(NOOP_C)
    try:
        subprocess.run(["cc", "-O2", "-shared", "-fPIC", "-o", str(lib), str(src)],
                       check=True, capture_output=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    return ctypes.CDLL(str(lib))


def per_step_through_fmpy(fmu: Path, md: Any) -> tuple[float, float | None]:
    """Seconds per FMU2Slave.doStep at H = 1 ms, and per the same call ending in a no-op.

    The no-op replaces the ctypes function behind fmi2DoStep in fmpy's function table, so
    both measurements run exactly the same Python code (doStep -> fmi2DoStep -> _call ->
    ctypes -> C, then fmpy's status check).
    """
    with tempfile.TemporaryDirectory() as tmp:
        unzip = extract(str(fmu), unzipdir=str(Path(tmp) / "fmu"))
        slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        do_step = slave.doStep
        steps_done = 0

        def per_call() -> float:
            """Median over STEP_ROUNDS rounds of STEP_CALLS consecutive steps."""
            nonlocal steps_done
            rounds = []
            for _ in range(STEP_ROUNDS):
                start = time.perf_counter()
                for i in range(steps_done, steps_done + STEP_CALLS):
                    do_step(i * STEP_H, STEP_H)
                rounds.append((time.perf_counter() - start) / STEP_CALLS)
                steps_done += STEP_CALLS
            return statistics.median(rounds)

        fmu_step = per_call()
        noop_step = None
        lib = compile_noop(Path(tmp))
        if lib is not None:
            real = slave._functions["fmi2DoStep"]
            noop = lib.noop
            noop.argtypes, noop.restype = real.argtypes, real.restype
            # fmpy's own attribute on its function pointers, read when it logs a call
            noop.argnames = real.argnames  # type: ignore[attr-defined]
            slave._functions["fmi2DoStep"] = noop
            noop_step = per_call()
            slave._functions["fmi2DoStep"] = real
        slave.terminate()
        slave.freeInstance()
    return fmu_step, noop_step


def cheapest(rows: list[Row], implementation: str, solver: str, limit: float) -> Row | None:
    """The fastest run of ``solver`` whose max |error in x| is at most ``limit``."""
    ok = [r for r in rows if r.implementation == implementation and r.solver == solver
          and r.max_error_x <= limit]
    return min(ok, key=lambda r: r.seconds) if ok else None


def print_table(rows: list[Row], times: np.ndarray) -> None:
    """The Markdown table of every configuration."""
    print(f"Default experiment {times[0]:g}..{times[-1]:g} s, communication step "
          f"{times[1] - times[0]:g} s ({len(times) - 1} steps), one core; error = max |x - x_ref| "
          "at the communication points, x_ref = FMU exact solver at rtol 1e-13 (rows with another "
          "H: communication step H, error at those points).\n")
    print("| implementation | solver | rtol | time [ms] | steps | rhs evals | max abs error in x [m] |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r.implementation} | {r.solver} | {r.rtol:.0e} | {r.seconds * 1e3:.2f} | "
              f"{r.steps} | {r.rhs_evals} | {r.max_error_x:.1e} |")


def verdict(ok: bool) -> str:
    """'met' or 'NOT met'."""
    return "met" if ok else "NOT met"


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point: run the Python side and print the combined table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fmu", type=Path, required=True, help="WheelsetBogie.fmu")
    parser.add_argument("--fmu-results", type=Path, help="TSV written by the Rust bench")
    parser.add_argument("--reference", type=Path,
                        help="x_ref at the communication points, little-endian f64")
    args = parser.parse_args(argv)

    md = read_model_description(str(args.fmu))
    times = communication_points(md)
    p = real_starts(md)
    if args.reference is not None:
        reference = np.fromfile(args.reference, dtype="<f8")
    else:
        reference = reference_through_fmpy(args.fmu, times)
    if reference.shape != times.shape:
        raise SystemExit(f"reference has {reference.size} values, expected {times.size}")

    rows: list[Row] = []
    abi_step: float | None = None
    notes: list[str] = []
    if args.fmu_results is not None:
        rows, abi_step, notes = read_fmu_results(args.fmu_results)
    for method in ("DOP853", "LSODA"):
        for rtol in SCIPY_TOLERANCES:
            print(f"bench: scipy {method} rtol {rtol:g} ...", file=sys.stderr, flush=True)
            rows.append(time_scipy(method, rtol, p, times, reference))
    print("bench: fmpy per-step cost ...", file=sys.stderr, flush=True)
    fmpy_step, noop_step = per_step_through_fmpy(args.fmu, md)

    print()
    print_table(rows, times)
    print()
    labels = [r.solver for r in rows if r.implementation == "FMU via C ABI"
              and r.solver.startswith("exact")]
    for label in dict.fromkeys(labels):  # "exact" (DefaultExperiment's H), then coarser H
        fmu_best = cheapest(rows, "FMU via C ABI", label, TARGET_ERROR)
        if fmu_best is None:
            print(f"- FMU {label}: no run reached max |error in x| <= {TARGET_ERROR:g} m")
            continue
        print(f"- FMU {label} at max |error in x| <= {TARGET_ERROR:g} m: "
              f"{fmu_best.seconds * 1e3:.2f} ms (rtol {fmu_best.rtol:g}); target <= "
              f"{TARGET_TIME * 1e3:g} ms: {verdict(fmu_best.seconds <= TARGET_TIME)}")
        for method in ("DOP853", "LSODA"):
            sp = cheapest(rows, "scipy solve_ivp", method, TARGET_ERROR)
            if sp is None:
                print(f"  - scipy {method}: no run reached max |error in x| <= {TARGET_ERROR:g} m")
                continue
            ratio = sp.seconds / fmu_best.seconds
            target = f"; target >= {TARGET_SPEEDUP:g}x: {verdict(ratio >= TARGET_SPEEDUP)}" \
                if method == "DOP853" else ""
            print(f"  - matched accuracy: scipy {method} {sp.seconds * 1e3:.0f} ms (rtol "
                  f"{sp.rtol:g}, error {sp.max_error_x:.1e} m): FMU {ratio:.0f}x faster{target}")
    most_accurate = min((r for r in rows if r.implementation == "scipy solve_ivp"),
                        key=lambda r: r.max_error_x)
    fmu_exact = [r for r in rows if r.implementation == "FMU via C ABI" and r.solver == "exact"]
    if fmu_exact:
        fastest = min(fmu_exact, key=lambda r: r.seconds)
        print(f"- at the FMU's own accuracy: the most accurate scipy run ({most_accurate.solver}, "
              f"rtol {most_accurate.rtol:g}, error {most_accurate.max_error_x:.1e} m) takes "
              f"{most_accurate.seconds * 1e3:.0f} ms, "
              f"{most_accurate.seconds / fastest.seconds:.0f}x the FMU's "
              f"{fastest.seconds * 1e3:.2f} ms (error {fastest.max_error_x:.1e} m)")
    line = f"- one fmi2DoStep at H = {STEP_H * 1e3:g} ms through fmpy: {fmpy_step * 1e6:.2f} us"
    if noop_step is not None:
        share = fmpy_step - noop_step
        line += (f"; fmpy calling a do-nothing C function: {noop_step * 1e6:.2f} us; FMU's share "
                 f"{share * 1e6:.2f} us ({100 * share / fmpy_step:.0f} %); target share < fmpy's "
                 f"own: {verdict(share < noop_step)}")
    else:
        line += " (no C compiler for the do-nothing function: fmpy's own cost not measured)"
    print(line)
    if abi_step is not None:
        print(f"- the same step in-process through the C ABI (incl. one fmi2GetReal): "
              f"{abi_step * 1e6:.2f} us")
    for n in notes:
        print(f"- note: {n}")


if __name__ == "__main__":
    main()
