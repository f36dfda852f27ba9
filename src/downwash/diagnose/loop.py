"""The diagnose loop: fit the baseline, analyse, score candidates, refit the best, decide.

:func:`diagnose` repeats named steps until the residual is white and no score
test is significant, or no candidate earns its parameters, and records every
stage in a JSON document (:class:`DiagnoseResult`). The tests and thresholds
are described in :mod:`downwash.diagnose`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy import stats

from downwash.diagnose.candidates import (
    candidate_list,
    equivalence_reason,
    equivalent_duplicates,
    exclusive_reason,
    out_of_range,
    present_twin,
    present_twins_to_refit,
)
from downwash.diagnose.document import Trial, conditioning_document, stage_document, step_record
from downwash.diagnose.longitudinal import SCORED_HERE, score_speed_attitude
from downwash.diagnose.marginal import Marginal, marginalise
from downwash.diagnose.measures import FIT_DEFINITION, state_histories, validation
from downwash.diagnose.refit import refit_effect
from downwash.diagnose.residuals import residual_analysis
from downwash.diagnose.score import score_test
from downwash.diagnose.segments import segment_check as check_segments
from downwash.errors import ModelError, SettingsError
from downwash.estimation import SAME_OPTIMUM, FitResult, fit, laplace_log_mass, second_optimum
from downwash.estimation.drift import (
    BIAS,
    State,
    estimate_table,
    fit_model,
    refit_drift,
    spectra_of,
    without_bias,
)
from downwash.estimation.dynamic_pressure import pressure_conditioned, wants_conditioning
from downwash.models import (
    OUTPUTS,
    ShortPeriodModel,
    build_model,
    document_units,
    parameter_units,
)
from downwash.models.forms import derivative_forms
from downwash.priors.nuisances import DataSystemNuisances, outside_aircraft
from downwash.simulation.dynamic_pressure import condition_dynamic_pressure
from downwash.spectra.band import BandChoice, choose_band
from downwash.spectra.spectrum import Spectrum

__all__ = ["DiagnoseResult", "diagnose"]

log = logging.getLogger("downwash.diagnose")


@dataclass
class DiagnoseResult:
    """What :func:`diagnose` found.

    Attributes
    ----------
    data : dict
        The JSON document (``baseline``, ``steps``, ``rejected``, ``final``,
        ``validation``, ``conditioning``, ``tests``).
    band : BandChoice
        The analysis band and how it was chosen.
    baseline_fit, final_fit : FitResult
        Maximum-likelihood fits of the starting and the final model.
    histories : dict
        ``"baseline"`` / ``"final"`` -> per maneuver time histories (measured,
        predicted, states), as used for the time-domain errors.
    validation_histories : dict or None
        The same for the ``validate`` maneuvers.
    marginal : Marginal or None
        The final answer with the nuisance effects marginalised
        (:mod:`downwash.diagnose.marginal`); its estimates are ``final.estimates``.
        None when diagnose was asked not to marginalise.
    """

    data: dict
    band: BandChoice
    baseline_fit: FitResult
    final_fit: FitResult
    baseline_spectra: list[Spectrum]
    final_spectra: list[Spectrum]
    histories: dict[str, list[dict]]
    validation_histories: dict[str, list[dict]] | None = None
    marginal: Marginal | None = None

    def to_json(self) -> dict:
        """The JSON document (see :func:`diagnose`)."""
        return self.data

    @property
    def effects_found(self) -> list[str]:
        """Effects added, in order."""
        return [s["effect"] for s in self.data["steps"]]


@dataclass
class _Setup:
    """The checked settings of one diagnose run."""

    records: list
    validate: list
    outputs: list[str]
    candidates: list[str]
    choice: BandChoice
    model: ShortPeriodModel
    fixed: Mapping[str, float] | None
    alpha: float
    n_refit: int
    note: Callable[[str], None]
    marginalise: bool = True
    noise_model: str = "auto"
    segment_check: bool = True
    data_system: DataSystemNuisances | None = None
    dynamic_pressure: str = "off"
    pressure: dict | None = None

    @property
    def band(self) -> tuple[float, float]:
        """The analysis band [rad/s]."""
        return self.choice.band_rad_s


@dataclass
class _Scores:
    """The candidates scored at one step."""

    usable: list[dict]  # identifiable, best first
    n_scored: int  # Bonferroni factor


def diagnose(records, model: str | ShortPeriodModel = "quasi-steady", *, aircraft=None,
             flight=None, band: tuple[float, float] | None = None,
             outputs: Sequence[str] | None = None, fixed: Mapping[str, float] | None = None,
             validate=None, candidates: Sequence[str] | None = None, max_steps: int = 4,
             n_refit: int = 3, alpha: float = 0.001,
             progress: Callable[[str], None] | None = None,
             marginalise: bool = True, noise_model: str = "auto",
             segment_check: bool = True,
             data_system: DataSystemNuisances | None = None,
             dynamic_pressure: str = "off") -> DiagnoseResult:
    """Fit, analyse the residual, find the missing effect, add it, repeat.

    See :mod:`downwash.diagnose` for every test and threshold.

    Parameters
    ----------
    records : sequence of downwash.records.Record
        The maneuvers (joint likelihood; own trim and end terms; notes not read).
    model : str or ShortPeriodModel
        The starting model, e.g. ``"quasi-steady"``.
    aircraft, flight : optional
        Override the first record's aircraft and flight condition.
    band : (float, float), optional
        Analysis band [rad/s]; default suggested by
        :func:`downwash.spectra.band.choose_band`.
    outputs : sequence of str, optional
        Outputs to fit (default: every one of alpha, q, az all records measure).
    fixed : mapping, optional
        Parameters held at given values in every fit.
    validate : sequence of downwash.records.Record, optional
        Maneuvers predicted, not fitted, by the models before and after.
    candidates : sequence of str, optional
        Effects to consider (default: every effect in
        :data:`downwash.models.effects.EFFECTS` when called, and ``"bias"``).
    max_steps : int
        Most effects to add.
    n_refit : int
        Candidates refitted per step (the lowest score p-values).
    alpha : float
        Family-wise level of the likelihood-ratio test (Bonferroni over the
        candidates scored).
    progress : callable, optional
        Called with a line of text at each stage (the command line prints it).
    marginalise : bool
        Keep the nuisance effects in the final answer with weakly informative
        priors (:mod:`downwash.diagnose.marginal`; the JSON's ``marginalised``
        says which). False: ``final.estimates`` are those of the chosen model
        alone, conditional on every effect not added being zero.
    noise_model : str
        Noise model of the final answer (``"auto"``: chosen from its residual).
    segment_check : bool
        Make the repeat check inside the maneuvers and scale the final
        standard errors by its factors (:mod:`downwash.diagnose.segments`;
        the JSON's ``final.segment_check``).
    data_system : DataSystemNuisances, optional
        The data system's nuisances the final answer marginalises (timing and
        sensor positions, :func:`downwash.priors.nuisances.data_system_nuisances`,
        the priors ``sample`` uses); default built from the records' kinematic
        check and the aircraft.
    dynamic_pressure : {"off", "auto"}
        ``auto``: condition the records for the dynamic pressure's change first
        (:mod:`downwash.simulation.dynamic_pressure`) where all measure airspeed.

    Returns
    -------
    DiagnoseResult

    Raises
    ------
    SettingsError, ModelError
        For inconsistent settings, unknown effects or models.
    """
    setup = _setup(records, model, aircraft=aircraft, flight=flight, band=band,
                   outputs=outputs, fixed=fixed, validate=validate, candidates=candidates,
                   max_steps=max_steps, n_refit=n_refit, alpha=alpha, progress=progress)
    setup.marginalise = marginalise
    setup.data_system = data_system
    setup.noise_model = noise_model
    setup.segment_check = segment_check
    setup.dynamic_pressure = dynamic_pressure
    baseline = state = _fit_baseline(setup)
    ref_psd = [p.copy() for p in state.fit.noise_psd]
    analysis = residual_analysis(state, setup.records)
    baseline_doc = stage_document(state, setup.records, analysis)
    setup.note(f"baseline: loglik {state.fit.loglik:.2f}, residual "
               f"{'white' if analysis['white'] else 'not white'} "
               f"(p = {analysis['whiteness_p']:.3g})")
    steps: list[dict] = []
    verdicts: dict[str, dict] = {}
    stop = (f"the most effects it may add ({max_steps}) are added" if max_steps
            else "no effects may be added (0 allowed)")
    for step in range(1, max_steps + 1):
        outcome = _step(state, analysis, setup, step, verdicts, ref_psd)
        if isinstance(outcome, str):
            stop = outcome
            break
        state, analysis, record = outcome
        steps.append(record)
    return _result(setup, baseline, baseline_doc, state, analysis, steps, verdicts, stop,
                   ref_psd)


# ------------------------------------------------------------------- settings
def _notifier(progress: Callable[[str], None] | None) -> Callable[[str], None]:
    say = progress or (lambda _msg: None)

    def note(msg: str) -> None:
        log.info(msg)
        say(msg)

    return note


def _aircraft_and_flight(records: Sequence, model, aircraft, flight) -> tuple:
    if isinstance(model, ShortPeriodModel):
        aircraft = aircraft or model.aircraft
        flight = flight or model.flight
    aircraft = aircraft or records[0].aircraft
    flight = flight or records[0].flight
    if aircraft is None or flight is None:
        where = records[0].source or records[0].name
        raise SettingsError(f"{where}: no aircraft data or flight condition in the record; "
                            "pass aircraft= and flight=")
    return aircraft, flight


def _outputs(records: Sequence, outputs: Sequence[str] | None) -> list[str]:
    """The outputs to fit: the given ones (or all) that every record measures, in order."""
    measured = [o for o in OUTPUTS if all(o in r.channels for r in records)]
    if outputs is None:
        outputs = measured
    outputs = [o for o in OUTPUTS if o in outputs]
    missing = [o for o in (outputs or []) if o not in measured]
    if missing or not outputs:
        raise SettingsError(f"outputs {list(outputs)}: every record must measure them "
                            f"(all records have {', '.join(measured) or 'none'})")
    return outputs


def _starting_model(model, aircraft, flight, outputs: Sequence[str]) -> ShortPeriodModel:
    if isinstance(model, ShortPeriodModel):
        return ShortPeriodModel(aircraft, flight, model.effect_names,
                                dimensional=model.dimensional, outputs=outputs,
                                effect_options=model.effect_options)
    return build_model(model, aircraft, flight, outputs=outputs)


def _setup(records, model, *, aircraft, flight, band, outputs, fixed, validate, candidates,
           max_steps: int, n_refit: int, alpha: float, progress) -> _Setup:
    """Check the settings, choose the band and build the starting model."""
    records = [_without_notes(r) for r in records]
    if not records:
        raise SettingsError("diagnose needs at least one record")
    validate = [_without_notes(r) for r in (validate or [])]
    if not 0 < alpha < 1:
        raise SettingsError(f"alpha {alpha}: must lie in (0, 1)")
    if max_steps < 0 or n_refit < 1:
        raise SettingsError("max_steps must be >= 0 and n_refit >= 1")
    aircraft, flight = _aircraft_and_flight(records, model, aircraft, flight)
    outputs = _outputs(records, outputs)
    candidates = candidate_list(candidates)
    choice = choose_band(records, band, outputs=outputs)
    return _Setup(records=records, validate=validate, outputs=outputs, candidates=candidates,
                  choice=choice, model=_starting_model(model, aircraft, flight, outputs),
                  fixed=fixed, alpha=alpha, n_refit=n_refit, note=_notifier(progress))


# ---------------------------------------------------------------------- steps
def _fit_baseline(setup: _Setup) -> State:
    """Fit the starting model to the maneuvers' spectra, conditioned for the dynamic pressure.

    With ``dynamic_pressure="auto"`` and every record (and validation record)
    measuring airspeed, the records are conditioned once with a fit of the
    starting model
    (:func:`~downwash.estimation.dynamic_pressure.pressure_conditioned`), and
    every later step reads the conditioned records.
    """
    spectra = spectra_of(setup.records, setup.band, setup.outputs)
    if wants_conditioning([*setup.records, *setup.validate], setup.dynamic_pressure):
        setup.records, spectra, done = pressure_conditioned(
            setup.records, spectra, without_bias(setup.model), setup.fixed)
        if not done.skipped:
            setup.validate = [condition_dynamic_pressure(r, done.terms) for r in setup.validate]
        setup.pressure = done.to_json()
        setup.note(done.sentence())
    lo, hi = setup.band
    setup.note(f"diagnose: {len(setup.records)} maneuver(s), outputs "
               f"{', '.join(setup.outputs)}, band {lo:.3g}..{hi:.3g} rad/s "
               f"({setup.choice.source}), {sum(s.n_freq for s in spectra)} frequencies")
    setup.note(f"fitting the starting model {setup.model.name}")
    return State(model=setup.model, fit=fit_model(spectra, setup.model, setup.fixed),
                 records=setup.records, spectra=spectra)


def _step(state: State, analysis: dict, setup: _Setup, step: int, verdicts: dict,
          ref_psd: Sequence[np.ndarray]) -> tuple[State, dict, dict] | str:
    """One step: the new state, its residual analysis and the step record; or why it stops."""
    scores = _score_candidates(state, setup, step, verdicts)
    stop = _stop_before_refit(scores, analysis, setup.alpha, verdicts)
    if stop:
        return stop
    trials = _refit_best(state, scores.usable, setup, step, verdicts)
    win = _decide(trials, state, scores.n_scored, setup.alpha, step, verdicts)
    if win is None:
        return "no candidate earns its parameters"
    new_analysis = residual_analysis(win.state, setup.records)
    record = step_record(state, win, analysis, new_analysis, scores.usable, trials,
                         setup.records, ref_psd)
    verdicts.pop(win.effect, None)
    setup.note(f"step {step}: added {win.effect} (delta loglik {record['delta_loglik']:.2f}, "
               f"delta BIC {win.dbic:.2f})")
    return win.state, new_analysis, record


def _score_candidates(state: State, setup: _Setup, step: int, verdicts: dict) -> _Scores:
    """Score every candidate not in the model and not excluded; record why others are not."""
    present = state.effects
    scores = []
    for c in setup.candidates:
        if c in present:
            continue
        reason = exclusive_reason(c, present, state)
        if reason:
            verdicts[c] = {"effect": c, "reason": reason, "step": step}
            continue
        s = score_speed_attitude(state, c) if c in SCORED_HERE else score_test(state, c)
        scores.append(s)
        if not s["identifiable"]:
            verdicts[c] = {"effect": c, "reason": s["reason"], "step": step}
    usable = sorted((s for s in scores if s["identifiable"]),
                    key=lambda s: (s["p_value"], -s["score"]))
    for dropped, kept in equivalent_duplicates([s["effect"] for s in usable], state):
        usable = [s for s in usable if s["effect"] != dropped]
        verdicts[dropped] = {"effect": dropped, "step": step,
                             "reason": equivalence_reason(dropped, kept)}
    n_scored = max(1, len(usable))
    setup.note(f"step {step}: scored {len(scores)} candidate(s): " + ", ".join(
        f"{s['effect']} LM={s['score']:.3g}" for s in usable[:5]))
    for s in usable:
        verdicts[s["effect"]] = {
            "effect": s["effect"], "step": step,
            "reason": (f"score test LM = {s['score']:.3g} on {s['k']} dof, p = "
                       f"{s['p_value']:.3g} (x{n_scored} candidates: "
                       f"{min(1.0, s['p_value'] * n_scored):.3g}); not among the "
                       f"{setup.n_refit} refitted")}
    return _Scores(usable=usable, n_scored=n_scored)


def _stop_before_refit(scores: _Scores, analysis: dict, alpha: float,
                       verdicts: dict) -> str | None:
    """Why the loop ends before refitting (white and nothing significant, or none left)."""
    n = scores.n_scored
    significant = [s for s in scores.usable if s["p_value"] * n < alpha]
    if analysis["white"] and not significant:
        for s in scores.usable:
            verdicts[s["effect"]]["reason"] = (
                f"score test not significant: LM = {s['score']:.3g} on {s['k']} dof, "
                f"p = {s['p_value']:.3g} (x{n}: {min(1.0, s['p_value'] * n):.3g}); "
                "residual white")
        return "residual white and no score test significant"
    if not scores.usable:
        return "no identifiable candidate left"
    return None


def _refit_best(state: State, usable: Sequence[dict], setup: _Setup, step: int,
                verdicts: dict) -> list[Trial]:
    """Refit the ``n_refit`` most promising candidates and compare each with ``state``."""
    trials = []
    for s in present_twins_to_refit(usable[:setup.n_refit], usable):
        c = s["effect"]
        setup.note(f"step {step}: refitting with {c}")
        try:
            if c == BIAS:
                new = refit_drift(replace(state, drift={}), setup.records, setup.band,
                                  setup.outputs, setup.fixed)
            else:
                new = refit_effect(state, c, setup.fixed, start=s.get("start"))
                if state.drift:
                    new = refit_drift(new, setup.records, setup.band, setup.outputs,
                                      setup.fixed, iterations=2)
        except (ModelError, SettingsError, np.linalg.LinAlgError) as exc:
            verdicts[c] = {"effect": c, "step": step, "reason": f"refit failed: {exc}"}
            continue
        k_eff = max(1, new.n_params - state.n_params + _end_states(new) - _end_states(state))
        lr = 2.0 * (new.fit.loglik - state.fit.loglik)
        p_lr = float(stats.chi2.sf(max(lr, 0.0), k_eff))
        dbic = -lr + k_eff * math.log(state.n_obs)
        trials.append(Trial(score=s, state=new, lr=lr, p_lr=p_lr, dbic=dbic, k=k_eff,
                            range=out_of_range(new, state, c)))
    return trials


def _end_states(state: State) -> int:
    """Profiled end states of the state's fit (two per maneuver, four with speed-attitude)."""
    return sum(lk.prepared.n_end_states for lk in state.fit.likelihoods
               if lk.spectrum.end_terms)


