r"""The four-state longitudinal motion: airspeed and pitch attitude beside the short period.

Records longer than a few short periods hold the phugoid: airspeed ``V`` and
pitch attitude ``theta`` change and feed back into the lift and the pitching
moment. This module adds them as one effect, ``speed-attitude``
(:class:`SpeedAttitude`), that any model can gain; the base names
``longitudinal`` and ``longitudinal-dimensional`` are the quasi-steady base with
it (:func:`downwash.models.build_model`). Every other effect keeps working on
top: they change the coefficients of the alpha and q equations
(:class:`downwash.models.terms.Terms`) at each frequency, and this module solves
the four-state system with those coefficients, in the frequency domain (no time
integration anywhere).

Equations (stability axes, states ``alpha, q, V, theta`` as perturbations from
trim, elevator input, constant thrust ``F``), at every frequency:

.. math::

    j\omega\alpha &= Z_\alpha(\omega)\alpha + (1 + Z_q) q + Z_V V + Z_\theta\theta
        + Z_{\delta_e}\delta_e \\
    j\omega q &= M_\alpha(\omega)\alpha + M_q q + M_V V + M_{\delta_e}\delta_e \\
    j\omega V &= X_\alpha\alpha + X_V V + X_\theta\theta \\
    j\omega\theta &= q

with :math:`X_\theta = -g\cos\gamma_0` and :math:`Z_\theta = -g\sin\gamma_0/V_0`
(gravity; :math:`\gamma_0` the trim flight-path angle). The non-dimensional
parameters are the speed derivatives of FVSysID's HFB-320 model (per
:math:`V/V_0`) and the drag slope: with :math:`k_Z = \rho V_0 S/(2m)`,
:math:`k_M = \rho V_0^2 S c/(2 I_y)`,

.. math::

    Z_V = -\frac{k_Z}{V_0}(2 C_{L,t} + C_{L_V}),\quad
    X_V = -k_Z (2 C_{D,t} + C_{D_V}),\quad
    X_\alpha = -k_Z V_0 C_{D_\alpha} - \frac{F \sin(\alpha_0+\sigma)}{m} + g\cos\gamma_0,\quad
    M_V = \frac{k_M}{V_0}(2 C_{m,t} + C_{m_V}),

where the trim coefficients come from the trim balance,
:math:`C_{L,t} = (m g \cos\gamma_0 - F\sin(\alpha_0+\sigma))/(\bar q S)`,
:math:`C_{D,t} = (F\cos(\alpha_0+\sigma) - m g\sin\gamma_0)/(\bar q S)` and
:math:`C_{m,t} = -(\partial\dot q/\partial F) F / k_M` (the ``2 C_t`` terms are
the change of dynamic pressure with speed), and the lift slope gains the
thrust and gravity terms :math:`-F\cos(\alpha_0+\sigma)/(m V_0) + g\sin\gamma_0/V_0`.
The dimensional form has ``Z_V``, ``X_V``, ``X_alpha``, ``M_V`` as parameters
(total derivatives, gravity included in ``X_alpha``).

Outputs: ``alpha`` [rad], ``q`` [rad/s], ``az`` [m/s^2], ``airspeed`` [m/s]
(the perturbation ``V``) and ``theta`` [rad]. The normal acceleration is what
an accelerometer measures, the aerodynamic and thrust force without gravity,
:math:`a_z = V_0(\dot\alpha - q) - g\sin\gamma_0(\alpha-\theta)` (the lift change with
speed is inside :math:`\dot\alpha` through :math:`Z_V`; an earlier version added a spurious
:math:`(g/V_0) V`, found by the linearisation test of the non-linear equations)
(stability axes; the body-axis az differs by :math:`\alpha_0` times the
axial acceleration, neglected). Thrust changes during the maneuver (a second
input) are not modelled: the thrust is the trim value ``thrust`` (option).

Nested form (option ``nested=True``, what :mod:`downwash.diagnose.longitudinal`
scores): the parameters are the total dimensional couplings ``Z_V``, ``M_V`` and
the airspeed row ``X_V``, ``X_alpha`` (:data:`NESTED_PARAMETERS`, in both model
forms). The physical form is not nested in the short-period model: at
``CL_V = CD_V = CD_alpha = Cm_V = 0`` the trim lift still couples airspeed into
the alpha row (:math:`Z_V = -2 g/V_0^2`, the gravity feedback of the phugoid)
and gravity couples attitude into the airspeed row. In the nested form that
gravity feedback is part of what ``Z_V`` (and ``M_V``, for a trim moment) adds,
so at ``Z_V = M_V = 0`` the alpha and q rows no longer see V or theta and
alpha, q and az are exactly those of the short-period model whatever the
airspeed row; the airspeed row keeps its fixed gravity term
:math:`X_\theta = -g` and still predicts V and theta. The form is defined for
level trim without thrust options: with :math:`\gamma_0 \ne 0` attitude would
enter the alpha row and az through :math:`g\sin\gamma_0` terms that no coupling
parameter multiplies. On alpha, q and az alone its end states are alpha(T) and
q(T) only: the V(T) and theta(T) columns vanish at the null, and a coefficient
profiled on a column that grows from zero would jump there.

End terms: a maneuver that does not end at trim leaves four end states
``alpha(T), q(T), V(T), theta(T)``; :meth:`LongitudinalPrepared.response_with_end_basis`
gives their four columns and the likelihood profiles them out.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from downwash.errors import ModelError
from downwash.models.effects import Effect, register_effect
from downwash.models.fast import PreparedModel

__all__ = ["ILLUSTRATIVE_TRUTH", "LONGITUDINAL_OUTPUTS", "NESTED_PARAMETERS", "STATES",
           "LongitudinalPrepared", "SpeedAttitude", "longitudinal_state_space"]

GRAVITY = 9.80665
"""Standard gravity [m/s^2]."""

STATES = ("alpha", "q", "airspeed", "theta")
"""The four states, in the order of the end columns."""

LONGITUDINAL_OUTPUTS = ("airspeed", "theta")
"""The outputs the effect adds to alpha, q and az."""

ILLUSTRATIVE_TRUTH = {"CL_V": 0.1, "CD_V": 0.05, "CD_alpha": 0.4, "Cm_V": 0.02}
"""Speed derivatives ``downwash simulate`` uses unless set: illustrative, not any aircraft's
(with all of them zero and no thrust the phugoid is undamped and a simulation wraps round)."""

NESTED_PARAMETERS = ("Z_V", "M_V", "X_V", "X_alpha")
"""Parameters of the nested form (option ``nested``), in both model forms: the total
dimensional couplings of airspeed into the alpha and q rows, then the airspeed row."""


@register_effect
class SpeedAttitude(Effect):
    """Airspeed and pitch attitude as states: the phugoid coupled to the short period.

    Options (all trim values, constant over the maneuver): ``thrust`` F [N],
    ``thrust_angle`` sigma [rad] (thrust line to the body axis), ``thrust_moment``
    [rad/s^2 per N] (q_dot per unit thrust, FVSysID's FEIYLT), ``flight_path_angle``
    gamma_0 [rad] and ``alpha_trim`` alpha_0 [rad].
    """

    #: the generic score test needs airspeed and pitch attitude as fitted outputs: the
    #: physical form's zero is not the short-period model (trim lift and gravity coupling
    #: remain). diagnose scores it through the nested form instead, on alpha, q and az of
    #: records that hold the airspeed and theta channels (downwash.diagnose.longitudinal)
    needs_outputs = frozenset({"airspeed", "theta"})
    name = "speed-attitude"
    description = ("airspeed and pitch attitude as states (the phugoid): speed derivatives "
                   "of lift, drag and moment, drag slope and gravity")
    parameters_nondim = ("CL_V", "CD_V", "CD_alpha", "Cm_V")
    parameters_dim = ("Z_V", "X_V", "X_alpha", "M_V")
    units = {"CL_V": "-", "CD_V": "-", "CD_alpha": "1/rad", "Cm_V": "-",
             "Z_V": "1/m", "X_V": "1/s", "X_alpha": "m/s^2", "M_V": "1/(m s)"}
    start = {"CL_V": 0.0, "CD_V": 0.0, "CD_alpha": 0.0, "Cm_V": 0.0,
             "Z_V": 0.0, "X_V": 0.0, "X_alpha": GRAVITY, "M_V": 0.0}
    default_priors = {
        "CL_V": {"distribution": "Uniform", "minimum": -2.0, "maximum": 2.0, "unit": "-",
                 "latex": r"$C_{L_V}$"},
        "CD_V": {"distribution": "Uniform", "minimum": -1.0, "maximum": 1.0, "unit": "-",
                 "latex": r"$C_{D_V}$"},
        "CD_alpha": {"distribution": "Uniform", "minimum": -2.0, "maximum": 5.0,
                     "unit": "1/rad", "latex": r"$C_{D_\alpha}$"},
        "Cm_V": {"distribution": "Uniform", "minimum": -1.0, "maximum": 1.0, "unit": "-",
                 "latex": r"$C_{m_V}$"},
        "Z_V": {"distribution": "Uniform", "minimum": -0.1, "maximum": 0.1, "unit": "1/m",
                "latex": r"$Z_V$"},
        "X_V": {"distribution": "Uniform", "minimum": -1.0, "maximum": 0.5, "unit": "1/s",
                "latex": r"$X_V$"},
        "X_alpha": {"distribution": "Uniform", "minimum": -50.0, "maximum": 50.0,
                    "unit": "m/s^2", "latex": r"$X_\alpha$"},
        "M_V": {"distribution": "Uniform", "minimum": -0.5, "maximum": 0.5, "unit": "1/(m s)",
                "latex": r"$M_V$"},
    }
    #: outputs this effect makes computable beside alpha, q and az
    extra_outputs = LONGITUDINAL_OUTPUTS

    def __init__(self, context, *, thrust: float = 0.0, thrust_angle: float = 0.0,
                 thrust_moment: float = 0.0, flight_path_angle: float = 0.0,
                 alpha_trim: float = 0.0, nested: bool = False) -> None:
        super().__init__(context)
        self.thrust = float(thrust)
        self.thrust_angle = float(thrust_angle)
        self.thrust_moment = float(thrust_moment)
        self.flight_path_angle = float(flight_path_angle)
        self.alpha_trim = float(alpha_trim)
        self.nested = bool(nested)
        if self.nested:
            trim = {"thrust": thrust, "thrust_angle": thrust_angle,
                    "thrust_moment": thrust_moment, "flight_path_angle": flight_path_angle}
            given = sorted(k for k, v in trim.items() if v)
            if given:
                raise ModelError(f"effect {self.name!r}, nested form: option(s) {given} "
                                 "must be zero (its parameters are total derivatives, and "
                                 "it is defined for level trim, where no attitude term "
                                 "enters the alpha row)")
            return
        if not context.dimensional and context.aircraft.mass is None:
            raise ModelError(f"effect {self.name!r} needs the mass of aircraft "
                             f"{context.aircraft.name!r} (its parameters are non-dimensional)")

    @property
    def parameters(self) -> tuple[str, ...]:
        """Parameter names: :data:`NESTED_PARAMETERS` in the nested form, else by the form."""
        if self.nested:
            return NESTED_PARAMETERS
        return super().parameters

    @property
    def prepared_class(self) -> type[PreparedModel]:
        """The prepared-model class that solves the four-state system."""
        return LongitudinalPrepared

    def prepare(self, omega: np.ndarray) -> Any:
        """Nothing frequency-only: the rows are solved per call."""
        return None

    def apply(self, terms, params, pre, jw) -> None:
        """Nothing: the speed and attitude rows are added by :class:`LongitudinalPrepared`."""

    # ------------------------------------------------------------ the rows
    def gravity_terms(self) -> dict[str, float]:
        """Fixed coefficients: ``X_theta``, ``Z_theta`` and the az terms of V, alpha, theta."""
        g0, v0 = self.flight_path_angle, self.context.flight.airspeed
        # the accelerometer senses the aerodynamic and thrust force alone: V0 (alpha_dot - q)
        # holds it and the gravity of the alpha row, which the az terms take out again; the
        # speed change's lift is in Z_V already, so az has no V term of its own
        return {"X_theta": -GRAVITY * math.cos(g0), "Z_theta": -GRAVITY * math.sin(g0) / v0,
                "az_V": 0.0, "az_alpha": -GRAVITY * math.sin(g0),
                "az_theta": GRAVITY * math.sin(g0)}

    def lift_slope_shift(self) -> float:
        """What the non-dimensional Z_alpha gains from thrust and gravity [1/s] (0 if dim.)."""
        if self.context.dimensional or self.nested:
            return 0.0
        ctx = self.context
        v0, m = ctx.flight.airspeed, ctx.aircraft.mass
        return (-self.thrust * math.cos(self.alpha_trim + self.thrust_angle) / (m * v0)
                + GRAVITY * math.sin(self.flight_path_angle) / v0)

    def trim_coefficients(self) -> dict[str, float]:
        """Trim lift, drag and moment coefficients from the trim balance."""
        ctx = self.context
        a, f = ctx.aircraft, ctx.flight
        qs = 0.5 * f.density * f.airspeed ** 2 * a.wing_area
        g0, eps = self.flight_path_angle, self.alpha_trim + self.thrust_angle
        cl = (a.mass * GRAVITY * math.cos(g0) - self.thrust * math.sin(eps)) / qs
        cd = (self.thrust * math.cos(eps) - a.mass * GRAVITY * math.sin(g0)) / qs
        cm = -self.thrust_moment * self.thrust / ctx.km if self.thrust_moment else 0.0
        return {"CL": cl, "CD": cd, "Cm": cm}

    def speed_rows(self, params: list[np.ndarray]) -> dict[str, np.ndarray]:
        """Dimensional ``Z_V``, ``X_V``, ``X_alpha``, ``M_V`` from the parameter columns."""
        if self.nested:
            return dict(zip(NESTED_PARAMETERS, params, strict=True))
        if self.context.dimensional:
            return dict(zip(("Z_V", "X_V", "X_alpha", "M_V"), params, strict=True))
        cl_v, cd_v, cd_a, cm_v = params
        ctx = self.context
        v0, m = ctx.flight.airspeed, ctx.aircraft.mass
        kz = ctx.kz
        trim = self.trim_coefficients()
        eps = self.alpha_trim + self.thrust_angle
        x_alpha = (-kz * v0 * cd_a - self.thrust * math.sin(eps) / m
                   + GRAVITY * math.cos(self.flight_path_angle))
        return {"Z_V": -(kz / v0) * (2.0 * trim["CL"] + cl_v),
                "X_V": -kz * (2.0 * trim["CD"] + cd_v),
                "X_alpha": x_alpha,
                "M_V": (ctx.km / v0) * (2.0 * trim["Cm"] + cm_v)}


class LongitudinalPrepared(PreparedModel):
    """A model with ``speed-attitude`` bound to a frequency grid: the four-state solve.

    The effects fill :class:`downwash.models.terms.Terms` as for the short
    period (:meth:`PreparedModel.terms`); the 4x4 system of the module docstring
    is then solved at every frequency for the input and for each end state.
    """

    n_end_states = 4
    """Number of end states the likelihood profiles out (alpha, q, V, theta)."""

    def __init__(self, model, omega: np.ndarray) -> None:  # noqa: D107 - the class says it
        # the grid and the effects' frequency-only parts as PreparedModel makes them; its
        # hot-path set-up (two end states, outputs among alpha, q, az) is not used here
        self._prepare_grid(model, omega)
        found = [(e, idx) for e, _, idx in self._all_effects if isinstance(e, SpeedAttitude)]
        if len(found) != 1:
            raise ModelError("LongitudinalPrepared needs exactly one speed-attitude effect")
        self._speed, self._speed_index = found[0]
        self._gravity = self._speed.gravity_terms()
        # the nested form seen on alpha, q and az alone: V(T) and theta(T) are taken as zero
        # (their columns vanish at the null, where a profiled coefficient would jump)
        if self._speed.nested and set(model.outputs) <= {"alpha", "q", "az"}:
            self.n_end_states = 2

    def _system(self, theta: np.ndarray):
        """The terms, ``j w I - A`` ``(B, nf, 4, 4)`` and ``B u`` ``(B, nf, 4)``."""
        t = self.terms(theta)
        nb, nf = theta.shape[0], self.omega.size
        shape = (nb, nf)
        za = t.Za * t.za_factor + t.dZa + self._speed.lift_slope_shift()
        ma = t.Ma + t.dMa
        rows = self._speed.speed_rows([theta[:, i:i + 1] for i in self._speed_index])
        g = self._gravity
        a = np.zeros((nb, nf, 4, 4), dtype=complex)
        a[..., 0, 0] = np.broadcast_to(za, shape)
        a[..., 0, 1] = np.broadcast_to(1.0 + t.Zq, shape)
        a[..., 0, 2] = np.broadcast_to(rows["Z_V"], shape)
        a[..., 0, 3] = g["Z_theta"]
        a[..., 1, 0] = np.broadcast_to(ma, shape)
        a[..., 1, 1] = np.broadcast_to(t.Mq, shape)
        a[..., 1, 2] = np.broadcast_to(rows["M_V"], shape)
        a[..., 2, 0] = np.broadcast_to(rows["X_alpha"], shape)
        a[..., 2, 2] = np.broadcast_to(rows["X_V"], shape)
        a[..., 2, 3] = g["X_theta"]
        a[..., 3, 1] = 1.0
        m = -a
        idx = np.arange(4)
        m[..., idx, idx] += self.jw[None, :, None]
        b = np.zeros((nb, nf, 4), dtype=complex)
        b[..., 0] = np.broadcast_to(t.Zd * t.u_gain, shape)
        b[..., 1] = np.broadcast_to(t.Md * t.u_gain, shape)
        return t, m, b

    def _states(self, theta: np.ndarray, end: bool):
        """State responses to the input ``(B, 4, nf)`` and to the end states.

        With ``end``, also each end state's response before its factor
        ``-exp(-j w T)``, ``(B, 4, 4, nf)`` (state, end state).
        """
        t, m, b = self._system(theta)
        rhs = b[..., None]
        if end:
            eye = np.broadcast_to(np.eye(4, dtype=complex), m.shape)
            rhs = np.concatenate([rhs, eye], axis=-1)
        x = np.linalg.solve(m, rhs)  # (B, nf, 4, 1 [+4])
        h = np.moveaxis(x[..., 0], 1, -1)
        e = np.moveaxis(x[..., 1:], 1, -1) if end else None
        return t, h, e

    def _measured(self, t, x: np.ndarray, alpha_dot_extra=None, qdot_extra=None
                  ) -> np.ndarray:
        """Outputs from the four states ``x`` ``(B, 4, nf)``: ``(B, n_out, nf)``."""
        alpha, q, v, th = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
        g = self._gravity
        out = np.empty((x.shape[0], self.n_outputs, x.shape[-1]), dtype=complex)
        for i, name in enumerate(self.model.outputs):
            if name == "alpha":
                out[:, i] = alpha + t.alpha_q * q
            elif name == "q":
                out[:, i] = q
            elif name == "airspeed":
                out[:, i] = v
            elif name == "theta":
                out[:, i] = th
            else:
                alpha_dot = self.jw * alpha
                if alpha_dot_extra is not None:
                    alpha_dot = alpha_dot + alpha_dot_extra
                qdot = self.jw * q if qdot_extra is None else self.jw * q + qdot_extra
                out[:, i] = (self.model.flight.airspeed * (alpha_dot - q) + g["az_V"] * v
                             + g["az_alpha"] * alpha + g["az_theta"] * th + t.az_qdot * qdot)
        return out

    def response(self, theta: np.ndarray) -> np.ndarray:
        """Single-input response of a batch, ``(batch, n_params) -> (batch, n_out, nf)``."""
        t, h, _ = self._states(self.check(theta), False)
        return self._measured(t, h)

    def _end_outputs(self, t, e: np.ndarray, phase: np.ndarray) -> list[np.ndarray]:
        """Output columns of the four end states, each ``(B, n_out, nf)``, times ``phase``."""
        cols = []
        for k in range(self.n_end_states):
            x = -phase * e[:, :, k]
            cols.append(self._measured(t, x, alpha_dot_extra=phase if k == 0 else None,
                                       qdot_extra=phase if k == 1 else None))
        return cols

    def end_columns(self, theta: np.ndarray, duration: float):
        """Response and the output columns of the end states alpha, q, V, theta.

        Returns
        -------
        tuple of ndarray
            ``H`` and :attr:`n_end_states` end columns (alpha, q[, V, theta]), each
            ``(batch, n_outputs, n_freq)``.
        """
        t, h, e = self._states(self.check(theta), True)
        return (self._measured(t, h), *self._end_outputs(t, e, self.end_phase(duration)))

    def response_with_end_basis(self, theta: np.ndarray, duration: float
                                ) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`PreparedModel.response_with_end_basis` with four end columns.

        Returns
        -------
        H : ndarray
            ``(batch, n_outputs, n_freq)``.
        E : ndarray
            ``(batch, n_outputs, 4, n_freq)``: columns for alpha(T), q(T), V(T), theta(T).
        """
        h, *cols = self.end_columns(theta, duration)
        return h, np.stack(cols, axis=-2)

    def response_columns(self, theta: np.ndarray, input_spectrum: np.ndarray, *,
                         end_columns: bool = True, out: np.ndarray | None = None
                         ) -> np.ndarray:
        """As :meth:`PreparedModel.response_columns`, with ``1 + 4`` columns (plain algorithm).

        Column 0 is ``H * input_spectrum``, columns 1-4 the end columns of
        alpha, q, V, theta divided by ``-exp(-j omega T)``.
        """
        theta = self.check(theta)
        t, h, e = self._states(theta, end_columns)
        cols = [self._measured(t, h) * input_spectrum]
        if end_columns:
            cols += self._end_outputs(t, e, np.ones_like(self.jw))
            cols[1:] = [-c for c in cols[1:]]
        res = np.stack(cols, axis=0).transpose(2, 0, 1, 3)  # (n_out, n_col, B, nf)
        if out is None:
            return np.ascontiguousarray(res).transpose(2, 0, 1, 3)
        out[...] = res
        return out.transpose(2, 0, 1, 3)


def longitudinal_state_space(model, theta: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """State-space matrices (A, B, C, D) of a model whose only effect is ``speed-attitude``.

    States :data:`STATES`; outputs the model's. For simulation and tests.

    Parameters
    ----------
    model : ShortPeriodModel
        ``quasi-steady+speed-attitude`` (or its dimensional form).
    theta : ndarray
        Parameters, shape ``(n_params,)``.

    Raises
    ------
    ModelError
        If the model has other effects.
    """
    theta = np.asarray(theta, dtype=float)
    if [e.name for e in model.effects] != [SpeedAttitude.name]:
        raise ModelError(f"model {model.name!r}: a state-space form needs speed-attitude "
                         "as its only effect")
    prepared = model.prepare(np.array([0.0]))
    _, m, b = prepared._system(theta[None])
    a_mat = -m[0, 0].real
    b_mat = b[0, 0].real[:, None]
    g = prepared._gravity
    v0 = model.flight.airspeed
    rows_c, rows_d = [], []
    for name in model.outputs:
        if name == "az":
            c = v0 * (a_mat[0] - np.array([0.0, 1.0, 0.0, 0.0]))
            c = c + np.array([g["az_alpha"], 0.0, g["az_V"], g["az_theta"]])
            rows_c.append(c)
            rows_d.append([v0 * b_mat[0, 0]])
        else:
            rows_c.append(np.eye(4)[STATES.index(name)])
            rows_d.append([0.0])
    return a_mat, b_mat, np.array(rows_c), np.array(rows_d)
