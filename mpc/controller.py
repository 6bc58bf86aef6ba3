"""The MPC: a condensed QP built once, solved each sample by OSQP (or a qpsolvers backend).

Why condensed: with the states eliminated, the default problem at N = 50 has 50 variables and
50 box rows, and OSQP factors its KKT matrix once at set-up. The sparse form (254 states and
inputs, 204 equality rows plus 50 box rows), set up once with the same tolerances, measured
1.6 ms median per step at N = 50 on the benchmark's closed loop and missed the exact first
move by 2e-3 V, against 0.3 ms and 1.5e-4 V for the condensed QP on the same constrained
steps (`benchmarks/mpc_step.py`); its equality rows are also what makes ADMM ill-conditioned
at small Ts. The condensed P is dense (N²/2 entries), which would only lose for horizons in
the several hundreds.

Per step: the parameter vector ``p = [x, r, u_prev, d]`` is written into a preallocated array
and q (and l, u when they depend on it) are one matrix-vector product each. Before OSQP runs,
`mpc.activeset` tries the exact answers that a KKT check certifies, on every row of the QP
(voltage, rate, soft position and deflection rows): the unconstrained minimiser (the LQR
move, most steady-state steps), the previous step's active set shifted by one step, a few
primal-dual updates from it, then a primal active-set method from the shifted plan. Only
when none reaches a KKT point does OSQP run, warm-started with its previous primal and dual
solution shifted by one step. Measured on the closed loop of ``simulate_closed_loop`` (N =
50, 4 s, this 2-core machine): the voltage, rate (0.5 V/sample) and 30 mm deflection limits
never needed OSQP (median step ~60 µs); a binding ±0.3 m limit with the target beyond it
(both carts held on it: a degenerate optimum) needed hundreds of active-set changes per step
(median ~0.1 s, no fallback), as slow as OSQP there, which hit max_iter on most of them.
"""

from __future__ import annotations

import math
import time
from typing import Any, Mapping

import numpy as np

from lfjc_opt.validation import require_finite, require_positive

from mpc.backends import SOLVED, SolveResult, make_backend
from mpc.activeset import ActiveSet
from mpc.errors import StepInputError, WeightError
from mpc.lqr import LQRGain, _gain, _u_max
from mpc.model import check_weights, discretise
from mpc.qp import NX, Limits, build_qp, scalar_r
from mpc.stats import MPCStats, StatsRecorder
from mpc.weights import DEFAULT_Q, DEFAULT_R, reference_state, validated_state

__all__ = ["MPC", "REFERENCE_MARGIN"]

#: With soft position limits, targets are held this far (m) inside ±x_max: a target on or
#: beyond the limit makes the optimum degenerate (both carts resting on the limit rows), which
#: costs the active-set and OSQP solvers hundreds of iterations per step for no change in
#: behaviour worth having (the carts stop 1 mm inside the limit instead of on it).
REFERENCE_MARGIN = 1e-3


