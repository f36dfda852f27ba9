"""The data system's nuisances: the skew effects, the priors' builder, sample and diagnose.

* ``alpha-skew`` and ``az-skew`` recover a simulated recording skew exactly on
  noise-free records (the simulation shifts the channel by an exact phase);
* :func:`downwash.priors.nuisances.data_system_nuisances`: what is exact and
  left out, the input delay's bounded prior, the skews centred on the
  kinematic check only where the vane's position is known, sensor positions
  bounded by the aircraft, the widest of several records, a prior file that
  names a nuisance winning;
* ``downwash sample`` marginalises them by default and says so (summary and
  JSON), covers the truth of a skewed record, and ``diagnose``'s final
  answer (the same builder) agrees with it;
* a vane outside the aircraft is an error of the report, not an answer.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from downwash.aircraft import SEED_TRUTH, Aircraft, SensorPositions, builtin_aircraft
from downwash.checks import NuisancePriors, check_record
from downwash.cli.main import main
from downwash.diagnose import diagnose
from downwash.estimation import fit
from downwash.models import build_model
from downwash.priors import default_prior_text
from downwash.priors.nuisances import data_system_nuisances, prior_with_nuisances
from downwash.records import write_record
from downwash.simulation import simulate
from downwash.spectra import record_spectrum

AC, FC = builtin_aircraft("seed")
MODEL = build_model("quasi-steady", AC, FC)
TRUTH = {p: SEED_TRUTH[p] for p in MODEL.parameter_names}
DT = 0.02


def _priors(**changes) -> NuisancePriors:
    base = {"record": "r", "sample_interval_s": DT, "input_hold": "linear",
            "input_hold_source": "detected"}
    return NuisancePriors(**{**base, **changes})


# ------------------------------------------------------------------ the effects
@pytest.mark.parametrize("skew, parameter", [("alpha=0.013", "alpha_skew"),
                                             ("az=-0.009", "az_skew")])
def test_a_channel_skew_is_recovered_exactly_without_noise(skew, parameter):
    rec = simulate(MODEL, TRUTH, input="3211", noise="none", skew=skew, declare="nothing")
    model = build_model("quasi-steady+time-delay+alpha-skew+az-skew", AC, FC)
    est = fit(record_spectrum(rec), model).values
    assert est[parameter] == pytest.approx(float(skew.split("=")[1]), abs=1e-7)
    for name in TRUTH:
        assert est[name] == pytest.approx(TRUTH[name], rel=1e-5)


def test_the_skews_are_nuisances_not_loop_candidates():
    from downwash.diagnose.candidates import candidate_list

    assert "alpha-skew" not in candidate_list(None) and "az-skew" not in candidate_list(None)
    assert candidate_list(["alpha-skew"]) == ["alpha-skew"]


# ------------------------------------------------------------------ the builder
def test_an_exact_data_system_marginalises_nothing_and_holds_declared_delays():
    exact = _priors(input_hold="zoh", input_hold_source="declared",
                    declared_delay_s={"elevator": 0.0, "q": 0.0, "alpha": 0.012, "az": 0.0},
                    declared_tolerance_s=dict.fromkeys(("elevator", "q", "alpha", "az"), 0.0),
                    vane_x_m=(0.0, 0.0), accelerometer_x_m=(0.0, 0.0))
    ns = data_system_nuisances([exact], MODEL)
    assert ns.sampled == ()
    assert ns.fixed_values() == {"alpha_skew": 0.012}
    assert len(ns.notes) == 4  # time delay, az skew, vane, accelerometer: exact at zero


def test_the_input_delay_is_bounded_below_by_its_tolerance():
    ns = data_system_nuisances([_priors()], MODEL)  # nothing declared, no staircase seen
    t = ns.get("time_delay").table
    assert t["distribution"] == "TruncatedNormal" and t["maximum"] == math.inf
    assert t["minimum"] == pytest.approx(-DT)
    assert t["mu"] == pytest.approx(DT / 4) and t["sigma"] == pytest.approx(math.hypot(DT,
                                                                                     DT / 4))
    declared = _priors(input_hold="zoh", input_hold_source="declared",
                       declared_delay_s={"elevator": 0.004, "q": 0.010},
                       declared_tolerance_s={"elevator": 0.001, "q": 0.002})
    t = data_system_nuisances([declared], MODEL).get("time_delay").table
    tol = math.hypot(0.001, 0.002)
    assert t["mu"] == pytest.approx(0.006) and t["sigma"] == pytest.approx(tol)
    assert t["minimum"] == pytest.approx(0.006 - tol)


def test_skews_follow_the_check_only_where_the_vane_is_known():
    skews = {"alpha": (0.020, 0.0015), "az": (0.001, 0.004)}
    unknown = data_system_nuisances([_priors(skew_s=skews)], MODEL)
    assert unknown.get("alpha_skew").table["mu"] == 0.0  # a vane ahead reads as late alpha
    known = data_system_nuisances([_priors(skew_s=skews, vane_x_m=(0.0, 0.0))], MODEL)
    t = known.get("alpha_skew").table
    assert t["mu"] == pytest.approx(0.020)
    assert t["sigma"] == pytest.approx(math.hypot(DT, 2 * 0.0015))  # a quarter of its info


def test_sensor_positions_are_bounded_by_the_aircraft():
    aircraft = Aircraft(name="a", mass=900.0, pitch_inertia=2000.0, wing_area=13.0,
                        wing_chord=1.3, length=8.0, height=2.5,
                        sensors=SensorPositions(vane_x=2.0, vane_x_tolerance=0.1, vane_z=0.5,
                                                vane_z_tolerance=0.2, accelerometer_x=0.3,
                                                accelerometer_x_tolerance=0.05))
    model = build_model("quasi-steady", aircraft, FC)
    a0 = 0.1
    ns = data_system_nuisances([_priors(alpha_trim_rad=a0)], model)
    vane = ns.get("vane_offset")
    assert vane.table["distribution"] == "TruncatedNormal"
    assert (vane.table["minimum"], vane.table["maximum"]) == (-8.0, 8.0)
    assert vane.table["mu"] == pytest.approx(2.0 * math.cos(a0) + 0.5 * math.sin(a0))
    assert vane.table["sigma"] == pytest.approx(math.hypot(0.1 * math.cos(a0),
                                                           0.2 * math.sin(a0)))
    assert ns.get("accelerometer_offset").table["mu"] == pytest.approx(0.3)
    assert ns.outside({"vane_offset": [9.0, 1.0]}) and not ns.outside({"vane_offset": [7.0, 1]})
    # no positions: the vane anywhere in the aircraft, the accelerometer at the CG
    bare = build_model("quasi-steady", Aircraft(name="b", mass=900.0, pitch_inertia=2000.0,
                                                wing_area=13.0, wing_chord=1.3, length=8.0),
                       FC)
    ns = data_system_nuisances([_priors()], bare)
    assert ns.get("vane_offset").table["distribution"] == "Uniform"
    assert ns.get("vane_offset").bounds == (-8.0, 8.0)
    assert ns.get("accelerometer_offset") is None
    assert any("accelerometer" in n and "trades with the derivatives" in n for n in ns.notes)


def test_outputs_and_the_models_own_effects_decide_what_is_added():
    model = build_model("quasi-steady+time-delay", AC, FC, outputs=("alpha", "q"))
    ns = data_system_nuisances([_priors()], model)
    names = {n.parameter for n in ns.nuisances}
    assert names == {"alpha_skew", "vane_offset"}  # no az; the model's own delay stays its own


def test_several_records_share_the_widest_prior():
    a = _priors(skew_s={"alpha": (0.01, 0.001)}, vane_x_m=(0.0, 0.0))
    b = _priors(skew_s={"alpha": (0.03, 0.001)}, vane_x_m=(0.0, 0.0), sample_interval_s=0.04)
    t = data_system_nuisances([a, b], MODEL).get("alpha_skew").table
    assert t["mu"] == pytest.approx(0.02)
    assert t["sigma"] == pytest.approx(math.sqrt(math.hypot(0.04, 0.002) ** 2 + 0.01 ** 2))


def test_a_prior_file_that_names_a_nuisance_wins(tmp_path):
    ns = data_system_nuisances([_priors()], MODEL)
    text = default_prior_text(MODEL) + ('\n[parameters.time_delay]\ndistribution = "Normal"\n'
                                        'mu = 0.0\nsigma = 0.001\n')
    model, prior = prior_with_nuisances(text, "mine.toml", MODEL, ns, aircraft=AC,
                                        outputs=MODEL.outputs)
    assert prior.distributions["time_delay"].sigma == 0.001  # the file's
    assert type(prior.distributions["alpha_skew"]).__name__ == "Normal"  # appended
    assert set(prior.names) == set(model.parameter_names)
    assert "appended by downwash" in prior.text
    with pytest.raises(ValueError, match="the prior is for model"):
        prior_with_nuisances(text.replace('model = "quasi-steady"', 'model = "other"'),
                             "mine.toml", MODEL, ns)


# ------------------------------------------------------- sample and diagnose
@pytest.fixture(scope="module")
def skewed(tmp_path_factory):
    """A record with alpha 15 ms late and az 10 ms early, its timing undeclared."""
    folder = tmp_path_factory.mktemp("skewed")
    rec = simulate(MODEL, TRUTH, input="3211", duration=20.0, seed=3, declare="hold",
                   skew="alpha=0.015,az=-0.01")
    path = folder / "skewed.csv"
    write_record(rec, path)
    return rec, path


def test_sample_marginalises_the_timing_by_default_and_says_so(skewed, tmp_path, capsys):
    rec, path = skewed
    prior = tmp_path / "p.toml"
    assert main(["prior", "--model", "quasi-steady", "--out", str(prior)]) == 0
    out = tmp_path / "run.nc"
    assert main(["sample", str(path), "--model", "quasi-steady", "--prior", str(prior),
                 "--out", str(out), "--quiet", "--steps", "3000"]) == 0
    text = capsys.readouterr().out
    assert "data system marginalised: time_delay, alpha_skew, az_skew" in text
    assert main(["summary", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    nuis = summary["nuisances"]
    assert nuis["sampled"] == ["time_delay", "alpha_skew", "az_skew"]
    assert nuis["problems"] == []
    post = summary["parameters"]
    for name, truth in {**TRUTH, "time_delay": 0.0, "alpha_skew": 0.015,
                        "az_skew": -0.01}.items():
        assert abs(post[name]["mean"] - truth) < 3.5 * post[name]["sd"], name
    assert summary["model"] == "quasi-steady+time-delay+alpha-skew+az-skew"
    # opting out leaves the model as asked
    assert main(["sample", str(path), "--model", "quasi-steady", "--prior", str(prior),
                 "--out", str(tmp_path / "off.nc"), "--quiet", "--steps", "600",
                 "--nuisances", "none"]) == 0
    capsys.readouterr()
    assert main(["summary", str(tmp_path / "off.nc"), "--json"]) == 0
    off = json.loads(capsys.readouterr().out)
    assert "nuisances" not in off and off["model"] == "quasi-steady"


def test_diagnose_and_sample_agree(skewed):
    """The same builder's priors: means within 0.5 combined sd, widths within 2x."""
    from downwash.posterior.run import sample_posterior

    rec, _ = skewed
    data = diagnose([rec], "quasi-steady", max_steps=0).to_json()
    band = tuple(data["conditioning"]["band"]["band_rad_s"])
    ns = data_system_nuisances([check_record(rec).priors], MODEL)
    model, prior = prior_with_nuisances(default_prior_text(MODEL), "default", MODEL, ns,
                                        aircraft=AC, outputs=MODEL.outputs)
    run = sample_posterior(record_spectrum(rec, band), model, prior, seed=1, max_steps=4000,
                           fit_prior=ns.gaussian(model))
    assert run.run.converged
    theirs = {**{p: v for e in data["marginalised"]["effects"]
                 for p, v in e["parameters"].items()}, **data["final"]["estimates"]}
    for name in prior.free:
        x = np.asarray(run.tree["posterior"][name]).ravel()
        value, se = theirs[name]
        assert abs(x.mean() - value) < 0.5 * math.hypot(x.std(), se), name
        assert 0.5 < se / x.std() < 2.0, name


