r"""Stage 2: the campaign's joint posterior from the maneuvers' stage-1 draws.

The two-stage method of Lunn, Barrett, Sweeting and Thompson (2013, "Fully
Bayesian hierarchical modelling in two stages, with application to
meta-analysis", JRSS C 62(4)). Stage 1 sampled each maneuver's posterior
``pi_m(theta) ~ L_m(theta) p_1(theta)`` under the prior file's wide
``[parameters]`` prior ``p_1``. The campaign's joint posterior is

.. math::

    p(\theta_{1..M}, \beta, \tau \mid y) \propto \prod_m \frac{\pi_m(\theta_m)}
    {p_1(\phi_m)} \prod_P N(\phi_{mP} \mid \beta_P \cdot X_m, \tau_P^2)\;
    p(\beta)\, p(\tau)

(``phi`` the pooled components of ``theta``; the others keep ``p_1``).
Lunn et al. sample it by Metropolis-within-Gibbs, each maneuver's ``theta``
proposed from its own stage-1 draws (acceptance ``w(phi*) / w(phi)``, ``w =
N(phi | mu_m, tau) / p_1(phi)``), the population given the maneuvers. That
chain has the funnel of centred hierarchical models, made worse by the
draws being a finite set: where a derivative does not scatter (``tau``
below the maneuvers' own errors, the common case for repeats) the population
holds each maneuver to the few draws near its mean, and the chain crawls.
Measured on eight seed maneuvers with four of six derivatives without
scatter: R-hat 1.03-1.08 after 16000 sweeps, and an importance ESS of 11-34
draws per maneuver.

Here each ``pi_m`` (its pooled components) is the kernel density of its
draws: West's (1993) shrunk Gaussian kernels ``N(k_mj, H_m)``, the draws
pulled toward their mean so that the density keeps their mean and
covariance, ``H_m = h^2 Sigma_m`` with Silverman's ``h`` from the draws'
effective sample size (``h -> 0`` as the draws grow: the exact posterior in
the limit, as for Lunn et al.). With a kernel index ``j_m`` per maneuver
the maneuvers can be integrated out: ``k_{m j_m} ~ N(X_m beta, T + H_m)``,
``T = diag(tau^2)``, ``p_1`` taken at the kernel's draw. Each sweep then
draws

1. every maneuver's kernel from its exact discrete conditional,
   ``P(j) ~ N(k_mj | mu_m, T + H_m) / p_1(phi_mj)`` (all at once: they are
   independent given the population);
2. per pooled parameter, ``tau_P`` from its conditional given the kernels
   with ``beta_P`` integrated out (slice sampler in ``log tau``), then
   ``beta_P`` (population mean and trends) from its Gaussian conditional
   (conjugate normal regression; flat or Normal priors); the other
   parameters enter through the kernels' correlations ``H_m``.

Each kept sweep draws the maneuvers' pooled parameters from kernel times
population, ``N(V (H^-1 k_j + T^-1 mu), V)``, ``V = (H^-1 + T^-1)^-1``; their
other quantities (nuisance parameters, noise levels, log-likelihood) are
those of the kernel's draw. No likelihood is evaluated in stage 2: a sweep
costs one pass over the maneuvers' kernels (at most ``max_draws`` each),
linear in maneuvers. Several chains run side by side (vectorised) for
R-hat; the run is extended until the population's R-hat and effective
sample sizes pass, or ``max_iterations``. On the same campaign: R-hat 1.003
and ESS 800-8000 after 2000 sweeps, importance ESS 160-370.
"""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from downwash.campaign.population import Population
from downwash.campaign.stage1 import Stage1Draws
from downwash.errors import SettingsError

__all__ = ["MIN_ESS", "RHAT_MAX", "GibbsRun", "GibbsSettings", "run_gibbs"]

log = logging.getLogger(__name__)

RHAT_MAX = 1.01
"""Largest rank-normalised R-hat of a population quantity for convergence."""

MIN_ESS = 400.0
"""Least bulk effective sample size of a population quantity for convergence."""

