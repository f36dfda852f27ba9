"""A fitted short-period root above the band's top: said, and the band it suggests tells it apart.

Checked against independent truth: the root against the roots of the
characteristic polynomial written out by hand, and the suggested band on a
record of an independent simulator (JSBSim's Cessna 310, calm, committed
compact copy) against the derivatives JSBSim flew.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from downwash.estimation import fit
from downwash.estimation.band_reach import band_reach_notes, fastest_root_rad_s
from downwash.models import build_model
from downwash.records import read_record
from downwash.spectra import record_spectrum

JSBSIM = Path(__file__).parents[1] / "data" / "jsbsim"
CM = ("Cm_alpha", "Cm_q", "Cm_delta_e")


def _fit(record, band=None):
    model = build_model("quasi-steady+time-delay", record.aircraft, record.flight)
    result = fit([record_spectrum(record, band)], model)
    return model, result


def test_fastest_root_is_the_characteristic_polynomials_largest_root():
    record = read_record(JSBSIM / "c310-3211-none-s1.csv")
    model = build_model("quasi-steady", record.aircraft, record.flight)
    theta = np.array([record.truth[p] for p in model.parameter_names])
    t = model.base_terms(theta)
    # s^2 - (Za + Mq) s + (Za Mq - (1 + Zq) Ma) = 0, solved by numpy's companion matrix
    roots = np.roots([1.0, -(t["Za"] + t["Mq"]), t["Za"] * t["Mq"] - (1 + t["Zq"]) * t["Ma"]])
    assert fastest_root_rad_s(model, theta) == pytest.approx(np.max(np.abs(roots)), rel=1e-9)
    # the 310's short period is overdamped, its fast root far above the 12 rad/s band's top
    assert np.all(np.isreal(roots)) and 15 < np.max(np.abs(roots)) < 25


def test_a_root_above_the_band_is_said_and_the_wider_band_recovers_jsbsims_derivatives():
    record = read_record(JSBSIM / "c310-3211-none-s1.csv")
    model, narrow = _fit(record)
    notes = band_reach_notes([record], model, narrow.theta, narrow.band_rad_s)
    assert len(notes) == 1 and "fastest root" in notes[0]
    lo, hi = (float(x) for x in re.search(r"--band (\S+) (\S+) ", notes[0]).groups())
    assert hi > narrow.band_rad_s[1] and "standard errors are" in notes[0]
    _, wide = _fit(record, (lo, hi))
    est = {p: wide.estimates[i] for i, p in enumerate(wide.free)}
    se = {p: wide.standard_errors[i] for i, p in enumerate(wide.free)}
    narrow_se = dict(zip(narrow.free, narrow.standard_errors, strict=True))
    # the delay and the Cm scale told apart: the delay's error under half (measured 2.5 ms
    # against 7.1 ms), each Cm's under half (a third)
    assert se["time_delay"] < narrow_se["time_delay"] / 2
    assert all(se[p] < narrow_se[p] / 2 for p in CM)
    for p in CM:  # JSBSim's derivatives, within 2.5 of the wider band's (third) errors
        assert abs(est[p] - record.truth[p]) < 2.5 * se[p], p
    model_wide = build_model("quasi-steady+time-delay", record.aircraft, record.flight)
    assert band_reach_notes([record], model_wide, wide.theta, wide.band_rad_s) == []


def test_a_root_beyond_what_the_record_reaches_is_said_to_stay_unresolved():
    record = read_record(JSBSIM / "c310-3211-none-s1.csv")
    model = build_model("quasi-steady+time-delay", record.aircraft, record.flight)
    theta = np.array([record.truth.get(p, 0.010) for p in model.parameter_names])
    theta[3:6] *= 3.0  # every Cm three times JSBSim's: the fast root near 60 rad/s
    band = (0.628, 27.0)  # already as far as the elevator's power and the coherence reach
    assert fastest_root_rad_s(model, theta) > 2 * band[1]
    notes = band_reach_notes([record], model, theta, band)
    assert len(notes) == 1 and "cannot tell them apart" in notes[0] and "--band" not in notes[0]


def test_no_note_for_a_model_without_a_delay():
    record = read_record(JSBSIM / "c310-3211-none-s1.csv")
    model = build_model("quasi-steady", record.aircraft, record.flight)
    result = fit([record_spectrum(record)], model)
    assert fastest_root_rad_s(model, result.theta) > result.band_rad_s[1]
    assert band_reach_notes([record], model, result.theta, result.band_rad_s) == []


def test_no_note_where_the_short_period_lies_inside_the_band():
    record = read_record(JSBSIM / "c172p-3211-none-s1.csv")
    model, result = _fit(record)
    assert fastest_root_rad_s(model, result.theta) < result.band_rad_s[1]
    assert band_reach_notes([record], model, result.theta, result.band_rad_s) == []


def test_fit_says_it_in_its_json_and_in_one_warning_line():
    proc = subprocess.run([sys.executable, "-m", "downwash.cli", "fit",
                           str(JSBSIM / "c310-3211-none-s1.csv"), "--model",
                           "quasi-steady+time-delay", "--json"],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    notes = json.loads(proc.stdout)["band_notes"]
    assert len(notes) == 1 and "--band" in notes[0]
    warned = [line for line in proc.stderr.splitlines() if "fastest root" in line]
    assert len(warned) == 1 and warned[0].startswith("downwash fit: warning:")


def test_diagnose_says_it_for_its_final_answer_with_the_marginalised_delay(tmp_path):
    """diagnose's final model holds no delay; its answer marginalises one: the note is on that."""
    proc = subprocess.run([sys.executable, "-m", "downwash.cli", "diagnose",
                           str(JSBSIM / "c310-3211-none-s1.csv"), "--model", "quasi-steady",
                           "--out", str(tmp_path / "d"), "--quiet", "--json"],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    band = json.loads(proc.stdout)["conditioning"]["band"]
    notes = band["root_notes"]
    assert len(notes) == 1 and "--band 0.628 27 tells them apart" in notes[0]
    assert notes[0] in band["notes"]
    report = (tmp_path / "d" / "report.md").read_text(encoding="utf-8")
    assert "tells them apart" in report and "run diagnose again with the `--band`" in report


def test_no_note_where_the_fit_held_the_delay():
    record = read_record(JSBSIM / "c310-3211-none-s1.csv")
    model = build_model("quasi-steady+time-delay", record.aircraft, record.flight)
    result = fit([record_spectrum(record)], model, fixed={"time_delay": 0.010})
    assert "time_delay" not in result.free
    assert fastest_root_rad_s(model, result.theta) > result.band_rad_s[1]
    assert band_reach_notes([record], model, result.theta, result.band_rad_s,
                            free=result.free) == []


def test_sample_stores_it_and_summary_repeats_it(tmp_path, capsys):
    """The note is part of the result: `downwash summary RUN.nc` gives it again."""
    from downwash.cli.main import main

    run, prior = tmp_path / "run.nc", tmp_path / "prior.toml"
    assert main(["prior", "--model", "quasi-steady+time-delay", "--aircraft",
                 str(JSBSIM / "c310-3211-none-s1.toml"), "-o", str(prior)]) == 0
    capsys.readouterr()
    code = main(["sample", str(JSBSIM / "c310-3211-none-s1.csv"), "--model",
                 "quasi-steady+time-delay", "--prior", str(prior), "--nuisances", "none",
                 "--robust", "off", "--steps", "200", "--out", str(run), "--quiet", "--json"])
    assert code in (0, 3)  # 3: not converged in 200 steps, and written
    notes = json.loads(capsys.readouterr().out)["band_notes"]
    assert len(notes) == 1 and "--band" in notes[0]
    assert main(["summary", str(run), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["band_notes"] == notes
    assert main(["summary", str(run)]) == 0
    assert "band: " + notes[0] in " ".join(capsys.readouterr().out.split())
