"""The work items of a study: one posterior run, its fingerprint and the store of finished runs.

A :class:`PosteriorJob` is picklable plain data (spectra, model, prior,
sampler settings, no closures), so it can go to any executor;
:func:`run_job` is the function the executors run; :class:`RunCache` keeps
finished runs on disk by :func:`job_key` so that an interrupted study resumes.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import socket
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from downwash._version import __version__
from downwash.errors import RecordError, SettingsError
from downwash.likelihood import NOISE_MODELS
from downwash.models import ShortPeriodModel
from downwash.posterior.run import sample_posterior
from downwash.posterior.sampler import fingerprint
from downwash.priors import PriorSet
from downwash.results import load_result, save_result, schema
from downwash.spectra.spectrum import Spectrum

__all__ = ["JobOutput", "PosteriorJob", "RunCache", "SamplerSettings", "job_key", "run_job",
           "stream_seed", "worker_name"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SamplerSettings:
    """Sampler settings shared by every run of a study.

    Parameters
    ----------
    n_walkers : int, optional
        Walkers (default: :func:`downwash.posterior.sample_posterior`'s).
    max_steps : int
        Step limit.
    check_every : int
        Steps between convergence checks.
    tau_factor : float
        Chain length in autocorrelation times needed for convergence.
    seed : int
        Seed of every run (common random numbers across priors); also seeds
        the resampling of reweighted results.
    noise_model : str, optional
        Noise model of every run, as :func:`downwash.posterior.sample_posterior`
        takes it: None (each prior file's ``[noise] model``), ``"auto"`` (where a
        prior leaves the noise white and marginalised, the model the residual
        chooses) or a name.
    fit_prior : mapping, optional
        ``name -> (mean, sd)``: the Gaussian priors of each run's start fit
        (the data-system nuisances', :func:`downwash.posterior.sample_posterior`'s
        ``fit_prior``).

    Raises
    ------
    SettingsError
        For non-positive steps, walkers or check interval.
    """

    n_walkers: int | None = None
    max_steps: int = 20000
    check_every: int = 500
    tau_factor: float = 50.0
    seed: int = 0
    noise_model: str | None = None
    fit_prior: dict[str, tuple[float, float]] | None = None

    def __post_init__(self) -> None:
        if self.noise_model not in (None, "auto", *NOISE_MODELS):
            raise SettingsError(f"noise model {self.noise_model!r}: use 'auto' or one of "
                                f"{NOISE_MODELS}")
        if self.n_walkers is not None and int(self.n_walkers) < 2:
            raise SettingsError(f"walkers: {self.n_walkers} must be at least 2")
        if int(self.max_steps) < 1:
            raise SettingsError(f"steps: {self.max_steps} must be at least 1")
        if int(self.check_every) < 1:
            raise SettingsError(f"check_every: {self.check_every} must be at least 1")
        if not (math.isfinite(self.tau_factor) and self.tau_factor > 0):
            raise SettingsError(f"tau_factor: {self.tau_factor} must be positive")


@dataclass(frozen=True)
class PosteriorJob:
    """One independent posterior run: everything a worker needs, nothing else.

    Picklable (spectra, model and prior are plain data), so it can go to a
    process pool or a Dask worker on another machine; records are sent as
    spectra, not paths, so the workers need no access to the client's files.

    Parameters
    ----------
    label : str
        Name of the run in the study (a prior file or a record).
    spectra : tuple of Spectrum
        The maneuvers (joint likelihood).
    model : ShortPeriodModel
        The model.
    prior : PriorSet
        The prior.
    settings : SamplerSettings
        Sampler settings.
    truth : dict, optional
        True values (simulated data), recorded in the result.
    command : str, optional
        Command line recorded in the result.
    """

    label: str
    spectra: tuple[Spectrum, ...]
    model: ShortPeriodModel
    prior: PriorSet
    settings: SamplerSettings
    truth: dict[str, float] | None = None
    command: str | None = None


@dataclass
class JobOutput:
    """What :func:`run_job` returns: the result tree and where and how long it ran."""

    label: str
    tree: Any
    wall_time_s: float
    worker: str
    stored: bool = False
    """Taken from a :class:`RunCache` (sampled by an earlier, interrupted study)."""


def worker_name() -> str:
    """``host:pid`` of this process (where a run ran)."""
    return f"{socket.gethostname()}:{os.getpid()}"


def run_job(job: PosteriorJob) -> JobOutput:
    """Run one posterior (the function submitted to executors).

    The maximum-likelihood fit that starts the walkers is
    :func:`downwash.posterior.sample_posterior`'s, under the noise model the
    run uses (the prior's, or the study's ``noise_model``).

    Parameters
    ----------
    job : PosteriorJob
        The work item.

    Returns
    -------
    JobOutput
    """
    start = time.perf_counter()
    s = job.settings
    spectra = list(job.spectra)
    # the ML fit that starts the walkers is sample_posterior's own, under the noise model
    # the run uses (a white fit here gave band-noise priors white end-term weights)
    result = sample_posterior(spectra, job.model, job.prior, n_walkers=s.n_walkers,
                              max_steps=s.max_steps, seed=s.seed, check_every=s.check_every,
                              tau_factor=s.tau_factor, progress=False, truth=job.truth,
                              command=job.command, noise_model=s.noise_model,
                              fit_prior=s.fit_prior)
    tree = result.tree
    schema.mark_sensitivity_run(tree, path="sampled")
    return JobOutput(label=job.label, tree=tree, wall_time_s=time.perf_counter() - start,
                     worker=worker_name())


def stream_seed(seed: int, label: str) -> int:
    """The sampler seed of one run among several: the study's seed and the run's label.

    Runs whose answers are compared or pooled (a campaign's maneuvers, a
    maneuver sweep's records, whose consistency test pools them) need
    independent random streams: with one seed for all, their walkers start
    from the same standardised offsets and draw the same proposals, so their
    Monte Carlo errors are common and do not average out (and cancel in the
    differences a consistency test looks at). Measured on 20 simulated
    campaigns of 50 maneuvers (each run's least ESS 1000-3500): a stream per
    maneuver moved the population means of the derivatives that do not
    scatter by 0.13-0.17 of their posterior sd (sd over the campaigns;
    0.003-0.006 for Cm_alpha and Cm_q, which scatter), the common part of the
    Monte Carlo error, which no longer adds up. Derived from the label, not
    the run's position, so a run keeps its stream in any study it is part of.

    Parameters
    ----------
    seed : int
        The study's seed.
    label : str
        The run's label (a maneuver's name, a record's path).

    Returns
    -------
    int
        A seed in ``[0, 2**32)``.
    """
    state = np.random.SeedSequence([int(seed), zlib.crc32(label.encode("utf-8"))])
    return int(state.generate_state(1, dtype=np.uint32)[0])


def job_key(job: PosteriorJob) -> str:
    """A fingerprint of everything that decides a job's draws (SHA-256, hex).

    The label, model (name, parameters, outputs), the prior's text and number
    of maneuvers, the sampler settings, the truth recorded and every number of
    the spectra: equal keys mean the run would give the same result.
    """
    parts: list[Any] = [{"label": job.label, "model": job.model.name,
                         "parameters": list(job.model.parameter_names),
                         "outputs": list(job.model.outputs), "prior": job.prior.text,
                         "n_maneuvers": job.prior.n_maneuvers,
                         "settings": dataclasses.asdict(job.settings), "truth": job.truth,
                         "downwash": __version__}]
    for spec in job.spectra:
        parts += [[list(spec.output_names), spec.end_terms, float(spec.duration)],
                  spec.omega, spec.outputs, spec.inputs]
    return fingerprint(*parts)


class RunCache:
    """Finished runs of a study kept on disk, so that an interrupted study resumes.

    Each finished run is written at once (atomically) as ``<key>.nc`` in the
    folder, ``key`` being :func:`job_key`; a resumed study takes a run from
    here instead of sampling it again when its key matches. Unreadable
    entries are ignored (and sampled again).

    Parameters
    ----------
    folder : str or Path
        Where the runs are kept (created).
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)

    def _path(self, key: str) -> Path:
        return self.folder / f"{key}.nc"

    def get(self, job: PosteriorJob) -> JobOutput | None:
        """The stored output of ``job``, or None."""
        key = job_key(job)
        path = self._path(key)
        if not path.is_file():
            return None
        try:
            tree = load_result(path)
        except RecordError as exc:
            log.warning("%s: ignoring an unreadable stored run (%s)", job.label, exc)
            return None
        facts = schema.sensitivity_run_facts(tree)
        if facts["key"] != key:
            log.warning("%s: ignoring a stored run of other inputs", job.label)
            return None
        return JobOutput(label=job.label, tree=tree, wall_time_s=facts["wall_time_s"],
                         worker=facts["worker"], stored=True)

    def put(self, job: PosteriorJob, out: JobOutput) -> None:
        """Store a finished run."""
        key = job_key(job)
        schema.mark_sensitivity_run(out.tree, key=key, wall_time_s=out.wall_time_s,
                                    worker=out.worker)
        save_result(out.tree, self._path(key), force=True)
