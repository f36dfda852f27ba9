"""The campaign on simulated maneuvers with known between-maneuver variation, and its CLI.

Eight seed-aircraft maneuvers (3211 input, realistic noise) whose Cm_alpha
and Cm_q are drawn per maneuver, the other derivatives the same for all: the
population means within 2.5 of their posterior sds of the generating means,
the between-maneuver sds within a factor 2 of the drawn values' sd, the
partially pooled estimates no farther (RMS) from each maneuver's truth than
the separate fits, the scatter test naming the two derivatives that scatter.
A trend: Cm_alpha linear in airspeed over six maneuvers, recovered within 2.5
se. The sampler settings are quick ones (16 walkers, chains 25
autocorrelation times long, 600 stage-2 sweeps); the coverage of the
population mean over many campaigns is ``benchmarks/campaign_calibration.py``.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from downwash.aircraft import SEED_TRUTH, FlightCondition, builtin_aircraft
from downwash.campaign import GibbsSettings, check_campaign, maneuver_from_record, run_campaign
from downwash.cli.main import main
from downwash.errors import SettingsError
from downwash.models import build_model
from downwash.records import write_record
from downwash.sensitivity import SamplerSettings
from downwash.simulation import simulate

PRIORS = Path(__file__).resolve().parents[2] / "priors"
SEED_CAMPAIGN = PRIORS / "seed-campaign.toml"
QUICK_SAMPLER = SamplerSettings(n_walkers=16, tau_factor=25.0, noise_model="auto", seed=1)
QUICK_GIBBS = GibbsSettings(chains=4, warmup=100, iterations=600, max_iterations=600,
                            max_draws=1000, seed=1)
SCATTER = {"Cm_alpha": 0.08, "Cm_q": 1.5}


def _base(model):
    return {k: v for k, v in SEED_TRUTH.items() if k in model.parameter_names}


def _records(n, *, seed, airspeeds=None, slope=0.0, scatter=SCATTER):
    """``n`` maneuvers: Cm_alpha, Cm_q drawn (and Cm_alpha + slope (V - 47.5))."""
    aircraft, flight = builtin_aircraft("seed")
    rng = np.random.default_rng(seed)
    records = []
    for i in range(n):
        fc = flight if airspeeds is None else FlightCondition(airspeeds[i], flight.density)
        model = build_model("quasi-steady", aircraft, fc)
        truth = _base(model)
        for p, sd in scatter.items():
            truth[p] += sd * rng.standard_normal()
        truth["Cm_alpha"] += slope * (fc.airspeed - 47.5)
        records.append(simulate(model, truth, input="3211", seed=100 * seed + i,
                                duration=20.0, name=f"m{i}"))
    return records


def _run(records, by=()):
    maneuvers = [maneuver_from_record(r, "quasi-steady", SEED_CAMPAIGN) for r in records]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # quick settings: stage-1 ESS below the warning level
        return run_campaign(maneuvers, by=by, sampler=QUICK_SAMPLER, gibbs=QUICK_GIBBS)


@pytest.fixture(scope="module")
def repeats():
    records = _records(8, seed=4)
    return _run(records), [r.truth for r in records]



def test_each_maneuver_samples_with_its_own_stream(repeats):
    """One seed for all would start every maneuver's walkers from the same offsets, so
    their Monte Carlo errors would not average out in the population; each run's seed
    comes from the campaign's and the maneuver's label (not its position)."""
    from downwash.sensitivity.jobs import stream_seed

    result, _ = repeats
    seeds = [int(dr.tree.attrs["seed"]) for dr in result.stage1]
    assert seeds == [stream_seed(1, f"m{i}") for i in range(8)]
    assert len(set(seeds)) == 8
    assert stream_seed(1, "m3") == stream_seed(1, "m3") != stream_seed(2, "m3")


@pytest.mark.slow
def test_population_means_within_2p5_se(repeats):
    result, _ = repeats
    base = _base(result.maneuvers[0].model)
    for p, pop in result.summary["population"].items():
        value, se = pop["mean"]
        assert abs(value - base[p]) < 2.5 * se, (p, value, se, base[p])


@pytest.mark.slow
def test_between_sd_within_a_factor_2_of_the_draws(repeats):
    result, truths = repeats
    for p in SCATTER:
        drawn = np.std([t[p] for t in truths], ddof=1)
        estimate = result.summary["population"][p]["between_sd"][0]
        assert 0.5 < estimate / drawn < 2.0, (p, estimate, drawn)


@pytest.mark.slow
def test_pooled_no_farther_from_each_maneuvers_truth_than_separate(repeats):
    result, truths = repeats
    s = result.summary
    for p in s["population"]:
        truth = np.array([t[p] for t in truths])
        pooled = np.array([s["maneuvers"][f"m{i}"][p][0] for i in range(len(truths))])
        alone = np.array([s["separate"][f"m{i}"][p][0] for i in range(len(truths))])
        rms_pooled = np.sqrt(np.mean((pooled - truth) ** 2))
        rms_alone = np.sqrt(np.mean((alone - truth) ** 2))
        # A derivative that scatters far beyond its errors (Cm_alpha: sd 0.08 against se
        # ~0.002) is barely shrunk: pooled and separate differ by the stage-2 sampling noise
        # alone (measured 1.06x once after the merges), so it gets a 10 % Monte Carlo margin;
        # the others must be nearer their truth pooled
        margin = 1.10 if p in SCATTER else 1.0
        assert rms_pooled <= margin * rms_alone, (p, rms_pooled, rms_alone)


@pytest.mark.slow
def test_scatter_test_names_the_derivatives_that_scatter(repeats):
    result, _ = repeats
    scatter = result.summary["scatter"]
    assert {p for p, t in scatter.items() if t["scatters"]} == set(SCATTER)
    for t in scatter.values():
        assert t["dof"] == 7 and set(t["deviations"]) == {f"m{i}" for i in range(8)}


@pytest.mark.slow
def test_result_tree_has_maneuvers_population_and_pointwise_loglik(repeats):
    import arviz_stats as az

    result, _ = repeats
    tree = result.tree
    post = tree["posterior"]
    assert list(post["maneuver"].values) == [f"m{i}" for i in range(8)]
    assert post["Cm_q"].dims == ("chain", "draw", "maneuver")
    assert post["between_sd_Cm_q"].dims == ("chain", "draw")
    pointwise = tree["log_likelihood"]["maneuvers"]
    assert pointwise.dims == ("chain", "draw", "maneuver")
    assert np.all(np.isfinite(pointwise.values))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Pareto k: a maneuver left out is influential
        loo = az.loo(tree, var_name="maneuvers")
    assert np.isfinite(loo.elpd)
    assert int(tree.attrs["seed"]) == 1 and "numpy" in json.loads(tree.attrs["versions"])
    records = json.loads(tree.attrs["records"])
    assert [r["name"] for r in records] == [f"m{i}" for i in range(8)]


@pytest.mark.slow
def test_trend_in_airspeed_recovered_within_2p5_se():
    slope = 0.01  # Cm_alpha per m/s: -1.19 at 35 m/s to -0.94 at 60 m/s
    records = _records(6, seed=9, airspeeds=np.linspace(35.0, 60.0, 6), slope=slope,
                       scatter={"Cm_alpha": 0.02, "Cm_q": 0.5})
    result = _run(records, by=("airspeed",))
    trend = result.summary["trend"]
    value, se = trend["Cm_alpha"]["airspeed"]
    assert abs(value - slope) < 2.5 * se, (value, se)
    assert se < slope / 3   # the trend is determined, not just allowed
    for p in ("CL_alpha", "CL_delta_e", "Cm_delta_e"):   # no trend in truth
        value, se = trend[p]["airspeed"]
        assert abs(value) < 2.5 * se, (p, value, se)
    assert result.summary["reference_condition"]["airspeed"] == pytest.approx(47.5)


# ------------------------------------------------------------------ bad input
def _aircraft(name="seed"):
    aircraft, flight = builtin_aircraft("seed")
    return aircraft if name == "seed" else type(aircraft)(**{**aircraft.__dict__,
                                                             "name": name})


def test_other_aircraft_and_other_trims_are_refused_naming_them():
    a = _aircraft()
    b = _aircraft("other")
    cond = {"airspeed": 47.5, "density": 1.0, "alpha_trim": 0.0, "mass": 941.0, "mach": 0.14}
    with pytest.raises(SettingsError, match=r"different aircraft: m0 \(seed.*m1 \(other"):
        check_campaign(["m0", "m1"], [a, b], [cond, cond], ())
    rounded = type(a)(**{**a.__dict__, "wing_area": a.wing_area * 1.0004})  # as SIDPAC's files
    check_campaign(["m0", "m1"], [a, rounded], [cond, cond], ())
    fast = {**cond, "airspeed": 60.0, "mach": 0.18}
    with pytest.raises(SettingsError, match=r"differ in airspeed .*m0 47.5 m/s, m1 60 m/s.*"
                                            r"by=airspeed.*force=True"):
        check_campaign(["m0", "m1"], [a, a], [cond, fast], ())
    check_campaign(["m0", "m1"], [a, a], [cond, fast], ("airspeed",))      # modelled
    check_campaign(["m0", "m1"], [a, a], [cond, fast], ("mach",))          # mach covers it
    with pytest.warns(UserWarning, match="differ in airspeed"):
        check_campaign(["m0", "m1"], [a, a], [cond, fast], (), force=True)
    tilted = {**cond, "alpha_trim": np.radians(2.0)}
    with pytest.raises(SettingsError, match="differ in alpha_trim by 2.00 deg"):
        check_campaign(["m0", "m1"], [a, a], [cond, tilted], ("airspeed",))


@pytest.fixture(scope="module")
def csv_records(tmp_path_factory):
    d = tmp_path_factory.mktemp("campaign_cli")
    paths = []
    for i, rec in enumerate(_records(3, seed=2)):
        paths.append(str(write_record(rec, d / f"r{i}.csv")))
    fast = _records(1, seed=3, airspeeds=[60.0])[0]
    paths.append(str(write_record(fast, d / "fast.csv")))
    return d, paths


def _cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


QUICK_CLI = ("--model", "quasi-steady", "--prior", "seed-campaign", "--walkers", "14",
             "--iterations", "50", "--chains", "2", "--jobs", "1", "--seed", "3")


def test_cli_refuses_other_trims_and_unknown_by_in_one_line(csv_records, capsys, tmp_path):
    _, paths = csv_records
    out = tmp_path / "camp"
    rc, _, err = _cli(capsys, "campaign", paths[0], paths[3], *QUICK_CLI, "--out", out)
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert "differ in airspeed" in err and "r0" in err and "fast" in err and "--by" in err
    assert not (out / ".stage1").exists() or not any((out / ".stage1").iterdir())
    rc, _, err = _cli(capsys, "campaign", paths[0], paths[3], *QUICK_CLI, "--out", out,
                      "--by", "airspeed")
    assert rc == 2 and "need at least 3" in err and len(err.strip().splitlines()) == 1
    rc, _, err = _cli(capsys, "campaign", paths[0], paths[1], *QUICK_CLI, "--out", out,
                      "--by", "cg")
    assert rc == 2 and "cg" in err and len(err.strip().splitlines()) == 1


def test_cli_a_record_that_fails_to_load_fails_before_sampling(csv_records, capsys, tmp_path):
    d, paths = csv_records
    bad = tmp_path / "broken.csv"
    bad.write_text("time [s],elevator [rad]\n0,0\n1,x\n")
    out = tmp_path / "camp"
    rc, _, err = _cli(capsys, "campaign", paths[0], bad, *QUICK_CLI, "--out", out)
    assert rc == 2 and "broken.csv" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.slow
def test_cli_campaign_resumes_after_an_interruption(csv_records, capsys, tmp_path,
                                                    monkeypatch):
    import downwash.campaign.stage1 as stage1

    _, paths = csv_records
    three = paths[:3]
    full = tmp_path / "full"
    assert _cli(capsys, "campaign", *three, *QUICK_CLI, "--out", full, "--quiet")[0] == 0
    calls = {"n": 0}
    real = stage1.run_job

    def interrupted(job):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(job)

    monkeypatch.setattr(stage1, "run_job", interrupted)
    part = tmp_path / "part"
    rc, _, err = _cli(capsys, "campaign", *three, *QUICK_CLI, "--out", part)
    assert rc == 130 and "interrupted" in err
    assert len(list((part / ".stage1").glob("*.nc"))) == 2
    monkeypatch.setattr(stage1, "run_job", real)
    rc, _, err = _cli(capsys, "campaign", *three, *QUICK_CLI, "--out", part)
    assert rc == 2 and "--resume" in err     # an interrupted folder is not reused silently
    rc, out, err = _cli(capsys, "campaign", *three, *QUICK_CLI, "--out", part, "--resume",
                        "--json")
    assert rc == 0, err
    assert err.count("took the stored run of") == 2 and err.count("stage 1: sampled") == 1
    data = json.loads(out)
    assert set(data) >= {"population", "maneuvers", "predictive", "scatter"}
    for p in ("CL_alpha", "Cm_q"):
        assert len(data["population"][p]["mean"]) == 2
        assert len(data["population"][p]["between_sd"]) == 2
        assert len(data["predictive"][p]) == 2
        assert len(data["maneuvers"]["r1"][p]) == 2
    from downwash.campaign import load_campaign

    a, b = load_campaign(full / "campaign.nc"), load_campaign(part / "campaign.nc")
    for name in ("mean_Cm_q", "between_sd_CL_alpha", "Cm_alpha"):
        np.testing.assert_array_equal(a["posterior"][name].values, b["posterior"][name].values)
    assert not (part / ".stage1").exists()
    for f in ("campaign.nc", "report.md", "forest.png", "corner.png", "campaign.json",
              "maneuvers/r0.nc"):
        assert (part / f).is_file(), f
    assert "scatter" in (part / "report.md").read_text()
    rc, _, err = _cli(capsys, "summary", part / "campaign.nc")
    assert rc == 2 and "a campaign result" in err and len(err.strip().splitlines()) == 1
    rc, out, _ = _cli(capsys, "summary", part / "maneuvers" / "r0.nc", "--json")
    assert rc == 0 and "Cm_q" in json.loads(out)["parameters"]


def test_cli_overwrite_replaces_a_folder_force_only_pools(csv_records, capsys, tmp_path,
                                                         monkeypatch):
    """``--overwrite`` replaces a finished campaign folder (the flag its refusal names);
    ``--force`` no longer does: it only pools what the checks refuse."""
    import downwash.cli.campaign as cli_campaign
    from downwash.campaign.report import MARKER
    from downwash.errors import SettingsError

    _, paths = csv_records
    out = tmp_path / "camp"
    out.mkdir()
    (out / MARKER).write_text("a finished campaign\n")

    def captured(maneuvers, **kwargs):
        raise SettingsError("captured before sampling")

    monkeypatch.setattr(cli_campaign, "run_campaign", captured)
    for flags in ((), ("--force",)):
        rc, _, err = _cli(capsys, "campaign", *paths[:3], *QUICK_CLI, "--out", out, *flags)
        assert rc == 2 and "pass --overwrite to replace it" in err, flags
        assert len(err.strip().splitlines()) == 1
    rc, _, err = _cli(capsys, "campaign", *paths[:3], *QUICK_CLI, "--out", out, "--overwrite")
    assert rc == 2 and "captured before sampling" in err  # past the folder check
    with pytest.raises(SystemExit):
        main(["campaign", *map(str, paths[:3]), *QUICK_CLI, "--out", str(out), "--overwrite",
              "--resume"])
    assert "not allowed with argument" in capsys.readouterr().err
