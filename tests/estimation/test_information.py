"""Standard errors against hand-derived derivatives of H(jw), and their calibration.

For the quasi-steady model the transfer functions of the two-state system
``(jw - Za) alpha - (1 + Zq) q = Zd u``, ``-Ma alpha + (jw - Mq) q = Md u``
(``az = U (jw alpha - q)``) are differentiated by hand here, chained with the
non-dimensional scale factors written out from the aircraft data, and the
Fisher information ``2 Re sum J^H S^-1 J`` built from them is compared with the
covariance ``fit`` reports (end terms off: the prediction is H U exactly).

The calibration fits several hundred cheap records with the noise level given
(no relaxation: the Cramér-Rao bound is then exact in the linear limit), so
``d^T C^-1 d`` (d the estimate minus the truth, C the reported covariance) is
chi-square(6) per record, its mean over the records sharply known.
"""

import numpy as np
import pytest
from scipy import stats

from downwash.aircraft import SEED_TRUTH, builtin_aircraft
from downwash.estimation import fit
from downwash.models import build_model
from downwash.simulation import REALISTIC_NOISE, simulate
from downwash.spectra import record_spectrum

AC, FC = builtin_aircraft("seed")
MODEL = build_model("quasi-steady", AC, FC)
NAMES = MODEL.parameter_names
TRUTH = {p: SEED_TRUTH[p] for p in NAMES}
TRUTH_VEC = np.array([TRUTH[p] for p in NAMES])
BAND = (0.5, 10.0)


def _scales():
    """d(Za, Zq, Zd, Ma, Mq, Md)/d(CL_alpha, CL_q, CL_de, Cm_alpha, Cm_q, Cm_de), by hand."""
    kz = FC.density * FC.airspeed * AC.wing_area / (2 * AC.mass)
    km = FC.density * FC.airspeed**2 * AC.wing_area * AC.wing_chord / (2 * AC.pitch_inertia)
    h = AC.wing_chord / (2 * FC.airspeed)
    return np.array([-kz, -kz * h, -kz, km, km * h, km])


def analytic_jacobian(theta, omega):
    """dH/dtheta of the quasi-steady alpha, q, az, shape ``(6, 3, nf)``, derived by hand."""
    za, zq, zd, ma, mq, md = np.asarray(theta) * _scales()
    jw = 1j * omega
    a11, a22, a12 = jw - za, jw - mq, 1.0 + zq
    det = a11 * a22 - a12 * ma
    n_a = zd * a22 + a12 * md  # alpha = n_a / det
    n_q = a11 * md + ma * zd  # q = n_q / det
    zero = np.zeros_like(jw)
    # derivatives of det, n_a, n_q with respect to Za, Zq, Zd, Ma, Mq, Md
    d_det = [-a22, -ma + zero, zero, -a12 + zero, -a11, zero]
    d_na = [zero, md + zero, a22, zero, -zd + zero, a12 + zero]
    d_nq = [-md + zero, zero, ma + zero, zd + zero, zero, a11]
    jac = np.empty((6, 3, omega.size), complex)
    for i in range(6):
        da = (d_na[i] * det - n_a * d_det[i]) / det**2
        dq = (d_nq[i] * det - n_q * d_det[i]) / det**2
        jac[i] = [da, dq, FC.airspeed * (jw * da - dq)]
    return jac * _scales()[:, None, None]


def test_analytic_response_is_the_models():
    # the hand-written transfer functions are the model's (so their derivatives are its)
    omega = np.linspace(0.5, 10, 30)
    za, zq, zd, ma, mq, md = TRUTH_VEC * _scales()
    jw = 1j * omega
    det = (jw - za) * (jw - mq) - (1 + zq) * ma
    alpha = (zd * (jw - mq) + (1 + zq) * md) / det
    q = ((jw - za) * md + ma * zd) / det
    h = MODEL.frequency_response(omega, TRUTH_VEC)[:, 0]
    np.testing.assert_allclose(h, [alpha, q, FC.airspeed * (jw * alpha - q)], rtol=1e-12)
    # and the hand derivative is the derivative: central differences of the hand form
    jac = analytic_jacobian(TRUTH_VEC, omega)
    step = 1e-6 * np.abs(TRUTH_VEC)
    for i in range(6):
        up, dn = TRUTH_VEC.copy(), TRUTH_VEC.copy()
        up[i] += step[i]
        dn[i] -= step[i]
        num = (MODEL.frequency_response(omega, up) - MODEL.frequency_response(omega, dn))[:, 0]
        np.testing.assert_allclose(jac[i], num / (2 * step[i]), rtol=1e-6, atol=1e-9)


