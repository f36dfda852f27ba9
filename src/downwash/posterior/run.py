"""From spectra and a prior file to a sampled posterior: the whole Bayesian step.

:func:`sample_posterior` fits the model by maximum likelihood (the start point
and the Cramér-Rao comparison), builds the joint Whittle likelihood of all
maneuvers, starts the walkers in a small ball around the estimate, runs emcee
with independence proposals from the estimate's Gaussian mixed with
differential evolution (:mod:`~downwash.posterior.moves`) to convergence
(with a checkpoint, resumable) and returns the DataTree. Where the noise
model describes the residual only roughly (the fit's noise-robust standard
errors well above its Cramér-Rao bounds), the likelihood is curvature-adjusted
to the sandwich first (:mod:`downwash.likelihood.adjusted`).
"""

from __future__ import annotations

import dataclasses
import logging
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from downwash.errors import SettingsError
from downwash.estimation import FitResult, fit, second_optimum
from downwash.estimation.sandwich_test import ROBUST_LEVEL, SandwichTest
from downwash.estimation.starts import SAME_OPTIMUM
from downwash.likelihood import JointLikelihood, SpectrumLikelihood
from downwash.likelihood.adjusted import CurvatureAdjustedLikelihood, curvature_matrix
from downwash.models import ShortPeriodModel
from downwash.posterior.gaussian import (
    _combined,
    _data_information,
    _gaussian_approximation,
    _prior_moments,
)
from downwash.posterior.guide import Guide, importance_pilot
from downwash.posterior.logpost import LogPosterior, initial_ball
from downwash.posterior.sampler import SamplerRun, fingerprint, run_sampler
from downwash.posterior.shared import fit_once, sandwich_once
from downwash.priors import PriorSet
from downwash.records import DownwashWarning
from downwash.spectra.spectrum import Spectrum

__all__ = ["ROBUST_CHOICES", "ROBUST_LEVEL", "PosteriorRun", "build_log_posterior",
           "check_start", "maximum_a_posteriori", "sample_posterior", "support_violations"]

log = logging.getLogger(__name__)


@dataclass
class PosteriorRun:
    """Everything :func:`sample_posterior` produced."""

    tree: object
    fit: FitResult
    log_posterior: LogPosterior
    run: SamplerRun


def build_log_posterior(spectra: Sequence[Spectrum], model: ShortPeriodModel, prior: PriorSet,
                        fit_result: FitResult) -> LogPosterior:
    """The log-posterior of several maneuvers under a prior.

    The noise model is the prior file's (``[noise] model``); the end-term
    profiling weights of each maneuver are its maximum-likelihood noise
    estimates: per band where the fit used the same noise model, else per output.
    """
    prior = prior.for_maneuvers(len(spectra))
    spec = prior.noise_spec
    same = fit_result.noise_levels is not None and fit_result.noise_model == spec.model
    levels = fit_result.noise_levels if same else fit_result.noise_psd
    parts = [SpectrumLikelihood.for_outputs(s, model, **spec.options(), noise_psd=psd)
             for s, psd in zip(spectra, levels, strict=True)]
    joint = JointLikelihood(parts)
    if prior.noise_treatment == "sampled" and tuple(prior.noise_names) != joint.noise_names:
        raise SettingsError(f"{prior.source}: noise is sampled; the prior names "
                            f"{list(prior.noise_names)} but the data's outputs need "
                            f"{list(joint.noise_names)}")
    return LogPosterior(joint, prior)


