"""Summaries of results: the ``summary`` table and the PSIS-LOO comparison of several."""

from __future__ import annotations

import json
from collections.abc import Mapping

import numpy as np

from downwash.aircraft import Aircraft
from downwash.errors import RecordError
from downwash.models import parameter_unit
from downwash.priors.nuisances import outside_aircraft
from downwash.results import schema

__all__ = ["loo_compare", "summarize"]


def loo_compare(trees: Mapping[str, object]) -> dict:
    """PSIS-LOO comparison of several results fitted to the same spectra.

    Parameters
    ----------
    trees : mapping
        Label -> result DataTree (each with the ``spectrum`` log-likelihood).

    Returns
    -------
    dict
        Label -> ``elpd_loo``, its standard error, ``p_loo``, the largest
        Pareto k, and ``elpd_diff`` / ``dse`` relative to the best model.

    Raises
    ------
    RecordError
        If the results were not fitted to the same coefficients.
    """
    import arviz_stats as az  # only commands that compare or summarise; not arviz (matplotlib)

    sizes = {k: int(t[schema.LOG_LIKELIHOOD][schema.POINTWISE].shape[-1])
             for k, t in trees.items()}
    if len(set(sizes.values())) != 1:
        raise RecordError(f"results have different numbers of observations {sizes}: "
                          "compare models fitted to the same records and band")
    loos = {k: az.loo(t, var_name=schema.POINTWISE, pointwise=True) for k, t in trees.items()}
    best = max(loos, key=lambda k: loos[k].elpd)
    out = {}
    for k, lo in loos.items():
        diff = np.asarray(lo.elpd_i).ravel() - np.asarray(loos[best].elpd_i).ravel()
        out[k] = {"elpd_loo": float(lo.elpd), "se": float(lo.se), "p_loo": float(lo.p),
                  "max_pareto_k": float(np.max(np.asarray(lo.pareto_k))),
                  "elpd_diff": float(diff.sum()),
                  "dse": float(np.sqrt(diff.size * np.var(diff)))}
    return out


def _parameter_rows(tree, names: list[str]) -> dict[str, dict]:
    """Posterior moments, convergence diagnostics and the ML facts of each sampled name."""
    import arviz_stats as az  # see loo_compare

    tau = schema.attr_json(tree, schema.TAU, {})
    units = schema.stored_units(tree)
    ml = schema.ml_estimates(tree)
    ml_se = schema.ml_standard_errors(tree)
    ml_corrected = schema.ml_standard_errors(tree, corrected=True)
    post = tree[schema.POSTERIOR]
    params = {}
    for n in names:
        x = np.asarray(post[n].values)  # (chain, draw)
        flat = x.reshape(-1)
        params[n] = {
            "mean": float(flat.mean()), "sd": float(flat.std(ddof=1)),
            "q05": float(np.quantile(flat, 0.05)), "q95": float(np.quantile(flat, 0.95)),
            "ess_bulk": float(az.ess(x, method="bulk")),
            "r_hat": float(az.rhat(x)),
            "tau": float(tau.get(n, np.nan)),
            "ml": ml.get(n), "crb": ml_se.get(n), "crb_corrected": ml_corrected.get(n),
            "unit": units.get(n) or parameter_unit(n),
        }
    return params