def _newly_collinear(trial: Trial, state: State) -> tuple[str, ...]:
    """Parameters the trial leaves unidentifiable that the current model identified."""
    return tuple(n for n in trial.state.fit.collinear if n not in state.fit.collinear)


def _decide(trials: Sequence[Trial], state: State, n_scored: int, alpha: float, step: int,
            verdicts: dict) -> Trial | None:
    """The refit that earns its parameters with the lowest BIC, or None.

    A refit that leaves parameters unidentifiable (a singular Fisher information)
    that the current model identified earns nothing, whatever its likelihood.
    """
    eligible = []
    for t in trials:
        c = t.effect
        p_adj = min(1.0, t.p_lr * n_scored)
        lost = _newly_collinear(t, state)
        if t.range:
            verdicts[c] = {"effect": c, "step": step, "reason": t.range}
        elif lost:
            verdicts[c] = {"effect": c, "step": step,
                           "reason": (f"leaves {', '.join(lost)} not separately identifiable "
                                      "from these outputs (singular Fisher information)")}
        elif not t.state.fit.success:
            verdicts[c] = {"effect": c, "step": step, "reason": "refit did not converge"}
        elif t.dbic >= 0 or p_adj >= alpha:
            verdicts[c] = {"effect": c, "step": step,
                           "reason": (f"does not earn its {t.k} parameter(s): "
                                      f"delta BIC = {t.dbic:+.3g}, LR = {t.lr:.3g}, "
                                      f"p = {t.p_lr:.3g} (x{n_scored}: {p_adj:.3g})")}
        else:
            eligible.append(t)
    if not eligible:
        return None
    best = min(eligible, key=lambda t: t.dbic)
    win, why = present_twin(best, eligible, state)
    for t in eligible:
        if t is not win:
            verdicts[t.effect] = {"effect": t.effect, "step": step, "reason": (
                why if t is best else f"lost to {win.effect} at step {step}: delta BIC "
                f"{t.dbic:+.3g} vs {win.dbic:+.3g}")}
    return win


