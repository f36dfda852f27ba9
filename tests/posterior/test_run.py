"""``sample_posterior``'s start (:mod:`downwash.posterior.run`) against closed forms.

The start ball and the independence move's guide are centred on the Gaussian
approximation of likelihood times prior: the product of the maximum-likelihood
Gaussian ``N(ml, C)`` and the prior's Gaussian moments ``N(m, P^-1)``, whose mean
is ``(C^-1 + P)^-1 (C^-1 ml + P m)`` and covariance ``(C^-1 + P)^-1``. Checked
here against that product written out (plain inverses), with a sharp prior on
one parameter that pulls the centre two standard errors from the estimate.
"""

import numpy as np
import pytest

from downwash.aircraft import SEED_TRUTH, builtin_aircraft
from downwash.estimation import fit
from downwash.models import build_model
from downwash.posterior import build_log_posterior
from downwash.posterior.run import _gaussian_approximation, _start_point
from downwash.priors import parse_prior
from downwash.simulation import simulate
from downwash.spectra import record_spectrum

AC, FC = builtin_aircraft("seed")
MODEL = build_model("quasi-steady", AC, FC)


@pytest.fixture(scope="module")
def seed_fit():
    rec = simulate(MODEL, SEED_TRUTH, input="3211", duration=20.0, dt=0.02,
                   noise="realistic", seed=5)
    spec = record_spectrum(rec, (0.4, 10.0))
    return spec, fit(spec, MODEL)


def _normal_prior(moments):
    text = 'model = "quasi-steady"\n' + "".join(
        f'[parameters.{n}]\ndistribution = "Normal"\nmu = {m!r}\nsigma = {s!r}\n'
        for n, (m, s) in moments.items())
    return parse_prior(text, "start.toml", MODEL.parameter_names, model="quasi-steady")


def test_start_centre_is_the_gaussian_product(seed_fit):
    spec, res = seed_fit
    ml, cov = np.asarray(res.estimates), np.asarray(res.covariance)
    se = np.sqrt(np.diag(cov))
    moments = {n: (float(v), float(50 * s)) for n, v, s in zip(res.free, ml, se, strict=True)}
    i = res.free.index("Cm_alpha")
    moments["Cm_alpha"] = (float(ml[i] + 2 * se[i]), float(0.5 * se[i]))  # sharp, off-centre
    prior = _normal_prior(moments)
    mean = np.array([moments[n][0] for n in res.free])
    precision = np.diag([1 / moments[n][1] ** 2 for n in res.free])
    post_cov = np.linalg.inv(np.linalg.inv(cov) + precision)
    centre = post_cov @ (np.linalg.inv(cov) @ ml + precision @ mean)
    assert abs(centre[i] - ml[i]) > 1.5 * se[i]  # the prior moves the centre: a real test
    got_centre, got_cov = _gaussian_approximation(ml, cov, prior)
    np.testing.assert_allclose(got_centre, centre, rtol=1e-8, atol=1e-10 * np.abs(ml).max())
    np.testing.assert_allclose(got_cov, post_cov, rtol=1e-7, atol=1e-12 * np.abs(cov).max())
    post = build_log_posterior([spec], MODEL, prior, res)
    start, start_cov = _start_point(post, res, cov)
    np.testing.assert_allclose(start, centre, rtol=1e-8, atol=1e-10 * np.abs(ml).max())
    np.testing.assert_allclose(start_cov, post_cov, rtol=1e-7, atol=1e-12 * np.abs(cov).max())



