"""Sub-commands of the posterior stage: ``sample``, ``summary``, ``corner``, ``bode``."""

from __future__ import annotations

import json
import shlex
import sys
import textwrap
import warnings
from pathlib import Path

from downwash._files import check_output
from downwash._resources import prior_folder, shipped_prior
from downwash.cli.common import (
    EXIT_NOT_CONVERGED,
    EXIT_STATUS_HELP,
    FORCE_CHECKS_HELP,
    NOISE_MODEL_CHOICES,
    NUISANCE_CHOICES,
    NUISANCE_HELP,
    RECORD_HELP,
    TABLE_WIDTH,
    add_aircraft_option,
    add_band_options,
    add_dynamic_pressure_option,
    add_model_option,
    add_out_option,
    add_outputs_option,
    add_overwrite_option,
    aircraft_for,
    correlation_table,
    data_system_for,
    format_table,
    load_checked,
    number,
    numerical_failure,
    parse_outputs,
    print_json,
    resume_command,
    seed_type,
    setup_model,
    truth_of,
)
from downwash.errors import OutputExistsError, PriorFileError, SettingsError
from downwash.estimation.band_reach import band_reach_notes
from downwash.estimation.sandwich_test import ROBUST_LEVEL, adjustment_sentence
from downwash.models import parameter_unit
from downwash.plots import save_figure
from downwash.posterior.run import ROBUST_CHOICES, sample_posterior
from downwash.priors.files import read_prior_file
from downwash.priors.nuisances import prior_with_nuisances
from downwash.records import DownwashWarning
from downwash.results import (
    load_result,
    loo_compare,
    plot_corner,
    plot_predictive_bode,
    rebuild,
    save_result,
    schema,
    summarize,
)
from downwash.results.observed import observed_differences

__all__ = ["checkpoint_path", "add_sample_parser"]


def prior_path(text: str) -> Path:
    """A prior file given as a path, or the name of a shipped prior (``seed-weak``).

    Raises
    ------
    PriorFileError
        If ``text`` is neither an existing file nor a shipped prior's name.
    """
    path = Path(text)
    if path.is_file() or path.suffix == ".toml" or len(path.parts) > 1:
        return path  # a path (a missing one is reported by the loader, with its name)
    return shipped_prior(text)


def checkpoint_path(out: str | Path) -> Path:
    """The checkpoint file kept beside a run's result: ``RUN.nc -> RUN.checkpoint.h5``."""
    out = Path(out)
    return out.with_name(out.stem + ".checkpoint.h5")


