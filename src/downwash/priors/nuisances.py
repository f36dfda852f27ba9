r"""The data system's nuisances: which to marginalise, and their priors (one builder for all).

Every command that builds a posterior or a Laplace approximation of one
(``sample``, ``diagnose``'s final answer, ``sensitivity``; ``design`` through
:func:`planned_priors`, for a record not flown yet) asks
:func:`data_system_nuisances` which data-system effects to add to the model
and with which priors, so they agree. The priors come from the record's data
system (:class:`~downwash.records.DataSystem`: the sample interval, how the
input is reconstructed, the declared delays and their tolerance), from its
kinematic check (:class:`~downwash.checks.NuisancePriors`: the measured
skews of alpha and az relative to q) and from the aircraft
(:class:`~downwash.aircraft.SensorPositions` and its length).

What a frequency response can tell apart (:mod:`downwash.models.effects.timing`):
a delay of the input multiplies every output row by :math:`e^{-j\omega\tau}`,
a delay of an output channel that channel's row. With q the reference the
identifiable timing is

``time_delay`` (``time-delay``: the input to the q channel)
    ``TruncatedNormal(mu, sigma, minimum = d - t, maximum = inf)``: ``d`` the
    declared delay of q less the elevator's, ``t`` their combined declared
    tolerance or, where none is declared, one sample interval ``dt``; the
    input-to-response delay is not negative beyond its tolerance. Where the
    input's hold was not declared and the samples show no staircase (an
    interpolated transform of what may be a held input: a held input sampled
    at its update rate looks the same, and is then half a sample late),
    ``mu = d + dt/4`` and ``sigma = hypot(t, dt/4)``, covering both; else
    ``mu = d``, ``sigma = t``.
``alpha_skew``, ``az_skew`` (``alpha-skew``, ``az-skew``: relative to q)
    ``Normal(d_c - d_q, hypot(t_c, t_q))`` where both tolerances are
    declared. Else centred on the kinematic check's skew where it measured
    one with the vane's position known (else the check cannot tell a skew of
    alpha from a vane ahead of the accelerometer), with ``sigma =
    hypot(dt, 2 se)``: at least a sample interval, and at most a quarter of
    the check's information (the aerodynamic likelihood sees the same time
    histories); else ``Normal(0, dt)``.

and the sensor positions

``vane_offset`` (``alpha-vane-offset``: the vane's effective lever)
    The vane at ``(x, z)`` from the CG (x forward, z down) sees ``alpha - q
    (x cos alpha0 + z sin alpha0)/U`` at trim alpha ``alpha0``:
    ``TruncatedNormal`` at that lever, its sigma from the two tolerances,
    bounded by the aircraft's length. Where the aircraft gives no vane
    position: ``Uniform(-length, length)`` (anywhere in the aircraft; the
    effect's default +-20 m where it gives no length either).
``accelerometer_offset`` (``accelerometer-offset``)
    The same for the az accelerometer's x, where the aircraft gives it. Where
    it does not, the accelerometer is taken at the CG: with alpha, q and az
    measured, the accelerometer's position relative to the CG trades exactly
    with the derivatives (alpha at the accelerometer obeys the same short
    period with other derivatives), so only its prior can place it, and the
    vane's lever is then relative to it.

A nuisance is left out where the data system declares it exact (a tolerance
of 0: the declared delay, or position, is then held fixed where it is not
zero), where the record's outputs cannot see it (a skew needs its channel
and q, the vane alpha and q, the accelerometer az), and where the model
already has the effect (its prior is then the prior file's). Several records
share one set of nuisances (the same data system): each nuisance's prior is
the widest of the records' (the mean of their centres, the largest sigma
widened by the centres' spread).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from downwash.aircraft import Aircraft
from downwash.checks import NuisancePriors
from downwash.errors import PriorFileError, SettingsError
from downwash.models import ShortPeriodModel
from downwash.models.effects import EFFECTS
from downwash.priors.files import parse_prior, read_prior_file
from downwash.priors.priorset import PriorSet
from downwash.records.datasystem import DataSystem

__all__ = ["NUISANCE_EFFECTS", "NUISANCE_MODES", "DataSystemNuisances", "Nuisance",
           "data_system_nuisances", "nuisances_for_mode", "outside_aircraft", "planned_priors",
           "prior_with_nuisances", "read_prior_text"]

NUISANCE_EFFECTS = {"time_delay": "time-delay", "alpha_skew": "alpha-skew",
                    "az_skew": "az-skew", "vane_offset": "alpha-vane-offset",
                    "accelerometer_offset": "accelerometer-offset"}
"""Each data-system nuisance parameter and the effect that adds it."""

_LATEX = {"time_delay": r"$\tau$", "alpha_skew": r"$\tau_\alpha$",
          "az_skew": r"$\tau_{a_z}$", "vane_offset": r"$x_\alpha$",
          "accelerometer_offset": r"$x_a$"}
_UNIT = {"time_delay": "s", "alpha_skew": "s", "az_skew": "s", "vane_offset": "m",
         "accelerometer_offset": "m"}


@dataclass(frozen=True)
class Nuisance:
    """One data-system nuisance parameter and its prior.

    Attributes
    ----------
    parameter : str
        Its name (``time_delay``, ``alpha_skew``, ...).
    effect : str
        The effect that adds it.
    table : mapping
        Its prior as a prior-file table (``distribution`` and its arguments,
        ``unit``, ``latex``); ``Fixed`` where the data system declares it exact.
    normal : (float, float)
        ``(mean, sd)`` of the Gaussian a Laplace approximation uses (the
        untruncated Normal; a Uniform's centre and ``width/sqrt(12)``).
    bounds : (float, float)
        Its physical bounds: an estimate outside them is an error, not an answer.
    source : str
        Where the prior comes from, one sentence.
    """

    parameter: str
    effect: str
    table: Mapping[str, Any]
    normal: tuple[float, float]
    bounds: tuple[float, float] = (-math.inf, math.inf)
    source: str = ""

    @property
    def fixed(self) -> bool:
        """Whether the data system declares it exact (held at its value)."""
        return self.table["distribution"] == "Fixed"

    def to_json(self) -> dict:
        """The nuisance as JSON-ready data (infinite bounds as None)."""
        def finite(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {"parameter": self.parameter, "effect": self.effect,
                "prior": {k: (finite(v) if isinstance(v, float) else v)
                          for k, v in self.table.items()},
                "bounds": [finite(self.bounds[0]), finite(self.bounds[1])],
                "source": self.source}


@dataclass(frozen=True)
class DataSystemNuisances:
    """The data-system nuisances of some records, and what was left out and why.

    Attributes
    ----------
    nuisances : tuple of Nuisance
        Sampled (or, declared exact and not zero, held fixed) parameters.
    notes : tuple of str
        One sentence per nuisance left out.
    """

    nuisances: tuple[Nuisance, ...] = ()
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def effects(self) -> tuple[str, ...]:
        """The effects the nuisances add, in registry order."""
        wanted = {n.effect for n in self.nuisances}
        return tuple(e for e in EFFECTS if e in wanted)

    @property
    def sampled(self) -> tuple[Nuisance, ...]:
        """The nuisances that are not held fixed."""
        return tuple(n for n in self.nuisances if not n.fixed)

    def get(self, parameter: str) -> Nuisance | None:
        """The nuisance of a parameter, or None."""
        return next((n for n in self.nuisances if n.parameter == parameter), None)

    def extend(self, model: ShortPeriodModel, also: Sequence[str] = ()) -> ShortPeriodModel:
        """``model`` with the nuisances' effects it lacks (and those of ``also``'s parameters).

        Parameters
        ----------
        model : ShortPeriodModel
            The model asked for.
        also : sequence of str
            Nuisance parameters to add even where left out (a prior file names them).
        """
        wanted = set(self.effects) | {NUISANCE_EFFECTS[p] for p in also
                                      if p in NUISANCE_EFFECTS}
        for effect in EFFECTS:
            if effect in wanted and effect not in model.effect_names:
                model = model.with_effect(effect)
        return model

    def gaussian(self, model: ShortPeriodModel | None = None) -> dict[str, tuple[float, float]]:
        """``parameter -> (mean, sd)`` of the sampled nuisances (those ``model`` has)."""
        return {n.parameter: n.normal for n in self.sampled
                if model is None or n.parameter in model.parameter_names}

    def fixed_values(self) -> dict[str, float]:
        """``parameter -> value`` of the nuisances held fixed."""
        return {n.parameter: float(n.table["value"]) for n in self.nuisances if n.fixed}

    def outside(self, estimates: Mapping[str, Sequence[float]]) -> list[str]:
        """Sentences for estimates outside their nuisance's physical bounds."""
        out = []
        for n in self.nuisances:
            if n.parameter not in estimates:
                continue
            value = float(estimates[n.parameter][0])
            lo, hi = n.bounds
            if not lo <= value <= hi:
                out.append(f"{n.parameter} = {value:.4g} {_UNIT[n.parameter]} lies outside "
                           f"its physical bounds [{lo:.4g}, {hi:.4g}] ({n.source}): not an "
                           "answer; the model misses something else the data hold")
        return out

    def to_json(self) -> dict:
        """``sampled``, ``fixed``, each nuisance's prior and source, and ``notes``."""
        return {"sampled": [n.parameter for n in self.sampled],
                "fixed": self.fixed_values(),
                "nuisances": [n.to_json() for n in self.nuisances],
                "notes": list(self.notes)}

    def prior_text(self, text: str, model: ShortPeriodModel) -> str:
        """A prior file's text with tables appended for ``model``'s nuisances it does not name.

        Raises
        ------
        PriorFileError
            If the text is not TOML.
        """
        named = _named_parameters(text, "<prior>")
        tables = [n for n in self.nuisances
                  if n.parameter in model.parameter_names and n.parameter not in named]
        if not tables:
            return text
        lines = [text.rstrip("\n"), "",
                 "# appended by downwash: the data system's nuisances (priors/nuisances.py)"]
        for n in tables:
            lines += ["", f"[parameters.{n.parameter}]  # {n.source}"]
            lines += [f"{k} = {_toml_value(v)}" for k, v in n.table.items()]
        return "\n".join(lines) + "\n"


