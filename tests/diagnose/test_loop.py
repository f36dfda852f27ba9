"""diagnose: effects nobody declared are found, named and estimated; clean data gain nothing.

Records are simulated from the seed aircraft (Tables 1-2 of the paper) with a
3211 elevator input and realistic sensor noise, each carrying one effect (or
two) at a size a flight-test engineer would care about. The effect is named
only in the record's notes, which diagnose must never read. Estimates are
compared with the truth in units of their own Cramér-Rao standard error
(three, as the issue asks).

Three library effects cannot be found from a quasi-steady start, and the tests
say so with derived checks instead:

* ``alpha-dot`` is absorbed *exactly* by the quasi-steady derivatives (the
  short-period model has one alpha-dot-like degree of freedom per equation:
  ``M_alpha_dot alpha_dot = M_alpha_dot (Z_alpha alpha + (1 + Z_q) q + Z_de de)``),
  so diagnose must reject it as not identifiable and the quasi-steady
  estimates must equal the absorbed values;
* ``accelerometer-offset`` with alpha, q, az measured and Z_q free is the same
  model as ``alpha-vane-offset`` with the opposite sign (a change of the alpha
  state's reference point), so diagnose must find the vane offset ``-x`` and
  derivatives equal to the exactly transformed ones;
* ``downwash-lag`` and ``indicial-lift`` are, in this band, nearly collinear
  with the quasi-steady derivatives (multiple correlation > 0.9999, or a
  standard error given the others wider than the prior): rejected as not
  identifiable, nothing added.
"""

import json
import math

import numpy as np
import pytest

from downwash.aircraft import SEED_TRUTH, builtin_aircraft
from downwash.diagnose import BIAS, diagnose, plot_bode, plot_residual_spectra, plot_time_histories
from downwash.errors import ModelError, OutputExistsError, SettingsError
from downwash.estimation import fit
from downwash.models import build_model
from downwash.models.forms import derivative_forms
from downwash.simulation import simulate
from downwash.spectra import record_spectrum
from downwash.spectra.band import choose_band
from downwash.spectra.drift import drift_transform

AC, FC = builtin_aircraft("seed")
KZ = FC.density * FC.airspeed * AC.wing_area / (2 * AC.mass)
KM = FC.density * FC.airspeed**2 * AC.wing_area * AC.wing_chord / (2 * AC.pitch_inertia)
H = AC.wing_chord / (2 * FC.airspeed)
SEED = 3
N_SIGMA = 3.0


def _record(model_name, extra=None, *, seed=SEED, input="3211"):
    model = build_model(model_name, AC, FC)
    truth = {**SEED_TRUTH, **(extra or {})}
    return simulate(model, truth, input=input, seed=seed, duration=20.0, noise="realistic")


_CACHE = {}


def _diagnosed(key, model_name, extra=None, **kw):
    if key not in _CACHE:
        _CACHE[key] = diagnose([_record(model_name, extra, **kw)], "quasi-steady")
    return _CACHE[key]


def _within(value_se, truth, n=N_SIGMA):
    value, se = value_se
    assert se > 0
    assert abs(value - truth) <= n * se, f"{value} +/- {se} vs truth {truth}"


# ---------------------------------------------------------------- detection
CASES = [
    ("time-delay", "quasi-steady+time-delay", {"time_delay": 0.08}),
    ("actuator-lag", "quasi-steady+actuator-lag", {"actuator_time_constant": 0.06}),
    ("alpha-vane-offset", "quasi-steady+alpha-vane-offset", {"vane_offset": 3.0}),
    ("unsteady-downwash", "unsteady-downwash", {"downwash_product": SEED_TRUTH[
        "downwash_product"]}),
]


@pytest.mark.parametrize(("effect", "model_name", "extra"), CASES, ids=[c[0] for c in CASES])
def test_an_undeclared_effect_is_named_first_and_estimated(effect, model_name, extra):
    res = _diagnosed(effect, model_name, extra)
    data = res.to_json()
    assert not data["baseline"]["residual_white"]
    assert res.effects_found[0] == effect
    assert res.effects_found == [effect]  # and nothing else is added
    step = data["steps"][0]
    (name, truth), = extra.items()
    _within(step["parameters"][name], truth)
    # the error falls, in every sense reported
    before, after = step["error_before"], step["error_after"]
    assert after["loglik"] > before["loglik"] + 10
    assert after["cost"] < 0.8 * before["cost"]  # same noise densities: comparable
    assert sum(after["rms"][o] / before["rms"][o] for o in before["rms"]) < 3.0
    assert all(after["fit_percent"][o] >= before["fit_percent"][o] - 0.1 for o in before["rms"])
    assert step["delta_bic"] < 0 and step["score"] > 20
    assert data["final"]["residual_white"]
    # the aerodynamic derivatives of the final model are the true ones
    for p in ("CL_alpha", "Cm_alpha", "Cm_q", "Cm_delta_e"):
        _within(data["final"]["estimates"][p], SEED_TRUTH[p])


