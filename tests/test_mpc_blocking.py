"""Move blocking (``MPC(..., blocks=...)``): the input held over blocks of the horizon, its QP
against an independent reference, the rate limit between blocks, the fallback's shifted plan,
the command line and the C export."""

from __future__ import annotations

import dataclasses
import math
import shutil

import numpy as np
import pytest
from export_twin import Twin
from mpc_reference import reference_plan

from lfjc_opt import Parameters
from lfjc_opt.cli.main import main
from mpc import MPC, KalmanFilter, WeightError, export_c, simulate_closed_loop
from mpc.export.binding import ExportedLibrary, MeasurementTap, build, compiler, object_sizes
from mpc.qp.blocking import block_lengths, shifted_blocks

Ts = 0.01
RIG = dataclasses.replace(Parameters.handout(), v_max=5.0)
WEIGHTS = dict(Q=(10.0, 200.0, 0.5, 0.5), R=0.05)
S3 = dict(du_max=1.0, x_max=0.102)
GROWING = (1, 1, 1, 2, 3, 5, 8, 13, 16)
STRICT = "-std=c99 -O2 -Wall -Wextra -Werror -pedantic -ffp-contract=off"
needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler (cc, gcc or clang) to build the export")


def controller(**options) -> MPC:
    return MPC(RIG, Ts=Ts, N=50, deadline=math.inf, stats_capacity=16, **WEIGHTS, **options)


def cold_states(count: int, seed: int = 5) -> list[tuple[np.ndarray, float]]:
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-1, 1, 4) * [0.15, 0.15, 0.8, 0.8], float(rng.uniform(-0.1, 0.1))) for _ in range(count)]


def held(plan: np.ndarray, lengths: tuple[int, ...]) -> bool:
    """Whether `plan` (N,) is constant over each block of `lengths`."""
    return all(np.all(part == part[0]) for part in np.split(plan, np.cumsum(lengths)[:-1]))


def test_block_lengths_split_the_horizon():
    assert block_lengths(None, 50) is None
    assert block_lengths(10, 50) == (5,) * 10
    assert block_lengths(3, 10) == (4, 3, 3)
    assert block_lengths(GROWING, 50) == GROWING
    assert block_lengths(50, 50) is None and block_lengths([1] * 7, 7) is None
    assert block_lengths(np.int64(2), 4) == (2, 2)
    assert shifted_blocks((1, 1, 2, 6, 40)).tolist() == [1, 2, 2, 3, 4]   # the block of the sample after each start


@pytest.mark.parametrize("blocks, message", [
    (0, "must be 1 to N = 50, got 0"), (51, "must be 1 to N = 50, got 51"),
    ((10, 10, 10), "must sum to N = 50, got [10, 10, 10] (sum 30)"), ((25, 0, 25), "positive integers"),
    ((25.0, 25.0), "positive integers"), (2.5, "an int number of blocks"), ("10", "an int number of blocks"),
    (True, "an int number of blocks"), ((), "positive integers")])
def test_bad_blocks_are_refused_naming_them(blocks, message):
    with pytest.raises(WeightError, match="blocks") as err:
        MPC(RIG, Ts=Ts, N=50, blocks=blocks)
    assert message in str(err.value)


def test_blocks_do_not_combine_with_prestabilise():
    with pytest.raises(WeightError, match="prestabilise"):
        MPC(RIG, Ts=Ts, N=50, blocks=10, prestabilise=True)


@pytest.mark.parametrize("options", [{}, S3], ids=["S1", "S3"])
def test_no_blocks_and_n_blocks_are_the_unblocked_controller_bit_for_bit(options):
    plain, none, every = controller(**options), controller(blocks=None, **options), controller(blocks=50, **options)
    assert every.blocks is None and none.blocks is None
    for field in ("P", "q0", "Qp", "A", "l0", "u0", "Lp", "Up", "out_z", "out_p"):
        assert np.array_equal(getattr(plain.qp, field), getattr(every.qp, field)), field
    for x, r in cold_states(6):
        moves = {plain.step(x, r), none.step(x, r), every.step(x, r)}
        assert len(moves) == 1
        assert np.array_equal(plain.plan, every.plan)


@pytest.mark.parametrize("blocks", [10, GROWING], ids=["10 blocks", "growing blocks"])
@pytest.mark.parametrize("options", [{}, S3], ids=["S1", "S3"])
def test_the_blocked_plan_is_the_optimum_held_over_each_block(blocks, options):
    """The plan is constant over each block and equals the optimum of the MPC problem written
    out from its definition with u_k = u_{k-1} inside the blocks (quadprog)."""
    m = controller(blocks=blocks, **options)
    lengths = block_lengths(blocks, 50)
    assert m.qp.n - m.qp.n_slack == len(lengths)
    for x, r in cold_states(5):
        m.reset()
        m.step(x, r)
        plan = m.plan
        assert plan.shape == (50,) and held(plan, lengths)
        assert np.abs(plan - reference_plan(m, x, r)).max() <= 1e-6


