r"""What a calm JSBSim record holds that the two-state model lacks, and what the noise adds.

Issue 23's calm records (``jsbsim_records.py``: the 172P and the 310, a
3-2-1-1, the negated 3-2-1-1 and a doublet, the elevator held between
samples) are flown again without sensor noise and without channel skews, so
that whatever the package's fit misses is structure, not noise or the data
system. Each is fitted (white noise, the records' own band) with

* ``quasi-steady+time-delay``: the model ``sample`` is measured with, the
  hold's half sample left to the delay;
* ``quasi-steady`` with the delay fixed at 11.25 ms (the 10 ms hold and
  half of JSBSim's 2.5 ms step: its state moves one step after the command);
* ``longitudinal+time-delay``: airspeed and pitch attitude as states;

each as recorded and conditioned for the dynamic pressure
(``--dynamic-pressure auto``'s conditioning). Then the noise's share: the
same noise-free flights with ``--seeds`` draws of the records' sensor noise
(:data:`jsbsim_records.NOISE`), fitted by ``quasi-steady+time-delay`` under
the per-band noise model: the estimates' mean miss and spread against the
mean standard error the fit reports. A spread at or under the reported
error with a mean miss of several errors says the intervals are honest for
the noise and the miss is structure.

Run: ``python benchmarks/jsbsim_structure.py WORKDIR [--seeds 20] [--out FILE]``
(needs ``jsbsim``; about 1.5 min, the six flights kept in ``WORKDIR`` for the
next run). Writes ``results/jsbsim_structure.json``.
"""

from __future__ import annotations

import argparse
import contextlib
import platform
import time as clock
from pathlib import Path

import numpy as np

from downwash.estimation import fit
from downwash.estimation.dynamic_pressure import pressure_conditioned
from downwash.models import build_model
from downwash.records import Record, read_record, write_record
from downwash.spectra import record_spectrum

HERE = Path(__file__).parent
PARAMS = ("Cm_alpha", "Cm_q", "Cm_delta_e", "CL_alpha")
INPUTS = (("3211", 1.0), ("3211", -1.0), ("doublet", 1.0))
STEP_DELAY = 0.01125  # [s] the hold's half sample and half a 400 Hz step
FITS = (("quasi-steady+time-delay", 0.0), ("quasi-steady", STEP_DELAY),
        ("longitudinal+time-delay", 0.0))


@contextlib.contextmanager
def _noise_free(jr):
    """The records' generator with its sensor noise switched off."""
    kept = dict(jr.NOISE)
    jr.NOISE.update({k: 0.0 for k in jr.NOISE})
    try:
        yield
    finally:
        jr.NOISE.update(kept)


def flight(jr, work: Path, aircraft: str, maneuver: str, sign: float) -> Record:
    """The calm case flown noise-free (seed 17, no skews), kept in ``work``."""
    case = jr.Case(aircraft, maneuver, "none", 17, sign, ())
    path = work / f"{case.name}-noise-free.csv"
    if not path.exists():
        with _noise_free(jr):
            record, _ = jr.make_record(case)
        write_record(record, path, force=True)
    return read_record(path)


def _spectra(record: Record, model, conditioned: bool) -> list:
    spectra = [record_spectrum(record)]
    if conditioned:
        _, spectra, _ = pressure_conditioned([record], spectra, model)
    return spectra


def structure_row(jr, record: Record, name: str, delay: float, conditioned: bool) -> dict:
    """One noise-free fit: the misses in percent of the truth, the delay found."""
    shifted = jr.delay_input(record, delay) if delay else record
    model = build_model(name, record.aircraft, record.flight)
    result = fit(_spectra(shifted, model, conditioned), model, noise_model="white")
    table = result.estimate_table()
    truth = record.truth
    return {"model": name, "fixed_delay_s": delay, "conditioned": conditioned,
            "miss_percent": {p: 100 * (table[p][0] - truth[p]) / abs(truth[p]) for p in PARAMS},
            "time_delay_s": table["time_delay"][0] if "time_delay" in table else None}


def noise_share(jr, record: Record, seeds: int, conditioned: bool) -> dict:
    """Draws of the records' sensor noise on a noise-free flight: miss, spread, reported se."""
    model = build_model("quasi-steady+time-delay", record.aircraft, record.flight)
    est, se = [], []
    for s in range(seeds):
        rng = np.random.default_rng(5000 + s)
        channels = {k: v + (jr.NOISE[k] * rng.standard_normal(v.size) if k in jr.NOISE else 0.0)
                    for k, v in record.channels.items()}
        noisy = record.replace(channels=channels)
        table = fit(_spectra(noisy, model, conditioned), model,
                    noise_model="bands").estimate_table()
        est.append([table[p][0] for p in PARAMS])
        se.append([table[p][1] for p in PARAMS])
    est, se = np.array(est), np.array(se)
    truth = np.array([record.truth[p] for p in PARAMS])
    out = {}
    for j, p in enumerate(PARAMS):
        spread, mean_se = float(np.std(est[:, j], ddof=1)), float(np.mean(se[:, j]))
        out[p] = {"mean_miss_percent": float(100 * (est[:, j].mean() - truth[j]) / abs(truth[j])),
                  "spread_percent": float(100 * spread / abs(truth[j])),
                  "mean_se_percent": float(100 * mean_se / abs(truth[j])),
                  "spread_over_se": spread / mean_se,
                  "rms_z": float(np.sqrt(np.mean(((est[:, j] - truth[j]) / se[:, j]) ** 2)))}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("work", type=Path, help="folder for the noise-free flights (kept)")
    ap.add_argument("--aircraft", nargs="+", default=["c172p", "c310"])
    ap.add_argument("--seeds", type=int, default=20, help="noise draws per flight (172P)")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "jsbsim_structure.json")
    args = ap.parse_args(argv)
    import jsbsim_records as jr  # beside this script (benchmarks/ is its sys.path[0])
    from bench_common import write_report

    args.work.mkdir(parents=True, exist_ok=True)
    started = clock.perf_counter()
    report = {"date": clock.strftime("%Y-%m-%d %H:%M UTC", clock.gmtime()),
              "machine": platform.platform(), "structure": {}, "noise_share": {}}
    for aircraft in args.aircraft:
        for maneuver, sign in INPUTS:
            record = flight(jr, args.work, aircraft, maneuver, sign)
            rows = [structure_row(jr, record, name, delay, cond)
                    for name, delay in FITS for cond in (False, True)]
            report["structure"][record.name] = rows
            for row in rows:
                misses = " ".join(f"{p} {v:+.1f}%" for p, v in row["miss_percent"].items())
                how = (f"delay {1000 * row['time_delay_s']:.1f} ms" if row["time_delay_s"]
                       is not None else f"delay fixed {1000 * row['fixed_delay_s']:.2f} ms")
                print(f"{record.name:24s} {row['model']:24s} "
                      f"{'conditioned' if row['conditioned'] else 'as flown   '} {misses}  {how}",
                      flush=True)
            if aircraft == "c172p" and args.seeds > 1:
                for cond in (False, True):
                    share = noise_share(jr, record, args.seeds, cond)
                    report["noise_share"][f"{record.name} conditioned={cond}"] = share
                    print(f"  {args.seeds} noise draws, {'conditioned' if cond else 'as flown'}: "
                          + "; ".join(f"{p} miss {v['mean_miss_percent']:+.1f}% spread "
                                      f"{v['spread_percent']:.1f}% se {v['mean_se_percent']:.1f}%"
                                      for p, v in share.items()), flush=True)
    write_report(report, args.out, started)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
