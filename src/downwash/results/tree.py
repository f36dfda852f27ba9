"""Building a result: a sampler run and its posterior assembled as an arviz DataTree.

The layout is :mod:`downwash.results.schema`'s; this module only gathers the
numbers (draws, sample statistics, the pointwise log-likelihood, the spectra
and the run's facts) and hands them to it.
"""

from __future__ import annotations

import functools
import json
import sys
from collections.abc import Mapping
from importlib import metadata

import numpy as np

from downwash.results import schema

__all__ = ["build_datatree", "package_versions"]

_PACKAGES = ("downwash", "numpy", "scipy", "emcee", "arviz", "arviz-base", "arviz-stats",
             "xarray", "netCDF4", "corner", "matplotlib")


def package_versions() -> dict[str, str]:
    """Installed versions of downwash and its scientific dependencies."""
    return dict(_versions())


@functools.cache
def _versions() -> dict[str, str]:
    """The versions, read once per process (12 ms of metadata lookups each time)."""
    out = {"python": sys.version.split()[0]}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def build_datatree(run, log_posterior, *, fit=None, truth: Mapping[str, float] | None = None,
                   command: str | None = None, extra_attrs: Mapping | None = None):
    """Assemble the arviz DataTree of a sampler run.

    Parameters
    ----------
    run : SamplerRun
        Output of :func:`downwash.posterior.sampler.run_sampler`.
    log_posterior : LogPosterior
        The posterior that was sampled (likelihood and prior).
    fit : FitResult, optional
        Maximum-likelihood fit used as the start (recorded for summaries).
    truth : mapping, optional
        True parameter values (simulated data).
    command : str, optional
        Command line (default ``sys.argv``).
    extra_attrs : mapping, optional
        More attributes.

    Returns
    -------
    xarray.DataTree
    """
    prior = log_posterior.prior
    parts = list(log_posterior.likelihood.parts)
    draws = run.draws()  # (walker, draw, dim)
    posterior = {n: draws[..., i] for i, n in enumerate(run.names)}
    full, sigma = prior.split(draws.reshape(-1, draws.shape[-1]))
    full = full.reshape(draws.shape[:2] + (-1,))
    for name in prior.ties:
        posterior[name] = full[..., prior.names.index(name)]
    groups = schema.Groups()
    pointwise = None
    if parts:
        pointwise = _pointwise(log_posterior.likelihood, full, sigma, draws.shape[:2])
        for i, part in enumerate(parts):
            schema.add_maneuver(groups, i, part.spectrum, part.noise_psd)
        schema.add_coefficient_index(groups, [(len(p.output_names), p.spectrum.n_freq)
                                              for p in parts])
    schema.add_fixed(groups, prior.fixed)
    attrs = _run_attrs(run, prior, parts, command, log_posterior.counts)
    if fit is not None:
        attrs.update(schema.fit_attrs(fit))
        attrs[schema.ML_NOISE_MODEL] = str(getattr(fit, "noise_model", "white"))
    if truth is not None:
        attrs.update(schema.truth_attrs(truth))
    attrs.update(extra_attrs or {})
    return schema.assemble(posterior, _sample_stats(run), groups, attrs, pointwise)


def _sample_stats(run) -> dict[str, np.ndarray]:
    """The per-draw statistics of the stored (post-burn-in, thinned) steps, ``(chain, draw)``."""
    sl = slice(run.burn_in, None, run.thin)
    return {schema.LP: np.swapaxes(run.log_prob[sl], 0, 1),
            schema.STAT_LOG_LIKELIHOOD: np.swapaxes(run.log_likelihood[sl], 0, 1),
            schema.STAT_LOG_PRIOR: np.swapaxes(run.log_prior[sl], 0, 1),
            schema.ACCEPTED: np.swapaxes(run.accepted[sl], 0, 1).astype(np.int8)}


def _pointwise(likelihood, full: np.ndarray, sigma: np.ndarray | None,
               shape: tuple[int, int]) -> np.ndarray:
    """The pointwise log-likelihood of the draws, ``(chain, draw, coefficient)``."""
    flat = full.reshape(-1, full.shape[-1])
    sig = None if sigma is None else sigma.reshape(flat.shape[0], -1)
    pointwise = likelihood.pointwise_log_likelihood(flat, sig)
    cols = [pw.reshape(pw.shape[0], -1) for pw in pointwise]
    return np.concatenate(cols, axis=1).reshape(shape[0], shape[1], -1)


def _run_attrs(run, prior, parts, command: str | None, rejections: dict) -> dict:
    """The root attributes of a run: provenance, model, records and convergence facts."""
    model = parts[0].model if parts else None
    attrs = {
        schema.SEED: int(run.seed),
        schema.VERSIONS: json.dumps(package_versions()),
        **schema.prior_attrs(prior),
        schema.MODEL: model.name if model is not None else prior.model,
        schema.NOISE_TREATMENT: prior.noise_treatment,
        schema.NOISE_MODEL: parts[0].noise_model_name if parts else prior.noise_model,
        schema.COMMAND: command if command is not None else " ".join(sys.argv),
        schema.CONVERGED: int(run.converged),
        schema.CONVERGENCE_MESSAGE: run.message,
        schema.N_STEPS: int(run.n_steps),
        schema.N_WALKERS: int(run.n_walkers),
        schema.BURN_IN: int(run.burn_in),
        schema.THIN: int(run.thin),
        schema.TAU_FACTOR: float(run.tau_factor),
        schema.ACCEPTANCE_FRACTION: float(np.mean(run.acceptance_fraction)),
        schema.WALL_TIME: float(run.wall_time_s),
        schema.RESUMED_AT: -1 if run.resumed_at is None else int(run.resumed_at),
    }
    attrs.update(schema.json_attrs({
        schema.EFFECTS: list(model.effect_names) if model is not None else [],
        schema.OUTPUTS: list(parts[0].output_names) if parts else [],
        schema.RECORDS: [{"name": p.spectrum.name, "source": p.spectrum.source,
                          "sha256": p.spectrum.sha256, "notes": list(p.spectrum.notes)}
                         for p in parts],
        schema.TAU: dict(zip(run.names, map(float, run.tau), strict=True)),
        schema.TAU_HISTORY: [[int(n), list(map(float, t))] for n, t in run.tau_history],
        schema.REJECTIONS: dict(rejections),
        schema.SAMPLED_NAMES: list(run.names),
    }))
    if model is not None:
        attrs[schema.AIRCRAFT] = json.dumps(schema.aircraft_doc(model))
    return attrs