def test_two_effects_at_once_are_both_found():
    extra = {"time_delay": 0.08, "vane_offset": 3.0}
    res = _diagnosed("two", "quasi-steady+time-delay+alpha-vane-offset", extra)
    assert res.effects_found == ["time-delay", "alpha-vane-offset"]
    est = res.to_json()["final"]["estimates"]
    for name, truth in extra.items():
        _within(est[name], truth)
    steps = res.to_json()["steps"]
    assert steps[1]["error_after"]["rms"]["alpha"] < 0.6 * steps[0]["error_before"]["rms"]["alpha"]


def test_an_output_drift_is_found_as_bias():
    rate = np.deg2rad(0.05)  # 1 deg over the 20 s record
    rec = _record("quasi-steady")
    t = rec.time - rec.time[0]
    rec = rec.with_channels(alpha=rec.channels["alpha"] + rate * t)
    res = diagnose([rec], "quasi-steady")
    assert res.effects_found == [BIAS]
    params = res.to_json()["steps"][0]["parameters"]
    _within(params["drift_alpha"], rate)
    _within(params["drift_q"], 0.0)
    _within(params["drift_az"], 0.0)
    assert res.to_json()["conditioning"]["drift_removed"]["drift_alpha"][0] == pytest.approx(
        params["drift_alpha"][0])


def test_accelerometer_offset_is_found_as_the_equivalent_vane_offset():
    x = 2.0
    res = _diagnosed("accel", "quasi-steady+accelerometer-offset", {"accelerometer_offset": x})
    data = res.to_json()
    assert res.effects_found == ["alpha-vane-offset"]
    step = data["steps"][0]
    _within(step["parameters"]["vane_offset"], -x)
    assert step["equivalent"]["effect"] == "accelerometer-offset"
    _within(step["equivalent"]["parameters"]["accelerometer_offset"], x)
    reason = {r["effect"]: r["reason"] for r in data["rejected"]}["accelerometer-offset"]
    assert "equivalent to alpha-vane-offset" in reason
    # the exact change of variables alpha' = alpha - (x/U) q gives the derivatives seen
    t = SEED_TRUTH
    za, zq, zd = -KZ * t["CL_alpha"], -KZ * H * t["CL_q"], -KZ * t["CL_delta_e"]
    ma, mq = KM * t["Cm_alpha"], KM * H * t["Cm_q"]
    md = KM * t["Cm_delta_e"]
    c = x / FC.airspeed
    expected = {"CL_alpha": -(za - c * ma) / KZ,
                "CL_q": -(zq + c * za - c * mq - c * c * ma) / (KZ * H),
                "CL_delta_e": -(zd - c * md) / KZ, "Cm_q": (mq + c * ma) / (KM * H),
                "Cm_alpha": t["Cm_alpha"], "Cm_delta_e": t["Cm_delta_e"]}
    conditional = data["marginalised"]["conditional_estimates"]  # the loop's own model
    for name, value in expected.items():
        _within(conditional[name], value)
    # the record declares its accelerometer 2 m ahead of the CG (simulate's exact data
    # system): the final answer flies the declared position and returns the physical
    # derivatives, the found vane offset back at zero
    for name in expected:
        _within(data["final"]["estimates"][name], SEED_TRUTH[name])
    _within(data["final"]["estimates"]["vane_offset"], 0.0)


