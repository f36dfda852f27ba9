r"""Effects a short-period model can gain, each a composable frequency-domain term.

Every effect is one class that declares its facts: its parameters in both
forms (the dimensional name of each is the one at the same position), their
units, start values and default priors, the kind of each derivative (how it
turns dimensional), a one-line physical meaning, the outputs it needs to be
identifiable, the effects it excludes, its first-order twins and the effects
it is equivalent to under a condition, and how it changes the coefficients of
:class:`downwash.models.Terms`. Frequency-only quantities are computed once
per grid in :meth:`Effect.prepare`.

The registry :data:`EFFECTS` (name -> class) is filled by
:func:`register_effect`; everything that lists effects reads it at call time,
so a class registered anywhere (a test file) works everywhere. The facts that
other stages need are read through :func:`prior_scale`, :func:`typical_scale`,
:func:`physical_range` and :func:`exclusion`.

The vortex-system downwash follows the paper's Eq 9 with the transform
corrected in ``ERRATA.md``: with :math:`t_0 = (l - c)/U`, :math:`a = 2HU/c` and
:math:`E = (d\\epsilon/d\\alpha)_{ss}`,

.. math::

    D(j\\omega)/E = \\frac{j\\omega G}{j\\omega + a}
        + j\\omega \\frac{F c}{U} e^{-j\\omega t_0}\\,\\mathrm{Ei}(j\\omega t_0),

where the :math:`1/(t - t_0)` kernel is a Cauchy principal value and Ei is
``scipy.special.expi``. The lift equation gains :math:`+ C_{L_{\\alpha,t}} D`
and the moment equation :math:`-(l/c) C_{L_{\\alpha,t}} D`; the product
:math:`C_{L_{\\alpha,t}} (d\\epsilon/d\\alpha)_{ss}` is the parameter
``downwash_product``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from scipy import special

from downwash.aircraft import GEOMETRY_KEYS, DownwashConstants, builtin_names
from downwash.errors import ModelError
from downwash.models.vortex_system import derived_constants, wing_tail_of

__all__ = [
    "EFFECTS",
    "Effect",
    "JONES_INDICIAL_LIFT",
    "describe_effects",
    "downwash_constants_of",
    "effect_class",
    "exclusion",
    "exclusion_reason",
    "jones_indicial_constants",
    "make_effect",
    "physical_range",
    "prior_scale",
    "register_effect",
    "typical_scale",
    "vortex_downwash_shape",
]

# R. T. Jones, "The unsteady lift of a wing of finite aspect ratio", NACA Report
# 681 (1940): one-exponential approximations of the indicial lift of elliptic
# wings, C_L(s)/C_L,ss = 1 - y exp(-z s) with s = 2 U t / c (semi-chords), as
# quoted in Bisplinghoff, Ashley & Halfman, "Aeroelasticity" (1955), ch. 5.
JONES_INDICIAL_LIFT: dict[float, tuple[float, float]] = {3.0: (0.283, 0.540),
                                                         6.0: (0.361, 0.381)}
"""Aspect ratio -> (y, z) of Eq 8, Jones' finite-wing approximations."""


def jones_indicial_constants(aspect_ratio: float) -> tuple[float, float]:
    """Indicial-lift constants (y, z) of Eq 8 for a wing of given aspect ratio.

    Linear interpolation in 1/A between Jones' tabulated aspect ratios 3 and 6,
    extrapolated linearly outside (the seed wing has A = 7.35, close to 6).

    Parameters
    ----------
    aspect_ratio : float
        Wing aspect ratio [-], between 2 and 12.
    """
    if not 2.0 <= aspect_ratio <= 12.0:
        raise ModelError(f"indicial-lift: aspect ratio {aspect_ratio} outside 2..12, where "
                         "Jones' approximation is not meant to be used")
    (a1, (y1, z1)), (a2, (y2, z2)) = sorted(JONES_INDICIAL_LIFT.items())
    w = (1.0 / aspect_ratio - 1.0 / a1) / (1.0 / a2 - 1.0 / a1)
    return y1 + w * (y2 - y1), z1 + w * (z2 - z1)


