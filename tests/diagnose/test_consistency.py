"""Consistency across maneuvers (``diagnose_each``, ``downwash diagnose A B --each``).

The arithmetic is checked against hand computation. On repeats simulated from
one truth (seed aircraft, 3211 input, realistic white sensor noise, different
seeds) the differences ``d`` are standard normal when the standard errors are
honest, so a pair of repeats is called inconsistent (some ``|d| > 2.5`` among
the six base derivatives) by chance at a rate of at most
``1 - (1 - 0.0124)^6 = 7.2 %``; measured over 200 simulated pairs: 13 (6.5 %),
1.5 % of single derivatives, sd(d) = 1.02. The tests below use fixed seeds,
so they do not fail at random. Two records simulated from different truths
(a Cm_alpha 10 % apart, a CG shift) are flagged.
"""

import json
import math

import numpy as np
import pytest

from downwash.aircraft import SEED_TRUTH, builtin_aircraft
from downwash.cli import main
from downwash.diagnose import diagnose_each, write_consistency_folder
from downwash.diagnose.consistency import BASE_UNITS, scatter_statistics, unit_of
from downwash.errors import OutputExistsError, SettingsError
from downwash.models import BASE_DIMENSIONAL, BASE_NONDIMENSIONAL, build_model
from downwash.records import write_record
from downwash.simulation import simulate

AC, FC = builtin_aircraft("seed")


def _record(seed, truth=None, model="quasi-steady"):
    return simulate(build_model(model, AC, FC), {**SEED_TRUTH, **(truth or {})},
                    input="3211", seed=seed, duration=20.0, noise="realistic")


# ----------------------------------------------------------------- arithmetic
def test_scatter_statistics_match_hand_computation():
    s = scatter_statistics([1.0, 2.0, 4.0], [0.5, 1.0, 2.0])
    # weights 4, 1, 1/4: mean 7 / 5.25 = 4/3
    assert s["weighted_mean"] == pytest.approx(4 / 3)
    assert s["weighted_mean_se"] == pytest.approx(1 / math.sqrt(5.25))
    # 4 (1/3)^2 + (2/3)^2 + (8/3)^2 / 4 = 8/3
    assert s["chi2"] == pytest.approx(8 / 3)
    assert s["dof"] == 2
    assert s["p_value"] == pytest.approx(math.exp(-4 / 3))  # chi-square(2) tail e^(-x/2)
    expected = {(0, 1): -1 / math.sqrt(1.25), (0, 2): -3 / math.sqrt(4.25),
                (1, 2): -2 / math.sqrt(5.0)}
    assert [(i, j) for i, j, _ in s["pairs"]] == list(expected)
    for i, j, d in s["pairs"]:
        assert d == pytest.approx(expected[i, j])
    assert s["max_abs_difference_se"] == pytest.approx(3 / math.sqrt(4.25))


def test_two_estimates_chi2_is_the_squared_difference():
    s = scatter_statistics([-1.02, -1.10], [0.03, 0.04])
    (i, j, d), = s["pairs"]
    assert (i, j) == (0, 1) and d == pytest.approx(0.08 / 0.05)
    assert s["chi2"] == pytest.approx(d * d)
    assert s["dof"] == 1 and s["p_value"] == pytest.approx(math.erfc(abs(d) / math.sqrt(2)))


@pytest.mark.parametrize("values, errors", [([1.0], [0.1]), ([1.0, 2.0], [0.1, 0.0]),
                                            ([1.0, np.nan], [0.1, 0.1]),
                                            ([1.0, 2.0], [0.1])])
def test_scatter_statistics_refuse_what_they_cannot_judge(values, errors):
    with pytest.raises(SettingsError):
        scatter_statistics(values, errors)


def test_units_of_base_derivatives_and_effect_parameters():
    assert all(BASE_UNITS[n] == "1/rad" for n in BASE_NONDIMENSIONAL)
    assert [BASE_UNITS[n] for n in BASE_DIMENSIONAL] == ["1/s", "-", "1/s", "1/s^2", "1/s",
                                                         "1/s^2"]
    assert unit_of("vane_offset") == "m" and unit_of("time_delay") == "s"
    assert unit_of("drift_q") == "rad/s^2" and unit_of("no_such_thing") == ""


