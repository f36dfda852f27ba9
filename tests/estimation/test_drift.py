"""The drift conditioning: drifts recovered, and no move of a drift fits better."""

from __future__ import annotations

import numpy as np
import pytest

from downwash.aircraft import builtin_aircraft
from downwash.estimation.drift import State, fit_model, refit_drift, spectra_of
from downwash.models import build_model
from downwash.simulation import simulate
from downwash.spectra.drift import remove_drift
from oracles import LONGITUDINAL_OUTPUTS, LONGITUDINAL_TRUTH

ALL, TRUTH = LONGITUDINAL_OUTPUTS, LONGITUDINAL_TRUTH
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
