"""The study: the same posterior run several times and compared.

:func:`prior_sensitivity` runs the same maneuvers under several priors
(reweighting the reference draws where the likelihood is unchanged and the
importance weights allow, see :mod:`downwash.sensitivity.reweight`);
:func:`record_sweep` runs one prior over several maneuvers, one at a time.
Both submit :class:`~downwash.sensitivity.jobs.PosteriorJob` items to an
executor and return a :class:`~downwash.sensitivity.result.SensitivityResult`.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import logging
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from downwash.errors import SettingsError
from downwash.models import ShortPeriodModel
from downwash.posterior.shared import shared_work
from downwash.priors import PriorSet
from downwash.results import schema
from downwash.sensitivity.executors import InlineExecutor
from downwash.sensitivity.jobs import (
    JobOutput,
    PosteriorJob,
    RunCache,
    SamplerSettings,
    run_job,
    stream_seed,
    worker_name,
)
from downwash.sensitivity.result import RunInfo, SensitivityResult
from downwash.sensitivity.reweight import (
    DEFAULT_MAX_PARETO_K,
    DEFAULT_MIN_BOUNDARY_SD,
    DEFAULT_MIN_ESS,
    DEFAULT_MIN_ESS_FRACTION,
    Reweighting,
    importance_weights,
    reweight_blocker,
    reweighted_tree,
)
from downwash.sensitivity.stats import consistency, study_statistics, table_names
from downwash.spectra.spectrum import Spectrum

__all__ = ["prior_sensitivity", "record_sweep"]

log = logging.getLogger(__name__)


@shared_work()  # priors of one structure sample from one fit (and its sandwich test)
def prior_sensitivity(spectra: Spectrum | Sequence[Spectrum], model: ShortPeriodModel,
                      priors: Sequence[PriorSet] | Mapping[str, PriorSet], *,
                      settings: SamplerSettings | None = None, reference: int | str = 0,
                      executor: cf.Executor | None = None, reweight: bool = True,
                      min_ess: float = DEFAULT_MIN_ESS,
                      min_ess_fraction: float = DEFAULT_MIN_ESS_FRACTION,
                      max_pareto_k: float = DEFAULT_MAX_PARETO_K,
                      min_boundary_sd: float = DEFAULT_MIN_BOUNDARY_SD,
                      truth: Mapping[str, float] | None = None, command: str | None = None,
                      on_done: Callable[[str, JobOutput], None] | None = None,
                      cache: RunCache | None = None) -> SensitivityResult:
    """Posterior of the same maneuvers under several priors, compared with a reference.

    Parameters
    ----------
    spectra : Spectrum or sequence of Spectrum
        The maneuvers (one joint likelihood).
    model : ShortPeriodModel
        The model every prior is for.
    priors : sequence of PriorSet, or mapping label -> PriorSet
        The priors (labels default to their ``source``).
    settings : SamplerSettings, optional
        Sampler settings (the same seed for every prior).
    reference : int or str
        Index or label of the reference prior (default the first).
    executor : concurrent.futures.Executor, optional
        Where the runs go (default: one after another in this process); see
        :func:`make_executor`.
    reweight : bool
        Try the importance-reweighting fast path (see the module docstring).
    min_ess, min_ess_fraction, max_pareto_k, min_boundary_sd : float
        Thresholds of the fast path (see :meth:`Reweighting.verdict`).
    truth : mapping, optional
        True values (simulated data), recorded and drawn.
    command : str, optional
        Command line recorded in the results.
    on_done : callable, optional
        ``on_done(label, JobOutput)`` after each sampled run (progress).
    cache : RunCache, optional
        Keeps every finished run on disk and takes runs already there (resume
        an interrupted study).

    Returns
    -------
    SensitivityResult

    Raises
    ------
    SettingsError
        For no priors, duplicate labels, a prior for another model or bad
        thresholds.
    """
    settings = settings or SamplerSettings()
    spectra = _as_list(spectra)
    prior_by = _checked_priors(priors, model, len(spectra))
    thresholds = {"min_ess": min_ess, "min_ess_fraction": min_ess_fraction,
                  "max_pareto_k": max_pareto_k, "min_boundary_sd": min_boundary_sd}
    if not (min_ess >= 0 and 0 <= min_ess_fraction <= 1 and max_pareto_k > 0
            and min_boundary_sd >= 0):
        raise SettingsError(f"reweighting thresholds: min_ess {min_ess}, min_ess_fraction "
                            f"{min_ess_fraction}, max_pareto_k {max_pareto_k}, "
                            f"min_boundary_sd {min_boundary_sd} out of range")
    labels = list(prior_by)
    ref_label = _pick(reference, labels, "prior")
    truth = dict(truth) if truth else None

    def job(lab: str) -> PosteriorJob:
        return PosteriorJob(label=lab, spectra=spectra, model=model, prior=prior_by[lab],
                            settings=settings, truth=truth, command=command)

    blockers = {lab: (reweight_blocker(prior_by[ref_label], prior_by[lab]) if reweight
                      else "reweighting switched off")
                for lab in labels if lab != ref_label}
    if any(b is None for b in blockers.values()):
        # the reweighting's library, imported here at a shallow stack rather than deep in
        # the first reweighting: arviz_base asks lazy_loader for the absent jax and
        # numpyro, and each ask's inspect.stack() walks every frame (0.12 s of a
        # ten-prior study there)
        import arviz_stats  # noqa: F401
    first = [ref_label] + [lab for lab in labels if lab != ref_label and blockers[lab]]
    fast = _FastPath(ref_label, prior_by, [lab for lab in labels
                                           if lab != ref_label and not blockers[lab]],
                     thresholds, seed=settings.seed, command=command)
    executor = executor if executor is not None else InlineExecutor()
    done = _wait_all(executor, [job(lab) for lab in first], on_done,
                     lambda out: [job(lab) for lab in fast.on_reference(out)], cache)
    runs, trees = _sampled_runs(done, fast, blockers, ref_label)
    names = table_names([prior_by[lab] for lab in labels])
    stats = study_statistics(labels, ref_label, trees, prior_by,
                             {lab: rw.weights for lab, rw in fast.weights.items()}, names,
                             done[ref_label].tree)
    return SensitivityResult(mode="priors", labels=labels, reference=ref_label,
                             model=model.name, data=[s.source or s.name for s in spectra],
                             priors=prior_by, trees=trees, runs=runs, stats=stats,
                             parameters=names, settings=settings, weights=fast.weights,
                             truth=truth)


def _checked_priors(priors: Sequence[PriorSet] | Mapping[str, PriorSet],
                    model: ShortPeriodModel, n_maneuvers: int) -> dict[str, PriorSet]:
    """Label -> prior for the study's maneuvers; refuses none, duplicates, another model."""
    if isinstance(priors, Mapping):
        items = [(str(k), v) for k, v in priors.items()]
    else:
        items = [(p.source, p) for p in priors]
    if not items:
        raise SettingsError("no priors given: name at least one prior file")
    labels = [lab for lab, _ in items]
    dup = sorted({lab for lab in labels if labels.count(lab) > 1})
    if dup:
        raise SettingsError(f"prior(s) given twice: {', '.join(dup)}")
    items = [(lab, p.for_maneuvers(n_maneuvers)) for lab, p in items]
    for lab, p in items:
        if p.model != model.name or tuple(p.names) != tuple(model.parameter_names):
            raise SettingsError(f"{lab}: the prior is for model {p.model!r}, the study uses "
                                f"{model.name!r}")
    return dict(items)


