"""The parts of diagnose's JSON document: a stage, a step, the conditioning.

A *stage* (``baseline``, ``final``) is a fitted state with its estimates,
both derivative forms, errors and residual analysis; a *step* is one effect
added, with the score and comparison statistics and the errors before and
after. The keys are the ``diagnose --json`` output's and must not change.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from downwash.diagnose.candidates import equivalence_holds, equivalence_reason, equivalent_of
from downwash.diagnose.measures import error_summary
from downwash.diagnose.residuals import compact
from downwash.estimation.band_reach import band_reach_notes
from downwash.estimation.drift import BIAS, State, drift_name, estimate_table
from downwash.models import BASE_DIMENSIONAL, BASE_NONDIMENSIONAL
from downwash.models.effects import EFFECTS
from downwash.models.forms import derivative_forms
from downwash.records.record import Record
from downwash.spectra.band import BandChoice

__all__ = ["DERIVATIVES", "Trial", "conditioning_document", "stage_document", "step_record"]

DERIVATIVES = (*BASE_NONDIMENSIONAL, *BASE_DIMENSIONAL, "CL_alpha_dot", "Cm_alpha_dot",
               "Z_alpha_dot", "M_alpha_dot")
"""Derivatives whose shift a step reports."""


@dataclass
class Trial:
    """One candidate refitted at a step, compared with the current model."""

    score: dict  # the candidate's score test (:func:`downwash.diagnose.score.score_test`)
    state: State  # the refitted model
    lr: float  # likelihood-ratio statistic 2 (l1 - l0)
    p_lr: float  # its chi-square p-value
    dbic: float  # BIC change
    k: int  # parameters added
    range: str | None  # why the estimate is implausible, or None

    @property
    def effect(self) -> str:
        """The candidate's name."""
        return self.score["effect"]


def stage_document(state: State, original_records: Sequence, analysis: dict,
                   reference_psd: Sequence[np.ndarray] | None = None) -> dict:
    """The JSON of a fitted state (the ``baseline`` and ``final`` entries)."""
    table = estimate_table(state)
    corrected = {n: s for n, (_, s) in state.fit.estimate_table(corrected=True).items()}
    return {"model": state.model.name, "effects": state.effects, "estimates": table,
            "standard_errors_corrected": corrected,
            "derivatives": derivative_forms(state.model, {k: tuple(v) for k, v in
                                                          table.items()}),
            "error": error_summary(state, original_records, reference_psd),
            "residual_white": bool(analysis["white"]),
            "whiteness_p": float(analysis["whiteness_p"]),
            "bic": float(state.bic), "n_parameters": int(state.n_params),
            "noise_psd": [dict(zip(s.output_names, map(float, p), strict=True))
                          for s, p in zip(state.spectra, state.fit.noise_psd, strict=True)],
            "residual_analysis": analysis}


def _effect_parameters(before: State, after: State, effect: str) -> dict:
    table = estimate_table(after)
    if effect == BIAS:
        names = [drift_name(k, after.spectra) for k in after.drift]
    else:
        names = [p for p in after.model.parameter_names if p not in before.model.parameter_names]
    return {n: table[n] for n in names}


def _derivative_shift(before: State, after: State) -> dict:
    b, a = before.fit.values, after.fit.values
    return {n: [float(b[n]), float(a[n])] for n in DERIVATIVES if n in b and n in a}


def step_record(state: State, win: Trial, analysis: dict, new_analysis: dict,
                usable: Sequence[dict], trials: Sequence[Trial], original_records: Sequence,
                reference_psd: Sequence[np.ndarray]) -> dict:
    """The JSON of one step: ``win`` added to ``state``, with the errors before and after."""
    new, c = win.state, win.effect
    record = {
        "effect": c, "parameters": _effect_parameters(state, new, c),
        "score": float(win.score["score"]), "score_p_value": win.score["p_value"],
        "explained_fraction": win.score["explained_fraction"],
        "delta_loglik": float(new.fit.loglik - state.fit.loglik),
        "lr_p_value": win.p_lr, "delta_bic": float(win.dbic),
        "error_before": error_summary(state, original_records, reference_psd),
        "error_after": error_summary(new, original_records, reference_psd),
        "derivative_shift": _derivative_shift(state, new),
        "residual_before": compact(analysis), "residual_after": compact(new_analysis),
        "candidates": [{k: s[k] for k in ("effect", "k", "score", "p_value",
                                          "explained_fraction", "max_correlation")}
                       for s in usable],
        "refitted": [{"effect": t.effect, "delta_loglik": t.lr / 2,
                      "lr_p_value": t.p_lr, "delta_bic": t.dbic} for t in trials],
    }
    other = equivalent_of(c)
    if other is not None and equivalence_holds(state):
        (p_new,) = record["parameters"]
        v, se = record["parameters"][p_new]
        p_other = EFFECTS[other].parameters_nondim[0]
        record["equivalent"] = {"effect": other, "parameters": {p_other: [-v, se]},
                                "reason": equivalence_reason(c, other)}
    return record


def conditioning_document(choice: BandChoice, state: State, outputs: Sequence[str],
                          records: Sequence[Record] = (), answer: State | None = None) -> dict:
    """The JSON of the conditioning: band, spectra notes and trims, drift removed.

    With the ``records``, the band's notes end with
    :func:`~downwash.estimation.band_reach.band_reach_notes` for the final
    answer ``answer`` (default ``state``; the state with the data system's
    nuisances where the final answer marginalises them): a short-period root
    above the band's top. ``root_notes`` holds them too.
    """
    band = choice.to_json()
    if records:
        answer = answer or state
        band["root_notes"] = band_reach_notes(records, answer.model, answer.fit.theta,
                                              choice.band_rad_s, free=answer.fit.free)
        band["notes"] += band["root_notes"]
    return {
        "band": band,
        "spectra": [{"maneuver": s.name, "notes": list(s.notes),
                     "trim": {k: float(v) for k, v in s.trim.items()}} for s in state.spectra],
        "record_notes": "ignored (never read by diagnose)",
        "outputs": list(outputs),
        "drift_removed": {drift_name(k, state.spectra): list(v)
                          for k, v in state.drift.items()},
    }
