"""Tests of downwash.design and the ``design`` command: the design beats the 3-2-1-1 when flown."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from downwash._resources import shipped_prior
from downwash.aircraft import SEED_TRUTH, FlightCondition, load_aircraft
from downwash.cli import main
from downwash.design import (
    baseline_inputs,
    design_input,
    fly_inputs,
    make_problem,
    score_input,
)
from downwash.design.criterion import criterion, information_kernels
from downwash.design.envelope import inside_envelope
from downwash.errors import SettingsError
from downwash.estimation import fit
from downwash.models import build_model
from downwash.priors import load_prior, parse_prior
from downwash.simulation import read_input_file, simulate
from downwash.spectra.spectrum import record_spectrum

AMPLITUDE = np.deg2rad(2.0)
TOTTER_TRUTH = {"CL_alpha": 6.8, "CL_q": 0.0, "CL_delta_e": 0.41, "Cm_alpha": -1.54,
                "Cm_q": -33.2, "Cm_delta_e": -1.83}
"""SIDPAC's output-error estimates for Twin Otter maneuver 018 (priors/totter-quasi-steady)."""


def _seed_problem(n_draws: int = 8, **kw):
    aircraft, flight = load_aircraft("seed")
    model = build_model("unsteady-downwash", aircraft, flight, outputs=("alpha", "q", "az"))
    prior = load_prior(shipped_prior("seed-weak"), model.parameter_names, aircraft=aircraft)
    kw = {"duration": 20.0, "amplitude_rad": AMPLITUDE, **kw}
    return make_problem(model, prior, n_draws=n_draws, **kw)


@pytest.fixture(scope="module")
def seed_problem():
    return _seed_problem()


@pytest.fixture(scope="module")
def seed_design(seed_problem):
    return design_input(seed_problem, "multisine")


def test_settings_are_checked():
    with pytest.raises(SettingsError, match="target"):
        _seed_problem(targets=["Cm_nonsense"])
    with pytest.raises(SettingsError, match="amplitude"):
        aircraft, flight = load_aircraft("seed")
        model = build_model("unsteady-downwash", aircraft, flight)
        prior = load_prior(shipped_prior("seed-weak"), model.parameter_names)
        make_problem(model, prior, duration=20.0, amplitude_rad=0.0)
    with pytest.raises(SettingsError, match="family"):
        design_input(_seed_problem(n_draws=4), "sawtooth")
    with pytest.raises(SettingsError, match="elevator travel of 10 deg"):
        _seed_problem(n_draws=4, amplitude_rad=np.deg2rad(30.0))
    with pytest.raises(SettingsError, match="nuisance time_delay: not a free parameter"):
        _seed_problem(n_draws=4, nuisance_sd={"time_delay": 0.005})
    with pytest.raises(SettingsError, match="at least 2 s before"):
        _seed_problem(n_draws=4, duration=3.0)


def test_a_six_second_maneuver_is_designed():
    """SIDPAC's maneuvers last 6-8 s: no minimum duration above that.

    A 6 s record leaves the multisine 4 s before its 2 s tail. Under the same
    peak it then has about 30 % less energy than the 2.8 s 3-2-1-1 (a square
    wave's peak factor is 1), and it does not beat the 3-2-1-1's criterion
    (-4.84 against -5.13 here): what is true, and checked, is that it is the
    better spectrum per unit energy (the 3-2-1-1 scaled to its energy scores
    worse), that it beats the package's multisine of that peak, and that the
    multistep designed for the same 6 s beats the 3-2-1-1.
    """
    problem = _seed_problem(n_draws=4, duration=6.0)
    result = design_input(problem, "multisine")
    assert result.time[-1] == pytest.approx(6.0)
    designed, plain = result.scores["designed"], result.scores["multisine"]
    assert designed.criterion < plain.criterion
    for target, sd in designed.sd.items():
        assert sd < 0.9 * plain.sd[target]
    s3211 = baseline_inputs(problem, result.amplitude_rad)["3211"]
    energy = np.sum(result.input**2) / np.sum(s3211**2)
    assert energy < 0.8
    assert designed.criterion < score_input(problem, np.sqrt(energy) * s3211).criterion
    stepped = design_input(problem, "multistep")
    assert stepped.time[-1] == pytest.approx(6.0)
    assert stepped.scores["designed"].criterion < stepped.scores["3211"].criterion


def test_draws_are_plausible_and_default_targets(seed_problem):
    assert seed_problem.targets == ("Cm_q", "downwash_product")
    assert np.all(seed_problem.model.is_stable(seed_problem.draws))
    assert np.all(inside_envelope(seed_problem.model, seed_problem.draws))


