"""A newcomer's command line: a diagnosed model that can be used, units, plausibility.

Issue 12: every model ``diagnose`` can end with (``+bias`` included) is accepted
downstream; ``diagnose --out`` leaves a prior for the final model; ``prior``
writes any model's default prior; shipped priors by name; ``compare`` refuses
results of different records; likely unit and sign mistakes are errors unless
``--force``; tables carry units, whole headers and fit 100 columns; files keep
the user's umask; ``--version`` and bare ``downwash`` work.
"""

import json
import os
import stat

import numpy as np
import pytest

from downwash._files import write_text_atomic
from downwash.aircraft import builtin_aircraft
from downwash.cli import main
from downwash.cli.common import EXIT_NOT_CONVERGED, TABLE_WIDTH, format_table, setup_model
from downwash.cli.main import build_parser
from downwash.estimation.drift import State, fit_model, refit_drift, spectra_of
from downwash.models import build_model, parameter_units
from downwash.models.effects import EFFECTS, describe_effects
from downwash.priors import load_prior
from downwash.records import read_record, write_record
from downwash.records.record import plausibility
from downwash.spectra.drift import remove_drift


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture(scope="module")
def record_path(tmp_path_factory):
    """A quasi-steady record with a drift added to q (so bias has something to find)."""
    folder = tmp_path_factory.mktemp("rec")
    path = folder / "r.csv"
    assert main(["simulate", "--model", "quasi-steady", "--out", str(path), "--seed", "3"]) == 0
    rec = read_record(path)
    t = rec.time - rec.time[0]
    drifted = rec.with_channels(q=rec.channels["q"] + 2e-4 * t)
    out = folder / "d.csv"
    write_record(drifted, out)
    return out


def _with(path, tmp_path, name, change):
    rec = read_record(path)
    new = rec.with_channels(**change(rec.channels))
    out = tmp_path / name
    write_record(new, out)
    return out


def test_bias_is_a_listed_effect_with_units(capsys):
    assert "bias" in EFFECTS
    info = describe_effects()["bias"]
    assert info["parameters"] == ["drift_alpha", "drift_q", "drift_az"]
    assert info["units"]["drift_q"] == "rad/s^2"
    rc, out, _ = run(capsys, "effects")
    assert rc == 0 and "bias" in out and "drift_q [rad/s^2]" in out
    assert max(len(line) for line in out.splitlines()) <= TABLE_WIDTH
    for name in EFFECTS:  # every name stands apart from its parameters
        line = next(line for line in out.splitlines() if line.startswith(name))
        assert line[len(name):len(name) + 2] == "  "


def test_fit_with_bias_gives_diagnose_drift_numbers(capsys, record_path):
    rec = read_record(record_path)
    ac, fc = rec.aircraft, rec.flight
    setup = setup_model([rec], "quasi-steady+bias", ac, fc, None)
    assert setup.name == "quasi-steady+bias" and "bias" not in setup.model.effect_names
    # diagnose's own drift fit on the same band
    band = setup.spectra[0].band
    outputs = setup.outputs
    core = build_model("quasi-steady", ac, fc, outputs=outputs)
    spectra = spectra_of([rec], band, outputs)
    state = State(model=core, fit=fit_model(spectra, core, None), records=[rec],
                  spectra=spectra)
    ref = refit_drift(state, [rec], band, outputs, None)
    assert setup.drift["drift_q"][0] == pytest.approx(ref.drift[(0, "q")][0], rel=1e-9)
    assert setup.drift["drift_q"][0] == pytest.approx(2e-4, rel=0.2)
    rc, out, err = run(capsys, "fit", record_path, "--model", "quasi-steady+bias")
    assert rc == 0, err
    assert "drift_q" in out and "rad/s^2" in out and "CL_delta_e" in out
    assert max(len(line) for line in out.splitlines()) <= TABLE_WIDTH
    # a likelihood of a model holding bias is refused with a clear message
    with pytest.raises(Exception, match="not a term of the frequency response"):
        build_model("quasi-steady+bias", ac, fc).prepare(np.array([1.0, 2.0]))
    assert remove_drift  # the records' drift removal is the model of bias


