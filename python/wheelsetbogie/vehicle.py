"""The vehicle file: one TOML file with a vehicle's parameters, its limits and,
optionally, the GPE tolerance of a production batch and the design maps to draw.

The format is a contract (scripts write it); README.md documents it. Every key is
checked here before anything runs: an unknown key, a value of the wrong type, unit or
range, or an empty speed range raises :class:`VehicleFileError` with one message naming
the key and what is allowed. Relations between parameters (e < R) are the FMU's to
check; :mod:`wheelsetbogie.study` asks it before writing anything.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: The vehicle parameters a file may set: the FMU's physical parameters. Any left out
#: keeps the FMU's start value.
VEHICLE_KEYS = ("m1", "m2", "Theta", "R", "s", "k", "c", "e")
#: The parameters a design map or a tolerance may vary (e is the study's unknown).
VARIABLE_KEYS = ("m1", "m2", "Theta", "R", "s", "k", "c")
#: FMU parameters the study sets itself, with the reason a file may not.
STUDY_SETS = {
    "v0": "the study holds each speed itself (v0 = the speed)",
    "x0": "the study starts each run at its steady offset",
    "xdot0": "the study starts each run at its steady offset",
    "phi0": "the wheel's starting angle does not change an amplitude",
    "solver": "the study uses formula (17) and checks it with the exact solver",
    "M": "the study sets the torque that holds each speed against the drag",
}
#: Upper bounds that catch a length given in mm instead of m; far above any wheelset.
LENGTH_BOUNDS = {"R": (2.0, "a rolling radius of 0.43 m is R = 0.43"),
                 "e": (0.02, "a GPE of 0.1 mm is e = 1e-4")}

TOP_KEYS = ("name", "vehicle", "limits", "tolerance", "map")
LIMIT_KEYS = ("max_x_amplitude_mm", "max_force_amplitude_kN", "speed_range_kmh")
#: Bounds of the limits, in the units of their keys: a force limit above 1000 kN
#: (the weight on a wheelset is about 100 kN) is a force given in N.
MAX_X_LIMIT_MM = 100.0
MAX_FORCE_LIMIT_KN = 1000.0
MAX_SPEED_KMH = 600.0
DISTRIBUTIONS = {"normal": ("e_mean_mm", "e_std_mm"), "uniform": ("e_min_mm", "e_max_mm")}
TOLERANCE_COMMON = ("distribution", "samples", "seed")
MAX_E_MM = 20.0
MAX_STD_PERCENT = 25.0  # keeps a normal scatter 4 std away from zero
SAMPLES_RANGE = (100, 1_000_000)
MAP_KEYS = ("parameters", "span_percent", "points", "exact_points")
MAP_POINTS_RANGE = (5, 201)


class VehicleFileError(Exception):
    """A vehicle file that the study refuses; ``str()`` is the message for the user."""


@dataclass(frozen=True)
class Limits:
    """The limits in SI units."""

    max_x_amplitude: float  # m
    max_force_amplitude: float  # N
    speed_range: tuple[float, float]  # m/s


@dataclass(frozen=True)
class Tolerance:
    """The GPE of a batch (and, optionally, the scatter of other parameters), SI."""

    distribution: str  # "normal" or "uniform"
    e_a: float  # normal: mean; uniform: lower end [m]
    e_b: float  # normal: standard deviation; uniform: upper end [m]
    samples: int
    seed: int
    #: relative standard deviation of a vehicle parameter (0.1 = 10 %), by name
    scatter: dict[str, float] = field(default_factory=dict)

    def describe(self) -> str:
        """One line for the summary."""
        if self.distribution == "normal":
            text = f"normal e, mean {self.e_a * 1e3:g} mm, std {self.e_b * 1e3:g} mm"
        else:
            text = f"uniform e, {self.e_a * 1e3:g}..{self.e_b * 1e3:g} mm"
        if self.scatter:
            text += ", scatter " + ", ".join(f"{k} {v * 100:g} %" for k, v in self.scatter.items())
        return text


@dataclass(frozen=True)
class MapSpec:
    """One design map: two parameters, each over its file value times 1 -/+ span."""

    x: str
    y: str
    span: float  # 0.5 = +-50 %
    points: int  # grid points per axis
    exact_points: int  # nodes per axis checked by the exact solver (0: none)


@dataclass(frozen=True)
class VehicleFile:
    """A checked vehicle file."""

    path: Path
    name: str
    #: every FMU parameter of VEHICLE_KEYS, the file's value or the FMU's start value
    params: dict[str, float]
    #: the keys the file set
    given: tuple[str, ...]
    limits: Limits
    tolerance: Tolerance | None
    maps: tuple[MapSpec, ...]

    @property
    def slug(self) -> str:
        """The name as a directory name: letters, digits, '.', '_' and '-' kept, any
        other run of characters one '-'."""
        out, dash = [], False
        for ch in self.name.strip():
            if ch.isascii() and (ch.isalnum() or ch in "._-"):
                out.append(ch)
                dash = False
            elif not dash:
                out.append("-")
                dash = True
        return "".join(out).strip("-.") or "vehicle"


@dataclass(frozen=True)
class ParameterInfo:
    """What the FMU's description says about one Real parameter."""

    unit: str
    start: float
    min: float | None
    max: float | None


