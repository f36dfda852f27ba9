"""What each command imports (issues 15, 27): ``fit`` pays for no plotting, arviz, dask or
scipy.stats; ``sample`` for no dask, plotting or diagnose package.

Each command runs in a fresh interpreter (``python -c``, through
``downwash.cli.main``) and prints the heavy modules it holds when it ends. dask is
installed in the test environment (xarray would import it on every NetCDF
write); the tests skip the dask checks with a reason where it is not.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("matplotlib", "arviz", "arviz_plots", "dask", "distributed", "scipy.stats",
         "downwash.diagnose")
HAVE_DASK = importlib.util.find_spec("dask") is not None


def _run(argv: list[str], cwd: Path) -> tuple[list[str], str]:
    """Run ``downwash.cli.main(argv)`` in a fresh interpreter: heavy modules loaded, stdout."""
    code = ("import sys, json\nfrom downwash.cli import main\n"
            "try:\n    code = main(" + repr(argv) + ")\nexcept SystemExit as e:\n"
            "    code = e.code\n"
            "assert code in (0, None, 3), code  # 3: a short run, not converged\n"
            f"print('MODULES', json.dumps([m for m in {HEAVY!r} if m in sys.modules]))")
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True,
                          text=True, check=False, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    line = [x for x in done.stdout.splitlines() if x.startswith("MODULES ")][-1]
    return json.loads(line[len("MODULES "):]), done.stdout


@pytest.fixture(scope="module")
def record(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("imports")
    _run(["simulate", "--model", "unsteady-downwash", "--input", "3211", "--noise", "realistic",
          "--seed", "3", "--duration", "12", "--out", str(folder / "rec.csv")], folder)
    return folder / "rec.csv"


def test_fit_loads_no_plotting_arviz_or_dask(record):
    loaded, out = _run(["fit", str(record), "--model", "unsteady-downwash", "--json"],
                       record.parent)
    assert "CL_alpha" in out  # the fit ran and printed its estimates
    assert loaded == []


def test_sample_writes_its_result_without_importing_dask_or_plotting(record):
    if not HAVE_DASK:
        pytest.skip("dask is not installed: nothing to keep out")
    out = record.parent / "run.nc"
    loaded, _ = _run(["sample", str(record), "--model", "unsteady-downwash", "--prior",
                      str(ROOT / "priors" / "seed-weak.toml"), "--out", str(out), "--overwrite",
                      "--quiet", "--json", "--steps", "300"], record.parent)
    assert out.is_file()
    assert [m for m in loaded if m in ("dask", "distributed", "matplotlib", "arviz_plots",
                                       "downwash.diagnose")] == []


def test_a_result_written_without_dask_reads_back_and_dask_still_imports(tmp_path):
    """The write's dask guard is lifted afterwards; with dask loaded first it stays out."""
    if not HAVE_DASK:
        pytest.skip("dask is not installed")
    code = r'''
import sys
import numpy as np
import xarray as xr
from downwash.results import files
tree = xr.DataTree.from_dict({"/posterior": xr.Dataset({"x": (("chain", "draw"),
                                                         np.arange(6.0).reshape(2, 3))})})
with files._without_dask():
    try:
        import dask  # noqa: F401
        raise SystemExit("dask imported inside the guard")
    except ModuleNotFoundError:
        pass
tree.to_netcdf(sys.argv[1] + "/a.nc", engine="netcdf4")  # plain xarray: imports dask
assert "dask" in sys.modules
with files._without_dask():  # dask already loaded: the guard does nothing
    import dask.array  # noqa: F401
back = xr.open_datatree(sys.argv[1] + "/a.nc", engine="netcdf4")
assert np.array_equal(back["posterior"]["x"].values, np.arange(6.0).reshape(2, 3))
print("ok")
'''
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    done = subprocess.run([sys.executable, "-c", code, str(tmp_path)], env=env,
                          capture_output=True, text=True, check=False, timeout=300)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr[-2000:]
