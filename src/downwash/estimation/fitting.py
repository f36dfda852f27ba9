"""The maximum-likelihood fit: the relaxation of the noise densities around Levenberg-Marquardt.

:func:`fit` holds the noise densities, minimises the whitened residual over
the free parameters (``scipy.optimize.least_squares``, Gaussian prior rows
added for a MAP fit), re-estimates the densities from the residual and
repeats until the cost settles (the package's docstring has the theory);
without a start it fits from two starts and keeps the better, and under
``noise_model="auto"`` it refits with :func:`~downwash.estimation.choose_noise_model`'s
choice.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence

import numpy as np
from scipy import optimize

from downwash.errors import SettingsError
from downwash.estimation.gaussian_prior import penalised, prior_terms
from downwash.estimation.information import (
    collinear_parameters,
    derivative_steps,
    information_and_meat,
    prediction_jacobian,
)
from downwash.estimation.noise_choice import choose_noise_model
from downwash.estimation.result import FitResult
from downwash.estimation.starts import (
    best_fit,
    default_start,
    equation_error_start,
    range_excess,
)
from downwash.likelihood import NoiseSpec, SpectrumLikelihood
from downwash.models import ParameterMap, ShortPeriodModel
from downwash.spectra.spectrum import Spectrum

__all__ = ["fit", "second_optimum"]

log = logging.getLogger(__name__)


def fit(spectra: Spectrum | Sequence[Spectrum], model: ShortPeriodModel, *,
        fixed: Mapping[str, float] | None = None,
        ties: Mapping[str, tuple[str, float]] | None = None,
        start: Mapping[str, float] | None = None,
        noise_psd: Sequence[np.ndarray] | None = None,
        max_relaxations: int = 20, rtol: float = 1e-8,
        noise_floor: float = 1e-10,
        prior: Mapping[str, tuple[float, float]] | None = None,
        noise_model: str | NoiseSpec = "white") -> FitResult:
    """Maximum-likelihood (output-error) fit in the frequency domain.

    Parameters
    ----------
    spectra : Spectrum or sequence of Spectrum
        One or more maneuvers (joint likelihood).
    model : ShortPeriodModel
        The model to fit.
    fixed : mapping, optional
        Parameters held at given values.
    ties : mapping, optional
        ``target -> (source, factor)`` linear ties, e.g.
        ``{"Cm_q": ("CL_q", -l/c)}``.
    start : mapping, optional
        Starting values. Default: two fits, from the equation-error estimate
        and from the model's nominal values (effects at their declared
        starts), and the one with the higher (penalised) likelihood is
        returned (:func:`best_fit`): weakly identified records have more than
        one local optimum.
    noise_psd : sequence of ndarray, optional
        Known noise variances per maneuver (skips the relaxation).
    max_relaxations : int
        Maximum number of noise re-estimations.
    rtol : float
        Relative change of the cost that ends the relaxation.
    noise_floor : float
        Lower bound on each estimated noise variance, relative to the output's
        data power (keeps noise-free data well posed).
    prior : mapping, optional
        ``name -> (mean, sd)``: independent Gaussian priors on free
        parameters. The fit is then the posterior mode (MAP): ``sum ((x - m) /
        s)^2 / 2`` is added to the negative log-likelihood and the prior
        precision ``1 / s^2`` to the information, so the covariance is the
        Laplace approximation of the posterior (and the corrected covariance
        the sandwich with the prior precision in both bread and meat).
        ``loglik`` and ``cost`` stay those of the data.
    noise_model : str or NoiseSpec
        ``"white"`` (default), ``"bands"``, ``"bands-correlated"`` (a
        :class:`~downwash.likelihood.NoiseSpec` also sets the frequencies per
        band; its treatment is ignored: the fit plugs in its estimates), or
        ``"auto"``: fit white, then refit with :func:`choose_noise_model`'s
        choice. ``noise_psd`` is then per output, or per the model's levels.

    Returns
    -------
    FitResult

    Raises
    ------
    SettingsError, ModelError
        For unknown parameters or inconsistent settings.
    """
    if isinstance(spectra, Spectrum):
        spectra = [spectra]
    spectra = list(spectra)
    if not spectra:
        raise SettingsError("fit needs at least one spectrum")
    options = {"fixed": fixed, "ties": ties, "noise_psd": noise_psd,
               "max_relaxations": max_relaxations, "rtol": rtol,
               "noise_floor": noise_floor, "prior": prior}
    if isinstance(noise_model, str) and noise_model == "auto":
        return _fit_auto(spectra, model, start=start, **options)
    if start is None:
        # two starts, the equation-error estimate and the model's nominal values; the fit
        # with the higher (penalised) likelihood is the answer: weakly identified records
        # (an overdamped short period in turbulence) have more than one local optimum
        return best_fit(_fits_from(spectra, model, _starts(spectra, model),
                                   {**options, "noise_model": noise_model}), prior)
    return _fit_from(spectra, model, start, noise_model=noise_model, **options)


def second_optimum(reference: FitResult, spectra: Spectrum | Sequence[Spectrum],
                   model: ShortPeriodModel, *, held: Mapping[str, float],
                   fixed: Mapping[str, float] | None = None,
                   ties: Mapping[str, tuple[str, float]] | None = None,
                   prior: Mapping[str, tuple[float, float]] | None = None,
                   start: Mapping[str, float] | None = None) -> FitResult | None:
    """Another optimum than ``reference``: the fit with some parameters held, then released.

    Fits with ``held`` fixed (their Gaussian priors dropped), then, unless that
    optimum lies within 3 of the reference's standard errors of it in every
    parameter (the same basin: nothing else to find), fits every parameter but
    ``fixed`` from there, under the same ``prior`` and the reference's noise
    model. With the data-system nuisances held at their prior means, this is
    the physical optimum of the model without them, refitted with them free:
    where their freedom makes a narrow peak elsewhere (an aircraft without
    pitch response on a JSBSim record in turbulence), this optimum is the other
    one (:func:`~downwash.estimation.starts.laplace_log_mass` compares them).
    An optimum further outside the physical ranges than the reference
    (:func:`~downwash.estimation.starts.range_excess`: a derivative of a
    million whose flat direction is its Laplace mass) is no other answer.

    Parameters
    ----------
    reference : FitResult
        The optimum found (same model, data, ``fixed``, ``ties`` and ``prior``).
    spectra, model, fixed, ties, prior
        As :func:`fit`.
    held : mapping
        ``name -> value``: the parameters held in the first fit.
    start : mapping, optional
        The first fit's start (default: :func:`fit`'s two starts).

    Returns
    -------
    FitResult or None
        None where the held fit lies in the reference's basin, or the released
        fit further outside the physical ranges than the reference.
    """
    fixed = dict(fixed or {})
    noise_model = reference.noise_spec
    first_prior = {k: v for k, v in (prior or {}).items() if k not in held} or None
    first = fit(spectra, model, fixed={**fixed, **held}, ties=ties, prior=first_prior,
                noise_model=noise_model,
                start=None if start is None else {k: v for k, v in start.items()
                                                  if k not in held})
    table = reference.estimate_table()
    if all(abs(first.values[n] - table[n][0]) <= 3.0 * table[n][1] for n in first.free):
        return None
    begin = {n: v for n, v in first.values.items() if n in first.free}
    other = fit(spectra, model, fixed=fixed, ties=ties, prior=prior, noise_model=noise_model,
                start=begin)
    return None if range_excess(other) > range_excess(reference) else other


def _fit_from(spectra: list[Spectrum], model: ShortPeriodModel, start: Mapping[str, float], *,
              fixed: Mapping[str, float] | None, ties: Mapping[str, tuple[str, float]] | None,
              noise_psd: Sequence[np.ndarray] | None, max_relaxations: int, rtol: float,
              noise_floor: float, prior: Mapping[str, tuple[float, float]] | None,
              noise_model: str | NoiseSpec) -> FitResult:
    """One fit from one start (:func:`fit`'s arguments): the relaxation, then the bounds."""
    spec = NoiseSpec.of(noise_model).known()
    pmap = ParameterMap(model.parameter_names, dict(fixed or {}), dict(ties or {}))
    if not pmap.free:
        raise SettingsError("every parameter is fixed or tied: nothing to estimate")
    start_values = dict(default_start(model))
    unknown = set(start) - set(model.parameter_names)
    if unknown:
        raise SettingsError(f"start values for unknown parameter(s) {sorted(unknown)}")
    start_values.update(start)
    start_values.update(pmap.fixed)
    x = pmap.reduce(np.array([start_values[n] for n in model.parameter_names]))
    power = [np.mean(np.abs(s.outputs) ** 2, axis=-1) for s in spectra]
    if noise_psd is None:
        psd = [1e-2 * p for p in power]
    else:
        # a correlated model's levels are Hermitian covariances: complex, kept so
        psd = [np.asarray(p, dtype=complex if np.iscomplexobj(p) else float)
               for p in noise_psd]
    liks = [SpectrumLikelihood.for_outputs(s, model, **spec.options(), noise_psd=p)
            for s, p in zip(spectra, psd, strict=True)]
    if noise_psd is None:
        # the first minimisation weighs the outputs by the start's own residual, as an
        # output-error fit estimates R at its start: with a fixed 1 % of each output's
        # power instead, a start at a good optimum could be left for a far worse one (a
        # JSBSim c310 record in turbulence, nuisances free: derivatives of 1e6)
        start_theta = pmap.expand(x[None])
        liks = [lk.with_noise(lk.estimate_noise_levels(start_theta, noise_floor * p))
                for lk, p in zip(liks, power, strict=True)]
    problem = _WhitenedResiduals(liks, pmap, np.maximum(np.abs(x), 1e-2))
    prior_mean, prior_precision = prior_terms(prior, pmap)
    residual_vector, jacobian = penalised(problem.vector, problem.jacobian, problem.scale,
                                          prior_mean, prior_precision)
    relax = noise_psd is None
    x, result, iterations = _relax(problem, residual_vector, jacobian, x, power,
                                   max_relaxations, rtol, noise_floor, relax)
    return _fit_result(spectra, model, problem, x, prior_precision, spec, result, iterations)


_FD_STEP = float(np.sqrt(np.finfo(float).eps))
"""Relative forward-difference step of the fit's Jacobian (MINPACK's default)."""


class _WhitenedResiduals:
    """The least-squares problem: whitened residuals of scaled free parameters, and the Jacobian.

    ``liks`` is replaced as the relaxation re-estimates the noise densities;
    the residuals always read the current ones. The vector and the Jacobian
    of the last point asked are kept until then: ``least_squares`` evaluates
    both at its start and MINPACK again at the same point.
    """

    def __init__(self, liks: list[SpectrumLikelihood], pmap: ParameterMap, scale: np.ndarray):
        self.pmap, self.scale = pmap, scale
        self.liks = liks

    @property
    def liks(self) -> list[SpectrumLikelihood]:
        """The maneuvers' likelihoods with the current noise densities."""
        return self._liks

    @liks.setter
    def liks(self, liks: list[SpectrumLikelihood]) -> None:
        self._liks = liks
        self._last: dict[str, tuple[bytes, np.ndarray]] = {}

    def _memo(self, kind: str, z: np.ndarray, compute) -> np.ndarray:
        key = np.asarray(z, dtype=float).tobytes()
        hit = self._last.get(kind)
        if hit is None or hit[0] != key:
            hit = self._last[kind] = (key, compute(z))
        return hit[1].copy()

    def rows(self, z_batch: np.ndarray) -> np.ndarray:
        """Whitened residual vectors ``(B, M)`` of scaled parameter rows ``(B, n)``."""
        full = self.pmap.expand(z_batch * self.scale)
        parts = []
        for lk in self.liks:
            r = lk.noise_model.whiten(lk.safe_residuals(full))
            parts.append(r.real.reshape(r.shape[0], -1))
            parts.append(r.imag.reshape(r.shape[0], -1))
        out = np.concatenate(parts, axis=1)
        out[~np.all(np.isfinite(out), axis=1)] = 1e10
        return out

    def vector(self, z: np.ndarray) -> np.ndarray:
        """The residual vector of one scaled parameter row."""
        return self._memo("vector", z, lambda z: self.rows(z[None])[0])

    def jacobian(self, z: np.ndarray) -> np.ndarray:
        """Forward differences as MINPACK's own, all n + 1 points in one batched call."""
        return self._memo("jacobian", z, self._differences)

    def _differences(self, z: np.ndarray) -> np.ndarray:
        h = _FD_STEP * np.maximum(np.abs(z), 1.0)
        rows = self.rows(np.vstack([z[None], z[None] + np.diag(h)]))
        return ((rows[1:] - rows[0]) / h[:, None]).T


_TIGHT = 1e-12
"""The last minimisation's ``ftol`` and ``xtol`` (and every one's ``gtol``)."""
_LOOSE = 1e-4
"""The loosest ``ftol`` and ``xtol`` of a minimisation while the noise densities still move."""


def _relax(problem: _WhitenedResiduals, residual_vector, jacobian, x: np.ndarray,
           power: list[np.ndarray], max_relaxations: int, rtol: float, noise_floor: float,
           relax: bool):
    """Minimise with the noise densities held, re-estimate them, repeat until the cost settles.

    While the densities move, each minimisation stops at a tolerance a tenth
    of the cost's last relative change (at most ``_LOOSE``): an exact optimum
    for densities about to change is work thrown away. Once the cost has
    settled, one minimisation at ``_TIGHT`` ends it, so the optimum is the
    one of full tolerance (estimates within 3e-3 of their se of minimising
    to ``_TIGHT`` every time, on the flight and JSBSim records measured).

    Returns the free parameters, the last ``least_squares`` result and the
    number of relaxations; ``problem.liks`` ends with the final densities.
    """
    scale, pmap = problem.scale, problem.pmap
    cost_prev = np.inf
    result = None
    iterations = 0
    tol = _LOOSE if relax else _TIGHT
    for iterations in range(1, max_relaxations + 1):  # noqa: B007
        result = optimize.least_squares(residual_vector, x / scale, jac=jacobian, method="lm",
                                        xtol=tol, ftol=tol, gtol=_TIGHT, max_nfev=4000)
        x = result.x * scale
        full = pmap.expand(x[None])
        if not relax:
            break
        liks = problem.liks
        new_psd = [lk.estimate_noise_levels(full, noise_floor * p)
                   for lk, p in zip(liks, power, strict=True)]
        cost = sum(lk.noise_model.log_det_cost(p) for lk, p in zip(liks, new_psd, strict=True))
        problem.liks = [lk.with_noise(p) for lk, p in zip(liks, new_psd, strict=True)]
        change = abs(cost - cost_prev) / max(1.0, abs(cost))
        if change <= rtol and tol == _TIGHT:
            break
        tol = _TIGHT if change <= rtol else float(np.clip(0.1 * change, _TIGHT, _LOOSE))
        cost_prev = cost
    return x, result, iterations


def _fit_result(spectra: list[Spectrum], model: ShortPeriodModel, problem: _WhitenedResiduals,
                x: np.ndarray, prior_precision: np.ndarray, spec: NoiseSpec, result,
                iterations: int) -> FitResult:
    """The fit at its optimum ``x``: Cramér-Rao and sandwich covariances, cost, likelihood."""
    pmap, liks = problem.pmap, problem.liks
    theta = pmap.expand(x[None])[0]
    jacs = prediction_jacobian(liks, pmap, x, derivative_steps(x))
    fisher, meat = information_and_meat(liks, jacs, theta, prior_precision)
    # a Gaussian prior adds its precision to the information, in bread and meat alike
    fisher = fisher + np.diag(prior_precision)
    meat = meat + np.diag(prior_precision)
    collinear = collinear_parameters(fisher, pmap.free)
    try:
        cov = np.linalg.inv(fisher)
    except np.linalg.LinAlgError:
        cov = np.linalg.pinv(fisher)
    se = np.sqrt(np.clip(np.diag(cov), 0, None))
    cov_corrected = cov @ meat @ cov
    cov_corrected = 0.5 * (cov_corrected + cov_corrected.T)
    if collinear:
        log.warning("the Fisher information is singular: %s are not separately identifiable "
                    "from these data; their standard errors are not meaningful",
                    ", ".join(collinear))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    # a singular information (``collinear``) leaves rounding noise of any size here
    corr = np.clip(np.nan_to_num(corr), -1.0, 1.0)
    np.fill_diagonal(corr, 1.0)
    cost, loglik = _cost_and_loglik(liks, theta)
    lo = min(s.omega[0] for s in spectra)
    hi = max(s.omega[-1] for s in spectra)
    return FitResult(model=model, parameter_map=pmap, theta=theta, free=pmap.free,
                     estimates=x, standard_errors=se, covariance=cov, correlation=corr,
                     noise_psd=[lk.noise_psd.copy() for lk in liks], loglik=loglik, cost=cost,
                     n_frequencies=sum(s.n_freq for s in spectra), band_rad_s=(lo, hi),
                     likelihoods=liks, n_iterations=iterations,
                     success=bool(result.success), message=str(result.message),
                     collinear=collinear, covariance_corrected=cov_corrected,
                     standard_errors_corrected=np.sqrt(np.clip(np.diag(cov_corrected), 0,
                                                               None)),
                     noise_model=spec.model,
                     noise_levels=[np.array(lk.noise_levels) for lk in liks],
                     prior_precision=(np.array(prior_precision, dtype=float)
                                      if np.any(prior_precision > 0) else None))


def _cost_and_loglik(liks: Sequence[SpectrumLikelihood], theta: np.ndarray
                     ) -> tuple[float, float]:
    """Morelli's cost ``sum |v|^2 / S / 2`` (whitened for coloured noise) and the log-likelihood."""
    cost = 0.0
    for lk in liks:
        w = lk.noise_model.whiten(lk.residuals(theta[None])[0])
        cost += 0.5 * float(np.sum(w.real**2 + w.imag**2))
    loglik = float(sum(lk.log_likelihood(theta[None])[0] for lk in liks))
    return cost, loglik


def _fit_auto(spectra: list[Spectrum], model: ShortPeriodModel, **options) -> FitResult:
    """Fit white, choose the noise model from its residual, refit with it.

    A start the caller gives is where the white fit begins. The refit starts
    from the white optimum and from the starts of :func:`fit` (the
    equation-error estimate, the nominal values), whether or not a start was
    given; the best is kept (:func:`best_fit`: the white optimum's unless
    another is better). Under coloured noise a weakly identified record can
    have its best optimum outside the white optimum's basin (measured on a
    JSBSim doublet in moderate turbulence: log-likelihood 296.2 from the white
    optimum, 308.8 from the equation-error start).
    """
    white = fit(spectra, model, noise_model="white", **options)
    name, reason = choose_noise_model(spectra, model, white)
    log.info("noise model %s: %s", name, reason)
    if name == "white":
        white.noise_model_reason = reason
        return white
    options = {**options, "noise_psd": None}
    options.pop("start", None)
    starts = [{n: v for n, v in white.values.items() if n in white.free},
              *_starts(spectra, model)]
    result = best_fit(_fits_from(spectra, model, starts, {**options, "noise_model": name}),
                      options.get("prior"))
    result.noise_model_reason = reason
    return result


def _starts(spectra: list[Spectrum], model: ShortPeriodModel) -> list[dict[str, float]]:
    """The starts of a fit given none: the equation-error estimate, the nominal values.

    (:func:`fit` sets fixed parameters over any start value.)
    """
    return [equation_error_start(spectra, model), {}]


def _fits_from(spectra: list[Spectrum], model: ShortPeriodModel,
               starts: Sequence[Mapping[str, float]], options: Mapping) -> list[FitResult]:
    """A fit from each start; a start after the first that fails numerically is skipped."""
    results = []
    for i, begin in enumerate(starts):
        try:
            results.append(fit(spectra, model, start=begin, **options))
        except (np.linalg.LinAlgError, FloatingPointError, ValueError):
            if i == 0:
                raise
            log.info("fit: start %d failed numerically; skipped", i + 1)
    return results
