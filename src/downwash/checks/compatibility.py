"""What the kinematic check means: unit and sign mistakes, skews, and the priors it feeds.

:func:`check_record` runs :func:`~downwash.checks.kinematics.kinematic_check`
and judges its scales and skews; :func:`check_before_fit` is the gate that
``fit``, ``sample``, ``diagnose`` and ``sensitivity`` run first: a clear unit
or sign mistake stops them with one line naming the channel.

Which channel is to blame. The kinematics observe scales relative to q only,
so a ratio of 57.3 between alpha and q says that one of them is in degrees
labelled radians, not which. The other channels decide: az is an acceleration
(it cannot carry a degree factor), so where alpha's and az's scales relative
to q are both near 1/57.3, q is the mislabelled one (one mistake explains
both); where only alpha's is, alpha is. The explanation with the fewest
mislabelled channels is taken (theta counts as a channel too); where two
explain the data equally (only alpha and q recorded), the sentence names both
and says that only their ratio is observable. A scale counts as evidence only
where its relation closes (residual under :data:`CLOSURE_RMS` of the signal,
or no more than :data:`CLOSURE_NOISE` times the power the sensors' noise
explains) and the scale is known to :data:`MAX_RELATIVE_SE`.

The nuisance priors. :class:`NuisancePriors` gathers what a posterior that
samples the data system needs per record: the measured skews of alpha, az and
theta relative to q (mean and standard error), the vane-to-accelerometer lever
the kinematics saw, the aircraft's sensor positions with their tolerances,
the sample interval, how the input is reconstructed, the delays the data
system declares and the trim alpha; :mod:`downwash.priors.nuisances` builds the
nuisances' priors from them.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from downwash.aircraft import STANDARD_GRAVITY, Aircraft
from downwash.checks.kinematics import TRIM_SAMPLES, KinematicCheck, kinematic_check
from downwash.errors import RecordError
from downwash.records.datasystem import resolve_input_hold
from downwash.records.record import DownwashWarning, Record

__all__ = ["CLOSURE_RMS", "DEGREES", "MAX_RELATIVE_SE", "CompatibilityReport", "Finding",
           "NuisancePriors", "check_before_fit", "check_record"]

DEGREES = 180.0 / math.pi
"""The factor of a degree-radian mix-up (57.3)."""

UNIT_TOLERANCE = 1.5
"""A scale within this factor of a mix-up's factor (57.3, 1/57.3, g, -1, ...) counts as one."""

MAX_RELATIVE_SE = 0.25
"""Largest relative standard error of a scale that counts as evidence of a mistake."""

CLOSURE_RMS = 0.35
"""Largest relative residual of a relation whose scales count (turbulence breaks alpha's)."""

CLOSURE_NOISE = 4.0
"""A relation with a larger residual than CLOSURE_RMS still closes where its residual power is
at most this many times what the sensors' noise explains (a small maneuver: noise, not
turbulence)."""

SCALE_LIMIT = 1.25
"""A scale (no mix-up) farther than this factor from 1, by 3 standard errors, is reported."""

_ANGLES = ("alpha", "theta", "q")
_FACTORS = {"angle": (1.0, DEGREES, 1.0 / DEGREES), "az": (1.0, STANDARD_GRAVITY,
                                                          1.0 / STANDARD_GRAVITY)}
_UNIT_WORDS = {
    ("angle", DEGREES): "in degrees labelled rad",
    ("angle", 1.0 / DEGREES): "in rad labelled degrees",
    ("az", STANDARD_GRAVITY): "in m/s^2 labelled g",
    ("az", 1.0 / STANDARD_GRAVITY): "in g labelled m/s^2",
}


@dataclass(frozen=True)
class Finding:
    """One thing the check found, as a plain sentence naming its channel.

    Attributes
    ----------
    channel : str
        The channel to blame (``"alpha or q"`` where only a ratio is observed).
    kind : {"unit", "sign", "scale", "skew", "closure", "undetermined"}
        A unit mix-up, a flipped sign (both fatal: the gate stops), a scale
        off 1 without a mix-up, a measured skew, a relation that does not
        close, a scale the record does not determine.
    fatal : bool
        Whether the gate stops on it.
    message : str
        The sentence, starting with the channel.
    """

    channel: str
    kind: str
    fatal: bool
    message: str