def _toml_value(value: Any) -> str:
    """A number or string as TOML (infinities as ``inf``, strings literal where they can be)."""
    if isinstance(value, str):
        return f"'{value}'" if "'" not in value and "\n" not in value else repr(value)
    number = float(value)
    if math.isinf(number):
        return "inf" if number > 0 else "-inf"
    return repr(number)


def _named_parameters(text: str, source: str) -> set[str]:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PriorFileError(f"{source}: TOML syntax error: {exc}") from None
    params = doc.get("parameters", {})
    return set(params) if isinstance(params, dict) else set()


# ------------------------------------------------------------------ the builder
def planned_priors(sample_interval_s: float, data_system: DataSystem | None = None,
                   aircraft: Aircraft | None = None, *, name: str = "planned"
                   ) -> NuisancePriors:
    """What :func:`data_system_nuisances` needs for a record not flown yet (input design).

    No kinematic check (no skew measured): the data system as it will be
    declared (default: nothing declared, an input whose hold is not known) and
    the aircraft's sensor positions.

    Parameters
    ----------
    sample_interval_s : float
        The planned sample interval [s].
    data_system : DataSystem, optional
        The planned record's ``[data_system]``.
    aircraft : Aircraft, optional
        The aircraft (its sensors and length).
    name : str
        A label for messages.
    """
    ds = data_system if data_system is not None else DataSystem()
    hold = ds.input_hold if ds.input_hold != "auto" else "linear"
    sensors = aircraft.sensors if aircraft is not None else None

    def position(key: str) -> tuple[float, float] | None:
        return None if sensors is None else sensors.position(key)

    return NuisancePriors(
        record=name, sample_interval_s=float(sample_interval_s), input_hold=hold,
        input_hold_source="declared" if ds.input_hold != "auto" else "detected",
        declared_delay_s=dict(ds.delay_s), declared_tolerance_s=dict(ds.delay_tolerance_s),
        vane_x_m=position("vane_x"), vane_z_m=position("vane_z"),
        accelerometer_x_m=position("accelerometer_x"),
        length_m=None if aircraft is None else aircraft.length,
        height_m=None if aircraft is None else aircraft.height)