def test_start_counts_the_fits_own_gaussian_priors_once(seed_fit):
    """A fit made with Gaussian priors (the data-system nuisances') has them in its
    covariance; the start's Gaussian approximation takes them out before adding the
    posterior's prior, so the centre and covariance are those of the data alone
    times the prior, not of the prior counted twice."""
    spec, res = seed_fit
    ml, cov = np.asarray(res.estimates), np.asarray(res.covariance)
    se = np.sqrt(np.diag(cov))
    moments = {n: (float(v), float(50 * s)) for n, v, s in zip(res.free, ml, se, strict=True)}
    i = res.free.index("Cm_alpha")
    moments["Cm_alpha"] = (float(ml[i] + 2 * se[i]), float(0.7 * se[i]))
    prior = _normal_prior(moments)
    fitted = np.zeros(ml.size)
    fitted[i] = 1 / moments["Cm_alpha"][1] ** 2
    with_fit_prior = np.linalg.inv(np.linalg.inv(cov) + np.diag(fitted))  # as the fit has it
    once, once_cov = _gaussian_approximation(ml, cov, prior)
    got, got_cov = _gaussian_approximation(ml, with_fit_prior, prior, fitted)
    np.testing.assert_allclose(got, once, rtol=1e-7, atol=1e-9 * np.abs(ml).max())
    np.testing.assert_allclose(got_cov, once_cov, rtol=1e-6, atol=1e-11 * np.abs(cov).max())
    twice, twice_cov = _gaussian_approximation(ml, with_fit_prior, prior)
    assert twice_cov[i, i] < 0.8 * once_cov[i, i]  # counted twice: too narrow (a real test)


class _Cliff:
    """A log-posterior: a Gaussian whose peak lies outside the prior, zero past a cliff.

    Zero (``-inf``) where ``Cm_q > 20 Cm_alpha`` (an "unstable" aircraft), like
    an ML estimate far along the Cm_q / Cm_alpha_dot ridge: with only Cm_alpha
    moved into its prior the start is past the cliff.
    """

    def __init__(self, prior):
        self.prior, self.counts, self.n_calls = prior, {}, 0
        self.peak = np.array([5.0, 3.0, 0.3, -0.2, 0.0, -1.3])
        self.i, self.j = prior.free.index("Cm_alpha"), prior.free.index("Cm_q")

    def __call__(self, theta):
        theta = np.atleast_2d(theta)
        self.n_calls += 1
        ll = -0.5 * np.sum((theta - self.peak) ** 2, axis=1)
        ll = np.where(theta[:, self.j] > 20 * theta[:, self.i], -np.inf, ll)
        return ll[:, None]


def _uniform_cm_alpha_prior():
    text = 'model = "quasi-steady"\n' + "".join(
        f'[parameters.{n}]\ndistribution = "Normal"\nmu = 0.0\nsigma = 100.0\n'
        for n in MODEL.parameter_names if n != "Cm_alpha")
    text += '[parameters.Cm_alpha]\ndistribution = "Uniform"\nminimum = -2.0\nmaximum = -0.5\n'
    return parse_prior(text, "cliff.toml", MODEL.parameter_names, model="quasi-steady")


def test_map_start_refits_with_the_crossed_parameter_held_when_the_clip_is_past_a_cliff():
    from downwash.errors import SettingsError
    from downwash.posterior.run import maximum_a_posteriori

    prior = _uniform_cm_alpha_prior()
    post = _Cliff(prior)
    cov = np.eye(6)
    with pytest.raises(SettingsError, match="zero at the prior's bound"):
        maximum_a_posteriori(post, post.peak, cov)
    held = []

    def refit(crossed):
        held.append(dict(crossed))
        x = post.peak.copy()
        x[post.i] = crossed["Cm_alpha"]
        x[post.j] = 20 * crossed["Cm_alpha"] - 1.0  # the conditional fit: before the cliff
        return x

    got = maximum_a_posteriori(post, post.peak, cov, refit=refit)
    assert len(held) == 1 and list(held[0]) == ["Cm_alpha"]  # only the crossed one is held
    assert held[0]["Cm_alpha"] == pytest.approx(-0.5, abs=1e-5)
    assert np.isfinite(post(got)[0, 0])
    assert -2.0 <= got[post.i] <= -0.5
    # it climbs from the refit point to the corner where the bound meets the cliff
    assert post(got)[0, 0] > post(refit(held[0]))[0, 0]
    assert got[post.i] == pytest.approx(-0.5, abs=1e-3)
    np.testing.assert_allclose(np.delete(got, [post.i, post.j]),
                               np.delete(post.peak, [post.i, post.j]), atol=1e-4)


