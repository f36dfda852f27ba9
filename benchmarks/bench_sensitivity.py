"""A prior-sensitivity study on the seed case, old against new: whole sensitivity processes.

Usage::

    python benchmarks/bench_sensitivity.py OLD_SRC WORKDIR [--reps 2] [--priors P1.toml ...]

Each study is a fresh ``python -m downwash.cli sensitivity`` process on the
seed record (``WORKDIR/seed.csv``, made with ``downwash simulate --model
unsteady-downwash --input 3211 --noise realistic --seed 2024 --duration 20``
when missing) with the command's defaults, old and new trees alternating, a
fixed reference loop timed just before each. ``--jobs`` (extra arguments after
``--``) are passed to both. Both trees are byte-compiled first, as an
installed package is (an environment with ``PYTHONDONTWRITEBYTECODE`` would
otherwise compile every module of both trees in every study). Reports the
wall time, the folder's size and the paths the priors took. Writes
``benchmarks/results/sensitivity.json`` (``--out``).
"""

from __future__ import annotations

import argparse
import compileall
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from bench_common import ref_loop

HERE = Path(__file__).resolve().parent
NEW_SRC = HERE.parent / "src"


def _env(src: Path) -> dict:
    return dict(os.environ, PYTHONPATH=str(src), MPLBACKEND="Agg")


def _vocabulary(src: Path) -> tuple[list[str], list[str]]:
    """How the tree's CLI takes priors and overwrites: issue 25 renamed both.

    ``--priors P ...`` and ``--force`` before (224a00c and earlier); ``--prior P``
    repeated and ``--overwrite`` after.
    """
    cli = "\n".join(f.read_text() for f in (src / "downwash" / "cli").rglob("*.py"))
    if '"--overwrite"' in cli:
        return ["--prior"], ["--overwrite"]
    return ["--priors"], ["--force"]


def study(src: Path, work: Path, priors: list[str], out: Path, extra: list[str]) -> dict:
    """One study in a fresh process; wall time, folder size and paths."""
    ref = ref_loop(best_of=1)
    flag, overwrite = _vocabulary(src)
    given = ([a for p in priors for a in (flag[0], p)] if flag == ["--prior"]
             else [*flag, *priors])
    cmd = [sys.executable, "-m", "downwash.cli", "sensitivity", str(work / "seed.csv"),
           "--model", "unsteady-downwash", *given, "--out", str(out), *overwrite,
           "--quiet", "--json", *extra]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, env=_env(src), capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if done.returncode:
        return {"error": done.stderr[-1500:], "ref_loop_s": ref}
    data = json.loads(done.stdout)
    size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    return {"ref_loop_s": ref, "wall_s": wall, "folder_mb": size / 1e6,
            "paths": data.get("paths"), "load": os.getloadavg()[0],
            "files": sorted(p.name for p in out.iterdir())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old_src", type=Path)
    ap.add_argument("work", type=Path)
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--priors", nargs="+", required=True)
    ap.add_argument("--out", type=Path, default=HERE / "results" / "sensitivity.json")
    ap.add_argument("--old-extra", default="", help="extra arguments of the old tree's runs")
    ap.add_argument("--new-extra", default="", help="extra arguments of the new tree's runs")
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    for src in (args.old_src, NEW_SRC):
        compileall.compile_dir(str(src), quiet=1)
    if not (args.work / "seed.csv").is_file():
        subprocess.run([sys.executable, "-m", "downwash.cli", "simulate", "--model",
                        "unsteady-downwash", "--input", "3211", "--noise", "realistic",
                        "--seed", "2024", "--duration", "20", "--out",
                        str(args.work / "seed.csv")], env=_env(NEW_SRC), check=True)
    rows = []
    for rep in range(args.reps):
        order = [("old", args.old_src, args.old_extra), ("new", NEW_SRC, args.new_extra)]
        for which, src, extra in (order if rep % 2 == 0 else order[::-1]):
            row = {"tree": which, "rep": rep, "extra": extra,
                   **study(src, args.work, args.priors, args.work / f"study-{which}",
                           extra.split())}
            rows.append(row)
            print(json.dumps(row), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