NUISANCE_MODES = ("auto", "none")
"""How the data system is treated: ``auto`` marginalises it where not declared exact."""


def nuisances_for_mode(priors: Callable[[], Sequence[NuisancePriors]], model: ShortPeriodModel,
                       *, aircraft: Aircraft | None = None, mode: str = "auto",
                       what: str = "nuisances") -> DataSystemNuisances:
    """:func:`data_system_nuisances` under a mode of :data:`NUISANCE_MODES`.

    ``priors`` gives the records' nuisance priors, asked for only where the mode
    marginalises; ``mode`` ``"none"``: no nuisance, a note that says so. ``what``
    names the setting in the error (``--nuisances`` on the command line).

    Raises
    ------
    SettingsError
        For a ``mode`` not in :data:`NUISANCE_MODES`.
    """
    if mode not in NUISANCE_MODES:
        raise SettingsError(f"{what} {mode!r}: use one of {', '.join(NUISANCE_MODES)}")
    if mode == "none":
        return DataSystemNuisances(notes=("the data system is not marginalised "
                                          "(--nuisances none)",))
    return data_system_nuisances(priors(), model, aircraft=aircraft)


def data_system_nuisances(priors: Sequence[NuisancePriors], model: ShortPeriodModel, *,
                          aircraft: Aircraft | None = None) -> DataSystemNuisances:
    """The data-system nuisances of records for a model, with their priors (module docstring).

    Parameters
    ----------
    priors : sequence of NuisancePriors
        One per record (:func:`downwash.checks.check_record`'s ``priors``).
    model : ShortPeriodModel
        The model asked for: its outputs say what is identifiable; the
        effects it has already are not added.
    aircraft : Aircraft, optional
        The aircraft flown (its length and sensor positions win over the
        checks'); default the model's.

    Returns
    -------
    DataSystemNuisances
    """
    aircraft = aircraft if aircraft is not None else model.aircraft
    outputs = set(model.outputs)
    if not priors:
        return DataSystemNuisances()
    wanted = {"time_delay": True,
              "alpha_skew": {"alpha", "q"} <= outputs,
              "az_skew": {"az", "q"} <= outputs,
              "vane_offset": {"alpha", "q"} <= outputs,
              "accelerometer_offset": "az" in outputs}
    nuisances, notes = [], []
    for parameter, visible in wanted.items():
        effect = NUISANCE_EFFECTS[parameter]
        if effect in model.effect_names:
            notes.append(f"{parameter}: the model has {effect} already (the prior file's "
                         "prior)")
            continue
        if not visible:
            notes.append(f"{parameter}: not identifiable from the outputs "
                         f"{', '.join(model.outputs)}")
            continue
        each = [_one(parameter, p, aircraft, model) for p in priors]
        merged = _merge(parameter, each)
        if isinstance(merged, str):
            notes.append(merged)
        else:
            nuisances.append(merged)
    return DataSystemNuisances(tuple(nuisances), tuple(notes))


