"""Shape and value checks shared by every package; each raises an :class:`LfjcError` subclass."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lfjc_opt.errors import ParameterError, ShapeError

#: Largest relative deviation of a sample interval from the median one for "uniformly sampled".
UNIFORM_RTOL = 0.05
#: Plausible sample times (s) of this rig's logs and controllers, ``low <= Ts < high``: below,
#: the time is likely in µs or the grid is wrong; at or above 1 s, the time is likely in ms.
SAMPLE_TIME_RANGE = (1e-5, 1.0)
#: Tolerance of :func:`require_covariance`, relative to the covariance's largest entry: the
#: asymmetry and the most negative eigenvalue rounding leaves in a computed covariance.
COVARIANCE_RTOL = 1e-9


def _not_a_number(value: Any) -> bool:
    """Whether `value` is a bool, a string or bytes: values ``float()`` would read as numbers
    (``True`` as 1, ``"160"`` as 160) that are never meant as one here."""
    return isinstance(value, (bool, np.bool_, str, bytes))


def _finite_array(value: Any, name: str) -> np.ndarray:
    raw = np.asarray(value, dtype=object) if not isinstance(value, np.ndarray) else value
    if raw.dtype.kind in "USb" or (raw.dtype.kind == "O" and any(_not_a_number(v) for v in raw.ravel())):
        raise ShapeError(f"{name} must be numeric, got {value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be numeric, got {value!r}") from exc
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite (no NaN or inf), got {arr.tolist()!r}")
    return arr


def as_vector(value: Any, n: int | None, name: str) -> np.ndarray:
    """Return `value` as a finite 1-D float array of length `n` (any length when None);
    `name` labels it in error messages.

    Raises
    ------
    ShapeError
        When the length differs, saying expected vs actual.
    ParameterError
        When an entry is NaN or infinite.
    """
    arr = _finite_array(value, name)
    arr = arr.reshape(-1) if arr.ndim <= 1 or 1 in arr.shape else arr
    if arr.ndim != 1 or (n is not None and arr.size != n):
        expected = f"({n},)" if n is not None else "a vector"
        raise ShapeError(f"{name} must have shape {expected}, got shape {np.shape(value)}")
    return arr


def as_matrix(value: Any, shape: tuple[int | None, int | None], name: str) -> np.ndarray:
    """Return `value` as a finite 2-D float array of `shape` (None matches any size), named `name`."""
    arr = _finite_array(value, name)
    if arr.ndim == 1 and shape[0] == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        shown = tuple("any" if s is None else s for s in shape)
        raise ShapeError(f"{name} must have shape {shown}, got shape {np.shape(value)}")
    return arr


def require_finite(name: str, value: float, error: type[Exception] = ParameterError) -> float:
    """Return `value` as a float, or raise `error` (ParameterError by default, or another of
    our subclasses) with its `name` when it is not a finite number (a bool or a string is
    not one, though ``float()`` would read ``True`` as 1 and ``"160"`` as 160)."""
    if _not_a_number(value):
        raise error(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise error(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(v):
        raise error(f"{name} must be finite, got {v!r}")
    return v


def require_positive(name: str, value: float, error: type[Exception] = ParameterError) -> float:
    """Return `value` as a float, or raise `error` with its `name` when it is not finite and > 0."""
    v = require_finite(name, value, error)
    if v <= 0.0:
        raise error(f"{name} must be positive, got {v!r}")
    return v


def require_nonnegative(name: str, value: float, error: type[Exception] = ParameterError) -> float:
    """Return `value` as a float, or raise `error` with its `name` when it is not finite and >= 0."""
    v = require_finite(name, value, error)
    if v < 0.0:
        raise error(f"{name} must be non-negative, got {v!r}")
    return v


def uniform_sample_time(t: np.ndarray, error: type[Exception] = ParameterError) -> float:
    """Mean sample interval (s) of a time vector (N,), checked strictly increasing and uniform.

    Raises `error` (a subclass of ours) naming the first offending sample otherwise.
    """
    if t.size < 2:
        raise error(f"a time vector needs at least 2 samples, got {t.size}")
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.flatnonzero(dt <= 0)[0])
        raise error(f"time must increase: t[{k + 1}] = {float(t[k + 1])!r} <= t[{k}] = {float(t[k])!r}")
    med = float(np.median(dt))
    worst = int(np.argmax(np.abs(dt - med)))
    if abs(dt[worst] - med) > UNIFORM_RTOL * med:
        raise error(f"time is not uniformly sampled: interval t[{worst + 1}] - t[{worst}] = {float(dt[worst])!r} s "
                    f"against a median of {med!r} s (tolerance {UNIFORM_RTOL:.0%})")
    return float((t[-1] - t[0]) / (t.size - 1))


def require_in_range(name: str, value: float, low: float, high: float,
                     error: type[Exception] = ParameterError, unit: str = "") -> float:
    """Return `value` as a float, or raise `error` naming `name` when it is not a finite number
    within ``[low, high]`` (in `unit`, shown in the message)."""
    v = require_finite(name, value, error)
    if not low <= v <= high:
        raise error(f"{name} must be within [{low:g}, {high:g}]{' ' + unit if unit else ''}, got {v!r}")
    return v


def require_count(name: str, value: Any, low: int, high: int, error: type[Exception] = ParameterError) -> int:
    """Return `value` as an int, or raise `error` naming `name` when it is not an integer within
    ``[low, high]``: the check to make on any size before allocating for it."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if not (isinstance(value, (float, np.floating)) and float(value).is_integer()):
            raise error(f"{name} must be an integer, got {value!r}")
    n = int(value)
    if not low <= n <= high:
        raise error(f"{name} must be an integer within [{low}, {high}], got {n}")
    return n


def require_sample_time(Ts: float, error: type[Exception] = ParameterError, name: str = "sample time") -> float:
    """Return the sample time `Ts` (s) when plausible (:data:`SAMPLE_TIME_RANGE`), or raise
    `error` saying which unit the time was likely given in; `name` labels it."""
    v = require_positive(name, Ts, error)
    low, high = SAMPLE_TIME_RANGE
    if v >= high:
        raise error(f"{name} {v:g} s is implausibly long (expected {low:g} s <= Ts < {high:g} s): is the time in "
                    f"ms? Give its unit (e.g. --units t=ms, or units={{'t': 'ms'}})")
    if v < low:
        raise error(f"{name} {v:g} s is implausibly short (expected {low:g} s <= Ts < {high:g} s): is the time in "
                    f"µs or not in seconds? Convert it to s or ms")
    return v


def require_covariance(cov: np.ndarray, name: str = "cov", error: type[Exception] = ParameterError) -> np.ndarray:
    """Return the finite square matrix `cov` (p, p) when it is a covariance: symmetric and
    positive semidefinite within :data:`COVARIANCE_RTOL` of its largest entry; else raise
    `error` naming `name` and by how much it fails."""
    scale = max(float(np.max(np.abs(cov), initial=0.0)), 1e-300)
    asymmetry = float(np.max(np.abs(cov - cov.T), initial=0.0))
    if asymmetry > COVARIANCE_RTOL * scale:
        raise error(f"{name} must be symmetric, got max |{name} - {name}'| = {asymmetry:.3g}")
    smallest = float(np.linalg.eigvalsh(0.5 * (cov + cov.T)).min(initial=0.0))
    if smallest < -COVARIANCE_RTOL * scale:
        raise error(f"{name} must be positive semidefinite, got smallest eigenvalue {smallest:.3g}")
    return cov