# --------------------------------------------------------------------- result
def _result(setup: _Setup, baseline: State, baseline_doc: dict, state: State, analysis: dict,
            steps: list[dict], verdicts: dict, stop: str,
            ref_psd: Sequence[np.ndarray]) -> DiagnoseResult:
    """The final stage, the document and the histories (and the validation, if asked)."""
    final_doc = stage_document(state, setup.records, analysis, ref_psd)
    final_doc["stop_reason"] = stop
    setup.note(f"final: {state.model.name}" + (" + bias" if state.drift else "")
               + f" ({stop})")
    marginal = _marginal(setup, state, final_doc) if setup.marginalise else None
    ext = marginal.state if marginal is not None else state
    honest, prior = _honest_noise(setup, state, ext, marginal, final_doc)
    _robust_errors(final_doc)
    if setup.segment_check:
        _segment_check(setup, ext, honest, prior, final_doc)
    problems = outside_aircraft(final_doc["estimates"], state.model.aircraft)
    if marginal is not None:
        problems = list(marginal.problems) + problems
    final_doc["problems"] = problems
    for problem in problems[len(marginal.problems) if marginal is not None else 0:]:
        setup.note(f"final: ERROR: {problem}")
    # both forms of the final derivatives, from the final estimates and standard errors
    final_doc["derivatives"] = derivative_forms(
        state.model, {k: tuple(v) for k, v in final_doc["estimates"].items()
                      if k in state.model.parameter_names})
    added = set(state.effects)
    data = {"baseline": baseline_doc, "steps": steps,
            "rejected": [v for c, v in verdicts.items() if c not in added],
            "final": final_doc,
            "conditioning": conditioning_document(setup.choice, state, setup.outputs,
                                                  setup.records, ext),
            "records": [r.source or r.name for r in setup.records],
            "tests": {"whiteness": analysis["test"],
                      "score": "Lagrange-multiplier (score) test, chi-square with k dof",
                      "comparison": ("likelihood ratio (Bonferroni over candidates scored, "
                                     f"alpha = {setup.alpha:g}) and BIC"),
                      "fit_percent": FIT_DEFINITION,
                      "n_observations": state.n_obs}}
    if marginal is not None:
        data["marginalised"] = marginal.to_json(estimate_table(state))
    if setup.pressure:
        data["dynamic_pressure"] = setup.pressure
    for doc in (baseline_doc, final_doc):
        doc["units"] = document_units(doc)
    marginalised = data.get("marginalised", {})
    data["units"] = parameter_units(
        [*baseline_doc["units"], *final_doc["units"],
         *(n for s in steps for n in s.get("parameters") or {}),
         *(n for e in marginalised.get("effects", []) for n in e.get("parameters") or {}),
         *(marginalised.get("conditional_estimates") or {})])
    histories = {"baseline": state_histories(baseline, setup.records),
                 "final": state_histories(state, setup.records)}
    val_hist = _validate(setup, baseline, state, data) if setup.validate else None
    return DiagnoseResult(data=data, band=setup.choice, baseline_fit=baseline.fit,
                          final_fit=state.fit, baseline_spectra=baseline.spectra,
                          final_spectra=state.spectra, histories=histories,
                          validation_histories=val_hist, marginal=marginal)