@dataclass(frozen=True)
class NuisancePriors:
    """What the data-system nuisances' priors can be built from, for one record.

    Attributes
    ----------
    record : str
        The record's file (or name).
    sample_interval_s : float
        Its sample interval [s].
    input_hold : str
        ``"zoh"`` or ``"linear"``: how the spectra transform its input.
    input_hold_source : str
        ``"declared"`` (the data system) or ``"detected"``.
    skew_s : dict of str to (float, float)
        Measured skew of each checked channel relative to q, ``(mean, se)`` [s],
        positive: recorded late; only channels whose relation closes. The
        elevator's is not observable from kinematics.
    declared_delay_s : dict of str to float
        The data system's known delays [s].
    declared_tolerance_s : dict of str to float
        Their tolerances [s] (zero: exact).
    lever_m : (float, float) or None
        ``x_vane - x_accelerometer`` the kinematics saw, ``(mean, se)`` [m].
    vane_x_m, vane_z_m, accelerometer_x_m : (float, float) or None
        The aircraft file's positions with their tolerances [m].
    length_m : float or None
        The aircraft's length [m], the bound of a position estimate.
    height_m : float or None
        Its height [m].
    alpha_trim_rad : float or None
        The record's trim angle of attack [rad] (the mean of its first samples;
        zero for a record of perturbations): a vane below the CG adds ``z sin
        alpha0`` to its effective lever.
    """

    record: str
    sample_interval_s: float
    input_hold: str
    input_hold_source: str
    skew_s: dict[str, tuple[float, float]] = field(default_factory=dict)
    declared_delay_s: dict[str, float] = field(default_factory=dict)
    declared_tolerance_s: dict[str, float] = field(default_factory=dict)
    lever_m: tuple[float, float] | None = None
    vane_x_m: tuple[float, float] | None = None
    vane_z_m: tuple[float, float] | None = None
    accelerometer_x_m: tuple[float, float] | None = None
    length_m: float | None = None
    height_m: float | None = None
    alpha_trim_rad: float | None = None

    def to_json(self) -> dict:
        """The priors' inputs as JSON-ready numbers (pairs as lists)."""
        def pair(v):
            return None if v is None else [float(v[0]), float(v[1])]

        return {"record": self.record, "sample_interval_s": self.sample_interval_s,
                "input_hold": self.input_hold, "input_hold_source": self.input_hold_source,
                "skew_s": {k: pair(v) for k, v in self.skew_s.items()},
                "declared_delay_s": dict(self.declared_delay_s),
                "declared_tolerance_s": dict(self.declared_tolerance_s),
                "lever_m": pair(self.lever_m), "vane_x_m": pair(self.vane_x_m),
                "vane_z_m": pair(self.vane_z_m),
                "accelerometer_x_m": pair(self.accelerometer_x_m), "length_m": self.length_m,
                "height_m": self.height_m, "alpha_trim_rad": self.alpha_trim_rad}


@dataclass(frozen=True)
class CompatibilityReport:
    """The kinematic check of one record, judged.

    Attributes
    ----------
    check : KinematicCheck
        The estimates.
    findings : tuple of Finding
        What they mean, fatal ones first.
    priors : NuisancePriors
        What the nuisances' priors can use.
    """

    check: KinematicCheck
    findings: tuple[Finding, ...]
    priors: NuisancePriors

    @property
    def problems(self) -> list[str]:
        """The findings as plain sentences, each naming its channel."""
        return [f.message for f in self.findings]

    @property
    def fatal(self) -> list[Finding]:
        """The unit and sign mistakes."""
        return [f for f in self.findings if f.fatal]

    def to_json(self) -> dict:
        """``channels.<name>.scale|bias|skew_s`` as ``[value, se]``, ``problems`` and the rest."""
        c = self.check
        return {
            "record": c.record,
            "channels": {name: est.to_json() for name, est in c.channels.items()},
            "problems": self.problems,
            "findings": [{"channel": f.channel, "kind": f.kind, "fatal": f.fatal,
                          "message": f.message} for f in self.findings],
            "band_rad_s": None if c.band_rad_s is None else list(c.band_rad_s),
            "n_frequencies": c.n_frequencies,
            "airspeed_m_s": c.airspeed,
            "lever_m": None if c.lever is None else list(c.lever),
            "relations": list(c.relations),
            "relative_residual": dict(c.fit_rms),
            "residual_over_sensor_noise": {k: math.sqrt(v) for k, v in c.noise_ratio.items()},
            "notes": list(c.notes),
            "nuisance_priors": self.priors.to_json(),
        }


