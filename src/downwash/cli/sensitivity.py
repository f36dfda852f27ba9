"""Sub-command of the sensitivity stage: ``sensitivity``.

``downwash sensitivity RECORD... --model MODEL --prior A.toml --prior B.toml ... --out DIR``
samples the posterior of the records under each prior (the first, or
``--reference``, is the reference; priors that leave the likelihood unchanged
are reweighted from it where the importance weights allow) and writes DIR:
one result per prior (a reweighted prior's as its importance weights against
the reference's file), ``sensitivity.csv``, ``sensitivity.json``,
``summary.md``, and with ``--plots`` ``corner.png`` and ``forest.png``. With
``--per-record`` the one prior is run on each record alone instead (a maneuver
sweep). Runs go to this process (the default), a local process pool
(``--jobs N``) or a Dask cluster (``--scheduler``). Each run
is stored in ``DIR/.runs`` as soon as it finishes, so an interrupted study
continues with ``--resume`` and samples only what it had not finished.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import shlex
import shutil
import sys
import textwrap
import warnings
from pathlib import Path

from downwash.cli.common import (
    EXIT_NOT_CONVERGED,
    EXIT_STATUS_HELP,
    FORCE_CHECKS_HELP,
    NOISE_MODEL_CHOICES,
    NUISANCE_CHOICES,
    NUISANCE_HELP,
    RECORD_HELP,
    add_aircraft_option,
    add_model_option,
    add_out_option,
    add_outputs_option,
    add_overwrite_option,
    add_renamed_option,
    aircraft_for,
    data_system_for,
    format_table,
    load_checked,
    parse_outputs,
    print_json,
    resume_command,
    seed_type,
    setup_model,
    truth_of,
)
from downwash.cli.sample import prior_path
from downwash.errors import SettingsError
from downwash.models import parameter_unit
from downwash.posterior.run import check_start
from downwash.posterior.shared import shared_work
from downwash.priors.files import read_prior_file
from downwash.priors.nuisances import prior_with_nuisances
from downwash.records import DownwashWarning
from downwash.sensitivity import (
    RUNS_FOLDER,
    SamplerSettings,
    check_folder,
    make_executor,
    prior_sensitivity,
    record_sweep,
    study_cache,
    write_sensitivity,
)

__all__ = ["cmd_sensitivity", "add_sensitivity_parser"]

log = logging.getLogger(__name__)


def _same_file(a: str, b: str) -> bool:
    return Path(a).resolve() == Path(b).resolve()


def _check_stems(paths: list[str], what: str) -> None:
    stems: dict[str, str] = {}
    for p in paths:
        stem = Path(p).stem
        if stem in stems:
            same = _same_file(stems[stem], p)
            raise SettingsError(f"{what} {stems[stem]} and {p}: " + (
                "the same file given twice" if same else
                "two files with the same name; their results would share DIR/"
                f"{stem}.nc, rename one"))
        stems[stem] = p


def _checked_priors(args) -> list[str]:
    """The prior files, the reference first; refuses what the options cannot mean."""
    if not args.priors:
        raise SettingsError("--prior: name at least one prior file (repeat --prior for more)")
    priors = [str(prior_path(p)) for p in args.priors]  # a file, or a shipped prior's name
    if args.reference is not None and not args.per_record:
        args.reference = str(prior_path(args.reference))
    if args.per_record:
        if len(priors) != 1:
            raise SettingsError(f"--per-record runs one prior over the records; got "
                                f"{len(priors)} priors")
        if args.reference is not None and not any(_same_file(args.reference, r)
                                                  for r in args.records):
            raise SettingsError(f"--reference {args.reference}: with --per-record the "
                                "reference is one of the records")
        _check_stems(list(args.records), "records")
    elif args.reference is not None:
        match = [p for p in priors if _same_file(p, args.reference)]
        priors = match[:1] + [p for p in priors if p not in match[:1]] if match else \
            [args.reference, *priors]
    if not args.per_record:
        _check_stems(priors, "priors")
    if args.jobs is not None and args.jobs < 1:
        raise SettingsError(f"--jobs {args.jobs}: must be at least 1")
    if args.min_ess is not None and args.min_ess < 0:
        raise SettingsError(f"--min-ess {args.min_ess}: must be >= 0")
    return priors


def _load_inputs(args, priors: list[str]):
    """Records, spectra, model and priors of the study, with the walkers checked."""
    records, reports = load_checked(args.records, args.drop_nan, force=args.force)
    aircraft, flight = aircraft_for(records, args.aircraft)
    band = tuple(args.band) if args.band else None
    setup = setup_model(records, args.model, aircraft, flight, band,  # +bias: drifts removed
                        outputs=parse_outputs(args.outputs))
    spectra, outputs, asked = setup.spectra, setup.outputs, setup.model
    nuisances = data_system_for(records, reports, asked, aircraft, args.nuisances)
    loaded, models = {}, {}
    for p in priors:  # every prior with the data system's nuisances appended (sample's)
        text, source = read_prior_file(p)
        models[p], loaded[p] = prior_with_nuisances(text, source, asked, nuisances,
                                                    aircraft=aircraft, outputs=outputs)
    names = {m.name for m in models.values()}
    if len(names) > 1:
        raise SettingsError(f"the prior files name different data-system nuisances (models "
                            f"{', '.join(sorted(names))}): a study compares priors of one model")
    model = models[priors[0]]
    per_run = 1 if args.per_record else len(spectra)
    for p, prior in loaded.items():
        n_sampled = prior.for_maneuvers(per_run).n_sampled
        if args.walkers is not None and args.walkers < 2 * n_sampled:
            raise SettingsError(f"--walkers {args.walkers}: fewer than twice the "
                                f"{n_sampled} sampled parameters of {p}; use at least "
                                f"{2 * n_sampled}")
    _check_starts(args, spectra, model, loaded)
    return records, spectra, model, loaded, nuisances.gaussian(model) or None


def _check_starts(args, spectra, model, loaded) -> None:
    """Every prior checked as its run will start, before the first run samples.

    A prior that cannot start stops the study here (naming it); one whose
    maximum-likelihood estimate lies outside it is said now (its run starts
    from the maximum a posteriori point).
    """
    runs = [[s] for s in spectra] if args.per_record else [spectra]
    for prior in loaded.values():
        for part in runs:
            for message in check_start(part, model, prior, noise_model=args.noise_model):
                warnings.warn(message, DownwashWarning, stacklevel=2)


def _study_cache(args):
    """The run store of DIR: emptied with --overwrite, kept (to resume) otherwise."""
    runs = Path(args.out) / RUNS_FOLDER
    if args.resume and not runs.is_dir():
        log.warning("%s: no interrupted study to resume; starting from the beginning",
                    args.out)
    if args.overwrite:
        shutil.rmtree(runs, ignore_errors=True)  # start over: no stored run is reused
    return study_cache(args.out)


@shared_work()  # priors of one structure check their start and sample from one fit
def cmd_sensitivity(args) -> int:
    """Run a prior-sensitivity study or a maneuver sweep and write DIR."""
    priors = _checked_priors(args)
    settings = SamplerSettings(n_walkers=args.walkers, max_steps=args.steps,
                               check_every=args.check_every, seed=args.seed,
                               noise_model=args.noise_model)
    inputs = [*args.records, *priors]
    check_folder(args.out, force=args.overwrite, inputs=inputs, resume=args.resume)
    records, spectra, model, loaded, fit_prior = _load_inputs(args, priors)
    settings = dataclasses.replace(settings, fit_prior=fit_prior)
    command = " ".join(shlex.quote(a) for a in ["downwash", *sys.argv[1:]])
    truth = truth_of(records)
    # one process unless asked: a worker re-imports the package and the study's data,
    # which costs more than a run of the seed case samples (benchmarks/RESULTS.md)
    jobs = args.jobs if args.jobs is not None else 1

    def progress(label, out) -> None:
        if not args.quiet:
            what = "took the stored run of" if out.stored else "sampled"
            print(f"{what} {label} (sampled in {out.wall_time_s:.1f} s on {out.worker})",
                  file=sys.stderr, flush=True)

    cache = _study_cache(args)
    with make_executor(jobs=jobs, scheduler=args.scheduler) as executor:
        if args.per_record:
            reference = 0
            if args.reference is not None:
                reference = next(i for i, r in enumerate(args.records)
                                 if _same_file(r, args.reference))
            result = record_sweep(dict(zip(args.records, spectra, strict=True)), model,
                                  loaded[priors[0]], settings=settings, reference=reference,
                                  executor=executor, truth=truth, command=command,
                                  on_done=progress, cache=cache)
        else:
            kwargs = {} if args.min_ess is None else {"min_ess": args.min_ess}
            result = prior_sensitivity(spectra, model, loaded, settings=settings, reference=0,
                                       executor=executor, reweight=not args.no_reweight,
                                       truth=truth, command=command, on_done=progress,
                                       cache=cache, **kwargs)
    # DIR now holds this study's stored runs (and, after an interruption, perhaps
    # the partly written files of the earlier try): they are this study's to replace
    written = write_sensitivity(result, args.out, force=args.overwrite, inputs=inputs,
                                resume=not args.overwrite, figures=args.plots)
    if args.json:
        print_json(result.to_json(written))
    else:
        _print_table(result)
        print(f"wrote {written['summary']}")
    unconverged = [lab for lab in result.labels if not result.runs[lab].converged]
    if unconverged:
        warnings.warn(f"{len(unconverged)} of {len(result.labels)} runs did not converge "
                      f"within --steps {args.steps} (exit status {EXIT_NOT_CONVERGED}): "
                      + ", ".join(result.short_labels[lab] for lab in unconverged),
                      DownwashWarning, stacklevel=2)
        return EXIT_NOT_CONVERGED
    return 0


def _resume_hint(args, argv) -> str:
    """What to type after an interrupted study: its --resume command, if a run was stored."""
    runs = Path(args.out) / RUNS_FOLDER
    if not runs.is_dir() or not any(runs.iterdir()):
        return "nothing to resume: no run had finished"
    return f"the finished runs are kept in {runs}; continue with: {resume_command(argv)}"


def _fmt(v, spec: str) -> str:
    return "-" if v is None or not math.isfinite(v) else format(v, spec)


def _print_table(result) -> None:
    short = result.short_labels
    print(f"model {result.model}; reference {result.reference}")
    for lab in result.labels:
        info = result.runs[lab]
        conv = "converged" if info.converged else "NOT converged"
        print(textwrap.fill(f"{short[lab]}: {info.path} ({conv}); {info.reason}", width=100,
                            initial_indent="  ", subsequent_indent="    "))
    rows = []
    for p in result.parameters:
        for lab in result.labels:
            s = result.stats[lab].get(p)
            if s is None:
                continue
            rows.append([p, parameter_unit(p) or "-", short[lab], s["status"],
                         *(_fmt(s[k], ".5g") for k in ("mean", "sd", "q05", "q95")),
                         _fmt(s["shift_sd"], ".2f"), _fmt(s["contraction"], ".3f")])
    print(format_table(["parameter", "unit", "run", "status", "mean", "sd", "q05", "q95",
                        "shift [ref sd]", "contraction"], rows, keep=3))


def add_sensitivity_parser(subparsers) -> None:
    """Add the ``sensitivity`` sub-command to the ``downwash`` parser."""
    s = subparsers.add_parser("sensitivity",
                              help="posterior under several priors (or over several maneuvers), "
                                   "compared; writes a folder", epilog=EXIT_STATUS_HELP)
    s.add_argument("records", nargs="+", metavar="RECORD", help=RECORD_HELP)
    add_model_option(s)
    s.add_argument("--prior", dest="priors", action="append", metavar="PRIOR",
                   help="a prior file; repeat for each prior (the first is the reference "
                        "unless --reference)")
    add_renamed_option(s, "--priors", "--prior", dest="priors", nargs="+")
    add_out_option(s, "output folder", required=True, metavar="DIR")
    s.add_argument("--reference", metavar="FILE",
                   help="the reference prior (added if not among the --prior files); with "
                        "--per-record, the reference record")
    s.add_argument("--per-record", action="store_true",
                   help="sweep: the one prior over each record on its own")
    add_aircraft_option(s)
    where = s.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=int, default=None,
                       help="local worker processes (default 1: every run in this process; "
                            "more pay only where a run takes longer than a worker's start)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="Dask scheduler address (tcp://host:8786); needs "
                            "pip install 'downwash[dask]'")
    s.add_argument("--seed", type=seed_type, default=0,
                   help="seed (default 0): every prior's run uses it; with --per-record each "
                        "record's run has its own stream from it and the record's name")
    s.add_argument("--steps", type=int, default=20000,
                   help="most sampler steps per walker of each run (default 20000)")
    s.add_argument("--walkers", type=int, default=None,
                   help="default max(32, 4 x sampled parameters)")
    s.add_argument("--check-every", type=int, default=500,
                   help="steps between convergence checks")
    s.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"),
                   help="analysis band [rad/s] (default: from the record)")
    add_outputs_option(s)
    s.add_argument("--nuisances", default="auto", choices=NUISANCE_CHOICES, help=NUISANCE_HELP)
    s.add_argument("--noise-model", default="auto", choices=NOISE_MODEL_CHOICES,
                   help="auto (default): where a prior leaves the noise white and "
                        "marginalised, the noise model chosen from the maximum-likelihood "
                        "residual; or one by name for every run")
    s.add_argument("--drop-nan", action="store_true",
                   help="drop NaN rows when the sampling stays even")
    s.add_argument("--no-reweight", action="store_true",
                   help="sample every prior anew (no importance-reweighting fast path)")
    s.add_argument("--min-ess", type=float, default=None,
                   help="least effective sample size of the importance weights for the "
                        "fast path (default 1000; also >= 10%% of the draws, Pareto k < 0.7)")
    s.add_argument("--force", action="store_true", help=FORCE_CHECKS_HELP)
    again = s.add_mutually_exclusive_group()
    add_overwrite_option(s, "the folder of an earlier sensitivity run (start over)",
                         group=again)
    again.add_argument("--resume", action="store_true",
                       help="continue an interrupted run in DIR: runs it finished are kept")
    s.add_argument("--plots", action="store_true",
                   help="also draw corner.png (overlaid posteriors) and forest.png")
    s.add_argument("--quiet", action="store_true", help="no progress lines")
    s.add_argument("--json", action="store_true", help="print the comparison as JSON")
    s.set_defaults(func=cmd_sensitivity, resume_hint=_resume_hint)
