"""What a fitted model came from and what it promises: the ``"fit"`` entry of a fitted-model file
(:class:`FitInfo`: the free parameters, their estimates, units and covariance, the fit % per
output, the logs, the objective and recipe, the status, the stops left out, the toolkit)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib.metadata import version
from typing import Any

import numpy as np

from lfjc_opt.errors import ParameterError

__all__ = ["FitInfo", "TOOLKIT"]

#: The toolkit and its version, as a fitted-model file records it.
TOOLKIT = f"lfjc-opt {version('lfjc-opt')}"


@dataclass(frozen=True)
class FitInfo:
    """What a fitted model came from and what it promises (the ``"fit"`` entry of its file).

    Attributes
    ----------
    free : the fitted parameters, in order; estimates, units : their values and units.
    covariance : (p, p) their covariance (`covariance_kind`: "robust", the autocorrelation-robust
        sandwich, or "white"), in the units², ordered as `free`: what sampling draws from.
    fit_percent : per output, the fit (%) over the logs fitted.
    logs : the logs it came from (files or names).
    objective : the fit's objective; recipe : its options (windows, friction law, softness, ...).
    status : the fit's status (``"converged"`` for a usable fit).
    stops : the stops left out of the fit (dicts of :class:`estimation.preprocessing.stops.Stop`).
    toolkit : the toolkit and version that made it.
    """

    free: tuple[str, ...]
    estimates: dict[str, float]
    units: dict[str, str]
    covariance: np.ndarray
    covariance_kind: str = "robust"
    fit_percent: dict[str, float] = field(default_factory=dict)
    logs: tuple[str, ...] = ()
    objective: str = ""
    recipe: dict[str, Any] = field(default_factory=dict)
    status: str = "converged"
    stops: tuple[dict[str, Any], ...] = ()
    toolkit: str = TOOLKIT

    def __post_init__(self) -> None:
        free = tuple(str(n) for n in self.free)
        object.__setattr__(self, "free", free)
        try:
            cov = np.asarray(self.covariance, dtype=float).reshape(len(free), len(free))
            estimates = {n: float(self.estimates[n]) for n in free}
        except (KeyError, TypeError, ValueError) as exc:
            raise ParameterError(f"a fitted model's 'fit' entry needs an estimate of each of {list(free)} and a "
                                 f"{len(free)}x{len(free)} covariance: {exc}") from exc
        object.__setattr__(self, "covariance", cov)
        object.__setattr__(self, "estimates", estimates)
        object.__setattr__(self, "logs", tuple(str(v) for v in self.logs))
        object.__setattr__(self, "stops", tuple(dict(v) for v in self.stops))

    @property
    def sampleable(self) -> bool:
        """Whether rigs can be drawn from it: a usable fit with a finite covariance."""
        return self.status == "converged" and bool(self.free) and bool(np.all(np.isfinite(self.covariance)))

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (the covariance as nested lists; a non-finite entry as None)."""
        data = dataclasses.asdict(self)
        data["free"], data["logs"], data["stops"] = list(self.free), list(self.logs), list(self.stops)
        data["covariance"] = [[v if math.isfinite(v) else None for v in row] for row in self.covariance.tolist()]
        return data

    @classmethod
    def from_dict(cls, data: Any) -> "FitInfo":
        """Read the JSON form of :meth:`to_dict`.

        Raises
        ------
        ParameterError
            Not an object, an unknown key, or estimates and covariance that do not fit together.
        """
        if not isinstance(data, Mapping):
            raise ParameterError(f"'fit' must be an object (a fitted model's record), got {type(data).__name__}")
        valid = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - valid)
        if unknown or "free" not in data:
            raise ParameterError(f"'fit' has unknown entries {unknown} or lacks 'free'; valid: {', '.join(sorted(valid))}")
        values = dict(data)
        values["covariance"] = [[math.nan if v is None else v for v in row] for row in values.get("covariance", [])]
        return cls(**values)
