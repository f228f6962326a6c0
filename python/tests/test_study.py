"""The allowed-GPE study (python -m wheelsetbogie.study) end to end: the default vehicle
gives the demo's answer; the coach and the tram give what a direct computation through
the FMU's resonance outputs gives; the Monte Carlo's shares match the closed form; every
bad vehicle file is refused with its message, exit status 2 and nothing written."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.optimize import minimize_scalar
from wheelsetbogie import demo, study, tolerance
from wheelsetbogie.fmu import ExtractedFmu, real_starts
from wheelsetbogie.formula17 import ModelConstants
from wheelsetbogie.vehicle import Limits, Tolerance

REPO = Path(__file__).resolve().parent.parent.parent
VEHICLES = REPO / "vehicles"
KMH = 3.6


@pytest.fixture(scope="module")
def studies(fmu_path: Path, tmp_path_factory: pytest.TempPathFactory,
            ) -> dict[str, tuple[study.StudyResult, Path]]:
    """Each vehicle file of the repository's studied once: (result, printed, out dir)."""
    def run(name: str) -> tuple[study.StudyResult, Path]:
        out = tmp_path_factory.mktemp(name)
        result = study.main(["--vehicle", str(VEHICLES / f"{name}.toml"), "--fmu", str(fmu_path),
                             "--out", str(out)])
        return result, out
    return {name: run(name) for name in ("default", "coach", "tram")}


def test_default_vehicle_equals_the_demo(studies: dict[str, tuple[study.StudyResult, Path]],
                                         model_description: Any) -> None:
    result, out = studies["default"]
    model = ModelConstants(real_starts(model_description))
    gpe = demo.allowed_gpe(model, 1e-3, 2e3, (0.0, 90.0 / KMH))
    # The demo takes the worst speed on a 4001-point grid, the study refines it: they
    # agree to the grid's (quadratic) error, and to the digits both print.
    assert result.gpe.e_allowed == pytest.approx(gpe.e_allowed, rel=1e-5)
    assert result.gpe.limiting == gpe.governing == "F"
    assert result.gpe.v_worst_x == pytest.approx(gpe.v_worst_x, abs=25.0 / 4000)
    assert result.gpe.v_worst_F == pytest.approx(gpe.v_worst_F, abs=25.0 / 4000)
    demo_line = gpe.lines()[0]
    study_line = study.summary_lines(result)[0]
    assert demo_line.startswith(study_line), (demo_line, study_line)
    data = json.loads((out / "study.json").read_text())
    assert data["allowed_e_m"] == result.gpe.e_allowed and data["limiting"] == "F"


def fmu_peak(fmu: ExtractedFmu, params: dict[str, float], name: str, lo: float, hi: float) -> tuple[float,
             float]:
    """The largest FMU output ``name`` (x_amplitude or F_amplitude) over speeds lo..hi,
    each read right after initializing the FMU held at that speed: a grid, then a
    bounded scalar search around its best point. Returns (peak, speed)."""
    slave = fmu.instantiate()

    def at(v: float) -> float:
        slave.reset()
        fmu.initialize(slave, dict(params, v0=v, M=params["c"] * params["R"] * v * v))
        out, v_fund = fmu.get(slave, [name, "v_fund"])
        assert v_fund == pytest.approx(v, rel=1e-12)
        return float(out)

    try:
        grid = np.linspace(lo, hi, 1201)
        values = np.array([at(v) for v in grid])
        i = int(np.argmax(values))
        a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
        best = minimize_scalar(lambda v: -at(v), bounds=(a, b), method="bounded",
                               options={"xatol": 1e-9})
        if -best.fun >= values[i]:
            return -float(best.fun), float(best.x)
        return float(values[i]), float(grid[i])
    finally:
        slave.freeInstance()


@pytest.mark.parametrize("name", ["coach", "tram"])
def test_vehicle_equals_a_direct_computation_through_the_fmu(studies: dict[str, tuple[study.StudyResult,
                                                             Path]], fmu: ExtractedFmu, name: str) -> None:
    result, out = studies[name]
    v = result.vehicle
    lo, hi = v.limits.speed_range
    params = dict(v.params)
    e = params["e"]
    peak_x, v_x = fmu_peak(fmu, params, "x_amplitude", lo, hi)
    peak_f, v_f = fmu_peak(fmu, params, "F_amplitude", lo, hi)
    e_x, e_f = v.limits.max_x_amplitude * e / peak_x, v.limits.max_force_amplitude * e / peak_f
    data = json.loads((out / "study.json").read_text())
    assert data["allowed_e_m"] == pytest.approx(min(e_x, e_f), rel=1e-7)
    assert data["limiting"] == ("x" if e_x <= e_f else "F")
    assert data["worst_speed_m_s"]["x"] == pytest.approx(v_x, abs=2e-3)
    assert data["worst_speed_m_s"]["F"] == pytest.approx(v_f, abs=2e-3)
    # The exact solver held at the deciding worst speed reaches the deciding limit.
    deciding = data["limiting"]
    check = min(data["exact_check"],
                key=lambda c: abs(c["speed_m_s"] - data["worst_speed_m_s"][deciding]))
    assert check[f"{deciding}_share_of_limit"] == pytest.approx(1.0, abs=0.01)
    for f in ["index.html", "allowed_gpe.png", "resonance_curve.png", "tolerance.png",
              "monte_carlo.csv", "exact_sweep.csv", "resonance_curve.csv", "vehicle.toml"]:
        assert (out / f).is_file(), f
    assert (out / f"design_map_{v.maps[0].x}_{v.maps[0].y}.png").is_file()