def test_criterion_gradient_matches_differences(seed_problem):
    kernels = information_kernels(seed_problem, seed_problem.omega)
    rng = np.random.default_rng(3)
    power = rng.uniform(0.5, 1.5, seed_problem.omega.size) * 1e-4
    value, grad = criterion(kernels, power, seed_problem)
    for k in (0, 5, 17):
        h = 1e-3 * power[k]
        up = power.copy()
        up[k] += h
        down = power.copy()
        down[k] -= h
        diff = (criterion(kernels, up, seed_problem, False)[0]
                - criterion(kernels, down, seed_problem, False)[0]) / (2 * h)
        assert diff == pytest.approx(grad[k], rel=1e-4)


def test_multisine_respects_limits_and_beats_baselines(seed_design):
    u, peak = seed_design.input, seed_design.amplitude_rad
    limits = seed_design.problem.limits
    assert peak <= AMPLITUDE * (1 + 1e-12)
    assert abs(u[0]) < 0.02 * peak  # starts at a zero crossing, from trim
    assert seed_design.scores["designed"].peak_factor < 1.3
    designed, s3211 = seed_design.scores["designed"], seed_design.scores["3211"]
    assert designed.alpha_excursion <= limits.alpha_excursion * (1 + 1e-6)
    assert designed.load_factor_excursion <= limits.load_factor_excursion * (1 + 1e-6)
    if peak < AMPLITUDE:  # scaled to a limit, and said so in one line
        assert any("excursion" in n and "scaled" in n for n in seed_design.notes)
    assert designed.criterion < s3211.criterion
    for target, sd in designed.sd.items():
        assert sd < 0.75 * s3211.sd[target] < seed_design.scores["doublet"].sd[target]
        assert sd < 0.9 * seed_design.scores["multisine"].sd[target]
        lo, hi = designed.sd_range[target]
        assert lo <= sd <= hi


def test_noise_free_flight_of_the_design_recovers_the_truth(seed_problem, seed_design):
    """The input ends early enough for the end terms: no bias from unsettled memory."""
    truth = np.array([SEED_TRUTH[p] for p in seed_problem.model.parameter_names])
    record = simulate(seed_problem.model, truth, input=seed_design.input, duration=20.0,
                      noise="none")
    result = fit(record_spectrum(record), seed_problem.model,
                 noise_psd=[seed_problem.coefficient_variance])
    # within a tenth of the standard error the realistic noise would give (noise-free data)
    assert np.all(np.abs(result.estimates - truth) < 0.15 * result.standard_errors)
    tail = seed_design.time > seed_problem.active
    assert np.all(seed_design.input[tail] == 0.0)


def test_multistep_is_a_pulse_train_on_its_grid_and_beats_3211(seed_problem):
    fast = replace(seed_problem, limits=replace(seed_problem.limits, elevator_rate=100.0,
                                                alpha_excursion=1.0,
                                                load_factor_excursion=10.0))
    result = design_input(fast, "multistep", step_grid=0.5)
    levels = set(np.round(result.input / AMPLITUDE, 12))
    assert levels <= {-1.0, 0.0, 1.0}
    switches = result.time[1:][np.diff(result.input) != 0]
    np.testing.assert_allclose(switches / 0.5, np.round(switches / 0.5), atol=1e-9)
    assert result.scores["designed"].criterion < result.scores["3211"].criterion


def test_a_multistep_is_ramped_at_the_rate_limit(seed_problem):
    result = design_input(seed_problem, "multistep")
    rate = seed_problem.limits.elevator_rate
    assert np.max(np.abs(np.diff(result.input))) / seed_problem.dt <= rate * (1 + 1e-9)
    assert any(n.startswith("elevator rate: steps ramped") for n in result.notes)


def test_flown_design_beats_3211_as_predicted(seed_problem, seed_design):
    """Seed aircraft, unsteady downwash: 6 flights each, fit sd and prediction agree."""
    truth = np.array([SEED_TRUTH[p] for p in seed_problem.model.parameter_names])
    base = baseline_inputs(seed_problem, seed_design.amplitude_rad)
    inputs = {"designed": seed_design.input, "3211": base["3211"]}
    flown = fly_inputs(seed_problem, truth, inputs, seeds=range(6))
    for target in seed_problem.targets:
        for name in inputs:
            got = flown[name]
            assert got["fit_sd"][target] == pytest.approx(got["predicted_sd"][target], rel=0.1)
            assert got["spread"][target] < 2.5 * got["fit_sd"][target]
            assert abs(got["bias"][target]) < 1.5 * got["fit_sd"][target]
        assert flown["designed"]["fit_sd"][target] < 0.6 * flown["3211"]["fit_sd"][target]
    ridge = "Cm_q/downwash_product"
    assert flown["designed"]["ridge_r"][ridge] < flown["3211"]["ridge_r"][ridge]


