"""The result tree (:mod:`downwash.results`): what it stores is what was sampled.

A short run of the seed aircraft's quasi-steady model: its draws, their
log-likelihood and log-prior, and the stored spectrum are checked against the
run's own log-posterior re-evaluated here at the stored draws and against the
spectrum that was sampled; then the file round trip keeps all of it bit for bit,
and an existing result is never replaced without ``force``.
"""

import numpy as np
import pytest
from scipy import special

from downwash.aircraft import SEED_TRUTH, builtin_aircraft
from downwash.errors import DownwashError
from downwash.models import build_model
from downwash.posterior import sample_posterior
from downwash.priors import default_prior
from downwash.results import load_result, posterior_matrix, save_result
from downwash.results.schema import stored_spectrum
from downwash.simulation import simulate
from downwash.spectra import record_spectrum

AC, FC = builtin_aircraft("seed")
MODEL = build_model("quasi-steady", AC, FC)


@pytest.fixture(scope="module")
def short_run():
    rec = simulate(MODEL, SEED_TRUTH, input="3211", duration=20.0, dt=0.02,
                   noise="realistic", seed=2)
    spec = record_spectrum(rec, (0.4, 10.0))
    run = sample_posterior(spec, MODEL, default_prior(MODEL), seed=1, max_steps=200,
                           check_every=100, robust="off")
    return spec, run


def test_stored_draws_carry_their_own_log_posterior(short_run):
    _, run = short_run
    tree, post = run.tree, run.log_posterior
    _, theta = posterior_matrix(tree)
    stats = tree["sample_stats"]
    full = post.prior.expand(theta)
    np.testing.assert_allclose(stats["log_likelihood"].values.reshape(-1),
                               post.likelihood.log_likelihood(full), rtol=1e-10)
    np.testing.assert_allclose(stats["log_prior"].values.reshape(-1),
                               post.prior.log_prior(theta), rtol=1e-12)
    # the pointwise terms (for PSIS-LOO) plug in each draw's noise variance Q_o / N: their
    # sum exceeds the marginalised likelihood by sum_o [N log N - N - log Gamma(N)]
    pointwise = tree["log_likelihood"]["spectrum"].values
    n = post.likelihood.parts[0].spectrum.n_freq
    gap = len(MODEL.outputs) * (n * np.log(n) - n - special.gammaln(n))
    draws = pointwise.shape[0] * pointwise.shape[1]
    np.testing.assert_allclose(pointwise.reshape(draws, -1).sum(axis=1),
                               stats["log_likelihood"].values.reshape(-1) + gap, rtol=1e-10)


def test_stored_spectrum_is_the_one_sampled(short_run):
    spec, run = short_run
    stored = stored_spectrum(run.tree, 0)
    np.testing.assert_array_equal(stored.omega, spec.omega)
    np.testing.assert_array_equal(stored.outputs, spec.outputs)
    np.testing.assert_array_equal(stored.inputs, spec.inputs)
    assert stored.output_names == spec.output_names
    assert (stored.duration, stored.dt, stored.end_terms) == (spec.duration, spec.dt,
                                                              spec.end_terms)


def test_file_round_trip_and_no_silent_overwrite(short_run, tmp_path):
    _, run = short_run
    path = save_result(run.tree, tmp_path / "run.nc")
    back = load_result(path)
    for group in ("posterior", "sample_stats", "log_likelihood", "observed_data",
                  "constant_data"):
        for name, var in run.tree[group].data_vars.items():
            np.testing.assert_array_equal(back[group][name].values, var.values)
    assert dict(back.attrs) == dict(run.tree.attrs)
    with pytest.raises(DownwashError, match="exists"):
        save_result(run.tree, path)
    assert save_result(run.tree, path, force=True) == path


def test_a_loaded_result_lets_go_of_its_file(short_run, tmp_path):
    """load_result reads everything into memory and closes the file: another handle may
    then open it for writing (HDF5 refuses a second, writable open while one is held)."""
    import netCDF4

    _, run = short_run
    path = save_result(run.tree, tmp_path / "run.nc")
    back = load_result(path)
    with netCDF4.Dataset(path, "a") as nc:
        nc.setncattr("touched", 1)
    assert back["posterior"]["Cm_q"].values.shape == run.tree["posterior"]["Cm_q"].shape


def test_an_aircraft_with_some_sensor_positions_is_stored_and_read_back():
    """A result stores its aircraft; positions the file did not give are left out, not None.

    The published reference derivatives a shipped aircraft carries are not part of it (an
    aircraft file holds them in a [reference] table of its own).
    """
    import dataclasses

    from downwash.aircraft import SensorPositions, parse_aircraft
    from downwash.results.schema import aircraft_doc

    attas, flight = builtin_aircraft("attas")
    partial = dataclasses.replace(attas, sensors=SensorPositions(vane_x=13.08,
                                                                 vane_x_tolerance=0.2))
    model = build_model("quasi-steady", partial, flight)
    back, _ = parse_aircraft(aircraft_doc(model), "<stored aircraft>")
    assert back.sensors.position("vane_x") == (13.08, 0.2)
    assert back.sensors.position("vane_z") is None
