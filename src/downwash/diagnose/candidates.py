"""Which effects may be tried, and why not: exclusivity, equivalence, physical range.

The facts come from the effects' own declarations
(:mod:`downwash.models.effects`: ``excludes``, ``first_order_twins``,
``equivalent_to``, read through :func:`~downwash.models.effects.exclusion`, and
the default priors' ranges through
:func:`~downwash.models.effects.physical_range`); this module words the
reasons and checks the condition under which two declared-equivalent effects
are the same model. The candidate list is read from
:data:`~downwash.models.effects.EFFECTS` at call time, so an effect
registered later is a candidate too. Identifiability (singular information,
near-collinearity, a standard error wider than the prior) is decided by the
score test (:mod:`downwash.diagnose.score`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from downwash.errors import ModelError
from downwash.estimation.drift import BIAS, State
from downwash.models import OUTPUTS, plausible_range
from downwash.models.effects import EFFECTS, exclusion, physical_range

__all__ = ["candidate_list", "equivalence_holds", "equivalence_reason", "equivalent_of",
           "equivalent_duplicates", "exclusive_reason", "out_of_range", "present_twin",
           "present_twins_to_refit"]

_TWIN_REASON = ("at zero {a} its sensitivity, -j w times the input, equals that of {b} "
                "already in the model, so the score test cannot separate them (they differ "
                "only at second order)")


def candidate_list(candidates: Sequence[str] | None) -> list[str]:
    """The candidates to consider: the given ones, or every registered effect and ``bias``.

    By default the effects that are data-system nuisances only
    (:attr:`~downwash.models.effects.Effect.diagnose_candidate` False: the channel
    skews) are left out; given by name, they are tried too.

    Raises
    ------
    ModelError
        For a name that is neither a registered effect nor ``bias``.
    """
    known = list(dict.fromkeys([*EFFECTS, BIAS]))  # bias is registered too (models.bias)
    tried = [c for c in known if c not in EFFECTS or EFFECTS[c].diagnose_candidate]
    chosen = list(candidates) if candidates is not None else tried
    unknown = [c for c in chosen if c not in EFFECTS and c != BIAS]
    if unknown:
        raise ModelError(f"unknown candidate effect(s) {unknown} (known: {', '.join(known)})")
    return chosen


def _declared(effect: str, present: Sequence[str]) -> list[tuple[str, str]]:
    """Every ``(kind, partner)`` that ``effect`` declares against an effect in ``present``."""
    if effect not in EFFECTS:
        return []
    found, others = [], list(present)
    while (hit := exclusion(effect, others)) is not None:
        found.append(hit)
        others = [o for o in others if o != hit[1]]
    return found


def equivalence_holds(state: State) -> bool:
    """Whether an accelerometer offset x and a vane offset -x are the same model here.

    With alpha, q and az measured and Z_q free, moving the reference point of
    the alpha state by x (alpha' = alpha - x q / U) is a change of state
    variables of the general 2-state model: the accelerometer then sits at the
    new reference point and the vane x behind it. This is the condition under
    which diagnose treats effects declared ``equivalent_to`` each other as one.
    """
    outs = set(state.spectra[0].output_names)
    zq = "Z_q" if state.model.dimensional else "CL_q"
    return (set(OUTPUTS) <= outs and zq in state.fit.free)


def equivalence_reason(effect: str, other: str) -> str:
    """Why ``effect`` is not tried beside (or instead of) its equivalent ``other``."""
    return (f"equivalent to {other} with the offset's sign reversed: with alpha, q and az "
            "measured and Z_q (CL_q) free, an accelerometer x ahead of the CG and an alpha "
            "vane x behind it are the same model (a change of the alpha state's reference "
            "point), so only the vane-to-accelerometer distance is identifiable")


def equivalent_of(effect: str) -> str | None:
    """The first effect ``effect`` is declared equivalent to, if any."""
    return next((p for kind, p in _declared(effect, list(EFFECTS)) if kind == "equivalent"),
                None)


def exclusive_reason(effect: str, present: Sequence[str], state: State) -> str | None:
    """Why ``effect`` cannot be tried beside the effects ``present``, or None."""
    declared = _declared(effect, present)
    for kind, partner in declared:
        if kind == "excludes":
            return (f"same physics as {partner}, already in the model (the two are mutually "
                    "exclusive)")
    for kind, partner in declared:
        if kind == "equivalent" and equivalence_holds(state):
            return equivalence_reason(effect, partner)
    for kind, partner in declared:
        if kind == "twin":
            return _TWIN_REASON.format(a=effect, b=partner)
    return None


def equivalent_duplicates(names: Sequence[str], state: State) -> list[tuple[str, str]]:
    """``(dropped, kept)`` pairs among scored candidates that are the same model here.

    Of two equivalent candidates the one registered first in
    :data:`~downwash.models.effects.EFFECTS` is kept.
    """
    if not equivalence_holds(state):
        return []
    order = list(EFFECTS)
    out = []
    for name in names:
        for kind, partner in _declared(name, names):
            if kind == "equivalent" and order.index(partner) < order.index(name):
                out.append((name, partner))
                break
    return out


def out_of_range(after: State, before: State, effect: str) -> str | None:
    """Why the refit is implausible, or None.

    Its effect's estimate lies two se outside the physical range of its
    default prior, or it moves a parameter the model had, inside its
    physical range before (:func:`downwash.models.plausible_range`: the base
    derivatives' wide ranges), two se outside it: on a JSBSim Cessna 172P
    record in calm air, ``downwash-lag`` took Cm_q from -18.2 to +18 (its
    product to 1.4, near its bound), trading pitch damping for a lag the
    simulator's alpha-dot term does not have.
    """
    if effect == BIAS:
        return None
    table = after.fit.estimate_table()
    old = before.fit.estimate_table()
    for p in after.model.parameter_names:
        new_here = p not in before.model.parameter_names
        bounds = physical_range(p) if new_here else plausible_range(p)
        if bounds is None or (not new_here and p not in after.fit.free):
            continue
        v, s = table[p]
        lo, hi = bounds
        if not (v < lo - 2 * s or v > hi + 2 * s):
            continue
        if new_here:
            return (f"estimate {p} = {v:.4g} +/- {s:.2g} lies outside the physical range "
                    f"[{lo:g}, {hi:g}] of its default prior")
        if lo <= old[p][0] <= hi:
            return (f"moves {p} from {old[p][0]:.4g} to {v:.4g} +/- {s:.2g}, outside its "
                    f"physical range [{lo:g}, {hi:g}]")
    return None


def _present_twins(effect: str) -> tuple[str, ...]:
    """The first-order twins of ``effect`` that are physically present in every record."""
    cls = EFFECTS.get(effect)
    if cls is None or cls.always_present:
        return ()
    return tuple(t for t in cls.first_order_twins if t in EFFECTS and EFFECTS[t].always_present)


def present_twins_to_refit(chosen: Sequence[dict], usable: Sequence[dict]) -> list[dict]:
    """``chosen`` (score records to refit) with the always-present twin of each added.

    Two first-order twins score alike (:data:`_TWIN_REASON`), so which of them
    makes the refit list is a matter of rounding; :func:`present_twin` needs both.
    """
    out = list(chosen)
    for s in chosen:
        for twin in _present_twins(s["effect"]):
            extra = next((u for u in usable if u["effect"] == twin), None)
            if extra is not None and extra not in out:
                out.append(extra)
    return out


def present_twin(win: Any, eligible: Sequence[Any], state: State) -> tuple[Any, str | None]:
    """The refit to keep of two first-order twins, and why the other lost (or None).

    A first-order twin that is present in every record at some level (the
    input's ``time-delay``: the data system's timing, a held input's half
    sample) is the default explanation of what the twins explain alike; the
    other (an ``actuator-lag``, which the record's elevator may not even
    have, measured at the surface) is kept only where it fits better by
    what a parameter must earn (half of BIC's ``log n``). Left to the second
    order the two trade along a ridge the data do not resolve, and a lag
    bends the input's gain at the top of the band, which the elevator's
    derivatives then follow (a JSBSim 172P's held input read as a 27 ms lag
    took its Cm_delta_e 11 % off). ``win`` and ``eligible`` are the loop's
    trials (``effect`` and ``state`` attributes), ``state`` the loop's current one
    (its ``n_obs``).
    """
    for t in eligible:
        if t.effect in _present_twins(win.effect):
            margin = 0.5 * math.log(max(state.n_obs, 2))
            gain = win.state.fit.loglik - t.state.fit.loglik
            if gain <= margin:
                return t, (f"its first-order twin {t.effect}, present in every record at some "
                           f"level, explains the data as well (log-likelihood {gain:+.3g}, "
                           f"less than the {margin:.3g} a parameter must earn)")
    return win, None
