"""A study's report folder: one result per run, the table, the JSON, the markdown, figures.

The folder is one of ours when it holds ``sensitivity.json`` (written last,
so it marks a finished study) or ``.runs`` (the finished runs of an
interrupted study, kept until the study is written); see
:func:`downwash._files.prepare_report_folder`.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path

from downwash._files import (
    atomic_path,
    check_report_folder,
    prepare_report_folder,
    write_text_atomic,
)
from downwash.models import parameter_unit, parameter_units
from downwash.results import save_result, schema
from downwash.sensitivity.jobs import RunCache
from downwash.sensitivity.result import SensitivityResult

__all__ = ["RUNS_FOLDER", "check_folder", "markdown_report", "study_cache",
           "write_sensitivity"]

MARKER = "sensitivity.json"
"""The file that marks a finished study's folder (its ``--json`` layout)."""

RUNS_FOLDER = ".runs"
"""Sub-folder of a study's folder that keeps finished runs until the study is written."""

_STATUS_NOTES = {
    "fixed": "held Fixed by the prior: sd 0, contraction undefined",
    "tied": "tied to another parameter: contraction undefined (it is that parameter's)",
}


def _folder_rules(out: str | Path, force: bool, inputs: Sequence[str | Path],
                  resume: bool) -> dict:
    return {"out": out, "marker": MARKER, "force": force, "inputs": inputs,
            "kind": "sensitivity", "keep": RUNS_FOLDER, "resume": resume}


def study_cache(out: str | Path) -> RunCache:
    """The :class:`RunCache` of a study written to ``out`` (``out/.runs``)."""
    return RunCache(Path(out) / RUNS_FOLDER)


def check_folder(out: str | Path, *, force: bool = False,
                 inputs: Sequence[str | Path] = (), resume: bool = False) -> None:
    """Check, before any work, that a study may write to ``out``.

    A folder holding an interrupted study (stored runs in ``out/.runs`` and no
    ``sensitivity.json`` yet) may be continued with ``resume``.

    Raises
    ------
    OutputExistsError
        If ``out`` is a file, or a non-empty folder without ``force`` (or
        ``resume``, for an interrupted study), or (with ``force``) not a
        sensitivity folder or one holding an input; or ``resume`` of a
        finished study.
    """
    check_report_folder(**_folder_rules(out, force, inputs, resume))


def _result_names(result: SensitivityResult) -> dict[str, str]:
    stems = {lab: Path(lab).stem or "run" for lab in result.labels}
    if len(set(stems.values())) != len(stems):
        seen: dict[str, int] = {}
        for lab in result.labels:
            base = stems[lab]
            seen[base] = seen.get(base, 0) + 1
            stems[lab] = base if seen[base] == 1 else f"{base}-{seen[base]}"
    return {lab: f"{stem}.nc" for lab, stem in stems.items()}


def _write_table(result: SensitivityResult, path: Path) -> None:
    header, rows = result.rows()
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows([[f"{v:.10g}" if isinstance(v, float) else v for v in r]
                          for r in rows])


def _write_figures(result: SensitivityResult, out: Path) -> None:
    """``corner.png`` (overlaid posteriors) and ``forest.png``."""
    # matplotlib loads only when the figures are drawn (write_sensitivity(figures=True))
    from downwash.plots import forest_plot, save_figure
    from downwash.results import plot_overlay_corner  # likewise (draws with matplotlib)

    short = result.short_labels
    fig = plot_overlay_corner({short[lab]: result.trees[lab] for lab in result.labels})
    save_figure(fig, out / "corner.png")
    ref_prior = result.priors[result.reference]
    fig = forest_plot({short[lab]: result.stats[lab] for lab in result.labels},
                      names=result.parameters, truths=result.truth,
                      labels={n: ref_prior.labels.get(n, n) for n in result.parameters},
                      units={n: ref_prior.units.get(n) or unit
                             for n, unit in parameter_units(result.parameters).items()})
    save_figure(fig, out / "forest.png")


