"""The allowed-GPE study for any vehicle, from one TOML file.

Usage::

    python -m wheelsetbogie.study --vehicle FILE.toml [--out DIR] [--map A,B ...]
    cargo xtask study --vehicle FILE.toml [--out DIR]        # builds the FMU first

For the vehicle of the file (README.md documents the format) it computes

* the allowed GPE: the largest e that keeps the amplitude of x and of the contact force
  F inside their limits over the speed range, from formula (17) and its force
  amplitude (both linear in e), checked by the exact solver held at the worst speeds;
  where the resonance lies against the speed range;
* the exact solver held at speeds across the range with the allowed e, against (17);
* design maps: the allowed e over a grid of two vehicle parameters (default s x k,
  +-50 %), every node (or a sub-grid) checked by the exact solver at its worst speed;
* with a [tolerance] section, the tolerance Monte Carlo: the share of the batch that
  exceeds each limit, with its 95 % interval, and the worst speeds;

prints a one-screen summary and writes ``index.html`` (pictures, CSV, ``study.json``)
into DIR (default ``results/study/<name>/``). A bad file, or parameters the FMU
refuses, give one message and exit status 2, and nothing is written.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from . import fmu as fmu_mod
from . import paths
from .formula17 import BoolArray, FloatArray, ModelConstants, speed_grid_size, worst_over_range
from .parallel import HeldTask, available_cores, run_held
from .tolerance import MonteCarlo, analytic_share, monte_carlo
from .vehicle import Limits, MapSpec, VehicleFile, VehicleFileError, load, map_spec

MS_TO_KMH = 3.6
#: Speeds of the exact-solver sweep of the resonance curve: spread over the range,
#: and more around the resonance where the curve turns.
SWEEP_SPEEDS, SWEEP_RESONANCE_SPEEDS = 24, 12
EXIT_BAD_INPUT = 2


@dataclass(frozen=True)
class AllowedGpe:
    """The largest e for each limit over the speed range, and where it is set."""

    limits: Limits
    e_x: float  # allowed by the limit on x alone [m]
    v_worst_x: float  # [m/s]
    e_F: float  # allowed by the limit on F alone [m]
    v_worst_F: float

    @property
    def e_allowed(self) -> float:
        """The smaller of the two [m]."""
        return min(self.e_x, self.e_F)

    @property
    def limiting(self) -> str:
        """Which limit decides: "x" or "F"."""
        return "x" if self.e_x <= self.e_F else "F"


def allowed_gpe(params: dict[str, float], limits: Limits) -> AllowedGpe:
    """Both amplitudes are proportional to e, so e_max = limit / (largest amplitude
    per unit e over the range); the largest is found on a grid and refined."""
    m = ModelConstants(params)
    lo, hi = limits.speed_range
    grid = speed_grid_size(lo, hi, params["R"] * float(m.kappa))
    px, vx = worst_over_range(lambda v: m.x_amplitude(v, e=1.0), lo, hi, grid, 1)
    pf, vf = worst_over_range(lambda v: m.force_amplitude(v, e=1.0), lo, hi, grid, 1)
    return AllowedGpe(limits, limits.max_x_amplitude / float(px[0]), float(vx[0]),
                      limits.max_force_amplitude / float(pf[0]), float(vf[0]))


@dataclass(frozen=True)
class DesignMap:
    """The allowed e over a grid of two parameters (index [iy, ix])."""

    spec: MapSpec
    x_values: FloatArray
    y_values: FloatArray
    allowed: FloatArray  # [m]
    limiting_x: BoolArray  # True where the limit on x decides
    x_over_F: FloatArray  # e allowed by the x limit / by the F limit (1 where they swap)
    worst_speed: FloatArray  # of the deciding limit [m/s]
    checked: BoolArray  # True at the nodes the exact solver checks
    #: the exact solver's deciding amplitude / formula (17)'s at the same speed (NaN: unchecked)
    exact_ratio: FloatArray


def map_nodes(spec: MapSpec, params: dict[str, float]) -> tuple[FloatArray, FloatArray]:
    """Each map axis: the parameter's value times 1 - span .. 1 + span."""
    factors = np.linspace(1 - spec.span, 1 + spec.span, spec.points)
    return params[spec.x] * factors, params[spec.y] * factors