def test_the_coach_and_the_tram_are_what_their_files_say(studies: dict[str, tuple[study.StudyResult,
                                                         Path]]) -> None:
    coach, _ = studies["coach"]
    tram, _ = studies["tram"]
    assert 135 < coach.v_res * KMH < 145
    default, _ = studies["default"]
    assert tram.vehicle.params["s"] < 0.5 * default.vehicle.params["s"]  # soft guidance
    lo, hi = tram.vehicle.limits.speed_range
    assert lo < tram.v_res < hi


def test_summary_first_line_and_json(studies: dict[str, tuple[study.StudyResult, Path]],
                                     capsys: pytest.CaptureFixture[str]) -> None:
    result, out = studies["coach"]
    line = study.summary_lines(result)[0]
    assert re.fullmatch(r"Allowed GPE over 0\.\.160 km/h: e <= \d+\.\d{4} mm, set by the limit on [Fx]",
                        line), line
    data = json.loads((out / "study.json").read_text())
    for key in ("allowed_e_m", "limiting", "worst_speed_m_s", "exact_check", "resonance",
                "design_maps", "tolerance"):
        assert key in data, key
    assert set(data["worst_speed_m_s"]) == {"x", "F"}
    assert data["tolerance"]["exceed_any"]["ci95_low"] <= data["tolerance"]["exceed_any"]["share"]


