"""Four standard identifications of the two-cart rig, beside the toolkit's grey-box fit in
``benchmarks/realrig.py``: trained on the same position runs, scored by the same 0.2 s-ahead
prediction fit (windows every 0.05 s, each from the measured state, per cart; see
:mod:`estimation.fitting.prediction`).

- :class:`LabStructure`: ``scipy.optimize.least_squares`` over the lab's model structure (two
  masses, a spring, viscous and tanh-Coulomb friction with the sign smoothed over 1 mm/s, the
  command a force in volt units, no input limit), simulated by a fixed-step RK4 in numpy at
  the log's rate, its 0.2 s windows' residuals divided per run and cart by that cart's motion;
  started from the lab's values; finite-difference Jacobian over the logarithms of the values.
- :class:`ARX`: least squares (``numpy.linalg.lstsq``) on the runs decimated to 200 Hz, both
  positions predicted from 8 lags of both and 4 of the command, with a constant; its 0.2 s
  prediction is the model iterated 40 steps from the measured past.
- :class:`N4SID`: the subspace method (Van Overschee and De Moor's N4SID, 20 block rows, the
  oblique projection, identity weights) at 200 Hz, order 8, no direct feed-through; each window
  starts from the state that fits the last 0.1 s (21 samples of both positions, given the
  commands) by least squares, then simulates 40 steps. N4SID assumes the future commands
  uncorrelated with the noise, which a feedback loop breaks: on these closed-loop runs it is
  biased (a P loop simulated with a known 4-state plant gives a pole at 1.06 for 0.99).
- :class:`PBSID`: predictor-based subspace identification (Chiuso's PBSID), which holds under
  feedback: a VARX over the last 0.1 s (20 lags of the command and both positions) gives the
  innovation form's Markov parameters, their product with the past's data is cut to order 8
  by an SVD (the states), then C and [A B K] by least squares; each window starts from the
  state the last 0.1 s give, takes its measured start in through K and simulates 40 steps.

A peer takes position logs only: a velocity-only run gives no spring deflection to start a
window at. On 200 Hz the command of each 5 ms is the mean of its five 1 kHz samples (what acts
over the step); a window near the log's start takes its first sample for the lags before it.
The 200 Hz predictions are interpolated linearly to the 1 kHz samples the metric compares.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import least_squares

from estimation.fitting.prediction import (
    PREDICTION_HORIZON,
    WINDOW_SPACING,
    displacement_fit,
    moved,
    window_starts,
    window_steps,
)
from estimation.preprocessing.states import measured_states
from lfjc_opt.io.log import Log
from lfjc_opt.rig.presets import preset

__all__ = ["LabStructure", "ARX", "N4SID", "PBSID", "PEERS", "windows", "score", "simulate"]

CARTS = ("xc", "x2")
#: The lab structure's values, in this order (masses in V·s²/m, Ks in V/m, dampings in V·s/m, Coulomb in V).
VALUES = ("Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2")
#: Velocity scale of the peer's smoothed Coulomb sign (m/s).
V_SIGN = 1e-3
#: 1 kHz -> 200 Hz; output and input lags of the ARX model; block rows and order of the N4SID model.
FACTOR, NA, NB, BLOCKS, ORDER = 5, 8, 4, 20, 8


def windows(log: Log) -> tuple[np.ndarray, int, np.ndarray]:
    """The metric's window starts (W,), their length H (samples) and the measured states (n, 4)."""
    steps, stride = window_steps(log, PREDICTION_HORIZON, WINDOW_SPACING)
    return window_starts(log.n, steps, stride), steps, measured_states(log)


def score(log: Log, predicted: np.ndarray) -> dict[str, float]:
    """The prediction fit (%) per cart of `predicted` positions (W, H + 1, 2) over `log`'s windows."""
    measured = _positions(log)
    return {c: displacement_fit(measured[:, :, j], predicted[:, :, j]) for j, c in enumerate(CARTS)
            if moved(measured[:, :, j])}


