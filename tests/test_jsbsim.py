"""Records from an independent flight simulator (JSBSim), committed under tests/data/jsbsim/.

benchmarks/jsbsim_records.py flew them (Cessna 172P and Cessna 310, 3-2-1-1 on
the elevator, realistic noise on alpha, q, az and the elevator, one calm and one
in moderate Milspec Dryden turbulence each, and a c172p doublet in moderate
turbulence) and wrote the two-state truth
(alpha-dot folded in) three ways: from its own reading of the aircraft's XML
tables, from JSBSim's linearisation, and from JSBSim's own pitching moment and
forces over the maneuver flown calm and noise-free (regenerated on 2026-12-17
with ``python benchmarks/jsbsim_records.py /tmp/jsbrec3 --tests tests/data/jsbsim``).
These tests need no JSBSim; the last one regenerates a record live when jsbsim
is importable.

What is checked:

* the three truths agree (:data:`TRUTH_TOLERANCE`, :data:`OUTPUTS_TOLERANCE`):
  the truth does not rest on one reading of the simulator, nor on the pitch
  inertia the conversion uses (JSBSim's ``m_total = I_y qdot`` over the flight);
* the records are well formed (channels, units, sampling, sidecar, truth);
* the package against them: on the calm records ``fit`` with
  ``quasi-steady+time-delay`` recovers CL_alpha and Cm_delta_e within 10 %
  (:data:`RELATIVE`) and finds a delay of the order of the half-sample hold
  (10 ms; measured 12.3 +- 1.6 and 14.3 +- 7.1 ms);
* the elevator's zero-order hold (the records' one deliberate data-system
  effect, 10 ms) explains the common offset of the calm c310's Cm
  derivatives: plain ``quasi-steady`` misses Cm_q and Cm_delta_e by more than
  15 % with it (measured +25.6 %, +25.1 %) and all three Cm within
  :data:`RELATIVE` once the known hold is removed from the elevator
  (measured, (estimate - truth)/|truth|: c310 -4.6 %, +7.2 %, +7.0 %; c172p -2.8 %,
  -1.9 %, -3.7 %). A truth off by the 18-31 % once suspected fails this: with every
  true Cm scaled by 0.8 or 1.2 the misses are 13-31 % (checked);
* on the turbulent records the true Cm lie inside the 99 % likelihood-ratio region
  under the correlated band noise model (the Wald intervals there are too narrow:
  benchmarks/RESULTS.md); with the true Cm scaled by 0.8 / 1.2 the ratio is 13.7 / 18.2
  on the c172p (fails), 5.3 / 13.4 on the c310 (its Cm are barely determined in
  turbulence).
  The stricter check, every derivative within a few of its reported standard
  errors, fails today (benchmarks/RESULTS.md, "JSBSim records") and is marked
  xfail for issue 11;
* diagnose's final answer on the c172p doublet in moderate turbulence (little
  input energy; committed 2026-12-17 for this check): its refit under the
  coloured noise model must search beyond the white optimum's basin. From
  there alone it stopped at a log-likelihood of 296.2 against 308.8 (Cm_q
  +12.1 against a truth of -19.5, Cm_delta_e +0.09 against -1.34: 7.4 and
  15.2 of its standard errors off); with fit's own starts as well, every Cm
  lies within 0.8 of its standard errors.
"""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from downwash.diagnose import diagnose
from downwash.estimation import fit
from downwash.models import build_model
from downwash.records import read_record
from downwash.spectra import record_spectrum
from oracles import jsbsim_generator

DATA = Path(__file__).parent / "data" / "jsbsim"
TRUTHS = json.loads((DATA / "truths.json").read_text(encoding="utf-8"))
NAMES = sorted(TRUTHS)
CALM = [n for n in NAMES if "-none-" in n]
PARAMS = ("CL_alpha", "CL_q", "CL_delta_e", "Cm_alpha", "Cm_q", "Cm_delta_e")
BAND = (0.2 * np.pi, 12.0)  # [rad/s] the band diagnose chose on these records

