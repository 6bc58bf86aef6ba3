"""The exact linear rollout (no Coulomb term): closed forms, the CasADi RK4 graph, and fits."""


import numpy as np
import pytest
from scipy.linalg import expm
from test_estimation_common import HANDOUT, TRUE, driven, released

from estimation import fit
from estimation.fitting import least_squares as FIT
from estimation.fitting import linear_rollout, problem
from estimation.fitting.assembly import build_structure, problem_data
from estimation.fitting.linear_rollout import first_order, linear_compiled, linear_eligible, powers, zoh_derivatives

FREE = ("Ks", "Beq1", "Beq2")


def test_block_exponential_gives_the_scalar_zoh_and_its_derivative():
    """x' = a x + b u held over T: Ad = e^{aT}, Bd = b (e^{aT} - 1) / a, and their a-derivatives."""
    a, b, T = -3.0, 2.0, 0.01
    E, (dE,) = zoh_derivatives(np.array([[a, b], [0.0, 0.0]]), [np.array([[1.0, 0.0], [0.0, 0.0]])], T)
    e = np.exp(a * T)
    assert E[0, 0] == pytest.approx(e, rel=1e-13) and E[0, 1] == pytest.approx(b * (e - 1) / a, rel=1e-12)
    assert dE[0, 0] == pytest.approx(T * e, rel=1e-12)
    assert dE[0, 1] == pytest.approx(b * (a * T * e - (e - 1)) / a ** 2, rel=1e-9)


def test_first_order_recursion_and_powers_match_direct_loops():
    rng = np.random.default_rng(0)
    lam = np.array([1.0, 0.95, 0.99 * np.exp(0.02j), 0.3])
    b = rng.normal(size=(4, 2, 1500)) + 1j * rng.normal(size=(4, 2, 1500))
    z, direct = first_order(lam, b), np.zeros_like(b)
    for k in range(1, b.shape[2]):
        direct[:, :, k] = lam[:, None] * direct[:, :, k - 1] + b[:, :, k - 1]
    assert np.max(np.abs(z - direct)) < 1e-10 * np.max(np.abs(direct))
    Ad = expm(0.01 * rng.normal(size=(4, 4)))
    G = powers(Ad, 300)
    assert np.allclose(G[[0, 1, 63, 64, 65, 299]], [np.linalg.matrix_power(Ad, k) for k in (0, 1, 63, 64, 65, 299)],
                       rtol=1e-12, atol=1e-14)


def _problem(log, free=FREE, clamped=False):
    """The single-shooting fit's structure, start w and fixed inputs for `log` on the handout's rig."""
    logs, chosen = (log,), [("x2",) if clamped else ("xc", "x2")]
    structure = build_structure(logs, chosen, free, clamped, HANDOUT, "single", 0.1, True, "voltage", None,
                                False, None, (False,))
    w, _, _, fixed, _, _, _ = problem_data(logs, chosen, structure, free, HANDOUT, HANDOUT, None, None, [None])
    return structure, w, fixed


def _both(log, free, clamped=False):
    structure, w, fixed = _problem(log, free, clamped)
    assert linear_eligible(structure)
    return [[problem.Bound(getattr(c, k), fixed)(w) for k in ("jacobians", "trajectories")]
            for c in (linear_compiled(structure), problem.compiled(structure))]


@pytest.mark.parametrize("clamped", [False, True])
def test_linear_rollout_equals_the_rk4_graph_to_its_accuracy(clamped):
    log = released(2) if clamped else driven(2, duration=2.0)
    (lin_j, lin_x), (rk_j, rk_x) = _both(log, ("Ks", "Beq2") if clamped else FREE, clamped)
    assert np.max(np.abs(lin_x[0] - rk_x[0])) < 1e-8  # m: RK4's error at 1 kHz
    for a, b in zip(lin_j[:3], rk_j[:3]):  # r, JᵀJ, Jᵀr
        assert np.allclose(a, b, rtol=1e-5, atol=1e-6 * np.max(np.abs(b)))


def test_the_fft_fallback_equals_the_modal_recursion(monkeypatch):
    log = driven(2, duration=1.0)
    (modal_j, modal_x), _ = _both(log, FREE)
    monkeypatch.setattr(linear_rollout, "MODAL_CONDITION", 0.0)  # every Ad takes the FFT path
    linear_compiled.cache_clear()
    (fft_j, fft_x), _ = _both(log, FREE)
    linear_compiled.cache_clear()
    assert np.allclose(fft_x[0], modal_x[0], rtol=1e-9, atol=1e-12)
    for a, b in zip(fft_j[:3], modal_j[:3]):
        assert np.allclose(a, b, rtol=1e-8, atol=1e-9 * np.max(np.abs(b)))


def test_linear_fit_gives_the_rk4_fits_estimates_on_noisy_data(monkeypatch):
    log = driven(3, duration=3.0)
    linear = fit(log, HANDOUT, FREE)
    monkeypatch.setattr(FIT, "linear_eligible", lambda structure: False)
    rk4 = fit(log, HANDOUT, FREE)
    assert linear.converged and rk4.converged
    for name in FREE:
        assert linear.estimates[name] == pytest.approx(rk4.estimates[name], rel=1e-6)
        assert linear.stderr[name] == pytest.approx(rk4.stderr[name], rel=1e-3)
        assert linear.estimates[name] == pytest.approx(getattr(TRUE, name), rel=0.05)


def test_the_plain_jacobian_is_the_one_behind_jtj():
    structure, w, fixed = _problem(driven(2, duration=1.0))
    r, H, g, _, _ = problem.Bound(linear_compiled(structure).jacobians, fixed)(w)
    r2, J = problem.Bound(linear_rollout.LinearFunction(structure, "jacobian"), fixed)(w)
    assert np.array_equal(r, r2) and J.shape == (r.size, w.size)
    assert np.allclose(J.T @ J, H, rtol=1e-12) and np.allclose(J.T @ r, g, rtol=1e-10)


def test_an_exploding_trial_point_gives_non_finite_values_not_an_error():
    structure, w, fixed = _problem(driven(2, duration=1.0))
    w[0] = 1e300  # Ks: the matrix exponential overflows
    r, H, *_ = problem.Bound(linear_compiled(structure).jacobians, fixed)(w)
    assert not np.all(np.isfinite(r))
