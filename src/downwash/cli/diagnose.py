"""The ``diagnose`` sub-command: residual, missing effect, error before and after.

With ``--each`` it closes every maneuver on its own and prints the consistency
of the final estimates across them (:func:`downwash.diagnose.diagnose_each`).
"""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

from downwash._files import check_report_folder
from downwash.aircraft import is_shipped, load_aircraft
from downwash.cli.common import (
    FORCE_CHECKS_HELP,
    NOISE_MODEL_CHOICES,
    NUISANCE_CHOICES,
    NUISANCE_HELP,
    OUTPUTS_TEXT,
    TABLE_WIDTH,
    add_aircraft_option,
    add_dynamic_pressure_option,
    add_model_option,
    add_out_option,
    add_overwrite_option,
    add_renamed_option,
    aircraft_for,
    load_records,
    parse_fix,
    parse_outputs,
    print_json,
    seed_type,
)
from downwash.diagnose import (
    diagnose,
    diagnose_each,
    posterior_comparison,
    write_consistency_folder,
    write_report_folder,
)
from downwash.diagnose.consistency import AGREEMENT_SE
from downwash.diagnose.report import (
    FINAL_PRIOR,
    final_band_option,
    final_model_name,
    final_outputs_option,
    posterior_lines,
)
from downwash.errors import OutputExistsError, SettingsError
from downwash.models import OUTPUTS, parameter_unit
from downwash.models.forms import DIMENSIONAL_OF
from downwash.priors.nuisances import DataSystemNuisances

__all__ = ["cmd_diagnose", "add_diagnose_parser"]


def _parse_outputs(text: str | None) -> list[str] | None:
    return parse_outputs(text, OUTPUTS)


def _print_segments(check, estimates) -> None:
    """One line: the repeat check inside the maneuver and the errors it scaled."""
    if not check:
        return
    if not check["checked"]:
        print(f"  repeat check inside the maneuver not made: {check['reason']}")
        return
    scaled = {n: s for n, s in check["scale"].items() if s > 1.0 and n in estimates}
    at = ", ".join(f"{t:.3g} s" for t in check["split_times_s"])
    print(f"  repeat check inside the maneuver (halves split at {at}): " + (
        "halves disagree, standard errors scaled: " + ", ".join(
            f"{n} x{s:.2f} (chi2 {check['chi2'][n]:.3g})" for n, s in scaled.items())
        if scaled else "the halves agree within their errors"))


def _print_err(label: str, err: dict) -> None:
    outs = list(err["rms"])
    print(f"  {label}: loglik {err['loglik']:.2f}, cost {err['cost']:.4g}; "
          + "; ".join(f"{o} rms {err['rms'][o]:.3g} fit {err['fit_percent'][o]:.1f}% "
                      f"Theil {err['theil'][o]:.3f}" for o in outs))


def _with_unit(name: str, value: float, se: float) -> str:
    """``name = value +/- se unit`` (a drift's ``[maneuver]`` suffix ignored for the unit)."""
    unit = parameter_unit(name.split("[", 1)[0])
    return f"{name} = {value:.4g} +/- {se:.2g}" + (f" {unit}" if unit and unit != "-" else "")


WORSE_FACTOR = 1.25
"""An output whose residual RMS a step multiplies by more than this gets a comment."""


def _print_worse(step: dict) -> None:
    """Say so when a step made an output's residual worse (the likelihood traded it)."""
    before, after = step["error_before"]["rms"], step["error_after"]["rms"]
    worse = {o: after[o] / before[o] for o in after
             if o in before and before[o] > 0 and after[o] > WORSE_FACTOR * before[o]}
    if not worse:
        return
    which = ", ".join(f"{o} {r:.2g}x" for o, r in worse.items())
    print(textwrap.fill(
        f"  note: this step made the residual RMS of {which} larger: the likelihood weighs "
        "each output by its noise level, so the other outputs' gain paid for it; check that "
        "output's time history and whether the effect is physical for this aircraft",
        width=TABLE_WIDTH, subsequent_indent="    "))


def _print_steps(data: dict) -> None:
    for i, st in enumerate(data["steps"], 1):
        params = ", ".join(_with_unit(n, v, s) for n, (v, s) in st["parameters"].items())
        print(f"step {i}: add {st['effect']} (score {st['score']:.3g}, delta loglik "
              f"{st['delta_loglik']:.3g}, delta BIC {st['delta_bic']:.3g}): {params}")
        if "equivalent" in st:
            eq = st["equivalent"]
            print(f"  equivalently {eq['effect']}: " + ", ".join(
                _with_unit(n, v, s) for n, (v, s) in eq["parameters"].items()))
        _print_err("before", st["error_before"])
        _print_err("after ", st["error_after"])
        _print_worse(st)
        shifts = ", ".join(f"{n} {x:.4g} -> {y:.4g}" for n, (x, y) in
                           st["derivative_shift"].items())
        print(f"  derivatives: {shifts}")


