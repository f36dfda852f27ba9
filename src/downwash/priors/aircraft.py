r"""A prior for one aircraft, centred where its geometry and mass say.

``downwash prior --aircraft A`` writes it (:func:`aircraft_prior_text`). Each
derivative's centre comes from a textbook method applied to the aircraft file,
and its width is the spread of that derivative over what the file does not
pin down (propagated by a seeded Monte Carlo over the inputs below), so a wide
prior says "little is known" and a narrow one "the geometry fixes it".

Methods (each written beside its parameter in the prior file)
-------------------------------------------------------------
* **Lift slopes.** Wing: the DATCOM form of Helmbold's formula
  (:func:`~downwash.priors.geometry.datcom_lift_slope`) with the wing's aspect
  ratio, the Mach number of the flight condition (ISA speed of sound at its
  density) and a section lift slope of 0.95 x 2 pi; +-15 % for the fuselage,
  nacelles, propeller slipstream and section. Tail: the same formula with the tail's aspect ratio
  ``A_t = S_t / c_t^2`` (a straight tail of the given area and chord), +-10 %,
  times a tail efficiency (dynamic-pressure ratio) of 0.95 +- 0.05.
* **Downwash gradient** (de/da)_ss: the vortex system of
  :mod:`downwash.models.vortex_system` (the constants the downwash effects
  use), its spread over the three wake models and the tail height's
  tolerance, scaled with the wing's lift slope.
* **Tail volume** ``V_H = l S_t / (c S)`` with the tail arm l from the wing's
  to the tail's quarter chord; the moment arm about the CG is
  ``l + (0.25 - h) c``, the CG at ``h = 0.25 +- 0.10`` chords (an aircraft
  file gives no CG).
* **Derivatives** (per rad; rates per ``q c / 2U``), with
  ``a_tS = eta a_t S_t / S`` the tail's lift slope per wing area:
  ``CL_alpha = a_w + a_tS (1 - de/da)``; ``CL_q = 2 a_tS l/c``;
  ``Cm_q = -2 K a_tS (l_cg/c)^2`` with ``K = 1.1 +- 0.1`` for the wing and
  fuselage; ``Cm_alpha = -CL_alpha (h_n - h)`` with the neutral point
  ``h_n = 0.25 + a_tS (l/c) (1 - de/da) / CL_alpha``; ``CL_delta_e = a_tS tau``
  and ``Cm_delta_e = -a_tS tau l_cg/c`` with the elevator effectiveness
  ``tau = 0.6 +- 0.2`` (0.3 to 0.7 for a hinged elevator of 15 to 50 % of the
  tail chord, 1 for an all-moving tail: the file does not say which);
  ``downwash_product = a_tS (de/da)_ss`` (at least 0: a physical bound). A
  model without a downwash or alpha-dot effect (the quasi-steady base) fits
  the downwash lag into its rate derivatives, so its ``CL_q`` and ``Cm_q``
  also hold ``CL_alpha_dot = 2 a_tS (l/c) de/da`` and
  ``Cm_alpha_dot = -2 a_tS (l_cg/c)^2 de/da`` (Etkin & Reid, Dynamics of
  Flight, 3rd ed., sections 5.9-5.11; Nelson, Flight Stability and
  Automatic Control, 2nd ed., chapter 3).
* **What the file lacks.** Without a tail area, a typical tail volume
  ``V_H = 0.7 +- 0.2`` (Raymer, Aircraft Design, table 6.4) and without a
  tail chord a tail aspect ratio of 4.0 +- 0.8; without a tail arm, 0.45 +-
  0.05 of the aircraft's length. Without a mass or inertia (a dimensional
  model that cannot be converted) or a span, the derivative keeps the broad
  default prior, and the file says so.

Effect parameters other than the downwash product (time delay, sensor
positions, speed derivatives, ...) keep their effects' default priors.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from downwash.aircraft import TAIL_ARM_OF_LENGTH, Aircraft, FlightCondition
from downwash.models import ShortPeriodModel, parameter_latex, parameter_unit
from downwash.models.effects import EFFECTS
from downwash.models.forms import DIMENSIONAL_OF, derivative_kinds
from downwash.models.terms import Context
from downwash.models.vortex_system import WAKES, WingTail, steady_downwash_gradient
from downwash.priors.defaults import sampled_parameters, toml_value
from downwash.priors.geometry import datcom_lift_slope, helmbold_lift_slope, isa_speed_of_sound

__all__ = ["AircraftEstimates", "Estimate", "LAG_EFFECTS", "aircraft_estimates",
           "aircraft_prior_text", "aircraft_values"]

KAPPA = 0.95
"""Section lift slope over 2 pi, of the wing and the tail (DATCOM's kappa)."""

LAG_EFFECTS = ("unsteady-downwash", "unsteady-downwash-free", "downwash-lag", "alpha-dot")
"""Effects that model the downwash lag themselves: with none of them, the rate
derivatives of a model absorb it (CL_q + CL_alpha_dot, Cm_q + Cm_alpha_dot)."""

N_DRAWS = 4000
"""Monte Carlo draws of the inputs the widths are propagated from."""

# the inputs an aircraft file does not give: (mean, standard deviation), each a
# textbook value (the module's notes say which)
_WING_FACTOR = (1.0, 0.15)
_TAIL_FACTOR = (1.0, 0.10)
_TAIL_EFFICIENCY = (0.95, 0.05)
_CG_CHORDS = (0.25, 0.10)
_ELEVATOR_TAU = (0.6, 0.2)
_WING_FUSELAGE_DAMPING = (1.1, 0.1)
_TAIL_VOLUME = (0.7, 0.2)
_TAIL_ASPECT = (4.0, 0.8)
_DEFAULT_FLIGHT = FlightCondition(airspeed=50.0, density=1.225)
_WIDTH = 88  # characters of a comment line of the written prior file


@dataclass(frozen=True)
class Estimate:
    """A derivative's centre and width from the aircraft, and how they come about.

    Parameters
    ----------
    mu, sigma : float
        Mean and standard deviation over the Monte Carlo draws [per rad, or the
        parameter's unit].
    method : str
        The formula and its inputs, for the prior file's comment.
    minimum : float
        Lower physical bound (``-inf`` where there is none).
    """

    mu: float
    sigma: float
    method: str
    minimum: float = -math.inf


@dataclass(frozen=True)
class AircraftEstimates:
    """The non-dimensional derivatives an aircraft's geometry and mass give.

    Parameters
    ----------
    values : dict
        Parameter -> :class:`Estimate`.
    inputs : list of str
        One line per input (lift slopes, tail volume, downwash gradient, what
        was assumed), for the prior file's header.
    lacking : dict
        Parameter -> why it has no estimate.
    """

    values: dict[str, Estimate]
    inputs: list[str]
    lacking: dict[str, str]


def _normal(rng: np.random.Generator, pair: tuple[float, float], n: int,
            low: float = -math.inf) -> np.ndarray:
    return np.maximum(pair[0] + pair[1] * rng.standard_normal(n), low)


def _tail_arm(aircraft: Aircraft, rng, n: int, inputs: list[str]) -> np.ndarray | None:
    """Draws of the tail arm [m]: the file's (with its tolerance), else from the length."""
    if aircraft.tail_arm is not None:
        tol = aircraft.tail_arm_tolerance
        tol = 0.05 * aircraft.tail_arm if tol is None else tol
        inputs.append(f"tail arm l = {aircraft.tail_arm:.4g} +- {tol:.2g} m (the file's)")
        return _normal(rng, (aircraft.tail_arm, tol), n, aircraft.wing_chord * 1.05)
    if aircraft.length is None:
        return None
    mean, sd = (f * aircraft.length for f in TAIL_ARM_OF_LENGTH)
    inputs.append(f"tail arm l = {mean:.3g} +- {sd:.2g} m: {TAIL_ARM_OF_LENGTH[0]:g} of the "
                  f"length {aircraft.length:g} m (the file gives no tail_arm)")
    return _normal(rng, (mean, sd), n, aircraft.wing_chord * 1.05)


def _tail(aircraft: Aircraft, arm: np.ndarray, mach: float, rng, n: int,
          inputs: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Draws of the tail's area ratio S_t/S and its lift slope per own area a_t [1/rad]."""
    s, c = aircraft.wing_area, aircraft.wing_chord
    if aircraft.tail_area is not None:
        ratio = np.full(n, aircraft.tail_area / s)
        inputs.append(f"tail area ratio S_t/S = {aircraft.tail_area / s:.4g} (tail_area)")
    else:
        volume = _normal(rng, _TAIL_VOLUME, n, 0.2)
        ratio = volume * c / arm
        inputs.append(f"tail volume V_H = {_TAIL_VOLUME[0]:g} +- {_TAIL_VOLUME[1]:g}, typical "
                      "(the file gives no tail_area)")
    if aircraft.tail_area is not None and aircraft.tail_chord is not None:
        aspect = np.full(n, aircraft.tail_area / aircraft.tail_chord**2)
        inputs.append(f"tail aspect ratio A_t = S_t/c_t^2 = {aspect[0]:.3g} (tail_area, "
                      "tail_chord)")
    else:
        aspect = _normal(rng, _TAIL_ASPECT, n, 1.0)
        inputs.append(f"tail aspect ratio A_t = {_TAIL_ASPECT[0]:g} +- {_TAIL_ASPECT[1]:g}, "
                      "typical (the file gives no tail area and chord)")
    slope0 = datcom_lift_slope(float(np.median(aspect)), mach=mach, kappa=KAPPA)
    nodes = np.linspace(float(aspect.min()), float(aspect.max()) + 1e-9, 41)
    slope = np.interp(aspect, nodes, [datcom_lift_slope(a, mach=mach, kappa=KAPPA)
                                      for a in nodes])
    inputs.append(f"tail lift slope a_t = {slope0:.3g} /rad (DATCOM/Helmbold) +- "
                  f"{100 * _TAIL_FACTOR[1]:.0f} %, tail efficiency {_TAIL_EFFICIENCY[0]:g} +- "
                  f"{_TAIL_EFFICIENCY[1]:g}")
    return ratio, slope * _normal(rng, _TAIL_FACTOR, n, 0.3) * _normal(rng, _TAIL_EFFICIENCY,
                                                                       n, 0.5)


def _downwash_gradient(aircraft: Aircraft, arm: np.ndarray, wing_slope: np.ndarray,
                       rng, n: int, inputs: list[str]) -> np.ndarray:
    """Draws of (de/da)_ss: the vortex system over the wakes and the tail height."""
    span = aircraft.span
    helmbold = helmbold_lift_slope(aircraft.aspect_ratio)
    h0 = aircraft.tail_height or 0.0
    tol = aircraft.tail_height_tolerance
    tol = 0.5 if tol is None else tol
    heights = h0 + tol * np.linspace(-2.5, 2.5, 5)
    l0 = float(np.median(arm))
    grid = np.array([[steady_downwash_gradient(WingTail(
        wing_span=span, wing_area=aircraft.wing_area, wing_chord=aircraft.wing_chord,
        tail_arm=l0, tail_height=float(h), wake=w)) for h in heights] for w in WAKES])
    wake = rng.integers(0, len(WAKES), n)
    height = h0 + tol * rng.standard_normal(n)
    at = np.choose(wake, [np.interp(height, heights, row) for row in grid])
    rolled = float(np.interp(h0, heights, grid[0]))
    inputs.append(f"(de/da)_ss = {rolled:.3g} (vortex system, rolled-up wake, tail "
                  f"{h0:g} +- {tol:g} m above the wing's vortex plane); {grid.min():.3g} to "
                  f"{grid.max():.3g} over the wakes ({', '.join(WAKES)}) and heights")
    return at * wing_slope / helmbold  # the downwash scales with the wing's circulation


def aircraft_estimates(aircraft: Aircraft, flight: FlightCondition | None = None, *,
                       lag_modelled: bool = True, n_draws: int = N_DRAWS,
                       seed: int = 0) -> AircraftEstimates:
    """The non-dimensional derivatives the aircraft's geometry gives, with their spread.

    Parameters
    ----------
    aircraft : Aircraft
        Needs the wing span or aspect ratio (else nothing is estimated).
    flight : FlightCondition, optional
        For the Mach number (default 50 m/s at sea level).
    lag_modelled : bool
        Whether the model has a downwash-lag effect (:data:`LAG_EFFECTS`);
        without one, CL_q and Cm_q hold the alpha-dot derivatives too.
    n_draws : int
        Monte Carlo draws.
    seed : int
        Seed of the draws (the same seed, the same prior).

    Returns
    -------
    AircraftEstimates
    """
    flight = flight or _DEFAULT_FLIGHT
    if aircraft.aspect_ratio is None:
        why = "the aircraft file gives no wing_span or wing_aspect_ratio"
        return AircraftEstimates({}, [], dict.fromkeys(_ALL, why))
    rng = np.random.default_rng(seed)
    n = int(n_draws)
    mach = min(flight.airspeed / isa_speed_of_sound(flight.density), 0.95)
    a_w0 = datcom_lift_slope(aircraft.aspect_ratio, mach=mach, kappa=KAPPA)
    inputs = [f"wing lift slope a_w = {a_w0:.3g} /rad: DATCOM/Helmbold, A = "
              f"{aircraft.aspect_ratio:.3g}, Mach {mach:.2f}, kappa {KAPPA:g}; +- "
              f"{100 * _WING_FACTOR[1]:.0f} %"]
    a_w = a_w0 * _normal(rng, _WING_FACTOR, n, 0.3)
    arm = _tail_arm(aircraft, rng, n, inputs)
    if arm is None:
        why = "the aircraft file gives no tail_arm and no length"
        est = {"CL_alpha": Estimate(float(np.mean(a_w)), float(np.std(a_w)) * 1.5,
                                    "the wing alone (DATCOM/Helmbold), widened: no tail data")}
        return AircraftEstimates(est, inputs, {k: why for k in _ALL if k != "CL_alpha"})
    ratio, a_t = _tail(aircraft, arm, mach, rng, n, inputs)
    if aircraft.span is not None and aircraft.tail_arm is not None:
        deda = _downwash_gradient(aircraft, arm, a_w, rng, n, inputs)
    else:  # far-field lifting-line downwash, 2 a_w / (pi A), +-30 %
        deda = 2.0 * a_w / (math.pi * aircraft.aspect_ratio) * _normal(rng, (1.0, 0.3), n, 0.1)
        inputs.append("(de/da)_ss = 2 a_w / (pi A) +- 30 % (far-field lifting line: no tail "
                      "arm for the vortex system)")
    h = _normal(rng, _CG_CHORDS, n)
    tau = np.clip(_normal(rng, _ELEVATOR_TAU, n), 0.15, 1.0)
    k_damp = _normal(rng, _WING_FUSELAGE_DAMPING, n, 0.8)
    inputs.append(f"not in the file: CG at {_CG_CHORDS[0]:g} +- {_CG_CHORDS[1]:g} chords, "
                  f"elevator effectiveness tau = {_ELEVATOR_TAU[0]:g} +- {_ELEVATOR_TAU[1]:g}, "
                  f"wing-fuselage share of the pitch damping K = {_WING_FUSELAGE_DAMPING[0]:g} "
                  f"+- {_WING_FUSELAGE_DAMPING[1]:g}")
    c = aircraft.wing_chord
    lc = arm / c
    lcg = lc + (0.25 - h)
    a_ts = a_t * ratio
    draws = {
        "CL_alpha": a_w + a_ts * (1.0 - deda),
        "CL_alpha_dot": 2.0 * a_ts * lc * deda,
        "Cm_alpha_dot": -2.0 * a_ts * lcg**2 * deda,
        "CL_delta_e": a_ts * tau,
        "Cm_delta_e": -a_ts * tau * lcg,
        "downwash_product": a_ts * deda,
    }
    neutral = 0.25 + a_ts * lc * (1.0 - deda) / draws["CL_alpha"]
    draws["Cm_alpha"] = -draws["CL_alpha"] * (neutral - h)
    draws["CL_q"] = 2.0 * a_ts * lc + (0.0 if lag_modelled else draws["CL_alpha_dot"])
    draws["Cm_q"] = -2.0 * k_damp * a_ts * lcg**2 + (0.0 if lag_modelled
                                                      else draws["Cm_alpha_dot"])
    lag = "" if lag_modelled else " + CL_alpha_dot (the model has no downwash lag)"
    lag_m = "" if lag_modelled else " + Cm_alpha_dot (the model has no downwash lag)"
    methods = {
        "CL_alpha": "a_w + a_tS (1 - de/da): the wing (DATCOM/Helmbold) and the tail",
        "CL_q": "2 a_tS l/c: the tail's lift due to pitch rate (tail volume)" + lag,
        "CL_delta_e": "a_tS tau: the tail's lift slope times the elevator effectiveness",
        "Cm_alpha": "-CL_alpha (h_n - h): neutral point from the tail volume, CG unknown",
        "Cm_q": "-2 K a_tS (l_cg/c)^2: the tail's pitch damping (tail volume x arm)" + lag_m,
        "Cm_delta_e": "-a_tS tau l_cg/c: elevator lift times its arm about the CG",
        "CL_alpha_dot": "2 a_tS (l/c) de/da: lag of downwash (Etkin & Reid)",
        "Cm_alpha_dot": "-2 a_tS (l_cg/c)^2 de/da: lag of downwash (Etkin & Reid)",
        "downwash_product": "a_tS (de/da)_ss: tail lift slope per wing area (DATCOM/Helmbold "
                            "x efficiency) times the vortex system's downwash gradient",
    }
    values = {name: Estimate(float(np.mean(x)), float(np.std(x)), methods[name],
                             0.0 if name == "downwash_product" else -math.inf)
              for name, x in draws.items()}
    return AircraftEstimates(values, inputs, {})


_ALL = ("CL_alpha", "CL_q", "CL_delta_e", "Cm_alpha", "Cm_q", "Cm_delta_e", "CL_alpha_dot",
        "Cm_alpha_dot", "downwash_product")


def _dimensional(model: ShortPeriodModel, estimates: Mapping[str, Estimate]
                 ) -> tuple[dict[str, Estimate], dict[str, str]]:
    """The estimates of a dimensional model's parameters (linear in the flight condition)."""
    context = Context(model.aircraft, model.flight, True)
    kinds = derivative_kinds()
    out, lacking = {}, {}
    for nd, est in estimates.items():
        dim = DIMENSIONAL_OF.get(nd, nd)
        if nd not in kinds:  # not a derivative (the downwash product): the same in both forms
            out[dim] = est
            continue
        try:
            f = context.factor(kinds[nd])
        except Exception as exc:  # the mass or inertia is unknown
            lacking[dim] = str(exc)
            continue
        out[dim] = Estimate(f * est.mu, abs(f) * est.sigma,
                            f"{est.method}; times {f:.4g} (dimensional at the flight condition)",
                            est.minimum)
    return out, lacking


def aircraft_prior_text(model: ShortPeriodModel, *, source: str | None = None,
                        derivative_sd: float = 100.0) -> str:
    """The prior file (TOML text) of a model, centred on its aircraft's geometry and mass.

    Base derivatives and the downwash product (and alpha-dot derivatives) get
    the centre and width of :func:`aircraft_estimates` (Normal; the product
    TruncatedNormal at 0); every other parameter its effect's default prior,
    and a derivative the aircraft file cannot give ``Normal(0, derivative_sd)``.
    Comments say which method gives each, and the aircraft's published
    reference value beside it where its file has one.

    Parameters
    ----------
    model : ShortPeriodModel
        The model (its aircraft and flight condition).
    source : str, optional
        How the aircraft was named (``totter``, a file), for the header.
    derivative_sd : float
        Width of the fallback Normal priors.

    Returns
    -------
    str
    """
    lag = any(e in model.effect_names for e in LAG_EFFECTS)
    found = aircraft_estimates(model.aircraft, model.flight, lag_modelled=lag)
    values, lacking = dict(found.values), dict(found.lacking)
    if model.dimensional:
        values, more = _dimensional(model, values)
        lacking.update({DIMENSIONAL_OF.get(k, k): v for k, v in lacking.items()} | more)
    reference = model.aircraft.reference
    effect_priors = {}
    for name in model.effect_names:
        effect_priors.update(EFFECTS[name].default_priors)
    lines = _header(model, source, found.inputs, reference)
    for p in sampled_parameters(model):
        lines.extend(_parameter_lines(p, values.get(p), lacking.get(p), effect_priors,
                                      reference, derivative_sd))
    return "\n".join(lines)


def _reference_in_model(model: ShortPeriodModel) -> dict[str, float]:
    """The aircraft's published values, as the model's parameters (converted where needed)."""
    reference = model.aircraft.reference
    if reference is None:
        return {}
    nondim_of = {dim: nd for nd, dim in DIMENSIONAL_OF.items()}
    kinds = derivative_kinds()
    context = Context(model.aircraft, model.flight, True)
    out = {}
    for name, (value, _) in reference.values.items():
        if name in model.parameter_names:
            out[name] = value
            continue
        # the other form: Z_alpha <-> CL_alpha, by the factor at the flight condition
        other = nondim_of.get(name) if reference.dimensional else DIMENSIONAL_OF.get(name)
        if other is None or other not in model.parameter_names:
            continue
        nd = other if reference.dimensional else name
        try:
            f = context.factor(kinds[nd])
        except Exception:  # no mass or inertia: the form cannot be changed
            continue
        out[other] = value / f if reference.dimensional else value * f
    return out


def aircraft_values(model: ShortPeriodModel) -> dict[str, tuple[float, str]]:
    """The values of a model's parameters the aircraft gives, and where each comes from.

    The aircraft file's published reference (``[reference]``, converted to the
    model's form at its flight condition where needed) first; then the centre
    of the aircraft's prior (:func:`aircraft_estimates`) for the derivatives
    and the downwash product it lacks. Parameters neither gives (effect
    parameters such as a time delay) are not in the result.

    Parameters
    ----------
    model : ShortPeriodModel
        The model (its aircraft and flight condition).

    Returns
    -------
    dict
        ``name -> (value, source)``, source ``"reference"`` or ``"geometry"``.
    """
    out = {k: (v, "reference") for k, v in _reference_in_model(model).items()}
    missing = [p for p in model.parameter_names if p not in out]
    if not missing:
        return out
    lag = any(e in model.effect_names for e in LAG_EFFECTS)
    values = aircraft_estimates(model.aircraft, model.flight, lag_modelled=lag).values
    if model.dimensional:
        values, _ = _dimensional(model, values)
    out.update({p: (values[p].mu, "geometry") for p in missing if p in values})
    return out


def _header(model: ShortPeriodModel, source: str | None, inputs: list[str], reference
            ) -> list[str]:
    name = model.aircraft.name
    lines = [f"# Prior for {name}" + (f" ({source})" if source else "")
             + f", model {model.name}, written by downwash prior.",
             "# Centred where the aircraft's geometry and mass say (downwash.priors.aircraft);",
             "# each width is the spread of the derivative over what the aircraft file does not",
             "# pin down (Monte Carlo over the inputs below). Units: SI; derivatives per rad,",
             "# rates per q c/2U. Inputs:"]
    for line in inputs:
        lines += textwrap.wrap(line, width=_WIDTH, initial_indent="#   ",
                               subsequent_indent="#     ")
    if reference is not None:
        lines += textwrap.wrap("The published reference values beside the parameters are for "
                               f"comparison only (never used here): {reference.source}.",
                               width=_WIDTH, initial_indent="# ", subsequent_indent="# ")
    lines += ["", f"model = {toml_value(model.name)}",
              "description = " + toml_value(f"{name}: centred on its geometry and mass "
                                            "(downwash prior --aircraft)"), ""]
    return lines


def _reference_note(name: str, reference) -> str | None:
    if reference is None or name not in reference.values:
        return None
    value, se = reference.values[name]
    spread = "" if not math.isfinite(se) else f" +- {se:.2g}"
    return f"published: {value:.4g}{spread} ({reference.model})"


def _parameter_lines(p: str, est: Estimate | None, why: str | None, effect_priors: Mapping,
                     reference, derivative_sd: float) -> list[str]:
    """A parameter's comment and table."""
    comment = []
    if est is not None:
        comment.append(f"# {p} = {est.method}: {est.mu:.4g} +- {est.sigma:.2g}")
        table = {"distribution": "Normal", "mu": est.mu, "sigma": est.sigma}
        if math.isfinite(est.minimum):
            comment.append(f"#   at least {est.minimum:g}: a physical bound (TruncatedNormal)")
            table = {"distribution": "TruncatedNormal", "mu": est.mu, "sigma": est.sigma,
                     "minimum": est.minimum, "maximum": math.inf}
    elif p in effect_priors:
        comment.append(f"# {p}: the effect's default prior (geometry does not give it)")
        table = dict(effect_priors[p])
    else:
        comment.append(f"# {p}: Normal(0, {derivative_sd:g}), broad: "
                       + (why or "the aircraft file does not give it"))
        table = {"distribution": "Normal", "mu": 0.0, "sigma": float(derivative_sd)}
    note = _reference_note(p, reference)
    if note:
        comment.append(f"#   {note}")
    wrapped = [w for c in comment
               for w in textwrap.wrap(c, width=_WIDTH, subsequent_indent="#   ")]
    lines = [*wrapped, f"[parameters.{p}]"]
    lines += [f"{key} = {_value(value)}" for key, value in table.items()]
    if parameter_unit(p) and "unit" not in table:
        lines.append(f"unit = {toml_value(parameter_unit(p))}")
    if "latex" not in table:
        lines.append(f"latex = {toml_value(parameter_latex(p))}")
    lines.append("")
    return lines


def _value(value) -> str:
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if isinstance(value, float):
        return repr(float(f"{value:.6g}"))
    return toml_value(value)

