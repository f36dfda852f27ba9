"""The sandwich test (:mod:`downwash.estimation.sandwich_test`) against independent answers.

* Its simulated null distribution (linearised, residuals drawn under the noise
  model) against the brute-force one: records simulated in the time domain
  from the fitted aircraft with the fitted noise levels, each fitted again.
* Its p-values on clean records (the model and the noise model right) against
  the uniform distribution, and its false alarms against the level.
* Its power where the noise model is wrong (a turbulent record fitted white).
* ``sample --robust auto`` adjusts exactly where the test rejects, and the
  summary and the corner plot say so.
"""

import numpy as np
import pytest
from scipy import stats

from downwash.aircraft import SEED_TRUTH, builtin_aircraft
from downwash.estimation import fit
from downwash.estimation.information import cluster_leverage, cluster_meats, cluster_robust_meat
from downwash.estimation.sandwich_test import ROBUST_LEVEL, adjustment_sentence, sandwich_test
from downwash.models import build_model
from downwash.posterior import sample_posterior
from downwash.priors import default_prior
from downwash.simulation import simulate
from downwash.spectra import record_spectrum

AC, FC = builtin_aircraft("seed")
MODEL = build_model("quasi-steady", AC, FC)
TRUTH = {p: SEED_TRUTH[p] for p in MODEL.parameter_names}
BAND = (0.4, 10.0)


def _fit(truth=TRUTH, seed=0, turbulence=None, noise_model="white"):
    rec = simulate(MODEL, truth, input="3211", duration=20.0, dt=0.02, noise="realistic",
                   seed=seed, turbulence=turbulence)
    return fit(record_spectrum(rec, BAND), MODEL, noise_model=noise_model)


def test_batched_meat_is_the_single_one():
    res = _fit(seed=3)
    rng = np.random.default_rng(1)
    k, p, nf = len(res.free), 3, 12
    jac = [rng.standard_normal((k, p, nf)) + 1j * rng.standard_normal((k, p, nf))]
    res_w = [rng.standard_normal((4, p, nf)) + 1j * rng.standard_normal((4, p, nf))]
    batch = cluster_meats(cluster_leverage(jac),
                          [np.concatenate([r.real, r.imag], axis=1).transpose(0, 2, 1)
                           for r in res_w])
    for d in range(4):
        np.testing.assert_allclose(batch[d], cluster_robust_meat(jac, [res_w[0][d]]),
                                   rtol=1e-12)


@pytest.mark.slow
def test_p_values_on_clean_records_are_calibrated():
    """40 records flown with the model and noise the fit assumes, each fitted and tested.

    The refits are the brute-force null the test's simulation approximates
    (linearised, levels re-estimated): their statistics' median agrees with the
    simulated median, and their p-values are not smaller than uniform ones
    (measured: the simulated null's upper tail is a little wider than the
    refits', so the test errs on the side of not adjusting).
    """
    tests = [sandwich_test(_fit(seed=s)) for s in range(40)]
    p = np.array([t.p_value for t in tests])
    statistic = np.array([t.statistic for t in tests])
    simulated_median = np.mean([t.null_quantiles[0] for t in tests])
    median_se = 1.253 * np.std(statistic) / np.sqrt(statistic.size)
    assert abs(np.median(statistic) - simulated_median) < 3 * median_se, (
        np.median(statistic), simulated_median)
    assert stats.kstest(p, "uniform", alternative="greater").pvalue > 0.01, np.sort(p)
    # binomial(40, 0.05) reaches 7 with probability 0.004, binomial(40, 0.01) 3 with 0.008
    assert np.count_nonzero(p < 0.05) <= 6 and np.count_nonzero(p < ROBUST_LEVEL) <= 2


def test_a_white_noise_model_on_a_turbulent_record_is_rejected():
    res = _fit(seed=0, turbulence="moderate")
    test = sandwich_test(res)
    assert test.p_value < ROBUST_LEVEL, test
    assert test.statistic > test.null_quantiles[2]


def test_same_fit_same_p_value_and_nothing_tested_without_a_sandwich():
    res = _fit(seed=2)
    assert sandwich_test(res).p_value == sandwich_test(res).p_value
    empty = sandwich_test(type(res)(**{**res.__dict__, "covariance_corrected": None}))
    assert np.isnan(empty.p_value) and empty.tested == ()


