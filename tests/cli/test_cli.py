"""The ``downwash`` command line, run in-process through ``downwash.cli.main``.

User errors must end with exit status 2 and exactly one line on stderr (no
traceback); ``--debug`` lets the exception through instead.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from downwash.aircraft import SEED_TRUTH, builtin_aircraft
from downwash.cli import main
from downwash.errors import DownwashError, OutputExistsError, RecordError
from downwash.records import read_record
from downwash.spectra.fourier import independent_frequencies

REPRODUCE_KEYS = {"table3", "eq19_Cm_alpha_dot", "eq19_published", "eq20_Cm_alpha_apparent",
                  "eq20_published", "cm_q_shift", "correlations", "recovery_max_rel_error",
                  "data"}
TABLE3_KEYS = {"published", "vortex", "classical_lag", "truth", "standard_errors", "gap"}
TABLE3_PARAMETERS = {"CL_alpha", "CL_q", "CL_delta_e", "Cm_alpha", "Cm_delta_e", "Cm_q"}
SIM_DURATION_S = 20.0  # the simulate default


def run(capsys, *argv):
    """Run the CLI in-process; return (exit status, stdout, stderr)."""
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def assert_one_line_error(rc, err, *names):
    assert rc == 2, err
    lines = err.splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{err}"
    assert "Traceback" not in err
    for name in names:
        assert str(name) in lines[0], f"{name!r} not named in {lines[0]!r}"


# --------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def record(tmp_path_factory):
    """A simulated record of the seed aircraft (vortex-system downwash, realistic noise)."""
    path = tmp_path_factory.mktemp("cli") / "rec.csv"
    assert main(["simulate", "--aircraft", "seed", "--model", "unsteady-downwash",
                 "--input", "3211", "--seed", "1", "--out", str(path)]) == 0
    return path


def fit_json(capsys, record, *extra):
    rc, out, err = run(capsys, "fit", record, "--model", "quasi-steady", "--json", *extra)
    assert rc == 0, err
    return json.loads(out)


# -------------------------------------------------------------- reproduce
def test_reproduce_json_has_the_keys(capsys):
    from downwash.paper import reproduce

    rc, out, err = run(capsys, "reproduce", "--json")
    assert rc == 0, err
    data = json.loads(out)
    assert REPRODUCE_KEYS <= set(data)
    assert TABLE3_KEYS <= set(data["table3"])
    for column in ("published", "vortex", "classical_lag", "truth"):
        assert set(data["table3"][column]) == TABLE3_PARAMETERS
    assert set(data["correlations"]) == {"product_free", "product_fixed_max_abs"}
    assert data["data"]["n_frequencies"] == 100
    # the command prints what the library computes, nothing rounded away
    assert data == json.loads(json.dumps(reproduce()))


def test_reproduce_markdown(capsys):
    rc, out, _ = run(capsys, "reproduce")
    assert rc == 0
    assert "## Table 3" in out and "| Cm_q |" in out and "Eq 19" in out


def test_reproduce_as_a_subprocess():
    proc = subprocess.run([sys.executable, "-m", "downwash.cli", "reproduce", "--json"],
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert REPRODUCE_KEYS <= set(json.loads(proc.stdout))


# --------------------------------------------------------------- simulate
def test_simulate_writes_csv_and_sidecar(record):
    sidecar = record.with_suffix(".toml")
    assert record.is_file() and sidecar.is_file()
    rec = read_record(record)
    assert {"elevator", "alpha", "q", "az"} <= set(rec.channels)
    assert rec.aircraft is not None and rec.flight == builtin_aircraft("seed")[1]
    assert np.isclose(rec.time[-1] - rec.time[0], SIM_DURATION_S)


def test_simulate_refuses_to_overwrite_then_force_works(tmp_path, capsys):
    out = tmp_path / "rec.csv"
    assert run(capsys, "simulate", "--seed", "1", "--out", out)[0] == 0
    before = out.read_bytes()
    rc, _, err = run(capsys, "simulate", "--seed", "2", "--out", out)
    assert_one_line_error(rc, err, out)
    assert out.read_bytes() == before, "refused, yet the file changed"
    rc, stdout, err = run(capsys, "simulate", "--seed", "2", "--out", out, "--overwrite")
    assert rc == 0, err
    assert str(out) in stdout
    assert out.read_bytes() != before


def test_simulate_refuses_when_only_the_sidecar_exists(tmp_path, capsys):
    out = tmp_path / "rec.csv"
    sidecar = out.with_suffix(".toml")
    sidecar.write_text("# someone else's file\n")
    rc, _, err = run(capsys, "simulate", "--out", out)
    assert_one_line_error(rc, err, sidecar)
    assert not out.exists()
    assert sidecar.read_text() == "# someone else's file\n"


def test_simulate_debug_lets_the_exception_through(tmp_path, capsys):
    out = tmp_path / "rec.csv"
    assert run(capsys, "simulate", "--out", out)[0] == 0
    with pytest.raises(OutputExistsError, match="rec.csv"):
        main(["--debug", "simulate", "--out", str(out)])


# -------------------------------------------------------------------- fit
def test_fit_json_layout(record, capsys):
    data = fit_json(capsys, record)
    assert data["model"] == "quasi-steady"
    est = data["estimates"]
    assert set(est) == TABLE3_PARAMETERS
    for name, pair in est.items():
        assert isinstance(pair, list) and len(pair) == 2, name
        value, se = pair
        assert np.isfinite(value) and np.isfinite(se) and se > 0, (name, pair)
    corr = data["correlation"]
    assert corr["names"] == data["free"] and set(corr["names"]) == TABLE3_PARAMETERS
    matrix = np.array(corr["matrix"])
    assert matrix.shape == (len(corr["names"]),) * 2
    np.testing.assert_allclose(matrix, matrix.T, atol=1e-6)
    np.testing.assert_allclose(np.diag(matrix), 1.0)
    assert np.all(np.abs(matrix) <= 1 + 1e-9)
    lo, hi = data["band_rad_s"]
    assert isinstance(data["band_rad_s"], list) and 0 < lo < hi
    assert isinstance(data["n_frequencies"], int) and data["n_frequencies"] >= 3
    assert data["fixed"] == {} and data["ties"] == {}
    corrected = data["standard_errors_corrected"]
    assert set(corrected) == TABLE3_PARAMETERS
    assert all(np.isfinite(v) and v > 0 for v in corrected.values())


def test_fit_tie_ties_cm_q(record, capsys):
    data = fit_json(capsys, record, "--tie")
    aircraft, _ = builtin_aircraft("seed")
    factor = -aircraft.tail_arm / aircraft.wing_chord
    assert data["ties"] == {"Cm_q": ["CL_q", pytest.approx(factor, rel=1e-12)]}
    assert "Cm_q" not in data["free"] and "Cm_q" not in data["correlation"]["names"]
    cm_q, cm_q_se = data["estimates"]["Cm_q"]
    cl_q, cl_q_se = data["estimates"]["CL_q"]
    assert cm_q == pytest.approx(factor * cl_q, rel=1e-12)
    assert cm_q_se == pytest.approx(abs(factor) * cl_q_se, rel=1e-9)


def test_fit_fix_fixes_a_parameter(record, capsys):
    data = fit_json(capsys, record, "--fix", "CL_delta_e=0.74")
    assert data["fixed"] == {"CL_delta_e": 0.74}
    assert data["estimates"]["CL_delta_e"] == [0.74, 0.0]
    assert "CL_delta_e" not in data["free"]
    assert len(data["correlation"]["matrix"]) == len(TABLE3_PARAMETERS) - 1


def test_fit_band(record, capsys):
    data = fit_json(capsys, record, "--band", "0.5", "8")
    lo, hi = data["band_rad_s"]
    assert 0.5 <= lo < hi <= 8.0
    expected = independent_frequencies(SIM_DURATION_S, (0.5, 8.0))
    assert data["n_frequencies"] == expected.size
    np.testing.assert_allclose([lo, hi], expected[[0, -1]], rtol=1e-9)


def test_fit_unsteady_model_recovers_the_truth(record, capsys):
    """End to end: the data's own model, product fixed, lands within 4 standard errors."""
    rc, out, err = run(capsys, "fit", record, "--model", "unsteady-downwash", "--json",
                       "--fix", f"downwash_product={SEED_TRUTH['downwash_product']}")
    assert rc == 0, err
    est = json.loads(out)["estimates"]
    for name in TABLE3_PARAMETERS:
        value, se = est[name]
        assert abs(value - SEED_TRUTH[name]) < 4 * se, (name, value, se, SEED_TRUTH[name])


