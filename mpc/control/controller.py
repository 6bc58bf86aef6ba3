"""The MPC: a condensed QP built once, solved each sample by DAQP (or OSQP, or a qpsolvers
backend) to its exact optimum, with a fallback ladder when a solve fails (or, in real-time
mode, is late). Offline (the default) a step's time is only counted, so its move depends on
its inputs alone.

Why condensed: with the states eliminated, the default problem at N = 50 has 50 variables and
50 box rows, which an active-set solver factors in C at each change of its active set; the
sparse form has 254 variables and 204 equality rows, whose conditioning hurts ADMM at small
Ts. Per step, the parameter vector ``p = [x, r, u_prev, d]`` is written into a preallocated
array and q, l, u are one matrix-vector product each (`mpc.qp`). Before the solver runs, the
unconstrained minimiser (the LQR move) is taken when it meets every row (`mpc.qp.kkt`): one
precomputed matrix-vector product and a check, exact. DAQP keeps its active set and
factorisation from one solve to the next; OSQP is warm-started with its previous primal-dual
solution shifted by one step and its answer made exact by certifying the active set of its
iterates (`mpc.solvers.osqp`). The products run on the calling thread (`mpc.qp.serial`).
"""

from __future__ import annotations

import math
import time
import warnings
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from lfjc_opt.checks import require_finite, require_positive
from lfjc_opt.errors import ParameterError, PlausibilityWarning
from lfjc_opt.rig.limits import Limits, StateLimit, state_row
from mpc.control.baseline import LQRGain, lqr_gain, voltage_limit
from mpc.control.fallback import (
    FallbackLadder,
    deadline_budget,
    optional_positive,
    realtime_mode,
)
from mpc.control.model import check_weights, discretise, plausibility_warnings, reference_equilibrium
from mpc.control.options import DEFAULT_SOLVER, MAX_HORIZON
from mpc.control.stats import MPCStats, StatsRecorder
from mpc.control.weights import (
    DEFAULT_Q,
    DEFAULT_R,
    reference_limit,
    reference_trajectory,
    validated_state,
)
from mpc.errors import MPCError, StepInputError, WeightError
from mpc.estimators.kalman import KalmanFilter
from mpc.qp.blocking import block_lengths
from mpc.qp.condensed import NX, build_qp, scalar_r
from mpc.qp.kkt import Certifier
from mpc.qp.serial import one_blas_thread, serial_matvec
from mpc.solvers.base import BACKEND_ERROR, SOLVED, TIME_LIMIT, SolveResult, checked
from mpc.solvers.registry import make_backend

__all__ = ["MPC"]


