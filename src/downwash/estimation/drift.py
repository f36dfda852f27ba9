"""The drift (``+bias``) conditioning: output drifts estimated with the model and removed.

A drift ``b t`` of a measured output is not a term of the frequency response
(:mod:`downwash.models.effects.bias`), so a likelihood cannot hold it: the drift
rates are estimated by alternating between weighted least squares for the
rates (exact, the drift being linear in them) and the fit of the rest of the
model on the records with the drifts removed (:func:`refit_drift`); their
standard errors come from the joint Fisher information of the model's
parameters and the drifts. ``fit`` and ``sample`` do that for every model
named with ``+bias`` (:func:`fit_with_drift`), ``diagnose`` when it adds the
``bias`` candidate, so the numbers are the same everywhere.

:class:`State` is one model fitted to the conditioned maneuvers: what the
conditioning produces and every step of :func:`downwash.diagnose.diagnose`
reads.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from downwash.estimation.fitting import fit
from downwash.estimation.information import fisher_information, profiled_jacobian
from downwash.estimation.result import FitResult
from downwash.likelihood import SpectrumLikelihood
from downwash.models import Bias, ShortPeriodModel
from downwash.spectra.drift import drift_transform, remove_drift
from downwash.spectra.spectrum import Spectrum, record_spectrum

__all__ = ["BIAS", "DriftKey", "State", "drift_columns", "drift_name", "estimate_table",
           "fit_model", "fit_with_drift", "named_drifts", "refit_drift", "spectra_of",
           "without_bias"]

BIAS = Bias.name
"""Name of the drift (bias) effect: conditioned out of the records, never modelled."""

DriftKey = tuple[int, str]
"""(maneuver index, output) of one drift term."""


@dataclass
class State:
    """One model fitted to the (conditioned) maneuvers.

    Attributes
    ----------
    model : ShortPeriodModel
        The model.
    fit : FitResult
        Its maximum-likelihood fit to :attr:`spectra`.
    records : list of Record
        The conditioned records (drift removed).
    spectra : list of Spectrum
        Their spectra in the analysis band.
    drift : dict
        ``(maneuver, output) -> (rate, standard error)`` of the drift terms
        (the ``bias`` candidate), empty when the model holds none.
    """

    model: ShortPeriodModel
    fit: FitResult
    records: list  # conditioned records (drift removed)
    spectra: list[Spectrum]
    drift: dict[DriftKey, tuple[float, float]] = field(default_factory=dict)

    @property
    def effects(self) -> list[str]:
        """The model's effects, plus ``bias`` when it holds drift terms."""
        out = list(self.model.effect_names)
        if self.drift:
            out.append(BIAS)
        return out

    @property
    def n_obs(self) -> int:
        """Real observations: twice the number of Fourier coefficients."""
        return int(sum(2 * s.n_freq * len(s.output_names) for s in self.spectra))

    @property
    def n_params(self) -> int:
        """Estimated parameters: the free model parameters and the drifts."""
        return len(self.fit.free) + len(self.drift)

    @property
    def bic(self) -> float:
        """Bayesian information criterion ``-2 l + k ln n``."""
        return -2.0 * self.fit.loglik + self.n_params * math.log(self.n_obs)


def spectra_of(records: Sequence, band: tuple[float, float],
               outputs: Sequence[str]) -> list[Spectrum]:
    """The spectra of the records in the analysis band."""
    return [record_spectrum(r, band, outputs=outputs) for r in records]


def fit_model(spectra: Sequence[Spectrum], model: ShortPeriodModel,
              fixed: Mapping[str, float] | None, start: Mapping[str, float] | None = None,
              prior: Mapping[str, tuple[float, float]] | None = None,
              noise_psd: Sequence | None = None) -> FitResult:
    """Fit ``model``, holding those of ``fixed`` it has, from ``start`` where given.

    ``prior`` (``name -> (mean, sd)``) makes it the posterior mode and
    ``noise_psd`` holds the noise densities (:func:`downwash.estimation.fit`).
    """
    fixed = {k: v for k, v in (fixed or {}).items() if k in model.parameter_names}
    if start is not None:
        start = {k: float(v) for k, v in start.items()
                 if k in model.parameter_names and k not in fixed}
    return fit(spectra, model, fixed=fixed, start=start, prior=prior, noise_psd=noise_psd)


