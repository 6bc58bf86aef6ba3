"""The registry of QP backends: DAQP and OSQP set up once, or any qpsolvers solver."""

from __future__ import annotations

from typing import Any, Mapping

from lfjc_opt.lazy import lazy_import
from mpc.errors import SolverChoiceError
from mpc.qp.condensed import CondensedQP
from mpc.solvers.base import Backend
from mpc.solvers.daqp import DAQPBackend
from mpc.solvers.generic import QpsolversBackend
from mpc.solvers.osqp import OSQPBackend

qpsolvers = lazy_import("qpsolvers")

__all__ = ["available_solvers"]



def available_solvers() -> tuple[str, ...]:
    """Solver names `MPC` accepts: ``"daqp"`` and ``"osqp"`` (native, set up once), then
    qpsolvers' others (rebuilt each step).

    Returns
    -------
    tuple of str
        The names, those two first.
    """
    return ("daqp", "osqp") + tuple(s for s in qpsolvers.available_solvers if s not in ("osqp", "daqp"))


def make_backend(qp: CondensedQP, solver: str, options: Mapping[str, Any] | None = None,
                 time_limit: float = 0.0) -> Backend:
    """The backend for `solver`; `options` are its settings (DAQP's, OSQP's, or the qpsolvers
    solver's keywords); `time_limit` (s, 0 = none) bounds the native solvers' solve.

    Raises
    ------
    SolverChoiceError
        When `solver` is not available (the message lists those that are), or an option is
        unknown or out of range.
    """
    valid = available_solvers()
    if solver not in valid:
        raise SolverChoiceError(f"unknown or unavailable solver {solver!r}; available: {', '.join(valid)}")
    if solver == "osqp":
        return OSQPBackend(qp, options, time_limit)
    if solver == "daqp":
        return DAQPBackend(qp, options, time_limit)
    return QpsolversBackend(qp, solver, **dict(options or {}))