class _FastPath:
    """Reweights the reference run to each candidate prior as soon as the reference is done.

    Candidates whose weights pass :meth:`Reweighting.verdict` get a reweighted
    tree; the others are handed back to be sampled.
    """

    def __init__(self, ref_label: str, priors: Mapping[str, PriorSet],
                 candidates: Sequence[str], thresholds: Mapping[str, float], *, seed: int,
                 command: str | None) -> None:
        self.ref_label = ref_label
        self.priors = priors
        self.candidates = list(candidates)
        self.thresholds = dict(thresholds)
        self.seed = seed
        self.command = command
        self.runs: dict[str, RunInfo] = {}
        self.trees: dict[str, Any] = {}
        self.weights: dict[str, Reweighting] = {}

    def on_reference(self, out: JobOutput) -> list[str]:
        """The candidates to sample after all (none unless ``out`` is the reference)."""
        if out.label != self.ref_label:
            return []
        return [lab for lab in self.candidates if not self._reweight(lab, out.tree)]

    def _reweight(self, lab: str, tree) -> bool:
        t0 = time.perf_counter()
        ref_prior = self.priors[self.ref_label]
        rw = importance_weights(tree, ref_prior, self.priors[lab])
        ok, why = rw.verdict(**self.thresholds)
        diag = {"ess": rw.ess, "ess_fraction": rw.ess_fraction, "pareto_k": rw.pareto_k}
        if not ok:
            self.runs[lab] = RunInfo(path="sampled", reason=why, converged=False,
                                     wall_time_s=0.0, **diag)
            return False
        self.trees[lab] = reweighted_tree(tree, ref_prior, self.priors[lab], rw,
                                          seed=self.seed, command=self.command)
        self.weights[lab] = rw
        self.runs[lab] = RunInfo(path="reweighted", reason=why,
                                 converged=schema.converged(tree),
                                 wall_time_s=time.perf_counter() - t0, worker=worker_name(),
                                 **diag)
        log.info("%s: %s", lab, why)
        return True


