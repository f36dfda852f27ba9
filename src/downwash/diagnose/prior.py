"""The posterior check of a diagnose result: a broad default prior, and PSIS-LOO of both models.

:func:`default_prior` gives a data-independent prior for a diagnose model;
:func:`posterior_comparison` samples the starting and the final model under it
and compares them by their expected log predictive density.
"""

from __future__ import annotations

import json
from collections.abc import Mapping

from downwash.diagnose.loop import DiagnoseResult
from downwash.diagnose.state import BIAS
from downwash.models import ShortPeriodModel, parameter_unit
from downwash.models.effects import EFFECTS
from downwash.posterior import sample_posterior
from downwash.priors import PriorSet, parse_prior
from downwash.results import loo_compare, summarize

__all__ = ["default_prior", "default_prior_text", "posterior_comparison", "sampled_parameters"]


def default_prior_text(model: ShortPeriodModel, fixed: Mapping[str, float] | None = None,
                       *, derivative_sd: float = 100.0,
                       normal: Mapping[str, tuple[float, float]] | None = None) -> str:
    """The prior file (TOML text) of :func:`default_prior`, for writing and editing.

    Parameters
    ----------
    model : ShortPeriodModel
        The model.
    fixed : mapping, optional
        Parameters held fixed.
    derivative_sd : float
        Standard deviation of the derivatives' Normal priors.
    normal : mapping, optional
        ``name -> (mean, sd)``: Normal priors that replace the defaults (the
        nuisance priors of :mod:`downwash.diagnose.marginal`).

    Returns
    -------
    str
        A prior file naming every parameter of ``model`` except the drifts of
        ``bias`` (diagnose removes those from the records; they are not sampled).
    """
    fixed = dict(fixed or {})
    effect_priors = {}
    for name in model.effect_names:
        effect_priors.update(EFFECTS[name].default_priors)
    lines = [f"model = {_toml_value(model.name)}",
             "description = " + _toml_value(f"weakly informative default: Normal(0, "
                                            f"{derivative_sd:g}) derivatives, effect defaults"),
             ""]
    for p in sampled_parameters(model):
        lines.append(f"[parameters.{p}]")
        if p in fixed:
            table = {"distribution": "Fixed", "value": float(fixed[p])}
        elif p in (normal or {}):
            mu, sd = normal[p]
            table = {"distribution": "Normal", "mu": float(mu), "sigma": float(sd)}
        elif p in effect_priors:
            table = effect_priors[p]
        else:
            table = {"distribution": "Normal", "mu": 0.0, "sigma": float(derivative_sd)}
        lines += [f"{key} = {_toml_value(value)}" for key, value in table.items()]
        if parameter_unit(p) and "unit" not in table:
            lines.append(f"unit = {_toml_value(parameter_unit(p))}")
        lines.append("")
    return "\n".join(lines)


def _toml_value(value) -> str:
    """A TOML value: a basic string (JSON's escapes are TOML's) or a float."""
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    return repr(float(value))


def sampled_parameters(model: ShortPeriodModel) -> tuple[str, ...]:
    """The parameters of ``model`` a prior names: all but the drifts of ``bias``."""
    drifts = set(EFFECTS[BIAS].parameters_nondim) if BIAS in model.effect_names else set()
    return tuple(p for p in model.parameter_names if p not in drifts)


def default_prior(model: ShortPeriodModel, fixed: Mapping[str, float] | None = None,
                  *, derivative_sd: float = 100.0,
                  normal: Mapping[str, tuple[float, float]] | None = None) -> PriorSet:
    """A broad, data-independent prior for a diagnose model.

    Derivatives get ``Normal(0, derivative_sd)`` (far wider than any short-period
    derivative), each effect parameter its effect's default prior, fixed
    parameters ``Fixed``; the noise is marginalised. The prior is written as a
    prior-file text (:func:`default_prior_text`) and parsed, so the result
    records it like any other.

    Parameters
    ----------
    model : ShortPeriodModel
        The model (without ``bias``: its drifts are not sampled).
    fixed : mapping, optional
        Parameters held fixed.
    derivative_sd : float
        Standard deviation of the derivatives' Normal priors.
    normal : mapping, optional
        ``name -> (mean, sd)``: Normal priors that replace the defaults.

    Returns
    -------
    PriorSet
    """
    text = default_prior_text(model, fixed, derivative_sd=derivative_sd, normal=normal)
    return parse_prior(text, f"<diagnose default prior for {model.name}>",
                       model.parameter_names, aircraft=model.aircraft,
                       outputs=model.outputs, model=model.name)


