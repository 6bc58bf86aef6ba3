"""The exceptions of the MPC package: every one is an :class:`lfjc_opt.LfjcError` (a ValueError)."""

from __future__ import annotations

from lfjc_opt.errors import LfjcError

__all__ = ["MPCError", "WeightError", "ModelError", "StepInputError", "SolverChoiceError", "ExportError"]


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