def design_map(params: dict[str, float], limits: Limits, spec: MapSpec) -> DesignMap:
    """The map by formula (17) at every node (the exact check is filled in later)."""
    xs, ys = map_nodes(spec, params)
    gx, gy = np.meshgrid(xs, ys)
    nodes = {k: np.full(gx.size, v) for k, v in params.items()}
    nodes[spec.x], nodes[spec.y] = gx.ravel(), gy.ravel()
    from .tolerance import peaks_per_e  # the Monte Carlo's blocked peak search

    widths = nodes["R"] * ModelConstants(nodes).kappa
    grid = speed_grid_size(*limits.speed_range, float(np.min(widths)))
    px, vx, pf, vf = peaks_per_e(nodes, limits, grid)
    e_x, e_f = limits.max_x_amplitude / px, limits.max_force_amplitude / pf
    by_x = e_x <= e_f
    checked = np.zeros((spec.points, spec.points), dtype=bool)
    if spec.exact_points:
        idx = np.unique(np.round(np.linspace(0, spec.points - 1, spec.exact_points)).astype(int))
        checked[np.ix_(idx, idx)] = True
    shape = gx.shape
    return DesignMap(spec, xs, ys, np.minimum(e_x, e_f).reshape(shape), by_x.reshape(shape),
                     (e_x / e_f).reshape(shape),
                     np.where(by_x, vx, vf).reshape(shape), checked,
                     np.full(shape, np.nan))


def sweep_speeds(limits: Limits, v_res: float) -> FloatArray:
    """The speeds of the exact sweep: spread over the range (from 5 % of the top
    speed: below, the amplitudes vanish), plus a cluster at the resonance if it lies
    in the range."""
    lo, hi = limits.speed_range
    spread = np.linspace(max(lo, 0.05 * hi), hi, SWEEP_SPEEDS)
    near = np.linspace(0.94 * v_res, 1.06 * v_res, SWEEP_RESONANCE_SPEEDS)
    near = near[(near >= lo) & (near <= hi)]
    return np.unique(np.concatenate([spread, near]))


@dataclass
class StudyResult:
    """Everything the summary, the report and study.json show."""

    vehicle: VehicleFile
    gpe: AllowedGpe
    omega: float
    v_res: float
    checks: list[fmu_mod.HeldRun]
    sweep: list[fmu_mod.HeldRun]
    fmu_output_deviation: float
    maps: list[DesignMap]
    mc: MonteCarlo | None
    e_at_resonance: float  # allowed e if the range reached past the resonance [m]
    exact_runs: int
    run_time: float = 0.0


def run_study(vehicle: VehicleFile, handle: fmu_mod.FmuHandle, maps: list[MapSpec],
              jobs: int | None) -> StudyResult:
    """Computes the study (writes nothing)."""
    p, limits = vehicle.params, vehicle.limits
    m = ModelConstants(p)
    omega, v_res = math.sqrt(m.omega_sq), float(m.v_res)
    gpe = allowed_gpe(p, limits)

    # The FMU's own resonance outputs at the worst speeds, against this formula.
    worst = np.array([gpe.v_worst_x, gpe.v_worst_F])
    outputs = fmu_mod.resonance_outputs(handle, p, worst)
    deviation = max(
        float(np.max(np.abs(outputs["x_amplitude"] / m.x_amplitude(worst) - 1))),
        float(np.max(np.abs(outputs["F_amplitude"] / m.force_amplitude(worst) - 1))))

    # Past the top speed to the resonance: what the margin is worth.
    reach = Limits(limits.max_x_amplitude, limits.max_force_amplitude,
                   (limits.speed_range[0], max(limits.speed_range[1], 1.2 * v_res)))
    e_at_resonance = allowed_gpe(p, reach).e_allowed

    design_maps = [design_map(p, limits, spec) for spec in maps]
    checks = [HeldTask(p, v, gpe.e_allowed) for v in sorted({gpe.v_worst_x, gpe.v_worst_F})]
    sweep = [HeldTask(p, float(v), gpe.e_allowed) for v in sweep_speeds(limits, v_res)]
    map_tasks: list[tuple[DesignMap, tuple[int, int], HeldTask]] = []
    for dm in design_maps:
        for iy, ix in zip(*np.nonzero(dm.checked), strict=True):
            node = dict(p)
            node[dm.spec.x], node[dm.spec.y] = float(dm.x_values[ix]), float(dm.y_values[iy])
            map_tasks.append((dm, (int(iy), int(ix)),
                              HeldTask(node, float(dm.worst_speed[iy, ix]),
                                       float(dm.allowed[iy, ix]))))
    tasks = checks + sweep + [t for _, _, t in map_tasks]
    runs = run_held(handle, tasks, "exact solver", jobs)
    # Against (17) at the run's own mean speed: the held speed creeps up a little (the
    # eccentric force's mean propels), which on a steep flank would read as an error.
    for (dm, (iy, ix), task), run in zip(map_tasks, runs[len(checks) + len(sweep):], strict=True):
        at_node = ModelConstants(task.params)
        if dm.limiting_x[iy, ix]:
            formula = at_node.x_amplitude(run.mean_speed, run.e)
            dm.exact_ratio[iy, ix] = run.x_amplitude / float(formula)
        else:
            formula = at_node.force_amplitude(run.mean_speed, run.e)
            dm.exact_ratio[iy, ix] = run.F_amplitude / float(formula)

    mc = monte_carlo(p, limits, vehicle.tolerance) if vehicle.tolerance else None
    return StudyResult(vehicle, gpe, omega, v_res, runs[:len(checks)],
                       runs[len(checks):len(checks) + len(sweep)], deviation, design_maps, mc,
                       e_at_resonance, len(tasks))


