"""Prior sensitivity and maneuver sweeps: the command, the fast path, local and Dask runs.

Chains are short (1500 steps, convergence checks every 250): the runs are not
converged, which does not matter here; what is tested is that the comparison
is computed right, that the same seeds give the same draws bit for bit on a
local process pool and on a Dask cluster, and that reweighting agrees with
sampling anew.
"""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from downwash.aircraft import builtin_aircraft
from downwash.cli import main
from downwash.models import build_model
from downwash.priors import load_prior
from downwash.results import load_result, posterior_matrix
from downwash.sensitivity import (
    PosteriorJob,
    SamplerSettings,
    importance_weights,
    parameter_statistics,
    prior_sensitivity,
    reweight_blocker,
    reweighted_tree,
    run_job,
)

PRIORS = Path(__file__).resolve().parents[2] / "priors"
WEAK, GEOMETRY, FIXED = (str(PRIORS / f"seed-{n}.toml")
                         for n in ("weak", "geometry", "fixed-product"))
MODEL = "unsteady-downwash"
PARAMS = ("CL_alpha", "CL_q", "CL_delta_e", "Cm_alpha", "Cm_q", "Cm_delta_e",
          "downwash_product")
STAT_KEYS = {"mean", "sd", "shift_sd", "contraction"}
SHORT = ["--steps", "1500", "--check-every", "250", "--seed", "3", "--band", "0.4", "10",
         "--quiet"]
SETTINGS = SamplerSettings(max_steps=1500, check_every=250, seed=3)



def prior_flags(*priors) -> list:
    """``--prior P`` once per prior."""
    return [arg for prior in priors for arg in ("--prior", prior)]

def run(capsys, *argv):
    """Run the CLI in-process; argparse's own errors (SystemExit) count as exit statuses."""
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def run_cli(*argv) -> dict:
    """Run the command with --json, capturing stdout (module-scoped fixtures lack capsys)."""
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main([str(a) for a in argv])
    assert rc == 0
    return json.loads(buf.getvalue())


def assert_one_line_error(rc, err, *names):
    assert rc == 2, err
    lines = err.splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{err}"
    for name in names:
        assert str(name) in lines[0], f"{name!r} not in {lines[0]!r}"


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sens-data")
    paths = []
    for seed in (1, 2):
        path = folder / f"rec{seed}.csv"
        assert main(["simulate", "--aircraft", "seed", "--model", MODEL, "--input", "3211",
                     "--seed", str(seed), "--out", str(path)]) == 0
        paths.append(str(path))
    return paths


@pytest.fixture(scope="module")
def local_run(records, tmp_path_factory):
    out = tmp_path_factory.mktemp("sens-local") / "study"
    data = run_cli("sensitivity", records[0], "--model", MODEL, *prior_flags(WEAK, GEOMETRY, FIXED),
                   "--out", out, "--jobs", "2", "--json", "--plots", *SHORT)
    return data, out


@pytest.fixture(scope="module")
def dask_run(records, tmp_path_factory):
    distributed = pytest.importorskip("dask.distributed")
    out = tmp_path_factory.mktemp("sens-dask") / "study"
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        data = run_cli("sensitivity", records[0], "--model", MODEL,
                       *prior_flags(WEAK, GEOMETRY, FIXED), "--out", out,
                       "--scheduler", cluster.scheduler_address, "--json", *SHORT)
    return data, out


@pytest.fixture(scope="module")
def seed_priors():
    ac, _ = builtin_aircraft("seed")
    names = build_model(MODEL, *builtin_aircraft("seed")).parameter_names
    return {p: load_prior(p, names, aircraft=ac, model=MODEL) for p in (WEAK, GEOMETRY, FIXED)}


# ------------------------------------------------------------------ the command
def test_json_shape(local_run):
    data, _ = local_run
    assert data["reference"] == WEAK
    assert list(data["priors"]) == [WEAK, GEOMETRY, FIXED]
    for prior, table in data["priors"].items():
        assert tuple(table) == PARAMS, prior
        for name, stats in table.items():
            assert set(stats) == STAT_KEYS, (prior, name)
    assert all(v["shift_sd"] == 0.0 for v in data["priors"][WEAK].values())
    assert data["paths"] == {WEAK: "sampled", GEOMETRY: "reweighted", FIXED: "sampled"}
    fixed = data["priors"][FIXED]["downwash_product"]
    assert fixed["mean"] == 0.3256 and fixed["sd"] == 0.0
    assert fixed["contraction"] is None        # undefined for a Fixed parameter: null
    assert data["status"][FIXED]["downwash_product"] == "fixed"
    assert "fixed" in data["runs"][FIXED]["reason"]
    assert data["runs"][GEOMETRY]["ess"] >= 1000 and data["runs"][GEOMETRY]["pareto_k"] < 0.7


