"""Honest uncertainty: the robust (autocorrelation-consistent) covariance and rigs sampled from it.

The coverage claims use short (2-3 s) synthetic runs and few seeds; `benchmarks/interval_coverage.py`
runs the same studies over more seeds (`benchmarks/results/coverage.txt`).
"""

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from test_estimation_common import HANDOUT, TRUE, driven

from estimation import FitWarning, UnusableFitError, fit
from estimation.results.uncertainty import influence, toeplitz_covariance

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from interval_coverage import FREE, coloured_log, coulomb_log  # noqa: E402


def test_influence_is_the_jacobian_along_each_direction():
    rng = np.random.default_rng(0)
    M, b, w, D = rng.standard_normal((30, 5)), rng.standard_normal(30), rng.standard_normal(5), rng.standard_normal((5, 2))
    A = influence(lambda v: (M @ v - b,), w, D)
    assert np.allclose(A, M @ D, rtol=1e-8, atol=1e-10)


def test_toeplitz_covariance_equals_the_direct_double_sum():
    """The FFT evaluation against ``Σ_k Σ_m A_kᵀ Ω(k - m) A_m`` written out."""
    rng = np.random.default_rng(1)
    n, q, p = 80, 2, 3
    A = rng.standard_normal((n, q, p))
    e = rng.standard_normal((n + 5, q))
    R = e[5:] + 0.8 * e[4:-1] + 0.5 * e[:-5]  # moving-average noise: correlated over a few lags
    cov, L = toeplitz_covariance(A, R)
    gamma = lambda l: sum(np.outer(R[k + l], R[k]) for k in range(n - l)) / n  # noqa: E731
    direct = np.zeros((p, p))
    for k in range(n):
        for m in range(n):
            lag = k - m
            if abs(lag) <= L:
                omega = gamma(lag) if lag >= 0 else gamma(-lag).T
                direct += (1 - abs(lag) / (L + 1)) * A[k].T @ omega @ A[m]
    assert L >= 1
    assert np.allclose(cov, direct, rtol=1e-9, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(cov) > -1e-12)


def test_robust_and_white_errors_agree_on_white_noise():
    r = fit(driven(0, duration=3.0), HANDOUT, FREE)
    for name in FREE:
        assert r.robust_stderr[name] == pytest.approx(r.stderr[name], rel=0.3)
    assert r.robust_covariance.shape == (3, 3) and np.allclose(r.robust_covariance, r.robust_covariance.T)


def _fits(make, seeds, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        return [fit(make(seed), HANDOUT, FREE, **options) for seed in seeds]


def _coverage(results, names, kind):
    inside = [lo <= getattr(TRUE, n) <= hi for r in results for n in names
              for lo, hi in [getattr(r, kind)[n]]]
    return float(np.mean(inside))


def test_robust_intervals_are_calibrated_with_coloured_noise():
    """AR(1) noise (0.98 per sample): the white intervals cover the truth under half the time,
    the robust ones 85-98 % (20 seeds x 3 parameters)."""
    results = _fits(coloured_log, range(20))
    assert _coverage(results, FREE, "ci95") < 0.5
    assert 0.85 <= _coverage(results, FREE, "robust_ci95") <= 0.98


def test_robust_intervals_are_calibrated_under_model_error():
    """A Coulomb rig fitted with a viscous model (a new PRBS input per seed): the white
    intervals on Ks miss most of the time; the robust ones cover at least 85 %, and are not just
    wide: the errors in robust standard errors have a spread near 1."""
    results = _fits(coulomb_log, range(12))
    z = np.array([(r.estimates["Ks"] - TRUE.Ks) / r.robust_stderr["Ks"] for r in results])
    assert _coverage(results, ("Ks",), "ci95") < 0.5
    assert _coverage(results, ("Ks",), "robust_ci95") >= 0.85
    assert 0.6 < np.std(z) < 1.4


def test_robust_errors_of_the_prediction_objective_match_the_spread_over_seeds():
    """Overlapping windows started at measured states: the white errors are several times too
    small; the robust ones (window scores) match the estimates' spread over 12 seeds."""
    results = _fits(lambda seed: driven(seed, duration=2.0), range(12), objective="prediction", velocities="free")
    for name in FREE:
        spread = np.std([r.estimates[name] for r in results], ddof=1)
        robust = np.mean([r.robust_stderr[name] for r in results])
        white = np.mean([r.stderr[name] for r in results])
        assert 0.6 < robust / spread < 1.6
        assert white / spread < 0.5


def test_sampled_rigs_follow_the_robust_covariance():
    r = fit(driven(0, duration=3.0), HANDOUT, FREE)
    rigs = r.sample(400, seed=3)
    values = np.array([[getattr(p, n) for n in FREE] for p in rigs])
    assert np.allclose(values.mean(axis=0), [r.estimates[n] for n in FREE], atol=0, rtol=1e-4)
    assert np.allclose(np.std(values, axis=0), [r.robust_stderr[n] for n in FREE], rtol=0.15)
    assert [p.Ks for p in r.sample(5, seed=3)] == [p.Ks for p in rigs[:5]]
    assert all(p.Mc == HANDOUT.Mc for p in rigs[:5])


def test_an_unusable_fit_gives_no_samples():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        r = fit(driven(0, duration=2.0), HANDOUT, FREE, max_iter=1)
    with pytest.raises(UnusableFitError):
        r.sample(10, seed=0)