def summarize(tree) -> dict:
    """Summary of a posterior result (the ``summary --json`` layout).

    Returns
    -------
    dict
        ``parameters`` (unit, mean, sd, q05, q95, ess_bulk, r_hat, tau, plus the
        ML estimate, its Cramér-Rao bound and the bound corrected for coloured
        residuals where recorded), ``correlation``
        (posterior) and ``crb_correlation``, ``converged``, ``n_steps``,
        ``n_walkers`` and the convergence message; ``guide`` (the independence
        move's guide and the walker-evaluations of its pilot) where recorded;
        ``drift_removed`` (the ``+bias`` drifts the posterior is conditional
        on) where recorded; ``band_notes`` (a short-period root above the
        band's top, :func:`~downwash.estimation.band_reach.band_reach_notes`;
        empty where none, or for results written before); ``dynamic_pressure``
        (its conditioning of the records) where made; ``nuisances`` (the
        data-system nuisances sampled and held fixed, their priors and
        sources, posteriors, the ones left out, and ``problems``: posteriors
        pressed against a physical bound) where the run sampled any.
    """
    names = json.loads(tree.attrs[schema.SAMPLED_NAMES])
    _, mat = schema.posterior_matrix(tree, names)
    corr = np.corrcoef(mat.T) if mat.shape[1] > 1 else np.ones((1, 1))
    out = {"parameters": _parameter_rows(tree, names),
           "correlation": {"names": names, "matrix": np.round(corr, 6).tolist()},
           "converged": bool(tree.attrs[schema.CONVERGED]),
           "n_steps": int(tree.attrs[schema.N_STEPS]),
           "n_walkers": int(tree.attrs[schema.N_WALKERS]),
           "message": str(tree.attrs.get(schema.CONVERGENCE_MESSAGE, "")),
           "model": schema.model_name(tree),
           "prior_file": str(tree.attrs.get(schema.PRIOR_FILE, "")),
           "noise_model": schema.noise_model(tree),
           "likelihood_adjustment": str(tree.attrs.get(schema.LIKELIHOOD_ADJUSTMENT, "none")),
           "robust_ratio": _finite_or_none(tree.attrs.get(schema.ROBUST_RATIO)),
           "robust_p_value": _finite_or_none(tree.attrs.get(schema.ROBUST_P_VALUE))}
    guide = schema.attr_json(tree, schema.GUIDE)
    if guide:
        out["guide"] = guide
    drift = schema.attr_json(tree, schema.DRIFT_REMOVED)
    if drift:
        out["drift_removed"] = drift
    pressure = schema.attr_json(tree, schema.DYNAMIC_PRESSURE)
    if pressure:
        out["dynamic_pressure"] = pressure
    out["band_notes"] = schema.attr_json(tree, schema.BAND_NOTES) or []
    nuisances = schema.attr_json(tree, schema.DATA_SYSTEM_NUISANCES)
    if nuisances:
        stored = schema.stored_aircraft(tree)
        out["nuisances"] = _nuisances(nuisances, out["parameters"],
                                      stored[0] if stored is not None else None)
    cov = schema.ml_covariance(tree)
    if cov is not None:
        cov_names, c = cov
        se = np.sqrt(np.clip(np.diag(c), 1e-300, None))
        out["crb_correlation"] = {"names": cov_names,
                                  "matrix": np.round(c / np.outer(se, se), 6).tolist()}
    return out


NEAR_BOUND_SD = 1.0
"""A nuisance whose posterior mean lies within this many posterior sd of a finite physical
bound is pressed against it: the data want it outside (an error of the report)."""


def _nuisances(stored: dict, params: Mapping[str, dict], aircraft: Aircraft | None = None
               ) -> dict:
    """The summary's ``nuisances``: what was sampled, each prior, posterior and problem.

    ``problems`` holds a sentence for each sampled nuisance whose posterior
    presses against a finite physical bound (a vane outside the aircraft, an
    input delay below its tolerance), and for a sensor position whose
    posterior mean lies outside the aircraft
    (:func:`~downwash.priors.nuisances.outside_aircraft`: beyond its length,
    or the bound its tail arm gives where it gives no length): not an answer,
    but the sign that the model misses something the data hold.
    """
    out = {"sampled": list(stored.get("sampled", [])), "fixed": stored.get("fixed", {}),
           "notes": list(stored.get("notes", [])), "priors": {}, "posterior": {},
           "problems": []}
    for n in stored.get("nuisances", []):
        name = n["parameter"]
        out["priors"][name] = {"prior": n["prior"], "source": n["source"],
                               "bounds": n["bounds"]}
        row = params.get(name)
        if row is None:
            continue
        out["posterior"][name] = {k: row[k] for k in ("mean", "sd", "q05", "q95")}
        for bound in n["bounds"]:
            if bound is not None and abs(row["mean"] - bound) < NEAR_BOUND_SD * row["sd"]:
                out["problems"].append(
                    f"{name}: posterior {row['mean']:.4g} +- {row['sd']:.2g} "
                    f"{row.get('unit') or ''} presses against its physical bound {bound:.4g} "
                    f"({n['source']}): not an answer; the model misses something the data "
                    "hold")
    out["problems"] += outside_aircraft(
        {n: [row["mean"], row["sd"]] for n, row in out["posterior"].items()}, aircraft)
    return out


def _finite_or_none(value) -> float | None:
    """A finite float, or None (JSON has no NaN)."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    return value if np.isfinite(value) else None