def _print_final(data: dict) -> None:
    """The final model (one name: the one fit and sample take), its errors and its noise."""
    f = data["final"]
    white = f"residual {'white' if f['residual_white'] else 'not white'}"
    reason = f["stop_reason"]
    print(f"final model {final_model_name(data)}: stopped, {reason}"
          + (f" (whiteness p = {f['whiteness_p']:.3g})" if white in reason
             else f"; {white} by the loop's test (Bartlett cumulative periodogram, p = "
                  f"{f['whiteness_p']:.3g})"))
    _print_err("error", f["error"])
    if "noise_model" in f:
        print(textwrap.fill(f"  final noise model: {f['noise_model']} "
                            f"({f.get('noise_model_reason', 'given')})", width=TABLE_WIDTH,
                            subsequent_indent="    "))
    _print_segments(f.get("segment_check"), f["estimates"])
    fisher = f.get("standard_errors_fisher") or {}
    pairs = [f"{n} {fisher[n]:.2g} -> {f['estimates'][n][1]:.2g}" for n in fisher
             if n in f["estimates"]]
    check = f.get("segment_check") or {}
    scaled = check.get("checked") and any(v > 1.0 for v in check.get("scale", {}).values())
    if pairs:
        print(textwrap.fill("  standard errors, Cramér-Rao under the noise model -> reported "
                            "(noise-robust sandwich" + (", halves' scale included" if scaled
                                                        else "") + "): "
                            + ", ".join(pairs), width=TABLE_WIDTH, subsequent_indent="    "))


def _print_text(data: dict) -> None:
    b = data["baseline"]
    band = data["conditioning"]["band"]
    print(f"records: {', '.join(data['records'])}")
    print(f"band {band['band_rad_s'][0]:.4g}..{band['band_rad_s'][1]:.4g} rad/s "
          f"({band['source']}); outputs {', '.join(data['conditioning']['outputs'])}")
    for note in band.get("root_notes", []):
        print(textwrap.fill(note, width=100, initial_indent="  ", subsequent_indent="  "))
    print(f"starting model {b['model']}: residual "
          f"{'white' if b['residual_white'] else 'not white'} (p = {b['whiteness_p']:.3g})")
    _print_err("error", b["error"])
    _print_steps(data)
    _print_final(data)
    f = data["final"]
    forms = f["derivatives"]
    if forms["dimensional"] and forms["nondimensional"]:
        pairs = [f"{nd} {v:.4g} +/- {s:.2g} = {DIMENSIONAL_OF[nd]} "
                 f"{forms['dimensional'][DIMENSIONAL_OF[nd]][0]:.4g} +/- "
                 f"{forms['dimensional'][DIMENSIONAL_OF[nd]][1]:.2g}"
                 for nd, (v, s) in forms["nondimensional"].items()
                 if DIMENSIONAL_OF[nd] in forms["dimensional"]]
        print("  both forms: " + "; ".join(pairs))
    _print_marginalised(data.get("marginalised"))
    marginal = (data.get("marginalised") or {}).get("problems", [])
    for problem in f.get("problems", []):
        if problem not in marginal:
            print(f"  ERROR: {problem}")
    kept = {e["effect"] for e in (data.get("marginalised") or {}).get("effects", [])}
    for r in data["rejected"]:
        also = (" (not added as an effect; the final answer marginalises it as a nuisance)"
                if r["effect"] in kept else "")
        print(f"rejected {r['effect']}: {r['reason']}{also}")
    if "validation" in data:
        v = data["validation"]
        print(f"validation on {', '.join(v['records'])}:")
        _print_err("starting model", v["error_before"])
        _print_err("final model   ", v["error_after"])


def _print_marginalised(marg: dict | None) -> None:
    """The nuisances the final answer marginalises, their estimates, and its errors."""
    if not marg or not marg["effects"]:
        return
    cells = [f"{p} = {v:.4g} +/- {s:.2g}" for e in marg["effects"] if e["effect"] != "bias"
             for p, (v, s) in e["parameters"].items()]
    drifts = any(e["effect"] == "bias" for e in marg["effects"])
    print("  marginalised: " + ", ".join([*cells, *(["the drifts"] if drifts else [])]))
    for problem in marg.get("problems", []):
        print(f"  ERROR: {problem}")