# ----------------------------------------------------------------- simulated
def test_repeats_of_one_truth_agree():
    res = diagnose_each([_record(11), _record(12)], "quasi-steady")
    data = res.to_json()
    assert res.agree and data["agree_within_2p5_se"] is True
    assert [e["effects"] for e in data["each"]] == [[], []]  # clean records gain nothing
    assert list(data["consistency"]) == list(BASE_NONDIMENSIONAL)
    for name, c in data["consistency"].items():
        assert c["unit"] == "1/rad" and c["dof"] == 1
        assert c["max_abs_difference_se"] < 2.5 and c["p_value"] > 0.01, (name, c)
        # the errors compared are the final answer's
        assert c["standard_errors"] == [e["estimates"][name][1] for e in data["each"]]
        assert abs(c["weighted_mean"] - SEED_TRUTH[name]) < 3 * c["weighted_mean_se"]
    assert data["worst"]["derivative"] in BASE_NONDIMENSIONAL


def test_scatter_of_repeats_follows_the_stated_errors():
    """Over 20 pairs (120 differences) mean d^2 is near 1: the stated errors are honest."""
    d2, disagree = [], 0
    for k in range(20):
        data = diagnose_each([_record(500 + 2 * k), _record(501 + 2 * k)],
                             "quasi-steady").to_json()
        d2 += [c["chi2"] for c in data["consistency"].values()]
        disagree += not data["agree_within_2p5_se"]
    assert 0.6 < np.mean(d2) < 1.5  # these seeds: 1.02
    assert disagree <= 4  # binomial(20, 0.072): P(>= 5) = 1.5 %; these seeds: 1


def test_three_repeats_have_all_pairs_and_two_dof():
    data = diagnose_each([_record(21), _record(22), _record(23)], "quasi-steady",
                         max_steps=0).to_json()
    for c in data["consistency"].values():
        assert c["dof"] == 2 and [p[:2] for p in c["pairs"]] == [[0, 1], [0, 2], [1, 2]]


def test_different_truths_are_flagged():
    shifted = {"Cm_alpha": 0.9 * SEED_TRUTH["Cm_alpha"]}  # the CG 10 % of the margin aft
    res = diagnose_each([_record(11), _record(12, shifted)], "quasi-steady")
    data = res.to_json()
    assert not res.agree
    cm = data["consistency"]["Cm_alpha"]
    assert cm["max_abs_difference_se"] > 10 and cm["p_value"] < 1e-6
    assert data["worst"]["derivative"] == "Cm_alpha"


def test_dimensional_runs_compare_the_dimensional_base_and_shared_effects():
    truth = {"time_delay": 0.08}
    recs = [_record(s, truth, "quasi-steady+time-delay") for s in (3, 4)]
    data = diagnose_each(recs, "quasi-steady-dimensional").to_json()
    assert list(data["consistency"]) == list(BASE_DIMENSIONAL)
    assert data["consistency"]["M_alpha"]["unit"] == "1/s^2"
    assert all(e["effects"] == ["time-delay"] for e in data["each"])
    tau = data["shared_effect_parameters"]["time_delay"]
    assert tau["unit"] == "s" and tau["max_abs_difference_se"] < 2.5
    assert abs(tau["weighted_mean"] - 0.08) < 3 * tau["weighted_mean_se"]


def test_fixed_derivatives_are_listed_without_statistics():
    data = diagnose_each([_record(11), _record(12)], "quasi-steady", fixed={"CL_q": 5.0},
                         max_steps=0).to_json()
    assert "chi2" not in data["consistency"]["CL_q"]
    assert data["consistency"]["CL_q"]["note"] == "held fixed in every run"
    assert "chi2" in data["consistency"]["Cm_q"]


def test_one_record_is_refused():
    with pytest.raises(SettingsError, match="at least two"):
        diagnose_each([_record(11)], "quasi-steady")


def test_report_folder(tmp_path):
    res = diagnose_each([_record(11), _record(12)], "quasi-steady", max_steps=0)
    out = tmp_path / "each"
    files = write_consistency_folder(res, out)
    assert all(f.is_file() for f in files)
    assert json.loads((out / "consistency.json").read_text()) == json.loads(
        json.dumps(res.data))
    md = (out / "consistency.md").read_text()
    assert "| Cm_alpha | 1/rad |" in md and "agree within 2.5" in md
    subs = sorted(p.name for p in out.iterdir() if p.is_dir())
    assert len(subs) == 2 and all((out / s / "diagnose.json").is_file() for s in subs)
    assert f"({subs[0]}/report.md)" in md
    with pytest.raises(OutputExistsError):
        write_consistency_folder(res, out)