KISH_TARGET = 50.0
"""Kernels that should carry each maneuver's conditional (Kish size); fewer: wider kernels.

Where a derivative does not scatter, the population holds every maneuver
near one point, ever nearer as maneuvers are added (its sd shrinks as one
over their root), and with Silverman's bandwidth a handful of kernels carry
each maneuver there: at 50 seed maneuvers the least Kish size was 1-20 and
the campaign warned on most maneuvers. Wider kernels (towards the Gaussian
of the draws' mean and covariance, which the shrinkage keeps) smooth the
density where it is evaluated. Measured on forty simulated campaigns of 50
maneuvers (benchmarks/RESULTS.md): the least importance ESS of a campaign went
from 1.4-21 to 32 or more, the population means' calibration stayed (RMS error
0.88-1.16 of their sd against 0.92-1.17), stage 2 took 31.3 s against 30.6 s."""

MAX_BANDWIDTH = 0.95
"""Largest kernel bandwidth (1 would put every kernel at the draws' mean)."""

WIDEN_ROUNDS = 2
"""Most warm-up blocks run again after widening kernels."""


@dataclass(frozen=True)
class GibbsSettings:
    """Settings of the stage-2 sampler.

    Parameters
    ----------
    chains : int
        Chains run side by side (for R-hat).
    warmup : int
        Sweeps discarded at the start of each chain.
    iterations : int
        Sweeps kept per chain in the first block; the run grows by half
        until converged or ``max_iterations``.
    max_iterations : int
        Most sweeps kept per chain.
    max_draws : int
        Most stage-1 draws of a maneuver used (evenly spaced among them).
    keep : int
        Most draws stored per chain (the kept sweeps are thinned to it).
    seed : int
        Seed (the same seed gives the same chain, bit for bit).
    """

    chains: int = 4
    warmup: int = 200
    iterations: int = 1000
    max_iterations: int = 8000
    max_draws: int = 2000
    keep: int = 1000
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("chains", "iterations", "max_iterations", "max_draws", "keep"):
            if int(getattr(self, name)) < 1:
                raise SettingsError(f"{name}: {getattr(self, name)} must be at least 1")
        if int(self.warmup) < 0:
            raise SettingsError(f"warmup: {self.warmup} must be >= 0")
        if self.chains < 2:
            raise SettingsError(f"chains: {self.chains}; R-hat needs at least 2")


@dataclass
class GibbsRun:
    """The stored draws of stage 2 and its convergence facts.

    Attributes
    ----------
    index : ndarray
        ``(chain, draw, maneuver)``: the stage-1 draw whose kernel each maneuver's
        pooled parameters were drawn from (its other quantities are that draw's).
    phi : ndarray
        ``(chain, draw, maneuver, parameter)``: each maneuver's pooled parameters.
    beta : ndarray
        ``(chain, draw, parameter, coefficient)``: population mean, then trends.
    sd : ndarray
        ``(chain, draw, parameter)``: between-maneuver sds.
    predictive : ndarray
        ``(chain, draw, parameter)``: a new maneuver at the reference condition.
    acceptance : ndarray
        ``(maneuver,)``: fraction of kept sweeps in which the maneuver's kernel
        changed.
    importance_ess : ndarray
        ``(maneuver,)``: the effective number of its stage-1 draws that carry
        each maneuver under the population (median over kept sweeps of the
        kernel weights' Kish size, times the draws' efficiency ESS / number).
    bandwidth : ndarray
        ``(maneuver,)``: the kernels' ``h``.
    n_iterations : int
        Sweeps kept per chain (before thinning).
    thin : int
        Thinning of the stored draws.
    rhat, ess : dict
        Population quantity -> R-hat, bulk effective sample size (all kept sweeps).
    converged : bool
    message : str
    wall_time_s : float
    """

    index: np.ndarray
    phi: np.ndarray
    beta: np.ndarray
    sd: np.ndarray
    predictive: np.ndarray
    acceptance: np.ndarray
    n_iterations: int
    thin: int
    importance_ess: np.ndarray | None = None
    bandwidth: np.ndarray | None = None
    rhat: dict[str, float] = field(default_factory=dict)
    ess: dict[str, float] = field(default_factory=dict)
    converged: bool = False
    message: str = ""
    wall_time_s: float = 0.0


