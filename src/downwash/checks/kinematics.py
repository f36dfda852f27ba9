r"""Data compatibility from kinematics alone: scale factors, biases and skews relative to q.

Flight-test practice checks a record before any aerodynamic fit by flight-path
reconstruction (Jategaonkar, *Flight Vehicle System Identification*, ch. 10;
SIDPAC's ``compat``): the measured rates and accelerations, integrated through
the kinematic equations, must reproduce the measured angles. Here the
short-period (longitudinal, small-perturbation) relations are used, in the
frequency domain on the record's independent frequencies (where constant
biases and trims drop out), with pitch rate ``q`` the reference:

.. math::

    \dot\theta = q, \qquad
    U\,(\dot\alpha - q) = a_{z,cg} + g\cos\theta, \qquad
    \alpha_{vane} = \alpha - x_v\,q/U, \qquad
    a_{z,cg} = a_{z,acc} + x_a\,\dot q,

with ``az`` the body-axis normal specific force, positive down (about ``-g``
in level flight), ``U`` the airspeed (the airspeed channel's mean, else the
record's flight condition), ``x_v`` and ``x_a`` the vane's and the
accelerometer's distances ahead of the CG. Each measured channel ``c`` is
``c_m(t) = k_c\,c(t - \tau_c) + b_c``: scale ``k_c``, skew ``\tau_c``
(positive: recorded late) and bias ``b_c``, relative to ``q`` (``k_q = 1``,
``\tau_q = 0``). On the Fourier coefficients at the independent frequencies
``\omega_k = 2\pi k/T`` of the band the elevator excites, the relations are
fitted in equation-error form,

.. math::

    \frac{j\omega e^{j\omega\tau_\theta}\Theta_m}{k_\theta} - c_\theta
        - j\omega e_\theta = Q_m, \qquad
    \frac{j\omega e^{j\omega\tau_\alpha} A_m}{k_\alpha}
        - \frac{e^{j\omega\tau_z} A_{z,m}}{k_z U} - c_\alpha - j\omega e_\alpha
        = Q_m\Big(1 - \frac{j\omega d}{U}\Big) - \frac{g\sin\theta_0}{U}\,\Theta,

``d = x_v - x_a`` (the kinematics see the vane's position relative to the
accelerometer only), ``c`` the real end terms ``x(T) - x(0)`` and ``e`` the
real edge terms of a skew (a skewed channel starts and ends at other samples
of its signal). Every transform in them is measured, so the fit is the
errors-in-variables maximum likelihood: minimise ``sum |error|^2 / v`` with
``v`` the error's variance from each sensor's noise (which depends on the
scales; the noise of each channel from its median absolute second
difference) plus the residual's excess over it as a smooth function of
frequency (model error, turbulence), updated between passes
(:func:`_fit`); standard errors from Gauss-Newton with the residual's own
variance. Weak Normal(0, 50 ms) priors keep skews from wandering
(:data:`SKEW_PRIOR_S`). The biases come from the time domain afterwards
(:func:`_biases`).

On 20 simulated 3-2-1-1 records (seed aircraft, realistic noise, alpha 20 ms
late) the estimates scatter about the truth as their standard errors say (RMS
of (estimate - truth)/se 0.8 to 1.0 for alpha's scale and skew, az's scale and
skew, theta's; q and az biases 0.95 and 0.23, the az bias's error
conservative): ``benchmarks/kinematic_check.py``.

What the relations cannot see, and the report says so: the absolute bias of
alpha and theta (they need the flight-path angle: altitude or vertical
speed), the bias of q without theta (it is then confounded with az's), and
the skew of the elevator (no kinematic relation ties it to q; its timing is
the aerodynamic model's). The vane position ``d`` is taken from the aircraft
file where it gives one (its tolerance a Gaussian prior), else the vane is
assumed at the accelerometer: a vane ahead of it then reads as alpha recorded
``d/U`` late. A simulated record (one with a truth) carries the sensor
positions it was simulated with (:func:`downwash.simulation.simulate`: the
``alpha-vane-offset`` and ``accelerometer-offset`` truths, else the CG); one
without them is taken to measure at the CG.
Turbulence puts the gust angle into the measured alpha (the vane sees the air,
the integration the inertial motion): a coloured residual that the weights and
the standard errors include, and in moderate turbulence a relation that no
longer closes (:mod:`downwash.checks.compatibility` says so).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from downwash.aircraft import STANDARD_GRAVITY, Aircraft
from downwash.records.record import Record
from downwash.spectra.fourier import finite_fourier_transform, independent_frequencies
from downwash.spectra.spectrum import suggest_band

__all__ = ["CHECKED_CHANNELS", "ChannelEstimate", "KinematicCheck", "kinematic_check"]

CHECKED_CHANNELS = ("q", "alpha", "az", "theta")
"""Channels the kinematic check estimates, in report order (q is the reference)."""

NOISE_DEGREE = 2
"""Degree of the polynomial in log frequency of the residual's log power (the weights)."""

