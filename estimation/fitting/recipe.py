"""A fit's recipe as a value: every option of :func:`estimation.fitting.least_squares.fit` but the
data, the rig and the parameters it frees, with its defaults (:class:`Recipe`). A cross-validation
compares recipes, a fitted-model file saves the one that made it, and ``fit --cv`` prints it."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from estimation.errors import EstimationError
from estimation.fitting.prediction import PREDICTION_HORIZON, WINDOW_SPACING
from estimation.fitting.prior import DEFAULT_PRIOR_SD

__all__ = ["Recipe"]


@dataclass(frozen=True)
class Recipe:
    """How a fit is made (see :func:`estimation.fitting.least_squares.fit` for each field).

    Attributes
    ----------
    experiment, clamped, outputs, noise : what the logs record and which signals are fitted.
    objective, shooting, segment, continuity, horizon, spacing, velocities, weighting : the
        least-squares objective (simulation or prediction windows, s) and its weights.
    input, input_limit, substeps, v_coulomb, v_stribeck, friction_law, stick_softness, stops : the model
        (input kind, its known saturation, the friction law and how its step is taken).
    also_free, bounds : parameters freed besides the caller's, bounds of free ones (SI).
    prior, prior_sd : a nominal model (a preset's name or a model file) as a Gaussian prior on
        the free parameters (None: none), and its relative standard deviation (one for all, or
        per name; ``estimation.fitting.prior``).
    starts, max_iter, tol, gap_tol, jit : the solver (multi-start, iteration limit,
        tolerances, the compiled per-sample step).
    """

    experiment: str = "driven"
    clamped: bool | None = None
    outputs: Sequence[str] | None = None
    noise: Mapping[str, float] | None = None
    objective: str = "simulation"
    shooting: str = "single"
    segment: float = 0.1
    continuity: bool = True
    horizon: float = PREDICTION_HORIZON
    spacing: float = WINDOW_SPACING
    velocities: str = "estimated"
    weighting: str = "noise"
    input: str = "voltage"
    input_limit: float | None = None
    substeps: int | None = None
    v_coulomb: float | None = None
    v_stribeck: float | None = None
    friction_law: str | None = None
    stick_softness: Sequence[float] | float | None = None
    stops: str = "keep"
    also_free: Sequence[str] = ()
    bounds: Mapping[str, tuple[float, float]] | None = None
    prior: str | None = None
    prior_sd: float | Mapping[str, float] = DEFAULT_PRIOR_SD
    starts: int = 1
    max_iter: int = 100
    tol: float = 1e-8
    gap_tol: float = 1e-8
    jit: bool = True

    def replace(self, **changes: Any) -> "Recipe":
        """This recipe with `changes` (field names) applied.

        Parameters
        ----------
        **changes
            New values of fields, by name.

        Returns
        -------
        Recipe
            A new recipe (this one is frozen).

        Raises
        ------
        EstimationError
            A name that is not a field (the message lists them).
        """
        unknown = sorted(set(changes) - set(RECIPE_FIELDS))
        if unknown:
            raise EstimationError(f"unknown fit option(s) {unknown}; valid: {', '.join(RECIPE_FIELDS)}")
        return dataclasses.replace(self, **changes)

    def changed(self) -> dict[str, Any]:
        """The fields that differ from the defaults (what a recipe says; the rest is default).

        Returns
        -------
        dict
            Field name to value, for each field not at its default.
        """
        default = Recipe()
        return {name: getattr(self, name) for name in RECIPE_FIELDS if getattr(self, name) != getattr(default, name)}

    def to_dict(self) -> dict[str, Any]:
        """Every field, sequences as lists: what a fitted-model file's ``recipe`` holds.

        Returns
        -------
        dict
            Field name to value, as plain JSON types.
        """
        return {name: (list(v) if isinstance(v, tuple) else dict(v) if isinstance(v, Mapping) else v)
                for name, v in ((n, getattr(self, n)) for n in RECIPE_FIELDS)}


#: The names of a recipe's fields, in order.
RECIPE_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(Recipe))
