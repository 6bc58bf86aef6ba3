"""The least-squares graph: exact Jacobians against finite differences (RK4 and the stick-slip
step, offsets, weighted segments), pieces of a long simulation, the Coulomb-free graph, and the
buffered evaluation."""

import dataclasses

import numpy as np
import pytest

from estimation import EstimationError
from estimation.fitting import problem
from estimation.fitting.problem import Bound, Layout, Structure, compiled, segment_starts
from lfjc_opt.model import integrate
from lfjc_opt.model.eom import MODEL_PARAMETERS, parameter_vector
from lfjc_opt.model.integrate import StepTerms
from lfjc_opt.rig.parameters import Parameters

RIG = dataclasses.replace(Parameters.handout(), Fcoul1=0.2, Fcoul2=0.03, v_coulomb=1e-2)
STICK = dataclasses.replace(RIG, friction_law="stick-slip", dFstatic1=0.1, dFstatic2=0.02, x2_offset=1e-3,
                            xc_max=0.02)


def _problem(n, seg, rows, free, state_free, clamp=False, continuity=True, coulomb=True, experiments=1,
             rig=RIG, softness=0.0, weighted=False):
    layouts = tuple(Layout(n, 1e-3, segment_starts(n, seg), rows) for _ in range(experiments))
    names = tuple(MODEL_PARAMETERS[i] for i in free)
    rig = rig if coulomb else dataclasses.replace(rig, Fcoul1=0.0, Fcoul2=0.0, dFstatic1=0.0, dFstatic2=0.0)
    s = Structure(layouts, free, state_free, 1, "voltage", clamp, StepTerms.of(rig, names), False, continuity,
                  offsets=True, weighted=weighted)
    rng = np.random.default_rng(1)
    p = parameter_vector(rig, softness=softness)
    fixed = [p, np.where(p[list(free)] > 0, p[list(free)], 1e-3), np.full(len(state_free), 0.01)]
    for _ in range(experiments):
        u = 3.0 * np.sin(np.arange(n) * 0.02)[None, :]
        fixed += [u, 1e-3 * rng.normal(size=(len(rows), n)), np.full(len(rows), 50.0)]
        if weighted:
            fixed.append(rng.integers(0, 2, len(layouts[0].starts)).astype(float))
    w = np.concatenate([np.ones(len(free)), 0.3 * rng.normal(size=s.n_w - len(free))])
    return s, fixed, w


@pytest.mark.parametrize("case", [
    dict(n=300, seg=None, rows=(0, 1), free=(2, 3, 4), state_free=(0, 1, 2, 3)),
    dict(n=300, seg=70, rows=(1, 3), free=(0, 2, 7, 8), state_free=(0, 1, 2, 3), experiments=2),
    dict(n=300, seg=70, rows=(1,), free=(2, 4), state_free=(0, 1, 3), clamp=True),
    dict(n=300, seg=70, rows=(0, 1), free=(1, 3), state_free=(0, 1, 2, 3), continuity=False, coulomb=False),
    dict(n=300, seg=70, rows=(0, 1), free=(2, 7, 9, 11, 13, 14), state_free=(0, 1, 2, 3), rig=STICK, softness=0.3),
    dict(n=300, seg=70, rows=(0, 1), free=(2, 8, 13), state_free=(0, 1, 2, 3), continuity=False, rig=STICK,
         softness=1.0, weighted=True),
], ids=["single", "multiple-coulomb-2-logs", "clamped", "unjoined-no-coulomb", "stick-slip-offsets-stop",
        "stick-slip-weighted"])
def test_jacobians_match_finite_differences_of_the_residuals(case):
    s, fixed, w = _problem(**case)
    funcs = compiled(s)
    r, H, grad, g, G = Bound(funcs.jacobians, fixed)(w)
    residuals = Bound(funcs.residuals, fixed)
    r_plain, g_plain = residuals(w)
    assert np.allclose(r, r_plain, rtol=0, atol=1e-12) and np.allclose(g, g_plain, rtol=0, atol=1e-12)
    h = 1e-6
    columns = [(np.concatenate(residuals(w + h * e)) - np.concatenate(residuals(w - h * e))) / (2 * h)
               for e in np.eye(w.size)]
    J_fd = np.column_stack(columns)
    J_r, J_g = J_fd[:r.size], J_fd[r.size:]
    scale = np.max(np.abs(J_fd))
    assert np.max(np.abs(H - J_r.T @ J_r)) <= 1e-6 * np.max(np.abs(H))
    assert np.max(np.abs(grad - J_r.T @ r)) <= 1e-6 * max(np.max(np.abs(grad)), scale)
    assert G.shape == (g.size, w.size) and np.max(np.abs(G - J_g), initial=0.0) <= 1e-6 * scale
    D = np.random.default_rng(3).normal(size=(w.size, s.n_theta))  # the exact influence J D
    JD = Bound(funcs.influence, fixed)(w, D)[0]
    assert JD.shape == (r.size, s.n_theta) and np.max(np.abs(JD - J_r @ D)) <= 1e-6 * np.max(np.abs(J_r @ D))