def cmd_sample(args) -> int:
    """Sample the posterior and write the DataTree."""
    out = Path(args.out)
    if out.suffix != ".nc":
        raise SettingsError(f"--out {out}: the result is a NetCDF file; name it RUN.nc")
    ckpt = checkpoint_path(out)
    # a resumed run replaces its own earlier (unconverged) result beside its checkpoint
    check_output(out, force=args.overwrite or (args.resume and ckpt.exists()),
                 inputs=[*args.records, prior_path(args.prior)])
    if ckpt.exists() and not (args.resume or args.overwrite):
        raise OutputExistsError(f"{ckpt}: a checkpoint of an earlier run exists; pass --resume "
                                "to continue it or --overwrite to start over")
    if args.walkers is not None and args.walkers < 1:
        raise SettingsError(f"--walkers {args.walkers}: must be positive")
    if args.steps < 1:
        raise SettingsError(f"--steps {args.steps}: must be at least 1")
    records, reports = load_checked(args.records, args.drop_nan, force=args.force)
    aircraft, flight = aircraft_for(records, args.aircraft)
    setup = setup_model(records, args.model, aircraft, flight,
                        tuple(args.band) if args.band else None,
                        outputs=parse_outputs(args.outputs),
                        dynamic_pressure=args.dynamic_pressure)
    model, spectra, outputs = setup.model, setup.spectra, setup.outputs
    nuisances = data_system_for(records, reports, model, aircraft, args.nuisances)
    text, source = read_prior_file(prior_path(args.prior))
    model, prior = prior_with_nuisances(text, source, model, nuisances, aircraft=aircraft,
                                        outputs=outputs)
    prior = prior.for_maneuvers(len(spectra))
    if setup.drift:
        print("bias: drifts removed from the records before sampling (the posterior is "
              "conditional on them): " + ", ".join(
                  f"{n} = {v:.4g} +/- {s:.2g} {parameter_unit(n.split('[')[0])}"
                  for n, (v, s) in setup.drift.items()), file=sys.stderr)
    if args.walkers is not None and args.walkers < 2 * prior.n_sampled:
        raise SettingsError(f"--walkers {args.walkers}: fewer than twice the "
                            f"{prior.n_sampled} sampled parameters; use at least "
                            f"{2 * prior.n_sampled}")
    command = " ".join(shlex.quote(a) for a in ["downwash", *sys.argv[1:]])
    with numerical_failure("the posterior run"):
        result = sample_posterior(spectra, model, prior, n_walkers=args.walkers,
                                  max_steps=args.steps, seed=args.seed,
                                  check_every=args.check_every, checkpoint=ckpt,
                                  resume=args.resume, progress=not args.quiet,
                                  truth=truth_of(records), command=command,
                                  noise_model=args.noise_model, robust=args.robust,
                                  fit_prior=nuisances.gaussian(model))
    if setup.dynamic_pressure:  # so is it on the conditioning
        result.tree.attrs[schema.DYNAMIC_PRESSURE] = json.dumps(setup.dynamic_pressure)
    if setup.drift:  # the posterior is conditional on them: the result says so
        result.tree.attrs[schema.DRIFT_REMOVED] = json.dumps(
            {n: [float(v), float(s)] for n, (v, s) in setup.drift.items()})
    if nuisances.nuisances:
        result.tree.attrs[schema.DATA_SYSTEM_NUISANCES] = json.dumps(nuisances.to_json())
    notes = band_reach_notes(records, model, result.fit.theta, result.fit.band_rad_s,
                             free=result.fit.free)
    if notes:  # so that `downwash summary` repeats them
        result.tree.attrs[schema.BAND_NOTES] = json.dumps(notes)
    save_result(result.tree, out, force=True, inputs=[*args.records, prior_path(args.prior)])
    summary = summarize(result.tree)
    summary["message"] = summary["message"].replace("(raise the step limit)", "(--steps)")
    _warn_coloured(summary)
    for message in summary["band_notes"]:
        warnings.warn(message, DownwashWarning, stacklevel=2)
    if args.json:
        print_json(summary)
    else:
        _print_summary(summary)
        print(f"wrote {out}")
    if not summary.get("converged", True):
        more = resume_command(_with_steps(sys.argv[1:], 2 * args.steps))
        warnings.warn(f"not converged within --steps {args.steps} (exit status "
                      f"{EXIT_NOT_CONVERGED}); the result is written: continue the chain with "
                      f"{more}, or read it as it is", DownwashWarning, stacklevel=2)
        return EXIT_NOT_CONVERGED
    return 0


def _with_steps(argv: list[str], steps: int) -> list[str]:
    """``argv`` with ``--steps`` set to ``steps`` (replaced where given, else added)."""
    out, i = [], 0
    while i < len(argv):
        word = argv[i]
        if word == "--steps" and i + 1 < len(argv):
            i += 2
            continue
        if not word.startswith("--steps="):
            out.append(word)
        i += 1
    return [*out, "--steps", str(steps)]


def _resume_hint(args, argv) -> str:
    """What to type after an interrupted ``sample``: the --resume command, if it can resume."""
    ckpt = checkpoint_path(args.out)
    if not ckpt.exists():
        return ("nothing to resume: no checkpoint was written yet (one is every --check-every "
                f"{args.check_every} steps)")
    return f"continue from the checkpoint {ckpt} with: {resume_command(argv)}"


