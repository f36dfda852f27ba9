"""The diagnose report: Markdown text, and the report folder (report.md, diagnose.json, PNGs)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from downwash._files import json_text, prepare_report_folder, write_text_atomic
from downwash.diagnose.figures import plot_bode, plot_residual_spectra, plot_time_histories
from downwash.diagnose.loop import DiagnoseResult
from downwash.estimation.band_reach import TELLS_APART
from downwash.estimation.drift import BIAS
from downwash.models import OUTPUTS, SpeedAttitude, build_model, parameter_unit
from downwash.models.forms import DIMENSIONAL_OF
from downwash.plots import save_figure
from downwash.priors.defaults import default_prior_text
from downwash.priors.nuisances import NUISANCE_EFFECTS

__all__ = ["FINAL_MODEL", "FINAL_PRIOR", "final_band_option", "final_model_name",
           "final_outputs_option", "posterior_lines", "report_markdown", "write_report_folder"]

OUTPUT_UNITS = {"alpha": "rad", "q": "rad/s", "az": "m/s^2"}
"""Units of the outputs (the RMS column of the error tables)."""

DATA_SYSTEM_EFFECTS = frozenset(NUISANCE_EFFECTS.values())
"""Effects ``sample`` adds itself from the record's data system (left out of the next step)."""

FINAL_PRIOR = "final-prior.toml"
"""The prior file for the final model, written into the report folder."""

FINAL_MODEL = "final-model.txt"
"""The final model's name, written into the report folder."""


# ------------------------------------------------------------------- markdown
def _fmt_err(err: Mapping) -> str:
    outs = list(err["rms"])
    share = err.get("low_frequency_share", {})
    head = ("| output | RMS | fit % | variance below the band % | Theil |\n"
            "|---|---|---|---|---|\n")
    rows = "".join(f"| {o} [{OUTPUT_UNITS.get(o, '-')}] | {err['rms'][o]:.4g} | "
                   f"{err['fit_percent'][o]:.1f} | "
                   + (f"{100 * share[o]:.0f}" if o in share else "-") + " | "
                   f"{err['theil'][o]:.3f} |\n" for o in outs)
    return head + rows + f"\nlog-likelihood {err['loglik']:.2f}, cost {err['cost']:.4g}\n"


def _unit(name: str) -> str:
    """A parameter's unit for the tables (drifts ``drift_q[maneuver]`` included)."""
    return parameter_unit(name.split("[")[0]) or "-"


def _estimate_lines(stage: Mapping) -> list[str]:
    return (["| parameter | unit | estimate | std error |", "|---|---|---|---|"]
            + [f"| {n} | {_unit(n)} | {v:.5g} | {s:.3g} |"
               for n, (v, s) in stage["estimates"].items()])


def _head_lines(d: Mapping) -> list[str]:
    """Records, conditioning, tests and the starting model."""
    b = d["baseline"]
    lines = ["# downwash diagnose", "",
             f"Records: {', '.join(d['records'])}", "",
             "## Conditioning", ""]
    lines += [f"- {n}" for n in d["conditioning"]["band"]["notes"]]
    for s in d["conditioning"]["spectra"]:
        lines += [f"- {s['maneuver']}: " + "; ".join(s["notes"])]
    lines += ["- record notes: ignored (diagnose never reads them)", "",
              "## Tests", "", f"- whiteness: {d['tests']['whiteness']}",
              f"- tracing: {d['tests']['score']}",
              f"- comparison: {d['tests']['comparison']}"]
    if "fit_percent" in d["tests"]:
        lines += [f"- time domain: {d['tests']['fit_percent']}"]
    lines += ["",
              f"## Starting model: {b['model']}", "",
              f"Residual {'white' if b['residual_white'] else 'not white'} "
              f"(p = {b['whiteness_p']:.3g}).", "", _fmt_err(b["error"])]
    return lines + _estimate_lines(b) + [""]


def _step_lines(i: int, st: Mapping) -> list[str]:
    lines = [f"## Step {i}: add {st['effect']}", "",
             f"Score LM = {st['score']:.4g} (p = {st['score_p_value']:.3g}, explains "
             f"{100 * st['explained_fraction']:.1f}% of the weighted residual); "
             f"delta loglik {st['delta_loglik']:.3f}, LR p = {st['lr_p_value']:.3g}, "
             f"delta BIC {st['delta_bic']:.3f}.", "", "Parameters:", ""]
    lines += [f"- {n} = {v:.5g} +/- {s:.3g} {_unit(n)}"
              for n, (v, s) in st["parameters"].items()]
    lines += ["", "Error before:", "", _fmt_err(st["error_before"]), "Error after:", "",
              _fmt_err(st["error_after"]), "Derivative shifts:", "",
              "| derivative | unit | before | after |", "|---|---|---|---|"]
    lines += [f"| {n} | {_unit(n)} | {x:.5g} | {y:.5g} |"
              for n, (x, y) in st["derivative_shift"].items()]
    return lines + [""]