def kmh(v: float) -> str:
    """A speed in km/h, one decimal."""
    return f"{v * MS_TO_KMH:.1f} km/h"


def resonance_line(r: StudyResult) -> str:
    """Where the resonance lies against the speed range, and its margin."""
    lo, hi = r.vehicle.limits.speed_range
    head = f"Resonance v_res = R*omega = {kmh(r.v_res)} (omega = {r.omega:.3f} rad/s)"
    if r.v_res > hi:
        return (f"{head} lies ABOVE the top speed {hi * MS_TO_KMH:g} km/h: margin "
                f"{kmh(r.v_res - hi)} ({(r.v_res / hi - 1) * 100:.1f} % of the top speed); "
                f"running at the resonance would allow only e <= {r.e_at_resonance * 1e3:.4f} mm")
    if r.v_res < lo:
        return (f"{head} lies BELOW the speed range (from {lo * MS_TO_KMH:g} km/h): the vehicle "
                "passes it while accelerating, outside this study's range")
    return f"{head} lies inside the speed range"


def sweep_deviation(r: StudyResult) -> tuple[float, float]:
    """Largest relative deviation of the exact sweep from (17) at each run's mean
    speed, for x and for F."""
    m = ModelConstants(r.vehicle.params)
    dx = max(abs(s.x_amplitude / float(m.x_amplitude(s.mean_speed, s.e)) - 1) for s in r.sweep)
    df = max(abs(s.F_amplitude / float(m.force_amplitude(s.mean_speed, s.e)) - 1) for s in r.sweep)
    return dx, df


def summary_lines(r: StudyResult) -> list[str]:
    """The one-screen summary (after its header line)."""
    g, lim = r.gpe, r.vehicle.limits
    lo, hi = (v * MS_TO_KMH for v in lim.speed_range)
    out = [
        f"Allowed GPE over {lo:g}..{hi:g} km/h: e <= {g.e_allowed * 1e3:.4f} mm, "
        f"set by the limit on {g.limiting}",
        f"  amplitude of x <= {lim.max_x_amplitude * 1e3:g} mm needs e <= {g.e_x * 1e3:.4f} mm "
        f"(worst at {kmh(g.v_worst_x)})",
        f"  amplitude of F <= {lim.max_force_amplitude / 1e3:g} kN needs e <= {g.e_F * 1e3:.4f} mm "
        f"(worst at {kmh(g.v_worst_F)})",
    ]
    for c in r.checks:
        out.append(f"  exact solver held at {kmh(c.speed)}, e = {c.e * 1e3:.4f} mm: "
                   f"x {c.x_amplitude * 1e3:.4f} mm ({c.x_amplitude / lim.max_x_amplitude * 100:.1f} % "
                   f"of its limit), F {c.F_amplitude / 1e3:.4f} kN "
                   f"({c.F_amplitude / lim.max_force_amplitude * 100:.1f} %)")
    out.append(resonance_line(r))
    if "e" in r.vehicle.given:
        e = r.vehicle.params["e"]
        verdict = "inside" if e <= g.e_allowed else "EXCEEDS"
        out.append(f"The file's e = {e * 1e3:g} mm is {e / g.e_allowed * 100:.0f} % of the allowed: "
                   f"{verdict} the limits")
    dx, df = sweep_deviation(r)
    out.append(f"Exact solver held at {len(r.sweep)} speeds with the allowed e: amplitudes within "
               f"{dx * 100:.3f} % (x), {df * 100:.3f} % (F) of formula (17)")
    out.append(f"FMU outputs x_amplitude, F_amplitude at the worst speeds: within "
               f"{r.fmu_output_deviation:.1e} of this study's formula (17)")
    for dm in r.maps:
        s = dm.spec
        best = np.unravel_index(int(np.argmax(dm.allowed)), dm.allowed.shape)
        out.append(f"Design map {s.x} x {s.y} (+-{s.span * 100:g} %, {s.points} x {s.points}): allowed e "
                   f"{np.min(dm.allowed) * 1e3:.4f}..{np.max(dm.allowed) * 1e3:.4f} mm, largest at "
                   f"{s.x} = {dm.x_values[best[1]]:.4g}, {s.y} = {dm.y_values[best[0]]:.4g}")
        ratios = dm.exact_ratio[dm.checked]
        if ratios.size:
            dev = float(np.max(np.abs(ratios - 1)))
            out.append(f"  exact solver at {ratios.size} nodes (each at its worst speed with its "
                       f"allowed e): the deciding amplitude within {dev * 100:.3f} % of formula (17)")
    if r.mc is not None:
        mc = r.mc
        out.append(f"Tolerance Monte Carlo ({mc.tolerance.describe()}; {mc.tolerance.samples} "
                   f"wheelsets, seed {mc.tolerance.seed}):")
        out.append(f"  exceed the limit on x: {mc.exceed_x.text()}")
        out.append(f"  exceed the limit on F: {mc.exceed_F.text()}")
        out.append(f"  exceed either:         {mc.exceed_any.text()}")
        if not mc.tolerance.scatter:
            out.append(f"  closed form P(|e| > {g.e_allowed * 1e3:.4f} mm) = "
                       f"{analytic_share(mc.tolerance, g.e_allowed) * 100:.2f} %")
    return out


