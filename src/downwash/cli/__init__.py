"""The ``downwash`` command line: one module per group of sub-commands.

:mod:`downwash.cli.main` builds the parser and dispatches;
:mod:`downwash.cli.common` holds what the sub-command modules share (loading
records, the aircraft, the spectra, JSON output), so none imports ``main``
back. Heavy libraries (arviz, matplotlib, dask) load inside the library
functions that use them, so ``downwash fit`` does not pay for them.
"""

from downwash.cli.main import main, run

__all__ = ["main", "run"]