def test_folder_holds_every_output(local_run):
    data, out = local_run
    names = {p.name for p in out.iterdir()}
    assert {"seed-weak.nc", "seed-geometry.nc", "seed-fixed-product.nc", "sensitivity.csv",
            "sensitivity.json", "summary.md", "corner.png", "forest.png"} <= names
    assert json.loads((out / "sensitivity.json").read_text())["priors"] == data["priors"]
    header, *rows = (out / "sensitivity.csv").read_text().splitlines()
    assert header.startswith("parameter,run,reference,path,status,mean,sd,q05,q95,shift_sd,"
                             "contraction")
    assert len(rows) == 3 * len(PARAMS)
    summary = (out / "summary.md").read_text()
    assert "reweighted" in summary and "## downwash_product [1/rad]" in summary
    tree = load_result(out / "seed-geometry.nc")
    assert tree.attrs["sensitivity_path"] == "reweighted"
    assert tree.attrs["prior_file"] == GEOMETRY


def test_a_stored_run_is_linked_into_the_folder_not_written_again(local_run, tmp_path):
    """A sampled run kept in ``.runs`` as it finished is that run's file: the report
    links it under its name instead of writing the NetCDF a second time."""
    import shutil

    from downwash.results import schema
    from downwash.sensitivity.report import RUNS_FOLDER, _stored_or_saved

    _, out = local_run
    tree = load_result(out / "seed-weak.nc")
    key = tree.attrs[schema.SENSITIVITY_KEY]
    (tmp_path / RUNS_FOLDER).mkdir()
    stored = tmp_path / RUNS_FOLDER / f"{key}.nc"
    shutil.copyfile(out / "seed-weak.nc", stored)
    path = _stored_or_saved(tree, tmp_path, "seed-weak.nc")
    assert path.samefile(stored)
    a, b = posterior_matrix(tree), posterior_matrix(load_result(path))
    assert a[0] == b[0] and np.array_equal(a[1], b[1])
    del tree.attrs[schema.SENSITIVITY_KEY]  # not stored: written
    other = _stored_or_saved(tree, tmp_path, "other.nc")
    assert not other.samefile(stored) and load_result(other).attrs["prior_file"] == WEAK


def test_local_pool_and_dask_give_identical_draws(local_run, dask_run):
    local, lout = local_run
    remote, dout = dask_run
    assert not list(dout.glob("*.png"))  # figures only when asked (--plots)
    assert remote["priors"] == local["priors"]
    assert remote["paths"] == local["paths"]
    for stem in ("seed-weak", "seed-geometry", "seed-fixed-product"):
        a, b = load_result(lout / f"{stem}.nc"), load_result(dout / f"{stem}.nc")
        for group in ("posterior", "sample_stats", "log_likelihood"):
            assert set(a[group].data_vars) == set(b[group].data_vars)
            for var in a[group].data_vars:
                x, y = a[group][var].values, b[group][var].values
                assert x.dtype == y.dtype and np.array_equal(x, y), (stem, group, var)
    workers = {local["runs"][WEAK]["worker"], remote["runs"][WEAK]["worker"]}
    assert len(workers) == 2          # really ran in two different processes


