"""What every ``downwash`` sub-command shares: loading records, argument parsing, output.

:mod:`downwash.cli.main` and the sub-command modules (:mod:`downwash.cli.sample`,
:mod:`downwash.cli.sensitivity`, :mod:`downwash.cli.diagnose`) import these
helpers from here, so no sub-command module imports :mod:`downwash.cli.main`
back (the command line has no import cycle). The library words its messages
in parameter names (``drop_nan=True``); :func:`with_flags` gives the user the
command-line flag instead.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import re
import warnings
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from downwash._files import json_text
from downwash.aircraft import Aircraft, FlightCondition, builtin_names, is_shipped, load_aircraft
from downwash.checks import CompatibilityReport, check_before_fit, check_record
from downwash.cli.options import (
    DEFAULT_AIRCRAFT,
    DEFAULT_MODEL,
    EXIT_NOT_CONVERGED,
    EXIT_STATUS_HELP,
    FORCE_CHECKS_HELP,
    NOISE_MODEL_CHOICES,
    OUTPUTS_TEXT,
    RECORD_HELP,
    add_aircraft_option,
    add_band_options,
    add_dynamic_pressure_option,
    add_model_option,
    add_out_option,
    add_outputs_option,
    add_overwrite_option,
    add_renamed_option,
    aircraft_help,
    aircraft_spec,
    model_help,
    parse_outputs,
    resume_command,
)
from downwash.errors import RecordError, SettingsError
from downwash.estimation.drift import BIAS, fit_with_drift, named_drifts, spectra_of, without_bias
from downwash.models import (
    OUTPUTS,
    ShortPeriodModel,
    build_model,
    parameter_unit,
    plausible_range,
)
from downwash.priors.nuisances import NUISANCE_MODES, DataSystemNuisances, nuisances_for_mode
from downwash.records import DownwashWarning, Record, read_any
from downwash.records.record import plausibility
from downwash.spectra.spectrum import Spectrum, record_spectrum

__all__ = [
    "DEFAULT_AIRCRAFT",
    "DEFAULT_MODEL",
    "EXIT_NOT_CONVERGED",
    "EXIT_STATUS_HELP",
    "FORCE_CHECKS_HELP",
    "NOISE_MODEL_CHOICES",
    "NUISANCE_CHOICES",
    "NUISANCE_HELP",
    "OUTPUTS_TEXT",
    "RECORD_HELP",
    "Setup",
    "TABLE_WIDTH",
    "add_aircraft_option",
    "add_band_options",
    "add_dynamic_pressure_option",
    "add_model_option",
    "add_out_option",
    "add_outputs_option",
    "add_overwrite_option",
    "add_renamed_option",
    "aircraft_spec",
    "aircraft_for",
    "aircraft_help",
    "check_data",
    "check_lift_slope",
    "data_system_for",
    "common_spectra",
    "condition_doc",
    "condition_sources",
    "correlation_table",
    "extra_outputs",
    "format_table",
    "implausible_estimates",
    "number",
    "load_checked",
    "load_records",
    "model_help",
    "numerical_failure",
    "parse_fix",
    "parse_outputs",
    "print_json",
    "resume_command",
    "seed_type",
    "setup_model",
    "truth_of",
    "with_flags",
]

FLAG_OF: dict[str, str] = {
    "band": "--band", "by": "--by", "drop_nan": "--drop-nan", "force": "--force",
    "max_steps": "--steps",
    "noise": "--noise", "out": "--out", "scheduler": "--scheduler", "steps": "--steps",
}
"""The command-line flag of each library parameter an error message may name."""

_PARAMETERS = "|".join(FLAG_OF)
_LEADING = re.compile(rf"({_PARAMETERS}) ")
_SETTING = re.compile(rf"\b({_PARAMETERS})=([^\s,;)]+)")


def with_flags(message: str) -> str:
    """A library error message worded for the command line.

    A message that starts with a parameter name (``noise 'x': ...``) starts
    with its flag instead (``--noise 'x': ...``); a setting it suggests
    (``drop_nan=True``) gains its flag (``drop_nan=True (--drop-nan)``).

    Examples
    --------
    >>> with_flags("noise 'q=x': 'x' is not a number")
    "--noise 'q=x': 'x' is not a number"
    >>> with_flags("a.csv: NaN at the start: drop_nan=True drops them")
    'a.csv: NaN at the start: drop_nan=True (--drop-nan) drops them'

    A shipped aircraft file that the library suggests is named with ``--aircraft``:

    >>> with_flags("give the geometry, or use a shipped aircraft file by name (seed, totter)")
    'give the geometry, or pass --aircraft FILE, an aircraft file with them (the one \
downwash prior --aircraft read), or --aircraft NAME, a shipped one (seed, totter)'
    """
    match = _LEADING.match(message)
    if match:
        message = FLAG_OF[match.group(1)] + message[match.end(1):]
    message = message.replace(
        "or use a shipped aircraft file by name (",
        "or pass --aircraft FILE, an aircraft file with them (the one downwash prior "
        "--aircraft read), or --aircraft NAME, a shipped one (")
    return _SETTING.sub(lambda m: f"{m.group(0)} ({FLAG_OF[m.group(1)]})", message)




def extra_outputs(name: str, aircraft: Aircraft, flight: FlightCondition) -> list[str]:
    """The outputs beyond alpha, q and az that model ``name`` computes (``speed-attitude``'s)."""
    probe = build_model(name, aircraft, flight)
    return [o for e in probe.effects for o in getattr(e, "extra_outputs", ())]


TABLE_WIDTH = 100
"""Most characters a printed table's line holds; wider tables are split into blocks."""


def number(value, spec: str = ".4g") -> str:
    """A table cell for a number; ``-`` for None or NaN."""
    if value is None:
        return "-"
    value = float(value)
    return "-" if math.isnan(value) else format(value, spec)


def format_table(headers: Sequence[str], rows: Sequence[Sequence[str]], *, keep: int = 1,
                 width: int = TABLE_WIDTH) -> str:
    """A plain-text table: whole headers, first column left-aligned, the rest right-aligned.

    Every column is as wide as its widest cell or header (nothing is cut). A
    table wider than ``width`` is split into blocks of columns, each block
    repeating the first ``keep`` columns, so every line fits.

    Parameters
    ----------
    headers : sequence of str
        Column headers.
    rows : sequence of sequence of str
        The cells, already formatted (see :func:`number`).
    keep : int
        Leading columns repeated in every block (the row names and units).
    width : int
        Most characters per line.

    Returns
    -------
    str
        The table's lines, without a final newline.

    Examples
    --------
    >>> print(format_table(["parameter", "value"], [["CL_delta_e", "0.3"]]))
    parameter   value
    CL_delta_e    0.3
    """
    cols = [[h, *(r[i] for r in rows)] for i, h in enumerate(headers)]
    widths = [max(len(c) for c in col) for col in cols]
    blocks, current = [], list(range(keep))
    used = sum(widths[:keep]) + 2 * max(0, keep - 1)
    for i in range(keep, len(headers)):
        if current[keep:] and used + 2 + widths[i] > width:
            blocks.append(current)
            current = list(range(keep))
            used = sum(widths[:keep]) + 2 * max(0, keep - 1)
        current.append(i)
        used += 2 + widths[i]
    blocks.append(current)
    lines = []
    for b, block in enumerate(blocks):
        if b:
            lines.append("")
        for j in range(len(rows) + 1):
            cells = [cols[i][j].ljust(widths[i]) if i == 0 else cols[i][j].rjust(widths[i])
                     for i in block]
            lines.append("  ".join(cells).rstrip())
    return "\n".join(lines)


def correlation_table(names: Sequence[str], matrix) -> str:
    """A correlation matrix with numbered columns (whole names down the side, none cut)."""
    headers = ["", *(str(i + 1) for i in range(len(names)))]
    rows = [[f"{i + 1} {n}", *(f"{v:.3f}" for v in row)]
            for i, (n, row) in enumerate(zip(names, matrix, strict=True))]
    return format_table(headers, rows)


def print_json(data) -> None:
    """Print ``data`` as indented JSON; numpy scalars and arrays become numbers and lists."""
    print(json_text(data))


def parse_fix(items: Sequence[str] | None) -> dict[str, float]:
    """The ``--fix NAME=VALUE`` (or ``--set``) items as a name -> value dict.

    Raises
    ------
    SettingsError
        For an item without ``=``, a value that is not a number or not finite.
    """
    fixed = {}
    for item in items or []:
        if "=" not in item:
            raise SettingsError(f"--fix {item!r}: expected NAME=VALUE")
        name, value = item.split("=", 1)
        try:
            number = float(value)
        except ValueError:
            raise SettingsError(f"--fix {item!r}: {value!r} is not a number") from None
        if not math.isfinite(number):
            raise SettingsError(f"--fix {item!r}: the value must be finite")
        fixed[name.strip()] = number
    return fixed


def seed_type(text: str) -> int:
    """An argparse type for ``--seed``: an integer from 0 to 2**32 - 1 (what numpy accepts)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not 0 <= value < 2**32:
        raise argparse.ArgumentTypeError(f"{value}: must be from 0 to 2**32 - 1")
    return value


@contextlib.contextmanager
def numerical_failure(what: str) -> Iterator[None]:
    """Report a singular system met by the fit as a user error (extreme values, no information).

    Parameters
    ----------
    what : str
        The step that failed, for the message (``"the maximum-likelihood fit"``).

    Raises
    ------
    SettingsError
        In place of a :class:`numpy.linalg.LinAlgError` raised inside the block.
    """
    try:
        yield
    except np.linalg.LinAlgError as exc:
        raise SettingsError(f"{what} failed: {exc} (a --fix or Fixed value may be extreme, or "
                            "the data do not determine the free parameters)") from exc


def load_records(paths: Sequence[str], drop_nan: bool = False, *, force: bool = False
                 ) -> list[Record]:
    """The records of :func:`load_checked`, without the check's reports."""
    return load_checked(paths, drop_nan, force=force)[0]


def load_checked(paths: Sequence[str], drop_nan: bool = False, *, force: bool = False
                 ) -> tuple[list[Record], list[CompatibilityReport]]:
    """Read the record files; refuse likely unit or sign mistakes; warn about dropped rows.

    Parameters
    ----------
    paths : sequence of str
        Record files, any format :func:`downwash.records.read_any` reads.
    drop_nan : bool
        Drop non-finite rows at the start and end of CSV records.
    force : bool
        Read a record that :func:`downwash.records.record.plausibility` finds
        mislabelled (degrees labelled radians, az of the wrong sign) with a
        warning instead of an error.

    Returns
    -------
    records : list of Record
    reports : list of CompatibilityReport
        The kinematic check of each record (its own aircraft's sensor positions).

    Raises
    ------
    RecordError
        For the first likely mistake, one line naming the file and the column;
        then for the first unit or sign mistake the kinematic check finds
        (:func:`check_data`).
    """
    records = []
    for p in paths:
        with warnings.catch_warnings():
            # the loaders' hints about degrees and az's sign: checked below, as errors
            warnings.filterwarnings("ignore", message=r".*(looks like degrees|positive up)",
                                    category=DownwashWarning)
            records.append(read_any(p, drop_nan=drop_nan))
    for r in records:
        for _, message in plausibility(r):
            if not force:
                raise RecordError(f"{message} (--force reads it as it is)")
            warnings.warn(message, DownwashWarning, stacklevel=2)
        for note in r.notes:
            if note.startswith("dropped "):  # say what --drop-nan removed
                warnings.warn(f"{r.source}: {note}; the record now spans t = {r.time[0]:.6g} "
                              f"to {r.time[-1]:.6g} s", DownwashWarning, stacklevel=2)
    return records, check_data(records, force=force)


def check_data(records: Sequence[Record], *, force: bool = False) -> list[CompatibilityReport]:
    """The data-compatibility gate every fitting command runs before any fit.

    The kinematic check of each record (:func:`downwash.checks.check_before_fit`,
    each record's own aircraft for the sensor positions): a clear unit or sign
    mistake ends the command with one line naming the channel (exit status
    2), unless ``force``; every other finding is a warning.

    Returns
    -------
    list of CompatibilityReport
        One per record; ``.priors`` holds what the data-system nuisances' priors
        need (measured skews, vane lever, sensor positions, sample interval,
        input hold, declared delays).

    Raises
    ------
    RecordError
        For the first unit or sign mistake.
    """
    return check_before_fit(records, force=force)


NUISANCE_CHOICES = NUISANCE_MODES
"""``--nuisances``: marginalise the data system's nuisances (``auto``) or not (``none``)."""

NUISANCE_HELP = ("auto (default): marginalise the data system's timing and sensor positions "
                 "where it is not declared exact (priors from the sidecar's [data_system], "
                 "the kinematic check and the aircraft's [aircraft.sensors]); none: the model "
                 "as given")
"""Help text of ``--nuisances``."""


def data_system_for(records: Sequence[Record], reports: Sequence[CompatibilityReport],
                    model: ShortPeriodModel, aircraft: Aircraft, mode: str = "auto"
                    ) -> DataSystemNuisances:
    """The records' data-system nuisances for a model, with their priors.

    :func:`downwash.priors.nuisances.data_system_nuisances` of the records'
    check reports. A record flown with another aircraft than its own (``--aircraft``) is
    checked again with it (its sensor positions); ``mode`` ``"none"``: none.
    """
    return nuisances_for_mode(
        lambda: [rep.priors if rec.aircraft == aircraft
                 else check_record(rec, aircraft=aircraft).priors
                 for rec, rep in zip(records, reports, strict=True)],
        model, aircraft=aircraft, mode=mode, what="--nuisances")


LIFT_SLOPES = {"CL_alpha": 1.0, "Z_alpha": -1.0}
"""Lift-curve-slope parameters and the sign of a physical value (CL_alpha > 0, Z_alpha < 0)."""


def check_lift_slope(estimates: Mapping[str, Sequence[float]], *, force: bool = False) -> None:
    """Refuse a fitted lift-curve slope of the wrong sign (more than two standard errors).

    Parameters
    ----------
    estimates : mapping
        Parameter -> ``(value, standard error)``.
    force : bool
        Warn instead.

    Raises
    ------
    SettingsError
        For ``CL_alpha`` below zero or ``Z_alpha`` above zero.
    """
    for name, sign in LIFT_SLOPES.items():
        if name not in estimates:
            continue
        value, se = (float(x) for x in estimates[name][:2])
        if sign * value < 0 and abs(value) > 2 * (se if math.isfinite(se) else 0.0):
            message = (f"{name} = {value:.4g} +/- {se:.2g}: a lift-curve slope of the wrong "
                       "sign; the az or alpha column may have the wrong sign or unit")
            if not force:
                raise SettingsError(message + " (--force accepts it)")
            warnings.warn(message, DownwashWarning, stacklevel=2)


def implausible_estimates(estimates: Mapping[str, Sequence[float]]) -> list[str]:
    """One sentence per estimate outside the physical range its model declares.

    The ranges are those of :func:`downwash.models.plausible_range` (wide on
    purpose): an estimate outside them is not determined by the data, or a
    unit or sign is wrong.

    Parameters
    ----------
    estimates : mapping
        Parameter -> ``(value, standard error)``.
    """
    out = []
    for name, pair in estimates.items():
        bounds = plausible_range(name)
        if bounds is None:
            continue
        value, se = (float(x) for x in pair[:2])
        lo, hi = bounds
        if lo <= value <= hi:
            continue
        unit = parameter_unit(name) or "-"
        out.append(f"{name} = {value:.4g} +/- {se:.2g} {unit} lies outside its physical range "
                   f"{lo:g}..{hi:g} {unit}: the data do not determine it, or a unit or sign is "
                   f"wrong; fix it (--fix {name}=VALUE), tie it, or sample with a prior "
                   "(downwash prior)")
    return out


def common_spectra(records: Sequence[Record], band: tuple[float, float] | None,
                   extra: Sequence[str] = (), only: Sequence[str] | None = None
                   ) -> tuple[list[Spectrum], list[str]]:
    """Spectra of the records on a band, restricted to the outputs all of them measure.

    ``extra``: outputs beyond alpha, q and az that the model computes (airspeed and
    theta of ``speed-attitude``), fitted where every record measures them.
    ``only``: the outputs asked for (``--outputs``); each must be measured by
    every record (and computed by the model).

    Returns
    -------
    spectra : list of Spectrum
    outputs : list of str

    Raises
    ------
    SettingsError
        If the records share no output channel, or miss one of ``only``.
    """
    if only is not None:
        computed = (*OUTPUTS, *extra)
        for o in only:
            if o not in computed:
                raise SettingsError(f"--outputs {o}: the model does not compute it (it "
                                    f"computes {', '.join(computed)})")
            missing = [r.source or r.name for r in records if o not in r.channels]
            if missing:
                raise SettingsError(f"--outputs {o}: not measured in {missing[0]}")
    extra = [o for o in extra if all(o in r.channels for r in records)
             and (only is None or o in only)]
    spectra = [record_spectrum(r, band, outputs=[o for o in (*OUTPUTS, *extra)
                                                 if o in r.channels])
               if extra else record_spectrum(r, band) for r in records]
    outputs = [o for o in OUTPUTS if all(o in s.output_names for s in spectra)
               and (only is None or o in only)]
    if not outputs:
        raise SettingsError("the records share no output channel (alpha, q, az)" if only is None
                            else "--outputs: give at least one of alpha, q, az")
    outputs += extra
    return [s.select_outputs(outputs) for s in spectra], outputs


def aircraft_for(records: Sequence[Record], spec: str | None
                 ) -> tuple[Aircraft, FlightCondition]:
    """The aircraft and flight condition: from ``--aircraft`` (``spec``), else the first record.

    A shipped aircraft (:func:`downwash.aircraft.is_shipped`) flies the first
    record's own flight condition; an aircraft file's ``[flight]`` table wins
    over the record's.

    Raises
    ------
    SettingsError
        If neither gives the aircraft, or neither gives the flight condition.
    """
    if spec is not None:
        aircraft, flight = load_aircraft(spec)
        own = records[0].flight if records else None
        if flight is None or (is_shipped(spec) and own is not None):
            flight = own  # a shipped aircraft's [flight] is its reference record's
    else:
        aircraft, flight = records[0].aircraft, records[0].flight
        if aircraft is None:
            raise SettingsError(f"{records[0].source or records[0].name}: no aircraft data in "
                                "the record; pass --aircraft NAME|FILE")
    if flight is None:
        raise SettingsError("no flight condition (airspeed, density): give a [flight] table "
                            "in the sidecar or the aircraft file")
    return aircraft, flight


def _record_words(record: Record, what: str) -> str:
    """How a record names itself as a source of ``what``: its sidecar, or the reader's note."""
    source = Path(record.source) if record.source else None
    if source is None:
        return f"the record {record.name}"
    if source.suffix.lower() == ".csv":
        return f"the record's sidecar {source.with_suffix('.toml').name}"
    if what == "aircraft":  # the readers of SIDPAC and FVSysID files say where theirs come from
        note = next((n for n in record.notes if n.startswith("aircraft: ")), None)
        if note is not None:
            return f"the reader of {source.name}: {note.removeprefix('aircraft: ')}"
    return f"the record file {source.name}"


def condition_sources(records: Sequence[Record], spec: str | None) -> tuple[str, str]:
    """Where :func:`aircraft_for` takes the aircraft and the flight condition from, in words.

    Returns
    -------
    (str, str)
        The aircraft's source (mass, inertia, geometry) and the flight
        condition's (``"the record's sidecar r.toml"``, ``"the shipped aircraft
        totter"``, ``"the aircraft file my.toml"``, ``"its [flight] table"``).
    """
    first = records[0]
    many = f" (the first of {len(records)} records)" if len(records) > 1 else ""
    own = _record_words(first, "flight") + many
    if spec is None:
        return _record_words(first, "aircraft") + many, own
    builtin = spec in builtin_names()
    where = (f"the shipped aircraft {spec}" if builtin else f"the aircraft file {spec}")
    file_flight = load_aircraft(spec)[1]
    if file_flight is None or (is_shipped(spec) and first.flight is not None):
        return where, own
    return where, f"the [flight] table of {where}"


def condition_doc(aircraft: Aircraft, flight: FlightCondition, sources: tuple[str, str]
                  ) -> dict:
    """The flight condition and mass properties a fit used, with their sources (JSON-ready)."""
    return {"flight_condition": {"airspeed_m_s": flight.airspeed,
                                 "density_kg_m3": flight.density, "source": sources[1]},
            "mass_properties": {"aircraft": aircraft.name, "mass_kg": aircraft.mass,
                                "pitch_inertia_kg_m2": aircraft.pitch_inertia,
                                "wing_area_m2": aircraft.wing_area,
                                "wing_chord_m": aircraft.wing_chord, "source": sources[0]}}


def truth_of(records: Sequence[Record]) -> dict[str, float] | None:
    """The true parameter values of the first simulated record that carries them, or None."""
    for r in records:
        if r.truth:
            return dict(r.truth)
    return None


@dataclass
class Setup:
    """A model and the spectra to fit it to, with the drifts of ``bias`` removed.

    Attributes
    ----------
    model : ShortPeriodModel
        The model to fit or sample: the one asked for, without ``bias``.
    spectra : list of Spectrum
        The records' spectra (of the records with their drifts removed).
    outputs : list of str
        The outputs all records measure.
    records : list of Record
        The records, drifts removed.
    name : str
        The model as asked for (``...+bias`` kept).
    drift : dict
        ``drift_<output>[maneuver] -> (rate, standard error)``; empty without ``bias``.
    dynamic_pressure : dict
        What :func:`~downwash.estimation.dynamic_pressure.pressure_conditioned`
        did (its ``to_json``); empty where the records were not conditioned.
    """

    model: ShortPeriodModel
    spectra: list[Spectrum]
    outputs: list[str]
    records: list[Record]
    name: str
    drift: dict[str, tuple[float, float]] = field(default_factory=dict)
    dynamic_pressure: dict = field(default_factory=dict)


def setup_model(records: Sequence[Record], name: str, aircraft: Aircraft,
                flight: FlightCondition, band: tuple[float, float] | None,
                fixed: Mapping[str, float] | None = None,
                outputs: Sequence[str] | None = None, dynamic_pressure: str = "off") -> Setup:
    """Build the model ``name`` for the records; condition them; remove drifts for ``+bias``.

    With ``dynamic_pressure="auto"`` and every record measuring airspeed, the
    dynamic pressure's change over the maneuver is conditioned out first, with
    a fit of the model
    (:func:`downwash.estimation.dynamic_pressure.pressure_conditioned`). The
    drifts are estimated as ``diagnose`` does
    (:func:`downwash.estimation.drift.fit_with_drift`: weighted least squares
    alternated with the maximum-likelihood fit of the rest of the model) on one
    band for all records (``band``, else the band the records' own bands
    share), so the numbers are diagnose's. ``outputs``: the outputs to fit
    (``--outputs``; default all the records share).

    Raises
    ------
    SettingsError
        If the records share no output or no band.
    """
    spectra, outputs = common_spectra(records, band, extra_outputs(name, aircraft, flight),
                                      only=outputs)
    model = build_model(name, aircraft, flight, outputs=outputs)
    pressure = {}
    if dynamic_pressure != "off":
        # the conditioning flies the model with the simulation stage (its package loads
        # scipy.stats): only a run that asks for it imports them
        from downwash.estimation.dynamic_pressure import pressure_conditioned, wants_conditioning

        if wants_conditioning(records, dynamic_pressure):
            with numerical_failure("the fit for the dynamic pressure's conditioning"):
                records, spectra, done = pressure_conditioned(records, spectra,
                                                              without_bias(model), fixed)
            pressure = done.to_json()
    if BIAS not in model.effect_names:
        return Setup(model, spectra, outputs, list(records), model.name, dynamic_pressure=pressure)
    if band is None:
        band = (max(s.band[0] for s in spectra), min(s.band[1] for s in spectra))
        if band[0] >= band[1]:
            raise SettingsError("the records' bands do not overlap: give --band LO HI")
        spectra = spectra_of(records, band, outputs)
    with numerical_failure("the fit of the drifts (bias)"):
        state = fit_with_drift(records, model, band, outputs, fixed, spectra)
    return Setup(state.model, state.spectra, outputs, state.records,
                 f"{state.model.name}+{BIAS}", named_drifts(state), pressure)