TRUTH_TOLERANCE = {"CL_alpha": 0.01, "CL_q": 0.002, "CL_delta_e": 0.001,
                   "Cm_alpha": 0.003, "Cm_q": 0.001, "Cm_delta_e": 0.001}
"""Largest relative difference of the table-based and linearisation truths
(measured: c310 CL_alpha 0.8 %, the lift of the propeller or its inflow, which
the tables do not hold; c172p Cm_alpha 0.14 %; the others below 0.06 %)."""

OUTPUTS_TOLERANCE = {"CL_alpha": 0.01, "CL_q": 0.02, "CL_delta_e": 0.01,
                     "Cm_alpha": 0.02, "Cm_q": 0.01, "Cm_delta_e": 0.01}
"""Largest relative difference of the table-based truth and JSBSim's own moments
and forces regressed over the maneuver (measured: c172p Cm_alpha 1.49 %, Cm_delta_e
0.80 %, Cm_q 0.62 %; c310 CL_q 0.97 %; the rest below 0.5 %). The regression
sees the effective slopes over a 2 deg maneuver, the tables the tangent at trim:
the c172p's elevator term carries the propeller wash (speed and thrust), whence
its larger regression residual (0.7 % of the moment's variation)."""

HOLD = 0.01  # [s] half a sample at 50 Hz: the elevator's zero-order hold

RELATIVE = 0.10
"""Relative error allowed for CL_alpha and Cm_delta_e on the calm records
(measured on the committed ones: c172p +2 %, +5.4 %; c310 -7.7 %, +2 %)."""


def _record(name):
    return read_record(DATA / f"{name}.csv")


@pytest.mark.parametrize("name", NAMES)
def test_truth_from_tables_agrees_with_jsbsim_linearisation(name):
    tables, lin = TRUTHS[name]["tables"], TRUTHS[name]["linearisation"]
    for p in PARAMS:
        assert abs(tables[p] - lin[p]) <= TRUTH_TOLERANCE[p] * abs(lin[p]), (p, tables[p], lin[p])


@pytest.mark.parametrize("name", NAMES)
def test_truth_from_tables_agrees_with_jsbsim_own_moments_and_forces(name):
    tables, outputs = TRUTHS[name]["tables"], TRUTHS[name]["outputs"]
    for p in PARAMS:
        assert abs(tables[p] - outputs[p]) <= OUTPUTS_TOLERANCE[p] * abs(tables[p]), \
            (p, tables[p], outputs[p])
    check = TRUTHS[name]["outputs_check"]
    # the pitch inertia of the conversion is the one JSBSim's dynamics use
    assert check["iyy_from_qdot"] == pytest.approx(check["iyy"], rel=1e-4)
    # linear over the maneuver: the regressions leave below 1 % of the variation
    assert check["Cm_residual"] < 0.01 and check["CL_residual"] < 0.01


@pytest.mark.parametrize("name", NAMES)
def test_alpha_dot_is_folded_into_the_truth(name):
    """The record's truth is the folded one, and folding changed Cm_q (Cm_alpha_dot != 0)."""
    rec = _record(name)
    assert rec.truth == pytest.approx(TRUTHS[name]["tables"], rel=1e-12)
    unfolded = TRUTHS[name]["unfolded"]
    assert unfolded["Cm_alpha_dot"] < 0
    assert rec.truth["Cm_q"] < unfolded["Cm_q"]  # Cm_q' = Cm_q + Cm_alpha_dot (1 + Z_q')