def test_shift_and_contraction_by_hand(local_run, seed_priors):
    data, out = local_run
    ref = load_result(out / "seed-weak.nc")
    ref_mean, ref_sd = {}, {}
    for name in PARAMS:
        x = ref["posterior"][name].values.ravel()
        ref_mean[name], ref_sd[name] = x.mean(), x.std(ddof=1)
    for prior, stem in ((WEAK, "seed-weak"), (FIXED, "seed-fixed-product")):
        tree = load_result(out / f"{stem}.nc")
        for name in PARAMS:
            got = data["priors"][prior][name]
            if name in seed_priors[prior].fixed:
                mean, sd = seed_priors[prior].fixed[name], 0.0
                contraction = None
            else:
                x = tree["posterior"][name].values.ravel()
                mean, sd = x.mean(), x.std(ddof=1)
                contraction = 1 - sd**2 / seed_priors[prior].distributions[name].variance
            np.testing.assert_allclose(got["mean"], mean, rtol=1e-12)
            np.testing.assert_allclose(got["sd"], sd, rtol=1e-12)
            np.testing.assert_allclose(got["shift_sd"], (mean - ref_mean[name]) / ref_sd[name],
                                       rtol=1e-9, atol=1e-12)
            if contraction is None:
                assert got["contraction"] is None
            else:
                np.testing.assert_allclose(got["contraction"], contraction, rtol=1e-12)
    # the reweighted prior: weighted moments of the reference draws
    w = np.exp(load_result(out / "seed-geometry.nc")["importance"]["reference_log_weight"]
               .values.ravel())
    assert w.sum() == pytest.approx(1.0, rel=1e-12)
    for name in PARAMS:
        x = ref["posterior"][name].values.ravel()
        mean = np.sum(w * x)
        sd = np.sqrt(np.sum(w * (x - mean) ** 2) / (1 - np.sum(w * w)))
        got = data["priors"][GEOMETRY][name]
        np.testing.assert_allclose(got["mean"], mean, rtol=1e-12)
        np.testing.assert_allclose(got["sd"], sd, rtol=1e-10)
        np.testing.assert_allclose(got["shift_sd"], (mean - ref_mean[name]) / ref_sd[name],
                                   rtol=1e-9, atol=1e-12)
        var = seed_priors[GEOMETRY].distributions[name].variance
        np.testing.assert_allclose(got["contraction"], 1 - sd**2 / var, rtol=1e-10)


def test_reweighting_agrees_with_sampling_anew(local_run, records, seed_priors):
    """The fast path's answer for the geometry prior matches a direct run of it.

    Tolerance from the Monte Carlo errors: the difference of the two means has
    standard error sd * sqrt(1/ESS_direct + 1/ESS_reweighted), with ESS_reweighted
    the reference's bulk ESS times the weights' ESS fraction; allow 4 of them,
    and never more than 0.2 posterior sd.
    """
    import arviz as az

    from downwash.records import read_any
    from downwash.spectra import record_spectrum

    data, out = local_run
    rec = read_any(records[0])
    spec = record_spectrum(rec, (0.4, 10.0))
    model = build_model(MODEL, rec.aircraft, rec.flight, outputs=spec.output_names)
    direct = run_job(PosteriorJob(label="direct", spectra=(spec,), model=model,
                                  prior=seed_priors[GEOMETRY], settings=SETTINGS)).tree
    ref = load_result(out / "seed-weak.nc")
    fraction = data["runs"][GEOMETRY]["ess_fraction"]
    for name in PARAMS:
        x = direct["posterior"][name].values
        ess_direct = float(az.ess(x, method="bulk"))
        ess_rw = float(az.ess(ref["posterior"][name].values, method="bulk")) * fraction
        sd = x.std(ddof=1)
        diff = data["priors"][GEOMETRY][name]["mean"] - x.mean()
        se = sd * math.sqrt(1 / ess_direct + 1 / ess_rw)
        assert abs(diff) < min(4 * se, 0.2 * sd), (name, diff / sd, diff / se)
        assert data["priors"][GEOMETRY][name]["sd"] == pytest.approx(sd, rel=0.2)


def test_fixed_or_tied_priors_must_resample(seed_priors):
    ac, _ = builtin_aircraft("seed")
    names = build_model(MODEL, *builtin_aircraft("seed")).parameter_names
    tied = load_prior(PRIORS / "seed-cmq-tied.toml", names, aircraft=ac, model=MODEL)
    assert "fixed" in reweight_blocker(seed_priors[WEAK], seed_priors[FIXED])
    assert "fixed" in reweight_blocker(seed_priors[FIXED], seed_priors[WEAK])
    assert "ties" in reweight_blocker(seed_priors[WEAK], tied)
    assert reweight_blocker(seed_priors[WEAK], seed_priors[GEOMETRY]) is None
    coefficient, sensor = (load_prior(PRIORS / f"seed-{n}.toml", names, aircraft=ac,
                                      model=MODEL) for n in ("sampled-noise", "sensor-noise"))
    assert "noise scale" in reweight_blocker(coefficient, sensor)