def test_fisher_information_and_standard_errors_match_the_analytic_jacobian():
    """Deterministic: fit's covariance = inverse of 2 Re sum J^H S^-1 J (J by hand), to 1e-5."""
    rec = simulate(MODEL, TRUTH, input="3211", seed=5, duration=20.0)
    spec = record_spectrum(rec, BAND, end_terms=False)
    res = fit(spec, MODEL)
    jac = analytic_jacobian(res.theta, spec.omega) * spec.inputs[0][None, None]
    w = 1.0 / res.noise_psd[0][None, :, None]
    fisher = 2.0 * np.einsum("iok,jok->ij", jac.conj() * w, jac).real
    np.testing.assert_allclose(np.linalg.inv(res.covariance), fisher, rtol=1e-5)
    se = np.sqrt(np.diag(np.linalg.inv(fisher)))
    np.testing.assert_allclose(res.standard_errors, se, rtol=1e-5)
    table = res.estimate_table()
    np.testing.assert_allclose([table[p][1] for p in NAMES], se, rtol=1e-5)
    # white residual: the noise-robust sandwich is the bound up to sampling error (their
    # ratio has sd 0.11-0.20 over 40 white-noise 3211 records; 0.6 is 3 sd)
    np.testing.assert_allclose(res.standard_errors_corrected, se, rtol=0.6)


N_CAL = 600


@pytest.mark.slow
def test_standard_errors_are_calibrated_over_600_fits():
    """mean of d^T C^-1 d / 6 over 600 fits (noise level given) within 0.08 of 1.

    Under a correct bound the sum is chi-square(3600) (linear limit; high-SNR records):
    the mean over 6 has sd sqrt(2/3600) = 0.024, and the bound 0.08 is 3.4 sd:
    false-failure rate 7e-4 (chi-square tails). Standard errors 8% too large
    (mean 1/1.08^2 = 0.857) fail it with probability 99.9%, 8% too small (1.166)
    with 99.9%; the mutations of the issue (12% and 10% too large) with certainty.
    """
    d2 = []
    for i in range(N_CAL):
        rec = simulate(MODEL, TRUTH, input="3211", seed=20_000 + i, duration=20.0)
        spec = record_spectrum(rec, BAND)
        psd = np.array([REALISTIC_NOISE[o] ** 2 * spec.duration * spec.dt
                        for o in spec.output_names])
        res = fit(spec, MODEL, start=TRUTH, noise_psd=[psd])
        d = res.estimates - TRUTH_VEC
        d2.append(d @ np.linalg.solve(res.covariance, d))
    mean = float(np.mean(d2)) / 6
    assert abs(mean - 1.0) < 0.08, mean
    # the law, not only its mean: KS against chi-square(6), false-failure rate 1e-3
    assert stats.kstest(d2, stats.chi2(6).cdf).pvalue > 1e-3


# ------------------------------------------- the sandwich's meat with a prior, by deletion
def _deletion_meat(xs, ws, precision, offset):
    """``sum_f g_f g_f^T`` with ``g_f = -A delta_(-f)``, by deleting each frequency.

    ``xs``, ``ws``: per frequency the real rows of the whitened Jacobian ``(2p, k)`` and
    residual ``(2p,)``; the objective ``sum_f |w_f - X_f d|^2 + (d + offset)^T P (d +
    offset) / 2`` (``offset`` the estimate minus the prior mean). ``delta_(-f)`` is the
    step that refits without frequency f (a solve of its normal equations), ``A`` the
    whole problem's curvature ``2 sum X^T X + P``: the jackknife form of the meat (CR3),
    here without any hat matrix.
    """
    p = np.diag(precision)
    a = p + 2 * sum(x.T @ x for x in xs)
    grad = [2 * x.T @ w for x, w in zip(xs, ws, strict=True)]
    total = sum(grad)
    meat = np.zeros_like(a)
    for x, g in zip(xs, grad, strict=True):
        a_minus = a - 2 * x.T @ x
        step = np.linalg.solve(a_minus, (total - g) - p @ offset)  # refit without f
        score = -a @ step
        meat += np.outer(score, score)
    return meat


def _rows(jac, res):
    """Per frequency the real rows [Re; Im] of a complex ``(k, p, nf)`` Jacobian and
    ``(p, nf)`` residual."""
    xs = [np.vstack([jac[:, :, f].real.T, jac[:, :, f].imag.T]) for f in range(jac.shape[2])]
    ws = [np.concatenate([res[:, f].real, res[:, f].imag]) for f in range(res.shape[1])]
    return xs, ws


