"""Campaign calibration: coverage of the population mean over simulated campaigns.

Usage::

    python benchmarks/campaign_calibration.py [--campaigns 20] [--maneuvers 8] [--jobs 2]

Each campaign is ``--maneuvers`` seed-aircraft maneuvers whose Cm_alpha and
Cm_q are drawn about the seed values (sd 0.08 and 1.5; the other derivatives
the same for all; :mod:`campaign_common`), a new draw and new noise per
campaign, sampled with quick stage-1 settings. Counted per derivative: the
campaigns whose central 50 % and 90 % posterior intervals of the population
mean hold the generating mean, against the 99 % binomial band of the nominal
rate; the population mean's error in its posterior sd (RMS, should be about
1); for Cm_alpha and Cm_q the ratio of the between-maneuver sd estimate to the
drawn values' sd; beside them the error of the exact product of the
maneuvers' Gaussian approximations with the true between-maneuver sds (what
stage 2 gives for Gaussian maneuver posteriors) and each maneuver's own error
in its own sd. Writes ``benchmarks/results/campaign_calibration.json``
(``--out``).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from campaign_common import ROOT, SCATTER, campaign_records, maneuvers, sampler_settings
from scipy import stats


def one_campaign(k: int, n: int) -> dict:
    from downwash.campaign import run_campaign

    records, base = campaign_records(n, seed=1000 + k)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = run_campaign(maneuvers(records), sampler=sampler_settings(seed=k))
    out = {"campaign": k, "wall_s": time.perf_counter() - t0, "converged": res.run.converged,
           "least_importance_ess": float(np.min(res.run.importance_ess)), "parameters": {}}
    for i, p in enumerate(res.population.pooled):
        mean = res.run.beta[:, :, i, 0].ravel()
        row = {"truth": base[p], "mean": float(mean.mean()), "sd": float(mean.std(ddof=1))}
        for level in (0.5, 0.9):
            lo, hi = np.quantile(mean, [(1 - level) / 2, (1 + level) / 2])
            row[f"in_{int(100 * level)}"] = bool(lo <= base[p] <= hi)
        if p in SCATTER:
            drawn = np.std([r.truth[p] for r in records], ddof=1)
            row["between_sd_ratio"] = float(res.run.sd[:, :, i].mean() / drawn)
        out["parameters"][p] = row
    _reference(out, res, records, base)
    return out


def _reference(out: dict, res, records, base: dict) -> None:
    """What stage 2 is checked against, per pooled derivative, in the run's entry.

    ``gaussian_z``: the population mean's error in sd of the exact product of the
    maneuvers' Gaussian approximations (their stage-1 draws' mean and covariance)
    with the true between-maneuver sds, the answer stage 2 would give for
    Gaussian maneuver posteriors: where both miss alike, the miss is the data's
    (or chance), not stage 2's. ``stage1_rms_z``: each maneuver's own posterior
    mean's error in its own sd (RMS over the maneuvers).
    """
    pooled = list(res.population.pooled)
    t = np.diag([SCATTER.get(p, 0.0) ** 2 for p in pooled])
    info, h, own = np.zeros((len(pooled),) * 2), np.zeros(len(pooled)), []
    for dr, rec in zip(res.stage1, records, strict=True):
        mean, cov = dr.pooled.mean(axis=0), np.atleast_2d(np.cov(dr.pooled.T))
        w = np.linalg.inv(cov + t)
        info += w
        h += w @ mean
        own.append([(mean[i] - rec.truth[p]) / np.sqrt(cov[i, i]) for i, p in enumerate(pooled)])
    cov = np.linalg.inv(info)
    mu = cov @ h
    own = np.sqrt(np.mean(np.square(own), axis=0))
    for i, p in enumerate(pooled):
        out["parameters"][p]["gaussian_z"] = float((mu[i] - base[p]) / np.sqrt(cov[i, i]))
        out["parameters"][p]["stage1_rms_z"] = float(own[i])


def band(n: int, level: float) -> list[int]:
    """The 99 % binomial band of the count of ``n`` intervals holding the truth."""
    return [int(stats.binom.ppf(0.005, n, level)), int(stats.binom.ppf(0.995, n, level))]


def summary(runs: list[dict]) -> dict:
    n = len(runs)
    out = {}
    for p in runs[0]["parameters"]:
        rows = [r["parameters"][p] for r in runs]
        z = [(r["mean"] - r["truth"]) / r["sd"] for r in rows]
        entry = {"rms_error_in_sd": float(np.sqrt(np.mean(np.square(z)))),
                 "gaussian_rms_error_in_sd": float(np.sqrt(np.mean(np.square(
                     [r["gaussian_z"] for r in rows])))),
                 "stage1_rms_z": float(np.sqrt(np.mean(np.square(
                     [r["stage1_rms_z"] for r in rows]))))}
        for level in (50, 90):
            count = sum(r[f"in_{level}"] for r in rows)
            lo, hi = band(n, level / 100)
            entry[f"in_{level}"] = count
            entry[f"band_{level}"] = [lo, hi]
            entry[f"inside_band_{level}"] = lo <= count <= hi
        if "between_sd_ratio" in rows[0]:
            ratios = [r["between_sd_ratio"] for r in rows]
            entry["between_sd_ratio_median"] = float(np.median(ratios))
            entry["between_sd_ratio_within_2"] = sum(0.5 < x < 2 for x in ratios)
        out[p] = entry
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaigns", type=int, default=20)
    ap.add_argument("--maneuvers", type=int, default=8)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", type=Path,
                    default=ROOT / "benchmarks" / "results" / "campaign_calibration.json")
    args = ap.parse_args()
    from bench_common import environment, load_average

    started, load0, t0 = (time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
                          load_average(), time.perf_counter())
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            runs = list(pool.map(one_campaign, range(args.campaigns),
                                 [args.maneuvers] * args.campaigns))
    else:
        runs = [one_campaign(k, args.maneuvers) for k in range(args.campaigns)]
    out = {"benchmark": "campaign_calibration", "date": started, "machine": platform.node(),
           "load_at_start": load0, "load_at_end": load_average(),
           "wall_s": time.perf_counter() - t0, "environment": environment(),
           "campaigns": args.campaigns, "maneuvers": args.maneuvers,
           "stage1_settings": "16 walkers, tau_factor 25", "summary": summary(runs),
           "runs": runs}
    path = args.out
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out["summary"], indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
