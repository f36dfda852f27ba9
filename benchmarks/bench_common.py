"""Shared helpers of the benchmarks: the seed case, timers, machine facts.

Nothing here sets thread counts: :mod:`run` does that in the environment of
each child process before numpy is imported.
"""

from __future__ import annotations

import ctypes
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

SEED_CASE = {"aircraft": "seed", "model": "unsteady-downwash", "input": "3211",
             "duration_s": 20.0, "dt_s": 0.02, "noise": "realistic", "band_rad_s": [0.4, 10.0],
             "prior": "priors/seed-weak.toml", "seed": 2024}
"""The demo's simulated flight test (``downwash demo``): same record, band and prior."""

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


# ------------------------------------------------------------------ the seed case
def seed_record(seed: int = SEED_CASE["seed"], duration: float = SEED_CASE["duration_s"]):
    """The demo's record: seed aircraft, vortex downwash, 3211, realistic noise."""
    from downwash.aircraft import SEED_TRUTH, builtin_aircraft
    from downwash.models import build_model
    from downwash.simulation import simulate

    ac, fc = builtin_aircraft("seed")
    truth_model = build_model("unsteady-downwash", ac, fc)
    truth = {p: SEED_TRUTH[p] for p in truth_model.parameter_names}
    return simulate(truth_model, truth, input="3211", duration=duration,
                    dt=SEED_CASE["dt_s"], noise="realistic", seed=seed,
                    name="seed-vortex-3211")


def seed_truth(model) -> list[float]:
    """True values (Table 2) in a model's parameter order."""
    from downwash.aircraft import SEED_TRUTH

    return [SEED_TRUTH[p] for p in model.parameter_names]


def seed_prior(model):
    """``priors/seed-weak.toml`` loaded for a model."""
    from downwash.priors import load_prior

    return load_prior(ROOT / SEED_CASE["prior"], model.parameter_names,
                      aircraft=model.aircraft, outputs=model.outputs, model=model.name)


# ------------------------------------------------------------------------ timing
def time_call(fn: Callable[[], object], *, repeat: int = 7, min_time: float = 0.2,
              number: int | None = None) -> dict:
    """Median seconds per call of ``fn`` (timeit-style: loops of ``number`` calls).

    ``number`` is chosen so one loop lasts about ``min_time`` seconds.
    """
    fn()  # warm up
    if number is None:
        number = 1
        while True:
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            elapsed = time.perf_counter() - t0
            if elapsed >= min_time / 4 or number >= 1 << 20:
                break
            number *= 2
        number = max(1, int(number * min_time / max(elapsed, 1e-9)))
    per_call = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        per_call.append((time.perf_counter() - t0) / number)
    return {"median_s": statistics.median(per_call), "min_s": min(per_call),
            "max_s": max(per_call), "repeat": repeat, "number": number}


def median(values) -> float:
    """Median of a sequence of numbers."""
    return float(statistics.median(list(values)))


def linear_fit(x, y) -> dict:
    """Least-squares ``y = intercept + slope * x`` with R^2."""
    import numpy as np

    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    slope, intercept = np.polyfit(x, y, 1)
    pred = intercept + slope * x
    ss_res = float(np.sum((y - pred) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    return {"slope": float(slope), "intercept": float(intercept),
            "r2": 1.0 - ss_res / ss_tot if ss_tot > 0 else 1.0,
            "max_rel_deviation": float(np.max(np.abs(y - pred) / y))}


# ------------------------------------------------------------------ machine facts
def cpu_model() -> str:
    """CPU model name from /proc/cpuinfo."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def git_commit() -> dict:
    """Commit of the working tree and whether src/ has uncommitted changes."""
    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                              check=False).stdout.strip()

    return {"commit": git("rev-parse", "HEAD"),
            "src_dirty": bool(git("status", "--porcelain", "--", "src"))}


def versions() -> dict:
    """Versions of Python and the numerical stack."""
    out = {"python": platform.python_version()}
    for name in ("numpy", "scipy", "emcee", "arviz", "arviz-stats", "h5py", "downwash"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def blas_info() -> dict:
    """The BLAS numpy loaded and the kernel it runs (OpenBLAS core name).

    Read with ctypes from the loaded library, as threadpoolctl does.
    """
    import numpy  # noqa: F401  (loads the BLAS library)

    info: dict = {"env": {k: os.environ.get(k) for k in
                          (*THREAD_VARIABLES, "OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")}}
    try:
        maps = Path("/proc/self/maps").read_text().splitlines()
    except OSError:
        return info
    libs = sorted({line.split()[-1] for line in maps
                   if "openblas" in line.lower() and line.split()[-1].startswith("/")})
    info["libraries"] = {}
    # symbol names: plain OpenBLAS, and the prefixed builds numpy/scipy wheels ship
    names = (("openblas_get_corename", "openblas_get_num_threads"),
             ("scipy_openblas_get_corename64_", "scipy_openblas_get_num_threads64_"),
             ("scipy_openblas_get_corename", "scipy_openblas_get_num_threads"))
    for lib in libs:
        try:
            handle = ctypes.CDLL(lib)
        except OSError:
            continue
        for core_name, threads_name in names:
            core = getattr(handle, core_name, None)
            if core is None:
                continue
            core.restype = ctypes.c_char_p
            threads = getattr(handle, threads_name, None)
            info["libraries"][Path(lib).name] = {
                "core": core().decode(),
                "threads": int(threads()) if threads is not None else None}
            break
    return info


def environment() -> dict:
    """Everything a result records about where and when it was measured."""
    return {"date": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "cpu": cpu_model(),
            "cores": os.cpu_count(), "platform": platform.platform(),
            "versions": versions(), "git": git_commit(), "blas": blas_info(),
            "python_executable": sys.executable}


def load_average() -> list[float]:
    """1-, 5- and 15-minute load averages."""
    return [round(v, 2) for v in os.getloadavg()]


REF_LOOP_SOURCE = """
import time as _time


def ref_loop():
    t0 = _time.perf_counter(); s = 0.0
    for i in range(2_000_000):
        s += i * 0.5
    return _time.perf_counter() - t0
"""
"""The reference loop (one run of :func:`ref_loop`'s) as source for the timing children that
the A/B benchmarks start with ``python -c`` (they cannot import this module before the
tree under test)."""


def ref_loop(best_of: int = 3) -> float:
    """Seconds of a fixed pure-Python loop (2,000,000 ``s += i * 0.5``): the machine's speed now.

    Best of ``best_of`` runs; about 0.12 s on a quiet day on this project's
    machine. Recorded beside every absolute time (the same loop as
    ``bench_process.ref_loop`` and ``bench_ab``'s children).
    """
    best = float("inf")
    for _ in range(best_of):
        t0 = time.perf_counter()
        s = 0.0
        for i in range(2_000_000):
            s += i * 0.5
        best = min(best, time.perf_counter() - t0)
    return best


def write_report(report: dict, out: Path, started: float) -> None:
    """Record the wall time since ``started`` in ``report``, write it as JSON to ``out``, say so."""
    import json

    report["wall_s"] = time.perf_counter() - started
    out.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    print(f"{report['wall_s']:.0f} s; wrote {out}")
