"""``python -m mpc.export``: put the installed daqp's sdist (DAQP's C sources, for the C export)
into the cache folder; exit code 1 when it cannot be had (the message says how to fetch it)."""

import sys

from mpc.export.sources import fetch

sys.exit(fetch())