def write_sensitivity(result: SensitivityResult, out: str | Path, *, force: bool = False,
                      inputs: Sequence[str | Path] = (), figures: bool = True,
                      resume: bool = False) -> dict[str, str]:
    """Write a study to a folder.

    Files: one result per run (``<stem>.nc``, NetCDF DataTree; a run
    reweighted from the reference is stored as its importance weights against
    the reference's file, which :func:`~downwash.results.load_result` reads
    back into the whole tree),
    ``sensitivity.csv`` (the table, grouped by parameter), ``sensitivity.json``
    (the ``--json`` layout), ``summary.md``, ``corner.png`` (overlaid
    posteriors) and ``forest.png``.

    Parameters
    ----------
    result : SensitivityResult
        The study.
    out : str or Path
        The folder (created; replaced with ``force`` if it is an earlier
        study's).
    force : bool
        Replace an earlier study's folder.
    inputs : sequence of path
        Files read by the study (never inside a folder that is replaced).
    figures : bool
        Draw the two figures (the command line's ``--plots``).
    resume : bool
        ``out`` may hold this study's stored runs (``out/.runs``, see
        :func:`study_cache`) and the partly written files of an interrupted
        try; the stored runs are removed once everything else is written.

    Returns
    -------
    dict
        Label -> result path, and ``table``, ``json``, ``summary``,
        ``corner``, ``forest`` -> paths (as strings).
    """
    out = prepare_report_folder(**_folder_rules(Path(out), force, inputs, resume))
    names = _result_names(result)
    written: dict[str, str] = {}
    for lab in result.labels:
        tree = result.trees[lab]
        if schema.IMPORTANCE in tree.children and lab != result.reference:
            # a reweighted run: its weights against the reference's file
            tree = schema.weights_only(tree, names[result.reference])
            written[lab] = str(save_result(tree, out / names[lab], force=True))
        else:
            written[lab] = str(_stored_or_saved(tree, out, names[lab]))
    _write_table(result, out / "sensitivity.csv")
    written["table"] = str(out / "sensitivity.csv")
    files = dict(names)
    if figures:
        _write_figures(result, out)
        written["corner"] = str(out / "corner.png")
        written["forest"] = str(out / "forest.png")
        files.update({"corner": "corner.png", "forest": "forest.png"})
    written["summary"] = str(out / "summary.md")
    written["json"] = str(out / MARKER)
    write_text_atomic(out / "summary.md", markdown_report(result, files))
    write_text_atomic(out / MARKER, json.dumps(result.to_json(written), indent=2))
    shutil.rmtree(out / RUNS_FOLDER, ignore_errors=True)  # the study is whole now
    return written


def _stored_or_saved(tree, out: Path, name: str) -> Path:
    """Write a run's file; a sampled run the study stored already is linked, not written again.

    A sampled run is kept in ``out/.runs`` as soon as it finishes (the resume
    store, :class:`~downwash.sensitivity.jobs.RunCache`), and that file is the
    tree as the report writes it: its final name becomes a hard link to it
    (atomic, through a temporary name), which saves writing each sampled run's
    NetCDF a second time. Where linking fails (a file system without hard
    links) or the tree was not stored, it is written.
    """
    path = out / name
    key = tree.attrs.get(schema.SENSITIVITY_KEY)
    stored = out / RUNS_FOLDER / f"{key}.nc"
    if key and stored.is_file():
        try:
            with atomic_path(path) as tmp:
                tmp.unlink()
                os.link(stored, tmp)
            return path
        except OSError:
            pass
    return save_result(tree, path, force=True)


# --------------------------------------------------------------------------
# The markdown report
# --------------------------------------------------------------------------


