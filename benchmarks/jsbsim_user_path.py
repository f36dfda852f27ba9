"""Issue 23's records the way the report tells a user to run them: diagnose, then its next step.

For each record of ``DIR`` (written by ``jsbsim_records.py DIR --nuisances``):
``downwash diagnose RECORD --model quasi-steady --out DIR/user-path/NAME``,
re-run once with the ``--band`` its report's band note gives where the report
says to, then the command its report gives under "Next step" (``downwash sample
RECORD --model FINAL [--outputs ...] --prior DIR/.../final-prior.toml``, the CLI's defaults:
noise model and robust adjustment ``auto``, the data system's nuisances
marginalised), each a fresh process. Reports, per record, the final model,
sample's noise model, adjustment and convergence, and for the Cm the
posterior's (mean - truth)/sd and whether its 50 % and 90 % intervals hold
the truth; then the totals. A sample run that stops unconverged (exit 3) is
read as it is, as the CLI says it may be.

Run: ``python benchmarks/jsbsim_user_path.py DIR [--only NAME ...]`` (about 6 min for
the sixteen records; resumes: records already in ``DIR/user-path/user_path.json``
are skipped). Writes ``DIR/user-path/user_path.json`` and
``results/jsbsim_user_path.json``.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from downwash.estimation.band_reach import TELLS_APART

HERE = Path(__file__).parent
CM = ("Cm_alpha", "Cm_q", "Cm_delta_e")
NEXT = re.compile(r"downwash sample .* --model (\S+)(?: --outputs (\S+))? --prior (\S+)")
BAND = re.compile(r"--band (\S+) (\S+) --model")
AGAIN = re.compile(r"--band (\S+) (\S+) " + re.escape(TELLS_APART))


def _cli(*words: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "downwash.cli", *words],
                          capture_output=True, text=True, check=False)


def user_path(csv: Path, out: Path) -> dict:
    """Diagnose, then the report's next step; the Cm posteriors against the truth."""
    import xarray as xr

    from downwash.records import read_record

    truth = read_record(csv).truth
    started = time.perf_counter()
    band: list[str] = []
    for _ in range(2):  # the report may send the user back with a wider band, once
        done = _cli("diagnose", str(csv), "--model", "quasi-steady", *band, "--out", str(out),
                    "--overwrite", "--quiet")
        report = out / "report.md"
        text = report.read_text(encoding="utf-8") if report.exists() else ""
        again = AGAIN.search(text) if "run diagnose again" in text and not band else None
        if again is None:
            break
        band = ["--band", again.group(1), again.group(2)]
    step = NEXT.search(text)
    if step is None:
        return {"error": f"diagnose exit {done.returncode}: {done.stderr.strip()[-300:]}"}
    model, outputs, prior = step.group(1), step.group(2), step.group(3)
    given = BAND.search(step.group(0))
    middle = time.perf_counter()
    done = _cli("sample", str(csv), *(["--band", *given.groups()] if given else []),
                "--model", model, *(["--outputs", outputs] if outputs else []), "--prior", prior,
                "--out", str(out / "final.nc"), "--overwrite", "--quiet", "--json")
    if done.returncode not in (0, 3) or not (out / "final.nc").exists():
        return {"model": model, "error": f"sample exit {done.returncode}: "
                f"{done.stderr.strip()[-300:]}"}
    tree = xr.open_datatree(out / "final.nc")
    row = {"model": model, "outputs": outputs, "band": band[1:], "diagnose_s": middle - started,
           "sample_s": time.perf_counter() - middle, "converged": done.returncode == 0,
           "noise_model": str(tree.attrs.get("noise_model")),
           "adjustment": str(tree.attrs.get("likelihood_adjustment"))}
    for p in CM:
        x = np.asarray(tree["posterior"][p]).ravel()
        q05, q25, q75, q95 = np.quantile(x, (0.05, 0.25, 0.75, 0.95))
        row[p] = {"mean": float(x.mean()), "sd": float(x.std(ddof=1)),
                  "z": float((x.mean() - truth[p]) / x.std(ddof=1)),
                  "inside50": bool(q25 <= truth[p] <= q75),
                  "inside90": bool(q05 <= truth[p] <= q95)}
    tree.close()
    return row


def totals(rows: dict) -> dict:
    """RMS z, within 2, and the 50 % and 90 % counts over the Cm, all and calm/turbulent."""
    out = {}
    for label, keep in (("all", lambda k: True), ("calm", lambda k: "-none-" in k),
                        ("turbulent", lambda k: "-none-" not in k)):
        cells = [r[p] for k, r in rows.items() if keep(k) and "error" not in r for p in CM]
        z = np.array([c["z"] for c in cells])
        out[label] = {"n": len(cells), "rms_z": float(np.sqrt(np.mean(z ** 2))) if z.size else None,
                      "within_2": int(np.sum(np.abs(z) < 2)),
                      "inside50": sum(c["inside50"] for c in cells),
                      "inside90": sum(c["inside90"] for c in cells)}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("records", type=Path, help="folder of jsbsim_records.py --nuisances")
    ap.add_argument("--only", nargs="*", default=None, help="record names")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "jsbsim_user_path.json")
    args = ap.parse_args(argv)
    work = args.records / "user-path"
    work.mkdir(exist_ok=True)
    store = work / "user_path.json"
    rows = json.loads(store.read_text(encoding="utf-8")) if store.exists() else {}
    for csv in sorted(args.records.glob("*.csv")):
        name = csv.stem
        if name in rows or (args.only and name not in args.only):
            continue
        rows[name] = user_path(csv, work / name)
        store.write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")
        r = rows[name]
        print(f"{name:44s} " + (r["error"] if "error" in r else
              f"{r['model']:58s} {r['noise_model']:16s} {r['adjustment']:9s} "
              + " ".join(f"{p} {r[p]['z']:+.1f}{'' if r[p]['inside90'] else '*'}" for p in CM)),
              flush=True)
    summary = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
               "records": rows, "totals": totals(rows)}
    args.out.write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    for label, t in summary["totals"].items():
        print(f"{label:9s}: RMS z {t['rms_z']:.2f}, within 2 {t['within_2']}/{t['n']}, "
              f"50 % {t['inside50']}/{t['n']}, 90 % {t['inside90']}/{t['n']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