def sample_posterior(spectra: Spectrum | Sequence[Spectrum], model: ShortPeriodModel,
                     prior: PriorSet, *,
                     n_walkers: int | None = None, max_steps: int = 20000, seed: int = 0,
                     check_every: int = 500, tau_factor: float = 50.0,
                     checkpoint: str | Path | None = None, resume: bool = False,
                     progress: bool = False, truth: Mapping[str, float] | None = None,
                     command: str | None = None, fit_result: FitResult | None = None,
                     noise_model: str | None = None, robust: str = "auto",
                     fit_prior: Mapping[str, tuple[float, float]] | None = None
                     ) -> PosteriorRun:
    """Sample the posterior of a model given maneuvers and a prior.

    Parameters
    ----------
    spectra : Spectrum or sequence of Spectrum
        The maneuvers (joint likelihood).
    model : ShortPeriodModel
        The model; its parameters must be those the prior covers.
    prior : PriorSet
        Loaded with :func:`downwash.priors.load_prior` for this model.
    n_walkers : int, optional
        Default: the larger of 32 and 4 x the sampled dimension (even).
    max_steps : int
        Step limit.
    seed : int
        Seeds the start ball and emcee (same seed, same chain).
    check_every : int
        Steps between convergence checks and checkpoint blocks.
    tau_factor : float
        Chain length in autocorrelation times needed for convergence.
    checkpoint : path, optional
        HDF5 checkpoint.
    resume : bool
        Continue from the checkpoint.
    progress : bool
        Progress bar.
    truth : mapping, optional
        Known true values (simulated data), recorded for plots.
    command : str, optional
        Command line to record.
    fit_result : FitResult, optional
        A maximum-likelihood fit to start from (default: fitted here with the
        prior's fixed parameters and ties).
    noise_model : str, optional
        None (default): the prior file's ``[noise] model``. ``"auto"``: where the
        prior leaves the noise at its default (white, marginalised), the noise
        model :func:`downwash.estimation.choose_noise_model` picks from the
        maximum-likelihood residual (white, bands or bands-correlated); a prior
        that names a band model or samples the noise keeps its own. A name
        (``"white"``, ``"bands"``, ``"bands-correlated"``) replaces the prior's
        model where its treatment allows.
    robust : {"auto", "on", "off"}
        Curvature-adjust the likelihood to the noise-robust sandwich
        (:mod:`downwash.likelihood.adjusted`): ``"auto"`` (default) where the
        sandwich test rejects the noise model at level :data:`ROBUST_LEVEL`
        (:func:`~downwash.estimation.sandwich_test.sandwich_test`: the largest
        noise-robust-to-Cramér-Rao standard-error ratio of the free parameters
        off a ridge, calibrated by simulation under the noise model on this
        record); ``"on"`` always; ``"off"`` never. The result's attrs say which
        (``likelihood_adjustment``, ``robust_ratio``, ``robust_p_value``).
    fit_prior : mapping, optional
        ``name -> (mean, sd)``: Gaussian priors the fit made here uses (a MAP:
        the data-system nuisances' Gaussian parts,
        :meth:`downwash.priors.nuisances.DataSystemNuisances.gaussian`), for
        parameters the likelihood alone does not pin down (an accelerometer's
        position trades with the derivatives). Their coordinates of the start
        point are moved into the prior's support where the fit ends outside it.

    Returns
    -------
    PosteriorRun
    """
    from downwash.results import build_datatree, schema  # arviz and xarray: only here

    if robust not in ROBUST_CHOICES:
        raise SettingsError(f"robust {robust!r}: use one of {', '.join(ROBUST_CHOICES)}")
    spectra, prior, fit_result = _prepared(spectra, model, prior, fit_result, noise_model,
                                           fit_prior)
    post, test, matrix, ml_cov = _adjusted(build_log_posterior(spectra, model, prior,
                                                                fit_result),
                                            prior, fit_result, robust)
    if n_walkers is None:
        n_walkers = max(32, 2 * ((4 * len(prior.sampled_names) + 1) // 2))
    rng = np.random.default_rng(seed)
    refit = _constrained_refit(spectra, model, prior, fit_result, fit_prior)
    guide = _guide(post, *_start_point(post, fit_result, ml_cov, tuple(fit_prior or ()),
                                       refit=refit), rng)
    start_walkers = initial_ball(guide.mean, guide.covariance, n_walkers, prior, rng)
    fp = _fingerprint(spectra, model, prior, seed, n_walkers, check_every, tau_factor,
                      start_walkers, matrix, guide)
    run = run_sampler(post, start_walkers, names=post.names, seed=seed,
                      blob_names=post.blob_names, max_steps=max_steps,
                      check_every=check_every, tau_factor=tau_factor, checkpoint=checkpoint,
                      fingerprint=fp, resume=resume, progress=progress,
                      moves=_default_moves(guide.mean, guide.covariance))
    log.info(run.message)
    tree = build_datatree(run, post, fit=fit_result, truth=truth, command=command,
                          extra_attrs={**schema.adjustment_attrs(matrix is not None, test),
                                       **schema.guide_attrs(guide.facts())})
    return PosteriorRun(tree=tree, fit=fit_result, log_posterior=post, run=run)


def check_start(spectra: Spectrum | Sequence[Spectrum], model: ShortPeriodModel,
                prior: PriorSet, *, noise_model: str | None = None) -> list[str]:
    """Everything :func:`sample_posterior` does before its first step, without sampling.

    For a study that runs several priors: each is checked (it covers the
    model, its noise fits the data, its walkers can start) before the first
    run, so a bad one stops the study at once rather than after the others
    have sampled. The curvature adjustment's sandwich test is not made.

    Parameters
    ----------
    spectra, model, prior, noise_model
        As for :func:`sample_posterior`.

    Returns
    -------
    list of str
        The warnings the run will give about its start (the parameters whose
        maximum-likelihood estimate lies outside the prior, each with its bound).

    Raises
    ------
    SettingsError
        As :func:`sample_posterior` would before sampling.
    """
    spectra, prior, fit_result = _prepared(spectra, model, prior, None, noise_model)
    post = build_log_posterior(spectra, model, prior, fit_result)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DownwashWarning)
        _start_point(post, fit_result, np.asarray(fit_result.covariance, dtype=float),
                     refit=_constrained_refit(spectra, model, prior, fit_result, None))
    return [str(w.message) for w in caught if issubclass(w.category, DownwashWarning)]


def _prepared(spectra: Spectrum | Sequence[Spectrum], model: ShortPeriodModel,
              prior: PriorSet, fit_result: FitResult | None, noise_model: str | None,
              fit_prior: Mapping[str, tuple[float, float]] | None = None
              ) -> tuple[list[Spectrum], PriorSet, FitResult]:
    """The maneuvers as a list, the prior for them under its noise model, and the ML fit.

    Raises
    ------
    SettingsError
        If the prior does not cover the model's parameters or frees others than the fit.
    """
    spectra = [spectra] if isinstance(spectra, Spectrum) else list(spectra)
    if tuple(prior.names) != tuple(model.parameter_names):
        raise SettingsError(f"{prior.source}: covers {list(prior.names)}, model {model.name} "
                            f"has {list(model.parameter_names)}")
    given = fit_result is not None
    prior, fit_result = _with_noise_model(spectra, model, prior, fit_result, noise_model,
                                          fit_prior)
    if not given:
        fit_result = _mode_with_more_mass(spectra, model, prior, fit_result, fit_prior)
    if fit_result.free != prior.free:
        raise SettingsError("the maximum-likelihood fit and the prior free different parameters")
    return spectra, prior.for_maneuvers(len(spectra)), fit_result


def _mode_with_more_mass(spectra: list[Spectrum], model: ShortPeriodModel, prior: PriorSet,
                         fit_result: FitResult,
                         fit_prior: Mapping[str, tuple[float, float]] | None) -> FitResult:
    """The start optimum that carries more posterior mass, where the data system makes two.

    With the data-system nuisances free (``fit_prior``: their Gaussian parts), a
    low-information record can hold a second optimum, a narrow peak higher than
    the physical one: on an independent simulator's record in moderate
    turbulence (c310, a 1 deg 3-2-1-1), an aircraft without pitch response
    (Cm_delta_e -0.006 +- 0.008, Cm_q -1.2: a resonance below the short
    period), 4.5 log-likelihood units above the optimum of the model without
    nuisances refitted with them free (Cm_delta_e -2.3 +- 3.2, the truth -2.29).
    Walkers started on the peak never leave it, and the posterior reads as
    sharp and wrong. So the fit is repeated from the optimum with the
    nuisances held at their prior means (:func:`~downwash.estimation.second_optimum`),
    and of the two the one with the larger Laplace approximation of the
    posterior mass (:func:`_laplace_log_mass`) is the start: a narrow peak
    loses to a broad optimum nearly as high. Each fit's log-likelihood has its
    own noise estimate profiled out, so the two are comparable.

    Returns ``fit_result`` where there are no nuisances, the prior samples the
    noise, or the second fit fails, finds the same optimum or one further out
    of the physical ranges (:func:`~downwash.estimation.second_optimum`).
    """
    held = [n for n in (fit_prior or {}) if n in prior.free]
    if not held or prior.noise_treatment == "sampled":
        return fit_result
    try:
        other = second_optimum(fit_result, spectra, model,
                               held={n: fit_prior[n][0] for n in held}, fixed=prior.fixed,
                               ties=prior.ties, prior=_free_gaussian(fit_prior, prior))
    except (np.linalg.LinAlgError, FloatingPointError, ValueError, SettingsError):
        return fit_result
    if other is None:
        return fit_result
    other.noise_model_reason = fit_result.noise_model_reason
    masses = [_laplace_log_mass(r, prior) for r in (fit_result, other)]
    if not masses[1] > masses[0] + SAME_OPTIMUM:
        return fit_result
    peak = ", ".join(f"{n} = {fit_result.values[n]:.3g}" for n in fit_result.free
                     if n not in held)
    warnings.warn(f"two optima with the data-system nuisances free: the walkers start from "
                  f"the one that carries more posterior mass (Laplace approximation "
                  f"{masses[1]:.1f} against {masses[0]:.1f}), not the higher, narrower peak "
                  f"(log-likelihood {fit_result.loglik:.2f} against {other.loglik:.2f}: {peak})",
                  DownwashWarning, stacklevel=4)
    return other


def _laplace_log_mass(result: FitResult, prior: PriorSet) -> float:
    """The log of a fit's posterior mass in the Laplace approximation.

    The likelihood as the Gaussian its optimum and information give,
    ``loglik - (x - ml)' I (x - ml) / 2`` (``I`` the data's information: the
    fit's, less the precision of any Gaussian prior the fit was made with, which
    the prior here holds), times the prior, integrated through the Gaussian
    approximation of their product (precision ``I + P``, ``P`` the prior's;
    mean ``mu``): ``loglik - (mu - ml)' I (mu - ml) / 2 + log prior(mu) + log
    det(2 pi Sigma) / 2``, ``Sigma = (I + P)^-1``. Exact for a Gaussian
    likelihood and Gaussian priors; where ``mu`` lies outside the prior's
    support, evaluated at the optimum itself. -inf where not finite.
    """
    ml = np.asarray(result.estimates, dtype=float)
    info = _data_information(np.asarray(result.covariance, dtype=float),
                             result.prior_precision)
    mean, precision = _prior_moments(prior)
    if precision.size != ml.size:
        return -np.inf
    mu, sigma = _combined(ml, info, mean, precision)
    shift = mu - ml
    log_prior = float(prior.log_prior(mu[None])[0])
    if not np.isfinite(log_prior):
        shift = np.zeros_like(ml)
        log_prior = float(prior.log_prior(ml[None])[0])
    sign, logdet = np.linalg.slogdet(np.pi * (sigma + sigma.T))
    value = result.loglik - 0.5 * shift @ info @ shift + log_prior + 0.5 * logdet
    return float(value) if sign > 0 and np.isfinite(value) else -np.inf


ROBUST_CHOICES = ("auto", "on", "off")
"""The values of ``sample_posterior``'s ``robust`` (and ``sample --robust``)."""

def _adjustment(fit_result: FitResult, robust: str, noise_model: str
                ) -> tuple[SandwichTest | None, np.ndarray | None]:
    """The sandwich test and the curvature matrix, if the run adjusts.

    The fit's information is the curvature of the likelihood sampled only when
    both use the same noise model: a fit under another one adjusts nothing and
    is not tested.
    """
    if fit_result.noise_model != noise_model or fit_result.covariance_corrected is None:
        return None, None
    test = sandwich_once(fit_result)
    if robust == "off" or (robust == "auto" and not test.p_value < ROBUST_LEVEL):
        return test, None
    cov = np.asarray(fit_result.covariance, dtype=float)
    robust_cov = np.asarray(fit_result.covariance_corrected, dtype=float)
    if not (np.all(np.isfinite(cov)) and np.all(np.isfinite(robust_cov))):
        return test, None
    return test, curvature_matrix(cov, robust_cov)


def _adjusted(post: LogPosterior, prior: PriorSet, fit_result: FitResult, robust: str
              ) -> tuple[LogPosterior, SandwichTest | None, np.ndarray | None, np.ndarray]:
    """The log-posterior, curvature-adjusted where the run adjusts (:func:`_adjustment`).

    Returns it, the sandwich test (None where not made), the curvature matrix (None
    when not adjusted) and the ML covariance the start ball uses (the
    sandwich's for an adjusted likelihood).
    """
    test, matrix = _adjustment(fit_result, robust, prior.noise_model)
    ml_cov = np.asarray(fit_result.covariance, dtype=float)
    if matrix is not None:
        post = LogPosterior(CurvatureAdjustedLikelihood(post.likelihood,
                                                        fit_result.parameter_map,
                                                        fit_result.estimates, matrix), prior)
        ml_cov = np.asarray(fit_result.covariance_corrected, dtype=float)
    return post, test, matrix, ml_cov


def _fingerprint(spectra: Sequence[Spectrum], model: ShortPeriodModel, prior: PriorSet,
                 seed: int, n_walkers: int, check_every: int, tau_factor: float,
                 start_walkers: np.ndarray, matrix: np.ndarray | None, guide: Guide) -> str:
    """What a checkpoint must match to be resumed: data, prior, model, settings, start, moves."""
    return fingerprint([s.sha256 or s.name for s in spectra],
                       [np.asarray(s.outputs).tobytes().hex()[:64] for s in spectra],
                       prior.text, model.name, seed, n_walkers, check_every, tau_factor,
                       start_walkers, MOVES_VERSION, prior.noise_model,
                       None if matrix is None else np.round(matrix, 12).tobytes().hex(),
                       guide.mean, guide.covariance)


def _free_gaussian(fit_prior: Mapping[str, tuple[float, float]] | None, prior: PriorSet
                   ) -> dict[str, tuple[float, float]] | None:
    """The Gaussian fit priors of the prior's free parameters (None where there are none)."""
    return {k: v for k, v in (fit_prior or {}).items() if k in prior.free} or None


def _with_noise_model(spectra: list[Spectrum], model: ShortPeriodModel, prior: PriorSet,
                      fit_result: FitResult | None, noise_model: str | None,
                      fit_prior: Mapping[str, tuple[float, float]] | None = None
                      ) -> tuple[PriorSet, FitResult]:
    """The prior with the noise model the run uses, and the ML (or MAP) fit under it."""
    adjustable = prior.noise_model == "white" and prior.noise_treatment == "marginalized"
    gaussian = _free_gaussian(fit_prior, prior)
    if noise_model == "auto" and adjustable:
        if fit_result is None or fit_result.noise_model_reason == "given":
            fit_result = fit_once(spectra, model, fixed=prior.fixed, ties=prior.ties,
                                  noise_model="auto", prior=gaussian)
        if fit_result.noise_model != prior.noise_model:
            prior = dataclasses.replace(prior, noise_model=fit_result.noise_model)
        return prior, fit_result
    if noise_model not in (None, "auto") and noise_model != prior.noise_model:
        if prior.noise_treatment != "marginalized" and noise_model != "white":
            raise SettingsError(f"{prior.source}: noise model {noise_model!r} needs the "
                                "marginalized noise treatment; the prior samples the noise")
        prior = dataclasses.replace(prior, noise_model=noise_model)
    if fit_result is None:
        fit_result = fit_once(spectra, model, fixed=prior.fixed, ties=prior.ties,
                              noise_model=prior.noise_spec, prior=gaussian)
    return prior, fit_result


MOVES_VERSION = "independence-t+de-2-pilot"
"""Identity of the default move mix (in the fingerprint: a checkpoint of another mix is refused).

2: the independence move's guide re-centred by an importance-weighted pilot
(:mod:`~downwash.posterior.guide`)."""


def _guide(post: LogPosterior, center: np.ndarray, cov: np.ndarray,
           rng: np.random.Generator) -> Guide:
    """The independence move's guide: the Gaussian approximation re-centred by the pilot.

    The pilot's evaluations are not the sampler's: the log-posterior's rejection
    counts are those of the chain alone.
    """
    counts, calls = dict(post.counts), post.n_calls
    guide = importance_pilot(post, center, cov, rng)
    post.counts.update(counts)
    post.n_calls = calls
    log.info("guide: %s (pilot importance ESS %s of %d draws per round)", guide.source,
             ", ".join(f"{e:.0f}" for e in guide.ess), guide.evaluations // max(1, len(guide.ess)))
    return guide


def _default_moves(center: np.ndarray, cov: np.ndarray) -> list:
    """The default move mix around the ML estimate (:func:`.moves.default_moves`)."""
    from downwash.posterior.moves import default_moves  # subclasses emcee's moves: emcee

    return default_moves(center, cov)


def _start_point(post: LogPosterior, fit_result: FitResult, ml_cov: np.ndarray,
                 movable: tuple[str, ...] = (), *,
                 refit: Callable[[Mapping[str, float]], np.ndarray] | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Centre and covariance of the start ball (and of the independence move's guide).

    The Gaussian approximation of likelihood times prior around the ML estimate
    (:func:`_gaussian_approximation`, ``ml_cov`` the ML covariance: the
    sandwich's for a curvature-adjusted likelihood); with sampled noise
    levels, the ML estimate and the levels' start values. Where the ML
    estimate lies outside the prior's support (a physical bound such as
    ``downwash_product >= 0`` that the data's estimate crosses), a warning
    names each parameter and its bound, and the walkers start from the
    maximum a posteriori point instead (:func:`maximum_a_posteriori`).

    ``movable``: parameters whose ML coordinate is moved into the prior's
    support where it lies outside (the data-system nuisances, bounded where
    their fit is not). ``refit``: the constrained fit
    :func:`maximum_a_posteriori` starts from where the moved ML point has a
    zero posterior (:func:`_constrained_refit`).

    Raises
    ------
    SettingsError
        If no point inside the prior support has a finite posterior.
    """
    prior = post.prior
    ml = _into_support(np.asarray(fit_result.estimates, dtype=float), prior, movable)
    moved, cov = _gaussian_approximation(ml, ml_cov, prior, fit_result.prior_precision)
    center = ml
    if prior.noise_treatment == "sampled":
        sig, n_freq = _noise_start(post.likelihood, fit_result.noise_psd)
        center = np.concatenate([center, sig])
        sig_cov = np.diag((sig / np.sqrt(2 * n_freq)) ** 2)
        cov = np.block([[cov, np.zeros((cov.shape[0], sig.size))],
                        [np.zeros((sig.size, cov.shape[0])), sig_cov]])
    outside = support_violations(prior, center)
    if outside:
        center = maximum_a_posteriori(post, center, cov, refit=refit)
        warnings.warn(f"{prior.source}: the maximum-likelihood estimate lies outside the "
                      f"prior: {'; '.join(outside)}; the walkers start from the maximum a "
                      "posteriori point instead (" + ", ".join(
                          f"{n} = {v:.4g}" for n, v in zip(prior.sampled_names, center,
                                                           strict=True)
                          if any(o.startswith(f"{n} ") for o in outside)) + ")",
                      DownwashWarning, stacklevel=3)
        return center, cov
    if prior.noise_treatment != "sampled" and np.isfinite(prior.log_prior(moved[None]))[0]:
        center = moved
    return center, cov


def _constrained_refit(spectra: Sequence[Spectrum], model: ShortPeriodModel, prior: PriorSet,
                       fit_result: FitResult,
                       fit_prior: Mapping[str, tuple[float, float]] | None
                       ) -> Callable[[Mapping[str, float]], np.ndarray]:
    """The ML fit with some free parameters held (at the prior bounds they crossed).

    Same data, model, ties, noise model and Gaussian fit prior as ``fit_result``;
    returns the free parameters in :attr:`PriorSet.free` order.
    """
    gaussian = _free_gaussian(fit_prior, prior)

    def refit(held: Mapping[str, float]) -> np.ndarray:
        res = fit(spectra, model, fixed={**prior.fixed, **held}, ties=prior.ties,
                  noise_model=fit_result.noise_spec, prior=gaussian)
        return np.array([res.values[n] for n in prior.free], dtype=float)

    return refit


def support_violations(prior: PriorSet, point: np.ndarray) -> list[str]:
    """Each sampled value outside its prior's support, with the bound it crosses.

    Parameters
    ----------
    prior : PriorSet
    point : ndarray
        Values in :attr:`PriorSet.sampled_names` order.

    Returns
    -------
    list of str
        ``"downwash_product = -0.58 below its minimum 0 (TruncatedNormal)"``,
        one per parameter outside; empty when the point is inside.
    """
    out = []
    for name, value in zip(prior.sampled_names, np.asarray(point, dtype=float), strict=True):
        dist = prior.distributions[name]
        lo, hi = dist.support
        kind = type(dist).__name__
        if not np.isfinite(value):
            out.append(f"{name} = {value} is not finite")
        elif value < lo:
            out.append(f"{name} = {value:.4g} below its minimum {lo:g} ({kind})")
        elif value > hi:
            out.append(f"{name} = {value:.4g} above its maximum {hi:g} ({kind})")
    return out


def maximum_a_posteriori(post: LogPosterior, start: np.ndarray, cov: np.ndarray, *,
                         refit: Callable[[Mapping[str, float]], np.ndarray] | None = None
                         ) -> np.ndarray:
    """The maximum of the log-posterior inside the prior's support, from a start point.

    The start is moved into the support (a hair inside a crossed bound);
    L-BFGS-B with the support as bounds and steps scaled by the covariance's
    standard deviations then climbs the log-posterior (likelihood times
    prior). The posterior's rejection counters are left as they were.

    Moving only the crossed coordinates can leave a point the posterior rules
    out: an ML estimate far along the Cm_q / Cm_alpha_dot ridge (ATTAS
    maneuver 2 under ``downwash-lag``: downwash product 18.8, Cm_q +340) with
    the product clipped to its bound is an unstable aircraft. ``refit`` then
    gives the start instead: called with the crossed parameters and the
    values they are held at (their bounds, a hair inside), it returns the
    free parameters (in :attr:`PriorSet.free` order) of the maximum-likelihood
    fit with those held, the other coordinates re-fitted to the data.

    Parameters
    ----------
    post : LogPosterior
    start : ndarray
        In :attr:`PriorSet.sampled_names` order.
    cov : ndarray
        Its covariance (the scale of the optimiser's steps).
    refit : callable, optional
        The constrained fit above; without it a zero posterior at the moved
        start is an error.

    Raises
    ------
    SettingsError
        If no finite log-posterior is found inside the support.
    """
    from scipy import optimize  # the optimiser only where a start needs it

    prior = post.prior
    bounds = np.array([prior.distributions[n].support for n in prior.sampled_names],
                      dtype=float)
    scale = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    scale = np.where(np.isfinite(scale) & (scale > 0), scale,
                     np.maximum(np.abs(start), 1.0) * 1e-2)
    margin = 1e-6 * scale
    x0 = np.clip(np.where(np.isfinite(start), start, 0.0), bounds[:, 0] + margin,
                 bounds[:, 1] - margin)
    counts, calls = dict(post.counts), post.n_calls

    def cost(z: np.ndarray) -> float:
        value = post((x0 + z * scale)[None])[0, 0]
        return float(-value) if np.isfinite(value) else 1e300

    try:
        if cost(np.zeros_like(x0)) >= 1e300 and refit is not None:
            n = prior.n_free
            crossed = {name: float(x0[i]) for i, name in enumerate(prior.free)
                       if np.isfinite(start[i]) and start[i] != x0[i]}
            refitted = np.asarray(refit(crossed), dtype=float)
            if refitted.shape == (n,) and np.all(np.isfinite(refitted)):
                x0 = x0.copy()
                x0[:n] = np.clip(refitted, bounds[:n, 0] + margin[:n], bounds[:n, 1] - margin[:n])
        if cost(np.zeros_like(x0)) >= 1e300:
            raise SettingsError(
                f"{prior.source}: the posterior is zero at the prior's bound next to the "
                "maximum-likelihood estimate" + (" and at the maximum-likelihood fit with the "
                                                  "crossed parameters held at their bounds"
                                                  if refit is not None else "")
                + "; widen the prior")
        zb = [((lo - c) / s if np.isfinite(lo) else None,
               (hi - c) / s if np.isfinite(hi) else None)
              for (lo, hi), c, s in zip(bounds, x0, scale, strict=True)]
        res = optimize.minimize(cost, np.zeros_like(x0), method="L-BFGS-B", bounds=zb)
    finally:
        post.counts.update(counts)
        post.n_calls = calls
    return x0 + res.x * scale


def _into_support(x: np.ndarray, prior: PriorSet, movable: tuple[str, ...]) -> np.ndarray:
    """``x`` (free parameters) with the ``movable`` coordinates clipped inside their priors."""
    x = x.copy()
    for name in movable:
        if name not in prior.free:
            continue
        i = prior.free.index(name)
        lo, hi = prior.distributions[name].support
        span = hi - lo if np.isfinite(hi - lo) else 1.0
        x[i] = float(np.clip(x[i], lo + 1e-6 * span, hi - 1e-6 * span))
    return x


def _noise_start(joint: JointLikelihood, noise_psd: Sequence[np.ndarray]
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Start values of the sampled noise levels from the ML noise estimates.

    Returns the levels in :attr:`JointLikelihood.noise_names` order and the
    number of coefficients behind each (for the width of the start ball).
    """
    total = np.zeros(len(joint.noise_names))
    count = np.zeros(len(joint.noise_names))
    for part, cols, psd in zip(joint.parts, joint.noise_columns, noise_psd, strict=True):
        # coefficient variance -> level: divide by the part's factor (1, or T dt)
        level = np.asarray(psd, dtype=float) / part.coefficient_variance(np.ones(len(psd)))
        np.add.at(total, cols, level * part.n_freq)
        np.add.at(count, cols, part.n_freq)
    return np.sqrt(total / count), count