def test_second_aircraft_totter_quasi_steady():
    aircraft, _ = load_aircraft("totter")
    flight = FlightCondition(airspeed=71.9, density=1.029)  # maneuver 018's flight condition
    model = build_model("quasi-steady", aircraft, flight, outputs=("alpha", "q", "az"))
    prior = load_prior(shipped_prior("totter-quasi-steady"), model.parameter_names)
    problem = make_problem(model, prior, duration=20.0, amplitude_rad=AMPLITUDE,
                           targets=("Cm_alpha", "Cm_q"), n_draws=8)
    result = design_input(problem, "multisine")
    truth = np.array([TOTTER_TRUTH[p] for p in model.parameter_names])
    inputs = {"designed": result.input,
              "3211": baseline_inputs(problem, result.amplitude_rad)["3211"]}
    flown = fly_inputs(problem, truth, inputs, seeds=range(4))
    for target in problem.targets:
        assert flown["designed"]["fit_sd"][target] < 0.75 * flown["3211"]["fit_sd"][target]


def test_score_at_one_aircraft_is_a_prediction(seed_problem, seed_design):
    truth = np.array([SEED_TRUTH[p] for p in seed_problem.model.parameter_names])
    one = score_input(seed_problem, seed_design.input, truth)
    assert set(one.sd) == set(seed_problem.targets)
    assert set(one.ridge_r) == {"Cm_alpha/Cm_q", "Cm_alpha/downwash_product",
                                "Cm_q/downwash_product"}
    assert list(one.ridge_r)[0] == "Cm_q/downwash_product"  # the targets' pair first
    assert all(0 <= r <= 1 for r in one.ridge_r.values())


