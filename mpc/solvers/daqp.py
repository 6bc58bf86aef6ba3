"""DAQP through its own Python API: set up once, each step only the linear cost and the bounds
updated, warm-started from the previous step's active set.

DAQP (Arnström, Bemporad & Axehill, 2022) is a dual active-set solver for small dense QPs,
made for MPC: it returns the exact optimum of its final active set (no tolerance on
optimality beyond its primal feasibility tolerance), and its iterations are cheap rank-one
updates of a factorisation kept in C.

The QP is handed over in DAQP's own terms (:class:`DAQPForm`): rows that bound one input are
simple bounds, and each soft limit, which `mpc.qp` writes as a slack variable with two rows
(``a'c - s <= u``, ``a'c + s >= l``, ``s >= 0``, cost ``w s + ½ σ s²``), is one two-sided
*soft* row of DAQP with the same penalty (its ``w_soft`` = w, ``rho_soft`` = 1/σ). That is
the same problem with N variables instead of N + N per limit, and no slack rows: the
benchmark's S3 (rate limit, soft position limit) has 50 variables and 150 rows instead of
150 and 400.
"""

from __future__ import annotations

import time
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from lfjc_opt.lazy import lazy_import
from mpc.errors import SolverChoiceError
from mpc.qp.condensed import CondensedQP, unit_rows
from mpc.qp.serial import serial_matvec
from mpc.solvers.base import MAX_ITER, SOLVED, TIME_LIMIT, UNSOLVED, Backend, SolveResult, check_settings

daqp = lazy_import("daqp")

#: DAQP settings changed from its defaults: none (its defaults, primal tolerance 1e-6 and
#: up to 10 000 iterations, give the first move to ~1e-12 V on the benchmark's steps).
DAQP_SETTINGS: Mapping[str, Any] = MappingProxyType({})

#: DAQP exit flags that mean solved (optimal; optimal with soft constraints relaxed), and
#: those of its iteration and time limits.
SOLVED_FLAGS, _ITER_FLAG, _TIME_FLAG = (1, 2), -4, -7


def status_of(flag: int) -> int:
    """The package's status code (`mpc.solvers.base`) for DAQP's exit `flag`."""
    if flag in SOLVED_FLAGS:
        return SOLVED
    return MAX_ITER if flag == _ITER_FLAG else TIME_LIMIT if flag == _TIME_FLAG else UNSOLVED

_RANGES = {
    "iter_limit": ("int", 1, False), "cycle_tol": ("int", 0, False), "primal_tol": ("real", 0.0, False),
    "dual_tol": ("real", 0.0, False), "zero_tol": ("real", 0.0, False), "pivot_tol": ("real", 0.0, False),
    "progress_tol": ("real", 0.0, False), "sing_tol": ("real", 0.0, False),
    "refactor_tol": ("real", 0.0, False), "time_limit": ("real", 0.0, False),
    "rel_subopt": ("real", 0.0, False), "abs_subopt": ("real", 0.0, False),
}


#: DAQP's constraint flags (``sense``): in the active set, at its lower bound, soft.
ACTIVE, LOWER, SOFT = 1, 2, 8


def _simple_bound_prefix(A: np.ndarray) -> list[int]:
    """Rows of `A` (rows, nc) that bound variables 0, 1, … in turn (one unit entry each): the
    longest such prefix, as row indices."""
    unit, var = unit_rows(A)
    first: list[int] = []
    for j in range(A.shape[1]):
        rows = np.nonzero(unit & (var == j))[0]
        if rows.size == 0:
            break
        first.append(int(rows[0]))
    return first


#: Largest difference between the two rows of a soft pair, relative to the row's largest entry:
#: they come out of one matrix product as different rows, so they may differ in the last bits.
PAIR_TOL = 1e-12


def _same_rows(upper: np.ndarray, lower: np.ndarray) -> bool:
    """Whether each row of `upper` (k, nc) equals the same row of `lower` to :data:`PAIR_TOL`."""
    scale = np.maximum(np.abs(upper).max(axis=1, initial=0.0), np.abs(lower).max(axis=1, initial=0.0))
    return bool(np.all(np.abs(upper - lower).max(axis=1, initial=0.0) <= PAIR_TOL * scale))