def simulate(values: np.ndarray, x0: np.ndarray, U: np.ndarray, Ts: float, v_sign: float = V_SIGN) -> np.ndarray:
    """Positions (W, H + 1, 2) of the lab structure with `values` (7, as :data:`VALUES`) from the
    states `x0` (W, 4) driven by the held forces `U` (W, H; V), one RK4 step of `Ts` (s) a sample."""
    Mc, Mc2, Ks, B1, B2, F1, F2 = values

    def rhs(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        spring = Ks * (x[:, 0] - x[:, 1])
        a1 = (u - spring - B1 * x[:, 2] - F1 * np.tanh(x[:, 2] / v_sign)) / Mc
        a2 = (spring - B2 * x[:, 3] - F2 * np.tanh(x[:, 3] / v_sign)) / Mc2
        return np.stack([x[:, 2], x[:, 3], a1, a2], axis=1)

    out, x = np.empty((x0.shape[0], U.shape[1] + 1, 2)), x0.copy()
    out[:, 0] = x[:, :2]
    for k in range(U.shape[1]):
        u = U[:, k]
        k1 = rhs(x, u)
        k2 = rhs(x + 0.5 * Ts * k1, u)
        k3 = rhs(x + 0.5 * Ts * k2, u)
        k4 = rhs(x + Ts * k3, u)
        x = x + Ts / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[:, k + 1] = x[:, :2]
    return out


def _window_data(log: Log) -> tuple[np.ndarray, np.ndarray]:
    """The windows' measured start states (W, 4) and held commands (W, H) of `log`."""
    starts, steps, X = windows(log)
    return X[starts], log.vm[starts[:, None] + np.arange(steps)[None, :]]


class LabStructure:
    """The lab's structure fitted by ``scipy.optimize.least_squares`` (see the module)."""

    WHAT = "scipy least_squares over the lab's structure, tanh Coulomb over 1 mm/s, RK4 at 1 kHz, from the lab's values"

    def __init__(self, values: np.ndarray) -> None:
        self.values = values

    @classmethod
    def fit(cls, logs: Sequence[Log]) -> "LabStructure":
        data = [(log, *_window_data(log)) for log in logs]
        measured = [_positions(log) for log in logs]
        scales = [np.sqrt(np.sum((m - m[:, :1]) ** 2, axis=(0, 1))) for m in measured]  # (2,) per run

        def residuals(z: np.ndarray) -> np.ndarray:
            parts = [((simulate(np.exp(z), x0, U, log.Ts) - m) / s).ravel()
                     for (log, x0, U), m, s in zip(data, measured, scales)]
            r = np.concatenate(parts)
            return np.where(np.isfinite(r), r, 1e3)  # a diverged simulation: a large residual

        start = preset("lab").params
        z0 = np.log([getattr(start, n) for n in VALUES])
        return cls(np.exp(least_squares(residuals, z0, method="trf", max_nfev=200).x))

    def predict(self, log: Log) -> np.ndarray:
        return simulate(self.values, *_window_data(log), log.Ts)


def _positions(log: Log) -> np.ndarray:
    """The measured positions (W, H + 1, 2) over `log`'s windows."""
    starts, steps, X = windows(log)
    return X[starts[:, None] + np.arange(steps + 1)[None, :], :2]


def _decimated(log: Log) -> tuple[np.ndarray, np.ndarray]:
    """`log` at 200 Hz: positions (N, 2) at every 5th sample, the command (N,) averaged over each 5 ms."""
    X = measured_states(log)
    blocks = np.arange(0, log.n, FACTOR)
    return X[blocks, :2], np.add.reduceat(log.vm, blocks) / np.diff(np.append(blocks, log.n))


def _lags(z: np.ndarray, count: int, rows: np.ndarray) -> np.ndarray:
    """``z[k - 1], ..., z[k - count]`` for each k of `rows`: (len(rows), count, ...), the first
    sample standing for those before the log's start."""
    padded = np.concatenate([np.repeat(z[:1], count, axis=0), z])
    return np.stack([padded[rows + count - i] for i in range(1, count + 1)], axis=1)


def _to_1khz(coarse: np.ndarray, steps: int) -> np.ndarray:
    """Windows (W, steps / FACTOR + 1, 2) at 200 Hz interpolated linearly to (W, steps + 1, 2)."""
    j = np.arange(steps + 1)
    lo, frac = j // FACTOR, (j % FACTOR / FACTOR)[None, :, None]
    hi = np.minimum(lo + 1, coarse.shape[1] - 1)
    return (1 - frac) * coarse[:, lo] + frac * coarse[:, hi]


def _coarse_windows(log: Log) -> tuple[np.ndarray, int, int]:
    """The metric's windows of `log` on 200 Hz: their starts (W,), length in 1 kHz and in 200 Hz samples."""
    starts, steps, _ = windows(log)
    if np.any(starts % FACTOR) or steps % FACTOR:
        raise ValueError(f"log {log.name!r}: windows that do not fall on the 200 Hz samples")
    return starts // FACTOR, steps, steps // FACTOR


class ARX:
    """Multi-output ARX(8, 4) with a constant, fitted by least squares at 200 Hz (see the module)."""

    WHAT = "numpy lstsq, both positions from 8 lags of both and 4 of the command, iterated 40 steps"

    def __init__(self, theta: np.ndarray) -> None:
        self.theta = theta  # (2 NA + NB + 1, 2)

    @staticmethod
    def _regressors(ylags: np.ndarray, ulags: np.ndarray) -> np.ndarray:
        return np.concatenate([ylags.reshape(ylags.shape[0], -1), ulags, np.ones((ylags.shape[0], 1))], axis=1)

    @classmethod
    def fit(cls, logs: Sequence[Log]) -> "ARX":
        rows, targets = [], []
        for log in logs:
            y, u = _decimated(log)
            k = np.arange(NA, len(y))
            rows.append(cls._regressors(_lags(y, NA, k), _lags(u, NB, k)))
            targets.append(y[k])
        return cls(np.linalg.lstsq(np.concatenate(rows), np.concatenate(targets), rcond=None)[0])

    def predict(self, log: Log) -> np.ndarray:
        y, u = _decimated(log)
        K, steps, coarse = _coarse_windows(log)
        ylags, ulags = _lags(y, NA, K + 1), _lags(u, NB, K + 1)  # the lags of sample K + 1
        out = [y[K]]
        for _ in range(coarse):
            nxt = self._regressors(ylags, ulags) @ self.theta
            out.append(nxt)
            ylags = np.concatenate([nxt[:, None], ylags[:, :-1]], axis=1)
            ulags = np.concatenate([u[K + len(out) - 1][:, None], ulags[:, :-1]], axis=1)
        return _to_1khz(np.stack(out, axis=1), steps)


def _hankel(z: np.ndarray, first: int, rows: int, cols: int) -> np.ndarray:
    """Block Hankel matrix (rows d, cols) of `z` (N, d) whose block row r holds z[first + r :][:cols]."""
    return np.concatenate([z[first + r:first + r + cols].T for r in range(rows)])


def _oblique(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """The oblique projection A /_C B of the row spaces: the part of A's regression on [B; C] carried by B."""
    coef = np.linalg.lstsq(np.concatenate([B, C]).T, A.T, rcond=None)[0].T
    return coef[:, :B.shape[0]] @ B


class N4SID:
    """An order-8 state-space model by N4SID at 200 Hz, predicted from the state that fits each
    window's past (see the module)."""

    WHAT = "subspace identification, 20 block rows, the state fitted to each window's past 0.1 s"

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, y0: np.ndarray, u0: float) -> None:
        self.A, self.B, self.C, self.y0, self.u0 = A, B, C, y0, u0

    @classmethod
    def fit(cls, logs: Sequence[Log]) -> "N4SID":
        data = [_decimated(log) for log in logs]
        y0 = np.mean(np.concatenate([y for y, _ in data]), axis=0)
        u0 = float(np.mean(np.concatenate([u for _, u in data])))
        i, l = BLOCKS, 2
        blocks = {"Up": (0, 0, i), "Uf": (0, i, i), "Yp": (1, 0, i), "Yf": (1, i, i), "Upp": (0, 0, i + 1),
                  "Ufm": (0, i + 1, i - 1), "Ypp": (1, 0, i + 1), "Yfm": (1, i + 1, i - 1), "Yi": (1, i, 1),
                  "Ui": (0, i, 1)}  # name -> (signal: 0 u, 1 y; first block row; block rows)
        parts: dict[str, list[np.ndarray]] = {k: [] for k in blocks}
        for y, u in data:
            signals = ((u - u0)[:, None], y - y0)
            for name, (which, first, rows) in blocks.items():
                parts[name].append(_hankel(signals[which], first, rows, len(y) - 2 * i + 1))
        H = {k: np.concatenate(v, axis=1) for k, v in parts.items()}
        Oi = _oblique(H["Yf"], np.concatenate([H["Up"], H["Yp"]]), H["Uf"])
        Om = _oblique(H["Yfm"], np.concatenate([H["Upp"], H["Ypp"]]), H["Ufm"])
        U, s, _ = np.linalg.svd(Oi, full_matrices=False)
        gamma = U[:, :ORDER] * np.sqrt(s[:ORDER])
        Xi, Xn = np.linalg.pinv(gamma) @ Oi, np.linalg.pinv(gamma[:-l]) @ Om
        AB = np.linalg.lstsq(np.concatenate([Xi, H["Ui"]]).T, Xn.T, rcond=None)[0].T
        C = np.linalg.lstsq(Xi.T, H["Yi"].T, rcond=None)[0].T
        return cls(AB[:, :ORDER], AB[:, ORDER], C, y0, u0)

    def predict(self, log: Log) -> np.ndarray:
        y, u = _decimated(log)
        y, u = y - self.y0, u - self.u0
        K, steps, coarse = _coarse_windows(log)
        p = BLOCKS  # the past the state is fitted to: y[K - p .. K], u[K - p .. K - 1]
        powers = [np.linalg.matrix_power(self.A, m) for m in range(p + 1)]
        O = np.concatenate([self.C @ P for P in powers])  # (2 (p + 1), n)
        T = np.zeros((2 * (p + 1), p))  # the past inputs' part of the past outputs
        for m in range(1, p + 1):
            for r in range(m):
                T[2 * m:2 * m + 2, r] = self.C @ powers[m - 1 - r] @ self.B
        ypast = np.concatenate([y[:1].repeat(p, axis=0), y])[K[:, None] + np.arange(p + 1)]  # (W, p + 1, 2)
        upast = np.concatenate([u[:1].repeat(p), u])[K[:, None] + np.arange(p)]  # (W, p)
        first = np.linalg.lstsq(O, (ypast.reshape(len(K), -1) - upast @ T.T).T, rcond=None)[0].T  # x[K - p]
        x = first @ powers[p].T + upast @ np.stack([powers[p - 1 - r] @ self.B for r in range(p)])
        out = [y[K]]
        for m in range(coarse):
            x = x @ self.A.T + np.outer(u[K + m], self.B)
            out.append(x @ self.C.T)
        return _to_1khz(np.stack(out, axis=1) + self.y0, steps)


class PBSID:
    """An order-8 innovation-form model by predictor-based subspace identification at 200 Hz,
    consistent under feedback (see the module)."""

    WHAT = "closed-loop subspace (PBSID), VARX over 0.1 s, the state from each window's past 0.1 s"

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, K: np.ndarray, T: np.ndarray,
                 y0: np.ndarray, u0: float) -> None:
        self.A, self.B, self.C, self.K, self.T, self.y0, self.u0 = A, B, C, K, T, y0, u0

    @staticmethod
    def _past(y: np.ndarray, u: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The past ``z[k - 1], ..., z[k - p]`` of z = [u, y] for each k of `rows`, flattened (len(rows), 3 p)."""
        return _lags(np.concatenate([u[:, None], y], axis=1), BLOCKS, rows).reshape(len(rows), -1)

    @classmethod
    def fit(cls, logs: Sequence[Log]) -> "PBSID":
        data = [_decimated(log) for log in logs]
        y0 = np.mean(np.concatenate([y for y, _ in data]), axis=0)
        u0 = float(np.mean(np.concatenate([u for _, u in data])))
        data = [(y - y0, u - u0) for y, u in data]
        rows = [np.arange(BLOCKS, len(y)) for y, _ in data]
        Z = [cls._past(y, u, k) for (y, u), k in zip(data, rows)]
        phi = np.linalg.lstsq(np.concatenate(Z), np.concatenate([y[k] for (y, _), k in zip(data, rows)]),
                              rcond=None)[0].T  # (2, 3 p): the predictor's Markov parameters C Ã^(j-1) [B K], lag j
        d = 3
        M = np.zeros((2 * BLOCKS, d * BLOCKS))  # Γ_f K_p: block (i, j) = C Ã^(i + j - 1) [B K] for i + j < p, else 0
        for i in range(BLOCKS):
            M[2 * i:2 * i + 2, :d * (BLOCKS - i)] = phi[:, d * i:]
        U, s, _ = np.linalg.svd(M @ np.concatenate(Z).T, full_matrices=False)
        T = np.linalg.pinv(U[:, :ORDER] * np.sqrt(s[:ORDER])) @ M  # the state from the past: x_k = T z_past(k)
        X = [z @ T.T for z in Z]
        C = np.linalg.lstsq(np.concatenate(X), np.concatenate([y[k] for (y, _), k in zip(data, rows)]), rcond=None)[0].T
        now = [np.concatenate([x[:-1], u[k[:-1], None], y[k[:-1]] - x[:-1] @ C.T], axis=1)
               for x, (y, u), k in zip(X, data, rows)]
        ABK = np.linalg.lstsq(np.concatenate(now), np.concatenate([x[1:] for x in X]), rcond=None)[0].T
        return cls(ABK[:, :ORDER], ABK[:, ORDER], C, ABK[:, ORDER + 1:], T, y0, u0)

    def predict(self, log: Log) -> np.ndarray:
        y, u = _decimated(log)
        y, u = y - self.y0, u - self.u0
        K, steps, coarse = _coarse_windows(log)
        x = self._past(y, u, K) @ self.T.T
        x = x @ self.A.T + np.outer(u[K], self.B) + (y[K] - x @ self.C.T) @ self.K.T  # takes y[K] in
        out = [y[K], x @ self.C.T]
        for m in range(1, coarse):
            x = x @ self.A.T + np.outer(u[K + m], self.B)
            out.append(x @ self.C.T)
        return _to_1khz(np.stack(out, axis=1) + self.y0, steps)


#: Name -> peer, in the order the tables list them.
PEERS = {"least_squares (lab structure)": LabStructure, "ARX(8,4) 200 Hz": ARX, "N4SID order 8 200 Hz": N4SID,
         "PBSID order 8 200 Hz": PBSID}