def _one(parameter: str, p: NuisancePriors, aircraft: Aircraft | None,
         model: ShortPeriodModel) -> Nuisance | str:
    """The nuisance of one record (a sentence where it is exact and zero)."""
    if parameter == "time_delay":
        return _input_delay(p)
    if parameter in ("alpha_skew", "az_skew"):
        return _channel_skew(parameter, parameter.split("_")[0], p)
    return _position(parameter, p, aircraft)


def _tolerance(p: NuisancePriors, *channels: str) -> float | None:
    """The combined declared tolerance of channels, or None where one is not declared."""
    tol = [p.declared_tolerance_s.get(c) for c in channels]
    return None if any(t is None for t in tol) else math.hypot(*tol)


def _declared(p: NuisancePriors, channel: str) -> float:
    return float(p.declared_delay_s.get(channel, 0.0))


def _table(parameter: str, distribution: str, **arguments: float) -> dict[str, Any]:
    return {"distribution": distribution, **{k: float(v) for k, v in arguments.items()},
            "unit": _UNIT[parameter], "latex": _LATEX[parameter]}


def _exact(parameter: str, value: float, why: str) -> Nuisance | str:
    """A nuisance declared exact: held at a value that is not zero, else left out."""
    if value == 0.0:
        return f"{parameter}: {why}: exact, left out"
    return Nuisance(parameter, NUISANCE_EFFECTS[parameter],
                    _table(parameter, "Fixed", value=value), (value, 0.0), (value, value),
                    f"{why}: held at {value:.6g}")