def test_alpha_dot_is_absorbed_exactly_and_reported_not_identifiable():
    cm_ad = -7.0
    res = _diagnosed("alpha-dot", "quasi-steady+alpha-dot",
                     {"CL_alpha_dot": 0.0, "Cm_alpha_dot": cm_ad})
    data = res.to_json()
    assert res.effects_found == []
    reason = {r["effect"]: r["reason"] for r in data["rejected"]}["alpha-dot"]
    assert "singular" in reason
    t = SEED_TRUTH
    za, zq, zd = -KZ * t["CL_alpha"], -KZ * H * t["CL_q"], -KZ * t["CL_delta_e"]
    absorbed = {"Cm_alpha": t["Cm_alpha"] + H * cm_ad * za,
                "Cm_q": t["Cm_q"] + cm_ad * (1 + zq),
                "Cm_delta_e": t["Cm_delta_e"] + H * cm_ad * zd}
    for name, value in absorbed.items():
        _within(data["final"]["estimates"][name], value)
    # the point of the paper: the missing effect biases Cm_q by many standard errors
    value, se = data["final"]["estimates"]["Cm_q"]
    assert abs(value - t["Cm_q"]) > 20 * se


@pytest.mark.parametrize(("effect", "model_name"), [("downwash-lag", "downwash-lag"),
                                                    ("indicial-lift", "indicial-lift")])
def test_near_collinear_effects_are_rejected_not_added(effect, model_name):
    extra = {"downwash_product": SEED_TRUTH["downwash_product"]} if "downwash" in effect else {}
    res = _diagnosed(effect, model_name, extra)
    assert res.effects_found == []
    reason = {r["effect"]: r["reason"] for r in res.to_json()["rejected"]}[effect]
    assert "not identifiable" in reason or "cannot determine" in reason


def test_false_alarm_rate_on_records_without_effect():
    model = build_model("quasi-steady", AC, FC)
    found = []
    for seed in range(10):
        rec = simulate(model, SEED_TRUTH, input="3211", seed=100 + seed, duration=20.0)
        found.append(diagnose([rec], "quasi-steady", max_steps=1).effects_found)
    # a smoke test of the whole loop: no alarm in 10 records. At the design level 0.001
    # per record it false-fails with probability 1 - 0.999^10 = 1.0% (seeds fixed: the
    # run is reproducible); it cannot resolve a 10% rate (passed 35% of the time). The
    # rate itself is resolved to 1% over 700 records in tests/diagnose/test_score.py.
    alarms = sum(bool(f) for f in found)
    assert alarms == 0, found


def test_record_notes_are_never_read(monkeypatch):
    rec = _record("quasi-steady+time-delay", {"time_delay": 0.08})
    lie = rec.replace(notes=("simulated with model quasi-steady+alpha-vane-offset: "
                             "vane_offset=9",))
    import sys

    def boom(*_a, **_k):
        raise AssertionError("diagnose read the truth from the notes")

    monkeypatch.setattr(sys.modules["downwash.simulation.simulate"], "truth_from_notes", boom)
    a = diagnose([lie], "quasi-steady", max_steps=1)
    b = diagnose([rec.replace(notes=())], "quasi-steady", max_steps=1)
    assert a.effects_found == b.effects_found == ["time-delay"]
    assert a.to_json()["steps"][0]["parameters"] == b.to_json()["steps"][0]["parameters"]
    text = json.dumps(a.to_json()["conditioning"])
    assert "vane_offset=9" not in text and "simulated with model" not in text


# ------------------------------------------------------------ report, JSON
def _check_err(err, outputs):
    assert set(err) >= {"rms", "fit_percent", "theil", "loglik"}
    for key in ("rms", "fit_percent", "theil"):
        assert set(err[key]) == set(outputs)
    for o in outputs:
        assert err["rms"][o] >= 0 and err["fit_percent"][o] <= 100
        assert 0 <= err["theil"][o] <= 1
    assert math.isfinite(err["loglik"])


