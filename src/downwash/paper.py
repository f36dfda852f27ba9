"""Reproduction of the paper's computer-data study (Tables 2-3, Eqs 19-20).

Computer data as the paper made them: the frequency responses alpha/delta_e and
q/delta_e of the seed aircraft with the true Table 2 values, 100 points evenly
spaced over 0.1-10 rad/s, no noise. The quasi-steady model with the tie
Cm_q = -(l/c) CL_q is fitted to data generated (a) with the vortex-system
downwash and (b) with the classical lag of downwash. Nothing is tuned to hit
the printed Table 3: ``ERRATA.md`` records that an independent re-computation
could not reproduce it, and the report states the gap.
"""

from __future__ import annotations

import numpy as np

from downwash.aircraft import (
    SEED_TAIL_LIFT_SLOPE,
    SEED_TRUTH,
    builtin_aircraft,
)
from downwash.estimation import FitResult, fit
from downwash.models import build_model, parameter_unit
from downwash.spectra.spectrum import frequency_response_spectrum

__all__ = ["PUBLISHED_TABLE3", "TABLE3_PARAMETERS", "paper_data", "reproduce",
           "reproduce_markdown"]

TABLE3_PARAMETERS = ("CL_alpha", "CL_q", "CL_delta_e", "Cm_alpha", "Cm_delta_e", "Cm_q")
"""Row order of Table 3."""

PUBLISHED_TABLE3: dict[str, tuple[float, float]] = {
    "CL_alpha": (5.07, 0.042),
    "CL_q": (7.33, 0.11),
    "CL_delta_e": (0.74, 0.03),
    "Cm_alpha": (-0.69, 0.01),
    "Cm_delta_e": (-2.31, 0.02),
    "Cm_q": (-24.06, 0.20),
}
"""Table 3 of the paper: quasi-steady extraction from vortex-downwash data (value, se)."""

PUBLISHED_EQ19 = -7.02
PUBLISHED_EQ20 = -0.85

OUTPUTS = ("alpha", "q")


def paper_data(generator: str = "unsteady-downwash", n: int = 100,
               band: tuple[float, float] = (0.1, 10.0)):
    """The paper's noise-free frequency-response data.

    Parameters
    ----------
    generator : str
        Model generating the data (``unsteady-downwash`` or ``downwash-lag``).
    n : int
        Number of evenly spaced frequencies.
    band : (float, float)
        Band [rad/s].

    Returns
    -------
    spectrum : Spectrum
    model : ShortPeriodModel
    theta : ndarray
        True parameters.
    """
    aircraft, flight = builtin_aircraft("seed")
    model = build_model(generator, aircraft, flight, outputs=OUTPUTS)
    theta = np.array([SEED_TRUTH[p] for p in model.parameter_names])
    omega = np.linspace(band[0], band[1], n)
    spec = frequency_response_spectrum(omega, model.frequency_response(omega, theta), OUTPUTS,
                                       name=f"seed-{generator}")
    return spec, model, theta


def _offset_start(names) -> dict[str, float]:
    """Start 20% away from the truth, as the paper offset its initial values."""
    return {p: 1.2 * SEED_TRUTH[p] for p in names}


def _tied_quasi_steady_fit(spec) -> FitResult:
    aircraft, flight = builtin_aircraft("seed")
    qs = build_model("quasi-steady", aircraft, flight, outputs=OUTPUTS)
    lc = aircraft.tail_arm / aircraft.wing_chord
    return fit(spec, qs, ties={"Cm_q": ("CL_q", -lc)},
               start=_offset_start([p for p in qs.parameter_names if p != "Cm_q"]))


def _max_abs_offdiag(corr: np.ndarray) -> float:
    c = np.abs(np.asarray(corr)).copy()
    np.fill_diagonal(c, 0.0)
    return float(c.max()) if c.size > 1 else 0.0


