"""The Gaussian approximation of likelihood times prior that starts the walkers.

The maximum-likelihood Gaussian ``N(ml, C)`` (its information taken apart from
the fit's own Gaussian priors) times the prior's Gaussian moments: the centre
and covariance of the start ball and of the independence move's first guide
(:func:`downwash.posterior.run.sample_posterior`), and the Laplace mass that
picks between two optima.
"""

from __future__ import annotations

import numpy as np

__all__: list[str] = []


def _prior_moments(prior) -> tuple[np.ndarray, np.ndarray]:
    """Mean and precision of each free parameter's prior (precision 0 where not finite)."""
    dists = [prior.distributions[n] for n in prior.free]
    var = np.array([d.variance for d in dists], dtype=float)
    mean = np.array([d.mean for d in dists], dtype=float)
    ok = np.isfinite(var) & (var > 0) & np.isfinite(mean)
    return np.where(ok, mean, 0.0), np.where(ok, 1.0 / np.where(ok, var, 1.0), 0.0)


def _gaussian_approximation(ml: np.ndarray, cov: np.ndarray, prior,
                            fitted: np.ndarray | None = None
                            ) -> tuple[np.ndarray, np.ndarray]:
    """Mean and covariance of the Gaussian approximation of likelihood times prior.

    With I the data's information (:func:`_data_information`: that of the ML
    covariance, less ``fitted``, the precisions of the Gaussian priors the fit
    was made with, which the prior here holds again), P and m
    the priors' precisions and means: covariance ``(I + P)^-1``, mean ``(I + P)^-1
    (I ml + P m)``. A singular Fisher matrix (collinear derivatives, e.g. Cm_q
    with Cm_alpha_dot) gives huge variances along the collinear direction; a
    start ball that wide puts most walkers where the model is unstable, and the
    ML point along that ridge is arbitrary (walkers started there would have to
    travel the whole ridge first). The prior bounds the direction and places
    the centre on it; where the data decide, the mean is the ML estimate up to a
    shift of the order of prior/data precision. A covariance that is empty or
    not finite is returned as it is, with the ML estimate.
    """
    mean, precision = _prior_moments(prior)
    if cov.size == 0 or not np.all(np.isfinite(cov)) or precision.size != cov.shape[0]:
        return ml, cov
    info = _data_information(cov, fitted)
    if ml.size != cov.shape[0] or not np.any(precision > 0):
        return ml, np.linalg.pinv(info + np.diag(precision), hermitian=True)
    centre, post_cov = _combined(ml, info, mean, precision)
    return (centre if np.all(np.isfinite(centre)) else ml), post_cov


def _combined(ml: np.ndarray, info: np.ndarray, mean: np.ndarray, precision: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """Mean and covariance of ``N(ml, info^-1)`` times independent Gaussian priors.

    Covariance ``(info + P)^-1`` (a pseudo-inverse: a ridge the data and the
    priors leave flat stays flat), mean ``(info + P)^-1 (info ml + P m)``.
    """
    post_cov = np.linalg.pinv(info + np.diag(precision), hermitian=True)
    return post_cov @ (info @ ml + precision * mean), post_cov


def _data_information(cov: np.ndarray, fitted: np.ndarray | None) -> np.ndarray:
    """The data's information in a fit's covariance: its information less the fit's priors.

    A fit made with Gaussian priors (the data-system nuisances' Gaussian parts,
    precisions ``fitted``) has them in its covariance; the posterior's prior
    holds them again, so they are taken out here and counted once.
    """
    info = _information(cov)
    if fitted is not None and np.size(fitted) == info.shape[0]:
        info = info - np.diag(np.asarray(fitted, dtype=float))
    return info


def _information(cov: np.ndarray) -> np.ndarray:
    """The information matrix of a covariance: ``1 / lambda`` on each positive eigenvalue.

    Not ``pinv(cov)``: its cut-off is relative to the largest eigenvalue, and the
    covariance of a singular Fisher matrix has enormous ones along the ridge, so
    ``pinv`` would discard the information of the well-determined directions.
    """
    w, v = np.linalg.eigh(0.5 * (cov + cov.T))
    inv = np.where(np.isfinite(w) & (w > 0), 1.0 / np.where(w > 0, w, 1.0), 0.0)
    return (v * inv) @ v.T
