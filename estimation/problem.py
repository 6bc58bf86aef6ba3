"""The least-squares problem as one CasADi graph: residuals, gaps and their exact Jacobians.

Decision vector ``w = [theta / theta_scale, s_1 / state_scale, s_2 / state_scale, ...]``:
the free model parameters, then the initial state of every shooting segment of every
experiment, each divided by a typical size so that every entry is O(1) (parameters by their
start value, positions by 1 cm, velocities by 0.1 m/s). Each segment is simulated from its
initial state with the one-sample RK4 map of :func:`lfjc_opt.integrate.rk4_sample` chained by
``mapaccum``; the residual is ``(C x_k - y_k) / sigma`` for every sample and measured output,
and the gap ``(x_end_j - s_{j+1}) / state_scale`` joins consecutive segments (multiple
shooting; single shooting has one segment per experiment and no gaps).

The graph takes the logged data and the scales as inputs, so one build serves every log of
the same layout: :func:`compiled` caches it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca

from lfjc_opt.integrate import rk4_sample
from lfjc_opt.model import MODEL_PARAMETERS, STATE_NAMES

__all__ = ["Layout", "Structure", "Compiled", "compiled", "segment_starts"]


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
    experiment of its own.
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
    their inverse noise levels.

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
def compiled(structure: Structure) -> Compiled:
    """Build (once per structure) the residual, Jacobian and trajectory Functions."""
    s = structure
    ns = len(s.state_free)
    step = rk4_sample(s.layouts[0].Ts, s.substeps, s.input, clamp_cart=s.clamp, v_coulomb=s.v_coulomb)
    w = ca.MX.sym("w", s.n_w)
    p_base = ca.MX.sym("p_base", len(MODEL_PARAMETERS))
    theta_scale = ca.MX.sym("theta_scale", s.n_theta)
    state_scale = ca.MX.sym("state_scale", ns)
    theta = w[:s.n_theta] * theta_scale
    p = ca.vertcat(*[theta[s.free.index(i)] if i in s.free else p_base[i] for i in range(len(MODEL_PARAMETERS))])
    data_inputs, residuals, gaps, trajectories = [], [], [], []
    accumulators: dict[tuple[float, int], ca.Function] = {}
    offset = s.n_theta
    for e, lay in enumerate(s.layouts):
        u = ca.MX.sym(f"u_{e}", 1, lay.n)
        y = ca.MX.sym(f"y_{e}", len(lay.rows), lay.n)
        iw = ca.MX.sym(f"iw_{e}", len(lay.rows))
        data_inputs += [u, y, iw]
        nodes = []
        for _ in lay.starts:
            free_part = w[offset:offset + ns] * state_scale
            offset += ns
            nodes.append(ca.vertcat(*[free_part[s.state_free.index(i)] if i in s.state_free else 0
                                      for i in range(len(STATE_NAMES))]))
        step_e = step if lay.Ts == s.layouts[0].Ts else rk4_sample(
            lay.Ts, s.substeps, s.input, clamp_cart=s.clamp, v_coulomb=s.v_coulomb)
        columns = []
        ends = lay.starts[1:] + (lay.n - 1,)
        for j, (k0, k1) in enumerate(zip(lay.starts, ends)):
            key = (lay.Ts, k1 - k0)
            if key not in accumulators:
                accumulators[key] = step_e.mapaccum(k1 - k0)
            traj = accumulators[key](nodes[j], u[:, k0:k1], p)
            if j + 1 < len(nodes):
                columns += [nodes[j], traj[:, :-1]]
                if s.continuity:
                    gaps.append((traj[list(s.state_free), -1] - nodes[j + 1][list(s.state_free)]) / state_scale)
            else:
                columns += [nodes[j], traj]
        X = ca.horzcat(*columns)
        trajectories.append(X)
        residuals.append(ca.vec(ca.diag(iw) @ (X[list(lay.rows), :] - y)))
    r = ca.vertcat(*residuals)
    g = ca.vertcat(*gaps) if gaps else ca.MX(0, 1)
    J = ca.jacobian(r, w)
    inputs = [w, p_base, theta_scale, state_scale] + data_inputs
    opts = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O1"], "verbose": False}} if s.jit else {}
    return Compiled(
        residuals=ca.Function("residuals", inputs, [r, g], opts),
        jacobians=ca.Function("jacobians", inputs, [r, J.T @ J, J.T @ r, g, ca.jacobian(g, w)], opts),
        trajectories=ca.Function("trajectories", inputs, trajectories),
    )
