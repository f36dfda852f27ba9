"""Where a fit starts, and which of the fits from several starts is kept.

:func:`default_start` (a typical light aircraft, effects at their declared
starts), :func:`equation_error_start` (frequency-domain equation error) and
:func:`best_fit` (the highest penalised likelihood, the first start's on a flat ridge),
:func:`laplace_log_mass` (which of two optima carries more posterior mass).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence

import numpy as np

from downwash.estimation.result import FitResult
from downwash.models import (
    BASE_DIMENSIONAL,
    BASE_NONDIMENSIONAL,
    BASE_START,
    BASE_START_DIMENSIONAL,
    ShortPeriodModel,
    plausible_range,
)
from downwash.spectra.spectrum import Spectrum

__all__ = ["SAME_OPTIMUM", "best_fit", "default_start", "equation_error_start",
           "laplace_log_mass", "outside_physical_range", "range_excess"]

log = logging.getLogger(__name__)

def default_start(model: ShortPeriodModel) -> dict[str, float]:
    """Generic starting values: a typical light aircraft, effects at their declared starts.

    The base derivatives start at :data:`downwash.models.BASE_START` (or
    :data:`~downwash.models.BASE_START_DIMENSIONAL`), each effect's parameters
    at its :attr:`~downwash.models.effects.Effect.start` (0.0 where it declares none).
    """
    start = dict(BASE_START_DIMENSIONAL if model.dimensional else BASE_START)
    for effect in model.effects:
        start.update(effect.start)
    return {n: start.get(n, 0.0) for n in model.parameter_names}


def equation_error_start(spectra: Sequence[Spectrum], model: ShortPeriodModel
                         ) -> dict[str, float]:
    """Starting values from frequency-domain equation error (linear regression).

    The pitch equation ``j w q = M_alpha alpha + M_q q + M_delta_e delta_e`` and
    the lift equation ``j w alpha - q = Z_alpha alpha + Z_q q + Z_delta_e delta_e``
    (or ``az/U`` where az is measured) are regressed on the measured spectra.
    Effects start at zero. Falls back to :func:`default_start` where a needed
    channel is missing.
    """
    start = default_start(model)
    rows_m, rows_z, ym, yz = [], [], [], []
    for s in spectra:
        if "alpha" not in s.output_names or "q" not in s.output_names:
            continue
        a = s.outputs[s.output_names.index("alpha")]
        q = s.outputs[s.output_names.index("q")]
        u = s.inputs[0]
        jw = 1j * s.omega
        reg = np.stack([a, q, u], axis=-1)
        rows_m.append(reg)
        ym.append(jw * q)
        rows_z.append(reg)
        if "az" in s.output_names:
            yz.append(s.outputs[s.output_names.index("az")] / model.flight.airspeed)
        else:
            yz.append(jw * a - q)
    if not rows_m:
        return start
    x = np.concatenate(rows_m)
    xr = np.concatenate([x.real, x.imag])

    def solve(y):
        y = np.concatenate(y)
        coef, *_ = np.linalg.lstsq(xr, np.concatenate([y.real, y.imag]), rcond=None)
        return coef

    # the dimensional derivatives over the model's own factors (ones when dimensional)
    vals = np.concatenate([solve(yz), solve(ym)]) / model.base_scale
    base = BASE_DIMENSIONAL if model.dimensional else BASE_NONDIMENSIONAL
    dims = dict(zip(base, vals, strict=True))
    if all(np.isfinite(v) for v in dims.values()):
        start.update({k: float(v) for k, v in dims.items()})
    return start


def best_fit(results: Sequence[FitResult],
             prior: Mapping[str, tuple[float, float]] | None = None) -> FitResult:
    """The fit with the highest log-likelihood (plus the Gaussian prior's log-density).

    Parameters
    ----------
    results : sequence of FitResult
        Fits of one model to the same spectra (under one noise model) from
        different starts.
    prior : mapping, optional
        ``name -> (mean, sd)`` of the fits' Gaussian priors (MAP fits are
        compared on the posterior density).

    Returns
    -------
    FitResult
        The best; the first unless another is better by more than
        :data:`SAME_OPTIMUM`.
    """
    scores = [_penalised_loglik(r, prior) for r in results]
    best = int(np.argmax(scores))
    if scores[best] <= scores[0] + SAME_OPTIMUM:
        return results[0]  # the same optimum (a flat ridge): keep the first start's
    log.info("fit: the best of %d starts (log-likelihoods %s)", len(results),
             ", ".join(f"{v:.6g}" for v in scores))
    return results[best]


def laplace_log_mass(result: FitResult,
                     prior: Mapping[str, tuple[float, float]] | None = None) -> float:
    """The log posterior mass around a (MAP) fit's optimum, in the Laplace approximation.

    ``loglik - sum(((x - m) / s)^2) / 2 + log det(2 pi C) / 2``, with ``C`` the
    fit's covariance (its information plus the Gaussian priors' precisions:
    :func:`~downwash.estimation.fit`'s ``prior``) and the priors' normalising
    constants left out (the same for every fit of one model under one prior).
    Two optima of one model compare by it: a narrow peak a few
    log-likelihood units higher can carry far less mass than a broad optimum.

    Parameters
    ----------
    result : FitResult
    prior : mapping, optional
        ``name -> (mean, sd)``: the Gaussian priors the fit was made with.

    Returns
    -------
    float
        -inf where the covariance is not positive definite or a term is not finite.
    """
    cov = np.asarray(result.covariance, dtype=float)
    sign, logdet = np.linalg.slogdet(np.pi * (cov + cov.T)) if cov.size else (1.0, 0.0)
    value = _penalised_loglik(result, prior) + 0.5 * logdet
    return float(value) if sign > 0 and np.isfinite(value) else -np.inf


def _penalised_loglik(result: FitResult,
                      prior: Mapping[str, tuple[float, float]] | None) -> float:
    """The log-likelihood plus the Gaussian priors' log-density (up to their constants).

    -inf where the log-likelihood is not finite.
    """
    if not np.isfinite(result.loglik):
        return -np.inf
    values = result.values
    penalty = sum(((values[n] - m) / sd) ** 2 for n, (m, sd) in (prior or {}).items())
    return result.loglik - 0.5 * penalty


SAME_OPTIMUM = 0.05
"""Log-likelihood difference below which :func:`best_fit` treats two fits as one optimum
(and keeps the first start's, so that a flat ridge does not move the answer along it)."""


def outside_physical_range(result: FitResult) -> list[str]:
    """The free parameters whose estimate lies outside its physical range (the names).

    :func:`downwash.models.plausible_range`: the base derivatives' wide ranges
    and the effects' Uniform default priors. An optimum out there says the
    data do not determine the parameter; its Laplace mass (a flat direction
    running off to a derivative of a million) is no reason to prefer it.
    """
    return [name for name, v, lo, hi in _ranged(result) if not lo <= v <= hi]


def range_excess(result: FitResult) -> float:
    """How far the estimates lie beyond their physical ranges: 0 where all lie inside.

    The sum over the free parameters of ``log(1 + d / w)``, ``d`` the distance
    beyond the range and ``w`` its width: a derivative of a million counts
    far more than a pitch damping 13 % past the range's end. Two optima of
    one model compare by it before their Laplace masses do.
    """
    return sum((float(np.log1p(max(lo - v, v - hi, 0.0) / (hi - lo)))
                for _, v, lo, hi in _ranged(result)), 0.0)


def _ranged(result: FitResult) -> list[tuple[str, float, float, float]]:
    """``(name, estimate, low, high)`` of each free parameter that has a physical range."""
    out = []
    for name in result.free:
        bounds = plausible_range(name)
        if bounds is not None:
            out.append((name, result.values[name], *bounds))
    return out
