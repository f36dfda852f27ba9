"""``python -m downwash.cli``: the same as the ``downwash`` command."""

from downwash.cli.main import run

run()