def _input_delay(p: NuisancePriors) -> Nuisance | str:
    """The input-to-q delay (module docstring)."""
    dt = float(p.sample_interval_s)
    d = _declared(p, "q") - _declared(p, "elevator")
    tol = _tolerance(p, "q", "elevator")
    hidden_hold = p.input_hold == "linear" and p.input_hold_source == "detected"
    quarter = 0.25 * dt if hidden_hold else 0.0
    if tol is not None and tol == 0.0 and quarter == 0.0:
        return _exact("time_delay", d, "the data system declares q and the elevator exact")
    t = dt if tol is None or tol == 0.0 else tol
    where = (f"declared tolerance {1000 * tol:.3g} ms" if tol else
             f"one sample interval, {1000 * dt:.3g} ms (no tolerance declared)")
    mu, sigma = d + quarter, math.hypot(t, quarter)
    source = (f"input delay: declared {1000 * d:.3g} ms, {where}"
              + (", and half a sample of a hold the samples do not show" if quarter else "")
              + f"; not below {1000 * (d - t):.3g} ms")
    return Nuisance("time_delay", "time-delay",
                    _table("time_delay", "TruncatedNormal", mu=mu, sigma=sigma,
                           minimum=d - t, maximum=math.inf),
                    (mu, sigma), (d - t, math.inf), source)


def _channel_skew(parameter: str, channel: str, p: NuisancePriors) -> Nuisance | str:
    """A channel's skew relative to q (module docstring)."""
    dt = float(p.sample_interval_s)
    d = _declared(p, channel) - _declared(p, "q")
    tol = _tolerance(p, channel, "q")
    if tol == 0.0:
        return _exact(parameter, d, f"the data system declares {channel} and q exact")
    if tol is not None:
        mu, sigma = d, tol
        source = f"{channel} skew: declared {1000 * d:.3g} +- {1000 * tol:.3g} ms"
    elif channel in p.skew_s and p.vane_x_m is not None:
        value, se = p.skew_s[channel]
        mu, sigma = float(value), math.hypot(dt, 2.0 * float(se))
        source = (f"{channel} skew: the kinematic check's {1000 * value:.3g} +- "
                  f"{1000 * se:.2g} ms, widened to {1000 * sigma:.3g} ms")
    else:
        mu, sigma = 0.0, dt
        source = f"{channel} skew: one sample interval, {1000 * dt:.3g} ms (none measured)"
    return Nuisance(parameter, NUISANCE_EFFECTS[parameter],
                    _table(parameter, "Normal", mu=mu, sigma=sigma), (mu, sigma),
                    source=source)