def test_without_a_length_the_tail_arm_judges_a_sensor_estimate():
    """A file with a tail arm and no length (as JSBSim's sidecars): a vane estimate farther from
    the CG than the tail arm over 0.35 (the shortest tail-arm fraction of the length the priors
    allow) is an error; the prior stays the effect's range. JSBSim's Cessna 172P in turbulence
    put the vane 9-18 m behind the CG (its 4.8 m tail arm gives 13.7 m; it is 8.3 m long)."""
    from downwash.priors.nuisances import outside_aircraft
    from downwash.results.summary import _nuisances

    jsb = Aircraft(name="c172p", mass=853.0, pitch_inertia=1877.0, wing_area=16.2,
                   wing_chord=1.49, tail_arm=4.785)
    reach, phrase = jsb.reach
    assert reach == pytest.approx(4.785 / 0.35)
    assert "no length" in phrase and "tail arm" in phrase
    vane = data_system_nuisances([_priors()], build_model("quasi-steady", jsb, FC)).get(
        "vane_offset")
    assert vane.bounds == (-20.0, 20.0)  # the prior is not bounded by the guess
    flagged = outside_aircraft({"vane_offset": [-14.1, 2.8]}, jsb)
    assert len(flagged) == 1 and "13.7 m long" in flagged[0]
    assert not outside_aircraft({"vane_offset": [-9.0, 4.3]}, jsb)
    assert Aircraft(**{**jsb.__dict__, "length": 8.28}).reach[0] == 8.28
    bare = Aircraft(name="n", mass=853.0, pitch_inertia=1877.0, wing_area=16.2, wing_chord=1.49)
    assert bare.reach is None and not outside_aircraft({"vane_offset": [-40.0, 1.0]}, bare)
    # sample's summary says so beside its posterior
    stored = {"sampled": ["vane_offset"], "nuisances": [
        {"parameter": "vane_offset", "prior": vane.table, "source": vane.source,
         "bounds": list(vane.bounds)}]}
    row = {"mean": -14.1, "sd": 2.8, "q05": -18.7, "q95": -9.5, "unit": "m"}
    summary = _nuisances(stored, {"vane_offset": row}, jsb)
    assert any("not a sensor position" in p for p in summary["problems"])
    assert not _nuisances(stored, {"vane_offset": {**row, "mean": -3.0}}, jsb)["problems"]