def _sampled_runs(done: Mapping[str, JobOutput], fast: _FastPath,
                  blockers: Mapping[str, str | None], ref_label: str
                  ) -> tuple[dict[str, RunInfo], dict[str, Any]]:
    """Run facts and trees of every run: the reweighted ones, then the sampled ones."""
    runs, trees = dict(fast.runs), dict(fast.trees)
    for lab, out in done.items():
        trees[lab] = out.tree
        info = runs.get(lab)
        reason = (info.reason if info is not None else
                  "reference" if lab == ref_label else str(blockers[lab]))
        runs[lab] = RunInfo(path="sampled", reason=reason, converged=schema.converged(out.tree),
                            wall_time_s=out.wall_time_s, worker=out.worker,
                            ess=None if info is None else info.ess,
                            ess_fraction=None if info is None else info.ess_fraction,
                            pareto_k=None if info is None else info.pareto_k)
    return runs, trees


def _pick(reference: int | str, labels: Sequence[str], what: str) -> str:
    if isinstance(reference, bool):
        raise SettingsError(f"reference: {reference!r} is neither an index nor a {what}")
    if isinstance(reference, int | np.integer):
        if not -len(labels) <= reference < len(labels):
            raise SettingsError(f"reference: index {reference} out of range for "
                                f"{len(labels)} {what}s")
        return labels[int(reference)]
    if reference not in labels:
        raise SettingsError(f"reference: {reference!r} is not one of the {what}s "
                            f"({', '.join(labels)})")
    return str(reference)


