"""The formats a closed-loop run is written in, in a module of their own (no import), so that
the command line checks ``--out`` without loading the loop; :mod:`mpc.closedloop.records`
writes them."""

from __future__ import annotations

#: Formats :func:`mpc.closedloop.records.write_runs` writes, by suffix.
RUN_SUFFIXES = (".csv", ".mat", ".json")