def test_cli_json_and_the_file_simulate_reads(tmp_path, capsys):
    out = tmp_path / "input.csv"
    code = main(["design", "--aircraft", "seed", "--model", "unsteady-downwash", "--prior",
                 "seed-weak", "--duration", "12", "--amplitude-deg", "2", "--target",
                 "Cm_q,downwash_product", "--family", "multisine", "--prior-draws", "4",
                 "--out", str(out), "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert {"targets", "expected_sd", "input", "scores", "notes", "duration_s"} <= set(data)
    assert data["targets"] == ["Cm_q", "downwash_product"]
    assert set(data["expected_sd"]) == {"designed", "3211", "doublet", "multisine"}
    assert all(set(v) == set(data["targets"]) for v in data["expected_sd"].values())
    assert data["input"] == str(out)
    time, u = read_input_file(out)
    assert time[-1] == pytest.approx(12.0)
    assert np.max(np.abs(u)) == pytest.approx(data["amplitude_rad"])
    assert data["amplitude_rad"] <= AMPLITUDE * (1 + 1e-12)
    flight = tmp_path / "flight.csv"
    assert main(["simulate", "--input", str(out), "--out", str(flight)]) == 0
    assert main(["design", "--prior", "seed-weak", "--duration", "12", "--prior-draws", "4",
                 "--out", str(out)]) == 2  # exists: not replaced without --force
    assert "exists" in capsys.readouterr().err


def test_cli_errors_are_one_line(tmp_path, capsys):
    out = str(tmp_path / "input.csv")
    assert main(["design", "--prior", "seed-weak", "--target", "CL_nonsense",
                 "--prior-draws", "4", "--out", out]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("downwash design: error:") and "\n" not in err
    assert main(["design", "--prior", "seed-weak", "--amplitude-deg", "-1", "--out", out]) == 2
    assert "--amplitude-deg" in capsys.readouterr().err


@pytest.mark.parametrize(("amplitude", "says"), [
    ("30", "more than the elevator travel of 10 deg"),
    ("0.035", "buried in the sensor noise"),  # 2 deg written in radians
])
def test_implausible_amplitudes_are_refused(tmp_path, capsys, amplitude, says):
    out = tmp_path / "input.csv"
    assert main(["design", "--aircraft", "totter", "--model", "quasi-steady", "--prior",
                 "totter-quasi-steady", "--duration", "8", "--amplitude-deg", amplitude,
                 "--prior-draws", "4", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert says in err and "\n" not in err
    assert not out.exists()


@pytest.mark.parametrize(("aircraft", "model", "prior"), [
    ("totter", "quasi-steady", "totter-quasi-steady"),
    ("attas", "quasi-steady", "attas-quasi-steady"),
    ("attas", "unsteady-downwash", None)])
def test_cli_designs_for_the_shipped_aircraft(tmp_path, capsys, aircraft, model, prior):
    """The shipped aircraft files carry a [flight] table: design needs no file of the user's."""
    if prior is None:  # the model's default prior, as `downwash prior` writes it
        prior = str(tmp_path / "prior.toml")
        assert main(["prior", "--aircraft", aircraft, "--model", model, "--out", prior]) == 0
        capsys.readouterr()
    out = tmp_path / "input.csv"
    assert main(["design", "--aircraft", aircraft, "--model", model, "--prior", prior,
                 "--duration", "12", "--prior-draws", "4", "--out", str(out), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    designed, baseline = data["expected_sd"]["designed"], data["expected_sd"]["3211"]
    assert all(designed[t] < baseline[t] for t in data["targets"])
    flight = tmp_path / "flight.csv"
    assert main(["simulate", "--aircraft", aircraft, "--model", model, "--input", str(out),
                 "--out", str(flight)]) == 0


def test_cli_table_has_units_and_fits(tmp_path, capsys):
    out = tmp_path / "input.csv"
    assert main(["design", "--aircraft", "totter", "--model", "quasi-steady", "--prior",
                 "totter-quasi-steady", "--duration", "12", "--prior-draws", "4",
                 "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    header = next(line for line in lines if line.lstrip().startswith("unit"))
    assert header.split() == ["unit", "designed", "3211", "doublet", "multisine"]
    assert next(line for line in lines if line.startswith("Cm_q")).split()[1] == "1/rad"
    assert next(line for line in lines if line.startswith("alpha excursion")).split()[2] \
        == "deg"
    table = lines[lines.index(header):next(i for i, line in enumerate(lines)
                                           if line.startswith("wrote "))]
    assert len(table) >= 7  # header, Cm_q, its range, |r|, peak factor, two excursions
    assert max(len(line) for line in table) <= 100


# --------------------------------------------- the expected sd against independent sums
SHARP = {"Cm_q": ("mu = -10.0\nsigma = 15.0", "mu = -16.0\nsigma = 0.08"),
         "downwash_product": ('distribution = "Uniform"\nminimum = 0.0\nmaximum = 1.5',
                              'distribution = "Normal"\nmu = 0.3\nsigma = 0.01')}
"""Priors on the targets sharper than the data (sd about 0.25 and 0.03 at the 3-2-1-1)."""


def _problem_with(sharp: bool, n_draws: int = 4):
    aircraft, flight = load_aircraft("seed")
    model = build_model("unsteady-downwash", aircraft, flight, outputs=("alpha", "q", "az"))
    text = open(shipped_prior("seed-weak"), encoding="utf-8").read()
    if sharp:
        for old, new in SHARP.values():
            assert old in text
            text = text.replace(old, new)
    prior = parse_prior(text, "design-prior.toml", model.parameter_names, aircraft=aircraft)
    return make_problem(model, prior, duration=20.0, amplitude_rad=AMPLITUDE,
                        n_draws=n_draws)


def _information_by_hand(problem, u, theta):
    """``2 Re sum J^H S^-1 J`` with J the derivative of the simulated record's spectrum.

    The records are flown by ``simulate`` and transformed (noise-free), nothing of the
    likelihood or its Jacobian: the Fisher information of the Fourier coefficients
    themselves, without the end states the fit profiles out.
    """
    model, names = problem.model, list(problem.model.parameter_names)
    columns = []
    for name in problem.prior.free:
        step = 1e-5 * max(abs(theta[names.index(name)]), 1e-2)
        ys = []
        for sign in (1, -1):
            moved = theta.copy()
            moved[names.index(name)] += sign * step
            record = simulate(model, moved, input=u, duration=problem.duration, dt=problem.dt,
                              noise="none")
            ys.append(record_spectrum(record).outputs)
        columns.append((ys[0] - ys[1]) / (2 * step))
    jac = np.array(columns)
    return 2.0 * np.einsum("iof,jof,o->ij", jac.conj(), jac,
                           1.0 / problem.coefficient_variance).real


@pytest.mark.parametrize("sharp", [False, True], ids=["vague-prior", "sharp-prior"])
def test_expected_sd_is_the_fisher_information_by_hand(sharp):
    """score_input's sd against ``(F + P)^-1`` with F summed by hand and P the prior's.

    The fit profiles the two end states out, which can only lose information: the
    score's sd is at least the hand sum's, and measured 0.8 % above it (Cm_q, 3-2-1-1,
    vague prior); allow 3 %. With the sharp prior the answer is mostly the prior's, and
    an sd computed without the prior's precision would be three times too large.
    """
    problem = _problem_with(sharp)
    truth = np.array([SEED_TRUTH[p] for p in problem.model.parameter_names])
    u = baseline_inputs(problem)["3211"]
    info = _information_by_hand(problem, u, truth)
    precision = np.diag([1.0 / problem.prior.distributions[n].variance
                         for n in problem.prior.free])
    cov = np.linalg.inv(info + precision)
    data_only = np.linalg.inv(info)
    got = score_input(problem, u, truth).sd
    for target in problem.targets:
        i = problem.prior.free.index(target)
        expected = np.sqrt(cov[i, i])
        assert expected <= got[target] <= 1.03 * expected, (target, got[target], expected)
        if sharp:
            assert np.sqrt(data_only[i, i]) > 2.5 * expected  # the prior decides
        else:
            assert np.sqrt(data_only[i, i]) < 1.01 * expected  # the data decide


@pytest.mark.parametrize("sharp", [False, True], ids=["vague-prior", "sharp-prior"])
def test_criterion_is_the_prior_mean_log_det_by_hand(sharp):
    """The criterion against ``mean_d log det [(sum_k p_k M_k(theta_d) + P)^-1]_TT``, with
    each frequency's information ``M_k`` from central differences of the model's
    frequency response written here, and P the prior's precisions."""
    problem = _problem_with(sharp)
    omega = problem.omega
    names = list(problem.model.parameter_names)
    free = [names.index(n) for n in problem.prior.free]
    rng = np.random.default_rng(5)
    power = rng.uniform(0.5, 1.5, omega.size) * 1e-4
    precision = np.diag([1.0 / problem.prior.distributions[n].variance
                         for n in problem.prior.free])
    t = [problem.prior.free.index(n) for n in problem.targets]
    logdets = []
    for theta in problem.draws:
        dh = []
        for j in free:
            step = 1e-5 * max(abs(theta[j]), 1e-2)
            up, down = theta.copy(), theta.copy()
            up[j] += step
            down[j] -= step
            h = problem.model.frequency_response(omega, np.array([up, down]))[:, :, 0, :]
            dh.append((h[0] - h[1]) / (2 * step))
        dh = np.array(dh)  # (k, out, freq)
        kernels = 2.0 * np.einsum("iof,jof,o->fij", dh.conj(), dh,
                                  1.0 / problem.coefficient_variance).real
        cov = np.linalg.inv(np.einsum("f,fij->ij", power, kernels) + precision)
        logdets.append(np.linalg.slogdet(cov[np.ix_(t, t)])[1])
    value, _ = criterion(information_kernels(problem, omega), power, problem, False)
    assert value == pytest.approx(np.mean(logdets), rel=1e-6, abs=1e-6)


def test_a_frequency_cap_keeps_the_design_below_it(tmp_path, capsys):
    """``--max-frequency`` (where the model stops holding): the criterion counts information
    only below it and the multisine's power stays there; a cap that is not positive, or
    one that leaves fewer than two harmonics, is refused by name."""
    from downwash.spectra.fourier import finite_fourier_transform

    capped = _seed_problem(n_draws=4, max_frequency_rad_s=6.0)
    assert capped.omega.max() <= 6.0 and capped.omega.size >= 2
    assert _seed_problem(n_draws=4).omega.max() > 11.0
    u = design_input(capped, "multisine").input
    dt = capped.dt
    w = np.linspace(0.2, 25.0, 600)
    power = np.abs(finite_fourier_transform(u, dt, w)) ** 2
    assert power[w > 7.0].sum() < 0.02 * power.sum()
    out = str(tmp_path / "input.csv")
    for bad in ("0", "-3", "nan"):
        assert main(["design", "--prior", "seed-weak", "--max-frequency", bad,
                     "--prior-draws", "4", "--out", out]) == 2
        assert "--max-frequency" in capsys.readouterr().err
    assert main(["design", "--prior", "seed-weak", "--max-frequency", "0.3",
                 "--prior-draws", "4", "--out", out]) == 2
    assert "two harmonics below 0.3 rad/s" in capsys.readouterr().err