def record_sweep(spectra: Mapping[str, Spectrum | Sequence[Spectrum]], model: ShortPeriodModel,
                 prior: PriorSet, *, settings: SamplerSettings | None = None,
                 reference: int | str = 0, executor: cf.Executor | None = None,
                 truth: Mapping[str, float] | None = None, command: str | None = None,
                 on_done: Callable[[str, JobOutput], None] | None = None,
                 cache: RunCache | None = None) -> SensitivityResult:
    """The same prior and model over several maneuvers, one posterior each.

    Summarised like :func:`prior_sensitivity` (shift from a reference
    maneuver, contraction), plus the maneuvers' consistency: for each free
    parameter the inverse-variance pooled mean, the chi-square of the
    maneuvers' means about it (``dof = maneuvers - 1``) and I^2.

    Parameters
    ----------
    spectra : mapping
        Label (a record) -> its spectrum (or several, sampled jointly).
    model : ShortPeriodModel
        The model.
    prior : PriorSet
        The prior of every run.
    settings : SamplerSettings, optional
        Sampler settings; each maneuver samples with its own stream, from the
        seed and its label (:func:`~downwash.sensitivity.jobs.stream_seed`).
    reference : int or str
        Index or label of the reference maneuver.
    executor : concurrent.futures.Executor, optional
        Where the runs go (default: this process).
    truth : mapping, optional
        True values (simulated data).
    command : str, optional
        Command line recorded in the results.
    on_done : callable, optional
        ``on_done(label, JobOutput)`` after each run.
    cache : RunCache, optional
        As for :func:`prior_sensitivity`.

    Returns
    -------
    SensitivityResult
        ``mode == "records"``.

    Raises
    ------
    SettingsError
        For fewer than one maneuver or a prior for another model.
    """
    settings = settings or SamplerSettings()
    items = [(str(k), _as_list(v)) for k, v in spectra.items()]
    if not items:
        raise SettingsError("no records given")
    if prior.model != model.name or tuple(prior.names) != tuple(model.parameter_names):
        raise SettingsError(f"{prior.source}: the prior is for model {prior.model!r}, the sweep "
                            f"uses {model.name!r}")
    labels = [lab for lab, _ in items]
    ref_label = _pick(reference, labels, "record")
    truth = dict(truth) if truth else None
    prior_by = {lab: prior.for_maneuvers(len(sp)) for lab, sp in items}
    # a stream per record: the consistency test pools them (stream_seed)
    jobs = [PosteriorJob(label=lab, spectra=sp, model=model, prior=prior_by[lab],
                         settings=dataclasses.replace(settings,
                                                      seed=stream_seed(settings.seed, lab)),
                         truth=truth, command=command) for lab, sp in items]
    executor = executor if executor is not None else InlineExecutor()
    done = _wait_all(executor, jobs, on_done, cache=cache)
    trees = {lab: done[lab].tree for lab in labels}
    runs = {lab: RunInfo(path="sampled", reason="reference" if lab == ref_label else
                         "own maneuver", converged=schema.converged(done[lab].tree),
                         wall_time_s=done[lab].wall_time_s, worker=done[lab].worker)
            for lab in labels}
    names = table_names(list(prior_by.values()))
    stats = study_statistics(labels, ref_label, trees, prior_by, {}, names,
                             done[ref_label].tree)
    data = [s.source or s.name for _, sp in items for s in sp]
    return SensitivityResult(mode="records", labels=labels, reference=ref_label,
                             model=model.name, data=data, priors=prior_by, trees=trees,
                             runs=runs, stats=stats, parameters=names, settings=settings,
                             consistency=consistency(stats, names), truth=truth)


def _wait_all(executor: cf.Executor, jobs: Sequence[PosteriorJob],
              on_done: Callable[[str, JobOutput], None] | None,
              react: Callable[[JobOutput], Sequence[PosteriorJob]] | None = None,
              cache: RunCache | None = None) -> dict[str, JobOutput]:
    """Submit jobs, wait for all (and for any ``react`` submits in reply); first error raises.

    Jobs found in ``cache`` are taken from it; every job that finishes is
    stored there before the next is waited for.
    """
    pending: dict[cf.Future, PosteriorJob] = {}
    done: dict[str, JobOutput] = {}
    stored: list[JobOutput] = []
    queue: list[PosteriorJob] = []
    # an inline executor runs a job inside submit(): hand it one at a time, so that
    # each run is stored as soon as it is done
    limit = 1 if isinstance(executor, InlineExecutor) else None

    def submit(job: PosteriorJob) -> None:
        out = cache.get(job) if cache is not None else None
        if out is not None:
            stored.append(out)
        else:
            queue.append(job)

    def top_up() -> None:
        while queue and (limit is None or len(pending) < limit):
            job = queue.pop(0)
            pending[executor.submit(run_job, job)] = job

    def finish(out: JobOutput) -> None:
        done[out.label] = out
        log.info("%s: %s in %.1f s on %s", out.label,
                 "stored run, sampled" if out.stored else "sampled", out.wall_time_s,
                 out.worker)
        if on_done is not None:
            on_done(out.label, out)
        for again in (react(out) if react is not None else ()):
            submit(again)

    try:
        for job in jobs:
            submit(job)
        while queue or pending or stored:
            while stored:
                finish(stored.pop(0))
            top_up()
            if not pending:
                continue
            finished, _ = cf.wait(list(pending), return_when=cf.FIRST_COMPLETED)
            for fut in finished:
                job = pending.pop(fut)
                out = fut.result()
                if cache is not None:
                    cache.put(job, out)
                finish(out)
    except BaseException:
        for fut in pending:
            fut.cancel()
        raise
    return done


def _as_list(spectra) -> tuple[Spectrum, ...]:
    if isinstance(spectra, Spectrum):
        return (spectra,)
    spectra = tuple(spectra)
    if not spectra:
        raise SettingsError("no maneuvers given")
    return spectra