def test_fit_reports_both_forms_of_the_derivatives(record, capsys):
    """The converted form equals a fit of the other parametrisation (ML is invariant)."""
    nondim = fit_json(capsys, record)
    rc, out, err = run(capsys, "fit", record, "--model", "quasi-steady-dimensional", "--json")
    assert rc == 0, err
    dim = json.loads(out)
    converted = nondim["derivatives"]["dimensional"]
    assert set(converted) == set(dim["estimates"])
    for name, (value, se) in dim["estimates"].items():
        assert converted[name][0] == pytest.approx(value, rel=1e-5, abs=1e-7), name
        assert converted[name][1] == pytest.approx(se, rel=1e-3), name
    back = dim["derivatives"]["nondimensional"]
    for name, (value, se) in nondim["estimates"].items():
        assert back[name][0] == pytest.approx(value, rel=1e-5, abs=1e-7), name
        assert back[name][1] == pytest.approx(se, rel=1e-3), name
    assert nondim["derivatives"]["missing"] == {}
    rc, out, _ = run(capsys, "fit", record, "--model", "quasi-steady")
    assert "dimensional form" in out and "M_alpha" in out


def test_fit_text_output(record, capsys):
    rc, out, err = run(capsys, "fit", record, "--model", "quasi-steady", "--tie")
    assert rc == 0, err
    assert out.startswith("model quasi-steady")
    assert "tied" in out and "correlation:" in out and "fit error" in out
    header = next(line for line in out.splitlines() if line.startswith("parameter"))
    assert "1/rad" in out and "unit" in header


