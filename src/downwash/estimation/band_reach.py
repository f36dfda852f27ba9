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
:math:`[[Z_\alpha, 1 + Z_q], [M_\alpha, M_q]]`), the band's top, and how far
the records' elevator power and coherence reach
(:func:`~downwash.spectra.band.choose_band` without the 12 rad/s cap, up to
half the Nyquist frequency): ``--band`` with that reach where it passes the
band's top by a quarter, else that this maneuver cannot tell them apart. (The
root is the fit's, on the ridge: on the committed calm 310 record 31 rad/s in
the 12 rad/s band, 18 in the wider one; the band's top, not the root, sets
whether a wider band can help.)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from downwash.errors import SettingsError
from downwash.models import ShortPeriodModel
from downwash.records.record import Record
from downwash.spectra.band import choose_band

__all__ = ["REACH_MARGIN", "band_reach_notes", "fastest_root_rad_s"]

REACH_MARGIN = 1.25
"""How far past the band's top the records must reach for a wider band to be suggested."""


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
                     band_rad_s: Sequence[float], outputs: Sequence[str] | None = None
                     ) -> list[str]:
    """Sentences for a fitted short-period root above the band's top (none where it is inside).

    Parameters
    ----------
    records : sequence of Record
        The fitted maneuvers.
    model : ShortPeriodModel
        The fitted model.
    theta : ndarray
        Its full parameter vector at the estimate.
    band_rad_s : (float, float)
        The band the fit used [rad/s].
    outputs : sequence of str, optional
        The outputs fitted (for the coherence; default those measured).

    Returns
    -------
    list of str
        Empty, or one sentence: the root, the band, how far the records' input
        and coherence reach, and the ``--band`` that covers it (or that none does).
    """
    lo, hi = (float(b) for b in band_rad_s)
    root = fastest_root_rad_s(model, theta)
    if not np.isfinite(root) or root <= hi:
        return []
    nyquist_half = 0.5 * np.pi / max(float(r.dt) for r in records)
    try:
        choice = choose_band(records, outputs=[o for o in (outputs or ()) if o in
                                               ("alpha", "q", "az")] or None,
                             max_rad_s=nyquist_half)
        reach = float(choice.band_rad_s[1])
    except SettingsError:
        reach = hi
    head = (f"the fitted short period's fastest root, {root:.3g} rad/s, lies above the "
            f"band's top, {hi:.3g} rad/s: inside the band it is a phase lag, which an input "
            "delay also gives, so its time constant and the delay trade, and with them the "
            "scale of every Cm")
    if reach >= REACH_MARGIN * hi:
        return [f"{head}; the elevator's power and the coherence reach {reach:.3g} rad/s: "
                f"--band {lo:.3g} {reach:.3g} brings in the frequencies that tell them apart"]
    return [f"{head}; the elevator's power and the coherence reach only {reach:.3g} rad/s, "
            f"so this maneuver cannot tell them apart (one with content to "
            f"{REACH_MARGIN * root:.2g} rad/s can)"]
