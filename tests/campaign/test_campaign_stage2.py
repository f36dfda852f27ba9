"""Stage 2 of the campaign against closed forms: the normal-normal model by quadrature.

Stage-1 draws are made Gaussian by hand (``N(y_m, s_m^2)`` under a flat
stage-1 prior), so the campaign's population posterior is the normal-normal
random-effects model's: ``p(tau | y) ~ p(tau) |X^T W X|^-1/2 prod (s^2 +
tau^2)^-1/2 exp(-RSS_W / 2)`` with the coefficients integrated out, computed
on a fine grid. The sampler's posterior means and sds must match within their
Monte Carlo error (4 of its standard errors, from the effective sample size).
"""

from __future__ import annotations

import numpy as np
import pytest

from downwash.campaign import GibbsSettings, Population, run_gibbs
from downwash.campaign.stage1 import Stage1Draws
from downwash.priors import PopulationPrior


def _draws(y: np.ndarray, s: np.ndarray, n: int, rng) -> list[Stage1Draws]:
    out = []
    for m, (ym, sm) in enumerate(zip(y, s, strict=True)):
        phi = (ym + sm * rng.standard_normal(n))[:, None]
        out.append(Stage1Draws(label=f"m{m}", names=["P"], values=phi,
                               log_likelihood=np.zeros(n), log_prior_pooled=np.full(n, -3.0),
                               pooled=phi, ess={"P": float(n)}, converged=True, tree=None,
                               wall_time_s=0.0, stored=False))
    return out


def _quadrature(y, s, X, scale):
    """Posterior mean and sd of tau and of each coefficient (flat coefficients, half-normal)."""
    taus = np.linspace(1e-6, 2.0, 40001)
    v = s[None] ** 2 + taus[:, None] ** 2
    w = 1.0 / v
    lam = np.einsum("tm,mj,mk->tjk", w, X, X)
    h = np.einsum("tm,mj,m->tj", w, X, y)
    b = np.linalg.solve(lam, h[..., None])[..., 0]
    rss = np.sum(w * (y[None] - b @ X.T) ** 2, axis=1)
    logp = (-0.5 * (taus / scale) ** 2 - 0.5 * np.log(v).sum(1)
            - 0.5 * np.linalg.slogdet(lam)[1] - 0.5 * rss)
    p = np.exp(logp - logp.max())
    p /= np.trapezoid(p, taus)
    e_tau = np.trapezoid(p * taus, taus)
    sd_tau = np.sqrt(np.trapezoid(p * taus**2, taus) - e_tau**2)
    cov = np.linalg.inv(lam)
    e_b = np.trapezoid(p[:, None] * b, taus, axis=0)
    second = np.trapezoid(p[:, None] * (np.diagonal(cov, axis1=1, axis2=2) + b**2), taus, axis=0)
    return (e_tau, sd_tau), (e_b, np.sqrt(second - e_b**2))


def _check(run, y, s, X, scale):
    (e_tau, sd_tau), (e_b, sd_b) = _quadrature(y, s, X, scale)
    tau = run.sd[..., 0].ravel()
    mc = 4 * sd_tau / np.sqrt(run.ess["between_sd_P"])
    assert tau.mean() == pytest.approx(e_tau, abs=mc + 0.02 * e_tau)
    assert tau.std() == pytest.approx(sd_tau, rel=0.1)
    names = ["mean_P", *(f"trend_P_{v}" for v in ("x",))][:X.shape[1]]
    for j, name in enumerate(names):
        beta = run.beta[..., 0, j].ravel()
        mc = 4 * sd_b[j] / np.sqrt(run.ess[name])
        assert beta.mean() == pytest.approx(e_b[j], abs=mc + 0.01 * sd_b[j])
        assert beta.std() == pytest.approx(sd_b[j], rel=0.1)


SETTINGS = GibbsSettings(chains=4, warmup=100, iterations=800, max_iterations=800,
                         max_draws=1500, seed=2)


@pytest.mark.parametrize("between", [0.12, 0.0], ids=["scatter", "no-scatter"])
def test_population_matches_the_normal_normal_model(between):
    rng = np.random.default_rng(3)
    m = 8
    s = rng.uniform(0.05, 0.15, m)
    y = rng.normal(1.0, between, m) + s * rng.standard_normal(m)
    X = np.ones((m, 1))
    pop = Population(pooled=("P",), nuisance=(), priors={"P": PopulationPrior("P", "HalfNormal",
                                                                              0.3)},
                     by=(), reference={}, design=X)
    run = run_gibbs(_draws(y, s, 6000, rng), pop, SETTINGS)
    assert max(run.rhat.values()) < 1.02, run.message
    _check(run, y, s, X, 0.3)