@pytest.mark.parametrize("name", NAMES)
def test_records_are_well_formed(name):
    rec = _record(name)
    assert rec.outputs == ("alpha", "q", "az")
    assert rec.sample_rate == pytest.approx(50.0, rel=1e-9)
    assert 20.0 <= rec.duration <= 30.0
    assert rec.aircraft.mass > 500 and rec.aircraft.pitch_inertia > 1000
    assert 40 < rec.flight.airspeed < 100 and 0.9 < rec.flight.density < 1.2
    az = rec.channel("az")
    # specific force, body z, positive down: about -g (the c172p in turbulence: -9.48)
    assert az.mean() == pytest.approx(-9.8, abs=0.6)
    elevator = rec.channel("elevator")
    assert 0.005 < np.ptp(elevator) < 0.1  # the maneuver, in rad
    assert set(rec.truth) == set(PARAMS)
    assert rec.truth["Cm_alpha"] < 0 and rec.truth["Cm_delta_e"] < 0 and rec.truth["Cm_q"] < 0
    # noise on the elevator: samples between the steps of the input are not constant
    assert np.std(np.diff(elevator[:40])) > 1e-4


def _fit(name, model="quasi-steady+time-delay"):
    rec = _record(name)
    res = fit(record_spectrum(rec, BAND), build_model(model, rec.aircraft, rec.flight))
    return rec, res.estimate_table()


@pytest.mark.parametrize("name", CALM)
def test_fit_recovers_lift_slope_and_control_power_on_calm_records(name):
    rec, table = _fit(name)
    for p in ("CL_alpha", "Cm_delta_e"):
        assert abs(table[p][0] - rec.truth[p]) < RELATIVE * abs(rec.truth[p]), (p, table[p])
    delay, se = table["time_delay"]
    assert 0.005 < delay < 0.03 and se < 0.01  # the hold of the input: about half a sample


def _delayed_elevator(rec, delay):
    """The record with its elevator delayed by ``delay`` [s] in the frequency domain.

    Written here independently of the benchmark's ``delay_input``: the elevator
    less the line between its ends, zero-padded to 4 N, times exp(-j omega delay).
    """
    x = rec.channel("elevator")
    n = x.size
    line = np.linspace(x[0], x[-1], n)
    omega = 2 * np.pi * np.fft.rfftfreq(4 * n, 1.0 / rec.sample_rate)
    y = np.fft.irfft(np.fft.rfft(x - line, 4 * n) * np.exp(-1j * omega * delay), 4 * n)
    return dataclasses.replace(rec, channels={**rec.channels, "elevator": y[:n] + line})


def test_delay_by_fourier_shift_is_exact_on_a_smooth_signal():
    t = np.arange(1001) * 0.02
    x = np.exp(-(((t - 10.0) / 1.5) ** 2))
    rec = dataclasses.replace(_record(CALM[0]), time=t, channels={
        "elevator": x, "alpha": x, "q": x, "az": x})
    shifted = _delayed_elevator(rec, HOLD).channel("elevator")
    np.testing.assert_allclose(shifted, np.exp(-(((t - 10.0 - HOLD) / 1.5) ** 2)), atol=1e-9)


@pytest.mark.parametrize("name", CALM)
def test_input_hold_explains_the_common_cm_offset(name):
    """Plain quasi-steady: the known 10 ms hold removed, every Cm within RELATIVE; on the
    twin (its fast short-period root near 23 rad/s lies above the band) the hold
    left in biases Cm_q and Cm_delta_e by more than 15 %, all in the same direction."""
    rec = _record(name)
    model = build_model("quasi-steady", rec.aircraft, rec.flight)
    held = fit(record_spectrum(rec, BAND), model).estimate_table()
    removed = fit(record_spectrum(_delayed_elevator(rec, HOLD), BAND), model).estimate_table()
    cm = ("Cm_alpha", "Cm_q", "Cm_delta_e")
    for p in cm:
        assert abs(removed[p][0] - rec.truth[p]) < RELATIVE * abs(rec.truth[p]), (p, removed[p])
    if name.startswith("c310"):
        for p in ("Cm_q", "Cm_delta_e"):
            assert held[p][0] / rec.truth[p] < 0.85, (p, held[p])  # magnitude too small
        assert all(held[p][0] / rec.truth[p] < removed[p][0] / rec.truth[p] for p in cm)