def _warn_coloured(summary: dict) -> None:
    """Warn when the sandwich test rejects the noise model and the run did not adjust.

    (``--robust off``: this posterior, like the Cramér-Rao bounds, assumes the
    noise model.) An adjusted run says so in its summary instead.
    """
    p_value = summary.get("robust_p_value")
    if (summary.get("likelihood_adjustment") != "curvature" and p_value is not None
            and p_value < ROBUST_LEVEL):
        warnings.warn(f"the residual of the maximum-likelihood fit is coloured or correlated "
                      f"beyond the noise model (sandwich test p = {p_value:.2g}: noise-robust "
                      f"standard errors up to {summary.get('robust_ratio'):.2f} x the "
                      "Cramér-Rao bounds); this posterior, like the bounds, assumes the noise "
                      "model, so it is too narrow by about as much (--robust auto or on "
                      "adjusts it)", DownwashWarning, stacklevel=2)


def _print_summary(summary: dict) -> None:
    print(f"model {summary['model']}, prior {summary['prior_file']}: {summary['message']}")
    if summary.get("drift_removed"):
        print(textwrap.fill(
            "+bias: conditional on the drifts removed from the records before sampling: "
            + ", ".join(f"{n} = {v:.4g} +/- {s:.2g} {parameter_unit(n.split('[')[0])}"
                        for n, (v, s) in summary["drift_removed"].items()),
            width=TABLE_WIDTH, subsequent_indent="  "))
    pressure = summary.get("dynamic_pressure")
    if pressure:
        ranges = ", ".join(f"{r:.1f} %" for r in pressure["qbar_range_percent"])
        print(f"dynamic pressure: its change over the maneuver ({ranges} of trim) "
              + ("conditioned out of the records before sampling" if pressure["conditioned"]
                 else f"not conditioned: {pressure.get('skipped', '')}"))
    print(f"{summary['n_walkers']} walkers x {summary['n_steps']} steps, noise model "
          f"{summary.get('noise_model', 'white')}")
    adjustment = adjustment_sentence(summary.get("likelihood_adjustment", "none"),
                                     summary.get("robust_ratio"), summary.get("robust_p_value"))
    if adjustment:
        print(textwrap.fill(adjustment, width=TABLE_WIDTH, subsequent_indent="  "))
    _print_nuisances(summary.get("nuisances"))
    params = summary["parameters"]
    units = {n: p.get("unit") or parameter_unit(n) or "-" for n, p in params.items()}
    print(format_table(
        ["parameter", "unit", "mean", "sd", "q05", "q95", "ess_bulk", "r_hat", "tau [steps]"],
        [[n, units[n], *(number(p[k]) for k in ("mean", "sd", "q05", "q95")),
          number(p["ess_bulk"], ".0f"), number(p["r_hat"], ".3f"), number(p["tau"], ".0f")]
         for n, p in params.items()], keep=2))
    if any(p.get("ml") is not None for p in params.values()):
        print("maximum-likelihood fit:")
        print(format_table(["parameter", "unit", "ML", "CRB", "CRB corr."],
                           [[n, units[n], number(p.get("ml")), number(p.get("crb")),
                             number(p.get("crb_corrected"))] for n, p in params.items()],
                           keep=2))
        print("CRB: Cramér-Rao bound of the ML fit; CRB corr.: corrected for coloured "
              "residuals")
    for key, title in (("correlation", "posterior correlation"),
                       ("crb_correlation", "Cramér-Rao correlation (ML fit)")):
        if key in summary:
            print(f"{title}:")
            print(correlation_table(summary[key]["names"], summary[key]["matrix"]))


def _print_nuisances(nuisances: dict | None) -> None:
    """The data-system nuisances sampled, their priors' sources and posteriors, and problems."""
    if not nuisances:
        return
    sampled = nuisances["sampled"]
    lines = [("data system marginalised: " + ", ".join(sampled)) if sampled
             else "data system: declared exact, nothing marginalised"]
    for name in sampled:
        post = nuisances["posterior"].get(name)
        where = nuisances["priors"][name]["source"]
        lines.append(f"  {name}: prior {where}" + (
            f"; posterior {post['mean']:.4g} +- {post['sd']:.2g}" if post else ""))
    lines += [f"  {name} held at {value:.6g} (declared exact)"
              for name, value in nuisances["fixed"].items()]
    for line in lines:
        print(textwrap.fill(line, width=TABLE_WIDTH, subsequent_indent="    "))
    for problem in nuisances.get("problems", []):
        print(textwrap.fill(f"ERROR: {problem}", width=TABLE_WIDTH, subsequent_indent="  "))