def test_long_segments_are_chained_from_pieces(monkeypatch):
    s, fixed, w = _problem(n=300, seg=None, rows=(0, 1), free=(2, 3, 4), state_free=(0, 1, 2, 3))
    whole = [Bound(f, fixed)(w) for f in (compiled(s).jacobians, compiled(s).trajectories)]
    monkeypatch.setattr(integrate, "MAX_PIECE", 37)
    compiled.cache_clear()
    pieces = [Bound(f, fixed)(w) for f in (compiled(s).jacobians, compiled(s).trajectories)]
    compiled.cache_clear()
    for a, b in zip(sum(whole, ()), sum(pieces, ())):
        assert np.array_equal(a, b)


def test_coulomb_free_graph_equals_the_full_one_when_the_terms_are_zero():
    s, fixed, w = _problem(n=200, seg=50, rows=(0, 1), free=(2, 3), state_free=(0, 1, 2, 3), coulomb=False)
    full = dataclasses.replace(s, terms=dataclasses.replace(s.terms, coulomb=True))
    for a, b in zip(Bound(compiled(s).jacobians, fixed)(w), Bound(compiled(full).jacobians, fixed)(w)):
        assert np.allclose(a, b, rtol=1e-13, atol=0)


def test_bound_rejects_inputs_of_the_wrong_size():
    s, fixed, w = _problem(n=100, seg=None, rows=(0,), free=(2,), state_free=(0, 1, 2, 3))
    with pytest.raises(EstimationError, match=f"expected {len(MODEL_PARAMETERS)} values, got 8"):
        Bound(compiled(s).residuals, [fixed[0][:8]] + fixed[1:])


@pytest.mark.parametrize("weighted", [False, True])
def test_prediction_windows_in_one_mapped_call_give_the_window_by_window_graph(monkeypatch, weighted):
    """Windows started at the data with nothing of theirs free are evaluated by one mapped call
    (with a weight per window too); the sums are those of the window-by-window graph, and the
    Jacobian matches finite differences."""
    n, starts = 300, tuple(range(0, 260, 25))
    layouts = tuple(Layout(n, 1e-3, starts, rows, tuple(k + 41 for k in starts), (0, 4, 8)) for rows in ((0, 1), (1,)))
    s = Structure(layouts, (2, 3, 7), (), 1, "voltage", False, StepTerms.of(RIG, ("Ks", "Beq1", "Fcoul1")), True,
                  False, node_data=True, weighted=weighted)
    rng = np.random.default_rng(2)
    p = parameter_vector(RIG)
    fixed = [p, p[[2, 3, 7]], np.zeros(0)]
    for lay in layouts:
        fixed += [np.sin(np.arange(n) * 0.03)[None, :], 1e-3 * rng.normal(size=(len(lay.rows), n)),
                  np.full(len(lay.rows), 50.0), 1e-3 * rng.normal(size=(4, len(starts)))]
        if weighted:  # some windows out (a stop), the rest at full or half weight
            fixed.append(rng.choice([0.0, 0.5, 1.0], size=len(starts)))
    w = np.array([1.1, 0.9, 1.2])
    mapped = [Bound(getattr(compiled(s), k), fixed)(w) for k in ("residuals", "jacobians", "trajectories")]
    monkeypatch.setattr(problem, "MAX_PIECE", 0)  # too short for one piece: window by window
    compiled.cache_clear()
    looped = [Bound(getattr(compiled(s), k), fixed)(w) for k in ("residuals", "jacobians", "trajectories")]
    compiled.cache_clear()
    for a, b in zip(sum(mapped, ()), sum(looped, ())):
        assert a.shape == b.shape and np.allclose(a, b, rtol=1e-12, atol=1e-15)
    r, H, grad, _, _ = mapped[1]
    h = 1e-6
    J = np.column_stack([(Bound(compiled(s).residuals, fixed)(w + h * e)[0]
                          - Bound(compiled(s).residuals, fixed)(w - h * e)[0]) / (2 * h) for e in np.eye(3)])
    assert np.max(np.abs(H - J.T @ J)) <= 1e-6 * np.max(np.abs(H)) and np.allclose(grad, J.T @ r, rtol=1e-6)
    D = np.eye(3)[:, [2, 0, 1]] + 0.5
    assert np.allclose(Bound(compiled(s).influence, fixed)(w, D)[0], J @ D, rtol=1e-6, atol=1e-9 * np.max(np.abs(J)))


def test_the_exact_influence_of_one_free_parameter_is_a_column():
    s, fixed, w = _problem(n=300, seg=70, rows=(0, 1), free=(2,), state_free=(0, 1, 2, 3))
    funcs = compiled(s)
    D = np.random.default_rng(4).normal(size=(w.size, 1))
    residuals = Bound(funcs.residuals, fixed)
    h = 1e-6
    JD_fd = (residuals(w + h * D[:, 0])[0] - residuals(w - h * D[:, 0])[0]) / (2 * h)
    JD = problem.exact_influence(funcs, fixed, w)(D)
    assert JD.shape == (JD_fd.size, 1) and np.allclose(JD[:, 0], JD_fd, rtol=1e-6, atol=1e-6 * np.max(np.abs(JD_fd)))
