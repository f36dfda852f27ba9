"""The ``simulate`` sub-command: a flight record (CSV + TOML sidecar) from a model and its truth."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np

from downwash._files import check_output
from downwash.aircraft import load_aircraft
from downwash.cli.common import (
    TABLE_WIDTH,
    add_aircraft_option,
    add_model_option,
    add_out_option,
    add_overwrite_option,
    add_renamed_option,
    aircraft_spec,
    extra_outputs,
    parse_fix,
    seed_type,
)
from downwash.errors import RecordError, SettingsError
from downwash.models import OUTPUTS, build_model
from downwash.models.effects.speed_attitude import ILLUSTRATIVE_TRUTH
from downwash.priors.aircraft import LAG_EFFECTS, aircraft_values
from downwash.records import write_record
from downwash.simulation import DEFAULT_ALTITUDE, read_input_file, simulate
from downwash.simulation.simulate import DECLARE

__all__ = ["INPUT_SHAPES", "MAX_SAMPLES", "add_simulate_parser", "cmd_simulate"]

INPUT_SHAPES = ("doublet", "3211", "multisine")
"""The built-in elevator input shapes of ``simulate``."""

MAX_SAMPLES = 10_000_000
"""Most samples ``simulate`` writes (an hour at 2.5 kHz)."""

DEFAULT_AMPLITUDE_DEG = 2.0
"""Amplitude of the built-in input shapes without ``--amplitude-deg`` [deg]."""


def _check_timing(duration: float, dt: float) -> None:
    """Refuse a simulated record that is not finite or would not fit in memory."""
    for flag, value in (("--duration", duration), ("--dt", dt)):
        if not (math.isfinite(value) and value > 0):
            raise SettingsError(f"{flag} {value:g}: must be a positive, finite number of seconds")
    n = duration / dt
    if not n <= MAX_SAMPLES:
        raise SettingsError(f"--duration {duration:g} / --dt {dt:g}: {n:.3g} samples; at most "
                            f"{MAX_SAMPLES:.3g} are written")


def cmd_simulate(args) -> int:
    """Simulate a flight record."""
    out = Path(args.out)
    if out.suffix != ".csv":
        raise SettingsError(f"--out {out}: a flight record is a .csv file (plus its .toml "
                            "sidecar)")
    spec = aircraft_spec(args.aircraft)
    # an aircraft file and an input file are inputs: never written over
    inputs = [f for f in (spec, args.input) if Path(f).is_file()]
    check_output(out, force=args.overwrite, inputs=inputs)
    check_output(out.with_suffix(".toml"), force=args.overwrite, inputs=inputs)
    _check_timing(args.duration, args.dt)
    from_file = args.input not in INPUT_SHAPES
    if from_file and args.amplitude_deg is not None:
        raise SettingsError(f"--amplitude-deg: the input file {args.input} sets the elevator "
                            "itself (its amplitude is the file's); leave --amplitude-deg out, "
                            "or scale the file's elevator column")
    amplitude_deg = DEFAULT_AMPLITUDE_DEG if args.amplitude_deg is None else args.amplitude_deg
    if not (math.isfinite(amplitude_deg) and amplitude_deg > 0):
        raise SettingsError(f"--amplitude-deg {amplitude_deg:g}: must be a positive, finite "
                            "number of degrees")
    aircraft, flight = load_aircraft(spec)
    if flight is None:
        raise SettingsError(f"{spec}: no [flight] table (airspeed, density)")
    if args.outputs is None:  # alpha, q, az and what the model adds (airspeed, theta)
        outputs = (*OUTPUTS, *extra_outputs(args.model, aircraft, flight))
    else:
        outputs = tuple(args.outputs.split(","))
    model = build_model(args.model, aircraft, flight, outputs=outputs)
    given = parse_fix(args.set)
    truth, sources = _true_values(model, given)
    unknown = set(truth) - set(model.parameter_names)
    if unknown:
        raise SettingsError(f"--set: unknown parameter(s) {sorted(unknown)} for model "
                            f"{model.name} (parameters: {', '.join(model.parameter_names)})")
    duration, dt, signal = args.duration, args.dt, args.input
    if from_file:
        time_u, signal = read_input_file(args.input)
        duration, dt = float(time_u[-1]), float(np.mean(np.diff(time_u)))
    if args.altitude is not None and args.turbulence is None:
        raise SettingsError("--altitude: only used with --turbulence")
    altitude = DEFAULT_ALTITUDE if args.altitude is None else args.altitude
    try:
        record = simulate(model, truth, input=signal,
                          amplitude_rad=None if from_file else np.deg2rad(amplitude_deg),
                          duration=duration, dt=dt, noise=args.noise, seed=args.seed,
                          name=out.stem, turbulence=args.turbulence, altitude=altitude,
                          input_hold=args.input_hold, skew=",".join(args.skew or []) or None,
                          declare=args.declare)
    except RecordError as exc:  # e.g. a response that overflows
        values = ", ".join(f"{k}={v:g}" for k, v in truth.items())
        raise SettingsError(f"the simulated record is not valid ({exc}); check --set, "
                            f"--amplitude-deg, --duration and --dt (true values: {values})"
                            ) from None
    except SettingsError as exc:  # name the flag of the setting the message starts with
        text = str(exc)
        for setting in ("altitude", "skew", "turbulence"):
            if text.startswith(setting + " "):
                raise SettingsError("--" + text) from None
        raise
    write_record(record, out, force=args.overwrite)
    print(f"wrote {out} and {out.with_suffix('.toml')}")
    _print_sources(truth, sources, model)
    return 0


def _true_values(model, given: dict[str, float]) -> tuple[dict[str, float], dict[str, str]]:
    """The parameters the record is flown with, and where each comes from.

    ``--set`` first; then the aircraft's published reference derivatives and,
    for what they lack, the centre of its geometry-based prior
    (:func:`downwash.priors.aircraft.aircraft_values`); then the effects'
    illustrative values (speed derivatives) or zero (time delay, offsets).
    """
    truth, sources = {}, {}
    known = aircraft_values(model)
    for p in model.parameter_names:
        if p in given:
            truth[p], sources[p] = given[p], "--set"
        elif p in known:
            truth[p], sources[p] = known[p]
        elif p in ILLUSTRATIVE_TRUTH:
            truth[p], sources[p] = ILLUSTRATIVE_TRUTH[p], "illustrative"
        else:
            truth[p], sources[p] = 0.0, "zero"
    truth.update({k: v for k, v in given.items() if k not in truth})  # refused below
    return truth, sources


_SOURCE_WORDS = {"--set": "given by --set", "illustrative": "illustrative values",
                 "zero": "zero (the effect absent)",
                 "geometry": "the aircraft's geometry (the centre of its 'downwash prior')"}


def _print_sources(truth: dict[str, float], sources: dict[str, str], model) -> None:
    """Which true values come from where: the reference (named), geometry, --set, ..."""
    aircraft = model.aircraft
    reference = aircraft.reference
    for kind in ("--set", "reference", "geometry", "illustrative", "zero"):
        names = [p for p, k in sources.items() if k == kind]
        if not names:
            continue
        what = (f"{aircraft.name}'s published reference ({reference.source})"
                if kind == "reference" else _SOURCE_WORDS[kind])
        values = ", ".join(f"{p} {truth[p]:.4g}" for p in names)
        print(textwrap.fill(f"true values from {what}: {values}", width=TABLE_WIDTH,
                            subsequent_indent="  "))
    lagged = [e for e in model.effect_names if e in LAG_EFFECTS]
    if (reference is not None and "reference" in sources.values() and lagged
            and not any(e in reference.model for e in LAG_EFFECTS)):
        print(textwrap.fill(f"note: the reference is a {reference.model} fit, whose Cm_q holds "
                            f"the downwash lag that {lagged[0]} adds again; --model "
                            f"{reference.model} flies it as published", width=TABLE_WIDTH,
                            subsequent_indent="  "))


def add_simulate_parser(subparsers) -> None:
    """Add the ``simulate`` sub-command to the ``downwash`` parser."""
    s = subparsers.add_parser("simulate", help="simulate a flight record (CSV + TOML sidecar)")
    add_aircraft_option(s)
    add_model_option(s)
    s.add_argument("--input", default="doublet",
                   help=f"{', '.join(INPUT_SHAPES)} (default doublet), or a CSV file with "
                        "'time [s]' and 'elevator [rad]' (or [deg]) columns: the user's "
                        "input, whose time grid then sets --duration and --dt")
    s.add_argument("--amplitude-deg", type=float, default=None, metavar="DEG",
                   help=f"amplitude of a built-in input shape [deg] (default "
                        f"{DEFAULT_AMPLITUDE_DEG:g}); refused with an input file, whose "
                        "elevator column is the input")
    add_renamed_option(s, "--amplitude", "--amplitude-deg", dest="amplitude_deg", type=float)
    s.add_argument("--noise", default="realistic",
                   help="'realistic' (the outputs), 'realistic+elevator' (and the measured "
                        "input), 'none' or CHANNEL=STD pairs in SI units, CHANNEL one of "
                        "elevator (noise on the measured input), alpha, q, az")
    s.add_argument("--turbulence", choices=("light", "moderate", "severe"),
                   help="a Dryden vertical gust (MIL-F-8785C), process noise seeded by --seed")
    s.add_argument("--altitude", type=float, metavar="M",
                   help=f"altitude above ground of the turbulence [m] (default "
                        f"{DEFAULT_ALTITUDE:g})")
    s.add_argument("--input-hold", action="store_true",
                   help="the aircraft sees each elevator sample held until the next (the "
                        "sidecar declares input_hold = \"zoh\" unless --declare nothing)")
    s.add_argument("--skew", action="append", metavar="CHANNEL=SECONDS",
                   help="record a channel (elevator, alpha, q, az) late (positive) or early "
                        "by a constant time; repeatable")
    s.add_argument("--declare", choices=DECLARE, default="exact",
                   help="what the sidecar declares of the data system: exact (default: "
                        "[data_system] with the input hold, the sample rate and every "
                        "channel's delay, the skews, with tolerance 0, and [aircraft.sensors] "
                        "at the simulated vane and accelerometer positions, tolerance 0), "
                        "hold (the hold, rate and sensors only: the timing is left to "
                        "sample's nuisances) or nothing (a record of unknown provenance)")
    s.add_argument("--seed", type=seed_type, default=0,
                   help="seed of the sensor noise and the turbulence (default 0)")
    s.add_argument("--duration", type=float, default=20.0, help="record length [s] "
                   "(default 20)")
    s.add_argument("--dt", type=float, default=0.02, help="sample interval [s] (default 0.02)")
    s.add_argument("--outputs", default=None,
                   help="comma-separated measured outputs from alpha, q, az, and airspeed, "
                        "theta for a model with speed-attitude (e.g. --model longitudinal; "
                        "default all the model computes)")
    s.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="true parameter value (default: the aircraft's published reference "
                        "derivatives (the seed's: the paper's Table 2), then the centre of its "
                        "geometry-based prior for the rest; the speed derivatives of "
                        "speed-attitude: CL_V 0.1, CD_V 0.05, CD_alpha 0.4, Cm_V 0.02, "
                        "illustrative); repeatable")
    add_out_option(s, "RECORD.csv (and its RECORD.toml sidecar)", required=True)
    add_overwrite_option(s, "an existing record", force_alias=True)
    s.set_defaults(func=cmd_simulate)