def _position(parameter: str, p: NuisancePriors, aircraft: Aircraft | None
              ) -> Nuisance | str:
    """A sensor's position (the vane's effective lever, the accelerometer's x)."""
    length = aircraft.length if aircraft is not None else p.length_m
    sensors = aircraft.sensors if aircraft is not None else None
    what = "vane" if parameter == "vane_offset" else "accelerometer"
    key = "vane_x" if parameter == "vane_offset" else "accelerometer_x"
    x = sensors.position(key) if sensors is not None else getattr(p, f"{key}_m")
    bounds = (-length, length) if length is not None else (-math.inf, math.inf)
    inside = f"inside the {length:.4g} m aircraft" if length is not None else ""
    if x is None and parameter == "accelerometer_offset":
        return ("accelerometer_offset: the aircraft gives no accelerometer position: taken at "
                "the CG (with alpha, q and az measured its position trades with the "
                "derivatives, so the data cannot give it: give [aircraft.sensors])")
    if x is None:
        if length is None:
            lo, hi = (EFFECTS[NUISANCE_EFFECTS[parameter]].default_priors[parameter][k]
                      for k in ("minimum", "maximum"))
            source = f"{what} position not given, nor the aircraft's length: the effect's range"
        else:
            lo, hi = -length, length
            source = f"{what} position not given: anywhere {inside}"
        return Nuisance(parameter, NUISANCE_EFFECTS[parameter],
                        _table(parameter, "Uniform", minimum=lo, maximum=hi),
                        (0.5 * (lo + hi), (hi - lo) / math.sqrt(12.0)), (lo, hi), source)
    mu, sigma = x
    if parameter == "vane_offset":
        z = (sensors.position("vane_z") if sensors is not None else p.vane_z_m) or (0.0, 0.0)
        a0 = p.alpha_trim_rad or 0.0
        mu = x[0] * math.cos(a0) + z[0] * math.sin(a0)
        sigma = math.hypot(x[1] * math.cos(a0), z[1] * math.sin(a0))
    if sigma == 0.0:
        return _exact(parameter, mu, f"the aircraft gives the {what} position exactly")
    source = f"{what} at {mu:.4g} +- {sigma:.2g} m from the aircraft file" + (
        f", {inside}" if inside else "")
    if length is None:
        return Nuisance(parameter, NUISANCE_EFFECTS[parameter],
                        _table(parameter, "Normal", mu=mu, sigma=sigma), (mu, sigma),
                        source=source)
    return Nuisance(parameter, NUISANCE_EFFECTS[parameter],
                    _table(parameter, "TruncatedNormal", mu=mu, sigma=sigma, minimum=-length,
                           maximum=length), (mu, sigma), bounds, source)


def _merge(parameter: str, each: list[Nuisance | str]) -> Nuisance | str:
    """One nuisance for several records: the widest (module docstring)."""
    found = [n for n in each if isinstance(n, Nuisance)]
    if not found:
        return each[0]
    if len(found) == len(each) and all(n == found[0] for n in found):
        return found[0]
    free = [n for n in found if not n.fixed]
    if not free:  # exact on every record, at different values: the largest
        return max(found, key=lambda n: abs(n.normal[0]))
    first = free[0]
    if any(n.table["distribution"] != first.table["distribution"] for n in free):
        return max(free, key=lambda n: n.normal[1])
    lo, hi = min(n.bounds[0] for n in free), max(n.bounds[1] for n in free)
    table = dict(first.table)
    if "mu" in table:
        mus = np.array([n.normal[0] for n in free])
        normal = (float(np.mean(mus)),
                  math.sqrt(max(n.normal[1] for n in free) ** 2 + float(np.var(mus))))
        table.update(mu=normal[0], sigma=normal[1])
        if "minimum" in table:
            table.update(minimum=min(n.table["minimum"] for n in free),
                         maximum=max(n.table["maximum"] for n in free))
    else:
        table.update(minimum=lo, maximum=hi)
        normal = (0.5 * (lo + hi), (hi - lo) / math.sqrt(12.0))
    return Nuisance(parameter, first.effect, table, normal, (lo, hi),
                    f"{first.source} (the widest of {len(each)} records)")


