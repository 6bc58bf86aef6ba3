"""Same inputs, same moves: whatever the load on the machine, and from any thread, whose BLAS
setting the step neither uses nor changes."""

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from lfjc_opt import Parameters
from mpc import MPC
from mpc.solvers.base import Backend

P = Parameters.handout()
RNG = np.random.default_rng(19)
#: 200 random cold states (m, m, m/s, m/s) and targets (m).
STATES = RNG.uniform(-1, 1, (200, 4)) * [0.3, 0.3, 1.5, 1.5]
TARGETS = RNG.uniform(-0.25, 0.25, 200)


def cold_moves(m: MPC, count: int = 200, trajectory: bool = False) -> np.ndarray:
    """The first move from each state, the controller reset before each; the target a ramp
    over the horizon with `trajectory`."""
    moves = []
    ramp = np.linspace(0.0, 1.0, m.N + 1)
    for x, r in zip(STATES[:count], TARGETS[:count]):
        m.reset()
        moves.append(m.step(x, r * ramp if trajectory else r))
    return np.array(moves)


class SlowClock:
    """A clock that reads a second later each time: every step is late by it."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        self.now += 1.0
        return self.now


def _busy_processes(n: int) -> list[subprocess.Popen]:
    """`n` processes spinning on the CPU, each started and running."""
    procs = [subprocess.Popen([sys.executable, "-c", "print(1, flush=True)\nwhile True: pass"], stdout=subprocess.PIPE)
             for _ in range(n)]
    for proc in procs:
        proc.stdout.readline()
    return procs


@pytest.mark.parametrize("solver, options, count", [
    ("daqp", {}, 200),
    ("osqp", {"N": 20, "x_max": 0.3, "du_max": 1.0}, 40),
])
def test_cold_states_give_the_same_moves_under_a_slow_clock_and_under_load(solver, options, count):
    """The same cold states: one run as it is, one timed by a clock that makes every step late,
    one with two busy-looping processes competing for the cores; the moves are bit-identical."""
    def controller(**kwargs):
        return MPC(P, solver=solver, **options, **kwargs)

    quiet = cold_moves(controller(), count)
    m = controller(clock=SlowClock())
    assert np.array_equal(cold_moves(m, count), quiet) and m.stats.late_steps == count
    assert m.stats.fallbacks == 0 and m.stats.backend_errors == 0
    busy = _busy_processes(2)
    try:
        loaded = cold_moves(controller(), count)
    finally:
        for proc in busy:
            proc.kill()
            proc.wait()
    assert np.array_equal(loaded, quiet)


def _cpu_ns() -> dict[int, int]:
    """CPU time (ns) of every thread of this process, by thread id (Linux)."""
    out = {}
    for tid in os.listdir("/proc/self/task"):
        try:
            out[int(tid)] = int(Path(f"/proc/self/task/{tid}/schedstat").read_text().split()[0])
        except (OSError, ValueError):
            continue
    return out


def _in_worker(work):
    """Run `work()` in a new thread: its result, its CPU time (s) and that of every other
    thread of the process meanwhile (s)."""
    out = {}

    def run():
        out["tid"] = threading.get_native_id()
        start = time.thread_time()
        out["result"] = work()
        out["cpu"] = time.thread_time() - start

    time.sleep(0.3)                                            # BLAS threads still spinning from earlier go idle
    before = _cpu_ns()
    thread = threading.Thread(target=run)
    thread.start()
    thread.join()
    time.sleep(0.05)                                           # threads that were woken would still spin
    after = _cpu_ns()
    me = threading.get_native_id()
    others = sum(ns - before.get(tid, 0) for tid, ns in after.items() if tid not in (out["tid"], me)) / 1e9
    return out["result"], out["cpu"], others


class Spy(Backend):
    """The controller's backend, recording the BLAS thread counts it sees."""

    def __init__(self, inner: Backend) -> None:
        self.inner, self.seen = inner, []

    def solve(self, q, l, u):
        self.seen.append(tuple(lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"))
        return self.inner.solve(q, l, u)

    def hint(self, z, y=None):
        self.inner.hint(z, y)

    def forget(self):
        self.inner.forget()

    def reset(self):
        self.inner.reset()


@pytest.mark.skipif(not Path("/proc/self/task").is_dir() or (os.cpu_count() or 1) < 2,
                    reason="needs Linux's per-thread CPU times and two cores")
def test_a_step_in_a_worker_thread_wakes_no_blas_thread_and_leaves_the_setting_alone():
    """With BLAS set to two threads, steps run in a worker thread (DAQP, OSQP with soft limits,
    and N = 700 with a target trajectory, whose maps exceed OpenBLAS's threading threshold): no
    other thread of the process runs meanwhile, the BLAS setting seen inside the step is the
    caller's, and the moves equal those of the main thread. A product that does use BLAS's
    threads, run the same way, shows that the measurement sees them."""
    with threadpool_limits(limits=2, user_api="blas"):
        caller = tuple(lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas")
        big = np.ones((1200, 1200))
        v = np.ones(1200)
        _, cpu, others = _in_worker(lambda: [big @ v for _ in range(20)])
        if others < 0.05 * cpu:
            pytest.skip("this BLAS runs a 1200 x 1200 product on one thread: nothing to observe")
        for kwargs, trajectory in (({}, False), ({"solver": "osqp", "N": 30, "x_max": 0.3, "du_max": 1.0}, False),
                                   ({"N": 700}, True)):
            m = MPC(P, **kwargs)
            m._backend = spy = Spy(m._backend)                 # noqa: SLF001
            main = cold_moves(m, 20, trajectory)
            moves, cpu, others = _in_worker(lambda m=m, t=trajectory: cold_moves(m, 20, t))
            assert np.array_equal(moves, main), kwargs
            assert set(spy.seen) <= {caller}, kwargs
            assert others < 0.05 * cpu + 2e-3, (kwargs, others, cpu)


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_a_reset_controller_repeats_a_closed_loop_bit_for_bit(solver):
    """`reset` (which `simulate_closed_loop` calls) makes the next steps those of a new
    controller, whatever the solver did before: the same run twice, and a new controller's."""
    from mpc import simulate_closed_loop  # noqa: PLC0415

    m = MPC(P, N=20, x_max=0.3, du_max=1.0, solver=solver)
    cold_moves(m, 20)                                          # some history first
    runs = [simulate_closed_loop(c, P, np.zeros(4), 0.25, 0.5) for c in (m, m, MPC(P, N=20, x_max=0.3, du_max=1.0,
                                                                                  solver=solver))]
    for run in runs[1:]:
        assert np.array_equal(run.u, runs[0].u) and np.array_equal(run.x, runs[0].x)


def test_a_large_map_is_split_into_blocks_with_the_bits_of_the_whole_product():
    from mpc.qp.serial import SERIAL_ENTRIES, serial_matvec  # noqa: PLC0415

    M = np.random.default_rng(0).standard_normal((1000, 1007))
    v = np.random.default_rng(1).standard_normal(1007)
    product = serial_matvec(M)
    assert M.size > SERIAL_ENTRIES and product != M.dot            # blocks, not one call
    assert np.allclose(product(v), M @ v, rtol=0, atol=1e-12) and np.array_equal(product(v), product(v))
    small = np.ones((10, 7))
    assert serial_matvec(small)(np.ones(7)).tolist() == [7.0] * 10


def test_the_same_controller_whatever_the_blas_threads_it_is_built_with():
    """OpenBLAS's threaded matrix products round differently with each thread count; a
    controller is built on one thread, so its QP and its moves are the same bits with one BLAS
    thread or two, and the caller's setting is back afterwards."""
    built = []
    for threads in (1, 2):
        with threadpool_limits(limits=threads, user_api="blas"):
            # (a single-threaded OpenBLAS build, such as the one SCS ships, stays at 1 whatever is asked)
            before = {lib["filepath"]: lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"}
            assert threads in before.values()
            m = MPC(P, x_max=0.3, du_max=1.0)
            after = {lib["filepath"]: lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"}
            assert {k: after[k] for k in before} == before
        built.append((m.qp.P, m.qp.Qp, m.qp.A, cold_moves(m, 30)))
    for one, two in zip(*built):
        assert np.array_equal(one, two)
