r"""Frequency-domain output-error maximum likelihood with Cramér-Rao bounds.

The cost is the Whittle likelihood of :mod:`downwash.likelihood` with the
noise spectral densities estimated from the residuals (the relaxation
algorithm of Morelli and Klein: minimise over theta with the densities held,
re-estimate them from the residuals, repeat until the cost settles).
Minimisation is Levenberg-Marquardt (``scipy.optimize.least_squares``) on the
weighted real and imaginary residuals. Fixed parameters and linear ties are
handled by :class:`downwash.models.ParameterMap`.

Cramér-Rao bounds come from the Fisher information of the complex Gaussian
residuals, :math:`\\mathcal{I} = 2\\,\\mathrm{Re}\\sum J^H S^{-1} J`, with
:math:`J` the Jacobian of the predicted spectra (end terms profiled). They are
valid for independent frequencies (spacing 1/T); on a finer grid neighbouring
coefficients are correlated and the bounds come out too small.

The bounds assume the noise model is right. Real residuals are coloured
(modelling error, turbulence) and correlated between outputs in ways a noise
model describes only roughly; the coefficients at independent frequencies
stay (nearly) independent. The fit therefore also gives standard errors that
do not depend on the noise model being right: the sandwich
:math:`\mathcal{I}^{-1} \mathcal{M} \mathcal{I}^{-1}` whose meat
:math:`\mathcal{M} = \sum_f g_f g_f^T` is built from each frequency's
contribution :math:`g_f` to the score (:func:`cluster_robust_meat`: the
frequencies are the clusters of a cluster-robust covariance, each cluster
holding the real and imaginary parts of every output, in the jackknife form
CR3 that corrects for each frequency's leverage). It is the frequency-domain
counterpart, and a generalisation to several outputs, of the correction
Morelli and Klein apply in SIDPAC to the time-domain residual's
autocorrelation. Where the noise model is right it equals the Cramér-Rao
bound up to sampling error. On ATTAS-like records with moderate turbulence
(40 records, ``bands-correlated`` noise, the alpha-vane offset free) the
Cramér-Rao bounds' 90 % intervals held the truth 80 % of the time, the
sandwich's 88 %; on records without turbulence 88 % and 91 %.

The honest answer is to put the colour in the likelihood: ``fit(...,
noise_model="bands")`` or ``"bands-correlated"`` (:mod:`downwash.likelihood.bands`)
re-estimates a noise level per output and sub-band (or a cross-output
covariance :math:`S_k` per sub-band) in the relaxation, and the Cramér-Rao
bounds come from :math:`\mathcal{I} = 2\,\mathrm{Re}\sum_k\sum_{f\in k}
J_f^H S_k^{-1} J_f` (the whitened Jacobians, :func:`noise_information`).
``noise_model="auto"`` fits the white model and lets :func:`choose_noise_model`
decide from its residual (the rule is in its docstring).

Without a given start every fit is made from two starts (the equation-error
estimate and the model's nominal values) and the better kept: on an
independent simulator's turbulent records of an overdamped short period the
equation-error start alone ended 14 log-likelihood units below the optimum.
Under ``"auto"`` the coloured refit always starts from the white optimum and
from those two, a start given or not (diagnose's final answer gives one).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, special

from downwash.errors import SettingsError
from downwash.likelihood import NoiseSpec, SpectrumLikelihood
from downwash.likelihood.bands import band_starts
from downwash.models import (
    BASE_DIMENSIONAL,
    BASE_NONDIMENSIONAL,
    BASE_START,
    BASE_START_DIMENSIONAL,
    ParameterMap,
    ShortPeriodModel,
)
from downwash.spectra.spectrum import Spectrum

__all__ = ["FitResult", "best_fit", "choose_noise_model", "cluster_robust_meat", "default_start",
           "equation_error_start", "fisher_information", "fit", "information_matrix",
           "noise_information", "prediction_jacobian", "prior_terms", "score_vector"]

log = logging.getLogger(__name__)


@dataclass
class FitResult:
    """Result of a maximum-likelihood fit.

    Attributes
    ----------
    model : ShortPeriodModel
        The model fitted.
    parameter_map : ParameterMap
        Free, fixed and tied parameters.
    theta : ndarray
        Full parameter vector at the optimum (model order).
    free : tuple of str
        Names of the estimated parameters.
    estimates, standard_errors : ndarray
        Free parameters and their Cramér-Rao standard errors.
    covariance, correlation : ndarray
        Cramér-Rao covariance and correlation of the free parameters.
    noise_psd : list of ndarray
        Per maneuver, estimated noise variance of each output's coefficients.
    loglik : float
        Log-likelihood at the optimum (noise densities at their estimates).
    cost : float
        Frequency-domain cost: sum over maneuvers and outputs of
        ``sum |v|^2 / S`` divided by 2 (Morelli's J).
    n_frequencies : int
        Frequencies per maneuver, summed over maneuvers.
    collinear : tuple of str
        Parameters the data cannot separate (singular Fisher information);
        their standard errors are then not meaningful.
    band_rad_s : (float, float)
        Lowest and highest frequency used.
    covariance_corrected, standard_errors_corrected : ndarray
        Covariance and standard errors of the free parameters corrected for
        coloured residuals (module docstring); equal to the Cramér-Rao ones
        up to sampling error where the residual is white.
    noise_model : str
        The noise model of the likelihood, ``"white"``, ``"bands"`` or
        ``"bands-correlated"`` (:mod:`downwash.likelihood.bands`).
    noise_model_reason : str
        Why: ``"given"``, or :func:`choose_noise_model`'s reason.
    noise_levels : list of ndarray
        Per maneuver, the noise model's estimated levels (white: as
        ``noise_psd``; bands ``(n_out, K)``; correlated ``(K, p, p)``).
        ``noise_psd`` is then each output's mean level over the band.
    """

    model: ShortPeriodModel
    parameter_map: ParameterMap
    theta: np.ndarray
    free: tuple[str, ...]
    estimates: np.ndarray
    standard_errors: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray
    noise_psd: list[np.ndarray]
    loglik: float
    cost: float
    n_frequencies: int
    band_rad_s: tuple[float, float]
    likelihoods: list[SpectrumLikelihood] = field(repr=False)
    n_iterations: int = 0
    success: bool = True
    message: str = ""
    collinear: tuple[str, ...] = ()
    covariance_corrected: np.ndarray | None = None
    standard_errors_corrected: np.ndarray | None = None
    noise_model: str = "white"
    noise_model_reason: str = "given"
    noise_levels: list[np.ndarray] | None = None

    @property
    def noise_spec(self) -> NoiseSpec:
        """The noise model as passed down (known levels: the fit's)."""
        return self.likelihoods[0].noise_spec

    @property
    def values(self) -> dict[str, float]:
        """All parameters (free, fixed, tied) by name."""
        return dict(zip(self.model.parameter_names, map(float, self.theta), strict=True))

    def estimate_table(self, *, corrected: bool = False) -> dict[str, tuple[float, float]]:
        """Map each parameter name to ``(value, standard error)``.

        Fixed and tied parameters get their value and the propagated error (0
        for fixed).

        Parameters
        ----------
        corrected : bool
            Standard errors corrected for coloured residuals instead of the
            Cramér-Rao ones.
        """
        jac = self.parameter_map.jacobian()
        cov = self.covariance
        if corrected:
            if self.covariance_corrected is None:
                raise ValueError("this fit has no corrected covariance")
            cov = self.covariance_corrected
        cov_full = jac @ cov @ jac.T
        se = np.sqrt(np.clip(np.diag(cov_full), 0, None))
        return {n: (float(v), float(s))
                for n, v, s in zip(self.model.parameter_names, self.theta, se, strict=True)}

    def correlation_of(self, a: str, b: str) -> float:
        """Cramér-Rao correlation between two free parameters."""
        i, j = self.free.index(a), self.free.index(b)
        return float(self.correlation[i, j])

    def predictions(self) -> list[np.ndarray]:
        """Predicted output spectra per maneuver, ``(n_out, nf)`` each."""
        return [lk.predict(self.theta[None])[0] for lk in self.likelihoods]

    def residuals(self) -> list[np.ndarray]:
        """Complex residuals per maneuver, ``(n_out, nf)`` each."""
        return [lk.residuals(self.theta[None])[0] for lk in self.likelihoods]

    def to_json(self) -> dict:
        """JSON-ready summary (keys of the ``fit --json`` output)."""
        est = self.estimate_table()
        return {
            "model": self.model.name,
            "estimates": {n: [v, s] for n, (v, s) in est.items()},
            "standard_errors_corrected": (
                {n: s for n, (_, s) in self.estimate_table(corrected=True).items()}
                if self.covariance_corrected is not None else None),
            "free": list(self.free),
            "fixed": {k: float(v) for k, v in self.parameter_map.fixed.items()},
            "ties": {k: [s, float(f)] for k, (s, f) in self.parameter_map.ties.items()},
            "correlation": {"names": list(self.free),
                            "matrix": np.round(self.correlation, 6).tolist()},
            "band_rad_s": [float(self.band_rad_s[0]), float(self.band_rad_s[1])],
            "n_frequencies": int(self.n_frequencies),
            "loglik": float(self.loglik),
            "cost": float(self.cost),
            "noise_psd": [dict(zip(lk.output_names, map(float, s), strict=True))
                          for lk, s in zip(self.likelihoods, self.noise_psd, strict=True)],
            "converged": bool(self.success),
            "collinear": list(self.collinear),
            "noise_model": self.noise_model,
            "noise_model_reason": self.noise_model_reason,
        }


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

    The one implementation used by :func:`fit` (Cramér-Rao bounds) and by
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


def _steps(free: np.ndarray) -> np.ndarray:
    return 1e-6 * np.maximum(np.abs(free), 1e-2)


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

    za, zq, zd = solve(yz)
    ma, mq, md = solve(ym)
    if model.dimensional:
        dims = dict(zip(BASE_DIMENSIONAL, (za, zq, zd, ma, mq, md), strict=True))
    else:
        ctx = model.context
        kz, km, h = ctx.kz, ctx.km, ctx.half_chord_time
        vals = (-za / kz, -zq / (kz * h), -zd / kz, ma / km, mq / (km * h), md / km)
        dims = dict(zip(BASE_NONDIMENSIONAL, vals, strict=True))
    if all(np.isfinite(v) for v in dims.values()):
        start.update({k: float(v) for k, v in dims.items()})
    return start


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
    if isinstance(noise_model, str) and noise_model == "auto":
        return _fit_auto(spectra, model, fixed=fixed, ties=ties, start=start,
                         noise_psd=noise_psd, max_relaxations=max_relaxations, rtol=rtol,
                         noise_floor=noise_floor, prior=prior)
    if start is None:
        # two starts, the equation-error estimate and the model's nominal values; the fit
        # with the higher (penalised) likelihood is the answer: weakly identified records
        # (an overdamped short period in turbulence) have more than one local optimum
        options = {"fixed": fixed, "ties": ties, "noise_psd": noise_psd,
                   "max_relaxations": max_relaxations, "rtol": rtol,
                   "noise_floor": noise_floor, "prior": prior, "noise_model": noise_model}
        return best_fit(_fits_from(spectra, model, _starts(spectra, model), options), prior)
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
        relax = True
    else:
        psd = [np.asarray(p, dtype=float) for p in noise_psd]
        relax = False
    liks = [SpectrumLikelihood.for_outputs(s, model, **spec.options(), noise_psd=p)
            for s, p in zip(spectra, psd, strict=True)]
    scale = np.maximum(np.abs(x), 1e-2)

    def residual_rows(z_batch):
        """Whitened residual vectors ``(B, M)`` of scaled parameter rows ``(B, n)``."""
        full = pmap.expand(z_batch * scale)
        parts = []
        for lk in liks:
            r = lk.noise_model.whiten(lk.safe_residuals(full))
            parts.append(r.real.reshape(r.shape[0], -1))
            parts.append(r.imag.reshape(r.shape[0], -1))
        out = np.concatenate(parts, axis=1)
        out[~np.all(np.isfinite(out), axis=1)] = 1e10
        return out

    def residual_vector(z):
        return residual_rows(z[None])[0]

    def jacobian(z):
        # forward differences as MINPACK's own, all n + 1 points in one batched call
        h = _FD_STEP * np.maximum(np.abs(z), 1.0)
        rows = residual_rows(np.vstack([z[None], z[None] + np.diag(h)]))
        return ((rows[1:] - rows[0]) / h[:, None]).T

    prior_mean, prior_precision = prior_terms(prior, pmap)
    residual_vector, jacobian = _penalised(residual_vector, jacobian, scale, prior_mean,
                                           prior_precision)
    cost_prev = np.inf
    result = None
    iterations = 0
    for iterations in range(1, max_relaxations + 1):  # noqa: B007
        result = optimize.least_squares(residual_vector, x / scale, jac=jacobian, method="lm",
                                        xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=4000)
        x = result.x * scale
        full = pmap.expand(x[None])
        if not relax:
            break
        new_psd = [lk.estimate_noise_levels(full, noise_floor * p)
                   for lk, p in zip(liks, power, strict=True)]
        cost = sum(lk.noise_model.log_det_cost(p) for lk, p in zip(liks, new_psd, strict=True))
        liks = [lk.with_noise(p) for lk, p in zip(liks, new_psd, strict=True)]
        if abs(cost - cost_prev) <= rtol * max(1.0, abs(cost)):
            break
        cost_prev = cost
    theta = pmap.expand(x[None])[0]
    jacs = prediction_jacobian(liks, pmap, x, _steps(x))
    fisher, meat = _information_and_meat(liks, jacs, theta, prior_precision)
    # a Gaussian prior adds its precision to the information, in bread and meat alike
    fisher = fisher + np.diag(prior_precision)
    meat = meat + np.diag(prior_precision)
    collinear = _collinear_parameters(fisher, pmap.free)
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
    corr = np.nan_to_num(corr)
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
                     noise_levels=[np.array(lk.noise_levels) for lk in liks])