def test_meat_leverage_sees_the_prior_as_deleting_a_frequency_does():
    """cluster_robust_meat with a prior precision against the refits without each frequency.

    Random whitened Jacobian and residual, the residual at the penalised optimum (prior
    mean at the estimate: the data's score is zero); a prior as strong as the data on one
    parameter shrinks every frequency's leverage, which the deletion refits see too.
    """
    from downwash.estimation.information import cluster_robust_meat

    rng = np.random.default_rng(8)
    k, p, nf = 4, 2, 15
    jac = rng.standard_normal((k, p, nf)) + 1j * rng.standard_normal((k, p, nf))
    res = rng.standard_normal((p, nf)) + 1j * rng.standard_normal((p, nf))
    xs, ws = _rows(jac, res)
    x_all, w_all = np.vstack(xs), np.concatenate(ws)
    w_all = w_all - x_all @ np.linalg.lstsq(x_all, w_all, rcond=None)[0]  # sum X^T w = 0
    res = (w_all.reshape(nf, 2 * p)[:, :p] + 1j * w_all.reshape(nf, 2 * p)[:, p:]).T
    xs, ws = _rows(jac, res)
    info = 2 * x_all.T @ x_all
    precision = np.diag(info) * np.array([5.0, 0.0, 1.0, 0.2])
    expected = _deletion_meat(xs, ws, precision, np.zeros(k))
    got = cluster_robust_meat([jac], [res], precision)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())
    plain = cluster_robust_meat([jac], [res])
    assert np.max(np.abs(plain - expected) / np.abs(expected).max()) > 0.05  # it matters


def test_fit_with_a_prior_has_the_deletion_sandwich():
    """A fit with a sharp Gaussian prior on Cm_alpha: its noise-robust covariance against
    ``A^-1 (meat + P) A^-1`` with the meat by deleting frequencies (above) from the fit's
    whitened Jacobian and residual, and the prior's precision P in the bread A as well."""
    from downwash.estimation.information import derivative_steps, prediction_jacobian

    rec = simulate(MODEL, TRUTH, input="3211", duration=20.0, dt=0.02, noise="realistic",
                   seed=4)
    spec = record_spectrum(rec, BAND)
    plain = fit(spec, MODEL)
    i = plain.free.index("Cm_alpha")
    se = plain.standard_errors[i]
    res = fit(spec, MODEL, prior={"Cm_alpha": (TRUTH["Cm_alpha"] + se, 0.5 * se)})
    x, lik = res.estimates, res.likelihoods[0]
    jac = prediction_jacobian(res.likelihoods, res.parameter_map, x, derivative_steps(x))[0]
    white_j = lik.noise_model.whiten(jac)
    white_r = lik.noise_model.whiten(lik.residuals(res.theta[None])[0])
    precision = np.zeros(len(res.free))
    precision[i] = 1 / (0.5 * se) ** 2
    offset = np.zeros(len(res.free))
    offset[i] = x[i] - (TRUTH["Cm_alpha"] + se)
    xs, ws = _rows(white_j, white_r)
    meat = _deletion_meat(xs, ws, precision, offset)
    bread = np.linalg.inv(2 * sum(a.T @ a for a in xs) + np.diag(precision))
    expected = bread @ (meat + np.diag(precision)) @ bread
    np.testing.assert_allclose(res.covariance, bread, rtol=1e-6)
    np.testing.assert_allclose(res.covariance_corrected, expected, rtol=1e-4,
                               atol=1e-6 * np.abs(expected).max())


def test_the_fast_inverses_are_the_pseudo_and_held_inverses():
    """``inverse_information`` is ``pinv(hermitian=True)`` on good and singular batches;
    ``score_operators``' held inverse is the eigenvalue-clipped one on both branches."""
    from downwash.estimation.information import _inverse_above, inverse_information

    rng = np.random.default_rng(4)
    a = rng.standard_normal((50, 7, 12))
    good = a @ np.swapaxes(a, -1, -2)
    singular = good.copy()
    singular[3, :, 2] = singular[3, 2, :] = 0.0  # a parameter the record does not inform
    for info in (good, singular):
        np.testing.assert_allclose(inverse_information(info),
                                   np.linalg.pinv(info, hermitian=True), rtol=1e-8, atol=1e-12)
    b = rng.standard_normal((40, 6, 9))
    small = np.eye(6) - 0.05 * b @ np.swapaxes(b, -1, -2) / 9  # eigenvalues near 1
    large = small.copy()
    large[5] = np.eye(6) - np.diag([0.9995, 0, 0, 0, 0, 0])  # one eigenvalue under 1e-3
    for m in (small, large):
        lev, vec = np.linalg.eigh(m)
        held = (vec / np.clip(lev, 1e-3, None)[..., None, :]) @ np.swapaxes(vec, -1, -2)
        np.testing.assert_allclose(_inverse_above(m, 1e-3), held, rtol=1e-8, atol=1e-10)
