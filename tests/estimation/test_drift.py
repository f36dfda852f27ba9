"""The drift conditioning reaches the joint optimum of the drifts and the model's parameters."""

from __future__ import annotations

import numpy as np
import pytest

from downwash.aircraft import builtin_aircraft, load_aircraft
from downwash.estimation.drift import State, fit_model, refit_drift, spectra_of
from downwash.models import build_model
from downwash.records import data_dir, flight_file, read_any
from downwash.simulation import simulate
from downwash.spectra.band import choose_band
from downwash.spectra.drift import remove_drift

ALL = ("alpha", "q", "az", "airspeed", "theta")
TRUTH = {"CL_alpha": 5.0, "CL_q": 5.0, "CL_delta_e": 0.5, "Cm_alpha": -1.0, "Cm_q": -15.0,
         "Cm_delta_e": -1.5, "CL_V": 0.1, "CD_V": 0.05, "CD_alpha": 0.4, "Cm_V": 0.02}
DRIFT = {"q": 2e-4, "az": -4e-3}  # [rad/s^2], [m/s^3]
BAND = (0.2, 10.0)  # [rad/s]


@pytest.fixture(scope="module")
def conditioned():
    """A four-state record with q and az drifts, conditioned by :func:`refit_drift`."""
    ac, fc = builtin_aircraft("seed")
    model = build_model("longitudinal", ac, fc, outputs=ALL)
    rec = simulate(model, TRUTH, input="3211", duration=60.0, dt=0.05, seed=3,
                   amplitude_rad=np.deg2rad(2.0))
    rec = rec.with_channels(**{o: rec.channels[o] + r * rec.time for o, r in DRIFT.items()})
    spectra = spectra_of([rec], BAND, ALL)
    state = State(model=model, fit=fit_model(spectra, model, None), records=[rec],
                  spectra=spectra)
    return rec, model, refit_drift(state, [rec], BAND, ALL, None, iterations=8)


def test_drifts_recovered(conditioned):
    _, _, state = conditioned
    for o, rate in DRIFT.items():
        value, se = state.drift[(0, o)]
        assert abs(value - rate) < 4 * se, (o, value, se)
    value, se = state.drift[(0, "alpha")]
    assert abs(value) < 4 * se


def _best_move(rec, model, state, band) -> float:
    """The largest log-likelihood gain of a drift moved by half its se, the model refitted.

    Independent of the step the conditioning takes: the model is refitted on
    the record with the moved drifts removed, so an alternation that stopped
    short along a ridge (a drift trading with the speed and attitude terms)
    shows as a move that raises the likelihood.
    """
    rates = {k: v for k, (v, _) in state.drift.items()}
    gains = []
    for key, (_, se) in state.drift.items():
        for sign in (-1.0, 1.0):
            moved = dict(rates)
            moved[key] += sign * 0.5 * se
            spectra = spectra_of([remove_drift(rec, {o: v for (_, o), v in moved.items()})],
                                 band, model.outputs)
            gains.append(fit_model(spectra, model, None, state.fit.values).loglik
                         - state.fit.loglik)
    return max(gains)


def test_no_drift_move_raises_the_likelihood(conditioned):
    rec, model, state = conditioned
    assert _best_move(rec, model, state, BAND) <= 1e-3


@pytest.mark.flightdata
def test_two_refits_reach_the_joint_optimum_on_a_ridge():
    """HFB-320 (60 s, five outputs), the four-state model with the vane: diagnose's two refits.

    Measured: the drifts' step with the model's parameters held (before
    2026-12-24) crept along the airspeed drift's ridge with the speed terms,
    0.06 se a refit; after diagnose's two refits a move raised the
    log-likelihood by 0.08 (twenty refits to converge). The profiled step
    converges in two.
    """
    path = flight_file("hfb320_1_10.asc")
    if not path.exists():
        pytest.skip(f"real flight data not found ({path}); set DOWNWASH_DATA to the folder "
                    f"holding flight/ (now {data_dir()})")
    rec, (ac, _) = read_any(path), load_aircraft("hfb320")
    band = choose_band([rec]).band_rad_s
    model = build_model("quasi-steady+speed-attitude+alpha-vane-offset", ac, rec.flight,
                        outputs=ALL)
    spectra = spectra_of([rec], band, ALL)
    start = State(model=model, fit=fit_model(spectra, model, None), records=[rec],
                  spectra=spectra)
    state = refit_drift(start, [rec], band, ALL, None, iterations=2)
    assert _best_move(rec, model, state, band) <= 1e-3
    converged = refit_drift(start, [rec], band, ALL, None, iterations=20)
    assert state.fit.loglik == pytest.approx(converged.fit.loglik, abs=1e-3)