def test_a_vane_outside_the_aircraft_is_an_error_not_an_answer():
    """A 9 m vane lever on an aircraft of 6 m: diagnose holds it at the bound and says so."""
    short = Aircraft(**{**AC.__dict__, "length": 6.0})
    model = build_model("quasi-steady+alpha-vane-offset", short, FC)
    rec = simulate(model, {**TRUTH, "vane_offset": 9.0}, input="3211", duration=20.0, seed=5,
                   declare="nothing")
    data = diagnose([rec], "quasi-steady", aircraft=short, flight=FC, max_steps=0).to_json()
    marg = data["marginalised"]
    assert marg["at_bound"] == {"vane_offset": pytest.approx(6.0)}
    assert any("vane_offset would cross its physical bound" in p for p in marg["problems"])


def test_a_record_not_flown_yet_gets_the_same_priors_for_design():
    from downwash.priors.nuisances import planned_priors
    from downwash.records import DataSystem

    attas, flight = builtin_aircraft("attas")
    model = build_model("quasi-steady", attas, flight)
    ns = data_system_nuisances([planned_priors(0.04, aircraft=attas)], model)
    assert ns.get("vane_offset").table["mu"] == pytest.approx(13.08, abs=0.01)
    assert ns.get("time_delay").table["minimum"] == pytest.approx(-0.04)
    exact = DataSystem(input_hold="zoh", delay_s=dict.fromkeys(("elevator", "q", "alpha",
                                                                "az"), 0.0),
                       delay_tolerance_s=dict.fromkeys(("elevator", "q", "alpha", "az"), 0.0))
    timing = data_system_nuisances([planned_priors(0.04, exact, attas)], model)
    assert {n.parameter for n in timing.sampled} == {"vane_offset", "accelerometer_offset"}
