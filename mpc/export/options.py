"""The export's choices, in a module light enough for the command line's parser to import."""

from __future__ import annotations

#: Where the solver's general rows (rate and soft rows, DAQP's A) live: "const", the dense
#: rows as constant data (flash on a microcontroller; no RAM); "init", their segments
#: (``mpc.export.data.RowSegments``, a few hundred doubles) as constants and the dense
#: rows built from them by ``<name>_init`` into the controller struct (RAM). DAQP reads the
#: dense rows at every solve (its refinement steps), so one of the two holds them.
ROWS = ("const", "init")
