"""The project's exception tree: every input check raises a subclass of :class:`LfjcError`.

`LfjcError` subclasses the builtin `ValueError`, so ``except ValueError`` keeps working,
while ``except LfjcError`` catches exactly what this toolkit raises on bad input.
"""

from __future__ import annotations

__all__ = ["LfjcError", "ParameterError", "ShapeError", "LogError", "InputKindError", "OutputError",
           "LfjcWarning", "PlausibilityWarning", "OutputNameError", "OptionError", "ExecutorError",
           "CompilationWarning", "FitStatusWarning", "EmptyResultError", "InputKindWarning", "LinearModelError"]


class LfjcError(ValueError):
    """Base class of every error this toolkit raises for bad input."""


class ParameterError(LfjcError):
    """A physical parameter or a numerical setting is out of its valid range."""


class ShapeError(LfjcError):
    """An array has the wrong shape; the message gives the expected and the actual shape."""


class LogError(LfjcError):
    """A log (a recorded or synthetic experiment) is malformed or cannot be read."""


class InputKindError(LfjcError):
    """An unknown input kind was asked for (valid kinds: ``"voltage"``, ``"force"``)."""


class OutputError(LfjcError):
    """An output file cannot be written as asked (over an input, unsupported format, no folder)."""


class LfjcWarning(UserWarning):
    """A questionable but usable input or result (e.g. a command the amplifier clips, a cart
    that leaves the track); the command line prints it as ``lfjc-opt: warning: …``."""


class PlausibilityWarning(LfjcWarning):
    """Inputs, settings or results outside what the rig can produce or allows: most likely a
    wrong unit (peaks in mm read as m), a voltage limit above the amplifier's range, a sample
    time too slow for the spring mode."""


class FitStatusWarning(LfjcWarning):
    """A fitted model is read whose fit did not end usable (its status is not ``"converged"``,
    e.g. ``"on_bound"``): its values may say little about the rig it drives."""


class CompilationWarning(LfjcWarning):
    """A CasADi function could not be compiled to C (no C compiler, or the compiler failed) and
    runs in CasADi's virtual machine instead: the same results, several times slower."""


class LinearModelError(LfjcError):
    """A linear model (python-control's ``StateSpace`` or ``TransferFunction``, or a
    `StateSpace`) is not one of a two-cart rig: its states, inputs or outputs, or its structure;
    the message names what is wrong."""


class OutputNameError(LfjcError):
    """An unknown output was asked for (valid: ``xc, x2, dxc, dx2``)."""


class OptionError(LfjcError):
    """A command-line option's value cannot be read; the message names the option and the item."""


class ExecutorError(LfjcError):
    """An executor cannot run as asked: a bad worker count, Dask not installed, no scheduler."""


class EmptyResultError(LfjcError):
    """A result holds nothing to draw or report (no samples, no runs, no points)."""


class InputKindWarning(LfjcWarning):
    """A model of one input kind is drawn against (or compared with) a log whose command drives
    the other: a force-input model on a voltage log, or a voltage model on a force log."""
