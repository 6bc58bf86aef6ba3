"""The exceptions of the MPC package: every one is an :class:`lfjc_opt.LfjcError` (a ValueError)."""

from __future__ import annotations

from lfjc_opt.errors import LfjcError, LfjcWarning

__all__ = ["MPCError", "WeightError", "ModelError", "StepInputError", "SolverChoiceError", "ExportError",
           "SolverFailureWarning"]


class MPCError(LfjcError):
    """Base class of every error the `mpc` package raises for bad input."""


class WeightError(MPCError):
    """A cost weight, horizon, sample time or limit is invalid (Q not symmetric PSD, R <= 0, ...)."""


class ModelError(MPCError):
    """The model cannot be used: unknown type, or (Ad, Bd) not stabilisable / no DARE solution."""


class StepInputError(MPCError):
    """A state, reference or measurement passed at run time has the wrong length or is not finite."""


class SolverChoiceError(MPCError):
    """An unknown QP solver was asked for; the message lists the available ones."""

class ExportError(MPCError):
    """A controller cannot be exported as C, or the exported code cannot be built or loaded:
    an unsupported controller or DAQP version, DAQP's sources unavailable, no C compiler."""


class SolverFailureWarning(LfjcWarning):
    """A controller's QP backend raised or answered nonsense: the step applied the fallback.
    Issued once per controller; every failure is counted in its ``stats.backend_errors``, the
    latest cause in ``stats.last_backend_error``."""