def test_identical_prior_reweights_to_the_same_draws(local_run, seed_priors):
    _, out = local_run
    ref = load_result(out / "seed-weak.nc")
    prior = seed_priors[WEAK]
    rw = importance_weights(ref, prior, prior)
    _, theta = posterior_matrix(ref)
    assert rw.pareto_k is None and rw.ess == pytest.approx(theta.shape[0])
    assert rw.verdict()[0]
    same = reweighted_tree(ref, prior, prior, rw, seed=9)
    for name in PARAMS:
        assert np.array_equal(same["posterior"][name].values, ref["posterior"][name].values)
    stats = parameter_statistics(ref, prior, weights=rw.weights)
    plain = parameter_statistics(ref, prior)
    for name in PARAMS:
        assert stats[name]["mean"] == pytest.approx(plain[name]["mean"], rel=1e-12)
        assert stats[name]["sd"] == pytest.approx(plain[name]["sd"], rel=1e-12)


def test_poor_coverage_resamples(local_run, seed_priors):
    """A prior far from the reference posterior leaves too few effective draws."""
    from downwash.priors import parse_prior

    _, out = local_run
    ref = load_result(out / "seed-weak.nc")
    text = Path(WEAK).read_text().replace("minimum = 0.0\nmaximum = 1.5",
                                          "minimum = 0.0\nmaximum = 0.30")
    narrow = parse_prior(text, "narrow.toml", seed_priors[WEAK].names, model=MODEL)
    rw = importance_weights(ref, seed_priors[WEAK], narrow)
    ok, why = rw.verdict()
    assert not ok and "resampled" in why and rw.ess_fraction < 0.1


def test_api_runs_inline_and_reports_paths(records, seed_priors):
    """The library call without an executor (this process), reweighting switched off."""
    from downwash.records import read_any
    from downwash.spectra import record_spectrum

    rec = read_any(records[0])
    spec = record_spectrum(rec, (0.4, 10.0))
    model = build_model(MODEL, rec.aircraft, rec.flight, outputs=spec.output_names)
    short = SamplerSettings(max_steps=300, check_every=100, seed=3)
    res = prior_sensitivity(spec, model, [seed_priors[WEAK], seed_priors[GEOMETRY]],
                            settings=short, reweight=False)
    assert [res.runs[lab].path for lab in res.labels] == ["sampled", "sampled"]
    assert res.runs[GEOMETRY].reason == "reweighting switched off"
    assert res.to_json()["reference"] == WEAK


# -------------------------------------------------------------------- the sweep
def test_sweep_over_records(records, tmp_path, capsys):
    out = tmp_path / "sweep"
    rc, text, err = run(capsys, "sensitivity", *records, "--model", MODEL, "--prior", WEAK,
                        "--per-record", "--out", out, "--jobs", "2", "--json", *SHORT)
    assert rc == 0, err
    data = json.loads(text)
    assert data["mode"] == "records" and data["reference"] == records[0]
    assert list(data["records"]) == records
    assert data["prior"] == WEAK
    for table in data["records"].values():
        assert tuple(table) == PARAMS
        assert all(set(s) == STAT_KEYS for s in table.values())
    c = data["consistency"]["Cm_q"]
    m = np.array([data["records"][r]["Cm_q"]["mean"] for r in records])
    w = 1 / np.array([data["records"][r]["Cm_q"]["sd"] for r in records]) ** 2
    pooled = np.sum(w * m) / np.sum(w)
    assert c["pooled_mean"] == pytest.approx(pooled, rel=1e-12)
    assert c["chi2"] == pytest.approx(np.sum(w * (m - pooled) ** 2), rel=1e-12)
    assert c["dof"] == 1 and 0 <= c["p_value"] <= 1
    assert (out / "rec1.nc").is_file() and (out / "rec2.nc").is_file()
    assert "Consistency of the maneuvers" in (out / "summary.md").read_text()
    # each record its own random stream (the consistency test pools them)
    from downwash.sensitivity.jobs import stream_seed

    seeds = [int(load_result(out / f"rec{i}.nc").attrs["seed"]) for i in (1, 2)]
    assert seeds == [stream_seed(3, r) for r in records] and seeds[0] != seeds[1]


# ------------------------------------------------------------------- the errors
def test_no_priors_is_a_one_line_error(records, tmp_path, capsys):
    rc, _, err = run(capsys, "sensitivity", records[0], "--model", MODEL, "--out", tmp_path / "x")
    assert_one_line_error(rc, err, "--prior")
    rc, _, err = run(capsys, "sensitivity", records[0], "--model", MODEL, "--out",
                     tmp_path / "x", "--prior")
    assert_one_line_error(rc, err, "--prior")