def test_trend_matches_the_normal_normal_regression():
    rng = np.random.default_rng(5)
    m = 7
    x = np.linspace(-10.0, 10.0, m)
    s = rng.uniform(0.05, 0.1, m)
    y = 1.0 + 0.03 * x + rng.normal(0.0, 0.08, m) + s * rng.standard_normal(m)
    X = np.column_stack([np.ones(m), x])
    pop = Population(pooled=("P",), nuisance=(), priors={"P": PopulationPrior("P", "HalfNormal",
                                                                              0.3)},
                     by=("x",), reference={"x": 0.0}, design=X)
    run = run_gibbs(_draws(y, s, 6000, rng), pop, SETTINGS)
    _check(run, y, s, X, 0.3)


def test_same_seed_same_chain():
    rng = np.random.default_rng(1)
    s = np.full(4, 0.1)
    draws = _draws(np.array([0.9, 1.0, 1.1, 1.05]), s, 500, rng)
    pop = Population(pooled=("P",), nuisance=(), priors={"P": PopulationPrior("P", "HalfCauchy",
                                                                              0.2)},
                     by=(), reference={}, design=np.ones((4, 1)))
    quick = GibbsSettings(chains=2, warmup=10, iterations=50, max_iterations=50, seed=7)
    a, b = run_gibbs(draws, pop, quick), run_gibbs(draws, pop, quick)
    np.testing.assert_array_equal(a.beta, b.beta)
    np.testing.assert_array_equal(a.phi, b.phi)
    np.testing.assert_array_equal(a.index, b.index)


def _draws_nd(y: np.ndarray, s: np.ndarray, n: int, rng) -> list[Stage1Draws]:
    """Independent Gaussian draws of several pooled parameters per maneuver (``y``: (M, d))."""
    out = []
    names = [f"P{j}" for j in range(y.shape[1])]
    for m, (ym, sm) in enumerate(zip(y, s, strict=True)):
        phi = ym + sm * rng.standard_normal((n, ym.size))
        out.append(Stage1Draws(label=f"m{m}", names=names, values=phi,
                               log_likelihood=np.zeros(n), log_prior_pooled=np.full(n, -3.0),
                               pooled=phi, ess=dict.fromkeys(names, float(n)), converged=True,
                               tree=None, wall_time_s=0.0, stored=False))
    return out


def test_many_maneuvers_without_scatter_widen_their_kernels(monkeypatch):
    """Sixty maneuvers, four pooled parameters that do not scatter, 400 draws each: with
    Silverman's bandwidth few kernels carry each maneuver where the population holds it
    (least importance ESS 3.7: the campaign would warn); the warm-up widens them (least
    41.5) and the population stays as near the normal-normal model's answer as before
    (by quadrature, parameter by parameter, from the draws' own moments: measured 0.06-0.33
    of the posterior sd off, Silverman's alone 0.08-0.34; the chains' Monte Carlo error
    0.03), its sd within 15 % (measured at most 6 % too wide, Silverman's 12 %)."""
    import downwash.campaign.gibbs as gibbs
    from downwash.campaign.summary import MIN_IMPORTANCE_ESS

    rng = np.random.default_rng(11)
    m, d = 60, 4
    s = rng.uniform(0.05, 0.15, (m, d))
    y = 1.0 + s * rng.standard_normal((m, d))
    names = tuple(f"P{j}" for j in range(d))
    X = np.ones((m, 1))
    pop = Population(pooled=names, nuisance=(), priors={
        p: PopulationPrior(p, "HalfNormal", 0.3) for p in names}, by=(), reference={}, design=X)
    draws = _draws_nd(y, s, 400, rng)
    settings = GibbsSettings(chains=4, warmup=100, iterations=1200, max_iterations=1200,
                             max_draws=400, seed=4)
    run = run_gibbs(draws, pop, settings)
    monkeypatch.setattr(gibbs, "KISH_TARGET", 0.0)  # Silverman's alone, for comparison
    thin = run_gibbs(draws, pop, settings)
    assert np.min(thin.importance_ess) < MIN_IMPORTANCE_ESS  # the problem is there
    assert np.min(run.importance_ess) >= MIN_IMPORTANCE_ESS
    assert np.all(run.bandwidth >= thin.bandwidth) and np.any(run.bandwidth > thin.bandwidth)
    ybar = np.array([dr.pooled.mean(axis=0) for dr in draws])  # the draws' own moments
    sbar = np.array([dr.pooled.std(axis=0, ddof=1) for dr in draws])
    for j, p in enumerate(names):
        _, (e_b, sd_b) = _quadrature(ybar[:, j], sbar[:, j], X, 0.3)
        for r in (run, thin):
            beta = r.beta[..., j, 0].ravel()
            assert beta.mean() == pytest.approx(e_b[0], abs=0.5 * sd_b[0]), p
            assert beta.std() == pytest.approx(sd_b[0], rel=0.15), p