def _marginal(setup: _Setup, state: State, final_doc: dict) -> Marginal:
    """Marginalise the nuisance effects; their estimates replace ``final_doc``'s."""
    marginal = marginalise(state, setup.candidates, setup.fixed, data_system=setup.data_system)
    for problem in marginal.problems:
        setup.note(f"final: ERROR: {problem}")
    if marginal.nuisance:
        setup.note("final: marginalised " + ", ".join(n.effect for n in marginal.nuisance))
        final_doc["estimates"] = marginal.estimates
        final_doc["standard_errors_corrected"] = marginal.corrected
    return marginal


def _honest_noise(setup: _Setup, state: State, ext: State, marginal: Marginal | None,
                  final_doc: dict) -> tuple[FitResult, dict | None]:
    """The final answer under the honest noise model; ``final_doc`` records which.

    The loop decides with white noise in each output (its tests are
    calibrated for it). The final estimates are refitted under
    ``setup.noise_model`` (``"auto"``: :func:`downwash.estimation.choose_noise_model`
    picks white, per-band or per-band correlated noise from the residual),
    with the nuisance effects and their priors of the marginal answer; where
    a coloured model is chosen its estimates and standard errors replace the
    white ones of the model's parameters (the drifts keep theirs).
    ``ext`` is the final model with its nuisance effects (``state`` without
    marginalisation). Returns that fit and its priors. The nuisance
    effects' estimates (``marginal.nuisance_estimates``, the JSON's
    ``marginalised`` entry) become the refit's too, drifts excepted.
    """
    held = ext.fit.parameter_map.fixed  # the user's, the declared-exact, those at a bound
    prior = {p: v for n in (marginal.nuisance if marginal is not None else ())
             if n.effect != BIAS for p, v in n.prior.items() if p not in held}
    fixed = {k: float(v) for k, v in held.items() if k in ext.model.parameter_names}
    start = {k: v for k, v in ext.fit.values.items() if k in ext.fit.free}
    honest = fit(ext.spectra, ext.model, fixed=fixed, start=start, prior=prior or None,
                 noise_model=setup.noise_model)
    honest = _more_mass(setup, ext, honest, fixed, prior, final_doc, state.fit)
    final_doc["noise_model"] = honest.noise_model
    final_doc["noise_model_reason"] = honest.noise_model_reason
    setup.note(f"final: noise model {honest.noise_model} ({honest.noise_model_reason})")
    if honest.noise_model == "white":
        return honest, prior or None
    table = honest.estimate_table()
    corrected = honest.estimate_table(corrected=True)
    for name in state.model.parameter_names:
        if name in table and name in final_doc["estimates"]:
            final_doc["estimates"][name] = [float(v) for v in table[name]]
            final_doc["standard_errors_corrected"][name] = float(corrected[name][1])
    if marginal is not None:  # the nuisance values behind the final answer are the refit's
        for name in marginal.nuisance_estimates:
            if name in table:
                marginal.nuisance_estimates[name] = [float(v) for v in table[name]]
    return honest, prior or None