def test_attas_downwash_lag_ridge_start_is_found_by_the_constrained_refit():
    """ATTAS maneuver 2, ``downwash-lag``: the ML point has product 18.8 and Cm_q +340.

    Clipped to the prior's product bound that is an unstable aircraft; sample
    used to stop there. Its start is now the MAP from the refit with the
    product at its bound: a finite posterior, a warning naming the product.
    """
    import dataclasses
    import warnings

    from downwash.aircraft import load_aircraft
    from downwash.checks import check_record
    from downwash.cli.common import setup_model
    from downwash.posterior.run import _constrained_refit, _prepared
    from downwash.priors import default_prior_text
    from downwash.priors.nuisances import data_system_nuisances, prior_with_nuisances
    from downwash.records import data_dir, flight_file, read_any

    path = flight_file("fAttasElv2.mat")
    if not path.exists():
        pytest.skip(f"real flight data not found ({path}); set DOWNWASH_DATA to the folder "
                    f"holding flight/ (now {data_dir()})")
    aircraft = dataclasses.replace(load_aircraft("attas")[0], tail_arm=9.5)
    record = read_any(path)
    setup = setup_model([record], "downwash-lag", aircraft, record.flight, None)
    nuis = data_system_nuisances([check_record(record, aircraft=aircraft).priors],
                                 setup.model, aircraft=aircraft)
    model, prior = prior_with_nuisances(default_prior_text(setup.model), "default",
                                        setup.model, nuis, aircraft=aircraft,
                                        outputs=setup.outputs)
    fit_prior = nuis.gaussian(model)
    spectra, prior, res = _prepared(setup.spectra, model, prior, None, "auto", fit_prior)
    j = prior.free.index("downwash_product")
    assert res.estimates[j] > 5  # the ridge: far outside Uniform(0, 1.5)
    post = build_log_posterior(spectra, model, prior, res)
    cov = np.asarray(res.covariance, dtype=float)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        start, _ = _start_point(post, res, cov, tuple(fit_prior),
                                refit=_constrained_refit(spectra, model, prior, res, fit_prior))
    assert any("downwash_product" in str(w.message) for w in caught)
    assert np.isfinite(post(start[None])[0, 0])
    assert 0.0 <= start[j] <= 1.5
    assert start[prior.free.index("Cm_alpha")] < 0  # a stable aircraft, not the ridge's end


# ------------------------------------------------- the start where the data system makes two optima

def test_laplace_mass_equals_the_integral_of_a_gaussian_likelihood_times_the_prior():
    """``loglik + log of the integral of exp(-(x - ml)' C^-1 (x - ml) / 2) prior(x)`` by
    quadrature on a grid, against the closed form the start uses to pick an optimum."""
    from types import SimpleNamespace

    from scipy import integrate

    from downwash.posterior.run import _laplace_log_mass

    names = MODEL.parameter_names
    moments = {n: (SEED_TRUTH[n], 0.5 * abs(SEED_TRUTH[n]) + 0.1) for n in names}
    prior = _normal_prior(moments)
    ml = np.array([SEED_TRUTH[n] for n in names])
    sd = np.array([moments[n][1] for n in names])
    ml[3] += 0.8 * sd[3]
    ml[4] -= 1.1 * sd[4]
    cov = np.diag((0.3 * sd) ** 2)  # a Gaussian likelihood
    cov[3, 4] = cov[4, 3] = -0.6 * 0.3 * sd[3] * 0.3 * sd[4]
    fake = SimpleNamespace(estimates=ml, covariance=cov, loglik=12.5, prior_precision=None)
    got = _laplace_log_mass(fake, prior)
    # the integral factorises: the four independent coordinates in closed form, the
    # correlated pair (Cm_alpha, Cm_q) by quadrature
    total = 12.5
    for i in (0, 1, 2, 5):
        var = cov[i, i] + sd[i] ** 2
        total += (0.5 * np.log(2 * np.pi * cov[i, i])
                  - 0.5 * np.log(2 * np.pi * var) - 0.5 * (ml[i] - SEED_TRUTH[names[i]]) ** 2 / var)
    pair = np.linalg.inv(cov[3:5, 3:5])
    means = [SEED_TRUTH[names[3]], SEED_TRUTH[names[4]]]

    def integrand(y, x):
        d = np.array([x, y]) - ml[3:5]
        prior_density = np.prod([np.exp(-0.5 * ((v - m) / s) ** 2) / (s * np.sqrt(2 * np.pi))
                                 for v, m, s in zip((x, y), means, sd[3:5], strict=True)])
        return np.exp(-0.5 * d @ pair @ d) * prior_density

    half = 8 * 0.3 * sd[3:5]
    value, _ = integrate.dblquad(integrand, ml[3] - half[0], ml[3] + half[0],
                                 ml[4] - half[1], ml[4] + half[1], epsabs=1e-12, epsrel=1e-10)
    total += np.log(value)
    assert got == pytest.approx(total, abs=1e-6)


