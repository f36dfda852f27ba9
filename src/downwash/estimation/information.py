r"""What the predicted spectra's sensitivity says: Fisher information, score, the sandwich's meat.

The Jacobian of the predictions (end terms profiled,
:func:`prediction_jacobian`) gives the Fisher information of the complex
Gaussian residuals, :math:`\mathcal{I} = 2\,\mathrm{Re}\sum J^H S^{-1} J`
(:func:`fisher_information`, :func:`noise_information` under a coloured noise
model), the score (:func:`score_vector`) and the noise-robust meat of the
sandwich (:func:`cluster_robust_meat`). One implementation for the fit, the
design and diagnose.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from downwash.likelihood import SpectrumLikelihood
from downwash.models import ParameterMap
from downwash.models.effects import typical_scale

__all__ = ["cluster_leverage", "cluster_meats", "cluster_robust_meat", "fisher_information",
           "information_matrix", "inverse_information", "noise_information",
           "prediction_jacobian", "profiled_jacobian", "score_operators", "score_vector",
           "stacked_columns"]


def prediction_jacobian(likelihoods, pmap: ParameterMap, free: np.ndarray,
                        steps: np.ndarray) -> list[np.ndarray]:
    """Central-difference Jacobian of the predicted spectra (end terms profiled).

    Parameters
    ----------
    likelihoods : sequence of SpectrumLikelihood
        One per maneuver.
    pmap : ParameterMap
        Free-to-full parameter map.
    free : ndarray
        Free parameters at which to differentiate.
    steps : ndarray
        Step per free parameter.

    Returns
    -------
    list of ndarray
        Per maneuver, ``(n_free, n_out, n_freq)`` complex.
    """
    n = free.size
    pts = np.repeat(free[None], 2 * n, axis=0)
    idx = np.arange(n)
    pts[2 * idx, idx] += steps
    pts[2 * idx + 1, idx] -= steps
    full = pmap.expand(pts)
    out = []
    for lk in likelihoods:
        y = lk.predict(full)
        out.append((y[0::2] - y[1::2]) / (2 * steps)[:, None, None])
    return out


def profiled_jacobian(liks: Sequence[SpectrumLikelihood], pmap: ParameterMap, x: np.ndarray
                      ) -> list[np.ndarray]:
    """:func:`prediction_jacobian` with steps from each parameter's typical magnitude.

    The step of a parameter is ``1e-6`` times the larger of its value and its
    typical scale (:func:`downwash.models.effects.typical_scale`): an effect's
    parameter at zero still gets a step of its own size. ``(n_free, n_out,
    nf)`` per maneuver.
    """
    steps = np.array([1e-6 * max(abs(v), typical_scale(n)) for v, n in zip(x, pmap.free,
                                                                            strict=True)])
    return prediction_jacobian(liks, pmap, x, steps)


def information_matrix(jacobians: Sequence[np.ndarray], weights: Sequence[np.ndarray]
                       ) -> np.ndarray:
    r"""Weighted information :math:`2\,\mathrm{Re}\sum_m J_m^H \mathrm{diag}(w_m) J_m`.

    Parameters
    ----------
    jacobians : sequence of ndarray
        Per maneuver, ``(n_free, n_out, n_freq)`` complex (:func:`prediction_jacobian`).
    weights : sequence of ndarray
        Per maneuver, real weights broadcastable to ``(n_out, n_freq)``.

    Returns
    -------
    ndarray
        ``(n_free, n_free)``, symmetric.
    """
    k = jacobians[0].shape[0]
    info = np.zeros((k, k))
    for jac, w in zip(jacobians, weights, strict=True):
        info += 2.0 * np.einsum("iok,jok->ij", jac.conj() * np.asarray(w)[None], jac).real
    return info


def fisher_information(jacobians: Sequence[np.ndarray], noise_psd: Sequence[np.ndarray]
                       ) -> np.ndarray:
    r"""Fisher information of the residuals, :math:`2\,\mathrm{Re}\sum J^H S^{-1} J`.

    The one implementation used by :func:`~downwash.estimation.fit` (Cramér-Rao bounds) and by
    :mod:`downwash.diagnose` (score tests, drift standard errors).

    Parameters
    ----------
    jacobians : sequence of ndarray
        Per maneuver, ``(n_free, n_out, n_freq)`` complex Jacobian of the
        predicted spectra (:func:`prediction_jacobian`).
    noise_psd : sequence of ndarray
        Per maneuver, the noise variance ``S`` of each output's coefficients.

    Returns
    -------
    ndarray
        ``(n_free, n_free)``.
    """
    return information_matrix(jacobians, [1.0 / np.asarray(p)[:, None] for p in noise_psd])


def noise_information(jacobians: Sequence[np.ndarray], likelihoods: Sequence[SpectrumLikelihood]
                      ) -> np.ndarray:
    r"""Fisher information under each maneuver's noise model and plug-in levels.

    White: :func:`fisher_information` with the likelihoods' ``noise_psd``.
    Otherwise :math:`2\,\mathrm{Re}\sum_k\sum_{f\in k} J_f^H S_k^{-1} J_f`,
    computed as the information of the whitened Jacobians ``L_k^-1 J_f``
    (``S_k = L_k L_k^H``; diagonal for the per-output bands).

    Parameters
    ----------
    jacobians : sequence of ndarray
        Per maneuver, ``(n_free, n_out, n_freq)`` (:func:`prediction_jacobian`).
    likelihoods : sequence of SpectrumLikelihood
        Per maneuver, with known noise levels.

    Returns
    -------
    ndarray
        ``(n_free, n_free)``.
    """
    if all(lk.noise_model_name == "white" for lk in likelihoods):
        return fisher_information(jacobians, [lk.noise_psd for lk in likelihoods])
    white = [lk.noise_model.whiten(j) for j, lk in zip(jacobians, likelihoods, strict=True)]
    return information_matrix(white, [np.ones(1)] * len(white))


def score_vector(jacobians: Sequence[np.ndarray], residuals: Sequence[np.ndarray],
                 noise_psd: Sequence[np.ndarray]) -> np.ndarray:
    r"""Gradient of the log-likelihood, :math:`2\,\mathrm{Re}\sum J^H S^{-1} r`.

    Parameters
    ----------
    jacobians : sequence of ndarray
        Per maneuver, ``(n_free, n_out, n_freq)`` (:func:`prediction_jacobian`).
    residuals : sequence of ndarray
        Per maneuver, the complex residuals ``(n_out, n_freq)``.
    noise_psd : sequence of ndarray
        Per maneuver, the noise variance of each output's coefficients.

    Returns
    -------
    ndarray
        ``(n_free,)``.
    """
    g = np.zeros(jacobians[0].shape[0])
    for jac, r, p in zip(jacobians, residuals, noise_psd, strict=True):
        w = (1.0 / np.asarray(p))[None, :, None]
        g += 2.0 * np.einsum("iok,ok->i", jac.conj() * w, r).real
    return g


def derivative_steps(free: np.ndarray) -> np.ndarray:
    """Central-difference step per free parameter of the fit's bounds (relative 1e-6)."""
    return 1e-6 * np.maximum(np.abs(free), 1e-2)


