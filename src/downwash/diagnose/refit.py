"""Refits: the current model extended by one effect, or by output drifts (``bias``).

An effect is refitted from the current estimate with its parameters at zero.
The drift is refitted by alternating between weighted least squares for the
drift rates (exact, the drift being linear in them) and the model fit on the
records with the drift removed; its standard errors come from the joint
Fisher information of the model's parameters and the drifts.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from downwash.diagnose.score import drift_columns, jacobian
from downwash.diagnose.state import State, fit_model, spectra_of
from downwash.estimation import fisher_information
from downwash.spectra.drift import remove_drift

__all__ = ["refit_drift", "refit_effect"]


def refit_effect(state: State, effect: str, fixed: Mapping[str, float] | None,
                 start: Mapping[str, float] | None = None) -> State:
    """The state's model with ``effect`` added, refitted from the current estimate.

    The effect's parameters start at zero, or at ``start`` where it gives them.
    """
    m1 = state.model.with_effect(effect)
    start = {**state.fit.values, **{p: 0.0 for p in m1.parameter_names
                                    if p not in state.model.parameter_names},
             **(start or {})}
    f1 = fit_model(state.spectra, m1, fixed, start)
    return State(model=m1, fit=f1, records=state.records, spectra=state.spectra,
                 drift=dict(state.drift))


def refit_drift(state: State, original_records: Sequence, band: tuple[float, float],
                outputs: Sequence[str], fixed: Mapping[str, float] | None,
                iterations: int = 4) -> State:
    """Alternate weighted least squares for the output drifts with the model fit."""
    rates = {k: v[0] for k, v in state.drift.items()}
    current = state
    for _ in range(iterations):
        cols, keys = drift_columns(current)
        # least squares of the residual on the profiled drift columns (real coefficients)
        a = np.concatenate([_weighted(c, p) for c, p in
                            zip(cols, current.fit.noise_psd, strict=True)], axis=1)
        rvec = np.concatenate([_weighted(r[None], p)[0] for r, p in
                               zip(current.fit.residuals(), current.fit.noise_psd,
                                   strict=True)])
        step, *_ = np.linalg.lstsq(a.T, rvec, rcond=None)
        for key, b in zip(keys, step, strict=True):
            rates[key] = rates.get(key, 0.0) + float(b)
        records = [remove_drift(r, {o: rates[(i, o)] for (j, o) in rates if j == i})
                   for i, r in enumerate(original_records)]
        spectra = spectra_of(records, band, outputs)
        f1 = fit_model(spectra, current.model, fixed, current.fit.values)
        current = State(model=current.model, fit=f1, records=records, spectra=spectra,
                        drift={k: (v, float("nan")) for k, v in rates.items()})
        if np.max(np.abs(step)) <= 1e-6 * max(1e-12, max(abs(v) for v in rates.values())):
            break
    current.drift = {k: (rates[k], se) for k, se in _drift_errors(current).items()}
    return current


def _drift_errors(state: State) -> dict:
    """Standard errors of the drifts from the joint information of (theta, drifts)."""
    jac0 = jacobian(state.fit.likelihoods, state.fit.parameter_map, state.fit.estimates)
    cols, keys = drift_columns(state)
    jacs = [np.concatenate([j, c], axis=0) for j, c in zip(jac0, cols, strict=True)]
    cov = np.linalg.pinv(fisher_information(jacs, state.fit.noise_psd))
    n0 = len(state.fit.free)
    se = np.sqrt(np.clip(np.diag(cov)[n0:], 0, None))
    return {k: float(s) for k, s in zip(keys, se, strict=True)}


def _weighted(c: np.ndarray, psd: np.ndarray) -> np.ndarray:
    """Rows ``(k, n_out, nf)`` -> real stacked, noise-weighted ``(k, 2 n_out nf)``."""
    w = (1.0 / np.sqrt(np.asarray(psd)))[None, :, None]
    cw = c * w
    k = c.shape[0]
    return np.concatenate([cw.real.reshape(k, -1), cw.imag.reshape(k, -1)], axis=1)
