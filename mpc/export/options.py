"""The export's choices, in a module light enough for the command line's parser to import."""

from __future__ import annotations

#: Where the solver's general rows (rate and soft rows, DAQP's A) and DAQP's scaled form of
#: them (its M = A R^-1) live: "const", both dense as constant data (flash on a
#: microcontroller; no RAM); "init", the rows' segments (``mpc.export.data.RowSegments``, a
#: few hundred doubles) as constants, the dense rows built from them by ``<name>_init`` into
#: the controller struct (RAM) and M formed there by DAQP. DAQP reads both at every solve (M
#: in every step, A in its refinement steps), so one of the two holds them.
ROWS = ("const", "init")
