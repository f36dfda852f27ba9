"""Aircraft geometry, mass properties, flight condition and downwash constants.

These are plain frozen dataclasses. They can be read from TOML files with the
layout of a flight record's sidecar::

    [aircraft]
    name = "seed"
    mass = 941.2            # [kg]
    pitch_inertia = 2135.0  # [kg m^2]
    wing_area = 13.56       # [m^2]
    wing_chord = 1.34       # [m]
    tail_arm = 4.4          # [m], wing quarter chord to tail quarter chord

    [aircraft.downwash]     # optional: the constants of unsteady-downwash (Eq 9)
    F = 1.4636
    G = 0.530
    H = 0.065
    deda = 0.44

    [aircraft.geometry]     # optional: without [aircraft.downwash], the constants
    wing_aspect_ratio = 7.35  # are derived from this (downwash.models.vortex_system);
    tail_height = 0.0       # [m] above the wing's vortex plane; wing_span [m],
                            # wing_taper, tail_area, tail_chord also allowed
    length = 8.3            # [m] overall, nose boom included; height [m] too

    [aircraft.sensors]      # optional: where the sensors are, relative to the CG,
    vane_x = 1.9            # [m] body x, forward positive (alpha vane)
    vane_x_tolerance = 0.05 # [m] each position with its tolerance
    vane_z = 0.3            # [m] body z, down positive
    vane_z_tolerance = 0.05
    accelerometer_x = 0.1   # [m] body x of the az accelerometer
    accelerometer_x_tolerance = 0.05

    [aircraft.limits]       # optional: what a flight-test maneuver may do (design checks
    elevator_travel = 0.175 # [rad] largest elevator deflection from trim
    elevator_rate = 1.0     # [rad/s] fastest elevator motion
    alpha_excursion = 0.087 # [rad] largest change of angle of attack from trim
    load_factor_excursion = 1.0  # [-] largest change of load factor from 1 g

Sensor positions must lie inside the aircraft: ``|x|`` at most its
``length``, ``|z|`` at most its ``height`` (its length where no height is
given); an aircraft file with sensors gives its length, unless every position
is exact (tolerance 0: a simulated record's sensors, which nothing estimates).

The shipped aircraft ``totter``, ``attas`` and ``hfb320`` (package data
``downwash/data/aircraft/*.toml``, sources in their comments) and ``seed``
are loaded by name. The ``[flight]`` table of a shipped file is the mean
condition of its reference record (for ``simulate``, ``design``, ``prior``);
commands given records fly each record's own condition.

    [flight]
    airspeed = 47.5         # [m/s]
    density = 1.076         # [kg/m^3]
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from downwash.aircraft_parts import (
    DEFAULT_LIMITS,
    LIMIT_KEYS,
    FlightLimits,
    ReferenceDerivatives,
    SensorPositions,
)
from downwash.errors import AircraftFileError

__all__ = [
    "AIRCRAFT_UNITS",
    "ATTAS",
    "HFB320",
    "Aircraft",
    "DownwashConstants",
    "FlightCondition",
    "GEOMETRY_KEYS",
    "DEFAULT_LIMITS",
    "LIMIT_KEYS",
    "SENSOR_KEYS",
    "STANDARD_GRAVITY",
    "TAIL_ARM_OF_LENGTH",
    "FlightLimits",
    "ReferenceDerivatives",
    "SensorPositions",
    "builtin_aircraft",
    "builtin_names",
    "is_shipped",
    "load_aircraft",
    "parse_aircraft",
]

STANDARD_GRAVITY = 9.80665
"""Standard gravity [m/s^2]."""


@dataclass(frozen=True)
class DownwashConstants:
    """Constants of the paper's vortex-system indicial downwash (Eq 9).

    Parameters
    ----------
    F : float
        Strength of the starting-vortex term [-].
    G : float
        Amplitude of the exponential term [-].
    H : float
        Decay rate of the exponential term, in semi-chords: the term is
        ``exp(-2 H U t / c)`` [-].
    deda : float
        Steady-state downwash gradient (de/da)_ss [-].
    """

    F: float
    G: float
    H: float
    deda: float


@dataclass(frozen=True)
class FlightCondition:
    """Trim flight condition.

    Parameters
    ----------
    airspeed : float
        True airspeed U [m/s].
    density : float
        Air density rho [kg/m^3].
    """

    airspeed: float
    density: float

    @property
    def dynamic_pressure(self) -> float:
        """Dynamic pressure 0.5 rho U^2 [Pa]."""
        return 0.5 * self.density * self.airspeed**2


TAIL_ARM_OF_LENGTH = (0.45, 0.05)
"""A conventional aircraft's tail arm as a fraction of its overall length, mean and sd [-]
(Cessna 172 0.58, ATTAS 0.46, Twin Otter about 0.45): the prior's tail arm where a file
gives only the length, and the bound of a sensor position where it gives only the tail arm."""


@dataclass(frozen=True)
class Aircraft:
    """Geometry and mass properties of an aircraft.

    Parameters
    ----------
    name : str
        Name used in reports.
    mass : float or None
        Mass [kg]; None when unknown (only dimensional derivatives then).
    pitch_inertia : float or None
        Pitch moment of inertia Iy [kg m^2]; None when unknown.
    wing_area : float
        Reference wing area S [m^2].
    wing_chord : float
        Mean aerodynamic chord c [m].
    tail_arm : float or None
        Tail arm l [m] (wing to tail); needed by the downwash effects.
    downwash : DownwashConstants or None
        Vortex-system downwash constants; needed by ``unsteady-downwash``.
    tail_area, tail_chord, wing_aspect_ratio : float or None
        Optional geometry used for reporting and for the indicial-lift
        constants [m^2, m, -].
    wing_span, wing_taper, tail_height : float or None
        Optional wing span b [m], taper ratio (tip over root chord) [-] and
        height of the tail above the wing's vortex plane [m]; with the tail
        arm and the span (or aspect ratio) they give the downwash constants
        (:mod:`downwash.models.vortex_system`).
    length, height : float or None
        Overall length (nose boom included) and height of the aircraft [m];
        they bound the sensor positions (and the estimates of them).
    sensors : SensorPositions or None
        Sensor positions relative to the CG, with tolerances; None when the
        file gives none.
    tail_arm_tolerance, tail_height_tolerance : float or None
        Standard uncertainty of the tail arm and of the tail height [m], where
        the file states it (the aircraft's prior widens with them).
    reference : ReferenceDerivatives or None
        Published derivatives of the aircraft (its ``[reference]`` table).
    limits : FlightLimits or None
        What a flight-test maneuver may do (``[aircraft.limits]``); None when
        the file gives none.
    """

    name: str
    mass: float | None
    pitch_inertia: float | None
    wing_area: float
    wing_chord: float
    tail_arm: float | None = None
    downwash: DownwashConstants | None = None
    tail_area: float | None = None
    tail_chord: float | None = None
    wing_aspect_ratio: float | None = None
    wing_span: float | None = None
    wing_taper: float | None = None
    tail_height: float | None = None
    length: float | None = None
    height: float | None = None
    sensors: SensorPositions | None = None
    tail_arm_tolerance: float | None = None
    tail_height_tolerance: float | None = None
    reference: ReferenceDerivatives | None = field(default=None, compare=False, repr=False)
    limits: FlightLimits | None = None
    extra: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    @property
    def tail_volume_ratio(self) -> float:
        """Tail arm over wing chord, l/c [-]."""
        if self.tail_arm is None:
            raise AircraftFileError(f"aircraft {self.name!r}: tail_arm is not given")
        return self.tail_arm / self.wing_chord

    @property
    def reach(self) -> tuple[float, str] | None:
        """How far from the CG a sensor can sit [m], and what says so; None where nothing does.

        The length where the file gives it. Else, from the tail arm, the length
        of an aircraft whose tail arm is the shortest fraction of its length the
        package's priors allow (:data:`TAIL_ARM_OF_LENGTH`, two sd short: the
        tail arm over 0.35; a Cessna 172's 4.8 m tail arm gives 13.7 m for its
        8.3 m).
        """
        if self.length is not None:
            return self.length, f"the {self.length:.4g} m aircraft"
        if self.tail_arm is None:
            return None
        fraction = TAIL_ARM_OF_LENGTH[0] - 2.0 * TAIL_ARM_OF_LENGTH[1]
        reach = self.tail_arm / fraction
        return reach, (f"the aircraft, at most {reach:.3g} m long (the file gives no length: "
                       f"its {self.tail_arm:.3g} m tail arm over {fraction:g})")

    @property
    def span(self) -> float | None:
        """Wing span [m]: given, or sqrt(A S) from the aspect ratio; None if neither."""
        if self.wing_span is not None:
            return self.wing_span
        if self.wing_aspect_ratio is not None:
            return math.sqrt(self.wing_aspect_ratio * self.wing_area)
        return None

    @property
    def aspect_ratio(self) -> float | None:
        """Wing aspect ratio [-]: given, or b^2 / S from the span; None if neither."""
        if self.wing_aspect_ratio is not None:
            return self.wing_aspect_ratio
        if self.wing_span is not None:
            return self.wing_span**2 / self.wing_area
        return None


# Tables 1 and 2 of the paper, as docs/ERRATA.md reads them.
_SEED_AIRCRAFT = Aircraft(
    name="seed",
    mass=9230.0 / STANDARD_GRAVITY,
    pitch_inertia=2135.0,
    wing_area=13.56,
    wing_chord=1.34,
    tail_arm=4.4,
    downwash=DownwashConstants(F=1.4636, G=0.530, H=0.065, deda=0.44),
    tail_area=2.51,
    tail_chord=0.77,
    wing_aspect_ratio=7.35,
    # not in the paper: this package's small-perturbation maneuver limits (DEFAULT_LIMITS)
    limits=FlightLimits(elevator_travel=math.radians(10.0), elevator_rate=1.0,
                        alpha_excursion=math.radians(5.0), load_factor_excursion=1.0),
)
_SEED_FLIGHT = FlightCondition(airspeed=47.5, density=1.076)

SEED_TRUTH: dict[str, float] = {
    "CL_alpha": 5.21,
    "CL_q": 4.86,
    "CL_delta_e": 0.74,
    "Cm_alpha": -1.061,
    "Cm_q": -15.96,
    "Cm_delta_e": -2.43,
    "downwash_product": 0.74 * 0.44,
}
"""Table 2 of the paper (true values of the computer-data study)."""

_SEED_AIRCRAFT = dataclasses.replace(_SEED_AIRCRAFT, reference=ReferenceDerivatives(
    source="the paper's Table 2 (true values of its computer-data study)",
    model="unsteady-downwash",
    values={k: (v, math.nan) for k, v in SEED_TRUTH.items()}))

SEED_TAIL_LIFT_SLOPE = 0.74
"""(CL_alpha)_ss,tail of Table 2, per wing area [1/rad]."""

SEED_FUSELAGE_CM_ALPHA = 0.30
"""(Cm_alpha)_fuselage of Table 2 [1/rad]."""

_BUILTIN = {"seed": (_SEED_AIRCRAFT, _SEED_FLIGHT)}
# Aircraft files shipped as package data (src/downwash/data/aircraft/NAME.toml), with
# their sources in comments. Their [flight] table is the condition of the record the
# numbers come from: a reference for simulate, design and prior; a record flies its own.
_SHIPPED_FILES = ("totter", "attas", "hfb320")


def is_shipped(spec: str | Path) -> bool:
    """Whether ``spec`` names a shipped aircraft file (``totter``, ``attas``, ``hfb320``).

    The ``[flight]`` table of a shipped file is the flight condition of its
    reference record; a command given records flies each record's own.
    """
    return isinstance(spec, str) and spec in _SHIPPED_FILES


def builtin_names() -> tuple[str, ...]:
    """Names :func:`builtin_aircraft` and :func:`load_aircraft` know, in order."""
    return (*_BUILTIN, *_SHIPPED_FILES)


def builtin_aircraft(name: str) -> tuple[Aircraft, FlightCondition | None]:
    """Return a built-in aircraft and its flight condition (None where it has none).

    Parameters
    ----------
    name : str
        ``"seed"``: the aircraft of Tables 1-2 of the paper; ``"totter"``: the
        NASA DHC-6 Twin Otter of the SIDPAC records; ``"attas"``: the DLR
        ATTAS (VFW-614) of the FVSysID records; ``"hfb320"``: the HFB-320
        Hansa Jet of the FVSysID book's test case 4 (these three from shipped
        files, whose comments give the source of each number).

    Raises
    ------
    AircraftFileError
        If the name is unknown.
    """
    if name in _BUILTIN:
        return _BUILTIN[name]
    if name in _SHIPPED_FILES:
        text = resources.files("downwash").joinpath("data", "aircraft", f"{name}.toml")
        return parse_aircraft(tomllib.loads(text.read_text(encoding="utf-8")),
                              f"shipped aircraft {name!r}", require_mass=True)
    known = ", ".join(builtin_names())
    raise AircraftFileError(f"unknown built-in aircraft {name!r} (known: {known})")


def _number(table: dict, key: str, where: str, *, positive: bool = True,
            required: bool = True) -> float | None:
    if key not in table:
        if required:
            raise AircraftFileError(f"{where}: missing key {key!r}")
        return None
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise AircraftFileError(
            f"{where}: {key!r} must be a number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise AircraftFileError(f"{where}: {key!r} must be finite, got {value}")
    if positive and value <= 0:
        raise AircraftFileError(f"{where}: {key!r} must be positive, got {value}")
    limit = _PLAUSIBLE_MAX.get(key)
    if limit is not None and abs(value) > limit:
        raise AircraftFileError(f"{where}: {key!r} = {value:g} is not plausible (more than "
                                f"{limit:g} in SI units); check the units")
    return value


# Upper bounds well beyond any aircraft, in SI units: they catch unit mistakes and
# values that would overflow the model, not unusual designs.
_PLAUSIBLE_MAX = {"mass": 1e7, "pitch_inertia": 1e10, "wing_area": 1e4, "wing_chord": 100.0,
                  "tail_arm": 500.0, "tail_area": 1e4, "tail_chord": 100.0,
                  "wing_aspect_ratio": 100.0, "wing_span": 1000.0, "wing_taper": 10.0,
                  "tail_height": 100.0, "length": 500.0, "height": 100.0,
                  "tail_arm_tolerance": 500.0, "tail_height_tolerance": 100.0,
                  "airspeed": 3000.0, "density": 10.0,
                  "F": 1e3, "G": 1e3, "H": 1e3, "deda": 10.0,
                  # limits: radians, not degrees (an elevator_travel of 20 is a unit mistake)
                  "elevator_travel": math.radians(60.0), "elevator_rate": math.radians(1000.0),
                  "alpha_excursion": math.radians(45.0), "load_factor_excursion": 15.0}


AIRCRAFT_UNITS: dict[str, str] = {
    "mass": "kg", "pitch_inertia": "kg m^2", "wing_area": "m^2", "wing_chord": "m",
    "tail_arm": "m", "tail_area": "m^2", "tail_chord": "m", "wing_aspect_ratio": "-",
    "wing_span": "m", "wing_taper": "-", "tail_height": "m", "length": "m", "height": "m",
    "tail_arm_tolerance": "m", "tail_height_tolerance": "m",
}
"""The numeric keys of an ``[aircraft]`` table, in file order, and their SI units."""

GEOMETRY_KEYS = ("wing_span", "wing_aspect_ratio", "wing_taper", "tail_arm", "tail_height",
                 "tail_area", "tail_chord", "length", "height", "tail_arm_tolerance",
                 "tail_height_tolerance")
"""Keys an ``[aircraft.geometry]`` table may hold (each also allowed in ``[aircraft]``)."""

SENSOR_KEYS = ("vane_x", "vane_z", "accelerometer_x")
"""Positions an ``[aircraft.sensors]`` table may give, each with ``<key>_tolerance`` [m]."""

_AIRCRAFT_KEYS = {"name", *AIRCRAFT_UNITS, "downwash", "geometry", "sensors", "limits"}
# Keys that may be negative: the tail may sit below the wing's vortex plane.
_SIGNED = {"tail_height"}
# Tolerances may be zero (known exactly).
_NON_NEGATIVE = {"tail_arm_tolerance", "tail_height_tolerance"}
# A span and an aspect ratio given together must agree to this relative tolerance.
_SPAN_TOLERANCE = 0.02


def parse_aircraft(doc: dict, source: str = "<aircraft>", *, require_mass: bool = False
                   ) -> tuple[Aircraft, FlightCondition | None]:
    """Build an aircraft (and flight condition, if present) from a parsed TOML document.

    Parameters
    ----------
    doc : dict
        Parsed TOML with an ``[aircraft]`` table and optionally ``[flight]``.
    source : str
        File name used in error messages.
    require_mass : bool
        If True, ``mass`` and ``pitch_inertia`` are required.

    Raises
    ------
    AircraftFileError
        Naming the file, the table and the problem.
    """
    if "aircraft" not in doc or not isinstance(doc["aircraft"], dict):
        raise AircraftFileError(f"{source}: missing table [aircraft]")
    table = doc["aircraft"]
    where = f"{source}: [aircraft]"
    unknown = set(table) - _AIRCRAFT_KEYS
    if unknown:
        raise AircraftFileError(f"{where}: unknown key(s) {sorted(unknown)}")
    name = table.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise AircraftFileError(f"{where}: 'name' must be a string")
    downwash = None
    if "downwash" in table:
        dw = table["downwash"]
        dwhere = f"{source}: [aircraft.downwash]"
        if not isinstance(dw, dict):
            raise AircraftFileError(f"{dwhere}: must be a table")
        unknown = set(dw) - {"F", "G", "H", "deda"}
        if unknown:
            raise AircraftFileError(f"{dwhere}: unknown key(s) {sorted(unknown)}")
        downwash = DownwashConstants(
            F=_number(dw, "F", dwhere, positive=False),
            G=_number(dw, "G", dwhere, positive=False),
            H=_number(dw, "H", dwhere),
            deda=_number(dw, "deda", dwhere, positive=False),
        )
    geometry = _geometry(table, source)
    sensors = _sensors(table, geometry, source)
    limits = _limits(table, source)
    aircraft = Aircraft(
        name=name,
        mass=_number(table, "mass", where, required=require_mass),
        pitch_inertia=_number(table, "pitch_inertia", where, required=require_mass),
        wing_area=_number(table, "wing_area", where),
        wing_chord=_number(table, "wing_chord", where),
        downwash=downwash,
        sensors=sensors,
        limits=limits,
        **geometry,
    )
    _check_span(aircraft, f"{source}: [aircraft]")
    if "reference" in doc:
        aircraft = dataclasses.replace(aircraft, reference=_reference(doc["reference"], source))
    flight = None
    if "flight" in doc:
        ftable = doc["flight"]
        fwhere = f"{source}: [flight]"
        if not isinstance(ftable, dict):
            raise AircraftFileError(f"{fwhere}: must be a table")
        flight = FlightCondition(airspeed=_number(ftable, "airspeed", fwhere),
                                 density=_number(ftable, "density", fwhere))
    return aircraft, flight


def _reference(table: Any, source: str) -> ReferenceDerivatives:
    """The ``[reference]`` table: ``source``, ``model`` and ``NAME = [estimate, se]`` pairs."""
    where = f"{source}: [reference]"
    if not isinstance(table, dict):
        raise AircraftFileError(f"{where}: must be a table")
    for key in ("source", "model"):
        if not isinstance(table.get(key), str) or not table[key].strip():
            raise AircraftFileError(f"{where}: {key!r} must be a non-empty string")
    values = {}
    for name, pair in table.items():
        if name in ("source", "model"):
            continue
        ok = (isinstance(pair, list) and len(pair) in (1, 2)
              and all(isinstance(x, int | float) and not isinstance(x, bool) for x in pair))
        if not ok:
            raise AircraftFileError(f"{where}: {name!r} must be [estimate, standard error] "
                                    f"(numbers), got {pair!r}")
        value = float(pair[0])
        se = float(pair[1]) if len(pair) == 2 else math.nan
        if not math.isfinite(value) or (len(pair) == 2 and not (math.isfinite(se) and se >= 0)):
            raise AircraftFileError(f"{where}: {name!r} = {pair!r}: the estimate must be "
                                    "finite and the standard error finite and >= 0")
        values[name] = (value, se)
    if not values:
        raise AircraftFileError(f"{where}: gives no derivative")
    return ReferenceDerivatives(source=" ".join(table["source"].split()),
                                model=table["model"].strip(), values=values)


def _known_table(sub: Any, where: str, known: Sequence[str], units: str = "") -> dict:
    """``sub`` checked to be a table holding only ``known`` keys (``units`` after the list)."""
    if not isinstance(sub, dict):
        raise AircraftFileError(f"{where}: must be a table")
    unknown = set(sub) - set(known)
    if unknown:
        raise AircraftFileError(f"{where}: unknown key(s) {sorted(unknown)} (known: "
                                f"{', '.join(known)}{units})")
    return sub


def _geometry(table: dict, source: str) -> dict[str, float | None]:
    """The optional geometry keys, from ``[aircraft]`` or its ``[aircraft.geometry]`` table."""
    where = f"{source}: [aircraft]"
    gwhere = f"{source}: [aircraft.geometry]"
    sub = _known_table(table.get("geometry", {}), gwhere, GEOMETRY_KEYS)
    out: dict[str, float | None] = {}
    for key in GEOMETRY_KEYS:
        if key in sub and key in table:
            raise AircraftFileError(f"{gwhere}: {key!r} is also given in [aircraft]; give it "
                                    "once")
        holder, at = (sub, gwhere) if key in sub else (table, where)
        out[key] = _number(holder, key, at, required=False,
                           positive=key not in _SIGNED | _NON_NEGATIVE)
        if key in _NON_NEGATIVE and out[key] is not None and out[key] < 0:
            raise AircraftFileError(f"{at}: {key!r} must be >= 0, got {out[key]:g}")
    return out


def _sensors(table: dict, geometry: dict[str, float | None], source: str
             ) -> SensorPositions | None:
    """The ``[aircraft.sensors]`` table: each position with its tolerance, inside the aircraft."""
    if "sensors" not in table:
        return None
    where = f"{source}: [aircraft.sensors]"
    sub = _known_table(table["sensors"], where,
                       [k for key in SENSOR_KEYS for k in (key, f"{key}_tolerance")])
    length, height = geometry.get("length"), geometry.get("height")
    uncertain = any(isinstance(v, int | float) and not isinstance(v, bool) and v != 0
                    for k, v in sub.items() if k.endswith("_tolerance"))
    if sub and length is None and uncertain:
        raise AircraftFileError(f"{where}: sensor positions need the aircraft's length "
                                "(give length [m] in [aircraft] or [aircraft.geometry]); "
                                "only exact positions (tolerance 0) do without")
    values: dict[str, float | None] = {}
    for key in SENSOR_KEYS:
        tol_key = f"{key}_tolerance"
        if (key in sub) != (tol_key in sub):
            given, missing = (key, tol_key) if key in sub else (tol_key, key)
            raise AircraftFileError(f"{where}: {given!r} is given without {missing!r} (each "
                                    "position needs its tolerance)")
        values[key] = _number(sub, key, where, positive=False, required=False)
        values[tol_key] = _number(sub, tol_key, where, positive=False, required=False)
        if values[tol_key] is not None and values[tol_key] < 0:
            raise AircraftFileError(f"{where}: {tol_key!r} must be >= 0, got {values[tol_key]}")
        value = values[key]
        if value is None or length is None:
            continue
        bound, what = ((length, "length") if key.endswith("_x") or height is None
                       else (height, "height"))
        if abs(value) > bound:
            raise AircraftFileError(f"{where}: {key!r} = {value:g} m is outside the aircraft: "
                                    f"farther from the CG than its {what} {bound:g} m")
    return SensorPositions(**values)


def _limits(table: dict, source: str) -> FlightLimits | None:
    """The ``[aircraft.limits]`` table: positive excursions in SI units (radians)."""
    if "limits" not in table:
        return None
    where = f"{source}: [aircraft.limits]"
    sub = _known_table(table["limits"], where, LIMIT_KEYS, "; rad, rad/s, rad, -")
    return FlightLimits(**{k: _number(sub, k, where, required=False) for k in LIMIT_KEYS})


def _check_span(aircraft: Aircraft, where: str) -> None:
    """Refuse a wing span and aspect ratio that disagree with the wing area."""
    b, a = aircraft.wing_span, aircraft.wing_aspect_ratio
    if b is None or a is None:
        return
    implied = b * b / aircraft.wing_area
    if abs(implied - a) > _SPAN_TOLERANCE * a:
        raise AircraftFileError(
            f"{where}: wing_span {b:g} m and wing_area {aircraft.wing_area:g} m^2 give an "
            f"aspect ratio of {implied:.3g}, but wing_aspect_ratio is {a:g}; give one of them "
            "or make them agree")


def load_aircraft(spec: str | Path) -> tuple[Aircraft, FlightCondition | None]:
    """Load an aircraft by built-in name or from a TOML file.

    Parameters
    ----------
    spec : str or Path
        A built-in name (``"seed"``, ``"totter"``, ``"attas"``, ``"hfb320"``) or the path
        of a TOML file.

    Raises
    ------
    AircraftFileError
        If the file is missing, is not valid TOML or lacks required keys.
    """
    if isinstance(spec, str) and spec in builtin_names():
        return builtin_aircraft(spec)
    path = Path(spec)
    if not path.exists():
        known = ", ".join(builtin_names())
        raise AircraftFileError(
            f"{path}: no such aircraft file (and not a built-in aircraft: {known})")
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise AircraftFileError(f"{path}: not a text file ({exc.reason})") from None
    except tomllib.TOMLDecodeError as exc:
        raise AircraftFileError(f"{path}: TOML syntax error: {exc}") from None
    except OSError as exc:
        raise AircraftFileError(f"{path}: cannot read ({exc.strerror})") from None
    return parse_aircraft(doc, str(path))


# ------------------------------------------------ aircraft of the FVSysID book

# The ATTAS sensor positions are those the FVSysID book's own programs use with these
# records (chapter04 obs_TC22_fpr.m / xdot_TC22_fpr.m, chapter06 umr_reg_attas.m): nose
# boom 13.080 m ahead of the CG and 0.027 m above it, accelerometer 1.010 m behind it;
# the tolerances are this package's allowance for the flight's CG, which the book does
# not give. Length 20.6 m and height 7.7 m: the published VFW 614 figures (aviastar.org).
_ATTAS_SENSORS = SensorPositions(vane_x=13.08, vane_x_tolerance=0.2, vane_z=-0.027,
                                 vane_z_tolerance=0.05, accelerometer_x=-1.01,
                                 accelerometer_x_tolerance=0.2)
ATTAS = Aircraft(name="ATTAS", mass=17631.0, pitch_inertia=252687.0, wing_area=64.0,
                 wing_chord=3.159, length=20.6, height=7.7, sensors=_ATTAS_SENSORS)
"""DLR ATTAS (VFW-614) constants of the FVSysID book, with its sensor positions; no tail arm."""
# HFB-320 constants of the FVSysID model of this very data set (test case 4,
# xdot_TC04_hfb_lon.m): m = 7472 kg, S/m = 4.028e-3 m^2/kg, S c/Iy = 8.0027e-4
# m/kg, c/2 = 1.215 m. Length 16.61 m, height 4.94 m: hansajet.org, abendblatt.de.
_HFB_MASS = 7472.0
_HFB_AREA = 4.028e-3 * _HFB_MASS
_HFB_CHORD = 2.0 * 1.215
HFB320 = Aircraft(name="HFB-320", mass=_HFB_MASS,
                  pitch_inertia=_HFB_AREA * _HFB_CHORD / 8.0027e-4,
                  wing_area=_HFB_AREA, wing_chord=_HFB_CHORD, length=16.61, height=4.94)
"""HFB-320 Hansa Jet as modelled by the FVSysID book's test case 4; no tail arm, no sensors."""