def test_the_rate_limit_holds_between_blocks_and_from_the_previous_command():
    m = controller(blocks=10, du_max=0.3)
    x, r = np.zeros(4), 0.1
    moves = []
    for _ in range(40):
        moves.append(m.step(x, r))
        x = m.Ad @ x + m.Bd[:, 0] * moves[-1]
        steps = np.diff(np.concatenate([[moves[-1]], m.plan[1:]]))
        assert np.abs(np.diff(m.plan)).max() <= 0.3 + 1e-9
        assert np.abs(steps).max() <= 0.3 + 1e-9
    jumps = np.abs(np.diff(np.concatenate([[0.0], moves])))
    assert jumps.max() <= 0.3 + 1e-9 and jumps.max() >= 0.3 - 1e-9      # reached, and held in closed loop
    assert np.abs(moves[0]) == pytest.approx(0.3)                        # from u_prev = 0 to the first block


def test_the_shifted_plan_fallback_walks_the_blocked_plan():
    """A failed solve applies the latest plan one sample on, u = T z evaluated at the next
    sample: still held over the blocks, within the rate limit."""
    m = controller(blocks=(1, 2, 3, 44), du_max=0.5, shortcuts=False)
    x = np.zeros(4)
    m.step(x, 0.1)
    plan = m.plan

    def failing(q, lo, hi):
        raise RuntimeError("injected")

    m.backend.solve = failing
    with pytest.warns(Warning):
        shifted = [m.step(x, 0.1) for _ in range(5)]
    assert shifted == pytest.approx(plan[1:6].tolist(), abs=1e-12)   # the clamp to the rate limit may round
    assert m.stats.fallback_shifted == 5


def test_osqp_solves_the_blocked_qp_as_daqp_does():
    """OSQP warm-starts from its shifted blocked solution (``CondensedQP.shift_index``)."""
    daqp_m, osqp_m = controller(blocks=10, **S3), controller(blocks=10, solver="osqp", **S3)
    x = np.zeros(4)
    for k in range(120):
        r = 0.1 if k < 60 else -0.1
        u = daqp_m.step(x, r)
        assert osqp_m.step(x, r) == pytest.approx(u, abs=1e-6)
        x = daqp_m.Ad @ x + daqp_m.Bd[:, 0] * u
    assert osqp_m.stats.solved == osqp_m.stats.steps


def test_the_command_line_takes_blocks(capsys, tmp_path):
    assert main(["mpc", "--blocks", "3,4"]) == 2
    assert "must sum to N = 50, got [3, 4]" in capsys.readouterr().err
    assert main(["mpc", "--blocks", "ten"]) == 2
    assert "--blocks: item 'ten'" in capsys.readouterr().err
    assert main(["mpc", "--nonlinear", "--blocks", "10"]) == 2
    assert "nonlinear MPC takes none" in capsys.readouterr().err


@needs_cc
def test_the_exported_blocked_controller_equals_python(tmp_path, daqp_sdist):
    """S3 with 10 blocks as C: its QP has 10 variables, and every move equals Python's within
    1e-9 V over a closed loop and cold states; one instance fits 64 kB of RAM, and its code and
    constants 100 kB."""
    py = controller(blocks=10, **S3)
    files = export_c(py, tmp_path / "blocked", estimator=KalmanFilter(RIG, Ts, disturbance=True))
    assert "10 inputs" in files.summary
    lib = ExportedLibrary(build(tmp_path / "blocked", "shared", f"CFLAGS={STRICT}"))
    tap = MeasurementTap(KalmanFilter(RIG, Ts, disturbance=True))
    twin = Twin(py, lib, tap)
    simulate_closed_loop(twin, RIG, np.zeros(4), lambda t: 0.1 if int(round(t / Ts)) // 100 % 2 == 0 else -0.1, 3.0,
                         estimator=tap, offset_free=True, seed=0)
    rng = np.random.default_rng(3)
    for seed in range(4):
        x0 = rng.uniform(-1, 1, 4) * [0.2, 0.2, 1.0, 1.0]
        simulate_closed_loop(twin, RIG, x0, float(rng.uniform(-0.1, 0.1)), 0.3, estimator=tap, offset_free=True,
                             seed=seed)
    rec = twin.record
    assert rec.max_du() <= 1e-9, f"max |u_C - u_py| = {rec.max_du():.2e} V"
    assert rec.solver_py == rec.solver_c and all(rec.same_active) and max(rec.n_active) > 0
    assert lib.size <= 64 * 1024 and abs(files.ram_estimate - lib.size) <= 0.02 * lib.size   # unblocked: 121 kB
    if shutil.which("size") is not None:
        build(tmp_path / "blocked", "all", f"CFLAGS={STRICT}")
        assert sum(object_sizes(tmp_path / "blocked").values()) <= 100 * 1024                # unblocked: 210 kB
    plan = lib.plan()
    assert held(plan, (5,) * 10)


def test_the_export_command_takes_blocks(tmp_path, daqp_sdist, capsys):
    assert main(["export", "--vmax", "5", "--du-max", "1", "--blocks", "1,1,2,6,40", "--estimator", "none",
                 "--out", str(tmp_path / "blocked")]) == 0
    assert "5 inputs" in capsys.readouterr().out
