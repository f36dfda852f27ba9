r"""The dynamic pressure's change over a maneuver, conditioned out of the records.

The short-period model is linear about trim: its dimensional derivatives are
the non-dimensional ones times the trim's :math:`k_M = \bar q S c / I_y` (the
moment row) and :math:`k_Z = \rho U S / 2m` (the lift row). Over a maneuver
the airspeed changes (a 3-2-1-1 of 1.5 deg on a light aircraft: 2 % of it,
4 % of the dynamic pressure), and the aerodynamic perturbation moment and
force scale with the instant's values:

.. math::

    \dot q = (1 + \epsilon_M)(M_\alpha\alpha + M_{\delta_e}\delta_e) + (1 + \epsilon_Z) M_q q,
    \qquad
    \dot\alpha - q = (1 + \epsilon_Z)(Z_\alpha\alpha + Z_{\delta_e}\delta_e)
        + (1 + \epsilon_\rho) Z_q q,

with :math:`1 + \epsilon_M = \rho V^2 / \rho_0 U^2` (the dynamic pressure),
:math:`1 + \epsilon_Z = \rho V / \rho_0 U` (the lift row's :math:`k_Z`, and the
moment's rate term, whose :math:`c/2V` takes one V) and :math:`1 +
\epsilon_\rho = \rho/\rho_0` (the lift's rate term), and the measured
:math:`a_z = V(\dot\alpha - q)` at the instant's airspeed.
The products are of second order, no term of a linear model, but they follow
the states with the sign of the input (the airspeed rises after a nose-down
input and falls after a nose-up one), so a fit takes them into the
derivatives. Measured against the first-principles non-linear oracle of the
tests (``tests/oracles.py``: a point mass whose forces and moment follow the
instant's airspeed), seed aircraft, four-state model, 60 s 3-2-1-1 of 2 deg,
noise-free: Cm_alpha / Cm_q / Cm_delta_e off by -3.0 / -1.7 / -2.9 %, and by
+3.2 / +1.8 / +3.5 % for the input negated (CL_delta_e +16 and -21 %);
conditioned as below, within 0.7 % (CL_delta_e 0.5 %). On the JSBSim Cessna
172P (``benchmarks/jsbsim_records.py``), noise-free, the elevator's known hold
removed, 3-2-1-1 of 1.5 deg: -1.7 / -2.0 / -3.0 % and +1.7 / +2.6 / +1.2 %;
conditioned -0.0 / -1.1 / -1.3 % and -0.2 / +1.4 / -0.8 %, the part that
follows the sign down from 1.7 / 2.3 / 2.1 % to 0.1 / 1.2 / 0.2 % (JSBSim's
pitching moment holds another second-order term: its residual follows alpha
squared).

:func:`condition_dynamic_pressure` subtracts from the measured alpha, q, az
(and theta) the response of the fitted short period to the forcing
:math:`(\epsilon_Z Z, \epsilon_M M)` built from the *measured* states (alpha
at the CG: the vane's lever taken out where the model has one) and the
fitted derivatives (the quasi-steady parts): the records then obey the
constant-coefficient model to first order in :math:`\epsilon`. It needs the
airspeed (and, where recorded, the density) channel; one fit and one
conditioning are enough (a second moves the Cm by under 0.05 % of their
values on the JSBSim records above). Where that fit leaves a derivative
outside its physical range the records are left as they are. ``fit``,
``sample`` and ``diagnose`` condition with ``--dynamic-pressure auto``, from a
fit of their model
(:func:`downwash.estimation.dynamic_pressure.pressure_conditioned`). It is
not the default: on the sixteen noisy JSBSim records of issue 23 (held input,
skews, half in turbulence) it brought diagnose's final Cm closer (RMS miss
1.40 to 1.25 of its se, 38 to 41 of 48 within 1.645) but took ``sample``'s
90 % intervals from 32 to 26 of 48 (its time delay, sampled, takes more of
the lag on the calm 172P: c172p s11 10.9 to 12.3 ms; ``benchmarks/RESULTS.md``);
on the real ATTAS maneuvers 1 and
2 (``fit``, quasi-steady with the vane offset) it brought Cm_q and
Cm_delta_e of the two together (differences 2.6 and 3.3 combined se to 2.2
and 1.7) and Cm_alpha apart (0.3 to 2.7). The package's simulator flies the
same products where asked (:func:`add_dynamic_pressure`,
``simulate(..., dynamic_pressure=True)``).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from downwash.records import Record
from downwash.spectra.spectrum import trim_count

__all__ = ["add_dynamic_pressure", "condition_dynamic_pressure", "pressure_ratios",
           "short_period_terms"]

TERM_NAMES = ("Za", "Zq", "Zd", "Ma", "Mq", "Md", "alpha_q")


def _trim(x: np.ndarray) -> float:
    """A channel's trim, as :func:`downwash.spectra.record_spectrum` takes it."""
    return float(np.mean(x[:trim_count(x.size)]))


