r"""Whether the analysis band reaches the fitted short period: a root above it trades with timing.

The band a record suggests (:func:`downwash.spectra.band.choose_band`) stops at
12 rad/s, where most short periods have long been passed. A heavily damped one
need not have: the Cessna 310 of the JSBSim records has two real roots, about
-2.7 and -17 to -20 rad/s. A root above the band's top is seen only through its
phase lag inside the band, and a phase lag is what an input delay adds too:
the root's time constant and the delay then trade, and with them the scale of
every pitching-moment derivative at once (on the 310's 3-2-1-1 each ms of delay
moves every Cm by 3-4 %). Where the elevator's power and the coherence reach
further, a wider band tells them apart (on the committed calm 310 record:
time-delay se 6.9 -> 1.7 ms, the Cm se 30 % -> 5 % of their values, the
estimates from 27-38 % off JSBSim's truth to within 7 %).

:func:`band_reach_notes` says so after a fit: the fastest root of the fitted
quasi-steady short period (the eigenvalues of
:math:`[[Z_\alpha, 1 + Z_q], [M_\alpha, M_q]]`), the band's top, how far the
records' elevator power and coherence reach
(:func:`~downwash.spectra.band.choose_band` without the 12 rad/s cap, up to
half the Nyquist frequency), and whether a fit to there sharpens the Cm: the
``--band`` to give where it does, else that this maneuver cannot tell them
apart. (The root is the fit's, on the ridge, so it is not what decides: on the
committed calm 310 record it fits at 31 rad/s in the 12 rad/s band and at 23
in the band to 27 rad/s, where the Cm's errors are a third of the band's.)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from downwash.errors import SettingsError
from downwash.estimation.fitting import fit
from downwash.models import ShortPeriodModel
from downwash.records.record import OUTPUTS, Record
from downwash.spectra import record_spectrum
from downwash.spectra.band import choose_band

__all__ = ["REACH_MARGIN", "SHARPER", "TELLS_APART", "band_reach_notes", "fastest_root_rad_s"]

REACH_MARGIN = 1.25
"""How far past the root a maneuver's content should reach to hold its time constant."""

SHARPER = 0.5
"""A wider band is suggested where it brings the Cm's standard errors to this fraction or less."""

TELLS_APART = "tells them apart"
"""The words that end a note suggesting a ``--band`` (what diagnose's next step looks for)."""


def fastest_root_rad_s(model: ShortPeriodModel, theta: np.ndarray) -> float:
    """Magnitude of the fastest root of the quasi-steady short period [rad/s].

    Parameters
    ----------
    model : ShortPeriodModel
        The fitted model (its base derivatives lead the parameter vector).
    theta : ndarray
        One full parameter vector, ``(n_params,)``.

    Returns
    -------
    float
        ``max |lambda|`` of ``[[Za, 1 + Zq], [Ma, Mq]]``; ``nan`` where not finite.
    """
    t = model.base_terms(np.asarray(theta, dtype=float))
    a = np.array([[t["Za"], 1.0 + t["Zq"]], [t["Ma"], t["Mq"]]], dtype=float)
    if not np.all(np.isfinite(a)):
        return float("nan")
    return float(np.max(np.abs(np.linalg.eigvals(a))))


def band_reach_notes(records: Sequence[Record], model: ShortPeriodModel, theta: np.ndarray,
                     band_rad_s: Sequence[float], *, free: Sequence[str] | None = None
                     ) -> list[str]:
    """Sentences for a fitted short-period root above the band's top (none where it is inside).

    Where the root lies above the band's top, the records' reach is found
    (their elevator power and coherence, up to half the Nyquist frequency) and
    the model is fitted from ``theta`` twice more, plainly (white noise, every
    parameter free), in the band and in the band up to the reach: a wider band
    is suggested where it brings the pitching-moment derivatives' standard
    errors to :data:`SHARPER` of the band's or less (their geometric mean), i.e.
    where the data then tell the root's time constant from the delay.

    Parameters
    ----------
    records : sequence of Record
        The fitted maneuvers.
    model : ShortPeriodModel
        The fitted model (its outputs the ones fitted).
    theta : ndarray
        Its full parameter vector at the estimate.
    band_rad_s : (float, float)
        The band the fit used [rad/s].
    free : sequence of str, optional
        The parameters the fit estimated (default all the model's).

    Returns
    -------
    list of str
        Empty (also for a model without a free ``time_delay``: nothing then
        trades with the root), or one sentence: the root, the band, how far the records'
        input and coherence reach, what the wider band does to the errors, and
        the ``--band`` to give (or that this maneuver cannot tell them apart).
    """
    lo, hi = (float(b) for b in band_rad_s)
    if "time_delay" not in (model.parameter_names if free is None else free):
        return []  # nothing in the model to trade with
    root = fastest_root_rad_s(model, theta)
    if not np.isfinite(root) or root <= hi:
        return []
    reach, ratio = _reach(records, model, theta, lo, hi)
    head = (f"the fitted short period's fastest root, {root:.3g} rad/s, lies above the "
            f"band's top, {hi:.3g} rad/s: inside the band it is a phase lag, which an input "
            "delay also gives, so its time constant and the delay trade, and with them the "
            "scale of every Cm")
    if not reach > hi:
        return [f"{head}; the elevator's power and the coherence end at the band's top, so "
                f"this maneuver cannot tell them apart (one with content to "
                f"{REACH_MARGIN * root:.2g} rad/s can)"]
    if not np.isfinite(ratio):  # a plain fit failed: the reach, without a claim
        return [f"{head}; the elevator's power and the coherence reach {reach:.3g} rad/s: "
                f"--band {lo:.3g} {reach:.3g} brings more of the root's frequencies in"]
    where = (f"the elevator's power and the coherence reach {reach:.3g} rad/s, and fitted "
             f"to there the Cm's standard errors are {ratio:.2g} of this band's")
    if ratio <= SHARPER:
        return [f"{head}; {where}: --band {lo:.3g} {reach:.3g} {TELLS_APART}"]
    return [f"{head}; {where}, so this maneuver cannot tell them apart (one with more of its "
            f"power above {hi:.3g} rad/s can)"]


def _reach(records: Sequence[Record], model: ShortPeriodModel, theta: np.ndarray, lo: float,
           hi: float) -> tuple[float, float]:
    """How far the records reach, and the Cm's standard errors fitted to there over the band's.

    The ratio is ``nan`` where either fit fails.
    """
    outputs = list(model.outputs)
    coherent = [o for o in outputs if o in OUTPUTS] or None
    try:  # uncapped: each record's own half Nyquist frequency still bounds it
        reach = float(choose_band(records, outputs=coherent, max_rad_s=math.inf).band_rad_s[1])
    except SettingsError:
        return hi, float("nan")
    if reach <= hi:
        return reach, float("nan")
    start = dict(zip(model.parameter_names, np.asarray(theta, dtype=float).tolist(), strict=True))
    moments = model.parameter_names[3:6]  # Cm_alpha, Cm_q, Cm_delta_e (or M_alpha ...)
    se = []
    for band in ((lo, hi), (lo, reach)):
        try:
            result = fit([record_spectrum(r, band, outputs=outputs) for r in records], model,
                         start=start)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):  # no answer: say none
            return reach, float("nan")
        errors = dict(zip(result.free, result.standard_errors, strict=True))
        se.append(np.array([errors.get(n, np.nan) for n in moments]))
    with np.errstate(all="ignore"):
        return reach, float(np.exp(np.mean(np.log(se[1] / se[0]))))
