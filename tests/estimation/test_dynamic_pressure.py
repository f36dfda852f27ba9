"""The dynamic pressure's change over a maneuver: its ratios, forced response, conditioning."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy import signal
from scipy.integrate import solve_ivp

from downwash.aircraft import builtin_aircraft
from downwash.cli import main
from downwash.estimation import fit
from downwash.estimation.drift import spectra_of
from downwash.estimation.dynamic_pressure import pressure_conditioned, wants_conditioning
from downwash.models import build_model
from downwash.records import Record, write_record
from downwash.records.inputs import make_input
from downwash.simulation import simulate
from downwash.simulation.dynamic_pressure import (
    _simulate,
    condition_dynamic_pressure,
    pressure_ratios,
    short_period_terms,
)
from downwash.spectra import record_spectrum
from oracles import (
    LONGITUDINAL_OUTPUTS,
    LONGITUDINAL_TRUTH,
    jsbsim_generator,
    nonlinear_longitudinal,
)

ALL, TRUTH = LONGITUDINAL_OUTPUTS, LONGITUDINAL_TRUTH
BAND = (0.2, 10.0)  # [rad/s]


@pytest.fixture(scope="module")
def seed():
    return builtin_aircraft("seed")


def test_forced_response_matches_scipy_lsim():
    """The first-order-hold discretisation against scipy.signal.lsim (its own implementation)."""
    a = np.array([[-2.1, 0.97], [-25.0, -3.4]])
    time = np.arange(401) * 0.02
    u = np.column_stack([np.sin(1.3 * time) * np.exp(-0.1 * time), np.cos(4.0 * time) ** 2])
    ours = _simulate(a, u, 0.02)
    _, _, ref = signal.lsim(signal.StateSpace(a, np.eye(2), np.eye(2), np.zeros((2, 2))), u, time)
    np.testing.assert_allclose(ours, ref, atol=1e-10 * np.max(np.abs(ref)))


def test_ratios_from_the_flight_condition(seed):
    """Absolute and perturbation airspeed channels, with and without density: the formula."""
    ac, fc = seed
    time = np.arange(200) * 0.05
    dv = 0.5 * np.sin(0.3 * time)
    base = {"elevator": 0 * time, "alpha": 0 * time, "q": 0 * time, "az": 0 * time}
    # the speed itself, or its perturbation (taken from its trim, the first five samples)
    for channel, speed in ((fc.airspeed + dv, fc.airspeed + dv),
                           (dv, fc.airspeed + dv - np.mean(dv[:5]))):
        rec = Record(time, {**base, "airspeed": channel}, aircraft=ac, flight=fc, name="r")
        eps = pressure_ratios(rec)
        np.testing.assert_allclose(eps["moment"], (speed / fc.airspeed) ** 2 - 1, atol=1e-12)
        np.testing.assert_allclose(eps["lift"], speed / fc.airspeed - 1, atol=1e-12)
        np.testing.assert_allclose(eps["speed"], speed / fc.airspeed - 1, atol=1e-12)
        np.testing.assert_allclose(eps["density"], 0.0, atol=1e-15)
    rho = fc.density * (1 - 0.01 * time / time[-1])
    rec = Record(time, {**base, "airspeed": fc.airspeed + dv, "density": rho}, aircraft=ac,
                 flight=fc, name="r")
    eps = pressure_ratios(rec)
    np.testing.assert_allclose(eps["moment"], rho * (fc.airspeed + dv) ** 2
                               / (fc.density * fc.airspeed**2) - 1, atol=1e-12)
    np.testing.assert_allclose(eps["lift"], rho * (fc.airspeed + dv)
                               / (fc.density * fc.airspeed) - 1, atol=1e-12)
    np.testing.assert_allclose(eps["density"], rho / fc.density - 1, atol=1e-12)
    assert wants_conditioning([rec], "auto") and not wants_conditioning([rec], "off")
    assert not wants_conditioning([Record(time, base, aircraft=ac, flight=fc, name="r")], "auto")


def test_conditioning_takes_out_what_the_simulator_flies(seed):
    """Seed aircraft, four-state, 60 s 3-2-1-1 of 2 deg (dynamic pressure range 11 %).

    Unconditioned, the products move Cm_alpha by 7-10 of its standard errors
    (measured over 12 seeds: mean z -8.9, Cm_delta_e -6.6); conditioned with
    the fitted derivatives, the Cm within 3 of their own and every derivative
    within 4 (the second-order remainder: over 12 seeds RMS z 0.9-1.3).
    """
    ac, fc = seed
    model = build_model("longitudinal", ac, fc, outputs=ALL)
    off, on = [], []
    for k in range(3):
        rec = simulate(model, TRUTH, input="3211", duration=60.0, dt=0.05, seed=k,
                       amplitude_rad=np.deg2rad(2.0), dynamic_pressure=True)
        spectra = spectra_of([rec], BAND, ALL)
        _, conditioned, done = pressure_conditioned([rec], spectra, model)
        assert 0.08 < done.qbar_range[0] < 0.2
        truth = np.array([TRUTH[p] for p in model.parameter_names])
        for out, sp in ((off, spectra), (on, conditioned)):
            f = fit(sp, model)
            out.append((f.estimates - truth) / f.standard_errors)
    off, on = np.array(off), np.array(on)
    i = model.parameter_names.index("Cm_alpha")
    assert np.all(off[:, i] < -4), off[:, i]
    cm = [model.parameter_names.index(p) for p in ("Cm_alpha", "Cm_q", "Cm_delta_e")]
    assert np.all(np.abs(on[:, cm]) < 3) and np.all(np.abs(on) < 4), on


def test_the_linear_simulator_is_left_alone(seed):
    """Without ``dynamic_pressure`` simulate flies the constant-coefficient model as before."""
    ac, fc = seed
    model = build_model("longitudinal", ac, fc, outputs=ALL)
    a = simulate(model, TRUTH, input="3211", duration=20.0, seed=1, noise="none")
    b = simulate(model, TRUTH, input="3211", duration=20.0, seed=1, noise="none",
                 dynamic_pressure=True)
    assert not np.allclose(a.channels["q"], b.channels["q"])
    back = condition_dynamic_pressure(b, short_period_terms(model, np.array(
        [TRUTH[p] for p in model.parameter_names])))
    # taken out again to second order in the ratio (range 3 % here)
    diff = np.max(np.abs(back.channels["q"] - a.channels["q"]))
    assert diff < 0.01 * np.max(np.abs(a.channels["q"]))


def test_fit_reports_the_conditioning(seed, tmp_path, capsys):
    ac, fc = seed
    model = build_model("longitudinal", ac, fc, outputs=ALL)
    rec = simulate(model, TRUTH, input="3211", duration=60.0, dt=0.05, seed=2,
                   amplitude_rad=np.deg2rad(2.0), dynamic_pressure=True)
    path = tmp_path / "rec.csv"
    write_record(rec, path)
    outs = {}
    for choice in ("off", "auto"):
        assert main(["fit", str(path), "--model", "longitudinal", "--json",
                     "--dynamic-pressure", choice]) == 0
        outs[choice] = json.loads(capsys.readouterr().out)
    assert "dynamic_pressure" not in outs["off"]
    done = outs["auto"]["dynamic_pressure"]
    assert done["conditioned"] and 8 < done["qbar_range_percent"][0] < 20
    cm = {k: (v["estimates"]["Cm_alpha"][0] - TRUTH["Cm_alpha"]) / v["estimates"]["Cm_alpha"][1]
          for k, v in outs.items()}
    assert abs(cm["auto"]) < 3 < abs(cm["off"])


def test_jsbsim_bias_follows_the_input_sign_less():
    """Independent truth: JSBSim's Cessna 172P, noise-free, the known hold removed.

    A 3-2-1-1 and the same input negated; the derivatives' miss against the
    table truth, half their difference (the part that follows the sign):
    measured Cm_alpha 1.7 %, Cm_q 2.3 %, Cm_delta_e 2.1 % unconditioned,
    0.09 %, 1.2 %, 0.24 % conditioned (what is left of Cm_q is another
    second-order term of JSBSim's: its pitching moment's residual follows
    alpha squared).
    """
    pytest.importorskip("jsbsim")
    jr = jsbsim_generator()
    case0 = next(c for c in jr.CASES if c.name == "c172p-3211-none-s1")
    flight = jr.AIRCRAFT[case0.aircraft]
    truth = jr.truths(jr.trimmed(flight, seed=case0.seed), flight, case0)["tables"]
    names = ("Cm_alpha", "Cm_q", "Cm_delta_e")
    misses = {"off": [], "auto": []}
    for sign in (1.0, -1.0):
        case = dataclasses.replace(case0, sign=sign)
        fdm = jr.trimmed(flight, seed=case.seed)
        aircraft, condition = jr.aircraft_of(fdm, flight)
        time, command = jr.maneuver(case, flight)
        held = Record(time, jr.fly(fdm, command, jr.elevator_gain(flight, fdm)),
                      aircraft=aircraft, flight=condition, name=case.name)
        rec = jr.delay_input(held, jr.HOLD)
        model = build_model("quasi-steady", aircraft, condition)
        spectra = [record_spectrum(rec, (0.2 * np.pi, 12.0))]
        _, conditioned, _ = pressure_conditioned([rec], spectra, model)
        for key, sp in (("off", spectra), ("auto", conditioned)):
            est = fit(sp, model).estimate_table()
            misses[key].append([(est[p][0] - truth[p]) / abs(truth[p]) for p in names])
    half = {k: 0.5 * np.abs(np.subtract(*v)) for k, v in misses.items()}
    assert np.all(half["off"] > 0.012), half
    assert np.all(half["auto"] < 0.6 * half["off"]), half
    assert half["auto"][0] < 0.005 and half["auto"][2] < 0.005, half


def _oracle_record(model, sign: float, amplitude_rad: float, duration: float = 60.0,
                   dt: float = 0.05) -> Record:
    """A 3-2-1-1 flown by the first-principles non-linear point mass (tests/oracles.py).

    Noise-free, the elevator interpolated between samples as the records'
    transform takes it; the dynamic pressure, the rate terms' c/2V and gravity
    follow the instant's airspeed and attitude.
    """
    time = np.arange(int(round(duration / dt)) + 1) * dt
    de = sign * make_input("3211", time, amplitude_rad, start=1.0)

    def rhs(t, x):
        return nonlinear_longitudinal(model, TRUTH, x, np.interp(t, time, de))[0]

    sol = solve_ivp(rhs, (0.0, time[-1]), np.zeros(4), t_eval=time, max_step=dt / 4,
                    rtol=1e-9, atol=1e-12)
    y = np.array([nonlinear_longitudinal(model, TRUTH, sol.y[:, i], de[i])[1]
                  for i in range(time.size)]).T
    return Record(time, {"elevator": de, **dict(zip(ALL, y, strict=True))},
                  aircraft=model.aircraft, flight=model.flight, name=f"oracle{sign:+g}")


def test_against_the_nonlinear_oracle(seed):
    """Independent truth written from first principles: the non-linear longitudinal motion.

    Seed aircraft, four-state, 60 s 3-2-1-1 of 2 deg and the same negated
    (dynamic pressure ranges 10 %), noise-free. Measured, (estimate -
    truth)/|truth| of Cm_alpha / Cm_q / Cm_delta_e: unconditioned -3.0 /
    -1.7 / -2.9 % and +3.2 / +1.8 / +3.5 % (CL_delta_e +16 and -21 %);
    conditioned +0.4 / +0.1 / +0.4 % and +0.0 / +0.7 / +0.6 % (CL_delta_e
    -0.1, -0.5 %). Scaling the rate terms with the dynamic pressure instead of
    rho V (the moment's c/2V takes one V) left Cm_q at +2.5 and -1.5 %.
    """
    ac, fc = seed
    model = build_model("longitudinal", ac, fc, outputs=ALL)
    names = ("Cm_alpha", "Cm_q", "Cm_delta_e", "CL_delta_e")
    for sign in (1.0, -1.0):
        rec = _oracle_record(model, sign, np.deg2rad(2.0))
        spectra = spectra_of([rec], BAND, ALL)
        _, conditioned, _ = pressure_conditioned([rec], spectra, model)
        miss = {}
        for key, sp in (("off", spectra), ("auto", conditioned)):
            est = fit(sp, model).estimate_table()
            miss[key] = np.array([(est[p][0] - TRUTH[p]) / abs(TRUTH[p]) for p in names])
        assert np.all(np.abs(miss["off"][[0, 2, 3]]) > 0.02), miss
        assert np.all(np.abs(miss["auto"]) < 0.01), miss