def _marginal_lines(d: Mapping) -> list[str]:
    """What the final estimates were marginalised over, and the conditional ones beside."""
    marg = d.get("marginalised")
    if not marg or not marg["effects"]:
        return []
    lines = ["", "The estimates above are marginalised over nuisance effects the data cannot "
             f"decide (kept with weakly informative priors in {marg['model']}: "
             "posterior mode, Laplace standard errors):", "",
             "| effect | why | parameter | prior | estimate | std error |",
             "|---|---|---|---|---|---|"]
    held = marg.get("at_bound", {})
    for e in marg["effects"]:
        for p, (v, s) in e["parameters"].items():
            pr = e["prior"].get(p)
            prior = (f"Normal({pr['mu']:.3g}, {pr['sigma']:.3g})" if pr is not None
                     else "declared exact")
            if p in held:
                prior += ", held at its bound"
            lines.append(f"| {e['effect']} | {e['why']} | {p} | {prior} | {v:.4g} | {s:.3g} |")
    final = d["final"]["estimates"]
    lines += ["", "Conditional on those effects being zero (the loop's own fit):", "",
              "| parameter | estimate | std error | marginal std error |", "|---|---|---|---|"]
    lines += [f"| {n} | {v:.5g} | {s:.3g} | {final[n][1]:.3g} |"
              for n, (v, s) in marg["conditional_estimates"].items() if n in final]
    return lines


def _final_lines(f: Mapping) -> list[str]:
    lines = [f"## Final model: {f['model']}" + (f"+{BIAS}" if BIAS in f["effects"] else ""),
             "", f"Stopped: {f['stop_reason']}. Residual "
             f"{'white' if f['residual_white'] else 'not white'} (p = {f['whiteness_p']:.3g}).",
             "", _fmt_err(f["error"])]
    lines += _estimate_lines(f)
    lines += [f"\n**Error:** {problem}" for problem in f.get("problems", [])]
    lines += _segment_lines(f)
    forms = f["derivatives"]
    if forms["dimensional"] and forms["nondimensional"]:
        lines += ["", "Both forms of the derivatives:", "",
                  "| non-dimensional | value | se | dimensional | value | se |",
                  "|---|---|---|---|---|---|"]
        for nd, (v, s) in forms["nondimensional"].items():
            dn = DIMENSIONAL_OF[nd]
            if dn in forms["dimensional"]:
                dv, ds = forms["dimensional"][dn]
                lines.append(f"| {nd} | {v:.5g} | {s:.3g} | {dn} | {dv:.5g} | {ds:.3g} |")
    return lines


def _segment_lines(f: Mapping) -> list[str]:
    """The repeat check inside the maneuver: the halves, their chi-square, the scale."""
    check = f.get("segment_check")
    if not check:
        return []
    lines = ["", "### Repeat check inside the maneuver", ""]
    if not check["checked"]:
        return lines + [f"Not made: {check['reason']}. The standard errors above are the "
                        "fit's alone."]
    splits = ", ".join(f"{t:.3g} s" for t in check["split_times_s"])
    lines += [f"Each maneuver split in two halves ({check['split']}; at {splits}), each "
              f"estimated by {check['estimate']}. Where the halves differ by more than their "
              f"errors the final standard error above is the fit's x max(1, sqrt(chi2)).", "",
              "| parameter | first half | second half | chi2 (1 dof) | scale |",
              "|---|---|---|---|---|"]
    for name in f["estimates"]:
        if name in check["halves"]:
            (a, sa), (b, sb) = check["halves"][name]
            lines.append(f"| {name} | {a:.5g} +/- {sa:.2g} | {b:.5g} +/- {sb:.2g} | "
                         f"{check['chi2'][name]:.3g} | {check['scale'][name]:.2f} |")
    return lines


