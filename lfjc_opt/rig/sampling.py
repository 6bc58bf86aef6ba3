"""Rigs drawn around a nominal one: from a fit's covariance, from a box, with physical truncation.

A draw that is not a physical rig (a negative damping, a stiffness at or below zero, a mass
whose offset takes it to zero: anything :class:`lfjc_opt.Parameters` rejects) is *resampled*,
not clipped. Clipping would pile a finite share of the draws exactly on the bound (rigs with
``Beq2 = 0`` to the last digit) and change the spread; resampling draws from the distribution
conditioned on the physical region (a truncated normal, a box cut to the region), whose shape
near the bound is the honest one. When fewer than ``MIN_ACCEPTANCE`` of the draws are
physical the distribution says more about a wrong input than about the rig, and sampling stops
with an error instead of returning rigs from its far tail.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import fields
from typing import Any

import numpy as np

from lfjc_opt.checks import as_matrix, as_vector, require_count, require_covariance, require_finite
from lfjc_opt.errors import LfjcError, ParameterError
from lfjc_opt.rig.parameters import Parameters

__all__ = ["sample_parameters", "box_parameters"]

#: Names a sample may vary: every real-valued field of Parameters, and the derived masses
#: ``Mc`` and ``Mc2`` (applied through ``Mc_offset`` / ``Mc2_offset``, as a fit does).
SAMPLED_NAMES: tuple[str, ...] = tuple(f.name for f in fields(Parameters) if f.name != "n_extra_weights_LFJ") \
    + ("Mc", "Mc2")
#: Smallest share of physical draws before sampling gives up (see the module's docstring).
MIN_ACCEPTANCE = 0.01
#: Most rigs one call draws (each is a Parameters object of about 1 kB).
MAX_RIGS = 10_000_000
#: Largest seed (the bound `mpc.robustness` checks its seeds against).
MAX_SEED = 2**63 - 1
_OFFSETS = {"Mc": "Mc_offset", "Mc2": "Mc2_offset"}


def _count(n: int) -> int:
    return require_count("n (number of rigs)", n, 1, MAX_RIGS)


def with_values(base: Parameters, values: Mapping[str, float]) -> Parameters:
    """`base` with `values` applied: fields directly, ``Mc`` and ``Mc2`` through their offsets.

    Parameters
    ----------
    base
        The rig whose other fields are kept.
    values
        Name -> value in SI units (names from ``SAMPLED_NAMES``); ``Mc``/``Mc2`` (kg) set
        the total moving masses, so ``with_values(p, {"Mc": m}).Mc == m``.

    Returns
    -------
    Parameters

    Raises
    ------
    ParameterError
        An unknown name, a value that is not a number, a mass given both as total and as
        offset, or a non-physical value.
    """
    numbers = rig_values(values)
    changes: dict[str, float] = {k: v for k, v in numbers.items() if k not in _OFFSETS}
    for name, offset in _OFFSETS.items():
        if name in values:
            changes[offset] = getattr(base, offset) + (numbers[name] - getattr(base, name))
    return dataclasses.replace(base, **changes)


def rig_values(values: Mapping[str, Any]) -> dict[str, float]:
    """`values` (name -> value) as floats, checked to vary a rig: names from
    ``SAMPLED_NAMES`` (no mass both as total and as offset), values finite numbers (a bool or
    a string such as ``"160"`` is not one). Empty: the rig unchanged. Physical ranges are the
    rig's own check (:class:`Parameters`).

    Raises
    ------
    ParameterError
        Naming the unknown key (with the valid ones) or the value that is not a number.
    """
    try:
        values = dict(values)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"rig values must map names to numbers, got {type(values).__name__}") from exc
    if values:
        _check_names(list(values))
    return {k: require_finite(k, v) for k, v in values.items()}


def sample_parameters(base: Parameters, names: Sequence[str], mean: Sequence[float], cov: np.ndarray,
                      n: int, seed: int) -> list[Parameters]:
    """`n` rigs with `names` drawn from the normal ``N(mean, cov)``, truncated to physical rigs.

    Parameters
    ----------
    base
        The rig that gives every field not in `names`.
    names
        The p varied quantities (from ``SAMPLED_NAMES``, e.g. a fit's free parameters).
    mean
        (p,) their means, SI units (e.g. a fit's estimates).
    cov
        (p, p) symmetric positive semidefinite covariance (units², e.g. a fit's covariance, or
        ``diag(stderr) @ correlation @ diag(stderr)``).
    n
        Number of rigs, >= 1.
    seed
        Seed of the generator: the same seed gives the same rigs.

    Returns
    -------
    list of Parameters
        `n` physical rigs; non-physical draws are resampled (see the module's docstring).

    Raises
    ------
    ParameterError
        Unknown or repeated names, `cov` not symmetric PSD, `n` < 1, or fewer than
        ``MIN_ACCEPTANCE`` of the draws physical.
    ShapeError
        `mean` or `cov` of the wrong shape.
    """
    names = _check_names(names)
    mu = as_vector(mean, len(names), "mean")
    factor = _factor(as_matrix(cov, (len(names), len(names)), "cov"))
    rng = np.random.default_rng(require_count("seed", seed, 0, MAX_SEED))
    return _accepted(base, names, lambda k: mu + rng.standard_normal((k, len(names))) @ factor.T, _count(n),
                     f"N(mean, cov) around {dict(zip(names, mu.tolist()))}")


def box_parameters(base: Parameters, spread: Mapping[str, float], n: int, seed: int) -> list[Parameters]:
    """`n` rigs drawn uniformly from a box of relative half-widths around `base`.

    Each named quantity is uniform in ``[v (1 - s), v (1 + s)]`` with v its value on `base`
    and s its `spread`, independently; draws outside the physical region are resampled.

    Parameters
    ----------
    base
        The nominal rig.
    spread
        Name -> relative half-width s >= 0 (0.05 = ±5 %); names from ``SAMPLED_NAMES``.
    n
        Number of rigs, >= 1.
    seed
        Seed of the generator.

    Returns
    -------
    list of Parameters

    Raises
    ------
    ParameterError
        Unknown names, a negative or non-finite spread, a spread around a nominal 0 (a relative
        box around 0 is empty: set the nominal first), `n` < 1, or too few physical draws.
    """
    names = _check_names(list(spread))
    s = as_vector([spread[k] for k in names], len(names), "spread")
    if np.any(s < 0.0):
        raise ParameterError(f"spread must be non-negative fractions, got {dict(spread)!r}")
    nominal = np.array([float(getattr(base, k)) for k in names])
    zero = [k for k, v in zip(names, nominal) if v == 0.0 and spread[k] > 0.0]
    if zero:
        raise ParameterError(f"a relative spread around a nominal value of 0 is empty: {zero}; "
                             "give the rig a non-zero nominal value first")
    rng = np.random.default_rng(require_count("seed", seed, 0, MAX_SEED))
    half = np.abs(nominal) * s
    return _accepted(base, names, lambda k: nominal + half * rng.uniform(-1.0, 1.0, (k, len(names))), _count(n),
                     f"the box {dict(zip(names, s.tolist()))} around {dict(zip(names, nominal.tolist()))}")


def _check_names(names: Sequence[str]) -> tuple[str, ...]:
    names = tuple(names)
    unknown = [k for k in names if k not in SAMPLED_NAMES]
    if unknown:
        raise ParameterError(f"cannot vary {unknown}; valid names: {', '.join(SAMPLED_NAMES)}")
    if len(set(names)) != len(names) or not names:
        raise ParameterError(f"names must be distinct and not empty, got {list(names)}")
    for total, offset in _OFFSETS.items():
        if total in names and offset in names:
            raise ParameterError(f"give {total} or {offset}, not both")
    return names


def _factor(cov: np.ndarray) -> np.ndarray:
    """F with ``F F' = cov`` (p, p), from the symmetric eigendecomposition (PSD allowed)."""
    w, V = np.linalg.eigh(0.5 * (require_covariance(cov) + cov.T))
    return V * np.sqrt(np.clip(w, 0.0, None))


def _accepted(base: Parameters, names: tuple[str, ...], draw: Callable[[int], np.ndarray], n: int,
              what: str) -> list[Parameters]:
    """The first `n` physical rigs among rows of ``draw(k)`` (k, p), in the order drawn."""
    rigs: list[Parameters] = []
    tried, limit = 0, math.ceil(n / MIN_ACCEPTANCE)
    while len(rigs) < n:
        if tried >= limit:
            raise ParameterError(f"only {len(rigs)} of {tried} draws from {what} are physical rigs "
                                 f"(under {MIN_ACCEPTANCE:.0%}); check the means and spreads")
        k = min(limit - tried, 2 * (n - len(rigs)) + 8)
        for row in draw(k):
            tried += 1
            try:
                rigs.append(with_values(base, dict(zip(names, row.tolist()))))
            except LfjcError:
                continue
            if len(rigs) == n:
                break
    return rigs