def test_resonance_above_the_top_speed_states_its_margin(fmu_path: Path, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "slow.toml"
    path.write_text(textwrap.dedent("""\
        name = "slow coach"
        [vehicle]
        s = 2.0e7
        [limits]
        max_x_amplitude_mm = 1.0
        max_force_amplitude_kN = 2.0
        speed_range_kmh = [0.0, 90.0]
        [map]
        points = 5
        """))
    result = study.main(["--vehicle", str(path), "--fmu", str(fmu_path), "--out", str(tmp_path / "o")])
    printed = capsys.readouterr().out
    assert result.v_res > 90 / KMH
    assert result.gpe.v_worst_x == pytest.approx(90 / KMH)  # the top speed decides
    assert "lies ABOVE the top speed 90 km/h: margin" in printed
    assert result.e_at_resonance < result.gpe.e_allowed


# -- the tolerance Monte Carlo against the closed form ------------------------------


LIMITS = Limits(1e-3, 2e3, (0.0, 25.0))


@pytest.mark.parametrize("tol", [
    Tolerance("normal", 1.0e-4, 5.0e-5, 20_000, 1),
    Tolerance("normal", 0.3e-4, 1.0e-4, 20_000, 7),  # mostly folded at e = 0
    Tolerance("uniform", 0.0, 2.0e-4, 20_000, 3),
])
def test_monte_carlo_share_matches_the_closed_form(model_description: Any, tol: Tolerance) -> None:
    params = {k: v for k, v in real_starts(model_description).items()
              if k in ("m1", "m2", "Theta", "R", "s", "k", "c", "e")}
    gpe = study.allowed_gpe(params, LIMITS)
    mc = tolerance.monte_carlo(params, LIMITS, tol)
    for share, e_limit in ((mc.exceed_x, gpe.e_x), (mc.exceed_F, gpe.e_F),
                           (mc.exceed_any, gpe.e_allowed)):
        p = tolerance.analytic_share(tol, e_limit)
        assert share.low <= p <= share.high, (share, p)
        assert 0 < share.share < 1
    # The interval is tight enough that a closed form a tenth off lies outside it.
    p = tolerance.analytic_share(tol, gpe.e_allowed)
    assert not mc.exceed_any.low <= 1.1 * p <= mc.exceed_any.high


def test_wilson_interval_covers_95_percent() -> None:
    rng = np.random.default_rng(5)
    p, n = 0.03, 2000
    counts = rng.binomial(n, p, 4000)
    covered = np.mean([lo <= p <= hi for lo, hi in (tolerance.wilson(int(c), n) for c in counts)])
    assert 0.93 < covered < 0.97


# -- bad input ----------------------------------------------------------------------


GOOD = """\
name = "ok"
[vehicle]
s = 5.0e6
[limits]
max_x_amplitude_mm = 1.0
max_force_amplitude_kN = 2.0
speed_range_kmh = [0.0, 90.0]
"""

BAD = {
    "not TOML": ("name = \"x\"\n[vehicle\n", "not valid TOML"),
    "unknown top key": (GOOD + "[vehicel]\nm1 = 1.0\n",
                        "unknown key 'vehicel' in the top level (did you mean 'vehicle'?)"),
    "unknown vehicle key": (GOOD.replace("s = 5.0e6", "stiffness = 5.0e6"),
                            "unknown key 'stiffness' in [vehicle]"),
    "study sets v0": (GOOD.replace("s = 5.0e6", "v0 = 3.0"), "[vehicle] v0 cannot be set"),
    "string value": (GOOD.replace("s = 5.0e6", "s = \"5 MN/m\""),
                     "[vehicle] s must be a plain number in N/m"),
    "negative": (GOOD.replace("s = 5.0e6", "s = -5.0e6"),
                 "[vehicle] s = -5000000.0 N/m is out of the FMU's range: s must be >= 0"),
    "radius in mm": (GOOD.replace("s = 5.0e6", "R = 430.0"), "[vehicle] R = 430.0 m is far too large"),
    "no damping": (GOOD.replace("s = 5.0e6", "k = 0.0"), "[vehicle] k = 0 N.s/m is not allowed"),
    "force in N": (GOOD.replace("max_force_amplitude_kN = 2.0", "max_force_amplitude_kN = 2000.0"),
                   "max_force_amplitude_kN = 2000 is not allowed: it is in kN (not N)"),
    "unit in key": (GOOD.replace("max_force_amplitude_kN", "max_force_amplitude_N"),
                    "unknown key 'max_force_amplitude_N' in [limits] "
                    "(did you mean 'max_force_amplitude_kN'?)"),
    "missing limit": (GOOD.replace("max_x_amplitude_mm = 1.0\n", ""),
                      "[limits] max_x_amplitude_mm is missing"),
    "empty range": (GOOD.replace("[0.0, 90.0]", "[90.0, 90.0]"),
                    "speed_range_kmh = [90, 90] is empty or reversed"),
    "reversed range": (GOOD.replace("[0.0, 90.0]", "[90.0, 10.0]"),
                       "speed_range_kmh = [90, 10] is empty or reversed"),
    "range not two": (GOOD.replace("[0.0, 90.0]", "[90.0]"), "speed_range_kmh must be two numbers [LO, HI]"),
    "no name": (GOOD.replace("name = \"ok\"\n", ""), "name must be given"),
    "tolerance key of the other distribution": (
        GOOD + "[tolerance]\ne_mean_mm = 0.1\ne_std_mm = 0.05\ne_max_mm = 1.0\n",
        "e_max_mm belongs to distribution = \"uniform\""),
    "tolerance std": (GOOD + "[tolerance]\ne_mean_mm = 0.1\ne_std_mm = 0.0\n",
                      "[tolerance] e_std_mm must be > 0"),
    "bad distribution": (GOOD + "[tolerance]\ndistribution = \"lognormal\"\n",
                         "distribution = 'lognormal' is not allowed"),
    "map parameter": (GOOD + "[map]\nparameters = [\"s\", \"e\"]\n", "map parameter 'e' is not allowed"),
    "FMU refuses a guidance too stiff to integrate": (
        GOOD.replace("s = 5.0e6", "s = 1.0e10\nm1 = 1.0\nm2 = 1.0"),
        "the FMU refuses this vehicle: fmi2ExitInitializationMode: s, m1, m2, Theta, R give omega = "),
    "FMU refuses e >= R": (GOOD.replace("s = 5.0e6", "R = 0.01\ne = 0.02"),
                          "the FMU refuses this vehicle: fmi2ExitInitializationMode: "
                          "e = 0.02 m is not allowed"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_vehicle_file_is_refused(case: str, fmu_path: Path, tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    text, message = BAD[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exit_info:
        study.main(["--vehicle", str(path), "--fmu", str(fmu_path), "--out", str(out)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err, err
    assert len(err.strip().splitlines()) == 1, err  # one message
    assert not out.exists()  # nothing written


def test_exit_status_2_from_the_command_line(fmu_path: Path, tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(GOOD.replace("[0.0, 90.0]", "[50.0, 20.0]"))
    done = subprocess.run([sys.executable, "-m", "wheelsetbogie.study", "--vehicle", str(path),
                           "--fmu", str(fmu_path), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, cwd=REPO / "python")
    assert done.returncode == 2, done
    assert "speed_range_kmh = [50, 20] is empty or reversed" in done.stderr
    assert not (tmp_path / "out").exists()