def _information_and_meat(liks: Sequence[SpectrumLikelihood], jacs: Sequence[np.ndarray],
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
    xs = [np.moveaxis(np.concatenate([j.real, j.imag], axis=1), -1, 0)
          for j in white_jacobians]  # (nf, k, 2p)
    ws = [np.concatenate([r.real, r.imag], axis=0).T for r in white_residuals]  # (nf, 2p)
    k = xs[0].shape[1]
    info = information_matrix(white_jacobians, [np.ones(1)] * len(xs))
    if precision is not None:
        info = info + np.diag(precision)
    inv = np.linalg.pinv(info)
    meat = np.zeros((k, k))
    for x, w in zip(xs, ws, strict=True):
        hat = 2.0 * np.einsum("fki,kl,flj->fij", x, inv, x)  # (nf, 2p, 2p)
        eye = np.eye(hat.shape[-1])
        # (I - H_ff)^-1 w_f; a frequency that alone determines a parameter (H_ff -> I)
        # is held at leverage 0.999 rather than dividing by zero
        lev, vec = np.linalg.eigh(eye - hat)
        lev = np.clip(lev, 1e-3, None)
        adj = np.einsum("fij,fj,fkj,fk->fi", vec, 1.0 / lev, vec, w)
        g = 2.0 * np.einsum("fki,fi->fk", x, adj)
        meat += g.T @ g
    return meat


def _cost_and_loglik(liks: Sequence[SpectrumLikelihood], theta: np.ndarray
                     ) -> tuple[float, float]:
    """Morelli's cost ``sum |v|^2 / S / 2`` (whitened for coloured noise) and the log-likelihood."""
    cost = 0.0
    for lk in liks:
        w = lk.noise_model.whiten(lk.residuals(theta[None])[0])
        cost += 0.5 * float(np.sum(w.real**2 + w.imag**2))
    loglik = float(sum(lk.log_likelihood(theta[None])[0] for lk in liks))
    return cost, loglik


NOISE_TEST_LEVEL = 0.01
"""Family-wise level of :func:`choose_noise_model`'s tests (Bonferroni over its tests)."""


def choose_noise_model(spectra: Spectrum | Sequence[Spectrum], model: ShortPeriodModel,
                       fit: FitResult, *, level: float = NOISE_TEST_LEVEL,
                       frequencies_per_band: int = 12) -> tuple[str, str]:
    r"""The honest noise model for these data, from the residual of a fit.

    The rule: ``"white"`` when the residual of every output of every maneuver
    passes the whiteness test and the cross-output coherence of the residual
    is insignificant; ``"bands-correlated"`` when the coherence is significant
    (with two or more outputs); otherwise, a coloured residual alone, ``"bands"``.
    The tests, on the sub-bands of :func:`~downwash.likelihood.bands.band_starts`
    (``frequencies_per_band`` each, K bands), at family-wise level ``level``
    (Bonferroni over all tests; 1% by default):

    whiteness, per output
        The likelihood ratio of K band levels against one,
        :math:`T = 2[N\log(Q/N) - \sum_k N_k\log(Q_k/N_k)]`, Bartlett-corrected
        by :math:`1 + (\sum_k 1/N_k - 1/N)/(6(K-1))`, against
        :math:`\chi^2_{K-1}`.
    coherence, per maneuver
        The likelihood ratio of independence of the p complex outputs in each
        band, :math:`-\sum_k (2N_k - p)\log(\det R_k / \prod_o R_{k,oo})`,
        against :math:`\chi^2_{K p (p-1)}`.

    On simulated white complex noise the tests' false-alarm rates are 1.0%
    (whiteness) and 0.8% (coherence) at level 1% (20 000 draws, 60 frequencies).

    Parameters
    ----------
    spectra : Spectrum or sequence of Spectrum
        The maneuvers ``fit`` was fitted to.
    model : ShortPeriodModel
        The model fitted (kept for the signature's sake: the test reads the residual).
    fit : FitResult
        A fit of ``model`` to ``spectra`` (any noise model; its residual is tested).
    level : float
        Family-wise false-alarm rate.
    frequencies_per_band : int
        Frequencies per sub-band of the tests.

    Returns
    -------
    (str, str)
        The noise model's name and the reason, in words.
    """
    if isinstance(spectra, Spectrum):
        spectra = [spectra]
    colour, coherence = [], []
    for spec, r in zip(spectra, fit.residuals(), strict=True):
        colour += [(spec.name, o, _colour_p_value(r[i], frequencies_per_band))
                   for i, o in enumerate(spec.output_names)]
        if r.shape[0] >= 2:
            coherence.append((spec.name, _coherence_p_value(r, frequencies_per_band)))
    n_tests = max(1, len(colour) + len(coherence))
    cut = level / n_tests
    coloured = [f"{o} of {n} (p = {pv:.2g})" for n, o, pv in colour if pv < cut]
    coherent = [f"{n} (p = {pv:.2g})" for n, pv in coherence if pv < cut]
    if coherent:
        return "bands-correlated", ("the residual's outputs are coherent in "
                                    + ", ".join(coherent) + f" (level {level:g}, "
                                    f"{n_tests} tests)")
    if coloured:
        return "bands", ("the residual is coloured: " + ", ".join(coloured)
                         + f"; its outputs are not coherent (level {level:g}, {n_tests} tests)")
    return "white", (f"the residual passes the whiteness test in every output and its "
                     f"outputs are not coherent (level {level:g}, {n_tests} tests)")


def _colour_p_value(r: np.ndarray, per_band: int) -> float:
    """p-value of one output's residual ``(nf,)`` under one level over all sub-bands."""
    starts = band_starts(r.size, per_band)
    if starts.size < 2:
        return 1.0
    n = np.diff(np.append(starts, r.size))
    sq = np.abs(r) ** 2
    q, qk = sq.sum(), np.add.reduceat(sq, starts)
    stat = 2.0 * (r.size * np.log(q / r.size) - np.sum(n * np.log(qk / n)))
    bartlett = 1.0 + (np.sum(1.0 / n) - 1.0 / r.size) / (6.0 * (n.size - 1))
    return float(special.chdtrc(n.size - 1, stat / bartlett))


def _coherence_p_value(r: np.ndarray, per_band: int) -> float:
    """p-value of independence of the outputs of a residual ``(p, nf)``, band by band."""
    p, nf = r.shape
    starts = band_starts(nf, max(per_band, 3 * p))
    n = np.diff(np.append(starts, nf))
    outer = r[:, None, :] * r[None, :, :].conj()
    big_r = np.moveaxis(np.add.reduceat(outer, starts, axis=-1), -1, 0)
    log_lam = (np.linalg.slogdet(big_r)[1]
               - np.log(np.diagonal(big_r, axis1=1, axis2=2).real).sum(-1))
    stat = -float(np.sum((2.0 * n - p) * log_lam))
    return float(special.chdtrc(n.size * p * (p - 1), stat))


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
    def objective(r: FitResult) -> float:
        if not np.isfinite(r.loglik):
            return -np.inf
        values = r.values
        penalty = sum(((values[n] - m) / sd) ** 2 for n, (m, sd) in (prior or {}).items())
        return r.loglik - 0.5 * penalty

    scores = [objective(r) for r in results]
    best = int(np.argmax(scores))
    if scores[best] <= scores[0] + SAME_OPTIMUM:
        return results[0]  # the same optimum (a flat ridge): keep the first start's
    log.info("fit: the best of %d starts (log-likelihoods %s)", len(results),
             ", ".join(f"{v:.6g}" for v in scores))
    return results[best]


SAME_OPTIMUM = 0.05
"""Log-likelihood difference below which :func:`best_fit` treats two fits as one optimum
(and keeps the first start's, so that a flat ridge does not move the answer along it)."""


def prior_terms(prior: Mapping[str, tuple[float, float]] | None, pmap: ParameterMap
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Prior means and precisions per free parameter (precision 0: no prior).

    Parameters
    ----------
    prior : mapping or None
        ``name -> (mean, sd)``: independent Gaussian priors on free parameters.
    pmap : ParameterMap
        The parameter map whose free parameters are meant.

    Returns
    -------
    mean, precision : ndarray
        ``(n_free,)`` each.

    Raises
    ------
    SettingsError
        For a prior on a parameter that is not free, or a non-finite mean or sd.
    """
    mean, precision = np.zeros(len(pmap.free)), np.zeros(len(pmap.free))
    for name, (m, sd) in (prior or {}).items():
        if name not in pmap.free:
            raise SettingsError(f"prior on {name!r}: not a free parameter of the model "
                                f"(free: {', '.join(pmap.free)})")
        if not (np.isfinite(m) and np.isfinite(sd) and sd > 0):
            raise SettingsError(f"prior on {name!r}: mean {m!r}, sd {sd!r}; give a finite "
                                "mean and a positive, finite sd")
        i = pmap.free.index(name)
        mean[i], precision[i] = float(m), 1.0 / float(sd) ** 2
    return mean, precision


_FD_STEP = float(np.sqrt(np.finfo(float).eps))
"""Relative forward-difference step of the fit's Jacobian (MINPACK's default)."""


def _penalised(residual_vector, jacobian, scale: np.ndarray, mean: np.ndarray,
               precision: np.ndarray):
    """``residual_vector`` and its ``jacobian`` extended by the Gaussian prior's rows.

    The least-squares cost ``|f|^2 / 2`` is half the negative log-likelihood
    ``sum |r|^2 / S``, so the prior ``(x - m)^2 / 2 s^2`` enters as the rows
    ``(x - m) / (s sqrt 2)`` (unchanged without a prior).
    """
    rows = np.flatnonzero(precision > 0)
    if rows.size == 0:
        return residual_vector, jacobian
    weight = np.sqrt(precision[rows] / 2.0)
    prior_jac = np.zeros((rows.size, scale.size))
    prior_jac[np.arange(rows.size), rows] = weight * scale[rows]

    def with_prior(z):
        return np.concatenate([residual_vector(z), weight * (z[rows] * scale[rows]
                                                             - mean[rows])])

    def jac_with_prior(z):
        return np.vstack([jacobian(z), prior_jac])

    return with_prior, jac_with_prior


def _collinear_parameters(fisher: np.ndarray, names: Sequence[str],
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
