"""Nonlinear MPC by real-time iteration (RTI) on the rig's friction model, its QPs by DAQP.

Each sample solves, for the state x, the load-cart targets r and the input offset d (the
cost and limits of :class:`mpc.MPC`),

    minimise   sum_{k=1}^{N-1} e_k' Q e_k + e_N' P e_N + R sum_{k=0}^{N-1} (u_k + d)²  + soft-limit penalty
    subject to x_{k+1} = F(x_k, u_k + d; p),  x_0 = x,  |u_k| <= u_max,
               |u_k - u_{k-1}| <= du_max,  |c' x_k| <= b_c + s_ck (soft, k = 1 … N)

with ``e_k = x_k - [r_k, r_k, 0, 0]``, F the RK4 sample map of the friction model
(:class:`mpc.nonlinear.sample_model.SampleModel`) and P the DARE solution of the frictionless
model, the linear MPC's terminal weight: on a frictionless rig the two problems are the same.

One RTI iteration is one Gauss-Newton SQP step: the model is linearised along the stage
points ``(x̄_k, ū_k)`` and condensed (:mod:`mpc.nonlinear.condensing`, one compiled call), and
the QP in the N inputs is solved by DAQP (:mod:`mpc.nonlinear.rti_qp`). The stage points of
the next sample are this sample's prediction shifted by one step; x ≠ x̄_0 enters linearly
(initial-value embedding). The two phases can run apart: :meth:`NMPC.prepare` between
samples (the linearisation, the condensing and DAQP's factor update: one compiled call and
one DAQP update), :meth:`NMPC.feedback` at the sample (the QP's linear term and bounds for the
measured state, one DAQP solve); :meth:`NMPC.step` is the two in one call. With
``iterations`` K > 1 each sample re-linearises K - 1 times at the QP's own prediction; a fixed point of the iteration (:meth:`NMPC.converge`) is a
KKT point of the nonlinear program. The deadline, the real-time mode, the fallback ladder and
the statistics are :class:`mpc.MPC`'s: offline (the default) every step applies its solution
and a late one is only counted; in real-time mode a step whose solution came late applies the
fallback, but its prediction still seeds the next sample's linearisation (only a failed solve
restarts it cold). Outside the compiled calls and DAQP, a step's work is O(N) vector
arithmetic (the prediction and a target trajectory's linear term are compiled recursions on
the stages' linearisation), all on the calling thread.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from typing import Any, Callable

import numpy as np

from lfjc_opt.checks import require_count, require_finite, require_positive
from lfjc_opt.errors import PlausibilityWarning
from lfjc_opt.model.codegen import LOOP_FLAGS, Evaluator, compiled
from lfjc_opt.rig.limits import Limits
from lfjc_opt.rig.parameters import ACTUATOR_FIELDS, STOP_FIELDS
from mpc.control.baseline import lqr_gain, voltage_limit
from mpc.control.fallback import FallbackLadder, deadline_budget, optional_positive, realtime_mode
from mpc.control.model import NX, check_weights, discretise, plausibility_warnings
from mpc.control.stats import MPCStats, StatsRecorder
from mpc.control.weights import DEFAULT_Q, DEFAULT_R, reference_limit, reference_trajectory, validated_state
from mpc.errors import MPCError, StepInputError, WeightError
from mpc.nonlinear.condensing import condensing, condensing_steps, feedback_data, prediction, tracking
from mpc.nonlinear.options import MAX_NONLINEAR_HORIZON, MAX_RTI_ITERATIONS
from mpc.nonlinear.rti_qp import RTIQP
from mpc.nonlinear.sample_model import SampleModel, rig_model
from mpc.solvers.base import BACKEND_ERROR, TIME_LIMIT, UNSOLVED, SolveResult

__all__ = ["NMPC"]


class NMPC:
    """Nonlinear MPC of the rig by real-time iteration; the interface of :class:`mpc.MPC`.

    Parameters
    ----------
    model
        The rig (its Coulomb friction is in the model): :class:`lfjc_opt.Parameters` (the motor
        voltage as input), a :class:`lfjc_opt.RigModel` (its input kind: for a force input,
        e.g. a fitted-model file of the lab's, u is the command read as the cart force in volt
        units, limited to the model's input limit), or an object with ``to_model()`` or
        ``to_parameters()`` (e.g. a fit's result).
    Ts, N, Q, R, u_max, du_max, x_max, deflection_max, soft_weight, deadline, realtime, clock, stats_capacity
        As :class:`mpc.MPC` (N at most ``MAX_NONLINEAR_HORIZON``): by default every step
        applies its solution and late steps are only counted (``stats.late_steps``); with
        `realtime` DAQP gets the deadline as its time limit and a late step applies the
        fallback ladder.
    iterations
        RTI iterations per sample, K >= 1 (1: the classical real-time iteration).
    iter_limit
        DAQP's iteration cap per QP solve (>= 1; None: DAQP's own). A solve that reaches it
        fails (status ``MAX_ITER``) and the step applies the fallback ladder; the C export
        keeps it (``<NAME>_ITER_LIMIT``), the bound of the step's time on a target without
        a clock.
    sample_model
        The sample map (the friction law is a plug-in, see
        :meth:`mpc.nonlinear.sample_model.SampleModel.of_rig`); default: the rig's smooth
        Coulomb model at `Ts`, stable up to ``mpc.nonlinear.sample_model.COULOMB_MARGIN``
        times its friction.
    compile
        Compile the linearisation and condensing to C (cached; ``lfjc_opt.model.codegen``):
        None when a C compiler is found, False for CasADi's virtual machine (same results,
        5–10× slower).

    Attributes
    ----------
    model : the frictionless linear model (a StateSpace; what a default Kalman filter uses).
    sample_model : the nonlinear sample map. lqr : the frictionless LQR (terminal weight P,
    fallback gain K). limits, r_max, deadline, realtime : as :class:`mpc.MPC`. iter_limit : DAQP's
    iteration cap per solve (None: DAQP's own).
    preparation_time, feedback_time : time (s, by `clock`) of the latest preparation (the
    linearisation and condensing and DAQP's update: :meth:`prepare`'s, or the step's first),
    and of the latest step's first QP's data and solve. compiled : whether the preparation
    runs as compiled C. condensing_function, feedback_function, prediction_function : the
    CasADi Functions of the preparation, of the feedback's QP data and of the prediction
    (:mod:`mpc.nonlinear.condensing`; compiled here). condensing_steps : the preparation's
    per-stage functions, what the C export generates code from and runs stage by stage.

    Raises
    ------
    WeightError, ModelError, SolverChoiceError
        As :class:`mpc.MPC`; ModelError also for a model without a rig (a bare StateSpace).

    Examples
    --------
    >>> import numpy as np
    >>> from lfjc_opt import Parameters
    >>> from mpc import NMPC
    >>> controller = NMPC(Parameters(Fcoul1=0.5), Ts=0.01, N=20, u_max=5.0, compile=False)
    >>> controller.step(np.zeros(4), 0.05)
    5.0
    """

    def __init__(self, model: Any, Ts: float = 0.01, N: int = 50, Q: Any = DEFAULT_Q, R: float = DEFAULT_R,
                 u_max: float | None = None, *, du_max: float | None = None, x_max: float | None = None,
                 deflection_max: float | None = None, soft_weight: float = 1e4, deadline: float | None = None,
                 realtime: bool = False, clock: Callable[[], float] = time.perf_counter, iterations: int = 1,
                 iter_limit: int | None = None, sample_model: SampleModel | None = None, compile: bool | None = None,
                 stats_capacity: int = 10_000) -> None:
        self.N = require_count("N (horizon, samples)", N, 1, MAX_NONLINEAR_HORIZON, WeightError)
        self.iterations = require_count("iterations (RTI iterations per sample)", iterations, 1,
                                        MAX_RTI_ITERATIONS, WeightError)
        self.iter_limit = None if iter_limit is None else require_count(
            "iter_limit (DAQP iterations per solve)", iter_limit, 1, 1_000_000, WeightError)
        rig = rig_model(model)
        disc = discretise(dataclasses.replace(rig, params=dataclasses.replace(rig.params, Fcoul1=0.0, Fcoul2=0.0)), Ts)
        self.Ts, self.model = disc.Ts, disc.model
        self.Q, self.R = check_weights(Q, R)
        self.u_max = voltage_limit(u_max, disc)
        for message in plausibility_warnings(disc, self.u_max):
            warnings.warn(message, PlausibilityWarning, stacklevel=2)
        self.limits = Limits(self.u_max, optional_positive("du_max", du_max), optional_positive("x_max", x_max),
                             optional_positive("deflection_max", deflection_max))
        self.soft_weight = require_positive("soft_weight", soft_weight, WeightError)
        self.deadline = deadline_budget(deadline, self.Ts)
        self.realtime, self._clock = realtime_mode(realtime, clock, self.deadline, deadline is None, stacklevel=2)
        self.r_max = reference_limit(self.limits.x_max)
        self.lqr = lqr_gain(disc, self.Q, self.R)
        self.sample_model = SampleModel.of_rig(rig, self.Ts) if sample_model is None else sample_model
        if abs(self.sample_model.Ts - self.Ts) > 1e-12 * self.Ts:
            raise WeightError(f"sample_model.Ts = {self.sample_model.Ts} s differs from Ts = {self.Ts} s")
        C = np.array([c for c, _ in self.limits.soft_rows()]).reshape(-1, NX)
        self.qp = RTIQP(self.N, self.limits, self.soft_weight, self.R, self.deadline if self.realtime else math.inf,
                        self.iter_limit)
        self.condensing_steps = condensing_steps(self.sample_model, self.N, self.Q, self.lqr.P, self.R, C)
        cond = condensing(self.sample_model, self.N, self.Q, self.lqr.P, self.R, C, self.condensing_steps)
        self.condensing_function = cond
        fun = compiled(cond, compile, LOOP_FLAGS)
        self.compiled = fun is not cond
        self._cond = Evaluator(fun)
        # the feedback's QP data and the prediction, reading the condensed data where it lies
        out = self._cond.outputs
        self.feedback_function, self.prediction_function = feedback_data(self.N, self.qp.n_soft, self.R), prediction(self.N)
        self._fbk = Evaluator(compiled(self.feedback_function, compile, LOOP_FLAGS),
                              dict(enumerate(out[1:4] + out[10:11] + out[5:7] + out[11:12])))
        self._pred = Evaluator(compiled(self.prediction_function, compile, LOOP_FLAGS), dict(enumerate(out[7:10])))
        self._track = Evaluator(compiled(tracking(self.N, self.Q, self.lqr.P), compile, LOOP_FLAGS),
                                dict(enumerate(out[7:9])))
        self._pe = self.sample_model.pe.copy()
        # the stops may be at ±inf (none); nothing else may be
        self._unbounded = np.isin(self.sample_model.names[:-1], STOP_FIELDS + ACTUATOR_FIELDS)
        self._ladder = FallbackLadder(self.lqr.K, self.N, self.u_max,
                                      self.limits.du_max if self.limits.du_max is not None else math.inf)
        # Per-step work arrays.
        self._q = np.zeros(self.N)
        self._r = np.zeros(self.N + 1)
        self._stats = StatsRecorder(1)
        self.reset()
        for r in (0.0, min(self.r_max, 0.05), -min(self.r_max, 0.05)):      # first-call costs paid here
            self.step(np.zeros(NX), r)
        self._stats = StatsRecorder(stats_capacity)
        self.reset()

    # ------------------------------------------------------------------ run time
    def reset(self) -> None:
        """Forget the trajectory, the previous command, the plan and DAQP's working set; keep
        stats and the parameters."""
        self._u_prev = 0.0
        self._Xbar: np.ndarray | None = None                # (4, N) stage states x̄_0 … x̄_{N-1}
        self._Ubar = np.zeros(self.N)
        self._plan: np.ndarray | None = None
        self._X: np.ndarray | None = None
        self._prepared: float | None = None               # the offset of a preparation not yet used (V)
        self._ladder.reset()
        self.qp.forget()
        self.preparation_time = self.feedback_time = 0.0

    def set_parameters(self, p: Any) -> None:
        """Set the model's parameters for the next steps (the next preparation on).

        Coulomb forces are clipped to ``[0, sample_model.coulomb_limit]``, the range the sample
        map integrates stably; the input offset is not set here (it is each step's `d`).

        Parameters
        ----------
        p
            The model's parameters (n - 1,), ordered as ``sample_model.names`` without the
            offset, each in its unit (SI for a voltage input, the lab's volt units for a force
            input); e.g. an estimator's, :attr:`mpc.MHE.parameters`. The stops may be ±inf,
            the saturation inf.

        Raises
        ------
        StepInputError
            `p` not numeric, of the wrong length or not finite (the stops may be ±inf, the
            saturation inf; the parameters are left as they were).
        """
        n = self._pe.size - 1
        try:
            pa = np.asarray(p, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise StepInputError(f"p must be {n} numbers ({', '.join(self.sample_model.names[:n])})") from exc
        if pa.size != n or not np.all(np.isfinite(pa) | (self._unbounded & ~np.isnan(pa))):
            raise StepInputError(f"p must be {n} finite numbers (the stops and the saturation: or ±inf) ({', '.join(self.sample_model.names[:n])}), "
                                 f"got {pa.tolist()!r}")
        self._pe[:n] = pa
        self.sample_model.clipped(self._pe)

    @property
    def parameters(self) -> np.ndarray:
        """The model's parameters now in use (n - 1,), ordered as ``sample_model.names`` without
        the offset, each in its unit (SI; volt units for a force input), Coulomb forces clipped."""
        return self._pe[:-1].copy()

    def step(self, x: Any, r: Any = 0.0, d: float = 0.0) -> float:
        """The voltage to apply now (V), finite and within ±u_max (and the rate limit).

        The preparation at the current parameters and offset `d`, then the feedback, in one
        call (an earlier :meth:`prepare` is discarded); with ``iterations`` K > 1 the model is
        re-linearised K - 1 times at the QP's prediction.

        Parameters
        ----------
        x
            State ``[xc, x2, dxc, dx2]`` (4,) in m, m, m/s, m/s (measured or estimated).
        r
            Load-cart target (m): a scalar, or targets ``r[k]`` for k = 0, 1, … steps ahead
            (1 to N + 1 values, a shorter one holds its last value); clipped to ±``r_max``.
        d
            Input offset (V) the model adds to the command, e.g. an estimator's
            (:attr:`mpc.MHE.offset`); 0 = none.

        Returns
        -------
        float
            The voltage to apply now (V): the first move of the solved plan or, when the QP
            fails (or, in real-time mode, is late), the fallback ladder's (counted in `stats`).

        Raises
        ------
        StepInputError
            `x`, `r` or `d` malformed or not finite; nothing is applied.
        """
        self._prepared = None
        return self.feedback(x, r, d)

    def prepare(self) -> None:
        """The preparation phase, between samples: the QP of the next :meth:`feedback` set up.

        The model is linearised along the shifted trajectory at the parameters and the offset
        of now (the latest :meth:`set_parameters` and the latest step's d) and condensed, H
        and the soft rows handed to DAQP (one compiled call and one DAQP update; its time is
        ``preparation_time``, s). The next :meth:`feedback` then only solves the QP. Before the
        first step and after a failed one there is no trajectory to linearise along: the
        feedback prepares at its own state (cold start). Parameters set after this call act
        from the next preparation on."""
        if self._Xbar is None:
            self._prepared = None
            return
        t0 = self._clock()
        self._prepare()
        self._prepared = float(self._pe[-1])
        self.preparation_time = self._clock() - t0

    def feedback(self, x: Any, r: Any = 0.0, d: float = 0.0) -> float:
        """The feedback phase, at the sample: the voltage to apply now (V), as :meth:`step`.

        It solves the QP that :meth:`prepare` condensed (without a preparation, this call
        prepares first: it is then :meth:`step`). The state `x` enters the QP linearly
        (initial-value embedding), and so does an offset `d` other than the one prepared with:
        the linearised model is driven by ``u + d``, so the difference δ shifts every stage's
        input (the QP's linear term by ``(H - 2R I) 1 δ``, its predictions by ``Γ 1 δ``);
        later iterations (``iterations`` > 1) re-linearise at `d`.

        Parameters
        ----------
        x
            State ``[xc, x2, dxc, dx2]`` (4,) in m, m, m/s, m/s (measured or estimated).
        r
            Load-cart target (m): a scalar, or targets ``r[k]`` for k = 0, 1, … steps ahead
            (1 to N + 1 values, a shorter one holds its last value); clipped to ±``r_max``.
        d
            Input offset (V) the model adds to the command; 0 = none.

        Returns
        -------
        float
            The voltage to apply now (V), finite and within ±u_max (and the rate limit): the
            first move of the solved plan or, when the QP fails (or, in real-time mode, is
            late), the fallback ladder's (counted in `stats`).

        Raises
        ------
        StepInputError
            `x`, `r` or `d` malformed or not finite; nothing is applied (the preparation is kept).
        """
        start = self._clock()
        x = validated_state(x)
        d = require_finite("d", d, StepInputError)
        if isinstance(r, float) or np.ndim(r) == 0:
            r0 = min(max(require_finite("r", r, StepInputError), -self.r_max), self.r_max)
            rs = None
        else:
            reference_trajectory(r, self.N, self.r_max, self._r)
            r0, rs = float(self._r[0]), self._r[1:]
        prepared, self._prepared = self._prepared, None
        if self._Xbar is None:                             # cold: x held, zero inputs
            self._Xbar = np.repeat(x[:, None], self.N, axis=1)
            self._Ubar[:] = 0.0
            prepared = None
        shift = 0.0 if prepared is None else d - prepared
        self._pe[-1] = d
        res = SolveResult(None, UNSOLVED, 0, 0.0)
        valid: SolveResult | None = None                   # the latest iteration whose QP was solved
        iterations, solve_time = 0, 0.0
        for i in range(self.iterations):
            t0 = self._clock()
            if i or prepared is None:
                self._prepare()
                shift = 0.0
            t1 = self._clock()
            res, failure = self._feedback(x, r0, rs, d, shift)
            iterations += res.iterations
            solve_time += res.solve_time
            if i == 0:
                if prepared is None:
                    self.preparation_time = t1 - t0
                self.feedback_time = self._clock() - t1
            if failure is not None:
                self._stats.backend_failed(failure)
            if res.z is None:                              # a later iteration's failure keeps the last valid one
                break
            valid, X = res, self._predict(x, res.z, shift)
            if i + 1 < self.iterations:                    # re-linearise at the iterate
                self._Xbar[:, 0] = x
                self._Xbar[:, 1:] = X[:, :-1]
                self._Ubar[:] = res.z
        if valid is not None and res.z is None:            # DAQP's working set belongs to the failed QP
            self.qp.forget()
        U, status = (valid.z, valid.status) if valid is not None else (None, res.status)
        late = self.realtime and U is not None and self._clock() - start > self.deadline
        if U is not None:                                  # the next linearisation starts from it, late or not
            self._Xbar[:] = X                              # shifted: x_1 … x_N, u_1 … u_{N-1}, u_{N-1}
            self._Ubar[:-1], self._Ubar[-1] = U[1:], U[-1]
        cmd = None
        if U is not None and not late:
            cmd = float(U[0])
            self._plan, self._X = U.copy(), X.T.copy()
        else:
            if late:
                status = TIME_LIMIT
            if U is None:                                  # the solver failed: start the next step cold
                self._Xbar = None
                self.qp.forget()
        self._u_prev = cmd = self._ladder.finish(cmd, x, r0, d, self._plan_row, self._stats, self._u_prev)
        self._stats.record(solve_time, self._clock() - start, iterations, status, self.deadline)
        return cmd

    def _prepare(self) -> None:
        """Linearise at the stage points and condense (one call); hand H and the soft rows to DAQP."""
        ev = self._cond
        ev.inputs[0][:] = self._Xbar
        ev.inputs[1][0, :] = self._Ubar
        ev.inputs[2][:, 0] = self._pe
        ev()
        self.qp.prepare(ev.outputs[0], ev.outputs[4])

    def _feedback(self, x: np.ndarray, r0: float, rs: np.ndarray | None, d: float,
                  shift: float = 0.0) -> tuple[SolveResult, Exception | None]:
        """q and the bounds for x_0 = x and the offset `d` (V; `shift` V above the one
        prepared with), then one DAQP solve: its result, and the cause when DAQP raised or
        answered a non-finite solution (the result's z is then None)."""
        fb = self._fbk
        fb.inputs[7][:, 0] = x
        fb.inputs[8][0, 0] = r0 if rs is None else 0.0
        fb.inputs[9][0, 0] = d
        fb.inputs[10][0, 0] = shift                        # every stage's input moved by the shift
        fb()
        q = self._q
        q[:] = fb.outputs[0][:, 0]
        if rs is not None:                                 # 2 Γ' W X_ref, by the adjoint recursion
            self._track.inputs[2][:, 0] = rs
            self._track()
            q -= self._track.outputs[0][:, 0]
        offset = fb.outputs[1][:, 0] if self.qp.n_soft else None
        try:
            res = self.qp.solve(q, self._u_prev, offset)
        except Exception as exc:  # noqa: BLE001  (a controller must return a command: the caller counts it)
            return SolveResult(None, BACKEND_ERROR, -1, 0.0), exc
        if res.z is not None and not math.isfinite(float(res.z @ res.z)):
            return (SolveResult(None, BACKEND_ERROR, res.iterations, res.solve_time),
                    MPCError("DAQP answered a non-finite solution"))
        return res, None

    def _predict(self, x: np.ndarray, U: np.ndarray, shift: float = 0.0) -> np.ndarray:
        """The QP's prediction x_1 … x_N as (4, N), the inputs `shift` V above U as the model sees them."""
        ev = self._pred
        ev.inputs[3][:, 0] = x
        ev.inputs[4][:, 0] = U
        ev.inputs[5][0, 0] = shift
        ev()
        return ev.outputs[0][:, 0].reshape(self.N, NX).T.copy()

    def _plan_row(self, k: int) -> float:
        """Input u_k (V) of the latest solved plan."""
        return float(self._plan[k])

    # ------------------------------------------------------------------ results
    @property
    def plan(self) -> np.ndarray | None:
        """The latest solved input plan u_0 … u_{N-1} (N,) in V, or None before a solve."""
        return None if self._plan is None else self._plan.copy()

    @property
    def trajectory(self) -> np.ndarray | None:
        """The states x_1 … x_N (N, 4) the latest plan leads to (the QP's linearised
        prediction, SI units), or None before a solve."""
        return None if self._X is None else self._X.copy()

    @property
    def stats(self) -> MPCStats:
        """Counts of solves, fallbacks, late steps, and the latest steps' figures (times in s;
        iterations and solve time summed over the step's RTI iterations), as a
        :class:`mpc.MPCStats` snapshot."""
        return self._stats.snapshot()

    @property
    def last_step_time(self) -> float:
        """Time of the latest `step` call (s) by the controller's clock, as `stats` records it."""
        return self._stats.last_step_time

    def converge(self, x: Any, r: float = 0.0, d: float = 0.0, *, u_prev: float | None = None,
                 tol: float = 1e-10, max_iter: int = 3000) -> tuple[np.ndarray, np.ndarray, int]:
        """The nonlinear program at `x` solved by RTI iterated to a fixed point (a KKT point).

        Starts from the current stage points (the shifted trajectory, or x held) and leaves
        them at the solution; applies nothing (the previous command and the plan are kept, an
        earlier :meth:`prepare` is discarded, and `d` is the offset the next preparation uses).
        Full Gauss-Newton steps, halved (to at least 1/20) whenever 50 iterations bring less
        than a tenfold reduction: the same fixed point, where full steps would cycle. Stops
        when the QP's answer is within `tol` of the points it was linearised at.

        Parameters
        ----------
        x
            State ``[xc, x2, dxc, dx2]`` (4,) in m, m, m/s, m/s.
        r
            Load-cart target (m), held over the horizon; clipped to ±``r_max``.
        d
            Input offset (V) the model adds to the command; 0 = none.
        u_prev
            Previous command (V) of the rate limit; None: this controller's latest.
        tol
            Convergence tolerance (V for the inputs; m and m/s for the states), > 0.
        max_iter
            Most RTI iterations, >= 1.

        Returns
        -------
        U : numpy.ndarray
            The inputs u_0 … u_{N-1} (N,) in V.
        X : numpy.ndarray
            The states x_1 … x_N (N, 4) in m, m, m/s, m/s they lead to (the QP's prediction:
            at the fixed point, the nonlinear model's to about `tol`).
        iterations : int
            The RTI iterations taken (1 to `max_iter`).

        Raises
        ------
        StepInputError
            `x`, `r`, `d` or `u_prev` malformed or not finite.
        WeightError
            `tol` not a finite number > 0, `max_iter` not a positive integer.
        MPCError
            When a QP fails (naming its cause) or `max_iter` iterations do not converge.
        """
        tol = require_positive("tol (V and m)", tol, WeightError)
        max_iter = require_count("max_iter", max_iter, 1, 10**7, WeightError)
        x = validated_state(x)
        r = min(max(require_finite("r", r, StepInputError), -self.r_max), self.r_max)
        self._pe[-1] = require_finite("d", d, StepInputError)
        applied = self._u_prev
        if u_prev is not None:
            self._u_prev = require_finite("u_prev", u_prev, StepInputError)
        try:
            return self._converge(x, r, tol, max_iter)
        finally:
            self._u_prev = applied

    def _converge(self, x: np.ndarray, r: float, tol: float, max_iter: int) -> tuple[np.ndarray, np.ndarray, int]:
        self._prepared = None
        if self._Xbar is None:
            self._Xbar = np.repeat(x[:, None], self.N, axis=1)
            self._Ubar[:] = 0.0
        change = checkpoint = math.inf
        step = 1.0
        for i in range(max_iter):
            self._prepare()
            res, failure = self._feedback(x, r, None, self._pe[-1])
            if res.z is None:
                raise MPCError(f"the QP of RTI iteration {i} failed (status {res.status}"
                               + (f": {type(failure).__name__}: {failure})" if failure else ")")) from failure
            U, X = res.z, self._predict(x, res.z)
            change = max(float(np.max(np.abs(U - self._Ubar))), float(np.max(np.abs(X[:, :-1] - self._Xbar[:, 1:]))))
            self._Xbar[:, 0] = x
            self._Xbar[:, 1:] += step * (X[:, :-1] - self._Xbar[:, 1:])
            self._Ubar += step * (U - self._Ubar)
            if change <= tol:
                return U, X.T.copy(), i + 1
            if i % 50 == 49:
                if change > 0.1 * checkpoint:
                    step = max(0.5 * step, 0.05)
                checkpoint = change
        raise MPCError(f"RTI did not converge in {max_iter} iterations (last change {change:.3g})")

    def __repr__(self) -> str:
        lim = self.limits
        budget = f"{1e3 * self.deadline:g} ms" if math.isfinite(self.deadline) else "none"
        parts = [f"N={self.N}", f"Ts={self.Ts:g} s", f"iterations={self.iterations}", f"u_max={self.u_max:g} V"]
        parts += [f"{name}={value:g} {unit}" for name, value, unit in
                  (("du_max", lim.du_max, "V/sample"), ("x_max", lim.x_max, "m"),
                   ("deflection_max", lim.deflection_max, "m")) if value is not None]
        if self.iter_limit is not None:
            parts.append(f"iter_limit={self.iter_limit}")
        parts += [f"substeps={self.sample_model.substeps}",
                  f"deadline={budget} ({'enforced, real time' if self.realtime else 'late steps counted'})",
                  f"compiled={self.compiled}"]
        return "NMPC(" + ", ".join(parts) + ")"