def pressure_ratios(record: Record) -> dict[str, np.ndarray]:
    r"""The ratios of the module docstring, less one, at every sample.

    ``"moment"`` :math:`\epsilon_M` (:math:`\rho V^2`), ``"lift"``
    :math:`\epsilon_Z` (:math:`\rho V`), ``"density"`` :math:`\epsilon_\rho` and
    ``"speed"`` (:math:`V/U - 1`). Relative to the record's flight condition
    (the airspeed and density the derivatives are made dimensional with), not
    to the first samples: a maneuver flown while the aircraft slows down has
    its derivatives at the condition's dynamic pressure. The airspeed channel
    holds the airspeed (its trim within half of the condition's) or its
    perturbation (added to the condition's airspeed); a ``density`` channel
    the density, else the condition's holds.
    """
    u0, rho0 = record.flight.airspeed, record.flight.density
    v_channel = np.asarray(record.channels["airspeed"], dtype=float)
    absolute = abs(_trim(v_channel) - u0) < 0.5 * u0
    speed = (v_channel if absolute else u0 + v_channel - _trim(v_channel)) / u0
    density = np.ones_like(speed)
    if "density" in record.channels:
        density = np.asarray(record.channels["density"], dtype=float) / rho0
    return {"moment": density * speed**2 - 1.0, "lift": density * speed - 1.0,
            "density": density - 1.0, "speed": speed - 1.0}


def short_period_terms(model, theta: np.ndarray) -> dict[str, float]:
    """The quasi-steady terms ``Za ... Md`` of ``model`` at ``theta`` [1/s, 1/s^2], and ``alpha_q``.

    ``alpha_q`` [s]: the vane's lever (the measured alpha is ``alpha + alpha_q q``).
    """
    terms = model.prepare(np.array([1.0])).terms(np.asarray(theta, dtype=float)[None])
    return {n: float(np.real(np.ravel(getattr(terms, n))[0])) for n in TERM_NAMES}


def _simulate(a: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """States of ``x' = a x + u(t)`` from rest, ``u`` linear between samples (first-order hold).

    The exact discretisation of the augmented system (the exponential of
    ``[[a dt, dt, 0], [0, 0, 1], [0, 0, 0]]`` blocks), as
    :func:`scipy.signal.lsim` does it.
    """
    from scipy.linalg import expm  # only a record that measures airspeed needs it

    n = a.shape[0]
    big = np.zeros((3 * n, 3 * n))
    big[:n, :n], big[:n, n:2 * n], big[n:2 * n, 2 * n:] = a * dt, np.eye(n) * dt, np.eye(n)
    m = expm(big)
    phi, g1, g2 = m[:n, :n], m[:n, n:2 * n], m[:n, 2 * n:]
    x = np.zeros((u.shape[0], n))
    for k in range(u.shape[0] - 1):
        x[k + 1] = phi @ x[k] + g1 @ u[k] + g2 @ (u[k + 1] - u[k])
    return x


def _forced_response(record: Record, terms: Mapping[str, float]) -> dict[str, np.ndarray]:
    """The short period's response to the products' forcing, and az's direct part.

    The forcing (module docstring) from the measured states; az gains the
    forcing and the states' response through its row, and the speed's
    change times the constant-coefficient normal acceleration.
    """
    eps = pressure_ratios(record)
    ch = record.channels
    a, q, d = (np.asarray(ch[k], dtype=float) - _trim(np.asarray(ch[k], dtype=float))
               for k in ("alpha", "q", "elevator"))
    a = a - terms.get("alpha_q", 0.0) * q  # the angle of attack at the CG, not at the vane
    forcing = np.column_stack([
        eps["lift"] * (terms["Za"] * a + terms["Zd"] * d) + eps["density"] * terms["Zq"] * q,
        eps["moment"] * (terms["Ma"] * a + terms["Md"] * d) + eps["lift"] * terms["Mq"] * q])
    time = np.asarray(record.time, dtype=float)
    system = np.array([[terms["Za"], 1.0 + terms["Zq"]], [terms["Ma"], terms["Mq"]]])
    x = _simulate(system, forcing, float(np.mean(np.diff(time))))
    da, dq = x[:, 0], x[:, 1]
    theta = np.concatenate([[0.0], np.cumsum(0.5 * (dq[1:] + dq[:-1]) * np.diff(time))])
    u0 = record.flight.airspeed
    normal = terms["Za"] * a + terms["Zq"] * q + terms["Zd"] * d  # alpha-dot - q, linear
    az = u0 * (terms["Za"] * da + terms["Zq"] * dq + forcing[:, 0]) + u0 * eps["speed"] * normal
    return {"alpha": da, "q": dq, "az": az, "theta": theta}


def _shifted(record: Record, delta: Mapping[str, np.ndarray], sign: float) -> Record:
    channels = {k: np.asarray(record.channels[k], dtype=float) + sign * v
                for k, v in delta.items() if k in record.channels}
    return record.with_channels(**channels)


def condition_dynamic_pressure(record: Record, terms: Mapping[str, float]) -> Record:
    """The record with the dynamic pressure's products taken out (module docstring).

    Parameters
    ----------
    record : Record
        A maneuver that measures airspeed.
    terms : mapping
        The fitted quasi-steady terms (:func:`short_period_terms`).

    Returns
    -------
    Record
        alpha, q, az and theta (those recorded) less the forced response.
    """
    return _shifted(record, _forced_response(record, terms), -1.0)


def add_dynamic_pressure(record: Record, terms: Mapping[str, float]) -> Record:
    """The record with the products added: what the simulator flies (first order).

    The forcing is built from the record's own (noise-free) states and the
    true terms, so :func:`condition_dynamic_pressure` with the same terms
    takes it out again to second order.
    """
    return _shifted(record, _forced_response(record, terms), 1.0)
