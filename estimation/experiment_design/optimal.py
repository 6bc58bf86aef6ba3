"""Optimal experiment design: the input, within the rig's limits, that best determines the parameters.

Solves, with IPOPT (through CasADi's ``nlpsol``), over the input u = v_max P z (piecewise
constant over holds, or a multisine of harmonics of 1 / duration) and the states at the end of
every hold,

    min_z  mean over rigs r of  loss(F_r(z))                    (D: -log det F / p, A, E)
    s.t.   |u| <= v_max,   |xc|, |x2| <= x_max - margin,   |xc - x2| <= deflection_max,
           x(0) = 0 (rest),   x(T) near rest (speeds, deflection),
           x inside hold m = Phi x_m + Gamma u over hold m          (the same RK4 model),

where F_r is the Fisher information about the free parameters (relative units) of the rig r
from the fit's own forward sensitivities. Without Coulomb friction the model is linear, so
F_r(z) is a quadratic form ``F_ij = zᵀ Q_ij z`` (:func:`estimation.experiment_design.fisher.quadratic_information`),
built once; the loss, its gradient and its exact Hessian are then cheap, and IPOPT converges in
tens of Newton iterations. F is summed on a design grid (at most 5 ms, a divisor of the hold)
with the weights of the samples it stands for, and checked afterwards on the log's own grid by
the fit's graph (`Design.grid_error`). The states at the holds' ends are decision variables and
every sample inside a hold is a linear function of its start and its input, so the constraint
Jacobian is sparse and constant. Variables are O(1): z is the input over v_max, states are in
units of 0.1 m and 1 m/s, and the loss is the log of the criterion of F divided by its D value
at the starting design (a PRBS, or a Schroeder-phase multisine, scaled into the limits).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from estimation.errors import DesignConvergenceError, DesignError
from estimation.experiment_design.excitation import envelope, largest_amplitude
from estimation.experiment_design.fisher import (
    CRITERIA,
    DESIGN_OUTPUTS,
    IDENTIFIABLE_RATIO,
    Information,
    check_design_free,
    criterion_loss,
    information,
    noise_levels,
    quadratic_information,
)
from estimation.experiment_design.options import PARAMETRISATIONS
from estimation.experiment_design.result import Design, Multisine
from lfjc_opt.analysis.properties import poles
from lfjc_opt.checks import require_count, require_positive, require_sample_time
from lfjc_opt.errors import ParameterError
from lfjc_opt.io.log import Log
from lfjc_opt.lazy import lazy_import
from lfjc_opt.model.eom import parameter_vector
from lfjc_opt.model.integrate import rk4_sample, substeps_for
from lfjc_opt.model.linear import state_space
from lfjc_opt.rig.limits import Limits
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.sampling import MAX_SEED
from lfjc_opt.simulation.plant import simulate_states
from lfjc_opt.simulation.signals import prbs
from lfjc_opt.threads import one_thread

ca = lazy_import("casadi")

__all__ = ["design"]


#: A design must last this many periods of the rig's slowest oscillation.
MIN_PERIODS = 3
#: "Near rest" at the end: both speeds below REST_SPEED (m/s), the spring within REST_DEFLECTION (m).
REST_SPEED, REST_DEFLECTION = 0.01, 1e-3
#: Largest step (s) of the grid the information is summed on during the optimisation.
DESIGN_STEP = 5e-3
#: Scale of the lifted states: positions in units of 0.1 m, speeds of 1 m/s.
NODE_SCALE = np.array([0.1, 0.1, 1.0, 1.0])
#: Most decision variables (holds, or twice the harmonics) a design takes: its information is
#: p² dense (n_z, n_z) matrices, and IPOPT's Hessian one more.
MAX_VARIABLES = 1000
#: Most entries of the input basis (samples of the log x input variables, 8 bytes each: 0.4 GB),
#: checked before it is allocated.
MAX_BASIS = 50_000_000
#: IPOPT's outcomes accepted as a design.
ACCEPTED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")



def _samples(value: float, step: float, what: str) -> int:
    """`value` / `step` as a whole number, or a DesignError naming `what`."""
    n = value / step
    if abs(n - round(n)) > 1e-6 * max(1.0, n) or round(n) < 1:
        raise DesignError(f"{what} ({value} s) must be a whole number of {step} s")
    return int(round(n))


def _check_duration(params: Parameters, duration: float) -> None:
    """Raise when `duration` (s) is shorter than MIN_PERIODS of the rig's slowest oscillation."""
    lam = poles(state_space(params))
    omega = lam.imag[lam.imag > 0]
    period = 2 * math.pi / float(np.min(omega)) if omega.size else 1.0
    if duration < MIN_PERIODS * period:
        raise DesignError(f"duration {duration} s is too short to excite the rig's modes: it needs at least "
                          f"{MIN_PERIODS} periods of its oscillation ({period:.3f} s each), "
                          f"{MIN_PERIODS * period:.2f} s")


