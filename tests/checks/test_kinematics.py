"""The kinematic data-compatibility check: ``downwash check`` and the gate before a fit.

Truth from three independent places:

* records of ``downwash.simulate`` (exact two-state and four-state kinematics,
  known skews, injected unit mix-ups, flipped signs and biases);
* a record integrated here from the kinematic equations themselves
  (``alpha = integral of q + az/U``, in closed form, nothing of the package's);
* the JSBSim records in tests/data/jsbsim (an independent simulator's six
  degrees of freedom) and the real records under DOWNWASH_DATA (skipped with a
  reason when absent), where no unit or sign problem may be reported; the
  ATTAS q bias is checked against the FVSysID book's flight-path
  reconstruction (test case 22: b_q = 3.40891e-3 rad/s, chapter06
  umr_reg_attas.m).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from downwash.aircraft import ATTAS, SEED_TRUTH, SensorPositions, builtin_aircraft
from downwash.checks import check_before_fit, check_record, kinematic_check
from downwash.checks.compatibility import DEGREES, _ambiguous, _explanations
from downwash.cli.main import main
from downwash.errors import RecordError
from downwash.models import build_model
from downwash.models.effects.speed_attitude import ILLUSTRATIVE_TRUTH
from downwash.records import Record, data_dir, flight_file, read_any, read_record, write_record
from downwash.records.record import DownwashWarning, plausibility
from downwash.simulation import simulate

JSBSIM = Path(__file__).parents[1] / "data" / "jsbsim"
BOOK_Q_BIAS = 3.40891e-3  # [rad/s] FVSysID test case 22 (chapter06 umr_reg_attas.m)


def _seed_record(input="3211", seed=0, amplitude_deg=2.0, **kwargs):
    aircraft, flight = builtin_aircraft("seed")
    model = build_model("quasi-steady", aircraft, flight)
    truth = {p: SEED_TRUTH[p] for p in model.parameter_names}
    return simulate(model, truth, input=input, seed=seed,
                    amplitude_rad=math.radians(amplitude_deg), **kwargs)


def _four_state_record(seed=0, **kwargs):
    aircraft, flight = builtin_aircraft("seed")
    model = build_model("longitudinal", aircraft, flight,
                        outputs=("alpha", "q", "az", "airspeed", "theta"))
    truth = {p: SEED_TRUTH.get(p, ILLUSTRATIVE_TRUTH.get(p, 0.0)) for p in model.parameter_names}
    return simulate(model, truth, input="3211", seed=seed, **kwargs)


def _within(estimate, truth, k=3.0):
    value, se = estimate
    return abs(value - truth) <= k * se


# ------------------------------------------------------------ simulated known truth


def test_a_clean_record_has_no_problems_and_unit_scales():
    for seed in range(3):
        report = check_record(_seed_record("multisine", seed))
        assert report.problems == []
        ch = report.check.channels
        assert _within(ch["alpha"].scale, 1.0) and _within(ch["az"].scale, 1.0)
        assert _within(ch["alpha"].skew_s, 0.0) and _within(ch["az"].skew_s, 0.0)
        assert ch["q"].scale == (1.0, 0.0) and ch["q"].skew_s == (0.0, 0.0)


@pytest.mark.parametrize("input", ["3211", "multisine"])
def test_alpha_recorded_20_ms_late_is_measured_within_6_ms(input):
    for seed in range(4):
        report = check_record(_seed_record(input, seed, skew="alpha=0.02"))
        value, se = report.check.channels["alpha"].skew_s
        assert abs(value - 0.02) < 0.006, (seed, value, se)
        assert abs(value - 0.02) < 3 * se
        skews = [f for f in report.findings if f.kind == "skew"]
        assert skews and skews[0].channel == "alpha" and "late relative to q" in skews[0].message
        assert report.priors.skew_s["alpha"][0] == pytest.approx(value)


def _small():
    """A 0.25 deg 3-2-1-1: q peaks under 3 deg/s and alpha under 0.7 deg."""
    return _seed_record("3211", 0, amplitude_deg=0.25)


def test_q_in_deg_s_labelled_rad_s_is_refused_by_name():
    rec = _small()
    q = rec.channels["q"] * DEGREES
    assert np.max(np.abs(q)) < 3.0  # under the peak test's 3 rad/s: it passes that one
    bad = rec.with_channels(q=q)
    assert plausibility(bad) == []
    report = check_record(bad)
    fatal = report.fatal
    assert len(fatal) == 1 and fatal[0].channel == "q" and fatal[0].kind == "unit"
    assert "q: looks in deg/s labelled rad/s" in fatal[0].message
    assert "az, an acceleration, cannot carry a degree factor" in fatal[0].message
    scale = report.check.channels["alpha"].scale[0]
    assert 1 / 1.5 < scale * DEGREES < 1.5


def test_alpha_in_degrees_labelled_rad_is_refused_by_name():
    rec = _small()
    alpha = rec.channels["alpha"] * DEGREES
    assert np.max(np.abs(alpha)) < 0.7  # under the peak test's 0.7 rad
    bad = rec.with_channels(alpha=alpha)
    assert plausibility(bad) == []
    fatal = check_record(bad).fatal
    assert [(f.channel, f.kind) for f in fatal] == [("alpha", "unit")]
    assert fatal[0].message.startswith("alpha: looks in degrees labelled rad")


@pytest.mark.parametrize("channel", ["alpha", "q", "az"])
def test_a_flipped_sign_is_found_and_blamed(channel):
    rec = _seed_record("multisine", 1)
    bad = rec.with_channels(**{channel: -rec.channels[channel]})
    fatal = check_record(bad).fatal
    assert [(f.channel, f.kind) for f in fatal] == [(channel, "sign")], fatal


def test_az_in_g_labelled_m_s2_is_a_unit_mistake():
    rec = _seed_record("multisine", 2)
    fatal = check_record(rec.with_channels(az=rec.channels["az"] / 9.80665)).fatal
    assert [(f.channel, f.kind) for f in fatal] == [("az", "unit")]
    assert "in g labelled m/s^2" in fatal[0].message


def test_only_a_ratio_names_both_channels():
    # alpha 57.3 times q with no third channel to decide: alpha or q
    evidence = {"alpha": (57.0, 1.0)}
    options = _explanations(evidence)
    best = [implied for count, implied in options if count == options[0][0]]
    assert len(best) == 2
    finding = _ambiguous(evidence, best)
    assert finding.channel == "alpha or q" and finding.fatal
    assert "only their ratio" in finding.message


def test_four_state_record_biases_and_theta():
    """q's bias from theta and az's from the integrated alpha relation, within 3 se."""
    for seed in range(3):
        rec = _four_state_record(seed, skew="alpha=0.02")
        rec = rec.with_channels(q=rec.channels["q"] + 0.002, az=rec.channels["az"] + 0.3)
        report = check_record(rec)
        ch = report.check.channels
        assert _within(ch["q"].bias, 0.002) and _within(ch["az"].bias, 0.3)
        assert _within(ch["theta"].scale, 1.0) and _within(ch["theta"].skew_s, 0.0)
        assert abs(ch["alpha"].skew_s[0] - 0.02) < 0.006
        assert ch["alpha"].bias == (None, None) and ch["theta"].bias == (None, None)
        assert not report.fatal


# --------------------------------------------------- an independent kinematic signal


def _integrated_record(tau_alpha=0.0, k_alpha=1.0, k_az=1.0, seed=0):
    """alpha = integral of (q + az/U) in closed form: q and az sums of sines, 50 Hz, 30 s."""
    rng = np.random.default_rng(seed)
    speed, dt = 60.0, 0.02
    t = np.arange(1501) * dt
    wq, aq, pq = np.array([0.9, 1.7, 3.1, 5.3]), np.array([0.04, 0.03, 0.02, 0.01]), \
        rng.uniform(0, 2 * np.pi, 4)
    wz, az_amp, pz = np.array([1.2, 2.3, 4.4]), np.array([3.0, 2.0, 1.0]), \
        rng.uniform(0, 2 * np.pi, 3)

    def q_of(s):
        return np.sin(np.outer(s, wq) + pq) @ aq

    def az_of(s):
        return np.sin(np.outer(s, wz) + pz) @ az_amp

    def alpha_of(s):  # the exact integral from 0, alpha(0) = 0
        iq = (np.cos(pq) - np.cos(np.outer(s, wq) + pq)) @ (aq / wq)
        iz = (np.cos(pz) - np.cos(np.outer(s, wz) + pz)) @ (az_amp / wz)
        return iq + iz / speed

    noise = {"alpha": math.radians(0.05), "q": math.radians(0.1), "az": 0.03}
    channels = {
        "elevator": 0.01 * np.sin(1.1 * t) + 0.005 * np.sin(3.7 * t),
        "alpha": k_alpha * alpha_of(t - tau_alpha) + noise["alpha"] * rng.standard_normal(t.size),
        "q": q_of(t) + noise["q"] * rng.standard_normal(t.size),
        "az": k_az * az_of(t) + noise["az"] * rng.standard_normal(t.size),
    }
    from downwash.aircraft import FlightCondition
    return Record(t, channels, flight=FlightCondition(airspeed=speed, density=1.0),
                  name="integrated")


def test_a_record_integrated_from_the_kinematics_themselves():
    for seed in range(3):
        report = check_record(_integrated_record(tau_alpha=0.03, k_alpha=1.1, seed=seed),
                              aircraft=None)
        ch = report.check.channels
        assert _within(ch["alpha"].skew_s, 0.03) and abs(ch["alpha"].skew_s[0] - 0.03) < 0.006
        assert _within(ch["alpha"].scale, 1.1) and _within(ch["az"].scale, 1.0)
        assert not report.fatal
    q_deg = _integrated_record(seed=4)
    q_deg = q_deg.with_channels(q=q_deg.channels["q"] * DEGREES)
    assert [f.channel for f in check_record(q_deg).fatal] == ["q"]


# ----------------------------------------------------------- the independent simulator


@pytest.mark.parametrize("path", sorted(JSBSIM.glob("*.csv")), ids=lambda p: p.stem)
def test_jsbsim_records_have_no_unit_or_sign_problem(path):
    report = check_record(read_record(path))
    assert report.fatal == []
    if "-none-" in path.stem:  # calm air: the kinematics close and the scales are 1
        ch = report.check.channels
        assert _within(ch["alpha"].scale, 1.0) and _within(ch["az"].scale, 1.0)
        assert not [f for f in report.findings if f.kind == "closure"]
    else:  # turbulence: the vane sees the gust, the integration does not; said so (and
        # theta's, where recorded: the gusts roll the aircraft, theta-dot is not q then)
        assert {f.kind for f in report.findings} == {"closure"}
        assert "alpha and az" in [f.channel for f in report.findings]


# ------------------------------------------------------------------- real records

REAL = ("fAttasElv1.mat", "fAttasElv2.mat", "hfb320_1_10.asc", "totter_lon_020213f1_018.mat",
        "totter_lon_data.mat")


def _real(name):
    path = flight_file(name)
    if not path.exists():
        pytest.skip(f"real flight data not found ({path}); set DOWNWASH_DATA to the folder "
                    f"holding flight/ (now {data_dir()})")
    return read_any(path)


@pytest.mark.flightdata
@pytest.mark.parametrize("name", REAL)
def test_real_records_have_no_unit_or_sign_problem(name):
    report = check_record(_real(name))
    assert report.fatal == [], report.problems
    for est in report.check.channels.values():
        assert 0.8 < est.scale[0] < 1.25  # every scale relative to q near 1


@pytest.mark.flightdata
@pytest.mark.parametrize("name", ["fAttasElv1.mat", "fAttasElv2.mat"])
def test_attas_q_bias_is_the_books(name):
    report = check_record(_real(name))
    assert _within(report.check.channels["q"].bias, BOOK_Q_BIAS)


@pytest.mark.flightdata
def test_attas_nose_boom_reads_as_a_skew_without_its_position():
    rec = _real("fAttasElv2.mat")
    with_boom = kinematic_check(rec)  # the book's vane 13.08 m ahead, accelerometer 1.01 behind
    at_cg = kinematic_check(rec, aircraft=dataclasses.replace(
        ATTAS, sensors=SensorPositions()))
    tau_boom, se_boom = with_boom.channels["alpha"].skew_s
    tau_cg, se_cg = at_cg.channels["alpha"].skew_s
    assert abs(tau_boom) < 3 * se_boom  # the boom explains the timing
    # without it, alpha lags by about the boom's distance over the airspeed
    expected = (13.08 + 1.01) / with_boom.airspeed
    assert abs(tau_cg - expected) < 3 * math.hypot(se_cg, 1.0 / with_boom.airspeed)


# --------------------------------------------------------------- the gate and the CLI


def test_the_gate_stops_on_a_mistake_and_warns_of_the_rest():
    rec = _small()
    bad = rec.with_channels(q=rec.channels["q"] * DEGREES)
    with pytest.raises(RecordError, match=r"q: looks in deg/s labelled rad/s.*force=True"):
        check_before_fit([bad])
    with pytest.warns(DownwashWarning, match="q: looks in deg/s"):
        reports = check_before_fit([bad], force=True)
    assert reports[0].fatal
    with pytest.warns(DownwashWarning, match="alpha: recorded"):
        check_before_fit([_seed_record("multisine", 0, skew="alpha=0.02")])


def _write(tmp_path, rec, name):
    return write_record(rec.replace(name=name), tmp_path / f"{name}.csv")


@pytest.fixture(scope="module")
def mislabelled(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("check")
    rec = _small()
    bad = rec.with_channels(q=rec.channels["q"] * DEGREES)
    return _write(tmp, bad, "qdeg"), _write(tmp, rec, "clean")


@pytest.mark.parametrize("command", ["fit", "sample", "diagnose", "sensitivity"])
def test_every_fitting_command_refuses_a_mislabelled_q(mislabelled, tmp_path, capsys, command):
    path = str(mislabelled[0])
    extra = {"fit": ["--model", "quasi-steady"],
             "sample": ["--model", "quasi-steady", "--prior", "seed-quasi-steady",
                        "--out", str(tmp_path / "r.nc")],
             "diagnose": ["--model", "quasi-steady"],
             "sensitivity": ["--model", "quasi-steady", "--prior", "seed-quasi-steady",
                             "--out", str(tmp_path / "s")]}[command]
    code = main([command, path, *extra])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"downwash {command}: error: ")
    assert "q: looks in deg/s labelled rad/s" in lines[0] and "--force" in lines[0]


def test_fit_runs_a_mislabelled_record_with_force(mislabelled, capsys):
    code = main(["fit", str(mislabelled[0]), "--model", "quasi-steady", "--force", "--json"])
    out = capsys.readouterr()
    assert code == 0
    assert "warning: " in out.err and "q: looks in deg/s" in out.err


def test_check_json_keys(mislabelled, capsys):
    assert main(["check", str(mislabelled[0]), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for name in ("q", "alpha", "az"):
        for key in ("scale", "bias", "skew_s"):
            pair = data["channels"][name][key]
            assert isinstance(pair, list) and len(pair) == 2
    assert data["problems"] and data["problems"][0].startswith("q: ")
    assert data["findings"][0] == {"channel": "q", "kind": "unit", "fatal": True,
                                   "message": data["problems"][0]}
    assert data["nuisance_priors"]["sample_interval_s"] == pytest.approx(0.02)


def test_check_text_table(mislabelled, capsys):
    assert main(["check", str(mislabelled[1])]) == 0
    out = capsys.readouterr().out
    assert "channel" in out and "skew [ms]" in out and "problems: none" in out
    for name in ("q", "alpha", "az"):
        assert any(line.startswith(name) for line in out.splitlines())


def test_nuisance_priors_carry_the_sensors_and_the_data_system():
    rec = _real("fAttasElv1.mat")
    priors = check_record(rec).priors
    assert priors.vane_x_m == (13.08, 0.2) and priors.accelerometer_x_m == (-1.01, 0.2)
    assert priors.length_m == 20.6
    assert priors.lever_m is not None and abs(priors.lever_m[0] - 14.09) < 1.0
    assert priors.input_hold == "linear" and priors.input_hold_source == "detected"
    assert set(priors.skew_s) == {"alpha", "az", "theta"}
    json.dumps(priors.to_json())


def test_degenerate_records_are_reported_not_crashed():
    from downwash.aircraft import FlightCondition

    t = np.arange(1000) * 0.02
    flight = FlightCondition(airspeed=50.0, density=1.2)
    u = 0.02 * np.sin(1.3 * t)
    rng = np.random.default_rng(0)
    zeros = Record(t, {"elevator": u, "alpha": 0 * t, "q": 0 * t, "az": 0 * t}, flight=flight)
    assert "no signal in the band" in check_record(zeros).check.notes[0]
    huge = Record(t, {"elevator": u, "alpha": 1e200 * np.sin(t), "q": np.sin(t),
                      "az": np.cos(t)}, flight=flight)
    assert "could not be fitted" in check_record(huge).check.notes[0]
    noise = Record(t, {"elevator": u, **{c: rng.standard_normal(t.size)
                                         for c in ("alpha", "q", "az", "theta")}}, flight=flight)
    report = check_record(noise)
    assert report.fatal == []
    assert {f.kind for f in report.findings} == {"undetermined"}
    no_q = Record(t, {"elevator": u, "alpha": np.sin(t)}, flight=flight)
    assert check_record(no_q).check.notes == ("no q channel: nothing to check the others "
                                              "against",)