def test_prior_for_another_model_is_a_one_line_error(records, tmp_path, capsys):
    other = PRIORS / "seed-quasi-steady.toml"
    rc, _, err = run(capsys, "sensitivity", records[0], "--model", MODEL, *prior_flags(WEAK, other),
                     "--out", tmp_path / "x", *SHORT)
    assert_one_line_error(rc, err, "seed-quasi-steady.toml", "quasi-steady")
    assert not (tmp_path / "x").exists()


def test_other_settings_errors(records, tmp_path, capsys):
    rc, _, err = run(capsys, "sensitivity", *records, "--model", MODEL, *prior_flags(WEAK,
                     GEOMETRY), "--per-record", "--out", tmp_path / "x")
    assert_one_line_error(rc, err, "--per-record")
    rc, _, err = run(capsys, "sensitivity", records[0], "--model", MODEL, *prior_flags(WEAK, WEAK),
                     "--out", tmp_path / "x")
    assert_one_line_error(rc, err, "twice")
    rc, _, err = run(capsys, "sensitivity", records[0], "--model", MODEL, "--prior", WEAK, "--jobs",
                     "2", "--scheduler", "tcp://127.0.0.1:1", "--out", tmp_path / "x")
    assert_one_line_error(rc, err, "--scheduler")
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "keep.txt").write_text("mine")
    rc, _, err = run(capsys, "sensitivity", records[0], "--model", MODEL, "--prior", WEAK, "--out",
                     tmp_path / "taken", "--overwrite")
    assert_one_line_error(rc, err, "not a sensitivity folder")
    assert (tmp_path / "taken" / "keep.txt").read_text() == "mine"


