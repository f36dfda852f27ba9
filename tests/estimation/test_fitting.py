"""Maximum-likelihood extraction: recovery, calibrated Cramér-Rao bounds, end terms, ties."""

import numpy as np
import pytest

from downwash.estimation import fit
from downwash.models import build_model
from downwash.simulation import simulate
from downwash.spectra import record_spectrum
from oracles import truth_vector

BAND = (0.5, 10.0)


def _record(model, theta, seed, **kw):
    kw.setdefault("input", "3211")
    kw.setdefault("duration", 16.0)
    return simulate(model, theta, seed=seed, **kw)


def test_recovers_truth_within_four_standard_errors(seed_aircraft):
    ac, fc = seed_aircraft
    model = build_model("quasi-steady", ac, fc)
    theta = truth_vector(model)
    rec = _record(model, theta, seed=3)
    result = fit(record_spectrum(rec, BAND), model)
    z = (result.estimates - theta) / result.standard_errors
    assert np.all(np.abs(z) < 4), dict(zip(result.free, z, strict=True))
    assert result.success


def test_unsteady_model_recovers_its_own_truth(seed_aircraft):
    ac, fc = seed_aircraft
    model = build_model("unsteady-downwash", ac, fc)
    theta = truth_vector(model)
    rec = _record(model, theta, seed=5, noise={"alpha": 2e-4, "q": 4e-4, "az": 5e-3})
    result = fit(record_spectrum(rec, BAND), model)
    z = (result.estimates - theta) / result.standard_errors
    assert np.all(np.abs(z) < 4), dict(zip(result.free, z, strict=True))


def _repeated_fits(model, theta, records):
    """Estimates, Cramér-Rao and corrected standard errors of fits started at the truth."""
    start = dict(zip(model.parameter_names, theta, strict=True))
    out = [], [], []
    for rec in records:
        result = fit(record_spectrum(rec, BAND), model, start=start)
        for column, value in zip(out, (result.estimates, result.standard_errors,
                                       result.standard_errors_corrected), strict=True):
            column.append(value)
    return tuple(np.array(c) for c in out)


def test_cramer_rao_bounds_are_calibrated(seed_aircraft):
    """Over many noisy records the scatter of the estimates matches the mean bound (20%)."""
    ac, fc = seed_aircraft
    model = build_model("quasi-steady", ac, fc)
    theta = truth_vector(model)
    estimates, bounds, corrected = _repeated_fits(
        model, theta, (_record(model, theta, seed=1000 + seed) for seed in range(150)))
    scatter = np.std(estimates, axis=0, ddof=1)
    mean_bound = np.mean(bounds, axis=0)
    ratio = scatter / mean_bound
    # 150 records: the sample sd has ~6% relative error, so 20% is > 3 sigma
    assert np.all(np.abs(ratio - 1) < 0.2), dict(zip(model.parameter_names, ratio, strict=True))
    # white residuals: the coloured-residual correction leaves the bounds as they are
    change = np.mean(corrected, axis=0) / mean_bound
    assert np.all(np.abs(change - 1) < 0.1), dict(zip(model.parameter_names, change,
                                                      strict=True))
    bias = (np.mean(estimates, axis=0) - theta) / (scatter / np.sqrt(len(estimates)))
    assert np.all(np.abs(bias) < 4)


@pytest.mark.slow
def test_corrected_errors_are_calibrated_for_coloured_residuals(seed_aircraft):
    """Noise peaked at 3 rad/s: the Cramér-Rao bounds are off, the corrected ones are not.

    Each output gets, besides a little white noise, noise through a resonant
    filter (scipy ``iirpeak``, Q = 1) centred in the band, so that the residual
    variance changes several-fold across the band.
    """
    from scipy import signal

    ac, fc = seed_aircraft
    model = build_model("quasi-steady", ac, fc)
    theta = truth_vector(model)
    b, a = signal.iirpeak(3.0 / (2 * np.pi), Q=1.0, fs=50.0)

    def coloured(seed):
        rec = _record(model, theta, seed=2000 + seed, noise={"alpha": 2e-4, "q": 4e-4,
                                                              "az": 5e-3})
        rng = np.random.default_rng(seed)
        added = {}
        for out, sd in (("alpha", 1.5e-3), ("q", 3e-3), ("az", 0.04)):
            n = signal.lfilter(b, a, rng.standard_normal(rec.time.size))
            added[out] = rec.channels[out] + sd * n / n.std()
        return rec.with_channels(**added)

    estimates, bounds, corrected = _repeated_fits(model, theta, map(coloured, range(200)))
    scatter = np.std(estimates, axis=0, ddof=1)
    crb = scatter / np.mean(bounds, axis=0)
    fixed = scatter / np.mean(corrected, axis=0)
    names = model.parameter_names
    # 200 records: the sample sd has ~5% relative error
    assert np.max(np.abs(crb - 1)) > 0.3, dict(zip(names, crb, strict=True))
    assert np.all(np.abs(fixed - 1) < 0.25), dict(zip(names, fixed, strict=True))
    assert np.max(np.abs(fixed - 1)) < 0.6 * np.max(np.abs(crb - 1))