def _print_table(table: dict, n: int) -> None:
    print(f"{'parameter':<12}{'unit':<7}" + "".join(f"{'#' + str(i + 1):>22}" for i in range(n))
          + f"{'weighted mean':>22}{'chi2':>9}{'dof':>4}{'p':>10}{'max|d|':>8}")
    for name, c in table.items():
        cells = "".join(f"{f'{v:.5g} +/- {s:.2g}':>22}"
                        for v, s in zip(c["values"], c["standard_errors"], strict=True))
        if "chi2" in c:
            mean = f"{c['weighted_mean']:.5g} +/- {c['weighted_mean_se']:.2g}"
            stat = (f"{mean:>22}{c['chi2']:>9.3g}{c['dof']:>4d}{c['p_value']:>10.3g}"
                    f"{c['max_abs_difference_se']:>8.2f}")
        else:
            stat = f"  {c['note']}"
        print(f"{name:<12}{c['unit']:<7}{cells}{stat}")


def _print_each(data: dict) -> None:
    s, each = data["settings"], data["each"]
    print(f"each maneuver closed on its own: starting model {s['model']}, band {s['band']}, "
          f"outputs {', '.join(s['outputs'])}")
    for i, e in enumerate(each, 1):
        lo, hi = e["band_rad_s"]
        print(f"#{i} {e['record']}: final {e['final_model']} (effects: "
              f"{', '.join(e['effects']) or 'none'}), band {lo:.4g}..{hi:.4g} rad/s; "
              f"{e['stop_reason']}")
    print("base derivatives (estimate +/- final standard error; d in combined standard "
          "errors):")
    _print_table(data["consistency"], len(each))
    if len(each) > 2:
        for name, c in data["consistency"].items():
            if "pairs" in c:
                print(f"  {name} d: " + ", ".join(f"#{i + 1}-#{j + 1} {d:+.2f}"
                                                  for i, j, d in c["pairs"]))
    pooled = [(name, c) for name, c in data["consistency"].items() if "birge_ratio" in c]
    if pooled:
        print("pooled with the between-maneuver scatter (random effects, DerSimonian-Laird):")
        print(f"{'parameter':<12}{'unit':<7}{'Birge ratio':>12}{'between sd':>12}{'pooled':>24}")
        for name, c in pooled:
            mean = f"{c['random_effects_mean']:.5g} +/- {c['random_effects_se']:.2g}"
            print(f"{name:<12}{c['unit']:<7}{c['birge_ratio']:>12.2f}"
                  f"{c['between_maneuver_sd']:>12.3g}{mean:>24}")
    if data["shared_effect_parameters"]:
        print("parameters of effects every run added (not in the verdict):")
        _print_table(data["shared_effect_parameters"], len(each))
    worst = data["worst"]
    verdict = "agree" if data["agree_within_2p5_se"] else "do NOT agree"
    tail = ("" if worst is None else f" (largest: {worst['derivative']} "
            f"{worst['max_abs_difference_se']:.2f})")
    print(f"the maneuvers {verdict} within {AGREEMENT_SE:g} combined standard errors{tail}")


def _each_aircraft(records, spec: str | None) -> tuple:
    """``--aircraft`` for every maneuver, else (None, None): each record's own."""
    for r in records:  # the command-line wording of a record without aircraft data
        aircraft_for([r], spec)
    if spec is None:
        return None, None
    aircraft, flight = load_aircraft(spec)  # a flight condition of None: each record's own
    return aircraft, None if is_shipped(spec) else flight


def _cmd_each(args, records, quiet: bool, progress) -> int:
    """``--each``: diagnose every record alone and report their consistency."""
    if len(records) < 2:
        raise SettingsError(f"--each: give at least two records (got {len(records)})")
    if args.validate:
        raise SettingsError("--each compares the maneuvers with each other; --validate "
                            "applies to one diagnose run (leave out one of the two)")
    if args.posterior:
        raise SettingsError("--each and --posterior: the PSIS-LOO comparison is for one "
                            "diagnose run (leave out one of the two)")
    if args.out is not None:
        check_report_folder(args.out, marker="consistency.json", kind="consistency",
                            force=args.overwrite, inputs=args.records)
    aircraft, flight = _each_aircraft(records, args.aircraft)
    result = diagnose_each(records, args.model, aircraft=aircraft, flight=flight,
                           band=tuple(args.band) if args.band else None,
                           outputs=_parse_outputs(args.outputs), fixed=parse_fix(args.fix),
                           max_steps=args.max_effects, progress=None if quiet else progress,
                           noise_model=args.noise_model,
                           dynamic_pressure=args.dynamic_pressure)
    if args.out is not None:
        files = write_consistency_folder(result, args.out, force=args.overwrite,
                                         inputs=args.records)
        if not quiet:
            print(f"wrote {len(files)} files to {args.out}", file=sys.stderr)
    if args.json:
        print_json(result.data)
    else:
        _print_each(result.data)
    return 0