@pytest.mark.parametrize("model", ["warp-drive", "quasi-steady+warp-drive"])
def test_fit_unknown_model(record, capsys, model):
    rc, _, err = run(capsys, "fit", record, "--model", model)
    assert_one_line_error(rc, err, "warp-drive")


def test_fit_missing_record_file(tmp_path, capsys):
    missing = tmp_path / "no-such-record.csv"
    rc, _, err = run(capsys, "fit", missing, "--model", "quasi-steady")
    assert_one_line_error(rc, err, missing)


@pytest.mark.parametrize("fix", ["CL_delta_e", "CL_delta_e=abc", "no_such_parameter=1"],
                         ids=["no-equals", "not-a-number", "unknown-parameter"])
def test_fit_bad_fix(record, capsys, fix):
    rc, _, err = run(capsys, "fit", record, "--model", "quasi-steady", "--fix", fix)
    assert_one_line_error(rc, err, fix.split("=")[0])


def test_fit_debug_lets_the_exception_through(record, tmp_path):
    missing = tmp_path / "no-such-record.csv"
    with pytest.raises(RecordError, match="no-such-record.csv"):
        main(["--debug", "fit", str(missing), "--model", "quasi-steady"])
    with pytest.raises(DownwashError, match="warp-drive"):
        main(["--debug", "fit", str(record), "--model", "warp-drive"])


def test_argparse_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as info:
        main(["fit"])
    _, err = capsys.readouterr()
    assert info.value.code == 2
    assert len(err.splitlines()) == 1 and "Traceback" not in err


def test_os_level_user_error_exits_2(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder\n")
    rc, _, err = run(capsys, "simulate", "--out", blocker / "rec.csv")
    assert_one_line_error(rc, err)


# ------------------------------------------------------------------- demo
def test_demo_writes_report_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "demo"
    rc, stdout, err = run(capsys, "demo", "--out", out, "--quick", "--quiet")
    assert rc == 0, err
    assert (out / "report.md").is_file()
    assert list(out.glob("*.png")), "no figures written"
    report = (out / "report.md").read_text()
    assert "Table 3" in report
    tables = [line for line in report.splitlines() if line.startswith("| parameter |")]
    assert len(tables) >= 3 and all(t.startswith("| parameter | unit |") for t in tables)
    assert report.count("Posterior-predictive check") == 2  # one per posterior
    pngs = sorted(out.glob("*.png"))
    for png in pngs:
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png
    assert any(f"]({png.name})" in report for png in pngs), "report.md links no figure"
    (out / "marker").write_text("from the first run\n")

    rc, _, err = run(capsys, "demo", "--out", out, "--quick", "--quiet")
    assert_one_line_error(rc, err, out)
    assert (out / "marker").exists(), "refused, yet the folder changed"

    rc, _, err = run(capsys, "demo", "--out", out, "--quick", "--quiet", "--overwrite")
    assert rc == 0, err
    assert (out / "report.md").is_file() and not (out / "marker").exists()


def test_demo_force_never_replaces_a_foreign_folder(tmp_path, capsys):
    out = tmp_path / "my-data"
    out.mkdir()
    (out / "precious.csv").write_text("1,2,3\n")
    rc, _, err = run(capsys, "demo", "--out", out, "--quick", "--quiet", "--overwrite")
    assert_one_line_error(rc, err, out)
    assert (out / "precious.csv").read_text() == "1,2,3\n"


def test_sample_warns_when_the_residual_is_coloured():
    """Unadjusted (--robust off) where the sandwich test rejects: a warning; else none."""
    import warnings

    from downwash.cli.sample import _warn_coloured
    from downwash.records import DownwashWarning

    def summary(p_value, adjustment="none"):
        return {"likelihood_adjustment": adjustment, "robust_ratio": 1.8,
                "robust_p_value": p_value}

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _warn_coloured(summary(0.2))  # the test does not reject
        _warn_coloured(summary(0.001, "curvature"))  # rejected, and the run adjusted
        _warn_coloured(summary(None))  # not tested
    assert not caught
    with pytest.warns(DownwashWarning, match=r"p = 0\.001: noise-robust standard errors up "
                                             r"to 1\.80 x the Cramér-Rao bounds"):
        _warn_coloured(summary(0.001))


def test_every_command_shares_the_model_and_out_options():
    """One vocabulary: --model defaults to the same model wherever it is taken (campaign
    once required it), and whatever writes a file or folder names it -o/--out."""
    import argparse

    from downwash.cli.main import build_parser
    from downwash.cli.options import DEFAULT_MODEL

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    seen = set()
    for name, command in sub.choices.items():
        options = {o: a for a in command._actions for o in a.option_strings}
        if "--model" in options:
            seen.add(name)
            assert options["--model"].default == DEFAULT_MODEL, name
            assert not options["--model"].required, name
        if "--out" in options:
            assert "-o" in options and options["-o"] is options["--out"], name
    assert {"campaign", "fit", "sample", "diagnose", "sensitivity", "design"} <= seen
