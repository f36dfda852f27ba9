"""The ``fit`` sub-command: maximum likelihood with Cramér-Rao bounds, printed or as JSON."""

from __future__ import annotations

import textwrap
import warnings

import numpy as np

from downwash.cli.common import (
    FORCE_CHECKS_HELP,
    NOISE_MODEL_CHOICES,
    RECORD_HELP,
    add_aircraft_option,
    add_band_options,
    add_dynamic_pressure_option,
    add_model_option,
    add_outputs_option,
    aircraft_for,
    check_lift_slope,
    condition_doc,
    condition_sources,
    correlation_table,
    format_table,
    implausible_estimates,
    load_records,
    number,
    numerical_failure,
    parse_fix,
    parse_outputs,
    print_json,
    setup_model,
)
from downwash.errors import SettingsError
from downwash.estimation import fit
from downwash.estimation.band_reach import band_reach_notes
from downwash.models import document_units, parameter_unit
from downwash.models.forms import derivative_forms
from downwash.records import DownwashWarning

__all__ = ["add_fit_parser", "cmd_fit"]

def cmd_fit(args) -> int:
    """Maximum-likelihood fit."""
    records = load_records(args.records, args.drop_nan, force=args.force)
    aircraft, flight = aircraft_for(records, args.aircraft)
    fixed = parse_fix(args.fix)
    band = tuple(args.band) if args.band else None
    setup = setup_model(records, args.model, aircraft, flight, band, fixed,
                        parse_outputs(args.outputs), dynamic_pressure=args.dynamic_pressure)
    model, spectra, outputs = setup.model, setup.spectra, setup.outputs
    ties = {}
    if args.tie:
        if model.dimensional or aircraft.tail_arm is None:
            raise SettingsError("--tie needs a non-dimensional model and the tail arm")
        ties["Cm_q"] = ("CL_q", -aircraft.tail_arm / aircraft.wing_chord)
    with numerical_failure("the maximum-likelihood fit"):
        result = fit(spectra, model, fixed=fixed, ties=ties, noise_model=args.noise_model)
    data = result.to_json()
    data["model"] = setup.name
    data["records"] = [r.source or r.name for r in records]
    data["fit_error"] = _fit_error(result)
    data["derivatives"] = derivative_forms(model, data["estimates"])
    if setup.drift:
        data["drift"] = {n: list(v) for n, v in setup.drift.items()}
    if setup.dynamic_pressure:
        data["dynamic_pressure"] = setup.dynamic_pressure
    data["units"] = document_units(data)
    data.update(condition_doc(model.aircraft, model.flight,
                              condition_sources(records, args.aircraft)))
    check_lift_slope(data["estimates"], force=args.force)
    data["implausible"] = implausible_estimates(data["estimates"])
    data["band_notes"] = band_reach_notes(records, model, result.theta, result.band_rad_s,
                                          free=result.free)
    for message in [*data["implausible"], *data["band_notes"]]:
        warnings.warn(message, DownwashWarning, stacklevel=2)
    if args.json:
        print_json(data)
        return 0
    _print_fit(data, model, outputs)
    return 0


