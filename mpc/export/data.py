"""What the C code needs of an MPC and its Kalman filter, in the terms the C code uses.

Everything is computed from the controller's public attributes (``qp``, ``lqr``, ``limits``,
``u_max``, ``r_max``, ``N``, ``Ts``, ``shortcuts``, ``backend``) with the package's public
builders (:class:`mpc.solvers.daqp.DAQPForm`, :class:`mpc.qp.kkt.Certifier`,
:func:`mpc.qp.condensed.scalar_r`), as the controller builds them at construction, so the
arrays are bitwise those the Python step uses.

The C step works on ``p = [x (4), r, u_prev, d]`` (a constant target: the controller's
scalar-r maps). Per step it computes

    bupper  = bu0 + Bu p,  blower = bl0 + Bl p   (DAQP's rows: simple bounds, then general)
    [c; u0] = Cs p                               (the unconstrained minimiser, its first move)
    f       = Qf p                               (the solver's linear cost over the inputs c)

and after a solve the first move ``u0 = out_z[0] · c + out_s[0] · p`` (its variable set to the
bound of an active row that bounds it alone: the exact solution there, where the solver's
is off by its rounding); the plan's later moves
``u_k = out_z[k] · c + out_s[k] · p`` feed the shifted-plan fallback.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mpc.control.model import discretise
from mpc.control.weights import RIGID_REFERENCE
from mpc.errors import ExportError
from mpc.qp.condensed import scalar_r
from mpc.qp.kkt import PRIMAL_TOL, Certifier
from mpc.solvers.daqp import SOFT, DAQPBackend, DAQPForm

#: The exported timing trace: its length (s) and its target steps (m, each held 1 s).
TRACE_SECONDS = 4.0
TRACE_TARGET = (0.05, -0.05, 0.1, 0.0)


@dataclass(frozen=True)
class SparseMap:
    """A p-map M (rows, 7) kept as its nonzero columns `cols` and their `values` (rows,
    len(cols)): leaving out exact zeros leaves every sum as it is."""

    cols: tuple[int, ...]
    values: np.ndarray

    @staticmethod
    def of(M: np.ndarray) -> SparseMap:
        """The nonzero columns of `M` (rows, 7)."""
        cols = tuple(int(j) for j in np.nonzero(np.any(M != 0.0, axis=0))[0])
        return SparseMap(cols, np.ascontiguousarray(M[:, list(cols)]))


@dataclass(frozen=True)
class RowSegments:
    """A matrix (rows, cols) kept as the span of each row from its first to its last nonzero
    entry: row i holds ``pool[offset[i] : offset[i] + length[i]]`` from column ``start[i]`` on,
    zeros elsewhere. Rows whose spans hold the same values share them in `pool`: the condensed
    prediction's rows (the Markov parameters of a position, row k the first k + 1 of them in
    reverse) are the tails of the longest one, so a soft limit's N rows take N values, and a
    rate limit's rows (-1, 1) two."""

    pool: np.ndarray
    start: np.ndarray
    length: np.ndarray
    offset: np.ndarray

    @staticmethod
    def of(A: np.ndarray) -> RowSegments:
        """The segments of `A` (rows, cols); they give back `A` bit for bit (:meth:`dense`)."""
        nonzero = A != 0.0
        first = np.where(nonzero.any(axis=1), np.argmax(nonzero, axis=1), 0)
        last = np.where(nonzero.any(axis=1), A.shape[1] - 1 - np.argmax(nonzero[:, ::-1], axis=1), -1)
        length = np.maximum(last - first + 1, 0)
        pool, offset = b"", np.zeros(A.shape[0], dtype=int)
        for i in sorted(range(A.shape[0]), key=lambda i: -length[i]):   # longest first: the others are its tails
            span = np.ascontiguousarray(A[i, first[i]:first[i] + length[i]], dtype=np.float64).tobytes()
            at = pool.find(span)
            while at >= 0 and at % 8:                                   # only whole doubles match
                at = pool.find(span, at + 1)
            if at < 0:
                at, pool = len(pool), pool + span
            offset[i] = at // 8
        segments = RowSegments(np.frombuffer(pool, dtype=np.float64).copy(), first.astype(int), length.astype(int),
                               offset)
        if not np.array_equal(segments.dense(A.shape[1]), A):
            raise ExportError("the general rows do not read back from their segments")  # pragma: no cover
        return segments

    def dense(self, cols: int) -> np.ndarray:
        """The matrix (rows, `cols`) the segments hold."""
        out = np.zeros((self.start.size, cols))
        for i, (j, n, o) in enumerate(zip(self.start, self.length, self.offset)):
            out[i, j:j + n] = self.pool[o:o + n]
        return out