def cmd_diagnose(args) -> int:
    """Run the diagnose loop on the records and report."""
    if args.out is not None and Path(args.out).exists() and not args.overwrite:
        raise OutputExistsError(f"{args.out}: exists; pass --overwrite to replace it")
    records = load_records(args.records, args.drop_nan, force=args.force)
    quiet = args.json or args.quiet

    def progress(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    if args.each:
        return _cmd_each(args, records, quiet, progress)
    validate = load_records(args.validate or [], args.drop_nan, force=args.force)
    aircraft, flight = aircraft_for(records, args.aircraft)
    result = diagnose(records, args.model, aircraft=aircraft, flight=flight,
                      band=tuple(args.band) if args.band else None,
                      outputs=_parse_outputs(args.outputs), fixed=parse_fix(args.fix),
                      validate=validate, max_steps=args.max_effects,
                      progress=None if quiet else progress, noise_model=args.noise_model,
                      data_system=(DataSystemNuisances(notes=("--nuisances none",))
                                   if args.nuisances == "none" else None),
                      dynamic_pressure=args.dynamic_pressure)
    if args.posterior:
        if not quiet:
            progress("sampling the baseline and final posteriors for PSIS-LOO")
        result.data["posterior"] = posterior_comparison(result, seed=args.seed,
                                                        progress=not quiet)
    if args.out is not None:
        files = write_report_folder(result, args.out, force=args.overwrite,
                                    inputs=[*args.records, *(args.validate or [])])
        if not quiet:
            print(f"wrote {len(files)} files to {args.out}", file=sys.stderr)
    if args.json:
        print_json(result.data)
    else:
        _print_text(result.data)
        if "posterior" in result.data:
            print("posterior check (PSIS-LOO, broad default priors):")
            for line in posterior_lines(result.data["posterior"]):
                print(f"  {line}")
        if args.out is not None:
            print(f"next: downwash sample {' '.join(args.records)}"
                  f"{final_band_option(result.data)} --model "
                  f"{final_model_name(result.data)}{final_outputs_option(result.data)} "
                  f"--prior {Path(args.out) / FINAL_PRIOR} --out final.nc")
    return 0


def add_diagnose_parser(subparsers) -> None:
    """Add the ``diagnose`` sub-command to the ``downwash`` parser."""
    d = subparsers.add_parser("diagnose", help="fit, trace the residual to a missing effect, add "
                              "it, report the error before and after")
    d.add_argument("records", nargs="+", metavar="RECORD",
                   help="maneuvers analysed together (CSV+TOML, SIDPAC .mat, FVSysID)")
    add_aircraft_option(d)
    add_model_option(d, "starting model")
    d.add_argument("--validate", action="append", metavar="RECORD",
                   help="a maneuver predicted (not fitted) by the models before and after; "
                        "may be repeated")
    d.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"),
                   help="analysis band [rad/s] (default: suggested from the elevator's "
                        "spectrum and the coherence)")
    d.add_argument("--outputs", metavar="LIST",
                   help=f"comma-separated outputs to fit, a subset of {OUTPUTS_TEXT} "
                        "(default: all the records measure)")
    d.add_argument("--fix", action="append", metavar="NAME=VALUE",
                   help="hold a parameter at a value in every fit")
    d.add_argument("--max-effects", type=int, default=4,
                   help="most effects the loop adds (default 4)")
    add_renamed_option(d, "--max-steps", "--max-effects", dest="max_effects", type=int)
    d.add_argument("--noise-model", default="auto",
                   choices=NOISE_MODEL_CHOICES,
                   help="noise model of the final answer: auto (default: chosen from the final "
                        "residual), white, bands or bands-correlated; the loop's tests use "
                        "white noise")
    d.add_argument("--nuisances", default="auto", choices=NUISANCE_CHOICES,
                   help="the final answer: " + NUISANCE_HELP)
    add_dynamic_pressure_option(d)
    d.add_argument("--each", action="store_true",
                   help="close each maneuver on its own (same settings) and report the "
                        "consistency of the final estimates: differences in combined "
                        "standard errors and the chi-square of their scatter")
    add_out_option(d, "write report.md, diagnose.json, PNGs, the final model's name and a "
                   "prior for it (final-prior.toml) here (with --each: consistency.json, "
                   "consistency.md and a folder per maneuver)", metavar="DIR")
    d.add_argument("--force", action="store_true", help=FORCE_CHECKS_HELP)
    add_overwrite_option(d, "an existing --out folder")
    d.add_argument("--drop-nan", action="store_true",
                   help="drop NaN rows of CSV records when the sampling stays even")
    d.add_argument("--posterior", action="store_true",
                   help="also sample the baseline and final posteriors (broad default "
                        "priors) and compare them by PSIS-LOO")
    d.add_argument("--seed", type=seed_type, default=0,
                   help="sampler seed for --posterior (default 0)")
    d.add_argument("--quiet", action="store_true", help="no progress lines")
    d.add_argument("--json", action="store_true", help="print the result as JSON (quiet)")
    d.set_defaults(func=cmd_diagnose)