def check_record(record: Record, *, aircraft: Aircraft | None = None) -> CompatibilityReport:
    """Check a record's channels against each other by kinematics, and judge the result.

    Parameters
    ----------
    record : Record
        The record.
    aircraft : Aircraft, optional
        Sensor positions (default the record's aircraft).

    Returns
    -------
    CompatibilityReport
    """
    aircraft = aircraft if aircraft is not None else record.aircraft
    try:
        with np.errstate(all="ignore"):
            check = kinematic_check(record, aircraft=aircraft)
    except (np.linalg.LinAlgError, OverflowError, FloatingPointError) as exc:
        check = KinematicCheck(record.source or record.name or "record", {}, None, 0, None,
                               None, (), notes=(f"the check could not be computed ({exc})",))
    units, q_fix = _units(check)
    reach = aircraft.reach if aircraft is not None else None
    findings = (_closure(check) + units + _undetermined(check) + _scales(check, q_fix)
                + _skews(check, record.dt, reach))
    findings.sort(key=lambda f: not f.fatal)
    return CompatibilityReport(check, tuple(findings), _priors(record, check, aircraft))


def check_before_fit(records: Sequence[Record], *, aircraft: Aircraft | None = None,
                     force: bool = False) -> list[CompatibilityReport]:
    """The gate before a fit: stop on a clear unit or sign mistake, warn of the rest.

    Parameters
    ----------
    records : sequence of Record
        The records a command is given.
    aircraft : Aircraft, optional
        The aircraft the command flies (its sensor positions); default each record's.
    force : bool
        Warn of unit and sign mistakes instead of stopping.

    Returns
    -------
    list of CompatibilityReport
        One per record; their ``priors`` are the nuisance priors' inputs.

    Raises
    ------
    RecordError
        One line naming the record and the channel of the first unit or sign mistake.

    Warns
    -----
    DownwashWarning
        For every other finding (a skew, a scale off 1, a relation that does not close),
        and for the mistakes themselves with ``force``.
    """
    reports = []
    for record in records:
        report = check_record(record, aircraft=aircraft)
        for finding in report.findings:
            message = f"{report.check.record}: {finding.message}"
            if finding.fatal and not force:
                raise RecordError(f"{message}; pass force=True to run it anyway")
            warnings.warn(message, DownwashWarning, stacklevel=2)
        reports.append(report)
    return reports


# ------------------------------------------------------------------- the judges


def _closes(check: KinematicCheck, channel: str) -> bool:
    relation = "theta" if channel == "theta" else "alpha"
    return _relation_closes(check, relation)


def _relation_closes(check: KinematicCheck, relation: str) -> bool:
    """Residual under CLOSURE_RMS of the signal, or no more than the sensors' noise explains."""
    if relation not in check.fit_rms:
        return False
    return (check.fit_rms[relation] <= CLOSURE_RMS
            or check.noise_ratio.get(relation, math.inf) <= CLOSURE_NOISE)


def _closure(check: KinematicCheck) -> list[Finding]:
    out = []
    for relation, rms in check.fit_rms.items():
        if not _relation_closes(check, relation):
            names = "alpha and az" if relation == "alpha" else "theta"
            out.append(Finding(names, "closure", False, (
                f"{names}: the kinematic relation with q does not close (residual "
                f"{100 * rms:.0f} % of the signal, {math.sqrt(check.noise_ratio[relation]):.2g} "
                "times the sensors' noise: turbulence, motion the longitudinal "
                f"kinematics leave out, or a channel that is not what its label says); "
                f"{'their' if relation == 'alpha' else 'its'} scale and skew are not "
                "determined")))
    return out


def _evidence(check: KinematicCheck) -> dict[str, tuple[float, float]]:
    """Scales relative to q that are known well enough to judge, from relations that close."""
    out = {}
    for name, est in check.channels.items():
        value, se = est.scale
        if name == "q" or se is None or not _closes(check, name):
            continue
        if se <= MAX_RELATIVE_SE * abs(value):
            out[name] = (value, se)
    return out


