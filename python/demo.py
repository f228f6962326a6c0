#!/usr/bin/env python3
"""Simulate the WheelsetBogie FMU's default experiment and report the resonance passage.

The default experiment (0..100 s) accelerates the bogie from 1 m/s through the
resonance speed v_res = R*omega, where the wheelset's rotation frequency v/R equals
the natural frequency omega of the relative motion between wheelset and bogie frame.

Usage::

    python python/demo.py --fmu target/fmu/WheelsetBogie.fmu --out results

writes

* ``OUT/default_experiment.csv``: time and all outputs of the FMU, one row per
  communication point (output interval = the DefaultExperiment's stepSize);
* ``OUT/default_experiment.png``: relative displacement x (mm) and contact force
  F (kN) against the bogie speed v1 (km/h), with the resonance speed marked;

and prints a short summary: the resonance speed, the peak oscillation amplitude of x
(an envelope, see :func:`oscillation_envelope`) with the speed where it occurs, and
the extreme contact forces.

If ``--fmu`` is not given, the FMU is taken from ``$WHEELSET_FMU``, else from
``$CARGO_TARGET_DIR/fmu/WheelsetBogie.fmu``, else from
``<repo>/target/fmu/WheelsetBogie.fmu`` (built by ``cargo xtask fmu``).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # file output only, no display needed

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from fmpy import read_model_description, simulate_fmu  # noqa: E402
from scipy.ndimage import maximum_filter1d, minimum_filter1d, uniform_filter1d  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parent.parent
FMU_NAME = "WheelsetBogie.fmu"
MS_TO_KMH = 3.6

CSV_NAME = "default_experiment.csv"
PNG_NAME = "default_experiment.png"


def default_fmu_path() -> Path:
    """Return where the FMU is expected when no path is given explicitly.

    ``$WHEELSET_FMU`` wins; otherwise the FMU built by ``cargo xtask fmu`` under
    ``$CARGO_TARGET_DIR`` (relative paths are taken relative to the repository
    root), or under ``<repo>/target``.
    """
    explicit = os.environ.get("WHEELSET_FMU")
    if explicit:
        return Path(explicit)
    target_dir = os.environ.get("CARGO_TARGET_DIR")
    base = Path(target_dir) if target_dir else Path("target")
    if not base.is_absolute():
        base = REPO_ROOT / base
    return base / "fmu" / FMU_NAME


def output_names(model_description) -> list[str]:
    """Names of the FMU's output variables, in model-description order."""
    return [v.name for v in model_description.modelVariables if v.causality == "output"]


def simulate_default_experiment(fmu_path: Path):
    """Run the FMU's DefaultExperiment with fmpy.

    The output interval (and thus the communication step) is the DefaultExperiment's
    stepSize. Besides the outputs, the calculated parameters ``omega`` and ``v_res``
    are recorded so that the resonance speed comes from the FMU itself.

    Returns:
        ``(model_description, result)`` where ``result`` is fmpy's structured array
        with a ``time`` column and one column per recorded variable.
    """
    md = read_model_description(str(fmu_path))
    experiment = md.defaultExperiment
    if experiment is None or experiment.stepSize is None:
        raise RuntimeError(f"{fmu_path} has no DefaultExperiment with a stepSize")
    result = simulate_fmu(
        str(fmu_path),
        start_time=float(experiment.startTime or 0.0),
        stop_time=float(experiment.stopTime),
        output_interval=float(experiment.stepSize),
        output=output_names(md) + ["omega", "v_res"],
    )
    return md, result