def test_json_has_the_issue_schema_and_validation():
    fitted = _record("quasi-steady+time-delay", {"time_delay": 0.08})
    other = _record("quasi-steady+time-delay", {"time_delay": 0.08}, seed=SEED + 1,
                    input="multisine")
    res = diagnose([fitted], "quasi-steady", validate=[other])
    data = json.loads(json.dumps(res.to_json()))
    outs = ["alpha", "q", "az"]
    b = data["baseline"]
    assert b["model"] == "quasi-steady" and b["effects"] == []
    assert all(len(v) == 2 for v in b["estimates"].values())
    _check_err(b["error"], outs)
    assert isinstance(b["residual_white"], bool)
    for step in data["steps"]:
        assert set(step) >= {"effect", "parameters", "score", "delta_loglik", "error_before",
                             "error_after", "derivative_shift"}
        _check_err(step["error_before"], outs)
        _check_err(step["error_after"], outs)
        assert all(len(v) == 2 for v in step["derivative_shift"].values())
    assert all(set(r) >= {"effect", "reason"} for r in data["rejected"])
    f = data["final"]
    assert f["effects"] == ["time-delay"] and isinstance(f["residual_white"], bool)
    _check_err(f["error"], outs)
    # white residual once the delay is in: the coloured-residual correction changes little
    for name, se in f["standard_errors_corrected"].items():
        assert se == pytest.approx(f["estimates"][name][1], rel=0.35), name
    v = data["validation"]
    _check_err(v["error_before"], outs)
    _check_err(v["error_after"], outs)
    # a real effect improves the prediction of a maneuver it was not fitted to
    assert v["error_after"]["loglik"] > v["error_before"]["loglik"]
    assert v["error_after"]["rms"]["q"] < v["error_before"]["rms"]["q"]
    # both derivative forms where mass and inertia are known
    forms = f["derivatives"]
    assert forms["dimensional"]["Z_alpha"][0] == pytest.approx(
        -KZ * forms["nondimensional"]["CL_alpha"][0])
    for fig in (plot_time_histories(res), plot_bode(res), plot_residual_spectra(res),
                plot_time_histories(res, validation=True)):
        assert fig.axes
    import matplotlib.pyplot as plt

    plt.close("all")


def test_a_short_delay_is_not_read_as_its_twin_the_actuator_lag():
    """A 15 ms delay (a held input's half sample and a little): the two twins score alike,
    and the lag's refit fits a hair better (seed 3); the always-present delay is kept."""
    res = _diagnosed("short-delay", "quasi-steady+time-delay", {"time_delay": 0.015})
    data = res.to_json()
    assert res.effects_found == ["time-delay"]
    refits = {r["effect"]: r["delta_loglik"] for r in data["steps"][0]["refitted"]}
    assert 0 < refits["actuator-lag"] - refits["time-delay"] < 0.5 * math.log(200)
    why = next(r["reason"] for r in data["rejected"] if r["effect"] == "actuator-lag")
    assert "time-delay" in why  # its twin: kept at step 1, and so not tried beside it later
    _within(data["steps"][0]["parameters"]["time_delay"], 0.015)