def reproduce() -> dict:
    """Run the computer-data study and return the report dictionary.

    Returns
    -------
    dict
        Keys ``table3`` (``published``, ``vortex``, ``classical_lag``, plus
        ``truth``, ``standard_errors`` and ``gap``), ``eq19_Cm_alpha_dot``,
        ``eq20_Cm_alpha_apparent``, ``correlations`` and
        ``recovery_max_rel_error``, and the published values of Eqs 19-20.
    """
    aircraft, flight = builtin_aircraft("seed")
    lc = aircraft.tail_arm / aircraft.wing_chord
    product = SEED_TRUTH["downwash_product"]
    eq19 = -2.0 * lc**2 * product
    factor = flight.density * aircraft.wing_area * aircraft.wing_chord / (4.0 * aircraft.mass)
    eq20 = SEED_TRUTH["Cm_alpha"] - factor * eq19 * SEED_TRUTH["CL_alpha"]

    spec_v, model_v, theta_v = paper_data("unsteady-downwash")
    spec_l, _, _ = paper_data("downwash-lag")
    fit_v = _tied_quasi_steady_fit(spec_v)
    fit_l = _tied_quasi_steady_fit(spec_l)
    est_v, est_l = fit_v.estimate_table(), fit_l.estimate_table()

    free = fit(spec_v, model_v, start=_offset_start(model_v.parameter_names))
    fixed = fit(spec_v, model_v, fixed={"downwash_product": product},
                start=_offset_start([p for p in model_v.parameter_names
                                     if p != "downwash_product"]))
    rel = np.abs(free.theta - theta_v) / np.abs(theta_v)
    published = {k: v for k, (v, _) in PUBLISHED_TABLE3.items()}
    table3 = {
        "published": published,
        "vortex": {k: est_v[k][0] for k in TABLE3_PARAMETERS},
        "classical_lag": {k: est_l[k][0] for k in TABLE3_PARAMETERS},
        "truth": {k: SEED_TRUTH[k] for k in TABLE3_PARAMETERS},
        "standard_errors": {"published": {k: s for k, (_, s) in PUBLISHED_TABLE3.items()},
                            "vortex": {k: est_v[k][1] for k in TABLE3_PARAMETERS},
                            "classical_lag": {k: est_l[k][1] for k in TABLE3_PARAMETERS}},
        "gap": {
            "vortex_minus_published": {k: est_v[k][0] - published[k] for k in TABLE3_PARAMETERS},
            "classical_lag_minus_published": {k: est_l[k][0] - published[k]
                                              for k in TABLE3_PARAMETERS},
            "published_minus_truth": {k: published[k] - SEED_TRUTH[k]
                                      for k in TABLE3_PARAMETERS},
            "vortex_minus_truth": {k: est_v[k][0] - SEED_TRUTH[k] for k in TABLE3_PARAMETERS},
            "classical_lag_minus_truth": {k: est_l[k][0] - SEED_TRUTH[k]
                                          for k in TABLE3_PARAMETERS},
        },
    }
    return {
        "table3": table3,
        "eq19_Cm_alpha_dot": eq19,
        "eq19_published": PUBLISHED_EQ19,
        "eq20_Cm_alpha_apparent": eq20,
        "eq20_published": PUBLISHED_EQ20,
        "cm_q_shift": {"vortex": est_v["Cm_q"][0] - SEED_TRUTH["Cm_q"],
                       "classical_lag": est_l["Cm_q"][0] - SEED_TRUTH["Cm_q"],
                       "published": published["Cm_q"] - SEED_TRUTH["Cm_q"]},
        "correlations": {
            "product_free": {
                "Cm_alpha|Cm_q": free.correlation_of("Cm_alpha", "Cm_q"),
                "Cm_alpha|downwash_product": free.correlation_of("Cm_alpha", "downwash_product"),
                "Cm_q|downwash_product": free.correlation_of("Cm_q", "downwash_product"),
            },
            "product_fixed_max_abs": _max_abs_offdiag(fixed.correlation),
        },
        "recovery_max_rel_error": float(rel.max()),
        "data": {"n_frequencies": int(spec_v.n_freq), "band_rad_s": list(spec_v.band),
                 "outputs": list(OUTPUTS), "noise": "none",
                 "tail_lift_slope": SEED_TAIL_LIFT_SLOPE, "tie": "Cm_q = -(l/c) CL_q"},
    }