PASSES = 3
"""Reweighting passes of the fit."""

SKEW_LIMIT_S = 0.5
"""Largest skew [s] the fit's start searches (a grid first, then least squares)."""

SKEW_PRIOR_S = 0.05
"""Standard deviation [s] of the weak Normal(0, sd) prior on every skew.

A data system skews its channels by a few samples at most; the prior keeps a
poorly determined skew from wandering. The az skew is one: where az follows
alpha (``az ~ U Z_alpha alpha``), delaying az is nearly the same as scaling
alpha (``k_alpha ~ 1/(1 + Z_alpha tau_az)``), and only the elevator's share
of az tells them apart; without the prior, 3-2-1-1 records put the az skew at
+-0.15 s and alpha's scale 0.8 or 1.35 in 4 of 20 cases."""

MIN_FREQUENCIES = 6
"""Fewest independent frequencies the check fits its relations on."""

TRIM_SAMPLES = 5
"""Samples averaged for each channel's trim (as :func:`downwash.spectra.record_spectrum`)."""


@dataclass(frozen=True)
class ChannelEstimate:
    """One channel's scale, bias and skew relative to q, each ``(value, se)``.

    A value the kinematics cannot observe is None (with its se); a value
    fixed by definition (q's scale 1 and skew 0) has se 0.

    Attributes
    ----------
    name : str
        The channel.
    scale : (float, float or None)
        Scale factor relative to q [-].
    bias : (float or None, float or None)
        Bias in the channel's SI unit.
    skew_s : (float, float or None)
        Time skew relative to q [s], positive: recorded late.
    notes : tuple of str
        What the estimate assumes or why a value is missing.
    """

    name: str
    scale: tuple[float, float | None]
    bias: tuple[float | None, float | None]
    skew_s: tuple[float, float | None]
    notes: tuple[str, ...] = ()

    def to_json(self) -> dict:
        """``{"scale": [v, se], "bias": [v, se], "skew_s": [v, se], "notes": [...]}``."""
        return {"scale": list(self.scale), "bias": list(self.bias),
                "skew_s": list(self.skew_s), "notes": list(self.notes)}


@dataclass(frozen=True)
class KinematicCheck:
    """What the kinematic relations say about a record's channels.

    Attributes
    ----------
    record : str
        The record's file (or name).
    channels : dict of str to ChannelEstimate
        q first (the reference), then alpha, az, theta as measured and checkable.
    band_rad_s : (float, float) or None
        The band of the frequency-domain fit; None when nothing could be checked.
    n_frequencies : int
        Independent frequencies in it.
    airspeed : float or None
        The airspeed U of the relations [m/s].
    lever : (float, float) or None
        ``d = x_vane - x_accelerometer`` [m] and its standard error: the
        aircraft's value, estimated within its tolerance (se 0: assumed, not
        estimated); None without the alpha relation.
    relations : tuple of str
        The relations fitted (``"theta"``, ``"alpha"``).
    fit_rms : dict of str to float
        Relative RMS of each relation's residual (residual over data).
    noise_ratio : dict of str to float
        Each relation's residual power over the part the sensors' noise explains
        (about 1 where the sensors' noise is all; turbulence raises it).
    notes : tuple of str
        Assumptions, and why a channel could not be checked.
    """

    record: str
    channels: dict[str, ChannelEstimate]
    band_rad_s: tuple[float, float] | None
    n_frequencies: int
    airspeed: float | None
    lever: tuple[float, float] | None
    relations: tuple[str, ...]
    fit_rms: dict[str, float] = field(default_factory=dict)
    noise_ratio: dict[str, float] = field(default_factory=dict)
    notes: tuple[str, ...] = ()


