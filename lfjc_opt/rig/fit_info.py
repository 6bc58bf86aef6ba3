"""What a fitted model came from and what it promises: the ``"fit"`` entry of a fitted-model file
(:class:`FitInfo`: the free parameters, their estimates, units and covariance, the fit % per
output, the logs, the objective and recipe, the status, the stops left out, the toolkit).

Every field is checked where it is made, from code or from a file: a wrong type, a name that is
not a parameter, estimates that do not match the free parameters or the covariance's shape, a
covariance that is not symmetric positive semidefinite: each a :class:`ParameterError` naming
the field (``fit.covariance``, ``fit.estimates['Ks']``, …)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from typing import Any

import numpy as np

from lfjc_opt.checks import require_covariance, require_finite
from lfjc_opt.errors import ParameterError
from lfjc_opt.model.eom import PARAMETER_UNITS
from lfjc_opt.rig.sampling import SAMPLED_NAMES

__all__ = ["FitInfo"]

#: Names a fit may have freed: the model's parameters (:data:`lfjc_opt.model.eom.PARAMETER_UNITS`)
#: that vary a rig (:data:`lfjc_opt.rig.sampling.SAMPLED_NAMES`, what rigs are drawn over).
FIT_PARAMETERS: tuple[str, ...] = tuple(n for n in PARAMETER_UNITS if n in SAMPLED_NAMES)
#: The statuses of a usable fit (a poorly determined friction or damping is one), whose rigs can be drawn.
SAMPLEABLE_STATUSES = ("converged", "poorly_determined")
#: What a fit's covariance is: the autocorrelation-robust sandwich, or the white-noise one.
COVARIANCE_KINDS = ("robust", "white")


def toolkit() -> str:
    """The toolkit and its version as a fitted-model file records it, e.g. ``"lfjc-opt 0.1.0"``
    (``"lfjc-opt unknown"`` when the package is not installed, e.g. run from a source tree)."""
    try:
        return f"lfjc-opt {version('lfjc-opt')}"
    except PackageNotFoundError:
        return "lfjc-opt unknown"


@dataclass(frozen=True)
class FitInfo:
    """What a fitted model came from and what it promises (the ``"fit"`` entry of its file).

    Attributes
    ----------
    free : the fitted parameters, in order (names from ``FIT_PARAMETERS``, each once).
    estimates, units : their values and units (one of each per free parameter, no others).
    covariance : (p, p) their covariance, in the units², ordered as `free`: what sampling
        draws from; symmetric positive semidefinite, or with non-finite entries (then not
        `sampleable`).
    covariance_kind : how it was estimated: "robust" (the autocorrelation-robust sandwich) or
        "white".
    fit_percent : per output, the fit (%) over the logs fitted.
    logs : the logs it came from (files or names).
    objective : the fit's objective.
    recipe : the fit's options (windows, friction law, softness, ...).
    status : the fit's status (``"converged"`` for a usable fit).
    stops : the stops left out of the fit (dicts of :class:`estimation.preprocessing.stops.Stop`).
    toolkit : the toolkit and version that made it (:func:`toolkit`).
    command_peak : the largest command magnitude (the input's units) in the logs fitted: the
        model is known up to it, so a controller of a model without an input limit stays within
        it (:attr:`lfjc_opt.rig.rig_model.RigModel.limit`); None when not recorded.

    Raises
    ------
    ParameterError
        Naming the field that is not what it must be (see the module docstring).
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
    toolkit: str = field(default_factory=toolkit)
    command_peak: float | None = None

    def __post_init__(self) -> None:
        free = _names(self.free)
        values = {
            "free": free,
            "estimates": _per_free("estimates", self.estimates, free, require_finite),
            "units": _per_free("units", self.units, free, _text),
            "covariance": _covariance(self.covariance, free),
            "covariance_kind": _choice("covariance_kind", self.covariance_kind, COVARIANCE_KINDS),
            "fit_percent": {k: require_finite(f"fit.fit_percent[{k!r}]", v)
                            for k, v in _mapping("fit_percent", self.fit_percent).items()},
            "logs": tuple(_text(f"fit.logs[{i}]", v) for i, v in enumerate(_sequence("logs", self.logs, "file names"))),
            "objective": _text("fit.objective", self.objective),
            "recipe": dict(_mapping("recipe", self.recipe)),
            "status": _text("fit.status", self.status),
            "stops": tuple(dict(_mapping(f"stops[{i}]", v))
                           for i, v in enumerate(_sequence("stops", self.stops, "objects (the stops left out)"))),
            "toolkit": _text("fit.toolkit", self.toolkit),
            "command_peak": None if self.command_peak is None else _positive("fit.command_peak", self.command_peak),
        }
        if not values["status"]:
            raise ParameterError("fit.status is empty: give the fit's status (\"converged\" for a usable fit)")
        for name, value in values.items():
            object.__setattr__(self, name, value)

    @property
    def sampleable(self) -> bool:
        """Whether rigs can be drawn from it: a usable fit with a finite covariance."""
        return self.status in SAMPLEABLE_STATUSES and bool(self.free) and bool(np.all(np.isfinite(self.covariance)))

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (the covariance as nested lists; a non-finite entry as None).

        Returns
        -------
        dict
            Each field by name, as plain JSON types.
        """
        data = dataclasses.asdict(self)
        data["free"], data["logs"], data["stops"] = list(self.free), list(self.logs), list(self.stops)
        data["covariance"] = [[v if math.isfinite(v) else None for v in row] for row in self.covariance.tolist()]
        return data

    @classmethod
    def from_dict(cls, data: Any) -> "FitInfo":
        """Read the JSON form of :meth:`to_dict` (a covariance entry None is non-finite).

        Parameters
        ----------
        data : Mapping
            The JSON form, as :meth:`to_dict` writes it.

        Returns
        -------
        FitInfo
            The record.

        Raises
        ------
        ParameterError
            Not an object, an unknown or missing key, or a field that is not what it must be
            (see the class), naming it.
        """
        if not isinstance(data, Mapping):
            raise ParameterError(f"'fit' must be an object (a fitted model's record), got {type(data).__name__}")
        valid = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(valid))
        if unknown:
            raise ParameterError(f"'fit' has unknown entries {unknown}; valid: {', '.join(valid)}")
        missing = [n for n in ("free", "estimates", "units", "covariance") if n not in data]
        if missing:
            raise ParameterError(f"'fit' lacks {missing}: a fitted model's record gives the free parameters, "
                                 "their estimates, units and covariance")
        values = dict(data)
        rows = _sequence("covariance", values["covariance"], "rows (lists of numbers or null)")
        values["covariance"] = [[math.nan if v is None else v
                                 for v in _sequence(f"covariance[{i}]", row, "numbers or null")]
                                for i, row in enumerate(rows)]
        return cls(**values)


def _sequence(name: str, value: Any, of: str) -> Sequence[Any]:
    """`value` when it is a list or tuple (a JSON array), else a ParameterError naming ``fit.<name>``
    (a string is refused: it would read as its letters)."""
    if not isinstance(value, (list, tuple)):
        raise ParameterError(f"fit.{name} must be a list of {of}, got {value!r} ({type(value).__name__})")
    return value


def _mapping(name: str, value: Any) -> Mapping[str, Any]:
    """`value` when it is a mapping with string keys (a JSON object), else a ParameterError."""
    if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
        raise ParameterError(f"fit.{name} must be an object (names to values), got {value!r}")
    return value


def _positive(name: str, value: Any) -> float:
    """`value` as a finite number > 0, else a ParameterError naming `name`."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 < value < math.inf:
        raise ParameterError(f"{name} must be a positive number, got {value!r}")
    return float(value)


def _text(name: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ParameterError(f"{name} must be a string, got {value!r} ({type(value).__name__})")
    return value


def _choice(name: str, value: Any, valid: tuple[str, ...]) -> str:
    if value not in valid:
        raise ParameterError(f"fit.{name} is {value!r}; valid: {', '.join(valid)}")
    return str(value)


def _names(value: Any) -> tuple[str, ...]:
    """The free parameters: a list of distinct names from ``FIT_PARAMETERS``."""
    names = _sequence("free", value, f"parameter names (some of {', '.join(FIT_PARAMETERS)})")
    unknown = [n for n in names if n not in FIT_PARAMETERS]
    if unknown:
        raise ParameterError(f"fit.free holds {unknown}, which are not parameters a fit frees; "
                             f"valid: {', '.join(FIT_PARAMETERS)}")
    if len(set(names)) != len(names):
        raise ParameterError(f"fit.free names a parameter twice: {list(names)}")
    return tuple(names)


def _per_free(name: str, value: Any, free: tuple[str, ...], check: Any) -> dict[str, Any]:
    """One value per free parameter and no other, each passed through ``check(label, value)``."""
    entries = _mapping(name, value)
    missing = [n for n in free if n not in entries]
    extra = sorted(set(entries) - set(free))
    if missing or extra:
        raise ParameterError(f"fit.{name} must give one value per free parameter {list(free)}"
                             + (f"; lacks {missing}" if missing else "")
                             + (f"; has {extra}, not free" if extra else ""))
    return {n: check(f"fit.{name}[{n!r}]", entries[n]) for n in free}


def _covariance(value: Any, free: tuple[str, ...]) -> np.ndarray:
    """The (p, p) covariance of the p `free` parameters: numbers (NaN where not finite), and when
    finite, symmetric positive semidefinite (:func:`lfjc_opt.checks.require_covariance`)."""
    p = len(free)
    raw = np.asarray(value, dtype=object) if not isinstance(value, np.ndarray) else value
    if raw.dtype.kind == "O" and any(isinstance(v, (bool, str, bytes)) or v is None for v in raw.ravel()):
        raise ParameterError(f"fit.covariance must hold numbers, got {value!r}")
    try:
        cov = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"fit.covariance must be a {p}x{p} matrix of numbers, got {value!r}") from exc
    if p == 0 and cov.size == 0:
        cov = cov.reshape(0, 0)  # no free parameter: [] in JSON
    if cov.shape != (p, p):
        raise ParameterError(f"fit.covariance must be {p}x{p}, one row and column per free parameter {list(free)}; "
                             f"got shape {cov.shape}")
    if np.all(np.isfinite(cov)):
        require_covariance(cov, "fit.covariance")
    return cov
