"""The ``campaign`` sub-command: maneuvers as one hierarchical model.

``downwash campaign REC... [--model M] [--prior P] [--by NAME,...] [--out DIR] [--json]``
samples each maneuver alone (stage 1, on ``--jobs`` local processes or a Dask
``--scheduler``), then the campaign's joint posterior (stage 2,
:mod:`downwash.campaign`), and writes DIR: ``campaign.nc``, each maneuver's
separate result in ``maneuvers/``, ``forest.png``, ``corner.png``,
``report.md`` and ``campaign.json``. Each maneuver marginalises its own
data-system nuisances as ``sample`` does (``--nuisances auto``, the default;
``none`` leaves them out). Every record is read and every check made before
any sampling; an interrupted campaign continues with
``--resume``, a finished one is replaced with ``--overwrite``; ``--force``
pools what the checks refuse (other aircraft or trims, records that look
mislabelled).
"""

from __future__ import annotations

import math
import os
import shlex
import sys
from pathlib import Path

from downwash.campaign import Maneuver, condition_values, run_campaign
from downwash.campaign.gibbs import GibbsSettings
from downwash.campaign.maneuver import maneuver_prior
from downwash.campaign.report import (
    check_campaign_folder,
    data_system_words,
    markdown_report,
    stage1_cache,
    write_campaign,
)
from downwash.campaign.run import check_maneuvers
from downwash.cli.common import (
    NOISE_MODEL_CHOICES,
    NUISANCE_CHOICES,
    RECORD_HELP,
    add_aircraft_option,
    add_model_option,
    add_out_option,
    add_overwrite_option,
    aircraft_for,
    data_system_for,
    format_table,
    load_checked,
    numerical_failure,
    print_json,
    seed_type,
    setup_model,
)
from downwash.cli.sample import prior_path
from downwash.errors import SettingsError
from downwash.models import parameter_unit
from downwash.priors import default_prior_text
from downwash.priors.files import read_prior_file
from downwash.sensitivity import SamplerSettings, make_executor

__all__ = ["add_campaign_parser", "cmd_campaign"]


def _by(text: str | None) -> list[str]:
    return [t.strip() for t in (text or "").split(",") if t.strip()]


def _check_stems(paths: list[str]) -> None:
    seen: dict[str, str] = {}
    for p in paths:
        stem = Path(p).stem
        if stem in seen:
            same = Path(seen[stem]).resolve() == Path(p).resolve()
            raise SettingsError(f"records {seen[stem]} and {p}: " + (
                "the same file given twice" if same else
                f"two records named {stem!r}; the campaign names maneuvers by their file "
                "stems, rename one"))
        seen[stem] = p


def _maneuvers(args) -> list[Maneuver]:
    """Every record read, checked, set up and given its prior and nuisances, before sampling.

    Each maneuver's data-system nuisances are its own record's (``sample``'s
    builder on its kinematic check), appended to the prior file's text.
    """
    records, reports = load_checked(args.records, args.drop_nan, force=args.force)
    band = tuple(args.band) if args.band else None
    out = []
    for path, rec, rep in zip(args.records, records, reports, strict=True):
        aircraft, flight = aircraft_for([rec], args.aircraft)
        with numerical_failure(f"{path}: the drifts' fit (bias)"):
            setup = setup_model([rec], args.model, aircraft, flight, band)
        model, spectrum = setup.model, setup.spectra[0]
        nuisances = data_system_for([rec], [rep], model, aircraft, args.nuisances)
        if args.prior is None:
            text, source = default_prior_text(model), f"<default prior for {model.name}>"
        else:
            text, source = read_prior_file(prior_path(args.prior))
        asked = model.name
        model, prior, own = maneuver_prior(text, source, model, nuisances, aircraft=aircraft,
                                           outputs=setup.outputs)
        out.append(Maneuver(label=Path(path).stem, spectrum=spectrum, model=model, prior=prior,
                            conditions=condition_values(setup.records[0], spectrum),
                            truth=dict(rec.truth) if rec.truth else None, source=str(path),
                            nuisances=nuisances, data_system=own, asked_model=asked))
    return out


def cmd_campaign(args) -> int:
    """Run a campaign and write its folder."""
    by = _by(args.by)
    if args.jobs is not None and args.jobs < 1:
        raise SettingsError(f"--jobs {args.jobs}: must be at least 1")
    _check_stems(list(args.records))
    inputs = [*args.records, *([prior_path(args.prior)] if args.prior else [])]
    check_campaign_folder(args.out, force=args.overwrite, inputs=inputs, resume=args.resume)
    maneuvers = _maneuvers(args)
    check_maneuvers(maneuvers, by, force=args.force)   # refusals before any sampling
    sampler = SamplerSettings(n_walkers=args.walkers, max_steps=args.steps,
                              check_every=args.check_every, seed=args.seed,
                              noise_model=args.noise_model)
    if args.chains < 2 or args.iterations < 1:
        raise SettingsError(f"--chains {args.chains} --iterations {args.iterations}: need at "
                            "least 2 chains (for R-hat) and 1 sweep")
    gibbs = GibbsSettings(chains=args.chains, iterations=args.iterations,
                          max_iterations=8 * args.iterations, seed=args.seed)
    command = " ".join(shlex.quote(a) for a in ["downwash", *sys.argv[1:]])
    jobs = args.jobs if args.jobs is not None else max(1, min(len(maneuvers),
                                                              os.cpu_count() or 1))

    def progress(label, out) -> None:
        if not args.quiet:
            what = "took the stored run of" if out.stored else "sampled"
            print(f"stage 1: {what} {label} ({out.wall_time_s:.1f} s on {out.worker})",
                  file=sys.stderr, flush=True)

    cache = stage1_cache(args.out, fresh=args.overwrite)
    with numerical_failure("the campaign"), make_executor(jobs=jobs,
                                                          scheduler=args.scheduler) as ex:
        result = run_campaign(maneuvers, by=by, sampler=sampler, gibbs=gibbs,
                              executor=None if jobs == 1 and args.scheduler is None else ex,
                              cache=cache, force=args.force, command=command,
                              on_done=progress)
    if not args.quiet:
        print(f"stage 2: {result.run.message} ({result.run.wall_time_s:.1f} s)",
              file=sys.stderr)
    files = write_campaign(result, args.out, force=args.overwrite, inputs=inputs,
                           resume=not args.overwrite)
    if args.json:
        print_json({**result.summary, "files": files})
        return 0
    _print(result.summary)
    print(f"wrote {args.out}: campaign.nc, report.md, forest.png, corner.png, campaign.json")
    return 0


