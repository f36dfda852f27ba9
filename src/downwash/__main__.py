"""``python -m downwash``: the same as the ``downwash`` command."""

import sys

from downwash.cli.main import main

sys.exit(main())
