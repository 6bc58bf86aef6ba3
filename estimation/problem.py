"""The least-squares problem as one CasADi graph: residuals, gaps and their exact Jacobians.

Decision vector ``w = [theta / theta_scale, s_1 / state_scale, s_2 / state_scale, ...]``:
the free model parameters, then the initial state of every shooting segment of every
experiment, each divided by a typical size so that every entry is O(1) (parameters by their
start value, positions by 1 cm, velocities by 0.1 m/s). Each segment is simulated from its
initial state with the one-sample RK4 map of :func:`lfjc_opt.integrate.rk4_sample` chained by
``mapaccum``; the residual is ``(C x_k - y_k) / sigma`` for every sample and measured output,
and the gap ``(x_end_j - s_{j+1}) / state_scale`` joins consecutive segments (multiple
shooting; single shooting has one segment per experiment and no gaps).

The exact Jacobian comes from forward sensitivities: one SX Function steps the state and its
derivatives ``S = dx/d(theta, s_j)`` (4, n_theta + n_s) together,
``S⁺ = ∂x⁺/∂x S + [∂x⁺/∂theta, 0]`` (the derivative of the discrete RK4 map itself), and the
same ``mapaccum`` chains it; J and G are assembled from the propagated S. This is several
times cheaper than AD through the ``mapaccum`` graph (reverse or forward mode), which replays
the whole tower of calls per direction.

The graph takes the logged data and the scales as inputs, so one build serves every log of
the same layout: :func:`compiled` caches it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from lfjc_opt.integrate import rk4_sample
from lfjc_opt.model import MODEL_PARAMETERS, STATE_NAMES

from estimation.errors import EstimationError

__all__ = ["Layout", "Structure", "Compiled", "compiled", "segment_starts", "Bound"]

N_STATES = len(STATE_NAMES)
#: Longest single ``mapaccum`` (steps): CasADi 3.8 takes ten times longer to build one of
#: 10 000 steps or more (0.4 s against 0.04 s at 9 999), so longer segments chain pieces.
MAX_PIECE = 5000
COULOMB_PARAMETERS = ("Fcoul1", "Fcoul2")


@dataclass(frozen=True)
class Layout:
    """One experiment's layout: `n` samples every `Ts` s, segments starting at `starts`,
    the measured state rows `rows` (indices into ``xc, x2, dxc, dx2``)."""

    n: int
    Ts: float
    starts: tuple[int, ...]
    rows: tuple[int, ...]


@dataclass(frozen=True)
class Structure:
    """Everything that fixes the graph (the cache key).

    `free` and `state_free` index :data:`MODEL_PARAMETERS` and the state; `clamp` holds the
    IP02 cart still; without `continuity` the segments are not joined (no gaps): each is a short
    experiment of its own; without `coulomb` the Coulomb terms are left out of the graph (their
    entries of ``p_base`` are then ignored: for a rig without Coulomb friction, none free).
    """

    layouts: tuple[Layout, ...]
    free: tuple[int, ...]
    state_free: tuple[int, ...]
    substeps: int
    input: str
    clamp: bool
    v_coulomb: float
    jit: bool
    continuity: bool = True
    coulomb: bool = True

    @property
    def n_theta(self) -> int:
        """Number of free parameters."""
        return len(self.free)

    @property
    def n_w(self) -> int:
        """Length of the decision vector."""
        return self.n_theta + len(self.state_free) * sum(len(lay.starts) for lay in self.layouts)


@dataclass(frozen=True)
class Compiled:
    """The built CasADi Functions.

    Each takes ``(w, p_base[9], theta_scale, state_scale, u_1, y_1, iw_1, u_2, ...)`` with
    ``u_e`` (1, n_e) the input, ``y_e`` (ny_e, n_e) the measured outputs and ``iw_e`` (ny_e,)
    their inverse noise levels; every output is dense.

    residuals -> (r, g); jacobians -> (r, JᵀJ, Jᵀr, g, G) with J = dr/dw, G = dg/dw; trajectories -> (X_1 (4, n_1), ...).
    """

    residuals: ca.Function
    jacobians: ca.Function
    trajectories: ca.Function


def segment_starts(n: int, length: int | None) -> tuple[int, ...]:
    """Start indices of shooting segments of `length` samples over `n` samples (one if None).

    A last segment shorter than half a length is merged into the one before.
    """
    if length is None or length >= n - 1:
        return (0,)
    starts = list(range(0, n - 1, length))
    if len(starts) > 1 and (n - 1) - starts[-1] < max(length // 2, 1):
        starts.pop()
    return tuple(starts)


@lru_cache(maxsize=16)
def _sample_map(Ts: float, substeps: int, input: str, clamp: bool, v_coulomb: float, coulomb: bool) -> ca.Function:
    """The one-sample RK4 map ``F(x, u, p)``; without `coulomb` its Coulomb terms are zeroed
    symbolically, so SX drops them (a fifth of the sensitivity step's instructions) and every
    value is unchanged for a rig whose Coulomb terms are zero."""
    step = rk4_sample(Ts, substeps, input, clamp_cart=clamp, v_coulomb=v_coulomb)
    if coulomb:
        return step
    x, u, p = ca.SX.sym("x", N_STATES), ca.SX.sym("u"), ca.SX.sym("p", len(MODEL_PARAMETERS))
    without = ca.vertcat(*[0 if name in COULOMB_PARAMETERS else p[i] for i, name in enumerate(MODEL_PARAMETERS)])
    return ca.Function("F_no_coulomb", [x, u, p], [step(x, u, without)])


@lru_cache(maxsize=16)
def _sensitivity_step(step: ca.Function, free: tuple[int, ...], n_s: int) -> ca.Function:
    """``Fs([x; vec S], u, p) -> [x⁺; vec S⁺]`` for the one-sample map `step`, where
    ``S = dx/d(p[free], s)`` (4, len(free) + n_s) and ``S⁺ = ∂x⁺/∂x S + [∂x⁺/∂p[free], 0]``."""
    x = ca.SX.sym("x", N_STATES)
    u = ca.SX.sym("u")
    p = ca.SX.sym("p", len(MODEL_PARAMETERS))
    S = ca.SX.sym("S", N_STATES, len(free) + n_s)
    x_next = step(x, u, p)
    forcing = ca.horzcat(ca.jacobian(x_next, p)[:, list(free)], ca.SX(N_STATES, n_s))
    S_next = ca.jacobian(x_next, x) @ S + forcing
    return ca.Function("Fs", [ca.vertcat(x, ca.vec(S)), u, p], [ca.vertcat(x_next, ca.vec(S_next))])


@lru_cache(maxsize=64)
def _accumulated(step: ca.Function, n: int) -> ca.Function:
    """`step` chained over `n` samples (built once per step and length)."""
    return step.mapaccum(n)


def _simulate(step: ca.Function, z0: ca.MX, u: ca.MX, p: ca.MX) -> ca.MX:
    """``[z_1, ..., z_L]`` of `step` from `z0` under the inputs `u` (1, L): ``mapaccum`` pieces
    of at most :data:`MAX_PIECE` steps, of (nearly) equal lengths so that one or two are built."""
    length = u.size2()
    pieces = -(-length // MAX_PIECE)
    columns, k = [], 0
    for i in range(pieces):
        n = length // pieces + (i < length % pieces)
        columns.append(_accumulated(step, n)(z0, u[:, k:k + n], p))
        z0, k = columns[-1][:, -1], k + n
    return ca.horzcat(*columns)


def _weighted(iw: ca.MX, rows: tuple[int, ...], X: ca.MX) -> ca.MX:
    """``vec(diag(iw) X[rows, :])``: the weighted measured rows, sample-major (the residuals' order)."""
    return ca.vec(ca.diag(iw) @ X[list(rows), :])


def _place(block: ca.MX, n_theta: int, offset: int, n_w: int) -> ca.MX:
    """A segment's Jacobian ``block`` (m, n_theta + n_s) in the columns of the whole decision
    vector: its first `n_theta` columns on the parameters, the rest on the node at `offset`."""
    m, n_s = block.size1(), block.size2() - n_theta
    return ca.horzcat(block[:, :n_theta], ca.MX(m, offset - n_theta), block[:, n_theta:],
                      ca.MX(m, n_w - offset - n_s))


@lru_cache(maxsize=16)
def compiled(structure: Structure) -> Compiled:
    """Build (once per structure) the residual, Jacobian and trajectory Functions."""
    s = structure
    ns, nt = len(s.state_free), s.n_theta
    nd, sf = nt + ns, list(s.state_free)
    w = ca.MX.sym("w", s.n_w)
    p_base = ca.MX.sym("p_base", len(MODEL_PARAMETERS))
    theta_scale = ca.MX.sym("theta_scale", nt)
    state_scale = ca.MX.sym("state_scale", ns)
    theta = w[:nt] * theta_scale
    p = ca.vertcat(*[theta[s.free.index(i)] if i in s.free else p_base[i] for i in range(len(MODEL_PARAMETERS))])
    column_scale = ca.diag(ca.vertcat(theta_scale, state_scale))  # d(theta, s) = column_scale dw
    embed = ca.DM.eye(N_STATES)[:, sf]  # a node's free entries -> the full state
    S0 = ca.densify(ca.vec(ca.horzcat(ca.DM(N_STATES, nt), embed)))  # dx0/d(theta, s)
    data_inputs, r_plain, r_aug, g_plain, g_aug, trajectories, J_rows, G_rows = ([] for _ in range(8))
    offset = nt
    for e, lay in enumerate(s.layouts):
        u = ca.MX.sym(f"u_{e}", 1, lay.n)
        y = ca.MX.sym(f"y_{e}", len(lay.rows), lay.n)
        iw = ca.MX.sym(f"iw_{e}", len(lay.rows))
        data_inputs += [u, y, iw]
        step = _sample_map(lay.Ts, s.substeps, s.input, s.clamp, s.v_coulomb, s.coulomb)
        sens = _sensitivity_step(step, s.free, ns)
        X_plain, X_aug = [], []
        ends = lay.starts[1:] + (lay.n - 1,)
        for j, (k0, k1) in enumerate(zip(lay.starts, ends)):
            node = embed @ (w[offset:offset + ns] * state_scale)
            traj = _simulate(step, node, u[:, k0:k1], p)
            Z = _simulate(sens, ca.vertcat(node, S0), u[:, k0:k1], p)
            keep = slice(None) if k1 == lay.n - 1 else slice(None, -1)  # the next node starts at k1
            X_plain += [node, traj[:, keep]]
            X_aug += [node, Z[:N_STATES, keep]]
            S = ca.horzcat(S0, Z[N_STATES:, keep])  # (4 nd, samples of this segment)
            J_seg = ca.horzcat(*[_weighted(iw, lay.rows, S[N_STATES * d:N_STATES * (d + 1), :]) for d in range(nd)])
            J_rows.append(_place(J_seg @ column_scale, nt, offset, s.n_w))
            if s.continuity and k1 < lay.n - 1:
                # gap (x_end[sf] / state_scale - w_next): dgap/dw = S_end[sf] column_scale / state_scale - [0 I]
                S_end = ca.reshape(Z[N_STATES:, -1], N_STATES, nd)[sf, :]
                G_rows.append(_place(ca.diag(1.0 / state_scale) @ S_end @ column_scale, nt, offset, s.n_w)
                              - _place(ca.MX.eye(ns), 0, offset + ns, s.n_w))
                w_next = w[offset + ns:offset + 2 * ns]
                g_plain.append(traj[sf, -1] / state_scale - w_next)
                g_aug.append(Z[sf, -1] / state_scale - w_next)
            offset += ns
        trajectories.append(ca.horzcat(*X_plain))
        y_w = ca.vec(ca.diag(iw) @ y)
        r_plain.append(_weighted(iw, lay.rows, trajectories[-1]) - y_w)
        r_aug.append(_weighted(iw, lay.rows, ca.horzcat(*X_aug)) - y_w)
    inputs = [w, p_base, theta_scale, state_scale] + data_inputs
    r, J = ca.vertcat(*r_aug), ca.vertcat(*J_rows)
    no_gaps = ca.MX(0, 1)
    opts = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O1"], "verbose": False}} if s.jit else {}
    return Compiled(
        residuals=ca.Function("residuals", inputs, [ca.vertcat(*r_plain), ca.vertcat(no_gaps, *g_plain)], opts),
        jacobians=ca.Function("jacobians", inputs, [ca.densify(v) for v in (
            r, J.T @ J, J.T @ r, ca.vertcat(no_gaps, *g_aug), ca.vertcat(ca.MX(0, s.n_w), *G_rows))], opts),
        trajectories=ca.Function("trajectories", inputs, trajectories),
    )


class Bound:
    """A :class:`Compiled` Function of ``(w, *fixed)`` as a function of `w` alone, evaluated in
    preallocated buffers through ``Function.buffer()`` (microseconds of overhead, where a plain
    call converts every input and output to and from DM).

    Parameters
    ----------
    function
        A Function with dense inputs and outputs.
    fixed
        Its inputs after `w`, copied once (column-major, as CasADi stores them).

    Calling it with `w` (n_w,) returns fresh arrays of its outputs, column vectors as 1-D.
    """

    def __init__(self, function: ca.Function, fixed: Sequence[np.ndarray]) -> None:
        self._w = np.zeros(function.nnz_in(0))
        # the buffer holds raw pointers: these arrays must live as long as it does
        self._args = [self._w] + [np.asarray(a, dtype=float).ravel(order="F") for a in fixed]
        self._outputs = [np.zeros(function.size_out(i), order="F") for i in range(function.n_out())]
        self._buffer, self._evaluate = function.buffer()
        for i, a in enumerate(self._args):
            if a.size != function.nnz_in(i):
                raise EstimationError(f"input {function.name_in(i)} of {function.name()}: expected "
                                      f"{function.nnz_in(i)} values, got {a.size}")
            self._buffer.set_arg(i, memoryview(a))
        for i, out in enumerate(self._outputs):
            self._buffer.set_res(i, memoryview(out.reshape(-1, order="F")))

    def __call__(self, w: np.ndarray) -> tuple[np.ndarray, ...]:
        """The outputs at `w` (n_w,)."""
        self._w[:] = w
        self._evaluate()
        return tuple(out[:, 0].copy() if out.shape[1] == 1 else out.copy() for out in self._outputs)
