"""The ``design`` sub-command: the elevator input that best determines the targets.

``downwash design --aircraft A --model M --prior P --duration T --amplitude-deg DEG
[--target Cm_q,downwash_product] [--family multisine|multistep] --out input.csv``
designs a Bayesian Ds-optimal input for the plausible aircraft under the prior
(:mod:`downwash.design`), within the aircraft file's ``[aircraft.limits]``,
writes it in the input-file format of ``simulate --input FILE`` and reports
the expected posterior sd of the targets, ``|r|`` of the target and ridge pairs and
the excursions beside the package's 3-2-1-1, doublet and multisine of the same
peak and record. ``--estimate FIT.json`` designs against an earlier flight's
estimate; ``--nuisance NAME=SD`` marginalises data-system nuisances with
those prior sds; ``--max-correlation R`` lengthens the record until the
design separates the two targets; ``--compare INPUT.csv ...`` scores inputs a
user brings, side by side, without designing.
"""

from __future__ import annotations

import math
import shlex
from pathlib import Path

import numpy as np

from downwash._files import check_output
from downwash.aircraft import load_aircraft
from downwash.cli.common import (
    OUTPUTS_TEXT,
    add_aircraft_option,
    add_model_option,
    add_out_option,
    add_overwrite_option,
    add_renamed_option,
    aircraft_spec,
    format_table,
    number,
    print_json,
    seed_type,
)
from downwash.cli.sample import prior_path
from downwash.design import (
    DESIGN_FAMILIES,
    compare_inputs,
    design_input,
    input_on_record,
    make_problem,
    parse_envelope,
    read_estimate,
    separating_design,
    write_input_file,
)
from downwash.design.families import STEP_GRID
from downwash.design.problem import MAX_DESIGN_RAD_S
from downwash.errors import SettingsError
from downwash.models import build_model, parameter_unit
from downwash.priors import load_prior
from downwash.simulation import read_input_file

__all__ = ["cmd_design", "add_design_parser"]


def cmd_design(args) -> int:
    """Design an input, write it, print the expected posterior of each input (or compare)."""
    prior_file = prior_path(args.prior)
    spec = aircraft_spec(args.aircraft)
    out = None
    if not args.compare:
        if args.out is None:
            raise SettingsError("--out INPUT.csv is needed to design (or give --compare FILES)")
        out = Path(args.out)
        if out.suffix != ".csv":
            raise SettingsError(f"--out {out}: the input file is a .csv file")
        inputs = [f for f in (spec, prior_file, args.estimate) if f and Path(f).is_file()]
        check_output(out, force=args.overwrite, inputs=inputs)
    for flag, value in (("--duration", args.duration), ("--dt", args.dt),
                        ("--amplitude-deg", args.amplitude_deg), ("--step-grid", args.step_grid),
                        ("--max-frequency", args.max_frequency)):
        if not (math.isfinite(value) and value > 0):
            raise SettingsError(f"{flag} {value:g}: must be a positive, finite number")
    if args.prior_draws < 4:
        raise SettingsError(f"--prior-draws {args.prior_draws}: use at least 4 prior draws")
    compared = _read_compared(args)
    aircraft, flight = load_aircraft(spec)
    if flight is None:
        raise SettingsError(f"--aircraft {spec}: no [flight] table (airspeed, "
                            "density); the design needs the flight condition")
    outputs = tuple(o.strip() for o in args.outputs.split(",") if o.strip())
    model = build_model(args.model, aircraft, flight, outputs=outputs)
    prior = load_prior(prior_file, model.parameter_names, aircraft=aircraft, outputs=outputs,
                       model=model.name)
    targets = [t.strip() for t in args.target.split(",") if t.strip()] if args.target else None
    amplitude = (max(float(np.max(np.abs(u))) for _, u in compared.values()) if compared
                 else np.deg2rad(args.amplitude_deg))
    duration = (max(t[-1] for t, _ in compared.values()) if compared else args.duration)
    dt = (float(np.mean(np.diff(next(iter(compared.values()))[0]))) if compared else args.dt)
    estimate = read_estimate(args.estimate) if args.estimate else None
    noise, notes = _noise(args, estimate)
    problem = make_problem(model, prior, duration=duration, amplitude_rad=amplitude,
                           targets=targets, dt=dt, noise=noise, n_draws=args.prior_draws,
                           seed=args.seed, envelope=parse_envelope(args.envelope),
                           estimate=estimate, nuisance_sd=_nuisances(args.nuisance),
                           notes=notes, max_frequency_rad_s=args.max_frequency)
    if compared:
        return _compare(problem, compared, args)
    tried = None
    if args.max_correlation is not None:
        result, tried = separating_design(problem, args.family, args.max_correlation,
                                          max_duration=args.max_duration,
                                          step_grid=args.step_grid)
    else:
        result = design_input(problem, args.family, step_grid=args.step_grid)
    write_input_file(out, result.time, result.input)
    if args.json:
        data = result.to_json(str(out))
        if tried is not None:
            data["durations_tried"] = [{"duration_s": d, "r": r} for d, r in tried]
        print_json(data)
        return 0
    _print_design(result, out, args, tried)
    return 0


