"""A nominal model as a Gaussian prior on a fit's free parameters (a MAP estimate).

The prior enters as extra residual rows, so the fit stays a least-squares problem:

    r_prior = s (theta - theta_prior) / sd,

one row per free parameter with a finite prior value, where `sd` is the prior's standard
deviation (a fraction of the prior value, or of the parameter's typical size where the prior
value is 0) and `s` the data's residual scale (the square root of sigma², the residual
variance of the fit without the prior): the data's rows are in units of their noise levels,
which real residuals exceed by model error, so that ``|r|² / s² + |(theta - theta_prior) / sd|²``
is the negative log posterior under the residual variance the data show. The Gauss-Newton
matrix then holds the prior's information, and the covariance ``sigma² (JᵀJ + JpᵀJp)⁻¹`` with
it: an interval is the posterior's.

The residual force's weights (``lfjc_opt.rig.parameters.RESIDUAL_FIELDS``) always have such a
prior when free, with or without a nominal model: centred at the nominal model's weights (0
without one: no residual force), its standard deviation :data:`RESIDUAL_PRIOR_SD` times the
weight's typical size (the cart's typical Coulomb level), the regularisation that keeps a few
dozen weights from fitting the noise.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from estimation.errors import EstimationError
from lfjc_opt.errors import LfjcError
from lfjc_opt.model.eom import MODEL_PARAMETERS, parameter_vector
from lfjc_opt.rig.model_files import load_model
from lfjc_opt.rig.parameters import RESIDUAL_FIELDS, Parameters

#: Relative standard deviation of a prior value when the recipe gives none: a nominal model
#: known to about a factor of 1.5, the spread of a handout's values on a real rig.
DEFAULT_PRIOR_SD = 0.3
#: Standard deviation of a residual force's weight about its prior value, in units of the weight's
#: typical size (the cart's typical Coulomb level): a physical prior, a residual as large as the
#: friction it corrects, not a value tuned on held-out runs; a ``prior_sd`` entry for the weight's
#: name replaces it.
RESIDUAL_PRIOR_SD = 1.0


def prior_rig(prior: str) -> Parameters:
    """The rig a prior names: a preset (``"lab"``, ``"handout"``, ...) or a rig or fitted-model file.

    Raises
    ------
    EstimationError
        Neither a preset nor a readable model file (the message names both).
    """
    try:
        return load_model(prior).params
    except (LfjcError, ValueError) as exc:
        raise EstimationError(f"prior {prior!r}: not a preset or a readable model file ({exc})") from exc


@dataclass(frozen=True)
class PriorRows:
    """The prior's rows in the scaled unknowns ``w`` of a fit (its first entries the free
    parameters divided by their scales).

    Attributes
    ----------
    index : (k,) positions in ``w`` of the parameters with a prior.
    centre : (k,) their prior values, scaled as ``w``.
    weight : (k,) ``s / sd`` in ``w``'s units (``s theta_scale / sd``).
    """

    index: np.ndarray
    centre: np.ndarray
    weight: np.ndarray

    def rows(self, w: np.ndarray) -> np.ndarray:
        """The prior's residuals (k,) at `w`."""
        return self.weight * (w[self.index] - self.centre)

    def residuals(self, inner: Callable[[np.ndarray], tuple[np.ndarray, ...]]) -> Callable[[np.ndarray], tuple[np.ndarray, ...]]:
        """`inner` (``w -> (r, g)``) with the prior's rows appended to r."""
        def wrapped(w: np.ndarray) -> tuple[np.ndarray, ...]:
            r, g = inner(w)
            return np.concatenate([r, self.rows(w)]), g
        return wrapped

    def jacobians(self, inner: Callable[[np.ndarray], tuple[np.ndarray, ...]]) -> Callable[[np.ndarray], tuple[np.ndarray, ...]]:
        """`inner` (``w -> (r, JᵀJ, Jᵀr, g, G)``) with the prior's rows in r, JᵀJ and Jᵀr."""
        def wrapped(w: np.ndarray) -> tuple[np.ndarray, ...]:
            r, H, grad, g, G = inner(w)
            n = w.size
            H = np.array(np.reshape(H, (n, n)), dtype=float)
            grad = np.array(np.reshape(grad, n), dtype=float)
            rows = self.rows(w)
            H[self.index, self.index] += self.weight ** 2
            grad[self.index] += self.weight * rows
            return np.concatenate([r, rows]), H, grad, g, G
        return wrapped


def prior_rows(prior: Parameters | None, free: tuple[str, ...], theta_scale: np.ndarray, scale: float,
               sd: float | Mapping[str, float], typical: Mapping[str, float]) -> tuple[PriorRows, dict[str, tuple[float, float]]]:
    """The prior rows of the rig `prior` on the `free` parameters (scales `theta_scale` (p,)),
    with the data's residual scale `scale` (s, > 0) and the relative standard deviation `sd`
    (one for all, or per name, the others at :data:`DEFAULT_PRIOR_SD`); a prior value of 0
    takes `sd` of the parameter's `typical` size, an infinite one (no saturation) gives no row.
    A free residual-force weight always has a row (centred at 0 when `prior` is None), its sd
    :data:`RESIDUAL_PRIOR_SD` (or what `sd` gives its name) times its `typical` size whatever its
    prior value; with `prior` None only they have rows.

    Returns
    -------
    rows, stated
        The rows, and per parameter with a prior its ``(mean, sd)`` in SI units.

    Raises
    ------
    EstimationError
        A relative standard deviation that is not a positive number, or one for a name that is not free.
    """
    if isinstance(sd, Mapping):
        unknown = sorted(set(sd) - set(free))
        if unknown:
            raise EstimationError(f"prior_sd names {unknown}, which are not free; free: {', '.join(free)}")
        relative = {n: sd.get(n, DEFAULT_PRIOR_SD) for n in free}
    else:
        relative = {n: sd for n in free}
    residual = [n for n in free if n in RESIDUAL_FIELDS]
    relative.update({n: sd[n] if isinstance(sd, Mapping) and n in sd else RESIDUAL_PRIOR_SD for n in residual})
    for n, v in relative.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 < v < math.inf:
            raise EstimationError(f"prior_sd of {n} must be a positive number (a fraction of the prior value), got {v!r}")
    values = parameter_vector(prior) if prior is not None else np.zeros(len(MODEL_PARAMETERS))
    index, centre, weight, stated = [], [], [], {}
    for i, n in enumerate(free):
        mean = float(values[MODEL_PARAMETERS.index(n)])
        if not math.isfinite(mean) or (prior is None and n not in residual):
            continue
        sigma = relative[n] * (abs(mean) if mean != 0.0 and n not in residual else typical[n])
        index.append(i)
        centre.append(mean / theta_scale[i])
        weight.append(scale * theta_scale[i] / sigma)
        stated[n] = (mean, sigma)
    return PriorRows(np.array(index, dtype=int), np.array(centre), np.array(weight)), stated