def oscillation_envelope(x: np.ndarray, dt: float, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Split a sampled signal into its slow mean and its oscillation amplitude.

    The slow mean is the moving average of ``x`` over one ``period``; the amplitude is
    half of the local max - min of ``x`` minus that slow mean, over a centred sliding
    window spanning at least one period. For ``x = a + b*t + A*sin(2*pi*t/period)``
    the amplitude is ``A`` (up to sampling), independent of the offset ``a`` and the
    drift ``b``; a raw ``max(x)`` would instead include the static offset.

    Args:
        x: equidistantly sampled signal.
        dt: sample interval.
        period: oscillation period (for the FMU: 2*pi/omega).

    Returns:
        ``(slow_mean, amplitude)``, both of the same length as ``x``.
    """
    x = np.asarray(x, dtype=float)
    if dt <= 0 or period <= 0:
        raise ValueError("dt and period must be positive")
    # The moving average over the number of samples closest to one period cancels the
    # oscillation best; the max/min window spans at least one full period.
    mean_window = max(1, int(round(period / dt)))
    window = max(3, int(math.ceil(period / dt)) + 1)
    slow_mean = uniform_filter1d(x, size=mean_window, mode="nearest")
    oscillation = x - slow_mean
    upper = maximum_filter1d(oscillation, size=window, mode="nearest")
    lower = minimum_filter1d(oscillation, size=window, mode="nearest")
    return slow_mean, 0.5 * (upper - lower)


@dataclass
class Summary:
    """Key figures of the default experiment (SI units)."""

    omega: float
    v_res: float
    peak_amplitude: float
    peak_time: float
    peak_speed: float
    F_min: float
    F_max: float

    def lines(self) -> list[str]:
        """Human-readable summary lines."""
        return [
            f"Resonance speed v_res = R*omega: {self.v_res:.3f} m/s = "
            f"{self.v_res * MS_TO_KMH:.2f} km/h (omega = {self.omega:.3f} rad/s)",
            f"Peak oscillation amplitude of x: {self.peak_amplitude * 1e3:.3f} mm "
            f"at v1 = {self.peak_speed:.3f} m/s = {self.peak_speed * MS_TO_KMH:.2f} km/h "
            f"(t = {self.peak_time:.2f} s)",
            f"Contact force F: min {self.F_min / 1e3:.3f} kN, max {self.F_max / 1e3:.3f} kN",
        ]


@dataclass
class Envelope:
    """Envelope of x, and the bogie speed without its oscillation, per sample."""

    slow_mean: np.ndarray
    amplitude: np.ndarray
    slow_speed: np.ndarray


def summarize(result: np.ndarray, dt: float) -> tuple[Summary, Envelope]:
    """Compute the summary and the envelope of x from a simulation result.

    The speed where the peak amplitude occurs is the slow mean of v1 there (v1 itself
    oscillates slightly near the resonance).
    """
    omega = float(result["omega"][0])
    v_res = float(result["v_res"][0])
    period = 2.0 * math.pi / omega
    slow_mean, amplitude = oscillation_envelope(result["x"], dt, period)
    slow_speed, _ = oscillation_envelope(result["v1"], dt, period)
    i_peak = int(np.argmax(amplitude))
    summary = Summary(
        omega=omega,
        v_res=v_res,
        peak_amplitude=float(amplitude[i_peak]),
        peak_time=float(result["time"][i_peak]),
        peak_speed=float(slow_speed[i_peak]),
        F_min=float(np.min(result["F"])),
        F_max=float(np.max(result["F"])),
    )
    return summary, Envelope(slow_mean, amplitude, slow_speed)


def write_csv(path: Path, result: np.ndarray, columns: list[str]) -> None:
    """Write ``time`` and ``columns`` of ``result`` as CSV with full double precision."""
    names = ["time"] + columns
    table = np.column_stack([result[name] for name in names])
    np.savetxt(path, table, delimiter=",", header=",".join(names), comments="", fmt="%.17g")


def plot(path: Path, result: np.ndarray, summary: Summary, envelope: Envelope) -> None:
    """Plot x (mm) and F (kN) against v1 (km/h) in two stacked subplots.

    The envelope of x is drawn against the slow mean of v1, so that it does not
    zigzag with the small oscillation of v1 itself.
    """
    speed_kmh = result["v1"] * MS_TO_KMH
    slow_kmh = envelope.slow_speed * MS_TO_KMH
    slow_mean, amplitude = envelope.slow_mean, envelope.amplitude
    v_res_kmh = summary.v_res * MS_TO_KMH

    fig, (ax_x, ax_f) = plt.subplots(2, 1, sharex=True, figsize=(10, 7.5), constrained_layout=True)
    fig.suptitle("WheelsetBogie: run-up through the resonance (default experiment)")

    ax_x.plot(speed_kmh, result["x"] * 1e3, lw=0.6, color="tab:blue", label="x = x2 - x1")
    ax_x.plot(slow_kmh, (slow_mean + amplitude) * 1e3, lw=1.0, ls="--", color="tab:orange",
              label="envelope: slow mean ± amplitude")
    ax_x.plot(slow_kmh, (slow_mean - amplitude) * 1e3, lw=1.0, ls="--", color="tab:orange")
    i_peak = int(np.argmax(amplitude))
    ax_x.plot(slow_kmh[i_peak], (slow_mean[i_peak] + amplitude[i_peak]) * 1e3, "o",
              color="tab:red",
              label=f"peak amplitude {summary.peak_amplitude * 1e3:.2f} mm "
                    f"at {summary.peak_speed * MS_TO_KMH:.1f} km/h")
    ax_x.set_title("Relative displacement between wheelset and bogie frame")
    ax_x.set_ylabel("x [mm]")

    ax_f.plot(speed_kmh, result["F"] / 1e3, lw=0.6, color="tab:green", label="F")
    ax_f.set_title("Wheel/rail contact force")
    ax_f.set_ylabel("F [kN]")
    ax_f.set_xlabel("bogie speed v1 [km/h]")

    for ax in (ax_x, ax_f):
        ax.axvline(v_res_kmh, color="k", ls=":", lw=1.2,
                   label=f"resonance speed v_res = {v_res_kmh:.1f} km/h")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", fontsize="small")

    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> Summary:
    """Command-line entry point; returns the summary (also printed)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fmu", type=Path, default=None,
                        help=f"path to {FMU_NAME} (default: {default_fmu_path()})")
    parser.add_argument("--out", type=Path, required=True,
                        help="output directory for the CSV and PNG files")
    args = parser.parse_args(argv)

    fmu_path = args.fmu if args.fmu is not None else default_fmu_path()
    if not fmu_path.is_file():
        parser.error(f"FMU not found: {fmu_path} (build it with `cargo xtask fmu`)")
    args.out.mkdir(parents=True, exist_ok=True)

    md, result = simulate_default_experiment(fmu_path)
    dt = float(md.defaultExperiment.stepSize)
    summary, envelope = summarize(result, dt)

    csv_path = args.out / CSV_NAME
    png_path = args.out / PNG_NAME
    write_csv(csv_path, result, output_names(md))
    plot(png_path, result, summary, envelope)

    t = result["time"]
    print(f"WheelsetBogie default experiment: t = {t[0]:g} .. {t[-1]:g} s, "
          f"communication step {dt:g} s ({len(t)} samples)")
    for line in summary.lines():
        print(line)
    print(f"Wrote {csv_path} and {png_path}")
    return summary


if __name__ == "__main__":
    main()
    sys.exit(0)
