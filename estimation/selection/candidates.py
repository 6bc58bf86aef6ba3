"""The fit recipes ``lfjc-opt fit --cv`` compares, and choosing a subset of them by name.

Each recipe is a set of :func:`estimation.fitting.least_squares.fit` options under a short
name (what ``--candidates`` takes), listed with what it is in :data:`RECIPES`, preferred first:
the cross-validation settles a tie by this order, so the simpler, more physical recipe comes
first.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from estimation.errors import EstimationError
from lfjc_opt.io.log import Log
from lfjc_opt.checks import require_positive

__all__ = ["RECIPES", "INPUT_LIMIT_FRACTIONS", "recipe_candidates", "peak_input", "select_candidates"]

#: The input limits :func:`recipe_candidates` tries, as fractions of the largest logged command.
INPUT_LIMIT_FRACTIONS = {"limit-50": 0.5, "limit-75": 0.75}

#: Name -> what the recipe is, in the order :func:`recipe_candidates` lists them.
RECIPES = {
    "stick-slip": "prediction-error fit over 0.2 s windows with the stick-slip law (a cart at rest holds until "
                  "its breakaway force), the spring zero x2_offset free, the command saturating at 50 % of the "
                  "largest logged one",
    "stick-slip-breakaway": "stick-slip with the breakaway excess above Coulomb (dFstatic1, dFstatic2) free too",
    "stick-slip-stops": "stick-slip with the stops found in the logs left out of the fit and of its scores",
    "spring-zero": "the smooth Coulomb law (sign smoothed over 5 mm/s) with the spring zero free, the command "
                   "saturating at 50 % of the largest logged one",
    "plain": "prediction-error fit over 0.2 s windows, Coulomb sign smoothed over 5 mm/s, no input limit",
    "limit-50": "plain, the command saturating at 50 % of the largest logged one (an amplifier's limit)",
    "limit-75": "plain, the command saturating at 75 % of the largest logged one",
    "coulomb-2mm": "plain, the Coulomb sign smoothed over 2 mm/s",
    "coulomb-10mm": "plain, the Coulomb sign smoothed over 10 mm/s",
    "windows-0.1s": "plain over 0.1 s windows",
    "unjoined": "the earlier recipe: unjoined multiple shooting of the simulated outputs over 0.2 s segments",
}

_PLAIN: dict[str, Any] = {"objective": "prediction", "horizon": 0.2, "v_coulomb": 5e-3}


def recipe_candidates(peak_input: float | None = None) -> dict[str, dict[str, Any]]:
    """The recipes of :data:`RECIPES` as fit options, preferred first.

    Given `peak_input`, the largest logged command (its units: V, or N for a force input), the
    ``limit-*`` recipes saturate the command at :data:`INPUT_LIMIT_FRACTIONS` of it, and the
    stick-slip and spring-zero ones at the first of them (an amplifier that clips below the
    largest command: a lab rig's "force in volts" input commonly does); without it the
    ``limit-*`` recipes are left out and the others take no limit.
    """
    limits: dict[str, float] = {}
    if peak_input is not None:
        require_positive("peak_input", peak_input, EstimationError)
        limits = {name: float(f"{fraction * peak_input:.3g}") for name, fraction in INPUT_LIMIT_FRACTIONS.items()}
    first = {"input_limit": limits["limit-50"]} if limits else {}
    stick = {"objective": "prediction", "horizon": 0.2, "friction_law": "stick-slip", "also_free": ("x2_offset",),
             **first}
    options: dict[str, dict[str, Any]] = {
        "stick-slip": stick,
        "stick-slip-breakaway": {**stick, "also_free": ("x2_offset", "dFstatic1", "dFstatic2")},
        "stick-slip-stops": {**stick, "stops": "detect"},
        "spring-zero": {**_PLAIN, "also_free": ("x2_offset",), **first},
        "plain": dict(_PLAIN),
        **{name: {**_PLAIN, "input_limit": limit} for name, limit in limits.items()},
        "coulomb-2mm": {**_PLAIN, "v_coulomb": 2e-3},
        "coulomb-10mm": {**_PLAIN, "v_coulomb": 1e-2},
        "windows-0.1s": {**_PLAIN, "horizon": 0.1},
        "unjoined": {"objective": "simulation", "shooting": "multiple", "segment": 0.2, "continuity": False,
                     "v_coulomb": 5e-3},
    }
    return {name: options[name] for name in RECIPES if name in options}


def peak_input(logs: Sequence[Log]) -> float:
    """The largest magnitude (V or N) of the logged command over `logs` (what
    :func:`recipe_candidates` sets its input limits from)."""
    return max(float(np.max(np.abs(log.vm))) for log in logs)


def select_candidates(candidates: Mapping[str, Mapping[str, Any]], names: Iterable[str]) -> dict[str, dict[str, Any]]:
    """The `candidates` named in `names`, in the candidates' own order (the tie order).

    Raises
    ------
    EstimationError
        A name that is not a candidate (the message lists them), or no name at all.
    """
    names = list(names)
    unknown = [n for n in names if n not in candidates]
    if unknown:
        raise EstimationError(f"no candidate {', '.join(map(repr, unknown))}; candidates: {', '.join(candidates)}")
    if not names:
        raise EstimationError(f"name at least one candidate of: {', '.join(candidates)}")
    return {name: dict(opts) for name, opts in candidates.items() if name in names}