class _Sampler:
    """The state and the updates of the stage-2 chains (module docstring)."""

    def __init__(self, draws: Sequence[Stage1Draws], population: Population,
                 settings: GibbsSettings) -> None:
        self.X = population.design
        self.n_m, self.k = self.X.shape
        self.d = len(population.pooled)
        self.C = int(settings.chains)
        self.population = population
        self.rng = np.random.default_rng(settings.seed)
        self._kernels(draws, int(settings.max_draws))
        self.ess = [dr.ess for dr in draws]
        self.sd_prior = _SdPrior(population)
        self.prec0, self.mean0 = population.prior_precision()
        self.h0 = np.einsum("dij,dj->di", self.prec0, self.mean0)
        self.xx = np.einsum("mj,mk->mjk", self.X, self.X)
        self.width = np.ones(self.d)   # slice width in log tau (tuned in the warm-up)
        self._start(draws)

    def _kernels(self, draws: Sequence[Stage1Draws], max_draws: int) -> None:
        """Each maneuver's stage-1 posterior of the pooled parameters as a kernel density.

        West's (1993) shrunk Gaussian kernels: the draws pulled toward their mean
        by ``a = sqrt(1 - h^2)``, each given the covariance ``H = h^2 Sigma``
        (``Sigma`` the draws' covariance), so that the density keeps their mean
        and covariance exactly; ``h`` by Silverman's rule from the draws'
        effective sample size. At most ``max_draws`` draws, evenly spaced.
        """
        d = self.d
        self.select = [np.unique(np.linspace(0, dr.n_draws - 1, min(dr.n_draws, max_draws)
                                             ).astype(np.int64)) for dr in draws]
        self.counts = np.array([sel.size for sel in self.select])
        n_max = int(self.counts.max())
        self.kern = np.zeros((self.n_m, n_max, d))
        self.lp1 = np.full((self.n_m, n_max), np.inf)   # padding: weight 0
        self.h_cov = np.empty((self.n_m, d, d))
        self.h_inv = np.empty((self.n_m, d, d))
        self.bandwidth = np.empty(self.n_m)
        self._draws = []
        for m, (dr, sel) in enumerate(zip(draws, self.select, strict=True)):
            n_eff = max(2.0, min(dr.ess.values()))
            cov = np.cov(dr.pooled.T).reshape(d, d)
            cov += np.diag(1e-12 * np.maximum(np.diag(cov), 1e-300))
            self._draws.append((dr.pooled[sel], dr.pooled.mean(axis=0), cov))
            self.lp1[m, :sel.size] = dr.log_prior_pooled[sel]
            self.set_bandwidth(m, min(0.9, (4.0 / (d + 2)) ** (1.0 / (d + 4))
                                      * n_eff ** (-1.0 / (d + 4))))

    def set_bandwidth(self, m: int, h: float) -> None:
        """Maneuver ``m``'s kernels with bandwidth ``h`` (West's shrinkage, its draws' moments)."""
        chosen, mean, cov = self._draws[m]
        shrink = np.sqrt(1.0 - h * h)
        self.kern[m, :chosen.shape[0]] = shrink * chosen + (1.0 - shrink) * mean
        self.h_cov[m] = h * h * cov
        self.h_inv[m] = np.linalg.inv(self.h_cov[m])
        self.bandwidth[m] = h

    def widen(self, kish: np.ndarray) -> bool:
        """Widen the kernels of the maneuvers fewer than :data:`KISH_TARGET` kernels carry.

        ``kish``: each maneuver's Kish size over the last sweeps. The
        bandwidth grows by ``(target / kish) ** (1 / 3)`` (the kernels within
        reach of a point grow about as ``h ** d0``, ``d0`` the derivatives
        that do not scatter; three of the seed campaigns' six), at most to
        :data:`MAX_BANDWIDTH`. Returns whether any changed.
        """
        target = np.minimum(KISH_TARGET, 0.25 * self.counts)
        low = (kish < target) & (self.bandwidth < MAX_BANDWIDTH)
        for m in np.flatnonzero(low):
            factor = (target[m] / max(kish[m], 1.0)) ** (1.0 / 3.0)
            self.set_bandwidth(int(m), float(min(MAX_BANDWIDTH, self.bandwidth[m] * factor)))
        return bool(low.any())

    def _start(self, draws: Sequence[Stage1Draws]) -> None:
        """Overdispersed starts: each chain's kernels drawn at random, its population from them."""
        means = np.array([dr.pooled.mean(axis=0) for dr in draws])
        widths = np.sqrt(np.mean([np.diag(h) for h in self.h_cov], axis=0))
        spread = means.std(axis=0, ddof=1)
        self.tau = np.maximum(spread, widths) * np.exp(0.5 * self.rng.standard_normal(
            (self.C, self.d)))
        self.idx = (self.rng.random((self.C, self.n_m)) * self.counts).astype(np.int64)
        self.move_population()

    # ---- 1: each maneuver's kernel given the population
    def weights(self) -> np.ndarray:
        """``w_mj ~ N(k_mj | mu_m, T + H_m) / p_1(phi_mj)``, each maneuver's largest 1."""
        mu = np.einsum("cdk,mk->cmd", self.beta, self.X)
        cov = self.h_cov[None] + (self.tau**2)[:, None, :, None] * np.eye(self.d)
        linv = np.linalg.inv(np.linalg.cholesky(cov))
        # single precision for the whitened residuals: they are O(1-10) (the kernels
        # about the population, in its sd), so a weight's log is off by ~1e-6 at most
        diff = (self.kern[None] - mu[:, :, None, :]).astype(np.float32)
        z = np.matmul(diff, np.swapaxes(linv, -1, -2).astype(np.float32))
        logw = -0.5 * np.einsum("cmnd,cmnd->cmn", z, z) - self.lp1[None]
        logw -= logw.max(axis=-1, keepdims=True)
        # single precision for the exponentials (relative 1e-7 in a weight; twice as fast)
        return np.exp(logw.astype(np.float32))

    def move_kernels(self) -> None:
        """Draw each maneuver's kernel from its discrete conditional (inverse CDF)."""
        self.w = self.weights()
        cdf = np.cumsum(self.w, axis=-1)
        u = self.rng.random((self.C, self.n_m, 1)) * cdf[..., -1:]
        self.idx = np.minimum(np.sum(cdf < u, axis=-1), self.counts[None] - 1)

    # ---- 2: each parameter's population given the kernels, the maneuvers integrated out
    def _conditional(self, p: int, centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``y_mp``, ``c_mp``: ``k_mp`` given the other components is ``N(X beta_p, tau_p^2 + c)``.

        ``k_m ~ N(mu_m, T + H_m)`` with the maneuver integrated out; given the
        other components ``-p`` (their own population fixed), component ``p``
        is normal with variance ``tau_p^2 + c_mp`` about ``X_m beta_p + r_mp``.
        """
        rest = [i for i in range(self.d) if i != p]
        if not rest:
            return centre[..., 0], np.broadcast_to(self.h_cov[:, 0, 0], centre.shape[:2])
        mu = np.einsum("cdk,mk->cmd", self.beta, self.X)
        s_rr = (self.h_cov[:, rest][:, :, rest][None]
                + (self.tau[:, rest] ** 2)[:, None, :, None] * np.eye(len(rest)))
        h_pr = self.h_cov[:, p, rest]                                      # (M, d-1)
        gain = np.linalg.solve(s_rr, np.broadcast_to(h_pr[None, ..., None],
                                                     (*s_rr.shape[:-1], 1)))[..., 0]
        r = np.sum(gain * (centre[..., rest] - mu[..., rest]), axis=-1)
        c = self.h_cov[None, :, p, p] - np.sum(gain * h_pr[None], axis=-1)
        return centre[..., p] - r, np.maximum(c, 1e-300)

    def _beta_posterior(self, p: int, tau: np.ndarray, y: np.ndarray, c: np.ndarray):
        """``Lambda``, ``h`` and the weights of ``beta_p | tau_p``, vectorised over chains."""
        w = 1.0 / (tau[:, None] ** 2 + c)                                  # (C, M)
        lam = np.einsum("cm,mjk->cjk", w, self.xx) + self.prec0[p]
        h = (w * y) @ self.X + self.h0[p]
        return lam, h, w

    def _log_tau(self, p: int, u: np.ndarray, *, y: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Log density of ``u = log tau_p`` given the kernels, ``beta_p`` integrated out."""
        tau = np.exp(u)
        v = tau[:, None] ** 2 + c                                          # (C, M)
        w = 1.0 / v
        if self.k == 1:  # the population mean alone: scalars
            lam = w.sum(axis=-1) + self.prec0[p, 0, 0]
            h = np.einsum("cm,cm->c", w, y) + self.h0[p, 0]
            quad = np.einsum("cm,cm->c", w, y * y) - h * h / lam
            return (-0.5 * np.log(v).sum(axis=-1) - 0.5 * np.log(lam) - 0.5 * quad
                    + self.sd_prior.one(p, tau) + u)
        else:
            lam, h, _ = self._beta_posterior(p, tau, y, c)
            sol = np.linalg.solve(lam, h[..., None])[..., 0]
            _, logdet = np.linalg.slogdet(lam)
            quad = np.sum(w * y * y, axis=-1) - np.sum(h * sol, axis=-1)
        return (0.5 * np.sum(np.log(w), axis=-1) - 0.5 * logdet - 0.5 * quad
                + self.sd_prior.one(p, tau) + u)

    def move_population(self) -> None:
        """Gibbs over the parameters: ``tau_p`` (``beta_p`` integrated out), then ``beta_p``."""
        centre = self.kern[np.arange(self.n_m)[None, :], self.idx]          # (C, M, d)
        if not hasattr(self, "beta"):
            self.beta = np.zeros((self.C, self.d, self.k))
            self.beta[..., 0] = centre.mean(axis=1)
        for p in range(self.d):
            y, c = self._conditional(p, centre)
            u = _slice(np.log(self.tau[:, p]), functools.partial(self._log_tau, p, y=y, c=c),
                       self.rng, width=float(self.width[p]))
            self.tau[:, p] = np.exp(u)
            lam, h, _ = self._beta_posterior(p, self.tau[:, p], y, c)
            cov = np.linalg.inv(lam)
            mean = np.einsum("cjk,ck->cj", cov, h)
            chol = np.linalg.cholesky(0.5 * (cov + np.swapaxes(cov, -1, -2)))
            self.beta[:, p] = mean + np.einsum("cjk,ck->cj", chol,
                                               self.rng.standard_normal(mean.shape))

    def sweep(self) -> None:
        self.move_kernels()
        self.move_population()

    # ---- what is kept
    def maneuvers(self) -> np.ndarray:
        """Each maneuver's pooled parameters given its kernel and the population ``(C, M, d)``.

        ``N(V (H^-1 k_j + T^-1 mu), V)``, ``V = (H^-1 + T^-1)^-1``, ``T = diag(tau^2)``.
        """
        centre = self.kern[np.arange(self.n_m)[None, :], self.idx]
        mu = np.einsum("cdk,mk->cmd", self.beta, self.X)
        t_inv = 1.0 / self.tau**2
        cov = np.linalg.inv(self.h_inv[None] + t_inv[:, None, :, None] * np.eye(self.d))
        cov = 0.5 * (cov + np.swapaxes(cov, -1, -2))
        mean = np.einsum("cmij,cmj->cmi", cov,
                         np.einsum("mij,cmj->cmi", self.h_inv, centre) + t_inv[:, None] * mu)
        z = self.rng.standard_normal(mean.shape)
        return mean + np.einsum("cmij,cmj->cmi", np.linalg.cholesky(cov), z)

    def kish(self) -> np.ndarray:
        """Kish effective number of each maneuver's kernels under the population ``(C, M)``."""
        w = self.w.astype(np.float64)
        return w.sum(axis=-1) ** 2 / np.sum(w * w, axis=-1)

    def predict(self) -> np.ndarray:
        return self.beta[..., 0] + self.tau * self.rng.standard_normal(self.tau.shape)

    def stored_index(self) -> np.ndarray:
        """The kernels as indices into each maneuver's stage-1 draws, ``(C, M)``."""
        return np.stack([sel[self.idx[:, m]] for m, sel in enumerate(self.select)], axis=1)


class _SdPrior:
    """Log prior density of the between-maneuver sds, vectorised over parameters."""

    def __init__(self, population: Population) -> None:
        pr = [population.priors[p] for p in population.pooled]
        self.scale = np.array([p.scale for p in pr], dtype=float)
        self.cauchy = np.array([p.between_sd == "HalfCauchy" for p in pr])

    def __call__(self, sd: np.ndarray) -> np.ndarray:
        z = sd / self.scale
        return np.where(self.cauchy, -np.log1p(z * z), -0.5 * z * z) - np.log(self.scale)

    def one(self, p: int, sd: np.ndarray) -> np.ndarray:
        """The density of parameter ``p``'s sd alone (up to a constant)."""
        z = sd / self.scale[p]
        return -np.log1p(z * z) if self.cauchy[p] else -0.5 * z * z


def _slice(x0: np.ndarray, logf, rng: np.random.Generator, width: float = 1.0,
           max_out: int = 30, max_shrink: int = 60) -> np.ndarray:
    """One slice-sampling update of every element of ``x0`` (independent targets, vectorised).

    Stepping out then shrinkage (Neal 2003), ``logf`` evaluated elementwise on
    whole arrays.
    """
    logy = logf(x0) - rng.exponential(size=x0.shape)
    lo = x0 - width * rng.random(x0.shape)
    hi = lo + width
    for _ in range(max_out):
        out = logf(lo) > logy
        if not out.any():
            break
        lo = np.where(out, lo - width, lo)
    for _ in range(max_out):
        out = logf(hi) > logy
        if not out.any():
            break
        hi = np.where(out, hi + width, hi)
    x1 = x0.copy()
    todo = np.ones(x0.shape, dtype=bool)
    for _ in range(max_shrink):
        prop = lo + (hi - lo) * rng.random(x0.shape)
        ok = todo & (logf(prop) > logy)
        x1 = np.where(ok, prop, x1)
        todo &= ~ok
        if not todo.any():
            break
        below = prop < x0
        lo = np.where(todo & below, prop, lo)
        hi = np.where(todo & ~below, prop, hi)
    return x1


def _diagnostics(beta: np.ndarray, sd: np.ndarray, population: Population
                 ) -> tuple[dict[str, float], dict[str, float]]:
    """R-hat and bulk ESS of every population quantity (``(chain, draw)`` arrays)."""
    import arviz_stats as az  # R-hat and ESS; loaded with the result trees

    rhat, ess = {}, {}
    for i, p in enumerate(population.pooled):
        series = {f"mean_{p}": beta[:, :, i, 0], f"between_sd_{p}": sd[:, :, i]}
        for j, v in enumerate(population.by, start=1):
            series[f"trend_{p}_{v}"] = beta[:, :, i, j]
        for name, x in series.items():
            rhat[name] = float(az.rhat(x))
            ess[name] = float(az.ess(x, method="bulk"))
    return rhat, ess


def _warm_up(s: _Sampler, sweeps: int) -> None:
    """Run the warm-up sweeps, widening thin kernels, then set the slice widths.

    After the block of ``sweeps`` the maneuvers whose conditional is carried
    by fewer than :data:`KISH_TARGET` kernels (median Kish size over the
    block's second half) get wider kernels (:meth:`_Sampler.widen`) and a
    block half as long follows, at most :data:`WIDEN_ROUNDS` times. Each slice width
    is then twice the spread of ``log tau`` over the last block's second half.
    Both are fixed afterwards: the kept chain samples one fixed kernel
    density's joint posterior.
    """
    for round_ in range(WIDEN_ROUNDS + 1):
        u, kish = [], []
        block = sweeps if round_ == 0 else max(20, sweeps // 2)
        for n in range(block):
            s.sweep()
            if n >= block // 2:
                u.append(np.log(s.tau))
                kish.append(s.kish())
        if not kish or round_ == WIDEN_ROUNDS or not s.widen(
                np.median(np.concatenate(kish), axis=0)):
            break
    if len(u) > 10:
        spread = np.std(np.concatenate(u), axis=0)
        s.width = np.clip(2.0 * spread, 0.05, 5.0)


def run_gibbs(draws: Sequence[Stage1Draws], population: Population,
              settings: GibbsSettings | None = None) -> GibbsRun:
    """Sample the campaign's joint posterior from the maneuvers' stage-1 draws.

    Parameters
    ----------
    draws : sequence of Stage1Draws
        Each maneuver's stage-1 draws, in the population's maneuver order.
    population : Population
        The population model (pooled parameters, priors, trend design).
    settings : GibbsSettings, optional
        Chains, warmup, iterations, seed.

    Returns
    -------
    GibbsRun
    """
    settings = settings or GibbsSettings()
    start = time.perf_counter()
    s = _Sampler(draws, population, settings)
    _warm_up(s, int(settings.warmup))
    chain = _Chain(s, settings)
    while True:
        chain.extend()
        rhat, ess = _diagnostics(chain.beta(), chain.sd(), population)
        ok = max(rhat.values()) <= RHAT_MAX and min(ess.values()) >= MIN_ESS
        if ok or chain.done >= settings.max_iterations:
            break
        log.info("stage 2: extending to %d sweeps per chain (R-hat %.3f, ESS %.0f)",
                 chain.next_target(), max(rhat.values()),
                 min(ess.values()))
    worst_r = max(rhat, key=rhat.get)
    worst_e = min(ess, key=ess.get)
    message = (f"{'converged' if ok else 'NOT converged'}: {s.C} chains x {chain.done} "
               f"sweeps; largest R-hat {rhat[worst_r]:.3f} ({worst_r}), least ESS "
               f"{ess[worst_e]:.0f} ({worst_e})")
    return chain.result(rhat=rhat, ess=ess, converged=ok, message=message,
                        wall_time_s=time.perf_counter() - start)


class _Chain:
    """The kept sweeps: the population every sweep, the maneuvers every ``stride``-th.

    The maneuvers (their draws ``(C, M, d)``) are kept at sweeps ``n`` with
    ``(n + 1) % stride == 0``; when the run is extended the stride doubles and
    every second kept entry goes, so at most about ``keep`` stay per chain.
    """

    def __init__(self, s: _Sampler, settings: GibbsSettings) -> None:
        self.s, self.settings = s, settings
        self.done = 0
        self.stride = max(1, -(-int(settings.iterations) // int(settings.keep)))
        self.pop: dict[str, list] = {"beta": [], "sd": [], "pred": []}
        self.man: dict[str, list] = {"idx": [], "phi": [], "kish": []}

    def extend(self) -> None:
        s = self.s
        target = self.next_target()
        while self.done and -(-target // self.stride) > int(self.settings.keep):
            self.stride *= 2
            self.man = {k: v[1::2] for k, v in self.man.items()}
        for n in range(self.done, target):
            store = (n + 1) % self.stride == 0
            s.sweep()
            self.pop["beta"].append(s.beta.copy())
            self.pop["sd"].append(s.tau.copy())
            self.pop["pred"].append(s.predict())
            if store:
                self.man["idx"].append(s.stored_index().astype(np.int32))
                self.man["phi"].append(s.maneuvers())
                self.man["kish"].append(s.kish())
        self.done = target

    def next_target(self) -> int:
        """Sweeps per chain after the next extension: the first block, then half as many again.

        Growing by half (not doubling) stops nearer the sweeps the convergence
        test needs: at 50 maneuvers doubling from 2000 gave 4000 sweeps and
        twice the effective draws asked for.
        """
        if self.done == 0:
            return int(self.settings.iterations)
        return min(self.done + max(1, self.done // 2), int(self.settings.max_iterations))

    def beta(self) -> np.ndarray:
        return np.stack(self.pop["beta"], axis=1)

    def sd(self) -> np.ndarray:
        return np.stack(self.pop["sd"], axis=1)

    def result(self, **facts) -> GibbsRun:
        s, k = self.s, self.stride
        idx = np.stack(self.man["idx"], axis=1)
        moved = np.mean(idx[:, 1:] != idx[:, :-1], axis=(0, 1)) if idx.shape[1] > 1 else \
            np.zeros(s.n_m)
        efficiency = np.minimum(1.0, np.array([min(dr_ess.values()) / n for dr_ess, n in
                                               zip(s.ess, s.counts, strict=True)]))
        kish = np.median(np.stack(self.man["kish"]).reshape(-1, s.n_m), axis=0)
        return GibbsRun(index=idx, phi=np.stack(self.man["phi"], axis=1),
                        beta=self.beta()[:, k - 1::k], sd=self.sd()[:, k - 1::k],
                        predictive=np.stack(self.pop["pred"], axis=1)[:, k - 1::k],
                        acceptance=moved, n_iterations=self.done, thin=k,
                        importance_ess=kish * efficiency, bandwidth=s.bandwidth.copy(),
                        **facts)