def _noise(args, estimate) -> tuple[object, list[str]]:
    """The design's noise: ``--noise``, else the pilot fit's residual levels, else realistic."""
    if args.noise is not None or estimate is None:
        return args.noise or "realistic", []
    if estimate.noise_sd is None:
        return "realistic", [f"noise: realistic (the record of {estimate.source} was not found "
                             "to convert its residual levels; give --noise)"]
    words = ", ".join(f"{o} {v:.3g}" for o, v in estimate.noise_sd.items())
    return dict(estimate.noise_sd), [f"noise: the residual levels of {estimate.source} "
                                     f"(SI: {words}), the flight's as its fit saw them"]


def _nuisances(text: str | None) -> dict[str, float]:
    """``time_delay=0.005,vane_offset=0.1`` -> name: prior sd."""
    out = {}
    for part in (text or "").split(","):
        if not part.strip():
            continue
        name, _, value = part.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise SettingsError(f"--nuisance {part!r}: expected NAME=SD (the nuisance's prior "
                                "sd in its unit, e.g. time_delay=0.005)") from None
    return out


def _read_compared(args) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The input files of ``--compare``, by name, with one sample interval."""
    files = {}
    for path in args.compare or ():
        files[Path(path).name] = read_input_file(path)
    return files


def _compare(problem, compared, args) -> int:
    """Score the user's inputs side by side."""
    inputs = {name: input_on_record(t, u, problem.time, name)
              for name, (t, u) in compared.items()}
    scores = compare_inputs(problem, inputs)
    if args.json:
        print_json({"targets": list(problem.targets), "duration_s": problem.duration,
                    "expected_sd": {k: dict(s.sd) for k, s in scores.items()},
                    "scores": {k: s.to_json() for k, s in scores.items()},
                    "notes": list(problem.notes)})
        return 0
    for note in problem.notes:
        print(note)
    print(f"expected posterior sd over {len(problem.draws)} plausible aircraft "
          f"({problem.duration:g} s records; the package's inputs of the largest peak):")
    print(_table(problem, scores))
    return 0


def _table(problem, scores) -> str:
    """Expected sd (and its 10-90 % range), ``|r|``, peak factor and excursions, per input."""
    names = list(scores)
    rows = []
    for t in problem.targets:
        rows.append([t, parameter_unit(t) or "-", *(number(scores[n].sd[t], ".3g")
                                                      for n in names)])
        rows.append(["  10-90 % of aircraft", "", *(f"{scores[n].sd_range[t][0]:.2g}-"
                                                    f"{scores[n].sd_range[t][1]:.2g}"
                                                    for n in names)])
    pairs = list(scores[names[0]].ridge_r)
    rows += [[f"|r| {p}", "-", *(number(scores[n].ridge_r[p], ".3f") for n in names)]
             for p in pairs]
    rows.append(["peak factor", "-", *(number(scores[n].peak_factor, ".3g") for n in names)])
    rows.append(["alpha excursion", "deg", *(number(np.degrees(scores[n].alpha_excursion),
                                                    ".3g") for n in names)])
    rows.append(["load factor excursion", "g",
                 *(number(scores[n].load_factor_excursion, ".3g") for n in names)])
    return format_table(["", "unit", *names], rows, keep=2)


def _print_design(result, out: Path, args, tried) -> None:
    """The notes, the expected posterior table, and the next command."""
    problem = result.problem
    for note in result.notes:
        print(note)
    if tried is not None:
        pair = f"{problem.targets[0]}/{problem.targets[1]}"
        steps = ", ".join(f"{d:g} s: {r:.3f}" for d, r in tried)
        verdict = ("reached" if tried[-1][1] < args.max_correlation else
                   f"NOT reached within --max-duration {args.max_duration:g} s")
        print(f"|r| {pair} below {args.max_correlation:g}: {verdict} (expected |r| by record "
              f"length: {steps})")
    print(result.description)
    against = "an earlier flight's estimate and " if args.estimate else ""
    print(f"Bayesian Ds-optimal for {', '.join(problem.targets)} over {against}"
          f"{len(problem.draws)} plausible aircraft under the prior ({problem.duration:g} s, "
          f"peak {np.degrees(result.amplitude_rad):.3g} deg); expected posterior sd:")
    print(_table(problem, result.scores))
    print(f"wrote {out}; fly it with: {next_command(args, out)}")