JSBSIM_S18 = "c310-3211-neg-moderate-s18-az+5ms"
"""A JSBSim Cessna 310 record (1 deg negative 3-2-1-1, moderate turbulence, az 5 ms late):
with the data-system nuisances free it holds a narrow optimum without pitch response."""


@pytest.fixture(scope="module")
def s18():
    from pathlib import Path

    from downwash.checks import check_record
    from downwash.priors import default_prior_text
    from downwash.priors.nuisances import data_system_nuisances, prior_with_nuisances
    from downwash.records import read_record

    rec = read_record(Path(__file__).parents[1] / "data" / "jsbsim" / f"{JSBSIM_S18}.csv")
    model = build_model("quasi-steady", rec.aircraft, rec.flight)
    nuisances = data_system_nuisances([check_record(rec).priors], model)
    extended, prior = prior_with_nuisances(default_prior_text(model), "default", model,
                                           nuisances, aircraft=rec.aircraft,
                                           outputs=model.outputs)
    return rec, record_spectrum(rec), model, extended, prior, nuisances.gaussian(extended)


def test_a_fit_started_at_a_good_optimum_stays_there(s18):
    """The extended model started from the plain model's optimum: with the outputs weighted
    by 1 % of their power in the first minimisation (before), this fit ran off to derivatives
    of 1e6 and a log-likelihood 24 below its start; weighted by the start's own residual it
    climbs from the start."""
    rec, spec, model, extended, _, gaussian = s18
    plain = fit(spec, model, noise_model="bands-correlated")
    start = {n: plain.values[n] for n in plain.free}
    nuisances = [n for n in extended.parameter_names if n not in model.parameter_names]
    held = fit(spec, extended, noise_model="bands-correlated", start=start,
               fixed={n: 0.0 for n in nuisances}, prior=None)
    freed = fit(spec, extended, noise_model="bands-correlated", start=start, prior=gaussian)
    assert freed.loglik > held.loglik - 1.0
    assert all(abs(freed.values[n]) < 1e3 for n in model.parameter_names)


def test_sample_starts_from_the_optimum_with_more_mass_not_the_narrow_peak(s18):
    """The record's highest optimum with the nuisances free is an aircraft without pitch
    response (Cm_delta_e -0.006 +- 0.008, truth -2.29); started there, the posterior was
    69-141 sd from the truth in the Cm. The start now takes the optimum with the larger
    Laplace mass, says so, and the posterior holds the truth."""
    from downwash.posterior import sample_posterior
    from downwash.records import DownwashWarning

    rec, spec, _, extended, prior, gaussian = s18
    with pytest.warns(DownwashWarning, match="more posterior mass"):
        run = sample_posterior(spec, extended, prior, seed=0, max_steps=600, check_every=300,
                               noise_model="auto", robust="auto", fit_prior=gaussian)
    assert run.fit.values["Cm_delta_e"] < -0.5
    post = run.tree["posterior"]
    for name in ("Cm_alpha", "Cm_q", "Cm_delta_e"):
        x = np.asarray(post[name]).ravel()
        assert abs(x.mean() - rec.truth[name]) < 2.5 * x.std(), name
