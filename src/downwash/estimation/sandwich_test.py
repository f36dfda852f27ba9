r"""Is the noise model right? The sandwich against the Cramér-Rao bounds, calibrated.

Where the noise model describes the residual, the noise-robust standard errors
of a fit (the sandwich, :func:`~downwash.estimation.cluster_robust_meat`) equal
its Cramér-Rao bounds up to sampling error; where it does not (a coloured or
correlated residual the model misses), the sandwich is wider. The ratio alone
is a poor test: the sandwich is estimated from a few dozen frequencies, so
under a right noise model the largest ratio over a fit's parameters scatters
widely, and how widely depends on the record (its median was 1.18 on the
seed aircraft's 3-2-1-1 at 37 frequencies and 1.61 on an independent
simulator's calm Cessna 172 record). A fixed cut (1.6 before) therefore
fires on some clean records and misses coloured ones.

The test here calibrates the ratio on the record itself. The statistic is
the largest ratio ``sqrt(diag(S) / diag(C))`` of sandwich ``S`` to Cramér-Rao
covariance ``C`` over the free parameters that are not on a ridge (multiple
correlation at most :data:`RIDGE_CORRELATION`: a ridge parameter's sandwich is
as poorly determined as the ridge). Its distribution under the fit's noise
model is simulated in the fit's whitened coordinates: unit complex Gaussian
noise at every independent frequency, fitted as the relaxation fits (the
parameters by linearised least squares, the noise levels re-estimated from
the draw's residual in each noise band, a cross-output covariance for a
correlated model), and each draw's statistic taken from its own Cramér-Rao
covariance, leverage and sandwich (:func:`~downwash.estimation.information.
score_operators`, :func:`~downwash.estimation.information.cluster_meats`). The
p-value is ``(1 + count) / (1 + draws)`` of the draws whose statistic reaches
the observed one, or Besag and Clifford's sequential ``h / n`` where the
simulation stops at the ``h``-th such draw (:data:`SEQUENTIAL_EXCEEDANCES`);
the draws are seeded, so the same fit gives the same p-value. Left out of the
simulation: the two profiled end states per maneuver (two real degrees of
freedom among hundreds), the model's curvature in its parameters, and the
noise-level term a coloured model's information carries.

Measured (``tests/estimation/test_sandwich_test.py``, ``benchmarks/sandwich_test.py``):
over 120 refits of records flown from one aircraft with white noise, the
statistic's quartiles and 95 % point were 1.19, 1.25, 1.32, 1.43, the
simulation's 1.15, 1.23, 1.32, 1.45 (without the levels' re-estimation 1.11,
1.20, 1.31, 1.46): its upper tail is a little wide, so the test errs towards
not adjusting.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from downwash.estimation.information import (
    cluster_meats,
    derivative_steps,
    inverse_information,
    prediction_jacobian,
    score_operators,
    stacked_columns,
)
from downwash.estimation.result import FitResult

__all__ = ["RIDGE_CORRELATION", "ROBUST_LEVEL", "SANDWICH_DRAWS", "SEQUENTIAL_EXCEEDANCES",
           "SandwichTest", "adjustment_sentence", "sandwich_test"]

RIDGE_CORRELATION = 0.99
"""Multiple correlation above which a parameter does not take part in the statistic."""

ROBUST_LEVEL = 0.01
"""Level below whose p-value ``sample --robust auto`` curvature-adjusts the likelihood.

Under a right noise model the p-value is uniform, so ``auto`` adjusts one clean
record in a hundred (the fixed ratio cut of 1.6 it replaces fired on 2 of 61
clean records of the seed aircraft, and the statistic's null median ranged
1.18-1.61 between records)."""

SANDWICH_DRAWS = 1000
"""Most simulated residuals behind the p-value (resolution 0.001)."""

SEQUENTIAL_EXCEEDANCES = 25
"""Simulated statistics reaching the observed one after which the simulation stops.

