"""The nonlinear MPC's limits, in a module of their own (no import), so that the command
line's help shows them without loading CasADi's graphs; :class:`mpc.NMPC` checks them."""

from __future__ import annotations

#: Largest horizon (samples): the condensing graph grows with N².
MAX_NONLINEAR_HORIZON = 200
#: Most RTI iterations per sample.
MAX_RTI_ITERATIONS = 50