def _unknown(key: str, where: str, allowed: tuple[str, ...] | list[str], extra: str = "") -> str:
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    return (f"unknown key '{key}' in {where}{hint}; allowed: {', '.join(allowed)}{extra}")


def _number(value: Any, key: str, unit: str) -> float:
    """A TOML number as float; refuses strings (a unit written into the value),
    booleans, tables, NaN and infinity."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        got = type(value).__name__
        if isinstance(value, str):
            return_hint = f"a plain number in {unit}, without quotes or unit (got the string {value!r})"
        else:
            return_hint = f"a number in {unit} (got a TOML {got})"
        raise VehicleFileError(f"{key} must be {return_hint}")
    x = float(value)
    if not math.isfinite(x):
        raise VehicleFileError(f"{key} = {value} is not allowed: it must be a finite number in {unit}")
    return x


def _integer(value: Any, key: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise VehicleFileError(f"{key} must be a whole number from {lo} to {hi} (got {value!r})")
    if not lo <= value <= hi:
        raise VehicleFileError(f"{key} = {value} is not allowed: it must be from {lo} to {hi}")
    return value


def _table(data: dict[str, Any], key: str) -> dict[str, Any] | None:
    value = data.get(key)
    if value is None:
        return None
    if not isinstance(value, dict):
        raise VehicleFileError(f"'{key}' must be a table: write it as a [{key}] section")
    return value


def load(path: Path, fmu_parameters: dict[str, ParameterInfo]) -> VehicleFile:
    """Reads and checks a vehicle file against the FMU's parameters (their units,
    start values and ranges, from its model description)."""
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as err:
        raise VehicleFileError(f"cannot read the vehicle file: {err.strerror}") from err
    except UnicodeDecodeError as err:
        raise VehicleFileError("the vehicle file is not UTF-8 text (TOML must be)") from err
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise VehicleFileError(f"not valid TOML: {err}") from err

    for key in data:
        if key not in TOP_KEYS:
            raise VehicleFileError(_unknown(key, "the top level", list(TOP_KEYS)))
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        raise VehicleFileError("name must be given as a non-empty string (it names the output "
                               "directory), e.g. name = \"my coach\"")

    vehicle = _table(data, "vehicle") or {}
    params = {k: fmu_parameters[k].start for k in VEHICLE_KEYS}
    for key, value in vehicle.items():
        if key in STUDY_SETS:
            raise VehicleFileError(f"[vehicle] {key} cannot be set in a vehicle file: "
                                   f"{STUDY_SETS[key]}; allowed: {', '.join(VEHICLE_KEYS)}")
        if key not in VEHICLE_KEYS:
            raise VehicleFileError(_unknown(key, "[vehicle]", list(VEHICLE_KEYS),
                                            " (the FMU's parameter names, SI units)"))
        info = fmu_parameters[key]
        x = _number(value, f"[vehicle] {key}", info.unit)
        # A length in mm is the likelier mistake: say so before the range does.
        if key in LENGTH_BOUNDS and x > LENGTH_BOUNDS[key][0]:
            bound, example = LENGTH_BOUNDS[key]
            raise VehicleFileError(f"[vehicle] {key} = {value} m is far too large (at most {bound:g} m): "
                                   f"it is in metres, not mm; {example}")
        if info.min is not None and x < info.min:
            raise VehicleFileError(f"[vehicle] {key} = {value} {info.unit} is out of the FMU's "
                                   f"range: {key} must be >= {info.min:g} {info.unit}")
        if info.max is not None and x > info.max:
            raise VehicleFileError(f"[vehicle] {key} = {value} {info.unit} is out of the FMU's "
                                   f"range: {key} must be <= {info.max:g} {info.unit}")
        params[key] = x
    if params["k"] <= 0:
        raise VehicleFileError(f"[vehicle] k = {params['k']:g} N.s/m is not allowed: the study "
                               "needs damping k > 0 (without it formula (17) is infinite at the "
                               "resonance speed)")

    limits = _limits(_table(data, "limits"))
    tolerance_table = _table(data, "tolerance")
    tolerance = _tolerance(tolerance_table) if tolerance_table is not None else None
    map_table = _table(data, "map")
    maps = (map_spec(map_table or {}, None),)
    return VehicleFile(path=path, name=name.strip(), params=params, given=tuple(vehicle),
                       limits=limits, tolerance=tolerance, maps=maps)


def _limits(table: dict[str, Any] | None) -> Limits:
    if table is None:
        raise VehicleFileError("the [limits] section is missing; it needs "
                               + ", ".join(LIMIT_KEYS))
    for key in table:
        if key not in LIMIT_KEYS:
            raise VehicleFileError(_unknown(key, "[limits]", list(LIMIT_KEYS),
                                            " (units as in the key: mm, kN, km/h)"))
    for key in LIMIT_KEYS:
        if key not in table:
            raise VehicleFileError(f"[limits] {key} is missing; [limits] needs "
                                   + ", ".join(LIMIT_KEYS))
    x_mm = _number(table["max_x_amplitude_mm"], "[limits] max_x_amplitude_mm", "mm")
    if not 0 < x_mm <= MAX_X_LIMIT_MM:
        raise VehicleFileError(f"[limits] max_x_amplitude_mm = {x_mm:g} is not allowed: it is in "
                               f"mm and must be > 0 and <= {MAX_X_LIMIT_MM:g}")
    f_kn = _number(table["max_force_amplitude_kN"], "[limits] max_force_amplitude_kN", "kN")
    if not 0 < f_kn <= MAX_FORCE_LIMIT_KN:
        raise VehicleFileError(f"[limits] max_force_amplitude_kN = {f_kn:g} is not allowed: it is "
                               f"in kN (not N) and must be > 0 and <= {MAX_FORCE_LIMIT_KN:g}")
    rng = table["speed_range_kmh"]
    key = "[limits] speed_range_kmh"
    if not isinstance(rng, list) or len(rng) != 2:
        raise VehicleFileError(f"{key} must be two numbers [LO, HI] in km/h (got {rng!r})")
    lo, hi = (_number(x, key, "km/h") for x in rng)
    if not 0 <= lo < hi:
        raise VehicleFileError(f"{key} = [{lo:g}, {hi:g}] is empty or reversed: it must be "
                               "[LO, HI] in km/h with 0 <= LO < HI")
    if hi > MAX_SPEED_KMH:
        raise VehicleFileError(f"{key} = [{lo:g}, {hi:g}] is not allowed: it is in km/h and HI "
                               f"must be <= {MAX_SPEED_KMH:g}")
    return Limits(x_mm * 1e-3, f_kn * 1e3, (lo / 3.6, hi / 3.6))


def _tolerance(table: dict[str, Any]) -> Tolerance:
    dist = table.get("distribution", "normal")
    if dist not in DISTRIBUTIONS:
        raise VehicleFileError(f"[tolerance] distribution = {dist!r} is not allowed: it must be "
                               + " or ".join(f'"{d}"' for d in DISTRIBUTIONS))
    needed = DISTRIBUTIONS[dist]
    scatter_keys = [f"{p}_std_percent" for p in VARIABLE_KEYS]
    allowed = list(TOLERANCE_COMMON) + list(needed) + scatter_keys
    for key in table:
        if key not in allowed:
            other = [d for d, keys in DISTRIBUTIONS.items() if key in keys]
            extra = f" ({key} belongs to distribution = \"{other[0]}\")" if other else ""
            raise VehicleFileError(_unknown(key, f"[tolerance] with distribution = \"{dist}\"",
                                            allowed) + extra)
    for key in needed:
        if key not in table:
            raise VehicleFileError(f"[tolerance] {key} is missing: distribution = \"{dist}\" "
                                   f"needs {' and '.join(needed)} (in mm)")
    a, b = (_number(table[k], f"[tolerance] {k}", "mm") for k in needed)
    for key, x in zip(needed, (a, b), strict=True):
        if not 0 <= x <= MAX_E_MM:
            raise VehicleFileError(f"[tolerance] {key} = {x:g} is not allowed: it is in mm and "
                                   f"must be >= 0 and <= {MAX_E_MM:g}")
    if dist == "normal" and b <= 0:
        raise VehicleFileError("[tolerance] e_std_mm must be > 0 (for one e, give it in [vehicle])")
    if dist == "uniform" and not a < b:
        raise VehicleFileError(f"[tolerance] e_min_mm = {a:g}, e_max_mm = {b:g}: the range is "
                               "empty; it needs e_min_mm < e_max_mm")
    samples = _integer(table.get("samples", 20_000), "[tolerance] samples", *SAMPLES_RANGE)
    seed = _integer(table.get("seed", 1), "[tolerance] seed", 0, 2**63 - 1)
    scatter = {}
    for p in VARIABLE_KEYS:
        key = f"{p}_std_percent"
        if key in table:
            x = _number(table[key], f"[tolerance] {key}", "%")
            if not 0 < x <= MAX_STD_PERCENT:
                raise VehicleFileError(f"[tolerance] {key} = {x:g} is not allowed: it is in % and "
                                       f"must be > 0 and <= {MAX_STD_PERCENT:g}")
            scatter[p] = x / 100.0
    return Tolerance(dist, a * 1e-3, b * 1e-3, samples, seed, scatter)


def map_spec(table: dict[str, Any], parameters: tuple[str, str] | None) -> MapSpec:
    """The [map] section (every key optional), with the parameters given on the
    command line, if any, in place of its ``parameters``."""
    for key in table:
        if key not in MAP_KEYS:
            raise VehicleFileError(_unknown(key, "[map]", list(MAP_KEYS)))
    if parameters is None:
        raw = table.get("parameters", ["s", "k"])
        if (not isinstance(raw, list) or len(raw) != 2
                or not all(isinstance(p, str) for p in raw)):
            raise VehicleFileError(f"[map] parameters must be two names, e.g. [\"s\", \"k\"] "
                                   f"(got {raw!r}); allowed: {', '.join(VARIABLE_KEYS)}")
        parameters = (raw[0], raw[1])
    for p in parameters:
        if p not in VARIABLE_KEYS:
            raise VehicleFileError(f"map parameter '{p}' is not allowed: it must be one of "
                                   f"{', '.join(VARIABLE_KEYS)}")
    if parameters[0] == parameters[1]:
        raise VehicleFileError(f"map parameters must be two different names (got {parameters[0]} twice)")
    span = _number(table.get("span_percent", 50.0), "[map] span_percent", "%")
    if not 0 < span < 100:
        raise VehicleFileError(f"[map] span_percent = {span:g} is not allowed: it must be > 0 "
                               "and < 100 (each parameter over its value times 1 -/+ span)")
    points = _integer(table.get("points", 41), "[map] points", *MAP_POINTS_RANGE)
    exact = _integer(table.get("exact_points", points), "[map] exact_points", 0, points)
    if exact == 1:
        raise VehicleFileError("[map] exact_points = 1 is not allowed: it must be 0 (no check) "
                               "or from 2 to points")
    return MapSpec(parameters[0], parameters[1], span / 100.0, points, exact)