@dataclass(frozen=True)
class ControllerData:
    """The exported controller's constants.

    nc: DAQP variables (the inputs c); m: DAQP rows, of which the first ms bound c_0 …
    c_{ms-1}; ns: soft rows; N: horizon (samples); Ts: sample time (s). Shapes: H (nc, nc),
    A (m - ms, nc), sense, rho, w, bu0, bl0 (m,), Qf (nc, 7), Bu, Bl (m, 7), Cs (nc + 1, 7),
    out_z (N, nc), out_s (N, 7), K (4,). Limits in V (u_max, du_max per sample: inf = none)
    and m (r_max: inf = none).
    """

    N: int
    Ts: float
    nc: int
    m: int
    ms: int
    ns: int
    H: np.ndarray
    A: np.ndarray
    sense: np.ndarray
    rho: np.ndarray
    w: np.ndarray
    settings: dict[str, float | int]
    Qf: SparseMap
    bu0: np.ndarray
    Bu: SparseMap
    bl0: np.ndarray
    Bl: SparseMap
    shortcuts: bool
    Cs: np.ndarray
    primal_tol: float
    out_z: np.ndarray
    out_s: np.ndarray
    K: np.ndarray
    u_max: float
    du_max: float
    r_max: float
    notes: list[str] = field(default_factory=list)

    @property
    def first_move_rows(self) -> tuple[int, ...]:
        """The hard rows that bound the first move's variable alone, with coefficient 1 (its
        simple bound, a rate row from the previous command): where one is active, the solved
        variable is its bound exactly. Empty where the first move is not one variable (``u0 =
        c_j + OUT_S[0] p``)."""
        z0 = self.out_z[0]
        support = np.flatnonzero(z0)
        if support.size != 1 or z0[support[0]] != 1.0:
            return ()
        j = int(support[0])
        general = [self.ms + i for i, row in enumerate(self.A)
                   if not self.sense[self.ms + i] & SOFT and row[j] == 1.0 and np.count_nonzero(row) == 1]
        return tuple(([j] if j < self.ms and not self.sense[j] & SOFT else []) + general)

    @property
    def out_z_identity(self) -> bool:
        """Whether the plan's moves are the inputs c themselves (no prestabilisation)."""
        return bool(np.array_equal(self.out_z, np.eye(self.N, self.nc)))


@dataclass(frozen=True)
class EstimatorData:
    """A steady-state Kalman filter, ``z += L (y - z[:2])`` then ``z = A z + B u``: A (nz, nz),
    B (nz,), L (nz, 2), nz = 4, or 5 with the input `disturbance` state."""

    A: np.ndarray
    B: np.ndarray
    L: np.ndarray
    disturbance: bool


def controller_data(controller: Any) -> ControllerData:
    """The constants of `controller` (an :class:`mpc.MPC` on DAQP) for the C code.

    Raises
    ------
    ExportError
        Another solver than DAQP, or a QP the C step does not cover (a constant linear cost on
        the inputs, a plan that depends on the slacks).
    """
    backend = getattr(controller, "backend", None)
    if not isinstance(backend, DAQPBackend):
        raise ExportError("only an MPC solved by DAQP can be exported as C, got solver="
                          f"{getattr(controller, 'solver', None)!r}")
    settings = dict(backend.settings)
    notes = []
    if controller.realtime and math.isfinite(controller.deadline):
        notes.append(f"The Python controller's deadline ({1e3 * controller.deadline:g} ms per step, DAQP's "
                     "time_limit in real-time mode) is not exported: the C step has no clock, its solver stops at iter_limit = "
                     f"{settings['iter_limit']} iterations, and only a failed solve takes the fallback.")
    settings["time_limit"] = 0.0
    qp = controller.qp
    form = DAQPForm(qp)
    nc = form.nc
    if np.any(qp.q0[:nc] != 0.0):
        raise ExportError("the QP has a constant linear cost on the inputs, which the C step does not add")
    if np.any(qp.out_z[:, nc:] != 0.0):
        raise ExportError("the plan depends on the slacks, which the C step does not keep")
    if not np.array_equal(controller.x_ref, RIGID_REFERENCE) or controller.u_ref != 0.0:
        raise ExportError(f"the C step's LQR fallback holds the load-cart target (x_ref = [r, r, 0, 0]); this "
                          f"controller's reference {controller.reference_row.tolist()} holds x_ref = "
                          f"{controller.x_ref.tolist()} r: give reference='x2' (or 'xc') to export it")
    Qs, Ls, Us, out_s = scalar_r(qp.Qp), scalar_r(qp.Lp), scalar_r(qp.Up), scalar_r(qp.out_p)
    du = controller.limits.du_max
    return ControllerData(
        N=controller.N, Ts=controller.Ts, nc=nc, m=form.sense.size, ms=form.n_bounds,
        ns=int(np.count_nonzero(form.sense & SOFT)), H=np.ascontiguousarray(form.H), A=form.A,
        sense=form.sense.astype(int), rho=np.asarray(form.rho, dtype=float), w=np.asarray(form.w, dtype=float),
        settings=settings, Qf=SparseMap.of(Qs[:nc]), bu0=qp.u0[form.upper], Bu=SparseMap.of(Us[form.upper]),
        bl0=qp.l0[form.lower], Bl=SparseMap.of(Ls[form.lower]), shortcuts=controller.shortcuts,
        Cs=Certifier(qp).minimiser_map(Qs, qp.out_z[0], out_s[0]), primal_tol=PRIMAL_TOL,
        out_z=np.ascontiguousarray(qp.out_z[:, :nc]), out_s=out_s, K=controller.lqr.K.reshape(4).copy(),
        u_max=float(controller.u_max), du_max=math.inf if du is None else float(du),
        r_max=float(controller.r_max), notes=notes)