def information_and_meat(liks: Sequence[SpectrumLikelihood], jacs: Sequence[np.ndarray],
                         theta: np.ndarray, precision: np.ndarray | None = None
                         ) -> tuple[np.ndarray, np.ndarray]:
    """The Fisher information at the fit, and the sandwich's meat (:func:`cluster_robust_meat`).

    ``precision``: the prior precision per free parameter (it shrinks each
    frequency's leverage; it is added to neither matrix here).
    """
    if all(lk.noise_model_name == "white" for lk in liks):
        fisher = fisher_information(jacs, [lk.noise_psd for lk in liks])
    else:
        fisher = noise_information(jacs, liks)
        for j, lk in zip(jacs, liks, strict=True):
            fisher = fisher - lk.noise_model.level_information(j, lk.residuals(theta[None])[0])
    white_j = [lk.noise_model.whiten(j) for j, lk in zip(jacs, liks, strict=True)]
    white_r = [lk.noise_model.whiten(lk.residuals(theta[None])[0]) for lk in liks]
    return fisher, cluster_robust_meat(white_j, white_r, precision)


def cluster_robust_meat(white_jacobians: Sequence[np.ndarray],
                        white_residuals: Sequence[np.ndarray],
                        precision: np.ndarray | None = None) -> np.ndarray:
    r"""Meat of the sandwich that holds whatever the noise: frequencies as clusters (CR3).

    Each independent frequency ``f`` of each maneuver is one cluster holding
    the real and imaginary parts of the whitened residual of every output,
    ``w_f`` (length ``2p``), with the whitened Jacobian ``X_f`` (``2p x k``).
    Its score is ``g_f = 2 X_f^T (I - H_ff)^{-1} w_f`` with ``H_ff = 2 X_f
    (2 sum X^T X + P)^{-1} X_f^T`` its block of the hat matrix: the jackknife
    (CR3) form of the cluster-robust covariance, which undoes the shrinking
    of the residual at frequencies of high leverage (Bell and McCaffrey 2002;
    MacKinnon and White 1985 for single observations). The meat is
    ``sum_f g_f g_f^T``; the sandwich ``I^-1 (meat + P) I^-1`` is then the
    covariance whatever the noise spectrum and cross-output correlation, as
    long as the frequencies are independent (spacing 2 pi / T) and the model
    of the response is right.

    Parameters
    ----------
    white_jacobians : sequence of ndarray
        Per maneuver, the whitened Jacobian ``(k, n_out, n_freq)`` complex
        (``noise_model.whiten`` of :func:`prediction_jacobian`'s).
    white_residuals : sequence of ndarray
        Per maneuver, the whitened residual ``(n_out, n_freq)`` complex.
    precision : ndarray, optional
        Prior precision per parameter ``(k,)``: leverage of the data given the prior.

    Returns
    -------
    ndarray
        ``(k, k)``.
    """
    leverage = cluster_leverage(white_jacobians, precision)
    ws = [np.concatenate([r.real, r.imag], axis=0).T[None] for r in white_residuals]
    return cluster_meats(leverage, ws)[0]