def test_cli_diagnose_json_and_report_folder(tmp_path, capsys):
    from downwash.cli import main
    from downwash.records import write_record

    path = tmp_path / "rec.csv"
    write_record(_record("quasi-steady+actuator-lag", {"actuator_time_constant": 0.06}), path)
    assert main(["diagnose", str(path), "--model", "quasi-steady", "--json",
                 "--max-effects", "1"]) == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert captured.err == ""  # quiet under --json
    assert [s["effect"] for s in data["steps"]] == ["actuator-lag"]
    out = tmp_path / "report"
    assert main(["diagnose", str(path), "--model", "quasi-steady", "--out", str(out),
                 "--band", "0.7", "10", "--max-effects", "1", "--quiet"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"report.md", "diagnose.json", "time_history.png", "bode.png",
            "residual_spectra.png"} <= names
    assert json.loads((out / "diagnose.json").read_text())["conditioning"]["band"][
        "source"] == "user"
    assert "actuator-lag" in (out / "report.md").read_text()
    capsys.readouterr()
    assert main(["diagnose", str(path), "--model", "quasi-steady", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["diagnose", str(path), "--model", "quasi-steady", "--out", str(out),
                 "--overwrite", "--max-effects", "0", "--quiet"]) == 0
    assert main(["diagnose", str(path), "--model", "no-such-model"]) == 2


# ------------------------------------------------------------ conditioning
def test_band_suggestion_uses_input_power_and_coherence():
    rec = _record("quasi-steady")
    choice = choose_band([rec])
    lo, hi = choice.band_rad_s
    assert choice.source == "suggested"
    assert 2 * 2 * np.pi / rec.duration <= lo + 1e-12 < hi <= 12.0
    entry = choice.per_record[0]
    assert set(entry["coherence_in_band"]) == {"alpha", "q", "az"}
    assert all(c > 0.6 for c in entry["coherence_in_band"].values())
    user = choose_band([rec], (1.0, 5.0))
    assert user.band_rad_s == (1.0, 5.0) and user.source == "user"
    with pytest.raises(SettingsError, match="band"):
        choose_band([rec], (5.0, 1.0))


def test_drift_transform_is_exact_at_independent_frequencies():
    spec = record_spectrum(_record("quasi-steady"), (0.5, 10.0))
    np.testing.assert_allclose(drift_transform(spec), 1j * spec.duration / spec.omega,
                               rtol=1e-9)


def test_dimensional_and_nondimensional_fits_agree_through_the_conversion():
    rec = _record("quasi-steady")
    spec = record_spectrum(rec, (0.7, 12.0))
    nd = fit(spec, build_model("quasi-steady", AC, FC))
    dm = fit(spec, build_model("quasi-steady-dimensional", AC, FC))
    forms_nd = derivative_forms(nd.model, nd.estimate_table())
    forms_dm = derivative_forms(dm.model, dm.estimate_table())
    for name, (value, se) in forms_nd["dimensional"].items():
        v2, s2 = forms_dm["dimensional"][name]
        assert v2 == pytest.approx(value, rel=1e-4, abs=1e-4 * se)
        assert s2 == pytest.approx(se, rel=1e-3)
    for name, (value, _) in forms_dm["nondimensional"].items():
        assert value == pytest.approx(forms_nd["nondimensional"][name][0], rel=1e-4, abs=1e-4)
    no_mass = build_model("quasi-steady-dimensional",
                          AC.__class__(**{**AC.__dict__, "mass": None}), FC)
    forms = derivative_forms(no_mass, dm.estimate_table())
    assert "CL_alpha" in forms["missing"] and "Cm_alpha" in forms["nondimensional"]


def test_settings_errors_name_the_problem():
    rec = _record("quasi-steady")
    with pytest.raises(ModelError, match="no-such-effect"):
        diagnose([rec], "quasi-steady", candidates=["no-such-effect"])
    with pytest.raises(SettingsError, match="outputs"):
        diagnose([rec.with_channels(az=None)], "quasi-steady", outputs=["az"])
    with pytest.raises(SettingsError, match="at least one"):
        diagnose([], "quasi-steady")


def test_report_folder_refuses_to_overwrite(tmp_path):
    from downwash.diagnose import write_report_folder

    res = diagnose([_record("quasi-steady")], "quasi-steady", max_steps=0)
    out = tmp_path / "d"
    write_report_folder(res, out)
    with pytest.raises(OutputExistsError):
        write_report_folder(res, out)
    write_report_folder(res, out, force=True)
    other = tmp_path / "other"
    other.mkdir()
    (other / "keep.txt").write_text("x")
    with pytest.raises(OutputExistsError, match="not a diagnose folder"):
        write_report_folder(res, other, force=True)


def test_posterior_mode_confirms_the_effect_by_psis_loo():
    """``--posterior``: the final model's elpd beats the baseline's by many standard errors."""
    from downwash.diagnose import default_prior, posterior_comparison

    rec = _record("quasi-steady+time-delay", {"time_delay": 0.08})
    res = diagnose([rec], "quasi-steady")
    assert res.effects_found == ["time-delay"]
    prior = default_prior(res.final_fit.model)
    assert prior.sampled_names == res.final_fit.free
    out = posterior_comparison(res, seed=1, max_steps=4000)
    loo = out["loo"]
    assert out["prefers"] == "final"
    assert loo["baseline"]["elpd_diff"] < -4 * loo["baseline"]["dse"]
    assert abs(out["means"]["final"]["time_delay"] - 0.08) < 0.01


def test_final_answer_is_the_optimum_with_more_mass_not_a_narrow_peak():
    """JSBSim c310, a 1 deg negative 3-2-1-1 in moderate turbulence: with the data-system
    nuisances free the highest optimum is an aircraft without pitch response (Cm_delta_e
    -0.006, 98 of its se from the truth -2.29); the final answer is now the broad physical
    optimum, which holds the truth within its (wide) errors, and the notes say why."""
    from pathlib import Path

    from downwash.records import read_record

    rec = read_record(Path(__file__).parents[1] / "data" / "jsbsim"
                      / "c310-3211-neg-moderate-s18-az+5ms.csv")
    result = diagnose([rec], model="quasi-steady")
    final = result.data["final"]["estimates"]
    optimum = result.data["final"]["optimum"]
    assert optimum["kept"] == "broad" and optimum["loglik"][0] < optimum["loglik"][1]
    assert abs(optimum["passed_over"]["Cm_delta_e"]) < 0.05
    for name in ("Cm_alpha", "Cm_q", "Cm_delta_e"):
        value, se = final[name]
        assert abs(value - rec.truth[name]) < 2.0 * se, name
    assert final["Cm_delta_e"][0] < -0.5


def test_an_effect_that_moves_a_derivative_out_of_its_physical_range_is_rejected():
    """Unit: the effect's own parameter, and a parameter the model had inside its range."""
    from types import SimpleNamespace

    from downwash.diagnose.candidates import out_of_range

    def state(values):
        names = list(values)
        return SimpleNamespace(model=SimpleNamespace(parameter_names=names),
                               fit=SimpleNamespace(free=names,
                                                   estimate_table=lambda: dict(values)))

    before = state({"Cm_q": (-18.2, 0.5)})
    assert out_of_range(state({"Cm_q": (-20.0, 0.6), "downwash_product": (0.3, 0.1)}),
                        before, "downwash-lag") is None
    why = out_of_range(state({"Cm_q": (18.1, 4.0), "downwash_product": (1.4, 0.1)}),
                       before, "downwash-lag")
    assert why.startswith("moves Cm_q from -18.2 to 18.1") and "[-150, 5]" in why
    assert out_of_range(state({"Cm_q": (12.0, 4.0), "downwash_product": (1.4, 0.1)}),
                        before, "downwash-lag") is None  # within 2 se of the range
    already_out = state({"Cm_q": (30.0, 1.0)})
    assert out_of_range(state({"Cm_q": (31.0, 1.0), "downwash_product": (0.3, 0.1)}),
                        already_out, "downwash-lag") is None
    assert "downwash_product" in out_of_range(
        state({"Cm_q": (-18.0, 0.5), "downwash_product": (9.0, 0.1)}), before, "downwash-lag")


def test_downwash_lag_that_trades_pitch_damping_for_a_lag_is_rejected():
    """JSBSim Cessna 172P in calm air (its alpha-dot term a pure derivative): downwash-lag
    was added at step 2 with its product at 1.4 and Cm_q moved from -18.2 to +18 (final
    +34.7 +- 9.4, 5 se from the truth); it is refused now and the final Cm_q is negative."""
    from pathlib import Path

    from downwash.records import read_record

    rec = read_record(Path(__file__).parents[1] / "data" / "jsbsim" / "c172p-3211-none-s11.csv")
    result = diagnose([rec], model="quasi-steady")
    assert "downwash-lag" not in result.data["final"]["model"]
    value, se = result.data["final"]["estimates"]["Cm_q"]
    assert value < 0 and abs(value - rec.truth["Cm_q"]) < 3 * se
    assert any(r["effect"] == "downwash-lag" for r in result.data["rejected"])


def test_an_optimum_out_of_the_physical_range_is_not_kept_for_its_mass():
    """JSBSim c172p, a doublet in moderate turbulence (its elevator held, alpha and az skewed):
    the loop's white fit runs off along a flat direction (CL_alpha 2.3e6 +- 6.6e6) and its
    Laplace mass (296.8, from the huge covariance) beat the coloured refit's optimum inside
    the ranges (268.3) until the second-optimum rule checked the physical ranges."""
    from pathlib import Path

    from downwash.estimation.dynamic_pressure import pressure_conditioned
    from downwash.models import build_model
    from downwash.records import read_record
    from downwash.spectra import record_spectrum

    rec = read_record(Path(__file__).parents[1] / "data" / "jsbsim"
                      / "c172p-doublet-moderate-s16-az+10ms.csv")
    final = diagnose([rec], model="quasi-steady").data["final"]
    assert final.get("optimum", {}).get("kept") != "broad"
    for name in ("CL_alpha", "Cm_alpha", "Cm_q", "Cm_delta_e"):
        assert abs(final["estimates"][name][0]) < 200, (name, final["estimates"][name])
    # the same fit would wreck the records if the dynamic pressure were conditioned with it
    model = build_model("quasi-steady", rec.aircraft, rec.flight)
    spectra = [record_spectrum(rec)]
    records, same, done = pressure_conditioned([rec], spectra, model)
    assert done.skipped and "outside the physical range" in done.skipped
    assert records[0] is rec and same[0] is spectra[0]
