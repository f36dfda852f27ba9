"""Result files on disk: a DataTree written to NetCDF atomically, and read back checked."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

from downwash._files import atomic_path, check_output
from downwash.errors import RecordError
from downwash.results import schema

__all__ = ["ENGINE", "load_result", "read_tree", "save_result"]

#: xarray's engine for result files: the netCDF-C library's Python binding, which
#: writes a sampled run's tree (36 variables) in 0.035 s against h5netcdf's 0.12 s
#: and reads either's files (benchmarks/RESULTS.md, issue 27)
ENGINE = "netcdf4"


def save_result(tree, path: str | Path, *, force: bool = False,
                inputs: Sequence[str | Path] = ()) -> Path:
    """Write a DataTree to NetCDF atomically (refusing to overwrite without ``force``)."""
    path = check_output(path, force=force, inputs=inputs)
    with atomic_path(path) as tmp, _without_dask():
        tree.to_netcdf(tmp, engine=ENGINE)
    return path


class _RefuseDask:
    """An import finder failing every import of dask or distributed (:func:`_without_dask`)."""

    def find_spec(self, name: str, path=None, target=None):  # noqa: ANN001 - finder protocol
        """Raise ``ModuleNotFoundError`` for dask and distributed; ``None`` (not mine) else."""
        if name.partition(".")[0] in ("dask", "distributed"):
            raise ModuleNotFoundError(f"No module named {name!r} (not imported while a "
                                      "result is written)", name=name)
        return None


@contextlib.contextmanager
def _without_dask() -> Iterator[None]:
    """Keep xarray's writer from importing dask (about 0.5-1 s) when dask is not loaded yet.

    xarray's ``to_netcdf`` asks dask for its scheduler on every write, importing
    dask (and distributed) if they are installed, even for a tree of numpy
    arrays. A tree built before dask was imported holds no dask array, so its
    write needs no dask scheduler: while it is written, a finder at the front
    of ``sys.meta_path`` makes ``import dask`` fail (Python's import protocol:
    an ``ImportError`` from ``find_spec`` propagates), which sends xarray down
    its path for an environment without dask (a plain threading lock). Nothing
    changes when dask is already imported (the caller may hold dask arrays),
    and the finder is removed afterwards, so a later ``import dask`` works.
    """
    if "dask" in sys.modules:
        yield
        return
    finder = _RefuseDask()
    sys.meta_path.insert(0, finder)
    try:
        yield
    finally:
        sys.meta_path.remove(finder)


def read_tree(path: Path, missing: str = "no such result file"):
    """The DataTree in a NetCDF file, loaded; what is wrong with the file as a RecordError.

    Parameters
    ----------
    path : Path
    missing : str
        The message for a file that does not exist (after the path).
    """
    import xarray as xr  # xarray (and netCDF4) load only for commands that read results

    if not path.is_file():
        raise RecordError(f"{path}: {missing}")
    try:
        tree = xr.open_datatree(path, engine=ENGINE)
        tree.load()
        tree.close()  # every array is in memory now: the file's handle (and lock) is let go
    except Exception as exc:  # noqa: BLE001 - any reader failure is a bad file
        raise RecordError(f"{path}: not a readable NetCDF result ({type(exc).__name__}: "
                          f"{exc})") from None
    return tree


def load_result(path: str | Path):
    """Read a result DataTree written by :func:`save_result`.

    A sensitivity study's reweighted run is stored as importance weights
    against its reference result (:func:`~downwash.results.schema.weights_only`),
    which must lie beside it; the tree returned is the whole reweighted result.

    Raises
    ------
    RecordError
        If the file is missing or is not a downwash result.
    """
    path = Path(path)
    tree = read_tree(path, "no such result file")
    if schema.is_campaign(tree):
        raise RecordError(f"{path}: a campaign result (downwash campaign), not one posterior: "
                          "its summary is campaign.json and report.md beside it, each "
                          "maneuver's own posterior in maneuvers/")
    if tree.attrs.get(schema.FORMAT_KEY) != schema.FORMAT:
        raise RecordError(f"{path}: not a downwash posterior (no downwash_format attribute)")
    reference = tree.attrs.get(schema.WEIGHTS_OF)
    if reference is not None:  # a sensitivity study's reweighted run: weights only
        if not (path.parent / str(reference)).is_file():
            raise RecordError(f"{path}: holds importance weights of {reference}, which is "
                              f"not beside it in {path.parent}")
        return schema.from_weights(tree, load_result(path.parent / str(reference)))
    return tree