def drift_name(key: DriftKey, spectra: Sequence[Spectrum]) -> str:
    """``drift_<output>``, with ``[maneuver]`` appended when there are several."""
    i, o = key
    return f"drift_{o}" if len(spectra) == 1 else f"drift_{o}[{spectra[i].name}]"


def named_drifts(state: State) -> dict[str, tuple[float, float]]:
    """The state's drifts by name (:func:`drift_name`): ``(rate, standard error)``."""
    return {drift_name(k, state.spectra): v for k, v in state.drift.items()}


def estimate_table(state: State) -> dict[str, list[float]]:
    """Every parameter, drifts included: name -> ``[value, standard error]``."""
    est = {n: [v, s] for n, (v, s) in state.fit.estimate_table().items()}
    for key, (v, s) in state.drift.items():
        est[drift_name(key, state.spectra)] = [float(v), float(s)]
    return est


def without_bias(model: ShortPeriodModel) -> ShortPeriodModel:
    """The model without its ``bias`` effect (the model itself when it has none)."""
    if BIAS not in model.effect_names:
        return model
    return ShortPeriodModel(model.aircraft, model.flight,
                            [e for e in model.effect_names if e != BIAS],
                            dimensional=model.dimensional, outputs=model.outputs,
                            effect_options=model.effect_options)


def drift_columns(state: State) -> tuple[list[np.ndarray], list[DriftKey]]:
    """Profiled sensitivity of each maneuver's prediction to its output drifts."""
    keys = [(i, o) for i, s in enumerate(state.spectra) for o in s.output_names]
    n = len(keys)
    per = [np.zeros((n, len(s.output_names), s.n_freq), dtype=complex) for s in state.spectra]
    theta = state.fit.theta[None]
    for c, (i, o) in enumerate(keys):
        s = state.spectra[i]
        lk = state.fit.likelihoods[i]
        shift = np.zeros_like(s.outputs)
        shift[s.output_names.index(o)] = drift_transform(s)
        moved = SpectrumLikelihood(replace(s, outputs=s.outputs - shift), lk.model,
                                   noise="known", noise_psd=lk.noise_psd)
        per[i][c] = lk.residuals(theta)[0] - moved.residuals(theta)[0]
    return per, keys


def fit_with_drift(records: Sequence, model: ShortPeriodModel, band: tuple[float, float],
                   outputs: Sequence[str], fixed: Mapping[str, float] | None = None,
                   spectra: Sequence[Spectrum] | None = None) -> State:
    """Fit ``model`` without ``bias`` with each record's output drifts estimated and removed.

    Parameters
    ----------
    records : sequence of Record
        The maneuvers, drifts not yet removed.
    model : ShortPeriodModel
        The model (with or without ``bias``; the drifts are never modelled).
    band : (float, float)
        The analysis band [rad/s], one for all records.
    outputs : sequence of str
        The outputs fitted.
    fixed : mapping, optional
        Parameters held at given values.
    spectra : sequence of Spectrum, optional
        The records' spectra on ``band`` (default :func:`spectra_of`).

    Returns
    -------
    State
        The model without ``bias``, fitted to the records with the drifts
        removed; :attr:`State.drift` holds the rates and their standard errors.
    """
    core = without_bias(model)
    spectra = spectra_of(records, band, outputs) if spectra is None else list(spectra)
    state = State(model=core, fit=fit_model(spectra, core, fixed), records=list(records),
                  spectra=spectra)
    return refit_drift(state, records, band, outputs, fixed)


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
    jac0 = profiled_jacobian(state.fit.likelihoods, state.fit.parameter_map,
                             state.fit.estimates)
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