class DAQPForm:
    """The condensed QP `qp` as DAQP takes it: the inputs c as variables, hard rows (simple
    bounds first), then one soft row per slack (see the module docstring).

    Attributes
    ----------
    H : (nc, nc)   A : (general rows, nc)   sense : (rows,) DAQP flags
    upper, lower : (rows,) indices of the QP rows whose u, l bound each DAQP row
    rho, w : (rows,) soft weights (1 and 0 on hard rows)
    """

    def __init__(self, qp: CondensedQP) -> None:
        nc = qp.n - qp.n_slack
        A = qp.A
        on_c, on_s = np.any(A[:, :nc] != 0, axis=1), np.any(A[:, nc:] != 0, axis=1)
        hard = np.nonzero(on_c & ~on_s)[0]
        prefix = [int(hard[i]) for i in _simple_bound_prefix(A[hard, :nc])]
        hard = np.array(prefix + [int(i) for i in hard if int(i) not in set(prefix)], dtype=np.intp)
        soft = np.nonzero(on_c & on_s)[0]
        slack = np.argmax(A[soft, nc:] != 0, axis=1) if soft.size else np.zeros(0, np.intp)
        coeff = A[soft, nc + slack]
        up_rows, lo_rows = np.empty(qp.n_slack, np.intp), np.empty(qp.n_slack, np.intp)
        up_rows[slack[coeff < 0]], lo_rows[slack[coeff > 0]] = soft[coeff < 0], soft[coeff > 0]
        if (np.bincount(slack, minlength=qp.n_slack) != 2).any() or not _same_rows(A[up_rows, :nc], A[lo_rows, :nc]):
            raise SolverChoiceError("the QP's soft rows do not come in pairs (a'c - s <= u, a'c + s >= l)")
        self.nc, self.n_bounds = nc, len(prefix)
        self.upper = np.concatenate([hard, up_rows])
        self.lower = np.concatenate([hard, lo_rows])
        self.H = qp.P[:nc, :nc]
        self.A = np.ascontiguousarray(A[self.upper, :nc][self.n_bounds:])
        self.sense = np.concatenate([np.zeros(hard.size), np.full(qp.n_slack, SOFT)]).astype(np.int32)
        sigma = np.diag(qp.P)[nc:]
        self.rho = np.concatenate([np.ones(hard.size), 1.0 / sigma]) if qp.n_slack else np.ones(hard.size)
        self.w = np.concatenate([np.zeros(hard.size), qp.q0[nc:]])
        self._rows_c = serial_matvec(A[up_rows, :nc])
        same = np.arange(A.shape[0])
        self._identity = self.upper.size == A.shape[0] and np.array_equal(self.upper, same) and \
            np.array_equal(self.lower, same)
        self._soft = slice(hard.size, hard.size + qp.n_slack)
        self.n = qp.n

    def bounds(self, l: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """DAQP's (blower, bupper) (rows,) for the QP's row bounds `l`, `u` (m,)."""
        if self._identity:
            return l, u
        return l[self.lower], u[self.upper]

    def z(self, c: np.ndarray, blower: np.ndarray, bupper: np.ndarray) -> np.ndarray:
        """The QP's z (n,): the inputs `c` (nc,) and each slack, the violation of its soft row
        for DAQP's bounds `blower`, `bupper` (rows,)."""
        if self.n == self.nc:
            return c
        r = self._rows_c(c)
        s = np.maximum(0.0, np.maximum(r - bupper[self._soft], blower[self._soft] - r))
        return np.concatenate([c, s])


class DAQPBackend(Backend):
    """DAQP set up once on `qp` in its own terms (see the module docstring).

    Parameters
    ----------
    qp : the QP (its P and A are fixed here).
    settings : DAQP settings (its ``Model.settings`` keys) overriding :data:`DAQP_SETTINGS`.
    time_limit : DAQP's ``time_limit`` (s) unless `settings` sets one; 0 or inf = none.

    Each solve starts from DAQP's own active set *and factorisation* of the previous solve
    (handing it a shifted active set as ``sense`` flags makes it factor the whole set again,
    and measured no faster). A solved result's ``y`` holds DAQP's multipliers, one per DAQP
    row in :class:`DAQPForm`'s order (> 0 active at the upper bound, < 0 at the lower, 0 inactive).

    Attributes
    ----------
    settings : every DAQP setting in effect (read-only): its defaults, then :data:`DAQP_SETTINGS`,
        the time limit and `settings`.
    """

    name = "daqp"

    def __init__(self, qp: CondensedQP, settings: Mapping[str, Any] | None = None,
                 time_limit: float = 0.0) -> None:
        merged = dict(DAQP_SETTINGS)
        merged["time_limit"] = float(time_limit) if np.isfinite(time_limit) else 0.0
        merged.update(settings or {})
        form = DAQPForm(qp)
        model = daqp.Model()
        blower, bupper = form.bounds(qp.l0, qp.u0)
        flag, _ = model.setup(form.H, np.zeros(form.nc), form.A, bupper.copy(), blower.copy(),
                              sense=form.sense.copy())
        if flag < 0:
            raise SolverChoiceError(f"DAQP rejected the QP at set-up (exit flag {flag})")
        valid = sorted(model.settings)
        unknown = sorted(set(merged) - set(valid))
        if unknown:
            raise SolverChoiceError(f"unknown DAQP setting(s) {unknown}; valid: {', '.join(valid)}")
        check_settings("DAQP", merged, _RANGES)
        model.settings = merged
        self.settings: Mapping[str, Any] = MappingProxyType(dict(model.settings))
        if qp.n_slack:
            model.soft_weights(rho_l=form.rho, rho_u=form.rho, w_l=form.w, w_u=form.w)
        self._model, self._form = model, form
        self._cold = form.sense.copy()
        self._sense: np.ndarray | None = None

    def hint(self, z: np.ndarray, y: np.ndarray | None = None) -> None:
        """The step was solved without DAQP (the unconstrained shortcut, optimum `z`, duals
        `y`): neither is used. DAQP keeps its own active set and factorisation for the next
        solve, which measured cheaper at the next reference change than starting it from the
        shortcut's (near-empty) set."""

    def forget(self) -> None:
        """Start the next solve from an empty active set."""
        self._sense = self._cold

    def solve(self, q: np.ndarray, l: np.ndarray, u: np.ndarray) -> SolveResult:
        """Update `q` (n,), `l`, `u` (m,) (and the warm active set), and solve."""
        start = time.perf_counter()
        form = self._form
        blower, bupper = form.bounds(l, u)
        f = q[:form.nc]
        if self._sense is None:
            self._model.update(f=f, bupper=bupper, blower=blower)
        else:
            self._model.update(f=f, bupper=bupper, blower=blower, sense=self._sense)
        c, _, flag, info = self._model.solve()
        iterations = int(info["iterations"])
        if flag not in SOLVED_FLAGS:
            self.forget()
            return SolveResult(None, status_of(flag), iterations, time.perf_counter() - start)
        self._sense = None
        z = form.z(np.asarray(c, dtype=float), blower, bupper)
        return SolveResult(z, SOLVED, iterations, time.perf_counter() - start, info["lam"])