def outside_aircraft(estimates: Mapping[str, Sequence[float]], aircraft: Aircraft | None
                     ) -> list[str]:
    """Sentences for sensor positions farther from the CG than the aircraft is long.

    ``vane_offset`` and ``accelerometer_offset`` estimates outside the aircraft
    are an error of the report, not an answer, whether the model's own effect
    or a nuisance holds the parameter. The aircraft's
    :attr:`~downwash.aircraft.Aircraft.reach` says how far is outside: its
    length, else a bound from its tail arm (the prior of a position is then
    the effect's range: this only judges the estimate); nothing where the
    aircraft gives neither.
    """
    reach = aircraft.reach if aircraft is not None else None
    if reach is None:
        return []
    length, phrase = reach
    out = []
    for name in ("vane_offset", "accelerometer_offset"):
        if name in estimates:
            value, se = (float(x) for x in estimates[name][:2])
            if abs(value) > length:
                out.append(f"{name} = {value:.4g} +- {se:.2g} m: farther from the CG than "
                           f"{phrase} is long, so not a sensor position; "
                           "the model misses something the data hold (a lag in the channel, "
                           "an effect not modelled)")
    return out


def prior_with_nuisances(text: str, source: str, model: ShortPeriodModel,
                         nuisances: DataSystemNuisances, *, aircraft: Aircraft | None = None,
                         outputs: Sequence[str] | None = None
                         ) -> tuple[ShortPeriodModel, PriorSet]:
    """The model with its nuisances and the prior file's prior with theirs appended.

    A prior file that names a nuisance parameter wins: its table is used (and
    the nuisance's effect added even where the builder left it out); the
    other nuisances' tables are appended to the file's text, which the
    result stores (``PriorSet.text``), so the run can be rebuilt from it.

    Parameters
    ----------
    text : str
        The prior file's text (for ``model``, the model asked for).
    source : str
        Its name, for messages.
    model : ShortPeriodModel
        The model asked for.
    nuisances : DataSystemNuisances
        From :func:`data_system_nuisances`.
    aircraft : Aircraft, optional
        For the file's geometry ties.
    outputs : sequence of str, optional
        The fit's outputs (checked against sampled noise tables).

    Returns
    -------
    model : ShortPeriodModel
        ``model`` and the nuisances' effects.
    prior : PriorSet
        For ``model``'s extension (its ``model`` is the extended model's name;
        its ``text`` the file's with the appended tables).

    Raises
    ------
    PriorFileError
        As :func:`downwash.priors.parse_prior` (the file's ``model`` must be
        ``model``'s name).
    """
    named = _named_parameters(text, source)
    extended = nuisances.extend(model, also=sorted(named & set(NUISANCE_EFFECTS)))
    try:
        doc_model = tomllib.loads(text).get("model")
    except tomllib.TOMLDecodeError as exc:
        raise PriorFileError(f"{source}: TOML syntax error: {exc}") from None
    if isinstance(doc_model, str) and doc_model and doc_model != model.name:
        raise PriorFileError(f"{source}: the prior is for model {doc_model!r}, "
                             f"but the fit uses model {model.name!r}")
    full = nuisances.prior_text(text, extended)
    prior = parse_prior(full, source, extended.parameter_names, aircraft=aircraft,
                        outputs=outputs)
    return extended, dataclasses.replace(prior, model=extended.name)


def read_prior_text(path: str | Path) -> str:
    """A prior file's text, read as :func:`downwash.priors.load_prior` reads it."""
    return read_prior_file(path)[0]