# ----------------------------------------------------------------- the relations


@dataclass
class _Relation:
    """One relation in equation-error form, ``e = X(nonlinear) @ linear - y(nonlinear)``.

    ``linear`` are real coefficients (inverse scales, an end term), ``nonlinear``
    the skews and the lever. Every transform in it is measured, so each carries
    its sensor's noise: ``variance(linear, nonlinear)`` is the variance of ``e``
    from them, and the fit minimises ``sum |e|^2 / variance`` (maximum
    likelihood with errors in every variable: a plain least-squares fit of the
    angle on the integrated rates shrinks the scales towards zero).
    """

    name: str
    terms: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    variance: Callable[[np.ndarray, np.ndarray], np.ndarray]
    linear: tuple[str, ...]
    nonlinear: tuple[str, ...]
    start: np.ndarray  # the nonlinear parameters' start
    free: np.ndarray  # which nonlinear parameters are free
    priors: tuple[tuple[int, float, float], ...] = ()  # (nonlinear index, mean, sd) each

    @property
    def mask(self) -> np.ndarray:
        return np.concatenate([np.ones(len(self.linear), dtype=bool), self.free])

    def split(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = len(self.linear)
        return p[:n], p[n:]

    def error(self, p: np.ndarray) -> np.ndarray:
        lin, nl = self.split(p)
        x, y = self.terms(nl)
        return x @ lin - y

    def full(self, free_values: np.ndarray, fixed: np.ndarray) -> np.ndarray:
        p = fixed.copy()
        p[self.mask] = free_values
        return p


def _theta_relation(omega, q, theta, noise) -> _Relation:
    """``j w Theta_m e^{j w tau} / k - c - j w e = Q_m``: parameters 1/k, c, e; tau.

    ``c`` is the end term ``theta(T) - theta(0)``; ``e`` the skew's edge term
    (``tau (theta(0) - theta(T))``: a skewed record starts and ends at other samples
    of the signal), both real at the independent frequencies.
    """
    jw = 1j * omega

    def terms(nl):
        return np.column_stack([jw * np.exp(jw * nl[0]) * theta, -np.ones(omega.size), -jw]), q

    def variance(lin, nl):
        return omega**2 * lin[0] ** 2 * noise["theta"] + noise["q"]

    return _Relation("theta", terms, variance, ("g_theta", "c_theta", "edge_theta"),
                     ("tau_theta",),
                     np.array([0.0]), np.array([True]), ((0, 0.0, SKEW_PRIOR_S),))


def _alpha_relation(omega, q, alpha, az, speed, gravity_theta, lever, noise) -> _Relation:
    """``j w A_m e^{j w tau}/k - A_z,m e^{j w tau_z}/(k_z U) - c - j w e = Q_m (1 - j w d/U)``.

    Less the gravity term ``G Theta`` on the right. Parameters 1/k_alpha,
    1/k_az, c, e (end and edge terms, as in :func:`_theta_relation`);
    tau_alpha, tau_az, d.
    """
    jw = 1j * omega
    d0, d_sd = lever

    def terms(nl):
        tau, tau_z, d = nl
        x = np.column_stack([jw * np.exp(jw * tau) * alpha, -az * np.exp(jw * tau_z) / speed,
                             -np.ones(omega.size), -jw])
        return x, q * (1.0 - jw * d / speed) - gravity_theta

    def variance(lin, nl):
        return (omega**2 * lin[0] ** 2 * noise["alpha"] + lin[1] ** 2 * noise["az"] / speed**2
                + noise["q"] * np.abs(1.0 - jw * nl[2] / speed) ** 2)

    priors = ((0, 0.0, SKEW_PRIOR_S), (1, 0.0, SKEW_PRIOR_S))
    if d_sd > 0:
        priors += ((2, d0, d_sd),)
    return _Relation("alpha", terms, variance, ("g_alpha", "g_az", "c_alpha", "edge_alpha"),
                     ("tau_alpha", "tau_az", "lever"), np.array([0.0, 0.0, d0]),
                     np.array([True, True, d_sd > 0]), priors)


def _residual(p_free, relation: _Relation, fixed, extra):
    """The equation error over its standard deviation (real, imaginary), then the priors.

    Its sum of squares, ``sum |e|^2 / v`` with ``v`` depending on the scales,
    is the errors-in-variables cost: the true signals are nuisance parameters
    profiled out (Pintelon and Schoukens, *System Identification: A Frequency
    Domain Approach*). A ``log v`` term, as for errors of known variance, is
    not part of it (with one, simulated records' alpha scales came out 1.43
    instead of 1.00).
    """
    p = relation.full(p_free, fixed)
    lin, nl = relation.split(p)
    r = relation.error(p) / np.sqrt(relation.variance(lin, nl) + extra)
    out = [r.real, r.imag]
    out += [np.array([(nl[index] - mean) / sd]) for index, mean, sd in relation.priors]
    return np.concatenate(out)


def _linear_solution(relation: _Relation, nonlinear: np.ndarray, variance: np.ndarray
                     ) -> tuple[np.ndarray, float]:
    """The linear coefficients at given skews and lever, and the cost ``sum |e|^2/variance``."""
    x, y = relation.terms(nonlinear)
    w = 1.0 / np.sqrt(variance)
    a = x * w[:, None]
    b = y * w
    a_r, b_r = np.vstack([a.real, a.imag]), np.concatenate([b.real, b.imag])
    lin, *_ = np.linalg.lstsq(a_r, b_r, rcond=None)
    return lin, float(np.sum((a_r @ lin - b_r) ** 2))


def _start(relation: _Relation, variance: np.ndarray) -> np.ndarray:
    """A start: a grid over the main skew, the other skews at zero, the linear part solved."""
    best = (math.inf, None)
    for tau in np.arange(-SKEW_LIMIT_S, SKEW_LIMIT_S + 1e-12, 0.005):
        nl = relation.start.copy()
        nl[0] = tau
        lin, cost = _linear_solution(relation, nl, variance)
        if cost < best[0]:
            best = (cost, np.concatenate([lin, nl]))
    return best[1]


def _smooth_power(omega: np.ndarray, power: np.ndarray) -> np.ndarray:
    """A power as a smooth function of frequency: a quadratic in log-log of its mean."""
    x = np.log(omega)
    y = np.log(np.maximum(power, 1e-300))
    coef = np.polyfit(x - x.mean(), y, deg=min(NOISE_DEGREE, max(omega.size - 2, 0)))
    # the log of an exponential variable lies below the log of its mean by Euler's gamma
    return np.exp(np.polyval(coef, x - x.mean()) + np.euler_gamma)


def _fit(relation: _Relation, omega) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Maximum likelihood of the equation error; estimate, covariance, relative rms.

    The error is complex Gaussian with variance ``v = sensors(parameters) +
    E(omega)``: the sensors' noise carried by the relation (it depends on the
    scales: every transform in the relation is measured), plus what they do
    not explain (model error, turbulence), ``E`` the residual's excess power
    as a smooth function of frequency, held fixed in each pass and updated
    between passes. The cost is ``sum |e|^2/v + log v``: without the log term
    a fit could lower its cost by raising the variance through the scales.
    """
    from scipy.optimize import least_squares  # 0.25 s: not on every command's import

    extra = np.zeros(omega.size)
    p = _start(relation, relation.variance(np.ones(len(relation.linear)), relation.start))
    mask = relation.mask
    for _ in range(PASSES):
        sol = least_squares(_residual, p[mask], args=(relation, p, extra), x_scale="jac")
        p = relation.full(sol.x, p)
        sensors = relation.variance(*relation.split(p))
        excess = np.abs(relation.error(p)) ** 2 - sensors
        extra = np.maximum(_smooth_power(omega, np.maximum(excess, 1e-3 * sensors)) - 0.0, 0.0)
        extra = np.where(np.mean(excess) > 0.1 * np.mean(sensors), extra, 0.0)
    sol = least_squares(_residual, p[mask], args=(relation, p, extra), x_scale="jac")
    p = relation.full(sol.x, p)
    n_obs = 2 * omega.size
    jac = sol.jac
    data = sol.fun[:n_obs]
    s2 = float(data @ data) / max(n_obs - int(mask.sum()), 1)  # the residual's own variance
    cov = np.zeros((p.size, p.size))
    cov[np.ix_(mask, mask)] = np.linalg.pinv(jac.T @ jac) * s2
    _, y = relation.terms(relation.split(p)[1])
    error = np.abs(relation.error(p)) ** 2
    rms = float(np.sqrt(np.sum(error) / np.sum(np.abs(y) ** 2)))
    excess = float(np.sum(error) / np.sum(relation.variance(*relation.split(p))))
    return p, cov, rms, excess


def _safe_fit(relation: _Relation, omega, channels, spectra, notes: list[str]):
    """:func:`_fit`, or None (and a note) where the channels carry no signal or it fails."""
    dead = [c for c in channels if not np.any(np.abs(spectra[c]) > 0)]
    if dead:
        notes.append(f"the {relation.name} relation is not fitted (no signal in the band: "
                     f"{', '.join(dead)})")
        return None
    try:
        with np.errstate(all="ignore"):
            return _fit(relation, omega)
    except (np.linalg.LinAlgError, OverflowError, FloatingPointError, ValueError) as exc:
        notes.append(f"the {relation.name} relation could not be fitted ({exc})")
        return None


def _noise_levels(record: Record, channels) -> dict[str, float]:
    """Each channel's white-noise variance of its Fourier coefficients [unit^2 s^2].

    The sample noise ``sigma`` from the median absolute second difference
    (robust to the few steps of a maneuver; a smooth signal's second difference
    is small), at least a quantisation step over sqrt(12); a coefficient then
    has variance ``sigma^2 dt T``.
    """
    out = {}
    for c in channels:
        x = record.channels[c]
        second = np.diff(x, 2)
        sigma = 1.4826 * float(np.median(np.abs(second - np.median(second)))) / math.sqrt(6.0)
        steps = np.abs(np.diff(x))
        steps = steps[steps > 0]
        floor = float(np.min(steps)) / math.sqrt(12.0) if steps.size else 0.0
        sigma = max(sigma, floor, 1e-12 * max(float(np.max(np.abs(x))), 1e-300))
        out[c] = float(np.float64(sigma) ** 2 * record.dt * record.duration)
    return out


# --------------------------------------------------------------------- the check


def _band(record: Record, band: tuple[float, float] | None) -> tuple[float, float]:
    if band is not None:
        return float(band[0]), float(band[1])
    return suggest_band(record)


def _airspeed(record: Record) -> tuple[float | None, str]:
    """The airspeed of the relations [m/s]: the channel's mean, else the flight condition's.

    An airspeed channel whose mean is under half the flight condition's (or under
    1 m/s) holds perturbations from trim (a simulated record): the flight
    condition's airspeed is used then.
    """
    flight = float(record.flight.airspeed) if record.flight is not None else None
    if "airspeed" in record.channels:
        mean = float(np.mean(record.channels["airspeed"]))
        if mean > 1.0 and (flight is None or mean > 0.5 * flight):
            return mean, "the airspeed channel's mean"
        if flight is not None:
            return flight, ("the record's flight condition; its airspeed channel holds "
                            "perturbations from trim")
    if flight is not None:
        return flight, "the record's flight condition"
    return None, ""


def _lever(aircraft: Aircraft | None) -> tuple[tuple[float, float], str]:
    """``(d, tolerance)`` of the vane ahead of the accelerometer, and where it comes from."""
    sensors = aircraft.sensors if aircraft is not None else None
    vane = sensors.position("vane_x") if sensors is not None else None
    acc = sensors.position("accelerometer_x") if sensors is not None else None
    if vane is None and acc is None:
        return (0.0, 0.0), ("the alpha vane is taken to be at the accelerometer (the aircraft "
                            "gives no sensor positions): a vane ahead of it reads as alpha "
                            "recorded late by its distance over the airspeed")
    v, vt = vane or (0.0, 0.0)
    a, at = acc or (0.0, 0.0)
    return (v - a, math.hypot(vt, at)), (f"vane {v:g} m and accelerometer {a:g} m ahead of the "
                                         "CG, from the aircraft's sensor positions")


def kinematic_check(record: Record, *, aircraft: Aircraft | None = None,
                    band: tuple[float, float] | None = None) -> KinematicCheck:
    """Estimate each channel's scale, bias and skew relative to q from kinematics alone.

    Parameters
    ----------
    record : Record
        The record (SI units). It needs q; alpha is checked with az (and an
        airspeed), theta with q alone.
    aircraft : Aircraft, optional
        Its sensor positions (vane and accelerometer x); default the record's.
    band : (float, float), optional
        Band of the frequency-domain fit [rad/s]; default the band
        :func:`downwash.spectra.suggest_band` gives the record (where the
        elevator excites it: outside it the rates and angles are mostly
        sensor noise).

    Returns
    -------
    KinematicCheck
        No aerodynamic model is involved.
    """
    aircraft = aircraft if aircraft is not None else record.aircraft
    where = record.source or record.name or "record"
    ch = record.channels
    notes: list[str] = []
    if "q" not in ch:
        return KinematicCheck(where, {}, None, 0, None, None, (),
                              notes=("no q channel: nothing to check the others against",))
    lo, hi = _band(record, band)
    omega = (independent_frequencies(record.duration, (lo, hi)) if lo < hi
             else np.zeros(0))
    if omega.size >= MIN_FREQUENCIES and band is None and np.ptp(ch["elevator"]) == 0:
        return KinematicCheck(where, {}, None, 0, None, None, (), notes=(
            "no elevator power: the check's band is where the elevator excites the aircraft",))
    if omega.size < MIN_FREQUENCIES:
        return KinematicCheck(where, {}, None, int(omega.size), None, None, (), notes=(
            f"the band {lo:.3g}..{hi:.3g} rad/s holds {omega.size} independent frequencies of "
            f"this {record.duration:.3g} s record (fewer than {MIN_FREQUENCIES}): too short "
            "for a kinematic check",))
    trims = {c: float(np.mean(ch[c][:TRIM_SAMPLES])) for c in CHECKED_CHANNELS if c in ch}
    spectra = {c: finite_fourier_transform(ch[c] - trims[c], record.dt, omega)
               for c in trims}
    speed, speed_source = _airspeed(record)
    noise = _noise_levels(record, trims)
    relations = []
    fit_rms: dict[str, float] = {}
    excess: dict[str, float] = {}
    theta_fit = None
    if "theta" in ch:
        rel = _theta_relation(omega, spectra["q"], spectra["theta"], noise)
        fitted = _safe_fit(rel, omega, ("q", "theta"), spectra, notes)
        if fitted is not None:
            p, cov, fit_rms["theta"], excess["theta"] = fitted
            theta_fit = (p, cov)
            relations.append("theta")
    alpha_fit = None
    lever = None
    if "alpha" in ch and "az" in ch and speed is not None:
        if record.truth is not None and (aircraft is None or aircraft.sensors is None):
            lever, lever_source = (0.0, 0.0), ("a simulated record without sensor positions: "
                                               "its vane and accelerometer are taken at the "
                                               "CG, where downwash.simulate measures")
        else:
            lever, lever_source = _lever(aircraft)
        theta0 = trims.get("theta", trims["alpha"])
        pitch = spectra["theta"] if "theta" in ch else spectra["q"] / (1j * omega)
        gravity = STANDARD_GRAVITY * math.sin(theta0) / speed * pitch
        rel = _alpha_relation(omega, spectra["q"], spectra["alpha"], spectra["az"], speed,
                              gravity, lever, noise)
        fitted = _safe_fit(rel, omega, ("q", "alpha", "az"), spectra, notes)
        if fitted is not None:
            p, cov, fit_rms["alpha"], excess["alpha"] = fitted
            alpha_fit = (p, cov)
            relations.append("alpha")
            notes.append(f"airspeed U = {speed:.4g} m/s ({speed_source}); {lever_source}")
        if fitted is not None and "theta" not in ch:
            notes.append("no theta channel: the pitch attitude of the gravity term is taken "
                         "as the trim alpha (level flight)")
    elif "alpha" in ch or "az" in ch:
        missing = [c for c in ("alpha", "az") if c not in ch]
        notes.append("alpha and az are checked together, and need an airspeed: "
                     + (f"no {' or '.join(missing)} channel" if missing
                        else "no airspeed channel or flight condition"))
    biases = _biases(record, trims, theta_fit, alpha_fit, speed, noise)
    channels = _channel_estimates(theta_fit, alpha_fit, biases, "theta" in ch)
    lever_estimate = None
    if alpha_fit is not None:
        lever_estimate = (float(alpha_fit[0][6]), _se(alpha_fit[1], 6))
    return KinematicCheck(where, channels, (float(omega[0]), float(omega[-1])), int(omega.size),
                          speed, lever_estimate, tuple(relations), fit_rms, excess,
                          tuple(notes))


def _inverse(g: float, se_g: float) -> tuple[float, float]:
    """``1/g`` and its delta-method standard error."""
    return 1.0 / g, se_g / g**2


def _se(cov: np.ndarray, i: int) -> float:
    return float(np.sqrt(max(cov[i, i], 0.0)))


def _channel_estimates(theta_fit, alpha_fit, biases: Mapping, has_theta: bool
                       ) -> dict[str, ChannelEstimate]:
    q_note = ("the reference: scale 1 and skew 0 by definition" if has_theta
              else "the reference: scale 1 and skew 0 by definition; its bias is not "
                   "observable without theta (the az bias absorbs U times it)")
    out = {"q": ChannelEstimate("q", (1.0, 0.0), biases["q"], (0.0, 0.0), (q_note,))}
    if alpha_fit is not None:
        p, cov = alpha_fit
        out["alpha"] = ChannelEstimate(
            "alpha", _inverse(p[0], _se(cov, 0)), (None, None), (float(p[4]), _se(cov, 4)),
            ("bias not observable from kinematics (it needs the flight-path angle)",))
        out["az"] = ChannelEstimate("az", _inverse(p[1], _se(cov, 1)), biases["az"],
                                    (float(p[5]), _se(cov, 5)), biases["az_notes"])
    if theta_fit is not None:
        p, cov = theta_fit
        out["theta"] = ChannelEstimate(
            "theta", _inverse(p[0], _se(cov, 0)), (None, None), (float(p[3]), _se(cov, 3)),
            ("bias not observable from kinematics (it needs the flight-path angle)",))
    return out


def _drift(y: np.ndarray, t: np.ndarray, walk: float, white: float) -> tuple[float, float]:
    """Slope of ``y`` over ``t`` from its ends, with a conservative standard error.

    The slope is ``(mean of the last second - mean of the first) / their time
    apart``. Its error is the larger of two: the spread of the same difference
    over a quarter of the record, grown as a random walk's (the integrated
    noise is one; a stationary part then only makes the error larger than it
    is), and what the sensors' noise alone gives, ``walk`` the random walk's
    variance per second (integrated white noise) and ``white`` the variance of
    ``y``'s white part.
    """
    n = t.size
    m = max(1, min(n // 10, int(round(1.0 / (t[1] - t[0])))))
    span = float(np.mean(t[-m:]) - np.mean(t[:m]))
    slope = float((np.mean(y[-m:]) - np.mean(y[:m])) / span)
    lag = max(n // 4, 2 * m)
    kernel = np.ones(m) / m
    smooth = np.convolve(y - slope * t, kernel, mode="valid")
    lag_t = lag * (t[1] - t[0])
    diffs = smooth[lag:] - smooth[:-lag]
    var_lag = float(np.mean(diffs**2)) if diffs.size else 0.0
    sensors = walk * span + 2.0 * white / m
    return slope, float(np.sqrt(max(var_lag * span / lag_t, sensors)) / span)


def _biases(record: Record, trims, theta_fit, alpha_fit, speed, noise) -> dict:
    """q's bias from theta, az's from the integrated alpha relation (time domain)."""
    ch, t = record.channels, record.time - record.time[0]
    dt = record.dt
    var = {c: v / (dt * record.duration) for c, v in noise.items()}  # per-sample variances
    q_bias = (None, None)
    if theta_fit is not None:
        k_theta = 1.0 / theta_fit[0][0]
        # theta/k - int(q) drifts as -b_q t
        y = ch["theta"] / k_theta - _cumulative(ch["q"], dt)
        slope, se = _drift(y, t, var["q"] * dt, var["theta"] / k_theta**2)
        q_bias = (-slope, se)
    az_bias = (None, None)
    az_notes: tuple[str, ...] = ()
    if alpha_fit is not None:
        p = alpha_fit[0]
        k_alpha, k_az, d = 1.0 / p[0], 1.0 / p[1], p[6]
        b_q = q_bias[0] or 0.0
        if abs(trims["az"]) < 0.5 * STANDARD_GRAVITY:  # a perturbation record (simulated)
            gravity = np.zeros(t.size)
            assumption = ("az holding no gravity (its trim is near 0, a record of "
                          "perturbations from trim)")
        elif "theta" in ch:
            gravity = STANDARD_GRAVITY * np.cos(ch["theta"] * theta_fit[0][0])
            assumption = "gravity at theta as measured (over its scale)"
        else:
            gravity = np.full(t.size, STANDARD_GRAVITY * math.cos(trims["alpha"]))
            assumption = "gravity at theta = the trim alpha (level flight)"
        if "theta" not in ch:
            assumption += ", and no q bias (without theta it is not observable)"
        # U alpha_vane/k + d q = U alpha: U (alpha - alpha_0) - U int(q - b_q) - int(az + g cos)
        # drifts as -(b_az / k_az) t
        y = (speed * ch["alpha"] / k_alpha + d * ch["q"] - speed * _cumulative(ch["q"] - b_q, dt)
             - _cumulative(ch["az"] / k_az + gravity, dt))
        walk = (speed**2 * var["q"] + var["az"] / k_az**2) * dt
        slope, se = _drift(y, t, walk, speed**2 * var["alpha"] / k_alpha**2 + d**2 * var["q"])
        se_total = math.hypot(abs(k_az) * se, speed * abs(k_az) * (q_bias[1] or 0.0))
        az_bias = (-slope * k_az, se_total)
        az_notes = (f"bias relative to the kinematics with {assumption}",)
    return {"q": q_bias, "az": az_bias, "az_notes": az_notes}


def _cumulative(x: np.ndarray, dt: float) -> np.ndarray:
    """Trapezoidal running integral of ``x`` from the first sample [unit of x times s]."""
    out = np.zeros(x.size)
    out[1:] = np.cumsum(0.5 * (x[1:] + x[:-1])) * dt
    return out