def cmd_summary(args) -> int:
    """Print the summary of a result."""
    summary = summarize(load_result(args.run))
    if args.json:
        print_json(summary)
    else:
        _print_summary(summary)
        for note in summary["band_notes"]:  # sample gave them as warnings
            print(textwrap.fill(f"band: {note}", width=TABLE_WIDTH, subsequent_indent="  "))
    return 0


def cmd_corner(args) -> int:
    """Corner plot of a result."""
    check_output(args.out, force=args.overwrite, inputs=[args.run])
    tree = load_result(args.run)
    fig = plot_corner(tree, crb_ellipses=args.crb)
    save_figure(fig, args.out)
    print(f"wrote {args.out}")
    return 0


def cmd_bode(args) -> int:
    """Posterior-predictive Bode plot of a result."""
    if args.draws < 1:
        raise SettingsError(f"--draws {args.draws}: must be at least 1")
    check_output(args.out, force=args.overwrite, inputs=[args.run])
    tree = load_result(args.run)
    n_maneuvers = len(schema.record_facts(tree))
    if not 0 <= args.maneuver < n_maneuvers:
        raise SettingsError(f"--maneuver {args.maneuver}: {args.run} holds "
                            f"{n_maneuvers} maneuver(s), numbered from 0")
    model, prior = rebuild(tree)
    fig = plot_predictive_bode(tree, model, prior, n_draws=args.draws, maneuver=args.maneuver)
    save_figure(fig, args.out)
    print(f"wrote {args.out}")
    return 0


def cmd_compare(args) -> int:
    """PSIS-LOO comparison of results."""
    trees = {str(p): load_result(p) for p in args.runs}
    _check_same_records(trees, force=args.force)
    _check_same_observations(trees, force=args.force)
    table = loo_compare(trees)
    for name, row in table.items():
        row["noise_model"] = schema.noise_model(trees[name])
    if args.json:
        print_json(table)
        return 0
    print(format_table(
        ["result", "noise model", "elpd_loo", "se", "p_loo", "elpd_diff", "dse", "max k"],
        [[name, row["noise_model"],
          *(number(row[k], ".2f") for k in ("elpd_loo", "se", "p_loo", "elpd_diff", "dse",
                                            "max_pareto_k"))]
         for name, row in sorted(table.items(), key=lambda kv: -kv[1]["elpd_loo"])]))
    print("elpd: expected log predictive density (nats, higher is better); dse: standard "
          "error of elpd_diff; max k: largest Pareto k (above 0.7 the estimate is unreliable)")
    return 0


def _check_same_records(trees: dict, *, force: bool) -> None:
    """Refuse results fitted to different records (their SHA-256), unless ``force``."""
    digests = {name: tuple(r.get("sha256", "") for r in schema.record_facts(t))
               for name, t in trees.items()}
    first, *others = digests
    for name in others:
        if digests[name] != digests[first] and all(digests[name] + digests[first]):
            message = (f"{name} and {first} were fitted to different records (SHA-256 "
                       "differs); PSIS-LOO compares models on the same data")
            if not force:
                raise SettingsError(message + " (--force compares them anyway)")
            warnings.warn(message, DownwashWarning, stacklevel=2)


def _check_same_observations(trees: dict, *, force: bool) -> None:
    """Refuse results fitted to different observed data (band, outputs, drifts), unless ``force``.

    The same records can give different observations: another band, other
    outputs, or drifts removed before sampling (``+bias``); PSIS-LOO ranks
    models only on the same observations.
    """
    first, *others = trees
    for name in others:
        differences = observed_differences(trees[first], trees[name])
        if not differences:
            continue
        message = (f"{name} and {first} were fitted to different observed data: "
                   + "; ".join(differences) + "; PSIS-LOO compares models on the same data")
        if not force:
            raise SettingsError(message + " (--force compares them anyway)")
        warnings.warn(message, DownwashWarning, stacklevel=2)


def _shipped_names() -> str:
    """The shipped priors' names, for the help text ('none found' without the folder)."""
    try:
        return ", ".join(sorted(p.stem for p in prior_folder().glob("*.toml")))
    except PriorFileError:
        return "none found"