def test_sample_with_bias_and_shipped_prior_by_name(capsys, record_path, tmp_path):
    out = tmp_path / "run.nc"
    rc, text, err = run(capsys, "sample", record_path, "--model", "quasi-steady+bias",
                        "--prior", "seed-quasi-steady", "--out", out, "--steps", "200",
                        "--quiet")
    assert rc in (0, EXIT_NOT_CONVERGED), err  # a short run: converged or said not to be
    assert "bias: drifts removed" in err
    assert "1/rad" in text and out.exists()
    rc, text, _ = run(capsys, "summary", out)
    assert rc == 0 and "1/rad" in text
    assert "+bias: conditional on the drifts" in text and "drift_q = " in text
    rc, js, _ = run(capsys, "summary", out, "--json")
    drift = json.loads(js)["drift_removed"]
    assert set(drift) == {"drift_alpha", "drift_q", "drift_az"}
    assert drift["drift_q"][0] == pytest.approx(2e-4, rel=0.2)  # the drift added to q
    # the tables (after the model's line with the convergence message) fit
    assert max(len(line) for line in text.splitlines()[1:]) <= TABLE_WIDTH


def test_unknown_shipped_prior_is_one_line(capsys, record_path, tmp_path):
    rc, _, err = run(capsys, "sample", record_path, "--model", "quasi-steady", "--prior",
                     "no-such-prior", "--out", tmp_path / "x.nc")
    assert rc == 2 and len(err.splitlines()) == 1 and "seed-weak" in err


def test_prior_command_writes_a_loadable_prior(capsys, tmp_path, record_path):
    path = tmp_path / "p.toml"
    rc, out, err = run(capsys, "prior", "--model", "quasi-steady+time-delay", "--out", path)
    assert rc == 0, err and "downwash sample" in out
    text = path.read_text()
    assert "[parameters.time_delay]" in text and "[parameters.CL_alpha]" in text
    prior = load_prior(path, build_model("quasi-steady+time-delay", *builtin_aircraft("seed"))
                       .parameter_names)
    assert (prior.units["CL_alpha"], prior.units["time_delay"]) == ("1/rad", "s")
    rc, out, _ = run(capsys, "prior", "--model", "quasi-steady+bias")
    assert rc == 0 and "drift_q" not in out and "[parameters.Cm_q]" in out
    rc, _, err = run(capsys, "sample", record_path, "--model", "quasi-steady+time-delay",
                     "--prior", path, "--out", tmp_path / "r.nc", "--steps", "100",
                     "--quiet")
    assert rc in (0, EXIT_NOT_CONVERGED), err  # a short run: converged or said not to be


def test_diagnose_out_writes_final_prior_and_next_command(capsys, record_path, tmp_path):
    out = tmp_path / "dg"
    rc, text, err = run(capsys, "diagnose", record_path, "--model", "quasi-steady", "--out",
                        out, "--quiet", "--max-effects", "1")
    assert rc == 0, err
    final = (out / "final-model.txt").read_text().strip()
    assert (out / "final-prior.toml").is_file()
    report = (out / "report.md").read_text()
    assert "## Next step" in report and f"--model {final}" in report
    assert "final-prior.toml" in text
    summary = [line for line in text.splitlines() if line.startswith("final model")]
    assert len(summary) == 1 and summary[0].count("residual white") <= 1
    rc, _, err = run(capsys, "sample", record_path, "--model", final, "--prior",
                     out / "final-prior.toml", "--out", tmp_path / "f.nc", "--steps", "100",
                     "--quiet")
    assert rc in (0, EXIT_NOT_CONVERGED), err  # a short run: converged or said not to be


def test_compare_refuses_different_records(capsys, record_path, tmp_path):
    other = _with(record_path, tmp_path, "o.csv", lambda ch: {"q": ch["q"] * 1.01})
    runs = []
    for i, rec in enumerate((record_path, other)):
        runs.append(tmp_path / f"r{i}.nc")
        assert main(["sample", str(rec), "--model", "quasi-steady", "--prior",
                     "seed-quasi-steady", "--out", str(runs[-1]), "--steps", "100",
                     "--quiet"]) in (0, EXIT_NOT_CONVERGED)
    capsys.readouterr()
    rc, _, err = run(capsys, "compare", *runs)
    assert rc == 2 and len(err.splitlines()) == 1 and "different records" in err
    rc, out, err = run(capsys, "compare", *runs, "--force")
    assert rc == 0 and "elpd_loo" in out and "noise model" in out


def test_degrees_labelled_radians_is_an_error(capsys, record_path, tmp_path):
    bad = _with(record_path, tmp_path, "deg.csv",
                lambda ch: {k: np.degrees(ch[k]) for k in ("alpha", "q", "elevator")})
    rc, _, err = run(capsys, "fit", bad, "--model", "quasi-steady")
    assert rc == 2 and len(err.splitlines()) == 1
    assert "deg.csv" in err and "alpha" in err and "degrees labelled radians" in err