def test_auto_adjusts_where_the_test_rejects_and_says_so():
    res = _fit(seed=0, turbulence="moderate")
    prior = default_prior(MODEL)
    run = sample_posterior(res.likelihoods[0].spectrum, MODEL, prior, seed=1, max_steps=300,
                           fit_result=res)
    attrs = run.tree.attrs
    assert attrs["likelihood_adjustment"] == "curvature"
    assert attrs["robust_p_value"] == pytest.approx(sandwich_test(res).p_value)
    sentence = adjustment_sentence("curvature", attrs["robust_ratio"], attrs["robust_p_value"])
    assert "rejects" in sentence and "curvature-adjusted" in sentence
    from downwash.results import plot_corner

    fig = plot_corner(run.tree)
    assert any("curvature-adjusted" in t.get_text() for t in fig.texts)
    clean = _fit(seed=3)
    quiet = sample_posterior(clean.likelihoods[0].spectrum, MODEL, prior, seed=1,
                             max_steps=300, fit_result=clean).tree
    assert quiet.attrs["likelihood_adjustment"] == "none"
    assert quiet.attrs["robust_p_value"] >= ROBUST_LEVEL
    assert "not adjusted" in adjustment_sentence("none", quiet.attrs["robust_ratio"],
                                                 quiet.attrs["robust_p_value"])


def test_ridge_parameters_are_left_out_of_the_statistic():
    """On the unsteady-downwash ridge (Cm_alpha, Cm_q, downwash_product) the statistic is
    taken over the parameters off the ridge only: those whose multiple correlation with
    the others, ``sqrt(1 - Var(x_i | rest) / Var(x_i))`` from the Cramér-Rao covariance
    (the conditional variance by a solve, not the code's inverse-diagonal form), is at most
    RIDGE_CORRELATION."""
    from downwash.estimation.sandwich_test import RIDGE_CORRELATION

    model = build_model("unsteady-downwash", AC, FC)
    rec = simulate(model, SEED_TRUTH, input="3211", duration=20.0, dt=0.02,
                   noise="realistic", seed=0)
    res = fit(record_spectrum(rec, BAND), model)
    cov = np.asarray(res.covariance)
    multiple = {}
    for i, name in enumerate(res.free):
        rest = [j for j in range(cov.shape[0]) if j != i]
        conditional = cov[i, i] - cov[i, rest] @ np.linalg.solve(cov[np.ix_(rest, rest)],
                                                                  cov[rest, i])
        multiple[name] = np.sqrt(1.0 - conditional / cov[i, i])
    off_ridge = tuple(n for n in res.free if multiple[n] <= RIDGE_CORRELATION)
    assert {"Cm_alpha", "downwash_product"} <= set(res.free) - set(off_ridge)
    test = sandwich_test(res, n_draws=200)
    assert test.tested == off_ridge
    assert test.statistic == pytest.approx(max(test.ratios[n] for n in off_ridge), rel=1e-12)


def test_sequential_p_value_stops_in_the_bulk_and_keeps_the_decision():
    """Besag and Clifford's sequential p-value: on a clean record whose statistic lies in
    the bulk of its null the simulation stops at the 25th draw reaching it (a quarter of
    the draws or fewer), its ``h / n`` agrees with the full simulation's p-value within its
    own sampling error, and it cannot fall below the level; where the test rejects (a
    turbulent record fitted white) every draw is made and the p-value is the full one."""
    from downwash.estimation.sandwich_test import (
        SANDWICH_DRAWS,
        SEQUENTIAL_EXCEEDANCES,
        _null_statistics,
    )

    stopped = 0
    for seed in (2, 3, 4, 5):
        res = _fit(seed=seed)
        test = sandwich_test(res)
        full = _null_statistics(res, np.isin(res.free, test.tested), SANDWICH_DRAWS,
                                np.random.default_rng(0))
        p_full = (1 + np.count_nonzero(full >= test.statistic)) / (1 + full.size)
        if test.n_draws < SANDWICH_DRAWS:
            stopped += 1
            assert test.p_value >= SEQUENTIAL_EXCEEDANCES / SANDWICH_DRAWS > ROBUST_LEVEL
            # the estimator's relative sd is about 1 / sqrt(h) = 0.2
            assert abs(test.p_value - p_full) < 3 * p_full / np.sqrt(SEQUENTIAL_EXCEEDANCES), (
                test.p_value, p_full, test.n_draws)
        else:
            assert test.p_value == p_full
        assert (test.p_value < ROBUST_LEVEL) == (p_full < ROBUST_LEVEL)
    assert stopped >= 2  # clean records mostly stop early (a real test of the path)
    rejected = sandwich_test(_fit(seed=0, turbulence="moderate"))
    assert rejected.n_draws == SANDWICH_DRAWS and rejected.p_value < ROBUST_LEVEL