def held_json(run: fmu_mod.HeldRun, limits: Limits) -> dict[str, float]:
    """A held run in study.json."""
    return {"speed_m_s": run.speed, "mean_speed_m_s": run.mean_speed, "e_m": run.e,
            "x_amplitude_m": run.x_amplitude, "F_amplitude_N": run.F_amplitude,
            "x_share_of_limit": run.x_amplitude / limits.max_x_amplitude,
            "F_share_of_limit": run.F_amplitude / limits.max_force_amplitude}


def study_json(r: StudyResult, files: dict[str, list[str]]) -> dict[str, Any]:
    """The machine-readable result (SI units throughout)."""
    g, lim, v = r.gpe, r.vehicle.limits, r.vehicle
    lo, hi = lim.speed_range
    dx, df = sweep_deviation(r)
    data: dict[str, Any] = {
        "schema": "wheelsetbogie-study/1",
        "name": v.name,
        "vehicle_file": str(v.path),
        "parameters": v.params,
        "limits": {"max_x_amplitude_m": lim.max_x_amplitude,
                   "max_force_amplitude_N": lim.max_force_amplitude,
                   "speed_range_m_s": [lo, hi]},
        "allowed_e_m": g.e_allowed,
        "limiting": g.limiting,
        "allowed_e_m_by_limit": {"x": g.e_x, "F": g.e_F},
        "worst_speed_m_s": {"x": g.v_worst_x, "F": g.v_worst_F},
        "resonance": {"v_res_m_s": r.v_res, "omega_rad_s": r.omega,
                      "position": "above" if r.v_res > hi else "below" if r.v_res < lo else "inside",
                      "margin_above_top_speed_m_s": r.v_res - hi,
                      "allowed_e_at_resonance_m": r.e_at_resonance},
        "exact_check": [held_json(c, lim) for c in r.checks],
        "exact_sweep": {"runs": len(r.sweep), "max_rel_deviation_x": dx, "max_rel_deviation_F": df},
        "fmu_outputs_max_rel_deviation": r.fmu_output_deviation,
        "design_maps": [{
            "x": dm.spec.x, "y": dm.spec.y, "span": dm.spec.span, "points": dm.spec.points,
            "allowed_e_min_m": float(np.min(dm.allowed)), "allowed_e_max_m": float(np.max(dm.allowed)),
            "exact_nodes": int(np.count_nonzero(dm.checked)),
            "exact_ratio_min": float(np.nanmin(dm.exact_ratio)) if dm.checked.any() else None,
            "exact_ratio_max": float(np.nanmax(dm.exact_ratio)) if dm.checked.any() else None,
            "csv": f"design_map_{dm.spec.x}_{dm.spec.y}.csv"} for dm in r.maps],
        "tolerance": None,
        "exact_runs": r.exact_runs,
        "run_time_s": r.run_time,
        "files": files,
    }
    if r.mc is not None:
        mc, tol = r.mc, r.mc.tolerance
        def share(s: Any) -> dict[str, float]:
            return {"share": s.share, "ci95_low": s.low, "ci95_high": s.high, "count": s.count}
        data["tolerance"] = {
            "distribution": tol.distribution, "samples": tol.samples, "seed": tol.seed,
            "e_mean_m" if tol.distribution == "normal" else "e_min_m": tol.e_a,
            "e_std_m" if tol.distribution == "normal" else "e_max_m": tol.e_b,
            "scatter_rel_std": tol.scatter,
            "exceed_x": share(mc.exceed_x), "exceed_F": share(mc.exceed_F),
            "exceed_any": share(mc.exceed_any),
            "analytic_exceed_any": None if tol.scatter else analytic_share(tol, g.e_allowed),
        }
    return data