def next_command(args, out: Path) -> str:
    """The ``simulate`` command that flies the designed input as the design assumed it.

    The input file sets the amplitude, duration and sample interval; the
    aircraft, model and sensor noise are the design's.
    """
    words = ["downwash", "simulate", "--aircraft", aircraft_spec(args.aircraft),
             "--model", args.model, "--input", str(out)]
    if isinstance(args.noise, str) and args.noise != "realistic":
        words += ["--noise", args.noise]
    return " ".join(shlex.quote(w) for w in [*words, "--out", "FLIGHT.csv"])


def add_design_parser(subparsers) -> None:
    """Add the ``design`` sub-command to the ``downwash`` parser."""
    d = subparsers.add_parser("design", help="design the elevator input that best determines "
                              "chosen parameters under the prior (Bayesian Ds-optimal)")
    add_aircraft_option(d, "; a file needs a [flight] table and may give [aircraft.limits]")
    add_model_option(d)
    d.add_argument("--prior", required=True,
                   help="prior file, or a shipped prior's name (e.g. seed-weak)")
    d.add_argument("--duration", type=float, default=20.0,
                   help="record length [s] (default 20)")
    d.add_argument("--amplitude-deg", type=float, default=2.0, metavar="DEG",
                   help="largest elevator deflection [deg] (default 2); at most the "
                   "aircraft's elevator travel")
    add_renamed_option(d, "--amplitude", "--amplitude-deg", dest="amplitude_deg", type=float)
    d.add_argument("--target", metavar="NAMES",
                   help="comma-separated parameters to determine (default Cm_q and "
                        "downwash_product, those the prior leaves free)")
    d.add_argument("--family", choices=DESIGN_FAMILIES, default="multisine",
                   help="multisine (harmonics, powers and phases; low peak factor) or "
                        "multistep (+-amplitude pulses, switching times) (default multisine)")
    d.add_argument("--max-frequency", type=float, default=MAX_DESIGN_RAD_S, metavar="RAD_S",
                   help="highest frequency the design counts information at and a multisine "
                        f"uses [rad/s] (default {MAX_DESIGN_RAD_S:g}): set it where the model "
                        "stops holding (fit the flight on the same band)")
    d.add_argument("--step-grid", type=float, default=STEP_GRID, metavar="SECONDS",
                   help=f"time grid of a multistep's switching times [s] (default "
                        f"{STEP_GRID:g}; 0.5 or more for a pilot flying by the clock)")
    d.add_argument("--estimate", metavar="FIT.json",
                   help="design against an earlier flight's estimate (downwash fit --json)")
    d.add_argument("--nuisance", metavar="NAME=SD,...",
                   help="free parameters to marginalise as nuisances, each with its prior sd "
                        "in its unit (e.g. time_delay=0.005,vane_offset=0.1)")
    d.add_argument("--envelope", metavar="KEY=LO:HI,...",
                   help="bounds of a plausible aircraft (cap, damping, lift_slope, "
                        "trim_gradient; elevator_lift, pitch_lift_arms: KEY=MAX)")
    d.add_argument("--max-correlation", type=float, metavar="R",
                   help="find the shortest record (6, 8, 10, 12, 15, 20, 30 ... s, up to "
                        "--max-duration; --duration is then not used) whose design brings the "
                        "expected absolute correlation of the first two targets below R")
    d.add_argument("--max-duration", type=float, default=120.0, metavar="SECONDS",
                   help="longest record --max-correlation tries [s] (default 120)")
    d.add_argument("--compare", nargs="+", metavar="INPUT.csv",
                   help="score these input files (simulate --input format) side by side "
                        "instead of designing; their length and sample interval are used")
    d.add_argument("--dt", type=float, default=0.02, help="sample interval [s] (default 0.02)")
    d.add_argument("--noise", default=None,
                   help="sensor noise the flight will have, as for simulate (default "
                        "realistic; with --estimate, the residual levels of that fit)")
    d.add_argument("--outputs", default=OUTPUTS_TEXT,
                   help=f"comma-separated measured outputs (default {OUTPUTS_TEXT})")
    d.add_argument("--prior-draws", type=int, default=48, metavar="N",
                   help="plausible aircraft (prior draws) the design averages over (default 48)")
    add_renamed_option(d, "--draws", "--prior-draws", dest="prior_draws", type=int)
    d.add_argument("--seed", type=seed_type, default=0, help="seed of the prior draws "
                   "(default 0)")
    add_out_option(d, "INPUT.csv: the input, for simulate --input (not with --compare)")
    add_overwrite_option(d, "an existing input file", force_alias=True)
    d.add_argument("--json", action="store_true",
                   help='print {"targets", "expected_sd": {"designed", "3211", "doublet", '
                        '"multisine"}, "input", "scores", "notes", ...} as JSON')
    d.set_defaults(func=cmd_design)
