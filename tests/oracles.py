"""Independent oracles the tests share: written from first principles, not from downwash.

Import them by name (``from oracles import nonlinear_longitudinal``): the
``tests`` folder is on the path (``pythonpath`` in pyproject.toml), so a test
module in any folder under tests/ finds them.
"""

import importlib.util
import sys
from pathlib import Path

import numpy as np

from downwash.aircraft import SEED_TRUTH

GRAVITY = 9.80665
"""Standard gravity [m/s^2], written here for the oracles."""


LONGITUDINAL_OUTPUTS = ("alpha", "q", "az", "airspeed", "theta")
"""The four-state model's outputs, in order."""
LONGITUDINAL_TRUTH = {"CL_alpha": 5.0, "CL_q": 5.0, "CL_delta_e": 0.5, "Cm_alpha": -1.0,
                      "Cm_q": -15.0, "Cm_delta_e": -1.5, "CL_V": 0.1, "CD_V": 0.05,
                      "CD_alpha": 0.4, "Cm_V": 0.02}
"""An illustrative four-state truth on the seed aircraft (a light aircraft's derivatives)."""


def jsbsim_generator():
    """benchmarks/jsbsim_records.py as a module: the independent simulator's records and truth.

    Needs jsbsim (the caller skips without it: ``pytest.importorskip("jsbsim")``).
    """
    spec = importlib.util.spec_from_file_location(
        "jsbsim_records", Path(__file__).parents[1] / "benchmarks" / "jsbsim_records.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def truth_vector(model, truth=SEED_TRUTH, extra=None):
    values = dict(truth)
    values.update(extra or {})
    return np.array([values.get(p, 0.0) for p in model.parameter_names])


def nonlinear_longitudinal(model, values, x, de, alpha_g=0.0, *, gamma0=0.0, thrust=0.0,
                           thrust_angle=0.0, alpha0=0.0, thrust_moment=0.0):
    """Non-linear point-mass longitudinal motion, in a gust normal to the flight path.

    The oracle of the four-state model's linearisation tests
    (tests/models/plant/test_four_state.py, tests/simulation/test_turbulence.py), written
    from first principles, independently of downwash.models: wind axes, trimmed on a
    flight path at ``gamma0`` [rad] (level by default) with a constant thrust ``thrust``
    [N] along a line ``thrust_angle`` [rad] above the body axis, the body at ``alpha0``
    [rad] to the flight path, and a pitch acceleration ``thrust_moment`` [rad/s^2 per N]
    per unit thrust; the trim lift and drag coefficients balance weight and thrust, the
    trim moment coefficient the thrust's moment. The gust turns the relative wind by
    alpha_g (the wind w = v tan alpha_g normal to the inertial velocity v), so the
    aerodynamics see alpha + alpha_g and the airspeed v / cos(alpha_g); lift is normal to
    the relative wind and drag along it, so in the axes of the inertial velocity the lift
    tilts forward by alpha_g and the drag turns up; the thrust turns with the body.
    States alpha (the kinematic angle of attack from trim, theta - gamma + gamma0), q, dv,
    theta (from trim); measured: the vane's flow angle alpha + alpha_g, q, the specific
    force normal to the flight path (positive down, from its trim value), the airspeed
    change and theta.
    """
    ac, fc = model.aircraft, model.flight
    v0, rho, s, m = fc.airspeed, fc.density, ac.wing_area, ac.mass
    c, iy = ac.wing_chord, ac.pitch_inertia
    qs0 = 0.5 * rho * v0**2 * s
    cl_trim = (m * GRAVITY * np.cos(gamma0) - thrust * np.sin(alpha0 + thrust_angle)) / qs0
    cd_trim = (thrust * np.cos(alpha0 + thrust_angle) - m * GRAVITY * np.sin(gamma0)) / qs0
    cm_trim = -thrust_moment * thrust * iy / (qs0 * c)
    a, q, dv, th = x
    v = v0 + dv
    v_air = v / np.cos(alpha_g)
    a_air = a + alpha_g
    qs = 0.5 * rho * v_air**2 * s
    cl = (cl_trim + values["CL_alpha"] * a_air + values["CL_q"] * q * c / (2 * v_air)
          + values["CL_V"] * (v_air - v0) / v0 + values["CL_delta_e"] * de)
    cd = cd_trim + values["CD_alpha"] * a_air + values["CD_V"] * (v_air - v0) / v0
    cm = (cm_trim + values["Cm_alpha"] * a_air + values["Cm_q"] * q * c / (2 * v_air)
          + values["Cm_V"] * (v_air - v0) / v0 + values["Cm_delta_e"] * de)
    lift, drag = qs * cl, qs * cd
    body = alpha0 + a + thrust_angle  # the thrust line to the inertial velocity
    along = -drag * np.cos(alpha_g) + lift * np.sin(alpha_g) + thrust * np.cos(body)
    normal = lift * np.cos(alpha_g) + drag * np.sin(alpha_g) + thrust * np.sin(body)
    gamma = gamma0 + th - a
    gamma_dot = normal / (m * v) - GRAVITY * np.cos(gamma) / v
    qdot = qs * c * cm / iy + thrust_moment * thrust
    xdot = np.array([q - gamma_dot, qdot, along / m - GRAVITY * np.sin(gamma), q])
    y = np.array([a_air, q, -normal / m + GRAVITY * np.cos(gamma0), v_air - v0, th])
    return xdot, y
