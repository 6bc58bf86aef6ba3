"""The MPC's default solver and largest horizon, in a module of their own (no import), so that
the command line's help shows them without loading the controller; :class:`mpc.MPC` checks
and uses them."""

from __future__ import annotations

#: The default QP solver (see the README's benchmark table for why).
DEFAULT_SOLVER = "daqp"
#: Largest horizon (samples): the condensed QP is dense, N² entries.
MAX_HORIZON = 1000
