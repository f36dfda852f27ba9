"""Work shared between a study's runs (:mod:`downwash.posterior.shared`)."""

import numpy as np

from downwash.aircraft import SEED_TRUTH, builtin_aircraft
from downwash.estimation import fit
from downwash.models import build_model
from downwash.posterior.shared import fit_once, sandwich_once, shared_work
from downwash.simulation import simulate
from downwash.spectra import record_spectrum

AC, FC = builtin_aircraft("seed")
MODEL = build_model("quasi-steady", AC, FC)


def _spectrum(seed):
    rec = simulate(MODEL, SEED_TRUTH, input="3211", duration=20.0, dt=0.02,
                   noise="realistic", seed=seed)
    return record_spectrum(rec, (0.4, 10.0))


def test_a_fit_is_made_once_inside_the_block_and_equals_its_own():
    spec, other = _spectrum(1), _spectrum(2)
    with shared_work():
        a = fit_once([spec], MODEL, fixed={"CL_q": 4.0}, noise_model="white")
        b = fit_once([spec], MODEL, fixed={"CL_q": 4.0}, noise_model="white")
        c = fit_once([spec], MODEL, fixed={"CL_q": 5.0}, noise_model="white")
        d = fit_once([other], MODEL, fixed={"CL_q": 4.0}, noise_model="white")
        with shared_work():  # nested: the same store
            e = fit_once([spec], MODEL, fixed={"CL_q": 4.0}, noise_model="white")
        t1, t2 = sandwich_once(a), sandwich_once(b)
    assert a is b is e and c is not a and d is not a and t1 is t2
    own = fit([spec], MODEL, fixed={"CL_q": 4.0}, noise_model="white")
    np.testing.assert_array_equal(a.estimates, own.estimates)  # sharing changes no answer
    assert c.values["CL_q"] == 5.0 and a.values["CL_q"] == 4.0
    f = fit_once([spec], MODEL, fixed={"CL_q": 4.0}, noise_model="white")
    assert f is not a  # outside the block nothing is kept