class MPC:
    """Linear MPC of the IP02 + LFJC-E rig with voltage limits.

    Each `step` solves, for the current state x and load-cart target r,

        minimise   sum_{k=0}^{N-1} (x_k - x_ref)' Q (x_k - x_ref) + R u_k²  +  (x_N - x_ref)' P (x_N - x_ref)
        subject to x_{k+1} = Ad x_k + Bd u_k,  x_0 = x,  -u_max <= u_k <= u_max

    with ``x_ref = [r, r, 0, 0]``, (Ad, Bd) the exact ZOH model at `Ts` and P the DARE solution
    (so an unconstrained step equals the LQR), and returns u_0. Options add a reference
    trajectory, a hard input-rate limit and soft position / deflection limits (exact L1
    penalty on slacks, so the QP is always feasible). With an estimated input disturbance d
    the model input is ``u + d`` and the input cost ``R (u + d)²`` (offset-free tracking).

    Parameters
    ----------
    model
        A :class:`lfjc_opt.Parameters`, a voltage-input :class:`lfjc_opt.StateSpace`, or any
        object with a ``to_parameters()`` method returning Parameters (e.g. a FitResult of the
        estimation package; duck-typed, `mpc` does not import it).
    Ts
        Sample time (s), > 0.
    N
        Horizon (samples), >= 1.
    Q
        State weight (4, 4) symmetric PSD, or its diagonal (4,), over ``[xc, x2, dxc, dx2]``.
    R
        Voltage weight (1/V²), > 0.
    u_max
        Voltage limit (V), > 0; the model's ``v_max`` when None (10 V for a bare StateSpace).
    du_max
        Hard input-rate limit ``|u_k - u_{k-1}|`` per sample (V); None = off. u_{-1} is the
        previous command (0 after construction or `reset`).
    x_max
        Soft limit on both cart positions (m), e.g. the rig's ``x_safe`` = 0.3; None = off.
        Targets are then held :data:`REFERENCE_MARGIN` inside it (attribute `r_max`: the
        largest |target| tracked, in m; inf without soft position limits).
    deflection_max
        Soft limit on the spring deflection ``|xc - x2|`` (m); None = off.
    soft_weight
        L1 penalty per metre of soft-limit violation per step; exact when larger than the
        constraint's multiplier (the default 1e4 is for the default weights: a 30 mm
        deflection limit is held to 1e-6 m, where 1e3 let it reach 30.4 mm). A small
        quadratic term conditions the QP (:data:`mpc.qp.SOFT_QUADRATIC`). Soft limits make
        the QP much larger (N more variables and 2N dense rows per limit): at N = 50 with
        both limits a step took ~0.9 ms median with OSQP, up to ~0.1 s on rare steps.
    solver
        ``"osqp"`` (set up once, warm-started) or a qpsolvers name (``"daqp"``, ``"proxqp"``,
        ``"quadprog"``, ``"piqp"``, ``"clarabel"``) solving the same QP.
    solver_options
        OSQP settings overriding :data:`mpc.backends.OSQP_SETTINGS`, or the qpsolvers
        solver's keyword arguments.
    prestabilise
        Solve for ``c`` in ``u_k = -K (x_k - x_ref) + c_k`` (K the LQR gain) instead of the
        inputs: the same problem with P a multiple of the identity. ADMM then needs fewer
        iterations (median 25 vs 42 on the benchmark's constrained steps) but each costs about
        twice as much (A becomes dense), so it is off by default; see `mpc.qp`.
    shortcuts
        Before calling the solver, try the exact answers that a KKT check certifies
        (:mod:`mpc.activeset`): the unconstrained minimiser when feasible, and the shifted
        previous active set corrected by active-set updates, on every row (voltage, rate
        and soft limits). They return the exact optimum or decline,
        so they change speed, not results; False sends every step to the solver.
    stats_capacity
        Number of latest steps whose figures `stats` keeps (memory is allocated once).

    Raises
    ------
    WeightError
        Q not symmetric PSD, R <= 0, N < 1, Ts <= 0, u_max <= 0, du_max <= 0, a bad limit.
    ModelError
        An unusable model, or (Ad, Bd) not stabilisable.
    SolverChoiceError
        An unknown solver or invalid OSQP settings.
    """

    def __init__(self, model: Any, Ts: float = 0.01, N: int = 50, Q: Any = DEFAULT_Q,
                 R: float = DEFAULT_R, u_max: float | None = None, *, du_max: float | None = None,
                 x_max: float | None = None, deflection_max: float | None = None,
                 soft_weight: float = 1e4, solver: str = "osqp",
                 solver_options: Mapping[str, Any] | None = None, prestabilise: bool = False,
                 shortcuts: bool = True, stats_capacity: int = 10_000) -> None:
        if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 1:
            raise WeightError(f"N (horizon, samples) must be an integer >= 1, got {N!r}")
        disc = discretise(model, Ts)
        self.model = disc.model
        self.Ts, self.N = disc.Ts, int(N)
        self.Ad, self.Bd = disc.Ad, disc.Bd
        self.Q, self.R = check_weights(Q, R)
        self.u_max = _u_max(u_max, disc)
        self.limits = Limits(self.u_max, _optional_positive("du_max", du_max),
                             _optional_positive("x_max", x_max),
                             _optional_positive("deflection_max", deflection_max),
                             require_positive("soft_weight", soft_weight, WeightError))
        self.lqr: LQRGain = _gain(disc, self.Q, self.R)
        self.qp = build_qp(self.Ad, self.Bd, self.Q, self.R, self.lqr.P, self.N, self.limits,
                           prestabilise=self.lqr.K if prestabilise else None)
        self.solver = solver
        self._backend = make_backend(self.qp, solver, solver_options)
        self._stats = StatsRecorder(stats_capacity)
        # Per-step products, precomputed. With a scalar target the N + 1 target columns of
        # every p-map are summed: p_s = [x (4), r, u_prev, d].
        qp = self.qp
        self._Qp, self._Lp, self._Up, self._out_p = qp.Qp, qp.Lp, qp.Up, qp.out_p
        self._Qs, self._Ls, self._Us = scalar_r(qp.Qp), scalar_r(qp.Lp), scalar_r(qp.Up)
        self._out_s = scalar_r(qp.out_p)
        self._out_z0, self._out_p0, self._out_s0 = qp.out_z[0], qp.out_p[0], self._out_s[0]
        self._q0 = qp.q0 if qp.n_slack else None
        self._bounds_vary = bool(np.any(self._Ls[:, :-1]) or np.any(self._Us[:, :-1]))
        self._K = self.lqr.K.reshape(NX)
        self._du = self.limits.du_max if self.limits.du_max is not None else math.inf
        x_lim = self.limits.x_max
        self.r_max = math.inf if x_lim is None else max(x_lim - REFERENCE_MARGIN, 0.5 * x_lim)
        self._p = np.empty(qp.Qp.shape[1])
        self._ps = np.empty(NX + 3)
        self._active = ActiveSet(qp) if shortcuts else None
        self._hold_map = np.linalg.inv(qp.out_z[:, :self.N])
        self.reset()

    # ------------------------------------------------------------------ run time
    def reset(self) -> None:
        """Forget the previous command (u_prev = 0), the plan and the disturbance; keep stats."""
        self._u_prev = 0.0
        self._d_prev = 0.0
        self._plan_z: np.ndarray | None = None
        self._plan_p = self._ps
        self._plan_scalar = True
        self._plan_age = 0
        if self._active is not None:
            self._active.forget()

    def step(self, x: Any, r: Any = 0.0, d: float = 0.0) -> float:
        """The voltage to apply now (V), finite and within ±u_max.

        Parameters
        ----------
        x
            State ``[xc, x2, dxc, dx2]`` (4,) in m, m, m/s, m/s (measured or estimated).
        r
            Load-cart target (m): a scalar, or a trajectory ``r[k]`` for k = 0, 1, … steps
            ahead, length 1 to N + 1 (a shorter one holds its last value).
        d
            Estimated input disturbance (V), e.g. from :class:`mpc.KalmanFilter`; 0 = none.

        Raises
        ------
        StepInputError
            `x` not of shape (4,) or not finite, `r` not finite or too long, `d` not finite.
            Nothing is applied: the previous command is not reused silently.
        """
        start = time.perf_counter()
        x = validated_state(x)
        d = require_finite("d", d, StepInputError)
        if isinstance(r, float) or np.ndim(r) == 0:
            r0 = min(max(require_finite("r", r, StepInputError), -self.r_max), self.r_max)
            p = self._ps
            p[:NX] = x
            p[NX], p[NX + 1], p[NX + 2] = r0, self._u_prev, d
            Qm, Lm, Um, out_p0 = self._Qs, self._Ls, self._Us, self._out_s0
        else:
            p = self._p
            self._reference(r, p)
            r0 = p[NX]
            p[:NX] = x
            p[-2], p[-1] = self._u_prev, d
            Qm, Lm, Um, out_p0 = self._Qp, self._Lp, self._Up, self._out_p0
        l = u = None
        if self._bounds_vary or d != 0.0 or self._d_prev != 0.0:
            l = self.qp.l0 + Lm @ p
            u = self.qp.u0 + Um @ p
        lo = self.qp.l0 if l is None else l
        hi = self.qp.u0 if u is None else u
        q = Qm @ p
        if self._q0 is not None:
            q += self._q0
        found = self._active.solve(q, lo, hi, lambda: self._hold(p)) if self._active is not None else None
        if found is not None:
            self._backend.hint(*found)
            res = SolveResult(found[0], SOLVED, 0, 0.0)
        else:
            res = self._backend.solve(q, l, u)
        stats = self._stats
        cmd = float(self._out_z0 @ res.z + out_p0 @ p) if res.z is not None else math.nan
        if self._active is not None:
            if found is not None:
                self._active.keep()
            elif res.z is not None:
                self._active.remember(res.z, lo, hi, res.y)
            else:
                self._active.forget()
        if math.isfinite(cmd):
            self._plan_z, self._plan_p = res.z.copy(), p.copy()
            self._plan_scalar = p is self._ps
            self._plan_age = 0
            stats.solved += 1
        else:
            cmd = self._fallback(x, r0, d)
        lo, hi = max(-self.u_max, self._u_prev - self._du), min(self.u_max, self._u_prev + self._du)
        cmd = min(max(cmd, lo), hi)
        self._u_prev, self._d_prev = cmd, d
        stats.record(res.solve_time, time.perf_counter() - start, res.iterations, res.status)
        return cmd

    def _hold(self, p: np.ndarray) -> np.ndarray:
        """Input coordinates (N,) of the plan that holds the previous command, for `p`."""
        out_p = self._out_s if p is self._ps else self._out_p
        return self._hold_map @ (self._u_prev - out_p @ p)

    def _fallback(self, x: np.ndarray, r0: float, d: float) -> float:
        """The previous plan shifted by one step while it lasts, else the LQR (saturated later)."""
        self._plan_age += 1
        if self._plan_z is not None and self._plan_age < self.N:
            self._stats.fallback_shifted += 1
            return float(self._plan_row(self._plan_age))
        self._stats.fallback_lqr += 1
        u = -float(self._K @ (x - reference_state(r0))) - d
        return u if math.isfinite(u) else 0.0

    def _plan_row(self, k: int) -> float:
        """Input u_k (V) of the latest solved plan."""
        out_p = self._out_s if self._plan_scalar else self._out_p
        return float(self.qp.out_z[k] @ self._plan_z + out_p[k] @ self._plan_p)

    def _reference(self, r: Any, p: np.ndarray) -> None:
        """Write a trajectory `r` (1 to N + 1 values), padded with its last value, into p."""
        try:
            ra = np.asarray(r, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise StepInputError(f"r must be a number or a vector of targets (m), got {r!r}") from exc
        if not 1 <= ra.size <= self.N + 1:
            raise StepInputError(f"r must have 1 to N + 1 = {self.N + 1} values, got {ra.size}")
        if not np.all(np.isfinite(ra)):
            raise StepInputError(f"r must be finite (no NaN or inf), got {ra.tolist()!r}")
        np.clip(ra, -self.r_max, self.r_max, out=ra)
        p[NX:NX + ra.size] = ra
        p[NX + ra.size:NX + self.N + 1] = ra[-1]

    # ------------------------------------------------------------------ results
    @property
    def plan(self) -> np.ndarray | None:
        """The latest solved input plan u_0 … u_{N-1} (N,) in V, or None before a solve."""
        if self._plan_z is None:
            return None
        return np.array([self._plan_row(k) for k in range(self.N)])

    @property
    def stats(self) -> MPCStats:
        """Counts of solves and fallbacks, and the latest steps' times, iterations, statuses."""
        return self._stats.snapshot()

    def __repr__(self) -> str:
        return (f"MPC(N={self.N}, Ts={self.Ts}, u_max={self.u_max}, solver={self.solver!r}, "
                f"n={self.qp.n}, rows={self.qp.A.shape[0]})")


def _optional_positive(name: str, value: Any) -> float | None:
    return None if value is None else require_positive(name, value, WeightError)