def final_outputs_option(d: Mapping) -> str:
    """`` --outputs LIST`` where ``sample`` might fit other outputs than the final answer's.

    diagnose fits alpha, q and az, or the subset it was given or the records
    measure (its ``conditioning.outputs``); ``sample`` fits every output the
    records measure, and with ``speed-attitude`` in the model the airspeed and
    theta channels too: another likelihood than the one the final answer
    approximates. Empty where diagnose fitted alpha, q and az without
    ``speed-attitude``, which is what ``sample`` then takes.
    """
    outputs = list(d.get("conditioning", {}).get("outputs") or ())
    if not outputs or (outputs == list(OUTPUTS)
                       and SpeedAttitude.name not in d["final"].get("effects", ())):
        return ""
    return f" --outputs {','.join(outputs)}"


def final_band_option(d: Mapping) -> str:
    """`` --band LO HI`` where ``sample`` would not choose diagnose's band itself.

    That is where diagnose ran on the user's band, and where the coherence rule
    of :func:`~downwash.spectra.band.choose_band` took the band in from a
    record's input-power band (``sample``'s own choice,
    :func:`~downwash.spectra.suggest_band`) by at least one frequency of the
    record's grid (``2 pi / T``, half the input band's lowest frequency
    ``2 x 2 pi / T``): ``sample`` would otherwise fit frequencies diagnose's
    answer left out, another likelihood than the answer's. Empty where the two
    bands hold the same frequencies.
    """
    band = d.get("conditioning", {}).get("band", {})
    if "band_rad_s" not in band:
        return ""
    lo, hi = band["band_rad_s"]
    option = f" --band {lo:.6g} {hi:.6g}"
    if band.get("source") == "user":
        return option
    for entry in band.get("per_record", []):
        own = entry.get("input_band_rad_s")
        if own is None:
            continue
        step = 0.5 * own[0]
        if lo - own[0] >= 0.999 * step or own[1] - hi >= 0.999 * step:
            return option
    return ""


def final_model_name(d: Mapping) -> str:
    """The final answer's model as ``fit`` and ``sample`` take it.

    The loop's final model, with the effects its final answer keeps as
    nuisances because the data cannot decide them (a candidate of marginal
    evidence such as the unsteady downwash), and ``+bias`` where drifts were
    found or kept. The data-system nuisances (timing, sensor positions) are
    left out: ``sample`` marginalises them itself, with the record's priors.
    """
    f = d["final"]
    kept = [e["effect"] for e in d.get("marginalised", {}).get("effects", [])]
    have = set(f["model"].split("+")[1:])
    extra = [e for e in kept if e not in DATA_SYSTEM_EFFECTS and e != BIAS and e not in have]
    bias = BIAS in f["effects"] or BIAS in kept
    return f["model"] + "".join(f"+{e}" for e in extra) + (f"+{BIAS}" if bias else "")


def posterior_lines(post: Mapping) -> list[str]:
    """The PSIS-LOO comparison of ``--posterior``, as Markdown lines."""
    if "skipped" in post:
        return [f"PSIS-LOO comparison skipped: {post['skipped']}."]
    lines = ["| model | elpd_loo | se | p_loo | elpd_diff | dse | max Pareto k | converged |",
             "|---|---|---|---|---|---|---|---|"]
    for label, row in post["loo"].items():
        lines.append(f"| {label} | {row['elpd_loo']:.2f} | {row['se']:.2f} | "
                     f"{row['p_loo']:.2f} | {row['elpd_diff']:.2f} | {row['dse']:.2f} | "
                     f"{row['max_pareto_k']:.2f} | "
                     f"{'yes' if post['converged'].get(label) else 'no'} |")
    return lines + ["", f"PSIS-LOO prefers the {post['prefers']} model (elpd: expected log "
                    "predictive density, nats; dse: standard error of the difference)."]


def _next_lines(d: Mapping, folder: str | None) -> list[str]:
    """What to run next: sample the final model under the prior written beside the report."""
    if folder is None:
        return []
    prior = Path(folder) / FINAL_PRIOR
    records = " ".join(d["records"])
    return ["", "## Next step", "",
            f"`{FINAL_PRIOR}` holds a weakly informative prior for the final model "
            "(derivatives Normal(0, 100), each effect's default prior"
            + ("; the bias drifts are re-estimated and removed, not sampled" if
               BIAS in d["final"]["effects"] else "") + "). Sample its posterior, on the "
            "outputs the final answer was fitted to, with:", "",
            f"    downwash sample {records}{final_band_option(d)} --model {final_model_name(d)}"
            f"{final_outputs_option(d)} --prior {prior} --out final.nc",
            *(["", "Better first, as the band's note above says: this record's delay and its "
               "short period's fast root are told apart only in a wider band, so run diagnose "
               "again with the `--band` the note gives, then the next step it reports."]
              if any(TELLS_APART in n for n in d.get("conditioning", {})
                     .get("band", {}).get("root_notes", ())) else [])]