def _print_fit(data: dict, model, outputs) -> None:
    """The fit's tables: estimates with units, drifts, correlation, error, the other form."""
    print(f"model {data['model']}, {data['n_frequencies']} frequencies "
          f"{data['band_rad_s'][0]:.3g}..{data['band_rad_s'][1]:.3g} rad/s, "
          f"outputs {', '.join(outputs)}")
    fc, mp = data["flight_condition"], data["mass_properties"]
    print(textwrap.fill(f"flight condition: airspeed {fc['airspeed_m_s']:.5g} m/s, density "
                        f"{fc['density_kg_m3']:.4g} kg/m^3 (from {fc['source']})", width=100,
                        subsequent_indent="  "))
    print(textwrap.fill(f"aircraft {mp['aircraft']}: mass {number(mp['mass_kg'], '.5g')} kg, "
                        f"pitch inertia {number(mp['pitch_inertia_kg_m2'], '.6g')} kg m^2, "
                        f"wing area {mp['wing_area_m2']:.4g} m^2, chord "
                        f"{mp['wing_chord_m']:.4g} m (from {mp['source']})", width=100,
                        subsequent_indent="  "))
    corrected = data["standard_errors_corrected"]
    rows = []
    for name, (value, se) in data["estimates"].items():
        tag = "fixed" if name in data["fixed"] else "tied" if name in data["ties"] else ""
        rows.append([name, parameter_unit(name) or "-", number(value, ".6g"), number(se, ".3g"),
                     number(corrected.get(name), ".3g"), tag])
    for name, (value, se) in data.get("drift", {}).items():
        unit = parameter_unit(name.split("[")[0]) or "-"
        rows.append([name, unit, number(value, ".6g"), number(se, ".3g"), "-", "bias"])
    print(format_table(["parameter", "unit", "estimate", "std error", "corrected", "note"],
                       rows, keep=2))
    print(textwrap.fill(noise_model_sentence(data), width=100, subsequent_indent="  "))
    print("std error: Cramér-Rao bound under that noise model; corrected: sandwich for the "
          "residual's\n  remaining colour")
    if "drift" in data:
        print("bias: output drifts estimated as diagnose does and removed from the records "
              "before the fit")
    print("correlation:")
    print(correlation_table(data["correlation"]["names"], data["correlation"]["matrix"]))
    print("fit error (relative residual RMS of the spectra): "
          + ", ".join(f"{k}={v:.3g}" for k, v in data["fit_error"].items()))
    forms = data["derivatives"]
    other = forms["nondimensional" if model.dimensional else "dimensional"]
    if other:
        print(("non-dimensional" if model.dimensional else "dimensional")
              + " form (same fit, linear in the flight condition and mass properties):")
        print(format_table(["parameter", "unit", "estimate", "std error"],
                           [[n, parameter_unit(n) or "-", number(v, ".6g"), number(se, ".3g")]
                            for n, (v, se) in other.items()], keep=2))
    for name, reason in forms["missing"].items():
        print(f"{name}: not computed ({reason})")


def noise_model_sentence(data: dict) -> str:
    """Which noise model weighs the fit, and why: given, or chosen by ``auto`` from the residual.

    The estimates depend on it (a coloured or coherent residual weighs the
    frequencies and outputs differently), so an automatic choice is said as
    one, with the command that gives the white-noise fit beside it.
    """
    model = data.get("noise_model", "white")
    reason = data.get("noise_model_reason", "given")
    if reason == "given":
        return f"noise model: {model} (given by --noise-model)"
    text = (f"noise model: {model}, chosen by --noise-model auto (the default) because {reason}")
    if model != "white":
        text += ("; the estimates depend on the noise model: --noise-model white gives the "
                 "white-noise fit to compare")
    return text


def _fit_error(result) -> dict[str, float]:
    """Relative RMS of the spectral residual per output, over all maneuvers."""
    num, den = {}, {}
    for lk, res in zip(result.likelihoods, result.residuals(), strict=True):
        for i, o in enumerate(lk.output_names):
            num[o] = num.get(o, 0.0) + float(np.sum(np.abs(res[i]) ** 2))
            den[o] = den.get(o, 0.0) + float(np.sum(np.abs(lk.spectrum.outputs[i]) ** 2))
    return {o: float(np.sqrt(num[o] / den[o])) if den[o] > 0 else float("nan") for o in num}


def add_fit_parser(subparsers) -> None:
    """Add the ``fit`` sub-command to the ``downwash`` parser."""
    f = subparsers.add_parser("fit", help="maximum-likelihood fit with Cramér-Rao bounds")
    f.add_argument("records", nargs="+", metavar="RECORD", help=RECORD_HELP)
    add_aircraft_option(f)
    add_model_option(f)
    f.add_argument("--fix", action="append", metavar="NAME=VALUE",
                   help="hold a parameter at a value (may be repeated)")
    f.add_argument("--tie", action="store_true", help="tie Cm_q = -(l/c) CL_q")
    add_band_options(f)
    add_dynamic_pressure_option(f)
    add_outputs_option(f)
    f.add_argument("--force", action="store_true", help=FORCE_CHECKS_HELP)
    f.add_argument("--noise-model", default="auto", choices=NOISE_MODEL_CHOICES,
                   help="noise of the residual: auto (default: white unless the residual is "
                        "coloured or correlated between outputs, see the README), white, bands "
                        "(a level per sub-band and output) or bands-correlated (a covariance "
                        "per sub-band)")
    f.add_argument("--json", action="store_true", help="print the fit as JSON")
    f.set_defaults(func=cmd_fit)