TURBULENT = [n for n in NAMES if "-none-" not in n]
CHI2_3_99 = 11.345  # 99 % quantile of chi-square with 3 degrees of freedom


@pytest.mark.parametrize("name", TURBULENT)
def test_truth_is_inside_the_likelihood_region_in_turbulence(name):
    """Under the correlated band noise model, the true Cm lie inside the 99 % likelihood-
    ratio region of plain quasi-steady (2 (max logL - logL at the true Cm) < chi2_3 99 %),
    even where the Wald interval misses them (measured: ratio 2.0 on the c172p and 9.7 on
    the c310, whose Wald misses are 3.1-3.8 SE; white noise gives 1.5 and 21.4). The maximum
    is the better of the default start and a start at the truth (local optima)."""
    rec = _record(name)
    spec = record_spectrum(rec, BAND)
    model = build_model("quasi-steady", rec.aircraft, rec.flight)
    best = max(fit(spec, model, noise_model="bands-correlated").loglik,
               fit(spec, model, noise_model="bands-correlated", start=dict(rec.truth)).loglik)
    at_truth = fit(spec, model, noise_model="bands-correlated",
                   fixed={p: rec.truth[p] for p in ("Cm_alpha", "Cm_q", "Cm_delta_e")})
    assert 0.0 <= 2 * (best - at_truth.loglik) < CHI2_3_99


@pytest.mark.xfail(strict=False, reason="issue 11: on independent records the reported "
                   "standard errors are too small (measured 2026-12-17: c172p Cm_alpha -3.3, "
                   "Cm_delta_e -3.3 SE; c310 CL_alpha -3.1 SE; RESULTS.md)")
@pytest.mark.parametrize("name", CALM)
def test_fit_is_within_three_standard_errors_on_calm_records(name):
    rec, table = _fit(name)
    for p in PARAMS:
        value, se = table[p]
        assert abs(value - rec.truth[p]) < 3 * se, (p, value, se, rec.truth[p])


def test_diagnose_final_answer_is_honest_on_a_weak_turbulent_doublet():
    """The coloured refit of diagnose's final answer starts from fit's own starts too
    (module docstring; measured Cm misses +0.79, -0.38, +0.06 of their standard errors,
    2.63, 7.39, 15.21 when it started from the white optimum alone)."""
    rec = _record("c172p-doublet-moderate-s6")
    data = diagnose([rec], model="quasi-steady").data
    final = data["final"]
    assert final["noise_model"] == "bands-correlated"
    for p in ("Cm_alpha", "Cm_q", "Cm_delta_e"):
        value, se = final["estimates"][p]
        assert abs(value - rec.truth[p]) < 2 * se, (p, value, se, rec.truth[p])
    # the nuisance values reported are those of the final answer's refit (time delay
    # -5 ms; the white marginal optimum's 148 ms before)
    delay = next(e for e in data["marginalised"]["effects"] if e["effect"] == "time-delay")
    assert abs(delay["parameters"]["time_delay"][0]) < 0.03


def test_generator_reproduces_a_committed_record_live():
    """With jsbsim installed, the generator flies the same record (same truth and noise)."""
    pytest.importorskip("jsbsim")
    jr = jsbsim_generator()
    name = CALM[0]
    case = next(c for c in jr.CASES if c.name == name)
    record, truth = jr.make_record(case)
    committed = _record(name)
    assert truth["tables"] == pytest.approx(TRUTHS[name]["tables"], rel=1e-9)
    fresh = jr.compact(record)
    for channel in ("elevator", "alpha", "q", "az"):
        np.testing.assert_allclose(fresh.channel(channel), committed.channel(channel),
                                   atol=2 * jr.RESOLUTION[channel])