def test_missing_dask_names_the_extra(records, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    rc, _, err = run(capsys, "sensitivity", records[0], "--model", MODEL, "--prior", WEAK,
                     "--scheduler", "tcp://127.0.0.1:8786", "--out", tmp_path / "x", *SHORT)
    assert_one_line_error(rc, err, "downwash[dask]")


# -------------------------------------------------------------------- resuming
@pytest.mark.slow
def test_killed_study_resumes_with_its_finished_runs(records, tmp_path):
    """SIGKILL after the first run: --resume keeps it and ends with the same draws."""
    import os
    import signal
    import subprocess

    def cmd(out, *extra):
        return [sys.executable, "-m", "downwash.cli", "sensitivity", records[0], "--model",
                MODEL, *prior_flags(WEAK, FIXED, GEOMETRY), "--out", str(out), "--jobs", "1",
                "--no-reweight", *map(str, SHORT[:-1]), *extra]

    whole = tmp_path / "whole"
    subprocess.run(cmd(whole, "--quiet"), check=True, capture_output=True)
    cut = tmp_path / "cut"
    proc = subprocess.Popen(cmd(cut), stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                            text=True)
    first = proc.stderr.readline()  # the first run is finished and stored
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    proc.stderr.close()
    assert first.startswith("sampled "), first
    assert not (cut / "sensitivity.json").exists()
    assert len(list((cut / ".runs").glob("*.nc"))) == 1
    again = subprocess.run(cmd(cut), capture_output=True, text=True)
    assert "exists; pass --overwrite to replace it or --resume" in again.stderr
    done = subprocess.run(cmd(cut, "--resume"), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    lines = done.stderr.splitlines()
    assert sum(x.startswith("took the stored run of") for x in lines) == 1, lines
    assert sum(x.startswith("sampled ") for x in lines) == 2, lines
    assert not (cut / ".runs").exists()
    for stem in ("seed-weak", "seed-fixed-product", "seed-geometry"):
        a, b = load_result(whole / f"{stem}.nc"), load_result(cut / f"{stem}.nc")
        na, ma = posterior_matrix(a)
        nb, mb = posterior_matrix(b)
        assert na == nb and np.array_equal(ma, mb), stem
    tables = [json.loads((d / "sensitivity.json").read_text())["priors"] for d in (whole, cut)]
    assert tables[0] == tables[1]


def test_different_noise_models_must_resample(seed_priors):
    """Draws under one noise model are not a posterior under another: no reweighting."""
    import dataclasses

    weak = seed_priors[WEAK]
    bands = dataclasses.replace(weak, noise_model="bands")
    assert "noise model" in reweight_blocker(weak, bands)
    assert "noise model" in reweight_blocker(bands, weak)
    wider = dataclasses.replace(bands, frequencies_per_band=20)
    assert "frequencies per noise band" in reweight_blocker(bands, wider)
    assert reweight_blocker(bands, dataclasses.replace(weak, noise_model="bands")) is None


def test_auto_noise_model_reaches_every_run(tmp_path, seed_priors):
    """A turbulent record: with noise_model="auto" every run uses the coloured model the
    residual asks for (recorded in its result and the report); the prior's own is white."""
    from downwash.errors import SettingsError
    from downwash.sensitivity import markdown_report

    spec, model = _gusty(tmp_path, 4)
    used = {}
    for choice in (None, "auto"):
        settings = SamplerSettings(max_steps=600, check_every=200, seed=3, noise_model=choice)
        res = prior_sensitivity(spec, model, [seed_priors[WEAK], seed_priors[GEOMETRY]],
                                settings=settings)
        used[choice] = {lab: res.trees[lab].attrs["noise_model"] for lab in res.labels}
        if choice == "auto":
            report = markdown_report(res)
    assert set(used[None].values()) == {"white"}
    assert len(set(used["auto"].values())) == 1
    assert next(iter(used["auto"].values())) in ("bands", "bands-correlated")
    assert "Noise model: auto (used: bands" in report
    with pytest.raises(SettingsError, match="noise model"):
        SamplerSettings(noise_model="pink")


def test_band_noise_prior_runs_as_sample_does(tmp_path, seed_priors):
    """A prior whose ``[noise]`` says bands: the study's run is exactly ``sample``'s run.

    The walkers start from the ML fit under the prior's noise model, and the end
    terms are profiled with its per-band levels. (The study used to make its own
    white fit, so a band prior got white end-term weights and another posterior.)
    """
    import dataclasses

    from downwash.posterior import sample_posterior

    spec, model = _gusty(tmp_path, 5)
    prior = dataclasses.replace(seed_priors[WEAK], noise_model="bands")
    settings = SamplerSettings(max_steps=400, check_every=200, seed=3)
    study = run_job(PosteriorJob(label="bands", spectra=(spec,), model=model, prior=prior,
                                 settings=settings)).tree
    direct = sample_posterior(spec, model, prior, max_steps=400, check_every=200, seed=3,
                              progress=False).tree
    assert study.attrs["noise_model"] == direct.attrs["noise_model"] == "bands"
    for name in ("Cm_alpha", "Cm_q", "CL_alpha"):
        np.testing.assert_array_equal(study["posterior"][name].values,
                                      direct["posterior"][name].values)


def _gusty(tmp_path, seed):
    """A light-turbulence 3211 record of the seed aircraft: its spectrum and the model."""
    from downwash.records import read_any
    from downwash.spectra import record_spectrum

    path = tmp_path / "gusty.csv"
    assert main(["simulate", "--aircraft", "seed", "--model", MODEL, "--input", "3211",
                 "--turbulence", "light", "--seed", str(seed), "--out", str(path)]) == 0
    rec = read_any(path)
    spec = record_spectrum(rec, (0.4, 10.0))
    return spec, build_model(MODEL, rec.aircraft, rec.flight, outputs=spec.output_names)


def test_shipped_prior_names_resolve_as_in_sample(tmp_path):
    """``--prior seed-weak`` (cli.md's own example) named no file in sensitivity while
    ``sample`` resolved it; both take a shipped prior's name now."""
    from downwash.cli.main import build_parser
    from downwash.cli.sensitivity import _checked_priors
    from downwash.errors import PriorFileError

    args = build_parser().parse_args(["sensitivity", "r.csv", "--out", str(tmp_path / "s"),
                                      "--prior", "seed-weak", "--prior", GEOMETRY,
                                      "--reference", "seed-fixed-product"])
    priors = _checked_priors(args)
    assert [Path(p).name for p in priors] == ["seed-fixed-product.toml", "seed-weak.toml",
                                              "seed-geometry.toml"]
    assert all(Path(p).is_file() for p in priors)
    args = build_parser().parse_args(["sensitivity", "r.csv", "--out", str(tmp_path / "s"),
                                      "--prior", "no-such-prior"])
    with pytest.raises(PriorFileError, match="no-such-prior"):
        _checked_priors(args)