def test_az_of_the_wrong_sign_is_an_error_unless_forced(capsys, record_path, tmp_path):
    bad = _with(record_path, tmp_path, "flip.csv", lambda ch: {"az": -ch["az"]})
    assert [c for c, _ in plausibility(read_record(bad))] == ["az"]
    assert plausibility(read_record(record_path)) == []
    rc, _, err = run(capsys, "fit", bad, "--model", "quasi-steady")
    assert rc == 2 and len(err.splitlines()) == 1 and "flip.csv" in err and "az" in err
    rc, _, err = run(capsys, "fit", bad, "--model", "quasi-steady", "--force")
    assert rc == 0 and "CL_alpha" in err  # the lift-slope sign check warns too


def test_files_keep_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        path = write_text_atomic(tmp_path / "a.txt", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


def test_version_bare_help_and_option_help(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and "downwash" in capsys.readouterr().out
    rc = main([])
    out = capsys.readouterr().out
    assert rc == 0 and "usage: downwash" in out
    parser = build_parser()
    sub = next(a for a in parser._actions if a.choices and isinstance(a.choices, dict))
    missing = [f"{name} {opt.option_strings or opt.dest}"
               for name, p in sub.choices.items() for opt in p._actions
               if not opt.help and opt.dest != "help"]
    assert not missing, missing
    for name, p in sub.choices.items():  # --model and --aircraft list their choices
        for opt in p._actions:
            if "--model" in opt.option_strings:
                assert "unsteady-downwash" in opt.help and "time-delay" in opt.help, name
            if "--aircraft" in opt.option_strings:
                assert "totter" in opt.help and "attas" in opt.help, name
    simulate = sub.choices["simulate"].format_help()
    assert "3211" in simulate and "[deg]" in simulate and "alpha-dot" in simulate


def test_format_table_splits_wide_tables_and_keeps_headers():
    headers = ["parameter", "unit", *(f"column_{i}" for i in range(12))]
    rows = [["CL_delta_e", "1/rad", *("-1.234e-05" for _ in range(12))]]
    text = format_table(headers, rows, keep=2)
    assert max(len(line) for line in text.splitlines()) <= TABLE_WIDTH
    assert all(h in text for h in headers) and text.count("CL_delta_e") >= 2


def test_json_documents_carry_units_and_keep_their_keys(capsys, record_path):
    """fit --json and diagnose --json: a ``units`` mapping beside the keys they had."""
    rc, out, err = run(capsys, "fit", record_path, "--model", "quasi-steady+bias", "--json")
    assert rc == 0, err
    data = json.loads(out)
    for key in ("model", "estimates", "standard_errors_corrected", "free", "fixed", "ties",
                "correlation", "band_rad_s", "n_frequencies", "loglik", "noise_psd",
                "noise_model", "records", "fit_error", "derivatives", "drift"):
        assert key in data
    units = data["units"]
    named = [*data["estimates"], *data["drift"], *data["derivatives"]["dimensional"]]
    assert set(named) <= set(units) and all(units[n] for n in named)
    # the units of the model tables (BASE_UNITS, the effects' declarations)
    assert (units["CL_alpha"], units["M_alpha"], units["Z_q"]) == ("1/rad", "1/s^2", "-")
    assert (units["drift_q"], units["drift_az"]) == ("rad/s^2", "m/s^3")
    rc, out, err = run(capsys, "diagnose", record_path, "--model", "quasi-steady", "--json",
                       "--max-effects", "1", "--quiet")
    assert rc == 0, err
    data = json.loads(out)
    for stage in ("baseline", "final"):
        doc = data[stage]
        assert set(doc["estimates"]) <= set(doc["units"])
        assert all(doc["units"][n] for n in doc["estimates"])
    assert set(data["final"]["units"]) <= set(data["units"])
    for effect in data.get("marginalised", {}).get("effects", []):
        assert set(effect["parameters"]) <= set(data["units"])
    assert parameter_units(["drift_q[m1]", "CL_q"]) == {"drift_q[m1]": "rad/s^2", "CL_q": "1/rad"}


def test_a_record_without_geometry_is_told_to_pass_its_aircraft_file(capsys):
    """A new user's own record (a JSBSim sidecar: no wing span) under unsteady-downwash:
    ``prior --aircraft FILE`` worked, then ``sample`` without ``--aircraft`` failed and
    neither the error nor the tutorial said to pass the same file; the error now does."""
    from pathlib import Path

    record = Path(__file__).parents[1] / "data" / "jsbsim" / "c172p-3211-none-s1.csv"
    rc, _, err = run(capsys, "fit", str(record), "--model", "unsteady-downwash")
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert "wing_span" in err and "--aircraft FILE" in err and "--aircraft NAME" in err
