"""Covariances of a least-squares fit: the white-noise one and one robust to correlated residuals.

At the solution of ``min ½|r(w)|² s.t. g(w) = 0`` a small change of the residuals moves the
estimates by ``δw = -P Jᵀ δr``, with ``P`` the top-left block of the inverse KKT matrix
(:func:`estimation.fitting.solver.kkt_covariance`, ``P = (JᵀJ)⁻¹`` without constraints). So

    Cov(θ) = Aᵀ Cov(r) A,    A = J P[:, θ]   (m, p), the influence of each residual on θ.

White residuals of variance σ² give the classical ``σ² P[θ, θ]``. A real rig's residuals are
not white: model error and coloured noise correlate them over tens to hundreds of samples,
and the classical interval is then far too narrow. The robust (sandwich, autocorrelation-
consistent) estimate takes ``Cov(r)`` as the stationary cross-covariance of each log's output
residuals, estimated from the residuals themselves and tapered by the Bartlett window (which
keeps it positive semi-definite) out to the bandwidth ``L`` of :func:`bandwidth`:

    Cov_robust(θ) = Σ_logs Σ_{|l| <= L} (1 - |l| / (L + 1)) Σ_k A_{k+l}ᵀ γ̂(l) A_k,
    γ̂_ij(l) = (1/n) Σ_k r_{k+l, i} r_{k, j},

evaluated in the frequency domain. Only ``γ̂`` is estimated (``A`` is known), so the estimate
stays good on a few thousand samples. Logs are independent experiments.

Overlapping prediction windows, each started at measured states, repeat samples, and the
noise of a window's start spreads over the whole window: there the windows' scores
``s_j = Σ_{rows of window j} A_row r_row`` (p,) are summed with their Bartlett-weighted lagged
products instead (:func:`window_covariance`), which assumes nothing about the residuals
within a window.

The influence ``A`` comes from the fit's exact Jacobian where it has one
(:class:`estimation.fitting.problem.Compiled`'s ``influence``, one evaluation), else from `p`
forward differences of the residual function along the columns of ``P`` (cheap for any
number of shooting nodes or windows). `benchmarks/interval_coverage.py`
measures the coverage of both kinds of interval.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

#: Step of the forward differences, in the decision vector's O(1) units.
DIFFERENCE_STEP = 1e-5
#: The residual auto-correlation is "gone" at the first lag inside ``±BAND_Z / sqrt(n)`` (99 %).
BAND_Z = 2.5758293035489
#: The bandwidth is this many times that lag (the Bartlett taper needs room to stay unbiased).
BANDWIDTH_FACTOR = 3
#: At most this fraction of the log's samples.
MAX_BANDWIDTH_FRACTION = 0.25
#: Overlapping windows: the bandwidth is this many times the windows that share a sample.
WINDOW_BANDWIDTH_FACTOR = 1


def influence(residuals: Callable[[np.ndarray], tuple[np.ndarray, ...]], w: np.ndarray,
              directions: np.ndarray, r: np.ndarray | None = None) -> np.ndarray:
    """``J @ directions`` (m, p): the residuals' derivative along each column of `directions`
    (n, p) at `w` (n,), by forward differences of ``residuals(w)[0]`` (m,) (`r`, the residuals
    at `w`, when given; a relative error of about 1e-5, ample for a covariance)."""
    r = residuals(w)[0] if r is None else r
    columns = []
    for d in np.asarray(directions, dtype=float).T:
        size = float(np.max(np.abs(d), initial=0.0))
        if size == 0.0:
            columns.append(np.zeros_like(r))
            continue
        h = DIFFERENCE_STEP / size
        columns.append((residuals(w + h * d)[0] - r) / h)
    return np.column_stack(columns)


def _autocovariance(R: np.ndarray, size: int) -> np.ndarray:
    """``γ̂_ij(l)`` (size, q, q) of the residual series `R` (n, q) on circular lags (negative
    lags at the end), the biased (positive semi-definite) estimate."""
    F = np.fft.rfft(R, size, axis=0)
    return np.fft.irfft(F[:, :, None] * np.conj(F[:, None, :]), size, axis=0) / R.shape[0]


def bandwidth(gamma: np.ndarray, n: int) -> int:
    """Bartlett bandwidth (samples): :data:`BANDWIDTH_FACTOR` times the first lag at which every
    output's auto-correlation (from `gamma` (size, q, q), see the module) is inside the 99 %
    white band ``BAND_Z / sqrt(n)``, at most ``n / 4``."""
    var = np.einsum("ii->i", gamma[0])
    scale = np.where(var > 0, var, 1.0)
    top = max(int(MAX_BANDWIDTH_FRACTION * n), 1)
    acf = np.abs(np.einsum("lii->li", gamma[1:top + 1])) / scale
    inside = ~np.any(acf > BAND_Z / np.sqrt(n), axis=1)   # lags 1 .. top
    first_inside = int(np.argmax(inside)) + 1 if np.any(inside) else acf.shape[0]
    return int(min(BANDWIDTH_FACTOR * first_inside, top))


def toeplitz_covariance(A: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, int]:
    """``Σ_{|l|<=L} (1 - |l|/(L+1)) Σ_k A_{k+l}ᵀ γ̂(l) A_k`` (p, p) and the bandwidth L used.

    Parameters
    ----------
    A
        Influence (n, q, p) of each sample's q output residuals on the p parameters.
    R
        The residuals (n, q) (time series, one column per output).
    """
    from scipy.fft import next_fast_len  # noqa: PLC0415  (scipy.fft costs the CLI 0.1 s to import)

    n, q, p = A.shape
    gamma = _autocovariance(R, next_fast_len(2 * n, real=True))
    L = bandwidth(gamma, n)
    size = next_fast_len(n + L + 1, real=True)  # no wrap-around for lags up to L
    lags = np.arange(L + 1)
    omega = np.zeros((size, q, q))
    omega[:L + 1] = gamma[:L + 1] * (1.0 - lags / (L + 1.0))[:, None, None]
    omega[size - L:] = gamma[gamma.shape[0] - L:] * (1.0 - lags[:0:-1] / (L + 1.0))[:, None, None] if L else 0.0
    spectrum = np.fft.rfft(omega, axis=0)                     # Ω̂_ij(ω), ω >= 0
    A_hat = np.fft.rfft(A, size, axis=0)                      # Â_ia(ω)
    weights = np.full(A_hat.shape[0], 2.0)                    # the negative frequencies, by symmetry
    weights[0] = 1.0
    if size % 2 == 0:
        weights[-1] = 1.0
    # plain loops, not BLAS: a threaded BLAS call here spins threads that slow the next fit down
    B = np.einsum("wij,wjb->wib", spectrum, A_hat)            # (Ω̂ Â)_ib(ω)
    cov = np.real(np.einsum("wia,wib->ab", np.conj(A_hat) * weights[:, None, None], B)) / size
    return 0.5 * (cov + cov.T), L


def window_covariance(S: np.ndarray, overlap: int) -> tuple[np.ndarray, int]:
    """Bartlett covariance ``Σ_{|l|<=L} (1 - |l|/(L+1)) Σ_j s_{j+l} s_jᵀ`` (p, p) of the window
    scores `S` (W, p) (windows in time order), and its bandwidth L (windows):
    :data:`WINDOW_BANDWIDTH_FACTOR` times `overlap`, the most windows that share a sample.

    At the optimum the scores sum to zero, as if demeaned, which biases the estimate low by the
    fraction ``(L + 1) / W`` (the Bartlett weights' sum over the windows); it is divided out."""
    W, p = S.shape
    L = int(min(WINDOW_BANDWIDTH_FACTOR * max(overlap, 1), max(W - 2, 0)))
    cov = S.T @ S
    for lag in range(1, L + 1):
        c = S[lag:].T @ S[:-lag] * (1.0 - lag / (L + 1.0))
        cov += c + c.T
    return cov / (1.0 - (L + 1.0) / W), L


def robust_covariance(residuals: Callable[[np.ndarray], tuple[np.ndarray, ...]], w: np.ndarray,
                      P_theta: np.ndarray, r: np.ndarray, rows: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
                      scale: np.ndarray,
                      exact: Callable[[np.ndarray], np.ndarray] | None = None) -> tuple[np.ndarray, tuple[int, ...]]:
    """The robust covariance (p, p) of the parameters ``θ = scale * w[:p]`` at the solution `w`
    (n,), in θ's units², and the bandwidth per log (samples, or windows for overlapping ones).

    Logs whose segments tile them (single or multiple shooting) take the stationary residual
    covariance (:func:`toeplitz_covariance`); logs of overlapping prediction windows, each
    started at measured states (whose noise then spreads over the window), take the Bartlett
    covariance of the windows' scores (:func:`window_covariance`).

    Parameters
    ----------
    residuals
        ``w -> (r (m,), ...)``, the weighted residuals.
    w
        The solution (n,).
    P_theta
        ``P[:, :p]`` (n, p): the columns of the constrained inverse of ``JᵀJ`` for the parameters.
    r
        The residuals at `w` (m,).
    rows
        Per log, ``(sample, output, segment)`` integer indices (m_e,) of each of its residual
        rows, the logs' rows stacked in order (``Σ m_e = m``); when they do not account for all
        m rows, the rows are taken as one series of one output.
    scale
        (p,) the parameters' scales: ``θ = scale * w[:p]``.
    exact
        ``D -> J D`` (m, p) at `w` for directions `D` (n, p), the exact influence; None: forward
        differences of `residuals` (:func:`influence`).
    """
    if sum(np.size(k) for k, _, _ in rows) != r.size:
        rows = [(np.arange(r.size), np.zeros(r.size, dtype=int), np.zeros(r.size, dtype=int))]
    A = influence(residuals, w, P_theta, r) if exact is None else exact(P_theta)
    p, total, bandwidths, offset = A.shape[1], np.zeros((A.shape[1], A.shape[1])), [], 0
    for k, j, seg in rows:
        k, j, seg = (np.asarray(v, dtype=int) for v in (k, j, seg))
        m = k.size
        if m == 0:
            bandwidths.append(0)
            continue
        k0 = k - k.min()
        n, q = int(k0.max()) + 1, int(j.max()) + 1
        count = np.zeros((n, q))
        np.add.at(count, (k0, j), 1.0)
        if count.max() > 1:  # overlapping windows
            scores = np.zeros((int(seg.max()) + 1, p))
            np.add.at(scores, seg, A[offset:offset + m] * r[offset:offset + m, None])
            cov, L = window_covariance(scores, int(count.max()))
        else:
            A_log, R = np.zeros((n, q, p)), np.zeros((n, q))
            A_log[k0, j], R[k0, j] = A[offset:offset + m], r[offset:offset + m]
            cov, L = toeplitz_covariance(A_log, R)
        total += cov
        bandwidths.append(L)
        offset += m
    return total * np.outer(scale, scale), tuple(bandwidths)
