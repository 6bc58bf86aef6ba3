"""The least-squares problem as one CasADi graph: residuals, gaps and their exact Jacobians.

Decision vector ``w = [theta / theta_scale, s_1 / state_scale, s_2 / state_scale, ...]``:
the free model parameters, then the initial state of every shooting segment of every
experiment, each divided by a typical size so that every entry is O(1) (parameters by their
start value, positions by 1 cm, velocities by 0.1 m/s). Each segment is simulated from its
initial state with the rig's one-sample map (:func:`lfjc_opt.model.integrate.sample_step`: RK4, or the
stick-slip law's time-stepping step) chained by ``mapaccum``; the residual is ``(C x_k - y_k) / sigma`` for every sample and measured output,
and the gap ``(x_end_j - s_{j+1}) / state_scale`` joins consecutive segments (multiple
shooting; single shooting has one segment per experiment and no gaps). Segments that start
afresh (prediction windows, unjoined shooting) may be weighted, each by a data entry (0 leaves
out a window that touches a stop).

The exact Jacobian comes from forward sensitivities: one SX Function steps the state and its
derivatives ``S = dx/d(theta, s_j)`` (4, n_theta + n_s) together,
``S⁺ = ∂x⁺/∂x S + [∂x⁺/∂theta, 0]`` (the derivative of the discrete RK4 map itself), and gives
each sample's residual and its rows of Jᵀ; the same ``mapaccum`` chains it, so a segment's r and
Jᵀ come out stacked in sample order, and ``JᵀJ``, ``Jᵀr`` are sums over the segments of their
small blocks (placed at the segment's columns of w). This is several
times cheaper to build and to evaluate than CasADi's AD through the ``mapaccum`` (which
replays the tower of calls per direction), and gives the same values to rounding.

The graph takes the logged data and the scales as inputs, so one build serves every log of
the same layout: :func:`compiled` caches it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from estimation.errors import EstimationError
from lfjc_opt.lazy import lazy_import
from lfjc_opt.model.codegen import Evaluator
from lfjc_opt.model.codegen import compiled as native
from lfjc_opt.model.eom import MODEL_PARAMETERS, STATE_NAMES
from lfjc_opt.model.integrate import MAX_PIECE, StepTerms, accumulated, piece_lengths, sample_step

ca = lazy_import("casadi")

N_STATES = len(STATE_NAMES)
#: Scale (m) of a log's own spring-zero offset in the decision vector.
LOG_OFFSET_SCALE = 0.01
_X2_OFFSET = MODEL_PARAMETERS.index("x2_offset")


@dataclass(frozen=True)
class Layout:
    """One experiment's layout: `n` samples every `Ts` s, segments starting at `starts`,
    the measured state rows `rows` (indices into ``xc, x2, dxc, dx2``).

    Segments run up to the next start by default (a tiling of the log); with `stops` segment
    j covers samples ``starts[j] .. stops[j] - 1`` and may overlap the next (prediction
    windows). `tiles` then names the segments whose predictions, each up to the next tile's
    start (the last one to the end of the log), make the reported trajectory.
    """

    n: int
    Ts: float
    starts: tuple[int, ...]
    rows: tuple[int, ...]
    stops: tuple[int, ...] | None = None
    tiles: tuple[int, ...] | None = None

    @property
    def spans(self) -> tuple[tuple[int, int], ...]:
        """``(first, stop)`` samples of every segment."""
        stops = self.starts[1:] + (self.n,) if self.stops is None else self.stops
        return tuple(zip(self.starts, stops))

    @property
    def pieces(self) -> tuple[tuple[int, int, int], ...]:
        """``(segment, first, stop)`` of the pieces that make the reported trajectory (n samples)."""
        if self.tiles is None:
            return tuple((j, k0, k1) for j, (k0, k1) in enumerate(self.spans))
        firsts = [self.starts[j] for j in self.tiles]
        return tuple(zip(self.tiles, firsts, firsts[1:] + [self.n]))


@dataclass(frozen=True)
class Structure:
    """Everything that fixes the graph (the cache key).

    `free` and `state_free` index :data:`MODEL_PARAMETERS` and the state; `clamp` holds the
    IP02 cart still; without `continuity` the segments are not joined (no gaps): each is a short
    experiment of its own; `terms` fix the one-sample map (the friction law and which of its
    terms are in the graph; the values are ``p_base``'s); `offsets` says whether the spring or
    input offset is non-zero or free (the exact linear rollout has neither). With `weighted`
    every experiment takes a weight per segment, ``ww_e`` (segments,), that multiplies its
    residuals (0 leaves a segment out; segments must then start afresh: no continuity).
    With `node_data` every experiment takes its segments' initial states as data, ``x0_e``
    (4, segments), and the decision vector holds only their `state_free` entries (whose data
    entries are ignored): a prediction window started at measured positions. `log_offsets`
    (one flag per experiment, windows started at the data with no state entry free) gives the
    flagged experiments a spring zero of their own, ``x2_offset + delta_e`` with ``delta_e`` a
    decision entry after all others (scaled by :data:`LOG_OFFSET_SCALE`): the unknown initial
    spring deflection of positions rebuilt from velocities, which only the spring sees. `jit` compiles the
    per-sample step to C (:func:`compiled_step`): True or None (when a C compiler is found),
    False keeps it in CasADi's virtual machine.
    """

    layouts: tuple[Layout, ...]
    free: tuple[int, ...]
    state_free: tuple[int, ...]
    substeps: int
    input: str
    clamp: bool
    terms: StepTerms
    jit: bool | None
    continuity: bool = True
    offsets: bool = False
    node_data: bool = False
    log_offsets: tuple[bool, ...] = ()
    weighted: bool = False

    @property
    def n_theta(self) -> int:
        """Number of free parameters."""
        return len(self.free)

    @property
    def n_w(self) -> int:
        """Length of the decision vector."""
        nodes = sum(len(lay.starts) for lay in self.layouts)
        return self.n_theta + len(self.state_free) * nodes + sum(self.log_offsets)


@dataclass(frozen=True)
class Compiled:
    """The built CasADi Functions.

    Each takes ``(w, p_base[26], theta_scale, state_scale, u_1, y_1, iw_1, u_2, ...)`` with
    ``u_e`` (1, n_e) the input, ``y_e`` (ny_e, n_e) the measured outputs and ``iw_e`` (ny_e,)
    their inverse noise levels (then ``x0_e`` (4, segments) with `node_data`, and ``ww_e``
    (segments,) the segments' weights when `weighted`); every output is dense.

    residuals -> (r, g); jacobians -> (r, JᵀJ, Jᵀr, g, G) with J = dr/dw, G = dg/dw; trajectories -> (X_1 (4, n_1), ...);
    influence, after the data, takes ``D`` (n_w, n_theta) -> ``J D`` (m, n_theta), exact (the
    covariances' influence of each residual, :func:`estimation.results.uncertainty.influence`),
    None where the residuals have no such Function.
    """

    residuals: ca.Function
    jacobians: ca.Function
    trajectories: ca.Function
    influence: ca.Function | None = None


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


@lru_cache(maxsize=32)
def compiled_step(step: ca.Function, rows: tuple[int, ...], free: tuple[int, ...], n_s: int, sensitivities: bool,
                  jit: bool | None) -> ca.Function:
    """:func:`residual_step` compiled to C (:func:`lfjc_opt.model.codegen.compiled`, cached on
    disk) unless `jit` is False: the graph's whole cost is this function's evaluations."""
    return native(residual_step(step, rows, free, n_s, sensitivities), jit)


@lru_cache(maxsize=32)
def residual_step(step: ca.Function, rows: tuple[int, ...], free: tuple[int, ...], n_s: int,
                 sensitivities: bool) -> ca.Function:
    """One sample of the one-sample map `step` with its weighted residual, as SX.

    Plain: ``(x, u, y, iw, p) -> (x⁺, r, x)`` with ``r = iw (x[rows] - y)``. With
    `sensitivities`: ``([x; vec S], u, y, iw, p) -> ([x⁺; vec S⁺], r, Jᵀ)`` where
    ``S = dx/d(p[free], s)`` (4, len(free) + n_s), ``S⁺ = ∂x⁺/∂x S + [∂x⁺/∂p[free], 0]`` (the
    derivative of the discrete map itself) and ``Jᵀ = (diag(iw) S[rows])ᵀ`` (the residual's
    derivative, transposed so that the samples stack into Jᵀ's columns).
    """
    x, u, p = ca.SX.sym("x", N_STATES), ca.SX.sym("u"), ca.SX.sym("p", len(MODEL_PARAMETERS))
    y, iw = ca.SX.sym("y", len(rows)), ca.SX.sym("iw", len(rows))
    x_next, r = step(x, u, p), iw * (x[list(rows)] - y)
    if not sensitivities:
        return ca.Function("sample", [x, u, y, iw, p], [x_next, r, x])
    S = ca.SX.sym("S", N_STATES, len(free) + n_s)
    forcing = ca.horzcat(ca.jacobian(x_next, p)[:, list(free)], ca.SX(N_STATES, n_s))
    S_next = ca.jacobian(x_next, x) @ S + forcing
    return ca.Function("sample_sensitivities", [ca.vertcat(x, ca.vec(S)), u, y, iw, p],
                       [ca.vertcat(x_next, ca.vec(S_next)), r, (ca.diag(iw) @ S[list(rows), :]).T])


def _simulate(step: ca.Function, z0: ca.MX, u: ca.MX, y: ca.MX, iw: ca.MX, p: ca.MX) -> tuple[ca.MX, ca.MX, ca.MX]:
    """`step` (see :func:`residual_step`) over the samples of `u` (1, L) and `y` (ny, L) from
    `z0`: the state after the last one and the other two outputs stacked (columns per sample).
    Chains ``mapaccum`` pieces (:func:`lfjc_opt.model.integrate.piece_lengths`)."""
    first, second, k = [], [], 0
    for n in piece_lengths(u.size2()):
        Z, A, B = accumulated(step, n)(z0, u[:, k:k + n], y[:, k:k + n], iw, p)
        z0, k = Z[:, -1], k + n
        first.append(A)
        second.append(B)
    return z0, ca.horzcat(*first), ca.horzcat(*second)


def _entries(w: ca.MX, first: int, count: int) -> ca.MX:
    """``w[first:first + count]`` as a column (count, 1), also when `count` is 0 (CasADi gives an
    empty slice of a 1-entry vector as a row)."""
    return ca.reshape(w[first:first + count], count, 1)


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
    embed = ca.DM.eye(N_STATES)[:, sf]  # a node's free entries -> the full state
    S0 = ca.densify(ca.vec(ca.horzcat(ca.DM(N_STATES, nt), embed)))  # dx0/d(theta, s)
    column_scale = ca.diag(ca.vertcat(theta_scale, state_scale))  # d(theta, s) = column_scale dw
    data_inputs, r_plain, r_aug, g_plain, g_aug, trajectories, G_rows = ([] for _ in range(7))
    H, Jr = ca.MX(s.n_w, s.n_w), ca.MX(s.n_w, 1)
    D = ca.MX.sym("D", s.n_w, nt)  # directions of the influence J D
    JD = []
    offset = nt
    for e, lay in enumerate(s.layouts):
        u = ca.MX.sym(f"u_{e}", 1, lay.n)
        y = ca.MX.sym(f"y_{e}", len(lay.rows), lay.n)
        iw = ca.MX.sym(f"iw_{e}", len(lay.rows))
        data_inputs += [u, y, iw]
        if s.node_data:
            x0 = ca.MX.sym(f"x0_{e}", N_STATES, len(lay.starts))
            data_inputs.append(x0)
            base = x0 * ca.DM([[0.0 if i in sf else 1.0] for i in range(N_STATES)])
        if s.weighted:
            ww = ca.MX.sym(f"ww_{e}", len(lay.starts))
            data_inputs.append(ww)
        step = sample_step(lay.Ts, s.substeps, s.input, s.terms, clamp_cart=s.clamp)
        own = bool(s.log_offsets) and s.log_offsets[e]
        # windows started at the data: their sensitivities' columns (free_e) -> the columns of w
        free_e, p_e = s.free, p
        placed_e = ca.vertcat(ca.diag(theta_scale), ca.MX(s.n_w - nt, nt))
        if own:  # the log's own spring zero: p's x2_offset + delta_e, and its column of w
            free_e = s.free if _X2_OFFSET in s.free else s.free + (_X2_OFFSET,)
            column = s.n_w - sum(s.log_offsets) + sum(s.log_offsets[:e])
            p_e = ca.vertcat(p[:_X2_OFFSET], p[_X2_OFFSET] + w[column] * LOG_OFFSET_SCALE, p[_X2_OFFSET + 1:])
            own_column = ca.DM(s.n_w, len(free_e))
            own_column[column, free_e.index(_X2_OFFSET)] = LOG_OFFSET_SCALE
            placed_e = ca.horzcat(placed_e, ca.MX(s.n_w, len(free_e) - nt)) + own_column
        plain = compiled_step(step, lay.rows, free_e, ns, False, s.jit)
        augmented = compiled_step(step, lay.rows, free_e, ns, True, s.jit)
        S0_e = ca.densify(ca.vec(ca.horzcat(ca.DM(N_STATES, len(free_e)), embed)))
        nodes = []
        lengths = {k1 - k0 for k0, k1 in lay.spans}
        mapped = s.node_data and not ns and len(lengths) == 1 and max(lengths) <= MAX_PIECE
        if own and not mapped:
            raise EstimationError("a log's own spring zero needs prediction windows started at the data, of one length")
        if mapped:
            # windows started at the data, nothing of theirs free, all of one length: one mapped
            # call each for the residuals and the sensitivities (the same sums as window by window)
            length, pick = max(lengths), _gather(lay)
            U, Y = u @ pick, y @ pick
            # each sample's weights (ny, L W): the window's weight on each of its samples, or shared
            iws = iw @ ca.kron(ww.T, ca.DM.ones(1, length)) if s.weighted else iw
            R = accumulated(plain, length).map(len(lay.spans))(base, U, Y, iws, p_e)[1]
            _, R_aug, Jt = accumulated(augmented, length).map(len(lay.spans))(
                ca.vertcat(base, ca.repmat(S0_e, 1, len(lay.spans))), U, Y, iws, p_e)
            r_plain.append(ca.vec(R))
            r_aug.append(ca.vec(R_aug))
            H += placed_e @ (Jt @ Jt.T) @ placed_e.T
            Jr += placed_e @ (Jt @ ca.vec(R_aug))
            JD.append(Jt.T @ (placed_e.T @ D))
            nodes = [base[:, j] for j in range(len(lay.spans))]
        for j, (k0, k1) in enumerate(lay.spans if not nodes else ()):  # samples k0 .. k1 - 1
            node = embed @ (_entries(w, offset, ns) * state_scale)
            if s.node_data:
                node = node + base[:, j]
            nodes.append(node)
            y_seg = y[:, k0:k1]
            # the segment's derivatives d(theta, s_j) -> the columns of w they belong to
            placed = ca.DM(s.n_w, nd)
            placed[:nt, :nt] = ca.DM.eye(nt)
            placed[offset:offset + ns, nt:] = ca.DM.eye(ns)
            placed = placed @ column_scale
            iw_seg = iw * ww[j] if s.weighted else iw
            x_end, R, _ = _simulate(plain, node, u[:, k0:k1], y_seg, iw_seg, p)
            z_end, R_aug, Jt_seg = _simulate(augmented, ca.vertcat(node, S0), u[:, k0:k1], y_seg, iw_seg, p)
            r_plain.append(ca.vec(R))
            r_aug.append(ca.vec(R_aug))
            # JᵀJ and Jᵀr summed segment by segment: (nd, nd) blocks, never the (n_w, n) Jᵀ
            H += placed @ (Jt_seg @ Jt_seg.T) @ placed.T
            Jr += placed @ (Jt_seg @ ca.vec(R_aug))
            JD.append(Jt_seg.T @ (placed.T @ D))
            if s.continuity and j + 1 < len(lay.starts):
                # gap x_end[sf] / state_scale - w_next: dgap/dw = S_end[sf] placed / state_scale - [0 I 0]
                w_next = _entries(w, offset + ns, ns)
                g_plain.append(x_end[sf] / state_scale - w_next)
                g_aug.append(z_end[sf] / state_scale - w_next)
                S_end = ca.reshape(z_end[N_STATES:], N_STATES, nd)[sf, :]
                next_node = ca.DM(ns, s.n_w)
                next_node[:, offset + ns:offset + 2 * ns] = ca.DM.eye(ns)
                G_rows.append(ca.diag(1.0 / state_scale) @ S_end @ placed.T - next_node)
            offset += ns
        X = ca.horzcat(*[_simulate(plain, nodes[j], u[:, k0:k1], y[:, k0:k1], iw, p_e)[2] for j, k0, k1 in lay.pieces])
        trajectories.append(X)
    inputs = [w, p_base, theta_scale, state_scale] + data_inputs
    r = ca.vertcat(*r_aug)
    no_gaps = ca.MX(0, 1)
    return Compiled(
        residuals=ca.Function("residuals", inputs, [ca.vertcat(*r_plain), ca.vertcat(no_gaps, *g_plain)]),
        jacobians=ca.Function("jacobians", inputs, [ca.densify(v) for v in (
            r, H, Jr, ca.vertcat(no_gaps, *g_aug), ca.vertcat(ca.MX(0, s.n_w), *G_rows))]),
        trajectories=ca.Function("trajectories", inputs, trajectories),
        influence=ca.Function("influence", inputs + [D], [ca.densify(ca.vertcat(ca.MX(0, nt), *JD))]),
    )


def _gather(layout: Layout) -> ca.DM:
    """The sparse selection (n, L W) whose product with a row of the log's samples lays its
    W windows of L samples side by side (window j's sample i in column j L + i)."""
    length = layout.spans[0][1] - layout.spans[0][0]
    rows = [k0 + i for k0, _ in layout.spans for i in range(length)]
    return ca.DM(ca.Sparsity.triplet(layout.n, length * len(layout.spans), rows, list(range(len(rows)))), 1.0)


class Bound:
    """A :class:`Compiled` Function of ``(w, *fixed)`` as a function of `w` alone, evaluated in
    preallocated buffers (:class:`lfjc_opt.model.codegen.Evaluator`: microseconds of overhead,
    where a plain call converts every input and output to and from DM).

    Parameters
    ----------
    function
        A Function with dense inputs and outputs, or a numpy evaluation with the same calling
        convention (:class:`estimation.fitting.linear_rollout.LinearFunction`), called directly.
    fixed
        Its inputs after `w`, copied once.

    Calling it with `w` (n_w,) and any inputs after `fixed` returns fresh arrays of its
    outputs, column vectors as 1-D.
    """

    def __init__(self, function: ca.Function | Callable[..., tuple[np.ndarray, ...]],
                 fixed: Sequence[np.ndarray]) -> None:
        if not isinstance(function, ca.Function):
            self._direct, self._fixed = function, [np.asarray(a, dtype=float) for a in fixed]
            return
        self._direct, self._after = None, 1 + len(fixed)
        self._evaluator = Evaluator(function)
        for i, a in enumerate(fixed, start=1):
            a = np.asarray(a, dtype=float)
            if a.size != function.nnz_in(i):
                raise EstimationError(f"input {function.name_in(i)} of {function.name()}: expected "
                                      f"{function.nnz_in(i)} values, got {a.size}")
            self._evaluator.inputs[i][...] = a.reshape(self._evaluator.inputs[i].shape, order="F")

    def __call__(self, w: np.ndarray, *more: np.ndarray) -> tuple[np.ndarray, ...]:
        """The outputs at `w` (n_w,) with `more`, the inputs after the fixed ones."""
        if self._direct is not None:
            return self._direct(np.asarray(w, dtype=float), *self._fixed, *more)
        self._evaluator.inputs[0][:, 0] = w
        for buffer, a in zip(self._evaluator.inputs[self._after:], more):
            buffer[...] = np.asarray(a, dtype=float).reshape(buffer.shape, order="F")
        self._evaluator()
        return tuple(out[:, 0].copy() if out.shape[1] == 1 else out.copy() for out in self._evaluator.outputs)


def exact_influence(funcs: Compiled, fixed: Sequence[np.ndarray],
                    w: np.ndarray) -> Callable[[np.ndarray], np.ndarray] | None:
    """``D -> J D`` (m, p) at `w` (n_w,) for directions `D` (n_w, p = n_theta), from `funcs`'
    influence Function with the fixed inputs `fixed` (what
    :func:`estimation.results.uncertainty.robust_covariance` takes as `exact`); None when
    `funcs` has none (it then differences the residuals)."""
    if funcs.influence is None:
        return None
    bound = Bound(funcs.influence, fixed)
    return lambda D: np.reshape(bound(w, D)[0], (-1, np.shape(D)[1]))  # (m, 1) for one parameter, not (m,)