def _more_mass(setup: _Setup, ext: State, honest: FitResult, fixed: dict[str, float],
               prior: dict, final_doc: dict, without: FitResult) -> FitResult:
    """Of two optima with the nuisances free, the one with more posterior mass.

    The nuisances' freedom can make a narrow peak above the physical optimum
    (as :func:`downwash.posterior.run._mode_with_more_mass` describes for
    ``sample``); the answer is refitted from the optimum with the nuisances
    held at their prior means (:func:`~downwash.estimation.second_optimum`, started
    from ``without``: the loop's fit of the final model without them) and
    the one of the two with the larger Laplace mass is kept, with a note and
    ``final_doc["optimum"]`` saying which (``"broad"``: the refitted one, with
    both optima's log-likelihoods and Laplace masses). An optimum whose
    estimates lie further outside their physical ranges is never kept
    (:func:`~downwash.estimation.second_optimum` does not return it).
    """
    held = {p: m for p, (m, _) in prior.items() if p in honest.free}
    if not held:
        return honest
    try:
        other = second_optimum(honest, ext.spectra, ext.model, held=held, fixed=fixed,
                               prior=prior, start={k: v for k, v in without.values.items()
                                                   if k in without.free
                                                   and k in ext.model.parameter_names})
    except (np.linalg.LinAlgError, FloatingPointError, ValueError, SettingsError):
        return honest
    if other is None:
        return honest
    mass = laplace_log_mass(honest, prior), laplace_log_mass(other, prior)
    if not mass[1] > mass[0] + SAME_OPTIMUM:
        return honest
    setup.note(f"final: two optima with the nuisances free; the answer is the one with more "
               f"posterior mass (Laplace {mass[1]:.1f} against {mass[0]:.1f}), not the higher, "
               f"narrower peak (log-likelihood {honest.loglik:.2f} against {other.loglik:.2f})")
    final_doc["optimum"] = {"kept": "broad", "laplace_log_mass": [mass[1], mass[0]],
                            "loglik": [float(other.loglik), float(honest.loglik)],
                            "passed_over": {n: float(honest.values[n]) for n in honest.free}}
    other.noise_model_reason = honest.noise_model_reason
    return other