def estimator_data(estimator: Any, Ts: float) -> EstimatorData:
    """The constants of `estimator` (a :class:`mpc.KalmanFilter`) run at the controller's
    sample time `Ts` (s).

    Raises
    ------
    ExportError
        A filter at another sample time, or one that does not measure the two positions of
        the 4-state model (plus a disturbance).
    """
    if not all(hasattr(estimator, a) for a in ("A", "B", "C", "L", "Ts", "disturbance")):
        raise ExportError(f"the estimator must be an mpc.KalmanFilter, got {type(estimator).__name__}")
    if abs(estimator.Ts - Ts) > 1e-12 * Ts:
        raise ExportError(f"the estimator's Ts = {estimator.Ts} s differs from the controller's {Ts} s")
    nz = estimator.A.shape[0]
    C = np.zeros((2, nz))
    C[0, 0] = C[1, 1] = 1.0
    if nz not in (4, 5) or not np.array_equal(estimator.C, C) or estimator.L.shape != (nz, 2):
        raise ExportError("the estimator must measure the two positions of a 4-state model (plus a disturbance)")
    return EstimatorData(A=np.ascontiguousarray(estimator.A), B=estimator.B[:, 0].copy(),
                         L=np.ascontiguousarray(estimator.L), disturbance=bool(estimator.disturbance))


def bench_trace(controller: Any) -> np.ndarray:
    """A closed-loop trace for the exported timing harness: (K, 5) records ``[x (4), r]`` (m,
    m/s; m), K = :data:`TRACE_SECONDS` / Ts, from rest with the target stepping through
    :data:`TRACE_TARGET` (clipped to ±r_max), each held for a second.

    The states are those of the controller's own linear model (its ``model`` discretised at its
    Ts: for an NMPC the frictionless one) driven by its fallback law, the LQR saturated at
    ±u_max and rate-limited to du_max: a loop computed without stepping (or changing) the
    controller (an :class:`mpc.MPC` or :class:`mpc.NMPC`), whose target steps saturate the
    input and put the harness's controller through its active sets.
    """
    disc = discretise(controller.model, controller.Ts)
    Ad, Bd, K = disc.Ad, disc.Bd[:, 0], controller.lqr.K.reshape(4)
    u_max, r_max = float(controller.u_max), float(controller.r_max)
    du = math.inf if controller.limits.du_max is None else float(controller.limits.du_max)
    n = int(round(TRACE_SECONDS / controller.Ts))
    per_target = max(1, int(round(1.0 / controller.Ts)))
    trace, x, u = np.zeros((n, 5)), np.zeros(4), 0.0
    for k in range(n):
        r = min(max(TRACE_TARGET[(k // per_target) % len(TRACE_TARGET)], -r_max), r_max)
        trace[k, :4], trace[k, 4] = x, r
        lqr = -float(K @ (x - np.array([r, r, 0.0, 0.0])))
        u = min(max(lqr, u - du, -u_max), u + du, u_max)
        x = Ad @ x + Bd * u
    return trace