def _match(value: float, kind: str) -> tuple[float, float] | None:
    """``(sign, factor)`` of the mix-up a scale matches within :data:`UNIT_TOLERANCE`."""
    for factor in _FACTORS[kind]:
        if abs(math.log(abs(value) / factor)) < math.log(UNIT_TOLERANCE):
            return math.copysign(1.0, value), factor
    return None


def _explanations(evidence: dict[str, tuple[float, float]]) -> list[tuple[int, dict]]:
    """Every q mix-up that explains all the scales, with the mix-ups it implies, fewest first."""
    out = []
    for q_sign in (1.0, -1.0):
        for q_factor in _FACTORS["angle"]:
            implied = {"q": (q_sign, q_factor)}
            for name, (value, _) in evidence.items():
                kind = "az" if name == "az" else "angle"
                hit = _match(value * q_sign * q_factor, kind)
                if hit is None:
                    break
                implied[name] = hit
            else:
                count = sum((s < 0) + (f != 1.0) for s, f in implied.values())
                out.append((count, implied))
    out.sort(key=lambda item: item[0])
    return out


def _undetermined(check: KinematicCheck) -> list[Finding]:
    """Scales the record does not determine (relative standard error over MAX_RELATIVE_SE)."""
    out = []
    for name, est in check.channels.items():
        value, se = est.scale
        if name == "q" or se is None or not _closes(check, name):
            continue
        if not se <= MAX_RELATIVE_SE * abs(value):
            out.append(Finding(name, "undetermined", False, (
                f"{name}: its scale relative to q is not determined ({value:.3g} +/- {se:.2g}): "
                "the record does not excite it enough for units and signs to be checked")))
    return out


def _units(check: KinematicCheck) -> tuple[list[Finding], float]:
    """Unit and sign mistakes, blamed on the fewest channels that explain every scale.

    Returns the findings and q's own factor in that explanation (1 when q is
    not blamed, or when the blame is ambiguous).
    """
    evidence = _evidence(check)
    options = _explanations(evidence) if evidence else []
    if not options or options[0][0] == 0:
        return [], 1.0
    best = [implied for count, implied in options if count == options[0][0]]
    if len(best) > 1:
        return [_ambiguous(evidence, best)], 1.0
    q_sign, q_factor = best[0]["q"]
    return ([_blame(name, sign, factor, evidence)
             for name, (sign, factor) in best[0].items() if sign < 0 or factor != 1.0],
            q_sign * q_factor)


def _scales_text(evidence: dict[str, tuple[float, float]], skip: str = "") -> str:
    return ", ".join(f"{n} {v:.4g} +/- {se:.2g}" for n, (v, se) in evidence.items() if n != skip)


def _blame(name: str, sign: float, factor: float, evidence) -> Finding:
    """The sentence for one channel's mix-up (``factor``) or flipped sign (``sign`` < 0)."""
    if name == "q":
        seen = f"the others' scales relative to q are {_scales_text(evidence)}"
    else:
        seen = f"its scale relative to q is {evidence[name][0]:.4g} +/- {evidence[name][1]:.2g}"
    if factor == 1.0:
        return Finding(name, "sign", True, f"{name}: its sign looks flipped: {seen}"
                       + _why(name, evidence))
    if name == "q":
        words = "in deg/s labelled rad/s" if factor == DEGREES else "in rad/s labelled deg/s"
    else:
        words = _UNIT_WORDS[("az" if name == "az" else "angle", factor)]
    flipped = ", and its sign is flipped" if sign < 0 else ""
    return Finding(name, "unit", True, f"{name}: looks {words}{flipped}: {seen}"
                   + _why(name, evidence))


def _why(name: str, evidence) -> str:
    others = [n for n in evidence if n != name]
    if name == "q" and others:
        return (f" (one mistake in q explains {' and '.join(others)}"
                + ("; az, an acceleration, cannot carry a degree factor" if "az" in others
                   else "") + ")")
    return ""