Besag and Clifford's (1991) sequential Monte Carlo p-value: the draws stop at
the ``h``-th one whose statistic reaches the observed one, at draw ``n``, and
the p-value is ``h / n`` (valid: never below the exact one in distribution);
without ``h`` such draws in :data:`SANDWICH_DRAWS` it is the full simulation's.
A p-value it stops early for is at least ``h / SANDWICH_DRAWS`` = 0.025, above
:data:`ROBUST_LEVEL`, so the decision is the full simulation's; on a record
whose statistic lies in the bulk of its null (most clean records) it stops
after the first chunk of 250 draws, a quarter of the work."""


@dataclass(frozen=True)
class SandwichTest:
    """The calibrated comparison of a fit's sandwich with its Cramér-Rao bounds.

    Attributes
    ----------
    ratios : dict
        Each free parameter's noise-robust standard error over its Cramér-Rao
        bound.
    tested : tuple of str
        The parameters the statistic is taken over (those not on a ridge).
    statistic : float
        The largest ratio over :attr:`tested` (NaN if none).
    p_value : float
        Probability of a statistic at least as large under the fit's noise
        model (NaN if nothing can be tested).
    null_quantiles : tuple of float
        The statistic's simulated 50, 95 and 99 % quantiles.
    n_draws : int
        Simulated residuals (fewer than asked where the simulation stopped early:
        :data:`SEQUENTIAL_EXCEEDANCES`).
    """

    ratios: dict[str, float]
    tested: tuple[str, ...]
    statistic: float
    p_value: float
    null_quantiles: tuple[float, float, float]
    n_draws: int


def sandwich_test(fit_result: FitResult, *, n_draws: int = SANDWICH_DRAWS,
                  seed: int = 0) -> SandwichTest:
    """Test the fit's noise model by its sandwich-to-Cramér-Rao ratio (module docstring).

    Parameters
    ----------
    fit_result : FitResult
        A maximum-likelihood fit, or a MAP fit with Gaussian priors (their
        precision, ``fit_result.prior_precision``, then joins the simulated
        fits' information and meat as it joins the fit's).
    n_draws : int
        Simulated residuals.
    seed : int
        Seeds the simulation.

    Returns
    -------
    SandwichTest
    """
    cov = np.asarray(fit_result.covariance, dtype=float)
    names = tuple(fit_result.free)
    nan = float("nan")
    robust = fit_result.covariance_corrected
    if robust is None or cov.size == 0 or not np.all(np.isfinite(cov)):
        return SandwichTest({}, (), nan, nan, (nan, nan, nan), 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratios = np.sqrt(np.diag(np.asarray(robust, dtype=float)) / np.diag(cov))
        multiple = np.sqrt(np.clip(1.0 - 1.0 / (np.diag(cov) * np.diag(np.linalg.pinv(cov))),
                                   0.0, 1.0))
    keep = (multiple <= RIDGE_CORRELATION) & np.isfinite(ratios)
    table = dict(zip(names, (float(r) for r in ratios), strict=True))
    tested = tuple(n for n, k in zip(names, keep, strict=True) if k)
    if not tested:
        return SandwichTest(table, (), nan, nan, (nan, nan, nan), 0)
    statistic = float(np.max(ratios[keep]))
    null = _null_statistics(fit_result, keep, n_draws, np.random.default_rng(seed),
                            statistic=statistic)
    reached = np.flatnonzero(null >= statistic)
    if null.size < n_draws:  # stopped at the h-th draw reaching it (SEQUENTIAL_EXCEEDANCES)
        p_value = SEQUENTIAL_EXCEEDANCES / float(reached[SEQUENTIAL_EXCEEDANCES - 1] + 1)
    else:
        p_value = float((1 + reached.size) / (1 + null.size))
    q = tuple(float(v) for v in np.quantile(null, [0.5, 0.95, 0.99]))
    return SandwichTest(table, tested, statistic, p_value, q, int(null.size))


def _null_statistics(fit_result: FitResult, keep: np.ndarray, n_draws: int,
                     rng: np.random.Generator, chunk: int = 250,
                     statistic: float | None = None) -> np.ndarray:
    """The statistic of up to ``n_draws`` records' residuals simulated under the fit's noise model.

    With ``statistic``, the chunks stop once :data:`SEQUENTIAL_EXCEEDANCES`
    draws have reached it (the draws made are returned, in order).
    """
    liks, x = fit_result.likelihoods, np.asarray(fit_result.estimates, dtype=float)
    jacs = prediction_jacobian(liks, fit_result.parameter_map, x, derivative_steps(x))
    white = [lk.noise_model.whiten(j) for j, lk in zip(jacs, liks, strict=True)]
    groups = [(lk.noise_model.band_of, lk.noise_model.correlated) for lk in liks]
    precision = (np.zeros(x.size) if fit_result.prior_precision is None
                 else np.asarray(fit_result.prior_precision, dtype=float))
    out, reached = [], 0
    for start in range(0, n_draws, chunk):
        out.append(_chunk_statistics(white, groups, keep, min(chunk, n_draws - start), rng,
                                     precision))
        if statistic is not None:
            reached += int(np.count_nonzero(out[-1] >= statistic))
            if reached >= SEQUENTIAL_EXCEEDANCES:
                break
    return np.concatenate(out)


def _chunk_statistics(white: list[np.ndarray], groups: list[tuple[np.ndarray, bool]],
                      keep: np.ndarray, n_draws: int, rng: np.random.Generator,
                      precision: np.ndarray | None = None) -> np.ndarray:
    r"""One chunk of :func:`_null_statistics`: each draw fitted as the fit itself is.

    In the fit's whitened coordinates the noise is unit complex Gaussian at
    every frequency. A draw is fitted as the relaxation does: the parameters by
    (linearised) weighted least squares, the noise levels re-estimated from its
    residual in each noise band (a level per output, or a cross-output
    covariance for a correlated model), twice; its Cramér-Rao covariance,
    leverage and sandwich are then those of its own re-estimated levels, as
    the fit's are. Without the re-estimation the simulated ratios came out
    low (median of the statistic 1.20 against 1.25 over 120 refits of
    simulated records; 1.23 with it). A MAP fit's prior ``precision`` (per
    parameter) joins each draw's information and meat, as in the fit.
    """
    prior = np.diag(np.zeros(white[0].shape[0]) if precision is None else precision)
    noise = [(rng.standard_normal((n_draws, *j.shape[1:]))
              + 1j * rng.standard_normal((n_draws, *j.shape[1:]))) * np.sqrt(0.5) for j in white]
    chol = [np.broadcast_to(np.eye(j.shape[1], dtype=complex),
                            (n_draws, band_of.max() + 1, j.shape[1], j.shape[1]))
            for j, (band_of, _) in zip(white, groups, strict=True)]
    for _ in range(3):
        cols, resid, info = _weighted_fit(white, noise, chol, groups, prior)
        chol = [c @ _band_cholesky(r, band_of, correlated)
                for c, r, (band_of, correlated) in zip(chol, resid, groups, strict=True)]
    cols, resid, info = _weighted_fit(white, noise, chol, groups, prior)
    cov = inverse_information(info)  # (D, k, k)
    meat = prior
    for xw, r in zip(cols, resid, strict=True):
        x = stacked_columns(xw)  # (D, nf, k, 2p)
        w = np.moveaxis(np.concatenate([r.real, r.imag], axis=-2), -1, -2)[:, None]
        meat = meat + cluster_meats([score_operators(x, cov)], [w])[:, 0]
    sandwich_var = np.einsum("dij,djk,dki->di", cov, meat, cov)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratios = np.sqrt(sandwich_var / np.einsum("dii->di", cov))
    return np.max(ratios[:, keep], axis=1)


def _weighted_fit(white, noise, chol, groups, prior):
    """Columns and noise re-whitened by each draw's levels, its fit's residual and information.

    ``prior``: the prior precision matrix added to the information (zero for an ML fit).
    The sums over outputs and frequencies are real matrix products of the
    stacked real and imaginary parts (``Re(a^H b) = a_r^T b_r + a_i^T b_i``).
    """
    cols, errs = [], []
    for j, e, c, (band_of, correlated) in zip(white, noise, chol, groups, strict=True):
        inv = np.linalg.inv(c)[:, band_of]  # (D, nf, p, p)
        if correlated:
            cols.append(np.einsum("dfop,kpf->dkof", inv, j, optimize=True))
            errs.append(np.einsum("dfop,dpf->dof", inv, e, optimize=True))
        else:  # the levels' factors are diagonal
            scale = np.moveaxis(np.einsum("dfoo->dfo", inv), -1, -2)  # (D, p, nf)
            cols.append(scale[:, None] * j[None])
            errs.append(scale * e)
    n_draws, k = cols[0].shape[:2]
    stacked = [np.concatenate([xw.real, xw.imag], axis=-1).reshape(n_draws, k, -1)
               for xw in cols]
    info = prior + sum(2.0 * (x @ np.swapaxes(x, -1, -2)) for x in stacked)
    score = sum(2.0 * (x @ np.concatenate([e.real, e.imag], axis=-1).reshape(n_draws, -1, 1))
                for x, e in zip(stacked, errs, strict=True))[..., 0]
    # a pseudo-inverse where needed: a parameter the record does not inform (a zero
    # column, as the alpha-dot model's on some records) leaves ``info`` singular
    step = (inverse_information(info) @ score[..., None])[..., 0]
    resid = [e - (step[:, None, :] @ xw.reshape(n_draws, k, -1)).reshape(e.shape)
             for xw, e in zip(cols, errs, strict=True)]
    return cols, resid, info


def _band_cholesky(r: np.ndarray, band_of: np.ndarray, correlated: bool) -> np.ndarray:
    """Cholesky factor of each draw's re-estimated noise covariance per band, ``(D, K, p, p)``."""
    outer = r[:, :, None, :] * r[:, None, :, :].conj()  # (D, p, p, nf)
    n_bands = band_of.max() + 1
    counts = np.bincount(band_of, minlength=n_bands)
    sums = np.stack([outer[..., band_of == k].sum(axis=-1) for k in range(n_bands)], axis=1)
    cov = sums / counts[None, :, None, None]
    if not correlated:
        cov = np.einsum("dkoo->dko", cov)[..., None] * np.eye(r.shape[1])
    return np.linalg.cholesky(cov)