def _robust_errors(final_doc: dict) -> None:
    """The final standard errors become the noise-robust sandwich's (the Laplace ones are kept).

    ``standard_errors_corrected`` holds, for every final estimate, the sandwich
    whose meat is :func:`downwash.estimation.cluster_robust_meat`: it holds
    whatever the noise spectrum and cross-output correlation. The Fisher
    (Laplace) standard errors move to ``final_doc["standard_errors_fisher"]``.
    """
    fisher = {}
    for name, (_, se) in final_doc["estimates"].items():
        robust = final_doc["standard_errors_corrected"].get(name)
        if robust is not None and math.isfinite(robust) and robust > 0:
            fisher[name] = float(se)
            final_doc["estimates"][name][1] = float(robust)
    final_doc["standard_errors_fisher"] = fisher


def _segment_check(setup: _Setup, ext: State, honest: FitResult, prior: dict | None,
                   final_doc: dict) -> None:
    """The repeat check inside the maneuvers (:mod:`~downwash.diagnose.segments`).

    Its scale factors multiply the final standard errors (both columns) of
    every parameter ``final_doc["estimates"]`` holds (drifts excepted: they are
    not in the halves' model); ``final_doc["segment_check"]`` records the check.
    """
    check = check_segments(honest, ext.records, setup.band, prior)
    final_doc["segment_check"] = check.to_json()
    if not check.checked:
        setup.note(f"final: repeat check inside the maneuver not made ({check.reason})")
        return
    scaled = {n: s for n, s in check.scale.items() if s > 1.0 and n in final_doc["estimates"]}
    for name, s in scaled.items():
        final_doc["estimates"][name][1] = float(final_doc["estimates"][name][1] * s)
        if name in final_doc["standard_errors_corrected"]:
            final_doc["standard_errors_corrected"][name] = float(
                final_doc["standard_errors_corrected"][name] * s)
    setup.note("final: halves of the maneuver " + (
        "disagree: standard errors scaled, " + ", ".join(f"{n} x{s:.2f}"
                                                         for n, s in scaled.items())
        if scaled else "agree within their errors"))


def _validate(setup: _Setup, baseline: State, final: State, data: dict) -> dict:
    """Predict the validation maneuvers by both models; add ``validation`` to ``data``."""
    setup.note(f"validating on {len(setup.validate)} maneuver(s)")
    before = validation(baseline.model, baseline.fit.theta, setup.validate, setup.band,
                        setup.outputs)
    after = validation(final.model, final.fit.theta, setup.validate, setup.band,
                       setup.outputs, before["noise_psd"])
    data["validation"] = {"records": [r.source or r.name for r in setup.validate],
                          "error_before": before["error"], "error_after": after["error"],
                          "note": "drift (bias) is a property of a maneuver and is not "
                                  "carried to the validation maneuvers"}
    return {"baseline": before["histories"], "final": after["histories"]}


def _without_notes(record):
    """The record with its notes dropped: diagnose must not see a simulation's truth."""
    return record.replace(notes=())
