"""The fit recipes ``lfjc-opt fit --cv`` compares, and choosing a subset of them by name.

Each recipe is a set of :func:`estimation.fitting.least_squares.fit` options under a short
name (what ``--candidates`` takes), listed with what it is in ``estimation.selection.options.RECIPES``, preferred first:
the cross-validation settles a tie by this order, so the simpler, more physical recipe comes
first. ``FALLBACK_RECIPES`` (there too) are fitted only when none of those fits every fold.
``EXTENDED_RECIPES`` (there too) are the stick-slip recipe with the extended model's terms free
(per-direction Coulomb friction, a cubic spring, position-dependent forces, a small residual
force of each cart's velocity): ``--candidates``
names them, and ``benchmarks/realrig.py --extended`` measures them; none is in the default list,
which holds only recipes that win on held-out runs.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from estimation.errors import EstimationError
from estimation.selection.options import EXTENDED_RECIPES, FALLBACK_RECIPES, RECIPES, STRIBECK_VELOCITY
from lfjc_opt.io.log import Log

__all__ = ["recipe_candidates"]

_STICK: dict[str, Any] = {"objective": "prediction", "horizon": 0.2, "friction_law": "stick-slip",
                          "also_free": ("x2_offset",), "weighting": "noise", "starts": 4}

def recipe_candidates(extended: bool = False, fallback: bool = False) -> dict[str, dict[str, Any]]:
    """The recipes of ``RECIPES`` as fit options, preferred first; with `fallback` those of
    ``FALLBACK_RECIPES`` after them, and with `extended` those of ``EXTENDED_RECIPES`` last.
    None limits the command by a rule of the logs: an amplifier's saturation is the rig's (a
    known ``input_limit``) or, in ``"saturation"``, a parameter the data identify.

    Parameters
    ----------
    extended : bool
        Also list the extended model's candidates (``"per-direction"``, ``"cubic-spring"``,
        ``"track-force"``, ``"residual-force"``: stick-slip's fit with those terms free).
    fallback : bool
        Also list the fallback candidates (``"smooth-coulomb"``).

    Returns
    -------
    dict
        Recipe name -> the keyword options of :func:`fit` (``"stick-slip"``, then the others).
    """
    options: dict[str, dict[str, Any]] = {
        "stick-slip": dict(_STICK),
        "saturation": {**_STICK, "also_free": _STICK["also_free"] + ("u_sat",)},
        "stribeck": {**_STICK, "also_free": _STICK["also_free"] + ("dFstatic1", "dFstatic2"),
                     "v_stribeck": STRIBECK_VELOCITY},
        "smooth-coulomb": {**_STICK, "friction_law": "smooth-coulomb", "v_coulomb": 5e-3},
    }
    chosen = {name: options[name] for name in RECIPES}
    if fallback:
        chosen.update({name: options[name] for name in FALLBACK_RECIPES})
    if extended:
        chosen.update({name: {**_STICK, "also_free": _STICK["also_free"] + terms}
                       for name, (_, terms) in EXTENDED_RECIPES.items()})
    return chosen


def peak_input(logs: Sequence[Log]) -> float:
    """The largest magnitude (V or N) of the logged command over `logs`."""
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