def vortex_downwash_shape(omega: np.ndarray, *, F: float, G: float, H: float,
                          chord: float, tail_arm: float, airspeed: float) -> np.ndarray:
    """The lagging part of the vortex-system downwash, D(j omega)/(de/da)_ss.

    Parameters
    ----------
    omega : ndarray
        Angular frequency [rad/s]; negative values give the conjugate.
    F, G, H : float
        Constants of Eq 9 [-].
    chord, tail_arm : float
        Wing chord c and tail arm l [m].
    airspeed : float
        U [m/s].

    Returns
    -------
    ndarray
        Complex, same shape as ``omega``; zero at omega = 0.
    """
    omega = np.asarray(omega, dtype=float)
    jw = 1j * omega
    t0 = (tail_arm - chord) / airspeed
    a = 2.0 * H * airspeed / chord
    out = np.zeros(omega.shape, dtype=complex)
    nz = omega != 0.0
    z = jw[nz] * t0
    out[nz] = (jw[nz] * G / (jw[nz] + a)
               + jw[nz] * (F * chord / airspeed) * np.exp(-z) * special.expi(z))
    return out


class Effect:
    """Base class of model effects.

    Subclasses set the class attributes and implement :meth:`prepare` and
    :meth:`apply`.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    #: parameters in non-dimensional and dimensional models
    parameters_nondim: ClassVar[tuple[str, ...]] = ()
    parameters_dim: ClassVar[tuple[str, ...] | None] = None
    units: ClassVar[dict[str, str]] = {}
    #: default priors, as prior-file tables
    default_priors: ClassVar[dict[str, dict[str, Any]]] = {}
    #: start value of each parameter (missing: 0.0); either form's names may appear
    start: ClassVar[dict[str, float]] = {}
    #: kind of each non-dimensional derivative whose dimensional name differs
    #: (:data:`downwash.models.terms.FACTOR_KINDS`): how it turns dimensional
    dimensional_kinds: ClassVar[dict[str, str]] = {}
    #: outputs that must be measured for the effect to be identifiable
    needs_outputs: ClassVar[frozenset[str]] = frozenset()
    #: effects with the same physics, never in one model together
    excludes: ClassVar[tuple[str, ...]] = ()
    #: effects whose sensitivity at the null equals this one's (a score test
    #: cannot separate them)
    first_order_twins: ClassVar[tuple[str, ...]] = ()
    #: effects that give the same model under a condition the caller checks
    equivalent_to: ClassVar[tuple[str, ...]] = ()
    #: True when the effect only adds alpha-dot-like or sensor terms to a 2-state model
    state_space_ok: ClassVar[bool] = False

    def __init__(self, context, **options: Any) -> None:
        if options:
            raise ModelError(f"effect {self.name!r}: unknown option(s) {sorted(options)}")
        self.context = context

    @property
    def parameters(self) -> tuple[str, ...]:
        """Parameter names this effect adds."""
        if self.context.dimensional and self.parameters_dim is not None:
            return self.parameters_dim
        return self.parameters_nondim

    def prepare(self, omega: np.ndarray) -> Any:
        """Frequency-only precomputation (once per grid)."""
        return None

    def apply(self, terms, params: list[np.ndarray], pre: Any, jw: np.ndarray) -> None:
        """Modify ``terms`` in place; ``params`` are columns of shape (batch, 1)."""
        raise NotImplementedError

    def linear_terms(self, pre: Any) -> list[tuple[Any, Any]] | None:
        """The effect's terms, where they are ``dZa`` and ``dMa`` alone and linear.

        For an effect whose :meth:`apply` only adds ``sum_i p_i F_i`` to
        ``dZa`` and ``sum_i p_i G_i`` to ``dMa`` (``p_i`` its parameters), the
        pairs ``(F_i, G_i)`` (frequency arrays or 0), one per parameter; else
        None, the default. The likelihood's hot path folds such an effect into
        one matrix product (:meth:`downwash.models.PreparedModel.response_columns`)
        instead of calling :meth:`apply`; the tests hold the two to each other.

        Parameters
        ----------
        pre : object
            What :meth:`prepare` returned for the frequency grid.
        """
        return None

    def state_space_terms(self, values: dict[str, float]) -> dict[str, float]:
        """Contributions to a 2-state realisation (only when :attr:`state_space_ok`)."""
        raise ModelError(f"effect {self.name!r} has no finite state-space form")

    def _need_downwash_geometry(self) -> None:
        a = self.context.aircraft
        if a.tail_arm is None:
            raise ModelError(
                f"effect {self.name!r} needs the tail arm of aircraft {a.name!r}: give "
                "tail_arm [m] (wing quarter chord to tail quarter chord) in the [aircraft] "
                "table, or use a shipped aircraft file by name ("
                + ", ".join(builtin_names()) + ")")
        if a.mass is None or a.pitch_inertia is None:
            raise ModelError(f"effect {self.name!r} needs the mass and pitch inertia of "
                             f"aircraft {a.name!r} (its parameter is non-dimensional)")


def downwash_constants_of(aircraft, *, wake: str = "rolled-up", lift_buildup: bool = False,
                          effect: str = "unsteady-downwash") -> DownwashConstants:
    """The Eq 9 constants of an aircraft: its ``[aircraft.downwash]`` table, else its geometry.

    Parameters
    ----------
    aircraft : Aircraft
        The aircraft.
    wake : str
        Wake model of the vortex system (:data:`downwash.models.vortex_system.WAKES`),
        used only when the constants are derived.
    lift_buildup : bool
        Derive with the circulation growing as Jones' finite-wing indicial lift
        (needs the aspect ratio in Jones' range); default: established at once.
    effect : str
        Effect name for the error message.

    Raises
    ------
    ModelError
        Naming what is missing and the ways to supply it.
    """
    if aircraft.downwash is not None:
        return aircraft.downwash
    geom, missing = wing_tail_of(aircraft)
    if geom is None:
        raise ModelError(
            f"effect {effect!r} needs the downwash constants F, G, H, deda of aircraft "
            f"{aircraft.name!r}: give them in an [aircraft.downwash] table, or give the "
            f"geometry they are derived from ({', '.join(missing)} missing; the keys of an "
            "[aircraft.geometry] table: " + ", ".join(GEOMETRY_KEYS) + "), or use a shipped "
            "aircraft file by name (" + ", ".join(builtin_names()) + ")")
    geom = dataclasses.replace(geom, wake=wake)
    lift = jones_indicial_constants(geom.aspect_ratio) if lift_buildup else None
    return derived_constants(geom, lift).constants


class UnsteadyDownwash(Effect):
    """The paper's vortex-system unsteady downwash at the tail (Eq 9, corrected Eq 16).

    The constants F, G, H and deda come from the aircraft's ``[aircraft.downwash]``
    table, else from its geometry (:func:`downwash_constants_of`; options
    ``wake`` and ``lift_buildup`` choose the vortex system then).
    """

    name = "unsteady-downwash"
    description = ("vortex-system downwash at the tail: a starting vortex passing the tail "
                   "at t0 = (l-c)/U plus an exponential build-up (Eq 9)")
    parameters_nondim = ("downwash_product",)
    parameters_dim = ("downwash_product",)
    units = {"downwash_product": "1/rad"}
    start = {"downwash_product": 0.3}
    excludes = ("downwash-lag", "unsteady-downwash-free")
    default_priors = {"downwash_product": {"distribution": "Uniform", "minimum": 0.0,
                                           "maximum": 1.5, "unit": "1/rad",
                                           "latex": r"$C_{L_{\alpha,t}}\,\epsilon_\alpha$"}}

    def __init__(self, context, *, wake: str = "rolled-up", lift_buildup: bool = False
                 ) -> None:
        super().__init__(context)
        self._need_downwash_geometry()
        self.constants = downwash_constants_of(context.aircraft, wake=wake,
                                               lift_buildup=lift_buildup, effect=self.name)

    def shape(self, omega: np.ndarray) -> np.ndarray:
        """D(j omega) divided by (de/da)_ss."""
        a, f = self.context.aircraft, self.context.flight
        dw = self.constants
        return vortex_downwash_shape(omega, F=dw.F, G=dw.G, H=dw.H, chord=a.wing_chord,
                                     tail_arm=a.tail_arm, airspeed=f.airspeed)

    def prepare(self, omega: np.ndarray) -> Any:
        ctx = self.context
        d = self.shape(omega)
        return (-ctx.kz * d, -ctx.km * ctx.aircraft.tail_volume_ratio * d)

    def apply(self, terms, params, pre, jw) -> None:
        (product,) = params
        dz, dm = pre
        terms.dZa = terms.dZa + product * dz
        terms.dMa = terms.dMa + product * dm

    def linear_terms(self, pre: Any) -> list[tuple[Any, Any]]:
        """``[(dZa, dMa)]`` per unit downwash product (see :meth:`Effect.linear_terms`)."""
        return [pre]


class UnsteadyDownwashFree(Effect):
    """Eq 9's downwash with F, G, H as parameters beside the downwash product.

    For aircraft whose geometry is uncertain: a prior file puts priors on
    ``downwash_F``, ``downwash_G``, ``downwash_H`` (or fixes them), and the
    posterior shows what the data say about them. The start values are the
    aircraft's constants (its table, else its geometry) where it has them,
    else the seed aircraft's.
    """

    name = "unsteady-downwash-free"
    description = ("vortex-system downwash at the tail (Eq 9) with the constants F, G, H "
                   "free parameters beside the downwash product")
    parameters_nondim = ("downwash_product", "downwash_F", "downwash_G", "downwash_H")
    parameters_dim = parameters_nondim
    units = {"downwash_product": "1/rad", "downwash_F": "-", "downwash_G": "-",
             "downwash_H": "-"}
    start = {"downwash_product": 0.3, "downwash_F": 1.4636, "downwash_G": 0.530,
             "downwash_H": 0.065}
    excludes = ("unsteady-downwash", "downwash-lag")
    default_priors = {
        "downwash_product": UnsteadyDownwash.default_priors["downwash_product"],
        "downwash_F": {"distribution": "Uniform", "minimum": 0.0, "maximum": 4.0, "unit": "-",
                       "latex": r"$F$"},
        "downwash_G": {"distribution": "Uniform", "minimum": 0.0, "maximum": 1.5, "unit": "-",
                       "latex": r"$G$"},
        "downwash_H": {"distribution": "Uniform", "minimum": 0.005, "maximum": 1.0,
                       "unit": "-", "latex": r"$H$"},
    }

    def __init__(self, context, **options: Any) -> None:
        super().__init__(context, **options)
        self._need_downwash_geometry()
        try:
            dw = downwash_constants_of(context.aircraft, effect=self.name)
        except ModelError:
            return
        self.start = {**self.start, "downwash_F": dw.F, "downwash_G": dw.G,
                      "downwash_H": dw.H}

    def prepare(self, omega: np.ndarray) -> Any:
        a, f = self.context.aircraft, self.context.flight
        jw = 1j * np.asarray(omega, dtype=float)
        # the F term per unit F (its G = 0) and the decay rate per unit H
        f_term = vortex_downwash_shape(omega, F=1.0, G=0.0, H=1.0, chord=a.wing_chord,
                                       tail_arm=a.tail_arm, airspeed=f.airspeed)
        rate = 2.0 * f.airspeed / a.wing_chord
        ctx = self.context
        return jw, f_term, rate, -ctx.kz, -ctx.km * a.tail_volume_ratio

    def apply(self, terms, params, pre, jw) -> None:
        product, f_const, g_const, h_const = params
        jw_, f_term, rate, kz, km = pre
        with np.errstate(divide="ignore", invalid="ignore"):
            g_term = np.where(jw_ == 0, 0.0, jw_ / (jw_ + h_const * rate))
        d = product * (f_const * f_term + g_const * g_term)
        terms.dZa = terms.dZa + kz * d
        terms.dMa = terms.dMa + km * d


class DownwashLag(UnsteadyDownwash):
    """Classical lag of downwash: eps(t) = (de/da) alpha(t - l/U)."""

    name = "downwash-lag"
    description = "classical lag of downwash: the tail sees eps(t) = (de/da) alpha(t - l/U)"
    excludes = ("unsteady-downwash", "unsteady-downwash-free")

    def __init__(self, context, **options: Any) -> None:
        Effect.__init__(self, context, **options)
        self._need_downwash_geometry()

    def shape(self, omega: np.ndarray) -> np.ndarray:
        """D(j omega)/(de/da)_ss = 1 - exp(-j omega l/U)."""
        tau = self.context.aircraft.tail_arm / self.context.flight.airspeed
        return -np.expm1(-1j * np.asarray(omega, dtype=float) * tau)


class AlphaDot(Effect):
    """Free acceleration derivatives CL_alpha_dot and Cm_alpha_dot."""

    name = "alpha-dot"
    description = ("acceleration derivatives CL_alpha_dot, Cm_alpha_dot (per alpha_dot c/2U): "
                   "the quasi-steady stand-in for downwash lag and lift build-up")
    parameters_nondim = ("CL_alpha_dot", "Cm_alpha_dot")
    parameters_dim = ("Z_alpha_dot", "M_alpha_dot")
    units = {"CL_alpha_dot": "1/rad", "Cm_alpha_dot": "1/rad", "Z_alpha_dot": "-",
             "M_alpha_dot": "1/s"}
    default_priors = {
        "CL_alpha_dot": {"distribution": "Normal", "mu": 0.0, "sigma": 10.0, "unit": "1/rad",
                         "latex": r"$C_{L_{\dot\alpha}}$"},
        "Cm_alpha_dot": {"distribution": "Normal", "mu": 0.0, "sigma": 20.0, "unit": "1/rad",
                         "latex": r"$C_{m_{\dot\alpha}}$"},
        "Z_alpha_dot": {"distribution": "Normal", "mu": 0.0, "sigma": 0.5, "unit": "-",
                        "latex": r"$Z_{\dot\alpha}$"},
        "M_alpha_dot": {"distribution": "Normal", "mu": 0.0, "sigma": 5.0, "unit": "1/s",
                        "latex": r"$M_{\dot\alpha}$"},
    }
    dimensional_kinds = {"CL_alpha_dot": "lift_rate", "Cm_alpha_dot": "moment_rate"}
    state_space_ok = True

    def _scales(self) -> tuple[float, float]:
        ctx = self.context
        if ctx.dimensional:
            return 1.0, 1.0
        return tuple(ctx.factor(self.dimensional_kinds[p]) for p in self.parameters_nondim)

    def prepare(self, omega: np.ndarray) -> Any:
        sz, sm = self._scales()
        jw = 1j * np.asarray(omega, dtype=float)
        return sz * jw, sm * jw

    def apply(self, terms, params, pre, jw) -> None:
        cl, cm = params
        dz, dm = pre
        terms.dZa = terms.dZa + cl * dz
        terms.dMa = terms.dMa + cm * dm

    def linear_terms(self, pre: Any) -> list[tuple[Any, Any]]:
        """CL_alpha_dot adds to dZa only, Cm_alpha_dot to dMa only (:meth:`Effect.linear_terms`)."""
        dz, dm = pre
        return [(dz, 0.0), (0.0, dm)]

    def state_space_terms(self, values: dict[str, float]) -> dict[str, float]:
        sz, sm = self._scales()
        cl, cm = (values[p] for p in self.parameters)
        return {"Zadot": sz * cl, "Madot": sm * cm}


class IndicialLift(Effect):
    """Lift build-up after a change of alpha (Eq 8, Eq 15), Jones' constants."""

    name = "indicial-lift"
    description = ("lift build-up after a step in alpha, 1 - y exp(-2 z U t / c) (Eq 8), "
                   "constants from R. T. Jones' finite-wing approximation")

    def __init__(self, context, *, y: float | None = None, z: float | None = None) -> None:
        super().__init__(context)
        if (y is None) != (z is None):
            raise ModelError("indicial-lift: give both y and z, or neither")
        if y is None:
            ar = context.aircraft.aspect_ratio
            if ar is None:
                a = context.aircraft
                raise ModelError(f"effect 'indicial-lift' needs the wing aspect ratio of "
                                 f"aircraft {a.name!r}: give wing_span [m] or "
                                 "wing_aspect_ratio in the [aircraft.geometry] table, or "
                                 "explicit y, z, or use a shipped aircraft file by name "
                                 "(seed, totter, attas)")
            y, z = jones_indicial_constants(ar)
        self.y, self.z = float(y), float(z)

    def prepare(self, omega: np.ndarray) -> Any:
        jw = 1j * np.asarray(omega, dtype=float)
        rate = 2.0 * self.z * self.context.flight.airspeed / self.context.aircraft.wing_chord
        return 1.0 - self.y * jw / (jw + rate)

    def apply(self, terms, params, pre, jw) -> None:
        terms.za_factor = terms.za_factor * pre


class TimeDelay(Effect):
    """A pure time delay between the measured elevator and the response."""

    name = "time-delay"
    description = "pure time delay between the measured elevator and the aircraft response"
    parameters_nondim = ("time_delay",)
    units = {"time_delay": "s"}
    first_order_twins = ("actuator-lag",)
    default_priors = {"time_delay": {"distribution": "Uniform", "minimum": -0.1,
                                     "maximum": 0.3, "unit": "s", "latex": r"$\tau$"}}

    def prepare(self, omega: np.ndarray) -> Any:
        return -1j * np.asarray(omega, dtype=float)

    def apply(self, terms, params, pre, jw) -> None:
        (tau,) = params
        terms.u_gain = terms.u_gain * np.exp(tau * pre)


class ActuatorLag(Effect):
    """First-order lag between the measured command and the surface."""

    name = "actuator-lag"
    description = "first-order lag 1/(1 + T s) between the measured elevator and the surface"
    parameters_nondim = ("actuator_time_constant",)
    units = {"actuator_time_constant": "s"}
    first_order_twins = ("time-delay",)
    default_priors = {"actuator_time_constant": {"distribution": "Uniform", "minimum": 0.0,
                                                 "maximum": 0.5, "unit": "s",
                                                 "latex": r"$T_{act}$"}}

    def apply(self, terms, params, pre, jw) -> None:
        (tc,) = params
        terms.u_gain = terms.u_gain / (1.0 + tc * jw)


class AlphaVaneOffset(Effect):
    """Angle-of-attack vane ahead of the CG: alpha_measured = alpha - x q / U."""

    name = "alpha-vane-offset"
    description = "alpha vane a distance x ahead of the CG: alpha_measured = alpha - x q / U"
    parameters_nondim = ("vane_offset",)
    units = {"vane_offset": "m"}
    default_priors = {"vane_offset": {"distribution": "Uniform", "minimum": -20.0,
                                      "maximum": 20.0, "unit": "m", "latex": r"$x_\alpha$"}}
    needs_outputs = frozenset({"alpha", "q"})
    equivalent_to = ("accelerometer-offset",)
    state_space_ok = True

    def apply(self, terms, params, pre, jw) -> None:
        (x,) = params
        terms.alpha_q = terms.alpha_q - x / self.context.flight.airspeed

    def state_space_terms(self, values: dict[str, float]) -> dict[str, float]:
        return {"alpha_q": -values["vane_offset"] / self.context.flight.airspeed}


class AccelerometerOffset(Effect):
    """Accelerometer ahead of the CG: az_measured = az - x q_dot."""

    name = "accelerometer-offset"
    description = "accelerometer a distance x ahead of the CG: az_measured = az - x q_dot"
    parameters_nondim = ("accelerometer_offset",)
    units = {"accelerometer_offset": "m"}
    default_priors = {"accelerometer_offset": {"distribution": "Uniform", "minimum": -20.0,
                                               "maximum": 20.0, "unit": "m",
                                               "latex": r"$x_a$"}}
    needs_outputs = frozenset({"az"})
    equivalent_to = ("alpha-vane-offset",)
    state_space_ok = True

    def apply(self, terms, params, pre, jw) -> None:
        (x,) = params
        terms.az_qdot = terms.az_qdot - x

    def state_space_terms(self, values: dict[str, float]) -> dict[str, float]:
        return {"az_qdot": -values["accelerometer_offset"]}


EFFECTS: dict[str, type[Effect]] = {}
"""Registry of effects by command-line name, filled by :func:`register_effect`."""


def register_effect(cls: type[Effect]) -> type[Effect]:
    """Add an effect class to :data:`EFFECTS` (usable as a class decorator).

    Parameters
    ----------
    cls : type
        A subclass of :class:`Effect` with a non-empty, new :attr:`Effect.name`.

    Returns
    -------
    type
        ``cls`` itself.

    Raises
    ------
    ModelError
        If ``cls`` is not an effect class, has no name, or its name is taken.
    """
    if not (isinstance(cls, type) and issubclass(cls, Effect)):
        raise ModelError(f"register_effect: {cls!r} is not a subclass of Effect")
    if not cls.name:
        raise ModelError(f"register_effect: {cls.__name__} has no name")
    if cls.name in EFFECTS:
        raise ModelError(f"register_effect: an effect named {cls.name!r} is already "
                         f"registered ({EFFECTS[cls.name].__name__})")
    EFFECTS[cls.name] = cls
    return cls


for _cls in (UnsteadyDownwash, UnsteadyDownwashFree, DownwashLag, AlphaDot, IndicialLift,
             TimeDelay, ActuatorLag, AlphaVaneOffset, AccelerometerOffset):
    register_effect(_cls)
del _cls


def _prior_spread(name: str) -> tuple[str, float] | None:
    """The spread of a parameter's default prior: ``("sigma", s)`` or ``("width", w)``.

    From the first prior of ``name`` in registry order that has a ``sigma`` or
    a ``minimum`` and ``maximum`` (``w = max - min``); None if there is none.
    """
    for cls in EFFECTS.values():
        prior = cls.default_priors.get(name)
        if prior is None:
            continue
        if "sigma" in prior:
            return "sigma", float(prior["sigma"])
        if "minimum" in prior and "maximum" in prior:
            return "width", float(prior["maximum"]) - float(prior["minimum"])
    return None


def prior_scale(name: str) -> float | None:
    """Standard deviation of a parameter's default prior (its plausible spread).

    ``sigma`` of the prior, or ``(max - min) / sqrt(12)`` for a Uniform; None
    when no effect declares a prior for ``name``.
    """
    spread = _prior_spread(name)
    if spread is None:
        return None
    kind, value = spread
    return value if kind == "sigma" else value / math.sqrt(12.0)


def typical_scale(name: str) -> float:
    """A parameter's typical magnitude (for finite-difference steps).

    ``0.1 * sigma`` of its default prior, or ``0.05 * (max - min)``; else 1e-2.
    """
    spread = _prior_spread(name)
    if spread is None:
        return 1e-2
    kind, value = spread
    return 0.1 * value if kind == "sigma" else 0.05 * value


def physical_range(name: str) -> tuple[float, float] | None:
    """(minimum, maximum) of a parameter's Uniform default prior, or None."""
    for cls in EFFECTS.values():
        prior = cls.default_priors.get(name)
        if prior and prior.get("distribution") == "Uniform":
            return float(prior["minimum"]), float(prior["maximum"])
    return None


def exclusion(effect: str, present: Sequence[str]) -> tuple[str, str] | None:
    """Why ``effect`` may not join the effects ``present``, from the declarations.

    Parameters
    ----------
    effect : str
        A registered effect name.
    present : sequence of str
        Effects already in the model.

    Returns
    -------
    (str, str) or None
        The first ``(kind, partner)`` with ``partner`` in ``present``, kind
        ``"excludes"`` (:attr:`Effect.excludes`), ``"twin"``
        (:attr:`Effect.first_order_twins`) or ``"equivalent"``
        (:attr:`Effect.equivalent_to`: the caller checks the condition); None if
        there is none.
    """
    cls = effect_class(effect)
    for kind, partners in (("excludes", cls.excludes), ("twin", cls.first_order_twins),
                           ("equivalent", cls.equivalent_to)):
        for partner in partners:
            if partner in present:
                return kind, partner
    return None


def exclusion_reason(effect: str, partner: str) -> str:
    """The reason two effects that exclude each other are refused together."""
    return f"{effect} and {partner} are two models of the same physics; use one"


def effect_class(name: str) -> type[Effect]:
    """The registered effect class of a name."""
    try:
        return EFFECTS[name]
    except KeyError:
        raise ModelError(f"unknown effect {name!r} (known: {', '.join(EFFECTS)})") from None


def make_effect(name: str, context, **options: Any) -> Effect:
    """Instantiate an effect by name for a model context."""
    return effect_class(name)(context, **options)


def describe_effects() -> dict[str, dict[str, Any]]:
    """Name -> description, parameters (non-dimensional), units and needed outputs."""
    return {name: {"description": cls.description,
                   "parameters": list(cls.parameters_nondim),
                   "units": dict(cls.units),
                   "needs_outputs": sorted(cls.needs_outputs)}
            for name, cls in EFFECTS.items()}