def _g(v, fmt: str = ".5g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return format(v, fmt)


def _run_lines(result: SensitivityResult, files: Mapping[str, str]) -> list[str]:
    """The title, the study's settings and the table of runs."""
    what = "prior sensitivity" if result.mode == "priors" else "maneuver sweep"
    s = result.settings
    lines = [f"# {what.capitalize()}: model {result.model}", ""]
    if result.mode == "priors":
        lines.append(f"Data: {', '.join(result.data)}. Reference prior: `{result.reference}`.")
    else:
        lines.append(f"Prior: `{result.priors[result.reference].source}`, each maneuver on its "
                     f"own. Reference maneuver: `{result.reference}`.")
    used = sorted({schema.noise_model(t) for t in result.trees.values()})
    chosen = {None: "each prior file's", "auto": "auto"}.get(s.noise_model, s.noise_model)
    lines += [f"Sampler: seed {s.seed}, up to {s.max_steps} steps, checks every "
              f"{s.check_every}, walkers {s.n_walkers or 'default'}. Noise model: {chosen} "
              f"(used: {', '.join(used) or 'none'}).", "",
              "Shift: (mean - reference mean) / reference sd. Contraction: "
              "1 - var(posterior) / var(prior); near 1 the data decided, near 0 the "
              "prior did. " + " ".join(f"A {k} parameter is {v}." for k, v in
                                       _STATUS_NOTES.items()), "", "## Runs", "",
              "| run | path | converged | reason | result |", "|---|---|---|---|---|"]
    for lab in result.labels:
        info = result.runs[lab]
        ref = " (reference)" if lab == result.reference else ""
        lines.append(f"| `{lab}`{ref} | {info.path} | {'yes' if info.converged else 'NO'} "
                     f"| {info.reason} | {files.get(lab, '')} |")
    if not all(result.runs[lab].converged for lab in result.labels):
        lines += ["", "**Some chains did not converge**: the numbers below are "
                  "provisional; run longer (`--steps`)."]
    return lines


def _parameter_lines(result: SensitivityResult) -> list[str]:
    """One table per parameter: each run's statistics, shift and contraction."""
    short = result.short_labels
    lines: list[str] = []
    for p in result.parameters:
        present = [lab for lab in result.labels if p in result.stats[lab]]
        if not present:
            continue
        lines += ["", f"## {p} [{parameter_unit(p) or '-'}]", "",
                  "| run | status | mean | sd | 5% | 95% | shift [ref sd] | contraction |",
                  "|---|---|---|---|---|---|---|---|"]
        for lab in present:
            r = result.stats[lab][p]
            lines.append(f"| {short[lab]} | {r['status']} | {_g(r['mean'])} | {_g(r['sd'])} "
                         f"| {_g(r['q05'])} | {_g(r['q95'])} | {_g(r['shift_sd'], '.2f')} "
                         f"| {_g(r['contraction'], '.3f')} |")
        if result.truth and p in result.truth:
            lines.append(f"\nTrue value: {_g(result.truth[p])}.")
    return lines


def _consistency_lines(result: SensitivityResult) -> list[str]:
    """The maneuvers' consistency table (a sweep's), or nothing."""
    if not result.consistency:
        return []
    lines = ["", "## Consistency of the maneuvers", "",
             "Inverse-variance pooled mean; chi-square of the maneuvers' means about "
             "it (dof = maneuvers - 1); I^2 = share of the spread beyond what the "
             "posterior sds explain (0: consistent).", "",
             "| parameter | pooled mean | pooled sd | chi2 | dof | p | I^2 |",
             "|---|---|---|---|---|---|---|"]
    for p, c in result.consistency.items():
        lines.append(f"| {p} | {_g(c['pooled_mean'])} | {_g(c['pooled_sd'])} | "
                     f"{_g(c['chi2'], '.2f')} | {c['dof']} | {_g(c['p_value'], '.3g')} | "
                     f"{_g(c['i2'], '.2f')} |")
    return lines


def markdown_report(result: SensitivityResult, files: Mapping[str, str] | None = None) -> str:
    """A markdown report of the study (tables; figures linked when named).

    Parameters
    ----------
    result : SensitivityResult
        The study.
    files : mapping, optional
        ``corner`` and ``forest`` image file names, and label -> result
        file name, to link.
    """
    files = dict(files or {})
    lines = _run_lines(result, files) + _parameter_lines(result) + _consistency_lines(result)
    for key, title in (("corner", "Overlaid posteriors"), ("forest", "Forest plot")):
        if key in files:
            lines += ["", f"## {title}", "", f"![{title}]({files[key]})"]
    return "\n".join(lines) + "\n"
