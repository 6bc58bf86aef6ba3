"""A constrained Gauss-Newton / Levenberg-Marquardt solver for ``min ½|r(w)|²  s.t. g(w) = 0``.

Each iteration solves the linearised problem

    min_dw ½ |r + J dw|² + ½ lambda dwᵀ D dw   s.t.  g + G dw = 0,   D = diag(JᵀJ),

by its KKT system (entries on a bound that the gradient or the step pushes outwards held fixed), projects
the step onto the bounds, and accepts it (or a fraction of it)
when the ℓ1 merit ``½|r|² + rho |g|₁`` decreases (rho above the largest multiplier); otherwise
lambda grows.
Without constraints it is plain Levenberg-Marquardt. Gauss-Newton needs only first
derivatives, which CasADi gives exactly, and converges in a few iterations on a small-residual
fit such as a model against its own rig's data. A problem with kinks (a sharp stick-slip step)
may never pass the predicted-decrease test; a :class:`Plateau` then declares convergence when
the cost and the estimates have stopped moving.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: Solver outcomes; only "converged" is a usable fit.
STATUSES = ("converged", "max_iterations", "stalled", "non_finite")
LAMBDA_MIN, LAMBDA_MAX = 1e-12, 1e10
#: Step fractions tried along a Gauss-Newton step before lambda is raised.
BACKTRACK = tuple(0.5 ** k for k in range(16))
#: An entry this close to a bound (in w's O(1) units) is on it.
BOUND_TOUCH = 1e-12
#: A step taken with lambda at most this is a Gauss-Newton step: convergence is judged on it.
GAUSS_NEWTON_LAMBDA = 1e-3


@dataclass(frozen=True)
class SolverResult:
    """Solution `w` (n,), residuals `r` (m,), Gauss-Newton matrix `H` = JᵀJ (n, n), gaps `g` (q,)
    and their Jacobian `G` (q, n),
    `iterations` taken, `status` (one of :data:`STATUSES`) and the final `cost` ½|r|²."""

    w: np.ndarray
    r: np.ndarray
    H: np.ndarray
    g: np.ndarray
    G: np.ndarray
    iterations: int
    status: str
    cost: float


@dataclass(frozen=True)
class Plateau:
    """A convergence test besides the predicted decrease: converged when, over the last
    `iterations` accepted iterations, the cost changed by less than `cost_rtol` of itself and
    no entry of ``w`` moved by more than `step` (n,) (w's units; inf where unchecked)."""

    step: np.ndarray
    iterations: int = 3
    cost_rtol: float = 1e-6

    def reached(self, history: list[tuple[float, np.ndarray]]) -> bool:
        """Whether the accepted iterates `history` ``[(cost, w), ...]`` (oldest first) have settled."""
        if len(history) <= self.iterations:
            return False
        (cost0, w0), (cost1, w1) = history[-1 - self.iterations], history[-1]
        return abs(cost1 - cost0) <= self.cost_rtol * max(abs(cost1), 1e-300) \
            and bool(np.all(np.abs(w1 - w0) <= self.step))


def sum_squares(v: np.ndarray) -> float:
    """``Σ v²`` of `v` (any shape) by numpy's own summation, not a BLAS dot: OpenBLAS threads a
    dot of over 10 000 entries, and its threads then spin, stealing a core from the CasADi
    evaluation that follows (on a loaded 2-core machine that doubled a fit's time)."""
    with np.errstate(over="ignore", invalid="ignore"):  # a diverged trial step costs inf: rejected
        return float(np.sum(np.square(v)))


def _kkt(H: np.ndarray, G: np.ndarray) -> tuple[np.ndarray, float]:
    """The KKT matrix ``[[H, c Gᵀ], [c G, 0]]`` with the constraint rows scaled by ``c`` to the
    size of H (the solution's dw is unchanged; the multipliers come out divided by c)."""
    n, q = H.shape[0], G.shape[0]
    c = float(np.sqrt(max(np.max(np.abs(np.diag(H)), initial=0.0), 1.0)))
    K = np.zeros((n + q, n + q))
    K[:n, :n] = H
    K[:n, n:] = c * G.T
    K[n:, :n] = c * G
    return K, c


def _kkt_step(H: np.ndarray, grad: np.ndarray, G: np.ndarray, g: np.ndarray, lam: float) -> tuple[np.ndarray, np.ndarray]:
    n = H.shape[0]
    d = np.diag(H).copy()
    d = np.maximum(d, 1e-12 * max(float(d.max(initial=0.0)), 1.0))
    K, c = _kkt(H + lam * np.diag(d), G)
    rhs = np.concatenate([-grad, -c * g])
    try:
        sol = np.linalg.solve(K, rhs)
    except np.linalg.LinAlgError:
        sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
    return sol[:n], c * sol[n:]


def gauss_newton(jacobians: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
                 residuals: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
                 w0: np.ndarray, lower: np.ndarray, upper: np.ndarray, *, max_iter: int = 50,
                 tol: float = 1e-10, gap_tol: float = 1e-8,
                 callback: Callable[[int, float, float], None] | None = None,
                 plateau: Plateau | None = None) -> SolverResult:
    """Solve the bounded, equality-constrained least-squares problem from `w0`.

    Parameters
    ----------
    jacobians
        ``w -> (r (m,), JᵀJ (n, n), Jᵀr (n,), g (q,), G (q, n))``.
    residuals
        ``w -> (r, g)``, the cheap evaluation used to test a shortened trial step (a full step
        after an accepted full step is tested with `jacobians`, which it then needs anyway).
    w0, lower, upper
        Start and bounds (n,) (±inf where unbounded).
    max_iter
        Iteration limit.
    tol
        Converged when a Gauss-Newton step is predicted to decrease the cost by less than this
        fraction (and the gaps are below `gap_tol`).
    callback
        Called as ``callback(iteration, cost, max |gap|)`` after each accepted step.
    plateau
        Also converged when the accepted iterates settle (see :class:`Plateau`; the gaps must
        be below `gap_tol` too).
    """
    w = np.clip(w0, lower, upper)
    n = w.size

    def evaluate(point: np.ndarray) -> tuple[np.ndarray, ...]:
        r, H, grad, g, G = jacobians(point)  # G (q, n) even where it comes back flattened (n = 1)
        return r, np.reshape(H, (n, n)), np.reshape(grad, n), g, np.reshape(G, (np.size(g), n))

    r, H, grad, g, G = evaluate(w)
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(H))):
        return SolverResult(w, r, H, g, G, 0, "non_finite", float("nan"))
    lam, rho = 1e-6, 1.0
    expect_full = True  # after a full step was accepted, the next one likely is too
    status = "max_iterations"
    it = 0
    history = [(0.5 * sum_squares(r), w.copy())]
    for it in range(1, max_iter + 1):
        # Parameters on a bound that the gradient pushes further out are held there this step, and
        # so are those on a bound that the step would take out (the step is then solved again)
        at_lower, at_upper = w <= lower + BOUND_TOUCH, w >= upper - BOUND_TOUCH
        held = (at_lower & (grad > 0)) | (at_upper & (grad < 0))
        for _ in range(n + 1):
            E = np.eye(n)[held]
            dw, nu = _kkt_step(H, grad, np.vstack([G, E]), np.concatenate([g, np.zeros(E.shape[0])]), lam)
            out = ~held & ((at_lower & (dw < 0)) | (at_upper & (dw > 0)))
            if not out.any():
                break
            held |= out
        dw[held] = 0.0  # exactly: the KKT solve leaves rounding-level motion in a held entry
        nu = nu[:g.size]
        merit = 0.5 * sum_squares(r) + rho * float(np.sum(np.abs(g)))
        predicted = -float(grad @ dw + 0.5 * dw @ H @ dw)
        if (lam <= GAUSS_NEWTON_LAMBDA and predicted <= tol * max(merit, 1.0)
                and float(np.max(np.abs(g), initial=0.0)) <= gap_tol):
            status = "converged"  # a Gauss-Newton step would gain (almost) nothing
            break
        rho = max(rho, 2.0 * float(np.max(np.abs(nu), initial=0.0)))
        merit = 0.5 * sum_squares(r) + rho * float(np.sum(np.abs(g)))
        full = None
        for alpha in BACKTRACK:  # the full step, then shorter ones along it
            w_new = np.clip(w + alpha * dw, lower, upper)
            if alpha == 1.0 and expect_full:  # likely accepted: evaluate everything at once
                full = evaluate(w_new)
                r_new, g_new = full[0], full[3]
            else:
                r_new, g_new = residuals(w_new)
            merit_new = 0.5 * sum_squares(r_new) + rho * float(np.sum(np.abs(g_new)))
            if np.isfinite(merit_new) and merit_new <= merit:
                break
        if np.isfinite(merit_new) and merit_new <= merit:
            w = w_new
            r, H, grad, g, G = full if alpha == 1.0 and full is not None else evaluate(w)
            lam = max(lam / 10.0, LAMBDA_MIN) if alpha == 1.0 else lam * 10.0
            expect_full = alpha == 1.0
            if callback is not None:
                callback(it, 0.5 * sum_squares(r), float(np.max(np.abs(g), initial=0.0)))
            history.append((0.5 * sum_squares(r), w.copy()))
            if plateau is not None and plateau.reached(history) \
                    and float(np.max(np.abs(g), initial=0.0)) <= gap_tol:
                status = "converged"
                break
        else:
            lam *= 100.0
            expect_full = False
            if lam > LAMBDA_MAX:
                status = "stalled"
                break
    if not np.all(np.isfinite(w)):
        status = "non_finite"
    return SolverResult(w, r, H, g, G, it, status, 0.5 * sum_squares(r))


def kkt_covariance(H: np.ndarray, G: np.ndarray) -> np.ndarray:
    """``H⁻¹`` (H = JᵀJ, n × n) restricted to the constraint set ``G dw = 0``: the top-left block
    of the inverse KKT matrix (a pseudo-inverse where some direction is not identifiable)."""
    K, _ = _kkt(H, G)
    return np.linalg.pinv(K, hermitian=True)[:H.shape[0], :H.shape[0]]