def parse_map(text: str) -> tuple[str, str]:
    """'A,B' -> (A, B)."""
    parts = [t.strip() for t in text.split(",")]
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"--map takes two parameter names A,B (got {text!r})")
    return parts[0], parts[1]


def fail(message: str) -> NoReturn:
    """One message on stderr, exit status 2."""
    print(f"study: {message}", file=sys.stderr)
    raise SystemExit(EXIT_BAD_INPUT)


def main(argv: list[str] | None = None) -> StudyResult:
    """Command-line entry point; returns the result (also printed and written)."""
    parser = argparse.ArgumentParser(prog="python -m wheelsetbogie.study",
                                     description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--vehicle", type=Path, required=True, help="the vehicle file (TOML)")
    parser.add_argument("--out", type=Path, default=None,
                        help="output directory (default: results/study/<name>/ in the repository)")
    parser.add_argument("--fmu", type=Path, default=None,
                        help=f"the FMU (default: {paths.default_fmu_path()})")
    parser.add_argument("--map", type=parse_map, action="append", default=None, metavar="A,B",
                        help="a design map over parameters A and B (repeatable; replaces the "
                             "file's [map] parameters; default s,k)")
    parser.add_argument("--jobs", type=int, default=None,
                        help=f"processes for the exact solver (default: all {available_cores()} cores)")
    args = parser.parse_args(argv)
    started = time.perf_counter()

    fmu_path = args.fmu if args.fmu is not None else paths.default_fmu_path()
    if not fmu_path.is_file():
        print(f"study: FMU not found: {fmu_path} (build it with `cargo xtask fmu`)", file=sys.stderr)
        raise SystemExit(1)
    with fmu_mod.opened(fmu_path) as handle:
        try:
            vehicle = load(args.vehicle, handle.parameters)
            table = _map_table(args.vehicle)
            maps = ([map_spec(table, pair) for pair in args.map] if args.map
                    else list(vehicle.maps))
        except VehicleFileError as err:
            fail(f"{args.vehicle}: {err}")
        try:
            fmu_mod.check_parameters(handle, vehicle.params)
        except fmu_mod.FmuRefused as err:
            fail(f"{args.vehicle}: the FMU refuses this vehicle: {err}")
        result = run_study(vehicle, handle, maps, args.jobs)

    out = args.out if args.out is not None else paths.REPO_ROOT / "results" / "study" / vehicle.slug
    from .report import write_report  # matplotlib only once there is something to draw

    result.run_time = time.perf_counter() - started
    files = write_report(out, result)
    result.run_time = time.perf_counter() - started
    (out / "study.json").write_text(json.dumps(study_json(result, files), indent=2) + "\n")
    shutil.copyfile(args.vehicle, out / "vehicle.toml")

    print(f"WheelsetBogie allowed-GPE study: {vehicle.name} ({args.vehicle})")
    for line in summary_lines(result):
        print(line)
    print(f"Wrote {out / 'index.html'} ({len(files['pictures'])} pictures, "
          f"{len(files['csv'])} CSV files, study.json) in {result.run_time:.1f} s "
          f"({result.exact_runs} exact-solver runs)")
    return result


def _map_table(path: Path) -> dict[str, Any]:
    """The raw [map] table of a file that :func:`load` has accepted."""
    import tomllib

    table = tomllib.loads(path.read_text("utf-8")).get("map", {})
    return table if isinstance(table, dict) else {}


if __name__ == "__main__":
    main()
    sys.exit(0)