class MPC:
    """Linear MPC of the IP02 + LFJC-E rig (or any two-cart rig) with input and state limits.

    Each `step` solves, for the current state x and target r,

        minimise   sum_{k=0}^{N-1} (x_k - x_ref)' Q (x_k - x_ref) + R (u_k - u_ref)²  +  (x_N - x_ref)' P (x_N - x_ref)
        subject to x_{k+1} = Ad x_k + Bd u_k,  x_0 = x,  -u_max <= u_k <= u_max

    with ``(x_ref, u_ref)`` the equilibrium at which the referenced quantity equals r (the
    load-cart position by default: ``x_ref = [r, r, 0, 0]``, ``u_ref = 0``), (Ad, Bd) the exact
    ZOH model at `Ts` and P the DARE solution (so an unconstrained step equals the LQR), and
    returns u_0. Options add a reference trajectory, a hard input-rate limit, soft position /
    deflection limits and hard or soft limits on any state quantity (exact L1 penalty on the
    slacks of the soft ones). With an estimated input disturbance d the model input is
    ``u + d`` and the input cost ``R (u + d - u_ref)²`` (offset-free tracking). `step` takes
    the state; `move` takes the measured positions and keeps the estimate (as MATLAB's
    ``mpcmove`` with its Kalman filter).

    Parameters
    ----------
    model
        A :class:`lfjc_opt.Parameters`, a :class:`lfjc_opt.RigModel` (e.g.
        :meth:`lfjc_opt.RigModel.lumped`), a :class:`lfjc_opt.StateSpace`, a python-control
        ``StateSpace`` or ``TransferFunction`` (continuous or discrete) from the input to the two
        positions ``[xc; x2]`` (or to the whole state), a rig file's path or a preset's name, or
        any object with a ``to_model()`` or ``to_parameters()`` method (e.g. a FitResult of the
        estimation package; duck-typed, `mpc` does not import it).
    Ts
        Sample time (s), > 0. A warning (:class:`mpc.PlausibilityWarning`) when it gives fewer
        than 10 samples per period of the model's fastest mode.
    N
        Horizon (samples), 1 to ``MAX_HORIZON``.
    Q
        State weight (4, 4) symmetric PSD, or its diagonal (4,), over ``[xc, x2, dxc, dx2]``.
    R
        Voltage weight (1/V²), > 0.
    u_max
        Input limit (V), > 0; the model's own when None (its ``v_max``; 10 V for a bare
        voltage StateSpace; a force input without a limit, e.g. a python-control model, needs it).
        A warning when it is above the rig's ``v_max``.
    du_max
        Hard input-rate limit ``|u_k - u_{k-1}|`` per sample (V); None = off. u_{-1} is the
        previous command (0 after construction or `reset`).
    x_max
        Soft limit on both cart positions (m), e.g. the rig's ``x_safe`` = 0.3; None = off.
        Targets are then held ``REFERENCE_MARGIN`` inside it (attribute `r_max`: the
        largest |target| tracked, in m; inf without soft position limits).
    deflection_max
        Soft limit on the spring deflection ``|xc - x2|`` (m); None = off.
    state_limits
        Limits on any state quantity over the predicted states, e.g. the carts' velocities
        ``[StateLimit("dxc", -0.5, 0.5, soft=False)]`` (:class:`lfjc_opt.rig.limits.StateLimit`:
        a name or a row over ``[xc, x2, dxc, dx2]``, its bounds, hard or soft). A soft limit
        adds N slacks and 2N rows, a hard one N rows; a hard limit the state cannot meet makes
        the QP infeasible, and the step applies the fallback (counted in `stats`).
    reference
        The quantity the target r sets: ``"x2"`` (the load cart, the default), ``"xc"``,
        ``"deflection"``, or a row (4,) over ``[xc, x2, dxc, dx2]`` (e.g. ``[0.5, 0.5, 0, 0]``,
        the carts' midpoint). The model must hold it at rest (ModelError otherwise: the free
        two-cart rig holds no deflection but 0).
    estimator
        The estimator `move` runs: a :class:`mpc.KalmanFilter` (the default, on this model at
        `Ts`, measuring both positions; ``KalmanFilter(model, Ts, disturbance=True)`` for
        offset-free moves), an :class:`mpc.MHE`, or anything with their interface, at `Ts`.
    soft_weight
        L1 penalty per metre of soft-limit violation per step; exact when larger than the
        constraint's multiplier. A small quadratic term conditions the QP
        (``mpc.qp.condensed.SOFT_QUADRATIC``). Each soft limit adds N variables and 2N dense rows.
    solver
        ``"daqp"`` (the default) or ``"osqp"``, both set up once and warm-started, or another
        qpsolvers name (``"proxqp"``, ``"quadprog"``, ``"piqp"``, ``"clarabel"``; rebuilt each
        step) solving the same QP.
    solver_options
        Settings overriding the solver's defaults (``mpc.solvers.daqp.DAQP_SETTINGS``,
        ``mpc.solvers.osqp.OSQP_SETTINGS``), or the qpsolvers solver's keyword arguments;
        checked here (unknown names and out-of-range values are errors).
    deadline
        Time budget of one `step` (s), a number > 0; Ts / 2 when None, ``math.inf`` for none.
        By default it is only a yardstick: every step solves to the exact optimum, and those
        that take longer count in ``stats.late_steps`` (a timing figure). With `realtime`
        it is enforced (see there).
    realtime
        Enforce the deadline, for use on the rig: DAQP and OSQP get it as their time limit,
        and a step whose solve has not returned within it applies the fallback (the previous
        plan shifted, then the saturated LQR) instead of the late answer. The moves then
        depend on the machine's speed and load, so offline work (simulations, studies,
        tests) keeps the default, False: the same inputs give the same moves, bit for bit,
        whatever the load. A warning when the deadline is below
        ``REALTIME_MIN_DEADLINE``.
    clock
        The clock that times each step (s, monotonic), ``time.perf_counter`` by default;
        e.g. a simulated clock in a test of the real-time mode.
    prestabilise
        Solve for ``c`` in ``u_k = -K (x_k - x_ref) + c_k`` (K the LQR gain) instead of the
        inputs: the same problem with P a multiple of the identity (see `mpc.qp`).
    shortcuts
        Take the unconstrained minimiser without calling the solver when it meets every row
        (exact: it changes speed, not results); False sends every step to the solver (whose
        backend may still answer without iterating: OSQP's first tries the shifted previous
        active set, see ``mpc.solvers.osqp.OSQPBackend``). Kept as the attribute `shortcuts`.
    stats_capacity
        Number of latest steps whose figures `stats` keeps (memory is allocated once).
    blocks
        Move blocking: the input held constant over blocks of samples, fewer decision
        variables (a smaller QP, and a smaller C export) for the same horizon N of predicted
        states, cost and state limits. An int n_z (1 to N: N split into n_z blocks as equal
        as they come, the longer ones first) or the blocks' lengths (samples, summing to N,
        e.g. ``(1, 1, 2, 6, 40)``); the rate limit then holds between consecutive blocks (and
        from the previous command to the first). None (the default) or N blocks: one input
        per sample. Not with `prestabilise`. Kept as the attribute `blocks` (the lengths, or
        None).

    Raises
    ------
    WeightError
        Q not symmetric PSD, R <= 0, N out of range, Ts <= 0 or too short for the model to be
        discretised, u_max <= 0, du_max <= 0, a bad limit or state limit, a bad reference,
        deadline (not a number > 0: a string or a bool is refused), `realtime` not a bool,
        `clock` not callable, an estimator at another sample time.
    ModelError
        An unusable model (a python-control model of the wrong size: the message names it), a
        file that cannot be read, (Ad, Bd) not stabilisable, or a reference the model cannot
        hold at rest.
    SolverChoiceError
        An unknown solver, or invalid solver settings.

    Warns
    -----
    PlausibilityWarning
        `u_max` above the rig's ``v_max``, `Ts` with fewer than 10 samples per period of the
        model's fastest mode, or, in real-time mode, a deadline below
        ``REALTIME_MIN_DEADLINE``. (Warnings, not errors: a bare StateSpace, a study of
        the unconstrained LQR with a huge limit, or a coarse model for a slow outer loop are
        legitimate.)

    Examples
    --------
    >>> import numpy as np
    >>> from lfjc_opt import Parameters
    >>> from mpc import MPC
    >>> controller = MPC(Parameters(), Ts=0.01, N=50, u_max=5.0)
    >>> round(controller.step(np.zeros(4), 0.05), 3)  # from rest towards x2 = 50 mm: the voltage limit (V)
    5.0
    """

    def __init__(self, model: Any, Ts: float = 0.01, N: int = 50, Q: Any = DEFAULT_Q,
                 R: float = DEFAULT_R, u_max: float | None = None, *, du_max: float | None = None,
                 x_max: float | None = None, deflection_max: float | None = None,
                 state_limits: Sequence[StateLimit] = (), reference: Any = "x2", estimator: Any = None,
                 soft_weight: float = 1e4, solver: str = DEFAULT_SOLVER,
                 solver_options: Mapping[str, Any] | None = None, deadline: float | None = None,
                 realtime: bool = False, clock: Callable[[], float] = time.perf_counter,
                 prestabilise: bool = False, shortcuts: bool = True,
                 stats_capacity: int = 10_000, blocks: int | Sequence[int] | None = None) -> None:
        if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or not 1 <= N <= MAX_HORIZON:
            raise WeightError(f"N (horizon, samples) must be an integer >= 1 and <= {MAX_HORIZON}, got {N!r}")
        #: The input blocks' lengths (samples), None for one input per sample (``blocks``).
        self.blocks = block_lengths(blocks, int(N))
        if self.blocks is not None and prestabilise:
            raise WeightError("blocks and prestabilise do not combine: blocking holds the inputs constant over "
                              "each block, prestabilise solves for other coordinates")
        with one_blas_thread():                 # the same matrices whatever the caller's BLAS threads
            self._build(model, Ts, int(N), Q, R, u_max, du_max, x_max, deflection_max, state_limits, reference,
                        estimator, soft_weight, solver, solver_options, deadline, realtime, clock, prestabilise,
                        shortcuts, stats_capacity)

    def _build(self, model, Ts, N, Q, R, u_max, du_max, x_max, deflection_max, state_limits, reference,
               estimator, soft_weight, solver, solver_options, deadline, realtime, clock, prestabilise, shortcuts,
               stats_capacity) -> None:
        stats = StatsRecorder(stats_capacity)
        disc = discretise(model, Ts)
        self.model = disc.model
        self.Ts, self.N = disc.Ts, N
        self.Ad, self.Bd = disc.Ad, disc.Bd
        self.Q, self.R = check_weights(Q, R)
        self.u_max = voltage_limit(u_max, disc)
        for message in plausibility_warnings(disc, self.u_max):
            warnings.warn(message, PlausibilityWarning, stacklevel=3)   # the caller of MPC(...)
        try:
            self.limits = Limits(self.u_max, optional_positive("du_max", du_max), optional_positive("x_max", x_max),
                                 optional_positive("deflection_max", deflection_max), states=state_limits)
            #: The referenced quantity's row (4,) over ``[xc, x2, dxc, dx2]``.
            self.reference_row = state_row(reference, "reference")
        except ParameterError as exc:
            raise WeightError(str(exc)) from exc
        #: The equilibrium per unit target: the state (4,) and the net input (V) that hold it.
        self.x_ref, self.u_ref = reference_equilibrium(disc.model, self.reference_row)
        self.soft_weight = require_positive("soft_weight", soft_weight, WeightError)
        self.deadline = deadline_budget(deadline, self.Ts)
        self.realtime, self._clock = realtime_mode(realtime, clock, self.deadline, deadline is None, stacklevel=3)
        self.lqr: LQRGain = lqr_gain(disc, self.Q, self.R)
        self.qp = build_qp(self.Ad, self.Bd, self.Q, self.R, self.lqr.P, self.N, self.limits,
                           self.soft_weight, prestabilise=self.lqr.K if prestabilise else None,
                           reference=(self.x_ref, self.u_ref), blocks=self.blocks)
        self.solver = solver
        self._backend = make_backend(self.qp, solver, solver_options, self.deadline if self.realtime else 0.0)
        # Per-step products, precomputed. With a scalar target the N + 1 target columns of
        # every p-map are summed: p_s = [x (4), r, u_prev, d].
        # Each map is a product that runs on the calling thread (`mpc.qp.serial`).
        qp = self.qp
        Qs, Ls, Us = scalar_r(qp.Qp), scalar_r(qp.Lp), scalar_r(qp.Up)
        self._out_s = scalar_r(qp.out_p)
        self._out_z0, self._out_p0, self._out_s0 = qp.out_z[0], qp.out_p[0], self._out_s[0]
        self._q0 = qp.q0 if qp.n_slack else None
        self._bounds_vary = bool(np.any(Ls[:, :-1]) or np.any(Us[:, :-1]))
        du = self.limits.du_max if self.limits.du_max is not None else math.inf
        self._ladder = FallbackLadder(self.lqr.K, self.N, self.u_max, du, self.x_ref, self.u_ref)
        along = max(abs(self.x_ref[0]), abs(self.x_ref[1]))      # the carts' position per unit target
        self.r_max = reference_limit(self.limits.x_max) / along if along > 0.0 else math.inf
        self.estimator = KalmanFilter(disc.model, self.Ts) if estimator is None else estimator
        estimator_Ts = getattr(self.estimator, "Ts", self.Ts)
        if not all(callable(getattr(self.estimator, a, None)) for a in ("reset", "correct", "predict")) or \
                abs(estimator_Ts - self.Ts) > 1e-12 * self.Ts:
            raise WeightError(f"estimator must have reset, correct and predict (a KalmanFilter, an MHE) at the "
                              f"controller's Ts = {self.Ts:g} s, got {type(self.estimator).__name__} "
                              f"(Ts = {estimator_Ts!r})")
        self._correct, self._predict = self.estimator.correct, self.estimator.predict
        self._p = np.empty(qp.Qp.shape[1])
        self._ps = np.empty(NX + 3)
        self.shortcuts = bool(shortcuts)
        self._certifier = Certifier(qp) if shortcuts else None
        Cs = Cp = None
        if shortcuts:
            Cs = serial_matvec(self._certifier.minimiser_map(Qs, qp.out_z[0], self._out_s0))
            Cp = serial_matvec(self._certifier.minimiser_map(qp.Qp, qp.out_z[0], self._out_p0))
        self._maps_s = (serial_matvec(Qs), serial_matvec(Ls), serial_matvec(Us), self._out_s0, Cs)
        self._maps_p = (serial_matvec(qp.Qp), serial_matvec(qp.Lp), serial_matvec(qp.Up), self._out_p0, Cp)
        self._warm_up()
        self._stats = stats
        self.reset()

    def _warm_up(self) -> None:
        """Run the step's code and the solver once on an unconstrained and on a constrained
        problem (a step towards the largest target tracked), so the first real step pays no
        first-call costs; `reset` and a fresh `stats` follow."""
        self._stats = StatsRecorder(1)
        self.reset()
        for r in (0.0, min(self.r_max, 1.0), -min(self.r_max, 1.0)):
            self.step(np.zeros(NX), r)

    # ------------------------------------------------------------------ run time
    def reset(self, x0: Any = None) -> None:
        """Forget the previous command (u_prev = 0), the plan, the disturbance and the
        solver's warm start, and restart the estimator of `move` at `x0` (4,) (m, m, m/s,
        m/s; zeros when None); keep stats. The steps that follow are computed as those of a
        new controller (the same inputs give the same moves, bit for bit).

        Parameters
        ----------
        x0 : array_like, shape (4,), or None
            The estimator's new state ``[xc, x2, dxc, dx2]`` (m, m, m/s, m/s); zeros when None.

        Raises
        ------
        StepInputError
            `x0` not a finite (4,) state.
        """
        self.estimator.reset(x0)
        self._u_prev = 0.0
        self._plan_z: np.ndarray | None = None
        self._plan_p = self._ps
        self._ladder.reset()
        self._backend.reset()

    def move(self, y: Any, r: Any = 0.0) -> float:
        """The input to apply now (V) from the measured positions `y` = [xc, x2] (2,) in m:
        output feedback, as MATLAB's ``mpcmove``. The estimator (`estimator`) fuses `y`, `step`
        runs on its estimate (and its input-disturbance estimate, when it has one), and the
        estimate is propagated over the sample with the move, ready for the next call.
        Start it with ``reset(x0)`` (zeros after construction).

        Parameters
        ----------
        y
            Measured positions (2,) in m.
        r
            Target, as in `step`.

        Returns
        -------
        float
            The input to apply now (V), as `step` gives it.

        Raises
        ------
        StepInputError
            `y` not two finite numbers, or `r` bad (as in `step`); the estimate is left as it was
            when `y` is bad.
        """
        x_hat, d = self._correct(y)
        u = self.step(x_hat, r, d)
        self._predict(u)
        return u

    def step(self, x: Any, r: Any = 0.0, d: float = 0.0) -> float:
        """The voltage to apply now (V), finite and within ±u_max (and the rate limit).

        Parameters
        ----------
        x
            State ``[xc, x2, dxc, dx2]`` (4,) in m, m, m/s, m/s (measured or estimated).
        r
            Target of the referenced quantity (m; the load cart's position by default): a
            scalar, or a trajectory ``r[k]`` for k = 0, 1, … steps ahead, length 1 to N + 1 (a
            shorter one holds its last value).
        d
            Estimated input disturbance (V), e.g. from :class:`mpc.KalmanFilter`; 0 = none.

        Returns
        -------
        float
            The voltage to apply now (V): the first move of the solved plan or, when the solve
            fails (or, in real-time mode, is late), the fallback ladder's (counted in `stats`).

        Raises
        ------
        StepInputError
            `x` not of shape (4,) or not finite, `r` not finite or too long, `d` not finite.
            Nothing is applied: the previous command is not reused silently.
        """
        start = self._clock()
        x = validated_state(x)
        d = require_finite("d", d, StepInputError)
        if isinstance(r, float) or np.ndim(r) == 0:
            r0 = min(max(require_finite("r", r, StepInputError), -self.r_max), self.r_max)
            p = self._ps
            p[:NX] = x
            p[NX], p[NX + 1], p[NX + 2] = r0, self._u_prev, d
            Qm, Lm, Um, out_p0, Cm = self._maps_s
        else:
            p = self._p
            reference_trajectory(r, self.N, self.r_max, p[NX:NX + self.N + 1])
            r0 = p[NX]
            p[:NX] = x
            p[-2], p[-1] = self._u_prev, d
            Qm, Lm, Um, out_p0, Cm = self._maps_p
        qp = self.qp
        if self._bounds_vary or d != 0.0:
            lo, hi = qp.l0 + Lm(p), qp.u0 + Um(p)
        else:
            lo, hi = qp.l0, qp.u0
        z = cmd = None
        certifier = self._certifier
        if certifier is not None:
            c_u0 = Cm(p)
            c = c_u0[:-1]
            if certifier.feasible(c, lo, hi):
                z = certifier.with_slacks(c)
                cmd = float(c_u0[-1])
                self._backend.hint(z)
                solve_time, iterations, status = 0.0, 0, SOLVED
        if z is None:
            q = Qm(p)
            if self._q0 is not None:
                q += self._q0
            res = self._solve(q, lo, hi, start)
            z, solve_time, iterations, status = res.z, res.solve_time, res.iterations, res.status
            if z is not None:
                cmd = float(self._out_z0 @ z + out_p0 @ p)
        if z is not None:
            self._plan_z, self._plan_p = z, p.copy()
        else:
            self._backend.forget()
        self._u_prev = cmd = self._ladder.finish(cmd, x, r0, d, self._plan_row, self._stats, self._u_prev)
        self._stats.record(solve_time, self._clock() - start, iterations, status, self.deadline)
        return cmd

    def _solve(self, q: np.ndarray, lo: np.ndarray, hi: np.ndarray, start: float) -> SolveResult:
        """The backend's answer, or one with z None when it failed or misbehaved (counted in
        stats with its cause, and a warning the first time) or, in real-time mode, was late."""
        t0 = self._clock()
        try:
            answer = self._backend.solve(q, lo, hi)
            res = checked(answer, self.qp.n)
            failure = None if res is not None else MPCError(
                f"the {self.solver} backend answered a solution that is not a finite ({self.qp.n},) array"
                if isinstance(answer, SolveResult) else
                f"the {self.solver} backend answered a {type(answer).__name__}, not a SolveResult")
        except Exception as exc:  # noqa: BLE001  (a controller must return a command: any backend failure is a fallback)
            failure = exc
        if failure is not None:
            self._stats.backend_failed(failure)
            return SolveResult(None, BACKEND_ERROR, -1, self._clock() - t0)
        if self.realtime and (res.status == TIME_LIMIT or self._clock() - start > self.deadline):
            return SolveResult(None, TIME_LIMIT, res.iterations, res.solve_time)
        return res

    def _plan_row(self, k: int) -> float:
        """Input u_k (V) of the latest solved plan."""
        out_p = self._out_s if self._plan_p.size == self._ps.size else self.qp.out_p
        return float(self.qp.out_z[k] @ self._plan_z + out_p[k] @ self._plan_p)

    # ------------------------------------------------------------------ results
    @property
    def plan(self) -> np.ndarray | None:
        """The latest solved input plan u_0 … u_{N-1} (N,) in V, or None before a solve (with
        `blocks`, constant over each block)."""
        if self._plan_z is None:
            return None
        return np.array([self._plan_row(k) for k in range(self.N)])

    @property
    def backend(self) -> Any:
        """The QP backend this controller solves with (an ``mpc.solvers.base.Backend``: its
        settings, for an export)."""
        return self._backend

    @property
    def stats(self) -> MPCStats:
        """Counts of solves, fallbacks, late steps, and the latest steps' figures."""
        return self._stats.snapshot()

    @property
    def last_step_time(self) -> float:
        """Time of the latest `step` call (s) by the controller's clock, as `stats` records it."""
        return self._stats.last_step_time

    def _summary(self) -> list[tuple[str, str]]:
        """(name, value) pairs of the settings the reprs show."""
        lim = self.limits
        q = np.diag(self.Q) if np.allclose(self.Q, np.diag(np.diag(self.Q))) else self.Q
        rows = [("N", f"{self.N}")] + ([("blocks", str(list(self.blocks)))] if self.blocks else []) + [
                ("Ts", f"{self.Ts:g} s"), ("Q", np.array2string(np.asarray(q), separator=", ")),
                ("R", f"{self.R:g} 1/V²"), ("u_max", f"{self.u_max:g} V")]
        rows += [(name, f"{value:g} {unit}") for name, value, unit in
                 (("du_max", lim.du_max, "V/sample"), ("x_max", lim.x_max, "m"),
                  ("deflection_max", lim.deflection_max, "m")) if value is not None]
        rows += [(f"limit {s.quantity!r}", f"[{s.min:g}, {s.max:g}] {'soft' if s.soft else 'hard'}") for s in lim.states]
        if not np.array_equal(self.reference_row, (0.0, 1.0, 0.0, 0.0)):
            rows.append(("reference", np.array2string(self.reference_row, separator=", ")))
        budget = f"{1e3 * self.deadline:g} ms" if math.isfinite(self.deadline) else "none"
        rows += [("solver", repr(self.solver)),
                 ("deadline", f"{budget} ({'enforced, real time' if self.realtime else 'late steps counted'})"),
                 ("QP", f"{self.qp.n} variables, {self.qp.A.shape[0]} rows")]
        return rows

    def __repr__(self) -> str:
        return "MPC(" + ", ".join(f"{k}={v}" for k, v in self._summary()) + ")"

    def _repr_html_(self) -> str:
        body = "".join(f"<tr><th style='text-align:left'>{k}</th><td>{v}</td></tr>" for k, v in self._summary())
        return f"<table><caption>MPC</caption>{body}</table>"
