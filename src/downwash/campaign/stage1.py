"""Stage 1: each maneuver's posterior on its own, under the prior file's ``[parameters]``.

The runs are the sensitivity stage's work items
(:class:`downwash.sensitivity.PosteriorJob`, run by
:func:`downwash.sensitivity.run_job`: the same maximum-likelihood start, noise
model and likelihood adjustment as ``downwash sample``), submitted to any
executor (:func:`downwash.sensitivity.make_executor`: this process, a local
process pool or a Dask cluster) and kept in a
:class:`downwash.sensitivity.RunCache` as each finishes, so that an
interrupted campaign resumes with the maneuvers it had not finished.
Each run marginalises its maneuver's own data-system nuisances as ``downwash
sample`` does: the model and prior carry them, the start fit gets their
Gaussian priors (``fit_prior``) and the result records them (its
``data_system_nuisances`` attribute, which ``downwash summary`` prints).
:class:`Stage1Draws` holds what stage 2 needs of each run: the draws, their
log-likelihood and the stage-1 prior density of the pooled columns.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from downwash.campaign.maneuver import Maneuver
from downwash.results import schema
from downwash.sensitivity import JobOutput, PosteriorJob, RunCache, SamplerSettings, run_job
from downwash.sensitivity.jobs import stream_seed

__all__ = ["MIN_STAGE1_ESS", "Stage1Draws", "run_stage1", "stage1_draws"]

log = logging.getLogger(__name__)

MIN_STAGE1_ESS = 400.0
"""Least bulk effective sample size of a pooled parameter's stage-1 draws.

Stage 2 proposes each maneuver's parameters from these draws: with fewer
effective draws its conditional posterior is represented by too few points
(a warning names the maneuver and parameter)."""


@dataclass
class Stage1Draws:
    """What stage 2 needs of one maneuver's stage-1 posterior.

    Attributes
    ----------
    label : str
        The maneuver.
    names : list of str
        The posterior's variables (sampled names, then tied parameters).
    values : ndarray
        ``(n_draws, len(names))``: every stored draw, chains one after another.
    log_likelihood : ndarray
        ``(n_draws,)``: the maneuver's log-likelihood of each draw.
    log_prior_pooled : ndarray
        ``(n_draws,)``: the stage-1 prior's log density of the pooled columns.
    pooled : ndarray
        ``(n_draws, n_pooled)``: the pooled parameters' columns.
    ess : dict
        Bulk effective sample size of each pooled parameter.
    converged : bool
        The stage-1 sampler's verdict.
    tree : DataTree
        The stage-1 result (a ``downwash sample`` result of this maneuver).
    wall_time_s : float
        Its sampling time.
    stored : bool
        Taken from the run cache (sampled by an interrupted campaign).
    """

    label: str
    names: list[str]
    values: np.ndarray
    log_likelihood: np.ndarray
    log_prior_pooled: np.ndarray
    pooled: np.ndarray
    ess: dict[str, float]
    converged: bool
    tree: object
    wall_time_s: float
    stored: bool

    @property
    def n_draws(self) -> int:
        """Number of stored draws."""
        return int(self.values.shape[0])

    def column(self, name: str) -> np.ndarray:
        """One variable's draws (NaN where this maneuver does not have it)."""
        if name not in self.names:
            return np.full(self.n_draws, np.nan)
        return self.values[:, self.names.index(name)]


def _job(m: Maneuver, settings: SamplerSettings, command: str | None) -> PosteriorJob:
    """The maneuver's run: its own model, prior, seed and start-fit priors of its nuisances."""
    settings = dataclasses.replace(settings, fit_prior=m.fit_prior,
                                   seed=stream_seed(settings.seed, m.label))
    return PosteriorJob(label=m.label, spectra=(m.spectrum,), model=m.model, prior=m.prior,
                        settings=settings, truth=m.truth, command=command)