def _ambiguous(evidence, options) -> Finding:
    names = sorted({n for implied in options for n, (s, f) in implied.items()
                    if s < 0 or f != 1.0}, key=("alpha", "az", "theta", "q").index)
    channel = " or ".join(names)
    kinds = {("sign" if s < 0 and f == 1.0 else "unit") for implied in options
             for s, f in implied.values() if s < 0 or f != 1.0}
    kind = "sign" if kinds == {"sign"} else "unit"
    return Finding(channel, kind, True, (
        f"{channel}: scale relative to q {_scales_text(evidence)}: a "
        f"{'flipped sign' if kind == 'sign' else 'unit mix-up (degrees and radians)'} in "
        f"{channel}; the recorded channels observe only their ratio, so which one is not "
        "known"))


def _scales(check: KinematicCheck, q_fix: float) -> list[Finding]:
    """Scales off 1 by more than :data:`SCALE_LIMIT` (and 3 se) that no mix-up explains.

    ``q_fix`` is q's own mix-up where q is blamed: the others' scales are judged
    after it is undone.
    """
    out = []
    for name, (value, se) in _evidence(check).items():
        value, se = value * q_fix, se * abs(q_fix)
        hit = _match(value, "az" if name == "az" else "angle")
        if hit is not None and hit != (1.0, 1.0):
            continue  # a mix-up or a flipped sign: _units judges it
        if abs(math.log(abs(value))) > math.log(SCALE_LIMIT) and abs(value - 1.0) > 3 * se:
            out.append(Finding(name, "scale", False, (
                f"{name}: its scale relative to q is {value:.4g} +/- {se:.2g}: not 1, and no "
                "unit mix-up; a calibration error in it or in q")))
    return out


def _skews(check: KinematicCheck, dt: float, reach: tuple[float, str] | None
           ) -> list[Finding]:
    """Skews relative to q larger than half a sample and three standard errors.

    Alpha's may be a vane ahead of the accelerometer instead (``d/U`` late): the
    sentence says where that vane would be, and whether that is inside the
    aircraft (``reach``: its length and what says so, :attr:`Aircraft.reach`).
    """
    out = []
    for name, est in check.channels.items():
        value, se = est.skew_s
        if name == "q" or se is None or not _closes(check, name):
            continue
        if abs(value) > max(0.5 * dt, 3 * se):
            when = "late" if value > 0 else "early"
            text = (f"{name}: recorded {1000 * abs(value):.3g} +/- {1000 * se:.2g} ms {when} "
                    "relative to q")
            if name == "alpha" and check.airspeed and check.lever is not None:
                ahead = value * check.airspeed + check.lever[0]
                side = "ahead of" if ahead >= 0 else "behind"
                text += (f" (or, if it is the vane's position, a vane {abs(ahead):.3g} m {side} "
                         "the accelerometer")
                if reach is not None and abs(ahead) > reach[0]:
                    text += (f", outside {reach[1]}: a lag in the alpha "
                             "channel, not a position")
                text += ")"
            out.append(Finding(name, "skew", False, text))
    return out


def _priors(record: Record, check: KinematicCheck, aircraft: Aircraft | None
            ) -> NuisancePriors:
    hold = resolve_input_hold(record.data_system, record.channels["elevator"])
    skews = {name: (float(est.skew_s[0]), float(est.skew_s[1]))
             for name, est in check.channels.items()
             if name != "q" and est.skew_s[1] is not None and _closes(check, name)}
    sensors = aircraft.sensors if aircraft is not None else None

    def position(key: str) -> tuple[float, float] | None:
        return None if sensors is None else sensors.position(key)

    ds = record.data_system
    return NuisancePriors(
        record=check.record, sample_interval_s=record.dt, input_hold=hold.hold,
        input_hold_source=hold.source, skew_s=skews, declared_delay_s=dict(ds.delay_s),
        declared_tolerance_s=dict(ds.delay_tolerance_s),
        lever_m=check.lever if check.lever is not None and _closes(check, "alpha") else None,
        vane_x_m=position("vane_x"), vane_z_m=position("vane_z"),
        accelerometer_x_m=position("accelerometer_x"),
        length_m=None if aircraft is None else aircraft.length,
        height_m=None if aircraft is None else aircraft.height,
        alpha_trim_rad=_trim(record, "alpha"))


def _trim(record: Record, channel: str) -> float | None:
    """The mean of a channel's first samples (as the check's trims), or None without it."""
    if channel not in record.channels:
        return None
    value = float(np.mean(record.channels[channel][:TRIM_SAMPLES]))
    return value if math.isfinite(value) else None