# ------------------------------------------------------------------ command
@pytest.fixture
def two_csv(tmp_path):
    paths = []
    for seed in (11, 12):
        path = tmp_path / f"rec{seed}.csv"
        write_record(_record(seed), path)
        paths.append(str(path))
    return paths


def test_cli_each_json_text_and_folder(two_csv, tmp_path, capsys):
    base = ["diagnose", *two_csv, "--model", "quasi-steady", "--each", "--max-effects", "1"]
    assert main([*base, "--json"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""  # quiet under --json
    data = json.loads(captured.out)
    assert {"each", "consistency", "agree_within_2p5_se", "shared_effect_parameters",
            "worst", "settings", "tests"} <= set(data)
    assert [e["record"] for e in data["each"]] == two_csv
    assert set(data["each"][0]) >= {"record", "final_model", "effects", "estimates",
                                    "effect_parameters", "units"}
    assert set(data["consistency"]["Cm_alpha"]) >= {"weighted_mean", "chi2", "dof",
                                                    "p_value", "max_abs_difference_se",
                                                    "pairs"}
    assert data["agree_within_2p5_se"] is True
    assert main([*base, "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "Cm_alpha" in text and "1/rad" in text and "agree within 2.5" in text
    out = tmp_path / "each"
    assert main([*base, "--quiet", "--out", str(out)]) == 0
    assert (out / "consistency.json").is_file() and (out / "consistency.md").is_file()
    capsys.readouterr()
    assert main([*base, "--quiet", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err


def test_cli_each_one_line_errors(two_csv, tmp_path, capsys):
    cases = [
        (["diagnose", two_csv[0], "--model", "quasi-steady", "--each"], "at least two"),
        (["diagnose", *two_csv, "--model", "quasi-steady", "--each", "--validate",
          two_csv[0]], "--validate"),
        (["diagnose", *two_csv, "--model", "quasi-steady", "--each", "--posterior"],
         "--posterior"),
    ]
    other = tmp_path / "other"
    other.mkdir()
    (other / "keep.txt").write_text("not ours")
    cases.append((["diagnose", *two_csv, "--model", "quasi-steady", "--each", "--out",
                   str(other), "--overwrite"], "not a consistency folder"))
    for argv, words in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and words in err, err
    assert (other / "keep.txt").is_file()


def test_random_effects_by_hand():
    """DerSimonian-Laird on the three estimates above, in exact fractions."""
    from fractions import Fraction as F

    s = scatter_statistics([1.0, 2.0, 4.0], [0.5, 1.0, 2.0])
    w = [F(4), F(1), F(1, 4)]
    tau2 = (F(8, 3) - 2) / (sum(w) - sum(x * x for x in w) / sum(w))  # = 1/3
    assert tau2 == F(1, 3)
    w_re = [1 / (1 / wi + tau2) for wi in w]
    mean = sum(wi * x for wi, x in zip(w_re, (1, 2, 4), strict=True)) / sum(w_re)
    assert s["between_maneuver_sd"] == pytest.approx(math.sqrt(1 / 3))
    assert s["random_effects_mean"] == pytest.approx(float(mean))
    assert s["random_effects_se"] == pytest.approx(1 / math.sqrt(float(sum(w_re))))
    assert s["birge_ratio"] == pytest.approx(math.sqrt(4 / 3))
    agree = scatter_statistics([1.0, 1.01], [0.1, 0.1])  # less scatter than the errors say
    assert agree["between_maneuver_sd"] == 0.0
    assert agree["random_effects_se"] == pytest.approx(agree["weighted_mean_se"])


def test_random_effects_recover_a_known_between_maneuver_scatter():
    """60 'maneuvers' whose true values scatter with sd 0.3 about 2, each measured with its
    own error: tau comes back near 0.3 and the pooled interval holds the centre."""
    rng = np.random.default_rng(11)
    hits, taus = 0, []
    for _ in range(200):
        errors = rng.uniform(0.1, 0.4, 60)
        values = 2.0 + rng.normal(0, 0.3, 60) + rng.normal(0, errors)
        s = scatter_statistics(values, errors)
        taus.append(s["between_maneuver_sd"])
        hits += abs(s["random_effects_mean"] - 2.0) < 1.96 * s["random_effects_se"]
    assert np.mean(taus) == pytest.approx(0.3, rel=0.1)
    assert 180 <= hits <= 199  # 95 % intervals: binomial(200, 0.95) 99 % band ~ [183, 197]