def add_sample_parser(subparsers) -> None:
    """Add the extra sub-commands to the ``downwash`` parser."""
    s = subparsers.add_parser("sample", help="sample the posterior with emcee; writes RUN.nc",
                              epilog=EXIT_STATUS_HELP)
    s.add_argument("records", nargs="+", metavar="RECORD", help=RECORD_HELP)
    add_model_option(s)
    s.add_argument("--prior", required=True,
                   help="prior file (TOML; 'downwash prior' writes one) or a shipped prior's "
                        f"name ({_shipped_names()})")
    s.add_argument("--noise-model", default="auto",
                   choices=NOISE_MODEL_CHOICES,
                   help="auto (default): where the prior leaves the noise white and "
                        "marginalised, the noise model chosen from the maximum-likelihood "
                        "residual (white, bands or bands-correlated); or one by name")
    s.add_argument("--robust", default="auto", choices=ROBUST_CHOICES,
                   help="curvature-adjust the likelihood to the noise-robust sandwich: auto "
                        "(default: where the sandwich test rejects the noise model at level "
                        f"{ROBUST_LEVEL:g}: the fit's noise-robust standard errors too far "
                        "above its Cramer-Rao bounds for this record), on, or off")
    s.add_argument("--nuisances", default="auto", choices=NUISANCE_CHOICES, help=NUISANCE_HELP)
    add_out_option(s, "RUN.nc (checkpoint: RUN.checkpoint.h5)", required=True)
    add_aircraft_option(s)
    s.add_argument("--walkers", type=int, default=None,
                   help="default max(32, 4 x sampled parameters)")
    s.add_argument("--steps", type=int, default=20000,
                   help="most sampler steps per walker (default 20000; the run stops sooner "
                        "when converged)")
    s.add_argument("--check-every", type=int, default=500,
                   help="steps between convergence checks and checkpoint blocks")
    s.add_argument("--seed", type=seed_type, default=0, help="sampler seed (default 0)")
    s.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    add_band_options(s)
    add_dynamic_pressure_option(s)
    add_outputs_option(s)
    s.add_argument("--force", action="store_true", help=FORCE_CHECKS_HELP)
    add_overwrite_option(s, "an existing result and start over (its checkpoint too)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.add_argument("--json", action="store_true", help="print the summary as JSON")
    s.set_defaults(func=cmd_sample, resume_hint=_resume_hint)

    m = subparsers.add_parser("summary", help="summary table of a posterior result")
    m.add_argument("run", metavar="RUN.nc", help="a result of downwash sample")
    m.add_argument("--json", action="store_true", help="print the summary as JSON")
    m.set_defaults(func=cmd_summary)

    c = subparsers.add_parser("corner", help="corner plot of a posterior result")
    c.add_argument("run", metavar="RUN.nc", help="a result of downwash sample")
    add_out_option(c, "PNG file", required=True)
    c.add_argument("--crb", action="store_true", help="overlay the Cramér-Rao ellipses")
    add_overwrite_option(c, "an existing PNG", force_alias=True)
    c.set_defaults(func=cmd_corner)

    k = subparsers.add_parser("compare", help="PSIS-LOO comparison of results on the same data")
    k.add_argument("runs", nargs="+", metavar="RUN.nc", help="results of downwash sample")
    k.add_argument("--force", action="store_true",
                   help="compare results fitted to different records or observed data (band, "
                        "outputs, drifts removed by +bias)")
    k.add_argument("--json", action="store_true", help="print the table as JSON")
    k.set_defaults(func=cmd_compare)

    b = subparsers.add_parser("bode", help="posterior-predictive Bode plot of a result")
    b.add_argument("run", metavar="RUN.nc", help="a result of downwash sample")
    add_out_option(b, "PNG file", required=True)
    b.add_argument("--draws", type=int, default=200,
                   help="posterior draws shown (default 200)")
    b.add_argument("--maneuver", type=int, default=0,
                   help="which maneuver of a multi-record result, from 0 (default 0)")
    add_overwrite_option(b, "an existing PNG", force_alias=True)
    b.set_defaults(func=cmd_bode)