def _record_nuisances(m: Maneuver, out: JobOutput) -> None:
    """Record the maneuver's data-system nuisances in its result, as ``sample`` does."""
    if m.nuisances.nuisances and schema.DATA_SYSTEM_NUISANCES not in out.tree.attrs:
        out.tree.attrs[schema.DATA_SYSTEM_NUISANCES] = json.dumps(m.nuisances.to_json())


def run_stage1(maneuvers: Sequence[Maneuver], settings: SamplerSettings, *,
               executor: cf.Executor | None = None, cache: RunCache | None = None,
               on_done: Callable[[str, JobOutput], None] | None = None,
               command: str | None = None) -> dict[str, JobOutput]:
    """Sample each maneuver's posterior alone; runs in ``cache`` are taken from it.

    Parameters
    ----------
    maneuvers : sequence of Maneuver
        The campaign.
    settings : SamplerSettings
        Walkers, step limit, seed and noise model of every run (its
        ``fit_prior`` is each maneuver's own, :attr:`Maneuver.fit_prior`).
    executor : concurrent.futures.Executor, optional
        Where the runs go (default: one after another in this process).
    cache : RunCache, optional
        Stores every finished run at once; stored runs are not sampled again.
    on_done : callable, optional
        ``on_done(label, JobOutput)`` as each run finishes (progress).
    command : str, optional
        The command line, recorded in each run.

    Returns
    -------
    dict
        Label -> :class:`downwash.sensitivity.JobOutput`, in the maneuvers' order.
    """
    jobs = [_job(m, settings, command) for m in maneuvers]
    by_label = {m.label: m for m in maneuvers}
    done: dict[str, JobOutput] = {}

    def finish(job: PosteriorJob, out: JobOutput) -> None:
        _record_nuisances(by_label[job.label], out)
        if cache is not None and not out.stored:
            cache.put(job, out)
        done[job.label] = out
        log.info("%s: %s in %.1f s", job.label, "stored" if out.stored else "sampled",
                 out.wall_time_s)
        if on_done is not None:
            on_done(job.label, out)

    todo = []
    for job in jobs:
        out = cache.get(job) if cache is not None else None
        if out is not None:
            finish(job, out)
        else:
            todo.append(job)
    if executor is None:
        for job in todo:  # one at a time: each run is stored as soon as it is done
            finish(job, run_job(job))
    else:
        pending = {executor.submit(run_job, job): job for job in todo}
        try:
            for fut in cf.as_completed(pending):
                finish(pending[fut], fut.result())
        except BaseException:
            for fut in pending:
                fut.cancel()
            raise
    return {job.label: done[job.label] for job in jobs}


def stage1_draws(maneuver: Maneuver, out: JobOutput, pooled: Sequence[str]) -> Stage1Draws:
    """The draws of a stage-1 run, with the stage-1 prior density of the pooled columns.

    Parameters
    ----------
    maneuver : Maneuver
        The maneuver (its prior is the stage-1 prior).
    out : JobOutput
        Its run.
    pooled : sequence of str
        The pooled parameters (free in the prior).
    """
    import arviz_stats as az  # effective sample sizes; loaded with the result trees

    tree = out.tree
    post = tree[schema.POSTERIOR]
    names = [str(n) for n in post.data_vars]
    values = np.column_stack([np.asarray(post[n].values, dtype=float).reshape(-1)
                              for n in names])
    loglik = np.asarray(tree[schema.SAMPLE_STATS]["log_likelihood"].values, dtype=float).reshape(-1)
    cols = [names.index(p) for p in pooled]
    phi = values[:, cols]
    lp1 = np.zeros(values.shape[0])
    for j, p in enumerate(pooled):
        lp1 += maneuver.prior.distributions[p].logpdf(phi[:, j])
    ess = {p: float(az.ess(np.asarray(post[p].values, dtype=float), method="bulk"))
           for p in pooled}
    return Stage1Draws(label=maneuver.label, names=names, values=values,
                       log_likelihood=loglik, log_prior_pooled=lp1, pooled=phi, ess=ess,
                       converged=schema.converged(tree), tree=tree,
                       wall_time_s=float(out.wall_time_s), stored=bool(out.stored))