def adjustment_sentence(adjustment: str, ratio: float | None, p_value: float | None
                        ) -> str | None:
    """One sentence on a run's curvature adjustment for reports, summaries and plots.

    Parameters
    ----------
    adjustment : str
        The result's ``likelihood_adjustment`` (``"none"`` or ``"curvature"``).
    ratio, p_value : float or None
        The sandwich test's statistic and p-value (None or NaN: not tested).

    Returns
    -------
    str or None
        None where the run was neither adjusted nor tested.
    """
    tested = all(v is not None and np.isfinite(v) for v in (ratio, p_value))
    if not tested:
        return ("likelihood curvature-adjusted to the noise-robust sandwich (asked for); "
                "the posterior is as wide as the sandwich") if adjustment == "curvature" else None
    rejects = p_value < ROBUST_LEVEL
    test = (f"the sandwich test {'rejects' if rejects else 'does not reject'} the noise "
            f"model: largest noise-robust/Cramér-Rao standard-error ratio {ratio:.2f}, "
            f"p = {p_value:.2g}, level {ROBUST_LEVEL:g}")
    if adjustment == "curvature":
        return ("likelihood curvature-adjusted to the noise-robust sandwich, the posterior "
                f"as wide as the sandwich ({test}{'' if rejects else '; asked for'})")
    return f"likelihood not adjusted ({test})"