def cluster_leverage(white_jacobians: Sequence[np.ndarray],
                     precision: np.ndarray | None = None) -> list[np.ndarray]:
    r"""Per maneuver, each frequency's score operator ``A_f = 2 X_f^T (I - H_ff)^{-1}``.

    What :func:`cluster_robust_meat` needs of the Jacobians alone: a frequency's
    score is ``g_f = A_f w_f`` for its whitened residual ``w_f``, so residuals
    simulated under the noise model (:mod:`downwash.estimation.sandwich_test`)
    reuse the operators. Arguments as :func:`cluster_robust_meat`'s.

    Returns
    -------
    list of ndarray
        Per maneuver ``(n_freq, k, 2 n_out)``.
    """
    xs = [stacked_columns(j) for j in white_jacobians]  # (nf, k, 2p)
    info = information_matrix(white_jacobians, [np.ones(1)] * len(xs))
    if precision is not None:
        info = info + np.diag(precision)
    inv = np.linalg.pinv(info)
    return [score_operators(x, inv) for x in xs]


def stacked_columns(white_jacobian: np.ndarray) -> np.ndarray:
    """A whitened Jacobian ``(..., k, n_out, nf)`` complex as real rows ``(..., nf, k, 2 n_out)``.

    Each frequency's block: the real parts of the outputs, then their imaginary parts.
    """
    j = np.asarray(white_jacobian)
    return np.moveaxis(np.concatenate([j.real, j.imag], axis=-2), -1, -3)


def score_operators(x: np.ndarray, inv: np.ndarray) -> np.ndarray:
    """Each frequency's ``A_f = 2 X_f^T (I - H_ff)^{-1}``, ``H_ff = 2 X_f inv X_f^T``.

    ``x`` ``(..., nf, k, 2p)`` (:func:`stacked_columns`), ``inv`` ``(..., k, k)`` the
    inverse information (prior precision included); leading axes batch.
    """
    xt = np.swapaxes(x, -1, -2)
    hat = 2.0 * (xt @ np.asarray(inv)[..., None, :, :] @ x)  # (..., nf, 2p, 2p)
    eye = np.eye(hat.shape[-1])
    # (I - H_ff)^-1 w_f; a frequency that alone determines a parameter (H_ff -> I)
    # is held at leverage 0.999 rather than dividing by zero
    return 2.0 * (x @ _inverse_above(eye - hat, 1e-3))