def _tail_lines(d: Mapping, figures: Sequence[str]) -> list[str]:
    """Rejected candidates, validation, the PSIS-LOO check and figures."""
    lines = ["", "## Rejected", ""]
    lines += [f"- {r['effect']}: {r['reason']}" for r in d["rejected"]] or ["- none"]
    if "validation" in d:
        v = d["validation"]
        lines += ["", f"## Validation on {', '.join(v['records'])}", "", "Starting model:",
                  "", _fmt_err(v["error_before"]), "Final model:", "",
                  _fmt_err(v["error_after"])]
    if "posterior" in d:
        lines += ["", "## Posterior check (PSIS-LOO)", "", *posterior_lines(d["posterior"])]
    if figures:
        lines += ["", "## Figures", ""] + [f"![{p}]({p})" for p in figures]
    return lines


def report_markdown(result: DiagnoseResult, figures: Sequence[str] = (),
                    folder: str | None = None) -> str:
    """The diagnose report as Markdown.

    Parameters
    ----------
    result : DiagnoseResult
        From :func:`diagnose`.
    figures : sequence of str
        PNG file names to link.
    folder : str, optional
        The report folder as the user named it: the report then says how to
        sample the final model under the prior written there.
    """
    d = result.data
    lines = _head_lines(d)
    for i, st in enumerate(d["steps"], 1):
        lines += _step_lines(i, st)
    lines += (_final_lines(d["final"]) + _marginal_lines(d) + _next_lines(d, folder)
              + _tail_lines(d, figures))
    return "\n".join(lines) + "\n"


# -------------------------------------------------------------- report folder


def _write_figures(result: DiagnoseResult, out: Path) -> list[str]:
    """Save every figure as a PNG in ``out``; their file names."""
    figures = []
    for i in range(len(result.final_spectra)):
        suffix = f"_{i + 1}" if len(result.final_spectra) > 1 else ""
        for stem, func in (("time_history", plot_time_histories), ("bode", plot_bode),
                           ("residual_spectra", plot_residual_spectra)):
            name = f"{stem}{suffix}.png"
            save_figure(func(result, i), out / name)
            figures.append(name)
    if result.validation_histories is not None:
        for i in range(len(result.validation_histories["final"])):
            name = f"validation_time_history_{i + 1}.png"
            save_figure(plot_time_histories(result, i, validation=True), out / name)
            figures.append(name)
    return figures


def write_report_folder(result: DiagnoseResult, out, *, force: bool = False,
                        inputs: Sequence = ()) -> list:
    """Write ``report.md``, ``diagnose.json`` and the PNG figures into a new folder.

    Parameters
    ----------
    result : DiagnoseResult
        From :func:`diagnose`.
    out : str or Path
        The folder; it must be missing or empty, unless ``force`` is given and
        it is a diagnose folder (holds ``diagnose.json``).
    force : bool
        Replace an existing diagnose folder.
    inputs : sequence of path
        Files read by the run: a folder holding one of them is never replaced.

    Returns
    -------
    list of Path
        The files written: ``report.md``, ``diagnose.json``, ``final-prior.toml``
        (a weakly informative prior for the final model,
        :func:`downwash.priors.defaults.default_prior_text`), ``final-model.txt``
        (its name, as ``fit`` and ``sample`` take it) and the figures.

    Raises
    ------
    OutputExistsError
        If the folder exists (without ``force``), is not a diagnose folder, or
        holds an input file.
    """
    folder = str(out)
    out = prepare_report_folder(out, marker="diagnose.json", kind="diagnose", force=force,
                                inputs=inputs)
    figures = _write_figures(result, out)
    final = result.final_fit
    name = final_model_name(result.data)
    model = build_model(name.removesuffix(f"+{BIAS}"), final.model.aircraft,
                        final.model.flight, outputs=final.model.outputs)
    fixed = {k: v for k, v in final.parameter_map.fixed.items() if k in model.parameter_names}
    write_text_atomic(out / FINAL_PRIOR, default_prior_text(model, fixed) + "\n")
    write_text_atomic(out / FINAL_MODEL, name + "\n")
    # diagnose.json marks a finished diagnose folder: written after the figures
    write_text_atomic(out / "diagnose.json", json_text(result.data))
    write_text_atomic(out / "report.md", report_markdown(result, figures, folder))
    return [out / "report.md", out / "diagnose.json", out / FINAL_PRIOR, out / FINAL_MODEL,
            *(out / f for f in figures)]