def _basis(kind: str, t: np.ndarray, hold_samples: int, n_holds: int, frequencies: np.ndarray) -> np.ndarray:
    """P (len(t), n_z): the input at the times `t` per unit of each decision variable."""
    if kind == "holds":
        P = np.zeros((t.size, n_holds))
        P[np.arange(t.size), np.minimum(np.arange(t.size) // hold_samples, n_holds - 1)] = 1.0
        return P
    phase = 2 * np.pi * np.outer(t, frequencies)
    return np.hstack([np.cos(phase), np.sin(phase)])


@one_thread()  # the problem's sums, and so IPOPT's path, follow BLAS's thread count otherwise
def design(params: Parameters | None = None, free: Sequence[str] = ("Ks", "Beq1", "Beq2"),
           duration: float = 10.0, Ts: float = 1e-3, *, hold: float = 0.02, criterion: str = "D",
           parametrisation: str = "holds", v_max: float | None = None, x_max: float | None = None,
           margin: float = 0.02, deflection_max: float | None = None, outputs: Sequence[str] = DESIGN_OUTPUTS,
           noise: dict[str, float] | None = None, rigs: Sequence[Parameters] | None = None,
           band: tuple[float, float] = (0.2, 10.0), clamped: bool = False, seed: int = 0,
           max_iter: int = 1000, tol: float = 1e-4) -> Design:
    """The input that makes the parameters `free` best known from a run of `duration` s.

    Parameters
    ----------
    params
        The nominal rig (the handout's when None): the model, the limits' defaults.
    free
        Parameters the experiment is for, from ``estimation.experiment_design.fisher.DESIGN_PARAMETERS``.
    duration, Ts
        Length of the run (s) and the sample time of the lab software (s).
    hold
        Piecewise-constant input: the length of each hold (s, a multiple of `Ts`; 20-50 ms
        resolve the rig's modes). With a multisine, the spacing of the lifted states (the
        limits hold at every sample of the design grid either way).
    criterion
        ``"D"`` (maximise det F), ``"A"`` (minimise the sum of relative variances) or ``"E"``
        (maximise the smallest eigenvalue of F).
    parametrisation
        ``"holds"`` or ``"multisine"`` (amplitudes and phases of the harmonics of 1 / duration
        inside `band`).
    v_max, x_max, margin, deflection_max
        Voltage limit (V; the rig's by default), track limit from centre and the margin kept
        clear of it (m; the rig's safety limit by default), optional spring-deflection limit (m).
    outputs
        Measured positions (``xc``, ``x2``).
    noise
        Noise standard deviation (m) per output; the encoders' (:func:`estimation.experiment_design.fisher.sensor_noise`)
        when None.
    rigs
        Robust design: the criterion is averaged over these rigs (e.g.
        :func:`estimation.box_rigs` or the rigs `FitResult.sample` draws from a fit);
        the limits are kept on the nominal rig.
    band
        Multisine frequency band (Hz).
    clamped
        The IP02 cart clamped: always an error (the input would not reach the load cart).
    seed
        Seed of the starting PRBS.
    max_iter, tol
        IPOPT's iteration limit and tolerance.

    Returns
    -------
    Design
        The input, its Cramér-Rao bounds on the log's own grid, the predicted states and their envelope.

    Raises
    ------
    DesignError
        Unknown names or settings, limits beyond the rig or leaving the carts no room, a
        duration too short for the rig's modes or not a whole number of holds, more than
        ``MAX_VARIABLES`` input variables, a parameter the outputs cannot identify, a rig
        with Coulomb friction (the design's information is exact for the viscous model only).
    DesignConvergenceError
        IPOPT did not converge (nothing is returned as a design).

    Examples
    --------
    >>> from lfjc_opt import Parameters
    >>> from estimation import design
    >>> experiment = design(Parameters(), free=("Ks",), duration=2.0, max_iter=30)
    >>> experiment.vm.shape, bool(abs(experiment.vm).max() <= Parameters().v_max)
    ((2001,), True)
    """
    t_start = time.perf_counter()
    params = Parameters.handout() if params is None else params
    free, outputs = check_design_free(free, outputs, clamped)
    if criterion not in CRITERIA:
        raise DesignError(f"unknown criterion {criterion!r}; valid: {', '.join(CRITERIA)}")
    if parametrisation not in PARAMETRISATIONS:
        raise DesignError(f"unknown parametrisation {parametrisation!r}; valid: {', '.join(PARAMETRISATIONS)}")
    try:
        limits = Limits.for_rig(params, v_max, x_max, margin, deflection_max)
    except ParameterError as exc:
        raise DesignError(str(exc)) from exc
    Ts = require_sample_time(Ts, DesignError, "Ts")
    max_iter = require_count("max_iter", max_iter, 1, 1_000_000, DesignError)
    seed = require_count("seed", seed, 0, MAX_SEED, DesignError)
    tol = require_positive("tol", tol, DesignError)
    n_fine = _samples(require_positive("duration", duration, DesignError), Ts, "duration")
    hold_samples = _samples(require_positive("hold", hold, DesignError), Ts, "hold")
    n_holds = _samples(duration, hold, "duration")
    _check_duration(params, duration)
    ratio = max(r for r in range(1, hold_samples + 1) if hold_samples % r == 0 and (r * Ts <= DESIGN_STEP or r == 1))
    L, step_d = hold_samples // ratio, ratio * Ts  # design-grid samples per hold, design-grid step
    frequencies = np.array([])
    if parametrisation == "multisine":
        lo, hi = (require_positive("band", f, DesignError) for f in band)
        if lo >= hi:
            raise DesignError(f"band must be (low, high) in Hz with low < high, got {band}")
        k = np.arange(1, int(math.floor(hi * duration + 1e-9)) + 1)
        frequencies = k[k / duration >= lo] / duration
        if frequencies.size < 2:
            raise DesignError(f"band {band} Hz holds fewer than 2 harmonics of 1/{duration} s")
    n_z = n_holds if parametrisation == "holds" else 2 * frequencies.size
    if n_z > MAX_VARIABLES:
        raise DesignError(f"{n_z} input variables exceed the {MAX_VARIABLES} a design handles: use longer holds, "
                          "a narrower band or a shorter run")
    if (n_fine + 1) * n_z > MAX_BASIS:
        raise DesignError(f"a {duration:g} s run at Ts = {Ts:g} s with {n_z} input variables needs a "
                          f"{n_fine + 1} x {n_z} input basis ({8e-9 * (n_fine + 1) * n_z:.3g} GB), over the "
                          f"{MAX_BASIS:.0e} entries ({8e-9 * MAX_BASIS:.1f} GB) a design allocates: use longer holds, "
                          "a shorter run or a longer Ts")
    noise = noise_levels(params, outputs, noise)
    rigs = (params,) if not rigs else tuple(rigs)
    if not all(isinstance(r, Parameters) for r in rigs):
        raise DesignError("rigs must be a sequence of Parameters (e.g. box_rigs(params) or fit_result.sample(8, seed=0))")

    t_design = np.arange(n_holds * L) * step_d
    t_fine = np.arange(n_fine + 1) * Ts
    P = _basis(parametrisation, t_design, L, n_holds, frequencies)
    P_fine = _basis(parametrisation, t_fine, hold_samples, n_holds, frequencies)
    nlp, hess_lag, x0, lbx, ubx, lbg, ubg, Q, n_z = _problem(
        params, rigs, free, outputs, noise, limits, P, L, step_d, criterion,
        _start(params, limits, P_fine, parametrisation, hold, frequencies, seed, t_fine, hold_samples, n_holds),
        math.sqrt(ratio), parametrisation == "multisine")
    solver = ca.nlpsol("design", "ipopt", nlp, {
        "hess_lag": hess_lag, "print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
        "ipopt.max_iter": int(max_iter), "ipopt.tol": tol, "ipopt.mu_strategy": "adaptive",
        "ipopt.jac_c_constant": "yes", "ipopt.jac_d_constant": "yes"})
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    stats = solver.stats()
    if stats["return_status"] not in ACCEPTED:
        raise DesignConvergenceError(f"IPOPT did not find a design: status {stats['return_status']!r} after "
                                     f"{stats['iter_count']} iterations (try a longer max_iter, looser limits "
                                     "or a longer hold)")
    z = np.asarray(sol["x"]).ravel()[:n_z]
    vm = limits.u_max * (P_fine @ z)
    vm[-1] = 0.0
    states = simulate_states(params, t_fine, vm)
    factor = 1.0
    if max(limits.usage(states), np.max(np.abs(vm)) / limits.u_max) > 1.0:
        # an excursion between design-grid samples (states, or a multisine's peak): shrink into the limits
        factor = largest_amplitude(vm, params, limits, Ts)
        vm, states = factor * vm, simulate_states(params, t_fine, factor * vm)
    info = information(vm, params, free, Ts=Ts, outputs=outputs, noise=noise)
    coarse = Information(free, factor**2 * np.einsum("m,ijmn,n->ij", z, Q, z), info.nominal)
    grid_error = max(abs(coarse.relative_stderr[n] / info.relative_stderr[n] - 1) for n in free)
    by_rig = tuple(information(vm, r, free, Ts=Ts, outputs=outputs, noise=noise) for r in rigs) if len(rigs) > 1 else ()
    multisine = None
    if parametrisation == "multisine":
        a, b = limits.u_max * factor * z[:frequencies.size], limits.u_max * factor * z[frequencies.size:]
        multisine = Multisine(frequencies, np.hypot(a, b), np.arctan2(-b, a))
    log = Log(t=t_fine, vm=vm, xc=states[:, 0], x2=states[:, 1], name=f"{criterion}-optimal design")
    return Design(log=log, states=states, information=info, rig_information=by_rig, envelope=envelope(states),
                  limits=limits, criterion=criterion, parametrisation=parametrisation, hold=hold,
                  multisine=multisine, grid_step=step_d, grid_error=float(grid_error), shrink=float(min(factor, 1.0)),
                  status=stats["return_status"], iterations=int(stats["iter_count"]),
                  seconds=time.perf_counter() - t_start, params=params)


def _start(params: Parameters, limits: Limits, P_fine: np.ndarray, parametrisation: str, hold: float,
           frequencies: np.ndarray, seed: int, t: np.ndarray, hold_samples: int, n_holds: int) -> np.ndarray:
    """The starting z: a PRBS over the holds (or a Schroeder-phase multisine) scaled into the limits."""
    if parametrisation == "holds":
        shape = prbs(t, 1.0, hold, seed)
        z = shape[::hold_samples][:n_holds]
    else:
        k = np.arange(1, frequencies.size + 1)
        phase = -np.pi * k * (k - 1) / frequencies.size
        z = np.concatenate([np.cos(phase), -np.sin(phase)])
    shape = P_fine @ z
    return z * largest_amplitude(shape, params, limits, t[1] - t[0]) / limits.u_max


def _problem(params: Parameters, rigs: tuple[Parameters, ...], free: tuple[str, ...], outputs: tuple[str, ...],
             noise: dict[str, float], limits: Limits, P: np.ndarray, L: int, step: float,
             criterion: str, z0: np.ndarray, weight: float, multisine: bool) -> tuple:
    """The NLP (dict for nlpsol) with its exact Hessian, its start and bounds, the nominal rig's
    information Q (p, p, n_z, n_z), and len(z)."""
    (n_d, n_z), p = P.shape, len(free)
    M = n_d // L
    z = ca.MX.sym("z", n_z)
    X = ca.MX.sym("X", 4, M)  # scaled states at the end of every hold
    basis = ca.sparsify(ca.DM(P))
    # the input (over v_max) on the design grid: P z for holds (sparse); a multisine's dense P z
    # is lifted into variables of its own, joined by one equality, so the dynamics stay sparse
    lifted = ca.MX.sym("u", n_d if multisine else 0)
    u = limits.u_max * (lifted if multisine else basis @ z)  # (n_d, 1)
    Phi, Gamma = _interval_maps(params, step, L)
    scale = ca.repmat(ca.DM(NODE_SCALE), 1, M)
    Xs = X * scale
    starts = ca.horzcat(ca.DM.zeros(4, 1), Xs[:, :-1])
    inside = ca.DM(Phi) @ starts + ca.DM(Gamma) @ ca.reshape(u, L, M)  # (4 L, M): every sample of every hold
    ends = inside[4 * (L - 1):, :]
    g, lbg, ubg = [ca.vec((ends - Xs) / scale)], [np.zeros(4 * M)], [np.zeros(4 * M)]
    for row in (0, 1):  # both carts on the track at every design-grid sample
        g.append(ca.vec(inside[row::4, :]))
        lbg.append(np.full(n_d, -limits.position))
        ubg.append(np.full(n_d, limits.position))
    deflection = inside[0::4, :] - inside[1::4, :]
    if limits.deflection_max is not None:
        g.append(ca.vec(deflection))
        lbg.append(np.full(n_d, -limits.deflection_max))
        ubg.append(np.full(n_d, limits.deflection_max))
    g.append(deflection[-1, -1])
    lbg.append([-REST_DEFLECTION])
    ubg.append([REST_DEFLECTION])
    if multisine:  # |u| <= v_max at every design-grid sample: bounds on the lifted input
        g.append(basis @ z - lifted)
        lbg.append(np.zeros(n_d))
        ubg.append(np.zeros(n_d))
        lbz, u0 = np.concatenate([np.full(n_z, -np.inf), -np.ones(n_d)]), P @ z0
    else:
        lbz, u0 = -np.ones(n_z), np.zeros(0)
    ubz = -lbz
    lbX, ubX = np.full((4, M), -np.inf), np.full((4, M), np.inf)
    lbX[2:, -1], ubX[2:, -1] = -REST_SPEED / NODE_SCALE[2:], REST_SPEED / NODE_SCALE[2:]

    loss = _loss_with_derivatives(criterion, p)
    nominal_Q = limits.u_max**2 * quadratic_information(params, params, free, outputs, noise, P, step, weight)
    _check_identifiable(np.einsum("m,ijmn,n->ij", z0, nominal_Q, z0), free)
    f, hess = 0, 0
    for rig in rigs:
        Q = nominal_Q if rig is params else \
            limits.u_max**2 * quadratic_information(rig, params, free, outputs, noise, P, step, weight)
        Q = Q / math.exp(np.linalg.slogdet(np.einsum("m,ijmn,n->ij", z0, Q, z0))[1] / p)  # F = O(1) at the start
        rig_f, rig_hess = _quadratic_loss(loss, Q, z)
        f, hess = f + rig_f / len(rigs), hess + rig_hess / len(rigs)
    x = ca.vertcat(z, lifted, ca.vec(X))
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", sum(e.size1() for e in g))
    hess_lag = ca.Function("hess_lag", [x, ca.MX.sym("p", 0), lam_f, lam_g],
                           [ca.triu(ca.diagcat(lam_f * hess, ca.MX(lifted.numel() + 4 * M, lifted.numel() + 4 * M)))],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
    X0 = _start_states(params, limits, P, z0, step)[:, L - 1::L]
    nlp = {"x": x, "f": f, "g": ca.vertcat(*g)}
    return (nlp, hess_lag, np.concatenate([z0, u0, X0.ravel(order="F")]), np.concatenate([lbz, lbX.ravel(order="F")]),
            np.concatenate([ubz, ubX.ravel(order="F")]), np.concatenate(lbg), np.concatenate(ubg), nominal_Q, n_z)


def _interval_maps(params: Parameters, step: float, L: int) -> tuple[np.ndarray, np.ndarray]:
    """Phi (4 L, 4) and Gamma (4 L, L): the states after each of L samples of `step` s of the RK4
    map (linear without Coulomb friction), ``x_j = Phi_j x_0 + Gamma_j u``, stacked."""
    F = rk4_sample(step, substeps_for(step, params), "voltage", v_coulomb=params.v_coulomb, coulomb=False)
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u")
    jac = ca.Function("linearised", [x, u], [ca.jacobian(F(x, u, parameter_vector(params)), ca.vertcat(x, u))])
    AB = np.asarray(jac(np.zeros(4), 0.0))
    A, B = AB[:, :4], AB[:, 4]
    Phi, Gamma = np.zeros((4 * L, 4)), np.zeros((4 * L, L))
    power = np.eye(4)
    for j in range(L):
        power = A @ power
        Phi[4 * j:4 * j + 4] = power
        Gamma[4 * j:4 * j + 4, j] = B
        if j:
            Gamma[4 * j:4 * j + 4, :j] = A @ Gamma[4 * (j - 1):4 * j, :j]
    return Phi, Gamma


def _loss_with_derivatives(criterion: str, p: int) -> ca.Function:
    """``(F (p, p)) -> (loss, d loss / d vec F (p², 1), d² loss / d vec F² (p², p²))`` for `criterion`."""
    F = ca.SX.sym("F", p, p)
    value = criterion_loss(criterion, p)(F)
    grad, hess = ca.gradient(value, ca.vec(F)), ca.hessian(value, ca.vec(F))[0]
    return ca.Function("loss", [F], [value, grad, hess])


def _quadratic_loss(loss: ca.Function, Q: np.ndarray, z: ca.MX) -> tuple[ca.MX, ca.MX]:
    """The loss of ``F_ij = zᵀ Q_ij z`` (Q (p, p, n_z, n_z)) and its exact Hessian in z (n_z, n_z):
    ``Σ_ij l_ij 2 Q_ij + 4 Vᵀ l'' V`` with ``V`` the rows ``(Q_ij z)ᵀ``, l' and l'' the loss's
    derivatives in F."""
    p = Q.shape[0]
    constants = {(i, j): ca.MX(ca.DM(Q[i, j])) for i in range(p) for j in range(i, p)}
    products = {key: c @ z for key, c in constants.items()}
    pair = [[products[(min(i, j), max(i, j))] for j in range(p)] for i in range(p)]
    F = ca.blockcat([[ca.dot(z, pair[i][j]) for j in range(p)] for i in range(p)])
    V = ca.horzcat(*[pair[i][j] for j in range(p) for i in range(p)])  # (n_z, p²), vec (column-major) order
    value, grad, hess = loss(F)
    curvature = sum(2 * grad[i + j * p] * constants[(min(i, j), max(i, j))] for i in range(p) for j in range(p))
    return value, curvature + 4 * V @ hess @ V.T


def _start_states(params: Parameters, limits: Limits, P: np.ndarray, z0: np.ndarray, step: float) -> np.ndarray:
    """The scaled states (4, n_d) after every design-grid sample under the starting input."""
    vm = np.append(limits.u_max * (P @ z0), 0.0)
    states = simulate_states(params, np.arange(vm.size) * step, vm)
    return (states[1:] / NODE_SCALE).T


def _check_identifiable(F: np.ndarray, free: tuple[str, ...]) -> None:
    """Raise when the information F (p, p) leaves a parameter of `free` undetermined."""
    lam, vec = np.linalg.eigh(F)
    if not np.all(np.isfinite(lam)) or lam[0] <= IDENTIFIABLE_RATIO * lam[-1]:
        weak = free[int(np.argmax(np.abs(vec[:, 0])))]
        raise DesignError(f"{weak} cannot be identified from the outputs: the information about "
                          f"{', '.join(free)} is singular (smallest/largest eigenvalue {lam[0] / lam[-1]:.1e})")