def posterior_comparison(result: DiagnoseResult, *, seed: int = 0, max_steps: int = 20000,
                         progress: bool = False) -> dict:
    """Sample the baseline and final models' posteriors and compare them by PSIS-LOO.

    Both models are fitted to the same spectra (the baseline's), under
    :func:`default_prior`; the effect found earns its place if the final
    model's expected log predictive density is higher by several of its
    standard errors. The final model is sampled with the nuisance effects
    the final answer was marginalised over (:mod:`downwash.diagnose.marginal`)
    under their Normal priors, except the drifts, which the sampler cannot
    represent; the posterior means and standard deviations of the final
    model's parameters then become ``result.data["final"]["estimates"]``
    (the final answer is the posterior; each sd times the ratio of the final
    answer's noise-robust standard error to its Laplace one, which includes
    the scale factor of the repeat check inside the maneuver), also returned
    as ``final_estimates``.

    Returns
    -------
    dict
        ``loo`` (per model: elpd_loo, se, p_loo, max Pareto k, elpd_diff, dse),
        ``prefers`` (the model with the higher elpd), ``converged`` and the
        posterior ``means`` of each model; or ``skipped`` with the reason when
        the final model holds a drift (``bias``), which the sampler cannot
        represent.
    """
    if any(s["effect"] == BIAS for s in result.data["steps"]):
        return {"skipped": "the final model holds drift (bias) terms, which are estimated "
                           "by diagnose's own least squares and cannot be sampled"}
    trees, converged, means, sds = {}, {}, {}, {}
    final_model, nuisance = _final_model(result)
    for label, f, model in (("baseline", result.baseline_fit, result.baseline_fit.model),
                            ("final", result.final_fit, final_model)):
        prior = default_prior(model, f.parameter_map.fixed,
                              normal=nuisance if label == "final" else None)
        # the likelihood as it is: the final answer widens the posterior sd by its own
        # sandwich-to-Laplace ratio (_widening), which an adjusted run would count twice
        run = sample_posterior(result.baseline_spectra, model, prior, seed=seed,
                               max_steps=max_steps, progress=progress, robust="off")
        trees[label] = run.tree
        converged[label] = bool(run.run.converged)
        summary = summarize(run.tree)["parameters"]
        means[label] = {n: p["mean"] for n, p in summary.items()}
        sds[label] = {n: p["sd"] for n, p in summary.items()}
    table = loo_compare(trees)
    prefers = max(table, key=lambda k: table[k]["elpd_loo"])
    final = {n: [float(means["final"][n]), float(sds["final"][n]) * _widening(result, n)]
             for n in result.data["final"]["estimates"] if n in means["final"]}
    result.data["final"]["estimates"].update(final)
    return {"loo": table, "prefers": prefers, "converged": converged, "means": means,
            "sds": sds, "final_estimates": final, "final_model": final_model.name,
            "marginalised": sorted(nuisance)}


def _widening(result: DiagnoseResult, name: str) -> float:
    """Factor on a posterior sd: noise-robust over Laplace standard error, times the halves'.

    The posterior's likelihood assumes the noise model, as the Laplace
    approximation does; the final answer's sandwich widens the Laplace
    standard error by a ratio, and the repeat check inside the maneuver by
    its scale factor: the posterior sd is widened by both.
    """
    final = result.data["final"]
    scale = (final.get("segment_check") or {}).get("scale", {}).get(name, 1.0)
    fisher = (final.get("standard_errors_fisher") or {}).get(name)
    robust = final.get("standard_errors_corrected", {}).get(name)
    if fisher and robust and fisher > 0:
        # the final answer's corrected se already carries the halves' scale
        return float(robust / fisher)
    return float(scale)


def _final_model(result: DiagnoseResult) -> tuple[ShortPeriodModel, dict]:
    """The final model with the marginalised nuisance effects (not the drifts), and their priors."""
    model, priors = result.final_fit.model, {}
    for n in (result.marginal.nuisance if result.marginal is not None else ()):
        if n.effect != BIAS:
            model = model.with_effect(n.effect)
            priors.update(n.prior)
    return model, priors