def test_end_terms_handle_a_maneuver_that_does_not_end_at_trim(seed_aircraft):
    ac, fc = seed_aircraft
    model = build_model("quasi-steady", ac, fc)
    theta = truth_vector(model)
    # a 3211 starting late: the record is cut while the aircraft still responds
    rec = _record(model, theta, seed=9, duration=8.0, input_options={"start": 5.0},
                  noise={"alpha": 1e-4, "q": 2e-4, "az": 2e-3})
    assert abs(rec.channels["q"][-1]) > 20 * 2e-4
    with_end = fit(record_spectrum(rec, (0.8, 10.0)), model)
    without = fit(record_spectrum(rec, (0.8, 10.0), end_terms=False), model)
    z_with = np.abs(with_end.estimates - theta) / with_end.standard_errors
    # ignoring the end terms biases the estimates far beyond the correct bounds
    z_without = np.abs(without.estimates - theta) / with_end.standard_errors
    assert np.all(z_with < 4), z_with
    assert np.max(z_without) > 10, z_without


def test_tie_and_fixed_parameters(seed_aircraft):
    ac, fc = seed_aircraft
    model = build_model("quasi-steady", ac, fc)
    lc = ac.tail_arm / ac.wing_chord
    truth = truth_vector(model)  # Table 2 satisfies Cm_q = -(l/c) CL_q
    assert truth[4] == pytest.approx(-lc * truth[1], rel=1e-3)
    rec = _record(model, truth, seed=11)
    spec = record_spectrum(rec, BAND)
    result = fit(spec, model, ties={"Cm_q": ("CL_q", -lc)}, fixed={"CL_delta_e": 0.74})
    assert result.free == ("CL_alpha", "CL_q", "Cm_alpha", "Cm_delta_e")
    table = result.estimate_table()
    assert table["Cm_q"][0] == pytest.approx(-lc * table["CL_q"][0])
    assert table["Cm_q"][1] == pytest.approx(lc * table["CL_q"][1])
    assert table["CL_delta_e"] == (0.74, 0.0)
    for name in result.free:
        value, se = table[name]
        assert abs(value - truth[model.parameter_names.index(name)]) < 4 * se


def test_joint_fit_of_two_maneuvers_shrinks_the_bounds(seed_aircraft):
    ac, fc = seed_aircraft
    model = build_model("quasi-steady", ac, fc)
    theta = truth_vector(model)
    spectra = [record_spectrum(_record(model, theta, seed=s), BAND) for s in (21, 22)]
    one = fit(spectra[0], model)
    both = fit(spectra, model)
    ratio = both.standard_errors / one.standard_errors
    assert np.all((ratio > 0.55) & (ratio < 0.85)), ratio  # ~1/sqrt(2)
    assert both.n_frequencies == 2 * one.n_frequencies


def test_singular_information_names_the_collinear_parameters(seed_aircraft):
    """Cm_alpha_dot folds into Cm_alpha, Cm_q (and Cm_delta_e) in a two-state model."""
    ac, fc = seed_aircraft
    truth_model = build_model("quasi-steady", ac, fc)
    rec = _record(truth_model, truth_vector(truth_model), seed=13)
    spec = record_spectrum(rec, BAND)
    assert fit(spec, truth_model).collinear == ()
    result = fit(spec, build_model("quasi-steady+alpha-dot", ac, fc))
    assert {"Cm_alpha_dot", "Cm_q"} <= set(result.collinear)
    assert "CL_delta_e" not in result.collinear
    assert result.to_json()["collinear"] == list(result.collinear)


@pytest.mark.parametrize("noise_model, worse", [("white", "eq")])
def test_fit_without_a_start_takes_the_best_of_two_starts(noise_model, worse):
    """An independent simulator's record (JSBSim c310, moderate turbulence, an overdamped short
    period) has two local optima; from the equation-error start alone the white fit ends
    14 log-likelihood units below the one from the nominal values. fit() with no start
    returns the better of both, and "auto" keeps the better one too. (The correlated fit
    also ended 10 units apart from the two starts while its first minimisation weighed the
    outputs by 1 % of their power; weighed by the start's residual both reach one optimum:
    the next test.)"""
    from pathlib import Path

    from downwash.estimation import equation_error_start
    from downwash.records import read_record

    rec = read_record(Path(__file__).parents[1] / "data" / "jsbsim" / "c310-3211-moderate-s5.csv")
    spec = record_spectrum(rec, (0.2 * np.pi, 12.0))
    model = build_model("quasi-steady", rec.aircraft, rec.flight)
    one = {"eq": fit(spec, model, noise_model=noise_model,
                     start=equation_error_start([spec], model)),
           "nominal": fit(spec, model, noise_model=noise_model, start={})}
    best = fit(spec, model, noise_model=noise_model)
    other = "nominal" if worse == "eq" else "eq"
    assert one[other].loglik > one[worse].loglik + 10  # the record does have two optima
    assert best.loglik == pytest.approx(one[other].loglik, abs=1e-6)
    auto = fit(spec, model, noise_model="auto")
    if auto.noise_model == noise_model:
        assert auto.loglik >= best.loglik - 1e-6