def _agreement_sentence(t3: dict, key: str, label: str, rtol: float = 0.05) -> str:
    """Which parameters agree with the published Table 3 within ``rtol``, from the numbers."""
    close = [k for k in TABLE3_PARAMETERS
             if abs(t3[key][k] - t3["published"][k]) <= rtol * abs(t3["published"][k])]
    far = [k for k in TABLE3_PARAMETERS if k not in close]
    return (f"From {label}: within {rtol:.0%} of the published values: "
            f"{', '.join(close) or 'none'}; further away: {', '.join(far) or 'none'}.")


def reproduce_markdown(result: dict) -> str:
    """Markdown report of :func:`reproduce`'s result, stating every gap."""
    t3 = result["table3"]
    se = t3["standard_errors"]
    lines = ["# Reproducing the paper's computer-data study", "",
             "Data: seed aircraft (Tables 1-2), frequency responses alpha/de and q/de on "
             f"{result['data']['n_frequencies']} points over "
             f"{result['data']['band_rad_s'][0]:g}-{result['data']['band_rad_s'][1]:g} rad/s, "
             "no noise. Extraction: quasi-steady model, Cm_q = -(l/c) CL_q.", "",
             "## Table 3", "",
             "| parameter | unit | truth | published (se) | ours, vortex data (se) | gap to "
             "published | ours, classical-lag data (se) | gap to published |",
             "|---|---|---|---|---|---|---|---|"]
    for k in TABLE3_PARAMETERS:
        pub, pse = t3["published"][k], se["published"][k]
        v, vse = t3["vortex"][k], se["vortex"][k]
        c, cse = t3["classical_lag"][k], se["classical_lag"][k]
        lines.append(f"| {k} | {parameter_unit(k) or '-'} | {t3['truth'][k]:g} | {pub:g} "
                     f"({pse:g}) | {v:.4g} ({vse:.2g}) | "
                     f"{v - pub:+.3g} | {c:.4g} ({cse:.2g}) | {c - pub:+.3g} |")
    shift = result["cm_q_shift"]
    lines += ["",
              f"Shift of Cm_q from the truth: published {shift['published']:+.3g}, vortex data "
              f"{shift['vortex']:+.3g}, classical-lag data {shift['classical_lag']:+.3g}.",
              _agreement_sentence(t3, "vortex", "vortex-system downwash data"),
              _agreement_sentence(t3, "classical_lag", "classical-lag data"),
              "Nothing here is tuned to the printed table (see ERRATA.md).", "",
              "## Eqs 19-20", "",
              f"- Eq 19, Cm_alpha_dot = -2 (l/c)^2 (de/da) (CLa)_t = "
              f"{result['eq19_Cm_alpha_dot']:.4g} (published {result['eq19_published']:g})",
              f"- Eq 20, apparent Cm_alpha = {result['eq20_Cm_alpha_apparent']:.4g} "
              f"(published {result['eq20_published']:g}; with the corrected coefficient)", "",
              "## Correlations of the unsteady model", ""]
    for pair, r in result["correlations"]["product_free"].items():
        lines.append(f"- product free, {pair}: r = {r:+.4f}")
    fixed_r = result["correlations"]["product_fixed_max_abs"]
    lines += [f"- product fixed, largest |r|: {fixed_r:.4f}",
              "", f"Unsteady model fitted to its own data (product free): largest relative "
              f"error of any parameter {result['recovery_max_rel_error']:.2e}.", ""]
    return "\n".join(lines)