def _eigenvalues_above(m: np.ndarray, shift: np.ndarray | float) -> bool:
    """Whether every eigenvalue of each symmetric matrix ``(..., n, n)`` exceeds ``shift``.

    ``m - shift I`` has a Cholesky factor exactly then: a fifth of an
    eigendecomposition's cost. ``shift`` is a number or one per matrix ``(..., 1, 1)``.
    """
    try:
        np.linalg.cholesky(m - shift * np.eye(m.shape[-1]))
    except np.linalg.LinAlgError:
        return False
    return True


def _inverse_above(m: np.ndarray, floor: float) -> np.ndarray:
    """Inverses of symmetric matrices ``(..., n, n)``, their eigenvalues held at ``floor`` or more.

    Where every eigenvalue of the batch lies above ``floor`` there is nothing to
    hold and the plain inverse is the answer.
    """
    if _eigenvalues_above(m, floor):
        return np.linalg.inv(m)
    lev, vec = np.linalg.eigh(m)
    lev = np.clip(lev, floor, None)
    return (vec / lev[..., None, :]) @ np.swapaxes(vec, -1, -2)


def inverse_information(info: np.ndarray) -> np.ndarray:
    """Pseudo-inverses of symmetric information matrices ``(..., k, k)`` (``pinv(hermitian=True)``).

    Where the whole batch is well conditioned (every eigenvalue above
    ``1e-12 tr(info)``, so none falls under ``pinv``'s cut-off) the plain
    inverse, which is the same and six times cheaper; else ``pinv``.
    """
    info = np.asarray(info, dtype=float)
    trace = np.trace(info, axis1=-2, axis2=-1)[..., None, None]
    if _eigenvalues_above(info, 1e-12 * trace):
        return np.linalg.inv(info)
    return np.linalg.pinv(info, hermitian=True)


def cluster_meats(operators: Sequence[np.ndarray], white_residuals: Sequence[np.ndarray]
                  ) -> np.ndarray:
    """The meat ``sum_f g_f g_f^T`` for a batch of residuals.

    Parameters
    ----------
    operators : sequence of ndarray
        :func:`cluster_leverage`'s, per maneuver ``(n_freq, k, 2 n_out)`` (or
        :func:`score_operators`' with a leading batch axis, one per residual).
    white_residuals : sequence of ndarray
        Per maneuver, ``(D, n_freq, 2 n_out)`` real: D whitened residuals, the
        real parts of the outputs then their imaginary parts at each frequency
        (``(D, 1, n_freq, 2 n_out)`` with batched operators).

    Returns
    -------
    ndarray
        ``(D, k, k)``.
    """
    meat = 0.0
    for a, w in zip(operators, white_residuals, strict=True):
        g = (a[..., None, :, :, :] @ w[..., None])[..., 0]  # (..., D, nf, k)
        meat = meat + np.swapaxes(g, -1, -2) @ g
    return meat


def collinear_parameters(fisher: np.ndarray, names: Sequence[str],
                         rcond: float = 1e-12) -> tuple[str, ...]:
    """Parameters in the (near-)null space of the Fisher information, if any.

    The information is scaled to unit diagonal first, so the test is about
    correlation, not units: an eigenvalue below ``rcond`` times the largest
    marks a direction the data do not constrain, and the parameters with a
    weight of more than 0.2 in it are returned.
    """
    d = np.sqrt(np.clip(np.diag(fisher), 1e-300, None))
    scaled = fisher / np.outer(d, d)
    w, v = np.linalg.eigh(0.5 * (scaled + scaled.T))
    weak = w < rcond * max(float(w.max()), 1e-300)
    if not np.any(weak):
        return ()
    weight = np.max(np.abs(v[:, weak]), axis=1)
    return tuple(n for n, x in zip(names, weight, strict=True) if x > 0.2)