def test_the_correlated_fit_reaches_one_optimum_from_both_starts():
    from pathlib import Path

    from downwash.estimation import equation_error_start
    from downwash.records import read_record

    rec = read_record(Path(__file__).parents[1] / "data" / "jsbsim" / "c310-3211-moderate-s5.csv")
    spec = record_spectrum(rec, (0.2 * np.pi, 12.0))
    model = build_model("quasi-steady", rec.aircraft, rec.flight)
    eq = fit(spec, model, noise_model="bands-correlated", start=equation_error_start([spec], model))
    nominal = fit(spec, model, noise_model="bands-correlated", start={})
    assert eq.loglik == pytest.approx(nominal.loglik, abs=1e-3)
    for name in model.parameter_names:
        assert eq.values[name] == pytest.approx(nominal.values[name], rel=1e-3, abs=1e-4)


def test_noise_robust_errors_hold_where_the_noise_model_is_rough():
    """Turbulence, the vane offset free, correlated band noise: the bounds are too narrow.

    ATTAS-like 25 s multisine records with moderate Dryden turbulence (the vane
    sees the gust), realistic sensor noise, fitted with ``bands-correlated``
    noise and ``alpha-vane-offset`` free (truth 0). The gust's cross-output
    structure turns with frequency, which one covariance per band describes
    roughly: mean ((estimate - truth)/se)^2 over the six derivatives is well
    above 1 with the Cramér-Rao bounds and near 1 with the cluster-robust
    sandwich (these 24 records: 1.84 and 1.10; 40: 1.87 and 1.16, Cm_q alone 3.11 and 1.27).
    """
    from downwash.aircraft import builtin_aircraft
    from downwash.likelihood import NoiseSpec

    ac, fc = builtin_aircraft("attas")
    truth = {"CL_alpha": 5.21, "CL_q": 4.86, "CL_delta_e": 0.74, "Cm_alpha": -1.061,
             "Cm_q": -15.96, "Cm_delta_e": -2.43}
    model = build_model("quasi-steady+alpha-vane-offset", ac, fc)
    z_model, z_robust = [], []
    for seed in range(24):
        rec = simulate(build_model("quasi-steady", ac, fc), truth, input="multisine",
                       duration=25.0, seed=100 + seed, noise="realistic", turbulence="moderate")
        res = fit(record_spectrum(rec, BAND), model, noise_model=NoiseSpec("bands-correlated"))
        table, robust = res.estimate_table(), res.estimate_table(corrected=True)
        z_model += [((table[n][0] - v) / table[n][1]) ** 2 for n, v in truth.items()]
        z_robust += [((robust[n][0] - v) / robust[n][1]) ** 2 for n, v in truth.items()]
    assert np.mean(z_model) > 1.5, np.mean(z_model)
    assert 0.7 < np.mean(z_robust) < 1.4, np.mean(z_robust)


@pytest.mark.parametrize("noise_model", ["white", "bands-correlated"])
def test_the_relaxation_ends_at_an_exact_optimum(noise_model):
    """The relaxation minimises loosely while the noise densities move, then once tightly.

    Refitted from its own optimum with its final densities held, the fit does
    not move: every estimate within 2e-5 of its standard error (a JSBSim c310
    record in turbulence, where the relaxation takes most steps; 1.4e-6 and
    6e-6 measured, 7.7e-4 and 3.1e-5 with every minimisation stopped at 1e-4).
    The densities of a correlated model are complex and are held as given.
    """
    from pathlib import Path

    from downwash.records import read_record

    rec = read_record(Path(__file__).parents[1] / "data" / "jsbsim" / "c310-3211-moderate-s5.csv")
    spec = record_spectrum(rec, (0.2 * np.pi, 12.0))
    model = build_model("quasi-steady", rec.aircraft, rec.flight)
    first = fit(spec, model, noise_model=noise_model, start={})
    again = fit(spec, model, noise_model=noise_model, start=first.values,
                noise_psd=[np.asarray(first.noise_levels[0])])
    assert first.n_iterations > 2
    z = (again.estimates - first.estimates) / first.standard_errors
    assert np.max(np.abs(z)) < 2e-5, dict(zip(first.free, z, strict=True))