def _fmt(pair) -> str:
    v, s = pair
    return f"{v:.5g} +- {s:.2g}" if math.isfinite(v) else "-"


def _print(s: dict) -> None:
    """The population table, the trends, the scatter verdicts."""
    rows = []
    for p, pop in s["population"].items():
        lo, hi = s["predictive"][p]
        t = s["scatter"][p]
        verdict = ("-" if t["p_value"] is None else
                   f"{'SCATTERS' if t['scatters'] else 'agrees'} (p {t['p_value']:.2g})")
        rows.append([p, parameter_unit(p) or "-", _fmt(pop["mean"]), _fmt(pop["between_sd"]),
                     f"{lo:.5g} .. {hi:.5g}", verdict])
    print(f"campaign of {len(s['maneuvers'])} maneuvers, model {s['model']}")
    print(format_table(["parameter", "unit", "population mean", "between-maneuver sd",
                        "new maneuver 90 %", "scatter test"], rows, keep=2))
    for p, trends in s.get("trend", {}).items():
        print(f"trend of {p}: " + ", ".join(f"{_fmt(v)} per {k}" for k, v in trends.items()))
    for label, ds in s.get("data_system", {}).items():
        print("data system " + data_system_words(label, ds, s["separate"][label]))
    report = markdown_report(s)
    words = report.split("## In words", 1)[1].split("## Population", 1)[0].strip()
    print(words.splitlines()[0])


def add_campaign_parser(subparsers) -> None:
    """Add the ``campaign`` sub-command to the ``downwash`` parser."""
    c = subparsers.add_parser("campaign", help="maneuvers as one hierarchical model: partial "
                              "pooling, between-maneuver scatter, trends; writes a folder")
    c.add_argument("records", nargs="+", metavar="RECORD", help=RECORD_HELP)
    add_model_option(c)
    c.add_argument("--prior", help="prior file (its [population.<P>] tables: the between-"
                   "maneuver priors) or a shipped prior's name; default: broad priors")
    c.add_argument("--by", metavar="NAME,...",
                   help="flight-condition variables the population mean is linear in: "
                        "airspeed, alpha_trim, mach, mass, density, dynamic_pressure")
    add_out_option(c, "output folder (default campaign)", metavar="DIR", default="campaign")
    add_aircraft_option(c)
    c.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"),
                   help="analysis band [rad/s] (default: each record's own)")
    c.add_argument("--noise-model", default="auto", choices=NOISE_MODEL_CHOICES,
                   help="noise model of each maneuver (default auto: chosen from its own "
                        "residual, as sample does)")
    c.add_argument("--nuisances", default="auto", choices=NUISANCE_CHOICES,
                   help="auto (default): marginalise each maneuver's own data-system timing "
                        "and sensor positions where its record does not declare them exact, "
                        "as sample does (not pooled); none: the model as given")
    where = c.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=int, default=None,
                       help="local processes for the maneuvers' own posteriors (default: "
                            "one per maneuver, up to the CPUs; 1 runs in this process)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="Dask scheduler address (tcp://host:8786); needs "
                            "pip install 'downwash[dask]'")
    c.add_argument("--walkers", type=int, default=None,
                   help="walkers of each maneuver's posterior (default as sample)")
    c.add_argument("--steps", type=int, default=20000, help="step limit of each (default 20000)")
    c.add_argument("--check-every", type=int, default=500,
                   help="steps between convergence checks")
    c.add_argument("--chains", type=int, default=4,
                   help="chains of the population sampler (default 4)")
    c.add_argument("--iterations", type=int, default=1000,
                   help="sweeps per chain of the population sampler, doubled until converged "
                        "up to 8 x (default 1000)")
    c.add_argument("--seed", type=seed_type, default=0,
                   help="seed (default 0): stage 2's, and with each maneuver's name the "
                        "stream of its stage-1 run")
    c.add_argument("--drop-nan", action="store_true",
                   help="drop NaN rows when the sampling stays even")
    c.add_argument("--force", action="store_true",
                   help="pool maneuvers of other aircraft or trims anyway; read records "
                        "that look mislabelled")
    again = c.add_mutually_exclusive_group()
    add_overwrite_option(c, "an earlier campaign folder (its stored stage-1 runs too)",
                         group=again)
    again.add_argument("--resume", action="store_true",
                       help="continue an interrupted campaign in DIR")
    c.add_argument("--quiet", action="store_true", help="no progress lines")
    c.add_argument("--json", action="store_true", help="print the campaign as JSON")
    c.set_defaults(func=cmd_campaign)
